//! One FMU instance: the FMI 2.0 co-simulation state machine around a
//! [`Model`], after the Reference FMUs (`src/fmi2Functions.c`): every call
//! checks the mask of states it is allowed in, the GUID is checked at
//! instantiation, `fmi2DoStep` checks the communication point and step
//! size, and every get and set checks the value reference's type and, for a
//! set, whether its causality may be set in the current state.
//!
//! States: `Instantiated → InitializationMode → StepComplete → Terminated`,
//! and `Error` after a model failure (refused parameters, a failed step).
//! An illegal call sequence or a bad argument is refused with `fmi2Error`
//! and a logged message, and leaves the state as it was. `fmi2Reset`
//! returns to `Instantiated` with the start values, from any state.
//!
//! Everything lives in the instance (no global state): several instances,
//! of one FMU or both, work side by side in one process.

use std::ffi::{CStr, CString};

use crate::fmi2::{
    fmi2CallbackFunctions, fmi2CallbackLogger, fmi2ComponentEnvironment, fmi2Discard, fmi2Error,
    fmi2LastSuccessfulTime, fmi2OK, fmi2Status, fmi2StatusKind, fmi2Terminated, fmi2Warning,
};
use crate::model::{Log, Model, ModelInfo, Outcome};
use crate::variables::{Causality, Type, Value, Values};

/// The log categories of both FMUs (`LogCategories` in the XML).
pub const LOG_CATEGORIES: [(&str, &str); 3] = [
    (
        "logEvents",
        "Trial progress and learning updates (debug logging)",
    ),
    ("logStatusWarning", "Warnings"),
    (
        "logStatusError",
        "Errors: refused calls, parameters and steps",
    ),
];

/// The importer's logger callback with this instance's name and filters.
pub struct Logger {
    callback: fmi2CallbackLogger,
    env: fmi2ComponentEnvironment,
    name: CString,
    /// Per [`LOG_CATEGORIES`] entry: whether it is delivered.
    enabled: [bool; 3],
}

impl Logger {
    /// A logger from the importer's callbacks (`None`: log nothing).
    pub fn new(callbacks: Option<&fmi2CallbackFunctions>, name: &CStr, logging_on: bool) -> Self {
        Self {
            callback: callbacks.and_then(|c| c.logger),
            env: callbacks.map_or(core::ptr::null_mut(), |c| c.componentEnvironment),
            name: name.to_owned(),
            enabled: [logging_on, true, true],
        }
    }

    fn log(&self, status: fmi2Status, category: usize, message: &str) {
        let (Some(callback), true) = (self.callback, self.enabled[category]) else {
            return;
        };
        let message = CString::new(message.replace('\0', " ")).unwrap_or_default();
        let category = match category {
            0 => c"logEvents",
            1 => c"logStatusWarning",
            _ => c"logStatusError",
        };
        // SAFETY: the importer's callback, called as fmi2CallbackLogger
        // requires; the message goes through "%s", never as a format.
        unsafe {
            callback(
                self.env,
                self.name.as_ptr(),
                status,
                category.as_ptr(),
                c"%s".as_ptr(),
                message.as_ptr(),
            );
        }
    }

    /// An error (`logStatusError`).
    pub fn error(&self, message: &str) {
        self.log(fmi2Error, 2, message);
    }

    /// A warning (`logStatusWarning`).
    pub fn warning(&self, message: &str) {
        self.log(fmi2Warning, 1, message);
    }

    /// A debug event (`logEvents`).
    pub fn event(&self, message: &str) {
        self.log(fmi2OK, 0, message);
    }

    /// `fmi2SetDebugLogging`: `logging_on` applies to the named categories,
    /// or to all when none is named.
    pub fn set(&mut self, logging_on: bool, categories: &[&CStr]) -> Result<(), String> {
        let mut chosen = [categories.is_empty(); 3];
        for c in categories {
            let name = c.to_string_lossy();
            match LOG_CATEGORIES.iter().position(|(n, _)| *n == name) {
                Some(i) => chosen[i] = true,
                None => return Err(format!("unknown log category \"{name}\"")),
            }
        }
        for (flag, chosen) in self.enabled.iter_mut().zip(chosen) {
            if chosen {
                *flag = logging_on;
            }
        }
        Ok(())
    }
}

/// The states of the FMI 2.0 co-simulation state machine that this FMU
/// can be in (it never runs a step asynchronously).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum State {
    /// After `fmi2Instantiate` or `fmi2Reset`.
    Instantiated = 1,
    /// Between `fmi2EnterInitializationMode` and `fmi2ExitInitializationMode`.
    InitializationMode = 2,
    /// Ready for `fmi2DoStep`.
    StepComplete = 4,
    /// After `fmi2Terminate`.
    Terminated = 8,
    /// After a model failure: get, reset and free only.
    Error = 16,
}

impl State {
    fn from_u8(v: u8) -> Option<Self> {
        [
            State::Instantiated,
            State::InitializationMode,
            State::StepComplete,
            State::Terminated,
            State::Error,
        ]
        .into_iter()
        .find(|s| *s as u8 == v)
    }

    fn name(self) -> &'static str {
        match self {
            State::Instantiated => "instantiated",
            State::InitializationMode => "initialization mode",
            State::StepComplete => "step complete",
            State::Terminated => "terminated",
            State::Error => "error",
        }
    }
}

/// Allowed-state masks (Reference FMUs' `MASK_fmi2…`, restricted to the
/// states above).
pub mod mask {
    use super::State::*;
    /// Every state.
    pub const ANY: u8 = Instantiated as u8
        | InitializationMode as u8
        | StepComplete as u8
        | Terminated as u8
        | Error as u8;
    /// `fmi2SetupExperiment`, `fmi2EnterInitializationMode`.
    pub const INSTANTIATED: u8 = Instantiated as u8;
    /// `fmi2ExitInitializationMode`.
    pub const INIT: u8 = InitializationMode as u8;
    /// `fmi2DoStep`, `fmi2Terminate`.
    pub const STEP: u8 = StepComplete as u8;
    /// `fmi2Get…`, `fmi2GetDirectionalDerivative`.
    pub const GET: u8 =
        InitializationMode as u8 | StepComplete as u8 | Terminated as u8 | Error as u8;
    /// `fmi2Set…`, `fmi2SetRealInputDerivatives`.
    pub const SET: u8 = Instantiated as u8 | InitializationMode as u8 | StepComplete as u8;
    /// `fmi2GetRealOutputDerivatives`.
    pub const OUTPUT_DERIVATIVES: u8 = StepComplete as u8 | Terminated as u8 | Error as u8;
    /// `fmi2Get…Status`.
    pub const STATUS: u8 = StepComplete as u8 | Terminated as u8;
    /// `fmi2CancelStep`: only while a step is pending, which never happens.
    pub const NONE: u8 = 0;
}

/// A copy of an instance's state (`fmi2GetFMUstate`).
#[derive(Clone, Debug)]
pub struct Snapshot<M> {
    tag: u64,
    state: State,
    values: Values,
    model: Option<M>,
    dirty: bool,
    start_time: f64,
    time: f64,
}

/// Magic of a serialized FMU state.
const MAGIC: &[u8; 8] = b"MTFMUST1";

/// One instance of an FMU.
pub struct Instance<M: Model> {
    info: ModelInfo,
    guid: String,
    tag: u64,
    logger: Logger,
    state: State,
    values: Values,
    model: Option<M>,
    /// Inputs or parameters were set since the outputs were computed.
    dirty: bool,
    start_time: f64,
    time: f64,
}

fn to_status(outcome: Outcome) -> fmi2Status {
    match outcome {
        Outcome::Ok => fmi2OK,
        Outcome::Warning => fmi2Warning,
    }
}

fn fnv64(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

impl<M: Model> Instance<M> {
    /// `fmi2Instantiate`: co-simulation only, and the GUID must be one of
    /// this binary's FMUs ([`Model::variants`]): it selects which.
    /// Refusals are logged through `callbacks` and return `None`.
    pub fn instantiate(
        name: &CStr,
        co_simulation: bool,
        guid: &CStr,
        callbacks: Option<&fmi2CallbackFunctions>,
        logging_on: bool,
    ) -> Option<Box<Self>> {
        let logger = Logger::new(callbacks, name, logging_on);
        let variants = M::variants();
        let wanted = guid.to_string_lossy();
        let Some(info) = variants.iter().find(|v| v.guid() == wanted).cloned() else {
            let ours: Vec<String> = variants
                .iter()
                .map(|v| format!("{} {}", v.identifier, v.guid()))
                .collect();
            logger.error(&format!(
                "fmi2Instantiate: GUID {wanted} does not match this binary's (modelDescription.xml of another build?): {}",
                ours.join(", ")
            ));
            return None;
        };
        let ours = info.guid();
        if !co_simulation {
            logger.error(&format!(
                "fmi2Instantiate: {} supports co-simulation only (fmuType must be fmi2CoSimulation)",
                info.identifier
            ));
            return None;
        }
        if name.to_bytes().is_empty() {
            logger.error("fmi2Instantiate: the instance name must not be empty");
            return None;
        }
        let values = info.table.start_values();
        logger.event(&format!("instantiated {} ({ours})", info.identifier));
        Some(Box::new(Self {
            tag: fnv64(&ours),
            guid: ours,
            info,
            logger,
            state: State::Instantiated,
            values,
            model: None,
            dirty: false,
            start_time: 0.0,
            time: 0.0,
        }))
    }

    /// The current state.
    pub fn state(&self) -> State {
        self.state
    }

    /// The logger (for messages of the export layer).
    pub fn logger(&self) -> &Logger {
        &self.logger
    }

    /// Logs `fname: message` as an error and returns `fmi2Error`.
    pub fn fail(&self, fname: &str, message: &str) -> fmi2Status {
        self.logger.error(&format!("{fname}: {message}"));
        fmi2Error
    }

    /// Whether `fname` may be called now; logs the illegal call otherwise.
    pub fn allowed(&self, fname: &str, mask: u8) -> bool {
        if self.state as u8 & mask != 0 {
            return true;
        }
        self.fail(
            fname,
            &format!(
                "illegal call sequence: not allowed in state {}",
                self.state.name()
            ),
        );
        false
    }

    /// Enters the error state (after a caught panic).
    pub fn force_error(&mut self) {
        self.state = State::Error;
    }

    /// A model failure: logged, and the instance enters the error state.
    fn model_error(&mut self, fname: &str, message: &str) -> fmi2Status {
        self.state = State::Error;
        self.fail(fname, message)
    }

    fn set_time(&mut self, t: f64) {
        self.time = t;
        self.values.set_real(0, t);
    }

    /// `fmi2SetDebugLogging`.
    pub fn set_debug_logging(&mut self, logging_on: bool, categories: &[&CStr]) -> fmi2Status {
        if !self.allowed("fmi2SetDebugLogging", mask::ANY) {
            return fmi2Error;
        }
        match self.logger.set(logging_on, categories) {
            Ok(()) => fmi2OK,
            Err(e) => self.fail("fmi2SetDebugLogging", &e),
        }
    }

    /// `fmi2SetupExperiment`: the start time; the stop time and tolerance
    /// are not used (the plant integrates at its own tolerance, like the
    /// simulated plant of the core).
    pub fn setup_experiment(&mut self, start: f64, stop: Option<f64>) -> fmi2Status {
        if !self.allowed("fmi2SetupExperiment", mask::INSTANTIATED) {
            return fmi2Error;
        }
        if !start.is_finite() {
            return self.fail(
                "fmi2SetupExperiment",
                &format!("start time must be finite, was {start}"),
            );
        }
        if let Some(stop) = stop {
            if stop < start || stop.is_nan() {
                return self.fail(
                    "fmi2SetupExperiment",
                    &format!("stop time {stop} is before the start time {start}"),
                );
            }
        }
        self.start_time = start;
        self.set_time(start);
        fmi2OK
    }

    /// `fmi2EnterInitializationMode`.
    pub fn enter_initialization_mode(&mut self) -> fmi2Status {
        if !self.allowed("fmi2EnterInitializationMode", mask::INSTANTIATED) {
            return fmi2Error;
        }
        self.state = State::InitializationMode;
        self.dirty = true;
        fmi2OK
    }

    /// `fmi2ExitInitializationMode`: the model validates its parameters and
    /// starts; a refusal is logged and the instance enters the error state.
    pub fn exit_initialization_mode(&mut self) -> fmi2Status {
        const F: &str = "fmi2ExitInitializationMode";
        if !self.allowed(F, mask::INIT) {
            return fmi2Error;
        }
        let log = Log {
            logger: &self.logger,
        };
        match M::initialize(&self.info, &mut self.values, self.start_time, &log) {
            Ok(model) => {
                self.model = Some(model);
                self.dirty = false;
                self.state = State::StepComplete;
                fmi2OK
            }
            Err(reason) => self.model_error(F, &reason),
        }
    }

    /// `fmi2Terminate`.
    pub fn terminate(&mut self) -> fmi2Status {
        if !self.allowed("fmi2Terminate", mask::STEP) {
            return fmi2Error;
        }
        self.state = State::Terminated;
        fmi2OK
    }

    /// `fmi2Reset`: back to the state right after instantiation.
    pub fn reset(&mut self) -> fmi2Status {
        if !self.allowed("fmi2Reset", mask::ANY) {
            return fmi2Error;
        }
        self.values = self.info.table.start_values();
        self.model = None;
        self.dirty = false;
        self.start_time = 0.0;
        self.set_time(0.0);
        self.state = State::Instantiated;
        fmi2OK
    }

    /// Brings the outputs up to date before they are read: during
    /// initialization by a tentative start of the model (when something
    /// was set), afterwards by [`Model::update`].
    fn refresh(&mut self, fname: &str) -> Result<Outcome, fmi2Status> {
        let log = Log {
            logger: &self.logger,
        };
        match self.state {
            State::InitializationMode if !self.dirty => Ok(Outcome::Ok),
            State::InitializationMode => {
                match M::initialize(&self.info, &mut self.values, self.start_time, &log) {
                    Ok(model) => {
                        self.model = Some(model);
                        self.dirty = false;
                        Ok(Outcome::Ok)
                    }
                    Err(reason) => Err(self.fail(fname, &reason)),
                }
            }
            State::StepComplete | State::Terminated => {
                let Some(model) = self.model.as_mut() else {
                    return Err(
                        self.model_error(fname, "internal error: no model after initialization")
                    );
                };
                match model.update(&mut self.values, &log) {
                    Ok(outcome) => {
                        self.dirty = false;
                        Ok(outcome)
                    }
                    Err(reason) => Err(self.model_error(fname, &reason)),
                }
            }
            State::Instantiated | State::Error => Ok(Outcome::Ok),
        }
    }

    fn check_types(&self, fname: &str, vrs: &[u32], ty: Type) -> Result<(), fmi2Status> {
        for &vr in vrs {
            match self.info.table.get(vr) {
                Some(v) if v.ty() == ty => {}
                Some(v) => {
                    return Err(self.fail(
                        fname,
                        &format!(
                            "value reference {vr} ({}) is a {}, not a {}",
                            v.name,
                            v.ty().as_str(),
                            ty.as_str()
                        ),
                    ))
                }
                None => return Err(self.fail(fname, &format!("unknown value reference {vr}"))),
            }
        }
        Ok(())
    }

    /// Reads values of one type: checks state and value references, brings
    /// outputs up to date, then writes every value.
    pub fn get(
        &mut self,
        fname: &str,
        ty: Type,
        vrs: &[u32],
        out: &mut dyn FnMut(usize, Value),
    ) -> fmi2Status {
        if !self.allowed(fname, mask::GET) {
            return fmi2Error;
        }
        if let Err(s) = self.check_types(fname, vrs, ty) {
            return s;
        }
        if vrs.is_empty() {
            return fmi2OK;
        }
        let outcome = match self.refresh(fname) {
            Ok(o) => o,
            Err(s) => return s,
        };
        for (i, &vr) in vrs.iter().enumerate() {
            out(i, self.values.0[vr as usize]);
        }
        to_status(outcome)
    }

    /// Writes values of one type: checks state, value references and
    /// causality of every variable first, then sets them all.
    pub fn set(
        &mut self,
        fname: &str,
        ty: Type,
        vrs: &[u32],
        value: &dyn Fn(usize) -> Value,
    ) -> fmi2Status {
        if !self.allowed(fname, mask::SET) {
            return fmi2Error;
        }
        if let Err(s) = self.check_types(fname, vrs, ty) {
            return s;
        }
        for &vr in vrs {
            let v = &self.info.table.variables()[vr as usize];
            let ok = match v.causality {
                Causality::Parameter => {
                    matches!(self.state, State::Instantiated | State::InitializationMode)
                }
                Causality::Input => true,
                Causality::Output | Causality::Independent => false,
            };
            if !ok {
                let why = match v.causality {
                    Causality::Parameter => {
                        "a fixed parameter: set it before fmi2ExitInitializationMode"
                    }
                    Causality::Output => "an output",
                    _ => "the independent variable",
                };
                return self.fail(
                    fname,
                    &format!(
                        "{} (value reference {vr}) cannot be set: it is {why}",
                        v.name
                    ),
                );
            }
        }
        for (i, &vr) in vrs.iter().enumerate() {
            self.values.0[vr as usize] = value(i);
        }
        if !vrs.is_empty() {
            self.dirty = true;
        }
        fmi2OK
    }

    /// `fmi2DoStep`.
    pub fn do_step(&mut self, t: f64, h: f64) -> fmi2Status {
        const F: &str = "fmi2DoStep";
        if !self.allowed(F, mask::STEP) {
            return fmi2Error;
        }
        if !(h.is_finite() && h > 0.0) {
            return self.fail(
                F,
                &format!("communication step size must be > 0 and finite, was {h}"),
            );
        }
        if !t.is_finite() || (t - self.time).abs() > 1e-9 * self.time.abs().max(1.0) {
            return self.fail(
                F,
                &format!(
                    "currentCommunicationPoint {t} is not the FMU's time {}",
                    self.time
                ),
            );
        }
        let before = match self.refresh(F) {
            Ok(o) => o,
            Err(s) => return s,
        };
        let log = Log {
            logger: &self.logger,
        };
        let Some(model) = self.model.as_mut() else {
            return self.model_error(F, "internal error: no model after initialization");
        };
        match model.do_step(&mut self.values, t, h, &log) {
            Ok(outcome) => {
                self.dirty = false;
                self.set_time(t + h);
                to_status(before.and(outcome))
            }
            Err(reason) => self.model_error(F, &reason),
        }
    }

    /// `fmi2Get…Status` for the kinds that have a value here:
    /// `fmi2LastSuccessfulTime` and `fmi2Terminated` (always false).
    pub fn status(&self, fname: &str, kind: fmi2StatusKind) -> Result<Value, fmi2Status> {
        if !self.allowed(fname, mask::STATUS) {
            return Err(fmi2Error);
        }
        match (fname, kind) {
            ("fmi2GetRealStatus", k) if k == fmi2LastSuccessfulTime => Ok(Value::Real(self.time)),
            ("fmi2GetBooleanStatus", k) if k == fmi2Terminated => Ok(Value::Boolean(false)),
            _ => {
                self.logger.error(&format!(
                    "{fname}: status kind {kind} is not available: this FMU completes every fmi2DoStep synchronously"
                ));
                Err(fmi2Discard)
            }
        }
    }

    /// `fmi2GetFMUstate`.
    pub fn snapshot(&self) -> Snapshot<M> {
        Snapshot {
            tag: self.tag,
            state: self.state,
            values: self.values.clone(),
            model: self.model.clone(),
            dirty: self.dirty,
            start_time: self.start_time,
            time: self.time,
        }
    }

    /// Whether `s` was taken from an instance of this FMU.
    pub fn owns(&self, s: &Snapshot<M>) -> bool {
        s.tag == self.tag && s.values.0.len() == self.values.0.len()
    }

    /// `fmi2SetFMUstate`: everything, the state machine's state included.
    pub fn restore(&mut self, s: &Snapshot<M>) {
        self.state = s.state;
        self.values = s.values.clone();
        self.model = s.model.clone();
        self.dirty = s.dirty;
        self.start_time = s.start_time;
        self.time = s.time;
    }

    /// The capability flags.
    pub fn info(&self) -> &ModelInfo {
        &self.info
    }

    /// `fmi2SerializeFMUstate`: the bytes of a snapshot.
    pub fn serialize(&self, s: &Snapshot<M>) -> Vec<u8> {
        let mut out = Vec::with_capacity(64 + 9 * s.values.0.len());
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&(self.guid.len() as u32).to_le_bytes());
        out.extend_from_slice(self.guid.as_bytes());
        out.push(s.state as u8);
        out.push(u8::from(s.dirty));
        out.extend_from_slice(&s.start_time.to_bits().to_le_bytes());
        out.extend_from_slice(&s.time.to_bits().to_le_bytes());
        out.extend_from_slice(&(s.values.0.len() as u32).to_le_bytes());
        for v in &s.values.0 {
            let (tag, bits) = match *v {
                Value::Real(x) => (0u8, x.to_bits()),
                Value::Integer(x) => (1, i64::from(x) as u64),
                Value::Boolean(x) => (2, u64::from(x)),
            };
            out.push(tag);
            out.extend_from_slice(&bits.to_le_bytes());
        }
        match &s.model {
            Some(m) => {
                let mut bytes = Vec::new();
                m.serialize(&mut bytes);
                out.push(1);
                out.extend_from_slice(&(bytes.len() as u32).to_le_bytes());
                out.extend_from_slice(&bytes);
            }
            None => out.push(0),
        }
        out
    }

    /// `fmi2DeSerializeFMUstate`: a snapshot from bytes written by
    /// [`Self::serialize`] of this FMU (any instance, any process).
    pub fn deserialize(&self, bytes: &[u8]) -> Result<Snapshot<M>, String> {
        let mut r = Reader::new(bytes);
        if r.take(8)? != MAGIC {
            return Err("not a serialized state of a mintime FMU".into());
        }
        let n = r.u32()? as usize;
        if r.take(n)? != self.guid.as_bytes() {
            return Err(format!(
                "the serialized state belongs to another FMU or build (GUID is not {})",
                self.guid
            ));
        }
        let state = State::from_u8(r.u8()?).ok_or("invalid state-machine state")?;
        let dirty = r.u8()? != 0;
        let start_time = f64::from_bits(r.u64()?);
        let time = f64::from_bits(r.u64()?);
        let count = r.u32()? as usize;
        let table = self.info.table.variables();
        if count != table.len() {
            return Err(format!(
                "the serialized state has {count} values, this FMU {}",
                table.len()
            ));
        }
        let mut values = Vec::with_capacity(count);
        for var in table {
            let tag = r.u8()?;
            let bits = r.u64()?;
            let v = match (tag, var.ty()) {
                (0, Type::Real) => Value::Real(f64::from_bits(bits)),
                (1, Type::Integer) => Value::Integer(bits as i64 as i32),
                (2, Type::Boolean) => Value::Boolean(bits != 0),
                _ => {
                    return Err(format!(
                        "the serialized value of {} has the wrong type",
                        var.name
                    ))
                }
            };
            values.push(v);
        }
        let values = Values(values);
        let model = match r.u8()? {
            0 => None,
            _ => {
                let n = r.u32()? as usize;
                Some(M::deserialize(&self.info, &values, start_time, r.take(n)?)?)
            }
        };
        if !r.done() {
            return Err("trailing bytes after the serialized state".into());
        }
        Ok(Snapshot {
            tag: self.tag,
            state,
            values,
            model,
            dirty,
            start_time,
            time,
        })
    }
}

/// Reads a serialized FMU state front to back; every read past the end is
/// an error ("truncated").
pub(crate) struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    /// A reader at the start of `bytes`.
    pub(crate) fn new(bytes: &'a [u8]) -> Self {
        Self { bytes, at: 0 }
    }

    /// Whether every byte has been read.
    pub(crate) fn done(&self) -> bool {
        self.at == self.bytes.len()
    }

    pub(crate) fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self
            .at
            .checked_add(n)
            .filter(|&e| e <= self.bytes.len())
            .ok_or("the serialized state is truncated")?;
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }

    pub(crate) fn u8(&mut self) -> Result<u8, String> {
        Ok(self.take(1)?[0])
    }

    pub(crate) fn u32(&mut self) -> Result<u32, String> {
        let mut b = [0; 4];
        b.copy_from_slice(self.take(4)?);
        Ok(u32::from_le_bytes(b))
    }

    pub(crate) fn u64(&mut self) -> Result<u64, String> {
        let mut b = [0; 8];
        b.copy_from_slice(self.take(8)?);
        Ok(u64::from_le_bytes(b))
    }
}
