//! Trajectories of a schedule, and the terminal Jacobian of eq. (9)–(10).
//!
//! The schedule is cut into *segments* on which every input is constant
//! (the union of all inputs' switching instants up to `T = tf`). On each
//! segment the state is integrated with its state-transition matrix
//! `Φ_b` (eq. 10); the chain rule `P_b = Φ(T, τ_b) = P_{b+1} Φ_b` runs
//! backwards from `P = I` at `T`.
//!
//! Lengthening interval `i` of input `j` by `δ` delays every later switch of
//! that input by `δ`. A switch of input `j` at `s` from level `a` to level
//! `b` contributes `w = Φ(T, s) g_j(x(s)) (a − b)`, and for input 0 (whose
//! duration is `T`) the final time moves too, adding `ẋ(T)`. Hence
//!
//! ```text
//! ∂x(T)/∂d_{j,i} = Σ_{k ≥ i} w_{j,k} + [j = 0] ẋ(T)
//! ```
//!
//! which for one input telescopes to the paper's column
//! `(∂x(tf)/∂x_i) ẋ_i` of eq. (9) (in durations `d = |Δt|`; the signed form
//! multiplies by `sgn Δt_i`). With several inputs, `tf_j − tf_0 = 0` for
//! `j ≥ 1` are appended as constraint rows (the equal-duration constraints);
//! another input's switch that falls at or after `T` has no effect.
//!
//! [`MeasuredStates`] lets the same pass run along a *measured* trajectory
//! (eq. 12): the model's `∂f/∂x` and `ẋ` are then evaluated at interpolated
//! measured states instead of integrated ones.

use heapless::Vec;
use nalgebra::{SMatrix, SVector};

use crate::integrate::{Integrator, Stats};
use crate::linalg::{Block, Column};
use crate::schedule::Schedule;
use crate::{ControlAffine, Error, Level};

/// Relative tolerance under which two switching instants coincide.
const TIE: f64 = 1e-12;

/// A measured trajectory the terminal Jacobian can be evaluated along.
pub trait MeasuredStates<const N: usize> {
    /// The measured state at `t` (interpolated between samples).
    fn state_at(&self, t: f64) -> SVector<f64, N>;
    /// The measured terminal state.
    fn terminal(&self) -> SVector<f64, N>;
    /// The sample spacing: the transition matrix along the measurement is
    /// integrated with fixed RK4 steps no longer than this (an adaptive step
    /// would chase the measurement noise).
    fn spacing(&self) -> f64;
}

/// Integrates `Φ̇ = J(x_m(t), u) Φ` over `[t0, t0 + duration]` with fixed
/// RK4 steps of at most `h_max`.
fn transition_along<M, const N: usize, const R: usize>(
    model: &M,
    measured: &dyn MeasuredStates<N>,
    u: &SVector<f64, R>,
    t0: f64,
    duration: f64,
    h_max: f64,
) -> Result<SMatrix<f64, N, N>, Error>
where
    M: ControlAffine<f64, N, R>,
{
    let steps = libm::ceil(duration / h_max).max(1.0) as usize;
    let h = duration / steps as f64;
    let mut phi = SMatrix::<f64, N, N>::identity();
    let jac = |t: f64| model.jacobian(&measured.state_at(t), u);
    let mut j_start = jac(t0)?;
    for k in 0..steps {
        let t = t0 + k as f64 * h;
        let j_mid = jac(t + 0.5 * h)?;
        let j_end = jac(t + h)?;
        let k1 = j_start * phi;
        let k2 = j_mid * (phi + k1 * (0.5 * h));
        let k3 = j_mid * (phi + k2 * (0.5 * h));
        let k4 = j_end * (phi + k3 * h);
        phi += (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0);
        j_start = j_end;
    }
    Ok(phi)
}

/// The input vector for the given levels.
pub fn input_vector<const R: usize>(
    bounds: &(SVector<f64, R>, SVector<f64, R>),
    levels: &[Level; R],
) -> SVector<f64, R> {
    SVector::from_fn(|j, _| levels[j].pick(bounds.0[j], bounds.1[j]))
}

/// One piece of a schedule on which every input is constant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment<const R: usize> {
    /// Start time.
    pub start: f64,
    /// Duration (positive).
    pub duration: f64,
    /// Every input's level.
    pub levels: [Level; R],
}

/// The segments of a schedule, and for every interval the index of the
/// segment boundary at which it ends (`None`: at or past `T` for an input
/// other than 0, so without effect).
#[derive(Clone, Debug)]
pub struct Plan<const R: usize, const K: usize> {
    /// The segments, in time order.
    pub segments: Vec<Segment<R>, K>,
    /// Per interval (in schedule order): the boundary it ends on; boundary
    /// `b` is the start of segment `b`, boundary `segments.len()` is `T`.
    pub ends: Vec<Option<usize>, K>,
    /// `T`, input 0's total duration.
    pub tf: f64,
}

impl<const R: usize, const K: usize> Plan<R, K> {
    /// Where segment `b` ends: the next segment's start, or `T` after the
    /// last, exactly (`start + duration` can round off by an ulp, and then
    /// pieces of one trajectory integrated by different parties, a
    /// co-simulation master's steps among them, no longer meet).
    pub fn end(&self, b: usize) -> f64 {
        self.segments.get(b + 1).map_or(self.tf, |s| s.start)
    }

    /// Cuts a schedule into segments. Fails on a malformed schedule.
    pub fn new(schedule: &Schedule<K>) -> Result<Self, Error> {
        schedule.validate()?;
        if schedule.inputs() != R {
            return Err(Error::InvalidSchedule {
                reason: "schedule and model have different numbers of inputs",
            });
        }
        let tf = schedule.tf();
        let tie = TIE * tf.max(1.0);
        let mut times: Vec<f64, K> = Vec::new();
        let mut ends: Vec<Option<usize>, K> = Vec::new();
        // Arc end times, then the sorted, de-duplicated boundary set.
        let mut arc_end: Vec<f64, K> = Vec::new();
        for j in 0..R {
            let mut t = 0.0;
            for arc in schedule.arcs_of(j) {
                t += arc.duration;
                let _ = arc_end.push(t); // same length as the schedule
            }
        }
        for (a, &t) in arc_end.iter().enumerate() {
            let input = schedule.arcs()[a].input;
            if t <= tie || (input != 0 && t >= tf - tie) || t > tf + tie {
                continue;
            }
            let t = t.min(tf);
            if !times.iter().any(|&b| (b - t).abs() <= tie) && (tf - t).abs() > tie {
                times.push(t).map_err(|_| Error::Capacity {
                    what: "segments",
                    capacity: K,
                })?;
            }
        }
        times.sort_unstable_by(f64::total_cmp);
        for (a, &t) in arc_end.iter().enumerate() {
            let input = schedule.arcs()[a].input;
            let end = if t <= tie {
                Some(0)
            } else if (tf - t).abs() <= tie || t > tf {
                (input == 0).then_some(times.len() + 1)
            } else {
                times
                    .iter()
                    .position(|&b| (b - t).abs() <= tie)
                    .map(|p| p + 1)
            };
            let _ = ends.push(end);
        }
        let mut segments: Vec<Segment<R>, K> = Vec::new();
        let mut start = 0.0;
        for b in 0..=times.len() {
            let stop = if b < times.len() { times[b] } else { tf };
            let mid = 0.5 * (start + stop);
            let mut levels = [Level::Upper; R];
            for (j, level) in levels.iter_mut().enumerate() {
                *level = schedule.level_at(j, mid).unwrap_or(Level::Upper);
            }
            segments
                .push(Segment {
                    start,
                    duration: stop - start,
                    levels,
                })
                .map_err(|_| Error::Capacity {
                    what: "segments",
                    capacity: K,
                })?;
            start = stop;
        }
        // Ends were indexed as boundary positions + 1 over `times`; boundary
        // 0 is t = 0, boundary p + 1 is times[p], the last is T.
        for e in ends.iter_mut().flatten() {
            *e = (*e).min(segments.len());
        }
        Ok(Self { segments, ends, tf })
    }
}

/// Simulates a schedule from `x0`; returns the terminal state.
pub fn simulate<M, const N: usize, const R: usize, const K: usize>(
    model: &M,
    x0: &SVector<f64, N>,
    schedule: &Schedule<K>,
    integrator: &mut Integrator,
) -> Result<SVector<f64, N>, Error>
where
    M: ControlAffine<f64, N, R>,
{
    let mut x = *x0;
    simulate_sampled::<M, N, R, K>(model, x0, schedule, integrator, None, &mut |_, xs| {
        x = *xs;
        Ok(())
    })?;
    Ok(x)
}

/// The number of samples [`simulate_sampled`] takes of a schedule of final
/// time `tf` every `period` seconds: `t = 0`, every `j·period < tf` (less
/// the tie tolerance) and `tf`. Computed arithmetically, so that a tiny
/// period or a huge `tf` is refused before anything is integrated: more
/// than `limit` samples is [`Error::Capacity`] (`what` names the buffer).
pub fn sample_count(
    tf: f64,
    period: f64,
    limit: usize,
    what: &'static str,
) -> Result<usize, Error> {
    if !(period.is_finite() && period > 0.0) {
        return Err(Error::InvalidSettings {
            reason: "sample period must be positive and finite",
        });
    }
    if !(tf.is_finite() && tf >= 0.0) {
        return Err(Error::NonFinite { what: "final time" });
    }
    let full = Error::Capacity {
        what,
        capacity: limit,
    };
    // Samples strictly inside: j = 1, 2, … with j·period < end.
    let end = tf - TIE * tf.max(1.0);
    let estimate = end / period;
    // Beyond every capacity a fixed buffer can have, whatever the rounding
    // (NaN cannot occur: both operands are finite and the period positive).
    if estimate >= limit as f64 + 2.0 {
        return Err(full);
    }
    let mut inner = libm::floor(estimate.max(0.0)) as usize;
    // The rounding of the division: settle on the count the loop takes.
    while inner > 0 && inner as f64 * period >= end {
        inner -= 1;
    }
    while (inner + 1) as f64 * period < end {
        inner += 1;
    }
    let count = inner + 2;
    if count > limit {
        return Err(full);
    }
    Ok(count)
}

/// What [`simulate_sampled`] hands each sample `(t, x(t))` to; an error
/// stops the simulation.
pub type SampleSink<'a, const N: usize> =
    dyn FnMut(f64, &SVector<f64, N>) -> Result<(), Error> + 'a;

/// Simulates a schedule from `x0`, calling `sample(t, x)` at `t = 0`, at
/// every multiple of `period` (when given) and at `T`; the first error
/// `sample` returns (a full buffer, say) stops the simulation.
pub fn simulate_sampled<M, const N: usize, const R: usize, const K: usize>(
    model: &M,
    x0: &SVector<f64, N>,
    schedule: &Schedule<K>,
    integrator: &mut Integrator,
    period: Option<f64>,
    sample: &mut SampleSink<'_, N>,
) -> Result<Stats, Error>
where
    M: ControlAffine<f64, N, R>,
{
    simulate_sampled_lagged::<M, N, R, K>(model, x0, schedule, integrator, period, 0.0, sample)
}

/// [`simulate_sampled`] on a plant whose actuators lag: the dynamics see
/// the schedule's input through a first-order filter of time constant
/// `lag` (s), `τ u̇_a = u − u_a` from `u_a(0) = 0`, which within a segment
/// of constant `u` is `u_a(t) = u + (u_a(t_s) − u) e^{−(t − t_s)/τ}` in
/// closed form (`lag = 0`: no lag, the input as scheduled). An effect no
/// model of the registry has: a plant the learners must land on without
/// being able to identify it (issue 23).
pub fn simulate_sampled_lagged<M, const N: usize, const R: usize, const K: usize>(
    model: &M,
    x0: &SVector<f64, N>,
    schedule: &Schedule<K>,
    integrator: &mut Integrator,
    period: Option<f64>,
    lag: f64,
    sample: &mut SampleSink<'_, N>,
) -> Result<Stats, Error>
where
    M: ControlAffine<f64, N, R>,
{
    if !(lag.is_finite() && lag >= 0.0) {
        return Err(Error::InvalidSettings {
            reason: "input lag must be finite and non-negative",
        });
    }
    crate::error::check_state(x0.as_slice(), "initial state")?;
    if let Some(p) = period {
        if !(p.is_finite() && p > 0.0) {
            return Err(Error::InvalidSettings {
                reason: "sample period must be positive and finite",
            });
        }
    }
    let plan = Plan::<R, K>::new(schedule)?;
    let bounds = model.input_bounds();
    crate::model::validate_bounds(&bounds)?;
    integrator.reset();
    let mut stats = Stats::default();
    let mut state = (*x0, SMatrix::<f64, N, 0>::zeros());
    sample(0.0, x0)?;
    let mut next_sample = 1usize;
    // The actuators' output at the start of the segment.
    let mut applied = SVector::<f64, R>::zeros();
    for (b, seg) in plan.segments.iter().enumerate() {
        let u = input_vector(&bounds, &seg.levels);
        let (start, from) = (seg.start, applied);
        let actuated = |t: f64| {
            if lag == 0.0 {
                u
            } else {
                u + (from - u) * libm::exp(-(t - start) / lag)
            }
        };
        let mut rhs = |t: f64, x: &SVector<f64, N>, m: &SMatrix<f64, N, 0>| {
            Ok((model.dynamics(x, &actuated(t))?, *m))
        };
        let stop = plan.end(b);
        applied = actuated(stop);
        let mut t = seg.start;
        if let Some(p) = period {
            while (next_sample as f64) * p < stop - TIE * plan.tf.max(1.0) {
                // A sample within the tie tolerance of the previous
                // segment's end is taken, and recorded, at this segment's
                // start (not after a sliver of a step: a co-simulation
                // master merges the two instants into one step too).
                let nominal = next_sample as f64 * p;
                let ts = if nominal - t <= TIE * plan.tf.max(1.0) {
                    t
                } else {
                    nominal
                };
                stats += integrator.integrate(&mut rhs, &mut state, t, ts - t)?;
                t = ts;
                sample(t, &state.0)?;
                next_sample += 1;
            }
        }
        stats += integrator.integrate(&mut rhs, &mut state, t, stop - t)?;
    }
    if period.is_some_and(|p| (next_sample as f64 * p - plan.tf).abs() <= TIE * plan.tf.max(1.0)) {
        next_sample += 1;
    }
    let _ = next_sample;
    sample(plan.tf, &state.0)?;
    Ok(stats)
}

/// The terminal state, residual and terminal Jacobian of a schedule.
#[derive(Clone, Debug)]
pub struct Evaluation<const N: usize, const K: usize> {
    /// `x(T)`, integrated or measured.
    pub terminal: SVector<f64, N>,
    /// Constraint residual: `x(T) − xf`, then `tf_j − tf_0` for `j ≥ 1`.
    pub residual: Column<K>,
    /// `∂(residual)/∂d`, rows as `residual`, one column per interval.
    pub jacobian: Block<K>,
    /// Rows in use: `N + R − 1`.
    pub rows: usize,
    /// Columns in use: the number of intervals.
    pub cols: usize,
    /// `Φ(T, 0)`, for the initial costate of eq. (11).
    pub transition: SMatrix<f64, N, N>,
    /// The final time `T`.
    pub tf: f64,
    /// Integrator work.
    pub stats: Stats,
}

impl<const N: usize, const K: usize> Evaluation<N, K> {
    /// An empty evaluation, to be filled by [`evaluate`].
    pub fn new() -> Self {
        Self {
            terminal: SVector::zeros(),
            residual: Column::zeros(),
            jacobian: Block::zeros(),
            rows: 0,
            cols: 0,
            transition: SMatrix::identity(),
            tf: 0.0,
            stats: Stats::default(),
        }
    }
}

impl<const N: usize, const K: usize> Default for Evaluation<N, K> {
    fn default() -> Self {
        Self::new()
    }
}

/// Computes the terminal state, the residual and the terminal Jacobian
/// (9)–(10) of `schedule`, along the model's own trajectory from `x0` or,
/// with `measured`, along a measured one (eq. 12).
#[allow(clippy::too_many_arguments)]
pub fn evaluate<M, const N: usize, const R: usize, const K: usize>(
    model: &M,
    x0: &SVector<f64, N>,
    xf: &SVector<f64, N>,
    schedule: &Schedule<K>,
    integrator: &mut Integrator,
    measured: Option<&dyn MeasuredStates<N>>,
    out: &mut Evaluation<N, K>,
) -> Result<(), Error>
where
    M: ControlAffine<f64, N, R>,
{
    crate::error::check_state(x0.as_slice(), "initial state")?;
    crate::error::check_state(xf.as_slice(), "target state")?;
    let rows = N + R - 1;
    if rows > K || schedule.len() > K {
        return Err(Error::Capacity {
            what: "terminal Jacobian",
            capacity: K,
        });
    }
    let plan = Plan::<R, K>::new(schedule)?;
    let bounds = model.input_bounds();
    crate::model::validate_bounds(&bounds)?;
    integrator.reset();
    let nseg = plan.segments.len();
    // States at boundaries and per-segment transition matrices.
    let mut xs: Vec<SVector<f64, N>, K> = Vec::new();
    let mut phis: Vec<SMatrix<f64, N, N>, K> = Vec::new();
    let capacity = Error::Capacity {
        what: "segments",
        capacity: K,
    };
    let mut stats = Stats::default();
    let mut x = *x0;
    for seg in plan.segments.iter() {
        xs.push(measured.map_or(x, |m| m.state_at(seg.start)))
            .map_err(|_| capacity)?;
        let u = input_vector(&bounds, &seg.levels);
        let mut state = (x, SMatrix::<f64, N, N>::identity());
        match measured {
            None => {
                let mut rhs = |_: f64, x: &SVector<f64, N>, m: &SMatrix<f64, N, N>| {
                    let (dx, jac) = model.dynamics_and_jacobian(x, &u)?;
                    Ok((dx, jac * m))
                };
                stats += integrator.integrate(&mut rhs, &mut state, seg.start, seg.duration)?;
            }
            Some(meas) => {
                let spacing = meas.spacing();
                if !(spacing.is_finite() && spacing > 0.0) {
                    return Err(Error::BadMeasurement {
                        reason: "sample spacing must be positive",
                    });
                }
                state.1 = transition_along(model, meas, &u, seg.start, seg.duration, spacing)?;
            }
        }
        x = state.0;
        phis.push(state.1).map_err(|_| capacity)?;
    }
    let terminal = measured.map_or(x, |m| m.terminal());
    crate::error::check_finite(terminal.as_slice(), "terminal state")?;
    // P_b = Φ(T, τ_b) = Φ(T, τ_{b+1}) Φ_b, backwards from P = I at T.
    let mut transition_to_end: Vec<SMatrix<f64, N, N>, K> = Vec::new();
    for _ in 0..nseg {
        transition_to_end
            .push(SMatrix::identity())
            .map_err(|_| capacity)?;
    }
    let mut suffix = SMatrix::<f64, N, N>::identity();
    for b in (0..nseg).rev() {
        suffix *= phis[b];
        transition_to_end[b] = suffix;
    }
    out.transition = suffix;
    let boundary_state = |b: usize| -> SVector<f64, N> {
        if b == nseg {
            terminal
        } else {
            xs[b]
        }
    };
    let transition_at = |b: usize| -> SMatrix<f64, N, N> {
        if b == nseg {
            SMatrix::identity()
        } else {
            transition_to_end[b]
        }
    };
    out.jacobian = Block::zeros();
    out.residual = Column::zeros();
    for r in 0..N {
        out.residual[r] = terminal[r] - xf[r];
    }
    // Switch contributions w of every interval's end (zero where the input
    // does not switch or the switch has no effect).
    let mut switch: Vec<SVector<f64, N>, K> = Vec::new();
    for (a, arc) in schedule.arcs().iter().enumerate() {
        let j = arc.input;
        let next = schedule.arcs().get(a + 1).filter(|n| n.input == j);
        let mut w = SVector::<f64, N>::zeros();
        if let (Some(next), Some(b)) = (next, plan.ends[a]) {
            if next.level != arc.level {
                let g = model.input_matrix(&boundary_state(b))?;
                let jump = arc.level.pick(bounds.0[j], bounds.1[j])
                    - next.level.pick(bounds.0[j], bounds.1[j]);
                w = transition_at(b) * g.column(j) * jump;
            }
        }
        switch.push(w).map_err(|_| capacity)?;
    }
    for (a, arc) in schedule.arcs().iter().enumerate() {
        let j = arc.input;
        let range = schedule.range_of(j);
        let column = if j == 0 {
            // Eq. (9): Φ(T, t_i) ẋ_i with ẋ_i the right side at the end of
            // interval i with its own input (at measured states along a
            // measurement) and the other inputs as they are just after t_i,
            // less the switches of the other inputs after t_i, which do not
            // move with input 0's.
            let b = plan.ends[a].unwrap_or(nseg);
            let mut levels = plan.segments[b.min(nseg - 1)].levels;
            levels[0] = arc.level;
            let mut col = transition_at(b)
                * model.dynamics(&boundary_state(b), &input_vector(&bounds, &levels))?;
            for (o, other) in schedule.arcs().iter().enumerate() {
                if other.input != 0 && plan.ends[o].is_some_and(|bo| bo > b) {
                    col -= switch[o];
                }
            }
            col
        } else {
            // Every later switch of input j moves with it.
            (a..range.end).map(|k| switch[k]).sum()
        };
        for r in 0..N {
            out.jacobian[(r, a)] = column[r];
        }
        if j > 0 {
            out.jacobian[(N + j - 1, a)] = 1.0;
        } else {
            for jj in 1..R {
                out.jacobian[(N + jj - 1, a)] = -1.0;
            }
        }
    }
    for j in 1..R {
        out.residual[N + j - 1] = schedule.tf_of(j) - schedule.tf_of(0);
    }
    out.terminal = terminal;
    out.rows = rows;
    out.cols = schedule.len();
    out.tf = plan.tf;
    out.stats = stats;
    crate::error::check_finite(out.jacobian.as_slice(), "terminal Jacobian")?;
    Ok(())
}
