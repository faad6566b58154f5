//! A real state file, altered 55 ways (field edits, deletions, type
//! changes, a history that disagrees with the learner): every one is
//! refused by `learn` (resuming) and by `plot --state`, with exit 2 and a
//! message that names the field; none is resumed (issue 27, item 4).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::{json, Value};

fn mintime(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mintime"))
        .args(args)
        .output()
        .unwrap()
}

fn temp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("mintime-corrupt-{}-{name}", std::process::id()))
}

/// The learn command the state belongs to (the cart-pole's exact learner).
fn learn_args(state: &Path, trials: &str) -> Vec<String> {
    [
        "learn",
        "--model",
        "cart-pole",
        "--learner",
        "exact",
        "--trials",
        trials,
        "--json",
        "--state",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain([state.display().to_string()])
    .collect()
}

fn run(args: &[String]) -> Output {
    mintime(&args.iter().map(String::as_str).collect::<Vec<_>>())
}

/// A mutation: its name, what it does to the state, and a fragment of the
/// refusal that names the field.
type Mutation = (&'static str, fn(&mut Value), &'static str);

fn set(v: &mut Value, pointer: &str, to: Value) {
    *v.pointer_mut(pointer)
        .unwrap_or_else(|| panic!("{pointer} in the state")) = to;
}

fn remove(v: &mut Value, parent: &str, key: &str) {
    v.pointer_mut(parent)
        .and_then(Value::as_object_mut)
        .unwrap()
        .remove(key)
        .unwrap_or_else(|| panic!("{parent}/{key} in the state"));
}

fn add(v: &mut Value, pointer: &str, by: i64) {
    let n = v.pointer(pointer).and_then(Value::as_i64).unwrap();
    set(v, pointer, json!(n + by));
}

fn last(v: &Value) -> usize {
    v["history"].as_array().unwrap().len() - 1
}

const MUTATIONS: &[Mutation] = &[
    (
        "trial + 1",
        |v| add(v, "/learner/trial", 1),
        "learner.trial",
    ),
    (
        "trial - 1",
        |v| add(v, "/learner/trial", -1),
        "learner.trial",
    ),
    (
        "trial 0",
        |v| set(v, "/learner/trial", json!(0)),
        "learner.trial",
    ),
    (
        "trial -1",
        |v| set(v, "/learner/trial", json!(-1)),
        "learner.trial",
    ),
    (
        "trial 1.5",
        |v| set(v, "/learner/trial", json!(1.5)),
        "learner.trial",
    ),
    (
        "trial a string",
        |v| set(v, "/learner/trial", json!("2")),
        "learner.trial",
    ),
    (
        "converged flipped",
        |v| set(v, "/learner/converged", json!(true)),
        "learner.converged",
    ),
    (
        "converged flipped in the learner and the last trial",
        |v| {
            let k = last(v);
            set(v, "/learner/converged", json!(true));
            set(v, &format!("/history/{k}/converged"), json!(true));
        },
        "converged is true, but its terminal error",
    ),
    (
        "the last trial alone converged",
        |v| {
            let k = last(v);
            set(v, &format!("/history/{k}/converged"), json!(true));
        },
        "converged",
    ),
    (
        "converged 1",
        |v| set(v, "/learner/converged", json!(1)),
        "learner.converged",
    ),
    (
        "optimality differs from the last trial",
        |v| set(v, "/learner/optimality", json!("stationary")),
        "learner.optimality",
    ),
    (
        "optimality unknown word",
        |v| set(v, "/learner/optimality", json!("optimal")),
        "learner.optimality",
    ),
    (
        "no arcs",
        |v| set(v, "/learner/schedule/arcs", json!([])),
        "learner.schedule",
    ),
    (
        "negative duration",
        |v| set(v, "/learner/schedule/arcs/0/duration", json!(-1.0)),
        "learner.schedule: ",
    ),
    (
        "all durations zero",
        |v| {
            for arc in v["learner"]["schedule"]["arcs"].as_array_mut().unwrap() {
                arc["duration"] = json!(0.0);
            }
        },
        "learner.schedule: ",
    ),
    (
        "duration a string",
        |v| set(v, "/learner/schedule/arcs/0/duration", json!("1.0")),
        "learner.schedule.arcs[0].duration",
    ),
    (
        "duration null",
        |v| set(v, "/learner/schedule/arcs/0/duration", Value::Null),
        "learner.schedule.arcs[0].duration",
    ),
    (
        "input past the model's",
        |v| set(v, "/learner/schedule/arcs/0/input", json!(1)),
        "input is past the schedule's inputs",
    ),
    (
        "input negative",
        |v| set(v, "/learner/schedule/arcs/0/input", json!(-1)),
        "learner.schedule.arcs[0].input",
    ),
    (
        "schedule of two inputs",
        |v| set(v, "/learner/schedule/inputs", json!(2)),
        "learner.schedule",
    ),
    (
        "schedule of no input",
        |v| set(v, "/learner/schedule/inputs", json!(0)),
        "learner.schedule",
    ),
    (
        "level unknown",
        |v| set(v, "/learner/schedule/arcs/0/level", json!("Middle")),
        "learner.schedule.arcs[0].level",
    ),
    (
        "arc without fields",
        |v| set(v, "/learner/schedule/arcs/0", json!({})),
        "learner.schedule.arcs[0]",
    ),
    (
        "more arcs than the capacity",
        |v| {
            let arc = v["learner"]["schedule"]["arcs"][0].clone();
            set(v, "/learner/schedule/arcs", Value::Array(vec![arc; 10_000]));
        },
        "learner.schedule.arcs",
    ),
    (
        "schedule deleted",
        |v| remove(v, "/learner", "schedule"),
        "learner",
    ),
    (
        "trial deleted",
        |v| remove(v, "/learner", "trial"),
        "learner",
    ),
    (
        "parameter not finite",
        |v| set(v, "/learner/parameters/0", json!("NaN")),
        "learner.parameters[0]",
    ),
    (
        "parameters a number",
        |v| set(v, "/learner/parameters", json!(1.0)),
        "learner.parameters",
    ),
    (
        "bias too long",
        |v| set(v, "/learner/bias", json!([0.0, 0.0])),
        "learner.bias",
    ),
    (
        "bias null entry",
        |v| set(v, "/learner/bias/0", Value::Null),
        "learner.bias[0]",
    ),
    (
        "estimates past the trials",
        |v| set(v, "/learner/estimates", json!(99)),
        "learner.estimates",
    ),
    (
        "noise record a string",
        |v| set(v, "/learner/noise", json!("x")),
        "learner.noise",
    ),
    (
        "round a number",
        |v| set(v, "/learner/round", json!(5)),
        "learner.round",
    ),
    (
        "history trial renumbered",
        |v| set(v, "/history/0/trial", json!(5)),
        "history[0].trial",
    ),
    (
        "history trials duplicated",
        |v| set(v, "/history/1/trial", json!(0)),
        "history[1].trial",
    ),
    (
        "history entry appended",
        |v| {
            let copy = v["history"][0].clone();
            v["history"].as_array_mut().unwrap().push(copy);
        },
        "learner.trial",
    ),
    (
        "history entry removed",
        |v| {
            v["history"].as_array_mut().unwrap().pop();
        },
        "learner.trial",
    ),
    (
        "history emptied",
        |v| set(v, "/history", json!([])),
        "learner.trial",
    ),
    (
        "history an object",
        |v| set(v, "/history", json!({})),
        "history",
    ),
    ("history deleted", |v| remove(v, "", "history"), "history"),
    (
        "tf negative",
        |v| set(v, "/history/0/tf", json!(-1.0)),
        "history[0].tf",
    ),
    (
        "tf zero",
        |v| set(v, "/history/0/tf", json!(0.0)),
        "history[0].tf",
    ),
    (
        "tf null",
        |v| set(v, "/history/0/tf", Value::Null),
        "history[0].tf",
    ),
    (
        "terminal error negative",
        |v| set(v, "/history/0/terminal_error", json!(-1.0)),
        "history[0].terminal_error",
    ),
    (
        "terminal error a string",
        |v| set(v, "/history/0/terminal_error", json!("big")),
        "history[0].terminal_error",
    ),
    (
        "1-norm negative",
        |v| set(v, "/history/1/terminal_error_l1", json!(-2.0)),
        "history[1].terminal_error_l1",
    ),
    (
        "step negative",
        |v| set(v, "/history/0/step", json!(-0.5)),
        "history[0].step",
    ),
    (
        "no intervals",
        |v| set(v, "/history/0/intervals", json!(0)),
        "history[0].tf",
    ),
    (
        "converged a string",
        |v| set(v, "/history/0/converged", json!("yes")),
        "history[0].converged",
    ),
    (
        "optimality a number",
        |v| set(v, "/history/0/optimality", json!(3)),
        "history[0].optimality",
    ),
    (
        "converged flipped with a failing noise test forged in",
        |v| {
            let k = last(v);
            set(v, "/learner/converged", json!(true));
            set(v, &format!("/history/{k}/converged"), json!(true));
            set(
                v,
                &format!("/history/{k}/noise_test"),
                json!({"sigma": 0.1, "chi2": 5036.2, "threshold": 13.305726641457008, "dof": 4, "passed": false}),
            );
        },
        "no passed noise test",
    ),
    (
        "noise test flipped to passed",
        |v| {
            let k = last(v);
            set(v, "/learner/converged", json!(true));
            set(v, &format!("/history/{k}/converged"), json!(true));
            set(
                v,
                &format!("/history/{k}/noise_test"),
                json!({"sigma": 0.1, "chi2": 5036.2, "threshold": 13.305726641457008, "dof": 4, "passed": true}),
            );
        },
        "noise_test does not hold together",
    ),
    (
        "run-away reference edited",
        |v| set(v, "/learner/reference_tf", json!(100.0)),
        "learner.reference_tf",
    ),
    (
        "structure test flipped",
        |v| {
            let k = last(v);
            set(
                v,
                &format!("/history/{k}/fit_test/fit"),
                json!("structural-mismatch"),
            )
        },
        "fit_test does not hold together",
    ),
    (
        "held update marked converged",
        |v| {
            let k = last(v);
            set(v, &format!("/history/{k}/held"), json!(true));
        },
        "a held update is neither converged nor updated",
    ),
    (
        "initial schedule of two inputs",
        |v| set(v, "/learner/initial/inputs", json!(2)),
        "learner.initial",
    ),
    (
        "noise test of another shape",
        |v| set(v, "/history/0/noise_test", json!({"bogus": 1})),
        "history[0].noise_test",
    ),
    (
        "failure past the trials",
        |v| {
            set(
                v,
                "/failures",
                json!([{"trial": 99, "attempt": 0, "reason": "x"}]),
            )
        },
        "failures[0].trial",
    ),
    (
        "failure of another shape",
        |v| set(v, "/failures", json!([1])),
        "failures[0]",
    ),
    (
        "version 1",
        |v| set(v, "/version", json!(1)),
        "state version 1",
    ),
    ("learner deleted", |v| remove(v, "", "learner"), "learner"),
    (
        "experiment deleted",
        |v| remove(v, "", "experiment"),
        "experiment",
    ),
    (
        "terminal tolerance raised",
        |v| set(v, "/experiment/terminal_tol", json!(10.0)),
        "another experiment",
    ),
    (
        "model changed",
        |v| set(v, "/experiment/model", json!("acrobot")),
        "another experiment",
    ),
    ("an array", |v| *v = json!([]), "is not a learning state"),
];

#[test]
fn every_altered_state_file_is_refused_naming_the_field() {
    let state = temp("state.json");
    let _ = std::fs::remove_file(&state);
    let out = run(&learn_args(&state, "2"));
    assert!(out.status.success(), "{out:?}");
    let text = std::fs::read_to_string(&state).unwrap();
    let saved: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(saved["learner"]["trial"], 2);
    assert_eq!(saved["learner"]["converged"], false);
    assert!(MUTATIONS.len() >= 65, "{}", MUTATIONS.len());
    let altered = temp("altered.json");
    let plots = temp("plots");
    let mut failures = Vec::new();
    for (name, mutate, fragment) in MUTATIONS {
        let mut v = saved.clone();
        mutate(&mut v);
        assert_ne!(v, saved, "{name}: the mutation changes the state");
        let bytes = serde_json::to_string(&v).unwrap();
        std::fs::write(&altered, &bytes).unwrap();
        let plot = [
            "plot".to_string(),
            "--state".into(),
            altered.display().to_string(),
            "--out".into(),
            plots.display().to_string(),
        ];
        // An edited experiment is another experiment to `learn`; `plot`
        // has no experiment to compare it with.
        let commands = if fragment.contains("another experiment") {
            vec![("learn", learn_args(&altered, "3"))]
        } else {
            vec![
                ("learn", learn_args(&altered, "3")),
                ("plot", plot.to_vec()),
            ]
        };
        for (command, args) in commands {
            let out = run(&args);
            let stderr = String::from_utf8_lossy(&out.stderr);
            if out.status.code() != Some(2) || !stderr.contains(fragment) {
                failures.push(format!(
                    "{name} ({command}): exit {:?}, expected 2 and '{fragment}' in: {}",
                    out.status.code(),
                    stderr.trim()
                ));
            }
            // Nothing was resumed: the altered file is as it was written.
            assert_eq!(std::fs::read_to_string(&altered).unwrap(), bytes, "{name}");
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    // The unaltered state still resumes.
    let out = run(&learn_args(&state, "3"));
    assert!(out.status.success(), "{out:?}");
    for p in [&state, &altered] {
        let _ = std::fs::remove_file(p);
    }
    let _ = std::fs::remove_dir_all(&plots);
}
