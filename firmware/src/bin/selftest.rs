//! On-target checks, run under QEMU; exits through semihosting with 0 (all
//! passed) or 1. Prints `ok`/`FAIL` lines, the golden vectors (compared with
//! the host's by `test.sh`) and `bench` lines.
//!
//! - the board's frame decoder and service on garbage, truncated,
//!   oversized, non-ASCII and malformed lines: no panic, each nacked, and
//!   the board keeps serving;
//! - the executor's rounding rule (a switch at `s` takes effect at tick
//!   `⌈s/T⌉`, the end at `⌈tf/T⌉`) tick by tick, against a reference;
//! - a whole trial through the protocol (the sample period set by the
//!   host: 10 ms, 20 ms; 10.5 ms refused), timed with SysTick;
//! - the golden vectors.
#![no_std]
#![no_main]

use core::fmt::Write;

use cortex_m::peripheral::{syst::SystClkSource, SYST};
use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprint, hprintln};
use heapless::Vec;
use mintime_board::executor::{switch_tick, ExecState, Executor};
use mintime_board::frame::{self, parse_line};
use mintime_board::protocol::{
    decode_response, encode_request, NackReason, WireArc, VERSION,
};
use mintime_board::{BoardIo, Request, Response, MAX_FRAME};
use mintime_core::models::acrobot;
use mintime_core::Schedule;
use mintime_firmware::{stack, FirmwareBoard};
use mintime_golden::GoldenPlant;
use nalgebra::Vector1;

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
                if seq == 0
                    && r == (Response::Nack {
                        reason: NackReason::Corrupt,
                    })
                {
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
                    reason: NackReason::Malformed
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
                    reason: NackReason::Malformed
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

/// The reference of the rounding rule: tick `k`'s input is the level of
/// the first interval whose end `s` has `⌈s/T⌉ > k` (computed here with a
/// loop over multiples of `T`, not with `switch_tick`), safe input from
/// `⌈tf/T⌉` on.
fn reference_inputs(signed: &[f64], period: f64, out: &mut Vec<f32, 4096>) {
    let ceil_ticks = |s: f64| -> u32 {
        let mut k = 0u32;
        // Smallest k with k T ≥ s, within the rule's 1e-9-tick tolerance.
        while (k as f64) < s / period - 1e-9 {
            k += 1;
        }
        k
    };
    let mut ends: Vec<(u32, f32), 32> = Vec::new();
    let mut s = 0.0;
    for &v in signed {
        s += libm_abs(v);
        let _ = ends.push((ceil_ticks(s), if v > 0.0 { 3.0 } else { -3.0 }));
    }
    let end = ceil_ticks(s);
    for k in 0..=end {
        let u = if k >= end {
            0.0
        } else {
            ends.iter()
                .find(|e| e.0 > k)
                .map(|e| e.1)
                .unwrap_or(ends[ends.len() - 1].1)
        };
        let _ = out.push(u);
    }
}

fn libm_abs(v: f64) -> f64 {
    if v < 0.0 {
        -v
    } else {
        v
    }
}

fn executor_checks(t: &mut Checks) {
    let Ok(mut e) = Executor::<f32, 1, 32>::new(0.1, (Vector1::new(-3.0), Vector1::new(3.0)))
    else {
        t.check(false, "executor builds");
        return;
    };
    // The documented examples: 0.25 → tick 3, 0.3 → tick 3 (on the
    // boundary), end 0.7 → 7; the 0.05 s interval vanishes.
    let cases: [(&[f64], &[f32]); 2] = [
        (
            &[0.25, -0.05, 0.4],
            &[3.0, 3.0, 3.0, 3.0, 3.0, 3.0, 3.0, 0.0],
        ),
        (
            &[0.21, -0.3, 0.19],
            &[3.0, 3.0, 3.0, -3.0, -3.0, -3.0, 3.0, 0.0],
        ),
    ];
    for (signed, want) in cases {
        let ok = Schedule::<32>::from_signed(signed)
            .ok()
            .and_then(|s| e.load(&s).ok())
            .and_then(|()| e.start().ok())
            .is_some();
        let mut got: Vec<f32, 16> = Vec::new();
        while e.state() == ExecState::Running {
            let _ = got.push(e.next_input()[0]);
        }
        t.check(
            ok && got.as_slice() == want,
            "executor: documented rounding examples",
        );
    }
    t.check(
        switch_tick(0.3, 0.1) == Ok(3)
            && switch_tick(0.7, 0.1) == Ok(7)
            && switch_tick(0.71, 0.1) == Ok(8),
        "switch_tick: ceil with the 1e-9 tolerance",
    );
    // Random schedules at 10 ms against the reference.
    let mut rng = Rng(42);
    let mut all = true;
    for _ in 0..50 {
        let count = 1 + rng.next() % 8;
        let mut signed: Vec<f64, 32> = Vec::new();
        for i in 0..count {
            // 0.1 ms .. 400 ms, on and off the grid.
            let d = (1 + rng.next() % 4000) as f64 * 1e-4;
            let _ = signed.push(if i % 2 == 0 { d } else { -d });
        }
        let Ok(mut e) = Executor::<f32, 1, 32>::new(0.01, (Vector1::new(-3.0), Vector1::new(3.0)))
        else {
            all = false;
            break;
        };
        let Ok(s) = Schedule::<32>::from_signed(&signed) else {
            all = false;
            break;
        };
        let mut want: Vec<f32, 4096> = Vec::new();
        reference_inputs(&signed, 0.01, &mut want);
        if want.len() == 1 {
            // Shorter than a tick: refused.
            all &= e.load(&s).is_err();
            continue;
        }
        if e.load(&s).is_err() || e.start().is_err() {
            all = false;
            break;
        }
        let mut k = 0;
        while e.state() == ExecState::Running {
            let u = e.next_input()[0];
            if want.get(k) != Some(&u) {
                hprintln!(
                    "  tick {} of {:?}: got {}, want {:?}",
                    k,
                    signed.as_slice(),
                    u,
                    want.get(k)
                );
                all = false;
            }
            k += 1;
        }
        all &= k == want.len();
    }
    t.check(all, "executor: 50 random schedules tick by tick");
}

fn systick_start(syst: &mut SYST) {
    syst.set_clock_source(SystClkSource::Core);
    syst.set_reload(0x00FF_FFFF);
    syst.clear_current();
    syst.enable_counter();
}

fn systick_elapsed(start: u32) -> u32 {
    start.wrapping_sub(SYST::get_current()) & 0x00FF_FFFF
}

/// Returns the stack the requests took below this function's frame
/// (`ask` with its 2 KiB frame buffer, then the board).
#[inline(never)]
fn trial_checks(t: &mut Checks, board: &mut FirmwareBoard, syst: &mut SYST) -> usize {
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
        &Request::SetPlantParams(mintime_golden::setup(0.0105)),
    );
    t.check(
        matches!(
            c.last,
            Some((
                _,
                Response::Nack {
                    reason: NackReason::InvalidParams
                }
            ))
        ),
        "a sample period off the tick grid is refused",
    );
    let arcs: Vec<WireArc, 32> = acrobot::PAPER_LEARNED
        .iter()
        .map(|&v| WireArc(0, if v > 0.0 { 1 } else { -1 }, libm_abs(v)))
        .collect();
    for (period, want_samples) in [(0.01, 761u32), (0.02, 381)] {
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
                id: 9,
                arcs: arcs.clone(),
            },
        );
        t.check(
            matches!(c.last, Some((_, Response::Ack))),
            "LoadSchedule acked",
        );
        let start = SYST::get_current();
        let c = ask(board, next(), &Request::Run { id: 9, trial: 0 });
        let counts = systick_elapsed(start);
        let Some((
            _,
            Response::TrialDone {
                samples,
                tf,
                terminal,
                ..
            },
        )) = c.last
        else {
            t.check(false, "Run answered TrialDone");
            continue;
        };
        t.check(
            samples == want_samples,
            "the sample period sets the sample count",
        );
        let tf_schedule = Schedule::<32>::from_signed(&acrobot::PAPER_LEARNED).map(|s| s.tf());
        t.check(
            tf_schedule == Ok(tf) && terminal.0 == tf,
            "the terminal sample is at the schedule's final time",
        );
        let ticks = libm::round(tf / mintime_firmware::TICK) as u32;
        hprintln!(
            "bench run period={} samples={} ticks={} systick={} per_tick={}",
            period,
            samples,
            ticks,
            counts,
            counts / ticks.max(1)
        );
        // Every sample, chunk by chunk; the last must be the terminal one.
        let mut got = 0u32;
        let mut last = None;
        let start = SYST::get_current();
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
        let counts = systick_elapsed(start);
        hprintln!(
            "bench samples chunks={} systick={}",
            samples.div_ceil(8),
            counts
        );
        t.check(
            got == samples && last == Some(terminal),
            "all samples fetched, the last is the terminal",
        );
        let _ = syst;
    }
    let c = ask(board, next(), &Request::Abort);
    t.check(matches!(c.last, Some((_, Response::Ack))), "Abort acked");
    stack::high_water() - base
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
    systick_start(&mut cp.SYST);
    // Calibration: 2 instructions (`subs`, `bne`) per iteration.
    let start = SYST::get_current();
    // SAFETY: a register-only countdown loop.
    unsafe {
        core::arch::asm!(
            "2:",
            "subs {n}, {n}, #1",
            "bne 2b",
            n = inout(reg) 1_000_000u32 => _,
            options(nomem, nostack),
        );
    }
    hprintln!(
        "bench calibration instructions=2000000 systick={}",
        systick_elapsed(start)
    );
    let Some(board) = mintime_firmware::board_storage() else {
        hprintln!("FAIL board storage");
        exit(false)
    };
    t.check(
        mintime_firmware::board_storage().is_none(),
        "the board storage is handed out once",
    );
    let storage_stack = stack::high_water();
    decoder_checks(&mut t, board);
    executor_checks(&mut t);
    let checks_stack = stack::high_water();
    // The board path alone: whole frames through the board (the
    // firmware's main loop feeds it one byte at a time).
    let trial_stack = trial_checks(&mut t, board, &mut cp.SYST);
    hprintln!(
        "bench stack storage_init={} checks={} board_requests={}",
        storage_stack,
        checks_stack,
        trial_stack
    );
    match GoldenPlant::new(1e-3, 1) {
        Ok(p) => {
            // SAFETY: the only use of GOLDEN.
            let plant = unsafe { (*GOLDEN.0.get()).write(p) };
            let start = SYST::get_current();
            let _ = mintime_golden::rk4_acrobot();
            let counts = systick_elapsed(start);
            hprintln!("bench rk4x100 systick={}", counts);
            // 1000 sincosf (the acrobot takes three per evaluation).
            let start = SYST::get_current();
            let mut acc = 0f32;
            for i in 0..1000 {
                let (s, c) = libm::sincosf(core::hint::black_box(i as f32 * 0.01));
                acc += s + c;
            }
            let counts = systick_elapsed(start);
            hprintln!("bench sincosf x1000 systick={} ({})", counts, acc);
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
