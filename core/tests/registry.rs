//! Every registered model, through the dimension-erased interface only:
//! its table is consistent, its default guess reaches a verified optimum,
//! and on its default experiment (the model nominal, the plant with the
//! documented mismatch) the exact learner reaches the plant's own optimum
//! (the verified solve on the plant's values, an independent reference)
//! within 0.05 % in at most 10 trials, while the paper learner reaches the
//! target or reports that its schedule collapsed.

use mintime_core::family::Role;
use mintime_core::learn::{Identifiable, LearnSettings, Optimality};
use mintime_core::limits::{CAPACITY, SAMPLES};
use mintime_core::registry::{AnyModel, LearnerKind, Sampling, Visitor, MODELS};
use mintime_core::schedule::Schedule;
use mintime_core::solver::{Settings, Status};

struct Run {
    /// The error that ended the run early (a trial the plant cannot run, a
    /// record refused), if any.
    failure: Option<String>,
    noise_passed: bool,
    /// The χ² of the last trial's noise test.
    chi2: Option<f64>,
    /// The schedule that ran last (the converged one, once converged).
    schedule: Schedule<CAPACITY>,
    trials: usize,
    converged: bool,
    tf: f64,
    terminal_error: f64,
    optimality: Optimality,
}

/// Learns on the simulated plant (period 0.01 s, no noise).
fn learn(model: &dyn AnyModel, learner: LearnerKind, limit: usize) -> Run {
    learn_with_noise(model, learner, limit, 0.0)
}

/// Learns on the simulated plant (period 0.01 s, noise `sigma`).
fn learn_with_noise(model: &dyn AnyModel, learner: LearnerKind, limit: usize, sigma: f64) -> Run {
    let values = model.values_with(&[]).unwrap();
    let plant = model.plant_values().unwrap();
    let (x0, xf) = model.task(&values).unwrap();
    let settings = LearnSettings::default();
    let guess = model.guess(&values).unwrap();
    let boundary = (x0.as_slice(), xf.as_slice());
    let mut state = model
        .learn_start(learner, &values, boundary, &guess, &settings)
        .unwrap();
    let mut times = vec![0.0; SAMPLES];
    let mut states = vec![0.0; SAMPLES * x0.len()];
    let mut last = None;
    let mut ran = guess.clone();
    let mut failure = None;
    for trial in 0..limit {
        let schedule = model
            .learn_next(learner, &values, boundary, &settings, &state)
            .unwrap();
        let recorded = model
            .simulate(
                &plant,
                &x0,
                &schedule,
                Sampling::new(0.01, sigma, 1),
                trial,
                &mut times,
                &mut states,
            )
            .and_then(|n| {
                model.learn_record(
                    learner,
                    &values,
                    boundary,
                    &settings,
                    &mut state,
                    &times[..n],
                    &states[..n * x0.len()],
                )
            });
        let outcome = match recorded {
            Ok(outcome) => outcome,
            Err(e) => {
                failure = Some(e.to_string());
                break;
            }
        };
        last = Some(outcome);
        ran = schedule;
        if outcome.converged {
            break;
        }
    }
    let last = last.unwrap_or_else(|| panic!("{}: no trial recorded: {failure:?}", model.name()));
    Run {
        failure,
        noise_passed: last.noise_test.is_some_and(|t| t.passed),
        chi2: last.noise_test.map(|t| t.chi2),
        schedule: ran,
        trials: state.trial,
        converged: state.converged,
        tf: state.schedule.normalized().tf(),
        terminal_error: last.terminal_error,
        optimality: last.optimality,
    }
}

/// The plant's own optimum from the model's default guess.
fn true_tf(model: &dyn AnyModel) -> f64 {
    let plant = model.plant_values().unwrap();
    let (x0, xf) = model.task(&plant).unwrap();
    let solved = model
        .solve_verified(
            &plant,
            &x0,
            &xf,
            &model.guess(&plant).unwrap(),
            &Settings::default(),
        )
        .unwrap();
    assert!(
        solved.verified,
        "{}: the plant's optimum is not verified",
        model.name()
    );
    solved.schedule.tf()
}

#[test]
fn every_table_is_consistent_and_every_guess_reaches_a_verified_optimum() {
    for model in MODELS {
        let table = model.parameters();
        assert_eq!(
            model.states().len(),
            model
                .task(&model.values_with(&[]).unwrap())
                .unwrap()
                .0
                .len()
        );
        for (i, p) in table.iter().enumerate() {
            assert!(
                !p.unit.is_empty() && !p.description.is_empty(),
                "{}",
                p.name
            );
            assert!(p.lower <= p.nominal && p.nominal <= p.upper, "{}", p.name);
            assert!(
                table[..i].iter().all(|q| q.name != p.name),
                "{} twice",
                p.name
            );
        }
        for (name, _) in model.plant_mismatch() {
            let p = table.iter().find(|p| p.name == *name).unwrap();
            assert_eq!(
                p.role,
                Role::Physical,
                "{}: mismatch in {name}",
                model.name()
            );
        }
        assert!(!model.plant_mismatch().is_empty(), "{}", model.name());
        let values = model.values_with(&[]).unwrap();
        let (x0, xf) = model.task(&values).unwrap();
        let guess: Schedule<CAPACITY> = model.guess(&values).unwrap();
        let solved = model
            .solve_verified(&values, &x0, &xf, &guess, &Settings::default())
            .unwrap();
        assert_eq!(solved.status, Status::Converged, "{}", model.name());
        assert!(solved.verified, "{}", model.name());
        assert!(solved.terminal_error <= 1e-9, "{}", model.name());
        // Bad values are refused by name.
        let first = table[0].name;
        assert!(model.values_with(&[(first, f64::NAN)]).is_err());
        assert!(model.values_with(&[("no-such-parameter", 1.0)]).is_err());
    }
}

#[test]
fn the_exact_learner_reaches_every_plants_own_optimum_in_ten_trials() {
    for model in MODELS {
        let truth = true_tf(*model);
        let run = learn(*model, LearnerKind::Exact, 10);
        let error = 100.0 * (run.tf - truth) / truth;
        eprintln!(
            "{}: {} trials, tf {} (true {truth}), {error:+.2e} %, terminal {:.1e}, {:?}",
            model.name(),
            run.trials,
            run.tf,
            run.terminal_error,
            run.optimality
        );
        assert!(
            run.converged,
            "{}: not converged in 10 trials",
            model.name()
        );
        assert!(error.abs() <= 0.05, "{}: {error} %", model.name());
        assert!(
            run.terminal_error <= 1e-9,
            "{}: {}",
            model.name(),
            run.terminal_error
        );
        assert_eq!(run.optimality, Optimality::Stationary, "{}", model.name());
    }
}

#[test]
fn the_paper_learner_reaches_every_target() {
    for model in MODELS {
        let run = learn(*model, LearnerKind::Paper, 3000);
        eprintln!(
            "{}: {} trials, converged {}, tf {}, terminal {:.1e}, {:?}",
            model.name(),
            run.trials,
            run.converged,
            run.tf,
            run.terminal_error,
            run.optimality
        );
        assert!(
            run.converged && run.terminal_error <= 1e-9,
            "{}",
            model.name()
        );
        assert_ne!(run.optimality, Optimality::Unknown, "{}", model.name());
    }
}

/// From σ = 1e-5 to 1e-3, on every model: the pendubot's fast swing at
/// 100 Hz among them, whose own `h⁶ x⁽⁶⁾` in a few windows hid a noise of
/// 1e-4 from a mean of the sixth differences (the estimator takes medians).
#[test]
fn with_measurement_noise_the_exact_learner_stops_on_the_noise_test() {
    for (model, sigma) in MODELS
        .iter()
        .flat_map(|m| [1e-5, 1e-4, 1e-3].map(|s| (m, s)))
    {
        let truth = true_tf(*model);
        let run = learn_with_noise(*model, LearnerKind::Exact, 30, sigma);
        let error = 100.0 * (run.tf - truth) / truth;
        eprintln!(
            "{} σ {sigma}: {} trials, {error:+.2e} %, terminal {:.1e}",
            model.name(),
            run.trials,
            run.terminal_error
        );
        assert!(
            run.converged && run.noise_passed,
            "{}: {} trials",
            model.name(),
            run.trials
        );
        assert!(run.trials < 30, "{}", model.name());
        assert!(error.abs() <= 0.05, "{}: {error} %", model.name());
    }
}

/// Every model's closed-form `∂f/∂θ` (where it offers one) against central
/// differences of its dynamics through `with_parameters`, and its `∂f/∂x`
/// against differences of the dynamics, at pseudo-random states and
/// inputs within the bounds.
struct Sensitivities;

impl Visitor for Sensitivities {
    type Out = ();
    fn visit<M, const N: usize, const R: usize, const P: usize>(
        self,
        model: M,
        _values: &[f64],
        entry: &dyn AnyModel,
    ) where
        M: Identifiable<N, R, P> + Clone + 'static,
    {
        use nalgebra::SVector;
        let mut rng = mintime_core::learn::plant::SplitMix64::new(5);
        let (lo, hi) = model.input_bounds();
        let theta = model.parameters();
        for _ in 0..50 {
            let x = SVector::<f64, N>::from_fn(|_, _| 4.0 * rng.next_unit() - 2.0);
            let u = SVector::<f64, R>::from_fn(|j, _| lo[j] + (hi[j] - lo[j]) * rng.next_unit());
            let f = model.dynamics(&x, &u).unwrap();
            let jx = model.jacobian(&x, &u).unwrap();
            for c in 0..N {
                let h = 1e-6 * (1.0 + x[c].abs());
                let (mut xp, mut xm) = (x, x);
                xp[c] += h;
                xm[c] -= h;
                let d = (model.dynamics(&xp, &u).unwrap() - model.dynamics(&xm, &u).unwrap())
                    / (2.0 * h);
                assert!(
                    (d - jx.column(c)).amax() <= 1e-6 * (1.0 + jx.amax()),
                    "{} ∂f/∂x",
                    entry.name()
                );
            }
            let Some(analytic) = model.parameter_sensitivity(&x, &u) else {
                continue;
            };
            let (fs, jxs, jp) = analytic.unwrap();
            assert_eq!(
                (fs, jxs),
                (f, jx),
                "{}: f and ∂f/∂x as dynamics_and_jacobian",
                entry.name()
            );
            for p in 0..P {
                let h = 1e-6 * theta[p].abs().max(1e-3);
                let (mut tp, mut tm) = (theta, theta);
                tp[p] += h;
                tm[p] -= h;
                let fp = model
                    .with_parameters(&tp)
                    .unwrap()
                    .dynamics(&x, &u)
                    .unwrap();
                let fm = model
                    .with_parameters(&tm)
                    .unwrap()
                    .dynamics(&x, &u)
                    .unwrap();
                let d = (fp - fm) / (2.0 * h);
                assert!(
                    (d - jp.column(p)).amax() <= 1e-6 * (1.0 + jp.amax()),
                    "{} ∂f/∂θ{p}: {d} vs {}",
                    entry.name(),
                    jp.column(p)
                );
            }
        }
    }
}

#[test]
fn every_models_jacobians_match_finite_differences() {
    for model in MODELS {
        let values = model.values_with(&[]).unwrap();
        mintime_core::registry::visit(*model, &values, Sensitivities).unwrap();
    }
}

/// `‖x(tf) − xf‖∞` of `schedule` re-run on the noise-free plant.
fn noise_free_error(model: &dyn AnyModel, schedule: &Schedule<CAPACITY>) -> f64 {
    let plant = model.plant_values().unwrap();
    let values = model.values_with(&[]).unwrap();
    let (x0, xf) = model.task(&values).unwrap();
    let mut times = vec![0.0; SAMPLES];
    let mut states = vec![0.0; SAMPLES * x0.len()];
    let n = model
        .simulate(
            &plant,
            &x0,
            schedule,
            Sampling::new(0.01, 0.0, 1),
            0,
            &mut times,
            &mut states,
        )
        .unwrap();
    let terminal = &states[(n - 1) * x0.len()..n * x0.len()];
    terminal
        .iter()
        .zip(&xf)
        .map(|(x, f)| (x - f).abs())
        .fold(0.0, f64::max)
}

/// Issue 27, item 1: under heavy noise "converged" means on target. On
/// every model at σ = 0.1, 0.05 and 0.01 (of every sampled state), the
/// exact learner either converges, and then its schedule re-run without
/// noise lands within 3σ of the target (∞-norm) at a final time within
/// 10 % of the plant's own optimum, or it says it did not (not converged
/// within the trials, or the run's error). At σ = 0.01 every model
/// converges within 0.5 % of its optimum. Before: the acrobot at σ = 0.1
/// "converged" 44.6 % fast and 5.2 off target, the pendubot at 0.01
/// 73.6 % slow (a slower extremal the first noisy trials led to).
#[test]
fn under_heavy_noise_the_exact_learner_converges_only_on_target() {
    let limit = 120;
    eprintln!(
        "model                     σ      status          trials  tf error %   noise-free ‖e‖∞   χ²"
    );
    let mut wrong = Vec::new();
    for (model, sigma) in MODELS
        .iter()
        .flat_map(|m| [0.1, 0.05, 0.01].map(|s| (m, s)))
    {
        let truth = true_tf(*model);
        let run = learn_with_noise(*model, LearnerKind::Exact, limit, sigma);
        let error = 100.0 * (run.tf - truth) / truth;
        let missed = noise_free_error(*model, &run.schedule);
        eprintln!(
            "{:<24} {sigma:<6} {:<15} {:>6}  {error:>+10.3}   {missed:>15.3e}   {}",
            model.name(),
            match (&run.failure, run.converged) {
                (Some(e), _) => format!("failed: {e}"),
                (None, true) => "converged".into(),
                (None, false) => "not converged".into(),
            },
            run.trials,
            run.chi2.map_or("-".into(), |c| format!("{c:.1}")),
        );
        let on_target = missed <= 3.0 * sigma && error.abs() <= 10.0;
        if run.converged && !on_target {
            wrong.push(format!(
                "{} σ {sigma}: converged {missed:.2e} off target, tf {error:+.2} %",
                model.name()
            ));
        }
        if sigma == 0.01 && !(run.converged && error.abs() <= 0.5) {
            wrong.push(format!(
                "{} σ {sigma}: not converged within {limit} trials, or tf {error:+.2} %",
                model.name()
            ));
        }
    }
    assert!(wrong.is_empty(), "{wrong:#?}");
}

/// The CPU time of the calling thread, where the system tells it.
fn thread_cpu_time() -> Option<std::time::Duration> {
    let stat = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: u64 = stat.split_whitespace().next()?.parse().ok()?;
    Some(std::time::Duration::from_nanos(ns))
}

/// Issue 27, item 3: time bounded by the problem. Every built-in's
/// verified solve, with each physical parameter at either end of what its
/// table accepts (1e-9 for an open bound at 0), ends, converged or not or
/// refused, within its step budget (`Settings::max_solve_steps`) and so in
/// bounded time: `solve --model cart-pole --param l=1e-9` took 87 s before
/// the budget, and now fails with `WorkLimit`. The CPU time of each solve
/// is printed; the test holds it to 10 s, far above the ≈ 2 s the budget
/// gives on a loaded 2-core machine, as a guard against a pass that is
/// itself unbounded.
#[test]
fn every_solve_at_the_tables_bounds_ends_within_its_step_budget() {
    let settings = Settings::default();
    let mut slowest = (std::time::Duration::ZERO, String::new());
    let mut over = Vec::new();
    for model in MODELS {
        for p in model
            .parameters()
            .iter()
            .filter(|p| p.role == Role::Physical)
        {
            let low = if p.lower_open {
                p.lower.max(0.0) + 1e-9
            } else {
                p.lower
            };
            for value in [low, p.upper] {
                let case = format!("{} {}={value:e}", model.name(), p.name);
                let Ok(values) = model.values_with(&[(p.name, value)]) else {
                    continue; // the model's own checks refuse the combination
                };
                let (Ok((x0, xf)), Ok(guess)) = (model.task(&values), model.guess(&values)) else {
                    continue;
                };
                let start = (std::time::Instant::now(), thread_cpu_time());
                let solved = model.solve_verified(&values, &x0, &xf, &guess, &settings);
                let took = match (start.1, thread_cpu_time()) {
                    (Some(a), Some(b)) => b.saturating_sub(a),
                    _ => start.0.elapsed(),
                };
                if took > slowest.0 {
                    slowest = (took, case.clone());
                }
                if took > std::time::Duration::from_secs(10) {
                    over.push(format!("{case}: {took:?}"));
                }
                if let Ok(s) = &solved {
                    assert!(s.integrator_steps <= settings.max_solve_steps, "{case}");
                }
                if took > std::time::Duration::from_millis(300) {
                    eprintln!(
                        "{case}: {took:?}, {}",
                        match &solved {
                            Ok(s) => format!("{:?} after {} steps", s.status, s.integrator_steps),
                            Err(e) => e.to_string(),
                        }
                    );
                }
            }
        }
    }
    eprintln!("slowest: {} in {:?}", slowest.1, slowest.0);
    assert!(over.is_empty(), "{over:#?}");
    let cart_pole = MODELS.iter().find(|m| m.name() == "cart-pole").unwrap();
    let values = cart_pole.values_with(&[("l", 1e-9)]).unwrap();
    let (x0, xf) = cart_pole.task(&values).unwrap();
    let guess = cart_pole.guess(&values).unwrap();
    let refused = cart_pole.solve_verified(&values, &x0, &xf, &guess, &settings);
    assert!(
        matches!(refused, Err(mintime_core::Error::WorkLimit { steps }) if steps == settings.max_solve_steps),
        "{refused:?}"
    );
}
