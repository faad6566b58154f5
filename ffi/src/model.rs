//! Models: the core registry's built-in models by name (the acrobot, the
//! double integrator, the cart-pole, …) with their parameter tables, and a
//! user's own plant `ẋ = f(x) + G(x) u` (paper eq. 1) given through C
//! callbacks.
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
//! `MINTIME_STATUS_NON_FINITE`.

use std::ffi::{c_char, c_int, c_void, CString};
use std::sync::OnceLock;

use mintime_core::registry::{self, AnyModel, Family, MAX_PARAMETERS};
use mintime_core::{ControlAffine, Error};
use nalgebra::{SMatrix, SVector};

use crate::error::mintime_status;
use crate::ffi::{self, Failure, Opaque, Result};
use crate::schedule::{mintime_schedule, ScheduleData};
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

/// A plant model: a built-in model or a user plant.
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
#[derive(Clone, Copy, Debug)]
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
    ) -> V::Out
    where
        M: Family<N, R, P> + 'static,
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
        Model::User(plant) => dispatch!(*plant, visitor; 1, 2, 3, 4, 5, 6, 7, 8),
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

/// Sets a built-in model's parameter by its table name
/// ([`mintime_model_param_info`]; the acrobot's are `m1 m2 l1 l2 lc1 lc2
/// i1 i2 g u_max`). The value must be finite
/// (`MINTIME_STATUS_NON_FINITE`), within the table's bounds, and the whole
/// set must pass the model's own checks (`MINTIME_STATUS_INVALID_PARAMETER`,
/// `_SINGULAR_MASS_MATRIX`); an unknown name is
/// `MINTIME_STATUS_UNKNOWN_PARAMETER`. On failure the model is unchanged.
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
        let Model::Builtin(b) = model else {
            return Err(Failure::new(
                mintime_status::Unsupported,
                "a user plant has no named parameters",
            ));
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

/// Reads a built-in model's parameter by its table name.
/// `MINTIME_STATUS_UNKNOWN_PARAMETER` for a name not in the table,
/// `MINTIME_STATUS_UNSUPPORTED` for a user plant.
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
        let b = model.builtin("named parameters")?;
        let k = parameter_index(b, name)?;
        value.write(b.values()[k]);
        Ok(())
    })
}

/// Writes the number of parameters of the model's table (at most
/// `MINTIME_MAX_PARAMETERS`); 0 for a user plant.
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
            Model::User(_) => 0,
        });
        Ok(())
    })
}

/// Describes parameter `index` (`< mintime_model_param_count`) of a
/// built-in model's table: its name (as [`mintime_model_set_param`] takes
/// it) and SI unit (`kg`, `m`, `kg m²`, `N m`, `1` for none; UTF-8), static
/// NUL-terminated strings never to be freed, and the accepted range
/// `[lower, upper]` and the nominal value. An index out of range is
/// `MINTIME_STATUS_INVALID_ARGUMENT`, a user plant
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
        let b = model.builtin("parameter table")?;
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
