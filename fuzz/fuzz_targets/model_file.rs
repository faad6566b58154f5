//! Model files: `mintime_modelfile::from_text` of any bytes (as they are
//! when UTF-8, else lossily converted).
//!
//! - never panics (nor overflows the stack, nor hangs);
//! - a refusal is one line, `fuzz.toml:LINE:COLUMN: message`, its line and
//!   column from 1 and within the text (the column at most one past the
//!   line's last character), its message not empty;
//! - an accepted file gives an entry that stands at its nominal values,
//!   through `AnyModel`: `check`, `input_bounds` (finite, `min < max`),
//!   `task` (`x0` and `xf` of the file's state count), `guess` succeed;
//!   then a 0.05 s simulation of a short bang from `x0` (sampled every
//!   0.01 s) evaluates the compiled dynamics once: it may be refused (the
//!   dynamics may be non-finite there), never panic.
//!
//! Accepted texts stay in the loader's cache for the process (one entry
//! per distinct text), so memory grows slowly with the accepted inputs.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mintime_core::limits::{CAPACITY, SAMPLES};
use mintime_core::registry::AnyModel;
use mintime_core::schedule::Schedule;

const FILE: &str = "fuzz.toml";

fn check_refusal(text: &str, e: &mintime_modelfile::Error) {
    let shown = e.to_string();
    assert!(!shown.contains(['\n', '\r']), "not one line: {shown:?}");
    assert_eq!(e.file, FILE);
    assert!(
        shown.starts_with(&format!("{FILE}:{}:{}: ", e.line, e.column)),
        "{shown:?}"
    );
    assert!(!e.message.trim().is_empty(), "an empty message: {shown:?}");
    let lines: Vec<&str> = text.split('\n').collect();
    assert!(
        (1..=lines.len()).contains(&e.line),
        "line {} of {}: {shown:?}",
        e.line,
        lines.len()
    );
    let width = lines[e.line - 1].chars().count();
    assert!(
        (1..=width + 1).contains(&e.column),
        "column {} of {width}: {shown:?}",
        e.column
    );
}

fn evaluate(entry: &dyn AnyModel) {
    let values: Vec<f64> = entry.parameters().iter().map(|p| p.nominal).collect();
    entry
        .check(&values)
        .expect("a loaded model stands at its nominal values");
    let (lo, hi) = entry.input_bounds(&values).expect("input bounds");
    assert_eq!(lo.len(), entry.inputs());
    for (l, h) in lo.iter().zip(&hi) {
        assert!(l.is_finite() && h.is_finite() && l < h, "bounds {l} {h}");
    }
    let (x0, xf) = entry.task(&values).expect("the nominal task");
    assert_eq!(x0.len(), entry.states().len());
    assert_eq!(xf.len(), entry.states().len());
    let guess: Schedule<CAPACITY> = entry.guess(&values).expect("the guess");
    assert_eq!(guess.inputs(), entry.inputs());
    // The dynamics, once: a short bang on every input.
    let lists: Vec<[f64; 2]> = (0..entry.inputs()).map(|_| [0.02, -0.03]).collect();
    let refs: Vec<&[f64]> = lists.iter().map(|l| l.as_slice()).collect();
    let schedule = Schedule::<CAPACITY>::from_signed_inputs(&refs).expect("a schedule");
    let n = x0.len();
    let (mut times, mut states) = (vec![0.0; SAMPLES], vec![0.0; SAMPLES * n]);
    if let Ok(k) = entry.simulate(
        &values,
        &x0,
        &schedule,
        mintime_core::registry::Sampling::new(0.01, 0.0, 1),
        0,
        &mut times,
        &mut states,
    ) {
        assert!((1..=SAMPLES).contains(&k));
        assert!(
            times[..k].windows(2).all(|w| w[0] <= w[1]),
            "{:?}",
            &times[..k]
        );
    }
}

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    match mintime_modelfile::from_text(&text, FILE) {
        Ok(entry) => evaluate(entry),
        Err(e) => check_refusal(&text, &e),
    }
});
