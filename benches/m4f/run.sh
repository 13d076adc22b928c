#!/usr/bin/env bash
# Builds the step-cost program, runs it under QEMU (instructions counted exactly) and
# checks the committed cost model (cost-model.json) against its counts, within 5 %.
#
#   bash benches/m4f/run.sh            # measure and check
#   bash benches/m4f/run.sh --update   # measure and rewrite cost-model.json
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
cd "$here"
export CARGO_TARGET_DIR="$here/target"
cargo build --quiet --release
mkdir -p target
timeout 600 qemu-system-arm -cpu cortex-m4 -machine netduinoplus2 -display none -serial null \
    -monitor none -semihosting-config enable=on,target=native -icount shift=0 \
    -kernel target/thumbv7em-none-eabihf/release/m4f-step-cost >target/m4f.log
grep -v '^model ' target/m4f.log
if [ "${1:-}" = --update ]; then
    python3 calibrate.py target/m4f.log cost-model.json
else
    python3 calibrate.py --check target/m4f.log cost-model.json
fi
