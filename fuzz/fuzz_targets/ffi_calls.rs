//! The C ABI (`mintime-ffi`, library `mintime`) through structured call
//! sequences: handles of every kind (models, the acrobot and user plants
//! through callbacks that can fail or return NaN on a chosen call,
//! settings, schedules, solutions, learners, simulated plants) made,
//! used and freed in any order, with NULL pointers, wrong lengths, too
//! small buffers and any numbers.
//!
//! Bounded so that each input is fast: at most 48 calls per input, at most
//! 4 live handles per kind, and each solve, check, learner or plant run
//! gets an iteration limit of 1–3 (the target resets it before the call),
//! integrator tolerances of at least 1e-6 and a schedule of at most a few
//! seconds (longer ones are skipped for those calls; they are still made,
//! freed and evaluated); finite state entries of at most 50 in magnitude
//! (see `MAX_STATE`: absurd states are a known slow path).
//!
//! Asserted after every call: no panic (libFuzzer aborts on any panic,
//! even one the boundary would catch and turn into
//! `MINTIME_STATUS_PANIC`), the status is never `PANIC` and is a listed
//! code; a failure stores a message that starts with the function's name
//! and `mintime_last_error_status` equal to the status; out-parameters
//! are written on `OK` only (handles and scalars start as sentinels);
//! under the query-length convention a query writes the length only, a
//! too small buffer gets `BUFFER_TOO_SMALL` with the length and stays
//! untouched, and a large one gets exactly that many values; dimensions,
//! summaries and schedule evaluations are consistent (`input_at` writes
//! finite inputs, `tick_count` is the smallest `n` with `n·T ≥ tf`).
#![no_main]

use std::cell::Cell;
use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::ptr::{null, null_mut};

use arbitrary::Arbitrary;
use libfuzzer_sys::fuzz_target;
use mintime::*;

const MAX_CALLS: usize = 48;
const MAX_HANDLES: usize = 4;
/// Longest schedule a solve, check, learner or plant run is given (s).
const MAX_TF: f64 = 8.0;
/// Largest magnitude of a finite state entry given to a solve, check,
/// learner or plant (see `vector`).
const MAX_STATE: f64 = 50.0;
/// Most samples of a plant run or a synthetic measurement.
const MAX_RUN_SAMPLES: usize = 2048;

// ---------------------------------------------------------------- user plants

/// A user plant: a chain `ẋ_i = x_{i+1}`, `ẋ_{n-1} = −a x_0 + Σ u_j / (j+1)`.
/// Its callbacks fail (return `code`) or write NaN on call number `at`.
struct User {
    n: usize,
    r: usize,
    a: f64,
    calls: Cell<u32>,
    fail_at: Option<(u32, i32)>,
    nan_at: Option<u32>,
}

impl User {
    /// 0: go on; else the callback's return value; NaN written when asked.
    fn tick(&self) -> (c_int, bool) {
        let c = self.calls.get();
        self.calls.set(c.wrapping_add(1));
        if let Some((at, code)) = self.fail_at {
            if c == at {
                return (if code == 0 { 1 } else { code }, false);
            }
        }
        (0, self.nan_at == Some(c))
    }
}

unsafe extern "C" fn drift(user: *mut c_void, x: *const f64, xdot: *mut f64) -> c_int {
    // SAFETY: `user` is the `User` this target made for the model, alive
    // until every handle is freed; `x`, `xdot` hold `n` values.
    let u = unsafe { &*(user as *const User) };
    let (code, nan) = u.tick();
    if code != 0 {
        return code;
    }
    let n = u.n;
    // SAFETY: as above.
    let (x, xdot) = unsafe {
        (
            std::slice::from_raw_parts(x, n),
            std::slice::from_raw_parts_mut(xdot, n),
        )
    };
    for i in 0..n - 1 {
        xdot[i] = x[i + 1];
    }
    xdot[n - 1] = -u.a * x[0];
    if nan {
        xdot[0] = f64::NAN;
    }
    0
}

unsafe extern "C" fn input_matrix(user: *mut c_void, _x: *const f64, g: *mut f64) -> c_int {
    // SAFETY: as in `drift`; `g` holds `n × r` values.
    let u = unsafe { &*(user as *const User) };
    let (code, nan) = u.tick();
    if code != 0 {
        return code;
    }
    // SAFETY: as above.
    let g = unsafe { std::slice::from_raw_parts_mut(g, u.n * u.r) };
    g.fill(0.0);
    for j in 0..u.r {
        g[(u.n - 1) * u.r + j] = 1.0 / (j as f64 + 1.0);
    }
    if nan {
        g[0] = f64::NAN;
    }
    0
}

unsafe extern "C" fn jacobian(
    user: *mut c_void,
    _x: *const f64,
    _u: *const f64,
    jac: *mut f64,
) -> c_int {
    // SAFETY: as in `drift`; `jac` holds `n × n` values.
    let u = unsafe { &*(user as *const User) };
    let (code, nan) = u.tick();
    if code != 0 {
        return code;
    }
    let n = u.n;
    // SAFETY: as above.
    let jac = unsafe { std::slice::from_raw_parts_mut(jac, n * n) };
    jac.fill(0.0);
    for i in 0..n - 1 {
        jac[i * n + i + 1] = 1.0;
    }
    jac[(n - 1) * n] -= u.a;
    if nan {
        jac[0] = f64::NAN;
    }
    0
}

// ---------------------------------------------------------------- inputs

/// Any number: mostly plain, sometimes any bit pattern.
#[derive(Debug, Clone, Copy, Arbitrary)]
enum Num {
    Small(i16),
    Unit(u8),
    Bits(u64),
}

impl Num {
    fn get(self) -> f64 {
        match self {
            Num::Small(v) => v as f64 / 256.0,
            Num::Unit(v) => v as f64 / 255.0,
            Num::Bits(b) => f64::from_bits(b),
        }
    }
}

/// A length: right, off by one, zero, or any.
#[derive(Debug, Clone, Copy, Arbitrary)]
enum Len {
    Right,
    Less,
    More,
    Zero,
    Any(u8),
}

impl Len {
    fn of(self, right: usize) -> usize {
        match self {
            Len::Right => right,
            Len::Less => right.saturating_sub(1),
            Len::More => right + 1,
            Len::Zero => 0,
            Len::Any(v) => v as usize,
        }
    }
}

/// A state vector argument: the model's x0 or xf, any values, or NULL.
#[derive(Debug, Clone, Arbitrary)]
enum Vector {
    Rest,
    Up,
    Values(Vec<Num>),
    Null,
}

/// An interval duration: short plain values, or any number.
#[derive(Debug, Clone, Copy, Arbitrary)]
enum Interval {
    Plain(i8),
    Any(Num),
}

impl Interval {
    fn get(self) -> f64 {
        match self {
            Interval::Plain(v) => v as f64 / 64.0,
            Interval::Any(n) => n.get(),
        }
    }
}

/// A buffer under the query-length convention.
#[derive(Debug, Clone, Copy, Arbitrary)]
enum Buffer {
    Query,
    Exact,
    Short,
    Large,
    NullWithCap(u8),
    NullLen,
}

#[derive(Debug, Clone, Copy, Arbitrary)]
enum Name {
    Known(u8),
    Unknown,
    NotUtf8,
    Null,
}

const PARAMS: [&CStr; 10] = [
    c"m1", c"m2", c"l1", c"l2", c"lc1", c"lc2", c"i1", c"i2", c"g", c"u_max",
];

impl Name {
    fn get(self) -> Option<CString> {
        match self {
            Name::Known(i) => Some(PARAMS[i as usize % PARAMS.len()].to_owned()),
            Name::Unknown => Some(c"mass".to_owned()),
            Name::NotUtf8 => Some(CString::new(vec![0xff, 0xfe, b'm']).unwrap()),
            Name::Null => None,
        }
    }
}

#[derive(Debug, Clone, Arbitrary)]
enum Measured {
    /// The samples of the last plant run.
    LastRun {
        cut: Len,
        states: Len,
    },
    /// `n` samples evenly over `[0, tf]` of the learner's next schedule
    /// (or `tf` given), states from the values.
    Synthetic {
        n: u8,
        tf: Option<Num>,
        values: Vec<Num>,
        states: Len,
    },
    NullTimes,
}

/// Handle slots are indices `% (live + 1)`; the one past the end is NULL.
type Slot = u8;

#[derive(Debug, Clone, Arbitrary)]
enum Call {
    /// A whole problem at once: the acrobot with the paper's guess scaled
    /// by `(scale + 1) / 256`, or a user double integrator with `[-s, s]`;
    /// bounded settings; a learner of `kind` and a simulated plant on it.
    Problem {
        user: bool,
        scale: u8,
        kind: bool,
        iterations: u8,
    },
    /// Trials of learner `learner` on plant `plant`: next schedule, run,
    /// record (at most 3).
    LearnLoop {
        learner: Slot,
        plant: Slot,
        trials: u8,
    },
    ModelAcrobot {
        null_out: bool,
    },
    ModelUser {
        n: u8,
        r: u8,
        bounds: Vec<Num>,
        bounds_len: Len,
        null_callbacks: bool,
        missing_callback: Option<u8>,
        a: i8,
        fail_at: Option<(u16, i32)>,
        nan_at: Option<u16>,
    },
    ModelFree(Slot),
    ModelDims {
        model: Slot,
        null_n: bool,
        null_r: bool,
    },
    SetParam {
        model: Slot,
        name: Name,
        value: Num,
    },
    GetParam {
        model: Slot,
        name: Name,
        null_value: bool,
    },
    InitialGuess(Buffer),

    SettingsNew,
    SettingsFree(Slot),
    SetStrategy {
        settings: Slot,
        strategy: u8,
    },
    SetGains {
        settings: Slot,
        kr: Num,
        kn: Num,
    },
    SetIntegratorTol {
        settings: Slot,
        rtol: Num,
        atol: Num,
    },
    SetSolverTol {
        settings: Slot,
        feas: Num,
        opt: Num,
    },
    SetMaxIterations {
        settings: Slot,
        n: u16,
    },
    SetPmpRestarts {
        settings: Slot,
        n: u8,
    },
    SetLearnTol {
        settings: Slot,
        terminal: Num,
        step: Num,
    },

    ScheduleNew {
        intervals: Vec<Interval>,
        counts: Vec<u8>,
        counts_len: Len,
        paper: bool,
        null_intervals: bool,
    },
    ScheduleFree(Slot),
    SetBounds {
        schedule: Slot,
        lower: Vec<Num>,
        upper: Vec<Num>,
        n: Len,
    },
    ScheduleDims {
        schedule: Slot,
        null_out: bool,
    },
    ScheduleTf {
        schedule: Slot,
        null_out: bool,
    },
    Signed {
        schedule: Slot,
        input: u8,
        buffer: Buffer,
    },
    InputAt {
        schedule: Slot,
        t: Num,
        u_len: Len,
        null_u: bool,
    },
    InputAtTick {
        schedule: Slot,
        tick: u64,
        period: Num,
        u_len: Len,
    },
    TickCount {
        schedule: Slot,
        period: Num,
        null_out: bool,
    },

    Solve {
        model: Slot,
        x0: Vector,
        xf: Vector,
        n: Len,
        schedule: Slot,
        settings: Slot,
        iterations: u8,
        verified: bool,
        null_out: bool,
    },
    Check {
        model: Slot,
        x0: Vector,
        xf: Vector,
        n: Len,
        schedule: Slot,
        settings: Slot,
        null_out: bool,
    },
    SolutionFree(Slot),
    Summary {
        solution: Slot,
        null_out: bool,
    },
    SolutionSchedule {
        solution: Slot,
        null_out: bool,
    },
    Pmp {
        solution: Slot,
        null_out: bool,
    },

    LearnerNew {
        model: Slot,
        x0: Vector,
        xf: Vector,
        n: Len,
        schedule: Slot,
        kind: u8,
        settings: Slot,
        iterations: u8,
    },
    LearnerFree(Slot),
    NextSchedule {
        learner: Slot,
        null_out: bool,
    },
    Record {
        learner: Slot,
        measured: Measured,
        null_outcome: bool,
    },
    Progress {
        learner: Slot,
        null_trials: bool,
        null_converged: bool,
    },

    PlantNew {
        model: Slot,
        x0: Vector,
        n: Len,
        period: Num,
        noise: Num,
        seed: u64,
    },
    PlantFree(Slot),
    PlantRun {
        plant: Slot,
        trial: u16,
        schedule: Slot,
        buffer: Buffer,
    },

    LastError(Buffer),
    StatusName(u32),
    Version,
}

// ---------------------------------------------------------------- checks

const SENTINEL: usize = 0x5eed_5eed;

fn sentinel<T>() -> *mut T {
    SENTINEL as *mut T
}

fn last_error() -> String {
    let mut len = 0usize;
    // SAFETY: a query: NULL buffer, capacity 0, `len` writable.
    let s = unsafe { mintime_last_error(null_mut(), 0, &mut len) };
    assert_eq!(s, mintime_status::Ok);
    assert!(len >= 1);
    let mut buf = vec![1 as c_char; len];
    let mut len2 = 0usize;
    // SAFETY: `buf` holds `len` bytes.
    let s = unsafe { mintime_last_error(buf.as_mut_ptr(), len, &mut len2) };
    assert_eq!(s, mintime_status::Ok);
    assert_eq!(len2, len);
    assert_eq!(buf[len - 1], 0, "NUL-terminated");
    assert!(buf[..len - 1].iter().all(|&c| c != 0), "no inner NUL");
    // SAFETY: NUL-terminated, checked above.
    unsafe { CStr::from_ptr(buf.as_ptr()) }
        .to_string_lossy()
        .into_owned()
}

/// The checks every status gets.
fn status(function: &str, s: mintime_status) -> mintime_status {
    assert_ne!(s, mintime_status::Panic, "{function}: {}", last_error());
    let code = s as u32;
    assert!(code <= 19, "{function}: status {code}");
    // The name of a listed code is its own.
    // SAFETY: a static NUL-terminated string.
    let name = unsafe { CStr::from_ptr(mintime_status_name(code)) };
    assert_ne!(name, c"MINTIME_STATUS_UNKNOWN");
    if s != mintime_status::Ok {
        assert_eq!(mintime_last_error_status(), s, "{function}");
        let message = last_error();
        assert!(
            message.starts_with(&format!("{function}: ")),
            "{function}: {message:?}"
        );
        assert!(message.len() > function.len() + 2, "{message:?}");
    }
    s
}

/// A handle out-parameter: written on `OK` only, and then not NULL.
fn handle_out<T>(function: &str, s: mintime_status, out: *mut T) -> Option<*mut T> {
    if status(function, s) == mintime_status::Ok {
        assert!(!out.is_null() && out != sentinel(), "{function}: no handle");
        Some(out)
    } else {
        assert_eq!(out, sentinel(), "{function}: out written on failure");
        None
    }
}

// ---------------------------------------------------------------- state

#[derive(Default)]
struct Handles {
    models: Vec<*mut mintime_model>,
    /// The model's dimensions, as made.
    dims: Vec<(usize, usize)>,
    settings: Vec<*mut mintime_settings>,
    schedules: Vec<*mut mintime_schedule>,
    solutions: Vec<*mut mintime_solution>,
    learners: Vec<*mut mintime_learner>,
    plants: Vec<*mut mintime_plant>,
    /// The user plants' data: alive until every handle is gone.
    users: Vec<Box<User>>,
    /// The states of the plants' models, where known.
    plant_n: Vec<(*mut mintime_plant, usize)>,
    /// The last plant run: times, states (row-major), states per sample.
    last_run: Option<(Vec<f64>, Vec<f64>, usize)>,
}

fn pick<T>(v: &[*mut T], slot: Slot) -> *mut T {
    let i = slot as usize % (v.len() + 1);
    v.get(i).copied().unwrap_or(null_mut())
}

fn take<T>(v: &mut Vec<*mut T>, slot: Slot) -> *mut T {
    let i = slot as usize % (v.len() + 1);
    if i < v.len() {
        v.remove(i)
    } else {
        null_mut()
    }
}

fn keep<T>(v: &mut Vec<*mut T>, h: Option<*mut T>, free: unsafe extern "C" fn(*mut T)) {
    if let Some(h) = h {
        if v.len() < MAX_HANDLES {
            v.push(h);
        } else {
            // SAFETY: a live handle just made, freed once.
            unsafe { free(h) };
        }
    }
}

impl Drop for Handles {
    fn drop(&mut self) {
        // SAFETY: every handle is live and freed once; the models' user
        // data outlives them (dropped after this body).
        unsafe {
            for h in self.learners.drain(..) {
                mintime_learner_free(h);
            }
            for h in self.plants.drain(..) {
                mintime_plant_free(h);
            }
            for h in self.solutions.drain(..) {
                mintime_solution_free(h);
            }
            for h in self.schedules.drain(..) {
                mintime_schedule_free(h);
            }
            for h in self.settings.drain(..) {
                mintime_settings_free(h);
            }
            for h in self.models.drain(..) {
                mintime_model_free(h);
            }
            // NULL frees are no-ops.
            mintime_learner_free(null_mut());
            mintime_plant_free(null_mut());
            mintime_solution_free(null_mut());
            mintime_schedule_free(null_mut());
            mintime_settings_free(null_mut());
            mintime_model_free(null_mut());
        }
    }
}

fn vector(v: &Vector, n: usize, up: bool) -> Option<Vec<f64>> {
    let mut x = vec![0.0; n.max(1)];
    match v {
        Vector::Rest => {}
        Vector::Up => {
            if up {
                x[0] = std::f64::consts::PI;
            } else {
                x[0] = 0.5;
            }
        }
        Vector::Values(values) => {
            for (slot, v) in x.iter_mut().zip(values) {
                // Finite but absurd states (|x| = 1e200) make a solve
                // integrate its whole step budget with slow trigonometric
                // argument reduction: minutes per input (the reproducer
                // in fuzz/artifacts-found/ffi_calls/). Kept at most
                // MAX_STATE here; NaN and infinities pass.
                // `MINTIME_FUZZ_RAW_STATES=1` lifts the bound (to check a fix
                // with `scripts/fuzz.sh --found`).
                let v = v.get();
                *slot = if v.is_finite() && !raw_states() {
                    v.clamp(-MAX_STATE, MAX_STATE)
                } else {
                    v
                };
            }
        }
        Vector::Null => return None,
    }
    Some(x)
}

fn raw_states() -> bool {
    static RAW: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *RAW.get_or_init(|| std::env::var_os("MINTIME_FUZZ_RAW_STATES").is_some_and(|v| v == "1"))
}

fn ptr(v: &Option<Vec<f64>>) -> *const f64 {
    v.as_ref().map_or(null(), |v| v.as_ptr())
}

impl Handles {
    fn model_n(&self, model: *mut mintime_model) -> usize {
        self.models
            .iter()
            .position(|&m| m == model)
            .map_or(4, |i| self.dims[i].0)
    }

    /// The schedule's `tf` if it is short enough for a run (or NULL).
    fn short(&self, schedule: *const mintime_schedule) -> bool {
        if schedule.is_null() {
            return true;
        }
        let mut tf = f64::NAN;
        // SAFETY: a live schedule, `tf` writable.
        let s = unsafe { mintime_schedule_tf(schedule, &mut tf) };
        status("mintime_schedule_tf", s) == mintime_status::Ok && tf <= MAX_TF
    }

    /// Bounds a settings handle for a run: 1–3 iterations, at most one
    /// restart, tolerances of at least 1e-6. NULL settings (the defaults:
    /// 200 iterations at 1e-11) are replaced by a bounded fresh handle.
    fn bound(&mut self, settings: *mut mintime_settings, iterations: u8) -> *mut mintime_settings {
        let settings = if settings.is_null() {
            let mut out = sentinel();
            // SAFETY: `out` writable.
            let s = unsafe { mintime_settings_new(&mut out) };
            let h = handle_out("mintime_settings_new", s, out).expect("settings");
            keep(&mut self.settings, Some(h), mintime_settings_free);
            if !self.settings.contains(&h) {
                // No slot left: use the first live one instead.
                self.settings[0]
            } else {
                h
            }
        } else {
            settings
        };
        // SAFETY: a live settings handle.
        unsafe {
            let s = mintime_settings_set_max_iterations(settings, iterations as usize % 3 + 1);
            assert_eq!(
                status("mintime_settings_set_max_iterations", s),
                mintime_status::Ok
            );
            let s = mintime_settings_set_pmp_restarts(settings, iterations as usize / 128);
            assert_eq!(
                status("mintime_settings_set_pmp_restarts", s),
                mintime_status::Ok
            );
            let s = mintime_settings_set_integrator_tolerances(settings, 1e-6, 1e-6);
            assert_eq!(
                status("mintime_settings_set_integrator_tolerances", s),
                mintime_status::Ok
            );
        }
        settings
    }

    fn buffer_call(
        &self,
        function: &str,
        buffer: Buffer,
        mut call: impl FnMut(*mut f64, usize, *mut usize) -> mintime_status,
    ) {
        let mut len = SENTINEL;
        let s = status(function, call(null_mut(), 0, &mut len));
        if s != mintime_status::Ok {
            assert_eq!(len, SENTINEL, "{function}: len written on failure");
            return;
        }
        let needed = len;
        assert!(needed <= 1 << 20, "{function}: {needed}");
        let cap = match buffer {
            Buffer::Query => return,
            Buffer::Exact => needed,
            Buffer::Short if needed > 0 => needed - 1,
            Buffer::Short => return,
            Buffer::Large => needed + 3,
            Buffer::NullWithCap(c) => {
                let mut len = SENTINEL;
                let s = status(function, call(null_mut(), c as usize + 1, &mut len));
                assert_eq!(s, mintime_status::NullArgument, "{function}");
                return;
            }
            Buffer::NullLen => {
                let mut buf = vec![0.0; needed + 1];
                let s = status(function, call(buf.as_mut_ptr(), buf.len(), null_mut()));
                assert_eq!(s, mintime_status::NullArgument, "{function}");
                return;
            }
        };
        let mut buf = vec![-7.25f64; cap.max(1)];
        let mut len = SENTINEL;
        let s = status(function, call(buf.as_mut_ptr(), cap, &mut len));
        assert_eq!(len, needed, "{function}: the length changed");
        if cap < needed {
            assert_eq!(s, mintime_status::BufferTooSmall, "{function}");
            assert!(
                buf.iter().all(|&v| v == -7.25),
                "{function}: buffer touched"
            );
        } else {
            assert_eq!(s, mintime_status::Ok, "{function}");
            assert!(
                buf[needed..].iter().all(|&v| v == -7.25),
                "{function}: wrote past len"
            );
        }
    }

    unsafe fn call(&mut self, c: &Call) {
        match c {
            Call::Problem {
                user,
                scale,
                kind,
                iterations,
            } => unsafe { self.problem(*user, *scale, *kind, *iterations) },
            Call::LearnLoop {
                learner,
                plant,
                trials,
            } => {
                let l = pick(&self.learners, *learner);
                let p = pick(&self.plants, *plant);
                for _ in 0..(*trials % 3 + 1) {
                    let mut s = sentinel();
                    let st = unsafe { mintime_learner_next_schedule(l, &mut s) };
                    let Some(s) = handle_out("mintime_learner_next_schedule", st, s) else {
                        return;
                    };
                    let short = self.short(s);
                    let mut n = 0;
                    let st = if short {
                        unsafe { mintime_plant_run(p, 0, s, null_mut(), null_mut(), 0, &mut n) }
                    } else {
                        mintime_status::InvalidArgument
                    };
                    if st != mintime_status::Ok || n > MAX_RUN_SAMPLES {
                        if short {
                            status("mintime_plant_run", st);
                        }
                        unsafe { mintime_schedule_free(s) };
                        return;
                    }
                    let mut times = vec![0.0; n];
                    let mut states = vec![0.0; n * MINTIME_MAX_STATES];
                    let mut m = 0;
                    let st = unsafe {
                        mintime_plant_run(
                            p,
                            0,
                            s,
                            times.as_mut_ptr(),
                            states.as_mut_ptr(),
                            n,
                            &mut m,
                        )
                    };
                    unsafe { mintime_schedule_free(s) };
                    assert_eq!(status("mintime_plant_run", st), mintime_status::Ok);
                    let dim = self.plant_dims(p);
                    let mut outcome: mintime_trial_outcome = unsafe { std::mem::zeroed() };
                    let st = unsafe {
                        mintime_learner_record(
                            l,
                            times.as_ptr(),
                            n,
                            states.as_ptr(),
                            n * dim,
                            &mut outcome,
                        )
                    };
                    if status("mintime_learner_record", st) != mintime_status::Ok
                        || outcome.converged
                    {
                        return;
                    }
                }
            }
            Call::ModelAcrobot { null_out } => {
                if *null_out {
                    let s = unsafe { mintime_model_new_acrobot(null_mut()) };
                    assert_eq!(
                        status("mintime_model_new_acrobot", s),
                        mintime_status::NullArgument
                    );
                    return;
                }
                let mut out = sentinel();
                let s = unsafe { mintime_model_new_acrobot(&mut out) };
                let h = handle_out("mintime_model_new_acrobot", s, out);
                if self.models.len() < MAX_HANDLES {
                    if let Some(h) = h {
                        self.models.push(h);
                        self.dims.push((4, 1));
                    }
                } else if let Some(h) = h {
                    unsafe { mintime_model_free(h) };
                }
            }
            Call::ModelUser {
                n,
                r,
                bounds,
                bounds_len,
                null_callbacks,
                missing_callback,
                a,
                fail_at,
                nan_at,
            } => {
                let n = *n as usize % 11;
                let r = *r as usize % 4;
                let user = Box::new(User {
                    n: n.clamp(1, MINTIME_MAX_STATES),
                    r: r.clamp(1, MINTIME_MAX_INPUTS),
                    a: *a as f64 / 16.0,
                    calls: Cell::new(0),
                    fail_at: fail_at.map(|(at, code)| (at as u32, code)),
                    nan_at: nan_at.map(|at| at as u32),
                });
                // The call reads `r` values of each: the buffers hold them
                // (wrong lengths are the dimension arguments, never a
                // buffer shorter than the length passed).
                let _ = bounds_len;
                let mut lower = vec![-1.0; r.max(1)];
                let mut upper = vec![1.0; r.max(1)];
                for (i, v) in bounds.iter().enumerate() {
                    if i % 2 == 0 {
                        if let Some(l) = lower.get_mut(i / 2) {
                            *l = v.get();
                        }
                    } else if let Some(u) = upper.get_mut(i / 2) {
                        *u = v.get();
                    }
                }
                let mut callbacks = mintime_callbacks {
                    user: &*user as *const User as *mut c_void,
                    drift: Some(drift),
                    input_matrix: Some(input_matrix),
                    jacobian: Some(jacobian),
                };
                match missing_callback.map(|m| m % 3) {
                    Some(0) => callbacks.drift = None,
                    Some(1) => callbacks.input_matrix = None,
                    Some(_) => callbacks.jacobian = None,
                    None => {}
                }
                let mut out = sentinel();
                let s = unsafe {
                    mintime_model_new_user(
                        n,
                        r,
                        lower.as_ptr(),
                        upper.as_ptr(),
                        if *null_callbacks { null() } else { &callbacks },
                        &mut out,
                    )
                };
                let h = handle_out("mintime_model_new_user", s, out);
                if let Some(h) = h {
                    assert!((1..=MINTIME_MAX_STATES).contains(&n));
                    assert!((1..=MINTIME_MAX_INPUTS).contains(&r));
                    if self.models.len() < MAX_HANDLES {
                        self.models.push(h);
                        self.dims.push((n, r));
                    } else {
                        unsafe { mintime_model_free(h) };
                    }
                }
                self.users.push(user);
            }
            Call::ModelFree(slot) => {
                let i = *slot as usize % (self.models.len() + 1);
                if i < self.models.len() {
                    // Learners and plants keep their own copy.
                    let h = self.models.remove(i);
                    self.dims.remove(i);
                    unsafe { mintime_model_free(h) };
                }
            }
            Call::ModelDims {
                model,
                null_n,
                null_r,
            } => {
                let m = pick(&self.models, *model);
                let (mut n, mut r) = (SENTINEL, SENTINEL);
                let s = unsafe {
                    mintime_model_dims(
                        m,
                        if *null_n { null_mut() } else { &mut n },
                        if *null_r { null_mut() } else { &mut r },
                    )
                };
                if status("mintime_model_dims", s) == mintime_status::Ok {
                    let i = self.models.iter().position(|&x| x == m).unwrap();
                    if !*null_n {
                        assert_eq!(n, self.dims[i].0);
                    }
                    if !*null_r {
                        assert_eq!(r, self.dims[i].1);
                    }
                } else {
                    assert_eq!((n, r), (SENTINEL, SENTINEL));
                }
            }
            Call::SetParam { model, name, value } => {
                let m = pick(&self.models, *model);
                let name = name.get();
                let s = unsafe {
                    mintime_model_set_param(
                        m,
                        name.as_ref().map_or(null(), |n| n.as_ptr()),
                        value.get(),
                    )
                };
                if status("mintime_model_set_param", s) == mintime_status::Ok {
                    let mut back = f64::NAN;
                    let s = unsafe {
                        mintime_model_get_param(m, name.as_ref().unwrap().as_ptr(), &mut back)
                    };
                    assert_eq!(status("mintime_model_get_param", s), mintime_status::Ok);
                    assert_eq!(back.to_bits(), value.get().to_bits());
                }
            }
            Call::GetParam {
                model,
                name,
                null_value,
            } => {
                let m = pick(&self.models, *model);
                let name = name.get();
                let mut v = -7.25;
                let s = unsafe {
                    mintime_model_get_param(
                        m,
                        name.as_ref().map_or(null(), |n| n.as_ptr()),
                        if *null_value { null_mut() } else { &mut v },
                    )
                };
                if status("mintime_model_get_param", s) == mintime_status::Ok {
                    assert!(v.is_finite());
                } else {
                    assert_eq!(v, -7.25);
                }
            }
            Call::InitialGuess(b) => self.buffer_call(
                "mintime_acrobot_initial_guess",
                *b,
                |buf, cap, len| unsafe { mintime_acrobot_initial_guess(buf, cap, len) },
            ),

            Call::SettingsNew => {
                let mut out = sentinel();
                let s = unsafe { mintime_settings_new(&mut out) };
                let h = handle_out("mintime_settings_new", s, out);
                keep(&mut self.settings, h, mintime_settings_free);
            }
            Call::SettingsFree(slot) => unsafe {
                mintime_settings_free(take(&mut self.settings, *slot))
            },
            Call::SetStrategy { settings, strategy } => {
                let h = pick(&self.settings, *settings);
                let s = unsafe { mintime_settings_set_strategy(h, *strategy as u32 % 4) };
                status("mintime_settings_set_strategy", s);
            }
            Call::SetGains { settings, kr, kn } => {
                let h = pick(&self.settings, *settings);
                let s = unsafe { mintime_settings_set_gains(h, kr.get(), kn.get()) };
                status("mintime_settings_set_gains", s);
            }
            Call::SetIntegratorTol {
                settings,
                rtol,
                atol,
            } => {
                let h = pick(&self.settings, *settings);
                let s = unsafe {
                    mintime_settings_set_integrator_tolerances(h, rtol.get(), atol.get())
                };
                status("mintime_settings_set_integrator_tolerances", s);
            }
            Call::SetSolverTol {
                settings,
                feas,
                opt,
            } => {
                let h = pick(&self.settings, *settings);
                let s = unsafe { mintime_settings_set_solver_tolerances(h, feas.get(), opt.get()) };
                status("mintime_settings_set_solver_tolerances", s);
            }
            Call::SetMaxIterations { settings, n } => {
                let h = pick(&self.settings, *settings);
                let s = unsafe { mintime_settings_set_max_iterations(h, *n as usize) };
                status("mintime_settings_set_max_iterations", s);
            }
            Call::SetPmpRestarts { settings, n } => {
                let h = pick(&self.settings, *settings);
                let s = unsafe { mintime_settings_set_pmp_restarts(h, *n as usize) };
                status("mintime_settings_set_pmp_restarts", s);
            }
            Call::SetLearnTol {
                settings,
                terminal,
                step,
            } => {
                let h = pick(&self.settings, *settings);
                let s =
                    unsafe { mintime_settings_set_learn_tolerances(h, terminal.get(), step.get()) };
                status("mintime_settings_set_learn_tolerances", s);
            }

            Call::ScheduleNew {
                intervals,
                counts,
                counts_len,
                paper,
                null_intervals,
            } => {
                let (values, counts): (Vec<f64>, Vec<usize>) = if *paper {
                    let mut g = [0.0; 32];
                    let mut n = 0;
                    let s = unsafe { mintime_acrobot_initial_guess(g.as_mut_ptr(), 32, &mut n) };
                    assert_eq!(
                        status("mintime_acrobot_initial_guess", s),
                        mintime_status::Ok
                    );
                    (g[..n].to_vec(), vec![n])
                } else {
                    let values: Vec<f64> = intervals.iter().take(40).map(|i| i.get()).collect();
                    let mut c: Vec<usize> =
                        counts.iter().take(4).map(|&c| c as usize % 40).collect();
                    if c.is_empty() {
                        c.push(values.len());
                    }
                    (values, c)
                };
                let n_inputs = counts_len.of(counts.len()).min(8);
                // Enough room behind both pointers for what the call may read.
                let total: usize = counts.iter().take(n_inputs).sum();
                let mut buf = values.clone();
                buf.resize(total.max(values.len()).max(1), 0.25);
                let mut counts_buf = counts.clone();
                counts_buf.resize(n_inputs.max(counts.len()).max(1), 1);
                if counts_buf.iter().take(n_inputs).sum::<usize>() > buf.len() {
                    buf.resize(counts_buf.iter().take(n_inputs).sum(), 0.25);
                }
                let mut out = sentinel();
                let s = unsafe {
                    mintime_schedule_new(
                        if *null_intervals {
                            null()
                        } else {
                            buf.as_ptr()
                        },
                        counts_buf.as_ptr(),
                        n_inputs,
                        &mut out,
                    )
                };
                let h = handle_out("mintime_schedule_new", s, out);
                if let Some(h) = h {
                    let (mut inputs, mut intervals) = (0, 0);
                    let s = unsafe { mintime_schedule_dims(h, &mut inputs, &mut intervals) };
                    assert_eq!(status("mintime_schedule_dims", s), mintime_status::Ok);
                    assert_eq!(inputs, n_inputs);
                    assert_eq!(intervals, counts_buf[..n_inputs].iter().sum::<usize>());
                    assert!(intervals <= MINTIME_MAX_INTERVALS);
                    // Each input's signed intervals come back as given.
                    let mut at = 0;
                    for j in 0..n_inputs {
                        let mut back = [0.0; MINTIME_MAX_INTERVALS];
                        let mut len = 0;
                        let s = unsafe {
                            mintime_schedule_signed(h, j, back.as_mut_ptr(), back.len(), &mut len)
                        };
                        assert_eq!(status("mintime_schedule_signed", s), mintime_status::Ok);
                        assert_eq!(len, counts_buf[j]);
                        for k in 0..len {
                            assert_eq!(
                                back[k].to_bits(),
                                buf[at + k].to_bits(),
                                "input {j} interval {k}"
                            );
                        }
                        at += len;
                    }
                }
                keep(&mut self.schedules, h, mintime_schedule_free);
            }
            Call::ScheduleFree(slot) => unsafe {
                mintime_schedule_free(take(&mut self.schedules, *slot))
            },
            Call::SetBounds {
                schedule,
                lower,
                upper,
                n,
            } => {
                let h = pick(&self.schedules, *schedule);
                let mut inputs = 1;
                if !h.is_null() {
                    let s = unsafe { mintime_schedule_dims(h, &mut inputs, null_mut()) };
                    status("mintime_schedule_dims", s);
                }
                let n = n.of(inputs);
                let mut lo = vec![-1.0; n.max(1)];
                let mut hi = vec![1.0; n.max(1)];
                for (slot, v) in lo.iter_mut().zip(lower) {
                    *slot = v.get();
                }
                for (slot, v) in hi.iter_mut().zip(upper) {
                    *slot = v.get();
                }
                let s = unsafe { mintime_schedule_set_bounds(h, lo.as_ptr(), hi.as_ptr(), n) };
                if status("mintime_schedule_set_bounds", s) == mintime_status::Ok {
                    assert_eq!(n, inputs);
                    assert!(lo.iter().zip(&hi).take(n).all(|(l, h)| l < h));
                }
            }
            Call::ScheduleDims { schedule, null_out } => {
                let h = pick(&self.schedules, *schedule);
                let (mut a, mut b) = (SENTINEL, SENTINEL);
                let s = unsafe {
                    mintime_schedule_dims(h, if *null_out { null_mut() } else { &mut a }, &mut b)
                };
                if status("mintime_schedule_dims", s) == mintime_status::Ok {
                    assert!((1..=MINTIME_MAX_INPUTS).contains(&a) || *null_out);
                    assert!(b <= MINTIME_MAX_INTERVALS);
                } else {
                    assert_eq!((a, b), (SENTINEL, SENTINEL));
                }
            }
            Call::ScheduleTf { schedule, null_out } => {
                let h = pick(&self.schedules, *schedule);
                let mut tf = -7.25;
                let s =
                    unsafe { mintime_schedule_tf(h, if *null_out { null_mut() } else { &mut tf }) };
                if status("mintime_schedule_tf", s) == mintime_status::Ok {
                    assert!(tf.is_finite() && tf > 0.0, "{tf}");
                } else {
                    assert_eq!(tf, -7.25);
                }
            }
            Call::Signed {
                schedule,
                input,
                buffer,
            } => {
                let h = pick(&self.schedules, *schedule);
                self.buffer_call("mintime_schedule_signed", *buffer, |buf, cap, len| unsafe {
                    mintime_schedule_signed(h, *input as usize % 3, buf, cap, len)
                });
            }
            Call::InputAt {
                schedule,
                t,
                u_len,
                null_u,
            } => {
                let h = pick(&self.schedules, *schedule);
                let inputs = inputs_of(h);
                let len = u_len.of(inputs);
                let mut u = vec![-7.25; len.max(1)];
                let s = unsafe {
                    mintime_schedule_input_at(
                        h,
                        t.get(),
                        if *null_u { null_mut() } else { u.as_mut_ptr() },
                        len,
                    )
                };
                if status("mintime_schedule_input_at", s) == mintime_status::Ok {
                    assert!(len >= inputs);
                    assert!(u[..inputs].iter().all(|v| v.is_finite()), "{u:?}");
                } else {
                    assert!(u.iter().all(|&v| v == -7.25));
                }
            }
            Call::InputAtTick {
                schedule,
                tick,
                period,
                u_len,
            } => {
                let h = pick(&self.schedules, *schedule);
                let inputs = inputs_of(h);
                let len = u_len.of(inputs);
                let mut u = vec![-7.25; len.max(1)];
                let s = unsafe {
                    mintime_schedule_input_at_tick(h, *tick, period.get(), u.as_mut_ptr(), len)
                };
                if status("mintime_schedule_input_at_tick", s) == mintime_status::Ok {
                    assert!(len >= inputs);
                    assert!(u[..inputs].iter().all(|v| v.is_finite()), "{u:?}");
                    // The same as input_at at t = tick · T.
                    let mut w = vec![-7.25; len.max(1)];
                    let t = *tick as f64 * period.get();
                    let s = unsafe { mintime_schedule_input_at(h, t, w.as_mut_ptr(), len) };
                    if status("mintime_schedule_input_at", s) == mintime_status::Ok {
                        assert_eq!(u[..inputs], w[..inputs]);
                    }
                } else {
                    assert!(u.iter().all(|&v| v == -7.25));
                }
            }
            Call::TickCount {
                schedule,
                period,
                null_out,
            } => {
                let h = pick(&self.schedules, *schedule);
                let mut n = u64::MAX - 7;
                let s = unsafe {
                    mintime_schedule_tick_count(
                        h,
                        period.get(),
                        if *null_out { null_mut() } else { &mut n },
                    )
                };
                if status("mintime_schedule_tick_count", s) == mintime_status::Ok {
                    let mut tf = 0.0;
                    let s = unsafe { mintime_schedule_tf(h, &mut tf) };
                    assert_eq!(status("mintime_schedule_tf", s), mintime_status::Ok);
                    let p = period.get();
                    assert!(n as f64 * p >= tf, "{n} · {p} < {tf}");
                    assert!(
                        n == 0 || ((n - 1) as f64 * p) < tf,
                        "{n} · {p} not the smallest for {tf}"
                    );
                } else {
                    assert_eq!(n, u64::MAX - 7);
                }
            }

            Call::Solve {
                model,
                x0,
                xf,
                n,
                schedule,
                settings,
                iterations,
                verified,
                null_out,
            } => {
                let m = pick(&self.models, *model);
                let sched = pick(&self.schedules, *schedule);
                if !self.short(sched) {
                    return;
                }
                let st = pick(&self.settings, *settings);
                let st = self.bound(st, *iterations);
                let dim = self.model_n(m);
                let len = n.of(dim);
                let x0 = vector(x0, len.max(dim), false);
                let xf = vector(xf, len.max(dim), true);
                let mut out = sentinel();
                let out_ptr = if *null_out {
                    null_mut()
                } else {
                    &mut out as *mut _
                };
                let (name, s) = if *verified {
                    ("mintime_solve_verified", unsafe {
                        mintime_solve_verified(m, ptr(&x0), ptr(&xf), len, sched, st, out_ptr)
                    })
                } else {
                    ("mintime_solve", unsafe {
                        mintime_solve(m, ptr(&x0), ptr(&xf), len, sched, st, out_ptr)
                    })
                };
                if *null_out {
                    assert_ne!(status(name, s), mintime_status::Ok);
                    return;
                }
                let h = handle_out(name, s, out);
                if let Some(h) = h {
                    assert_eq!(len, dim);
                    self.check_solution(h, dim, *verified);
                }
                keep(&mut self.solutions, h, mintime_solution_free);
            }
            Call::Check {
                model,
                x0,
                xf,
                n,
                schedule,
                settings,
                null_out,
            } => {
                let m = pick(&self.models, *model);
                let sched = pick(&self.schedules, *schedule);
                if !self.short(sched) {
                    return;
                }
                let st = pick(&self.settings, *settings);
                let st = self.bound(st, 0);
                let dim = self.model_n(m);
                let len = n.of(dim);
                let x0 = vector(x0, len.max(dim), false);
                let xf = vector(xf, len.max(dim), true);
                let mut summary: mintime_pmp_summary = unsafe { std::mem::zeroed() };
                summary.n_states = SENTINEL;
                let s = unsafe {
                    mintime_check(
                        m,
                        ptr(&x0),
                        ptr(&xf),
                        len,
                        sched,
                        st,
                        if *null_out { null_mut() } else { &mut summary },
                    )
                };
                if status("mintime_check", s) == mintime_status::Ok {
                    assert_eq!(summary.n_states, dim);
                    assert!(summary.sign_failures <= summary.intervals);
                    assert!(summary.crossing_failures <= summary.intervals);
                } else {
                    assert_eq!(summary.n_states, SENTINEL);
                }
            }
            Call::SolutionFree(slot) => unsafe {
                mintime_solution_free(take(&mut self.solutions, *slot))
            },
            Call::Summary { solution, null_out } => {
                let h = pick(&self.solutions, *solution);
                let mut summary: mintime_solution_summary = unsafe { std::mem::zeroed() };
                summary.n_states = SENTINEL;
                let s = unsafe {
                    mintime_solution_get_summary(
                        h,
                        if *null_out { null_mut() } else { &mut summary },
                    )
                };
                if status("mintime_solution_get_summary", s) != mintime_status::Ok {
                    assert_eq!(summary.n_states, SENTINEL);
                }
            }
            Call::SolutionSchedule { solution, null_out } => {
                let h = pick(&self.solutions, *solution);
                let mut out = sentinel();
                let s = unsafe {
                    mintime_solution_schedule(h, if *null_out { null_mut() } else { &mut out })
                };
                let h = handle_out("mintime_solution_schedule", s, out);
                keep(&mut self.schedules, h, mintime_schedule_free);
            }
            Call::Pmp { solution, null_out } => {
                let h = pick(&self.solutions, *solution);
                let mut summary: mintime_pmp_summary = unsafe { std::mem::zeroed() };
                summary.n_states = SENTINEL;
                let s = unsafe {
                    mintime_solution_get_pmp(h, if *null_out { null_mut() } else { &mut summary })
                };
                if status("mintime_solution_get_pmp", s) != mintime_status::Ok {
                    assert_eq!(summary.n_states, SENTINEL);
                } else {
                    assert!(summary.n_states <= MINTIME_MAX_STATES);
                }
            }

            Call::LearnerNew {
                model,
                x0,
                xf,
                n,
                schedule,
                kind,
                settings,
                iterations,
            } => {
                let m = pick(&self.models, *model);
                let sched = pick(&self.schedules, *schedule);
                if !self.short(sched) {
                    return;
                }
                let st = pick(&self.settings, *settings);
                let st = self.bound(st, *iterations);
                let dim = self.model_n(m);
                let len = n.of(dim);
                let x0 = vector(x0, len.max(dim), false);
                let xf = vector(xf, len.max(dim), true);
                let mut out = sentinel();
                let s = unsafe {
                    mintime_learner_new(
                        m,
                        ptr(&x0),
                        ptr(&xf),
                        len,
                        sched,
                        *kind as u32 % 3,
                        st,
                        &mut out,
                    )
                };
                let h = handle_out("mintime_learner_new", s, out);
                if let Some(h) = h {
                    let (mut trials, mut converged) = (SENTINEL, true);
                    let s = unsafe { mintime_learner_progress(h, &mut trials, &mut converged) };
                    assert_eq!(status("mintime_learner_progress", s), mintime_status::Ok);
                    assert_eq!((trials, converged), (0, false));
                }
                keep(&mut self.learners, h, mintime_learner_free);
            }
            Call::LearnerFree(slot) => unsafe {
                mintime_learner_free(take(&mut self.learners, *slot))
            },
            Call::NextSchedule { learner, null_out } => {
                let l = pick(&self.learners, *learner);
                let mut out = sentinel();
                let s = unsafe {
                    mintime_learner_next_schedule(l, if *null_out { null_mut() } else { &mut out })
                };
                let h = handle_out("mintime_learner_next_schedule", s, out);
                if *null_out {
                    return;
                }
                keep(&mut self.schedules, h, mintime_schedule_free);
            }
            Call::Record {
                learner,
                measured,
                null_outcome,
            } => {
                let l = pick(&self.learners, *learner);
                let (times, states, states_len) = match measured {
                    Measured::NullTimes => (None, vec![0.0; 4], 4),
                    Measured::LastRun { cut, states } => {
                        let Some((t, x, n)) = &self.last_run else {
                            return;
                        };
                        let k = cut.of(t.len()).min(t.len());
                        let len = states.of(k * n);
                        let mut x = x.clone();
                        x.resize(len.max(1), 0.0);
                        (Some(t[..k].to_vec()), x, len)
                    }
                    Measured::Synthetic {
                        n,
                        tf,
                        values,
                        states,
                    } => {
                        let tf = match tf {
                            Some(v) => v.get(),
                            None => {
                                // The learner's next schedule's final time.
                                let mut s = null_mut();
                                let st = unsafe { mintime_learner_next_schedule(l, &mut s) };
                                if st != mintime_status::Ok {
                                    status("mintime_learner_next_schedule", st);
                                    1.0
                                } else {
                                    let mut tf = 1.0;
                                    unsafe {
                                        mintime_schedule_tf(s, &mut tf);
                                        mintime_schedule_free(s);
                                    }
                                    tf
                                }
                            }
                        };
                        let n = (*n as usize).min(MAX_RUN_SAMPLES);
                        let t: Vec<f64> = (0..n)
                            .map(|i| {
                                if i + 1 == n {
                                    tf
                                } else {
                                    tf * i as f64 / (n.max(2) - 1) as f64
                                }
                            })
                            .collect();
                        let dim = 4;
                        let len = states.of(n * dim);
                        let mut x = vec![0.0; len.max(1)];
                        for (slot, v) in x.iter_mut().zip(values.iter().cycle()) {
                            *slot = v.get();
                        }
                        if values.is_empty() {
                            x.fill(0.0);
                        }
                        (Some(t), x, len)
                    }
                };
                let n_samples = times.as_ref().map_or(3, |t| t.len());
                let mut outcome: mintime_trial_outcome = unsafe { std::mem::zeroed() };
                outcome.trial = SENTINEL;
                let (mut before, mut c) = (0, false);
                let progress_ok = !l.is_null()
                    && unsafe { mintime_learner_progress(l, &mut before, &mut c) }
                        == mintime_status::Ok;
                let s = unsafe {
                    mintime_learner_record(
                        l,
                        times.as_ref().map_or(null(), |t| t.as_ptr()),
                        n_samples,
                        states.as_ptr(),
                        states_len,
                        if *null_outcome {
                            null_mut()
                        } else {
                            &mut outcome
                        },
                    )
                };
                let ok = status("mintime_learner_record", s) == mintime_status::Ok;
                if ok && !*null_outcome {
                    assert_eq!(outcome.trial, before);
                    assert!(outcome.terminal_error.is_finite() && outcome.terminal_error >= 0.0);
                    assert!(
                        outcome.terminal_error
                            <= outcome.terminal_error_l1 * (1.0 + 1e-12) + 1e-300
                    );
                } else if !ok {
                    assert_eq!(outcome.trial, SENTINEL);
                }
                if progress_ok {
                    let mut after = SENTINEL;
                    let s = unsafe { mintime_learner_progress(l, &mut after, &mut c) };
                    assert_eq!(status("mintime_learner_progress", s), mintime_status::Ok);
                    if ok {
                        assert_eq!(after, before + 1);
                    } else if matches!(
                        s,
                        mintime_status::NonFinite
                            | mintime_status::BadMeasurement
                            | mintime_status::DimensionMismatch
                            | mintime_status::Capacity
                    ) {
                        assert_eq!(after, before, "a refused measurement changes nothing");
                    }
                }
            }
            Call::Progress {
                learner,
                null_trials,
                null_converged,
            } => {
                let l = pick(&self.learners, *learner);
                let (mut t, mut c) = (SENTINEL, false);
                let s = unsafe {
                    mintime_learner_progress(
                        l,
                        if *null_trials { null_mut() } else { &mut t },
                        if *null_converged { null_mut() } else { &mut c },
                    )
                };
                if status("mintime_learner_progress", s) != mintime_status::Ok {
                    assert_eq!(t, SENTINEL);
                }
            }

            Call::PlantNew {
                model,
                x0,
                n,
                period,
                noise,
                seed,
            } => {
                let m = pick(&self.models, *model);
                let dim = self.model_n(m);
                let len = n.of(dim);
                let x0 = vector(x0, len.max(dim), false);
                let mut out = sentinel();
                let s = unsafe {
                    mintime_plant_new_simulated(
                        m,
                        ptr(&x0),
                        len,
                        period.get(),
                        noise.get(),
                        *seed,
                        &mut out,
                    )
                };
                let h = handle_out("mintime_plant_new_simulated", s, out);
                keep(&mut self.plants, h, mintime_plant_free);
            }
            Call::PlantFree(slot) => unsafe { mintime_plant_free(take(&mut self.plants, *slot)) },
            Call::PlantRun {
                plant,
                trial,
                schedule,
                buffer,
            } => {
                let p = pick(&self.plants, *plant);
                let sched = pick(&self.schedules, *schedule);
                if !self.short(sched) {
                    return;
                }
                // Query first (the run is deterministic), then per `buffer`.
                let mut n = SENTINEL;
                let s = unsafe {
                    mintime_plant_run(p, *trial as usize, sched, null_mut(), null_mut(), 0, &mut n)
                };
                if status("mintime_plant_run", s) != mintime_status::Ok {
                    assert_eq!(n, SENTINEL);
                    return;
                }
                assert!((1..=MINTIME_MAX_SAMPLES).contains(&n), "{n}");
                if n > MAX_RUN_SAMPLES {
                    return;
                }
                let dim = 8;
                let cap = match buffer {
                    Buffer::Short => n - 1,
                    Buffer::Query => return,
                    Buffer::Large => n + 2,
                    _ => n,
                };
                let mut times = vec![-7.25; cap.max(1)];
                let mut states = vec![-7.25; cap.max(1) * dim];
                let mut m = SENTINEL;
                let s = unsafe {
                    mintime_plant_run(
                        p,
                        *trial as usize,
                        sched,
                        times.as_mut_ptr(),
                        states.as_mut_ptr(),
                        cap,
                        &mut m,
                    )
                };
                let s = status("mintime_plant_run", s);
                assert_eq!(m, n, "the same run gives the same samples");
                if cap < n {
                    assert_eq!(s, mintime_status::BufferTooSmall);
                    assert!(times.iter().all(|&v| v == -7.25));
                    return;
                }
                assert_eq!(s, mintime_status::Ok);
                assert_eq!(times[0], 0.0);
                assert!(times[..n].windows(2).all(|w| w[0] < w[1]), "times increase");
                assert!(times[n..].iter().all(|&v| v == -7.25));
                // States per sample: the plant's model's (written as N per row).
                let per = states[..]
                    .iter()
                    .rposition(|&v| v != -7.25)
                    .map_or(0, |last| last / n + 1);
                let per = per.clamp(1, dim);
                self.last_run = Some((times[..n].to_vec(), states[..n * per].to_vec(), per));
            }

            Call::LastError(b) => {
                // As bytes through the same convention, in `c_char`s.
                let mut len = SENTINEL;
                let s = unsafe { mintime_last_error(null_mut(), 0, &mut len) };
                assert_eq!(s, mintime_status::Ok);
                let cap = match b {
                    Buffer::Query => return,
                    Buffer::Short => len - 1,
                    Buffer::NullWithCap(c) => {
                        let s =
                            unsafe { mintime_last_error(null_mut(), *c as usize + 1, &mut len) };
                        assert_eq!(s, mintime_status::NullArgument);
                        return;
                    }
                    Buffer::NullLen => {
                        let mut buf = [0 as c_char; 4];
                        let s = unsafe { mintime_last_error(buf.as_mut_ptr(), 4, null_mut()) };
                        assert_eq!(s, mintime_status::NullArgument);
                        return;
                    }
                    _ => len + 1,
                };
                let before = mintime_last_error_status();
                let mut buf = vec![7 as c_char; cap.max(1)];
                let mut len2 = SENTINEL;
                let s = unsafe { mintime_last_error(buf.as_mut_ptr(), cap, &mut len2) };
                assert_eq!(len2, len);
                if cap < len {
                    assert_eq!(s, mintime_status::BufferTooSmall);
                    assert!(buf.iter().all(|&c| c == 7));
                } else {
                    assert_eq!(s, mintime_status::Ok);
                }
                assert_eq!(
                    mintime_last_error_status(),
                    before,
                    "never changes the last error"
                );
            }
            Call::StatusName(code) => {
                let name = unsafe { CStr::from_ptr(mintime_status_name(*code)) };
                let known = *code <= 19 || *code == 100;
                assert_eq!(name != c"MINTIME_STATUS_UNKNOWN", known, "{code}");
                assert!(name.to_bytes().starts_with(b"MINTIME_STATUS_"));
            }
            Call::Version => {
                let v = unsafe { CStr::from_ptr(mintime_version()) };
                assert!(!v.to_bytes().is_empty());
            }
        }
    }

    /// The states of a plant's model (remembered when the plant was made
    /// by `problem`; 4 otherwise).
    fn plant_dims(&self, p: *mut mintime_plant) -> usize {
        self.plant_n
            .iter()
            .find(|(q, _)| *q == p)
            .map_or(4, |(_, n)| *n)
    }

    unsafe fn problem(&mut self, user: bool, scale: u8, kind: bool, iterations: u8) {
        let scale = (scale as f64 + 1.0) / 256.0;
        let mut model = sentinel();
        let (n, signed): (usize, Vec<f64>) = if user {
            let data = Box::new(User {
                n: 2,
                r: 1,
                a: 0.0,
                calls: Cell::new(0),
                fail_at: None,
                nan_at: None,
            });
            let callbacks = mintime_callbacks {
                user: &*data as *const User as *mut c_void,
                drift: Some(drift),
                input_matrix: Some(input_matrix),
                jacobian: Some(jacobian),
            };
            let s = unsafe { mintime_model_new_user(2, 1, &-1.0, &1.0, &callbacks, &mut model) };
            assert_eq!(status("mintime_model_new_user", s), mintime_status::Ok);
            self.users.push(data);
            (2, vec![-4.0 * scale, 4.0 * scale])
        } else {
            let s = unsafe { mintime_model_new_acrobot(&mut model) };
            assert_eq!(status("mintime_model_new_acrobot", s), mintime_status::Ok);
            let mut g = [0.0; 32];
            let mut len = 0;
            let s = unsafe { mintime_acrobot_initial_guess(g.as_mut_ptr(), 32, &mut len) };
            assert_eq!(
                status("mintime_acrobot_initial_guess", s),
                mintime_status::Ok
            );
            (4, g[..len].iter().map(|v| v * scale).collect())
        };
        if model == sentinel() {
            return;
        }
        let counts = [signed.len()];
        let mut schedule = sentinel();
        let s = unsafe { mintime_schedule_new(signed.as_ptr(), counts.as_ptr(), 1, &mut schedule) };
        assert_eq!(status("mintime_schedule_new", s), mintime_status::Ok);
        let settings = self.bound(null_mut(), iterations);
        let x0 = vec![0.0; n];
        let mut xf = vec![0.0; n];
        xf[0] = if user {
            0.5
        } else {
            std::f64::consts::PI * scale
        };
        let mut learner = sentinel();
        let s = unsafe {
            mintime_learner_new(
                model,
                x0.as_ptr(),
                xf.as_ptr(),
                n,
                schedule,
                kind as u32,
                settings,
                &mut learner,
            )
        };
        let learner = handle_out("mintime_learner_new", s, learner);
        let mut plant = sentinel();
        let s =
            unsafe { mintime_plant_new_simulated(model, x0.as_ptr(), n, 0.01, 0.0, 1, &mut plant) };
        let plant = handle_out("mintime_plant_new_simulated", s, plant);
        if let Some(p) = plant {
            self.plant_n.push((p, n));
        }
        // The new handles go first, so that slot 0 names them.
        for (v, h) in [(&mut self.learners, learner)] {
            if let Some(h) = h {
                v.insert(0, h);
                if v.len() > MAX_HANDLES {
                    unsafe { mintime_learner_free(v.pop().unwrap()) };
                }
            }
        }
        if let Some(h) = plant {
            self.plants.insert(0, h);
            if self.plants.len() > MAX_HANDLES {
                unsafe { mintime_plant_free(self.plants.pop().unwrap()) };
            }
        }
        self.schedules.insert(0, schedule);
        if self.schedules.len() > MAX_HANDLES {
            unsafe { mintime_schedule_free(self.schedules.pop().unwrap()) };
        }
        self.models.insert(0, model);
        self.dims.insert(0, (n, 1));
        if self.models.len() > MAX_HANDLES {
            unsafe { mintime_model_free(self.models.pop().unwrap()) };
            self.dims.pop();
        }
    }

    fn check_solution(&self, h: *mut mintime_solution, dim: usize, verified: bool) {
        let mut summary: mintime_solution_summary = unsafe { std::mem::zeroed() };
        // SAFETY: a live solution, `summary` writable.
        let s = unsafe { mintime_solution_get_summary(h, &mut summary) };
        assert_eq!(
            status("mintime_solution_get_summary", s),
            mintime_status::Ok
        );
        // SAFETY: the outcome is a `u32` in C; read it as one.
        let outcome = unsafe { *(&summary.outcome as *const mintime_outcome as *const u32) };
        assert!(outcome <= 2, "outcome {outcome}");
        assert_eq!(summary.n_states, dim);
        assert!(summary.intervals <= MINTIME_MAX_INTERVALS);
        assert!(
            summary.tf.is_finite() && summary.tf >= 0.0,
            "{}",
            summary.tf
        );
        let mut pmp: mintime_pmp_summary = unsafe { std::mem::zeroed() };
        // SAFETY: as above.
        let s = unsafe { mintime_solution_get_pmp(h, &mut pmp) };
        let s = status("mintime_solution_get_pmp", s);
        if verified {
            assert_eq!(s, mintime_status::Ok);
            assert_eq!(pmp.n_states, dim);
        } else {
            assert_eq!(s, mintime_status::Unavailable);
        }
    }
}

fn inputs_of(h: *const mintime_schedule) -> usize {
    if h.is_null() {
        return 1;
    }
    let mut inputs = 1;
    // SAFETY: a live schedule.
    let s = unsafe { mintime_schedule_dims(h, &mut inputs, null_mut()) };
    status("mintime_schedule_dims", s);
    inputs
}

fuzz_target!(|calls: Vec<Call>| {
    let mut handles = Handles::default();
    for c in calls.iter().take(MAX_CALLS) {
        // SAFETY: every pointer passed is NULL, a live handle of the right
        // kind, or a buffer of the length passed (or longer).
        unsafe { handles.call(c) };
    }
});
