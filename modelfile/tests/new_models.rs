//! The models that exist only as files (`models/furuta.toml`,
//! `models/two-mass-drive.toml`, `models/van-der-pol.toml`): each file's
//! default solve reaches a verified optimum from its guess, and the exact
//! learner on its default experiment (`[learn] plant`) converges in at most
//! 10 trials to the plant's own verified optimum (tf within 0.05 %), the
//! measured terminal error at most 1e-9 (∞-norm). The complete examples of
//! `docs/model-files.md` are checked against the shipped files.
//!
//! `cargo test -p mintime-modelfile --release --test new_models -- --nocapture`

use std::time::Instant;

mod common;
use std::path::PathBuf;

use common::{learn, load, solve};
use mintime_core::registry::AnyModel;

/// The files, as `models/NAME.toml`.
const NEW_MODELS: &[&str] = &["furuta", "two-mass-drive", "van-der-pol"];

/// The most trials the exact learner may take.
const MAX_TRIALS: usize = 10;
/// The learned tf against the plant's optimum (relative): 0.05 %.
const TF_TOLERANCE: f64 = 5e-4;
/// The last trial's measured `‖x_m(tf) − xf‖∞`.
const TERMINAL_TOLERANCE: f64 = 1e-9;

fn count(lists: &[Vec<f64>]) -> usize {
    lists.iter().map(Vec::len).sum()
}

#[test]
fn every_new_model_solves_to_a_verified_optimum_from_its_guess() {
    for &name in NEW_MODELS {
        let model = load(name);
        assert_eq!(model.name(), name);
        assert!(!model.summary().is_empty(), "{name}: a summary");
        let values = model.values_with(&[]).unwrap();
        let start = Instant::now();
        let (tf, lists, verified) = solve(model, &values);
        let elapsed = start.elapsed();
        println!(
            "{name}: tf* {tf:.12} s, {} intervals {lists:?} ({:.3} s)",
            count(&lists),
            elapsed.as_secs_f64()
        );
        assert!(verified, "{name}: the default solve is not verified");
        assert!(tf.is_finite() && tf > 0.0, "{name}: tf {tf}");
        assert!(count(&lists) < 16, "{name}: {} intervals", count(&lists));
    }
}

#[test]
fn every_new_model_has_a_default_experiment_the_exact_learner_solves() {
    for &name in NEW_MODELS {
        let model = load(name);
        assert!(
            !model.plant_mismatch().is_empty(),
            "{name}: a [learn] plant"
        );
        let plant = model.plant_values().unwrap();
        let (tf_plant, lists, verified) = solve(model, &plant);
        println!(
            "{name}: plant {:?}: optimum {tf_plant:.12} s, {} intervals {lists:?}",
            model.plant_mismatch(),
            count(&lists)
        );
        assert!(verified, "{name}: the plant's own solve is not verified");
        let learned = learn(model);
        let gap = (learned.tf - tf_plant) / tf_plant;
        println!(
            "{name}: exact learner {} trials, tf {:.12} s ({:+.2e} relative to the plant's), terminal error {:.3e}",
            learned.trials, learned.tf, gap, learned.terminal_error
        );
        assert!(learned.converged, "{name}: the learner did not converge");
        assert!(
            learned.trials <= MAX_TRIALS,
            "{name}: {} trials",
            learned.trials
        );
        assert!(
            gap.abs() <= TF_TOLERANCE,
            "{name}: learned tf {} vs the plant's {tf_plant}",
            learned.tf
        );
        assert!(
            learned.terminal_error <= TERMINAL_TOLERANCE,
            "{name}: terminal error {}",
            learned.terminal_error
        );
    }
}

/// The complete examples of `docs/model-files.md` (its ```toml blocks that
/// begin with `format = 1`) load, and each is its shipped file: the same
/// name, table and default solve.
#[test]
fn the_documentation_examples_are_the_shipped_files() {
    let doc = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../docs/model-files.md");
    let text = std::fs::read_to_string(&doc).unwrap();
    let mut examples = Vec::new();
    let mut block: Option<String> = None;
    for line in text.lines() {
        match (&mut block, line.trim_end()) {
            (None, "```toml") => block = Some(String::new()),
            (Some(b), "```") => {
                if b.starts_with("format = 1") {
                    examples.push(std::mem::take(b));
                }
                block = None;
            }
            (Some(b), _) => {
                b.push_str(line);
                b.push('\n');
            }
            (None, _) => {}
        }
    }
    assert!(examples.len() >= 2, "{} complete examples", examples.len());
    for (k, example) in examples.iter().enumerate() {
        let entry = match mintime_modelfile::from_text(example, &format!("example {k}")) {
            Ok(entry) => entry,
            Err(e) => panic!("{e}"),
        };
        let name = entry.name();
        let shipped = load(name);
        let table = |m: &dyn AnyModel| -> Vec<(&str, f64)> {
            m.parameters().iter().map(|p| (p.name, p.nominal)).collect()
        };
        assert_eq!(table(entry), table(shipped), "{name}: the table");
        assert_eq!(entry.plant_mismatch(), shipped.plant_mismatch(), "{name}");
        let values = entry.values_with(&[]).unwrap();
        let (tf_doc, _, verified) = solve(entry, &values);
        let (tf_file, _, _) = solve(shipped, &values);
        assert!(verified, "{name}: the example's solve is not verified");
        assert!(
            (tf_doc - tf_file).abs() <= 1e-12 * tf_file,
            "{name}: tf {tf_doc} (documentation) vs {tf_file} (file)"
        );
        println!("docs/model-files.md example {k}: {name}, tf {tf_doc:.12} s");
    }
}
