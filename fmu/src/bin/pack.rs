//! Builds the two FMU binaries (the generic plant and learner) and packs a
//! plant FMU and a learner FMU for every registry model: `<Model>.fmu` and
//! `<Model>Learner.fmu` (`Acrobot.fmu`, `AcrobotLearner.fmu`,
//! `CartPole.fmu`, `CartPoleLearner.fmu`, …), and the acrobot's learner
//! once more under its historical name, `BangBangLearner.fmu`: FMI 2.0
//! FMUs in the output directory, and the same FMUs as FMI 3.0 in its
//! `fmi3/` folder (the same binaries, which export both). Every plant
//! FMU holds the same plant binary (and every learner FMU the same learner
//! binary) under its own `modelIdentifier`, with its own
//! `modelDescription.xml`; the GUID in it selects the model.
//!
//! ```text
//! cargo run -p mintime-fmu --release --bin pack [-- --out-dir DIR] [--debug] [--no-build] [--no-windows]
//! cargo run -p mintime-fmu --release --bin pack -- --model-file PATH [--out-dir DIR] …
//! ```
//!
//! With `--model-file PATH` (a model file, `docs/model-files.md`) it packs
//! that model's plant and learner FMUs alone (`<Model>.fmu`,
//! `<Model>Learner.fmu`, the name in CamelCase, and the same in `fmi3/`),
//! from the same two binaries, with the file as `resources/model.toml`:
//! the binary compiles it when instantiated, and the GUID covers its text.
//! A file that does not load is refused here, with its file, line and
//! column, before anything is built. `--out` is `--out-dir`.
//!
//! Builds the `cdylib` examples `plant_fmu` and `learner_fmu` (release
//! unless `--debug`) with the cargo that runs this program, for this
//! machine (`binaries/linux64/*.so`) and cross-compiled for Windows
//! (`x86_64-pc-windows-gnu` with mingw-w64: `binaries/win64/*.dll`; which
//! needs `rustup target add x86_64-pc-windows-gnu` and Debian's
//! `gcc-mingw-w64-x86-64`; `--no-windows` packs this machine's binaries
//! alone). It locates them from cargo's own artifact messages (so
//! `CARGO_TARGET_DIR` and `--target-dir` are honoured), and writes the FMUs
//! into `--out-dir`, by default `<target directory>/fmu` (`target/fmu`
//! without `CARGO_TARGET_DIR`). Prints one line per FMU.

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode, Stdio};
use std::sync::Arc;

use mintime_fmu::learner::LearnerFmu;
use mintime_fmu::model::{Model, ModelInfo, Standard};
use mintime_fmu::pack::{library_extension, native, write_fmu, Binary, WINDOWS_TARGET};
use mintime_fmu::plant::PlantFmu;

const EXAMPLES: [&str; 2] = ["plant_fmu", "learner_fmu"];

struct Options {
    out_dir: Option<PathBuf>,
    model_file: Option<PathBuf>,
    release: bool,
    build: bool,
    windows: bool,
}

fn parse() -> Result<Options, String> {
    let mut o = Options {
        out_dir: None,
        model_file: None,
        release: true,
        build: true,
        windows: true,
    };
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--out-dir" | "--out" => {
                o.out_dir = Some(args.next().ok_or("--out-dir needs a directory")?.into())
            }
            "--model-file" => {
                o.model_file = Some(args.next().ok_or("--model-file needs a path")?.into())
            }
            "--debug" => o.release = false,
            "--no-build" => o.build = false,
            "--no-windows" => o.windows = false,
            "-h" | "--help" => {
                println!(
                    "usage: pack [--model-file PATH] [--out-dir DIR] [--debug] [--no-build] [--no-windows]"
                );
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

/// Builds the examples (for `target`, or this machine) and returns each
/// one's shared library, of extension `ext`.
fn build(release: bool, target: Option<&str>, ext: &str) -> Result<Vec<PathBuf>, String> {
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
    if let Some(t) = target {
        cmd.args(["--target", t]);
    }
    for e in EXAMPLES {
        cmd.args(["--example", e]);
    }
    let out = cmd
        .stderr(Stdio::inherit())
        .output()
        .map_err(|e| format!("running cargo build: {e}"))?;
    if !out.status.success() {
        return Err(match target {
            Some(t) => format!(
                "cargo build of the FMU binaries for {t} failed: the Windows DLLs need \
                 `rustup target add {t}` and mingw-w64 (`apt-get install gcc-mingw-w64-x86-64`); \
                 `--no-windows` packs this machine's binaries alone"
            ),
            None => "cargo build of the FMU binaries failed".into(),
        });
    }
    let ext = format!(".{ext}");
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

/// Without building: the libraries where cargo puts them (for `triple`,
/// or this machine), with the file name's `prefix` and `ext`.
fn existing(
    target: &Path,
    release: bool,
    triple: Option<&str>,
    prefix: &str,
    ext: &str,
) -> Vec<PathBuf> {
    let dir = triple
        .map_or(target.to_path_buf(), |t| target.join(t))
        .join(if release { "release" } else { "debug" })
        .join("examples");
    EXAMPLES
        .iter()
        .map(|e| dir.join(format!("{prefix}{e}.{ext}")))
        .collect()
}

/// Each example's binaries: this machine's, and the Windows DLL unless
/// `--no-windows`.
fn binaries(o: &Options, target: &Path) -> Result<Vec<Vec<Binary>>, String> {
    let ext = library_extension();
    let here = if o.build {
        build(o.release, None, ext)?
    } else {
        existing(target, o.release, None, std::env::consts::DLL_PREFIX, ext)
    };
    let mut all = here
        .iter()
        .map(|p| native(p).map(|b| vec![b]).map_err(|e| e.to_string()))
        .collect::<Result<Vec<_>, _>>()?;
    if o.windows && all.first().is_some_and(|b| b[0].platform != "win64") {
        let dlls = if o.build {
            build(o.release, Some(WINDOWS_TARGET), "dll")?
        } else {
            existing(target, o.release, Some(WINDOWS_TARGET), "", "dll")
        };
        for (list, path) in all.iter_mut().zip(dlls) {
            list.push(Binary {
                platform: "win64",
                extension: "dll",
                path,
            });
        }
    }
    Ok(all)
}

/// The FMUs to pack, per binary (plant, learner): every built-in's, or the
/// model file's.
fn variants(model_file: Option<&Path>) -> Result<[Vec<ModelInfo>; 2], String> {
    let Some(path) = model_file else {
        return Ok([PlantFmu::variants(), LearnerFmu::variants()]);
    };
    let text: Arc<str> = mintime_modelfile::read(path)
        .map_err(|e| e.to_string())?
        .into();
    let model = mintime_modelfile::from_text(&text, &path.display().to_string())
        .map_err(|e| e.to_string())?;
    let of = |infos: Vec<ModelInfo>| -> Vec<ModelInfo> {
        infos
            .into_iter()
            .map(|i| i.with_model_file(text.clone()))
            .collect()
    };
    Ok([
        of(PlantFmu::variants_of(model)),
        of(LearnerFmu::variants_of(model)),
    ])
}

fn run() -> Result<(), String> {
    let o = parse()?;
    // A bad file is refused before the build.
    let variants = variants(o.model_file.as_deref())?;
    let target = target_directory()?;
    let libraries = binaries(&o, &target)?;
    let out_dir = o.out_dir.unwrap_or_else(|| target.join("fmu"));
    for (standard, dir) in [
        (Standard::Fmi2, out_dir.clone()),
        (Standard::Fmi3, out_dir.join("fmi3")),
    ] {
        std::fs::create_dir_all(&dir).map_err(|e| format!("creating {}: {e}", dir.display()))?;
        pack(standard, &dir, &variants, &libraries)?;
    }
    Ok(())
}

fn pack(
    standard: Standard,
    dir: &Path,
    variants: &[Vec<ModelInfo>; 2],
    libraries: &[Vec<Binary>],
) -> Result<(), String> {
    for (infos, library) in variants.iter().zip(libraries) {
        for info in infos {
            let path = dir.join(format!("{}.fmu", info.identifier));
            write_fmu(info, standard, library, &path)
                .map_err(|e| format!("writing {}: {e}", path.display()))?;
            println!(
                "{} {} {} ({})",
                path.display(),
                info.model.map_or("-", |m| m.name()),
                info.token(standard),
                library
                    .iter()
                    .map(|b| format!("{}: {}", b.platform, b.path.display()))
                    .collect::<Vec<_>>()
                    .join(", ")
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
