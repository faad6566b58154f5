//! The minimum-time search: minimise `w(Δt) = Σ|Δt_i|` subject to
//! `e_f(Δt) = x(tf) − xf = 0` (and the equal-duration rows with several
//! inputs) by the projected-gradient update (8), with the terminal Jacobian
//! (9)–(10) from [`crate::trajectory`] and interval deletion and addition
//! from [`active_set`].
//!
//! Two strategies:
//! - [`Strategy::Paper`]: eq. (8) with the fixed gains `k_r`, `k_n`
//!   (the paper's `0.05`, `0.0125`: [`Strategy::PAPER`]).
//! - [`Strategy::Newton`] (default): an approach by eq. (8) from four times
//!   the paper's gains, its steps lengthened (both gains scaled, up to
//!   `k_r = 1`) while the linearisation predicts the residual and retaken
//!   when a lengthened one strays, with a looser integrator; then the full
//!   minimum-norm feasibility step plus a Newton step in the null space of
//!   `A` (see [`step`]) with a finite-difference Lagrangian Hessian, a
//!   backtracking line search on the merit `tf + μ‖e‖₁`, a second-order
//!   correction against the Maratos effect, and a fraction-to-boundary rule
//!   that lets an interval reach exactly zero (and be deleted).
//!
//! Outcomes are [`Status`] values with the final (or best) iterate;
//! failures are [`Error`]s.

pub mod active_set;
pub mod step;

use nalgebra::SVector;

use crate::integrate::{Integrator, Sensitivity, Tolerances};
use crate::linalg::{Block, Column, RankTolerance};
use crate::schedule::Schedule;
use crate::trajectory::{evaluate, simulate, Evaluation};
use crate::{ControlAffine, Error};
use step::Linearization;

/// How each step is computed.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Strategy {
    /// Eq. (8) with fixed gains, `1 ≥ k_r ≥ k_n > 0`.
    Paper {
        /// Gain on the feasibility correction `A⁺ e`.
        k_r: f64,
        /// Gain on the projected cost gradient.
        k_n: f64,
    },
    /// Feasibility step plus null-space Newton step, line-searched.
    Newton,
}

impl Strategy {
    /// The paper's gains, `k_r = 0.05`, `k_n = 0.0125`.
    pub const PAPER: Strategy = Strategy::Paper {
        k_r: 0.05,
        k_n: 0.0125,
    };
}

/// Solver settings. `Settings::default()` is the Newton strategy;
/// [`Settings::paper`] the paper's gains.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Settings {
    /// Step strategy.
    pub strategy: Strategy,
    /// Integrator tolerances.
    pub tolerances: Tolerances,
    /// State-transition matrix by (10) or by the discrete map (14). The
    /// default is (14): steps are chosen by the state alone, exactly as a
    /// plain simulation chooses them, so the terminal state the search
    /// reports is the one [`crate::trajectory::simulate`] gives, and `A`
    /// is the exact derivative of the map the search drives to `xf`.
    pub sensitivity: Sensitivity,
    /// Iteration limit.
    pub max_iterations: usize,
    /// Converged when `‖e‖∞ ≤ feasibility_tol` ...
    pub feasibility_tol: f64,
    /// ... and `‖(I − A⁺A)∇w‖∞ ≤ optimality_tol`.
    pub optimality_tol: f64,
    /// Relative singular-value threshold of the pseudo-inverse.
    pub rank_tol: RankTolerance,
    /// Keep a trailing zero-length interval per input that may grow.
    pub add_intervals: bool,
    /// Restarts from the schedule of (6) when the Pontryagin check fails
    /// (used by [`crate::pmp::solve_verified`]).
    pub pmp_restarts: usize,
    /// Forward-difference step for the Newton strategy's Hessian.
    pub hessian_step: f64,
    /// Integrator steps one solve may take over all its passes (a verified
    /// solve: over its restarts too), so that its time is bounded by the
    /// problem, not by luck: past it the solve fails with
    /// [`Error::WorkLimit`].
    #[serde(default = "default_max_solve_steps")]
    pub max_solve_steps: u64,
}

/// The default [`Settings::max_solve_steps`]: see [`DEFAULT_MAX_SOLVE_STEPS`].
fn default_max_solve_steps() -> u64 {
    DEFAULT_MAX_SOLVE_STEPS
}

/// Integrator steps a solve may take by default: five times the most a
/// built-in's solve takes with the paper's gains (the pendubot's, 1.1e5;
/// the default Newton solves take at most 5e3). A step costs about
/// 1–3 µs with the transition matrix on the machines here, so a solve
/// fails within a second or two instead of running for minutes on a
/// parameter that makes the dynamics far faster than the task.
pub const DEFAULT_MAX_SOLVE_STEPS: u64 = 500_000;

impl Default for Settings {
    fn default() -> Self {
        Self {
            strategy: Strategy::Newton,
            tolerances: Tolerances::default(),
            sensitivity: Sensitivity::DiscreteMap,
            max_iterations: 200,
            feasibility_tol: 1e-11,
            optimality_tol: 1e-8,
            rank_tol: RankTolerance::default(),
            add_intervals: true,
            pmp_restarts: 3,
            hessian_step: 1e-4,
            max_solve_steps: DEFAULT_MAX_SOLVE_STEPS,
        }
    }
}

impl Settings {
    /// The paper's strategy and gains, with an iteration limit to match.
    pub fn paper() -> Self {
        Self {
            strategy: Strategy::PAPER,
            max_iterations: 20_000,
            ..Self::default()
        }
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), Error> {
        self.tolerances.validate()?;
        if let Strategy::Paper { k_r, k_n } = self.strategy {
            if !(k_r.is_finite() && k_n.is_finite() && 1.0 >= k_r && k_r >= k_n && k_n > 0.0) {
                return Err(Error::InvalidSettings {
                    reason: "gains must satisfy 1 ≥ k_r ≥ k_n > 0",
                });
            }
        }
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if !(positive(self.feasibility_tol)
            && positive(self.optimality_tol)
            && positive(self.rank_tol.0)
            && positive(self.hessian_step)
            && self.max_iterations > 0
            && self.max_solve_steps > 0)
        {
            return Err(Error::InvalidSettings {
                reason: "tolerances, rank threshold and Hessian step must be positive; max_iterations > 0, max_solve_steps > 0",
            });
        }
        Ok(())
    }
}

/// How a search ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Status {
    /// Feasible and stationary within the tolerances.
    Converged,
    /// The iteration limit came first; the solution is the best iterate.
    IterationLimit,
    /// No acceptable step could be found; the solution is the last iterate.
    Stalled,
}

impl Status {
    /// A lower-case name, for reports.
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Converged => "converged",
            Status::IterationLimit => "iteration_limit",
            Status::Stalled => "stalled",
        }
    }
}

/// A minimum-time problem: the model and the boundary states.
#[derive(Clone, Copy, Debug)]
pub struct Problem<'a, M, const N: usize> {
    /// The plant model.
    pub model: &'a M,
    /// `x(0)`.
    pub x0: SVector<f64, N>,
    /// `x(tf)`.
    pub xf: SVector<f64, N>,
}

/// The result of a search.
#[derive(Clone, Debug)]
pub struct Solution<const N: usize, const K: usize> {
    /// How the search ended.
    pub status: Status,
    /// The schedule (zero-length intervals removed).
    pub schedule: Schedule<K>,
    /// Final time.
    pub tf: f64,
    /// `x(tf)` of the schedule.
    pub terminal_state: SVector<f64, N>,
    /// `‖e‖∞` (terminal error, and equal-duration rows with several inputs).
    pub terminal_error: f64,
    /// `‖(I − A⁺A)∇w‖∞` at the last linearisation.
    pub projected_gradient: f64,
    /// Iterations taken.
    pub iterations: usize,
    /// Trajectory passes (with and without the Jacobian).
    pub trajectory_passes: usize,
    /// Integrator steps (accepted and rejected) of those passes.
    pub integrator_steps: u64,
    /// Least-squares multipliers `ν` of the constraint rows.
    pub multipliers: Column<K>,
}

/// The Newton strategy approaches with eq. (8) at these gains (four times
/// the paper's: still inside the region where the flow of (8) is followed
/// on the acrobot, where `(0.5, 0.1)` already strays to another stationary
/// point) ...
const APPROACH_GAINS: (f64, f64) = (0.2, 0.05);
/// A Hessian differenced for a step that the line search shortened is kept
/// for this many iterations (the iterate moved little).
const HESSIAN_REUSE_SHORT: usize = 4;

/// The approach's gains grow up to this multiple (`k_r = 1`) ...
const APPROACH_SCALE_MAX: f64 = 5.0;
/// No interval changes by more than this fraction of `tf` in one approach
/// step. On the cold-start suite's far oscillator starts (equal half-period
/// guesses, whose switch columns are parallel) a quarter lets three of 19
/// converge to stationary points 2.4 times too long; a tenth verifies all.
const APPROACH_STEP_MAX: f64 = 0.1;
/// ... once `‖e‖∞` is below this fraction of its initial value. On the
/// cold-start suite (`bench/suite.sh`) a fraction of 1 (always) verifies
/// 88.1 % of the acrobot cases, 1/5 verifies 95.2 %, as the base gains do.
const APPROACH_SCALE_BELOW: f64 = 0.2;

/// `gains` times `scale`.
fn scaled(gains: (f64, f64), scale: f64) -> (f64, f64) {
    (gains.0 * scale, gains.1 * scale)
}

/// Whether `p` would shorten a free interval below zero.
fn clamps<const K: usize>(schedule: &Schedule<K>, lin: &Linearization<K>, p: &Column<K>) -> bool {
    lin.free
        .iter()
        .enumerate()
        .any(|(c, &i)| schedule.arcs()[i].duration + p[c] < 0.0)
}

/// An approach step as it was made: the schedule it started from, its gain
/// multiple, and the residual before and as the linearisation predicted it.
struct Prediction<const K: usize> {
    from: Schedule<K>,
    scale: f64,
    before: Column<K>,
    expected: Column<K>,
}

/// The approach's next gain multiple after the step `made` reached the
/// residual `actual`: doubled while the linearisation predicts the residual
/// well (the change it missed is at most a quarter of the change it
/// predicted), halved when it misses more than half, back to 1 when the
/// intervals changed or while `‖e‖∞` is above [`APPROACH_SCALE_BELOW`] times
/// its value at the start (far from feasibility, where intervals are
/// deleted and the basin is chosen, the steps stay the base ones). `None`:
/// a lengthened step (multiple above 1) missed by more than half; it is to
/// be retaken at the base gains, so that the search follows the flow of (8)
/// as closely as the fixed-gain approach does. Scaling both gains keeps the direction of (8); only the length of
/// its steps along the flow adapts, as an ODE integrator's step does.
fn next_approach_scale<const K: usize>(
    made: &Prediction<K>,
    now: &Schedule<K>,
    actual: &Column<K>,
    rows: usize,
    first_residual: f64,
) -> Option<f64> {
    let predicted_change = (0..rows)
        .map(|r| (made.expected[r] - made.before[r]).abs())
        .fold(0.0, f64::max);
    let missed = (0..rows)
        .map(|r| (actual[r] - made.expected[r]).abs())
        .fold(0.0, f64::max);
    let strayed = missed > 0.5 * predicted_change;
    if strayed && made.scale > 1.0 {
        return None;
    }
    let residual = (0..rows).map(|r| actual[r].abs()).fold(0.0, f64::max);
    if made.from.len() != now.len() || residual > APPROACH_SCALE_BELOW * first_residual {
        return Some(1.0);
    }
    Some(if missed <= 0.25 * predicted_change {
        (2.0 * made.scale).min(APPROACH_SCALE_MAX)
    } else if strayed {
        (0.5 * made.scale).max(1.0)
    } else {
        made.scale
    })
}

/// ... until `‖e‖∞` and `‖(I − A⁺A)∇w‖∞` are below these, then switches to
/// Newton steps.
const NEWTON_REGION: (f64, f64) = (1e-2, 1e-1);

/// The Newton strategy's approach steps integrate with tolerances no
/// tighter than this: they only have to bring the iterate within
/// [`NEWTON_REGION`], far above the integration error (on the acrobot,
/// 1e-5 against 1e-7 takes the same passes to the same answer, 20 % sooner).
const APPROACH_TOLERANCE: f64 = 1e-5;

/// The Hessian's differences integrate with tolerances no tighter than
/// this: an error of `tol / hessian_step` (1e-2 at the defaults) in the
/// Hessian only turns the Newton phase's quadratic convergence into a fast
/// linear one; on the acrobot it changes neither the iterations nor the
/// result.
const HESSIAN_TOLERANCE: f64 = 1e-6;

/// Iterations without progress in feasibility after which the search is
/// declared stalled: (paper gains, Newton strategy). The Newton strategy's
/// approach gains cut the residual by about a fifth per iteration.
const STALL_WINDOW: (usize, usize) = (200, 50);

/// What the search loop keeps between iterations: allocated once.
struct Workspace<const N: usize, const K: usize> {
    eval: Evaluation<N, K>,
    probe: Evaluation<N, K>,
    integrator: Integrator,
    /// The approach phase's looser integrator.
    coarse: Integrator,
    /// The Hessian's differences' integrator.
    hessian_integrator: Integrator,
    use_coarse: bool,
    passes: usize,
    /// [`Settings::max_solve_steps`].
    budget: u64,
}

fn max_abs<const K: usize>(v: &Column<K>, n: usize) -> f64 {
    (0..n).map(|i| v[i].abs()).fold(0.0, f64::max)
}

fn sum_abs<const K: usize>(v: &Column<K>, n: usize) -> f64 {
    (0..n).map(|i| v[i].abs()).sum()
}

/// Applies `α p` (free coordinates) to the schedule's durations, clamping
/// at zero.
fn apply<const K: usize>(
    schedule: &Schedule<K>,
    lin: &Linearization<K>,
    p: &Column<K>,
    alpha: f64,
) -> Schedule<K> {
    let mut out = schedule.clone();
    for (c, &i) in lin.free.iter().enumerate() {
        let arc = &mut out.arcs_mut()[i];
        arc.duration = (arc.duration + alpha * p[c]).max(0.0);
    }
    out
}

impl<const N: usize, const K: usize> Workspace<N, K> {
    /// Integrator steps of every pass so far.
    fn steps_taken(&self) -> u64 {
        self.integrator.steps_taken()
            + self.coarse.steps_taken()
            + self.hessian_integrator.steps_taken()
    }

    /// After a pass: the solve's step budget not yet spent.
    fn within_budget(&self) -> Result<(), Error> {
        if self.steps_taken() > self.budget {
            return Err(Error::WorkLimit { steps: self.budget });
        }
        Ok(())
    }

    fn residual<M, const R: usize>(
        &mut self,
        problem: &Problem<'_, M, N>,
        s: &Schedule<K>,
    ) -> Result<Column<K>, Error>
    where
        M: ControlAffine<f64, N, R>,
    {
        self.passes += 1;
        let x = simulate::<M, N, R, K>(problem.model, &problem.x0, s, &mut self.integrator)?;
        self.within_budget()?;
        let mut e = Column::<K>::zeros();
        for r in 0..N {
            e[r] = x[r] - problem.xf[r];
        }
        for j in 1..R {
            e[N + j - 1] = s.tf_of(j) - s.tf_of(0);
        }
        Ok(e)
    }

    fn evaluate<M, const R: usize>(
        &mut self,
        problem: &Problem<'_, M, N>,
        s: &Schedule<K>,
    ) -> Result<(), Error>
    where
        M: ControlAffine<f64, N, R>,
    {
        self.passes += 1;
        let integrator = if self.use_coarse {
            &mut self.coarse
        } else {
            &mut self.integrator
        };
        evaluate::<M, N, R, K>(
            problem.model,
            &problem.x0,
            &problem.xf,
            s,
            integrator,
            None,
            &mut self.eval,
        )?;
        self.within_budget()
    }

    /// Forward-difference Hessian of the Lagrangian over the free intervals,
    /// from the Jacobians of passes at [`HESSIAN_TOLERANCE`], the base
    /// point's too, so that both sides of each difference carry the same
    /// integration error.
    fn lagrangian_hessian<M, const R: usize>(
        &mut self,
        problem: &Problem<'_, M, N>,
        s: &Schedule<K>,
        lin: &Linearization<K>,
        h: f64,
    ) -> Result<Block<K>, Error>
    where
        M: ControlAffine<f64, N, R>,
    {
        self.passes += 1;
        evaluate::<M, N, R, K>(
            problem.model,
            &problem.x0,
            &problem.xf,
            s,
            &mut self.hessian_integrator,
            None,
            &mut self.probe,
        )?;
        self.within_budget()?;
        let restricted = |eval: &Evaluation<N, K>| {
            let mut a = Block::<K>::zeros();
            for (cc, &ii) in lin.free.iter().enumerate() {
                for r in 0..lin.rows {
                    a[(r, cc)] = eval.jacobian[(r, ii)];
                }
            }
            a
        };
        let base = lin.lagrangian_gradient(&restricted(&self.probe));
        let mut hess = Block::<K>::zeros();
        for (c, &i) in lin.free.iter().enumerate() {
            let mut perturbed = s.clone();
            perturbed.arcs_mut()[i].duration += h;
            self.passes += 1;
            evaluate::<M, N, R, K>(
                problem.model,
                &problem.x0,
                &problem.xf,
                &perturbed,
                &mut self.hessian_integrator,
                None,
                &mut self.probe,
            )?;
            self.within_budget()?;
            let g = lin.lagrangian_gradient(&restricted(&self.probe));
            for r in 0..lin.len() {
                hess[(r, c)] = (g[r] - base[r]) / h;
            }
        }
        for r in 0..lin.len() {
            for c in (r + 1)..lin.len() {
                let m = 0.5 * (hess[(r, c)] + hess[(c, r)]);
                hess[(r, c)] = m;
                hess[(c, r)] = m;
            }
        }
        Ok(hess)
    }
}

/// Linearises the problem at `eval` over the free intervals, choosing the
/// free set; `gains` are the fixed gains of the step to come, `None` for a
/// Newton step.
///
/// Paper strategy: zero-length intervals that the step would push below
/// zero are held, and the step recomputed, until consistent.
///
/// Newton strategy: zero-length intervals are held unless the iterate is
/// nearly feasible and the bound's multiplier `∂L/∂d_i = ∇w_i + A_iᵀν` is
/// negative, that is, lengthening the interval lowers the Lagrangian; the
/// most negative one is released (one at a time, as an active-set method
/// does).
pub fn linearize<const N: usize, const K: usize>(
    eval: &Evaluation<N, K>,
    schedule: &Schedule<K>,
    gains: Option<(f64, f64)>,
    settings: &Settings,
) -> Linearization<K> {
    let mut held = [false; K];
    if gains.is_none() {
        for (i, arc) in schedule.arcs().iter().enumerate() {
            held[i] = arc.duration == 0.0;
        }
        let lin = Linearization::new(
            eval,
            schedule,
            &active_set::free_mask(schedule, &held),
            settings.rank_tol,
        );
        let mut release = None;
        let mut most = -RELEASE_THRESHOLD;
        for (i, arc) in schedule.arcs().iter().enumerate() {
            if !held[i] {
                continue;
            }
            let mut g = if arc.input == 0 { 1.0 } else { 0.0 };
            for r in 0..eval.rows {
                g += eval.jacobian[(r, i)] * lin.multipliers[r];
            }
            if g < most {
                most = g;
                release = Some(i);
            }
        }
        return match release {
            Some(i) => {
                held[i] = false;
                Linearization::new(
                    eval,
                    schedule,
                    &active_set::free_mask(schedule, &held),
                    settings.rank_tol,
                )
            }
            None => lin,
        };
    }
    loop {
        let free = active_set::free_mask(schedule, &held);
        let lin = Linearization::new(eval, schedule, &free, settings.rank_tol);
        let (k_r, k_n) = gains.unwrap_or((1.0, 1.0));
        let p = lin.paper_step(k_r, k_n);
        let mut changed = false;
        for (c, &i) in lin.free.iter().enumerate() {
            if schedule.arcs()[i].duration == 0.0 && p[c] < 0.0 {
                held[i] = true;
                changed = true;
            }
        }
        if !changed {
            return lin;
        }
    }
}

/// The approach's linearisation `lin` (at `gains`) with one held
/// zero-length interval released, when the free intervals cannot reach
/// feasibility (the least-squares residual `r = e − A A⁺ e` is not small)
/// and lengthening that interval lowers `‖r‖` (`−A_iᵀ r > 0`) and the step
/// at `gains` does lengthen it. This is one active-set step of a
/// bound-constrained least-squares correction: the fixed-gain rule of
/// [`linearize`] holds an interval whose unconstrained step is negative, even
/// when only its growth can remove the residual (the faster axis of the
/// planar double integrator needs a third arc to be slowed to the common
/// `tf`). `None`: no interval qualifies.
fn release_for_feasibility<const N: usize, const K: usize>(
    eval: &Evaluation<N, K>,
    schedule: &Schedule<K>,
    lin: &Linearization<K>,
    gains: (f64, f64),
    settings: &Settings,
) -> Option<Linearization<K>> {
    let mut r = eval.residual;
    for row in 0..lin.rows {
        for c in 0..lin.len() {
            r[row] += lin.jacobian[(row, c)] * lin.correction[c];
        }
    }
    let e_max = max_abs(&eval.residual, eval.rows);
    if max_abs(&r, eval.rows) <= RELEASE_RESIDUAL * e_max {
        return None;
    }
    let mut best: Option<(f64, Linearization<K>)> = None;
    for (i, arc) in schedule.arcs().iter().enumerate() {
        if arc.duration != 0.0 || lin.free.contains(&i) {
            continue;
        }
        let (mut w, mut norm) = (0.0, 0.0);
        for row in 0..eval.rows {
            w -= eval.jacobian[(row, i)] * r[row];
            norm += eval.jacobian[(row, i)] * eval.jacobian[(row, i)];
        }
        if !(w > 0.0 && norm > 0.0) {
            continue;
        }
        let score = w / libm::sqrt(norm);
        if best.as_ref().is_some_and(|(b, _)| *b >= score) {
            continue;
        }
        let mut mask = [false; K];
        for &f in lin.free.iter() {
            mask[f] = true;
        }
        mask[i] = true;
        let candidate = Linearization::new(eval, schedule, &mask, settings.rank_tol);
        let p = candidate.paper_step(gains.0, gains.1);
        let consistent = candidate
            .free
            .iter()
            .enumerate()
            .all(|(c, &f)| schedule.arcs()[f].duration > 0.0 || p[c] >= 0.0);
        let grows = candidate
            .free
            .iter()
            .position(|&f| f == i)
            .is_some_and(|c| p[c] > 0.0);
        if consistent && grows {
            best = Some((score, candidate));
        }
    }
    best.map(|(_, lin)| lin)
}

/// The approach releases a held interval only while the free intervals'
/// least-squares residual is above this fraction of `‖e‖∞`.
const RELEASE_RESIDUAL: f64 = 1e-3;

/// A held zero-length interval is released when its bound multiplier is
/// below minus this.
const RELEASE_THRESHOLD: f64 = 1e-6;

/// What an observer of the search sees once per iteration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Progress {
    /// Iteration number (0 before the first step).
    pub iteration: usize,
    /// Current final time.
    pub tf: f64,
    /// `‖e‖∞`.
    pub terminal_error: f64,
    /// `‖(I − A⁺A)∇w‖∞`.
    pub projected_gradient: f64,
    /// Intervals, trailing zero-length ones included.
    pub intervals: usize,
    /// Free intervals.
    pub free: usize,
}

/// One step of eq. (8) with fixed gains, interval deletion and addition
/// included, from the linearisation [`linearize`] made with the same gains:
/// the solver's paper strategy, and the learning update (12) when the
/// evaluation was taken along a measured trajectory.
pub fn fixed_gain_update<const K: usize>(
    schedule: &Schedule<K>,
    lin: &Linearization<K>,
    k_r: f64,
    k_n: f64,
    settings: &Settings,
) -> Result<Schedule<K>, Error> {
    prepare(
        &apply(schedule, lin, &lin.paper_step(k_r, k_n), 1.0),
        settings,
    )
}

/// Prepares a schedule for the search: deletion of zero-length intervals,
/// merging, and the trailing intervals when `settings.add_intervals`.
pub fn prepare<const K: usize>(
    schedule: &Schedule<K>,
    settings: &Settings,
) -> Result<Schedule<K>, Error> {
    if settings.add_intervals {
        active_set::tidy(schedule, 1e-12 * schedule.tf().max(1.0))
    } else {
        Ok(schedule.normalized())
    }
}

/// Searches for the minimum-time schedule from `initial`.
pub fn solve<M, const N: usize, const R: usize, const K: usize>(
    problem: &Problem<'_, M, N>,
    initial: &Schedule<K>,
    settings: &Settings,
) -> Result<Solution<N, K>, Error>
where
    M: ControlAffine<f64, N, R>,
{
    solve_observed::<M, N, R, K>(problem, initial, settings, &mut |_| {})
}

/// [`solve`], calling `observer` once per iteration.
pub fn solve_observed<M, const N: usize, const R: usize, const K: usize>(
    problem: &Problem<'_, M, N>,
    initial: &Schedule<K>,
    settings: &Settings,
    observer: &mut dyn FnMut(&Progress),
) -> Result<Solution<N, K>, Error>
where
    M: ControlAffine<f64, N, R>,
{
    settings.validate()?;
    crate::error::check_task(problem.x0.as_slice(), problem.xf.as_slice())?;
    crate::model::validate_bounds(&problem.model.input_bounds())?;
    initial.validate()?;
    if initial.inputs() != R {
        return Err(Error::InvalidSchedule {
            reason: "schedule and model have different numbers of inputs",
        });
    }
    if N + R - 1 > K {
        return Err(Error::Capacity {
            what: "constraint rows",
            capacity: K,
        });
    }
    let mut schedule = prepare(initial, settings)?;
    let mut ws = Workspace::<N, K> {
        eval: Evaluation::new(),
        probe: Evaluation::new(),
        integrator: Integrator::new(settings.tolerances, settings.sensitivity)?,
        coarse: Integrator::new(
            Tolerances {
                rtol: settings.tolerances.rtol.max(APPROACH_TOLERANCE),
                atol: settings.tolerances.atol.max(APPROACH_TOLERANCE),
                ..settings.tolerances
            },
            settings.sensitivity,
        )?,
        hessian_integrator: Integrator::new(
            Tolerances {
                rtol: settings.tolerances.rtol.max(HESSIAN_TOLERANCE),
                atol: settings.tolerances.atol.max(HESSIAN_TOLERANCE),
                ..settings.tolerances
            },
            settings.sensitivity,
        )?,
        use_coarse: false,
        passes: 0,
        budget: settings.max_solve_steps,
    };
    // One budget for the solve: each integrator stops at it, and their sum
    // is checked after every pass.
    ws.integrator.set_step_budget(settings.max_solve_steps);
    ws.coarse.set_step_budget(settings.max_solve_steps);
    ws.hessian_integrator
        .set_step_budget(settings.max_solve_steps);
    let mut mu: f64 = 1.0;
    let mut best: Option<(f64, f64, Schedule<K>)> = None;
    let mut status = Status::IterationLimit;
    let mut iterations = 0;
    let mut last = (0.0, 0.0, Column::<K>::zeros());
    let mut newton_phase = false;
    let mut hessian: Option<(heapless::Vec<usize, K>, Block<K>)> = None;
    let mut full_steps = true;
    let mut hessian_age = 0usize;
    // The line search's first trial: twice the step it last accepted.
    let mut first_alpha: f64 = 1.0;
    let mut previous_kkt = f64::INFINITY;
    let mut window = (0usize, f64::INFINITY, f64::INFINITY);
    // The approach's gain multiple, and the residual the last approach step
    // predicted (with the interval count it was made for).
    let mut approach_scale: f64 = 1.0;
    let mut predicted: Option<Prediction<K>> = None;
    let mut first_residual = f64::INFINITY;
    let stall_window = match settings.strategy {
        Strategy::Paper { .. } => STALL_WINDOW.0,
        Strategy::Newton => STALL_WINDOW.1,
    };
    while iterations < settings.max_iterations {
        ws.use_coarse = settings.strategy == Strategy::Newton && !newton_phase;
        ws.evaluate::<M, R>(problem, &schedule)?;
        let feas = max_abs(&ws.eval.residual, ws.eval.rows);
        if iterations == 0 {
            first_residual = feas;
        }
        if let Some(made) = predicted.take() {
            match next_approach_scale(
                &made,
                &schedule,
                &ws.eval.residual,
                ws.eval.rows,
                first_residual,
            ) {
                Some(scale) => approach_scale = scale,
                None => {
                    // A lengthened step that strayed from the flow: retaken
                    // from where it started at the base gains.
                    schedule = made.from;
                    approach_scale = 1.0;
                    continue;
                }
            }
        }
        let mut gains = match settings.strategy {
            Strategy::Paper { k_r, k_n } => Some((k_r, k_n)),
            Strategy::Newton if newton_phase => None,
            Strategy::Newton => Some(scaled(APPROACH_GAINS, approach_scale)),
        };
        let mut lin = linearize(&ws.eval, &schedule, gains, settings);
        if let (Strategy::Newton, Some((k_r, k_n))) = (settings.strategy, gains) {
            // A longer approach step that would shorten an interval to zero
            // is taken at the base gains: deletions follow the flow of (8).
            if approach_scale > 1.0 && clamps(&schedule, &lin, &lin.paper_step(k_r, k_n)) {
                approach_scale = 1.0;
                gains = Some(APPROACH_GAINS);
                lin = linearize(&ws.eval, &schedule, gains, settings);
            }
            let at = gains.unwrap_or(APPROACH_GAINS);
            if let Some(released) = release_for_feasibility(&ws.eval, &schedule, &lin, at, settings)
            {
                lin = released;
            }
        }
        let opt = max_abs(&lin.projected_gradient, lin.len());
        last = (feas, opt, lin.multipliers);
        observer(&Progress {
            iteration: iterations,
            tf: schedule.tf(),
            terminal_error: feas,
            projected_gradient: opt,
            intervals: schedule.len(),
            free: lin.len(),
        });
        if best
            .as_ref()
            .is_none_or(|(f, t, _)| feas < *f || (feas == *f && schedule.tf() < *t))
        {
            best = Some((feas, schedule.tf(), schedule.clone()));
        }
        // Stalled: infeasible, and neither the residual nor tf has fallen by
        // a thousandth over a window of iterations (an approach that trades
        // feasibility for time while it shortens tf is progressing).
        if feas > settings.feasibility_tol {
            if feas < 0.999 * window.1 || schedule.tf() < 0.999 * window.2 {
                window = (iterations, window.1.min(feas), window.2.min(schedule.tf()));
            } else if iterations - window.0 >= stall_window {
                status = Status::Stalled;
                break;
            }
        }
        if feas <= settings.feasibility_tol && opt <= settings.optimality_tol {
            status = Status::Converged;
            break;
        }
        if settings.strategy == Strategy::Newton
            && !newton_phase
            && feas <= NEWTON_REGION.0
            && opt <= NEWTON_REGION.1
        {
            // Re-linearise with the Newton phase's active set.
            newton_phase = true;
            continue;
        }
        iterations += 1;
        let next = match gains {
            Some((mut k_r, mut k_n)) => {
                if settings.strategy == Strategy::Newton {
                    // Near a degenerate schedule (parallel switch columns,
                    // as in equal half-periods of an oscillator) A⁺e is huge:
                    // the approach step is shortened to APPROACH_STEP_MAX tf.
                    let longest = max_abs(&lin.paper_step(k_r, k_n), lin.len());
                    let cap = APPROACH_STEP_MAX * schedule.tf();
                    if longest > cap {
                        k_r *= cap / longest;
                        k_n *= cap / longest;
                    }
                    let p = lin.paper_step(k_r, k_n);
                    let mut expected = ws.eval.residual;
                    for r in 0..lin.rows {
                        for c in 0..lin.len() {
                            expected[r] += lin.jacobian[(r, c)] * p[c];
                        }
                    }
                    predicted = Some(Prediction {
                        from: schedule.clone(),
                        scale: approach_scale,
                        before: ws.eval.residual,
                        expected,
                    });
                }
                fixed_gain_update(&schedule, &lin, k_r, k_n, settings)?
            }
            None => {
                // The Lagrangian's Hessian changes little near a minimum:
                // it is differenced again unless the free intervals are the
                // same and either the optimality error (‖e‖∞ +
                // ‖(I − A⁺A)∇w‖∞) fell at least fourfold or the last step
                // was shortened by the line search (the iterate moved
                // little; for at most HESSIAN_REUSE_SHORT iterations).
                let reuse = match &hessian {
                    Some((free, _)) => {
                        *free == lin.free
                            && (opt + feas < 0.25 * previous_kkt
                                || (!full_steps && hessian_age < HESSIAN_REUSE_SHORT))
                    }
                    None => false,
                };
                previous_kkt = opt + feas;
                hessian_age += 1;
                if !reuse {
                    let h = ws.lagrangian_hessian::<M, R>(
                        problem,
                        &schedule,
                        &lin,
                        settings.hessian_step,
                    )?;
                    hessian = Some((lin.free.clone(), h));
                    hessian_age = 0;
                }
                let p = match &hessian {
                    Some((_, h)) => lin.newton_step(h),
                    None => lin.correction,
                };
                match newton_line_search::<M, N, R, K>(
                    &mut ws,
                    problem,
                    &schedule,
                    &lin,
                    &p,
                    &mut mu,
                    first_alpha,
                )? {
                    Some((s, alpha)) => {
                        full_steps = alpha == 1.0;
                        first_alpha = (2.0 * alpha).min(1.0);
                        s
                    }
                    None => {
                        status = Status::Stalled;
                        break;
                    }
                }
            }
        };
        schedule = prepare(&next, settings)?;
    }
    // The final iterate when converged or stalled; the best one otherwise.
    if status == Status::IterationLimit {
        if let Some((_, _, s)) = best {
            schedule = s;
            ws.use_coarse = false;
            ws.evaluate::<M, R>(problem, &schedule)?;
            let gains = match settings.strategy {
                Strategy::Paper { k_r, k_n } => Some((k_r, k_n)),
                Strategy::Newton => None,
            };
            let lin = linearize(&ws.eval, &schedule, gains, settings);
            last = (
                max_abs(&ws.eval.residual, ws.eval.rows),
                max_abs(&lin.projected_gradient, lin.len()),
                lin.multipliers,
            );
        }
    }
    let terminal_state = ws.eval.terminal;
    Ok(Solution {
        status,
        tf: schedule.tf(),
        schedule: schedule.normalized(),
        terminal_state,
        terminal_error: last.0,
        projected_gradient: last.1,
        iterations,
        trajectory_passes: ws.passes,
        integrator_steps: ws.steps_taken(),
        multipliers: last.2,
    })
}

/// Backtracking on `φ = tf + μ‖e‖₁` along `p` from `first` (at most 1),
/// limited to the boundary `d ≥ 0`, with one second-order correction at the
/// first trial. Returns the accepted schedule and step fraction.
fn newton_line_search<M, const N: usize, const R: usize, const K: usize>(
    ws: &mut Workspace<N, K>,
    problem: &Problem<'_, M, N>,
    schedule: &Schedule<K>,
    lin: &Linearization<K>,
    p: &Column<K>,
    mu: &mut f64,
    first: f64,
) -> Result<Option<(Schedule<K>, f64)>, Error>
where
    M: ControlAffine<f64, N, R>,
{
    let rows = ws.eval.rows;
    let e1 = sum_abs(&ws.eval.residual, rows);
    let slope_tf: f64 = (0..lin.len()).map(|c| lin.cost_gradient[c] * p[c]).sum();
    let needed = if e1 > 0.0 && slope_tf > 0.0 {
        2.0 * slope_tf / e1
    } else {
        0.0
    };
    *mu = mu
        .max(1.1 * max_abs(&lin.multipliers, rows) + 1e-3)
        .max(needed);
    let phi0 = schedule.tf() + *mu * e1;
    let slope = slope_tf - *mu * e1;
    let mut alpha_max: f64 = 1.0;
    for (c, &i) in lin.free.iter().enumerate() {
        if p[c] < 0.0 {
            alpha_max = alpha_max.min(schedule.arcs()[i].duration / -p[c]);
        }
    }
    let mut alpha = alpha_max.min(first);
    for attempt in 0..40 {
        let trial = apply(schedule, lin, p, alpha);
        let accepted = match ws.residual::<M, R>(problem, &trial) {
            Ok(e) => {
                let phi = trial.tf() + *mu * sum_abs(&e, rows);
                if phi <= phi0 + 1e-4 * alpha * slope {
                    return Ok(Some((trial, alpha)));
                }
                // Second-order correction: −A⁺ e at the trial point.
                if attempt == 0 {
                    let soc = lin.svd.solve(&e);
                    let mut p2 = *p;
                    for c in 0..lin.len() {
                        p2[c] = alpha * p[c] - soc[c];
                    }
                    let corrected = apply(schedule, lin, &p2, 1.0);
                    if let Ok(e2) = ws.residual::<M, R>(problem, &corrected) {
                        let phi2 = corrected.tf() + *mu * sum_abs(&e2, rows);
                        if phi2 <= phi0 + 1e-4 * alpha * slope {
                            return Ok(Some((corrected, alpha)));
                        }
                    }
                }
                false
            }
            // A trial the integrator cannot finish is simply too long a step.
            Err(Error::NonFinite { .. } | Error::StepSizeUnderflow | Error::TooManySteps) => false,
            Err(other) => return Err(other),
        };
        let _ = accepted;
        alpha *= 0.5;
        if alpha < 1e-12 {
            break;
        }
    }
    Ok(None)
}
