//! A two-input plant for the several-inputs case of the paper ("Several
//! inputs": each input has its own signed intervals, all ending at the same
//! `tf`): two double integrators side by side,
//!
//! ```text
//! ṗ1 = v1,  v̇1 = k1 u1,  ṗ2 = v2,  v̇2 = k2 u2,   |u1| ≤ b1,  |u2| ≤ b2,
//! ```
//!
//! with `x = [p1, v1, p2, v2]`, eq. (1) with `f(x) = [v1, 0, v2, 0]`,
//! `g1 = k1 e2`, `g2 = k2 e4`. The input gains `k1`, `k2` (nominal 1) are
//! the physical parameters in which a plant differs from its model. Each axis alone is a
//! [`DoubleIntegrator`](super::DoubleIntegrator), so the minimum time from
//! `x0` is the larger of the two axes' minimum times; the faster axis then
//! has a family of optimal schedules (it must be slowed to the common `tf`).

use nalgebra::{SMatrix, SVector};

use crate::family::{Family, Parameter};
use crate::learn::Identifiable;
use crate::model::ControlAffine;
use crate::schedule::Schedule;
use crate::{Error, Real};

/// Two decoupled double integrators with bounds `|u1| ≤ b1`, `|u2| ≤ b2`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanarDoubleIntegrator<T: Real> {
    b1: T,
    b2: T,
    k1: T,
    k2: T,
}

fn check_bound<T: Real>(name: &'static str, b: T) -> Result<(), Error> {
    if !b.is_finite() {
        return Err(Error::InvalidParameter {
            name,
            reason: "must be finite",
        });
    }
    if b <= T::zero() {
        return Err(Error::InvalidParameter {
            name,
            reason: "must be positive",
        });
    }
    Ok(())
}

impl<T: Real> PlanarDoubleIntegrator<T> {
    /// Builds the model; `b1` and `b2` must be finite and positive
    /// ([`Error::InvalidParameter`] naming `"b1"` or `"b2"` otherwise).
    pub fn new(b1: T, b2: T) -> Result<Self, Error> {
        check_bound("b1", b1)?;
        check_bound("b2", b2)?;
        Ok(Self {
            b1,
            b2,
            k1: T::one(),
            k2: T::one(),
        })
    }

    /// The same model with input gains `k1`, `k2` (finite, positive).
    pub fn with_gains(self, k1: T, k2: T) -> Result<Self, Error> {
        check_bound("k1", k1)?;
        check_bound("k2", k2)?;
        Ok(Self { k1, k2, ..self })
    }

    /// The input bounds `(b1, b2)`.
    pub fn bounds(&self) -> (T, T) {
        (self.b1, self.b2)
    }
}

impl<T: Real> ControlAffine<T, 4, 2> for PlanarDoubleIntegrator<T> {
    fn drift(&self, x: &SVector<T, 4>) -> Result<SVector<T, 4>, Error> {
        Ok(SVector::<T, 4>::new(x[1], T::zero(), x[3], T::zero()))
    }

    fn input_matrix(&self, _x: &SVector<T, 4>) -> Result<SMatrix<T, 4, 2>, Error> {
        let (o, k1, k2) = (T::zero(), self.k1, self.k2);
        Ok(SMatrix::<T, 4, 2>::new(
            o, o, //
            k1, o, //
            o, o, //
            o, k2,
        ))
    }

    fn jacobian(&self, _x: &SVector<T, 4>, _u: &SVector<T, 2>) -> Result<SMatrix<T, 4, 4>, Error> {
        let (o, l) = (T::zero(), T::one());
        Ok(SMatrix::<T, 4, 4>::new(
            o, l, o, o, //
            o, o, o, o, //
            o, o, o, l, //
            o, o, o, o,
        ))
    }

    fn input_bounds(&self) -> (SVector<T, 2>, SVector<T, 2>) {
        (
            SVector::<T, 2>::new(-self.b1, -self.b2),
            SVector::<T, 2>::new(self.b1, self.b2),
        )
    }

    fn dynamics(&self, x: &SVector<T, 4>, u: &SVector<T, 2>) -> Result<SVector<T, 4>, Error> {
        Ok(SVector::<T, 4>::new(
            x[1],
            self.k1 * u[0],
            x[3],
            self.k2 * u[1],
        ))
    }
}

impl Identifiable<4, 2, 2> for PlanarDoubleIntegrator<f64> {
    fn parameters(&self) -> [f64; 2] {
        [self.k1, self.k2]
    }

    fn with_parameters(&self, theta: &[f64; 2]) -> Result<Self, Error> {
        self.with_gains(theta[0], theta[1])
    }

    /// `∂f/∂k1 = u1 e2`, `∂f/∂k2 = u2 e4`.
    fn parameter_sensitivity(
        &self,
        x: &SVector<f64, 4>,
        u: &SVector<f64, 2>,
    ) -> Option<Result<(SVector<f64, 4>, SMatrix<f64, 4, 4>, SMatrix<f64, 4, 2>), Error>> {
        let mut jp = SMatrix::<f64, 4, 2>::zeros();
        jp[(1, 0)] = u[0];
        jp[(3, 1)] = u[1];
        Some(self.dynamics_and_jacobian(x, u).map(|(f, jx)| (f, jx, jp)))
    }
}

impl Family<4, 2, 2> for PlanarDoubleIntegrator<f64> {
    const NAME: &'static str = "planar-double-integrator";
    const SUMMARY: &'static str =
        "two double integrators v̇j = kj uj, |uj| ≤ bj, to rest at the origin at one tf (two inputs)";
    const STATES: &'static [&'static str] = &["p1 (m)", "v1 (m/s)", "p2 (m)", "v2 (m/s)"];
    const PARAMETERS: &'static [Parameter] = &[
        Parameter::positive("k1", "m/s² per unit u", "input gain of axis 1", 1.0),
        Parameter::positive("k2", "m/s² per unit u", "input gain of axis 2", 1.0),
        Parameter::bound("b1", "1", "input bound |u1| ≤ b1", 1.0),
        Parameter::bound("b2", "1", "input bound |u2| ≤ b2", 1.0),
        Parameter::task("p1", "m", "initial position of axis 1", 1.0),
        Parameter::task("p2", "m", "initial position of axis 2", 1.0),
        Parameter::task("v1", "m/s", "initial velocity of axis 1", 0.0),
        Parameter::task("v2", "m/s", "initial velocity of axis 2", 0.0),
    ];
    /// Both actuators 20 % weaker than the model's. (With one axis
    /// changed, the faster one has a family of optima, slowed by a third
    /// arc; from the model's guess the search then stalls, in learning as
    /// in a cold solve on the plant: see the README's cold-start suite.)
    const PLANT_MISMATCH: &'static [(&'static str, f64)] = &[("k1", 0.8), ("k2", 0.8)];

    fn build(values: &[f64]) -> Result<Self, Error> {
        Self::new(values[2], values[3])?.with_gains(values[0], values[1])
    }

    fn task(values: &[f64]) -> (SVector<f64, 4>, SVector<f64, 4>) {
        (
            SVector::<f64, 4>::new(values[4], values[6], values[5], values[7]),
            SVector::zeros(),
        )
    }

    /// Each axis's own closed-form optimum (`U = kj bj`); the solver
    /// slows the faster one to the common `tf`.
    fn guess<const K: usize>(values: &[f64]) -> Result<Schedule<K>, Error> {
        let axis = |p: f64, v: f64, u: f64| {
            let (tf, t1, sign) = super::double_integrator_min_time([p, v], u);
            let mut arcs: heapless::Vec<f64, 2> = heapless::Vec::new();
            if tf > 0.0 {
                let _ = arcs.push(sign * t1);
                if tf - t1 > 0.0 {
                    let _ = arcs.push(-sign * (tf - t1));
                }
            } else {
                let _ = arcs.push(1e-3);
            }
            arcs
        };
        let a = axis(values[4], values[6], values[0] * values[2]);
        let b = axis(values[5], values[7], values[1] * values[3]);
        Schedule::from_signed_inputs(&[&a, &b])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    type V4 = SVector<f64, 4>;
    type V2 = SVector<f64, 2>;

    proptest! {
        #[test]
        fn jacobian_matches_finite_differences(
            x in (-10.0f64..10.0, -10.0f64..10.0, -10.0f64..10.0, -10.0f64..10.0),
            u in (-2.0f64..2.0, -1.0f64..1.0),
        ) {
            let m = PlanarDoubleIntegrator::new(2.0, 1.0).unwrap();
            let (x, u) = (V4::new(x.0, x.1, x.2, x.3), V2::new(u.0, u.1));
            let j = m.jacobian(&x, &u).unwrap();
            for c in 0..4 {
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
    }

    #[test]
    fn bounds_and_refusals() {
        let m = PlanarDoubleIntegrator::new(2.0, 0.5).unwrap();
        assert_eq!(m.bounds(), (2.0, 0.5));
        assert_eq!(m.input_bounds(), (V2::new(-2.0, -0.5), V2::new(2.0, 0.5)));
        assert!(crate::model::validate_bounds(&m.input_bounds()).is_ok());
        for (b1, b2, name) in [
            (0.0, 1.0, "b1"),
            (1.0, -1.0, "b2"),
            (f64::NAN, 1.0, "b1"),
            (1.0, f64::INFINITY, "b2"),
        ] {
            match PlanarDoubleIntegrator::new(b1, b2) {
                Err(Error::InvalidParameter { name: got, .. }) => assert_eq!(got, name),
                other => panic!("{b1}, {b2}: {other:?}"),
            }
        }
    }
}
