#!/usr/bin/env bash
# Miri (nightly) over the unit tests of mintime-core and mintime-board: every
# test that finishes in minutes under the interpreter; the slow ones (long
# integrations, many-case property tests, the board's trials) are skipped by
# name on the command line (see SKIP_* below; nothing in the crates changes).
#
#   scripts/miri.sh            # core and board
#   scripts/miri.sh core       # one crate
#
# Sets itself up: the nightly toolchain with the miri and rust-src
# components, and `cargo miri setup`. Property tests run with
# PROPTEST_CASES (default 4) where their config leaves the count to it.
#
# Environment: MINTIME_MIRI_TARGET_DIR (default: target/miri),
# PROPTEST_CASES, MIRIFLAGS (default: -Zmiri-disable-isolation, since
# proptest reads its regression files and the OS RNG, and
# -Zmiri-deterministic-floats).
#
# libm is built with its `force-soft-floats` feature under Miri: its x86
# `sqrt` is inline assembly, which Miri cannot run (the soft version is
# correctly rounded too).
set -euo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")/.."

# shellcheck source=scripts/lib.sh
. scripts/lib.sh

export CARGO_TARGET_DIR=${MINTIME_MIRI_TARGET_DIR:-$PWD/target/miri}
export PROPTEST_CASES=${PROPTEST_CASES:-4}
# Deterministic floats: Miri otherwise perturbs float results by a few ULP,
# and some tests compare two paths bit for bit.
export MIRIFLAGS=${MIRIFLAGS:--Zmiri-disable-isolation -Zmiri-deterministic-floats}

# Too slow under Miri (each minutes to hours): long Dormand–Prince or RK4
# integrations and sweeps over many inputs. Their code is covered by the
# faster tests that call the same functions on fewer steps.
SKIP_CORE=(
    # Integrates a blow-up until the step size underflows (100k steps).
    integrate::tests::bad_intervals_and_blowups_are_errors
    # 18 and 5 fixed-step runs of both pairs (about 1,000 steps each test;
    # 7 minutes together under Miri).
    integrate::tests::discrete_map_companion_is_the_exact_derivative_of_the_step_map
    integrate::tests::observed_orders_are_five_and_eight
    # 2 x 2^20 evaluations of sincosf against libm.
    trig::tests::sincosf_is_within_its_stated_error
    # 12 000 and 3 000 RK4 steps of the acrobot.
    models::acrobot::tests::energy_conserved_without_input
    models::acrobot::tests::energy_rate_is_input_power
    # 4 cases of 4000 RK4 steps each.
    models::harmonic_oscillator::tests::closed_form_reaches_origin
    # A whole 7.8 s trial of the acrobot, then two identifications over its
    # 190 windows.
    learn::identify::tests::analytic_and_differenced_sensitivities_identify_the_same_parameters
    # Verified solves of the newer models' default tasks (a search, the
    # Pontryagin check, restarts) and their power balances along whole
    # trajectories.
    models::cart_pole::tests::default_guess_reaches_the_verified_optimum
    models::cart_pole::tests::energy_rate_is_input_power_along_a_trajectory
    models::gantry_crane::tests::default_guess_reaches_the_verified_optimum
    models::gantry_crane::tests::energy_rate_is_input_power_along_the_default_transfer
    models::pendubot::tests::default_guess_reaches_verified_optimum
    models::pendubot::tests::energy_rate_is_input_power
    models::two_link_arm::tests::default_guess_reaches_verified_optimum
    models::two_link_arm::tests::energy_rate_is_input_power
    # 3 x 500 samples with sixth and eighth differences, and a noise-free run.
    learn::noise::tests::the_noise_level_is_recovered_and_a_smooth_trajectory_has_none
    # 500 samples, 21 passes of the medians' bisection over them.
    learn::noise::tests::a_fast_stretch_of_the_trajectory_does_not_hide_the_noise
    # 82 s and 46 s under Miri (2026-12-24, 2 shared cores): whole
    # integrations of the rotation and a resumed run, safe arithmetic only.
    integrate::tests::both_pairs_match_closed_form_rotation_and_its_transition_matrix
    integrate::tests::a_resumed_integrator_continues_bit_for_bit
)
SKIP_BOARD=(
    # Property tests with fixed case counts (300 to 2000 cases each).
    frame::tests::never_panics_on_random_bytes
    frame::tests::a_mutated_frame_is_never_accepted_altered
    service::tests::the_board_never_panics
    # Whole trials (7.6 s of the acrobot at 1e-12, or the real-time tasks).
    plants::tests::exact_plant_is_the_simulated_plant
    plants::tests::the_virtual_plant_runs_the_realtime_tasks
    realtime::tests::the_virtual_board_follows_the_f64_plant
    realtime::tests::the_samples_tell_a_moved_switch
    service::tests::a_whole_trial_with_retransmissions_and_stale_frames
    service::tests::a_realtime_board_answers_run_when_the_trial_ends
    # 121 s and 23 s under Miri: every single and double bit error of the
    # CRC over a frame (safe table arithmetic), and 3000 JSON-like texts.
    crc::tests::every_single_and_double_bit_error_is_detected
    protocol::tests::fuzz::decoders_never_panic_on_json_like_text
)

setup() {
    header "setup: nightly with miri"
    if ! command -v rustup >/dev/null 2>&1 && [ -f "$HOME/.cargo/env" ]; then
        # shellcheck disable=SC1091
        . "$HOME/.cargo/env"
    fi
    command -v rustup >/dev/null 2>&1 || setup_rust
    rustup run nightly rustc --version >/dev/null 2>&1 ||
        rustup toolchain install nightly --profile minimal
    local installed
    installed=$(rustup +nightly component list --installed)
    for c in miri rust-src; do
        grep -q "^$c" <<<"$installed" || rustup +nightly component add "$c"
    done
    cargo +nightly miri setup
}

# miri_test PACKAGE SKIP...: the package's unit tests under Miri.
miri_test() {
    local pkg=$1
    shift
    local args=()
    local s
    for s in "$@"; do
        args+=(--skip "$s")
    done
    header "miri: $pkg unit tests (skipping $# by name)"
    local start=$SECONDS
    cargo +nightly miri test -p "$pkg" --lib --features libm/force-soft-floats \
        -- "${args[@]}"
    echo "miri $pkg: $((SECONDS - start)) s"
}

crates=("$@")
[ ${#crates[@]} -gt 0 ] || crates=(core board)
setup
total=$SECONDS
for c in "${crates[@]}"; do
    case $c in
        core) miri_test mintime-core "${SKIP_CORE[@]}" ;;
        board) miri_test mintime-board "${SKIP_BOARD[@]}" ;;
        *) echo "miri.sh: unknown crate '$c' (core, board)" >&2; exit 2 ;;
    esac
done
header "miri: done in $((SECONDS - total)) s"
