//! The `mintime` command line's value parsers (`host::cli::parse_finite`,
//! `parse_param`, `parse_lists`, `parse_initial`), the clap definition
//! that uses them, and the learning state file's format.
//!
//! The first byte (modulo 4) picks what the rest is:
//!
//! - 0, 1: **text** (any bytes, lossily UTF-8): every parser never panics, and
//!   what it accepts is what it promises: `parse_finite` a finite number
//!   equal to Rust's parse of the trimmed text; `parse_param` a trimmed,
//!   non-empty name without `=` and a finite value equal to
//!   `parse_finite` of the text after the first `=`; `parse_lists` one
//!   non-empty list per `;`-group, of finite numbers; `parse_initial`
//!   `Paper` exactly for a trimmed, case-insensitive `paper`, else what
//!   `parse_lists` says. With the next mode, the same text given to the
//!   clap parser as `simulate --schedule TEXT`, `solve --initial=TEXT`
//!   and `verify --param=TEXT` gives the same values or a usage error.
//! - 2: **values** (`arbitrary`): round trips: any finite `f64` printed in
//!   `Display`, `Debug` and `{:e}` form, with blanks around it, parses back
//!   bit for bit; `NAME=VALUE` with any trimmed name without `=` gives back
//!   name and value; signed lists printed with `,` and `;` (and blanks)
//!   give back the lists.
//! - 3: **state file** (text): `serde_json` into the host's `SavedState`
//!   never panics, and an accepted state serializes and reads back equal.
#![no_main]

use arbitrary::{Arbitrary, Unstructured};
use libfuzzer_sys::fuzz_target;
use mintime_host::cli::{parse_finite, parse_initial, parse_lists, parse_param, Initial};

fn bits(v: &[Vec<f64>]) -> Vec<Vec<u64>> {
    v.iter()
        .map(|l| l.iter().map(|x| x.to_bits()).collect())
        .collect()
}

fn check_text(text: &str, clap: bool) {
    if let Ok(v) = parse_finite(text) {
        assert!(v.is_finite());
        let direct: f64 = text.trim().parse().expect("accepted text parses");
        assert_eq!(v.to_bits(), direct.to_bits());
    } else if let Ok(v) = text.trim().parse::<f64>() {
        assert!(!v.is_finite(), "{text:?} refused though it is {v}");
    }

    match parse_param(text) {
        Ok(p) => {
            assert!(!p.name.is_empty());
            assert_eq!(p.name, p.name.trim());
            assert!(!p.name.contains('='));
            assert!(p.value.is_finite());
            let (name, value) = text.split_once('=').expect("accepted NAME=VALUE");
            assert_eq!(name.trim(), p.name);
            assert_eq!(parse_finite(value).map(f64::to_bits), Ok(p.value.to_bits()));
        }
        Err(e) => assert!(!e.is_empty()),
    }

    let lists = parse_lists(text);
    match &lists {
        Ok(lists) => {
            assert_eq!(lists.len(), text.split(';').count());
            for (list, group) in lists.iter().zip(text.split(';')) {
                assert!(!list.is_empty());
                assert_eq!(list.len(), group.split(',').count());
                for (v, entry) in list.iter().zip(group.split(',')) {
                    assert!(v.is_finite());
                    assert_eq!(parse_finite(entry).map(f64::to_bits), Ok(v.to_bits()));
                }
            }
        }
        Err(e) => assert!(!e.is_empty()),
    }

    match parse_initial(text) {
        Ok(Initial::Paper) => assert!(text.trim().eq_ignore_ascii_case("paper")),
        Ok(Initial::List(l)) => {
            assert!(!text.trim().eq_ignore_ascii_case("paper"));
            assert_eq!(Some(bits(&l)), lists.as_ref().ok().map(|l| bits(l)));
        }
        Err(_) => assert!(lists.is_err()),
    }

    if clap {
        check_clap(text, lists.as_ref().ok());
    }
}

/// The clap definition with the text as `--schedule`, `--initial` and
/// `--param`: the values the parsers give, or an error.
fn check_clap(text: &str, lists: Option<&Vec<Vec<f64>>>) {
    use clap_parse::*;
    if text.contains('\0') {
        return;
    }
    if let Some(cli) = parse(&["mintime", "simulate", "--schedule", text]) {
        let mintime_host::Command::Simulate(args) = cli.command else {
            panic!("simulate parsed as another command");
        };
        assert_eq!(Some(bits(&args.schedule)), lists.map(|l| bits(l)));
    }
    let arg = format!("--initial={text}");
    if let Some(cli) = parse(&["mintime", "solve", &arg]) {
        let mintime_host::Command::Solve(args) = cli.command else {
            panic!("solve parsed as another command");
        };
        match args.initial {
            Initial::Paper => assert!(text.trim().eq_ignore_ascii_case("paper")),
            Initial::List(l) => assert_eq!(Some(bits(&l)), lists.map(|l| bits(l))),
        }
    }
    let arg = format!("--param={text}");
    if let Some(cli) = parse(&["mintime", "verify", "--schedule", "1", &arg]) {
        let mintime_host::Command::Verify(args) = cli.command else {
            panic!("verify parsed as another command");
        };
        let p = parse_param(text).expect("clap accepted the parameter");
        assert_eq!(args.model.params.len(), 1);
        assert_eq!(args.model.params[0].name, p.name);
        assert_eq!(args.model.params[0].value.to_bits(), p.value.to_bits());
    }
}

mod clap_parse {
    use clap::{CommandFactory, FromArgMatches};
    use std::cell::RefCell;

    thread_local! {
        // Building the command is most of the cost of a parse: once.
        static COMMAND: RefCell<clap::Command> = RefCell::new(mintime_host::Cli::command());
    }

    /// `Cli::try_parse_from`, on the command built once.
    pub fn parse(args: &[&str]) -> Option<mintime_host::Cli> {
        COMMAND.with(|c| {
            let matches = c.borrow_mut().try_get_matches_from_mut(args).ok()?;
            mintime_host::Cli::from_arg_matches(&matches).ok()
        })
    }
}

#[derive(Debug, Arbitrary)]
enum Form {
    Display,
    Debug,
    Exp,
    UpperExp,
}

#[derive(Debug, Arbitrary)]
struct Blank {
    before: u8,
    after: u8,
}

impl Blank {
    fn wrap(&self, s: &str) -> String {
        const BLANKS: [&str; 4] = ["", " ", "\t", "  \n"];
        format!(
            "{}{s}{}",
            BLANKS[self.before as usize % 4],
            BLANKS[self.after as usize % 4]
        )
    }
}

fn print(v: f64, form: &Form) -> String {
    match form {
        Form::Display => format!("{v}"),
        Form::Debug => format!("{v:?}"),
        Form::Exp => format!("{v:e}"),
        Form::UpperExp => format!("{v:E}"),
    }
}

fn finite(u: &mut Unstructured) -> arbitrary::Result<f64> {
    let v = f64::from_bits(u.arbitrary()?);
    Ok(if v.is_finite() { v } else { 0.5 })
}

fn check_values(u: &mut Unstructured) -> arbitrary::Result<()> {
    // One number.
    let v = finite(u)?;
    let text = Blank::arbitrary(u)?.wrap(&print(v, &Form::arbitrary(u)?));
    assert_eq!(
        parse_finite(&text).map(f64::to_bits),
        Ok(v.to_bits()),
        "{text:?}"
    );

    // NAME=VALUE.
    let name: String = u.arbitrary::<String>()?.replace('=', "");
    let name = name.trim();
    let text = format!(
        "{}={}",
        Blank::arbitrary(u)?.wrap(name),
        Blank::arbitrary(u)?.wrap(&print(v, &Form::arbitrary(u)?))
    );
    match parse_param(&text) {
        Ok(p) => {
            assert_eq!(p.name, name);
            assert_eq!(p.value.to_bits(), v.to_bits());
        }
        Err(_) => assert!(name.is_empty(), "{text:?} refused"),
    }

    // Signed lists.
    let inputs = u.int_in_range(1..=3)?;
    let mut lists = Vec::new();
    for _ in 0..inputs {
        let n = u.int_in_range(1..=8)?;
        let mut l = Vec::new();
        for _ in 0..n {
            l.push(finite(u)?);
        }
        lists.push(l);
    }
    let mut text = String::new();
    for (j, l) in lists.iter().enumerate() {
        if j > 0 {
            text.push(';');
        }
        for (i, &x) in l.iter().enumerate() {
            if i > 0 {
                text.push(',');
            }
            text.push_str(&Blank::arbitrary(u)?.wrap(&print(x, &Form::arbitrary(u)?)));
        }
    }
    let back = parse_lists(&text).unwrap_or_else(|e| panic!("{text:?}: {e}"));
    assert_eq!(bits(&back), bits(&lists), "{text:?}");
    match parse_initial(&text) {
        Ok(Initial::List(l)) => assert_eq!(bits(&l), bits(&lists)),
        other => panic!("{text:?}: {other:?}"),
    }
    Ok(())
}

fn check_state(text: &str) {
    use mintime_host::learning::SavedState;
    if let Ok(state) = serde_json::from_str::<SavedState>(text) {
        let again = serde_json::to_string(&state).expect("a state serializes");
        let back: SavedState = serde_json::from_str(&again).expect("and reads back");
        assert_eq!(back, state);
    }
}

fuzz_target!(|data: &[u8]| {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    match mode % 4 {
        0 => check_text(&String::from_utf8_lossy(rest), false),
        1 => check_text(&String::from_utf8_lossy(rest), true),
        2 => {
            let _ = check_values(&mut Unstructured::new(rest));
        }
        _ => check_state(&String::from_utf8_lossy(rest)),
    }
});
