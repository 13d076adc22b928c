/* What the C test programs share (tests/c/test_step.c for the car's library,
 * tests/c/test_mass.c for the plant_api! example): the failure count and CHECK, which
 * reports a failed check on stderr and counts it, and the IEEE-754 bits of a float.
 * Each program includes it once; everything in it is static. */

#ifndef OCD_TEST_CHECK_H
#define OCD_TEST_CHECK_H

#include <inttypes.h>
#include <stdio.h>
#include <string.h>

static int failures = 0;

#define CHECK(cond)                                                                         \
    do {                                                                                    \
        if (!(cond)) {                                                                      \
            fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, #cond);      \
            failures++;                                                                     \
        }                                                                                   \
    } while (0)

/* The IEEE-754 bit pattern of `x`. */
static uint32_t bits(float x) {
    uint32_t b;
    memcpy(&b, &x, sizeof b);
    return b;
}

#endif
