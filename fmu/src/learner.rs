//! The generic learner FMU: the bang-bang controller and learner of the
//! paper's eq. (12),
//!
//! ```text
//! Δt^{c+1} = Δt^c − k_r A_c⁺ (x_m^c(tf) − xf) − k_n (I − A_c⁺ A_c) ∇w^c
//! ```
//!
//! (the core's paper learner), or the identify-and-re-solve exact learner
//! that reaches the plant's true optimum, for every registry model
//! ([`mintime_core::registry::MODELS`]) from one binary. The learners run
//! only through the registry's erased
//! [`AnyModel::learn_start`]/[`learn_next`](AnyModel::learn_next)/[`learn_record`](AnyModel::learn_record);
//! the variables come from the model's registry entry ([`table`]); which
//! model an instance is comes from the GUID it is instantiated with.
//! `BangBangLearner.fmu` is the acrobot's (its historical name; the same
//! variables as `AcrobotLearner.fmu`, value references in [`vr`]).
//!
//! One instance runs one trial `c`: from `fmi2ExitInitializationMode` its
//! output `u` (or `u1`, `u2`, …) is the bang-bang input of the schedule
//! `Δt^c` (the parameters `schedule[0..31]`, `n_intervals`; with several
//! inputs `schedule_u1[…]`, `n_intervals_u1`, …) at the current time; it
//! records its inputs, the measured plant state, at the communication
//! points that are sample instants — exactly the instants at which the
//! core's [`SimulatedPlant`](mintime_core::learn::SimulatedPlant) samples,
//! taken from the core's own
//! [`simulate_sampled`] (see
//! [`sample_times`]); and once its time reaches `tf`, the first read of an
//! output (or the next step) takes the inputs as the terminal state
//! `x_m^c(tf)` and computes the update (the learner's `record`).
//!
//! `fmi2Reset` returns an instance to its state right after instantiation,
//! so the learner's state passes from one trial to the next through the
//! master: it reads `next_schedule[…]`, `next_n_intervals`, `next_trial`,
//! `next_theta[…]`, `next_estimates` after a trial and sets them as
//! `schedule`, `n_intervals`, `trial`, `theta`, `estimates` before the
//! next. The trailing zero-length interval of the working schedule is not
//! passed (a signed 0 has no level): the learner re-adds it, with the level
//! opposite to the last interval's, when it starts a trial (core's
//! `prepare`), which is exactly the working schedule it had.
//!
//! The master steps to `min(next_sample_time, next_switch_time)`, so that
//! the plant sees every input change exactly at its switching instant and
//! the measurement holds every sample.

use core::any::Any;
use core::cmp::Ordering;

use mintime_core::integrate::{Integrator, Sensitivity, Tolerances};
use mintime_core::learn::Identifiable;
use mintime_core::learn::{LearnSettings, LearnerState, ModelFit, TrialOutcome};
use mintime_core::models::acrobot::Acrobot;
use mintime_core::registry::{self, AnyModel, LearnerKind, Visitor, MODELS};
use mintime_core::schedule::Schedule;
use mintime_core::trajectory::{input_vector, simulate_sampled, Plan};
use mintime_core::{ControlAffine, Error};
use nalgebra::{SMatrix, SVector};

use crate::model::{DefaultExperiment, Log, Model, ModelInfo, Outcome};
use crate::plant::reals;
use crate::tables::{self, number};
use crate::variables::{Extent, Table, Value, Values, Variability};

pub use mintime_core::limits::{CAPACITY, SAMPLES};

/// A schedule of the learner.
pub type Sched = Schedule<CAPACITY>;

/// The core's tie tolerance of switching and sample instants
/// (`trajectory::TIE`, private there), relative to `max(tf, 1)`: points
/// of a trial closer than this are one communication point.
pub const TIE: f64 = 1e-12;

/// How far beyond the energy bound of [`plausible_bounds`] a measured state
/// may lie before it is refused as implausible: a plant whose smallest
/// inertia is ten times smaller than the model's (or whose torque is ten
/// times larger) still passes.
pub const PLAUSIBILITY_FACTOR: f64 = 10.0;

/// Added to both bounds of [`plausible_bounds`] (rad, rad/s): sensor offsets
/// of a turn and measurement noise, which the energy bound (zero at `t = 0`)
/// does not allow for.
pub const PLAUSIBILITY_SLACK: f64 = 2.0 * core::f64::consts::PI;

/// Value references of `BangBangLearner.fmu` (and `AcrobotLearner.fmu`):
/// the acrobot's [`Layout`] (checked by a test).
pub mod vr {
    /// `time`.
    pub const TIME: u32 = 0;
    /// The model's ten parameters.
    pub const PARAMS: u32 = 1;
    /// `k_r`.
    pub const K_R: u32 = 11;
    /// `k_n`.
    pub const K_N: u32 = 12;
    /// `sample_period`.
    pub const SAMPLE_PERIOD: u32 = 13;
    /// `terminal_tol`.
    pub const TERMINAL_TOL: u32 = 14;
    /// `step_tol`.
    pub const STEP_TOL: u32 = 15;
    /// `schedule[0..31]`.
    pub const SCHEDULE: u32 = 16;
    /// `theta[0..4]`.
    pub const THETA: u32 = 48;
    /// `learner` (Integer).
    pub const LEARNER: u32 = 53;
    /// `n_intervals` (Integer).
    pub const N_INTERVALS: u32 = 54;
    /// `trial` (Integer).
    pub const TRIAL: u32 = 55;
    /// `estimates` (Integer).
    pub const ESTIMATES: u32 = 56;
    /// Inputs `theta1, theta2, dtheta1, dtheta2`.
    pub const INPUTS: u32 = 57;
    /// Output `u`.
    pub const U: u32 = 61;
    /// Output `tf`.
    pub const TF: u32 = 62;
    /// Output `next_sample_time`.
    pub const NEXT_SAMPLE_TIME: u32 = 63;
    /// Output `next_switch_time`.
    pub const NEXT_SWITCH_TIME: u32 = 64;
    /// Output `terminal_error` (∞-norm).
    pub const TERMINAL_ERROR: u32 = 65;
    /// Output `terminal_error_l1`.
    pub const TERMINAL_ERROR_L1: u32 = 66;
    /// Output `step`.
    pub const STEP: u32 = 67;
    /// Output `next_tf`.
    pub const NEXT_TF: u32 = 68;
    /// Output `next_schedule[0..31]`.
    pub const NEXT_SCHEDULE: u32 = 69;
    /// Output `next_theta[0..4]`.
    pub const NEXT_THETA: u32 = 101;
    /// Output `next_n_intervals` (Integer).
    pub const NEXT_N_INTERVALS: u32 = 106;
    /// Output `next_trial` (Integer).
    pub const NEXT_TRIAL: u32 = 107;
    /// Output `next_estimates` (Integer).
    pub const NEXT_ESTIMATES: u32 = 108;
    /// Output `trial_index` (Integer).
    pub const TRIAL_INDEX: u32 = 109;
    /// Output `n_samples` (Integer).
    pub const N_SAMPLES: u32 = 110;
    /// Output `status` (Integer).
    pub const STATUS: u32 = 111;
    /// Output `intervals` (Integer).
    pub const INTERVALS: u32 = 112;
    /// Output `trial_done` (Boolean).
    pub const TRIAL_DONE: u32 = 113;
    /// Output `converged` (Boolean).
    pub const CONVERGED: u32 = 114;
    /// Parameter `schedule_capacity` (Integer; FMI 3.0: the structural
    /// parameter sizing `schedule` and `next_schedule`).
    pub const SCHEDULE_CAPACITY: u32 = 115;
    /// Output `model_fit` (Integer: 0 not tested, 1 consistent, 2
    /// structural mismatch).
    pub const MODEL_FIT: u32 = 116;
    /// Output `fit_ratio`.
    pub const FIT_RATIO: u32 = 117;
}

/// Values of the `status` output.
pub mod status {
    /// The trial is running (or its update is not computed yet).
    pub const RUNNING: i32 = 0;
    /// The schedule was updated: `next_…` hold the next trial's state.
    pub const UPDATED: i32 = 1;
    /// The convergence test is met: `next_schedule` is the schedule that ran.
    pub const CONVERGED: i32 = 2;
    /// The update failed (reason logged; also when the updated schedule
    /// could not be run, its samples exceeding [`SAMPLES`](super::SAMPLES)):
    /// `next_…` hold this trial's state, to run it again.
    pub const FAILED: i32 = -1;
    /// The measurement is implausible (reason logged): a measured state is
    /// not finite or, for the acrobot, lies beyond
    /// [`plausible_bounds`](super::plausible_bounds). No update is
    /// computed; `next_…` hold this trial's state.
    pub const IMPLAUSIBLE: i32 = -2;
}

/// Where a model's variables are in its learner FMU: the order of
/// [`table`]. Per-input arrays are consecutive: input `j`'s schedule is at
/// `schedule + j·CAPACITY`, its interval count at `n_intervals + j`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[allow(missing_docs)]
pub struct Layout {
    pub params: u32,
    pub n_params: usize,
    pub k_r: u32,
    pub k_n: u32,
    pub sample_period: u32,
    pub terminal_tol: u32,
    pub step_tol: u32,
    pub schedule: u32,
    pub theta: u32,
    pub n_theta: usize,
    pub learner: u32,
    pub n_intervals: u32,
    pub trial: u32,
    pub estimates: u32,
    pub inputs: u32,
    pub n_states: usize,
    pub u: u32,
    pub n_inputs: usize,
    pub tf: u32,
    pub next_sample_time: u32,
    pub next_switch_time: u32,
    pub terminal_error: u32,
    pub terminal_error_l1: u32,
    pub step: u32,
    pub next_tf: u32,
    pub next_schedule: u32,
    pub next_theta: u32,
    pub next_n_intervals: u32,
    pub next_trial: u32,
    pub next_estimates: u32,
    pub trial_index: u32,
    pub n_samples: u32,
    pub status: u32,
    pub intervals: u32,
    pub trial_done: u32,
    pub converged: u32,
    pub schedule_capacity: u32,
    pub model_fit: u32,
    pub fit_ratio: u32,
}

/// `base[i]` for one input, `base_u1[i]`, `base_u2[i]`, … for several.
fn per_input(model: &dyn AnyModel, base: &str, j: usize) -> String {
    if model.inputs() == 1 {
        base.to_string()
    } else {
        format!("{base}_{}", tables::input_names(model)[j])
    }
}

/// The model's default guess and the exact learner's nominal identified
/// parameters (the start values).
fn defaults(model: &dyn AnyModel) -> (Vec<Vec<f64>>, Vec<f64>) {
    let Ok(values) = model.values_with(&[]) else {
        return (
            vec![Vec::new(); model.inputs()],
            vec![0.0; model.identified()],
        );
    };
    let guess = model.guess(&values).ok();
    let schedules = (0..model.inputs())
        .map(|j| guess.as_ref().map_or(Vec::new(), |g| g.signed(j).collect()))
        .collect();
    let theta = guess
        .as_ref()
        .and_then(|g| {
            let (x0, xf) = model.task(&values).ok()?;
            model
                .learn_start(
                    LearnerKind::Exact,
                    &values,
                    (&x0, &xf),
                    g,
                    &LearnSettings::default(),
                )
                .ok()
        })
        .map_or(vec![0.0; model.identified()], |s| s.parameters.to_vec());
    (schedules, theta)
}

/// The learner FMU's variable table of `model`, and where its variables
/// are.
pub fn table(model: &dyn AnyModel) -> (Table, Layout) {
    let mut t = Table::new();
    t.time();
    let params = tables::add_parameters(&mut t, model, "Model: ");
    let d = LearnSettings::default();
    let k_r = t.parameter(
        "k_r",
        d.gains.0,
        None,
        "Gain k_r of the terminal-error correction (paper learner), 1 >= k_r >= k_n > 0",
    );
    let k_n = t.parameter(
        "k_n",
        d.gains.1,
        None,
        "Gain k_n of the null-space step (paper learner)",
    );
    let sample_period = t.parameter(
        "sample_period",
        0.01,
        Some("s"),
        format!("Sample period of the measurement (samples at t = 0, its multiples and tf; at most {SAMPLES} per trial)"),
    );
    let terminal_tol = t.parameter(
        "terminal_tol",
        d.terminal_tol,
        None,
        "Converged when the measured |x(tf) - xf| (inf-norm) is below this ...",
    );
    let step_tol = t.parameter(
        "step_tol",
        d.step_tol,
        None,
        "... and the step is below this",
    );
    let (guess, theta_start) = defaults(model);
    let names = tables::input_names(model);
    let schedule = t.variables().len() as u32;
    for (j, g) in guess.iter().enumerate() {
        let base = per_input(model, "schedule", j);
        for i in 0..CAPACITY {
            t.parameter(
                format!("{base}[{i}]"),
                g.get(i).copied().unwrap_or(0.0),
                Some("s"),
                format!("Signed interval {i} of input {} in this trial's schedule (+: upper bound, -: lower bound; 0: unused)", names[j]),
            );
        }
    }
    let theta = t.variables().len() as u32;
    for (i, v) in theta_start.iter().enumerate() {
        t.parameter(
            format!("theta[{i}]"),
            *v,
            None,
            format!(
                "Exact learner: identified parameter {i} of the model (used when estimates > 0)"
            ),
        );
    }
    let learner = t.integer_parameter(
        "learner",
        0,
        "Learner: 0 = the paper's update (12), 1 = exact (identify and re-solve)",
    );
    let n_intervals = t.variables().len() as u32;
    for (j, g) in guess.iter().enumerate() {
        t.integer_parameter(
            per_input(model, "n_intervals", j),
            g.len() as i32,
            format!(
                "Number of intervals in {}[]",
                per_input(model, "schedule", j)
            ),
        );
    }
    let trial = t.integer_parameter("trial", 0, "Index of this trial");
    let estimates = t.integer_parameter(
        "estimates",
        0,
        "Exact learner: number of estimates averaged into theta[] (0: start from the model)",
    );
    let inputs = t.variables().len() as u32;
    for s in tables::states(model) {
        t.input(
            s.name,
            0.0,
            s.unit,
            format!("Measured plant state {}", s.registry),
        );
    }
    let out = |t: &mut Table,
               name: String,
               v: Value,
               unit: Option<&'static str>,
               feed: bool,
               description: String| {
        t.output(name, Variability::Discrete, v, unit, feed, description)
    };
    let nan = Value::Real(f64::NAN);
    let u = t.variables().len() as u32;
    for (name, (unit, _)) in names.iter().zip(tables::input_units(model)) {
        out(
            &mut t,
            name.clone(),
            Value::Real(0.0),
            unit,
            false,
            format!("Bang-bang input {name} of the schedule (0 after tf)"),
        );
    }
    let tf = out(
        &mut t,
        "tf".into(),
        nan,
        Some("s"),
        false,
        "Final time of this trial's schedule".into(),
    );
    let next_sample_time = out(
        &mut t,
        "next_sample_time".into(),
        nan,
        Some("s"),
        false,
        "Next sample instant (tf at the end)".into(),
    );
    let next_switch_time = out(
        &mut t,
        "next_switch_time".into(),
        nan,
        Some("s"),
        false,
        "Next switching instant or tf: step to min(next_sample_time, next_switch_time)".into(),
    );
    let terminal_error = out(
        &mut t,
        "terminal_error".into(),
        nan,
        None,
        true,
        "Measured |x(tf) - xf| (inf-norm) of this trial".into(),
    );
    let terminal_error_l1 = out(
        &mut t,
        "terminal_error_l1".into(),
        nan,
        None,
        true,
        "Measured |x(tf) - xf| (1-norm, the paper's Table 1)".into(),
    );
    let step = out(
        &mut t,
        "step".into(),
        nan,
        None,
        true,
        "Paper: |(I - A+A) grad w| (inf-norm); exact: largest interval change".into(),
    );
    let next_tf = out(
        &mut t,
        "next_tf".into(),
        nan,
        Some("s"),
        true,
        "Final time of next_schedule (the learned tf)".into(),
    );
    let next_schedule = t.variables().len() as u32;
    for j in 0..model.inputs() {
        let base = per_input(model, "schedule", j);
        for i in 0..CAPACITY {
            out(
                &mut t,
                format!("next_{base}[{i}]"),
                Value::Real(0.0),
                Some("s"),
                true,
                format!("Signed interval {i} for the next trial (set as {base}[{i}])"),
            );
        }
    }
    let next_theta = t.variables().len() as u32;
    for i in 0..theta_start.len() {
        out(
            &mut t,
            format!("next_theta[{i}]"),
            nan,
            None,
            true,
            format!("theta[{i}] for the next trial"),
        );
    }
    let int = |t: &mut Table, name: String, feed: bool, description: String| {
        t.output(
            name,
            Variability::Discrete,
            Value::Integer(0),
            None,
            feed,
            description,
        )
    };
    let next_n_intervals = t.variables().len() as u32;
    for j in 0..model.inputs() {
        let base = per_input(model, "n_intervals", j);
        int(
            &mut t,
            format!("next_{base}"),
            true,
            format!("{base} for the next trial"),
        );
    }
    let next_trial = int(
        &mut t,
        "next_trial".into(),
        true,
        "trial for the next trial".into(),
    );
    let next_estimates = int(
        &mut t,
        "next_estimates".into(),
        true,
        "estimates for the next trial".into(),
    );
    let trial_index = int(
        &mut t,
        "trial_index".into(),
        false,
        "Index of this trial".into(),
    );
    let n_samples = int(
        &mut t,
        "n_samples".into(),
        true,
        "Samples measured so far (the terminal one included once the update is computed)".into(),
    );
    let status = int(
        &mut t,
        "status".into(),
        true,
        "0 running, 1 updated, 2 converged (schedule kept), -1 update failed, -2 implausible measurement (see the log)".into(),
    );
    let intervals = int(
        &mut t,
        "intervals".into(),
        false,
        "Number of intervals of this trial's schedule".into(),
    );
    let trial_done = t.output(
        "trial_done",
        Variability::Discrete,
        Value::Boolean(false),
        None,
        false,
        "The trial has reached tf",
    );
    let converged = t.output(
        "converged",
        Variability::Discrete,
        Value::Boolean(false),
        None,
        true,
        "The convergence test is met",
    );
    // Last, so that every other value reference stays where it was.
    let schedule_capacity = t.structural_parameter(
        "schedule_capacity",
        CAPACITY as i32,
        format!(
            "Entries of each schedule array (FMI 3.0: the dimension of schedule and next_schedule; 1..={CAPACITY}); an update needing more intervals fails"
        ),
    );
    // After it, so that every value reference before stays where it was.
    let model_fit = t.output(
        "model_fit",
        Variability::Discrete,
        Value::Integer(0),
        None,
        false,
        "The exact learner's structure test on the last trial: 0 not tested (paper learner), 1 consistent, 2 structural mismatch (the plant has dynamics the model lacks: the learned time is the identified model's optimum, not certified as the plant's)",
    );
    let fit_ratio = t.output(
        "fit_ratio",
        Variability::Discrete,
        Value::Real(0.0),
        None,
        false,
        "That test's figure: the identification residuals' root mean square over the noise's (0 without a test); a mismatch above 3",
    );
    let extent = Extent::Structural {
        vr: schedule_capacity,
        capacity: CAPACITY,
    };
    for j in 0..model.inputs() {
        let base = per_input(model, "schedule", j);
        t.array(&base, schedule + (j * CAPACITY) as u32, extent);
        t.array(
            format!("next_{base}"),
            next_schedule + (j * CAPACITY) as u32,
            extent,
        );
    }
    t.array("theta", theta, Extent::Fixed(theta_start.len()));
    t.array("next_theta", next_theta, Extent::Fixed(theta_start.len()));
    let layout = Layout {
        params,
        n_params: model.parameters().len(),
        k_r,
        k_n,
        sample_period,
        terminal_tol,
        step_tol,
        schedule,
        theta,
        n_theta: theta_start.len(),
        learner,
        n_intervals,
        trial,
        estimates,
        inputs,
        n_states: model.states().len(),
        u,
        n_inputs: model.inputs(),
        tf,
        next_sample_time,
        next_switch_time,
        terminal_error,
        terminal_error_l1,
        step,
        next_tf,
        next_schedule,
        next_theta,
        next_n_intervals,
        next_trial,
        next_estimates,
        trial_index,
        n_samples,
        status,
        intervals,
        trial_done,
        converged,
        schedule_capacity,
        model_fit,
        fit_ratio,
    };
    (t, layout)
}

/// The learner FMU of `model`, named `identifier`.
pub fn info_named(model: &'static dyn AnyModel, identifier: String) -> ModelInfo {
    let (table, _) = table(model);
    let stop = model
        .values_with(&[])
        .and_then(|v| model.guess(&v))
        .map_or(10.0, |g| g.tf());
    ModelInfo {
        identifier,
        description: format!(
            "Minimum-time bang-bang controller that learns its switching intervals trial after trial (Sadegh and Driessen, eq. 12), for the mintime registry model {}: {}",
            model.name(),
            model.summary()
        ),
        model: Some(model),
        model_file: None,
        table,
        can_get_and_set_state: true,
        can_serialize_state: true,
        has_events: true,
        experiment: DefaultExperiment {
            start: 0.0,
            stop,
            step: 0.01,
        },
    }
}

/// The learner FMU of `model` (`<Model>Learner`).
pub fn info(model: &'static dyn AnyModel) -> ModelInfo {
    info_named(model, tables::learner_identifier(model))
}

/// The number of samples a trial of final time `tf` sampled every `period`
/// takes (the sample points of [`sample_times`], and of the core's
/// `simulate_sampled`), counted by the core's
/// [`mintime_core::trajectory::sample_count`] before anything is built: a
/// tiny period, a huge or non-finite `tf` is refused in constant time. An
/// error is the reason, naming the limit.
pub fn sample_count(tf: f64, period: f64) -> Result<usize, String> {
    let (tf_s, period_s) = (number(tf), number(period));
    let hint = format!(
        "the learner holds at most {SAMPLES} per trial (lengthen sample_period or shorten the schedule)"
    );
    mintime_core::trajectory::sample_count(tf, period, SAMPLES, "samples").map_err(|e| match e {
        Error::InvalidSettings { .. } => {
            format!("sample_period = {period_s} must be positive and finite")
        }
        Error::NonFinite { .. } => format!(
            "tf = {tf_s} s: the schedule's intervals must add up to a finite final time"
        ),
        // Past the limit: the exact count when it is near, else about.
        _ => match mintime_core::trajectory::sample_count(tf, period, SAMPLES + 4, "samples") {
            Ok(count) => format!("tf = {tf_s} s sampled every {period_s} s needs {count} samples; {hint}"),
            Err(_) => {
                let about = (tf - TIE * tf.max(1.0)) / period + 2.0;
                let about = if about < 1e9 {
                    format!("{about:.0}")
                } else {
                    format!("{about:.3e}")
                };
                format!("tf = {tf_s} s sampled every {period_s} s needs about {about} samples; {hint}")
            }
        },
    })
}

/// The largest plausible `(|θ1|, |θ2|)` and `(|θ̇1|, |θ̇2|)` of a trial of
/// final time `tf` of the acrobot `model`, from the state `x0` (straight
/// down at rest). The one model-specific check of the learner: the other
/// registry models' measurements are checked for finiteness only.
///
/// The energy argument: the actuator's power is `u θ̇2` and gravity is
/// conservative, so the energy above the rest state, `E = T + V − V(x0) ≥ T
/// = ½ q̇ᵀ M(q) q̇ ≥ ½ λ |q̇|²` (`λ` the smallest eigenvalue of the mass
/// matrix over all `θ2`), grows at most as `dE/dt ≤ u_max |θ̇2| ≤ u_max
/// √(2E/λ)`: `√E(t) ≤ u_max t / √(2λ)`, hence `|q̇(t)| ≤ u_max t / λ` and
/// `|q(t)| ≤ u_max t² / (2λ)`. Both bounds, at `t = tf`, times
/// [`PLAUSIBILITY_FACTOR`] (the plant is not the model) plus
/// [`PLAUSIBILITY_SLACK`]. The mass matrix `[[a + b + 2k c, b + k c], [b + k
/// c, b]]` (`c = cos θ2`) is affine in `c` and its smallest eigenvalue is
/// concave in the matrix, so `λ` is the smaller of its values at `c = ±1`.
///
/// For the nominal model and the paper's initial guess (`tf = 7.8` s):
/// about 2680 rad and 690 rad/s, where the acrobot's swing-up stays within
/// 10 rad and 15 rad/s.
pub fn plausible_bounds(model: &Acrobot<f64>, tf: f64) -> (f64, f64) {
    use mintime_core::learn::Identifiable;
    let [a, b, k, _, _] = Identifiable::<4, 1, 5>::parameters(model);
    let lambda = [-1.0, 1.0]
        .map(|c: f64| {
            let (m11, m12, m22) = (a + b + 2.0 * k * c, b + k * c, b);
            let trace = m11 + m22;
            let det = m11 * m22 - m12 * m12;
            // The smaller root of λ² − trace λ + det, without cancellation.
            2.0 * det / (trace + (trace * trace - 4.0 * det).max(0.0).sqrt())
        })
        .into_iter()
        .fold(f64::INFINITY, f64::min);
    let u_max = ControlAffine::<f64, 4, 1>::input_bounds(model).1[0];
    let tf = tf.max(0.0);
    (
        PLAUSIBILITY_FACTOR * u_max * tf * tf / (2.0 * lambda) + PLAUSIBILITY_SLACK,
        PLAUSIBILITY_FACTOR * u_max * tf / lambda + PLAUSIBILITY_SLACK,
    )
}

/// The first measured value (times, states row-major with the state
/// variables `names`) of a trial of final time `tf` beyond the acrobot's
/// [`plausible_bounds`] (when `acrobot` is given), or a non-finite one
/// (every model): the reason.
pub fn implausible(
    acrobot: Option<&Acrobot<f64>>,
    names: &[String],
    tf: f64,
    times: &[f64],
    states: &[f64],
) -> Option<String> {
    let n = names.len();
    let bounds = acrobot.map(|a| plausible_bounds(a, tf));
    for (k, t) in times.iter().enumerate() {
        for (i, v) in states[k * n..(k + 1) * n].iter().enumerate() {
            let name = &names[i];
            let Some((angle, rate)) = bounds else {
                if !v.is_finite() {
                    return Some(format!(
                        "the measured {name} = {v} at t = {t} s is not finite"
                    ));
                }
                continue;
            };
            let (bound, unit) = if i < 2 {
                (angle, "rad")
            } else {
                (rate, "rad/s")
            };
            // NaN fails `<=`.
            if !matches!(
                v.abs().partial_cmp(&bound),
                Some(Ordering::Less | Ordering::Equal)
            ) {
                return Some(if v.is_finite() {
                    format!(
                        "the measured {name} = {} {unit} at t = {t} s is implausible: from rest with |u| <= u_max for tf = {tf} s, |{name}| stays below {bound:.4e} {unit} ({PLAUSIBILITY_FACTOR} x the energy bound, plus {PLAUSIBILITY_SLACK:.4})",
                        number(*v)
                    )
                } else {
                    format!("the measured {name} = {v} at t = {t} s is not finite")
                });
            }
        }
    }
    None
}

/// One communication point of a trial, relative to its start.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Point {
    /// When.
    pub t: f64,
    /// The time a sample taken here is recorded at (`None`: no sample).
    pub sample: Option<f64>,
    /// A segment ends here (the input switches, or the trial ends).
    pub switch: bool,
}

/// A piece of a trial on which every input is constant.
#[derive(Clone, Debug, PartialEq)]
pub struct Segment {
    /// Start (relative to the trial's).
    pub start: f64,
    /// Duration.
    pub duration: f64,
    /// Every input's value.
    pub u: Vec<f64>,
}

/// A trial's schedule as the FMU runs it: its segments (the core's
/// [`Plan`]) and communication points.
#[derive(Clone, Debug, PartialEq)]
pub struct TrialPlan {
    /// Final time.
    pub tf: f64,
    /// The segments, in time order.
    pub segments: Vec<Segment>,
    /// The communication points: every sample instant and every segment
    /// end, points within the tie tolerance merged.
    pub points: Vec<Point>,
}

/// `ẋ = 1` with `R` inputs of no effect: its sampled simulation yields the
/// sample instants of any schedule, and nothing can fail in it.
struct Clock<const R: usize>;

impl<const R: usize> ControlAffine<f64, 1, R> for Clock<R> {
    fn drift(&self, _: &SVector<f64, 1>) -> Result<SVector<f64, 1>, Error> {
        Ok(SVector::from([1.0]))
    }
    fn input_matrix(&self, _: &SVector<f64, 1>) -> Result<SMatrix<f64, 1, R>, Error> {
        Ok(SMatrix::zeros())
    }
    fn jacobian(
        &self,
        _: &SVector<f64, 1>,
        _: &SVector<f64, R>,
    ) -> Result<SMatrix<f64, 1, 1>, Error> {
        Ok(SMatrix::zeros())
    }
    fn input_bounds(&self) -> (SVector<f64, R>, SVector<f64, R>) {
        (SVector::repeat(-1.0), SVector::repeat(1.0))
    }
}

/// The instants at which the core's simulated plant samples a trial of
/// `schedule` (normalized, `R` inputs) every `period`: the times
/// [`simulate_sampled`] hands its sink, which is what
/// [`SimulatedPlant`](mintime_core::learn::SimulatedPlant) runs (here on a
/// clock, so that only the instants are computed). Bounded first by the
/// core's [`sample_count`](mintime_core::trajectory::sample_count).
pub fn sample_times<const R: usize>(schedule: &Sched, period: f64) -> Result<Vec<f64>, Error> {
    let count = mintime_core::trajectory::sample_count(schedule.tf(), period, SAMPLES, "samples")?;
    let mut integrator = Integrator::new(Tolerances::default(), Sensitivity::Variational)?;
    let mut times = Vec::with_capacity(count);
    simulate_sampled::<Clock<R>, 1, R, CAPACITY>(
        &Clock,
        &SVector::zeros(),
        schedule,
        &mut integrator,
        Some(period),
        &mut |t, _| {
            times.push(t);
            Ok(())
        },
    )?;
    Ok(times)
}

struct PlanOf<'a> {
    schedule: &'a Sched,
    period: f64,
}

impl Visitor for PlanOf<'_> {
    type Out = Result<(f64, Vec<Segment>, Vec<f64>), Error>;

    fn visit<M, const N: usize, const R: usize, const P: usize>(
        self,
        model: M,
        _values: &[f64],
        _entry: &dyn AnyModel,
    ) -> Self::Out
    where
        M: Identifiable<N, R, P> + Clone + 'static,
    {
        let plan = Plan::<R, CAPACITY>::new(self.schedule)?;
        let bounds = ControlAffine::<f64, N, R>::input_bounds(&model);
        let segments = plan
            .segments
            .iter()
            .map(|s| Segment {
                start: s.start,
                duration: s.duration,
                u: input_vector(&bounds, &s.levels).as_slice().to_vec(),
            })
            .collect();
        Ok((
            plan.tf,
            segments,
            sample_times::<R>(self.schedule, self.period)?,
        ))
    }
}

/// The trial of `schedule` (normalized) on `model` with `values`, sampled
/// every `period`: the core's segments and sample instants, merged into
/// communication points (a sample within the tie tolerance of a segment's
/// end is that point; the last point is `tf` and records the terminal
/// sample).
pub fn trial_plan(
    model: &dyn AnyModel,
    values: &[f64],
    schedule: &Sched,
    period: f64,
) -> Result<TrialPlan, Error> {
    let (tf, segments, samples) = registry::visit(model, values, PlanOf { schedule, period })??;
    let tie = TIE * tf.max(1.0);
    let mut points = vec![Point {
        t: 0.0,
        sample: Some(0.0),
        switch: false,
    }];
    let add = |points: &mut Vec<Point>, p: Point| match points.last_mut() {
        Some(last) if (p.t - last.t).abs() <= tie => {
            last.sample = p.sample.or(last.sample);
            last.switch |= p.switch;
        }
        _ => points.push(p),
    };
    // The core's samples strictly between the first and the terminal one.
    let inner = &samples[1.min(samples.len())..samples.len().saturating_sub(1)];
    let mut next = 0;
    for b in 0..segments.len() {
        // The core's segment end (`Plan::end`): the next start, or `tf`.
        let stop = segments.get(b + 1).map_or(tf, |s| s.start);
        while next < inner.len() && inner[next] < stop - tie {
            let ts = inner[next];
            add(
                &mut points,
                Point {
                    t: ts,
                    sample: Some(ts),
                    switch: false,
                },
            );
            next += 1;
        }
        add(
            &mut points,
            Point {
                t: stop,
                sample: None,
                switch: true,
            },
        );
    }
    if next != inner.len() {
        return Err(Error::InvalidSchedule {
            reason: "a sample instant lies beyond the schedule's segments",
        });
    }
    if let Some(last) = points.last_mut() {
        last.sample = Some(tf);
    }
    Ok(TrialPlan {
        tf,
        segments,
        points,
    })
}

struct AsAcrobot;

impl Visitor for AsAcrobot {
    type Out = Option<Acrobot<f64>>;

    fn visit<M, const N: usize, const R: usize, const P: usize>(
        self,
        model: M,
        _values: &[f64],
        _entry: &dyn AnyModel,
    ) -> Self::Out
    where
        M: Identifiable<N, R, P> + Clone + 'static,
    {
        (&model as &dyn Any).downcast_ref::<Acrobot<f64>>().copied()
    }
}

struct CheckTheta<'a>(&'a [f64]);

impl Visitor for CheckTheta<'_> {
    type Out = Result<(), Error>;

    fn visit<M, const N: usize, const R: usize, const P: usize>(
        self,
        model: M,
        _values: &[f64],
        _entry: &dyn AnyModel,
    ) -> Self::Out
    where
        M: Identifiable<N, R, P> + Clone + 'static,
    {
        let theta: [f64; P] = self.0.try_into().map_err(|_| Error::InvalidSettings {
            reason: "wrong number of identified parameters",
        })?;
        model.with_parameters(&theta).map(|_| ())
    }
}

/// The learner.
#[derive(Clone)]
pub struct LearnerFmu {
    model: &'static dyn AnyModel,
    layout: Layout,
    state_names: Vec<String>,
    kind: LearnerKind,
    /// The model's parameter values.
    values: Vec<f64>,
    /// The task's boundary states.
    x0: Vec<f64>,
    xf: Vec<f64>,
    /// The acrobot, for its plausibility bound (other models: `None`).
    acrobot: Option<Acrobot<f64>>,
    settings: LearnSettings,
    /// The learner's state at the start of this trial.
    start: LearnerState<CAPACITY>,
    /// `theta[…]` as given (passed through by the paper learner).
    theta: Vec<f64>,
    /// `sample_period`.
    period: f64,
    /// `schedule_capacity`.
    capacity: usize,
    /// The schedule this trial runs.
    plan: TrialPlan,
    /// The first point not yet passed.
    cursor: usize,
    /// The measurement so far: times and states (row-major).
    times: Vec<f64>,
    states: Vec<f64>,
    start_time: f64,
    /// The trial has reached `tf`.
    ended: bool,
    /// Time has moved past `tf`: the update is final.
    frozen: bool,
    /// The terminal state (bits) the last update was computed from: a
    /// repeated read with the same inputs does not compute it again.
    learned: Option<Vec<u64>>,
    warned_crossing: bool,
    missed: usize,
}

/// The trial's schedule from `schedule…` and `n_intervals…`, each input's
/// at most `capacity` (`schedule_capacity`) intervals.
fn signed_schedule(
    model: &dyn AnyModel,
    l: &Layout,
    values: &Values,
    capacity: usize,
) -> Result<Sched, String> {
    let mut lists = Vec::new();
    let mut total = 0;
    for j in 0..l.n_inputs {
        let sname = per_input(model, "schedule", j);
        let nname = per_input(model, "n_intervals", j);
        let n = values.integer(l.n_intervals + j as u32);
        if !(1..=capacity as i32).contains(&n) {
            return Err(format!(
                "{nname} = {n} must be in 1..={capacity} (schedule_capacity)"
            ));
        }
        let all = reals(values, l.schedule + (j * CAPACITY) as u32, CAPACITY);
        let (used, rest) = all.split_at(n as usize);
        for (i, v) in used.iter().enumerate() {
            if !v.is_finite() || *v == 0.0 {
                return Err(format!(
                    "{sname}[{i}] = {v}: every interval below {nname} = {n} must be finite and non-zero (its sign is the input level)"
                ));
            }
        }
        if let Some(i) = rest.iter().position(|v| *v != 0.0) {
            let i = i + n as usize;
            return Err(format!(
                "{sname}[{i}] = {} lies beyond {nname} = {n}: unused entries must be 0",
                all[i]
            ));
        }
        total += n as usize;
        lists.push(used.to_vec());
    }
    if total > CAPACITY {
        return Err(format!(
            "the schedule has {total} intervals in all; a schedule holds at most {CAPACITY}"
        ));
    }
    let refs: Vec<&[f64]> = lists.iter().map(|v| v.as_slice()).collect();
    Sched::from_signed_inputs(&refs).map_err(|e| format!("schedule: {e}"))
}

/// `schedule_capacity`, checked.
fn capacity(l: &Layout, values: &Values) -> Result<usize, String> {
    match values.integer(l.schedule_capacity) {
        c @ 1.. if c as usize <= CAPACITY => Ok(c as usize),
        c => Err(format!("schedule_capacity = {c} must be in 1..={CAPACITY}")),
    }
}

fn settings(l: &Layout, values: &Values) -> Result<LearnSettings, String> {
    let s = LearnSettings {
        gains: (values.real(l.k_r), values.real(l.k_n)),
        terminal_tol: values.real(l.terminal_tol),
        step_tol: values.real(l.step_tol),
        ..LearnSettings::default()
    };
    s.validate()
        .map_err(|e| format!("learning settings: {e}"))?;
    Ok(s)
}

fn core_err(what: &str) -> impl Fn(Error) -> String + '_ {
    move |e| format!("{what}: {e}")
}

impl LearnerFmu {
    fn relative(&self, t: f64) -> f64 {
        t - self.start_time
    }

    fn tie(&self) -> f64 {
        TIE * self.plan.tf.max(1.0)
    }

    fn end(&self) -> f64 {
        self.plan.points.last().map_or(self.plan.tf, |p| p.t)
    }

    /// The inputs at relative time `tau` (the later segment at a switching
    /// instant); `None` once the trial has ended.
    fn input_at(&self, tau: f64) -> Option<&[f64]> {
        let tie = self.tie();
        self.plan
            .segments
            .iter()
            .find(|s| tau < s.start + s.duration - tie)
            .map(|s| s.u.as_slice())
    }

    /// The first point after relative time `tau` matching `pred`.
    fn next_point(&self, tau: f64, pred: impl Fn(&Point) -> bool) -> f64 {
        self.point_after(tau, pred).map_or(self.end(), |p| p.t)
    }

    /// The first point after relative time `tau` (beyond the tie) matching
    /// `pred`, if any.
    fn point_after(&self, tau: f64, pred: impl Fn(&Point) -> bool) -> Option<&Point> {
        let tie = self.tie();
        self.plan.points.iter().find(|p| p.t > tau + tie && pred(p))
    }

    /// Writes the outputs that depend on the time.
    fn write_time_outputs(&self, values: &mut Values, tau: f64) {
        let l = &self.layout;
        match self.input_at(tau) {
            Some(u) => values.set_reals(l.u, u),
            None => values.set_reals(l.u, &vec![0.0; l.n_inputs]),
        }
        values.set_real(
            l.next_sample_time,
            self.start_time + self.next_point(tau, |p| p.sample.is_some()),
        );
        values.set_real(
            l.next_switch_time,
            self.start_time + self.next_point(tau, |p| p.switch),
        );
        values.set_boolean(l.trial_done, self.ended);
        values.set_integer(
            l.n_samples,
            self.times.len() as i32 + i32::from(self.learned.is_some()),
        );
    }

    /// Writes `next_…` from a learner state.
    fn write_state(&self, values: &mut Values, state: &LearnerState<CAPACITY>) {
        let l = &self.layout;
        let next = state.schedule.normalized();
        for j in 0..l.n_inputs {
            let mut signed = [0.0; CAPACITY];
            for (slot, v) in signed.iter_mut().zip(next.signed(j)) {
                *slot = v;
            }
            values.set_reals(l.next_schedule + (j * CAPACITY) as u32, &signed);
            values.set_integer(l.next_n_intervals + j as u32, next.arcs_of(j).len() as i32);
        }
        values.set_real(l.next_tf, next.tf());
        let theta = match self.kind {
            LearnerKind::Exact if state.parameters.len() == l.n_theta => &state.parameters[..],
            _ => &self.theta[..],
        };
        values.set_reals(l.next_theta, theta);
        values.set_integer(l.next_estimates, state.estimates as i32);
        values.set_integer(l.next_trial, state.trial as i32);
    }

    fn boundary(&self) -> (&[f64], &[f64]) {
        (&self.x0, &self.xf)
    }

    fn record(
        &self,
        times: &[f64],
        states: &[f64],
    ) -> Result<(TrialOutcome, LearnerState<CAPACITY>), Error> {
        let mut state = self.start.clone();
        let outcome = self.model.learn_record(
            self.kind,
            &self.values,
            self.boundary(),
            &self.settings,
            &mut state,
            times,
            states,
        )?;
        Ok((outcome, state))
    }

    /// The learning update with the inputs as the terminal state (once per
    /// distinct terminal state).
    fn learn(&mut self, values: &mut Values, log: &Log) -> Outcome {
        let l = self.layout;
        let terminal = reals(values, l.inputs, l.n_states);
        let bits: Vec<u64> = terminal.iter().map(|v| v.to_bits()).collect();
        if self.learned.as_ref().is_some_and(|b| *b == bits) {
            return Outcome::Ok;
        }
        let error: Vec<f64> = terminal
            .iter()
            .zip(&self.xf)
            .map(|(x, f)| (x - f).abs())
            .collect();
        values.set_real(l.terminal_error, error.iter().fold(0.0, |m, e| e.max(m)));
        values.set_real(l.terminal_error_l1, error.iter().sum());
        self.learned = Some(bits);
        let mut times = self.times.clone();
        let mut states = self.states.clone();
        let result = if times.len() >= SAMPLES {
            Err((
                status::FAILED,
                format!(
                    "the learning update failed (the measurement holds at most {SAMPLES} samples)"
                ),
            ))
        } else {
            times.push(self.plan.tf);
            states.extend_from_slice(&terminal);
            match implausible(
                self.acrobot.as_ref(),
                &self.state_names,
                self.plan.tf,
                &times,
                &states,
            ) {
                Some(reason) => Err((status::IMPLAUSIBLE, format!("{reason}; no update computed"))),
                None => self
                    .record(&times, &states)
                    .map_err(|e| (status::FAILED, format!("the learning update failed ({e})")))
                    .and_then(|(o, state)| {
                        // The next trial must be runnable: the same checks
                        // as at its initialization.
                        let next = state.schedule.normalized();
                        if let Some(j) = (0..l.n_inputs).find(|&j| next.arcs_of(j).len() > self.capacity) {
                            return Err((
                                status::FAILED,
                                format!(
                                    "the updated schedule needs {} intervals of {}; schedule_capacity = {} (raise it)",
                                    next.arcs_of(j).len(),
                                    tables::input_names(self.model)[j],
                                    self.capacity
                                ),
                            ));
                        }
                        match sample_count(next.tf(), self.period) {
                            Ok(_) => Ok((o, state)),
                            Err(e) => Err((
                                status::FAILED,
                                format!("the updated schedule cannot be run: {e}"),
                            )),
                        }
                    }),
            }
        };
        let outcome = match result {
            Ok((o, state)) => {
                self.write_state(values, &state);
                values.set_real(l.terminal_error, o.terminal_error);
                values.set_real(l.terminal_error_l1, o.terminal_error_l1);
                values.set_real(l.step, o.step);
                values.set_boolean(l.converged, o.converged);
                values.set_integer(
                    l.model_fit,
                    match o.fit_test.map(|t| t.fit) {
                        None => 0,
                        Some(ModelFit::Consistent) => 1,
                        Some(ModelFit::StructuralMismatch) => 2,
                    },
                );
                values.set_real(l.fit_ratio, o.fit_test.map_or(0.0, |t| t.ratio));
                values.set_integer(
                    l.status,
                    if o.converged {
                        status::CONVERGED
                    } else {
                        status::UPDATED
                    },
                );
                log.event(&format!(
                    "trial {}: tf = {}, {} intervals, |x(tf) - xf| = {:e} (inf), {:e} (1); step {:e}; {}; next tf = {}",
                    o.trial,
                    o.tf,
                    o.intervals,
                    o.terminal_error,
                    o.terminal_error_l1,
                    o.step,
                    if o.converged { "converged" } else { "updated" },
                    values.real(l.next_tf)
                ));
                Outcome::Ok
            }
            Err((code, reason)) => {
                let start = self.start.clone();
                self.write_state(values, &start);
                values.set_real(l.step, f64::NAN);
                values.set_boolean(l.converged, false);
                values.set_integer(l.model_fit, 0);
                values.set_real(l.fit_ratio, 0.0);
                values.set_integer(l.status, code);
                log.warning(&format!(
                    "trial {}: {reason}; status = {code}, next_… hold this trial's schedule to run it again",
                    self.start.trial
                ));
                Outcome::Warning
            }
        };
        let tau = self.end();
        self.write_time_outputs(values, tau);
        outcome
    }

    /// The learner of the variant `info` from the parameters in `values`
    /// (checked), at the start of its trial, and the number of intervals
    /// the trial runs. Writes nothing: [`Model::initialize`] writes the
    /// initial outputs, [`Model::deserialize`] restores them.
    fn build(info: &ModelInfo, values: &Values, start_time: f64) -> Result<(Self, usize), String> {
        let model = info
            .model
            .ok_or_else(|| format!("{} is not a registry model's FMU", info.identifier))?;
        let (_, l) = table(model);
        let params = reals(values, l.params, l.n_params);
        tables::check_values(model, &params).map_err(|e| format!("model: {e}"))?;
        let kind = match values.integer(l.learner) {
            0 => LearnerKind::Paper,
            1 => LearnerKind::Exact,
            k => return Err(format!("learner = {k} must be 0 (paper) or 1 (exact)")),
        };
        let period = values.real(l.sample_period);
        if !(period.is_finite() && period > 0.0) {
            return Err(format!(
                "sample_period = {period} must be positive and finite"
            ));
        }
        let settings = settings(&l, values)?;
        let capacity = capacity(&l, values)?;
        let initial = signed_schedule(model, &l, values, capacity)?;
        // Before anything is built: the trial's samples must fit (a tiny
        // period or a huge carried-in tf is refused here, in constant time).
        sample_count(initial.normalized().tf(), period)?;
        let trial = values.integer(l.trial);
        let estimates = values.integer(l.estimates);
        if trial < 0 || estimates < 0 {
            return Err(format!(
                "trial = {trial} and estimates = {estimates} must be >= 0"
            ));
        }
        let theta = reals(values, l.theta, l.n_theta);
        let (x0, xf) = model.task(&params).map_err(core_err("task"))?;
        let what = match kind {
            LearnerKind::Paper => "starting the paper learner",
            LearnerKind::Exact => "starting the exact learner",
        };
        let mut start = model
            .learn_start(kind, &params, (&x0, &xf), &initial, &settings)
            .map_err(core_err(what))?;
        if kind == LearnerKind::Exact {
            if estimates > 0 {
                registry::visit(model, &params, CheckTheta(&theta))
                    .and_then(|r| r)
                    .map_err(core_err("theta[]"))?;
                start.parameters.clear();
                for v in &theta {
                    let _ = start.parameters.push(*v); // identified ≤ 16
                }
            }
            start.estimates = estimates as usize;
        }
        start.trial = trial as usize;
        let running = model
            .learn_next(kind, &params, (&x0, &xf), &settings, &start)
            .map_err(core_err("resuming the learner"))?;
        // Bounded by the check above (at most SAMPLES + 1 samples and one
        // point per interval); the exact count, once more.
        let plan = trial_plan(model, &params, &running, period).map_err(core_err("schedule"))?;
        let samples = plan.points.iter().filter(|p| p.sample.is_some()).count();
        if samples > SAMPLES {
            return Err(format!(
                "tf = {} s sampled every {period} s needs {samples} samples; the learner holds {SAMPLES}",
                plan.tf
            ));
        }
        let fmu = Self {
            model,
            layout: l,
            state_names: tables::states(model).into_iter().map(|s| s.name).collect(),
            kind,
            acrobot: registry::visit(model, &params, AsAcrobot).ok().flatten(),
            values: params,
            x0: x0.to_vec(),
            xf: xf.to_vec(),
            settings,
            start,
            theta,
            period,
            capacity,
            plan,
            cursor: 0,
            times: Vec::with_capacity(samples),
            states: Vec::with_capacity(samples * l.n_states),
            start_time,
            ended: false,
            frozen: false,
            learned: None,
            warned_crossing: false,
            missed: 0,
        };
        Ok((fmu, running.len()))
    }
}

impl Model for LearnerFmu {
    /// The acrobot's under its historical name (`BangBangLearner.fmu`).
    fn info() -> ModelInfo {
        let model = registry::find(tables::LEGACY_LEARNER.0).unwrap_or(MODELS[0]);
        info_named(model, tables::LEGACY_LEARNER.1.into())
    }

    /// One per registry model (`<Model>Learner`, in registry order), then
    /// `BangBangLearner` (the acrobot's, [`Model::info`]).
    fn variants() -> Vec<ModelInfo> {
        let mut all: Vec<ModelInfo> = MODELS.iter().map(|m| info(*m)).collect();
        all.push(Self::info());
        all
    }

    /// The model file's learner (`<Model>Learner`).
    fn variants_of(model: &'static dyn AnyModel) -> Vec<ModelInfo> {
        vec![info(model)]
    }

    fn initialize(
        info: &ModelInfo,
        values: &mut Values,
        start_time: f64,
        log: &Log,
    ) -> Result<Self, String> {
        let (fmu, running) = Self::build(info, values, start_time)?;
        let l = fmu.layout;
        let start = fmu.start.clone();
        fmu.write_state(values, &start);
        values.set_real(l.tf, fmu.plan.tf);
        for r in [l.terminal_error, l.terminal_error_l1, l.step] {
            values.set_real(r, f64::NAN);
        }
        values.set_integer(l.trial_index, start.trial as i32);
        values.set_integer(l.intervals, running as i32);
        values.set_integer(l.status, status::RUNNING);
        values.set_boolean(l.converged, false);
        values.set_integer(l.model_fit, 0);
        values.set_real(l.fit_ratio, 0.0);
        fmu.write_time_outputs(values, 0.0);
        log.event(&format!(
            "trial {}: {} learner, {running} intervals, tf = {}, {} communication points ({})",
            start.trial,
            fmu.kind.as_str(),
            fmu.plan.tf,
            fmu.plan.points.len(),
            fmu.model.name()
        ));
        Ok(fmu)
    }

    /// What the trial has recorded, the rest being rebuilt from the
    /// variables (the parameters fix the trial): the cursor, the missed
    /// samples, the flags, the samples, the terminal state of the last
    /// update. Little endian, counts as `u32`.
    fn serialize(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&(self.cursor as u32).to_le_bytes());
        out.extend_from_slice(&(self.missed as u32).to_le_bytes());
        out.push(
            u8::from(self.ended)
                | u8::from(self.frozen) << 1
                | u8::from(self.warned_crossing) << 2
                | u8::from(self.learned.is_some()) << 3,
        );
        out.extend_from_slice(&(self.times.len() as u32).to_le_bytes());
        for v in self.times.iter().chain(&self.states) {
            out.extend_from_slice(&v.to_bits().to_le_bytes());
        }
        for bits in self.learned.iter().flatten() {
            out.extend_from_slice(&bits.to_le_bytes());
        }
    }

    fn deserialize(
        info: &ModelInfo,
        values: &Values,
        start_time: f64,
        bytes: &[u8],
    ) -> Result<Self, String> {
        let (mut fmu, _) = Self::build(info, values, start_time)?;
        let mut r = crate::instance::Reader::new(bytes);
        let points = fmu.plan.points.len();
        let cursor = r.u32()? as usize;
        let missed = r.u32()? as usize;
        let flags = r.u8()?;
        let count = r.u32()? as usize;
        // Checked against the trial's own plan before anything is read
        // into memory: a corrupt count cannot allocate.
        let passed = fmu.plan.points[..cursor.min(points)]
            .iter()
            .filter(|p| p.sample.is_some())
            .count();
        if cursor > points || flags > 0b1111 || count.checked_add(missed) != Some(passed) {
            return Err(format!(
                "the learner's part of the serialized state does not fit its trial \
                 (cursor {cursor} of {points} points, {count} samples + {missed} missed of {passed})"
            ));
        }
        let n = fmu.layout.n_states;
        let mut real = || r.u64().map(f64::from_bits);
        let times = (0..count).map(|_| real()).collect::<Result<Vec<_>, _>>()?;
        let states = (0..count * n)
            .map(|_| real())
            .collect::<Result<Vec<_>, _>>()?;
        let learned = if flags & 0b1000 != 0 {
            Some((0..n).map(|_| r.u64()).collect::<Result<Vec<_>, _>>()?)
        } else {
            None
        };
        if !r.done() {
            return Err("trailing bytes after the learner's serialized state".into());
        }
        if times.iter().any(|t| !t.is_finite()) || times.windows(2).any(|w| w[1] < w[0]) {
            return Err(
                "a serialized sample time is not finite, or earlier than the one before".into(),
            );
        }
        if states.iter().any(|x| !x.is_finite()) {
            return Err("a serialized sample state is not finite".into());
        }
        fmu.cursor = cursor;
        fmu.missed = missed;
        fmu.ended = flags & 0b1 != 0;
        fmu.frozen = flags & 0b10 != 0;
        fmu.warned_crossing = flags & 0b100 != 0;
        fmu.times = times;
        fmu.states = states;
        fmu.learned = learned;
        Ok(fmu)
    }

    /// The first communication point (switching instant, sample instant,
    /// `tf`) after `t` and up to `t + h`; one within the tie of `t + h` is
    /// `t + h` itself.
    fn next_event(&self, t: f64, h: f64) -> Option<f64> {
        if self.ended {
            return None;
        }
        let (tau, tau1, tie) = (self.relative(t), self.relative(t + h), self.tie());
        let p = self.point_after(tau, |_| true)?;
        if p.t >= tau1 - tie {
            return (p.t <= tau1 + tie).then_some(t + h);
        }
        Some(self.start_time + p.t)
    }

    fn update(&mut self, values: &mut Values, log: &Log) -> Result<Outcome, String> {
        if self.ended && !self.frozen {
            return Ok(self.learn(values, log));
        }
        Ok(Outcome::Ok)
    }

    fn do_step(
        &mut self,
        values: &mut Values,
        t: f64,
        h: f64,
        log: &Log,
    ) -> Result<Outcome, String> {
        let tau = self.relative(t);
        let tau1 = self.relative(t + h);
        let tie = self.tie();
        let mut outcome = Outcome::Ok;
        if self.ended {
            // Past tf: the update (computed from the inputs at tf) is final.
            if !self.frozen {
                outcome = self.learn(values, log);
                self.frozen = true;
            }
            self.write_time_outputs(values, tau1);
            return Ok(outcome);
        }
        // The sample at the current point, with the inputs set for it.
        while let Some(p) = self.plan.points.get(self.cursor).copied() {
            if p.t < tau - tie {
                self.missed += usize::from(p.sample.is_some());
                self.cursor += 1;
            } else if p.t <= tau + tie {
                if let Some(ts) = p.sample {
                    if self.times.len() >= SAMPLES {
                        return Err(format!(
                            "recording the sample at t = {ts}: the measurement holds at most {SAMPLES} samples"
                        ));
                    }
                    let l = self.layout;
                    self.times.push(ts);
                    self.states
                        .extend_from_slice(&reals(values, l.inputs, l.n_states));
                }
                self.cursor += 1;
                break;
            } else {
                break;
            }
        }
        // What this step passes over.
        for p in self.plan.points[self.cursor..]
            .iter()
            .take_while(|p| p.t < tau1 - tie)
        {
            if p.switch && !self.warned_crossing {
                self.warned_crossing = true;
                log.warning(&format!(
                    "the communication step [{t}, {}] crosses the switching instant {}: the plant sees the input change late (step to next_switch_time)",
                    t + h,
                    self.start_time + p.t
                ));
                outcome = Outcome::Warning;
            }
        }
        if tau1 >= self.end() - tie {
            self.ended = true;
            log.event(&format!(
                "trial {} reached tf = {} with {} samples ({} missed)",
                self.start.trial,
                self.plan.tf,
                self.times.len(),
                self.missed
            ));
        }
        self.write_time_outputs(values, tau1);
        Ok(outcome)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::variables::Causality;
    use mintime_core::learn::{Measurement, Plant, SimulatedPlant};
    use mintime_core::models::acrobot::{self, AcrobotParams};

    fn acrobot_model() -> &'static dyn AnyModel {
        registry::find("acrobot").unwrap()
    }

    fn sampled_times(signed: &[f64], period: f64) -> Vec<f64> {
        let plant_model = Acrobot::<f64>::new(AcrobotParams::paper_plant()).unwrap();
        let mut plant =
            SimulatedPlant::<_, 4, 1>::new(plant_model, acrobot::x0(), period, 0.0, 1).unwrap();
        let mut m = Measurement::<4, SAMPLES>::new();
        let s = Sched::from_signed(signed).unwrap();
        Plant::<4, CAPACITY, SAMPLES>::run(&mut plant, 0, &s, &mut m).unwrap();
        m.times().to_vec()
    }

    fn plan_of(model: &dyn AnyModel, s: &Sched, period: f64) -> TrialPlan {
        let values = model.values_with(&[]).unwrap();
        trial_plan(model, &values, &s.normalized(), period).unwrap()
    }

    fn timeline_times(signed: &[f64], period: f64) -> Vec<f64> {
        plan_of(
            acrobot_model(),
            &Sched::from_signed(signed).unwrap(),
            period,
        )
        .points
        .iter()
        .filter_map(|p| p.sample)
        .collect()
    }

    #[test]
    fn timeline_samples_exactly_where_the_simulated_plant_does() {
        let cases: [(&[f64], f64); 5] = [
            (&acrobot::paper_initial_guess(), 0.01),
            (&acrobot::PAPER_LEARNED, 0.01),
            // A switch that coincides with a sample instant up to rounding
            // (0.33 vs 33 · 0.01), one exactly on a multiple, and a period
            // that does not divide tf.
            (&[0.33, -0.5, 0.25], 0.01),
            (&[0.5, -0.5], 0.125),
            (&[-0.3697, 0.9805, -1.0187], 0.03),
        ];
        // A switch one ulp after the sample instant 29 · 0.01: the sample is
        // taken at the next segment's start (the core's tie rule).
        let ulp_after = f64::from_bits((29.0f64 * 0.01).to_bits() + 1);
        let tie_case = [ulp_after, -0.5];
        let b = timeline_times(&tie_case, 0.01);
        assert!(b.contains(&ulp_after) && !b.contains(&(29.0 * 0.01)));
        for (signed, period) in cases.into_iter().chain([(&tie_case[..], 0.01)]) {
            let a = sampled_times(signed, period);
            let b = timeline_times(signed, period);
            assert_eq!(a.len(), b.len(), "{signed:?}");
            for (x, y) in a.iter().zip(&b) {
                assert_eq!(x.to_bits(), y.to_bits(), "{signed:?}: {x} vs {y}");
            }
        }
    }

    /// Every model's default trial: the communication points sample where
    /// the core's simulated plant does, and hold every switch; the plant
    /// FMU's steps between them (the integrator's step carried across)
    /// measure the simulated plant's states, to the bit.
    #[test]
    fn every_models_trial_samples_where_the_core_does() {
        for model in MODELS {
            let values = model.values_with(&[]).unwrap();
            let (x0, _) = model.task(&values).unwrap();
            let guess = model.guess(&values).unwrap().normalized();
            for period in [0.01, 0.037] {
                let plan = plan_of(*model, &guess, period);
                let mut times = vec![0.0; SAMPLES];
                let mut states = vec![0.0; SAMPLES * x0.len()];
                let n = model
                    .simulate(
                        &values,
                        &x0,
                        &guess,
                        registry::Sampling::new(period, 0.0, 1),
                        0,
                        &mut times,
                        &mut states,
                    )
                    .unwrap();
                let ours: Vec<f64> = plan.points.iter().filter_map(|p| p.sample).collect();
                assert_eq!(ours.len(), n, "{}", model.name());
                for (x, y) in times[..n].iter().zip(&ours) {
                    assert_eq!(x.to_bits(), y.to_bits(), "{}", model.name());
                }
                assert_eq!(
                    sample_count(guess.tf(), period).unwrap(),
                    n,
                    "{}",
                    model.name()
                );
                let last = plan.points.last().unwrap();
                assert!(last.switch && last.sample == Some(plan.tf));
                assert!(plan.points.windows(2).all(|w| w[1].t > w[0].t));
                assert_eq!(
                    plan.points.iter().filter(|p| p.switch).count(),
                    plan.segments.len()
                );
                let nx = x0.len();
                let (mut x, mut carried, mut t) = (x0.as_slice().to_vec(), 0.0, 0.0);
                let mut sampled = vec![x.clone()];
                for point in &plan.points[1..] {
                    let segment = plan
                        .segments
                        .iter()
                        .find(|s| 0.5 * (t + point.t) < s.start + s.duration)
                        .unwrap();
                    (x, carried) = crate::plant::advance(
                        *model,
                        &values,
                        &x,
                        &segment.u,
                        point.t - t,
                        carried,
                    )
                    .unwrap();
                    t = point.t;
                    if point.sample.is_some() {
                        sampled.push(x.clone());
                    }
                }
                assert_eq!(sampled.concat(), states[..n * nx], "{}", model.name());
            }
        }
    }

    #[test]
    fn sample_count_is_the_timelines_count_without_building_it() {
        let schedules: [&[f64]; 4] = [
            &acrobot::paper_initial_guess(),
            &acrobot::PAPER_LEARNED,
            &[0.33, -0.5, 0.25],
            &[-0.3697, 0.9805, -1.0187],
        ];
        for signed in schedules {
            let s = Sched::from_signed(signed).unwrap().normalized();
            let tf = s.tf();
            // Periods that divide tf, miss it by an ulp, and straddle the
            // capacity (4096 samples: tf / 4095 fits, tf / 4095.5 not).
            let mut periods = vec![0.01, 0.03, 0.125, 0.33, tf, 2.0 * tf, 1e3];
            for n in [1.0, 2.0, 100.0, 4094.0, 4095.0, 4095.5, 4096.0] {
                let p = tf / n;
                periods.extend([
                    p,
                    f64::from_bits(p.to_bits() - 1),
                    f64::from_bits(p.to_bits() + 1),
                ]);
            }
            for period in periods {
                match sample_count(tf, period) {
                    Ok(n) => {
                        let plan = plan_of(acrobot_model(), &s, period);
                        let count = plan.points.iter().filter(|p| p.sample.is_some()).count();
                        assert_eq!(n, count, "tf {tf}, period {period}");
                    }
                    Err(e) => {
                        assert!(e.contains("at most 4096"), "{e}");
                        assert!(sample_times::<1>(&s, period).is_err());
                    }
                }
            }
        }
        // Refused in constant time, whatever the magnitudes.
        for (tf, period) in [
            (7.8, 5e-324),
            (7.8, f64::MIN_POSITIVE),
            (1e308, 0.01),
            (f64::MAX, f64::MIN_POSITIVE),
            (f64::INFINITY, 0.01),
            (f64::NAN, 0.01),
            (7.8, f64::NAN),
            (7.8, f64::INFINITY),
            (7.8, 0.0),
            (7.8, -0.01),
            (-1.0, 0.01),
        ] {
            assert!(sample_count(tf, period).is_err(), "{tf}, {period}");
        }
        assert_eq!(sample_count(0.0, 0.01), Ok(2));
    }

    #[test]
    fn implausible_names_the_first_absurd_sample() {
        let names: Vec<String> = tables::states(acrobot_model())
            .into_iter()
            .map(|s| s.name)
            .collect();
        let model = Acrobot::<f64>::new(AcrobotParams::nominal()).unwrap();
        let (angle, rate) = plausible_bounds(&model, 7.8);
        let times = vec![0.0, 1.0];
        let states = vec![0.0, 0.0, 0.0, 0.0, angle, -angle, rate, -rate];
        assert_eq!(
            implausible(Some(&model), &names, 7.8, &times, &states),
            None
        );
        let (mut t2, mut s2) = (times.clone(), states.clone());
        t2.push(2.0);
        s2.extend([0.0, 0.0, 0.0, rate * 1.001]);
        let reason = implausible(Some(&model), &names, 7.8, &t2, &s2).unwrap();
        assert!(
            reason.contains("dtheta2") && reason.contains("t = 2 s"),
            "{reason}"
        );
        // Without the acrobot's bound: finiteness only.
        assert_eq!(implausible(None, &names, 7.8, &t2, &s2), None);
        let (mut t3, mut s3) = (times.clone(), states.clone());
        t3.push(3.0);
        s3.extend([f64::NAN, 0.0, 0.0, 0.0]);
        for acrobot in [Some(&model), None] {
            let reason = implausible(acrobot, &names, 7.8, &t3, &s3).unwrap();
            assert!(
                reason.contains("theta1 = NaN") && reason.contains("not finite"),
                "{reason}"
            );
        }
        // A heavier model has more inertia: tighter bounds.
        let heavy = Acrobot::<f64>::new(AcrobotParams {
            m1: 1.4,
            m2: 1.4,
            ..AcrobotParams::nominal()
        })
        .unwrap();
        let (a2, r2) = plausible_bounds(&heavy, 7.8);
        assert!(a2 < angle && r2 < rate);
    }

    #[test]
    fn table_matches_the_value_references() {
        let info = LearnerFmu::info();
        assert_eq!(info.identifier, "BangBangLearner");
        info.table.check().unwrap();
        let t = &info.table;
        let name = |vr: u32| t.get(vr).unwrap().name.clone();
        assert_eq!(name(vr::PARAMS + 9), "u_max");
        assert_eq!(name(vr::K_R), "k_r");
        assert_eq!(name(vr::STEP_TOL), "step_tol");
        assert_eq!(name(vr::SCHEDULE + 31), "schedule[31]");
        assert_eq!(name(vr::THETA + 4), "theta[4]");
        assert_eq!(name(vr::LEARNER), "learner");
        assert_eq!(name(vr::ESTIMATES), "estimates");
        assert_eq!(name(vr::INPUTS), "theta1");
        assert_eq!(name(vr::U), "u");
        assert_eq!(name(vr::NEXT_TF), "next_tf");
        assert_eq!(name(vr::NEXT_SCHEDULE + 31), "next_schedule[31]");
        assert_eq!(name(vr::NEXT_THETA + 4), "next_theta[4]");
        assert_eq!(name(vr::NEXT_N_INTERVALS), "next_n_intervals");
        assert_eq!(name(vr::STATUS), "status");
        assert_eq!(name(vr::INTERVALS), "intervals");
        assert_eq!(name(vr::CONVERGED), "converged");
        assert_eq!(name(vr::SCHEDULE_CAPACITY), "schedule_capacity");
        assert_eq!(name(vr::MODEL_FIT), "model_fit");
        assert_eq!(name(vr::FIT_RATIO), "fit_ratio");
        assert_eq!(t.variables().len() as u32, vr::FIT_RATIO + 1);
        let (_, l) = table(acrobot_model());
        let expected = [
            (l.params, vr::PARAMS),
            (l.k_r, vr::K_R),
            (l.k_n, vr::K_N),
            (l.sample_period, vr::SAMPLE_PERIOD),
            (l.terminal_tol, vr::TERMINAL_TOL),
            (l.step_tol, vr::STEP_TOL),
            (l.schedule, vr::SCHEDULE),
            (l.theta, vr::THETA),
            (l.learner, vr::LEARNER),
            (l.n_intervals, vr::N_INTERVALS),
            (l.trial, vr::TRIAL),
            (l.estimates, vr::ESTIMATES),
            (l.inputs, vr::INPUTS),
            (l.u, vr::U),
            (l.tf, vr::TF),
            (l.next_sample_time, vr::NEXT_SAMPLE_TIME),
            (l.next_switch_time, vr::NEXT_SWITCH_TIME),
            (l.terminal_error, vr::TERMINAL_ERROR),
            (l.terminal_error_l1, vr::TERMINAL_ERROR_L1),
            (l.step, vr::STEP),
            (l.next_tf, vr::NEXT_TF),
            (l.next_schedule, vr::NEXT_SCHEDULE),
            (l.next_theta, vr::NEXT_THETA),
            (l.next_n_intervals, vr::NEXT_N_INTERVALS),
            (l.next_trial, vr::NEXT_TRIAL),
            (l.next_estimates, vr::NEXT_ESTIMATES),
            (l.trial_index, vr::TRIAL_INDEX),
            (l.n_samples, vr::N_SAMPLES),
            (l.status, vr::STATUS),
            (l.intervals, vr::INTERVALS),
            (l.trial_done, vr::TRIAL_DONE),
            (l.converged, vr::CONVERGED),
            (l.schedule_capacity, vr::SCHEDULE_CAPACITY),
            (l.model_fit, vr::MODEL_FIT),
            (l.fit_ratio, vr::FIT_RATIO),
        ];
        for (a, b) in expected {
            assert_eq!(a, b, "{}", name(b));
        }
        // The start values: the paper's guess and the nominal identified
        // parameters.
        let guess = acrobot::paper_initial_guess();
        for (i, g) in guess.iter().enumerate() {
            assert_eq!(
                t.get(vr::SCHEDULE + i as u32).unwrap().start,
                Value::Real(*g)
            );
        }
        let nominal = Acrobot::<f64>::new(AcrobotParams::nominal()).unwrap();
        let theta = mintime_core::learn::Identifiable::<4, 1, 5>::parameters(&nominal);
        for (i, p) in theta.iter().enumerate() {
            assert_eq!(t.get(vr::THETA + i as u32).unwrap().start, Value::Real(*p));
        }
    }

    /// Every model's learner table: unique names, units where the registry
    /// has them, dense value references, and the layout where the table
    /// puts each variable.
    #[test]
    fn every_models_table_follows_the_registry() {
        let variants = LearnerFmu::variants();
        assert_eq!(variants.len(), MODELS.len() + 1);
        let guids: std::collections::HashSet<String> = variants.iter().map(|v| v.guid()).collect();
        assert_eq!(guids.len(), variants.len());
        for (model, info) in MODELS.iter().zip(&variants) {
            info.table.check().unwrap();
            let (t, l) = table(*model);
            assert_eq!(t.canonical(), info.table.canonical());
            let name = |vr: u32| t.get(vr).unwrap().name.clone();
            let r = model.inputs();
            for (i, p) in model.parameters().iter().enumerate() {
                let v = t.get(l.params + i as u32).unwrap();
                assert_eq!(v.name, p.name);
                assert_eq!(v.start, Value::Real(p.nominal));
                assert!(v.unit.is_some(), "{}", v.name);
            }
            let states = tables::states(*model);
            for (i, s) in states.iter().enumerate() {
                let v = t.get(l.inputs + i as u32).unwrap();
                assert_eq!(v.name, s.name);
                assert_eq!(v.causality, Causality::Input);
                assert!(v.unit.is_some(), "{}", v.name);
            }
            for j in 0..r {
                let u = t.get(l.u + j as u32).unwrap();
                assert_eq!(u.name, tables::input_names(*model)[j]);
                assert!(u.unit.is_some(), "{}", u.name);
                let base = per_input(*model, "schedule", j);
                assert_eq!(
                    name(l.schedule + (j * CAPACITY) as u32 + 31),
                    format!("{base}[31]")
                );
                assert_eq!(
                    name(l.next_schedule + (j * CAPACITY) as u32),
                    format!("next_{base}[0]")
                );
                assert_eq!(
                    name(l.n_intervals + j as u32),
                    per_input(*model, "n_intervals", j)
                );
                assert_eq!(
                    name(l.next_n_intervals + j as u32),
                    format!("next_{}", per_input(*model, "n_intervals", j))
                );
            }
            assert_eq!(l.n_theta, model.identified());
            assert_eq!(name(l.converged), "converged");
            assert_eq!(name(l.schedule_capacity), "schedule_capacity");
            assert_eq!(l.schedule_capacity, l.converged + 1);
            assert_eq!(name(l.model_fit), "model_fit");
            assert_eq!(name(l.fit_ratio), "fit_ratio");
            assert_eq!(t.variables().len() as u32, l.fit_ratio + 1);
            t.check().unwrap();
            assert_eq!(info.identifier, tables::learner_identifier(*model));
        }
    }

    /// The default start values run: every model's learner initializes.
    #[test]
    fn every_models_learner_starts_from_its_start_values() {
        let logger = crate::instance::Logger::new(None, c"t", false);
        for info in LearnerFmu::variants() {
            let mut values = info.table.start_values();
            let fmu = LearnerFmu::initialize(&info, &mut values, 0.0, &Log::new(&logger))
                .unwrap_or_else(|e| panic!("{}: {e}", info.identifier));
            let guess = {
                let m = fmu.model;
                m.guess(&m.values_with(&[]).unwrap()).unwrap()
            };
            assert_eq!(fmu.plan.tf, guess.tf(), "{}", info.identifier);
            assert_eq!(values.real(fmu.layout.tf), guess.tf());
        }
    }
}
