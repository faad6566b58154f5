//! The std side of mintime: the `mintime` command line.
//!
//! - [`cli`]: argument types (clap derive) and their syntax checks;
//! - [`models`]: the core registry's models by name (`--model`, `--param`);
//! - [`commands`]: `solve`, `simulate`, `verify`, `models`, `learn`;
//! - [`learning`]: the resumable learning session and Table 1;
//! - [`link`]: learning against a board over a byte link (mock with faults,
//!   serial port, TCP to an emulated microcontroller);
//! - [`plot`]: the paper's figures as SVG and PNG;
//! - [`output`]: the reports, as one JSON object or a human summary;
//! - [`error`]: failures, rendered as one line, and their exit codes
//!   (2 for usage errors, 1 for runtime failures);
//! - [`number`]: number parsing shared by the arguments and the link specs.
//!
//! Layers, with no import cycles (`host/tests/layers.rs` checks them):
//! `error`, `number` → `output`, `plot` → `models` → `learning` → `link`
//! → `cli` → `commands`; each module imports only from the ones before it.

pub mod cli;
pub mod commands;
pub mod error;
pub mod learning;
pub mod link;
pub mod models;
pub mod number;
pub mod output;
pub mod plot;

use std::io::Write;

pub use cli::{Cli, Command};
pub use error::CliError;

/// Runs a parsed command line, writing its report to `out`.
pub fn run(cli: &Cli, out: &mut dyn Write) -> Result<(), CliError> {
    match &cli.command {
        Command::Solve(args) => commands::solve::run(args, out),
        Command::Simulate(args) => commands::simulate::run(args, out),
        Command::Verify(args) => commands::verify::run(args, out),
        Command::Models(args) => commands::models::run(args, out),
        Command::Learn(args) => commands::learn::run(args, out),
        Command::Plot(args) => commands::plot::run(args, out),
    }
}
