//! One FMU instance: the FMI 2.0 or 3.0 co-simulation state machine around
//! a [`Model`], after the Reference FMUs (`src/fmi2Functions.c`,
//! `src/fmi3Functions.c`): every call
//! checks the mask of states it is allowed in, the GUID is checked at
//! instantiation, `fmi2DoStep` checks the communication point and step
//! size, and every get and set checks the value reference's type and, for a
//! set, whether its causality may be set in the current state.
//!
//! States: `Instantiated → InitializationMode → StepComplete → Terminated`,
//! and `Error` after a model failure (refused parameters, a failed step);
//! FMI 3.0 adds `ConfigurationMode` (from and back to `Instantiated`: the
//! structural parameters) and, when the importer uses it, `EventMode`
//! (after initialization and at the events a step stopped at).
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
use crate::fmi3::{fmi3InstanceEnvironment, fmi3LogMessageCallback};
use crate::model::{Log, Model, ModelInfo, Outcome, Standard};
use crate::variables::{Causality, Extent, Type, Value, Values};
use crate::view::{Type3, View};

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

/// Where log messages go: the importer's FMI 2.0 or 3.0 callback.
#[derive(Clone, Copy)]
enum Sink {
    Fmi2(fmi2CallbackLogger, fmi2ComponentEnvironment),
    Fmi3(fmi3LogMessageCallback, fmi3InstanceEnvironment),
}

/// The importer's logger callback with this instance's name and filters.
pub struct Logger {
    sink: Sink,
    name: CString,
    /// Per [`LOG_CATEGORIES`] entry: whether it is delivered.
    enabled: [bool; 3],
}

impl Logger {
    /// A logger from the importer's callbacks (`None`: log nothing).
    pub fn new(callbacks: Option<&fmi2CallbackFunctions>, name: &CStr, logging_on: bool) -> Self {
        Self {
            sink: Sink::Fmi2(
                callbacks.and_then(|c| c.logger),
                callbacks.map_or(core::ptr::null_mut(), |c| c.componentEnvironment),
            ),
            name: name.to_owned(),
            enabled: [logging_on, true, true],
        }
    }

    /// A logger from the importer's FMI 3.0 `logMessage` callback and
    /// `instanceEnvironment` (`None`: log nothing).
    pub fn new3(
        callback: fmi3LogMessageCallback,
        env: fmi3InstanceEnvironment,
        name: &CStr,
        logging_on: bool,
    ) -> Self {
        Self {
            sink: Sink::Fmi3(callback, env),
            name: name.to_owned(),
            enabled: [logging_on, true, true],
        }
    }

    fn log(&self, status: fmi2Status, category: usize, message: &str) {
        if !self.enabled[category] {
            return;
        }
        let category = match category {
            0 => c"logEvents",
            1 => c"logStatusWarning",
            _ => c"logStatusError",
        };
        match self.sink {
            Sink::Fmi2(Some(callback), env) => {
                let message = CString::new(message.replace('\0', " ")).unwrap_or_default();
                // SAFETY: the importer's callback, called as
                // fmi2CallbackLogger requires; the message goes through
                // "%s", never as a format.
                unsafe {
                    callback(
                        env,
                        self.name.as_ptr(),
                        status,
                        category.as_ptr(),
                        c"%s".as_ptr(),
                        message.as_ptr(),
                    );
                }
            }
            Sink::Fmi3(Some(callback), env) => {
                // FMI 3.0 passes no instance name: it leads the message.
                let text = format!("{}: {message}", self.name.to_string_lossy());
                let message = CString::new(text.replace('\0', " ")).unwrap_or_default();
                // SAFETY: the importer's callback, called as
                // fmi3LogMessageCallback requires (a plain message, no
                // format); the FMI 2.0 and 3.0 status values are the same.
                unsafe { callback(env, status, category.as_ptr(), message.as_ptr()) }
            }
            Sink::Fmi2(None, _) | Sink::Fmi3(None, _) => {}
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

/// The states of the FMI 2.0 and 3.0 co-simulation state machines that
/// this FMU can be in (it never runs a step asynchronously, has no clocks
/// and no intermediate updates).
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
    /// FMI 3.0: between `fmi3EnterConfigurationMode` and
    /// `fmi3ExitConfigurationMode` (structural parameters).
    ConfigurationMode = 32,
    /// FMI 3.0 with `eventModeUsed`: after initialization and
    /// `fmi3EnterEventMode`, until `fmi3EnterStepMode`.
    EventMode = 64,
}

impl State {
    fn from_u8(v: u8) -> Option<Self> {
        [
            State::Instantiated,
            State::InitializationMode,
            State::StepComplete,
            State::Terminated,
            State::Error,
            State::ConfigurationMode,
            State::EventMode,
        ]
        .into_iter()
        .find(|s| *s as u8 == v)
    }

    fn name(self) -> &'static str {
        match self {
            State::Instantiated => "instantiated",
            State::InitializationMode => "initialization mode",
            State::StepComplete => "step complete (FMI 3.0: step mode)",
            State::Terminated => "terminated",
            State::Error => "error",
            State::ConfigurationMode => "configuration mode",
            State::EventMode => "event mode",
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
        | Error as u8
        | ConfigurationMode as u8
        | EventMode as u8;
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
    /// `fmi3Get…`: as [`GET`], and in configuration and event mode.
    pub const GET3: u8 = GET | ConfigurationMode as u8 | EventMode as u8;
    /// `fmi3Set…`: as [`SET`], and in configuration and event mode.
    pub const SET3: u8 = SET | ConfigurationMode as u8 | EventMode as u8;
    /// `fmi3Terminate`.
    pub const TERMINATE3: u8 = StepComplete as u8 | EventMode as u8;
    /// `fmi3EnterEventMode`, `fmi3DoStep`.
    pub const STEP_MODE: u8 = StepComplete as u8;
    /// `fmi3UpdateDiscreteStates`, `fmi3EnterStepMode`.
    pub const EVENT: u8 = EventMode as u8;
    /// `fmi3GetDirectionalDerivative`, `fmi3GetAdjointDerivative`.
    pub const DERIVATIVES3: u8 =
        InitializationMode as u8 | StepComplete as u8 | EventMode as u8 | Terminated as u8;
    /// `fmi3GetOutputDerivatives`.
    pub const OUTPUT_DERIVATIVES3: u8 = StepComplete as u8 | Terminated as u8;
    /// `fmi3EnterConfigurationMode` (no tunable structural parameters: no
    /// reconfiguration mode).
    pub const CONFIGURE: u8 = Instantiated as u8;
    /// `fmi3ExitConfigurationMode`.
    pub const CONFIGURATION: u8 = ConfigurationMode as u8;
}

/// What `fmi3DoStep` reports besides its status.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepReport {
    /// `eventHandlingNeeded`: the step ended at an event and the importer
    /// uses event mode.
    pub event: bool,
    /// `earlyReturn`: the step ended before `t + h`.
    pub early: bool,
    /// `lastSuccessfulTime`.
    pub time: f64,
}

/// What `fmi3UpdateDiscreteStates` reports.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DiscreteStates {
    /// `nextEventTimeDefined` and `nextEventTime`.
    pub next_event: Option<f64>,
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

/// Magic of a serialized FMU state (format 2: with its CRC-32 at the end).
const MAGIC: &[u8; 8] = b"MTFMUST2";

/// Magic of format 1, which had no checksum: refused by name.
const MAGIC_1: &[u8; 8] = b"MTFMUST1";

/// How an FMI 3.0 importer instantiated the FMU.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Modes {
    /// `eventModeUsed`.
    pub event_mode: bool,
    /// `earlyReturnAllowed`.
    pub early_return: bool,
}

/// One instance of an FMU.
pub struct Instance<M: Model> {
    info: ModelInfo,
    standard: Standard,
    modes: Modes,
    /// The FMI 3.0 variables (empty under 2.0).
    view: Option<View>,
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
    /// `fmi2Instantiate` / `fmi3InstantiateCoSimulation`: co-simulation
    /// only, and the GUID (instantiation token) must be one of this
    /// binary's FMUs ([`Model::variants`]) of that FMI version, or of the
    /// model file in the FMU's resources (`resources`, the importer's
    /// resource location; [`Model::variants_of`]): it selects which.
    /// Refusals are logged through `logger` and return `None`.
    pub fn instantiate(
        name: &CStr,
        co_simulation: bool,
        token: &CStr,
        resources: Option<&CStr>,
        logger: Logger,
        standard: Standard,
        modes: Modes,
    ) -> Option<Box<Self>> {
        let mut variants = M::variants();
        let wanted = token.to_string_lossy();
        let (f, what) = match standard {
            Standard::Fmi2 => ("fmi2Instantiate", "GUID"),
            Standard::Fmi3 => ("fmi3InstantiateCoSimulation", "instantiationToken"),
        };
        let mut from_file = false;
        // A built-in's GUID needs no file: the resources are read only
        // when no built-in matches.
        if !variants.iter().any(|v| v.token(standard) == wanted) {
            match Self::file_variants(resources, standard) {
                Ok(found) => {
                    from_file = !found.is_empty();
                    variants.extend(found);
                }
                Err(message) => {
                    logger.error(&format!("{f}: {message}"));
                    return None;
                }
            }
        }
        let Some(info) = variants
            .iter()
            .find(|v| v.token(standard) == wanted)
            .cloned()
        else {
            let ours: Vec<String> = variants
                .iter()
                .map(|v| format!("{} {}", v.identifier, v.token(standard)))
                .collect();
            let why = if from_file {
                "the model file in the FMU's resources changed after packing, or"
            } else {
                ""
            };
            logger.error(&format!(
                "{f}: {what} {wanted} does not match this binary's ({why} modelDescription.xml of another build or FMI version?): {}",
                ours.join(", ")
            ));
            return None;
        };
        let ours = info.token(standard);
        if !co_simulation {
            logger.error(&format!(
                "{f}: {} supports co-simulation only (fmuType must be fmi2CoSimulation)",
                info.identifier
            ));
            return None;
        }
        if name.to_bytes().is_empty() {
            logger.error(&format!("{f}: the instance name must not be empty"));
            return None;
        }
        let values = info.table.start_values();
        logger.event(&format!("instantiated {} ({ours})", info.identifier));
        Some(Box::new(Self {
            tag: fnv64(&ours),
            guid: ours,
            view: (standard == Standard::Fmi3).then(|| View::of(&info.table)),
            info,
            standard,
            modes,
            logger,
            state: State::Instantiated,
            values,
            model: None,
            dirty: false,
            start_time: 0.0,
            time: 0.0,
        }))
    }

    /// The FMUs of the model file in the resource folder `resources`
    /// names (none without a location or a file there).
    fn file_variants(
        resources: Option<&CStr>,
        standard: Standard,
    ) -> Result<Vec<ModelInfo>, String> {
        let Some(location) = resources else {
            return Ok(Vec::new());
        };
        let location = location
            .to_str()
            .map_err(|_| "the resource location is not UTF-8".to_string())?;
        let Some(folder) = crate::resources::directory(location, standard)? else {
            return Ok(Vec::new());
        };
        let Some((model, text)) = crate::resources::model_file(&folder)? else {
            return Ok(Vec::new());
        };
        Ok(M::variants_of(model)
            .into_iter()
            .map(|v| v.with_model_file(text.clone()))
            .collect())
    }

    /// `fmi2…` / `fmi3…` + `function`: a function's name in this
    /// instance's FMI version.
    pub fn name(&self, function: &str) -> String {
        format!("{}{function}", self.standard.prefix())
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
        let f = self.name("SetDebugLogging");
        if !self.allowed(&f, mask::ANY) {
            return fmi2Error;
        }
        match self.logger.set(logging_on, categories) {
            Ok(()) => fmi2OK,
            Err(e) => self.fail(&f, &e),
        }
    }

    /// `fmi2SetupExperiment`: the start time; the stop time and tolerance
    /// are not used (the plant integrates at its own tolerance, like the
    /// simulated plant of the core).
    pub fn setup_experiment(&mut self, start: f64, stop: Option<f64>) -> fmi2Status {
        self.experiment("fmi2SetupExperiment", start, stop)
    }

    fn experiment(&mut self, f: &str, start: f64, stop: Option<f64>) -> fmi2Status {
        if !self.allowed(f, mask::INSTANTIATED) {
            return fmi2Error;
        }
        if !start.is_finite() {
            return self.fail(f, &format!("start time must be finite, was {start}"));
        }
        if let Some(stop) = stop {
            if stop < start || stop.is_nan() {
                return self.fail(
                    f,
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
        if !self.allowed(&self.name("EnterInitializationMode"), mask::INSTANTIATED) {
            return fmi2Error;
        }
        self.state = State::InitializationMode;
        self.dirty = true;
        fmi2OK
    }

    /// `fmi3EnterInitializationMode`: the experiment (start and stop time;
    /// the tolerance is not used) and initialization mode.
    pub fn enter_initialization_mode3(&mut self, start: f64, stop: Option<f64>) -> fmi2Status {
        match self.experiment("fmi3EnterInitializationMode", start, stop) {
            s if s == fmi2OK => self.enter_initialization_mode(),
            s => s,
        }
    }

    /// `fmi3EnterConfigurationMode`: the structural parameters may be set.
    pub fn enter_configuration_mode(&mut self) -> fmi2Status {
        const F: &str = "fmi3EnterConfigurationMode";
        if !self.allowed(F, mask::CONFIGURE) {
            return fmi2Error;
        }
        if !self
            .info
            .table
            .variables()
            .iter()
            .any(|v| v.causality == Causality::StructuralParameter)
        {
            return self.fail(F, "this FMU has no structural parameters");
        }
        self.state = State::ConfigurationMode;
        fmi2OK
    }

    /// `fmi3ExitConfigurationMode`: back to instantiated; the entries of an
    /// array beyond its new size are unused and set to 0.
    pub fn exit_configuration_mode(&mut self) -> fmi2Status {
        if !self.allowed("fmi3ExitConfigurationMode", mask::CONFIGURATION) {
            return fmi2Error;
        }
        for a in self.info.table.arrays() {
            if let Extent::Structural { capacity, .. } = a.extent {
                for k in a.extent.len(&self.values)..capacity {
                    let slot = &mut self.values.0[a.first as usize + k];
                    *slot = match *slot {
                        Value::Real(_) => Value::Real(0.0),
                        Value::Integer(_) => Value::Integer(0),
                        Value::Boolean(_) => Value::Boolean(false),
                    };
                }
            }
        }
        self.state = State::Instantiated;
        fmi2OK
    }

    /// `fmi2ExitInitializationMode`: the model validates its parameters and
    /// starts; a refusal is logged and the instance enters the error state.
    pub fn exit_initialization_mode(&mut self) -> fmi2Status {
        let f = self.name("ExitInitializationMode");
        let f = f.as_str();
        if !self.allowed(f, mask::INIT) {
            return fmi2Error;
        }
        let log = Log {
            logger: &self.logger,
        };
        match M::initialize(&self.info, &mut self.values, self.start_time, &log) {
            Ok(model) => {
                self.model = Some(model);
                self.dirty = false;
                // FMI 3.0: initialization ends in event mode when the
                // importer uses it.
                self.state = if self.modes.event_mode {
                    State::EventMode
                } else {
                    State::StepComplete
                };
                fmi2OK
            }
            Err(reason) => self.model_error(f, &reason),
        }
    }

    /// `fmi3EnterEventMode` (only when the importer uses event mode).
    pub fn enter_event_mode(&mut self) -> fmi2Status {
        const F: &str = "fmi3EnterEventMode";
        if !self.allowed(F, mask::STEP_MODE) {
            return fmi2Error;
        }
        if !self.modes.event_mode {
            return self.fail(
                F,
                "event mode is not used: the instance was created with eventModeUsed = false",
            );
        }
        self.state = State::EventMode;
        fmi2OK
    }

    /// `fmi3EnterStepMode`.
    pub fn enter_step_mode(&mut self) -> fmi2Status {
        if !self.allowed("fmi3EnterStepMode", mask::EVENT) {
            return fmi2Error;
        }
        self.state = State::StepComplete;
        fmi2OK
    }

    /// `fmi3UpdateDiscreteStates`: the outputs at the event are brought up
    /// to date (the measurement set in event mode is taken as at a
    /// communication point); no discrete state needs another pass, and the
    /// next event is the model's next switching or sample instant.
    pub fn update_discrete_states(&mut self) -> Result<DiscreteStates, fmi2Status> {
        const F: &str = "fmi3UpdateDiscreteStates";
        if !self.allowed(F, mask::EVENT) {
            return Err(fmi2Error);
        }
        self.refresh(F)?;
        let next_event = self
            .model
            .as_ref()
            .and_then(|m| m.next_event(self.time, f64::INFINITY));
        Ok(DiscreteStates { next_event })
    }

    /// `fmi2Terminate` / `fmi3Terminate`.
    pub fn terminate(&mut self) -> fmi2Status {
        let allowed = match self.standard {
            Standard::Fmi2 => mask::STEP,
            Standard::Fmi3 => mask::TERMINATE3,
        };
        if !self.allowed(&self.name("Terminate"), allowed) {
            return fmi2Error;
        }
        self.state = State::Terminated;
        fmi2OK
    }

    /// `fmi2Reset`: back to the state right after instantiation.
    pub fn reset(&mut self) -> fmi2Status {
        if !self.allowed(&self.name("Reset"), mask::ANY) {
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
            State::StepComplete | State::Terminated | State::EventMode => {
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
            State::Instantiated | State::Error | State::ConfigurationMode => Ok(Outcome::Ok),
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
            if let Err(s) = self.settable(fname, vr) {
                return s;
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

    /// Whether the variable `vr` may be set now; the logged refusal says
    /// why not.
    fn settable(&self, fname: &str, vr: u32) -> Result<(), fmi2Status> {
        let v = &self.info.table.variables()[vr as usize];
        let configuring = self.state == State::ConfigurationMode;
        let initializing = matches!(self.state, State::Instantiated | State::InitializationMode);
        let ok = match (v.causality, self.standard) {
            (Causality::Input, _) => !configuring,
            (Causality::StructuralParameter, Standard::Fmi3) => configuring,
            (Causality::Parameter | Causality::StructuralParameter, _) => initializing,
            (Causality::Output | Causality::Independent, _) => false,
        };
        if ok {
            return Ok(());
        }
        let exit = self.name("ExitInitializationMode");
        let why = match v.causality {
            _ if configuring => "not a structural parameter: configuration mode sets structural parameters only".to_string(),
            Causality::Parameter => format!("a fixed parameter: set it before {exit}"),
            Causality::StructuralParameter => {
                "a structural parameter: set it in configuration mode (fmi3EnterConfigurationMode after instantiation)".to_string()
            }
            Causality::Output => "an output".to_string(),
            _ => "the independent variable".to_string(),
        };
        Err(self.fail(
            fname,
            &format!(
                "{} (value reference {vr}) cannot be set: it is {why}",
                v.name
            ),
        ))
    }

    /// The FMI 3.0 variables of `vrs` (of type `ty`) and their values'
    /// count, which must be `n_values`.
    fn resolve3(
        &self,
        fname: &str,
        ty: Type3,
        vrs: &[u32],
        n_values: usize,
    ) -> Result<Vec<(u32, usize)>, fmi2Status> {
        let Some(view) = &self.view else {
            return Err(self.fail(fname, "internal error: an FMI 2.0 instance"));
        };
        let mut out = Vec::with_capacity(vrs.len());
        let mut total = 0usize;
        for &vr in vrs {
            match view.get(vr) {
                Some(e) if e.ty == ty => {
                    let n = e.len(&self.values);
                    total += n;
                    out.push((vr, n));
                }
                Some(e) => {
                    return Err(self.fail(
                        fname,
                        &format!(
                            "value reference {vr} ({}) is a {}, not a {}",
                            e.name,
                            e.ty.as_str(),
                            ty.as_str()
                        ),
                    ))
                }
                None => return Err(self.fail(fname, &format!("unknown value reference {vr}"))),
            }
        }
        if total != n_values {
            return Err(self.fail(
                fname,
                &format!(
                    "nValues = {n_values}, but the {} variables hold {total} values",
                    vrs.len()
                ),
            ));
        }
        Ok(out)
    }

    /// The checks of an FMI 3.0 get or set of a type no variable has
    /// (`fmi3GetBinary`, `fmi3SetClock`, …): the state (`allowed`), then
    /// every value reference is refused by its type; no value reference is
    /// a success.
    pub fn check_absent3(
        &self,
        fname: &str,
        allowed: u8,
        ty: Type3,
        vrs: &[u32],
        n_values: usize,
    ) -> fmi2Status {
        if !self.allowed(fname, allowed) {
            return fmi2Error;
        }
        match self.resolve3(fname, ty, vrs, n_values) {
            Ok(_) => fmi2OK,
            Err(s) => s,
        }
    }

    /// `fmi3Get…`: checks state, value references, types and the number of
    /// values (arrays in element order), brings outputs up to date, then
    /// writes every value.
    pub fn get3(
        &mut self,
        fname: &str,
        ty: Type3,
        vrs: &[u32],
        n_values: usize,
        out: &mut dyn FnMut(usize, Value),
    ) -> fmi2Status {
        if !self.allowed(fname, mask::GET3) {
            return fmi2Error;
        }
        let vars = match self.resolve3(fname, ty, vrs, n_values) {
            Ok(v) => v,
            Err(s) => return s,
        };
        if vrs.is_empty() {
            return fmi2OK;
        }
        let outcome = match self.refresh(fname) {
            Ok(o) => o,
            Err(s) => return s,
        };
        let mut i = 0;
        for (vr, n) in vars {
            for k in 0..n {
                out(i, self.values.0[vr as usize + k]);
                i += 1;
            }
        }
        to_status(outcome)
    }

    /// `fmi3Set…`: checks state, value references, types, the number of
    /// values, causality and (structural parameters) range first, then sets
    /// them all. `value(i)` is `None` when the `i`-th value does not fit
    /// the variable's storage.
    pub fn set3(
        &mut self,
        fname: &str,
        ty: Type3,
        vrs: &[u32],
        n_values: usize,
        value: &dyn Fn(usize) -> Result<Value, String>,
    ) -> fmi2Status {
        if !self.allowed(fname, mask::SET3) {
            return fmi2Error;
        }
        let vars = match self.resolve3(fname, ty, vrs, n_values) {
            Ok(v) => v,
            Err(s) => return s,
        };
        let mut i = 0;
        let mut new = Vec::with_capacity(n_values);
        for &(vr, n) in &vars {
            if let Err(s) = self.settable(fname, vr) {
                return s;
            }
            let name = &self.info.table.variables()[vr as usize].name;
            let dimension = self.info.table.dimension_capacity(vr);
            for k in 0..n {
                let v = match value(i) {
                    Ok(v) => v,
                    Err(why) => {
                        return self.fail(
                            fname,
                            &format!("values[{i}] for {name} (value reference {vr}): {why}"),
                        )
                    }
                };
                if let Some(capacity) = dimension {
                    match v {
                        Value::Integer(d) if d >= 1 && d as usize <= capacity => {}
                        _ => {
                            return self.fail(
                                fname,
                                &format!(
                                    "{name} = {} must be in 1..={capacity} (it sizes the arrays)",
                                    Value::xml(v)
                                ),
                            )
                        }
                    }
                }
                new.push((vr as usize + k, v));
                i += 1;
            }
        }
        for (slot, v) in new {
            self.values.0[slot] = v;
        }
        if !vrs.is_empty() {
            self.dirty = true;
        }
        fmi2OK
    }

    /// `fmi2DoStep`.
    pub fn do_step(&mut self, t: f64, h: f64) -> fmi2Status {
        self.step("fmi2DoStep", t, h, false).0
    }

    /// `fmi3DoStep`: as `fmi2DoStep`; when the importer allows early
    /// return, the step ends at the model's first event before `t + h`
    /// ([`Model::next_event`]), and `eventHandlingNeeded` tells an importer
    /// that uses event mode that the step ended at one.
    pub fn do_step3(&mut self, t: f64, h: f64) -> (fmi2Status, StepReport) {
        self.step("fmi3DoStep", t, h, true)
    }

    fn step(&mut self, f: &str, t: f64, h: f64, fmi3: bool) -> (fmi2Status, StepReport) {
        let mut report = StepReport {
            event: false,
            early: false,
            time: self.time,
        };
        if !self.allowed(f, mask::STEP) {
            return (fmi2Error, report);
        }
        if !(h.is_finite() && h > 0.0) {
            let s = self.fail(
                f,
                &format!("communication step size must be > 0 and finite, was {h}"),
            );
            return (s, report);
        }
        if !t.is_finite() || (t - self.time).abs() > 1e-9 * self.time.abs().max(1.0) {
            let s = self.fail(
                f,
                &format!(
                    "currentCommunicationPoint {t} is not the FMU's time {}",
                    self.time
                ),
            );
            return (s, report);
        }
        let before = match self.refresh(f) {
            Ok(o) => o,
            Err(s) => return (s, report),
        };
        let log = Log {
            logger: &self.logger,
        };
        let Some(model) = self.model.as_mut() else {
            let s = self.model_error(f, "internal error: no model after initialization");
            return (s, report);
        };
        let event = if fmi3 { model.next_event(t, h) } else { None };
        let (end, h) = match event {
            Some(te) if self.modes.early_return && te < t + h => {
                report.early = true;
                (te, te - t)
            }
            _ => (t + h, h),
        };
        report.event = self.modes.event_mode && event.is_some_and(|te| te <= end);
        match model.do_step(&mut self.values, t, h, &log) {
            Ok(outcome) => {
                self.dirty = false;
                self.set_time(end);
                report.time = end;
                (to_status(before.and(outcome)), report)
            }
            Err(reason) => (self.model_error(f, &reason), report),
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
        // A flipped bit anywhere is caught before any field is believed.
        let crc = crc32fast::hash(&out);
        out.extend_from_slice(&crc.to_le_bytes());
        out
    }

    /// `fmi2DeSerializeFMUstate`: a snapshot from bytes written by
    /// [`Self::serialize`] of this FMU (any instance, any process).
    ///
    /// Refused, with the reason: another format or FMU, a checksum that
    /// does not match (a flipped bit), and any value this FMU could not
    /// have held (a non-finite or backward time, and what the model's own
    /// [`Model::deserialize`] refuses).
    pub fn deserialize(&self, bytes: &[u8]) -> Result<Snapshot<M>, String> {
        match bytes.get(..8) {
            Some(m) if m == MAGIC => {}
            Some(m) if m == MAGIC_1 => {
                return Err(
                    "a serialized state of an older mintime FMU (format 1, without \
                            a checksum): serialize it again with this FMU"
                        .into(),
                )
            }
            _ => return Err("not a serialized state of a mintime FMU".into()),
        }
        let Some((body, crc)) = bytes.split_last_chunk::<4>() else {
            return Err("truncated serialized state".into());
        };
        let (stored, computed) = (u32::from_le_bytes(*crc), crc32fast::hash(body));
        if stored != computed {
            return Err(format!(
                "the serialized state is corrupt or truncated ({} bytes): its CRC-32 is {stored:08x}, its bytes give {computed:08x}",
                bytes.len()
            ));
        }
        let mut r = Reader::new(body);
        r.take(8)?;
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
        if !(start_time.is_finite() && time.is_finite() && time >= start_time) {
            return Err(format!(
                "the serialized times are not finite and ordered (start {start_time}, time {time})"
            ));
        }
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
