//! The core's side of the per-model FMU tests (`fmu/python/tests/
//! test_registry.py`), for every registry model, through the registry's
//! erased interface only.
//!
//! ```text
//! cargo run -p mintime-fmu --release --example registry -- models [--period P]
//! cargo run -p mintime-fmu --release --example registry -- learn MODEL [--trials N]
//! ```
//!
//! `models` prints one JSON array: per model its name, FMU identifiers
//! (`plant`, `learner`), state and input variable names, the default
//! guess (signed intervals per input), the input bounds, `x0`, `xf`, the
//! documented plant mismatch, and the core's simulation of the guess on the
//! nominal model ([`AnyModel::simulate`]: the simulated plant, sampled every
//! `P` s, default 0.01): `times`, `states` (one row per sample).
//!
//! `learn MODEL` prints one JSON object: the exact learner on the model's
//! default experiment (model nominal, plant with the documented mismatch,
//! 0.01 s, no noise), as `core/tests/registry.rs` runs it: `trials`,
//! `converged`, `learned_tf`, `terminal_error`.

use mintime_core::learn::LearnSettings;
use mintime_core::limits::SAMPLES;
use mintime_core::registry::{find, AnyModel, LearnerKind, Sampling, MODELS};
use mintime_fmu::tables;
use serde_json::{json, Value};

fn model_json(model: &dyn AnyModel, period: f64) -> Result<Value, String> {
    let e = |e: mintime_core::Error| format!("{}: {e}", model.name());
    let values = model.values_with(&[]).map_err(e)?;
    let (x0, xf) = model.task(&values).map_err(e)?;
    let guess = model.guess(&values).map_err(e)?.normalized();
    let (lo, hi) = model.input_bounds(&values).map_err(e)?;
    let n = x0.len();
    let mut times = vec![0.0; SAMPLES];
    let mut states = vec![0.0; SAMPLES * n];
    let k = model
        .simulate(
            &values,
            &x0,
            &guess,
            Sampling::new(period, 0.0, 1),
            0,
            &mut times,
            &mut states,
        )
        .map_err(e)?;
    let rows: Vec<&[f64]> = states[..k * n].chunks(n).collect();
    Ok(json!({
        "name": model.name(),
        "plant": tables::plant_identifier(model),
        "learner": tables::learner_identifier(model),
        "states": tables::states(model).into_iter().map(|s| s.name).collect::<Vec<_>>(),
        "inputs": tables::input_names(model),
        "guess": (0..model.inputs()).map(|j| guess.signed(j).collect::<Vec<_>>()).collect::<Vec<_>>(),
        "tf": guess.tf(),
        "lower": lo.to_vec(),
        "upper": hi.to_vec(),
        "x0": x0.to_vec(),
        "xf": xf.to_vec(),
        "plant_mismatch": model.plant_mismatch().iter().map(|(n, v)| (n.to_string(), json!(v))).collect::<serde_json::Map<String, Value>>(),
        "period": period,
        "times": &times[..k],
        "samples": rows,
    }))
}

fn learn(model: &dyn AnyModel, limit: usize) -> Result<Value, String> {
    let e = |e: mintime_core::Error| format!("{}: {e}", model.name());
    let learner = LearnerKind::Exact;
    let values = model.values_with(&[]).map_err(e)?;
    let plant = model.plant_values().map_err(e)?;
    let (x0, xf) = model.task(&values).map_err(e)?;
    let settings = LearnSettings::default();
    let guess = model.guess(&values).map_err(e)?;
    let boundary = (x0.as_slice(), xf.as_slice());
    let mut state = model
        .learn_start(learner, &values, boundary, &guess, &settings)
        .map_err(e)?;
    let mut times = vec![0.0; SAMPLES];
    let mut states = vec![0.0; SAMPLES * x0.len()];
    let mut last = None;
    for trial in 0..limit {
        let schedule = model
            .learn_next(learner, &values, boundary, &settings, &state)
            .map_err(e)?;
        let n = model
            .simulate(
                &plant,
                &x0,
                &schedule,
                Sampling::new(0.01, 0.0, 1),
                trial,
                &mut times,
                &mut states,
            )
            .map_err(e)?;
        let outcome = model
            .learn_record(
                learner,
                &values,
                boundary,
                &settings,
                &mut state,
                &times[..n],
                &states[..n * x0.len()],
            )
            .map_err(e)?;
        last = Some(outcome);
        if outcome.converged {
            break;
        }
    }
    let last = last.ok_or("no trial")?;
    Ok(json!({
        "model": model.name(),
        "trials": state.trial,
        "converged": state.converged,
        "learned_tf": state.schedule.normalized().tf(),
        "terminal_error": last.terminal_error,
    }))
}

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let option = |name: &str, default: f64| -> Result<f64, String> {
        match args.iter().position(|a| a == name) {
            Some(i) => args
                .get(i + 1)
                .and_then(|v| v.parse().ok())
                .ok_or(format!("{name} needs a number")),
            None => Ok(default),
        }
    };
    match args.first().map(String::as_str) {
        Some("models") => {
            let period = option("--period", 0.01)?;
            let all = MODELS
                .iter()
                .map(|m| model_json(*m, period))
                .collect::<Result<Vec<_>, _>>()?;
            println!("{}", Value::Array(all));
        }
        Some("learn") => {
            let name = args.get(1).ok_or("learn needs a model name")?;
            let model = find(name).ok_or(format!("no registry model {name}"))?;
            let limit = option("--trials", 10.0)? as usize;
            println!("{}", learn(model, limit)?);
        }
        _ => return Err("usage: registry models [--period P] | learn MODEL [--trials N]".into()),
    }
    Ok(())
}
