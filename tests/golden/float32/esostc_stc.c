/*
 * esostc_stc.c -- STC baseline (no observer): step
 * Generated code: do not edit. Change the config and regenerate instead.
 *
 * generator:     esostc 0.6.1
 * config hash:   sha256:92bd04845bd41a5b9c3bbcb6cbc7a50332225021f00bd4a99af9cced2de8a83e
 * content hash:  sha256:64d25853df31bf6d000fbe1f2446b1517636b0b711d1bf69078ca9080c70e5e6
 * number format: float32
 * method:        filtered difference, forward Euler at T = 0.001 s
 * source:        Extended-State-Observer-Based Super Twisting Control for Pneumatic
 *                Muscle Actuators, Actuators 2021, 10(2), 35 (each block that implements
 *                one of its equations names it).
 */

#include "esostc_stc.h"

#include <float.h>
#include <math.h>
#include <stdint.h>

/* The command guard reads the command's bit pattern as a uint32_t: float must be IEEE-754 binary32
 * (<float.h> defines the three; the test of FLT_MANT_DIG lets a checker without the library's headers pass). */
#if defined(FLT_MANT_DIG)
#if (FLT_RADIX != 2) || (FLT_MANT_DIG != 24) || (FLT_MAX_EXP != 128)
#error "esostc_stc.c needs float to be IEEE-754 binary32"
#endif
#endif

/* The non-finite handling below (x - x is NaN for a NaN or an infinity, every comparison with a NaN is
 * false, isfinite) needs IEEE-754 arithmetic; a value-unsafe optimisation mode would fold it away. */
#if defined(__FAST_MATH__)
#error "esostc_stc.c needs IEEE-754 semantics: not with -ffast-math"
#endif
#if defined(__FINITE_MATH_ONLY__)
#if (__FINITE_MATH_ONLY__ != 0)
#error "esostc_stc.c needs IEEE-754 semantics: not with -ffinite-math-only"
#endif
#endif

/*
 * Constants folded into the code below (float64 value -> binary32 literal):
 *   a_v       = 0.60653065971263342      -> 0.60653067f  (velocity filter pole exp(-T/velocity_tau))
 *   1/g0      = 0.0099601593625498006    -> 0.00996016f  (inverse nominal input gain)
 *   T*k2      = 0.19359999999999999      -> 0.1936f  (Euler step of the STC integral)
 */

void esostc_stc_init(esostc_stc_state_t *st, float y0, float u0)
{
    /* baseline at rest: y_prev = y0 (no difference) */
    st->y_prev = y0;
    /* baseline at rest: x2_f = 0 */
    st->x2_f = 0.0f;
    /* eq. (23) at s = 0: u = -v / g0, so v = -g0 u0 gives u = u0 */
    st->v = -100.4f*((u0 > 0.0f) ? ((u0 < 6.0f) ? u0 : 6.0f) : 0.0f);
}

bool esostc_stc_state_is_finite(const esostc_stc_state_t *st)
{
    return (isfinite(st->y_prev) != 0)
        && (isfinite(st->x2_f) != 0)
        && (isfinite(st->v) != 0);
}

float esostc_stc_step(esostc_stc_state_t *st, float y, float r, float r_dot, float r_ddot)
{
    const float y_prev = st->y_prev;
    const float x2_f = st->x2_f;
    const float v = st->v;

    /* baseline: position difference over one period */
    const float dy = y - y_prev;
    /* baseline: velocity by filtered difference */
    const float x2n = (393.46933f*dy) + (0.60653067f*x2_f);
    /* eq. (19): velocity error */
    const float e2 = x2n - r_dot;
    /* eq. (19): position error */
    const float ey = y - r;
    /* eq. (19): sliding variable */
    const float s = (173.9f*ey) + e2;
    /* eq. (23): sgn(s), with sgn(0) = 0; eq. (23): |s|^(1/2) sgn(s) */
    const float sq = sqrtf(fabsf(s));
    float ssq = sq;
    const float z = sq - sq; /* 0 (NaN for a non-finite s) */
    float dvh = z; /* the integral's increment where the upper limit allows it */
    float dvl = z; /* ... where the lower limit allows it */
    if (s > 0.0f) {
        dvh = 0.1936f;
    }
    if (s < 0.0f) {
        ssq = -sq;
        dvl = -0.1936f;
    }
    /* eq. (23): feed-forward minus integral */
    const float w = r_ddot - v;
    /* eq. (23) without d_hat: unsaturated command */
    const float u_eq = (0.00996016f*w) - (1.7320718f*e2) - (0.07938247f*ssq);
    /* non-finite values: x - x of u_eq: 0, or NaN when any input or state is non-finite (the combined finiteness
     * check) */
    const float nf = (u_eq - u_eq);
    /* non-finite values: unsaturated command, NaN when anything is non-finite (the saturation takes NaN to u_min) */
    const float u_eq_ck = u_eq + nf;
    /* saturation: applied command, limited to [u_min, u_max]; anti-windup: sgn(s) while integrating, 0 while the
     * integral would deepen saturation; decided on the command's binary32 pattern: a non-negative value's grows with
     * the value up to +inf's, a negative value's and a NaN's lie above it (unsigned comparisons, which a proof reads
     * exactly) */
    float dvg = dvh + dvl; /* the integral's increment, T k2 sgi */
    union {
        float value;
        uint32_t bits;
    } u_word = { u_eq_ck };
    if (u_word.bits <= 0x40C00000U) { /* within the limits: the value itself, and dvh + dvl */
    } else if (u_word.bits <= 0x7F800000U) { /* above u_max, +inf included */
        u_word.bits = 0x40C00000U;
        dvg = dvh;
    } else { /* below zero (-0 included) or a NaN */
        dvg = (u_word.bits == 0x80000000U) ? (dvg + nf) : (dvl + nf);
        u_word.bits = 0x00000000U;
    }
    const float u = u_word.value;

    /* baseline: position for the next difference */
    st->y_prev = y;
    /* baseline: filtered velocity */
    st->x2_f = x2n;
    /* eq. (23), forward Euler: STC integral; dvg includes nf (non-finite) after a non-finite input or state */
    st->v = dvg + v;

    return u;
}
