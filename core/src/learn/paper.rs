//! The paper's learner, eq. (12): see [`super`].

use heapless::Vec;
use nalgebra::SVector;

use super::{
    norms, JacobianSource, LearnSettings, Learner, LearnerState, Measurement, TrialOutcome,
};
use crate::integrate::Integrator;
use crate::schedule::Schedule;
use crate::solver::{fixed_gain_update, linearize};
use crate::trajectory::{evaluate, Evaluation, MeasuredStates};
use crate::{ControlAffine, Error};

/// The paper's learner.
#[derive(Clone, Debug)]
pub struct PaperLearner<'a, M, const N: usize, const R: usize, const K: usize> {
    model: &'a M,
    x0: SVector<f64, N>,
    xf: SVector<f64, N>,
    settings: LearnSettings,
    state: LearnerState<K>,
    integrator: Integrator,
    eval: Evaluation<N, K>,
    /// Perturbation round: the base terminal state, then one column per
    /// interval measured so far.
    round: Option<(SVector<f64, N>, Vec<SVector<f64, N>, K>)>,
}

impl<'a, M, const N: usize, const R: usize, const K: usize> PaperLearner<'a, M, N, R, K>
where
    M: ControlAffine<f64, N, R>,
{
    /// A learner starting from `initial`.
    pub fn new(
        model: &'a M,
        x0: SVector<f64, N>,
        xf: SVector<f64, N>,
        initial: &Schedule<K>,
        settings: LearnSettings,
    ) -> Result<Self, Error> {
        let state = LearnerState::start(initial, &settings, Vec::new())?;
        Self::resume(model, x0, xf, state, settings)
    }

    /// A learner continuing from a saved state.
    pub fn resume(
        model: &'a M,
        x0: SVector<f64, N>,
        xf: SVector<f64, N>,
        state: LearnerState<K>,
        settings: LearnSettings,
    ) -> Result<Self, Error> {
        state.check_resume::<N, R>(&settings, &x0, &xf)?;
        Ok(Self {
            model,
            x0,
            xf,
            settings,
            state,
            integrator: Integrator::new(settings.solver.tolerances, settings.solver.sensitivity)?,
            eval: Evaluation::new(),
            round: None,
        })
    }

    /// The working schedule with interval `index` lengthened by `step`.
    fn perturbed(&self, index: usize, step: f64) -> Schedule<K> {
        let mut s = self.state.schedule.clone();
        s.arcs_mut()[index].duration += step;
        s
    }

    fn update(
        &mut self,
        terminal: SVector<f64, N>,
        outcome: &mut TrialOutcome,
    ) -> Result<(), Error> {
        let (k_r, k_n) = self.settings.gains;
        let lin = linearize(
            &self.eval,
            &self.state.schedule,
            Some((k_r, k_n)),
            &self.settings.solver,
        );
        let pg = (0..lin.len())
            .map(|c| lin.projected_gradient[c].abs())
            .fold(0.0, f64::max);
        outcome.step = pg;
        let e = (terminal - self.xf).amax();
        if e <= self.settings.terminal_tol && pg <= self.settings.step_tol {
            self.state.converged = true;
            outcome.converged = true;
            return Ok(());
        }
        self.state.schedule =
            fixed_gain_update(&self.state.schedule, &lin, k_r, k_n, &self.settings.solver)?;
        self.state.converged = false;
        outcome.updated = true;
        Ok(())
    }
}

impl<M, const N: usize, const R: usize, const K: usize> Learner<N, K>
    for PaperLearner<'_, M, N, R, K>
where
    M: ControlAffine<f64, N, R>,
{
    fn next_schedule(&self) -> Schedule<K> {
        match (&self.round, self.settings.jacobian) {
            (Some((_, cols)), JacobianSource::Perturbation { step }) => {
                self.perturbed(cols.len(), step).normalized()
            }
            _ => self.state.schedule.normalized(),
        }
    }

    fn record<const S: usize>(
        &mut self,
        measurement: &Measurement<N, S>,
    ) -> Result<TrialOutcome, Error> {
        let ran = self.next_schedule();
        measurement.validate(ran.tf())?;
        let terminal = measurement.terminal();
        let (e_max, e_l1) = norms(&(terminal - self.xf));
        let mut outcome = TrialOutcome {
            trial: self.state.trial,
            tf: ran.tf(),
            intervals: ran.len(),
            terminal_error: e_max,
            terminal_error_l1: e_l1,
            step: 0.0,
            updated: false,
            converged: false,
        };
        match self.settings.jacobian {
            JacobianSource::Model => {
                evaluate::<M, N, R, K>(
                    self.model,
                    &self.x0,
                    &self.xf,
                    &self.state.schedule,
                    &mut self.integrator,
                    Some(measurement),
                    &mut self.eval,
                )?;
                self.update(terminal, &mut outcome)?;
            }
            JacobianSource::Perturbation { step } => match self.round.take() {
                None => {
                    // The base trial of a round.
                    self.round = Some((terminal, Vec::new()));
                }
                Some((base, mut cols)) => {
                    // `cols` has fewer than `len ≤ K` entries here.
                    let _ = cols.push((terminal - base) / step);
                    if cols.len() < self.state.schedule.len() {
                        self.round = Some((base, cols));
                    } else {
                        self.eval = Evaluation::new();
                        let n = self.state.schedule.len();
                        self.eval.rows = N + R - 1;
                        self.eval.cols = n;
                        self.eval.terminal = base;
                        self.eval.tf = self.state.schedule.tf();
                        for r in 0..N {
                            self.eval.residual[r] = base[r] - self.xf[r];
                        }
                        for j in 1..R {
                            self.eval.residual[N + j - 1] =
                                self.state.schedule.tf_of(j) - self.state.schedule.tf_of(0);
                        }
                        for (i, arc) in self.state.schedule.arcs().iter().enumerate() {
                            for r in 0..N {
                                self.eval.jacobian[(r, i)] = cols[i][r];
                            }
                            for j in 1..R {
                                self.eval.jacobian[(N + j - 1, i)] = if arc.input == j {
                                    1.0
                                } else if arc.input == 0 {
                                    -1.0
                                } else {
                                    0.0
                                };
                            }
                        }
                        self.update(base, &mut outcome)?;
                    }
                }
            },
        }
        self.state.trial += 1;
        Ok(outcome)
    }

    fn state(&self) -> &LearnerState<K> {
        &self.state
    }
}
