//! Learning against the firmware's real-time tasks without QEMU: the
//! board crate's `VirtualPlant` (the executor at 25 MHz counts, the
//! sampler, the simulated `f32` acrobot) behind the mock link. The same
//! loop as `mintime learn --plant qemu`, and the limits a real-time board
//! sets, refused before a trial starts.

use mintime_board::{Board, VirtualPlant};
use mintime_core::learn::{Measurement, Plant};
use mintime_core::models::{acrobot, Acrobot};
use mintime_host::learning::{
    run_session_on, Experiment, LearnerKind, Sched, SessionOptions, BOARD_TERMINAL_TOL, CAPACITY,
    SAMPLES,
};
use mintime_host::link::{plant_setup, Faults, LinkOptions, LinkPlant, MockLink};

type Virtual = VirtualPlant<Acrobot<f32>, 4, 1, CAPACITY, SAMPLES>;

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
