#!/usr/bin/env bash
# CI fragment for the firmware, called by .ci/run (from any directory):
#   bash firmware/ci.sh
# Installs QEMU and the ARM binutils when missing, checks formatting and lints (the car's
# program and the cart-pole's, feature `cartpole`, every math choice with and without
# defmt), checks the runner, then runs report.sh, which runs the host/target equality
# check (check.sh: every program and math choice built with its traces, text and defmt
# output) and writes firmware/REPORT.md.
set -euo pipefail

fw="$(cd "$(dirname "$0")" && pwd)"
started=$SECONDS
step() { printf '\n=== firmware: %s\n' "$*"; }

step "tools"
missing=()
command -v qemu-system-arm >/dev/null || missing+=(qemu-system-arm)
command -v arm-none-eabi-size >/dev/null || missing+=(binutils-arm-none-eabi)
if [ "${#missing[@]}" -ne 0 ]; then
    sudo=()
    [ "$(id -u)" -eq 0 ] || sudo=(sudo)
    "${sudo[@]}" apt-get update -qq
    DEBIAN_FRONTEND=noninteractive "${sudo[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
if ! rustup target list --installed | grep -qx thumbv7em-none-eabihf; then
    rustup target add thumbv7em-none-eabihf
fi
qemu-system-arm --version | head -n 1
arm-none-eabi-size --version | head -n 1

cd "$fw"
# The firmware builds in its own target directory, whatever the caller set.
fw_target="$fw/target"

step "format and lints"
cargo fmt --check
for features in "" defmt "mixed-math,defmt" "fast-math,defmt" \
    cartpole "cartpole,defmt" "cartpole,mixed-math,defmt" "cartpole,fast-math,defmt"; do
    CARGO_TARGET_DIR="$fw_target" \
        cargo clippy --quiet --release ${features:+--features "$features"} -- -D warnings
done

# No separate build of each program and math choice: report.sh below builds all twelve
# (the car's program and the cart-pole's, libm, mixed and fast, text and defmt output),
# each with its traces, and the lints above check every combination.

step "the runner (run.sh): what a plain cargo run does"
elf="$fw_target/thumbv7em-none-eabihf/release/ocd-mpc-firmware"
CARGO_TARGET_DIR="$fw_target" cargo build --quiet --release
# A plain run counts instructions (-icount shift=0): the counter check passes.
QEMU_TIMEOUT=300 "$fw/run.sh" "$elf" >"$fw_target/run-plain.log"
grep -q '^counter check: 200000 instructions counted as' "$fw_target/run-plain.log"
if grep -q 'FAILED' "$fw_target/run-plain.log"; then echo "plain run: counter check failed"; exit 1; fi
grep -q '^instructions per step: median [0-9]' "$fw_target/run-plain.log"
# A reader that goes away ends QEMU (no hang): `| head -3` returns, with 3 lines.
# (run.sh exits 141 then, by design: no pipefail here.)
t0=$SECONDS
lines=$(set +o pipefail; timeout 120 "$fw/run.sh" "$elf" | head -n 3 | wc -l)
[ "$lines" -eq 3 ] && [ $((SECONDS - t0)) -lt 100 ]
# Without -icount the firmware refuses to print instruction counts.
timeout 300 qemu-system-arm -cpu cortex-m4 -machine netduinoplus2 -display none \
    -serial null -monitor none -semihosting-config enable=on,target=native \
    -kernel "$elf" >"$fw_target/run-noicount.log" || true
if grep -q '^counter check: FAILED' "$fw_target/run-noicount.log"; then
    grep -qx 'instructions per step: not valid (the counter check failed)' "$fw_target/run-noicount.log"
    if grep -q ' instructions [0-9]' "$fw_target/run-noicount.log"; then
        echo "uncalibrated run printed instruction counts"; exit 1
    fi
else
    # A free-running QEMU may happen to land within 1 % on an idle machine: then the
    # counts it printed passed the same check and are not refused.
    echo "note: QEMU without -icount counted within 1 % this time"
fi
echo "runner: plain run valid, closed pipe ends QEMU, an uncalibrated run is refused"

step "host/target equality and the on-target report"
"$fw/report.sh"

echo
echo "firmware CI passed in $((SECONDS - started)) s"
