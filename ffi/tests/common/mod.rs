//! The Rust reference of the learning experiment: the core's learners on
//! the core's simulated plant, exactly as the examples run it through the
//! ABI (nominal model, plant with m1 = m2 = 1.4 sampled at 100 Hz without
//! noise, seed 11, the paper's initial guess, default settings).

#![allow(dead_code)]

use mintime_core::learn::exact::ExactLearner;
use mintime_core::learn::paper::PaperLearner;
use mintime_core::learn::{LearnSettings, Learner, Measurement, Plant, SimulatedPlant};
use mintime_core::models::acrobot::{self, Acrobot, AcrobotParams};
use mintime_core::Schedule;

/// Which learner.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Paper,
    Exact,
}

fn run<L: Learner<4, 32>>(learner: &L, guess: &Schedule<32>, limit: usize) -> (f64, usize) {
    let mut state = learner.start(guess).unwrap();
    let mut plant = SimulatedPlant::new(
        Acrobot::new(AcrobotParams::paper_plant()).unwrap(),
        acrobot::x0(),
        0.01,
        0.0,
        11,
    )
    .unwrap();
    let mut m = Box::new(Measurement::<4, { mintime_core::limits::SAMPLES }>::new());
    for trial in 0..limit {
        plant
            .run(trial, &learner.next_schedule(&state), &mut m)
            .unwrap();
        if learner.record(&mut state, &*m).unwrap().converged {
            return (learner.next_schedule(&state).tf(), trial + 1);
        }
    }
    panic!("the Rust learner did not converge in {limit} trials");
}

/// The learned tf and the number of trials of the core's learner.
pub fn rust_learned_tf(kind: Kind) -> (f64, usize) {
    let model = Acrobot::new(AcrobotParams::nominal()).unwrap();
    let guess = Schedule::<32>::from_signed(&acrobot::paper_initial_guess()).unwrap();
    let settings = LearnSettings::default();
    match kind {
        Kind::Paper => {
            let l = PaperLearner::<_, 4, 1>::new(&model, acrobot::x0(), acrobot::xf(), settings)
                .unwrap();
            run(&l, &guess, 5000)
        }
        Kind::Exact => {
            let l = ExactLearner::<_, 4, 1, 5>::new(&model, acrobot::x0(), acrobot::xf(), settings)
                .unwrap();
            run(&l, &guess, 30)
        }
    }
}

/// The exact learner on a built-in model's default experiment through the
/// registry's erased interface (the model nominal, the plant with the
/// documented mismatch, 100 Hz, no noise, seed 1, the default guess and
/// settings), as `examples/c/learn_builtin.c` runs it through the ABI:
/// `(learned tf, trials)`.
pub fn registry_learned_tf(name: &str) -> (f64, usize) {
    use mintime_core::limits::SAMPLES;
    use mintime_core::registry::{find, LearnerKind, Sampling};
    let model = find(name).unwrap();
    let values = model.values_with(&[]).unwrap();
    let plant = model.plant_values().unwrap();
    let (x0, xf) = model.task(&values).unwrap();
    let settings = LearnSettings::default();
    let boundary = (x0.as_slice(), xf.as_slice());
    let kind = LearnerKind::Exact;
    let mut state = model
        .learn_start(
            kind,
            &values,
            boundary,
            &model.guess(&values).unwrap(),
            &settings,
        )
        .unwrap();
    let (mut times, mut states) = (vec![0.0; SAMPLES], vec![0.0; SAMPLES * x0.len()]);
    for trial in 0..10 {
        let schedule = model
            .learn_next(kind, &values, boundary, &settings, &state)
            .unwrap();
        let n = model
            .simulate(
                &plant,
                &x0,
                &schedule,
                Sampling::new(0.01, 0.0, 1),
                trial,
                &mut times,
                &mut states,
            )
            .unwrap();
        let outcome = model
            .learn_record(
                kind,
                &values,
                boundary,
                &settings,
                &mut state,
                &times[..n],
                &states[..n * x0.len()],
            )
            .unwrap();
        if outcome.converged {
            return (state.schedule.normalized().tf(), trial + 1);
        }
    }
    panic!("the registry's exact learner did not converge on {name} in 10 trials");
}
