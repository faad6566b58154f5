//! What a board runs schedules on: the [`BoardPlant`] trait, and two
//! simulated plants.
//!
//! - [`ExactPlant`]: switches at the exact instants. It is the host's
//!   [`SimulatedPlant`] (Dormand–Prince through
//!   [`mintime_core::trajectory::simulate_sampled`], samples every `period`
//!   seconds and at `tf`, seeded noise), so a board built on it measures
//!   exactly what the host's direct simulation does: the mock link's board.
//! - [`VirtualPlant`]: the firmware's real-time tasks
//!   ([`crate::realtime`]: the executor at the timer's resolution, the
//!   sampler, the simulated `f32` plant) in a zero-latency discrete-event
//!   loop. The host's tests and the golden vectors run it; the firmware
//!   runs the same tasks on its timers.
//!
//! Both take their model from the set-up ([`PlantSetup::model`]): the
//! exact plant its built-in `M` by name; the virtual plant the acrobot or
//! the compiled model the host sent ([`crate::model`]), in `f32`.
//!
//! A trial is started ([`BoardPlant::start`]) and then polled
//! ([`BoardPlant::poll`]): a simulation finishes at once, a real-time board
//! `tf` seconds later. A physical board implements [`BoardPlant`] over its
//! timers, with its sensors and actuator behind [`crate::realtime`]'s
//! traits.

use nalgebra::SVector;

use crate::model::{HeldModel, RealtimeModel, ACROBOT};
use crate::protocol::{PlantModel, PlantSetup, Sample, Timing, MAX_PARAMS};
use crate::realtime::{run_virtual, Clock, Sampler, SwitchPlan};
use mintime_core::learn::{Measurement, Plant, SimulatedPlant};
use mintime_core::models::{Acrobot, AcrobotParams};
use mintime_core::schedule::Schedule;
use mintime_core::{ControlAffine, Error, Real};

/// What a finished trial reports.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TrialReport {
    /// Samples recorded (the last is the terminal state at `tf`).
    pub samples: usize,
    /// How the trial kept time.
    pub timing: Timing,
}

/// A plant a board can run schedules on.
pub trait BoardPlant {
    /// States per sample.
    fn states(&self) -> usize;
    /// Inputs.
    fn inputs(&self) -> usize;
    /// Most samples of one trial.
    fn max_samples(&self) -> usize;
    /// The timer clock switching instants are executed on (Hz); `0`: the
    /// exact instants (a simulation).
    fn clock_hz(&self) -> u32 {
        0
    }
    /// Sets the plant up (a simulated plant: its parameters, initial
    /// state, sample period and noise). Validates everything first: on an
    /// error nothing changed.
    fn configure(&mut self, setup: &PlantSetup) -> Result<(), Error>;
    /// Whether [`Self::configure`] has succeeded.
    fn configured(&self) -> bool;
    /// The largest compiled model (bytes) the plant takes; `0` (the
    /// default): built-in models only.
    fn max_model_bytes(&self) -> usize {
        0
    }
    /// Takes a checked compiled model in place of the one it held; the
    /// plant set-up is gone (it belonged to the old model). On an error
    /// (the model does not fit the plant) nothing changed.
    fn hold_model(&mut self, _model: HeldModel) -> Result<(), Error> {
        Err(Error::InvalidSettings {
            reason: "this board runs built-in models only",
        })
    }
    /// Whether `schedule` can be executed (checked when it is loaded, so a
    /// refused load keeps nothing): by default, a valid schedule.
    fn check<const K: usize>(&self, schedule: &Schedule<K>) -> Result<(), Error> {
        schedule.validate()
    }
    /// Starts a validated schedule as trial `trial`. The last run's
    /// samples are gone; a refused schedule starts nothing.
    fn start<const K: usize>(&mut self, trial: u32, schedule: &Schedule<K>) -> Result<(), Error>;
    /// `None` while the trial runs; then what it gave (once: a second
    /// poll is `None` again).
    fn poll(&mut self) -> Option<Result<TrialReport, Error>>;
    /// Sample `index` of the last finished run.
    fn sample(&self, index: usize) -> Option<Sample>;
    /// Stops (safe input) and forgets the last run's samples.
    fn abort(&mut self);
}

/// A built-in model a simulated board can build from [`PlantSetup::params`].
pub trait BoardModel<T: Real, const N: usize, const R: usize>:
    ControlAffine<T, N, R> + Sized
{
    /// Its registry name, which [`PlantSetup::model`] must give.
    const NAME: &'static str;
    /// Builds and validates the model from its parameter list.
    fn from_params(params: &[f64]) -> Result<Self, Error>;
}

/// Refuses a set-up for another model than the built-in `name`.
fn builtin_named(setup: &PlantSetup, name: &str) -> Result<(), Error> {
    match &setup.model {
        PlantModel::Builtin(n) if n.as_str() == name => Ok(()),
        _ => Err(Error::InvalidSettings {
            reason: "the set-up names another model than the board's plant",
        }),
    }
}

/// The acrobot's parameters from a list in the order of
/// [`mintime_core::model::Parameters::NAMES`]: `m1 m2 l1 l2 lc1 lc2 i1 i2 g u_max`.
pub fn acrobot_params(p: &[f64]) -> Result<AcrobotParams, Error> {
    let &[m1, m2, l1, l2, lc1, lc2, i1, i2, g, u_max] = p else {
        return Err(Error::InvalidParameter {
            name: "params",
            reason: "the acrobot takes 10 parameters: m1 m2 l1 l2 lc1 lc2 i1 i2 g u_max",
        });
    };
    Ok(AcrobotParams {
        m1,
        m2,
        l1,
        l2,
        lc1,
        lc2,
        i1,
        i2,
        g,
        u_max,
    })
}

/// The acrobot's parameter list, in the order [`acrobot_params`] reads.
pub fn acrobot_param_list(p: &AcrobotParams) -> [f64; 10] {
    [
        p.m1, p.m2, p.l1, p.l2, p.lc1, p.lc2, p.i1, p.i2, p.g, p.u_max,
    ]
}

impl<T: Real> BoardModel<T, 4, 1> for Acrobot<T> {
    const NAME: &'static str = ACROBOT;
    fn from_params(params: &[f64]) -> Result<Self, Error> {
        Acrobot::new(acrobot_params(params)?)
    }
}

fn state_of<T: Real, const N: usize>(x0: &[f64]) -> Result<SVector<T, N>, Error> {
    if x0.len() != N {
        return Err(Error::InvalidSettings {
            reason: "the initial state has the wrong number of entries",
        });
    }
    mintime_core::error::check_finite(x0, "plant initial state")?;
    Ok(SVector::from_fn(|i, _| T::c(x0[i])))
}

/// The exact-switching simulated plant: the host's [`SimulatedPlant`],
/// recording into a measurement of `S` samples.
#[derive(Clone, Debug)]
pub struct ExactPlant<M, const N: usize, const R: usize, const S: usize> {
    plant: Option<SimulatedPlant<M, N, R>>,
    samples: Measurement<N, S>,
    finished: Option<Result<TrialReport, Error>>,
}

impl<M, const N: usize, const R: usize, const S: usize> Default for ExactPlant<M, N, R, S> {
    fn default() -> Self {
        Self::new()
    }
}

impl<M, const N: usize, const R: usize, const S: usize> ExactPlant<M, N, R, S> {
    /// A plant waiting for its [`PlantSetup`].
    pub const fn new() -> Self {
        Self {
            plant: None,
            samples: Measurement::new(),
            finished: None,
        }
    }
}

impl<M, const N: usize, const R: usize, const S: usize> BoardPlant for ExactPlant<M, N, R, S>
where
    M: BoardModel<f64, N, R>,
{
    fn states(&self) -> usize {
        N
    }

    fn inputs(&self) -> usize {
        R
    }

    fn max_samples(&self) -> usize {
        S
    }

    fn configure(&mut self, setup: &PlantSetup) -> Result<(), Error> {
        builtin_named(setup, M::NAME)?;
        let model = M::from_params(&setup.params)?;
        let x0 = state_of::<f64, N>(&setup.x0)?;
        self.plant = Some(SimulatedPlant::new(
            model,
            x0,
            setup.period,
            setup.noise,
            setup.seed,
        )?);
        self.samples.clear();
        Ok(())
    }

    fn configured(&self) -> bool {
        self.plant.is_some()
    }

    fn start<const K: usize>(&mut self, trial: u32, schedule: &Schedule<K>) -> Result<(), Error> {
        self.samples.clear();
        let plant = self.plant.as_mut().ok_or(Error::InvalidSettings {
            reason: "the plant is not set up",
        })?;
        let result = Plant::<N, K, S>::run(plant, trial as usize, schedule, &mut self.samples);
        if result.is_err() {
            self.samples.clear();
        }
        self.finished = Some(result.map(|()| TrialReport {
            samples: self.samples.len(),
            timing: Timing::default(),
        }));
        Ok(())
    }

    fn poll(&mut self) -> Option<Result<TrialReport, Error>> {
        self.finished.take()
    }

    fn sample(&self, index: usize) -> Option<Sample> {
        let t = *self.samples.times().get(index)?;
        Some(Sample::new(t, self.samples.states()[index].as_slice()))
    }

    fn abort(&mut self) {
        self.samples.clear();
        self.finished = None;
    }
}

/// The model a real-time board was set up with, as the set-up gave it
/// (rebuilt for each trial by [`RealtimeSetup::model`], against the
/// compiled model the board holds).
#[derive(Clone, Debug, PartialEq)]
struct Configured<const R: usize> {
    model: PlantModel,
    params: heapless::Vec<f64, MAX_PARAMS>,
    /// The model's own states (the rest of the board's are padding).
    states: usize,
    bounds: ([f32; R], [f32; R]),
}

/// What a real-time board is set up with: its timer clock, and from the
/// host's [`PlantSetup`] the model (`f32`, [`RealtimeModel`]), the initial
/// state and the sample period in counts. [`VirtualPlant`] and the
/// firmware's plant keep one each, beside the compiled model they hold.
#[derive(Clone, Debug)]
pub struct RealtimeSetup<const N: usize, const R: usize> {
    clock: Clock,
    configured: Option<Configured<R>>,
    x0: [f32; N],
    period: f64,
    period_counts: u32,
}

impl<const N: usize, const R: usize> RealtimeSetup<N, R> {
    /// Not set up yet, on `clock`.
    pub fn new(clock: Clock) -> Self {
        Self {
            clock,
            configured: None,
            x0: [0.0; N],
            period: 0.0,
            period_counts: 0,
        }
    }

    /// Builds the model `setup` names: the acrobot, or `held` (which
    /// must be the compiled model the set-up names by its CRC).
    fn build<'a>(
        model: &PlantModel,
        params: &[f64],
        held: Option<&'a HeldModel>,
    ) -> Result<RealtimeModel<'a, N, R>, Error> {
        match model {
            PlantModel::Builtin(name) if name.as_str() == ACROBOT => RealtimeModel::acrobot(params),
            PlantModel::Builtin(_) => Err(Error::InvalidSettings {
                reason: "the board carries the acrobot as its one built-in; send other models compiled",
            }),
            PlantModel::Compiled { crc } => match held {
                Some(h) if h.crc == *crc => RealtimeModel::compiled(h, params),
                Some(_) => Err(Error::InvalidSettings {
                    reason: "the board holds another compiled model than the set-up names (its CRC differs)",
                }),
                None => Err(Error::InvalidSettings {
                    reason: "the set-up names a compiled model, and the board holds none: send it first",
                }),
            },
        }
    }

    /// Takes `setup` after checking it whole (nothing changes on an
    /// error): the model (against `held`, the compiled model the board
    /// holds), the initial state (the model's states, its rates at `x0`
    /// finite), a period of whole counts of at least the control tick, no
    /// noise.
    pub fn configure(&mut self, setup: &PlantSetup, held: Option<&HeldModel>) -> Result<(), Error> {
        let model = Self::build(&setup.model, &setup.params, held)?;
        let states = model.states();
        if setup.x0.len() != states {
            return Err(Error::InvalidSettings {
                reason: "the initial state has the wrong number of entries",
            });
        }
        mintime_core::error::check_finite(&setup.x0, "plant initial state")?;
        let x0: SVector<f32, N> =
            SVector::from_fn(|i, _| setup.x0.get(i).map_or(0.0, |&v| v as f32));
        let (lower, upper) = model.input_bounds();
        // A model that cannot be evaluated at its initial state (a mass
        // matrix that is not positive definite, a non-finite rate) is
        // refused here, not in the middle of a trial.
        let rate = model.dynamics(&x0, &lower)?;
        if !rate.iter().all(|v| v.is_finite()) || !x0.iter().all(|v| v.is_finite()) {
            return Err(Error::NonFinite {
                what: "plant rates at the initial state (f32)",
            });
        }
        if setup.noise != 0.0 {
            return Err(Error::InvalidSettings {
                reason: "the board measures without simulated noise: noise must be 0",
            });
        }
        let period_counts = self.clock.period_counts(setup.period)?;
        self.period_counts = period_counts;
        self.configured = Some(Configured {
            model: setup.model.clone(),
            params: setup.params.clone(),
            states,
            bounds: (lower.into(), upper.into()),
        });
        self.x0 = x0.into();
        self.period = setup.period;
        Ok(())
    }

    /// Forgets the set-up (the compiled model it named was replaced).
    pub fn clear(&mut self) {
        self.configured = None;
    }

    /// Whether [`Self::configure`] has succeeded.
    pub fn configured(&self) -> bool {
        self.configured.is_some()
    }

    /// The timer clock.
    pub fn clock(&self) -> Clock {
        self.clock
    }

    /// The model, once set up, against `held` (the compiled model the
    /// board holds, unchanged since the set-up).
    pub fn model<'a>(&self, held: Option<&'a HeldModel>) -> Result<RealtimeModel<'a, N, R>, Error> {
        let c = self.configured.as_ref().ok_or(Error::InvalidSettings {
            reason: "the plant is not set up",
        })?;
        Self::build(&c.model, &c.params, held)
    }

    /// The model's own number of states (what a sample carries); `N`
    /// before the set-up.
    pub fn states(&self) -> usize {
        self.configured.as_ref().map_or(N, |c| c.states)
    }

    /// The initial state of every trial (padded with zeros to `N`).
    pub fn x0(&self) -> [f32; N] {
        self.x0
    }

    /// The sample period (s).
    pub fn period(&self) -> f64 {
        self.period
    }

    /// The sample period (counts).
    pub fn period_counts(&self) -> u32 {
        self.period_counts
    }

    /// Compiles `schedule` with the model's bounds (an error before the
    /// setup).
    pub fn plan<const K: usize, const L: usize>(
        &self,
        schedule: &Schedule<L>,
    ) -> Result<SwitchPlan<R, K>, Error> {
        let c = self.configured.as_ref().ok_or(Error::InvalidSettings {
            reason: "the plant is not set up",
        })?;
        SwitchPlan::compile(schedule, c.bounds.0, c.bounds.1, &self.clock)
    }

    /// [`BoardPlant::check`] of a real-time board: the plan compiles (or,
    /// before the setup, the schedule is valid).
    pub fn check<const K: usize, const L: usize>(
        &self,
        schedule: &Schedule<L>,
    ) -> Result<(), Error> {
        if self.configured() {
            self.plan::<K, L>(schedule).map(|_| ())
        } else {
            schedule.validate()
        }
    }
}

/// The firmware's real-time tasks in a zero-latency discrete-event loop
/// ([`run_virtual`]): the set-up's model in `f32` ([`RealtimeModel`]: the
/// acrobot or a compiled model of up to `N` states and `R` inputs), `K`
/// intervals, `S` samples, a timer clock of `hz`. Samples are timestamped
/// at their scheduled instants, `j · period` and `tf`. No measurement
/// noise.
#[derive(Clone, Debug)]
pub struct VirtualPlant<const N: usize, const R: usize, const K: usize, const S: usize> {
    setup: RealtimeSetup<N, R>,
    held: Option<HeldModel>,
    sampler: Sampler<N, S>,
    tf: f64,
    finished: Option<Result<TrialReport, Error>>,
}

impl<const N: usize, const R: usize, const K: usize, const S: usize> VirtualPlant<N, R, K, S> {
    /// A plant on a timer of `hz`, waiting for its [`PlantSetup`].
    pub fn new(hz: u32) -> Result<Self, Error> {
        Ok(Self {
            setup: RealtimeSetup::new(Clock::new(hz)?),
            held: None,
            sampler: Sampler::new(),
            tf: 0.0,
            finished: None,
        })
    }
}

impl<const N: usize, const R: usize, const K: usize, const S: usize> BoardPlant
    for VirtualPlant<N, R, K, S>
{
    fn states(&self) -> usize {
        N
    }

    fn inputs(&self) -> usize {
        R
    }

    fn max_samples(&self) -> usize {
        S
    }

    fn clock_hz(&self) -> u32 {
        self.setup.clock().hz()
    }

    fn configure(&mut self, setup: &PlantSetup) -> Result<(), Error> {
        self.setup.configure(setup, self.held.as_ref())?;
        self.sampler.clear();
        self.finished = None;
        Ok(())
    }

    fn configured(&self) -> bool {
        self.setup.configured()
    }

    fn max_model_bytes(&self) -> usize {
        crate::protocol::MAX_MODEL_BYTES
    }

    fn hold_model(&mut self, model: HeldModel) -> Result<(), Error> {
        model.fits(N, R)?;
        self.abort();
        self.setup.clear();
        self.held = Some(model);
        Ok(())
    }

    fn check<const L: usize>(&self, schedule: &Schedule<L>) -> Result<(), Error> {
        self.setup.check::<K, L>(schedule)
    }

    fn start<const L: usize>(&mut self, _trial: u32, schedule: &Schedule<L>) -> Result<(), Error> {
        self.sampler.clear();
        self.finished = None;
        let plan = self.setup.plan::<K, L>(schedule)?;
        let model = self.setup.model(self.held.as_ref())?;
        self.tf = plan.tf();
        let period = self.setup.period_counts();
        self.sampler.arm(period, plan.end())?;
        let result = run_virtual(
            &plan,
            model,
            self.setup.clock(),
            self.setup.x0(),
            period,
            &mut self.sampler,
        );
        if result.is_err() {
            self.sampler.clear();
        }
        self.finished = Some(result.map(|_| TrialReport {
            samples: self.sampler.states().len(),
            timing: Timing::default(),
        }));
        Ok(())
    }

    fn poll(&mut self) -> Option<Result<TrialReport, Error>> {
        self.finished.take()
    }

    fn sample(&self, index: usize) -> Option<Sample> {
        sample_of(
            &self.sampler,
            index,
            (self.setup.period(), self.tf),
            self.setup.states(),
        )
    }

    fn abort(&mut self) {
        self.sampler.clear();
        self.finished = None;
    }
}

/// Sample `index` of a finished `sampler`: `(j · period, x)`, the last at
/// `tf`, with the model's first `states` components (the rest is the
/// board's padding).
pub fn sample_of<const N: usize, const S: usize>(
    sampler: &Sampler<N, S>,
    index: usize,
    (period, tf): (f64, f64),
    model_states: usize,
) -> Option<Sample> {
    if !sampler.done() {
        return None;
    }
    let states = sampler.states();
    let x = states.get(index)?;
    let t = if index + 1 == states.len() {
        tf
    } else {
        index as f64 * period
    };
    let mut s = Sample::new(t, &[]);
    for v in x.iter().take(model_states) {
        let _ = s.1.push(*v as f64);
    }
    Some(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use heapless::Vec;
    use mintime_core::models::acrobot;

    fn setup(period: f64, noise: f64) -> PlantSetup {
        PlantSetup {
            model: PlantModel::builtin(ACROBOT).unwrap(),
            params: Vec::from_slice(&acrobot_param_list(&AcrobotParams::paper_plant())).unwrap(),
            x0: Vec::from_slice(&[0.0; 4]).unwrap(),
            period,
            noise,
            seed: 3,
        }
    }

    #[test]
    fn exact_plant_is_the_simulated_plant() {
        let schedule = Schedule::<32>::from_signed(&acrobot::PAPER_LEARNED).unwrap();
        let mut board = ExactPlant::<Acrobot<f64>, 4, 1, 1024>::new();
        assert!(!BoardPlant::configured(&board));
        board.configure(&setup(0.01, 1e-3)).unwrap();
        board.start(5, &schedule).unwrap();
        let n = board.poll().unwrap().unwrap().samples;
        let mut direct = SimulatedPlant::<_, 4, 1>::new(
            Acrobot::new(AcrobotParams::paper_plant()).unwrap(),
            acrobot::x0(),
            0.01,
            1e-3,
            3,
        )
        .unwrap();
        let mut m = Measurement::<4, 1024>::new();
        Plant::<4, 32, 1024>::run(&mut direct, 5, &schedule, &mut m).unwrap();
        assert_eq!(n, m.len());
        for i in 0..n {
            let s = BoardPlant::sample(&board, i).unwrap();
            assert_eq!(s.0, m.times()[i]);
            assert_eq!(s.1.as_slice(), m.states()[i].as_slice());
        }
        assert!(BoardPlant::sample(&board, n).is_none());
        let mut bad = setup(0.01, 0.0);
        bad.params.pop();
        assert!(BoardPlant::configure(&mut board, &bad).is_err());
        let mut bad = setup(0.01, 0.0);
        bad.x0.pop();
        assert!(BoardPlant::configure(&mut board, &bad).is_err());
    }

    #[test]
    fn the_virtual_plant_runs_the_realtime_tasks() {
        let schedule = Schedule::<32>::from_signed(&acrobot::PAPER_LEARNED).unwrap();
        let mut exact = ExactPlant::<Acrobot<f64>, 4, 1, 1024>::new();
        exact.configure(&setup(0.01, 0.0)).unwrap();
        exact.start(0, &schedule).unwrap();
        let n = exact.poll().unwrap().unwrap().samples;
        let mut board = VirtualPlant::<4, 1, 32, 1024>::new(25_000_000).unwrap();
        assert!(board.configure(&setup(0.01, 1e-3)).is_err(), "noise");
        assert!(
            board.configure(&setup(0.01 + 1e-9, 0.0)).is_err(),
            "not whole counts"
        );
        assert!(
            board.configure(&setup(1e-4, 0.0)).is_err(),
            "below the control tick"
        );
        assert!(board.start(0, &schedule).is_err(), "not set up");
        board.configure(&setup(0.01, 0.0)).unwrap();
        board.start(0, &schedule).unwrap();
        let report = board.poll().unwrap().unwrap();
        assert!(board.poll().is_none(), "reported once");
        assert_eq!(report.samples, n);
        let mut m = Measurement::<4, 1024>::new();
        for i in 0..n {
            let (a, b) = (exact.sample(i).unwrap(), board.sample(i).unwrap());
            assert_eq!(a.0, b.0, "the same sample instants");
            for (x, y) in a.1.iter().zip(b.1.iter()) {
                assert!((x - y).abs() < 2e-5, "sample {i}: {a:?} vs {b:?}");
            }
            m.push(b.0, &SVector::<f64, 4>::from_column_slice(&b.1))
                .unwrap();
        }
        m.validate(schedule.tf()).unwrap();
        assert!(board.sample(n).is_none());
        // Two switches 5 µs apart cannot be executed: refused, nothing runs.
        let close = Schedule::<32>::from_signed(&[-1.0, 5e-6, -1.0]).unwrap();
        assert!(board.start(1, &close).is_err());
        assert!(board.sample(0).is_none());
    }
}
