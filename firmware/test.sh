#!/usr/bin/env bash
# The firmware checks, self-contained (issue #5):
#
#   1. tools: qemu-system-arm, python3, the thumbv7em-none-eabihf target
#      (installed when missing; Debian, as root or with sudo);
#   2. fmt, clippy (-D warnings) and the release build of the firmware
#      workspace (firmware/, its own workspace, built into firmware/target);
#   3. the firmware's plant tested on the host (golden-host/tests);
#   4. the on-target selftest under QEMU (mps2-an386, -icount shift=6:
#      one instruction per 64 ns of guest time; semihosting exit code): a
#      real-time trial on the timers with 0 missed deadlines, the switching
#      error, at most 5,000 guest instructions in one 1 ms tick; it also
#      prints the golden vectors and the benchmarks;
#   5. the golden vectors: the same f32 routines on the host
#      (golden-host) must print the same bits;
#   6. the UART link over QEMU's TCP serial socket: scripts/wire_client.py
#      (garbage, truncated, oversized, non-ASCII, malformed lines: nacked,
#      the board keeps serving; a whole trial; the same trial with garbage
#      sent while it runs: identical samples), then `mintime learn --plant
#      tcp:127.0.0.1:PORT` for LINK_TRIALS trials against the same QEMU;
#   7. `mintime learn --plant qemu --learner exact`: converged in at most 10
#      trials, board-measured terminal error <= 1e-4, learned tf within
#      1e-5 s of the f64 plant's optimum, 0 missed deadlines; the same for
#      a model file's plant (`--model-file models/van-der-pol.toml`, sent
#      to the board compiled; terminal error <= 1e-5); then a real-time
#      (sleep=on) trial lasting tf of wall time.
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
QEMU=(qemu-system-arm -machine mps2-an386 -cpu cortex-m4 -semihosting-config enable=on,target=native -icount shift=6,sleep=off)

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
    # Goals: flash (text + data) <= 192 KiB, static RAM (data + bss) <=
    # 96 KiB (issue #11); the 4096-sample buffer is 4096 x 4 f32. Flash
    # was 128 KiB for the acrobot-only image (116,944 bytes); the image
    # that runs a model file's compiled model (issue #22: the tape
    # evaluator at 1 to 4 states, libm's f32 functions, postcard and the
    # model frames) takes 170,332 (firmware/README.md).
    arm-none-eabi-size "$OUT/mintime-firmware" | awk 'NR == 2 {
        printf "sizes: flash %d bytes (text %d + data %d), static RAM %d bytes (data + bss), of which the sample buffer 65536\n",
            $1 + $2, $1, $2, $2 + $3
        if ($1 + $2 > 196608 || $2 + $3 > 98304) { print "firmware/test.sh: size goals exceeded" > "/dev/stderr"; exit 1 }
    }'
fi

header "the firmware's plant on the host"
fw_cargo test --release -p mintime-golden-host --target "$HOST"

header "on-target selftest (QEMU mps2-an386)"
set +e
timeout 120 "${QEMU[@]}" -nographic -kernel "$OUT/selftest" \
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
grep '^bench \|^goal ' "$LOGS/selftest.txt" || true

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

header "mintime learn --plant qemu --learner exact (QEMU started and stopped by mintime)"
timeout 300 "$MINTIME" learn --plant "qemu:$OUT/mintime-firmware" --learner exact --trials 10 --json >"$LOGS/qemu-learn.json"
python3 - "$LOGS/qemu-learn.json" <<'PY'
import json, sys
q = json.load(open(sys.argv[1]))
b = q["board"]
print(f"qemu exact learner: converged={q['converged']} after {q['trials']} trials; terminal error (1-norm) "
      f"{q['terminal_error_l1']:.3e}; learned tf {q['learned_tf']:.9f} vs f64 optimum {q['true_tf']:.9f}; "
      f"board: {b['deadline_misses']} missed deadlines, switching error {b['max_switch_error_s']:.3e} s, "
      f"{b['tick_instructions_max']} instructions in the busiest 1 ms tick")
if not (q["converged"] and q["trials"] <= 10):
    # What each trial did, for the log: the schedule, the board's timing.
    for h, t in zip(q["history"], b["trials"]):
        print(f"  trial {h['trial']}: tf {h['tf']:.9f} s, {h['intervals']} intervals, terminal error "
              f"{h['terminal_error']:.3e}, fit {h.get('fit_test')}, held {h.get('held')}; board {t}")
    print(f"  failed trials {q['failed_trials']}, warnings {q['warnings']}")
assert q["converged"] and q["trials"] <= 10, "not converged in 10 trials"
assert q["terminal_error_l1"] <= 1e-4, "terminal error (1-norm) above 1e-4"
assert abs(q["learned_tf"] - q["true_tf"]) <= 1e-5, "learned tf more than 1e-5 s from the optimum"
assert b["deadline_misses"] == 0, "missed deadlines"
assert b["tick_instructions_max"] <= 5000, "tick budget exceeded"
PY
header "a model file's plant on the board: mintime learn --plant qemu --model-file models/van-der-pol.toml"
# The compiled model goes to the board in the session's set-up frames
# (ModelBegin, ModelChunk, ModelEnd: protocol 3); the board runs it in f32
# on the same real-time tasks.
t0=$(date +%s.%N)
timeout 120 "$MINTIME" learn --plant "qemu:$OUT/mintime-firmware" --model-file "$ROOT/models/van-der-pol.toml" \
    --learner exact --trials 10 --json >"$LOGS/qemu-van-der-pol.json"
t1=$(date +%s.%N)
python3 - "$LOGS/qemu-van-der-pol.json" "$t0" "$t1" <<'PY'
import json, sys
q = json.load(open(sys.argv[1])); wall = float(sys.argv[3]) - float(sys.argv[2])
b = q["board"]
print(f"qemu van-der-pol (model file), exact learner: converged={q['converged']} after {q['trials']} trials; "
      f"terminal error (1-norm) {q['terminal_error_l1']:.3e}; learned tf {q['learned_tf']:.9f} vs f64 optimum "
      f"{q['true_tf']:.9f}; board: {b['deadline_misses']} missed deadlines, switching error "
      f"{b['max_switch_error_s']:.3e} s, {b['tick_instructions_max']} instructions in the busiest 1 ms tick; {wall:.1f} s")
assert q["model"] == "van-der-pol"
assert q["converged"] and q["trials"] <= 10, "not converged in 10 trials"
assert q["terminal_error_l1"] <= 1e-5, "terminal error (1-norm) above 1e-5"
assert abs(q["learned_tf"] - q["true_tf"]) <= 1e-5, "learned tf more than 1e-5 s from the optimum"
assert b["deadline_misses"] == 0, "missed deadlines"
assert b["tick_instructions_max"] <= 5000, "tick budget exceeded"
PY
header "one real-time trial (sleep=on): it lasts tf of wall time"
# Guest time tracks the wall clock here, so QEMU delivers a timer interrupt
# when the host's own timer wakes it (tens of microseconds late): the
# switching error and any missed deadline this reports are the emulator's,
# not the board's (the fast mode above is the exact measurement).
t0=$(date +%s.%N)
timeout 120 "$MINTIME" learn --plant "qemu-realtime:$OUT/mintime-firmware" --learner exact --trials 1 --json >"$LOGS/qemu-realtime.json"
t1=$(date +%s.%N)
python3 - "$LOGS/qemu-realtime.json" "$t0" "$t1" <<'PY'
import json, sys
q = json.load(open(sys.argv[1])); wall = float(sys.argv[3]) - float(sys.argv[2])
tf = q["history"][0]["tf"]
b = q["board"]
print(f"real-time trial: tf {tf:.3f} s of guest time, {wall:.2f} s of wall time for the whole run; "
      f"{b['deadline_misses']} missed deadlines, switching error {b['max_switch_error_s']:.2e} s (QEMU sleep=on)")
assert wall >= tf, "a real-time trial must last tf of wall time"
assert q["trials"] == 1
PY
pgrep -f "mintime-firmware" >/dev/null && { echo "firmware/test.sh: QEMU left running by mintime" >&2; exit 1; }

header "a killed mintime takes QEMU with it; the image is found from any directory"
# No image argument and another working directory: mintime finds the image
# beside its own workspace. SIGKILL leaves no handler to run: QEMU's death
# signal (PR_SET_PDEATHSIG) ends it. SIGTERM: the handler says where the
# state is, and QEMU goes too.
alive() { [ -e "/proc/$1" ] && ! grep -q '^State:.*Z' "/proc/$1/status" 2>/dev/null; }
for sig in KILL TERM; do
    state="$LOGS/killed-$sig.json"
    rm -f "$state"
    (cd / && exec "$MINTIME" learn --plant qemu --trials 50 --state "$state") \
        >"$LOGS/killed-$sig.txt" 2>&1 &
    MPID=$!
    for _ in $(seq 600); do
        [ -s "$state" ] && grep -q '"trial": [1-9]' "$state" && break
        sleep 0.1
    done
    QEMU_PID=$(pgrep -P "$MPID" qemu-system-arm || true)
    [ -n "$QEMU_PID" ] || { echo "firmware/test.sh: no QEMU under mintime ($sig)" >&2; cat "$LOGS/killed-$sig.txt" >&2; exit 1; }
    kill -"$sig" "$MPID"
    wait "$MPID" 2>/dev/null || true
    for _ in $(seq 50); do alive "$QEMU_PID" || break; sleep 0.1; done
    if alive "$QEMU_PID"; then
        echo "firmware/test.sh: QEMU $QEMU_PID outlived mintime killed with SIG$sig" >&2
        kill "$QEMU_PID"; exit 1
    fi
    if [ "$sig" = TERM ]; then
        grep -q "interrupted by SIGTERM; state saved to $state (trials recorded: [0-9]*)" "$LOGS/killed-$sig.txt" || {
            echo "firmware/test.sh: no interruption message after SIGTERM" >&2; cat "$LOGS/killed-$sig.txt" >&2; exit 1; }
    fi
    echo "SIG$sig: QEMU $QEMU_PID ended with mintime"
done
header "all passed"
