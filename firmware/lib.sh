# Shared by check.sh and report.sh (each sources it after setting `fw`): what both name
# (the scenarios, the math choices, the cart-pole's traces, the work folder, the QEMU
# command) and the one loop body that each runs for the car and for the cart-pole.
# shellcheck shell=bash
# shellcheck disable=SC2034 # the variables are for the scripts that source this file

work="$fw/target/check"
elf_dir="$fw/target/thumbv7em-none-eabihf/release"

scenarios=(finite-horizon local-opt replanning finite-horizon-budget)
maths=(libm mixed fast)

# The math choices a car scenario is checked in: every one, but the budget planner's
# only in the math its budget is priced in (tuner frontier, benches/m4f/cost-model.json).
maths_for() {
    case "$1" in
        *-budget) echo mixed ;;
        *) echo "${maths[@]}" ;;
    esac
}

# The --scenario of a car scenario: a built-in by name, or the scenario file shipped
# beside its result (results/<scenario>.toml: the budget planner's).
scenario_arg() {
    if [ -f "$fw/../results/$1.toml" ]; then echo "results/$1.toml"; else echo "$1"; fi
}

# The cart-pole's traces: 20-step copies of its swing-up scenario and of the swing-up
# with the budget planner (check.sh says which weights each is recorded with).
plant_names=(cartpole-swingup-short cartpole-swingup-budget-short)

# The QEMU command of .cargo/config.toml, counting instructions exactly.
qemu=(qemu-system-arm -cpu cortex-m4 -machine netduinoplus2 -display none -serial null
      -monitor none -semihosting-config enable=on,target=native -icount shift=0 -kernel)

# The trace's file name: <scenario>[-<math>].trace, libm without a suffix.
trace_name() {
    if [ "$2" = libm ]; then echo "$1.trace"; else echo "$1-$2.trace"; fi
}

# The firmware built with the trace `<base>.trace` and cargo features `$2` (words, or
# empty), run in QEMU with a timeout of `$3` seconds: `<base><suffix>.elf` (suffix `$4`)
# and its output `<base><suffix>.<out>` (`$5`). Sets `status` to QEMU's exit status.
build_and_run() {
    local base="$1" features="$2" timeout_s="$3" suffix="$4" out="$5"
    # shellcheck disable=SC2086 # the features are words
    (cd "$fw" && OCD_TRACE="$base.trace" CARGO_TARGET_DIR="$fw/target" \
        cargo build --quiet --release $features)
    cp "$elf_dir/ocd-mpc-firmware" "$base$suffix.elf"
    status=0
    timeout "$timeout_s" "${qemu[@]}" "$base$suffix.elf" >"$base$suffix.$out" 2>&1 || status=$?
}

# The work files of a trace, without their extension: <work>/<scenario>[-<math>].
base_for() {
    if [ "$2" = libm ]; then echo "$work/$1"; else echo "$work/$1-$2"; fi
}
