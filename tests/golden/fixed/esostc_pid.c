/*
 * esostc_pid.c -- PID baseline: step
 * Generated code: do not edit. Change the config and regenerate instead.
 *
 * generator:     esostc 0.6.1
 * config hash:   sha256:4e6a6ea6ba437a8d3737dd56360ebda44b06ef831511adafc173cb5b6cd66a3f
 * content hash:  sha256:9b82e96ba0deec24d1b2210c9ce70c2a627fa6059dbee84d0b8fb249b288a758
 * number format: fixed
 * method:        filtered difference, forward Euler at T = 0.001 s; Q-format int32, 32-bit partial products
 * source:        Extended-State-Observer-Based Super Twisting Control for Pneumatic
 *                Muscle Actuators, Actuators 2021, 10(2), 35 (each block that implements
 *                one of its equations names it).
 */

#include "esostc_pid.h"

#include <limits.h>

/* The integer semantics this file needs, checked: the exact-width int32_t and uint32_t of <stdint.h> (two's
 * complement, no padding: C99 7.18.1.1), and an unsigned int of at most 32 bits, so that uint32_t operands
 * are never promoted to a signed int (their sums and products wrap modulo 2^32). It shifts no negative
 * value right and converts no out-of-range value to a signed type: no arithmetic right shift is assumed. */
#if !defined(INT32_MAX) || !defined(UINT32_MAX)
#error "esostc_pid.c needs the exact-width int32_t and uint32_t of <stdint.h>"
#endif
#if (UINT_MAX > UINT32_MAX)
#error "esostc_pid.c needs an unsigned int of at most 32 bits (uint32_t must not promote to int)"
#endif

/*
 * Number format: every value is an int32_t raw integer in a Q format (fraction bits listed
 * at each assignment with the range proved for it, real and raw). A sum of products is formed
 * in uint32_t on offset operands (each operand minus the low end of its raw range, so never
 * negative) from 32-bit partial products, its constant folding in the offsets, the rounding
 * half and the sum's own offset; wrapping there is defined and the proved raw ranges keep the
 * sum's true value within 31 bits, so one unsigned right shift and one offset give the result,
 * rounded to nearest (halves up). No 64-bit type, no right shift of a signed value. Inputs
 * and states are limited to their proved ranges on entry, so any bit pattern in them is safe.
 */

/* (s >> n) + m: an offset unsigned sum back in its int32_t format (s >> n < 2^31, proved). */
static int32_t esostc_pid_q_out(uint32_t s, uint32_t n, int32_t m)
{
    const uint32_t q = s >> n;
    return (int32_t)q + m;
}

/* x + m as uint32_t, formed in int32_t (x + m in [0, 2^31), proved): an operand's offset form where its
 * whole range fits int32_t, so that an analyser's intervals see its range and not every uint32_t. */
static uint32_t esostc_pid_q_offset(int32_t x, int32_t m)
{
    const int32_t t = x + m;
    return (uint32_t)t;
}

/* The product of dy in vn: x * 2.83233 on the offset operand x = dy + 536870963, from three 16 x 16-bit partial
 * products of the halves of x (the low halves' product, below one unit of the sum, left out). */
static inline uint32_t esostc_pid_vn_dy_product(uint32_t x)
{
    return (((x >> 16U) * 46404U) * 4U)
        + (((x & 65535U) * 46404U) >> 14U)
        + (((x >> 16U) * 60766U) >> 14U);
}

/* The product of v_f in vn: x * 1.63746 on the offset operand x = v_f + 640258, from two 32-bit products. */
static inline uint32_t esostc_pid_vn_v_f_product(uint32_t x)
{
    const uint32_t xr = x >> 3U;
    return (xr * 13U) + ((xr * 1633U) >> 14U);
}

/* Limit x to [lo, hi]. */
static int32_t esostc_pid_q_clamp(int32_t x, int32_t lo, int32_t hi)
{
    return (x < lo) ? lo : ((x > hi) ? hi : x);
}


void esostc_pid_init(esostc_pid_state_t *st, int32_t y0_raw, int32_t u0_raw)
{
    /* input y0, measured position: Q0.31, limited to the declared range of y [-0.05, 0.2] m */
    const int32_t y0 = esostc_pid_q_clamp(y0_raw, -107374182, 429496730);
    /* input u0, pressure the valve holds: Q9.22, limited to the command range [u_min, u_max] [0, 6] bar */
    const int32_t u0 = esostc_pid_q_clamp(u0_raw, 0, 25165824);

    /* PID at rest: y_prev = y0 (no difference): initial y_prev, limited to its proved range; Q0.31, proved range
     * [-0.05, 0.2], raw [-107374182, 429496730] */
    st->y_prev = esostc_pid_q_clamp(y0, -644245120, 966367744);
    /* PID at rest: v_f = 0: initial v_f; Q8.23, proved range [0, 0], raw [0, 0] */
    st->v_f = 0;
    /* PID at rest: u = i_pid, so i_pid = u0 gives u = u0: initial i_pid, limited to its proved range; Q5.26, proved
     * range [0, 6], raw [0, 402653184] */
    st->i_pid = (esostc_pid_q_clamp(u0, -25165824, 50331648) * 16);
}

int32_t esostc_pid_step(esostc_pid_state_t *st,
                        int32_t y_raw,
                        int32_t r_raw,
                        int32_t r_dot_raw,
                        int32_t r_ddot_raw)
{
    /* input y: Q0.31, limited to its declared range [-0.05, 0.2] m */
    const int32_t y = esostc_pid_q_clamp(y_raw, -107374182, 429496730);
    /* input r: Q0.31, limited to its declared range [0, 0.2] m */
    const int32_t r = esostc_pid_q_clamp(r_raw, 0, 429496730);
    /* input r_dot: Q1.30, limited to its declared range [-0.5, 0.5] m/s */
    const int32_t r_dot = esostc_pid_q_clamp(r_dot_raw, -536870912, 536870912);
    (void)r_ddot_raw; /* part of the common step signature, not used by this law */
    /* state y_prev: Q0.31, limited to its proved range [-0.3, 0.45] m */
    const int32_t y_prev = esostc_pid_q_clamp(st->y_prev, -644245120, 966367744);
    /* state v_f: Q8.23, limited to its proved range [-0.0763248, 0.0797992] m/s */
    const int32_t v_f = esostc_pid_q_clamp(st->v_f, -640258, 669404);
    /* state i_pid: Q5.26, limited to its proved range [-6, 12] bar */
    const int32_t i_pid = esostc_pid_q_clamp(st->i_pid, -402653184, 805306368);

    /* PID: position error; Q0.31, proved range [-0.2, 0.25], raw [-429496731, 536870913]; sum in Q0.31, products r:
     * shift, y: shift */
    const int32_t e_i = r - y;
    /* PID: position difference over one period; Q1.30, proved range [-0.5, 0.5], raw [-536870963, 536870926]; sum in
     * Q0.31, products y: shift, y_prev: shift */
    const int32_t dy = esostc_pid_q_out(
        1610612865U
        + esostc_pid_q_offset(y, 107374182)
        - esostc_pid_q_offset(y_prev, 644245120),
        1U, -536870963);
    /* PID: velocity by filtered difference; Q8.23, proved range [-90.6971, 90.7], raw [-760822607, 760846417]; sum
     * in Q7.24, products dy: mul3, v_f: mul2 */
    const int32_t vn = esostc_pid_q_out(
        24U
        + esostc_pid_vn_dy_product(esostc_pid_q_offset(dy, 536870963))
        + esostc_pid_vn_v_f_product(esostc_pid_q_offset(v_f, 640258)),
        1U, -760822607);
    /* PID: derivative of the error (reference rate minus filtered y'); Q8.23, proved range [-91.2, 91.1971], raw
     * [-765040722, 765016912]; sum in Q7.24, products r_dot: shift, vn: shift */
    const int32_t ed = esostc_pid_q_out(
        3043338051U
        + (esostc_pid_q_offset(r_dot, 536870912) >> 6U)
        - (esostc_pid_q_offset(vn, 760822607) * 2U),
        1U, -765040722);
    /* PID: unsaturated command; Q9.22, proved range [-228.4, 244.394], raw [-957978718, 1025063772]; sum in Q8.23,
     * products e_i: mul1, ed: shift, i_pid: shift */
    const int32_t u_eq = esostc_pid_q_out(
        45U
        + ((esostc_pid_q_offset(e_i, 429496731) >> 5U) * 25U)
        + (esostc_pid_q_offset(ed, 765040722) * 2U)
        + (esostc_pid_q_offset(i_pid, 402653184) >> 3U),
        1U, -957978718);
    /* saturation: applied command, limited to [u_min, u_max]; Q9.22, proved range [0, 6], raw [0, 25165824] */
    const int32_t u = esostc_pid_q_clamp(u_eq, 0, 25165824);
    /* anti-windup: error while integrating, 0 while the integral would deepen saturation; Q0.31, proved range [-0.2,
     * 0.25], raw [-429496731, 536870913] */
    const int32_t e_g = (((u_eq > u) && (e_i > 0)) || ((u_eq < u) && (e_i < 0))) ? 0 : e_i;
    /* PID: position for the next difference; Q0.31, proved range [-0.05, 0.2], raw [-107374183, 429496731]; sum in
     * Q0.31, products y: shift */
    st->y_prev = y;
    /* PID: filtered velocity; Q8.23, proved range [-90.6971, 90.7], raw [-760822608, 760846418]; sum in Q8.23,
     * products vn: shift */
    st->v_f = vn;
    /* PID, forward Euler: integral term; Q5.26, proved range [-6.8, 13], raw [-456340275, 872415232]; sum in Q0.31,
     * products e_g: shift */
    st->i_pid = i_pid + esostc_pid_q_out(
        4U
        + (esostc_pid_q_offset(e_g, 429496731) * 4U),
        5U, -53687091);

    return u;
}
