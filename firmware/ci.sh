#!/usr/bin/env bash
# CI fragment for the firmware, called by .ci/run (from any directory):
#   bash firmware/ci.sh
# Installs QEMU and the ARM binutils when missing, checks formatting and lints, builds
# the firmware (the car's program and the cart-pole's, feature `cartpole`) for every
# math choice with and without defmt, then runs report.sh, which runs the host/target
# equality check (check.sh) and writes firmware/REPORT.md.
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

step "builds (default trace per program and math choice, with and without defmt)"
for program in "" cartpole; do
    for math in "" mixed-math fast-math; do
        for output in "" defmt; do
            features="$program"
            for f in $math $output; do features="${features:+$features,}$f"; done
            echo "features: [${features}]"
            CARGO_TARGET_DIR="$fw_target" \
                cargo build --quiet --release ${features:+--features "$features"}
        done
    done
done

step "host/target equality and the on-target report"
"$fw/report.sh"

echo
echo "firmware CI passed in $((SECONDS - started)) s"
