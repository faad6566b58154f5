//! The cold-start suite (issue 13): every case is solved from a cold guess
//! with `Settings::default()` through the PMP-verified entry point
//! `mintime_core::pmp::solve_verified` (default `PmpSettings`), and timed.
//!
//! `cargo run --release -p mintime-host --example suite -- [--repeats N]
//! [--json] [--only acrobot|oscillator|planar] [--fewer-swings-above-3]
//! [--planar-guess-scale F]` (or `bench/suite.sh`, same arguments).
//!
//! Families and cold guesses (one rule per family, never tuned per case):
//!
//! - `acrobot`: `m1 = m2 ∈ {1.0, …, 1.6}` × `u_max ∈ {1.5, …, 4}`, the rest
//!   nominal, `[0,0,0,0] → [π,0,0,0]`. The guess is the paper's
//!   `1.95 [−0.5, +1, −1, …, +1, −0.5] / u_max` with `11 + 2 max(0,
//!   round(2 (3 − u_max)))` full swings: two more per 0.5 N·m below 3, and
//!   no fewer above 3; the signs keep alternating, so at 3 N·m it is exactly
//!   `acrobot::paper_initial_guess()`. It depends on `u_max` only. Fewer
//!   swings above 3 do not make sense with durations that already scale as
//!   `1/u_max`: the guess's `tf = 1.95 (swings + 1) / u_max` tracks the
//!   minimum time, which falls about as `1/u_max` too, at a constant count;
//!   two fewer swings per 0.5 N·m would give 3.9 s at 4 N·m, shorter than
//!   the minimum time of every mass in the grid. `--fewer-swings-above-3`
//!   runs that variant (`11 + 2 round(2 (3 − u_max))`, at least 3).
//! - `oscillator` (`u_max = 1`): far starts that need at least 10
//!   switches. The guess is `⌈r/2⌉ + 1` alternating arcs of length π
//!   (`r = |x0|`: one half-turn moves the state at most `2 u_max` closer to
//!   the origin), the first one `u = −sgn x2` (`+sgn x1` on the axis): the
//!   sign that takes energy out. The reference `tf` is exact: the smallest
//!   `T` with `x0` in the set that reaches the origin in `T`, from that
//!   set's support function `h(φ, T) = ∫_{φ−T}^{φ} |sin w| dw` (closed
//!   form); it is checked against `oscillator_min_time_from_axis`, which
//!   only covers `0 < a ≤ 2`.
//! - `planar`: the two-input double integrator (`b = (1, 0.5)`) from a grid
//!   of starts to the origin; reference `tf` = the larger of the axes'
//!   `double_integrator_min_time`. The guess gives both inputs two equal
//!   arcs of `T/2`, first towards the origin (`−sgn p`), with
//!   `T = 1.2 maxᵢ (|vᵢ|/bᵢ + 2 √(|pᵢ|/bᵢ))`: without the factor it would
//!   be the exact answer from rest (`2 √(|p|/b)`), no cold guess.
//!   `--planar-guess-scale F` replaces the 1.2.
//!
//! `verified` is solve_verified's own success: converged and the PMP check
//! passed. `Solution::iterations` and `trajectory_passes` count the
//! returned search only, so solve_verified's loop is replayed once, untimed
//! (it is deterministic): `iterations` and `passes` sum every search it ran
//! (the PMP checks' own passes not included); `searches` lists them.
//! `terminal_error` is the solver's (against its own integration);
//! `terminal_error_indep` is recomputed outside it: by the exact flow for
//! the linear plants, by a 1e-13 re-simulation for the acrobot. The solve
//! time is the median of `--repeats` solves (default 3); a case whose first
//! solve takes over 5 s is not repeated.

use std::f64::consts::PI;
use std::time::Instant;

use mintime_core::integrate::{Integrator, Sensitivity, Tolerances};
use mintime_core::models::{
    acrobot, double_integrator_min_time, oscillator_min_time_from_axis, Acrobot, AcrobotParams,
    HarmonicOscillator, PlanarDoubleIntegrator,
};
use mintime_core::pmp::{check, solve_verified, PmpSettings};
use mintime_core::solver::{solve, Problem, Settings, Status};
use mintime_core::trajectory::simulate;
use mintime_core::{ControlAffine, Error, Schedule};
use nalgebra::SVector;
use serde_json::{json, Value};

/// Interval capacity of every schedule.
const K: usize = 32;
type S = Schedule<K>;

/// A case whose first solve takes longer than this (s) is not repeated.
const SLOW_CASE_S: f64 = 5.0;

fn median(v: &[f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// solve_verified's loop replayed (it is deterministic), untimed, for what
/// its result does not carry: every search's status, time, iterations and
/// trajectory passes, or the error that ended it.
fn replay<M, const N: usize, const R: usize>(
    problem: &Problem<'_, M, N>,
    guess: &S,
    settings: &Settings,
) -> Vec<Value>
where
    M: ControlAffine<f64, N, R>,
{
    let mut start = guess.clone();
    let mut searches = Vec::new();
    for search in 0..=settings.pmp_restarts {
        let sol = match solve::<M, N, R, K>(problem, &start, settings) {
            Ok(sol) => sol,
            Err(e) => {
                searches.push(
                    json!({"search": search, "stage": "solve", "error": e.to_string(),
                                     "start_intervals": start.len()}),
                );
                break;
            }
        };
        let mut rec = json!({
            "search": search,
            "start_intervals": start.len(),
            "status": sol.status.as_str(),
            "tf": sol.tf,
            "intervals": sol.schedule.len(),
            "terminal_error": sol.terminal_error,
            "projected_gradient": sol.projected_gradient,
            "iterations": sol.iterations,
            "passes": sol.trajectory_passes,
        });
        let report = match check::<M, N, R, K>(
            problem,
            &sol.schedule,
            settings,
            &PmpSettings::default(),
            &mut |_| {},
        ) {
            Ok(r) => r,
            Err(e) => {
                rec["stage"] = json!("check");
                rec["error"] = json!(e.to_string());
                searches.push(rec);
                break;
            }
        };
        rec["pmp_passed"] = json!(report.verified);
        rec["hamiltonian_max"] = json!(report.hamiltonian_max);
        rec["failed_verdicts"] = json!(report
            .verdicts
            .iter()
            .filter(|d| !(d.sign_consistent && d.crossing_ok))
            .count());
        searches.push(rec);
        if report.verified && sol.status == Status::Converged {
            break;
        }
        match report.restart {
            Some(next) => start = next,
            None => break,
        }
    }
    searches
}

/// A case to run.
struct Case<'a, M, const N: usize> {
    family: &'static str,
    name: String,
    params: Value,
    problem: Problem<'a, M, N>,
    guess: S,
    reference_tf: Option<f64>,
    reference_switches: Option<usize>,
}

/// Runs a case `repeats` times (once if it is slow) and records it;
/// `terminal` recomputes `‖x(tf) − xf‖∞` of a schedule independently.
fn run_case<M, const N: usize, const R: usize>(
    case: &Case<'_, M, N>,
    repeats: usize,
    terminal: &dyn Fn(&S) -> Result<f64, Error>,
) -> Value
where
    M: ControlAffine<f64, N, R>,
{
    let settings = Settings::default();
    let mut times = Vec::new();
    let mut run = None;
    for _ in 0..repeats.max(1) {
        let t = Instant::now();
        let r = solve_verified::<M, N, R, K>(
            &case.problem,
            &case.guess,
            &settings,
            &PmpSettings::default(),
            &mut |_| {},
        );
        times.push(t.elapsed().as_secs_f64());
        run = Some(r);
        if times[0] > SLOW_CASE_S {
            break;
        }
    }
    let run = run.expect("at least one repeat");
    let searches = replay::<M, N, R>(&case.problem, &case.guess, &settings);
    let passes: Option<f64> = searches.iter().map(|s| s["passes"].as_f64()).sum();
    let iterations: Option<f64> = searches.iter().map(|s| s["iterations"].as_f64()).sum();
    let mut rec = json!({
        "family": case.family,
        "case": case.name,
        "params": case.params,
        "guess_intervals": case.guess.len(),
        "guess_tf": case.guess.tf(),
        "reference_tf": case.reference_tf,
        "reference_switches": case.reference_switches,
        "solve_s": median(&times),
        "solve_s_samples": times,
        "iterations": iterations,
        "searches_run": searches.len(),
        "passes": passes,
        "searches": searches,
    });
    let o = rec.as_object_mut().expect("an object");
    match run {
        Err(e) => {
            o.insert("status".into(), json!("error"));
            o.insert("error".into(), json!(e.to_string()));
            o.insert("converged".into(), json!(false));
            o.insert("verified".into(), json!(false));
        }
        Ok(v) => {
            let sol = &v.solution;
            let converged = sol.status == Status::Converged;
            let indep = terminal(&sol.schedule);
            let signed: Vec<Vec<f64>> = (0..sol.schedule.inputs())
                .map(|j| sol.schedule.signed(j).collect())
                .collect();
            let switches: usize = (0..sol.schedule.inputs())
                .map(|j| sol.schedule.arcs_of(j).len().saturating_sub(1))
                .sum();
            o.insert("status".into(), json!(sol.status.as_str()));
            o.insert("converged".into(), json!(converged));
            o.insert("pmp_passed".into(), json!(v.report.verified));
            o.insert("verified".into(), json!(converged && v.report.verified));
            o.insert("tf".into(), json!(sol.tf));
            if let Some(r) = case.reference_tf {
                o.insert("tf_error".into(), json!((sol.tf - r).abs()));
            }
            o.insert("terminal_error".into(), json!(sol.terminal_error));
            match indep {
                Ok(e) => o.insert("terminal_error_indep".into(), json!(e)),
                Err(e) => o.insert("terminal_error_indep".into(), json!(e.to_string())),
            };
            o.insert("hamiltonian_max".into(), json!(v.report.hamiltonian_max));
            o.insert("iterations_last_search".into(), json!(sol.iterations));
            o.insert("passes_last_search".into(), json!(sol.trajectory_passes));
            o.insert("returned_search".into(), json!(v.restarts));
            o.insert("rejected_tf".into(), json!(v.rejected_tf.as_slice()));
            o.insert("switches".into(), json!(switches));
            o.insert("intervals".into(), json!(signed));
            let bad: Vec<Value> = v
                .report
                .verdicts
                .iter()
                .filter(|d| !(d.sign_consistent && d.crossing_ok))
                .map(|d| {
                    json!({"input": d.input, "index": d.index, "worst_sign": d.worst_sign,
                           "crossing_offset": d.crossing_offset})
                })
                .collect();
            o.insert("failed_verdicts".into(), json!(bad));
        }
    }
    rec
}

// ---------------------------------------------------------------- acrobot

/// Full swings of the cold acrobot guess: 11 at 3 N·m (the paper's), two
/// more per 0.5 N·m below; above, the same 11 (`fewer`: two fewer per
/// 0.5 N·m, at least 3).
fn acrobot_swings(u_max: f64, fewer: bool) -> usize {
    if !fewer {
        return acrobot::swing_up_swings(u_max);
    }
    let steps = ((3.0 - u_max) / 0.5).round() as i64;
    (11 + 2 * steps).max(3) as usize
}

/// The paper's guess formula generalised (`acrobot::swing_up_guess`).
fn acrobot_guess(u_max: f64, fewer: bool) -> S {
    acrobot::swing_up_guess(u_max, acrobot_swings(u_max, fewer)).expect("a valid guess")
}

fn acrobot_family(repeats: usize, fewer: bool, out: &mut Vec<Value>) {
    // The rule reproduces the paper's guess at its torque.
    let paper = S::from_signed(&acrobot::paper_initial_guess()).expect("the paper's guess");
    assert_eq!(acrobot_guess(3.0, fewer), paper, "the guess rule at 3 N·m");
    let tight = Tolerances {
        rtol: 1e-13,
        atol: 1e-13,
        ..Tolerances::default()
    };
    for mi in 0..7 {
        let m = 1.0 + 0.1 * mi as f64;
        for ui in 0..6 {
            let u_max = 1.5 + 0.5 * ui as f64;
            let params = AcrobotParams {
                m1: m,
                m2: m,
                u_max,
                ..AcrobotParams::nominal()
            };
            let model = Acrobot::<f64>::new(params).expect("valid parameters");
            let case = Case {
                family: "acrobot",
                name: format!("m={m:.1} u_max={u_max:.1}"),
                params: json!({"m1": m, "m2": m, "u_max": u_max,
                               "guess_swings": acrobot_swings(u_max, fewer)}),
                problem: Problem {
                    model: &model,
                    x0: acrobot::x0(),
                    xf: acrobot::xf(),
                },
                guess: acrobot_guess(u_max, fewer),
                reference_tf: None,
                reference_switches: None,
            };
            let terminal = |s: &S| -> Result<f64, Error> {
                let mut integ = Integrator::new(tight, Sensitivity::DiscreteMap)?;
                let x = simulate::<_, 4, 1, K>(&model, &acrobot::x0(), s, &mut integ)?;
                Ok((x - acrobot::xf::<f64>()).amax())
            };
            out.push(run_case::<_, 4, 1>(&case, repeats, &terminal));
        }
    }
}

// ------------------------------------------------------------- oscillator

/// `∫_0^w |sin s| ds` (any real `w`).
fn abs_sin_integral(w: f64) -> f64 {
    let k = (w / PI).floor();
    2.0 * k + (1.0 - (w - k * PI).cos())
}

/// `min_φ h(φ, T) − (cos φ, sin φ)·x0` and its minimiser: `x0` reaches the
/// origin in time `T` (`|u| ≤ 1`) iff this is `≥ 0`. `h(φ, T)` is the
/// support function of `{−∫_0^T e^{−As} b u ds}`, and `(cos φ, sin φ)ᵀ
/// e^{−As} b = sin(φ − s)`.
fn oscillator_margin(t: f64, x0: [f64; 2]) -> (f64, f64) {
    let f = |p: f64| {
        abs_sin_integral(p) - abs_sin_integral(p - t) - (p.cos() * x0[0] + p.sin() * x0[1])
    };
    let n = 1440;
    let step = 2.0 * PI / n as f64;
    let mut best = (f64::INFINITY, 0.0);
    for i in 0..n {
        let p = step * i as f64;
        let v = f(p);
        if v < best.0 {
            best = (v, p);
        }
    }
    // Golden section in the bracket around the best grid point.
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let (mut a, mut b) = (best.1 - step, best.1 + step);
    for _ in 0..80 {
        let c = b - g * (b - a);
        let d = a + g * (b - a);
        if f(c) < f(d) {
            b = d;
        } else {
            a = c;
        }
    }
    let p = 0.5 * (a + b);
    (f(p).min(best.0), p)
}

/// Exact minimum time from `x0` to the origin (`|u| ≤ 1`) and the number of
/// switches of the optimal input `sgn sin(φ* − s)`, by bisection on `T`.
fn oscillator_reference(x0: [f64; 2]) -> (f64, usize) {
    let r = x0[0].hypot(x0[1]);
    let (mut lo, mut hi) = (0.0, PI * (r / 2.0 + 2.0));
    while oscillator_margin(hi, x0).0 < 0.0 {
        hi *= 2.0;
    }
    for _ in 0..64 {
        let mid = 0.5 * (lo + hi);
        if oscillator_margin(mid, x0).0 >= 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let (_, phi) = oscillator_margin(hi, x0);
    let switches = (phi / PI).floor() - ((phi - hi) / PI).floor();
    (hi, switches as usize)
}

/// `x(tf)` of a schedule by the exact flow of each arc (a clockwise turn
/// about `(u, 0)`).
fn oscillator_flow(x0: [f64; 2], s: &S) -> [f64; 2] {
    let [mut x1, mut x2] = x0;
    for arc in s.arcs() {
        let u = arc.level.sign();
        let (sn, cs) = arc.duration.sin_cos();
        let (z1, z2) = (x1 - u, x2);
        x1 = u + z1 * cs + z2 * sn;
        x2 = -z1 * sn + z2 * cs;
    }
    [x1, x2]
}

/// The generic cold guess: `⌈r/2⌉ + 1` alternating arcs of π, the first
/// one taking energy out.
fn oscillator_guess(x0: [f64; 2]) -> S {
    let r = x0[0].hypot(x0[1]);
    let n = (r / 2.0).ceil() as usize + 1;
    let first = if x0[1] != 0.0 {
        -x0[1].signum()
    } else {
        x0[0].signum()
    };
    let signed: Vec<f64> = (0..n)
        .map(|k| if k % 2 == 0 { first * PI } else { -first * PI })
        .collect();
    S::from_signed(&signed).expect("a valid guess")
}

/// The reference against the model file's closed form, where that exists.
fn oscillator_reference_check() -> Value {
    let mut worst: f64 = 0.0;
    for a in [0.25, 0.5, 1.0, 1.5, 1.9] {
        let [s1, s2] = oscillator_min_time_from_axis(a).expect("0 < a ≤ 2");
        worst = worst.max((oscillator_reference([a, 0.0]).0 - (s2 - s1)).abs());
    }
    json!({"starts": [0.25, 0.5, 1.0, 1.5, 1.9], "max_abs_diff_vs_closed_form": worst,
           "closed_form_beyond_2": oscillator_min_time_from_axis(19.0)})
}

fn oscillator_family(repeats: usize, out: &mut Vec<Value>) {
    let model = HarmonicOscillator::<f64>::new(1.0).expect("valid bound");
    let mut starts: Vec<(String, [f64; 2])> = Vec::new();
    // On the axis at odd a: 10, 12, …, 18 switches (even a lies on the
    // switching curve, a degenerate first arc of length 0).
    for a in [19.0, 23.0, 27.0, 31.0, 35.0] {
        starts.push((format!("axis a={a}"), [a, 0.0]));
    }
    // Off the axis: 10 to 15 switches.
    for (r, deg) in [
        (21.0, 20.0),
        (21.0, 200.0),
        (22.0, 40.0),
        (22.0, 130.0),
        (22.0, 220.0),
        (22.0, 310.0),
        (25.0, 100.0),
        (25.0, 280.0),
        (26.0, 75.0),
        (26.0, 160.0),
        (29.0, 60.0),
        (29.0, 235.0),
        (30.0, 250.0),
        (30.0, 345.0),
    ] {
        let t: f64 = f64::to_radians(deg);
        starts.push((format!("r={r} at {deg}°"), [r * t.cos(), r * t.sin()]));
    }
    for (name, x0) in starts {
        let (tf, switches) = oscillator_reference(x0);
        assert!(switches >= 10, "{name}: a far start needs ≥ 10 switches");
        let case = Case {
            family: "oscillator",
            name,
            params: json!({"x0": x0, "u_max": 1.0}),
            problem: Problem {
                model: &model,
                x0: SVector::<f64, 2>::from(x0),
                xf: SVector::<f64, 2>::zeros(),
            },
            guess: oscillator_guess(x0),
            reference_tf: Some(tf),
            reference_switches: Some(switches),
        };
        let terminal = |s: &S| -> Result<f64, Error> {
            let [a, b] = oscillator_flow(x0, s);
            Ok(a.abs().max(b.abs()))
        };
        out.push(run_case::<_, 2, 1>(&case, repeats, &terminal));
    }
}

// ----------------------------------------------------------------- planar

/// `x(tf)` of one axis by the exact flow.
fn di_flow(p: f64, v: f64, b: f64, arcs: &[mintime_core::schedule::Arc]) -> [f64; 2] {
    let (mut p, mut v) = (p, v);
    for arc in arcs {
        let (u, t) = (arc.level.sign() * b, arc.duration);
        p += v * t + 0.5 * u * t * t;
        v += u * t;
    }
    [p, v]
}

fn planar_family(repeats: usize, scale: f64, out: &mut Vec<Value>) {
    let b = [1.0, 0.5];
    let model = PlanarDoubleIntegrator::<f64>::new(b[0], b[1]).expect("valid bounds");
    for p1 in [-2.0, 1.0, 3.0] {
        for v1 in [-1.0, 0.0, 0.5] {
            for p2 in [-1.0, 2.0] {
                for v2 in [0.0, 1.0] {
                    let x0 = [p1, v1, p2, v2];
                    let axes = [[p1, v1], [p2, v2]];
                    let reference = axes
                        .iter()
                        .zip(b)
                        .map(|(x, bi)| double_integrator_min_time(*x, bi).0)
                        .fold(0.0, f64::max);
                    let t = axes
                        .iter()
                        .zip(b)
                        .map(|(x, bi)| x[1].abs() / bi + 2.0 * (x[0].abs() / bi).sqrt())
                        .fold(0.0, f64::max)
                        * scale;
                    let first = |x: &[f64; 2]| {
                        if x[0] != 0.0 {
                            -x[0].signum()
                        } else {
                            -x[1].signum()
                        }
                    };
                    let g: Vec<[f64; 2]> = axes
                        .iter()
                        .map(|x| [first(x) * t / 2.0, -first(x) * t / 2.0])
                        .collect();
                    let case = Case {
                        family: "planar",
                        name: format!("x0=[{p1}, {v1}, {p2}, {v2}]"),
                        params: json!({"x0": x0, "b": b}),
                        problem: Problem {
                            model: &model,
                            x0: SVector::<f64, 4>::from(x0),
                            xf: SVector::<f64, 4>::zeros(),
                        },
                        guess: S::from_signed_inputs(&[&g[0], &g[1]]).expect("a valid guess"),
                        reference_tf: Some(reference),
                        reference_switches: None,
                    };
                    let terminal = |s: &S| -> Result<f64, Error> {
                        let a = di_flow(p1, v1, b[0], s.arcs_of(0));
                        let c = di_flow(p2, v2, b[1], s.arcs_of(1));
                        let duration_gap = (s.tf_of(1) - s.tf_of(0)).abs();
                        Ok([a[0], a[1], c[0], c[1]]
                            .iter()
                            .fold(duration_gap, |m, v| m.max(v.abs())))
                    };
                    out.push(run_case::<_, 4, 2>(&case, repeats, &terminal));
                }
            }
        }
    }
}

// ---------------------------------------------------------------- summary

fn summary(cases: &[&Value]) -> Value {
    let n = cases.len();
    let count = |key: &str| cases.iter().filter(|c| c[key] == json!(true)).count();
    let nums = |key: &str| -> Vec<f64> { cases.iter().filter_map(|c| c[key].as_f64()).collect() };
    let converged = count("converged");
    let verified = count("verified");
    let times = nums("solve_s");
    let passes = nums("passes");
    let iterations = nums("iterations");
    let tf_err = nums("tf_error");
    let tf_err_verified: Vec<f64> = cases
        .iter()
        .filter(|c| c["verified"] == json!(true))
        .filter_map(|c| c["tf_error"].as_f64())
        .collect();
    let indep: Vec<f64> = cases
        .iter()
        .filter(|c| c["converged"] == json!(true))
        .filter_map(|c| c["terminal_error_indep"].as_f64())
        .collect();
    let share = |k: usize| {
        if n == 0 {
            f64::NAN
        } else {
            k as f64 / n as f64
        }
    };
    let max = |v: &[f64]| v.iter().copied().fold(f64::NAN, f64::max);
    json!({
        "cases": n,
        "converged": converged,
        "verified": verified,
        "errors": cases.iter().filter(|c| c["status"] == json!("error")).count(),
        "share_converged": share(converged),
        "share_verified": share(verified),
        "median_solve_s": median(&times),
        "max_solve_s": max(&times),
        "total_solve_s": times.iter().sum::<f64>(),
        "median_passes": median(&passes),
        "max_passes": max(&passes),
        "median_iterations": median(&iterations),
        "max_iterations": max(&iterations),
        "with_reference": tf_err.len(),
        "median_tf_error": median(&tf_err),
        "max_tf_error": max(&tf_err),
        "max_tf_error_verified": max(&tf_err_verified),
        "max_terminal_error_indep_converged": max(&indep),
    })
}

fn fmt_opt(v: &Value, prec: usize) -> String {
    match v.as_f64() {
        Some(x) if v.is_f64() => format!("{x:.prec$}"),
        Some(x) => format!("{x}"),
        None => "-".into(),
    }
}

fn fmt_sci(v: &Value) -> String {
    v.as_f64().map_or("-".into(), |x| format!("{x:.1e}"))
}

fn print_table(cases: &[Value], families: &[(&str, Value)], overall: &Value, wall: f64) {
    println!(
        "{:<10} {:<20} {:<15} {:>3} {:>10} {:>10} {:>8} {:>8} {:>8} {:>3} {:>5} {:>6} {:>4} {:>9}",
        "family",
        "case",
        "status",
        "ver",
        "tf",
        "ref tf",
        "|Δtf|",
        "term err",
        "indep",
        "sw",
        "iter",
        "passes",
        "srch",
        "solve ms"
    );
    for c in cases {
        println!(
            "{:<10} {:<20} {:<15} {:>3} {:>10} {:>10} {:>8} {:>8} {:>8} {:>3} {:>5} {:>6} {:>4} {:>9.1}",
            c["family"].as_str().unwrap_or(""),
            c["case"].as_str().unwrap_or(""),
            c["status"].as_str().unwrap_or(""),
            if c["verified"] == json!(true) {
                "yes"
            } else {
                "NO"
            },
            fmt_opt(&c["tf"], 6),
            fmt_opt(&c["reference_tf"], 6),
            fmt_sci(&c["tf_error"]),
            fmt_sci(&c["terminal_error"]),
            fmt_sci(&c["terminal_error_indep"]),
            fmt_opt(&c["switches"], 0),
            fmt_opt(&c["iterations"], 0),
            fmt_opt(&c["passes"], 0),
            fmt_opt(&c["searches_run"], 0),
            c["solve_s"].as_f64().unwrap_or(f64::NAN) * 1e3,
        );
        if let Some(e) = c["error"].as_str() {
            println!("    error: {e}");
        }
    }
    println!();
    println!(
        "{:<10} {:>5} {:>10} {:>10} {:>10} {:>9} {:>9} {:>9} {:>10} {:>10}",
        "family",
        "cases",
        "converged",
        "verified",
        "median ms",
        "max ms",
        "med pass",
        "max pass",
        "max |Δtf|",
        "(verified)"
    );
    let mut rows: Vec<(&str, &Value)> = families.iter().map(|(k, v)| (*k, v)).collect();
    rows.push(("overall", overall));
    for (name, s) in rows {
        println!(
            "{:<10} {:>5} {:>10} {:>10} {:>10.1} {:>9.1} {:>9} {:>9} {:>10} {:>10}",
            name,
            s["cases"],
            format!(
                "{:.1} %",
                100.0 * s["share_converged"].as_f64().unwrap_or(f64::NAN)
            ),
            format!(
                "{:.1} %",
                100.0 * s["share_verified"].as_f64().unwrap_or(f64::NAN)
            ),
            s["median_solve_s"].as_f64().unwrap_or(f64::NAN) * 1e3,
            s["max_solve_s"].as_f64().unwrap_or(f64::NAN) * 1e3,
            fmt_opt(&s["median_passes"], 1),
            fmt_opt(&s["max_passes"], 0),
            fmt_sci(&s["max_tf_error"]),
            fmt_sci(&s["max_tf_error_verified"]),
        );
    }
    let failed: Vec<&Value> = cases
        .iter()
        .filter(|c| c["verified"] != json!(true))
        .collect();
    println!();
    if failed.is_empty() {
        println!("every case converged and was verified");
    } else {
        println!("not verified ({}):", failed.len());
        for c in failed {
            println!(
                "  {} {}: {}{}",
                c["family"].as_str().unwrap_or(""),
                c["case"].as_str().unwrap_or(""),
                c["status"].as_str().unwrap_or(""),
                match c["error"].as_str() {
                    Some(e) => format!(" ({e})"),
                    None => format!(
                        ", PMP check {}, ‖e‖∞ {}, max|H| {}",
                        if c["pmp_passed"] == json!(true) {
                            "passed"
                        } else {
                            "failed"
                        },
                        fmt_sci(&c["terminal_error"]),
                        fmt_sci(&c["hamiltonian_max"])
                    ),
                }
            );
            for r in c["searches"].as_array().into_iter().flatten() {
                match r["error"].as_str() {
                    Some(e) => println!(
                        "      search {} ({} intervals in): {} error: {e}",
                        r["search"],
                        r["start_intervals"],
                        r["stage"].as_str().unwrap_or("")
                    ),
                    None => println!(
                        "      search {} ({} intervals in): {} tf {} ‖e‖∞ {} {} intervals, PMP {}",
                        r["search"],
                        r["start_intervals"],
                        r["status"].as_str().unwrap_or(""),
                        fmt_opt(&r["tf"], 6),
                        fmt_sci(&r["terminal_error"]),
                        r["intervals"],
                        if r["pmp_passed"] == json!(true) {
                            "passed"
                        } else {
                            "failed"
                        }
                    ),
                }
            }
        }
    }
    println!("wall time {wall:.1} s");
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut repeats = 3;
    let mut as_json = false;
    let mut only: Option<String> = None;
    let mut fewer = false;
    let mut planar_scale = 1.2;
    let mut i = 0;
    while i < args.len() {
        match args[i].as_str() {
            "--json" => as_json = true,
            "--fewer-swings-above-3" => fewer = true,
            "--planar-guess-scale" => {
                i += 1;
                planar_scale = match args.get(i).and_then(|v| v.parse::<f64>().ok()) {
                    Some(f) if f.is_finite() && f > 0.0 => f,
                    _ => {
                        eprintln!("--planar-guess-scale needs a positive number");
                        std::process::exit(2);
                    }
                };
            }
            "--repeats" => {
                i += 1;
                repeats = match args.get(i).and_then(|v| v.parse().ok()) {
                    Some(n) if n > 0 => n,
                    _ => {
                        eprintln!("--repeats needs a positive integer");
                        std::process::exit(2);
                    }
                };
            }
            "--only" => {
                i += 1;
                only = args.get(i).cloned();
                if !matches!(only.as_deref(), Some("acrobot" | "oscillator" | "planar")) {
                    eprintln!("--only takes acrobot, oscillator or planar");
                    std::process::exit(2);
                }
            }
            "-h" | "--help" => {
                println!(
                    "suite [--repeats N (default 3)] [--json] [--only acrobot|oscillator|planar] \
                     [--fewer-swings-above-3] [--planar-guess-scale F (default 1.2)]"
                );
                return;
            }
            other => {
                eprintln!("unknown argument {other}");
                std::process::exit(2);
            }
        }
        i += 1;
    }
    let wants = |f: &str| only.as_deref().is_none_or(|o| o == f);
    let start = Instant::now();
    let mut cases = Vec::new();
    if wants("acrobot") {
        acrobot_family(repeats, fewer, &mut cases);
    }
    if wants("oscillator") {
        oscillator_family(repeats, &mut cases);
    }
    if wants("planar") {
        planar_family(repeats, planar_scale, &mut cases);
    }
    let wall = start.elapsed().as_secs_f64();
    let mut families = Vec::new();
    for f in ["acrobot", "oscillator", "planar"] {
        let of: Vec<&Value> = cases.iter().filter(|c| c["family"] == json!(f)).collect();
        if !of.is_empty() {
            families.push((f, summary(&of)));
        }
    }
    let overall = summary(&cases.iter().collect::<Vec<_>>());
    if as_json {
        let fam: serde_json::Map<String, Value> = families
            .iter()
            .map(|(k, v)| (k.to_string(), v.clone()))
            .collect();
        println!(
            "{}",
            json!({
                "repeats": repeats,
                "acrobot_guess_rule": if fewer { "fewer swings above 3 N·m" } else { "11 swings from 3 N·m up" },
                "planar_guess_scale": planar_scale,
                "settings": Settings::default(),
                "pmp_settings": PmpSettings::default(),
                "wall_s": wall,
                "families": fam,
                "overall": overall,
                "oscillator_reference_check": oscillator_reference_check(),
                "cases": cases,
            })
        );
    } else {
        print_table(&cases, &families, &overall, wall);
        println!(
            "oscillator reference vs oscillator_min_time_from_axis (0 < a ≤ 2): max |Δ| {:.1e}",
            oscillator_reference_check()["max_abs_diff_vs_closed_form"]
                .as_f64()
                .unwrap_or(f64::NAN)
        );
    }
}
