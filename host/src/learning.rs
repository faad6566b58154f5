//! The acrobot learning experiment (paper eq. 12 and Table 1) with the plant
//! in the loop, resumable from a JSON state file.
//!
//! One session: build the nominal model and the learner, run trials on a
//! [`Plant`] (a simulated one here; the serial link's board elsewhere),
//! record each measurement, save the state after every trial, and finish
//! with the paper's Table 1 side by side with ours.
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
    exact::ExactLearner, paper::PaperLearner, JacobianSource, LearnSettings, Learner, LearnerState,
    Measurement, Plant, TrialOutcome,
};
use mintime_core::models::{acrobot, Acrobot, AcrobotParams};
use mintime_core::solver::{solve, Problem, Settings, Status};
use mintime_core::Schedule;
use serde::{Deserialize, Serialize};

use crate::error::CliError;

/// Interval capacity of learned schedules.
pub const CAPACITY: usize = 32;
/// Sample capacity of one trial's measurement (40 s at 100 Hz).
pub const SAMPLES: usize = 4096;

/// A learned schedule.
pub type Sched = Schedule<CAPACITY>;
/// One trial's measurement.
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

/// Which learner.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LearnerKind {
    /// The paper's update (12).
    Paper,
    /// Identify-and-re-solve: reaches the plant's true optimum.
    Exact,
}

impl LearnerKind {
    /// The command-line name.
    pub fn as_str(self) -> &'static str {
        match self {
            LearnerKind::Paper => "paper",
            LearnerKind::Exact => "exact",
        }
    }
}

/// What defines an experiment; a state file can only resume the same one.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Experiment {
    /// The model's parameters.
    pub model: AcrobotParams,
    /// The plant's parameters (used by a simulated plant, and for Table 1's
    /// true optimum).
    pub plant: AcrobotParams,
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
    /// The initial schedule (signed intervals).
    pub initial: Vec<f64>,
    /// Description of the plant (`sim`, `mock`, `serial:…`).
    pub plant_kind: String,
    /// Converged once the terminal error (∞-norm) is at most this and the
    /// update below the step tolerance.
    #[serde(default = "default_terminal_tol")]
    pub terminal_tol: f64,
}

fn default_terminal_tol() -> f64 {
    LearnSettings::default().terminal_tol
}

/// The terminal tolerance the firmware's board measures to (`--plant
/// qemu`): its plant runs in `f32`, whose rounding leaves a floor of a few
/// `1e-6` on the acrobot's terminal state (`firmware/README.md`).
pub const BOARD_TERMINAL_TOL: f64 = 1e-5;

impl Experiment {
    /// The paper's experiment with the given learner.
    pub fn paper(learner: LearnerKind) -> Self {
        Self {
            model: AcrobotParams::nominal(),
            plant: AcrobotParams::paper_plant(),
            learner,
            gains: (0.05, 0.0125),
            jacobian: JacobianSource::Model,
            noise: 0.0,
            seed: 1,
            period: 0.01,
            initial: acrobot::paper_initial_guess().to_vec(),
            plant_kind: "sim".into(),
            terminal_tol: default_terminal_tol(),
        }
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

const STATE_VERSION: u32 = 1;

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

/// Writes the state atomically (temporary file, then rename).
pub fn save_state(path: &Path, state: &SavedState) -> Result<(), CliError> {
    let _saving = SAVE_LOCK.lock().unwrap_or_else(|e| e.into_inner());
    check_state_path(path)?;
    let text = serde_json::to_string_pretty(state).map_err(CliError::Json)?;
    let tmp = path.with_extension("tmp");
    let io = |e: std::io::Error| CliError::State(format!("saving {}: {e}", path.display()));
    std::fs::write(&tmp, text).map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)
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
    let state: SavedState = serde_json::from_str(&text)
        .map_err(|e| CliError::Usage(format!("{} is not a learning state: {e}", path.display())))?;
    if state.version != STATE_VERSION {
        return Err(CliError::Usage(format!(
            "{} has state version {}, expected {STATE_VERSION}",
            path.display(),
            state.version
        )));
    }
    Ok(Some(state))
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

/// The learner in use (boxed: they hold fixed-capacity work space).
enum AnyLearner<'a> {
    Paper(Box<PaperLearner<'a, Acrobot<f64>, 4, 1, CAPACITY>>),
    Exact(Box<ExactLearner<'a, Acrobot<f64>, 4, 1, 5, CAPACITY>>),
}

impl AnyLearner<'_> {
    fn next_schedule(&self) -> Sched {
        match self {
            AnyLearner::Paper(l) => l.next_schedule(),
            AnyLearner::Exact(l) => l.next_schedule(),
        }
    }

    fn record(&mut self, m: &Meas) -> Result<TrialOutcome, mintime_core::Error> {
        match self {
            AnyLearner::Paper(l) => l.record(m),
            AnyLearner::Exact(l) => l.record(m),
        }
    }

    fn state(&self) -> &LearnerState<CAPACITY> {
        match self {
            AnyLearner::Paper(l) => l.state(),
            AnyLearner::Exact(l) => l.state(),
        }
    }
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
    /// Learner.
    pub learner: &'static str,
    /// Whether the convergence test was met.
    pub converged: bool,
    /// Trials recorded (resumed ones included).
    pub trials: usize,
    /// Trials this run (after a resume).
    pub trials_this_run: usize,
    /// Failed attempts (all, resumed ones included).
    pub failed_trials: usize,
    /// The learned schedule, signed.
    pub intervals: Vec<f64>,
    /// Its final time.
    pub learned_tf: f64,
    /// The plant's true minimum time (model-based solve on its own model).
    pub true_tf: f64,
    /// `100 (learned − true) / true`.
    pub percent_error: f64,
    /// `‖x_m(tf) − xf‖∞` of the last recorded trial (the norm of
    /// `history[].terminal_error` and of the convergence test).
    pub terminal_error: f64,
    /// `‖x_m(tf) − xf‖₁` of the last recorded trial (Table 1's norm).
    pub terminal_error_l1: f64,
    /// `‖x(tf) − xf‖₁` of the model's own optimum applied to the plant.
    pub model_based_terminal_error_l1: f64,
    /// The model's own minimum time.
    pub model_tf: f64,
    /// Wall time of this run (s).
    pub wall_time_s: f64,
    /// The identified base parameters (exact learner).
    pub identified: Vec<f64>,
    /// Per-trial history.
    pub history: Vec<TrialOutcome>,
}

fn one_norm(v: &nalgebra::SVector<f64, 4>) -> f64 {
    v.iter().map(|x| x.abs()).sum()
}

/// The model-based optimum of an acrobot from the experiment's guess.
fn model_optimum(params: &AcrobotParams, initial: &Sched) -> Result<Sched, CliError> {
    let model = Acrobot::<f64>::new(*params).map_err(CliError::core("building the acrobot"))?;
    let problem = Problem {
        model: &model,
        x0: acrobot::x0(),
        xf: acrobot::xf(),
    };
    let sol = solve::<_, 4, 1, CAPACITY>(&problem, initial, &Settings::default())
        .map_err(CliError::core("solving on the model"))?;
    if sol.status != Status::Converged {
        return Err(CliError::State(format!(
            "the model-based solve did not converge ({})",
            sol.status.as_str()
        )));
    }
    Ok(sol.schedule)
}

/// The acrobot with `params` as a command-line model instance.
pub fn acrobot_instance(
    params: AcrobotParams,
) -> Result<crate::models::Instance<Acrobot<f64>, 4>, CliError> {
    use mintime_core::model::Parameters;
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

/// Runs (or resumes) the experiment on `plant`.
pub fn run_session(
    experiment: &Experiment,
    plant: &mut dyn Plant<4, CAPACITY, SAMPLES>,
    options: &SessionOptions,
    observer: &mut dyn FnMut(&Event),
) -> Result<LearnReport, CliError> {
    let started = Instant::now();
    let model =
        Acrobot::<f64>::new(experiment.model).map_err(CliError::core("building the model"))?;
    let initial = Sched::from_signed(&experiment.initial)
        .map_err(CliError::core("reading the initial schedule"))?;
    let settings = experiment.settings();
    let saved = match &options.state {
        Some(path) => load_state(path)?,
        None => None,
    };
    let (mut history, mut failures, learner_state) = match saved {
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
            observer(&Event::Resumed(s.learner.trial));
            (s.history, s.failures, Some(s.learner))
        }
        None => (Vec::new(), Vec::new(), None),
    };
    let (x0, xf) = (acrobot::x0(), acrobot::xf());
    let core = CliError::core("starting the learner");
    let mut learner = match (experiment.learner, learner_state) {
        (LearnerKind::Paper, None) => AnyLearner::Paper(Box::new(
            PaperLearner::new(&model, x0, xf, &initial, settings).map_err(core)?,
        )),
        (LearnerKind::Paper, Some(s)) => AnyLearner::Paper(Box::new(
            PaperLearner::resume(&model, x0, xf, s, settings).map_err(core)?,
        )),
        (LearnerKind::Exact, None) => AnyLearner::Exact(Box::new(
            ExactLearner::new(&model, x0, xf, &initial, settings).map_err(core)?,
        )),
        (LearnerKind::Exact, Some(s)) => AnyLearner::Exact(Box::new(
            ExactLearner::resume(&model, x0, xf, s, settings).map_err(core)?,
        )),
    };
    let save = |learner: &AnyLearner,
                history: &Vec<TrialOutcome>,
                failures: &Vec<FailedTrial>|
     -> Result<(), CliError> {
        if let Some(path) = &options.state {
            save_state(
                path,
                &SavedState {
                    version: STATE_VERSION,
                    experiment: experiment.clone(),
                    learner: learner.state().clone(),
                    history: history.clone(),
                    failures: failures.clone(),
                },
            )?;
        }
        Ok(())
    };
    save(&learner, &history, &failures)?;
    let mut measurement = Box::new(Meas::new());
    let start_trials = learner.state().trial;
    'trials: while learner.state().trial < options.trials && !learner.state().converged {
        let trial = learner.state().trial;
        let schedule = learner.next_schedule();
        // Bounded before it runs: a schedule (from a state file, say) whose
        // measurement cannot fit is refused, not retried.
        check_samples(&schedule, experiment.period)
            .map_err(|e| CliError::State(format!("trial {trial}: {e}")))?;
        for attempt in 0..options.retries.max(1) {
            let result = match plant.run(trial, &schedule, &mut measurement) {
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
                r => r
                    .map_err(|e| format!("plant: {e}"))
                    .and_then(|()| learner.record(&measurement).map_err(|e| e.to_string())),
            };
            match result {
                Ok(outcome) => {
                    observer(&Event::Trial(&outcome));
                    history.push(outcome);
                    save(&learner, &history, &failures)?;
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
                    save(&learner, &history, &failures)?;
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
    let learned = learner.next_schedule();
    let true_schedule = model_optimum(&experiment.plant, &initial)?;
    let model_schedule = model_optimum(&experiment.model, &initial)?;
    let plant_model = Acrobot::<f64>::new(experiment.plant)
        .map_err(CliError::core("building the plant model"))?;
    let mut clean = mintime_core::learn::SimulatedPlant::<_, 4, 1>::new(
        plant_model,
        x0,
        experiment.period,
        0.0,
        0,
    )
    .map_err(CliError::core("building the reference plant"))?;
    clean
        .run(0, &model_schedule, &mut measurement)
        .map_err(CliError::core("running the model-based schedule"))?;
    let model_based_terminal_error_l1 =
        one_norm(&(measurement.states()[measurement.len() - 1] - xf));
    let last = history.last();
    let true_tf = true_schedule.tf();
    Ok(LearnReport {
        learner: experiment.learner.as_str(),
        converged: learner.state().converged,
        trials: learner.state().trial,
        trials_this_run: learner.state().trial - start_trials,
        failed_trials: failures.len(),
        intervals: learned.signed(0).collect(),
        learned_tf: learned.tf(),
        true_tf,
        percent_error: 100.0 * (learned.tf() - true_tf) / true_tf,
        terminal_error: last.map_or(f64::NAN, |o| o.terminal_error),
        terminal_error_l1: last.map_or(f64::NAN, |o| o.terminal_error_l1),
        model_based_terminal_error_l1,
        model_tf: model_schedule.tf(),
        wall_time_s: started.elapsed().as_secs_f64(),
        identified: learner.state().parameters.to_vec(),
        history,
    })
}
