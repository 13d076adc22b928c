#!/usr/bin/env bash
# From tuning results to a firmware build that uses them, in one command, from any
# folder (the result files may be anywhere; they embed the scenario they were tuned on):
#
#   scripts/ship.sh results/finite-horizon.json results/local-opt.json results/replanning.json
#
# 1. copies each result to results/<scenario>.json (the shipped results),
# 2. bakes every shipped result (results/*.json, the new ones and those already there)
#    into mpc-core/src/driving/tuned.rs and include/ocd_weights.h (`tuner bake`),
# 3. records the firmware traces with the baked weights, builds the firmware for the
#    Cortex-M4F for every math choice, runs it under QEMU and compares every control
#    with the host's bit for bit (`firmware/check.sh --update-traces`).
#
# If any step fails, everything the script changed is put back as it was: the shipped
# results it added or replaced, the baked files and firmware/traces/. Then it exits
# with the failing step's status.
#
# Afterwards `cd firmware && cargo run --release --features mixed-math` runs the shipped
# build of scenario 1 (OCD_TRACE chooses another trace).
#
# Environment: OCD_TUNER, a tuner command to use instead of
# `cargo run --release --quiet -p tuner --` (e.g. a built binary).
set -euo pipefail
if [ "$#" -eq 0 ]; then
    echo "usage: $0 <result.json>..." >&2
    exit 2
fi
# The results as absolute paths, before leaving the folder they were given from.
inputs=()
for result in "$@"; do
    if [ ! -f "$result" ]; then
        echo "$result: no such file" >&2
        exit 1
    fi
    inputs+=("$(realpath "$result")")
done
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"

# What the script may change, saved so that a failure can put it back.
backup="$(mktemp -d "${TMPDIR:-/tmp}/ocd-ship.XXXXXX")"
baked=(mpc-core/src/driving/tuned.rs include/ocd_weights.h)
added=()
mkdir -p "$backup/results" "$backup/baked"
cp -p results/*.json "$backup/results/" 2>/dev/null || true
for f in "${baked[@]}"; do
    if [ -e "$f" ]; then cp -p "$f" "$backup/baked/$(basename "$f")"; fi
done
if [ -d firmware/traces ]; then cp -pR firmware/traces "$backup/traces"; fi

restore() {
    status=$?
    trap - EXIT
    if [ "$status" -ne 0 ]; then
        echo "ship.sh: a step failed (status $status): putting back what it changed" >&2
        for f in "${added[@]}"; do
            rm -f "$f" "$f.tmp"
        done
        cp -p "$backup/results/"*.json results/ 2>/dev/null || true
        for f in "${baked[@]}"; do
            rm -f "$f.tmp"
            saved="$backup/baked/$(basename "$f")"
            if [ -e "$saved" ]; then cp -p "$saved" "$f"; fi
        done
        if [ -d "$backup/traces" ]; then
            rm -rf firmware/traces
            cp -pR "$backup/traces" firmware/traces
        fi
    fi
    rm -rf "$backup"
    exit "$status"
}
trap restore EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

for result in "${inputs[@]}"; do
    scenario="$(grep -m1 -o '"scenario": *"[^"]*"' "$result" | sed 's/.*: *"\(.*\)"/\1/' || true)"
    if [ -z "$scenario" ]; then
        echo "$result: not a tuner result (no \"scenario\")" >&2
        exit 1
    fi
    case "$scenario" in
        */* | .* | *[!A-Za-z0-9._-]*)
            echo "$result: scenario name \"$scenario\" cannot name a file in results/" >&2
            exit 1
            ;;
    esac
    target="results/$scenario.json"
    if [ "$result" != "$(realpath -m "$target")" ]; then
        if [ ! -e "$target" ]; then added+=("$target"); fi
        cp "$result" "$target"
        echo "shipped $result as $target"
    fi
done
shipped=(results/*.json)
if [ -n "${OCD_TUNER:-}" ]; then
    read -r -a tuner <<<"$OCD_TUNER"
else
    tuner=(cargo run --release --quiet -p tuner --)
fi
"${tuner[@]}" bake "${shipped[@]}" --rust mpc-core/src/driving/tuned.rs --header include/ocd_weights.h
bash firmware/check.sh --update-traces
