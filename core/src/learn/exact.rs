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

use heapless::Vec;
use nalgebra::SVector;

use super::identify::{identify, terminal_estimate, Identifiable};
use super::{norms, LearnSettings, Learner, LearnerState, Measurement, TrialOutcome};
use crate::integrate::Integrator;
use crate::schedule::Schedule;
use crate::solver::{prepare, solve, Problem};
use crate::trajectory::{simulate, MeasuredStates};
use crate::Error;

/// The identify-and-re-solve learner.
#[derive(Clone, Debug)]
pub struct ExactLearner<'a, M, const N: usize, const R: usize, const P: usize, const K: usize> {
    nominal: &'a M,
    x0: SVector<f64, N>,
    xf: SVector<f64, N>,
    settings: LearnSettings,
    state: LearnerState<K>,
}

impl<'a, M, const N: usize, const R: usize, const P: usize, const K: usize>
    ExactLearner<'a, M, N, R, P, K>
where
    M: Identifiable<N, R, P>,
{
    /// A learner starting from `initial` with the nominal model.
    pub fn new(
        nominal: &'a M,
        x0: SVector<f64, N>,
        xf: SVector<f64, N>,
        initial: &Schedule<K>,
        settings: LearnSettings,
    ) -> Result<Self, Error> {
        let mut parameters = Vec::new();
        for p in nominal.parameters() {
            parameters.push(p).map_err(|_| Error::Capacity {
                what: "identified parameters",
                capacity: 16,
            })?;
        }
        let state = LearnerState::start(initial, &settings, parameters)?;
        Self::resume(nominal, x0, xf, state, settings)
    }

    /// A learner continuing from a saved state.
    pub fn resume(
        nominal: &'a M,
        x0: SVector<f64, N>,
        xf: SVector<f64, N>,
        state: LearnerState<K>,
        settings: LearnSettings,
    ) -> Result<Self, Error> {
        state.check_resume::<N, R>(&settings, &x0, &xf)?;
        if state.parameters.len() != P || !(state.bias.is_empty() || state.bias.len() == N) {
            return Err(Error::InvalidSchedule {
                reason: "saved state holds the wrong number of parameters",
            });
        }
        crate::error::check_finite(&state.parameters, "identified parameters")?;
        crate::error::check_finite(&state.bias, "model bias")?;
        Ok(Self {
            nominal,
            x0,
            xf,
            settings,
            state,
        })
    }

    /// The current identified model.
    pub fn identified(&self) -> Result<M, Error> {
        let mut theta = [0.0; P];
        theta.copy_from_slice(&self.state.parameters);
        self.nominal.with_parameters(&theta)
    }
}

impl<M, const N: usize, const R: usize, const P: usize, const K: usize> Learner<N, K>
    for ExactLearner<'_, M, N, R, P, K>
where
    M: Identifiable<N, R, P>,
{
    fn next_schedule(&self) -> Schedule<K> {
        self.state.schedule.normalized()
    }

    fn record<const S: usize>(
        &mut self,
        measurement: &Measurement<N, S>,
    ) -> Result<TrialOutcome, Error> {
        let ran = self.state.schedule.normalized();
        measurement.validate(ran.tf())?;
        let terminal = measurement.terminal();
        let (e_max, e_l1) = norms(&(terminal - self.xf));
        // 1. Identify, warm-started at the current estimate; running mean.
        let current = self.identified()?;
        let (estimate, _) =
            identify::<M, N, R, P, K, S>(&current, &ran, measurement, &self.settings.identify)?;
        crate::error::check_finite(&estimate, "identified parameters")?;
        let weight = 1.0 / (self.state.estimates + 1) as f64;
        let mut mean = [0.0; P];
        for (p, m) in mean.iter_mut().enumerate() {
            *m = self.state.parameters[p] + weight * (estimate[p] - self.state.parameters[p]);
        }
        let model = self.nominal.with_parameters(&mean)?;
        // 2. The bias of the identified model at the schedule that ran.
        let mut integrator = Integrator::new(
            self.settings.solver.tolerances,
            self.settings.solver.sensitivity,
        )?;
        let predicted = simulate::<M, N, R, K>(&model, &self.x0, &ran, &mut integrator)?;
        // The terminal state is estimated from the last samples, each carried
        // to tf by the identified model: the noise of one sample is averaged
        // down without lagging behind the schedule.
        let estimate_tf = terminal_estimate::<M, N, R, K, S>(
            &model,
            &ran,
            measurement,
            self.settings.identify.terminal_samples,
        )?;
        let bias = estimate_tf - predicted;
        // 3. Re-solve with the shifted target.
        let problem = Problem {
            model: &model,
            x0: self.x0,
            xf: self.xf - bias,
        };
        let solution = solve::<M, N, R, K>(&problem, &self.state.schedule, &self.settings.solver)?;
        let next = prepare(&solution.schedule, &self.settings.solver)?;
        let step = largest_change(&ran, &solution.schedule);
        let converged = e_max <= self.settings.terminal_tol && step <= self.settings.step_tol;
        let outcome = TrialOutcome {
            trial: self.state.trial,
            tf: ran.tf(),
            intervals: ran.len(),
            terminal_error: e_max,
            terminal_error_l1: e_l1,
            step,
            updated: !converged,
            converged,
        };
        // Commit only now: every fallible step above leaves the state as it was.
        self.state.parameters.clear();
        for p in mean {
            let _ = self.state.parameters.push(p); // P ≤ 16, checked at construction
        }
        self.state.bias.clear();
        for r in 0..N {
            self.state.bias.push(bias[r]).map_err(|_| Error::Capacity {
                what: "model bias",
                capacity: 16,
            })?;
        }
        self.state.estimates += 1;
        if !converged {
            self.state.schedule = next;
        }
        self.state.converged = converged;
        self.state.trial += 1;
        Ok(outcome)
    }

    fn state(&self) -> &LearnerState<K> {
        &self.state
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
