//! The model registry: the catalogue of built-in models and its type
//! erasure ([`AnyModel`]). What a model implements is in
//! [`crate::family`]; the limits are in [`crate::limits`].
//!
//! A model is one file: it implements [`Family`] (its table and its
//! constructor from the table's values) and
//! [`Identifiable`] (the parameters the exact
//! learner estimates), and gets one line in the
//! `registry!` list below, which makes both [`MODELS`] and [`visit`].
//! Front ends never name a model type: they look a model up by name
//! ([`find`]) and work through the dimension-erased [`AnyModel`], which
//! [`Entry`] implements for every `Family` at its own dimensions, or,
//! where they need the fixed-size core types, through a [`Visitor`].

use nalgebra::SVector;

use crate::family::{Family, Parameter};
use crate::learn::Identifiable;
use crate::limits::{CAPACITY, MAX_INPUTS, MAX_PARAMETERS, MAX_STATES, SAMPLES};
use crate::models::compiled::{Compiled, CompiledModel, IDENTIFIED};
use crate::schedule::Schedule;
use crate::{ControlAffine, Error};

/// Which learner (the same names on every front end).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LearnerKind {
    /// The paper's update (12).
    Paper,
    /// Identify-and-re-solve: reaches the plant's own optimum.
    Exact,
}

impl LearnerKind {
    /// The name on every front end.
    pub fn as_str(self) -> &'static str {
        match self {
            LearnerKind::Paper => "paper",
            LearnerKind::Exact => "exact",
        }
    }
}

/// A verified solve at erased dimensions.
#[derive(Clone, Debug)]
pub struct Solved {
    /// How the last search ended.
    pub status: crate::solver::Status,
    /// Whether the Pontryagin check passed.
    pub verified: bool,
    /// The schedule (zero-length intervals removed).
    pub schedule: Schedule<CAPACITY>,
    /// `‖e‖∞`.
    pub terminal_error: f64,
    /// Iterations of the last search.
    pub iterations: usize,
    /// Restarts from (6) taken.
    pub restarts: usize,
    /// Integrator steps of the last search.
    pub integrator_steps: u64,
}

/// A boundary state at erased dimensions: the first `len` entries.
pub type State = heapless::Vec<f64, MAX_STATES>;
/// Parameter values in table order.
pub type Values = heapless::Vec<f64, MAX_PARAMETERS>;

/// How a simulated plant is run and measured ([`AnyModel::simulate`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sampling {
    /// Sample period (s).
    pub period: f64,
    /// Standard deviation of the measurement noise on every state.
    pub noise: f64,
    /// Seed of the noise.
    pub seed: u64,
    /// Time constant of a first-order lag of the plant's actuators (s; `0`:
    /// none): an effect no model has ([`crate::trajectory::simulate_sampled_lagged`]).
    pub input_lag: f64,
}

impl Sampling {
    /// Sampled every `period` seconds with noise `noise` seeded by `seed`,
    /// and no actuator lag.
    pub fn new(period: f64, noise: f64, seed: u64) -> Self {
        Self {
            period,
            noise,
            seed,
            input_lag: 0.0,
        }
    }
}

/// One model family at erased dimensions: what every front end does with
/// a model, by name and parameter values, without a model type. Object
/// safe; [`Entry`] implements it for every [`Family`].
pub trait AnyModel: Sync {
    /// The name (`acrobot`, `cart-pole`, …).
    fn name(&self) -> &'static str;
    /// One line.
    fn summary(&self) -> &'static str;
    /// The state components, with units.
    fn states(&self) -> &'static [&'static str];
    /// Number of inputs.
    fn inputs(&self) -> usize;
    /// The parameter table.
    fn parameters(&self) -> &'static [Parameter];
    /// The default learning experiment's plant changes.
    fn plant_mismatch(&self) -> &'static [(&'static str, f64)];
    /// How many parameters the exact learner identifies.
    fn identified(&self) -> usize;
    /// Checks a full value list (count, table bounds, the model's own
    /// checks).
    fn check(&self, values: &[f64]) -> Result<(), Error>;
    /// `(u_min, u_max)` per input.
    fn input_bounds(&self, values: &[f64]) -> Result<(State, State), Error>;
    /// `(x0, xf)` of the task.
    fn task(&self, values: &[f64]) -> Result<(State, State), Error>;
    /// The default cold-start guess.
    fn guess(&self, values: &[f64]) -> Result<Schedule<CAPACITY>, Error>;
    /// The verified minimum-time solve ([`crate::pmp::solve_verified`]).
    fn solve_verified(
        &self,
        values: &[f64],
        x0: &[f64],
        xf: &[f64],
        initial: &Schedule<CAPACITY>,
        settings: &crate::solver::Settings,
    ) -> Result<Solved, Error>;
    /// Runs `schedule` on a simulated plant with these values
    /// ([`crate::learn::SimulatedPlant`], trial `trial`, sampled as
    /// `sampling` says), writing the
    /// sample times to `times` and the states row-major to `states`
    /// (`states[k * N + i]`); returns the number of samples.
    #[allow(clippy::too_many_arguments)]
    fn simulate(
        &self,
        values: &[f64],
        x0: &[f64],
        schedule: &Schedule<CAPACITY>,
        sampling: Sampling,
        trial: usize,
        times: &mut [f64],
        states: &mut [f64],
    ) -> Result<usize, Error>;
    /// A learner's first state.
    fn learn_start(
        &self,
        learner: LearnerKind,
        values: &[f64],
        boundary: (&[f64], &[f64]),
        initial: &Schedule<CAPACITY>,
        settings: &crate::learn::LearnSettings,
    ) -> Result<crate::learn::LearnerState<CAPACITY>, Error>;
    /// The schedule the next trial must run.
    fn learn_next(
        &self,
        learner: LearnerKind,
        values: &[f64],
        boundary: (&[f64], &[f64]),
        settings: &crate::learn::LearnSettings,
        state: &crate::learn::LearnerState<CAPACITY>,
    ) -> Result<Schedule<CAPACITY>, Error>;
    /// Records a trial's measurement (times, states row-major); a refused
    /// measurement leaves `state` unchanged.
    #[allow(clippy::too_many_arguments)]
    fn learn_record(
        &self,
        learner: LearnerKind,
        values: &[f64],
        boundary: (&[f64], &[f64]),
        settings: &crate::learn::LearnSettings,
        state: &mut crate::learn::LearnerState<CAPACITY>,
        times: &[f64],
        states: &[f64],
    ) -> Result<crate::learn::TrialOutcome, Error>;

    /// The compiled model behind a model file's entry ([`CompiledEntry`]);
    /// `None` for the built-ins.
    fn compiled(&self) -> Option<&'static Compiled> {
        None
    }

    /// The nominal values with `changes` applied (each name known and
    /// given once), checked.
    fn values_with(&self, changes: &[(&str, f64)]) -> Result<Values, Error> {
        let table = self.parameters();
        let mut values = Values::new();
        for p in table {
            values.push(p.nominal).map_err(|_| Error::Capacity {
                what: "model parameters",
                capacity: MAX_PARAMETERS,
            })?;
        }
        for (i, (name, value)) in changes.iter().enumerate() {
            if changes[..i].iter().any(|(n, _)| n == name) {
                return Err(Error::InvalidSettings {
                    reason: "a parameter is given twice",
                });
            }
            let k = table
                .iter()
                .position(|p| p.name == *name)
                .ok_or(Error::UnknownParameter)?;
            values[k] = *value;
        }
        self.check(&values)?;
        Ok(values)
    }

    /// The default experiment's plant values: the nominal ones with
    /// [`Self::plant_mismatch`] applied.
    fn plant_values(&self) -> Result<Values, Error> {
        self.values_with(self.plant_mismatch())
    }

    /// The value of a named parameter in `values`.
    fn value(&self, values: &[f64], name: &str) -> Option<f64> {
        let k = self.parameters().iter().position(|p| p.name == name)?;
        values.get(k).copied()
    }
}

/// A model by its name (front ends keep `&dyn AnyModel` in their own
/// `Debug` types).
impl core::fmt::Debug for dyn AnyModel + '_ {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_tuple("AnyModel").field(&self.name()).finish()
    }
}

/// The [`AnyModel`] of a [`Family`] at its dimensions.
pub struct Entry<M, const N: usize, const R: usize, const P: usize>(
    core::marker::PhantomData<fn() -> M>,
);

impl<M, const N: usize, const R: usize, const P: usize> Entry<M, N, R, P> {
    /// The entry (a constant, for [`MODELS`]).
    pub const fn new() -> Self {
        Self(core::marker::PhantomData)
    }
}

impl<M, const N: usize, const R: usize, const P: usize> Default for Entry<M, N, R, P> {
    fn default() -> Self {
        Self::new()
    }
}

fn to_state<const N: usize>(v: &SVector<f64, N>) -> State {
    let mut out = State::new();
    for x in v.iter() {
        let _ = out.push(*x); // N ≤ MAX_STATES: checked by `Entry::dims`
    }
    out
}

fn from_slice<const N: usize>(v: &[f64], what: &'static str) -> Result<SVector<f64, N>, Error> {
    if v.len() != N {
        return Err(Error::InvalidSettings {
            reason: match what {
                "initial state" => "the initial state has the wrong number of entries",
                _ => "the target state has the wrong number of entries",
            },
        });
    }
    crate::error::check_state(v, what)?;
    Ok(SVector::from_column_slice(v))
}

impl<M, const N: usize, const R: usize, const P: usize> Entry<M, N, R, P>
where
    M: Family<N, R, P>,
{
    fn dims() -> Result<(), Error> {
        if N > MAX_STATES
            || R > MAX_INPUTS
            || M::PARAMETERS.len() > MAX_PARAMETERS
            || M::STATES.len() != N
        {
            return Err(Error::Capacity {
                what: "registered model dimensions",
                capacity: MAX_STATES,
            });
        }
        Ok(())
    }

    fn model(values: &[f64]) -> Result<M, Error> {
        Self::dims()?;
        check_values(M::PARAMETERS, values)?;
        M::build(values)
    }
}

/// Checks a full value list against a parameter table: the count, and
/// each value finite and within its bounds.
fn check_values(table: &[Parameter], values: &[f64]) -> Result<(), Error> {
    if values.len() != table.len() {
        return Err(Error::InvalidSettings {
            reason: "wrong number of parameter values for the model",
        });
    }
    for (p, &v) in table.iter().zip(values) {
        if !v.is_finite() {
            return Err(Error::InvalidParameter {
                name: p.name,
                reason: "must be finite",
            });
        }
        if !p.admits(v) {
            return Err(Error::InvalidParameter {
                name: p.name,
                reason: "outside the bounds of the model's parameter table",
            });
        }
    }
    Ok(())
}

impl<M, const N: usize, const R: usize, const P: usize> AnyModel for Entry<M, N, R, P>
where
    M: Family<N, R, P>,
{
    fn name(&self) -> &'static str {
        M::NAME
    }
    fn summary(&self) -> &'static str {
        M::SUMMARY
    }
    fn states(&self) -> &'static [&'static str] {
        M::STATES
    }
    fn inputs(&self) -> usize {
        R
    }
    fn parameters(&self) -> &'static [Parameter] {
        M::PARAMETERS
    }
    fn plant_mismatch(&self) -> &'static [(&'static str, f64)] {
        M::PLANT_MISMATCH
    }
    fn identified(&self) -> usize {
        P
    }

    fn check(&self, values: &[f64]) -> Result<(), Error> {
        Self::model(values).map(|_| ())
    }

    fn input_bounds(&self, values: &[f64]) -> Result<(State, State), Error> {
        Ok(erased::input_bounds(&Self::model(values)?))
    }

    fn task(&self, values: &[f64]) -> Result<(State, State), Error> {
        Self::model(values)?;
        let (x0, xf) = M::task(values);
        Ok((to_state(&x0), to_state(&xf)))
    }

    fn guess(&self, values: &[f64]) -> Result<Schedule<CAPACITY>, Error> {
        Self::model(values)?;
        M::guess::<CAPACITY>(values)
    }

    fn solve_verified(
        &self,
        values: &[f64],
        x0: &[f64],
        xf: &[f64],
        initial: &Schedule<CAPACITY>,
        settings: &crate::solver::Settings,
    ) -> Result<Solved, Error> {
        erased::solve_verified(&Self::model(values)?, (x0, xf), initial, settings)
    }

    fn simulate(
        &self,
        values: &[f64],
        x0: &[f64],
        schedule: &Schedule<CAPACITY>,
        sampling: Sampling,
        trial: usize,
        times: &mut [f64],
        states: &mut [f64],
    ) -> Result<usize, Error> {
        erased::simulate(
            Self::model(values)?,
            x0,
            schedule,
            sampling,
            trial,
            (times, states),
        )
    }

    fn learn_start(
        &self,
        learner: LearnerKind,
        values: &[f64],
        boundary: (&[f64], &[f64]),
        initial: &Schedule<CAPACITY>,
        settings: &crate::learn::LearnSettings,
    ) -> Result<crate::learn::LearnerState<CAPACITY>, Error> {
        erased::learn_start(&Self::model(values)?, learner, boundary, initial, settings)
    }

    fn learn_next(
        &self,
        learner: LearnerKind,
        values: &[f64],
        boundary: (&[f64], &[f64]),
        settings: &crate::learn::LearnSettings,
        state: &crate::learn::LearnerState<CAPACITY>,
    ) -> Result<Schedule<CAPACITY>, Error> {
        erased::learn_next(&Self::model(values)?, learner, boundary, settings, state)
    }

    fn learn_record(
        &self,
        learner: LearnerKind,
        values: &[f64],
        boundary: (&[f64], &[f64]),
        settings: &crate::learn::LearnSettings,
        state: &mut crate::learn::LearnerState<CAPACITY>,
        times: &[f64],
        states: &[f64],
    ) -> Result<crate::learn::TrialOutcome, Error> {
        let model = Self::model(values)?;
        erased::learn_record(&model, learner, boundary, settings, state, (times, states))
    }
}

/// The erased calls' bodies, generic over a built model: one way through
/// for the built-ins ([`Entry`]) and the compiled models
/// ([`CompiledEntry`]).
mod erased {
    use super::*;
    use crate::learn::{Identifiable, LearnSettings, Learner, LearnerState, TrialOutcome};

    pub(super) fn input_bounds<M: ControlAffine<f64, N, R>, const N: usize, const R: usize>(
        model: &M,
    ) -> (State, State) {
        let (lo, hi) = model.input_bounds();
        let pack = |v: &SVector<f64, R>| {
            let mut out = State::new();
            for x in v.iter() {
                let _ = out.push(*x); // R ≤ MAX_INPUTS ≤ MAX_STATES
            }
            out
        };
        (pack(&lo), pack(&hi))
    }

    pub(super) fn solve_verified<M: ControlAffine<f64, N, R>, const N: usize, const R: usize>(
        model: &M,
        (x0, xf): (&[f64], &[f64]),
        initial: &Schedule<CAPACITY>,
        settings: &crate::solver::Settings,
    ) -> Result<Solved, Error> {
        let (x0, xf) = boundary::<N>(x0, xf)?;
        let problem = crate::solver::Problem { model, x0, xf };
        let v = crate::pmp::solve_verified::<M, N, R, CAPACITY>(
            &problem,
            initial,
            settings,
            &crate::pmp::PmpSettings::default(),
            &mut |_| {},
        )?;
        Ok(Solved {
            status: v.solution.status,
            verified: v.report.verified,
            schedule: v.solution.schedule,
            terminal_error: v.solution.terminal_error,
            iterations: v.solution.iterations,
            restarts: v.restarts,
            integrator_steps: v.solution.integrator_steps,
        })
    }

    pub(super) fn simulate<M: ControlAffine<f64, N, R>, const N: usize, const R: usize>(
        model: M,
        x0: &[f64],
        schedule: &Schedule<CAPACITY>,
        sampling: Sampling,
        trial: usize,
        (times, states): (&mut [f64], &mut [f64]),
    ) -> Result<usize, Error> {
        use crate::learn::Plant;
        let x0 = from_slice::<N>(x0, "initial state")?;
        let Sampling {
            period,
            noise,
            seed,
            input_lag,
        } = sampling;
        let mut plant =
            crate::learn::SimulatedPlant::<M, N, R>::new(model, x0, period, noise, seed)?
                .with_input_lag(input_lag)?;
        let mut m = crate::learn::Measurement::<N, SAMPLES>::new();
        plant.run(trial, schedule, &mut m)?;
        if times.len() < m.len() || states.len() < m.len() * N {
            return Err(Error::Capacity {
                what: "measurement samples",
                capacity: times.len().min(states.len() / N.max(1)),
            });
        }
        for (k, (t, x)) in m.times().iter().zip(m.states()).enumerate() {
            times[k] = *t;
            states[k * N..(k + 1) * N].copy_from_slice(x.as_slice());
        }
        Ok(m.len())
    }

    pub(super) fn learn_start<M, const N: usize, const R: usize, const P: usize>(
        model: &M,
        learner: LearnerKind,
        (x0, xf): (&[f64], &[f64]),
        initial: &Schedule<CAPACITY>,
        settings: &LearnSettings,
    ) -> Result<LearnerState<CAPACITY>, Error>
    where
        M: Identifiable<N, R, P>,
    {
        let (x0, xf) = boundary::<N>(x0, xf)?;
        match learner {
            LearnerKind::Paper => {
                crate::learn::paper::PaperLearner::<M, N, R>::new(model, x0, xf, *settings)?
                    .start(initial)
            }
            LearnerKind::Exact => {
                crate::learn::exact::ExactLearner::<M, N, R, P>::new(model, x0, xf, *settings)?
                    .start(initial)
            }
        }
    }

    pub(super) fn learn_next<M, const N: usize, const R: usize, const P: usize>(
        model: &M,
        learner: LearnerKind,
        (x0, xf): (&[f64], &[f64]),
        settings: &LearnSettings,
        state: &LearnerState<CAPACITY>,
    ) -> Result<Schedule<CAPACITY>, Error>
    where
        M: Identifiable<N, R, P>,
    {
        let (x0, xf) = boundary::<N>(x0, xf)?;
        Ok(match learner {
            LearnerKind::Paper => {
                crate::learn::paper::PaperLearner::<M, N, R>::new(model, x0, xf, *settings)?
                    .next_schedule(state)
            }
            LearnerKind::Exact => {
                crate::learn::exact::ExactLearner::<M, N, R, P>::new(model, x0, xf, *settings)?
                    .next_schedule(state)
            }
        })
    }

    pub(super) fn learn_record<M, const N: usize, const R: usize, const P: usize>(
        model: &M,
        learner: LearnerKind,
        (x0, xf): (&[f64], &[f64]),
        settings: &LearnSettings,
        state: &mut LearnerState<CAPACITY>,
        (times, states): (&[f64], &[f64]),
    ) -> Result<TrialOutcome, Error>
    where
        M: Identifiable<N, R, P>,
    {
        let (x0, xf) = boundary::<N>(x0, xf)?;
        let m = measurement::<N, SAMPLES>(times, states)?;
        match learner {
            LearnerKind::Paper => {
                crate::learn::paper::PaperLearner::<M, N, R>::new(model, x0, xf, *settings)?
                    .record(state, &m)
            }
            LearnerKind::Exact => {
                crate::learn::exact::ExactLearner::<M, N, R, P>::new(model, x0, xf, *settings)?
                    .record(state, &m)
            }
        }
    }

    pub(super) fn boundary<const N: usize>(
        x0: &[f64],
        xf: &[f64],
    ) -> Result<(SVector<f64, N>, SVector<f64, N>), Error> {
        Ok((
            from_slice(x0, "initial state")?,
            from_slice(xf, "target state")?,
        ))
    }

    fn measurement<const N: usize, const S: usize>(
        times: &[f64],
        states: &[f64],
    ) -> Result<crate::learn::Measurement<N, S>, Error> {
        if times.len() > S {
            return Err(Error::Capacity {
                what: "measurement samples",
                capacity: S,
            });
        }
        if states.len() != times.len() * N {
            return Err(Error::BadMeasurement {
                reason: "states must hold N values per sample time",
            });
        }
        let mut m = crate::learn::Measurement::new();
        for (k, &t) in times.iter().enumerate() {
            m.push(t, &SVector::from_column_slice(&states[k * N..(k + 1) * N]))?;
        }
        Ok(m)
    }
}

/// Runs generic code on a registered model at its own dimensions: what
/// the dimension-erased [`AnyModel`] cannot offer (a front end's own
/// reports over the fixed-size core types).
pub trait Visitor {
    /// What the visit gives.
    type Out;
    /// Called with the model built from the values (checked), and the
    /// erased entry it came from (its name, tables and task).
    fn visit<M, const N: usize, const R: usize, const P: usize>(
        self,
        model: M,
        values: &[f64],
        entry: &dyn AnyModel,
    ) -> Self::Out
    where
        M: Identifiable<N, R, P> + Clone + 'static;
}

/// One list, two uses: [`MODELS`] and [`visit`] are generated from the
/// same lines, so a model is registered once.
macro_rules! registry {
    ($($model:ty => $n:literal, $r:literal, $p:literal;)*) => {
        /// Every built-in model, in the order front ends list them.
        pub static MODELS: &[&dyn AnyModel] = &[$(&Entry::<$model, $n, $r, $p>::new(),)*];

        /// Runs `visitor` on `model` built from `values` (checked as
        /// [`AnyModel::check`] does).
        pub fn visit<V: Visitor>(
            model: &dyn AnyModel,
            values: &[f64],
            visitor: V,
        ) -> Result<V::Out, Error> {
            if let Some(compiled) = model.compiled() {
                check_values(model.parameters(), values)?;
                return at_dimensions!(compiled.dimensions(), N, R => {
                    let built = CompiledModel::<f64, N, R>::new(compiled, values)?;
                    Ok(visitor.visit::<_, N, R, IDENTIFIED>(built, values, model))
                });
            }
            $(
                if model.name() == <$model as Family<$n, $r, $p>>::NAME {
                    let built = Entry::<$model, $n, $r, $p>::model(values)?;
                    return Ok(visitor.visit::<$model, $n, $r, $p>(built, values, model));
                }
            )*
            Err(Error::InvalidSettings {
                reason: "the model is not in the registry",
            })
        }
    };
}

registry! {
    crate::models::Acrobot<f64> => 4, 1, 5;
    crate::models::DoubleIntegrator<f64> => 2, 1, 1;
    crate::models::HarmonicOscillator<f64> => 2, 1, 1;
    crate::models::PlanarDoubleIntegrator<f64> => 4, 2, 2;
    crate::models::CartPole<f64> => 4, 1, 4;
    crate::models::GantryCrane<f64> => 4, 1, 4;
    crate::models::Pendubot<f64> => 4, 1, 5;
    crate::models::TwoLinkArm<f64> => 4, 2, 5;
}

/// The model of this name.
pub fn find(name: &str) -> Option<&'static dyn AnyModel> {
    MODELS.iter().copied().find(|m| m.name() == name)
}

/// Evaluates `$body` with the constants `$n`, `$r` set to the runtime
/// dimensions `$dims = (N, R)` of a compiled model: every `N ≤
/// MAX_STATES`, `R ≤ MAX_INPUTS`, each arm one monomorphisation.
macro_rules! at_dimensions {
    ($dims:expr, $n:ident, $r:ident => $body:expr) => {
        at_dimensions!(@arms $dims, $n, $r, $body;
            (1, 1) (2, 1) (3, 1) (4, 1) (5, 1) (6, 1) (7, 1) (8, 1)
            (1, 2) (2, 2) (3, 2) (4, 2) (5, 2) (6, 2) (7, 2) (8, 2))
    };
    (@arms $dims:expr, $n:ident, $r:ident, $body:expr; $(($nv:literal, $rv:literal))*) => {
        match $dims {
            $(($nv, $rv) => {
                const $n: usize = $nv;
                const $r: usize = $rv;
                $body
            })*
            _ => Err(Error::Capacity {
                what: "compiled model dimensions",
                capacity: MAX_STATES,
            }),
        }
    };
}
use at_dimensions;

const _: () = assert!(
    MAX_STATES == 8 && MAX_INPUTS == 2,
    "at_dimensions! lists every (N, R) up to the limits"
);

/// A model compiled from a model file, in the registry as a built-in is:
/// the same erased calls, the same [`visit`]. Its tables are `'static`
/// (the front end that loaded the file keeps them for the process).
pub struct CompiledEntry {
    /// Name.
    pub name: &'static str,
    /// One line.
    pub summary: &'static str,
    /// The state components, with units.
    pub states: &'static [&'static str],
    /// The parameter table (its physical parameters are the identified
    /// ones).
    pub parameters: &'static [Parameter],
    /// The default experiment's plant changes.
    pub plant_mismatch: &'static [(&'static str, f64)],
    /// The default cold-start guess.
    pub guess: Schedule<CAPACITY>,
    /// The compiled dynamics.
    pub compiled: &'static Compiled,
}

impl CompiledEntry {
    fn model<const N: usize, const R: usize>(
        &self,
        values: &[f64],
    ) -> Result<CompiledModel<'static, f64, N, R>, Error> {
        check_values(self.parameters, values)?;
        CompiledModel::new(self.compiled, values)
    }
}

impl AnyModel for CompiledEntry {
    fn name(&self) -> &'static str {
        self.name
    }
    fn summary(&self) -> &'static str {
        self.summary
    }
    fn states(&self) -> &'static [&'static str] {
        self.states
    }
    fn inputs(&self) -> usize {
        self.compiled.dimensions().1
    }
    fn parameters(&self) -> &'static [Parameter] {
        self.parameters
    }
    fn plant_mismatch(&self) -> &'static [(&'static str, f64)] {
        self.plant_mismatch
    }
    fn identified(&self) -> usize {
        IDENTIFIED
    }
    fn compiled(&self) -> Option<&'static Compiled> {
        Some(self.compiled)
    }

    fn check(&self, values: &[f64]) -> Result<(), Error> {
        at_dimensions!(self.compiled.dimensions(), N, R => self.model::<N, R>(values).map(|_| ()))
    }

    fn input_bounds(&self, values: &[f64]) -> Result<(State, State), Error> {
        at_dimensions!(self.compiled.dimensions(), N, R =>
            Ok(erased::input_bounds(&self.model::<N, R>(values)?)))
    }

    fn task(&self, values: &[f64]) -> Result<(State, State), Error> {
        check_values(self.parameters, values)?;
        let (_, _, x0, xf, _) = self.compiled.task(values)?;
        crate::error::check_state(&x0, "initial state")?;
        crate::error::check_state(&xf, "target state")?;
        Ok((x0, xf))
    }

    fn guess(&self, values: &[f64]) -> Result<Schedule<CAPACITY>, Error> {
        self.check(values)?;
        Ok(self.guess.clone())
    }

    fn solve_verified(
        &self,
        values: &[f64],
        x0: &[f64],
        xf: &[f64],
        initial: &Schedule<CAPACITY>,
        settings: &crate::solver::Settings,
    ) -> Result<Solved, Error> {
        at_dimensions!(self.compiled.dimensions(), N, R =>
            erased::solve_verified(&self.model::<N, R>(values)?, (x0, xf), initial, settings))
    }

    fn simulate(
        &self,
        values: &[f64],
        x0: &[f64],
        schedule: &Schedule<CAPACITY>,
        sampling: Sampling,
        trial: usize,
        times: &mut [f64],
        states: &mut [f64],
    ) -> Result<usize, Error> {
        at_dimensions!(self.compiled.dimensions(), N, R => erased::simulate(
            self.model::<N, R>(values)?, x0, schedule, sampling, trial, (times, states)))
    }

    fn learn_start(
        &self,
        learner: LearnerKind,
        values: &[f64],
        boundary: (&[f64], &[f64]),
        initial: &Schedule<CAPACITY>,
        settings: &crate::learn::LearnSettings,
    ) -> Result<crate::learn::LearnerState<CAPACITY>, Error> {
        at_dimensions!(self.compiled.dimensions(), N, R => erased::learn_start(
            &self.model::<N, R>(values)?, learner, boundary, initial, settings))
    }

    fn learn_next(
        &self,
        learner: LearnerKind,
        values: &[f64],
        boundary: (&[f64], &[f64]),
        settings: &crate::learn::LearnSettings,
        state: &crate::learn::LearnerState<CAPACITY>,
    ) -> Result<Schedule<CAPACITY>, Error> {
        at_dimensions!(self.compiled.dimensions(), N, R => erased::learn_next(
            &self.model::<N, R>(values)?, learner, boundary, settings, state))
    }

    fn learn_record(
        &self,
        learner: LearnerKind,
        values: &[f64],
        boundary: (&[f64], &[f64]),
        settings: &crate::learn::LearnSettings,
        state: &mut crate::learn::LearnerState<CAPACITY>,
        times: &[f64],
        states: &[f64],
    ) -> Result<crate::learn::TrialOutcome, Error> {
        at_dimensions!(self.compiled.dimensions(), N, R => erased::learn_record(
            &self.model::<N, R>(values)?, learner, boundary, settings, state, (times, states)))
    }
}
