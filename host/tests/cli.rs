//! The `mintime` binary end to end: the JSON contract scripts rely on, and
//! one-line errors (never a panic) on bad input.

use std::process::{Command, Output};

use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_mintime");
const PLANT: [&str; 4] = ["--param", "m1=1.4", "--param", "m2=1.4"];

fn run(args: &[&str]) -> Output {
    Command::new(BIN)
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

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("a list")
        .iter()
        .map(|x| x.as_f64().expect("a number"))
        .collect()
}

fn solve_paper_plant(extra: &[&str]) -> Value {
    let mut args = vec!["solve"];
    args.extend(PLANT);
    args.extend(extra);
    args.push("--json");
    let r = json(&args);
    assert_eq!(r["model"], "acrobot");
    assert_eq!(r["params"]["m1"], 1.4);
    assert_eq!(r["status"], "converged", "{r}");
    let intervals = numbers(&r["intervals"]);
    assert_eq!(intervals.len(), 8, "{intervals:?}");
    let tf = r["tf"].as_f64().unwrap();
    assert!((tf - 7.5512).abs() < 1e-4, "tf {tf}");
    assert!((intervals.iter().map(|d| d.abs()).sum::<f64>() - tf).abs() < 1e-12);
    assert!(r["terminal_error"].as_f64().unwrap() <= 1e-9, "{r}");
    assert!(r["iterations"].as_u64().unwrap() > 0);
    assert!(r["trajectory_passes"].as_u64().unwrap() > 0);
    assert!(r["solve_time_s"].as_f64().unwrap() > 0.0);
    let pmp = &r["pmp"];
    assert_eq!(pmp["verified"], true, "{pmp}");
    assert!(pmp["hamiltonian_max"].as_f64().unwrap() < 1e-6);
    assert_eq!(numbers(&pmp["lambda0"]).len(), 4);
    assert_eq!(pmp["restarts"], 0);
    assert_eq!(pmp["intervals"].as_array().unwrap().len(), 8);
    r
}

#[test]
fn solve_default_strategy_reaches_the_paper_optimum() {
    let r = solve_paper_plant(&[]);
    assert_eq!(r["strategy"]["name"], "newton");
}

#[test]
fn solve_paper_gains_reaches_the_paper_optimum() {
    let r = solve_paper_plant(&["--gains", "paper"]);
    assert_eq!(r["strategy"]["name"], "paper");
    assert_eq!(r["strategy"]["k_r"], 0.05);
}

#[test]
fn simulate_and_verify_the_solution() {
    let r = solve_paper_plant(&[]);
    let list: Vec<String> = numbers(&r["intervals"])
        .iter()
        .map(|d| format!("{d:?}"))
        .collect();
    let list = list.join(",");

    let mut args = vec!["simulate"];
    args.extend(PLANT);
    args.extend(["--schedule", &list, "--json"]);
    let s = json(&args);
    let x = numbers(&s["terminal_state"]);
    let target = [std::f64::consts::PI, 0.0, 0.0, 0.0];
    for (a, b) in x.iter().zip(target) {
        assert!((a - b).abs() <= 1e-8, "{x:?}");
    }
    assert!(s["terminal_error"].as_f64().unwrap() <= 1e-8);
    assert!((s["tf"].as_f64().unwrap() - r["tf"].as_f64().unwrap()).abs() < 1e-12);

    args[0] = "verify";
    let v = json(&args);
    assert_eq!(v["verified"], true, "{v}");
    assert_eq!(v["pmp"]["verified"], true);
}

#[test]
fn human_output_is_a_summary_with_an_interval_table() {
    let mut args = vec!["solve"];
    args.extend(PLANT);
    let out = run(&args);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("converged"), "{text}");
    assert!(text.contains("7.5512"), "{text}");
    assert!(text.contains("verified"), "{text}");
    // Header plus one row per interval.
    let rows = text
        .lines()
        .filter(|l| l.trim_start().starts_with(|c: char| c.is_ascii_digit()))
        .count();
    assert_eq!(rows, 8, "{text}");
}

#[test]
fn two_inputs_give_one_list_per_input() {
    let r = json(&[
        "solve",
        "--model",
        "planar-double-integrator",
        "--initial",
        "-0.7,1.5;-1.2,0.6",
        "--json",
    ]);
    assert_eq!(r["status"], "converged");
    assert!((r["tf"].as_f64().unwrap() - 2.0).abs() < 1e-6);
    let lists = r["intervals"].as_array().unwrap();
    assert_eq!(lists.len(), 2);
    for list in lists {
        let d = numbers(list);
        assert!(
            (d[0] + 1.0).abs() < 1e-6 && (d[1] - 1.0).abs() < 1e-6,
            "{d:?}"
        );
    }
}

#[test]
fn closed_form_models_solve() {
    // Double integrator from (1, 0), |u| ≤ 1: tf = 2, switch at 1.
    let r = json(&[
        "solve",
        "--model",
        "double-integrator",
        "--initial=-0.5,0.5",
        "--json",
    ]);
    assert_eq!(r["status"], "converged");
    assert!((r["tf"].as_f64().unwrap() - 2.0).abs() < 1e-9);
    assert_eq!(r["pmp"]["verified"], true);
    // Harmonic oscillator from (3, 0): a two-interval candidate fails the
    // check, the restart finds the optimum whose interior arc lasts π.
    let r = json(&[
        "solve",
        "--model",
        "harmonic-oscillator",
        "--param",
        "x0_1=3",
        "--initial",
        "2.6,-5",
        "--json",
    ]);
    assert_eq!(r["pmp"]["verified"], true);
    let d = numbers(&r["intervals"]);
    assert!(d.len() >= 3, "{d:?}");
    assert!((d[1].abs() - std::f64::consts::PI).abs() < 1e-6, "{d:?}");
}

/// Fails with exit `code` and exactly one `error:` line on stderr.
fn assert_one_line_error(args: &[&str], code: i32) {
    let out = run(args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(code), "{args:?}: {stderr}");
    assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    assert_eq!(stderr.lines().count(), 1, "{args:?}: {stderr:?}");
    assert!(stderr.starts_with("error: "), "{args:?}: {stderr}");
    assert!(out.stdout.is_empty(), "{args:?}");
}

#[test]
fn bad_input_is_one_error_line_and_no_panic() {
    let long: Vec<&str> = (0..40)
        .map(|i| if i % 2 == 0 { "-0.1" } else { "0.1" })
        .collect();
    let long = long.join(",");
    // Usage errors: exit 2.
    for args in [
        vec!["solve", "--param", "m1=nan"],
        vec!["solve", "--param", "m1=inf"],
        vec!["solve", "--param", "m1"],
        vec!["solve", "--param", "bogus=1"],
        vec!["solve", "--initial", "1,nan"],
        vec!["solve", "--initial", ""],
        vec!["solve", "--initial", "1,,2"],
        vec!["simulate", "--schedule", ""],
        vec!["simulate"],
        vec!["solve", "--model", "nope"],
        vec![
            "solve",
            "--model",
            "planar-double-integrator",
            "--initial",
            "1,-1",
        ],
        vec!["solve", "--kr", "0.1"],
        vec!["solve", "--unknown-flag"],
        vec![],
        // Well-formed, but refused by the core's checks of the arguments
        // (domains, capacities, settings) before anything runs: exit 2 too.
        vec!["solve", "--initial", long.as_str()],
        vec!["simulate", "--schedule", long.as_str()],
        vec!["solve", "--param", "i2=0", "--param", "lc2=0"],
        vec!["solve", "--param", "m1=-1"],
        vec!["solve", "--initial", "0,1"],
        vec!["solve", "--gains", "paper", "--kr", "0.01", "--kn", "0.5"],
        vec!["solve", "--rtol", "-1"],
        vec!["solve", "--max-iterations", "0"],
    ] {
        assert_one_line_error(&args, 2);
    }
    // Failed while running (the integrator gives up): exit 1.
    assert_one_line_error(&["verify", "--schedule", "1e300,-1e300"], 1);
    let out = run(&["solve", "--initial", long.as_str()]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("capacity of 32"));
    let out = run(&["solve", "--param", "i2=0", "--param", "lc2=0"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("singular"));
}

#[test]
fn help_succeeds() {
    let out = run(&["--help"]);
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("solve"));
    let out = run(&["models", "--json"]);
    assert!(out.status.success());
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let models = v["models"].as_array().unwrap();
    assert_eq!(models.len(), mintime_core::registry::MODELS.len(), "{v}");
    // Every parameter has its unit; every model a default experiment.
    for m in models {
        assert!(!m["plant_mismatch"].as_object().unwrap().is_empty(), "{m}");
        for p in m["params"].as_array().unwrap() {
            assert!(!p["unit"].as_str().unwrap().is_empty(), "{p}");
        }
    }
    // Every model solves from its default guess to a verified optimum.
    for m in models {
        let r = json(&["solve", "--model", m["model"].as_str().unwrap(), "--json"]);
        assert_eq!(r["pmp"]["verified"], true, "{}", m["model"]);
    }
}

/// The case a user reported: a harmonic oscillator from (3, 0), the model's
/// stiffness 1, the plant's 1.2 (`learn`'s default mismatch). The paper
/// learner lands 1.37 % above the plant's optimum on a schedule of two
/// intervals for two terminal constraints, and now says so (`collapsed`);
/// the exact learner reaches the optimum, 4.97151 s (the closed form: the
/// plant's own verified solve agrees), as `stationary`.
#[test]
fn the_reported_oscillator_case_is_honest_and_the_exact_learner_solves_it() {
    let case = |learner: &str| {
        json(&[
            "learn",
            "--model",
            "harmonic-oscillator",
            "--model-param",
            "x0_1=3",
            "--plant-param",
            "x0_1=3",
            "--learner",
            learner,
            "--json",
        ])
    };
    let paper = case("paper");
    assert_eq!(paper["converged"], true);
    assert_eq!(paper["optimality"], "collapsed", "{paper}");
    assert_eq!(numbers(&paper["intervals"]).len(), 2);
    let gap = paper["percent_error"].as_f64().unwrap();
    assert!((1.3..1.45).contains(&gap), "{gap} %");
    let exact = case("exact");
    assert_eq!(exact["converged"], true);
    assert_eq!(exact["optimality"], "stationary", "{exact}");
    assert!(exact["trials"].as_u64().unwrap() <= 10);
    let tf = exact["learned_tf"].as_f64().unwrap();
    assert!((tf - 4.97151).abs() < 1e-5, "{tf}");
    assert!((tf - exact["true_tf"].as_f64().unwrap()).abs() < 1e-8 * tf);
    assert!(exact["terminal_error"].as_f64().unwrap() <= 1e-9);
}
