//! `mintime simulate`: run a signed schedule from `x0` (eq. 1 with the
//! bang-bang input of the schedule) and report `x(tf)`.

use std::io::Write;

use mintime_core::integrate::Integrator;
use mintime_core::solver::Settings;
use mintime_core::trajectory::simulate;
use mintime_core::ControlAffine;

use super::{apply_integrator, max_norm_diff};
use crate::cli::ScheduleArgs;
use crate::error::CliError;
use crate::models::{self, Instance, Sched, CAPACITY};
use crate::output::{emit, human_simulate, Intervals, ParamMap, SimulateReport};

/// Runs the subcommand.
pub fn run(args: &ScheduleArgs, out: &mut dyn Write) -> Result<(), CliError> {
    let loaded = args.model.load()?;
    let schedule = models::schedule_to_run(&loaded, &args.schedule, "schedule")?;
    let mut settings = Settings::default();
    apply_integrator(&mut settings, &args.integrator);
    let report = models::visit(
        &loaded,
        Simulate {
            name: loaded.name(),
            schedule: &schedule,
            settings: &settings,
        },
    )??;
    emit(out, args.output.json, &report, human_simulate)
}

fn run_model<M, const N: usize, const R: usize>(
    inst: &Instance<M, N>,
    name: &'static str,
    schedule: &Sched,
    settings: &Settings,
) -> Result<SimulateReport, CliError>
where
    M: ControlAffine<f64, N, R>,
{
    let mut integrator = Integrator::new(settings.tolerances, settings.sensitivity)
        .map_err(CliError::usage("integrator settings"))?;
    let x = simulate::<M, N, R, CAPACITY>(&inst.model, &inst.x0, schedule, &mut integrator)
        .map_err(CliError::core("simulation"))?;
    mintime_core::error::check_finite(x.as_slice(), "terminal state")
        .map_err(CliError::core("simulation"))?;
    Ok(SimulateReport {
        model: name,
        params: ParamMap(inst.params.clone()),
        intervals: Intervals::of(schedule),
        tf: schedule.tf(),
        initial_state: inst.x0.iter().copied().collect(),
        terminal_state: x.iter().copied().collect(),
        target_state: inst.xf.iter().copied().collect(),
        terminal_error: max_norm_diff(x.as_slice(), inst.xf.as_slice()),
    })
}

struct Simulate<'a> {
    name: &'static str,
    schedule: &'a Sched,
    settings: &'a Settings,
}

impl models::InstanceVisitor for Simulate<'_> {
    type Out = Result<SimulateReport, CliError>;
    fn visit<M, const N: usize, const R: usize>(self, inst: &Instance<M, N>) -> Self::Out
    where
        M: ControlAffine<f64, N, R> + Clone + 'static,
    {
        run_model::<M, N, R>(inst, self.name, self.schedule, self.settings)
    }
}
