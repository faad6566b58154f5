//! Learning with the plant in the loop, eq. (12).
//!
//! Trials `c = 0, 1, …` run the bang-bang schedule `Δt^c` on the actual
//! plant ([`plant::Plant`]), measure its trajectory `x_m^c(t)`
//! ([`measurement::Measurement`]) and correct the schedule.
//!
//! - [`paper::PaperLearner`], the paper's learner:
//!   `Δt^{c+1} = Δt^c − k_r A_c⁺ (x_m^c(tf) − xf) − k_n (I − A_c⁺A_c) ∇w^c`,
//!   with `A_c` the model's Jacobian (9)–(10) evaluated **along the measured
//!   trajectory** (the model's `∂f/∂x` and `ẋ_i` at measured states,
//!   interpolated between samples), and interval deletion and addition as in
//!   the solver. Its fixed point is feasible on the plant but optimal only
//!   for the model's Jacobian: about 0.55 % slower than the plant's true
//!   optimum in the paper's experiment. The numerical-derivative variant
//!   ([`JacobianSource::Perturbation`]) takes `A_c` from perturbation trials
//!   on the plant instead (one extra trial per interval per update).
//! - [`exact::ExactLearner`] reaches the plant's true optimum from trials
//!   alone (see its module for the reasoning): it identifies the model's
//!   parameters from the measured trajectories ([`identify`]), re-solves the
//!   minimum-time problem on the identified model with the target shifted
//!   by the measured model bias, and repeats.
//!
//! A learner's state ([`LearnerState`]) is serializable, so a host can save
//! it after every trial and resume. A measurement that fails validation
//! (non-finite samples, wrong final time) is an error and changes nothing.

pub mod exact;
pub mod fit;
pub mod identify;
pub mod measurement;
pub mod noise;
pub mod paper;
pub mod plant;

use heapless::Vec;

use crate::limits::{CAPACITY, MAX_PARAMETERS, MAX_STATES};
use crate::schedule::Schedule;
use crate::solver::Settings;
use crate::Error;
pub use fit::{Correction, FitTest, ModelFit};
pub use identify::{Estimate, Identifiable, IdentifySettings};
pub use measurement::Measurement;
pub use noise::{NoiseRecord, NoiseTest};
pub use plant::{Plant, SimulatedPlant};

/// Where the paper learner's Jacobian comes from.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum JacobianSource {
    /// The model's Jacobian along the measured trajectory (eq. 12).
    Model,
    /// Forward differences of the measured terminal state over
    /// perturbation trials, each interval lengthened by `step` seconds.
    Perturbation {
        /// Perturbation of one interval (s).
        step: f64,
    },
}

/// Settings shared by the learners.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LearnSettings {
    /// Solver settings: integrator tolerances, rank threshold, interval
    /// addition; the exact learner's re-solves use them as they are.
    pub solver: Settings,
    /// The paper learner's gains `(k_r, k_n)`.
    pub gains: (f64, f64),
    /// The paper learner's Jacobian.
    pub jacobian: JacobianSource,
    /// Converged when the measured `‖x_m(tf) − xf‖∞` is below this ...
    pub terminal_tol: f64,
    /// ... and the step (paper: `‖(I − A_c⁺A_c)∇w‖∞`; exact: the largest
    /// change of an interval) is below this.
    pub step_tol: f64,
    /// The exact learner's identification.
    pub identify: IdentifySettings,
}

impl Default for LearnSettings {
    fn default() -> Self {
        Self {
            solver: Settings::default(),
            gains: (0.05, 0.0125),
            jacobian: JacobianSource::Model,
            terminal_tol: 1e-9,
            step_tol: 1e-7,
            identify: IdentifySettings::default(),
        }
    }
}

impl LearnSettings {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), Error> {
        self.solver.validate()?;
        let (k_r, k_n) = self.gains;
        if !(k_r.is_finite() && k_n.is_finite() && 1.0 >= k_r && k_r >= k_n && k_n > 0.0) {
            return Err(Error::InvalidSettings {
                reason: "learning gains must satisfy 1 ≥ k_r ≥ k_n > 0",
            });
        }
        if let JacobianSource::Perturbation { step } = self.jacobian {
            // A forward difference of one interval: a step of a second or
            // more is no derivative, and a huge one a trial without end.
            if !(step.is_finite() && step > 0.0 && step <= 1.0) {
                return Err(Error::InvalidSettings {
                    reason: "perturbation step must be in (0, 1] s",
                });
            }
        }
        if !(self.terminal_tol.is_finite()
            && self.terminal_tol > 0.0
            && self.step_tol.is_finite()
            && self.step_tol > 0.0)
        {
            return Err(Error::InvalidSettings {
                reason: "learning tolerances must be positive",
            });
        }
        Ok(())
    }
}

/// The perturbation variant's round in progress: the base trial's
/// terminal state, then one difference column per interval measured so far.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PerturbationRound {
    /// `x_m(tf)` of the round's base trial.
    pub base: Vec<f64, MAX_STATES>,
    /// `(x_m(tf) − base)/step` of each perturbed interval so far.
    pub columns: Vec<Vec<f64, MAX_STATES>, CAPACITY>,
}

/// Everything a learner needs to continue, and all of it: the learners
/// hold their configuration only, so a state saved after any trial (a
/// perturbation round's included) resumes exactly.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LearnerState<const K: usize> {
    /// Trials recorded so far.
    pub trial: usize,
    /// The working schedule (trailing zero-length intervals included).
    pub schedule: Schedule<K>,
    /// Whether the last trial met the convergence test.
    pub converged: bool,
    /// What the last update says of optimality.
    #[serde(default)]
    pub optimality: Optimality,
    /// The exact learner's identified parameters (running mean).
    pub parameters: Vec<f64, MAX_PARAMETERS>,
    /// The exact learner's target shift `c` of its last re-solve: the model
    /// bias `x̂_m(tf) − x_θ(tf)` where the model fits ([`fit`]).
    pub bias: Vec<f64, MAX_STATES>,
    /// How many estimates the parameters' mean holds.
    pub estimates: usize,
    /// The paper learner's perturbation round in progress.
    #[serde(default)]
    pub round: Option<PerturbationRound>,
    /// The noise-aware stop's record of the recent trials.
    #[serde(default)]
    pub noise: NoiseRecord,
    /// The schedule the run started from (prepared): the exact learner's
    /// cold start when it checks that a converged schedule is its
    /// identified model's minimum, not a slower extremal (`None` in states
    /// saved before it was kept).
    #[serde(default)]
    pub initial: Option<Schedule<K>>,
    /// The exact learner's quasi-Newton landing under a structural
    /// mismatch ([`fit`]); `None` while the model fits.
    #[serde(default)]
    pub correction: Option<Correction>,
    /// The exact learner's reference for its run-away bound: the nominal
    /// model's minimum time (`None`: that solve failed, or a state saved
    /// before it was kept; the first schedule's `tf` then).
    #[serde(default)]
    pub reference_tf: Option<f64>,
}

impl<const K: usize> LearnerState<K> {
    /// The state before the first trial: `initial` validated and prepared
    /// for the search (trailing intervals), with the learner's parameters.
    pub fn start(
        initial: &Schedule<K>,
        settings: &LearnSettings,
        parameters: Vec<f64, MAX_PARAMETERS>,
    ) -> Result<Self, Error> {
        initial.validate()?;
        let schedule = crate::solver::prepare(initial, &settings.solver)?;
        Ok(Self {
            trial: 0,
            initial: Some(schedule.clone()),
            schedule,
            converged: false,
            optimality: Optimality::Unknown,
            parameters,
            bias: Vec::new(),
            estimates: 0,
            round: None,
            noise: NoiseRecord::default(),
            correction: None,
            reference_tf: None,
        })
    }

    /// Checks a state a learner is to continue from, with its settings and
    /// boundary states, for a model of `N` states and `R` inputs.
    pub fn check<const N: usize, const R: usize>(
        &self,
        settings: &LearnSettings,
        x0: &nalgebra::SVector<f64, N>,
        xf: &nalgebra::SVector<f64, N>,
    ) -> Result<(), Error> {
        settings.validate()?;
        crate::error::check_task(x0.as_slice(), xf.as_slice())?;
        self.schedule.validate()?;
        if let Some(initial) = &self.initial {
            initial.validate()?;
            if initial.inputs() != R {
                return Err(Error::InvalidSchedule {
                    reason: "initial schedule and model have different numbers of inputs",
                });
            }
        }
        if self.schedule.inputs() != R {
            return Err(Error::InvalidSchedule {
                reason: "schedule and model have different numbers of inputs",
            });
        }
        if let Some(round) = &self.round {
            if round.base.len() != N
                || round.columns.iter().any(|c| c.len() != N)
                || round.columns.len() >= self.schedule.len().max(1)
            {
                return Err(Error::InvalidSchedule {
                    reason: "saved perturbation round does not fit the schedule",
                });
            }
            crate::error::check_finite(&round.base, "perturbation round")?;
            for c in &round.columns {
                crate::error::check_finite(c, "perturbation round")?;
            }
        }
        self.noise.check()?;
        if let Some(correction) = &self.correction {
            correction.check::<N>()?;
        }
        if self
            .reference_tf
            .is_some_and(|t| !(t.is_finite() && t > 0.0))
        {
            return Err(Error::InvalidSchedule {
                reason: "saved reference time is not positive and finite",
            });
        }
        Ok(())
    }
}

/// What an update says of the schedule's optimality (besides
/// feasibility, which the terminal error tells).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Optimality {
    /// The update is below tolerance with a non-empty null space (more
    /// free intervals than terminal constraints); for the exact learner the
    /// Pontryagin check on the identified model passes too.
    Stationary,
    /// The schedule lands on target but has no more free intervals than
    /// terminal constraints: the null space is empty, the step can only
    /// restore feasibility, and whether the time is optimal cannot be
    /// told.
    Collapsed,
    /// Neither can be said (yet): every trial off target is this.
    #[default]
    Unknown,
}

impl Optimality {
    /// The name in reports.
    pub fn as_str(self) -> &'static str {
        match self {
            Optimality::Stationary => "stationary",
            Optimality::Collapsed => "collapsed",
            Optimality::Unknown => "unknown",
        }
    }
}

/// What one recorded trial gave.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrialOutcome {
    /// Trial index (0-based).
    pub trial: usize,
    /// Final time of the schedule that ran.
    pub tf: f64,
    /// Its number of intervals.
    pub intervals: usize,
    /// `‖x_m(tf) − xf‖∞`.
    pub terminal_error: f64,
    /// `‖x_m(tf) − xf‖₁` (the paper's Table 1 norm).
    pub terminal_error_l1: f64,
    /// Paper learner: `‖(I − A_c⁺A_c)∇w‖∞`; exact: the largest change of an
    /// interval made by this update. Always finite (the state file is
    /// JSON).
    pub step: f64,
    /// Whether the schedule was updated (false for perturbation trials and
    /// once converged).
    pub updated: bool,
    /// Whether the convergence test is met.
    pub converged: bool,
    /// What this update says of optimality.
    #[serde(default)]
    pub optimality: Optimality,
    /// The noise-aware stop's test on this trial (`None` without one:
    /// no noise estimate above the floor).
    #[serde(default)]
    pub noise_test: Option<NoiseTest>,
    /// The exact learner's structure test on this trial's identification
    /// (`None` for the paper learner).
    #[serde(default)]
    pub fit_test: Option<FitTest>,
    /// Whether the update was held: it would have made `tf` more than
    /// [`exact::RUNAWAY`] times the run's first schedule's, and the
    /// schedule that ran is run again (a run-away stopped).
    #[serde(default)]
    pub held: bool,
}

/// A learner: its configuration (model, boundary states, settings) only.
/// Everything that changes from trial to trial is in the
/// [`LearnerState`] the caller keeps and passes in, so a front end holds
/// no learner between trials and a saved state resumes exactly.
pub trait Learner<const N: usize, const K: usize> {
    /// The state before the first trial, from `initial`.
    fn start(&self, initial: &Schedule<K>) -> Result<LearnerState<K>, Error>;
    /// The schedule the next trial must run (zero-length intervals removed).
    fn next_schedule(&self, state: &LearnerState<K>) -> Schedule<K>;
    /// Takes the measurement of the trial that ran [`Self::next_schedule`].
    /// A bad measurement or state is an error and leaves `state` unchanged.
    fn record<const S: usize>(
        &self,
        state: &mut LearnerState<K>,
        measurement: &Measurement<N, S>,
    ) -> Result<TrialOutcome, Error>;
}

/// `(‖v‖∞, ‖v‖₁)`.
pub(crate) fn norms<const N: usize>(v: &nalgebra::SVector<f64, N>) -> (f64, f64) {
    (v.amax(), v.iter().map(|x| x.abs()).sum())
}
