//! The double integrator `ẋ1 = x2`, `ẋ2 = b u`, `|u| ≤ u_max`: eq. (1) with
//! `f(x) = [x2, 0]`, `g = [0, b]`, and a closed-form minimum-time solution
//! to check the solver against. The input gain `b` (nominal 1) is the
//! physical parameter in which a plant differs from its model (a weaker
//! actuator); the closed form below is for `b = 1` (with `b ≠ 1` it holds
//! with `U = b u_max`).
//!
//! # Minimum time to the origin
//!
//! With `U = u_max`, an arc of constant `u = ±U` keeps `x1 ∓ x2²/(2U)`
//! constant (a parabola). The only arcs that reach the origin are
//! `x1 = x2²/(2U), x2 < 0` (with `u = +U`) and `x1 = −x2²/(2U), x2 > 0`
//! (with `u = −U`): together the switching curve `x1 = −x2|x2|/(2U)`.
//! Let `σ = x1 + x2|x2|/(2U)` (positive above/right of the curve).
//!
//! - `σ > 0`: `u = −U`, then `u = +U`. The first arc keeps
//!   `c = x1 + x2²/(2U) > 0`; it meets the curve at `x2s = −√(U c)`, so
//!   `t1 = (x2 + √(U c))/U`, `t2 = √(U c)/U` and
//!   `tf = x2/U + 2 √(x1/U + x2²/(2U²))`.
//! - `σ < 0`: the mirror image (`x → −x`): `u = +U`, then `u = −U`, with
//!   `c = −x1 + x2²/(2U)`, `t1 = (−x2 + √(U c))/U`,
//!   `tf = −x2/U + 2 √(−x1/U + x2²/(2U²))`.
//! - `σ = 0` (on the curve): one arc, `u = −sgn(x2) U` for `tf = |x2|/U`.
//!   At the origin `tf = 0`, and the reported sign is `0`.

use nalgebra::{SMatrix, SVector};

use crate::family::{Family, Parameter};
use crate::learn::Identifiable;
use crate::model::ControlAffine;
use crate::schedule::Schedule;
use crate::{Error, Real};

/// The double integrator `ẋ1 = x2`, `ẋ2 = b u`, `|u| ≤ u_max`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DoubleIntegrator<T: Real> {
    u_max: T,
    b: T,
}

impl<T: Real> DoubleIntegrator<T> {
    /// Builds the model; `u_max` must be finite and positive
    /// ([`Error::InvalidParameter`] otherwise).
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
        Ok(Self { u_max, b: T::one() })
    }

    /// The same model with input gain `b` (finite, positive).
    pub fn with_gain(self, b: T) -> Result<Self, Error> {
        if !(b.is_finite() && b > T::zero()) {
            return Err(Error::InvalidParameter {
                name: "b",
                reason: "must be positive and finite",
            });
        }
        Ok(Self { b, ..self })
    }

    /// The input bound `u_max`.
    pub fn u_max(&self) -> T {
        self.u_max
    }

    /// The input gain `b`.
    pub fn gain(&self) -> T {
        self.b
    }
}

impl<T: Real> ControlAffine<T, 2, 1> for DoubleIntegrator<T> {
    fn drift(&self, x: &SVector<T, 2>) -> Result<SVector<T, 2>, Error> {
        Ok(SVector::<T, 2>::new(x[1], T::zero()))
    }

    fn input_matrix(&self, _x: &SVector<T, 2>) -> Result<SMatrix<T, 2, 1>, Error> {
        Ok(SMatrix::<T, 2, 1>::new(T::zero(), self.b))
    }

    fn jacobian(&self, _x: &SVector<T, 2>, _u: &SVector<T, 1>) -> Result<SMatrix<T, 2, 2>, Error> {
        Ok(SMatrix::<T, 2, 2>::new(
            T::zero(),
            T::one(),
            T::zero(),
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
        Ok(SVector::<T, 2>::new(x[1], self.b * u[0]))
    }
}

impl Identifiable<2, 1, 1> for DoubleIntegrator<f64> {
    fn parameters(&self) -> [f64; 1] {
        [self.b]
    }

    fn with_parameters(&self, theta: &[f64; 1]) -> Result<Self, Error> {
        self.with_gain(theta[0])
    }

    /// `∂f/∂b = [0, u]`.
    fn parameter_sensitivity(
        &self,
        x: &SVector<f64, 2>,
        u: &SVector<f64, 1>,
    ) -> Option<Result<(SVector<f64, 2>, SMatrix<f64, 2, 2>, SMatrix<f64, 2, 1>), Error>> {
        Some(Ok((
            SVector::<f64, 2>::new(x[1], self.b * u[0]),
            SMatrix::<f64, 2, 2>::new(0.0, 1.0, 0.0, 0.0),
            SMatrix::<f64, 2, 1>::new(0.0, u[0]),
        )))
    }
}

impl Family<2, 1, 1> for DoubleIntegrator<f64> {
    const NAME: &'static str = "double-integrator";
    const SUMMARY: &'static str =
        "ẍ = b u, |u| ≤ u_max, from x0 to rest at the origin (closed-form minimum time)";
    const STATES: &'static [&'static str] = &["x1 (m)", "x2 (m/s)"];
    const PARAMETERS: &'static [Parameter] = &[
        Parameter::positive("b", "m/s² per unit u", "input gain", 1.0),
        Parameter::bound("u_max", "1", "input bound |u| ≤ u_max", 1.0),
        Parameter::task("x0_1", "m", "initial position", 1.0),
        Parameter::task("x0_2", "m/s", "initial velocity", 0.0),
    ];
    /// An actuator 20 % weaker than the model's.
    const PLANT_MISMATCH: &'static [(&'static str, f64)] = &[("b", 0.8)];

    fn build(values: &[f64]) -> Result<Self, Error> {
        Self::new(values[1])?.with_gain(values[0])
    }

    fn task(values: &[f64]) -> (SVector<f64, 2>, SVector<f64, 2>) {
        (
            SVector::<f64, 2>::new(values[2], values[3]),
            SVector::zeros(),
        )
    }

    /// The closed-form optimum of the model itself (`U = b u_max`).
    fn guess<const K: usize>(values: &[f64]) -> Result<Schedule<K>, Error> {
        let (tf, t1, sign) =
            double_integrator_min_time([values[2], values[3]], values[0] * values[1]);
        if tf.is_nan() || tf <= 0.0 {
            return Schedule::from_signed(&[1e-3]);
        }
        if tf - t1 > 0.0 {
            Schedule::from_signed(&[sign * t1, -sign * (tf - t1)])
        } else {
            Schedule::from_signed(&[sign * t1])
        }
    }
}

/// Minimum time from `x0` to the origin for the double integrator with
/// `|u| ≤ u_max` (formulas in the module docs).
///
/// Returns `(tf, t1, s)`: the minimum time, the duration of the first arc
/// and its input sign (`+1.0` means `u = +u_max`, `−1.0` means `u = −u_max`).
/// The second arc, if any, has the opposite sign and lasts `tf − t1`; on the
/// switching curve `t1 = tf`. At the origin the result is `(0, 0, 0)`.
/// A non-finite `x0` or a `u_max` that is not finite and positive gives NaN
/// in all three.
pub fn double_integrator_min_time(x0: [f64; 2], u_max: f64) -> (f64, f64, f64) {
    let [x1, x2] = x0;
    let valid = u_max.is_finite() && u_max > 0.0 && x1.is_finite() && x2.is_finite();
    if !valid {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    let u = u_max;
    let sigma = x1 + x2 * libm::fabs(x2) / (2.0 * u);
    if sigma > 0.0 {
        let c = x1 + x2 * x2 / (2.0 * u);
        let r = libm::sqrt(u * c);
        ((x2 + 2.0 * r) / u, (x2 + r) / u, -1.0)
    } else if sigma < 0.0 {
        let c = -x1 + x2 * x2 / (2.0 * u);
        let r = libm::sqrt(u * c);
        ((-x2 + 2.0 * r) / u, (-x2 + r) / u, 1.0)
    } else if x2 > 0.0 {
        (x2 / u, x2 / u, -1.0)
    } else if x2 < 0.0 {
        (-x2 / u, -x2 / u, 1.0)
    } else {
        (0.0, 0.0, 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Exact flow of a constant-input arc.
    fn arc(x: [f64; 2], u: f64, t: f64) -> [f64; 2] {
        [x[0] + x[1] * t + 0.5 * u * t * t, x[1] + u * t]
    }

    proptest! {
        #[test]
        fn jacobian_matches_finite_differences(
            x1 in -10.0f64..10.0, x2 in -10.0f64..10.0, u in -3.0f64..3.0,
        ) {
            let m = DoubleIntegrator::new(3.0).unwrap();
            let (x, u) = (SVector::<f64, 2>::new(x1, x2), SVector::<f64, 1>::new(u));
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
        fn min_time_reaches_origin(
            x1 in -10.0f64..10.0, x2 in -10.0f64..10.0, u_max in 0.2f64..5.0,
        ) {
            let (tf, t1, s) = double_integrator_min_time([x1, x2], u_max);
            prop_assert!(tf >= t1 && t1 >= 0.0 && s.abs() == 1.0);
            let mid = arc([x1, x2], s * u_max, t1);
            let end = arc(mid, -s * u_max, tf - t1);
            let scale = 1.0 + x1.abs() + x2.abs();
            prop_assert!(end[0].abs() < 1e-9 * scale && end[1].abs() < 1e-9 * scale,
                "{end:?}");
            // Optimality (one side of the Bellman equation): following
            // either input for a while and then the closed form from there is
            // a feasible trajectory, so it is never faster.
            for sign in [-1.0, 1.0] {
                for k in 1..100 {
                    let t = k as f64 * 0.05;
                    let m = arc([x1, x2], sign * u_max, t);
                    let (tf2, _, _) = double_integrator_min_time(m, u_max);
                    prop_assert!(t + tf2 >= tf - 1e-9 * (1.0 + tf), "{t} + {tf2} < {tf}");
                }
            }
        }
    }

    #[test]
    fn known_values() {
        // From (1, 0) with U = 1: −1 for 1 s, +1 for 1 s.
        assert_eq!(
            double_integrator_min_time([1.0, 0.0], 1.0),
            (2.0, 1.0, -1.0)
        );
        assert_eq!(
            double_integrator_min_time([-4.0, 0.0], 1.0),
            (4.0, 2.0, 1.0)
        );
        // On the switching curve: one arc.
        assert_eq!(
            double_integrator_min_time([-0.5, 1.0], 1.0),
            (1.0, 1.0, -1.0)
        );
        assert_eq!(
            double_integrator_min_time([1.0, -2.0], 2.0),
            (1.0, 1.0, 1.0)
        );
        assert_eq!(double_integrator_min_time([0.0, 0.0], 1.0), (0.0, 0.0, 0.0));
        assert!(double_integrator_min_time([1.0, 0.0], 0.0).0.is_nan());
        assert!(double_integrator_min_time([f64::NAN, 0.0], 1.0).0.is_nan());
    }

    #[test]
    fn bad_bound_refused() {
        for v in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                DoubleIntegrator::new(v),
                Err(Error::InvalidParameter { name: "u_max", .. })
            ));
        }
        let m = DoubleIntegrator::new(2.0f32).unwrap();
        assert_eq!(m.u_max(), 2.0);
        assert_eq!(
            m.input_bounds(),
            (SVector::<f32, 1>::new(-2.0), SVector::<f32, 1>::new(2.0))
        );
    }
}
