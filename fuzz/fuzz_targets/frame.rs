//! The frame decoder: `board::frame::parse_line`, the byte-wise
//! `Decoder::push`, and the request/response codec on top of them.
//!
//! Every input is used three ways:
//!
//! 1. as one line for `parse_line`: never panics; an accepted line is
//!    canonical (`<seq> <crc:08x> <payload>` rebuilt from the parsed
//!    fields gives back the very bytes), its payload non-empty and
//!    printable ASCII; then `decode_request`/`decode_response` of the
//!    payload never panic, and a decoded message re-encodes to a frame
//!    that decodes to the same message;
//! 2. as a byte stream for two decoders (buffers of 64 and `MAX_FRAME`
//!    bytes): their results equal a reference model that splits the
//!    stream at `\n` and calls `parse_line` per line (`TooLong` once per
//!    line that outgrows the buffer, empty lines ignored); a `reset` in
//!    the middle of the stream restarts the model;
//! 3. as `arbitrary` data for a request and a response: `encode_*` then
//!    the decoder then `decode_*` gives back the message, every `f64` bit
//!    for bit; a message with a non-finite number is refused with
//!    `NonFinite`, and an encoding that fails otherwise fails only for
//!    length (`TooLong`/`BufferTooSmall`).
#![no_main]

use arbitrary::{Arbitrary, Unstructured};
use libfuzzer_sys::fuzz_target;
use mintime_board::frame::{encode, parse_line, Decoder, WireError, MAX_FRAME};
use mintime_board::protocol::{
    decode_request, decode_response, detail, encode_hex, encode_request, encode_response,
    Capacities, ErrorCode, NackReason, PlantModel, PlantSetup, Request, Response, Sample, Timing,
    WireArc, MAX_CHUNK, MAX_PARAMS, MAX_STATES, MODEL_CHUNK_BYTES,
};

const K: usize = 32;

type Owned = Result<(u32, Vec<u8>), WireError>;

fn owned(r: Result<mintime_board::Frame<'_>, WireError>) -> Owned {
    r.map(|f| {
        assert!(f.line.ends_with(f.payload));
        (f.seq, f.payload.to_vec())
    })
}

/// What a `Decoder<L>` must give for `stream`: split at `\n`, a line of
/// more than `L` bytes is `TooLong` (once, when its byte `L + 1` arrives),
/// an empty one nothing, any other `parse_line`.
fn model<const L: usize>(stream: &[u8]) -> Vec<Owned> {
    let mut out = Vec::new();
    let mut line: Vec<u8> = Vec::new();
    let mut too_long = false;
    for &b in stream {
        if b == b'\n' {
            if !too_long && !line.is_empty() {
                out.push(owned(parse_line(&line)));
            }
            line.clear();
            too_long = false;
        } else if !too_long {
            if line.len() == L {
                out.push(Err(WireError::TooLong));
                too_long = true;
                line.clear();
            } else {
                line.push(b);
            }
        }
    }
    out
}

fn decode_all<const L: usize>(d: &mut Decoder<L>, stream: &[u8]) -> Vec<Owned> {
    stream
        .iter()
        .filter_map(|&b| d.push(b).map(owned))
        .collect()
}

fn check_decoder<const L: usize>(data: &[u8]) {
    let mut d = Decoder::<L>::new();
    assert_eq!(decode_all(&mut d, data), model::<L>(data));
    // A reset in the middle forgets the partial line: the rest decodes as
    // a fresh stream.
    let cut = data.len() / 2;
    let mut d = Decoder::<L>::new();
    let _ = decode_all(&mut d, &data[..cut]);
    d.reset();
    assert_eq!(decode_all(&mut d, &data[cut..]), model::<L>(&data[cut..]));
}

fn check_line(data: &[u8]) {
    let Ok(frame) = parse_line(data) else {
        return;
    };
    assert_eq!(frame.line, data);
    assert!(!frame.payload.is_empty());
    assert!(frame.payload.iter().all(|b| (0x20..=0x7e).contains(b)));
    let crc = &data[data.len() - frame.payload.len() - 9..data.len() - frame.payload.len() - 1];
    let head = format!(
        "{} {} ",
        frame.seq,
        std::str::from_utf8(crc).expect("ASCII")
    );
    assert_eq!(
        &data[..data.len() - frame.payload.len()],
        head.as_bytes(),
        "an accepted header is canonical"
    );
    if let Ok(r) = decode_request::<K>(frame.payload) {
        assert!(r.is_finite());
        round_trip_request(frame.seq, &r);
    }
    if let Ok(r) = decode_response(frame.payload) {
        assert!(r.is_finite());
        round_trip_response(frame.seq, &r);
    }
}

/// The one frame the decoder makes of `bytes`.
fn one_frame(bytes: &[u8]) -> (u32, Vec<u8>) {
    assert_eq!(bytes.last(), Some(&b'\n'));
    assert!(bytes.len() <= MAX_FRAME + 1);
    let mut d = Decoder::<MAX_FRAME>::new();
    let got = decode_all(&mut d, bytes);
    assert_eq!(got.len(), 1, "{got:?}");
    got.into_iter()
        .next()
        .unwrap()
        .expect("an encoded frame decodes")
}

/// `Debug` prints the shortest round-trip form of every `f64` (and tells
/// `-0.0` from `0.0`): equal `Debug` strings mean the numbers arrived bit
/// for bit.
fn same<T: std::fmt::Debug>(a: &T, b: &T) -> bool {
    format!("{a:?}") == format!("{b:?}")
}

fn round_trip_request(seq: u32, r: &Request<K>) {
    let mut buf = [0u8; MAX_FRAME + 1];
    match encode_request(seq, r, &mut buf) {
        Ok(n) => {
            assert!(r.is_finite());
            let (s, payload) = one_frame(&buf[..n]);
            assert_eq!(s, seq);
            let back = decode_request::<K>(&payload).expect("an encoded request decodes");
            assert!(same(&back, r), "{back:?} != {r:?}");
        }
        Err(WireError::NonFinite) => assert!(!r.is_finite()),
        Err(WireError::TooLong | WireError::BufferTooSmall) => assert!(r.is_finite()),
        Err(e) => panic!("encoding {r:?}: {e:?}"),
    }
}

fn round_trip_response(seq: u32, r: &Response) {
    let mut buf = [0u8; MAX_FRAME + 1];
    match encode_response(seq, r, &mut buf) {
        Ok(n) => {
            assert!(r.is_finite());
            let (s, payload) = one_frame(&buf[..n]);
            assert_eq!(s, seq);
            let back = decode_response(&payload).expect("an encoded response decodes");
            assert!(same(&back, r), "{back:?} != {r:?}");
        }
        Err(WireError::NonFinite) => assert!(!r.is_finite()),
        Err(WireError::TooLong | WireError::BufferTooSmall) => assert!(r.is_finite()),
        Err(e) => panic!("encoding {r:?}: {e:?}"),
    }
}

// ---- arbitrary messages (the board's types do not derive Arbitrary) ----

/// Any `f64`: mostly plain values, sometimes any bit pattern (NaN,
/// infinities, subnormals, -0.0).
fn float(u: &mut Unstructured) -> arbitrary::Result<f64> {
    Ok(match u.int_in_range(0u8..=3)? {
        0 => f64::from_bits(u.arbitrary()?),
        1 => u.arbitrary::<i32>()? as f64 / 1024.0,
        2 => u.arbitrary::<f32>()? as f64,
        _ => u.arbitrary::<i16>()? as f64 * 1e-3,
    })
}

fn floats<const N: usize>(u: &mut Unstructured) -> arbitrary::Result<heapless::Vec<f64, N>> {
    let n = u.int_in_range(0..=N)?;
    let mut v = heapless::Vec::new();
    for _ in 0..n {
        let _ = v.push(float(u)?);
    }
    Ok(v)
}

fn sample(u: &mut Unstructured) -> arbitrary::Result<Sample> {
    Ok(Sample(float(u)?, floats::<MAX_STATES>(u)?))
}

fn request(u: &mut Unstructured) -> arbitrary::Result<Request<K>> {
    Ok(match u.int_in_range(0u8..=8)? {
        0 => Request::Hello {
            version: u.arbitrary()?,
            session: u.arbitrary()?,
        },
        1 => Request::SetPlantParams(PlantSetup {
            model: if u.arbitrary()? {
                PlantModel::builtin("acrobot").expect("a short name")
            } else {
                PlantModel::Compiled {
                    crc: u.arbitrary()?,
                }
            },
            params: floats::<MAX_PARAMS>(u)?,
            x0: floats::<MAX_STATES>(u)?,
            period: float(u)?,
            noise: float(u)?,
            seed: u.arbitrary()?,
        }),
        2 => {
            let n = u.int_in_range(0..=K)?;
            let mut arcs = heapless::Vec::new();
            for _ in 0..n {
                let _ = arcs.push(WireArc(u.arbitrary()?, u.arbitrary()?, float(u)?));
            }
            Request::LoadSchedule {
                id: u.arbitrary()?,
                arcs,
            }
        }
        3 => Request::Run {
            id: u.arbitrary()?,
            trial: u.arbitrary()?,
        },
        4 => Request::RequestSamples {
            run: u.arbitrary()?,
            start: u.arbitrary()?,
            count: u.arbitrary()?,
        },
        5 => Request::ModelBegin {
            bytes: u.arbitrary()?,
            crc: u.arbitrary()?,
        },
        6 => {
            let n = u.int_in_range(0..=MODEL_CHUNK_BYTES)?;
            let bytes = u.bytes(n)?;
            Request::ModelChunk {
                offset: u.arbitrary()?,
                hex: encode_hex(bytes),
            }
        }
        7 => Request::ModelEnd,
        _ => Request::Abort,
    })
}

fn response(u: &mut Unstructured) -> arbitrary::Result<Response> {
    Ok(match u.int_in_range(0u8..=5)? {
        0 => Response::Hello {
            version: u.arbitrary()?,
            session: u.arbitrary()?,
            capacities: Capacities {
                states: u.arbitrary()?,
                inputs: u.arbitrary()?,
                max_intervals: u.arbitrary()?,
                max_samples: u.arbitrary()?,
                max_frame: u.arbitrary()?,
                max_chunk: u.arbitrary()?,
                max_model_bytes: u.arbitrary()?,
                clock_hz: u.arbitrary()?,
            },
        },
        1 => Response::Ack,
        2 => Response::Nack {
            reason: *u.choose(&[
                NackReason::Corrupt,
                NackReason::Malformed,
                NackReason::NoSession,
                NackReason::Version,
                NackReason::BadState,
                NackReason::InvalidParams,
                NackReason::InvalidSchedule,
                NackReason::Capacity,
                NackReason::WrongId,
                NackReason::Range,
                NackReason::ModelChunk,
                NackReason::ModelHash,
                NackReason::InvalidModel,
            ])?,
            detail: detail(<&str>::arbitrary(u)?),
        },
        3 => Response::TrialDone {
            run: u.arbitrary()?,
            trial: u.arbitrary()?,
            samples: u.arbitrary()?,
            tf: float(u)?,
            terminal: sample(u)?,
            timing: Timing {
                deadline_misses: u.arbitrary()?,
                switch_error_max_s: float(u)?,
                tick_busy_max_s: float(u)?,
            },
        },
        4 => {
            let n = u.int_in_range(0..=MAX_CHUNK)?;
            let mut samples = heapless::Vec::new();
            for _ in 0..n {
                let _ = samples.push(sample(u)?);
            }
            Response::TrajectorySamples {
                run: u.arbitrary()?,
                start: u.arbitrary()?,
                total: u.arbitrary()?,
                samples,
            }
        }
        _ => Response::Error {
            code: *u.choose(&[
                ErrorCode::Integrator,
                ErrorCode::NonFinite,
                ErrorCode::SampleCapacity,
                ErrorCode::Model,
                ErrorCode::Other,
            ])?,
        },
    })
}

#[derive(Debug, Arbitrary)]
struct Messages {
    seq: u32,
    seq2: u32,
}

fuzz_target!(|data: &[u8]| {
    check_line(data);
    check_decoder::<64>(data);
    check_decoder::<MAX_FRAME>(data);

    let mut u = Unstructured::new(data);
    let Ok(m) = Messages::arbitrary(&mut u) else {
        return;
    };
    if let Ok(r) = request(&mut u) {
        round_trip_request(m.seq, &r);
    }
    if let Ok(r) = response(&mut u) {
        round_trip_response(m.seq2, &r);
    }
    // A plain `encode` of any text: a frame of printable ASCII comes
    // back through the decoder with its payload; one that is not (the
    // protocol's messages hold no free text) is refused as `NotAscii`.
    if let Ok(text) = <&str>::arbitrary(&mut u) {
        let mut buf = [0u8; MAX_FRAME + 1];
        if let Ok(n) = encode(m.seq, text, true, &mut buf) {
            let line = &buf[..n - 1];
            if line.iter().all(|b| (0x20..=0x7e).contains(b)) {
                let (s, payload) = one_frame(&buf[..n]);
                assert_eq!(s, m.seq);
                assert_eq!(payload.first(), Some(&b'"'));
                assert_eq!(payload.last(), Some(&b'"'));
            } else {
                assert_eq!(parse_line(line), Err(WireError::NotAscii));
            }
        }
    }
});
