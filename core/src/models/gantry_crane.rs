//! The gantry crane: a trolley carrying a suspended load over a distance
//! `d`, rest to rest, with no residual sway.
//!
//! The plant is the cart-pole's ([`super::cart_pole`]; the trolley is the
//! cart, the load the pole, hanging at `θ = 0`), with the same frictionless
//! equations and the same parameters, which it reuses rather than copies:
//!
//! ```text
//! (mc + mp) ẍ + mp l cos θ θ̈ − mp l sin θ θ̇² = u
//! mp l cos θ ẍ + (mp l² + j) θ̈ + mp g l sin θ = 0
//! ```
//!
//! State `[x, θ, ẋ, θ̇]`, force `|u| ≤ u_max`. The task is the transfer
//! `[0, 0, 0, 0] → [d, 0, 0, 0]`: the trolley stopped at `d` and the load
//! hanging still under it. The exact learner identifies the cart-pole's
//! combinations `[mc + mp, mp l, mp l² + j, mp g l]`.
//!
//! Defaults ([`nominal`], the registry's table): a 1 kg trolley and a 2 kg
//! compact load 2 m below it (`l = 2 m`, `j = 0.01 kg m²`), `g = 9.81
//! m/s²`, `u_max = 5 N`, `d = 4 m`. The load outweighs the trolley, so a
//! rigid-body bang-bang (`+`, `−`) would leave it swinging; the verified
//! optimum from the default guess ([`GUESS`]) is `tf = 3.111163 s`, bang-bang
//! with 4 intervals (3 switches), `[1.4560, −0.0996, 0.0996, −1.4560]`.

use nalgebra::{SMatrix, SVector};

use super::cart_pole::{CartPole, CartPoleParams};
use crate::family::{Family, Parameter};
use crate::learn::Identifiable;
use crate::model::ControlAffine;
use crate::schedule::Schedule;
use crate::{Error, Real};

/// The gantry crane: the cart-pole's dynamics and a transfer distance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GantryCrane<T: Real> {
    plant: CartPole<T>,
    distance: f64,
}

/// The largest transfer distance (m), as the registry's task bound.
pub const MAX_DISTANCE: f64 = 1e6;

impl<T: Real> GantryCrane<T> {
    /// Validates the parameters (as [`CartPole::new`] does) and the
    /// distance (finite, at most [`MAX_DISTANCE`] in magnitude).
    pub fn new(params: CartPoleParams, distance: f64) -> Result<Self, Error> {
        if !(distance.is_finite() && distance.abs() <= MAX_DISTANCE) {
            return Err(Error::InvalidParameter {
                name: "d",
                reason: "must be finite and at most 1e6 in magnitude",
            });
        }
        Ok(Self {
            plant: CartPole::new(params)?,
            distance,
        })
    }

    /// The underlying cart-pole.
    pub fn cart_pole(&self) -> &CartPole<T> {
        &self.plant
    }

    /// The parameters the model was built from.
    pub fn params(&self) -> CartPoleParams {
        self.plant.params()
    }

    /// The transfer distance `d` (m).
    pub fn distance(&self) -> f64 {
        self.distance
    }

    /// The task: `([0, 0, 0, 0], [d, 0, 0, 0])`.
    pub fn boundary_states(&self) -> (SVector<T, 4>, SVector<T, 4>) {
        (
            SVector::<T, 4>::zeros(),
            SVector::<T, 4>::new(T::c(self.distance), T::zero(), T::zero(), T::zero()),
        )
    }
}

impl<T: Real> ControlAffine<T, 4, 1> for GantryCrane<T> {
    fn drift(&self, x: &SVector<T, 4>) -> Result<SVector<T, 4>, Error> {
        self.plant.drift(x)
    }

    fn input_matrix(&self, x: &SVector<T, 4>) -> Result<SMatrix<T, 4, 1>, Error> {
        self.plant.input_matrix(x)
    }

    fn jacobian(&self, x: &SVector<T, 4>, u: &SVector<T, 1>) -> Result<SMatrix<T, 4, 4>, Error> {
        self.plant.jacobian(x, u)
    }

    fn input_bounds(&self) -> (SVector<T, 1>, SVector<T, 1>) {
        self.plant.input_bounds()
    }

    #[inline]
    fn dynamics(&self, x: &SVector<T, 4>, u: &SVector<T, 1>) -> Result<SVector<T, 4>, Error> {
        self.plant.dynamics(x, u)
    }

    #[inline]
    fn dynamics_and_jacobian(
        &self,
        x: &SVector<T, 4>,
        u: &SVector<T, 1>,
    ) -> Result<(SVector<T, 4>, SMatrix<T, 4, 4>), Error> {
        self.plant.dynamics_and_jacobian(x, u)
    }
}

/// The cart-pole's combinations `[mc + mp, mp l, mp l² + j, mp g l]`; the
/// distance is the task's, not identified.
impl Identifiable<4, 1, 4> for GantryCrane<f64> {
    fn parameters(&self) -> [f64; 4] {
        self.plant.parameters()
    }

    fn with_parameters(&self, theta: &[f64; 4]) -> Result<Self, Error> {
        Ok(Self {
            plant: self.plant.with_parameters(theta)?,
            distance: self.distance,
        })
    }

    fn parameter_sensitivity(
        &self,
        x: &SVector<f64, 4>,
        u: &SVector<f64, 1>,
    ) -> Option<Result<(SVector<f64, 4>, SMatrix<f64, 4, 4>, SMatrix<f64, 4, 4>), Error>> {
        self.plant.parameter_sensitivity(x, u)
    }
}

/// The defaults: `mc = 1, mp = 2, l = 0.5, j = 0.01, g = 9.81, u_max = 5`.
pub const fn nominal() -> CartPoleParams {
    CartPoleParams {
        mc: 1.0,
        mp: 2.0,
        l: 2.0,
        j: 0.01,
        g: 9.81,
        u_max: 5.0,
    }
}

/// The default transfer distance (m).
pub const DISTANCE: f64 = 4.0;

/// The default guess's signed intervals for the defaults, scaled by
/// `√(d u_nominal / (DISTANCE u_max))` for other distances and forces.
pub const GUESS: [f64; 4] = [1.45, -0.1, 0.1, -1.45];

/// The cold-start guess for a transfer of `distance` at `u_max`: [`GUESS`]
/// scaled as a rigid body's minimum time `2 √(m d / u_max)` scales, signs
/// mirrored for a negative distance.
pub fn transfer_guess<const K: usize>(distance: f64, u_max: f64) -> Result<Schedule<K>, Error> {
    if !(u_max.is_finite() && u_max > 0.0) {
        return Err(Error::InvalidParameter {
            name: "u_max",
            reason: "must be positive and finite",
        });
    }
    if !(distance.is_finite() && distance != 0.0) {
        return Err(Error::InvalidParameter {
            name: "d",
            reason: "a transfer needs a non-zero finite distance",
        });
    }
    let scale = libm::sqrt(distance.abs() * nominal().u_max / (DISTANCE * u_max));
    let sign = distance.signum();
    Schedule::from_signed(&GUESS.map(|v| sign * scale * v))
}

/// The gantry crane transfer in the registry.
impl Family<4, 1, 4> for GantryCrane<f64> {
    const NAME: &'static str = "gantry-crane";
    const SUMMARY: &'static str =
        "trolley with a suspended load (cart-pole dynamics); rest-to-rest transfer without sway";
    const STATES: &'static [&'static str] = &["x (m)", "θ (rad)", "ẋ (m/s)", "θ̇ (rad/s)"];
    const PARAMETERS: &'static [Parameter] = &[
        Parameter::positive("mc", "kg", "trolley mass", nominal().mc),
        Parameter::positive("mp", "kg", "load mass", nominal().mp),
        Parameter::positive("l", "m", "pivot to the load's centre of mass", nominal().l),
        Parameter::positive(
            "j",
            "kg m²",
            "load's inertia about its centre of mass",
            nominal().j,
        )
        .within(0.0, 1e6),
        Parameter::positive("g", "m/s²", "gravitational acceleration", nominal().g)
            .within(0.0, 1e3),
        Parameter::bound("u_max", "N", "force bound |u| ≤ u_max", nominal().u_max),
        Parameter::task("d", "m", "transfer distance", DISTANCE),
    ];
    /// The payload 50 % heavier (`mp = 3 kg`; its inertia stays).
    const PLANT_MISMATCH: &'static [(&'static str, f64)] = &[("mp", 3.0)];

    fn build(values: &[f64]) -> Result<Self, Error> {
        let distance = *values.get(6).ok_or(Error::InvalidSettings {
            reason: "gantry-crane: seven parameter values (mc, mp, l, j, g, u_max, d)",
        })?;
        Self::new(CartPoleParams::from_values(values)?, distance)
    }

    fn task(values: &[f64]) -> (SVector<f64, 4>, SVector<f64, 4>) {
        let d = values.get(6).copied().unwrap_or(DISTANCE);
        (
            SVector::<f64, 4>::zeros(),
            SVector::<f64, 4>::new(d, 0.0, 0.0, 0.0),
        )
    }

    fn guess<const K: usize>(values: &[f64]) -> Result<Schedule<K>, Error> {
        let params = CartPoleParams::from_values(values)?;
        transfer_guess(values.get(6).copied().unwrap_or(DISTANCE), params.u_max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::cart_pole::tests::{energy, params_strategy, rk4, state_strategy};
    use crate::models::testing;
    use proptest::prelude::*;

    type V4 = SVector<f64, 4>;
    type V1 = SVector<f64, 1>;

    fn defaults() -> [f64; 7] {
        core::array::from_fn(|i| GantryCrane::<f64>::PARAMETERS[i].nominal)
    }

    proptest! {
        #[test]
        fn jacobian_matches_finite_differences(
            p in params_strategy(), x in state_strategy(), u in -20.0f64..20.0,
        ) {
            let m = GantryCrane::<f64>::new(p, 1.0).unwrap();
            let u = V1::new(u);
            prop_assert_eq!(testing::check_jacobian(&m, &x, &u), Ok(()));
            prop_assert_eq!(m.dynamics(&x, &u).unwrap(), m.cart_pole().dynamics(&x, &u).unwrap());
        }

        #[test]
        fn parameter_sensitivity_matches_finite_differences(
            p in params_strategy(), x in state_strategy(), u in -20.0f64..20.0,
            d in -10.0f64..10.0,
        ) {
            let m = GantryCrane::<f64>::new(p, d).unwrap();
            let u = V1::new(u);
            prop_assert_eq!(testing::check_parameter_sensitivity(&m, &x, &u), Ok(()));
            // The identified combinations leave the task alone.
            let moved = m.with_parameters(&m.parameters()).unwrap();
            prop_assert_eq!(moved.distance(), d);
        }
    }

    #[test]
    fn energy_rate_is_input_power_along_the_default_transfer() {
        // The default guess run open loop: E(t) − E(0) = Σ u Δx.
        let values = defaults();
        let m = GantryCrane::<f64>::build(&values).unwrap();
        let p = m.params();
        let guess = GantryCrane::<f64>::guess::<8>(&values).unwrap();
        let mut x = V4::zeros();
        let e0 = energy(&p, &x);
        let (mut work, mut most): (f64, f64) = (0.0, 0.0);
        let dt = 1e-3;
        for arc in guess.arcs() {
            let u = arc.level.sign() * p.u_max;
            let x_in = x[0];
            let steps = libm::round(arc.duration / dt) as usize;
            for _ in 0..steps {
                x = rk4(&m, &x, u, dt);
            }
            work += u * (x[0] - x_in);
            most = most.max(work.abs());
            let de = energy(&p, &x) - e0;
            assert!(
                (de - work).abs() < 1e-9 * (1.0 + e0.abs()),
                "{de} vs {work}"
            );
        }
        // Energy in, then (nearly) all of it out again: rest to rest.
        assert!(x[0] > 1.0 && most > 1.0, "{x}: {most}");
    }

    #[test]
    fn default_guess_reaches_the_verified_optimum() {
        use crate::pmp::{solve_verified, PmpSettings};
        use crate::solver::{Problem, Settings, Status};
        let values = defaults();
        let model = GantryCrane::<f64>::build(&values).unwrap();
        let (x0, xf) = GantryCrane::<f64>::task(&values);
        assert_eq!((x0, xf), model.boundary_states());
        assert_eq!(xf, V4::new(DISTANCE, 0.0, 0.0, 0.0));
        let guess = GantryCrane::<f64>::guess::<32>(&values).unwrap();
        let v = solve_verified::<_, 4, 1, 32>(
            &Problem {
                model: &model,
                x0,
                xf,
            },
            &guess,
            &Settings::default(),
            &PmpSettings::default(),
            &mut |_| {},
        )
        .unwrap();
        let intervals: std::vec::Vec<f64> = v.solution.schedule.signed(0).collect();
        println!(
            "gantry-crane optimum: tf {:.6} s, {intervals:?}",
            v.solution.tf
        );
        assert!(v.report.verified, "{:?}", v.report);
        assert_eq!(v.solution.status, Status::Converged);
        assert!(
            v.solution.terminal_error <= 1e-9,
            "{}",
            v.solution.terminal_error
        );
        assert!(intervals.len() >= 4, "{intervals:?}");
        assert!((v.solution.tf - 3.111163).abs() < 1e-5, "{}", v.solution.tf);
    }

    #[test]
    fn family_table_and_validation() {
        let values = defaults();
        let names: [&str; 7] = core::array::from_fn(|i| GantryCrane::<f64>::PARAMETERS[i].name);
        assert_eq!(names, ["mc", "mp", "l", "j", "g", "u_max", "d"]);
        for p in GantryCrane::<f64>::PARAMETERS {
            assert!(p.lower <= p.nominal && p.nominal <= p.upper, "{}", p.name);
        }
        let m = GantryCrane::<f64>::build(&values).unwrap();
        assert_eq!((m.params(), m.distance()), (nominal(), DISTANCE));
        assert!(GantryCrane::<f64>::build(&values[..6]).is_err());
        for (name, _) in GantryCrane::<f64>::PLANT_MISMATCH {
            assert!(names.contains(name));
        }
        assert!(matches!(
            GantryCrane::<f64>::new(nominal(), f64::NAN),
            Err(Error::InvalidParameter { name: "d", .. })
        ));
        assert!(matches!(
            GantryCrane::<f64>::new(
                CartPoleParams {
                    mp: 0.0,
                    ..nominal()
                },
                1.0
            ),
            Err(Error::InvalidParameter { name: "mp", .. })
        ));
        // The guess mirrors for a transfer the other way and scales.
        let back = transfer_guess::<8>(-DISTANCE, nominal().u_max).unwrap();
        let fwd = transfer_guess::<8>(DISTANCE, nominal().u_max).unwrap();
        assert!(back.signed(0).zip(fwd.signed(0)).all(|(a, b)| a == -b));
        assert!(transfer_guess::<8>(0.0, 5.0).is_err());
        assert!(transfer_guess::<8>(1.0, 0.0).is_err());
        let m32 = GantryCrane::<f32>::new(nominal(), DISTANCE).unwrap();
        assert_eq!(m32.boundary_states().1[0], DISTANCE as f32);
    }
}
