//! The command line's failures and their exit codes.

use std::fmt;

/// Exit code of a usage error (clap's convention).
pub const EXIT_USAGE: u8 = 2;
/// Exit code of a runtime failure.
pub const EXIT_FAILURE: u8 = 1;

/// Why a command failed. Every variant renders as one line.
#[derive(Debug)]
pub enum CliError {
    /// The arguments are well-formed but do not fit together or the model
    /// (an unknown parameter name, a wrong number of interval lists).
    Usage(String),
    /// The core refused the problem or failed while solving it.
    Core {
        /// What was being done.
        context: &'static str,
        /// The core's error.
        source: mintime_core::Error,
    },
    /// Writing the output failed.
    Io(std::io::Error),
    /// The JSON encoder failed.
    Json(serde_json::Error),
    /// A learning session failed (state file, failed trials).
    State(String),
}

impl CliError {
    /// The process exit code.
    pub fn exit_code(&self) -> u8 {
        match self {
            // A task with nothing to do comes from the arguments (the
            // model's values, a model file), whichever call found it.
            CliError::Usage(_)
            | CliError::Core {
                source: mintime_core::Error::NothingToDo,
                ..
            } => EXIT_USAGE,
            _ => EXIT_FAILURE,
        }
    }

    /// A core error caused by the arguments: a usage error naming them.
    pub fn usage(context: &'static str) -> impl FnOnce(mintime_core::Error) -> Self {
        move |source| CliError::Usage(format!("{context}: {source}"))
    }

    /// Wraps a core error with its context.
    pub fn core(context: &'static str) -> impl FnOnce(mintime_core::Error) -> Self {
        move |source| CliError::Core { context, source }
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let text = match self {
            CliError::Usage(message) => message.clone(),
            CliError::Core { context, source } => format!("{context}: {source}"),
            CliError::Io(e) => format!("writing output: {e}"),
            CliError::Json(e) => format!("encoding JSON: {e}"),
            CliError::State(message) => message.clone(),
        };
        // One line, whatever the parts contain.
        f.write_str(&text.replace(['\n', '\r'], " "))
    }
}

impl std::error::Error for CliError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            CliError::Core { source, .. } => Some(source),
            CliError::Io(e) => Some(e),
            CliError::Json(e) => Some(e),
            CliError::Usage(_) | CliError::State(_) => None,
        }
    }
}

impl From<std::io::Error> for CliError {
    fn from(e: std::io::Error) -> Self {
        CliError::Io(e)
    }
}

impl From<serde_json::Error> for CliError {
    fn from(e: serde_json::Error) -> Self {
        CliError::Json(e)
    }
}

/// Every subcommand, from the command-line definition itself:
/// `solve, simulate, …, or plot`.
pub fn subcommand_list() -> String {
    use clap::CommandFactory;
    let names: Vec<String> = crate::Cli::command()
        .get_subcommands()
        .map(|c| c.get_name().to_string())
        .filter(|n| n != "help")
        .collect();
    match names.split_last() {
        Some((last, rest)) if !rest.is_empty() => format!("{} or {last}", rest.join(", ")),
        Some((last, _)) => last.clone(),
        None => String::new(),
    }
}

/// Renders a clap error as one line (without the `error:` prefix); help
/// and version requests come back as `None` (clap prints them itself).
pub fn clap_error_line(error: &clap::Error) -> Option<String> {
    use clap::error::ErrorKind;
    match error.kind() {
        ErrorKind::DisplayHelp | ErrorKind::DisplayVersion => return None,
        ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand | ErrorKind::MissingSubcommand => {
            return Some(format!(
                "a subcommand is required: {} (see 'mintime --help')",
                subcommand_list()
            ))
        }
        _ => {}
    }
    // The message and its indented continuation lines (required arguments,
    // possible values), up to the first blank line or the usage line.
    let rendered = error.to_string();
    let mut parts: Vec<&str> = Vec::new();
    for line in rendered.lines().map(str::trim) {
        if line.is_empty() && !parts.is_empty()
            || line.starts_with("Usage:")
            || line.starts_with("For more")
        {
            break;
        }
        if !line.is_empty() {
            parts.push(line);
        }
    }
    let joined = parts.join(" ");
    let first = if joined.is_empty() {
        "invalid arguments"
    } else {
        joined.as_str()
    };
    let first = first.strip_prefix("error:").map_or(first, str::trim);
    Some(format!("{first} (see 'mintime --help')"))
}
