//! `mintime learn`: the paper's experiment, the exact learner, resuming
//! after a kill, and trials that fail.

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use mintime_core::learn::{Measurement, Plant, SimulatedPlant};
use mintime_core::models::{acrobot, Acrobot, AcrobotParams};
use mintime_core::Error;
use mintime_host::learning::{
    run_session_on, Event, Experiment, LearnerKind, Sched, SessionOptions, CAPACITY, SAMPLES,
};
use serde_json::Value;

fn mintime(args: &[&str]) -> Value {
    let out = Command::new(env!("CARGO_BIN_EXE_mintime"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mintime-learn-{}-{name}", std::process::id()));
    let _ = std::fs::remove_file(&dir);
    dir
}

fn intervals(v: &Value) -> Vec<f64> {
    v["intervals"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

#[test]
fn paper_and_exact_learners_on_the_command_line() {
    let paper = mintime(&["learn", "--json"]);
    assert_eq!(paper["converged"], true);
    let learned = paper["learned_tf"].as_f64().unwrap();
    assert!((learned - 7.5930).abs() / 7.5930 <= 2e-3, "{learned}");
    assert!((paper["true_tf"].as_f64().unwrap() - 7.5512).abs() <= 1e-4);
    assert!(paper["terminal_error"].as_f64().unwrap() <= 1e-6);
    assert_eq!(intervals(&paper).len(), 8);
    for key in [
        "percent_error",
        "trials",
        "model_based_terminal_error_l1",
        "terminal_error_l1",
    ] {
        assert!(paper[key].is_number(), "{key}");
    }

    let exact = mintime(&["learn", "--learner", "exact", "--json"]);
    assert_eq!(exact["converged"], true);
    assert!(exact["trials"].as_u64().unwrap() <= 30);
    let (tf, truth) = (
        exact["learned_tf"].as_f64().unwrap(),
        exact["true_tf"].as_f64().unwrap(),
    );
    assert!((tf - truth).abs() / truth <= 5e-4);
    assert!(exact["terminal_error"].as_f64().unwrap() <= 1e-6);
}

/// A plant whose own reference solve fails (cart-pole at `u_max = 0.5`:
/// the search stalls): the 20 trials' result is reported with its
/// reference rows `null` and a warning, not thrown away (issue 27, 2).
#[test]
fn a_failed_reference_solve_keeps_the_learned_result() {
    let out = Command::new(env!("CARGO_BIN_EXE_mintime"))
        .args([
            "learn",
            "--model",
            "cart-pole",
            "--plant-param",
            "u_max=0.5",
            "--trials",
            "20",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(out.status.success(), "{out:?}");
    let report: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["trials"], 20);
    assert!(report["learned_tf"].as_f64().unwrap() > 0.0);
    assert_eq!(
        intervals(&report).len(),
        report["schedule"][0].as_array().unwrap().len()
    );
    assert!(report["true_tf"].is_null() && report["percent_error"].is_null());
    assert!(report["model_tf"].is_number());
    let warning = "the solve on the plant did not converge (stalled): its reference rows are empty";
    assert_eq!(report["warnings"], serde_json::json!([warning]));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains(&format!("warning: {warning}")), "{stderr}");
}

/// Kill -9 in the middle of a run, start it again: same final schedule as
/// an uninterrupted run, to 1e-12.
#[test]
fn a_killed_run_resumes_and_ends_where_an_uninterrupted_one_does() {
    for learner in ["paper", "exact"] {
        let args = [
            "learn",
            "--learner",
            learner,
            "--noise",
            "1e-4",
            "--trials",
            "400",
            "--json",
        ];
        let whole = mintime(&args);

        let state = temp(&format!("kill-{learner}"));
        let state_arg = state.to_str().unwrap().to_string();
        let mut resumed_args: Vec<&str> = args.to_vec();
        resumed_args.extend(["--state", &state_arg]);
        let mut child = Command::new(env!("CARGO_BIN_EXE_mintime"))
            .args(&resumed_args)
            .stdout(Stdio::null())
            .spawn()
            .unwrap();
        // Kill once a few trials are saved.
        let want = if learner == "paper" { 50 } else { 3 };
        let started = Instant::now();
        loop {
            if let Ok(text) = std::fs::read_to_string(&state) {
                if let Ok(v) = serde_json::from_str::<Value>(&text) {
                    if v["learner"]["trial"].as_u64().unwrap_or(0) >= want {
                        break;
                    }
                }
            }
            assert!(started.elapsed() < Duration::from_secs(60), "no progress");
            if child.try_wait().unwrap().is_some() {
                break;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        let _ = child.kill();
        let _ = child.wait();
        let saved: Value = serde_json::from_str(&std::fs::read_to_string(&state).unwrap()).unwrap();
        let at_kill = saved["learner"]["trial"].as_u64().unwrap();
        let again = mintime(&resumed_args);
        assert_eq!(again["trials"], whole["trials"]);
        if at_kill < whole["trials"].as_u64().unwrap() {
            assert!(again["trials_this_run"].as_u64().unwrap() < whole["trials"].as_u64().unwrap());
        }
        let (a, b) = (intervals(&whole), intervals(&again));
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(&b) {
            assert!(
                (x - y).abs() <= 1e-12,
                "{learner}: {x} vs {y} (killed at trial {at_kill})"
            );
        }
        let _ = std::fs::remove_file(&state);
    }
}

/// A plant that fails on chosen trials: an error, or a NaN sample.
struct Flaky {
    inner: SimulatedPlant<Acrobot<f64>, 4, 1>,
    fail_error: Vec<usize>,
    fail_nan: Vec<usize>,
    always_from: Option<usize>,
}

impl Plant<4, CAPACITY, SAMPLES> for Flaky {
    fn run(
        &mut self,
        trial: usize,
        schedule: &Sched,
        out: &mut Measurement<4, SAMPLES>,
    ) -> Result<(), Error> {
        if self.always_from.is_some_and(|t| trial >= t) {
            return Err(Error::Model { code: 7 });
        }
        if let Some(i) = self.fail_error.iter().position(|&t| t == trial) {
            self.fail_error.remove(i);
            return Err(Error::Model { code: 5 });
        }
        Plant::<4, CAPACITY, SAMPLES>::run(&mut self.inner, trial, schedule, out)?;
        if let Some(i) = self.fail_nan.iter().position(|&t| t == trial) {
            self.fail_nan.remove(i);
            let (times, mut states): (Vec<f64>, Vec<_>) =
                (out.times().to_vec(), out.states().to_vec());
            states[10][2] = f64::NAN;
            out.clear();
            for (t, x) in times.iter().zip(&states) {
                out.push(*t, x)?;
            }
        }
        Ok(())
    }
}

fn flaky(fail_error: Vec<usize>, fail_nan: Vec<usize>, always_from: Option<usize>) -> Flaky {
    Flaky {
        inner: SimulatedPlant::new(
            Acrobot::new(AcrobotParams::paper_plant()).unwrap(),
            acrobot::x0(),
            0.01,
            0.0,
            1,
        )
        .unwrap(),
        fail_error,
        fail_nan,
        always_from,
    }
}

#[test]
fn failed_trials_are_reported_never_used_and_a_dead_plant_stops_cleanly() {
    let experiment = Experiment::paper(LearnerKind::Exact);
    let options = SessionOptions {
        trials: 30,
        retries: 3,
        state: None,
    };
    let clean = run_session_on::<_, 4>(
        &experiment,
        &mut flaky(vec![], vec![], None),
        &options,
        &mut |_| {},
    )
    .unwrap();

    let mut failures = Vec::new();
    let report = run_session_on::<_, 4>(
        &experiment,
        &mut flaky(vec![1], vec![2], None),
        &options,
        &mut |e| {
            if let Event::Failed(f) = e {
                failures.push(f.reason.clone());
            }
        },
    )
    .unwrap();
    assert_eq!(failures.len(), 2, "{failures:?}");
    assert!(failures[0].contains("code 5"), "{}", failures[0]);
    assert!(failures[1].contains("non-finite"), "{}", failures[1]);
    assert_eq!(
        report.intervals, clean.intervals,
        "a failed trial must not change the result"
    );
    assert_eq!(report.failed_trials, 2);

    // A plant that dies at trial 2: the run stops with its state saved, and
    // resumes with a working plant to the same result.
    let state = temp("dead");
    let options = SessionOptions {
        trials: 30,
        retries: 3,
        state: Some(state.clone()),
    };
    let err = run_session_on::<_, 4>(
        &experiment,
        &mut flaky(vec![], vec![], Some(2)),
        &options,
        &mut |_| {},
    )
    .unwrap_err();
    let message = err.to_string();
    assert!(
        message.contains("trial 2 failed all 3 attempts")
            && message.contains("(trials recorded: 2)")
            && message.contains("run the same command again to resume"),
        "{message}"
    );
    let resumed = run_session_on::<_, 4>(
        &experiment,
        &mut flaky(vec![], vec![], None),
        &options,
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(resumed.intervals, clean.intervals);
    assert_eq!(resumed.trials_this_run, clean.trials - 2);
    let _ = std::fs::remove_file(&state);
}

#[test]
fn a_state_file_of_another_experiment_is_refused() {
    let state = temp("other");
    let state_arg = state.to_str().unwrap();
    mintime(&[
        "learn",
        "--learner",
        "exact",
        "--trials",
        "1",
        "--state",
        state_arg,
        "--json",
    ]);
    let out = Command::new(env!("CARGO_BIN_EXE_mintime"))
        .args([
            "learn",
            "--learner",
            "exact",
            "--noise",
            "1e-3",
            "--state",
            state_arg,
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("another experiment") && stderr.lines().count() == 1,
        "{stderr}"
    );
    let _ = std::fs::remove_file(&state);
}

#[test]
fn learn_and_plot_write_the_papers_figures() {
    let dir = temp("plots");
    let _ = std::fs::remove_dir_all(&dir);
    let state = temp("plot-state");
    let (dir_arg, state_arg) = (dir.to_str().unwrap(), state.to_str().unwrap());
    mintime(&[
        "learn",
        "--learner",
        "exact",
        "--state",
        state_arg,
        "--plot",
        dir_arg,
        "--json",
    ]);
    let listed = mintime(&["plot", "--state", state_arg, "--out", dir_arg, "--json"]);
    let files: Vec<String> = listed["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap().to_string())
        .collect();
    for stem in [
        "fig2_switching_function",
        "fig3_joint_angles",
        "fig4_torque",
        "learning_tf",
        "learning_terminal_error",
    ] {
        let png = dir.join(format!("{stem}.png"));
        let svg = std::fs::read_to_string(dir.join(format!("{stem}.svg"))).unwrap();
        assert!(
            files.iter().any(|f| f.ends_with(&format!("{stem}.png"))),
            "{stem}"
        );
        assert_eq!(&std::fs::read(&png).unwrap()[..4], b"\x89PNG", "{stem}");
        assert!(
            svg.contains("<path") && (svg.contains("(s)") || svg.contains("trial")),
            "{stem}: axes labelled with units"
        );
    }
    let fig2 = std::fs::read_to_string(dir.join("fig2_switching_function.svg")).unwrap();
    assert!(fig2.contains("Pontryagin check passed"));
    assert_eq!(
        fig2.matches(r#"<line class="switch""#).count(),
        7,
        "seven switching instants"
    );
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_file(&state);
}

/// `plot --state` draws the state's own plant (issue 27, item 5): a
/// cart-pole state gets the cart-pole's schedule figures, not only the
/// learning curves, and a `--model` beside `--state` is refused instead of
/// being drawn in its place.
#[test]
fn plot_state_draws_the_states_own_model() {
    let dir = temp("plots-cart-pole");
    let _ = std::fs::remove_dir_all(&dir);
    let state = temp("plot-state-cart-pole");
    let (dir_arg, state_arg) = (dir.to_str().unwrap(), state.to_str().unwrap());
    let learned = mintime(&[
        "learn",
        "--model",
        "cart-pole",
        "--learner",
        "exact",
        "--state",
        state_arg,
        "--json",
    ]);
    let listed = mintime(&["plot", "--state", state_arg, "--out", dir_arg, "--json"]);
    let files = listed["files"].as_array().unwrap();
    for stem in ["learning_tf", "states", "inputs", "fig2_switching_function"] {
        assert!(
            files
                .iter()
                .any(|f| f.as_str().unwrap().ends_with(&format!("/{stem}.svg"))),
            "{stem} in {files:?}"
        );
    }
    // The cart-pole's four states along its learned schedule.
    let states = std::fs::read_to_string(dir.join("states.svg")).unwrap();
    assert_eq!(states.matches(r#"class="series""#).count(), 4);
    assert_eq!(
        states.matches(r#"<line class="switch""#).count(),
        intervals(&learned).len() - 1
    );
    for extra in [["--model", "pendubot"], ["--param", "m1=1.2"]] {
        let out = Command::new(env!("CARGO_BIN_EXE_mintime"))
            .args(["plot", "--state", state_arg, "--out", dir_arg])
            .args(extra)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{extra:?}");
        assert!(String::from_utf8_lossy(&out.stderr).contains("cannot be used with"));
    }
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_file(&state);
}

/// The perturbation variant's round lives in the saved state: a run
/// stopped in the middle of a round resumes inside it and ends, bit for
/// bit, where an uninterrupted run does (before, the round restarted).
#[test]
fn a_run_stopped_mid_perturbation_round_resumes_inside_it() {
    let base = [
        "learn",
        "--jacobian",
        "perturbation",
        "--kr",
        "0.2",
        "--kn",
        "0.05",
        "--json",
    ];
    let with = |trials: &str, state: Option<&str>| {
        let mut args: Vec<&str> = base.to_vec();
        args.extend(["--trials", trials]);
        if let Some(s) = state {
            args.extend(["--state", s]);
        }
        mintime(&args)
    };
    let whole = with("60", None);
    let state = temp("mid-round");
    let state_arg = state.to_str().unwrap().to_string();
    // 13 intervals: a round is the base trial and 13 perturbed ones, so
    // trial 20 is inside the second round.
    with("20", Some(&state_arg));
    let saved: Value = serde_json::from_str(&std::fs::read_to_string(&state).unwrap()).unwrap();
    assert_eq!(saved["learner"]["trial"], 20);
    let round = &saved["learner"]["round"];
    assert!(
        round["columns"].as_array().is_some_and(|c| !c.is_empty()),
        "{round}"
    );
    let resumed = with("60", Some(&state_arg));
    assert_eq!(resumed["trials_this_run"], 40);
    assert_eq!(resumed["history"], whole["history"]);
    assert_eq!(intervals(&resumed), intervals(&whole));
    let _ = std::fs::remove_file(&state);
}
