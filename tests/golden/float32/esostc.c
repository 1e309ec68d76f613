/*
 * esostc.c -- ESO-STC controller: step
 * Generated code: do not edit. Change the config and regenerate instead.
 *
 * generator:     esostc 0.6.1
 * config hash:   sha256:1d443e8f0a29c058e2290dae155f6562268970183e85db6d41c41be5aa2bb848
 * content hash:  sha256:8bf996996b3dc5e67d5a11ae1cc50504e1442e9d0971f5096f330f721c357796
 * number format: float32
 * method:        observer zoh at T = 0.001 s, spectral radius 0.992844 (limit 0.999000); STC integral forward Euler
 * source:        Extended-State-Observer-Based Super Twisting Control for Pneumatic
 *                Muscle Actuators, Actuators 2021, 10(2), 35 (each block that implements
 *                one of its equations names it).
 */

#include "esostc.h"

#include <float.h>
#include <math.h>
#include <stdint.h>

/* The command guard reads the command's bit pattern as a uint32_t: float must be IEEE-754 binary32
 * (<float.h> defines the three; the test of FLT_MANT_DIG lets a checker without the library's headers pass). */
#if defined(FLT_MANT_DIG)
#if (FLT_RADIX != 2) || (FLT_MANT_DIG != 24) || (FLT_MAX_EXP != 128)
#error "esostc.c needs float to be IEEE-754 binary32"
#endif
#endif

/* The non-finite handling below (x - x is NaN for a NaN or an infinity, every comparison with a NaN is
 * false, isfinite) needs IEEE-754 arithmetic; a value-unsafe optimisation mode would fold it away. */
#if defined(__FAST_MATH__)
#error "esostc.c needs IEEE-754 semantics: not with -ffast-math"
#endif
#if defined(__FINITE_MATH_ONLY__)
#if (__FINITE_MATH_ONLY__ != 0)
#error "esostc.c needs IEEE-754 semantics: not with -ffinite-math-only"
#endif
#endif

/*
 * Constants folded into the code below (float64 value -> binary32 literal):
 *   1/g0      = 0.0099601593625498006    -> 0.00996016f  (inverse nominal input gain)
 *   c1/g0     = 1.7320717131474104       -> 1.7320718f  (sliding slope over g0)
 *   beta2/g0  = 1394.4223107569721       -> 1394.4224f  (observer gain over g0)
 *   k1/g0     = 0.079382470119521903     -> 0.07938247f  (STC proportional gain over g0)
 *   T*k2/g0   = 0.0019282868525896302    -> 0.0019282869f  (Euler step of the STC integral, over g0)
 *   Ad[0][1]  = 0.00092344401297007243   -> 0.000923444f  (discrete observer matrix)
 *   Ad[1][1]  = 0.93318987474833592      -> 0.93318987f  (discrete observer matrix)
 *   Ad[2][1]/g0 = -0.0047416903565134332   -> -0.0047416906f  (discrete observer matrix, over g0)
 *   Bd[0][0]  = 4.7796997464112732e-05   -> 4.7797e-05f  (observer gain of q = d_bar + u)
 *   Bd[0][1]  = 0.17152867632247029      -> 0.17152868f  (observer gain of e = y - x1_hat)
 *   Bd[1][0]  = 0.09813395841462566      -> 0.09813396f  (observer gain of q = d_bar + u)
 *   Bd[1][1]  = 129.75822752760408       -> 129.75822f  (observer gain of e = y - x1_hat)
 *   Bd[2][0]/g0 = -0.0001609256005108761   -> -0.0001609256f  (observer gain of q = d_bar + u, over g0)
 *   Bd[2][1]/g0 = 9.1976495315743723       -> 9.19765f  (observer gain of e = y - x1_hat, over g0)
 */

void esostc_init(esostc_state_t *st, float y0, float u0)
{
    /* eq. (6) at rest: x1_hat = y0 (e = 0) */
    st->x1_hat = y0;
    /* eq. (6) at rest: x2_hat = 0 (x1' = 0) */
    st->x2_hat = 0.0f;
    /* eq. (7) at rest: d_hat = -g0 u0, the disturbance the held pressure balances; stored as d_bar = d_hat / g0 */
    st->d_bar = -((u0 > 0.0f) ? ((u0 < 6.0f) ? u0 : 6.0f) : 0.0f);
    /* eq. (23): v = 0, so that u = -d_hat / g0 = u0 at s = 0; stored as v_bar = v / g0 */
    st->v_bar = 0.0f;
}

bool esostc_state_is_finite(const esostc_state_t *st)
{
    return (isfinite(st->x1_hat) != 0)
        && (isfinite(st->x2_hat) != 0)
        && (isfinite(st->d_bar) != 0)
        && (isfinite(st->v_bar) != 0);
}

float esostc_step(esostc_state_t *st, float y, float r, float r_dot, float r_ddot)
{
    const float x1_hat = st->x1_hat;
    const float x2_hat = st->x2_hat;
    const float d_bar = st->d_bar;
    const float v_bar = st->v_bar;

    /* eq. (6)-(8): output error of the observer */
    const float e = y - x1_hat;
    /* eq. (19), (23): estimated velocity error */
    const float e2 = x2_hat - r_dot;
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
        dvh = 0.0019282869f;
    }
    if (s < 0.0f) {
        ssq = -sq;
        dvl = -0.0019282869f;
    }
    /* eq. (23): feed-forward minus integral and disturbance estimate (over g0, in bar) */
    const float w_bar = (0.00996016f*r_ddot) - (d_bar + v_bar);
    /* eq. (23): unsaturated command */
    const float u_eq = -(1394.4224f*e) - (1.7320718f*e2) - (0.07938247f*ssq) + w_bar;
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
    /* eq. (6)-(8), zoh: observer input: disturbance estimate plus applied command, in bar (u enters the observer
     * exactly where d_hat does) */
    const float q = d_bar + u;

    /* eq. (6)-(8), zoh: observer update of x1_hat (merged input q) */
    st->x1_hat = (0.17152868f*e) + (4.7797e-05f*q) + (0.000923444f*x2_hat) + x1_hat;
    /* eq. (6)-(8), zoh: observer update of x2_hat (merged input q) */
    st->x2_hat = (129.75822f*e) + (0.09813396f*q) + (0.93318987f*x2_hat);
    /* eq. (6)-(8), zoh: observer update of d_bar (merged input q) */
    st->d_bar = (9.19765f*e) - (0.0001609256f*q) - (0.0047416906f*x2_hat) + d_bar;
    /* eq. (23), forward Euler: STC integral; dvg includes nf (non-finite) after a non-finite input or state */
    st->v_bar = dvg + v_bar;

    return u;
}
