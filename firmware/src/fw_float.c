/**
 * @file fw_float.c
 * @brief float32 helpers, see fw_float.h.
 */
#include "fw_float.h"

#include <stdint.h>
#include <string.h>

#define FW_FLOAT_EXP_MASK  (0x7F800000UL)
#define FW_FLOAT_SIGN_MASK (0x80000000UL)

static uint32_t fw_float_bits(float x)
{
    uint32_t bits = 0U;
    (void)memcpy(&bits, &x, sizeof(bits));
    return bits;
}

bool fw_float_is_finite(float x)
{
    const uint32_t bits = fw_float_bits(x);
    return (bits & FW_FLOAT_EXP_MASK) != FW_FLOAT_EXP_MASK;
}

float fw_float_abs(float x)
{
    const uint32_t bits = fw_float_bits(x) & (~FW_FLOAT_SIGN_MASK);
    float y = 0.0f;
    (void)memcpy(&y, &bits, sizeof(y));
    return y;
}

float fw_float_clamp(float x, float lo, float hi)
{
    float y = lo;
    if (!(hi < lo)) {
        if (x > hi) {
            y = hi;
        } else if (x >= lo) {
            y = x;
        } else {
            y = lo; /* below range, or NaN */
        }
    }
    return y;
}
