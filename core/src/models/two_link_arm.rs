//! A two-link arm with a torque at each joint: the acrobot's double
//! pendulum fully actuated, the paper's several-inputs case on a nonlinear
//! plant.
//!
//! Same state `x = [θ1, θ2, θ̇1, θ̇2]` (`θ1` from the direction of gravity,
//! `θ2` relative to the first link) and the same mass matrix, Coriolis and
//! gravity terms as the [`acrobot`](super::acrobot) (its module docs give
//! them); the torque vector is `τ = (u1, u2)`, `|u1| ≤ u1_max`,
//! `|u2| ≤ u2_max`:
//!
//! ```text
//! D(θ2) q̈ + h(q, q̇) + φ(q) = [u1, u2]ᵀ
//! d11 = a + b + 2k cos θ2,  d12 = b + k cos θ2,  d22 = b
//! h1  = −k sin θ2 (θ̇2² + 2 θ̇1 θ̇2),  h2 = k sin θ2 θ̇1²
//! φ1  = g1 sin θ1 + g2 sin(θ1 + θ2),  φ2 = g2 sin(θ1 + θ2)
//! ```
//!
//! with `a = m1 lc1² + I1 + m2 l1²`, `b = m2 lc2² + I2`, `k = m2 l1 lc2`,
//! `g1 = (m1 lc1 + m2 l1) g`, `g2 = m2 lc2 g`, so that in eq. (1)
//! `f(x) = [θ̇1, θ̇2, D⁻¹(−h − φ)]`, `g1(x) = [0, 0, d22, −d12] / det D`
//! and `g2(x) = [0, 0, −d12, d11] / det D`.
//!
//! `g = 0` is allowed (and the nominal): a horizontal arm, for which the
//! identified gravity combinations `g1`, `g2` are zero.
//!
//! Task: rest to rest, `x0 = [0, 0, 0, 0]` to `xf = [π/2, −π/2, 0, 0]`
//! (the shoulder a quarter turn one way, the elbow a quarter turn back).

use nalgebra::{SMatrix, SVector};

use super::acrobot::{Torques, TwoLink};
use crate::learn::Identifiable;
use crate::model::ControlAffine;
use crate::{Error, Real};

/// Physical parameters of the two-link arm (SI units): the acrobot's, with
/// a torque bound per joint.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TwoLinkArmParams {
    /// Mass of link 1 (kg).
    pub m1: f64,
    /// Mass of link 2 (kg).
    pub m2: f64,
    /// Length of link 1 (m).
    pub l1: f64,
    /// Length of link 2 (m); it does not enter the dynamics.
    pub l2: f64,
    /// Distance from joint 1 to the centre of mass of link 1 (m).
    pub lc1: f64,
    /// Distance from joint 2 to the centre of mass of link 2 (m).
    pub lc2: f64,
    /// Moment of inertia of link 1 about its centre of mass (kg m²).
    pub i1: f64,
    /// Moment of inertia of link 2 about its centre of mass (kg m²).
    pub i2: f64,
    /// Gravitational acceleration (m/s²); `0` for a horizontal arm.
    pub g: f64,
    /// Shoulder torque bound: `|u1| ≤ u1_max` (N m).
    pub u1_max: f64,
    /// Elbow torque bound: `|u2| ≤ u2_max` (N m).
    pub u2_max: f64,
}

impl TwoLinkArmParams {
    /// The nominal arm: two uniform rods, `m1 = m2 = 1 kg`,
    /// `l1 = l2 = 1 m`, `lc1 = lc2 = 0.5 m`, `I1 = I2 = 1/12 kg m²`,
    /// horizontal (`g = 0`), `u1_max = 2 N m`, `u2_max = 1 N m`.
    pub const fn nominal() -> Self {
        Self {
            m1: 1.0,
            m2: 1.0,
            l1: 1.0,
            l2: 1.0,
            lc1: 0.5,
            lc2: 0.5,
            i1: 1.0 / 12.0,
            i2: 1.0 / 12.0,
            g: 0.0,
            u1_max: 2.0,
            u2_max: 1.0,
        }
    }
}

impl Default for TwoLinkArmParams {
    fn default() -> Self {
        Self::nominal()
    }
}

/// The two-link arm: 4 states, 2 inputs (a torque at each joint).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TwoLinkArm<T: Real> {
    params: TwoLinkArmParams,
    link: TwoLink<T>,
    u_max: [T; 2],
}

impl<T: Real> TwoLinkArm<T> {
    /// Validates the parameters (the acrobot's checks, with both bounds
    /// positive) and builds the model.
    pub fn new(params: TwoLinkArmParams) -> Result<Self, Error> {
        let p = params;
        let link = TwoLink::new(
            [p.m1, p.m2, p.l1, p.l2, p.lc1, p.lc2, p.i1, p.i2, p.g],
            &[("u1_max", p.u1_max), ("u2_max", p.u2_max)],
        )?;
        Ok(Self {
            params,
            link,
            u_max: [T::c(p.u1_max), T::c(p.u2_max)],
        })
    }

    /// The parameters the model was built from.
    pub fn params(&self) -> TwoLinkArmParams {
        self.params
    }

    /// The torques `τ = (u1, u2)`.
    #[inline(always)]
    fn tau(u: &SVector<T, 2>) -> Torques<T> {
        [Some(u[0]), Some(u[1])]
    }
}

impl<T: Real> ControlAffine<T, 4, 2> for TwoLinkArm<T> {
    fn drift(&self, x: &SVector<T, 4>) -> Result<SVector<T, 4>, Error> {
        let s = self.link.solve(x, [None, None]);
        Ok(TwoLink::xdot(x, &s))
    }

    fn input_matrix(&self, x: &SVector<T, 4>) -> Result<SMatrix<T, 4, 2>, Error> {
        let (d11, d12, d22, inv_det) = self.link.mass(x[1].sincos().1);
        let o = T::zero();
        Ok(SMatrix::<T, 4, 2>::new(
            o,
            o, //
            o,
            o, //
            d22 * inv_det,
            -d12 * inv_det, //
            -d12 * inv_det,
            d11 * inv_det,
        ))
    }

    fn jacobian(&self, x: &SVector<T, 4>, u: &SVector<T, 2>) -> Result<SMatrix<T, 4, 4>, Error> {
        let s = self.link.solve(x, Self::tau(u));
        Ok(self.link.jacobian_from(x, &s))
    }

    fn input_bounds(&self) -> (SVector<T, 2>, SVector<T, 2>) {
        let [b1, b2] = self.u_max;
        (SVector::<T, 2>::new(-b1, -b2), SVector::<T, 2>::new(b1, b2))
    }

    #[inline]
    fn dynamics(&self, x: &SVector<T, 4>, u: &SVector<T, 2>) -> Result<SVector<T, 4>, Error> {
        let s = self.link.solve(x, Self::tau(u));
        Ok(TwoLink::xdot(x, &s))
    }

    #[inline]
    fn dynamics_and_jacobian(
        &self,
        x: &SVector<T, 4>,
        u: &SVector<T, 2>,
    ) -> Result<(SVector<T, 4>, SMatrix<T, 4, 4>), Error> {
        let s = self.link.solve(x, Self::tau(u));
        Ok((TwoLink::xdot(x, &s), self.link.jacobian_from(x, &s)))
    }
}

/// The acrobot's five base parameters `θ = [a, b, k, g1, g2]` (module
/// docs), with the acrobot's closed-form sensitivity at `τ = (u1, u2)`.
impl Identifiable<4, 2, 5> for TwoLinkArm<f64> {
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
        u: &SVector<f64, 2>,
    ) -> Option<Result<(SVector<f64, 4>, SMatrix<f64, 4, 4>, SMatrix<f64, 4, 5>), Error>> {
        Some(Ok(self.link.parameter_sensitivity(x, Self::tau(u))))
    }
}

/// The task's initial state: `[0, 0, 0, 0]`.
pub fn x0<T: Real>() -> SVector<T, 4> {
    SVector::<T, 4>::zeros()
}

/// The task's target state: `[π/2, −π/2, 0, 0]`.
pub fn xf<T: Real>() -> SVector<T, 4> {
    let half = T::pi() / T::c(2.0);
    SVector::<T, 4>::new(half, -half, T::zero(), T::zero())
}
