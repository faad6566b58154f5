//! `mintime models`: the registry's models, their parameters with units
//! and defaults, and their default learning experiment's plant.

use std::io::Write;

use mintime_core::registry::MODELS;

use crate::cli::OutputArgs;
use crate::error::CliError;
use crate::output::{emit, human_models, ModelEntry, ModelList, ParameterEntry};

/// Lists every model.
pub fn run(args: &OutputArgs, out: &mut dyn Write) -> Result<(), CliError> {
    let entries: Vec<ModelEntry> = MODELS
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
    emit(out, args.json, &ModelList { models: entries }, human_models)
}
