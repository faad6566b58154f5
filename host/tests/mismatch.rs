//! Learning on plants with dynamics the model lacks (issue 23): the exact
//! learner lands within the fixed tolerance, near the plant's own optimum,
//! and says that the model does not fit; on plants that differ only in
//! parameters it says that the model fits.

use std::process::Command;

use serde_json::Value;

fn learn(args: &[&str]) -> Value {
    let out = Command::new(env!("CARGO_BIN_EXE_mintime"))
        .args(["learn", "--learner", "exact", "--json"])
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn plant(file: &str) -> String {
    format!("{}/../models/plants/{file}", env!("CARGO_MANIFEST_DIR"))
}

/// Friction the model cannot represent, at strengths where the plant's
/// optimum has the model's number of switches: converged within 30 trials
/// to ‖e‖∞ ≤ 1e-9 (re-measured: the final schedule run on the plant),
/// within 0.5 % of the plant's own optimum, reported as a mismatch and
/// never as a certified optimum.
#[test]
fn the_exact_learner_lands_on_plants_with_friction_and_reports_the_mismatch() {
    let cases: [(&str, &str, &[&str]); 7] = [
        ("acrobot", "acrobot-friction.toml", &["bv=0.01"]),
        ("acrobot", "acrobot-friction.toml", &["bv=0.02"]),
        ("acrobot", "acrobot-friction.toml", &["bv=0.04"]),
        // The plant's optimum has 9 intervals here, the model's 8.
        ("acrobot", "acrobot-friction.toml", &["bv=0.05"]),
        ("acrobot", "acrobot-friction.toml", &["bv=0", "bc=0.01"]),
        ("cart-pole", "cart-pole-friction.toml", &["bv=0.05"]),
        ("cart-pole", "cart-pole-friction.toml", &["bv=0.1"]),
    ];
    for (model, file, effect) in cases {
        // The model's documented parameter mismatch as well.
        let mut args = vec!["--model", model, "--trials", "30"];
        let path = plant(file);
        args.extend(["--plant-file", &path]);
        let mismatch: &[&str] = if model == "acrobot" {
            &["m1=1.4", "m2=1.4"]
        } else {
            &["mp=0.65"]
        };
        for p in mismatch.iter().chain(effect) {
            args.extend(["--plant-param", p]);
        }
        let r = learn(&args);
        let case = format!("{model} {effect:?}");
        within_the_run_away_bound(&r, &case);
        assert_eq!(r["converged"], true, "{case}: {r}");
        assert!(r["trials"].as_u64().unwrap() <= 30, "{case}");
        assert!(r["terminal_error"].as_f64().unwrap() <= 1e-9, "{case}");
        assert_eq!(r["model_fit"], "structural-mismatch", "{case}");
        assert!(r["fit_test"]["ratio"].as_f64().unwrap() > 100.0, "{case}");
        assert_ne!(r["optimality"], "stationary", "{case}");
        assert_eq!(r["held_updates"], 0, "{case}");
        // The plant's optimum, where its own solve succeeds (the smoothed
        // Coulomb friction is too stiff for it at the default tolerances).
        if let Some(gap) = r["percent_error"].as_f64() {
            assert!(gap.abs() <= 0.5, "{case}: {gap} %");
        }
    }
}

/// No update made `tf` more than twice the model's optimum or the first
/// trial's, whichever is longer, nor less than half the model's optimum.
fn within_the_run_away_bound(r: &Value, case: &str) {
    let history = r["history"].as_array().unwrap();
    let first = history[0]["tf"].as_f64().unwrap();
    let reference = r["model_tf"].as_f64().unwrap().max(first);
    for t in history {
        let tf = t["tf"].as_f64().unwrap();
        assert!(
            tf <= 2.0 * reference && tf >= 0.5 * r["model_tf"].as_f64().unwrap(),
            "{case}: tf {tf}, reference {reference}"
        );
    }
}

/// A first-order lag of the actuators (the plant sees the schedule's input
/// filtered), which no model has: landed as friction is, with no reference
/// optimum (no model can solve the lagged plant's).
#[test]
fn the_exact_learner_lands_on_plants_whose_actuators_lag() {
    for (model, lag) in [
        ("acrobot", "0.01"),
        ("acrobot", "0.02"),
        ("cart-pole", "0.01"),
        ("cart-pole", "0.05"),
    ] {
        let r = learn(&["--model", model, "--plant-lag", lag, "--trials", "30"]);
        let case = format!("{model} lag {lag}");
        within_the_run_away_bound(&r, &case);
        assert_eq!(r["converged"], true, "{case}: {r}");
        assert!(r["terminal_error"].as_f64().unwrap() <= 1e-9, "{case}");
        assert_eq!(r["model_fit"], "structural-mismatch", "{case}");
        assert!(r["true_tf"].is_null(), "{case}");
        let warned = r["warnings"].as_array().unwrap();
        assert!(
            warned
                .iter()
                .any(|w| w.as_str().unwrap().contains("actuator lag")),
            "{case}: {warned:?}"
        );
    }
}

/// A lag the task does not survive (0.2 s on the acrobot's 0.6 s swings):
/// the updates that would run away are held, the run ends NOT converged
/// with its result reported, and no trial leaves the run-away bound.
#[test]
fn a_run_away_is_held_and_reported() {
    let r = learn(&["--plant-lag", "0.2", "--trials", "30"]);
    within_the_run_away_bound(&r, "acrobot lag 0.2");
    assert_eq!(r["converged"], false);
    assert!(r["held_updates"].as_u64().unwrap() > 0, "{r}");
    assert_eq!(r["trials"], 30);
}

/// Every built-in model's default experiment differs from its model in
/// parameter values only: the structure test says the model fits.
#[test]
fn plants_that_differ_only_in_parameters_fit_their_model() {
    let out = Command::new(env!("CARGO_BIN_EXE_mintime"))
        .args(["models", "--json"])
        .output()
        .unwrap();
    let models: Value = serde_json::from_slice(&out.stdout).unwrap();
    let names: Vec<String> = models["models"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["model"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(names.len(), 8, "{names:?}");
    for name in &names {
        let r = learn(&["--model", name]);
        assert_eq!(r["converged"], true, "{name}");
        assert_eq!(r["model_fit"], "consistent", "{name}: {}", r["fit_test"]);
        // With a margin: the pendubot's fast swing leaves the largest
        // integration error in its residuals, 0.19 of the floor's.
        assert!(r["fit_test"]["ratio"].as_f64().unwrap() < 1.0, "{name}");
    }
}
