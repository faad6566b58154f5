//! The Pontryagin check of a stationary schedule, eq. (11), (5), (6).
//!
//! At a stationary point the multipliers of the constraint rows are
//! `ν = −(A⁺)ᵀ ∇w`, and the chain rule gives the initial costate
//!
//! ```text
//! λᵀ(0) = νₓᵀ Φ(T, 0) = −(∂tf/∂Δt) A⁺ A_n … A_1          (11)
//! ```
//!
//! which is integrated forward with `λ̇ = −(∂f/∂x + Σ_j u_j ∂g_j/∂x)ᵀ λ`
//! (5) along the trajectory. Pontryagin's principle (6) then requires, on
//! every interval, `λᵀ g_j < 0` where `u_j = u_max` and `> 0` where
//! `u_j = u_min`, with the switching function `λᵀ g_j = ∂H/∂u_j` crossing
//! zero at each switching instant, and `H = 1 + λᵀ(f + G u) ≡ 0`.
//!
//! When the check fails, [`restart_schedule`] builds a new schedule from
//! the sign pattern of (6) with the current `λ` and `x`, and
//! [`solve_verified`] searches again from it.

use heapless::Vec;
use nalgebra::{SMatrix, SVector};

use crate::integrate::Integrator;
use crate::linalg::{Column, RowSvd};
use crate::schedule::{Arc, Schedule};
use crate::solver::{solve_observed, Problem, Progress, Settings, Solution, Status};
use crate::trajectory::{evaluate, input_vector, Evaluation, Plan};
use crate::{ControlAffine, Error, Level};

/// Settings of the check.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PmpSettings {
    /// Samples of the switching function over `[0, T]`.
    pub samples: usize,
    /// A switching instant must have a zero crossing within this (s).
    pub crossing_tol: f64,
    /// Allowed wrong-signed switching function inside an interval, relative
    /// to its largest magnitude.
    pub sign_tol: f64,
    /// Allowed `max |H|`.
    pub hamiltonian_tol: f64,
    /// Allowed terminal error `‖e‖∞`: a schedule that misses the target is
    /// no candidate, whatever its costate says.
    pub feasibility_tol: f64,
    /// An input whose switching function stays below this fraction of
    /// `|λ| |g_j|` all along is singular (its sign is undetermined, (6)):
    /// its intervals are not judged.
    pub singular_tol: f64,
}

impl Default for PmpSettings {
    fn default() -> Self {
        Self {
            samples: 4000,
            crossing_tol: 1e-3,
            sign_tol: 1e-6,
            hamiltonian_tol: 1e-6,
            feasibility_tol: 1e-6,
            singular_tol: 1e-6,
        }
    }
}

/// One sample of the costate pass, for reports and plots.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CostateSample<const N: usize, const R: usize> {
    /// Time.
    pub t: f64,
    /// State.
    pub x: SVector<f64, N>,
    /// Costate.
    pub lambda: SVector<f64, N>,
    /// Switching functions `λᵀ g_j(x)`.
    pub switching: SVector<f64, R>,
    /// The Hamiltonian `1 + λᵀ(f + G u)`.
    pub hamiltonian: f64,
}

/// The verdict on one interval.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct IntervalVerdict {
    /// Input index.
    pub input: usize,
    /// Interval index within the input.
    pub index: usize,
    /// The interval's level.
    pub level: Level,
    /// Start and end times.
    pub span: (f64, f64),
    /// Largest `sgn · λᵀg_j` inside the interval, relative to the largest
    /// `|λᵀ g_j|`: must be `≤ sign_tol` (negative is right).
    pub worst_sign: f64,
    /// Whether the sign is consistent with the input (6).
    pub sign_consistent: bool,
    /// Distance from the switching instant at the interval's end to the
    /// nearest zero crossing (`None`: last interval, or no crossing found).
    pub crossing_offset: Option<f64>,
    /// Whether the crossing is within `crossing_tol` (true for the last).
    pub crossing_ok: bool,
    /// The input is singular on the whole trajectory (not judged).
    pub singular: bool,
}

/// The outcome of the check.
#[derive(Clone, Debug)]
pub struct PmpReport<const N: usize, const K: usize> {
    /// `λ(0)` from (11).
    pub lambda0: SVector<f64, N>,
    /// `max |H|` along the trajectory.
    pub hamiltonian_max: f64,
    /// `‖e‖∞` of the schedule (terminal error and equal-duration rows).
    pub terminal_error: f64,
    /// One verdict per interval.
    pub verdicts: Vec<IntervalVerdict, K>,
    /// All verdicts pass and `H ≈ 0`.
    pub verified: bool,
    /// The schedule that (6) gives with this `λ` and `x` (`None` when it
    /// does not fit the capacity).
    pub restart: Option<Schedule<K>>,
    /// The switching function changed sign more than `K` times (then
    /// `verified` is false and `crossing_offset`s are over the first `K`).
    pub crossings_overflow: bool,
}

/// Checks a schedule (positive durations, as a [`Solution`] has) against
/// Pontryagin's principle; `sample` sees every costate sample.
pub fn check<M, const N: usize, const R: usize, const K: usize>(
    problem: &Problem<'_, M, N>,
    schedule: &Schedule<K>,
    solver: &Settings,
    settings: &PmpSettings,
    sample: &mut dyn FnMut(&CostateSample<N, R>),
) -> Result<PmpReport<N, K>, Error>
where
    M: ControlAffine<f64, N, R>,
{
    if settings.samples < 2
        || !(settings.crossing_tol.is_finite() && settings.crossing_tol > 0.0)
        || !(settings.sign_tol.is_finite() && settings.sign_tol >= 0.0)
        || !(settings.hamiltonian_tol.is_finite() && settings.hamiltonian_tol > 0.0)
        || !(settings.feasibility_tol.is_finite() && settings.feasibility_tol > 0.0)
        || !(settings.singular_tol.is_finite() && settings.singular_tol >= 0.0)
    {
        return Err(Error::InvalidSettings {
            reason: "PMP check: samples ≥ 2 and positive finite tolerances",
        });
    }
    let schedule = schedule.normalized();
    let mut integrator = Integrator::new(solver.tolerances, solver.sensitivity)?;
    integrator.set_step_budget(solver.max_solve_steps);
    let mut eval = Evaluation::<N, K>::new();
    evaluate::<M, N, R, K>(
        problem.model,
        &problem.x0,
        &problem.xf,
        &schedule,
        &mut integrator,
        None,
        &mut eval,
    )?;
    // ν = −(A⁺)ᵀ ∇w over every interval.
    let mut cost = Column::<K>::zeros();
    for (i, arc) in schedule.arcs().iter().enumerate() {
        cost[i] = if arc.input == 0 { 1.0 } else { 0.0 };
    }
    let svd = RowSvd::new(&eval.jacobian, eval.rows, eval.cols, solver.rank_tol);
    let nu = -svd.solve_transpose(&cost);
    let nu_x = SVector::<f64, N>::from_fn(|r, _| nu[r]);
    let lambda0 = eval.transition.transpose() * nu_x;

    let plan = Plan::<R, K>::new(&schedule)?;
    let bounds = problem.model.input_bounds();
    let dt = plan.tf / (settings.samples - 1) as f64;
    let mut state = (
        problem.x0,
        SMatrix::<f64, N, 1>::from_column_slice(lambda0.as_slice()),
    );
    integrator.reset();
    // Per input: samples' signs for crossings, run tracking for the restart.
    let mut crossings: [Vec<f64, K>; R] = core::array::from_fn(|_| Vec::new());
    let mut prev: Option<(f64, SVector<f64, R>)> = None;
    let mut s_max = SVector::<f64, R>::zeros();
    let mut s_scale = SVector::<f64, R>::zeros();
    let mut h_max: f64 = 0.0;
    // Worst wrong-signed value per interval (absolute; scaled at the end).
    let mut worst = [f64::NEG_INFINITY; K];
    let mut restart_levels: [Option<Level>; R] = [None; R];
    let mut restart_runs: [Vec<(Level, f64), K>; R] = core::array::from_fn(|_| Vec::new());
    let mut overflow = false;
    let arc_spans = spans(&schedule);
    let mut next_sample = 0usize;
    for seg in plan.segments.iter() {
        let u = input_vector(&bounds, &seg.levels);
        let model = problem.model;
        let mut rhs = |_: f64, x: &SVector<f64, N>, l: &SMatrix<f64, N, 1>| {
            let (dx, jac) = model.dynamics_and_jacobian(x, &u)?;
            Ok((dx, -(jac.transpose() * l)))
        };
        let stop = seg.start + seg.duration;
        let mut t = seg.start;
        loop {
            let ts = (next_sample as f64 * dt).min(plan.tf);
            let last_segment = (stop - plan.tf).abs() <= 1e-12 * plan.tf.max(1.0);
            if ts > stop || (ts == stop && !last_segment) || next_sample >= settings.samples {
                break;
            }
            integrator.integrate(&mut rhs, &mut state, t, ts - t)?;
            t = ts;
            next_sample += 1;
            let x = state.0;
            let lambda = SVector::<f64, N>::from_column_slice(state.1.as_slice());
            let g = problem.model.input_matrix(&x)?;
            let switching = g.transpose() * lambda;
            let hamiltonian = 1.0 + lambda.dot(&problem.model.dynamics(&x, &u)?);
            crate::error::check_finite(switching.as_slice(), "switching function")?;
            h_max = h_max.max(hamiltonian.abs());
            for j in 0..R {
                s_max[j] = s_max[j].max(switching[j].abs());
                s_scale[j] = s_scale[j].max(lambda.norm() * g.column(j).norm());
                if let Some((tp, sp)) = prev {
                    if (sp[j] < 0.0) != (switching[j] < 0.0) && sp[j] != switching[j] {
                        let tc = tp + (t - tp) * sp[j] / (sp[j] - switching[j]);
                        overflow |= crossings[j].push(tc).is_err();
                    }
                }
                // Interior samples of every interval of input j.
                for (a, &(input, start, end, level)) in arc_spans.iter().enumerate() {
                    if input == j
                        && t > start + settings.crossing_tol
                        && t < end - settings.crossing_tol
                    {
                        worst[a] = worst[a].max(level.sign() * switching[j]);
                    }
                }
                let want = if switching[j] < 0.0 {
                    Level::Upper
                } else {
                    Level::Lower
                };
                if restart_levels[j] != Some(want) {
                    restart_levels[j] = Some(want);
                    let tc = match prev {
                        Some((tp, sp)) if sp[j] != switching[j] => {
                            tp + (t - tp) * sp[j] / (sp[j] - switching[j])
                        }
                        _ => t,
                    };
                    overflow |= restart_runs[j].push((want, tc)).is_err();
                }
            }
            sample(&CostateSample {
                t,
                x,
                lambda,
                switching,
                hamiltonian,
            });
            prev = Some((t, switching));
        }
        integrator.integrate(&mut rhs, &mut state, t, stop - t)?;
    }
    let mut verdicts: Vec<IntervalVerdict, K> = Vec::new();
    let terminal_error = (0..eval.rows)
        .map(|r| eval.residual[r].abs())
        .fold(0.0, f64::max);
    // More sign changes than the capacity: more than there are intervals,
    // so some crossing is not a switch and the schedule fails the check.
    let mut verified = !overflow
        && h_max <= settings.hamiltonian_tol
        && terminal_error <= settings.feasibility_tol;
    for (a, &(input, start, end, level)) in arc_spans.iter().enumerate() {
        let index = a - schedule.range_of(input).start;
        let is_last = index + 1 == schedule.arcs_of(input).len();
        let scale = s_max[input].max(f64::MIN_POSITIVE);
        let worst_sign = if worst[a].is_finite() {
            worst[a] / scale
        } else {
            f64::NEG_INFINITY
        };
        let singular = s_max[input] <= settings.singular_tol * s_scale[input];
        let sign_consistent = singular || worst_sign <= settings.sign_tol;
        let crossing_offset = if is_last {
            None
        } else {
            crossings[input]
                .iter()
                .map(|tc| (tc - end).abs())
                .min_by(f64::total_cmp)
        };
        let crossing_ok =
            singular || is_last || crossing_offset.is_some_and(|d| d <= settings.crossing_tol);
        verified &= sign_consistent && crossing_ok;
        let _ = verdicts.push(IntervalVerdict {
            input,
            index,
            level,
            span: (start, end),
            worst_sign,
            sign_consistent,
            crossing_offset,
            crossing_ok,
            singular,
        });
    }
    let restart = if overflow {
        None
    } else {
        restart_schedule::<R, K>(&restart_runs, plan.tf).ok()
    };
    Ok(PmpReport {
        crossings_overflow: overflow,
        lambda0,
        hamiltonian_max: h_max,
        terminal_error,
        verdicts,
        verified,
        restart,
    })
}

/// `(input, start, end, level)` of every interval.
fn spans<const K: usize>(schedule: &Schedule<K>) -> Vec<(usize, f64, f64, Level), K> {
    let mut out = Vec::new();
    for j in 0..schedule.inputs() {
        let mut t = 0.0;
        for arc in schedule.arcs_of(j) {
            let _ = out.push((j, t, t + arc.duration, arc.level));
            t += arc.duration;
        }
    }
    out
}

/// The schedule of (6): per input, runs of constant switching-function sign
/// `(level, start time)` up to `tf`.
pub fn restart_schedule<const R: usize, const K: usize>(
    runs: &[Vec<(Level, f64), K>; R],
    tf: f64,
) -> Result<Schedule<K>, Error> {
    let mut schedule = Schedule::new(R);
    for (j, list) in runs.iter().enumerate() {
        for (k, &(level, start)) in list.iter().enumerate() {
            let end = list.get(k + 1).map_or(tf, |r| r.1);
            if end > start {
                schedule.push(Arc {
                    input: j,
                    level,
                    duration: end - start,
                })?;
            }
        }
    }
    let schedule = schedule.normalized();
    schedule.validate()?;
    Ok(schedule)
}

/// A search whose answer passed (or, after the restarts, failed) the check.
#[derive(Clone, Debug)]
pub struct VerifiedSolution<const N: usize, const K: usize> {
    /// The last search's solution.
    pub solution: Solution<N, K>,
    /// Its Pontryagin report.
    pub report: PmpReport<N, K>,
    /// Restarts taken.
    pub restarts: usize,
    /// Final times of the candidates that failed, in order.
    pub rejected_tf: Vec<f64, 8>,
}

/// Searches, checks the answer, and restarts from (6) while the check fails
/// (at most `settings.pmp_restarts` times). Returns the first converged and
/// verified candidate; when none passes, the converged candidate with the
/// smallest final time (or, when none converged, the first search).
pub fn solve_verified<M, const N: usize, const R: usize, const K: usize>(
    problem: &Problem<'_, M, N>,
    initial: &Schedule<K>,
    settings: &Settings,
    pmp: &PmpSettings,
    observer: &mut dyn FnMut(&Progress),
) -> Result<VerifiedSolution<N, K>, Error>
where
    M: ControlAffine<f64, N, R>,
{
    let mut start = initial.clone();
    let mut rejected_tf = Vec::new();
    let mut fallback: Option<(Solution<N, K>, PmpReport<N, K>, usize)> = None;
    // One step budget for the searches and their checks together.
    let mut budget = *settings;
    for restarts in 0..=settings.pmp_restarts {
        // A restart that runs out of budget leaves the best candidate so
        // far; the first search's does not, and says the whole budget.
        let out_of_budget = |e: &Error| matches!(e, Error::WorkLimit { .. });
        let whole = |e: Error| match e {
            Error::WorkLimit { .. } => Error::WorkLimit {
                steps: settings.max_solve_steps,
            },
            e => e,
        };
        let solution = match solve_observed::<M, N, R, K>(problem, &start, &budget, observer) {
            Err(e) if out_of_budget(&e) && fallback.is_some() => break,
            other => other.map_err(whole)?,
        };
        budget.max_solve_steps = budget
            .max_solve_steps
            .saturating_sub(solution.integrator_steps)
            .max(1);
        let report =
            match check::<M, N, R, K>(problem, &solution.schedule, &budget, pmp, &mut |_| {}) {
                Err(e) if out_of_budget(&e) && fallback.is_some() => break,
                other => other.map_err(whole)?,
            };
        let converged = solution.status == Status::Converged;
        if report.verified && converged {
            return Ok(VerifiedSolution {
                solution,
                report,
                restarts,
                rejected_tf,
            });
        }
        let _ = rejected_tf.push(solution.tf);
        let next = report.restart.clone();
        let better = match &fallback {
            None => true,
            Some((best, _, _)) => {
                converged && (best.status != Status::Converged || solution.tf < best.tf)
            }
        };
        if better {
            fallback = Some((solution, report, restarts));
        }
        match next {
            Some(next) => start = next,
            None => break,
        }
    }
    // `fallback` is set: the loop runs at least once.
    let (solution, report, restarts) = fallback.ok_or(Error::EmptySchedule)?;
    Ok(VerifiedSolution {
        solution,
        report,
        restarts,
        rejected_tf,
    })
}
