/* The C side of mpc-ffi's test (run by tests/c_program.rs, which builds it against
 * libmpc_ffi.a and compares what it prints with mpc-core run from Rust).
 *
 * It drives both planner shapes in closed loop with the library's own car dynamics:
 * paper scenario 1 from its nominal start for 15 steps (ocd_l3n1_) and scenario 3 with
 * the two merge hypotheses for 20 steps (ocd_l2n2_). Then it checks the error paths.
 * Each step prints one line,
 *
 *     <run> <t> <status> <acc bits> <steer bits>
 *
 * with the control's IEEE-754 bits in hex, and each error case one line,
 *
 *     error <case> <status> <acc bits> <steer bits>
 *
 * (`-` for a control that must not be written). Checks that C can make on its own fail
 * with a message on stderr and exit status 1. */

#include "ocd_mpc.h"

#include "check.h"

#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

/* pi/2 rounded to float, written exactly. */
static const float HALF_PI = 0x1.921fb6p+0f;

static void print_step(const char *run, uint32_t t, int32_t status, ocd_control u) {
    printf("%s %" PRIu32 " %" PRId32 " %08" PRIx32 " %08" PRIx32 "\n", run, t, status,
           bits(u.acc), bits(u.steer));
}

static int is_safe(ocd_control u) { return u.acc == -4.0f && u.steer == 0.0f; }

/* Prints an error case and checks its status, its safe control and its text. */
static void expect_error(const char *name, int32_t status, int32_t expected, ocd_control u) {
    printf("error %s %" PRId32 " %08" PRIx32 " %08" PRIx32 "\n", name, status, bits(u.acc),
           bits(u.steer));
    if (status != expected) {
        fprintf(stderr, "%s: status %" PRId32 " (%s), expected %" PRId32 " (%s)\n", name,
                status, ocd_status_str(status), expected, ocd_status_str(expected));
        failures++;
    }
    if (!is_safe(u)) {
        fprintf(stderr, "%s: control is not the safe control\n", name);
        failures++;
    }
}

/* The same, for a call that must not write a control. */
static void expect_status(const char *name, int32_t status, int32_t expected) {
    printf("error %s %" PRId32 " - -\n", name, status);
    if (status != expected) {
        fprintf(stderr, "%s: status %" PRId32 " (%s), expected %" PRId32 " (%s)\n", name,
                status, ocd_status_str(status), expected, ocd_status_str(expected));
        failures++;
    }
}

static const float W1[OCD_L3N1_FEATURES] = {5.0f, 0.0f, 0.0f, 0.0f, 6.0f, 50.0f, 50.0f};
static const float W3[OCD_L2N2_FEATURES] = {3.0f, 0.0f, 0.0f, 2.0f, 10.0f, 10.0f};

static ocd_l3n1_storage planner1;
static ocd_l2n2_storage planner3;

/* Scenario 1: the robot behind a slower car, which keeps its velocity. */
static void run_scenario1(void) {
    const ocd_control zero = {0.0f, 0.0f};
    ocd_state robot = {0.0f, -0.9f, 0.8f, HALF_PI};
    ocd_state human = {0.0f, -0.6f, 0.5f, HALF_PI};
    CHECK(ocd_l3n1_init(&planner1, sizeof planner1, 1.0f) == OCD_OK);
    for (uint32_t t = 0; t < 15; t++) {
        ocd_l3n1_obs obs;
        memset(&obs, 0, sizeof obs);
        obs.t = t;
        obs.robot = robot;
        obs.others[0].state = human;
        obs.others[0].plan = NULL;
        obs.others[0].plan_len = 0;
        obs.others[0].probability = 1.0f;
        ocd_control u = {0.0f, 0.0f};
        int32_t status = ocd_l3n1_step(&planner1, &obs, W1, OCD_L3N1_FEATURES, &u);
        print_step("l3n1", t, status, u);
        CHECK(status == OCD_OK);
        CHECK(isfinite(u.acc) && isfinite(u.steer));
        CHECK(ocd_car_step(&robot, &u, 0.2f, &robot) == OCD_OK);
        CHECK(ocd_car_step(&human, &zero, 0.0f, &human) == OCD_OK);
    }
}

/* Scenario 3: the human merges into lane 0 (hypothesis A) or lane 1 (B), each with
 * probability 1/2; at the start of step 3 the one that did not happen (B) is removed. */
static const ocd_control PLAN_A[4] = {{0.0f, 0.0f}, {0.7f, 2.7f}, {0.0f, 0.0f}, {0.0f, -2.7f}};
static const ocd_control PLAN_B[4] = {{0.0f, 0.0f}, {0.7f, -2.7f}, {0.0f, 0.0f}, {0.0f, 2.7f}};

static void run_scenario3(void) {
    const ocd_control zero = {0.0f, 0.0f};
    const ocd_state removed = {10.0f, 0.0f, 0.0f, 0.0f};
    ocd_state robot = {0.0f, -0.9f, 1.0f, HALF_PI};
    ocd_state a = {0.0f, -0.7f, 0.8f, HALF_PI};
    ocd_state b = a;
    CHECK(ocd_l2n2_init(&planner3, sizeof planner3, 1.2f) == OCD_OK);
    for (uint32_t t = 0; t < 20; t++) {
        if (t == 3) {
            b = removed;
        }
        ocd_l2n2_obs obs;
        memset(&obs, 0, sizeof obs);
        obs.t = t;
        obs.robot = robot;
        obs.others[0].state = a;
        obs.others[0].plan = PLAN_A;
        obs.others[0].plan_len = 4;
        obs.others[0].probability = t < 3 ? 0.5f : 1.0f;
        obs.others[1].state = b;
        obs.others[1].plan = t < 3 ? PLAN_B : NULL;
        obs.others[1].plan_len = t < 3 ? 4 : 0;
        obs.others[1].probability = t < 3 ? 0.5f : 0.0f;
        ocd_control u = {0.0f, 0.0f};
        int32_t status = ocd_l2n2_step(&planner3, &obs, W3, OCD_L2N2_FEATURES, &u);
        print_step("l2n2", t, status, u);
        CHECK(status == OCD_OK);
        CHECK(ocd_car_step(&robot, &u, 0.2f, &robot) == OCD_OK);
        CHECK(ocd_car_step(&a, t < 4 ? &PLAN_A[t] : &zero, 0.2f, &a) == OCD_OK);
        if (t < 3) {
            CHECK(ocd_car_step(&b, &PLAN_B[t], 0.2f, &b) == OCD_OK);
        }
    }
}

static ocd_l3n1_obs nominal1(void) {
    ocd_l3n1_obs obs;
    memset(&obs, 0, sizeof obs);
    obs.t = 0;
    obs.robot = (ocd_state){0.0f, -0.9f, 0.8f, HALF_PI};
    obs.others[0].state = (ocd_state){0.0f, -0.6f, 0.5f, HALF_PI};
    obs.others[0].probability = 1.0f;
    return obs;
}

static void run_errors(void) {
    static ocd_l3n1_storage fresh;
    static ocd_l3n1_storage zeroed;
    static ocd_l3n1_storage big[2];
    const ocd_l3n1_obs good = nominal1();
    ocd_control u;
    int32_t status;

    /* Memory: the storage type is large and aligned enough. */
    CHECK(ocd_l3n1_size() <= sizeof(ocd_l3n1_storage));
    CHECK(ocd_l3n1_align() <= _Alignof(ocd_l3n1_storage));
    CHECK(ocd_l2n2_size() <= sizeof(ocd_l2n2_storage));
    CHECK(ocd_l2n2_align() <= _Alignof(ocd_l2n2_storage));

    expect_status("init_null", ocd_l3n1_init(NULL, sizeof fresh, 1.0f), OCD_ERR_NULL_POINTER);
    expect_status("init_too_small", ocd_l3n1_init(&fresh, ocd_l3n1_size() - 1, 1.0f),
                  OCD_ERR_BUFFER_TOO_SMALL);
    expect_status("init_misaligned",
                  ocd_l3n1_init((unsigned char *)big + 4, sizeof big - 4, 1.0f),
                  OCD_ERR_MISALIGNED);
    expect_status("init_nan_v_target", ocd_l3n1_init(&fresh, sizeof fresh, NAN),
                  OCD_ERR_INVALID_MODEL);
    expect_status("init_l2n2_too_small", ocd_l2n2_init(&fresh, sizeof fresh, 1.2f),
                  sizeof fresh < ocd_l2n2_size() ? OCD_ERR_BUFFER_TOO_SMALL : OCD_OK);

    /* Memory never initialized, or holding the other shape. */
    u = (ocd_control){1.0f, 1.0f};
    status = ocd_l3n1_step(&zeroed, &good, W1, OCD_L3N1_FEATURES, &u);
    expect_error("step_not_initialized", status, OCD_ERR_NOT_INITIALIZED, u);
    u = (ocd_control){1.0f, 1.0f};
    status = ocd_l3n1_step(&planner3, &good, W1, OCD_L3N1_FEATURES, &u);
    expect_error("step_other_shape", status, OCD_ERR_NOT_INITIALIZED, u);
    u = (ocd_control){1.0f, 1.0f};
    status = ocd_l3n1_step((unsigned char *)&planner1 + 4, &good, W1, OCD_L3N1_FEATURES, &u);
    expect_error("step_misaligned", status, OCD_ERR_MISALIGNED, u);

    /* Null pointers. */
    u = (ocd_control){1.0f, 1.0f};
    status = ocd_l3n1_step(NULL, &good, W1, OCD_L3N1_FEATURES, &u);
    expect_error("step_null_planner", status, OCD_ERR_NULL_POINTER, u);
    u = (ocd_control){1.0f, 1.0f};
    status = ocd_l3n1_step(&planner1, NULL, W1, OCD_L3N1_FEATURES, &u);
    expect_error("step_null_obs", status, OCD_ERR_NULL_POINTER, u);
    u = (ocd_control){1.0f, 1.0f};
    status = ocd_l3n1_step(&planner1, &good, NULL, OCD_L3N1_FEATURES, &u);
    expect_error("step_null_weights", status, OCD_ERR_NULL_POINTER, u);
    expect_status("step_null_out", ocd_l3n1_step(&planner1, &good, W1, OCD_L3N1_FEATURES, NULL),
                  OCD_ERR_NULL_POINTER);
    {
        ocd_l3n1_obs obs = good;
        obs.others[0].plan = NULL;
        obs.others[0].plan_len = 3;
        u = (ocd_control){1.0f, 1.0f};
        status = ocd_l3n1_step(&planner1, &obs, W1, OCD_L3N1_FEATURES, &u);
        expect_error("step_null_plan", status, OCD_ERR_NULL_POINTER, u);
    }

    /* What the controller refuses. */
    u = (ocd_control){1.0f, 1.0f};
    status = ocd_l3n1_step(&planner1, &good, W3, OCD_L2N2_FEATURES, &u);
    expect_error("step_wrong_feature_count", status, OCD_ERR_WRONG_FEATURE_COUNT, u);
    {
        ocd_l3n1_obs obs = good;
        obs.robot.px = NAN;
        u = (ocd_control){1.0f, 1.0f};
        status = ocd_l3n1_step(&planner1, &obs, W1, OCD_L3N1_FEATURES, &u);
        expect_error("step_nan_state", status, OCD_ERR_NON_FINITE_STATE, u);
    }
    {
        ocd_l3n1_obs obs = good;
        obs.others[0].state.v = INFINITY;
        u = (ocd_control){1.0f, 1.0f};
        status = ocd_l3n1_step(&planner1, &obs, W1, OCD_L3N1_FEATURES, &u);
        expect_error("step_infinite_agent", status, OCD_ERR_NON_FINITE_AGENT, u);
    }
    {
        const ocd_control bad_plan[2] = {{0.0f, 0.0f}, {NAN, 0.0f}};
        ocd_l3n1_obs obs = good;
        obs.others[0].plan = bad_plan;
        obs.others[0].plan_len = 2;
        u = (ocd_control){1.0f, 1.0f};
        status = ocd_l3n1_step(&planner1, &obs, W1, OCD_L3N1_FEATURES, &u);
        expect_error("step_nan_plan", status, OCD_ERR_NON_FINITE_AGENT_PLAN, u);
    }
    {
        ocd_l3n1_obs obs = good;
        obs.others[0].probability = 1.5f;
        u = (ocd_control){1.0f, 1.0f};
        status = ocd_l3n1_step(&planner1, &obs, W1, OCD_L3N1_FEATURES, &u);
        expect_error("step_bad_probability", status, OCD_ERR_INVALID_PROBABILITY, u);
    }
    {
        const float zero_w[OCD_L3N1_FEATURES] = {0};
        const float nan_w[OCD_L3N1_FEATURES] = {5.0f, 0.0f, 0.0f, NAN, 6.0f, 50.0f, 50.0f};
        u = (ocd_control){1.0f, 1.0f};
        status = ocd_l3n1_step(&planner1, &good, zero_w, OCD_L3N1_FEATURES, &u);
        expect_error("step_zero_weights", status, OCD_ERR_ZERO_WEIGHTS, u);
        u = (ocd_control){1.0f, 1.0f};
        status = ocd_l3n1_step(&planner1, &good, nan_w, OCD_L3N1_FEATURES, &u);
        expect_error("step_nan_weights", status, OCD_ERR_NON_FINITE_WEIGHTS, u);
    }

    /* After all that the planner still plans, as a fresh one does. */
    {
        ocd_control again;
        ocd_control first;
        CHECK(ocd_l3n1_init(&fresh, sizeof fresh, 1.0f) == OCD_OK);
        CHECK(ocd_l3n1_step(&fresh, &good, W1, OCD_L3N1_FEATURES, &first) == OCD_OK);
        CHECK(ocd_l3n1_step(&planner1, &good, W1, OCD_L3N1_FEATURES, &again) == OCD_OK);
        CHECK(bits(again.acc) == bits(first.acc) && bits(again.steer) == bits(first.steer));
        print_step("recovered", 0, OCD_OK, again);
    }

    /* The dynamics helper. */
    {
        const ocd_state nan_state = {NAN, 0.0f, 0.0f, 0.0f};
        const ocd_control nan_u = {NAN, 0.0f};
        const ocd_control zero = {0.0f, 0.0f};
        ocd_state x = {0.0f, 0.0f, 1.0f, HALF_PI};
        ocd_state kept = x;
        expect_status("car_step_null", ocd_car_step(NULL, &zero, 0.0f, &x), OCD_ERR_NULL_POINTER);
        expect_status("car_step_nan_state", ocd_car_step(&nan_state, &zero, 0.0f, &x),
                      OCD_ERR_NON_FINITE_STATE);
        expect_status("car_step_nan_control", ocd_car_step(&x, &nan_u, 0.0f, &x),
                      OCD_ERR_INVALID_ARGUMENT);
        expect_status("car_step_negative_friction", ocd_car_step(&x, &zero, -1.0f, &x),
                      OCD_ERR_INVALID_ARGUMENT);
        CHECK(memcmp(&x, &kept, sizeof x) == 0);
    }

    /* Every status has a text; codes no function returns say so. */
    {
        const int32_t codes[] = {OCD_OK,
                                 OCD_ERR_NULL_POINTER,
                                 OCD_ERR_BUFFER_TOO_SMALL,
                                 OCD_ERR_MISALIGNED,
                                 OCD_ERR_NOT_INITIALIZED,
                                 OCD_ERR_INVALID_ARGUMENT,
                                 OCD_ERR_NON_FINITE_STATE,
                                 OCD_ERR_NON_FINITE_AGENT,
                                 OCD_ERR_NON_FINITE_AGENT_PLAN,
                                 OCD_ERR_INVALID_PROBABILITY,
                                 OCD_ERR_NON_FINITE_WEIGHTS,
                                 OCD_ERR_ZERO_WEIGHTS,
                                 OCD_ERR_WRONG_FEATURE_COUNT,
                                 OCD_ERR_ZERO_ITERATIONS,
                                 OCD_ERR_INVALID_LEARNING_RATE,
                                 OCD_ERR_NO_INITIALIZATIONS,
                                 OCD_ERR_NON_FINITE_INITIALIZATION,
                                 OCD_ERR_INVALID_MODEL,
                                 OCD_ERR_NUMERICAL_FAILURE,
                                 OCD_ERR_CONTROLLER};
        const char *unknown = ocd_status_str(-1);
        CHECK(unknown != NULL && strcmp(unknown, "unknown status code") == 0);
        CHECK(strcmp(ocd_status_str(OCD_OK), "ok") == 0);
        for (size_t i = 0; i < sizeof codes / sizeof codes[0]; i++) {
            const char *text = ocd_status_str(codes[i]);
            CHECK(text != NULL && strcmp(text, unknown) != 0);
            printf("status %" PRId32 " %s\n", codes[i], text);
        }
        CHECK(strcmp(ocd_status_str(12345), unknown) == 0);
    }
}

int main(void) {
    run_scenario1();
    run_scenario3();
    run_errors();
    if (failures != 0) {
        fprintf(stderr, "%d check(s) failed\n", failures);
        return 1;
    }
    return 0;
}
