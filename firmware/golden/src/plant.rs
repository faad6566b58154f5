//! The firmware's plant: [`EndPlant`], the core's ticked simulation with
//! the terminal state measured at the schedule's final time `tf`.
//!
//! The core's [`mintime_core::board::TickedPlant`] ends a run at the end
//! tick `⌈tf/T⌉` and reports its terminal sample at `⌈tf/T⌉ T`, late by up
//! to one tick; the host's learner refuses such a measurement
//! ([`mintime_core::learn::Measurement::validate`]: "the last sample is not
//! at the schedule's final time") unless `tf` falls on the tick grid.
//! `EndPlant` keeps the executor's rounding rule for every switch (a switch
//! at `s` takes effect at tick `⌈s/T⌉`) but stops the last tick at `tf`: the
//! whole ticks `k < ⌊tf/T⌋` are integrated as in `TickedPlant`, the
//! remainder `r = tf − ⌊tf/T⌋ T` (if any) by RK4 steps of `r / substeps`
//! with that tick's input, and the terminal sample is the state at `tf`
//! (as a board would timestamp a measurement taken by a one-shot timer at
//! the schedule's end). Samples: the state at every `k`-th tick before
//! `tf`, then the terminal one.

use nalgebra::SVector;

use mintime_core::board::executor::{switch_tick, ExecState, Executor, Recorder};
use mintime_core::board::plants::BoardModel;
use mintime_core::board::protocol::Sample;
use mintime_core::board::{BoardPlant, PlantSetup};
use mintime_core::integrate::rk4_step;
use mintime_core::{Error, Real, Schedule};

/// A remainder below this many ticks counts as none.
const REMAINDER_TOLERANCE: f64 = 1e-9;

/// The firmware's ticked plant, terminal sample at `tf` (module docs):
/// model `M` in scalar `T`, `K` intervals, `S` samples.
#[derive(Clone, Debug)]
pub struct EndPlant<M, T: Real, const N: usize, const R: usize, const K: usize, const S: usize> {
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
    EndPlant<M, T, N, R, K, S>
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
    for EndPlant<M, T, N, R, K, S>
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
        if setup.x0.len() != N {
            return Err(Error::InvalidSettings {
                reason: "the initial state has the wrong number of entries",
            });
        }
        mintime_core::error::check_finite(&setup.x0, "plant initial state")?;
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
        self.x0 = SVector::from_fn(|i, _| T::c(setup.x0[i]));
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
                if k % every != 0 {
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
