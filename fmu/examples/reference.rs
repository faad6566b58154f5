//! The reference the FMU-driven learning loop is compared with: the core's
//! learner on the core's simulated plant, in the host's experiment (paper
//! guess, nominal model, plant `m1 = m2 = 1.4`, sample period 0.01 s,
//! gains 0.05/0.0125, noise-free), trial after trial until converged.
//!
//! ```text
//! cargo run -p mintime-fmu --release --example reference -- exact|paper [--trials N] [--period P] [--m1 M] [--m2 M]
//! ```
//!
//! Prints one JSON object: `learner`, `learned_tf`, `trials`, `converged`,
//! `intervals`, `wall_time_s`.

use std::time::Instant;

use mintime_core::learn::exact::ExactLearner;
use mintime_core::learn::paper::PaperLearner;
use mintime_core::learn::{
    JacobianSource, LearnSettings, Learner, LearnerState, Measurement, Plant, SimulatedPlant,
};
use mintime_core::models::acrobot::{self, Acrobot, AcrobotParams};
use mintime_core::Schedule;

type Sched = Schedule<32>;
type Meas = Measurement<4, 4096>;

fn learn<L: Learner<4, 32>>(
    learner: &L,
    state: &mut LearnerState<32>,
    plant: &mut SimulatedPlant<Acrobot<f64>, 4, 1>,
    limit: usize,
) -> Result<usize, String> {
    let mut m = Box::new(Meas::new());
    for trial in 0..limit {
        plant
            .run(trial, &learner.next_schedule(state), &mut m)
            .map_err(|e| format!("trial {trial}: plant: {e}"))?;
        let outcome = learner
            .record(state, &m)
            .map_err(|e| format!("trial {trial}: {e}"))?;
        if outcome.converged {
            return Ok(trial + 1);
        }
    }
    Ok(limit)
}

fn main() -> Result<(), String> {
    let mut args = std::env::args().skip(1);
    let kind = args.next().unwrap_or_else(|| "exact".into());
    let mut limit = None;
    let mut period = 0.01;
    let mut plant_params = AcrobotParams::paper_plant();
    while let Some(a) = args.next() {
        let mut value = || -> Result<f64, String> {
            args.next()
                .and_then(|v| v.parse().ok())
                .ok_or(format!("{a} needs a number"))
        };
        match a.as_str() {
            "--trials" => limit = Some(value()? as usize),
            "--period" => period = value()?,
            "--m1" => plant_params.m1 = value()?,
            "--m2" => plant_params.m2 = value()?,
            _ => return Err(format!("unknown argument {a}")),
        }
    }
    let started = Instant::now();
    let model = Acrobot::<f64>::new(AcrobotParams::nominal()).map_err(|e| e.to_string())?;
    let plant_model = Acrobot::<f64>::new(plant_params).map_err(|e| e.to_string())?;
    let mut plant = SimulatedPlant::<_, 4, 1>::new(plant_model, acrobot::x0(), period, 0.0, 1)
        .map_err(|e| e.to_string())?;
    let initial = Sched::from_signed(&acrobot::paper_initial_guess()).map_err(|e| e.to_string())?;
    let settings = LearnSettings {
        gains: (0.05, 0.0125),
        jacobian: JacobianSource::Model,
        ..LearnSettings::default()
    };
    let (x0, xf) = (acrobot::x0(), acrobot::xf());
    let (trials, converged, learned) = match kind.as_str() {
        "exact" => {
            let l = ExactLearner::<_, 4, 1, 5>::new(&model, x0, xf, settings)
                .map_err(|e| e.to_string())?;
            let mut state = l.start(&initial).map_err(|e| e.to_string())?;
            let n = learn(&l, &mut state, &mut plant, limit.unwrap_or(100))?;
            (n, state.converged, l.next_schedule(&state))
        }
        "paper" => {
            let l = PaperLearner::<_, 4, 1>::new(&model, x0, xf, settings)
                .map_err(|e| e.to_string())?;
            let mut state = l.start(&initial).map_err(|e| e.to_string())?;
            let n = learn(&l, &mut state, &mut plant, limit.unwrap_or(5000))?;
            (n, state.converged, l.next_schedule(&state))
        }
        other => return Err(format!("unknown learner {other} (exact or paper)")),
    };
    let report = serde_json::json!({
        "learner": kind,
        "learned_tf": learned.tf(),
        "trials": trials,
        "converged": converged,
        "intervals": learned.signed(0).collect::<Vec<f64>>(),
        "wall_time_s": started.elapsed().as_secs_f64(),
    });
    println!("{report}");
    Ok(())
}
