//! Learning against the firmware's real-time tasks without QEMU: the
//! board crate's `VirtualPlant` (the executor at 25 MHz counts, the
//! sampler, the simulated `f32` acrobot) behind the mock link. The same
//! loop as `mintime learn --plant qemu`, and the limits a real-time board
//! sets, refused before a trial starts.

use std::process::Command;

use mintime_board::{Board, VirtualPlant};
use mintime_core::learn::{Measurement, Plant};
use mintime_core::models::acrobot;
use mintime_host::learning::{
    run_session_on, Experiment, LearnerKind, Sched, SessionOptions, BOARD_TERMINAL_TOL, CAPACITY,
    SAMPLES,
};
use mintime_host::link::{
    acrobot_board, board_plant, plant_setup, virtual_board, ByteBoard, Faults, LinkOptions,
    LinkPlant, MockLink,
};

type Virtual = VirtualPlant<4, 1, CAPACITY, SAMPLES>;

fn virtual_plant(experiment: &Experiment) -> LinkPlant<MockLink> {
    let board = Box::new(Board::<Virtual, CAPACITY>::new(
        Virtual::new(25_000_000).unwrap(),
    ));
    let opts = LinkOptions::mock();
    let link = MockLink::spawn(board, Faults::NONE, 3, &opts).unwrap();
    LinkPlant::new(link, plant_setup(experiment).unwrap(), opts)
}

fn options(trials: usize) -> SessionOptions {
    SessionOptions {
        trials,
        retries: 3,
        state: None,
    }
}

#[test]
fn the_exact_learner_converges_on_the_real_time_board() {
    let mut experiment = Experiment::paper(LearnerKind::Exact);
    experiment.terminal_tol = BOARD_TERMINAL_TOL;
    let mut plant = virtual_plant(&experiment);
    let report =
        run_session_on::<_, 4>(&experiment, &mut plant, &options(10), &mut |_| {}).unwrap();
    let true_tf = report.true_tf.expect("the plant's optimum");
    println!(
        "virtual board: {} trials, terminal error {:.3e}, tf {:.9} vs {true_tf:.9}",
        report.trials, report.terminal_error, report.learned_tf
    );
    assert!(report.converged && report.trials <= 10, "{report:?}");
    assert!(report.terminal_error <= 1e-4);
    assert!((report.learned_tf - true_tf).abs() <= 1e-5);
}

#[test]
fn what_the_board_cannot_execute_is_refused_before_the_trial() {
    // A sample period of no whole number of 40 ns counts, and noise: the
    // session stops at once with the limit named, no trial is run.
    for (period, noise, why) in [
        (0.01 + 1e-9, 0.0, "timer steps"),
        (5e-4, 0.0, "1 ms control tick"),
        (0.01, 1e-3, "noise must be 0"),
    ] {
        let mut experiment = Experiment::paper(LearnerKind::Exact);
        experiment.period = period;
        experiment.noise = noise;
        // A short first trial, so that a 0.5 ms period fits the host's
        // sample capacity and reaches the board's own limit.
        experiment.initial = vec![vec![-0.5, 0.5]];
        let mut plant = virtual_plant(&experiment);
        let err =
            run_session_on::<_, 4>(&experiment, &mut plant, &options(5), &mut |_| {}).unwrap_err();
        assert!(err.to_string().contains(why), "{err}");
        assert!(err.to_string().contains("before it started"), "{err}");
        let stats = plant.stats();
        assert_eq!((stats.runs, stats.failed_attempts), (0, 1), "{why}");
    }
    // Two switches 5 µs apart: refused by the host before it is loaded.
    let experiment = Experiment::paper(LearnerKind::Exact);
    let mut plant = virtual_plant(&experiment);
    let mut m = Box::new(Measurement::<4, SAMPLES>::new());
    let close = Sched::from_signed(&[-1.0, 5e-6, -1.0]).unwrap();
    let err = Plant::<4, CAPACITY, SAMPLES>::run(&mut plant, 0, &close, &mut m).unwrap_err();
    assert!(err.to_string().contains("10 µs"), "{err}");
    assert_eq!(plant.stats().runs, 0);
    // The next, executable schedule runs on the same session.
    let ok = Sched::from_signed(&acrobot::PAPER_LEARNED).unwrap();
    Plant::<4, CAPACITY, SAMPLES>::run(&mut plant, 0, &ok, &mut m).unwrap();
    m.validate(ok.tf()).unwrap();
}

const BIN: &str = env!("CARGO_BIN_EXE_mintime");

/// `mintime ARGS` from the repository root: (exit code, stdout, stderr).
fn mintime(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(BIN)
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .args(args)
        .output()
        .expect("the binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn a_model_file_learns_on_the_virtual_board_from_the_cli() {
    // The compiled model goes to the board in the set-up frames; the
    // board runs it in f32 on its real-time tasks.
    let (code, out, err) = mintime(&[
        "learn",
        "--plant",
        "virtual",
        "--model-file",
        "models/van-der-pol.toml",
        "--learner",
        "exact",
        "--trials",
        "10",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let r: serde_json::Value = serde_json::from_str(&out).unwrap();
    let f = |k: &str| r[k].as_f64().unwrap();
    println!(
        "virtual board, van-der-pol: {} trials, terminal error (1-norm) {:.3e}, tf {:.9} vs {:.9}",
        r["trials"],
        f("terminal_error_l1"),
        f("learned_tf"),
        f("true_tf")
    );
    assert_eq!(r["model"], "van-der-pol");
    assert!(
        r["converged"].as_bool().unwrap() && r["trials"].as_u64().unwrap() <= 10,
        "{r}"
    );
    assert!(f("terminal_error_l1") <= 1e-5, "{r}");
    assert!((f("learned_tf") - f("true_tf")).abs() <= 1e-5, "{r}");
    assert_eq!(r["board"]["deadline_misses"], 0);
}

#[test]
fn the_mock_board_refuses_a_model_file_with_the_boards_that_take_one() {
    let (code, _, err) = mintime(&[
        "learn",
        "--plant",
        "mock",
        "--model-file",
        "models/van-der-pol.toml",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--plant virtual, serial, tcp or qemu"),
        "{err}"
    );
}

/// The Van der Pol experiment of its model file, and its board set-up.
fn van_der_pol() -> (Experiment, mintime_board::PlantSetup, Vec<u8>) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/van-der-pol.toml");
    let (model, file) = mintime_host::models::load_file(std::path::Path::new(path)).unwrap();
    let mut experiment = Experiment::default_for(model, LearnerKind::Exact).unwrap();
    experiment.model_file = Some(file);
    let (setup, bytes) = board_plant(&experiment).unwrap();
    (
        experiment,
        setup,
        bytes.expect("a model file's plant is sent compiled"),
    )
}

/// One trial of `schedule` over the mock link to `board`, sending `bytes`
/// as the compiled model.
fn one_trial(board: Box<dyn ByteBoard>, bytes: Vec<u8>, faults: Faults) -> Result<(), String> {
    let (experiment, setup, _) = van_der_pol();
    let opts = LinkOptions::mock();
    let link = MockLink::spawn(board, faults, 5, &opts).unwrap();
    let mut plant = LinkPlant::new(link, setup, opts).with_model(bytes);
    let schedule = experiment.initial_schedule().unwrap();
    let mut m = Box::new(Measurement::<2, SAMPLES>::new());
    Plant::<2, CAPACITY, SAMPLES>::run(&mut plant, 0, &schedule, &mut m)
        .map_err(|e| e.to_string())?;
    m.validate(schedule.tf()).map_err(|e| e.to_string())
}

#[test]
fn a_compiled_model_crosses_a_faulty_link_whole() {
    // Bit flips, lost, duplicated and delayed frames during the model's
    // transfer: every frame is CRC-checked and resent, and the board
    // takes the model whole (or the trial could not run).
    let (_, _, bytes) = van_der_pol();
    let faults: Faults = "flip=0.05,drop=0.05,dup=0.05,delay=0.02".parse().unwrap();
    one_trial(virtual_board(1).unwrap(), bytes, faults).unwrap();
}

#[test]
fn a_refused_model_stops_the_session_with_the_boards_reason() {
    let (_, _, bytes) = van_der_pol();
    // A board that takes built-ins only: refused by the host before any
    // model byte goes, by the board's declared capacity.
    let err = one_trial(acrobot_board(), bytes.clone(), Faults::NONE).unwrap_err();
    assert!(err.contains("max_model_bytes"), "{err}");
    // Bytes that are no compiled model: the board's typed refusal and its
    // detail reach the message.
    let mut garbage = bytes.clone();
    garbage.truncate(bytes.len() - 5);
    let err = one_trial(virtual_board(1).unwrap(), garbage, Faults::NONE).unwrap_err();
    assert!(
        err.contains("refused the compiled model") && err.contains("InvalidModel to ModelEnd"),
        "{err}"
    );
    assert!(err.contains("not a compiled model"), "{err}");
    // Too many bytes for the board's transfer buffer: refused before any
    // is sent, with the capacity named.
    let oversize = vec![0u8; mintime_board::protocol::MAX_MODEL_BYTES + 1];
    let err = one_trial(virtual_board(1).unwrap(), oversize, Faults::NONE).unwrap_err();
    assert!(err.contains("max_model_bytes"), "{err}");
}
