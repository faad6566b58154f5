#!/usr/bin/env bash
# Regenerates ffi/include/mintime.h with the pinned cbindgen and fails on
# any difference from the committed header (after a change of ffi/src or of
# the package version, which the header's MINTIME_VERSION* macros carry).
#
#   bash ffi/tests/check_header.sh            # check
#   bash ffi/tests/check_header.sh --write    # regenerate the committed header
#
# cbindgen is installed once into a cache directory (MINTIME_TOOLS_DIR,
# default ~/.cache/mintime/tools) with `cargo install --locked`.
set -euo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")/../.."

CBINDGEN_VERSION=0.29.4
tools="${MINTIME_TOOLS_DIR:-${XDG_CACHE_HOME:-$HOME/.cache}/mintime/tools}"
root="$tools/cbindgen-$CBINDGEN_VERSION"
cbindgen="$root/bin/cbindgen"

if ! [ -x "$cbindgen" ] || [ "$("$cbindgen" --version)" != "cbindgen $CBINDGEN_VERSION" ]; then
    echo "check_header: installing cbindgen $CBINDGEN_VERSION into $root"
    CARGO_TARGET_DIR="$tools/build" cargo install cbindgen --version "=$CBINDGEN_VERSION" --locked --root "$root"
fi

# The version macros come from Cargo's version of mintime-ffi (the one
# mintime_version() returns), not from a copy in the sources: they reach
# cbindgen as `after_includes`, prepended to ffi/cbindgen.toml.
pkgid=$(cargo pkgid --manifest-path ffi/Cargo.toml)
version=${pkgid##*[#@]}
if ! [[ $version =~ ^([0-9]+)\.([0-9]+)\.([0-9]+) ]]; then
    echo "check_header: cannot read the version from '$pkgid'" >&2
    exit 1
fi

header=ffi/include/mintime.h
generated=$(mktemp)
config=$(mktemp)
trap 'rm -f "$generated" "$config"' EXIT
cat > "$config" <<TOML
after_includes = """
/* The version of the library this header was generated for (mintime-ffi's
 * version in Cargo); mintime_version() returns MINTIME_VERSION at run time. */
#define MINTIME_VERSION "$version"
#define MINTIME_VERSION_MAJOR ${BASH_REMATCH[1]}
#define MINTIME_VERSION_MINOR ${BASH_REMATCH[2]}
#define MINTIME_VERSION_PATCH ${BASH_REMATCH[3]}"""
TOML
cat ffi/cbindgen.toml >> "$config"
"$cbindgen" --quiet --config "$config" --crate mintime-ffi --output "$generated" ffi

if [ "${1:-}" = "--write" ]; then
    cp "$generated" "$header"
    echo "check_header: wrote $header"
    exit 0
fi
if ! diff -u "$header" "$generated"; then
    echo "check_header: $header differs from what cbindgen $CBINDGEN_VERSION generates from ffi/src;" >&2
    echo "check_header: regenerate it with: bash ffi/tests/check_header.sh --write" >&2
    exit 1
fi
echo "check_header: $header is up to date (cbindgen $CBINDGEN_VERSION)"
