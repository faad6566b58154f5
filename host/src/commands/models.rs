//! `mintime models`: the registry's models and parameters.

use std::io::Write;

use crate::cli::{ModelName, OutputArgs};
use crate::error::CliError;
use crate::models::describe;
use crate::output::{emit, human_models, ModelEntry, ModelList, ParamMap};

/// Lists every model.
pub fn run(args: &OutputArgs, out: &mut dyn Write) -> Result<(), CliError> {
    let entries: Vec<ModelEntry> = ModelName::ALL
        .iter()
        .map(|&name| {
            let (params, inputs) = describe(name);
            let states = match name {
                ModelName::Acrobot | ModelName::PlanarDoubleIntegrator => 4,
                ModelName::DoubleIntegrator | ModelName::HarmonicOscillator => 2,
            };
            ModelEntry {
                model: name.as_str(),
                states,
                inputs,
                params: ParamMap(params),
                paper_guess: name == ModelName::Acrobot,
            }
        })
        .collect();
    emit(out, args.json, &ModelList { models: entries }, human_models)
}
