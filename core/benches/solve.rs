//! The acrobot swing-up on the paper's actual plant (`m1 = m2 = 1.4`) from
//! the paper's 13-interval guess, with the default (Newton) strategy and
//! with the paper's gains (eq. 8, `k_r = 0.05`, `k_n = 0.0125`); the same
//! plant with a weaker motor (`u_max = 1.5`, 19 intervals in the guess);
//! and one update of the exact learner (identification and re-solve) after
//! the guess ran on the plant.
//!
//! `cargo bench -p mintime-core --bench solve`

// `criterion_group!` defines an undocumented public function.
#![allow(missing_docs)]

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion, SamplingMode};
use mintime_core::learn::{
    exact::ExactLearner, LearnSettings, Learner, Measurement, Plant, SimulatedPlant,
};
use mintime_core::models::acrobot::{self, Acrobot, AcrobotParams};
use mintime_core::solver::{solve, Problem, Settings, Status};
use mintime_core::Schedule;

/// The paper's guess formula at `u_max` (`acrobot::swing_up_guess`).
fn guess_for(u_max: f64) -> Schedule<32> {
    acrobot::swing_up_guess(u_max, acrobot::swing_up_swings(u_max)).expect("valid guess")
}

fn acrobot_paper_plant(c: &mut Criterion) {
    let model = Acrobot::<f64>::new(AcrobotParams::paper_plant()).expect("valid parameters");
    let problem = Problem {
        model: &model,
        x0: acrobot::x0(),
        xf: acrobot::xf(),
    };
    let guess = Schedule::<32>::from_signed(&acrobot::paper_initial_guess()).expect("valid guess");
    assert_eq!(guess, guess_for(3.0));
    let run =
        |problem: &Problem<'_, Acrobot<f64>, 4>, guess: &Schedule<32>, settings: &Settings| {
            let sol = solve::<_, 4, 1, 32>(black_box(problem), black_box(guess), settings)
                .expect("solves");
            debug_assert_eq!(sol.status, Status::Converged);
            sol
        };

    let mut group = c.benchmark_group("acrobot_paper_plant");
    let newton = Settings::default();
    group.bench_function("default_strategy", |b| {
        b.iter(|| run(&problem, &guess, &newton))
    });

    let weak = Acrobot::<f64>::new(AcrobotParams {
        u_max: 1.5,
        ..AcrobotParams::paper_plant()
    })
    .expect("valid parameters");
    let weak_problem = Problem {
        model: &weak,
        ..problem
    };
    let weak_guess = guess_for(1.5);
    group.bench_function("u_max_1.5", |b| {
        b.iter(|| run(&weak_problem, &weak_guess, &newton))
    });

    let nominal = Acrobot::<f64>::new(AcrobotParams::nominal()).expect("valid parameters");
    let mut plant =
        SimulatedPlant::<_, 4, 1>::new(model, acrobot::x0(), 0.01, 0.0, 1).expect("valid plant");
    let mut measurement = Box::new(Measurement::<4, 4096>::new());
    plant.run(0, &guess, &mut measurement).expect("runs");
    group.bench_function("exact_learner_update", |b| {
        b.iter(|| {
            let learner = ExactLearner::<_, 4, 1, 5>::new(
                &nominal,
                acrobot::x0(),
                acrobot::xf(),
                LearnSettings::default(),
            )
            .expect("valid learner");
            let mut state = learner.start(&guess).expect("valid guess");
            learner
                .record(&mut state, black_box(&measurement))
                .expect("updates")
        })
    });

    // About 0.1 s a solve: ten flat samples of one solve each.
    let paper = Settings::paper();
    group
        .sample_size(10)
        .sampling_mode(SamplingMode::Flat)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    group.bench_function("paper_gains", |b| b.iter(|| run(&problem, &guess, &paper)));
    group.finish();
}

criterion_group!(benches, acrobot_paper_plant);
criterion_main!(benches);
