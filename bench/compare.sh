#!/usr/bin/env bash
# mintime against CasADi (IPOPT, fatrop; with and without JIT), side by side
# in one run (issues 8 and 13).
#   bench/compare.sh [--repeats N] [--json] [--n400] [casadi_acrobot.py options]
# Creates the Python virtual environment (.venv-bench) when missing.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
# shellcheck source=scripts/lib.sh
. scripts/lib.sh
setup_rust >&2
setup_build_deps >&2
need python3 python3 python3-venv
# CasADi's JIT rows compile the generated NLP functions with the system gcc.
need gcc gcc libc6-dev
if [ ! -x .venv-bench/bin/python ]; then
    python3 -m venv .venv-bench >&2
    .venv-bench/bin/pip install -q -r bench/requirements.txt >&2
fi
cargo build --release -q -p mintime-host --example bench >&2
exec .venv-bench/bin/python bench/compare.py "$@"
