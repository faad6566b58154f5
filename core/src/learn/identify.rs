//! Parameter identification from measured trajectories, for the learner
//! that reaches the plant's true optimum ([`super::exact`]).
//!
//! A model family exposes a parameter vector `θ ∈ R^P` in which it is
//! identifiable ([`Identifiable`]). Windows of `H` consecutive samples that
//! lie inside one constant-input segment give prediction residuals
//!
//! ```text
//! r_k(θ) = x_m(t_{k+H}) − φ_θ(x_m(t_k), u, t_{k+H} − t_k)
//! ```
//!
//! (`φ_θ` the model's flow, by RK4 with two steps per sample interval), and
//! `θ` minimises `Σ_k ‖r_k(θ)‖²` by Gauss–Newton with Levenberg–Marquardt
//! damping; `∂r/∂θ` analytically (RK4 carrying `∂x/∂θ`) where the model
//! offers `∂f/∂θ`, by forward differences otherwise. Starting each window from a
//! measured state keeps the problem well conditioned where a simulation
//! over the whole trial (7.5 s of a swinging double pendulum) would not be.
//!
//! The windows are independent, so they are stepped in lockstep,
//! [`LANES`] at a time ([`Identifiable::batched`]): a compiled model
//! evaluates its tape once for the four points, which hides the
//! interpreter's latency behind independent work; each lane's arithmetic
//! is its window's alone, so the result does not depend on the batching.

use nalgebra::{SMatrix, SVector};

use super::measurement::Measurement;
use crate::integrate::rk4_step;
use crate::limits::MAX_INPUTS;
use crate::linalg::{symmetric_eigen, Block, Column};
use crate::schedule::Schedule;
use crate::trajectory::{input_vector, sample_count, Plan, Segment};
use crate::{ControlAffine, Error};

/// A model family with `P` identifiable parameters.
pub trait Identifiable<const N: usize, const R: usize, const P: usize>:
    ControlAffine<f64, N, R> + Sized
{
    /// The current parameter vector.
    fn parameters(&self) -> [f64; P];
    /// A model of the same family with other parameters (validated).
    fn with_parameters(&self, theta: &[f64; P]) -> Result<Self, Error>;

    /// How many of the `P` entries are the model's own (the first ones):
    /// a model identified at a wider `P` than it has (a compiled model, at
    /// one `P` for every file) pads `θ` with entries it ignores, whose
    /// columns of `∂f/∂θ` are zero. [`identify`] leaves them alone, so
    /// that its cost follows the model's own count, not `P`.
    fn identified(&self) -> usize {
        P
    }

    /// `(f, ∂f/∂x, ∂f/∂θ)` at `(x, u)`, where the model has `∂f/∂θ` in
    /// closed form. `None` (the default): [`identify`] differences the
    /// parameters instead, `P` extra predictions per window.
    #[allow(clippy::type_complexity)]
    fn parameter_sensitivity(
        &self,
        _x: &SVector<f64, N>,
        _u: &SVector<f64, R>,
    ) -> Option<Result<(SVector<f64, N>, SMatrix<f64, N, N>, SMatrix<f64, N, P>), Error>> {
        None
    }

    /// [`Identifiable::parameter_sensitivity`], `∂f/∂x` into `jx` and
    /// `∂f/∂θ` into `jp`, for the identification's inner loop. The default
    /// copies; a model identified at a wider `P` than it has writes its
    /// own columns only (the others of `jp` are left as they are) and
    /// saves the copies of the padding.
    fn parameter_sensitivity_into(
        &self,
        x: &SVector<f64, N>,
        u: &SVector<f64, R>,
        jx: &mut SMatrix<f64, N, N>,
        jp: &mut SMatrix<f64, N, P>,
    ) -> Option<Result<SVector<f64, N>, Error>> {
        self.parameter_sensitivity(x, u).map(|r| {
            r.map(|(f, j, p)| {
                *jx = j;
                *jp = p;
                f
            })
        })
    }

    /// Runs `work` with an evaluator of [`Identifiable::parameter_sensitivity_into`]
    /// at [`LANES`] points at a time (the identification's windows are
    /// independent, and it steps them in lockstep). The default evaluates
    /// the points one by one; a model whose evaluation is an interpreted
    /// program (a compiled model) decodes each instruction once for all of
    /// them. Either gives each point's bits of the one-by-one evaluation.
    fn batched<Out>(&self, work: impl FnOnce(&mut dyn Sensitivities<N, R, P>) -> Out) -> Out {
        work(&mut OneByOne(self))
    }
}

/// Points per call of a [`Sensitivities`] evaluator.
pub const LANES: usize = 4;

/// [`Identifiable::parameter_sensitivity_into`] at [`LANES`] points.
pub trait Sensitivities<const N: usize, const R: usize, const P: usize> {
    /// Evaluates at the first `active` points `(x[l], u[l])`, `∂f/∂x` into
    /// `jx[l]` and `∂f/∂θ` into `jp[l]` (as `parameter_sensitivity_into`:
    /// the model's own columns), and returns `f` at each; the other lanes'
    /// values are unspecified. A model without `∂f/∂θ` is an error.
    #[allow(clippy::type_complexity)]
    fn evaluate(
        &mut self,
        points: (&[SVector<f64, N>; LANES], &[SVector<f64, R>; LANES]),
        active: usize,
        jx: &mut [SMatrix<f64, N, N>; LANES],
        jp: &mut [SMatrix<f64, N, P>; LANES],
    ) -> Result<[SVector<f64, N>; LANES], Error>;
}

/// The default evaluator: one point at a time.
struct OneByOne<'m, M>(&'m M);

impl<M, const N: usize, const R: usize, const P: usize> Sensitivities<N, R, P> for OneByOne<'_, M>
where
    M: Identifiable<N, R, P>,
{
    fn evaluate(
        &mut self,
        (x, u): (&[SVector<f64, N>; LANES], &[SVector<f64, R>; LANES]),
        active: usize,
        jx: &mut [SMatrix<f64, N, N>; LANES],
        jp: &mut [SMatrix<f64, N, P>; LANES],
    ) -> Result<[SVector<f64, N>; LANES], Error> {
        let mut rates = [SVector::zeros(); LANES];
        for l in 0..active.min(LANES) {
            rates[l] = self
                .0
                .parameter_sensitivity_into(&x[l], &u[l], &mut jx[l], &mut jp[l])
                .unwrap_or(Err(NO_SENSITIVITY))?;
        }
        Ok(rates)
    }
}

const NO_SENSITIVITY: Error = Error::InvalidSettings {
    reason: "identification: the model's parameter sensitivity is not offered everywhere",
};

/// Settings of the identification.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct IdentifySettings {
    /// Samples per prediction window.
    pub horizon: usize,
    /// Gauss–Newton iterations at most.
    pub iterations: usize,
    /// Stop when the relative parameter change is below this.
    pub tolerance: f64,
    /// Samples of the last constant-input stretch of a trial averaged into
    /// the terminal-state estimate.
    pub terminal_samples: usize,
}

impl Default for IdentifySettings {
    fn default() -> Self {
        Self {
            horizon: 4,
            iterations: 20,
            tolerance: 1e-12,
            terminal_samples: 20,
        }
    }
}

/// Calls `visit(k, segment)` for every window start `k` of the `samples`
/// sample times `time(0), time(1), …`: `horizon` sample steps from
/// `time(k)` lying inside one segment, windows not overlapping.
fn each_window<const R: usize, const K: usize>(
    plan: &Plan<R, K>,
    (samples, time): (usize, impl Fn(usize) -> f64),
    horizon: usize,
    mut visit: impl FnMut(usize, &Segment<R>),
) {
    let mut k = 0;
    while k + horizon < samples {
        let (t0, t1) = (time(k), time(k + horizon));
        let seg = plan
            .segments
            .iter()
            .find(|s| t0 >= s.start - 1e-12 && t1 <= s.start + s.duration + 1e-12);
        match seg {
            Some(seg) => {
                visit(k, seg);
                k += horizon;
            }
            None => k += 1,
        }
    }
}

/// Window starts `k` (and their input) lying inside one segment.
fn windows<const N: usize, const R: usize, const K: usize, const S: usize>(
    bounds: &(SVector<f64, R>, SVector<f64, R>),
    plan: &Plan<R, K>,
    meas: &Measurement<N, S>,
    horizon: usize,
) -> heapless::Vec<(usize, SVector<f64, R>), S> {
    let mut out = heapless::Vec::new();
    let times = meas.times();
    each_window(plan, (times.len(), |k| times[k]), horizon, |k, seg| {
        let _ = out.push((k, input_vector(bounds, &seg.levels))); // ≤ one per sample
    });
    out
}

/// How many prediction windows [`identify`] finds in a trial of `schedule`
/// sampled every `period` from `t = 0` as the plants sample
/// ([`sample_count`]: every `j·period < tf`, and `tf`), with windows of
/// `horizon` steps. A model with `q` identified parameters and `N` states
/// needs `N · windows ≥ q`; a front end checks this before the first trial,
/// so that a period too coarse for the exact learner is refused as a
/// setting, not met as a failed trial. More than `limit` samples is
/// [`Error::Capacity`], before any is counted.
pub fn uniform_windows<const K: usize>(
    schedule: &Schedule<K>,
    period: f64,
    horizon: usize,
    limit: usize,
) -> Result<usize, Error> {
    fn count<const R: usize, const K: usize>(
        schedule: &Schedule<K>,
        period: f64,
        horizon: usize,
        samples: usize,
    ) -> Result<usize, Error> {
        let plan = Plan::<R, K>::new(schedule)?;
        // The sample times, as the simulated plant takes them.
        let tf = plan.tf;
        let time = |j: usize| {
            if j + 1 == samples {
                tf
            } else {
                j as f64 * period
            }
        };
        let mut windows = 0;
        each_window(&plan, (samples, time), horizon, |_, _| windows += 1);
        Ok(windows)
    }
    let schedule = schedule.normalized();
    let samples = sample_count(schedule.tf(), period, limit, "samples")?;
    match schedule.inputs() {
        1 => count::<1, K>(&schedule, period, horizon, samples),
        2 => count::<2, K>(&schedule, period, horizon, samples),
        _ => Err(Error::Capacity {
            what: "inputs",
            capacity: MAX_INPUTS,
        }),
    }
}

/// The prediction residual of one window.
fn residual<M, const N: usize, const R: usize, const S: usize>(
    model: &M,
    meas: &Measurement<N, S>,
    (k, u): &(usize, SVector<f64, R>),
    horizon: usize,
) -> Result<SVector<f64, N>, Error>
where
    M: ControlAffine<f64, N, R>,
{
    let times = meas.times();
    let states = meas.states();
    let mut x = states[*k];
    let mut f = |x: &SVector<f64, N>| model.dynamics(x, u);
    for j in 0..horizon {
        let h = (times[k + j + 1] - times[k + j]) * 0.5;
        x = rk4_step(&mut f, &x, h)?;
        x = rk4_step(&mut f, &x, h)?;
    }
    Ok(states[k + horizon] - x)
}

/// `f` and, into `ds`, `J S + ∂f/∂θ` at each lane: the right side of the
/// state and of its parameter sensitivity `S = ∂x/∂θ`. Only the first `q`
/// columns (the model's own parameters) are formed; the others of `ds`
/// are left as they are (zero).
fn sensitivity_stage<const N: usize, const R: usize, const P: usize>(
    eval: &mut dyn Sensitivities<N, R, P>,
    (x, s, u): LaneInputs<'_, N, R, P>,
    (q, active): (usize, usize),
    ds: &mut [SMatrix<f64, N, P>; LANES],
) -> Result<[SVector<f64, N>; LANES], Error> {
    let mut jx = [SMatrix::<f64, N, N>::zeros(); LANES];
    let f = eval.evaluate((x, u), active, &mut jx, ds)?;
    for l in 0..active {
        for p in 0..q {
            let column = jx[l] * s[l].fixed_view::<N, 1>(0, p) + ds[l].fixed_view::<N, 1>(0, p);
            ds[l].set_column(p, &column);
        }
    }
    Ok(f)
}

/// The lanes' states, sensitivities and inputs.
type LaneInputs<'a, const N: usize, const R: usize, const P: usize> = (
    &'a [SVector<f64, N>; LANES],
    &'a [SMatrix<f64, N, P>; LANES],
    &'a [SVector<f64, R>; LANES],
);

/// `out = a + b c` in the first `q` columns (the others of `out` left
/// as they are: zero).
fn shifted<const N: usize, const P: usize>(
    out: &mut SMatrix<f64, N, P>,
    (a, b): (&SMatrix<f64, N, P>, &SMatrix<f64, N, P>),
    c: f64,
    q: usize,
) {
    for p in 0..q {
        let column = a.fixed_view::<N, 1>(0, p) + b.fixed_view::<N, 1>(0, p) * c;
        out.set_column(p, &column);
    }
}

/// The prediction residuals of up to [`LANES`] windows and, into `jac`,
/// their parameter Jacobians `∂r/∂θ = −∂φ_θ/∂θ` (the first `q` columns),
/// by the same RK4 steps as [`residual`] carrying `S = ∂x/∂θ` (`Ṡ = J S +
/// ∂f/∂θ`, differentiated stage by stage, so it is the exact derivative of
/// the discrete prediction), for a model with a closed-form `∂f/∂θ`. The
/// windows are stepped in lockstep, one lane each, with each lane's
/// arithmetic that of the window alone. The matrices are worked on in
/// place: at a wide `P`, copying them would cost more than the arithmetic.
fn residual_and_jacobian<const N: usize, const R: usize, const P: usize, const S: usize>(
    eval: &mut dyn Sensitivities<N, R, P>,
    meas: &Measurement<N, S>,
    windows: &[(usize, SVector<f64, R>)],
    (horizon, q): (usize, usize),
    jac: &mut [SMatrix<f64, N, P>; LANES],
) -> Result<[SVector<f64, N>; LANES], Error> {
    let times = meas.times();
    let states = meas.states();
    let active = windows.len().min(LANES);
    // Lanes past the windows repeat the first window: their values are
    // never read, but they stay those of a real point.
    let window = |l: usize| &windows[if l < active { l } else { 0 }];
    let u: [SVector<f64, R>; LANES] = core::array::from_fn(|l| window(l).1);
    let start: [usize; LANES] = core::array::from_fn(|l| window(l).0);
    let mut x: [SVector<f64, N>; LANES] = core::array::from_fn(|l| states[start[l]]);
    let mut sens = [SMatrix::<f64, N, P>::zeros(); LANES];
    // The stages' Ṡ, and the S each is evaluated at.
    let mut ds = [[SMatrix::<f64, N, P>::zeros(); LANES]; 4];
    let mut at = [SMatrix::<f64, N, P>::zeros(); LANES];
    let stage = |x: &[SVector<f64, N>; LANES], k: &[SVector<f64, N>; LANES], c: &[f64; LANES]| {
        core::array::from_fn(|l| x[l] + k[l] * c[l])
    };
    for j in 0..horizon {
        let h: [f64; LANES] =
            core::array::from_fn(|l| (times[start[l] + j + 1] - times[start[l] + j]) * 0.5);
        let half = h.map(|h| 0.5 * h);
        for _ in 0..2 {
            let [d1, d2, d3, d4] = &mut ds;
            let k1 = sensitivity_stage(eval, (&x, &sens, &u), (q, active), d1)?;
            for l in 0..active {
                shifted(&mut at[l], (&sens[l], &d1[l]), half[l], q);
            }
            let k2 = sensitivity_stage(eval, (&stage(&x, &k1, &half), &at, &u), (q, active), d2)?;
            for l in 0..active {
                shifted(&mut at[l], (&sens[l], &d2[l]), half[l], q);
            }
            let k3 = sensitivity_stage(eval, (&stage(&x, &k2, &half), &at, &u), (q, active), d3)?;
            for l in 0..active {
                shifted(&mut at[l], (&sens[l], &d3[l]), h[l], q);
            }
            let k4 = sensitivity_stage(eval, (&stage(&x, &k3, &h), &at, &u), (q, active), d4)?;
            for l in 0..active {
                x[l] += (k1[l] + (k2[l] + k3[l]) * 2.0 + k4[l]) * (h[l] / 6.0);
                for p in 0..q {
                    let (s1, s2, s3, s4) = (
                        d1[l].fixed_view::<N, 1>(0, p),
                        d2[l].fixed_view::<N, 1>(0, p),
                        d3[l].fixed_view::<N, 1>(0, p),
                        d4[l].fixed_view::<N, 1>(0, p),
                    );
                    let step = (s1 + (s2 + s3) * 2.0 + s4) * (h[l] / 6.0);
                    let column = sens[l].fixed_view::<N, 1>(0, p) + step;
                    sens[l].set_column(p, &column);
                }
            }
        }
        for xl in &x[..active] {
            crate::error::check_finite(xl.as_slice(), "integrated state")?;
        }
    }
    let mut residuals = [SVector::zeros(); LANES];
    for l in 0..active {
        for p in 0..q {
            jac[l].set_column(p, &-sens[l].fixed_view::<N, 1>(0, p));
        }
        residuals[l] = states[start[l] + horizon] - x[l];
    }
    Ok(residuals)
}

/// `JᵀJ`, `Jᵀr` and the cost `Σ‖r‖²` over the windows.
struct NormalEquations<const K: usize> {
    jtj: Block<K>,
    jtr: Column<K>,
    cost: f64,
}

impl<const K: usize> NormalEquations<K> {
    fn new() -> Self {
        Self {
            jtj: Block::zeros(),
            jtr: Column::zeros(),
            cost: 0.0,
        }
    }

    /// Adds one window's residual `r` and its columns `∂r/∂θ_p` (the
    /// first `q`: the others are zero).
    fn add<const N: usize, const P: usize>(
        &mut self,
        r: &SVector<f64, N>,
        cols: &SMatrix<f64, N, P>,
        q: usize,
    ) {
        for a in 0..q {
            let col = cols.fixed_view::<N, 1>(0, a);
            self.jtr[a] += col.dot(r);
            for b in 0..q {
                self.jtj[(a, b)] += col.dot(&cols.fixed_view::<N, 1>(0, b));
            }
        }
        self.cost += r.norm_squared();
    }
}

/// The normal equations with the closed-form parameter Jacobian.
fn analytic_normal_equations<
    M,
    const N: usize,
    const R: usize,
    const P: usize,
    const K: usize,
    const S: usize,
>(
    model: &M,
    meas: &Measurement<N, S>,
    windows: &[(usize, SVector<f64, R>)],
    horizon: usize,
) -> Result<NormalEquations<K>, Error>
where
    M: Identifiable<N, R, P>,
{
    let q = model.identified().min(P);
    model.batched(|eval| {
        let mut ne = NormalEquations::new();
        let mut jac = [SMatrix::<f64, N, P>::zeros(); LANES];
        for batch in windows.chunks(LANES) {
            let r = residual_and_jacobian(eval, meas, batch, (horizon, q), &mut jac)?;
            for l in 0..batch.len() {
                ne.add(&r[l], &jac[l], q);
            }
        }
        Ok(ne)
    })
}

fn cost<M, const N: usize, const R: usize, const S: usize>(
    model: &M,
    meas: &Measurement<N, S>,
    windows: &[(usize, SVector<f64, R>)],
    horizon: usize,
) -> Result<f64, Error>
where
    M: ControlAffine<f64, N, R>,
{
    let mut c = 0.0;
    for w in windows {
        c += residual(model, meas, w, horizon)?.norm_squared();
    }
    Ok(c)
}

/// What [`identify`] found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate<const P: usize> {
    /// The parameters.
    pub theta: [f64; P],
    /// The residual cost `Σ_k ‖r_k(θ)‖²` at `theta`.
    pub cost: f64,
    /// The number of windows in the cost.
    pub windows: usize,
}

/// Identifies `θ` from one measured trial of `schedule`, starting at the
/// parameters of `model`.
pub fn identify<M, const N: usize, const R: usize, const P: usize, const K: usize, const S: usize>(
    model: &M,
    schedule: &Schedule<K>,
    meas: &Measurement<N, S>,
    settings: &IdentifySettings,
) -> Result<Estimate<P>, Error>
where
    M: Identifiable<N, R, P>,
{
    if settings.horizon == 0 || settings.iterations == 0 || P > K {
        return Err(Error::InvalidSettings {
            reason: "identification: horizon, iterations ≥ 1 and P ≤ K",
        });
    }
    let plan = Plan::<R, K>::new(&schedule.normalized())?;
    meas.validate(plan.tf)?;
    let wins = windows(&model.input_bounds(), &plan, meas, settings.horizon);
    // The model's own parameters: the rest of θ is padding, left as it is.
    let q = model.identified().min(P);
    if wins.len() * N < q {
        return Err(Error::BadMeasurement {
            reason: "too few samples to identify the parameters",
        });
    }
    let mut theta = model.parameters();
    let mut current = model.with_parameters(&theta)?;
    let mut best = cost(&current, meas, &wins, settings.horizon)?;
    let mut damping = 1e-9;
    let analytic = wins.first().is_some_and(|(k, u)| {
        current
            .parameter_sensitivity(&meas.states()[*k], u)
            .is_some()
    });
    // The normal equations at the current parameters, when the last
    // accepted candidate's evaluation already gave them.
    let mut known: Option<NormalEquations<K>> = None;
    for _ in 0..settings.iterations {
        // Normal equations JᵀJ δ = −Jᵀ r, J analytic where the model offers
        // ∂f/∂θ, by forward differences otherwise.
        let NormalEquations { jtj, jtr, .. } = match known.take() {
            Some(ne) => ne,
            None if analytic => analytic_normal_equations(&current, meas, &wins, settings.horizon)?,
            None => {
                let mut perturbed: heapless::Vec<(M, f64), P> = heapless::Vec::new();
                for p in 0..q {
                    let step = 1e-7 * theta[p].abs().max(1e-3);
                    let mut tp = theta;
                    tp[p] += step;
                    let _ = perturbed.push((current.with_parameters(&tp)?, step));
                    // q ≤ P
                }
                let mut ne = NormalEquations::new();
                for w in wins.iter() {
                    let r0 = residual(&current, meas, w, settings.horizon)?;
                    let mut cols = SMatrix::<f64, N, P>::zeros();
                    for (p, (m, step)) in perturbed.iter().enumerate() {
                        let col = (residual(m, meas, w, settings.horizon)? - r0) / *step;
                        cols.set_column(p, &col);
                    }
                    ne.add(&r0, &cols, q);
                }
                ne
            }
        };
        // Levenberg–Marquardt: raise the damping until the step lowers the
        // cost.
        let mut improved = false;
        for _ in 0..20 {
            let mut damped = jtj;
            for a in 0..q {
                damped[(a, a)] += damping * jtj[(a, a)].max(1e-300);
            }
            let (vals, vecs) = symmetric_eigen(&damped, q);
            let top = (0..q).map(|k| vals[k].abs()).fold(0.0, f64::max);
            let mut delta = [0.0; P];
            for k in 0..q {
                if vals[k] <= 1e-14 * top {
                    continue;
                }
                let mut vg = 0.0;
                for a in 0..q {
                    vg += vecs[(a, k)] * jtr[a];
                }
                for (a, d) in delta.iter_mut().enumerate().take(q) {
                    *d -= vecs[(a, k)] * vg / vals[k];
                }
            }
            let mut trial = theta;
            for a in 0..q {
                trial[a] += delta[a];
            }
            let candidate = match current.with_parameters(&trial) {
                Ok(candidate) => candidate,
                Err(e) if e.is_model_failure() => return Err(e),
                Err(_) => {
                    damping *= 10.0;
                    continue;
                }
            };
            // With an analytic J the candidate's normal equations come with
            // its cost, ready for the next iteration if it is accepted.
            let evaluated = if analytic {
                analytic_normal_equations(&candidate, meas, &wins, settings.horizon)
                    .map(|ne| (ne.cost, Some(ne)))
            } else {
                cost(&candidate, meas, &wins, settings.horizon).map(|c| (c, None))
            };
            match evaluated {
                Ok((c, ne)) if c <= best => {
                    known = ne;
                    let change = (0..q)
                        .map(|a| (delta[a] / theta[a].abs().max(1e-3)).abs())
                        .fold(0.0, f64::max);
                    // Converged when the parameters stop moving, or when
                    // the cost stops falling (the last digits of a poorly
                    // determined parameter wander at rounding level).
                    improved = change > settings.tolerance && c < (1.0 - 1e-6) * best;
                    theta = trial;
                    current = candidate;
                    best = c;
                    damping = (damping * 0.1).max(1e-12);
                    break;
                }
                // A candidate no worse than the best beyond the relative
                // 1e-6 at which an accepted step counts as converged: the
                // cost is at its rounding floor, where shorter steps (more
                // damping) only draw more rounding.
                Ok((c, _)) if c <= (1.0 + 1e-6) * best => break,
                // The user's model failing is no reason to shorten the step.
                Err(e) if e.is_model_failure() => return Err(e),
                _ => damping *= 10.0,
            }
        }
        if !improved {
            break;
        }
    }
    Ok(Estimate {
        theta,
        cost: best,
        windows: wins.len(),
    })
}

/// The terminal state estimated from the last `count` samples that share
/// the final segment's input: each is carried to `tf` by the model (RK4,
/// two steps per sample interval) and the results are averaged.
pub fn terminal_estimate<M, const N: usize, const R: usize, const K: usize, const S: usize>(
    model: &M,
    schedule: &Schedule<K>,
    meas: &Measurement<N, S>,
    count: usize,
) -> Result<SVector<f64, N>, Error>
where
    M: ControlAffine<f64, N, R>,
{
    let plan = Plan::<R, K>::new(&schedule.normalized())?;
    meas.validate(plan.tf)?;
    let last = plan.segments[plan.segments.len() - 1];
    let u = input_vector(&model.input_bounds(), &last.levels);
    let times = meas.times();
    let states = meas.states();
    let n = times.len();
    let mut sum = SVector::<f64, N>::zeros();
    let mut used = 0usize;
    for k in (0..n).rev() {
        if used >= count.max(1) || times[k] < last.start - 1e-12 {
            break;
        }
        let mut x = states[k];
        let mut f = |x: &SVector<f64, N>| model.dynamics(x, &u);
        for j in k..n - 1 {
            let h = (times[j + 1] - times[j]) * 0.5;
            x = rk4_step(&mut f, &x, h)?;
            x = rk4_step(&mut f, &x, h)?;
        }
        sum += x;
        used += 1;
    }
    Ok(sum / used.max(1) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::{Plant, SimulatedPlant};
    use crate::models::{acrobot, Acrobot, AcrobotParams};
    use nalgebra::SMatrix;

    /// The acrobot without its closed-form `∂f/∂θ`: identified by
    /// differences.
    #[derive(Clone, Copy)]
    struct Differenced(Acrobot<f64>);

    impl ControlAffine<f64, 4, 1> for Differenced {
        fn drift(&self, x: &SVector<f64, 4>) -> Result<SVector<f64, 4>, Error> {
            self.0.drift(x)
        }
        fn input_matrix(&self, x: &SVector<f64, 4>) -> Result<SMatrix<f64, 4, 1>, Error> {
            self.0.input_matrix(x)
        }
        fn jacobian(
            &self,
            x: &SVector<f64, 4>,
            u: &SVector<f64, 1>,
        ) -> Result<SMatrix<f64, 4, 4>, Error> {
            self.0.jacobian(x, u)
        }
        fn input_bounds(&self) -> (SVector<f64, 1>, SVector<f64, 1>) {
            self.0.input_bounds()
        }
    }

    impl Identifiable<4, 1, 5> for Differenced {
        fn parameters(&self) -> [f64; 5] {
            self.0.parameters()
        }
        fn with_parameters(&self, theta: &[f64; 5]) -> Result<Self, Error> {
            self.0.with_parameters(theta).map(Differenced)
        }
    }

    /// The analytic parameter Jacobian and the differenced one identify the
    /// same parameters from the same noisy trial of the paper's plant.
    #[test]
    fn analytic_and_differenced_sensitivities_identify_the_same_parameters() {
        let plant_model = Acrobot::<f64>::new(AcrobotParams::paper_plant()).unwrap();
        let nominal = Acrobot::<f64>::new(AcrobotParams::nominal()).unwrap();
        let schedule = Schedule::<32>::from_signed(&acrobot::paper_initial_guess()).unwrap();
        let mut plant =
            SimulatedPlant::<_, 4, 1>::new(plant_model, acrobot::x0(), 0.01, 1e-4, 7).unwrap();
        let mut meas = Measurement::<4, 4096>::new();
        plant.run(0, &schedule, &mut meas).unwrap();
        let settings = IdentifySettings::default();
        let analytic =
            identify::<_, 4, 1, 5, 32, 4096>(&nominal, &schedule, &meas, &settings).unwrap();
        let differenced =
            identify::<_, 4, 1, 5, 32, 4096>(&Differenced(nominal), &schedule, &meas, &settings)
                .unwrap();
        let (cost_a, cost_d) = (analytic.cost, differenced.cost);
        let (analytic, differenced) = (analytic.theta, differenced.theta);
        let truth = plant_model.parameters();
        let size = truth.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for p in 0..5 {
            // k and g2 are 0 on this plant (lc2 = 0): their estimates are
            // noise on a flat cost, equal to a millionth of the vector's size.
            let scale = if truth[p] == 0.0 {
                size
            } else {
                truth[p].abs()
            };
            assert!(
                (analytic[p] - differenced[p]).abs() <= 1e-6 * scale,
                "θ[{p}]: {} vs {}",
                analytic[p],
                differenced[p]
            );
            // And both near the plant's (the noise is small).
            assert!((analytic[p] - truth[p]).abs() <= 1e-2 * scale);
        }
        assert!((cost_a - cost_d).abs() <= 1e-6 * cost_d.max(1e-300));
    }
}
