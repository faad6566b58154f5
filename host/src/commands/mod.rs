//! The subcommands. Each builds its model with [`crate::models::load`],
//! runs the core generically over the model's dimensions (see
//! [`crate::models::visit`]) and hands a report to [`crate::output`].

pub mod learn;
pub mod models;
pub mod plot;
pub mod simulate;
pub mod solve;
pub mod verify;

use mintime_core::integrate::Sensitivity;
use mintime_core::solver::Settings;

use crate::cli::{IntegratorArgs, SensitivityArg};

/// Applies `--rtol`, `--atol` and `--sensitivity` to `settings`.
pub(crate) fn apply_integrator(settings: &mut Settings, args: &IntegratorArgs) {
    if let Some(rtol) = args.rtol {
        settings.tolerances.rtol = rtol;
    }
    if let Some(atol) = args.atol {
        settings.tolerances.atol = atol;
    }
    settings.sensitivity = match args.sensitivity {
        SensitivityArg::Variational => Sensitivity::Variational,
        SensitivityArg::DiscreteMap => Sensitivity::DiscreteMap,
    };
}

/// `‖a − b‖∞`.
pub(crate) fn max_norm_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}
