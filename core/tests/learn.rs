//! Learning with the plant in the loop (eq. 12) on the paper's experiment:
//! nominal model, plant with both masses 40 % heavier.

use mintime_core::learn::{
    exact::ExactLearner, paper::PaperLearner, JacobianSource, LearnSettings, Learner, LearnerState,
    Measurement, Plant, SimulatedPlant,
};
use mintime_core::models::acrobot::{self, Acrobot, AcrobotParams};
use mintime_core::solver::{solve, Problem, Settings, Status};
use mintime_core::{Error, Schedule};
use nalgebra::Vector4;

type S = Schedule<32>;
type M = Measurement<4, 4096>;

fn nominal() -> Acrobot<f64> {
    Acrobot::new(AcrobotParams::nominal()).unwrap()
}

fn plant(noise: f64) -> SimulatedPlant<Acrobot<f64>, 4, 1> {
    SimulatedPlant::new(
        Acrobot::new(AcrobotParams::paper_plant()).unwrap(),
        acrobot::x0(),
        0.01,
        noise,
        11,
    )
    .unwrap()
}

fn guess() -> S {
    S::from_signed(&acrobot::paper_initial_guess()).unwrap()
}

/// The plant's true minimum time: a model-based solve on its own model.
fn true_tf() -> f64 {
    let model = Acrobot::<f64>::new(AcrobotParams::paper_plant()).unwrap();
    let problem = Problem {
        model: &model,
        x0: acrobot::x0(),
        xf: acrobot::xf(),
    };
    let sol = solve::<_, 4, 1, 32>(&problem, &guess(), &Settings::default()).unwrap();
    assert_eq!(sol.status, Status::Converged);
    sol.tf
}

/// Runs trials until converged or `limit`; returns the trial count.
fn learn<L: Learner<4, 32>>(
    learner: &L,
    state: &mut LearnerState<32>,
    plant: &mut SimulatedPlant<Acrobot<f64>, 4, 1>,
    limit: usize,
) -> usize {
    let mut m = M::new();
    for trial in 0..limit {
        plant
            .run(trial, &learner.next_schedule(state), &mut m)
            .unwrap();
        if learner.record(state, &m).unwrap().converged {
            return trial + 1;
        }
    }
    limit
}

/// `‖x(tf) − xf‖₁` of a schedule on the noise-free plant.
fn plant_error(schedule: &S) -> f64 {
    let mut m = M::new();
    plant(0.0).run(0, schedule, &mut m).unwrap();
    (m.states().last().unwrap() - acrobot::xf::<f64>())
        .iter()
        .map(|v| v.abs())
        .sum()
}

#[test]
fn paper_learner_reproduces_table_1() {
    let model = nominal();
    let learner = PaperLearner::<_, 4, 1>::new(
        &model,
        acrobot::x0(),
        acrobot::xf(),
        LearnSettings::default(),
    )
    .unwrap();
    let mut state = learner.start(&guess()).unwrap();
    let trials = learn(&learner, &mut state, &mut plant(0.0), 3000);
    assert!(state.converged, "not converged in {trials} trials");
    let learned = learner.next_schedule(&state);
    assert_eq!(learned.len(), 8);
    assert!(plant_error(&learned) <= 1e-6);
    assert!(
        (learned.tf() - 7.5930).abs() / 7.5930 <= 2e-3,
        "learned tf {}",
        learned.tf()
    );
    let truth = true_tf();
    assert!((truth - 7.5512).abs() <= 1e-4, "true tf {truth}");
    // The paper's learned vector, to its printed precision and then some.
    for (a, b) in learned.signed(0).zip(acrobot::PAPER_LEARNED) {
        assert!((a - b).abs() < 2e-3, "{a} vs {b}");
    }
    // Table 1's last row: the model-based schedule applied to the plant.
    let problem = Problem {
        model: &model,
        x0: acrobot::x0(),
        xf: acrobot::xf(),
    };
    let model_based = solve::<_, 4, 1, 32>(&problem, &guess(), &Settings::default()).unwrap();
    let miss = plant_error(&model_based.schedule);
    assert!(
        miss > 1.0,
        "the model-based schedule should miss on the plant: {miss}"
    );
}

#[test]
fn exact_learner_reaches_the_plants_true_optimum_in_a_few_trials() {
    let model = nominal();
    let learner = ExactLearner::<_, 4, 1, 5>::new(
        &model,
        acrobot::x0(),
        acrobot::xf(),
        LearnSettings::default(),
    )
    .unwrap();
    let mut state = learner.start(&guess()).unwrap();
    let trials = learn(&learner, &mut state, &mut plant(0.0), 30);
    assert!(state.converged && trials <= 30, "{trials}");
    let learned = learner.next_schedule(&state);
    let truth = true_tf();
    assert!(
        (learned.tf() - truth).abs() / truth <= 5e-4,
        "{} vs {truth}",
        learned.tf()
    );
    assert!(plant_error(&learned) <= 1e-6);
    // The identified base parameters are the plant's.
    let plant_model = Acrobot::<f64>::new(AcrobotParams::paper_plant()).unwrap();
    use mintime_core::learn::Identifiable;
    for (a, b) in state.parameters.iter().zip(plant_model.parameters()) {
        assert!((a - b).abs() <= 1e-6 * b.abs().max(1.0), "{a} vs {b}");
    }
}

#[test]
fn learners_still_converge_with_measurement_noise() {
    let model = nominal();
    let truth = true_tf();
    for sigma in [1e-4, 1e-3] {
        let exact = ExactLearner::<_, 4, 1, 5>::new(
            &model,
            acrobot::x0(),
            acrobot::xf(),
            LearnSettings::default(),
        )
        .unwrap();
        let mut exact_state = exact.start(&guess()).unwrap();
        learn(&exact, &mut exact_state, &mut plant(sigma), 30);
        let s = exact.next_schedule(&exact_state);
        assert!(
            (s.tf() - truth).abs() / truth <= 5e-4,
            "σ {sigma}: tf {}",
            s.tf()
        );
        assert!(
            plant_error(&s) <= 20.0 * sigma,
            "σ {sigma}: {}",
            plant_error(&s)
        );

        let paper = PaperLearner::<_, 4, 1>::new(
            &model,
            acrobot::x0(),
            acrobot::xf(),
            LearnSettings::default(),
        )
        .unwrap();
        let mut paper_state = paper.start(&guess()).unwrap();
        learn(&paper, &mut paper_state, &mut plant(sigma), 1000);
        let s = paper.next_schedule(&paper_state);
        assert!((s.tf() - 7.5930).abs() / 7.5930 <= 2e-3);
        assert!(
            plant_error(&s) <= 20.0 * sigma,
            "σ {sigma}: {}",
            plant_error(&s)
        );
    }
}

/// With the Jacobian from perturbation trials, eq. (12) uses the plant's
/// own derivatives, so its fixed point is the plant's true optimum; each
/// update costs one trial per interval more.
#[test]
fn perturbation_trials_move_the_paper_learner_to_the_true_optimum() {
    let model = nominal();
    let start = guess();
    let settings = LearnSettings {
        gains: (0.2, 0.05),
        jacobian: JacobianSource::Perturbation { step: 1e-6 },
        ..LearnSettings::default()
    };
    let learner =
        PaperLearner::<_, 4, 1>::new(&model, acrobot::x0(), acrobot::xf(), settings).unwrap();
    let mut state = learner.start(&start).unwrap();
    let trials = learn(&learner, &mut state, &mut plant(0.0), 4000);
    let learned = learner.next_schedule(&state);
    let truth = true_tf();
    assert!(
        (learned.tf() - truth).abs() / truth <= 5e-4,
        "{} vs {truth} after {trials} trials",
        learned.tf()
    );
    assert!(plant_error(&learned) <= 1e-6);
}

#[test]
fn a_bad_measurement_is_refused_and_changes_nothing() {
    let model = nominal();
    let learner = PaperLearner::<_, 4, 1>::new(
        &model,
        acrobot::x0(),
        acrobot::xf(),
        LearnSettings::default(),
    )
    .unwrap();
    let mut state = learner.start(&guess()).unwrap();
    let mut m = M::new();
    plant(0.0)
        .run(0, &learner.next_schedule(&state), &mut m)
        .unwrap();
    let before = state.clone();
    // A non-finite sample.
    let mut bad = M::new();
    for (i, (t, x)) in m.times().iter().zip(m.states()).enumerate() {
        let x = if i == 100 {
            Vector4::new(f64::NAN, 0.0, 0.0, 0.0)
        } else {
            *x
        };
        bad.push(*t, &x).unwrap();
    }
    assert!(matches!(
        learner.record(&mut state, &bad),
        Err(Error::BadMeasurement { .. })
    ));
    // A trial that stopped early.
    let mut short = M::new();
    for (t, x) in m.times().iter().zip(m.states()).take(50) {
        short.push(*t, x).unwrap();
    }
    let err = learner.record(&mut state, &short).unwrap_err();
    assert!(err.to_string().contains("final time"), "{err}");
    assert_eq!(state, before);
    // Issue 27, item 8: a dead sensor (every sample zero, or frozen at
    // x0), and a plant that started elsewhere (a sensor offset of 1e-3).
    let rebuilt = |state_at: &dyn Fn(usize, &Vector4<f64>) -> Vector4<f64>| {
        let mut out = M::new();
        for (i, (t, x)) in m.times().iter().zip(m.states()).enumerate() {
            out.push(*t, &state_at(i, x)).unwrap();
        }
        out
    };
    let x0 = acrobot::x0();
    for (what, bad, expected) in [
        (
            "all zero",
            rebuilt(&|_, _| Vector4::zeros()),
            "dead or frozen sensor",
        ),
        ("frozen at x0", rebuilt(&|_, _| x0), "dead or frozen sensor"),
        (
            "offset",
            rebuilt(&|_, x| x + Vector4::new(1e-3, 0.0, 0.0, 0.0)),
            "not the trial's initial state",
        ),
    ] {
        let err = learner.record(&mut state, &bad).unwrap_err();
        assert!(err.to_string().contains(expected), "{what}: {err}");
        let exact = ExactLearner::<_, 4, 1, 5>::new(
            &model,
            acrobot::x0(),
            acrobot::xf(),
            LearnSettings::default(),
        )
        .unwrap();
        let mut exact_state = exact.start(&guess()).unwrap();
        let err = exact.record(&mut exact_state, &bad).unwrap_err();
        assert!(err.to_string().contains(expected), "exact, {what}: {err}");
        assert_eq!(state, before);
    }
    // Under noise the first sample may be off by the noise, not by more.
    let mut noisy = M::new();
    plant(1e-3)
        .run(0, &learner.next_schedule(&state), &mut noisy)
        .unwrap();
    assert!(learner.record(&mut state.clone(), &noisy).is_ok());
    let shifted = {
        let mut out = M::new();
        for (t, x) in noisy.times().iter().zip(noisy.states()) {
            out.push(*t, &(x + Vector4::new(0.0, 2e-2, 0.0, 0.0)))
                .unwrap();
        }
        out
    };
    let err = learner.record(&mut state, &shifted).unwrap_err();
    assert!(err.to_string().contains("initial state"), "{err}");
    assert_eq!(state, before);
    // The good one is taken.
    assert!(learner.record(&mut state, &m).unwrap().updated);
    assert_eq!(state.trial, 1);
}
