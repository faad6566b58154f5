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

/// Twenty combinations of parameter mismatch, viscous and Coulomb friction
/// and actuator lag, drawn once with Python's `random.Random(23)`
/// (acrobot: m1, m2 ∈ [0.8, 1.5], bv ∈ [0, 0.02], bc ∈ [0, 0.01]; cart-pole:
/// mp ∈ [0.4, 0.7], mc ∈ [0.8, 1.3], bv ∈ [0, 0.1], bc ∈ [0, 0.05]; lag ∈
/// [0, 0.02] s) and listed here.
const COMBINATIONS: [(&str, [&str; 4], &str); 20] = [
    (
        "acrobot",
        ["m1=1.447", "m2=1.464", "bv=0.0178", "bc=0.0008"],
        "0.0118",
    ),
    (
        "cart-pole",
        ["mp=0.527", "mc=1.065", "bv=0.013", "bc=0.0096"],
        "0.0089",
    ),
    (
        "acrobot",
        ["m1=0.955", "m2=1.119", "bv=0.0005", "bc=0.0009"],
        "0.0142",
    ),
    (
        "cart-pole",
        ["mp=0.526", "mc=1.056", "bv=0.0734", "bc=0.0179"],
        "0.0012",
    ),
    (
        "acrobot",
        ["m1=1.348", "m2=1.212", "bv=0.0132", "bc=0.0062"],
        "0.0194",
    ),
    (
        "cart-pole",
        ["mp=0.509", "mc=1.18", "bv=0.0369", "bc=0.0286"],
        "0.0132",
    ),
    (
        "acrobot",
        ["m1=1.02", "m2=0.86", "bv=0.0095", "bc=0.0072"],
        "0.0118",
    ),
    (
        "cart-pole",
        ["mp=0.534", "mc=1.121", "bv=0.0182", "bc=0.0089"],
        "0.0065",
    ),
    (
        "acrobot",
        ["m1=1.371", "m2=0.937", "bv=0.0023", "bc=0.001"],
        "0.0008",
    ),
    (
        "cart-pole",
        ["mp=0.483", "mc=1.086", "bv=0.0821", "bc=0.0165"],
        "0.0074",
    ),
    (
        "acrobot",
        ["m1=1.002", "m2=1.013", "bv=0.0156", "bc=0.0055"],
        "0.0052",
    ),
    (
        "cart-pole",
        ["mp=0.432", "mc=1.192", "bv=0.0707", "bc=0.0414"],
        "0.0048",
    ),
    (
        "acrobot",
        ["m1=1.182", "m2=1.443", "bv=0.0119", "bc=0.0095"],
        "0.0033",
    ),
    (
        "cart-pole",
        ["mp=0.693", "mc=0.828", "bv=0.0416", "bc=0.0012"],
        "0.0162",
    ),
    (
        "acrobot",
        ["m1=1.281", "m2=1.482", "bv=0.0161", "bc=0.0095"],
        "0.0108",
    ),
    (
        "cart-pole",
        ["mp=0.696", "mc=1.175", "bv=0.0346", "bc=0.0487"],
        "0.0075",
    ),
    (
        "acrobot",
        ["m1=0.935", "m2=0.853", "bv=0.0093", "bc=0.002"],
        "0.0187",
    ),
    (
        "cart-pole",
        ["mp=0.685", "mc=0.908", "bv=0.0104", "bc=0.0264"],
        "0.0034",
    ),
    (
        "acrobot",
        ["m1=1.181", "m2=1.369", "bv=0.0051", "bc=0.0042"],
        "0.018",
    ),
    (
        "cart-pole",
        ["mp=0.533", "mc=0.971", "bv=0.0892", "bc=0.0407"],
        "0.0179",
    ),
];

/// The combinations the exact learner does not land on in 30 trials today:
/// number 4 settles near 1e-3 and then drifts (its identification
/// alternates between two fits). A regression test of what holds now, so
/// that a change in either direction is seen.
const NOT_LANDED: [usize; 1] = [4];

/// Every combination is reported as a mismatch and stays within the
/// run-away bound; all but [`NOT_LANDED`] land within 30 trials to 1e-9,
/// and those end NOT converged, never falsely converged.
#[test]
fn twenty_combinations_of_effects_and_mismatches() {
    for (i, (model, params, lag)) in COMBINATIONS.iter().enumerate() {
        let path = plant(&format!("{model}-friction.toml"));
        let mut args = vec!["--model", model, "--trials", "30", "--plant-file", &path];
        for p in params {
            args.extend(["--plant-param", p]);
        }
        args.extend(["--plant-lag", lag]);
        let r = learn(&args);
        let case = format!("{i}: {model} {params:?} lag {lag}");
        within_the_run_away_bound(&r, &case);
        assert_eq!(r["model_fit"], "structural-mismatch", "{case}");
        let error = r["terminal_error"].as_f64().unwrap();
        if NOT_LANDED.contains(&i) {
            assert_eq!(r["converged"], false, "{case}");
            assert!(error > 1e-9, "{case}");
        } else {
            assert_eq!(r["converged"], true, "{case}: {error:e}");
            assert!(error <= 1e-9, "{case}");
            assert!(r["trials"].as_u64().unwrap() <= 30, "{case}");
        }
    }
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
