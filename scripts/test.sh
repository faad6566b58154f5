#!/usr/bin/env bash
# Every test of the repository, in order; stops at the first failure.
#
#   scripts/test.sh              # all sections
#   scripts/test.sh clippy test  # only these sections, in the order given
#
# Runs on a fresh Debian machine as root (CI: `bash .ci/run`, CI=true, no
# stdin): missing tools are installed first.
#
# Adding a section: write a function `section_NAME` below and add NAME to
# SECTIONS. Sections run from the repository root; `need CMD PACKAGE...`
# installs Debian packages when CMD is missing.
set -euo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")/.."

SECTIONS=(fmt clippy test no_std doc figures)

# shellcheck source=scripts/lib.sh
. scripts/lib.sh

# --- sections ----------------------------------------------------------------

section_fmt() {
    cargo fmt --all --check
}

section_clippy() {
    cargo clippy --workspace --all-targets -- -D warnings
}

# Release: the solver tests are slow in debug.
section_test() {
    cargo test --workspace --release
}

# The core and the board crate on the Cortex-M4F target (no_std, no alloc).
section_no_std() {
    cargo build -p mintime-core -p mintime-board --target thumbv7em-none-eabihf --release
}

section_doc() {
    RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps
}

# The README's measured tables that hold no timings (noise, models) are
# measured again and must match (the README's command examples are checked
# by host/tests/readme.rs in the test section).
section_figures() {
    local copy
    copy=$(mktemp)
    cp README.md "$copy"
    bash scripts/figures.sh --only noise,models,files --write "$copy"
    if ! diff <(grep -v '^\*`scripts/figures.sh' README.md) <(grep -v '^\*`scripts/figures.sh' "$copy"); then
        echo "test.sh: README's noise, models or files table differs from a new measurement: bash scripts/figures.sh --only noise,models,files --write README.md" >&2
        rm -f "$copy"
        return 1
    fi
    rm -f "$copy"
}

# --- main ----------------------------------------------------------------------

main() {
    local chosen=("$@")
    [ ${#chosen[@]} -gt 0 ] || chosen=("${SECTIONS[@]}")
    for name in "${chosen[@]}"; do
        if ! declare -F "section_$name" >/dev/null; then
            echo "test.sh: unknown section '$name' (known: ${SECTIONS[*]})" >&2
            exit 2
        fi
    done
    setup_rust
    setup_build_deps
    local start=$SECONDS
    for name in "${chosen[@]}"; do
        header "$name"
        local t0=$SECONDS
        "section_$name"
        echo "---- $name: ok ($((SECONDS - t0)) s)"
    done
    header "all passed: ${chosen[*]} ($((SECONDS - start)) s)"
}

# --- ffi: the C ABI (mintime-ffi, issue #6) ----------------------------------
# Appended as one block by the ffi work; it adds the section `ffi` to the end
# of SECTIONS. The header diff against the pinned cbindgen, then the Rust
# tests of the ABI and the C/C++ programs (gcc/g++ -Wall -Wextra -Werror,
# shared and static library, pkg-config, valgrind) in ffi/tests/.
section_ffi() {
    need gcc gcc libc6-dev
    need g++ g++
    need pkg-config pkg-config
    need valgrind valgrind
    bash ffi/tests/check_header.sh
    cargo test -p mintime-ffi --release -- --include-ignored
}
SECTIONS+=(ffi)
# --- end ffi -------------------------------------------------------------------

# The C and C++ programs against the library built with AddressSanitizer
# (nightly, -Zsanitizer=address, std rebuilt; issue 14): any report fails.
section_asan() {
    bash ffi/tests/asan.sh
}
SECTIONS+=(asan)

# Every cargo-fuzz target briefly from its committed corpus, and the
# reproducers of fuzz/artifacts-found (nightly; fuzz/README.md; long runs:
# scripts/fuzz.sh --runs N).
section_fuzz() {
    bash scripts/fuzz.sh --smoke
}
SECTIONS+=(fuzz)

# The fast unit tests of core and board under Miri (nightly).
section_miri() {
    bash scripts/miri.sh
}
SECTIONS+=(miri)

# The FMUs (issue #7): build and pack, nm -D, fmpy validate and simulate, and
# the pytest suite in a virtual environment it creates (fmu/test.sh).
section_fmu() {
    bash fmu/test.sh
}
SECTIONS+=(fmu)

# The firmware (issue #5): its own workspace for thumbv7em-none-eabihf; fmt
# and clippy, the on-target selftest under QEMU (mps2-an386, semihosting
# exit codes), the golden vectors host against target, and the host learning
# over QEMU's UART on a loopback TCP socket (firmware/test.sh).
section_firmware() {
    bash firmware/test.sh
}
SECTIONS+=(firmware)

main "$@"
