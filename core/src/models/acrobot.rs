//! The acrobot of DeJong and Spong (paper.md, "Case study: the acrobot").
//!
//! A double pendulum with one torque `u` at the second joint, `|u| ≤ u_max`.
//! State `x = [θ1, θ2, θ̇1, θ̇2]`, `θ1` measured from straight down and `θ2`
//! relative to the first link. With `q = [θ1, θ2]` the equations of motion
//! are `D(θ2) q̈ + h(q, q̇) + φ(q) = [0, u]ᵀ`, where
//!
//! ```text
//! d11 = m1 lc1² + m2 (l1² + lc2² + 2 l1 lc2 cos θ2) + I1 + I2
//! d12 = m2 (lc2² + l1 lc2 cos θ2) + I2
//! d22 = m2 lc2² + I2
//! h1  = −m2 l1 lc2 sin θ2 (θ̇2² + 2 θ̇1 θ̇2)
//! h2  =  m2 l1 lc2 sin θ2 θ̇1²
//! φ2  =  m2 lc2 g sin(θ1 + θ2)
//! φ1  = (m1 lc1 + m2 l1) g sin θ1 + φ2
//! ```
//!
//! so that, in the input-affine form of eq. (1),
//! `f(x) = [θ̇1, θ̇2, D⁻¹(−h − φ)]` and `g(x) = [0, 0, D⁻¹ [0, 1]ᵀ]`.
//! The general form is implemented (`lc2 ≠ 0` included), not only the
//! nominal `lc2 = 0` case in which the coupling terms vanish.
//!
//! Writing `a = m1 lc1² + I1 + m2 l1²`, `b = m2 lc2² + I2`, `k = m2 l1 lc2`:
//! `d11 = a + b + 2k cos θ2`, `d12 = b + k cos θ2`, `d22 = b` and
//! `det D = a b − k² cos² θ2 ≥ a b − k²`, so `D` is positive definite for
//! every `θ2` iff `b > 0` and `a b > k²`; [`Acrobot::new`] checks this.
//!
//! The state Jacobian (for the first variation (10) and the costate
//! equation (5)) is analytic: with `q̈ = D⁻¹(τ − h − φ)`,
//!
//! ```text
//! ∂q̈/∂θ1 = −D⁻¹ ∂φ/∂θ1
//! ∂q̈/∂θ2 = −D⁻¹ (∂D/∂θ2 q̈ + ∂h/∂θ2 + ∂φ/∂θ2)
//! ∂q̈/∂q̇  = −D⁻¹ ∂h/∂q̇
//! ```
//!
//! The mass matrix is inverted in closed form (2 × 2), once per call.

use nalgebra::{SMatrix, SVector};

use crate::family::{Family, Parameter};
use crate::learn::Identifiable;
use crate::model::{ControlAffine, Parameters};
use crate::schedule::{Arc, Level, Schedule};
use crate::{Error, Real};

/// Physical parameters of the acrobot (SI units).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AcrobotParams {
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
    /// Gravitational acceleration (m/s²).
    pub g: f64,
    /// Torque bound: `|u| ≤ u_max` (N m).
    pub u_max: f64,
}

impl AcrobotParams {
    /// The paper's nominal parameters: `m1 = m2 = 1, l1 = l2 = 1, g = 9.81,
    /// I1 = 1/6, I2 = 1/2, lc1 = 1/2, lc2 = 0, u_max = 3`.
    pub const fn nominal() -> Self {
        Self {
            m1: 1.0,
            m2: 1.0,
            l1: 1.0,
            l2: 1.0,
            lc1: 0.5,
            lc2: 0.0,
            i1: 1.0 / 6.0,
            i2: 0.5,
            g: 9.81,
            u_max: 3.0,
        }
    }

    /// The paper's "actual" plant of the learning experiment: nominal with
    /// both masses 40 % larger (`m1 = m2 = 1.4`).
    pub const fn paper_plant() -> Self {
        let mut p = Self::nominal();
        p.m1 = 1.4;
        p.m2 = 1.4;
        p
    }
}

impl Default for AcrobotParams {
    fn default() -> Self {
        Self::nominal()
    }
}

impl Parameters for AcrobotParams {
    const NAMES: &'static [&'static str] = &[
        "m1", "m2", "l1", "l2", "lc1", "lc2", "i1", "i2", "g", "u_max",
    ];

    fn get(&self, name: &str) -> Option<f64> {
        Some(match name {
            "m1" => self.m1,
            "m2" => self.m2,
            "l1" => self.l1,
            "l2" => self.l2,
            "lc1" => self.lc1,
            "lc2" => self.lc2,
            "i1" => self.i1,
            "i2" => self.i2,
            "g" => self.g,
            "u_max" => self.u_max,
            _ => return None,
        })
    }

    fn with_all(&self, changes: &[(&str, f64)]) -> Result<Self, Error> {
        let mut p = *self;
        for &(name, value) in changes {
            let slot = match name {
                "m1" => &mut p.m1,
                "m2" => &mut p.m2,
                "l1" => &mut p.l1,
                "l2" => &mut p.l2,
                "lc1" => &mut p.lc1,
                "lc2" => &mut p.lc2,
                "i1" => &mut p.i1,
                "i2" => &mut p.i2,
                "g" => &mut p.g,
                "u_max" => &mut p.u_max,
                _ => return Err(Error::UnknownParameter),
            };
            *slot = value;
        }
        Acrobot::<f64>::new(p)?;
        Ok(p)
    }
}

/// The acrobot plant: 4 states, 1 input (torque at joint 2).
///
/// Holds the validated parameters and the constants of the equations of
/// motion in the scalar type `T`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Acrobot<T: Real> {
    params: AcrobotParams,
    link: TwoLink<T>,
    u_max: T,
}

/// The two-link core shared by the acrobot, the pendubot and the two-link
/// arm: the five base parameters of `D`, `h`, `φ` (module docs) and, from
/// them, the solve for `q̈` at a joint torque vector `τ`, the state
/// Jacobian and the parameter sensitivity, written once.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct TwoLink<T: Real> {
    /// `m1 lc1² + I1 + m2 l1²`.
    a: T,
    /// `m2 lc2² + I2` (= `d22`).
    b: T,
    /// `m2 l1 lc2`.
    k: T,
    /// `(m1 lc1 + m2 l1) g`.
    g1: T,
    /// `m2 lc2 g`.
    g2: T,
}

/// The joint torques `τ = (τ1, τ2)`: `None` for an unactuated joint, whose
/// residual is formed as `−h − φ` (adding an exact `0` would change the
/// sign of a zero result, and the acrobot's last digits must not move).
pub(crate) type Torques<T> = [Option<T>; 2];

/// The quantities shared by the right side and its Jacobian.
pub(crate) struct Solved<T> {
    /// `sin θ2`, `cos θ2`.
    s2: T,
    c2: T,
    /// `sin θ1`, `cos θ1`, `sin(θ1 + θ2)`, `cos(θ1 + θ2)`.
    s1: T,
    c1: T,
    s12: T,
    c12: T,
    /// Entries of `D`.
    d11: T,
    d12: T,
    d22: T,
    /// `1 / det D`.
    inv_det: T,
    /// `q̈`.
    pub(crate) qdd1: T,
    pub(crate) qdd2: T,
}

/// The largest magnitude of any acrobot parameter (SI units).
pub const MAX_PARAMETER: f64 = 1e6;

pub(crate) fn invalid(name: &'static str, reason: &'static str) -> Error {
    Error::InvalidParameter { name, reason }
}

/// `τ − h − φ` for one joint.
#[inline(always)]
fn residual<T: Real>(tau: Option<T>, h: T, phi: T) -> T {
    match tau {
        Some(tau) => tau - h - phi,
        None => -h - phi,
    }
}

impl<T: Real> TwoLink<T> {
    /// Validates the physical parameters (in [`AcrobotParams`] order:
    /// `m1 m2 l1 l2 lc1 lc2 i1 i2 g`) and the input bounds, and builds the
    /// core; the checks and their order are those of [`Acrobot::new`].
    pub(crate) fn new(physical: [f64; 9], bounds: &[(&'static str, f64)]) -> Result<Self, Error> {
        let [m1, m2, l1, l2, lc1, lc2, i1, i2, g] = physical;
        let named = [
            ("m1", m1),
            ("m2", m2),
            ("l1", l1),
            ("l2", l2),
            ("lc1", lc1),
            ("lc2", lc2),
            ("i1", i1),
            ("i2", i2),
            ("g", g),
        ];
        for &(name, v) in named.iter().chain(bounds) {
            if !v.is_finite() {
                return Err(invalid(name, "must be finite"));
            }
            // SI units; past this the mass matrix's products overflow or
            // lose every digit, which would read as "singular".
            if v.abs() > MAX_PARAMETER {
                return Err(invalid(name, "must be at most 1e6 in magnitude"));
            }
        }
        for (name, v) in [("m1", m1), ("m2", m2), ("l1", l1), ("l2", l2)] {
            if v <= 0.0 {
                return Err(invalid(name, "must be positive"));
            }
        }
        for (name, v) in [("lc1", lc1), ("lc2", lc2), ("i1", i1), ("i2", i2)] {
            if v < 0.0 {
                return Err(invalid(name, "must be non-negative"));
            }
        }
        for &(name, v) in bounds {
            if v <= 0.0 {
                return Err(invalid(name, "must be positive"));
            }
        }
        let a = m1 * lc1 * lc1 + i1 + m2 * l1 * l1;
        let b = m2 * lc2 * lc2 + i2;
        let k = m2 * l1 * lc2;
        let det_min = a * b - k * k;
        // Written so that NaN from overflowing products is refused too.
        let positive_definite =
            b > 0.0 && det_min.is_finite() && det_min > 1e-12 * (a + b) * (a + b);
        if !positive_definite {
            return Err(Error::SingularMassMatrix);
        }
        Ok(Self {
            a: T::c(a),
            b: T::c(b),
            k: T::c(k),
            g1: T::c((m1 * lc1 + m2 * l1) * g),
            g2: T::c(m2 * lc2 * g),
        })
    }

    /// `D(θ2)` and `1 / det D`: `(d11, d12, d22, inv_det)`.
    #[inline(always)]
    pub(crate) fn mass(&self, c2: T) -> (T, T, T, T) {
        let kc = self.k * c2;
        let d22 = self.b;
        let d12 = self.b + kc;
        let d11 = self.a + self.b + T::c(2.0) * kc;
        let inv_det = T::one() / (d11 * d22 - d12 * d12);
        (d11, d12, d22, inv_det)
    }

    /// Mass matrix, its inverse determinant and `q̈` at the joint torques.
    #[inline(always)]
    pub(crate) fn solve(&self, x: &SVector<T, 4>, tau: Torques<T>) -> Solved<T> {
        let (th1, th2, w1, w2) = (x[0], x[1], x[2], x[3]);
        let two = T::c(2.0);
        let (s2, c2) = th2.sincos();
        let (s1, c1) = th1.sincos();
        // The angle sum from the two: a third sincos costs more than it
        // gains (its rounding differs in the last bit only).
        let (s12, c12) = (s1 * c2 + c1 * s2, c1 * c2 - s1 * s2);
        let (d11, d12, d22, inv_det) = self.mass(c2);
        let ks = self.k * s2;
        let h1 = -ks * (w2 * w2 + two * w1 * w2);
        let h2 = ks * w1 * w1;
        let phi2 = self.g2 * s12;
        let phi1 = self.g1 * s1 + phi2;
        let r1 = residual(tau[0], h1, phi1);
        let r2 = residual(tau[1], h2, phi2);
        let qdd1 = (d22 * r1 - d12 * r2) * inv_det;
        let qdd2 = (d11 * r2 - d12 * r1) * inv_det;
        Solved {
            s2,
            c2,
            s1,
            c1,
            s12,
            c12,
            d11,
            d12,
            d22,
            inv_det,
            qdd1,
            qdd2,
        }
    }

    /// `ẋ = [θ̇1, θ̇2, q̈]` of a solve.
    #[inline(always)]
    pub(crate) fn xdot(x: &SVector<T, 4>, s: &Solved<T>) -> SVector<T, 4> {
        SVector::<T, 4>::new(x[2], x[3], s.qdd1, s.qdd2)
    }

    /// The state Jacobian at a solve (it depends on `τ` through `q̈` only).
    #[inline(always)]
    pub(crate) fn jacobian_from(&self, x: &SVector<T, 4>, s: &Solved<T>) -> SMatrix<T, 4, 4> {
        let (w1, w2) = (x[2], x[3]);
        let two = T::c(2.0);
        // D⁻¹ = inv_det [d22 −d12; −d12 d11].
        let apply = |v1: T, v2: T| {
            (
                (s.d22 * v1 - s.d12 * v2) * s.inv_det,
                (s.d11 * v2 - s.d12 * v1) * s.inv_det,
            )
        };
        let ks = self.k * s.s2;
        let kc = self.k * s.c2;
        // ∂φ/∂θ1 and ∂φ/∂θ2.
        let dphi2 = self.g2 * s.c12;
        let dphi1_dth1 = self.g1 * s.c1 + dphi2;
        // ∂D/∂θ2 q̈: ∂d11/∂θ2 = −2 k s2, ∂d12/∂θ2 = −k s2, ∂d22/∂θ2 = 0.
        let dd_qdd1 = -two * ks * s.qdd1 - ks * s.qdd2;
        let dd_qdd2 = -ks * s.qdd1;
        // ∂h/∂θ2.
        let dh1_dth2 = -kc * (w2 * w2 + two * w1 * w2);
        let dh2_dth2 = kc * w1 * w1;
        // ∂h/∂q̇.
        let dh1_dw1 = -two * ks * w2;
        let dh1_dw2 = -two * ks * (w1 + w2);
        let dh2_dw1 = two * ks * w1;

        let (a1, a2) = apply(-dphi1_dth1, -dphi2);
        let (b1, b2) = apply(-(dd_qdd1 + dh1_dth2 + dphi2), -(dd_qdd2 + dh2_dth2 + dphi2));
        let (c1, c2) = apply(-dh1_dw1, -dh2_dw1);
        let (e1, e2) = apply(-dh1_dw2, T::zero());

        let (o, l) = (T::zero(), T::one());
        SMatrix::<T, 4, 4>::new(
            o, o, l, o, //
            o, o, o, l, //
            a1, b1, c1, e1, //
            a2, b2, c2, e2,
        )
    }
}

impl TwoLink<f64> {
    /// The base parameters `[a, b, k, g1, g2]`.
    pub(crate) fn base(&self) -> [f64; 5] {
        [self.a, self.b, self.k, self.g1, self.g2]
    }

    /// The core from base parameters (validated: finite, `a, b > 0`,
    /// `a b − k² > 10⁻¹² (a + b)²`).
    pub(crate) fn from_base(theta: &[f64; 5]) -> Result<Self, Error> {
        let [a, b, k, g1, g2] = *theta;
        for (name, v) in [("a", a), ("b", b), ("k", k), ("g1", g1), ("g2", g2)] {
            if !v.is_finite() {
                return Err(invalid(name, "must be finite"));
            }
        }
        if !(a > 0.0 && b > 0.0 && a * b - k * k > 1e-12 * (a + b) * (a + b)) {
            return Err(Error::SingularMassMatrix);
        }
        Ok(Self { a, b, k, g1, g2 })
    }

    /// `(f, ∂f/∂x, ∂f/∂θ)` at the joint torques: see
    /// [`Acrobot::parameter_sensitivity`](Identifiable::parameter_sensitivity).
    #[allow(clippy::type_complexity)]
    pub(crate) fn parameter_sensitivity(
        &self,
        x: &SVector<f64, 4>,
        tau: Torques<f64>,
    ) -> (SVector<f64, 4>, SMatrix<f64, 4, 4>, SMatrix<f64, 4, 5>) {
        let s = self.solve(x, tau);
        let (w1, w2) = (x[2], x[3]);
        let apply = |v1: f64, v2: f64| {
            (
                (s.d22 * v1 - s.d12 * v2) * s.inv_det,
                (s.d11 * v2 - s.d12 * v1) * s.inv_det,
            )
        };
        let (q1, q2) = (s.qdd1, s.qdd2);
        // Each column: ∂(τ − h − φ)/∂θ_p − ∂D/∂θ_p q̈.
        let columns = [
            apply(-q1, 0.0),
            apply(-(q1 + q2), -(q1 + q2)),
            apply(
                s.s2 * (w2 * w2 + 2.0 * w1 * w2) - s.c2 * (2.0 * q1 + q2),
                -s.s2 * w1 * w1 - s.c2 * q1,
            ),
            apply(-s.s1, 0.0),
            apply(-s.s12, -s.s12),
        ];
        let mut jp = SMatrix::<f64, 4, 5>::zeros();
        for (p, (d1, d2)) in columns.into_iter().enumerate() {
            jp[(2, p)] = d1;
            jp[(3, p)] = d2;
        }
        let xdot = SVector::<f64, 4>::new(w1, w2, q1, q2);
        (xdot, self.jacobian_from(x, &s), jp)
    }
}

impl<T: Real> Acrobot<T> {
    /// Validates the parameters and builds the model.
    ///
    /// Refuses non-finite values, magnitudes above [`MAX_PARAMETER`],
    /// `m1, m2, l1, l2, u_max ≤ 0` or
    /// `lc1, lc2, i1, i2 < 0` with [`Error::InvalidParameter`], and a mass
    /// matrix that is not positive definite for every `θ2`
    /// (`b ≤ 0` or `a b − k² ≤ 10⁻¹² (a + b)²`, see the module docs) with
    /// [`Error::SingularMassMatrix`].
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

    /// The torques `τ = (0, u)`.
    #[inline(always)]
    fn tau(u: T) -> Torques<T> {
        [None, Some(u)]
    }
}

impl<T: Real> ControlAffine<T, 4, 1> for Acrobot<T> {
    fn drift(&self, x: &SVector<T, 4>) -> Result<SVector<T, 4>, Error> {
        let s = self.link.solve(x, Self::tau(T::zero()));
        Ok(TwoLink::xdot(x, &s))
    }

    fn input_matrix(&self, x: &SVector<T, 4>) -> Result<SMatrix<T, 4, 1>, Error> {
        let (d11, d12, _, inv_det) = self.link.mass(x[1].sincos().1);
        Ok(SMatrix::<T, 4, 1>::new(
            T::zero(),
            T::zero(),
            -d12 * inv_det,
            d11 * inv_det,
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

/// The acrobot's dynamics are linear in five base parameters,
/// `θ = [a, b, k, g1, g2]` with `a = m1 lc1² + I1 + m2 l1²`,
/// `b = m2 lc2² + I2`, `k = m2 l1 lc2`, `g1 = (m1 lc1 + m2 l1) g`,
/// `g2 = m2 lc2 g`: exactly what trajectories can identify (the physical
/// parameters are not separately identifiable). A model built from base
/// parameters reports, through [`Acrobot::params`], the physical parameters
/// of the model it was derived from.
impl Identifiable<4, 1, 5> for Acrobot<f64> {
    fn parameters(&self) -> [f64; 5] {
        self.link.base()
    }

    fn with_parameters(&self, theta: &[f64; 5]) -> Result<Self, Error> {
        Ok(Self {
            link: TwoLink::from_base(theta)?,
            ..*self
        })
    }

    /// `∂q̈/∂θ = D⁻¹ (∂(τ − h − φ)/∂θ − ∂D/∂θ q̈)`; `D`, `h` and `φ` are
    /// linear in `θ`: `∂D/∂a = [1 0; 0 0]`, `∂D/∂b = [1 1; 1 1]`,
    /// `∂D/∂k = cos θ2 [2 1; 1 0]`, `∂h/∂k = sin θ2 [−(θ̇2² + 2θ̇1θ̇2), θ̇1²]`,
    /// `∂φ/∂g1 = [sin θ1, 0]`, `∂φ/∂g2 = sin(θ1 + θ2) [1, 1]`.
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

/// The parameter table of a DeJong–Spong double pendulum (the acrobot's,
/// the pendubot's, the two-link arm's), from `nominal` (anything with the
/// fields `m1 m2 l1 l2 lc1 lc2 i1 i2 g`), with `g`'s entry and the input
/// bounds' entries after it: one table, its checks those of
/// `TwoLink::new` (masses and lengths positive, the rest non-negative).
macro_rules! two_link_parameters {
    ($nominal:expr, $g:expr; $($bound:expr),+ $(,)?) => {
        &[
            Parameter::positive("m1", "kg", "mass of link 1", $nominal.m1),
            Parameter::positive("m2", "kg", "mass of link 2", $nominal.m2),
            Parameter::positive("l1", "m", "length of link 1", $nominal.l1),
            Parameter::positive("l2", "m", "length of link 2 (not in the dynamics)", $nominal.l2),
            Parameter::positive("lc1", "m", "joint 1 to the centre of mass of link 1", $nominal.lc1)
                .within(0.0, 1e6),
            Parameter::positive("lc2", "m", "joint 2 to the centre of mass of link 2", $nominal.lc2)
                .within(0.0, 1e6),
            Parameter::positive("i1", "kg m²", "inertia of link 1 about its centre of mass", $nominal.i1)
                .within(0.0, 1e6),
            Parameter::positive("i2", "kg m²", "inertia of link 2 about its centre of mass", $nominal.i2)
                .within(0.0, 1e6),
            $g,
            $($bound),+
        ]
    };
}
pub(crate) use two_link_parameters;

impl Family<4, 1, 5> for Acrobot<f64> {
    const NAME: &'static str = "acrobot";
    const SUMMARY: &'static str =
        "the paper's case study: double pendulum, torque at joint 2, swing-up from down to up";
    const STATES: &'static [&'static str] = &["θ1 (rad)", "θ2 (rad)", "θ̇1 (rad/s)", "θ̇2 (rad/s)"];
    const PARAMETERS: &'static [Parameter] = two_link_parameters!(
        AcrobotParams::nominal(),
        Parameter::positive("g", "m/s²", "gravitational acceleration", 9.81).within(0.0, 1e6);
        Parameter::bound("u_max", "N m", "torque bound |u| ≤ u_max", 3.0),
    );
    /// The paper's actual plant: both masses 40 % heavier.
    const PLANT_MISMATCH: &'static [(&'static str, f64)] = &[("m1", 1.4), ("m2", 1.4)];

    fn build(values: &[f64]) -> Result<Self, Error> {
        let p = AcrobotParams::nominal().with_all(
            &AcrobotParams::NAMES
                .iter()
                .zip(values)
                .map(|(n, v)| (*n, *v))
                .collect::<heapless::Vec<_, 10>>(),
        )?;
        Self::new(p)
    }

    fn task(_values: &[f64]) -> (SVector<f64, 4>, SVector<f64, 4>) {
        (x0(), xf())
    }

    /// The paper's guess at `u_max = 3` ([`paper_initial_guess`]), and
    /// [`swing_up_guess`] with [`swing_up_swings`] at other torques.
    fn guess<const K: usize>(values: &[f64]) -> Result<Schedule<K>, Error> {
        let u_max = values[9];
        if u_max == 3.0 {
            Schedule::from_signed(&paper_initial_guess())
        } else {
            swing_up_guess(u_max, swing_up_swings(u_max))
        }
    }
}

/// The paper's guess generalised to other torques:
/// `1.95 [−0.5, +1, −1, …, ±1, ∓0.5] / u_max` with `swings` full swings
/// (the paper's is `swings = 11` at `u_max = 3`); the closing half swing
/// opposes the last full one, so no two neighbours merge.
pub fn swing_up_guess<const K: usize>(u_max: f64, swings: usize) -> Result<Schedule<K>, Error> {
    if !(u_max.is_finite() && u_max > 0.0) {
        return Err(invalid("u_max", "must be positive and finite"));
    }
    let mut schedule = Schedule::new(1);
    let mut level = Level::Lower;
    let mut push = |level: Level, swing: f64| {
        schedule.push(Arc {
            input: 0,
            level,
            duration: 1.95 * swing / u_max,
        })
    };
    push(level, 0.5)?;
    for _ in 0..swings {
        level = level.opposite();
        push(level, 1.0)?;
    }
    push(level.opposite(), 0.5)?;
    Ok(schedule)
}

/// The full swings of the cold-start rule for [`swing_up_guess`]: 11 at
/// 3 N m and two more per 0.5 N m below, none fewer above (the durations
/// already scale as `1/u_max`, as the minimum time does).
pub fn swing_up_swings(u_max: f64) -> usize {
    let steps = libm::round((3.0 - u_max) / 0.5).max(0.0);
    11 + 2 * steps as usize
}

/// The paper's initial guess of signed intervals,
/// `1.95 [−0.5 1 −1 1 −1 1 −1 1 −1 1 −1 1 −0.5] / u_max` with `u_max = 3`
/// (13 intervals, 7.8 s).
pub fn paper_initial_guess() -> [f64; 13] {
    let pattern = [
        -0.5, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -0.5,
    ];
    pattern.map(|v| 1.95 * v / 3.0)
}

/// The paper's true optimal signed intervals for the actual plant
/// ([`AcrobotParams::paper_plant`]), Table 1; `tf = 7.5512 s`.
pub const PAPER_TRUE_OPTIMUM: [f64; 8] = [
    -0.4093, 0.9676, -0.9648, 1.0291, -1.0267, 1.2080, -1.3748, 0.5709,
];

/// The paper's learned signed intervals (model nominal, plant actual),
/// Table 1; `tf = 7.5930 s`.
pub const PAPER_LEARNED: [f64; 8] = [
    -0.3697, 0.9805, -1.0187, 1.0428, -1.0806, 1.2033, -1.3276, 0.5700,
];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::testing;
    use proptest::prelude::*;

    type V4 = SVector<f64, 4>;
    type V1 = SVector<f64, 1>;

    fn params_strategy() -> impl Strategy<Value = AcrobotParams> {
        (
            (0.2f64..3.0, 0.2f64..3.0, 0.2f64..2.0, 0.2f64..2.0),
            (0.0f64..1.0, 0.0f64..1.5, 0.01f64..1.0, 0.01f64..1.0),
            (0.0f64..20.0, 0.5f64..5.0),
        )
            .prop_map(|((m1, m2, l1, l2), (lc1f, lc2, i1, i2), (g, u_max))| {
                AcrobotParams {
                    m1,
                    m2,
                    l1,
                    l2,
                    lc1: lc1f * l1,
                    lc2,
                    i1,
                    i2,
                    g,
                    u_max,
                }
            })
    }

    fn state_strategy() -> impl Strategy<Value = V4> {
        (-7.0f64..7.0, -7.0f64..7.0, -5.0f64..5.0, -5.0f64..5.0)
            .prop_map(|(a, b, c, d)| V4::new(a, b, c, d))
    }

    fn with_lc2(lc2: f64) -> AcrobotParams {
        AcrobotParams {
            lc2,
            ..AcrobotParams::nominal()
        }
    }

    fn fd_jacobian(m: &Acrobot<f64>, x: &V4, u: &V1) -> SMatrix<f64, 4, 4> {
        testing::fd_jacobian(m, x, u)
    }

    /// Total energy `½ q̇ᵀ D q̇ + V`, computed from Cartesian kinematics of
    /// the two centres of mass (independent of the model's `D`).
    fn energy(p: &AcrobotParams, x: &V4) -> f64 {
        let links = testing::Links {
            m1: p.m1,
            m2: p.m2,
            l1: p.l1,
            lc1: p.lc1,
            lc2: p.lc2,
            i1: p.i1,
            i2: p.i2,
            g: p.g,
        };
        testing::two_link_energy(&links, x)
    }

    /// Lagrangian `T − V` from the Cartesian kinematics of the two centres
    /// of mass (no reuse of the model's `D`, `h`, `φ`).
    fn lagrangian(p: &AcrobotParams, q: [f64; 2], qd: [f64; 2]) -> f64 {
        let x = V4::new(q[0], q[1], qd[0], qd[1]);
        let (c1, c12) = (q[0].cos(), (q[0] + q[1]).cos());
        let pot = -(p.m1 * p.lc1 + p.m2 * p.l1) * p.g * c1 - p.m2 * p.lc2 * p.g * c12;
        // energy() = T + V.
        energy(p, &x) - 2.0 * pot
    }

    fn rk4(m: &Acrobot<f64>, x: &V4, u: f64, dt: f64) -> V4 {
        let u = V1::new(u);
        let k1 = m.dynamics(x, &u).unwrap();
        let k2 = m.dynamics(&(x + k1 * (dt / 2.0)), &u).unwrap();
        let k3 = m.dynamics(&(x + k2 * (dt / 2.0)), &u).unwrap();
        let k4 = m.dynamics(&(x + k3 * dt), &u).unwrap();
        x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0)
    }

    proptest! {
        /// `∂f/∂θ` against central differences of the dynamics through
        /// `with_parameters`.
        #[test]
        fn parameter_sensitivity_matches_finite_differences(
            p in params_strategy(), x in state_strategy(), u in -5.0f64..5.0,
        ) {
            let m = Acrobot::<f64>::new(p).unwrap();
            let u = V1::new(u);
            let (f, j, jp) = m.parameter_sensitivity(&x, &u).unwrap().unwrap();
            prop_assert_eq!(f, m.dynamics(&x, &u).unwrap());
            prop_assert_eq!(j, m.jacobian(&x, &u).unwrap());
            let theta = m.parameters();
            for c in 0..5 {
                let h = 1e-6 * theta[c].abs().max(1e-3);
                let at = |d: f64| {
                    let mut t = theta;
                    t[c] += d;
                    m.with_parameters(&t).map(|m| m.dynamics(&x, &u).unwrap())
                };
                // Near the singular-mass bound a step can leave the family.
                let (Ok(fp), Ok(fm)) = (at(h), at(-h)) else { continue };
                let fd = (fp - fm) / (2.0 * h);
                let scale = 1.0 + fd.amax();
                prop_assert!((fd - jp.column(c)).amax() <= 1e-6 * scale,
                    "θ[{}]: {} vs {}", c, fd, jp.column(c));
            }
        }

        #[test]
        fn jacobian_matches_finite_differences(
            p in params_strategy(), x in state_strategy(), u in -5.0f64..5.0,
        ) {
            let m = Acrobot::<f64>::new(p).unwrap();
            let u = V1::new(u);
            let j = m.jacobian(&x, &u).unwrap();
            let jfd = fd_jacobian(&m, &x, &u);
            let scale = 1.0 + j.amax();
            for (a, b) in j.iter().zip(jfd.iter()) {
                prop_assert!((a - b).abs() <= 1e-6 * scale, "{j} vs {jfd}");
            }
        }

        #[test]
        fn dynamics_is_drift_plus_g_u(
            p in params_strategy(), x in state_strategy(), u in -5.0f64..5.0,
        ) {
            let m = Acrobot::<f64>::new(p).unwrap();
            let u = V1::new(u);
            let f = m.dynamics(&x, &u).unwrap();
            let split = m.drift(&x).unwrap() + m.input_matrix(&x).unwrap() * u;
            prop_assert!((f - split).amax() <= 1e-12 * (1.0 + f.amax()));
        }

        #[test]
        fn dynamics_and_jacobian_agrees(
            p in params_strategy(), x in state_strategy(), u in -5.0f64..5.0,
        ) {
            let m = Acrobot::<f64>::new(p).unwrap();
            let u = V1::new(u);
            let (f, j) = m.dynamics_and_jacobian(&x, &u).unwrap();
            prop_assert_eq!(f, m.dynamics(&x, &u).unwrap());
            prop_assert_eq!(j, m.jacobian(&x, &u).unwrap());
        }

        #[test]
        fn euler_lagrange_residual_vanishes(
            p in params_strategy(), x in state_strategy(), u in -5.0f64..5.0,
        ) {
            let m = Acrobot::<f64>::new(p).unwrap();
            let xd = m.dynamics(&x, &V1::new(u)).unwrap();
            let (q, qd, qdd) = ([x[0], x[1]], [x[2], x[3]], [xd[2], xd[3]]);
            // ∂L/∂q̇ (L is quadratic in q̇: central differences are exact
            // up to rounding).
            let dl_dqd = |q: [f64; 2], qd: [f64; 2], i: usize| {
                let h = 1.0;
                let (mut a, mut b) = (qd, qd);
                a[i] += h;
                b[i] -= h;
                (lagrangian(&p, q, a) - lagrangian(&p, q, b)) / (2.0 * h)
            };
            let tau = [0.0, u];
            let mut scale = 1.0;
            let mut res = [0.0; 2];
            for i in 0..2 {
                let e = 1e-4;
                let qp = [q[0] + e * qd[0], q[1] + e * qd[1]];
                let qm = [q[0] - e * qd[0], q[1] - e * qd[1]];
                let vp = [qd[0] + e * qdd[0], qd[1] + e * qdd[1]];
                let vm = [qd[0] - e * qdd[0], qd[1] - e * qdd[1]];
                let ddt = (dl_dqd(qp, vp, i) - dl_dqd(qm, vm, i)) / (2.0 * e);
                let h = 1e-5;
                let (mut a, mut b) = (q, q);
                a[i] += h;
                b[i] -= h;
                let dl_dq = (lagrangian(&p, a, qd) - lagrangian(&p, b, qd)) / (2.0 * h);
                res[i] = ddt - dl_dq - tau[i];
                scale = f64::max(scale, ddt.abs().max(dl_dq.abs()));
            }
            prop_assert!(res[0].abs() <= 1e-5 * scale && res[1].abs() <= 1e-5 * scale,
                "residual {res:?}, scale {scale}");
        }

        #[test]
        fn parameters_round_trip(p in params_strategy(), v in 0.05f64..2.0) {
            for name in AcrobotParams::NAMES {
                let q = p.with(name, v).unwrap();
                prop_assert_eq!(q.get(name), Some(v));
            }
        }
    }

    #[test]
    fn energy_conserved_without_input() {
        for lc2 in [0.0, 0.3, 0.5, 0.9] {
            let p = with_lc2(lc2);
            let m = Acrobot::<f64>::new(p).unwrap();
            let mut x = V4::new(2.0, -1.0, 0.5, 1.5);
            let e0 = energy(&p, &x);
            let dt = 1e-3;
            let mut worst: f64 = 0.0;
            for _ in 0..3000 {
                x = rk4(&m, &x, 0.0, dt);
                worst = worst.max((energy(&p, &x) - e0).abs());
            }
            assert!(worst < 1e-8 * (1.0 + e0.abs()), "lc2 {lc2}: drift {worst}");
        }
    }

    #[test]
    fn energy_rate_is_input_power() {
        // With u piecewise constant, ∫ u θ̇2 dt = Σ u Δθ2 exactly, so
        // E(t) − E(0) = Σ u (θ2 at switch out − θ2 at switch in).
        let p = AcrobotParams {
            lc2: 0.6,
            m2: 1.3,
            i2: 0.2,
            ..AcrobotParams::nominal()
        };
        let m = Acrobot::<f64>::new(p).unwrap();
        let mut x = x0::<f64>();
        let e0 = energy(&p, &x);
        let mut work = 0.0;
        let dt = 1e-3;
        for (u, steps) in [(3.0, 800), (-3.0, 1200), (2.0, 1000)] {
            let th2_in = x[1];
            for _ in 0..steps {
                x = rk4(&m, &x, u, dt);
            }
            work += u * (x[1] - th2_in);
            let de = energy(&p, &x) - e0;
            assert!(
                (de - work).abs() < 1e-8 * (1.0 + e0.abs()),
                "{de} vs {work}"
            );
        }
        assert!(work.abs() > 0.1, "the test must actually inject energy");
    }

    #[test]
    fn lc2_zero_reduces_to_decoupled_form() {
        let m = Acrobot::<f64>::new(AcrobotParams::nominal()).unwrap();
        let x = V4::new(0.7, -0.4, 1.1, 0.3);
        let f = m.dynamics(&x, &V1::new(2.0)).unwrap();
        // a = 1·¼ + 1/6 + 1 = 17/12, b = ½, k = 0: D = [a + b, b; b, b].
        let (a, b) = (17.0 / 12.0, 0.5);
        let r1 = -1.5 * 9.81 * 0.7f64.sin();
        let r2 = 2.0;
        let det = (a + b) * b - b * b;
        let qdd1 = (b * r1 - b * r2) / det;
        let qdd2 = ((a + b) * r2 - b * r1) / det;
        assert!((f[2] - qdd1).abs() < 1e-12 && (f[3] - qdd2).abs() < 1e-12);
        assert_eq!((f[0], f[1]), (1.1, 0.3));
    }

    #[test]
    fn f32_agrees_with_f64() {
        let p = with_lc2(0.4);
        let m64 = Acrobot::<f64>::new(p).unwrap();
        let m32 = Acrobot::<f32>::new(p).unwrap();
        let x = V4::new(0.3, 1.2, -0.8, 2.0);
        let (f, j) = m64.dynamics_and_jacobian(&x, &V1::new(1.5)).unwrap();
        let (f32_, j32) = m32
            .dynamics_and_jacobian(&x.map(|v| v as f32), &SVector::<f32, 1>::new(1.5))
            .unwrap();
        assert!((f - f32_.map(f64::from)).amax() < 1e-4 * (1.0 + f.amax()));
        assert!((j - j32.map(f64::from)).amax() < 1e-4 * (1.0 + j.amax()));
    }

    #[test]
    fn singular_mass_matrix_refused() {
        let p = AcrobotParams {
            i2: 0.0,
            lc2: 0.0,
            ..AcrobotParams::nominal()
        };
        assert_eq!(Acrobot::<f64>::new(p), Err(Error::SingularMassMatrix));
        // One point mass on two joints: det D = k² sin² θ2, zero at θ2 = 0.
        let p = AcrobotParams {
            lc1: 0.0,
            i1: 0.0,
            i2: 0.0,
            lc2: 0.5,
            ..AcrobotParams::nominal()
        };
        assert_eq!(Acrobot::<f64>::new(p), Err(Error::SingularMassMatrix));
        assert_eq!(
            AcrobotParams::nominal().with("i2", 0.0),
            Err(Error::SingularMassMatrix)
        );
    }

    #[test]
    fn bad_parameters_refused() {
        let nominal = AcrobotParams::nominal();
        let cases: [(&str, f64); 12] = [
            ("m2", 0.0),
            ("m1", -1.0),
            ("l1", 0.0),
            ("l2", 0.0),
            ("lc1", -0.1),
            ("lc2", -0.1),
            ("i1", -0.1),
            ("i2", -0.1),
            ("u_max", 0.0),
            ("g", f64::NAN),
            ("m1", f64::NAN),
            ("u_max", f64::INFINITY),
        ];
        for (name, v) in cases {
            match nominal.with(name, v) {
                Err(Error::InvalidParameter { name: got, .. }) => assert_eq!(got, name),
                other => panic!("{name} = {v}: {other:?}"),
            }
        }
        for name in AcrobotParams::NAMES {
            assert!(matches!(
                nominal.with(name, f64::NAN),
                Err(Error::InvalidParameter { .. })
            ));
        }
        assert_eq!(nominal.with("mass", 1.0), Err(Error::UnknownParameter));
        assert_eq!(nominal.get("mass"), None);
        // Overflowing products must not slip through as "positive definite".
        let huge = AcrobotParams {
            m2: 1e300,
            lc2: 1e10,
            ..nominal
        };
        assert!(Acrobot::<f64>::new(huge).is_err());
    }

    #[test]
    fn swing_up_guess_is_the_papers_at_its_torque_and_alternates() {
        let paper = Schedule::<32>::from_signed(&paper_initial_guess()).unwrap();
        assert_eq!(
            swing_up_guess::<32>(3.0, swing_up_swings(3.0)).unwrap(),
            paper
        );
        assert_eq!(swing_up_swings(4.0), 11);
        assert_eq!(swing_up_swings(1.5), 17);
        let weak = swing_up_guess::<32>(1.5, swing_up_swings(1.5)).unwrap();
        assert_eq!(weak.len(), 19);
        assert!(weak.arcs().windows(2).all(|w| w[0].level != w[1].level));
        assert!(swing_up_guess::<8>(3.0, 11).is_err());
        assert!(swing_up_guess::<32>(0.0, 11).is_err());
    }

    #[test]
    fn paper_constants() {
        assert_eq!(AcrobotParams::default(), AcrobotParams::nominal());
        let plant = AcrobotParams::paper_plant();
        assert_eq!((plant.m1, plant.m2), (1.4, 1.4));
        assert_eq!(
            plant.with("m1", 1.0).unwrap().with("m2", 1.0).unwrap(),
            AcrobotParams::nominal()
        );
        let guess = paper_initial_guess();
        let total: f64 = guess.iter().map(|v| v.abs()).sum();
        assert!((total - 7.8).abs() < 1e-12);
        assert!((guess[0] + 0.325).abs() < 1e-15 && (guess[1] - 0.65).abs() < 1e-15);
        let tf: f64 = PAPER_TRUE_OPTIMUM.iter().map(|v| v.abs()).sum();
        assert!((tf - 7.5512).abs() < 1e-3);
        let tl: f64 = PAPER_LEARNED.iter().map(|v| v.abs()).sum();
        assert!((tl - 7.5930).abs() < 1e-3);
        assert_eq!(xf::<f64>(), V4::new(core::f64::consts::PI, 0.0, 0.0, 0.0));
        assert_eq!(x0::<f32>(), SVector::<f32, 4>::zeros());
        let m = Acrobot::<f64>::new(plant).unwrap();
        assert_eq!(m.params(), plant);
        assert_eq!(m.input_bounds(), (V1::new(-3.0), V1::new(3.0)));
    }
}
