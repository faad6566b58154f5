//! What a board runs schedules on: the [`BoardPlant`] trait, and two
//! simulated plants.
//!
//! - [`ExactPlant`]: switches at the exact instants. It is the host's
//!   [`SimulatedPlant`] (Dormand–Prince through
//!   [`mintime_core::trajectory::simulate_sampled`], samples every `period`
//!   seconds and at `tf`, seeded noise), so a board built on it measures
//!   exactly what the host's direct simulation does: the mock link's board.
//! - [`TickedPlant`]: the firmware's path. The [`Executor`] gives the input
//!   tick by tick (switches quantised to the tick grid, see
//!   [`super::executor`]), the state advances by fixed RK4 steps within
//!   each tick, and the [`Recorder`] keeps every `k`-th tick. Generic over
//!   the scalar, so a Cortex-M4F runs it in `f32`.
//!
//! A physical board implements [`BoardPlant`] with its sensors and
//! actuator in place of a model.

use nalgebra::SVector;

use super::executor::{switch_tick, ExecState, Executor, Recorder};
use super::protocol::{PlantSetup, Sample};
use mintime_core::integrate::rk4_step;
use mintime_core::learn::{Measurement, Plant, SimulatedPlant};
use mintime_core::models::{Acrobot, AcrobotParams};
use mintime_core::schedule::Schedule;
use mintime_core::{ControlAffine, Error, Real};

/// A plant a board can run schedules on.
pub trait BoardPlant {
    /// States per sample.
    fn states(&self) -> usize;
    /// Inputs.
    fn inputs(&self) -> usize;
    /// Most samples of one trial.
    fn max_samples(&self) -> usize;
    /// Sets the plant up (a simulated plant: its parameters, initial
    /// state, sample period and noise). Validates everything first: on an
    /// error nothing changed.
    fn configure(&mut self, setup: &PlantSetup) -> Result<(), Error>;
    /// Whether [`Self::configure`] has succeeded.
    fn configured(&self) -> bool;
    /// Runs a validated schedule as trial `trial`, recording samples;
    /// returns how many.
    fn run<const K: usize>(&mut self, trial: u32, schedule: &Schedule<K>) -> Result<usize, Error>;
    /// Sample `index` of the last run.
    fn sample(&self, index: usize) -> Option<Sample>;
    /// Stops and forgets the last run's samples.
    fn abort(&mut self);
}

/// A model a simulated board can build from [`PlantSetup::params`].
pub trait BoardModel<T: Real, const N: usize, const R: usize>:
    ControlAffine<T, N, R> + Sized
{
    /// Builds and validates the model from its parameter list.
    fn from_params(params: &[f64]) -> Result<Self, Error>;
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

    fn run<const K: usize>(&mut self, trial: u32, schedule: &Schedule<K>) -> Result<usize, Error> {
        self.samples.clear();
        let plant = self.plant.as_mut().ok_or(Error::InvalidSettings {
            reason: "the plant is not set up",
        })?;
        let result = Plant::<N, K, S>::run(plant, trial as usize, schedule, &mut self.samples);
        if result.is_err() {
            self.samples.clear();
        }
        result.map(|()| self.samples.len())
    }

    fn sample(&self, index: usize) -> Option<Sample> {
        let t = *self.samples.times().get(index)?;
        Some(Sample::new(t, self.samples.states()[index].as_slice()))
    }

    fn abort(&mut self) {
        self.samples.clear();
    }
}

/// A remainder below this many ticks counts as none.
const REMAINDER_TOLERANCE: f64 = 1e-9;

/// The tick-driven simulated plant (the firmware's path): model `M` in
/// scalar `T`, `K` intervals, `S` samples, ticking every `tick` seconds with
/// `substeps` RK4 steps per tick. Every switch follows the executor's
/// rounding rule (a switch at `s` takes effect at tick `⌈s/T⌉`), but the
/// last tick stops at `tf`: whole ticks `k < ⌊tf/T⌋` as usual, the remainder
/// `tf − ⌊tf/T⌋ T` (if any) in RK4 steps of a `substeps`-th of it with that
/// tick's input, and the terminal sample is the state at `tf` (as a board
/// timestamps a measurement taken by a one-shot timer at the schedule's
/// end), so the host's [`mintime_core::learn::Measurement::validate`] accepts it.
/// Samples: the state at every `k`-th tick before `tf` (`k T` = the setup's
/// period), then the terminal one.
#[derive(Clone, Debug)]
pub struct TickedPlant<M, T: Real, const N: usize, const R: usize, const K: usize, const S: usize> {
    model: Option<M>,
    x0: SVector<T, N>,
    tick: f64,
    substeps: u32,
    executor: Option<Executor<T, R, K>>,
    /// Records every tick handed to it (`every = 1`): the decimation is
    /// done here, so that reconfiguring never rebuilds the recorder (a
    /// by-value `Recorder::new` of `S` samples costs a memcpy from an
    /// `S`-sample zero constant in flash).
    recorder: Recorder<T, N, S>,
    /// One sample every this many ticks.
    every: u32,
    terminal: Option<(f64, SVector<T, N>)>,
}

impl<M, T, const N: usize, const R: usize, const K: usize, const S: usize>
    TickedPlant<M, T, N, R, K, S>
where
    T: Real,
    M: BoardModel<T, N, R>,
{
    /// A plant ticking every `tick` seconds, `substeps ≥ 1` RK4 steps per
    /// tick, waiting for its [`PlantSetup`]. Needs `S ≥ 2`.
    pub fn new(tick: f64, substeps: u32) -> Result<Self, Error> {
        if !(tick.is_finite() && tick > 0.0) || substeps == 0 || S < 2 {
            return Err(Error::InvalidSettings {
                reason: "tick must be positive and finite, substeps at least 1, S at least 2",
            });
        }
        Ok(Self {
            model: None,
            x0: SVector::zeros(),
            tick,
            substeps,
            executor: None,
            recorder: Recorder::new(1)?,
            every: 1,
            terminal: None,
        })
    }

    /// The executor (for its state).
    pub fn executor(&self) -> Option<&Executor<T, R, K>> {
        self.executor.as_ref()
    }

    /// The tick (s).
    pub fn tick(&self) -> f64 {
        self.tick
    }
}

impl<M, T, const N: usize, const R: usize, const K: usize, const S: usize> BoardPlant
    for TickedPlant<M, T, N, R, K, S>
where
    T: Real,
    M: BoardModel<T, N, R>,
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
        let model = M::from_params(&setup.params)?;
        let x0 = state_of::<T, N>(&setup.x0)?;
        if setup.noise != 0.0 {
            return Err(Error::InvalidSettings {
                reason: "the ticked plant simulates no measurement noise",
            });
        }
        let every = libm::round(setup.period / self.tick);
        if !(every >= 1.0
            && every <= u32::MAX as f64
            && (every * self.tick - setup.period).abs() <= 1e-9 * setup.period)
        {
            return Err(Error::InvalidSettings {
                reason: "the sample period must be a whole number of ticks",
            });
        }
        let executor = Executor::new(self.tick, model.input_bounds())?;
        // The terminal sample is kept apart: the recorder holds S − 1.
        self.recorder.clear();
        self.every = every as u32;
        self.executor = Some(executor);
        self.model = Some(model);
        self.x0 = x0;
        self.terminal = None;
        Ok(())
    }

    fn configured(&self) -> bool {
        self.model.is_some()
    }

    fn run<const L: usize>(&mut self, _trial: u32, schedule: &Schedule<L>) -> Result<usize, Error> {
        self.recorder.clear();
        self.terminal = None;
        let (Some(model), Some(exec)) = (self.model.as_ref(), self.executor.as_mut()) else {
            return Err(Error::InvalidSettings {
                reason: "the plant is not set up",
            });
        };
        exec.load(schedule)?;
        exec.start()?;
        let tf = schedule.tf();
        // Whole ticks before tf (a tf within the tolerance above a
        // boundary ends on it), and the remainder.
        let end = exec.end_tick();
        let on_grid = switch_tick(tf, self.tick)? as f64 * self.tick;
        let whole = if (on_grid - tf).abs() <= REMAINDER_TOLERANCE * self.tick {
            end
        } else {
            end - 1
        };
        let remainder = tf - whole as f64 * self.tick;
        let h = T::c(self.tick / self.substeps as f64);
        let h_last = T::c(remainder / self.substeps as f64);
        let substeps = self.substeps;
        let recorder = &mut self.recorder;
        let capacity = S - 1;
        let every = self.every;
        let mut x = self.x0;
        let result = (|| {
            let mut record = |k: u32, x: &SVector<T, N>| -> Result<(), Error> {
                if !k.is_multiple_of(every) {
                    return Ok(());
                }
                recorder.on_tick(k, x)?;
                if recorder.samples().len() > capacity {
                    return Err(Error::Capacity {
                        what: "recorded samples",
                        capacity: S,
                    });
                }
                Ok(())
            };
            while exec.tick() < whole {
                record(exec.tick(), &x)?;
                let u = exec.next_input();
                let mut rhs = |x: &SVector<T, N>| model.dynamics(x, &u);
                for _ in 0..substeps {
                    x = rk4_step(&mut rhs, &x, h)?;
                }
            }
            if whole < end {
                // The last, partial tick: [whole T, tf).
                record(exec.tick(), &x)?;
                let u = exec.next_input();
                let mut rhs = |x: &SVector<T, N>| model.dynamics(x, &u);
                for _ in 0..substeps {
                    x = rk4_step(&mut rhs, &x, h_last)?;
                }
            }
            let _ = exec.next_input();
            debug_assert_eq!(exec.state(), ExecState::Finished);
            Ok(())
        })();
        match result {
            Ok(()) => {
                // Every recorded tick is before tf (ticks < whole ≤ tf/T).
                self.terminal = Some((tf, x));
                Ok(self.recorder.samples().len() + 1)
            }
            Err(e) => {
                exec.abort();
                self.recorder.clear();
                Err(e)
            }
        }
    }

    fn sample(&self, index: usize) -> Option<Sample> {
        let n = self.recorder.samples().len();
        let (t, x) = match index.cmp(&n) {
            core::cmp::Ordering::Less => {
                let (tick, x) = self.recorder.samples().get(index)?;
                (*tick as f64 * self.tick, x)
            }
            core::cmp::Ordering::Equal => {
                let (t, x) = self.terminal.as_ref()?;
                (*t, x)
            }
            core::cmp::Ordering::Greater => return None,
        };
        let mut s = Sample::new(t, &[]);
        for v in x.iter() {
            let _ = s.1.push(v.to_f64());
        }
        Some(s)
    }

    fn abort(&mut self) {
        if let Some(e) = self.executor.as_mut() {
            e.abort();
        }
        self.recorder.clear();
        self.terminal = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mintime_core::models::acrobot;
    use heapless::Vec;

    fn setup(period: f64, noise: f64) -> PlantSetup {
        PlantSetup {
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
        let n = board.run(5, &schedule).unwrap();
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
    fn ticked_plant_in_f32_follows_the_exact_one_within_the_quantisation() {
        // A schedule on the 1 ms grid: the ticked plant then switches at
        // the exact instants, and only the integration differs.
        let signed = [-0.409, 0.968, -0.965, 1.029, -1.027, 1.208, -1.375, 0.571];
        let schedule = Schedule::<32>::from_signed(&signed).unwrap();
        let mut exact = ExactPlant::<Acrobot<f64>, 4, 1, 1024>::new();
        exact.configure(&setup(0.01, 0.0)).unwrap();
        let n = exact.run(0, &schedule).unwrap();
        let mut ticked = TickedPlant::<Acrobot<f32>, f32, 4, 1, 32, 1024>::new(1e-3, 1).unwrap();
        assert!(
            ticked.configure(&setup(0.0105, 0.0)).is_err(),
            "off the tick grid"
        );
        assert!(ticked.configure(&setup(0.01, 1e-3)).is_err(), "noise");
        ticked.configure(&setup(0.01, 0.0)).unwrap();
        let m = ticked.run(0, &schedule).unwrap();
        assert_eq!(m, n);
        let (a, b) = (
            BoardPlant::sample(&exact, n - 1).unwrap(),
            BoardPlant::sample(&ticked, n - 1).unwrap(),
        );
        assert!((a.0 - b.0).abs() < 1e-9, "{} vs {}", a.0, b.0);
        for (x, y) in a.1.iter().zip(b.1.iter()) {
            assert!((x - y).abs() < 2e-3, "{a:?} vs {b:?}");
        }
        assert_eq!(
            ticked.executor().unwrap().state(),
            ExecState::Finished,
            "safe input after the end"
        );
        // Off the grid, the end is late by less than a tick.
        let off = Schedule::<32>::from_signed(&[-0.4093, 0.9676, -0.2]).unwrap();
        let m = ticked.run(0, &off).unwrap();
        let last = BoardPlant::sample(&ticked, m - 1).unwrap();
        assert!(last.0 >= off.tf() && last.0 < off.tf() + 1e-3, "{}", last.0);
    }
}
