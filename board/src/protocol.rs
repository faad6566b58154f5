//! The messages between host and board, their JSON form, and the checks a
//! decoded message must pass.
//!
//! The host sends [`Request`]s, the board answers each with one
//! [`Response`] in a frame with the request's sequence number (see the
//! module docs of [`crate`] for the exchange rules). Messages use
//! serde's external tagging: a unit variant is a JSON string (`"Ack"`),
//! any other an object with one key (`{"Run":{"id":3,"trial":0}}`). Unknown
//! fields are refused.
//!
//! Decoding ([`decode_request`], [`decode_response`]) refuses JSON nested
//! deeper than [`MAX_DEPTH`] before parsing (bounded recursion on a small
//! stack), bytes after the value, and every non-finite number:
//! serde-json-core reads `null` as NaN and `1e999` as infinity, so every
//! `f64` of a decoded message is checked with `is_finite`.

use heapless::Vec;
use serde::{Deserialize, Serialize};

use super::frame::WireError;

/// Protocol version; a board refuses a `Hello` of another version.
pub const VERSION: u16 = 2;
/// Most states a sample carries: core's.
pub const MAX_STATES: usize = mintime_core::limits::MAX_STATES;
/// Most plant parameters [`PlantSetup`] carries: core's.
pub const MAX_PARAMS: usize = mintime_core::limits::MAX_PARAMETERS;
/// Most samples one [`Response::TrajectorySamples`] carries (so that the
/// frame stays under [`super::frame::MAX_FRAME`]: 8 samples of 9 numbers
/// of at most 24 characters).
pub const MAX_CHUNK: usize = 8;
/// Deepest JSON nesting of any message (`TrajectorySamples` reaches 5).
pub const MAX_DEPTH: usize = 6;

/// One interval on the wire: `[input, level, duration]` with level `1`
/// (`u_max`) or `-1` (`u_min`) and a duration in seconds.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct WireArc(pub u8, pub i8, pub f64);

/// One sample on the wire: `[t, [x_1, …, x_N]]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sample(pub f64, pub Vec<f64, MAX_STATES>);

impl Sample {
    /// A sample from a time and a state (at most [`MAX_STATES`] entries:
    /// the rest is dropped).
    pub fn new(t: f64, x: &[f64]) -> Self {
        let mut v = Vec::new();
        for &value in x.iter().take(MAX_STATES) {
            let _ = v.push(value);
        }
        Sample(t, v)
    }

    fn finite(&self) -> bool {
        self.0.is_finite() && all_finite(&self.1)
    }
}

/// What a simulated board's plant is (a physical board ignores
/// `params`, `noise` and `seed`, and checks the rest).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantSetup {
    /// The model's parameters in the model's order (the acrobot:
    /// `m1 m2 l1 l2 lc1 lc2 i1 i2 g u_max`).
    pub params: Vec<f64, MAX_PARAMS>,
    /// The initial state of every trial.
    pub x0: Vec<f64, MAX_STATES>,
    /// Sample period (s).
    pub period: f64,
    /// Standard deviation of the measurement noise.
    pub noise: f64,
    /// Noise seed (mixed with the trial number).
    pub seed: u64,
}

impl PlantSetup {
    fn finite(&self) -> bool {
        all_finite(&self.params)
            && all_finite(&self.x0)
            && self.period.is_finite()
            && self.noise.is_finite()
    }
}

/// Host to board. `K`: most intervals of a schedule.
// No heap to box the large variants into: messages are plain values.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Request<const K: usize> {
    /// Opens a session (a new `session` nonce resets the board's session
    /// state); answered by [`Response::Hello`].
    Hello {
        /// The host's [`VERSION`].
        version: u16,
        /// The host's nonce for this connection.
        session: u32,
    },
    /// Sets the (simulated) plant up; answered by `Ack`.
    SetPlantParams(PlantSetup),
    /// Loads a schedule under the host's `id`; the board validates it whole
    /// before keeping it (a refused load leaves no schedule loaded).
    /// Answered by `Ack`.
    LoadSchedule {
        /// The host's identifier of this load (echoed in `TrialDone`).
        id: u32,
        /// Every interval, grouped by input.
        arcs: Vec<WireArc, K>,
    },
    /// Runs the loaded schedule `id` as trial `trial`; answered by
    /// `TrialDone` once it has run.
    Run {
        /// Must be the loaded schedule's id.
        id: u32,
        /// The trial number (the simulated plant seeds its noise with it).
        trial: u32,
    },
    /// Asks for samples `start .. start + count` of run `run`; answered by
    /// `TrajectorySamples` (at most [`MAX_CHUNK`] of them).
    RequestSamples {
        /// The run (schedule id) the samples must belong to.
        run: u32,
        /// Index of the first sample.
        start: u32,
        /// How many.
        count: u16,
    },
    /// Stops a running schedule and unloads it (safe input); `Ack`.
    Abort,
}

/// A board's sizes, sent in its `Hello`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Capacities {
    /// States per sample.
    pub states: u8,
    /// Inputs of the plant.
    pub inputs: u8,
    /// Most intervals of a schedule.
    pub max_intervals: u16,
    /// Most samples of a trial.
    pub max_samples: u32,
    /// Longest frame it accepts (bytes before the `\n`).
    pub max_frame: u16,
    /// Most samples per `TrajectorySamples`.
    pub max_chunk: u8,
    /// The board's timer clock (Hz): it executes every switching instant
    /// at the nearest count, no two closer than
    /// [`crate::realtime::MIN_SEPARATION_S`], and samples every whole
    /// number of counts of at least [`crate::realtime::CONTROL_TICK_S`].
    /// `0`: a simulation that switches at the exact `f64` instants.
    pub clock_hz: u32,
}

/// How a trial kept time on the board (all zero on a simulation that
/// switches at the exact instants).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Timing {
    /// Missed deadlines: a switch, a sample or a plant tick that ran
    /// after its next release, or an event armed after it was due.
    pub deadline_misses: u32,
    /// Largest distance of an executed switching instant from the
    /// scheduled one (s).
    pub switch_error_max_s: f64,
    /// Largest time the switch, sample and plant tasks took within one
    /// 1 ms control tick (s).
    pub tick_busy_max_s: f64,
}

impl Timing {
    fn finite(&self) -> bool {
        self.switch_error_max_s.is_finite() && self.tick_busy_max_s.is_finite()
    }
}

/// Why a board refused a request.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[non_exhaustive]
pub enum NackReason {
    /// A line failed the frame checks (CRC, header, length); sent with
    /// sequence number 0, since the line's own cannot be trusted: the host
    /// takes it as a hint to resend at once.
    Corrupt,
    /// The frame was sound but its JSON is not a request.
    Malformed,
    /// No session: send `Hello` first.
    NoSession,
    /// Another protocol version.
    Version,
    /// Not now: no plant set up, no schedule loaded, no trial run.
    BadState,
    /// The plant parameters were refused.
    InvalidParams,
    /// The schedule was refused (empty, bad level or input, non-positive
    /// total time, wrong number of inputs).
    InvalidSchedule,
    /// More intervals or samples than the board holds.
    Capacity,
    /// The id names another schedule or run than the board's.
    WrongId,
    /// The sample range is outside the run's samples.
    Range,
}

/// Why an accepted request failed on the board.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[non_exhaustive]
pub enum ErrorCode {
    /// The simulation's integrator failed (step size, step budget).
    Integrator,
    /// A non-finite state.
    NonFinite,
    /// The sample buffer filled up.
    SampleCapacity,
    /// The model failed.
    Model,
    /// Anything else.
    Other,
}

impl ErrorCode {
    /// The code of a core error.
    pub fn of(e: mintime_core::Error) -> Self {
        use mintime_core::Error as E;
        match e {
            E::StepSizeUnderflow | E::TooManySteps => ErrorCode::Integrator,
            E::NonFinite { .. } => ErrorCode::NonFinite,
            E::Capacity { .. } => ErrorCode::SampleCapacity,
            E::Model { .. } | E::SingularMassMatrix => ErrorCode::Model,
            _ => ErrorCode::Other,
        }
    }
}

/// Board to host.
// No heap to box the large variants into: messages are plain values.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Response {
    /// The answer to `Hello`.
    Hello {
        /// The board's [`VERSION`].
        version: u16,
        /// The session nonce it now serves.
        session: u32,
        /// Its sizes.
        capacities: Capacities,
    },
    /// Done.
    Ack,
    /// Refused.
    Nack {
        /// Why.
        reason: NackReason,
    },
    /// The trial ran.
    TrialDone {
        /// The schedule id that ran.
        run: u32,
        /// The trial number.
        trial: u32,
        /// How many samples were recorded (the last is the terminal state).
        samples: u32,
        /// The time the trial ended (the last sample's).
        tf: f64,
        /// The terminal sample.
        terminal: Sample,
        /// How the trial kept time.
        timing: Timing,
    },
    /// Samples `start .. start + samples.len()` of run `run`.
    TrajectorySamples {
        /// The run.
        run: u32,
        /// Index of the first.
        start: u32,
        /// How many the run has.
        total: u32,
        /// The samples.
        samples: Vec<Sample, MAX_CHUNK>,
    },
    /// An accepted request failed.
    Error {
        /// Why.
        code: ErrorCode,
    },
}

fn all_finite(values: &[f64]) -> bool {
    values.iter().all(|v| v.is_finite())
}

impl<const K: usize> Request<K> {
    /// Whether every number is finite.
    pub fn is_finite(&self) -> bool {
        match self {
            Request::SetPlantParams(setup) => setup.finite(),
            Request::LoadSchedule { arcs, .. } => arcs.iter().all(|a| a.2.is_finite()),
            _ => true,
        }
    }
}

impl Response {
    /// Whether every number is finite.
    pub fn is_finite(&self) -> bool {
        match self {
            Response::TrialDone {
                tf,
                terminal,
                timing,
                ..
            } => tf.is_finite() && terminal.finite() && timing.finite(),
            Response::TrajectorySamples { samples, .. } => samples.iter().all(Sample::finite),
            _ => true,
        }
    }
}

/// Refuses JSON nested deeper than [`MAX_DEPTH`] (brackets outside
/// strings; escapes inside strings skipped).
pub fn check_depth(json: &[u8]) -> Result<(), WireError> {
    let mut depth = 0usize;
    let mut in_string = false;
    let mut escaped = false;
    for &b in json {
        if in_string {
            if escaped {
                escaped = false;
            } else if b == b'\\' {
                escaped = true;
            } else if b == b'"' {
                in_string = false;
            }
            continue;
        }
        match b {
            b'"' => in_string = true,
            b'[' | b'{' => {
                depth += 1;
                if depth > MAX_DEPTH {
                    return Err(WireError::TooDeep);
                }
            }
            b']' | b'}' => depth = depth.saturating_sub(1),
            _ => {}
        }
    }
    Ok(())
}

fn decode<'a, T: Deserialize<'a>>(json: &'a [u8]) -> Result<T, WireError> {
    check_depth(json)?;
    let (value, used) = serde_json_core::from_slice::<T>(json).map_err(|_| WireError::Json)?;
    if used != json.len() {
        return Err(WireError::TrailingData);
    }
    Ok(value)
}

/// Decodes and checks a request.
pub fn decode_request<const K: usize>(json: &[u8]) -> Result<Request<K>, WireError> {
    let r: Request<K> = decode(json)?;
    if r.is_finite() {
        Ok(r)
    } else {
        Err(WireError::NonFinite)
    }
}

/// Decodes and checks a response.
pub fn decode_response(json: &[u8]) -> Result<Response, WireError> {
    let r: Response = decode(json)?;
    if r.is_finite() {
        Ok(r)
    } else {
        Err(WireError::NonFinite)
    }
}

/// Frames a request.
pub fn encode_request<const K: usize>(
    seq: u32,
    request: &Request<K>,
    out: &mut [u8],
) -> Result<usize, WireError> {
    super::frame::encode(seq, request, request.is_finite(), out)
}

/// Frames a response.
pub fn encode_response(seq: u32, response: &Response, out: &mut [u8]) -> Result<usize, WireError> {
    super::frame::encode(seq, response, response.is_finite(), out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::{parse_line, MAX_FRAME};

    type Req = Request<32>;

    fn round_trip_request(r: &Req) -> Req {
        let mut buf = [0u8; MAX_FRAME + 1];
        let n = encode_request(9, r, &mut buf).unwrap();
        let f = parse_line(&buf[..n - 1]).unwrap();
        assert_eq!(f.seq, 9);
        decode_request(f.payload).unwrap()
    }

    fn round_trip_response(r: &Response) -> Response {
        let mut buf = [0u8; MAX_FRAME + 1];
        let n = encode_response(9, r, &mut buf).unwrap();
        let f = parse_line(&buf[..n - 1]).unwrap();
        decode_response(f.payload).unwrap()
    }

    fn vec<const N: usize>(v: &[f64]) -> Vec<f64, N> {
        Vec::from_slice(v).unwrap()
    }

    #[test]
    fn every_message_round_trips_exactly() {
        let arcs: Vec<WireArc, 32> = (0..32)
            .map(|i| {
                WireArc(
                    0,
                    if i % 2 == 0 { -1 } else { 1 },
                    0.1 + 1.0 / (3.0 + i as f64),
                )
            })
            .collect();
        let requests = [
            Req::Hello {
                version: VERSION,
                session: u32::MAX,
            },
            Req::SetPlantParams(PlantSetup {
                params: vec(&[1.4, 1.4, 1.0, 1.0, 0.5, 0.0, 1.0 / 6.0, 0.5, 9.81, 3.0]),
                x0: vec(&[0.0, -0.0, 1e-300, 5e-324]),
                period: 0.01,
                noise: 0.0,
                seed: u64::MAX,
            }),
            Req::LoadSchedule { id: 7, arcs },
            Req::Run { id: 7, trial: 3 },
            Req::RequestSamples {
                run: 7,
                start: 4000,
                count: 8,
            },
            Req::Abort,
        ];
        for r in &requests {
            assert_eq!(&round_trip_request(r), r);
        }
        let worst = Sample::new(-2.2250738585072014e-308, &[-1.2345678901234567e-100; 8]);
        let responses = [
            Response::Hello {
                version: VERSION,
                session: 1,
                capacities: Capacities {
                    states: 4,
                    inputs: 1,
                    max_intervals: 32,
                    max_samples: 4096,
                    max_frame: MAX_FRAME as u16,
                    max_chunk: MAX_CHUNK as u8,
                    clock_hz: 25_000_000,
                },
            },
            Response::Ack,
            Response::Nack {
                reason: NackReason::InvalidSchedule,
            },
            Response::TrialDone {
                run: 7,
                trial: 3,
                samples: 761,
                tf: 7.592681234567891,
                terminal: Sample::new(
                    7.592681234567891,
                    &[core::f64::consts::PI, 1e-13, -2e-12, 0.0],
                ),
                timing: Timing {
                    deadline_misses: 0,
                    switch_error_max_s: 5.6e-7,
                    tick_busy_max_s: 2.123456789e-4,
                },
            },
            Response::TrajectorySamples {
                run: 7,
                start: 8,
                total: 761,
                // The longest chunk there is: it must fit a frame.
                samples: (0..MAX_CHUNK).map(|_| worst.clone()).collect(),
            },
            Response::Error {
                code: ErrorCode::Integrator,
            },
        ];
        for r in &responses {
            assert_eq!(&round_trip_response(r), r);
        }
    }

    #[test]
    fn non_finite_numbers_are_refused_both_ways() {
        let mut buf = [0u8; 256];
        let bad = Req::LoadSchedule {
            id: 1,
            arcs: Vec::from_slice(&[WireArc(0, 1, f64::NAN)]).unwrap(),
        };
        assert_eq!(encode_request(1, &bad, &mut buf), Err(WireError::NonFinite));
        for json in [
            r#"{"LoadSchedule":{"id":1,"arcs":[[0,1,null]]}}"#,
            r#"{"LoadSchedule":{"id":1,"arcs":[[0,1,1e999]]}}"#,
            r#"{"LoadSchedule":{"id":1,"arcs":[[0,1,-1e400]]}}"#,
        ] {
            assert_eq!(
                decode_request::<32>(json.as_bytes()),
                Err(WireError::NonFinite),
                "{json}"
            );
        }
        for json in [
            r#"{"TrialDone":{"run":1,"trial":0,"samples":2,"tf":null,"terminal":[1.0,[0.0]],"timing":{"deadline_misses":0,"switch_error_max_s":0.0,"tick_busy_max_s":0.0}}}"#,
            r#"{"TrialDone":{"run":1,"trial":0,"samples":2,"tf":1.0,"terminal":[1.0,[null]],"timing":{"deadline_misses":0,"switch_error_max_s":0.0,"tick_busy_max_s":0.0}}}"#,
            r#"{"TrajectorySamples":{"run":1,"start":0,"total":2,"samples":[[null,[0.0]]]}}"#,
            r#"{"TrialDone":{"run":1,"trial":0,"samples":2,"tf":1.0,"terminal":[1.0,[0.0]],"timing":{"deadline_misses":0,"switch_error_max_s":null,"tick_busy_max_s":0.0}}}"#,
        ] {
            assert_eq!(
                decode_response(json.as_bytes()),
                Err(WireError::NonFinite),
                "{json}"
            );
        }
    }

    #[test]
    fn malformed_json_is_refused() {
        let too_many: std::string::String = std::format!(
            r#"{{"LoadSchedule":{{"id":1,"arcs":[{}]}}}}"#,
            ["[0,1,0.5]"; 33].join(",")
        );
        let deep = std::format!("{}{}", "[".repeat(1000), "]".repeat(1000));
        let cases: [&str; 12] = [
            "",
            "{",
            r#""Hello""#,
            r#"{"Run":{"id":1}}"#,
            r#"{"Run":{"id":1,"trial":2,"extra":3}}"#,
            r#"{"Run":{"id":-1,"trial":2}}"#,
            r#"{"Run":{"id":4294967296,"trial":2}}"#,
            r#"{"Launch":{}}"#,
            r#"{"Run":{"id":1,"trial":2}"#,
            r#""Abort"x"#,
            &too_many,
            &deep,
        ];
        for json in cases {
            assert!(decode_request::<32>(json.as_bytes()).is_err(), "{json}");
        }
        assert_eq!(
            decode_request::<32>(deep.as_bytes()),
            Err(WireError::TooDeep)
        );
        assert_eq!(decode_request::<32>(br#""Abort""#), Ok(Req::Abort));
        // Brackets inside strings do not count.
        assert!(check_depth(br#"["[[[[[[[[[[[[[[\"[[[[[[["]"#).is_ok());
    }

    mod fuzz {
        use super::*;
        use proptest::prelude::*;

        /// Valid JSON of every message, to mutate.
        fn seeds() -> std::vec::Vec<std::string::String> {
            let mut out = std::vec::Vec::new();
            let mut buf = [0u8; MAX_FRAME];
            let arcs: Vec<WireArc, 32> = (0..5)
                .map(|i| WireArc(0, 1 - 2 * (i % 2) as i8, 0.5))
                .collect();
            let reqs = [
                Req::Hello {
                    version: 1,
                    session: 9,
                },
                Req::SetPlantParams(PlantSetup {
                    params: vec(&[1.4, 1.0]),
                    x0: vec(&[0.0; 4]),
                    period: 0.01,
                    noise: 0.0,
                    seed: 1,
                }),
                Req::LoadSchedule { id: 1, arcs },
                Req::Run { id: 1, trial: 2 },
                Req::RequestSamples {
                    run: 1,
                    start: 0,
                    count: 8,
                },
                Req::Abort,
            ];
            for r in &reqs {
                let n = serde_json_core::to_slice(r, &mut buf).unwrap();
                out.push(std::string::String::from_utf8(buf[..n].to_vec()).unwrap());
            }
            let s = Sample::new(0.5, &[1.0, -2.0, 3e-9, 4.0]);
            let resps = [
                Response::TrialDone {
                    run: 1,
                    trial: 2,
                    samples: 3,
                    tf: 1.0,
                    terminal: s.clone(),
                    timing: Timing::default(),
                },
                Response::TrajectorySamples {
                    run: 1,
                    start: 0,
                    total: 3,
                    samples: Vec::from_slice(&[s.clone(), s]).unwrap(),
                },
                Response::Nack {
                    reason: NackReason::Range,
                },
            ];
            for r in &resps {
                let n = serde_json_core::to_slice(r, &mut buf).unwrap();
                out.push(std::string::String::from_utf8(buf[..n].to_vec()).unwrap());
            }
            out
        }

        fn check(json: &[u8]) {
            // Must not panic; whatever decodes must be finite.
            if let Ok(r) = decode_request::<32>(json) {
                assert!(r.is_finite());
            }
            if let Ok(r) = decode_response(json) {
                assert!(r.is_finite());
            }
        }

        proptest! {
            #![proptest_config(ProptestConfig::with_cases(3000))]

            #[test]
            fn decoders_never_panic_on_json_like_text(text in r#"[\[\]{}",:0-9eE.+\-a-zA-Z \\]{0,300}"#) {
                check(text.as_bytes());
            }

            #[test]
            fn decoders_never_panic_on_random_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
                check(&bytes);
            }

            #[test]
            fn decoders_never_panic_on_mutated_messages(
                which in 0usize..9,
                edits in proptest::collection::vec((any::<usize>(), 0u8..4, any::<u8>()), 1..6),
            ) {
                let mut bytes = seeds()[which].clone().into_bytes();
                const POOL: &[u8] = b"[]{}\",:0123456789-+.eEnul ";
                for (at, op, b) in edits {
                    let at = at % (bytes.len() + 1);
                    let b = POOL[b as usize % POOL.len()];
                    match op {
                        0 if at < bytes.len() => bytes[at] = b,
                        1 => bytes.insert(at, b),
                        2 if at < bytes.len() => { bytes.remove(at); }
                        _ => bytes.truncate(at),
                    }
                }
                check(&bytes);
            }
        }
    }
}
