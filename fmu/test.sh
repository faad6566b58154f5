#!/usr/bin/env bash
# The FMU checks, self-contained: sets up what they need, builds and packs
# a plant and a learner FMU for every registry model (Acrobot.fmu,
# AcrobotLearner.fmu, CartPole.fmu, ..., and BangBangLearner.fmu), as FMI
# 2.0 and as FMI 3.0 (fmi3/), checks the exported symbols of both binaries
# with `nm -D` (every FMI 2.0 co-simulation function, and every FMI 3.0
# function of the header), runs `fmpy validate` on every FMU and `fmpy
# simulate` on the acrobot's, and the pytest suite in
# fmu/python/tests (learning loops against the reference, every model's
# plant against the core's simulation, FMU state, reset, several
# instances, illegal calls, bad parameters). The Windows DLLs
# (x86_64-pc-windows-gnu, mingw-w64) in every FMU are checked too: their
# exports with objdump, and a C master (fmu/tests/c/master.c) built natively
# and with mingw-w64, run on the Linux binaries and under wine on the
# Windows DLLs, which must agree to the bit (the optimal schedule on the
# plant FMU, and learning trials through both FMUs).
#
#   bash fmu/test.sh
#
# Environment: CARGO_TARGET_DIR (honoured; the FMUs go to
# <target dir>/fmu unless FMU_DIR is set), MINTIME_REFERENCE=example (compare
# with fmu/examples/reference.rs even when `mintime learn` exists).
# Runs as root on a fresh Debian machine (installs libclang-dev for bindgen,
# python3-venv if venv is missing, mingw-w64 and wine, and the
# x86_64-pc-windows-gnu Rust target); the Python packages are pinned in
# fmu/python/requirements.txt and live in target/fmu-venv.
set -euo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")/.."
ROOT=$PWD
# `need CMD PACKAGE...` and `need_pkg PACKAGE...` (Debian packages on demand).
# shellcheck source=scripts/lib.sh
. "$ROOT/scripts/lib.sh"
header() {
    printf '\n==== fmu: %s ====\n' "$*"
}

header "setup"
if ! command -v cargo >/dev/null 2>&1 && [ -f "$HOME/.cargo/env" ]; then
    # shellcheck disable=SC1091
    . "$HOME/.cargo/env"
fi
command -v cargo >/dev/null 2>&1 || { echo "fmu/test.sh: cargo is required" >&2; exit 1; }
# bindgen (build.rs) loads libclang, and clang's own headers, at build time.
setup_build_deps
need nm binutils
need python3 python3
# The Windows DLLs: cross-compiled with mingw-w64, tested under wine.
need x86_64-w64-mingw32-gcc gcc-mingw-w64-x86-64
need wine wine wine64
if command -v rustup >/dev/null 2>&1; then
    rustup target list --installed | grep -qx x86_64-pc-windows-gnu ||
        rustup target add x86_64-pc-windows-gnu
fi

VENV=$ROOT/target/fmu-venv
REQUIREMENTS=$ROOT/fmu/python/requirements.txt
STAMP=$VENV/.requirements.sha256
want=$(sha256sum "$REQUIREMENTS" | cut -d' ' -f1)
if [ ! -x "$VENV/bin/python" ] || [ "$(cat "$STAMP" 2>/dev/null)" != "$want" ]; then
    rm -rf "$VENV"
    mkdir -p "$ROOT/target"
    if ! python3 -m venv "$VENV" 2>/dev/null; then
        rm -rf "$VENV"
        need_pkg python3-venv
        python3 -m venv "$VENV"
    fi
    "$VENV/bin/python" -m pip install -q --disable-pip-version-check -r "$REQUIREMENTS"
    echo "$want" >"$STAMP"
fi
PY=$VENV/bin/python
"$PY" -m pip list --disable-pip-version-check 2>/dev/null | grep -Ei '^(fmpy|pytest|matplotlib) '

header "build and pack"
TARGET_DIR=$(cargo metadata --format-version 1 --no-deps | "$PY" -c 'import json, sys; print(json.load(sys.stdin)["target_directory"])')
export FMU_DIR="${FMU_DIR:-$TARGET_DIR/fmu}"
cargo run --release -q -p mintime-fmu --bin pack -- --out-dir "$FMU_DIR"
# A model file's FMUs: the same binaries, the file in resources/model.toml.
cargo run --release -q -p mintime-fmu --bin pack -- --model-file models/two-mass-drive.toml --out-dir "$FMU_DIR/files"
rm -f "$FMU_DIR/test-report.jsonl"

WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT

header "nm -D: every FMI 2.0 co-simulation function"
FUNCTIONS="fmi2GetTypesPlatform fmi2GetVersion fmi2SetDebugLogging fmi2Instantiate
fmi2FreeInstance fmi2SetupExperiment fmi2EnterInitializationMode fmi2ExitInitializationMode
fmi2Terminate fmi2Reset fmi2GetReal fmi2GetInteger fmi2GetBoolean fmi2GetString fmi2SetReal
fmi2SetInteger fmi2SetBoolean fmi2SetString fmi2GetFMUstate fmi2SetFMUstate fmi2FreeFMUstate
fmi2SerializedFMUstateSize fmi2SerializeFMUstate fmi2DeSerializeFMUstate
fmi2GetDirectionalDerivative fmi2SetRealInputDerivatives fmi2GetRealOutputDerivatives
fmi2DoStep fmi2CancelStep fmi2GetStatus fmi2GetRealStatus fmi2GetIntegerStatus
fmi2GetBooleanStatus fmi2GetStringStatus"
# Every FMI 3.0 function the header declares a type for (75).
FUNCTIONS3=$(grep -oE 'fmi3[A-Za-z0-9]+TYPE' fmu/include/fmi3FunctionTypes.h | sed 's/TYPE$//' | sort -u)
# Every plant FMU holds the plant binary, every learner FMU the learner
# binary: one of each is checked.
for id in Acrobot BangBangLearner; do
    "$PY" -c 'import sys, zipfile; zipfile.ZipFile(sys.argv[1]).extract(sys.argv[2], sys.argv[3])' \
        "$FMU_DIR/$id.fmu" "binaries/linux64/$id.so" "$WORK/$id"
    nm -D --defined-only "$WORK/$id/binaries/linux64/$id.so" | awk '$2 == "T" { print $3 }' | sort >"$WORK/$id.symbols"
    missing=0
    for f in $FUNCTIONS; do
        grep -qx "$f" "$WORK/$id.symbols" || { echo "$id.so does not export $f" >&2; missing=1; }
    done
    [ "$missing" -eq 0 ] || exit 1
    echo "$id.so: $(grep -c '^fmi2' "$WORK/$id.symbols") fmi2 functions exported, all 34 present"
    missing=0
    for f in $FUNCTIONS3; do
        grep -qx "$f" "$WORK/$id.symbols" || { echo "$id.so does not export $f" >&2; missing=1; }
    done
    [ "$missing" -eq 0 ] || exit 1
    echo "$id.so: $(grep -c '^fmi3' "$WORK/$id.symbols") fmi3 functions exported, all $(wc -w <<<"$FUNCTIONS3") of the header present"
done

header "objdump -p: every FMI 2.0 co-simulation function in the Windows DLLs"
for id in Acrobot BangBangLearner; do
    "$PY" -c 'import sys, zipfile; zipfile.ZipFile(sys.argv[1]).extract(sys.argv[2], sys.argv[3])' \
        "$FMU_DIR/$id.fmu" "binaries/win64/$id.dll" "$WORK/$id"
    x86_64-w64-mingw32-objdump -p "$WORK/$id/binaries/win64/$id.dll" |
        awk '/\[Ordinal\/Name Pointer\] Table/ { table = 1; next } table && /^\t\[/ { print $NF } table && /^$/ { table = 0 }' |
        sort >"$WORK/$id.dll.symbols"
    missing=0
    for f in $FUNCTIONS; do
        grep -qx "$f" "$WORK/$id.dll.symbols" || { echo "$id.dll does not export $f" >&2; missing=1; }
    done
    [ "$missing" -eq 0 ] || exit 1
    echo "$id.dll: $(grep -c '^fmi2' "$WORK/$id.dll.symbols") fmi2 functions exported, all 34 present"
    missing=0
    for f in $FUNCTIONS3; do
        grep -qx "$f" "$WORK/$id.dll.symbols" || { echo "$id.dll does not export $f" >&2; missing=1; }
    done
    [ "$missing" -eq 0 ] || exit 1
    echo "$id.dll: $(grep -c '^fmi3' "$WORK/$id.dll.symbols") fmi3 functions exported, all of the header present"
done

header "the Windows DLLs under wine: a C master, natively and with mingw-w64, to the bit"
MASTER=$WORK/master
mkdir -p "$MASTER"
for id in Acrobot BangBangLearner; do
    "$PY" -c 'import sys, zipfile; zipfile.ZipFile(sys.argv[1]).extractall(sys.argv[2])' \
        "$FMU_DIR/$id.fmu" "$MASTER/$id"
done
CFLAGS=(-std=c11 -Wall -Wextra -Werror -O2 -I"$ROOT/fmu/include")
for m in master master3; do
    gcc "${CFLAGS[@]}" -D_DEFAULT_SOURCE -o "$MASTER/$m" "$ROOT/fmu/tests/c/$m.c" -ldl -lm
    x86_64-w64-mingw32-gcc "${CFLAGS[@]}" -o "$MASTER/$m.exe" "$ROOT/fmu/tests/c/$m.c"
done
for id in Acrobot BangBangLearner; do
    "$PY" -c 'import sys, zipfile; zipfile.ZipFile(sys.argv[1]).extractall(sys.argv[2])' \
        "$FMU_DIR/fmi3/$id.fmu" "$MASTER/fmi3/$id"
done
# Wine 8 (Debian 12) lacks bcryptprimitives.dll, which Rust's std imports
# on Windows; a stand-in next to the master (not in the FMUs).
x86_64-w64-mingw32-gcc "${CFLAGS[@]}" -shared -o "$MASTER/bcryptprimitives.dll" \
    "$ROOT/fmu/tests/c/bcryptprimitives.c" -ladvapi32
export WINEPREFIX=${WINEPREFIX:-$TARGET_DIR/wine-prefix} WINEDEBUG=-all
# both NAME ARGS...: the master (BIN, default master; master3 for FMI 3.0)
# natively and under wine, outputs compared.
both() {
    local name=$1 bin=${BIN:-master} rc_linux=0 rc_windows=0
    shift
    (cd "$MASTER" && "./$bin" "$@") >"$MASTER/$name.linux" || rc_linux=$?
    (cd "$MASTER" && wine "./$bin.exe" "$@" 2>"$MASTER/$name.wine-stderr") | tr -d '\r' >"$MASTER/$name.windows" ||
        rc_windows=$?
    if ! cmp -s "$MASTER/$name.linux" "$MASTER/$name.windows" || [ "$rc_linux" != "$rc_windows" ]; then
        echo "$name: the Windows DLL under wine differs from the Linux binary (exit $rc_windows vs $rc_linux):" >&2
        diff "$MASTER/$name.linux" "$MASTER/$name.windows" >&2 || true
        cat "$MASTER/$name.wine-stderr" >&2
        exit 1
    fi
    echo "$name: $(wc -l <"$MASTER/$name.linux") lines, identical on both (exit $rc_linux); last: $(tail -n 1 "$MASTER/$name.linux")"
}
mintime() {
    cargo run --release -q -p mintime-host -- "$@"
}
# The plant's optimal schedule (m1 = m2 = 1.4) on the plant FMU: it ends on
# the target.
optimal=$(mintime solve --param m1=1.4 --param m2=1.4 --json |
    "$PY" -c 'import json, sys; print(" ".join(repr(x) for x in json.load(sys.stdin)["intervals"]))')
# shellcheck disable=SC2086 # one argument per interval
both optimal optimal Acrobot m1=1.4 m2=1.4 $optimal
"$PY" - "$MASTER/optimal.linux" <<'EOF'
import math, sys
x = {k: float.fromhex(v) for k, v in (l.split() for l in open(sys.argv[1]))}
error = max(abs(x["theta1"] - math.pi), abs(x["theta2"]), abs(x["dtheta1"]), abs(x["dtheta2"]))
print(f"optimal schedule on the plant FMU: |x(tf) - xf|_inf = {error:.1e}")
assert error < 1e-9, error
EOF
# Learning through both FMUs: the exact learner to convergence, its tf that
# of `mintime learn --learner exact`; the paper learner's first 30 trials.
both exact learn Acrobot BangBangLearner exact 10 m1=1.4 m2=1.4
reference=$(mintime learn --learner exact --json | "$PY" -c 'import json, sys; print(repr(json.load(sys.stdin)["learned_tf"]))')
"$PY" - "$MASTER/exact.linux" "$reference" <<'EOF'
import sys
last = open(sys.argv[1]).read().splitlines()[-1]
learned = float.fromhex(last.split("learned tf ")[1].split()[0])
print(f"exact learner through the FMUs: tf {learned!r}; mintime learn --learner exact: {sys.argv[2]}")
assert learned == float(sys.argv[2]), (learned, sys.argv[2])
EOF
both paper learn Acrobot BangBangLearner paper 30 m1=1.4 m2=1.4
# FMI 3.0 (tests/c/master3.c) on the same DLLs' fmi3 functions: stepping
# to the instants it prints what the FMI 2.0 master printed, to the bit; on
# a fixed grid (early return, event mode) it converges alike.
# shellcheck disable=SC2086 # one argument per interval
BIN=master3 both optimal3 optimal fmi3/Acrobot m1=1.4 m2=1.4 $optimal
BIN=master3 both exact3 learn fmi3/Acrobot fmi3/BangBangLearner exact 10 m1=1.4 m2=1.4
BIN=master3 both paper3 learn fmi3/Acrobot fmi3/BangBangLearner paper 30 m1=1.4 m2=1.4
for run in optimal exact paper; do
    cmp "$MASTER/$run.linux" "$MASTER/${run}3.linux" ||
        { echo "FMI 3.0 $run differs from FMI 2.0" >&2; diff "$MASTER/$run.linux" "$MASTER/${run}3.linux" >&2; exit 1; }
done
echo "FMI 3.0 master: optimal, exact and paper outputs identical to the FMI 2.0 master's"
BIN=master3 both grid3 learn fmi3/Acrobot fmi3/BangBangLearner exact 10 m1=1.4 m2=1.4 0.0618034
"$PY" - "$MASTER/grid3.linux" "$reference" <<'EOF'
import sys
last = open(sys.argv[1]).read().splitlines()[-1]
learned = float.fromhex(last.split("learned tf ")[1].split()[0])
ref = float(sys.argv[2])
print(f"FMI 3.0 on a 0.0618034 s grid (early return, event mode): tf {learned!r}, relative {learned / ref - 1:+.1e}")
assert "converged after 3 trials" in last and abs(learned / ref - 1) < 1e-12, last
EOF

# A model file's FMUs (models/two-mass-drive.toml, its plant J2 = 2.6):
# the Linux binary and the Windows DLL under wine compile the file from the
# resource location (a file: URI, FMI 2.0; a path, FMI 3.0) and learn as
# `mintime learn --model-file`, to the bit.
for id in TwoMassDrive TwoMassDriveLearner; do
    for v in "" fmi3/; do
        "$PY" -c 'import sys, zipfile; zipfile.ZipFile(sys.argv[1]).extractall(sys.argv[2])' \
            "$FMU_DIR/files/$v$id.fmu" "$MASTER/files/$v$id"
    done
done
both file learn files/TwoMassDrive files/TwoMassDriveLearner exact 10 J2=2.6
BIN=master3 both file3 learn files/fmi3/TwoMassDrive files/fmi3/TwoMassDriveLearner exact 10 J2=2.6
cmp "$MASTER/file.linux" "$MASTER/file3.linux"
file_reference=$(mintime learn --model-file models/two-mass-drive.toml --learner exact --json |
    "$PY" -c 'import json, sys; print(repr(json.load(sys.stdin)["learned_tf"]))')
"$PY" - "$MASTER/file.linux" "$file_reference" <<'EOF'
import sys
last = open(sys.argv[1]).read().splitlines()[-1]
learned = float.fromhex(last.split("learned tf ")[1].split()[0])
print(f"two-mass-drive from its file through the FMUs (FMI 2.0 and 3.0, Linux and wine): tf {learned!r}; "
      f"mintime learn --model-file: {sys.argv[2]}")
assert learned == float(sys.argv[2]), (learned, sys.argv[2])
EOF

header "fmpy validate"
for fmu in "$FMU_DIR"/*.fmu "$FMU_DIR"/fmi3/*.fmu "$FMU_DIR"/files/*.fmu "$FMU_DIR"/files/fmi3/*.fmu; do
    printf '%s: ' "${fmu#"$FMU_DIR"/}"
    "$PY" -m fmpy validate "$fmu"
done

header "fmpy simulate"
printf 'time,u\n0,3\n1,3\n1,-3\n2,-3\n2,3\n3,3\n' >"$WORK/input.csv"
"$PY" -m fmpy simulate "$FMU_DIR/Acrobot.fmu" --input-file "$WORK/input.csv" --stop-time 3 \
    --start-values m1 1.4 m2 1.4 --output-file "$WORK/acrobot.csv"
echo "Acrobot: $(($(wc -l <"$WORK/acrobot.csv") - 1)) rows; last: $(tail -n 1 "$WORK/acrobot.csv")"
"$PY" -m fmpy simulate "$FMU_DIR/BangBangLearner.fmu" --output-variables u tf next_tf status trial_done \
    --output-file "$WORK/learner.csv" 2>&1 | grep -v 'crosses the switching instant' || true
test -s "$WORK/learner.csv"
echo "BangBangLearner: $(($(wc -l <"$WORK/learner.csv") - 1)) rows; last: $(tail -n 1 "$WORK/learner.csv")"
"$PY" -m fmpy simulate "$FMU_DIR/fmi3/Acrobot.fmu" --input-file "$WORK/input.csv" --stop-time 3 \
    --start-values m1 1.4 m2 1.4 --output-file "$WORK/acrobot3.csv"
cmp "$WORK/acrobot.csv" "$WORK/acrobot3.csv"
echo "fmi3/Acrobot: the same $(($(wc -l <"$WORK/acrobot3.csv") - 1)) rows as the FMI 2.0 plant"

header "pytest fmu/python/tests"
"$PY" -m pytest -q -p no:cacheprovider fmu/python/tests

header "measured"
if [ -f "$FMU_DIR/test-report.jsonl" ]; then
    "$PY" - "$FMU_DIR/test-report.jsonl" <<'EOF'
import json, sys
for line in open(sys.argv[1]):
    r = json.loads(line)
    if r["test"] == "simulation":
        print("plant FMUs vs the core's simulation of the guess, max |diff|: "
              + ", ".join(f"{k} {v:.1e}" for k, v in r["max_abs_difference"].items()))
        continue
    if r["test"].startswith("fmi3-grid"):
        print(f"FMI 3.0 on a {r['grid']} s grid{' with event mode' if r['event_mode'] else ''}: tf {r['tf']!r}, "
              f"{r['relative']:+.1e} relative to stepping to the instants")
        continue
    if r["test"].startswith("fmi3-"):
        print(f"{r['test'][5:]:>5} learner, FMI 3.0: tf {r['fmi3_tf']!r} = FMI 2.0 {r['fmi2_tf']!r} "
              f"({r['trials']} trials, {r['fmi3_wall_time_s']:.1f} s vs {r['fmi2_wall_time_s']:.1f} s)")
        continue
    print(f"{r['test']:>5} learner: FMU tf {r['fmu_tf']!r} ({r['fmu_trials']} trials, {r['wall_time_s']:.1f} s) "
          f"vs {r['reference_tf']!r} ({r['reference_trials']} trials, {r['reference']}): |diff| = {r['difference']:.1e}")
EOF
fi
