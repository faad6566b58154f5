//! The tick-driven schedule executor of a board, and its sample recorder.
//!
//! A timer ticks every `T` seconds. Tick `k` covers `[kT, (k+1)T)`: the
//! executor gives the input for it at `t = kT`, and the input is held over
//! the whole tick (zero-order hold).
//!
//! **Rounding rule.** A switching instant `s` (the end of an interval,
//! counted from the start of its input's sequence) takes effect at tick
//! `⌈s/T⌉`: the executed instant is `ŝ = ⌈s/T⌉ T ∈ [s, s + T)`, late by less
//! than one tick. An `s` within `10⁻⁹` ticks above a tick boundary counts
//! as on it (`0.3 / 0.1` is `2.9999999999999996` in floating point, and
//! `0.7 / 0.1` is `7.000000000000001`). The schedule ends at tick
//! `n = ⌈tf/T⌉`, so the executed final time `n T` is late by less than `T`
//! too. Each interval's executed duration differs from the exact one by
//! less than `T`; an interval shorter than a tick may vanish when both its
//! ends round to the same tick. The executed schedule is therefore the
//! exact one up to this quantisation: learning on a ticked board sees a
//! plant whose switching instants are on the tick grid. (The simulated
//! boards of the host's mock link switch at the exact instants instead, see
//! [`super::plants::ExactPlant`].)
//!
//! Before a valid schedule is loaded and started, after it ends, and after
//! [`Executor::abort`], the executor gives the *safe input* (by default the
//! midpoint of the bounds: zero torque for the acrobot). A schedule is
//! loaded only once it has validated whole; a refused load leaves none.
//!
//! [`Recorder`] keeps every `k`-th tick's state (the state at `t = jkT`,
//! before that tick's input is applied) and the terminal state at the end
//! tick, in a fixed-capacity buffer.

use heapless::Vec;
use nalgebra::SVector;

use mintime_core::schedule::Schedule;
use mintime_core::{Error, Level, Real};

/// A switch within this many ticks above a boundary counts as on it.
const TICK_TOLERANCE: f64 = 1e-9;

/// The tick at which an instant `s ≥ 0` takes effect: `⌈s/T⌉` (see the
/// module docs).
pub fn switch_tick(s: f64, period: f64) -> Result<u32, Error> {
    let ticks = libm::ceil(s / period - TICK_TOLERANCE).max(0.0);
    if !(ticks.is_finite() && ticks <= u32::MAX as f64) {
        return Err(Error::Capacity {
            what: "schedule ticks",
            capacity: u32::MAX as usize,
        });
    }
    Ok(ticks as u32)
}

/// Where an executor is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExecState {
    /// No valid schedule: safe input.
    Idle,
    /// A validated schedule, not started: safe input.
    Armed,
    /// Executing.
    Running,
    /// The schedule ended: safe input.
    Finished,
    /// Stopped by [`Executor::abort`]: safe input.
    Aborted,
}

/// Executes a schedule of up to `K` intervals on `R` inputs, tick by tick.
#[derive(Clone, Debug)]
pub struct Executor<T: Real, const R: usize, const K: usize> {
    period: f64,
    lower: SVector<T, R>,
    upper: SVector<T, R>,
    safe: SVector<T, R>,
    /// Per interval: its input, level, and the tick its end takes effect.
    arcs: Vec<(u8, Level, u32), K>,
    /// Per input: index of its current interval in `arcs`.
    cursor: [usize; R],
    end_tick: u32,
    tick: u32,
    state: ExecState,
}

impl<T: Real, const R: usize, const K: usize> Executor<T, R, K> {
    /// An executor ticking every `period` seconds between the input bounds
    /// `(lower, upper)`; the safe input is their midpoint.
    pub fn new(period: f64, bounds: (SVector<T, R>, SVector<T, R>)) -> Result<Self, Error> {
        if !(period.is_finite() && period > 0.0) {
            return Err(Error::InvalidSettings {
                reason: "tick period must be positive and finite",
            });
        }
        mintime_core::model::validate_bounds(&bounds)?;
        let safe = (bounds.0 + bounds.1) * T::c(0.5);
        Ok(Self {
            period,
            lower: bounds.0,
            upper: bounds.1,
            safe,
            arcs: Vec::new(),
            cursor: [0; R],
            end_tick: 0,
            tick: 0,
            state: ExecState::Idle,
        })
    }

    /// Sets another safe input (each entry within the bounds).
    pub fn with_safe_input(mut self, safe: SVector<T, R>) -> Result<Self, Error> {
        for j in 0..R {
            if !(safe[j].is_finite() && safe[j] >= self.lower[j] && safe[j] <= self.upper[j]) {
                return Err(Error::InvalidSettings {
                    reason: "the safe input must lie within the bounds",
                });
            }
        }
        self.safe = safe;
        Ok(self)
    }

    /// The tick period (s).
    pub fn period(&self) -> f64 {
        self.period
    }

    /// The safe input.
    pub fn safe_input(&self) -> SVector<T, R> {
        self.safe
    }

    /// Where the executor is.
    pub fn state(&self) -> ExecState {
        self.state
    }

    /// The next tick to execute.
    pub fn tick(&self) -> u32 {
        self.tick
    }

    /// The tick at which the loaded schedule ends, `⌈tf/T⌉`.
    pub fn end_tick(&self) -> u32 {
        self.end_tick
    }

    /// Validates `schedule` whole (at most `K` intervals) and, if it is usable, arms it; otherwise
    /// no schedule stays loaded (safe input) and the error is returned.
    pub fn load<const L: usize>(&mut self, schedule: &Schedule<L>) -> Result<(), Error> {
        self.arcs.clear();
        self.state = ExecState::Idle;
        self.tick = 0;
        self.end_tick = 0;
        schedule.validate()?;
        if schedule.inputs() != R {
            return Err(Error::InvalidSchedule {
                reason: "schedule and board have different numbers of inputs",
            });
        }
        let mut arcs: Vec<(u8, Level, u32), K> = Vec::new();
        for j in 0..R {
            let mut t = 0.0;
            for arc in schedule.arcs_of(j) {
                t += arc.duration;
                arcs.push((j as u8, arc.level, switch_tick(t, self.period)?))
                    .map_err(|_| Error::Capacity {
                        what: "executor intervals",
                        capacity: K,
                    })?;
            }
        }
        let end_tick = switch_tick(schedule.tf(), self.period)?;
        if end_tick == 0 {
            return Err(Error::InvalidSchedule {
                reason: "the schedule is shorter than one tick",
            });
        }
        self.arcs = arcs;
        self.end_tick = end_tick;
        self.state = ExecState::Armed;
        Ok(())
    }

    /// Starts the armed schedule at tick 0.
    pub fn start(&mut self) -> Result<(), Error> {
        if self.state != ExecState::Armed {
            return Err(Error::InvalidSettings {
                reason: "no armed schedule to start",
            });
        }
        self.tick = 0;
        let mut first = 0;
        for j in 0..R {
            self.cursor[j] = first;
            first += self.arcs.iter().filter(|a| a.0 as usize == j).count();
        }
        self.state = ExecState::Running;
        Ok(())
    }

    /// Stops at once and unloads the schedule: safe input from now on.
    pub fn abort(&mut self) {
        self.arcs.clear();
        self.state = ExecState::Aborted;
    }

    /// The input for the current tick, then advances to the next. Past the
    /// end tick the executor is [`ExecState::Finished`].
    pub fn next_input(&mut self) -> SVector<T, R> {
        if self.state != ExecState::Running {
            return self.safe;
        }
        let k = self.tick;
        if k >= self.end_tick {
            self.state = ExecState::Finished;
            return self.safe;
        }
        let mut u = self.safe;
        for j in 0..R {
            // Advance past the intervals of input j that have ended; past
            // its last one the input holds its last level.
            let mut c = self.cursor[j];
            while c + 1 < self.arcs.len() && self.arcs[c + 1].0 as usize == j && self.arcs[c].2 <= k
            {
                c += 1;
            }
            self.cursor[j] = c;
            u[j] = self.arcs[c].1.pick(self.lower[j], self.upper[j]);
        }
        self.tick += 1;
        u
    }
}

/// Records every `every`-th tick's state, and the terminal state, into a
/// buffer of `S` samples `(tick, x)`.
#[derive(Clone, Debug)]
pub struct Recorder<T: Real, const N: usize, const S: usize> {
    every: u32,
    samples: Vec<(u32, SVector<T, N>), S>,
}

impl<T: Real, const N: usize, const S: usize> Recorder<T, N, S> {
    /// A recorder keeping one tick in `every` (`≥ 1`).
    pub fn new(every: u32) -> Result<Self, Error> {
        if every == 0 {
            return Err(Error::InvalidSettings {
                reason: "the recorder must keep every k-th tick with k >= 1",
            });
        }
        Ok(Self {
            every,
            samples: Vec::new(),
        })
    }

    /// One sample every this many ticks.
    pub fn every(&self) -> u32 {
        self.every
    }

    /// Forgets every sample.
    pub fn clear(&mut self) {
        self.samples.clear();
    }

    fn push(&mut self, tick: u32, x: &SVector<T, N>) -> Result<(), Error> {
        self.samples.push((tick, *x)).map_err(|_| Error::Capacity {
            what: "recorded samples",
            capacity: S,
        })
    }

    /// The state at the start of `tick`: kept if `tick` is a multiple of
    /// `every`.
    pub fn on_tick(&mut self, tick: u32, x: &SVector<T, N>) -> Result<(), Error> {
        if tick.is_multiple_of(self.every) {
            self.push(tick, x)?;
        }
        Ok(())
    }

    /// The terminal state at the end tick (kept unless that tick was just
    /// recorded).
    pub fn finish(&mut self, tick: u32, x: &SVector<T, N>) -> Result<(), Error> {
        if self.samples.last().is_some_and(|s| s.0 == tick) {
            return Ok(());
        }
        self.push(tick, x)
    }

    /// The samples, `(tick, x)`.
    pub fn samples(&self) -> &[(u32, SVector<T, N>)] {
        &self.samples
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector1;

    fn executor(period: f64) -> Executor<f32, 1, 8> {
        Executor::new(period, (Vector1::new(-3.0), Vector1::new(3.0))).unwrap()
    }

    fn run(e: &mut Executor<f32, 1, 8>) -> std::vec::Vec<f32> {
        let mut out = std::vec::Vec::new();
        while e.state() == ExecState::Running {
            out.push(e.next_input()[0]);
        }
        out
    }

    #[test]
    fn switches_take_effect_at_the_ceiling_tick() {
        let mut e = executor(0.1);
        // Switches at 0.25 (→ tick 3), 0.3 (→ tick 3: on the boundary),
        // end at 0.7 (→ 7).
        let s = Schedule::<8>::from_signed(&[0.25, -0.05, 0.4]).unwrap();
        assert_eq!(e.next_input()[0], 0.0, "idle: safe input");
        e.load(&s).unwrap();
        assert_eq!(e.next_input()[0], 0.0, "armed: safe input");
        assert_eq!(e.end_tick(), 7);
        e.start().unwrap();
        let u = run(&mut e);
        // The 0.05 s interval falls between ticks and vanishes.
        assert_eq!(u, [3.0, 3.0, 3.0, 3.0, 3.0, 3.0, 3.0, 0.0]);
        assert_eq!(e.state(), ExecState::Finished);
        assert_eq!(e.next_input()[0], 0.0);

        let s = Schedule::<8>::from_signed(&[0.21, -0.3, 0.19]).unwrap();
        e.load(&s).unwrap();
        e.start().unwrap();
        // 0.21 → tick 3, 0.51 → tick 6, end 0.7 → 7.
        assert_eq!(run(&mut e), [3.0, 3.0, 3.0, -3.0, -3.0, -3.0, 3.0, 0.0]);
    }

    #[test]
    fn abort_refused_loads_and_start_rules() {
        let mut e = executor(0.01);
        assert!(e.start().is_err(), "nothing armed");
        let s = Schedule::<8>::from_signed(&[-1.0, 1.0]).unwrap();
        e.load(&s).unwrap();
        e.start().unwrap();
        assert_eq!(e.next_input()[0], -3.0);
        e.abort();
        assert_eq!(e.state(), ExecState::Aborted);
        assert_eq!(e.next_input()[0], 0.0);
        assert!(e.start().is_err(), "an aborted schedule is unloaded");
        // A refused load leaves no schedule.
        e.load(&s).unwrap();
        let two = Schedule::<8>::from_signed_inputs(&[&[1.0], &[1.0]]).unwrap();
        assert!(e.load(&two).is_err());
        assert_eq!(e.state(), ExecState::Idle);
        assert!(e.start().is_err());
        let tiny = Schedule::<8>::from_signed(&[1e-12]).unwrap();
        assert!(e.load(&tiny).is_err());
        assert!(executor(0.01).with_safe_input(Vector1::new(4.0)).is_err());
        assert!(switch_tick(1e300, 1e-3).is_err());
        assert!(Executor::<f64, 1, 8>::new(0.0, (Vector1::new(-1.0), Vector1::new(1.0))).is_err());
    }

    #[test]
    fn recorder_keeps_every_kth_tick_and_the_end() {
        let mut r = Recorder::<f64, 1, 4>::new(3).unwrap();
        for k in 0..8 {
            r.on_tick(k, &Vector1::new(k as f64)).unwrap();
        }
        r.finish(8, &Vector1::new(8.0)).unwrap();
        let ticks: std::vec::Vec<u32> = r.samples().iter().map(|s| s.0).collect();
        assert_eq!(ticks, [0, 3, 6, 8]);
        assert!(matches!(
            r.finish(9, &Vector1::new(0.0)),
            Err(Error::Capacity { .. })
        ));
        assert!(Recorder::<f64, 1, 4>::new(0).is_err());
    }
}
