//! The reports the subcommands print: one JSON object (`--json`) or an
//! aligned human summary.
//!
//! JSON numbers that are not finite (an interval with no interior sample
//! has no `worst_sign`) are written as `null`.

use std::io::Write;

use mintime_core::pmp::{IntervalVerdict, PmpReport};
use mintime_core::{Level, Schedule};
use serde::ser::SerializeMap;
use serde::Serialize;

use crate::error::CliError;

/// Parameters as an ordered JSON object (the model's order).
#[derive(Clone, Debug)]
pub struct ParamMap(pub Vec<(&'static str, f64)>);

impl From<Vec<(&'static str, f64)>> for ParamMap {
    fn from(list: Vec<(&'static str, f64)>) -> Self {
        Self(list)
    }
}

impl Serialize for ParamMap {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut map = s.serialize_map(Some(self.0.len()))?;
        for (name, value) in &self.0 {
            map.serialize_entry(name, value)?;
        }
        map.end()
    }
}

/// Signed intervals: a flat list for one input, one list per input
/// otherwise.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Intervals {
    /// One input.
    Single(Vec<f64>),
    /// Several inputs.
    Multi(Vec<Vec<f64>>),
}

impl Intervals {
    /// From a schedule.
    pub fn of<const K: usize>(schedule: &Schedule<K>) -> Self {
        Self::from_lists(
            (0..schedule.inputs())
                .map(|j| schedule.signed(j).collect())
                .collect(),
        )
    }

    /// From one list per input.
    pub fn from_lists(mut lists: Vec<Vec<f64>>) -> Self {
        if lists.len() == 1 {
            Intervals::Single(lists.remove(0))
        } else {
            Intervals::Multi(lists)
        }
    }
}

/// The step strategy, for reports.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct StrategyReport {
    /// `"newton"` or `"paper"`.
    pub name: &'static str,
    /// Gains of the paper strategy.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub k_r: Option<f64>,
    /// Gains of the paper strategy.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub k_n: Option<f64>,
}

/// One interval's Pontryagin verdict.
#[derive(Clone, Debug, Serialize)]
pub struct VerdictReport {
    /// Input index (0-based).
    pub input: usize,
    /// Interval index within the input (0-based).
    pub index: usize,
    /// `"upper"` or `"lower"`.
    pub level: &'static str,
    /// The input value on the interval.
    pub u: f64,
    /// Start time.
    pub start: f64,
    /// End time.
    pub end: f64,
    /// Largest `sgn · λᵀg` inside, relative to the largest `|λᵀg|`
    /// (negative is right; `null` without interior samples).
    pub worst_sign: Option<f64>,
    /// The switching function has the sign (6) requires.
    pub sign_consistent: bool,
    /// Distance from the interval's end to the nearest zero crossing.
    pub crossing_offset: Option<f64>,
    /// The crossing is within tolerance (always true for the last).
    pub crossing_ok: bool,
    /// Both.
    pub ok: bool,
}

/// The Pontryagin part of a report.
#[derive(Clone, Debug, Serialize)]
pub struct PmpSummary {
    /// Every verdict passes and `max |H|` is within tolerance.
    pub verified: bool,
    /// `max |H|` along the trajectory.
    pub hamiltonian_max: f64,
    /// The switching function changed sign more often than the capacity
    /// of intervals (so the check fails).
    pub crossings_overflow: bool,
    /// `λ(0)` from eq. (11).
    pub lambda0: Vec<f64>,
    /// Restarts from (6) taken by `solve`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub restarts: Option<usize>,
    /// Final times of the candidates that failed the check.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rejected_tf: Option<Vec<f64>>,
    /// Per-interval verdicts.
    pub intervals: Vec<VerdictReport>,
}

fn level_name(level: Level) -> &'static str {
    match level {
        Level::Upper => "upper",
        Level::Lower => "lower",
    }
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

impl PmpSummary {
    /// From the core's report; `bounds[j]` is input j's `(u_min, u_max)`.
    pub fn of<const N: usize, const K: usize>(
        report: &PmpReport<N, K>,
        bounds: &[(f64, f64)],
    ) -> Self {
        let verdict = |v: &IntervalVerdict| VerdictReport {
            input: v.input,
            index: v.index,
            level: level_name(v.level),
            u: bounds
                .get(v.input)
                .map_or(f64::NAN, |b| v.level.pick(b.0, b.1)),
            start: v.span.0,
            end: v.span.1,
            worst_sign: finite(v.worst_sign),
            sign_consistent: v.sign_consistent,
            crossing_offset: v.crossing_offset,
            crossing_ok: v.crossing_ok,
            ok: v.sign_consistent && v.crossing_ok,
        };
        Self {
            verified: report.verified,
            hamiltonian_max: report.hamiltonian_max,
            crossings_overflow: report.crossings_overflow,
            lambda0: report.lambda0.iter().copied().collect(),
            restarts: None,
            rejected_tf: None,
            intervals: report.verdicts.iter().map(verdict).collect(),
        }
    }
}

/// `mintime solve`.
#[derive(Clone, Debug, Serialize)]
pub struct SolveReport {
    /// Model name.
    pub model: &'static str,
    /// Every parameter.
    pub params: ParamMap,
    /// Step strategy.
    pub strategy: StrategyReport,
    /// The initial guess.
    pub initial: Intervals,
    /// `"converged"`, `"iteration_limit"` or `"stalled"`.
    pub status: &'static str,
    /// Final time.
    pub tf: f64,
    /// The signed intervals found.
    pub intervals: Intervals,
    /// `x(tf)`.
    pub terminal_state: Vec<f64>,
    /// `‖x(tf) − xf‖∞` (and the equal-duration rows with several inputs).
    pub terminal_error: f64,
    /// `‖(I − A⁺A)∇w‖∞` at the last linearisation.
    pub projected_gradient: f64,
    /// Iterations of the final search.
    pub iterations: usize,
    /// Trajectory passes of the final search.
    pub trajectory_passes: usize,
    /// Integrator steps of those passes (bounded by the solver's
    /// `max_solve_steps`).
    pub integrator_steps: u64,
    /// The Pontryagin check of the answer.
    pub pmp: PmpSummary,
    /// Wall time of the whole search, restarts and checks included.
    pub solve_time_s: f64,
}

/// `mintime simulate`.
#[derive(Clone, Debug, Serialize)]
pub struct SimulateReport {
    /// Model name.
    pub model: &'static str,
    /// Every parameter.
    pub params: ParamMap,
    /// The schedule run.
    pub intervals: Intervals,
    /// Final time.
    pub tf: f64,
    /// `x(0)`.
    pub initial_state: Vec<f64>,
    /// `x(tf)`.
    pub terminal_state: Vec<f64>,
    /// The target `xf`.
    pub target_state: Vec<f64>,
    /// `‖x(tf) − xf‖∞`.
    pub terminal_error: f64,
}

/// `mintime verify`.
#[derive(Clone, Debug, Serialize)]
pub struct VerifyReport {
    /// Model name.
    pub model: &'static str,
    /// Every parameter.
    pub params: ParamMap,
    /// The schedule checked (zero-length intervals removed, equal
    /// neighbours merged, as the check sees it).
    pub intervals: Intervals,
    /// Final time.
    pub tf: f64,
    /// `x(tf)`.
    pub terminal_state: Vec<f64>,
    /// `‖x(tf) − xf‖∞`.
    pub terminal_error: f64,
    /// The Pontryagin report; `verified` is the verdict.
    pub pmp: PmpSummary,
    /// Flattened copy of `pmp.verified`.
    pub verified: bool,
}

/// One parameter of a model's table.
#[derive(Clone, Debug, Serialize)]
pub struct ParameterEntry {
    /// Name (`--param NAME=VALUE`).
    pub name: &'static str,
    /// SI unit.
    pub unit: &'static str,
    /// What it is.
    pub description: &'static str,
    /// Default (the model's nominal value).
    pub default: f64,
    /// Smallest accepted value.
    pub lower: f64,
    /// Whether `lower` itself is refused.
    pub lower_open: bool,
    /// Largest accepted value.
    pub upper: f64,
    /// `physical`, `bound` or `task`.
    pub role: mintime_core::family::Role,
}

/// One model's entry for `mintime models`.
#[derive(Clone, Debug, Serialize)]
pub struct ModelEntry {
    /// Name.
    pub model: &'static str,
    /// One line.
    pub summary: &'static str,
    /// States.
    pub states: usize,
    /// The state components, with units.
    pub state_names: Vec<&'static str>,
    /// Inputs.
    pub inputs: usize,
    /// The parameter table.
    pub params: Vec<ParameterEntry>,
    /// The default learning experiment's plant: the parameters it changes.
    pub plant_mismatch: ParamMap,
}

/// The listing of `mintime models`: one JSON object, `{"models": [...]}`
/// like every other command's.
#[derive(Clone, Debug, Serialize)]
pub struct ModelList {
    /// Every model, in listing order.
    pub models: Vec<ModelEntry>,
}

/// Writes the report as one JSON line or through `human`.
pub fn emit<T: Serialize>(
    out: &mut dyn Write,
    json: bool,
    report: &T,
    human: fn(&T) -> String,
) -> Result<(), CliError> {
    if json {
        let text = serde_json::to_string(report)?;
        writeln!(out, "{text}")?;
    } else {
        write!(out, "{}", human(report))?;
    }
    out.flush()?;
    Ok(())
}

/// A number in at most ten significant characters, trailing zeros dropped.
pub fn compact(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    if v != 0.0 && (v.abs() < 1e-4 || v.abs() >= 1e6) {
        return format!("{v:.3e}");
    }
    let s = format!("{v:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.into()
    }
}

fn vector(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|x| format!("{x:.6}")).collect();
    format!("[{}]", parts.join(", "))
}

fn params_line(p: &ParamMap) -> String {
    let parts: Vec<String> =
        p.0.iter()
            .map(|(n, v)| format!("{n}={}", compact(*v)))
            .collect();
    parts.join(" ")
}

fn intervals_line(i: &Intervals) -> String {
    let list = |l: &[f64]| {
        let parts: Vec<String> = l.iter().map(|x| format!("{x:.6}")).collect();
        parts.join(",")
    };
    match i {
        Intervals::Single(l) => list(l),
        Intervals::Multi(ls) => ls.iter().map(|l| list(l)).collect::<Vec<_>>().join(";"),
    }
}

/// Right-aligned columns (left-aligned where `left[c]`).
fn table(headers: &[&str], rows: &[Vec<String>], left: &[bool]) -> String {
    let mut widths: Vec<usize> = headers.iter().map(|h| h.chars().count()).collect();
    for row in rows {
        for (c, cell) in row.iter().enumerate() {
            widths[c] = widths[c].max(cell.chars().count());
        }
    }
    let line = |cells: Vec<&str>| {
        let mut s = String::new();
        for (c, cell) in cells.iter().enumerate() {
            let pad = widths[c] - cell.chars().count();
            s.push_str("  ");
            if left.get(c).copied().unwrap_or(false) {
                s.push_str(cell);
                s.push_str(&" ".repeat(pad));
            } else {
                s.push_str(&" ".repeat(pad));
                s.push_str(cell);
            }
        }
        s.trim_end().to_string() + "\n"
    };
    let mut out = line(headers.to_vec());
    for row in rows {
        out.push_str(&line(row.iter().map(String::as_str).collect()));
    }
    out
}

/// Key/value lines with the keys padded to one width.
fn fields(pairs: &[(&str, String)]) -> String {
    let w = pairs
        .iter()
        .map(|(k, _)| k.chars().count())
        .max()
        .unwrap_or(0);
    pairs
        .iter()
        .map(|(k, v)| format!("{k}{}  {v}\n", " ".repeat(w - k.chars().count())))
        .collect()
}

fn verdict_table(pmp: &PmpSummary, multi: bool) -> String {
    let mut headers = vec!["#"];
    if multi {
        headers.push("input");
    }
    headers.extend([
        "level", "u", "start", "end", "duration", "sign", "crossing", "verdict",
    ]);
    let rows: Vec<Vec<String>> = pmp
        .intervals
        .iter()
        .map(|v| {
            let mut row = vec![(v.index + 1).to_string()];
            if multi {
                row.push(v.input.to_string());
            }
            row.extend([
                v.level.to_string(),
                compact(v.u),
                format!("{:.6}", v.start),
                format!("{:.6}", v.end),
                format!("{:.6}", v.end - v.start),
                if v.sign_consistent { "ok" } else { "WRONG" }.to_string(),
                match v.crossing_offset {
                    Some(d) => format!("{d:.1e}"),
                    None if v.crossing_ok => "(end)".to_string(),
                    None => "none".to_string(),
                },
                if v.ok { "ok" } else { "FAIL" }.to_string(),
            ]);
            row
        })
        .collect();
    let mut left = vec![false; headers.len()];
    let level_col = if multi { 2 } else { 1 };
    left[level_col] = true;
    table(&headers, &rows, &left)
}

fn pmp_line(pmp: &PmpSummary) -> String {
    format!(
        "{}, max |H| = {:.1e}{}",
        if pmp.verified {
            "verified"
        } else {
            "NOT verified"
        },
        pmp.hamiltonian_max,
        if pmp.crossings_overflow {
            " (the switching function changes sign more often than the interval capacity)"
        } else {
            ""
        }
    )
}

/// The human summary of `mintime solve`.
pub fn human_solve(r: &SolveReport) -> String {
    let strategy = match (r.strategy.k_r, r.strategy.k_n) {
        (Some(kr), Some(kn)) => format!(
            "paper, eq. (8): k_r = {}, k_n = {}",
            compact(kr),
            compact(kn)
        ),
        _ => "newton (default)".to_string(),
    };
    let restarts = r.pmp.restarts.unwrap_or(0);
    let mut rejected = String::new();
    if let Some(list) = r.pmp.rejected_tf.as_ref().filter(|l| !l.is_empty()) {
        let tfs: Vec<String> = list.iter().map(|t| format!("{t:.6}")).collect();
        rejected = format!(" (rejected tf: {})", tfs.join(", "));
    }
    let mut pairs = vec![
        ("model", format!("{} ({})", r.model, params_line(&r.params))),
        ("strategy", strategy),
        ("status", r.status.to_string()),
        ("tf", format!("{:.9} s", r.tf)),
        (
            "intervals",
            format!("{}: {}", count(&r.intervals), intervals_line(&r.intervals)),
        ),
        (
            "terminal error",
            format!("{:.2e} (max-norm)", r.terminal_error),
        ),
        ("proj. gradient", format!("{:.2e}", r.projected_gradient)),
        (
            "iterations",
            format!(
                "{} ({} trajectory passes)",
                r.iterations, r.trajectory_passes
            ),
        ),
        ("solve time", format!("{:.3} s", r.solve_time_s)),
        (
            "Pontryagin",
            format!("{}, {restarts} restart(s){rejected}", pmp_line(&r.pmp)),
        ),
        ("lambda(0)", vector(&r.pmp.lambda0)),
    ];
    if r.status != "converged" {
        pairs.push((
            "note",
            format!(
                "the search ended {}: not a stationary point, so the Pontryagin verdict \
                 says nothing about optimality",
                r.status
            ),
        ));
    }
    let mut out = fields(&pairs);
    out.push('\n');
    out.push_str(&verdict_table(
        &r.pmp,
        matches!(r.intervals, Intervals::Multi(_)),
    ));
    out
}

fn count(i: &Intervals) -> String {
    match i {
        Intervals::Single(l) => l.len().to_string(),
        Intervals::Multi(ls) => ls
            .iter()
            .map(|l| l.len().to_string())
            .collect::<Vec<_>>()
            .join("+"),
    }
}

/// The human summary of `mintime simulate`.
pub fn human_simulate(r: &SimulateReport) -> String {
    fields(&[
        ("model", format!("{} ({})", r.model, params_line(&r.params))),
        (
            "intervals",
            format!("{}: {}", count(&r.intervals), intervals_line(&r.intervals)),
        ),
        ("tf", format!("{:.9} s", r.tf)),
        ("x(0)", vector(&r.initial_state)),
        ("x(tf)", vector(&r.terminal_state)),
        ("target", vector(&r.target_state)),
        (
            "terminal error",
            format!("{:.2e} (max-norm)", r.terminal_error),
        ),
    ])
}

/// Above this terminal error `verify` notes that the schedule is not
/// feasible.
const FEASIBLE: f64 = 1e-6;

/// The human summary of `mintime verify`.
pub fn human_verify(r: &VerifyReport) -> String {
    let mut pairs = vec![
        ("model", format!("{} ({})", r.model, params_line(&r.params))),
        (
            "intervals",
            format!("{}: {}", count(&r.intervals), intervals_line(&r.intervals)),
        ),
        ("tf", format!("{:.9} s", r.tf)),
        (
            "terminal error",
            format!("{:.2e} (max-norm)", r.terminal_error),
        ),
        ("Pontryagin", pmp_line(&r.pmp)),
        ("lambda(0)", vector(&r.pmp.lambda0)),
    ];
    if r.terminal_error > FEASIBLE {
        pairs.push((
            "note",
            "x(tf) misses xf: the check presumes a feasible, stationary schedule".to_string(),
        ));
    }
    let mut out = fields(&pairs);
    out.push('\n');
    out.push_str(&verdict_table(
        &r.pmp,
        matches!(r.intervals, Intervals::Multi(_)),
    ));
    out
}

/// The human listing of `mintime models`.
pub fn human_models(entries: &ModelList) -> String {
    let rows: Vec<Vec<String>> = entries
        .models
        .iter()
        .map(|e| {
            vec![
                e.model.to_string(),
                e.states.to_string(),
                e.inputs.to_string(),
                params_line(&ParamMap(
                    e.params.iter().map(|p| (p.name, p.default)).collect(),
                )),
                params_line(&e.plant_mismatch),
            ]
        })
        .collect();
    table(
        &[
            "model",
            "states",
            "inputs",
            "parameters (defaults)",
            "learn's plant",
        ],
        &rows,
        &[true, false, false, true, true],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compact_numbers() {
        assert_eq!(compact(1.4), "1.4");
        assert_eq!(compact(1.0 / 6.0), "0.166667");
        assert_eq!(compact(0.0), "0");
        assert_eq!(compact(-3.0), "-3");
        assert_eq!(compact(1e-9), "1.000e-9");
    }

    #[test]
    fn params_keep_their_order_in_json() {
        let p = ParamMap(vec![("m2", 1.0), ("m1", 2.0)]);
        assert_eq!(serde_json::to_string(&p).unwrap(), r#"{"m2":1.0,"m1":2.0}"#);
        let flat = Intervals::from_lists(vec![vec![1.0, -1.0]]);
        assert_eq!(serde_json::to_string(&flat).unwrap(), "[1.0,-1.0]");
        let nested = Intervals::from_lists(vec![vec![1.0], vec![-1.0]]);
        assert_eq!(serde_json::to_string(&nested).unwrap(), "[[1.0],[-1.0]]");
    }
}
