//! # mintime-core
//!
//! Minimum-time bang-bang control of input-affine plants
//! `ẋ = f(x) + Σ_j g_j(x) u_j` (paper eq. 1), after N. Sadegh and B. Driessen,
//! *Minimum Time Trajectory Optimization and Learning*.
//!
//! The crate is `no_std` and allocates nothing: every size is a const
//! generic, and running out of capacity is an [`Error::Capacity`] value.
//!
//! - [`model`]: the plant trait (`f`, `G`, the state Jacobian of `f + G u`,
//!   input bounds); [`models`]: the acrobot and closed-form test plants.
//! - [`integrate`]: Dormand–Prince 5(4) carrying the state-transition
//!   matrix of eq. (10) (or the derivative of the discrete step map, eq. 14),
//!   and a fixed-step RK4 for the microcontroller.
//! - [`schedule`]: signed switching intervals `Δt` and their evaluation.
//! - [`solver`]: the projected-gradient search of eq. (8) with the terminal
//!   Jacobian of eq. (9)–(10), interval deletion and addition, and a faster
//!   Newton (SQP) strategy.
//! - [`pmp`]: the Pontryagin check of eq. (11), (5), (6) and the restart
//!   schedule built from (6).
//! - [`limits`]: the capacities every front end shares; [`family`]: what a
//!   model implements to be registered (its parameter table, task, guess
//!   and default experiment); [`registry`]: the catalogue of models and
//!   its type erasure.
//! - [`learn`]: learning with the plant in the loop, eq. (12), and the
//!   identify-and-re-solve learner that reaches the plant's own optimum.
//!
//! The board side (the serial protocol, the real-time executor, the
//! simulated plants that stand in for hardware) is the crate
//! `mintime-board`.
#![cfg_attr(not(test), no_std)]
#![deny(missing_docs)]

pub mod error;
pub mod family;
pub mod integrate;
pub mod learn;
pub mod limits;
pub mod linalg;
pub mod model;
pub mod models;
pub mod pmp;
pub mod registry;
pub mod schedule;
pub mod solver;
pub mod tape;
pub mod trajectory;
pub mod trig;

pub use error::Error;
pub use model::ControlAffine;
pub use schedule::{Level, Schedule};

/// The scalar type of models and integrators: `f64` on the host, `f32`
/// where a single-precision FPU is all there is. Models take their
/// transcendental functions from here ([`Real::sincos`]), not from
/// nalgebra's `ComplexField`, so that a result never depends on the
/// features a build unifies.
pub trait Real: nalgebra::RealField + Copy {
    /// Converts an `f64` constant.
    fn c(value: f64) -> Self;
    /// Back to `f64`, for reporting.
    fn to_f64(self) -> f64;
    /// `(sin x, cos x)`: `libm` in `f64`; in `f32` [`trig::sincosf`], which
    /// never goes through `f64` (the Cortex-M4F's FPU is single precision).
    fn sincos(self) -> (Self, Self);
    /// The elementary function `op` of a [`tape::Op`] (`Sin` … `Sqrt`,
    /// `Pow`, `Atan2`; `b` is read by the binary ones): `libm` in `f64`,
    /// its single-precision functions in `f32`, sine and cosine through
    /// [`Real::sincos`]. Arithmetic operations give NaN here: the tape
    /// does them itself.
    fn elementary(op: tape::Op, a: Self, b: Self) -> Self;
    /// How [`tape::Tape::run`] finds a non-finite store: by a branch that
    /// is never taken (`f64`, the host's: summing `a − a` instead chains
    /// the stores through the accumulator, which x86 spills to the stack),
    /// or by summing `a − a` (`f32`, the board's: two instructions of the
    /// Cortex-M4F's FPU, where the branch first moves `a` to an integer
    /// register; 12 % more instructions in the busiest tick of a model
    /// file's plant).
    const FINITE_BY_BRANCH: bool;
}

impl Real for f64 {
    const FINITE_BY_BRANCH: bool = true;
    #[inline]
    fn c(value: f64) -> Self {
        value
    }
    #[inline]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline]
    fn sincos(self) -> (Self, Self) {
        // The `libm` crate itself, never the platform's: through nalgebra
        // it would be glibc's whenever some crate in the build enables
        // num-traits' `std` (a dev-dependency does), and the last digits of
        // every trajectory, and so the README's figures, would depend on
        // what else was built.
        libm::sincos(self)
    }
    fn elementary(op: tape::Op, a: Self, b: Self) -> Self {
        use tape::Op;
        match op {
            Op::Sin => libm::sincos(a).0,
            Op::Cos => libm::sincos(a).1,
            Op::Tan => libm::tan(a),
            Op::Asin => libm::asin(a),
            Op::Acos => libm::acos(a),
            Op::Atan => libm::atan(a),
            Op::Atan2 => libm::atan2(a, b),
            Op::Sinh => libm::sinh(a),
            Op::Cosh => libm::cosh(a),
            Op::Tanh => libm::tanh(a),
            Op::Exp => libm::exp(a),
            Op::Log => libm::log(a),
            Op::Sqrt => libm::sqrt(a),
            Op::Pow => libm::pow(a, b),
            _ => f64::NAN,
        }
    }
}

impl Real for f32 {
    const FINITE_BY_BRANCH: bool = false;
    #[inline]
    fn c(value: f64) -> Self {
        value as f32
    }
    #[inline]
    fn to_f64(self) -> f64 {
        self as f64
    }
    #[inline]
    fn sincos(self) -> (Self, Self) {
        trig::sincosf(self)
    }
    fn elementary(op: tape::Op, a: Self, b: Self) -> Self {
        use tape::Op;
        match op {
            Op::Sin => trig::sincosf(a).0,
            Op::Cos => trig::sincosf(a).1,
            Op::Tan => libm::tanf(a),
            Op::Asin => libm::asinf(a),
            Op::Acos => libm::acosf(a),
            Op::Atan => libm::atanf(a),
            Op::Atan2 => libm::atan2f(a, b),
            Op::Sinh => libm::sinhf(a),
            Op::Cosh => libm::coshf(a),
            Op::Tanh => libm::tanhf(a),
            Op::Exp => libm::expf(a),
            Op::Log => libm::logf(a),
            Op::Sqrt => libm::sqrtf(a),
            Op::Pow => libm::powf(a, b),
            _ => f32::NAN,
        }
    }
}
