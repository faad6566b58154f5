#!/usr/bin/env bash
# mintime against CasADi + IPOPT, side by side in one run (issue 8).
#   bench/compare.sh [--repeats N] [--json]
# Creates the Python virtual environment (.venv-bench) when missing.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
# shellcheck source=scripts/lib.sh
. scripts/lib.sh
setup_rust >&2
setup_build_deps >&2
need python3 python3 python3-venv
if [ ! -x .venv-bench/bin/python ]; then
    python3 -m venv .venv-bench
    .venv-bench/bin/pip install -q -r bench/requirements.txt
fi
cargo build --release -q -p mintime-host --example bench
exec .venv-bench/bin/python bench/compare.py "$@"
