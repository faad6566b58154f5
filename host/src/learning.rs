//! The learning experiment (paper eq. 12 and Table 1) with the plant in the
//! loop, for any registered model, resumable from a JSON state file.
//!
//! One session: look the model up in the core's registry, run trials on a
//! [`Plant`] (a simulated one of the registry's model; for the acrobot also
//! the serial link's board), record each measurement through the
//! dimension-erased learner ([`AnyModel::learn_record`]), save the state
//! after every trial, and finish with Table 1's quantities (for the acrobot
//! side by side with the paper's).
//!
//! The state file holds the experiment's settings (a resumed run must be
//! the same experiment), the learner's state and the per-trial history. It
//! is written to a temporary file and renamed, so a kill at any instant
//! leaves either the previous or the new state, never half of one. Every
//! number round-trips exactly through JSON, and the simulated plant's noise
//! is seeded per trial, so a killed and restarted run ends exactly where an
//! uninterrupted one does.
//!
//! A trial that fails (the plant reports an error, or the measurement is
//! refused: non-finite samples, wrong final time) is reported, never used,
//! and run again up to `retries` times; then the session stops with its
//! state saved.

use std::path::{Path, PathBuf};
use std::time::Instant;

use mintime_core::learn::{
    FitTest, JacobianSource, LearnSettings, LearnerState, Measurement, ModelFit, NoiseTest,
    Optimality, Plant, TrialOutcome,
};
pub use mintime_core::limits::{CAPACITY, SAMPLES};
use mintime_core::model::Parameters;
use mintime_core::models::AcrobotParams;
pub use mintime_core::registry::LearnerKind;
use mintime_core::registry::{AnyModel, Sampling};
use mintime_core::solver::{Settings, Status};
use mintime_core::Schedule;
use serde::{Deserialize, Serialize};

use crate::error::CliError;
pub use crate::models::FileRef;

/// A learned schedule.
pub type Sched = Schedule<CAPACITY>;
/// One trial's measurement of the acrobot (the boards' plant).
pub type Meas = Measurement<4, SAMPLES>;

/// The paper's Table 1.
pub mod paper_table {
    /// True minimum time of the actual plant (s).
    pub const TRUE_TF: f64 = 7.5512;
    /// Learned minimum time (s).
    pub const LEARNED_TF: f64 = 7.5930;
    /// Error of the learned time (%).
    pub const PERCENT_ERROR: f64 = 0.5544;
    /// Terminal error 1-norm of the model-based schedule on the plant
    /// ("about 6").
    pub const MODEL_BASED_TERMINAL_ERROR: f64 = 6.0;
}

/// What defines an experiment; a state file can only resume the same one.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Experiment {
    /// The model's name.
    pub model: String,
    /// The model file the model came from (`--model-file`), if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model_file: Option<FileRef>,
    /// The model file the simulated plant came from (`--plant-file`), if
    /// any; otherwise the plant is the model with [`Self::plant_params`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plant_file: Option<FileRef>,
    /// The model's parameter values, in its table's order.
    pub model_params: Vec<f64>,
    /// The plant's parameter values (used by a simulated plant, and for
    /// the true optimum).
    pub plant_params: Vec<f64>,
    /// Learner.
    pub learner: LearnerKind,
    /// The paper learner's gains.
    pub gains: (f64, f64),
    /// The paper learner's Jacobian.
    pub jacobian: JacobianSource,
    /// Measurement noise (standard deviation).
    pub noise: f64,
    /// Noise seed.
    pub seed: u64,
    /// Sample period (s).
    pub period: f64,
    /// The initial schedule: signed intervals, one list per input.
    pub initial: Vec<Vec<f64>>,
    /// Description of the plant (`sim`, `mock`, `serial:…`).
    pub plant_kind: String,
    /// Converged once the terminal error (∞-norm) is at most this and the
    /// update below the step tolerance.
    #[serde(default = "default_terminal_tol")]
    pub terminal_tol: f64,
    /// The simulated plant's actuator lag (s; `0`: none): an effect the
    /// model lacks.
    #[serde(default)]
    pub input_lag: f64,
}

fn default_terminal_tol() -> f64 {
    LearnSettings::default().terminal_tol
}

/// The terminal tolerance the firmware's board measures to (`--plant
/// qemu`, and `virtual`, which runs its tasks): its plant runs in `f32`, whose rounding leaves a floor of a few
/// `1e-6` on the acrobot's terminal state (`firmware/README.md`).
pub const BOARD_TERMINAL_TOL: f64 = 1e-5;

impl Experiment {
    /// The paper's experiment with the given learner: the acrobot's
    /// default experiment.
    pub fn paper(learner: LearnerKind) -> Self {
        Self::default_for(acrobot(), learner).expect("the acrobot's default experiment is valid")
    }

    /// `model`'s default experiment: the model nominal, the plant with the
    /// model's documented mismatch, its default guess.
    pub fn default_for(model: &dyn AnyModel, learner: LearnerKind) -> Result<Self, CliError> {
        let core = || CliError::core("the model's default experiment");
        let nominal = model.values_with(&[]).map_err(core())?;
        let plant = model.plant_values().map_err(core())?;
        let guess: Sched = model.guess(&nominal).map_err(core())?;
        Ok(Self {
            model: model.name().into(),
            model_file: None,
            plant_file: None,
            model_params: nominal.to_vec(),
            plant_params: plant.to_vec(),
            learner,
            gains: (0.05, 0.0125),
            jacobian: JacobianSource::Model,
            noise: 0.0,
            seed: 1,
            period: 0.01,
            initial: (0..guess.inputs())
                .map(|j| guess.signed(j).collect())
                .collect(),
            plant_kind: "sim".into(),
            terminal_tol: default_terminal_tol(),
            input_lag: 0.0,
        })
    }

    /// The learning settings of this experiment.
    pub fn settings(&self) -> LearnSettings {
        LearnSettings {
            gains: self.gains,
            jacobian: self.jacobian,
            terminal_tol: self.terminal_tol,
            ..LearnSettings::default()
        }
    }

    /// The model: the registry's, or the model file's (unchanged since
    /// the experiment was defined).
    pub fn registered(&self) -> Result<&'static dyn AnyModel, CliError> {
        match &self.model_file {
            Some(file) => load_unchanged(file),
            None => mintime_core::registry::find(&self.model)
                .ok_or_else(|| CliError::Usage(format!("unknown model '{}'", self.model))),
        }
    }

    /// The simulated plant's model: the plant file's, or the model.
    pub fn plant_model(&self) -> Result<&'static dyn AnyModel, CliError> {
        match &self.plant_file {
            Some(file) => load_unchanged(file),
            None => self.registered(),
        }
    }

    /// The initial schedule.
    pub fn initial_schedule(&self) -> Result<Sched, CliError> {
        let refs: Vec<&[f64]> = self.initial.iter().map(Vec::as_slice).collect();
        Sched::from_signed_inputs(&refs).map_err(CliError::usage("the initial schedule"))
    }

    /// The plant's parameters as an acrobot's (the boards' one built-in;
    /// any other plant reaches a board as a model file's compiled model).
    pub fn acrobot_plant(&self) -> Result<AcrobotParams, CliError> {
        if self.model != "acrobot" || self.model_file.is_some() || self.plant_file.is_some() {
            return Err(CliError::Usage(format!(
                "the boards (--plant mock, virtual, serial, tcp, qemu) carry the acrobot as their \
                 one built-in; model {} runs on a board from its model file \
                 (--model-file models/{}.toml; not on mock), or learns on --plant sim",
                self.model, self.model
            )));
        }
        acrobot_params(&self.plant_params)
    }
}

/// Refuses a plant whose states or inputs are not the model's.
pub fn same_dimensions(model: &dyn AnyModel, plant: &dyn AnyModel) -> Result<(), CliError> {
    if (plant.states().len(), plant.inputs()) == (model.states().len(), model.inputs()) {
        return Ok(());
    }
    Err(CliError::Usage(format!(
        "the plant {} has {} states and {} inputs; the model {} has {} and {}",
        plant.name(),
        plant.states().len(),
        plant.inputs(),
        model.name(),
        model.states().len(),
        model.inputs()
    )))
}

/// Why a saved experiment cannot resume as `now` because one of its model
/// files changed (the same path, another content hash), if it is so.
fn changed_file(saved: &Experiment, now: &Experiment) -> Option<String> {
    let pairs = [
        (&saved.model_file, &now.model_file),
        (&saved.plant_file, &now.plant_file),
    ];
    pairs.into_iter().find_map(|(s, n)| match (s, n) {
        (Some(s), Some(n)) if s.path == n.path && s.hash != n.hash => Some(format!(
            "the model file {} changed since the state was saved (content hash {} then, {} now); \
             restore it, or start a new --state",
            s.path, s.hash, n.hash
        )),
        _ => None,
    })
}

/// A model file, refused if its text changed since `file` was recorded.
fn load_unchanged(file: &FileRef) -> Result<&'static dyn AnyModel, CliError> {
    let (model, now) = crate::models::load_file(Path::new(&file.path))?;
    if now.hash != file.hash {
        return Err(CliError::Usage(format!(
            "the model file {} changed since the experiment was defined (content hash {} then, {} now); \
             restore it, or start a new --state",
            file.path, file.hash, now.hash
        )));
    }
    Ok(model)
}

/// The registry's acrobot.
fn acrobot() -> &'static dyn AnyModel {
    mintime_core::registry::find("acrobot").expect("the acrobot is registered")
}

/// Acrobot parameters from values in the table's order.
pub fn acrobot_params(values: &[f64]) -> Result<AcrobotParams, CliError> {
    let changes: Vec<(&str, f64)> = AcrobotParams::NAMES
        .iter()
        .copied()
        .zip(values.iter().copied())
        .collect();
    if changes.len() != AcrobotParams::NAMES.len() || values.len() != changes.len() {
        return Err(CliError::Usage(
            "the acrobot needs 10 parameter values".into(),
        ));
    }
    AcrobotParams::nominal()
        .with_all(&changes)
        .map_err(CliError::usage("acrobot parameters"))
}

/// A trial that could not be used.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FailedTrial {
    /// The trial index it was meant to be.
    pub trial: usize,
    /// Attempt number (0 = first).
    pub attempt: usize,
    /// Why.
    pub reason: String,
}

/// What the state file holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SavedState {
    /// Format version.
    pub version: u32,
    /// The experiment.
    pub experiment: Experiment,
    /// The learner's state.
    pub learner: LearnerState<CAPACITY>,
    /// Every recorded trial.
    pub history: Vec<TrialOutcome>,
    /// Every failed attempt.
    pub failures: Vec<FailedTrial>,
}

const STATE_VERSION: u32 = 2;

/// The largest state file read (bytes): 3000 trials of the acrobot take
/// about 2 MB, so this is far above any real session and far below what
/// would hurt.
pub const MAX_STATE_BYTES: u64 = 64 << 20;

/// Refuses a state path that exists but is not a regular file (a device,
/// a directory, a FIFO): reading one may never end, and the atomic rename
/// would replace it.
fn check_state_path(path: &Path) -> Result<Option<std::fs::Metadata>, CliError> {
    match std::fs::metadata(path) {
        Ok(m) if m.is_file() => Ok(Some(m)),
        Ok(_) => Err(CliError::Usage(format!(
            "{} is not a regular file; --state must name a file (it is created if missing)",
            path.display()
        ))),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(CliError::Usage(format!("reading {}: {e}", path.display()))),
    }
}

/// Held while a state file is written: whoever reports the state after an
/// interruption takes it first, so that it reads a finished file and no
/// later one is written under it.
pub static SAVE_LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// The file a state path names: a symbolic link is followed (to its
/// target, which the atomic rename then replaces, not the link), also when
/// the target does not exist yet.
fn resolve_state_path(path: &Path) -> PathBuf {
    let mut resolved = path.to_path_buf();
    // A bounded walk: a loop of links ends as the path it reached.
    for _ in 0..40 {
        match std::fs::read_link(&resolved) {
            Ok(target) => {
                resolved = match resolved.parent() {
                    Some(dir) if target.is_relative() => dir.join(target),
                    _ => target,
                }
            }
            Err(_) => break,
        }
    }
    resolved
}

/// `name` with `suffix` appended (`run.json` → `run.json.tmp`).
fn sibling(path: &Path, suffix: &str) -> PathBuf {
    let mut name = path.as_os_str().to_owned();
    name.push(suffix);
    PathBuf::from(name)
}

/// The lock a session holds on its state file for as long as it runs: an
/// advisory lock (`flock`) on `FILE.lock`, which the system releases when
/// the process ends, however it ends. A second session on the same file
/// is refused at once (exit 2), instead of both writing it.
#[derive(Debug)]
pub struct StateLock {
    _held: std::fs::File,
}

/// Takes the state file's lock, and refuses a state file the user made
/// read-only (writing it by a rename would change it anyway).
pub fn lock_state(path: &Path) -> Result<StateLock, CliError> {
    let target = resolve_state_path(path);
    if let Ok(meta) = std::fs::metadata(&target) {
        if meta.permissions().readonly() {
            return Err(CliError::Usage(format!(
                "{} is read-only: a learning session writes its state after every trial (make it writable, or give another --state)",
                path.display()
            )));
        }
    }
    let lock_path = sibling(&target, ".lock");
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&lock_path)
        .map_err(|e| CliError::Usage(format!("locking {}: {e}", lock_path.display())))?;
    use std::os::fd::AsRawFd;
    // SAFETY: `flock` on a descriptor this function owns (open above);
    // it touches no memory. (`File::try_lock` needs Rust 1.89, above the
    // workspace's MSRV.)
    let locked = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
    if locked == 0 {
        return Ok(StateLock { _held: file });
    }
    let e = std::io::Error::last_os_error();
    Err(CliError::Usage(match e.raw_os_error() {
        Some(libc::EWOULDBLOCK) => format!(
            "{} is in use by another mintime learn (its lock {} is held); wait for it to end, or give another --state",
            path.display(),
            lock_path.display()
        ),
        _ => format!("locking {}: {e}", lock_path.display()),
    }))
}

/// Writes the state atomically (temporary file, then rename) to the file
/// `path` names (a symbolic link's target), keeping its permissions.
pub fn save_state(path: &Path, state: &SavedState) -> Result<(), CliError> {
    let _saving = SAVE_LOCK.lock().unwrap_or_else(|e| e.into_inner());
    let target = resolve_state_path(path);
    let existing = check_state_path(&target)?;
    let text = serde_json::to_string_pretty(state).map_err(CliError::Json)?;
    let tmp = sibling(&target, ".tmp");
    let io = |e: std::io::Error| CliError::State(format!("saving {}: {e}", path.display()));
    std::fs::write(&tmp, text).map_err(io)?;
    if let Some(meta) = existing {
        std::fs::set_permissions(&tmp, meta.permissions()).map_err(io)?;
    }
    std::fs::rename(&tmp, &target).map_err(io)
}

/// Reads a state file; `None` when it does not exist. Only a regular file
/// of at most [`MAX_STATE_BYTES`] is read.
pub fn load_state(path: &Path) -> Result<Option<SavedState>, CliError> {
    use std::io::Read;
    let read_error =
        |e: std::io::Error| CliError::Usage(format!("reading {}: {e}", path.display()));
    let Some(meta) = check_state_path(path)? else {
        return Ok(None);
    };
    let too_big = || {
        CliError::Usage(format!(
            "{} is larger than {} MiB, the limit of a state file",
            path.display(),
            MAX_STATE_BYTES >> 20
        ))
    };
    if meta.len() > MAX_STATE_BYTES {
        return Err(too_big());
    }
    let mut text = String::new();
    std::fs::File::open(path)
        .map_err(read_error)?
        // The file may grow after the check.
        .take(MAX_STATE_BYTES + 1)
        .read_to_string(&mut text)
        .map_err(read_error)?;
    if text.len() as u64 > MAX_STATE_BYTES {
        return Err(too_big());
    }
    let not_a_state = |e: &dyn std::fmt::Display| {
        CliError::Usage(format!("{} is not a learning state: {e}", path.display()))
    };
    let mut json = serde_json::Deserializer::from_str(&text);
    let state: SavedState = serde_path_to_error::deserialize(&mut json).map_err(|e| {
        // The field's path first (`learner.schedule.arcs[0].duration: …`).
        match e.path().to_string() {
            at if at == "." => not_a_state(e.inner()),
            at => not_a_state(&format!("{at}: {}", e.inner())),
        }
    })?;
    json.end().map_err(|e| not_a_state(&e))?;
    if state.version != STATE_VERSION {
        return Err(CliError::Usage(format!(
            "{} has state version {}, expected {STATE_VERSION}",
            path.display(),
            state.version
        )));
    }
    Ok(Some(state))
}

impl SavedState {
    /// The state checked as a whole (issue 27, item 4): what JSON's types
    /// let through but no run writes. The error names the field. The
    /// flags are not believed: `converged` must be what the last trial
    /// says, and that trial must have met the test it claims. `model` is
    /// the experiment's.
    pub fn consistent(&self, path: &Path, model: &dyn AnyModel) -> Result<(), CliError> {
        self.consistent_with(model).map_err(|e| {
            CliError::Usage(format!(
                "{} is not a consistent learning state: {e}",
                path.display()
            ))
        })
    }

    fn consistent_with(&self, model: &dyn AnyModel) -> Result<(), String> {
        self.consistent_parts(model)?;
        // What the learner derives at its start is derived again, not
        // trusted: the run-away bound's reference time.
        let e = &self.experiment;
        let fresh = e
            .initial_schedule()
            .map_err(|err| format!("experiment.initial: {err}"))
            .and_then(|initial| {
                let (x0, xf) = model
                    .task(&e.model_params)
                    .map_err(|err| format!("experiment.model_params: {err}"))?;
                model
                    .learn_start(
                        e.learner,
                        &e.model_params,
                        (&x0, &xf),
                        &initial,
                        &e.settings(),
                    )
                    .map_err(|err| format!("learner: {err}"))
            })?;
        // A state saved before the reference was kept has none, and its
        // learner bounds by the first schedule alone.
        let bits = |t: Option<f64>| t.map(f64::to_bits);
        if self.learner.reference_tf.is_some()
            && bits(fresh.reference_tf) != bits(self.learner.reference_tf)
        {
            return Err(format!(
                "learner.reference_tf is {:?}, the model's optimum from the experiment's initial schedule is {:?}",
                self.learner.reference_tf, fresh.reference_tf
            ));
        }
        Ok(())
    }

    fn consistent_parts(&self, model: &dyn AnyModel) -> Result<(), String> {
        let learner = &self.learner;
        let schedule = &learner.schedule;
        schedule
            .validate()
            .map_err(|e| format!("learner.schedule: {e}"))?;
        if schedule.inputs() != model.inputs() {
            return Err(format!(
                "learner.schedule.inputs is {}, model {} has {} input(s)",
                schedule.inputs(),
                model.name(),
                model.inputs()
            ));
        }
        if learner.trial != self.history.len() {
            return Err(format!(
                "learner.trial is {}, history holds {} trials",
                learner.trial,
                self.history.len()
            ));
        }
        if learner.estimates > learner.trial {
            return Err(format!(
                "learner.estimates is {}, more than the {} trials",
                learner.estimates, learner.trial
            ));
        }
        let finite = |what: &str, values: &[f64]| match values.iter().position(|v| !v.is_finite()) {
            Some(k) => Err(format!("{what}[{k}] is not finite")),
            None => Ok(()),
        };
        finite("learner.parameters", &learner.parameters)?;
        finite("learner.bias", &learner.bias)?;
        if !learner.bias.is_empty() && learner.bias.len() != model.states().len() {
            return Err(format!(
                "learner.bias has {} entries, model {} has {} states",
                learner.bias.len(),
                model.name(),
                model.states().len()
            ));
        }
        for (k, outcome) in self.history.iter().enumerate() {
            let at = |field: &str| format!("history[{k}].{field}");
            if outcome.trial != k {
                return Err(format!(
                    "{} is {}, expected {k}",
                    at("trial"),
                    outcome.trial
                ));
            }
            for (field, v) in [
                ("tf", outcome.tf),
                ("terminal_error", outcome.terminal_error),
                ("terminal_error_l1", outcome.terminal_error_l1),
                ("step", outcome.step),
            ] {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(format!("{} is {v}, not finite and non-negative", at(field)));
                }
            }
            if outcome.tf == 0.0 || outcome.intervals == 0 {
                return Err(format!("{}: a trial of no time or no interval", at("tf")));
            }
            if let Some(t) = &outcome.noise_test {
                if !(t.chi2.is_finite() && t.chi2 >= 0.0 && t.sigma.is_finite() && t.sigma >= 0.0)
                    || t.passed != (t.dof > 0 && t.chi2 <= t.threshold)
                    || (t.threshold - mintime_core::learn::noise::chi2_quantile_99(t.dof)).abs()
                        > 1e-9 * t.threshold.abs()
                {
                    return Err(format!(
                        "{} does not hold together (chi2 {}, threshold {}, dof {}, passed {})",
                        at("noise_test"),
                        t.chi2,
                        t.threshold,
                        t.dof,
                        t.passed
                    ));
                }
            }
            if let Some(t) = &outcome.fit_test {
                let mismatch = t.ratio > t.threshold;
                if !(t.ratio.is_finite() && t.ratio >= 0.0)
                    || t.threshold != mintime_core::learn::fit::FIT_RATIO
                    || mismatch != (t.fit == ModelFit::StructuralMismatch)
                {
                    return Err(format!(
                        "{} does not hold together (ratio {}, threshold {}, fit {})",
                        at("fit_test"),
                        t.ratio,
                        t.threshold,
                        t.fit.as_str()
                    ));
                }
                if mismatch && outcome.optimality == Optimality::Stationary {
                    return Err(format!(
                        "{} is stationary on a model that does not fit the plant",
                        at("optimality")
                    ));
                }
            }
            if outcome.held && (outcome.converged || outcome.updated) {
                return Err(format!(
                    "{}: a held update is neither converged nor updated",
                    at("held")
                ));
            }
            // Converged is the terminal test met, or the noise-aware stop,
            // whose χ² test must have passed (issue 27, item 1).
            if outcome.converged
                && outcome.terminal_error > self.experiment.terminal_tol
                && !outcome.noise_test.is_some_and(|t| t.passed)
            {
                return Err(format!(
                    "{} is true, but its terminal error {:e} is above the tolerance {:e} and it has no passed noise test",
                    at("converged"),
                    outcome.terminal_error,
                    self.experiment.terminal_tol
                ));
            }
        }
        if let Some(initial) = &learner.initial {
            initial
                .validate()
                .map_err(|e| format!("learner.initial: {e}"))?;
            if initial.inputs() != model.inputs() {
                return Err(format!(
                    "learner.initial.inputs is {}, model {} has {} input(s)",
                    initial.inputs(),
                    model.name(),
                    model.inputs()
                ));
            }
        }
        let last = self.history.last();
        if learner.converged != last.is_some_and(|o| o.converged) {
            return Err(format!(
                "learner.converged is {}, the last trial in history says {}",
                learner.converged,
                last.is_some_and(|o| o.converged)
            ));
        }
        if let Some(o) = last {
            if learner.optimality != o.optimality {
                return Err(format!(
                    "learner.optimality is {}, the last trial in history says {}",
                    learner.optimality.as_str(),
                    o.optimality.as_str()
                ));
            }
        }
        if let Some((k, f)) = self
            .failures
            .iter()
            .enumerate()
            .find(|(_, f)| f.trial > learner.trial)
        {
            return Err(format!(
                "failures[{k}].trial is {}, past the {} trials recorded",
                f.trial, learner.trial
            ));
        }
        Ok(())
    }
}

/// Where a stopped session's work is: the state file and how to resume,
/// or that nothing was saved.
pub fn saved_where(state: Option<&Path>, trials: usize) -> String {
    match state {
        Some(path) => format!(
            "state saved to {} (trials recorded: {trials}); run the same command again to resume",
            path.display()
        ),
        None => format!(
            "nothing saved (no --state){}; give --state FILE to make a run resumable",
            if trials > 0 {
                format!(": the {trials} trials run are lost")
            } else {
                String::new()
            }
        ),
    }
}

/// Whether a trial of `schedule`, sampled every `period`, fits one
/// measurement ([`SAMPLES`]); the message says which period would.
pub fn check_samples(schedule: &Sched, period: f64) -> Result<(), String> {
    let tf = schedule.tf();
    mintime_core::trajectory::sample_count(tf, period, SAMPLES, "measurement samples")
        .map(|_| ())
        .map_err(|e| match e {
            mintime_core::Error::Capacity { .. } => format!(
                "a trial of tf = {} s sampled every {period:e} s needs more than \
                 the {SAMPLES} samples a measurement holds (the period must be at least {:.3e} s)",
                crate::output::compact(tf),
                tf / (SAMPLES - 2) as f64
            ),
            e => e.to_string(),
        })
}

/// Whether the exact learner can identify `model`'s parameters from a
/// trial of `schedule` sampled every `period`: its identification predicts
/// over `horizon` sample steps inside one interval, and needs `N ·
/// windows ≥ q` for `q` parameters and `N` states. The message names a
/// period that would do, when a finer one within the sample capacity does.
pub fn check_windows(
    model: &dyn AnyModel,
    schedule: &Sched,
    period: f64,
    horizon: usize,
) -> Result<(), String> {
    let (n, q) = (model.states().len(), model.identified());
    let enough = |p: f64| {
        mintime_core::learn::identify::uniform_windows(schedule, p, horizon, SAMPLES)
            .map(|w| (w, w * n >= q))
    };
    let windows = match enough(period) {
        Ok((_, true)) => return Ok(()),
        Ok((w, false)) => w,
        Err(e) => return Err(e.to_string()),
    };
    // Halving: finitely many steps, since a period fine enough to exceed
    // the sample capacity is an error.
    let mut finer = period / 2.0;
    let works = loop {
        match enough(finer) {
            Ok((_, true)) => break Some(finer),
            Ok((_, false)) => finer /= 2.0,
            Err(_) => break None,
        }
    };
    Err(format!(
        "the exact learner identifies {q} parameters from predictions over {horizon} sample steps within one interval; \
         the {}-interval schedule of tf = {} s sampled every {period:e} s has {windows} such windows of {n} states, \
         fewer than the {} it needs{}",
        schedule.len(),
        crate::output::compact(schedule.tf()),
        q.div_ceil(n),
        works.map_or(String::new(), |p| format!(" (every {p:e} s gives enough)"))
    ))
}

/// What a session tells its observer.
#[derive(Clone, Debug)]
pub enum Event<'a> {
    /// Resuming a saved state after this many trials.
    Resumed(usize),
    /// A trial was recorded.
    Trial(&'a TrialOutcome),
    /// A trial attempt failed and was not used.
    Failed(&'a FailedTrial),
}

/// How to run a session.
#[derive(Clone, Debug)]
pub struct SessionOptions {
    /// Stop after this many trials in all (resumed ones included).
    pub trials: usize,
    /// Attempts per trial (at least one) before the session stops.
    pub retries: usize,
    /// Where to save the state after every trial.
    pub state: Option<PathBuf>,
}

/// The end of a session, with Table 1.
#[derive(Clone, Debug, Serialize)]
pub struct LearnReport {
    /// The model.
    pub model: String,
    /// Learner.
    pub learner: &'static str,
    /// Whether the convergence test was met: the target reached and the
    /// update below tolerance (or, with measurement noise, both
    /// indistinguishable from the noise: see `noise_test`).
    pub converged: bool,
    /// What the last update says of optimality: `stationary`, `collapsed`
    /// (no more free intervals than terminal constraints: the time may not
    /// be optimal) or `unknown`.
    pub optimality: Optimality,
    /// The noise-aware stop's test on the last trial (`null` when the
    /// samples showed no noise above rounding).
    pub noise_test: Option<NoiseTest>,
    /// The exact learner's structure test on the last trial: `consistent`
    /// or `structural-mismatch` (`null` for the paper learner).
    pub model_fit: Option<ModelFit>,
    /// That test's figures: the identification residuals' ratio to the
    /// noise and its threshold.
    pub fit_test: Option<FitTest>,
    /// Updates held by the run-away bound (all trials).
    pub held_updates: usize,
    /// Trials recorded (resumed ones included).
    pub trials: usize,
    /// Trials this run (after a resume).
    pub trials_this_run: usize,
    /// Failed attempts (all, resumed ones included).
    pub failed_trials: usize,
    /// The learned schedule, signed (the first input's).
    pub intervals: Vec<f64>,
    /// The learned schedule, signed, one list per input.
    pub schedule: Vec<Vec<f64>>,
    /// Its final time.
    pub learned_tf: f64,
    /// The plant's true minimum time (model-based solve on its own model);
    /// `null` when that solve fails (see `warnings`): the learned result
    /// stands without it.
    pub true_tf: Option<f64>,
    /// `100 (learned − true) / true` (`null` without `true_tf`).
    pub percent_error: Option<f64>,
    /// `‖x_m(tf) − xf‖∞` of the last recorded trial (the norm of
    /// `history[].terminal_error` and of the convergence test).
    pub terminal_error: f64,
    /// `‖x_m(tf) − xf‖₁` of the last recorded trial (Table 1's norm).
    pub terminal_error_l1: f64,
    /// `‖x(tf) − xf‖₁` of the model's own optimum applied to the plant
    /// (`null` without `model_tf`).
    pub model_based_terminal_error_l1: Option<f64>,
    /// The model's own minimum time (`null` when its solve fails).
    pub model_tf: Option<f64>,
    /// What the report could not give, and why (a reference solve that
    /// failed); the CLI prints each as a `warning:` line.
    pub warnings: Vec<String>,
    /// Wall time of this run (s).
    pub wall_time_s: f64,
    /// The identified parameters (exact learner; the model's identifiable
    /// combinations, see its `Identifiable`).
    pub identified: Vec<f64>,
    /// Per-trial history.
    pub history: Vec<TrialOutcome>,
}

/// `‖x(tf) − xf‖₁` of `schedule` run on the plant from its `x0`.
fn terminal_error_l1(
    plant: &dyn AnyModel,
    values: &[f64],
    schedule: &Sched,
    sampling: Sampling,
) -> Result<f64, CliError> {
    let (x0, xf) = plant
        .task(values)
        .map_err(CliError::core("the plant's task"))?;
    let n_states = x0.len();
    let mut sample_times = vec![0.0; SAMPLES];
    let mut sample_states = vec![0.0; SAMPLES * n_states];
    let n = plant
        .simulate(
            values,
            &x0,
            schedule,
            sampling,
            0,
            &mut sample_times,
            &mut sample_states,
        )
        .map_err(CliError::core("running the model-based schedule"))?;
    Ok(sample_states[(n - 1) * n_states..n * n_states]
        .iter()
        .zip(&xf)
        .map(|(x, f)| (x - f).abs())
        .sum())
}

/// The verified optimum of the registered model with `values` from the
/// experiment's guess.
fn optimum(
    model: &dyn AnyModel,
    values: &[f64],
    initial: &Sched,
    what: &str,
) -> Result<Sched, CliError> {
    let (x0, xf) = model.task(values).map_err(CliError::core("the task"))?;
    let solved = model
        .solve_verified(values, &x0, &xf, initial, &Settings::default())
        .map_err(CliError::core("solving"))?;
    if solved.status != Status::Converged {
        return Err(CliError::State(format!(
            "the solve on the {what} did not converge ({})",
            solved.status.as_str()
        )));
    }
    Ok(solved.schedule)
}

/// The acrobot with `params` as a command-line model instance.
pub fn acrobot_instance(
    params: AcrobotParams,
) -> Result<crate::models::Instance<mintime_core::models::Acrobot<f64>, 4>, CliError> {
    use mintime_core::models::{acrobot, Acrobot};
    let model = Acrobot::<f64>::new(params).map_err(CliError::core("acrobot parameters"))?;
    Ok(crate::models::Instance {
        model,
        x0: acrobot::x0(),
        xf: acrobot::xf(),
        params: AcrobotParams::NAMES
            .iter()
            .map(|&n| (n, params.get(n).unwrap_or(f64::NAN)))
            .collect(),
        bounds: vec![(-params.u_max, params.u_max)],
    })
}

/// A plant at erased dimensions, as a session runs it: a trial's sample
/// times and states (row-major) into the given vectors.
pub trait TrialPlant {
    /// Number of states it measures.
    fn states(&self) -> usize;
    /// Runs `schedule` as trial `trial`.
    fn run(
        &mut self,
        trial: usize,
        schedule: &Sched,
        times: &mut Vec<f64>,
        states: &mut Vec<f64>,
    ) -> Result<(), mintime_core::Error>;
}

/// A core [`Plant`] of `N` states (a board over a link, a
/// [`mintime_core::learn::SimulatedPlant`]) as a [`TrialPlant`].
pub struct Measured<P, const N: usize> {
    plant: P,
    measurement: Box<Measurement<N, SAMPLES>>,
}

impl<P: Plant<N, CAPACITY, SAMPLES>, const N: usize> Measured<P, N> {
    /// Wraps `plant`.
    pub fn new(plant: P) -> Self {
        Self {
            plant,
            measurement: Box::new(Measurement::new()),
        }
    }
}

impl<P: Plant<N, CAPACITY, SAMPLES>, const N: usize> TrialPlant for Measured<P, N> {
    fn states(&self) -> usize {
        N
    }

    fn run(
        &mut self,
        trial: usize,
        schedule: &Sched,
        times: &mut Vec<f64>,
        states: &mut Vec<f64>,
    ) -> Result<(), mintime_core::Error> {
        self.plant.run(trial, schedule, &mut self.measurement)?;
        times.clear();
        states.clear();
        times.extend_from_slice(self.measurement.times());
        for x in self.measurement.states() {
            states.extend_from_slice(x.as_slice());
        }
        Ok(())
    }
}

/// A simulated plant of a registered model ([`AnyModel::simulate`]).
pub struct RegistryPlant {
    model: &'static dyn AnyModel,
    values: Vec<f64>,
    x0: Vec<f64>,
    sampling: Sampling,
}

impl RegistryPlant {
    /// The experiment's simulated plant (its plant values, period, noise
    /// and seed).
    pub fn new(experiment: &Experiment) -> Result<Self, CliError> {
        let model = experiment.plant_model()?;
        let (x0, _) = model
            .task(&experiment.plant_params)
            .map_err(CliError::core("plant parameters"))?;
        Ok(Self {
            model,
            values: experiment.plant_params.clone(),
            x0: x0.to_vec(),
            sampling: Sampling {
                input_lag: experiment.input_lag,
                ..Sampling::new(experiment.period, experiment.noise, experiment.seed)
            },
        })
    }
}

impl TrialPlant for RegistryPlant {
    fn states(&self) -> usize {
        self.model.states().len()
    }

    fn run(
        &mut self,
        trial: usize,
        schedule: &Sched,
        times: &mut Vec<f64>,
        states: &mut Vec<f64>,
    ) -> Result<(), mintime_core::Error> {
        let n = self.states();
        times.resize(SAMPLES, 0.0);
        states.resize(SAMPLES * n, 0.0);
        let count = self.model.simulate(
            &self.values,
            &self.x0,
            schedule,
            self.sampling,
            trial,
            times,
            states,
        )?;
        times.truncate(count);
        states.truncate(count * n);
        Ok(())
    }
}

/// [`run_session`] on a core [`Plant`] of `N` states.
pub fn run_session_on<P, const N: usize>(
    experiment: &Experiment,
    plant: P,
    options: &SessionOptions,
    observer: &mut dyn FnMut(&Event),
) -> Result<LearnReport, CliError>
where
    P: Plant<N, CAPACITY, SAMPLES>,
{
    run_session(
        experiment,
        &mut Measured::<P, N>::new(plant),
        options,
        observer,
    )
}

/// Runs (or resumes) the experiment on `plant`.
pub fn run_session(
    experiment: &Experiment,
    plant: &mut dyn TrialPlant,
    options: &SessionOptions,
    observer: &mut dyn FnMut(&Event),
) -> Result<LearnReport, CliError> {
    let started = Instant::now();
    let model = experiment.registered()?;
    if model.states().len() != plant.states() {
        return Err(CliError::State(format!(
            "model {} has {} states; the plant measures {}",
            model.name(),
            model.states().len(),
            plant.states()
        )));
    }
    let core = || CliError::core("starting the learner");
    let plant_model = experiment.plant_model()?;
    same_dimensions(model, plant_model)?;
    model
        .check(&experiment.model_params)
        .map_err(CliError::usage("the model's parameters"))?;
    plant_model
        .check(&experiment.plant_params)
        .map_err(CliError::usage("the plant's parameters"))?;
    let initial = experiment.initial_schedule()?;
    let settings = experiment.settings();
    let kind = experiment.learner;
    let values = experiment.model_params.as_slice();
    let (x0, xf) = model.task(values).map_err(core())?;
    let boundary = (x0.as_slice(), xf.as_slice());
    let _lock = options.state.as_deref().map(lock_state).transpose()?;
    let saved = match &options.state {
        Some(path) => load_state(path)?,
        None => None,
    };
    if let Some(why) = saved
        .as_ref()
        .and_then(|s| changed_file(&s.experiment, experiment))
    {
        return Err(CliError::Usage(why));
    }
    let (mut history, mut failures, mut state) = match saved {
        Some(s) if s.experiment != *experiment => {
            return Err(CliError::Usage(format!(
                "{} belongs to another experiment; remove it or choose another --state",
                options
                    .state
                    .as_ref()
                    .map_or(String::new(), |p| p.display().to_string())
            )))
        }
        Some(s) => {
            if let Some(path) = &options.state {
                s.consistent(path, model)?;
            }
            observer(&Event::Resumed(s.learner.trial));
            // A saved state is checked by the first record; its schedule
            // must be one the learner can run now.
            model
                .learn_next(kind, values, boundary, &settings, &s.learner)
                .map_err(core())?;
            (s.history, s.failures, s.learner)
        }
        None => (
            Vec::new(),
            Vec::new(),
            model
                .learn_start(kind, values, boundary, &initial, &settings)
                .map_err(core())?,
        ),
    };
    let save = |state: &LearnerState<CAPACITY>,
                history: &Vec<TrialOutcome>,
                failures: &Vec<FailedTrial>|
     -> Result<(), CliError> {
        if let Some(path) = &options.state {
            save_state(
                path,
                &SavedState {
                    version: STATE_VERSION,
                    experiment: experiment.clone(),
                    learner: state.clone(),
                    history: history.clone(),
                    failures: failures.clone(),
                },
            )?;
        }
        Ok(())
    };
    save(&state, &history, &failures)?;
    let (mut times, mut states) = (Vec::new(), Vec::new());
    let start_trials = state.trial;
    'trials: while state.trial < options.trials && !state.converged {
        let trial = state.trial;
        let schedule = model
            .learn_next(kind, values, boundary, &settings, &state)
            .map_err(CliError::core("the next schedule"))?;
        // Bounded before it runs: a schedule (from a state file, say) whose
        // measurement cannot fit is refused, not retried.
        check_samples(&schedule, experiment.period)
            .map_err(|e| CliError::State(format!("trial {trial}: {e}")))?;
        // Refused before it runs, not retried: the same schedule and period
        // give the same too few windows every time. On the first trial it
        // is the period's fault, a usage error.
        if kind == LearnerKind::Exact {
            check_windows(
                model,
                &schedule,
                experiment.period,
                settings.identify.horizon,
            )
            .map_err(|e| match trial {
                0 => CliError::Usage(format!("--period {:e}: {e}", experiment.period)),
                _ => CliError::State(format!("trial {trial}: {e}")),
            })?;
        }
        for attempt in 0..options.retries.max(1) {
            let result = match plant.run(trial, &schedule, &mut times, &mut states) {
                // The plant cannot execute this schedule or setup at all.
                Err(
                    e @ (mintime_core::Error::InvalidSchedule { .. }
                    | mintime_core::Error::InvalidSettings { .. }),
                ) => {
                    return Err(CliError::State(format!(
                        "trial {trial}: the plant refused it before it started: {e}"
                    )))
                }
                // Nothing answers: another attempt cannot help.
                Err(e @ mintime_core::Error::Unreachable { .. }) => {
                    return Err(CliError::State(format!(
                        "trial {trial}: {e}; {}",
                        saved_where(options.state.as_deref(), trial)
                    )))
                }
                r => r.map_err(|e| format!("plant: {e}")).and_then(|()| {
                    model
                        .learn_record(
                            kind, values, boundary, &settings, &mut state, &times, &states,
                        )
                        .map_err(|e| e.to_string())
                }),
            };
            match result {
                Ok(outcome) => {
                    observer(&Event::Trial(&outcome));
                    history.push(outcome);
                    save(&state, &history, &failures)?;
                    continue 'trials;
                }
                Err(reason) => {
                    let failed = FailedTrial {
                        trial,
                        attempt,
                        reason,
                    };
                    observer(&Event::Failed(&failed));
                    failures.push(failed);
                    save(&state, &history, &failures)?;
                }
            }
        }
        let attempts = options.retries.max(1);
        return Err(CliError::State(format!(
            "trial {trial} failed {} (last: {}); {}",
            if attempts == 1 {
                "its only attempt".to_string()
            } else {
                format!("all {attempts} attempts")
            },
            failures.last().map_or("", |f| f.reason.as_str()),
            saved_where(options.state.as_deref(), trial)
        )));
    }
    // Table 1.
    let learned = model
        .learn_next(kind, values, boundary, &settings, &state)
        .map_err(CliError::core("the learned schedule"))?;
    // The references (Table 1's other rows) are solves of their own: one
    // that fails leaves its rows empty, with a warning, and the learned
    // result stands.
    let mut warnings = Vec::new();
    let mut reference = |model: &dyn AnyModel, values: &[f64], what: &str| {
        optimum(model, values, &initial, what)
            .map_err(|e| warnings.push(format!("{e}: its reference rows are empty")))
            .ok()
    };
    // An actuator lag is in no model: the plant's own optimum cannot be
    // solved, and the plant model's would be another plant's.
    let true_schedule = if experiment.input_lag > 0.0 {
        None
    } else {
        reference(plant_model, &experiment.plant_params, "plant")
    };
    let model_schedule = reference(model, values, "model");
    let model_based_terminal_error_l1 = match &model_schedule {
        Some(schedule) => Some(terminal_error_l1(
            plant_model,
            &experiment.plant_params,
            schedule,
            Sampling {
                input_lag: experiment.input_lag,
                ..Sampling::new(experiment.period, 0.0, 0)
            },
        )?),
        None => None,
    };
    if experiment.input_lag > 0.0 {
        warnings.push(format!(
            "the plant's actuator lag ({} s) is in no model: its own minimum time is not solved, and its reference rows are empty",
            experiment.input_lag
        ));
    }
    let last = history.last();
    let true_tf = true_schedule.as_ref().map(Sched::tf);
    Ok(LearnReport {
        model: model.name().into(),
        learner: experiment.learner.as_str(),
        converged: state.converged,
        optimality: last.map_or(Optimality::Unknown, |o| o.optimality),
        noise_test: last.and_then(|o| o.noise_test),
        model_fit: last.and_then(|o| o.fit_test).map(|t| t.fit),
        fit_test: last.and_then(|o| o.fit_test),
        held_updates: history.iter().filter(|o| o.held).count(),
        trials: state.trial,
        trials_this_run: state.trial - start_trials,
        failed_trials: failures.len(),
        intervals: learned.signed(0).collect(),
        schedule: (0..learned.inputs())
            .map(|j| learned.signed(j).collect())
            .collect(),
        learned_tf: learned.tf(),
        true_tf,
        percent_error: true_tf.map(|t| 100.0 * (learned.tf() - t) / t),
        terminal_error: last.map_or(f64::NAN, |o| o.terminal_error),
        terminal_error_l1: last.map_or(f64::NAN, |o| o.terminal_error_l1),
        model_based_terminal_error_l1,
        model_tf: model_schedule.as_ref().map(Sched::tf),
        warnings,
        wall_time_s: started.elapsed().as_secs_f64(),
        // A compiled model is identified at a fixed width; its own count
        // is the layout's.
        identified: state.parameters[..model
            .compiled()
            .map_or(state.parameters.len(), |c| c.layout().identified)
            .min(state.parameters.len())]
            .to_vec(),
        history,
    })
}
