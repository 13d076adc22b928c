#!/usr/bin/env bash
# The on-target report: runs check.sh (host/target equality for every paper scenario and
# math choice, under QEMU with -icount shift=0), builds the same firmware with `defmt`
# and runs it too, and writes firmware/REPORT.md: flash and RAM (arm-none-eabi-size), the
# stack's high-water marks (cortex-m-rt's paint-stack and a scan) and the instructions
# per control step (SysTick under -icount), per scenario and math choice; and the same
# figures for the cart-pole program (feature `cartpole`, check.sh's cart-pole traces).
#
#   firmware/report.sh
#
# Environment: as check.sh (OCD_WEIGHTS, HOST_SIM, CARGO_TARGET_DIR).
set -euo pipefail

fw="$(cd "$(dirname "$0")" && pwd)"
# shellcheck source=lib.sh
source "$fw/lib.sh"
weights_name="${OCD_WEIGHTS:-baked (results/<scenario>.json, as in mpc_core::tuned)}"

# Targets of issue 5.
target_instructions=600000
target_flash=$((32 * 1024))
target_ram=$((4 * 1024))

# check.sh builds the defmt firmware of every trace too, beside the text one.
FIRMWARE_BUILD_DEFMT=1 "$fw/check.sh"

features_for() {
    case "$1" in
        libm) echo "defmt" ;;
        mixed) echo "defmt,mixed-math" ;;
        fast) echo "defmt,fast-math" ;;
    esac
}

# Flash (text + data) and RAM (data + bss) of an ELF, from arm-none-eabi-size.
flash_of() { arm-none-eabi-size "$1" | awk 'NR == 2 { print $1 + $2 }'; }
ram_of() { arm-none-eabi-size "$1" | awk 'NR == 2 { print $2 + $3 }'; }

# The code of the control step: `control_step` and every function it reaches by direct
# calls and branches (math library, soft-float helpers), in bytes. Constants in
# .rodata (libm's tables) are not included.
controller_code() {
    {
        arm-none-eabi-nm -S "$1" | awk 'NF == 4 && $3 ~ /^[tTwW]$/ { print "fn", $1, $2, $4 }'
        arm-none-eabi-objdump -d --no-show-raw-insn "$1" | awk '
            /^[0-9a-f]+ <.*>:$/ { current = $1; next }
            $2 ~ /^b/ && $3 ~ /^[0-9a-f]+$/ && $NF ~ /^<[^+]*>$/ { print "call", current, $3 }'
    } | awk '
        function hex(s,    i, n) {
            n = 0
            s = tolower(s)
            for (i = 1; i <= length(s); i++) n = n * 16 + index("0123456789abcdef", substr(s, i, 1)) - 1
            return n
        }
        $1 == "fn" { size[hex($2)] = hex($3); if ($4 ~ /control_step/) root = hex($2) }
        $1 == "call" { from = hex($2); to = hex($3); calls[from] = calls[from] " " to }
        END {
            if (root == "") { print 0; exit }
            queue[1] = root; seen[root] = 1; head = 1; tail = 1; total = 0
            while (head <= tail) {
                f = queue[head++]
                total += size[f]
                n = split(calls[f], next_fns, " ")
                for (i = 1; i <= n; i++) {
                    g = next_fns[i]
                    if (!(g in seen) && (g in size)) { seen[g] = 1; queue[++tail] = g }
                }
            }
            print total
        }'
}

# A number from a firmware log: the word after `key` on the line starting with `prefix`.
log_value() {
    awk -v prefix="$2" -v key="$3" 'index($0, prefix) == 1 {
        for (i = 1; i < NF; i++) if ($i == key) { print $(i + 1); exit } }' "$1"
}

kb() { awk -v b="$1" 'BEGIN { printf "%.1f", b / 1024 }'; }
mega() { awk -v n="$1" 'BEGIN { printf "%.3f M", n / 1e6 }'; }

if command -v defmt-print >/dev/null; then
    defmt_check="defmt output decoded by \`defmt-print\` and compared"
else
    defmt_check="defmt builds judged by their exit code: \`defmt-print\` is not installed"
fi
# The controls of a decoded defmt log of the car's program: "<acc bits> <steer bits>"
# per step, as check.sh writes `<base>.host`.
car_defmt_controls() {
    awk '$1 == "step" && $3 == "t" { print $6, $7 }' "$1"
}

# The controls of a decoded defmt log of the cart-pole's program, as check.sh writes
# `<base>.host` (the control's bits are a slice: brackets and commas aside, the
# eight-digit words after `control`).
plant_defmt_controls() {
    awk '$1 == "step" && $3 == "t" {
            gsub(/[][,]/, " ")
            out = ""
            for (i = 1; i <= NF; i++) if ($i == "control") {
                for (j = i + 1; j <= NF && $j ~ /^(0x)?[0-9a-f]+$/ && length($j) >= 8; j++) {
                    w = $j; sub(/^0x/, "", w); out = out (out == "" ? "" : " ") w
                }
                break
            }
            print out
        }' "$1"
}

# The figures of one trace `<base>` (check.sh ran its text-output build, `<base>.elf`
# and `<base>.log`): builds and runs the same trace with defmt output (cargo features
# `$3`, timeout `$4` seconds) and checks its decoded controls with `$5` (a function of
# the decoded log) against the host's; `$2` names the run in the messages. Sets
# `median`, `program_stack`, `flash`, `flash_defmt`, `ram` and `figures`: the table
# row after its scenario and math columns.
measure() {
    local base="$1" label="$2" features="$3" timeout_s="$4" defmt_controls="$5"
    # The same trace and math with defmt output: what a deployment would log with.
    build_and_run "$base" "$features" "$timeout_s" -defmt frames
    if [ "$status" -ne 0 ]; then
        echo "FAIL  $label with defmt: QEMU exit status $status"
        defmt_failures=$((defmt_failures + 1))
    elif command -v defmt-print >/dev/null; then
        # Decoded, the defmt output must carry the same controls as the trace.
        defmt-print -e "$base-defmt.elf" <"$base-defmt.frames" >"$base-defmt.log"
        if ! "$defmt_controls" "$base-defmt.log" | cmp -s - "$base.host"; then
            echo "FAIL  $label with defmt: decoded controls differ from the trace"
            defmt_failures=$((defmt_failures + 1))
        fi
    fi

    local steps max step_stack code
    steps="$(log_value "$base.log" "trace " steps)"
    median="$(log_value "$base.log" "instructions per step:" median)"
    max="$(log_value "$base.log" "instructions per step:" max)"
    step_stack="$(log_value "$base.log" "stack high-water:" step)"
    program_stack="$(log_value "$base.log" "stack high-water:" program)"
    flash="$(flash_of "$base.elf")"
    flash_defmt="$(flash_of "$base-defmt.elf")"
    ram="$(ram_of "$base.elf")"
    code="$(controller_code "$base.elf")"
    figures="$steps | $(mega "$median") | $(mega "$max") | $(kb "$flash") | $(kb "$flash_defmt") | $(kb "$code") | $ram | $step_stack | $program_stack | $((ram + program_stack)) |"
}

rows=()
model_rows=()
model_misses=0
defmt_failures=0
declare -A median_of
# The cost model's price of a trace's planner (benches/m4f/cost-model.json, what the
# tuner budgets with) beside the measured median: a row of the cost-model table. The
# rows of `$3` = judged (the shapes and states the model is calibrated on) count a miss
# beyond 5 %.
model_row() {
    local base="$1" label="$2" judged="$3" price diff verdict
    price="$(python3 "$fw/model_price.py" "$base.trace")"
    [ "$price" = "-" ] && return
    diff="$(python3 -c "print(f'{100 * ($median - $price) / $price:+.1f} %')")"
    if [ "$judged" = judged ]; then
        if python3 -c "import sys; sys.exit(0 if abs($median - $price) <= 0.05 * $price else 1)"; then
            verdict="within 5 %"
        else
            verdict="**beyond 5 %**"
            model_misses=$((model_misses + 1))
        fi
    else
        verdict="not judged (other data than the calibration's)"
    fi
    model_rows+=("| $label | $(mega "$median") | $(mega "$price") | $diff | $verdict |")
}
for scenario in "${scenarios[@]}"; do
    # shellcheck disable=SC2046 # the math choices are words
    for math in $(maths_for "$scenario"); do
        base="$(base_for "$scenario" "$math")"
        measure "$base" "$scenario $math" "--features $(features_for "$math")" 300 car_defmt_controls
        counted="$(log_value "$base.log" "counter check:" as)"
        median_of["$scenario $math"]="$median"
        rows+=("| $scenario | $math | $figures")
        if [ "$math" = mixed ]; then
            case "$scenario" in
                finite-horizon*) model_row "$base" "$scenario" judged ;;
                *) model_row "$base" "$scenario" no ;;
            esac
        fi
        if [ "$scenario $math" = "finite-horizon-budget mixed" ]; then
            car_budget_median="$median"
            car_budget_max="$(log_value "$base.log" "instructions per step:" max)"
        fi
        verdict_flash+=("$flash_defmt")
        verdict_flash_text+=("$flash")
        verdict_ram+=("$((ram + program_stack))")
    done
done

# The cart-pole: the same figures for its program (judged against no target: the
# targets are the car's).
plant_rows=()
for plant_name in "${plant_names[@]}"; do
    for math in "${maths[@]}"; do
        base="$(base_for "$plant_name" "$math")"
        measure "$base" "$plant_name (cart-pole) $math" "--features cartpole,$(features_for "$math")" 600 \
            plant_defmt_controls
        plant_rows+=("| $plant_name | $math | $figures")
        if [ "$math" = mixed ]; then
            model_row "$base" "$plant_name (cart-pole)" judged
        fi
        if [ "$plant_name $math" = "cartpole-swingup-budget-short mixed" ]; then
            budget_median="$median"
            budget_max="$(log_value "$base.log" "instructions per step:" max)"
        fi
    done
done

# The targets, judged on scenario 1.
s1_mixed_median="${median_of[finite-horizon mixed]}"
s1_libm_median="${median_of[finite-horizon libm]}"
s1_fast_median="${median_of[finite-horizon fast]}"
max_flash_defmt="$(printf '%s\n' "${verdict_flash[@]}" | sort -n | tail -1)"
max_flash_text="$(printf '%s\n' "${verdict_flash_text[@]}" | sort -n | tail -1)"
max_ram="$(printf '%s\n' "${verdict_ram[@]}" | sort -n | tail -1)"
pass() { if [ "$1" -le "$2" ]; then echo "met"; else echo "**missed**"; fi; }
# sin/cos evaluations per step of scenario 1: 3 inits x 101 passes x K=5, the robot's
# heading, and K per other car (mpc-core's crate docs).
sincos_s1=$((3 * 101 * 5 + 1 + 5))
per_sincos=$(((s1_libm_median - s1_mixed_median) / sincos_s1))

{
    echo "# On-target report"
    echo
    echo "Generated by \`firmware/report.sh\`, do not edit. The firmware (\`firmware/\`, release"
    echo "build, \`thumbv7em-none-eabihf\`) replays each host-sim trace (the rollout from the"
    echo "scenario's nominal start with the $weights_name weights; scenario 3: outcome A) on QEMU's"
    echo "\`netduinoplus2\` (STM32F405, Cortex-M4F) and every control equals the host's bit for"
    echo "bit (\`firmware/check.sh\`), with text output and with \`defmt\` output alike ($defmt_check)."
    echo
    echo "| scenario | math | steps | instructions per step, median | max | flash, text output (KB) | flash, defmt (KB) | control step code (KB) | RAM (B) | stack, step (B) | stack, program (B) | RAM + stack (B) |"
    echo "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
    printf '%s\n' "${rows[@]}"
    echo
    echo "## The cart-pole"
    echo
    echo "A plant other than the car, through the same check: the cart-pole of"
    echo "\`examples/cartpole\` (automatic derivatives, horizon 20, 3 initializations × 50"
    echo "iterations, no context), built into the firmware with \`--features cartpole\` and"
    echo "replaying a generic plant's trace (format version 2) that \`cartpole-sim trace\` recorded"
    echo "from \`firmware/traces/cartpole-swingup-short.toml\` (the first 20 steps of its swing-up)"
    echo "with weights that give every feature a part. \`cartpole-swingup-budget-short\` is the same"
    echo "swing-up with the planner chosen for the budget (\`examples/cartpole/scenarios/cartpole-swingup-budget.toml\`:"
    echo "the Armijo method, step 1 N, one initialization, 50 trial steps) and its own baked"
    echo "weights. Every control equals the host's bit for bit. Their figures are not judged"
    echo "against the targets below, which are the car's (the cart-pole's budget goal, ≤ 1.0 M"
    echo "instructions per step with mixed math, is the budget row's)."
    echo
    echo "- Cart-pole budget, mixed math: median $(mega "$budget_median"), max $(mega "$budget_max");" \
        "goal ≤ 1.0 M per step: $(pass "$budget_max" 1000000)."

    echo
    echo "| scenario | math | steps | instructions per step, median | max | flash, text output (KB) | flash, defmt (KB) | control step code (KB) | RAM (B) | stack, step (B) | stack, program (B) | RAM + stack (B) |"
    echo "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
    printf '%s\n' "${plant_rows[@]}"
    echo
    echo "## The cost model"
    echo
    echo "What \`tuner frontier\` and \`tuner search --max-instructions\` budget with: the price"
    echo "\`benches/m4f/cost-model.json\` gives each mixed-math trace's planner (its plant and"
    echo "shape, method, iterations and starts; \`firmware/model_price.py\`), beside the median the"
    echo "firmware measured. The car's model is calibrated on scenario 1's recorded states"
    echo "(\`benches/m4f\`); the car's work depends on the data (the collision bump and the road"
    echo "edge call \`exp\` only where they are non-zero), so scenarios 2 and 3 are shown, not judged."
    echo
    echo "| trace | measured median | cost model | difference | check |"
    echo "|---|---:|---:|---:|---|"
    printf '%s\n' "${model_rows[@]}"
    echo
    echo "- Cost model against the judged medians: $([ "$model_misses" -eq 0 ] && echo "every one within 5 %: met" || echo "$model_misses beyond 5 %: **missed**")."
    echo
    echo "## Targets"
    echo
    echo "- Instructions per step, scenario 1 with mixed math: median $(mega "$s1_mixed_median")," \
        "target ≤ $(mega "$target_instructions"): $(pass "$s1_mixed_median" "$target_instructions")."
    echo "  With libm: $(mega "$s1_libm_median") ($(pass "$s1_libm_median" "$target_instructions"))."
    echo "- Flash, largest: text output $(kb "$max_flash_text") KB, defmt $(kb "$max_flash_defmt") KB; target ≤ 32 KB:" \
        "$(pass "$max_flash_text" "$target_flash") and $(pass "$max_flash_defmt" "$target_flash"). The text build prints"
    echo "  controls as bits and as decimals made with integer arithmetic, keeping \`core::fmt\`'s"
    echo "  float formatting (about 20 KB) out of the image; the defmt build sends the bits only."
    echo "- RAM + stack (whole program), largest: $max_ram B, target ≤ 4 KB: $(pass "$max_ram" "$target_ram")."
    echo "- Car budget (\`finite-horizon-budget\`: scenario 1 with the planner \`tuner frontier\` chose"
    echo "  under 0.30 M, \`results/finite-horizon-budget.toml\`), mixed math: median"
    echo "  $(mega "$car_budget_median"), max $(mega "$car_budget_max"); goal ≤ 0.30 M per step: $(pass "$car_budget_max" 300000)."
    echo
    echo "## Where the instructions go"
    echo
    echo "Scenario 1 evaluates sin/cos $sincos_s1 times per step (3 initializations × 101"
    echo "forward passes × K = 5, plus the robot's heading and K for the other car). libm's"
    echo "\`sincosf\` reduces the argument and evaluates its polynomials in \`f64\`, which the"
    echo "Cortex-M4F's single-precision FPU does in software (\`__adddf3\`, \`__muldf3\`): the libm"
    echo "step costs $(mega "$((s1_libm_median - s1_mixed_median))") more than the mixed one, about"
    echo "$per_sincos instructions per sin/cos pair more than micromath's few \`f32\` multiplies."
    echo "micromath's \`exp\` (fast) costs more than libm's \`expf\` (mixed), which is pure \`f32\`:"
    echo "the fast step is $(mega "$((s1_fast_median - s1_mixed_median))") longer than the mixed one."
    echo
    echo "Instructions are not cycles: on the chip \`vdiv.f32\` takes 14 cycles and flash wait"
    echo "states add more, so the cycle count of a step is higher than its instruction count."
    echo
    echo "## How it is measured"
    echo
    echo "- **Instructions**: QEMU with \`-icount shift=0\` runs one instruction per virtual"
    echo "  nanosecond; SysTick on the 168 MHz core clock then advances 0.168 ticks per"
    echo "  instruction. The firmware clears it, waits until it reads non-zero, counts its 24-bit"
    echo "  wraps with the SysTick interrupt and converts ticks to instructions around each"
    echo "  \`Planner::step\` (a few instructions of reading the counter included). A loop of a"
    echo "  known 200000 instructions counts as ${counted:-?} (the counter check in each log)."
    echo "- **Flash** = \`.text\` + \`.rodata\` + \`.vector_table\` + \`.data\` and **RAM** = \`.data\` +"
    echo "  \`.bss\`, from \`arm-none-eabi-size\` (the trace is in flash; the planner, a \`static\`, in"
    echo "  RAM). **Control step code**: the \`control_step\` function and every function it"
    echo "  reaches by direct calls (math library, soft-float helpers), without \`.rodata\` tables."
    echo "- **Stack**: cortex-m-rt's \`paint-stack\` paints the stack at reset; the firmware paints"
    echo "  the free stack again before each step and scans after it (\`step\`: the deepest use"
    echo "  below the caller's stack pointer), and scans the whole region between steps"
    echo "  (\`program\`: including the output formatting)."
    echo
    echo "Raw logs, traces and ELF files: \`firmware/target/check/\`."
} >"$fw/REPORT.md"
echo "wrote firmware/REPORT.md"

if [ "$defmt_failures" -ne 0 ]; then
    echo "report: $defmt_failures defmt builds failed"
    exit 1
fi
