//! The real-time side of a board: a schedule executor that switches at the
//! exact instants on a hardware timer, a sampler that records the state at
//! the sample period, and the simulated plant that stands in for hardware.
//!
//! # Time
//!
//! A board counts time in ticks of its timer clock ([`Clock`], 25 MHz on
//! the MPS2-AN386: 40 ns). A trial starts at count 0 (the host's `Run`)
//! and lasts `tf`. A switching instant `s` (the end of an interval, from
//! the start of its input's sequence) is executed at count `round(s · hz)`,
//! within half a count of `s`; nothing is quantised to the control tick.
//!
//! # Tasks (their priorities are the firmware's, see `firmware/README.md`)
//!
//! - **switch** (highest): a one-shot timer fires at each switching
//!   instant; the handler applies the input that [`Executor::due`] holds
//!   (precomputed, so the write comes first), stamps the instant from the
//!   time base, and arms the timer for the next switch
//!   ([`Executor::applied`]). The last event, at `tf`, applies the safe
//!   input and ends the trial.
//! - **sample** (periodic at the sample period): [`Sampler`] reads the
//!   [`Sensors`] at `j · period` for every `j · period < tf`, then once at
//!   `tf` (the terminal sample).
//! - **plant** (periodic at the 1 ms control tick, simulated boards only):
//!   [`SimPlant::advance_to`] integrates the simulated plant up to the
//!   tick's instant.
//!
//! The executor reaches the actuator through [`Actuator`], the sampler the
//! state through [`Sensors`]: a physical board implements them with its
//! drivers, and the executor depends on no board. (They are traits of ours:
//! embedded-hal 1.0 has digital pins, PWM duty cycles and buses, but no
//! "set these input values, effective at this instant" nor "the state
//! vector at this instant", which is what a plant's actuator and
//! sensors are here.) [`SimActuator`] and
//! [`SimPlant`] are the simulated acrobot's halves (any [`ControlAffine`]
//! model in `f32`): the actuator queues each change with its executed
//! instant (lock-free, single producer, single consumer), and the plant
//! integrates by RK4 in `f32` with compensated summation, splitting its
//! steps exactly at those instants and at the sample instants.
//!
//! [`run_virtual`] (and [`crate::plants::VirtualPlant`] over it) runs the
//! same three tasks in a discrete-event loop
//! with zero latency: the host's tests and the golden vectors use it.

use heapless::spsc::{Consumer, Producer, Queue};
use heapless::Vec;
use nalgebra::SVector;

use mintime_core::integrate::rk4_increment;
use mintime_core::schedule::Schedule;
use mintime_core::{ControlAffine, Error, Level};

/// The closest two distinct switching instants may be (s): the switch
/// handler must have armed the next switch before it is due.
pub const MIN_SEPARATION_S: f64 = 10e-6;
/// The control tick of a simulated board (s): its plant steps at most
/// this far at a time, and a sample period must be at least this long.
pub const CONTROL_TICK_S: f64 = 1e-3;
/// Longest trial (s): counts stay below `2³¹` at up to 25 MHz.
pub const MAX_TRIAL_S: f64 = 85.0;

/// A board's timer clock.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Clock {
    hz: u32,
}

impl Clock {
    /// A clock of `hz` counts per second (at least 1 MHz).
    pub fn new(hz: u32) -> Result<Self, Error> {
        if hz < 1_000_000 {
            return Err(Error::InvalidSettings {
                reason: "the timer clock must be at least 1 MHz",
            });
        }
        Ok(Self { hz })
    }

    /// Counts per second.
    pub fn hz(&self) -> u32 {
        self.hz
    }

    /// The count nearest to `s` seconds (`0 ≤ s ≤ MAX_TRIAL_S`).
    pub fn counts(&self, s: f64) -> Result<u32, Error> {
        if !(s.is_finite() && s >= 0.0) {
            return Err(Error::InvalidSchedule {
                reason: "a switching instant is negative or not finite",
            });
        }
        if s > MAX_TRIAL_S {
            return Err(Error::InvalidSchedule {
                reason: "the schedule is longer than the board's longest trial (85 s)",
            });
        }
        Ok(libm::round(s * self.hz as f64) as u32)
    }

    /// Seconds of `counts`.
    pub fn seconds(&self, counts: u32) -> f64 {
        counts as f64 / self.hz as f64
    }

    /// `period` in counts, if it is a whole number of them and at least
    /// [`CONTROL_TICK_S`].
    pub fn period_counts(&self, period: f64) -> Result<u32, Error> {
        if !(period.is_finite() && period >= CONTROL_TICK_S * (1.0 - 1e-12)) {
            return Err(Error::InvalidSettings {
                reason: "the sample period must be at least the board's 1 ms control tick",
            });
        }
        if period > MAX_TRIAL_S {
            return Err(Error::InvalidSettings {
                reason: "the sample period is longer than the board's longest trial (85 s)",
            });
        }
        let exact = period * self.hz as f64;
        let counts = libm::round(exact);
        if (exact - counts).abs() > 1e-6 {
            return Err(Error::InvalidSettings {
                reason: "the sample period must be a whole number of the board's timer steps",
            });
        }
        Ok(counts as u32)
    }
}

/// Whether a board on `clock` can execute `schedule`'s switching instants
/// (every interval end of every input, the start and `tf`): a valid
/// schedule no longer than [`MAX_TRIAL_S`] whose distinct instants, at the
/// nearest count, are at least [`MIN_SEPARATION_S`] apart. The host checks
/// this before it sends a schedule; [`SwitchPlan::compile`] checks it too.
pub fn check_instants<const L: usize>(schedule: &Schedule<L>, clock: &Clock) -> Result<(), Error> {
    schedule.validate()?;
    let mut instants: Vec<u32, L> = Vec::new();
    for j in 0..schedule.inputs() {
        let mut s = 0.0;
        for arc in schedule.arcs_of(j) {
            s += arc.duration;
            // At most one instant per interval: `L` of them.
            let _ = instants.push(clock.counts(s)?);
        }
    }
    instants.sort_unstable();
    let min = clock.counts(MIN_SEPARATION_S)?;
    let mut previous = 0u32;
    for &at in &instants {
        if at != previous && at - previous < min {
            return Err(Error::InvalidSchedule {
                reason:
                    "two switching instants are closer than the board's minimum separation of 10 µs",
            });
        }
        previous = at;
    }
    if instants.last().is_some_and(|&end| end < min) {
        return Err(Error::InvalidSchedule {
            reason:
                "two switching instants are closer than the board's minimum separation of 10 µs",
        });
    }
    Ok(())
}

/// One change of the inputs: at count `at` (from the trial's start), the
/// inputs become `u`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Switch<const R: usize> {
    /// Count from the start of the trial.
    pub at: u32,
    /// Every input's value from then on.
    pub u: [f32; R],
}

/// A schedule compiled for the executor: the input at the start, every
/// change with its count, and the end.
#[derive(Clone, Debug, PartialEq)]
pub struct SwitchPlan<const R: usize, const K: usize> {
    start: [f32; R],
    switches: Vec<Switch<R>, K>,
    end: u32,
    tf: f64,
    safe: [f32; R],
}

impl<const R: usize, const K: usize> SwitchPlan<R, K> {
    /// Compiles `schedule` between the input bounds `lower`, `upper` for a
    /// timer `clock`. Refused (nothing kept): an invalid schedule, one
    /// with another number of inputs, more than `K` switches, one longer
    /// than [`MAX_TRIAL_S`], and distinct switching instants (the start and
    /// the end included) closer than [`MIN_SEPARATION_S`].
    pub fn compile<const L: usize>(
        schedule: &Schedule<L>,
        lower: [f32; R],
        upper: [f32; R],
        clock: &Clock,
    ) -> Result<Self, Error> {
        check_instants(schedule, clock)?;
        if schedule.inputs() != R {
            return Err(Error::InvalidSchedule {
                reason: "schedule and board have different numbers of inputs",
            });
        }
        let tf = schedule.tf();
        let end = clock.counts(tf)?;
        let mut start = [0f32; R];
        let mut safe = [0f32; R];
        for j in 0..R {
            safe[j] = 0.5 * (lower[j] + upper[j]);
            // An input without intervals holds the safe value.
            start[j] = match schedule.arcs_of(j).first() {
                Some(a) => a.level.pick(lower[j], upper[j]),
                None => safe[j],
            };
        }
        // Every change (input, level) with its count, merged in time order.
        let mut changes: Vec<(u32, u8, Level), K> = Vec::new();
        for j in 0..R {
            let arcs = schedule.arcs_of(j);
            let mut s = 0.0;
            for pair in arcs.windows(2) {
                s += pair[0].duration;
                let at = clock.counts(s)?;
                if at >= end {
                    break;
                }
                let change = (at, j as u8, pair[1].level);
                // Insertion keeps the order of equal counts (later wins).
                let i = changes
                    .iter()
                    .position(|c| c.0 > at)
                    .unwrap_or(changes.len());
                changes.insert(i, change).map_err(|_| Error::Capacity {
                    what: "executor switches",
                    capacity: K,
                })?;
            }
        }
        let mut switches: Vec<Switch<R>, K> = Vec::new();
        let mut u = start;
        for (at, j, level) in changes {
            let j = j as usize;
            u[j] = level.pick(lower[j], upper[j]);
            match switches.last_mut() {
                Some(last) if last.at == at => last.u = u,
                _ if at == 0 => start = u,
                _ => {
                    // `changes` is no longer than `K`.
                    let _ = switches.push(Switch { at, u });
                }
            }
        }
        // A change back to the level already held is no switch.
        let mut held = start;
        switches.retain(|s| {
            let keep = s.u != held;
            held = s.u;
            keep
        });
        Ok(Self {
            start,
            switches,
            end,
            tf,
            safe,
        })
    }

    /// The inputs at the start.
    pub fn start(&self) -> [f32; R] {
        self.start
    }

    /// Every switch in time order (the end not included).
    pub fn switches(&self) -> &[Switch<R>] {
        &self.switches
    }

    /// The count of `tf`.
    pub fn end(&self) -> u32 {
        self.end
    }

    /// The schedule's final time (s).
    pub fn tf(&self) -> f64 {
        self.tf
    }

    /// The input after the end (the midpoint of the bounds).
    pub fn safe(&self) -> [f32; R] {
        self.safe
    }
}

/// Where the executor is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExecState {
    /// A plan, not started: the board holds the safe input.
    Armed,
    /// Executing.
    Running,
    /// The end was applied: safe input.
    Finished,
}

/// What the switch handler does after an event.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Next {
    /// Arm the timer for this count (from the trial's start).
    At(u32),
    /// The end was applied: the trial's schedule is over.
    Finished,
}

/// The switch task's state: the plan, the next event, and what it
/// measured. Applying an input and stamping it is the handler's job (see
/// the module docs); this only tells it what and when.
#[derive(Clone, Debug)]
pub struct Executor<const R: usize, const K: usize> {
    plan: SwitchPlan<R, K>,
    next: usize,
    state: ExecState,
    /// Largest `|applied − scheduled|` (counts).
    late_max: u32,
    /// Events armed after they were due.
    misses: u32,
}

impl<const R: usize, const K: usize> Executor<R, K> {
    /// An executor armed with `plan`.
    pub fn new(plan: SwitchPlan<R, K>) -> Self {
        Self {
            plan,
            next: 0,
            state: ExecState::Armed,
            late_max: 0,
            misses: 0,
        }
    }

    /// The plan.
    pub fn plan(&self) -> &SwitchPlan<R, K> {
        &self.plan
    }

    /// Where the executor is.
    pub fn state(&self) -> ExecState {
        self.state
    }

    /// Starts: the inputs to apply at count 0 and the first event's count.
    pub fn start(&mut self) -> ([f32; R], u32) {
        self.state = ExecState::Running;
        self.next = 0;
        (self.plan.start, self.scheduled())
    }

    /// The count the next event is due at.
    pub fn scheduled(&self) -> u32 {
        self.plan
            .switches
            .get(self.next)
            .map_or(self.plan.end, |s| s.at)
    }

    /// Whether the next event is still more than `tolerance` counts ahead
    /// at count `now`: an interrupt this early is not its timer's expiry
    /// (a spurious or stale one), and applying the event then would switch
    /// a whole interval early. The handler re-arms and applies nothing.
    pub fn early(&self, now: u32, tolerance: u32) -> bool {
        self.state == ExecState::Running && self.scheduled() > now.saturating_add(tolerance)
    }

    /// The inputs the next event applies.
    pub fn due(&self) -> &[f32; R] {
        self.plan
            .switches
            .get(self.next)
            .map_or(&self.plan.safe, |s| &s.u)
    }

    /// The due inputs were applied at count `applied`: records how far
    /// from the scheduled count, and moves on. `armable` is the earliest count the handler can still
    /// arm the timer for; a next event due before it is a missed deadline
    /// (it is then armed for `armable`).
    pub fn applied(&mut self, applied: u32, armable: u32) -> Next {
        if self.state != ExecState::Running {
            return Next::Finished;
        }
        let scheduled = self.scheduled();
        // Early or late: a handler that arms the timer ahead by its
        // measured latency may land a count early.
        self.late_max = self.late_max.max(applied.abs_diff(scheduled));
        if self.next >= self.plan.switches.len() {
            self.state = ExecState::Finished;
            return Next::Finished;
        }
        self.next += 1;
        let at = self.scheduled();
        if at < armable {
            self.misses += 1;
            return Next::At(armable);
        }
        Next::At(at)
    }

    /// Largest distance of an applied event from its scheduled count.
    pub fn late_max(&self) -> u32 {
        self.late_max
    }

    /// Missed deadlines of the switch task.
    pub fn misses(&self) -> u32 {
        self.misses
    }
}

/// Drives the inputs: sets them at once (called from the switch handler
/// at the switching instant, `at` counts from the trial's start).
pub trait Actuator<const R: usize> {
    /// Applies `u`.
    fn apply(&mut self, u: &[f32; R], at: u32);
}

/// Measures the state at count `at` (the sample's instant).
pub trait Sensors<const N: usize> {
    /// The state at `at`.
    fn read(&mut self, at: u32) -> Result<[f32; N], Error>;
}

/// Records the samples of one trial: `x(j · period)` for every
/// `j · period < tf`, then `x(tf)`, into a buffer of `S` states.
#[derive(Clone, Debug)]
pub struct Sampler<const N: usize, const S: usize> {
    period: u32,
    end: u32,
    states: Vec<[f32; N], S>,
    done: bool,
    misses: u32,
}

impl<const N: usize, const S: usize> Default for Sampler<N, S> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize, const S: usize> Sampler<N, S> {
    /// An empty sampler.
    pub const fn new() -> Self {
        // All zero, so that a static sampler lives in `.bss`.
        Self {
            period: 0,
            end: 0,
            states: Vec::new(),
            done: false,
            misses: 0,
        }
    }

    /// Readies a trial ending at count `end` with samples every `period`
    /// counts; refused (nothing kept) if its samples do not fit.
    pub fn arm(&mut self, period: u32, end: u32) -> Result<(), Error> {
        let needed = (end as u64).div_ceil(period.max(1) as u64) + 1;
        if period == 0 || needed > S as u64 {
            return Err(Error::Capacity {
                what: "recorded samples",
                capacity: S,
            });
        }
        self.period = period;
        self.end = end;
        self.states.clear();
        self.done = false;
        self.misses = 0;
        Ok(())
    }

    /// The count of the next sample: `j · period` while that is before the
    /// end, then the end; `None` once the terminal sample is in.
    pub fn due(&self) -> Option<u32> {
        if self.done {
            return None;
        }
        let t = self.states.len() as u64 * self.period as u64;
        Some(if t < self.end as u64 {
            t as u32
        } else {
            self.end
        })
    }

    /// Takes the due sample from `sensors` (the sample task at the sample
    /// instant, or the end handler at `tf`).
    pub fn sample(&mut self, sensors: &mut impl Sensors<N>) -> Result<(), Error> {
        let Some(at) = self.due() else {
            return Ok(());
        };
        let x = sensors.read(at)?;
        self.states.push(x).map_err(|_| Error::Capacity {
            what: "recorded samples",
            capacity: S,
        })?;
        if at == self.end {
            self.done = true;
        }
        Ok(())
    }

    /// A sample was due and not taken in time (the firmware counts it).
    pub fn missed(&mut self) {
        self.misses += 1;
    }

    /// Missed deadlines of the sample task.
    pub fn misses(&self) -> u32 {
        self.misses
    }

    /// Whether the terminal sample is in.
    pub fn done(&self) -> bool {
        self.done
    }

    /// The states, the last one at `tf` once [`Self::done`].
    pub fn states(&self) -> &[[f32; N]] {
        &self.states
    }

    /// The sample period (counts).
    pub fn period(&self) -> u32 {
        self.period
    }

    /// Forgets the samples.
    pub fn clear(&mut self) {
        self.states.clear();
        self.done = false;
    }
}

/// Most input changes queued between the actuator and the simulated plant:
/// a whole schedule's (the plant may fall behind by a tick).
pub const EVENT_QUEUE: usize = 72;

/// The queue between [`SimActuator`] and [`SimPlant`].
pub type EventQueue<const R: usize> = Queue<Switch<R>, EVENT_QUEUE>;

/// The actuator half of a simulated plant: queues each change with its
/// executed instant.
pub struct SimActuator<'a, const R: usize> {
    events: Producer<'a, Switch<R>>,
    overflows: u32,
}

impl<'a, const R: usize> SimActuator<'a, R> {
    /// The actuator over the producer half of an [`EventQueue`].
    pub fn new(events: Producer<'a, Switch<R>>) -> Self {
        Self {
            events,
            overflows: 0,
        }
    }

    /// Changes lost to a full queue (a simulated plant that stopped).
    pub fn overflows(&self) -> u32 {
        self.overflows
    }
}

impl<const R: usize> Actuator<R> for SimActuator<'_, R> {
    fn apply(&mut self, u: &[f32; R], at: u32) {
        if self.events.enqueue(Switch { at, u: *u }).is_err() {
            self.overflows += 1;
        }
    }
}

/// The simulated plant: model `M` in `f32` from its initial state, the
/// inputs from the queued changes. RK4 steps of at most one control tick,
/// split exactly at every change and at every instant it is asked for;
/// the state is summed with Kahan compensation, so that rounding does not
/// accumulate over the thousands of steps of a trial.
pub struct SimPlant<'a, M, const N: usize, const R: usize> {
    model: M,
    clock: Clock,
    x: SVector<f32, N>,
    compensation: SVector<f32, N>,
    u: SVector<f32, R>,
    t: u32,
    max_step: u32,
    events: Consumer<'a, Switch<R>>,
    steps: u32,
}

impl<'a, M, const N: usize, const R: usize> SimPlant<'a, M, N, R>
where
    M: ControlAffine<f32, N, R>,
{
    /// The plant at `x0`, input `u0`, count 0, over the consumer half of an
    /// [`EventQueue`].
    pub fn new(
        model: M,
        clock: Clock,
        x0: [f32; N],
        u0: [f32; R],
        events: Consumer<'a, Switch<R>>,
    ) -> Result<Self, Error> {
        let max_step = clock.counts(CONTROL_TICK_S)?;
        Ok(Self {
            model,
            clock,
            x: SVector::from(x0),
            compensation: SVector::zeros(),
            u: SVector::from(u0),
            t: 0,
            max_step,
            events,
            steps: 0,
        })
    }

    /// Back to count 0 at `x0` with input `u0`; queued changes are dropped.
    pub fn reset(&mut self, x0: [f32; N], u0: [f32; R]) {
        while self.events.dequeue().is_some() {}
        self.x = SVector::from(x0);
        self.compensation = SVector::zeros();
        self.u = SVector::from(u0);
        self.t = 0;
        self.steps = 0;
    }

    /// The model.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// Replaces the model (a new plant setup).
    pub fn set_model(&mut self, model: M) {
        self.model = model;
    }

    /// Where the plant is (counts).
    pub fn time(&self) -> u32 {
        self.t
    }

    /// RK4 steps taken since the reset.
    pub fn steps(&self) -> u32 {
        self.steps
    }

    /// The state now.
    pub fn state(&self) -> [f32; N] {
        self.x.into()
    }

    fn step(&mut self, to: u32) -> Result<(), Error> {
        while self.t < to {
            let next = to.min(self.t.saturating_add(self.max_step));
            let h = (next - self.t) as f32 / self.clock.hz() as f32;
            let (model, u) = (&self.model, &self.u);
            let mut rhs = |x: &SVector<f32, N>| model.dynamics(x, u);
            let dx = rk4_increment(&mut rhs, &self.x, h)?;
            // Kahan: x + dx with the rounding error carried.
            let y = dx - self.compensation;
            let sum = self.x + y;
            self.compensation = (sum - self.x) - y;
            if !sum.iter().all(|v| v.is_finite()) {
                return Err(Error::NonFinite {
                    what: "simulated plant state",
                });
            }
            self.x = sum;
            self.t = next;
            self.steps += 1;
        }
        Ok(())
    }

    /// Integrates up to count `t`, applying every queued change due by
    /// then at its own instant. A `t` in the past is a no-op.
    pub fn advance_to(&mut self, t: u32) -> Result<(), Error> {
        while let Some(&event) = self.events.peek() {
            if event.at > t {
                break;
            }
            self.step(event.at)?;
            self.u = SVector::from(event.u);
            let _ = self.events.dequeue();
        }
        self.step(t)
    }
}

impl<M, const N: usize, const R: usize> Sensors<N> for SimPlant<'_, M, N, R>
where
    M: ControlAffine<f32, N, R>,
{
    fn read(&mut self, at: u32) -> Result<[f32; N], Error> {
        self.advance_to(at)?;
        if at < self.t {
            // Asked for the past: the plant cannot go back.
            return Err(Error::InvalidSettings {
                reason: "a sample was asked for after the plant passed its instant",
            });
        }
        Ok(self.state())
    }
}

/// What a trial measured about its own timing.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TrialTiming {
    /// Missed deadlines (switch, sample and plant tasks).
    pub deadline_misses: u32,
    /// Largest `|executed − scheduled|` switching instant (s).
    pub switch_error_max_s: f64,
    /// Largest busy time of the switch, sample and plant tasks within one
    /// control tick (s).
    pub tick_busy_max_s: f64,
}

/// Runs a plan on a simulated plant in a discrete-event loop with zero
/// latency: every event at its scheduled count, the tasks in the order the
/// firmware's priorities give them at equal counts (switch, then sample,
/// then plant). Used by the host's tests and the golden vectors.
pub fn run_virtual<M, const N: usize, const R: usize, const K: usize, const S: usize>(
    plan: &SwitchPlan<R, K>,
    model: M,
    clock: Clock,
    x0: [f32; N],
    period: u32,
    sampler: &mut Sampler<N, S>,
) -> Result<u32, Error>
where
    M: ControlAffine<f32, N, R>,
{
    let mut queue: EventQueue<R> = Queue::new();
    let (producer, consumer) = queue.split();
    let mut actuator = SimActuator::new(producer);
    let mut plant = SimPlant::new(model, clock, x0, plan.safe(), consumer)?;
    let mut executor = Executor::new(plan.clone());
    sampler.arm(period, plan.end())?;
    let tick = clock.counts(CONTROL_TICK_S)?;
    let (u0, mut switch_at) = executor.start();
    actuator.apply(&u0, 0);
    let mut switching = true;
    let mut next_tick = tick;
    while !sampler.done() {
        let sample_at = sampler.due().unwrap_or(u32::MAX);
        if switching && switch_at <= sample_at && switch_at <= next_tick {
            actuator.apply(&executor.due().clone(), switch_at);
            match executor.applied(switch_at, switch_at) {
                Next::At(at) => switch_at = at,
                Next::Finished => switching = false,
            }
        } else if sample_at <= next_tick && (sample_at < plan.end() || !switching) {
            sampler.sample(&mut plant)?;
        } else {
            plant.advance_to(next_tick)?;
            next_tick = next_tick.saturating_add(tick);
        }
    }
    Ok(plant.steps())
}

#[cfg(test)]
mod tests {
    use super::*;
    use mintime_core::models::{acrobot, Acrobot, AcrobotParams};

    const HZ: u32 = 25_000_000;

    fn clock() -> Clock {
        Clock::new(HZ).unwrap()
    }

    fn plan(signed: &[f64]) -> Result<SwitchPlan<1, 32>, Error> {
        let s = Schedule::<32>::from_signed(signed)?;
        SwitchPlan::compile(&s, [-3.0], [3.0], &clock())
    }

    #[test]
    fn switching_instants_are_the_nearest_counts() {
        let p = plan(&[0.25, -0.05, 0.4]).unwrap();
        assert_eq!(p.start(), [3.0]);
        assert_eq!(
            p.switches(),
            [
                Switch {
                    at: 6_250_000,
                    u: [-3.0]
                },
                Switch {
                    at: 7_500_000,
                    u: [3.0]
                }
            ]
        );
        assert_eq!(p.end(), 17_500_000);
        // Off the 40 ns grid: the nearest count.
        let p = plan(&[0.123_456_789, -1.0]).unwrap();
        assert_eq!(p.switches()[0].at, 3_086_420);
        assert!((clock().seconds(3_086_420) - 0.123_456_789).abs() <= 20e-9);
        // Equal levels back to back are no switch; two inputs merge.
        let p = plan(&[0.5, 0.25, -0.25]).unwrap();
        assert_eq!(p.switches().len(), 1);
        let two = Schedule::<32>::from_signed_inputs(&[&[0.5, -0.5], &[-0.5, 0.5]]).unwrap();
        let p = SwitchPlan::<2, 32>::compile(&two, [-1.0, -2.0], [1.0, 2.0], &clock()).unwrap();
        assert_eq!(p.start(), [1.0, -2.0]);
        assert_eq!(
            p.switches(),
            [Switch {
                at: 12_500_000,
                u: [-1.0, 2.0]
            }]
        );
    }

    #[test]
    fn unrepresentable_schedules_are_refused() {
        for (signed, why) in [
            (&[0.5, -5e-6, 0.5][..], "10 µs"),
            (&[0.5, -0.5, 4e-6][..], "10 µs"),
            (&[90.0][..], "85 s"),
        ] {
            let e = plan(signed).unwrap_err();
            assert!(e.to_string().contains(why), "{signed:?}: {e}");
        }
        let c = clock();
        assert!(c.period_counts(0.01).is_ok());
        assert_eq!(c.period_counts(0.0105), Ok(262_500));
        assert!(c.period_counts(0.01 + 1e-9).is_err(), "not whole counts");
        assert!(c.period_counts(5e-4).is_err(), "below the tick");
        assert!(c.period_counts(1e-300).is_err());
        assert!(c.period_counts(f64::NAN).is_err());
        assert!(Clock::new(1000).is_err());
    }

    #[test]
    fn the_executor_reports_lateness_and_misses() {
        let mut e = Executor::new(plan(&[0.25, -0.05, 0.4]).unwrap());
        let (u0, first) = e.start();
        assert_eq!((u0, first), ([3.0], 6_250_000));
        assert_eq!(e.due(), &[-3.0]);
        assert_eq!(e.applied(6_250_012, 6_250_030), Next::At(7_500_000));
        assert_eq!(e.applied(7_500_003, 7_500_010), Next::At(17_500_000));
        assert_eq!(e.due(), &[0.0], "the end applies the safe input");
        assert_eq!(e.applied(17_500_001, 0), Next::Finished);
        assert_eq!((e.late_max(), e.misses()), (12, 0));
        assert_eq!(e.state(), ExecState::Finished);
        // Armed too late for the next switch: a miss.
        let mut e = Executor::new(plan(&[0.25, -0.05, 0.4]).unwrap());
        e.start();
        assert_eq!(e.applied(6_250_000, 7_600_000), Next::At(7_600_000));
        assert_eq!(e.misses(), 1);
    }

    #[test]
    fn an_interrupt_before_the_next_event_is_early() {
        let mut e = Executor::new(plan(&[0.25, -0.05, 0.4]).unwrap());
        assert!(!e.early(0, 50), "not running: nothing is due");
        e.start();
        // The first switch is due at count 6,250,000.
        assert!(e.early(0, 50));
        assert!(e.early(6_249_949, 50));
        assert!(!e.early(6_249_950, 50), "within the lead");
        assert!(!e.early(6_250_100, 50), "late is not early");
        e.applied(6_250_000, 6_250_030);
        // Right after a switch, the next (count 7,500,000) is a whole
        // interval ahead: a second interrupt now is early.
        assert!(e.early(6_250_040, 50));
        e.applied(7_500_000, 7_500_030);
        e.applied(17_500_000, 0);
        assert!(!e.early(0, 50), "finished");
    }

    #[test]
    fn the_virtual_board_follows_the_f64_plant() {
        let params = AcrobotParams::paper_plant();
        let schedule = Schedule::<32>::from_signed(&acrobot::PAPER_LEARNED).unwrap();
        let plan = SwitchPlan::<1, 32>::compile(&schedule, [-3.0], [3.0], &clock()).unwrap();
        let mut sampler = Sampler::<4, 1024>::new();
        let period = clock().period_counts(0.01).unwrap();
        let model = Acrobot::<f32>::new(params).unwrap();
        run_virtual(&plan, model, clock(), [0.0; 4], period, &mut sampler).unwrap();
        assert_eq!(sampler.states().len(), 761);
        // The f64 reference: Dormand–Prince at tight tolerances.
        let f64_model = Acrobot::<f64>::new(params).unwrap();
        let tol = mintime_core::integrate::Tolerances {
            rtol: 1e-12,
            atol: 1e-12,
            ..Default::default()
        };
        let mut dopri = mintime_core::integrate::Integrator::new(
            tol,
            mintime_core::integrate::Sensitivity::Variational,
        )
        .unwrap();
        let reference = mintime_core::trajectory::simulate::<_, 4, 1, 32>(
            &f64_model,
            &acrobot::x0(),
            &schedule,
            &mut dopri,
        )
        .unwrap();
        let last = sampler.states().last().unwrap();
        let worst = (0..4)
            .map(|i| (last[i] as f64 - reference[i]).abs())
            .fold(0.0, f64::max);
        println!("f32 virtual board vs f64 plant at tf: {worst:.3e}");
        assert!(worst < 2e-5, "f32 board vs f64: {worst:e}");
    }

    /// The scale of the firmware's garbage test (`wire_client.py`): one
    /// count of switching jitter moves the samples by a few 1e-6, a switch
    /// delayed by a handler's 2 µs by far more than its 2e-5 bound.
    #[test]
    fn the_samples_tell_a_moved_switch() {
        let run = |shift: f64| {
            let mut signed = acrobot::PAPER_LEARNED;
            // Moves the second switch only.
            signed[1] += shift;
            signed[2] -= shift;
            let s = Schedule::<32>::from_signed(&signed).unwrap();
            let plan = SwitchPlan::<1, 32>::compile(&s, [-3.0], [3.0], &clock()).unwrap();
            let mut sampler = Sampler::<4, 1024>::new();
            let model = Acrobot::<f32>::new(AcrobotParams::paper_plant()).unwrap();
            let period = clock().period_counts(0.01).unwrap();
            run_virtual(&plan, model, clock(), [0.0; 4], period, &mut sampler).unwrap();
            sampler.states().to_vec()
        };
        let spread = |a: &[[f32; 4]], b: &[[f32; 4]]| {
            a.iter()
                .zip(b)
                .flat_map(|(x, y)| x.iter().zip(y).map(|(p, q)| (p - q).abs()))
                .fold(0.0f32, f32::max)
        };
        let base = run(0.0);
        let count = spread(&base, &run(40e-9));
        let handler = spread(&base, &run(2e-6));
        println!("one count: {count:.2e}; 2 µs: {handler:.2e}");
        assert!(count < 1e-5, "{count:e}");
        assert!(handler > 2e-5, "{handler:e}");
    }
}
