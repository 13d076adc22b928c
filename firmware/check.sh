#!/usr/bin/env bash
# Host/target equality: for every paper scenario and every math choice, record the
# planner's inputs and controls with the host (`host-sim trace`), build the firmware
# with that trace and the same math, run it in QEMU (with -icount shift=0, so the
# instruction counts of the same runs serve report.sh) and compare the controls bit for
# bit. Then the same for a plant other than the car: the cart-pole of examples/cartpole,
# a generic plant's trace (format version 2) recorded by `cartpole-sim trace` and
# replayed by the firmware's cart-pole program (feature `cartpole`). Also checks that
# the committed traces in firmware/traces/ are what the host records now.
#
#   firmware/check.sh                  # check everything
#   firmware/check.sh --update-traces  # also rewrite firmware/traces/ from the host
#
# Environment: OCD_WEIGHTS (relative to the repository root; default: each scenario's
# shipped result, results/<scenario>.json,
# whose best weights `tuner bake` put into mpc_core::tuned) chooses the weights the
# car's traces are recorded with; HOST_SIM names a host-sim binary to use instead of
# building one, CARTPOLE_SIM a cartpole-sim binary; CARGO_TARGET_DIR is honoured for the
# host build (the firmware always builds in firmware/target). Outputs (traces, ELF
# files, QEMU logs) go to firmware/target/check/.
set -euo pipefail

fw="$(cd "$(dirname "$0")" && pwd)"
root="$(dirname "$fw")"
# shellcheck source=lib.sh
source "$fw/lib.sh"
weights_override="${OCD_WEIGHTS:-}"
update=false
case "${1:-}" in
    "") ;;
    --update-traces) update=true ;;
    *) echo "usage: $0 [--update-traces]" >&2; exit 2 ;;
esac

# The firmware's cargo features for a math choice.
features_for() {
    case "$1" in
        libm) echo "" ;;
        mixed) echo "--features mixed-math" ;;
        fast) echo "--features fast-math" ;;
    esac
}

# The controls of a trace or a firmware log, one "<acc bits> <steer bits>" per line.
trace_controls() {
    awk '$1 == "step" { for (i = 1; i <= NF; i++) if ($i == "control") print $(i + 1), $(i + 2) }' "$1"
}
log_controls() {
    awk '$1 == "step" && $3 == "t" { for (i = 1; i <= NF; i++) if ($i == "control") print $(i + 1), $(i + 2) }' "$1"
}

# The cart-pole: 20-step copies of its swing-up scenario (firmware/traces/<name>.toml),
# each with the weights the tuner found for it (examples/cartpole/results/*.json, baked
# into cartpole::tuned, which the firmware flies); they give every feature a part, so
# the check covers the arithmetic of every feature. The budget copy plans with the
# Armijo method, so the check covers a method other than the paper's too.
plant_weights_for() {
    case "$1" in
        cartpole-swingup-short) echo examples/cartpole/results/cartpole-swingup.json ;;
        cartpole-swingup-budget-short) echo examples/cartpole/results/cartpole-swingup-budget.json ;;
    esac
}

# The controls of a generic plant's trace or firmware log, one line of bit patterns
# (every control entry) per step: the eight-digit words after `control`.
plant_controls() {
    awk -v log_lines="${2:-}" '$1 == "step" && (log_lines == "" || $3 == "t") {
        out = ""
        for (i = 1; i <= NF; i++) if ($i == "control") {
            for (j = i + 1; j <= NF && length($j) == 8 && $j ~ /^[0-9a-f]+$/; j++)
                out = out (out == "" ? "" : " ") $j
            break
        }
        print out
    }' "$1"
}

# The firmware's cargo features for the cart-pole and a math choice.
plant_features_for() {
    case "$1" in
        libm) echo "--features cartpole" ;;
        mixed) echo "--features cartpole,mixed-math" ;;
        fast) echo "--features cartpole,fast-math" ;;
    esac
}

# After the host recorded `<base>.trace` (the trace `$2` of firmware/traces/): checks
# it against the committed one (or, with --update-traces, rewrites that), runs it on
# the firmware built with features `$3` under a timeout of `$4` seconds and compares the
# controls, which `$5` (a function of a trace file) and `$6` (of a firmware log)
# extract, bit for bit. `$7` names the run in the messages.
check_trace() {
    local base="$1" name="$2" features="$3" timeout_s="$4" host_controls="$5"
    local target_controls="$6" label="$7"
    if ! cmp -s "$base.trace" "$fw/traces/$name"; then
        if $update; then
            cp "$base.trace" "$fw/traces/$name"
            echo "updated firmware/traces/$name"
        else
            echo "STALE: firmware/traces/$name differs from what the host records now" \
                "(run firmware/check.sh --update-traces)"
            stale=$((stale + 1))
        fi
    fi

    build_and_run "$base" "$features" "$timeout_s" "" log
    "$host_controls" "$base.trace" >"$base.host"
    "$target_controls" "$base.log" >"$base.target"
    if [ "$status" -eq 0 ] && [ -s "$base.host" ] && cmp -s "$base.host" "$base.target"; then
        steps="$(wc -l <"$base.host")"
        echo "ok    $label: $steps controls bit-identical"
    else
        echo "FAIL  $label: QEMU exit status $status; see $base.log"
        diff "$base.host" "$base.target" | sed -n '1,10p' || true
        failures=$((failures + 1))
    fi
}

# The controls of a generic plant's firmware log (`plant_controls` of its log lines).
plant_log_controls() {
    plant_controls "$1" log
}

mkdir -p "$work"
if [ -z "${HOST_SIM:-}" ]; then
    # The test profile: what `cargo test` builds, so CI finds it built already.
    (cd "$root" && cargo build --quiet --profile test -p host-sim)
    HOST_SIM="${CARGO_TARGET_DIR:-$root/target}/debug/host-sim"
fi
if [ -z "${CARTPOLE_SIM:-}" ]; then
    (cd "$root" && cargo build --quiet --profile test -p cartpole --bin cartpole-sim)
    CARTPOLE_SIM="${CARGO_TARGET_DIR:-$root/target}/debug/cartpole-sim"
fi

# First the host records every trace; then every firmware is built (`build_all`: several
# at once), with defmt output too when report.sh asks (FIRMWARE_BUILD_DEFMT=1); then
# each runs in QEMU and is compared. `runs` holds check_trace's arguments, `|` apart.
rm -f "$work"/*.built
runs=()
car_checks=0
for scenario in "${scenarios[@]}"; do
    # shellcheck disable=SC2046 # the math choices are words
    for math in $(maths_for "$scenario"); do
        car_checks=$((car_checks + 1))
        name="$(trace_name "$scenario" "$math")"
        base="$work/${name%.trace}"
        # Relative to the repository root, so the trace's header line (which names the
        # command) is the same in every checkout.
        weights="${weights_override:-results/$scenario.json}"
        (cd "$root" && "$HOST_SIM" trace --scenario "$(scenario_arg "$scenario")" --weights "$weights" --math "$math" \
            --out "$base.trace" >/dev/null)
        runs+=("$base|$name|$(features_for "$math")|300|trace_controls|log_controls|$scenario $math")
    done
done

for plant_name in "${plant_names[@]}"; do
    for math in "${maths[@]}"; do
        name="$(trace_name "$plant_name" "$math")"
        base="$work/${name%.trace}"
        # Relative to the repository root, as for the car.
        (cd "$root" && "$CARTPOLE_SIM" trace --scenario "firmware/traces/$plant_name.toml" \
            --weights "$(plant_weights_for "$plant_name")" --math "$math" --out "$base.trace" \
            >/dev/null)
        runs+=("$base|$name|$(plant_features_for "$math")|600|plant_controls|plant_log_controls|$plant_name (cart-pole) $math")
    done
done

for run in "${runs[@]}"; do
    IFS='|' read -r base _ features _ <<<"$run"
    echo "$base|$features|"
    if [ "${FIRMWARE_BUILD_DEFMT:-}" = 1 ]; then echo "$base|$(with_defmt "$features")|-defmt"; fi
done | build_all

failures=0
stale=0
for run in "${runs[@]}"; do
    IFS='|' read -r base name features timeout_s host_controls target_controls label <<<"$run"
    check_trace "$base" "$name" "$features" "$timeout_s" "$host_controls" "$target_controls" "$label"
done

if [ "$failures" -ne 0 ] || [ "$stale" -ne 0 ]; then
    echo "host/target equality: $failures failed, $stale stale traces"
    exit 1
fi
echo "host/target equality: every control of $car_checks car traces (${#scenarios[@]} scenarios) bit-identical"
echo "host/target equality: every control of ${#plant_names[@]} cart-pole traces x ${#maths[@]} math choices bit-identical"
