//! The C ABI called from Rust, as a C program calls it: the learning loop
//! against the core, user plants through callbacks, the dimension menu,
//! fixed status values, and the failure paths that need no C compiler.

mod common;

use std::cell::Cell;
use std::ffi::{c_int, c_void, CStr, CString};
use std::ptr::{null, null_mut};

use common::{rust_learned_tf, Kind};
use mintime::*;

fn ok(status: mintime_status) {
    assert_eq!(status, mintime_status::Ok, "{}", last_error());
}

fn last_error() -> String {
    let mut buf = [0 as std::ffi::c_char; 512];
    let mut len = 0;
    // SAFETY: `buf` holds 512 bytes, `len` is writable.
    unsafe { mintime_last_error(buf.as_mut_ptr(), buf.len(), &mut len) };
    // SAFETY: the library wrote a NUL-terminated string.
    unsafe { CStr::from_ptr(buf.as_ptr()) }
        .to_string_lossy()
        .into_owned()
}

const X0: [f64; 4] = [0.0; 4];
const XF: [f64; 4] = [std::f64::consts::PI, 0.0, 0.0, 0.0];

/// Runs the learner's next schedule on `plant` as trial `trial`: the
/// samples in `times` and `states`, their number returned.
///
/// # Safety
/// `learner` and `plant` are live handles.
unsafe fn run_next_trial(
    learner: *mut mintime_learner,
    plant: *mut mintime_plant,
    trial: usize,
    times: &mut [f64],
    states: &mut [f64],
) -> usize {
    let mut s = null_mut();
    let mut samples = 0;
    // SAFETY: the caller's handles; the buffers are live slices.
    unsafe {
        ok(mintime_learner_next_schedule(learner, &mut s));
        ok(mintime_plant_run(
            plant,
            trial,
            s,
            times.as_mut_ptr(),
            states.as_mut_ptr(),
            times.len(),
            &mut samples,
        ));
        mintime_schedule_free(s);
    }
    samples
}

/// The learning loop through the ABI with the built-in plant.
fn abi_learned_tf(kind: u32, limit: usize) -> (f64, usize) {
    let mut guess = [0.0; MINTIME_MAX_INTERVALS];
    let mut n = 0;
    let (mut model, mut actual, mut initial, mut learner, mut plant) =
        (null_mut(), null_mut(), null_mut(), null_mut(), null_mut());
    let mut times = vec![0.0; MINTIME_MAX_SAMPLES];
    let mut states = vec![0.0; 4 * MINTIME_MAX_SAMPLES];
    // SAFETY: every pointer is a live local or a handle made here.
    unsafe {
        ok(mintime_model_new_acrobot(&mut model));
        ok(mintime_model_new_acrobot(&mut actual));
        ok(mintime_model_set_param(actual, c"m1".as_ptr(), 1.4));
        ok(mintime_model_set_param(actual, c"m2".as_ptr(), 1.4));
        ok(mintime_acrobot_initial_guess(
            guess.as_mut_ptr(),
            guess.len(),
            &mut n,
        ));
        ok(mintime_schedule_new(guess.as_ptr(), &n, 1, &mut initial));
        ok(mintime_learner_new(
            model,
            X0.as_ptr(),
            XF.as_ptr(),
            4,
            initial,
            kind,
            null(),
            &mut learner,
        ));
        ok(mintime_plant_new_simulated(
            actual,
            X0.as_ptr(),
            4,
            0.01,
            0.0,
            11,
            &mut plant,
        ));
        let mut result = None;
        for trial in 0..limit {
            let samples = run_next_trial(learner, plant, trial, &mut times, &mut states);
            let mut outcome = std::mem::MaybeUninit::<mintime_trial_outcome>::uninit();
            ok(mintime_learner_record(
                learner,
                times.as_ptr(),
                samples,
                states.as_ptr(),
                4 * samples,
                outcome.as_mut_ptr(),
            ));
            let outcome = outcome.assume_init();
            // The plant differs from the model in parameter values only.
            if kind == mintime_learner_kind::Exact as u32 {
                assert_eq!(outcome.model_fit, mintime_model_fit::Consistent);
                assert!(outcome.fit_ratio.is_finite() && outcome.fit_ratio < 1.0);
            } else {
                assert_eq!(outcome.model_fit, mintime_model_fit::NotTested);
            }
            assert!(!outcome.held);
            if outcome.converged {
                let mut s = null_mut();
                ok(mintime_learner_next_schedule(learner, &mut s));
                let mut tf = 0.0;
                ok(mintime_schedule_tf(s, &mut tf));
                mintime_schedule_free(s);
                result = Some((tf, trial + 1));
                break;
            }
        }
        mintime_plant_free(plant);
        mintime_learner_free(learner);
        mintime_schedule_free(initial);
        mintime_model_free(actual);
        mintime_model_free(model);
        result.expect("the ABI learner did not converge")
    }
}

#[test]
fn paper_learner_through_the_abi_matches_the_core() {
    let (abi, abi_trials) = abi_learned_tf(mintime_learner_kind::Paper as u32, 5000);
    let (rust, rust_trials) = rust_learned_tf(Kind::Paper);
    println!("paper learner: ABI {abi:.17} ({abi_trials} trials), core {rust:.17} ({rust_trials} trials)");
    assert!((abi - rust).abs() <= 1e-9, "{abi} vs {rust}");
    assert_eq!(abi_trials, rust_trials);
    assert!((abi - 7.5930).abs() / 7.5930 < 2e-3, "{abi}");
}

#[test]
fn exact_learner_through_the_abi_matches_the_core() {
    let (abi, abi_trials) = abi_learned_tf(mintime_learner_kind::Exact as u32, 30);
    let (rust, rust_trials) = rust_learned_tf(Kind::Exact);
    println!("exact learner: ABI {abi:.17} ({abi_trials} trials), core {rust:.17} ({rust_trials} trials)");
    assert!((abi - rust).abs() <= 1e-9, "{abi} vs {rust}");
    assert_eq!(abi_trials, rust_trials);
    assert!((abi - 7.5512).abs() < 1e-3, "{abi}");
}

// ---- built-in models ----------------------------------------------------------

use mintime_core::registry::{self, AnyModel};

/// A built-in model's handle by name.
fn builtin(name: &str) -> *mut mintime_model {
    let name = CString::new(name).unwrap();
    let mut model = null_mut();
    // SAFETY: a NUL-terminated string and a writable local.
    ok(unsafe { mintime_model_new_builtin(name.as_ptr(), &mut model) });
    model
}

fn get_param(model: *const mintime_model, name: &str) -> f64 {
    let name = CString::new(name).unwrap();
    let mut v = f64::NAN;
    // SAFETY: a live handle, a NUL-terminated string, a writable local.
    ok(unsafe { mintime_model_get_param(model, name.as_ptr(), &mut v) });
    v
}

fn set_param(model: *mut mintime_model, name: &str, value: f64) -> mintime_status {
    let name = CString::new(name).unwrap();
    // SAFETY: a live handle and a NUL-terminated string.
    unsafe { mintime_model_set_param(model, name.as_ptr(), value) }
}

/// The ABI's figures of one model's default experiment.
struct BuiltinRun {
    trials: usize,
    converged: bool,
    tf: f64,
    terminal_error: f64,
    optimality: mintime_optimality,
}

/// The exact learner through the ABI on `name`'s default experiment: the
/// model nominal, the simulated plant with the documented mismatch set
/// through `mintime_model_set_param` (100 Hz, no noise).
fn abi_builtin_learn(any: &dyn AnyModel, limit: usize) -> BuiltinRun {
    abi_learn(any, &|| builtin(any.name()), limit)
}

/// [`abi_builtin_learn`] on the handles `make` gives (a built-in's, a model
/// file's).
fn abi_learn(
    any: &dyn AnyModel,
    make: &dyn Fn() -> *mut mintime_model,
    limit: usize,
) -> BuiltinRun {
    let model = make();
    let actual = make();
    for (p, v) in any.plant_mismatch() {
        ok(set_param(actual, p, *v));
        assert_eq!(get_param(actual, p), *v);
    }
    let (mut n, mut r) = (0, 0);
    let (mut guess, mut learner, mut plant) = (null_mut(), null_mut(), null_mut());
    // SAFETY: live locals and handles made here.
    unsafe {
        ok(mintime_model_dims(model, &mut n, &mut r));
        let (mut x0, mut xf) = (vec![f64::NAN; n], vec![f64::NAN; n]);
        ok(mintime_model_task(
            model,
            x0.as_mut_ptr(),
            xf.as_mut_ptr(),
            n,
        ));
        let (rx0, rxf) = any.task(&any.values_with(&[]).unwrap()).unwrap();
        assert_eq!((&x0[..], &xf[..]), (&rx0[..], &rxf[..]), "{}", any.name());
        ok(mintime_model_default_guess(model, &mut guess));
        let (mut inputs, mut intervals) = (0, 0);
        ok(mintime_schedule_dims(guess, &mut inputs, &mut intervals));
        assert_eq!(inputs, r, "{}", any.name());
        assert!(intervals >= r, "{}", any.name());
        ok(mintime_learner_new(
            model,
            x0.as_ptr(),
            xf.as_ptr(),
            n,
            guess,
            mintime_learner_kind::Exact as u32,
            null(),
            &mut learner,
        ));
        ok(mintime_plant_new_simulated(
            actual,
            x0.as_ptr(),
            n,
            0.01,
            0.0,
            1,
            &mut plant,
        ));
        let mut times = vec![0.0; MINTIME_MAX_SAMPLES];
        let mut states = vec![0.0; n * MINTIME_MAX_SAMPLES];
        let mut last = None;
        for trial in 0..limit {
            let samples = run_next_trial(learner, plant, trial, &mut times, &mut states);
            let mut outcome = std::mem::MaybeUninit::<mintime_trial_outcome>::uninit();
            ok(mintime_learner_record(
                learner,
                times.as_ptr(),
                samples,
                states.as_ptr(),
                n * samples,
                outcome.as_mut_ptr(),
            ));
            let outcome = outcome.assume_init();
            last = Some(outcome);
            if outcome.converged {
                break;
            }
        }
        let last = last.unwrap();
        let mut s = null_mut();
        ok(mintime_learner_next_schedule(learner, &mut s));
        let mut tf = 0.0;
        ok(mintime_schedule_tf(s, &mut tf));
        mintime_schedule_free(s);
        let (mut trials, mut converged) = (0, false);
        ok(mintime_learner_progress(
            learner,
            &mut trials,
            &mut converged,
        ));
        mintime_plant_free(plant);
        mintime_learner_free(learner);
        mintime_schedule_free(guess);
        mintime_model_free(actual);
        mintime_model_free(model);
        BuiltinRun {
            trials,
            converged,
            tf,
            terminal_error: last.terminal_error,
            optimality: last.optimality,
        }
    }
}

/// A model file's handle from its text.
fn from_text(text: &str) -> Result<*mut mintime_model, (mintime_status, String)> {
    let text = CString::new(text).unwrap();
    let mut model = null_mut();
    // SAFETY: a NUL-terminated string and a writable local.
    match unsafe { mintime_model_from_text(text.as_ptr(), &mut model) } {
        mintime_status::Ok => Ok(model),
        status => Err((status, last_error())),
    }
}

#[test]
fn a_model_file_behaves_as_the_builtin_it_describes() {
    for any in registry::MODELS {
        let path = format!(
            "{}/../models/{}.toml",
            env!("CARGO_MANIFEST_DIR"),
            any.name()
        );
        let text = std::fs::read_to_string(&path).unwrap();
        let file = abi_learn(*any, &|| from_text(&text).unwrap(), 10);
        let compiled = abi_builtin_learn(*any, 10);
        assert!(file.converged && compiled.converged, "{}", any.name());
        assert_eq!(file.trials, compiled.trials, "{}", any.name());
        assert!(
            (file.tf - compiled.tf).abs() <= 1e-9,
            "{}: {} vs {}",
            any.name(),
            file.tf,
            compiled.tf
        );
        assert_eq!(file.optimality, compiled.optimality, "{}", any.name());
        // Parameters by name, checked against the file's table.
        let model = from_text(&text).unwrap();
        let first = any.parameters()[0];
        assert_eq!(get_param(model, first.name), first.nominal);
        assert_eq!(
            set_param(model, "no_such_parameter", 1.0),
            mintime_status::UnknownParameter
        );
        // SAFETY: a handle made here.
        unsafe { mintime_model_free(model) };
    }
    // From a file too, by path.
    let path = CString::new(format!(
        "{}/../models/acrobot.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let mut model = null_mut();
    // SAFETY: a NUL-terminated string and a writable local.
    ok(unsafe { mintime_model_from_file(path.as_ptr(), &mut model) });
    assert_eq!(get_param(model, "m1"), 1.0);
    // SAFETY: a handle made here.
    unsafe { mintime_model_free(model) };
}

#[test]
fn a_broken_model_file_is_invalid_argument_with_its_location() {
    let (status, message) =
        from_text("format = 1\nname = \"x\"\nstates = [{ name = \"x\" }]\n").unwrap_err();
    assert_eq!(status, mintime_status::InvalidArgument);
    assert!(
        message.contains("<text>:1:1: missing field `inputs`"),
        "{message}"
    );
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../models/harmonic-oscillator.toml"
    ))
    .unwrap()
    .replace("\"-k*x1\"", "\"-abs(x1)\"");
    let (status, message) = from_text(&text).unwrap_err();
    assert_eq!(status, mintime_status::InvalidArgument);
    assert!(message.contains("abs is not smooth"), "{message}");
    // NULL text or out pointer.
    let mut model = null_mut();
    // SAFETY: NULL is allowed and refused.
    assert_eq!(
        unsafe { mintime_model_from_text(null(), &mut model) },
        mintime_status::NullArgument
    );
    let text = CString::new("format = 1").unwrap();
    // SAFETY: NULL out is allowed and refused.
    assert_eq!(
        unsafe { mintime_model_from_text(text.as_ptr(), null_mut()) },
        mintime_status::NullArgument
    );
}

/// The plant's own optimum: the registry's verified solve on the plant's
/// values from its default guess (the reference), and the same solve
/// through the ABI (`mintime_solve_verified` on the plant's handle, the
/// fixed-dimension path).
fn plant_optimum(any: &dyn AnyModel) -> (f64, f64) {
    let values = any.plant_values().unwrap();
    let (x0, xf) = any.task(&values).unwrap();
    let reference = any
        .solve_verified(
            &values,
            &x0,
            &xf,
            &any.guess(&values).unwrap(),
            &mintime_core::solver::Settings::default(),
        )
        .unwrap();
    assert!(reference.verified, "{}", any.name());
    let actual = builtin(any.name());
    for (p, v) in any.plant_mismatch() {
        ok(set_param(actual, p, *v));
    }
    let (mut guess, mut sol) = (null_mut(), null_mut());
    // SAFETY: live locals and handles made here.
    let abi = unsafe {
        ok(mintime_model_default_guess(actual, &mut guess));
        ok(mintime_solve_verified(
            actual,
            x0.as_ptr(),
            xf.as_ptr(),
            x0.len(),
            guess,
            null(),
            &mut sol,
        ));
        let mut pmp = std::mem::MaybeUninit::<mintime_pmp_summary>::uninit();
        ok(mintime_solution_get_pmp(sol, pmp.as_mut_ptr()));
        assert!(pmp.assume_init().verified, "{}", any.name());
        let mut summary = std::mem::MaybeUninit::<mintime_solution_summary>::uninit();
        ok(mintime_solution_get_summary(sol, summary.as_mut_ptr()));
        mintime_solution_free(sol);
        mintime_schedule_free(guess);
        mintime_model_free(actual);
        summary.assume_init().tf
    };
    (reference.schedule.tf(), abi)
}

#[test]
fn the_exact_learner_reaches_every_builtin_plants_own_optimum_through_the_abi() {
    assert_eq!(mintime_builtin_count(), registry::MODELS.len());
    for index in 0..mintime_builtin_count() {
        // SAFETY: a static NUL-terminated string for an index in range.
        let name = unsafe { CStr::from_ptr(mintime_builtin_name(index)) };
        let any = registry::find(name.to_str().unwrap()).expect("a registry name");
        assert_eq!(any.name(), registry::MODELS[index].name());
        let (reference, abi_solve) = plant_optimum(any);
        let run = abi_builtin_learn(any, 10);
        let error = 100.0 * (run.tf - reference) / reference;
        eprintln!(
            "{}: {} trials, tf {:.12} (reference {:.12}, ABI solve {:.12}), {error:+.2e} %, terminal {:.1e}, {:?}",
            any.name(),
            run.trials,
            run.tf,
            reference,
            abi_solve,
            run.terminal_error,
            run.optimality
        );
        assert!(
            (abi_solve - reference).abs() <= 1e-9 * reference,
            "{}: ABI solve {abi_solve} vs {reference}",
            any.name()
        );
        assert!(
            run.converged && run.trials <= 10,
            "{}: not converged in 10 trials",
            any.name()
        );
        assert!(
            run.terminal_error <= 1e-9,
            "{}: terminal error {}",
            any.name(),
            run.terminal_error
        );
        assert!(error.abs() <= 0.05, "{}: {error} %", any.name());
        assert_eq!(
            run.optimality,
            mintime_optimality::Stationary,
            "{}",
            any.name()
        );
    }
    // Past the end: NULL.
    assert!(mintime_builtin_name(mintime_builtin_count()).is_null());
}

#[test]
fn every_builtin_models_table_is_readable_and_settable_through_the_abi() {
    for any in registry::MODELS {
        let model = builtin(any.name());
        let table = any.parameters();
        let mut count = 0;
        // SAFETY: live locals and handles made here.
        unsafe {
            ok(mintime_model_param_count(model, &mut count));
            assert_eq!(count, table.len(), "{}", any.name());
            for (i, p) in table.iter().enumerate() {
                let (mut name, mut unit) = (null(), null());
                let (mut lower, mut upper, mut nominal) = (0.0, 0.0, 0.0);
                ok(mintime_model_param_info(
                    model,
                    i,
                    &mut name,
                    &mut unit,
                    &mut lower,
                    &mut upper,
                    &mut nominal,
                ));
                assert_eq!(CStr::from_ptr(name).to_str().unwrap(), p.name);
                assert_eq!(CStr::from_ptr(unit).to_str().unwrap(), p.unit);
                assert_eq!((lower, upper, nominal), (p.lower, p.upper, p.nominal));
                assert_eq!(get_param(model, p.name), p.nominal);
            }
            let (mut n, mut r) = (0, 0);
            ok(mintime_model_dims(model, &mut n, &mut r));
            assert_eq!((n, r), (any.states().len(), any.inputs()));
            mintime_model_free(model);
        }
    }
}

#[test]
fn builtin_models_refuse_bad_names_values_and_indices() {
    // SAFETY: live locals, NUL-terminated strings and handles made here.
    unsafe {
        let mut model = null_mut();
        assert_eq!(
            mintime_model_new_builtin(c"no-such-model".as_ptr(), &mut model),
            mintime_status::InvalidArgument
        );
        assert!(model.is_null());
        let message = last_error();
        for m in registry::MODELS {
            assert!(message.contains(m.name()), "{message}");
        }
        assert_eq!(
            mintime_model_new_builtin(null(), &mut model),
            mintime_status::NullArgument
        );
        assert!(model.is_null());
        assert_eq!(
            mintime_model_new_builtin(c"cart-pole".as_ptr(), null_mut()),
            mintime_status::NullArgument
        );

        let model = builtin("cart-pole");
        let any = registry::find("cart-pole").unwrap();
        let p = any.parameters()[0];
        let before = get_param(model, p.name);
        // Out of the table's bounds, either side, and not finite: refused,
        // the model unchanged.
        for (value, status) in [
            (p.upper * 2.0, mintime_status::InvalidParameter),
            (p.lower - 1.0, mintime_status::InvalidParameter),
            (f64::NAN, mintime_status::NonFinite),
            (f64::INFINITY, mintime_status::NonFinite),
        ] {
            assert_eq!(set_param(model, p.name, value), status, "{value}");
            assert_eq!(get_param(model, p.name), before);
        }
        assert!(last_error().contains("`value` is inf"), "{}", last_error());
        assert_eq!(
            set_param(model, "no-such-parameter", 1.0),
            mintime_status::UnknownParameter
        );
        assert!(last_error().contains(p.name), "{}", last_error());
        assert_eq!(
            mintime_model_set_param(model, null(), 1.0),
            mintime_status::NullArgument
        );
        // A value inside the bounds is taken.
        ok(set_param(model, p.name, before * 1.5));
        assert_eq!(get_param(model, p.name), before * 1.5);

        // Inside the table's bounds but refused by the model's own check
        // (the acrobot's link 2 without inertia: `lc2 = 0` nominal, so
        // `i2 = 0` makes the mass matrix singular): the model unchanged.
        let acrobot = builtin("acrobot");
        let st = set_param(acrobot, "i2", 0.0);
        assert!(
            st == mintime_status::SingularMassMatrix || st == mintime_status::InvalidParameter,
            "{st:?}: {}",
            last_error()
        );
        assert_eq!(get_param(acrobot, "i2"), 0.5);
        mintime_model_free(acrobot);

        // Parameter index out of range: refused, outputs untouched.
        let (mut name, mut unit) = (c"x".as_ptr(), c"y".as_ptr());
        let (mut lower, mut upper, mut nominal) = (7.0, 7.0, 7.0);
        let n = any.parameters().len();
        assert_eq!(
            mintime_model_param_info(
                model,
                n,
                &mut name,
                &mut unit,
                &mut lower,
                &mut upper,
                &mut nominal
            ),
            mintime_status::InvalidArgument
        );
        assert_eq!((lower, upper, nominal), (7.0, 7.0, 7.0));
        assert_eq!(CStr::from_ptr(name).to_str().unwrap(), "x");
        assert_eq!(
            mintime_model_param_info(
                model,
                0,
                null_mut(),
                &mut unit,
                &mut lower,
                &mut upper,
                &mut nominal
            ),
            mintime_status::NullArgument
        );

        // The task needs the model's number of states.
        let (mut x0, mut xf) = ([9.0; 8], [9.0; 8]);
        assert_eq!(
            mintime_model_task(model, x0.as_mut_ptr(), xf.as_mut_ptr(), 3),
            mintime_status::DimensionMismatch
        );
        assert_eq!(x0, [9.0; 8]);
        assert_eq!(
            mintime_model_task(model, x0.as_mut_ptr(), null_mut(), 4),
            mintime_status::NullArgument
        );
        mintime_model_free(model);

        // A user plant has no table, task or default guess.
        let code = Cell::new(0 as c_int);
        let callbacks = mintime_callbacks {
            user: (&code as *const Cell<c_int>).cast_mut().cast(),
            drift: Some(di_drift),
            input_matrix: Some(di_input),
            jacobian: Some(di_jacobian),
        };
        let mut user = null_mut();
        ok(mintime_model_new_user(
            2,
            1,
            [-1.0].as_ptr(),
            [1.0].as_ptr(),
            &callbacks,
            &mut user,
        ));
        let mut count = 99;
        ok(mintime_model_param_count(user, &mut count));
        assert_eq!(count, 0);
        assert_eq!(
            mintime_model_param_info(
                user,
                0,
                &mut name,
                &mut unit,
                &mut lower,
                &mut upper,
                &mut nominal
            ),
            mintime_status::Unsupported
        );
        assert_eq!(
            mintime_model_task(user, x0.as_mut_ptr(), xf.as_mut_ptr(), 2),
            mintime_status::Unsupported
        );
        let mut guess = null_mut();
        assert_eq!(
            mintime_model_default_guess(user, &mut guess),
            mintime_status::Unsupported
        );
        assert!(guess.is_null());
        assert_eq!(set_param(user, "m1", 1.0), mintime_status::Unsupported);
        mintime_model_free(user);
    }
}

// ---- user plants ------------------------------------------------------------

extern "C" fn di_drift(_: *mut c_void, x: *const f64, xdot: *mut f64) -> c_int {
    // SAFETY: the library passes N = 2 readable and writable values.
    unsafe {
        *xdot = *x.add(1);
        *xdot.add(1) = 0.0;
    }
    0
}

extern "C" fn di_input(_: *mut c_void, _: *const f64, g: *mut f64) -> c_int {
    // SAFETY: N × R = 2 writable values.
    unsafe {
        *g = 0.0;
        *g.add(1) = 1.0;
    }
    0
}

extern "C" fn di_jacobian(user: *mut c_void, _: *const f64, _: *const f64, jac: *mut f64) -> c_int {
    // SAFETY: `user` is the test's `Cell<c_int>`, N × N = 4 writable values.
    unsafe {
        let code = (*(user as *const Cell<c_int>)).get();
        if code != 0 {
            return code;
        }
        // Row-major: jac[i * N + k] = ∂(f + G u)_i / ∂x_k.
        for (i, v) in [0.0, 1.0, 0.0, 0.0].into_iter().enumerate() {
            *jac.add(i) = v;
        }
    }
    0
}

#[test]
fn a_double_integrator_through_callbacks_has_the_closed_form_minimum_time() {
    let code = Cell::new(0 as c_int);
    let callbacks = mintime_callbacks {
        user: (&code as *const Cell<c_int>).cast_mut().cast(),
        drift: Some(di_drift),
        input_matrix: Some(di_input),
        jacobian: Some(di_jacobian),
    };
    let (x0, xf) = ([1.0, 0.0], [0.0, 0.0]);
    let (mut model, mut initial, mut sol, mut sched) =
        (null_mut(), null_mut(), null_mut(), null_mut());
    // SAFETY: live locals and handles made here; `code` outlives the model.
    unsafe {
        ok(mintime_model_new_user(
            2,
            1,
            [-1.0].as_ptr(),
            [1.0].as_ptr(),
            &callbacks,
            &mut model,
        ));
        ok(mintime_schedule_new(
            [-0.5, 0.5].as_ptr(),
            [2].as_ptr(),
            1,
            &mut initial,
        ));
        ok(mintime_solve_verified(
            model,
            x0.as_ptr(),
            xf.as_ptr(),
            2,
            initial,
            null(),
            &mut sol,
        ));
        let mut summary = std::mem::MaybeUninit::<mintime_solution_summary>::uninit();
        ok(mintime_solution_get_summary(sol, summary.as_mut_ptr()));
        let summary = summary.assume_init();
        let mut pmp = std::mem::MaybeUninit::<mintime_pmp_summary>::uninit();
        ok(mintime_solution_get_pmp(sol, pmp.as_mut_ptr()));
        let pmp = pmp.assume_init();
        ok(mintime_solution_schedule(sol, &mut sched));
        let mut dt = [0.0; 4];
        let mut n = 0;
        ok(mintime_schedule_signed(
            sched,
            0,
            dt.as_mut_ptr(),
            dt.len(),
            &mut n,
        ));
        assert_eq!(summary.outcome, mintime_outcome::Converged);
        assert!((summary.tf - 2.0).abs() < 1e-6, "{}", summary.tf);
        assert_eq!(n, 2);
        assert!(
            (dt[0] + 1.0).abs() < 1e-6 && (dt[1] - 1.0).abs() < 1e-6,
            "{dt:?}"
        );
        assert!(pmp.verified && pmp.hamiltonian_max < 1e-6);
        // λ(0) = ∂tf*/∂x(0): from (1, 0), tf* = 2√x1 on the switching branch.
        assert!(
            (pmp.lambda0[0] - 1.0).abs() < 1e-6 && (pmp.lambda0[1] - 1.0).abs() < 1e-6,
            "{:?}",
            pmp.lambda0
        );

        // A failing callback is a typed error with its code; the model is
        // usable afterwards.
        code.set(5);
        let mut again = null_mut();
        let st = mintime_solve(
            model,
            x0.as_ptr(),
            xf.as_ptr(),
            2,
            initial,
            null(),
            &mut again,
        );
        assert_eq!(st, mintime_status::ModelCallback);
        assert!(again.is_null());
        assert!(last_error().contains("code 5"), "{}", last_error());
        code.set(0);
        ok(mintime_solve(
            model,
            x0.as_ptr(),
            xf.as_ptr(),
            2,
            initial,
            null(),
            &mut again,
        ));
        mintime_solution_free(again);

        mintime_schedule_free(sched);
        mintime_solution_free(sol);
        mintime_schedule_free(initial);
        mintime_model_free(model);
    }
}

extern "C" fn zero_drift(user: *mut c_void, _: *const f64, xdot: *mut f64) -> c_int {
    // SAFETY: `user` is the state count; N values writable.
    unsafe {
        let n = *(user as *const usize);
        for i in 0..n {
            *xdot.add(i) = 0.0;
        }
    }
    0
}

extern "C" fn first_row_input(user: *mut c_void, _: *const f64, g: *mut f64) -> c_int {
    // SAFETY: `user` is [n, r]; N × R values writable. Row-major: input j
    // drives state 0 with weight j + 1.
    unsafe {
        let dims = user as *const usize;
        let (n, r) = (*dims, *dims.add(1));
        for i in 0..n {
            for j in 0..r {
                *g.add(i * r + j) = if i == 0 { (j + 1) as f64 } else { 0.0 };
            }
        }
    }
    0
}

extern "C" fn zero_jacobian(
    user: *mut c_void,
    _: *const f64,
    _: *const f64,
    jac: *mut f64,
) -> c_int {
    // SAFETY: `user` is the state count; N × N values writable.
    unsafe {
        let n = *(user as *const usize);
        for i in 0..n * n {
            *jac.add(i) = 0.0;
        }
    }
    0
}

#[test]
fn every_supported_dimension_dispatches_and_others_are_refused() {
    for n in 1..=MINTIME_MAX_STATES {
        for r in 1..=MINTIME_MAX_INPUTS {
            let mut dims = [n, r];
            let callbacks = mintime_callbacks {
                user: dims.as_mut_ptr().cast(),
                drift: Some(zero_drift),
                input_matrix: Some(first_row_input),
                jacobian: Some(zero_jacobian),
            };
            let x0 = vec![0.0; n];
            let (lo, hi) = (vec![-1.0; r], vec![1.0; r]);
            let (mut model, mut sched, mut plant) = (null_mut(), null_mut(), null_mut());
            let mut times = [0.0; 16];
            let mut states = vec![0.0; 16 * n];
            let mut samples = 0;
            let (mut got_n, mut got_r) = (0, 0);
            // SAFETY: live locals and handles made here.
            unsafe {
                ok(mintime_model_new_user(
                    n,
                    r,
                    lo.as_ptr(),
                    hi.as_ptr(),
                    &callbacks,
                    &mut model,
                ));
                ok(mintime_model_dims(model, &mut got_n, &mut got_r));
                assert_eq!((got_n, got_r), (n, r));
                let dt = vec![1.0; r];
                let counts = vec![1usize; r];
                ok(mintime_schedule_new(
                    dt.as_ptr(),
                    counts.as_ptr(),
                    r,
                    &mut sched,
                ));
                ok(mintime_plant_new_simulated(
                    model,
                    x0.as_ptr(),
                    n,
                    0.1,
                    0.0,
                    1,
                    &mut plant,
                ));
                ok(mintime_plant_run(
                    plant,
                    0,
                    sched,
                    times.as_mut_ptr(),
                    states.as_mut_ptr(),
                    16,
                    &mut samples,
                ));
                mintime_plant_free(plant);
                mintime_schedule_free(sched);
                mintime_model_free(model);
            }
            assert_eq!(samples, 11, "{n} states, {r} inputs");
            // ẋ0 = Σ_j (j + 1) u_j with u = +1 for 1 s.
            let expected = (1..=r).sum::<usize>() as f64;
            assert!(
                (states[10 * n] - expected).abs() < 1e-9,
                "{n}, {r}: {}",
                states[10 * n]
            );
        }
    }
    let mut dims = [1usize, 1];
    let callbacks = mintime_callbacks {
        user: dims.as_mut_ptr().cast(),
        drift: Some(zero_drift),
        input_matrix: Some(first_row_input),
        jacobian: Some(zero_jacobian),
    };
    for (n, r) in [(0, 1), (9, 1), (1, 0), (1, 3), (usize::MAX, 1)] {
        let mut model = null_mut();
        let bounds = [-1.0, -1.0, -1.0];
        let upper = [1.0, 1.0, 1.0];
        // SAFETY: live locals.
        let st = unsafe {
            mintime_model_new_user(
                n,
                r,
                bounds.as_ptr(),
                upper.as_ptr(),
                &callbacks,
                &mut model,
            )
        };
        assert_eq!(st, mintime_status::UnsupportedDimension, "{n}, {r}");
        assert!(model.is_null());
    }
}

#[test]
fn status_values_and_names_are_fixed() {
    let expected: [(mintime_status, u32, &str); 22] = [
        (mintime_status::Ok, 0, "MINTIME_STATUS_OK"),
        (
            mintime_status::NullArgument,
            1,
            "MINTIME_STATUS_NULL_ARGUMENT",
        ),
        (
            mintime_status::InvalidArgument,
            2,
            "MINTIME_STATUS_INVALID_ARGUMENT",
        ),
        (mintime_status::NonFinite, 3, "MINTIME_STATUS_NON_FINITE"),
        (
            mintime_status::BufferTooSmall,
            4,
            "MINTIME_STATUS_BUFFER_TOO_SMALL",
        ),
        (
            mintime_status::UnsupportedDimension,
            5,
            "MINTIME_STATUS_UNSUPPORTED_DIMENSION",
        ),
        (
            mintime_status::DimensionMismatch,
            6,
            "MINTIME_STATUS_DIMENSION_MISMATCH",
        ),
        (mintime_status::Unsupported, 7, "MINTIME_STATUS_UNSUPPORTED"),
        (mintime_status::Unavailable, 8, "MINTIME_STATUS_UNAVAILABLE"),
        (
            mintime_status::UnknownParameter,
            9,
            "MINTIME_STATUS_UNKNOWN_PARAMETER",
        ),
        (
            mintime_status::InvalidParameter,
            10,
            "MINTIME_STATUS_INVALID_PARAMETER",
        ),
        (
            mintime_status::InvalidSettings,
            11,
            "MINTIME_STATUS_INVALID_SETTINGS",
        ),
        (
            mintime_status::InvalidSchedule,
            12,
            "MINTIME_STATUS_INVALID_SCHEDULE",
        ),
        (mintime_status::Capacity, 13, "MINTIME_STATUS_CAPACITY"),
        (
            mintime_status::ModelCallback,
            14,
            "MINTIME_STATUS_MODEL_CALLBACK",
        ),
        (
            mintime_status::IntegrationFailed,
            15,
            "MINTIME_STATUS_INTEGRATION_FAILED",
        ),
        (
            mintime_status::SingularMassMatrix,
            16,
            "MINTIME_STATUS_SINGULAR_MASS_MATRIX",
        ),
        (
            mintime_status::BadMeasurement,
            17,
            "MINTIME_STATUS_BAD_MEASUREMENT",
        ),
        (mintime_status::BadBounds, 18, "MINTIME_STATUS_BAD_BOUNDS"),
        (mintime_status::CoreError, 19, "MINTIME_STATUS_CORE_ERROR"),
        (mintime_status::Cancelled, 20, "MINTIME_STATUS_CANCELLED"),
        (mintime_status::Panic, 100, "MINTIME_STATUS_PANIC"),
    ];
    for (status, value, name) in expected {
        assert_eq!(status as u32, value);
        // SAFETY: the library returns a static NUL-terminated string.
        let got = unsafe { CStr::from_ptr(mintime_status_name(value)) };
        assert_eq!(got.to_str().unwrap(), name);
    }
    assert_eq!(mintime_strategy::Newton as u32, 0);
    assert_eq!(mintime_strategy::Paper as u32, 1);
    assert_eq!(mintime_learner_kind::Paper as u32, 0);
    assert_eq!(mintime_learner_kind::Exact as u32, 1);
    assert_eq!(mintime_outcome::Converged as u32, 0);
    assert_eq!(mintime_outcome::IterationLimit as u32, 1);
    assert_eq!(mintime_outcome::Stalled as u32, 2);
    assert_eq!(mintime_optimality::Stationary as u32, 0);
    assert_eq!(mintime_optimality::Collapsed as u32, 1);
    assert_eq!(mintime_optimality::Unknown as u32, 2);
    assert_eq!(MINTIME_CALLBACK_STOP, 0x5354_4F50, "'STOP'");
}

#[test]
fn out_parameters_are_written_only_on_success_and_the_error_is_per_thread() {
    let mut sched = null_mut();
    // SAFETY: live locals.
    unsafe {
        ok(mintime_schedule_new(
            [-0.5, 0.5].as_ptr(),
            [2].as_ptr(),
            1,
            &mut sched,
        ));
        let mut u = [7.0; 2];
        assert_eq!(
            mintime_schedule_input_at(sched, f64::NAN, u.as_mut_ptr(), 2),
            mintime_status::NonFinite
        );
        assert_eq!(u, [7.0; 2]);
        let mut ticks = 99u64;
        assert_eq!(
            mintime_schedule_tick_count(sched, -1.0, &mut ticks),
            mintime_status::InvalidArgument
        );
        assert_eq!(ticks, 99);
        // The last error is thread-local: another thread sees none.
        assert_eq!(mintime_last_error_status(), mintime_status::InvalidArgument);
        let other = std::thread::spawn(|| (mintime_last_error_status(), last_error()))
            .join()
            .unwrap();
        assert_eq!(other, (mintime_status::Ok, String::new()));
        // A settings handle keeps its value after a refused change.
        let mut settings = null_mut();
        ok(mintime_settings_new(&mut settings));
        ok(mintime_settings_set_strategy(
            settings,
            mintime_strategy::Paper as u32,
        ));
        assert_eq!(
            mintime_settings_set_gains(settings, 0.01, 0.5),
            mintime_status::InvalidSettings
        );
        ok(mintime_settings_set_gains(settings, 0.5, 0.25));
        mintime_settings_free(settings);
        mintime_schedule_free(sched);
    }
}

// ---- stack, version, messages -------------------------------------------------

/// Runs `f` on a thread with a 64 KiB stack (a stack overflow aborts the
/// test process, which fails the test).
fn on_64_kib_stack<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
    std::thread::Builder::new()
        .stack_size(64 * 1024)
        .spawn(f)
        .unwrap()
        .join()
        .unwrap()
}

#[test]
fn solves_and_the_exact_learning_loop_run_on_a_64_kib_thread_stack() {
    let (tf, trials) = on_64_kib_stack(|| abi_learned_tf(mintime_learner_kind::Exact as u32, 30));
    let (rust, rust_trials) = rust_learned_tf(Kind::Exact);
    assert!((tf - rust).abs() <= 1e-9, "{tf} vs {rust}");
    assert_eq!(trials, rust_trials);
    let pmp = on_64_kib_stack(|| {
        let mut guess = [0.0; MINTIME_MAX_INTERVALS];
        let (mut n, mut model, mut initial, mut sol, mut sched) =
            (0, null_mut(), null_mut(), null_mut(), null_mut());
        // SAFETY: live locals and handles made here.
        unsafe {
            ok(mintime_model_new_acrobot(&mut model));
            ok(mintime_acrobot_initial_guess(
                guess.as_mut_ptr(),
                guess.len(),
                &mut n,
            ));
            ok(mintime_schedule_new(guess.as_ptr(), &n, 1, &mut initial));
            ok(mintime_solve_verified(
                model,
                X0.as_ptr(),
                XF.as_ptr(),
                4,
                initial,
                null(),
                &mut sol,
            ));
            ok(mintime_solution_schedule(sol, &mut sched));
            let mut pmp = std::mem::MaybeUninit::<mintime_pmp_summary>::uninit();
            ok(mintime_check(
                model,
                X0.as_ptr(),
                XF.as_ptr(),
                4,
                sched,
                null(),
                pmp.as_mut_ptr(),
            ));
            mintime_schedule_free(sched);
            mintime_solution_free(sol);
            mintime_schedule_free(initial);
            mintime_model_free(model);
            pmp.assume_init()
        }
    });
    assert!(pmp.verified, "{pmp:?}");
}

#[test]
fn a_callback_failure_on_the_work_stack_reaches_the_caller_as_status_message_and_code() {
    // The callback runs on the work stack; its code comes back on the
    // calling thread: the status, the message and the integer.
    let code = Cell::new(9 as c_int);
    let callbacks = mintime_callbacks {
        user: (&code as *const Cell<c_int>).cast_mut().cast(),
        drift: Some(di_drift),
        input_matrix: Some(di_input),
        jacobian: Some(di_jacobian),
    };
    let (mut model, mut initial, mut sol) = (null_mut(), null_mut(), null_mut());
    // SAFETY: live locals and handles made here; `code` outlives the model.
    unsafe {
        ok(mintime_model_new_user(
            2,
            1,
            [-1.0].as_ptr(),
            [1.0].as_ptr(),
            &callbacks,
            &mut model,
        ));
        ok(mintime_schedule_new(
            [-0.5, 0.5].as_ptr(),
            [2].as_ptr(),
            1,
            &mut initial,
        ));
        let st = mintime_solve(
            model,
            [1.0, 0.0].as_ptr(),
            [0.0, 0.0].as_ptr(),
            2,
            initial,
            null(),
            &mut sol,
        );
        assert_eq!(st, mintime_status::ModelCallback);
        assert!(sol.is_null());
        assert_eq!(mintime_last_error_status(), mintime_status::ModelCallback);
        let mut got = 0;
        ok(mintime_last_error_callback_code(&mut got));
        assert_eq!(got, 9);
        mintime_schedule_free(initial);
        mintime_model_free(model);
    }
}

#[test]
fn the_headers_version_macros_are_cargos_version() {
    let header =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/include/mintime.h")).unwrap();
    for (name, value) in [
        (
            "MINTIME_VERSION",
            format!("\"{}\"", env!("CARGO_PKG_VERSION")),
        ),
        (
            "MINTIME_VERSION_MAJOR",
            env!("CARGO_PKG_VERSION_MAJOR").to_string(),
        ),
        (
            "MINTIME_VERSION_MINOR",
            env!("CARGO_PKG_VERSION_MINOR").to_string(),
        ),
        (
            "MINTIME_VERSION_PATCH",
            env!("CARGO_PKG_VERSION_PATCH").to_string(),
        ),
    ] {
        let line = format!("#define {name} {value}\n");
        assert!(
            header.contains(&line),
            "ffi/include/mintime.h has no `{}`: regenerate it with bash ffi/tests/check_header.sh --write",
            line.trim()
        );
    }
    // SAFETY: a static NUL-terminated string.
    let runtime = unsafe { CStr::from_ptr(mintime_version()) };
    assert_eq!(runtime.to_str().unwrap(), env!("CARGO_PKG_VERSION"));
}

#[test]
fn messages_name_scalar_arguments_without_array_notation() {
    let (mut model, mut settings, mut sched) = (null_mut(), null_mut(), null_mut());
    // SAFETY: live locals and handles made here.
    unsafe {
        ok(mintime_model_new_acrobot(&mut model));
        ok(mintime_settings_new(&mut settings));
        ok(mintime_schedule_new(
            [-0.5, 0.5].as_ptr(),
            [2].as_ptr(),
            1,
            &mut sched,
        ));
        let mut u = [0.0];
        let mut ticks = 0;
        let (u, ticks): (*mut f64, *mut u64) = (u.as_mut_ptr(), &mut ticks);
        let probes: [(&dyn Fn() -> mintime_status, &str); 7] = [
            (
                &|| mintime_model_set_param(model, c"m1".as_ptr(), f64::NAN),
                "mintime_model_set_param: `value` is NaN",
            ),
            (
                &|| mintime_settings_set_gains(settings, 0.1, f64::INFINITY),
                "mintime_settings_set_gains: `k_n` is inf",
            ),
            (
                &|| mintime_settings_set_integrator_tolerances(settings, f64::NAN, 1e-9),
                "mintime_settings_set_integrator_tolerances: `rtol` is NaN",
            ),
            (
                &|| mintime_settings_set_solver_tolerances(settings, 1e-9, f64::NAN),
                "mintime_settings_set_solver_tolerances: `optimality_tol` is NaN",
            ),
            (
                &|| mintime_settings_set_learn_tolerances(settings, 1e-9, f64::NEG_INFINITY),
                "mintime_settings_set_learn_tolerances: `step_tol` is -inf",
            ),
            (
                &|| mintime_schedule_input_at(sched, f64::NAN, u, 1),
                "mintime_schedule_input_at: `t` is NaN",
            ),
            (
                &|| mintime_schedule_tick_count(sched, f64::NAN, ticks),
                "mintime_schedule_tick_count: `period` is NaN",
            ),
        ];
        for (call, expected) in probes {
            assert_eq!(call(), mintime_status::NonFinite, "{expected}");
            assert_eq!(last_error(), expected);
        }
        // An array element keeps its index.
        let mut other = null_mut();
        assert_eq!(
            mintime_schedule_new([-0.5, f64::NAN].as_ptr(), [2].as_ptr(), 1, &mut other),
            mintime_status::NonFinite
        );
        assert_eq!(
            last_error(),
            "mintime_schedule_new: `signed_intervals[1]` is NaN"
        );
        // Wrong input lengths are dimension mismatches, shorter or longer.
        let mut two = [3.0; 2];
        for len in [0, 2] {
            assert_eq!(
                mintime_schedule_input_at(sched, 0.1, two.as_mut_ptr(), len),
                mintime_status::DimensionMismatch
            );
            assert_eq!(
                mintime_schedule_input_at_tick(sched, 1, 0.1, two.as_mut_ptr(), len),
                mintime_status::DimensionMismatch
            );
        }
        assert_eq!(two, [3.0; 2]);
        assert_eq!(
            last_error(),
            "mintime_schedule_input_at_tick: `u_len` is 2, the schedule has 1 inputs"
        );
        mintime_schedule_free(sched);
        mintime_settings_free(settings);
        mintime_model_free(model);
    }
}

// ---- parametric user plants -------------------------------------------------

/// What the oscillator's callbacks read from `user`: a code that the named
/// callback returns instead of 0 (0: every callback succeeds), and whether
/// it is the drift's or the parameter Jacobian's.
struct OscillatorUser {
    drift_code: Cell<c_int>,
    sensitivity_code: Cell<c_int>,
    /// Above this `k` the drift returns `code_above` (NaN outputs when
    /// that is 0) instead of succeeding.
    fails_above: Cell<f64>,
    code_above: Cell<c_int>,
    /// How long each drift call sleeps (a slow plant model).
    delay: Cell<std::time::Duration>,
    /// Drift calls counted.
    calls: Cell<usize>,
    /// The drift returns 77 from this many calls on.
    fails_after_calls: Cell<usize>,
}

impl OscillatorUser {
    fn new() -> Self {
        Self {
            drift_code: Cell::new(0),
            sensitivity_code: Cell::new(0),
            fails_above: Cell::new(f64::INFINITY),
            code_above: Cell::new(0),
            delay: Cell::new(std::time::Duration::ZERO),
            calls: Cell::new(0),
            fails_after_calls: Cell::new(usize::MAX),
        }
    }
}

/// `ẋ1 = x2`, `ẋ2 = −k x1 + u`, `θ = [k]`.
extern "C" fn osc_drift(
    user: *mut c_void,
    theta: *const f64,
    x: *const f64,
    xdot: *mut f64,
) -> c_int {
    // SAFETY: `user` is the test's `OscillatorUser`; `theta` holds P = 1,
    // `x` and `xdot` N = 2 values.
    unsafe {
        let user = &*(user as *const OscillatorUser);
        user.calls.set(user.calls.get() + 1);
        if user.calls.get() > user.fails_after_calls.get() {
            return 77;
        }
        if !user.delay.get().is_zero() {
            std::thread::sleep(user.delay.get());
        }
        let code = user.drift_code.get();
        if *theta > user.fails_above.get() {
            if user.code_above.get() != 0 {
                return user.code_above.get();
            }
            *xdot = f64::NAN;
            *xdot.add(1) = f64::NAN;
            return 0;
        }
        if code != 0 {
            return code;
        }
        *xdot = *x.add(1);
        *xdot.add(1) = -*theta * *x;
    }
    0
}

extern "C" fn osc_input(_: *mut c_void, _: *const f64, _: *const f64, g: *mut f64) -> c_int {
    // SAFETY: N × R = 2 writable values.
    unsafe {
        *g = 0.0;
        *g.add(1) = 1.0;
    }
    0
}

extern "C" fn osc_jacobian(
    _: *mut c_void,
    theta: *const f64,
    _: *const f64,
    _: *const f64,
    jac: *mut f64,
) -> c_int {
    // SAFETY: `theta` holds P = 1 value, `jac` N × N = 4 writable values.
    unsafe {
        for (i, v) in [0.0, 1.0, -*theta, 0.0].into_iter().enumerate() {
            *jac.add(i) = v;
        }
    }
    0
}

/// `∂(f + G u)/∂k = [0, −x1]` (N × P = 2 × 1, row-major).
extern "C" fn osc_dfdk(
    user: *mut c_void,
    _: *const f64,
    x: *const f64,
    _: *const f64,
    d: *mut f64,
) -> c_int {
    // SAFETY: `user` is the test's `OscillatorUser`; `x` holds 2 values,
    // `d` 2 writable ones.
    unsafe {
        let code = (*(user as *const OscillatorUser)).sensitivity_code.get();
        if code != 0 {
            return code;
        }
        *d = 0.0;
        *d.add(1) = -*x;
    }
    0
}

fn oscillator_callbacks(user: &OscillatorUser, analytic: bool) -> mintime_parametric_callbacks {
    mintime_parametric_callbacks {
        user: (user as *const OscillatorUser).cast_mut().cast(),
        drift: Some(osc_drift),
        input_matrix: Some(osc_input),
        jacobian: Some(osc_jacobian),
        parameter_jacobian: if analytic { Some(osc_dfdk) } else { None },
    }
}

const K_SPEC: mintime_parameter_spec = mintime_parameter_spec {
    name: c"k".as_ptr(),
    unit: c"1/s^2".as_ptr(),
    lower: 0.1,
    upper: 10.0,
    nominal: 1.0,
};

/// The oscillator as a parametric user plant, `|u| ≤ 1`, `k` nominal 1.
fn oscillator(user: &OscillatorUser, analytic: bool) -> *mut mintime_model {
    let callbacks = oscillator_callbacks(user, analytic);
    let mut model = null_mut();
    // SAFETY: live locals; `user` outlives the model (the tests free it
    // first).
    ok(unsafe {
        mintime_model_new_user_parametric(
            2,
            1,
            [-1.0].as_ptr(),
            [1.0].as_ptr(),
            &K_SPEC,
            1,
            &callbacks,
            &mut model,
        )
    });
    model
}

/// Minimum time of `ẍ = −k x + u`, `|u| ≤ 1`, from `(a, 0)` to the origin,
/// in closed form for `2 < k a ≤ 4` (Pontryagin's synthesis). In the time
/// `τ = √k t` and the state `z = k x` the plant is the unit oscillator
/// from `(z0, 0)`, `z0 = k a`: an arc with `u = −1` about `(−1, 0)` until
/// the switching curve's semicircle about `(3, 0)`, a half turn about
/// `(1, 0)` with `u = +1` onto the semicircle about `(−1, 0)`, and that
/// semicircle's arc into the origin with `u = −1`.
fn oscillator_min_time(k: f64, a: f64) -> f64 {
    let z0 = k * a;
    assert!(z0 > 2.0 && z0 <= 4.0, "closed form for 2 < k a ≤ 4: {z0}");
    // (x + 1)² + y² = (z0 + 1)² and (x − 3)² + y² = 1.
    let x = (z0 * z0 + 2.0 * z0 + 8.0) / 8.0;
    let y = -(1.0 - (x - 3.0) * (x - 3.0)).max(0.0).sqrt();
    let t1 = (-y).atan2(x + 1.0);
    // After the half turn about (1, 0): (2 − x, −y), on the circle about
    // (−1, 0) of radius 1; clockwise to the origin.
    let t3 = (-y).atan2(3.0 - x);
    (t1 + std::f64::consts::PI + t3) / k.sqrt()
}

/// The issue's printed optimum of the plant (`k = 1.2`, from `(3, 0)`).
const ISSUE_OPTIMUM: f64 = 4.97151;

/// The four arcs of π/2 s of the built-in oscillator's default guess,
/// `u = −1` first.
fn oscillator_guess() -> *mut mintime_schedule {
    let h = std::f64::consts::FRAC_PI_2;
    let mut guess = null_mut();
    // SAFETY: live locals.
    ok(unsafe { mintime_schedule_new([-h, h, -h, h].as_ptr(), [4].as_ptr(), 1, &mut guess) });
    guess
}

/// Solves a model from [`oscillator_guess`]: the verified optimum.
fn verified_optimum(model: *const mintime_model) -> (*mut mintime_schedule, f64) {
    let guess = oscillator_guess();
    let (mut sol, mut sched) = (null_mut(), null_mut());
    let mut summary = std::mem::MaybeUninit::<mintime_solution_summary>::uninit();
    let mut pmp = std::mem::MaybeUninit::<mintime_pmp_summary>::uninit();
    // SAFETY: live locals and handles made here.
    unsafe {
        ok(mintime_solve_verified(
            model,
            [3.0, 0.0].as_ptr(),
            [0.0, 0.0].as_ptr(),
            2,
            guess,
            null(),
            &mut sol,
        ));
        ok(mintime_solution_get_summary(sol, summary.as_mut_ptr()));
        ok(mintime_solution_get_pmp(sol, pmp.as_mut_ptr()));
        ok(mintime_solution_schedule(sol, &mut sched));
        let (summary, pmp) = (summary.assume_init(), pmp.assume_init());
        assert_eq!(summary.outcome, mintime_outcome::Converged);
        assert!(pmp.verified, "{pmp:?}");
        mintime_solution_free(sol);
        mintime_schedule_free(guess);
        (sched, summary.tf)
    }
}

/// One learning run of the issue's case.
#[derive(Debug)]
struct OscillatorRun {
    trials: usize,
    tf: f64,
    terminal_error: f64,
    optimality: mintime_optimality,
}

/// The issue's case through the ABI: the model `k = 1`, the plant `k = 1.2`
/// (a second parametric model of the same callbacks, set by name), from
/// `(3, 0)` to the origin, the learner started from the model's own
/// optimum.
fn learn_oscillator(kind: mintime_learner_kind, analytic: bool, limit: usize) -> OscillatorRun {
    let (model_user, plant_user) = (OscillatorUser::new(), OscillatorUser::new());
    learn_oscillator_with((&model_user, &plant_user), kind, analytic, limit)
        .unwrap_or_else(|(status, trial, message)| panic!("trial {trial}: {status:?}: {message}"))
        .unwrap_or_else(|| panic!("{kind:?} did not converge in {limit} trials"))
}

/// [`learn_oscillator`] with the model's and the plant's callbacks reading
/// these users: the converged run, `None` after `limit` trials, or the
/// status, trial and message of the first failed record (the learner's
/// progress then checked unchanged by it).
#[allow(clippy::type_complexity)]
fn learn_oscillator_with(
    (model_user, plant_user): (&OscillatorUser, &OscillatorUser),
    kind: mintime_learner_kind,
    analytic: bool,
    limit: usize,
) -> Result<Option<OscillatorRun>, (mintime_status, usize, String)> {
    let model = oscillator(model_user, analytic);
    let actual = oscillator(plant_user, analytic);
    let (x0, xf) = ([3.0, 0.0], [0.0, 0.0]);
    let mut times = vec![0.0; MINTIME_MAX_SAMPLES];
    let mut states = vec![0.0; 2 * MINTIME_MAX_SAMPLES];
    let (mut learner, mut plant) = (null_mut(), null_mut());
    // SAFETY: live locals and handles made here; the users outlive them.
    unsafe {
        ok(set_param(actual, "k", 1.2));
        assert_eq!(get_param(actual, "k"), 1.2);
        assert_eq!(get_param(model, "k"), 1.0);
        let (initial, model_tf) = verified_optimum(model);
        let closed = oscillator_min_time(1.0, 3.0);
        assert!(
            (model_tf - closed).abs() <= 1e-6 * closed,
            "{model_tf} vs {closed}"
        );
        ok(mintime_learner_new(
            model,
            x0.as_ptr(),
            xf.as_ptr(),
            2,
            initial,
            kind as u32,
            null(),
            &mut learner,
        ));
        ok(mintime_plant_new_simulated(
            actual,
            x0.as_ptr(),
            2,
            0.01,
            0.0,
            7,
            &mut plant,
        ));
        let (mut run, mut failed) = (None, None);
        for trial in 0..limit {
            let samples = run_next_trial(learner, plant, trial, &mut times, &mut states);
            let mut outcome = std::mem::MaybeUninit::<mintime_trial_outcome>::uninit();
            let status = mintime_learner_record(
                learner,
                times.as_ptr(),
                samples,
                states.as_ptr(),
                2 * samples,
                outcome.as_mut_ptr(),
            );
            if status != mintime_status::Ok {
                let message = last_error();
                let (mut trials, mut converged) = (usize::MAX, true);
                ok(mintime_learner_progress(
                    learner,
                    &mut trials,
                    &mut converged,
                ));
                assert_eq!((trials, converged), (trial, false), "{message}");
                failed = Some((status, trial, message));
                break;
            }
            let outcome = outcome.assume_init();
            if outcome.converged {
                run = Some(OscillatorRun {
                    trials: trial + 1,
                    tf: outcome.tf,
                    terminal_error: outcome.terminal_error,
                    optimality: outcome.optimality,
                });
                break;
            }
        }
        mintime_plant_free(plant);
        mintime_learner_free(learner);
        mintime_schedule_free(initial);
        mintime_model_free(actual);
        mintime_model_free(model);
        match failed {
            Some(failure) => Err(failure),
            None => Ok(run),
        }
    }
}

#[test]
fn the_exact_learner_reaches_a_parametric_user_oscillators_true_optimum() {
    let closed = oscillator_min_time(1.2, 3.0);
    // The plant's optimum by mintime's own verified solve on k = 1.2.
    let user = OscillatorUser::new();
    let plant_model = oscillator(&user, true);
    ok(set_param(plant_model, "k", 1.2));
    let (sched, solved) = verified_optimum(plant_model);
    // SAFETY: handles made here.
    unsafe {
        mintime_schedule_free(sched);
        mintime_model_free(plant_model);
    }
    println!("plant optimum: closed form {closed:.12} s, verified solve {solved:.12} s");
    assert!(
        (solved - closed).abs() <= 1e-9 * closed,
        "{solved} vs {closed}"
    );
    assert!((closed - ISSUE_OPTIMUM).abs() <= 5e-6, "{closed}");

    for analytic in [true, false] {
        let run = learn_oscillator(mintime_learner_kind::Exact, analytic, 10);
        let what = if analytic {
            "∂f/∂θ callback"
        } else {
            "∂f/∂θ by differences"
        };
        println!(
            "exact learner ({what}): {} trials, tf {:.12} s, terminal error {:.2e}, tf − closed form {:.2e} ({:.2e} relative), tf − 4.97151 = {:.2e}, {:?}",
            run.trials,
            run.tf,
            run.terminal_error,
            run.tf - closed,
            (run.tf - closed) / closed,
            run.tf - ISSUE_OPTIMUM,
            run.optimality
        );
        assert!(run.trials <= 10, "{what}: {run:?}");
        assert!(run.terminal_error <= 1e-9, "{what}: {run:?}");
        assert!((run.tf - closed).abs() <= 1e-6 * closed, "{what}: {run:?}");
        assert!((run.tf - solved).abs() <= 1e-6 * solved, "{what}: {run:?}");
        assert!((run.tf - ISSUE_OPTIMUM).abs() <= 5e-6, "{what}: {run:?}");
        assert_eq!(run.optimality, mintime_optimality::Stationary, "{what}");
    }
    // The same on a 64 KiB thread: the identification of a parametric
    // plant runs on the work stack too.
    let small = on_64_kib_stack(|| learn_oscillator(mintime_learner_kind::Exact, false, 10));
    assert!((small.tf - closed).abs() <= 1e-6 * closed, "{small:?}");
}

/// The issue's reproduction: the model's drift callback fails for
/// `k > 1.1` (code 77, NaN outputs, or the stop code), the plant's `k` is 1.2, so the
/// identification's steps towards it call the callback where it fails.
/// The record that meets the failure returns its status, names the
/// callback and the point, and leaves the learner as it was; before, every
/// record returned OK and the learner never converged.
#[test]
fn a_callback_failing_inside_the_exact_learners_record_reaches_the_caller() {
    for (code, status) in [
        (77, mintime_status::ModelCallback),
        (0, mintime_status::NonFinite),
        // The stop code cancels the record instead.
        (MINTIME_CALLBACK_STOP, mintime_status::Cancelled),
    ] {
        let (model_user, plant_user) = (OscillatorUser::new(), OscillatorUser::new());
        model_user.code_above.set(code);
        model_user.fails_above.set(1.1);
        plant_user.fails_above.set(f64::INFINITY);
        let result = learn_oscillator_with(
            (&model_user, &plant_user),
            mintime_learner_kind::Exact,
            true,
            10,
        );
        let Err((got, trial, message)) = result else {
            panic!("code {code}: no record failed: {result:?}");
        };
        println!("code {code}: trial {trial}: {got:?}: {message}");
        assert_eq!(got, status, "{message}");
        assert!(message.contains("the drift callback at x = ["), "{message}");
        match code {
            0 => assert!(message.contains("the drift callback's output"), "{message}"),
            MINTIME_CALLBACK_STOP => assert!(
                message.starts_with("mintime_learner_record: cancelled: the drift callback")
                    && message.ends_with("returned MINTIME_CALLBACK_STOP"),
                "{message}"
            ),
            _ => assert!(message.contains("code 77"), "{message}"),
        }
        if code != 0 {
            let mut got = 0;
            // SAFETY: a writable local.
            ok(unsafe { mintime_last_error_callback_code(&mut got) });
            assert_eq!(got, code);
        }
    }
}

/// A callback that fails only inside the Pontryagin check: the verified
/// solve of the oscillator makes the plain solve's drift calls first
/// (counted), then the check's; failing from the first call past the
/// solve's fails the check alone (the plain solve with the same failure
/// still succeeds), and the verified solve returns the failure with its
/// code, never a solution marked unverified. `mintime_check` on the
/// solved schedule fails the same way.
#[test]
fn a_callback_failing_only_inside_the_pontryagin_check_reaches_the_caller() {
    let user = OscillatorUser::new();
    let model = oscillator(&user, true);
    let (x0, xf) = ([3.0, 0.0], [0.0, 0.0]);
    let guess = oscillator_guess();
    // SAFETY: live locals and handles made here; `user` outlives them.
    unsafe {
        let solve = |verified: bool| {
            let mut sol = null_mut();
            user.calls.set(0);
            let f = if verified {
                mintime_solve_verified
            } else {
                mintime_solve
            };
            let status = f(model, x0.as_ptr(), xf.as_ptr(), 2, guess, null(), &mut sol);
            (status, sol, user.calls.get())
        };
        let (status, sol, solve_calls) = solve(false);
        ok(status);
        let mut solved = null_mut();
        ok(mintime_solution_schedule(sol, &mut solved));
        mintime_solution_free(sol);
        let (status, sol, verified_calls) = solve(true);
        ok(status);
        mintime_solution_free(sol);
        println!("drift calls: solve {solve_calls}, verified solve {verified_calls}");
        assert!(verified_calls > solve_calls, "the check calls the drift");
        user.fails_after_calls.set(solve_calls);
        let (status, sol, _) = solve(false);
        ok(status);
        mintime_solution_free(sol);
        let (status, sol, calls) = solve(true);
        let message = last_error();
        println!(
            "failing from call {}: {status:?} after {calls} calls: {message}",
            solve_calls + 1
        );
        assert_eq!(status, mintime_status::ModelCallback, "{message}");
        assert!(sol.is_null());
        assert!(
            message.contains("code 77") && message.contains("the drift callback at x = ["),
            "{message}"
        );
        let mut summary = std::mem::MaybeUninit::<mintime_pmp_summary>::uninit();
        user.calls.set(0);
        user.fails_after_calls.set(0);
        let status = mintime_check(
            model,
            x0.as_ptr(),
            xf.as_ptr(),
            2,
            solved,
            null(),
            summary.as_mut_ptr(),
        );
        assert_eq!(status, mintime_status::ModelCallback, "{}", last_error());
        user.fails_after_calls.set(usize::MAX);
        ok(mintime_check(
            model,
            x0.as_ptr(),
            xf.as_ptr(),
            2,
            solved,
            null(),
            summary.as_mut_ptr(),
        ));
        assert!(summary.assume_init().verified);
        mintime_schedule_free(solved);
        mintime_schedule_free(guess);
        mintime_model_free(model);
    }
}

/// Settings with `deadline` seconds.
fn settings_with_deadline(deadline: f64) -> *mut mintime_settings {
    let mut settings = null_mut();
    // SAFETY: a writable local, then the handle made here.
    unsafe {
        ok(mintime_settings_new(&mut settings));
        ok(mintime_settings_set_deadline(settings, deadline));
    }
    settings
}

/// The issue's slow callback (1 ms a call): without a deadline a verified
/// solve of the 2-state oscillator takes about a minute; with one it ends
/// at the deadline, and the same call without the delay succeeds.
#[test]
fn a_deadline_bounds_a_solve_on_a_slow_callback() {
    let user = OscillatorUser::new();
    let model = oscillator(&user, true);
    let guess = oscillator_guess();
    // SAFETY: live locals and handles made here.
    unsafe {
        let solve = |settings: *const mintime_settings| {
            let mut sol = null_mut();
            let started = std::time::Instant::now();
            let status = mintime_solve_verified(
                model,
                [3.0, 0.0].as_ptr(),
                [0.0, 0.0].as_ptr(),
                2,
                guess,
                settings,
                &mut sol,
            );
            let elapsed = started.elapsed().as_secs_f64();
            let message = last_error();
            mintime_solution_free(sol);
            (status, elapsed, message, sol.is_null())
        };
        user.delay.set(std::time::Duration::from_millis(1));
        for deadline in [0.05, 0.25] {
            let settings = settings_with_deadline(deadline);
            user.calls.set(0);
            let (status, elapsed, message, untouched) = solve(settings);
            println!(
                "deadline {deadline} s: {status:?} after {elapsed:.3} s, {} drift calls: {message}",
                user.calls.get()
            );
            assert_eq!(status, mintime_status::Cancelled, "{message}");
            assert!(untouched, "no solution is handed out");
            assert!(
                message.starts_with(&format!(
                    "mintime_solve_verified: cancelled: the call passed its deadline of {deadline} s"
                )) && message.contains("the drift callback at x = ["),
                "{message}"
            );
            // One callback past the deadline, and the unwinding: 1 ms and
            // a little, measured 0.1 ms; 50 ms leaves room for a loaded machine.
            assert!(
                elapsed >= deadline && elapsed <= deadline + 0.05,
                "{elapsed} s"
            );
            let mut code = 0;
            assert_eq!(
                mintime_last_error_callback_code(&mut code),
                mintime_status::Unavailable,
                "a deadline is not a callback's code"
            );
            mintime_settings_free(settings);
        }
        user.delay.set(std::time::Duration::ZERO);
        let settings = settings_with_deadline(10.0);
        let (status, _, message, _) = solve(settings);
        assert_eq!(status, mintime_status::Ok, "{message}");
        // `0` removes the deadline; negative and non-finite ones are refused
        // and leave the settings as they were.
        ok(mintime_settings_set_deadline(settings, 0.0));
        for (bad, want) in [
            (-1.0, mintime_status::InvalidArgument),
            (f64::NAN, mintime_status::NonFinite),
            (f64::INFINITY, mintime_status::NonFinite),
            (1e300, mintime_status::InvalidArgument),
        ] {
            assert_eq!(mintime_settings_set_deadline(settings, bad), want, "{bad}");
            assert!(last_error().contains("seconds") || last_error().contains("deadline"));
        }
        user.delay.set(std::time::Duration::from_millis(1));
        user.calls.set(0);
        let started = std::time::Instant::now();
        // Without a deadline the slow solve runs on: stop it after 300
        // calls through the callback's own stop code.
        user.drift_code.set(0);
        user.fails_above.set(0.0);
        user.code_above.set(MINTIME_CALLBACK_STOP);
        let (status, _, message, _) = solve(settings);
        assert_eq!(status, mintime_status::Cancelled, "{message}");
        assert!(started.elapsed().as_secs_f64() < 1.0);
        mintime_settings_free(settings);
        mintime_schedule_free(guess);
        mintime_model_free(model);
    }
}

/// A record cancelled at its deadline leaves the learner as it was: the
/// same measurement recorded again without the delay gives the same next
/// schedule, to the bit, as a learner that was never cancelled.
#[test]
fn a_record_cancelled_at_its_deadline_changes_nothing() {
    let (model_user, plant_user) = (OscillatorUser::new(), OscillatorUser::new());
    let model = oscillator(&model_user, true);
    let actual = oscillator(&plant_user, true);
    let (x0, xf) = ([3.0, 0.0], [0.0, 0.0]);
    let mut times = vec![0.0; MINTIME_MAX_SAMPLES];
    let mut states = vec![0.0; 2 * MINTIME_MAX_SAMPLES];
    // SAFETY: live locals and handles made here; the users outlive them.
    unsafe {
        ok(set_param(actual, "k", 1.2));
        let (initial, _) = verified_optimum(model);
        let settings = settings_with_deadline(0.1);
        let (mut cancelled, mut reference, mut plant) = (null_mut(), null_mut(), null_mut());
        for (learner, s) in [
            (&mut cancelled, settings.cast_const()),
            (&mut reference, null()),
        ] {
            ok(mintime_learner_new(
                model,
                x0.as_ptr(),
                xf.as_ptr(),
                2,
                initial,
                mintime_learner_kind::Exact as u32,
                s,
                learner,
            ));
        }
        ok(mintime_plant_new_simulated(
            actual,
            x0.as_ptr(),
            2,
            0.01,
            0.0,
            7,
            &mut plant,
        ));
        let samples = run_next_trial(cancelled, plant, 0, &mut times, &mut states);
        let record = |learner| {
            mintime_learner_record(
                learner,
                times.as_ptr(),
                samples,
                states.as_ptr(),
                2 * samples,
                null_mut(),
            )
        };
        model_user.delay.set(std::time::Duration::from_millis(1));
        let started = std::time::Instant::now();
        let status = record(cancelled);
        let elapsed = started.elapsed().as_secs_f64();
        let message = last_error();
        println!("{status:?} after {elapsed:.3} s: {message}");
        assert_eq!(status, mintime_status::Cancelled, "{message}");
        assert!(elapsed <= 0.15, "{elapsed} s");
        let (mut trials, mut converged) = (usize::MAX, true);
        ok(mintime_learner_progress(
            cancelled,
            &mut trials,
            &mut converged,
        ));
        assert_eq!((trials, converged), (0, false));
        model_user.delay.set(std::time::Duration::ZERO);
        ok(record(cancelled));
        ok(record(reference));
        let signed = |learner| {
            let mut s = null_mut();
            ok(mintime_learner_next_schedule(learner, &mut s));
            let mut out = [0.0; 64];
            let mut len = 0;
            ok(mintime_schedule_signed(
                s,
                0,
                out.as_mut_ptr(),
                out.len(),
                &mut len,
            ));
            mintime_schedule_free(s);
            out[..len].to_vec()
        };
        assert_eq!(signed(cancelled), signed(reference));
        mintime_plant_free(plant);
        mintime_learner_free(cancelled);
        mintime_learner_free(reference);
        mintime_settings_free(settings);
        mintime_schedule_free(initial);
        mintime_model_free(actual);
        mintime_model_free(model);
    }
}

#[test]
fn the_paper_learner_on_the_parametric_oscillator_reports_its_optimality() {
    let closed = oscillator_min_time(1.2, 3.0);
    let run = learn_oscillator(mintime_learner_kind::Paper, true, 5000);
    println!(
        "paper learner: {} trials, tf {:.12} s ({:+.3} % from the plant's optimum {closed:.6}), terminal error {:.2e}, {:?}",
        run.trials,
        run.tf,
        100.0 * (run.tf - closed) / closed,
        run.terminal_error,
        run.optimality
    );
    assert!(
        matches!(
            run.optimality,
            mintime_optimality::Stationary | mintime_optimality::Collapsed
        ),
        "{run:?}"
    );
    // Feasible on the plant, not faster than its optimum.
    assert!(run.tf >= closed * (1.0 - 1e-9), "{run:?}");
}

#[test]
fn a_parametric_user_plants_table_is_readable_and_settable_by_name() {
    let user = OscillatorUser::new();
    let model = oscillator(&user, true);
    let (mut name, mut unit) = (null(), null());
    let (mut lower, mut upper, mut nominal) = (0.0, 0.0, 0.0);
    let mut count = 0;
    // SAFETY: live locals, the handle made here.
    unsafe {
        ok(mintime_model_param_count(model, &mut count));
        assert_eq!(count, 1);
        ok(mintime_model_param_info(
            model,
            0,
            &mut name,
            &mut unit,
            &mut lower,
            &mut upper,
            &mut nominal,
        ));
        assert_eq!(CStr::from_ptr(name).to_str().unwrap(), "k");
        assert_eq!(CStr::from_ptr(unit).to_str().unwrap(), "1/s^2");
        assert_eq!((lower, upper, nominal), (0.1, 10.0, 1.0));
        assert_eq!(
            mintime_model_param_info(
                model,
                1,
                &mut name,
                &mut unit,
                &mut lower,
                &mut upper,
                &mut nominal
            ),
            mintime_status::InvalidArgument
        );
        ok(set_param(model, "k", 2.5));
        assert_eq!(get_param(model, "k"), 2.5);
        // The nominal value stays the declared one.
        ok(mintime_model_param_info(
            model,
            0,
            &mut name,
            &mut unit,
            &mut lower,
            &mut upper,
            &mut nominal,
        ));
        assert_eq!(nominal, 1.0);
        for (value, status) in [
            (10.5, mintime_status::InvalidParameter),
            (0.0, mintime_status::InvalidParameter),
            (f64::NAN, mintime_status::NonFinite),
        ] {
            assert_eq!(set_param(model, "k", value), status, "{value}");
            assert_eq!(get_param(model, "k"), 2.5);
        }
        assert_eq!(set_param(model, "m", 1.0), mintime_status::UnknownParameter);
        assert!(last_error().contains("known: k"), "{}", last_error());
        let mut v = 0.0;
        assert_eq!(
            mintime_model_get_param(model, c"m".as_ptr(), &mut v),
            mintime_status::UnknownParameter
        );
        mintime_model_free(model);
    }
}

#[test]
fn a_user_plant_without_parameters_has_no_exact_learner_and_names_the_parametric_constructor() {
    let code = Cell::new(0 as c_int);
    let callbacks = mintime_callbacks {
        user: (&code as *const Cell<c_int>).cast_mut().cast(),
        drift: Some(di_drift),
        input_matrix: Some(di_input),
        jacobian: Some(di_jacobian),
    };
    let (mut model, mut initial, mut learner) = (null_mut(), null_mut(), null_mut());
    // SAFETY: live locals and handles made here.
    unsafe {
        ok(mintime_model_new_user(
            2,
            1,
            [-1.0].as_ptr(),
            [1.0].as_ptr(),
            &callbacks,
            &mut model,
        ));
        ok(mintime_schedule_new(
            [-1.0, 1.0].as_ptr(),
            [2].as_ptr(),
            1,
            &mut initial,
        ));
        let st = mintime_learner_new(
            model,
            [1.0, 0.0].as_ptr(),
            [0.0, 0.0].as_ptr(),
            2,
            initial,
            mintime_learner_kind::Exact as u32,
            null(),
            &mut learner,
        );
        assert_eq!(st, mintime_status::Unsupported);
        assert!(learner.is_null());
        assert!(
            last_error().contains("mintime_model_new_user_parametric"),
            "{}",
            last_error()
        );
        assert_eq!(set_param(model, "k", 1.0), mintime_status::Unsupported);
        assert!(
            last_error().contains("mintime_model_new_user_parametric"),
            "{}",
            last_error()
        );
        mintime_schedule_free(initial);
        mintime_model_free(model);
    }
}

/// `mintime_model_new_user_parametric` with the oscillator's callbacks and
/// the given declarations: the status, and `out` still NULL on failure.
fn new_parametric(
    callbacks: *const mintime_parametric_callbacks,
    params: *const mintime_parameter_spec,
    n_params: usize,
) -> mintime_status {
    let mut model = null_mut();
    // SAFETY: live locals; `params` holds `n_params` declarations or is
    // NULL, `callbacks` is valid or NULL.
    let st = unsafe {
        mintime_model_new_user_parametric(
            2,
            1,
            [-1.0].as_ptr(),
            [1.0].as_ptr(),
            params,
            n_params,
            callbacks,
            &mut model,
        )
    };
    if st == mintime_status::Ok {
        // SAFETY: made here.
        unsafe { mintime_model_free(model) };
    } else {
        assert!(model.is_null());
    }
    st
}

#[test]
fn the_parametric_constructor_refuses_bad_declarations_with_typed_statuses() {
    let user = OscillatorUser::new();
    let good = oscillator_callbacks(&user, false);
    let spec = |name: &'static CStr, lower: f64, upper: f64, nominal: f64| mintime_parameter_spec {
        name: name.as_ptr(),
        unit: null(),
        lower,
        upper,
        nominal,
    };
    assert_eq!(new_parametric(&good, &K_SPEC, 1), mintime_status::Ok);

    // NULL callbacks, a NULL required callback; the optional one may be.
    assert_eq!(
        new_parametric(null(), &K_SPEC, 1),
        mintime_status::NullArgument
    );
    for missing in 0..3 {
        let mut c = good;
        match missing {
            0 => c.drift = None,
            1 => c.input_matrix = None,
            _ => c.jacobian = None,
        }
        assert_eq!(
            new_parametric(&c, &K_SPEC, 1),
            mintime_status::NullArgument,
            "{missing}"
        );
    }
    // P = 0, P > MINTIME_MAX_PARAMETERS, NULL declarations.
    assert_eq!(
        new_parametric(&good, &K_SPEC, 0),
        mintime_status::InvalidArgument
    );
    assert!(
        last_error().contains("mintime_model_new_user"),
        "{}",
        last_error()
    );
    let many: Vec<CString> = (0..=MINTIME_MAX_PARAMETERS)
        .map(|i| CString::new(format!("p{i}")).unwrap())
        .collect();
    let specs: Vec<mintime_parameter_spec> = many
        .iter()
        .map(|n| mintime_parameter_spec {
            name: n.as_ptr(),
            unit: null(),
            lower: 0.0,
            upper: 1.0,
            nominal: 0.5,
        })
        .collect();
    assert_eq!(
        new_parametric(&good, specs.as_ptr(), MINTIME_MAX_PARAMETERS + 1),
        mintime_status::Capacity
    );
    // All 16 are accepted (the oscillator's callbacks read only the first).
    assert_eq!(
        new_parametric(&good, specs.as_ptr(), MINTIME_MAX_PARAMETERS),
        mintime_status::Ok
    );
    assert_eq!(
        new_parametric(&good, null(), 1),
        mintime_status::NullArgument
    );
    // Bounds: lower ≥ upper, non-finite; nominal outside or NaN.
    for (s, status, message) in [
        (
            spec(c"k", 2.0, 1.0, 1.5),
            mintime_status::InvalidParameter,
            "below upper",
        ),
        (
            spec(c"k", 1.0, 1.0, 1.0),
            mintime_status::InvalidParameter,
            "below upper",
        ),
        (
            spec(c"k", f64::NEG_INFINITY, 1.0, 0.5),
            mintime_status::NonFinite,
            "`params[0].lower` is -inf",
        ),
        (
            spec(c"k", 0.0, f64::NAN, 0.5),
            mintime_status::NonFinite,
            "`params[0].upper` is NaN",
        ),
        (
            spec(c"k", 0.0, 1.0, f64::NAN),
            mintime_status::NonFinite,
            "`params[0].nominal` is NaN",
        ),
        (
            spec(c"k", 0.0, 1.0, 1.5),
            mintime_status::InvalidParameter,
            "outside [0, 1]",
        ),
        (
            spec(c"", 0.0, 1.0, 0.5),
            mintime_status::InvalidArgument,
            "empty",
        ),
    ] {
        assert_eq!(new_parametric(&good, &s, 1), status, "{s:?}");
        assert!(last_error().contains(message), "{s:?}: {}", last_error());
    }
    // A NULL name; duplicate names.
    let mut null_name = K_SPEC;
    null_name.name = null();
    assert_eq!(
        new_parametric(&good, &null_name, 1),
        mintime_status::NullArgument
    );
    assert!(last_error().contains("params[0].name"), "{}", last_error());
    let twice = [spec(c"k", 0.0, 2.0, 1.0), spec(c"k", 0.0, 2.0, 1.0)];
    assert_eq!(
        new_parametric(&good, twice.as_ptr(), 2),
        mintime_status::InvalidArgument
    );
    assert!(last_error().contains("unique"), "{}", last_error());
    // Dimensions and input bounds as for mintime_model_new_user.
    let mut model = null_mut();
    // SAFETY: live locals.
    unsafe {
        assert_eq!(
            mintime_model_new_user_parametric(
                9,
                1,
                [-1.0].as_ptr(),
                [1.0].as_ptr(),
                &K_SPEC,
                1,
                &good,
                &mut model
            ),
            mintime_status::UnsupportedDimension
        );
        assert_eq!(
            mintime_model_new_user_parametric(
                2,
                1,
                [1.0].as_ptr(),
                [1.0].as_ptr(),
                &K_SPEC,
                1,
                &good,
                &mut model
            ),
            mintime_status::BadBounds
        );
        assert_eq!(
            mintime_model_new_user_parametric(
                2,
                1,
                [-1.0].as_ptr(),
                [1.0].as_ptr(),
                &K_SPEC,
                1,
                &good,
                null_mut()
            ),
            mintime_status::NullArgument
        );
    }
    assert!(model.is_null());
}

#[test]
fn a_parametric_plants_failing_callbacks_reach_the_caller_with_their_codes() {
    let model_user = OscillatorUser::new();
    let plant_user = OscillatorUser::new();
    let model = oscillator(&model_user, true);
    let actual = oscillator(&plant_user, true);
    let (x0, xf) = ([3.0, 0.0], [0.0, 0.0]);
    let (mut learner, mut plant, mut sol) = (null_mut(), null_mut(), null_mut());
    let mut times = vec![0.0; MINTIME_MAX_SAMPLES];
    let mut states = vec![0.0; 2 * MINTIME_MAX_SAMPLES];
    // SAFETY: live locals and handles made here; the users outlive them.
    unsafe {
        ok(set_param(actual, "k", 1.2));
        let (initial, _) = verified_optimum(model);
        // The drift fails: the solve reports the code.
        model_user.drift_code.set(21);
        assert_eq!(
            mintime_solve(
                model,
                x0.as_ptr(),
                xf.as_ptr(),
                2,
                initial,
                null(),
                &mut sol
            ),
            mintime_status::ModelCallback
        );
        assert!(sol.is_null());
        let mut code = 0;
        ok(mintime_last_error_callback_code(&mut code));
        assert_eq!(code, 21);
        model_user.drift_code.set(0);

        // The parameter Jacobian fails in the exact learner's record: the
        // code comes back and the learner is unchanged.
        ok(mintime_learner_new(
            model,
            x0.as_ptr(),
            xf.as_ptr(),
            2,
            initial,
            mintime_learner_kind::Exact as u32,
            null(),
            &mut learner,
        ));
        ok(mintime_plant_new_simulated(
            actual,
            x0.as_ptr(),
            2,
            0.01,
            0.0,
            7,
            &mut plant,
        ));
        let samples = run_next_trial(learner, plant, 0, &mut times, &mut states);
        model_user.sensitivity_code.set(-4);
        assert_eq!(
            mintime_learner_record(
                learner,
                times.as_ptr(),
                samples,
                states.as_ptr(),
                2 * samples,
                null_mut()
            ),
            mintime_status::ModelCallback
        );
        ok(mintime_last_error_callback_code(&mut code));
        assert_eq!(code, -4);
        assert!(last_error().contains("code -4"), "{}", last_error());
        let (mut trials, mut converged) = (9, true);
        ok(mintime_learner_progress(
            learner,
            &mut trials,
            &mut converged,
        ));
        assert_eq!((trials, converged), (0, false));
        model_user.sensitivity_code.set(0);
        ok(mintime_learner_record(
            learner,
            times.as_ptr(),
            samples,
            states.as_ptr(),
            2 * samples,
            null_mut(),
        ));
        ok(mintime_learner_progress(
            learner,
            &mut trials,
            &mut converged,
        ));
        assert_eq!(trials, 1);

        mintime_plant_free(plant);
        mintime_learner_free(learner);
        mintime_schedule_free(initial);
        mintime_model_free(actual);
        mintime_model_free(model);
    }
}

/// `ẋ0 = −θ0 x0 + θ1 Σ_j (j + 1) u_j`, the other states at rest; `user` is
/// `[n, r]`; `θ` has all `MINTIME_MAX_PARAMETERS` entries, the others
/// unused (unidentifiable: the exact learner must leave them alone).
extern "C" fn lag_drift(
    user: *mut c_void,
    theta: *const f64,
    x: *const f64,
    xdot: *mut f64,
) -> c_int {
    // SAFETY: `user` is [n, r]; `theta` holds P values, `x`, `xdot` N.
    unsafe {
        let n = *(user as *const usize);
        for i in 0..n {
            *xdot.add(i) = if i == 0 { -*theta * *x } else { 0.0 };
        }
    }
    0
}

extern "C" fn lag_input(user: *mut c_void, theta: *const f64, _: *const f64, g: *mut f64) -> c_int {
    // SAFETY: `user` is [n, r]; `theta` holds P values, `g` N × R.
    unsafe {
        let dims = user as *const usize;
        let (n, r) = (*dims, *dims.add(1));
        for i in 0..n {
            for j in 0..r {
                *g.add(i * r + j) = if i == 0 {
                    *theta.add(1) * (j + 1) as f64
                } else {
                    0.0
                };
            }
        }
    }
    0
}

extern "C" fn lag_jacobian(
    user: *mut c_void,
    theta: *const f64,
    _: *const f64,
    _: *const f64,
    jac: *mut f64,
) -> c_int {
    // SAFETY: `user` is [n, r]; `theta` holds P values, `jac` N × N.
    unsafe {
        let n = *(user as *const usize);
        for i in 0..n * n {
            *jac.add(i) = 0.0;
        }
        *jac = -*theta;
    }
    0
}

#[test]
fn the_exact_learner_of_a_parametric_plant_runs_at_every_supported_dimension() {
    let names: Vec<CString> = (0..MINTIME_MAX_PARAMETERS)
        .map(|i| CString::new(format!("theta{i}")).unwrap())
        .collect();
    let specs: Vec<mintime_parameter_spec> = names
        .iter()
        .enumerate()
        .map(|(i, c)| mintime_parameter_spec {
            name: c.as_ptr(),
            unit: null(),
            lower: 0.1,
            upper: 10.0,
            nominal: if i == 0 { 1.0 } else { 2.0 },
        })
        .collect();
    for n in 1..=MINTIME_MAX_STATES {
        for r in 1..=MINTIME_MAX_INPUTS {
            let mut dims = [n, r];
            let callbacks = mintime_parametric_callbacks {
                user: dims.as_mut_ptr().cast(),
                drift: Some(lag_drift),
                input_matrix: Some(lag_input),
                jacobian: Some(lag_jacobian),
                parameter_jacobian: None,
            };
            let (lo, hi) = (vec![-1.0; r], vec![1.0; r]);
            let (mut model, mut actual, mut sched, mut learner, mut plant) =
                (null_mut(), null_mut(), null_mut(), null_mut(), null_mut());
            let x0 = vec![0.0; n];
            // The model's state after u = +1 for 1 s: the target.
            let c = 2.0 * (1..=r).sum::<usize>() as f64;
            let mut xf = vec![0.0; n];
            xf[0] = c * (1.0 - (-1.0f64).exp());
            let mut times = vec![0.0; 256];
            let mut states = vec![0.0; 256 * n];
            let mut last = None;
            // SAFETY: live locals and handles made here; `dims` outlives them.
            unsafe {
                for m in [&mut model, &mut actual] {
                    ok(mintime_model_new_user_parametric(
                        n,
                        r,
                        lo.as_ptr(),
                        hi.as_ptr(),
                        specs.as_ptr(),
                        specs.len(),
                        &callbacks,
                        m,
                    ));
                }
                ok(set_param(actual, "theta0", 1.1));
                let dt = vec![1.0; r];
                let counts = vec![1usize; r];
                ok(mintime_schedule_new(
                    dt.as_ptr(),
                    counts.as_ptr(),
                    r,
                    &mut sched,
                ));
                ok(mintime_learner_new(
                    model,
                    x0.as_ptr(),
                    xf.as_ptr(),
                    n,
                    sched,
                    mintime_learner_kind::Exact as u32,
                    null(),
                    &mut learner,
                ));
                // 100 Hz: the trials of about 1 s give the padded
                // identification its 16 windows of 4 samples even at N = 1.
                ok(mintime_plant_new_simulated(
                    actual,
                    x0.as_ptr(),
                    n,
                    0.01,
                    0.0,
                    1,
                    &mut plant,
                ));
                for trial in 0..10 {
                    let samples = run_next_trial(learner, plant, trial, &mut times, &mut states);
                    let mut outcome = std::mem::MaybeUninit::<mintime_trial_outcome>::uninit();
                    ok(mintime_learner_record(
                        learner,
                        times.as_ptr(),
                        samples,
                        states.as_ptr(),
                        samples * n,
                        outcome.as_mut_ptr(),
                    ));
                    let outcome = outcome.assume_init();
                    last = Some((trial + 1, outcome));
                    if outcome.converged {
                        break;
                    }
                }
                mintime_plant_free(plant);
                mintime_learner_free(learner);
                mintime_schedule_free(sched);
                mintime_model_free(actual);
                mintime_model_free(model);
            }
            let (trials, outcome) = last.unwrap();
            println!("{n} states, {r} inputs: {trials} trials, {outcome:?}");
            assert!(
                outcome.converged && outcome.terminal_error <= 1e-9 && trials <= 3,
                "{n}, {r}: {outcome:?}"
            );
            // The plant (θ0 = 1.1) reaches the model's 1-s state at
            // −ln(1 − 1.1 (1 − e⁻¹)) / 1.1.
            let plant_tf = -(1.0 - 1.1 * (1.0 - (-1.0f64).exp())).ln() / 1.1;
            assert!(
                (outcome.tf - plant_tf).abs() <= 1e-9,
                "{n}, {r}: {} vs {plant_tf}",
                outcome.tf
            );
        }
    }
}

/// Issue 27, item 8: a dead sensor (every sample zero, or frozen at x0) and
/// a plant that started elsewhere are refused by both learners with
/// `MINTIME_STATUS_BAD_MEASUREMENT` and a message, never taken (the paper
/// learner used to report converged on trial 0).
#[test]
fn a_dead_sensor_or_a_wrong_start_is_a_bad_measurement() {
    for kind in [mintime_learner_kind::Paper, mintime_learner_kind::Exact] {
        let mut guess = [0.0; MINTIME_MAX_INTERVALS];
        let mut n = 0;
        let (mut model, mut initial, mut learner, mut plant) =
            (null_mut(), null_mut(), null_mut(), null_mut());
        let mut times = vec![0.0; MINTIME_MAX_SAMPLES];
        let mut states = vec![0.0; 4 * MINTIME_MAX_SAMPLES];
        // SAFETY: every pointer is a live local or a handle made here.
        unsafe {
            ok(mintime_model_new_acrobot(&mut model));
            ok(mintime_acrobot_initial_guess(
                guess.as_mut_ptr(),
                guess.len(),
                &mut n,
            ));
            ok(mintime_schedule_new(guess.as_ptr(), &n, 1, &mut initial));
            ok(mintime_learner_new(
                model,
                X0.as_ptr(),
                XF.as_ptr(),
                4,
                initial,
                kind as u32,
                null(),
                &mut learner,
            ));
            ok(mintime_plant_new_simulated(
                model,
                X0.as_ptr(),
                4,
                0.01,
                0.0,
                11,
                &mut plant,
            ));
            let samples = run_next_trial(learner, plant, 0, &mut times, &mut states);
            let measured = states[..4 * samples].to_vec();
            let cases: [(&str, Vec<f64>, &str); 3] = [
                (
                    "every sample zero",
                    vec![0.0; 4 * samples],
                    "dead or frozen sensor",
                ),
                (
                    "frozen at x0",
                    X0.iter().copied().cycle().take(4 * samples).collect(),
                    "dead or frozen sensor",
                ),
                (
                    "started 0.1 rad off",
                    measured
                        .iter()
                        .enumerate()
                        .map(|(i, x)| if i % 4 == 1 { x + 0.1 } else { *x })
                        .collect(),
                    "not the trial's initial state",
                ),
            ];
            for (what, bad, expected) in cases {
                let mut outcome = std::mem::MaybeUninit::<mintime_trial_outcome>::uninit();
                let status = mintime_learner_record(
                    learner,
                    times.as_ptr(),
                    samples,
                    bad.as_ptr(),
                    4 * samples,
                    outcome.as_mut_ptr(),
                );
                assert_eq!(status, mintime_status::BadMeasurement, "{kind:?}, {what}");
                let message = last_error();
                assert!(message.contains(expected), "{kind:?}, {what}: {message}");
            }
            // The learner is untouched: the good measurement is its trial 0.
            let mut outcome = std::mem::MaybeUninit::<mintime_trial_outcome>::uninit();
            ok(mintime_learner_record(
                learner,
                times.as_ptr(),
                samples,
                measured.as_ptr(),
                4 * samples,
                outcome.as_mut_ptr(),
            ));
            assert_eq!(outcome.assume_init().trial, 0);
            mintime_plant_free(plant);
            mintime_learner_free(learner);
            mintime_schedule_free(initial);
            mintime_model_free(model);
        }
    }
}
