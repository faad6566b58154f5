#!/usr/bin/env bash
# The cargo-fuzz targets of fuzz/ (see fuzz/README.md): sets itself up
# (nightly toolchain, cargo-fuzz, libclang for the FMU crate), builds every
# target, runs each, and prints per target the executions and crashes.
# Exits non-zero if any target crashed (or failed to run).
#
#   scripts/fuzz.sh --smoke                 # each target ~12 s, and --found (CI)
#   scripts/fuzz.sh --seconds 3600 frame    # long run of one target
#   scripts/fuzz.sh --runs 10000000         # until 10^7 executions each
#   scripts/fuzz.sh --found                 # re-run the committed reproducers
#   scripts/fuzz.sh --build                 # only build
#
# Targets (default: all): frame service cli_parsers ffi_calls fmi_calls
# fmi3_calls model_file.
#
# Environment:
#   MINTIME_FUZZ_TARGET_DIR  cargo target dir (default: fuzz/target)
#   MINTIME_TOOLS            where cargo-fuzz is installed
#                            (default: ~/.cache/mintime/tools)
#   FUZZ_TIMEOUT             seconds one input may take (default 20)
#   FUZZ_RSS_MB              memory limit of a run (default 2560)
#   FUZZ_ARGS                extra libFuzzer arguments
#
# New corpus entries go to fuzz/corpus-run/TARGET (not committed); the
# committed seeds in fuzz/corpus/TARGET are read only. A crash is written
# to fuzz/artifacts/TARGET/ (not committed): minimise it with
#   cargo +nightly fuzz tmin --fuzz-dir fuzz TARGET FILE
# and commit the reproducer under fuzz/artifacts-found/TARGET/.
set -euo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")/.."
repo=$PWD

# shellcheck source=scripts/lib.sh
. scripts/lib.sh

ALL_TARGETS=(frame service cli_parsers ffi_calls fmi_calls fmi3_calls model_file)
CARGO_FUZZ_VERSION=0.13.2
TOOLS=${MINTIME_TOOLS:-$HOME/.cache/mintime/tools}
export CARGO_TARGET_DIR=${MINTIME_FUZZ_TARGET_DIR:-$repo/fuzz/target}
TRIPLE=x86_64-unknown-linux-gnu

usage() {
    sed -n '2,/^set -euo/p' "${BASH_SOURCE[0]}" | sed '$d' | sed 's/^# \{0,1\}//'
    exit 2
}

mode=seconds
amount=25
targets=()
while [ $# -gt 0 ]; do
    case $1 in
        --smoke) mode=seconds; amount=12; smoke=1 ;;
        --seconds) mode=seconds; amount=${2:?--seconds needs a number}; shift ;;
        --runs) mode=runs; amount=${2:?--runs needs a number}; shift ;;
        --found) mode=found ;;
        --build) mode=build ;;
        -h|--help) usage ;;
        -*) echo "fuzz.sh: unknown option $1" >&2; usage ;;
        *) targets+=("$1") ;;
    esac
    shift
done
[ ${#targets[@]} -gt 0 ] || targets=("${ALL_TARGETS[@]}")
for t in "${targets[@]}"; do
    case " ${ALL_TARGETS[*]} " in
        *" $t "*) ;;
        *) echo "fuzz.sh: unknown target '$t' (known: ${ALL_TARGETS[*]})" >&2; exit 2 ;;
    esac
done

setup() {
    header "setup: nightly toolchain, cargo-fuzz"
    need cc gcc libc6-dev
    if ! command -v rustup >/dev/null 2>&1 && [ -f "$HOME/.cargo/env" ]; then
        # shellcheck disable=SC1091
        . "$HOME/.cargo/env"
    fi
    command -v rustup >/dev/null 2>&1 || setup_rust
    if ! rustup run nightly rustc --version >/dev/null 2>&1; then
        rustup toolchain install nightly --profile minimal
    fi
    rustup run nightly rustc --version
    local bin=$TOOLS/cargo-fuzz/bin
    if ! "$bin/cargo-fuzz" --version 2>/dev/null | grep -q "$CARGO_FUZZ_VERSION"; then
        # Its own target dir: never the one of a build in progress.
        CARGO_TARGET_DIR=$TOOLS/build cargo install --locked cargo-fuzz \
            --version "$CARGO_FUZZ_VERSION" --root "$TOOLS/cargo-fuzz"
    fi
    export PATH=$bin:$PATH
    cargo-fuzz --version
    # The FMU crate runs bindgen at build time.
    setup_build_deps
}

build() {
    header "build: ${ALL_TARGETS[*]} (target dir $CARGO_TARGET_DIR)"
    local start=$SECONDS
    # Release with debug assertions and overflow checks (fuzz/Cargo.toml),
    # AddressSanitizer, libFuzzer's coverage instrumentation.
    cargo +nightly fuzz build --fuzz-dir fuzz
    echo "built in $((SECONDS - start)) s"
}

binary() {
    echo "$CARGO_TARGET_DIR/$TRIPLE/release/$1"
}

# failures DIR: how many crash, timeout, out-of-memory and leak reports
# libFuzzer wrote there (slow-unit reports are not failures).
failures() {
    find "$1" -maxdepth 1 -type f \( -name 'crash-*' -o -name 'timeout-*' \
        -o -name 'oom-*' -o -name 'leak-*' \) | wc -l
}

# run TARGET: one libFuzzer run; appends a line to the summary.
summary=()
failed=0
run() {
    local t=$1
    local bin
    bin=$(binary "$t")
    local run_dir=fuzz/corpus-run/$t seeds=fuzz/corpus/$t art=fuzz/artifacts/$t
    mkdir -p "$run_dir" "$seeds" "$art"
    local log=fuzz/artifacts/$t.log
    local limit
    if [ "$mode" = runs ]; then
        limit=(-runs="$amount")
    else
        limit=(-max_total_time="$amount")
    fi
    local extra=()
    [ "$t" = frame ] && extra+=(-max_len=4200)
    # Model files: the format's words, and room for files past the seeds.
    [ "$t" = model_file ] && extra+=(-dict=fuzz/model_file.dict -max_len=16384)
    # shellcheck disable=SC2206
    extra+=(${FUZZ_ARGS:-})
    header "fuzz: $t (${limit[*]})"
    local before
    before=$(failures "$art")
    local start=$SECONDS rc=0
    "$bin" "$run_dir" "$seeds" "${limit[@]}" \
        -timeout="${FUZZ_TIMEOUT:-20}" -rss_limit_mb="${FUZZ_RSS_MB:-2560}" \
        -artifact_prefix="$art/" -print_final_stats=1 "${extra[@]}" \
        >"$log" 2>&1 || rc=$?
    local secs=$((SECONDS - start))
    local execs
    execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
    if [ -z "$execs" ]; then
        # libFuzzer stopped at a crash before its final stats: its last
        # status line has the count.
        execs=$(grep -o '^#[0-9]*' "$log" | tail -1 | tr -d '#')
    fi
    execs=${execs:-0}
    local after
    after=$(failures "$art")
    local crashes=$((after - before))
    local rate=0
    [ "$secs" -gt 0 ] && rate=$((execs / secs))
    tail -n 25 "$log" | grep -E 'ERROR|panicked|SUMMARY|Test unit written|stat::' || true
    if [ "$rc" -ne 0 ] && [ "$crashes" -eq 0 ]; then
        crashes=1
        echo "$t: libFuzzer exited with $rc (see $log)"
    fi
    [ "$crashes" -eq 0 ] || failed=1
    summary+=("$(printf '%-12s %12s execs %7s s %9s/s %3s crashes' "$t" "$execs" "$secs" "$rate" "$crashes")")
}

# found TARGET: runs the committed reproducers (they must not crash once
# their defect is fixed).
found() {
    local t=$1 dir=fuzz/artifacts-found/$1
    [ -d "$dir" ] || { summary+=("$(printf '%-12s no reproducers' "$t")"); return 0; }
    local n=0 bad=0 f
    for f in "$dir"/*; do
        [ -f "$f" ] || continue
        case $f in *.md|*.txt) continue ;; esac
        n=$((n + 1))
        # The targets' bounds on known slow inputs are lifted here.
        if ! MINTIME_FUZZ_RAW_STATES=1 "$(binary "$t")" -timeout="${FUZZ_TIMEOUT:-20}" -rss_limit_mb="${FUZZ_RSS_MB:-2560}" \
            "$f" >"fuzz/artifacts/$t.found.log" 2>&1; then
            bad=$((bad + 1))
            echo "$t: $f still fails (fuzz/artifacts/$t.found.log)"
        fi
    done
    [ "$bad" -eq 0 ] || failed=1
    summary+=("$(printf '%-12s %3s reproducers, %3s still failing' "$t" "$n" "$bad")")
}

setup
build
[ "$mode" = build ] && exit 0
mkdir -p fuzz/artifacts
total=$SECONDS
for t in "${targets[@]}"; do
    if [ "$mode" = found ]; then
        found "$t"
    else
        run "$t"
        # The smoke run (CI) also keeps every fixed defect fixed.
        if [ "${smoke:-0}" = 1 ]; then
            found "$t"
        fi
    fi
done
header "fuzz summary ($(date -u +%F), $(nproc) cores, $((SECONDS - total)) s)"
printf '%s\n' "${summary[@]}"
exit "$failed"
