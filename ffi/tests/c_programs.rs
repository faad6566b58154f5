//! The C and C++ programs against the header and the built libraries:
//! `gcc`/`g++ -Wall -Wextra -Werror`, linked with both `libmintime.so` and
//! `libmintime.a`, run, compared with the Rust learner, and run under
//! valgrind.
//!
//! These tests need gcc, g++, pkg-config and valgrind, so they are
//! `#[ignore]`d in the plain `cargo test`; `scripts/test.sh ffi` runs them
//! with `cargo test -p mintime-ffi --release -- --include-ignored`.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use common::{rust_learned_tf, Kind};

/// The library as a C program links it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Link {
    Shared,
    Static,
    /// Shared, with the flags from `pkg-config` and `ffi/mintime.pc.in`.
    PkgConfig,
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

/// Where cargo put `libmintime.so` and `libmintime.a` for this test run:
/// beside the test binary, in `target/<profile>/deps`.
fn lib_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().unwrap().to_path_buf();
    for lib in ["libmintime.so", "libmintime.a"] {
        assert!(
            dir.join(lib).exists(),
            "{} not found in {}",
            lib,
            dir.display()
        );
    }
    dir
}

fn out_dir() -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("ffi-c");
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// `Libs.private` of the pkg-config file: what the static library needs.
const STATIC_DEPS: &[&str] = &[
    "-lgcc_s",
    "-lutil",
    "-lrt",
    "-lpthread",
    "-lm",
    "-ldl",
    "-lc",
];

fn run_checked(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap_or_else(|e| panic!("{cmd:?}: {e}"));
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "{cmd:?} failed ({}):\n{stdout}\n{stderr}",
        out.status
    );
    stdout
}

/// Generates mintime.pc from ffi/mintime.pc.in for the build tree.
fn pkg_config_dir() -> PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let template = std::fs::read_to_string(repo().join("ffi/mintime.pc.in")).unwrap();
        let pc = template
            .replace("@PREFIX@", &repo().display().to_string())
            .replace("@LIBDIR@", &lib_dir().display().to_string())
            .replace(
                "@INCLUDEDIR@",
                &repo().join("ffi/include").display().to_string(),
            )
            .replace("@VERSION@", env!("CARGO_PKG_VERSION"));
        let dir = out_dir().join("pkgconfig");
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("mintime.pc"), pc).unwrap();
        dir
    })
    .clone()
}

/// Compiles and links one program; returns the executable.
fn build(sources: &[&str], name: &str, link: Link) -> PathBuf {
    let cpp = sources[0].ends_with(".cpp");
    let exe = out_dir().join(format!("{name}-{link:?}").to_lowercase());
    let mut cmd = Command::new(if cpp { "g++" } else { "gcc" });
    cmd.current_dir(repo());
    cmd.args(if cpp { ["-std=c++17"] } else { ["-std=c11"] });
    cmd.args(["-O2", "-g", "-Wall", "-Wextra", "-Werror", "-pedantic"]);
    if cpp {
        cmd.arg("-Iffi/examples/cpp");
    }
    if link != Link::PkgConfig {
        cmd.arg("-Iffi/include");
    }
    cmd.args(sources).arg("-o").arg(&exe);
    let dir = lib_dir();
    match link {
        Link::Shared => {
            cmd.arg(format!("-L{}", dir.display()))
                .arg("-lmintime")
                .arg("-lm")
                .arg(format!("-Wl,-rpath,{}", dir.display()));
        }
        Link::Static => {
            cmd.arg(dir.join("libmintime.a")).args(STATIC_DEPS);
        }
        Link::PkgConfig => {
            let flags = run_checked(
                Command::new("pkg-config")
                    .env("PKG_CONFIG_PATH", pkg_config_dir())
                    .args(["--cflags", "--libs", "mintime"]),
            );
            cmd.args(flags.split_whitespace())
                .arg("-lm")
                .arg(format!("-Wl,-rpath,{}", dir.display()));
        }
    }
    run_checked(&mut cmd);
    if link == Link::Static {
        let ldd = run_checked(Command::new("ldd").arg(&exe));
        assert!(
            !ldd.contains("libmintime"),
            "{name} (static) still loads libmintime:\n{ldd}"
        );
    }
    exe
}

/// The value printed as `key = value` on stdout.
fn printed(stdout: &str, key: &str) -> f64 {
    let prefix = format!("{key} = ");
    stdout
        .lines()
        .find_map(|l| l.strip_prefix(&prefix))
        .unwrap_or_else(|| panic!("no `{key} = ` line in:\n{stdout}"))
        .trim()
        .parse()
        .unwrap()
}

/// Runs under valgrind: no leak (definite, indirect), no invalid access.
fn valgrind(exe: &Path, args: &[&str]) -> String {
    let out = Command::new("valgrind")
        .args([
            "--leak-check=full",
            "--errors-for-leak-kinds=definite,indirect",
            "--error-exitcode=1",
        ])
        .arg(exe)
        .args(args)
        .output()
        .expect("valgrind");
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    let name = exe.file_name().unwrap().to_string_lossy();
    assert!(
        out.status.success(),
        "valgrind {name} {args:?}: {}\n{stderr}",
        out.status
    );
    assert!(stderr.contains("ERROR SUMMARY: 0 errors"), "{stderr}");
    let summary: Vec<&str> = stderr
        .lines()
        .filter(|l| {
            l.contains("total heap usage")
                || l.contains("ERROR SUMMARY")
                || l.contains("definitely lost")
                || l.contains("All heap blocks")
        })
        .collect();
    println!("valgrind {name} {args:?}:\n{}", summary.join("\n"));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn rust_tf(kind: Kind) -> f64 {
    static PAPER: OnceLock<f64> = OnceLock::new();
    static EXACT: OnceLock<f64> = OnceLock::new();
    let cell = if kind == Kind::Paper { &PAPER } else { &EXACT };
    *cell.get_or_init(|| rust_learned_tf(kind).0)
}

fn assert_same_tf(stdout: &str, kind: Kind, what: &str) {
    let c = printed(stdout, "learned tf");
    let rust = rust_tf(kind);
    println!(
        "{what}: learned tf {c:.17} (C) vs {rust:.17} (Rust), |Δ| = {:.3e}",
        (c - rust).abs()
    );
    assert!((c - rust).abs() <= 1e-9, "{what}: {c} vs {rust}");
}

#[test]
#[ignore = "needs gcc and valgrind: scripts/test.sh ffi"]
fn c_example_learns_the_rust_learners_tf_with_both_libraries_and_both_plants() {
    let shared = build(
        &["ffi/examples/c/learn_acrobot.c"],
        "learn_acrobot",
        Link::Shared,
    );
    let stat = build(
        &["ffi/examples/c/learn_acrobot.c"],
        "learn_acrobot",
        Link::Static,
    );
    let pc = build(
        &["ffi/examples/c/learn_acrobot.c"],
        "learn_acrobot",
        Link::PkgConfig,
    );
    for (exe, plant, learner) in [
        (&shared, "builtin", "paper"),
        (&stat, "rk4", "paper"),
        (&pc, "rk4", "exact"),
        (&stat, "builtin", "exact"),
    ] {
        let out = run_checked(Command::new(exe).args([
            "--plant",
            plant,
            "--learner",
            learner,
            "--quiet",
        ]));
        assert!(out.contains("converged = yes"), "{out}");
        let kind = if learner == "paper" {
            Kind::Paper
        } else {
            Kind::Exact
        };
        let name = exe.file_name().unwrap().to_string_lossy();
        assert_same_tf(
            &out,
            kind,
            &format!("{name} --plant {plant} --learner {learner}"),
        );
    }
}

#[test]
#[ignore = "needs g++ and valgrind: scripts/test.sh ffi"]
fn cpp_example_learns_the_rust_learners_tf_with_both_libraries() {
    for link in [Link::Shared, Link::Static] {
        let exe = build(
            &["ffi/examples/cpp/learn_acrobot.cpp"],
            "learn_acrobot_cpp",
            link,
        );
        let out = run_checked(&mut Command::new(&exe));
        assert!(out.lines().last() == Some("ok"), "{out}");
        assert!(
            out.contains("caught: MINTIME_STATUS_UNKNOWN_PARAMETER"),
            "{out}"
        );
        assert_same_tf(&out, Kind::Exact, &format!("learn_acrobot.cpp ({link:?})"));
    }
}

#[test]
#[ignore = "needs gcc and valgrind: scripts/test.sh ffi"]
fn c_double_integrator_reproduces_the_closed_form() {
    for link in [Link::Shared, Link::Static] {
        let exe = build(
            &["ffi/examples/c/double_integrator.c"],
            "double_integrator",
            link,
        );
        let out = run_checked(&mut Command::new(&exe));
        let (tf, switch) = (printed(&out, "tf"), printed(&out, "switch"));
        println!("double_integrator ({link:?}): tf {tf:.17}, switch {switch:.17}");
        assert!(
            (tf - 2.0).abs() <= 1e-6 && (switch - 1.0).abs() <= 1e-6,
            "{out}"
        );
        assert!(out.contains("Pontryagin: verified"), "{out}");
    }
}

#[test]
#[ignore = "needs gcc and valgrind: scripts/test.sh ffi"]
fn c_error_paths_pass_with_both_libraries() {
    for link in [Link::Shared, Link::Static] {
        let exe = build(&["ffi/tests/c/error_paths.c"], "error_paths", link);
        let out = run_checked(&mut Command::new(&exe));
        let last = out.lines().last().unwrap_or_default();
        println!("error_paths ({link:?}): {last}");
        assert!(last.ends_with(" passed, 0 failed"), "{out}");
    }
}

#[test]
#[ignore = "needs gcc, g++ and valgrind: scripts/test.sh ffi"]
fn valgrind_finds_no_leak_and_no_invalid_access() {
    let errors = build(
        &["ffi/tests/c/error_paths.c"],
        "error_paths_vg",
        Link::Shared,
    );
    let out = valgrind(&errors, &[]);
    assert!(out.contains(" passed, 0 failed"), "{out}");
    let di = build(
        &["ffi/examples/c/double_integrator.c"],
        "double_integrator_vg",
        Link::Static,
    );
    valgrind(&di, &[]);
    let learn = build(
        &["ffi/examples/c/learn_acrobot.c"],
        "learn_acrobot_vg",
        Link::Shared,
    );
    let out = valgrind(
        &learn,
        &["--plant", "builtin", "--learner", "paper", "--quiet"],
    );
    assert_same_tf(&out, Kind::Paper, "learn_acrobot under valgrind");
    let learn_static = build(
        &["ffi/examples/c/learn_acrobot.c"],
        "learn_acrobot_vg",
        Link::Static,
    );
    let out = valgrind(
        &learn_static,
        &["--plant", "rk4", "--learner", "exact", "--quiet"],
    );
    assert_same_tf(
        &out,
        Kind::Exact,
        "learn_acrobot (static, C plant) under valgrind",
    );
    let cpp = build(
        &["ffi/examples/cpp/learn_acrobot.cpp"],
        "learn_acrobot_cpp_vg",
        Link::Shared,
    );
    valgrind(&cpp, &[]);
}
