//! Numerical integration.
//!
//! - [`Integrator`]: an embedded Runge–Kutta pair with adaptive steps,
//!   [`Method::Dop853`] (Dormand–Prince 8(5,3), the default) or
//!   [`Method::Dopri5`] (Dormand–Prince 5(4)). At the tight tolerances the
//!   search needs, the eighth-order pair takes a sixth of the fifth-order
//!   pair's steps for twice the evaluations per step, and its global error
//!   stays near the tolerance: on the acrobot's optimum at `rtol 1e-11`,
//!   2.4e-11 against a DOP853 reference at 1e-15, where Dopri5's is 4.2e-9.
//!   It carries a companion matrix `M` beside the state, so one routine
//!   integrates the state with its state-transition matrix (`Ṁ = J M`, the
//!   first variation of eq. 10) and the state with its costate (`λ̇ = −Jᵀλ`,
//!   eq. 5). Every call lands exactly on the end of the interval it is given.
//! - [`Sensitivity`]: with [`Sensitivity::Variational`] the companion matrix
//!   takes part in error control, so it is the state-transition matrix of
//!   (10) to tolerance; with [`Sensitivity::DiscreteMap`] steps are chosen by
//!   the state alone and the companion is, exactly, the derivative of the
//!   discrete Runge–Kutta step map (eq. 13–14): the stages of the same
//!   scheme applied to the variational equation are the chain rule through
//!   the stages (step sizes held fixed).
//! - [`rk4_step`]: one classical fixed-step RK4 step of the state alone, for
//!   the microcontroller side.

use nalgebra::{SMatrix, SVector};

use crate::{Error, Real};

mod dop853;

/// The embedded Runge–Kutta pair of an [`Integrator`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Method {
    /// Dormand–Prince 5(4), seven stages with the last reused.
    Dopri5,
    /// Dormand–Prince 8(5,3) (`DOP853`), twelve stages with the last
    /// evaluation reused.
    #[default]
    Dop853,
}

/// Error tolerances and step limits of the adaptive integrator.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Tolerances {
    /// The embedded pair (absent in older saved settings: the default).
    #[serde(default)]
    pub method: Method,
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance.
    pub atol: f64,
    /// Smallest step allowed before [`Error::StepSizeUnderflow`].
    pub h_min: f64,
    /// Largest step allowed.
    pub h_max: f64,
    /// Step budget for one call (one interval).
    pub max_steps: usize,
}

impl Default for Tolerances {
    fn default() -> Self {
        Self {
            method: Method::Dop853,
            rtol: 1e-11,
            atol: 1e-11,
            h_min: 1e-12,
            h_max: 1.0,
            max_steps: 100_000,
        }
    }
}

impl Tolerances {
    /// Checks that every field is finite and in range.
    pub fn validate(&self) -> Result<(), Error> {
        let ok = self.rtol.is_finite()
            && self.atol.is_finite()
            && self.rtol > 0.0
            && self.atol > 0.0
            && self.h_min.is_finite()
            && self.h_max.is_finite()
            && self.h_min > 0.0
            && self.h_max > self.h_min
            && self.max_steps > 0;
        if ok {
            Ok(())
        } else {
            Err(Error::InvalidSettings {
                reason: "tolerances must be positive and finite, h_min < h_max, max_steps > 0",
            })
        }
    }
}

/// How the companion matrix is integrated (see the module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Sensitivity {
    /// The variational equation (10), itself integrated to tolerance.
    #[default]
    Variational,
    /// The exact derivative of the discrete step map (14).
    DiscreteMap,
}

/// What one integration call did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    /// Accepted steps.
    pub accepted: usize,
    /// Rejected steps.
    pub rejected: usize,
    /// Right-side evaluations.
    pub evaluations: usize,
}

impl core::ops::AddAssign for Stats {
    fn add_assign(&mut self, other: Self) {
        self.accepted += other.accepted;
        self.rejected += other.rejected;
        self.evaluations += other.evaluations;
    }
}

// Dormand–Prince 5(4) tableau.
const C: [f64; 7] = [0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0];
const A2: [f64; 1] = [0.2];
const A3: [f64; 2] = [3.0 / 40.0, 9.0 / 40.0];
const A4: [f64; 3] = [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0];
const A5: [f64; 4] = [
    19372.0 / 6561.0,
    -25360.0 / 2187.0,
    64448.0 / 6561.0,
    -212.0 / 729.0,
];
const A6: [f64; 5] = [
    9017.0 / 3168.0,
    -355.0 / 33.0,
    46732.0 / 5247.0,
    49.0 / 176.0,
    -5103.0 / 18656.0,
];
/// Fifth-order weights (also row 7 of the tableau: first same as last).
const B: [f64; 6] = [
    35.0 / 384.0,
    0.0,
    500.0 / 1113.0,
    125.0 / 192.0,
    -2187.0 / 6784.0,
    11.0 / 84.0,
];
/// Fifth minus fourth order weights, for the error estimate.
const E: [f64; 7] = [
    71.0 / 57600.0,
    0.0,
    -71.0 / 16695.0,
    71.0 / 1920.0,
    -17253.0 / 339200.0,
    22.0 / 525.0,
    -1.0 / 40.0,
];

/// A state with its companion matrix.
pub type Pair<T, const N: usize, const M: usize> = (SVector<T, N>, SMatrix<T, N, M>);

/// The adaptive integrator. It keeps the step size from one call to the
/// next, so consecutive intervals start with a good step.
#[derive(Clone, Copy, Debug)]
pub struct Integrator {
    tol: Tolerances,
    sensitivity: Sensitivity,
    h: f64,
    /// Steps taken (accepted and rejected) over every call.
    steps: u64,
    /// Steps allowed over every call ([`Self::set_step_budget`]).
    budget: u64,
}

impl Integrator {
    /// A new integrator; validates the tolerances.
    pub fn new(tol: Tolerances, sensitivity: Sensitivity) -> Result<Self, Error> {
        tol.validate()?;
        Ok(Self {
            tol,
            sensitivity,
            h: 0.0,
            steps: 0,
            budget: u64::MAX,
        })
    }

    /// Steps taken (accepted and rejected) over every call so far.
    pub fn steps_taken(&self) -> u64 {
        self.steps
    }

    /// Allows `budget` steps over every call from now on, those taken
    /// included: past it a call fails with [`Error::WorkLimit`].
    pub fn set_step_budget(&mut self, budget: u64) {
        self.budget = budget;
    }

    /// The tolerances in use.
    pub fn tolerances(&self) -> &Tolerances {
        &self.tol
    }

    /// Forgets the carried step size (start of a new trajectory), so that a
    /// trajectory's result does not depend on what was integrated before.
    pub fn reset(&mut self) {
        self.h = 0.0;
    }

    /// The step size the next call starts with (0: chosen afresh, as after
    /// [`Self::reset`]). With [`Self::resume`] it lets a trajectory be
    /// integrated in pieces by different integrators, a co-simulation FMU's
    /// steps restored from a saved state among them, bit for bit as by one.
    pub fn carried_step(&self) -> f64 {
        self.h
    }

    /// Starts the next call with the step size `h` (from
    /// [`Self::carried_step`]; 0 chooses it afresh). A negative or
    /// non-finite `h` is refused.
    pub fn resume(&mut self, h: f64) -> Result<(), Error> {
        if !(h.is_finite() && h >= 0.0) {
            return Err(Error::InvalidSettings {
                reason: "a carried step size must be finite and non-negative",
            });
        }
        self.h = h;
        Ok(())
    }

    /// Integrates `(x, m)` from time `t0` over `duration ≥ 0` with the right
    /// side `rhs(t, x, m) = (ẋ, ṁ)`, landing exactly on the end.
    pub fn integrate<T, const N: usize, const M: usize, F>(
        &mut self,
        rhs: &mut F,
        state: &mut Pair<T, N, M>,
        t0: f64,
        duration: T,
    ) -> Result<Stats, Error>
    where
        T: Real,
        F: FnMut(f64, &SVector<T, N>, &SMatrix<T, N, M>) -> Result<Pair<T, N, M>, Error>,
    {
        let mut stats = Stats::default();
        let total = duration.to_f64();
        if !total.is_finite() || total < 0.0 {
            return Err(Error::NonFinite {
                what: "integration interval",
            });
        }
        if total == 0.0 {
            return Ok(stats);
        }
        let with_companion = self.sensitivity == Sensitivity::Variational;
        // Step control: err ∝ h^(q+1) for the lower order q of the estimate
        // (4 for Dopri5; DOP853's combined estimate behaves as order 7).
        // DOP853's safety factor is below the usual 0.9: on the acrobot at
        // rtol 1e-11 it cuts rejected steps from 25 to 6 a pass and the
        // evaluations by 5 %.
        let (max_growth, safety) = match self.tol.method {
            Method::Dopri5 => (5.0, 0.9),
            Method::Dop853 => (6.0, 0.8),
        };
        // err^(−1/(q+1)); the eighth root by square roots, which cost a
        // fraction of a `pow`.
        let shrink = |err: f64| match self.tol.method {
            Method::Dopri5 => libm::pow(err, -0.2),
            Method::Dop853 => 1.0 / libm::sqrt(libm::sqrt(libm::sqrt(err))),
        };
        let mut k1 = rhs(t0, &state.0, &state.1)?;
        stats.evaluations += 1;
        if self.h <= 0.0 {
            self.h = self.initial_step(state, &k1);
        }
        let mut t = 0.0_f64;
        while t < total {
            if stats.accepted + stats.rejected >= self.tol.max_steps {
                return Err(Error::TooManySteps);
            }
            if self.steps >= self.budget {
                return Err(Error::WorkLimit { steps: self.budget });
            }
            self.steps += 1;
            let remaining = total - t;
            let mut h = self.h.min(self.tol.h_max);
            // Land exactly on the end; avoid a sliver of a last step.
            let last = h >= remaining * (1.0 - 1e-12) || remaining - h < 1e-3 * h;
            if last {
                h = remaining;
            }
            let (next, k_end, err) = match self.tol.method {
                Method::Dopri5 => {
                    dopri5_step(rhs, t0 + t, state, &k1, h, with_companion, &self.tol)?
                }
                Method::Dop853 => {
                    dop853_step(rhs, t0 + t, state, &k1, h, with_companion, &self.tol)?
                }
            };
            stats.evaluations += match self.tol.method {
                Method::Dopri5 => 6,
                Method::Dop853 => 12,
            };
            if !err.is_finite() {
                return Err(Error::NonFinite {
                    what: "integrated state",
                });
            }
            if err <= 1.0 {
                stats.accepted += 1;
                t = if last { total } else { t + h };
                *state = next;
                k1 = k_end;
                let factor = if err == 0.0 {
                    max_growth
                } else {
                    (safety * shrink(err)).clamp(0.2, max_growth)
                };
                // A shortened last step says nothing about the next one.
                if !last || h >= self.h {
                    self.h = h * factor;
                }
            } else {
                stats.rejected += 1;
                self.h = h * (safety * shrink(err)).clamp(0.1, 0.9);
                if self.h < self.tol.h_min {
                    return Err(Error::StepSizeUnderflow);
                }
            }
        }
        Ok(stats)
    }

    fn initial_step<T: Real, const N: usize, const M: usize>(
        &self,
        state: &Pair<T, N, M>,
        k1: &Pair<T, N, M>,
    ) -> f64 {
        // Hairer's rule of thumb, first part: h ≈ 0.01 ‖x‖ / ‖ẋ‖ in the
        // tolerance-weighted norm.
        let mut d0 = 0.0;
        let mut d1 = 0.0;
        for i in 0..N {
            let sc = self.tol.atol + self.tol.rtol * state.0[i].to_f64().abs();
            let v = state.0[i].to_f64() / sc;
            d0 += v * v;
            let v = k1.0[i].to_f64() / sc;
            d1 += v * v;
        }
        let h = if d0 < 1e-10 || d1 < 1e-10 {
            1e-6
        } else {
            0.01 * libm::sqrt(d0 / d1)
        };
        h.clamp(self.tol.h_min * 10.0, self.tol.h_max)
    }
}

type StepResult<T, const N: usize, const M: usize> = (Pair<T, N, M>, Pair<T, N, M>, f64);

fn combine<T: Real, const N: usize, const M: usize>(
    state: &Pair<T, N, M>,
    h: T,
    ks: &[Pair<T, N, M>],
    weights: &[f64],
) -> Pair<T, N, M> {
    let mut out = *state;
    for (k, w) in ks.iter().zip(weights) {
        if *w != 0.0 {
            let hw = h * T::c(*w);
            out.0.axpy(hw, &k.0, T::one());
            out.1 += k.1 * hw;
        }
    }
    out
}

/// An error estimate `h Σ w_i k_i`: of the companion too only when it
/// takes part in error control (zero otherwise, never read).
fn estimate<T: Real, const N: usize, const M: usize>(
    h: T,
    ks: &[Pair<T, N, M>],
    weights: &[f64],
    with_companion: bool,
) -> Pair<T, N, M> {
    let zero = (SVector::zeros(), SMatrix::zeros());
    if with_companion {
        return combine(&zero, h, ks, weights);
    }
    let mut out = zero;
    for (k, w) in ks.iter().zip(weights) {
        if *w != 0.0 {
            out.0.axpy(h * T::c(*w), &k.0, T::one());
        }
    }
    out
}

/// `Σ (e_i / sc_i)²` over the state and, `with_companion`, the companion,
/// with `sc = atol + rtol max(|y|, |y_next|)`; and the number of terms.
fn weighted_square<T: Real, const N: usize, const M: usize>(
    err: &Pair<T, N, M>,
    y: &Pair<T, N, M>,
    next: &Pair<T, N, M>,
    with_companion: bool,
    tol: &Tolerances,
) -> (f64, usize) {
    let mut sum = 0.0;
    let mut count = 0usize;
    let mut add = |e: T, a: T, b: T| {
        let sc = tol.atol + tol.rtol * a.to_f64().abs().max(b.to_f64().abs());
        let v = e.to_f64() / sc;
        sum += v * v;
        count += 1;
    };
    for i in 0..N {
        add(err.0[i], y.0[i], next.0[i]);
    }
    if with_companion {
        for i in 0..N * M {
            add(err.1[i], y.1[i], next.1[i]);
        }
    }
    (sum, count.max(1))
}

/// The stages of an explicit tableau after the first: `ks[s + 1] =
/// rhs(t + c_{s+1} h, y + h Σ_j a_{s+1,j} ks[j])` for each row of `a`.
#[allow(clippy::too_many_arguments)]
#[inline]
fn stages<T, const N: usize, const M: usize, F>(
    rhs: &mut F,
    t: f64,
    y: &Pair<T, N, M>,
    h_f64: f64,
    a: &[&[f64]],
    c: &[f64],
    ks: &mut [Pair<T, N, M>],
) -> Result<(), Error>
where
    T: Real,
    F: FnMut(f64, &SVector<T, N>, &SMatrix<T, N, M>) -> Result<Pair<T, N, M>, Error>,
{
    let h = T::c(h_f64);
    for (s, row) in a.iter().enumerate() {
        let ys = combine(y, h, &ks[..=s], row);
        ks[s + 1] = rhs(t + c[s + 1] * h_f64, &ys.0, &ys.1)?;
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn dopri5_step<T, const N: usize, const M: usize, F>(
    rhs: &mut F,
    t: f64,
    y: &Pair<T, N, M>,
    k1: &Pair<T, N, M>,
    h_f64: f64,
    with_companion: bool,
    tol: &Tolerances,
) -> Result<StepResult<T, N, M>, Error>
where
    T: Real,
    F: FnMut(f64, &SVector<T, N>, &SMatrix<T, N, M>) -> Result<Pair<T, N, M>, Error>,
{
    let h = T::c(h_f64);
    let mut ks: [Pair<T, N, M>; 7] = [*k1; 7];
    stages(rhs, t, y, h_f64, &[&A2, &A3, &A4, &A5, &A6], &C, &mut ks)?;
    let next = combine(y, h, &ks[..6], &B);
    ks[6] = rhs(t + h_f64, &next.0, &next.1)?;
    let err = estimate(h, &ks, &E, with_companion);
    let (sum, count) = weighted_square(&err, y, &next, with_companion, tol);
    Ok((next, ks[6], libm::sqrt(sum / count as f64)))
}

/// One DOP853 step. The error is Hairer's combination of the fifth- and
/// third-order estimates, `|h| ε₅² / √(n (ε₅² + 0.01 ε₃²))` in the weighted
/// norm, which behaves as `O(h⁸)`.
#[allow(clippy::too_many_arguments)]
fn dop853_step<T, const N: usize, const M: usize, F>(
    rhs: &mut F,
    t: f64,
    y: &Pair<T, N, M>,
    k1: &Pair<T, N, M>,
    h_f64: f64,
    with_companion: bool,
    tol: &Tolerances,
) -> Result<StepResult<T, N, M>, Error>
where
    T: Real,
    F: FnMut(f64, &SVector<T, N>, &SMatrix<T, N, M>) -> Result<Pair<T, N, M>, Error>,
{
    use dop853::{A, B, C, E3, E5, STAGES};
    let h = T::c(h_f64);
    let mut ks: [Pair<T, N, M>; STAGES] = [*k1; STAGES];
    stages(rhs, t, y, h_f64, &A, &C, &mut ks)?;
    let next = combine(y, h, &ks, &B);
    let k_end = rhs(t + h_f64, &next.0, &next.1)?;
    // The estimates without the factor h, which enters once below.
    let e5 = estimate(T::one(), &ks, &E5, with_companion);
    let e3 = estimate(T::one(), &ks, &E3, with_companion);
    let (sum5, count) = weighted_square(&e5, y, &next, with_companion, tol);
    let (sum3, _) = weighted_square(&e3, y, &next, with_companion, tol);
    let denominator = sum5 + 0.01 * sum3;
    let err = if denominator > 0.0 {
        h_f64.abs() * sum5 / libm::sqrt(count as f64 * denominator)
    } else {
        0.0
    };
    Ok((next, k_end, err))
}

/// One classical RK4 step of `ẋ = rhs(x)` with step `h`.
pub fn rk4_step<T, const N: usize, F>(
    rhs: &mut F,
    x: &SVector<T, N>,
    h: T,
) -> Result<SVector<T, N>, Error>
where
    T: Real,
    F: FnMut(&SVector<T, N>) -> Result<SVector<T, N>, Error>,
{
    let next = x + rk4_increment(rhs, x, h)?;
    if next.iter().all(|v| v.is_finite()) {
        Ok(next)
    } else {
        Err(Error::NonFinite {
            what: "integrated state",
        })
    }
}

/// The increment `h (k1 + 2 k2 + 2 k3 + k4) / 6` of one classical RK4
/// step, for a caller that adds it with compensated summation.
pub fn rk4_increment<T, const N: usize, F>(
    rhs: &mut F,
    x: &SVector<T, N>,
    h: T,
) -> Result<SVector<T, N>, Error>
where
    T: Real,
    F: FnMut(&SVector<T, N>) -> Result<SVector<T, N>, Error>,
{
    let half = h * T::c(0.5);
    let k1 = rhs(x)?;
    let k2 = rhs(&(x + k1 * half))?;
    let k3 = rhs(&(x + k2 * half))?;
    let k4 = rhs(&(x + k3 * h))?;
    Ok((k1 + (k2 + k3) * T::c(2.0) + k4) * (h / T::c(6.0)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, Vector2};

    /// Harmonic oscillator: x(t) = R(t) x0 and Φ(t) = R(t), in closed form.
    #[test]
    fn both_pairs_match_closed_form_rotation_and_its_transition_matrix() {
        for (sensitivity, method) in [
            (Sensitivity::Variational, Method::Dopri5),
            (Sensitivity::DiscreteMap, Method::Dopri5),
            (Sensitivity::Variational, Method::Dop853),
            (Sensitivity::DiscreteMap, Method::Dop853),
        ] {
            let tol = Tolerances {
                method,
                ..Tolerances::default()
            };
            let mut dp = Integrator::new(tol, sensitivity).unwrap();
            let jac = Matrix2::new(0.0, 1.0, -1.0, 0.0);
            let mut rhs = |_: f64, x: &Vector2<f64>, m: &Matrix2<f64>| Ok((jac * x, jac * m));
            let mut s = (Vector2::new(1.0, 0.5), Matrix2::identity());
            let t = 2.7;
            dp.integrate(&mut rhs, &mut s, 0.0, t).unwrap();
            let rot = Matrix2::new(t.cos(), t.sin(), -t.sin(), t.cos());
            assert!((s.0 - rot * Vector2::new(1.0, 0.5)).amax() < 1e-9);
            assert!((s.1 - rot).amax() < 1e-9);
        }
    }

    /// A trajectory integrated in pieces, each by a new integrator resumed
    /// at the previous one's carried step, is the one integrator's to the
    /// bit; without the carried step it is not.
    #[test]
    fn a_resumed_integrator_continues_bit_for_bit() {
        let mut rhs = |_: f64, x: &Vector2<f64>, m: &Matrix2<f64>| {
            Ok((Vector2::new(x[1], -libm::sin(x[0])), *m))
        };
        let tol = Tolerances {
            rtol: 1e-12,
            atol: 1e-12,
            ..Tolerances::default()
        };
        let pieces = [0.0, 0.37, 0.8, 1.9, 3.0];
        let x0 = (Vector2::new(2.0, 0.0), Matrix2::identity());
        let mut one = Integrator::new(tol, Sensitivity::DiscreteMap).unwrap();
        let (mut whole, mut resumed, mut fresh) = (x0, x0, x0);
        let mut carried = 0.0;
        for w in pieces.windows(2) {
            one.integrate(&mut rhs, &mut whole, w[0], w[1] - w[0])
                .unwrap();
            let mut next = Integrator::new(tol, Sensitivity::DiscreteMap).unwrap();
            next.resume(carried).unwrap();
            next.integrate(&mut rhs, &mut resumed, w[0], w[1] - w[0])
                .unwrap();
            carried = next.carried_step();
            let mut new = Integrator::new(tol, Sensitivity::DiscreteMap).unwrap();
            new.integrate(&mut rhs, &mut fresh, w[0], w[1] - w[0])
                .unwrap();
        }
        assert_eq!(resumed, whole);
        assert_eq!(carried, one.carried_step());
        assert_ne!(fresh.0, whole.0);
        assert!((fresh.0 - whole.0).amax() < 1e-10);
        let mut bad = Integrator::new(tol, Sensitivity::DiscreteMap).unwrap();
        for h in [-1e-3, f64::NAN, f64::INFINITY] {
            assert!(bad.resume(h).is_err(), "{h}");
        }
        assert_eq!(bad.carried_step(), 0.0);
    }

    /// Fixed steps (a loose tolerance, a small `h_max`): halving the step
    /// divides the error of the pendulum's flow by 2^q, against DOP853 at
    /// a twentieth of its step (error ~1e-21, below rounding).
    #[test]
    fn observed_orders_are_five_and_eight() {
        let run = |method: Method, h_max: f64, rtol: f64| {
            let mut rhs = |_: f64, x: &Vector2<f64>, m: &Matrix2<f64>| {
                Ok((Vector2::new(x[1], -libm::sin(x[0])), *m))
            };
            let tol = Tolerances {
                method,
                rtol,
                atol: rtol,
                h_min: 1e-14,
                h_max,
                max_steps: 1_000_000,
            };
            let mut dp = Integrator::new(tol, Sensitivity::DiscreteMap).unwrap();
            let mut s = (Vector2::new(2.0, 0.0), Matrix2::identity());
            dp.integrate(&mut rhs, &mut s, 0.0, 4.0).unwrap();
            s.0
        };
        let reference = run(Method::Dop853, 0.01, 1.0);
        for (method, h, order) in [(Method::Dopri5, 0.05, 5.0), (Method::Dop853, 0.2, 8.0)] {
            let e1 = (run(method, h, 1.0) - reference).amax();
            let e2 = (run(method, h / 2.0, 1.0) - reference).amax();
            let observed = libm::log2(e1 / e2);
            assert!(
                (observed - order).abs() < 0.6,
                "{method:?}: errors {e1:e}, {e2:e}, order {observed}"
            );
        }
    }

    #[test]
    fn discrete_map_companion_is_the_exact_derivative_of_the_step_map() {
        // Nonlinear pendulum with loose tolerances and a small h_max: every
        // step is h_max, so the step sequence cannot depend on the initial
        // state, and finite differences of the discrete map must match the
        // companion to rounding.
        let f = |x: &Vector2<f64>| Vector2::new(x[1], -x[0].sin());
        let j = |x: &Vector2<f64>| Matrix2::new(0.0, 1.0, -x[0].cos(), 0.0);
        let tol = Tolerances {
            rtol: 1e-2,
            atol: 1e-2,
            h_max: 0.05,
            ..Tolerances::default()
        };
        for method in [Method::Dopri5, Method::Dop853] {
            let tol = Tolerances { method, ..tol };
            let run = |x0: Vector2<f64>| {
                let mut rhs = |_: f64, x: &Vector2<f64>, m: &Matrix2<f64>| Ok((f(x), j(x) * m));
                let mut dp = Integrator::new(tol, Sensitivity::DiscreteMap).unwrap();
                let mut s = (x0, Matrix2::identity());
                let stats = dp.integrate(&mut rhs, &mut s, 0.0, 3.0).unwrap();
                assert_eq!(stats.rejected, 0);
                s
            };
            let x0 = Vector2::new(1.0, 0.2);
            let s = run(x0);
            // Fourth-order central differences: truncation ~h⁴, rounding
            // ~1e-16/h, both near 1e-12 at h = 1e-3.
            let h = 1e-3;
            for c in 0..2 {
                let at = |d: f64| {
                    let mut x = x0;
                    x[c] += d;
                    run(x).0
                };
                let fd = (at(-2.0 * h) - at(2.0 * h) + (at(h) - at(-h)) * 8.0) / (12.0 * h);
                assert!(
                    (fd - s.1.column(c)).amax() < 1e-9,
                    "{fd} vs {}",
                    s.1.column(c)
                );
            }
        }
        // The variational companion at the same loose tolerance is only the
        // continuous transition matrix to tolerance, not the map's derivative.
    }

    #[test]
    fn bad_intervals_and_blowups_are_errors() {
        let mut dp = Integrator::new(Tolerances::default(), Sensitivity::Variational).unwrap();
        let mut rhs = |_: f64, x: &Vector2<f64>, m: &Matrix2<f64>| Ok((x * 1.0, *m));
        let mut s = (Vector2::new(1.0, 1.0), Matrix2::identity());
        assert!(dp.integrate(&mut rhs, &mut s, 0.0, f64::NAN).is_err());
        assert!(dp.integrate(&mut rhs, &mut s, 0.0, -1.0).is_err());
        let mut blow = |_: f64, x: &Vector2<f64>, m: &Matrix2<f64>| Ok((x.map(|v| v * v * v), *m));
        assert!(dp.integrate(&mut blow, &mut s, 0.0, 10.0).is_err());
        assert!(Integrator::new(
            Tolerances {
                rtol: f64::NAN,
                ..Tolerances::default()
            },
            Sensitivity::Variational
        )
        .is_err());
    }

    #[test]
    fn rk4_is_fourth_order() {
        let mut f = |x: &Vector2<f64>| Ok(Vector2::new(x[1], -x[0]));
        let mut run = |n: usize| {
            let mut x = Vector2::new(1.0, 0.0);
            for _ in 0..n {
                x = rk4_step(&mut f, &x, 1.0 / n as f64).unwrap();
            }
            (x - Vector2::new(1f64.cos(), -(1f64.sin()))).amax()
        };
        let ratio = run(20) / run(40);
        assert!((ratio - 16.0).abs() < 1.0, "ratio {ratio}");
    }
}
