//! `mintime verify`: the Pontryagin check of a given schedule — `λ(0)` from
//! eq. (11), the costate (5) integrated forward, the sign and zero
//! crossings of the switching function `λᵀg` (6), and `max |H|`.

use std::io::Write;

use mintime_core::integrate::Integrator;
use mintime_core::pmp::{check, PmpSettings};
use mintime_core::solver::{Problem, Settings};
use mintime_core::trajectory::simulate;
use mintime_core::ControlAffine;

use super::{apply_integrator, max_norm_diff};
use crate::cli::ScheduleArgs;
use crate::error::CliError;
use crate::models::{self, Instance, Sched, CAPACITY};
use crate::output::{emit, human_verify, Intervals, ParamMap, PmpSummary, VerifyReport};

/// Runs the subcommand.
pub fn run(args: &ScheduleArgs, out: &mut dyn Write) -> Result<(), CliError> {
    let loaded = args.model.load()?;
    let schedule = models::schedule_to_run(&loaded, &args.schedule, "schedule")?;
    let mut settings = Settings::default();
    apply_integrator(&mut settings, &args.integrator);
    let report = models::visit(
        &loaded,
        Verify {
            name: loaded.name(),
            schedule: &schedule,
            settings: &settings,
        },
    )??;
    emit(out, args.output.json, &report, human_verify)
}

fn run_model<M, const N: usize, const R: usize>(
    inst: &Instance<M, N>,
    name: &'static str,
    schedule: &Sched,
    settings: &Settings,
) -> Result<VerifyReport, CliError>
where
    M: ControlAffine<f64, N, R>,
{
    let schedule = schedule.normalized();
    let problem = Problem {
        model: &inst.model,
        x0: inst.x0,
        xf: inst.xf,
    };
    let mut integrator = Integrator::new(settings.tolerances, settings.sensitivity)
        .map_err(CliError::usage("integrator settings"))?;
    let x = simulate::<M, N, R, CAPACITY>(&inst.model, &inst.x0, &schedule, &mut integrator)
        .map_err(CliError::core("simulation"))?;
    let report = check::<M, N, R, CAPACITY>(
        &problem,
        &schedule,
        settings,
        &PmpSettings::default(),
        &mut |_| {},
    )
    .map_err(CliError::core("Pontryagin check"))?;
    let pmp = PmpSummary::of(&report, &inst.bounds);
    Ok(VerifyReport {
        model: name,
        params: ParamMap(inst.params.clone()),
        intervals: Intervals::of(&schedule),
        tf: schedule.tf(),
        terminal_state: x.iter().copied().collect(),
        terminal_error: max_norm_diff(x.as_slice(), inst.xf.as_slice()),
        verified: pmp.verified,
        pmp,
    })
}

struct Verify<'a> {
    name: &'static str,
    schedule: &'a Sched,
    settings: &'a Settings,
}

impl models::InstanceVisitor for Verify<'_> {
    type Out = Result<VerifyReport, CliError>;
    fn visit<M, const N: usize, const R: usize>(self, inst: &Instance<M, N>) -> Self::Out
    where
        M: ControlAffine<f64, N, R> + Clone + 'static,
    {
        run_model::<M, N, R>(inst, self.name, self.schedule, self.settings)
    }
}
