//! Argument types of the `mintime` command line (clap derive).
//!
//! Syntax is checked here, by clap value parsers, so that a malformed
//! `--param` or interval list is a usage error (exit code 2). Whether a
//! parameter name belongs to the chosen model, and whether a schedule fits
//! the model and the capacity, is checked once the model is known.

use clap::{Args, Parser, Subcommand, ValueEnum};

/// Minimum-time bang-bang control after Sadegh & Driessen.
#[derive(Debug, Parser)]
#[command(name = "mintime", version)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Search for the minimum-time schedule and check it against Pontryagin.
    Solve(SolveArgs),
    /// Run a signed schedule from x0 and print the terminal state.
    Simulate(ScheduleArgs),
    /// The Pontryagin report (λ(0), H, switching-function verdicts) of a schedule.
    Verify(ScheduleArgs),
    /// List the models and their parameters (with defaults).
    Models(ModelsArgs),
    /// Learn a model's minimum-time schedule with the plant in the loop
    /// (eq. 12; by default the paper's acrobot swing-up), and print the
    /// paper's Table 1 beside ours.
    Learn(LearnArgs),
    /// Write the paper's figures (switching function, joint angles, torque;
    /// learning curve from a state file) as SVG and PNG.
    Plot(PlotArgs),
}

/// `mintime plot`.
#[derive(Clone, Debug, Args)]
pub struct PlotArgs {
    /// The model of `--schedule`.
    #[command(flatten)]
    pub model: ModelArgs,
    /// Signed intervals to plot (`LIST` or `LIST;LIST`).
    #[arg(long, value_parser = parse_lists, allow_hyphen_values = true, conflicts_with = "state")]
    pub schedule: Option<SignedLists>,
    /// A learning state file: plots its learning curve and learned schedule,
    /// on the plant the state records (so no `--model`, `--model-file` or
    /// `--param` with it).
    #[arg(long, value_name = "FILE", conflicts_with_all = ["model", "model_file", "params"])]
    pub state: Option<std::path::PathBuf>,
    /// Output directory.
    #[arg(long, value_name = "DIR", default_value = "plots")]
    pub out: std::path::PathBuf,
    /// Integrator settings.
    #[command(flatten)]
    pub integrator: IntegratorArgs,
    /// `--json`: the files written, as one object.
    #[command(flatten)]
    pub output: OutputArgs,
}

/// `--learner`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum LearnerArg {
    /// The paper's update (12): feasible on the plant, optimal for the model.
    Paper,
    /// Identify the parameters from each trial and re-solve: the plant's optimum.
    Exact,
}

/// `--jacobian` (paper learner).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum JacobianArg {
    /// The model's Jacobian along the measured trajectory.
    Model,
    /// Forward differences over perturbation trials on the plant.
    Perturbation,
}

/// `mintime learn`.
#[derive(Clone, Debug, Args)]
pub struct LearnArgs {
    /// Which model (`mintime models` lists them); each has a default
    /// experiment: the model nominal, the plant with a documented mismatch.
    #[arg(long, default_value = "acrobot", value_parser = parse_registered_model)]
    pub model: String,
    /// The model from a model file instead (`docs/model-files.md`); its
    /// `[learn] plant` is the default experiment's plant.
    #[arg(long, value_name = "PATH", conflicts_with = "model")]
    pub model_file: Option<std::path::PathBuf>,
    /// The simulated plant from another model file with the same states
    /// and inputs (a plant that differs from the model in structure, not
    /// only in parameter values); its nominal values, changed by
    /// `--plant-param`.
    #[arg(long, value_name = "PATH")]
    pub plant_file: Option<std::path::PathBuf>,
    /// Set a model parameter (repeatable); default: the model's nominal
    /// values.
    #[arg(long = "model-param", value_name = "NAME=VALUE", value_parser = parse_param)]
    pub model_params: Vec<Param>,
    /// Set a simulated plant parameter (repeatable); default: the model's
    /// documented mismatch (the acrobot's m1 = m2 = 1.4).
    #[arg(long = "plant-param", value_name = "NAME=VALUE", value_parser = parse_param)]
    pub plant_params: Vec<Param>,
    /// Which learner.
    #[arg(long, value_enum, default_value_t = LearnerArg::Paper)]
    pub learner: LearnerArg,
    /// Trials at most (resumed ones included; at least 1).
    #[arg(
        long,
        default_value_t = 3000,
        allow_hyphen_values = true,
        value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..)
    )]
    pub trials: usize,
    /// Standard deviation of the measurement noise on every sampled state
    /// (≥ 0).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true, value_parser = parse_non_negative)]
    pub noise: f64,
    /// Seed of the measurement noise (0 … 2⁶⁴ − 1).
    #[arg(long, default_value_t = 1, allow_hyphen_values = true)]
    pub seed: u64,
    /// Time constant of a first-order lag of the simulated plant's
    /// actuators (s, ≥ 0): the plant sees the schedule's input filtered, an
    /// effect no model has.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true, value_parser = parse_non_negative)]
    pub plant_lag: f64,
    /// Sample period of the measurement (s); a trial holds at most 4096
    /// samples.
    #[arg(long, default_value_t = 0.01, allow_hyphen_values = true, value_parser = parse_positive)]
    pub period: f64,
    /// Gain k_r of the paper learner [default: 0.05].
    #[arg(long, allow_hyphen_values = true, value_parser = parse_finite)]
    pub kr: Option<f64>,
    /// Gain k_n of the paper learner [default: 0.0125].
    #[arg(long, allow_hyphen_values = true, value_parser = parse_finite)]
    pub kn: Option<f64>,
    /// Where the paper learner's Jacobian comes from [default: model].
    #[arg(long, value_enum)]
    pub jacobian: Option<JacobianArg>,
    /// Perturbation of one interval for `--jacobian perturbation`, in
    /// (0, 1] s [default: 1e-6].
    #[arg(long, allow_hyphen_values = true, value_parser = parse_positive)]
    pub perturbation: Option<f64>,
    /// Converged once the terminal error (∞-norm) is at most this [default:
    /// 1e-9; 1e-5 on `qemu`, whose `f32` plant measures to a few 1e-6; set
    /// it for a board over `serial:` or `tcp:` whose measurements floor
    /// higher].
    #[arg(long, allow_hyphen_values = true, value_parser = parse_positive)]
    pub terminal_tol: Option<f64>,
    /// Attempts per trial (at least 1) before the run stops.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..))]
    pub retries: u32,
    /// Save the learning state here after every trial, and resume from it.
    #[arg(long, value_name = "FILE")]
    pub state: Option<std::path::PathBuf>,
    /// Write the figures (learning curve, Fig. 2–4) into this directory.
    #[arg(long, value_name = "DIR")]
    pub plot: Option<std::path::PathBuf>,
    /// Where trials run: `sim` (in-process simulation), `mock` (a simulated
    /// board over an in-process byte link, see `--faults`; the built-in
    /// acrobot in f64), `virtual` (the firmware's real-time tasks over the
    /// same link: the acrobot or a model file's plant in f32),
    /// `serial:PATH[,BAUD]` (a board on a serial port, 115200 baud by
    /// default), `tcp:HOST:PORT` (an emulated board listening) or
    /// `qemu[:IMAGE]` (starts the firmware under qemu-system-arm with its
    /// UART on a loopback TCP socket, and shuts it down after; guest time
    /// tied to instructions, idle time skipped) or `qemu-realtime[:IMAGE]`
    /// (the same, guest time tracking the wall clock).
    #[arg(long, value_name = "SPEC", default_value = "sim")]
    pub plant: crate::link::PlantSpec,
    /// Faults of the mock link, seeded by `--seed`: `none` or e.g.
    /// `flip=0.01,drop=0.05,dup=0.02,delay=0.02,disconnect=1` (flip, drop,
    /// dup, delay: per frame; byteflip, lose: per byte; disconnect: a count).
    #[arg(long, value_name = "SPEC", default_value = "none")]
    pub faults: crate::link::Faults,
    /// `--json`.
    #[command(flatten)]
    pub output: OutputArgs,
}

pub use crate::models::{Param, SignedLists};

/// The `--initial` guess.
#[derive(Clone, Debug, PartialEq)]
pub enum Initial {
    /// The model's default guess (the paper's 13-interval one for the acrobot).
    Paper,
    /// Explicit signed intervals.
    List(SignedLists),
}

/// `--gains`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Gains {
    /// `Settings::default()`: feasibility step plus null-space Newton step.
    Default,
    /// `Settings::paper()`: eq. (8) with k_r = 0.05, k_n = 0.0125.
    Paper,
}

/// `--sensitivity`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SensitivityArg {
    /// The variational equation (10).
    Variational,
    /// The derivative of the discrete step map (14).
    DiscreteMap,
}

/// `mintime models`.
#[derive(Clone, Debug, Args)]
pub struct ModelsArgs {
    /// List the model of this model file instead of the built-ins
    /// (`docs/model-files.md`).
    #[arg(long, value_name = "PATH")]
    pub file: Option<std::path::PathBuf>,
    /// `--json`.
    #[command(flatten)]
    pub output: OutputArgs,
}

/// The model and its parameters (shared by every subcommand).
#[derive(Clone, Debug, Args)]
pub struct ModelArgs {
    /// The plant (`mintime models` lists them).
    #[arg(long, default_value = "acrobot", value_parser = parse_registered_model)]
    pub model: String,
    /// The plant from a model file instead (`docs/model-files.md`).
    #[arg(long, value_name = "PATH", conflicts_with = "model")]
    pub model_file: Option<std::path::PathBuf>,
    /// Set a model parameter (repeatable); `mintime models` lists them.
    #[arg(long = "param", value_name = "NAME=VALUE", value_parser = parse_param)]
    pub params: Vec<Param>,
}

impl ModelArgs {
    /// The model these arguments name, with their parameters.
    pub fn load(&self) -> Result<crate::models::Loaded, crate::error::CliError> {
        let model = crate::models::resolve(&self.model, self.model_file.as_deref())?;
        crate::models::load_model(model, &self.params)
    }
}

/// Integrator tolerances (shared by every subcommand).
#[derive(Clone, Debug, Args)]
pub struct IntegratorArgs {
    /// Relative tolerance of the Dormand–Prince integrator [default: 1e-11].
    #[arg(long, allow_hyphen_values = true, value_parser = parse_finite)]
    pub rtol: Option<f64>,
    /// Absolute tolerance of the Dormand–Prince integrator [default: 1e-11].
    #[arg(long, allow_hyphen_values = true, value_parser = parse_finite)]
    pub atol: Option<f64>,
    /// How the state-transition matrix is computed.
    #[arg(long, value_enum, default_value_t = SensitivityArg::DiscreteMap)]
    pub sensitivity: SensitivityArg,
}

/// `--json`.
#[derive(Clone, Debug, Args)]
pub struct OutputArgs {
    /// Print one JSON object instead of the human summary.
    #[arg(long)]
    pub json: bool,
}

/// `mintime solve`.
#[derive(Clone, Debug, Args)]
pub struct SolveArgs {
    #[command(flatten)]
    #[allow(missing_docs)]
    pub model: ModelArgs,
    /// Initial guess: `paper` (the model's default guess: the paper's
    /// 13-interval one for the acrobot) or signed durations such as
    /// `-0.3,0.6,-0.3`; for two inputs `LIST;LIST`.
    #[arg(
        long,
        value_name = "paper|LIST",
        default_value = "paper",
        allow_hyphen_values = true,
        value_parser = parse_initial
    )]
    pub initial: Initial,
    /// Step strategy: `default` (Newton) or `paper` (eq. 8, fixed gains).
    #[arg(long, value_enum, default_value_t = Gains::Default)]
    pub gains: Gains,
    /// Override k_r of `--gains paper` [paper: 0.05].
    #[arg(long, allow_hyphen_values = true, value_parser = parse_finite)]
    pub kr: Option<f64>,
    /// Override k_n of `--gains paper` [paper: 0.0125].
    #[arg(long, allow_hyphen_values = true, value_parser = parse_finite)]
    pub kn: Option<f64>,
    /// Iteration limit of one search [default: 200; with `--gains paper` 20000].
    #[arg(long)]
    pub max_iterations: Option<usize>,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub integrator: IntegratorArgs,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub output: OutputArgs,
    /// Write Fig. 2–4 of the solution into this directory.
    #[arg(long, value_name = "DIR")]
    pub plot: Option<std::path::PathBuf>,
}

/// `mintime simulate` and `mintime verify`.
#[derive(Clone, Debug, Args)]
pub struct ScheduleArgs {
    #[command(flatten)]
    #[allow(missing_docs)]
    pub model: ModelArgs,
    /// Signed durations such as `-0.4093,0.9676,...`; for two inputs `LIST;LIST`.
    #[arg(long, value_name = "LIST", allow_hyphen_values = true, value_parser = parse_lists)]
    pub schedule: SignedLists,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub integrator: IntegratorArgs,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub output: OutputArgs,
}

pub use crate::number::parse_finite;

/// A finite number `> 0`.
pub fn parse_positive(text: &str) -> Result<f64, String> {
    let value = parse_finite(text)?;
    if value > 0.0 {
        Ok(value)
    } else {
        Err(format!("'{}' must be positive", text.trim()))
    }
}

/// A finite number `≥ 0`.
pub fn parse_non_negative(text: &str) -> Result<f64, String> {
    let value = parse_finite(text)?;
    if value >= 0.0 {
        Ok(value)
    } else {
        Err(format!("'{}' must not be negative", text.trim()))
    }
}

/// `NAME=VALUE` with a finite value.
/// A model name the core's registry knows.
pub fn parse_registered_model(text: &str) -> Result<String, String> {
    match mintime_core::registry::find(text) {
        Some(m) => Ok(m.name().to_string()),
        None => Err(format!(
            "unknown model '{text}' (expected one of: {})",
            mintime_core::registry::MODELS
                .iter()
                .map(|m| m.name())
                .collect::<Vec<_>>()
                .join(", ")
        )),
    }
}

/// Parses `NAME=VALUE`.
pub fn parse_param(text: &str) -> Result<Param, String> {
    let (name, value) = text
        .split_once('=')
        .ok_or_else(|| "expected NAME=VALUE".to_string())?;
    let name = name.trim();
    if name.is_empty() {
        return Err("empty parameter name".into());
    }
    let value = parse_finite(value).map_err(|e| format!("{name}: {e}"))?;
    Ok(Param {
        name: name.to_string(),
        value,
    })
}

/// Comma-separated signed durations, `;` between inputs. Every entry must
/// be a finite number; signs and capacity are checked against the model.
pub fn parse_lists(text: &str) -> Result<SignedLists, String> {
    if text.trim().is_empty() {
        return Err("the interval list is empty".into());
    }
    let mut lists = Vec::new();
    for (j, group) in text.split(';').enumerate() {
        if group.trim().is_empty() {
            return Err(format!("the interval list of input {j} is empty"));
        }
        let mut list = Vec::new();
        for (i, entry) in group.split(',').enumerate() {
            if entry.trim().is_empty() {
                return Err(format!("entry {} of input {j} is empty", i + 1));
            }
            list.push(
                parse_finite(entry).map_err(|e| format!("entry {} of input {j}: {e}", i + 1))?,
            );
        }
        lists.push(list);
    }
    Ok(lists)
}

/// `paper` or a list for [`parse_lists`].
pub fn parse_initial(text: &str) -> Result<Initial, String> {
    if text.trim().eq_ignore_ascii_case("paper") {
        Ok(Initial::Paper)
    } else {
        parse_lists(text).map(Initial::List)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parsers_accept_and_refuse() {
        assert_eq!(parse_param("m1=1.4").unwrap().value, 1.4);
        assert!(parse_param("m1=nan").is_err());
        assert!(parse_param("m1=inf").is_err());
        assert!(parse_param("m1").is_err());
        assert!(parse_param("=1").is_err());
        assert!(parse_param("m1=x").is_err());
        assert_eq!(
            parse_lists("-0.3, 0.6,-0.3").unwrap(),
            vec![vec![-0.3, 0.6, -0.3]]
        );
        assert_eq!(parse_lists("-1,1;1,-1").unwrap().len(), 2);
        for bad in ["", " ", "1,,2", "1,nan", "1;", "a,b", "1,-inf"] {
            assert!(parse_lists(bad).is_err(), "{bad:?}");
        }
        assert_eq!(parse_initial("paper").unwrap(), Initial::Paper);
        assert!(matches!(parse_initial("1,-1").unwrap(), Initial::List(_)));
    }

    #[test]
    fn clap_definition_is_consistent() {
        use clap::CommandFactory;
        Cli::command().debug_assert();
    }
}
