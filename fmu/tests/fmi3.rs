//! The FMI 3.0 functions in-process, through the generic functions the
//! exported `fmi3…` symbols call: the function list against the header,
//! instantiation tokens, configuration mode and the structural parameter,
//! array accessors and their value counts, the state machine, and the
//! learner's early return and event mode at its switching instants. (The
//! packed binaries are tested through fmpy in `fmu/python/tests`.)

use std::ffi::{CStr, CString};
use std::ptr::null_mut;
use std::sync::Mutex;

use mintime_fmu::acrobot::{self as plant_fmu, AcrobotFmu};
use mintime_fmu::export3 as ex;
use mintime_fmu::fmi3::*;
use mintime_fmu::instance::{mask, Instance};
use mintime_fmu::learner::{vr, LearnerFmu};
use mintime_fmu::model::{Model, Standard};
use mintime_fmu::view::Type3;

/// Every message logged through [`log`], as `(status, message)`.
static LOG: Mutex<Vec<(u32, String)>> = Mutex::new(Vec::new());

unsafe extern "C" fn log(
    _env: fmi3InstanceEnvironment,
    status: fmi3Status,
    _category: fmi3String,
    message: fmi3String,
) {
    let m = unsafe { CStr::from_ptr(message) }
        .to_string_lossy()
        .into_owned();
    LOG.lock().unwrap().push((status, m));
}

/// Whether a message containing `text` was logged since `from`.
fn logged(from: usize, text: &str) -> bool {
    LOG.lock().unwrap()[from..]
        .iter()
        .any(|(_, m)| m.contains(text))
}

fn mark() -> usize {
    LOG.lock().unwrap().len()
}

struct Slave<M: Model> {
    c: fmi3Instance,
    _m: core::marker::PhantomData<M>,
}

impl<M: Model> Slave<M> {
    fn with(token: &str, name: &CStr, event_mode: bool, early_return: bool) -> Option<Self> {
        let token = CString::new(token).unwrap();
        let c = unsafe {
            ex::instantiate_co_simulation::<M>(
                name.as_ptr(),
                token.as_ptr(),
                core::ptr::null(),
                false,
                false,
                event_mode,
                early_return,
                core::ptr::null(),
                0,
                null_mut(),
                Some(log),
                None,
            )
        };
        (!c.is_null()).then_some(Self {
            c,
            _m: core::marker::PhantomData,
        })
    }

    fn new(event_mode: bool, early_return: bool) -> Self {
        Self::with(
            &M::info().token(Standard::Fmi3),
            c"test",
            event_mode,
            early_return,
        )
        .expect("instantiate")
    }

    fn call(&self, f: fn(&mut Instance<M>) -> u32, name: &'static str) -> fmi3Status {
        unsafe { ex::call::<M>(self.c, name, f) }
    }

    fn init(&self) -> fmi3Status {
        let s = unsafe { ex::enter_initialization_mode::<M>(self.c, false, 0.0, 0.0, false, 0.0) };
        if s != fmi3OK {
            return s;
        }
        self.call(
            Instance::exit_initialization_mode,
            "fmi3ExitInitializationMode",
        )
    }

    fn get_f64(&self, vrs: &[u32], n: usize) -> Result<Vec<f64>, fmi3Status> {
        let mut out = vec![0.0; n];
        let s = unsafe {
            ex::get::<M, f64>(
                self.c,
                "fmi3GetFloat64",
                Type3::Float64,
                vrs.as_ptr(),
                vrs.len(),
                out.as_mut_ptr(),
                n,
                ex::to_float64,
            )
        };
        if s == fmi3OK {
            Ok(out)
        } else {
            Err(s)
        }
    }

    fn set_f64(&self, vrs: &[u32], values: &[f64]) -> fmi3Status {
        unsafe {
            ex::set::<M, f64>(
                self.c,
                "fmi3SetFloat64",
                Type3::Float64,
                vrs.as_ptr(),
                vrs.len(),
                values.as_ptr(),
                values.len(),
                ex::from_float64,
            )
        }
    }

    fn set_u64(&self, vr: u32, value: u64) -> fmi3Status {
        unsafe {
            ex::set::<M, u64>(
                self.c,
                "fmi3SetUInt64",
                Type3::UInt64,
                &vr,
                1,
                &value,
                1,
                ex::from_uint64,
            )
        }
    }

    fn get_bool(&self, vr: u32) -> bool {
        let mut b = false;
        let s = unsafe {
            ex::get::<M, bool>(
                self.c,
                "fmi3GetBoolean",
                Type3::Boolean,
                &vr,
                1,
                &mut b,
                1,
                ex::to_boolean,
            )
        };
        assert_eq!(s, fmi3OK);
        b
    }

    /// `fmi3DoStep`: status, event, early return, last successful time.
    fn step(&self, t: f64, h: f64) -> (fmi3Status, bool, bool, f64) {
        let (mut event, mut terminate, mut early, mut last) = (false, true, false, f64::NAN);
        let s = unsafe {
            ex::do_step::<M>(
                self.c,
                t,
                h,
                false,
                &mut event,
                &mut terminate,
                &mut early,
                &mut last,
            )
        };
        assert!(!terminate);
        (s, event, early, last)
    }
}

impl<M: Model> Drop for Slave<M> {
    fn drop(&mut self) {
        unsafe { mintime_fmu::export::free_instance::<M>(self.c) }
    }
}

#[test]
fn the_exported_functions_are_the_headers() {
    let header = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/include/fmi3FunctionTypes.h"
    ))
    .unwrap();
    let mut names: Vec<&str> = header
        .split("typedef ")
        .skip(1)
        .filter_map(|t| {
            let end = t.find("TYPE")?;
            let start = t[..end].rfind(|c: char| !(c.is_alphanumeric() || c == '_'))? + 1;
            let name = &t[start..end];
            name.starts_with("fmi3").then_some(name)
        })
        .collect();
    names.dedup();
    let mut ours = ex::FUNCTIONS.to_vec();
    ours.sort_unstable();
    names.sort_unstable();
    assert_eq!(ours, names);
    let v = unsafe { CStr::from_ptr(ex::get_version()) };
    assert_eq!(v.to_str().unwrap(), "3.0");
}

#[test]
fn tokens_select_the_fmu_and_the_version() {
    let from = mark();
    // The FMI 2.0 GUID is not an FMI 3.0 token.
    assert!(Slave::<AcrobotFmu>::with(&AcrobotFmu::info().guid(), c"a", false, false).is_none());
    assert!(logged(from, "instantiationToken"));
    assert!(Slave::<AcrobotFmu>::with("{nope}", c"a", false, false).is_none());
    assert!(Slave::<AcrobotFmu>::with(
        &AcrobotFmu::info().token(Standard::Fmi3),
        c"",
        false,
        false
    )
    .is_none());
    let null = unsafe {
        ex::instantiate_co_simulation::<AcrobotFmu>(
            core::ptr::null(),
            c"x".as_ptr(),
            core::ptr::null(),
            false,
            false,
            false,
            false,
            core::ptr::null(),
            0,
            null_mut(),
            Some(log),
            None,
        )
    };
    assert!(null.is_null());
    let me =
        unsafe { ex::instantiate_refused("fmi3InstantiateModelExchange", null_mut(), Some(log)) };
    assert!(me.is_null() && logged(from, "co-simulation only"));
    // Intermediate variables are refused (no intermediate updates).
    let token = CString::new(AcrobotFmu::info().token(Standard::Fmi3)).unwrap();
    let wanted = [plant_fmu::vr::STATE];
    let c = unsafe {
        ex::instantiate_co_simulation::<AcrobotFmu>(
            c"x".as_ptr(),
            token.as_ptr(),
            core::ptr::null(),
            false,
            false,
            false,
            false,
            wanted.as_ptr(),
            1,
            null_mut(),
            Some(log),
            None,
        )
    };
    assert!(c.is_null() && logged(from, "providesIntermediateUpdate = false"));
    assert_ne!(
        LearnerFmu::info().token(Standard::Fmi3),
        LearnerFmu::info().guid()
    );
}

#[test]
fn the_plant_runs_as_under_fmi2_and_refuses_out_of_state_calls() {
    let s = Slave::<AcrobotFmu>::new(false, false);
    let from = mark();
    assert_eq!(s.step(0.0, 0.01).0, fmi3Error);
    assert!(logged(from, "fmi3DoStep: illegal call sequence"));
    assert_eq!(s.get_f64(&[plant_fmu::vr::STATE], 1), Err(fmi3Error));
    // Types no variable has: nothing to set is a success (a set is allowed
    // here, a get is not), a value reference is refused by its type.
    let none = |f, allowed, vrs: &[u32]| unsafe {
        ex::absent_type::<AcrobotFmu>(
            s.c,
            f,
            allowed,
            Type3::Binary,
            vrs.as_ptr(),
            vrs.len(),
            vrs.len(),
        )
    };
    assert_eq!(none("fmi3SetBinary", mask::SET3, &[]), fmi3OK);
    assert_eq!(none("fmi3GetBinary", mask::GET3, &[]), fmi3Error);
    assert_eq!(
        none("fmi3SetBinary", mask::SET3, &[plant_fmu::vr::U]),
        fmi3Error
    );
    assert!(logged(from, "is a Float64, not a Binary"));
    // No structural parameters: no configuration mode.
    assert_eq!(
        s.call(
            Instance::enter_configuration_mode,
            "fmi3EnterConfigurationMode"
        ),
        fmi3Error
    );
    assert_eq!(s.set_f64(&[plant_fmu::vr::PARAMS], &[1.4]), fmi3OK);
    assert_eq!(s.init(), fmi3OK);
    assert_eq!(
        s.call(Instance::enter_event_mode, "fmi3EnterEventMode"),
        fmi3Error
    );
    assert!(logged(from, "eventModeUsed = false"));
    assert_eq!(s.set_f64(&[plant_fmu::vr::PARAMS], &[2.0]), fmi3Error);
    assert_eq!(s.set_f64(&[plant_fmu::vr::STATE], &[2.0]), fmi3Error);
    // Wrong value counts, types, references: refused, nothing changed.
    assert_eq!(s.set_f64(&[plant_fmu::vr::U], &[1.0, 2.0]), fmi3Error);
    assert!(logged(
        from,
        "nValues = 2, but the 1 variables hold 1 values"
    ));
    assert_eq!(s.set_u64(plant_fmu::vr::U, 1), fmi3Error);
    assert!(logged(from, "is a Float64, not a UInt64"));
    assert_eq!(s.set_f64(&[9999], &[1.0]), fmi3Error);
    assert_eq!(s.set_f64(&[plant_fmu::vr::U], &[3.0]), fmi3OK);
    let (status, event, early, last) = s.step(0.0, 0.01);
    assert_eq!((status, event, early, last), (fmi3OK, false, false, 0.01));
    assert_eq!(s.step(0.0, 0.01).0, fmi3Error); // not the FMU's time
    assert_eq!(s.step(0.01, f64::NAN).0, fmi3Error);
    assert_eq!(s.step(0.01, -0.01).0, fmi3Error);
    // NULL outputs of fmi3DoStep.
    let null = unsafe {
        ex::do_step::<AcrobotFmu>(
            s.c,
            0.01,
            0.01,
            false,
            null_mut(),
            null_mut(),
            null_mut(),
            null_mut(),
        )
    };
    assert_eq!(null, fmi3Error);
    assert!(s.get_f64(&[plant_fmu::vr::STATE + 3], 1).unwrap()[0] > 0.0);
    assert_eq!(s.call(Instance::terminate, "fmi3Terminate"), fmi3OK);
    assert_eq!(s.call(Instance::reset, "fmi3Reset"), fmi3OK);
    assert_eq!(s.init(), fmi3OK);
    assert_eq!(s.get_f64(&[0], 1).unwrap(), [0.0]);
}

#[test]
fn the_schedule_is_an_array_sized_by_its_structural_parameter() {
    let s = Slave::<LearnerFmu>::new(false, false);
    let from = mark();
    // Outside configuration mode the structural parameter is refused.
    assert_eq!(s.set_u64(vr::SCHEDULE_CAPACITY, 16), fmi3Error);
    assert!(logged(from, "set it in configuration mode"));
    assert_eq!(
        s.call(
            Instance::enter_configuration_mode,
            "fmi3EnterConfigurationMode"
        ),
        fmi3OK
    );
    for bad in [0, 33, 1 << 40] {
        assert_eq!(s.set_u64(vr::SCHEDULE_CAPACITY, bad), fmi3Error);
    }
    assert!(logged(from, "schedule_capacity = 33 must be in 1..=32"));
    assert!(logged(
        from,
        "values[0] for schedule_capacity (value reference 115): 1099511627776 is above 2147483647, the largest value it holds"
    ));
    // Only structural parameters in configuration mode.
    assert_eq!(s.set_f64(&[vr::SAMPLE_PERIOD], &[0.02]), fmi3Error);
    assert_eq!(s.set_u64(vr::SCHEDULE_CAPACITY, 16), fmi3OK);
    assert_eq!(
        s.call(
            Instance::exit_configuration_mode,
            "fmi3ExitConfigurationMode"
        ),
        fmi3OK
    );
    // The schedule now holds 16 values: the guess's 13, then zeros.
    assert_eq!(s.set_f64(&[vr::SCHEDULE], &[0.1; 32]), fmi3Error);
    assert!(logged(
        from,
        "nValues = 32, but the 1 variables hold 16 values"
    ));
    assert_eq!(s.init(), fmi3OK);
    let schedule = s.get_f64(&[vr::SCHEDULE], 16).unwrap();
    assert_eq!(schedule[13..], [0.0; 3]);
    assert!(schedule[..13].iter().all(|v| *v != 0.0));
    let both = s.get_f64(&[vr::SCHEDULE, vr::NEXT_THETA], 21).unwrap();
    assert_eq!(both[..16], schedule[..]);
    assert_eq!(s.get_f64(&[vr::SCHEDULE], 15), Err(fmi3Error));
    // Element references of the 2.0 FMU are not FMI 3.0 variables.
    assert_eq!(s.get_f64(&[vr::SCHEDULE + 1], 1), Err(fmi3Error));
    assert!(logged(
        from,
        &format!("unknown value reference {}", vr::SCHEDULE + 1)
    ));

    // A capacity below the guess's 13 intervals: refused at initialization,
    // with the reason.
    let small = Slave::<LearnerFmu>::new(false, false);
    assert_eq!(
        small.call(
            Instance::enter_configuration_mode,
            "fmi3EnterConfigurationMode"
        ),
        fmi3OK
    );
    assert_eq!(small.set_u64(vr::SCHEDULE_CAPACITY, 8), fmi3OK);
    assert_eq!(
        small.call(
            Instance::exit_configuration_mode,
            "fmi3ExitConfigurationMode"
        ),
        fmi3OK
    );
    assert_eq!(small.init(), fmi3Error);
    assert!(logged(
        from,
        "n_intervals = 13 must be in 1..=8 (schedule_capacity)"
    ));
}

/// Runs one learner trial against the plant on a fixed grid `h`; returns
/// the communication points, the events, and whether any step warned.
fn trial_on_a_grid(event_mode: bool, early_return: bool, h: f64) -> (Vec<f64>, usize, f64) {
    let learner = Slave::<LearnerFmu>::new(event_mode, early_return);
    let plant = Slave::<AcrobotFmu>::new(false, false);
    assert_eq!(
        plant.set_f64(
            &[plant_fmu::vr::PARAMS, plant_fmu::vr::PARAMS + 1],
            &[1.4, 1.4]
        ),
        fmi3OK
    );
    assert_eq!(learner.init(), fmi3OK);
    assert_eq!(plant.init(), fmi3OK);
    let mut next_event = f64::NAN;
    if event_mode {
        next_event = update(&learner);
        assert_eq!(
            learner.call(Instance::enter_step_mode, "fmi3EnterStepMode"),
            fmi3OK
        );
    }
    let states: Vec<u32> = (0..4).map(|i| plant_fmu::vr::STATE + i).collect();
    let inputs: Vec<u32> = (0..4).map(|i| vr::INPUTS + i).collect();
    let (mut t, mut points, mut events) = (0.0, vec![0.0], 0);
    loop {
        let x = plant.get_f64(&states, 4).unwrap();
        assert_eq!(learner.set_f64(&inputs, &x), fmi3OK);
        if learner.get_bool(vr::TRIAL_DONE) {
            break;
        }
        let u = learner.get_f64(&[vr::U], 1).unwrap();
        assert_eq!(plant.set_f64(&[plant_fmu::vr::U], &u), fmi3OK);
        let target = ((t / h + 1e-9).floor() + 1.0) * h;
        let (status, event, early, last) = learner.step(t, target - t);
        assert!(status == fmi3OK || status == fmi3Warning);
        assert_eq!(early, last < target);
        if event_mode && early {
            assert!(event);
            // The event the previous update announced.
            assert_eq!(last, next_event);
        }
        assert_eq!(plant.step(t, last - t).0, fmi3OK);
        t = last;
        points.push(t);
        if event {
            events += 1;
            assert_eq!(
                learner.call(Instance::enter_event_mode, "fmi3EnterEventMode"),
                fmi3OK
            );
            let x = plant.get_f64(&states, 4).unwrap();
            assert_eq!(learner.set_f64(&inputs, &x), fmi3OK);
            next_event = update(&learner);
            assert_eq!(
                learner.call(Instance::enter_step_mode, "fmi3EnterStepMode"),
                fmi3OK
            );
        }
    }
    let next_tf = learner.get_f64(&[vr::NEXT_TF], 1).unwrap()[0];
    (points, events, next_tf)
}

/// `fmi3UpdateDiscreteStates`: the next event time (NaN after the last,
/// at tf).
fn update(learner: &Slave<LearnerFmu>) -> f64 {
    let mut flags = [true; 5];
    let mut next = f64::NAN;
    let [a, b, c, d, e] = &mut flags;
    let s =
        unsafe { ex::update_discrete_states::<LearnerFmu>(learner.c, a, b, c, d, e, &mut next) };
    assert_eq!(s, fmi3OK);
    assert_eq!(flags[..4], [false; 4]);
    if flags[4] {
        next
    } else {
        f64::NAN
    }
}

#[test]
fn early_return_and_event_mode_stop_at_every_switching_instant() {
    // The switching instants of the trial (the guess) and its sample
    // instants, from the learner's own outputs.
    let probe = Slave::<LearnerFmu>::new(false, false);
    assert_eq!(probe.init(), fmi3OK);
    let schedule = probe.get_f64(&[vr::SCHEDULE], 32).unwrap();
    let mut switches = Vec::new();
    let mut t = 0.0;
    for d in schedule.iter().filter(|d| **d != 0.0) {
        t += d.abs();
        switches.push(t);
    }
    for (event_mode, h) in [(false, 0.1), (true, 0.1), (true, 0.0618034)] {
        let from = mark();
        let (points, events, next_tf) = trial_on_a_grid(event_mode, true, h);
        for s in &switches {
            assert!(
                points.iter().any(|p| (p - s).abs() < 1e-9),
                "switch {s} is not a communication point (grid {h})"
            );
        }
        assert!(!logged(from, "crosses the switching instant"));
        assert_eq!(events > 0, event_mode);
        assert!(next_tf.is_finite() && next_tf < 7.8, "{next_tf}");
    }
    // Without early return the grid passes over the switches, as under FMI
    // 2.0, with the warning.
    let from = mark();
    let (points, events, _) = trial_on_a_grid(false, false, 0.1);
    assert_eq!(events, 0);
    assert!(!points.iter().any(|p| (p - switches[0]).abs() < 1e-9));
    assert!(logged(from, "crosses the switching instant"));
}
