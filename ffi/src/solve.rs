//! The minimum-time search and the Pontryagin check.
//!
//! [`mintime_solve`] minimises `tf = Σ |Δt_i|` subject to `x(tf) = xf` from
//! an initial schedule (eq. 8 with the terminal Jacobian of eq. 9–10, or
//! the Newton strategy); [`mintime_solve_verified`] also checks the answer
//! against Pontryagin's principle and restarts from the schedule of (6)
//! while the check fails; [`mintime_check`] checks any schedule: `λ(0)` from
//! eq. (11), the costate by (5), the switching function's signs by (6).
//!
//! "Did not converge" is not a failure: the call returns
//! `MINTIME_STATUS_OK` and the summary's `outcome` says
//! `MINTIME_OUTCOME_ITERATION_LIMIT` or `MINTIME_OUTCOME_STALLED`, with the
//! best (or last) iterate.

use mintime_core::pmp::{check, solve_verified, PmpReport, PmpSettings};
use mintime_core::schedule::Schedule;
use mintime_core::solver::{solve, Problem, Settings, Status};
use mintime_core::{ControlAffine, Error};
use nalgebra::SVector;

use crate::error::mintime_status;
use crate::ffi::{self, Failure, Opaque, Result};
use crate::model::CallDeadline;
use crate::model::{mintime_model, visit, Model, Visit};
use crate::schedule::{mintime_schedule, ScheduleData};
use crate::settings::{mintime_settings, or_default};
use crate::{K, MINTIME_MAX_STATES};

/// How a search ended (values fixed).
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum mintime_outcome {
    /// Feasible and stationary within the tolerances.
    Converged = 0,
    /// The iteration limit came first; the solution is the best iterate.
    IterationLimit = 1,
    /// No acceptable step could be found; the solution is the last iterate.
    Stalled = 2,
}

/// The numbers of a solution.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct mintime_solution_summary {
    /// How the search ended.
    pub outcome: mintime_outcome,
    /// Final time `tf` (s).
    pub tf: f64,
    /// `‖e‖∞`, the terminal error (and equal-duration rows).
    pub terminal_error: f64,
    /// `‖(I − A⁺A)∇w‖∞` at the last linearisation.
    pub projected_gradient: f64,
    /// Iterations taken (of the last search, with restarts).
    pub iterations: usize,
    /// Intervals in the schedule, all inputs.
    pub intervals: usize,
    /// Entries of `terminal_state` in use.
    pub n_states: usize,
    /// `x(tf)` of the schedule.
    pub terminal_state: [f64; MINTIME_MAX_STATES],
}

/// The Pontryagin check of a schedule.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct mintime_pmp_summary {
    /// Every interval's switching-function sign agrees with its input, the
    /// switching function crosses zero at every switch, and `H ≈ 0`.
    pub verified: bool,
    /// `max |H|` along the trajectory, `H = 1 + λᵀ(f + G u)`.
    pub hamiltonian_max: f64,
    /// Intervals checked.
    pub intervals: usize,
    /// Intervals whose switching function has the wrong sign.
    pub sign_failures: usize,
    /// Switches without a zero crossing of the switching function nearby.
    pub crossing_failures: usize,
    /// Restarts taken by `mintime_solve_verified` (0 for `mintime_check`).
    pub restarts: usize,
    /// Entries of `lambda0` in use.
    pub n_states: usize,
    /// The initial costate `λ(0)` of eq. (11), the sensitivity `∂tf* / ∂x(0)` (eq. 7).
    pub lambda0: [f64; MINTIME_MAX_STATES],
}

/// The result of a search.
pub struct mintime_solution {
    _private: [u8; 0],
}

/// The value behind a `mintime_solution`.
#[derive(Clone, Debug)]
pub(crate) struct SolutionData {
    summary: mintime_solution_summary,
    schedule: ScheduleData,
    pmp: Option<mintime_pmp_summary>,
}

impl Opaque for mintime_solution {
    type Inner = SolutionData;
}

fn outcome(status: Status) -> mintime_outcome {
    match status {
        Status::Converged => mintime_outcome::Converged,
        Status::IterationLimit => mintime_outcome::IterationLimit,
        Status::Stalled => mintime_outcome::Stalled,
    }
}

fn padded<const N: usize>(v: &SVector<f64, N>) -> [f64; MINTIME_MAX_STATES] {
    let mut out = [0.0; MINTIME_MAX_STATES];
    out[..N].copy_from_slice(v.as_slice());
    out
}

fn pmp_summary<const N: usize>(report: &PmpReport<N, K>, restarts: usize) -> mintime_pmp_summary {
    mintime_pmp_summary {
        verified: report.verified,
        hamiltonian_max: report.hamiltonian_max,
        intervals: report.verdicts.len(),
        sign_failures: report
            .verdicts
            .iter()
            .filter(|v| !v.sign_consistent)
            .count(),
        crossing_failures: report.verdicts.iter().filter(|v| !v.crossing_ok).count(),
        restarts,
        n_states: N,
        lambda0: padded(&report.lambda0),
    }
}

/// The checked inputs of a problem.
struct ProblemArgs {
    model: Model,
    x0: [f64; MINTIME_MAX_STATES],
    xf: [f64; MINTIME_MAX_STATES],
    schedule: Schedule<K>,
}

/// Checks a model, boundary states and schedule.
///
/// # Safety
///
/// `model`, `schedule` are NULL or live; `x0`, `xf` are NULL or hold
/// `n_states` doubles.
unsafe fn problem_args(
    model: *const mintime_model,
    x0: *const f64,
    xf: *const f64,
    n_states: usize,
    schedule: *const mintime_schedule,
    what: &str,
) -> Result<ProblemArgs> {
    // SAFETY: forwarded contract.
    let model = unsafe { ffi::borrow(model, "model") }?.clone();
    // SAFETY: forwarded contract.
    let schedule = unsafe { ffi::borrow(schedule, what) }?;
    let (n, r) = model.dims();
    ffi::same_states(n_states, n)?;
    // SAFETY: forwarded contract.
    let x0s = unsafe { ffi::finite_slice(x0, n_states, "x0") }?;
    // SAFETY: forwarded contract.
    let xfs = unsafe { ffi::finite_slice(xf, n_states, "xf") }?;
    if schedule.schedule.inputs() != r {
        return Err(Failure::new(
            mintime_status::DimensionMismatch,
            format!(
                "`{what}` has {} inputs, the model {r}",
                schedule.schedule.inputs()
            ),
        ));
    }
    let mut args = ProblemArgs {
        model,
        x0: [0.0; MINTIME_MAX_STATES],
        xf: [0.0; MINTIME_MAX_STATES],
        schedule: schedule.schedule.clone(),
    };
    args.x0[..n].copy_from_slice(x0s);
    args.xf[..n].copy_from_slice(xfs);
    Ok(args)
}

struct SolveVisit {
    x0: [f64; MINTIME_MAX_STATES],
    xf: [f64; MINTIME_MAX_STATES],
    initial: Schedule<K>,
    settings: Settings,
    verified: bool,
}

impl Visit for SolveVisit {
    type Out = std::result::Result<
        (
            Schedule<K>,
            mintime_solution_summary,
            Option<mintime_pmp_summary>,
        ),
        Error,
    >;

    fn visit<M, const N: usize, const R: usize>(self, model: M) -> Self::Out
    where
        M: ControlAffine<f64, N, R> + Clone + 'static,
    {
        let problem = Problem {
            model: &model,
            x0: SVector::<f64, N>::from_column_slice(&self.x0[..N]),
            xf: SVector::<f64, N>::from_column_slice(&self.xf[..N]),
        };
        let (solution, pmp) = if self.verified {
            let v = solve_verified::<M, N, R, K>(
                &problem,
                &self.initial,
                &self.settings,
                &PmpSettings::default(),
                &mut |_| {},
            )?;
            let pmp = pmp_summary(&v.report, v.restarts);
            (v.solution, Some(pmp))
        } else {
            (
                solve::<M, N, R, K>(&problem, &self.initial, &self.settings)?,
                None,
            )
        };
        let summary = mintime_solution_summary {
            outcome: outcome(solution.status),
            tf: solution.tf,
            terminal_error: solution.terminal_error,
            projected_gradient: solution.projected_gradient,
            iterations: solution.iterations,
            intervals: solution.schedule.len(),
            n_states: N,
            terminal_state: padded(&solution.terminal_state),
        };
        Ok((solution.schedule, summary, pmp))
    }
}

/// Shared body of the two solve functions.
///
/// # Safety
///
/// As [`mintime_solve`].
#[allow(clippy::too_many_arguments)]
unsafe fn solve_common(
    function: &'static str,
    verified: bool,
    model: *const mintime_model,
    x0: *const f64,
    xf: *const f64,
    n_states: usize,
    initial: *const mintime_schedule,
    settings: *const mintime_settings,
    out: *mut *mut mintime_solution,
) -> mintime_status {
    ffi::boundary_on_work_stack(function, || {
        let out = ffi::out(out, "out")?;
        // SAFETY: forwarded contract.
        let args = unsafe { problem_args(model, x0, xf, n_states, initial, "initial") }?;
        // SAFETY: forwarded contract.
        let settings = unsafe { or_default(settings) };
        let _deadline = CallDeadline::arm(settings.deadline);
        let settings = settings.learn.solver;
        let bounds = args.model.bounds()?;
        let (schedule, summary, pmp) = visit(
            &args.model,
            SolveVisit {
                x0: args.x0,
                xf: args.xf,
                initial: args.schedule,
                settings,
                verified,
            },
        )??;
        out.write(ffi::into_handle(SolutionData {
            summary,
            schedule: ScheduleData::with_bounds(schedule, bounds),
            pmp,
        }));
        Ok(())
    })
}

/// Searches for the minimum-time schedule of `model` from `x0` to `xf`
/// (`n_states` values each, the model's number of states), starting at
/// `initial` (its number of inputs must be the model's). `settings` is
/// optional (NULL: the defaults). On success `*out` is a new solution, to
/// be freed with [`mintime_solution_free`], whatever its outcome.
///
/// # Safety
///
/// Handles are NULL or live; `x0`, `xf` are NULL or hold `n_states`
/// doubles; `out` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn mintime_solve(
    model: *const mintime_model,
    x0: *const f64,
    xf: *const f64,
    n_states: usize,
    initial: *const mintime_schedule,
    settings: *const mintime_settings,
    out: *mut *mut mintime_solution,
) -> mintime_status {
    // SAFETY: forwarded contract.
    unsafe {
        solve_common(
            "mintime_solve",
            false,
            model,
            x0,
            xf,
            n_states,
            initial,
            settings,
            out,
        )
    }
}

/// As [`mintime_solve`], then checks the answer against Pontryagin's
/// principle and restarts from the schedule of (6) while the check fails
/// (at most the settings' `pmp_restarts` times). The report is read with
/// [`mintime_solution_get_pmp`].
///
/// # Safety
///
/// As [`mintime_solve`].
#[no_mangle]
pub unsafe extern "C" fn mintime_solve_verified(
    model: *const mintime_model,
    x0: *const f64,
    xf: *const f64,
    n_states: usize,
    initial: *const mintime_schedule,
    settings: *const mintime_settings,
    out: *mut *mut mintime_solution,
) -> mintime_status {
    // SAFETY: forwarded contract.
    unsafe {
        solve_common(
            "mintime_solve_verified",
            true,
            model,
            x0,
            xf,
            n_states,
            initial,
            settings,
            out,
        )
    }
}

/// Frees a solution; NULL is a no-op.
///
/// # Safety
///
/// `solution` is NULL or a live handle, not used afterwards.
#[no_mangle]
pub unsafe extern "C" fn mintime_solution_free(solution: *mut mintime_solution) {
    // SAFETY: forwarded contract.
    ffi::boundary_void(|| unsafe { ffi::free(solution) });
}

/// Writes the solution's numbers.
///
/// # Safety
///
/// `solution` is NULL or live; `summary` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn mintime_solution_get_summary(
    solution: *const mintime_solution,
    summary: *mut mintime_solution_summary,
) -> mintime_status {
    ffi::boundary("mintime_solution_get_summary", || {
        // SAFETY: forwarded contract.
        let s = unsafe { ffi::borrow(solution, "solution") }?;
        ffi::out(summary, "summary")?.write(s.summary);
        Ok(())
    })
}

/// Hands out a copy of the solution's schedule (zero-length intervals
/// removed, evaluated with the model's bounds): a new handle, to be freed
/// with [`crate::mintime_schedule_free`].
///
/// # Safety
///
/// `solution` is NULL or live; `out` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn mintime_solution_schedule(
    solution: *const mintime_solution,
    out: *mut *mut mintime_schedule,
) -> mintime_status {
    ffi::boundary("mintime_solution_schedule", || {
        // SAFETY: forwarded contract.
        let s = unsafe { ffi::borrow(solution, "solution") }?;
        ffi::out(out, "out")?.write(ffi::into_handle(s.schedule.clone()));
        Ok(())
    })
}

/// Writes the Pontryagin report of a [`mintime_solve_verified`] solution;
/// `MINTIME_STATUS_UNAVAILABLE` for one from [`mintime_solve`].
///
/// # Safety
///
/// `solution` is NULL or live; `summary` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn mintime_solution_get_pmp(
    solution: *const mintime_solution,
    summary: *mut mintime_pmp_summary,
) -> mintime_status {
    ffi::boundary("mintime_solution_get_pmp", || {
        // SAFETY: forwarded contract.
        let s = unsafe { ffi::borrow(solution, "solution") }?;
        let out = ffi::out(summary, "summary")?;
        let pmp = s.pmp.ok_or_else(|| {
            Failure::new(
                mintime_status::Unavailable,
                "no Pontryagin report: the solution is from mintime_solve, not mintime_solve_verified",
            )
        })?;
        out.write(pmp);
        Ok(())
    })
}

struct CheckVisit {
    x0: [f64; MINTIME_MAX_STATES],
    xf: [f64; MINTIME_MAX_STATES],
    schedule: Schedule<K>,
    settings: Settings,
}

impl Visit for CheckVisit {
    type Out = std::result::Result<mintime_pmp_summary, Error>;

    fn visit<M, const N: usize, const R: usize>(self, model: M) -> Self::Out
    where
        M: ControlAffine<f64, N, R> + Clone + 'static,
    {
        let problem = Problem {
            model: &model,
            x0: SVector::<f64, N>::from_column_slice(&self.x0[..N]),
            xf: SVector::<f64, N>::from_column_slice(&self.xf[..N]),
        };
        let report = check::<M, N, R, K>(
            &problem,
            &self.schedule,
            &self.settings,
            &PmpSettings::default(),
            &mut |_| {},
        )?;
        Ok(pmp_summary(&report, 0))
    }
}

/// Checks `schedule` against Pontryagin's principle for the problem
/// `model`, `x0 → xf` (`n_states` values each): `λ(0)` by eq. (11), the
/// costate by (5), the switching-function signs and zero crossings by (6),
/// and `H ≈ 0`. `settings` is optional (NULL: the defaults).
///
/// # Safety
///
/// Handles are NULL or live; `x0`, `xf` are NULL or hold `n_states`
/// doubles; `summary` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn mintime_check(
    model: *const mintime_model,
    x0: *const f64,
    xf: *const f64,
    n_states: usize,
    schedule: *const mintime_schedule,
    settings: *const mintime_settings,
    summary: *mut mintime_pmp_summary,
) -> mintime_status {
    ffi::boundary_on_work_stack("mintime_check", || {
        let out = ffi::out(summary, "summary")?;
        // SAFETY: forwarded contract.
        let args = unsafe { problem_args(model, x0, xf, n_states, schedule, "schedule") }?;
        // SAFETY: forwarded contract.
        let settings = unsafe { or_default(settings) };
        let _deadline = CallDeadline::arm(settings.deadline);
        let settings = settings.learn.solver;
        let pmp = visit(
            &args.model,
            CheckVisit {
                x0: args.x0,
                xf: args.xf,
                schedule: args.schedule,
                settings,
            },
        )??;
        out.write(pmp);
        Ok(())
    })
}
