//! The boundary: the panic guard, handle casts, and checked views of the
//! caller's pointers (rustls-ffi's `ffi.rs` and `panic.rs`).

use std::ffi::{c_char, c_int, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};

use mintime_core::Error;

use crate::error::{mintime_status, set_last_error, status_of};
use crate::model::Stop;

/// A failure on its way to the caller: a status and a message.
#[derive(Clone, Debug)]
pub(crate) struct Failure {
    pub status: mintime_status,
    pub message: String,
    /// The code a user callback returned (`MINTIME_STATUS_MODEL_CALLBACK`).
    pub callback_code: Option<c_int>,
}

impl Failure {
    pub fn new(status: mintime_status, message: impl Into<String>) -> Self {
        Self {
            status,
            message: message.into(),
            callback_code: None,
        }
    }
}

impl From<Error> for Failure {
    fn from(error: Error) -> Self {
        // Which callback failed, and where (recorded where it was called;
        // the core's error is `Copy` and holds no point).
        let recorded = if error.is_model_failure() {
            crate::model::last_callback_failure()
        } else {
            None
        };
        let stop = recorded.as_ref().and_then(|r| r.stop);
        let message = match (&recorded, stop) {
            (Some(r), Some(Stop::Requested)) => {
                format!("cancelled: {} returned MINTIME_CALLBACK_STOP", r.at)
            }
            (Some(r), Some(Stop::Deadline(limit))) => format!(
                "cancelled: the call passed its deadline of {} s (mintime_settings_set_deadline), at {}",
                limit.as_secs_f64(),
                r.at
            ),
            (Some(r), None) => format!("{error}: {}", r.at),
            (None, _) => error.to_string(),
        };
        let status = if stop.is_some() {
            mintime_status::Cancelled
        } else {
            status_of(&error)
        };
        let mut failure = Self::new(status, message);
        if let (Error::Model { code }, None | Some(Stop::Requested)) = (error, stop) {
            failure.callback_code = Some(code);
        }
        failure
    }
}

pub(crate) type Result<T> = std::result::Result<T, Failure>;

/// Runs an exported body: catches panics, stores failures as the last
/// error and returns the status.
pub(crate) fn boundary(
    function: &'static str,
    body: impl FnOnce() -> Result<()>,
) -> mintime_status {
    crate::model::last_callback_failure();
    let failure = match catch_unwind(AssertUnwindSafe(body)) {
        Ok(Ok(())) => return mintime_status::Ok,
        Ok(Err(failure)) => failure,
        Err(payload) => {
            let what = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown payload".to_string());
            Failure::new(
                mintime_status::Panic,
                format!("internal panic caught at the boundary: {what}"),
            )
        }
    };
    // Storing the message cannot panic in practice; guard it all the same.
    let _ = catch_unwind(AssertUnwindSafe(|| set_last_error(function, &failure)));
    failure.status
}

/// As [`boundary`], with `body` on a stack of [`crate::MINTIME_WORK_STACK_SIZE`]
/// bytes allocated for the call (with a guard page) and freed after it, on
/// the calling thread: the solver's and learners' working memory is not on
/// the caller's stack. A panic on that stack is carried back and caught as
/// in [`boundary`].
pub(crate) fn boundary_on_work_stack(
    function: &'static str,
    body: impl FnOnce() -> Result<()>,
) -> mintime_status {
    boundary(function, || {
        stacker::grow(crate::MINTIME_WORK_STACK_SIZE, body)
    })
}

/// Runs a body that returns nothing (the `_free` functions).
pub(crate) fn boundary_void(body: impl FnOnce()) {
    let _ = catch_unwind(AssertUnwindSafe(body));
}

pub(crate) fn null(what: &str) -> Failure {
    Failure::new(mintime_status::NullArgument, format!("`{what}` is NULL"))
}

pub(crate) fn invalid(message: impl Into<String>) -> Failure {
    Failure::new(mintime_status::InvalidArgument, message)
}

/// An opaque C type and the Rust value behind it.
pub(crate) trait Opaque {
    type Inner;
}

/// Boxes a value and hands out its handle.
pub(crate) fn into_handle<H: Opaque>(value: H::Inner) -> *mut H {
    Box::into_raw(Box::new(value)).cast()
}

/// Borrows the value behind a handle.
///
/// # Safety
///
/// `handle` is NULL or was made by [`into_handle`] for `H` and not freed.
pub(crate) unsafe fn borrow<'a, H: Opaque>(handle: *const H, what: &str) -> Result<&'a H::Inner> {
    if handle.is_null() {
        return Err(null(what));
    }
    // SAFETY: non-NULL, and by the contract a live `Box<H::Inner>`.
    Ok(unsafe { &*handle.cast::<H::Inner>() })
}

/// Borrows the value behind a handle mutably.
///
/// # Safety
///
/// As [`borrow`], and no other reference to it is alive.
pub(crate) unsafe fn borrow_mut<'a, H: Opaque>(
    handle: *mut H,
    what: &str,
) -> Result<&'a mut H::Inner> {
    if handle.is_null() {
        return Err(null(what));
    }
    // SAFETY: non-NULL, a live `Box<H::Inner>`, not aliased (contract).
    Ok(unsafe { &mut *handle.cast::<H::Inner>() })
}

/// Frees a handle; NULL is a no-op.
///
/// # Safety
///
/// `handle` is NULL or was made by [`into_handle`] for `H` and not freed.
pub(crate) unsafe fn free<H: Opaque>(handle: *mut H) {
    if !handle.is_null() {
        // SAFETY: made by `Box::into_raw` of a `Box<H::Inner>` (contract).
        drop(unsafe { Box::from_raw(handle.cast::<H::Inner>()) });
    }
}

/// An out-parameter checked for NULL and alignment, written at the end of a
/// successful call.
pub(crate) struct Out<T>(*mut T);

impl<T> Out<T> {
    pub fn write(self, value: T) {
        // SAFETY: non-NULL and aligned (checked by `out`), writable by the
        // caller's contract; `write` does not read the old value, which may
        // be uninitialised.
        unsafe { self.0.write(value) }
    }
}

/// Checks an out-pointer.
pub(crate) fn out<T>(ptr: *mut T, what: &str) -> Result<Out<T>> {
    if ptr.is_null() {
        return Err(null(what));
    }
    if !ptr.is_aligned() {
        return Err(invalid(format!("`{what}` is misaligned")));
    }
    Ok(Out(ptr))
}

/// An optional out-pointer: NULL means "not wanted".
pub(crate) fn out_opt<T>(ptr: *mut T, what: &str) -> Result<Option<Out<T>>> {
    if ptr.is_null() {
        Ok(None)
    } else {
        out(ptr, what).map(Some)
    }
}

fn check_array<T>(ptr: *const T, len: usize, what: &str) -> Result<()> {
    if ptr.is_null() {
        return Err(null(what));
    }
    if !ptr.is_aligned() {
        return Err(invalid(format!("`{what}` is misaligned")));
    }
    if len
        .checked_mul(size_of::<T>())
        .is_none_or(|b| b > isize::MAX as usize)
    {
        return Err(invalid(format!("`{what}`: length {len} is too large")));
    }
    Ok(())
}

/// A caller's array as a slice. NULL is allowed only with `len == 0`.
///
/// # Safety
///
/// `ptr` is NULL or valid for reads of `len` elements for `'a`.
pub(crate) unsafe fn slice<'a, T>(ptr: *const T, len: usize, what: &str) -> Result<&'a [T]> {
    if len == 0 {
        return Ok(&[]);
    }
    check_array(ptr, len, what)?;
    // SAFETY: non-NULL, aligned, `len` elements readable (contract), size
    // within `isize::MAX` (checked).
    Ok(unsafe { std::slice::from_raw_parts(ptr, len) })
}

/// A caller's array of `f64`, checked to be finite.
///
/// # Safety
///
/// As [`slice`].
pub(crate) unsafe fn finite_slice<'a>(
    ptr: *const f64,
    len: usize,
    what: &str,
) -> Result<&'a [f64]> {
    // SAFETY: forwarded contract.
    let values = unsafe { slice(ptr, len, what) }?;
    finite(values, what)?;
    Ok(values)
}

/// Checks scalar arguments, `(name, value)`, are finite; the message names
/// the first that is not (`` `k_n` is NaN ``).
pub(crate) fn finite_args(args: &[(&str, f64)]) -> Result<()> {
    match args.iter().find(|(_, v)| !v.is_finite()) {
        None => Ok(()),
        Some((name, v)) => Err(Failure::new(
            mintime_status::NonFinite,
            format!("`{name}` is {v}"),
        )),
    }
}

/// Checks every value of the array `what` is finite; the message names the
/// element (`` `x0[2]` is NaN ``).
pub(crate) fn finite(values: &[f64], what: &str) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(Failure::new(
            mintime_status::NonFinite,
            format!("`{what}[{i}]` is {}", values[i]),
        )),
    }
}

/// A caller's output array as a mutable slice (`len > 0`).
///
/// # Safety
///
/// `ptr` is NULL or valid for writes of `len` elements for `'a`, and not
/// aliased by any other argument.
pub(crate) unsafe fn slice_mut<'a>(ptr: *mut f64, len: usize, what: &str) -> Result<&'a mut [f64]> {
    if len == 0 {
        return Ok(&mut []);
    }
    check_array(ptr, len, what)?;
    // SAFETY: non-NULL, aligned, writable for `len` elements (contract);
    // any bit pattern is a valid `f64`, and we only write through it.
    Ok(unsafe { std::slice::from_raw_parts_mut(ptr, len) })
}

/// Checks the query-length convention and the capacity: `Ok(None)` for a
/// query (`buf == NULL`, `cap == 0`), `Ok(Some(buf))` when `cap ≥ needed`.
/// `*len` is written in every case but NULL-argument failures.
///
/// # Safety
///
/// `buf` is NULL or valid for writes of `cap` elements.
pub(crate) unsafe fn query_buffer<'a>(
    buf: *mut f64,
    cap: usize,
    len: *mut usize,
    needed: usize,
    what: &str,
) -> Result<Option<&'a mut [f64]>> {
    let len = out(len, "len")?;
    if buf.is_null() && cap == 0 {
        len.write(needed);
        return Ok(None);
    }
    if buf.is_null() {
        return Err(null(what));
    }
    if cap < needed {
        len.write(needed);
        return Err(too_small(what, cap, needed));
    }
    // SAFETY: forwarded contract; `cap ≥ needed`.
    let slice = unsafe { slice_mut(buf, needed, what) }?;
    len.write(needed);
    Ok(Some(slice))
}

pub(crate) fn too_small(what: &str, cap: usize, needed: usize) -> Failure {
    Failure::new(
        mintime_status::BufferTooSmall,
        format!("`{what}` holds {cap} elements, {needed} are needed"),
    )
}

/// A caller's NUL-terminated UTF-8 string.
///
/// # Safety
///
/// `ptr` is NULL or a NUL-terminated string valid for `'a`.
pub(crate) unsafe fn str_arg<'a>(ptr: *const c_char, what: &str) -> Result<&'a str> {
    if ptr.is_null() {
        return Err(null(what));
    }
    // SAFETY: non-NULL and NUL-terminated (contract).
    let c = unsafe { CStr::from_ptr(ptr) };
    c.to_str()
        .map_err(|_| invalid(format!("`{what}` is not UTF-8")))
}

/// Checks `n` equals the model's number of states.
pub(crate) fn same_states(given: usize, model: usize) -> Result<()> {
    if given == model {
        Ok(())
    } else {
        Err(Failure::new(
            mintime_status::DimensionMismatch,
            format!("`n_states` is {given}, the model has {model} states"),
        ))
    }
}
