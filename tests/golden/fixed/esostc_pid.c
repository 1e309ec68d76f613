/*
 * esostc_pid.c -- PID baseline: step
 * Generated code: do not edit. Change the config and regenerate instead.
 *
 * generator:     esostc 0.2.0
 * config hash:   sha256:4e6a6ea6ba437a8d3737dd56360ebda44b06ef831511adafc173cb5b6cd66a3f
 * content hash:  sha256:8e3672a639547177d154580c07168d8e24937779699b94b85f44c530765a4fcc
 * number format: fixed
 * method:        filtered difference, forward Euler at T = 0.001 s; Q-format int32, 32-bit partial products
 * source:        Extended-State-Observer-Based Super Twisting Control for Pneumatic
 *                Muscle Actuators, Actuators 2021, 10(2), 35 (equation numbers below).
 */

#include "esostc_pid.h"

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

    /* PID at rest: y_prev = y0 (no difference): initial y_prev, limited to its proved range; Q0.31, proved range [-0.05, 0.2], raw [-107374182, 429496730] */
    st->y_prev = esostc_pid_q_clamp(y0, -671088640, 973078528);
    /* PID at rest: v_f = 0: initial v_f; Q8.23, proved range [0, 0], raw [0, 0] */
    st->v_f = 0;
    /* PID at rest: u = i_pid, so i_pid = u0 gives u = u0: initial i_pid, limited to its proved range; Q5.26, proved range [0, 6], raw [0, 402653184] */
    st->i_pid = (esostc_pid_q_clamp(u0, -25165824, 50331648) * 16);
}

int32_t esostc_pid_step(esostc_pid_state_t *st, int32_t y_raw, int32_t r_raw, int32_t r_dot_raw, int32_t r_ddot_raw)
{
    /* input y: Q0.31, limited to its declared range [-0.05, 0.2] m */
    const int32_t y = esostc_pid_q_clamp(y_raw, -107374182, 429496730);
    /* input r: Q0.31, limited to its declared range [0, 0.2] m */
    const int32_t r = esostc_pid_q_clamp(r_raw, 0, 429496730);
    /* input r_dot: Q1.30, limited to its declared range [-0.5, 0.5] m/s */
    const int32_t r_dot = esostc_pid_q_clamp(r_dot_raw, -536870912, 536870912);
    (void)r_ddot_raw; /* part of the common step signature, not used by this law */
    /* state y_prev: Q0.31, limited to its proved range [-0.3125, 0.453125] m */
    const int32_t y_prev = esostc_pid_q_clamp(st->y_prev, -671088640, 973078528);
    /* state v_f: Q8.23, limited to its proved range [-0.078125, 0.0820312] m/s */
    const int32_t v_f = esostc_pid_q_clamp(st->v_f, -655360, 688128);
    /* state i_pid: Q5.26, limited to its proved range [-6, 12] bar */
    const int32_t i_pid = esostc_pid_q_clamp(st->i_pid, -402653184, 805306368);

    /* PID: position error; Q0.31, proved range [-0.2, 0.25], raw [-429496731, 536870913]; sum in Q0.31, products r: shift, y: shift */
    const int32_t e_i = r - y;
    /* PID: position difference over one period; Q1.30, proved range [-0.503125, 0.5125], raw [-540226355, 550292686]; sum in Q0.31, products y: shift, y_prev: shift */
    const int32_t dy = esostc_pid_q_out(1644167169U + ((uint32_t)y + 107374182U) - ((uint32_t)y_prev + 671088640U), 1U, -540226355);
    /* PID: velocity by filtered difference; Q8.23, proved range [-91.2651, 92.9677], raw [-765586765, 779869189]; sum in Q7.24, products dy: mul3, v_f: mul2 */
    const int32_t vn = esostc_pid_q_out(24U + ((((((uint32_t)dy + 540226355U) >> 16U) * 46404U) * 4U) + (((((uint32_t)dy + 540226355U) & 65535U) * 46404U) >> 14U) + (((((uint32_t)dy + 540226355U) >> 16U) * 60766U) >> 14U)) + (((((uint32_t)v_f + 655360U) >> 3U) * 13U) + (((((uint32_t)v_f + 655360U) >> 3U) * 1633U) >> 14U)), 1U, -765586765);
    /* PID: derivative of the error (reference rate minus filtered y'); Q8.23, proved range [-93.4677, 91.7651], raw [-784063494, 769781070]; sum in Q7.24, products r_dot: shift, vn: shift */
    const int32_t ed = esostc_pid_q_out(3090911911U + (((uint32_t)r_dot + 536870912U) >> 6U) - (((uint32_t)vn + 765586765U) * 2U), 1U, -784063494);
    /* PID: unsaturated command; Q9.22, proved range [-232.935, 245.53], raw [-977001490, 1029827930]; sum in Q8.23, products e_i: mul1, ed: shift, i_pid: shift */
    const int32_t u_eq = esostc_pid_q_out(45U + ((((uint32_t)e_i + 429496731U) >> 5U) * 25U) + (((uint32_t)ed + 784063494U) * 2U) + (((uint32_t)i_pid + 402653184U) >> 3U), 1U, -977001490);
    /* saturation: applied command, limited to [u_min, u_max]; Q9.22, proved range [0, 6], raw [0, 25165824] */
    const int32_t u = esostc_pid_q_clamp(u_eq, 0, 25165824);
    /* anti-windup: error while integrating, 0 while the integral would deepen saturation; Q0.31, proved range [-0.2, 0.25], raw [-429496731, 536870913] */
    const int32_t e_g = (((u_eq > u) && (e_i > 0)) || ((u_eq < u) && (e_i < 0))) ? 0 : e_i;
    /* PID: position for the next difference; Q0.31, proved range [-0.05, 0.2], raw [-107374183, 429496731]; sum in Q0.31, products y: shift */
    st->y_prev = y;
    /* PID: filtered velocity; Q8.23, proved range [-91.2651, 92.9677], raw [-765586766, 779869190]; sum in Q8.23, products vn: shift */
    st->v_f = vn;
    /* PID, forward Euler: integral term; Q5.26, proved range [-6.8, 13], raw [-456340275, 872415232]; sum in Q0.31, products e_g: shift */
    st->i_pid = i_pid + esostc_pid_q_out(4U + (((uint32_t)e_g + 429496731U) * 4U), 5U, -53687091);

    return u;
}
