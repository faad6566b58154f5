//! `mintime models`: the registry's models, their parameters with units
//! and defaults, and their default learning experiment's plant.

use std::io::Write;

use mintime_core::registry::{AnyModel, MODELS};

use crate::cli::ModelsArgs;
use crate::error::CliError;
use crate::output::{emit, human_models, ModelEntry, ModelList, ParameterEntry};

/// Lists every built-in model, or the model of `--file`.
pub fn run(args: &ModelsArgs, out: &mut dyn Write) -> Result<(), CliError> {
    let models: Vec<&'static dyn AnyModel> = match &args.file {
        Some(path) => vec![crate::models::load_file(path)?.0],
        None => MODELS.to_vec(),
    };
    let entries: Vec<ModelEntry> = models
        .iter()
        .map(|m| ModelEntry {
            model: m.name(),
            summary: m.summary(),
            states: m.states().len(),
            state_names: m.states().to_vec(),
            inputs: m.inputs(),
            params: m
                .parameters()
                .iter()
                .map(|p| ParameterEntry {
                    name: p.name,
                    unit: p.unit,
                    description: p.description,
                    default: p.nominal,
                    lower: p.lower,
                    lower_open: p.lower_open,
                    upper: p.upper,
                    role: p.role,
                })
                .collect(),
            plant_mismatch: m
                .plant_mismatch()
                .iter()
                .map(|(n, v)| (*n, *v))
                .collect::<Vec<_>>()
                .into(),
        })
        .collect();
    emit(
        out,
        args.output.json,
        &ModelList { models: entries },
        human_models,
    )
}
