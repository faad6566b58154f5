//! [`MockLink`]: an in-process board behind a faulty byte pipe.
//!
//! A thread runs a [`ByteBoard`] (the board crate's service over a
//! simulated plant). Host and board are joined by two one-way pipes; each
//! applies the [`Faults`] to every frame written into it, with its own
//! generator seeded from the link's seed:
//!
//! - per frame: dropped (`drop`), written twice (`dup`, each copy corrupted
//!   on its own), or held back for a random time up to `delay_max` so that
//!   later frames overtake it (`delay`);
//! - per frame copy: one to three random bits flipped (`flip`);
//! - per byte: one bit flipped (`byteflip`) or the byte lost (`lose`);
//! - `disconnect`: after a random number (6 to 60) of the host's frames the
//!   link goes down: both pipes are emptied, sends and reads fail until
//!   [`Link::reconnect`], and the board forgets its partial line (it keeps
//!   its state, as a board whose USB cable was pulled would).
//!
//! The link records a digest of every line each side wrote and checks
//! every line each side's decoder accepted against the other side's
//! record ([`Audit`]): a line that passed the frame checks but was never
//! sent is a corrupted frame accepted. Timing (delays, the board thread's
//! speed) is not seeded, so the counts vary a little from run to run; what
//! is accepted does not.

use std::collections::hash_map::DefaultHasher;
use std::collections::{HashSet, VecDeque};
use std::hash::{Hash, Hasher};
use std::io;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use mintime_board::BoardIo;
use mintime_core::learn::plant::SplitMix64;
use serde::Serialize;

use super::{ByteBoard, Faults, Link, LinkOptions};

/// What the pipes did to the frames.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct PipeStats {
    /// Frames written into the pipe.
    pub frames: u64,
    /// Dropped whole.
    pub dropped: u64,
    /// Written twice.
    pub duplicated: u64,
    /// Held back.
    pub delayed: u64,
    /// Frames (copies) with at least one flipped bit or lost byte.
    pub corrupted: u64,
    /// Bits flipped.
    pub flipped_bits: u64,
    /// Bytes lost.
    pub lost_bytes: u64,
}

/// What each side sent and accepted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Audit {
    /// Frames the host wrote.
    pub host_sent: u64,
    /// Frames the board wrote.
    pub board_sent: u64,
    /// Lines the host's decoder accepted (sound frames, any sequence
    /// number).
    pub host_accepted: u64,
    /// Lines the board's decoder accepted.
    pub board_accepted: u64,
    /// Lines the host accepted that the board never sent.
    pub host_accepted_corrupt: u64,
    /// Lines the board accepted that the host never sent.
    pub board_accepted_corrupt: u64,
    /// Disconnects injected.
    pub disconnects: u64,
    /// Host → board pipe.
    pub to_board: PipeStats,
    /// Board → host pipe.
    pub to_host: PipeStats,
}

/// A 64-bit digest of a line (its length and SipHash): a corrupted line
/// passing CRC-32 and matching the digest of a sent one is a 2⁻⁹⁶ event.
fn digest(line: &[u8]) -> (usize, u64) {
    let mut h = DefaultHasher::new();
    line.hash(&mut h);
    (line.len(), h.finish())
}

fn line_of(frame: &[u8]) -> &[u8] {
    frame.strip_suffix(b"\n").unwrap_or(frame)
}

struct PipeState {
    bytes: VecDeque<u8>,
    delayed: Vec<(Instant, Vec<u8>)>,
    rng: SplitMix64,
    stats: PipeStats,
}

/// One direction.
struct Pipe {
    state: Mutex<PipeState>,
    ready: Condvar,
    faults: Faults,
    delay_max: Duration,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl Pipe {
    fn new(faults: Faults, seed: u64, delay_max: Duration) -> Self {
        Self {
            state: Mutex::new(PipeState {
                bytes: VecDeque::new(),
                delayed: Vec::new(),
                rng: SplitMix64::new(seed),
                stats: PipeStats::default(),
            }),
            ready: Condvar::new(),
            faults,
            delay_max,
        }
    }

    /// Writes one frame, with faults.
    fn send(&self, frame: &[u8]) {
        let f = self.faults;
        let mut s = lock(&self.state);
        s.stats.frames += 1;
        if s.rng.next_unit() <= f.drop {
            s.stats.dropped += 1;
            return;
        }
        let copies = if s.rng.next_unit() <= f.dup {
            s.stats.duplicated += 1;
            2
        } else {
            1
        };
        for _ in 0..copies {
            let mut copy = Vec::with_capacity(frame.len());
            let mut hurt = false;
            for &b in frame {
                if f.lose > 0.0 && s.rng.next_unit() <= f.lose {
                    s.stats.lost_bytes += 1;
                    hurt = true;
                    continue;
                }
                let mut b = b;
                if f.byteflip > 0.0 && s.rng.next_unit() <= f.byteflip {
                    b ^= 1 << (s.rng.next_u64() % 8);
                    s.stats.flipped_bits += 1;
                    hurt = true;
                }
                copy.push(b);
            }
            if f.flip > 0.0 && !copy.is_empty() && s.rng.next_unit() <= f.flip {
                let bits = 1 + s.rng.next_u64() % 3;
                for _ in 0..bits {
                    let at = (s.rng.next_u64() % (copy.len() as u64 * 8)) as usize;
                    copy[at / 8] ^= 1 << (at % 8);
                }
                s.stats.flipped_bits += bits;
                hurt = true;
            }
            if hurt {
                s.stats.corrupted += 1;
            }
            if f.delay > 0.0 && s.rng.next_unit() <= f.delay {
                s.stats.delayed += 1;
                let hold = self.delay_max.mul_f64(s.rng.next_unit());
                s.delayed.push((Instant::now() + hold, copy));
            } else {
                s.bytes.extend(copy);
            }
        }
        drop(s);
        self.ready.notify_all();
    }

    /// Reads what has arrived, waiting up to `timeout` (or until `stop`).
    fn recv(&self, buf: &mut [u8], timeout: Duration, stop: &dyn Fn() -> bool) -> usize {
        let deadline = Instant::now() + timeout;
        let mut s = lock(&self.state);
        loop {
            let now = Instant::now();
            // Release the held frames that are due, in their order.
            let mut i = 0;
            while i < s.delayed.len() {
                if s.delayed[i].0 <= now {
                    let (_, frame) = s.delayed.remove(i);
                    s.bytes.extend(frame);
                } else {
                    i += 1;
                }
            }
            if !s.bytes.is_empty() {
                let n = buf.len().min(s.bytes.len());
                for (slot, b) in buf.iter_mut().zip(s.bytes.drain(..n)) {
                    *slot = b;
                }
                return n;
            }
            if now >= deadline || stop() {
                return 0;
            }
            let next_release = s.delayed.iter().map(|d| d.0).min().unwrap_or(deadline);
            let wait = next_release.min(deadline).saturating_duration_since(now);
            s = self
                .ready
                .wait_timeout(s, wait.max(Duration::from_micros(50)))
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
    }

    fn clear(&self) {
        let mut s = lock(&self.state);
        s.bytes.clear();
        s.delayed.clear();
    }

    fn stats(&self) -> PipeStats {
        lock(&self.state).stats
    }
}

struct Record {
    audit: Audit,
    by_host: HashSet<(usize, u64)>,
    by_board: HashSet<(usize, u64)>,
}

struct Shared {
    to_board: Pipe,
    to_host: Pipe,
    down: AtomicBool,
    generation: AtomicU64,
    shutdown: AtomicBool,
    record: Mutex<Record>,
}

/// The board's end of the pipes.
struct BoardEnd<'a> {
    shared: &'a Shared,
}

impl BoardIo for BoardEnd<'_> {
    fn send(&mut self, frame: &[u8]) {
        if self.shared.down.load(Ordering::SeqCst) {
            return;
        }
        {
            let mut r = lock(&self.shared.record);
            r.audit.board_sent += 1;
            r.by_board.insert(digest(line_of(frame)));
        }
        self.shared.to_host.send(frame);
    }

    fn accepted(&mut self, line: &[u8]) {
        let mut r = lock(&self.shared.record);
        r.audit.board_accepted += 1;
        if !r.by_host.contains(&digest(line)) {
            r.audit.board_accepted_corrupt += 1;
        }
    }
}

fn board_loop(mut board: Box<dyn ByteBoard>, shared: Arc<Shared>) {
    let mut generation = shared.generation.load(Ordering::SeqCst);
    let mut buf = vec![0u8; 4096];
    let stop = || shared.shutdown.load(Ordering::SeqCst);
    while !stop() {
        let n = shared
            .to_board
            .recv(&mut buf, Duration::from_millis(50), &stop);
        let g = shared.generation.load(Ordering::SeqCst);
        if g != generation {
            board.reset_link();
            generation = g;
        }
        if n > 0 {
            board.receive(&buf[..n], &mut BoardEnd { shared: &shared });
        }
    }
}

fn aborted() -> io::Error {
    io::Error::new(
        io::ErrorKind::ConnectionAborted,
        "mock link disconnected (injected fault)",
    )
}

/// The host's end of a mock link; the board runs in a thread until the
/// link is dropped.
pub struct MockLink {
    shared: Arc<Shared>,
    board: Option<JoinHandle<()>>,
    rng: SplitMix64,
    disconnects_left: u32,
    frames_to_disconnect: Option<u64>,
    faults: Faults,
}

impl MockLink {
    /// Starts `board` in a thread behind pipes with `faults`, seeded by
    /// `seed`; frames are delayed by up to three of `options`' timeouts.
    pub fn spawn(
        board: Box<dyn ByteBoard>,
        faults: Faults,
        seed: u64,
        options: &LinkOptions,
    ) -> io::Result<Self> {
        let delay_max = options.timeout * 3;
        let shared = Arc::new(Shared {
            to_board: Pipe::new(faults, seed ^ 0x7C15_9E37_79B9_7F4A, delay_max),
            to_host: Pipe::new(faults, seed ^ 0x2545_F491_4F6C_DD1D, delay_max),
            down: AtomicBool::new(false),
            generation: AtomicU64::new(0),
            shutdown: AtomicBool::new(false),
            record: Mutex::new(Record {
                audit: Audit::default(),
                by_host: HashSet::new(),
                by_board: HashSet::new(),
            }),
        });
        let for_board = Arc::clone(&shared);
        let handle = std::thread::Builder::new()
            .name("mock-board".into())
            .stack_size(8 << 20)
            .spawn(move || board_loop(board, for_board))?;
        let mut rng = SplitMix64::new(seed ^ 0x94D0_49BB_1331_11EB);
        let frames_to_disconnect = (faults.disconnect > 0).then(|| 6 + rng.next_u64() % 55);
        Ok(Self {
            shared,
            board: Some(handle),
            rng,
            disconnects_left: faults.disconnect,
            frames_to_disconnect,
            faults,
        })
    }

    /// What was sent, accepted and done to the frames so far.
    pub fn audit(&self) -> Audit {
        let mut a = lock(&self.shared.record).audit;
        a.to_board = self.shared.to_board.stats();
        a.to_host = self.shared.to_host.stats();
        a
    }

    /// The faults in force.
    pub fn faults(&self) -> Faults {
        self.faults
    }

    fn disconnect(&mut self) {
        self.shared.down.store(true, Ordering::SeqCst);
        self.shared.generation.fetch_add(1, Ordering::SeqCst);
        self.shared.to_board.clear();
        self.shared.to_host.clear();
        lock(&self.shared.record).audit.disconnects += 1;
        self.disconnects_left -= 1;
        self.frames_to_disconnect =
            (self.disconnects_left > 0).then(|| 6 + self.rng.next_u64() % 55);
    }
}

impl Link for MockLink {
    fn send(&mut self, frame: &[u8]) -> io::Result<()> {
        if self.shared.down.load(Ordering::SeqCst) {
            return Err(aborted());
        }
        if let Some(n) = self.frames_to_disconnect.as_mut() {
            if *n == 0 {
                self.disconnect();
                return Err(aborted());
            }
            *n -= 1;
        }
        if frame != b"\n" {
            let mut r = lock(&self.shared.record);
            r.audit.host_sent += 1;
            r.by_host.insert(digest(line_of(frame)));
        }
        self.shared.to_board.send(frame);
        Ok(())
    }

    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        let shared = &self.shared;
        if shared.down.load(Ordering::SeqCst) {
            return Err(aborted());
        }
        let stop = || shared.down.load(Ordering::SeqCst);
        let n = shared.to_host.recv(buf, timeout, &stop);
        if n == 0 && shared.down.load(Ordering::SeqCst) {
            return Err(aborted());
        }
        Ok(n)
    }

    fn reconnect(&mut self) -> io::Result<()> {
        self.shared.to_board.clear();
        self.shared.to_host.clear();
        self.shared.down.store(false, Ordering::SeqCst);
        Ok(())
    }

    fn accepted(&mut self, line: &[u8]) {
        let mut r = lock(&self.shared.record);
        r.audit.host_accepted += 1;
        if !r.by_board.contains(&digest(line)) {
            r.audit.host_accepted_corrupt += 1;
        }
    }

    fn describe(&self) -> String {
        format!("mock link (faults: {})", self.faults)
    }
}

impl Drop for MockLink {
    fn drop(&mut self) {
        self.shared.shutdown.store(true, Ordering::SeqCst);
        self.shared.to_board.ready.notify_all();
        if let Some(h) = self.board.take() {
            let _ = h.join();
        }
    }
}
