//! Bounded work at the learner FMU's boundary (issue 14): a sample period
//! or a carried-in schedule that would need more samples than the learner
//! holds is refused by `fmi2ExitInitializationMode` in constant time, and
//! an absurd measurement gets the `IMPLAUSIBLE` status instead of an
//! update.
//!
//! Every case runs in a child process (this test binary again, running the
//! ignored test `child` with `MINTIME_FMU_CASE` set), so that an abort on a
//! huge allocation or a hang fails that case, not the suite: the parent
//! kills a child after [`DEADLINE`], and gives it [`ADDRESS_SPACE_KIB`] of
//! address space. The child times the FMI call itself and reports its peak
//! memory (`VmHWM`).

use std::io::Read;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use mintime_core::models::acrobot;
use mintime_fmu::export as ex;
use mintime_fmu::fmi2::*;
use mintime_fmu::instance::Logger;
use mintime_fmu::learner::{self as l, status, vr, LearnerFmu, Sched, SAMPLES};
use mintime_fmu::model::{Log, Model};
use mintime_fmu::variables::Type;

const CASE: &str = "MINTIME_FMU_CASE";
/// A child that has not finished by then has hung.
const DEADLINE: Duration = Duration::from_secs(20);
/// "Well under a second": what a refused or bounded call may take.
const FAST: Duration = Duration::from_millis(100);
/// Peak memory of a child (the test binary itself needs a few MiB).
const MEMORY_KIB: u64 = 64 * 1024;
/// The address space a child may reserve: beyond it an allocation fails.
const ADDRESS_SPACE_KIB: u64 = 4 * 1024 * 1024;

const NO_LOGGER: fmi2CallbackFunctions = fmi2CallbackFunctions {
    logger: None,
    allocateMemory: None,
    freeMemory: None,
    stepFinished: None,
    componentEnvironment: core::ptr::null_mut(),
};

/// The parameters of a case: Reals and Integers to set before
/// initialization.
type Setup = (Vec<(u32, f64)>, Vec<(u32, i32)>);

fn guess_tf() -> f64 {
    Sched::from_signed(&acrobot::paper_initial_guess())
        .unwrap()
        .normalized()
        .tf()
}

fn setup(case: &str) -> Setup {
    let period = |p: f64| (vec![(vr::SAMPLE_PERIOD, p)], vec![]);
    match case {
        "period_1e-7" => period(1e-7),
        "period_1e-8" => period(1e-8),
        "period_5e-324" => period(5e-324),
        "period_min_positive" => period(f64::MIN_POSITIVE),
        "schedule_-1e9" => (vec![(vr::SCHEDULE, -1e9)], vec![]),
        // The next_tf the old learner computed from x(tf) = [1e300, 0, 0, 0].
        "schedule_3e298" => (vec![(vr::SCHEDULE, 3e298)], vec![]),
        // 32 finite intervals whose sum overflows to tf = inf.
        "schedule_sum_inf" => (
            (0..32)
                .map(|i| (vr::SCHEDULE + i, if i % 2 == 0 { 1e308 } else { -1e308 }))
                .collect(),
            vec![(vr::N_INTERVALS, 32)],
        ),
        // Exactly SAMPLES samples (t = 0, 4094 multiples, tf) and one more.
        "fits" => period(guess_tf() / (SAMPLES as f64 - 1.0)),
        "one_over" => period(guess_tf() / (SAMPLES as f64 - 0.5)),
        // A trial that just fits (as "fits"), whose update lengthens it.
        "unrunnable_update" => period(guess_tf() / (SAMPLES as f64 - 1.0)),
        "implausible" | "nan" => (vec![], vec![]),
        _ => panic!("unknown case {case}"),
    }
}

struct Learner {
    c: fmi2Component,
}

impl Learner {
    fn new() -> Self {
        let guid = std::ffi::CString::new(LearnerFmu::info().guid()).unwrap();
        // SAFETY: NUL-terminated strings and a callback struct that outlive
        // the call.
        let c = unsafe {
            ex::instantiate::<LearnerFmu>(
                c"limits".as_ptr(),
                fmi2CoSimulation,
                guid.as_ptr(),
                c"".as_ptr(),
                &NO_LOGGER,
                0,
                0,
            )
        };
        assert!(!c.is_null());
        Self { c }
    }

    fn set_reals(&self, vrs: &[u32], values: &[f64]) -> fmi2Status {
        // SAFETY: `c` is live; both arrays hold vrs.len() elements.
        unsafe {
            ex::set::<LearnerFmu, _>(
                self.c,
                "fmi2SetReal",
                Type::Real,
                vrs.as_ptr(),
                vrs.len(),
                values.as_ptr(),
                ex::from_real,
            )
        }
    }

    fn set_integer(&self, vr: u32, value: i32) -> fmi2Status {
        // SAFETY: `c` is live; one element each.
        unsafe {
            ex::set::<LearnerFmu, _>(
                self.c,
                "fmi2SetInteger",
                Type::Integer,
                &vr,
                1,
                &value,
                ex::from_integer,
            )
        }
    }

    /// Reals and the status of the read.
    fn reals(&self, vrs: &[u32]) -> (Vec<f64>, fmi2Status) {
        let mut out = vec![0.0; vrs.len()];
        // SAFETY: `c` is live; both arrays hold vrs.len() elements.
        let s = unsafe {
            ex::get::<LearnerFmu, _>(
                self.c,
                "fmi2GetReal",
                Type::Real,
                vrs.as_ptr(),
                vrs.len(),
                out.as_mut_ptr(),
                ex::to_real,
            )
        };
        (out, s)
    }

    fn integer(&self, vr: u32) -> i32 {
        let mut out = 0;
        // SAFETY: `c` is live; one element each.
        let s = unsafe {
            ex::get::<LearnerFmu, _>(
                self.c,
                "fmi2GetInteger",
                Type::Integer,
                &vr,
                1,
                &mut out,
                ex::to_integer,
            )
        };
        assert!(s <= fmi2Warning, "fmi2GetInteger: {s}");
        out
    }

    fn done(&self) -> (bool, fmi2Status) {
        let mut out = 0;
        // SAFETY: `c` is live; one element each.
        let s = unsafe {
            ex::get::<LearnerFmu, _>(
                self.c,
                "fmi2GetBoolean",
                Type::Boolean,
                &vr::TRIAL_DONE,
                1,
                &mut out,
                ex::to_boolean,
            )
        };
        assert!(s <= fmi2Warning, "fmi2GetBoolean: {s}");
        (out != 0, s)
    }

    /// Sets the case's parameters and enters initialization mode.
    fn prepare(&self, (reals, integers): &Setup) {
        // SAFETY: `c` is live.
        assert_eq!(
            unsafe { ex::setup_experiment::<LearnerFmu>(self.c, 0, 0.0, 0.0, 0, 0.0) },
            fmi2OK
        );
        for (vr, v) in reals {
            assert_eq!(self.set_reals(&[*vr], &[*v]), fmi2OK);
        }
        for (vr, v) in integers {
            assert_eq!(self.set_integer(*vr, *v), fmi2OK);
        }
        // SAFETY: `c` is live.
        assert_eq!(
            unsafe { ex::enter_initialization_mode::<LearnerFmu>(self.c) },
            fmi2OK
        );
    }

    fn exit_initialization(&self) -> fmi2Status {
        // SAFETY: `c` is live.
        unsafe { ex::exit_initialization_mode::<LearnerFmu>(self.c) }
    }

    /// Runs the trial to `tf` with the measured state `x(t)` (no plant):
    /// the number of steps and the status of the first read at `tf` (the
    /// one that computes the update).
    fn run(&self, x: impl Fn(f64) -> [f64; 4]) -> (usize, fmi2Status) {
        let inputs: [u32; 4] = core::array::from_fn(|i| vr::INPUTS + i as u32);
        let mut t = 0.0;
        let mut steps = 0;
        loop {
            assert_eq!(self.set_reals(&inputs, &x(t)), fmi2OK);
            let (done, read) = self.done();
            if done {
                return (steps, read);
            }
            let (next, s) = self.reals(&[vr::NEXT_SAMPLE_TIME, vr::NEXT_SWITCH_TIME]);
            assert_eq!(s, fmi2OK);
            let to = next[0].min(next[1]);
            // SAFETY: `c` is live.
            assert_eq!(
                unsafe { ex::do_step::<LearnerFmu>(self.c, t, to - t, 1) },
                fmi2OK
            );
            t = to;
            steps += 1;
        }
    }
}

impl Drop for Learner {
    fn drop(&mut self) {
        // SAFETY: from instantiate, freed once.
        unsafe { ex::free_instance::<LearnerFmu>(self.c) }
    }
}

/// The reason `LearnerFmu::initialize` gives for the case's parameters
/// (what `fmi2ExitInitializationMode` logs after its name), or "" when it
/// starts.
fn reason(setup: &Setup) -> String {
    let info = LearnerFmu::info();
    let mut values = info.table.start_values();
    for (vr, v) in &setup.0 {
        values.set_real(*vr, *v);
    }
    for (vr, v) in &setup.1 {
        values.set_integer(*vr, *v);
    }
    let logger = Logger::new(None, c"reason", false);
    match LearnerFmu::initialize(&info, &mut values, 0.0, &Log::new(&logger)) {
        Ok(_) => String::new(),
        Err(e) => e,
    }
}

fn peak_kib() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("VmHWM:"))
                .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        })
        .unwrap_or(0)
}

/// What a child reports: `key=value` fields, one per line.
fn run_case(case: &str) -> Vec<(String, String)> {
    let s = setup(case);
    let learner = Learner::new();
    learner.prepare(&s);
    let started = Instant::now();
    let init = learner.exit_initialization();
    let init_time = started.elapsed();
    let mut out = vec![
        ("init".to_string(), init.to_string()),
        ("init_us".to_string(), init_time.as_micros().to_string()),
    ];
    if init == fmi2OK {
        let tf = guess_tf();
        let started = Instant::now();
        let (steps, read) = match case {
            // The plant did not move, then x(tf) = [1e300, 0, 0, 0].
            "implausible" => learner.run(|t| {
                if t < tf {
                    [0.0; 4]
                } else {
                    [1e300, 0.0, 0.0, 0.0]
                }
            }),
            "nan" => learner.run(|t| {
                if t < 1.0 {
                    [0.0; 4]
                } else {
                    [0.0, f64::NAN, 0.0, 0.0]
                }
            }),
            // A plausible x(tf) (-100 rad/s, within the bound of about 690)
            // for which the paper learner's update lengthens the schedule
            // (to 7.86 s) past what the period allows.
            "unrunnable_update" => learner.run(|t| {
                if t < tf {
                    [0.0; 4]
                } else {
                    [0.0, 0.0, -100.0, 0.0]
                }
            }),
            _ => learner.run(|_| [0.0; 4]),
        };
        let (reals, again) = learner.reals(&[vr::TF, vr::NEXT_TF, vr::TERMINAL_ERROR]);
        assert_eq!(
            again, fmi2OK,
            "a second read does not compute (nor warn) again"
        );
        out.extend([
            (
                "trial_us".to_string(),
                started.elapsed().as_micros().to_string(),
            ),
            ("steps".to_string(), steps.to_string()),
            ("read".to_string(), read.to_string()),
            ("tf".to_string(), reals[0].to_string()),
            ("next_tf".to_string(), reals[1].to_string()),
            ("terminal_error".to_string(), reals[2].to_string()),
            (
                "status".to_string(),
                learner.integer(vr::STATUS).to_string(),
            ),
            (
                "n_samples".to_string(),
                learner.integer(vr::N_SAMPLES).to_string(),
            ),
        ]);
    }
    out.push(("reason".to_string(), reason(&s)));
    out.push(("peak_kib".to_string(), peak_kib().to_string()));
    out
}

/// The child: runs the case named by `MINTIME_FMU_CASE` and prints its
/// report. Ignored: the parent runs it in a child process.
#[test]
#[ignore = "run by the other tests in a child process"]
fn child() {
    let case = std::env::var(CASE).expect("MINTIME_FMU_CASE names the case");
    println!();
    for (k, v) in run_case(&case) {
        println!("@{k}={v}");
    }
}

/// The report of `case`, run in a child process killed after [`DEADLINE`];
/// panics (fails the test) when the child hangs, aborts or fails.
fn isolated(case: &str) -> std::collections::HashMap<String, String> {
    // Through the shell for `ulimit -v`: a regression must not take the
    // machine's memory (the old learner grew a vector to 8 GiB and more).
    let mut child = Command::new("/bin/sh")
        .args([
            "-c",
            &format!("ulimit -v {ADDRESS_SPACE_KIB} && exec \"$0\" \"$@\""),
        ])
        .arg(std::env::current_exe().unwrap())
        .args([
            "child",
            "--exact",
            "--ignored",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CASE, case)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let started = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if started.elapsed() > DEADLINE {
            child.kill().unwrap();
            child.wait().unwrap();
            panic!("{case}: no answer after {DEADLINE:?} (a hang)");
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let (mut stdout, mut stderr) = (String::new(), String::new());
    child
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut stdout)
        .unwrap();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut stderr)
        .unwrap();
    assert!(
        status.success(),
        "{case}: the child failed ({status}): {stdout}{stderr}"
    );
    let report: std::collections::HashMap<_, _> = stdout
        .lines()
        .filter_map(|l| l.strip_prefix('@')?.split_once('='))
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    let peak: u64 = report["peak_kib"].parse().unwrap();
    assert!(
        peak < MEMORY_KIB,
        "{case}: peak memory {peak} KiB: {report:?}"
    );
    eprintln!("{case}: {report:?}");
    report
}

fn micros(report: &std::collections::HashMap<String, String>, key: &str) -> Duration {
    Duration::from_micros(report[key].parse().unwrap())
}

/// Refused by fmi2ExitInitializationMode, fast, with the limit named.
fn refused(case: &str, reason: &[&str]) {
    let r = isolated(case);
    assert_eq!(r["init"], fmi2Error.to_string(), "{case}: {r:?}");
    let took = micros(&r, "init_us");
    assert!(took < FAST, "{case}: refused after {took:?}");
    for part in reason {
        assert!(
            r["reason"].contains(part),
            "{case}: {:?} lacks {part:?}",
            r["reason"]
        );
    }
}

#[test]
fn a_sample_period_of_1e_7_is_refused_without_building_the_grid() {
    refused("period_1e-7", &["every 1e-7 s", "holds at most 4096"]);
}

#[test]
fn a_sample_period_of_1e_8_is_refused_without_an_8_gib_allocation() {
    refused("period_1e-8", &["every 1e-8 s", "holds at most 4096"]);
}

#[test]
fn subnormal_and_tiny_sample_periods_are_refused_without_a_hang() {
    refused("period_5e-324", &["every 5e-324 s", "holds at most 4096"]);
    refused("period_min_positive", &["holds at most 4096"]);
}

#[test]
fn a_huge_interval_is_refused() {
    refused(
        "schedule_-1e9",
        &["tf = 1.00000000747", "every 0.01 s", "holds at most 4096"],
    );
}

#[test]
fn a_carried_in_schedule_of_absurd_tf_is_refused() {
    refused("schedule_3e298", &["tf = 3e298 s", "holds at most 4096"]);
}

#[test]
fn intervals_that_add_up_to_infinity_are_refused() {
    refused("schedule_sum_inf", &["tf = inf", "finite final time"]);
}

#[test]
fn the_limit_is_exact_4096_samples_run_4097_do_not() {
    let r = isolated("fits");
    assert_eq!(r["init"], fmi2OK.to_string(), "{r:?}");
    assert_eq!(r["reason"], "");
    assert_eq!(r["n_samples"], SAMPLES.to_string(), "{r:?}");
    assert!(micros(&r, "init_us") < FAST, "{r:?}");
    refused("one_over", &["needs 4097 samples", "holds at most 4096"]);
}

#[test]
fn an_absurd_measurement_is_implausible_not_an_update() {
    let r = isolated("implausible");
    assert_eq!(r["init"], fmi2OK.to_string());
    assert_eq!(r["read"], fmi2Warning.to_string(), "{r:?}");
    assert_eq!(r["status"], status::IMPLAUSIBLE.to_string(), "{r:?}");
    // No update: next_… hold this trial's schedule, to run it again.
    assert_eq!(r["next_tf"], r["tf"], "{r:?}");
    assert_eq!(
        r["terminal_error"].parse::<f64>().unwrap(),
        1e300 - std::f64::consts::PI
    );
    assert!(micros(&r, "trial_us") < Duration::from_secs(1), "{r:?}");
    let r = isolated("nan");
    assert_eq!(r["status"], status::IMPLAUSIBLE.to_string(), "{r:?}");
    assert_eq!(r["next_tf"], r["tf"], "{r:?}");
}

#[test]
fn an_update_that_cannot_be_run_is_a_failure() {
    let r = isolated("unrunnable_update");
    assert_eq!(r["init"], fmi2OK.to_string(), "{r:?}");
    assert_eq!(r["status"], status::FAILED.to_string(), "{r:?}");
    assert_eq!(r["read"], fmi2Warning.to_string(), "{r:?}");
    assert_eq!(r["next_tf"], r["tf"], "{r:?}");
}

/// The bounds of the plausibility check, against the nominal swing-up.
#[test]
fn plausible_bounds_follow_the_energy_argument() {
    let model = acrobot::Acrobot::<f64>::new(acrobot::AcrobotParams::nominal()).unwrap();
    let (angle, rate) = l::plausible_bounds(&model, 7.8);
    // λ of the nominal mass matrix [[23/12, 1/2], [1/2, 1/2]].
    let (tr, det): (f64, f64) = (23.0 / 12.0 + 0.5, 23.0 / 24.0 - 0.25);
    let lambda = (tr - (tr * tr - 4.0 * det).sqrt()) / 2.0;
    assert!((rate - (10.0 * 3.0 * 7.8 / lambda + l::PLAUSIBILITY_SLACK)).abs() < 1e-9);
    assert!(
        (angle - (10.0 * 3.0 * 7.8 * 7.8 / (2.0 * lambda) + l::PLAUSIBILITY_SLACK)).abs() < 1e-9
    );
    assert!((600.0..800.0).contains(&rate) && (2000.0..3000.0).contains(&angle));
}
