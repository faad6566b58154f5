//! The real-time trial: the board crate's executor, sampler and simulated
//! acrobot ([`mintime_board::realtime`]) on the AN386's timers, and the
//! protocol task that serves the host.
//!
//! Ownership of a trial's state changes hands through [`PHASE`]:
//!
//! - `IDLE`: the protocol task owns everything (it runs at the lowest
//!   priority, so no other task is active while it does).
//! - `RUNNING`: the switch task owns [`SWITCH`]; the sample, plant and end
//!   tasks own [`SAMPLE`]. The protocol task only reads [`PHASE`].
//! - `DONE`: the end task has stopped the timers; the protocol task owns
//!   everything again and reports the trial.
//!
//! The switch task reads the time base at entry: that is the instant the
//! input changes (the simulated actuator queues it with that stamp), and
//! its difference from the scheduled count is the switching error. It then
//! arms the one-shot timer for the next instant (`VALUE` = what is left),
//! early by its own latency (from the armed expiry to the entry stamp, 29
//! counts under QEMU), which it measures at every switch and at start-up.
//! The sample task takes `x(j · period)`, the plant task advances the
//! simulated plant to each 1 ms tick, and the end task takes `x(tf)`.
//! Every task adds its own run time (less what preempted it) to the tick's
//! busy time; a task whose timer expired again before it finished counts
//! a missed deadline.

use core::mem::MaybeUninit;
use core::sync::atomic::{AtomicBool, AtomicU32, AtomicU8, Ordering};

use cortex_m::peripheral::{scb::SystemHandler, syst::SystClkSource, NVIC, SCB, SYST};
use mintime_board::model::{HeldModel, RealtimeModel};
use mintime_board::plants::{acrobot_param_list, sample_of, RealtimeSetup};
use mintime_board::protocol::{PlantSetup, Sample, Timing, MAX_MODEL_BYTES};
use mintime_board::realtime::{
    Actuator, Clock, EventQueue, Executor, Next, Sampler, SimActuator, SimPlant, CONTROL_TICK_S,
};
use mintime_board::{BoardPlant, TrialReport};
use mintime_core::models::AcrobotParams;
use mintime_core::{Error, Schedule};

use crate::hw::{self, Irq, CLOCK_HZ, TIMER0, TIMER1};
use crate::{Static, INTERVALS, SAMPLES};

const IDLE: u8 = 0;
const RUNNING: u8 = 1;
const DONE: u8 = 2;

/// Where the trial is (see the module docs).
pub static PHASE: AtomicU8 = AtomicU8::new(IDLE);

/// The board's plant model: the acrobot, or the compiled model the host
/// sent, which [`RtPlant`] holds (hence `'static`: see
/// [`RtPlant::hold_model`]).
pub type Model = RealtimeModel<'static, 4, 1>;

/// The switch task's state.
pub struct SwitchState {
    executor: Option<Executor<1, INTERVALS>>,
    actuator: Option<SimActuator<'static, 1>>,
    t0: u32,
    /// The count (from `t0`) the timer was armed to expire at.
    fire_at: u32,
    /// Counts from the armed expiry to the stamp at the task's entry (the
    /// arming's read-to-write gap, interrupt entry and the prologue),
    /// measured at every switch: the timer is armed this much early, so
    /// the stamp lands on the scheduled count.
    lead: u32,
}

/// The sample, plant and end tasks' state.
pub struct SampleState {
    sampler: Sampler<4, SAMPLES>,
    t0: u32,
    tick: u32,
    /// Busy counts of these tasks in the current tick.
    window: u32,
    /// The switch task's `busy` when the window opened.
    window_switch: u32,
    window_max: u32,
    misses: u32,
    /// Whether a task failed ([`TRIAL_ERROR`] says why).
    failed: bool,
    /// The count of `tf`: the end task's sample.
    end: u32,
}

/// Owned by the switch task while a trial runs.
pub static SWITCH: Static<SwitchState> = Static::new(SwitchState {
    executor: None,
    actuator: None,
    t0: 0,
    fire_at: 0,
    lead: 0,
});

/// Owned by the sample, plant and end tasks while a trial runs.
pub static SAMPLE: Static<SampleState> = Static::new(SampleState {
    sampler: Sampler::new(),
    t0: 0,
    tick: 0,
    window: 0,
    window_switch: 0,
    window_max: 0,
    misses: 0,
    failed: false,
    end: 0,
});

/// Why a task failed; owned with [`SAMPLE`]. Apart from it because its
/// `None` is not all-zero bytes, which would put the 64 KiB sampler into
/// `.data` (flash and a copy at boot) instead of `.bss`.
static TRIAL_ERROR: Static<Option<Error>> = Static::new(None);

/// The simulated plant, owned with [`SAMPLE`]. Apart from it, and
/// uninitialised until [`RtPlant::take`] writes it ([`PLANT_READY`]), for
/// the same reason as [`TRIAL_ERROR`]: an `Option` of it has a `None` that
/// is not all-zero bytes.
static PLANT: Static<MaybeUninit<SimPlant<'static, Model, 4, 1>>> =
    Static::new(MaybeUninit::uninit());
/// Whether [`PLANT`] has been written.
static PLANT_READY: AtomicBool = AtomicBool::new(false);

/// The simulated plant, once [`RtPlant::take`] has made it.
///
/// # Safety
/// The caller owns [`SAMPLE`] (and so the plant), and holds no other
/// reference to it.
unsafe fn plant() -> Option<&'static mut SimPlant<'static, Model, 4, 1>> {
    if PLANT_READY.load(Ordering::Acquire) {
        // SAFETY: written before `PLANT_READY` was set; owned by the caller.
        Some(unsafe { PLANT.get().assume_init_mut() })
    } else {
        None
    }
}

/// Records the first failure of a trial.
fn set_error(s: &mut SampleState, e: Error) {
    if !s.failed {
        s.failed = true;
        // SAFETY: owned with `SAMPLE` (the caller holds it).
        unsafe { *TRIAL_ERROR.get() = Some(e) };
    }
}

static EVENTS: Static<EventQueue<1>> = Static::new(EventQueue::new());

/// Counts the switch task needs from reading the time base to writing the
/// timer (a next instant closer than this is a missed deadline).
const ARM_MARGIN: u32 = 25;
/// A measured lead above this many counts (2 µs) is not latency but a
/// late task (it is not learned; the calibrated one is 29 under QEMU).
const LEAD_MAX: u32 = 50;

/// Runs `f` with the UART and protocol interrupts masked (BASEPRI at
/// [`hw::PRIO_UART`]); the switch and sample tasks stay unmasked.
fn critical_below_sample(f: impl FnOnce()) {
    let previous = cortex_m::register::basepri::read();
    // Raising BASEPRI only defers the UART and protocol handlers.
    cortex_m::register::basepri_max::write(hw::PRIO_UART);
    f();
    // SAFETY: restores the caller's mask.
    unsafe { cortex_m::register::basepri::write(previous) };
}

/// Arms timer 0 to expire `lead` counts before count `at` of the trial.
/// Never inlined: the switch task, the start of a trial and the
/// calibration all arm through these same instructions, so the gap from
/// reading the time base to writing the timer, which the lead measures,
/// is the same wherever the timer was armed.
#[inline(never)]
fn arm(s: &mut SwitchState, at: u32) {
    let target = at.saturating_sub(s.lead);
    let now = hw::now().wrapping_sub(s.t0);
    let delta = target.saturating_sub(now).max(1);
    s.fire_at = now.wrapping_add(delta);
    TIMER0.fire_in(delta);
}

/// Time base counts spent in the switch task since the trial started
/// (wrapping); written by the switch task only, read by the sample tasks.
static SWITCH_BUSY: AtomicU32 = AtomicU32::new(0);

fn busy_switch() -> u32 {
    SWITCH_BUSY.load(Ordering::Relaxed)
}

/// The switch task (APB timer 0, priority [`hw::PRIO_SWITCH`]).
///
/// # Safety
/// The vector table's entry: only the NVIC calls it, as this interrupt.
pub unsafe extern "C" fn switch_task() {
    let entry = hw::now();
    TIMER0.clear();
    // SAFETY: the switch task owns `SWITCH` while the trial runs, and is
    // the only task at its priority.
    let s = unsafe { SWITCH.get() };
    let applied = entry.wrapping_sub(s.t0);
    let lead = applied.wrapping_sub(s.fire_at);
    if lead <= LEAD_MAX {
        s.lead = lead;
    }
    let (Some(executor), Some(actuator)) = (s.executor.as_mut(), s.actuator.as_mut()) else {
        return;
    };
    // An interrupt well before the armed instant is not the timer's expiry
    // (a stale or spurious one; its lead above is far past `LEAD_MAX`, so
    // not learned): applying the event now would switch a whole interval
    // early. Arm again and apply nothing.
    if executor.early(applied, LEAD_MAX) {
        let at = executor.scheduled();
        arm(s, at);
    } else {
        actuator.apply(executor.due(), applied);
        let now = hw::now().wrapping_sub(s.t0);
        match executor.applied(applied, now + ARM_MARGIN) {
            Next::At(at) => arm(s, at),
            Next::Finished => {
                TIMER0.stop();
                NVIC::pend(Irq::End);
            }
        }
    }
    // The only writer: a load and a store are enough.
    SWITCH_BUSY.store(
        busy_switch().wrapping_add(hw::now().wrapping_sub(entry)),
        Ordering::Relaxed,
    );
}

/// Runs `f` as a task of the sample priority: adds its run time (less the
/// switch task's) to the tick's busy time.
fn sample_priority(f: impl FnOnce(&mut SampleState)) {
    let entry = hw::now();
    let switch_before = busy_switch();
    // SAFETY: the sample, plant and end tasks own `SAMPLE` while the trial
    // runs and share one priority, so they never preempt each other.
    let s = unsafe { SAMPLE.get() };
    f(s);
    let own = hw::now()
        .wrapping_sub(entry)
        .wrapping_sub(busy_switch().wrapping_sub(switch_before));
    s.window = s.window.wrapping_add(own);
}

fn fail(s: &mut SampleState, e: Error) {
    set_error(s, e);
    NVIC::pend(Irq::End);
}

/// The sample task (APB timer 1, priority [`hw::PRIO_SAMPLE`]).
///
/// # Safety
/// The vector table's entry: only the NVIC calls it, as this interrupt.
pub unsafe extern "C" fn sample_task() {
    TIMER1.clear();
    if PHASE.load(Ordering::Acquire) != RUNNING {
        return;
    }
    sample_priority(|s| {
        // SAFETY: this task owns `SAMPLE`, and with it the plant.
        let Some(plant) = (unsafe { plant() }) else {
            return;
        };
        // The terminal sample is the end task's; a sample not yet due (the
        // timer's first expiry) waits for the next.
        let now = hw::now().wrapping_sub(s.t0);
        match s.sampler.due() {
            Some(at) if at != s.end && at <= now => {}
            _ => return,
        }
        if let Err(e) = s.sampler.sample(plant) {
            fail(s, e);
        }
        if TIMER1.expired() {
            s.misses += 1;
        }
    });
}

/// The plant task (SysTick, priority [`hw::PRIO_SAMPLE`]).
#[cortex_m_rt::exception]
fn SysTick() {
    if PHASE.load(Ordering::Acquire) != RUNNING {
        return;
    }
    sample_priority(|s| {
        // The tick closes the last window.
        let switch_now = busy_switch();
        let window = s
            .window
            .wrapping_add(switch_now.wrapping_sub(s.window_switch));
        s.window_max = s.window_max.max(window);
        s.window = 0;
        s.window_switch = switch_now;
        // SAFETY: this task owns `SAMPLE`, and with it the plant.
        let Some(plant) = (unsafe { plant() }) else {
            return;
        };
        // The last tick boundary that is not in the future (the plant
        // never runs ahead of the inputs it has been given), and not past
        // the next sample (a late sample task still gets its instant).
        let now = hw::now().wrapping_sub(s.t0);
        let due = s.sampler.due().unwrap_or(u32::MAX);
        let target = (now - now % s.tick.max(1)).min(due);
        if let Err(e) = plant.advance_to(target) {
            fail(s, e);
        }
        if SCB::is_pendst_pending() {
            s.misses += 1;
        }
    });
}

/// The end task (software interrupt, priority [`hw::PRIO_SAMPLE`]),
/// pended by the switch task at `tf` or by a failed task.
///
/// # Safety
/// The vector table's entry: only the NVIC calls it, as this interrupt.
pub unsafe extern "C" fn end_task() {
    if PHASE.load(Ordering::Acquire) != RUNNING {
        return;
    }
    sample_priority(|s| {
        if !s.failed {
            // SAFETY: this task owns `SAMPLE`, and with it the plant.
            if let Some(plant) = unsafe { plant() } {
                // Samples still due before tf were missed.
                let mut result = Ok(());
                while result.is_ok() && !s.sampler.done() && s.sampler.due() != Some(s.end) {
                    s.misses += 1;
                    result = s.sampler.sample(plant);
                }
                if let Err(e) = result.and_then(|()| s.sampler.sample(plant)) {
                    set_error(s, e);
                }
            }
        }
    });
    stop_timers();
    PHASE.store(DONE, Ordering::Release);
    NVIC::pend(Irq::Protocol);
}

fn stop_timers() {
    TIMER0.stop();
    TIMER1.stop();
    // SAFETY: SysTick belongs to the trial; stealing its registers to stop
    // it is a single write.
    unsafe {
        let mut syst = cortex_m::Peripherals::steal().SYST;
        syst.disable_counter();
        syst.disable_interrupt();
    }
    NVIC::unpend(Irq::Timer0);
    NVIC::unpend(Irq::Timer1);
    SCB::clear_pendst();
}

/// Sets the priorities and unmasks the trial's and the UART's interrupts,
/// and starts the time base. Call once at start-up.
pub fn init(nvic: &mut NVIC, scb: &mut SCB) {
    hw::start_time_base();
    stop_timers();
    // SAFETY: priorities are set before the interrupts are unmasked; the
    // plan is in `hw`'s docs.
    unsafe {
        nvic.set_priority(Irq::Timer0, hw::PRIO_SWITCH);
        nvic.set_priority(Irq::Timer1, hw::PRIO_SAMPLE);
        nvic.set_priority(Irq::End, hw::PRIO_SAMPLE);
        scb.set_priority(SystemHandler::SysTick, hw::PRIO_SAMPLE);
        nvic.set_priority(Irq::Uart0Rx, hw::PRIO_UART);
        nvic.set_priority(Irq::Uart0Tx, hw::PRIO_UART);
        nvic.set_priority(Irq::Protocol, hw::PRIO_PROTOCOL);
        for irq in [
            Irq::Timer0,
            Irq::Timer1,
            Irq::End,
            Irq::Uart0Rx,
            Irq::Uart0Tx,
            Irq::Protocol,
        ] {
            NVIC::unmask(irq);
        }
    }
    // Measure the switch task's lead: shots with no trial.
    for _ in 0..4 {
        // SAFETY: no trial runs: the switch task touches only its timing
        // fields, and each shot has expired before the next is armed.
        let s = unsafe { SWITCH.get() };
        s.t0 = hw::now();
        TIMER0.start_one_shot();
        arm(s, 2_000);
        let start = hw::now();
        while hw::now().wrapping_sub(start) < 4_000 {
            core::hint::spin_loop();
        }
    }
}

/// The board's plant: the simulated acrobot, or a model file's compiled
/// model, driven by the real-time tasks on the AN386's timers. One per
/// image ([`RtPlant::take`]), in the board's static.
pub struct RtPlant {
    setup: RealtimeSetup<4, 1>,
    tf: f64,
}

/// The compiled model the host sent, once [`HELD_READY`]: owned by the
/// protocol task, borrowed by the plant task's model while a trial runs,
/// replaced only by [`BoardPlant::hold_model`] (the trial stopped, the
/// plant's model no longer borrowing it). A static of its own, not a field
/// of [`RtPlant`]: the board is built on the stack at start-up, and this
/// would be half of it.
static HELD: Static<MaybeUninit<HeldModel>> = Static::new(MaybeUninit::uninit());
/// Whether [`HELD`] holds a model.
static HELD_READY: AtomicBool = AtomicBool::new(false);

/// The compiled model the board holds, if any.
fn held() -> Option<&'static HeldModel> {
    if HELD_READY.load(Ordering::Acquire) {
        // SAFETY: written before `HELD_READY` was set, and rewritten only
        // by `hold_model` in the protocol task (the caller's, or the plant
        // task's while a trial runs, during which nothing rewrites it).
        Some(unsafe { HELD.get().assume_init_ref() })
    } else {
        None
    }
}

/// The acrobot of the paper's plant: what the plant task's model is
/// before the first trial and whenever the held model is replaced.
fn idle_model() -> Result<Model, Error> {
    RealtimeModel::acrobot(&acrobot_param_list(&AcrobotParams::paper_plant()))
}

impl RtPlant {
    /// The plant; `None` the second time (it owns the trial statics).
    pub fn take() -> Option<Self> {
        static TAKEN: core::sync::atomic::AtomicBool = core::sync::atomic::AtomicBool::new(false);
        if TAKEN.swap(true, Ordering::AcqRel) {
            return None;
        }
        let clock = Clock::new(CLOCK_HZ).ok()?;
        // SAFETY: `TAKEN` makes this the only split; no trial runs yet.
        let (producer, consumer) = unsafe { EVENTS.get() }.split();
        let plant = SimPlant::new(idle_model().ok()?, clock, [0.0; 4], [0.0], consumer).ok()?;
        // SAFETY: no trial runs yet: the protocol side owns the statics.
        unsafe {
            SWITCH.get().actuator = Some(SimActuator::new(producer));
            PLANT.get().write(plant);
            PLANT_READY.store(true, Ordering::Release);
        }
        Some(Self {
            setup: RealtimeSetup::new(clock),
            tf: 0.0,
        })
    }

    fn stop(&mut self) {
        stop_timers();
        NVIC::unpend(Irq::End);
        PHASE.store(IDLE, Ordering::Release);
    }
}

impl BoardPlant for RtPlant {
    fn states(&self) -> usize {
        4
    }

    fn inputs(&self) -> usize {
        1
    }

    fn max_samples(&self) -> usize {
        SAMPLES
    }

    fn clock_hz(&self) -> u32 {
        CLOCK_HZ
    }

    fn configure(&mut self, setup: &PlantSetup) -> Result<(), Error> {
        if PHASE.load(Ordering::Acquire) == RUNNING {
            return Err(Error::InvalidSettings {
                reason: "a trial is running",
            });
        }
        self.setup.configure(setup, held())
    }

    fn configured(&self) -> bool {
        self.setup.configured()
    }

    fn max_model_bytes(&self) -> usize {
        MAX_MODEL_BYTES
    }

    fn hold_model(&mut self, model: HeldModel) -> Result<(), Error> {
        model.fits(4, 1)?;
        self.abort();
        let idle = idle_model()?;
        // SAFETY: `abort` stopped the trial: the protocol task (this one)
        // owns the statics, the plant with them.
        if let Some(plant) = unsafe { plant() } {
            // The plant task's model stops borrowing the held model
            // before it is replaced.
            plant.set_model(idle);
        }
        self.setup.clear();
        HELD_READY.store(false, Ordering::Release);
        // SAFETY: the protocol task owns `HELD`, and nothing borrows it:
        // the trial is stopped and the plant's model is the acrobot. The
        // old model needs no drop (plain data).
        unsafe { HELD.get().write(model) };
        HELD_READY.store(true, Ordering::Release);
        Ok(())
    }

    fn check<const K: usize>(&self, schedule: &Schedule<K>) -> Result<(), Error> {
        self.setup.check::<INTERVALS, K>(schedule)
    }

    fn start<const K: usize>(&mut self, _trial: u32, schedule: &Schedule<K>) -> Result<(), Error> {
        self.stop();
        let plan = self.setup.plan::<INTERVALS, K>(schedule)?;
        let model = self.setup.model(held())?;
        let clock = self.setup.clock();
        let tick = clock.counts(CONTROL_TICK_S)?;
        // SAFETY: `stop` left the phase IDLE with every trial timer off:
        // the protocol task (this one) owns the statics.
        let (sw, sa) = unsafe { (SWITCH.get(), SAMPLE.get()) };
        sa.sampler.arm(self.setup.period_counts(), plan.end())?;
        self.tf = plan.tf();
        // SAFETY: as for `sa`.
        let Some(plant) = (unsafe { plant() }) else {
            return Err(Error::InvalidSettings {
                reason: "the simulated plant is missing",
            });
        };
        plant.set_model(model);
        plant.reset(self.setup.x0(), plan.safe());
        sa.end = plan.end();
        sa.tick = tick;
        sa.window = 0;
        sa.window_max = 0;
        sa.misses = 0;
        sa.failed = false;
        // SAFETY: as for `sa`.
        unsafe { *TRIAL_ERROR.get() = None };
        // The sample at t = 0.
        sa.sampler.sample(plant)?;
        let mut executor = Executor::new(plan);
        let (u0, first) = executor.start();
        sw.executor = Some(executor);
        SWITCH_BUSY.store(0, Ordering::Relaxed);
        sa.window_switch = 0;
        if sw.actuator.is_none() {
            return Err(Error::InvalidSettings {
                reason: "the actuator is missing",
            });
        }
        // SAFETY: SysTick belongs to the trial.
        let mut syst: SYST = unsafe { cortex_m::Peripherals::steal().SYST };
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(tick - 1);
        syst.clear_current();
        PHASE.store(RUNNING, Ordering::Release);
        // Count 0 of the trial: the first input, then the timers. A UART
        // interrupt between reading t0 and arming the first switch would
        // make that switch late and its measured lead wrong, so the UART
        // and the protocol are masked here (BASEPRI at the UART's
        // priority); the switch and sample tasks are not, and none of
        // this trial's runs yet.
        critical_below_sample(|| {
            let t0 = hw::now();
            sw.t0 = t0;
            sa.t0 = t0;
            if let Some(actuator) = sw.actuator.as_mut() {
                actuator.apply(&u0, 0);
            }
            TIMER0.start_one_shot();
            arm(sw, first);
            TIMER1.start_periodic(self.setup.period_counts());
            syst.enable_interrupt();
            syst.enable_counter();
        });
        Ok(())
    }

    fn poll(&mut self) -> Option<Result<TrialReport, Error>> {
        if PHASE.load(Ordering::Acquire) != DONE {
            return None;
        }
        PHASE.store(IDLE, Ordering::Release);
        // SAFETY: DONE: the timers are off, the protocol task owns the
        // statics.
        let (sw, sa) = unsafe { (SWITCH.get(), SAMPLE.get()) };
        let executor = sw.executor.take()?;
        let clock = self.setup.clock();
        if sa.failed {
            sa.sampler.clear();
            // SAFETY: as for `sa`.
            let e = unsafe { TRIAL_ERROR.get() }.take();
            return Some(Err(e.unwrap_or(Error::InvalidSettings {
                reason: "a real-time task failed",
            })));
        }
        if !sa.sampler.done() {
            return Some(Err(Error::InvalidSettings {
                reason: "the trial ended without its terminal sample",
            }));
        }
        Some(Ok(TrialReport {
            samples: sa.sampler.states().len(),
            timing: Timing {
                deadline_misses: executor.misses() + sa.misses,
                switch_error_max_s: clock.seconds(executor.late_max()),
                tick_busy_max_s: clock.seconds(sa.window_max),
            },
        }))
    }

    fn sample(&self, index: usize) -> Option<Sample> {
        if PHASE.load(Ordering::Acquire) == RUNNING {
            return None;
        }
        // SAFETY: no trial runs: the protocol task owns the statics.
        let sa = unsafe { SAMPLE.get() };
        sample_of(
            &sa.sampler,
            index,
            (self.setup.period(), self.tf),
            self.setup.states(),
        )
    }

    fn abort(&mut self) {
        self.stop();
        // SAFETY: stopped: the protocol task owns the statics. With no
        // executor the switch task applies nothing: the safe input holds.
        let (sw, sa) = unsafe { (SWITCH.get(), SAMPLE.get()) };
        sw.executor = None;
        sa.sampler.clear();
    }
}

/// What the protocol task serves: the board and the UART's queue ends.
static PROTOCOL: Static<Option<(&'static mut crate::FirmwareBoard, crate::uart::Uart)>> =
    Static::new(None);

/// Hands the board and the UART to the protocol task. Call once, before
/// the interrupts are unmasked.
pub fn serve(board: &'static mut crate::FirmwareBoard, uart: crate::uart::Uart) {
    // SAFETY: the protocol task cannot run yet (see the contract).
    unsafe { *PROTOCOL.get() = Some((board, uart)) };
}

/// The protocol task (software interrupt, priority [`hw::PRIO_PROTOCOL`]):
/// every received byte through the board's decoder and service, then the
/// answer to a `Run` whose trial has ended.
///
/// # Safety
/// The vector table's entry: only the NVIC calls it, as this interrupt.
pub unsafe extern "C" fn protocol_task() {
    // SAFETY: the only task at the lowest priority uses `PROTOCOL`.
    let Some((board, uart)) = (unsafe { PROTOCOL.get() }).as_mut() else {
        return;
    };
    while let Some(byte) = uart.read_byte() {
        board.receive(&[byte], uart);
    }
    board.poll(uart);
}
