//! On-target checks, run under QEMU; exits through semihosting with 0 (all
//! passed) or 1. Prints `ok`/`FAIL` lines, the golden vectors (compared with
//! the host's by `test.sh`) and `bench` lines.
//!
//! - the board's frame decoder and service on garbage, truncated,
//!   oversized, non-ASCII and malformed lines: no panic, each nacked, and
//!   the board keeps serving;
//! - a whole real-time trial through the protocol on the timers (sample
//!   periods 10 ms and 10.5 ms; a period of no whole number of counts and
//!   switches 5 µs apart refused): the trial lasts `tf` of guest time, no
//!   missed deadline, every switch within 1 µs, at most 5,000 guest
//!   instructions in one 1 ms tick (`-icount shift=6`); the same with
//!   spurious switch interrupts pended every 0.35 s (ignored: the same
//!   terminal state);
//! - the instructions of one plant step and one `sincosf`;
//! - the golden vectors.
#![no_std]
#![no_main]

use core::fmt::Write;

use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprint, hprintln};
use heapless::Vec;
use mintime_board::frame::{self, parse_line};
use mintime_board::protocol::{decode_response, encode_request, NackReason, WireArc, VERSION};
use mintime_board::{Board, BoardIo, Request, Response, MAX_FRAME};
use mintime_core::models::{acrobot, Acrobot, AcrobotParams};
use mintime_core::Schedule;
use mintime_firmware::rt::RtPlant;
use mintime_firmware::{stack, FirmwareBoard};
use mintime_golden::GoldenPlant;

/// What the board sent, decoded.
struct Capture {
    frames: usize,
    undecodable: usize,
    last: Option<(u32, Response)>,
    corrupt_nacks: usize,
    other: usize,
}

impl Capture {
    const fn new() -> Self {
        Self {
            frames: 0,
            undecodable: 0,
            last: None,
            corrupt_nacks: 0,
            other: 0,
        }
    }
}

impl BoardIo for Capture {
    fn send(&mut self, bytes: &[u8]) {
        self.frames += 1;
        let Some((&b'\n', line)) = bytes.split_last() else {
            self.undecodable += 1;
            return;
        };
        match parse_line(line).map(|f| (f.seq, decode_response(f.payload))) {
            Ok((seq, Ok(r))) => {
                if seq == 0 && r == (Response::nack(NackReason::Corrupt)) {
                    self.corrupt_nacks += 1;
                } else {
                    self.other += 1;
                }
                self.last = Some((seq, r));
            }
            _ => self.undecodable += 1,
        }
    }
}

struct Checks {
    failed: u32,
}

impl Checks {
    fn check(&mut self, ok: bool, what: &str) {
        if ok {
            hprintln!("ok {}", what);
        } else {
            self.failed += 1;
            hprintln!("FAIL {}", what);
        }
    }
}

struct Rng(u32);

impl Rng {
    fn next(&mut self) -> u32 {
        // xorshift32
        let mut x = self.0;
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        self.0 = x;
        x
    }
}

fn ask(board: &mut FirmwareBoard, seq: u32, r: &Request<32>) -> Capture {
    let mut buf = [0u8; MAX_FRAME + 1];
    let mut c = Capture::new();
    match encode_request(seq, r, &mut buf) {
        Ok(n) => board.receive(&buf[..n], &mut c),
        Err(_) => c.undecodable += 1,
    }
    c
}

fn feed(board: &mut FirmwareBoard, bytes: &[u8]) -> Capture {
    let mut c = Capture::new();
    board.receive(bytes, &mut c);
    c
}

fn hello(session: u32) -> Request<32> {
    Request::Hello {
        version: VERSION,
        session,
    }
}

fn decoder_checks(t: &mut Checks, board: &mut FirmwareBoard) {
    // Random bytes: every line (1 in 256 bytes is '\n') is refused by the
    // frame checks and answered Nack Corrupt at sequence number 0.
    let mut rng = Rng(0x1234_5678);
    let mut garbage = [0u8; 512];
    let (mut frames, mut corrupt, mut other, mut bad) = (0, 0, 0, 0);
    for _ in 0..40 {
        for b in garbage.iter_mut() {
            let r = rng.next();
            // A '\n' every ~64 bytes so that lines end often.
            *b = if r % 64 == 0 { b'\n' } else { (r >> 8) as u8 };
        }
        let c = feed(board, &garbage);
        frames += c.frames;
        corrupt += c.corrupt_nacks;
        other += c.other;
        bad += c.undecodable;
    }
    t.check(
        frames > 100 && corrupt == frames && other == 0 && bad == 0,
        "random bytes: every line nacked Corrupt",
    );
    hprintln!("  random garbage: {} lines nacked", corrupt);
    // The garbage may end inside a line: a newline ends it (one nack at
    // most), then an empty line is ignored.
    t.check(
        feed(board, b"\n").frames <= 1,
        "a newline flushes a partial line",
    );
    t.check(
        feed(board, b"\n\n\n").frames == 0,
        "empty lines are ignored",
    );

    let mut buf = [0u8; MAX_FRAME + 1];
    let n = encode_request(7, &hello(1), &mut buf).unwrap_or(0);
    // Truncated: the frame without its last bytes, then the newline.
    let mut line: Vec<u8, { MAX_FRAME + 1 }> = Vec::new();
    let _ = line.extend_from_slice(&buf[..n.saturating_sub(6)]);
    let _ = line.push(b'\n');
    let c = feed(board, &line);
    t.check(
        c.frames == 1 && c.corrupt_nacks == 1,
        "a truncated frame is nacked Corrupt",
    );
    // Oversized: 3000 bytes before the newline; reported once.
    let mut big = [b'7'; 3001];
    big[3000] = b'\n';
    let c = feed(board, &big);
    t.check(
        c.frames == 1 && c.corrupt_nacks == 1,
        "an oversized line is nacked once",
    );
    // A valid frame with one byte changed: CRC.
    let mut flipped = buf;
    flipped[n / 2] ^= 0x01;
    let c = feed(board, &flipped[..n]);
    t.check(c.corrupt_nacks == 1, "a flipped bit is nacked Corrupt");
    // Non-ASCII byte.
    let c = feed(board, b"1 00000000 {\xff}\n");
    t.check(c.corrupt_nacks == 1, "a non-ASCII line is nacked Corrupt");
    // Sound frame, not a request: Nack Malformed at its own number.
    let m = frame::encode(5, &"Launch", true, &mut buf).unwrap_or(0);
    let c = feed(board, &buf[..m]);
    t.check(
        matches!(
            c.last,
            Some((
                5,
                Response::Nack {
                    reason: NackReason::Malformed,
                    ..
                }
            ))
        ),
        "a sound frame that is no request is nacked Malformed",
    );
    // Too deep JSON with a good CRC.
    let m = frame::encode(6, &[[[[[[[[1u8]]]]]]]], true, &mut buf).unwrap_or(0);
    let c = feed(board, &buf[..m]);
    t.check(
        matches!(
            c.last,
            Some((
                6,
                Response::Nack {
                    reason: NackReason::Malformed,
                    ..
                }
            ))
        ),
        "deeply nested JSON is nacked Malformed",
    );
    // A partial line cut by a newline, then the board still serves.
    let _ = feed(board, b"12 5a0c");
    let c = ask(board, 8, &hello(1));
    t.check(
        c.corrupt_nacks == 1,
        "a partial line before a frame: one nack",
    );
    let c = ask(board, 9, &hello(2));
    t.check(
        matches!(c.last, Some((9, Response::Hello { session: 2, .. }))),
        "after all that the board answers Hello",
    );
}

fn libm_abs(v: f64) -> f64 {
    if v < 0.0 {
        -v
    } else {
        v
    }
}

/// Guest instructions per time-base count under `-icount shift=6` (one
/// instruction per 64 ns, one count per 40 ns).
fn instructions(counts: u32) -> u32 {
    (counts as u64 * 40 / 64) as u32
}

/// A whole real-time trial through the protocol, on the timers with the
/// interrupts on: sample count, terminal sample at tf, every sample
/// fetched, and the board's own timing report. Returns the stack the
/// requests took below this frame.
#[inline(never)]
fn trial_checks(t: &mut Checks, board: &mut FirmwareBoard) -> usize {
    stack::paint();
    let base = stack::high_water();
    let _ = ask(board, 100, &hello(3));
    let mut seq = 101;
    let mut next = || {
        seq += 1;
        seq
    };
    let c = ask(
        board,
        next(),
        &Request::SetPlantParams(mintime_golden::setup(0.01 + 1e-9)),
    );
    t.check(
        matches!(
            c.last,
            Some((
                _,
                Response::Nack {
                    reason: NackReason::InvalidParams,
                    ..
                }
            ))
        ),
        "a sample period of no whole number of timer counts is refused",
    );
    let close: Vec<WireArc, 32> = [(-1.0f64), 5e-6, -1.0]
        .iter()
        .map(|&v| WireArc(0, if v > 0.0 { 1 } else { -1 }, libm_abs(v)))
        .collect();
    let arcs: Vec<WireArc, 32> = acrobot::PAPER_LEARNED
        .iter()
        .map(|&v| WireArc(0, if v > 0.0 { 1 } else { -1 }, libm_abs(v)))
        .collect();
    // The third trial is the first again with spurious switch interrupts
    // pended while it runs: the switch task must ignore them (a stale
    // timer interrupt once switched a whole interval early).
    let mut clean_terminal = None;
    for (period, want_samples, spurious) in [
        (0.01, 761u32, false),
        (0.0105, 725, false),
        (0.01, 761, true),
    ] {
        let c = ask(
            board,
            next(),
            &Request::SetPlantParams(mintime_golden::setup(period)),
        );
        t.check(
            matches!(c.last, Some((_, Response::Ack))),
            "SetPlantParams acked",
        );
        let c = ask(
            board,
            next(),
            &Request::LoadSchedule {
                id: 8,
                arcs: close.clone(),
            },
        );
        t.check(
            matches!(
                c.last,
                Some((
                    _,
                    Response::Nack {
                        reason: NackReason::InvalidSchedule,
                        ..
                    }
                ))
            ),
            "switches 5 us apart are refused at the load",
        );
        let c = ask(
            board,
            next(),
            &Request::LoadSchedule {
                id: 9,
                arcs: arcs.clone(),
            },
        );
        t.check(
            matches!(c.last, Some((_, Response::Ack))),
            "LoadSchedule acked",
        );
        let run_seq = next();
        let start = mintime_firmware::hw::now();
        let c = ask(board, run_seq, &Request::Run { id: 9, trial: 0 });
        t.check(c.frames == 0, "Run is answered when the trial ends");
        let mut done = Capture::new();
        let mut pended = 0u32;
        while !board.poll(&mut done) {
            // Every 0.35 s of guest time: between switches, never on one.
            let at = mintime_firmware::hw::now().wrapping_sub(start) / 8_750_000;
            if spurious && at > pended {
                pended = at;
                cortex_m::peripheral::NVIC::pend(mintime_firmware::hw::Irq::Timer0);
            }
            core::hint::spin_loop();
        }
        let elapsed = mintime_firmware::hw::now().wrapping_sub(start);
        let Some((
            s,
            Response::TrialDone {
                samples,
                tf,
                terminal,
                timing,
                ..
            },
        )) = done.last
        else {
            t.check(false, "Run answered TrialDone");
            continue;
        };
        t.check(s == run_seq, "TrialDone carries the Run's number");
        t.check(
            samples == want_samples,
            "the sample period sets the sample count",
        );
        let tf_schedule = Schedule::<32>::from_signed(&acrobot::PAPER_LEARNED).map(|s| s.tf());
        t.check(
            tf_schedule == Ok(tf) && terminal.0 == tf,
            "the terminal sample is at the schedule's final time",
        );
        let guest_s = elapsed as f64 / mintime_firmware::hw::CLOCK_HZ as f64;
        t.check(
            guest_s >= tf && guest_s < tf + 0.01,
            "the trial lasts tf of guest time",
        );
        t.check(timing.deadline_misses == 0, "no missed deadline");
        t.check(
            timing.switch_error_max_s <= 1e-6,
            "every switch within 1 us of its instant",
        );
        let busy = instructions(libm::round(timing.tick_busy_max_s * 25e6) as u32);
        t.check(busy <= 5000, "at most 5000 instructions in one 1 ms tick");
        if spurious {
            t.check(
                pended >= 20,
                "spurious switch interrupts pended during the trial",
            );
            let close = match (&clean_terminal, &terminal) {
                (
                    Some(mintime_board::protocol::Sample(_, a)),
                    mintime_board::protocol::Sample(_, b),
                ) => {
                    a.len() == b.len()
                        && a.iter().zip(b.iter()).all(|(a, b)| libm_abs(a - b) <= 1e-4)
                }
                _ => false,
            };
            t.check(
                close,
                "spurious switch interrupts leave the terminal state as it was",
            );
        } else if period == 0.01 {
            clean_terminal = Some(terminal.clone());
        }
        hprintln!(
            "bench trial period={} spurious={} samples={} guest_s={:.6} misses={} switch_error_s={:e} tick_busy_s={:e} tick_instructions={}",
            period,
            spurious,
            samples,
            guest_s,
            timing.deadline_misses,
            timing.switch_error_max_s,
            timing.tick_busy_max_s,
            busy
        );
        let mut got = 0u32;
        let mut last = None;
        while got < samples {
            let c = ask(
                board,
                next(),
                &Request::RequestSamples {
                    run: 9,
                    start: got,
                    count: 8,
                },
            );
            match c.last {
                Some((_, Response::TrajectorySamples { samples: s, .. })) if !s.is_empty() => {
                    got += s.len() as u32;
                    last = s.last().cloned();
                }
                _ => break,
            }
        }
        t.check(
            got == samples && last == Some(terminal),
            "all samples fetched, the last is the terminal",
        );
    }
    let c = ask(board, next(), &Request::Abort);
    t.check(matches!(c.last, Some((_, Response::Ack))), "Abort acked");
    stack::high_water() - base
}

/// Instructions of one step of the board's simulated plant and of one
/// `sincosf`, timed with the time base (no interrupts running).
fn plant_bench() {
    use mintime_board::realtime::{Clock, EventQueue, SimPlant};
    let Ok(clock) = Clock::new(mintime_firmware::hw::CLOCK_HZ) else {
        return;
    };
    let Ok(model) = Acrobot::<f32>::new(AcrobotParams::paper_plant()) else {
        return;
    };
    let mut queue: EventQueue<1> = EventQueue::new();
    let (_, consumer) = queue.split();
    let Ok(mut plant) = SimPlant::new(model, clock, [0.1, -0.2, 0.3, -0.4], [3.0], consumer) else {
        return;
    };
    let start = mintime_firmware::hw::now();
    for k in 1..=100u32 {
        let _ = plant.advance_to(k * 25_000);
    }
    let counts = mintime_firmware::hw::now().wrapping_sub(start);
    hprintln!(
        "bench plant_step instructions={}",
        instructions(counts) / 100
    );
    let start = mintime_firmware::hw::now();
    let mut acc = 0f32;
    for i in 0..1000 {
        let (s, c) = mintime_core::trig::sincosf(core::hint::black_box(i as f32 * 0.01));
        acc += s + c;
    }
    let counts = mintime_firmware::hw::now().wrapping_sub(start);
    hprintln!(
        "bench sincosf instructions={} ({})",
        instructions(counts) / 1000,
        acc
    );
}

struct Semihost;

impl Write for Semihost {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        hprint!("{}", s);
        Ok(())
    }
}

struct GoldenSlot(core::cell::UnsafeCell<core::mem::MaybeUninit<GoldenPlant>>);
// SAFETY: single core; used once from main.
unsafe impl Sync for GoldenSlot {}
static GOLDEN: GoldenSlot =
    GoldenSlot(core::cell::UnsafeCell::new(core::mem::MaybeUninit::uninit()));

#[entry]
fn main() -> ! {
    stack::paint();
    let mut t = Checks { failed: 0 };
    let Some(mut cp) = cortex_m::Peripherals::take() else {
        hprintln!("FAIL core peripherals");
        exit(false)
    };
    mintime_firmware::rt::init(&mut cp.NVIC, &mut cp.SCB);
    let Some(plant) = RtPlant::take() else {
        hprintln!("FAIL the real-time plant");
        exit(false)
    };
    t.check(
        RtPlant::take().is_none(),
        "the real-time plant is handed out once",
    );
    // SAFETY: the only use of BOARD.
    let board = unsafe { (*BOARD.0.get()).write(Board::new(plant)) };
    let storage_stack = stack::high_water();
    decoder_checks(&mut t, board);
    let checks_stack = stack::high_water();
    let trial_stack = trial_checks(&mut t, board);
    hprintln!(
        "bench stack storage_init={} checks={} board_requests={}",
        storage_stack,
        checks_stack,
        trial_stack
    );
    plant_bench();
    match GoldenPlant::new(mintime_golden::CLOCK_HZ) {
        Ok(p) => {
            // SAFETY: the only use of GOLDEN.
            let plant = unsafe { (*GOLDEN.0.get()).write(p) };
            let _ = mintime_golden::write_report(&mut Semihost, plant);
        }
        Err(_) => t.check(false, "golden plant"),
    }
    hprintln!(
        "bench statics={} stack_top={:#x}",
        stack::statics(),
        stack::top()
    );
    if t.failed == 0 {
        hprintln!("selftest: all passed");
    } else {
        hprintln!("selftest: {} failed", t.failed);
    }
    exit(t.failed == 0)
}

struct BoardSlot(core::cell::UnsafeCell<core::mem::MaybeUninit<FirmwareBoard>>);
// SAFETY: single core; used once from main.
unsafe impl Sync for BoardSlot {}
static BOARD: BoardSlot = BoardSlot(core::cell::UnsafeCell::new(core::mem::MaybeUninit::uninit()));

/// Ends QEMU with exit code 0 or 1.
fn exit(passed: bool) -> ! {
    debug::exit(if passed {
        debug::EXIT_SUCCESS
    } else {
        debug::EXIT_FAILURE
    });
    loop {
        cortex_m::asm::wfi();
    }
}
