//! The `extern "C"` layer of FMI 3.0: raw arguments to [`Instance`] calls,
//! as [`crate::export`] is for FMI 2.0 (the same NULL and array checks, the
//! same `catch_unwind` boundary, the same [`Instance`] and models).
//!
//! [`export_fmu3!`](crate::export_fmu3) defines every FMI 3.0 function of
//! the headers ([`FUNCTIONS`]: the common and co-simulation ones, and the
//! model-exchange and scheduled-execution ones, which refuse), each checked
//! at compile time against its `fmi3…TYPE`. `export_fmu!` expands it too,
//! so one binary serves an FMU's 2.0 and 3.0 descriptions.
//!
//! `fmi3Status` and `fmi2Status` are the same C type with the same values
//! (`OK` 0 … `Fatal` 4), so the instance's statuses pass unchanged.
//!
//! # Safety contract
//!
//! As [`crate::export`]'s, for FMI 3.0: *instance* (an `fmi3Instance` from
//! [`instantiate_co_simulation`], not freed, one call at a time), *arrays*
//! (`valueReferences[nValueReferences]`, `values[nValues]`, NULL or that
//! many elements), *FMU states*, *strings*, and every `fmi3Boolean*` /
//! `fmi3Float64*` output NULL or writable.

use std::ffi::{c_char, c_void, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};

use crate::export::{array, array_mut, with};
use crate::fmi2::{fmi2OK, fmi2Status};
use crate::fmi3::*;
use crate::instance::{Instance, Logger, Modes};
use crate::model::{Model, Standard};
use crate::variables::Value;
use crate::view::Type3;

/// Every FMI 3.0 function of the headers, as exported by each FMU.
pub const FUNCTIONS: [&str; 75] = [
    "fmi3GetVersion",
    "fmi3SetDebugLogging",
    "fmi3InstantiateModelExchange",
    "fmi3InstantiateCoSimulation",
    "fmi3InstantiateScheduledExecution",
    "fmi3FreeInstance",
    "fmi3EnterInitializationMode",
    "fmi3ExitInitializationMode",
    "fmi3EnterEventMode",
    "fmi3Terminate",
    "fmi3Reset",
    "fmi3GetFloat32",
    "fmi3GetFloat64",
    "fmi3GetInt8",
    "fmi3GetUInt8",
    "fmi3GetInt16",
    "fmi3GetUInt16",
    "fmi3GetInt32",
    "fmi3GetUInt32",
    "fmi3GetInt64",
    "fmi3GetUInt64",
    "fmi3GetBoolean",
    "fmi3GetString",
    "fmi3GetBinary",
    "fmi3GetClock",
    "fmi3SetFloat32",
    "fmi3SetFloat64",
    "fmi3SetInt8",
    "fmi3SetUInt8",
    "fmi3SetInt16",
    "fmi3SetUInt16",
    "fmi3SetInt32",
    "fmi3SetUInt32",
    "fmi3SetInt64",
    "fmi3SetUInt64",
    "fmi3SetBoolean",
    "fmi3SetString",
    "fmi3SetBinary",
    "fmi3SetClock",
    "fmi3GetNumberOfVariableDependencies",
    "fmi3GetVariableDependencies",
    "fmi3GetFMUState",
    "fmi3SetFMUState",
    "fmi3FreeFMUState",
    "fmi3SerializedFMUStateSize",
    "fmi3SerializeFMUState",
    "fmi3DeserializeFMUState",
    "fmi3GetDirectionalDerivative",
    "fmi3GetAdjointDerivative",
    "fmi3EnterConfigurationMode",
    "fmi3ExitConfigurationMode",
    "fmi3GetIntervalDecimal",
    "fmi3GetIntervalFraction",
    "fmi3GetShiftDecimal",
    "fmi3GetShiftFraction",
    "fmi3SetIntervalDecimal",
    "fmi3SetIntervalFraction",
    "fmi3SetShiftDecimal",
    "fmi3SetShiftFraction",
    "fmi3EvaluateDiscreteStates",
    "fmi3UpdateDiscreteStates",
    "fmi3EnterContinuousTimeMode",
    "fmi3CompletedIntegratorStep",
    "fmi3SetTime",
    "fmi3SetContinuousStates",
    "fmi3GetContinuousStateDerivatives",
    "fmi3GetEventIndicators",
    "fmi3GetContinuousStates",
    "fmi3GetNominalsOfContinuousStates",
    "fmi3GetNumberOfEventIndicators",
    "fmi3GetNumberOfContinuousStates",
    "fmi3EnterStepMode",
    "fmi3GetOutputDerivatives",
    "fmi3DoStep",
    "fmi3ActivateModelPartition",
];

/// `fmi3GetVersion`: the header's `fmi3Version`.
pub fn get_version() -> *const c_char {
    catch_unwind(|| fmi3Version.as_ptr().cast()).unwrap_or(core::ptr::null())
}

/// `fmi3InstantiateCoSimulation`. Intermediate updates are not provided
/// (`providesIntermediateUpdate = false`): a request for intermediate
/// variables is refused.
///
/// # Safety
/// FMI 3.0 arguments: `name`, `token`, `resource_path` NULL or
/// NUL-terminated strings, the
/// intermediate-variable array NULL or `n_required` elements, `log` NULL or
/// the importer's callback, all valid for the call (`log` and `env` for the
/// instance's life).
#[allow(clippy::too_many_arguments)]
pub unsafe fn instantiate_co_simulation<M: Model>(
    name: fmi3String,
    token: fmi3String,
    resource_path: fmi3String,
    _visible: fmi3Boolean,
    logging_on: fmi3Boolean,
    event_mode_used: fmi3Boolean,
    early_return_allowed: fmi3Boolean,
    _required: *const fmi3ValueReference,
    n_required: usize,
    env: fmi3InstanceEnvironment,
    log: fmi3LogMessageCallback,
    _intermediate_update: fmi3IntermediateUpdateCallback,
) -> fmi3Instance {
    const F: &str = "fmi3InstantiateCoSimulation";
    let result = catch_unwind(AssertUnwindSafe(|| {
        let refuse = |message: &str| {
            Logger::new3(log, env, c"?", true).error(&format!("{F}: {message}"));
            core::ptr::null_mut()
        };
        if name.is_null() {
            return refuse("instanceName is NULL");
        }
        if token.is_null() {
            return refuse("instantiationToken is NULL");
        }
        if n_required > 0 {
            return refuse(&format!(
                "{n_required} required intermediate variables: this FMU provides no intermediate updates (providesIntermediateUpdate = false)"
            ));
        }
        // SAFETY: both non-NULL and, by this function's contract,
        // NUL-terminated strings valid for the call; the instance copies
        // the name and only compares the token.
        let (name, token) = unsafe { (CStr::from_ptr(name), CStr::from_ptr(token)) };
        // SAFETY: NULL (none) or, by this function's contract, a
        // NUL-terminated string valid for the call, read only here.
        let resources =
            (!resource_path.is_null()).then(|| unsafe { CStr::from_ptr(resource_path) });
        let logger = Logger::new3(log, env, name, logging_on);
        let modes = Modes {
            event_mode: event_mode_used,
            early_return: early_return_allowed,
        };
        match Instance::<M>::instantiate(
            name,
            true,
            token,
            resources,
            logger,
            Standard::Fmi3,
            modes,
        ) {
            Some(instance) => Box::into_raw(instance).cast::<c_void>(),
            None => core::ptr::null_mut(),
        }
    }));
    result.unwrap_or(core::ptr::null_mut())
}

/// `fmi3InstantiateModelExchange` and `fmi3InstantiateScheduledExecution`:
/// refused (co-simulation only), logged through `log`.
///
/// # Safety
/// `log` NULL or the importer's callback, valid for the call.
pub unsafe fn instantiate_refused(
    fname: &str,
    env: fmi3InstanceEnvironment,
    log: fmi3LogMessageCallback,
) -> fmi3Instance {
    let _ = catch_unwind(AssertUnwindSafe(|| {
        Logger::new3(log, env, c"?", true).error(&format!(
            "{fname}: this FMU supports co-simulation only (fmi3InstantiateCoSimulation)"
        ));
    }));
    core::ptr::null_mut()
}

/// A call that takes only the instance: runs `f` on it.
///
/// # Safety
/// `c` an *instance*.
pub unsafe fn call<M: Model>(
    c: fmi3Instance,
    fname: &'static str,
    f: fn(&mut Instance<M>) -> fmi2Status,
) -> fmi3Status {
    // SAFETY: `c` satisfies `with`'s contract, this function's own.
    unsafe { with::<M>(c, fname, f) }
}

/// `fmi3EnterInitializationMode`.
///
/// # Safety
/// `c` an *instance*.
pub unsafe fn enter_initialization_mode<M: Model>(
    c: fmi3Instance,
    _tolerance_defined: fmi3Boolean,
    _tolerance: fmi3Float64,
    start: fmi3Float64,
    stop_defined: fmi3Boolean,
    stop: fmi3Float64,
) -> fmi3Status {
    // SAFETY: `c` satisfies `with`'s contract, this function's own.
    unsafe {
        with::<M>(c, "fmi3EnterInitializationMode", |i| {
            i.enter_initialization_mode3(start, stop_defined.then_some(stop))
        })
    }
}

/// `fmi3Get<Type>`: `values` holds `n_values` elements, the values of the
/// variables `vr` in order (arrays in element order).
///
/// # Safety
/// FMI 3.0 arguments: `c` an *instance*; `vr` NULL or `nvr` value
/// references, `values` NULL or `n_values` writable elements, not
/// overlapping, valid for the call.
#[allow(clippy::too_many_arguments)]
pub unsafe fn get<M: Model, T>(
    c: fmi3Instance,
    fname: &'static str,
    ty: Type3,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *mut T,
    n_values: usize,
    convert: fn(Value) -> T,
) -> fmi3Status {
    let body = |inst: &mut Instance<M>| {
        // SAFETY: by this function's contract `vr` is NULL or `nvr` value
        // references valid for the call.
        let vrs = match unsafe { array(inst, fname, "valueReferences[]", vr, nvr) } {
            Ok(v) => v,
            Err(s) => return s,
        };
        // SAFETY: by this function's contract `values` is NULL or
        // `n_values` writable elements, apart from `vr`, valid for the call.
        let out = match unsafe { array_mut(inst, fname, "values[]", values, n_values) } {
            Ok(v) => v,
            Err(s) => return s,
        };
        inst.get3(fname, ty, vrs, n_values, &mut |i, v| out[i] = convert(v))
    };
    // SAFETY: `c` satisfies `with`'s contract, this function's own.
    unsafe { with::<M>(c, fname, body) }
}

/// `fmi3Set<Type>`.
///
/// # Safety
/// FMI 3.0 arguments: `c` an *instance*; `vr` NULL or `nvr` value
/// references, `values` NULL or `n_values` initialized elements, valid for
/// the call.
#[allow(clippy::too_many_arguments)]
pub unsafe fn set<M: Model, T: Copy>(
    c: fmi3Instance,
    fname: &'static str,
    ty: Type3,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *const T,
    n_values: usize,
    convert: fn(T) -> Result<Value, String>,
) -> fmi3Status {
    let body = |inst: &mut Instance<M>| {
        // SAFETY: by this function's contract `vr` is NULL or `nvr` value
        // references valid for the call.
        let vrs = match unsafe { array(inst, fname, "valueReferences[]", vr, nvr) } {
            Ok(v) => v,
            Err(s) => return s,
        };
        // SAFETY: by this function's contract `values` is NULL or
        // `n_values` initialized elements valid for the call.
        let vals = match unsafe { array(inst, fname, "values[]", values, n_values) } {
            Ok(v) => v,
            Err(s) => return s,
        };
        inst.set3(fname, ty, vrs, n_values, &|i| convert(vals[i]))
    };
    // SAFETY: `c` satisfies `with`'s contract, this function's own.
    unsafe { with::<M>(c, fname, body) }
}

/// Float64 out of a value.
pub fn to_float64(v: Value) -> fmi3Float64 {
    match v {
        Value::Real(x) => x,
        _ => f64::NAN,
    }
}

/// Int32 out of a value.
pub fn to_int32(v: Value) -> fmi3Int32 {
    match v {
        Value::Integer(x) => x,
        _ => 0,
    }
}

/// UInt64 (a structural parameter) out of a value.
pub fn to_uint64(v: Value) -> fmi3UInt64 {
    match v {
        Value::Integer(x) => u64::try_from(x).unwrap_or(0),
        _ => 0,
    }
}

/// Boolean out of a value.
pub fn to_boolean(v: Value) -> fmi3Boolean {
    matches!(v, Value::Boolean(true))
}

/// A Float64 value.
pub fn from_float64(x: fmi3Float64) -> Result<Value, String> {
    Ok(Value::Real(x))
}

/// An Int32 value.
pub fn from_int32(x: fmi3Int32) -> Result<Value, String> {
    Ok(Value::Integer(x))
}

/// A UInt64 value, if the storage (an Integer) holds it; the refusal
/// names the value.
pub fn from_uint64(x: fmi3UInt64) -> Result<Value, String> {
    i32::try_from(x)
        .map(Value::Integer)
        .map_err(|_| format!("{x} is above {}, the largest value it holds", i32::MAX))
}

/// A Boolean value.
pub fn from_boolean(x: fmi3Boolean) -> Result<Value, String> {
    Ok(Value::Boolean(x))
}

/// A value of a type no variable has (never called: the type check
/// refuses every value reference first).
pub fn never<T>(_: T) -> Result<Value, String> {
    Err("no variable has this type".into())
}

/// The default of a type no variable has (never called, as [`never()`]).
pub fn zero<T: Default>(_: Value) -> T {
    T::default()
}

/// `fmi3GetBinary`/`fmi3SetBinary`/`fmi3GetClock`/`fmi3SetClock`: no
/// variable has these types, so every value reference is refused by the
/// type check, and none is a success, in the states of a get
/// ([`crate::instance::mask::GET3`]) or a set
/// ([`crate::instance::mask::SET3`]) as `allowed` says.
///
/// # Safety
/// As [`get`]: `vr` NULL or `nvr` value references valid for the call.
pub unsafe fn absent_type<M: Model>(
    c: fmi3Instance,
    fname: &'static str,
    allowed: u8,
    ty: Type3,
    vr: *const fmi3ValueReference,
    nvr: usize,
    n_values: usize,
) -> fmi3Status {
    let body = |inst: &mut Instance<M>| {
        // SAFETY: by this function's contract `vr` is NULL or `nvr` value
        // references valid for the call.
        match unsafe { array(inst, fname, "valueReferences[]", vr, nvr) } {
            Ok(vrs) => inst.check_absent3(fname, allowed, ty, vrs, n_values),
            Err(s) => s,
        }
    };
    // SAFETY: `c` satisfies `with`'s contract, this function's own.
    unsafe { with::<M>(c, fname, body) }
}

/// Functions this FMU does not support: the call sequence is checked, then
/// `fmi3Error` with the capability that says why.
///
/// # Safety
/// `c` an *instance*.
pub unsafe fn unsupported<M: Model>(
    c: fmi3Instance,
    fname: &'static str,
    allowed: u8,
    why: &'static str,
) -> fmi3Status {
    // SAFETY: `c` satisfies `with`'s contract, this function's own.
    unsafe { crate::export::unsupported::<M>(c, fname, allowed, why) }
}

/// Writes `value` to `out`, an importer's output argument, if it is not
/// NULL.
///
/// # Safety
/// `out` NULL or writable, valid for the call.
unsafe fn put<T>(out: *mut T, value: T) {
    if !out.is_null() {
        // SAFETY: non-NULL and, by this function's contract, writable for
        // the call (a C bool or double: nothing to drop).
        unsafe { out.write(value) };
    }
}

/// `fmi3DoStep`. With `earlyReturnAllowed` the step ends at the learner's
/// next switching or sample instant before `t + h` (`earlyReturn`,
/// `lastSuccessfulTime`); with `eventModeUsed`, `eventHandlingNeeded` says
/// the step ended at one. `terminateSimulation` is always false.
///
/// # Safety
/// FMI 3.0 arguments: `c` an *instance*, the four outputs writable (NULL is
/// refused).
#[allow(clippy::too_many_arguments)]
pub unsafe fn do_step<M: Model>(
    c: fmi3Instance,
    t: fmi3Float64,
    h: fmi3Float64,
    _no_set_prior: fmi3Boolean,
    event_handling_needed: *mut fmi3Boolean,
    terminate: *mut fmi3Boolean,
    early_return: *mut fmi3Boolean,
    last_successful_time: *mut fmi3Float64,
) -> fmi3Status {
    const F: &str = "fmi3DoStep";
    let body = |inst: &mut Instance<M>| {
        if event_handling_needed.is_null()
            || terminate.is_null()
            || early_return.is_null()
            || last_successful_time.is_null()
        {
            return inst.fail(
                F,
                "eventHandlingNeeded, terminateSimulation, earlyReturn and lastSuccessfulTime must not be NULL",
            );
        }
        let (status, report) = inst.do_step3(t, h);
        // SAFETY: all four non-NULL and, by this function's contract,
        // writable for the call.
        unsafe {
            put(event_handling_needed, report.event);
            put(terminate, false);
            put(early_return, report.early);
            put(last_successful_time, report.time);
        }
        status
    };
    // SAFETY: `c` satisfies `with`'s contract, this function's own.
    unsafe { with::<M>(c, F, body) }
}

/// `fmi3UpdateDiscreteStates`: nothing needs another pass, nothing
/// terminates, no continuous state changes; the next event time is the
/// learner's next switching or sample instant (none for the plant).
///
/// # Safety
/// FMI 3.0 arguments: `c` an *instance*, the six outputs writable (NULL is
/// refused).
pub unsafe fn update_discrete_states<M: Model>(
    c: fmi3Instance,
    need_update: *mut fmi3Boolean,
    terminate: *mut fmi3Boolean,
    nominals_changed: *mut fmi3Boolean,
    values_changed: *mut fmi3Boolean,
    next_defined: *mut fmi3Boolean,
    next_time: *mut fmi3Float64,
) -> fmi3Status {
    const F: &str = "fmi3UpdateDiscreteStates";
    let body = |inst: &mut Instance<M>| {
        if [
            need_update,
            terminate,
            nominals_changed,
            values_changed,
            next_defined,
        ]
        .iter()
        .any(|p| p.is_null())
            || next_time.is_null()
        {
            return inst.fail(F, "an output argument is NULL");
        }
        match inst.update_discrete_states() {
            Ok(d) => {
                // SAFETY: all six non-NULL and, by this function's
                // contract, writable for the call.
                unsafe {
                    put(need_update, false);
                    put(terminate, false);
                    put(nominals_changed, false);
                    put(values_changed, false);
                    put(next_defined, d.next_event.is_some());
                    put(next_time, d.next_event.unwrap_or(0.0));
                }
                fmi2OK
            }
            Err(s) => s,
        }
    };
    // SAFETY: `c` satisfies `with`'s contract, this function's own.
    unsafe { with::<M>(c, F, body) }
}

/// Defines every FMI 3.0 function for the [`Model`] type `$model`,
/// `#[no_mangle]`, each checked at compile time against its `fmi3…TYPE`
/// from the headers. Expanded by [`crate::export_fmu!`].
#[macro_export]
macro_rules! export_fmu3 {
    ($model:ty) => {
        mod fmi3_exports {
            #![allow(non_snake_case, clippy::too_many_arguments)]
            #[allow(unused_imports)]
            use super::*;
            use $crate::export3 as ex3;
            use $crate::fmi3::*;
            use $crate::instance::{mask, Instance};
            use $crate::view::Type3;
            type M = $model;

            /// FMI 3.0 `fmi3GetVersion`.
            #[no_mangle]
            pub extern "C" fn fmi3GetVersion() -> *const ::std::ffi::c_char {
                ex3::get_version()
            }
            const _: fmi3GetVersionTYPE = Some(fmi3GetVersion);

            /// FMI 3.0 `fmi3SetDebugLogging`.
            ///
            /// # Safety
            /// FMI 3.0 arguments.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetDebugLogging(c: fmi3Instance, on: fmi3Boolean, n: usize, categories: *const fmi3String) -> fmi3Status {
                // SAFETY: the importer's arguments, passed on unchanged:
                // this function's contract (FMI 3.0) is the callee's.
                unsafe { $crate::export::set_debug_logging::<M>("fmi3SetDebugLogging", c, on.into(), n, categories) }
            }
            const _: fmi3SetDebugLoggingTYPE = Some(fmi3SetDebugLogging);

            /// FMI 3.0 `fmi3InstantiateModelExchange` (refused).
            ///
            /// # Safety
            /// FMI 3.0 arguments.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateModelExchange(_name: fmi3String, _token: fmi3String, _resources: fmi3String, _visible: fmi3Boolean, _logging: fmi3Boolean, env: fmi3InstanceEnvironment, log: fmi3LogMessageCallback) -> fmi3Instance {
                // SAFETY: the importer's callback, passed on unchanged.
                unsafe { ex3::instantiate_refused("fmi3InstantiateModelExchange", env, log) }
            }
            const _: fmi3InstantiateModelExchangeTYPE = Some(fmi3InstantiateModelExchange);

            /// FMI 3.0 `fmi3InstantiateCoSimulation`.
            ///
            /// # Safety
            /// FMI 3.0 arguments.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateCoSimulation(name: fmi3String, token: fmi3String, resources: fmi3String, visible: fmi3Boolean, logging: fmi3Boolean, event_mode: fmi3Boolean, early_return: fmi3Boolean, required: *const fmi3ValueReference, n_required: usize, env: fmi3InstanceEnvironment, log: fmi3LogMessageCallback, intermediate: fmi3IntermediateUpdateCallback) -> fmi3Instance {
                // SAFETY: the importer's arguments, passed on unchanged:
                // this function's contract (FMI 3.0) is the callee's.
                unsafe { ex3::instantiate_co_simulation::<M>(name, token, resources, visible, logging, event_mode, early_return, required, n_required, env, log, intermediate) }
            }
            const _: fmi3InstantiateCoSimulationTYPE = Some(fmi3InstantiateCoSimulation);

            /// FMI 3.0 `fmi3InstantiateScheduledExecution` (refused).
            ///
            /// # Safety
            /// FMI 3.0 arguments.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(_name: fmi3String, _token: fmi3String, _resources: fmi3String, _visible: fmi3Boolean, _logging: fmi3Boolean, env: fmi3InstanceEnvironment, log: fmi3LogMessageCallback, _clock: fmi3ClockUpdateCallback, _lock: fmi3LockPreemptionCallback, _unlock: fmi3UnlockPreemptionCallback) -> fmi3Instance {
                // SAFETY: the importer's callback, passed on unchanged.
                unsafe { ex3::instantiate_refused("fmi3InstantiateScheduledExecution", env, log) }
            }
            const _: fmi3InstantiateScheduledExecutionTYPE = Some(fmi3InstantiateScheduledExecution);

            /// FMI 3.0 `fmi3FreeInstance`.
            ///
            /// # Safety
            /// `c` from `fmi3InstantiateCoSimulation`, freed once.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3FreeInstance(c: fmi3Instance) {
                // SAFETY: the importer's instance, passed on unchanged.
                unsafe { $crate::export::free_instance::<M>(c) }
            }
            const _: fmi3FreeInstanceTYPE = Some(fmi3FreeInstance);

            /// FMI 3.0 `fmi3EnterInitializationMode`.
            ///
            /// # Safety
            /// FMI 3.0 arguments.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterInitializationMode(c: fmi3Instance, tol_defined: fmi3Boolean, tol: fmi3Float64, start: fmi3Float64, stop_defined: fmi3Boolean, stop: fmi3Float64) -> fmi3Status {
                // SAFETY: the importer's arguments, passed on unchanged.
                unsafe { ex3::enter_initialization_mode::<M>(c, tol_defined, tol, start, stop_defined, stop) }
            }
            const _: fmi3EnterInitializationModeTYPE = Some(fmi3EnterInitializationMode);

            $crate::export_fmu3!(@call fmi3ExitInitializationMode, fmi3ExitInitializationModeTYPE, Instance::<M>::exit_initialization_mode);
            $crate::export_fmu3!(@call fmi3EnterEventMode, fmi3EnterEventModeTYPE, Instance::<M>::enter_event_mode);
            $crate::export_fmu3!(@call fmi3Terminate, fmi3TerminateTYPE, Instance::<M>::terminate);
            $crate::export_fmu3!(@call fmi3Reset, fmi3ResetTYPE, Instance::<M>::reset);
            $crate::export_fmu3!(@call fmi3EnterConfigurationMode, fmi3EnterConfigurationModeTYPE, Instance::<M>::enter_configuration_mode);
            $crate::export_fmu3!(@call fmi3ExitConfigurationMode, fmi3ExitConfigurationModeTYPE, Instance::<M>::exit_configuration_mode);
            $crate::export_fmu3!(@call fmi3EnterStepMode, fmi3EnterStepModeTYPE, Instance::<M>::enter_step_mode);

            $crate::export_fmu3!(@get fmi3GetFloat32, fmi3GetFloat32TYPE, fmi3Float32, Type3::Float32, ex3::zero);
            $crate::export_fmu3!(@get fmi3GetFloat64, fmi3GetFloat64TYPE, fmi3Float64, Type3::Float64, ex3::to_float64);
            $crate::export_fmu3!(@get fmi3GetInt8, fmi3GetInt8TYPE, fmi3Int8, Type3::Int8, ex3::zero);
            $crate::export_fmu3!(@get fmi3GetUInt8, fmi3GetUInt8TYPE, fmi3UInt8, Type3::UInt8, ex3::zero);
            $crate::export_fmu3!(@get fmi3GetInt16, fmi3GetInt16TYPE, fmi3Int16, Type3::Int16, ex3::zero);
            $crate::export_fmu3!(@get fmi3GetUInt16, fmi3GetUInt16TYPE, fmi3UInt16, Type3::UInt16, ex3::zero);
            $crate::export_fmu3!(@get fmi3GetInt32, fmi3GetInt32TYPE, fmi3Int32, Type3::Int32, ex3::to_int32);
            $crate::export_fmu3!(@get fmi3GetUInt32, fmi3GetUInt32TYPE, fmi3UInt32, Type3::UInt32, ex3::zero);
            $crate::export_fmu3!(@get fmi3GetInt64, fmi3GetInt64TYPE, fmi3Int64, Type3::Int64, ex3::zero);
            $crate::export_fmu3!(@get fmi3GetUInt64, fmi3GetUInt64TYPE, fmi3UInt64, Type3::UInt64, ex3::to_uint64);
            $crate::export_fmu3!(@get fmi3GetBoolean, fmi3GetBooleanTYPE, fmi3Boolean, Type3::Boolean, ex3::to_boolean);
            $crate::export_fmu3!(@get fmi3GetString, fmi3GetStringTYPE, fmi3String, Type3::String, |_| ::core::ptr::null());

            $crate::export_fmu3!(@set fmi3SetFloat32, fmi3SetFloat32TYPE, fmi3Float32, Type3::Float32, ex3::never);
            $crate::export_fmu3!(@set fmi3SetFloat64, fmi3SetFloat64TYPE, fmi3Float64, Type3::Float64, ex3::from_float64);
            $crate::export_fmu3!(@set fmi3SetInt8, fmi3SetInt8TYPE, fmi3Int8, Type3::Int8, ex3::never);
            $crate::export_fmu3!(@set fmi3SetUInt8, fmi3SetUInt8TYPE, fmi3UInt8, Type3::UInt8, ex3::never);
            $crate::export_fmu3!(@set fmi3SetInt16, fmi3SetInt16TYPE, fmi3Int16, Type3::Int16, ex3::never);
            $crate::export_fmu3!(@set fmi3SetUInt16, fmi3SetUInt16TYPE, fmi3UInt16, Type3::UInt16, ex3::never);
            $crate::export_fmu3!(@set fmi3SetInt32, fmi3SetInt32TYPE, fmi3Int32, Type3::Int32, ex3::from_int32);
            $crate::export_fmu3!(@set fmi3SetUInt32, fmi3SetUInt32TYPE, fmi3UInt32, Type3::UInt32, ex3::never);
            $crate::export_fmu3!(@set fmi3SetInt64, fmi3SetInt64TYPE, fmi3Int64, Type3::Int64, ex3::never);
            $crate::export_fmu3!(@set fmi3SetUInt64, fmi3SetUInt64TYPE, fmi3UInt64, Type3::UInt64, ex3::from_uint64);
            $crate::export_fmu3!(@set fmi3SetBoolean, fmi3SetBooleanTYPE, fmi3Boolean, Type3::Boolean, ex3::from_boolean);
            $crate::export_fmu3!(@set fmi3SetString, fmi3SetStringTYPE, fmi3String, Type3::String, ex3::never);

            /// FMI 3.0 `fmi3GetBinary` (no Binary variables).
            ///
            /// # Safety
            /// FMI 3.0 arguments.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetBinary(c: fmi3Instance, vr: *const fmi3ValueReference, nvr: usize, _sizes: *mut usize, _values: *mut fmi3Binary, n_values: usize) -> fmi3Status {
                // SAFETY: the importer's arguments, passed on unchanged.
                unsafe { ex3::absent_type::<M>(c, "fmi3GetBinary", mask::GET3, Type3::Binary, vr, nvr, n_values) }
            }
            const _: fmi3GetBinaryTYPE = Some(fmi3GetBinary);

            /// FMI 3.0 `fmi3SetBinary` (no Binary variables).
            ///
            /// # Safety
            /// FMI 3.0 arguments.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetBinary(c: fmi3Instance, vr: *const fmi3ValueReference, nvr: usize, _sizes: *const usize, _values: *const fmi3Binary, n_values: usize) -> fmi3Status {
                // SAFETY: the importer's arguments, passed on unchanged.
                unsafe { ex3::absent_type::<M>(c, "fmi3SetBinary", mask::SET3, Type3::Binary, vr, nvr, n_values) }
            }
            const _: fmi3SetBinaryTYPE = Some(fmi3SetBinary);

            /// FMI 3.0 `fmi3GetClock` (no clocks).
            ///
            /// # Safety
            /// FMI 3.0 arguments.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetClock(c: fmi3Instance, vr: *const fmi3ValueReference, nvr: usize, _values: *mut fmi3Clock) -> fmi3Status {
                // SAFETY: the importer's arguments, passed on unchanged.
                unsafe { ex3::absent_type::<M>(c, "fmi3GetClock", mask::GET3, Type3::Clock, vr, nvr, nvr) }
            }
            const _: fmi3GetClockTYPE = Some(fmi3GetClock);

            /// FMI 3.0 `fmi3SetClock` (no clocks).
            ///
            /// # Safety
            /// FMI 3.0 arguments.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetClock(c: fmi3Instance, vr: *const fmi3ValueReference, nvr: usize, _values: *const fmi3Clock) -> fmi3Status {
                // SAFETY: the importer's arguments, passed on unchanged.
                unsafe { ex3::absent_type::<M>(c, "fmi3SetClock", mask::SET3, Type3::Clock, vr, nvr, nvr) }
            }
            const _: fmi3SetClockTYPE = Some(fmi3SetClock);

            $crate::export_fmu3!(@refuse fmi3GetNumberOfVariableDependencies, fmi3GetNumberOfVariableDependenciesTYPE, (_vr: fmi3ValueReference, _n: *mut usize), mask::ANY, "dependencies are not provided (providesPerElementDependencies = false; see ModelStructure)");

            $crate::export_fmu3!(@refuse fmi3GetVariableDependencies, fmi3GetVariableDependenciesTYPE, (_dependent: fmi3ValueReference, _e: *mut usize, _i: *mut fmi3ValueReference, _ei: *mut usize, _k: *mut fmi3DependencyKind, _n: usize), mask::ANY, "dependencies are not provided (providesPerElementDependencies = false; see ModelStructure)");

            /// FMI 3.0 `fmi3GetFMUState`.
            ///
            /// # Safety
            /// FMI 3.0 arguments.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetFMUState(c: fmi3Instance, state: *mut fmi3FMUState) -> fmi3Status {
                // SAFETY: the importer's arguments, passed on unchanged.
                unsafe { $crate::export::get_fmu_state::<M>("fmi3GetFMUState", c, state) }
            }
            const _: fmi3GetFMUStateTYPE = Some(fmi3GetFMUState);

            /// FMI 3.0 `fmi3SetFMUState`.
            ///
            /// # Safety
            /// FMI 3.0 arguments.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetFMUState(c: fmi3Instance, state: fmi3FMUState) -> fmi3Status {
                // SAFETY: the importer's arguments, passed on unchanged.
                unsafe { $crate::export::set_fmu_state::<M>("fmi3SetFMUState", c, state) }
            }
            const _: fmi3SetFMUStateTYPE = Some(fmi3SetFMUState);

            /// FMI 3.0 `fmi3FreeFMUState`.
            ///
            /// # Safety
            /// FMI 3.0 arguments.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3FreeFMUState(c: fmi3Instance, state: *mut fmi3FMUState) -> fmi3Status {
                // SAFETY: the importer's arguments, passed on unchanged.
                unsafe { $crate::export::free_fmu_state::<M>("fmi3FreeFMUState", c, state) }
            }
            const _: fmi3FreeFMUStateTYPE = Some(fmi3FreeFMUState);

            /// FMI 3.0 `fmi3SerializedFMUStateSize`.
            ///
            /// # Safety
            /// FMI 3.0 arguments.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SerializedFMUStateSize(c: fmi3Instance, state: fmi3FMUState, size: *mut usize) -> fmi3Status {
                // SAFETY: the importer's arguments, passed on unchanged.
                unsafe { $crate::export::serialized_size::<M>("fmi3SerializedFMUStateSize", c, state, size) }
            }
            const _: fmi3SerializedFMUStateSizeTYPE = Some(fmi3SerializedFMUStateSize);

            /// FMI 3.0 `fmi3SerializeFMUState`.
            ///
            /// # Safety
            /// FMI 3.0 arguments.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SerializeFMUState(c: fmi3Instance, state: fmi3FMUState, buffer: *mut fmi3Byte, size: usize) -> fmi3Status {
                // SAFETY: the importer's arguments, passed on unchanged
                // (`fmi3Byte` is `u8`, `fmi2Byte` a C char: same size).
                unsafe { $crate::export::serialize::<M>("fmi3SerializeFMUState", c, state, buffer.cast(), size) }
            }
            const _: fmi3SerializeFMUStateTYPE = Some(fmi3SerializeFMUState);

            /// FMI 3.0 `fmi3DeserializeFMUState`.
            ///
            /// # Safety
            /// FMI 3.0 arguments.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3DeserializeFMUState(c: fmi3Instance, buffer: *const fmi3Byte, size: usize, state: *mut fmi3FMUState) -> fmi3Status {
                // SAFETY: the importer's arguments, passed on unchanged.
                unsafe { $crate::export::deserialize::<M>("fmi3DeserializeFMUState", c, buffer.cast(), size, state) }
            }
            const _: fmi3DeserializeFMUStateTYPE = Some(fmi3DeserializeFMUState);

            $crate::export_fmu3!(@refuse fmi3GetDirectionalDerivative, fmi3GetDirectionalDerivativeTYPE, (_u: *const fmi3ValueReference, _nu: usize, _k: *const fmi3ValueReference, _nk: usize, _s: *const fmi3Float64, _ns: usize, _out: *mut fmi3Float64, _no: usize), mask::DERIVATIVES3, "directional derivatives are not provided (providesDirectionalDerivatives = false)");
            $crate::export_fmu3!(@refuse fmi3GetAdjointDerivative, fmi3GetAdjointDerivativeTYPE, (_u: *const fmi3ValueReference, _nu: usize, _k: *const fmi3ValueReference, _nk: usize, _s: *const fmi3Float64, _ns: usize, _out: *mut fmi3Float64, _no: usize), mask::DERIVATIVES3, "adjoint derivatives are not provided (providesAdjointDerivatives = false)");

            $crate::export_fmu3!(@refuse fmi3GetIntervalDecimal, fmi3GetIntervalDecimalTYPE, (_vr: *const fmi3ValueReference, _n: usize, _i: *mut fmi3Float64, _q: *mut fmi3IntervalQualifier), mask::ANY, "this FMU has no clocks");

            $crate::export_fmu3!(@refuse fmi3GetIntervalFraction, fmi3GetIntervalFractionTYPE, (_vr: *const fmi3ValueReference, _n: usize, _counters: *mut fmi3UInt64, _r: *mut fmi3UInt64, _q: *mut fmi3IntervalQualifier), mask::ANY, "this FMU has no clocks");

            $crate::export_fmu3!(@refuse fmi3GetShiftDecimal, fmi3GetShiftDecimalTYPE, (_vr: *const fmi3ValueReference, _n: usize, _s: *mut fmi3Float64), mask::ANY, "this FMU has no clocks");

            $crate::export_fmu3!(@refuse fmi3GetShiftFraction, fmi3GetShiftFractionTYPE, (_vr: *const fmi3ValueReference, _n: usize, _counters: *mut fmi3UInt64, _r: *mut fmi3UInt64), mask::ANY, "this FMU has no clocks");

            $crate::export_fmu3!(@refuse fmi3SetIntervalDecimal, fmi3SetIntervalDecimalTYPE, (_vr: *const fmi3ValueReference, _n: usize, _i: *const fmi3Float64), mask::ANY, "this FMU has no clocks");

            $crate::export_fmu3!(@refuse fmi3SetIntervalFraction, fmi3SetIntervalFractionTYPE, (_vr: *const fmi3ValueReference, _n: usize, _counters: *const fmi3UInt64, _r: *const fmi3UInt64), mask::ANY, "this FMU has no clocks");

            $crate::export_fmu3!(@refuse fmi3SetShiftDecimal, fmi3SetShiftDecimalTYPE, (_vr: *const fmi3ValueReference, _n: usize, _s: *const fmi3Float64), mask::ANY, "this FMU has no clocks");

            $crate::export_fmu3!(@refuse fmi3SetShiftFraction, fmi3SetShiftFractionTYPE, (_vr: *const fmi3ValueReference, _n: usize, _counters: *const fmi3UInt64, _r: *const fmi3UInt64), mask::ANY, "this FMU has no clocks");

            /// FMI 3.0 `fmi3EvaluateDiscreteStates` (not provided).
            ///
            /// # Safety
            /// FMI 3.0 arguments.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EvaluateDiscreteStates(c: fmi3Instance) -> fmi3Status {
                // SAFETY: the importer's instance, passed on unchanged.
                unsafe { ex3::unsupported::<M>(c, "fmi3EvaluateDiscreteStates", mask::ANY, "not provided (providesEvaluateDiscreteStates = false): the learner's discrete states change only at its events, in event mode") }
            }
            const _: fmi3EvaluateDiscreteStatesTYPE = Some(fmi3EvaluateDiscreteStates);

            /// FMI 3.0 `fmi3UpdateDiscreteStates`.
            ///
            /// # Safety
            /// FMI 3.0 arguments.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3UpdateDiscreteStates(c: fmi3Instance, need: *mut fmi3Boolean, terminate: *mut fmi3Boolean, nominals: *mut fmi3Boolean, values: *mut fmi3Boolean, defined: *mut fmi3Boolean, next: *mut fmi3Float64) -> fmi3Status {
                // SAFETY: the importer's arguments, passed on unchanged.
                unsafe { ex3::update_discrete_states::<M>(c, need, terminate, nominals, values, defined, next) }
            }
            const _: fmi3UpdateDiscreteStatesTYPE = Some(fmi3UpdateDiscreteStates);

            $crate::export_fmu3!(@refuse fmi3EnterContinuousTimeMode, fmi3EnterContinuousTimeModeTYPE, (), mask::ANY, "model exchange only: this FMU is instantiated for co-simulation");
            $crate::export_fmu3!(@refuse fmi3CompletedIntegratorStep, fmi3CompletedIntegratorStepTYPE, (_a: fmi3Boolean, _b: *mut fmi3Boolean, _d: *mut fmi3Boolean), mask::ANY, "model exchange only: this FMU is instantiated for co-simulation");
            $crate::export_fmu3!(@refuse fmi3SetTime, fmi3SetTimeTYPE, (_t: fmi3Float64), mask::ANY, "model exchange only: this FMU is instantiated for co-simulation");
            $crate::export_fmu3!(@refuse fmi3SetContinuousStates, fmi3SetContinuousStatesTYPE, (_x: *const fmi3Float64, _n: usize), mask::ANY, "model exchange only: this FMU is instantiated for co-simulation");
            $crate::export_fmu3!(@refuse fmi3GetContinuousStateDerivatives, fmi3GetContinuousStateDerivativesTYPE, (_x: *mut fmi3Float64, _n: usize), mask::ANY, "model exchange only: this FMU is instantiated for co-simulation");
            $crate::export_fmu3!(@refuse fmi3GetEventIndicators, fmi3GetEventIndicatorsTYPE, (_x: *mut fmi3Float64, _n: usize), mask::ANY, "model exchange only: this FMU is instantiated for co-simulation");
            $crate::export_fmu3!(@refuse fmi3GetContinuousStates, fmi3GetContinuousStatesTYPE, (_x: *mut fmi3Float64, _n: usize), mask::ANY, "model exchange only: this FMU is instantiated for co-simulation");
            $crate::export_fmu3!(@refuse fmi3GetNominalsOfContinuousStates, fmi3GetNominalsOfContinuousStatesTYPE, (_x: *mut fmi3Float64, _n: usize), mask::ANY, "model exchange only: this FMU is instantiated for co-simulation");
            $crate::export_fmu3!(@refuse fmi3GetNumberOfEventIndicators, fmi3GetNumberOfEventIndicatorsTYPE, (_n: *mut usize), mask::ANY, "model exchange only: this FMU is instantiated for co-simulation");
            $crate::export_fmu3!(@refuse fmi3GetNumberOfContinuousStates, fmi3GetNumberOfContinuousStatesTYPE, (_n: *mut usize), mask::ANY, "model exchange only: this FMU is instantiated for co-simulation");

            $crate::export_fmu3!(@refuse fmi3GetOutputDerivatives, fmi3GetOutputDerivativesTYPE, (_vr: *const fmi3ValueReference, _n: usize, _o: *const fmi3Int32, _v: *mut fmi3Float64, _nv: usize), mask::OUTPUT_DERIVATIVES3, "output derivatives are not provided (maxOutputDerivativeOrder = 0)");

            /// FMI 3.0 `fmi3DoStep`.
            ///
            /// # Safety
            /// FMI 3.0 arguments.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3DoStep(c: fmi3Instance, t: fmi3Float64, h: fmi3Float64, no_set_prior: fmi3Boolean, event: *mut fmi3Boolean, terminate: *mut fmi3Boolean, early: *mut fmi3Boolean, last: *mut fmi3Float64) -> fmi3Status {
                // SAFETY: the importer's arguments, passed on unchanged.
                unsafe { ex3::do_step::<M>(c, t, h, no_set_prior, event, terminate, early, last) }
            }
            const _: fmi3DoStepTYPE = Some(fmi3DoStep);

            $crate::export_fmu3!(@refuse fmi3ActivateModelPartition, fmi3ActivateModelPartitionTYPE, (_clock: fmi3ValueReference, _t: fmi3Float64), mask::ANY, "scheduled execution only: this FMU is instantiated for co-simulation");
        }
    };
    (@call $name:ident, $ty:ident, $method:expr) => {
        /// The FMI 3.0 function of this name.
        ///
        /// # Safety
        /// `c` from `fmi3InstantiateCoSimulation`.
        #[no_mangle]
        pub unsafe extern "C" fn $name(c: fmi3Instance) -> fmi3Status {
            // SAFETY: the importer's instance, passed on unchanged.
            unsafe { ex3::call::<M>(c, stringify!($name), $method) }
        }
        const _: $ty = Some($name);
    };
    (@get $name:ident, $ty:ident, $t:ty, $type3:expr, $convert:expr) => {
        /// The FMI 3.0 getter of this name.
        ///
        /// # Safety
        /// FMI 3.0 arguments.
        #[no_mangle]
        pub unsafe extern "C" fn $name(c: fmi3Instance, vr: *const fmi3ValueReference, nvr: usize, values: *mut $t, n_values: usize) -> fmi3Status {
            // SAFETY: the importer's arguments, passed on unchanged: this
            // function's contract (FMI 3.0) is `get`'s.
            unsafe { ex3::get::<M, $t>(c, stringify!($name), $type3, vr, nvr, values, n_values, $convert) }
        }
        const _: $ty = Some($name);
    };
    (@set $name:ident, $ty:ident, $t:ty, $type3:expr, $convert:expr) => {
        /// The FMI 3.0 setter of this name.
        ///
        /// # Safety
        /// FMI 3.0 arguments.
        #[no_mangle]
        pub unsafe extern "C" fn $name(c: fmi3Instance, vr: *const fmi3ValueReference, nvr: usize, values: *const $t, n_values: usize) -> fmi3Status {
            // SAFETY: the importer's arguments, passed on unchanged: this
            // function's contract (FMI 3.0) is `set`'s.
            unsafe { ex3::set::<M, $t>(c, stringify!($name), $type3, vr, nvr, values, n_values, $convert) }
        }
        const _: $ty = Some($name);
    };
    (@refuse $name:ident, $ty:ident, ($($arg:ident: $argty:ty),*), $allowed:expr, $why:expr) => {
        /// The FMI 3.0 function of this name, which this FMU does not
        /// support: the call sequence is checked, then `fmi3Error` with the
        /// reason.
        ///
        /// # Safety
        /// FMI 3.0 arguments.
        #[no_mangle]
        pub unsafe extern "C" fn $name(c: fmi3Instance $(, $arg: $argty)*) -> fmi3Status {
            // SAFETY: the importer's instance, passed on unchanged.
            unsafe { ex3::unsupported::<M>(c, stringify!($name), $allowed, $why) }
        }
        const _: $ty = Some($name);
    };
}
