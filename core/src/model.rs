//! The plant: input-affine dynamics `ẋ = f(x) + G(x) u` (eq. 1) with `N`
//! states and `R` inputs bounded by `u_min ≤ u ≤ u_max` (eq. 4).
//!
//! Besides `f` and `G`, a model gives the Jacobian of the right side with
//! respect to `x` at a fixed input, `∂f/∂x + Σ_j u_j ∂g_j/∂x`: the matrix of
//! the first variation (10) and of the costate equation (5).

use nalgebra::{SMatrix, SVector};

use crate::{Error, Real};

/// An input-affine plant. Methods are fallible so that user models (C
/// callbacks) can report failure; built-in models validate their parameters
/// at construction and never fail on finite states.
pub trait ControlAffine<T: Real, const N: usize, const R: usize> {
    /// The drift `f(x)`.
    fn drift(&self, x: &SVector<T, N>) -> Result<SVector<T, N>, Error>;

    /// The input matrix `G(x) = [g_1(x) … g_R(x)]`.
    fn input_matrix(&self, x: &SVector<T, N>) -> Result<SMatrix<T, N, R>, Error>;

    /// `∂(f(x) + G(x) u)/∂x` at the given input.
    fn jacobian(&self, x: &SVector<T, N>, u: &SVector<T, R>) -> Result<SMatrix<T, N, N>, Error>;

    /// Lower and upper input bounds `(u_min, u_max)`.
    fn input_bounds(&self) -> (SVector<T, R>, SVector<T, R>);

    /// The right side `f(x) + G(x) u`. Override when it is cheaper than
    /// forming `f` and `G` apart.
    fn dynamics(&self, x: &SVector<T, N>, u: &SVector<T, R>) -> Result<SVector<T, N>, Error> {
        Ok(self.drift(x)? + self.input_matrix(x)? * u)
    }

    /// The right side and its state Jacobian together. Override when the two
    /// share work (the acrobot's mass-matrix solve).
    fn dynamics_and_jacobian(
        &self,
        x: &SVector<T, N>,
        u: &SVector<T, R>,
    ) -> Result<(SVector<T, N>, SMatrix<T, N, N>), Error> {
        Ok((self.dynamics(x, u)?, self.jacobian(x, u)?))
    }
}

/// Checks `u_min < u_max` for every input, and that the bounds are finite.
pub fn validate_bounds<T: Real, const R: usize>(
    (lower, upper): &(SVector<T, R>, SVector<T, R>),
) -> Result<(), Error> {
    for j in 0..R {
        if !lower[j].is_finite() || !upper[j].is_finite() {
            return Err(Error::NonFinite {
                what: "input bounds",
            });
        }
        if lower[j] >= upper[j] {
            return Err(Error::BadBounds { input: j });
        }
    }
    Ok(())
}

/// Implemented by models with named, settable parameters (the command
/// line's `--param NAME=VALUE`). Setting validates the whole parameter set.
pub trait Parameters: Sized {
    /// The names this model accepts.
    const NAMES: &'static [&'static str];
    /// The value of a named parameter.
    fn get(&self, name: &str) -> Option<f64>;
    /// A copy with one parameter changed, validated.
    fn with(&self, name: &str, value: f64) -> Result<Self, Error> {
        self.with_all(&[(name, value)])
    }
    /// A copy with every given parameter changed, validated once at the
    /// end (so the order of the changes does not matter).
    fn with_all(&self, changes: &[(&str, f64)]) -> Result<Self, Error>;
}
