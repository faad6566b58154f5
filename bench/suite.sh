#!/usr/bin/env bash
# The cold-start suite (issue 13): acrobot, harmonic oscillator and planar
# double integrator cases, each solved from a cold guess with the default
# settings through the PMP-verified entry point (host/examples/suite.rs).
#   bench/suite.sh [--repeats N] [--json] [--only acrobot|oscillator|planar]
#                  [--fewer-swings-above-3] [--planar-guess-scale F]
# Plain mode prints a table; --json prints one JSON object on stdout.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
# shellcheck source=scripts/lib.sh
. scripts/lib.sh
# The toolchain and a C linker: all that building the host example needs.
setup_rust minimal >&2
cargo build --release -q -p mintime-host --example suite
exec cargo run --release -q -p mintime-host --example suite -- "$@"
