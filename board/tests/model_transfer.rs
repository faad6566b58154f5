//! Protocol 3 as a host uses it: a model file's compiled model sent to the
//! virtual board in chunks, the plant set up from it and a trial run, and
//! every refusal of the transfer (oversize, bad offset, bad CRC, bytes
//! that are not a compiled model, a tape that fails its checks, a model
//! over the board's dimensions, a set-up before the model, a version 2
//! `Hello`), each a typed `Nack` with a detail that leaves the board's
//! model, set-up and schedule as they were.

use std::path::Path;

use heapless::Vec;
use mintime_board::frame::{parse_line, MAX_FRAME};
use mintime_board::protocol::{
    decode_response, encode_hex, encode_model, encode_request, model_crc, model_requests,
    NackReason, PlantModel, PlantSetup, Request, Response, WireArc, MAX_MODEL_BYTES,
    MAX_MODEL_INSTRUCTIONS, MODEL_CHUNK_BYTES, VERSION,
};
use mintime_board::{Board, BoardIo, BoardPlant, VirtualPlant};
use mintime_core::models::compiled::{Compiled, Form};
use mintime_core::registry::AnyModel;
use mintime_core::tape::Instruction;
use serde::{Deserialize, Serialize};

const K: usize = 32;
type Virtual<const N: usize> = VirtualPlant<N, 1, K, 1024>;

struct Wire(std::vec::Vec<(u32, Response)>);

impl BoardIo for Wire {
    fn send(&mut self, frame: &[u8]) {
        let f = parse_line(&frame[..frame.len() - 1]).unwrap();
        self.0.push((f.seq, decode_response(f.payload).unwrap()));
    }
}

/// A board and the next sequence number.
struct Bench<const N: usize> {
    board: Box<Board<Virtual<N>, K>>,
    seq: u32,
}

impl<const N: usize> Bench<N> {
    fn new() -> Self {
        let mut b = Self {
            board: Box::new(Board::new(Virtual::<N>::new(25_000_000).unwrap())),
            seq: 0,
        };
        let hello = b.ask(Request::Hello {
            version: VERSION,
            session: 7,
        });
        assert!(matches!(hello, Response::Hello { capacities, .. }
            if capacities.max_model_bytes == MAX_MODEL_BYTES as u32 && capacities.states == N as u8));
        b
    }

    fn ask(&mut self, r: Request<K>) -> Response {
        self.seq += 1;
        let mut buf = [0u8; MAX_FRAME + 1];
        let n = encode_request(self.seq, &r, &mut buf).unwrap();
        let mut w = Wire(std::vec::Vec::new());
        self.board.receive(&buf[..n], &mut w);
        assert_eq!(w.0.len(), 1, "one answer to {r:?}");
        let (seq, answer) = w.0.pop().unwrap();
        assert_eq!(seq, self.seq);
        answer
    }

    /// Sends `bytes` as a model; the last answer (that of `ModelEnd`, or
    /// of the first refused request).
    fn send_model(&mut self, bytes: &[u8]) -> Response {
        for r in model_requests::<K>(bytes) {
            let answer = self.ask(r);
            if answer != Response::Ack {
                return answer;
            }
        }
        Response::Ack
    }
}

/// The reason and detail of a `Nack`.
fn refused(r: Response) -> (NackReason, String) {
    match r {
        Response::Nack { reason, detail } => (reason, detail.as_str().to_owned()),
        r => panic!("not a Nack: {r:?}"),
    }
}

fn file_model(name: &str) -> &'static dyn AnyModel {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../models")
        .join(format!("{name}.toml"));
    mintime_modelfile::load(&path).unwrap()
}

fn bytes_of(compiled: &Compiled) -> std::vec::Vec<u8> {
    let mut buf = vec![0u8; MAX_MODEL_BYTES];
    encode_model(compiled, &mut buf).unwrap().to_vec()
}

/// The set-up of `model`'s plant (its `[learn] plant` values) on the
/// compiled model of CRC `crc`.
fn setup(model: &dyn AnyModel, crc: u32) -> PlantSetup {
    let values = model.plant_values().unwrap();
    let (x0, _) = model.task(&values).unwrap();
    PlantSetup {
        model: PlantModel::Compiled { crc },
        params: Vec::from_slice(&values).unwrap(),
        x0: Vec::from_slice(&x0).unwrap(),
        period: 0.01,
        noise: 0.0,
        seed: 1,
    }
}

fn arcs(signed: &[f64]) -> Vec<WireArc, K> {
    signed
        .iter()
        .map(|&v| WireArc(0, if v > 0.0 { 1 } else { -1 }, v.abs()))
        .collect()
}

/// The Van der Pol model loaded, set up and a schedule loaded (id 1).
fn ready() -> (Bench<4>, std::vec::Vec<u8>, PlantSetup) {
    let model = file_model("van-der-pol");
    let bytes = bytes_of(model.compiled().unwrap());
    let mut b = Bench::<4>::new();
    assert_eq!(b.send_model(&bytes), Response::Ack);
    let s = setup(model, model_crc(&bytes));
    assert_eq!(b.ask(Request::SetPlantParams(s.clone())), Response::Ack);
    assert_eq!(
        b.ask(Request::LoadSchedule {
            id: 1,
            arcs: arcs(&[-0.6, 3.6])
        }),
        Response::Ack
    );
    (b, bytes, s)
}

/// Runs schedule 1 and returns its terminal sample.
fn run(b: &mut Bench<4>, trial: u32) -> (u32, std::vec::Vec<f64>) {
    match b.ask(Request::Run { id: 1, trial }) {
        Response::TrialDone {
            samples, terminal, ..
        } => (samples, terminal.1.to_vec()),
        r => panic!("{r:?}"),
    }
}

#[test]
fn every_shipped_model_fits_a_board_with_room_to_spare() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models");
    let mut names: std::vec::Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names.len(), 11, "{names:?}");
    for name in &names {
        let compiled = file_model(name).compiled().unwrap();
        let bytes = bytes_of(compiled);
        let chunks = bytes.len().div_ceil(MODEL_CHUNK_BYTES);
        let instructions = compiled.tape().len();
        println!(
            "{name}: {} bytes, {chunks} chunks, {instructions} instructions",
            bytes.len()
        );
        assert!(
            bytes.len() <= MAX_MODEL_BYTES / 2,
            "{name}: {} bytes",
            bytes.len()
        );
        assert!(
            instructions <= MAX_MODEL_INSTRUCTIONS / 2,
            "{name}: {instructions} instructions"
        );
    }
}

#[test]
fn a_file_model_runs_on_the_virtual_board_as_its_f64_simulation() {
    let (mut b, _, s) = ready();
    let (samples, terminal) = run(&mut b, 0);
    // 4.2 s at 0.01 s, and the terminal sample.
    assert_eq!(samples, 421);
    assert_eq!(terminal.len(), 2, "the model's 2 states, not the board's 4");
    // The same schedule on the f64 simulated plant.
    let model = file_model("van-der-pol");
    let schedule = mintime_core::Schedule::<32>::from_signed(&[-0.6, 3.6]).unwrap();
    let mut times = vec![0.0; 1024];
    let mut states = vec![0.0; 2048];
    let n = model
        .simulate(
            &s.params,
            &s.x0,
            &schedule,
            mintime_core::registry::Sampling::new(0.01, 0.0, 1),
            0,
            &mut times,
            &mut states,
        )
        .unwrap();
    assert_eq!(n as u32, samples);
    for (i, (&board, &exact)) in terminal.iter().zip(&states[2 * (n - 1)..]).enumerate() {
        assert!(
            (board - exact).abs() < 2e-5,
            "state {i}: {board} vs {exact}"
        );
    }
    // A second trial gives the same samples: the model is rebuilt from
    // the same held model and values.
    assert_eq!(run(&mut b, 1), (samples, terminal));
}

#[test]
fn a_model_in_many_chunks_is_taken_as_in_one() {
    let model = file_model("van-der-pol");
    let bytes = bytes_of(model.compiled().unwrap());
    let mut b = Bench::<4>::new();
    let crc = model_crc(&bytes);
    assert_eq!(
        b.ask(Request::ModelBegin {
            bytes: bytes.len() as u32,
            crc
        }),
        Response::Ack
    );
    for (i, chunk) in bytes.chunks(7).enumerate() {
        let r = Request::ModelChunk {
            offset: (i * 7) as u32,
            hex: encode_hex(chunk),
        };
        assert_eq!(b.ask(r), Response::Ack, "chunk {i}");
    }
    assert_eq!(b.ask(Request::ModelEnd), Response::Ack);
    assert_eq!(
        b.ask(Request::SetPlantParams(setup(model, crc))),
        Response::Ack
    );
}

#[test]
fn every_refusal_is_typed_and_keeps_the_model_set_up_and_schedule() {
    let (mut b, bytes, s) = ready();
    let before = run(&mut b, 0);
    let crc = model_crc(&bytes);
    let mut cases: std::vec::Vec<(&str, NackReason, std::vec::Vec<Request<K>>)> = vec![
        (
            "oversize",
            NackReason::Capacity,
            vec![Request::ModelBegin {
                bytes: MAX_MODEL_BYTES as u32 + 1,
                crc,
            }],
        ),
        (
            "empty",
            NackReason::Capacity,
            vec![Request::ModelBegin { bytes: 0, crc }],
        ),
        (
            "chunk before begin",
            NackReason::BadState,
            vec![Request::ModelChunk {
                offset: 0,
                hex: encode_hex(&bytes[..8]),
            }],
        ),
        (
            "end before begin",
            NackReason::BadState,
            vec![Request::ModelEnd],
        ),
    ];
    let begin = Request::ModelBegin {
        bytes: bytes.len() as u32,
        crc,
    };
    let chunk = |offset: usize, data: &[u8]| Request::ModelChunk {
        offset: offset as u32,
        hex: encode_hex(data),
    };
    cases.push((
        "bad offset",
        NackReason::ModelChunk,
        vec![
            begin.clone(),
            chunk(0, &bytes[..16]),
            chunk(32, &bytes[32..48]),
        ],
    ));
    cases.push((
        "past the declared size",
        NackReason::ModelChunk,
        vec![
            Request::ModelBegin { bytes: 8, crc },
            chunk(0, &bytes[..16]),
        ],
    ));
    cases.push((
        "not hexadecimal",
        NackReason::ModelChunk,
        vec![
            begin.clone(),
            Request::ModelChunk {
                offset: 0,
                hex: heapless::String::try_from("0x12").unwrap(),
            },
        ],
    ));
    cases.push((
        "ended early",
        NackReason::ModelChunk,
        vec![begin.clone(), chunk(0, &bytes[..16]), Request::ModelEnd],
    ));
    let mut wrong_crc: std::vec::Vec<Request<K>> = model_requests(&bytes).collect();
    wrong_crc[0] = Request::ModelBegin {
        bytes: bytes.len() as u32,
        crc: crc ^ 1,
    };
    cases.push(("bad CRC", NackReason::ModelHash, wrong_crc));
    for (what, reason, requests) in cases {
        let mut last = Response::Ack;
        for r in requests {
            last = b.ask(r);
            if last != Response::Ack {
                break;
            }
        }
        let (got, detail) = refused(last);
        assert_eq!(got, reason, "{what}: {detail}");
        assert!(!detail.is_empty(), "{what}: a detail");
        // The board still runs the same model, set-up and schedule.
        assert_eq!(run(&mut b, 0), before, "{what}");
    }
    // Bytes with a matching CRC that are not a compiled model.
    for (what, bad) in [
        ("truncated", bytes[..bytes.len() - 3].to_vec()),
        ("a byte too many", [&bytes[..], &[0]].concat()),
        ("garbage", vec![0xff; 64]),
    ] {
        let (reason, detail) = refused(b.send_model(&bad));
        assert_eq!(reason, NackReason::InvalidModel, "{what}: {detail}");
        assert_eq!(run(&mut b, 0), before, "{what}");
    }
    // A set-up whose values do not fit the model.
    let mut wrong = s.clone();
    wrong.params.pop();
    let (reason, detail) = refused(b.ask(Request::SetPlantParams(wrong)));
    assert_eq!(reason, NackReason::InvalidParams, "{detail}");
    assert_eq!(run(&mut b, 0), before);
}

/// [`Compiled`]'s and its tape's fields in their serialised order, to
/// make tapes that decode but fail `Compiled::checked`.
#[derive(Serialize, Deserialize)]
struct TapeFields {
    instructions: std::vec::Vec<Instruction>,
    constants: std::vec::Vec<f64>,
    sections: std::vec::Vec<u16>,
    inputs: u16,
    registers: u16,
    outputs: u16,
}

#[derive(Serialize, Deserialize)]
struct CompiledFields {
    tape: TapeFields,
    form: Form,
    states: u8,
    inputs: u8,
    parameters: u8,
    identified: u8,
}

fn to_bytes(c: &CompiledFields) -> std::vec::Vec<u8> {
    let mut buf = vec![0u8; MAX_MODEL_BYTES];
    postcard::to_slice(c, &mut buf).unwrap().to_vec()
}

/// A change to a compiled model's fields.
type Change<'a> = dyn Fn(&mut CompiledFields) + 'a;

#[test]
fn a_tape_that_fails_its_checks_is_refused_with_the_reason() {
    let model = file_model("van-der-pol");
    let bytes = bytes_of(model.compiled().unwrap());
    let fields = || postcard::from_bytes::<CompiledFields>(&bytes).unwrap();
    // The mirror is faithful: unchanged, it is the model's bytes.
    assert_eq!(to_bytes(&fields()), bytes);
    let mut b = Bench::<4>::new();
    let last = fields().tape.instructions.len() - 1;
    let cases: [(&str, &Change<'_>, &str); 5] = [
        (
            "a register out of range",
            &|c| c.tape.instructions[last].a = c.tape.registers + 3,
            "index is out of range",
        ),
        (
            "a write to an input",
            &|c| {
                let i = c
                    .tape
                    .instructions
                    .iter()
                    .position(|i| i.op != mintime_core::tape::Op::Store)
                    .unwrap();
                c.tape.instructions[i].dst = 0;
            },
            "writes an input",
        ),
        (
            "a non-finite constant",
            &|c| c.tape.constants[0] = f64::NAN,
            "non-finite",
        ),
        ("more states than any model", &|c| c.states = 9, "capacity"),
        (
            "the tape not the model's dimensions",
            &|c| c.parameters += 1,
            "dimensions",
        ),
    ];
    for (what, change, expected) in cases {
        let mut c = fields();
        change(&mut c);
        let bad = to_bytes(&c);
        let (reason, detail) = refused(b.send_model(&bad));
        assert_eq!(reason, NackReason::InvalidModel, "{what}: {detail}");
        assert!(detail.contains(expected), "{what}: {detail}");
    }
    // The board holds no model: a set-up naming one is refused.
    let (reason, detail) = refused(b.ask(Request::SetPlantParams(setup(model, model_crc(&bytes)))));
    assert_eq!(reason, NackReason::InvalidParams);
    assert!(detail.contains("holds none"), "{detail}");
    // The unchanged model is taken.
    assert_eq!(b.send_model(&bytes), Response::Ack);
    // A set-up naming another CRC is refused.
    let (reason, detail) = refused(b.ask(Request::SetPlantParams(setup(model, 1))));
    assert_eq!(reason, NackReason::InvalidParams);
    assert!(detail.contains("another compiled model"), "{detail}");
}

#[test]
fn a_model_over_the_boards_dimensions_is_refused() {
    let bytes = bytes_of(file_model("furuta").compiled().unwrap());
    let mut small = Bench::<2>::new();
    let (reason, detail) = refused(small.send_model(&bytes));
    assert_eq!(reason, NackReason::Capacity, "{detail}");
    assert!(detail.contains("states"), "{detail}");
    // Van der Pol fits 2 states.
    let vdp = bytes_of(file_model("van-der-pol").compiled().unwrap());
    assert_eq!(small.send_model(&vdp), Response::Ack);
}

#[test]
fn a_version_2_hello_is_refused_and_opens_nothing() {
    let mut b = Bench::<4>::new();
    b.seq += 1;
    let mut buf = [0u8; MAX_FRAME + 1];
    let n = encode_request(
        b.seq,
        &Request::<K>::Hello {
            version: 2,
            session: 99,
        },
        &mut buf,
    )
    .unwrap();
    let mut w = Wire(std::vec::Vec::new());
    b.board.receive(&buf[..n], &mut w);
    assert_eq!(
        w.0.iter()
            .map(|(_, r)| refused(r.clone()).0)
            .collect::<std::vec::Vec<_>>(),
        [NackReason::Version]
    );
    // The session of version 3 goes on.
    assert_eq!(b.ask(Request::Abort), Response::Ack);
    assert!(b.board.service().plant().max_model_bytes() > 0);
}

#[test]
fn the_exact_plant_takes_no_compiled_model() {
    use mintime_board::ExactPlant;
    use mintime_core::models::Acrobot;
    let mut plant = ExactPlant::<Acrobot<f64>, 4, 1, 64>::new();
    let model = file_model("van-der-pol");
    let (reason, _) = (
        plant
            .configure(&setup(model, 1))
            .expect_err("a compiled set-up on the acrobot's exact plant"),
        (),
    );
    assert!(reason.to_string().contains("another model"), "{reason}");
}

#[test]
fn a_model_over_the_boards_instruction_store_is_refused_by_its_count() {
    // The instruction count leads the bytes (a varint): 2,000 is past
    // the board's store, refused by name before anything is decoded.
    let mut bytes = std::vec::Vec::new();
    let mut n = 2000u32;
    while n >= 0x80 {
        bytes.push((n as u8) | 0x80);
        n >>= 7;
    }
    bytes.push(n as u8);
    bytes.extend_from_slice(&[0; 32]);
    let mut b = Bench::<4>::new();
    let (reason, detail) = refused(b.send_model(&bytes));
    assert_eq!(reason, NackReason::Capacity, "{detail}");
    assert!(
        detail.contains("2000 instructions")
            && detail.contains(&MAX_MODEL_INSTRUCTIONS.to_string()),
        "{detail}"
    );
}
