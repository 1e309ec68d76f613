/**
 * @file fw_float.c
 * @brief float32 helpers, see fw_float.h.
 *
 * The finiteness test relies on IEEE-754 semantics (x - x is NaN for NaN and infinities), so
 * value-unsafe optimisation modes are refused at compile time.
 */
#include "fw_float.h"

#if defined(__FAST_MATH__)
#error "fw_float.c needs IEEE-754 semantics: do not build with -ffast-math"
#endif
#if defined(__FINITE_MATH_ONLY__)
#if (__FINITE_MATH_ONLY__ != 0)
#error "fw_float.c needs IEEE-754 semantics: do not build with -ffinite-math-only"
#endif
#endif

bool fw_float_is_finite(float x)
{
    const float d = x - x; /* 0 for finite x, NaN for NaN and +/-inf */
    return d == 0.0f;
}

float fw_float_abs(float x)
{
    return (x < 0.0f) ? -x : x;
}

float fw_float_clamp(float x, float lo, float hi)
{
    float y = lo; /* also the result for x below range, NaN x, or hi < lo */
    if (!(hi < lo)) {
        if (x > hi) {
            y = hi;
        } else if (x >= lo) {
            y = x;
        } else {
            /* keep lo */
        }
    }
    return y;
}
