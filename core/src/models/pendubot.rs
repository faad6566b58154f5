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

// The acrobot's task: straight down at rest to straight up at rest.
pub use super::acrobot::{x0, xf};
use super::acrobot::{AcrobotParams, Torques, TwoLink};
use crate::family::{Family, Parameter};
use crate::learn::Identifiable;
use crate::model::ControlAffine;
use crate::schedule::Schedule;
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
/// `I1 = I2 = 1/12 kg m²`, `g = 9.81 m/s²`, and `u_max = 8 N m`.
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
        u_max: 8.0,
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

/// The default guess's signed intervals, near the nominal optimum
/// (`tf ≈ 3.029 s`, five intervals).
pub const DEFAULT_GUESS: [f64; 5] = [0.48, -0.4, 1.45, -0.6, 0.1];

fn params_from(values: &[f64]) -> Result<AcrobotParams, Error> {
    let [m1, m2, l1, l2, lc1, lc2, i1, i2, g, u_max] =
        <[f64; 10]>::try_from(values).map_err(|_| Error::InvalidSettings {
            reason: "pendubot: ten parameter values",
        })?;
    Ok(AcrobotParams {
        m1,
        m2,
        l1,
        l2,
        lc1,
        lc2,
        i1,
        i2,
        g,
        u_max,
    })
}

/// The pendubot in the registry: the acrobot's parameter table, with the
/// nominal of [`nominal`] (uniform rods, `u_max = 8 N m`: the swing-up
/// takes `tf ≈ 3.029 s` with five intervals), and the swing-up task. The
/// default plant's second link has a 20 % larger inertia (`i2 = 0.1`):
/// the paper's 40 % heavier masses change the optimum's structure, and
/// the search does not reach it from the nominal's guess.
impl Family<4, 1, 5> for Pendubot<f64> {
    const NAME: &'static str = "pendubot";
    const SUMMARY: &'static str =
        "double pendulum with the torque at the shoulder (joint 1), swing-up to the upright";
    const STATES: &'static [&'static str] = &["θ1 (rad)", "θ2 (rad)", "θ̇1 (rad/s)", "θ̇2 (rad/s)"];
    const PARAMETERS: &'static [Parameter] = super::acrobot::two_link_parameters!(
        NOMINAL,
        Parameter::positive("g", "m/s²", "gravitational acceleration", NOMINAL.g);
        Parameter::bound(
            "u_max",
            "N m",
            "shoulder torque bound |u| ≤ u_max",
            NOMINAL.u_max,
        ),
    );
    const PLANT_MISMATCH: &'static [(&'static str, f64)] = &[("i2", 0.1)];

    fn build(values: &[f64]) -> Result<Self, Error> {
        Self::new(params_from(values)?)
    }

    fn task(_values: &[f64]) -> (SVector<f64, 4>, SVector<f64, 4>) {
        (x0(), xf())
    }

    /// [`DEFAULT_GUESS`] (it does not depend on the values).
    fn guess<const K: usize>(_values: &[f64]) -> Result<Schedule<K>, Error> {
        Schedule::from_signed(&DEFAULT_GUESS)
    }
}

const NOMINAL: AcrobotParams = nominal();

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::testing::{
        check_jacobian, check_parameter_sensitivity, rk4, two_link_energy, verified_default, Links,
    };
    use proptest::prelude::*;

    type Subject<T> = Pendubot<T>;
    type V4 = SVector<f64, 4>;
    type VU = SVector<f64, 1>;
    const INPUTS: usize = 1;
    const OPTIMAL_TF: f64 = 3.029037850;
    const OPTIMAL_INTERVALS: usize = 5;

    fn params_strategy() -> impl Strategy<Value = AcrobotParams> {
        (
            (0.2f64..3.0, 0.2f64..3.0, 0.2f64..2.0, 0.2f64..2.0),
            (0.0f64..1.0, 0.0f64..1.5, 0.01f64..1.0, 0.01f64..1.0),
            (0.0f64..20.0, 0.5f64..10.0),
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

    fn input_strategy() -> impl Strategy<Value = VU> {
        (-10.0f64..10.0).prop_map(VU::new)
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

    /// `dE/dt = τ · q̇ = u θ̇1`: with `u` piecewise constant,
    /// `E(t) − E(0) = Σ u Δθ1`.
    #[test]
    fn energy_rate_is_input_power() {
        let p = AcrobotParams {
            lc2: 0.6,
            m2: 1.3,
            i2: 0.2,
            ..nominal()
        };
        let m = Pendubot::<f64>::new(p).unwrap();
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
        let mut x = x0::<f64>();
        let e0 = e(&x);
        let mut work = 0.0;
        for (u, steps) in [(8.0, 600), (-8.0, 900), (5.0, 1000)] {
            let th1_in = x[0];
            for _ in 0..steps {
                x = rk4(&m, &x, &VU::new(u), 1e-3);
            }
            work += u * (x[0] - th1_in);
            assert!(
                (e(&x) - e0 - work).abs() < 1e-8 * (1.0 + e0.abs()),
                "{} vs {work}",
                e(&x) - e0
            );
        }
        assert!(work.abs() > 0.1, "the test must actually inject energy");
    }

    #[test]
    fn torque_acts_at_the_shoulder() {
        let m = Pendubot::<f64>::new(nominal()).unwrap();
        let g = m.input_matrix(&V4::new(0.3, 0.7, 0.0, 0.0)).unwrap();
        // D g = e1.
        let (d11, d12, d22) = (
            1.0 / 3.0 + 1.0 + 1.0 / 3.0 + 0.7f64.cos(),
            1.0 / 3.0 + 0.5 * 0.7f64.cos(),
            1.0 / 3.0,
        );
        assert!((d11 * g[2] + d12 * g[3] - 1.0).abs() < 1e-12);
        assert!((d12 * g[2] + d22 * g[3]).abs() < 1e-12);
        assert_eq!(m.params(), nominal());
        assert_eq!(m.input_bounds(), (VU::new(-8.0), VU::new(8.0)));
    }
}
