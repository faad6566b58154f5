#!/usr/bin/env bash
# The main job: the paper's learning experiment (eq. 12, Table 1): nominal
# model, plant with both masses 40 % heavier, the 13-interval guess, the
# paper's gains. Extra arguments go to `mintime learn` (e.g. --learner exact,
# --noise 1e-4, --state learn.json, --json).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
# shellcheck source=scripts/lib.sh
. scripts/lib.sh
# Learning needs the toolchain and a linker only: no cross target, no
# libclang (that is the FMU crate's), no QEMU (unless --plant qemu).
setup_rust minimal >&2
exec cargo run --release -q -p mintime-host -- learn "$@"
