//! Built-in plants implementing [`ControlAffine`](crate::ControlAffine):
//!
//! - [`acrobot`]: the paper's case study (DeJong & Spong), 4 states, 1 input;
//! - [`cart_pole`]: the cart-pole swing-up, 4 states, 1 input (the force);
//! - [`gantry_crane`]: the same dynamics, a rest-to-rest transfer without
//!   residual sway;
//! - [`pendubot`]: the same double pendulum driven at the shoulder, 4 states,
//!   1 input;
//! - [`two_link_arm`]: the same double pendulum driven at both joints,
//!   4 states, 2 inputs;
//! - [`double_integrator`] and [`harmonic_oscillator`]: 2 states, 1 input,
//!   with closed-form minimum-time solutions to test the solver against;
//! - [`planar_double_integrator`]: 4 states, 2 inputs, for the paper's
//!   several-inputs case.
//!
//! - [`compiled`]: a model compiled from a model file (its tape), in the
//!   input-affine or the mechanical form.
//!
//! The acrobot's task data (`x0`, `xf`, the paper's initial guess and
//! reported interval vectors) live in [`acrobot`].

pub mod acrobot;
pub mod cart_pole;
pub mod compiled;
pub mod double_integrator;
pub mod gantry_crane;
pub mod harmonic_oscillator;
pub mod pendubot;
pub mod planar_double_integrator;
pub mod two_link_arm;

#[cfg(test)]
pub(crate) mod testing;

pub use acrobot::{Acrobot, AcrobotParams};
pub use cart_pole::{CartPole, CartPoleParams};
pub use double_integrator::{double_integrator_min_time, DoubleIntegrator};
pub use gantry_crane::GantryCrane;
pub use harmonic_oscillator::{oscillator_min_time_from_axis, HarmonicOscillator};
pub use pendubot::Pendubot;
pub use planar_double_integrator::PlanarDoubleIntegrator;
pub use two_link_arm::{TwoLinkArm, TwoLinkArmParams};
