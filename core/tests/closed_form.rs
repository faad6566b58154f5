//! The solver against plants whose time-optimal solutions are known in
//! closed form.

use mintime_core::models::{
    double_integrator_min_time, oscillator_min_time_from_axis, DoubleIntegrator,
    HarmonicOscillator, PlanarDoubleIntegrator,
};
use mintime_core::pmp::{check, solve_verified, PmpSettings};
use mintime_core::solver::{solve, Problem, Settings, Status};
use mintime_core::{Level, Schedule};
use nalgebra::{Vector2, Vector4};
use std::f64::consts::PI;

type S = Schedule<32>;

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

#[test]
fn double_integrator_matches_closed_form_from_many_states() {
    let model = DoubleIntegrator::<f64>::new(1.5).unwrap();
    for (x0, guess) in [
        ([1.0, 0.0], [-0.5, 0.5]),
        ([-2.0, 1.0], [0.8, -1.2]),
        ([0.3, 2.0], [-2.0, 1.5]),
        ([4.0, -3.0], [1.0, -1.0, 1.0]).map_guess(),
    ] {
        let problem = Problem {
            model: &model,
            x0: Vector2::new(x0[0], x0[1]),
            xf: Vector2::zeros(),
        };
        let (tf, t1, sign) = double_integrator_min_time(x0, 1.5);
        for settings in [Settings::default(), Settings::paper()] {
            let sol = solve::<_, 2, 1, 32>(&problem, &S::from_signed(&guess).unwrap(), &settings)
                .unwrap();
            assert_eq!(
                sol.status,
                Status::Converged,
                "{x0:?} {:?}",
                settings.strategy
            );
            assert!(rel(sol.tf, tf) < 1e-6, "{x0:?}: tf {} vs {tf}", sol.tf);
            let arcs: Vec<f64> = sol.schedule.signed(0).collect();
            assert_eq!(arcs.len(), 2, "{x0:?}: {arcs:?}");
            assert_eq!(arcs[0].signum(), sign);
            assert!(
                rel(arcs[0].abs(), t1) < 1e-6,
                "{x0:?}: switch {} vs {t1}",
                arcs[0]
            );
            assert!(sol.terminal_error < 1e-9);
        }
    }
}

/// Lets a 3-interval guess sit in the same table as 2-interval ones.
trait MapGuess {
    fn map_guess(self) -> ([f64; 2], [f64; 2]);
}
impl MapGuess for ([f64; 2], [f64; 3]) {
    fn map_guess(self) -> ([f64; 2], [f64; 2]) {
        // From (4, −3) the optimum is one lower arc then one upper arc; a
        // guess of the wrong pattern start (+) would need a deletion,
        // tested separately below.
        (self.0, [-self.1[0], -self.1[1]])
    }
}

#[test]
fn double_integrator_deletes_a_wrong_leading_interval() {
    let model = DoubleIntegrator::<f64>::new(1.0).unwrap();
    let problem = Problem {
        model: &model,
        x0: Vector2::new(1.0, 0.0),
        xf: Vector2::zeros(),
    };
    // Starts with a useless upper arc: it must shrink to zero and go.
    let guess = S::from_signed(&[0.3, -1.2, 1.1]).unwrap();
    for settings in [Settings::default(), Settings::paper()] {
        let sol = solve::<_, 2, 1, 32>(&problem, &guess, &settings).unwrap();
        assert_eq!(sol.status, Status::Converged);
        let arcs: Vec<f64> = sol.schedule.signed(0).collect();
        assert_eq!(arcs.len(), 2, "{arcs:?}");
        assert!(
            (arcs[0] + 1.0).abs() < 1e-6 && (arcs[1] - 1.0).abs() < 1e-6,
            "{arcs:?}"
        );
    }
}

#[test]
fn harmonic_oscillator_matches_closed_form() {
    let model = HarmonicOscillator::<f64>::new(1.0).unwrap();
    for a in [0.5, 1.0, 1.8] {
        let exact = oscillator_min_time_from_axis(a).unwrap();
        let problem = Problem {
            model: &model,
            x0: Vector2::new(a, 0.0),
            xf: Vector2::zeros(),
        };
        let guess = S::from_signed(&[-0.8 * exact[0].abs(), 1.2 * exact[1]]).unwrap();
        for settings in [Settings::default(), Settings::paper()] {
            let sol = solve::<_, 2, 1, 32>(&problem, &guess, &settings).unwrap();
            assert_eq!(sol.status, Status::Converged);
            let arcs: Vec<f64> = sol.schedule.signed(0).collect();
            assert_eq!(arcs.len(), 2);
            assert!(
                rel(arcs[0], exact[0]) < 1e-6 && rel(arcs[1], exact[1]) < 1e-6,
                "{a}: {arcs:?} vs {exact:?}"
            );
            let report = check::<_, 2, 1, 32>(
                &problem,
                &sol.schedule,
                &settings,
                &PmpSettings::default(),
                &mut |_| {},
            )
            .unwrap();
            assert!(report.verified, "{a}: {report:?}");
        }
    }
}

/// From (3, 0) two arcs can reach the origin only the long way round: an
/// isolated feasible point (as many intervals as constraints), so
/// stationary, but not optimal. The check must reject it, and the restart
/// from (6) must find the optimum, whose interior arcs last exactly π (the
/// switching function of the oscillator is a sinusoid of period 2π).
#[test]
fn stationary_but_wrong_candidate_fails_the_check_and_the_restart_finds_the_optimum() {
    let model = HarmonicOscillator::<f64>::new(1.0).unwrap();
    let problem = Problem {
        model: &model,
        x0: Vector2::new(3.0, 0.0),
        xf: Vector2::zeros(),
    };
    let fixed = Settings {
        add_intervals: false,
        ..Settings::default()
    };
    let wrong =
        solve::<_, 2, 1, 32>(&problem, &S::from_signed(&[2.6, -5.0]).unwrap(), &fixed).unwrap();
    assert_eq!(wrong.status, Status::Converged);
    assert_eq!(wrong.schedule.len(), 2);
    let report = check::<_, 2, 1, 32>(
        &problem,
        &wrong.schedule,
        &fixed,
        &PmpSettings::default(),
        &mut |_| {},
    )
    .unwrap();
    assert!(!report.verified, "{report:?}");
    assert!(report.verdicts.iter().any(|v| !v.sign_consistent));

    let verified = solve_verified::<_, 2, 1, 32>(
        &problem,
        &S::from_signed(&[2.6, -5.0]).unwrap(),
        &fixed,
        &PmpSettings::default(),
        &mut |_| {},
    )
    .unwrap();
    assert!(verified.restarts >= 1);
    assert!(verified.report.verified, "{:?}", verified.report);
    let arcs: Vec<f64> = verified.solution.schedule.signed(0).collect();
    assert!(
        verified.solution.tf < wrong.tf - 1.0,
        "{} vs {}",
        verified.solution.tf,
        wrong.tf
    );
    assert!(arcs.len() >= 3, "{arcs:?}");
    for interior in &arcs[1..arcs.len() - 1] {
        assert!((interior.abs() - PI).abs() < 1e-6, "{arcs:?}");
    }
    assert!(arcs[0].abs() < PI && arcs[arcs.len() - 1].abs() < PI);
}

#[test]
fn two_inputs_with_equal_durations() {
    // Symmetric: both axes from 1 to 0 with |u| ≤ 1: tf = 2, switch at 1.
    let model = PlanarDoubleIntegrator::<f64>::new(1.0, 1.0).unwrap();
    let problem = Problem {
        model: &model,
        x0: Vector4::new(1.0, 0.0, 1.0, 0.0),
        xf: Vector4::zeros(),
    };
    let guess = S::from_signed_inputs(&[&[-0.7, 1.5], &[-1.2, 0.6]]).unwrap();
    let sol = solve::<_, 4, 2, 32>(&problem, &guess, &Settings::default()).unwrap();
    assert_eq!(sol.status, Status::Converged);
    for j in 0..2 {
        let arcs: Vec<f64> = sol.schedule.signed(j).collect();
        assert_eq!(arcs.len(), 2, "input {j}: {arcs:?}");
        assert!(
            (arcs[0] + 1.0).abs() < 1e-6 && (arcs[1] - 1.0).abs() < 1e-6,
            "{arcs:?}"
        );
    }
    assert!((sol.tf - 2.0).abs() < 1e-6);

    // Asymmetric: axis 2 alone would take 2·sqrt(1/2); the pair takes the
    // slower axis's time, 2, and axis 1 keeps its closed-form switch.
    let model = PlanarDoubleIntegrator::<f64>::new(1.0, 2.0).unwrap();
    let problem = Problem {
        model: &model,
        ..problem
    };
    let guess = S::from_signed_inputs(&[&[-0.9, 1.2], &[-0.5, 0.6, -0.4, 0.5]]).unwrap();
    let sol = solve::<_, 4, 2, 32>(&problem, &guess, &Settings::default()).unwrap();
    assert_eq!(sol.status, Status::Converged, "{sol:?}");
    assert!((sol.tf - 2.0).abs() < 1e-6, "tf {}", sol.tf);
    assert!((sol.schedule.tf_of(1) - 2.0).abs() < 1e-9);
    let first: Vec<f64> = sol.schedule.signed(0).collect();
    assert_eq!(first.len(), 2);
    assert!((first[0] + 1.0).abs() < 1e-6, "{first:?}");
    assert!(sol.terminal_error < 1e-9);
    assert_eq!(sol.schedule.arcs_of(1)[0].level, Level::Lower);
}

/// From a guess whose second interval is driven through zero, the residual
/// has a local minimum on the boundary `d ≥ 0` (a spurious fixed point of
/// Gauss–Newton steps): the search must say so, not loop or claim success.
#[test]
fn a_start_outside_the_basin_is_reported_stalled() {
    let model = DoubleIntegrator::<f64>::new(1.5).unwrap();
    let problem = Problem {
        model: &model,
        x0: Vector2::new(0.3, 2.0),
        xf: Vector2::zeros(),
    };
    for settings in [Settings::default(), Settings::paper()] {
        let sol = solve::<_, 2, 1, 32>(&problem, &S::from_signed(&[-1.0, 1.0]).unwrap(), &settings)
            .unwrap();
        assert_eq!(sol.status, Status::Stalled, "{:?}", settings.strategy);
        assert!(sol.terminal_error > 1.0);
        assert!(sol.iterations < 1000);
    }
}

/// The faster axis must be slowed to the common `tf` by a third arc that
/// only the trailing zero-length interval can become: from two arcs per
/// input, the approach releases it (its growth alone lowers the residual)
/// and the search reaches the slower axis's closed-form time, verified.
#[test]
fn the_faster_axis_grows_a_third_arc_from_a_two_arc_guess() {
    let model = PlanarDoubleIntegrator::<f64>::new(1.0, 0.5).unwrap();
    for x0 in [
        [3.0, 0.0, -1.0, 0.0],
        [-2.0, -1.0, -1.0, 0.0],
        [3.0, 0.5, 2.0, 0.0],
    ] {
        let problem = Problem {
            model: &model,
            x0: Vector4::from(x0),
            xf: Vector4::zeros(),
        };
        let t1 = double_integrator_min_time([x0[0], x0[1]], 1.0).0;
        let t2 = double_integrator_min_time([x0[2], x0[3]], 0.5).0;
        let reference = t1.max(t2);
        // Two arcs per input, each half of 1.2 times the slower axis's
        // rest-to-rest bound, the first against the position.
        let t = 1.2
            * (x0[1].abs() + 2.0 * x0[0].abs().sqrt())
                .max(x0[3].abs() / 0.5 + 2.0 * (x0[2].abs() / 0.5).sqrt());
        let (s1, s2) = (-x0[0].signum(), -x0[2].signum());
        let guess = S::from_signed_inputs(&[
            &[s1 * t / 2.0, -s1 * t / 2.0],
            &[s2 * t / 2.0, -s2 * t / 2.0],
        ])
        .unwrap();
        let v = solve_verified::<_, 4, 2, 32>(
            &problem,
            &guess,
            &Settings::default(),
            &PmpSettings::default(),
            &mut |_| {},
        )
        .unwrap();
        assert_eq!(v.solution.status, Status::Converged, "{x0:?}");
        assert!(v.report.verified, "{x0:?}");
        assert!(
            rel(v.solution.tf, reference) < 1e-9,
            "{x0:?}: {} vs {reference}",
            v.solution.tf
        );
    }
}

/// From a far start on the axis with equal half-period arcs (a degenerate
/// guess: every switch column of the terminal Jacobian is parallel), the
/// approach's capped steps still reach the optimum, which is verified.
#[test]
fn a_far_oscillator_start_from_half_period_arcs_reaches_the_optimum() {
    let model = HarmonicOscillator::<f64>::new(1.0).unwrap();
    for a in [19.0, 27.0] {
        let problem = Problem {
            model: &model,
            x0: Vector2::new(a, 0.0),
            xf: Vector2::zeros(),
        };
        let n = (a / 2.0_f64).ceil() as usize + 1;
        let signed: Vec<f64> = (0..n).map(|k| if k % 2 == 0 { PI } else { -PI }).collect();
        let v = solve_verified::<_, 2, 1, 32>(
            &problem,
            &S::from_signed(&signed).unwrap(),
            &Settings::default(),
            &PmpSettings::default(),
            &mut |_| {},
        )
        .unwrap();
        assert_eq!(v.solution.status, Status::Converged, "a = {a}");
        assert!(v.report.verified, "a = {a}");
        // Each half period moves the state at most 2 closer: at least
        // ⌈a/2⌉ arcs, π each in the interior.
        assert!(
            v.solution.schedule.len() >= (a / 2.0_f64).ceil() as usize,
            "a = {a}"
        );
        assert!(
            v.solution.tf < PI * (a / 2.0 + 2.0),
            "a = {a}: tf {}",
            v.solution.tf
        );
    }
}
