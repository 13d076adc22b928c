/* The C side of the plant_api! test (run by tests/plant_c_program.rs, which builds it
 * against libmass_ffi.a, the static library of examples/mass_ffi, and compares what it
 * prints with mpc-core run from Rust).
 *
 * It uses nothing but the generated header ocd_mass.h (and ocd_mpc.h, which that
 * includes, for the status codes). It drives the point mass in closed loop for 30 steps
 * with its own copy of the dynamics, then checks the error paths. It prints
 *
 *     meta <what> <value>                      the lengths, names and storage fit
 *     mass <t> <status> <u bits> <x0 bits> <x1 bits>
 *     error <case> <status> <u bits>           (`-` for a control that has no buffer)
 *     recovered <status> <u bits>
 *
 * with the IEEE-754 bits of the control and of the state after the step in hex. The
 * control buffer holds UNTOUCHED (12345) before every call, so the bits say whether a
 * call wrote the safe control or nothing. Checks that C can make on its own fail with a
 * message on stderr and exit status 1. */

#include "ocd_mass.h"

#include "check.h"

#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

static const float UNTOUCHED = 12345.0f;
static const float W[OCD_MASS_FEATURE_COUNT] = {1.0f, 0.1f};

static ocd_mass_storage planner;

/* The point mass of examples/mass_ffi with dt = 0.1, in float, as the Rust side
 * computes it (Real::lit(0.1) is 0.1f). */
static void mass_step(const float x[OCD_MASS_STATE_LEN], const float u[OCD_MASS_CONTROL_LEN],
                      float out[OCD_MASS_STATE_LEN]) {
    const float dt = 0.1f;
    float v = x[1] + (u[0] - 0.5f * x[1]) * dt;
    out[0] = x[0] + v * dt;
    out[1] = v;
}

/* One step with the lengths the header says; the status, and the control in `u`. */
static int32_t step(void *p, const float *x, const float *w, uint32_t t, float *u) {
    u[0] = UNTOUCHED;
    return ocd_mass_step(p, x, OCD_MASS_STATE_LEN, w, OCD_MASS_FEATURE_COUNT, t, u,
                         OCD_MASS_CONTROL_LEN);
}

static void print_error(const char *name, int32_t status, float u) {
    printf("error %s %" PRId32 " %08" PRIx32 "\n", name, status, bits(u));
}

static void print_status(const char *name, int32_t status) {
    printf("error %s %" PRId32 " -\n", name, status);
}

static void metadata(void) {
    size_t i;
    CHECK(ocd_mass_state_len() == OCD_MASS_STATE_LEN);
    CHECK(ocd_mass_control_len() == OCD_MASS_CONTROL_LEN);
    CHECK(ocd_mass_feature_count() == OCD_MASS_FEATURE_COUNT);
    printf("meta state_len %zu\n", ocd_mass_state_len());
    printf("meta control_len %zu\n", ocd_mass_control_len());
    printf("meta feature_count %zu\n", ocd_mass_feature_count());
    for (i = 0; i <= OCD_MASS_FEATURE_COUNT; i++) {
        const char *name = ocd_mass_feature_name(i);
        printf("meta name %zu %s\n", i, name ? name : "(null)");
        CHECK((name == NULL) == (i == OCD_MASS_FEATURE_COUNT));
    }
    CHECK(ocd_mass_feature_name((size_t)-1) == NULL);
    printf("meta storage_fits %d\n", ocd_mass_storage_size() <= sizeof(ocd_mass_storage) &&
                                         ocd_mass_storage_align() <= _Alignof(ocd_mass_storage));
}

static void closed_loop(void) {
    float x[OCD_MASS_STATE_LEN] = {0.0f, 0.0f};
    float u[OCD_MASS_CONTROL_LEN];
    uint32_t t;
    CHECK(ocd_mass_init(&planner, sizeof planner) == OCD_OK);
    for (t = 0; t < 30; t++) {
        int32_t status = step(&planner, x, W, t, u);
        mass_step(x, u, x);
        printf("mass %" PRIu32 " %" PRId32 " %08" PRIx32 " %08" PRIx32 " %08" PRIx32 "\n", t,
               status, bits(u[0]), bits(x[0]), bits(x[1]));
    }
}

static void error_paths(void) {
    static uint64_t big[2 * OCD_MASS_STORAGE_WORDS];
    static ocd_mass_storage zeroed;
    static ocd_l3n1_storage car;
    const float x[OCD_MASS_STATE_LEN] = {0.25f, -0.5f};
    const float three[3] = {0.25f, -0.5f, 0.0f};
    const float nan_x[OCD_MASS_STATE_LEN] = {NAN, 0.0f};
    const float inf_x[OCD_MASS_STATE_LEN] = {0.0f, INFINITY};
    const float nan_w[OCD_MASS_FEATURE_COUNT] = {1.0f, NAN};
    const float zero_w[OCD_MASS_FEATURE_COUNT] = {0.0f, 0.0f};
    float u[2];
    int32_t status;

    print_status("init_null", ocd_mass_init(NULL, sizeof planner));
    print_status("init_too_small", ocd_mass_init(big, ocd_mass_storage_size() - 1));
    print_status("init_misaligned", ocd_mass_init((unsigned char *)big + 4, sizeof big - 4));

    status = step(&zeroed, x, W, 0, u);
    print_error("step_not_initialized", status, u[0]);
    CHECK(ocd_l3n1_init(&car, sizeof car, 1.0f) == OCD_OK);
    status = step(&car, x, W, 0, u);
    print_error("step_car_planner", status, u[0]);
    {
        ocd_l3n1_obs obs;
        ocd_control cu;
        const float w1[OCD_L3N1_FEATURES] = {5.0f, 0.0f, 0.0f, 0.0f, 6.0f, 50.0f, 50.0f};
        memset(&obs, 0, sizeof obs);
        print_status("car_step_mass_planner", ocd_l3n1_step(&planner, &obs, w1, 7, &cu));
    }
    status = step(NULL, x, W, 0, u);
    print_error("step_null_planner", status, u[0]);
    status = step((unsigned char *)&planner + 4, x, W, 0, u);
    print_error("step_misaligned_planner", status, u[0]);
    status = step(&planner, NULL, W, 0, u);
    print_error("step_null_state", status, u[0]);
    status = step(&planner, x, NULL, 0, u);
    print_error("step_null_weights", status, u[0]);
    print_status("step_null_out", ocd_mass_step(&planner, x, OCD_MASS_STATE_LEN, W,
                                                OCD_MASS_FEATURE_COUNT, 0, NULL, 1));

    u[0] = UNTOUCHED;
    status = ocd_mass_step(&planner, x, 1, W, OCD_MASS_FEATURE_COUNT, 0, u, 1);
    print_error("step_short_state", status, u[0]);
    u[0] = UNTOUCHED;
    status = ocd_mass_step(&planner, three, 3, W, OCD_MASS_FEATURE_COUNT, 0, u, 1);
    print_error("step_long_state", status, u[0]);
    u[0] = UNTOUCHED;
    status = ocd_mass_step(&planner, x, OCD_MASS_STATE_LEN, W, 1, 0, u, 1);
    print_error("step_short_weights", status, u[0]);
    u[0] = UNTOUCHED;
    status = ocd_mass_step(&planner, x, OCD_MASS_STATE_LEN, three, 3, 0, u, 1);
    print_error("step_long_weights", status, u[0]);
    u[0] = UNTOUCHED;
    status = ocd_mass_step(&planner, x, OCD_MASS_STATE_LEN, W, OCD_MASS_FEATURE_COUNT, 0, u, 0);
    print_error("step_no_control", status, u[0]);
    u[0] = UNTOUCHED;
    u[1] = UNTOUCHED;
    status = ocd_mass_step(&planner, x, OCD_MASS_STATE_LEN, W, OCD_MASS_FEATURE_COUNT, 0, u, 2);
    print_error("step_long_control", status, u[0]);
    CHECK(u[1] == UNTOUCHED);

    status = step(&planner, nan_x, W, 3, u);
    print_error("step_nan_state", status, u[0]);
    status = step(&planner, inf_x, W, 3, u);
    print_error("step_infinite_state", status, u[0]);
    status = step(&planner, x, nan_w, 3, u);
    print_error("step_nan_weights", status, u[0]);
    status = step(&planner, x, zero_w, 3, u);
    print_error("step_zero_weights", status, u[0]);

    /* The planner plans on as a fresh one. */
    status = step(&planner, x, W, 5, u);
    printf("recovered %" PRId32 " %08" PRIx32 "\n", status, bits(u[0]));
    CHECK(status == OCD_OK);
    CHECK(strcmp(ocd_status_str(OCD_ERR_WRONG_FEATURE_COUNT),
                 "the weight vector has the wrong number of features") == 0);
}

int main(void) {
    metadata();
    closed_loop();
    error_paths();
    if (failures != 0) {
        fprintf(stderr, "%d C-side check(s) failed\n", failures);
        return 1;
    }
    return 0;
}
