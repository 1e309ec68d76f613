/*
 * fuzz_common.h -- what the sanitizer harnesses share: a seeded splitmix64 generator and the
 * few draws built on it, plus the name-pasting macros of the controller harnesses.
 * Test code only (not MISRA scope). static inline: a harness that does not use one is fine.
 */
#ifndef FUZZ_COMMON_H
#define FUZZ_COMMON_H

#include <stdint.h>
#include <string.h>

#define CAT2_(a, b) a##_##b
#define CAT2(a, b) CAT2_(a, b)
#define CTRL(name) CAT2(CTRL_PREFIX, name)
#define CTRL_MACRO(name) CAT2(CTRL_UPREFIX, name)

static uint64_t g_rng;

/* splitmix64 */
static inline uint64_t rng_next(void)
{
    uint64_t z = (g_rng += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

static inline uint32_t rng_below(uint32_t n)
{
    return (uint32_t)(rng_next() % (uint64_t)n);
}

/* uniform in [0, 1) with 24 random bits: exact in float */
static inline float rng_unit(void)
{
    return (float)(uint32_t)(rng_next() >> 40) * (1.0f / 16777216.0f);
}

static inline float bits_to_float(uint32_t b)
{
    float f;
    memcpy(&f, &b, sizeof f);
    return f;
}

#endif /* FUZZ_COMMON_H */
