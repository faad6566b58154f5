//! The board service fed whole request sequences, through its public API
//! (`Board::receive`/`poll` over `Service::handle`), on the exact plant
//! (`ExactPlant`, the host's mock board) or the virtual real-time plant
//! (`VirtualPlant`, the firmware's tasks).
//!
//! The sequence is structured with `arbitrary`: requests with sequence
//! numbers that go on, repeat, go back or jump; raw bytes between them
//! (garbage, partial lines); link resets and polls. Durations and sample
//! periods that would be valid are kept short (a trial simulates at most
//! a few seconds and at most three trials run per input), so that every
//! input runs in milliseconds; invalid ones (NaN, infinite, negative,
//! zero, subnormal) go through as they are.
//!
//! Asserted: nothing panics; every frame the board sends is one line that
//! passes `parse_line` and `decode_response` (well-formed, finite); an
//! answered request is answered once, at its own sequence number, and a
//! corrupted line with `Nack Corrupt` at 0; and, against a model of the
//! session rules: no session → `Nack NoSession`; a stale sequence number
//! → no answer; a repeated one → the same answer again; a new one → an
//! answer of the request's kind (`Hello` → `Hello` with the board's
//! capacities, `SetPlantParams`/`LoadSchedule` → `Ack` or their `Nack`s,
//! `Run` → `TrialDone` of that id and trial with a terminal sample at
//! `tf`, `RequestSamples` → at most `min(count, MAX_CHUNK)` samples of that
//! run from `start`, increasing in time, whose last is the terminal one,
//! `Abort` → `Ack`); the service's counters agree.
#![no_main]

use arbitrary::Arbitrary;
use libfuzzer_sys::fuzz_target;
use mintime_board::frame::{parse_line, MAX_FRAME};
use mintime_board::plants::{acrobot_param_list, BoardPlant, ExactPlant, VirtualPlant};
use mintime_board::protocol::{
    decode_response, encode_hex, encode_request, model_crc, NackReason, PlantModel, PlantSetup,
    Request, Response, Sample, WireArc, MAX_CHUNK, VERSION,
};
use mintime_board::service::{Board, BoardIo};
use mintime_core::models::acrobot::PAPER_LEARNED;
use mintime_core::models::{Acrobot, AcrobotParams};

const K: usize = 32;
const S: usize = 1024;
type Exact = ExactPlant<Acrobot<f64>, 4, 1, S>;
type Virtual = VirtualPlant<4, 1, K, S>;

const MAX_OPS: usize = 40;
const MAX_RUNS: usize = 3;

#[derive(Debug, Arbitrary)]
enum Seq {
    Next,
    Same,
    Back(u8),
    Jump(u32),
}

#[derive(Debug, Arbitrary)]
enum Params {
    Paper,
    Nominal,
    /// Each nominal value times `(b + 1) / 128`.
    Scaled([u8; 10]),
    Raw(Vec<f64>),
}

#[derive(Debug, Arbitrary)]
enum X0 {
    Zero,
    Small([i8; 4]),
    Raw(Vec<f64>),
}

#[derive(Debug, Arbitrary)]
enum Period {
    Ms10,
    Ms1,
    Ms50,
    Raw(f64),
}

#[derive(Debug, Arbitrary)]
enum Noise {
    Zero,
    Small(u8),
    Raw(f64),
}

#[derive(Debug, Arbitrary)]
struct Setup {
    params: Params,
    x0: X0,
    period: Period,
    noise: Noise,
    seed: u64,
}

#[derive(Debug, Arbitrary)]
enum Duration {
    /// `(d + 1) · 4 µs`: up to 0.26 s.
    Short(u16),
    /// `(d + 1) · 1 ms`: up to 0.26 s.
    Long(u8),
    /// As it is when invalid; a valid one at most 0.25 s.
    Raw(f64),
}

#[derive(Debug, Arbitrary)]
struct ArcSpec {
    /// Input 0 unless `Some`.
    input: Option<u8>,
    /// `Upper`: 1, `Lower`: -1, else the value.
    level: Result<bool, i8>,
    duration: Duration,
}

#[derive(Debug, Arbitrary)]
enum Req {
    Hello { version: Option<u16>, session: u8 },
    Setup(Setup),
    Load { id: u8, arcs: Vec<ArcSpec> },
    Run { id: u8, trial: u32 },
    Samples { run: u8, start: u16, count: u16 },
    Abort,
    /// A compiled model's transfer (protocol 3): `ModelBegin` of `bytes`
    /// bytes, the CRC of `data` when `crc_of_data`.
    ModelBegin { bytes: u16, crc_of_data: bool, data: Vec<u8> },
    ModelChunk { offset: u16, data: Vec<u8> },
    ModelEnd,
}

/// A whole trial as the host runs it (each request at the next sequence
/// number): `Hello` of a new session, `SetPlantParams`, `LoadSchedule`
/// of the paper's learned schedule scaled by `(scale + 1) / 256` (with
/// its first `cut` intervals dropped), `Run`, then `RequestSamples` chunk
/// by chunk (at most `chunks` of them, from `skip · 8`).
#[derive(Debug, Arbitrary)]
struct Trial {
    session: u8,
    setup: Setup,
    scale: u8,
    cut: u8,
    id: u8,
    trial: u32,
    skip: u16,
    chunks: u8,
}

#[derive(Debug, Arbitrary)]
enum Op {
    Send(Seq, Req),
    Trial(Trial),
    Raw(Vec<u8>),
    Poll,
    ResetLink,
}

#[derive(Debug, Arbitrary)]
struct Input {
    virtual_plant: bool,
    ops: Vec<Op>,
}

fn period(p: &Period) -> f64 {
    match *p {
        Period::Ms10 => 0.01,
        Period::Ms1 => 0.001,
        Period::Ms50 => 0.05,
        Period::Raw(v) if v.is_finite() && v > 0.5 => 0.5,
        Period::Raw(v) => v,
    }
}

fn setup(s: &Setup) -> PlantSetup {
    let params: Vec<f64> = match &s.params {
        Params::Paper => acrobot_param_list(&AcrobotParams::paper_plant()).to_vec(),
        Params::Nominal => acrobot_param_list(&AcrobotParams::nominal()).to_vec(),
        Params::Scaled(f) => acrobot_param_list(&AcrobotParams::nominal())
            .iter()
            .zip(f)
            .map(|(v, &b)| v * (b as f64 + 1.0) / 128.0)
            .collect(),
        Params::Raw(v) => v.clone(),
    };
    let x0: Vec<f64> = match &s.x0 {
        X0::Zero => vec![0.0; 4],
        X0::Small(v) => v.iter().map(|&b| b as f64 / 32.0).collect(),
        X0::Raw(v) => v.clone(),
    };
    PlantSetup {
        model: PlantModel::builtin("acrobot").expect("a short name"),
        params: params.into_iter().take(16).collect(),
        x0: x0.into_iter().take(8).collect(),
        period: period(&s.period),
        noise: match s.noise {
            Noise::Zero => 0.0,
            Noise::Small(n) => n as f64 * 1e-4,
            Noise::Raw(v) => v,
        },
        seed: s.seed,
    }
}

fn duration(d: &Duration) -> f64 {
    match *d {
        Duration::Short(v) => (v as f64 + 1.0) * 4e-6,
        Duration::Long(v) => (v as f64 + 1.0) * 1e-3,
        Duration::Raw(v) if v.is_finite() && v > 0.25 => 0.25,
        Duration::Raw(v) => v,
    }
}

fn request(r: &Req) -> Request<K> {
    match r {
        Req::Hello { version, session } => Request::Hello {
            version: version.unwrap_or(VERSION),
            session: *session as u32,
        },
        Req::Setup(s) => Request::SetPlantParams(setup(s)),
        Req::Load { id, arcs } => Request::LoadSchedule {
            id: *id as u32,
            arcs: arcs
                .iter()
                .take(K)
                .map(|a| {
                    WireArc(
                        a.input.unwrap_or(0),
                        match a.level {
                            Ok(true) => 1,
                            Ok(false) => -1,
                            Err(v) => v,
                        },
                        duration(&a.duration),
                    )
                })
                .collect(),
        },
        Req::Run { id, trial } => Request::Run {
            id: *id as u32,
            trial: *trial,
        },
        Req::Samples { run, start, count } => Request::RequestSamples {
            run: *run as u32,
            start: *start as u32,
            count: *count,
        },
        Req::Abort => Request::Abort,
        Req::ModelBegin {
            bytes,
            crc_of_data,
            data,
        } => Request::ModelBegin {
            bytes: *bytes as u32,
            crc: if *crc_of_data { model_crc(data) } else { 0 },
        },
        Req::ModelChunk { offset, data } => Request::ModelChunk {
            offset: *offset as u32,
            hex: encode_hex(data),
        },
        Req::ModelEnd => Request::ModelEnd,
    }
}

/// Every frame the board sent, checked and decoded.
#[derive(Default)]
struct Wire {
    out: Vec<(u32, Response)>,
}

impl BoardIo for Wire {
    fn send(&mut self, frame: &[u8]) {
        assert!(frame.len() <= MAX_FRAME + 1);
        assert_eq!(frame.last(), Some(&b'\n'), "one line per frame");
        let line = &frame[..frame.len() - 1];
        assert!(!line.contains(&b'\n'));
        let f = parse_line(line).unwrap_or_else(|e| panic!("sent an unreadable frame: {e:?}"));
        let r = decode_response(f.payload).unwrap_or_else(|e| {
            panic!(
                "sent a frame that is no response ({e:?}): {}",
                String::from_utf8_lossy(line)
            )
        });
        self.out.push((f.seq, r));
    }
}

/// The session rules, as the host sees them.
#[derive(Default)]
struct Model {
    /// False after a raw op that the board handled as a request (a valid
    /// frame found by the fuzzer): checks resume with the next session.
    synced: bool,
    session: Option<u32>,
    last_seq: u32,
    kept: Option<Response>,
    /// The last `TrialDone`: (run, samples, terminal).
    done: Option<(u32, u32, Sample)>,
}

fn nack(r: &Response) -> Option<NackReason> {
    match r {
        Response::Nack { reason, .. } => Some(*reason),
        _ => None,
    }
}

fn run<P: BoardPlant>(plant: P, ops: &[Op]) {
    let mut board = Board::<P, K>::new(plant);
    let caps = board.service().capacities();
    let mut m = Model {
        synced: true,
        ..Model::default()
    };
    let mut cur: u32 = 0;
    let mut runs = 0;
    let mut buf = [0u8; MAX_FRAME + 1];
    for op in ops.iter().take(MAX_OPS) {
        let mut w = Wire::default();
        match op {
            Op::Poll => {
                // A simulation has answered its Run already.
                assert!(!board.poll(&mut w));
                assert!(w.out.is_empty());
                assert!(!board.running());
            }
            Op::ResetLink => board.reset_link(),
            Op::Raw(bytes) => {
                let bytes = &bytes[..bytes.len().min(3 * MAX_FRAME)];
                raw(&mut board, bytes, &mut m);
            }
            Op::Trial(t) => {
                if runs == MAX_RUNS {
                    continue;
                }
                runs += 1;
                let scale = (t.scale as f64 + 1.0) / 256.0;
                let arcs = PAPER_LEARNED
                    .iter()
                    .skip(t.cut as usize % PAPER_LEARNED.len())
                    .map(|&v| WireArc(0, if v > 0.0 { 1 } else { -1 }, v.abs() * scale))
                    .collect();
                let mut requests = vec![
                    Request::Hello {
                        version: VERSION,
                        session: 1000 + t.session as u32,
                    },
                    Request::SetPlantParams(setup(&t.setup)),
                    Request::LoadSchedule {
                        id: t.id as u32,
                        arcs,
                    },
                    Request::Run {
                        id: t.id as u32,
                        trial: t.trial,
                    },
                ];
                for k in 0..(t.chunks % 17) as u32 {
                    requests.push(Request::RequestSamples {
                        run: t.id as u32,
                        start: (t.skip as u32 % 128 + k) * MAX_CHUNK as u32,
                        count: MAX_CHUNK as u16,
                    });
                }
                for request in requests {
                    cur = cur.wrapping_add(1);
                    send(&mut board, &mut m, &caps, &mut buf, cur, &request);
                }
            }
            Op::Send(seq, req) => {
                if matches!(req, Req::Run { .. }) {
                    if runs == MAX_RUNS {
                        continue;
                    }
                    runs += 1;
                }
                let seq = match *seq {
                    Seq::Next => {
                        cur = cur.wrapping_add(1);
                        cur
                    }
                    Seq::Same => cur,
                    Seq::Back(b) => cur.wrapping_sub(b as u32),
                    Seq::Jump(j) => {
                        cur = cur.wrapping_add(j);
                        cur
                    }
                };
                let request = request(req);
                send(&mut board, &mut m, &caps, &mut buf, seq, &request);
            }
        }
    }
}

/// Sends one request as a frame and checks the answer against the model.
fn send<P: BoardPlant>(
    board: &mut Board<P, K>,
    m: &mut Model,
    caps: &mintime_board::protocol::Capacities,
    buf: &mut [u8; MAX_FRAME + 1],
    seq: u32,
    request: &Request<K>,
) {
    let Ok(n) = encode_request(seq, request, buf) else {
        assert!(!request.is_finite() || matches!(request, Request::LoadSchedule { .. }));
        return;
    };
    // A partial line from a raw op would swallow the frame: flush it
    // first (empty lines are ignored).
    raw(board, b"\n", m);
    let before = board.service().stats();
    let mut w = Wire::default();
    board.receive(&buf[..n], &mut w);
    let answers = &w.out[..];
    assert!(answers.len() <= 1, "one answer per request: {answers:?}");
    let answer = answers.first().map(|(s, r)| {
        assert_eq!(*s, seq, "answered at another sequence number");
        r.clone()
    });
    assert!(!board.running());
    let after = board.service().stats();
    check(m, caps, seq, request, answer, before, after);
}

fn raw<P: BoardPlant>(board: &mut Board<P, K>, bytes: &[u8], m: &mut Model) {
    let before = board.service().stats();
    let mut w = Wire::default();
    board.receive(bytes, &mut w);
    let after = board.service().stats();
    if after.handled != before.handled
        || after.repeated != before.repeated
        || after.stale != before.stale
    {
        m.synced = false;
    }
    let mut corrupt = 0;
    for (seq, r) in &w.out {
        match nack(r) {
            Some(NackReason::Corrupt) => {
                assert_eq!(*seq, 0);
                corrupt += 1;
            }
            Some(NackReason::Malformed) => {}
            _ => m.synced = false,
        }
    }
    assert_eq!(corrupt, after.corrupt - before.corrupt);
    assert!(!board.running());
}

fn check(
    m: &mut Model,
    caps: &mintime_board::protocol::Capacities,
    seq: u32,
    request: &Request<K>,
    answer: Option<Response>,
    before: mintime_board::service::ServiceStats,
    after: mintime_board::service::ServiceStats,
) {
    if let Request::Hello { version, session } = *request {
        if m.session != Some(session) {
            if version != VERSION {
                assert_eq!(answer.as_ref().and_then(nack), Some(NackReason::Version));
                return;
            }
            let Some(Response::Hello {
                version: v,
                session: s,
                capacities,
            }) = answer.clone()
            else {
                panic!("a new session's Hello got {answer:?}");
            };
            assert_eq!((v, s, &capacities), (VERSION, session, caps));
            assert_eq!(after.sessions, before.sessions + 1);
            *m = Model {
                synced: true,
                session: Some(session),
                last_seq: seq,
                kept: answer,
                done: None,
            };
            return;
        }
    }
    if m.session.is_none() {
        assert_eq!(answer.as_ref().and_then(nack), Some(NackReason::NoSession));
        return;
    }
    if !m.synced {
        return;
    }
    let ahead = seq.wrapping_sub(m.last_seq) as i32;
    if ahead < 0 {
        assert_eq!(answer, None, "a stale request is dropped");
        assert_eq!(after.stale, before.stale + 1);
        return;
    }
    if ahead == 0 {
        assert_eq!(answer, m.kept, "a retransmission gets the kept answer");
        assert_eq!(after.repeated, before.repeated + 1);
        return;
    }
    assert_eq!(after.handled, before.handled + 1);
    m.last_seq = seq;
    let Some(r) = answer else {
        panic!("no answer to the new request {request:?}");
    };
    m.kept = Some(r.clone());
    let reason = nack(&r);
    match (request, &r) {
        (
            Request::Hello { session, .. },
            Response::Hello {
                session: s,
                capacities,
                ..
            },
        ) => assert_eq!((s, capacities), (session, caps)),
        (Request::SetPlantParams(_), Response::Ack) => m.done = None,
        (Request::SetPlantParams(_), _) => {
            assert_eq!(reason, Some(NackReason::InvalidParams), "{r:?}")
        }
        (Request::LoadSchedule { .. }, Response::Ack) => {}
        (Request::LoadSchedule { .. }, _) => assert!(
            matches!(
                reason,
                Some(NackReason::InvalidSchedule | NackReason::Capacity)
            ),
            "{r:?}"
        ),
        (
            Request::Run { id, trial },
            Response::TrialDone {
                run,
                trial: t,
                samples,
                tf,
                terminal,
                ..
            },
        ) => {
            assert_eq!((run, t), (id, trial));
            assert!(*samples >= 1 && *samples <= caps.max_samples, "{samples}");
            assert_eq!(terminal.0.to_bits(), tf.to_bits());
            assert!(*tf > 0.0);
            assert_eq!(terminal.1.len(), caps.states as usize);
            assert_eq!(after.runs, before.runs + 1);
            m.done = Some((*run, *samples, terminal.clone()));
        }
        (Request::Run { .. }, Response::Error { .. }) => m.done = None,
        (Request::Run { .. }, _) => {
            assert!(
                matches!(
                    reason,
                    Some(
                        NackReason::BadState
                            | NackReason::WrongId
                            | NackReason::InvalidSchedule
                            | NackReason::Capacity
                    )
                ),
                "{r:?}"
            );
            if reason != Some(NackReason::BadState) && reason != Some(NackReason::WrongId) {
                m.done = None;
            }
        }
        (
            Request::RequestSamples { run, start, count },
            Response::TrajectorySamples {
                run: r_run,
                start: r_start,
                total,
                samples,
            },
        ) => {
            assert_eq!((r_run, r_start), (run, start));
            assert!(!samples.is_empty());
            assert!(samples.len() <= (*count as usize).min(MAX_CHUNK));
            assert!(samples.windows(2).all(|w| w[0].0 < w[1].0), "{samples:?}");
            assert!(samples.iter().all(|s| s.1.len() == caps.states as usize));
            let (d_run, d_samples, terminal) =
                m.done.as_ref().expect("samples without a TrialDone");
            assert_eq!((d_run, d_samples), (run, total));
            assert!(*start as usize + samples.len() <= *total as usize);
            if *start as usize + samples.len() == *total as usize {
                assert_eq!(samples.last(), Some(terminal));
            }
        }
        (Request::RequestSamples { .. }, _) => assert!(
            matches!(
                reason,
                Some(NackReason::BadState | NackReason::WrongId | NackReason::Range)
            ),
            "{r:?}"
        ),
        (Request::Abort, Response::Ack) => m.done = None,
        // A model that passed every check replaces the board's: the
        // schedule and the trial go with the old one.
        (Request::ModelEnd, Response::Ack) => m.done = None,
        (Request::ModelBegin { .. } | Request::ModelChunk { .. }, Response::Ack) => {}
        (Request::ModelBegin { .. }, _) => {
            assert_eq!(reason, Some(NackReason::Capacity), "{r:?}")
        }
        (Request::ModelChunk { .. }, _) => assert!(
            matches!(
                reason,
                Some(NackReason::BadState | NackReason::ModelChunk)
            ),
            "{r:?}"
        ),
        (Request::ModelEnd, _) => assert!(
            matches!(
                reason,
                Some(
                    NackReason::BadState
                        | NackReason::ModelChunk
                        | NackReason::ModelHash
                        | NackReason::InvalidModel
                        | NackReason::Capacity
                )
            ),
            "{r:?}"
        ),
        _ => panic!("{request:?} answered by {r:?}"),
    }
}

fuzz_target!(|input: Input| {
    if input.virtual_plant {
        run(Virtual::new(25_000_000).expect("clock"), &input.ops);
    } else {
        run(Exact::new(), &input.ops);
    }
});
