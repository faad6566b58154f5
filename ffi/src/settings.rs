//! Settings of the solver (eq. 8's strategy and gains, tolerances) and of
//! the learners (eq. 12's gains, convergence test).
//!
//! A settings handle starts at the core's defaults (the Newton strategy).
//! Each setter validates the whole set and leaves it unchanged on failure
//! (`MINTIME_STATUS_INVALID_SETTINGS`). Functions taking a settings
//! pointer accept NULL for the defaults.

use std::time::Duration;

use mintime_core::learn::LearnSettings;
use mintime_core::solver::{Settings, Strategy};

use crate::error::mintime_status;
use crate::ffi::{self, Opaque, Result};

/// How the solver steps (values fixed).
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum mintime_strategy {
    /// Feasibility step plus a line-searched Newton step in the null space
    /// (the default; tens of iterations).
    Newton = 0,
    /// The paper's eq. (8) with fixed gains `k_r`, `k_n`.
    Paper = 1,
}

/// Solver and learner settings.
pub struct mintime_settings {
    _private: [u8; 0],
}

/// The value behind a `mintime_settings`: the core's settings and the
/// ABI's own deadline.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct SettingsData {
    pub learn: LearnSettings,
    /// The wall time one call on a user plant may take
    /// ([`mintime_settings_set_deadline`]).
    pub deadline: Option<Duration>,
}

impl Opaque for mintime_settings {
    type Inner = SettingsData;
}

/// The settings behind an optional pointer: NULL gives the defaults.
///
/// # Safety
///
/// `settings` is NULL or a live handle.
pub(crate) unsafe fn or_default(settings: *const mintime_settings) -> SettingsData {
    // SAFETY: NULL or live (contract).
    match unsafe { ffi::borrow(settings, "settings") } {
        Ok(s) => *s,
        Err(_) => SettingsData::default(),
    }
}

/// Makes settings at the defaults: Newton strategy, integrator tolerances
/// `1e-11`, feasibility `1e-11`, optimality `1e-8`, 200 iterations, 3
/// Pontryagin restarts, learning gains `k_r = 0.05`, `k_n = 0.0125`,
/// learning tolerances `1e-9` (terminal) and `1e-7` (step).
///
/// # Safety
///
/// `out` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn mintime_settings_new(out: *mut *mut mintime_settings) -> mintime_status {
    ffi::boundary("mintime_settings_new", || {
        let out = ffi::out(out, "out")?;
        out.write(ffi::into_handle(SettingsData::default()));
        Ok(())
    })
}

/// Frees settings; NULL is a no-op.
///
/// # Safety
///
/// `settings` is NULL or a live handle, not used afterwards.
#[no_mangle]
pub unsafe extern "C" fn mintime_settings_free(settings: *mut mintime_settings) {
    // SAFETY: forwarded contract.
    ffi::boundary_void(|| unsafe { ffi::free(settings) });
}

/// Applies `change` to a copy, validates it, and commits.
///
/// # Safety
///
/// `settings` is NULL or live and not in use elsewhere.
unsafe fn update(
    function: &'static str,
    settings: *mut mintime_settings,
    change: impl FnOnce(&mut LearnSettings) -> Result<()>,
) -> mintime_status {
    ffi::boundary(function, || {
        // SAFETY: forwarded contract.
        let settings = unsafe { ffi::borrow_mut(settings, "settings") }?;
        let mut copy = settings.learn;
        change(&mut copy)?;
        copy.validate()?;
        settings.learn = copy;
        Ok(())
    })
}

/// Chooses the strategy (`MINTIME_STRATEGY_NEWTON` or
/// `MINTIME_STRATEGY_PAPER`). It also resets the iteration limit to the
/// strategy's default (200 for Newton, 20000 for the paper's gains): set
/// the limit afterwards. The paper strategy uses the gains of
/// [`mintime_settings_set_gains`].
///
/// # Safety
///
/// `settings` is NULL or live and not in use elsewhere.
#[no_mangle]
pub unsafe extern "C" fn mintime_settings_set_strategy(
    settings: *mut mintime_settings,
    strategy: u32,
) -> mintime_status {
    // SAFETY: forwarded contract.
    unsafe {
        update("mintime_settings_set_strategy", settings, |s| {
            let (k_r, k_n) = s.gains;
            match strategy {
                x if x == mintime_strategy::Newton as u32 => {
                    s.solver.strategy = Strategy::Newton;
                    s.solver.max_iterations = Settings::default().max_iterations;
                }
                x if x == mintime_strategy::Paper as u32 => {
                    s.solver.strategy = Strategy::Paper { k_r, k_n };
                    s.solver.max_iterations = Settings::paper().max_iterations;
                }
                other => return Err(ffi::invalid(format!("unknown strategy {other}"))),
            }
            Ok(())
        })
    }
}

/// Sets the gains `1 ≥ k_r ≥ k_n > 0` of eq. (8) (used by the paper
/// strategy) and of eq. (12) (used by the paper learner).
///
/// # Safety
///
/// `settings` is NULL or live and not in use elsewhere.
#[no_mangle]
pub unsafe extern "C" fn mintime_settings_set_gains(
    settings: *mut mintime_settings,
    k_r: f64,
    k_n: f64,
) -> mintime_status {
    // SAFETY: forwarded contract.
    unsafe {
        update("mintime_settings_set_gains", settings, |s| {
            ffi::finite_args(&[("k_r", k_r), ("k_n", k_n)])?;
            s.gains = (k_r, k_n);
            if let Strategy::Paper { .. } = s.solver.strategy {
                s.solver.strategy = Strategy::Paper { k_r, k_n };
            }
            Ok(())
        })
    }
}

/// Sets the integrator's relative and absolute tolerances (positive).
///
/// # Safety
///
/// `settings` is NULL or live and not in use elsewhere.
#[no_mangle]
pub unsafe extern "C" fn mintime_settings_set_integrator_tolerances(
    settings: *mut mintime_settings,
    rtol: f64,
    atol: f64,
) -> mintime_status {
    // SAFETY: forwarded contract.
    unsafe {
        update(
            "mintime_settings_set_integrator_tolerances",
            settings,
            |s| {
                ffi::finite_args(&[("rtol", rtol), ("atol", atol)])?;
                s.solver.tolerances.rtol = rtol;
                s.solver.tolerances.atol = atol;
                Ok(())
            },
        )
    }
}

/// Sets the solver's convergence test: `‖e‖∞ ≤ feasibility_tol` and
/// `‖(I − A⁺A)∇w‖∞ ≤ optimality_tol` (positive).
///
/// # Safety
///
/// `settings` is NULL or live and not in use elsewhere.
#[no_mangle]
pub unsafe extern "C" fn mintime_settings_set_solver_tolerances(
    settings: *mut mintime_settings,
    feasibility_tol: f64,
    optimality_tol: f64,
) -> mintime_status {
    // SAFETY: forwarded contract.
    unsafe {
        update("mintime_settings_set_solver_tolerances", settings, |s| {
            ffi::finite_args(&[
                ("feasibility_tol", feasibility_tol),
                ("optimality_tol", optimality_tol),
            ])?;
            s.solver.feasibility_tol = feasibility_tol;
            s.solver.optimality_tol = optimality_tol;
            Ok(())
        })
    }
}

/// Sets the solver's iteration limit (`> 0`).
///
/// # Safety
///
/// `settings` is NULL or live and not in use elsewhere.
#[no_mangle]
pub unsafe extern "C" fn mintime_settings_set_max_iterations(
    settings: *mut mintime_settings,
    max_iterations: usize,
) -> mintime_status {
    // SAFETY: forwarded contract.
    unsafe {
        update("mintime_settings_set_max_iterations", settings, |s| {
            s.solver.max_iterations = max_iterations;
            Ok(())
        })
    }
}

/// Sets how many times [`crate::mintime_solve_verified`] restarts from the
/// schedule of Pontryagin's principle (6) when the check fails.
///
/// # Safety
///
/// `settings` is NULL or live and not in use elsewhere.
#[no_mangle]
pub unsafe extern "C" fn mintime_settings_set_pmp_restarts(
    settings: *mut mintime_settings,
    restarts: usize,
) -> mintime_status {
    // SAFETY: forwarded contract.
    unsafe {
        update("mintime_settings_set_pmp_restarts", settings, |s| {
            s.solver.pmp_restarts = restarts;
            Ok(())
        })
    }
}

/// Sets the learners' convergence test: measured `‖x_m(tf) − xf‖∞ ≤
/// terminal_tol` and step `≤ step_tol` (positive).
///
/// # Safety
///
/// `settings` is NULL or live and not in use elsewhere.
#[no_mangle]
pub unsafe extern "C" fn mintime_settings_set_learn_tolerances(
    settings: *mut mintime_settings,
    terminal_tol: f64,
    step_tol: f64,
) -> mintime_status {
    // SAFETY: forwarded contract.
    unsafe {
        update("mintime_settings_set_learn_tolerances", settings, |s| {
            ffi::finite_args(&[("terminal_tol", terminal_tol), ("step_tol", step_tol)])?;
            s.terminal_tol = terminal_tol;
            s.step_tol = step_tol;
            Ok(())
        })
    }
}

/// Sets a deadline of `seconds` of wall time on every call that takes
/// these settings and runs a user plant's callbacks
/// ([`crate::mintime_solve`], [`crate::mintime_solve_verified`],
/// [`crate::mintime_check`], [`crate::mintime_learner_new`],
/// [`crate::mintime_learner_record`]): each callback's return checks it,
/// and past it the call returns `MINTIME_STATUS_CANCELLED` and changes
/// nothing, so a call ends within the deadline plus one callback's time.
/// `0` removes the deadline (the default). A callback can also stop the
/// call itself by returning `MINTIME_CALLBACK_STOP`. Built-in models run
/// no callbacks: their calls are bounded by the solver's integrator step
/// budget instead.
///
/// # Safety
///
/// `settings` is NULL or live and not in use elsewhere.
#[no_mangle]
pub unsafe extern "C" fn mintime_settings_set_deadline(
    settings: *mut mintime_settings,
    seconds: f64,
) -> mintime_status {
    ffi::boundary("mintime_settings_set_deadline", || {
        // SAFETY: forwarded contract.
        let settings = unsafe { ffi::borrow_mut(settings, "settings") }?;
        ffi::finite_args(&[("seconds", seconds)])?;
        settings.deadline = match seconds {
            0.0 => None,
            s if s > 0.0 => Some(Duration::try_from_secs_f64(s).map_err(|_| {
                ffi::invalid(format!(
                    "a deadline of {s} s is beyond what a duration holds"
                ))
            })?),
            s => return Err(ffi::invalid(format!("a deadline must be ≥ 0 s, got {s}"))),
        };
        Ok(())
    })
}
