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
//! # Protocol 3: the plant's model in the set-up
//!
//! [`PlantSetup::model`] says which model the plant is: a built-in by its
//! registry name ([`PlantModel::Builtin`], `{"Builtin":"acrobot"}`), or the
//! compiled model the board holds ([`PlantModel::Compiled`], named by its
//! CRC so that a board holding another one refuses the set-up). A compiled
//! model ([`mintime_core::models::compiled::Compiled`], a model file's
//! checked tape) reaches the board before the set-up, in three steps that
//! are checked like every other frame:
//!
//! 1. [`Request::ModelBegin`] declares its size and CRC-32; a size of 0 or
//!    above the board's [`Capacities::max_model_bytes`] (at most
//!    [`MAX_MODEL_BYTES`]) is refused before anything is stored;
//! 2. [`Request::ModelChunk`]s carry it in order, at most
//!    [`MODEL_CHUNK_BYTES`] bytes each as lowercase hexadecimal (a frame is
//!    printable ASCII); a chunk at another offset than the bytes received
//!    so far, past the declared size, or not hexadecimal is refused and
//!    abandons the transfer;
//! 3. [`Request::ModelEnd`]: the bytes must be whole and match the CRC,
//!    decode (postcard) into a `Compiled` with no byte left over, pass
//!    [`Compiled::checked`](mintime_core::models::compiled::Compiled::checked)
//!    (every index in range, no write to an input, finite constants, the
//!    dimensions the tape's), and fit the board (states and inputs).
//!
//! Only then does the board replace the compiled model it held (and forget
//! its plant set-up and schedule, which belonged to the old one); any
//! refusal ([`NackReason::Capacity`], [`NackReason::ModelChunk`],
//! [`NackReason::ModelHash`], [`NackReason::InvalidModel`], with a
//! [`Response::Nack`] `detail` saying what failed) leaves the previous
//! model, set-up and schedule as they were.
//!
//! The tape is encoded with postcard (serde's compact binary: varint
//! indices, little-endian `f64`): an instruction takes 4 to 7 bytes where
//! its JSON would take about 35, so a model file's tape stays within a few
//! frames, and the decoder works in place on the board's buffer, with no
//! heap. Every number it decodes is re-checked by `Compiled::checked`.
//!
//! Decoding ([`decode_request`], [`decode_response`]) refuses JSON nested
//! deeper than [`MAX_DEPTH`] before parsing (bounded recursion on a small
//! stack), bytes after the value, and every non-finite number:
//! serde-json-core reads `null` as NaN and `1e999` as infinity, so every
//! `f64` of a decoded message is checked with `is_finite`.

use heapless::{String, Vec};
use serde::{Deserialize, Serialize};

use super::frame::WireError;

/// Protocol version; a board refuses a `Hello` of another version.
pub const VERSION: u16 = 3;
/// The largest compiled model (postcard bytes) any board takes: the
/// service's transfer buffer. The shipped model files' compiled models
/// take 88 (double-integrator) to 528 bytes (two-link-arm); the largest tape core allows would take about 30 KiB and
/// is refused.
pub const MAX_MODEL_BYTES: usize = 4 * 1024;
/// Most instructions of a compiled model a board holds (core's
/// [`mintime_core::limits::MAX_INSTRUCTIONS`] would take 32 KiB of a
/// board's RAM for the one model it holds; the shipped model files' tapes
/// have 14 to 118 instructions).
pub const MAX_MODEL_INSTRUCTIONS: usize = 1024;
const _: () = assert!(MAX_MODEL_INSTRUCTIONS <= mintime_core::limits::MAX_INSTRUCTIONS);
/// Most bytes of a compiled model one [`Request::ModelChunk`] carries (as
/// twice as many hexadecimal digits, so that the frame stays under
/// [`super::frame::MAX_FRAME`]).
pub const MODEL_CHUNK_BYTES: usize = 768;
/// Longest registry name a [`PlantModel::Builtin`] carries.
pub const MAX_MODEL_NAME: usize = 32;
/// Longest [`Response::Nack`] `detail` (printable ASCII).
pub const MAX_DETAIL: usize = 120;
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

/// Which model a board's plant is.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum PlantModel {
    /// A built-in model by its registry name (`"acrobot"`).
    Builtin(String<MAX_MODEL_NAME>),
    /// The compiled model the board holds (sent by
    /// [`Request::ModelBegin`] … [`Request::ModelEnd`]), named by the
    /// CRC-32 of its bytes.
    Compiled {
        /// The CRC-32 the model was sent with.
        crc: u32,
    },
}

impl PlantModel {
    /// A built-in by name (`None`: longer than [`MAX_MODEL_NAME`]).
    pub fn builtin(name: &str) -> Option<Self> {
        String::try_from(name).ok().map(PlantModel::Builtin)
    }
}

/// What a simulated board's plant is (a physical board ignores
/// `params`, `noise` and `seed`, and checks the rest).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantSetup {
    /// The plant's model.
    pub model: PlantModel,
    /// The model's parameters in the model's table order (the acrobot:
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
    /// Starts the transfer of a compiled model of `bytes` bytes whose
    /// CRC-32 is `crc` (any transfer under way is dropped); `Ack`, or
    /// `Nack Capacity` when `bytes` is 0 or above the board's
    /// [`Capacities::max_model_bytes`].
    ModelBegin {
        /// Its size (postcard bytes).
        bytes: u32,
        /// The CRC-32 of those bytes.
        crc: u32,
    },
    /// Bytes `offset .. offset + hex.len() / 2` of the model under
    /// transfer; `Ack`, or `Nack ModelChunk` (another offset than the
    /// bytes received so far, past the declared size, not hexadecimal:
    /// the transfer is dropped) or `Nack BadState` (no transfer).
    ModelChunk {
        /// Where these bytes go.
        offset: u32,
        /// The bytes, two lowercase hexadecimal digits each.
        hex: String<{ 2 * MODEL_CHUNK_BYTES }>,
    },
    /// Ends the transfer: the model is checked whole and replaces the
    /// board's (see the module docs); `Ack`, or a `Nack` with a detail.
    ModelEnd,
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
    /// The largest compiled model it takes (bytes; `0`: built-ins only).
    pub max_model_bytes: u32,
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
    /// A model chunk at the wrong offset, past the declared size, not
    /// hexadecimal, or a transfer ended before its last byte.
    ModelChunk,
    /// The compiled model's bytes do not match the declared CRC-32.
    ModelHash,
    /// The compiled model does not decode, fails its checks, or the
    /// set-up's values do not fit it.
    InvalidModel,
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
            E::StepSizeUnderflow | E::TooManySteps | E::WorkLimit { .. } => ErrorCode::Integrator,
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
        /// What failed, when the reason alone does not say (printable
        /// ASCII, at most [`MAX_DETAIL`] characters); an empty one is not
        /// sent, so a `Nack` without one reads as in protocol 2.
        #[serde(default, skip_serializing_if = "no_detail")]
        detail: String<MAX_DETAIL>,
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

/// Whether a `Nack`'s detail is empty (then it is not sent).
fn no_detail(detail: &String<MAX_DETAIL>) -> bool {
    detail.is_empty()
}

impl Response {
    /// A `Nack` with no detail.
    pub fn nack(reason: NackReason) -> Self {
        Response::Nack {
            reason,
            detail: String::new(),
        }
    }

    /// A `Nack` whose detail is `what` formatted: characters outside
    /// printable ASCII become `?`, `"` and `\` become `'` and `/`, and it
    /// is cut at [`MAX_DETAIL`].
    pub fn nack_with(reason: NackReason, what: impl core::fmt::Display) -> Self {
        Response::Nack {
            reason,
            detail: detail(what),
        }
    }
}

/// `what` as a [`Response::Nack`] detail (see [`Response::nack_with`]).
pub fn detail(what: impl core::fmt::Display) -> String<MAX_DETAIL> {
    struct Ascii(String<MAX_DETAIL>);
    impl core::fmt::Write for Ascii {
        fn write_str(&mut self, s: &str) -> core::fmt::Result {
            for c in s.chars() {
                // No JSON escapes: the board's decoder reads strings in
                // place, without unescaping.
                let c = match c {
                    '"' => '\'',
                    '\\' => '/',
                    ' '..='~' => c,
                    _ => '?',
                };
                if self.0.push(c).is_err() {
                    return Err(core::fmt::Error);
                }
            }
            Ok(())
        }
    }
    let mut out = Ascii(String::new());
    // A detail that fills the buffer is cut there.
    let _ = core::fmt::write(&mut out, format_args!("{what}"));
    out.0
}

/// Appends the bytes `hex` spells (two lowercase or uppercase digits
/// each) to `out`; `Err` on an odd length or a non-digit, with `out` left
/// at what it held.
pub fn decode_hex(hex: &[u8], out: &mut [u8]) -> Result<usize, &'static str> {
    if !hex.len().is_multiple_of(2) {
        return Err("an odd number of hexadecimal digits");
    }
    let n = hex.len() / 2;
    if n > out.len() {
        return Err("more bytes than the buffer holds");
    }
    fn digit(b: u8) -> Option<u8> {
        match b {
            b'0'..=b'9' => Some(b - b'0'),
            b'a'..=b'f' => Some(b - b'a' + 10),
            b'A'..=b'F' => Some(b - b'A' + 10),
            _ => None,
        }
    }
    for (i, pair) in hex.chunks_exact(2).enumerate() {
        match (digit(pair[0]), digit(pair[1])) {
            (Some(h), Some(l)) => out[i] = h << 4 | l,
            _ => return Err("a character that is not a hexadecimal digit"),
        }
    }
    Ok(n)
}

/// `bytes` as lowercase hexadecimal (at most [`MODEL_CHUNK_BYTES`] of
/// them: a [`Request::ModelChunk`]'s `hex`; the rest is dropped).
pub fn encode_hex(bytes: &[u8]) -> String<{ 2 * MODEL_CHUNK_BYTES }> {
    const DIGITS: &[u8; 16] = b"0123456789abcdef";
    let mut out = String::new();
    for &b in bytes.iter().take(MODEL_CHUNK_BYTES) {
        let _ = out.push(DIGITS[(b >> 4) as usize] as char);
        let _ = out.push(DIGITS[(b & 15) as usize] as char);
    }
    out
}

/// A compiled model's bytes as the board takes them (postcard), written
/// into `out`; [`WireError::BufferTooSmall`] when they exceed it (give it
/// [`MAX_MODEL_BYTES`] for any board).
pub fn encode_model<'a>(
    compiled: &mintime_core::models::compiled::Compiled,
    out: &'a mut [u8],
) -> Result<&'a [u8], WireError> {
    postcard::to_slice(compiled, out)
        .map(|b| &*b)
        .map_err(|_| WireError::BufferTooSmall)
}

/// The CRC-32 a [`Request::ModelBegin`] declares for `bytes`.
pub fn model_crc(bytes: &[u8]) -> u32 {
    let mut c = super::crc::Crc32::new();
    c.update(bytes);
    c.finish()
}

/// The requests that send a compiled model's `bytes` to a board, in order:
/// `ModelBegin`, one `ModelChunk` per [`MODEL_CHUNK_BYTES`], `ModelEnd`.
pub fn model_requests<const K: usize>(bytes: &[u8]) -> impl Iterator<Item = Request<K>> + '_ {
    let begin = Request::ModelBegin {
        bytes: bytes.len().min(u32::MAX as usize) as u32,
        crc: model_crc(bytes),
    };
    let chunks = bytes
        .chunks(MODEL_CHUNK_BYTES)
        .enumerate()
        .map(|(i, chunk)| Request::ModelChunk {
            offset: (i * MODEL_CHUNK_BYTES) as u32,
            hex: encode_hex(chunk),
        });
    core::iter::once(begin)
        .chain(chunks)
        .chain(core::iter::once(Request::ModelEnd))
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
                model: PlantModel::builtin("acrobot").unwrap(),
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
            Req::SetPlantParams(PlantSetup {
                model: PlantModel::Compiled { crc: u32::MAX },
                params: vec(&[-1e300; MAX_PARAMS]),
                x0: vec(&[-1.2345678901234567e-100; MAX_STATES]),
                period: 0.01,
                noise: 0.0,
                seed: u64::MAX,
            }),
            Req::ModelBegin {
                bytes: MAX_MODEL_BYTES as u32,
                crc: 0xdead_beef,
            },
            // The longest chunk there is: it must fit a frame.
            Req::ModelChunk {
                offset: u32::MAX,
                hex: encode_hex(&[0xa5; MODEL_CHUNK_BYTES]),
            },
            Req::ModelEnd,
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
                    max_model_bytes: MAX_MODEL_BYTES as u32,
                    clock_hz: 25_000_000,
                },
            },
            Response::Ack,
            Response::nack(NackReason::InvalidSchedule),
            // The longest detail there is, of every character a detail
            // may hold.
            Response::nack_with(
                NackReason::InvalidModel,
                format_args!("{}\"\\\u{3b8}", [" !~az09{}[]:,"; 20].concat()),
            ),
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
        // A chunk longer than its capacity is not a request.
        let long = std::format!(
            r#"{{"ModelChunk":{{"offset":0,"hex":"{}"}}}}"#,
            "ab".repeat(MODEL_CHUNK_BYTES + 1)
        );
        assert_eq!(decode_request::<32>(long.as_bytes()), Err(WireError::Json));
        // Brackets inside strings do not count.
        assert!(check_depth(br#"["[[[[[[[[[[[[[[\"[[[[[[["]"#).is_ok());
    }

    #[test]
    fn hex_round_trips_and_refuses_what_is_not_hex() {
        let bytes: std::vec::Vec<u8> = (0..=255).collect();
        let hex = encode_hex(&bytes);
        assert_eq!(hex.len(), 512);
        let mut out = [0u8; 256];
        assert_eq!(decode_hex(hex.as_bytes(), &mut out), Ok(256));
        assert_eq!(&out[..], &bytes[..]);
        assert_eq!(decode_hex(b"0A", &mut out), Ok(1));
        assert_eq!(out[0], 10);
        assert!(decode_hex(b"abc", &mut out).is_err(), "odd");
        assert!(decode_hex(b"0g", &mut out).is_err(), "not a digit");
        assert!(decode_hex(b"0011", &mut out[..1]).is_err(), "too long");
    }

    #[test]
    fn details_are_printable_ascii_without_escapes_and_bounded() {
        let d = detail("θ \"x\" \\ \n ok");
        assert_eq!(d.as_str(), "? 'x' / ? ok");
        let long = detail(format_args!("{}", "x".repeat(1000)));
        assert_eq!(long.len(), MAX_DETAIL);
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
                    model: PlantModel::builtin("acrobot").unwrap(),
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
                Response::nack_with(NackReason::Range, "start 9 past 3"),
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
