//! The harmonic oscillator `ẋ1 = x2`, `ẋ2 = −k x1 + u`, `|u| ≤ u_max`:
//! eq. (1) with `f(x) = [x2, −k x1]`, `g = [0, 1]`, and a closed-form
//! minimum-time solution to check the solver against (for `k = 1`). The
//! stiffness `k` (nominal 1) is the physical parameter in which a plant
//! differs from its model.
//!
//! # Minimum time from `(a, 0)` to the origin (`u_max = 1`)
//!
//! Under a constant input `u` the state turns clockwise at unit angular rate
//! on a circle centred at `(u, 0)`: `x1 − u = r cos(α0 − t)`,
//! `x2 = r sin(α0 − t)`. The arc into the origin with `u = +1` from the
//! lower half-plane is the lower half of the circle centred `(1, 0)` of
//! radius 1 (part of the switching curve). For `0 < a ≤ 2` the start `(a, 0)`
//! lies above it, so the optimal input is `u = −1` first (circle centred
//! `(−1, 0)`, radius `a + 1`), then `u = +1`. The circles meet at
//!
//! ```text
//! x = (a² + 2a)/4,   y = −√(1 − (x − 1)²)  (< 0),
//! t1 = −atan2(y, x + 1),   t2 = atan2(y, x − 1) + π.
//! ```
//!
//! (Subtracting `(x + 1)² + y² = (a + 1)²` and `(x − 1)² + y² = 1` gives
//! `4x = a² + 2a`; a real `y` needs `x ≤ 2`, i.e. `a ≤ 2`. At `a = 2`,
//! `t1 = 0` and `t2 = π`: the start is on the switching curve.)

use nalgebra::{SMatrix, SVector};

use crate::family::{Family, Parameter};
use crate::learn::Identifiable;
use crate::model::ControlAffine;
use crate::schedule::Schedule;
use crate::{Error, Real};

/// The harmonic oscillator `ẋ1 = x2`, `ẋ2 = −k x1 + u`, `|u| ≤ u_max`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HarmonicOscillator<T: Real> {
    u_max: T,
    k: T,
}

impl<T: Real> HarmonicOscillator<T> {
    /// Builds the model; `u_max` must be finite and positive
    /// ([`Error::InvalidParameter`] otherwise). The closed form
    /// [`oscillator_min_time_from_axis`] assumes `u_max = 1`.
    pub fn new(u_max: T) -> Result<Self, Error> {
        if !u_max.is_finite() {
            return Err(Error::InvalidParameter {
                name: "u_max",
                reason: "must be finite",
            });
        }
        if u_max <= T::zero() {
            return Err(Error::InvalidParameter {
                name: "u_max",
                reason: "must be positive",
            });
        }
        Ok(Self { u_max, k: T::one() })
    }

    /// The same model with stiffness `k` (finite, positive).
    pub fn with_stiffness(self, k: T) -> Result<Self, Error> {
        if !(k.is_finite() && k > T::zero()) {
            return Err(Error::InvalidParameter {
                name: "k",
                reason: "must be positive and finite",
            });
        }
        Ok(Self { k, ..self })
    }

    /// The input bound `u_max`.
    pub fn u_max(&self) -> T {
        self.u_max
    }

    /// The stiffness `k`.
    pub fn stiffness(&self) -> T {
        self.k
    }
}

impl<T: Real> ControlAffine<T, 2, 1> for HarmonicOscillator<T> {
    fn drift(&self, x: &SVector<T, 2>) -> Result<SVector<T, 2>, Error> {
        Ok(SVector::<T, 2>::new(x[1], -(self.k * x[0])))
    }

    fn input_matrix(&self, _x: &SVector<T, 2>) -> Result<SMatrix<T, 2, 1>, Error> {
        Ok(SMatrix::<T, 2, 1>::new(T::zero(), T::one()))
    }

    fn jacobian(&self, _x: &SVector<T, 2>, _u: &SVector<T, 1>) -> Result<SMatrix<T, 2, 2>, Error> {
        Ok(SMatrix::<T, 2, 2>::new(
            T::zero(),
            T::one(),
            -self.k,
            T::zero(),
        ))
    }

    fn input_bounds(&self) -> (SVector<T, 1>, SVector<T, 1>) {
        (
            SVector::<T, 1>::new(-self.u_max),
            SVector::<T, 1>::new(self.u_max),
        )
    }

    fn dynamics(&self, x: &SVector<T, 2>, u: &SVector<T, 1>) -> Result<SVector<T, 2>, Error> {
        Ok(SVector::<T, 2>::new(x[1], -(self.k * x[0]) + u[0]))
    }
}

impl Identifiable<2, 1, 1> for HarmonicOscillator<f64> {
    fn parameters(&self) -> [f64; 1] {
        [self.k]
    }

    fn with_parameters(&self, theta: &[f64; 1]) -> Result<Self, Error> {
        self.with_stiffness(theta[0])
    }

    /// `∂f/∂k = [0, −x1]`.
    fn parameter_sensitivity(
        &self,
        x: &SVector<f64, 2>,
        u: &SVector<f64, 1>,
    ) -> Option<Result<(SVector<f64, 2>, SMatrix<f64, 2, 2>, SMatrix<f64, 2, 1>), Error>> {
        Some(Ok((
            SVector::<f64, 2>::new(x[1], -(self.k * x[0]) + u[0]),
            SMatrix::<f64, 2, 2>::new(0.0, 1.0, -self.k, 0.0),
            SMatrix::<f64, 2, 1>::new(0.0, -x[0]),
        )))
    }
}

impl Family<2, 1, 1> for HarmonicOscillator<f64> {
    const NAME: &'static str = "harmonic-oscillator";
    const SUMMARY: &'static str =
        "ẍ = −k x + u, |u| ≤ u_max, from x0 to rest at the origin (closed form for k = 1)";
    const STATES: &'static [&'static str] = &["x1 (m)", "x2 (m/s)"];
    const PARAMETERS: &'static [Parameter] = &[
        Parameter::positive("k", "1/s²", "stiffness (per unit mass)", 1.0),
        Parameter::bound("u_max", "m/s²", "input bound |u| ≤ u_max", 1.0),
        Parameter::task("x0_1", "m", "initial position", 1.0),
        Parameter::task("x0_2", "m/s", "initial velocity", 0.0),
    ];
    /// A spring 20 % stiffer than the model's.
    const PLANT_MISMATCH: &'static [(&'static str, f64)] = &[("k", 1.2)];

    fn build(values: &[f64]) -> Result<Self, Error> {
        Self::new(values[1])?.with_stiffness(values[0])
    }

    fn task(values: &[f64]) -> (SVector<f64, 2>, SVector<f64, 2>) {
        (
            SVector::<f64, 2>::new(values[2], values[3]),
            SVector::zeros(),
        )
    }

    /// Half-period arcs of alternating sign, `u = −sgn(x1)` first, as many
    /// as the start's distance in units of `2 u_max` asks (at least two).
    fn guess<const K: usize>(values: &[f64]) -> Result<Schedule<K>, Error> {
        let (k, u_max) = (values[0], values[1]);
        let half = core::f64::consts::PI / libm::sqrt(k);
        let amplitude = libm::sqrt(values[2] * values[2] + values[3] * values[3] / k);
        let arcs = (2 + libm::ceil(amplitude * k / (2.0 * u_max)) as usize).min(K);
        let mut schedule = Schedule::new(1);
        let mut level = if values[2] > 0.0 {
            crate::Level::Lower
        } else {
            crate::Level::Upper
        };
        for _ in 0..arcs {
            schedule.push(crate::schedule::Arc {
                input: 0,
                level,
                duration: 0.5 * half,
            })?;
            level = level.opposite();
        }
        Ok(schedule)
    }
}

/// Minimum-time signed intervals `[−t1, +t2]` from `x0 = (a, 0)` to the
/// origin with `|u| ≤ 1` (formulas in the module docs): `u = −1` for `t1`,
/// then `u = +1` for `t2`; `tf = t1 + t2`.
///
/// `None` unless `0 < a ≤ 2`. At `a = 2` the first interval has length zero.
pub fn oscillator_min_time_from_axis(a: f64) -> Option<[f64; 2]> {
    if !(a > 0.0 && a <= 2.0) {
        return None;
    }
    let x = (a * a + 2.0 * a) / 4.0;
    let dx = x - 1.0;
    // Clamp rounding at a = 2 (x = 2 exactly, but keep y real).
    let y = -libm::sqrt(libm::fmax(1.0 - dx * dx, 0.0));
    let t1 = -libm::atan2(y, x + 1.0);
    let t2 = libm::atan2(y, dx) + core::f64::consts::PI;
    Some([-t1, t2])
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    type V2 = SVector<f64, 2>;
    type V1 = SVector<f64, 1>;

    fn rk4_arc(m: &HarmonicOscillator<f64>, mut x: V2, u: f64, t: f64) -> V2 {
        let steps = 2000;
        let dt = t / steps as f64;
        let u = V1::new(u);
        for _ in 0..steps {
            let k1 = m.dynamics(&x, &u).unwrap();
            let k2 = m.dynamics(&(x + k1 * (dt / 2.0)), &u).unwrap();
            let k3 = m.dynamics(&(x + k2 * (dt / 2.0)), &u).unwrap();
            let k4 = m.dynamics(&(x + k3 * dt), &u).unwrap();
            x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0);
        }
        x
    }

    proptest! {
        #[test]
        fn jacobian_matches_finite_differences(
            x1 in -10.0f64..10.0, x2 in -10.0f64..10.0, u in -1.0f64..1.0,
        ) {
            let m = HarmonicOscillator::new(1.0).unwrap();
            let (x, u) = (V2::new(x1, x2), V1::new(u));
            let j = m.jacobian(&x, &u).unwrap();
            for c in 0..2 {
                let h = 1e-5 * (1.0 + x[c].abs());
                let (mut xp, mut xm) = (x, x);
                xp[c] += h;
                xm[c] -= h;
                let d = (m.dynamics(&xp, &u).unwrap() - m.dynamics(&xm, &u).unwrap()) / (2.0 * h);
                prop_assert!((d - j.column(c)).amax() <= 1e-6 * (1.0 + j.amax()));
            }
            let split = m.drift(&x).unwrap() + m.input_matrix(&x).unwrap() * u;
            prop_assert_eq!(split, m.dynamics(&x, &u).unwrap());
            let (f, jj) = m.dynamics_and_jacobian(&x, &u).unwrap();
            prop_assert_eq!((f, jj), (m.dynamics(&x, &u).unwrap(), j));
        }

        #[test]
        fn closed_form_reaches_origin(a in 0.01f64..=2.0) {
            let [s1, s2] = oscillator_min_time_from_axis(a).unwrap();
            prop_assert!(s1 <= 0.0 && s2 > 0.0);
            prop_assert!(-s1 < core::f64::consts::PI && s2 <= core::f64::consts::PI + 1e-12);
            let m = HarmonicOscillator::new(1.0).unwrap();
            let mid = rk4_arc(&m, V2::new(a, 0.0), -1.0, -s1);
            prop_assert!(mid[1] <= 1e-12, "switch in the lower half-plane");
            let end = rk4_arc(&m, mid, 1.0, s2);
            prop_assert!(end.amax() < 1e-9, "{end}");
        }
    }

    #[test]
    fn known_values() {
        let [s1, s2] = oscillator_min_time_from_axis(2.0).unwrap();
        assert!(s1.abs() < 1e-12 && (s2 - core::f64::consts::PI).abs() < 1e-12);
        // a = 1: x = 3/4, y = −√(15)/4.
        let [s1, s2] = oscillator_min_time_from_axis(1.0).unwrap();
        let y = -(15.0f64).sqrt() / 4.0;
        assert!((s1 - (y.atan2(1.75))).abs() < 1e-15);
        assert!((s2 - (y.atan2(-0.25) + core::f64::consts::PI)).abs() < 1e-15);
        for a in [0.0, -1.0, 2.0001, f64::NAN, f64::INFINITY] {
            assert_eq!(oscillator_min_time_from_axis(a), None);
        }
    }

    #[test]
    fn bad_bound_refused() {
        for v in [0.0, -1.0, f64::NAN, f64::NEG_INFINITY] {
            assert!(matches!(
                HarmonicOscillator::new(v),
                Err(Error::InvalidParameter { name: "u_max", .. })
            ));
        }
        let m = HarmonicOscillator::new(1.5).unwrap();
        assert_eq!(m.u_max(), 1.5);
        assert_eq!(m.input_bounds(), (V1::new(-1.5), V1::new(1.5)));
    }
}
