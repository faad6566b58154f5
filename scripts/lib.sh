# Shared by the scripts: `need` (Debian packages on demand), `setup_rust`
# (toolchain, components, the Cortex-M4F target) and `header`.
# Sourced from the repository root.

export CARGO_TERM_COLOR="${CARGO_TERM_COLOR:-never}"
export DEBIAN_FRONTEND=noninteractive

header() {
    printf '\n==== %s ====\n' "$*"
}

apt_updated=0
# apt_install PACKAGE...: apt-get install (after one apt-get update).
apt_install() {
    if ! command -v apt-get >/dev/null 2>&1; then
        echo "missing, and no apt-get to install them: $*" >&2
        return 1
    fi
    local sudo=()
    [ "$(id -u)" -eq 0 ] || sudo=(sudo)
    if [ "$apt_updated" -eq 0 ]; then
        "${sudo[@]}" apt-get update -qq
        apt_updated=1
    fi
    "${sudo[@]}" apt-get install -y -qq --no-install-recommends "$@"
}

# need CMD PACKAGE...: installs the packages unless CMD exists.
need() {
    local cmd=$1
    shift
    command -v "$cmd" >/dev/null 2>&1 || apt_install "$@"
}

# The Rust toolchain, its components and the microcontroller target;
# `setup_rust minimal`: the toolchain and a C linker only (what building
# and running the host binary needs).
setup_rust() {
    local what=${1:-all}
    header "setup: Rust toolchain"
    need cc gcc libc6-dev
    if ! command -v cargo >/dev/null 2>&1 && [ -f "$HOME/.cargo/env" ]; then
        # shellcheck disable=SC1091
        . "$HOME/.cargo/env"
    fi
    if ! command -v cargo >/dev/null 2>&1; then
        need curl curl ca-certificates
        curl --proto '=https' --tlsv1.2 -sSf https://sh.rustup.rs |
            sh -s -- -y --profile minimal --no-modify-path
        # shellcheck disable=SC1091
        . "$HOME/.cargo/env"
    fi
    if [ "$what" != minimal ] && command -v rustup >/dev/null 2>&1; then
        local installed
        installed=$(rustup component list --installed)
        for component in rustfmt clippy; do
            grep -q "^$component" <<<"$installed" || rustup component add "$component"
        done
        rustup target list --installed | grep -qx thumbv7em-none-eabihf ||
            rustup target add thumbv7em-none-eabihf
    fi
    cargo --version
}


# need_pkg PACKAGE...: installs the Debian packages that are not installed.
need_pkg() {
    local missing=()
    local p
    for p in "$@"; do
        dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
    done
    [ ${#missing[@]} -eq 0 ] || apt_install "${missing[@]}"
}

# What building the workspace needs beyond Rust: libclang for bindgen (the
# FMU crate's FMI bindings, at build time, so before clippy and the tests).
setup_build_deps() {
    command -v dpkg >/dev/null 2>&1 || return 0
    need_pkg libclang-dev
}
