#!/usr/bin/env bash
# The runner of .cargo/config.toml: `cargo run --release [--features ...]` runs the ELF
# file cargo passes here in QEMU's netduinoplus2 (STM32F405, Cortex-M4F).
#
# - `-icount shift=0`: one instruction per virtual nanosecond, so the firmware's SysTick
#   counts instructions (check.sh and report.sh pass the same flag themselves).
# - The output goes through a relay: when it stops reading (`cargo run | head -3`), QEMU
#   is stopped instead of hanging on a full pipe.
# - A defmt build (the ELF has a `.defmt` section) is decoded with `defmt-print -e <elf>`
#   when it is installed; otherwise the frames are not dumped onto a terminal (one line
#   on stderr says how to decode them) but still go to a file or pipe.
#
# The exit status is the firmware's (0: every control bit-identical to the host's), or
# 141 when the reader went away first. QEMU_TIMEOUT (seconds) bounds the run if set.
set -uo pipefail

elf="${1:?usage: run.sh <elf> [args...]}"
qemu=(qemu-system-arm -cpu cortex-m4 -machine netduinoplus2 -display none -serial null
      -monitor none -semihosting-config enable=on,target=native -icount shift=0
      -kernel "$elf")
if [ -n "${QEMU_TIMEOUT:-}" ]; then qemu=(timeout "$QEMU_TIMEOUT" "${qemu[@]}"); fi

relay=(cat)
if LC_ALL=C grep -qaF '.defmt' "$elf"; then
    if command -v defmt-print >/dev/null; then
        relay=(defmt-print -e "$elf")
    elif [ -t 1 ]; then
        echo "run.sh: defmt output is binary; install the decoder (cargo install defmt-print)" \
            "or pipe it: cargo run --release --features defmt > frames; defmt-print -e $elf < frames" >&2
        relay=(dd of=/dev/null status=none)
    fi
fi

dir="$(mktemp -d)"
trap 'rm -rf "$dir"' EXIT
mkfifo "$dir/out"
# QEMU's own stderr (the firmware's panic messages) stays, but not its note on being
# stopped.
"${qemu[@]}" >"$dir/out" 2> >(grep -v '^qemu-system-arm: terminating on signal' >&2) &
qemu_pid=$!
"${relay[@]}" <"$dir/out"
relay_status=$?
if [ "$relay_status" -ne 0 ] && kill -0 "$qemu_pid" 2>/dev/null; then
    # The reader went away (a closed pipe): stop QEMU, which would block on its output.
    kill "$qemu_pid" 2>/dev/null
    wait "$qemu_pid" 2>/dev/null
    exit 141
fi
wait "$qemu_pid"
