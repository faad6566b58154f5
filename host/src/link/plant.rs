//! [`LinkPlant`]: the learner's [`Plant`] over a [`Link`] to a board.
//!
//! One trial (one call of [`Plant::run`]):
//!
//! 1. unless a session is open: reconnect a broken link, send `\n` (the
//!    board drops any partial line), discard what is waiting, `Hello` with
//!    a fresh session nonce (the board's capacities must fit: states,
//!    inputs, intervals, frame length), for a model file's plant its
//!    compiled model (`ModelBegin`, `ModelChunk`s, `ModelEnd`: protocol 3),
//!    and `SetPlantParams`;
//! 2. `LoadSchedule` under a fresh id (refused → the trial fails at once:
//!    the schedule would be refused again);
//! 3. `Run` (its timeout grows with the schedule's final time), answered by
//!    `TrialDone` with the sample count and the terminal state;
//! 4. `RequestSamples` chunk by chunk. The chunk size adapts: halved after
//!    an exchange that needed a resend, grown by one after a clean one, and
//!    a chunk of several samples that has not come through in three tries
//!    is asked for again at half the size (a new request). So a noisy line
//!    gets short frames that pass, a clean one long frames;
//! 5. the measurement must be whole: every sample of the run, each with
//!    `N` states, the last one equal to `TrialDone`'s terminal sample.
//!
//! Every exchange resends its frame (same sequence number) after a silent
//! timeout, and at once after a corrupted line or a `Nack Corrupt`; it
//! fails after `retries` silent timeouts or `resends` corruptions. A failed
//! step abandons the attempt; the next attempt re-opens the session (a
//! broken link is reconnected) and runs the trial again, up to `attempts`
//! times. Then the trial is an error (never a partial measurement), which
//! `run_session` reports, and retries or stops with its state saved.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime};

use mintime_board::frame::{Decoder, MAX_FRAME};
use mintime_board::protocol::{
    decode_response, encode_request, model_requests, Capacities, ErrorCode, NackReason, PlantSetup,
    Request, Response, Timing, WireArc, VERSION,
};
use mintime_board::realtime::{check_instants, Clock};
use mintime_core::learn::plant::SplitMix64;
use mintime_core::learn::{Measurement, Plant};
use mintime_core::{Error, Level, Schedule};
use nalgebra::SVector;
use serde::Serialize;

use super::Link;

/// The most bytes of an earlier session discarded when a session opens.
const DISCARD_LIMIT: usize = 64 * 1024;

/// Tries at one chunk of more than one sample before it is asked for
/// again at half the size.
const CHUNK_TRIES: usize = 3;

/// Timeouts and retry limits of a [`LinkPlant`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkOptions {
    /// How long to wait for an answer before resending.
    pub timeout: Duration,
    /// `Run`'s wait: this ...
    pub run_timeout: Duration,
    /// ... plus this many times the schedule's final time.
    pub run_time_factor: f64,
    /// Silent timeouts per exchange before it fails.
    pub retries: usize,
    /// Resends after corrupted answers per exchange before it fails.
    pub resends: usize,
    /// Attempts at one trial (re-opening the session, reconnecting) within
    /// one [`Plant::run`].
    pub attempts: usize,
    /// How often an exchange still waiting for its answer is reported.
    pub progress_every: Duration,
}

impl LinkOptions {
    /// For the in-process mock board.
    pub fn mock() -> Self {
        Self {
            timeout: Duration::from_millis(15),
            run_timeout: Duration::from_secs(3),
            run_time_factor: 0.0,
            retries: 40,
            resends: 2000,
            attempts: 4,
            progress_every: Duration::from_secs(2),
        }
    }

    /// For a board on a serial line or a socket: the board runs the trial
    /// in real time.
    pub fn serial() -> Self {
        Self {
            timeout: Duration::from_millis(300),
            run_timeout: Duration::from_secs(2),
            run_time_factor: 1.5,
            retries: 20,
            resends: 500,
            attempts: 3,
            progress_every: Duration::from_secs(2),
        }
    }
}

/// What a [`LinkPlant`] has counted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct LinkStats {
    /// Frames written, resends included.
    pub frames_sent: u64,
    /// Answers taken (the awaited sequence number, sound).
    pub frames_accepted: u64,
    /// Lines refused: frame checks (length, CRC, header) or message checks
    /// (JSON, non-finite numbers).
    pub frames_rejected: u64,
    /// Sound frames with another sequence number (late or duplicated).
    pub frames_stale: u64,
    /// `Nack Corrupt` received: the board got a corrupted line.
    pub corrupt_nacks: u64,
    /// Exchanges (requests, not counting resends).
    pub exchanges: u64,
    /// Resends after a silent timeout.
    pub timeouts: u64,
    /// Resends after a corrupted answer or a `Nack Corrupt`.
    pub resends: u64,
    /// Sessions opened (`Hello`).
    pub sessions: u64,
    /// Reconnections of a broken link.
    pub reconnects: u64,
    /// Trials run on the board (`TrialDone` received).
    pub runs: u64,
    /// Trials measured whole and returned.
    pub trials: u64,
    /// Trial attempts abandoned.
    pub failed_attempts: u64,
}

/// Why an attempt failed.
#[derive(Debug)]
enum Fail {
    /// The link broke.
    Io(std::io::Error),
    /// No answer after every retry (to this request), and not a byte.
    Silent(&'static str),
    /// Bytes but no frame answering this request, after every retry: a
    /// board that floods the line, another baud rate, another program.
    Garbage {
        /// The request.
        request: &'static str,
        /// Bytes received meanwhile.
        bytes: u64,
    },
    /// Only corrupted answers.
    Noisy,
    /// The board refused a request for good.
    Refused(NackReason),
    /// The board refused the plant's set-up or its compiled model for
    /// good, saying why: the request and the board's detail.
    RefusedBecause(NackReason, &'static str, String),
    /// The board failed to run.
    Board(ErrorCode),
    /// The board lost our session or state (it restarted): start over.
    Desync(&'static str),
    /// An answer that makes no sense here.
    Protocol(&'static str),
    /// The board cannot do what is asked (its timer, its limits): refused
    /// before the trial starts.
    Limit(Error),
    /// The board has never answered on this link: trying again cannot
    /// help (the inner failure says how it failed).
    Unreachable(Box<Fail>),
}

impl Fail {
    /// Whether another attempt cannot help.
    fn is_final(&self) -> bool {
        matches!(
            self,
            Fail::Refused(_)
                | Fail::RefusedBecause(..)
                | Fail::Board(_)
                | Fail::Limit(_)
                | Fail::Unreachable(_)
        )
    }

    /// The static reason for the core error.
    fn reason(&self) -> &'static str {
        match self {
            Fail::Io(_) => "link: the link to the board broke",
            Fail::Silent(_) => "link: no answer from the board",
            Fail::Garbage { .. } => {
                "link: the board sends bytes but no answer (another baud rate or program?)"
            }
            Fail::Unreachable(inner) => match **inner {
                Fail::Garbage { .. } => {
                    "link: the board never answered: it sends bytes but no frame (another baud rate or program?)"
                }
                Fail::Noisy => {
                    "link: the board never answered: it sends only broken lines (another baud rate or program?)"
                }
                _ => "link: the board never answered (not a byte: powered, flashed, this port?)",
            },
            Fail::Noisy => "link: only corrupted answers from the board",
            Fail::Refused(NackReason::InvalidSchedule) => "link: the board refused the schedule",
            Fail::Refused(NackReason::Capacity) => {
                "link: the schedule exceeds the board's capacity"
            }
            Fail::Refused(NackReason::InvalidParams) => "link: the board refused the plant setup",
            Fail::Refused(NackReason::Version) => "link: the board speaks another protocol version",
            Fail::Refused(_) => "link: the board refused a request",
            Fail::RefusedBecause(NackReason::InvalidParams, ..) => {
                "link: the board refused the plant setup"
            }
            Fail::RefusedBecause(..) => "link: the board refused the compiled model",
            Fail::Board(_) => "link: the trial failed on the board",
            Fail::Desync(r) | Fail::Protocol(r) => r,
            Fail::Limit(_) => "link: the board cannot execute the trial",
        }
    }

    fn detail(&self) -> String {
        match self {
            Fail::Io(e) => format!("{}: {e}", self.reason()),
            Fail::Refused(r) => format!("{} ({r:?})", self.reason()),
            Fail::RefusedBecause(r, request, detail) => {
                format!("{} ({r:?} to {request}: {detail})", self.reason())
            }
            Fail::Board(c) => format!("{} ({c:?})", self.reason()),
            Fail::Silent(r) => format!("{} (to {r})", self.reason()),
            Fail::Garbage { request, bytes } => {
                format!(
                    "{} ({bytes} bytes, none of them an answer to {request})",
                    self.reason()
                )
            }
            Fail::Unreachable(inner) => format!("{}: {}", self.reason(), inner.detail()),
            Fail::Limit(e) => format!("{}: {e}", self.reason()),
            _ => self.reason().to_string(),
        }
    }
}

fn kind<const K: usize>(r: &Request<K>) -> &'static str {
    match r {
        Request::Hello { .. } => "Hello",
        Request::SetPlantParams(_) => "SetPlantParams",
        Request::LoadSchedule { .. } => "LoadSchedule",
        Request::Run { .. } => "Run",
        Request::RequestSamples { .. } => "RequestSamples",
        Request::Abort => "Abort",
        Request::ModelBegin { .. } => "ModelBegin",
        Request::ModelChunk { .. } => "ModelChunk",
        Request::ModelEnd => "ModelEnd",
    }
}

/// Silent timeouts and corrupted answers charged to one exchange (or one
/// chunk, over its re-issued requests).
#[derive(Default)]
struct Budget {
    silent: usize,
    corrupt: usize,
}

/// What waiting for an answer gave.
enum Wait {
    Answer(Box<Response>),
    Corrupt,
    Silence,
}

/// The learner's plant over a link to a board with `N`-state samples.
pub struct LinkPlant<L: Link> {
    link: L,
    setup: PlantSetup,
    /// The compiled model the set-up names, as sent (postcard bytes).
    model: Option<Vec<u8>>,
    options: LinkOptions,
    decoder: Box<Decoder<MAX_FRAME>>,
    /// Received bytes not yet decoded (after an answer mid-buffer).
    backlog: Vec<u8>,
    tx: Vec<u8>,
    seq: u32,
    run_id: u32,
    capacities: Option<Capacities>,
    broken: bool,
    chunk: usize,
    nonce: SplitMix64,
    stats: Arc<Mutex<LinkStats>>,
    failures: Vec<String>,
    timing: Arc<Mutex<Vec<Timing>>>,
    /// Bytes received during the current exchange.
    exchange_bytes: u64,
    /// Told how a long wait is going (see [`LinkPlant::on_progress`]).
    progress: Option<Progress>,
}

/// A callback told, every [`LinkOptions::progress_every`] of an
/// unanswered exchange, what the link is waiting for.
pub type Progress = Box<dyn FnMut(&str) + Send>;

impl<L: Link> LinkPlant<L> {
    /// A plant over `link`, set up with `setup` on every session.
    pub fn new(link: L, setup: PlantSetup, options: LinkOptions) -> Self {
        let seed = SystemTime::now()
            .duration_since(SystemTime::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64)
            ^ ((std::process::id() as u64) << 32);
        Self {
            link,
            setup,
            model: None,
            options,
            decoder: Box::new(Decoder::new()),
            backlog: Vec::new(),
            tx: vec![0; MAX_FRAME + 1],
            seq: 0,
            run_id: 0,
            capacities: None,
            broken: false,
            // Clamped to the board's chunk size; kept across sessions.
            chunk: usize::MAX,
            nonce: SplitMix64::new(seed),
            stats: Arc::new(Mutex::new(LinkStats::default())),
            failures: Vec::new(),
            timing: Arc::new(Mutex::new(Vec::new())),
            exchange_bytes: 0,
            progress: None,
        }
    }

    /// Sends `bytes`, a compiled model ([`mintime_board::protocol::encode_model`]),
    /// on every session before the set-up, which must name it.
    pub fn with_model(mut self, bytes: Vec<u8>) -> Self {
        self.model = Some(bytes);
        self
    }

    /// Reports each exchange that has waited
    /// [`LinkOptions::progress_every`] without an answer, and as often
    /// after, to `progress`.
    pub fn on_progress(&mut self, progress: Progress) {
        self.progress = Some(progress);
    }

    /// What was counted.
    pub fn stats(&self) -> LinkStats {
        *self.stats.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// A handle on the counts (for a caller that hands the plant away).
    pub fn stats_handle(&self) -> Arc<Mutex<LinkStats>> {
        Arc::clone(&self.stats)
    }

    /// How each trial the board ran kept time (`TrialDone`), shared with
    /// a caller that hands the plant away.
    pub fn timing_handle(&self) -> Arc<Mutex<Vec<Timing>>> {
        Arc::clone(&self.timing)
    }

    /// Why each abandoned attempt failed.
    pub fn failures(&self) -> &[String] {
        &self.failures
    }

    /// The link.
    pub fn link(&self) -> &L {
        &self.link
    }

    fn count(&self, f: impl FnOnce(&mut LinkStats)) {
        f(&mut self.stats.lock().unwrap_or_else(|e| e.into_inner()))
    }

    fn next_seq(&mut self) -> u32 {
        // 0 is the board's "Corrupt" number: never used for a request.
        self.seq = self.seq.wrapping_add(1).max(1);
        self.seq
    }

    fn send_frame(&mut self, n: usize) -> Result<(), Fail> {
        self.count(|s| s.frames_sent += 1);
        let result = self.link.send(&self.tx[..n]);
        result.map_err(|e| {
            self.broken = true;
            Fail::Io(e)
        })
    }

    /// Waits up to `timeout` for the answer numbered `seq`.
    fn wait(&mut self, seq: u32, timeout: Duration) -> Result<Wait, Fail> {
        let deadline = Instant::now() + timeout;
        let mut buf = [0u8; 4096];
        loop {
            let bytes = if self.backlog.is_empty() {
                let left = deadline.saturating_duration_since(Instant::now());
                if left.is_zero() {
                    return Ok(Wait::Silence);
                }
                match self.link.recv(&mut buf, left) {
                    Ok(0) => continue,
                    Ok(n) => {
                        self.exchange_bytes += n as u64;
                        buf[..n].to_vec()
                    }
                    Err(e) => {
                        self.broken = true;
                        return Err(Fail::Io(e));
                    }
                }
            } else {
                std::mem::take(&mut self.backlog)
            };
            for (i, &b) in bytes.iter().enumerate() {
                let outcome = match self.decoder.push(b) {
                    None => continue,
                    Some(Err(_)) => Some(Wait::Corrupt),
                    Some(Ok(frame)) => {
                        self.link.accepted(frame.line);
                        match decode_response(frame.payload) {
                            Err(_) => Some(Wait::Corrupt),
                            Ok(r) if frame.seq == seq => Some(Wait::Answer(Box::new(r))),
                            Ok(Response::Nack {
                                reason: NackReason::Corrupt,
                                ..
                            }) => {
                                self.count(|s| s.corrupt_nacks += 1);
                                Some(Wait::Corrupt)
                            }
                            Ok(_) => {
                                self.count(|s| s.frames_stale += 1);
                                None
                            }
                        }
                    }
                };
                match outcome {
                    None => {}
                    Some(w) => {
                        match &w {
                            Wait::Answer(_) => self.count(|s| s.frames_accepted += 1),
                            _ => self.count(|s| s.frames_rejected += 1),
                        }
                        self.backlog = bytes[i + 1..].to_vec();
                        return Ok(w);
                    }
                }
            }
        }
    }

    /// One exchange; returns the answer and whether it needed a resend.
    fn transact<const K: usize>(
        &mut self,
        request: &Request<K>,
        timeout: Duration,
    ) -> Result<(Response, bool), Fail> {
        let mut budget = Budget::default();
        self.exchange(request, timeout, &mut budget, usize::MAX)?
            .ok_or(Fail::Silent(kind(request)))
    }

    /// Sends `request` and waits for its answer, resending it up to
    /// `tries − 1` times (`Ok(None)`: no answer in `tries`), charging
    /// silent timeouts and corrupted answers to `budget` (whose limits are
    /// the options' `retries` and `resends`).
    fn exchange<const K: usize>(
        &mut self,
        request: &Request<K>,
        timeout: Duration,
        budget: &mut Budget,
        tries: usize,
    ) -> Result<Option<(Response, bool)>, Fail> {
        let seq = self.next_seq();
        let n = encode_request(seq, request, &mut self.tx)
            .map_err(|_| Fail::Protocol("link: a request does not fit a frame"))?;
        if let Some(c) = self.capacities {
            if n - 1 > c.max_frame as usize {
                return Err(Fail::Protocol(
                    "link: a request exceeds the board's frame length",
                ));
            }
        }
        self.count(|s| s.exchanges += 1);
        self.send_frame(n)?;
        self.exchange_bytes = 0;
        let started = Instant::now();
        let mut reported = started;
        let mut troubled = false;
        for attempt in 1..=tries.max(1) {
            match self.wait(seq, timeout)? {
                Wait::Answer(r) => return Ok(Some((*r, troubled))),
                Wait::Corrupt => {
                    budget.corrupt += 1;
                    if budget.corrupt > self.options.resends {
                        return Err(Fail::Noisy);
                    }
                    self.count(|s| s.resends += 1);
                }
                Wait::Silence => {
                    budget.silent += 1;
                    if budget.silent > self.options.retries {
                        return Err(if self.exchange_bytes > 0 {
                            Fail::Garbage {
                                request: kind(request),
                                bytes: self.exchange_bytes,
                            }
                        } else {
                            Fail::Silent(kind(request))
                        });
                    }
                    self.count(|s| s.timeouts += 1);
                }
            }
            if reported.elapsed() >= self.options.progress_every {
                reported = Instant::now();
                let message = format!(
                    "waiting for the board's answer to {} for {:.0} s ({} of {} resends after silence, {} bytes received meanwhile)",
                    kind(request),
                    started.elapsed().as_secs_f64(),
                    budget.silent,
                    self.options.retries,
                    self.exchange_bytes
                );
                if let Some(progress) = self.progress.as_mut() {
                    progress(&message);
                }
            }
            troubled = true;
            if attempt < tries {
                self.send_frame(n)?;
            }
        }
        Ok(None)
    }

    /// Opens a session: reconnect if broken, flush, `Hello`,
    /// `SetPlantParams`.
    fn open<const N: usize>(&mut self, inputs: usize, intervals: usize) -> Result<(), Fail> {
        self.capacities = None;
        if self.broken {
            self.count(|s| s.reconnects += 1);
            self.link.reconnect().map_err(Fail::Io)?;
            self.broken = false;
        }
        self.link.send(b"\n").map_err(|e| {
            self.broken = true;
            Fail::Io(e)
        })?;
        // Whatever is waiting belongs to an earlier session; a board that
        // floods the line would keep this going forever, so it is bounded
        // (what is left is refused frame by frame).
        let mut buf = [0u8; 4096];
        let mut discarded = 0usize;
        while discarded < DISCARD_LIMIT {
            let n = self.link.recv(&mut buf, Duration::ZERO).map_err(|e| {
                self.broken = true;
                Fail::Io(e)
            })?;
            if n == 0 {
                break;
            }
            discarded += n;
        }
        self.backlog.clear();
        self.decoder.reset();
        let session = self.nonce.next_u64() as u32;
        self.count(|s| s.sessions += 1);
        let hello = Request::<1>::Hello {
            version: VERSION,
            session,
        };
        let answered_before = self.stats().frames_accepted > 0;
        let hello_answer = match self.transact(&hello, self.options.timeout) {
            Err(fail @ (Fail::Silent(_) | Fail::Garbage { .. } | Fail::Noisy))
                if !answered_before =>
            {
                return Err(Fail::Unreachable(Box::new(fail)))
            }
            r => r?,
        };
        let caps = match hello_answer.0 {
            Response::Hello {
                version,
                session: s,
                capacities,
            } if s == session => {
                if version != VERSION {
                    return Err(Fail::Refused(NackReason::Version));
                }
                capacities
            }
            Response::Nack { reason, .. } => return Err(Fail::Refused(reason)),
            _ => return Err(Fail::Protocol("link: unexpected answer to Hello")),
        };
        // A board runs a model of at most its states (protocol 3), and
        // reports the model's.
        if (caps.states as usize) < N
            || caps.inputs as usize != inputs
            || (caps.max_intervals as usize) < intervals
            || caps.max_chunk == 0
            || caps.max_samples < 2
        {
            return Err(Fail::Refused(NackReason::Capacity));
        }
        if caps.clock_hz > 0 {
            // A real-time board: the sample period on its timer, no noise.
            let clock = Clock::new(caps.clock_hz).map_err(Fail::Limit)?;
            clock
                .period_counts(self.setup.period)
                .map_err(Fail::Limit)?;
            if self.setup.noise != 0.0 {
                return Err(Fail::Limit(Error::InvalidSettings {
                    reason: "the board measures without simulated noise: noise must be 0",
                }));
            }
        }
        self.capacities = Some(caps);
        if let Some(bytes) = self.model.take() {
            let sent = self.send_model(&bytes, &caps);
            self.model = Some(bytes);
            sent?;
        }
        let setup = Request::<1>::SetPlantParams(self.setup.clone());
        match self.transact(&setup, self.options.timeout)?.0 {
            Response::Ack => Ok(()),
            Response::Nack { reason, detail } => Err(Fail::RefusedBecause(
                reason,
                "SetPlantParams",
                detail.as_str().into(),
            )),
            _ => Err(Fail::Protocol("link: unexpected answer to SetPlantParams")),
        }
    }

    /// Sends the compiled model: `ModelBegin`, its chunks, `ModelEnd`,
    /// each answered by `Ack`; refused at once (before any byte goes) when
    /// it exceeds the board's `max_model_bytes`.
    fn send_model(&mut self, bytes: &[u8], caps: &Capacities) -> Result<(), Fail> {
        if bytes.len() > caps.max_model_bytes as usize {
            return Err(Fail::Limit(Error::Capacity {
                what: "compiled model bytes (the board's max_model_bytes; 0: built-in models only)",
                capacity: caps.max_model_bytes as usize,
            }));
        }
        for request in model_requests::<1>(bytes) {
            match self.transact(&request, self.options.timeout)?.0 {
                Response::Ack => {}
                Response::Nack { reason, detail } => {
                    return Err(Fail::RefusedBecause(
                        reason,
                        kind(&request),
                        detail.as_str().into(),
                    ))
                }
                _ => return Err(Fail::Protocol("link: unexpected answer to a model request")),
            }
        }
        Ok(())
    }

    fn attempt<const N: usize, const K: usize, const S: usize>(
        &mut self,
        trial: usize,
        schedule: &Schedule<K>,
        out: &mut Measurement<N, S>,
    ) -> Result<(), Fail> {
        out.clear();
        if self.capacities.is_none() {
            self.open::<N>(schedule.inputs(), schedule.len())?;
        }
        let caps = self.capacities.ok_or(Fail::Desync("link: no session"))?;
        if schedule.len() > caps.max_intervals as usize {
            return Err(Fail::Refused(NackReason::Capacity));
        }
        if caps.clock_hz > 0 {
            let clock = Clock::new(caps.clock_hz).map_err(Fail::Limit)?;
            check_instants(schedule, &clock).map_err(Fail::Limit)?;
        }
        let mut arcs: heapless::Vec<WireArc, K> = heapless::Vec::new();
        for a in schedule.arcs() {
            let level = match a.level {
                Level::Upper => 1,
                Level::Lower => -1,
            };
            // As many as the schedule holds.
            let _ = arcs.push(WireArc(a.input as u8, level, a.duration));
        }
        self.run_id = self.run_id.wrapping_add(1);
        let id = self.run_id;
        let desync = |r: NackReason| match r {
            NackReason::NoSession | NackReason::BadState | NackReason::WrongId => {
                Fail::Desync("link: the board lost the session")
            }
            r => Fail::Refused(r),
        };
        match self
            .transact(&Request::LoadSchedule { id, arcs }, self.options.timeout)?
            .0
        {
            Response::Ack => {}
            Response::Nack { reason, .. } => return Err(desync(reason)),
            _ => return Err(Fail::Protocol("link: unexpected answer to LoadSchedule")),
        }
        let trial_no = u32::try_from(trial).map_err(|_| Fail::Protocol("link: trial number"))?;
        let run_wait = self.options.run_timeout
            + Duration::from_secs_f64(
                (self.options.run_time_factor * schedule.tf()).clamp(0.0, 86_400.0),
            );
        let (total, terminal) = match self
            .transact(
                &Request::<K>::Run {
                    id,
                    trial: trial_no,
                },
                run_wait,
            )?
            .0
        {
            Response::TrialDone {
                run,
                trial: t,
                samples,
                tf,
                terminal,
                timing,
            } if run == id && t == trial_no && tf == terminal.0 => {
                self.timing
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .push(timing);
                (samples as usize, terminal)
            }
            Response::Nack { reason, .. } => return Err(desync(reason)),
            Response::Error { code } => return Err(Fail::Board(code)),
            _ => return Err(Fail::Protocol("link: unexpected answer to Run")),
        };
        self.count(|s| s.runs += 1);
        if total < 2 || total > S || total > caps.max_samples as usize {
            return Err(Fail::Protocol(
                "link: the board recorded an impossible number of samples",
            ));
        }
        let max_chunk = (caps.max_chunk as usize).max(1);
        let mut index = 0usize;
        while index < total {
            // A chunk that does not come through in a few tries is asked
            // for again, halved (long frames rarely pass a noisy line).
            let mut budget = Budget::default();
            let (count, answer, troubled) = loop {
                let count = self.chunk.clamp(1, max_chunk).min(total - index);
                let request = Request::<K>::RequestSamples {
                    run: id,
                    start: index as u32,
                    count: count as u16,
                };
                let tries = if count > 1 { CHUNK_TRIES } else { usize::MAX };
                match self.exchange(&request, self.options.timeout, &mut budget, tries)? {
                    Some((answer, troubled)) => break (count, answer, troubled),
                    None => self.chunk = (count / 2).max(1),
                }
            };
            let samples = match answer {
                Response::TrajectorySamples {
                    run,
                    start,
                    total: t,
                    samples,
                } if run == id
                    && start as usize == index
                    && t as usize == total
                    && !samples.is_empty()
                    && samples.len() <= count =>
                {
                    samples
                }
                Response::Nack { reason, .. } => return Err(desync(reason)),
                _ => return Err(Fail::Protocol("link: unexpected answer to RequestSamples")),
            };
            for s in &samples {
                if s.1.len() != N {
                    return Err(Fail::Protocol(
                        "link: a sample has the wrong number of states",
                    ));
                }
                out.push(s.0, &SVector::<f64, N>::from_column_slice(&s.1))
                    .map_err(|_| Fail::Protocol("link: too many samples"))?;
            }
            index += samples.len();
            self.chunk = if troubled {
                (count / 2).max(1)
            } else {
                (count + 1).min(max_chunk)
            };
        }
        let last = out
            .len()
            .checked_sub(1)
            .ok_or(Fail::Protocol("link: no samples"))?;
        if out.len() != total
            || out.times()[last] != terminal.0
            || out.states()[last].as_slice() != terminal.1.as_slice()
        {
            return Err(Fail::Protocol(
                "link: the samples do not end at the board's terminal state",
            ));
        }
        Ok(())
    }
}

impl<L: Link, const N: usize, const K: usize, const S: usize> Plant<N, K, S> for LinkPlant<L> {
    fn run(
        &mut self,
        trial: usize,
        schedule: &Schedule<K>,
        out: &mut Measurement<N, S>,
    ) -> Result<(), Error> {
        let mut last = Fail::Silent("anything");
        for _ in 0..self.options.attempts.max(1) {
            match self.attempt(trial, schedule, out) {
                Ok(()) => {
                    self.count(|s| s.trials += 1);
                    return Ok(());
                }
                Err(fail) => {
                    out.clear();
                    self.count(|s| s.failed_attempts += 1);
                    self.failures
                        .push(format!("trial {trial}: {}", fail.detail()));
                    // Start the next attempt with a fresh session.
                    self.capacities = None;
                    let stop = fail.is_final();
                    last = fail;
                    if stop {
                        break;
                    }
                }
            }
        }
        match last {
            Fail::Limit(e) => Err(e),
            // The board refused the set-up or the compiled model for good,
            // saying why: the run cannot go on, and its message carries
            // the board's reason (leaked once: it ends the session).
            fail @ Fail::RefusedBecause(..) => Err(Error::InvalidSettings {
                reason: Box::leak(fail.detail().into_boxed_str()),
            }),
            fail @ Fail::Unreachable(_) => Err(Error::Unreachable {
                reason: fail.reason(),
            }),
            last => Err(Error::BadMeasurement {
                reason: last.reason(),
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learning::{Experiment, LearnerKind, CAPACITY, SAMPLES};
    use crate::link::{acrobot_board, plant_setup, AcrobotBoard};
    use mintime_board::frame::{encode, parse_line};
    use mintime_core::learn::SimulatedPlant;
    use mintime_core::models::{acrobot, Acrobot};

    /// A board that precedes the first answer to every request with
    /// forgeries: the answer's payload under another sequence number, a
    /// `TrialDone` with a `null` under the right one, and an oversized
    /// line.
    struct Forger {
        board: Box<AcrobotBoard>,
        inbox: Vec<u8>,
        forged: std::collections::HashSet<u32>,
    }

    impl Link for Forger {
        fn send(&mut self, frame: &[u8]) -> std::io::Result<()> {
            let mut out = Vec::new();
            let forged = &mut self.forged;
            self.board.receive(frame, &mut |f: &[u8]| {
                let real = parse_line(&f[..f.len() - 1]).unwrap();
                if !forged.insert(real.seq) {
                    out.extend_from_slice(f);
                    return;
                }
                let mut buf = [0u8; MAX_FRAME + 1];
                let json = std::str::from_utf8(real.payload).unwrap();
                let n = encode(real.seq.wrapping_add(7), &RawJson(json), true, &mut buf).unwrap();
                out.extend_from_slice(&buf[..n]);
                let null = r#"{"TrialDone":{"run":1,"trial":0,"samples":2,"tf":null,"terminal":[1.0,[0.0,0.0,0.0,0.0]],"timing":{"deadline_misses":0,"switch_error_max_s":0.0,"tick_busy_max_s":0.0}}}"#;
                let n = encode(real.seq, &RawJson(null), true, &mut buf).unwrap();
                out.extend_from_slice(&buf[..n]);
                out.extend(std::iter::repeat_n(b'7', MAX_FRAME + 10));
                out.push(b'\n');
                out.extend_from_slice(f);
            });
            self.inbox.extend(out);
            Ok(())
        }
        fn recv(&mut self, buf: &mut [u8], _: Duration) -> std::io::Result<usize> {
            let n = buf.len().min(self.inbox.len());
            buf[..n].copy_from_slice(&self.inbox[..n]);
            self.inbox.drain(..n);
            Ok(n)
        }
        fn reconnect(&mut self) -> std::io::Result<()> {
            Ok(())
        }
        fn describe(&self) -> String {
            "forger".into()
        }
    }

    /// Serializes pre-written JSON as it is (serde-json-core has no raw
    /// value type): a string serializer would quote it, so write it through
    /// a newtype whose `Serialize` emits the tokens of the parsed value.
    struct RawJson<'a>(&'a str);

    impl Serialize for RawJson<'_> {
        fn serialize<Ser: serde::Serializer>(&self, s: Ser) -> Result<Ser::Ok, Ser::Error> {
            // Re-encode through serde_json's value, which keeps `null`.
            let v: serde_json::Value =
                serde_json::from_str(self.0).map_err(serde::ser::Error::custom)?;
            v.serialize(s)
        }
    }

    /// A board that never answers: silent, or flooding the line with bytes
    /// that never make a frame (no newline), or with broken lines.
    struct Dead {
        flood: Option<&'static [u8]>,
    }

    impl Link for Dead {
        fn send(&mut self, _: &[u8]) -> std::io::Result<()> {
            Ok(())
        }
        fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> std::io::Result<usize> {
            match self.flood {
                None => {
                    std::thread::sleep(timeout);
                    Ok(0)
                }
                Some(bytes) => {
                    std::thread::sleep(timeout.min(Duration::from_millis(1)));
                    let n = buf.len().min(bytes.len());
                    buf[..n].copy_from_slice(&bytes[..n]);
                    Ok(n)
                }
            }
        }
        fn reconnect(&mut self) -> std::io::Result<()> {
            Ok(())
        }
        fn describe(&self) -> String {
            "dead".into()
        }
    }

    /// The failure of one trial on `link`, how long it took, and the
    /// progress reports meanwhile.
    fn fail_on<L: Link>(link: L) -> (Error, Vec<String>, Duration, LinkStats) {
        let experiment = Experiment::paper(LearnerKind::Exact);
        let options = LinkOptions {
            progress_every: Duration::from_millis(100),
            ..LinkOptions::mock()
        };
        let mut plant = LinkPlant::new(link, plant_setup(&experiment).unwrap(), options);
        let reports = Arc::new(Mutex::new(Vec::new()));
        let sink = reports.clone();
        plant.on_progress(Box::new(move |m| sink.lock().unwrap().push(m.to_string())));
        let schedule = Schedule::<CAPACITY>::from_signed(&acrobot::PAPER_LEARNED).unwrap();
        let mut got = Box::new(Measurement::<4, SAMPLES>::new());
        let started = Instant::now();
        let error = Plant::<4, CAPACITY, SAMPLES>::run(&mut plant, 0, &schedule, &mut got)
            .expect_err("a dead board cannot run a trial");
        let reports = reports.lock().unwrap().clone();
        (error, reports, started.elapsed(), plant.stats())
    }

    #[test]
    fn a_board_that_never_answers_is_named_and_fails_in_one_attempt() {
        let cases: [(Option<&'static [u8]>, &str); 3] = [
            (None, "not a byte"),
            (Some(&[b'A'; 64]), "sends bytes but no frame"),
            (Some(b"7 0000 {}\n"), "only broken lines"),
        ];
        for (flood, named) in cases {
            let (error, reports, took, stats) = fail_on(Dead { flood });
            let message = error.to_string();
            assert!(
                matches!(error, Error::Unreachable { .. }) && message.contains(named),
                "{flood:?}: {message}"
            );
            // One Hello exchange: no second attempt at a board that never
            // spoke (41 silent waits of 15 ms, or 2000 broken lines).
            assert_eq!(stats.sessions, 1, "{stats:?}");
            assert!(took < Duration::from_secs(4), "{took:?}");
            if flood.is_none_or(|b| !b.ends_with(b"\n")) {
                assert!(
                    reports.iter().any(|r| r.contains("answer to Hello")),
                    "{reports:?}"
                );
            }
        }
    }

    #[test]
    fn forged_frames_are_never_taken() {
        let experiment = Experiment::paper(LearnerKind::Exact);
        let forger = Forger {
            board: acrobot_board(),
            inbox: Vec::new(),
            forged: Default::default(),
        };
        let mut plant = LinkPlant::new(
            forger,
            plant_setup(&experiment).unwrap(),
            LinkOptions::mock(),
        );
        let schedule = Schedule::<CAPACITY>::from_signed(&acrobot::PAPER_LEARNED).unwrap();
        let mut got = Box::new(Measurement::<4, SAMPLES>::new());
        Plant::<4, CAPACITY, SAMPLES>::run(&mut plant, 0, &schedule, &mut got).unwrap();
        let mut direct = SimulatedPlant::<_, 4, 1>::new(
            Acrobot::new(experiment.acrobot_plant().unwrap()).unwrap(),
            acrobot::x0(),
            experiment.period,
            0.0,
            1,
        )
        .unwrap();
        let mut want = Box::new(Measurement::<4, SAMPLES>::new());
        Plant::<4, CAPACITY, SAMPLES>::run(&mut direct, 0, &schedule, &mut want).unwrap();
        assert_eq!(got, want);
        let s = plant.stats();
        // Every exchange saw its three forgeries: one stale, two refused
        // (the null, the oversized line), each refusal costing a resend
        // (whose answers are stale in the next exchange).
        assert_eq!(s.frames_rejected, 2 * s.exchanges, "{s:?}");
        assert_eq!(s.frames_sent, 3 * s.exchanges, "{s:?}");
        assert!(s.frames_stale >= 3 * s.exchanges - 2, "{s:?}");
        assert_eq!(s.frames_accepted, s.exchanges);
    }
}
