//! The board's side of the protocol: a state machine from decoded requests
//! to responses ([`Service`]), and the same behind a byte stream
//! ([`Board`]: decoder, service, encoder), generic over the
//! [`BoardPlant`]. The host's mock link, a pseudo-terminal test and a
//! microcontroller's firmware all run this code.
//!
//! Sessions and sequence numbers (see [`crate`] for the whole
//! exchange):
//!
//! - `Hello` with a session nonce other than the current one opens a new
//!   session: everything is forgotten (plant setup, schedule, samples),
//!   and its sequence number becomes the reference. A `Hello` of another
//!   protocol version is refused (`Nack Version`) and opens nothing.
//! - Any other request, and a `Hello` of the current session, is handled
//!   by its sequence number `s` against the last handled one `l` (wrapping
//!   `u32` arithmetic): `s` after `l` is handled and its response kept; `s
//!   = l` is a retransmission and gets the kept response again, without
//!   acting twice (a repeated `Run` does not run twice); `s` before `l` is
//!   stale (a delayed or duplicated old frame) and is dropped.
//! - A line that fails the frame checks is answered with `Nack Corrupt` at
//!   sequence number 0 (a hint for the host to resend at once); a sound
//!   frame whose JSON is not a request with `Nack Malformed` at its own.
//! - `Run` starts the trial; its `TrialDone` goes out when the trial has
//!   ended ([`Service::poll`], at once on a simulation, `tf` later on a
//!   real-time board). Meanwhile a retransmitted `Run` gets no answer (the
//!   answer is coming), `Abort` or a new session stops the trial, and any
//!   other request is refused with `Nack BadState`.
//! - A compiled model arrives in `ModelBegin`, `ModelChunk`s and
//!   `ModelEnd` ([`crate::protocol`]'s module docs): the bytes gather in
//!   the service's buffer of [`MAX_MODEL_BYTES`] (the declared size is
//!   checked against the plant's [`BoardPlant::max_model_bytes`] before
//!   any is stored), and only a model that passed every check reaches the
//!   plant ([`BoardPlant::hold_model`]). A new session drops a transfer
//!   under way, not the model the plant holds.

use heapless::Vec;

use super::frame::{Decoder, MAX_FRAME};
use super::plants::BoardPlant;
use super::protocol::{
    decode_hex, decode_request, encode_response, Capacities, ErrorCode, NackReason, PlantSetup,
    Request, Response, MAX_CHUNK, MAX_MODEL_BYTES, MAX_MODEL_INSTRUCTIONS, VERSION,
};
use crate::crc::Crc32;
use crate::model::{BoardCompiled, HeldModel};
use crate::plants::TrialReport;
use mintime_core::schedule::{Arc, Schedule};
use mintime_core::{Error, Level};

/// What the board has counted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ServiceStats {
    /// Requests handled (new sequence numbers).
    pub handled: u64,
    /// Retransmissions answered from the kept response.
    pub repeated: u64,
    /// Stale requests dropped.
    pub stale: u64,
    /// Sessions opened.
    pub sessions: u64,
    /// Trials run.
    pub runs: u64,
    /// Lines refused by the frame checks.
    pub corrupt: u64,
    /// Sound frames that were not requests.
    pub malformed: u64,
}

/// The last run.
#[derive(Clone, Copy, Debug, PartialEq)]
struct RunInfo {
    id: u32,
    samples: u32,
}

/// A compiled model on its way in: its declared size and CRC, and the
/// bytes received so far (in order) in a buffer of [`MAX_MODEL_BYTES`].
#[derive(Clone, Debug)]
struct Transfer {
    /// `(bytes, crc)` of the `ModelBegin` under way; `None`: none is.
    declared: Option<(usize, u32)>,
    received: usize,
    buffer: [u8; MAX_MODEL_BYTES],
}

/// The request-to-response state machine over plant `P`, for schedules of
/// up to `K` intervals.
#[derive(Clone, Debug)]
pub struct Service<P, const K: usize> {
    plant: P,
    session: Option<u32>,
    last_seq: u32,
    kept: Option<Response>,
    loaded: Option<(u32, Schedule<K>)>,
    done: Option<RunInfo>,
    /// The trial under way: its `Run`'s sequence number, id and trial.
    running: Option<(u32, u32, u32)>,
    transfer: Transfer,
    stats: ServiceStats,
}

fn nack(reason: NackReason) -> Response {
    Response::nack(reason)
}

impl<P: BoardPlant, const K: usize> Service<P, K> {
    /// A service with no session.
    pub fn new(plant: P) -> Self {
        Self {
            plant,
            session: None,
            last_seq: 0,
            kept: None,
            loaded: None,
            done: None,
            running: None,
            transfer: Transfer {
                declared: None,
                received: 0,
                buffer: [0; MAX_MODEL_BYTES],
            },
            stats: ServiceStats::default(),
        }
    }

    /// The plant.
    pub fn plant(&self) -> &P {
        &self.plant
    }

    /// What was counted.
    pub fn stats(&self) -> ServiceStats {
        self.stats
    }

    /// The board's sizes.
    pub fn capacities(&self) -> Capacities {
        Capacities {
            states: self.plant.states().min(u8::MAX as usize) as u8,
            inputs: self.plant.inputs().min(u8::MAX as usize) as u8,
            max_intervals: K.min(u16::MAX as usize) as u16,
            max_samples: self.plant.max_samples().min(u32::MAX as usize) as u32,
            max_frame: MAX_FRAME as u16,
            max_chunk: MAX_CHUNK as u8,
            max_model_bytes: self.max_model_bytes() as u32,
            clock_hz: self.plant.clock_hz(),
        }
    }

    /// The largest compiled model the board takes: the plant's, within
    /// the transfer buffer.
    fn max_model_bytes(&self) -> usize {
        self.plant.max_model_bytes().min(MAX_MODEL_BYTES)
    }

    /// Whether a trial is under way.
    pub fn running(&self) -> bool {
        self.running.is_some()
    }

    /// The answer to the `Run` under way once its trial has ended, with
    /// its sequence number; `None` while it runs (or when none does).
    pub fn poll(&mut self) -> Option<(u32, Response)> {
        let (seq, id, trial) = self.running?;
        let result = self.plant.poll()?;
        self.running = None;
        let r = self.finish(id, trial, result);
        if self.last_seq == seq {
            self.kept = Some(r.clone());
        }
        Some((seq, r))
    }

    /// Whether a schedule is loaded (otherwise the plant gets the safe
    /// input).
    pub fn loaded(&self) -> Option<u32> {
        self.loaded.as_ref().map(|l| l.0)
    }

    /// Handles request `seq`; returns the response to send (with the same
    /// sequence number), or `None` for a stale request.
    pub fn handle(&mut self, seq: u32, request: Request<K>) -> Option<Response> {
        if let Request::Hello { version, session } = request {
            if self.session != Some(session) {
                if version != VERSION {
                    return Some(nack(NackReason::Version));
                }
                self.session = Some(session);
                self.last_seq = seq;
                self.loaded = None;
                self.done = None;
                self.running = None;
                self.transfer.declared = None;
                self.plant.abort();
                self.stats.sessions += 1;
                self.stats.handled += 1;
                let r = self.hello(session);
                self.kept = Some(r.clone());
                return Some(r);
            }
        }
        if self.session.is_none() {
            return Some(nack(NackReason::NoSession));
        }
        let ahead = seq.wrapping_sub(self.last_seq) as i32;
        if ahead < 0 {
            self.stats.stale += 1;
            return None;
        }
        if ahead == 0 {
            self.stats.repeated += 1;
            // While the trial runs its answer is not there yet.
            return self.kept.clone();
        }
        self.stats.handled += 1;
        self.last_seq = seq;
        self.kept = None;
        if self.running.is_some() && !matches!(request, Request::Abort) {
            let r = nack(NackReason::BadState);
            self.kept = Some(r.clone());
            return Some(r);
        }
        let r = self.act(seq, request)?;
        self.kept = Some(r.clone());
        Some(r)
    }

    fn hello(&self, session: u32) -> Response {
        Response::Hello {
            version: VERSION,
            session,
            capacities: self.capacities(),
        }
    }

    /// Acts on a new request; `None`: its answer comes from [`Self::poll`].
    fn act(&mut self, seq: u32, request: Request<K>) -> Option<Response> {
        Some(match request {
            Request::Hello { session, .. } => self.hello(session),
            Request::SetPlantParams(setup) => self.configure(&setup),
            Request::LoadSchedule { id, arcs } => {
                // Whatever was loaded is gone, whether this one loads or not.
                self.loaded = None;
                match self.build(&arcs) {
                    Ok(schedule) => {
                        self.loaded = Some((id, schedule));
                        Response::Ack
                    }
                    Err(Error::Capacity { .. }) => nack(NackReason::Capacity),
                    Err(_) => nack(NackReason::InvalidSchedule),
                }
            }
            Request::Run { id, trial } => return self.run(seq, id, trial),
            Request::RequestSamples { run, start, count } => self.samples(run, start, count),
            Request::Abort => {
                self.loaded = None;
                self.done = None;
                self.running = None;
                self.plant.abort();
                Response::Ack
            }
            Request::ModelBegin { bytes, crc } => self.model_begin(bytes, crc),
            Request::ModelChunk { offset, hex } => self.model_chunk(offset, hex.as_bytes()),
            Request::ModelEnd => self.model_end(),
        })
    }

    fn model_begin(&mut self, bytes: u32, crc: u32) -> Response {
        self.transfer.declared = None;
        let limit = self.max_model_bytes();
        let bytes = bytes as usize;
        if bytes == 0 || bytes > limit {
            return Response::nack_with(
                NackReason::Capacity,
                format_args!("a compiled model of {bytes} bytes; this board takes 1 to {limit}"),
            );
        }
        self.transfer.declared = Some((bytes, crc));
        self.transfer.received = 0;
        Response::Ack
    }

    // Not inlined: its large temporaries (a compiled model, a plant model
    // and its workspace) take stack only while it runs, not in the frame
    // of every request.
    #[inline(never)]
    fn model_chunk(&mut self, offset: u32, hex: &[u8]) -> Response {
        let Some((bytes, crc)) = self.transfer.declared else {
            return Response::nack_with(NackReason::BadState, "ModelChunk without ModelBegin");
        };
        let at = self.transfer.received;
        // Any refused chunk drops the transfer: the host begins again.
        self.transfer.declared = None;
        if offset as usize != at {
            return Response::nack_with(
                NackReason::ModelChunk,
                format_args!("a chunk at offset {offset}; the next byte is {at}"),
            );
        }
        let len = hex.len() / 2;
        if hex.is_empty() || at + len > bytes {
            return Response::nack_with(
                NackReason::ModelChunk,
                format_args!(
                    "a chunk of {len} bytes at {at} does not fit the declared {bytes} bytes"
                ),
            );
        }
        match decode_hex(hex, &mut self.transfer.buffer[at..bytes]) {
            Ok(n) => {
                self.transfer.received = at + n;
                self.transfer.declared = Some((bytes, crc));
                Response::Ack
            }
            Err(why) => Response::nack_with(NackReason::ModelChunk, format_args!("chunk: {why}")),
        }
    }

    /// Checks the transferred model whole and hands it to the plant; on
    /// any refusal the plant keeps its model, set-up and schedule.
    // Not inlined: its large temporaries (a compiled model, a plant model
    // and its workspace) take stack only while it runs, not in the frame
    // of every request.
    #[inline(never)]
    fn model_end(&mut self) -> Response {
        let Some((bytes, crc)) = self.transfer.declared.take() else {
            return Response::nack_with(NackReason::BadState, "ModelEnd without ModelBegin");
        };
        let received = self.transfer.received;
        if received != bytes {
            return Response::nack_with(
                NackReason::ModelChunk,
                format_args!("the transfer ended after {received} of {bytes} bytes"),
            );
        }
        let data = &self.transfer.buffer[..bytes];
        let mut c = Crc32::new();
        c.update(data);
        let got = c.finish();
        if got != crc {
            return Response::nack_with(
                NackReason::ModelHash,
                format_args!("the model's CRC-32 is {got:08x}; ModelBegin declared {crc:08x}"),
            );
        }
        // The instruction count leads the bytes (the tape's first field, a
        // varint): a model over the board's store is refused by name, not
        // as a decoding error.
        match postcard::take_from_bytes::<u64>(data) {
            Ok((n, _)) if n > MAX_MODEL_INSTRUCTIONS as u64 => {
                return Response::nack_with(
                    NackReason::Capacity,
                    format_args!(
                        "a compiled model of {n} instructions; this board holds at most {MAX_MODEL_INSTRUCTIONS}"
                    ),
                )
            }
            _ => {}
        }
        let compiled = match postcard::take_from_bytes::<BoardCompiled>(data) {
            Ok((compiled, [])) => compiled,
            Ok((_, rest)) => {
                return Response::nack_with(
                    NackReason::InvalidModel,
                    format_args!("{} bytes after the compiled model", rest.len()),
                )
            }
            Err(e) => {
                return Response::nack_with(
                    NackReason::InvalidModel,
                    format_args!("the bytes are not a compiled model: {e}"),
                )
            }
        };
        let compiled = match compiled.checked() {
            Ok(c) => c,
            Err(e) => {
                return Response::nack_with(
                    NackReason::InvalidModel,
                    format_args!("the compiled model fails its checks: {e}"),
                )
            }
        };
        match self.plant.hold_model(HeldModel { compiled, crc }) {
            Ok(()) => {
                self.loaded = None;
                self.done = None;
                Response::Ack
            }
            Err(e @ Error::Capacity { .. }) => Response::nack_with(NackReason::Capacity, e),
            Err(e) => Response::nack_with(NackReason::InvalidModel, e),
        }
    }

    // Not inlined: its large temporaries (a compiled model, a plant model
    // and its workspace) take stack only while it runs, not in the frame
    // of every request.
    #[inline(never)]
    fn configure(&mut self, setup: &PlantSetup) -> Response {
        match self.plant.configure(setup) {
            Ok(()) => {
                self.done = None;
                Response::Ack
            }
            Err(e) => Response::nack_with(NackReason::InvalidParams, e),
        }
    }

    fn build(&self, arcs: &[super::protocol::WireArc]) -> Result<Schedule<K>, Error> {
        let mut schedule = Schedule::<K>::new(self.plant.inputs());
        for a in arcs {
            let level = match a.1 {
                1 => Level::Upper,
                -1 => Level::Lower,
                _ => {
                    return Err(Error::InvalidSchedule {
                        reason: "level must be 1 or -1",
                    })
                }
            };
            schedule.push(Arc {
                input: a.0 as usize,
                level,
                duration: a.2,
            })?;
        }
        self.plant.check(&schedule)?;
        Ok(schedule)
    }

    fn run(&mut self, seq: u32, id: u32, trial: u32) -> Option<Response> {
        if !self.plant.configured() {
            return Some(nack(NackReason::BadState));
        }
        let Some((loaded, schedule)) = self.loaded.as_ref() else {
            return Some(nack(NackReason::BadState));
        };
        if *loaded != id {
            return Some(nack(NackReason::WrongId));
        }
        self.done = None;
        self.stats.runs += 1;
        if let Err(e) = self.plant.start(trial, schedule) {
            return Some(match e {
                Error::InvalidSchedule { .. } => nack(NackReason::InvalidSchedule),
                Error::Capacity { .. } => nack(NackReason::Capacity),
                e => Response::Error {
                    code: ErrorCode::of(e),
                },
            });
        }
        self.running = Some((seq, id, trial));
        // A simulation has finished already.
        let (_, r) = self.poll()?;
        Some(r)
    }

    fn finish(&mut self, id: u32, trial: u32, result: Result<TrialReport, Error>) -> Response {
        let report = match result {
            Ok(report) => report,
            Err(e) => {
                return Response::Error {
                    code: ErrorCode::of(e),
                }
            }
        };
        let n = report.samples;
        let Some(terminal) = n.checked_sub(1).and_then(|i| self.plant.sample(i)) else {
            return Response::Error {
                code: ErrorCode::Other,
            };
        };
        self.done = Some(RunInfo {
            id,
            samples: n as u32,
        });
        Response::TrialDone {
            run: id,
            trial,
            samples: n as u32,
            tf: terminal.0,
            terminal,
            timing: report.timing,
        }
    }

    fn samples(&self, run: u32, start: u32, count: u16) -> Response {
        let Some(done) = self.done else {
            return nack(NackReason::BadState);
        };
        if done.id != run {
            return nack(NackReason::WrongId);
        }
        if start >= done.samples || count == 0 {
            return nack(NackReason::Range);
        }
        let n = (count as usize)
            .min(MAX_CHUNK)
            .min((done.samples - start) as usize);
        let mut samples = Vec::new();
        for i in 0..n {
            match self.plant.sample(start as usize + i) {
                Some(s) => {
                    let _ = samples.push(s); // n ≤ MAX_CHUNK
                }
                None => return nack(NackReason::Range),
            }
        }
        Response::TrajectorySamples {
            run,
            start,
            total: done.samples,
            samples,
        }
    }
}

/// Where a [`Board`] sends its bytes, and what it tells an observer.
pub trait BoardIo {
    /// Sends one encoded frame (its `\n` included).
    fn send(&mut self, frame: &[u8]);
    /// A line passed the frame checks (for audits); no-op by default.
    fn accepted(&mut self, _line: &[u8]) {}
}

impl<F: FnMut(&[u8])> BoardIo for F {
    fn send(&mut self, frame: &[u8]) {
        self(frame)
    }
}

/// A [`Service`] behind a byte stream: frames in, frames out.
#[derive(Clone, Debug)]
pub struct Board<P, const K: usize> {
    service: Service<P, K>,
    decoder: Decoder<MAX_FRAME>,
    tx: [u8; MAX_FRAME + 1],
}

impl<P: BoardPlant, const K: usize> Board<P, K> {
    /// A board over `plant`.
    pub fn new(plant: P) -> Self {
        Self {
            service: Service::new(plant),
            decoder: Decoder::new(),
            tx: [0; MAX_FRAME + 1],
        }
    }

    /// The service.
    pub fn service(&self) -> &Service<P, K> {
        &self.service
    }

    /// Forgets a partial line (the link was broken and re-made).
    pub fn reset_link(&mut self) {
        self.decoder.reset();
    }

    /// Sends the `TrialDone` of the trial under way once it has ended
    /// (call it whenever the board wakes); whether it sent one.
    pub fn poll(&mut self, io: &mut dyn BoardIo) -> bool {
        let Some((seq, response)) = self.service.poll() else {
            return false;
        };
        if let Ok(n) = encode_response(seq, &response, &mut self.tx) {
            io.send(&self.tx[..n]);
        }
        true
    }

    /// Whether a trial is under way.
    pub fn running(&self) -> bool {
        self.service.running()
    }

    /// The plant (the firmware reaches its real-time tasks through it).
    pub fn plant_mut(&mut self) -> &mut P {
        &mut self.service.plant
    }

    /// Takes received bytes; sends a frame for each request answered.
    pub fn receive(&mut self, bytes: &[u8], io: &mut dyn BoardIo) {
        for &b in bytes {
            let reply = match self.decoder.push(b) {
                None => continue,
                Some(Err(_)) => {
                    self.service.stats.corrupt += 1;
                    Some((0, nack(NackReason::Corrupt)))
                }
                Some(Ok(frame)) => {
                    io.accepted(frame.line);
                    match decode_request::<K>(frame.payload) {
                        Ok(request) => self
                            .service
                            .handle(frame.seq, request)
                            .map(|r| (frame.seq, r)),
                        Err(_) => {
                            self.service.stats.malformed += 1;
                            Some((frame.seq, nack(NackReason::Malformed)))
                        }
                    }
                }
            };
            if let Some((seq, response)) = reply {
                // Every response fits a frame by construction (MAX_CHUNK);
                // one that did not would be dropped, and the host resends.
                if let Ok(n) = encode_response(seq, &response, &mut self.tx) {
                    io.send(&self.tx[..n]);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::parse_line;
    use crate::plants::{acrobot_param_list, ExactPlant};
    use crate::protocol::{decode_response, encode_request, WireArc};
    use mintime_core::models::{acrobot, Acrobot, AcrobotParams};

    type B = Board<ExactPlant<Acrobot<f64>, 4, 1, 1024>, 32>;

    struct Wire {
        out: std::vec::Vec<(u32, Response)>,
    }

    impl BoardIo for Wire {
        fn send(&mut self, frame: &[u8]) {
            let f = parse_line(&frame[..frame.len() - 1]).unwrap();
            self.out.push((f.seq, decode_response(f.payload).unwrap()));
        }
    }

    fn ask(board: &mut B, seq: u32, r: Request<32>) -> std::vec::Vec<(u32, Response)> {
        let mut buf = [0u8; MAX_FRAME + 1];
        let n = encode_request(seq, &r, &mut buf).unwrap();
        let mut w = Wire {
            out: std::vec::Vec::new(),
        };
        board.receive(&buf[..n], &mut w);
        w.out
    }

    fn setup() -> PlantSetup {
        PlantSetup {
            model: crate::protocol::PlantModel::builtin("acrobot").unwrap(),
            params: Vec::from_slice(&acrobot_param_list(&AcrobotParams::paper_plant())).unwrap(),
            x0: Vec::from_slice(&[0.0; 4]).unwrap(),
            period: 0.01,
            noise: 0.0,
            seed: 1,
        }
    }

    /// The reasons of `Nack`s (and `None` for the rest), by sequence number.
    fn reasons(out: &[(u32, Response)]) -> std::vec::Vec<(u32, NackReason)> {
        out.iter()
            .map(|(seq, r)| match r {
                Response::Nack { reason, .. } => (*seq, *reason),
                r => panic!("not a Nack: {r:?}"),
            })
            .collect()
    }

    fn arcs(signed: &[f64]) -> Vec<WireArc, 32> {
        signed
            .iter()
            .map(|&v| WireArc(0, if v > 0.0 { 1 } else { -1 }, v.abs()))
            .collect()
    }

    #[test]
    fn a_whole_trial_with_retransmissions_and_stale_frames() {
        let mut b = B::new(ExactPlant::new());
        let hello = Request::Hello {
            version: VERSION,
            session: 77,
        };
        assert_eq!(
            ask(&mut b, 5, Request::Abort),
            [(5, nack(NackReason::NoSession))]
        );
        assert_eq!(
            ask(
                &mut b,
                5,
                Request::Hello {
                    version: 99,
                    session: 77
                }
            ),
            [(5, nack(NackReason::Version))]
        );
        let r = ask(&mut b, 10, hello.clone());
        assert!(
            matches!(r[0].1, Response::Hello { session: 77, capacities, .. }
            if capacities.states == 4 && capacities.max_intervals == 32 && capacities.max_samples == 1024)
        );
        assert_eq!(
            ask(&mut b, 11, Request::Run { id: 1, trial: 0 }),
            [(11, nack(NackReason::BadState))]
        );
        let mut bad = setup();
        bad.params[0] = -1.0;
        assert_eq!(
            reasons(&ask(&mut b, 12, Request::SetPlantParams(bad))),
            [(12, NackReason::InvalidParams)]
        );
        assert_eq!(
            ask(&mut b, 13, Request::SetPlantParams(setup())),
            [(13, Response::Ack)]
        );
        // A refused schedule (a zero level) is not kept.
        let mut wrong = arcs(&acrobot::PAPER_LEARNED);
        wrong[2].1 = 0;
        assert_eq!(
            ask(&mut b, 14, Request::LoadSchedule { id: 1, arcs: wrong }),
            [(14, nack(NackReason::InvalidSchedule))]
        );
        assert_eq!(b.service().loaded(), None);
        assert_eq!(
            ask(
                &mut b,
                15,
                Request::LoadSchedule {
                    id: 2,
                    arcs: Vec::from_slice(&[WireArc(1, 1, 1.0)]).unwrap()
                }
            ),
            [(15, nack(NackReason::InvalidSchedule))],
            "input 1 does not exist"
        );
        assert_eq!(
            ask(
                &mut b,
                16,
                Request::LoadSchedule {
                    id: 3,
                    arcs: arcs(&acrobot::PAPER_LEARNED)
                }
            ),
            [(16, Response::Ack)]
        );
        assert_eq!(
            ask(&mut b, 17, Request::Run { id: 2, trial: 0 }),
            [(17, nack(NackReason::WrongId))]
        );
        let done = ask(&mut b, 18, Request::Run { id: 3, trial: 4 });
        let Response::TrialDone {
            run: 3,
            trial: 4,
            samples,
            tf,
            ..
        } = done[0].1.clone()
        else {
            panic!("{done:?}")
        };
        let tf_schedule: f64 = acrobot::PAPER_LEARNED.iter().map(|v| v.abs()).sum();
        assert!((tf - tf_schedule).abs() < 1e-12);
        assert_eq!(samples, 761);
        // The retransmitted Run is answered from memory, not run again.
        assert_eq!(ask(&mut b, 18, Request::Run { id: 3, trial: 4 }), done);
        assert_eq!(b.service().stats().runs, 1);
        // A stale request is dropped, whatever it is.
        assert_eq!(ask(&mut b, 16, Request::Abort), []);
        let chunk = ask(
            &mut b,
            19,
            Request::RequestSamples {
                run: 3,
                start: 756,
                count: 8,
            },
        );
        assert!(
            matches!(&chunk[0].1, Response::TrajectorySamples { start: 756, total: 761, samples, .. }
            if samples.len() == 5)
        );
        assert_eq!(
            ask(
                &mut b,
                20,
                Request::RequestSamples {
                    run: 3,
                    start: 761,
                    count: 8
                }
            ),
            [(20, nack(NackReason::Range))]
        );
        assert_eq!(
            ask(
                &mut b,
                21,
                Request::RequestSamples {
                    run: 2,
                    start: 0,
                    count: 8
                }
            ),
            [(21, nack(NackReason::WrongId))]
        );
        // A new session forgets everything.
        ask(
            &mut b,
            3,
            Request::Hello {
                version: VERSION,
                session: 78,
            },
        );
        assert_eq!(b.service().loaded(), None);
        assert_eq!(
            ask(
                &mut b,
                4,
                Request::RequestSamples {
                    run: 3,
                    start: 0,
                    count: 8
                }
            ),
            [(4, nack(NackReason::BadState))]
        );
        let s = b.service().stats();
        assert_eq!((s.sessions, s.stale, s.repeated), (2, 1, 1));
    }

    #[test]
    fn corrupt_and_malformed_lines_are_nacked() {
        let mut b = B::new(ExactPlant::new());
        let mut w = Wire {
            out: std::vec::Vec::new(),
        };
        b.receive(b"12 00000000 \"Abort\"\n", &mut w);
        let mut buf = [0u8; 64];
        let n = crate::frame::encode(12, &"Launch", true, &mut buf).unwrap();
        b.receive(&buf[..n], &mut w);
        assert_eq!(
            w.out,
            [
                (0, nack(NackReason::Corrupt)),
                (12, nack(NackReason::Malformed))
            ]
        );
        assert_eq!(b.service().stats().corrupt, 1);
        assert_eq!(b.service().stats().malformed, 1);
    }

    /// A real-time board seen from the service: the trial ends after a
    /// few polls.
    struct Slow<P> {
        plant: P,
        polls: u32,
    }

    impl<P: BoardPlant> BoardPlant for Slow<P> {
        fn states(&self) -> usize {
            self.plant.states()
        }
        fn inputs(&self) -> usize {
            self.plant.inputs()
        }
        fn max_samples(&self) -> usize {
            self.plant.max_samples()
        }
        fn clock_hz(&self) -> u32 {
            self.plant.clock_hz()
        }
        fn configure(&mut self, setup: &PlantSetup) -> Result<(), Error> {
            self.plant.configure(setup)
        }
        fn configured(&self) -> bool {
            self.plant.configured()
        }
        fn start<const L: usize>(&mut self, trial: u32, s: &Schedule<L>) -> Result<(), Error> {
            self.polls = 0;
            self.plant.start(trial, s)
        }
        fn poll(&mut self) -> Option<Result<crate::plants::TrialReport, Error>> {
            self.polls += 1;
            if self.polls < 3 {
                return None;
            }
            self.plant.poll()
        }
        fn sample(&self, index: usize) -> Option<crate::protocol::Sample> {
            self.plant.sample(index)
        }
        fn abort(&mut self) {
            self.plant.abort()
        }
    }

    #[test]
    fn a_realtime_board_answers_run_when_the_trial_ends() {
        use crate::plants::VirtualPlant;
        type V = VirtualPlant<4, 1, 32, 1024>;
        let mut b = Board::<Slow<V>, 32>::new(Slow {
            plant: V::new(25_000_000).unwrap(),
            polls: 0,
        });
        let mut w = Wire {
            out: std::vec::Vec::new(),
        };
        let mut buf = [0u8; MAX_FRAME + 1];
        let mut send = |b: &mut Board<Slow<V>, 32>, w: &mut Wire, seq: u32, r: Request<32>| {
            let n = encode_request(seq, &r, &mut buf).unwrap();
            b.receive(&buf[..n], w);
        };
        send(
            &mut b,
            &mut w,
            1,
            Request::Hello {
                version: VERSION,
                session: 5,
            },
        );
        assert!(
            matches!(w.out[0].1, Response::Hello { capacities, .. } if capacities.clock_hz == 25_000_000)
        );
        let mut off_grid = setup();
        off_grid.period = 0.01 + 1e-9;
        send(&mut b, &mut w, 2, Request::SetPlantParams(off_grid));
        assert_eq!(reasons(&w.out[1..2]), [(2, NackReason::InvalidParams)]);
        send(&mut b, &mut w, 3, Request::SetPlantParams(setup()));
        // Switches 5 µs apart are refused when the trial would start.
        send(
            &mut b,
            &mut w,
            4,
            Request::LoadSchedule {
                id: 1,
                arcs: arcs(&[-1.0, 5e-6, -1.0]),
            },
        );
        send(&mut b, &mut w, 5, Request::Run { id: 1, trial: 0 });
        assert_eq!(w.out[4], (5, nack(NackReason::InvalidSchedule)));
        send(
            &mut b,
            &mut w,
            6,
            Request::LoadSchedule {
                id: 2,
                arcs: arcs(&acrobot::PAPER_LEARNED),
            },
        );
        send(&mut b, &mut w, 7, Request::Run { id: 2, trial: 0 });
        assert_eq!(w.out.len(), 6, "no answer while the trial runs");
        assert!(b.running());
        send(&mut b, &mut w, 7, Request::Run { id: 2, trial: 0 });
        assert_eq!(
            w.out.len(),
            6,
            "a retransmitted Run waits for the answer too"
        );
        assert_eq!(b.service().stats().runs, 2, "and does not run again");
        send(
            &mut b,
            &mut w,
            8,
            Request::RequestSamples {
                run: 2,
                start: 0,
                count: 8,
            },
        );
        assert_eq!(w.out[6], (8, nack(NackReason::BadState)));
        assert!(!b.poll(&mut w));
        assert!(b.poll(&mut w), "the trial ended");
        let (seq, Response::TrialDone { samples, tf, .. }) = &w.out[7] else {
            panic!("{:?}", w.out)
        };
        assert_eq!((*seq, *samples), (7, 761));
        let schedule_tf: f64 = acrobot::PAPER_LEARNED.iter().map(|v| v.abs()).sum();
        assert!((tf - schedule_tf).abs() < 1e-12, "{tf}");
        send(
            &mut b,
            &mut w,
            9,
            Request::RequestSamples {
                run: 2,
                start: 753,
                count: 8,
            },
        );
        assert!(
            matches!(&w.out[8].1, Response::TrajectorySamples { samples, .. } if samples.len() == 8)
        );
        // Abort stops a running trial.
        send(&mut b, &mut w, 10, Request::Run { id: 2, trial: 1 });
        send(&mut b, &mut w, 11, Request::Abort);
        assert_eq!(w.out.last(), Some(&(11, Response::Ack)));
        assert!(!b.running());
        assert!(!b.poll(&mut w));
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(300))]

        /// Whole frames with valid CRCs around random or mutated JSON reach
        /// the request decoder and the service: nothing panics.
        #[test]
        fn the_board_never_panics(
            lines in proptest::collection::vec(
                (0u32..40, r#"[\[\]{}",:0-9.\-a-zA-Z]{0,80}"#), 0..20),
            garbage in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..500),
        ) {
            let mut b = B::new(ExactPlant::new());
            let mut sink = |_: &[u8]| {};
            let mut buf = [0u8; 256];
            let hello = Request::<32>::Hello { version: VERSION, session: 1 };
            let n = encode_request(0, &hello, &mut buf).unwrap();
            b.receive(&buf[..n], &mut sink);
            for (seq, json) in &lines {
                let mut c = crate::crc::Crc32::new();
                let s = std::format!("{seq}");
                c.update(s.as_bytes());
                c.update(b" ");
                c.update(json.as_bytes());
                let line = std::format!("{seq} {:08x} {json}\n", c.finish());
                b.receive(line.as_bytes(), &mut sink);
            }
            b.receive(&garbage, &mut sink);
        }
    }
}
