//! Models: the core registry's built-in models by name (the acrobot, the
//! double integrator, the cart-pole, …) with their parameter tables, and a
//! user's own plant `ẋ = f(x) + G(x) u` (paper eq. 1) given through C
//! callbacks, with or without a parameter vector `θ`
//! ([`mintime_model_new_user_parametric`]: `ẋ = f(x; θ) + G(x; θ) u`, the
//! parameters named and bounded, identifiable by the exact learner).
//!
//! A built-in model is the registry's dimension-erased `AnyModel` and its
//! parameter values in table order; [`mintime_model_set_param`] checks a
//! value against the table's bounds and the model's own checks.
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
//! `MINTIME_STATUS_NON_FINITE`. Either failure ends the call, in whatever
//! step of it the callback ran (a learner's identification and Pontryagin
//! check included: the core never takes a callback's failure for a step
//! to reject), and the message names the callback and the point: "… the
//! drift callback at x = [3.0, 0.0]". A callback returning
//! [`MINTIME_CALLBACK_STOP`], or any callback returning after the
//! settings' deadline ([`crate::mintime_settings_set_deadline`], armed per
//! call), ends the call with
//! `MINTIME_STATUS_CANCELLED` instead.
//!
//! A parametric user plant's callbacks get `θ` (its `P` values) besides
//! `x`; the optional `∂(f + G u)/∂θ` is row-major `N × P`
//! (`dfdtheta[i * P + p]`). The core's identification is const-generic in
//! `P` too; rather than a dispatch on `(N, R, P)` (8 × 2 × 16 instances of
//! the exact learner), the ABI pads `θ` to `MINTIME_MAX_PARAMETERS`: the
//! padding entries do not enter the dynamics, their sensitivity columns
//! are zero and the identification leaves them at zero (see
//! `CallbackModel`'s `Identifiable` impl).

use std::ffi::{c_char, c_int, c_void, CString};
use std::sync::{Arc, OnceLock};

use mintime_core::learn::Identifiable;
use mintime_core::limits::MAX_PARAMETERS;
use mintime_core::registry::{self, AnyModel};
use mintime_core::{ControlAffine, Error};
use nalgebra::{SMatrix, SVector};

use crate::error::mintime_status;
use crate::ffi::{self, Failure, Opaque, Result};
use crate::schedule::{mintime_schedule, ScheduleData};
use crate::{MINTIME_MAX_INPUTS, MINTIME_MAX_PARAMETERS, MINTIME_MAX_STATES};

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

/// The drift `f(x; θ)` of a parametric user plant: reads the `P` values of
/// `theta` and `N` of `x`, writes `N` values to `xdot`. Returns 0 on
/// success.
pub type mintime_param_drift_fn = Option<
    unsafe extern "C" fn(
        user: *mut c_void,
        theta: *const f64,
        x: *const f64,
        xdot: *mut f64,
    ) -> c_int,
>;

/// The input matrix `G(x; θ)`: writes `N × R` values, row-major
/// (`g[i * R + j]`). Returns 0 on success.
pub type mintime_param_input_matrix_fn = Option<
    unsafe extern "C" fn(user: *mut c_void, theta: *const f64, x: *const f64, g: *mut f64) -> c_int,
>;

/// The state Jacobian `∂(f(x; θ) + G(x; θ) u)/∂x` at the input `u` (`R`
/// values): writes `N × N` values, row-major (`jac[i * N + k]`). Returns 0
/// on success.
pub type mintime_param_jacobian_fn = Option<
    unsafe extern "C" fn(
        user: *mut c_void,
        theta: *const f64,
        x: *const f64,
        u: *const f64,
        jac: *mut f64,
    ) -> c_int,
>;

/// The parameter Jacobian `∂(f(x; θ) + G(x; θ) u)/∂θ` at the input `u`:
/// writes `N × P` values, row-major (`dfdtheta[i * P + p]`). Returns 0 on
/// success.
pub type mintime_param_sensitivity_fn = Option<
    unsafe extern "C" fn(
        user: *mut c_void,
        theta: *const f64,
        x: *const f64,
        u: *const f64,
        dfdtheta: *mut f64,
    ) -> c_int,
>;

/// A parametric user plant's callbacks. `drift`, `input_matrix` and
/// `jacobian` are required; `parameter_jacobian` is optional (NULL: the
/// exact learner's identification takes forward differences of
/// `f + G u` in `θ`, one extra evaluation of `f` and `G` per parameter).
/// `theta` points to the `P` values the plant is evaluated at: the model's
/// current ones, or during the exact learner's identification a candidate
/// within the declared bounds (the forward-difference steps of a NULL
/// `parameter_jacobian` stay within them too: backwards at the upper
/// bound).
/// `user` is passed unchanged and never dereferenced.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct mintime_parametric_callbacks {
    /// The caller's data, passed to every callback.
    pub user: *mut c_void,
    /// `f(x; θ)`.
    pub drift: mintime_param_drift_fn,
    /// `G(x; θ)`.
    pub input_matrix: mintime_param_input_matrix_fn,
    /// `∂(f + G u)/∂x`.
    pub jacobian: mintime_param_jacobian_fn,
    /// `∂(f + G u)/∂θ`, or NULL (forward differences).
    pub parameter_jacobian: mintime_param_sensitivity_fn,
}

/// One declared parameter of a parametric user plant (the strings are
/// copied into the model).
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct mintime_parameter_spec {
    /// Its name, as [`mintime_model_set_param`] takes it: a non-empty
    /// NUL-terminated UTF-8 string, unique within the plant.
    pub name: *const c_char,
    /// Its unit (UTF-8), or NULL for none given (then `""`).
    pub unit: *const c_char,
    /// The smallest accepted value (finite).
    pub lower: f64,
    /// The largest accepted value (finite, `> lower`).
    pub upper: f64,
    /// The initial (nominal) value, within `[lower, upper]`.
    pub nominal: f64,
}

/// A plant model: a built-in model or a user plant.
pub struct mintime_model {
    _private: [u8; 0],
}

/// The capacity of a parametric user plant's parameter vector: `θ` is
/// padded to it (the core's const-generic `P` of the exact learner).
pub(crate) const PMAX: usize = MINTIME_MAX_PARAMETERS;

type Fx = unsafe extern "C" fn(*mut c_void, *const f64, *mut f64) -> c_int;
type Fxu = unsafe extern "C" fn(*mut c_void, *const f64, *const f64, *mut f64) -> c_int;
type Ftx = unsafe extern "C" fn(*mut c_void, *const f64, *const f64, *mut f64) -> c_int;
type Ftxu =
    unsafe extern "C" fn(*mut c_void, *const f64, *const f64, *const f64, *mut f64) -> c_int;

/// A user plant's callbacks, checked non-NULL.
#[derive(Clone, Copy, Debug)]
enum Callbacks {
    Plain {
        drift: Fx,
        input_matrix: Fx,
        jacobian: Fxu,
    },
    Parametric {
        drift: Ftx,
        input_matrix: Ftx,
        jacobian: Ftxu,
        sensitivity: Option<Ftxu>,
    },
}

/// A parametric user plant's declared parameters, copied and checked:
/// names non-empty and unique, bounds finite with `lower < upper`, the
/// nominal value within them.
#[derive(Debug)]
pub(crate) struct ParameterTable {
    names: Vec<CString>,
    units: Vec<CString>,
    lower: [f64; PMAX],
    upper: [f64; PMAX],
    nominal: [f64; PMAX],
}

impl ParameterTable {
    fn len(&self) -> usize {
        self.names.len()
    }

    /// The index of parameter `name`, or `MINTIME_STATUS_UNKNOWN_PARAMETER`
    /// naming the known ones.
    fn index(&self, name: &str) -> Result<usize> {
        self.names
            .iter()
            .position(|c| c.to_bytes() == name.as_bytes())
            .ok_or_else(|| {
                Failure::new(
                    mintime_status::UnknownParameter,
                    format!(
                        "unknown parameter `{name}` of the user plant (known: {})",
                        self.names
                            .iter()
                            .map(|c| c.to_string_lossy())
                            .collect::<Vec<_>>()
                            .join(" ")
                    ),
                )
            })
    }
}

/// The callbacks of a user plant, checked, with its dimensions and bounds,
/// and for a parametric one its parameter table and current values.
#[derive(Clone, Debug)]
pub(crate) struct UserPlant {
    pub n: usize,
    pub r: usize,
    pub lower: [f64; MINTIME_MAX_INPUTS],
    pub upper: [f64; MINTIME_MAX_INPUTS],
    user: *mut c_void,
    callbacks: Callbacks,
    /// The current parameter values, the table's `P` first, padded with 0.
    theta: [f64; PMAX],
    /// `None` for a plant without parameters.
    table: Option<Arc<ParameterTable>>,
}

impl UserPlant {
    /// Whether the plant was made with a parameter vector.
    pub fn is_parametric(&self) -> bool {
        self.table.is_some()
    }
}

/// The message of the exact learner (or a parameter call) on a user plant
/// made without parameters.
pub(crate) const NOT_PARAMETRIC: &str = "a user plant made by mintime_model_new_user has no parameters to identify: make it with mintime_model_new_user_parametric (callbacks taking the parameter vector theta, with its names and bounds) for the exact learner and named parameters, or use MINTIME_LEARNER_KIND_PAPER";

/// A built-in model: the registry's entry and its parameter values in
/// table order (checked: within the table's bounds and by
/// `AnyModel::check`).
#[derive(Clone, Copy)]
pub(crate) struct Builtin {
    pub model: &'static dyn AnyModel,
    values: [f64; MAX_PARAMETERS],
    len: usize,
}

impl std::fmt::Debug for Builtin {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Builtin")
            .field("model", &self.model.name())
            .field("values", &self.values())
            .finish()
    }
}

impl Builtin {
    /// The model with its nominal values.
    fn nominal(model: &'static dyn AnyModel) -> Result<Self> {
        let nominal = model.values_with(&[])?;
        let mut b = Self {
            model,
            values: [0.0; MAX_PARAMETERS],
            len: nominal.len(),
        };
        b.values[..nominal.len()].copy_from_slice(&nominal);
        Ok(b)
    }

    /// The parameter values in table order.
    pub fn values(&self) -> &[f64] {
        &self.values[..self.len]
    }

    /// `(x0, xf)` of the model's task, `N` values each, padded.
    pub fn task(&self) -> Result<([f64; MINTIME_MAX_STATES], [f64; MINTIME_MAX_STATES])> {
        let (x0, xf) = self.model.task(self.values())?;
        let (mut a, mut b) = ([0.0; MINTIME_MAX_STATES], [0.0; MINTIME_MAX_STATES]);
        a[..x0.len()].copy_from_slice(&x0);
        b[..xf.len()].copy_from_slice(&xf);
        Ok((a, b))
    }
}

/// The value behind a `mintime_model`.
#[derive(Clone, Debug)]
pub(crate) enum Model {
    Builtin(Builtin),
    User(UserPlant),
}

impl Opaque for mintime_model {
    type Inner = Model;
}

impl Model {
    /// `(N, R)`.
    pub fn dims(&self) -> (usize, usize) {
        match self {
            Model::Builtin(b) => (b.model.states().len(), b.model.inputs()),
            Model::User(u) => (u.n, u.r),
        }
    }

    /// Input bounds, padded to `MINTIME_MAX_INPUTS` with `∓1`.
    pub fn bounds(&self) -> Result<([f64; MINTIME_MAX_INPUTS], [f64; MINTIME_MAX_INPUTS])> {
        match self {
            Model::Builtin(b) => {
                let (lo, hi) = b.model.input_bounds(b.values())?;
                let (mut lower, mut upper) =
                    ([-1.0; MINTIME_MAX_INPUTS], [1.0; MINTIME_MAX_INPUTS]);
                for j in 0..lo.len().min(MINTIME_MAX_INPUTS) {
                    lower[j] = lo[j];
                    upper[j] = hi[j];
                }
                Ok((lower, upper))
            }
            Model::User(u) => Ok((u.lower, u.upper)),
        }
    }

    /// The built-in model, or `MINTIME_STATUS_UNSUPPORTED` for a user plant
    /// (`what` names what it lacks).
    pub fn builtin(&self, what: &str) -> Result<&Builtin> {
        match self {
            Model::Builtin(b) => Ok(b),
            Model::User(_) => Err(Failure::new(
                mintime_status::Unsupported,
                format!("a user plant has no {what}: only built-in models do"),
            )),
        }
    }
}

/// A user plant at fixed dimensions: the core's [`ControlAffine`] through
/// the callbacks, and for a parametric plant the core's [`Identifiable`]
/// with `θ` padded to [`PMAX`].
#[derive(Clone, Debug)]
pub(crate) struct CallbackModel<const N: usize, const R: usize>(pub UserPlant);

/// What a callback returns to stop the call that is running: the call
/// returns `MINTIME_STATUS_CANCELLED` at once and changes nothing (a
/// learner keeps its state; record the trial again to go on). Any other
/// non-zero code is a failure (`MINTIME_STATUS_MODEL_CALLBACK`).
pub const MINTIME_CALLBACK_STOP: c_int = 0x5354_4F50;

/// Why a call on a user plant stopped early.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Stop {
    /// A callback returned [`MINTIME_CALLBACK_STOP`].
    Requested,
    /// The settings' deadline passed (`mintime_settings_set_deadline`).
    Deadline(std::time::Duration),
}

/// The last failed callback and the point it was called at, for the
/// message of the failure it becomes.
pub(crate) struct CallbackFailure {
    /// "the drift callback at x = [3.0, 0.0]".
    pub at: String,
    /// Set when the call was stopped rather than failed.
    pub stop: Option<Stop>,
}

thread_local! {
    /// Taken by [`last_callback_failure`].
    static CALLBACK_FAILURE: std::cell::RefCell<Option<CallbackFailure>> =
        const { std::cell::RefCell::new(None) };
    /// The running call's deadline: its instant and the limit it came
    /// from (armed by [`CallDeadline::arm`]).
    static DEADLINE: std::cell::Cell<Option<(std::time::Instant, std::time::Duration)>> =
        const { std::cell::Cell::new(None) };
}

/// Takes the description of the last callback failure on this thread.
pub(crate) fn last_callback_failure() -> Option<CallbackFailure> {
    CALLBACK_FAILURE.with(|f| f.borrow_mut().take())
}

/// The deadline of one ABI call on this thread: every user callback the
/// call makes checks it when it returns, so a call ends within the
/// deadline plus one callback's time. Dropping the guard disarms it.
pub(crate) struct CallDeadline(Option<(std::time::Instant, std::time::Duration)>);

impl CallDeadline {
    /// Arms `limit` from now (`None`: no deadline).
    pub(crate) fn arm(limit: Option<std::time::Duration>) -> Self {
        let armed = limit.and_then(|d| std::time::Instant::now().checked_add(d).map(|t| (t, d)));
        Self(DEADLINE.with(|c| c.replace(armed)))
    }
}

impl Drop for CallDeadline {
    fn drop(&mut self) {
        DEADLINE.with(|c| c.set(self.0));
    }
}

fn failed_at(callback: &str, x: &[f64], u: Option<&[f64]>, stop: Option<Stop>) {
    let mut at = format!("the {callback} callback at x = {x:?}");
    if let Some(u) = u {
        at.push_str(&format!(", u = {u:?}"));
    }
    CALLBACK_FAILURE.with(|f| *f.borrow_mut() = Some(CallbackFailure { at, stop }));
}

/// A callback's return code `rc` and its outputs `out`: `Error::Model` for
/// a non-zero code, `Error::ModelOutput` for a NaN or an infinity (never a
/// step to reject: the learners report both), recorded with the point.
/// A stop code, or a deadline passed by the time the callback returned,
/// is `Error::Model { code: MINTIME_CALLBACK_STOP }`: the core passes it
/// up like a failure, and the boundary reports it as a cancellation.
fn checked(
    (rc, out): (c_int, &[f64]),
    callback: &'static str,
    x: &[f64],
    u: Option<&[f64]>,
) -> std::result::Result<(), Error> {
    let stop = if rc == MINTIME_CALLBACK_STOP {
        Some(Stop::Requested)
    } else {
        DEADLINE
            .with(std::cell::Cell::get)
            .filter(|(at, _)| std::time::Instant::now() >= *at)
            .map(|(_, limit)| Stop::Deadline(limit))
    };
    if stop.is_some() {
        failed_at(callback, x, u, stop);
        return Err(Error::Model {
            code: MINTIME_CALLBACK_STOP,
        });
    }
    if rc != 0 {
        failed_at(callback, x, u, None);
        return Err(Error::Model { code: rc });
    }
    if out.iter().any(|v| !v.is_finite()) {
        failed_at(callback, x, u, None);
        return Err(Error::ModelOutput {
            what: match callback {
                "drift" => "the drift callback's output",
                "input matrix" => "the input matrix callback's output",
                "Jacobian" => "the Jacobian callback's output",
                _ => "the parameter Jacobian callback's output",
            },
        });
    }
    Ok(())
}

impl<const N: usize, const R: usize> CallbackModel<N, R> {
    /// `f(x; θ)` (`θ` ignored by a plant without parameters).
    fn drift_at(
        &self,
        theta: &[f64; PMAX],
        x: &SVector<f64, N>,
    ) -> std::result::Result<SVector<f64, N>, Error> {
        let mut out = [f64::NAN; MINTIME_MAX_STATES];
        let (user, x_ptr, out_ptr) = (self.0.user, x.as_ptr(), out.as_mut_ptr());
        let rc = match self.0.callbacks {
            // SAFETY: `x` holds N contiguous f64 (an SVector is column
            // storage); `out` holds MINTIME_MAX_STATES ≥ N. The callback's
            // own contract is the user's: it reads N and writes N values.
            Callbacks::Plain { drift, .. } => unsafe { drift(user, x_ptr, out_ptr) },
            // SAFETY: as above; `theta` holds PMAX ≥ P values.
            Callbacks::Parametric { drift, .. } => unsafe {
                drift(user, theta.as_ptr(), x_ptr, out_ptr)
            },
        };
        let out = &out[..N];
        checked((rc, out), "drift", x.as_slice(), None)?;
        Ok(SVector::from_column_slice(out))
    }

    /// `G(x; θ)`.
    fn input_matrix_at(
        &self,
        theta: &[f64; PMAX],
        x: &SVector<f64, N>,
    ) -> std::result::Result<SMatrix<f64, N, R>, Error> {
        let mut out = [f64::NAN; MINTIME_MAX_STATES * MINTIME_MAX_INPUTS];
        let (user, x_ptr, out_ptr) = (self.0.user, x.as_ptr(), out.as_mut_ptr());
        let rc = match self.0.callbacks {
            // SAFETY: as in `drift_at`; `out` holds N × R values at most.
            Callbacks::Plain { input_matrix, .. } => unsafe { input_matrix(user, x_ptr, out_ptr) },
            // SAFETY: as above; `theta` holds PMAX ≥ P values.
            Callbacks::Parametric { input_matrix, .. } => unsafe {
                input_matrix(user, theta.as_ptr(), x_ptr, out_ptr)
            },
        };
        checked((rc, &out[..N * R]), "input matrix", x.as_slice(), None)?;
        Ok(SMatrix::from_fn(|i, j| out[i * R + j]))
    }

    /// `f(x; θ) + G(x; θ) u`.
    fn dynamics_at(
        &self,
        theta: &[f64; PMAX],
        x: &SVector<f64, N>,
        u: &SVector<f64, R>,
    ) -> std::result::Result<SVector<f64, N>, Error> {
        Ok(self.drift_at(theta, x)? + self.input_matrix_at(theta, x)? * u)
    }

    /// `(f + G u, ∂/∂x, ∂/∂θ)` of a parametric plant: `∂/∂θ` from the
    /// callback, or by forward differences (step `1e-7 max(|θ_p|, 1e-3)`,
    /// the core's, backwards at the upper bound); columns `P..PMAX` zero.
    #[allow(clippy::type_complexity)]
    fn sensitivity(
        &self,
        table: &ParameterTable,
        sensitivity: Option<Ftxu>,
        x: &SVector<f64, N>,
        u: &SVector<f64, R>,
    ) -> std::result::Result<(SVector<f64, N>, SMatrix<f64, N, N>, SMatrix<f64, N, PMAX>), Error>
    {
        let theta = &self.0.theta;
        let f = self.dynamics_at(theta, x, u)?;
        let jx = self.jacobian(x, u)?;
        let p = table.len();
        let mut jp = SMatrix::<f64, N, PMAX>::zeros();
        match sensitivity {
            Some(callback) => {
                let mut out = [f64::NAN; MINTIME_MAX_STATES * PMAX];
                // SAFETY: `theta` holds PMAX ≥ P values, `x` N, `u` R;
                // `out` holds MINTIME_MAX_STATES × PMAX ≥ N × P. The
                // callback's contract is the user's.
                let rc = unsafe {
                    callback(
                        self.0.user,
                        theta.as_ptr(),
                        x.as_ptr(),
                        u.as_ptr(),
                        out.as_mut_ptr(),
                    )
                };
                let at = (x.as_slice(), Some(u.as_slice()));
                checked((rc, &out[..N * p]), "parameter Jacobian", at.0, at.1)?;
                for i in 0..N {
                    for k in 0..p {
                        jp[(i, k)] = out[i * p + k];
                    }
                }
            }
            None => {
                for k in 0..p {
                    let mut step = 1e-7 * theta[k].abs().max(1e-3);
                    if theta[k] + step > table.upper[k] {
                        step = -step;
                    }
                    let mut shifted = *theta;
                    shifted[k] = theta[k] + step;
                    // The step as represented.
                    let step = shifted[k] - theta[k];
                    let column = (self.dynamics_at(&shifted, x, u)? - f) / step;
                    jp.set_column(k, &column);
                }
            }
        }
        Ok((f, jx, jp))
    }
}

impl<const N: usize, const R: usize> ControlAffine<f64, N, R> for CallbackModel<N, R> {
    fn drift(&self, x: &SVector<f64, N>) -> std::result::Result<SVector<f64, N>, Error> {
        self.drift_at(&self.0.theta, x)
    }

    fn input_matrix(&self, x: &SVector<f64, N>) -> std::result::Result<SMatrix<f64, N, R>, Error> {
        self.input_matrix_at(&self.0.theta, x)
    }

    fn jacobian(
        &self,
        x: &SVector<f64, N>,
        u: &SVector<f64, R>,
    ) -> std::result::Result<SMatrix<f64, N, N>, Error> {
        let mut out = [f64::NAN; MINTIME_MAX_STATES * MINTIME_MAX_STATES];
        let (user, x_ptr, u_ptr, out_ptr) = (self.0.user, x.as_ptr(), u.as_ptr(), out.as_mut_ptr());
        let rc = match self.0.callbacks {
            // SAFETY: as in `drift_at`; `u` holds R contiguous f64, `out`
            // N × N.
            Callbacks::Plain { jacobian, .. } => unsafe { jacobian(user, x_ptr, u_ptr, out_ptr) },
            // SAFETY: as above; `theta` holds PMAX ≥ P values.
            Callbacks::Parametric { jacobian, .. } => unsafe {
                jacobian(user, self.0.theta.as_ptr(), x_ptr, u_ptr, out_ptr)
            },
        };
        checked(
            (rc, &out[..N * N]),
            "Jacobian",
            x.as_slice(),
            Some(u.as_slice()),
        )?;
        Ok(SMatrix::from_fn(|i, k| out[i * N + k]))
    }

    fn input_bounds(&self) -> (SVector<f64, R>, SVector<f64, R>) {
        (
            SVector::from_fn(|j, _| self.0.lower[j]),
            SVector::from_fn(|j, _| self.0.upper[j]),
        )
    }
}

/// The exact learner's view of a parametric user plant: `θ` padded to
/// [`PMAX`]. The padding entries are not passed to the dynamics (the
/// callbacks read `P` values), their sensitivity columns are zero, so the
/// identification's normal equations have zero rows and columns there and
/// its eigen-solve leaves them unchanged; [`Identifiable::with_parameters`]
/// ignores them and checks the table's `P` values against the declared
/// bounds. A plant without parameters refuses `with_parameters` (the ABI
/// never makes an exact learner for one).
impl<const N: usize, const R: usize> Identifiable<N, R, PMAX> for CallbackModel<N, R> {
    fn parameters(&self) -> [f64; PMAX] {
        self.0.theta
    }

    fn with_parameters(&self, theta: &[f64; PMAX]) -> std::result::Result<Self, Error> {
        let Some(table) = &self.0.table else {
            return Err(Error::InvalidParameter {
                name: "theta",
                reason: "the user plant has no parameters",
            });
        };
        let mut next = self.clone();
        for (k, &v) in theta.iter().enumerate().take(table.len()) {
            if !v.is_finite() {
                return Err(Error::NonFinite {
                    what: "user plant parameters",
                });
            }
            if v < table.lower[k] || v > table.upper[k] {
                return Err(Error::InvalidParameter {
                    name: "theta",
                    reason: "outside the user plant's declared bounds",
                });
            }
            next.0.theta[k] = v;
        }
        Ok(next)
    }

    fn parameter_sensitivity(
        &self,
        x: &SVector<f64, N>,
        u: &SVector<f64, R>,
    ) -> Option<
        std::result::Result<(SVector<f64, N>, SMatrix<f64, N, N>, SMatrix<f64, N, PMAX>), Error>,
    > {
        let table = self.0.table.as_ref()?;
        let Callbacks::Parametric { sensitivity, .. } = self.0.callbacks else {
            return None;
        };
        Some(self.sensitivity(table, sensitivity, x, u))
    }
}

/// Something to do with a model at its fixed dimensions.
pub(crate) trait Visit {
    type Out;
    fn visit<M, const N: usize, const R: usize>(self, model: M) -> Self::Out
    where
        M: ControlAffine<f64, N, R> + Clone + 'static;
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

/// A [`Visit`] as the core registry's [`mintime_core::registry::Visitor`]:
/// the built-in models at their own types and dimensions come from the
/// registry's one list, for the calls its erased interface does not offer
/// (the unverified solve, the Pontryagin check with its report).
struct Registered<V>(V);

impl<V: Visit> mintime_core::registry::Visitor for Registered<V> {
    type Out = V::Out;
    fn visit<M, const N: usize, const R: usize, const P: usize>(
        self,
        model: M,
        _values: &[f64],
        _entry: &dyn AnyModel,
    ) -> V::Out
    where
        M: Identifiable<N, R, P> + Clone + 'static,
    {
        self.0.visit::<M, N, R>(model)
    }
}

/// Runs `visitor` on the model at its dimensions.
pub(crate) fn visit<V: Visit>(model: &Model, visitor: V) -> Result<V::Out> {
    match model {
        Model::Builtin(b) => Ok(mintime_core::registry::visit(
            b.model,
            b.values(),
            Registered(visitor),
        )?),
        Model::User(plant) => {
            let plant = plant.clone();
            dispatch!(plant, visitor; 1, 2, 3, 4, 5, 6, 7, 8)
        }
    }
}

/// Something to do with a parametric user plant at its fixed dimensions,
/// as the core's [`Identifiable`] (the exact learner).
pub(crate) trait VisitParametric {
    type Out;
    fn visit<const N: usize, const R: usize>(self, model: CallbackModel<N, R>) -> Self::Out;
}

macro_rules! dispatch_parametric {
    ($plant:expr, $visitor:expr; $($n:literal),*) => {
        match ($plant.n, $plant.r) {
            $(
                ($n, 1) => Ok($visitor.visit::<$n, 1>(CallbackModel::<$n, 1>($plant))),
                ($n, 2) => Ok($visitor.visit::<$n, 2>(CallbackModel::<$n, 2>($plant))),
            )*
            (n, r) => Err(unsupported_dims(n, r)),
        }
    };
}

/// Runs `visitor` on a parametric user plant at its dimensions;
/// `MINTIME_STATUS_UNSUPPORTED` for a user plant without parameters (the
/// message names [`mintime_model_new_user_parametric`]) or a built-in model
/// (which has the registry's own).
pub(crate) fn visit_parametric<V: VisitParametric>(model: &Model, visitor: V) -> Result<V::Out> {
    match model {
        Model::User(plant) if plant.is_parametric() => {
            let plant = plant.clone();
            dispatch_parametric!(plant, visitor; 1, 2, 3, 4, 5, 6, 7, 8)
        }
        Model::User(_) => Err(Failure::new(mintime_status::Unsupported, NOT_PARAMETRIC)),
        Model::Builtin(_) => Err(Failure::new(
            mintime_status::Unsupported,
            "a built-in model is identified through the registry",
        )),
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

/// NUL-terminated copies of the registry's strings, made once: every
/// model's name, and its parameters' names and units.
struct CStrings {
    names: Vec<CString>,
    parameters: Vec<Vec<(CString, CString)>>,
}

fn c_string(s: &str) -> CString {
    // The registry's strings have no NUL; drop one if it ever had.
    CString::new(s.replace('\0', "")).unwrap_or_default()
}

fn c_strings() -> &'static CStrings {
    static TABLE: OnceLock<CStrings> = OnceLock::new();
    TABLE.get_or_init(|| CStrings {
        names: registry::MODELS
            .iter()
            .map(|m| c_string(m.name()))
            .collect(),
        parameters: registry::MODELS
            .iter()
            .map(|m| {
                m.parameters()
                    .iter()
                    .map(|p| (c_string(p.name), c_string(p.unit)))
                    .collect()
            })
            .collect(),
    })
}

/// Index of a built-in model in the registry (and in [`c_strings`]).
fn registry_index(model: &'static dyn AnyModel) -> Option<usize> {
    registry::MODELS
        .iter()
        .position(|m| m.name() == model.name())
}

fn known_models() -> String {
    registry::MODELS
        .iter()
        .map(|m| m.name())
        .collect::<Vec<_>>()
        .join(" ")
}

/// The number of built-in models (the core registry's), at least 1.
#[no_mangle]
pub extern "C" fn mintime_builtin_count() -> usize {
    std::panic::catch_unwind(|| registry::MODELS.len()).unwrap_or(0)
}

/// The name of built-in model `index` (`0 ≤ index <
/// mintime_builtin_count()`), as [`mintime_model_new_builtin`] takes it: a
/// static NUL-terminated string, never to be freed. NULL for an index out
/// of range.
#[no_mangle]
pub extern "C" fn mintime_builtin_name(index: usize) -> *const c_char {
    std::panic::catch_unwind(|| {
        c_strings()
            .names
            .get(index)
            .map_or(std::ptr::null(), |c| c.as_ptr())
    })
    .unwrap_or(std::ptr::null())
}

/// Makes the built-in model `name` (one of [`mintime_builtin_name`]'s:
/// `acrobot`, `double-integrator`, `harmonic-oscillator`,
/// `planar-double-integrator`, `cart-pole`, `gantry-crane`, `pendubot`,
/// `two-link-arm`) with its table's nominal parameters. An unknown name is
/// `MINTIME_STATUS_INVALID_ARGUMENT`, the known names in the message.
///
/// # Safety
///
/// `name` is NULL or a NUL-terminated string; `out` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn mintime_model_new_builtin(
    name: *const c_char,
    out: *mut *mut mintime_model,
) -> mintime_status {
    ffi::boundary("mintime_model_new_builtin", || {
        let out = ffi::out(out, "out")?;
        // SAFETY: forwarded contract.
        let name = unsafe { ffi::str_arg(name, "name") }?;
        let model = registry::find(name).ok_or_else(|| {
            ffi::invalid(format!(
                "unknown built-in model `{name}` (known: {})",
                known_models()
            ))
        })?;
        out.write(ffi::into_handle(Model::Builtin(Builtin::nominal(model)?)));
        Ok(())
    })
}

/// Makes a model from the text of a model file (TOML, format 1,
/// `docs/model-files.md`), with its table's nominal parameters. The model
/// is used as a built-in is: parameters by name, the task and the default
/// guess, both learners (the exact one identifies the file's `[identify]`
/// combinations, or its physical parameters), the simulated plant. A file
/// that does not compile is `MINTIME_STATUS_INVALID_ARGUMENT`, the message
/// `<text>:LINE:COLUMN: what is wrong`. The compiled model lives for the
/// process, one per distinct text (loading the same text again reuses
/// it).
///
/// # Safety
///
/// `text` is NULL or a NUL-terminated string; `out` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn mintime_model_from_text(
    text: *const c_char,
    out: *mut *mut mintime_model,
) -> mintime_status {
    ffi::boundary("mintime_model_from_text", || {
        let out = ffi::out(out, "out")?;
        // SAFETY: forwarded contract.
        let text = unsafe { ffi::str_arg(text, "text") }?;
        let entry = mintime_modelfile::from_text(text, "<text>")
            .map_err(|e| ffi::invalid(e.to_string()))?;
        out.write(ffi::into_handle(Model::Builtin(Builtin::nominal(entry)?)));
        Ok(())
    })
}

/// Makes a model from a model file, as [`mintime_model_from_text`] does
/// from its text; the file is read only if it is at most 256 KiB, and
/// errors name it: `PATH:LINE:COLUMN: what is wrong`.
///
/// # Safety
///
/// `path` is NULL or a NUL-terminated string; `out` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn mintime_model_from_file(
    path: *const c_char,
    out: *mut *mut mintime_model,
) -> mintime_status {
    ffi::boundary("mintime_model_from_file", || {
        let out = ffi::out(out, "out")?;
        // SAFETY: forwarded contract.
        let path = unsafe { ffi::str_arg(path, "path") }?;
        let entry = mintime_modelfile::load(std::path::Path::new(path))
            .map_err(|e| ffi::invalid(e.to_string()))?;
        out.write(ffi::into_handle(Model::Builtin(Builtin::nominal(entry)?)));
        Ok(())
    })
}

/// Makes the built-in acrobot, the same as
/// `mintime_model_new_builtin("acrobot", out)`: the paper's nominal
/// parameters (`m1 = m2 = 1`, `l1 = l2 = 1`, `lc1 = 1/2`, `lc2 = 0`,
/// `I1 = 1/6`, `I2 = 1/2`, `g = 9.81`, `u_max = 3`), 4 states
/// `[θ1, θ2, θ̇1, θ̇2]`, one torque input, `|u| ≤ u_max`.
///
/// # Safety
///
/// `out` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn mintime_model_new_acrobot(out: *mut *mut mintime_model) -> mintime_status {
    ffi::boundary("mintime_model_new_acrobot", || {
        let out = ffi::out(out, "out")?;
        let model = registry::find("acrobot")
            .ok_or_else(|| Failure::new(mintime_status::Unsupported, "no built-in acrobot"))?;
        out.write(ffi::into_handle(Model::Builtin(Builtin::nominal(model)?)));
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
        // SAFETY: forwarded contract.
        let (lower, upper) = unsafe { input_bounds(n_states, n_inputs, u_min, u_max) }?;
        // SAFETY: `callbacks` is NULL or valid (contract).
        let callbacks = unsafe { ffi::slice(callbacks, 1, "callbacks") }?[0];
        let (Some(drift), Some(input_matrix), Some(jacobian)) =
            (callbacks.drift, callbacks.input_matrix, callbacks.jacobian)
        else {
            return Err(ffi::null("callbacks->drift, input_matrix or jacobian"));
        };
        out.write(ffi::into_handle(Model::User(UserPlant {
            n: n_states,
            r: n_inputs,
            lower,
            upper,
            user: callbacks.user,
            callbacks: Callbacks::Plain {
                drift,
                input_matrix,
                jacobian,
            },
            theta: [0.0; PMAX],
            table: None,
        })));
        Ok(())
    })
}

/// Checks a user plant's dimensions and input bounds; the bounds padded
/// with `∓1`.
///
/// # Safety
///
/// `u_min`, `u_max` are NULL or hold `n_inputs` doubles.
unsafe fn input_bounds(
    n_states: usize,
    n_inputs: usize,
    u_min: *const f64,
    u_max: *const f64,
) -> Result<([f64; MINTIME_MAX_INPUTS], [f64; MINTIME_MAX_INPUTS])> {
    if !(1..=MINTIME_MAX_STATES).contains(&n_states)
        || !(1..=MINTIME_MAX_INPUTS).contains(&n_inputs)
    {
        return Err(unsupported_dims(n_states, n_inputs));
    }
    // SAFETY: `n_inputs` doubles each (contract).
    let lo = unsafe { ffi::finite_slice(u_min, n_inputs, "u_min") }?;
    // SAFETY: as above.
    let hi = unsafe { ffi::finite_slice(u_max, n_inputs, "u_max") }?;
    let (mut lower, mut upper) = ([-1.0; MINTIME_MAX_INPUTS], [1.0; MINTIME_MAX_INPUTS]);
    for j in 0..n_inputs {
        if lo[j] >= hi[j] {
            return Err(Error::BadBounds { input: j }.into());
        }
        lower[j] = lo[j];
        upper[j] = hi[j];
    }
    Ok((lower, upper))
}

/// Checks and copies a parametric plant's parameter declarations.
///
/// # Safety
///
/// `params` is NULL or holds `n_params` declarations whose strings are
/// NULL or NUL-terminated.
unsafe fn parameter_table(
    params: *const mintime_parameter_spec,
    n_params: usize,
) -> Result<ParameterTable> {
    if n_params == 0 {
        return Err(ffi::invalid(
            "`n_params` is 0: a user plant without parameters is mintime_model_new_user's",
        ));
    }
    if n_params > MINTIME_MAX_PARAMETERS {
        return Err(Failure::new(
            mintime_status::Capacity,
            format!(
                "`n_params` is {n_params}: at most MINTIME_MAX_PARAMETERS = {MINTIME_MAX_PARAMETERS}"
            ),
        ));
    }
    // SAFETY: `n_params` declarations (contract).
    let specs = unsafe { ffi::slice(params, n_params, "params") }?;
    let mut table = ParameterTable {
        names: Vec::with_capacity(n_params),
        units: Vec::with_capacity(n_params),
        lower: [0.0; PMAX],
        upper: [0.0; PMAX],
        nominal: [0.0; PMAX],
    };
    for (k, spec) in specs.iter().enumerate() {
        let what = format!("params[{k}].name");
        // SAFETY: NULL or NUL-terminated (contract).
        let name = unsafe { ffi::str_arg(spec.name, &what) }?;
        if name.is_empty() {
            return Err(ffi::invalid(format!("`{what}` is empty")));
        }
        if let Some(first) = table
            .names
            .iter()
            .position(|c| c.to_bytes() == name.as_bytes())
        {
            return Err(ffi::invalid(format!(
                "`{what}` is `{name}`, the name of params[{first}] too: names must be unique"
            )));
        }
        let unit = if spec.unit.is_null() {
            ""
        } else {
            // SAFETY: NUL-terminated (contract).
            unsafe { ffi::str_arg(spec.unit, &format!("params[{k}].unit")) }?
        };
        ffi::finite_args(&[
            (&format!("params[{k}].lower"), spec.lower),
            (&format!("params[{k}].upper"), spec.upper),
            (&format!("params[{k}].nominal"), spec.nominal),
        ])?;
        if spec.lower >= spec.upper {
            return Err(Failure::new(
                mintime_status::InvalidParameter,
                format!(
                    "`{name}` (params[{k}]): lower = {} must be below upper = {}",
                    spec.lower, spec.upper
                ),
            ));
        }
        if spec.nominal < spec.lower || spec.nominal > spec.upper {
            return Err(Failure::new(
                mintime_status::InvalidParameter,
                format!(
                    "`{name}` (params[{k}]): nominal = {} is outside [{}, {}]",
                    spec.nominal, spec.lower, spec.upper
                ),
            ));
        }
        // From C strings: no interior NUL.
        table.names.push(c_string(name));
        table.units.push(c_string(unit));
        table.lower[k] = spec.lower;
        table.upper[k] = spec.upper;
        table.nominal[k] = spec.nominal;
    }
    Ok(table)
}

/// Makes a parametric user plant `ẋ = f(x; θ) + G(x; θ) u` with
/// `n_states` states, `n_inputs` inputs bounded by `u_min[j] < u_max[j]`
/// (arrays of `n_inputs`), and `n_params` parameters
/// (`1 ≤ n_params ≤ MINTIME_MAX_PARAMETERS`) declared in `params` (names,
/// units, bounds and nominal values, copied; `θ` starts at the nominal
/// values), from `callbacks` (copied; `callbacks->user` must outlive the
/// model and everything made from it).
///
/// Such a plant does everything a plant of [`mintime_model_new_user`]
/// does, and besides: its parameters are read and set by name
/// ([`mintime_model_set_param`], [`mintime_model_get_param`],
/// [`mintime_model_param_count`], [`mintime_model_param_info`]), so a
/// second model of the same callbacks can simulate a plant that differs;
/// and the exact learner (`MINTIME_LEARNER_KIND_EXACT`) identifies `θ`
/// from the measured trials, within the declared bounds, and re-solves on
/// the identified model: it reaches the plant's own optimum where the
/// model's structure is the plant's.
///
/// Failures: `MINTIME_STATUS_NULL_ARGUMENT` (`out`, `callbacks`, a
/// required callback, `params`, a name), `_UNSUPPORTED_DIMENSION`,
/// `_NON_FINITE` (an input bound; a parameter's bound or nominal value,
/// named as `params[1].nominal`), `_BAD_BOUNDS` (inputs),
/// `_INVALID_ARGUMENT` (`n_params = 0`; an empty, duplicate or non-UTF-8
/// name), `_CAPACITY` (`n_params > MINTIME_MAX_PARAMETERS`),
/// `_INVALID_PARAMETER` (`lower ≥ upper`, a nominal value outside its
/// bounds).
///
/// # Safety
///
/// `u_min`, `u_max` are NULL or hold `n_inputs` doubles; `params` is NULL
/// or holds `n_params` declarations whose strings are NULL or
/// NUL-terminated; `callbacks` is NULL or valid; `out` is NULL or
/// writable. The callbacks must behave as documented on their types.
#[allow(clippy::too_many_arguments)]
#[no_mangle]
pub unsafe extern "C" fn mintime_model_new_user_parametric(
    n_states: usize,
    n_inputs: usize,
    u_min: *const f64,
    u_max: *const f64,
    params: *const mintime_parameter_spec,
    n_params: usize,
    callbacks: *const mintime_parametric_callbacks,
    out: *mut *mut mintime_model,
) -> mintime_status {
    ffi::boundary("mintime_model_new_user_parametric", || {
        let out = ffi::out(out, "out")?;
        // SAFETY: forwarded contract.
        let (lower, upper) = unsafe { input_bounds(n_states, n_inputs, u_min, u_max) }?;
        // SAFETY: `callbacks` is NULL or valid (contract).
        let callbacks = unsafe { ffi::slice(callbacks, 1, "callbacks") }?[0];
        let (Some(drift), Some(input_matrix), Some(jacobian)) =
            (callbacks.drift, callbacks.input_matrix, callbacks.jacobian)
        else {
            return Err(ffi::null("callbacks->drift, input_matrix or jacobian"));
        };
        // SAFETY: forwarded contract.
        let table = unsafe { parameter_table(params, n_params) }?;
        out.write(ffi::into_handle(Model::User(UserPlant {
            n: n_states,
            r: n_inputs,
            lower,
            upper,
            user: callbacks.user,
            callbacks: Callbacks::Parametric {
                drift,
                input_matrix,
                jacobian,
                sensitivity: callbacks.parameter_jacobian,
            },
            theta: table.nominal,
            table: Some(Arc::new(table)),
        })));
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

/// The index of parameter `name` in a built-in model's table, or
/// `MINTIME_STATUS_UNKNOWN_PARAMETER` naming the known ones.
fn parameter_index(b: &Builtin, name: &str) -> Result<usize> {
    let table = b.model.parameters();
    table.iter().position(|p| p.name == name).ok_or_else(|| {
        Failure::new(
            mintime_status::UnknownParameter,
            format!(
                "unknown parameter `{name}` of `{}` (known: {})",
                b.model.name(),
                table.iter().map(|p| p.name).collect::<Vec<_>>().join(" ")
            ),
        )
    })
}

/// A user plant's parameter table, or `MINTIME_STATUS_UNSUPPORTED` for one
/// made without parameters.
fn user_table(plant: &UserPlant) -> Result<&ParameterTable> {
    plant
        .table
        .as_deref()
        .ok_or_else(|| Failure::new(mintime_status::Unsupported, NOT_PARAMETRIC))
}

/// Sets a model's parameter by its table name
/// ([`mintime_model_param_info`]; the acrobot's are `m1 m2 l1 l2 lc1 lc2
/// i1 i2 g u_max`; a parametric user plant's are its declared names). The
/// value must be finite (`MINTIME_STATUS_NON_FINITE`), within the table's
/// bounds, and for a built-in model the whole set must pass the model's
/// own checks (`MINTIME_STATUS_INVALID_PARAMETER`,
/// `_SINGULAR_MASS_MATRIX`); an unknown name is
/// `MINTIME_STATUS_UNKNOWN_PARAMETER`. On failure the model is unchanged.
/// `MINTIME_STATUS_UNSUPPORTED` for a user plant without parameters
/// ([`mintime_model_new_user`]'s).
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
        let b = match model {
            Model::Builtin(b) => b,
            Model::User(plant) => {
                let table = user_table(plant)?;
                let k = table.index(name)?;
                if value < table.lower[k] || value > table.upper[k] {
                    return Err(Failure::new(
                        mintime_status::InvalidParameter,
                        format!(
                            "`{name}` = {value} is outside [{}, {}] (its declared bounds)",
                            table.lower[k], table.upper[k]
                        ),
                    ));
                }
                plant.theta[k] = value;
                return Ok(());
            }
        };
        let k = parameter_index(b, name)?;
        let p = &b.model.parameters()[k];
        if value < p.lower || value > p.upper {
            return Err(Failure::new(
                mintime_status::InvalidParameter,
                format!(
                    "`{name}` = {value} is outside [{}, {}] ({}) of `{}`'s table",
                    p.lower,
                    p.upper,
                    p.unit,
                    b.model.name()
                ),
            ));
        }
        let mut changed = *b;
        changed.values[k] = value;
        b.model.check(changed.values())?;
        *b = changed;
        Ok(())
    })
}

/// Reads a model's parameter by its table name (a built-in model's, or a
/// parametric user plant's declared names).
/// `MINTIME_STATUS_UNKNOWN_PARAMETER` for a name not in the table,
/// `MINTIME_STATUS_UNSUPPORTED` for a user plant without parameters.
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
        match model {
            Model::Builtin(b) => {
                let k = parameter_index(b, name)?;
                value.write(b.values()[k]);
            }
            Model::User(plant) => {
                let k = user_table(plant)?.index(name)?;
                value.write(plant.theta[k]);
            }
        }
        Ok(())
    })
}

/// Writes the number of parameters of the model's table (at most
/// `MINTIME_MAX_PARAMETERS`): a parametric user plant's declared `P`, 0
/// for a user plant without parameters.
///
/// # Safety
///
/// `model` is NULL or live; `count` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn mintime_model_param_count(
    model: *const mintime_model,
    count: *mut usize,
) -> mintime_status {
    ffi::boundary("mintime_model_param_count", || {
        // SAFETY: forwarded contract.
        let model = unsafe { ffi::borrow(model, "model") }?;
        let count = ffi::out(count, "count")?;
        count.write(match model {
            Model::Builtin(b) => b.len,
            Model::User(plant) => plant.table.as_ref().map_or(0, |t| t.len()),
        });
        Ok(())
    })
}

/// Describes parameter `index` (`< mintime_model_param_count`) of a
/// model's table: its name (as [`mintime_model_set_param`] takes it) and
/// unit (a built-in model's SI unit: `kg`, `m`, `kg m²`, `N m`, `1` for
/// none; a parametric user plant's declared one, `""` where none was
/// given; UTF-8), NUL-terminated strings never to be freed (a built-in
/// model's are static, a user plant's live as long as the model handle),
/// and the accepted range `[lower, upper]` and the nominal value (for a
/// user plant the declared initial one; the current value is
/// [`mintime_model_get_param`]'s). An index out of range is
/// `MINTIME_STATUS_INVALID_ARGUMENT`, a user plant without parameters
/// `MINTIME_STATUS_UNSUPPORTED`. Every out-pointer is required.
///
/// # Safety
///
/// `model` is NULL or live; the out-pointers are NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn mintime_model_param_info(
    model: *const mintime_model,
    index: usize,
    name: *mut *const c_char,
    unit: *mut *const c_char,
    lower: *mut f64,
    upper: *mut f64,
    nominal: *mut f64,
) -> mintime_status {
    ffi::boundary("mintime_model_param_info", || {
        // SAFETY: forwarded contract.
        let model = unsafe { ffi::borrow(model, "model") }?;
        let (name, unit) = (ffi::out(name, "name")?, ffi::out(unit, "unit")?);
        let (lower, upper, nominal) = (
            ffi::out(lower, "lower")?,
            ffi::out(upper, "upper")?,
            ffi::out(nominal, "nominal")?,
        );
        let b = match model {
            Model::Builtin(b) => b,
            Model::User(plant) => {
                let table = user_table(plant)?;
                if index >= table.len() {
                    return Err(ffi::invalid(format!(
                        "parameter index {index}: the user plant has {} parameters",
                        table.len()
                    )));
                }
                name.write(table.names[index].as_ptr());
                unit.write(table.units[index].as_ptr());
                lower.write(table.lower[index]);
                upper.write(table.upper[index]);
                nominal.write(table.nominal[index]);
                return Ok(());
            }
        };
        let table = b.model.parameters();
        let p = table.get(index).ok_or_else(|| {
            ffi::invalid(format!(
                "parameter index {index}: `{}` has {} parameters",
                b.model.name(),
                table.len()
            ))
        })?;
        let (c_name, c_unit) = registry_index(b.model)
            .and_then(|m| c_strings().parameters.get(m)?.get(index))
            .ok_or_else(|| {
                Failure::new(
                    mintime_status::CoreError,
                    "the parameter table has no strings",
                )
            })?;
        name.write(c_name.as_ptr());
        unit.write(c_unit.as_ptr());
        lower.write(p.lower);
        upper.write(p.upper);
        nominal.write(p.nominal);
        Ok(())
    })
}

/// Writes a built-in model's task with its current parameters: the
/// initial state to `x0` and the target to `xf`, `n_states` values each
/// (the model's number of states, else `MINTIME_STATUS_DIMENSION_MISMATCH`).
/// `MINTIME_STATUS_UNSUPPORTED` for a user plant.
///
/// # Safety
///
/// `model` is NULL or live; `x0`, `xf` are NULL or hold `n_states`
/// writable doubles, not overlapping.
#[no_mangle]
pub unsafe extern "C" fn mintime_model_task(
    model: *const mintime_model,
    x0: *mut f64,
    xf: *mut f64,
    n_states: usize,
) -> mintime_status {
    ffi::boundary("mintime_model_task", || {
        // SAFETY: forwarded contract.
        let model = unsafe { ffi::borrow(model, "model") }?;
        let b = model.builtin("task")?;
        let n = model.dims().0;
        ffi::same_states(n_states, n)?;
        if x0.is_null() {
            return Err(ffi::null("x0"));
        }
        if xf.is_null() {
            return Err(ffi::null("xf"));
        }
        let (a, f) = b.task()?;
        // SAFETY: forwarded contract: `n_states` writable doubles.
        let x0 = unsafe { ffi::slice_mut(x0, n, "x0") }?;
        // SAFETY: as above, not overlapping `x0`.
        let xf = unsafe { ffi::slice_mut(xf, n, "xf") }?;
        x0.copy_from_slice(&a[..n]);
        xf.copy_from_slice(&f[..n]);
        Ok(())
    })
}

/// Hands out a built-in model's default cold-start guess for its task with
/// its current parameters (one the verified solve takes to the optimum;
/// the acrobot's is the paper's 13-interval guess at `u_max = 3`),
/// evaluated with the model's bounds: a new handle, to be freed with
/// [`crate::mintime_schedule_free`]. `MINTIME_STATUS_UNSUPPORTED` for a
/// user plant.
///
/// # Safety
///
/// `model` is NULL or live; `out` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn mintime_model_default_guess(
    model: *const mintime_model,
    out: *mut *mut mintime_schedule,
) -> mintime_status {
    ffi::boundary("mintime_model_default_guess", || {
        // SAFETY: forwarded contract.
        let model = unsafe { ffi::borrow(model, "model") }?;
        let out = ffi::out(out, "out")?;
        let b = model.builtin("default guess")?;
        let guess = b.model.guess(b.values())?;
        out.write(ffi::into_handle(ScheduleData::with_bounds(
            guess,
            model.bounds()?,
        )));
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
