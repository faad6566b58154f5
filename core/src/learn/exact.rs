//! The learner that reaches the plant's true optimum from trials alone.
//!
//! Why this design. The paper's update (12) converges to a schedule that is
//! feasible on the plant, but the null-space step uses the *model's*
//! Jacobian, so its fixed point satisfies the optimality condition of the
//! wrong problem (0.55 % slow in the paper's experiment). Secant
//! (Broyden) corrections of the Jacobian fix feasibility quickly but do not
//! make the Jacobian converge to the plant's in the null-space directions
//! that decide optimality, and perturbation trials cost one trial per
//! interval per update. The model's *structure* is right, only its
//! parameters are wrong; every trial's measured trajectory holds hundreds
//! of samples of the plant's dynamics, far more than the few parameters
//! need. So each trial:
//!
//! 1. identifies the parameters from the measured trajectory
//!    ([`super::identify`]), and keeps the running mean of the estimates
//!    (which averages measurement noise down over trials);
//! 2. measures the remaining model bias at the schedule that ran,
//!    `b = x̂_m(tf) − x_θ(tf)`, with the measured terminal state estimated
//!    from the last samples of the trial (each carried to `tf` by the
//!    identified model, then averaged: the noise of a single sample shrinks
//!    by the square root of their number, and without noise it is exact);
//! 3. re-solves the minimum-time problem on the identified model with the
//!    target shifted by the bias, `x_θ(tf) = xf − b`, warm-started from the
//!    schedule that ran (the Newton strategy, a few iterations).
//!
//! At a fixed point the plant lands on `xf` (step 2 and 3 together), and
//! with the identified model equal to the plant (the structure is right)
//! the schedule is the plant's own optimum; the bias shift makes the
//! feasibility robust to whatever the identification misses.
//!
//! Where the plant has dynamics the family lacks (friction, a lag), the
//! identification's residuals stay far above the noise: the structure test
//! of [`super::fit`] reports `structural-mismatch`, the shift becomes a
//! Newton step on the measured terminal error through the model's Jacobian
//! along the measured trajectory, and a check that passes certifies the
//! identified model's optimum only (optimality `unknown`). Every update is
//! bounded: a re-solve past [`RUNAWAY`] times the nominal model's optimum
//! (or the first schedule's `tf`, if longer), below that optimum over
//! [`RUNAWAY`], or one that fails, is
//! re-solved with the shift's step halved, and past it still held.

use heapless::Vec;
use nalgebra::SVector;

use super::fit::{corrected_shift, fit_test, newton_step, ModelFit};
use super::identify::{identify, terminal_estimate, Estimate, Identifiable};
use super::noise::{noise_level, terminal_test};
use super::{norms, LearnSettings, Learner, LearnerState, Measurement, Optimality, TrialOutcome};
use crate::integrate::Integrator;
use crate::limits::{MAX_PARAMETERS, MAX_STATES};
use crate::pmp::{check, solve_verified, PmpSettings};
use crate::schedule::Schedule;
use crate::solver::{prepare, solve, Problem, Status};
use crate::trajectory::{evaluate, simulate, Evaluation, MeasuredStates, Plan};
use crate::Error;

/// How much faster (relative) a verified solve from the run's first
/// schedule must be for a converged schedule to be taken for a slower
/// extremal: well above the jitter of `tf` under noise (≈ 0.2 %).
const FASTER: f64 = 0.01;

/// The run-away bound: no update may make `tf` more than this many times
/// the nominal model's optimum or the run's first schedule's, whichever is
/// longer, nor shorter than the model's optimum over it (a collapse).
pub const RUNAWAY: f64 = 2.0;
/// Under a structural mismatch, the estimate replaces the identified
/// parameters while the terminal error is above this (relative to the
/// target's size), and moves them in proportion to the error below.
const ADAPT: f64 = 0.1;
/// Halvings of the shift's step before an update past [`RUNAWAY`] is held.
const HALVINGS: usize = 4;

/// The identify-and-re-solve learner: its configuration only (see
/// [`Learner`]); the identified parameters, the bias and the working
/// schedule are in the [`LearnerState`].
#[derive(Clone, Debug)]
pub struct ExactLearner<'a, M, const N: usize, const R: usize, const P: usize> {
    nominal: &'a M,
    x0: SVector<f64, N>,
    xf: SVector<f64, N>,
    settings: LearnSettings,
}

impl<'a, M, const N: usize, const R: usize, const P: usize> ExactLearner<'a, M, N, R, P>
where
    M: Identifiable<N, R, P>,
{
    /// The learner of `nominal` (the model family, and the first estimate
    /// of its parameters) from `x0` to `xf` (settings checked).
    pub fn new(
        nominal: &'a M,
        x0: SVector<f64, N>,
        xf: SVector<f64, N>,
        settings: LearnSettings,
    ) -> Result<Self, Error> {
        settings.validate()?;
        crate::error::check_task(x0.as_slice(), xf.as_slice())?;
        if P > MAX_PARAMETERS {
            return Err(Error::Capacity {
                what: "identified parameters",
                capacity: MAX_PARAMETERS,
            });
        }
        Ok(Self {
            nominal,
            x0,
            xf,
            settings,
        })
    }

    /// The model identified in `state`.
    pub fn identified<const K: usize>(&self, state: &LearnerState<K>) -> Result<M, Error> {
        if state.parameters.len() != P {
            return Err(Error::InvalidSchedule {
                reason: "saved state holds the wrong number of parameters",
            });
        }
        let mut theta = [0.0; P];
        theta.copy_from_slice(&state.parameters);
        self.nominal.with_parameters(&theta)
    }

    fn check<const K: usize>(&self, state: &LearnerState<K>) -> Result<(), Error> {
        state.check::<N, R>(&self.settings, &self.x0, &self.xf)?;
        if state.parameters.len() != P || !(state.bias.is_empty() || state.bias.len() == N) {
            return Err(Error::InvalidSchedule {
                reason: "saved state holds the wrong number of parameters",
            });
        }
        crate::error::check_finite(&state.parameters, "identified parameters")?;
        crate::error::check_finite(&state.bias, "model bias")
    }

    /// What the converged schedule is: stationary when the Pontryagin
    /// check of the identified model with the shifted target passes (a
    /// verified extremal, whatever its number of intervals: the check
    /// itself tells optimality, where the paper learner has only its null
    /// space); otherwise collapsed when it has no more intervals than
    /// terminal constraints, unknown when it has more.
    fn optimality<const K: usize>(
        &self,
        problem: &Problem<'_, M, N>,
        schedule: &Schedule<K>,
    ) -> Result<Optimality, Error> {
        let verified = match check::<M, N, R, K>(
            problem,
            schedule,
            &self.settings.solver,
            &PmpSettings::default(),
            &mut |_| {},
        ) {
            Ok(report) => report.verified,
            // The user's model failed in the check: reported, not taken
            // for a check that did not pass.
            Err(e) if e.is_model_failure() => return Err(e),
            Err(_) => false,
        };
        Ok(if verified {
            Optimality::Stationary
        } else {
            self.unchecked(schedule)
        })
    }

    /// A verified solve of `problem` from the run's first schedule, when
    /// it is faster than `tf` by more than [`FASTER`] (prepared for the
    /// next trial).
    fn faster_from_the_start<const K: usize>(
        &self,
        problem: &Problem<'_, M, N>,
        state: &LearnerState<K>,
        tf: f64,
    ) -> Result<Option<Schedule<K>>, Error> {
        let Some(initial) = &state.initial else {
            return Ok(None);
        };
        let cold = match solve_verified::<M, N, R, K>(
            problem,
            initial,
            &self.settings.solver,
            &PmpSettings::default(),
            &mut |_| {},
        ) {
            Ok(cold) => cold,
            Err(e) if e.is_model_failure() => return Err(e),
            // No reference: nothing says the schedule is not the minimum.
            Err(_) => return Ok(None),
        };
        let cold_tf = cold.solution.schedule.tf();
        if cold.report.verified && cold_tf < tf * (1.0 - FASTER) {
            Ok(Some(prepare(
                &cold.solution.schedule,
                &self.settings.solver,
            )?))
        } else {
            Ok(None)
        }
    }

    /// The minimum-time solve of `model` to `xf − shift`, warm-started at
    /// `warm`.
    fn resolve<const K: usize>(
        &self,
        model: &M,
        shift: &SVector<f64, N>,
        warm: &Schedule<K>,
    ) -> Result<crate::solver::Solution<N, K>, Error> {
        let problem = Problem {
            model,
            x0: self.x0,
            xf: self.xf - shift,
        };
        let solution = solve::<M, N, R, K>(&problem, warm, &self.settings.solver)?;
        if solution.status == Status::Converged {
            return Ok(solution);
        }
        // A warm start can stall (a faster axis that needs a third arc to
        // be slowed, say): the verified search restarts from (6).
        Ok(solve_verified::<M, N, R, K>(
            &problem,
            warm,
            &self.settings.solver,
            &PmpSettings::default(),
            &mut |_| {},
        )?
        .solution)
    }

    /// What a converged schedule whose check did not pass is: collapsed
    /// when it has no more intervals than terminal constraints, unknown
    /// otherwise. (A schedule off target is always unknown: optimality is
    /// a verdict on a schedule that lands.)
    fn unchecked<const K: usize>(&self, schedule: &Schedule<K>) -> Optimality {
        if schedule.normalized().len() < N + R {
            Optimality::Collapsed
        } else {
            Optimality::Unknown
        }
    }
}

impl<M, const N: usize, const R: usize, const P: usize, const K: usize> Learner<N, K>
    for ExactLearner<'_, M, N, R, P>
where
    M: Identifiable<N, R, P>,
{
    fn start(&self, initial: &Schedule<K>) -> Result<LearnerState<K>, Error> {
        let mut parameters = Vec::new();
        for p in self.nominal.parameters() {
            parameters.push(p).map_err(|_| Error::Capacity {
                what: "identified parameters",
                capacity: MAX_PARAMETERS,
            })?;
        }
        let mut state = LearnerState::start(initial, &self.settings, parameters)?;
        // The run-away bound's reference: the nominal model's optimum.
        let problem = Problem {
            model: self.nominal,
            x0: self.x0,
            xf: self.xf,
        };
        state.reference_tf = match solve_verified::<M, N, R, K>(
            &problem,
            &state.schedule,
            &self.settings.solver,
            &PmpSettings::default(),
            &mut |_| {},
        ) {
            Ok(v) => Some(v.solution.schedule.tf()),
            Err(e) if e.is_model_failure() => return Err(e),
            // Without it the first schedule is the reference.
            Err(_) => None,
        };
        Ok(state)
    }

    fn next_schedule(&self, state: &LearnerState<K>) -> Schedule<K> {
        state.schedule.normalized()
    }

    fn record<const S: usize>(
        &self,
        state: &mut LearnerState<K>,
        measurement: &Measurement<N, S>,
    ) -> Result<TrialOutcome, Error> {
        self.check(state)?;
        let ran = state.schedule.normalized();
        measurement.validate(ran.tf())?;
        let terminal = measurement.terminal();
        let (e_max, e_l1) = norms(&(terminal - self.xf));
        let sigma = noise_level::<N, R, K, S>(&Plan::new(&ran)?, measurement);
        measurement.check_trial(&self.x0, sigma.as_ref())?;
        let noise = sigma.map(|sigma| terminal_test(&(terminal - self.xf), &sigma));
        // 1. Identify, warm-started at the current estimate; running mean.
        let current = self.identified(state)?;
        let Estimate {
            theta: estimate,
            cost,
            windows,
        } = identify::<M, N, R, P, K, S>(&current, &ran, measurement, &self.settings.identify)?;
        let scale = measurement
            .states()
            .iter()
            .fold(0.0f64, |m, x| m.max(x.amax()));
        let fit = fit_test(cost, windows, sigma.as_ref(), scale);
        crate::error::check_finite(&estimate, "identified parameters")?;
        // Where the model's structure does not fit, each trial's estimate is
        // the best local fit along its own trajectory: estimates from
        // far-off early schedules would linger in a mean for many trials,
        // so the estimate replaces the parameters while the error is large.
        // Near the target the parameters settle (they move in proportion to
        // the error): estimate and re-solve feed each other, and on a plant
        // they cannot describe they can cycle (period 2 or 3 on the acrobot
        // with friction 0.04) instead of letting the landing converge.
        let weight = match fit.fit {
            ModelFit::Consistent => 1.0 / (state.estimates + 1) as f64,
            ModelFit::StructuralMismatch => (e_max / (ADAPT * self.xf.amax().max(1.0))).min(1.0),
        };
        let mut mean = [0.0; P];
        for (p, m) in mean.iter_mut().enumerate() {
            *m = state.parameters[p] + weight * (estimate[p] - state.parameters[p]);
        }
        let model = self.nominal.with_parameters(&mean)?;
        // 2. The bias of the identified model at the schedule that ran.
        let mut integrator = Integrator::new(
            self.settings.solver.tolerances,
            self.settings.solver.sensitivity,
        )?;
        let predicted = simulate::<M, N, R, K>(&model, &self.x0, &ran, &mut integrator)?;
        // The shift that gives the schedule that ran on this model (`c̃`).
        let unmoved = self.xf - predicted;
        // With measurement noise the terminal state is estimated from the
        // last samples, each carried to tf by the identified model: the
        // noise of one sample is averaged down without lagging behind the
        // schedule. Without noise the last sample is exact, and carrying
        // the others by a model still slightly off would bias the fixed
        // point (by 2e-7 on the pendubot's unstable upright).
        let estimate_tf = match noise {
            None => terminal,
            Some(_) => terminal_estimate::<M, N, R, K, S>(
                &model,
                &ran,
                measurement,
                self.settings.identify.terminal_samples,
            )?,
        };
        let bias = estimate_tf - predicted;
        // 3. The target shift: the bias where the model fits (Newton's step
        // with ∂e/∂c = −I), the quasi-Newton landing where it does not.
        let (shift, correction) = match fit.fit {
            ModelFit::Consistent => (bias, None),
            ModelFit::StructuralMismatch => {
                let error = estimate_tf - self.xf;
                let mut along_measured = Evaluation::new();
                let mut along_model = Evaluation::new();
                for (out, measured) in [
                    (
                        &mut along_measured,
                        Some(measurement as &dyn MeasuredStates<N>),
                    ),
                    (&mut along_model, None),
                ] {
                    evaluate::<M, N, R, K>(
                        &model,
                        &self.x0,
                        &self.xf,
                        &ran,
                        &mut integrator,
                        measured,
                        out,
                    )?;
                }
                let step = newton_step(&along_measured, &along_model, &error);
                let (shift, correction) = corrected_shift(
                    state.correction.as_ref(),
                    &unmoved,
                    &step,
                    &error,
                    sigma.map_or(0.0, |s| s.max()),
                )?;
                (shift, Some(correction))
            }
        };
        // 4. Re-solve with the shifted target. A schedule past the run-away
        // bound is re-solved with the shift's step halved, and past it still
        // the update is held: the schedule that ran runs again.
        let reference = state.reference_tf.unwrap_or(0.0);
        let bounds = (
            reference / RUNAWAY,
            RUNAWAY * reference.max(state.initial.as_ref().map_or(ran.tf(), Schedule::tf)),
        );
        let mut shift = shift;
        let mut halvings = 0;
        let solution = loop {
            let within = match self.resolve(&model, &shift, &state.schedule) {
                Ok(s) if (bounds.0..=bounds.1).contains(&s.schedule.tf()) => Some(s),
                Ok(_) => None,
                Err(e) if e.is_model_failure() => return Err(e),
                // A shifted target that the solve cannot reach (or reaches
                // by a schedule of no time at all) is a step too long too.
                Err(_) => None,
            };
            if within.is_some() || halvings == HALVINGS {
                break within;
            }
            shift = unmoved + (shift - unmoved) * 0.5;
            halvings += 1;
        };
        let held = solution.is_none();
        let solution_schedule = match solution {
            Some(s) => s.schedule,
            None => {
                shift = unmoved;
                state.schedule.clone()
            }
        };
        let problem = Problem {
            model: &model,
            x0: self.x0,
            xf: self.xf - shift,
        };
        let mut next = if held {
            state.schedule.clone()
        } else {
            prepare(&solution_schedule, &self.settings.solver)?
        };
        let step = largest_change(&ran, &solution_schedule);
        let (mut record, terminal_is_noise) = state.noise.after(noise.as_ref(), ran.tf());
        // On target within the terminal tolerance and no longer moving:
        // the schedule that ran is the re-solve's within the step
        // tolerance, and is checked. Under noise neither the step nor the
        // terminal error settles (the bias is re-measured through the
        // noise each trial): there converged is the χ² test passed on
        // consecutive trials (on target within the noise) and the
        // re-solve a verified extremal of the identified model (its
        // optimum, not a stray schedule the noise led to). A final time
        // that no longer drifts is not enough: under heavy noise the
        // identification can settle for a while on a model whose optimum
        // misses the target by far (issue 27, item 1).
        let (mut converged, mut optimality) = if held {
            (false, Optimality::Unknown)
        } else if e_max <= self.settings.terminal_tol && step <= self.settings.step_tol {
            (true, self.optimality(&problem, &ran)?)
        } else if terminal_is_noise {
            let optimality = self.optimality(&problem, &solution_schedule)?;
            (optimality != Optimality::Unknown, optimality)
        } else {
            (false, Optimality::Unknown)
        };
        // A converged schedule must be the identified model's minimum: the
        // bias makes the learner land, not choose among extremals, and a
        // warm start keeps whichever the first trials led to (under noise
        // the pendubot settled 74 % slower than its optimum). A verified
        // solve from the run's first schedule that is faster goes on
        // learning from there.
        if converged {
            if let Some(faster) = self.faster_from_the_start(&problem, state, ran.tf())? {
                converged = false;
                optimality = Optimality::Unknown;
                next = faster;
                record.passed_in_a_row = 0;
            }
        }
        // A check on a model that does not explain the plant certifies the
        // model's optimum, not the plant's.
        if fit.fit == ModelFit::StructuralMismatch && optimality == Optimality::Stationary {
            optimality = Optimality::Unknown;
        }
        let outcome = TrialOutcome {
            trial: state.trial,
            tf: ran.tf(),
            intervals: ran.len(),
            terminal_error: e_max,
            terminal_error_l1: e_l1,
            step,
            updated: !converged && !held,
            converged,
            optimality,
            noise_test: noise,
            fit_test: Some(fit),
            held,
        };
        // Commit only now: every fallible step above leaves the state as it was.
        state.parameters.clear();
        for p in mean {
            let _ = state.parameters.push(p); // P ≤ MAX_PARAMETERS, checked at construction
        }
        state.bias.clear();
        for r in 0..N {
            state.bias.push(shift[r]).map_err(|_| Error::Capacity {
                what: "model bias",
                capacity: MAX_STATES,
            })?;
        }
        state.estimates += 1;
        if !converged {
            state.schedule = next;
        }
        state.converged = converged;
        state.optimality = optimality;
        state.noise = record;
        state.correction = correction;
        state.trial += 1;
        Ok(outcome)
    }
}

/// The largest change of an interval between two schedules; when the
/// patterns differ (an interval appeared or vanished), the longest interval
/// of either, since that whole interval changed.
fn largest_change<const K: usize>(a: &Schedule<K>, b: &Schedule<K>) -> f64 {
    let (a, b) = (a.normalized(), b.normalized());
    let same_pattern = a.len() == b.len()
        && a.arcs()
            .iter()
            .zip(b.arcs())
            .all(|(x, y)| x.level == y.level && x.input == y.input);
    if same_pattern {
        a.arcs()
            .iter()
            .zip(b.arcs())
            .map(|(x, y)| (x.duration - y.duration).abs())
            .fold(0.0, f64::max)
    } else {
        a.arcs()
            .iter()
            .chain(b.arcs())
            .map(|x| x.duration)
            .fold(0.0, f64::max)
    }
}
