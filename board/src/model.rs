//! The model a real-time board's plant runs, in `f32`: the acrobot (the
//! built-in every board carries) or the compiled model the host sent
//! (protocol 3, [`crate::protocol`]), as one [`RealtimeModel`].
//!
//! A board's real-time tasks and sample buffer are sized for `N` states
//! and `R` inputs, fixed when the firmware is built (its statics). A model
//! of `n ≤ N` states runs on them padded: the state is the model's `n`
//! components followed by zeros whose rates are zero, so the plant's RK4
//! steps (component by component) give the model's own `n` components
//! bit for bit, and the samples the board reports carry the first `n`
//! ([`RealtimeModel::states`]). The compiled model is evaluated at its
//! own dimensions: [`CompiledModel<f32, n, R>`] for each `n` in
//! `1..=MAX_STATES`, chosen when the model is built. Inputs are not
//! padded: a compiled model must have the board's `R` inputs, the acrobot
//! needs `R = 1`.

use heapless::Vec;
use nalgebra::{SMatrix, SVector};

use mintime_core::limits::{MAX_PARAMETERS, MAX_STATES};
use mintime_core::models::compiled::{Compiled, CompiledModel};
use mintime_core::models::Acrobot;
use mintime_core::{ControlAffine, Error};

use crate::plants::acrobot_params;
use crate::protocol::MAX_MODEL_INSTRUCTIONS;

/// A compiled model as a board stores it: at most
/// [`MAX_MODEL_INSTRUCTIONS`] instructions (the serialised form is core's).
pub type BoardCompiled = Compiled<MAX_MODEL_INSTRUCTIONS>;

/// A board's compiled model with values, at `n` states.
type Model<'a, const S: usize, const R: usize> =
    CompiledModel<'a, f32, S, R, MAX_MODEL_INSTRUCTIONS>;

/// The registry name of the one built-in a board carries.
pub const ACROBOT: &str = "acrobot";

/// A compiled model a board holds: checked ([`Compiled::checked`]), with
/// the CRC-32 of the bytes it arrived as (the name a
/// [`crate::protocol::PlantModel::Compiled`] set-up refers to it by).
#[derive(Clone, Debug, PartialEq)]
pub struct HeldModel {
    /// The model.
    pub compiled: BoardCompiled,
    /// The CRC-32 of its bytes.
    pub crc: u32,
}

impl HeldModel {
    /// Whether a board of `states` states and `inputs` inputs can run it
    /// (at most `states`, exactly `inputs`); `Err` says which is over.
    pub fn fits(&self, states: usize, inputs: usize) -> Result<(), Error> {
        let (n, r) = self.compiled.dimensions();
        if n > states {
            return Err(Error::Capacity {
                what: "compiled model states (the board's)",
                capacity: states,
            });
        }
        if r != inputs {
            return Err(Error::InvalidSettings {
                reason: "the compiled model has another number of inputs than the board",
            });
        }
        Ok(())
    }
}

/// A compiled model at its own number of states.
#[derive(Clone, Debug)]
enum AtStates<'a, const R: usize> {
    /// 1 state.
    S1(Model<'a, 1, R>),
    /// 2 states.
    S2(Model<'a, 2, R>),
    /// 3 states.
    S3(Model<'a, 3, R>),
    /// 4 states.
    S4(Model<'a, 4, R>),
    /// 5 states.
    S5(Model<'a, 5, R>),
    /// 6 states.
    S6(Model<'a, 6, R>),
    /// 7 states.
    S7(Model<'a, 7, R>),
    /// 8 states.
    S8(Model<'a, 8, R>),
}

const _: () = assert!(
    MAX_STATES == 8,
    "AtStates has one variant per number of states up to MAX_STATES"
);

/// The plant model of a board of `N` states and `R` inputs (see the
/// module docs); built only by [`RealtimeModel::acrobot`] and
/// [`RealtimeModel::compiled`], which check that it fits.
#[derive(Clone, Debug)]
pub struct RealtimeModel<'a, const N: usize, const R: usize> {
    inner: Inner<'a, R>,
}

#[derive(Clone, Debug)]
// No heap to box the large variant in: the model lives in place, and the
// compiled one carries its tape workspace (5 KiB in `f32`).
#[allow(clippy::large_enum_variant)]
enum Inner<'a, const R: usize> {
    /// The acrobot (4 states, 1 input).
    Acrobot(Acrobot<f32>),
    /// A compiled model.
    Compiled(AtStates<'a, R>),
}

/// Calls `$f::<_, n, r, N, R>(model, args…)` on the model at its own
/// dimensions `(n, r)`.
macro_rules! each_model {
    ($model:expr, $f:ident ( $($arg:expr),* )) => {
        match &$model.inner {
            Inner::Acrobot(m) => $f::<_, 4, 1, N, R>(m, $($arg),*),
            Inner::Compiled(AtStates::S1(m)) => $f::<_, 1, R, N, R>(m, $($arg),*),
            Inner::Compiled(AtStates::S2(m)) => $f::<_, 2, R, N, R>(m, $($arg),*),
            Inner::Compiled(AtStates::S3(m)) => $f::<_, 3, R, N, R>(m, $($arg),*),
            Inner::Compiled(AtStates::S4(m)) => $f::<_, 4, R, N, R>(m, $($arg),*),
            Inner::Compiled(AtStates::S5(m)) => $f::<_, 5, R, N, R>(m, $($arg),*),
            Inner::Compiled(AtStates::S6(m)) => $f::<_, 6, R, N, R>(m, $($arg),*),
            Inner::Compiled(AtStates::S7(m)) => $f::<_, 7, R, N, R>(m, $($arg),*),
            Inner::Compiled(AtStates::S8(m)) => $f::<_, 8, R, N, R>(m, $($arg),*),
        }
    };
}

impl<'a, const N: usize, const R: usize> RealtimeModel<'a, N, R> {
    /// The acrobot from its parameter list (`m1 m2 l1 l2 lc1 lc2 i1 i2 g
    /// u_max`), on a board of at least 4 states and exactly 1 input.
    pub fn acrobot(params: &[f64]) -> Result<Self, Error> {
        if N < 4 || R != 1 {
            return Err(Error::InvalidSettings {
                reason: "the acrobot needs a board of at least 4 states and 1 input",
            });
        }
        Ok(Self {
            inner: Inner::Acrobot(Acrobot::new(acrobot_params(params)?)?),
        })
    }

    /// `held`'s model with these parameter values (the table's, in
    /// order), in `f32`: every value finite in `f32`, the bounds
    /// `u_min < u_max` (the host has checked the values against the
    /// model's table).
    pub fn compiled(held: &'a HeldModel, params: &[f64]) -> Result<Self, Error> {
        held.fits(N, R)?;
        let compiled = &held.compiled;
        if params.len() != compiled.parameters() {
            return Err(Error::InvalidSettings {
                reason:
                    "the set-up has another number of values than the compiled model's parameters",
            });
        }
        let mut values: Vec<f32, MAX_PARAMETERS> = Vec::new();
        for &v in params {
            let v32 = v as f32;
            if !v32.is_finite() {
                return Err(Error::NonFinite {
                    what: "plant parameters in f32",
                });
            }
            values.push(v32).map_err(|_| Error::Capacity {
                what: "model parameters",
                capacity: MAX_PARAMETERS,
            })?;
        }
        let at = match compiled.dimensions().0 {
            1 => at_states::<1, R>(compiled, &values, AtStates::S1)?,
            2 => at_states::<2, R>(compiled, &values, AtStates::S2)?,
            3 => at_states::<3, R>(compiled, &values, AtStates::S3)?,
            4 => at_states::<4, R>(compiled, &values, AtStates::S4)?,
            5 => at_states::<5, R>(compiled, &values, AtStates::S5)?,
            6 => at_states::<6, R>(compiled, &values, AtStates::S6)?,
            7 => at_states::<7, R>(compiled, &values, AtStates::S7)?,
            8 => at_states::<8, R>(compiled, &values, AtStates::S8)?,
            _ => {
                return Err(Error::Capacity {
                    what: "compiled model states",
                    capacity: MAX_STATES,
                })
            }
        };
        Ok(Self {
            inner: Inner::Compiled(at),
        })
    }

    /// The model's own number of states (`≤ N`; the rest is padding).
    pub fn states(&self) -> usize {
        match &self.inner {
            Inner::Acrobot(_) => 4,
            Inner::Compiled(at) => match at {
                AtStates::S1(_) => 1,
                AtStates::S2(_) => 2,
                AtStates::S3(_) => 3,
                AtStates::S4(_) => 4,
                AtStates::S5(_) => 5,
                AtStates::S6(_) => 6,
                AtStates::S7(_) => 7,
                AtStates::S8(_) => 8,
            },
        }
    }
}

/// The compiled model at `S` states, as its [`AtStates`] variant `wrap`.
/// Not inlined: each arm's model and workspace (5 KiB in `f32`) take
/// stack only while it is built, not one slot per arm in the caller.
#[inline(never)]
fn at_states<'a, const S: usize, const R: usize>(
    compiled: &'a BoardCompiled,
    values: &[f32],
    wrap: fn(Model<'a, S, R>) -> AtStates<'a, R>,
) -> Result<AtStates<'a, R>, Error> {
    Ok(wrap(CompiledModel::new(compiled, values)?))
}

/// The first `K` components of `x`.
fn head<const K: usize, const N: usize>(x: &SVector<f32, N>) -> SVector<f32, K> {
    SVector::from_fn(|i, _| x[i])
}

/// `m` with zero rows and columns past its own `K × C` up to `N × D`.
fn pad<const K: usize, const C: usize, const N: usize, const D: usize>(
    m: &SMatrix<f32, K, C>,
) -> SMatrix<f32, N, D> {
    SMatrix::from_fn(|i, j| if i < K && j < C { m[(i, j)] } else { 0.0 })
}

/// `u` as the model's `Q` inputs (`Q = R`, or 1 for the acrobot).
fn inputs<const Q: usize, const R: usize>(u: &SVector<f32, R>) -> SVector<f32, Q> {
    SVector::from_fn(|j, _| u[j])
}

fn drift<M, const K: usize, const Q: usize, const N: usize, const R: usize>(
    m: &M,
    x: &SVector<f32, N>,
) -> Result<SVector<f32, N>, Error>
where
    M: ControlAffine<f32, K, Q>,
{
    Ok(pad(&m.drift(&head(x))?))
}

fn input_matrix<M, const K: usize, const Q: usize, const N: usize, const R: usize>(
    m: &M,
    x: &SVector<f32, N>,
) -> Result<SMatrix<f32, N, R>, Error>
where
    M: ControlAffine<f32, K, Q>,
{
    Ok(pad(&m.input_matrix(&head(x))?))
}

fn jacobian<M, const K: usize, const Q: usize, const N: usize, const R: usize>(
    m: &M,
    x: &SVector<f32, N>,
    u: &SVector<f32, R>,
) -> Result<SMatrix<f32, N, N>, Error>
where
    M: ControlAffine<f32, K, Q>,
{
    Ok(pad(&m.jacobian(&head(x), &inputs(u))?))
}

fn dynamics<M, const K: usize, const Q: usize, const N: usize, const R: usize>(
    m: &M,
    x: &SVector<f32, N>,
    u: &SVector<f32, R>,
) -> Result<SVector<f32, N>, Error>
where
    M: ControlAffine<f32, K, Q>,
{
    Ok(pad(&m.dynamics(&head(x), &inputs(u))?))
}

fn input_bounds<M, const K: usize, const Q: usize, const N: usize, const R: usize>(
    m: &M,
) -> (SVector<f32, R>, SVector<f32, R>)
where
    M: ControlAffine<f32, K, Q>,
{
    let (lower, upper) = m.input_bounds();
    (pad(&lower), pad(&upper))
}

impl<const N: usize, const R: usize> ControlAffine<f32, N, R> for RealtimeModel<'_, N, R> {
    fn drift(&self, x: &SVector<f32, N>) -> Result<SVector<f32, N>, Error> {
        each_model!(self, drift(x))
    }

    fn input_matrix(&self, x: &SVector<f32, N>) -> Result<SMatrix<f32, N, R>, Error> {
        each_model!(self, input_matrix(x))
    }

    fn jacobian(
        &self,
        x: &SVector<f32, N>,
        u: &SVector<f32, R>,
    ) -> Result<SMatrix<f32, N, N>, Error> {
        each_model!(self, jacobian(x, u))
    }

    fn input_bounds(&self) -> (SVector<f32, R>, SVector<f32, R>) {
        each_model!(self, input_bounds())
    }

    fn dynamics(&self, x: &SVector<f32, N>, u: &SVector<f32, R>) -> Result<SVector<f32, N>, Error> {
        each_model!(self, dynamics(x, u))
    }
}
