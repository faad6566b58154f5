#!/usr/bin/env bash
# The FMU checks, self-contained: sets up what they need, builds and packs
# a plant and a learner FMU for every registry model (Acrobot.fmu,
# AcrobotLearner.fmu, CartPole.fmu, ..., and BangBangLearner.fmu), checks
# the exported symbols of both binaries with `nm -D`, runs `fmpy validate`
# on every FMU and `fmpy simulate` on the acrobot's, and the pytest suite in
# fmu/python/tests (learning loops against the reference, every model's
# plant against the core's simulation, FMU state, reset, several
# instances, illegal calls, bad parameters).
#
#   bash fmu/test.sh
#
# Environment: CARGO_TARGET_DIR (honoured; the FMUs go to
# <target dir>/fmu unless FMU_DIR is set), MINTIME_REFERENCE=example (compare
# with fmu/examples/reference.rs even when `mintime learn` exists).
# Runs as root on a fresh Debian machine (installs libclang-dev for bindgen,
# python3-venv if venv is missing); the Python packages are pinned in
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
done

header "fmpy validate"
for fmu in "$FMU_DIR"/*.fmu; do
    printf '%s: ' "$(basename "$fmu" .fmu)"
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
    print(f"{r['test']:>5} learner: FMU tf {r['fmu_tf']!r} ({r['fmu_trials']} trials, {r['wall_time_s']:.1f} s) "
          f"vs {r['reference_tf']!r} ({r['reference_trials']} trials, {r['reference']}): |diff| = {r['difference']:.1e}")
EOF
fi
