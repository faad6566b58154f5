#!/usr/bin/env bash
# The main job: the paper's acrobot (actual plant, m1 = m2 = 1.4) from the
# paper's initial guess, checked against Pontryagin. Extra arguments go to
# `mintime solve` (e.g. --json, --gains paper).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
exec cargo run --release -q -p mintime-host -- solve --param m1=1.4 --param m2=1.4 "$@"
