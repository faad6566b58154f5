//! Status codes and the thread-local last error.
//!
//! Every failing call returns a [`mintime_status`] and stores a message
//! (`"mintime_solve: non-finite number in initial state"`) in the calling
//! thread's last error; [`mintime_last_error`] copies it out.

use std::cell::RefCell;
use std::ffi::{c_char, c_int, CStr};

use mintime_core::Error;

use crate::ffi::{self, Failure};

/// The outcome of a call. The values are fixed: new codes are only ever
/// appended.
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum mintime_status {
    /// Success.
    Ok = 0,
    /// A required pointer (handle, buffer, out-parameter) was NULL.
    NullArgument = 1,
    /// An argument is out of its domain (a length, a negative time, an
    /// unknown enum value, a string that is not UTF-8).
    InvalidArgument = 2,
    /// A number that must be finite was NaN or infinite (coming in, or
    /// produced by a user callback).
    NonFinite = 3,
    /// The caller's buffer is too small; the required length was written.
    BufferTooSmall = 4,
    /// No support for this number of states or inputs.
    UnsupportedDimension = 5,
    /// Lengths or dimensions that must agree do not (a state vector and the
    /// model, a schedule and the model).
    DimensionMismatch = 6,
    /// The operation does not apply to this handle (a parameter, or the
    /// exact learner, of a user plant made without parameters).
    Unsupported = 7,
    /// The information was not computed (the Pontryagin report of a plain
    /// solve; the callback code when the last failure was not a callback's).
    Unavailable = 8,
    /// An unknown model parameter name.
    UnknownParameter = 9,
    /// A model parameter out of its domain.
    InvalidParameter = 10,
    /// Settings out of range.
    InvalidSettings = 11,
    /// A malformed or empty schedule.
    InvalidSchedule = 12,
    /// A fixed capacity (intervals, samples) would overflow.
    Capacity = 13,
    /// A user callback returned non-zero (the code is in the message and
    /// from `mintime_last_error_callback_code`).
    ModelCallback = 14,
    /// The integrator failed (step size underflow, step budget exceeded).
    IntegrationFailed = 15,
    /// The acrobot's mass matrix is singular for these parameters.
    SingularMassMatrix = 16,
    /// A measured trajectory is unusable (too few samples, times not
    /// increasing from 0, last sample not at the schedule's final time).
    BadMeasurement = 17,
    /// Input bounds do not satisfy `u_min < u_max`.
    BadBounds = 18,
    /// Another failure of the core.
    CoreError = 19,
    /// The call was stopped before it finished, and changed nothing: a
    /// user callback returned `MINTIME_CALLBACK_STOP`, or the call passed
    /// the deadline of its settings (`mintime_settings_set_deadline`).
    Cancelled = 20,
    /// A panic inside the library was caught at the boundary (a bug).
    Panic = 100,
}

impl mintime_status {
    /// The C name of the code.
    pub fn name(self) -> &'static CStr {
        match self {
            Self::Ok => c"MINTIME_STATUS_OK",
            Self::NullArgument => c"MINTIME_STATUS_NULL_ARGUMENT",
            Self::InvalidArgument => c"MINTIME_STATUS_INVALID_ARGUMENT",
            Self::NonFinite => c"MINTIME_STATUS_NON_FINITE",
            Self::BufferTooSmall => c"MINTIME_STATUS_BUFFER_TOO_SMALL",
            Self::UnsupportedDimension => c"MINTIME_STATUS_UNSUPPORTED_DIMENSION",
            Self::DimensionMismatch => c"MINTIME_STATUS_DIMENSION_MISMATCH",
            Self::Unsupported => c"MINTIME_STATUS_UNSUPPORTED",
            Self::Unavailable => c"MINTIME_STATUS_UNAVAILABLE",
            Self::UnknownParameter => c"MINTIME_STATUS_UNKNOWN_PARAMETER",
            Self::InvalidParameter => c"MINTIME_STATUS_INVALID_PARAMETER",
            Self::InvalidSettings => c"MINTIME_STATUS_INVALID_SETTINGS",
            Self::InvalidSchedule => c"MINTIME_STATUS_INVALID_SCHEDULE",
            Self::Capacity => c"MINTIME_STATUS_CAPACITY",
            Self::ModelCallback => c"MINTIME_STATUS_MODEL_CALLBACK",
            Self::IntegrationFailed => c"MINTIME_STATUS_INTEGRATION_FAILED",
            Self::SingularMassMatrix => c"MINTIME_STATUS_SINGULAR_MASS_MATRIX",
            Self::BadMeasurement => c"MINTIME_STATUS_BAD_MEASUREMENT",
            Self::BadBounds => c"MINTIME_STATUS_BAD_BOUNDS",
            Self::CoreError => c"MINTIME_STATUS_CORE_ERROR",
            Self::Cancelled => c"MINTIME_STATUS_CANCELLED",
            Self::Panic => c"MINTIME_STATUS_PANIC",
        }
    }
}

/// Every code, for the name lookup and the tests.
pub(crate) const ALL_STATUSES: [mintime_status; 22] = [
    mintime_status::Ok,
    mintime_status::NullArgument,
    mintime_status::InvalidArgument,
    mintime_status::NonFinite,
    mintime_status::BufferTooSmall,
    mintime_status::UnsupportedDimension,
    mintime_status::DimensionMismatch,
    mintime_status::Unsupported,
    mintime_status::Unavailable,
    mintime_status::UnknownParameter,
    mintime_status::InvalidParameter,
    mintime_status::InvalidSettings,
    mintime_status::InvalidSchedule,
    mintime_status::Capacity,
    mintime_status::ModelCallback,
    mintime_status::IntegrationFailed,
    mintime_status::SingularMassMatrix,
    mintime_status::BadMeasurement,
    mintime_status::BadBounds,
    mintime_status::CoreError,
    mintime_status::Cancelled,
    mintime_status::Panic,
];

/// The status of a core error.
pub(crate) fn status_of(error: &Error) -> mintime_status {
    match error {
        Error::NonFinite { .. } | Error::ModelOutput { .. } => mintime_status::NonFinite,
        Error::Capacity { .. } => mintime_status::Capacity,
        Error::BadBounds { .. } => mintime_status::BadBounds,
        Error::EmptySchedule | Error::InvalidSchedule { .. } => mintime_status::InvalidSchedule,
        Error::InvalidParameter { .. } => mintime_status::InvalidParameter,
        Error::SingularMassMatrix => mintime_status::SingularMassMatrix,
        Error::UnknownParameter => mintime_status::UnknownParameter,
        Error::StepSizeUnderflow | Error::TooManySteps | Error::WorkLimit { .. } => {
            mintime_status::IntegrationFailed
        }
        Error::Model { .. } => mintime_status::ModelCallback,
        Error::InvalidSettings { .. } => mintime_status::InvalidSettings,
        Error::BadMeasurement { .. } => mintime_status::BadMeasurement,
        Error::OutOfRange { .. } | Error::NothingToDo => mintime_status::InvalidArgument,
        _ => mintime_status::CoreError,
    }
}

/// The thread's last failure.
struct LastError {
    status: mintime_status,
    message: String,
    /// The user callback's code of a `MINTIME_STATUS_MODEL_CALLBACK` failure.
    callback_code: Option<c_int>,
}

thread_local! {
    static LAST_ERROR: RefCell<LastError> = const {
        RefCell::new(LastError {
            status: mintime_status::Ok,
            message: String::new(),
            callback_code: None,
        })
    };
}

/// Stores a failure as the thread's last error.
pub(crate) fn set_last_error(function: &str, failure: &Failure) {
    let mut message = format!("{function}: {}", failure.message);
    message.retain(|c| c != '\0');
    LAST_ERROR.with(|last| {
        *last.borrow_mut() = LastError {
            status: failure.status,
            message,
            callback_code: failure.callback_code,
        }
    });
}

/// Copies the calling thread's last error message, NUL-terminated, into
/// `buf`.
///
/// `*len` receives the size the message needs **including** the
/// terminating NUL (1 for the empty message of a thread without errors).
/// `buf == NULL && cap == 0` only queries `*len`. With `cap < *len` the
/// call returns `MINTIME_STATUS_BUFFER_TOO_SMALL`, writes `*len` and leaves
/// `buf` untouched. This function never changes the last error, whatever
/// it returns.
///
/// # Safety
///
/// `buf` is NULL or valid for `cap` bytes; `len` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn mintime_last_error(
    buf: *mut c_char,
    cap: usize,
    len: *mut usize,
) -> mintime_status {
    let body = || -> Result<(), mintime_status> {
        let len = ffi::out(len, "len").map_err(|f| f.status)?;
        LAST_ERROR.with(|last| {
            let last = last.borrow();
            let bytes = last.message.as_bytes();
            let needed = bytes.len() + 1;
            if buf.is_null() && cap == 0 {
                len.write(needed);
                return Ok(());
            }
            if buf.is_null() {
                return Err(mintime_status::NullArgument);
            }
            if cap < needed {
                len.write(needed);
                return Err(mintime_status::BufferTooSmall);
            }
            // SAFETY: `buf` is non-NULL and, by the contract, valid for `cap
            // ≥ needed` bytes; the message is ours, so the regions are
            // disjoint.
            unsafe {
                std::ptr::copy_nonoverlapping(bytes.as_ptr(), buf.cast::<u8>(), bytes.len());
                *buf.add(bytes.len()) = 0;
            }
            len.write(needed);
            Ok(())
        })
    };
    match std::panic::catch_unwind(body) {
        Ok(Ok(())) => mintime_status::Ok,
        Ok(Err(status)) => status,
        Err(_) => mintime_status::Panic,
    }
}

/// The status of the calling thread's last failure (`MINTIME_STATUS_OK`
/// when none has failed yet). Never changes the last error.
#[no_mangle]
pub extern "C" fn mintime_last_error_status() -> mintime_status {
    std::panic::catch_unwind(|| LAST_ERROR.with(|last| last.borrow().status))
        .unwrap_or(mintime_status::Panic)
}

/// Writes the code that a user plant's callback returned, when the calling
/// thread's last failure is `MINTIME_STATUS_MODEL_CALLBACK` (the non-zero
/// `int` the callback returned, unchanged). Otherwise returns
/// `MINTIME_STATUS_UNAVAILABLE` and leaves `*code` alone; a NULL `code` is
/// `MINTIME_STATUS_NULL_ARGUMENT`. Never changes the last error, whatever
/// it returns.
///
/// # Safety
///
/// `code` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn mintime_last_error_callback_code(code: *mut c_int) -> mintime_status {
    let body = || -> Result<(), mintime_status> {
        let out = ffi::out(code, "code").map_err(|f| f.status)?;
        let last = LAST_ERROR.with(|last| last.borrow().callback_code);
        match last {
            Some(c) => {
                out.write(c);
                Ok(())
            }
            None => Err(mintime_status::Unavailable),
        }
    };
    match std::panic::catch_unwind(body) {
        Ok(Ok(())) => mintime_status::Ok,
        Ok(Err(status)) => status,
        Err(_) => mintime_status::Panic,
    }
}

/// The C name of a status code (`"MINTIME_STATUS_NON_FINITE"`), a static
/// NUL-terminated string; `"MINTIME_STATUS_UNKNOWN"` for a value that is
/// not a code. Never NULL.
#[no_mangle]
pub extern "C" fn mintime_status_name(status: u32) -> *const c_char {
    let name = std::panic::catch_unwind(|| {
        ALL_STATUSES
            .iter()
            .find(|s| **s as u32 == status)
            .map(|s| s.name())
            .unwrap_or(c"MINTIME_STATUS_UNKNOWN")
    });
    name.unwrap_or(c"MINTIME_STATUS_UNKNOWN").as_ptr()
}
