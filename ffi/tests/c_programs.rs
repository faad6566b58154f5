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

use common::{registry_learned_tf, rust_learned_tf, Kind};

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

/// The SONAME by the rule of ffi/build.rs and ffi/README.md ("Versions"):
/// `libmintime.so.MAJOR`, or `libmintime.so.0.MINOR` before 1.0.
fn soname() -> String {
    let (major, minor) = (
        env!("CARGO_PKG_VERSION_MAJOR"),
        env!("CARGO_PKG_VERSION_MINOR"),
    );
    if major == "0" {
        format!("libmintime.so.0.{minor}")
    } else {
        format!("libmintime.so.{major}")
    }
}

/// The libraries installed as a package installs them, into a directory
/// of this test run: `libmintime.so.X.Y.Z`, the SONAME and `libmintime.so`
/// as symbolic links to it, and `libmintime.a`.
fn install_dir() -> PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = out_dir().join("lib");
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let real = format!("libmintime.so.{}", env!("CARGO_PKG_VERSION"));
        std::fs::copy(lib_dir().join("libmintime.so"), dir.join(&real)).unwrap();
        std::os::unix::fs::symlink(&real, dir.join(soname())).unwrap();
        std::os::unix::fs::symlink(soname(), dir.join("libmintime.so")).unwrap();
        std::fs::copy(lib_dir().join("libmintime.a"), dir.join("libmintime.a")).unwrap();
        dir
    })
    .clone()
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
            .replace("@LIBDIR@", &install_dir().display().to_string())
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
    let dir = install_dir();
    match link {
        Link::Shared => {
            cmd.arg(format!("-L{}", dir.display()))
                .arg("-lmintime")
                .arg("-lm")
                .arg("-lpthread")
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
                .arg("-lpthread")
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

/// Checks learn_builtin's output against the registry's learner on the
/// same experiment: the same trials, the same tf within 1e-9.
fn assert_registry_run(stdout: &str, model: &str, what: &str) {
    assert!(stdout.contains("converged = yes"), "{stdout}");
    assert!(stdout.contains("optimality = stationary"), "{stdout}");
    let (tf, trials) = (printed(stdout, "learned tf"), printed(stdout, "trials"));
    let (rust, rust_trials) = registry_learned_tf(model);
    println!(
        "{what}: {trials} trials, learned tf {tf:.17} (C) vs {rust:.17} (Rust, {rust_trials} trials), |Δ| = {:.3e}",
        (tf - rust).abs()
    );
    assert_eq!(trials, rust_trials as f64, "{what}");
    assert!((tf - rust).abs() <= 1e-9, "{what}: {tf} vs {rust}");
}

#[test]
#[ignore = "needs gcc: scripts/test.sh ffi"]
fn c_example_learns_the_cart_pole_with_the_exact_learner_by_name() {
    for link in [Link::Shared, Link::Static] {
        let exe = build(&["ffi/examples/c/learn_builtin.c"], "learn_builtin", link);
        let out = run_checked(&mut Command::new(&exe));
        assert!(out.contains("built-in models: acrobot "), "{out}");
        assert!(out.contains("plant: mp=0.65"), "{out}");
        assert_registry_run(&out, "cart-pole", &format!("learn_builtin ({link:?})"));
    }
    // A model file, used as the built-in is: the same trials and tf.
    let exe = build(
        &["ffi/examples/c/learn_builtin.c"],
        "learn_builtin",
        Link::Shared,
    );
    let out = run_checked(
        Command::new(&exe)
            .current_dir(repo())
            .args(["models/cart-pole.toml", "mp=0.65"]),
    );
    assert!(
        out.contains("models/cart-pole.toml: 4 states, 1 inputs, 6 parameters"),
        "{out}"
    );
    assert_registry_run(&out, "cart-pole", "learn_builtin on models/cart-pole.toml");
    // A broken file is refused with its file, line and column.
    let out = Command::new(&exe)
        .current_dir(repo())
        .arg("ffi/tests/c/no-such-model.toml")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains("MINTIME_STATUS_INVALID_ARGUMENT")
            && stderr.contains("ffi/tests/c/no-such-model.toml:1:1: cannot read"),
        "{stderr}"
    );
    // An unknown model is refused with the known names.
    let out = Command::new(&exe).arg("no-such-model").output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains("MINTIME_STATUS_INVALID_ARGUMENT") && stderr.contains("cart-pole"),
        "{stderr}"
    );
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

/// The figures: the plant's optimum (`k = 1.2`, from `(3, 0)`,
/// `|u| ≤ 1`) printed to 6 digits.
const OSCILLATOR_OPTIMUM: f64 = 4.97151;

/// Checks learn_oscillator's output for the exact learner: converged
/// within 10 trials on the plant's closed-form optimum.
fn assert_oscillator_exact(stdout: &str, what: &str) {
    assert!(stdout.contains("converged = yes"), "{stdout}");
    assert!(stdout.contains("optimality = stationary"), "{stdout}");
    let (trials, tf, closed, error) = (
        printed(stdout, "trials"),
        printed(stdout, "learned tf"),
        printed(stdout, "closed form"),
        printed(stdout, "terminal error"),
    );
    println!(
        "{what}: {trials} trials, learned tf {tf:.12}, closed form {closed:.12}, tf − 4.97151 = {:.3e}, terminal error {error:.2e}",
        tf - OSCILLATOR_OPTIMUM
    );
    assert!(trials <= 10.0, "{what}: {stdout}");
    assert!(error <= 1e-9, "{what}: {stdout}");
    assert!((tf - closed).abs() <= 1e-6 * closed, "{what}: {stdout}");
    assert!((tf - OSCILLATOR_OPTIMUM).abs() <= 5e-6, "{what}: {stdout}");
}

#[test]
#[ignore = "needs gcc: scripts/test.sh ffi"]
fn c_parametric_oscillator_learns_the_plants_optimum_with_the_exact_learner() {
    for link in [Link::Shared, Link::Static] {
        let exe = build(
            &["ffi/examples/c/learn_oscillator.c"],
            "learn_oscillator",
            link,
        );
        let out = run_checked(&mut Command::new(&exe));
        assert!(out.contains("plant k = 1.2"), "{out}");
        assert_oscillator_exact(&out, &format!("learn_oscillator ({link:?})"));
        let out = run_checked(Command::new(&exe).args(["--differences", "--quiet"]));
        assert!(out.contains("(dθ by differences)"), "{out}");
        assert_oscillator_exact(&out, &format!("learn_oscillator --differences ({link:?})"));
    }
    // The paper learner converges on the plant, slower than its optimum,
    // and says whether it can tell optimality.
    let exe = build(
        &["ffi/examples/c/learn_oscillator.c"],
        "learn_oscillator",
        Link::Shared,
    );
    let out = run_checked(Command::new(&exe).args(["--learner", "paper", "--quiet"]));
    assert!(out.contains("converged = yes"), "{out}");
    assert!(
        out.contains("optimality = collapsed") || out.contains("optimality = stationary"),
        "{out}"
    );
    let (trials, tf, excess) = (
        printed(&out, "trials"),
        printed(&out, "learned tf"),
        printed(&out, "relative excess"),
    );
    println!(
        "learn_oscillator --learner paper: {trials} trials, learned tf {tf:.12}, {:.3} % above the optimum",
        100.0 * excess
    );
    assert!(excess >= -1e-9, "{out}");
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
    let builtin = build(
        &["ffi/examples/c/learn_builtin.c"],
        "learn_builtin_vg",
        Link::Shared,
    );
    let out = valgrind(&builtin, &["--quiet"]);
    assert_registry_run(&out, "cart-pole", "learn_builtin under valgrind");
    let oscillator = build(
        &["ffi/examples/c/learn_oscillator.c"],
        "learn_oscillator_vg",
        Link::Static,
    );
    let out = valgrind(&oscillator, &["--quiet"]);
    assert_oscillator_exact(&out, "learn_oscillator under valgrind");
    let out = valgrind(&oscillator, &["--differences", "--quiet"]);
    assert_oscillator_exact(&out, "learn_oscillator --differences under valgrind");
}

/// The `NEEDED` and `SONAME` entries of an ELF file's dynamic section.
fn dynamic_entries(file: &Path, kind: &str) -> Vec<String> {
    let out = run_checked(Command::new("readelf").arg("-d").arg(file));
    out.lines()
        .filter(|l| l.contains(&format!("({kind})")))
        .filter_map(|l| Some(l.split_once('[')?.1.split_once(']')?.0.to_string()))
        .collect()
}

#[test]
#[ignore = "needs gcc and readelf: scripts/test.sh ffi"]
fn the_shared_library_has_the_soname_of_its_version_and_programs_load_it_by_that_name() {
    let built = lib_dir().join("libmintime.so");
    let sonames = dynamic_entries(&built, "SONAME");
    println!("{}: SONAME {sonames:?}", built.display());
    assert_eq!(sonames, [soname()]);
    let exe = build(
        &["ffi/examples/c/double_integrator.c"],
        "double_integrator_soname",
        Link::Shared,
    );
    let needed = dynamic_entries(&exe, "NEEDED");
    println!("{}: NEEDED {needed:?}", exe.display());
    assert!(needed.contains(&soname()), "{needed:?}");
    assert!(!needed.iter().any(|n| n == "libmintime.so"), "{needed:?}");
    // It runs against the installed layout, found by the SONAME link.
    let ldd = run_checked(Command::new("ldd").arg(&exe));
    let line = ldd
        .lines()
        .find(|l| l.contains(&soname()))
        .unwrap_or_else(|| panic!("{ldd}"));
    assert!(
        line.contains(&install_dir().display().to_string()),
        "{line}"
    );
    run_checked(&mut Command::new(&exe));
}

/// `key = value` lines of small_stack's output with this prefix, the value
/// parsed as the number before its unit.
fn figures(stdout: &str, prefix: &str) -> Vec<(String, usize)> {
    stdout
        .lines()
        .filter_map(|l| l.strip_prefix(prefix))
        .map(|l| {
            let (name, value) = l.rsplit_once(" = ").unwrap();
            let number = value.split_whitespace().next().unwrap();
            (name.to_string(), number.parse().unwrap())
        })
        .collect()
}

/// Every step of tests/c/small_stack.c: the solve, check and learner
/// calls, the exact learner's included.
const SMALL_STACK_STEPS: usize = 21;

#[test]
#[ignore = "needs gcc: scripts/test.sh ffi"]
fn every_solve_and_learner_call_runs_on_a_64_kib_thread_stack() {
    for link in [Link::Shared, Link::Static] {
        let exe = build(&["ffi/tests/c/small_stack.c"], "small_stack", link);
        // A stack overflow is a SIGSEGV on the guard page: run_checked fails.
        let out = run_checked(Command::new(&exe).args(["--stack", "64"]));
        let last = out.lines().last().unwrap_or_default();
        println!("small_stack ({link:?}): {last}");
        assert_eq!(
            last,
            format!("{SMALL_STACK_STEPS} steps passed, 0 failed"),
            "{out}"
        );
        let used = figures(&out, "stack ");
        assert_eq!(used.len(), SMALL_STACK_STEPS, "{out}");
        for (step, bytes) in &used {
            println!("  {step}: high-water {bytes} bytes of the thread's stack");
            assert!(*bytes > 0 && *bytes < 64 * 1024, "{step}: {bytes}");
        }
    }
}

#[test]
#[ignore = "needs gcc: scripts/test.sh ffi"]
fn the_smallest_stack_of_every_solve_and_learner_call_is_the_documented_16_kib() {
    let exe = build(&["ffi/tests/c/small_stack.c"], "small_stack", Link::Shared);
    let out = run_checked(Command::new(&exe).args(["--stack", "64", "--bisect"]));
    assert!(
        out.ends_with(&format!("{SMALL_STACK_STEPS} steps passed, 0 failed\n")),
        "{out}"
    );
    let smallest = figures(&out, "smallest ");
    assert_eq!(smallest.len(), SMALL_STACK_STEPS, "{out}");
    let used = figures(&out, "stack ");
    for ((step, kib), (_, bytes)) in smallest.iter().zip(&used) {
        println!("  {step}: smallest stack {kib} KiB, high-water {bytes} bytes");
        // ffi/README.md and lib.rs: every call runs on glibc's smallest
        // thread stack, PTHREAD_STACK_MIN = 16 KiB.
        assert!(*kib <= 16, "{step}: needs {kib} KiB");
    }
    let max = used.iter().map(|(_, b)| *b).max().unwrap();
    println!("largest high-water mark: {max} bytes");
}
