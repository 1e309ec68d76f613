/*
 * esostc_pid.c -- PID baseline: step
 * Generated code: do not edit. Change the config and regenerate instead.
 *
 * generator:     esostc 0.6.1
 * config hash:   sha256:f7eb793859554987560693288e5138b158d9691d0b56da862880c413d9714b38
 * content hash:  sha256:d01be53009fd377ab74e4f58e9ddd58508e89445a6376d2de994304faae7e15c
 * number format: float32
 * method:        filtered difference, forward Euler at T = 0.001 s
 * source:        Extended-State-Observer-Based Super Twisting Control for Pneumatic
 *                Muscle Actuators, Actuators 2021, 10(2), 35 (each block that implements
 *                one of its equations names it).
 */

#include "esostc_pid.h"

#include <float.h>
#include <math.h>
#include <stdint.h>

/* The command guard reads the command's bit pattern as a uint32_t: float must be IEEE-754 binary32
 * (<float.h> defines the three; the test of FLT_MANT_DIG lets a checker without the library's headers pass). */
#if defined(FLT_MANT_DIG)
#if (FLT_RADIX != 2) || (FLT_MANT_DIG != 24) || (FLT_MAX_EXP != 128)
#error "esostc_pid.c needs float to be IEEE-754 binary32"
#endif
#endif

/* The non-finite handling below (x - x is NaN for a NaN or an infinity, every comparison with a NaN is
 * false, isfinite) needs IEEE-754 arithmetic; a value-unsafe optimisation mode would fold it away. */
#if defined(__FAST_MATH__)
#error "esostc_pid.c needs IEEE-754 semantics: not with -ffast-math"
#endif
#if defined(__FINITE_MATH_ONLY__)
#if (__FINITE_MATH_ONLY__ != 0)
#error "esostc_pid.c needs IEEE-754 semantics: not with -ffinite-math-only"
#endif
#endif

/*
 * Constants folded into the code below (float64 value -> binary32 literal):
 *   a_d       = 0.81873075307798182      -> 0.8187308f  (derivative filter pole exp(-T/derivative_tau))
 *   ki*T      = 4                        -> 4.0f  (Euler step of the integral)
 */

void esostc_pid_init(esostc_pid_state_t *st, float y0, float u0)
{
    /* PID at rest: y_prev = y0 (no difference) */
    st->y_prev = y0;
    /* PID at rest: v_f = 0 */
    st->v_f = 0.0f;
    /* PID at rest: u = i_pid, so i_pid = u0 gives u = u0 */
    st->i_pid = ((u0 > 0.0f) ? ((u0 < 6.0f) ? u0 : 6.0f) : 0.0f);
}

bool esostc_pid_state_is_finite(const esostc_pid_state_t *st)
{
    return (isfinite(st->y_prev) != 0)
        && (isfinite(st->v_f) != 0)
        && (isfinite(st->i_pid) != 0);
}

float esostc_pid_step(esostc_pid_state_t *st, float y, float r, float r_dot, float r_ddot)
{
    const float y_prev = st->y_prev;
    const float v_f = st->v_f;
    const float i_pid = st->i_pid;

    /* PID: position error */
    const float e_i = r - y;
    /* PID: position difference over one period */
    const float dy = y - y_prev;
    /* PID: velocity by filtered difference */
    const float vn = (181.26924f*dy) + (0.8187308f*v_f);
    /* PID: derivative of the error (reference rate minus filtered y') */
    const float ed = r_dot - vn;
    /* PID: unsaturated command */
    const float u_eq = (200.0f*e_i) + (2.0f*ed) + i_pid;
    /* non-finite values: x - x of u_eq, r_ddot: 0, or NaN when any input or state is non-finite (the combined
     * finiteness check) */
    const float nf = ((u_eq - u_eq) + (r_ddot - r_ddot));
    /* non-finite values: unsaturated command, NaN when anything is non-finite (the saturation takes NaN to u_min) */
    const float u_eq_ck = u_eq + nf;
    /* saturation: applied command, limited to [u_min, u_max] */
    const float u = ((u_eq_ck > 0.0f) ? ((u_eq_ck < 6.0f) ? u_eq_ck : 6.0f) : 0.0f);
    /* anti-windup: error while integrating, 0 while the integral would deepen saturation */
    const float e_g = (((u_eq_ck - u) * e_i) > 0.0f) ? 0.0f : e_i;

    /* PID: position for the next difference */
    st->y_prev = y;
    /* PID: filtered velocity */
    st->v_f = vn;
    /* PID, forward Euler: integral term; non-finite (nf) after a non-finite input or state */
    st->i_pid = (4.0f*e_g) + (i_pid + nf);

    /* command guard: the command's bit pattern one of [0x00000000U, 0x40C00000U], the patterns of [u_min, u_max],
     * else u_min. The saturation above already does so at run time (a NaN fails its comparisons); the unsigned
     * comparison lets the range proof (esostc prove) hold for every input, NaN included */
    union {
        float value;
        uint32_t bits;
    } u_word = { u };
    if (u_word.bits > 0x40C00000U) {
        u_word.bits = 0x00000000U;
    }
    return u_word.value;
}
