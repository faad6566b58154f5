//! Builds the two FMU binaries (the generic plant and learner) and packs a
//! plant FMU and a learner FMU for every registry model: `<Model>.fmu` and
//! `<Model>Learner.fmu` (`Acrobot.fmu`, `AcrobotLearner.fmu`,
//! `CartPole.fmu`, `CartPoleLearner.fmu`, …), and the acrobot's learner
//! once more under its historical name, `BangBangLearner.fmu`. Every plant
//! FMU holds the same plant binary (and every learner FMU the same learner
//! binary) under its own `modelIdentifier`, with its own
//! `modelDescription.xml`; the GUID in it selects the model.
//!
//! ```text
//! cargo run -p mintime-fmu --release --bin pack [-- --out-dir DIR] [--debug] [--no-build]
//! ```
//!
//! Builds the `cdylib` examples `plant_fmu` and `learner_fmu` (release
//! unless `--debug`) with the cargo that runs this program, locates them
//! from cargo's own artifact messages (so `CARGO_TARGET_DIR` and
//! `--target-dir` are honoured), and writes the FMUs into `--out-dir`,
//! by default `<target directory>/fmu` (`target/fmu` without
//! `CARGO_TARGET_DIR`). Prints one line per FMU.

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode, Stdio};

use mintime_fmu::learner::LearnerFmu;
use mintime_fmu::model::Model;
use mintime_fmu::pack::{library_extension, write_fmu};
use mintime_fmu::plant::PlantFmu;

const EXAMPLES: [&str; 2] = ["plant_fmu", "learner_fmu"];

struct Options {
    out_dir: Option<PathBuf>,
    release: bool,
    build: bool,
}

fn parse() -> Result<Options, String> {
    let mut o = Options {
        out_dir: None,
        release: true,
        build: true,
    };
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--out-dir" => {
                o.out_dir = Some(args.next().ok_or("--out-dir needs a directory")?.into())
            }
            "--debug" => o.release = false,
            "--no-build" => o.build = false,
            "-h" | "--help" => {
                println!("usage: pack [--out-dir DIR] [--debug] [--no-build]");
                std::process::exit(0);
            }
            other => return Err(format!("unknown argument {other}")),
        }
    }
    Ok(o)
}

fn cargo() -> Command {
    Command::new(std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into()))
}

/// The workspace's target directory, as cargo resolves it.
fn target_directory() -> Result<PathBuf, String> {
    let out = cargo()
        .args(["metadata", "--format-version", "1", "--no-deps"])
        .stderr(Stdio::inherit())
        .output()
        .map_err(|e| format!("running cargo metadata: {e}"))?;
    if !out.status.success() {
        return Err("cargo metadata failed".into());
    }
    let meta: serde_json::Value =
        serde_json::from_slice(&out.stdout).map_err(|e| format!("cargo metadata output: {e}"))?;
    meta["target_directory"]
        .as_str()
        .map(PathBuf::from)
        .ok_or_else(|| "cargo metadata gave no target_directory".into())
}

/// Builds the examples and returns each one's shared library.
fn build(release: bool) -> Result<Vec<PathBuf>, String> {
    let mut cmd = cargo();
    cmd.args([
        "build",
        "-p",
        "mintime-fmu",
        "--message-format=json-render-diagnostics",
    ]);
    if release {
        cmd.arg("--release");
    }
    for e in EXAMPLES {
        cmd.args(["--example", e]);
    }
    let out = cmd
        .stderr(Stdio::inherit())
        .output()
        .map_err(|e| format!("running cargo build: {e}"))?;
    if !out.status.success() {
        return Err("cargo build of the FMU binaries failed".into());
    }
    let ext = format!(".{}", library_extension());
    let mut found = vec![None; EXAMPLES.len()];
    for line in out.stdout.split(|b| *b == b'\n') {
        let Ok(msg) = serde_json::from_slice::<serde_json::Value>(line) else {
            continue;
        };
        if msg["reason"] != "compiler-artifact" {
            continue;
        }
        let Some(i) = EXAMPLES.iter().position(|e| msg["target"]["name"] == *e) else {
            continue;
        };
        if let Some(files) = msg["filenames"].as_array() {
            found[i] = files
                .iter()
                .filter_map(|f| f.as_str())
                .find(|f| f.ends_with(&ext))
                .map(PathBuf::from);
        }
    }
    found
        .into_iter()
        .zip(EXAMPLES)
        .map(|(f, e)| f.ok_or_else(|| format!("cargo reported no shared library for example {e}")))
        .collect()
}

/// Without building: the libraries where cargo puts them.
fn existing(target: &Path, release: bool) -> Vec<PathBuf> {
    let dir = target
        .join(if release { "release" } else { "debug" })
        .join("examples");
    EXAMPLES
        .iter()
        .map(|e| {
            dir.join(format!(
                "{}{e}.{}",
                std::env::consts::DLL_PREFIX,
                library_extension()
            ))
        })
        .collect()
}

fn run() -> Result<(), String> {
    let o = parse()?;
    let target = target_directory()?;
    let libraries = if o.build {
        build(o.release)?
    } else {
        existing(&target, o.release)
    };
    let out_dir = o.out_dir.unwrap_or_else(|| target.join("fmu"));
    std::fs::create_dir_all(&out_dir)
        .map_err(|e| format!("creating {}: {e}", out_dir.display()))?;
    for (infos, library) in [PlantFmu::variants(), LearnerFmu::variants()]
        .iter()
        .zip(&libraries)
    {
        for info in infos {
            let path = out_dir.join(format!("{}.fmu", info.identifier));
            write_fmu(info, library, &path)
                .map_err(|e| format!("writing {}: {e}", path.display()))?;
            println!(
                "{} {} {} ({})",
                path.display(),
                info.model.unwrap_or("-"),
                info.guid(),
                library.display()
            );
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("pack: {e}");
            ExitCode::FAILURE
        }
    }
}
