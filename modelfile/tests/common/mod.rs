//! What the model-file tests share: the shipped files, the verified solve
//! and exact learning on a default experiment, through the erased
//! `AnyModel` as every front end uses a model.

#![allow(dead_code)] // each test file uses its part

use std::path::PathBuf;

use mintime_core::learn::LearnSettings;
use mintime_core::limits::SAMPLES;
use mintime_core::registry::{AnyModel, LearnerKind, Sampling};
use mintime_core::solver::Settings;

/// `models/NAME.toml`.
pub fn file(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../models")
        .join(format!("{name}.toml"))
}

/// Every shipped model file (`models/*.toml`), loaded, by name.
pub fn shipped() -> Vec<(PathBuf, &'static dyn AnyModel)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models");
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|entry| entry.unwrap().path())
        .filter(|path| path.extension().is_some_and(|e| e == "toml"))
        .collect();
    paths.sort();
    paths
        .into_iter()
        .map(|path| match mintime_modelfile::load(&path) {
            Ok(entry) => (path, entry as &dyn AnyModel),
            Err(e) => panic!("{e}"),
        })
        .collect()
}

pub fn load(name: &str) -> &'static dyn AnyModel {
    match mintime_modelfile::load(&file(name)) {
        Ok(entry) => entry,
        Err(e) => panic!("{e}"),
    }
}

/// The verified solve at `values` from the file's guess: (tf, the signed
/// intervals per input, verified).
pub fn solve(model: &dyn AnyModel, values: &[f64]) -> (f64, Vec<Vec<f64>>, bool) {
    let (x0, xf) = model.task(values).unwrap();
    let solved = model
        .solve_verified(
            values,
            &x0,
            &xf,
            &model.guess(values).unwrap(),
            &Settings::default(),
        )
        .unwrap();
    let s = solved.schedule;
    let lists = (0..s.inputs()).map(|j| s.signed(j).collect()).collect();
    (s.tf(), lists, solved.verified)
}

/// What the exact learner did on the default experiment.
pub struct Learned {
    pub trials: usize,
    pub tf: f64,
    pub converged: bool,
    /// The last trial's measured terminal error (∞-norm).
    pub terminal_error: f64,
}

/// Exact learning on the default experiment's plant, from the file's
/// guess, at most 30 trials.
pub fn learn(model: &dyn AnyModel) -> Learned {
    let learner = LearnerKind::Exact;
    let values = model.values_with(&[]).unwrap();
    let plant = model.plant_values().unwrap();
    let (x0, xf) = model.task(&values).unwrap();
    let settings = LearnSettings::default();
    let boundary = (x0.as_slice(), xf.as_slice());
    let guess = model.guess(&values).unwrap();
    let mut state = model
        .learn_start(learner, &values, boundary, &guess, &settings)
        .unwrap();
    let (mut times, mut states) = (vec![0.0; SAMPLES], vec![0.0; SAMPLES * x0.len()]);
    let mut terminal_error = f64::INFINITY;
    for trial in 0..30 {
        let schedule = model
            .learn_next(learner, &values, boundary, &settings, &state)
            .unwrap();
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
            .unwrap();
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
            .unwrap();
        terminal_error = outcome.terminal_error;
        if outcome.converged {
            break;
        }
    }
    Learned {
        trials: state.trial,
        tf: state.schedule.normalized().tf(),
        converged: state.converged,
        terminal_error,
    }
}
