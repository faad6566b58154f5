//! The corpus of broken model files (`tests/bad/`): each a small variation
//! of one of the valid files in `tests/bad/valid/` with one defect, named
//! for it. Every file, and a few generated ones too large to commit (a
//! 1 MiB line, 10 000 nested parentheses, …), must be refused by
//! `mintime_modelfile::load`:
//!
//! - an `Err`, never `Ok` and never a panic (each load runs under
//!   `catch_unwind`, on a thread named after the file, so that even a
//!   stack overflow names it);
//! - its `Display` one line, `PATH:LINE:COLUMN: message`, LINE and COLUMN
//!   from 1 and within the file, the message not empty;
//! - in under 0.1 s of the loading thread's CPU time (Linux:
//!   `/proc/thread-self/schedstat`; elsewhere wall time), and under 1 s of
//!   wall time whatever else the machine runs; a load over the budget is
//!   measured again, twice at most, and the fastest counts (a busy machine
//!   slows even CPU time). Meant for the release build:
//!   `cargo test -p mintime-modelfile --release --test bad_files`.
//!
//! A file's header says what the message must contain (`# expect: …`,
//! case-sensitive, any number of them) and, where the defect has a line
//! of its own, on which line the error must be (`# line: N`). The valid
//! files must load.
//!
//! `MINTIME_BAD_FILES_PRINT=1` prints every message.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use mintime_modelfile::{expr::MAX_EXPRESSION, load, Error, MAX_FILE};

/// The longest a load may take (CPU time of its thread).
const BUDGET: Duration = Duration::from_millis(100);
/// The longest a load may take in wall time (a loaded machine included).
const WALL_BUDGET: Duration = Duration::from_secs(1);
/// Stack of the thread each load runs on: the default of a spawned Rust
/// thread (and of a test thread), a quarter of a main thread's.
const STACK: usize = 2 * 1024 * 1024;

fn corpus_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/bad")
}

/// The corpus' files, sorted (the valid ones, in `valid/`, excluded).
fn corpus() -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(corpus_dir())
        .expect("tests/bad exists")
        .map(|e| e.expect("a directory entry").path())
        .filter(|p| p.is_file() && p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    files
}

/// Representative files and what their messages must say, besides their
/// own headers: the corpus cannot be satisfied by any error at 1:1.
const EXPECTED: &[(&str, &[&str])] = &[
    (
        "unknown-name-in-f.toml",
        &["unknown name 'sprng'", "did you mean 'spring'"],
    ),
    (
        "unknown-name-in-M.toml",
        &["unknown name 'css'", "did you mean 'cs'"],
    ),
    (
        "unknown-function.toml",
        &["unknown function 'sinn'", "did you mean 'sin'"],
    ),
    (
        "state-in-task-x0.toml",
        &["the state 'x2' cannot appear here"],
    ),
    (
        "g-two-columns-for-one-input.toml",
        &["row 1 of g has 2 columns, expected 1"],
    ),
    ("f-too-short.toml", &["f has 1 entries, expected 2"]),
    (
        "q-not-first-half-of-states.toml",
        &["q names the first half of the states"],
    ),
    ("nonsmooth-abs.toml", &["abs is not smooth"]),
    (
        "arity-atan2-one-argument.toml",
        &["atan2 takes 2 arguments, found 1"],
    ),
    ("let-cycle-direct.toml", &["cycle through 'spring'"]),
    ("let-cycle-indirect.toml", &["cycle through"]),
    ("nominal-above-upper.toml", &["outside its bounds"]),
    ("format-2.toml", &["format 2 is not known"]),
    ("too-many-states.toml", &["9 states; a model has 1 to 8"]),
    ("guess-33-intervals.toml", &["33 intervals", "at most 32"]),
    ("mass-matrix-asymmetric.toml", &["M is not symmetric"]),
    ("mass-matrix-indefinite.toml", &["not positive definite"]),
    ("tape-too-many-registers.toml", &["tape registers"]),
    ("tape-too-many-constants.toml", &["tape constants"]),
    ("tape-too-many-instructions.toml", &["tape instructions"]),
];

/// What one load gave.
struct Outcome {
    /// `Ok(Err(e))`: the error; `Ok(Ok(name))`: the file loaded (its name);
    /// `Err(message)`: a panic.
    result: Result<Result<&'static str, Error>, String>,
    /// CPU time of the loading thread (wall time where it is not known).
    took: Duration,
    wall: Duration,
}

/// The calling thread's CPU time, where the system tells it.
fn thread_cpu_time() -> Option<Duration> {
    let stat = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: u64 = stat.split_whitespace().next()?.parse().ok()?;
    Some(Duration::from_nanos(ns))
}

/// Loads `path` on a thread of its own (named after it) under
/// `catch_unwind`, timed.
fn load_isolated(path: &Path) -> Outcome {
    let name = path.file_name().unwrap().to_string_lossy().into_owned();
    let owned = path.to_path_buf();
    std::thread::Builder::new()
        .name(format!("load {name}"))
        .stack_size(STACK)
        .spawn(move || {
            let start = Instant::now();
            let cpu = thread_cpu_time();
            let result = catch_unwind(AssertUnwindSafe(|| load(&owned).map(|entry| entry.name)));
            let wall = start.elapsed();
            let took = match (cpu, thread_cpu_time()) {
                (Some(a), Some(b)) => b.saturating_sub(a),
                _ => wall,
            };
            Outcome {
                result: result.map_err(|p| {
                    p.downcast_ref::<&str>()
                        .map(|s| s.to_string())
                        .or_else(|| p.downcast_ref::<String>().cloned())
                        .unwrap_or_else(|| "a panic".into())
                }),
                took,
                wall,
            }
        })
        .expect("a thread")
        .join()
        .expect("catch_unwind caught the panic")
}

/// `load_isolated`, again while over the budget (twice at most): the
/// fastest.
fn load_measured(path: &Path) -> Outcome {
    let mut best = load_isolated(path);
    for _ in 0..2 {
        if best.took <= BUDGET && best.wall <= WALL_BUDGET {
            break;
        }
        let again = load_isolated(path);
        if again.took < best.took {
            best = again;
        }
    }
    best
}

/// The header's `# KEY: value` lines.
fn header<'a>(text: &'a str, key: &str) -> Vec<&'a str> {
    let prefix = format!("# {key}:");
    text.lines()
        .take_while(|l| l.starts_with('#'))
        .filter_map(|l| l.strip_prefix(&prefix))
        .map(str::trim)
        .collect()
}

/// Checks one refused file: what is wrong with the outcome, if anything.
fn check(path: &Path, outcome: &Outcome, extra: &[&str]) -> Vec<String> {
    let mut problems = Vec::new();
    if outcome.took > BUDGET {
        problems.push(format!("took {:?} (at most {BUDGET:?})", outcome.took));
    }
    if outcome.wall > WALL_BUDGET {
        problems.push(format!(
            "took {:?} of wall time (at most {WALL_BUDGET:?})",
            outcome.wall
        ));
    }
    let e = match &outcome.result {
        Err(panic) => {
            problems.push(format!("panicked: {panic}"));
            return problems;
        }
        Ok(Ok(name)) => {
            problems.push(format!("loaded (as '{name}'), expected an error"));
            return problems;
        }
        Ok(Err(e)) => e,
    };
    let bytes = std::fs::read(path).unwrap_or_default();
    let text = String::from_utf8_lossy(&bytes);
    if std::env::var_os("MINTIME_BAD_FILES_PRINT").is_some() {
        println!("{e}");
    }
    // The Display: one line, PATH:LINE:COLUMN: message.
    let shown = e.to_string();
    let file = path.display().to_string();
    if shown.contains(['\n', '\r']) {
        problems.push(format!("the message is not one line: {shown:?}"));
    }
    if e.file != file {
        problems.push(format!("names the file '{}', not '{file}'", e.file));
    }
    match shown
        .strip_prefix(&format!("{file}:"))
        .and_then(|rest| rest.split_once(':'))
        .and_then(|(line, rest)| Some((line, rest.split_once(": ")?)))
    {
        Some((line, (column, message)))
            if line == e.line.to_string()
                && column == e.column.to_string()
                && message == e.message => {}
        _ => problems.push(format!("not PATH:LINE:COLUMN: message: {shown:?}")),
    }
    if e.message.trim().is_empty() {
        problems.push("an empty message".into());
    }
    // The location: within the file (the position after the last
    // character included).
    let lines: Vec<&str> = text.split('\n').collect();
    if e.line == 0 || e.line > lines.len() {
        problems.push(format!(
            "line {} is not in the file ({} lines)",
            e.line,
            lines.len()
        ));
    } else {
        let width = lines[e.line - 1].trim_end_matches('\r').chars().count();
        if e.column == 0 || e.column > width + 1 {
            problems.push(format!(
                "column {} is not in line {} ({width} characters)",
                e.column, e.line
            ));
        }
    }
    for fragment in header(&text, "expect").iter().chain(extra) {
        if !e.message.contains(fragment) {
            problems.push(format!(
                "the message does not contain {fragment:?}: {shown}"
            ));
        }
    }
    for line in header(&text, "line") {
        if line != e.line.to_string() {
            problems.push(format!(
                "the error is on line {}, expected {line}: {shown}",
                e.line
            ));
        }
    }
    problems
}

fn report(failures: Vec<(String, Vec<String>)>, count: usize, slowest: (Duration, String)) {
    eprintln!(
        "{count} files refused, {} with problems; slowest load {:?} ({})",
        failures.len(),
        slowest.0,
        slowest.1
    );
    if !failures.is_empty() {
        let text: Vec<String> = failures
            .iter()
            .map(|(f, p)| format!("{f}:\n    {}", p.join("\n    ")))
            .collect();
        panic!("{}", text.join("\n"));
    }
}

#[test]
fn every_file_of_the_corpus_is_refused_with_a_located_message() {
    let files = corpus();
    assert!(
        files.len() >= 100,
        "only {} files in tests/bad",
        files.len()
    );
    let mut failures = Vec::new();
    let mut slowest = (Duration::ZERO, String::new());
    for path in &files {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let text = String::from_utf8_lossy(&std::fs::read(path).unwrap()).into_owned();
        if !name.starts_with("empty") && !name.starts_with("binary") {
            assert!(
                !header(&text, "expect").is_empty(),
                "{name} has no '# expect:' line"
            );
        }
        let extra = EXPECTED
            .iter()
            .find(|(f, _)| *f == name)
            .map_or(&[][..], |(_, e)| e);
        let outcome = load_measured(path);
        if outcome.took > slowest.0 {
            slowest = (outcome.took, name.clone());
        }
        let problems = check(path, &outcome, extra);
        if !problems.is_empty() {
            failures.push((name, problems));
        }
    }
    for (name, _) in EXPECTED {
        assert!(
            files.iter().any(|f| f.file_name().unwrap() == *name),
            "{name} (in EXPECTED) is not in the corpus"
        );
    }
    report(failures, files.len(), slowest);
}

#[test]
fn the_valid_files_the_corpus_varies_load() {
    let dir = corpus_dir().join("valid");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let outcome = load_isolated(&path);
        match outcome.result {
            Ok(Ok(_)) => n += 1,
            Ok(Err(e)) => panic!("{e}"),
            Err(p) => panic!("{}: panicked: {p}", path.display()),
        }
    }
    assert_eq!(n, 3);
}

/// A file too large to commit, written to a temporary directory.
struct Generated {
    name: &'static str,
    text: Vec<u8>,
    /// What the message must contain.
    expect: &'static [&'static str],
}

fn valid(name: &str) -> String {
    std::fs::read_to_string(corpus_dir().join("valid").join(name)).unwrap()
}

/// The affine file with `old` (once in it) replaced by `new`, its header
/// comments dropped.
fn affine_with(old: &str, new: &str) -> Vec<u8> {
    let base: String = valid("affine.toml")
        .lines()
        .skip_while(|l| l.starts_with('#'))
        .map(|l| format!("{l}\n"))
        .collect();
    assert_eq!(base.matches(old).count(), 1, "{old}");
    base.replacen(old, new, 1).into_bytes()
}

fn generated() -> Vec<Generated> {
    let mib = 1 << 20;
    let deep_parens = format!("{}x1{}", "(".repeat(10_000), ")".repeat(10_000));
    let nested_65 = format!("{}x1{}", "(".repeat(65), ")".repeat(65));
    // The right-associative power nests without parentheses.
    let power_tower = format!("x1{}", "^x1".repeat((MAX_EXPRESSION - 2) / 3));
    // Definitions of MAX_EXPRESSION bytes, `defs(k, term)`: d1 … dk, each
    // a sum of `term`s, d_i starting from d_{i-1} when `chained`.
    let defs = |k: usize, term: &str, chained: bool| {
        let mut t = String::from("[dynamics.let]\nd0 = \"x1\"\n");
        let terms = (MAX_EXPRESSION - 40) / term.len();
        for i in 1..=k {
            let first = if chained {
                format!("d{}", i - 1)
            } else {
                format!("{i}*x1")
            };
            t.push_str(&format!("d{i} = \"{first}{}\"\n", term.repeat(terms)));
        }
        t
    };
    let with_defs = |defs: String, f: &str| {
        let text = String::from_utf8(affine_with(
            "let = { spring = \"k*x1\" }\nf = [\"x2\", \"-spring\"]",
            &format!("f = [\"x2\", \"{f}\"]"),
        ))
        .unwrap();
        text.replace("[dynamics]\n", &format!("{defs}\n[dynamics]\n"))
            .into_bytes()
    };
    let sum_of_all = (1..=60)
        .map(|i| format!("d{i}"))
        .collect::<Vec<_>>()
        .join("+");
    vec![
        Generated {
            name: "line-of-1-MiB.toml",
            text: affine_with("summary = \"", &format!("summary = \"{}", "a".repeat(mib))),
            expect: &["bytes; a model file is at most"],
        },
        Generated {
            name: "expression-line-just-under-MAX_FILE.toml",
            text: affine_with(
                "\"-spring\"",
                &format!(
                    "\"-spring{}\"",
                    "+x1".repeat((MAX_FILE as usize - 2048) / 3)
                ),
            ),
            expect: &["bytes long; at most 4096 are accepted"],
        },
        Generated {
            name: "nested-parentheses-10000.toml",
            text: affine_with("\"-spring\"", &format!("\"{deep_parens}\"")),
            expect: &["at most 4096 are accepted"],
        },
        Generated {
            name: "nested-parentheses-10000-in-TOML-arrays.toml",
            text: affine_with(
                "\"-spring\"",
                &format!("{}0{}", "[".repeat(10_000), "]".repeat(10_000)),
            ),
            expect: &[],
        },
        Generated {
            name: "nested-inline-tables-10000.toml",
            text: affine_with(
                "plant = { k = 1.2 }",
                &format!(
                    "plant = {}1{}",
                    "{ a = ".repeat(10_000),
                    " }".repeat(10_000)
                ),
            ),
            expect: &[],
        },
        Generated {
            name: "nested-parentheses-65.toml",
            text: affine_with("\"-spring\"", &format!("\"-spring*{nested_65}\"")),
            expect: &["nested deeper than 64"],
        },
        Generated {
            name: "power-tower-of-4096-bytes.toml",
            text: affine_with("\"-spring\"", &format!("\"{power_tower}\"")),
            expect: &["nested deeper than 64"],
        },
        Generated {
            // A graph 80 000 nodes deep, were it translated whole.
            name: "definitions-chain-of-deep-sums.toml",
            text: with_defs(defs(60, "+x2", true), "-d60"),
            expect: &["tape instructions", "16384 nodes"],
        },
        Generated {
            name: "definitions-sixty-large-ones-used-at-once.toml",
            text: with_defs(defs(60, "+x2", false), &format!("-({sum_of_all})")),
            expect: &["tape instructions", "16384 nodes"],
        },
        Generated {
            // 240 KB of text that folds to almost nothing, then a defect.
            name: "definitions-sixty-that-fold-then-wrong-g.toml",
            text: String::from_utf8(with_defs(
                defs(60, "+x1*0", false),
                &format!("-({sum_of_all})"),
            ))
            .unwrap()
            .replace("g = [[\"0\"], [\"1\"]]", "g = [[\"0\"], [\"1\"], [\"2\"]]")
            .into_bytes(),
            expect: &["g has 3 rows, expected 2"],
        },
    ]
}

#[test]
fn generated_files_are_refused_with_a_located_message() {
    let dir = std::env::temp_dir().join(format!("mintime-bad-files-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut failures = Vec::new();
    let mut slowest = (Duration::ZERO, String::new());
    let cases = generated();
    for case in &cases {
        let path = dir.join(case.name);
        std::fs::write(&path, &case.text).unwrap();
        let outcome = load_measured(&path);
        if outcome.took > slowest.0 {
            slowest = (outcome.took, case.name.to_string());
        }
        let problems = check(&path, &outcome, case.expect);
        if !problems.is_empty() {
            failures.push((case.name.to_string(), problems));
        }
    }
    std::fs::remove_dir_all(&dir).ok();
    report(failures, cases.len(), slowest);
}
