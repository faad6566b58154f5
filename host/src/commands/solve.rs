//! `mintime solve`: the minimum-time search (eq. 8, or the Newton
//! strategy) from an initial guess, checked against Pontryagin's principle
//! (eq. 11, 5, 6) with restarts from (6), via
//! [`mintime_core::pmp::solve_verified`].

use std::io::Write;
use std::time::Instant;

use mintime_core::pmp::{solve_verified, PmpSettings};
use mintime_core::solver::{Problem, Settings, Strategy};
use mintime_core::ControlAffine;

use super::apply_integrator;
use crate::cli::{Gains, Initial, SolveArgs};
use crate::error::CliError;
use crate::models::{self, Instance, Sched, CAPACITY};
use crate::output::{
    emit, human_solve, Intervals, ParamMap, PmpSummary, SolveReport, StrategyReport,
};

/// The solver settings the arguments ask for.
pub fn settings(args: &SolveArgs) -> Result<Settings, CliError> {
    let mut settings = match args.gains {
        Gains::Default => Settings::default(),
        Gains::Paper => Settings::paper(),
    };
    if args.kr.is_some() || args.kn.is_some() {
        match settings.strategy {
            Strategy::Paper { k_r, k_n } => {
                settings.strategy = Strategy::Paper {
                    k_r: args.kr.unwrap_or(k_r),
                    k_n: args.kn.unwrap_or(k_n),
                }
            }
            Strategy::Newton => {
                return Err(CliError::Usage(
                    "--kr/--kn set the gains of the paper strategy: add --gains paper".into(),
                ))
            }
        }
    }
    if let Some(n) = args.max_iterations {
        settings.max_iterations = n;
    }
    apply_integrator(&mut settings, &args.integrator);
    settings
        .validate()
        .map_err(CliError::usage("solver settings"))?;
    Ok(settings)
}

/// Runs the subcommand.
pub fn run(args: &SolveArgs, out: &mut dyn Write) -> Result<(), CliError> {
    let loaded = args.model.load()?;
    let settings = settings(args)?;
    if let Some(dir) = &args.plot {
        super::plot::check_plot_dir("--plot", dir)?;
    }
    let lists = match &args.initial {
        Initial::Paper => loaded.guess()?,
        Initial::List(lists) => lists.clone(),
    };
    let initial = models::schedule(&loaded, &lists, "initial guess")?;
    let report = models::visit(
        &loaded,
        Solve {
            name: loaded.name(),
            initial: &initial,
            settings: &settings,
        },
    )??;
    if let Some(dir) = &args.plot {
        let lists: Vec<Vec<f64>> = match &report.intervals {
            Intervals::Single(v) => vec![v.clone()],
            Intervals::Multi(v) => v.clone(),
        };
        let solution = models::schedule(&loaded, &lists, "solution")?;
        models::visit(
            &loaded,
            super::plot::ScheduleFigures {
                schedule: &solution,
                settings: &settings,
                dir,
                acrobot: loaded.name() == "acrobot",
            },
        )??;
    }
    emit(out, args.output.json, &report, human_solve)
}

fn run_model<M, const N: usize, const R: usize>(
    inst: &Instance<M, N>,
    name: &'static str,
    initial: &Sched,
    settings: &Settings,
) -> Result<SolveReport, CliError>
where
    M: ControlAffine<f64, N, R>,
{
    let problem = Problem {
        model: &inst.model,
        x0: inst.x0,
        xf: inst.xf,
    };
    let started = Instant::now();
    let verified = solve_verified::<M, N, R, CAPACITY>(
        &problem,
        initial,
        settings,
        &PmpSettings::default(),
        &mut |_| {},
    )
    .map_err(CliError::core("solve"))?;
    let solve_time_s = started.elapsed().as_secs_f64();
    let sol = &verified.solution;
    let mut pmp = PmpSummary::of(&verified.report, &inst.bounds);
    pmp.restarts = Some(verified.restarts);
    pmp.rejected_tf = Some(verified.rejected_tf.iter().copied().collect());
    let strategy = match settings.strategy {
        Strategy::Newton => StrategyReport {
            name: "newton",
            k_r: None,
            k_n: None,
        },
        Strategy::Paper { k_r, k_n } => StrategyReport {
            name: "paper",
            k_r: Some(k_r),
            k_n: Some(k_n),
        },
    };
    Ok(SolveReport {
        model: name,
        params: ParamMap(inst.params.clone()),
        strategy,
        initial: Intervals::of(initial),
        status: sol.status.as_str(),
        tf: sol.tf,
        intervals: Intervals::of(&sol.schedule),
        terminal_state: sol.terminal_state.iter().copied().collect(),
        terminal_error: sol.terminal_error,
        projected_gradient: sol.projected_gradient,
        iterations: sol.iterations,
        trajectory_passes: sol.trajectory_passes,
        integrator_steps: sol.integrator_steps,
        pmp,
        solve_time_s,
    })
}

struct Solve<'a> {
    name: &'static str,
    initial: &'a Sched,
    settings: &'a Settings,
}

impl models::InstanceVisitor for Solve<'_> {
    type Out = Result<SolveReport, CliError>;
    fn visit<M, const N: usize, const R: usize>(self, inst: &Instance<M, N>) -> Self::Out
    where
        M: ControlAffine<f64, N, R> + Clone + 'static,
    {
        run_model::<M, N, R>(inst, self.name, self.initial, self.settings)
    }
}
