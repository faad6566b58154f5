//! # mintime-modelfile
//!
//! Model files: a plant written as TOML (format 1, `docs/model-files.md`)
//! instead of Rust, in the input-affine form of eq. (1),
//! `ẋ = f(x) + G(x) u`, or the mechanical form `M(q) q̈ + h(q, q̇) = B(q) u`.
//! A file is parsed (TOML by the `toml` crate, expressions by a pest
//! grammar, [`expr`]), checked (names, dimensions, bounds; every error
//! names the file, line and column), differentiated symbolically
//! ([`graph`]: `∂f/∂x`, `∂g_j/∂x`, `∂f/∂θ`, `∂g_j/∂θ`, never by finite
//! differences) and compiled into the core's tape. The result is a
//! [`CompiledEntry`]: it enters the registry as a built-in does, and every
//! front end uses it through the same `AnyModel`.

pub mod expr;
pub mod graph;

use std::collections::{BTreeMap, HashMap, HashSet};
use std::fmt;
use std::path::Path;
use std::sync::{Mutex, OnceLock};

use mintime_core::family::{Parameter, Role};
use mintime_core::limits::{CAPACITY, MAX_INPUTS, MAX_INSTRUCTIONS, MAX_PARAMETERS, MAX_STATES};
use mintime_core::models::compiled::{Compiled, Form, Layout};
use mintime_core::registry::{AnyModel, CompiledEntry};
use mintime_core::schedule::Schedule;
use serde::Deserialize;
use toml::Spanned;

use crate::expr::{ExprError, Scope};
use crate::graph::{Graph, Id};

/// The format version this crate reads.
pub const FORMAT: i64 = 1;
/// Largest model file read (bytes); checked before the file is read whole.
pub const MAX_FILE: u64 = 256 * 1024;
/// Most `let` definitions.
pub const MAX_LETS: usize = 256;
/// Most expression nodes translated (a tape holds `MAX_INSTRUCTIONS`):
/// beyond it the translation stops, not after the whole file.
const MAX_NODES: usize = 4 * MAX_INSTRUCTIONS;

/// A model file's error: where, and what.
#[derive(Debug, Clone, PartialEq)]
pub struct Error {
    /// The file (as given).
    pub file: String,
    /// Line, from 1.
    pub line: usize,
    /// Column (characters), from 1.
    pub column: usize,
    /// What is wrong, the offending text and what was expected.
    pub message: String,
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}:{}:{}: {}",
            self.file, self.line, self.column, self.message
        )
    }
}

impl std::error::Error for Error {}

/// The closest of `known` to `name`, as " (did you mean 'x'?)", or "".
pub fn suggest<'a>(name: &str, known: impl Iterator<Item = &'a str>) -> String {
    known
        .map(|k| (strsim::damerau_levenshtein(name, k), k))
        .filter(|(d, k)| *d <= 2.max(k.len() / 3))
        .min()
        .map(|(_, k)| format!(" (did you mean '{k}'?)"))
        .unwrap_or_default()
}

/// Loads a model file: its size checked first, then parsed and compiled.
/// The same content loaded twice gives the same entry.
pub fn load(path: &Path) -> Result<&'static CompiledEntry, Error> {
    from_text(&read(path)?, &path.display().to_string())
}

/// A model file's text: its size checked before it is read, a byte that
/// is not UTF-8 located. What [`load`] compiles; front ends that also hash
/// the text ([`content_hash`]) read it here.
pub fn read(path: &Path) -> Result<String, Error> {
    let file = path.display().to_string();
    let at_start = |message: String| Error {
        file: file.clone(),
        line: 1,
        column: 1,
        message,
    };
    let meta = std::fs::metadata(path).map_err(|e| at_start(format!("cannot read: {e}")))?;
    // A device or a FIFO might never end; a directory is no file.
    if !meta.is_file() {
        return Err(at_start("not a regular file".into()));
    }
    if meta.len() > MAX_FILE {
        return Err(at_start(format!(
            "the file is {} bytes; a model file is at most {MAX_FILE}",
            meta.len()
        )));
    }
    let bytes = std::fs::read(path).map_err(|e| at_start(format!("cannot read: {e}")))?;
    let text = String::from_utf8(bytes).map_err(|e| {
        // Located at the first byte that is not UTF-8.
        let (bytes, valid) = (e.as_bytes(), e.utf8_error().valid_up_to());
        let before = std::str::from_utf8(&bytes[..valid]).unwrap_or_default();
        Source {
            text: before,
            file: &file,
        }
        .error(
            valid,
            format!(
                "not UTF-8 text: the byte 0x{:02x} begins no character",
                bytes[valid]
            ),
        )
    })?;
    Ok(text)
}

/// Compiles a model file's text (`file` names it in errors). The entry
/// and its tables live for the process: one per distinct text.
pub fn from_text(text: &str, file: &str) -> Result<&'static CompiledEntry, Error> {
    static LOADED: OnceLock<Mutex<HashMap<String, &'static CompiledEntry>>> = OnceLock::new();
    let loaded = LOADED.get_or_init(Default::default);
    if let Some(entry) = loaded.lock().map_err(|_| poisoned(file))?.get(text) {
        return Ok(entry);
    }
    if text.len() as u64 > MAX_FILE {
        return Err(Error {
            file: file.into(),
            line: 1,
            column: 1,
            message: format!(
                "the text is {} bytes; a model file is at most {MAX_FILE}",
                text.len()
            ),
        });
    }
    let entry: &'static CompiledEntry = Box::leak(Box::new(compile(text, file)?));
    loaded
        .lock()
        .map_err(|_| poisoned(file))?
        .insert(text.to_owned(), entry);
    Ok(entry)
}

fn poisoned(file: &str) -> Error {
    Error {
        file: file.into(),
        line: 1,
        column: 1,
        message: "a panic elsewhere left the model cache unusable".into(),
    }
}

/// A string for the process (names and units of loaded files): each
/// distinct string once.
fn intern(s: &str) -> &'static str {
    static STRINGS: OnceLock<Mutex<HashSet<&'static str>>> = OnceLock::new();
    let mut set = STRINGS
        .get_or_init(Default::default)
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    if let Some(k) = set.get(s) {
        return k;
    }
    let k: &'static str = Box::leak(s.to_owned().into_boxed_str());
    set.insert(k);
    k
}

/// The FNV-1a 64-bit hash of a model file's text, as state files record
/// it.
pub fn content_hash(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3)
    })
}

// --- the raw file ------------------------------------------------------------

#[derive(Deserialize)]
#[serde(
    untagged,
    expecting = "expected an expression: a number, or a string such as \"k*x1\""
)]
enum Expr {
    Number(f64),
    Text(String),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    format: Spanned<i64>,
    name: Spanned<String>,
    #[serde(default)]
    summary: String,
    states: Spanned<Vec<RawState>>,
    inputs: Spanned<Vec<RawInput>>,
    #[serde(default)]
    parameter: Vec<RawParameter>,
    dynamics: Spanned<RawDynamics>,
    task: Spanned<RawTask>,
    #[serde(default)]
    identify: Option<Spanned<BTreeMap<String, Spanned<Expr>>>>,
    #[serde(default)]
    learn: Option<RawLearn>,
}

#[derive(Deserialize)]
#[serde(
    deny_unknown_fields,
    expecting = "a state: { name = \"…\", unit = \"…\" }"
)]
struct RawState {
    name: Spanned<String>,
    #[serde(default)]
    unit: String,
}

#[derive(Deserialize)]
#[serde(
    deny_unknown_fields,
    expecting = "an input: { name = \"…\", max = \"…\" }"
)]
struct RawInput {
    name: Spanned<String>,
    /// Documentation only: no table holds input units.
    #[serde(default, rename = "unit")]
    _unit: String,
    max: Spanned<Expr>,
    min: Option<Spanned<Expr>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, expecting = "a [[parameter]] table")]
struct RawParameter {
    name: Spanned<String>,
    #[serde(default)]
    unit: String,
    nominal: Spanned<f64>,
    lower: Option<f64>,
    upper: Option<f64>,
    lower_open: Option<bool>,
    role: Option<Spanned<String>>,
    #[serde(default)]
    description: String,
}

type Rows = Vec<Vec<Spanned<Expr>>>;

#[derive(Deserialize)]
#[serde(deny_unknown_fields, expecting = "the [dynamics] table")]
struct RawDynamics {
    #[serde(rename = "let", default)]
    lets: BTreeMap<String, Spanned<Expr>>,
    f: Option<Spanned<Vec<Spanned<Expr>>>>,
    g: Option<Spanned<Rows>>,
    q: Option<Spanned<Vec<Spanned<String>>>>,
    #[serde(rename = "M")]
    m: Option<Spanned<Rows>>,
    h: Option<Spanned<Vec<Spanned<Expr>>>>,
    #[serde(rename = "B")]
    b: Option<Spanned<Rows>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, expecting = "the [task] table")]
struct RawTask {
    x0: Spanned<Vec<Spanned<Expr>>>,
    xf: Spanned<Vec<Spanned<Expr>>>,
    guess: Spanned<Guess>,
}

#[derive(Deserialize)]
#[serde(
    untagged,
    expecting = "expected the guess: a list of signed durations (s), or one list per input"
)]
enum Guess {
    One(Vec<f64>),
    Several(Vec<Vec<f64>>),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, expecting = "the [learn] table")]
struct RawLearn {
    plant: Option<Spanned<BTreeMap<String, f64>>>,
}

// --- compiling ---------------------------------------------------------------

/// Positions in the file's text.
struct Source<'a> {
    text: &'a str,
    file: &'a str,
}

impl Source<'_> {
    fn error(&self, byte: usize, message: impl Into<String>) -> Error {
        // An offset inside an escaped string may land within a character.
        let mut byte = byte.min(self.text.len());
        while !self.text.is_char_boundary(byte) {
            byte -= 1;
        }
        // One line: control characters (of a quoted text) escaped.
        let mut text = String::new();
        for c in message.into().chars() {
            if c.is_control() {
                text.extend(c.escape_default());
            } else {
                text.push(c);
            }
        }
        let before = &self.text[..byte];
        let line = before.matches('\n').count() + 1;
        let column = before[before.rfind('\n').map_or(0, |i| i + 1)..]
            .chars()
            .count()
            + 1;
        Error {
            file: self.file.into(),
            line,
            column,
            message: text,
        }
    }

    fn at<T>(&self, spanned: &Spanned<T>, message: impl Into<String>) -> Error {
        self.error(spanned.span().start, message)
    }
}

const RESERVED: &[&str] = &[
    "pi", "sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "exp",
    "log", "sqrt",
];

#[derive(Clone, Copy)]
enum Let {
    Pending,
    Busy,
    Done(Id),
}

/// Names while expressions are translated.
struct Names<'a> {
    src: &'a Source<'a>,
    states: Vec<String>,
    parameters: Vec<String>,
    lets: &'a BTreeMap<String, Spanned<Expr>>,
    /// The physical parameters' names.
    physical: Vec<String>,
    /// Whether the dynamics may use the physical parameters directly (no
    /// `[identify]`: they are the identified ones).
    direct: bool,
    /// The identified parameters' names (tape inputs after the table's):
    /// what the dynamics see in place of the table's.
    identified: Vec<String>,
    resolved: HashMap<String, Let>,
    /// Whether the state may appear (not in the task and bounds).
    allow_states: bool,
    /// An error inside a `let` (its own location), reported instead of the
    /// one at the use.
    inner: Option<Error>,
    /// The nesting of the definitions being translated (each one level
    /// and its own nesting), at most `MAX_NESTING`: their translation
    /// recurses.
    depth: usize,
}

impl Names<'_> {
    fn known(&self) -> impl Iterator<Item = &str> {
        self.states
            .iter()
            .chain(&self.parameters)
            .chain(&self.identified)
            .map(String::as_str)
            .chain(self.lets.keys().map(String::as_str))
    }
}

impl Scope for Names<'_> {
    fn resolve(&mut self, graph: &mut Graph, name: &str) -> Result<Id, String> {
        if self.allow_states {
            if let Some(k) = self.identified.iter().position(|s| s == name) {
                return Ok(graph.var((self.states.len() + self.parameters.len() + k) as u16));
            }
            if !self.direct && self.physical.iter().any(|p| p == name) {
                return Err(format!(
                    "the physical parameter '{name}' enters the dynamics directly, but [identify] \
                     names what the exact learner estimates: use the combinations it defines \
                     (or identify it on its own: {name} = \"{name}\")"
                ));
            }
        }
        if let Some(k) = self.states.iter().position(|s| s == name) {
            if !self.allow_states {
                return Err(format!(
                    "the state '{name}' cannot appear here: bounds and the task depend on the parameters only"
                ));
            }
            return Ok(graph.var(k as u16));
        }
        if let Some(k) = self.parameters.iter().position(|s| s == name) {
            return Ok(graph.var((self.states.len() + k) as u16));
        }
        if let Some(def) = self.lets.get(name) {
            if !self.allow_states {
                return Err(format!(
                    "the definition '{name}' cannot appear here: bounds and the task depend on the parameters only"
                ));
            }
            match self.resolved.get(name).copied().unwrap_or(Let::Pending) {
                Let::Done(id) => return Ok(id),
                Let::Busy => {
                    return Err(format!(
                        "the definitions form a cycle through '{name}' (a definition may not use itself)"
                    ))
                }
                Let::Pending => {}
            }
            let cost = 1 + match def.get_ref() {
                Expr::Text(text) => expr::nesting(text, usize::MAX).unwrap_or(0),
                Expr::Number(_) => 0,
            };
            if self.depth + cost > expr::MAX_NESTING {
                return Err(format!(
                    "the definitions nest deeper than {} through '{name}' (each one level, and its own parentheses, calls and powers)",
                    expr::MAX_NESTING
                ));
            }
            self.resolved.insert(name.into(), Let::Busy);
            self.depth += cost;
            let translated = translate(self.src, def, graph, self);
            self.depth -= cost;
            let id = match translated {
                Ok(id) => id,
                Err(e) => {
                    let message = format!("in the definition of '{name}'");
                    if self.inner.is_none() {
                        self.inner = Some(e);
                    }
                    return Err(message);
                }
            };
            self.resolved.insert(name.into(), Let::Done(id));
            return Ok(id);
        }
        Err(format!(
            "unknown name '{name}'{}",
            suggest(name, self.known())
        ))
    }
}

/// Translates one spanned expression, an error located in the file.
fn translate(
    src: &Source<'_>,
    e: &Spanned<Expr>,
    graph: &mut Graph,
    names: &mut Names<'_>,
) -> Result<Id, Error> {
    match e.get_ref() {
        Expr::Number(v) => {
            if !v.is_finite() || v.abs() > 1e300 {
                return Err(src.at(
                    e,
                    format!("the number {} is not finite or beyond 1e300", short(*v)),
                ));
            }
            Ok(graph.num(*v))
        }
        Expr::Text(text) => {
            // Offsets inside the string: past the opening quote.
            let quote = if src.text[e.span().start..].starts_with("'''")
                || src.text[e.span().start..].starts_with("\"\"\"")
            {
                3
            } else {
                1
            };
            let id =
                expr::translate(text, graph, names).map_err(|ExprError { offset, message }| {
                    names.inner.take().unwrap_or_else(|| {
                        src.error(
                            e.span().start + quote + offset,
                            format!("{message} in \"{}\"", shorten(text)),
                        )
                    })
                })?;
            if graph.len() > MAX_NODES {
                return Err(src.at(e, format!(
                    "the compiled model needs more tape instructions than the {MAX_INSTRUCTIONS} there are (the expressions up to here make more than {MAX_NODES} nodes)"
                )));
            }
            Ok(id)
        }
    }
}

/// A number for a message: `1e301`, not its 302 digits.
fn short(v: f64) -> String {
    if v == 0.0 || (1e-5..1e16).contains(&v.abs()) || !v.is_finite() {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

fn shorten(text: &str) -> String {
    if text.chars().count() <= 60 {
        text.into()
    } else {
        format!("{}…", text.chars().take(57).collect::<String>())
    }
}

fn role_of(src: &Source<'_>, role: &Option<Spanned<String>>) -> Result<Role, Error> {
    match role.as_ref().map(|r| (r, r.get_ref().as_str())) {
        None | Some((_, "physical")) => Ok(Role::Physical),
        Some((_, "bound")) => Ok(Role::Bound),
        Some((_, "task")) => Ok(Role::Task),
        Some((r, other)) => Err(src.at(
            r,
            format!("unknown role '{other}', expected physical, bound or task"),
        )),
    }
}

fn check_name(
    src: &Source<'_>,
    name: &Spanned<String>,
    seen: &mut HashSet<String>,
) -> Result<(), Error> {
    let n = name.get_ref();
    let valid = n
        .chars()
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    if !valid {
        return Err(src.at(
            name,
            format!("'{n}' is not a name: a letter or '_', then letters, digits or '_'"),
        ));
    }
    if RESERVED.contains(&n.as_str()) {
        return Err(src.at(
            name,
            format!("'{n}' is reserved (a constant or a function)"),
        ));
    }
    if !seen.insert(n.clone()) {
        return Err(src.at(name, format!("'{n}' is defined twice")));
    }
    Ok(())
}

fn dimension_error<T>(
    src: &Source<'_>,
    at: &Spanned<T>,
    what: &str,
    expected: usize,
    found: usize,
) -> Error {
    src.at(
        at,
        format!("{what} has {found} entries, expected {expected}"),
    )
}

fn compile(text: &str, file: &str) -> Result<CompiledEntry, Error> {
    let src = Source { text, file };
    let raw: RawFile = toml::from_str(text).map_err(|e| {
        // Of syntax errors, the earliest: the one reported first may be
        // found later (an unclosed string as an unclosed array at the end).
        let (_, errors) = toml::de::DeTable::parse_recoverable(text);
        let e = errors
            .into_iter()
            .chain([e])
            .min_by_key(|e| e.span().map_or(usize::MAX, |s| s.start))
            .expect("one error at least");
        src.error(
            e.span().map_or(0, |s| s.start),
            e.message().trim().replace('\n', " "),
        )
    })?;
    if *raw.format.get_ref() != FORMAT {
        return Err(src.at(
            &raw.format,
            format!(
                "format {} is not known; this mintime reads format {FORMAT}",
                raw.format.get_ref()
            ),
        ));
    }
    let mut seen = HashSet::new();
    check_model_name(&src, &raw.name)?;
    let n = raw.states.get_ref().len();
    let r = raw.inputs.get_ref().len();
    if n == 0 || n > MAX_STATES {
        return Err(src.at(
            &raw.states,
            format!("{n} states; a model has 1 to {MAX_STATES}"),
        ));
    }
    if r == 0 || r > MAX_INPUTS {
        return Err(src.at(
            &raw.inputs,
            format!("{r} inputs; a model has 1 to {MAX_INPUTS}"),
        ));
    }
    if raw.parameter.len() > MAX_PARAMETERS {
        return Err(src.at(
            &raw.parameter[MAX_PARAMETERS].name,
            format!(
                "{} parameters; a model has at most {MAX_PARAMETERS}",
                raw.parameter.len()
            ),
        ));
    }
    for s in raw.states.get_ref() {
        check_name(&src, &s.name, &mut seen)?;
    }
    for i in raw.inputs.get_ref() {
        check_name(&src, &i.name, &mut seen)?;
    }
    // The parameter table.
    let mut table = Vec::new();
    for p in &raw.parameter {
        check_name(&src, &p.name, &mut seen)?;
        let role = role_of(&src, &p.role)?;
        let base = match role {
            Role::Task => Parameter::task("", "", "", 0.0),
            Role::Bound => Parameter::bound("", "", "", 0.0),
            Role::Physical => Parameter::positive("", "", "", 0.0),
        };
        let lower = p.lower.unwrap_or(base.lower);
        let upper = p.upper.unwrap_or(base.upper);
        let lower_open = p.lower_open.unwrap_or(if p.lower.is_some() {
            role != Role::Task
        } else {
            base.lower_open
        });
        if !(lower.is_finite() && upper.is_finite() && lower <= upper) {
            return Err(src.at(&p.name, "lower and upper must be finite with lower ≤ upper"));
        }
        let param = Parameter {
            name: intern(p.name.get_ref()),
            unit: intern(if p.unit.is_empty() { "1" } else { &p.unit }),
            description: intern(&p.description),
            nominal: *p.nominal.get_ref(),
            lower,
            lower_open,
            upper,
            role,
        };
        if !param.nominal.is_finite() || !param.admits(param.nominal) {
            return Err(src.at(
                &p.nominal,
                format!(
                    "the nominal value {} of '{}' is outside its bounds [{}, {}]",
                    short(param.nominal),
                    param.name,
                    short(lower),
                    short(upper)
                ),
            ));
        }
        table.push(param);
    }
    let dynamics = raw.dynamics.get_ref();
    if dynamics.lets.len() > MAX_LETS {
        return Err(src.at(&raw.dynamics, format!("more than {MAX_LETS} definitions")));
    }
    for (name, def) in &dynamics.lets {
        let spanned = Spanned::new(def.span(), name.clone());
        check_name(&src, &spanned, &mut seen)?;
    }
    let mut graph = Graph::default();
    let mut names = Names {
        src: &src,
        states: raw
            .states
            .get_ref()
            .iter()
            .map(|s| s.name.get_ref().clone())
            .collect(),
        parameters: table.iter().map(|p| p.name.to_string()).collect(),
        lets: &dynamics.lets,
        physical: table
            .iter()
            .filter(|p| p.role == Role::Physical)
            .map(|p| p.name.to_string())
            .collect(),
        direct: true,
        identified: Vec::new(),
        resolved: HashMap::new(),
        allow_states: false,
        inner: None,
        depth: 0,
    };
    // Section 0: bounds and task.
    let mut task_outputs = Vec::new();
    let mut lower_ids = Vec::new();
    let mut upper_ids = Vec::new();
    for input in raw.inputs.get_ref() {
        let hi = translate(&src, &input.max, &mut graph, &mut names)?;
        let lo = match &input.min {
            Some(m) => translate(&src, m, &mut graph, &mut names)?,
            None => graph.neg(hi),
        };
        lower_ids.push(lo);
        upper_ids.push(hi);
    }
    let task = raw.task.get_ref();
    let boundary = |list: &Spanned<Vec<Spanned<Expr>>>,
                    what: &str,
                    names: &mut Names<'_>,
                    graph: &mut Graph| {
        if list.get_ref().len() != n {
            return Err(dimension_error(&src, list, what, n, list.get_ref().len()));
        }
        list.get_ref()
            .iter()
            .map(|e| translate(&src, e, graph, names))
            .collect::<Result<Vec<_>, _>>()
    };
    let x0 = boundary(&task.x0, "x0", &mut names, &mut graph)?;
    let xf = boundary(&task.xf, "xf", &mut names, &mut graph)?;
    // The identified parameters: the file's combinations, or the physical
    // parameters themselves.
    let mut theta = Vec::new();
    match &raw.identify {
        Some(defs) => {
            if defs.get_ref().len() > MAX_PARAMETERS {
                return Err(src.at(
                    defs,
                    format!("more than {MAX_PARAMETERS} identified parameters"),
                ));
            }
            if defs.get_ref().is_empty() {
                return Err(src.at(
                    defs,
                    "[identify] is empty: name the combinations the exact learner estimates, \
                     or leave [identify] out to identify the physical parameters",
                ));
            }
            names.direct = false;
            for (name, def) in defs.get_ref() {
                // A physical parameter may be identified under its own name
                // (`bf = "bf"`): in the dynamics the estimate stands for it.
                if !names.physical.contains(name) {
                    check_name(&src, &Spanned::new(def.span(), name.clone()), &mut seen)?;
                }
                theta.push((name.clone(), translate(&src, def, &mut graph, &mut names)?));
            }
        }
        None => {
            for (k, p) in table.iter().enumerate() {
                if p.role == Role::Physical {
                    theta.push((p.name.to_string(), graph.var((n + k) as u16)));
                }
            }
        }
    }
    names.identified = theta.iter().map(|(name, _)| name.clone()).collect();
    // Section 1: the dynamics.
    names.allow_states = true;
    let (form, values) = dynamics_values(&src, &raw, n, r, &mut graph, &mut names)?;
    // Every definition is checked, used or not.
    for (name, def) in &dynamics.lets {
        if !matches!(names.resolved.get(name), Some(Let::Done(_))) {
            let spanned = Spanned::new(def.span(), Expr::Text(name.clone()));
            translate(&src, &spanned, &mut graph, &mut names)?;
        }
    }
    // Before differentiating: the values alone may not fit.
    let roots: Vec<Id> = values.iter().flatten().flatten().copied().collect();
    if graph.reached(&roots) + roots.len() > MAX_INSTRUCTIONS {
        return Err(src.at(
            &raw.dynamics,
            format!("the compiled model needs more tape instructions than the {MAX_INSTRUCTIONS} there are"),
        ));
    }
    let inputs = n + table.len() + theta.len();
    let layout = Layout {
        form,
        states: n,
        inputs: r,
        identified: theta.len(),
    };
    let blocks = layout.task();
    for j in 0..r {
        task_outputs.push((blocks[0].at(0, j, 0) as u16, lower_ids[j]));
        task_outputs.push((blocks[1].at(0, j, 0) as u16, upper_ids[j]));
    }
    for i in 0..n {
        task_outputs.push((blocks[2].at(0, i, 0) as u16, x0[i]));
        task_outputs.push((blocks[3].at(0, i, 0) as u16, xf[i]));
    }
    for (k, (_, id)) in theta.iter().enumerate() {
        task_outputs.push((blocks[4].at(0, k, 0) as u16, *id));
    }
    let variables: [Vec<u16>; 3] = [
        vec![0],
        (0..n as u16).collect(),
        ((n + table.len()) as u16..inputs as u16).collect(),
    ];
    if layout.outputs() > mintime_core::limits::MAX_OUTPUTS {
        return Err(src.at(
            &raw.dynamics,
            format!(
                "the compiled model needs {} tape outputs (values and derivatives); the tape holds {}: \
                 identify fewer parameters",
                layout.outputs(),
                mintime_core::limits::MAX_OUTPUTS
            ),
        ));
    }
    let mut sections = vec![task_outputs];
    for (level, vars) in variables.iter().enumerate() {
        let blocks = layout.dynamics(level + 1);
        let mut outs = Vec::new();
        for (b, matrix) in values.iter().enumerate() {
            for (k, &var) in vars.iter().enumerate() {
                for (i, row) in matrix.iter().enumerate() {
                    for (j, &id) in row.iter().enumerate() {
                        let value = if level == 0 {
                            id
                        } else {
                            graph.derivative(id, var)
                        };
                        // Outputs start zero and only stores change them:
                        // a zero entry (most derivatives) costs nothing.
                        if graph.constant(value) != Some(0.0) {
                            outs.push((blocks[b].at(k, i, j) as u16, value));
                        }
                    }
                }
            }
        }
        sections.push(outs);
    }
    let tape = graph::emit(
        &graph,
        inputs as u16,
        layout.outputs() as u16,
        &sections,
        (1u64 << n) - 1,
    )
    .map_err(|e| {
        src.at(
            &raw.dynamics,
            format!(
                "the compiled model needs more {} than the {} there are",
                e.what, e.limit
            ),
        )
    })?;
    let compiled = Compiled::new(tape, form, (n, r), (table.len(), theta.len()))
        .map_err(|e| src.at(&raw.dynamics, format!("the compiled model is refused: {e}")))?;
    let guess = guess_schedule(&src, &task.guess, r)?;
    let mismatch = plant_mismatch(&src, &raw.learn, &table)?;
    let states: Vec<&'static str> = raw
        .states
        .get_ref()
        .iter()
        .map(|s| {
            if s.unit.is_empty() {
                intern(s.name.get_ref())
            } else {
                intern(&format!("{} ({})", s.name.get_ref(), s.unit))
            }
        })
        .collect();
    // Section 0 at the nominal values, each located (the core's check
    // below names no expression).
    let point: Vec<f64> = std::iter::repeat_n(0.0, n)
        .chain(table.iter().map(|p| p.nominal))
        .chain(std::iter::repeat_n(0.0, theta.len()))
        .collect();
    for (j, input) in raw.inputs.get_ref().iter().enumerate() {
        let (lo, hi) = (
            graph.value(lower_ids[j], &point),
            graph.value(upper_ids[j], &point),
        );
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            let at = match &input.min {
                Some(min) if hi.is_finite() => min,
                _ => &input.max,
            };
            return Err(src.at(
                at,
                format!(
                    "the bounds of input '{}' are [{}, {}] at the nominal values; they must be finite, min < max",
                    input.name.get_ref(),
                    short(lo),
                    short(hi)
                ),
            ));
        }
    }
    let mut located = Vec::new();
    for (list, ids, what) in [(&task.x0, &x0, "x0"), (&task.xf, &xf, "xf")] {
        for (i, (e, &id)) in list.get_ref().iter().zip(ids).enumerate() {
            located.push((e, id, format!("{what}[{i}]")));
        }
    }
    if let Some(defs) = &raw.identify {
        for (e, (name, id)) in defs.get_ref().values().zip(&theta) {
            located.push((e, *id, format!("'{name}'")));
        }
    }
    for (e, id, what) in located {
        let v = graph.value(id, &point);
        if !v.is_finite() {
            return Err(src.at(e, format!("{what} is {} at the nominal values", short(v))));
        }
    }
    // The nominal model must stand (bounds, task, the mass matrix at x0),
    // checked before its parts are kept for the process.
    let nominal: Vec<f64> = table.iter().map(|p| p.nominal).collect();
    let refused = |e| src.at(&raw.task, format!("the nominal model is refused: {e}"));
    let (_, _, x0_value, xf_value, _) = compiled.task(&nominal).map_err(refused)?;
    mintime_core::error::check_state(&x0_value, "initial state").map_err(refused)?;
    mintime_core::error::check_state(&xf_value, "target state").map_err(refused)?;
    if let Form::Mechanical = form {
        check_mass_matrix(&src, &raw, &graph, &values[0], &compiled, &nominal)?;
    }
    let entry = CompiledEntry {
        name: intern(raw.name.get_ref()),
        summary: intern(&raw.summary),
        states: Box::leak(states.into_boxed_slice()),
        parameters: Box::leak(table.into_boxed_slice()),
        plant_mismatch: Box::leak(mismatch.into_boxed_slice()),
        guess,
        compiled: Box::leak(Box::new(compiled)),
    };
    // The same through the entry (what every front end calls): it holds
    // once the checks above do.
    entry
        .check(&nominal)
        .and_then(|()| entry.task(&nominal).map(|_| ()))
        .map_err(refused)?;
    Ok(entry)
}

fn check_model_name(src: &Source<'_>, name: &Spanned<String>) -> Result<(), Error> {
    let n = name.get_ref();
    let valid = !n.is_empty()
        && n.len() <= 64
        && n.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
    if valid {
        Ok(())
    } else {
        Err(src.at(
            name,
            format!("the model name '{n}' must be 1 to 64 letters, digits, '-' or '_'"),
        ))
    }
}

type Matrix = Vec<Vec<Id>>;

/// The dynamics' value matrices in the layout's block order: `[f, G]`
/// (affine) or `[M, h, B]` (mechanical).
fn dynamics_values(
    src: &Source<'_>,
    raw: &RawFile,
    n: usize,
    r: usize,
    graph: &mut Graph,
    names: &mut Names<'_>,
) -> Result<(Form, Vec<Matrix>), Error> {
    let d = raw.dynamics.get_ref();
    let column = |list: &Spanned<Vec<Spanned<Expr>>>,
                  what: &str,
                  rows: usize,
                  graph: &mut Graph,
                  names: &mut Names<'_>|
     -> Result<Matrix, Error> {
        if list.get_ref().len() != rows {
            return Err(dimension_error(src, list, what, rows, list.get_ref().len()));
        }
        list.get_ref()
            .iter()
            .map(|e| translate(src, e, graph, names).map(|id| vec![id]))
            .collect()
    };
    let matrix = |m: &Spanned<Rows>,
                  what: &str,
                  rows: usize,
                  cols: usize,
                  graph: &mut Graph,
                  names: &mut Names<'_>|
     -> Result<Matrix, Error> {
        if m.get_ref().len() != rows {
            return Err(src.at(
                m,
                format!("{what} has {} rows, expected {rows}", m.get_ref().len()),
            ));
        }
        let mut out = Vec::new();
        for (i, row) in m.get_ref().iter().enumerate() {
            if row.len() != cols {
                let at = row.first().map_or(m.span().start, |e| e.span().start);
                return Err(src.error(
                    at,
                    format!(
                        "row {} of {what} has {} columns, expected {cols}",
                        i + 1,
                        row.len()
                    ),
                ));
            }
            out.push(
                row.iter()
                    .map(|e| translate(src, e, graph, names))
                    .collect::<Result<Vec<_>, _>>()?,
            );
        }
        Ok(out)
    };
    let affine = d.f.is_some() || d.g.is_some();
    let mechanical = d.q.is_some() || d.m.is_some() || d.h.is_some() || d.b.is_some();
    match (affine, mechanical) {
        (true, false) => {
            let (Some(f), Some(g)) = (&d.f, &d.g) else {
                return Err(src.at(&raw.dynamics, "the input-affine form needs both f and g"));
            };
            let f = column(f, "f", n, graph, names)?;
            let g = matrix(g, "g", n, r, graph, names)?;
            Ok((Form::Affine, vec![f, g]))
        }
        (false, true) => {
            let (Some(q), Some(m), Some(h), Some(b)) = (&d.q, &d.m, &d.h, &d.b) else {
                return Err(src.at(&raw.dynamics, "the mechanical form needs q, M, h and B"));
            };
            if !n.is_multiple_of(2) {
                return Err(src.at(
                    &raw.states,
                    "the mechanical form needs an even number of states: q, then their rates",
                ));
            }
            let dof = n / 2;
            if q.get_ref().len() != dof {
                return Err(dimension_error(src, q, "q", dof, q.get_ref().len()));
            }
            for (k, name) in q.get_ref().iter().enumerate() {
                if *name.get_ref() != names.states[k] {
                    return Err(src.at(name, format!(
                        "q[{k}] is '{}', but state {k} is '{}': q names the first half of the states, in order",
                        name.get_ref(), names.states[k]
                    )));
                }
            }
            let m = matrix(m, "M", dof, dof, graph, names)?;
            let h = column(h, "h", dof, graph, names)?;
            let b = matrix(b, "B", dof, r, graph, names)?;
            Ok((Form::Mechanical, vec![m, h, b]))
        }
        (true, true) => Err(src.at(
            &raw.dynamics,
            "give either f and g (input-affine) or q, M, h and B (mechanical), not both",
        )),
        (false, false) => Err(src.at(
            &raw.dynamics,
            "no dynamics: give f and g (input-affine) or q, M, h and B (mechanical)",
        )),
    }
}

/// `M` symmetric (the lower triangle is the one factorised) and positive
/// definite at the nominal `x0`.
#[allow(clippy::needless_range_loop)] // M[a][b] against M[b][a]
fn check_mass_matrix(
    src: &Source<'_>,
    raw: &RawFile,
    graph: &Graph,
    m: &Matrix,
    compiled: &Compiled,
    nominal: &[f64],
) -> Result<(), Error> {
    let (_, _, x0, _, theta) = compiled
        .task(nominal)
        .map_err(|e| src.at(&raw.task, format!("the nominal task is refused: {e}")))?;
    let inputs: Vec<f64> = x0.iter().chain(nominal).chain(&theta).copied().collect();
    let Some(rows) = raw.dynamics.get_ref().m.as_ref() else {
        return Ok(());
    };
    for a in 0..m.len() {
        for b in 0..a {
            let (upper, lower) = (graph.value(m[b][a], &inputs), graph.value(m[a][b], &inputs));
            if (upper - lower).abs() > 1e-12 * (1.0 + upper.abs()) {
                return Err(src.at(
                    &rows.get_ref()[a][b],
                    format!("M is not symmetric: M[{a}][{b}] = {} but M[{b}][{a}] = {} at the nominal x0", short(lower), short(upper)),
                ));
            }
        }
    }
    // Positive definite: the core's Cholesky factorisation, its criterion.
    let value = |a: usize, b: usize| graph.value(m[a.max(b)][a.min(b)], &inputs);
    let mut l = vec![vec![0.0; m.len()]; m.len()];
    for j in 0..m.len() {
        let mut d = value(j, j);
        for k in 0..j {
            d -= l[j][k] * l[j][k];
        }
        if !(d.is_finite() && d > 1e-12 * value(j, j).abs()) {
            return Err(src.at(
                rows,
                format!(
                    "M is not positive definite at the nominal x0 (its pivot {j} is {})",
                    short(d)
                ),
            ));
        }
        l[j][j] = d.sqrt();
        for i in j + 1..m.len() {
            let mut s = value(i, j);
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            l[i][j] = s / l[j][j];
        }
    }
    Ok(())
}

fn guess_schedule(
    src: &Source<'_>,
    guess: &Spanned<Guess>,
    r: usize,
) -> Result<Schedule<CAPACITY>, Error> {
    let lists: Vec<Vec<f64>> = match guess.get_ref() {
        Guess::One(v) => vec![v.clone()],
        Guess::Several(v) => v.clone(),
    };
    if lists.len() != r {
        return Err(src.at(
            guess,
            format!(
                "the guess has {} lists, expected one per input ({r})",
                lists.len()
            ),
        ));
    }
    let total: usize = lists.iter().map(Vec::len).sum();
    if total > CAPACITY {
        return Err(src.at(
            guess,
            format!("the guess has {total} intervals; a schedule holds at most {CAPACITY}"),
        ));
    }
    if lists
        .iter()
        .flatten()
        .any(|v| !v.is_finite() || *v == 0.0 || v.abs() > 1e6)
    {
        return Err(src.at(
            guess,
            "every interval of the guess is a finite, nonzero signed duration (at most 1e6 s)",
        ));
    }
    let refs: Vec<&[f64]> = lists.iter().map(Vec::as_slice).collect();
    Schedule::from_signed_inputs(&refs)
        .map_err(|e| src.at(guess, format!("the guess is refused: {e}")))
}

fn plant_mismatch(
    src: &Source<'_>,
    learn: &Option<RawLearn>,
    table: &[Parameter],
) -> Result<Vec<(&'static str, f64)>, Error> {
    let Some(plant) = learn.as_ref().and_then(|l| l.plant.as_ref()) else {
        return Ok(Vec::new());
    };
    let mut out = Vec::new();
    for (name, &value) in plant.get_ref() {
        let Some(p) = table.iter().find(|p| p.name == name) else {
            return Err(src.at(
                plant,
                format!(
                    "[learn] plant: unknown parameter '{name}'{}",
                    suggest(name, table.iter().map(|p| p.name))
                ),
            ));
        };
        if p.role != Role::Physical {
            return Err(src.at(
                plant,
                format!("[learn] plant: {name} is a {} parameter; the plant differs from the model in physical ones", match p.role { Role::Bound => "bound", _ => "task" }),
            ));
        }
        if !value.is_finite() || !p.admits(value) {
            return Err(src.at(
                plant,
                format!(
                    "[learn] plant: {name} = {} is outside its bounds",
                    short(value)
                ),
            ));
        }
        out.push((p.name, value));
    }
    Ok(out)
}
