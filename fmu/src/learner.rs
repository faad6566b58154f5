//! The `BangBangLearner` FMU: the controller and learner of the paper's
//! eq. (12),
//!
//! ```text
//! Δt^{c+1} = Δt^c − k_r A_c⁺ (x_m^c(tf) − xf) − k_n (I − A_c⁺ A_c) ∇w^c
//! ```
//!
//! (the core's [`PaperLearner`]), or the identify-and-re-solve
//! [`ExactLearner`] that reaches the plant's true optimum.
//!
//! One instance runs one trial `c`: from `fmi2ExitInitializationMode` its
//! output `u` is the bang-bang input `±u_max` of the schedule `Δt^c` (the
//! parameters `schedule[0..31]`, `n_intervals`) at the current time; it
//! records its inputs, the measured plant state, at the communication
//! points that are sample instants — `t = 0`, the multiples of
//! `sample_period`, and the trial's end `tf`, exactly the instants at which
//! the core's [`SimulatedPlant`](mintime_core::learn::SimulatedPlant)
//! samples (see [`timeline`]); and once its time reaches `tf`, the first
//! read of an output (or the next step) takes the inputs as the terminal
//! state `x_m^c(tf)` and computes the update (the learner's `record`).
//!
//! `fmi2Reset` returns an instance to its state right after instantiation,
//! so the learner's state passes from one trial to the next through the
//! master: it reads `next_schedule[0..31]`, `next_n_intervals`,
//! `next_trial`, `next_theta[0..4]`, `next_estimates` after a trial and sets
//! them as `schedule`, `n_intervals`, `trial`, `theta`, `estimates` before
//! the next. The trailing zero-length interval of the working schedule is
//! not passed (a signed 0 has no level): the learner re-adds it, with the
//! level opposite to the last interval's, when it starts a trial (core's
//! `prepare`), which is exactly the working schedule it had.
//!
//! The master steps to `min(next_sample_time, next_switch_time)`, so that
//! the plant sees every input change exactly at its switching instant and
//! the measurement holds every sample.

use core::cmp::Ordering;

use mintime_core::learn::exact::ExactLearner;
use mintime_core::learn::paper::PaperLearner;
use mintime_core::learn::{
    Identifiable, LearnSettings, Learner, LearnerState, Measurement, TrialOutcome,
};
use mintime_core::models::acrobot::{self, Acrobot, AcrobotParams};
use mintime_core::schedule::Schedule;
use mintime_core::trajectory::{input_vector, Plan};
use mintime_core::{ControlAffine, Error};
use nalgebra::SVector;

use crate::acrobot::{add_parameters, build, read_parameters, STATES};
use crate::model::{DefaultExperiment, Log, Model, ModelInfo, Outcome};
use crate::variables::{Table, Value, Values, Variability};

/// Interval capacity of a schedule (the host's).
pub const CAPACITY: usize = 32;
/// Sample capacity of a trial's measurement (the host's: 40 s at 100 Hz).
pub const SAMPLES: usize = 4096;
/// Base parameters of the exact learner's identification.
pub const THETA: usize = 5;

/// A schedule of the learner.
pub type Sched = Schedule<CAPACITY>;
/// A trial's measurement.
pub type Meas = Measurement<4, SAMPLES>;

/// The core's tie tolerance of switching and sample instants
/// (`trajectory::TIE`, private there), relative to `max(tf, 1)`.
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

/// Value references.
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
    /// not finite or lies beyond [`plausible_bounds`](super::plausible_bounds).
    /// No update is computed; `next_…` hold this trial's state.
    pub const IMPLAUSIBLE: i32 = -2;
}

/// Which learner.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// The paper's update (12), Jacobian along the measured trajectory.
    Paper,
    /// Identify the model's parameters from the trial, re-solve.
    Exact,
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

/// The number of samples a trial of final time `tf` sampled every `period`
/// takes (the sample points of [`timeline`], and of the core's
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

/// `x` for a message: plain between 1e-4 and 1e6, else in exponent form
/// (`1e-7`, `3e298`, not 298 digits).
fn number(x: f64) -> String {
    if x == 0.0 || !x.is_finite() || (1e-4..1e6).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// The largest plausible `(|θ1|, |θ2|)` and `(|θ̇1|, |θ̇2|)` of a trial of
/// final time `tf` of `model`, from the state `x0` (straight down at rest).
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
    let [a, b, k, _, _] = model.parameters();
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
    let u_max = model.input_bounds().1[0];
    let tf = tf.max(0.0);
    (
        PLAUSIBILITY_FACTOR * u_max * tf * tf / (2.0 * lambda) + PLAUSIBILITY_SLACK,
        PLAUSIBILITY_FACTOR * u_max * tf / lambda + PLAUSIBILITY_SLACK,
    )
}

/// The first measured value of `m` (and of `terminal`, measured at `tf`)
/// beyond the [`plausible_bounds`] of a trial of `model` of final time `tf`,
/// or a non-finite one: the reason.
fn implausible(model: &Acrobot<f64>, tf: f64, m: &Meas) -> Option<String> {
    let (angle, rate) = plausible_bounds(model, tf);
    for (t, x) in m.times().iter().zip(m.states()) {
        for (i, v) in x.iter().enumerate() {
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
                let name = STATES[i].0;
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

/// The communication points of a trial of `plan` sampled every `period`,
/// mirroring the core's `simulate_sampled` (which the simulated plant
/// runs): a sample at `t = 0`; in each segment, samples at the multiples
/// `k·period` below the segment's end less the tie tolerance (one within
/// the tolerance of the previous segment's end is taken at this segment's
/// start); the segment's end `start + duration`; and the last sample
/// recorded at `tf`. Points within the tie tolerance are one point.
pub fn timeline(plan: &Plan<1, CAPACITY>, period: f64) -> Vec<Point> {
    let tie = TIE * plan.tf.max(1.0);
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
    let mut next = 1usize;
    for seg in plan.segments.iter() {
        let stop = seg.start + seg.duration;
        let mut t = seg.start;
        while (next as f64) * period < stop - tie {
            let ts = (next as f64 * period).max(t);
            add(
                &mut points,
                Point {
                    t: ts,
                    sample: Some(ts),
                    switch: false,
                },
            );
            t = ts;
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
    if let Some(last) = points.last_mut() {
        last.sample = Some(plan.tf);
    }
    points
}

/// The terminal state the last update was computed from: a repeated read
/// with the same inputs does not compute it again.
#[derive(Clone, Debug)]
struct Learned {
    /// The terminal state it used (bits).
    inputs: [u64; 4],
}

/// The learner.
#[derive(Clone, Debug)]
pub struct LearnerFmu {
    kind: Kind,
    model: Acrobot<f64>,
    settings: LearnSettings,
    /// The learner's state at the start of this trial.
    start: LearnerState<CAPACITY>,
    /// `theta[0..4]` as given (passed through by the paper learner).
    theta: [f64; THETA],
    /// `sample_period`.
    period: f64,
    /// The schedule this trial runs.
    plan: Plan<1, CAPACITY>,
    points: Vec<Point>,
    /// The first point not yet passed.
    cursor: usize,
    measurement: Box<Meas>,
    start_time: f64,
    /// The trial has reached `tf`.
    ended: bool,
    /// Time has moved past `tf`: the update is final.
    frozen: bool,
    learned: Option<Learned>,
    warned_crossing: bool,
    missed: usize,
}

fn signed_schedule(values: &Values) -> Result<Sched, String> {
    let n = values.integer(vr::N_INTERVALS);
    if !(1..=CAPACITY as i32).contains(&n) {
        return Err(format!("n_intervals = {n} must be in 1..={CAPACITY}"));
    }
    let all = values.reals::<CAPACITY>(vr::SCHEDULE);
    let (used, rest) = all.split_at(n as usize);
    for (i, v) in used.iter().enumerate() {
        if !v.is_finite() || *v == 0.0 {
            return Err(format!(
                "schedule[{i}] = {v}: every interval below n_intervals = {n} must be finite and non-zero (its sign is the input level)"
            ));
        }
    }
    if let Some(i) = rest.iter().position(|v| *v != 0.0) {
        let i = i + n as usize;
        return Err(format!(
            "schedule[{i}] = {} lies beyond n_intervals = {n}: unused entries must be 0",
            all[i]
        ));
    }
    Sched::from_signed(used).map_err(|e| format!("schedule: {e}"))
}

fn settings(values: &Values) -> Result<LearnSettings, String> {
    let s = LearnSettings {
        gains: (values.real(vr::K_R), values.real(vr::K_N)),
        terminal_tol: values.real(vr::TERMINAL_TOL),
        step_tol: values.real(vr::STEP_TOL),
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
        self.points.last().map_or(self.plan.tf, |p| p.t)
    }

    /// The input at relative time `tau` (the later segment at a switching
    /// instant); `None` once the trial has ended.
    fn input_at(&self, tau: f64) -> Option<f64> {
        let tie = self.tie();
        let (lo, hi) = self.model.input_bounds();
        self.plan
            .segments
            .iter()
            .find(|s| tau < s.start + s.duration - tie)
            .map(|s| input_vector(&(lo, hi), &s.levels)[0])
    }

    /// The first point after relative time `tau` matching `pred`.
    fn next_point(&self, tau: f64, pred: impl Fn(&Point) -> bool) -> f64 {
        let tie = self.tie();
        self.points
            .iter()
            .find(|p| p.t > tau + tie && pred(p))
            .map_or(self.end(), |p| p.t)
    }

    /// Writes the outputs that depend on the time.
    fn write_time_outputs(&self, values: &mut Values, tau: f64) {
        values.set_real(vr::U, self.input_at(tau).unwrap_or(0.0));
        values.set_real(
            vr::NEXT_SAMPLE_TIME,
            self.start_time + self.next_point(tau, |p| p.sample.is_some()),
        );
        values.set_real(
            vr::NEXT_SWITCH_TIME,
            self.start_time + self.next_point(tau, |p| p.switch),
        );
        values.set_boolean(vr::TRIAL_DONE, self.ended);
        values.set_integer(
            vr::N_SAMPLES,
            self.measurement.len() as i32 + i32::from(self.learned.is_some()),
        );
    }

    /// Writes `next_…` from a learner state.
    fn write_state(&self, values: &mut Values, state: &LearnerState<CAPACITY>) {
        let next = state.schedule.normalized();
        let mut signed = [0.0; CAPACITY];
        for (slot, v) in signed.iter_mut().zip(next.signed(0)) {
            *slot = v;
        }
        values.set_reals(vr::NEXT_SCHEDULE, &signed);
        values.set_integer(vr::NEXT_N_INTERVALS, next.len() as i32);
        values.set_real(vr::NEXT_TF, next.tf());
        let theta = match self.kind {
            Kind::Exact if state.parameters.len() == THETA => {
                let mut t = [0.0; THETA];
                t.copy_from_slice(&state.parameters);
                t
            }
            _ => self.theta,
        };
        values.set_reals(vr::NEXT_THETA, &theta);
        values.set_integer(vr::NEXT_ESTIMATES, state.estimates as i32);
        values.set_integer(vr::NEXT_TRIAL, state.trial as i32);
    }

    fn record(&self, m: &Meas) -> Result<(TrialOutcome, LearnerState<CAPACITY>), Error> {
        let (x0, xf) = (acrobot::x0(), acrobot::xf());
        let mut state = self.start.clone();
        let outcome = match self.kind {
            Kind::Paper => PaperLearner::<_, 4, 1>::new(&self.model, x0, xf, self.settings)?
                .record(&mut state, m)?,
            Kind::Exact => ExactLearner::<_, 4, 1, THETA>::new(&self.model, x0, xf, self.settings)?
                .record(&mut state, m)?,
        };
        Ok((outcome, state))
    }

    /// The learning update with the inputs as the terminal state (once per
    /// distinct terminal state).
    fn learn(&mut self, values: &mut Values, log: &Log) -> Outcome {
        let inputs = values.reals::<4>(vr::INPUTS);
        let bits = inputs.map(f64::to_bits);
        if self.learned.as_ref().is_some_and(|l| l.inputs == bits) {
            return Outcome::Ok;
        }
        let terminal = SVector::<f64, 4>::from(inputs);
        let error = terminal - acrobot::xf::<f64>();
        values.set_real(vr::TERMINAL_ERROR, error.amax());
        values.set_real(vr::TERMINAL_ERROR_L1, error.iter().map(|v| v.abs()).sum());
        let mut m = (*self.measurement).clone();
        self.learned = Some(Learned { inputs: bits });
        let result = match m.push(self.plan.tf, &terminal) {
            Err(e) => Err((status::FAILED, format!("the learning update failed ({e})"))),
            Ok(()) => match implausible(&self.model, self.plan.tf, &m) {
                Some(reason) => Err((status::IMPLAUSIBLE, format!("{reason}; no update computed"))),
                None => self
                    .record(&m)
                    .map_err(|e| (status::FAILED, format!("the learning update failed ({e})")))
                    .and_then(|(o, state)| {
                        // The next trial must be runnable: the same check
                        // as at its initialization.
                        match sample_count(state.schedule.normalized().tf(), self.period) {
                            Ok(_) => Ok((o, state)),
                            Err(e) => Err((
                                status::FAILED,
                                format!("the updated schedule cannot be run: {e}"),
                            )),
                        }
                    }),
            },
        };
        let outcome = match result {
            Ok((o, state)) => {
                self.write_state(values, &state);
                values.set_real(vr::TERMINAL_ERROR, o.terminal_error);
                values.set_real(vr::TERMINAL_ERROR_L1, o.terminal_error_l1);
                values.set_real(vr::STEP, o.step);
                values.set_boolean(vr::CONVERGED, o.converged);
                values.set_integer(
                    vr::STATUS,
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
                    values.real(vr::NEXT_TF)
                ));
                Outcome::Ok
            }
            Err((code, reason)) => {
                let start = self.start.clone();
                self.write_state(values, &start);
                values.set_real(vr::STEP, f64::NAN);
                values.set_boolean(vr::CONVERGED, false);
                values.set_integer(vr::STATUS, code);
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
}

impl Model for LearnerFmu {
    fn info() -> ModelInfo {
        let mut t = Table::new();
        t.time();
        add_parameters(&mut t, &AcrobotParams::nominal(), "Model: ");
        let d = LearnSettings::default();
        t.parameter(
            "k_r",
            d.gains.0,
            None,
            "Gain k_r of the terminal-error correction (paper learner), 1 >= k_r >= k_n > 0",
        );
        t.parameter(
            "k_n",
            d.gains.1,
            None,
            "Gain k_n of the null-space step (paper learner)",
        );
        t.parameter(
            "sample_period",
            0.01,
            Some("s"),
            "Sample period of the measurement (samples at t = 0, its multiples and tf; at most 4096 per trial)",
        );
        t.parameter(
            "terminal_tol",
            d.terminal_tol,
            None,
            "Converged when the measured |x(tf) - xf| (inf-norm) is below this ...",
        );
        t.parameter(
            "step_tol",
            d.step_tol,
            None,
            "... and the step is below this",
        );
        let guess = acrobot::paper_initial_guess();
        for i in 0..CAPACITY {
            let start = guess.get(i).copied().unwrap_or(0.0);
            t.parameter(
                format!("schedule[{i}]"),
                start,
                Some("s"),
                format!("Signed interval {i} of this trial's schedule (+: u = u_max, -: u = -u_max; 0: unused)"),
            );
        }
        let nominal = Acrobot::<f64>::new(AcrobotParams::nominal())
            .map(|a| a.parameters())
            .unwrap_or([0.0; THETA]);
        let theta_units = ["kg.m2", "kg.m2", "kg.m2", "N.m", "N.m"];
        let theta_names = [
            "a = m1 lc1^2 + I1 + m2 l1^2",
            "b = m2 lc2^2 + I2",
            "k = m2 l1 lc2",
            "g1 = (m1 lc1 + m2 l1) g",
            "g2 = m2 lc2 g",
        ];
        for i in 0..THETA {
            t.parameter(
                format!("theta[{i}]"),
                nominal[i],
                Some(theta_units[i]),
                format!(
                    "Exact learner: identified base parameter {} (used when estimates > 0)",
                    theta_names[i]
                ),
            );
        }
        t.integer_parameter(
            "learner",
            0,
            "Learner: 0 = the paper's update (12), 1 = exact (identify and re-solve)",
        );
        t.integer_parameter(
            "n_intervals",
            guess.len() as i32,
            "Number of intervals in schedule[]",
        );
        t.integer_parameter("trial", 0, "Index of this trial");
        t.integer_parameter(
            "estimates",
            0,
            "Exact learner: number of estimates averaged into theta[] (0: start from the model)",
        );
        for (name, unit, description) in STATES {
            t.input(
                name,
                0.0,
                Some(unit),
                format!("Measured plant state: {description}"),
            );
        }
        let out = |t: &mut Table,
                   name: String,
                   v: Value,
                   unit: Option<&'static str>,
                   feed: bool,
                   description: String| {
            t.output(name, Variability::Discrete, v, unit, feed, description);
        };
        let nan = Value::Real(f64::NAN);
        out(
            &mut t,
            "u".into(),
            Value::Real(0.0),
            Some("N.m"),
            false,
            "Bang-bang input of the schedule (0 after tf)".into(),
        );
        out(
            &mut t,
            "tf".into(),
            nan,
            Some("s"),
            false,
            "Final time of this trial's schedule".into(),
        );
        out(
            &mut t,
            "next_sample_time".into(),
            nan,
            Some("s"),
            false,
            "Next sample instant (tf at the end)".into(),
        );
        out(
            &mut t,
            "next_switch_time".into(),
            nan,
            Some("s"),
            false,
            "Next switching instant or tf: step to min(next_sample_time, next_switch_time)".into(),
        );
        out(
            &mut t,
            "terminal_error".into(),
            nan,
            None,
            true,
            "Measured |x(tf) - xf| (inf-norm) of this trial".into(),
        );
        out(
            &mut t,
            "terminal_error_l1".into(),
            nan,
            None,
            true,
            "Measured |x(tf) - xf| (1-norm, the paper's Table 1)".into(),
        );
        out(
            &mut t,
            "step".into(),
            nan,
            None,
            true,
            "Paper: |(I - A+A) grad w| (inf-norm); exact: largest interval change".into(),
        );
        out(
            &mut t,
            "next_tf".into(),
            nan,
            Some("s"),
            true,
            "Final time of next_schedule (the learned tf)".into(),
        );
        for i in 0..CAPACITY {
            out(
                &mut t,
                format!("next_schedule[{i}]"),
                Value::Real(0.0),
                Some("s"),
                true,
                format!("Signed interval {i} for the next trial (set as schedule[{i}])"),
            );
        }
        for (i, unit) in theta_units.iter().enumerate() {
            out(
                &mut t,
                format!("next_theta[{i}]"),
                nan,
                Some(*unit),
                true,
                format!("theta[{i}] for the next trial"),
            );
        }
        let int = |t: &mut Table, name: &str, feed: bool, description: &str| {
            t.output(
                name,
                Variability::Discrete,
                Value::Integer(0),
                None,
                feed,
                description,
            );
        };
        int(
            &mut t,
            "next_n_intervals",
            true,
            "n_intervals for the next trial",
        );
        int(&mut t, "next_trial", true, "trial for the next trial");
        int(
            &mut t,
            "next_estimates",
            true,
            "estimates for the next trial",
        );
        int(&mut t, "trial_index", false, "Index of this trial");
        int(
            &mut t,
            "n_samples",
            true,
            "Samples measured so far (the terminal one included once the update is computed)",
        );
        int(
            &mut t,
            "status",
            true,
            "0 running, 1 updated, 2 converged (schedule kept), -1 update failed, -2 implausible measurement (see the log)",
        );
        int(
            &mut t,
            "intervals",
            false,
            "Number of intervals of this trial's schedule",
        );
        t.output(
            "trial_done",
            Variability::Discrete,
            Value::Boolean(false),
            None,
            false,
            "The trial has reached tf",
        );
        t.output(
            "converged",
            Variability::Discrete,
            Value::Boolean(false),
            None,
            true,
            "The convergence test is met",
        );
        ModelInfo {
            identifier: "BangBangLearner",
            description: "Minimum-time bang-bang controller that learns its switching intervals trial after trial (Sadegh and Driessen, eq. 12)",
            table: t,
            can_get_and_set_state: true,
            can_serialize_state: false,
            experiment: DefaultExperiment {
                start: 0.0,
                stop: guess.iter().map(|v| v.abs()).sum(),
                step: 0.01,
            },
        }
    }

    fn initialize(values: &mut Values, start_time: f64, log: &Log) -> Result<Self, String> {
        let model =
            build(read_parameters(values, vr::PARAMS)).map_err(|e| format!("model: {e}"))?;
        let kind = match values.integer(vr::LEARNER) {
            0 => Kind::Paper,
            1 => Kind::Exact,
            k => return Err(format!("learner = {k} must be 0 (paper) or 1 (exact)")),
        };
        let period = values.real(vr::SAMPLE_PERIOD);
        if !(period.is_finite() && period > 0.0) {
            return Err(format!(
                "sample_period = {period} must be positive and finite"
            ));
        }
        let settings = settings(values)?;
        let initial = signed_schedule(values)?;
        // Before anything is built: the trial's samples must fit (a tiny
        // period or a huge carried-in tf is refused here, in constant time).
        sample_count(initial.normalized().tf(), period)?;
        let trial = values.integer(vr::TRIAL);
        let estimates = values.integer(vr::ESTIMATES);
        if trial < 0 || estimates < 0 {
            return Err(format!(
                "trial = {trial} and estimates = {estimates} must be >= 0"
            ));
        }
        let theta = values.reals::<THETA>(vr::THETA);
        let (x0, xf) = (acrobot::x0(), acrobot::xf());
        let mut start = match kind {
            Kind::Paper => PaperLearner::<_, 4, 1>::new(&model, x0, xf, settings)
                .and_then(|l| l.start(&initial))
                .map_err(core_err("starting the paper learner"))?,
            Kind::Exact => {
                let learner = ExactLearner::<_, 4, 1, THETA>::new(&model, x0, xf, settings)
                    .map_err(core_err("starting the exact learner"))?;
                let mut s = learner
                    .start(&initial)
                    .map_err(core_err("starting the exact learner"))?;
                if estimates > 0 {
                    model.with_parameters(&theta).map_err(core_err("theta[]"))?;
                    s.parameters.clear();
                    for v in theta {
                        let _ = s.parameters.push(v); // 5 ≤ 16
                    }
                }
                s.estimates = estimates as usize;
                learner
                    .identified(&s)
                    .map_err(core_err("resuming the exact learner"))?;
                s
            }
        };
        start.trial = trial as usize;
        let running = start.schedule.normalized();
        let plan = Plan::<1, CAPACITY>::new(&running).map_err(core_err("schedule"))?;
        // Bounded by the check above (at most SAMPLES + 1 samples and one
        // point per interval); the exact count, once more.
        let points = timeline(&plan, period);
        let samples = points.iter().filter(|p| p.sample.is_some()).count();
        if samples > SAMPLES {
            return Err(format!(
                "tf = {} s sampled every {period} s needs {samples} samples; the learner holds {SAMPLES}",
                plan.tf
            ));
        }
        let fmu = Self {
            kind,
            model,
            settings,
            start,
            theta,
            period,
            plan,
            points,
            cursor: 0,
            measurement: Box::new(Meas::new()),
            start_time,
            ended: false,
            frozen: false,
            learned: None,
            warned_crossing: false,
            missed: 0,
        };
        let start = fmu.start.clone();
        fmu.write_state(values, &start);
        values.set_real(vr::TF, fmu.plan.tf);
        for r in [vr::TERMINAL_ERROR, vr::TERMINAL_ERROR_L1, vr::STEP] {
            values.set_real(r, f64::NAN);
        }
        values.set_integer(vr::TRIAL_INDEX, trial);
        values.set_integer(vr::INTERVALS, running.len() as i32);
        values.set_integer(vr::STATUS, status::RUNNING);
        values.set_boolean(vr::CONVERGED, false);
        fmu.write_time_outputs(values, 0.0);
        log.event(&format!(
            "trial {trial}: {} learner, {} intervals, tf = {}, {} communication points",
            if kind == Kind::Paper {
                "paper"
            } else {
                "exact"
            },
            running.len(),
            fmu.plan.tf,
            fmu.points.len()
        ));
        Ok(fmu)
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
        while let Some(p) = self.points.get(self.cursor).copied() {
            if p.t < tau - tie {
                self.missed += usize::from(p.sample.is_some());
                self.cursor += 1;
            } else if p.t <= tau + tie {
                if let Some(ts) = p.sample {
                    let x = SVector::<f64, 4>::from(values.reals::<4>(vr::INPUTS));
                    self.measurement
                        .push(ts, &x)
                        .map_err(|e| format!("recording the sample at t = {ts}: {e}"))?;
                }
                self.cursor += 1;
                break;
            } else {
                break;
            }
        }
        // What this step passes over.
        for p in self.points[self.cursor..]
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
                self.measurement.len(),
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
    use mintime_core::learn::{Plant, SimulatedPlant};

    fn sampled_times(signed: &[f64], period: f64) -> Vec<f64> {
        let plant_model = Acrobot::<f64>::new(AcrobotParams::paper_plant()).unwrap();
        let mut plant =
            SimulatedPlant::<_, 4, 1>::new(plant_model, acrobot::x0(), period, 0.0, 1).unwrap();
        let mut m = Meas::new();
        let s = Sched::from_signed(signed).unwrap();
        Plant::<4, CAPACITY, SAMPLES>::run(&mut plant, 0, &s, &mut m).unwrap();
        m.times().to_vec()
    }

    fn timeline_times(signed: &[f64], period: f64) -> Vec<f64> {
        let plan =
            Plan::<1, CAPACITY>::new(&Sched::from_signed(signed).unwrap().normalized()).unwrap();
        timeline(&plan, period)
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
            let plan = Plan::<1, CAPACITY>::new(&s).unwrap();
            let tf = s.tf();
            // Periods that divide tf, miss it by an ulp, and straddle the
            // capacity (4096 samples: tf / 4095 fits, tf / 4095.5 not).
            let mut periods = vec![0.01, 0.03, 0.125, 0.33, tf, 2.0 * tf, 1e3];
            for n in [1.0, 2.0, 100.0, 4094.0, 4094.5, 4095.0, 4095.5, 4096.0] {
                let p = tf / n;
                periods.extend([
                    p,
                    f64::from_bits(p.to_bits() - 1),
                    f64::from_bits(p.to_bits() + 1),
                ]);
            }
            for period in periods {
                let timeline = timeline(&plan, period)
                    .iter()
                    .filter(|p| p.sample.is_some())
                    .count();
                match sample_count(tf, period) {
                    Ok(n) => assert_eq!(n, timeline, "tf {tf}, period {period}"),
                    Err(e) => {
                        assert!(timeline > SAMPLES, "tf {tf}, period {period}: {e}");
                        assert!(e.contains("at most 4096"), "{e}");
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
        let model = Acrobot::<f64>::new(AcrobotParams::nominal()).unwrap();
        let (angle, rate) = plausible_bounds(&model, 7.8);
        let mut m = Meas::new();
        m.push(0.0, &SVector::zeros()).unwrap();
        m.push(1.0, &SVector::from([angle, -angle, rate, -rate]))
            .unwrap();
        assert_eq!(implausible(&model, 7.8, &m), None);
        let mut bad = m.clone();
        bad.push(2.0, &SVector::from([0.0, 0.0, 0.0, rate * 1.001]))
            .unwrap();
        let reason = implausible(&model, 7.8, &bad).unwrap();
        assert!(
            reason.contains("dtheta2") && reason.contains("t = 2 s"),
            "{reason}"
        );
        let mut nan = m.clone();
        nan.push(3.0, &SVector::from([f64::NAN, 0.0, 0.0, 0.0]))
            .unwrap();
        let reason = implausible(&model, 7.8, &nan).unwrap();
        assert!(
            reason.contains("theta1 = NaN") && reason.contains("not finite"),
            "{reason}"
        );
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
    fn timeline_has_every_switch_and_ends_at_tf() {
        let s = Sched::from_signed(&acrobot::paper_initial_guess()).unwrap();
        let plan = Plan::<1, CAPACITY>::new(&s).unwrap();
        let points = timeline(&plan, 0.01);
        assert_eq!(points.iter().filter(|p| p.switch).count(), 13);
        let last = points.last().unwrap();
        assert!(last.switch && (last.t - 7.8).abs() < 1e-12 && last.sample == Some(plan.tf));
        assert!(points.windows(2).all(|w| w[1].t > w[0].t));
    }

    #[test]
    fn table_matches_the_value_references() {
        let info = LearnerFmu::info();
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
        assert_eq!(t.variables().len() as u32, vr::CONVERGED + 1);
    }
}
