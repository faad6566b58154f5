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
use crate::family::{Family, Parameter};
use crate::learn::Identifiable;
use crate::model::ControlAffine;
use crate::schedule::Schedule;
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

/// The default guess's signed intervals per input, near the nominal
/// optimum (`tf ≈ 1.802 s`; shoulder accelerate–brake, elbow three
/// intervals). The plain search (no Pontryagin restart) reaches the
/// optimum from it for the nominal arm and for the arm with 40 % heavier
/// links, and from the guess scaled by anything in `[0.9, 1.2]`.
pub const DEFAULT_GUESS: ([f64; 2], [f64; 3]) = ([0.9, -0.9], [-0.27, 0.83, -0.68]);

const NOMINAL: TwoLinkArmParams = TwoLinkArmParams::nominal();

fn params_from(values: &[f64]) -> Result<TwoLinkArmParams, Error> {
    let [m1, m2, l1, l2, lc1, lc2, i1, i2, g, u1_max, u2_max] = <[f64; 11]>::try_from(values)
        .map_err(|_| Error::InvalidSettings {
            reason: "two-link-arm: eleven parameter values",
        })?;
    Ok(TwoLinkArmParams {
        m1,
        m2,
        l1,
        l2,
        lc1,
        lc2,
        i1,
        i2,
        g,
        u1_max,
        u2_max,
    })
}

/// The two-link arm in the registry: the acrobot's table with a bound per
/// joint, the nominal of [`TwoLinkArmParams::nominal`] (horizontal,
/// `tf ≈ 1.802 s` with five intervals), the rest-to-rest task.
impl Family<4, 2, 5> for TwoLinkArm<f64> {
    const NAME: &'static str = "two-link-arm";
    const SUMMARY: &'static str =
        "double pendulum with a torque at each joint, rest-to-rest quarter turns";
    const STATES: &'static [&'static str] = &["θ1 (rad)", "θ2 (rad)", "θ̇1 (rad/s)", "θ̇2 (rad/s)"];
    const PARAMETERS: &'static [Parameter] = super::acrobot::two_link_parameters!(
        NOMINAL,
        Parameter::positive(
            "g",
            "m/s²",
            "gravitational acceleration (0: horizontal)",
            NOMINAL.g,
        )
        .within(0.0, 1e3);
        Parameter::bound(
            "u1_max",
            "N m",
            "shoulder torque bound |u1| ≤ u1_max",
            NOMINAL.u1_max,
        ),
        Parameter::bound(
            "u2_max",
            "N m",
            "elbow torque bound |u2| ≤ u2_max",
            NOMINAL.u2_max,
        ),
    );
    /// The forearm 40 % heavier (a payload at the elbow's link). With both
    /// links 40 % heavier the paper learner, on the model's Jacobian, keeps
    /// growing chattering arcs at the elbow's end and never lands (0.33
    /// off after 3000 trials); the exact learner copes with either.
    const PLANT_MISMATCH: &'static [(&'static str, f64)] = &[("m2", 1.4)];

    fn build(values: &[f64]) -> Result<Self, Error> {
        Self::new(params_from(values)?)
    }

    fn task(_values: &[f64]) -> (SVector<f64, 4>, SVector<f64, 4>) {
        (x0(), xf())
    }

    /// [`DEFAULT_GUESS`] (it does not depend on the values).
    fn guess<const K: usize>(_values: &[f64]) -> Result<Schedule<K>, Error> {
        Schedule::from_signed_inputs(&[&DEFAULT_GUESS.0, &DEFAULT_GUESS.1])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::testing::{
        check_jacobian, check_parameter_sensitivity, rk4, two_link_energy, verified_default, Links,
    };
    use proptest::prelude::*;

    type Subject<T> = TwoLinkArm<T>;
    type V4 = SVector<f64, 4>;
    type VU = SVector<f64, 2>;
    const INPUTS: usize = 2;
    const OPTIMAL_TF: f64 = 1.801876747;
    const OPTIMAL_INTERVALS: usize = 5;

    fn params_strategy() -> impl Strategy<Value = TwoLinkArmParams> {
        (
            (0.2f64..3.0, 0.2f64..3.0, 0.2f64..2.0, 0.2f64..2.0),
            (0.0f64..1.0, 0.0f64..1.5, 0.01f64..1.0, 0.01f64..1.0),
            (0.0f64..20.0, 0.5f64..5.0, 0.5f64..5.0),
        )
            .prop_map(
                |((m1, m2, l1, l2), (lc1f, lc2, i1, i2), (g, u1_max, u2_max))| TwoLinkArmParams {
                    m1,
                    m2,
                    l1,
                    l2,
                    lc1: lc1f * l1,
                    lc2,
                    i1,
                    i2,
                    g,
                    u1_max,
                    u2_max,
                },
            )
    }

    fn input_strategy() -> impl Strategy<Value = VU> {
        (-5.0f64..5.0, -5.0f64..5.0).prop_map(|(a, b)| VU::new(a, b))
    }

    fn state_strategy() -> impl Strategy<Value = V4> {
        (-7.0f64..7.0, -7.0f64..7.0, -5.0f64..5.0, -5.0f64..5.0)
            .prop_map(|(a, b, c, d)| V4::new(a, b, c, d))
    }

    proptest! {
        #[test]
        fn jacobian_matches_finite_differences(
            p in params_strategy(), x in state_strategy(), u in input_strategy(),
        ) {
            let m = Subject::<f64>::new(p).unwrap();
            prop_assert_eq!(check_jacobian(&m, &x, &u), Ok(()));
        }

        /// `∂f/∂θ` against central differences through `with_parameters`.
        #[test]
        fn parameter_sensitivity_matches_finite_differences(
            p in params_strategy(), x in state_strategy(), u in input_strategy(),
        ) {
            let m = Subject::<f64>::new(p).unwrap();
            prop_assert_eq!(check_parameter_sensitivity(&m, &x, &u), Ok(()));
        }
    }

    /// The default guess reaches a Pontryagin-verified optimum.
    #[test]
    fn default_guess_reaches_verified_optimum() {
        let (tf, intervals) = verified_default::<Subject<f64>, 4, INPUTS, 5>();
        assert!((tf - OPTIMAL_TF).abs() < 1e-6, "{tf}");
        assert_eq!(intervals, OPTIMAL_INTERVALS);
    }

    #[test]
    fn family_table_is_consistent() {
        let table = Subject::<f64>::PARAMETERS;
        let values: Vec<f64> = table.iter().map(|p| p.nominal).collect();
        for p in table {
            assert!(p.lower <= p.nominal && p.nominal <= p.upper, "{}", p.name);
        }
        for (name, v) in Subject::<f64>::PLANT_MISMATCH {
            let i = table.iter().position(|p| p.name == *name).unwrap();
            let mut plant = values.clone();
            plant[i] = *v;
            assert!(Subject::<f64>::build(&plant).is_ok());
        }
        assert!(Subject::<f64>::build(&values[1..]).is_err());
        let mut singular = values.clone();
        for name in ["lc2", "i2"] {
            singular[table.iter().position(|p| p.name == name).unwrap()] = 0.0;
        }
        assert_eq!(
            Subject::<f64>::build(&singular),
            Err(Error::SingularMassMatrix)
        );
    }

    /// `dE/dt = τ · q̇ = u1 θ̇1 + u2 θ̇2`, under gravity: with the inputs
    /// piecewise constant, `E(t) − E(0) = Σ (u1 Δθ1 + u2 Δθ2)`.
    #[test]
    fn energy_rate_is_input_power() {
        let p = TwoLinkArmParams {
            lc2: 0.6,
            m2: 1.3,
            i2: 0.2,
            g: 9.81,
            ..TwoLinkArmParams::nominal()
        };
        let m = TwoLinkArm::<f64>::new(p).unwrap();
        let links = Links {
            m1: p.m1,
            m2: p.m2,
            l1: p.l1,
            lc1: p.lc1,
            lc2: p.lc2,
            i1: p.i1,
            i2: p.i2,
            g: p.g,
        };
        let e = |x: &V4| two_link_energy(&links, x);
        let mut x = V4::new(0.3, -0.2, 0.0, 0.5);
        let e0 = e(&x);
        let mut work = 0.0;
        for (u, steps) in [([3.0, -1.0], 600), ([-2.0, 2.0], 900), ([1.0, 1.5], 1000)] {
            let (in1, in2) = (x[0], x[1]);
            for _ in 0..steps {
                x = rk4(&m, &x, &VU::new(u[0], u[1]), 1e-3);
            }
            work += u[0] * (x[0] - in1) + u[1] * (x[1] - in2);
            assert!(
                (e(&x) - e0 - work).abs() < 1e-8 * (1.0 + e0.abs()),
                "{} vs {work}",
                e(&x) - e0
            );
        }
        assert!(work.abs() > 0.1, "the test must actually inject energy");
    }

    #[test]
    fn input_matrix_inverts_the_mass_matrix() {
        let m = TwoLinkArm::<f64>::new(TwoLinkArmParams::default()).unwrap();
        let g = m.input_matrix(&V4::new(0.3, 0.7, 0.0, 0.0)).unwrap();
        let (d11, d12, d22) = (
            1.0 / 3.0 + 1.0 + 1.0 / 3.0 + 0.7f64.cos(),
            1.0 / 3.0 + 0.5 * 0.7f64.cos(),
            1.0 / 3.0,
        );
        let d = SMatrix::<f64, 2, 2>::new(d11, d12, d12, d22);
        let prod = d * g.fixed_rows::<2>(2);
        assert!(
            (prod - SMatrix::<f64, 2, 2>::identity()).amax() < 1e-12,
            "{prod}"
        );
        assert_eq!(m.params(), TwoLinkArmParams::nominal());
        assert_eq!(m.input_bounds(), (VU::new(-2.0, -1.0), VU::new(2.0, 1.0)));
        assert_eq!(
            TwoLinkArm::<f64>::new(TwoLinkArmParams {
                u2_max: 0.0,
                ..TwoLinkArmParams::nominal()
            }),
            Err(Error::InvalidParameter {
                name: "u2_max",
                reason: "must be positive"
            })
        );
    }
}
