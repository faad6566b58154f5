//! Models: the built-in acrobot with settable parameters, and a user's own
//! plant `ẋ = f(x) + G(x) u` (paper eq. 1) given through C callbacks.
//!
//! A user plant declares its number of states `N` and inputs `R` at
//! creation; the core is const-generic, so the ABI dispatches on a fixed
//! menu, `1 ≤ N ≤ MINTIME_MAX_STATES`, `1 ≤ R ≤ MINTIME_MAX_INPUTS`.
//!
//! Matrices cross the boundary **row-major**: `G` as `g[i * R + j]`
//! (`= (g_j(x))_i`), the Jacobian as `jac[i * N + k] = ∂(f + G u)_i/∂x_k`.
//! A callback returns 0 on success; any other value fails the call that
//! was running with `MINTIME_STATUS_MODEL_CALLBACK`, the code in the
//! message (the core's `Error::Model { code }`) and from
//! [`crate::mintime_last_error_callback_code`]. Outputs are pre-filled with
//! NaN, so an entry the callback forgot to write is caught as
//! `MINTIME_STATUS_NON_FINITE`.

use std::ffi::{c_char, c_int, c_void};

use mintime_core::model::Parameters;
use mintime_core::models::acrobot::{Acrobot, AcrobotParams};
use mintime_core::{ControlAffine, Error};
use nalgebra::{SMatrix, SVector};

use crate::error::mintime_status;
use crate::ffi::{self, Failure, Opaque, Result};
use crate::{MINTIME_MAX_INPUTS, MINTIME_MAX_STATES};

/// The drift `f(x)`: writes `N` values to `xdot`. Returns 0 on success.
pub type mintime_drift_fn =
    Option<unsafe extern "C" fn(user: *mut c_void, x: *const f64, xdot: *mut f64) -> c_int>;

/// The input matrix `G(x)`: writes `N × R` values, row-major
/// (`g[i * R + j]`). Returns 0 on success.
pub type mintime_input_matrix_fn =
    Option<unsafe extern "C" fn(user: *mut c_void, x: *const f64, g: *mut f64) -> c_int>;

/// The state Jacobian `∂(f(x) + G(x) u)/∂x` at the input `u` (`R` values):
/// writes `N × N` values, row-major (`jac[i * N + k]`). Returns 0 on
/// success.
pub type mintime_jacobian_fn = Option<
    unsafe extern "C" fn(user: *mut c_void, x: *const f64, u: *const f64, jac: *mut f64) -> c_int,
>;

/// A user plant's callbacks. Every callback is required. `user` is passed
/// to each unchanged; the library never dereferences it.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct mintime_callbacks {
    /// The caller's data, passed to every callback.
    pub user: *mut c_void,
    /// `f(x)`.
    pub drift: mintime_drift_fn,
    /// `G(x)`.
    pub input_matrix: mintime_input_matrix_fn,
    /// `∂(f + G u)/∂x`.
    pub jacobian: mintime_jacobian_fn,
}

/// A plant model: the built-in acrobot or a user plant.
pub struct mintime_model {
    _private: [u8; 0],
}

/// The callbacks of a user plant, checked, with its dimensions and bounds.
#[derive(Clone, Copy, Debug)]
pub(crate) struct UserPlant {
    pub n: usize,
    pub r: usize,
    pub lower: [f64; MINTIME_MAX_INPUTS],
    pub upper: [f64; MINTIME_MAX_INPUTS],
    user: *mut c_void,
    drift: unsafe extern "C" fn(*mut c_void, *const f64, *mut f64) -> c_int,
    input_matrix: unsafe extern "C" fn(*mut c_void, *const f64, *mut f64) -> c_int,
    jacobian: unsafe extern "C" fn(*mut c_void, *const f64, *const f64, *mut f64) -> c_int,
}

/// The value behind a `mintime_model`.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Model {
    Acrobot(Acrobot<f64>),
    User(UserPlant),
}

impl Opaque for mintime_model {
    type Inner = Model;
}

impl Model {
    /// `(N, R)`.
    pub fn dims(&self) -> (usize, usize) {
        match self {
            Model::Acrobot(_) => (4, 1),
            Model::User(u) => (u.n, u.r),
        }
    }

    /// Input bounds, padded to `MINTIME_MAX_INPUTS`.
    pub fn bounds(&self) -> ([f64; MINTIME_MAX_INPUTS], [f64; MINTIME_MAX_INPUTS]) {
        match self {
            Model::Acrobot(a) => {
                let u = a.params().u_max;
                ([-u, -1.0], [u, 1.0])
            }
            Model::User(u) => (u.lower, u.upper),
        }
    }
}

/// A user plant at fixed dimensions: the core's [`ControlAffine`] through
/// the callbacks.
#[derive(Clone, Copy, Debug)]
pub(crate) struct CallbackModel<const N: usize, const R: usize>(pub UserPlant);

fn code(rc: c_int) -> std::result::Result<(), Error> {
    if rc == 0 {
        Ok(())
    } else {
        Err(Error::Model { code: rc })
    }
}

impl<const N: usize, const R: usize> ControlAffine<f64, N, R> for CallbackModel<N, R> {
    fn drift(&self, x: &SVector<f64, N>) -> std::result::Result<SVector<f64, N>, Error> {
        let mut out = [f64::NAN; MINTIME_MAX_STATES];
        // SAFETY: `x` holds N contiguous f64 (an SVector is column storage);
        // `out` holds MINTIME_MAX_STATES ≥ N. The callback's own contract
        // is the user's: it reads N and writes N values.
        code(unsafe { (self.0.drift)(self.0.user, x.as_ptr(), out.as_mut_ptr()) })?;
        let out = &out[..N];
        mintime_core::error::check_finite(out, "drift callback output")?;
        Ok(SVector::from_column_slice(out))
    }

    fn input_matrix(&self, x: &SVector<f64, N>) -> std::result::Result<SMatrix<f64, N, R>, Error> {
        let mut out = [f64::NAN; MINTIME_MAX_STATES * MINTIME_MAX_INPUTS];
        // SAFETY: as in `drift`; `out` holds N × R values at most.
        code(unsafe { (self.0.input_matrix)(self.0.user, x.as_ptr(), out.as_mut_ptr()) })?;
        mintime_core::error::check_finite(&out[..N * R], "input matrix callback output")?;
        Ok(SMatrix::from_fn(|i, j| out[i * R + j]))
    }

    fn jacobian(
        &self,
        x: &SVector<f64, N>,
        u: &SVector<f64, R>,
    ) -> std::result::Result<SMatrix<f64, N, N>, Error> {
        let mut out = [f64::NAN; MINTIME_MAX_STATES * MINTIME_MAX_STATES];
        // SAFETY: as in `drift`; `u` holds R contiguous f64, `out` N × N.
        code(unsafe { (self.0.jacobian)(self.0.user, x.as_ptr(), u.as_ptr(), out.as_mut_ptr()) })?;
        mintime_core::error::check_finite(&out[..N * N], "Jacobian callback output")?;
        Ok(SMatrix::from_fn(|i, k| out[i * N + k]))
    }

    fn input_bounds(&self) -> (SVector<f64, R>, SVector<f64, R>) {
        (
            SVector::from_fn(|j, _| self.0.lower[j]),
            SVector::from_fn(|j, _| self.0.upper[j]),
        )
    }
}

/// Something to do with a model at its fixed dimensions.
pub(crate) trait Visit {
    type Out;
    fn visit<M, const N: usize, const R: usize>(self, model: M) -> Self::Out
    where
        M: ControlAffine<f64, N, R> + Copy + 'static;
}

macro_rules! dispatch {
    ($plant:expr, $visitor:expr; $($n:literal),*) => {
        match ($plant.n, $plant.r) {
            $(
                ($n, 1) => Ok($visitor.visit::<_, $n, 1>(CallbackModel::<$n, 1>($plant))),
                ($n, 2) => Ok($visitor.visit::<_, $n, 2>(CallbackModel::<$n, 2>($plant))),
            )*
            (n, r) => Err(unsupported_dims(n, r)),
        }
    };
}

/// Runs `visitor` on the model at its dimensions.
pub(crate) fn visit<V: Visit>(model: &Model, visitor: V) -> Result<V::Out> {
    match *model {
        Model::Acrobot(a) => Ok(visitor.visit::<_, 4, 1>(a)),
        Model::User(plant) => dispatch!(plant, visitor; 1, 2, 3, 4, 5, 6, 7, 8),
    }
}

fn unsupported_dims(n: usize, r: usize) -> Failure {
    Failure::new(
        mintime_status::UnsupportedDimension,
        format!(
            "{n} states and {r} inputs: supported are 1..={MINTIME_MAX_STATES} states and 1..={MINTIME_MAX_INPUTS} inputs"
        ),
    )
}

/// Makes the built-in acrobot with the paper's nominal parameters
/// (`m1 = m2 = 1`, `l1 = l2 = 1`, `lc1 = 1/2`, `lc2 = 0`, `I1 = 1/6`,
/// `I2 = 1/2`, `g = 9.81`, `u_max = 3`): 4 states `[θ1, θ2, θ̇1, θ̇2]`, one
/// torque input, `|u| ≤ u_max`.
///
/// # Safety
///
/// `out` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn mintime_model_new_acrobot(out: *mut *mut mintime_model) -> mintime_status {
    ffi::boundary("mintime_model_new_acrobot", || {
        let out = ffi::out(out, "out")?;
        let model = Acrobot::new(AcrobotParams::nominal())?;
        out.write(ffi::into_handle(Model::Acrobot(model)));
        Ok(())
    })
}

/// Makes a user plant with `n_states` states and `n_inputs` inputs,
/// bounded by `u_min[j] < u_max[j]` (arrays of `n_inputs`), from
/// `callbacks` (copied; `callbacks->user` must outlive the model and
/// everything made from it).
///
/// # Safety
///
/// `u_min`, `u_max` are NULL or hold `n_inputs` doubles; `callbacks` is
/// NULL or valid; `out` is NULL or writable. The callbacks must behave as
/// documented on their types.
#[no_mangle]
pub unsafe extern "C" fn mintime_model_new_user(
    n_states: usize,
    n_inputs: usize,
    u_min: *const f64,
    u_max: *const f64,
    callbacks: *const mintime_callbacks,
    out: *mut *mut mintime_model,
) -> mintime_status {
    ffi::boundary("mintime_model_new_user", || {
        let out = ffi::out(out, "out")?;
        if !(1..=MINTIME_MAX_STATES).contains(&n_states)
            || !(1..=MINTIME_MAX_INPUTS).contains(&n_inputs)
        {
            return Err(unsupported_dims(n_states, n_inputs));
        }
        // SAFETY: `n_inputs` doubles each (contract).
        let lower = unsafe { ffi::finite_slice(u_min, n_inputs, "u_min") }?;
        // SAFETY: as above.
        let upper = unsafe { ffi::finite_slice(u_max, n_inputs, "u_max") }?;
        // SAFETY: `callbacks` is NULL or valid (contract).
        let callbacks = unsafe { ffi::slice(callbacks, 1, "callbacks") }?[0];
        let (Some(drift), Some(input_matrix), Some(jacobian)) =
            (callbacks.drift, callbacks.input_matrix, callbacks.jacobian)
        else {
            return Err(ffi::null("callbacks->drift, input_matrix or jacobian"));
        };
        let mut plant = UserPlant {
            n: n_states,
            r: n_inputs,
            lower: [-1.0; MINTIME_MAX_INPUTS],
            upper: [1.0; MINTIME_MAX_INPUTS],
            user: callbacks.user,
            drift,
            input_matrix,
            jacobian,
        };
        for j in 0..n_inputs {
            if lower[j] >= upper[j] {
                return Err(Error::BadBounds { input: j }.into());
            }
            plant.lower[j] = lower[j];
            plant.upper[j] = upper[j];
        }
        out.write(ffi::into_handle(Model::User(plant)));
        Ok(())
    })
}

/// Frees a model; NULL is a no-op. Learners and plants made from it keep
/// their own copy and stay valid.
///
/// # Safety
///
/// `model` is NULL or a live model handle, not used afterwards.
#[no_mangle]
pub unsafe extern "C" fn mintime_model_free(model: *mut mintime_model) {
    // SAFETY: forwarded contract.
    ffi::boundary_void(|| unsafe { ffi::free(model) });
}

/// Writes the model's numbers of states and inputs.
///
/// # Safety
///
/// `model` is NULL or live; `n_states`, `n_inputs` are NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn mintime_model_dims(
    model: *const mintime_model,
    n_states: *mut usize,
    n_inputs: *mut usize,
) -> mintime_status {
    ffi::boundary("mintime_model_dims", || {
        // SAFETY: forwarded contract.
        let model = unsafe { ffi::borrow(model, "model") }?;
        let (n_out, r_out) = (
            ffi::out(n_states, "n_states")?,
            ffi::out(n_inputs, "n_inputs")?,
        );
        let (n, r) = model.dims();
        n_out.write(n);
        r_out.write(r);
        Ok(())
    })
}

fn acrobot_mut(model: &mut Model) -> Result<&mut Acrobot<f64>> {
    match model {
        Model::Acrobot(a) => Ok(a),
        Model::User(_) => Err(Failure::new(
            mintime_status::Unsupported,
            "a user plant has no named parameters",
        )),
    }
}

/// Sets a named acrobot parameter (`m1 m2 l1 l2 lc1 lc2 i1 i2 g u_max`),
/// validating the whole set; on failure the model is unchanged.
/// `MINTIME_STATUS_UNSUPPORTED` for a user plant.
///
/// # Safety
///
/// `model` is NULL or live and not in use elsewhere; `name` is NULL or a
/// NUL-terminated string.
#[no_mangle]
pub unsafe extern "C" fn mintime_model_set_param(
    model: *mut mintime_model,
    name: *const c_char,
    value: f64,
) -> mintime_status {
    ffi::boundary("mintime_model_set_param", || {
        // SAFETY: forwarded contract.
        let model = unsafe { ffi::borrow_mut(model, "model") }?;
        // SAFETY: forwarded contract.
        let name = unsafe { ffi::str_arg(name, "name") }?;
        ffi::finite_args(&[("value", value)])?;
        let acrobot = acrobot_mut(model)?;
        let params = acrobot.params().with(name, value).map_err(|e| match e {
            Error::UnknownParameter => Failure::new(
                mintime_status::UnknownParameter,
                format!(
                    "unknown parameter `{name}` (known: {})",
                    AcrobotParams::NAMES.join(" ")
                ),
            ),
            other => other.into(),
        })?;
        *acrobot = Acrobot::new(params)?;
        Ok(())
    })
}

/// Reads a named acrobot parameter. `MINTIME_STATUS_UNSUPPORTED` for a
/// user plant.
///
/// # Safety
///
/// `model` is NULL or live; `name` is NULL or a NUL-terminated string;
/// `value` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn mintime_model_get_param(
    model: *const mintime_model,
    name: *const c_char,
    value: *mut f64,
) -> mintime_status {
    ffi::boundary("mintime_model_get_param", || {
        // SAFETY: forwarded contract.
        let model = unsafe { ffi::borrow(model, "model") }?;
        // SAFETY: forwarded contract.
        let name = unsafe { ffi::str_arg(name, "name") }?;
        let value = ffi::out(value, "value")?;
        let mut copy = *model;
        let acrobot = acrobot_mut(&mut copy)?;
        let v = acrobot.params().get(name).ok_or_else(|| {
            Failure::new(
                mintime_status::UnknownParameter,
                format!("unknown parameter `{name}`"),
            )
        })?;
        value.write(v);
        Ok(())
    })
}

/// Copies the paper's 13-interval initial guess for the acrobot,
/// `1.95 [−0.5 1 −1 1 … 1 −0.5] / 3` (signed intervals, 7.8 s), under the
/// query-length convention.
///
/// # Safety
///
/// `buf` is NULL or holds `cap` doubles; `len` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn mintime_acrobot_initial_guess(
    buf: *mut f64,
    cap: usize,
    len: *mut usize,
) -> mintime_status {
    ffi::boundary("mintime_acrobot_initial_guess", || {
        let guess = mintime_core::models::acrobot::paper_initial_guess();
        // SAFETY: forwarded contract.
        if let Some(dst) = unsafe { ffi::query_buffer(buf, cap, len, guess.len(), "buf") }? {
            dst.copy_from_slice(&guess);
        }
        Ok(())
    })
}
