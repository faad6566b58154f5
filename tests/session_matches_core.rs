//! Cross-crate: the host's learning session (state file, retries, link
//! plumbing) adds nothing to the numerics — it ends exactly where core's
//! learner driven by hand does.

use mintime_core::learn::{
    exact::ExactLearner, LearnSettings, Learner, Measurement, Plant, SimulatedPlant,
};
use mintime_core::models::{acrobot, Acrobot, AcrobotParams};
use mintime_core::Schedule;
use mintime_host::learning::{run_session_on, Experiment, LearnerKind, SessionOptions};

#[test]
fn host_session_equals_core_learner_driven_by_hand() {
    let experiment = Experiment::paper(LearnerKind::Exact);
    let plant_model = Acrobot::<f64>::new(AcrobotParams::paper_plant()).unwrap();
    let mut plant =
        SimulatedPlant::<_, 4, 1>::new(plant_model, acrobot::x0(), 0.01, 0.0, experiment.seed)
            .unwrap();
    let options = SessionOptions {
        trials: 30,
        retries: 1,
        state: None,
    };
    let report = run_session_on::<_, 4>(&experiment, &mut plant, &options, &mut |_| {}).unwrap();

    let model = Acrobot::<f64>::new(AcrobotParams::nominal()).unwrap();
    let guess = Schedule::<32>::from_signed(&acrobot::paper_initial_guess()).unwrap();
    let learner = ExactLearner::<_, 4, 1, 5>::new(
        &model,
        acrobot::x0(),
        acrobot::xf(),
        LearnSettings::default(),
    )
    .unwrap();
    let mut state = learner.start(&guess).unwrap();
    let mut plant =
        SimulatedPlant::<_, 4, 1>::new(plant_model, acrobot::x0(), 0.01, 0.0, experiment.seed)
            .unwrap();
    let mut m = Box::new(Measurement::<4, 4096>::new());
    for trial in 0..30 {
        plant
            .run(trial, &learner.next_schedule(&state), &mut m)
            .unwrap();
        if learner.record(&mut state, &m).unwrap().converged {
            break;
        }
    }
    let by_hand: Vec<f64> = learner.next_schedule(&state).signed(0).collect();
    assert_eq!(report.intervals, by_hand);
    assert_eq!(report.trials, state.trial);
    assert!(report.converged);
}
