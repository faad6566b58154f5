//! mintime's side of the peer benchmark (`bench/compare.sh`): the acrobot
//! minimum-time solve on the paper's actual plant from the paper's cold
//! 13-interval guess, timed over repeats, plus scaling figures. Prints one
//! JSON object.
//!
//! `cargo run --release -p mintime-host --example bench -- [--repeats N]`

use std::time::Instant;

use mintime_core::integrate::Method;
use mintime_core::learn::{
    exact::ExactLearner, paper::PaperLearner, LearnSettings, Learner, Measurement, Plant,
    SimulatedPlant,
};
use mintime_core::models::{acrobot, Acrobot, AcrobotParams};
use mintime_core::solver::{solve, Problem, Settings, Solution};
use mintime_core::Schedule;
use serde_json::{json, Value};

type S = Schedule<32>;

fn stats(mut v: Vec<f64>) -> Value {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let median = if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    };
    json!({"median": median, "min": v[0], "max": v[n - 1], "samples": v})
}

fn timed_solve(
    problem: &Problem<'_, Acrobot<f64>, 4>,
    guess: &S,
    settings: &Settings,
    repeats: usize,
) -> (Solution<4, 32>, Vec<f64>, Vec<f64>) {
    let mut times = Vec::new();
    let mut setups = Vec::new();
    let mut last = None;
    for _ in 0..repeats {
        let t0 = Instant::now();
        let model = Acrobot::<f64>::new(AcrobotParams::paper_plant()).unwrap();
        let p = Problem {
            model: &model,
            ..*problem
        };
        let g = guess.clone();
        setups.push(t0.elapsed().as_secs_f64());
        let t1 = Instant::now();
        let sol = solve::<_, 4, 1, 32>(&p, &g, settings).unwrap();
        times.push(t1.elapsed().as_secs_f64());
        last = Some(sol);
    }
    (last.unwrap(), times, setups)
}

fn record(name: &str, sol: &Solution<4, 32>, times: Vec<f64>, setups: Vec<f64>) -> Value {
    json!({
        "method": name,
        "status": sol.status.as_str(),
        "tf": sol.tf,
        "intervals": sol.schedule.signed(0).collect::<Vec<_>>(),
        "terminal_error_self": sol.terminal_error,
        "iterations": sol.iterations,
        "trajectory_passes": sol.trajectory_passes,
        "solve_s": stats(times),
        "setup_s": stats(setups),
    })
}

fn main() {
    let mut repeats = 5;
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--repeats") {
        repeats = args.get(i + 1).and_then(|v| v.parse().ok()).unwrap_or(5);
    }
    let model = Acrobot::<f64>::new(AcrobotParams::paper_plant()).unwrap();
    let problem = Problem {
        model: &model,
        x0: acrobot::x0(),
        xf: acrobot::xf(),
    };
    let guess = S::from_signed(&acrobot::paper_initial_guess()).unwrap();

    let mut methods = Vec::new();
    let mut tight = Settings::default();
    tight.tolerances.rtol = 1e-12;
    tight.tolerances.atol = 1e-12;
    let mut fifth_order = Settings::default();
    fifth_order.tolerances.method = Method::Dopri5;
    let mut fifth_order_tight = fifth_order;
    fifth_order_tight.tolerances.rtol = 1e-12;
    fifth_order_tight.tolerances.atol = 1e-12;
    for (name, settings) in [
        (
            "mintime default (Newton, DOP853, rtol 1e-11)",
            Settings::default(),
        ),
        ("mintime Newton, DOP853, rtol 1e-12", tight),
        ("mintime Newton, Dopri5, rtol 1e-11", fifth_order),
        ("mintime Newton, Dopri5, rtol 1e-12", fifth_order_tight),
        ("mintime paper gains", Settings::paper()),
    ] {
        let (sol, times, setups) = timed_solve(&problem, &guess, &settings, repeats);
        methods.push(record(name, &sol, times, setups));
    }

    // Scaling with the integrator tolerance.
    let mut tolerance = Vec::new();
    for tol in [1e-8, 1e-9, 1e-10, 1e-11, 1e-12] {
        let mut settings = Settings::default();
        settings.tolerances.rtol = tol;
        settings.tolerances.atol = tol;
        let (sol, times, _) = timed_solve(&problem, &guess, &settings, repeats);
        tolerance.push(json!({"tol": tol, "tf": sol.tf, "status": sol.status.as_str(), "iterations": sol.iterations, "passes": sol.trajectory_passes, "solve_s": stats(times)}));
    }

    // Scaling with the number of intervals: weaker motors need more swings.
    let mut intervals = Vec::new();
    for u_max in [3.0, 2.5, 2.0, 1.5] {
        let params = AcrobotParams {
            u_max,
            ..AcrobotParams::paper_plant()
        };
        let weak = Acrobot::<f64>::new(params).unwrap();
        let p = Problem {
            model: &weak,
            x0: acrobot::x0(),
            xf: acrobot::xf(),
        };
        // The paper's guess formula, with two more swings per step down
        // in torque.
        let g = acrobot::swing_up_guess::<32>(u_max, acrobot::swing_up_swings(u_max)).unwrap();
        let mut times = Vec::new();
        let mut last = None;
        for _ in 0..repeats.min(3) {
            let t = Instant::now();
            let sol = solve::<_, 4, 1, 32>(&p, &g, &Settings::default());
            times.push(t.elapsed().as_secs_f64());
            last = Some(sol);
        }
        match last.unwrap() {
            Ok(sol) => intervals.push(json!({"u_max": u_max, "initial_intervals": g.len(), "intervals": sol.schedule.len(), "tf": sol.tf, "status": sol.status.as_str(), "iterations": sol.iterations, "passes": sol.trajectory_passes, "solve_s": stats(times)})),
            Err(e) => intervals.push(json!({"u_max": u_max, "error": e.to_string()})),
        }
    }

    // One learning trial: the plant run and the update.
    let nominal = Acrobot::<f64>::new(AcrobotParams::nominal()).unwrap();
    let mut plant = SimulatedPlant::<_, 4, 1>::new(model, acrobot::x0(), 0.01, 0.0, 1).unwrap();
    let mut m = Box::new(Measurement::<4, 4096>::new());
    let mut trial = Vec::new();
    for kind in ["paper", "exact"] {
        let (mut run, mut update) = (Vec::new(), Vec::new());
        for _ in 0..repeats {
            let settings = LearnSettings::default();
            let t = Instant::now();
            plant.run(0, &guess, &mut m).unwrap();
            run.push(t.elapsed().as_secs_f64());
            let t = Instant::now();
            if kind == "paper" {
                let l =
                    PaperLearner::<_, 4, 1>::new(&nominal, acrobot::x0(), acrobot::xf(), settings)
                        .unwrap();
                let mut state = l.start(&guess).unwrap();
                l.record(&mut state, &m).unwrap();
            } else {
                let l = ExactLearner::<_, 4, 1, 5>::new(
                    &nominal,
                    acrobot::x0(),
                    acrobot::xf(),
                    settings,
                )
                .unwrap();
                let mut state = l.start(&guess).unwrap();
                l.record(&mut state, &m).unwrap();
            }
            update.push(t.elapsed().as_secs_f64());
        }
        trial.push(json!({"learner": kind, "plant_run_s": stats(run), "update_s": stats(update)}));
    }
    println!(
        "{}",
        json!({"repeats": repeats, "methods": methods, "tolerance": tolerance, "intervals": intervals, "learning_trial": trial})
    );
}
