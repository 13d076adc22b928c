# Shared by check.sh and report.sh (each sources it after setting `fw`): what both name
# (the scenarios, the math choices, the cart-pole's traces, the work folder, the QEMU
# command) and the one loop body that each runs for the car and for the cart-pole.
# shellcheck shell=bash
# shellcheck disable=SC2034 # the variables are for the scripts that source this file

work="$fw/target/check"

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

# How many firmware builds run at once (check.sh builds every trace's firmware before it
# runs any): FIRMWARE_JOBS, else the machine's cores. A release build of the firmware is
# one fat-LTO codegen unit, so one build keeps one core busy.
firmware_jobs="${FIRMWARE_JOBS:-$(nproc 2>/dev/null || echo 1)}"
case "$firmware_jobs" in '' | *[!0-9]* | 0) firmware_jobs=1 ;; esac

# Cargo arguments `$1` (empty or `--features a,b`) with the feature `defmt` added.
with_defmt() {
    if [ -z "$1" ]; then echo "--features defmt"; else echo "$1,defmt"; fi
}

# The target folder of build worker `$1`: worker 0 builds in firmware/target (the folder
# of ci.sh's builds and lints), the others each in their own (cargo locks a target
# folder for one build at a time).
worker_target() {
    if [ "$1" -eq 0 ]; then echo "$fw/target"; else echo "$fw/target/worker-$1"; fi
}

# Builds the firmware with the trace `<base>.trace` and cargo features `$2` (words, or
# empty) in worker `$4`'s target folder, as `<base><suffix>.elf` (suffix `$3`), and marks
# it built in this run (`<base><suffix>.built`).
build_elf() {
    local base="$1" features="$2" suffix="$3" dir
    dir="$(worker_target "$4")"
    # shellcheck disable=SC2086 # the features are words
    (cd "$fw" && OCD_TRACE="$base.trace" CARGO_TARGET_DIR="$dir" \
        cargo build --quiet --release $features) || return 1
    cp "$dir/thumbv7em-none-eabihf/release/ocd-mpc-firmware" "$base$suffix.elf.tmp"
    mv "$base$suffix.elf.tmp" "$base$suffix.elf"
    touch "$base$suffix.built"
}

# Builds every job on standard input (a line `<base>|<features>|<suffix>` each, as
# build_elf's arguments) with `firmware_jobs` workers at once; fails if any build fails.
build_all() {
    local jobs=() pids=() w failed=0
    mapfile -t jobs
    for ((w = 0; w < firmware_jobs && w < ${#jobs[@]}; w++)); do
        (
            for ((i = w; i < ${#jobs[@]}; i += firmware_jobs)); do
                IFS='|' read -r base features suffix <<<"${jobs[i]}"
                build_elf "$base" "$features" "$suffix" "$w" || exit 1
            done
        ) &
        pids+=("$!")
    done
    for p in "${pids[@]}"; do wait "$p" || failed=1; done
    return "$failed"
}

# The firmware built with the trace `<base>.trace` and cargo features `$2` (unless
# build_all built it in this run), run in QEMU with a timeout of `$3` seconds:
# `<base><suffix>.elf` (suffix `$4`) and its output `<base><suffix>.<out>` (`$5`). Sets
# `status` to QEMU's exit status.
build_and_run() {
    local base="$1" features="$2" timeout_s="$3" suffix="$4" out="$5"
    if [ ! -e "$base$suffix.built" ]; then
        build_elf "$base" "$features" "$suffix" 0
    fi
    status=0
    timeout "$timeout_s" "${qemu[@]}" "$base$suffix.elf" >"$base$suffix.$out" 2>&1 || status=$?
}

# The work files of a trace, without their extension: <work>/<scenario>[-<math>].
base_for() {
    if [ "$2" = libm ]; then echo "$work/$1"; else echo "$work/$1-$2"; fi
}
