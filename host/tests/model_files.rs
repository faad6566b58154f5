//! `--model-file` and `--plant-file` as a user runs them: the shipped files
//! give the built-ins' answers through every subcommand, bad files are one
//! `file:line:column` error line with exit code 2, and a state file refuses
//! to resume with a changed model file.

use std::process::{Command, Output};

use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_mintime");

fn run(args: &[&str]) -> Output {
    Command::new(BIN)
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn json(args: &[&str]) -> Value {
    let out = run(args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON object on stdout")
}

const BUILTINS: [&str; 8] = [
    "acrobot",
    "double-integrator",
    "harmonic-oscillator",
    "planar-double-integrator",
    "cart-pole",
    "gantry-crane",
    "pendubot",
    "two-link-arm",
];

#[test]
fn models_lists_a_file_as_it_lists_a_builtin() {
    let file = json(&["models", "--file", "models/cart-pole.toml", "--json"]);
    let builtin = json(&["models", "--json"]);
    let file = &file["models"][0];
    let builtin = builtin["models"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["model"] == "cart-pole")
        .unwrap();
    assert_eq!(file["model"], "cart-pole");
    assert_eq!(file["params"], builtin["params"]);
    assert_eq!(file["plant_mismatch"], builtin["plant_mismatch"]);
    assert_eq!(file["inputs"], builtin["inputs"]);
}

#[test]
fn every_builtin_file_solves_from_the_cli_as_the_builtin() {
    for name in BUILTINS {
        let path = format!("models/{name}.toml");
        let file = json(&["solve", "--model-file", &path, "--json"]);
        let builtin = json(&["solve", "--model", name, "--json"]);
        let (a, b) = (
            file["tf"].as_f64().unwrap(),
            builtin["tf"].as_f64().unwrap(),
        );
        assert!((a - b).abs() <= 1e-9, "{name}: tf {a} vs {b}");
        assert_eq!(file["pmp"]["verified"], true, "{name}");
        assert_eq!(file["model"], name);
    }
}

#[test]
fn learn_with_a_model_file_reaches_the_plants_optimum() {
    let r = json(&[
        "learn",
        "--model-file",
        "models/acrobot.toml",
        "--learner",
        "exact",
        "--json",
    ]);
    assert_eq!(r["converged"], true, "{r}");
    assert_eq!(r["trials"], 3);
    assert!((r["learned_tf"].as_f64().unwrap() - 7.551234).abs() < 1e-6);
    assert_eq!(r["identified"].as_array().unwrap().len(), 5);
}

/// The Furuta pendulum, a model that exists only as a file, learned as a
/// user first types it (the default learner, the file's own experiment).
#[test]
fn learn_on_the_furuta_file_as_typed_lands_on_target() {
    let out = run(&["learn", "--model-file", "models/furuta.toml"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("paper learner: converged after"),
        "{stdout}"
    );
    let figure = |label: &str| -> f64 {
        let line = stdout.lines().find(|l| l.starts_with(label)).expect(label);
        line.split_whitespace().last().unwrap().parse().unwrap()
    };
    assert!((figure("true minimum time of the plant (s)") - 2.679094).abs() < 1e-6);
    assert!(figure("learned schedule on the plant, terminal error (1-norm)") < 1e-6);
    // The paper learner's time is feasible, not optimal: within 1 %.
    assert!(figure("error of the learned time (%)").abs() < 1.0);
}

#[test]
fn a_plant_file_gives_the_plant_its_own_structure() {
    // The acrobot plant with viscous friction at both joints: a structure
    // the model lacks. The true optimum is the plant file's.
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../models/acrobot.toml"
    ))
    .unwrap()
    .replace("name = \"acrobot\"", "name = \"acrobot-friction\"")
    .replace(
        "+ kg1*sin(theta1) + phi2\"",
        "+ kg1*sin(theta1) + phi2 + bf*dtheta1\"",
    )
    .replace(
        "\"k*s2*dtheta1^2 + phi2\"",
        "\"k*s2*dtheta1^2 + phi2 + bf*dtheta2\"",
    )
    .replace(
        "[identify]",
        "[[parameter]]\nname = \"bf\"\nunit = \"N m s\"\nnominal = 0.01\n\n[identify]\nbf = \"bf\"",
    );
    assert!(text.contains("bf*dtheta2"));
    let dir = std::env::temp_dir().join(format!("mintime-plant-file-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let plant = dir.join("acrobot-friction.toml");
    std::fs::write(&plant, &text).unwrap();
    let plant = plant.to_str().unwrap();
    let args = [
        "learn",
        "--model-file",
        "models/acrobot.toml",
        "--plant-file",
        plant,
        "--plant-param",
        "m1=1.4",
        "--plant-param",
        "m2=1.4",
        "--learner",
        "exact",
        "--trials",
        "3",
        "--json",
    ];
    let r = json(&args);
    let true_tf = r["true_tf"].as_f64().unwrap();
    // Friction slows the swing: the plant's own optimum is longer than
    // the frictionless heavy acrobot's 7.551234 s.
    assert!(true_tf > 7.56 && true_tf < 7.8, "{true_tf}");
    // A plant of other dimensions is refused before any trial.
    let out = run(&[
        "learn",
        "--model-file",
        "models/acrobot.toml",
        "--plant-file",
        "models/double-integrator.toml",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("2 states and 1 inputs"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_changed_model_file_is_refused_on_resume() {
    let dir = std::env::temp_dir().join(format!("mintime-changed-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let model = dir.join("oscillator.toml");
    let original = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../models/harmonic-oscillator.toml"
    ))
    .unwrap();
    std::fs::write(&model, &original).unwrap();
    let state = dir.join("state.json");
    let (model, state) = (model.to_str().unwrap(), state.to_str().unwrap());
    let args = [
        "learn",
        "--model-file",
        model,
        "--learner",
        "exact",
        "--trials",
        "1",
        "--state",
        state,
        "--json",
    ];
    json(&args);
    let saved: Value = serde_json::from_str(&std::fs::read_to_string(state).unwrap()).unwrap();
    assert_eq!(saved["experiment"]["model_file"]["path"], model);
    assert_eq!(
        saved["experiment"]["model_file"]["hash"]
            .as_str()
            .unwrap()
            .len(),
        16
    );
    std::fs::write(
        model,
        original.replace("summary = ", "# edited\nsummary = "),
    )
    .unwrap();
    let out = run(&args);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("changed since the state was saved"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_bad_model_file_is_one_located_error_line_with_exit_2() {
    let dir = std::env::temp_dir().join(format!("mintime-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../models/harmonic-oscillator.toml"
    ))
    .unwrap()
    .replace("\"-k*x1\"", "\"-kk*x1\"");
    std::fs::write(&bad, text).unwrap();
    let bad = bad.to_str().unwrap();
    for args in [
        vec!["solve", "--model-file", bad],
        vec!["learn", "--model-file", bad],
        vec!["models", "--file", bad],
        vec!["simulate", "--model-file", bad, "--schedule", "1"],
    ] {
        let out = run(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(err.contains(&format!("{bad}:")), "{err}");
        assert!(
            err.contains("unknown name 'kk' (did you mean 'k'?)"),
            "{err}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}
