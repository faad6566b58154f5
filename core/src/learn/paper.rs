//! The paper's learner, eq. (12): see [`super`].

use heapless::Vec;
use nalgebra::SVector;

use super::noise::{noise_level, terminal_test, NoiseTest};
use super::{
    norms, JacobianSource, LearnSettings, Learner, LearnerState, Measurement, Optimality,
    PerturbationRound, TrialOutcome,
};
use crate::integrate::Integrator;
use crate::limits::MAX_STATES;
use crate::schedule::Schedule;
use crate::solver::{fixed_gain_update, linearize};
use crate::trajectory::{evaluate, Evaluation, MeasuredStates, Plan};
use crate::{ControlAffine, Error};

/// The paper's learner: its configuration only (see [`Learner`]).
#[derive(Clone, Debug)]
pub struct PaperLearner<'a, M, const N: usize, const R: usize> {
    model: &'a M,
    x0: SVector<f64, N>,
    xf: SVector<f64, N>,
    settings: LearnSettings,
}

impl<'a, M, const N: usize, const R: usize> PaperLearner<'a, M, N, R>
where
    M: ControlAffine<f64, N, R>,
{
    /// The learner of `model` from `x0` to `xf` (settings checked).
    pub fn new(
        model: &'a M,
        x0: SVector<f64, N>,
        xf: SVector<f64, N>,
        settings: LearnSettings,
    ) -> Result<Self, Error> {
        settings.validate()?;
        crate::error::check_task(x0.as_slice(), xf.as_slice())?;
        Ok(Self {
            model,
            x0,
            xf,
            settings,
        })
    }

    /// The update from the evaluation `eval` of the working schedule (the
    /// measured terminal state in it), into `state` and `outcome`.
    fn update<const K: usize>(
        &self,
        eval: &Evaluation<N, K>,
        state: &mut LearnerState<K>,
        noise: Option<&NoiseTest>,
        outcome: &mut TrialOutcome,
    ) -> Result<(), Error> {
        let (k_r, k_n) = self.settings.gains;
        // The paper's add rule is part of every step: the trailing
        // zero-length interval is free whenever the step lengthens it, and
        // held only while the step would push it below zero. So an empty
        // null space here is what the add rule leaves: collapsed. (Freeing
        // a held interval on its bound multiplier instead, as the Newton
        // strategy does, uses the model's multipliers, which the mismatch
        // makes wrong: on the two-link arm that release drove the learner
        // from 3e-7 off the target to 0.3 off, for good.)
        let lin = linearize(
            eval,
            &state.schedule,
            Some((k_r, k_n)),
            &self.settings.solver,
        );
        let collapsed = lin.len() <= lin.rows;
        let pg = (0..lin.len())
            .map(|c| lin.projected_gradient[c].abs())
            .fold(0.0, f64::max);
        outcome.step = pg;
        let terminal = eval.terminal;
        let e = (terminal - self.xf).amax();
        let (record, noise_stop) = state.noise.after(noise, state.schedule.tf());
        // Under noise the null-space term is measured along a noisy
        // trajectory too: small once `tf` no longer drifts beyond it.
        let step_small = pg <= self.settings.step_tol
            || (noise.is_some() && record.drift_is_noise(self.settings.step_tol));
        let on_target = e <= self.settings.terminal_tol || noise_stop;
        // A verdict on a schedule that lands: off target it is unknown,
        // whatever the null space (issue 27: "collapsed" was reported at
        // a terminal error of 1.3).
        outcome.optimality = match (on_target, collapsed, step_small) {
            (true, true, _) => Optimality::Collapsed,
            (true, false, true) => Optimality::Stationary,
            _ => Optimality::Unknown,
        };
        let next = if on_target && (step_small || collapsed) {
            None
        } else {
            Some(fixed_gain_update(
                &state.schedule,
                &lin,
                k_r,
                k_n,
                &self.settings.solver,
            )?)
        };
        // Commit: nothing above changed the state.
        state.noise = record;
        state.optimality = outcome.optimality;
        match next {
            None => {
                state.converged = true;
                outcome.converged = true;
            }
            Some(schedule) => {
                state.schedule = schedule;
                state.converged = false;
                outcome.updated = true;
            }
        }
        Ok(())
    }

    /// The working schedule with interval `index` lengthened by `step`.
    fn perturbed<const K: usize>(state: &LearnerState<K>, index: usize, step: f64) -> Schedule<K> {
        let mut s = state.schedule.clone();
        s.arcs_mut()[index].duration += step;
        s
    }

    /// The evaluation of a finished perturbation round: the measured base
    /// terminal state and the differenced columns in place of (9)–(10).
    fn round_evaluation<const K: usize>(
        &self,
        state: &LearnerState<K>,
        base: &SVector<f64, N>,
        columns: &[SVector<f64, N>],
    ) -> Evaluation<N, K> {
        let mut eval = Evaluation::new();
        eval.rows = N + R - 1;
        eval.cols = state.schedule.len();
        eval.terminal = *base;
        eval.tf = state.schedule.tf();
        for r in 0..N {
            eval.residual[r] = base[r] - self.xf[r];
        }
        for j in 1..R {
            eval.residual[N + j - 1] = state.schedule.tf_of(j) - state.schedule.tf_of(0);
        }
        for (i, (arc, column)) in state.schedule.arcs().iter().zip(columns).enumerate() {
            for r in 0..N {
                eval.jacobian[(r, i)] = column[r];
            }
            for j in 1..R {
                eval.jacobian[(N + j - 1, i)] = if arc.input == j {
                    1.0
                } else if arc.input == 0 {
                    -1.0
                } else {
                    0.0
                };
            }
        }
        eval
    }
}

impl<M, const N: usize, const R: usize, const K: usize> Learner<N, K> for PaperLearner<'_, M, N, R>
where
    M: ControlAffine<f64, N, R>,
{
    fn start(&self, initial: &Schedule<K>) -> Result<LearnerState<K>, Error> {
        LearnerState::start(initial, &self.settings, Vec::new())
    }

    fn next_schedule(&self, state: &LearnerState<K>) -> Schedule<K> {
        match (&state.round, self.settings.jacobian) {
            (Some(round), JacobianSource::Perturbation { step })
                if round.columns.len() < state.schedule.len() =>
            {
                Self::perturbed(state, round.columns.len(), step).normalized()
            }
            _ => state.schedule.normalized(),
        }
    }

    fn record<const S: usize>(
        &self,
        state: &mut LearnerState<K>,
        measurement: &Measurement<N, S>,
    ) -> Result<TrialOutcome, Error> {
        state.check::<N, R>(&self.settings, &self.x0, &self.xf)?;
        let ran = self.next_schedule(state);
        measurement.validate(ran.tf())?;
        let terminal = measurement.terminal();
        let (e_max, e_l1) = norms(&(terminal - self.xf));
        let sigma = noise_level::<N, R, K, S>(&Plan::new(&ran)?, measurement);
        measurement.check_trial(&self.x0, sigma.as_ref())?;
        let noise = sigma.map(|sigma| terminal_test(&(terminal - self.xf), &sigma));
        let mut outcome = TrialOutcome {
            trial: state.trial,
            tf: ran.tf(),
            intervals: ran.len(),
            terminal_error: e_max,
            terminal_error_l1: e_l1,
            step: 0.0,
            updated: false,
            converged: false,
            optimality: Optimality::Unknown,
            noise_test: noise,
            fit_test: None,
            held: false,
        };
        let mut next = state.clone();
        match self.settings.jacobian {
            JacobianSource::Model => {
                let mut integrator = Integrator::new(
                    self.settings.solver.tolerances,
                    self.settings.solver.sensitivity,
                )?;
                let mut eval = Evaluation::new();
                evaluate::<M, N, R, K>(
                    self.model,
                    &self.x0,
                    &self.xf,
                    &next.schedule,
                    &mut integrator,
                    Some(measurement),
                    &mut eval,
                )?;
                self.update(&eval, &mut next, noise.as_ref(), &mut outcome)?;
            }
            JacobianSource::Perturbation { step } => {
                let to_vec = |v: &SVector<f64, N>| {
                    let mut out: Vec<f64, MAX_STATES> = Vec::new();
                    for x in v.iter() {
                        out.push(*x).map_err(|_| Error::Capacity {
                            what: "perturbation round states",
                            capacity: MAX_STATES,
                        })?;
                    }
                    Ok::<_, Error>(out)
                };
                match next.round.take() {
                    None => {
                        // The base trial of a round.
                        next.round = Some(PerturbationRound {
                            base: to_vec(&terminal)?,
                            columns: Vec::new(),
                        });
                    }
                    Some(mut round) => {
                        let base = SVector::<f64, N>::from_column_slice(&round.base);
                        round
                            .columns
                            .push(to_vec(&((terminal - base) / step))?)
                            .map_err(|_| Error::Capacity {
                                what: "perturbation round columns",
                                capacity: crate::limits::CAPACITY,
                            })?;
                        if round.columns.len() < next.schedule.len() {
                            next.round = Some(round);
                        } else {
                            let mut columns: Vec<SVector<f64, N>, K> = Vec::new();
                            for c in &round.columns {
                                let _ = columns.push(SVector::from_column_slice(c));
                                // one per interval ≤ K
                            }
                            let eval = self.round_evaluation(&next, &base, &columns);
                            self.update(&eval, &mut next, noise.as_ref(), &mut outcome)?;
                        }
                    }
                }
            }
        }
        next.trial += 1;
        *state = next;
        Ok(outcome)
    }
}
