//! The paper's case study: the acrobot swing-up on the actual plant
//! (`m1 = m2 = 1.4`) from the paper's 13-interval guess.

use mintime_core::integrate::Sensitivity;
use mintime_core::models::acrobot::{self, Acrobot, AcrobotParams, PAPER_TRUE_OPTIMUM};
use mintime_core::pmp::{check, PmpSettings};
use mintime_core::solver::{solve, Problem, Settings, Status};
use mintime_core::trajectory::simulate;
use mintime_core::{integrate::Integrator, Error, Schedule};

type S = Schedule<32>;

fn plant() -> Acrobot<f64> {
    Acrobot::new(AcrobotParams::paper_plant()).unwrap()
}

fn assert_paper_optimum(settings: &Settings) {
    let model = plant();
    let problem = Problem {
        model: &model,
        x0: acrobot::x0(),
        xf: acrobot::xf(),
    };
    let guess = S::from_signed(&acrobot::paper_initial_guess()).unwrap();
    let sol = solve::<_, 4, 1, 32>(&problem, &guess, settings).unwrap();
    assert_eq!(sol.status, Status::Converged, "{:?}", settings.strategy);
    let arcs: Vec<f64> = sol.schedule.signed(0).collect();
    assert_eq!(arcs.len(), 8, "{arcs:?}");
    assert!((sol.tf - 7.5512).abs() < 1e-4, "tf {}", sol.tf);
    for (a, b) in arcs.iter().zip(PAPER_TRUE_OPTIMUM) {
        assert!((a - b).abs() < 1e-3, "{arcs:?}");
    }
    assert!(sol.terminal_error <= 1e-9, "{}", sol.terminal_error);
    // The terminal error re-measured by an independent simulation.
    let mut integrator = Integrator::new(settings.tolerances, Sensitivity::Variational).unwrap();
    let x = simulate::<_, 4, 1, 32>(&model, &problem.x0, &sol.schedule, &mut integrator).unwrap();
    assert!((x - problem.xf).amax() <= 1e-9);

    // Pontryagin: λ(0) from (11), costate by (5), switching function by (6).
    let mut samples = 0;
    let report = check::<_, 4, 1, 32>(
        &problem,
        &sol.schedule,
        settings,
        &PmpSettings::default(),
        &mut |_| samples += 1,
    )
    .unwrap();
    assert!(samples >= 4000);
    assert!(report.verified, "{report:?}");
    assert!(report.hamiltonian_max < 1e-6);
    for v in report.verdicts.iter().take(7) {
        assert!(v.crossing_offset.unwrap() < 1e-3, "{v:?}");
        assert!(v.sign_consistent);
    }
}

#[test]
fn newton_strategy_reaches_the_paper_optimum_in_tens_of_iterations() {
    let settings = Settings::default();
    assert_paper_optimum(&settings);
    let model = plant();
    let problem = Problem {
        model: &model,
        x0: acrobot::x0(),
        xf: acrobot::xf(),
    };
    let sol = solve::<_, 4, 1, 32>(
        &problem,
        &S::from_signed(&acrobot::paper_initial_guess()).unwrap(),
        &settings,
    )
    .unwrap();
    assert!(sol.iterations < 100, "{}", sol.iterations);
}

#[test]
fn paper_gains_reach_the_paper_optimum() {
    assert_paper_optimum(&Settings::paper());
}

#[test]
fn discrete_map_sensitivities_reach_the_same_optimum() {
    assert_paper_optimum(&Settings {
        sensitivity: Sensitivity::DiscreteMap,
        ..Settings::default()
    });
}

#[test]
fn bad_input_is_a_typed_error() {
    let model = plant();
    let good = S::from_signed(&acrobot::paper_initial_guess()).unwrap();
    let mut x0 = acrobot::x0::<f64>();
    x0[2] = f64::NAN;
    let nan = Problem {
        model: &model,
        x0,
        xf: acrobot::xf(),
    };
    assert!(matches!(
        solve::<_, 4, 1, 32>(&nan, &good, &Settings::default()),
        Err(Error::NonFinite { .. })
    ));
    // u_min ≥ u_max.
    assert!(Acrobot::<f64>::new(AcrobotParams {
        u_max: -1.0,
        ..AcrobotParams::nominal()
    })
    .is_err());
    // More intervals than capacity.
    assert!(matches!(
        Schedule::<8>::from_signed(&acrobot::paper_initial_guess()),
        Err(Error::Capacity { capacity: 8, .. })
    ));
    // Empty schedule.
    assert!(matches!(S::from_signed(&[]), Err(Error::EmptySchedule)));
    // A singular mass matrix (second link without inertia or offset).
    assert!(matches!(
        Acrobot::<f64>::new(AcrobotParams {
            i2: 0.0,
            lc2: 0.0,
            ..AcrobotParams::nominal()
        }),
        Err(Error::SingularMassMatrix)
    ));
    // Bad gains.
    let problem = Problem {
        model: &model,
        x0: acrobot::x0(),
        xf: acrobot::xf(),
    };
    let bad = Settings {
        strategy: mintime_core::solver::Strategy::Paper {
            k_r: 0.01,
            k_n: 0.5,
        },
        ..Settings::default()
    };
    assert!(matches!(
        solve::<_, 4, 1, 32>(&problem, &good, &bad),
        Err(Error::InvalidSettings { .. })
    ));
}
