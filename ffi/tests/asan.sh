#!/usr/bin/env bash
# The C ABI under AddressSanitizer: the Rust side (core and ffi, and std
# with -Zbuild-std) built with -Zsanitizer=address on nightly, the C and
# C++ programs with -fsanitize=address, run against the shared and the
# static library. Fails on any sanitizer report (AddressSanitizer,
# LeakSanitizer) and on any failing program.
#
#   bash ffi/tests/asan.sh
#
# Installs what it needs: the nightly toolchain (rustup, minimal profile;
# MINTIME_ASAN_TOOLCHAIN overrides the name) with its rust-src component,
# when missing. Builds into ${CARGO_TARGET_DIR:-target}/asan.
set -euo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")/../.."
repo=$PWD
start=$SECONDS

toolchain=${MINTIME_ASAN_TOOLCHAIN:-nightly}
if ! rustup run "$toolchain" rustc --version >/dev/null 2>&1; then
    echo "asan: installing the $toolchain toolchain"
    rustup toolchain install "$toolchain" --profile minimal
fi
if ! rustup component list --toolchain "$toolchain" --installed | grep -q '^rust-src'; then
    echo "asan: installing rust-src for $toolchain"
    rustup component add rust-src --toolchain "$toolchain"
fi
for tool in gcc g++; do
    command -v "$tool" >/dev/null || { echo "asan: $tool is needed" >&2; exit 1; }
done

host=$(rustup run "$toolchain" rustc -vV | sed -n 's/^host: //p')
target_dir=${CARGO_TARGET_DIR:-$repo/target}/asan
echo "asan: $(rustup run "$toolchain" rustc --version), target $host, into $target_dir"

# -Zbuild-std: the sanitizer is an ABI-relevant flag, so std is built with it.
RUSTFLAGS="-Zsanitizer=address -Cforce-frame-pointers=yes -Cdebuginfo=line-tables-only" \
    CARGO_TARGET_DIR="$target_dir" \
    cargo "+$toolchain" build --quiet -Zbuild-std --target "$host" -p mintime-ffi --release
built=$target_dir/$host/release

# The shared library as installed: the SONAME link beside it (see
# ffi/README.md, "Versions").
out=$target_dir/programs
rm -rf "$out"
mkdir -p "$out/lib"
soname=$(readelf -d "$built/libmintime.so" | sed -n 's/.*(SONAME).*\[\(.*\)\]/\1/p')
[ -n "$soname" ] || { echo "asan: libmintime.so has no SONAME" >&2; exit 1; }
cp "$built/libmintime.so" "$out/lib/$soname"
ln -s "$soname" "$out/lib/libmintime.so"
cp "$built/libmintime.a" "$out/lib/libmintime.a"

cflags=(-O1 -g -fno-omit-frame-pointer -fsanitize=address -Wall -Wextra -Werror -pedantic -Iffi/include)
shared=(-L"$out/lib" -lmintime -lm -lpthread -Wl,-rpath,"$out/lib")
static=("$out/lib/libmintime.a" -lgcc_s -lutil -lrt -lpthread -lm -ldl -lc)

build() { # name, link (shared|static), compiler, sources...
    local name=$1 link=$2 cc=$3
    shift 3
    local libs=("${shared[@]}")
    [ "$link" = static ] && libs=("${static[@]}")
    "$cc" "${cflags[@]}" "$@" -o "$out/$name-$link" "${libs[@]}"
}

build error_paths shared gcc -std=c11 ffi/tests/c/error_paths.c
build error_paths static gcc -std=c11 ffi/tests/c/error_paths.c
build double_integrator shared gcc -std=c11 ffi/examples/c/double_integrator.c
build double_integrator static gcc -std=c11 ffi/examples/c/double_integrator.c
build learn_acrobot shared gcc -std=c11 ffi/examples/c/learn_acrobot.c
build learn_acrobot static gcc -std=c11 ffi/examples/c/learn_acrobot.c
build learn_oscillator shared gcc -std=c11 ffi/examples/c/learn_oscillator.c
build learn_oscillator static gcc -std=c11 ffi/examples/c/learn_oscillator.c
build small_stack shared gcc -std=c11 ffi/tests/c/small_stack.c
build learn_acrobot_cpp shared g++ -std=c++17 -Iffi/examples/cpp ffi/examples/cpp/learn_acrobot.cpp

# The check itself: a caller that lies about a buffer's capacity makes the
# library write past it, inside the instrumented Rust code. That report
# must come, naming the Rust function, or the set-up detects nothing.
cat >"$out/canary.c" <<'C'
#include <stdlib.h>
#include "mintime.h"
int main(void) {
    const double dt[3] = {-0.25, 0.5, 0.25};
    const size_t counts[1] = {3};
    double *buf = malloc(2 * sizeof(double)); /* 2 doubles, said to be 3 */
    size_t len = 0;
    mintime_schedule *s = NULL;
    if (mintime_schedule_new(dt, counts, 1, &s) != MINTIME_STATUS_OK) return 2;
    mintime_schedule_signed(s, 0, buf, 3, &len);
    mintime_schedule_free(s);
    free(buf);
    return 0;
}
C
build canary shared gcc -std=c11 "$out/canary.c"
canary_rc=0
ASAN_OPTIONS=exitcode=99 "$out/canary-shared" >"$out/canary.log" 2>&1 || canary_rc=$?
if [ "$canary_rc" -ne 99 ] || ! grep -q "heap-buffer-overflow" "$out/canary.log" ||
    ! grep -q "mintime_schedule_signed" "$out/canary.log"; then
    echo "asan: the canary's overflow inside the library was not reported (exit $canary_rc):" >&2
    cat "$out/canary.log" >&2
    exit 1
fi
echo "asan: ok: the canary's overflow inside mintime_schedule_signed is reported"

export ASAN_OPTIONS="detect_leaks=1:halt_on_error=1:exitcode=99:strict_string_checks=1:check_initialization_order=1"
runs=0
failures=0
run() { # name, args...
    local exe=$1
    shift
    local log="$out/$exe.$runs.log"
    runs=$((runs + 1))
    local t0=$SECONDS rc=0
    "$out/$exe" "$@" >"$log" 2>&1 || rc=$?
    if [ "$rc" -ne 0 ] || grep -q "Sanitizer" "$log"; then
        failures=$((failures + 1))
        echo "asan: FAILED: $exe $* (exit $rc)"
        cat "$log"
    else
        echo "asan: ok: $exe $* ($((SECONDS - t0)) s): $(tail -n 1 "$log")"
    fi
}

run error_paths-shared
run error_paths-static
run double_integrator-shared
run double_integrator-static
run learn_acrobot-shared --plant builtin --learner exact --quiet
run learn_acrobot-static --plant rk4 --learner exact --quiet
run learn_acrobot-shared --plant builtin --learner paper --quiet
run learn_oscillator-shared --quiet
run learn_oscillator-static --differences --quiet
run small_stack-shared --stack 64
run learn_acrobot_cpp-shared

echo "asan: $((runs - failures)) passed, $failures failed ($((SECONDS - start)) s in all)"
[ "$failures" -eq 0 ]
