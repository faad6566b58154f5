#!/usr/bin/env bash
# The firmware checks, self-contained (issue #5):
#
#   1. tools: qemu-system-arm, python3, the thumbv7em-none-eabihf target
#      (installed when missing; Debian, as root or with sudo);
#   2. fmt, clippy (-D warnings) and the release build of the firmware
#      workspace (firmware/, its own workspace, built into firmware/target);
#   3. the firmware's plant tested on the host (golden-host/tests);
#   4. the on-target selftest under QEMU (mps2-an386, -icount shift=0,
#      semihosting exit code), which also prints the golden vectors and the
#      benchmarks;
#   5. the golden vectors: the same f32 routines on the host
#      (golden-host) must print the same bits;
#   6. the UART link over QEMU's TCP serial socket: scripts/wire_client.py
#      (garbage, truncated, oversized, non-ASCII, malformed lines: nacked,
#      the board keeps serving; a whole trial), then `mintime learn --plant
#      tcp:127.0.0.1:PORT` for LINK_TRIALS trials against the same QEMU.
#
#   bash firmware/test.sh
#
# Environment: LINK_TRIALS (default 2), SKIP_LINK=1 (skip step 6),
# MINTIME (a built `mintime` binary; otherwise built with cargo --release
# at the repository root). Every QEMU run is under `timeout`.
set -euo pipefail

FW="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$FW/.." && pwd)"
TARGET=thumbv7em-none-eabihf
OUT="$FW/target/$TARGET/release"
LOGS="$FW/target/test-logs"
QEMU=(qemu-system-arm -machine mps2-an386 -cpu cortex-m4 -semihosting-config enable=on,target=native)

# `need CMD PACKAGE...` (install Debian packages when CMD is missing).
# shellcheck source=scripts/lib.sh
. "$ROOT/scripts/lib.sh"
header() { printf '\n==== firmware: %s ====\n' "$*"; }

# Firmware cargo: its own workspace and target directory.
fw_cargo() { (cd "$FW" && CARGO_TARGET_DIR="$FW/target" cargo "$@"); }

header "tools"
need qemu-system-arm qemu-system-arm
need python3 python3
need arm-none-eabi-size binutils-arm-none-eabi || echo "(no arm-none-eabi-size: sizes skipped)"
if ! command -v cargo >/dev/null 2>&1 && [ -f "$HOME/.cargo/env" ]; then
    # shellcheck disable=SC1091
    . "$HOME/.cargo/env"
fi
if command -v rustup >/dev/null 2>&1; then
    rustup target list --installed | grep -qx "$TARGET" || rustup target add "$TARGET"
fi
qemu-system-arm --version | head -1
mkdir -p "$LOGS"

header "fmt, clippy, build"
fw_cargo fmt --all --check
fw_cargo clippy --release --bins -- -D warnings
fw_cargo clippy --release -p mintime-golden -- -D warnings
HOST=$(rustc -vV | sed -n 's/^host: //p')
fw_cargo clippy --release -p mintime-golden -p mintime-golden-host --all-targets --target "$HOST" -- -D warnings
fw_cargo build --release --bins
if command -v arm-none-eabi-size >/dev/null 2>&1; then
    arm-none-eabi-size "$OUT/mintime-firmware" "$OUT/selftest"
fi

header "the firmware's plant on the host"
fw_cargo test --release -p mintime-golden-host --target "$HOST"

header "on-target selftest (QEMU mps2-an386)"
set +e
timeout 60 "${QEMU[@]}" -nographic -icount shift=0 -kernel "$OUT/selftest" \
    </dev/null >"$LOGS/selftest.txt" 2>&1
rc=$?
set -e
cat "$LOGS/selftest.txt"
if [ "$rc" -ne 0 ]; then
    echo "firmware/test.sh: the selftest failed (exit $rc; 124 = timeout)" >&2
    exit 1
fi
set +e
timeout 60 "${QEMU[@]}" -nographic -kernel "$OUT/panic_probe" </dev/null >"$LOGS/panic.txt" 2>&1
rc=$?
set -e
if [ "$rc" -ne 1 ] || ! grep -q "^firmware panic: " "$LOGS/panic.txt" || ! grep -q "panic probe" "$LOGS/panic.txt"; then
    echo "firmware/test.sh: a panic must exit QEMU with code 1 (got $rc):" >&2
    cat "$LOGS/panic.txt" >&2
    exit 1
fi
echo "ok a panic exits QEMU with code 1: $(tr "\n" " " <"$LOGS/panic.txt")"
# Instructions per SysTick count, from the selftest's calibration loop.
awk '
    /^bench calibration/ { split($3, a, "="); split($4, b, "="); ipc = a[2] / b[2] }
    /^bench run/ {
        for (i = 3; i <= NF; i++) { split($i, kv, "="); v[kv[1]] = kv[2] }
        printf "bench: run at period %s: %d ticks, %.0f instructions per control tick\n",
            v["period"], v["ticks"], v["systick"] * ipc / v["ticks"]
    }
    /^bench rk4x100/ { split($3, c, "="); printf "bench: one RK4 step of Acrobot<f32>: %.0f instructions\n", c[2] * ipc / 100 }
    /^bench sincosf/ { split($4, c, "="); printf "bench: one libm sincosf (f32): %.0f instructions\n", c[2] * ipc / 1000 }
    /^bench stack/ { print "bench: stack high-water marks (bytes): " $3 ", " $4 ", " $5 }
    /^bench statics/ { print "bench: statics (bytes of .data + .bss): " $2 }
' "$LOGS/selftest.txt"

header "golden vectors: target vs host"
grep '^golden ' "$LOGS/selftest.txt" >"$LOGS/golden-target.txt"
fw_cargo run --release --quiet -p mintime-golden-host --target "$HOST" >"$LOGS/golden-host.txt"
if ! diff -u "$LOGS/golden-host.txt" "$LOGS/golden-target.txt"; then
    echo "firmware/test.sh: the target's golden vectors differ from the host's" >&2
    exit 1
fi
[ "$(wc -l <"$LOGS/golden-target.txt")" -eq 3 ] || { echo "golden: expected 3 lines" >&2; exit 1; }
echo "golden vectors identical ($(wc -l <"$LOGS/golden-target.txt") lines)"

if [ "${SKIP_LINK:-0}" = 1 ]; then
    echo "link skipped (SKIP_LINK=1)"
    exit 0
fi

header "UART link over QEMU's TCP serial socket"
if [ -z "${MINTIME:-}" ]; then
    (cd "$ROOT" && cargo build --release --quiet -p mintime-host --bin mintime)
    MINTIME="${CARGO_TARGET_DIR:-$ROOT/target}/release/mintime"
fi
PORT=$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
timeout 300 "${QEMU[@]}" -display none -monitor none \
    -serial "tcp:127.0.0.1:$PORT,server=on,wait=on,nodelay=on" \
    -kernel "$OUT/mintime-firmware" </dev/null >"$LOGS/qemu-link.txt" 2>&1 &
QPID=$!
cleanup() { kill "$QPID" 2>/dev/null || true; wait "$QPID" 2>/dev/null || true; }
trap cleanup EXIT
timeout 60 python3 "$FW/scripts/wire_client.py" "$PORT" | tee "$LOGS/wire.txt"
[ "${PIPESTATUS[0]}" -eq 0 ] || { echo "firmware/test.sh: the wire client failed" >&2; exit 1; }
trials=${LINK_TRIALS:-2}
t0=$(date +%s.%N)
timeout 120 "$MINTIME" learn --plant "tcp:127.0.0.1:$PORT" --trials "$trials" | tee "$LOGS/learn.txt"
t1=$(date +%s.%N)
grep -q "link (tcp:127.0.0.1:$PORT).*$trials runs for $trials trials" "$LOGS/learn.txt" || {
    echo "firmware/test.sh: mintime learn did not run $trials trials over the link" >&2
    exit 1
}
python3 -c "print(f'bench: mintime learn over QEMU: {($t1 - $t0) / $trials:.2f} s wall per trial ($trials trials, host solve included)')"
if ! kill -0 "$QPID" 2>/dev/null; then
    echo "firmware/test.sh: QEMU exited during the link test:" >&2
    cat "$LOGS/qemu-link.txt" >&2
    exit 1
fi
cleanup
trap - EXIT

header "mintime learn --plant qemu (QEMU started and stopped by mintime) against --plant mock"
# The exact learner over the emulated board: the board's executor switches
# on 1 ms ticks (rounded up) and integrates an f32 plant, so the schedule can
# match the mock link's (exact switching, f64) only to about one tick, and
# the terminal error floors at what a tick of switching error leaves.
timeout 300 "$MINTIME" learn --plant "qemu:$OUT/mintime-firmware" --learner exact --trials 6 --json >"$LOGS/qemu-learn.json"
timeout 120 "$MINTIME" learn --plant mock --learner exact --json >"$LOGS/mock-learn.json"
python3 - "$LOGS/qemu-learn.json" "$LOGS/mock-learn.json" <<'PY'
import json, sys
q, m = (json.load(open(p)) for p in sys.argv[1:3])
a, b = q["intervals"], m["intervals"]
assert len(a) == len(b), (a, b)
diff = max(abs(x - y) for x, y in zip(a, b))
print(f"qemu vs mock: {len(a)} intervals, largest difference {diff:.2e} s (tick 1e-3 s); "
      f"learned tf {q['learned_tf']:.9f} vs {m['learned_tf']:.9f}; terminal error {q['terminal_error']:.2e}")
assert diff <= 1e-3, "intervals differ by more than one tick"
assert abs(q["learned_tf"] - m["learned_tf"]) <= 1e-3
assert q["terminal_error"] <= 5e-2, "terminal error above the tick floor"
PY
pgrep -f "mintime-firmware" >/dev/null && { echo "firmware/test.sh: QEMU left running by mintime" >&2; exit 1; }
header "all passed"
