//! Bad input at the command line fails at once, with one line naming the
//! cause and the exit code of its kind (2: the arguments; 1: the run), and
//! loses nothing (issue 14). Each case is bounded by a deadline, so a hang
//! fails the test instead of stalling the suite.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_mintime");

/// Runs the binary with a deadline; returns its output and wall time.
fn run_within(args: &[&str], deadline: Duration) -> (Output, Duration) {
    let started = Instant::now();
    let mut child = Command::new(BIN)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary starts");
    loop {
        if child.try_wait().expect("wait").is_some() {
            break;
        }
        if started.elapsed() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{args:?} still running after {deadline:?}");
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let took = started.elapsed();
    (child.wait_with_output().expect("output"), took)
}

/// Expects a failure with `code` in well under a second, one `error:` line
/// on stderr containing every piece of `says`.
fn refused(args: &[&str], code: i32, says: &[&str]) -> String {
    let (out, took) = run_within(args, Duration::from_secs(10));
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(out.status.code(), Some(code), "{args:?}: {stderr}");
    assert!(took < Duration::from_secs(1), "{args:?} took {took:?}");
    let line = stderr
        .lines()
        .find(|l| l.starts_with("error: "))
        .unwrap_or_else(|| panic!("{args:?}: no error line in {stderr:?}"));
    for s in says {
        assert!(line.contains(s), "{args:?}: {line:?} lacks {s:?}");
    }
    line.to_string()
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mintime-bad-input-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn state_files_must_be_regular_and_bounded() {
    refused(
        &["learn", "--state", "/dev/full", "--trials", "1"],
        2,
        &["/dev/full is not a regular file"],
    );
    refused(
        &["plot", "--state", "/dev/zero"],
        2,
        &["/dev/zero is not a regular file"],
    );
    // A sparse file past the limit: refused by its size, not read.
    let big = scratch("big.json");
    std::fs::File::create(&big)
        .unwrap()
        .set_len((64 << 20) + 1)
        .unwrap();
    let big = big.to_str().unwrap();
    refused(&["plot", "--state", big], 2, &["larger than 64 MiB"]);
    refused(
        &["learn", "--state", big, "--trials", "1"],
        2,
        &["larger than 64 MiB"],
    );
}

#[test]
fn sample_capacity_is_checked_before_anything_runs() {
    for period in ["1e-9", "1e-6", "5e-324"] {
        refused(
            &["learn", "--period", period, "--trials", "1"],
            2,
            &["--period", "4096 samples", "at least 1.905e-3 s"],
        );
    }
    refused(
        &[
            "learn",
            "--jacobian",
            "perturbation",
            "--perturbation",
            "1e308",
        ],
        2,
        &["perturbation step must be in (0, 1] s"],
    );
}

/// A state file whose schedule was edited to an absurd interval: refused
/// at the trial, before the plant integrates anything; the file is kept.
#[test]
fn an_absurd_interval_in_a_state_file_is_refused_at_once() {
    let path = scratch("absurd.json");
    let _ = std::fs::remove_file(&path);
    let p = path.to_str().unwrap();
    let (out, _) = run_within(
        &["learn", "--trials", "1", "--state", p],
        Duration::from_secs(60),
    );
    assert!(out.status.success());
    let mut state: Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    state["learner"]["schedule"]["arcs"][0]["duration"] = Value::from(1e308);
    let edited = serde_json::to_vec(&state).unwrap();
    std::fs::write(&path, &edited).unwrap();
    refused(
        &["learn", "--trials", "2", "--state", p],
        1,
        &["trial 1", "needs more than the 4096 samples"],
    );
    let kept: Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    assert_eq!(kept, state, "the state file changed");
}

#[test]
fn flags_that_do_not_apply_are_refused() {
    for flag in [["--kr", "0.1"], ["--kn", "0.01"], ["--jacobian", "model"]] {
        let mut args = vec!["learn", "--learner", "exact"];
        args.extend(flag);
        refused(&args, 2, &[flag[0], "paper learner only"]);
    }
    refused(
        &["learn", "--perturbation", "1e-3"],
        2,
        &["--perturbation applies only with --jacobian perturbation"],
    );
    refused(
        &["plot", "--state", "x.json", "--schedule", "1,-1"],
        2,
        &["cannot be used with"],
    );
    refused(
        &["solve", "--param", "m1=1.4", "--param", "m1=1.5"],
        2,
        &["--param m1 is given twice"],
    );
    refused(
        &[
            "learn",
            "--plant-param",
            "m2=1.4",
            "--plant-param",
            "m2=1.3",
        ],
        2,
        &["--plant-param m2 is given twice"],
    );
}

#[test]
fn messages_name_the_real_cause() {
    refused(&["solve", "--param", "m1=1e308"], 2, &["m1", "at most 1e6"]);
    refused(
        &["learn", "--model-param", "m1=1e308"],
        2,
        &["--model-param", "m1", "at most 1e6"],
    );
    refused(
        &["learn", "--noise", "-1"],
        2,
        &["'-1' must not be negative"],
    );
    refused(&["learn", "--period", "-0.01"], 2, &["must be positive"]);
    refused(
        &["learn", "--retries", "0"],
        2,
        &["--retries", "0 is not in 1.."],
    );
    let line = refused(&[], 2, &["a subcommand is required"]);
    for name in ["solve", "simulate", "verify", "models", "learn", "plot"] {
        assert!(line.contains(name), "{line}");
    }
}

/// Issue 27's minor items: what the arguments make impossible is a usage
/// error (exit 2) before any trial, not a run that fails its attempts.
#[test]
fn impossible_tasks_are_usage_errors_before_any_trial() {
    // Too coarse a period for the exact learner's identification; the
    // message names one that works.
    refused(
        &["learn", "--learner", "exact", "--period", "1"],
        2,
        &[
            "--period 1e0",
            "has 0 such windows",
            "fewer than the 2 it needs",
            "every 1.25e-1 s gives enough",
        ],
    );
    // The initial state is the target: nothing to solve or learn.
    for args in [
        &["solve", "--model", "double-integrator", "--param", "x0_1=0"][..],
        &[
            "learn",
            "--model",
            "double-integrator",
            "--model-param",
            "x0_1=0",
            "--plant-param",
            "x0_1=0",
        ][..],
    ] {
        refused(args, 2, &["the initial state equals the target"]);
    }
    // Two inputs that do not end together.
    refused(
        &[
            "simulate",
            "--model",
            "planar-double-integrator",
            "--schedule=-1,1;-1,1.5",
        ],
        2,
        &["input 2 lasts 2.5 s, input 1 lasts 2 s", "the same tf"],
    );
    // A figure directory that cannot be written, for `plot --out` as for
    // `learn --plot` and `solve --plot`.
    let file = scratch("plain-file");
    std::fs::write(&file, b"").unwrap();
    let under = file.join("figures");
    let under = under.to_str().unwrap();
    refused(
        &[
            "plot",
            "--schedule=-0.5,0.5",
            "--model",
            "double-integrator",
            "--out",
            under,
        ],
        2,
        &["--out", "cannot write figures there"],
    );
    refused(
        &["solve", "--model", "double-integrator", "--plot", under],
        2,
        &["--plot", "cannot write figures there"],
    );
}

/// A state file in use by another run is refused (its lock is held); a
/// symbolic link is followed and stays a link; permissions are kept; a
/// read-only state file is refused, not silently made writable.
#[test]
fn state_files_are_locked_followed_and_keep_their_permissions() {
    use std::os::unix::fs::PermissionsExt;
    let state = scratch("locked.json");
    let _ = std::fs::remove_file(&state);
    let path = state.to_str().unwrap();
    let mut first = Command::new(BIN)
        .args(["learn", "--state", path, "--trials", "3000"])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("the binary starts");
    // The first run holds the lock from before it writes the state.
    let started = Instant::now();
    while !state.exists() {
        assert!(
            started.elapsed() < Duration::from_secs(20),
            "no state written"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    refused(
        &["learn", "--state", path, "--trials", "3000"],
        2,
        &["is in use by another mintime learn", "locked.json.lock"],
    );
    let _ = first.kill();
    let _ = first.wait();
    // Killed: the system released its lock, and the state resumes.
    let (out, _) = run_within(
        &["learn", "--state", path, "--trials", "1", "--json"],
        Duration::from_secs(60),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let target = scratch("target.json");
    let link = scratch("link.json");
    let _ = std::fs::remove_file(&target);
    let _ = std::fs::remove_file(&link);
    std::os::unix::fs::symlink("target.json", &link).unwrap();
    let link_path = link.to_str().unwrap();
    let learn = |trials: &str| {
        run_within(
            &["learn", "--state", link_path, "--trials", trials],
            Duration::from_secs(60),
        )
        .0
    };
    assert!(learn("2").status.success());
    assert!(std::fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    assert!(target.is_file(), "the link's target holds the state");
    std::fs::set_permissions(&target, std::fs::Permissions::from_mode(0o600)).unwrap();
    assert!(learn("3").status.success());
    let mode = std::fs::metadata(&target).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o600, "permissions kept");
    assert!(std::fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    std::fs::set_permissions(&target, std::fs::Permissions::from_mode(0o444)).unwrap();
    let before = std::fs::read(&target).unwrap();
    refused(
        &["learn", "--state", link_path, "--trials", "4"],
        2,
        &["is read-only"],
    );
    assert_eq!(std::fs::read(&target).unwrap(), before, "left as it was");
    let mode = std::fs::metadata(&target).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o444);
}

#[test]
fn nothing_is_said_to_be_saved_without_a_state_file() {
    let line = refused(
        &[
            "learn",
            "--plant",
            "mock",
            "--faults",
            "disconnect=100",
            "--trials",
            "3",
        ],
        1,
        &[
            "trial 0 failed all 3 attempts",
            "nothing saved (no --state)",
        ],
    );
    assert!(!line.contains("state saved"), "{line}");
    let path = scratch("disconnect.json");
    let _ = std::fs::remove_file(&path);
    refused(
        &[
            "learn",
            "--plant",
            "mock",
            "--faults",
            "disconnect=100",
            "--trials",
            "3",
            "--state",
            path.to_str().unwrap(),
        ],
        1,
        &[
            "state saved to",
            "(trials recorded: 0)",
            "run the same command again",
        ],
    );
    assert!(path.is_file());
}

#[test]
fn the_plot_directory_is_checked_before_the_run_and_its_files_reported() {
    // A directory that cannot be created: under a regular file.
    let file = scratch("not-a-dir");
    std::fs::write(&file, b"").unwrap();
    let under = file.join("plots");
    refused(
        &[
            "learn",
            "--learner",
            "exact",
            "--plot",
            under.to_str().unwrap(),
        ],
        2,
        &["--plot", "cannot write figures there"],
    );
    let dir = scratch("plots");
    let (out, _) = run_within(
        &[
            "learn",
            "--learner",
            "exact",
            "--trials",
            "3",
            "--plot",
            dir.to_str().unwrap(),
        ],
        Duration::from_secs(120),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = stdout
        .lines()
        .find(|l| l.starts_with("figures written: "))
        .expect("the files written are reported");
    let files: Vec<&str> = line["figures written: ".len()..].split(", ").collect();
    assert_eq!(files.len(), 10, "{line}");
    for f in files {
        assert!(Path::new(f).is_file(), "{f} reported but missing");
    }
}

/// `--json`'s terminal errors: `terminal_error` is the ∞-norm at the top
/// level as in `history`, `terminal_error_l1` the 1-norm in both.
#[test]
fn json_norms_are_consistent() {
    let (out, _) = run_within(
        &["learn", "--learner", "exact", "--trials", "2", "--json"],
        Duration::from_secs(120),
    );
    assert!(out.status.success());
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let last = v["history"].as_array().unwrap().last().unwrap().clone();
    for key in ["terminal_error", "terminal_error_l1"] {
        assert_eq!(v[key], last[key], "{key}");
    }
    let (max, l1) = (
        v["terminal_error"].as_f64().unwrap(),
        v["terminal_error_l1"].as_f64().unwrap(),
    );
    assert!(max <= l1 && l1 <= 4.0 * max, "{max} {l1}");
    assert!(v.get("terminal_error_max").is_none());
}

/// Ctrl-C (SIGINT) and SIGTERM during `learn`: one line that says where
/// the state is and how to resume, exit 128 + signal, the state whole.
#[test]
fn an_interrupted_run_says_where_its_state_is() {
    for (signal, name) in [(libc_sigint(), "SIGINT"), (15, "SIGTERM")] {
        let path = scratch(&format!("interrupted-{name}.json"));
        let _ = std::fs::remove_file(&path);
        let mut child = Command::new(BIN)
            .args(["learn", "--trials", "3000", "--state"])
            .arg(&path)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // Until the state file holds a few trials.
        let started = Instant::now();
        let trials_saved = || {
            std::fs::read(&path)
                .ok()
                .and_then(|b| serde_json::from_slice::<Value>(&b).ok())
                .and_then(|v| v["learner"]["trial"].as_u64())
                .unwrap_or(0)
        };
        while trials_saved() < 3 {
            assert!(started.elapsed() < Duration::from_secs(60), "no progress");
            std::thread::sleep(Duration::from_millis(10));
        }
        let status = Command::new("kill")
            .args([format!("-{signal}"), child.id().to_string()])
            .status()
            .unwrap();
        assert!(status.success());
        let code = child.wait().unwrap().code();
        let mut stderr = String::new();
        child
            .stderr
            .take()
            .unwrap()
            .read_to_string(&mut stderr)
            .unwrap();
        assert_eq!(code, Some(128 + signal), "{name}: {stderr}");
        assert!(
            stderr.contains(&format!("interrupted by {name}"))
                && stderr.contains(&format!("saved to {}", path.display()))
                && stderr.contains("run the same command again to resume"),
            "{name}: {stderr}"
        );
        let saved: Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
        let trials = saved["learner"]["trial"].as_u64().unwrap();
        assert!(
            stderr.contains(&format!("(trials recorded: {trials})")),
            "{stderr} vs {trials}"
        );
    }
}

fn libc_sigint() -> i32 {
    2
}
