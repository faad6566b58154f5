//! `mintime learn` on a terminal: the progress bar (indicatif, on stderr)
//! and the per-trial lines (stdout) share one screen without ever sharing
//! a line (issue 14). Run on a pseudo-terminal, as a user's shell does.

use std::io::Read;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serialport::{SerialPort, TTYPort};

const BIN: &str = env!("CARGO_BIN_EXE_mintime");

/// Columns of the emulated terminal: a pseudo-terminal without a window
/// size reads as 80 columns to the bar, which then wraps its long line.
const WIDTH: usize = 80;

/// The screen after `raw` is written to a terminal of [`WIDTH`] columns:
/// `\n` moves down, `\r` to the line's start, text wraps at the right
/// edge, `ESC [ n A` / `ESC [ n B` move up / down, `ESC [ … K` erases;
/// a logical line longer than the width is joined back (so that a trial
/// line reads whole whatever the width).
fn screen(raw: &str) -> Vec<String> {
    // Each row: its cells, and whether it continues the row above (wrap).
    let mut rows: Vec<(Vec<char>, bool)> = vec![(Vec::new(), false)];
    let (mut row, mut column) = (0usize, 0usize);
    let mut chars = raw.chars().peekable();
    let ensure = |rows: &mut Vec<(Vec<char>, bool)>, row: usize| {
        while rows.len() <= row {
            rows.push((Vec::new(), false));
        }
    };
    while let Some(c) = chars.next() {
        match c {
            '\n' => {
                row += 1;
                column = 0;
                ensure(&mut rows, row);
                rows[row].1 = false;
            }
            '\r' => column = 0,
            '\u{1b}' if chars.peek() == Some(&'[') => {
                chars.next();
                let mut params = String::new();
                for d in chars.by_ref() {
                    if !d.is_ascii_alphabetic() {
                        params.push(d);
                        continue;
                    }
                    let n = params.parse::<usize>().unwrap_or(1);
                    match d {
                        'A' => row = row.saturating_sub(n),
                        'B' => {
                            row += n;
                            ensure(&mut rows, row);
                        }
                        'K' if params.is_empty() || params == "0" => rows[row].0.truncate(column),
                        'K' => rows[row] = (Vec::new(), false),
                        _ => {}
                    }
                    break;
                }
            }
            c => {
                if column == WIDTH {
                    row += 1;
                    column = 0;
                    ensure(&mut rows, row);
                    rows[row].1 = true;
                }
                let cells = &mut rows[row].0;
                while cells.len() < column {
                    cells.push(' ');
                }
                if column < cells.len() {
                    cells[column] = c;
                } else {
                    cells.push(c);
                }
                column += 1;
            }
        }
    }
    let mut lines: Vec<String> = Vec::new();
    for (cells, continues) in rows {
        let text: String = cells.into_iter().collect();
        match lines.last_mut() {
            Some(last) if continues => last.push_str(&text),
            _ => lines.push(text),
        }
    }
    lines
}

#[test]
fn the_progress_bar_never_shares_a_line_with_a_trial_line() {
    let (mut master, slave) = TTYPort::pair().expect("a pseudo-terminal pair");
    let path = slave.name().expect("the slave's path");
    let open = || {
        std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(&path)
            .unwrap()
    };
    let mut child = Command::new(BIN)
        .args(["learn", "--trials", "40"])
        .stdin(Stdio::null())
        .stdout(open())
        .stderr(open())
        .spawn()
        .unwrap();
    drop(slave);
    let started = Instant::now();
    let mut raw = Vec::new();
    let mut buf = [0u8; 4096];
    let mut exited = false;
    master.set_timeout(Duration::from_millis(200)).unwrap();
    loop {
        match master.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => raw.extend_from_slice(&buf[..n]),
            // Silence: done once the child has exited (everything it wrote
            // is read by then: a read after its exit drains the buffer).
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {
                if exited {
                    break;
                }
                exited = child.try_wait().unwrap().is_some();
            }
            // EIO: the child closed the terminal.
            Err(_) => break,
        }
        assert!(started.elapsed() < Duration::from_secs(60), "no end");
    }
    assert!(child.wait().unwrap().success());
    let raw = String::from_utf8_lossy(&raw).to_string();
    // The bar was drawn (it is a terminal).
    assert!(
        raw.contains("trial 40/40") || raw.contains("/40"),
        "{raw:?}"
    );
    let lines = screen(&raw);
    let trial_lines: Vec<&String> = lines
        .iter()
        .filter(|l| l.contains("  intervals "))
        .collect();
    assert_eq!(trial_lines.len(), 40, "{lines:#?}");
    for line in trial_lines {
        assert!(
            line.starts_with("trial ") && !line.contains('['),
            "a trial line shares its line with the bar: {line:?}"
        );
    }
}
