//! `mintime`: parse, run, and on failure print one `error: …` line.

use std::process::ExitCode;

use clap::Parser;
use mintime_host::error::{clap_error_line, EXIT_USAGE};
use mintime_host::{Cli, CliError};

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => match clap_error_line(&e) {
            Some(line) => {
                eprintln!("error: {line}");
                return ExitCode::from(EXIT_USAGE);
            }
            // --help, --version: clap prints them (exit 0).
            None => e.exit(),
        },
    };
    match mintime_host::run(&cli, &mut std::io::stdout().lock()) {
        Ok(()) => ExitCode::SUCCESS,
        // The reader went away (`mintime … | head`): nothing left to say.
        Err(CliError::Io(e)) if e.kind() == std::io::ErrorKind::BrokenPipe => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
