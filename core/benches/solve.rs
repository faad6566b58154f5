//! The acrobot swing-up on the paper's actual plant (`m1 = m2 = 1.4`) from
//! the paper's 13-interval guess, with the default (Newton) strategy and
//! with the paper's gains (eq. 8, `k_r = 0.05`, `k_n = 0.0125`).
//!
//! `cargo bench -p mintime-core --bench solve`

// `criterion_group!` defines an undocumented public function.
#![allow(missing_docs)]

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion, SamplingMode};
use mintime_core::models::acrobot::{self, Acrobot, AcrobotParams};
use mintime_core::solver::{solve, Problem, Settings, Status};
use mintime_core::Schedule;

fn acrobot_paper_plant(c: &mut Criterion) {
    let model = Acrobot::<f64>::new(AcrobotParams::paper_plant()).expect("valid parameters");
    let problem = Problem {
        model: &model,
        x0: acrobot::x0(),
        xf: acrobot::xf(),
    };
    let guess = Schedule::<32>::from_signed(&acrobot::paper_initial_guess()).expect("valid guess");
    let run = |settings: &Settings| {
        let sol =
            solve::<_, 4, 1, 32>(black_box(&problem), black_box(&guess), settings).expect("solves");
        debug_assert_eq!(sol.status, Status::Converged);
        sol
    };

    let mut group = c.benchmark_group("acrobot_paper_plant");
    let newton = Settings::default();
    group.bench_function("default_strategy", |b| b.iter(|| run(&newton)));

    // About 0.6 s a solve: ten flat samples of one solve each.
    let paper = Settings::paper();
    group
        .sample_size(10)
        .sampling_mode(SamplingMode::Flat)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(8));
    group.bench_function("paper_gains", |b| b.iter(|| run(&paper)));
    group.finish();
}

criterion_group!(benches, acrobot_paper_plant);
criterion_main!(benches);
