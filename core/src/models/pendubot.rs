//! The pendubot: the acrobot's double pendulum with the torque at the
//! first joint (the shoulder) and the second joint passive.
//!
//! Same state `x = [θ1, θ2, θ̇1, θ̇2]` (`θ1` from straight down, `θ2`
//! relative to the first link), same parameters and the same mass matrix
//! as the [`acrobot`](super::acrobot) (its module docs give `D`, `h`, `φ`);
//! only the torque vector differs, `|u| ≤ u_max`:
//!
//! ```text
//! D(θ2) q̈ + h(q, q̇) + φ(q) = [u, 0]ᵀ
//! d11 = a + b + 2k cos θ2,  d12 = b + k cos θ2,  d22 = b
//! h1  = −k sin θ2 (θ̇2² + 2 θ̇1 θ̇2),  h2 = k sin θ2 θ̇1²
//! φ1  = g1 sin θ1 + g2 sin(θ1 + θ2),  φ2 = g2 sin(θ1 + θ2)
//! ```
//!
//! with `a = m1 lc1² + I1 + m2 l1²`, `b = m2 lc2² + I2`, `k = m2 l1 lc2`,
//! `g1 = (m1 lc1 + m2 l1) g`, `g2 = m2 lc2 g`, so that in eq. (1)
//! `f(x) = [θ̇1, θ̇2, D⁻¹(−h − φ)]` and
//! `g(x) = [0, 0, D⁻¹ [1, 0]ᵀ] = [0, 0, d22, −d12] / det D`.
//!
//! The mass-matrix solve, the analytic state Jacobian and the closed-form
//! parameter sensitivity are the acrobot's, shared through its two-link
//! core. Note that with `lc2 = 0` (the acrobot's nominal) the pendubot is
//! not controllable: `k = g2 = 0` and the second row reads
//! `b (θ̈1 + θ̈2) = 0`, so the absolute angle of the second link only
//! drifts; the pendubot's nominal parameters are two uniform rods.
//!
//! Task: the swing-up from straight down at rest, `x0 = [0, 0, 0, 0]`, to
//! straight up at rest, `xf = [π, 0, 0, 0]`.

use nalgebra::{SMatrix, SVector};

use super::acrobot::{AcrobotParams, Torques, TwoLink};
use crate::learn::Identifiable;
use crate::model::ControlAffine;
use crate::{Error, Real};

/// The pendubot plant: 4 states, 1 input (torque at joint 1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pendubot<T: Real> {
    params: AcrobotParams,
    link: TwoLink<T>,
    u_max: T,
}

/// The pendubot's nominal parameters: two uniform rods,
/// `m1 = m2 = 1 kg`, `l1 = l2 = 1 m`, `lc1 = lc2 = 0.5 m`,
/// `I1 = I2 = 1/12 kg m²`, `g = 9.81 m/s²`, and `u_max = 4 N m`.
pub const fn nominal() -> AcrobotParams {
    AcrobotParams {
        m1: 1.0,
        m2: 1.0,
        l1: 1.0,
        l2: 1.0,
        lc1: 0.5,
        lc2: 0.5,
        i1: 1.0 / 12.0,
        i2: 1.0 / 12.0,
        g: 9.81,
        u_max: 4.0,
    }
}

impl<T: Real> Pendubot<T> {
    /// Validates the parameters (as [`Acrobot::new`](super::Acrobot::new)
    /// does) and builds the model.
    pub fn new(params: AcrobotParams) -> Result<Self, Error> {
        let p = params;
        let link = TwoLink::new(
            [p.m1, p.m2, p.l1, p.l2, p.lc1, p.lc2, p.i1, p.i2, p.g],
            &[("u_max", p.u_max)],
        )?;
        Ok(Self {
            params,
            link,
            u_max: T::c(p.u_max),
        })
    }

    /// The parameters the model was built from.
    pub fn params(&self) -> AcrobotParams {
        self.params
    }

    /// The torques `τ = (u, 0)`.
    #[inline(always)]
    fn tau(u: T) -> Torques<T> {
        [Some(u), None]
    }
}

impl<T: Real> ControlAffine<T, 4, 1> for Pendubot<T> {
    fn drift(&self, x: &SVector<T, 4>) -> Result<SVector<T, 4>, Error> {
        let s = self.link.solve(x, [None, None]);
        Ok(TwoLink::xdot(x, &s))
    }

    fn input_matrix(&self, x: &SVector<T, 4>) -> Result<SMatrix<T, 4, 1>, Error> {
        let (_, d12, d22, inv_det) = self.link.mass(x[1].sincos().1);
        Ok(SMatrix::<T, 4, 1>::new(
            T::zero(),
            T::zero(),
            d22 * inv_det,
            -d12 * inv_det,
        ))
    }

    fn jacobian(&self, x: &SVector<T, 4>, u: &SVector<T, 1>) -> Result<SMatrix<T, 4, 4>, Error> {
        let s = self.link.solve(x, Self::tau(u[0]));
        Ok(self.link.jacobian_from(x, &s))
    }

    fn input_bounds(&self) -> (SVector<T, 1>, SVector<T, 1>) {
        (
            SVector::<T, 1>::new(-self.u_max),
            SVector::<T, 1>::new(self.u_max),
        )
    }

    #[inline]
    fn dynamics(&self, x: &SVector<T, 4>, u: &SVector<T, 1>) -> Result<SVector<T, 4>, Error> {
        let s = self.link.solve(x, Self::tau(u[0]));
        Ok(TwoLink::xdot(x, &s))
    }

    #[inline]
    fn dynamics_and_jacobian(
        &self,
        x: &SVector<T, 4>,
        u: &SVector<T, 1>,
    ) -> Result<(SVector<T, 4>, SMatrix<T, 4, 4>), Error> {
        let s = self.link.solve(x, Self::tau(u[0]));
        Ok((TwoLink::xdot(x, &s), self.link.jacobian_from(x, &s)))
    }
}

/// The acrobot's five base parameters `θ = [a, b, k, g1, g2]` (module
/// docs), with the acrobot's closed-form sensitivity at `τ = (u, 0)`.
impl Identifiable<4, 1, 5> for Pendubot<f64> {
    fn parameters(&self) -> [f64; 5] {
        self.link.base()
    }

    fn with_parameters(&self, theta: &[f64; 5]) -> Result<Self, Error> {
        Ok(Self {
            link: TwoLink::from_base(theta)?,
            ..*self
        })
    }

    fn parameter_sensitivity(
        &self,
        x: &SVector<f64, 4>,
        u: &SVector<f64, 1>,
    ) -> Option<Result<(SVector<f64, 4>, SMatrix<f64, 4, 4>, SMatrix<f64, 4, 5>), Error>> {
        Some(Ok(self.link.parameter_sensitivity(x, Self::tau(u[0]))))
    }
}

/// The task's initial state: straight down at rest, `[0, 0, 0, 0]`.
pub fn x0<T: Real>() -> SVector<T, 4> {
    SVector::<T, 4>::zeros()
}

/// The task's target state: straight up at rest, `[π, 0, 0, 0]`.
pub fn xf<T: Real>() -> SVector<T, 4> {
    SVector::<T, 4>::new(T::pi(), T::zero(), T::zero(), T::zero())
}
