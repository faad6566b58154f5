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
use crate::learn::Identifiable;
use crate::model::ControlAffine;
use crate::registry::{Family, Parameter};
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
    pub fn task(&self) -> (SVector<T, 4>, SVector<T, 4>) {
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
    const STATES: [&'static str; 4] = ["x (m)", "θ (rad)", "ẋ (m/s)", "θ̇ (rad/s)"];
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
