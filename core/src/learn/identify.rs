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
//! damping; `∂r/∂θ` by forward differences. Starting each window from a
//! measured state keeps the problem well conditioned where a simulation
//! over the whole trial (7.5 s of a swinging double pendulum) would not be.

use nalgebra::SVector;

use super::measurement::Measurement;
use crate::integrate::rk4_step;
use crate::linalg::{symmetric_eigen, Block, Column};
use crate::schedule::Schedule;
use crate::trajectory::{input_vector, Plan};
use crate::{ControlAffine, Error};

/// A model family with `P` identifiable parameters.
pub trait Identifiable<const N: usize, const R: usize, const P: usize>:
    ControlAffine<f64, N, R> + Sized
{
    /// The current parameter vector.
    fn parameters(&self) -> [f64; P];
    /// A model of the same family with other parameters (validated).
    fn with_parameters(&self, theta: &[f64; P]) -> Result<Self, Error>;
}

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

/// Window starts `k` (and their input) lying inside one segment.
fn windows<const N: usize, const R: usize, const K: usize, const S: usize>(
    bounds: &(SVector<f64, R>, SVector<f64, R>),
    plan: &Plan<R, K>,
    meas: &Measurement<N, S>,
    horizon: usize,
) -> heapless::Vec<(usize, SVector<f64, R>), S> {
    let times = meas.times();
    let mut out = heapless::Vec::new();
    let mut k = 0;
    while k + horizon < times.len() {
        let (t0, t1) = (times[k], times[k + horizon]);
        let seg = plan
            .segments
            .iter()
            .find(|s| t0 >= s.start - 1e-12 && t1 <= s.start + s.duration + 1e-12);
        match seg {
            Some(seg) => {
                let _ = out.push((k, input_vector(bounds, &seg.levels))); // ≤ one per sample
                k += horizon;
            }
            None => k += 1,
        }
    }
    out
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

/// Identifies `θ` from one measured trial of `schedule`, starting at the
/// parameters of `model`. Returns the estimate and its residual cost.
pub fn identify<M, const N: usize, const R: usize, const P: usize, const K: usize, const S: usize>(
    model: &M,
    schedule: &Schedule<K>,
    meas: &Measurement<N, S>,
    settings: &IdentifySettings,
) -> Result<([f64; P], f64), Error>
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
    if wins.len() * N < P {
        return Err(Error::BadMeasurement {
            reason: "too few samples to identify the parameters",
        });
    }
    let mut theta = model.parameters();
    let mut current = model.with_parameters(&theta)?;
    let mut best = cost(&current, meas, &wins, settings.horizon)?;
    let mut damping = 1e-9;
    for _ in 0..settings.iterations {
        // Normal equations JᵀJ δ = −Jᵀ r, J by forward differences.
        let mut perturbed: heapless::Vec<(M, f64), P> = heapless::Vec::new();
        for p in 0..P {
            let step = 1e-7 * theta[p].abs().max(1e-3);
            let mut tp = theta;
            tp[p] += step;
            let _ = perturbed.push((current.with_parameters(&tp)?, step)); // exactly P
        }
        let mut jtj = Block::<K>::zeros();
        let mut jtr = Column::<K>::zeros();
        for w in wins.iter() {
            let r0 = residual(&current, meas, w, settings.horizon)?;
            let mut cols = [SVector::<f64, N>::zeros(); P];
            for (p, (m, step)) in perturbed.iter().enumerate() {
                cols[p] = (residual(m, meas, w, settings.horizon)? - r0) / *step;
            }
            for a in 0..P {
                jtr[a] += cols[a].dot(&r0);
                for b in 0..P {
                    jtj[(a, b)] += cols[a].dot(&cols[b]);
                }
            }
        }
        // Levenberg–Marquardt: raise the damping until the step lowers the
        // cost.
        let mut improved = false;
        for _ in 0..20 {
            let mut damped = jtj;
            for a in 0..P {
                damped[(a, a)] += damping * jtj[(a, a)].max(1e-300);
            }
            let (vals, vecs) = symmetric_eigen(&damped, P);
            let top = (0..P).map(|k| vals[k].abs()).fold(0.0, f64::max);
            let mut delta = [0.0; P];
            for k in 0..P {
                if vals[k] <= 1e-14 * top {
                    continue;
                }
                let mut vg = 0.0;
                for a in 0..P {
                    vg += vecs[(a, k)] * jtr[a];
                }
                for (a, d) in delta.iter_mut().enumerate() {
                    *d -= vecs[(a, k)] * vg / vals[k];
                }
            }
            let mut trial = theta;
            for a in 0..P {
                trial[a] += delta[a];
            }
            let Ok(candidate) = current.with_parameters(&trial) else {
                damping *= 10.0;
                continue;
            };
            match cost(&candidate, meas, &wins, settings.horizon) {
                Ok(c) if c <= best => {
                    let change = (0..P)
                        .map(|a| (delta[a] / theta[a].abs().max(1e-3)).abs())
                        .fold(0.0, f64::max);
                    theta = trial;
                    current = candidate;
                    best = c;
                    damping = (damping * 0.1).max(1e-12);
                    improved = change > settings.tolerance;
                    break;
                }
                _ => damping *= 10.0,
            }
        }
        if !improved {
            break;
        }
    }
    Ok((theta, best))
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
