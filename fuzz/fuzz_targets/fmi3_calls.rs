//! The FMI 3.0 functions of both FMUs (`Acrobot`, `BangBangLearner` and
//! the other registry models' variants of the two binaries) fed call
//! sequences in-process: the generic functions of `mintime_fmu::export3`
//! (and of `mintime_fmu::export` for the FMU-state functions, which take
//! the FMI function's name) that every `#[no_mangle] fmi3…` symbol of
//! `export_fmu3!` forwards to in one line. The FMI 3.0 counterpart of
//! `fmi_calls`.
//!
//! Calls in any order on up to two instances per FMU: instantiation (NULL,
//! empty, long or `%`-laden names; the right token, another variant's, the
//! FMI 2.0 GUID, the other FMU's, truncated, empty, NULL or arbitrary
//! tokens; `eventModeUsed` and `earlyReturnAllowed` on or off; required
//! intermediate variables; with or without a log callback and an
//! environment), the Model Exchange and Scheduled Execution instantiations
//! (refused), the state machine (configuration mode and the structural
//! parameter with any `u64`, initialization with any start and stop time,
//! steps with any `t` and `h` — NaN, infinities, negative, off the FMU's
//! time — event mode, `fmi3UpdateDiscreteStates`, step mode, terminate,
//! reset), gets and sets of all fourteen FMI 3.0 types with value
//! reference lists drawn from the FMI 3.0 view (scalars, arrays, elements
//! of arrays, the structural parameter) and beyond it, `nValues` the count
//! the variables hold, their capacity, a smaller count or 0, NULL arrays
//! and NULL outputs, FMU states (get — new or into a previous one —, set —
//! also another instance's —, free, serialize with right, short and NULL
//! buffers, deserialize genuine, truncated, bit-flipped and empty bytes,
//! also into another instance or a previous state), the unsupported
//! functions, every function with a NULL instance, and a co-simulation
//! macro that runs the learner and the plant on a fixed grid with early
//! return (and, if chosen, event mode), as `trial_on_a_grid` of
//! `fmu/tests/fmi3.rs`.
//!
//! Bounded: at most 64 calls, at most 400 steps per co-simulation call and
//! 1600 per input, steps of at most 10 s; the exact learner (`learner = 1`,
//! a whole re-solve at the end of a trial) may be chosen once per input.
//!
//! Asserted: no panic (libFuzzer aborts on any panic, also one that
//! `catch_unwind` would turn into `fmi3Error`); every status is one of
//! `fmi3OK` … `fmi3Fatal`, and never `fmi3Fatal`; the log callback gets
//! the importer's environment, a status of at most `fmi3Fatal`, a non-NULL
//! declared category and a non-NULL NUL-terminated message; instantiate
//! gives NULL exactly for a NULL or empty name, a token that is none of the
//! binary's FMI 3.0 tokens, or a non-empty required-intermediate list, and
//! a refusal is logged; `intermediateUpdate` is never called; a get or set
//! that succeeds had `nValues` equal to what its variables hold (a NULL
//! array, an unknown reference or one of another type is refused); a set
//! that succeeded reads back the same values bit for bit when the get
//! succeeds; `fmi3DoStep` with a NULL output is refused, and one that
//! succeeds reports `lastSuccessfulTime` in `[t, t + h]`, `t + h` unless
//! `earlyReturn`, `earlyReturn` only if `earlyReturnAllowed`,
//! `eventHandlingNeeded` only if `eventModeUsed` (and always at an early
//! return then), never `terminateSimulation`; in the co-simulation an early
//! return in event mode ends at the event `fmi3UpdateDiscreteStates`
//! announced; `fmi3UpdateDiscreteStates` refuses NULL outputs, sets none of
//! its four flags and announces no event before the FMU's time; getting,
//! setting and freeing an own FMU state always works, a NULL one or one of
//! another variant is refused; serialized size → serialize → deserialize →
//! serialize again gives the same bytes, a too small or NULL buffer is
//! refused, truncated and empty bytes are refused, genuine bytes of
//! another variant too; the unsupported functions and every function on a
//! NULL instance give `fmi3Error`.
#![no_main]

use std::cell::Cell;
use std::ffi::{CStr, CString};
use std::ptr::{null, null_mut};
use std::sync::OnceLock;

use arbitrary::Arbitrary;
use libfuzzer_sys::fuzz_target;
use mintime_fmu::acrobot::{self as plant_fmu, AcrobotFmu};
use mintime_fmu::export as ex2;
use mintime_fmu::export3 as ex;
use mintime_fmu::fmi3::*;
use mintime_fmu::instance::{mask, Instance, LOG_CATEGORIES};
use mintime_fmu::learner::{self as learner_fmu, LearnerFmu};
use mintime_fmu::model::{Model, ModelInfo, Standard};
use mintime_fmu::variables::{Extent, Value};
use mintime_fmu::view::{Type3, View};

const MAX_CALLS: usize = 64;
const MAX_STEPS_PER_COSIM: usize = 400;
const MAX_STEPS: usize = 1600;
/// Longest communication step (s).
const MAX_H: f64 = 10.0;
const MAX_INSTANCES: usize = 2;
/// FMU states kept per instance.
const MAX_STATES: usize = 8;
/// Value references per get or set.
const MAX_VRS: usize = 16;
/// How often an input may choose the exact learner (each trial it ends
/// re-solves the problem: seconds).
const MAX_EXACT: usize = 1;

// ---------------------------------------------------------------- callbacks

/// A non-NULL `requiredIntermediateVariables` for a count of 0.
static ONE: [u32; 1] = [0];

/// The `instanceEnvironment` the target passes (or NULL).
static ENV: u8 = 0;

fn env() -> fmi3InstanceEnvironment {
    (&ENV as *const u8).cast_mut().cast()
}

thread_local! {
    static LOGGED: Cell<u64> = const { Cell::new(0) };
}

fn logged() -> u64 {
    LOGGED.with(Cell::get)
}

/// The importer's `fmi3LogMessageCallback`: checks what it is given.
unsafe extern "C" fn log(
    environment: fmi3InstanceEnvironment,
    status: fmi3Status,
    category: fmi3String,
    message: fmi3String,
) {
    assert!(
        environment.is_null() || environment == env(),
        "log: instanceEnvironment {environment:?} is not the importer's"
    );
    assert!(status <= fmi3Fatal, "log: status {status}");
    assert!(!category.is_null(), "log: NULL category");
    assert!(!message.is_null(), "log: NULL message");
    // SAFETY: both non-NULL; NUL-terminated strings by the callback's
    // contract (AddressSanitizer checks every byte read).
    let (category, message) = unsafe { (CStr::from_ptr(category), CStr::from_ptr(message)) };
    assert!(
        LOG_CATEGORIES
            .iter()
            .any(|(name, _)| name.as_bytes() == category.to_bytes()),
        "log: category {category:?} is not one of the declared LogCategories"
    );
    let _ = message.to_bytes().len();
    LOGGED.with(|l| l.set(l.get() + 1));
}

/// `fmi3IntermediateUpdateCallback`: never called (the FMUs provide no
/// intermediate updates).
unsafe extern "C" fn intermediate(
    _env: fmi3InstanceEnvironment,
    _time: fmi3Float64,
    _set_requested: fmi3Boolean,
    _get_allowed: fmi3Boolean,
    _step_finished: fmi3Boolean,
    _can_return_early: fmi3Boolean,
    _early_return_requested: *mut fmi3Boolean,
    _early_return_time: *mut fmi3Float64,
) {
    panic!("intermediateUpdate called, but providesIntermediateUpdate = false");
}

/// Every status is one of FMI's five, and never `fmi3Fatal`.
fn status(s: fmi3Status) -> fmi3Status {
    assert!(s <= fmi3Fatal, "status {s} is not an fmi3Status");
    assert_ne!(s, fmi3Fatal, "fmi3Fatal");
    s
}

fn ok(s: fmi3Status) -> bool {
    status(s) <= fmi3Warning
}

// ---------------------------------------------------------------- the FMUs

/// One FMU of a binary: its description, FMI 3.0 view and token.
struct Variant {
    info: ModelInfo,
    view: View,
    token: CString,
    /// The FMI 2.0 GUID (not an FMI 3.0 token).
    guid: CString,
    /// The structural parameter that sizes its arrays, and its start value.
    dim: Option<(u32, u64)>,
    /// The `learner` parameter (1: the exact learner).
    learner: Option<u32>,
}

struct Variants {
    list: Vec<Variant>,
    /// The one of `Model::info` (`Acrobot`, `BangBangLearner`).
    default: usize,
}

impl Variants {
    fn of<M: Model>() -> Self {
        let default_token = M::info().token(Standard::Fmi3);
        let list: Vec<Variant> = M::variants()
            .into_iter()
            .map(|info| {
                let view = View::of(&info.table);
                let start = info.table.start_values();
                let dim = view.entries().iter().find_map(|e| match e.extent {
                    Some(Extent::Structural { vr, .. }) => {
                        Some((vr, u64::try_from(start.integer(vr)).unwrap_or(0)))
                    }
                    _ => None,
                });
                let learner = view
                    .entries()
                    .iter()
                    .find(|e| e.name == "learner" && e.ty == Type3::Int32)
                    .map(|e| e.vr);
                Variant {
                    token: CString::new(info.token(Standard::Fmi3)).unwrap(),
                    guid: CString::new(info.guid()).unwrap(),
                    info,
                    view,
                    dim,
                    learner,
                }
            })
            .collect();
        let default = list
            .iter()
            .position(|v| v.token.to_bytes() == default_token.as_bytes())
            .expect("the default variant is one of the variants");
        Self { list, default }
    }

    fn token_is_ours(&self, token: &CStr) -> bool {
        self.list.iter().any(|v| v.token.as_c_str() == token)
    }
}

/// The two FMUs' model types.
trait Kind: Model {
    const PLANT: bool;
    fn variants3() -> &'static Variants;
    /// The other FMU's default token.
    fn other_token() -> &'static CStr;
}

impl Kind for AcrobotFmu {
    const PLANT: bool = true;
    fn variants3() -> &'static Variants {
        static V: OnceLock<Variants> = OnceLock::new();
        V.get_or_init(Variants::of::<AcrobotFmu>)
    }
    fn other_token() -> &'static CStr {
        let l = LearnerFmu::variants3();
        &l.list[l.default].token
    }
}

impl Kind for LearnerFmu {
    const PLANT: bool = false;
    fn variants3() -> &'static Variants {
        static V: OnceLock<Variants> = OnceLock::new();
        V.get_or_init(Variants::of::<LearnerFmu>)
    }
    fn other_token() -> &'static CStr {
        let p = AcrobotFmu::variants3();
        &p.list[p.default].token
    }
}

// ---------------------------------------------------------------- inputs

#[derive(Debug, Clone, Copy, Arbitrary)]
enum Num {
    Small(i16),
    Unit(u8),
    Bits(u64),
    Int(i32),
}

impl Num {
    fn get(self) -> f64 {
        match self {
            Num::Small(v) => v as f64 / 256.0,
            Num::Unit(v) => v as f64 / 255.0,
            Num::Bits(b) => f64::from_bits(b),
            Num::Int(v) => v as f64,
        }
    }
}

/// The FMI 3.0 types.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Arbitrary)]
enum Ty {
    Float32,
    Float64,
    Int8,
    UInt8,
    Int16,
    UInt16,
    Int32,
    UInt32,
    Int64,
    UInt64,
    Boolean,
    String,
    Binary,
    Clock,
}

impl Ty {
    fn of(t: Type3) -> Ty {
        match t {
            Type3::Float32 => Ty::Float32,
            Type3::Float64 => Ty::Float64,
            Type3::Int8 => Ty::Int8,
            Type3::UInt8 => Ty::UInt8,
            Type3::Int16 => Ty::Int16,
            Type3::UInt16 => Ty::UInt16,
            Type3::Int32 => Ty::Int32,
            Type3::UInt32 => Ty::UInt32,
            Type3::Int64 => Ty::Int64,
            Type3::UInt64 => Ty::UInt64,
            Type3::Boolean => Ty::Boolean,
            Type3::String => Ty::String,
            Type3::Binary => Ty::Binary,
            Type3::Clock => Ty::Clock,
        }
    }

    fn type3(self) -> Type3 {
        match self {
            Ty::Float32 => Type3::Float32,
            Ty::Float64 => Type3::Float64,
            Ty::Int8 => Type3::Int8,
            Ty::UInt8 => Type3::UInt8,
            Ty::Int16 => Type3::Int16,
            Ty::UInt16 => Type3::UInt16,
            Ty::Int32 => Type3::Int32,
            Ty::UInt32 => Type3::UInt32,
            Ty::Int64 => Type3::Int64,
            Ty::UInt64 => Type3::UInt64,
            Ty::Boolean => Type3::Boolean,
            Ty::String => Type3::String,
            Ty::Binary => Type3::Binary,
            Ty::Clock => Type3::Clock,
        }
    }
}

#[derive(Debug, Clone, Copy, Arbitrary)]
enum Vr {
    /// The `i`-th variable of the instance's FMI 3.0 view (modulo its
    /// length): a scalar or a whole array.
    Entry(u8),
    /// Past the first value reference of the `i`-th variable (an element
    /// of an array, which is no FMI 3.0 variable, or the next variable).
    Element(u8, u8),
    /// The structural parameter.
    Dim,
    /// Beyond the table.
    Beyond(u8),
    Any(u32),
}

/// `valueReferences` as passed.
#[derive(Debug, Clone, Copy, Arbitrary)]
enum Refs {
    Given,
    /// NULL with `nValueReferences > 0`.
    Null,
    /// `nValueReferences = 0`.
    None,
}

/// `nValues` and the buffer: the buffer is always at least `nValues` long.
#[derive(Debug, Clone, Copy, Arbitrary)]
enum Count {
    /// What the variables hold (as far as the target knows).
    Exact,
    /// Every array at its capacity.
    Capacity,
    /// Less than what they hold (a buffer of the exact length).
    Smaller(u8),
    Zero,
    /// `values` NULL with `nValues > 0`.
    NullValues,
}

#[derive(Debug, Clone, Copy, Arbitrary)]
enum Name {
    Plain,
    Empty,
    Percent,
    Long(u8),
    Null,
}

#[derive(Debug, Clone, Arbitrary)]
enum Token {
    Right,
    /// Another registry model's FMU of the same binary (valid).
    Variant(u8),
    /// The FMI 2.0 GUID.
    Fmi2Guid(u8),
    /// The other binary's token.
    OtherFmu,
    Truncated,
    Empty,
    Null,
    Bytes(Vec<u8>),
}

#[derive(Debug, Clone, Arbitrary)]
enum Required {
    Null,
    /// A non-NULL array with `nRequiredIntermediateVariables = 0`.
    Empty,
    List(Vec<u32>),
    /// NULL with a non-zero count.
    NullCount(u8),
}

#[derive(Debug, Clone, Arbitrary)]
struct Make {
    plant: bool,
    name: Name,
    token: Token,
    logging_on: bool,
    event_mode: bool,
    early_return: bool,
    required: Required,
    log: bool,
    env: bool,
    intermediate: bool,
    resources: bool,
    visible: bool,
}

#[derive(Debug, Clone, Copy, Arbitrary)]
enum Which {
    Plant(u8),
    Learner(u8),
}

#[derive(Debug, Clone, Copy, Arbitrary)]
enum StateBytes {
    Genuine,
    Truncated(u16),
    Flipped(u16, u8),
    Empty,
}

/// `currentCommunicationPoint` of a step.
#[derive(Debug, Clone, Copy, Arbitrary)]
enum TimeArg {
    /// The FMU's time as the target followed it.
    Tracked,
    /// The `time` variable, read first.
    Read,
    /// Near the FMU's time, `k·1e-10` relative (the FMU accepts 1e-9).
    Near(i8),
    Any(Num),
}

#[derive(Debug, Clone, Copy, Arbitrary)]
enum Grid {
    Fixed(u8),
    Any(Num),
}

impl Grid {
    fn h(self) -> f64 {
        match self {
            Grid::Fixed(i) => [0.1, 0.05, 0.0618034, 0.2, 0.01, 0.5, 1.0, 0.025][i as usize % 8],
            Grid::Any(n) => {
                let h = n.get().abs();
                if h.is_finite() && h >= 1e-3 {
                    h.min(MAX_H)
                } else {
                    0.1
                }
            }
        }
    }
}

/// A learner trial against the plant on a fixed grid (`trial_on_a_grid`
/// of `fmu/tests/fmi3.rs`).
#[derive(Debug, Clone, Arbitrary)]
struct Cosim {
    /// New instances (else the existing default ones, if any).
    fresh: bool,
    /// Reset and initialize existing instances (else go on from where
    /// they are).
    reset: bool,
    plant: u8,
    learner: u8,
    /// The learner's modes, when new.
    event_mode: bool,
    early_return: bool,
    /// The plant's `eventModeUsed`, when new.
    plant_event_mode: bool,
    grid: Grid,
    steps: u16,
    /// Start time `k / 4`.
    start: Option<i8>,
    /// `sample_period` from a list.
    period: Option<u8>,
    /// `schedule_capacity`, set in configuration mode.
    capacity: Option<u8>,
    /// The plant's `m1` and `m2`.
    plant_m: Option<Num>,
}

#[derive(Debug, Clone, Arbitrary)]
enum Call {
    Instantiate(Make),
    /// A valid instantiation (the default FMU or another variant).
    New {
        plant: bool,
        variant: Option<u8>,
        event_mode: bool,
        early_return: bool,
        logging_on: bool,
    },
    /// `fmi3InstantiateModelExchange` or `…ScheduledExecution`.
    Refused {
        scheduled: bool,
        log: bool,
    },
    Free(Which),
    Version,
    DebugLogging {
        on: Which,
        logging: bool,
        categories: Vec<u8>,
        null: bool,
    },
    EnterConfig(Which),
    ExitConfig(Which),
    /// Enter configuration mode, set the structural parameter, exit.
    Configure {
        on: Which,
        value: Num,
    },
    EnterInit {
        on: Which,
        tolerance: Option<Num>,
        start: Num,
        stop: Option<Num>,
    },
    ExitInit(Which),
    EnterEvent(Which),
    EnterStep(Which),
    Terminate(Which),
    Reset(Which),
    Update {
        on: Which,
        nulls: Option<u8>,
    },
    Get {
        on: Which,
        /// `None`: the type of the first variable.
        ty: Option<Ty>,
        vrs: Vec<Vr>,
        /// Keep only the variables of that type.
        matching: bool,
        refs: Refs,
        count: Count,
    },
    Set {
        on: Which,
        ty: Option<Ty>,
        vrs: Vec<Vr>,
        values: Vec<Num>,
        matching: bool,
        refs: Refs,
        count: Count,
    },
    GetState {
        on: Which,
        /// Into a previous state.
        reuse: Option<u8>,
        null: bool,
    },
    SetState {
        on: Which,
        /// A state of another instance of the same FMU.
        from: Option<u8>,
        state: u8,
    },
    FreeState {
        on: Which,
        state: u8,
        null: bool,
    },
    Serialize {
        on: Which,
        state: u8,
        bytes: StateBytes,
        /// Deserialized by another instance of the same FMU.
        into: Option<u8>,
        /// 1: NULL size, 2: NULL buffer, 4: into a previous state, 8: NULL
        /// state output.
        flags: u8,
    },
    DoStep {
        on: Which,
        t: TimeArg,
        h: Num,
        no_set_prior: bool,
        /// Some output NULL.
        nulls: Option<u8>,
    },
    Unsupported {
        on: Which,
        which: u8,
    },
    /// A function with a NULL instance.
    Null {
        plant: bool,
        which: u8,
    },
    Cosim(Cosim),
}

// ---------------------------------------------------------------- values

/// A getter's name and converter (to read a set back).
type Getter<T> = (&'static str, fn(Value) -> T);

/// An FMI 3.0 value type as the importer holds it.
trait Elem: Copy + std::fmt::Debug + 'static {
    fn make(n: Num) -> Self;
    /// What an output buffer holds before the call.
    fn fill() -> Self;
    fn same(a: Self, b: Self) -> bool;
    /// The value as a `u64` (UInt64 only).
    fn as_u64(self) -> Option<u64> {
        None
    }
    /// Whether it is the `Int32` 1.
    fn is_int_one(self) -> bool {
        false
    }
}

impl Elem for f64 {
    fn make(n: Num) -> Self {
        n.get()
    }
    fn fill() -> Self {
        -7.25
    }
    fn same(a: Self, b: Self) -> bool {
        a.to_bits() == b.to_bits()
    }
}

impl Elem for f32 {
    fn make(n: Num) -> Self {
        n.get() as f32
    }
    fn fill() -> Self {
        -7.25
    }
    fn same(a: Self, b: Self) -> bool {
        a.to_bits() == b.to_bits()
    }
}

macro_rules! int_elem {
    ($($t:ty),*) => {$(
        impl Elem for $t {
            fn make(n: Num) -> Self {
                match n {
                    Num::Small(v) => v as $t,
                    Num::Unit(v) => v as $t,
                    Num::Bits(b) => b as $t,
                    Num::Int(v) => v as $t,
                }
            }
            fn fill() -> Self {
                7 as $t
            }
            fn same(a: Self, b: Self) -> bool {
                a == b
            }
        }
    )*};
}

int_elem!(i8, u8, i16, u16, u32, i64);

impl Elem for i32 {
    fn make(n: Num) -> Self {
        match n {
            Num::Small(v) => v as i32,
            Num::Unit(v) => v as i32,
            Num::Bits(b) => b as i32,
            Num::Int(v) => v,
        }
    }
    fn fill() -> Self {
        -7
    }
    fn same(a: Self, b: Self) -> bool {
        a == b
    }
    fn is_int_one(self) -> bool {
        self == 1
    }
}

impl Elem for u64 {
    /// Mostly around the structural parameter's range 1..=32.
    fn make(n: Num) -> Self {
        match n {
            Num::Small(v) => (v as i64).rem_euclid(40) as u64,
            Num::Unit(v) => v as u64,
            Num::Bits(b) => b,
            Num::Int(v) => v as i64 as u64,
        }
    }
    fn fill() -> Self {
        u64::MAX - 7
    }
    fn same(a: Self, b: Self) -> bool {
        a == b
    }
    fn as_u64(self) -> Option<u64> {
        Some(self)
    }
}

impl Elem for bool {
    fn make(n: Num) -> Self {
        match n {
            Num::Small(v) => v & 1 != 0,
            Num::Unit(v) => v & 1 != 0,
            Num::Bits(b) => b & 1 != 0,
            Num::Int(v) => v & 1 != 0,
        }
    }
    fn fill() -> Self {
        true
    }
    fn same(a: Self, b: Self) -> bool {
        a == b
    }
}

impl Elem for fmi3String {
    fn make(n: Num) -> Self {
        match n {
            Num::Bits(_) => null(),
            _ => c"fuzz".as_ptr(),
        }
    }
    fn fill() -> Self {
        null()
    }
    fn same(a: Self, b: Self) -> bool {
        a == b
    }
}

/// What the target knows of the number of values some variables hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Expect {
    Known(usize),
    /// A reference is unknown or of another type: the call must fail.
    Invalid,
    /// The structural parameter's value is unknown.
    Unknown,
}

/// The values `vrs` of type `ty` hold with the structural parameter at
/// `dim`, and what they hold at capacity.
fn expect(var: &Variant, dim: Option<u64>, ty: Type3, vrs: &[u32]) -> (Expect, usize) {
    let (mut total, mut capacity) = (0usize, 0usize);
    let (mut invalid, mut unknown) = (false, false);
    for &vr in vrs {
        match var.view.get(vr) {
            Some(e) if e.ty == ty => {
                let (n, c) = match e.extent {
                    None => (Some(1), 1),
                    Some(Extent::Fixed(n)) => (Some(n), n),
                    Some(Extent::Structural { capacity, .. }) => {
                        (dim.map(|d| d.min(capacity as u64) as usize), capacity)
                    }
                };
                match n {
                    Some(n) => total += n,
                    None => unknown = true,
                }
                capacity += c;
            }
            Some(e) => {
                invalid = true;
                capacity += e.extent.map_or(1, Extent::capacity);
            }
            None => {
                invalid = true;
                capacity += 1;
            }
        }
    }
    let e = if invalid {
        Expect::Invalid
    } else if unknown {
        Expect::Unknown
    } else {
        Expect::Known(total)
    };
    (e, capacity)
}

/// The arguments of a get or set as passed.
struct Args {
    vr: *const fmi3ValueReference,
    nvr: usize,
    /// The buffer's length (at least `n`).
    buffer: usize,
    n: usize,
    null_values: bool,
    /// What a success requires.
    expect: Expect,
}

fn args(var: &Variant, dim: Option<u64>, ty: Type3, vrs: &[u32], refs: Refs, count: Count) -> Args {
    let given = match refs {
        Refs::None => &vrs[..0],
        _ => vrs,
    };
    let (mut expect, capacity) = expect(var, dim, ty, given);
    let (vr, nvr) = match refs {
        Refs::Given | Refs::None => (given.as_ptr(), given.len()),
        Refs::Null => {
            expect = Expect::Invalid;
            (null(), vrs.len().max(1))
        }
    };
    let exact = match expect {
        Expect::Known(n) => n,
        _ => capacity,
    };
    let (buffer, n, null_values) = match count {
        Count::Exact => (exact, exact, false),
        Count::Capacity => (capacity, capacity, false),
        Count::Smaller(k) if exact > 0 => (exact, exact - 1 - k as usize % exact, false),
        Count::Smaller(_) => (0, 0, false),
        Count::Zero => (exact.max(1), 0, false),
        Count::NullValues => (0, exact.max(1), true),
    };
    if null_values {
        expect = Expect::Invalid;
    }
    Args {
        vr,
        nvr,
        buffer,
        n,
        null_values,
        expect,
    }
}

impl Args {
    /// A success had the count the variables hold.
    fn check(&self, f: &str, s: fmi3Status, vrs: &[u32]) {
        if !ok(s) {
            return;
        }
        match self.expect {
            Expect::Invalid => panic!(
                "{f} succeeded (status {s}) with invalid arguments: vrs {vrs:?} (nvr {}, NULL {}), nValues {} (values NULL {})",
                self.nvr,
                self.vr.is_null(),
                self.n,
                self.null_values
            ),
            Expect::Known(m) => assert_eq!(
                self.n, m,
                "{f} succeeded with nValues {} but vrs {vrs:?} hold {m} values",
                self.n
            ),
            Expect::Unknown => {}
        }
    }
}

// ---------------------------------------------------------------- state

/// An FMU state the target holds, with what it knows of it.
#[derive(Clone, Copy)]
struct Saved {
    p: fmi3FMUState,
    /// Its time (NaN: unknown).
    t: f64,
    dim: Option<u64>,
}

/// An instance and what the target remembers of it.
struct Inst {
    c: fmi3Instance,
    variant: usize,
    event_mode: bool,
    early_return: bool,
    /// The FMU's time as far as the target knows (NaN: unknown).
    t: f64,
    /// The structural parameter's value (None: unknown).
    dim: Option<u64>,
    states: Vec<Saved>,
}

impl Inst {
    fn variant<M: Kind>(&self) -> &'static Variant {
        &M::variants3().list[self.variant]
    }

    fn pick(&self, i: u8) -> Option<Saved> {
        let n = self.states.len();
        if n == 0 {
            return None;
        }
        self.states.get(i as usize % (n + 1)).copied()
    }
}

#[derive(Default)]
struct World {
    plants: Vec<Inst>,
    learners: Vec<Inst>,
    steps: usize,
    exact: usize,
}

impl Drop for World {
    fn drop(&mut self) {
        for i in std::mem::take(&mut self.plants) {
            // SAFETY: a live instance and its live states, each freed once.
            unsafe { free::<AcrobotFmu>(i) };
        }
        for i in std::mem::take(&mut self.learners) {
            // SAFETY: as above.
            unsafe { free::<LearnerFmu>(i) };
        }
    }
}

/// Frees the states of `i`, then `i`.
///
/// # Safety
/// `i.c` is a live instance of `M` with its live states.
unsafe fn free<M: Kind>(mut i: Inst) {
    for mut s in i.states.drain(..) {
        // SAFETY: the caller's promise.
        let st = unsafe { ex2::free_fmu_state::<M>("fmi3FreeFMUState", i.c, &mut s.p) };
        assert!(ok(st), "fmi3FreeFMUState of an own state: status {st}");
        assert!(s.p.is_null(), "a freed state is set to NULL");
    }
    // SAFETY: the caller's promise.
    unsafe { ex2::free_instance::<M>(i.c) };
}

/// `fmi3Get<ty>` on `c` (raw, unchecked): the status.
///
/// # Safety
/// `c` a live instance of `M`; `out` holds `n` values.
unsafe fn get_f64<M: Kind>(c: fmi3Instance, vrs: &[u32], out: &mut [f64]) -> fmi3Status {
    // SAFETY: the caller's promise; the arrays hold the counts passed.
    status(unsafe {
        ex::get::<M, f64>(
            c,
            "fmi3GetFloat64",
            Type3::Float64,
            vrs.as_ptr(),
            vrs.len(),
            out.as_mut_ptr(),
            out.len(),
            ex::to_float64,
        )
    })
}

/// # Safety
/// `c` a live instance of `M`.
unsafe fn set_f64<M: Kind>(c: fmi3Instance, vrs: &[u32], values: &[f64]) -> fmi3Status {
    // SAFETY: the caller's promise; the arrays hold the counts passed.
    status(unsafe {
        ex::set::<M, f64>(
            c,
            "fmi3SetFloat64",
            Type3::Float64,
            vrs.as_ptr(),
            vrs.len(),
            values.as_ptr(),
            values.len(),
            ex::from_float64,
        )
    })
}

/// # Safety
/// `c` a live instance of `M`.
unsafe fn call<M: Kind>(
    c: fmi3Instance,
    f: &'static str,
    m: fn(&mut Instance<M>) -> fmi3Status,
) -> fmi3Status {
    // SAFETY: the caller's promise.
    status(unsafe { ex::call::<M>(c, f, m) })
}

/// The functions that take only the instance.
fn plain<M: Kind>(i: u8) -> (&'static str, fn(&mut Instance<M>) -> fmi3Status) {
    match i % 7 {
        0 => (
            "fmi3ExitInitializationMode",
            Instance::<M>::exit_initialization_mode,
        ),
        1 => ("fmi3EnterEventMode", Instance::<M>::enter_event_mode),
        2 => ("fmi3Terminate", Instance::<M>::terminate),
        3 => ("fmi3Reset", Instance::<M>::reset),
        4 => (
            "fmi3EnterConfigurationMode",
            Instance::<M>::enter_configuration_mode,
        ),
        5 => (
            "fmi3ExitConfigurationMode",
            Instance::<M>::exit_configuration_mode,
        ),
        _ => ("fmi3EnterStepMode", Instance::<M>::enter_step_mode),
    }
}

/// The functions the FMUs do not support, with the states they check.
const UNSUPPORTED: [(&str, u8); 22] = [
    ("fmi3GetNumberOfVariableDependencies", mask::ANY),
    ("fmi3GetVariableDependencies", mask::ANY),
    ("fmi3GetDirectionalDerivative", mask::DERIVATIVES3),
    ("fmi3GetAdjointDerivative", mask::DERIVATIVES3),
    ("fmi3GetIntervalDecimal", mask::ANY),
    ("fmi3GetIntervalFraction", mask::ANY),
    ("fmi3GetShiftDecimal", mask::ANY),
    ("fmi3GetShiftFraction", mask::ANY),
    ("fmi3SetIntervalDecimal", mask::ANY),
    ("fmi3SetIntervalFraction", mask::ANY),
    ("fmi3SetShiftDecimal", mask::ANY),
    ("fmi3SetShiftFraction", mask::ANY),
    ("fmi3EvaluateDiscreteStates", mask::ANY),
    ("fmi3EnterContinuousTimeMode", mask::ANY),
    ("fmi3CompletedIntegratorStep", mask::ANY),
    ("fmi3SetTime", mask::ANY),
    ("fmi3SetContinuousStates", mask::ANY),
    ("fmi3GetContinuousStateDerivatives", mask::ANY),
    ("fmi3GetEventIndicators", mask::ANY),
    ("fmi3GetNumberOfContinuousStates", mask::ANY),
    ("fmi3GetOutputDerivatives", mask::OUTPUT_DERIVATIVES3),
    ("fmi3ActivateModelPartition", mask::ANY),
];

/// Every instance function with a NULL instance: `fmi3Error`.
///
/// # Safety
/// None beyond the FMI contract: NULL is refused before anything is read.
unsafe fn on_null<M: Kind>(which: u8) {
    let c: fmi3Instance = null_mut();
    let vr = [0u32];
    let mut v = [0.0f64];
    let (mut a, mut b, mut d, mut e, mut g) = (false, false, false, false, false);
    let mut x = 0.0;
    let mut st: fmi3FMUState = null_mut();
    let mut size = 0usize;
    // SAFETY: NULL is refused before any argument is read; the others are
    // valid anyway.
    let s = unsafe {
        match which % 12 {
            0 => ex::enter_initialization_mode::<M>(c, false, 0.0, 0.0, false, 0.0),
            1 => {
                let (f, m) = plain::<M>(which / 12);
                ex::call::<M>(c, f, m)
            }
            2 => ex::do_step::<M>(c, 0.0, 0.01, false, &mut a, &mut b, &mut d, &mut x),
            3 => ex::update_discrete_states::<M>(c, &mut a, &mut b, &mut d, &mut e, &mut g, &mut x),
            4 => ex::get::<M, f64>(
                c,
                "fmi3GetFloat64",
                Type3::Float64,
                vr.as_ptr(),
                1,
                v.as_mut_ptr(),
                1,
                ex::to_float64,
            ),
            5 => ex::set::<M, f64>(
                c,
                "fmi3SetFloat64",
                Type3::Float64,
                vr.as_ptr(),
                1,
                v.as_ptr(),
                1,
                ex::from_float64,
            ),
            6 => ex::absent_type::<M>(
                c,
                "fmi3GetClock",
                mask::GET3,
                Type3::Clock,
                vr.as_ptr(),
                1,
                1,
            ),
            7 => ex2::get_fmu_state::<M>("fmi3GetFMUState", c, &mut st),
            8 => ex2::serialized_size::<M>("fmi3SerializedFMUStateSize", c, null_mut(), &mut size),
            9 => ex2::set_debug_logging::<M>("fmi3SetDebugLogging", c, 1, 0, null()),
            10 => ex2::free_fmu_state::<M>("fmi3FreeFMUState", c, &mut st),
            _ => {
                let (f, m) = UNSUPPORTED[which as usize / 12 % UNSUPPORTED.len()];
                ex::unsupported::<M>(c, f, m, "not provided")
            }
        }
    };
    assert_eq!(status(s), fmi3Error, "a NULL instance was not refused");
    // SAFETY: NULL: nothing to do.
    unsafe { ex2::free_instance::<M>(null_mut()) };
}

impl World {
    fn list<M: Kind>(&mut self) -> &mut Vec<Inst> {
        if M::PLANT {
            &mut self.plants
        } else {
            &mut self.learners
        }
    }

    fn pick<M: Kind>(&mut self, i: u8) -> Option<usize> {
        let n = self.list::<M>().len();
        (n > 0).then(|| i as usize % n)
    }

    /// An instance of the default variant, the `i`-th of them.
    fn pick_default<M: Kind>(&mut self, i: u8) -> Option<usize> {
        let default = M::variants3().default;
        let ks: Vec<usize> = self
            .list::<M>()
            .iter()
            .enumerate()
            .filter(|(_, inst)| inst.variant == default)
            .map(|(k, _)| k)
            .collect();
        (!ks.is_empty()).then(|| ks[i as usize % ks.len()])
    }

    unsafe fn call(&mut self, call: &Call) {
        macro_rules! on {
            ($w:expr, $null:expr, |$m:ident, $k:ident| $body:expr) => {
                match $w {
                    Which::Plant(i) => match self.pick::<AcrobotFmu>(i) {
                        Some($k) => {
                            type $m = AcrobotFmu;
                            $body
                        }
                        None => on_null::<AcrobotFmu>($null),
                    },
                    Which::Learner(i) => match self.pick::<LearnerFmu>(i) {
                        Some($k) => {
                            type $m = LearnerFmu;
                            $body
                        }
                        None => on_null::<LearnerFmu>($null),
                    },
                }
            };
        }
        // SAFETY (whole body): instances and states are live (freed ones
        // are forgotten); every array holds the count passed.
        unsafe {
            match call {
                Call::Instantiate(m) => {
                    if m.plant {
                        self.instantiate::<AcrobotFmu>(m);
                    } else {
                        self.instantiate::<LearnerFmu>(m);
                    }
                }
                Call::New {
                    plant,
                    variant,
                    event_mode,
                    early_return,
                    logging_on,
                } => {
                    let m = Make {
                        plant: *plant,
                        name: Name::Plain,
                        token: variant.map_or(Token::Right, Token::Variant),
                        logging_on: *logging_on,
                        event_mode: *event_mode,
                        early_return: *early_return,
                        required: Required::Null,
                        log: true,
                        env: true,
                        intermediate: true,
                        resources: true,
                        visible: false,
                    };
                    self.call(&Call::Instantiate(m));
                }
                Call::Refused {
                    scheduled,
                    log: with_log,
                } => {
                    let f = if *scheduled {
                        "fmi3InstantiateScheduledExecution"
                    } else {
                        "fmi3InstantiateModelExchange"
                    };
                    let before = logged();
                    let cb: fmi3LogMessageCallback = if *with_log { Some(log) } else { None };
                    let c = ex::instantiate_refused(f, env(), cb);
                    assert!(c.is_null(), "{f} gave an instance");
                    assert!(
                        !*with_log || logged() > before,
                        "{f}: the refusal was not logged"
                    );
                }
                Call::Free(w) => match *w {
                    Which::Plant(i) => match self.pick::<AcrobotFmu>(i) {
                        Some(k) => free::<AcrobotFmu>(self.plants.remove(k)),
                        None => ex2::free_instance::<AcrobotFmu>(null_mut()),
                    },
                    Which::Learner(i) => match self.pick::<LearnerFmu>(i) {
                        Some(k) => free::<LearnerFmu>(self.learners.remove(k)),
                        None => ex2::free_instance::<LearnerFmu>(null_mut()),
                    },
                },
                Call::Version => {
                    assert_eq!(CStr::from_ptr(ex::get_version()), c"3.0");
                }
                Call::DebugLogging {
                    on,
                    logging,
                    categories,
                    null,
                } => on!(*on, 9, |M, k| self
                    .debug_logging::<M>(k, *logging, categories, *null)),
                Call::EnterConfig(w) => on!(*w, 1 + 12 * 4, |M, k| {
                    self.plain::<M>(k, 4);
                }),
                Call::ExitConfig(w) => on!(*w, 1 + 12 * 5, |M, k| {
                    self.plain::<M>(k, 5);
                }),
                Call::Configure { on, value } => {
                    on!(*on, 1 + 12 * 4, |M, k| self
                        .configure::<M>(k, u64::make(*value)))
                }
                Call::EnterInit {
                    on,
                    tolerance,
                    start,
                    stop,
                } => on!(*on, 0, |M, k| {
                    let inst = &mut self.list::<M>()[k];
                    let s = ex::enter_initialization_mode::<M>(
                        inst.c,
                        tolerance.is_some(),
                        tolerance.map_or(0.0, Num::get),
                        start.get(),
                        stop.is_some(),
                        stop.map_or(0.0, Num::get),
                    );
                    if ok(s) {
                        inst.t = start.get();
                    }
                }),
                Call::ExitInit(w) => on!(*w, 1, |M, k| {
                    self.plain::<M>(k, 0);
                }),
                Call::EnterEvent(w) => on!(*w, 1 + 12, |M, k| {
                    self.plain::<M>(k, 1);
                }),
                Call::Terminate(w) => on!(*w, 1 + 12 * 2, |M, k| {
                    self.plain::<M>(k, 2);
                }),
                Call::Reset(w) => on!(*w, 1 + 12 * 3, |M, k| {
                    self.plain::<M>(k, 3);
                }),
                Call::EnterStep(w) => on!(*w, 1 + 12 * 6, |M, k| {
                    self.plain::<M>(k, 6);
                }),
                Call::Update { on, nulls } => on!(*on, 3, |M, k| {
                    self.update::<M>(k, nulls.map_or(0, |b| (b & 63).max(1)));
                }),
                Call::Get {
                    on,
                    ty,
                    vrs,
                    matching,
                    refs,
                    count,
                } => on!(*on, 4, |M, k| {
                    let (ty, vrs) = self.refs::<M>(k, *ty, vrs, *matching);
                    self.get_op::<M>(k, ty, &vrs, *refs, *count);
                }),
                Call::Set {
                    on,
                    ty,
                    vrs,
                    values,
                    matching,
                    refs,
                    count,
                } => on!(*on, 5, |M, k| {
                    let (ty, vrs) = self.refs::<M>(k, *ty, vrs, *matching);
                    self.set_op::<M>(k, ty, &vrs, values, *refs, *count);
                }),
                Call::GetState { on, reuse, null } => {
                    on!(*on, 7, |M, k| self.get_state::<M>(k, *reuse, *null))
                }
                Call::SetState { on, from, state } => {
                    on!(*on, 7, |M, k| self.set_state::<M>(k, *from, *state))
                }
                Call::FreeState { on, state, null } => {
                    on!(*on, 10, |M, k| self.free_state::<M>(k, *state, *null))
                }
                Call::Serialize {
                    on,
                    state,
                    bytes,
                    into,
                    flags,
                } => on!(*on, 8, |M, k| self
                    .serialize::<M>(k, *state, *bytes, *into, *flags)),
                Call::DoStep {
                    on,
                    t,
                    h,
                    no_set_prior,
                    nulls,
                } => on!(*on, 2, |M, k| {
                    if self.steps >= MAX_STEPS {
                        return;
                    }
                    self.steps += 1;
                    let t = self.time::<M>(k, *t);
                    let h = h.get();
                    // Long steps integrate long: at most 10 s.
                    let h = if h.is_finite() && h > MAX_H { MAX_H } else { h };
                    self.step::<M>(k, t, h, *no_set_prior, nulls.map_or(0, |b| (b & 15).max(1)));
                }),
                Call::Unsupported { on, which } => on!(*on, 11 + 12 * (*which % 21), |M, k| {
                    let (f, m) = UNSUPPORTED[*which as usize % UNSUPPORTED.len()];
                    let c = self.list::<M>()[k].c;
                    assert_eq!(
                        status(ex::unsupported::<M>(c, f, m, "not provided")),
                        fmi3Error,
                        "{f} did not refuse"
                    );
                }),
                Call::Null { plant, which } => {
                    if *plant {
                        on_null::<AcrobotFmu>(*which)
                    } else {
                        on_null::<LearnerFmu>(*which)
                    }
                }
                Call::Cosim(op) => self.cosim(op),
            }
        }
    }

    /// `fmi3InstantiateCoSimulation`.
    unsafe fn instantiate<M: Kind>(&mut self, m: &Make) -> Option<usize> {
        let variants = M::variants3();
        let right = &variants.list[variants.default].token;
        let long;
        let name: Option<&CStr> = match m.name {
            Name::Plain => Some(c"fuzz"),
            Name::Empty => Some(c""),
            Name::Percent => Some(c"%s%n%d%%"),
            Name::Long(n) => {
                long = CString::new("n".repeat(8 * (n as usize + 1))).unwrap();
                Some(&long)
            }
            Name::Null => None,
        };
        let bytes;
        let token: Option<&CStr> = match &m.token {
            Token::Right => Some(right),
            Token::Variant(i) => Some(&variants.list[*i as usize % variants.list.len()].token),
            Token::Fmi2Guid(i) => Some(&variants.list[*i as usize % variants.list.len()].guid),
            Token::OtherFmu => Some(M::other_token()),
            Token::Truncated => {
                let t = right.to_bytes();
                bytes = CString::new(&t[..t.len() - 1]).unwrap();
                Some(&bytes)
            }
            Token::Empty => Some(c""),
            Token::Null => None,
            Token::Bytes(b) => {
                bytes = CString::new(b.iter().copied().filter(|&c| c != 0).collect::<Vec<u8>>())
                    .unwrap();
                Some(&bytes)
            }
        };
        let (required, n_required): (*const u32, usize) = match &m.required {
            Required::Null => (null(), 0),
            Required::Empty => (ONE.as_ptr(), 0),
            Required::List(l) => (l.as_ptr(), l.len().min(8)),
            Required::NullCount(n) => (null(), *n as usize % 4 + 1),
        };
        let expect = name.is_some_and(|n| !n.to_bytes().is_empty())
            && token.is_some_and(|t| variants.token_is_ours(t))
            && n_required == 0;
        let before = logged();
        // SAFETY: NUL-terminated strings or NULL; `required` NULL or at
        // least `n_required` elements, or a count of 0; static callbacks.
        let c = unsafe {
            ex::instantiate_co_simulation::<M>(
                name.map_or(null(), CStr::as_ptr),
                token.map_or(null(), CStr::as_ptr),
                if m.resources {
                    c"file:///nowhere/resources/".as_ptr()
                } else {
                    null()
                },
                m.visible,
                m.logging_on,
                m.event_mode,
                m.early_return,
                required,
                n_required,
                if m.env { env() } else { null_mut() },
                if m.log { Some(log) } else { None },
                if m.intermediate {
                    Some(intermediate)
                } else {
                    None
                },
            )
        };
        assert_eq!(
            !c.is_null(),
            expect,
            "instantiate {:?} {:?} required {:?}",
            m.name,
            m.token,
            m.required
        );
        if c.is_null() {
            assert!(
                !m.log || logged() > before,
                "a refused instantiation was not logged"
            );
            return None;
        }
        let variant = variants
            .list
            .iter()
            .position(|v| Some(v.token.as_c_str()) == token)
            .expect("a token of the binary");
        let inst = Inst {
            c,
            variant,
            event_mode: m.event_mode,
            early_return: m.early_return,
            t: 0.0,
            dim: variants.list[variant].dim.map(|d| d.1),
            states: Vec::new(),
        };
        let list = self.list::<M>();
        if list.len() < MAX_INSTANCES {
            list.push(inst);
            Some(list.len() - 1)
        } else {
            // SAFETY: just made.
            unsafe { free::<M>(inst) };
            None
        }
    }

    /// One of the functions that take only the instance; follows reset.
    unsafe fn plain<M: Kind>(&mut self, k: usize, i: u8) -> fmi3Status {
        let (f, m) = plain::<M>(i);
        let inst = &mut self.list::<M>()[k];
        // SAFETY: a live instance.
        let s = unsafe { call::<M>(inst.c, f, m) };
        if ok(s) && f == "fmi3Reset" {
            inst.t = 0.0;
            inst.dim = inst.variant::<M>().dim.map(|d| d.1);
        }
        s
    }

    unsafe fn debug_logging<M: Kind>(
        &mut self,
        k: usize,
        on: bool,
        categories: &[u8],
        null_array: bool,
    ) {
        const CATS: [&CStr; 5] = [
            c"logEvents",
            c"logStatusWarning",
            c"logStatusError",
            c"nonsense",
            c"",
        ];
        let ptrs: Vec<fmi3String> = categories
            .iter()
            .take(8)
            .map(|&i| {
                if i == 255 {
                    null()
                } else {
                    CATS[i as usize % CATS.len()].as_ptr()
                }
            })
            .collect();
        let (p, n) = if null_array {
            (null(), ptrs.len().max(1))
        } else {
            (ptrs.as_ptr(), ptrs.len())
        };
        let c = self.list::<M>()[k].c;
        // SAFETY: `p` NULL or `n` pointers, each NULL or a static string.
        let s = status(unsafe {
            ex2::set_debug_logging::<M>("fmi3SetDebugLogging", c, on as i32, n, p)
        });
        if null_array {
            assert_eq!(s, fmi3Error, "a NULL categories array was accepted");
        }
    }

    /// Configuration mode, the structural parameter, back.
    unsafe fn configure<M: Kind>(&mut self, k: usize, value: u64) {
        // SAFETY: a live instance.
        unsafe {
            if self.plain::<M>(k, 4) > fmi3Warning {
                return;
            }
            if let Some((vr, _)) = self.list::<M>()[k].variant::<M>().dim {
                self.set_values::<M, u64>(
                    k,
                    "fmi3SetUInt64",
                    Type3::UInt64,
                    &[vr],
                    &[Num::Bits(value)],
                    Refs::Given,
                    Count::Exact,
                    ex::from_uint64,
                    Some(("fmi3GetUInt64", ex::to_uint64)),
                );
            }
            self.plain::<M>(k, 5);
        }
    }

    /// The value references of a get or set, and its type.
    fn refs<M: Kind>(
        &mut self,
        k: usize,
        ty: Option<Ty>,
        vrs: &[Vr],
        matching: bool,
    ) -> (Ty, Vec<u32>) {
        let var = self.list::<M>()[k].variant::<M>();
        let entries = var.view.entries();
        let n = var.info.table.variables().len() as u32;
        let mut out: Vec<u32> = vrs
            .iter()
            .take(MAX_VRS)
            .map(|v| match *v {
                Vr::Entry(i) => entries[i as usize % entries.len()].vr,
                Vr::Element(i, d) => entries[i as usize % entries.len()].vr + 1 + d as u32 % 40,
                Vr::Dim => var.dim.map_or(n, |d| d.0),
                Vr::Beyond(d) => n + d as u32,
                Vr::Any(v) => v,
            })
            .collect();
        let ty = ty.unwrap_or_else(|| {
            out.first()
                .and_then(|&vr| var.view.get(vr))
                .map_or(Ty::Float64, |e| Ty::of(e.ty))
        });
        if matching {
            out.retain(|&vr| var.view.get(vr).is_some_and(|e| e.ty == ty.type3()));
        }
        (ty, out)
    }

    /// The structural parameter's value: as followed, or read.
    unsafe fn dim<M: Kind>(&mut self, k: usize) -> Option<u64> {
        let inst = &mut self.list::<M>()[k];
        if inst.dim.is_some() {
            return inst.dim;
        }
        let (vr, _) = inst.variant::<M>().dim?;
        let mut v = u64::MAX;
        // SAFETY: a live instance; one value reference, one value.
        let s = unsafe {
            ex::get::<M, u64>(
                inst.c,
                "fmi3GetUInt64",
                Type3::UInt64,
                &vr,
                1,
                &mut v,
                1,
                ex::to_uint64,
            )
        };
        if ok(s) {
            inst.dim = Some(v);
        }
        inst.dim
    }

    unsafe fn get_op<M: Kind>(&mut self, k: usize, ty: Ty, vrs: &[u32], refs: Refs, count: Count) {
        // One arm per FMI 3.0 type: its C type, function, and conversion.
        macro_rules! get {
            ($s:ident, $t:ty, $f:literal, $ty:ident, $convert:expr) => {{
                $s.get_values::<M, $t>(k, $f, Type3::$ty, vrs, refs, count, $convert);
            }};
        }
        // SAFETY: a live instance (the callees' contract).
        unsafe {
            match ty {
                Ty::Float64 => get!(self, f64, "fmi3GetFloat64", Float64, ex::to_float64),
                Ty::Int32 => get!(self, i32, "fmi3GetInt32", Int32, ex::to_int32),
                Ty::UInt64 => get!(self, u64, "fmi3GetUInt64", UInt64, ex::to_uint64),
                Ty::Boolean => get!(self, bool, "fmi3GetBoolean", Boolean, ex::to_boolean),
                Ty::Float32 => get!(self, f32, "fmi3GetFloat32", Float32, ex::zero),
                Ty::Int8 => get!(self, i8, "fmi3GetInt8", Int8, ex::zero),
                Ty::UInt8 => get!(self, u8, "fmi3GetUInt8", UInt8, ex::zero),
                Ty::Int16 => get!(self, i16, "fmi3GetInt16", Int16, ex::zero),
                Ty::UInt16 => get!(self, u16, "fmi3GetUInt16", UInt16, ex::zero),
                Ty::UInt32 => get!(self, u32, "fmi3GetUInt32", UInt32, ex::zero),
                Ty::Int64 => get!(self, i64, "fmi3GetInt64", Int64, ex::zero),
                Ty::String => get!(self, fmi3String, "fmi3GetString", String, |_| null()),
                Ty::Binary => self.absent::<M>(k, "fmi3GetBinary", Type3::Binary, vrs, refs, count),
                Ty::Clock => self.absent::<M>(k, "fmi3GetClock", Type3::Clock, vrs, refs, count),
            }
        }
    }

    unsafe fn set_op<M: Kind>(
        &mut self,
        k: usize,
        ty: Ty,
        vrs: &[u32],
        values: &[Num],
        refs: Refs,
        count: Count,
    ) {
        // One arm per FMI 3.0 type: its C type, function, conversion, and
        // the getter a successful set is read back with.
        macro_rules! set {
            ($s:ident, $t:ty, $f:literal, $ty:ident, $convert:expr, $back:expr) => {
                $s.set_values::<M, $t>(k, $f, Type3::$ty, vrs, values, refs, count, $convert, $back)
            };
        }
        // SAFETY: a live instance (the callees' contract).
        unsafe {
            match ty {
                Ty::Float64 => set!(
                    self,
                    f64,
                    "fmi3SetFloat64",
                    Float64,
                    ex::from_float64,
                    Some(("fmi3GetFloat64", ex::to_float64))
                ),
                Ty::Int32 => set!(
                    self,
                    i32,
                    "fmi3SetInt32",
                    Int32,
                    ex::from_int32,
                    Some(("fmi3GetInt32", ex::to_int32))
                ),
                Ty::UInt64 => set!(
                    self,
                    u64,
                    "fmi3SetUInt64",
                    UInt64,
                    ex::from_uint64,
                    Some(("fmi3GetUInt64", ex::to_uint64))
                ),
                Ty::Boolean => set!(
                    self,
                    bool,
                    "fmi3SetBoolean",
                    Boolean,
                    ex::from_boolean,
                    Some(("fmi3GetBoolean", ex::to_boolean))
                ),
                Ty::Float32 => set!(self, f32, "fmi3SetFloat32", Float32, ex::never, None),
                Ty::Int8 => set!(self, i8, "fmi3SetInt8", Int8, ex::never, None),
                Ty::UInt8 => set!(self, u8, "fmi3SetUInt8", UInt8, ex::never, None),
                Ty::Int16 => set!(self, i16, "fmi3SetInt16", Int16, ex::never, None),
                Ty::UInt16 => set!(self, u16, "fmi3SetUInt16", UInt16, ex::never, None),
                Ty::UInt32 => set!(self, u32, "fmi3SetUInt32", UInt32, ex::never, None),
                Ty::Int64 => set!(self, i64, "fmi3SetInt64", Int64, ex::never, None),
                Ty::String => set!(self, fmi3String, "fmi3SetString", String, ex::never, None),
                Ty::Binary => self.absent::<M>(k, "fmi3SetBinary", Type3::Binary, vrs, refs, count),
                Ty::Clock => self.absent::<M>(k, "fmi3SetClock", Type3::Clock, vrs, refs, count),
            }
        }
    }

    /// `fmi3Get<T>`: the status and the buffer.
    #[allow(clippy::too_many_arguments)]
    unsafe fn get_values<M: Kind, T: Elem>(
        &mut self,
        k: usize,
        f: &'static str,
        ty: Type3,
        vrs: &[u32],
        refs: Refs,
        count: Count,
        convert: fn(Value) -> T,
    ) -> (fmi3Status, Vec<T>) {
        // SAFETY: a live instance.
        let dim = unsafe { self.dim::<M>(k) };
        let inst = &mut self.list::<M>()[k];
        let a = args(inst.variant::<M>(), dim, ty, vrs, refs, count);
        let mut out = vec![T::fill(); a.buffer];
        let p = if a.null_values {
            null_mut()
        } else {
            out.as_mut_ptr()
        };
        // SAFETY: `a.vr` NULL or `a.nvr` references, `p` NULL or at least
        // `a.n` elements.
        let s = status(unsafe { ex::get::<M, T>(inst.c, f, ty, a.vr, a.nvr, p, a.n, convert) });
        a.check(f, s, vrs);
        (s, out)
    }

    /// `fmi3Set<T>` of `raw` (cycled to the count), and the values read
    /// back.
    #[allow(clippy::too_many_arguments)]
    unsafe fn set_values<M: Kind, T: Elem>(
        &mut self,
        k: usize,
        f: &'static str,
        ty: Type3,
        vrs: &[u32],
        raw: &[Num],
        refs: Refs,
        count: Count,
        convert: fn(T) -> Result<Value, String>,
        back: Option<Getter<T>>,
    ) {
        // SAFETY: a live instance.
        let dim = unsafe { self.dim::<M>(k) };
        let exact_left = self.exact < MAX_EXACT;
        let inst = &mut self.list::<M>()[k];
        let var = inst.variant::<M>();
        let a = args(var, dim, ty, vrs, refs, count);
        let mut values: Vec<T> = (0..a.buffer)
            .map(|i| {
                T::make(
                    raw.get(i % raw.len().max(1))
                        .copied()
                        .unwrap_or(Num::Unit(1)),
                )
            })
            .collect();
        // The exact learner at most once per input (the values of Int32
        // variables are one each, in order).
        let mut exact = false;
        if let (Some(lvr), Type3::Int32) = (var.learner, ty) {
            for (i, &vr) in vrs.iter().enumerate() {
                if vr == lvr && values.get(i).is_some_and(|v| v.is_int_one()) {
                    if exact_left {
                        exact = true;
                    } else {
                        values[i] = T::make(Num::Int(0));
                    }
                }
            }
        }
        let p = if a.null_values {
            null()
        } else {
            values.as_ptr()
        };
        // SAFETY: `a.vr` NULL or `a.nvr` references, `p` NULL or at least
        // `a.n` elements.
        let s = status(unsafe { ex::set::<M, T>(inst.c, f, ty, a.vr, a.nvr, p, a.n, convert) });
        a.check(f, s, vrs);
        if !ok(s) {
            return;
        }
        if exact {
            self.exact += 1;
        }
        let inst = &mut self.list::<M>()[k];
        if let (Some((dvr, _)), Type3::UInt64, Refs::Given) = (var.dim, ty, refs) {
            // The last value given to the structural parameter is its own.
            if let Some(i) = vrs.iter().rposition(|&vr| vr == dvr) {
                if let Some(v) = values.get(i).and_then(|v| v.as_u64()) {
                    inst.dim = Some(v);
                }
            }
        }
        // What was set reads back (unless a variable repeats).
        let mut distinct = vrs.to_vec();
        distinct.sort_unstable();
        distinct.dedup();
        let Some((g, to)) = back else { return };
        if a.n == 0 || distinct.len() != vrs.len() || !matches!(refs, Refs::Given) {
            return;
        }
        let mut out = vec![T::fill(); a.n];
        // SAFETY: `vrs` and `out` hold the counts passed.
        let gs = status(unsafe {
            ex::get::<M, T>(
                inst.c,
                g,
                ty,
                vrs.as_ptr(),
                vrs.len(),
                out.as_mut_ptr(),
                a.n,
                to,
            )
        });
        if gs != fmi3OK {
            return;
        }
        for (i, (&v, &b)) in values[..a.n].iter().zip(&out).enumerate() {
            assert!(
                T::same(v, b),
                "{f} of vrs {vrs:?}: value {i} set {v:?}, read back {b:?}"
            );
        }
    }

    /// `fmi3GetBinary`/`SetBinary`/`GetClock`/`SetClock`: no variable has
    /// these types.
    unsafe fn absent<M: Kind>(
        &mut self,
        k: usize,
        f: &'static str,
        ty: Type3,
        vrs: &[u32],
        refs: Refs,
        count: Count,
    ) {
        // SAFETY: a live instance.
        let dim = unsafe { self.dim::<M>(k) };
        let inst = &mut self.list::<M>()[k];
        let mut a = args(inst.variant::<M>(), dim, ty, vrs, refs, count);
        if ty == Type3::Clock {
            // The exported functions pass nValueReferences as nValues.
            a.n = a.nvr;
        }
        // SAFETY: `a.vr` NULL or `a.nvr` references; the values are never
        // touched.
        let allowed = if f.starts_with("fmi3Get") {
            mask::GET3
        } else {
            mask::SET3
        };
        let s = status(unsafe { ex::absent_type::<M>(inst.c, f, allowed, ty, a.vr, a.nvr, a.n) });
        if ok(s) {
            assert!(
                a.nvr == 0 && a.n == 0,
                "{f} succeeded with vrs {vrs:?} nValues {}",
                a.n
            );
        }
    }

    /// `currentCommunicationPoint` for a step.
    unsafe fn time<M: Kind>(&mut self, k: usize, t: TimeArg) -> f64 {
        let inst = &mut self.list::<M>()[k];
        let read = |inst: &Inst| {
            let mut v = [f64::NAN];
            // SAFETY: a live instance; `time` is value reference 0.
            if ok(unsafe { get_f64::<M>(inst.c, &[0], &mut v) }) {
                v[0]
            } else {
                inst.t
            }
        };
        match t {
            TimeArg::Tracked if inst.t.is_finite() => inst.t,
            TimeArg::Tracked | TimeArg::Read => read(inst),
            TimeArg::Near(d) => inst.t + d as f64 * 1e-10 * inst.t.abs().max(1.0),
            TimeArg::Any(n) => n.get(),
        }
    }

    /// `fmi3DoStep`, checked: status, eventHandlingNeeded, earlyReturn,
    /// lastSuccessfulTime.
    unsafe fn step<M: Kind>(
        &mut self,
        k: usize,
        t: f64,
        h: f64,
        no_set_prior: bool,
        nulls: u8,
    ) -> (fmi3Status, bool, bool, f64) {
        let inst = &mut self.list::<M>()[k];
        let (mut event, mut terminate, mut early, mut last) = (true, true, true, f64::NAN);
        let bit = |b: u8| nulls & b != 0;
        // SAFETY: a live instance; each output NULL or writable.
        let s = status(unsafe {
            ex::do_step::<M>(
                inst.c,
                t,
                h,
                no_set_prior,
                if bit(1) { null_mut() } else { &mut event },
                if bit(2) { null_mut() } else { &mut terminate },
                if bit(4) { null_mut() } else { &mut early },
                if bit(8) { null_mut() } else { &mut last },
            )
        });
        if nulls != 0 {
            assert_eq!(s, fmi3Error, "fmi3DoStep with NULL outputs ({nulls:#x})");
            return (s, false, false, f64::NAN);
        }
        if s <= fmi3Warning {
            assert!(!terminate, "fmi3DoStep: terminateSimulation");
            assert!(
                last >= t && last <= t + h,
                "fmi3DoStep({t}, {h}): lastSuccessfulTime {last} is outside [t, t + h]"
            );
            assert!(
                !early || inst.early_return,
                "fmi3DoStep({t}, {h}): earlyReturn, but earlyReturnAllowed = false"
            );
            assert_eq!(
                early,
                last < t + h,
                "fmi3DoStep({t}, {h}): earlyReturn {early}, lastSuccessfulTime {last}"
            );
            assert!(
                !event || inst.event_mode,
                "fmi3DoStep({t}, {h}): eventHandlingNeeded, but eventModeUsed = false"
            );
            assert!(
                !early || !inst.event_mode || event,
                "fmi3DoStep({t}, {h}): an early return in event mode without eventHandlingNeeded"
            );
            inst.t = last;
        }
        (s, event, early, last)
    }

    /// `fmi3UpdateDiscreteStates`, checked: the status and the next event.
    unsafe fn update<M: Kind>(&mut self, k: usize, nulls: u8) -> (fmi3Status, Option<f64>) {
        let inst = &mut self.list::<M>()[k];
        let mut flags = [true; 5];
        let mut next = f64::NAN;
        let bit = |b: u8| nulls & b != 0;
        let [a, b, c, d, e] = &mut flags;
        let ptr = |p: &mut bool, b: u8| -> *mut bool {
            if bit(b) {
                null_mut()
            } else {
                p
            }
        };
        let (pa, pb, pc, pd, pe) = (ptr(a, 1), ptr(b, 2), ptr(c, 4), ptr(d, 8), ptr(e, 16));
        // SAFETY: a live instance; each output NULL or writable.
        let s = status(unsafe {
            ex::update_discrete_states::<M>(
                inst.c,
                pa,
                pb,
                pc,
                pd,
                pe,
                if bit(32) { null_mut() } else { &mut next },
            )
        });
        if nulls != 0 {
            assert_eq!(
                s, fmi3Error,
                "fmi3UpdateDiscreteStates with NULL outputs ({nulls:#x})"
            );
            return (s, None);
        }
        if !ok(s) {
            return (s, None);
        }
        assert_eq!(
            flags[..4],
            [false; 4],
            "fmi3UpdateDiscreteStates: flags {flags:?}"
        );
        if !flags[4] {
            return (s, None);
        }
        assert!(
            !next.is_nan(),
            "fmi3UpdateDiscreteStates: nextEventTime NaN"
        );
        if inst.t.is_finite() {
            assert!(
                next >= inst.t,
                "fmi3UpdateDiscreteStates: nextEventTime {next} before the FMU's time {}",
                inst.t
            );
        }
        (s, Some(next))
    }

    unsafe fn get_state<M: Kind>(&mut self, k: usize, reuse: Option<u8>, null: bool) {
        let inst = &mut self.list::<M>()[k];
        if null {
            // SAFETY: a live instance; the output NULL.
            let s =
                status(unsafe { ex2::get_fmu_state::<M>("fmi3GetFMUState", inst.c, null_mut()) });
            assert_eq!(s, fmi3Error, "fmi3GetFMUState with a NULL output");
            return;
        }
        let n = inst.states.len();
        let mut reuse = reuse.filter(|_| n > 0).map(|i| i as usize % n);
        if reuse.is_none() && n >= MAX_STATES {
            reuse = Some(0);
        }
        let mut p = reuse.map_or(null_mut(), |i| inst.states[i].p);
        // SAFETY: a live instance; `p` NULL or one of its live states.
        let s = status(unsafe { ex2::get_fmu_state::<M>("fmi3GetFMUState", inst.c, &mut p) });
        assert!(ok(s), "fmi3GetFMUState failed (status {s})");
        assert!(!p.is_null(), "fmi3GetFMUState gave NULL");
        let saved = Saved {
            p,
            t: inst.t,
            dim: inst.dim,
        };
        match reuse {
            Some(i) => inst.states[i] = saved,
            None => inst.states.push(saved),
        }
    }

    unsafe fn set_state<M: Kind>(&mut self, k: usize, from: Option<u8>, state: u8) {
        let src = from.map_or(k, |j| j as usize % self.list::<M>().len());
        if self.list::<M>()[src].states.is_empty() {
            // Something to set.
            // SAFETY: a live instance.
            unsafe { self.get_state::<M>(src, None, false) };
        }
        let list = self.list::<M>();
        let saved = list[src].pick(state);
        let same = list[src].variant == list[k].variant;
        let inst = &mut list[k];
        let p = saved.map_or(null_mut(), |s| s.p);
        // SAFETY: a live instance; `p` NULL or a live state of an instance
        // of the same FMU binary.
        let s = status(unsafe { ex2::set_fmu_state::<M>("fmi3SetFMUState", inst.c, p) });
        match saved {
            None => assert_eq!(s, fmi3Error, "fmi3SetFMUState(NULL) was accepted"),
            Some(_) if !same => assert!(
                !ok(s),
                "fmi3SetFMUState of another FMU's state was accepted"
            ),
            Some(saved) => {
                assert!(ok(s), "fmi3SetFMUState of an own state failed (status {s})");
                inst.t = saved.t;
                inst.dim = saved.dim;
            }
        }
    }

    unsafe fn free_state<M: Kind>(&mut self, k: usize, state: u8, null: bool) {
        let inst = &mut self.list::<M>()[k];
        // SAFETY (whole body): a live instance and its live states.
        unsafe {
            if null {
                let s = status(ex2::free_fmu_state::<M>(
                    "fmi3FreeFMUState",
                    inst.c,
                    null_mut(),
                ));
                assert_eq!(s, fmi3Error, "fmi3FreeFMUState(NULL) was accepted");
                return;
            }
            let i = state as usize % (inst.states.len() + 1);
            if i == inst.states.len() {
                // A pointer to a NULL state: nothing to free.
                let mut st: fmi3FMUState = null_mut();
                let s = status(ex2::free_fmu_state::<M>(
                    "fmi3FreeFMUState",
                    inst.c,
                    &mut st,
                ));
                assert!(ok(s), "fmi3FreeFMUState of a NULL state failed");
                return;
            }
            let mut st = inst.states[i].p;
            let s = status(ex2::free_fmu_state::<M>(
                "fmi3FreeFMUState",
                inst.c,
                &mut st,
            ));
            assert!(
                ok(s),
                "fmi3FreeFMUState of an own state failed (status {s})"
            );
            assert!(st.is_null(), "a freed state is set to NULL");
            inst.states.remove(i);
        }
    }

    unsafe fn serialize<M: Kind>(
        &mut self,
        k: usize,
        state: u8,
        bytes: StateBytes,
        into: Option<u8>,
        flags: u8,
    ) {
        const SIZE: &str = "fmi3SerializedFMUStateSize";
        const SER: &str = "fmi3SerializeFMUState";
        const DE: &str = "fmi3DeserializeFMUState";
        if self.list::<M>()[k].states.is_empty() {
            // Something to serialize.
            // SAFETY: a live instance.
            unsafe { self.get_state::<M>(k, None, false) };
        }
        let list = self.list::<M>();
        let c = list[k].c;
        let saved = list[k].pick(state);
        let p = saved.map_or(null_mut(), |s| s.p);
        // SAFETY (whole body): live instances and states; every buffer
        // holds the size passed.
        unsafe {
            if flags & 1 != 0 {
                let s = status(ex2::serialized_size::<M>(SIZE, c, p, null_mut()));
                assert_eq!(s, fmi3Error, "{SIZE} with a NULL size");
            }
            let mut size = usize::MAX;
            let s = status(ex2::serialized_size::<M>(SIZE, c, p, &mut size));
            let Some(saved) = saved else {
                assert_eq!(s, fmi3Error, "{SIZE} of a NULL state");
                return;
            };
            assert!(ok(s), "{SIZE} of an own state failed (status {s})");
            assert!(size > 0 && size < 1 << 24, "{SIZE}: {size}");
            let mut buf = vec![0u8; size];
            if size > 1 {
                let s = status(ex2::serialize::<M>(
                    SER,
                    c,
                    p,
                    buf.as_mut_ptr().cast(),
                    size - 1,
                ));
                assert!(!ok(s), "{SER}: a short buffer was accepted");
            }
            if flags & 2 != 0 {
                let s = status(ex2::serialize::<M>(SER, c, p, null_mut(), size));
                assert_eq!(s, fmi3Error, "{SER}: a NULL buffer was accepted");
            }
            let s = status(ex2::serialize::<M>(
                SER,
                c,
                p,
                buf.as_mut_ptr().cast(),
                size,
            ));
            assert!(ok(s), "{SER} of an own state failed (status {s})");
            let input: Vec<u8> = match bytes {
                StateBytes::Genuine => buf.clone(),
                StateBytes::Truncated(n) => buf[..n as usize % size].to_vec(),
                StateBytes::Flipped(at, bit) => {
                    let mut b = buf.clone();
                    b[at as usize % size] ^= 1 << (bit % 8);
                    b
                }
                StateBytes::Empty => Vec::new(),
            };
            let target = into.map_or(k, |j| j as usize % list.len());
            let same = list[target].variant == list[k].variant;
            let tc = list[target].c;
            let (ip, ilen) = if input.is_empty() {
                (null(), 0)
            } else {
                (input.as_ptr(), input.len())
            };
            if flags & 8 != 0 {
                let s = status(ex2::deserialize::<M>(DE, tc, ip.cast(), ilen, null_mut()));
                assert_eq!(s, fmi3Error, "{DE} with a NULL state output");
            }
            let n = list[target].states.len();
            let reuse = (flags & 4 != 0 && n > 0).then(|| state as usize % n);
            let mut out = reuse.map_or(null_mut(), |i| list[target].states[i].p);
            let s = status(ex2::deserialize::<M>(DE, tc, ip.cast(), ilen, &mut out));
            match bytes {
                StateBytes::Genuine if same => {
                    assert!(ok(s), "{DE}: the FMU's own serialization was refused")
                }
                StateBytes::Genuine => {
                    assert!(!ok(s), "{DE}: a state of another FMU was accepted")
                }
                StateBytes::Truncated(_) | StateBytes::Empty => {
                    assert!(
                        !ok(s),
                        "{DE}: {} of {size} bytes were accepted",
                        input.len()
                    )
                }
                StateBytes::Flipped(..) => {}
            }
            if !ok(s) {
                return;
            }
            assert!(!out.is_null(), "{DE} gave NULL");
            let genuine = matches!(bytes, StateBytes::Genuine);
            if genuine {
                // Serializing the deserialized state gives the same bytes.
                let mut size2 = 0;
                let s = status(ex2::serialized_size::<M>(SIZE, tc, out, &mut size2));
                assert!(
                    ok(s),
                    "{SIZE} of the deserialized state failed (status {s})"
                );
                assert_eq!(size2, size, "{SIZE} of the deserialized state");
                let mut again = vec![0u8; size2];
                let s = status(ex2::serialize::<M>(
                    SER,
                    tc,
                    out,
                    again.as_mut_ptr().cast(),
                    size2,
                ));
                assert!(ok(s), "{SER} of the deserialized state failed (status {s})");
                assert!(again == buf, "serialize ∘ deserialize is not the identity");
            }
            let new = Saved {
                p: out,
                t: if genuine { saved.t } else { f64::NAN },
                dim: if genuine { saved.dim } else { None },
            };
            let states = &mut list[target].states;
            match reuse {
                Some(i) => states[i] = new,
                None if states.len() < MAX_STATES => states.push(new),
                None => {
                    let s = status(ex2::free_fmu_state::<M>("fmi3FreeFMUState", tc, &mut out));
                    assert!(
                        ok(s),
                        "fmi3FreeFMUState of an own state failed (status {s})"
                    );
                }
            }
        }
    }

    /// A learner trial against the plant on a fixed grid.
    unsafe fn cosim(&mut self, op: &Cosim) {
        use learner_fmu::vr as lv;
        use plant_fmu::vr as pv;
        type P = AcrobotFmu;
        type L = LearnerFmu;
        let budget = (op.steps as usize % MAX_STEPS_PER_COSIM + 1).min(MAX_STEPS - self.steps);
        if budget == 0 {
            return;
        }
        // SAFETY (whole body): live instances; every array holds the count
        // passed.
        unsafe {
            let spawn = |world: &mut World, plant: bool| -> Option<usize> {
                let make = Make {
                    plant,
                    name: Name::Plain,
                    token: Token::Right,
                    logging_on: false,
                    event_mode: if plant {
                        op.plant_event_mode
                    } else {
                        op.event_mode
                    },
                    early_return: !plant && op.early_return,
                    required: Required::Null,
                    log: true,
                    env: true,
                    intermediate: true,
                    resources: false,
                    visible: false,
                };
                if plant {
                    if world.plants.len() >= MAX_INSTANCES {
                        let i = world.plants.pop().unwrap();
                        free::<P>(i);
                    }
                    world.instantiate::<P>(&make)
                } else {
                    if world.learners.len() >= MAX_INSTANCES {
                        let i = world.learners.pop().unwrap();
                        free::<L>(i);
                    }
                    world.instantiate::<L>(&make)
                }
            };
            let existing = (!op.fresh).then(|| {
                (
                    self.pick_default::<P>(op.plant),
                    self.pick_default::<L>(op.learner),
                )
            });
            let (p, l, prepare) = match existing {
                Some((Some(p), Some(l))) => (p, l, op.reset),
                _ => {
                    let Some(p) = spawn(self, true) else { return };
                    let Some(l) = spawn(self, false) else { return };
                    (p, l, true)
                }
            };
            let (pc, lc) = (self.plants[p].c, self.learners[l].c);
            let mut announced = None;
            if prepare {
                self.plain::<P>(p, 3);
                self.plain::<L>(l, 3);
                if let Some(c) = op.capacity {
                    self.configure::<L>(l, c as u64 % 34);
                }
                if let Some(m) = op.plant_m {
                    set_f64::<P>(pc, &[pv::PARAMS, pv::PARAMS + 1], &[m.get(), m.get()]);
                }
                if let Some(i) = op.period {
                    let period = [0.01, 0.05, 0.1, 0.2, 0.5][i as usize % 5];
                    set_f64::<L>(lc, &[lv::SAMPLE_PERIOD], &[period]);
                }
                let start = op.start.map_or(0.0, |s| s as f64 / 4.0);
                for (c, is_plant) in [(pc, true), (lc, false)] {
                    let s = if is_plant {
                        ex::enter_initialization_mode::<P>(c, false, 0.0, start, false, 0.0)
                    } else {
                        ex::enter_initialization_mode::<L>(c, false, 0.0, start, false, 0.0)
                    };
                    if !ok(s) {
                        return;
                    }
                }
                self.plants[p].t = start;
                self.learners[l].t = start;
                if !ok(call::<P>(
                    pc,
                    "fmi3ExitInitializationMode",
                    Instance::<P>::exit_initialization_mode,
                )) || !ok(call::<L>(
                    lc,
                    "fmi3ExitInitializationMode",
                    Instance::<L>::exit_initialization_mode,
                )) {
                    return;
                }
                if self.plants[p].event_mode {
                    self.update::<P>(p, 0);
                    call::<P>(pc, "fmi3EnterStepMode", Instance::<P>::enter_step_mode);
                }
                if self.learners[l].event_mode {
                    let (s, next) = self.update::<L>(l, 0);
                    if !ok(s) {
                        return;
                    }
                    announced = next;
                    call::<L>(lc, "fmi3EnterStepMode", Instance::<L>::enter_step_mode);
                }
            }
            let states: Vec<u32> = (0..4).map(|i| pv::STATE + i).collect();
            let inputs: Vec<u32> = (0..4).map(|i| lv::INPUTS + i).collect();
            let h = op.grid.h();
            let mut t = self.learners[l].t;
            let mut used = 0;
            while used < budget && t.is_finite() {
                let mut x = [0.0; 4];
                if !ok(get_f64::<P>(pc, &states, &mut x)) || !ok(set_f64::<L>(lc, &inputs, &x)) {
                    break;
                }
                let (s, done) = self.get_values::<L, bool>(
                    l,
                    "fmi3GetBoolean",
                    Type3::Boolean,
                    &[lv::TRIAL_DONE],
                    Refs::Given,
                    Count::Exact,
                    ex::to_boolean,
                );
                if !ok(s) {
                    break;
                }
                if done[0] {
                    // The outcome (the update is computed here).
                    self.get_values::<L, f64>(
                        l,
                        "fmi3GetFloat64",
                        Type3::Float64,
                        &[
                            lv::TF,
                            lv::TERMINAL_ERROR,
                            lv::STEP,
                            lv::NEXT_TF,
                            lv::NEXT_SCHEDULE,
                            lv::NEXT_THETA,
                        ],
                        Refs::Given,
                        Count::Exact,
                        ex::to_float64,
                    );
                    break;
                }
                let mut u = [0.0];
                if !ok(get_f64::<L>(lc, &[lv::U], &mut u)) || !ok(set_f64::<P>(pc, &[pv::U], &u)) {
                    break;
                }
                let target = ((t / h + 1e-9).floor() + 1.0) * h;
                let step = target - t;
                if !(step.is_finite() && step > 0.0 && step <= MAX_H) {
                    break;
                }
                used += 1;
                let (s, event, early, last) = self.step::<L>(l, t, step, false, 0);
                if !ok(s) {
                    break;
                }
                if early && self.learners[l].event_mode {
                    if let Some(a) = announced {
                        assert_eq!(
                            last.to_bits(),
                            a.to_bits(),
                            "an early return at {last}, not at the event {a} fmi3UpdateDiscreteStates announced"
                        );
                    }
                }
                // (A step of 0 is refused: the plant stays where it is.)
                if last.is_nan() || last <= t || !ok(self.step::<P>(p, t, last - t, false, 0).0) {
                    break;
                }
                t = last;
                if event {
                    if !ok(call::<L>(
                        lc,
                        "fmi3EnterEventMode",
                        Instance::<L>::enter_event_mode,
                    )) || !ok(get_f64::<P>(pc, &states, &mut x))
                        || !ok(set_f64::<L>(lc, &inputs, &x))
                    {
                        break;
                    }
                    let (s, next) = self.update::<L>(l, 0);
                    if !ok(s) {
                        break;
                    }
                    announced = next;
                    if !ok(call::<L>(
                        lc,
                        "fmi3EnterStepMode",
                        Instance::<L>::enter_step_mode,
                    )) {
                        break;
                    }
                }
            }
            self.steps += used;
        }
    }
}

fuzz_target!(|calls: Vec<Call>| {
    let mut world = World::default();
    for c in calls.iter().take(MAX_CALLS) {
        // SAFETY: instances and states are live (freed ones are forgotten);
        // arrays hold the lengths passed.
        unsafe { world.call(c) };
    }
});
