//! The `extern "C"` layer: raw FMI 2.0 arguments to
//! [`Instance`] calls.
//!
//! [`export_fmu!`](crate::export_fmu) defines every FMI 2.0 co-simulation
//! function ([`FUNCTIONS`]) with `#[no_mangle]` in the crate that expands
//! it, checks each against its bindgen-generated `fmi2…TYPE` at compile
//! time, and forwards to the generic functions here. These check NULL
//! pointers and array arguments, and run every body inside a
//! `catch_unwind` boundary: a panic never crosses into the importer; it is
//! logged, the instance enters the error state and the call returns
//! `fmi2Error`.
//!
//! Unsupported functions (directional derivatives, input and output
//! derivatives, asynchronous steps) check the call sequence and return
//! `fmi2Error` with a message through the importer's logger.
//!
//! # Safety contract
//!
//! The FMI 2.0 contract, which every `unsafe fn` here states for its
//! arguments and every `unsafe` block relies on:
//!
//! - *instance*: `c` is NULL or an instance of this FMU from
//!   [`instantiate`], not freed, and no other call on it runs at the same
//!   time;
//! - *arrays*: a pointer with a length is NULL or that many aligned elements,
//!   valid for the call (output arrays writable, not overlapping the inputs);
//! - *FMU states*: an `fmi2FMUstate` is NULL or one this FMU returned and
//!   has not freed; an `fmi2FMUstate*` is NULL or the importer's writable
//!   variable;
//! - *strings*: NULL or NUL-terminated, valid for the call.

use std::ffi::{c_char, c_void, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::slice;

use crate::fmi2::*;
use crate::instance::{mask, Instance, Snapshot};
use crate::model::Model;
use crate::variables::{Type, Value};

/// Every FMI 2.0 co-simulation function, as exported by each FMU.
pub const FUNCTIONS: [&str; 34] = [
    "fmi2GetTypesPlatform",
    "fmi2GetVersion",
    "fmi2SetDebugLogging",
    "fmi2Instantiate",
    "fmi2FreeInstance",
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2Terminate",
    "fmi2Reset",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2GetString",
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2SetString",
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives",
    "fmi2DoStep",
    "fmi2CancelStep",
    "fmi2GetStatus",
    "fmi2GetRealStatus",
    "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus",
    "fmi2GetStringStatus",
];

/// Runs `f` on the instance behind `c` inside the panic boundary.
///
/// # Safety
/// `c` is NULL or an instance of `M` from [`instantiate`], not freed, and
/// no other call on it runs at the same time (FMI 2.0 never calls one
/// instance from two threads at once).
pub(crate) unsafe fn with<M: Model>(
    c: fmi2Component,
    fname: &str,
    f: impl FnOnce(&mut Instance<M>) -> fmi2Status,
) -> fmi2Status {
    if c.is_null() {
        return fmi2Error;
    }
    let ptr = c.cast::<Instance<M>>();
    // SAFETY: `ptr` is non-NULL and, by this function's contract, the
    // `Box<Instance<M>>` that `instantiate` leaked, still live; no other
    // call uses it meanwhile, so this is the only reference for the call.
    match catch_unwind(AssertUnwindSafe(|| f(unsafe { &mut *ptr }))) {
        Ok(status) => status,
        Err(_) => {
            let _ = catch_unwind(AssertUnwindSafe(|| {
                // SAFETY: as above; the closure that panicked has unwound,
                // so its reference is gone and this one is again the only
                // one. The instance may be half-updated, which is why it
                // only enters the error state and logs.
                let instance = unsafe { &mut *ptr };
                instance.force_error();
                instance.fail(
                    fname,
                    "internal error (a panic was caught); the instance is in the error state",
                )
            }));
            fmi2Error
        }
    }
}

/// `len` elements at `ptr` (empty for `len == 0`, whatever `ptr`), or the
/// logged refusal of a NULL array.
///
/// # Safety
/// A non-NULL `ptr` points to `len` initialized, aligned elements that stay
/// valid and unmodified for `'a` (the FMI call).
pub(crate) unsafe fn array<'a, T, M: Model>(
    inst: &Instance<M>,
    fname: &str,
    what: &str,
    ptr: *const T,
    len: usize,
) -> Result<&'a [T], fmi2Status> {
    if len == 0 {
        return Ok(&[]);
    }
    if ptr.is_null() {
        return Err(inst.fail(fname, &format!("{what} is NULL")));
    }
    // SAFETY: `ptr` is non-NULL and `len > 0`; by this function's contract
    // it is the importer's array of `len` initialized elements of `T`
    // (FMI 2.0: `vr[nvr]`, `value[nvr]`, …), one allocation, valid and
    // unmodified for the call.
    Ok(unsafe { slice::from_raw_parts(ptr, len) })
}

/// The mutable counterpart of [`array`].
///
/// # Safety
/// A non-NULL `ptr` points to `len` aligned, writable elements that nothing
/// else reads or writes for `'a` (the FMI call).
pub(crate) unsafe fn array_mut<'a, T, M: Model>(
    inst: &Instance<M>,
    fname: &str,
    what: &str,
    ptr: *mut T,
    len: usize,
) -> Result<&'a mut [T], fmi2Status> {
    if len == 0 {
        return Ok(&mut []);
    }
    if ptr.is_null() {
        return Err(inst.fail(fname, &format!("{what} is NULL")));
    }
    // SAFETY: `ptr` is non-NULL and `len > 0`; by this function's contract
    // it is the importer's output array of `len` elements of `T` (plain C
    // numbers: any bits are a valid value, so uninitialized memory the
    // importer allocated is not read as an invalid value), exclusively ours
    // for the call.
    Ok(unsafe { slice::from_raw_parts_mut(ptr, len) })
}

fn boolean(b: fmi2Boolean) -> bool {
    b != 0
}

fn fmi_bool(b: bool) -> fmi2Boolean {
    if b {
        fmi2True as fmi2Boolean
    } else {
        fmi2False as fmi2Boolean
    }
}

/// `fmi2GetTypesPlatform`: the header's `fmi2TypesPlatform`.
pub fn get_types_platform() -> *const c_char {
    catch_unwind(|| fmi2TypesPlatform.as_ptr().cast()).unwrap_or(core::ptr::null())
}

/// `fmi2GetVersion`: the header's `fmi2Version`.
pub fn get_version() -> *const c_char {
    catch_unwind(|| fmi2Version.as_ptr().cast()).unwrap_or(core::ptr::null())
}

/// `fmi2Instantiate`.
///
/// # Safety
/// FMI 2.0 arguments: `name`, `guid` and `resource_location` NULL or
/// NUL-terminated strings, `functions` NULL or a valid callback struct, all
/// valid for the call.
pub unsafe fn instantiate<M: Model>(
    name: fmi2String,
    fmu_type: fmi2Type,
    guid: fmi2String,
    resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    let result = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: by this function's contract `functions` is NULL (`None`)
        // or points to the importer's callback struct, valid for the call;
        // the logger copies the callback and its environment out of it.
        let callbacks = unsafe { functions.as_ref() };
        let log_refusal = |message: &str| {
            crate::instance::Logger::new(callbacks, c"?", true).error(message);
        };
        if name.is_null() {
            log_refusal("fmi2Instantiate: instanceName is NULL");
            return core::ptr::null_mut();
        }
        if guid.is_null() {
            log_refusal("fmi2Instantiate: fmuGUID is NULL");
            return core::ptr::null_mut();
        }
        // SAFETY: both are non-NULL and, by this function's contract,
        // NUL-terminated strings valid for the call; the instance copies
        // the name and only compares the GUID.
        let (name, guid) = unsafe { (CStr::from_ptr(name), CStr::from_ptr(guid)) };
        // SAFETY: NULL (none) or, by this function's contract, a
        // NUL-terminated string valid for the call, read only here.
        let resources =
            (!resource_location.is_null()).then(|| unsafe { CStr::from_ptr(resource_location) });
        let logger = crate::instance::Logger::new(callbacks, name, boolean(logging_on));
        match Instance::<M>::instantiate(
            name,
            fmu_type == fmi2CoSimulation,
            guid,
            resources,
            logger,
            crate::model::Standard::Fmi2,
            crate::instance::Modes::default(),
        ) {
            Some(instance) => Box::into_raw(instance).cast::<c_void>(),
            None => core::ptr::null_mut(),
        }
    }));
    result.unwrap_or(core::ptr::null_mut())
}

/// `fmi2FreeInstance` (NULL: nothing to do).
///
/// # Safety
/// `c` is NULL or an instance of `M`, freed only once and not used after.
pub unsafe fn free_instance<M: Model>(c: fmi2Component) {
    if c.is_null() {
        return;
    }
    // SAFETY: `c` is non-NULL and, by this function's contract, the pointer
    // `instantiate` got from `Box::into_raw(Box<Instance<M>>)`, given back
    // once: ownership returns to the box, which frees it.
    let instance = unsafe { Box::from_raw(c.cast::<Instance<M>>()) };
    let _ = catch_unwind(AssertUnwindSafe(move || drop(instance)));
}

/// `fmi2SetDebugLogging`.
///
/// # Safety
/// FMI 2.0 arguments: `c` an *instance*, `categories` NULL or `n`
/// pointers, each NULL or a NUL-terminated string, valid for the call.
pub unsafe fn set_debug_logging<M: Model>(
    f: &'static str,
    c: fmi2Component,
    on: fmi2Boolean,
    n: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    let body = |inst: &mut Instance<M>| {
        // SAFETY: by this function's contract `categories` is NULL or `n`
        // string pointers valid for the call.
        let list = match unsafe { array(inst, f, "categories[]", categories, n) } {
            Ok(l) => l,
            Err(s) => return s,
        };
        let mut names = Vec::with_capacity(n);
        for &p in list {
            if p.is_null() {
                return inst.fail(f, "a category name is NULL");
            }
            // SAFETY: non-NULL and, by this function's contract, a
            // NUL-terminated string valid for the call; the names are only
            // compared, and dropped before the call returns.
            names.push(unsafe { CStr::from_ptr(p) });
        }
        inst.set_debug_logging(boolean(on), &names)
    };
    // SAFETY: `c` satisfies `with`'s contract, this function's own.
    unsafe { with::<M>(c, f, body) }
}

/// `fmi2SetupExperiment`.
///
/// # Safety
/// `c` an *instance*.
pub unsafe fn setup_experiment<M: Model>(
    c: fmi2Component,
    _tolerance_defined: fmi2Boolean,
    _tolerance: fmi2Real,
    start: fmi2Real,
    stop_defined: fmi2Boolean,
    stop: fmi2Real,
) -> fmi2Status {
    // SAFETY: `c` satisfies `with`'s contract, this function's own.
    unsafe {
        with::<M>(c, "fmi2SetupExperiment", |i| {
            i.setup_experiment(start, boolean(stop_defined).then_some(stop))
        })
    }
}

/// `fmi2EnterInitializationMode`.
///
/// # Safety
/// `c` an *instance*.
pub unsafe fn enter_initialization_mode<M: Model>(c: fmi2Component) -> fmi2Status {
    // SAFETY: `c` satisfies `with`'s contract, this function's own.
    unsafe {
        with::<M>(c, "fmi2EnterInitializationMode", |i| {
            i.enter_initialization_mode()
        })
    }
}

/// `fmi2ExitInitializationMode`.
///
/// # Safety
/// `c` an *instance*.
pub unsafe fn exit_initialization_mode<M: Model>(c: fmi2Component) -> fmi2Status {
    // SAFETY: `c` satisfies `with`'s contract, this function's own.
    unsafe {
        with::<M>(c, "fmi2ExitInitializationMode", |i| {
            i.exit_initialization_mode()
        })
    }
}

/// `fmi2Terminate`.
///
/// # Safety
/// `c` an *instance*.
pub unsafe fn terminate<M: Model>(c: fmi2Component) -> fmi2Status {
    // SAFETY: `c` satisfies `with`'s contract, this function's own.
    unsafe { with::<M>(c, "fmi2Terminate", |i| i.terminate()) }
}

/// `fmi2Reset`.
///
/// # Safety
/// `c` an *instance*.
pub unsafe fn reset<M: Model>(c: fmi2Component) -> fmi2Status {
    // SAFETY: `c` satisfies `with`'s contract, this function's own.
    unsafe { with::<M>(c, "fmi2Reset", |i| i.reset()) }
}

/// `fmi2GetReal`, `fmi2GetInteger`, `fmi2GetBoolean`.
///
/// # Safety
/// FMI 2.0 arguments: `c` an *instance*; `vr` (read) and `value`
/// (written) are NULL or hold `nvr` elements, do not overlap, and are valid
/// for the call.
pub unsafe fn get<M: Model, T>(
    c: fmi2Component,
    fname: &'static str,
    ty: Type,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut T,
    convert: fn(Value) -> T,
) -> fmi2Status {
    let body = |inst: &mut Instance<M>| {
        // SAFETY: by this function's contract `vr` is NULL or `nvr` value
        // references valid for the call.
        let vrs = match unsafe { array(inst, fname, "vr[]", vr, nvr) } {
            Ok(v) => v,
            Err(s) => return s,
        };
        // SAFETY: by this function's contract `value` is NULL or `nvr`
        // writable elements, apart from `vr`, valid for the call.
        let out = match unsafe { array_mut(inst, fname, "value[]", value, nvr) } {
            Ok(v) => v,
            Err(s) => return s,
        };
        inst.get(fname, ty, vrs, &mut |i, v| out[i] = convert(v))
    };
    // SAFETY: `c` satisfies `with`'s contract, this function's own.
    unsafe { with::<M>(c, fname, body) }
}

/// `fmi2SetReal`, `fmi2SetInteger`, `fmi2SetBoolean`.
///
/// # Safety
/// FMI 2.0 arguments: `c` an *instance*; `vr` and `value` are NULL or
/// hold `nvr` initialized elements, valid for the call.
pub unsafe fn set<M: Model, T: Copy>(
    c: fmi2Component,
    fname: &'static str,
    ty: Type,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const T,
    convert: fn(T) -> Value,
) -> fmi2Status {
    let body = |inst: &mut Instance<M>| {
        // SAFETY: by this function's contract `vr` is NULL or `nvr` value
        // references valid for the call.
        let vrs = match unsafe { array(inst, fname, "vr[]", vr, nvr) } {
            Ok(v) => v,
            Err(s) => return s,
        };
        // SAFETY: by this function's contract `value` is NULL or `nvr`
        // initialized values valid for the call.
        let vals = match unsafe { array(inst, fname, "value[]", value, nvr) } {
            Ok(v) => v,
            Err(s) => return s,
        };
        inst.set(fname, ty, vrs, &|i| convert(vals[i]))
    };
    // SAFETY: `c` satisfies `with`'s contract, this function's own.
    unsafe { with::<M>(c, fname, body) }
}

/// Real conversion for [`get`].
pub fn to_real(v: Value) -> fmi2Real {
    match v {
        Value::Real(x) => x,
        _ => f64::NAN,
    }
}

/// Integer conversion for [`get`].
pub fn to_integer(v: Value) -> fmi2Integer {
    match v {
        Value::Integer(x) => x,
        _ => 0,
    }
}

/// Boolean conversion for [`get`].
pub fn to_boolean(v: Value) -> fmi2Boolean {
    fmi_bool(matches!(v, Value::Boolean(true)))
}

/// Real conversion for [`set`].
pub fn from_real(v: fmi2Real) -> Value {
    Value::Real(v)
}

/// Integer conversion for [`set`].
pub fn from_integer(v: fmi2Integer) -> Value {
    Value::Integer(v)
}

/// Boolean conversion for [`set`].
pub fn from_boolean(v: fmi2Boolean) -> Value {
    Value::Boolean(boolean(v))
}

/// `fmi2GetString`, `fmi2SetString`: there are no String variables.
///
/// # Safety
/// FMI 2.0 arguments: `c` an *instance*, `vr` NULL or `nvr` elements
/// valid for the call (the values are never touched).
pub unsafe fn strings<M: Model>(
    c: fmi2Component,
    fname: &'static str,
    set: bool,
    vr: *const fmi2ValueReference,
    nvr: usize,
) -> fmi2Status {
    let body = |inst: &mut Instance<M>| {
        if !inst.allowed(fname, if set { mask::SET } else { mask::GET }) {
            return fmi2Error;
        }
        // SAFETY: by this function's contract `vr` is NULL or `nvr` value
        // references valid for the call.
        let vrs = match unsafe { array(inst, fname, "vr[]", vr, nvr) } {
            Ok(v) => v,
            Err(s) => return s,
        };
        match vrs.first() {
            None => fmi2OK,
            Some(vr) => inst.fail(
                fname,
                &format!("value reference {vr} is not a String variable (this FMU has none)"),
            ),
        }
    };
    // SAFETY: `c` satisfies `with`'s contract, this function's own.
    unsafe { with::<M>(c, fname, body) }
}

fn can_get_set<M: Model>(inst: &Instance<M>, fname: &str) -> bool {
    if inst.info().can_get_and_set_state {
        return inst.allowed(fname, mask::ANY);
    }
    inst.fail(
        fname,
        "this FMU cannot get and set its state (canGetAndSetFMUstate = false)",
    );
    false
}

fn can_serialize<M: Model>(inst: &Instance<M>, fname: &str) -> bool {
    if inst.info().can_serialize_state {
        return inst.allowed(fname, mask::ANY);
    }
    inst.fail(
        fname,
        "this FMU cannot serialize its state (canSerializeFMUstate = false)",
    );
    false
}

/// The snapshot behind an `fmi2FMUstate`, if it is one of this FMU's.
///
/// # Safety
/// `state` is NULL or an FMU state of `M` from this library (a
/// `Box<Snapshot<M>>` that [`store`] leaked), not freed, and not used by
/// anything else for `'a` (the FMI call).
unsafe fn snapshot<'a, M: Model>(
    inst: &Instance<M>,
    fname: &str,
    state: fmi2FMUstate,
) -> Result<&'a mut Snapshot<M>, fmi2Status> {
    if state.is_null() {
        return Err(inst.fail(fname, "FMUstate is NULL"));
    }
    // SAFETY: `state` is non-NULL and, by this function's contract, a live
    // `Snapshot<M>` from `store`'s `Box::into_raw`, used by nothing else
    // for the call. (The tag check below catches a state of another
    // instance type of this library; it cannot make a foreign pointer
    // sound, which the contract excludes.)
    let s = unsafe { &mut *state.cast::<Snapshot<M>>() };
    if inst.owns(s) {
        Ok(s)
    } else {
        Err(inst.fail(fname, "FMUstate does not belong to this FMU"))
    }
}

/// Stores `snap` in `*out`: in place when `*out` holds a previous state
/// (FMI 2.0 allows reuse), else in a new allocation.
///
/// # Safety
/// `out` is NULL or the importer's writable `fmi2FMUstate` variable, valid
/// for the call; `*out` is NULL or an FMU state of `M` as for [`snapshot`].
unsafe fn store<M: Model>(
    inst: &Instance<M>,
    fname: &str,
    out: *mut fmi2FMUstate,
    snap: Snapshot<M>,
) -> fmi2Status {
    if out.is_null() {
        return inst.fail(fname, "FMUstate* is NULL");
    }
    // SAFETY: `out` is non-NULL and, by this function's contract, the
    // importer's `fmi2FMUstate` variable, valid and ours for the call.
    let slot = unsafe { &mut *out };
    if slot.is_null() {
        *slot = Box::into_raw(Box::new(snap)).cast::<c_void>();
        return fmi2OK;
    }
    // SAFETY: `*slot` is non-NULL and, by this function's contract, a
    // previous FMU state of `M` that `snapshot` may borrow for the call.
    match unsafe { snapshot(inst, fname, *slot) } {
        Ok(previous) => {
            *previous = snap;
            fmi2OK
        }
        Err(s) => s,
    }
}

/// `fmi2GetFMUstate`.
///
/// # Safety
/// FMI 2.0 arguments: `c` an *instance*, `out` an `fmi2FMUstate*` holding NULL or an *FMU state*.
pub unsafe fn get_fmu_state<M: Model>(
    f: &'static str,
    c: fmi2Component,
    out: *mut fmi2FMUstate,
) -> fmi2Status {
    let body = |inst: &mut Instance<M>| {
        if !can_get_set(inst, f) {
            return fmi2Error;
        }
        let snap = inst.snapshot();
        // SAFETY: `out` satisfies `store`'s contract, this function's own.
        unsafe { store(inst, f, out, snap) }
    };
    // SAFETY: `c` satisfies `with`'s contract, this function's own.
    unsafe { with::<M>(c, f, body) }
}

/// `fmi2SetFMUstate`.
///
/// # Safety
/// FMI 2.0 arguments: `c` an *instance*, `state` an *FMU state*.
pub unsafe fn set_fmu_state<M: Model>(
    f: &'static str,
    c: fmi2Component,
    state: fmi2FMUstate,
) -> fmi2Status {
    let body = |inst: &mut Instance<M>| {
        if !can_get_set(inst, f) {
            return fmi2Error;
        }
        // SAFETY: `state` satisfies `snapshot`'s contract, this function's
        // own; the borrow ends with the clone.
        match unsafe { snapshot(inst, f, state) } {
            Ok(s) => {
                let s = s.clone();
                inst.restore(&s);
                fmi2OK
            }
            Err(status) => status,
        }
    };
    // SAFETY: `c` satisfies `with`'s contract, this function's own.
    unsafe { with::<M>(c, f, body) }
}

/// `fmi2FreeFMUstate` (`*state` NULL: nothing to do).
///
/// # Safety
/// FMI 2.0 arguments: `c` an *instance*; `state` NULL or the importer's
/// writable `fmi2FMUstate` variable, holding NULL or an FMU state of `M`
/// that is not used after it is freed.
pub unsafe fn free_fmu_state<M: Model>(
    f: &'static str,
    c: fmi2Component,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    let body = |inst: &mut Instance<M>| {
        if !can_get_set(inst, f) {
            return fmi2Error;
        }
        if state.is_null() {
            return inst.fail(f, "FMUstate* is NULL");
        }
        // SAFETY: `state` is non-NULL and, by this function's contract, the
        // importer's variable, valid and ours for the call.
        let slot = unsafe { &mut *state };
        if slot.is_null() {
            return fmi2OK;
        }
        // SAFETY: `*slot` is non-NULL: an FMU state of `M` by this
        // function's contract; the borrow ends at once.
        if let Err(s) = unsafe { snapshot(inst, f, *slot) } {
            return s;
        }
        // SAFETY: `*slot` is the pointer `store` got from
        // `Box::into_raw(Box<Snapshot<M>>)` (its tag is this FMU's, and the
        // contract says it is live), freed here once: the slot is cleared
        // and the importer does not use the state after freeing it.
        drop(unsafe { Box::from_raw(slot.cast::<Snapshot<M>>()) });
        *slot = core::ptr::null_mut();
        fmi2OK
    };
    // SAFETY: `c` satisfies `with`'s contract, this function's own.
    unsafe { with::<M>(c, f, body) }
}

/// `fmi2SerializedFMUstateSize`.
///
/// # Safety
/// FMI 2.0 arguments: `c` an *instance*, `state` an *FMU state*,
/// `size` NULL or a writable `size_t`, valid for the call.
pub unsafe fn serialized_size<M: Model>(
    f: &'static str,
    c: fmi2Component,
    state: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    let body = |inst: &mut Instance<M>| {
        if !can_serialize(inst, f) {
            return fmi2Error;
        }
        if size.is_null() {
            return inst.fail(f, "size is NULL");
        }
        // SAFETY: `state` satisfies `snapshot`'s contract, this function's
        // own.
        match unsafe { snapshot(inst, f, state) } {
            Ok(s) => {
                let n = inst.serialize(s).len();
                // SAFETY: `size` is non-NULL and, by this function's
                // contract, a writable `size_t` (`usize`) valid for the call.
                unsafe { *size = n };
                fmi2OK
            }
            Err(status) => status,
        }
    };
    // SAFETY: `c` satisfies `with`'s contract, this function's own.
    unsafe { with::<M>(c, f, body) }
}

/// `fmi2SerializeFMUstate`: `size` must be what
/// `fmi2SerializedFMUstateSize` returned.
///
/// # Safety
/// FMI 2.0 arguments: `c` an *instance*, `state` an *FMU state*,
/// `buffer` NULL or `size` writable bytes, valid for the call.
pub unsafe fn serialize<M: Model>(
    f: &'static str,
    c: fmi2Component,
    state: fmi2FMUstate,
    buffer: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    let body = |inst: &mut Instance<M>| {
        if !can_serialize(inst, f) {
            return fmi2Error;
        }
        // SAFETY: `state` satisfies `snapshot`'s contract, this function's
        // own.
        let bytes = match unsafe { snapshot(inst, f, state) } {
            Ok(s) => inst.serialize(s),
            Err(status) => return status,
        };
        if size != bytes.len() {
            return inst.fail(
                f,
                &format!(
                    "size is {size}, the serialized state has {} bytes",
                    bytes.len()
                ),
            );
        }
        // SAFETY: by this function's contract `buffer` is NULL or `size`
        // writable bytes, ours for the call.
        match unsafe { array_mut(inst, f, "serializedState", buffer, size) } {
            Ok(out) => {
                for (o, b) in out.iter_mut().zip(&bytes) {
                    *o = *b as fmi2Byte;
                }
                fmi2OK
            }
            Err(status) => status,
        }
    };
    // SAFETY: `c` satisfies `with`'s contract, this function's own.
    unsafe { with::<M>(c, f, body) }
}

/// `fmi2DeSerializeFMUstate`.
///
/// # Safety
/// FMI 2.0 arguments: `c` an *instance*, `buffer` NULL or `size` bytes
/// valid for the call, `out` an `fmi2FMUstate*` holding NULL or an *FMU state*.
pub unsafe fn deserialize<M: Model>(
    f: &'static str,
    c: fmi2Component,
    buffer: *const fmi2Byte,
    size: usize,
    out: *mut fmi2FMUstate,
) -> fmi2Status {
    let body = |inst: &mut Instance<M>| {
        if !can_serialize(inst, f) {
            return fmi2Error;
        }
        // SAFETY: by this function's contract `buffer` is NULL or `size`
        // bytes valid for the call; `fmi2Byte` is a C `char`, of the size
        // and alignment of `u8`, and every bit pattern is a valid `u8`.
        let bytes = match unsafe { array(inst, f, "serializedState", buffer.cast::<u8>(), size) } {
            Ok(b) => b,
            Err(status) => return status,
        };
        match inst.deserialize(bytes) {
            // SAFETY: `out` satisfies `store`'s contract, this function's
            // own.
            Ok(snap) => unsafe { store(inst, f, out, snap) },
            Err(e) => inst.fail(f, &e),
        }
    };
    // SAFETY: `c` satisfies `with`'s contract, this function's own.
    unsafe { with::<M>(c, f, body) }
}

/// Functions this FMU does not support: the call sequence is checked, then
/// `fmi2Error` with the capability flag that says why.
///
/// # Safety
/// `c` an *instance*.
pub unsafe fn unsupported<M: Model>(
    c: fmi2Component,
    fname: &'static str,
    allowed: u8,
    why: &'static str,
) -> fmi2Status {
    // SAFETY: `c` satisfies `with`'s contract, this function's own.
    unsafe {
        with::<M>(c, fname, |inst| {
            if inst.allowed(fname, allowed) {
                inst.fail(fname, why)
            } else {
                fmi2Error
            }
        })
    }
}

/// `fmi2DoStep`.
///
/// # Safety
/// `c` an *instance*.
pub unsafe fn do_step<M: Model>(
    c: fmi2Component,
    t: fmi2Real,
    h: fmi2Real,
    _no_set_prior: fmi2Boolean,
) -> fmi2Status {
    // SAFETY: `c` satisfies `with`'s contract, this function's own.
    unsafe { with::<M>(c, "fmi2DoStep", |i| i.do_step(t, h)) }
}

/// `fmi2CancelStep`: never a step to cancel.
///
/// # Safety
/// `c` an *instance*.
pub unsafe fn cancel_step<M: Model>(c: fmi2Component) -> fmi2Status {
    const F: &str = "fmi2CancelStep";
    // SAFETY: `c` satisfies `with`'s contract, this function's own.
    unsafe {
        with::<M>(c, F, |inst| {
            inst.fail(F, "no step to cancel: fmi2DoStep never returns fmi2Pending (canRunAsynchronuously = false)")
        })
    }
}

/// `fmi2Get…Status`.
///
/// # Safety
/// FMI 2.0 arguments: `c` an *instance*, `value` NULL or a writable `T`
/// valid for the call.
pub unsafe fn get_status<M: Model, T>(
    c: fmi2Component,
    fname: &'static str,
    kind: fmi2StatusKind,
    value: *mut T,
    convert: fn(Value) -> T,
) -> fmi2Status {
    let body = |inst: &mut Instance<M>| {
        if value.is_null() {
            return inst.fail(fname, "value is NULL");
        }
        match inst.status(fname, kind) {
            Ok(v) => {
                // SAFETY: `value` is non-NULL and, by this function's
                // contract, a writable `T` valid for the call (a C number
                // or pointer: the old value needs no drop).
                unsafe { value.write(convert(v)) };
                fmi2OK
            }
            Err(s) => s,
        }
    };
    // SAFETY: `c` satisfies `with`'s contract, this function's own.
    unsafe { with::<M>(c, fname, body) }
}

/// Status conversion for `fmi2GetStatus` (never called with a value).
pub fn to_status(_: Value) -> fmi2Status {
    fmi2OK
}

/// String conversion for `fmi2GetStringStatus` (never called with a value).
pub fn to_string_status(_: Value) -> fmi2String {
    core::ptr::null()
}

/// Defines every FMI 2.0 co-simulation function for the [`Model`] type
/// `$model`, `#[no_mangle]`, each checked at compile time against its
/// `fmi2…TYPE` from the headers (`const _: fmi2DoStepTYPE =
/// Some(fmi2DoStep);`), and every FMI 3.0 function
/// ([`export_fmu3!`](crate::export_fmu3)): one binary serves both
/// versions. Expand it once, in a `cdylib` crate.
#[macro_export]
macro_rules! export_fmu {
    ($model:ty) => {
        #[allow(unused_imports)]
        use $crate::fmi2::{
            fmi2Boolean, fmi2Byte, fmi2CallbackFunctions, fmi2Component, fmi2FMUstate, fmi2Integer, fmi2Real,
            fmi2Status, fmi2StatusKind, fmi2String, fmi2Type, fmi2ValueReference,
        };
        use $crate::export as ex;
        use $crate::variables::Type as Ty;

        /// FMI 2.0 `fmi2GetTypesPlatform`.
        #[no_mangle]
        pub extern "C" fn fmi2GetTypesPlatform() -> *const ::std::ffi::c_char {
            ex::get_types_platform()
        }
        const _: $crate::fmi2::fmi2GetTypesPlatformTYPE = Some(fmi2GetTypesPlatform);

        /// FMI 2.0 `fmi2GetVersion`.
        #[no_mangle]
        pub extern "C" fn fmi2GetVersion() -> *const ::std::ffi::c_char {
            ex::get_version()
        }
        const _: $crate::fmi2::fmi2GetVersionTYPE = Some(fmi2GetVersion);

        /// FMI 2.0 `fmi2SetDebugLogging`.
        ///
        /// # Safety
        /// FMI 2.0 arguments; `c` from `fmi2Instantiate`.
        #[no_mangle]
        pub unsafe extern "C" fn fmi2SetDebugLogging(c: fmi2Component, on: fmi2Boolean, n: usize, categories: *const fmi2String) -> fmi2Status {
            // SAFETY: the importer's arguments, passed on unchanged: this
            // function's contract (FMI 2.0) is `ex::set_debug_logging`'s.
            unsafe { ex::set_debug_logging::<$model>("fmi2SetDebugLogging", c, on, n, categories) }
        }
        const _: $crate::fmi2::fmi2SetDebugLoggingTYPE = Some(fmi2SetDebugLogging);

        /// FMI 2.0 `fmi2Instantiate`.
        ///
        /// # Safety
        /// FMI 2.0 arguments.
        #[no_mangle]
        pub unsafe extern "C" fn fmi2Instantiate(
            name: fmi2String,
            fmu_type: fmi2Type,
            guid: fmi2String,
            resources: fmi2String,
            functions: *const fmi2CallbackFunctions,
            visible: fmi2Boolean,
            logging_on: fmi2Boolean,
        ) -> fmi2Component {
            // SAFETY: the importer's arguments, passed on unchanged: this
            // function's contract (FMI 2.0) is `ex::instantiate`'s.
            unsafe { ex::instantiate::<$model>(name, fmu_type, guid, resources, functions, visible, logging_on) }
        }
        const _: $crate::fmi2::fmi2InstantiateTYPE = Some(fmi2Instantiate);

        /// FMI 2.0 `fmi2FreeInstance`.
        ///
        /// # Safety
        /// `c` from `fmi2Instantiate`, freed once.
        #[no_mangle]
        pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
            // SAFETY: the importer's arguments, passed on unchanged: this
            // function's contract (FMI 2.0) is `ex::free_instance`'s.
            unsafe { ex::free_instance::<$model>(c) }
        }
        const _: $crate::fmi2::fmi2FreeInstanceTYPE = Some(fmi2FreeInstance);

        /// FMI 2.0 `fmi2SetupExperiment`.
        ///
        /// # Safety
        /// `c` from `fmi2Instantiate`.
        #[no_mangle]
        pub unsafe extern "C" fn fmi2SetupExperiment(
            c: fmi2Component,
            tolerance_defined: fmi2Boolean,
            tolerance: fmi2Real,
            start: fmi2Real,
            stop_defined: fmi2Boolean,
            stop: fmi2Real,
        ) -> fmi2Status {
            // SAFETY: the importer's arguments, passed on unchanged: this
            // function's contract (FMI 2.0) is `ex::setup_experiment`'s.
            unsafe { ex::setup_experiment::<$model>(c, tolerance_defined, tolerance, start, stop_defined, stop) }
        }
        const _: $crate::fmi2::fmi2SetupExperimentTYPE = Some(fmi2SetupExperiment);

        /// FMI 2.0 `fmi2EnterInitializationMode`.
        ///
        /// # Safety
        /// `c` from `fmi2Instantiate`.
        #[no_mangle]
        pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
            // SAFETY: the importer's arguments, passed on unchanged: this
            // function's contract (FMI 2.0) is `ex::enter_initialization_mode`'s.
            unsafe { ex::enter_initialization_mode::<$model>(c) }
        }
        const _: $crate::fmi2::fmi2EnterInitializationModeTYPE = Some(fmi2EnterInitializationMode);

        /// FMI 2.0 `fmi2ExitInitializationMode`.
        ///
        /// # Safety
        /// `c` from `fmi2Instantiate`.
        #[no_mangle]
        pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
            // SAFETY: the importer's arguments, passed on unchanged: this
            // function's contract (FMI 2.0) is `ex::exit_initialization_mode`'s.
            unsafe { ex::exit_initialization_mode::<$model>(c) }
        }
        const _: $crate::fmi2::fmi2ExitInitializationModeTYPE = Some(fmi2ExitInitializationMode);

        /// FMI 2.0 `fmi2Terminate`.
        ///
        /// # Safety
        /// `c` from `fmi2Instantiate`.
        #[no_mangle]
        pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
            // SAFETY: the importer's arguments, passed on unchanged: this
            // function's contract (FMI 2.0) is `ex::terminate`'s.
            unsafe { ex::terminate::<$model>(c) }
        }
        const _: $crate::fmi2::fmi2TerminateTYPE = Some(fmi2Terminate);

        /// FMI 2.0 `fmi2Reset`.
        ///
        /// # Safety
        /// `c` from `fmi2Instantiate`.
        #[no_mangle]
        pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
            // SAFETY: the importer's arguments, passed on unchanged: this
            // function's contract (FMI 2.0) is `ex::reset`'s.
            unsafe { ex::reset::<$model>(c) }
        }
        const _: $crate::fmi2::fmi2ResetTYPE = Some(fmi2Reset);

        /// FMI 2.0 `fmi2GetReal`.
        ///
        /// # Safety
        /// FMI 2.0 arguments: `vr` and `value` hold `nvr` elements.
        #[no_mangle]
        pub unsafe extern "C" fn fmi2GetReal(c: fmi2Component, vr: *const fmi2ValueReference, nvr: usize, value: *mut fmi2Real) -> fmi2Status {
            // SAFETY: the importer's arguments, passed on unchanged: this
            // function's contract (FMI 2.0) is `ex::get`'s.
            unsafe { ex::get::<$model, _>(c, "fmi2GetReal", Ty::Real, vr, nvr, value, ex::to_real) }
        }
        const _: $crate::fmi2::fmi2GetRealTYPE = Some(fmi2GetReal);

        /// FMI 2.0 `fmi2GetInteger`.
        ///
        /// # Safety
        /// FMI 2.0 arguments: `vr` and `value` hold `nvr` elements.
        #[no_mangle]
        pub unsafe extern "C" fn fmi2GetInteger(c: fmi2Component, vr: *const fmi2ValueReference, nvr: usize, value: *mut fmi2Integer) -> fmi2Status {
            // SAFETY: the importer's arguments, passed on unchanged: this
            // function's contract (FMI 2.0) is `ex::get`'s.
            unsafe { ex::get::<$model, _>(c, "fmi2GetInteger", Ty::Integer, vr, nvr, value, ex::to_integer) }
        }
        const _: $crate::fmi2::fmi2GetIntegerTYPE = Some(fmi2GetInteger);

        /// FMI 2.0 `fmi2GetBoolean`.
        ///
        /// # Safety
        /// FMI 2.0 arguments: `vr` and `value` hold `nvr` elements.
        #[no_mangle]
        pub unsafe extern "C" fn fmi2GetBoolean(c: fmi2Component, vr: *const fmi2ValueReference, nvr: usize, value: *mut fmi2Boolean) -> fmi2Status {
            // SAFETY: the importer's arguments, passed on unchanged: this
            // function's contract (FMI 2.0) is `ex::get`'s.
            unsafe { ex::get::<$model, _>(c, "fmi2GetBoolean", Ty::Boolean, vr, nvr, value, ex::to_boolean) }
        }
        const _: $crate::fmi2::fmi2GetBooleanTYPE = Some(fmi2GetBoolean);

        /// FMI 2.0 `fmi2GetString` (there are no String variables).
        ///
        /// # Safety
        /// FMI 2.0 arguments: `vr` and `value` hold `nvr` elements.
        #[no_mangle]
        pub unsafe extern "C" fn fmi2GetString(c: fmi2Component, vr: *const fmi2ValueReference, nvr: usize, _value: *mut fmi2String) -> fmi2Status {
            // SAFETY: the importer's arguments, passed on unchanged: this
            // function's contract (FMI 2.0) is `ex::strings`'s.
            unsafe { ex::strings::<$model>(c, "fmi2GetString", false, vr, nvr) }
        }
        const _: $crate::fmi2::fmi2GetStringTYPE = Some(fmi2GetString);

        /// FMI 2.0 `fmi2SetReal`.
        ///
        /// # Safety
        /// FMI 2.0 arguments: `vr` and `value` hold `nvr` elements.
        #[no_mangle]
        pub unsafe extern "C" fn fmi2SetReal(c: fmi2Component, vr: *const fmi2ValueReference, nvr: usize, value: *const fmi2Real) -> fmi2Status {
            // SAFETY: the importer's arguments, passed on unchanged: this
            // function's contract (FMI 2.0) is `ex::set`'s.
            unsafe { ex::set::<$model, _>(c, "fmi2SetReal", Ty::Real, vr, nvr, value, ex::from_real) }
        }
        const _: $crate::fmi2::fmi2SetRealTYPE = Some(fmi2SetReal);

        /// FMI 2.0 `fmi2SetInteger`.
        ///
        /// # Safety
        /// FMI 2.0 arguments: `vr` and `value` hold `nvr` elements.
        #[no_mangle]
        pub unsafe extern "C" fn fmi2SetInteger(c: fmi2Component, vr: *const fmi2ValueReference, nvr: usize, value: *const fmi2Integer) -> fmi2Status {
            // SAFETY: the importer's arguments, passed on unchanged: this
            // function's contract (FMI 2.0) is `ex::set`'s.
            unsafe { ex::set::<$model, _>(c, "fmi2SetInteger", Ty::Integer, vr, nvr, value, ex::from_integer) }
        }
        const _: $crate::fmi2::fmi2SetIntegerTYPE = Some(fmi2SetInteger);

        /// FMI 2.0 `fmi2SetBoolean`.
        ///
        /// # Safety
        /// FMI 2.0 arguments: `vr` and `value` hold `nvr` elements.
        #[no_mangle]
        pub unsafe extern "C" fn fmi2SetBoolean(c: fmi2Component, vr: *const fmi2ValueReference, nvr: usize, value: *const fmi2Boolean) -> fmi2Status {
            // SAFETY: the importer's arguments, passed on unchanged: this
            // function's contract (FMI 2.0) is `ex::set`'s.
            unsafe { ex::set::<$model, _>(c, "fmi2SetBoolean", Ty::Boolean, vr, nvr, value, ex::from_boolean) }
        }
        const _: $crate::fmi2::fmi2SetBooleanTYPE = Some(fmi2SetBoolean);

        /// FMI 2.0 `fmi2SetString` (there are no String variables).
        ///
        /// # Safety
        /// FMI 2.0 arguments: `vr` and `value` hold `nvr` elements.
        #[no_mangle]
        pub unsafe extern "C" fn fmi2SetString(c: fmi2Component, vr: *const fmi2ValueReference, nvr: usize, _value: *const fmi2String) -> fmi2Status {
            // SAFETY: the importer's arguments, passed on unchanged: this
            // function's contract (FMI 2.0) is `ex::strings`'s.
            unsafe { ex::strings::<$model>(c, "fmi2SetString", true, vr, nvr) }
        }
        const _: $crate::fmi2::fmi2SetStringTYPE = Some(fmi2SetString);

        /// FMI 2.0 `fmi2GetFMUstate`.
        ///
        /// # Safety
        /// FMI 2.0 arguments.
        #[no_mangle]
        pub unsafe extern "C" fn fmi2GetFMUstate(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
            // SAFETY: the importer's arguments, passed on unchanged: this
            // function's contract (FMI 2.0) is `ex::get_fmu_state`'s.
            unsafe { ex::get_fmu_state::<$model>("fmi2GetFMUstate", c, state) }
        }
        const _: $crate::fmi2::fmi2GetFMUstateTYPE = Some(fmi2GetFMUstate);

        /// FMI 2.0 `fmi2SetFMUstate`.
        ///
        /// # Safety
        /// FMI 2.0 arguments.
        #[no_mangle]
        pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
            // SAFETY: the importer's arguments, passed on unchanged: this
            // function's contract (FMI 2.0) is `ex::set_fmu_state`'s.
            unsafe { ex::set_fmu_state::<$model>("fmi2SetFMUstate", c, state) }
        }
        const _: $crate::fmi2::fmi2SetFMUstateTYPE = Some(fmi2SetFMUstate);

        /// FMI 2.0 `fmi2FreeFMUstate`.
        ///
        /// # Safety
        /// FMI 2.0 arguments.
        #[no_mangle]
        pub unsafe extern "C" fn fmi2FreeFMUstate(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
            // SAFETY: the importer's arguments, passed on unchanged: this
            // function's contract (FMI 2.0) is `ex::free_fmu_state`'s.
            unsafe { ex::free_fmu_state::<$model>("fmi2FreeFMUstate", c, state) }
        }
        const _: $crate::fmi2::fmi2FreeFMUstateTYPE = Some(fmi2FreeFMUstate);

        /// FMI 2.0 `fmi2SerializedFMUstateSize`.
        ///
        /// # Safety
        /// FMI 2.0 arguments.
        #[no_mangle]
        pub unsafe extern "C" fn fmi2SerializedFMUstateSize(c: fmi2Component, state: fmi2FMUstate, size: *mut usize) -> fmi2Status {
            // SAFETY: the importer's arguments, passed on unchanged: this
            // function's contract (FMI 2.0) is `ex::serialized_size`'s.
            unsafe { ex::serialized_size::<$model>("fmi2SerializedFMUstateSize", c, state, size) }
        }
        const _: $crate::fmi2::fmi2SerializedFMUstateSizeTYPE = Some(fmi2SerializedFMUstateSize);

        /// FMI 2.0 `fmi2SerializeFMUstate`.
        ///
        /// # Safety
        /// FMI 2.0 arguments: `buffer` holds `size` bytes.
        #[no_mangle]
        pub unsafe extern "C" fn fmi2SerializeFMUstate(c: fmi2Component, state: fmi2FMUstate, buffer: *mut fmi2Byte, size: usize) -> fmi2Status {
            // SAFETY: the importer's arguments, passed on unchanged: this
            // function's contract (FMI 2.0) is `ex::serialize`'s.
            unsafe { ex::serialize::<$model>("fmi2SerializeFMUstate", c, state, buffer, size) }
        }
        const _: $crate::fmi2::fmi2SerializeFMUstateTYPE = Some(fmi2SerializeFMUstate);

        /// FMI 2.0 `fmi2DeSerializeFMUstate`.
        ///
        /// # Safety
        /// FMI 2.0 arguments: `buffer` holds `size` bytes.
        #[no_mangle]
        pub unsafe extern "C" fn fmi2DeSerializeFMUstate(c: fmi2Component, buffer: *const fmi2Byte, size: usize, state: *mut fmi2FMUstate) -> fmi2Status {
            // SAFETY: the importer's arguments, passed on unchanged: this
            // function's contract (FMI 2.0) is `ex::deserialize`'s.
            unsafe { ex::deserialize::<$model>("fmi2DeSerializeFMUstate", c, buffer, size, state) }
        }
        const _: $crate::fmi2::fmi2DeSerializeFMUstateTYPE = Some(fmi2DeSerializeFMUstate);

        /// FMI 2.0 `fmi2GetDirectionalDerivative` (not provided).
        ///
        /// # Safety
        /// `c` from `fmi2Instantiate`.
        #[no_mangle]
        pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
            c: fmi2Component,
            _unknown: *const fmi2ValueReference,
            _n_unknown: usize,
            _known: *const fmi2ValueReference,
            _n_known: usize,
            _dv_known: *const fmi2Real,
            _dv_unknown: *mut fmi2Real,
        ) -> fmi2Status {
            // SAFETY: the importer's arguments, passed on unchanged: this
            // function's contract (FMI 2.0) is `ex::unsupported`'s.
            unsafe {
                ex::unsupported::<$model>(
                    c,
                    "fmi2GetDirectionalDerivative",
                    $crate::instance::mask::GET,
                    "directional derivatives are not provided (providesDirectionalDerivative = false)",
                )
            }
        }
        const _: $crate::fmi2::fmi2GetDirectionalDerivativeTYPE = Some(fmi2GetDirectionalDerivative);

        /// FMI 2.0 `fmi2SetRealInputDerivatives` (inputs are not interpolated).
        ///
        /// # Safety
        /// `c` from `fmi2Instantiate`.
        #[no_mangle]
        pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
            c: fmi2Component,
            _vr: *const fmi2ValueReference,
            _nvr: usize,
            _order: *const fmi2Integer,
            _value: *const fmi2Real,
        ) -> fmi2Status {
            // SAFETY: the importer's arguments, passed on unchanged: this
            // function's contract (FMI 2.0) is `ex::unsupported`'s.
            unsafe {
                ex::unsupported::<$model>(
                    c,
                    "fmi2SetRealInputDerivatives",
                    $crate::instance::mask::SET,
                    "inputs are held constant over a step (canInterpolateInputs = false)",
                )
            }
        }
        const _: $crate::fmi2::fmi2SetRealInputDerivativesTYPE = Some(fmi2SetRealInputDerivatives);

        /// FMI 2.0 `fmi2GetRealOutputDerivatives` (not provided).
        ///
        /// # Safety
        /// `c` from `fmi2Instantiate`.
        #[no_mangle]
        pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
            c: fmi2Component,
            _vr: *const fmi2ValueReference,
            _nvr: usize,
            _order: *const fmi2Integer,
            _value: *mut fmi2Real,
        ) -> fmi2Status {
            // SAFETY: the importer's arguments, passed on unchanged: this
            // function's contract (FMI 2.0) is `ex::unsupported`'s.
            unsafe {
                ex::unsupported::<$model>(
                    c,
                    "fmi2GetRealOutputDerivatives",
                    $crate::instance::mask::OUTPUT_DERIVATIVES,
                    "output derivatives are not provided (maxOutputDerivativeOrder = 0)",
                )
            }
        }
        const _: $crate::fmi2::fmi2GetRealOutputDerivativesTYPE = Some(fmi2GetRealOutputDerivatives);

        /// FMI 2.0 `fmi2DoStep`.
        ///
        /// # Safety
        /// `c` from `fmi2Instantiate`.
        #[no_mangle]
        pub unsafe extern "C" fn fmi2DoStep(c: fmi2Component, t: fmi2Real, h: fmi2Real, no_set_prior: fmi2Boolean) -> fmi2Status {
            // SAFETY: the importer's arguments, passed on unchanged: this
            // function's contract (FMI 2.0) is `ex::do_step`'s.
            unsafe { ex::do_step::<$model>(c, t, h, no_set_prior) }
        }
        const _: $crate::fmi2::fmi2DoStepTYPE = Some(fmi2DoStep);

        /// FMI 2.0 `fmi2CancelStep` (steps are synchronous).
        ///
        /// # Safety
        /// `c` from `fmi2Instantiate`.
        #[no_mangle]
        pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
            // SAFETY: the importer's arguments, passed on unchanged: this
            // function's contract (FMI 2.0) is `ex::cancel_step`'s.
            unsafe { ex::cancel_step::<$model>(c) }
        }
        const _: $crate::fmi2::fmi2CancelStepTYPE = Some(fmi2CancelStep);

        /// FMI 2.0 `fmi2GetStatus`.
        ///
        /// # Safety
        /// FMI 2.0 arguments.
        #[no_mangle]
        pub unsafe extern "C" fn fmi2GetStatus(c: fmi2Component, kind: fmi2StatusKind, value: *mut fmi2Status) -> fmi2Status {
            // SAFETY: the importer's arguments, passed on unchanged: this
            // function's contract (FMI 2.0) is `ex::get_status`'s.
            unsafe { ex::get_status::<$model, _>(c, "fmi2GetStatus", kind, value, ex::to_status) }
        }
        const _: $crate::fmi2::fmi2GetStatusTYPE = Some(fmi2GetStatus);

        /// FMI 2.0 `fmi2GetRealStatus` (`fmi2LastSuccessfulTime`).
        ///
        /// # Safety
        /// FMI 2.0 arguments.
        #[no_mangle]
        pub unsafe extern "C" fn fmi2GetRealStatus(c: fmi2Component, kind: fmi2StatusKind, value: *mut fmi2Real) -> fmi2Status {
            // SAFETY: the importer's arguments, passed on unchanged: this
            // function's contract (FMI 2.0) is `ex::get_status`'s.
            unsafe { ex::get_status::<$model, _>(c, "fmi2GetRealStatus", kind, value, ex::to_real) }
        }
        const _: $crate::fmi2::fmi2GetRealStatusTYPE = Some(fmi2GetRealStatus);

        /// FMI 2.0 `fmi2GetIntegerStatus`.
        ///
        /// # Safety
        /// FMI 2.0 arguments.
        #[no_mangle]
        pub unsafe extern "C" fn fmi2GetIntegerStatus(c: fmi2Component, kind: fmi2StatusKind, value: *mut fmi2Integer) -> fmi2Status {
            // SAFETY: the importer's arguments, passed on unchanged: this
            // function's contract (FMI 2.0) is `ex::get_status`'s.
            unsafe { ex::get_status::<$model, _>(c, "fmi2GetIntegerStatus", kind, value, ex::to_integer) }
        }
        const _: $crate::fmi2::fmi2GetIntegerStatusTYPE = Some(fmi2GetIntegerStatus);

        /// FMI 2.0 `fmi2GetBooleanStatus` (`fmi2Terminated`: always false).
        ///
        /// # Safety
        /// FMI 2.0 arguments.
        #[no_mangle]
        pub unsafe extern "C" fn fmi2GetBooleanStatus(c: fmi2Component, kind: fmi2StatusKind, value: *mut fmi2Boolean) -> fmi2Status {
            // SAFETY: the importer's arguments, passed on unchanged: this
            // function's contract (FMI 2.0) is `ex::get_status`'s.
            unsafe { ex::get_status::<$model, _>(c, "fmi2GetBooleanStatus", kind, value, ex::to_boolean) }
        }
        const _: $crate::fmi2::fmi2GetBooleanStatusTYPE = Some(fmi2GetBooleanStatus);

        /// FMI 2.0 `fmi2GetStringStatus`.
        ///
        /// # Safety
        /// FMI 2.0 arguments.
        #[no_mangle]
        pub unsafe extern "C" fn fmi2GetStringStatus(c: fmi2Component, kind: fmi2StatusKind, value: *mut fmi2String) -> fmi2Status {
            // SAFETY: the importer's arguments, passed on unchanged: this
            // function's contract (FMI 2.0) is `ex::get_status`'s.
            unsafe { ex::get_status::<$model, _>(c, "fmi2GetStringStatus", kind, value, ex::to_string_status) }
        }
        const _: $crate::fmi2::fmi2GetStringStatusTYPE = Some(fmi2GetStringStatus);

        $crate::export_fmu3!($model);
    };
}
