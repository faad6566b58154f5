#!/usr/bin/env bash
# Regenerates ffi/include/mintime.h with the pinned cbindgen and fails on
# any difference from the committed header.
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

header=ffi/include/mintime.h
generated=$(mktemp)
trap 'rm -f "$generated"' EXIT
"$cbindgen" --quiet --config ffi/cbindgen.toml --crate mintime-ffi --output "$generated" ffi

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
