//! The safe layer a model implements (rust-fmi's layering: `extern "C"` →
//! [`crate::instance::Instance`] → [`Model`]). A model sees only its
//! [`Values`] (indexed by value reference), the communication points and a
//! [`Log`]; the state machine, argument checks, the table checks of every
//! get and set, FMU state handling and the panic boundary are not its
//! concern.

use std::sync::Arc;

use mintime_core::registry::AnyModel;

use crate::instance::Logger;
use crate::variables::{Table, Values};

/// How a model call went when it did not fail.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// `fmi2OK`.
    Ok,
    /// `fmi2Warning`: the model logged why.
    Warning,
}

impl Outcome {
    /// The worse of two outcomes.
    pub fn and(self, other: Outcome) -> Outcome {
        if self == Outcome::Warning || other == Outcome::Warning {
            Outcome::Warning
        } else {
            Outcome::Ok
        }
    }
}

/// The FMI version an instance, a description or an FMU is of.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Standard {
    /// FMI 2.0 (`fmi2…` functions, scalar variables).
    Fmi2,
    /// FMI 3.0 (`fmi3…` functions, array variables, event mode).
    Fmi3,
}

impl Standard {
    /// The function-name prefix, `fmi2` or `fmi3`.
    pub fn prefix(self) -> &'static str {
        match self {
            Standard::Fmi2 => "fmi2",
            Standard::Fmi3 => "fmi3",
        }
    }
}

/// `DefaultExperiment` of `modelDescription.xml`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DefaultExperiment {
    /// Start time (s).
    pub start: f64,
    /// Stop time (s).
    pub stop: f64,
    /// Communication step size (s).
    pub step: f64,
}

/// What the importer learns about a model: identity, variables,
/// capabilities. `modelDescription.xml` is written from it.
///
/// One binary may implement several FMUs ([`Model::variants`]): the
/// generic plant and learner implement one per registry model, told apart
/// by the GUID the importer passes to `fmi2Instantiate` (each FMU's
/// `modelDescription.xml` carries its own), which selects the variant and
/// with it [`ModelInfo::model`]. A model file's FMUs carry the file in
/// their resources (`resources/model.toml`, [`ModelInfo::model_file`]):
/// the binary compiles it when instantiated ([`Model::variants_of`]), and
/// its GUID covers the file's text, so an edited file is refused.
#[derive(Clone, Debug)]
pub struct ModelInfo {
    /// `modelIdentifier` (and the binary's name inside the FMU).
    pub identifier: String,
    /// One-line description.
    pub description: String,
    /// The registry model this FMU is an instance of (a built-in,
    /// [`mintime_core::registry::find`], or a model file's), if any.
    pub model: Option<&'static dyn AnyModel>,
    /// The model file the FMU packs as `resources/model.toml`, for a
    /// model that is not built in.
    pub model_file: Option<Arc<str>>,
    /// The variables.
    pub table: Table,
    /// `canGetAndSetFMUstate`.
    pub can_get_and_set_state: bool,
    /// `canSerializeFMUstate`.
    pub can_serialize_state: bool,
    /// The model has instants a communication step must not pass over
    /// ([`Model::next_event`]): FMI 3.0 `hasEventMode` and
    /// `mightReturnEarlyFromDoStep`.
    pub has_events: bool,
    /// The default experiment.
    pub experiment: DefaultExperiment,
}

impl ModelInfo {
    /// The FMI 2.0 GUID, [`ModelInfo::token`] of [`Standard::Fmi2`].
    pub fn guid(&self) -> String {
        self.token(Standard::Fmi2)
    }

    /// The same FMU for the model file `text` (packed in its resources).
    pub fn with_model_file(mut self, text: Arc<str>) -> Self {
        self.model_file = Some(text);
        self
    }

    /// The GUID (FMI 2.0) or `instantiationToken` (FMI 3.0): a 128-bit
    /// FNV-1a hash of the identifier, the registry model, the crate
    /// version, the canonical variable table, the capabilities, (for 3.0)
    /// the version and (for a model file) the file's text, so that it
    /// changes whenever the interface or the model does, the binary and
    /// the XML always agree, and every variant and version of a binary has
    /// its own.
    pub fn token(&self, standard: Standard) -> String {
        let text = format!(
            "{}\n{}\n{}\n{}{}{}{}{}",
            self.identifier,
            self.model.map_or("", |m| m.name()),
            env!("CARGO_PKG_VERSION"),
            self.table.canonical(),
            self.can_get_and_set_state,
            self.can_serialize_state,
            match standard {
                // The 2.0 text as it always was: its GUIDs keep their form.
                Standard::Fmi2 => String::new(),
                Standard::Fmi3 => format!("\nfmi3 {}", self.has_events),
            },
            // Built-ins keep the text (and the GUIDs) they always had.
            self.model_file
                .as_deref()
                .map_or(String::new(), |text| format!(
                    "\nmodel file {:016x}",
                    mintime_modelfile::content_hash(text)
                )),
        );
        let mut h: u128 = 0x6c62_272e_07bb_0142_62b8_2175_6295_c58d;
        for b in text.bytes() {
            h ^= u128::from(b);
            h = h.wrapping_mul(0x0000_0000_0100_0000_0000_0000_0000_013B);
        }
        let x = format!("{h:032x}");
        format!(
            "{{{}-{}-{}-{}-{}}}",
            &x[0..8],
            &x[8..12],
            &x[12..16],
            &x[16..20],
            &x[20..32]
        )
    }
}

/// A model's logger: debug events (category `logEvents`, only when debug
/// logging is on) and warnings (always).
pub struct Log<'a> {
    pub(crate) logger: &'a Logger,
}

impl<'a> Log<'a> {
    /// A model's logger writing through `logger` (for calling a model
    /// directly, as the tests do).
    pub fn new(logger: &'a Logger) -> Self {
        Self { logger }
    }

    /// A debug event (category `logEvents`).
    pub fn event(&self, message: &str) {
        self.logger.event(message);
    }

    /// A warning (category `logStatusWarning`); return [`Outcome::Warning`].
    pub fn warning(&self, message: &str) {
        self.logger.warning(message);
    }
}

/// A co-simulation model.
pub trait Model: Clone + Sized {
    /// Identity, variables and capabilities of the default variant.
    fn info() -> ModelInfo;

    /// Every FMU this binary implements (the default: [`Model::info`]
    /// alone). `fmi2Instantiate` picks the one whose GUID the importer
    /// passes; GUIDs must differ.
    fn variants() -> Vec<ModelInfo> {
        vec![Self::info()]
    }

    /// The FMUs this binary implements for `model`, a model file's
    /// (compiled from the FMU's `resources/model.toml` when instantiated;
    /// [`ModelInfo::model_file`] is set by the caller). By default none: a
    /// binary of built-in models only.
    fn variants_of(_model: &'static dyn AnyModel) -> Vec<ModelInfo> {
        Vec::new()
    }

    /// `fmi2ExitInitializationMode` (and outputs read during initialization
    /// mode): validates the parameters in `values` of the variant `info`,
    /// builds the model and writes the initial outputs. An error is the
    /// logged reason.
    fn initialize(
        info: &ModelInfo,
        values: &mut Values,
        start_time: f64,
        log: &Log,
    ) -> Result<Self, String>;

    /// Brings outputs that depend directly on the inputs up to date, before
    /// they are read (the inputs in `values` changed since the last call).
    fn update(&mut self, _values: &mut Values, _log: &Log) -> Result<Outcome, String> {
        Ok(Outcome::Ok)
    }

    /// The first instant in `(t, t + h]` at which a communication step
    /// from `t` must end (an input switches, a sample is due), if any; one
    /// within the model's tie tolerance of `t + h` is `t + h` itself. An
    /// FMI 3.0 `fmi3DoStep` returns early there when it is before `t + h`
    /// and the importer allows it, and reports the event to an importer
    /// that uses event mode. Only models with [`ModelInfo::has_events`].
    fn next_event(&self, _t: f64, _h: f64) -> Option<f64> {
        None
    }

    /// `fmi2DoStep`: advances from `t` (the current time) by `h > 0`, with
    /// the inputs in `values`, and writes the outputs at `t + h`.
    fn do_step(
        &mut self,
        values: &mut Values,
        t: f64,
        h: f64,
        log: &Log,
    ) -> Result<Outcome, String>;

    /// The model's part of a serialized FMU state (what `values` does not
    /// hold).
    fn serialize(&self, _out: &mut Vec<u8>) {}

    /// Rebuilds the model (of the variant `info`) from a serialized FMU
    /// state: `values` are the restored values, `bytes` what
    /// [`Model::serialize`] wrote.
    fn deserialize(
        _info: &ModelInfo,
        _values: &Values,
        _start_time: f64,
        _bytes: &[u8],
    ) -> Result<Self, String> {
        Err("this FMU cannot serialize its state (canSerializeFMUstate = false)".into())
    }
}
