//! Work that grows with an input is bounded before it starts: sample counts
//! are computed, not discovered by integrating (issue 14).

use std::time::{Duration, Instant};

use mintime_core::integrate::{Integrator, Sensitivity, Tolerances};
use mintime_core::learn::{Measurement, Plant, SimulatedPlant};
use mintime_core::models::DoubleIntegrator;
use mintime_core::trajectory::{sample_count, simulate_sampled};
use mintime_core::{Error, Schedule};
use nalgebra::Vector2;

type S = Schedule<8>;

fn schedule(signed: &[f64]) -> S {
    S::from_signed(signed).unwrap()
}

/// The count agrees with the samples the simulation actually takes, also at
/// periods that divide `tf` (the tie rule) and at awkward roundings.
#[test]
fn sample_count_is_the_number_simulate_sampled_takes() {
    let model = DoubleIntegrator::<f64>::new(1.0).unwrap();
    let mut integrator = Integrator::new(Tolerances::default(), Sensitivity::Variational).unwrap();
    let mut cases = 0;
    for &(a, b) in &[
        (1.0, -1.0),
        (0.3, -0.7),
        (0.1, -0.2),
        (1.25, -0.5),
        (2.0, -3.0),
    ] {
        let sched = schedule(&[a, b]);
        let tf = sched.tf();
        for &period in &[
            0.01,
            0.1,
            0.05,
            0.3,
            0.25,
            1.0 / 3.0,
            0.007,
            5.0,
            tf,
            tf / 7.0,
        ] {
            let mut taken = 0usize;
            simulate_sampled::<_, 2, 1, 8>(
                &model,
                &Vector2::new(1.0, 0.0),
                &sched,
                &mut integrator,
                Some(period),
                &mut |_, _| {
                    taken += 1;
                    Ok(())
                },
            )
            .unwrap();
            assert_eq!(
                sample_count(tf, period, usize::MAX, "samples").unwrap(),
                taken,
                "tf {tf} period {period}"
            );
            cases += 1;
        }
    }
    assert_eq!(cases, 50);
}

#[test]
fn sample_count_refuses_past_the_limit_at_once() {
    let started = Instant::now();
    for (tf, period) in [(7.8, 1e-9), (7.8, 1e-6), (1e308, 0.01), (7.8, 5e-324)] {
        assert_eq!(
            sample_count(tf, period, 4096, "measurement samples"),
            Err(Error::Capacity {
                what: "measurement samples",
                capacity: 4096
            }),
            "tf {tf} period {period}"
        );
    }
    assert!(matches!(
        sample_count(f64::INFINITY, 0.01, 4096, "x"),
        Err(Error::NonFinite { .. })
    ));
    assert!(matches!(
        sample_count(1.0, 0.0, 4096, "x"),
        Err(Error::InvalidSettings { .. })
    ));
    // Exactly at the limit: 0, 4094 inner samples, tf.
    assert_eq!(sample_count(40.95, 0.01, 4096, "x"), Ok(4096));
    assert!(sample_count(40.96, 0.01, 4096, "x").is_err());
    assert!(started.elapsed() < Duration::from_millis(100));
}

/// The simulated plant refuses a trial that cannot fit its measurement
/// before integrating anything, and a full buffer stops the simulation.
#[test]
fn simulated_plant_refuses_oversized_trials_quickly() {
    let model = DoubleIntegrator::<f64>::new(1.0).unwrap();
    let mut out = Box::new(Measurement::<2, 4096>::new());
    for (period, signed) in [
        (1e-9, vec![1.0, -1.0]),
        (1e-6, vec![1.0, -1.0]),
        (0.01, vec![1e308, -1.0]),
        (0.01, vec![1e5, -1e5]),
    ] {
        let mut plant =
            SimulatedPlant::<_, 2, 1>::new(model, Vector2::new(1.0, 0.0), period, 0.0, 1).unwrap();
        let started = Instant::now();
        let result = Plant::<2, 8, 4096>::run(&mut plant, 0, &schedule(&signed), &mut out);
        assert!(
            matches!(
                result,
                Err(Error::Capacity { .. }) | Err(Error::NonFinite { .. })
            ),
            "{period} {signed:?}: {result:?}"
        );
        assert!(
            started.elapsed() < Duration::from_millis(50),
            "{period} {signed:?}: {:?}",
            started.elapsed()
        );
    }
}

/// A finite but absurd state (the fuzzer's `θ2 = -7.3e211`) is refused
/// before anything is integrated: from it, a one-iteration solve spent the
/// integrator's whole step budget in slow argument reductions.
#[test]
fn absurd_states_are_refused_before_integrating() {
    use mintime_core::learn::exact::ExactLearner;
    use mintime_core::learn::{LearnSettings, Learner};
    use mintime_core::models::{acrobot, Acrobot, AcrobotParams};
    use mintime_core::solver::{solve, Problem, Settings};
    use nalgebra::Vector4;

    let model = Acrobot::<f64>::new(AcrobotParams::nominal()).unwrap();
    let guess = Schedule::<32>::from_signed(&acrobot::paper_initial_guess()).unwrap();
    let absurd = Vector4::new(0.0, -7.3e211, 8.9e194, 0.0);
    let started = Instant::now();
    for (x0, xf) in [(absurd, acrobot::xf()), (acrobot::x0(), absurd)] {
        let problem = Problem {
            model: &model,
            x0,
            xf,
        };
        assert!(matches!(
            solve::<_, 4, 1, 32>(&problem, &guess, &Settings::default()),
            Err(Error::OutOfRange { .. })
        ));
    }
    assert!(matches!(
        SimulatedPlant::<_, 4, 1>::new(model, absurd, 0.01, 0.0, 1),
        Err(Error::OutOfRange { .. })
    ));
    // 1e9 itself is accepted: the bound is on magnitude beyond it.
    assert!(
        SimulatedPlant::<_, 4, 1>::new(model, Vector4::new(1e9, 0.0, 0.0, 0.0), 0.01, 0.0, 1)
            .is_ok()
    );
    // A measured state beyond the bound is an unusable measurement, and
    // the learner is left as it was.
    let learner = ExactLearner::<_, 4, 1, 5>::new(
        &model,
        acrobot::x0(),
        acrobot::xf(),
        LearnSettings::default(),
    )
    .unwrap();
    let mut state = learner.start(&guess).unwrap();
    let before = state.clone();
    let mut m = Box::new(Measurement::<4, 4096>::new());
    let tf = learner.next_schedule(&state).tf();
    m.push(0.0, &acrobot::x0()).unwrap();
    m.push(tf, &Vector4::new(1e300, 0.0, 0.0, 0.0)).unwrap();
    assert!(matches!(
        learner.record(&mut state, &m),
        Err(Error::BadMeasurement { .. })
    ));
    assert_eq!(state, before);
    assert!(started.elapsed() < Duration::from_millis(100));
}
