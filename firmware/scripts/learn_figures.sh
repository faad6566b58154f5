#!/usr/bin/env bash
# The README's figures of learning over QEMU (firmware/README.md, "Learning
# over QEMU"): both learners with `mintime learn --plant qemu --json`, fast
# mode. The exact learner takes seconds, the paper learner about 10 minutes.
#
#   bash firmware/scripts/learn_figures.sh [RUNS]   # RUNS exact-learner runs (default 4)
#
# Needs the firmware image and the mintime binary (firmware/test.sh builds
# both); MINTIME overrides the binary.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
IMAGE="$ROOT/firmware/target/thumbv7em-none-eabihf/release/mintime-firmware"
MINTIME="${MINTIME:-${CARGO_TARGET_DIR:-$ROOT/target}/release/mintime}"
OUT="$(mktemp -d)"
trap 'rm -rf "$OUT"' EXIT
runs=${1:-4}
for i in $(seq 1 "$runs"); do
    "$MINTIME" learn --plant "qemu:$IMAGE" --learner exact --trials 10 --json >"$OUT/exact-$i.json"
done
"$MINTIME" learn --plant "qemu:$IMAGE" --learner paper --trials 3000 --json >"$OUT/paper.json"
python3 - "$OUT" "$runs" <<'PY'
import json, sys
out, runs = sys.argv[1], int(sys.argv[2])
rows = [("exact", [json.load(open(f"{out}/exact-{i}.json")) for i in range(1, runs + 1)]),
        ("paper", [json.load(open(f"{out}/paper.json"))])]
print("| learner | runs | converged | trials | terminal error (1-norm) | learned tf (s) | true tf (s) | "
      "missed deadlines | switching error (s) | busiest tick (instructions) | wall time (s) |")
print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
for name, qs in rows:
    print(f"| {name} | {len(qs)} | {all(q['converged'] for q in qs)} | "
          f"{min(q['trials'] for q in qs)}–{max(q['trials'] for q in qs)} | "
          f"{min(q['terminal_error_l1'] for q in qs):.1e} to {max(q['terminal_error_l1'] for q in qs):.1e} | "
          f"{min(q['learned_tf'] for q in qs):.7f} to {max(q['learned_tf'] for q in qs):.7f} | {qs[0]['true_tf']:.7f} | "
          f"{sum(q['board']['deadline_misses'] for q in qs)} | "
          f"{max(q['board']['max_switch_error_s'] for q in qs):.1e} | "
          f"{max(q['board']['tick_instructions_max'] for q in qs)} | "
          f"{sum(q['wall_time_s'] for q in qs) / len(qs):.0f} per run |")
PY
