/*
 * esostc_stc.c -- STC baseline (no observer): step
 * Generated code: do not edit. Change the config and regenerate instead.
 *
 * generator:     esostc 0.6.1
 * config hash:   sha256:e0add47287acfb960ff6fbb11907308a4ffa6320c240e104c785d471ddb805ed
 * content hash:  sha256:58c34441981edc7c151f7492719a37fc56e9338e32c436e49879b10b79d9976a
 * number format: fixed
 * method:        filtered difference, forward Euler at T = 0.001 s; Q-format int32, 32-bit partial products
 * source:        Extended-State-Observer-Based Super Twisting Control for Pneumatic
 *                Muscle Actuators, Actuators 2021, 10(2), 35 (each block that implements
 *                one of its equations names it).
 */

#include "esostc_stc.h"

#include <limits.h>

/* The integer semantics this file needs, checked: the exact-width int32_t and uint32_t of <stdint.h> (two's
 * complement, no padding: C99 7.18.1.1), and an unsigned int of at most 32 bits, so that uint32_t operands
 * are never promoted to a signed int (their sums and products wrap modulo 2^32). It shifts no negative
 * value right and converts no out-of-range value to a signed type: no arithmetic right shift is assumed. */
#if !defined(INT32_MAX) || !defined(UINT32_MAX)
#error "esostc_stc.c needs the exact-width int32_t and uint32_t of <stdint.h>"
#endif
#if (UINT_MAX > UINT32_MAX)
#error "esostc_stc.c needs an unsigned int of at most 32 bits (uint32_t must not promote to int)"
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
static int32_t esostc_stc_q_out(uint32_t s, uint32_t n, int32_t m)
{
    const uint32_t q = s >> n;
    return (int32_t)q + m;
}

/* x + m as uint32_t, formed in int32_t (x + m in [0, 2^31), proved): an operand's offset form where its
 * whole range fits int32_t, so that an analyser's intervals see its range and not every uint32_t. */
static uint32_t esostc_stc_q_offset(int32_t x, int32_t m)
{
    const int32_t t = x + m;
    return (uint32_t)t;
}

/* The product of u0 in v_init_t3: x * 12.55 on the offset operand x = u0, from all four 16 x 16-bit partial products
 * of the halves of x. */
static inline uint32_t esostc_stc_v_init_t3_u0_product(uint32_t x)
{
    return (((x >> 16U) * 51404U) * 16U)
        + (((x & 65535U) * 51404U) >> 12U)
        + (((x >> 16U) * 52429U) >> 12U)
        + (((x & 65535U) * 52429U) >> 28U);
}

/* The product of dy in x2n: x * 3.07398 on the offset operand x = dy + 536870963, from three 16 x 16-bit partial
 * products of the halves of x (the low halves' product, below one unit of the sum, left out). */
static inline uint32_t esostc_stc_x2n_dy_product(uint32_t x)
{
    return (((x >> 16U) * 50364U) * 4U)
        + (((x & 65535U) * 50364U) >> 14U)
        + (((x >> 16U) * 4952U) >> 14U);
}

/* The product of x2_f in x2n: x * 1.21306 on the offset operand x = x2_f + 316331, from two 32-bit products. */
static inline uint32_t esostc_stc_x2n_x2_f_product(uint32_t x)
{
    const uint32_t xr = x >> 2U;
    return (xr * 4U) + ((xr * 13963U) >> 14U);
}

/* The product of ey in s: x * 0.679297 on the offset operand x = ey + 536870913, from three 16 x 16-bit partial
 * products of the halves of x (the low halves' product, below one unit of the sum, left out). */
static inline uint32_t esostc_stc_s_ey_product(uint32_t x)
{
    return ((x >> 16U) * 44518U) + (((x & 65535U) * 44518U) >> 16U) + (((x >> 16U) * 26214U) >> 16U);
}

/* The product of ssq in u_eq: x * 162.575 on the offset operand x = ssq + 508440, from two 32-bit products. */
static inline uint32_t esostc_stc_u_eq_ssq_product(uint32_t x)
{
    return (x * 162U) + ((x * 2356U) >> 12U);
}

/* The product of u_eq_t2 in u_eq: x * 27.7131 on the offset operand x = u_eq_t2 + 32297040, from three 16 x 16-bit
 * partial products of the halves of x (the low halves' product, below one unit of the sum, left out). */
static inline uint32_t esostc_stc_u_eq_u_eq_t2_product(uint32_t x)
{
    return (((x >> 16U) * 56756U) * 32U)
        + (((x & 65535U) * 56756U) >> 11U)
        + (((x >> 16U) * 34465U) >> 11U);
}

/* The product of w in u_eq: x * 1.2749 on the offset operand x = w + 321073984, from three 16 x 16-bit partial
 * products of the halves of x (the low halves' product, below one unit of the sum, left out). */
static inline uint32_t esostc_stc_u_eq_w_product(uint32_t x)
{
    return (((x >> 16U) * 41775U) * 2U)
        + (((x & 65535U) * 41775U) >> 15U)
        + (((x >> 16U) * 61358U) >> 15U);
}

/* s * x for s in {-1, 0, 1}: a conditional negation (x is never INT32_MIN). */
static int32_t esostc_stc_q_mul_sign(int32_t s, int32_t x)
{
    return (s > 0) ? x : ((s < 0) ? -x : 0);
}

/* Limit x to [lo, hi]. */
static int32_t esostc_stc_q_clamp(int32_t x, int32_t lo, int32_t hi)
{
    return (x < lo) ? lo : ((x > hi) ? hi : x);
}

/* |x| as uint32_t; x is never INT32_MIN (every value's proved raw range is symmetric-bounded). */
static uint32_t esostc_stc_q_abs(int32_t x)
{
    const int32_t nx = (x < 0) ? -x : x;
    return (uint32_t)nx;
}

/* sgn(x) in {-1, 0, 1} without a branch on the data (sign bits of x and of -x). */
static int32_t esostc_stc_q_sgn(int32_t x)
{
    const uint32_t ux = (uint32_t)x;
    const uint32_t neg = ux >> 31U;
    const uint32_t pos = (0U - ux) >> 31U;
    return (int32_t)pos - (int32_t)neg;
}

/* sqrt(n) * 2^3, rounded, without a loop (0 for n = 0): a = n 4^k normalised into [2^30, 2^32),
 * a table root y0 of a's segment, one Newton step with its second-order term,
 * sqrt(a) = y0 + d - d^2 / (2 y0) with d = (a - y0^2) / (2 y0), within 0.139 of sqrt(a) before
 * the final rounded shift by 3 + k. */
static int32_t esostc_stc_q_sqrt(uint32_t n)
{
    /* per segment of [2^30, 2^32) (i < 16: [(i + 16) 2^26, (i + 17) 2^26), else [i 2^27, (i + 1) 2^27)):
     * the root of its midpoint rounded to an integer y0 in [2^15, 2^16), and round(2^30 / y0) */
    static const uint16_t root_table[32] = {
        33276U, 34270U, 35235U, 36175U, 37091U, 37985U, 38858U, 39712U, 40548U, 41368U,
        42171U, 42959U, 43733U, 44494U, 45242U, 45977U, 47059U, 48465U, 49830U, 51159U,
        52454U, 53719U, 54954U, 56162U, 57344U, 58503U, 59639U, 60753U, 61848U, 62924U,
        63982U, 65022U
    };
    static const uint16_t inv_table[32] = {
        32268U, 31332U, 30474U, 29682U, 28949U, 28268U, 27632U, 27038U, 26481U, 25956U,
        25462U, 24995U, 24552U, 24132U, 23733U, 23354U, 22817U, 22155U, 21548U, 20988U,
        20470U, 19988U, 19539U, 19119U, 18725U, 18354U, 18004U, 17674U, 17361U, 17064U,
        16782U, 16514U
    };
    uint32_t root = 0U;
    if (n > 0U) {
        uint32_t a = n;
        uint32_t k = 0U;
        if (a < 65536U) {
            a <<= 16U;
            k += 8U;
        }
        if (a < 16777216U) {
            a <<= 8U;
            k += 4U;
        }
        if (a < 268435456U) {
            a <<= 4U;
            k += 2U;
        }
        if (a < 1073741824U) {
            a <<= 2U;
            k += 1U;
        }
        {
            /* a in [2^30, 2^32): its segment i in [0, 31] */
            const uint32_t i = (a < 2147483648U) ? ((a >> 26U) - 16U) : (a >> 27U);
            const uint32_t y0 = (uint32_t)root_table[i];
            const uint32_t inv = (uint32_t)inv_table[i];
            /* r = a - y0^2 in (-2^27, 2^27), offset and cut: t = (r + 2^27) >> 11, t * inv < 2^32 */
            const uint32_t t = ((a - (y0 * y0)) + 134217728U) >> 11U;
            /* d = r / (2 y0) with 6 fraction bits, |d| < 2^15.1 (modulo 2^32: a negative d wraps) */
            const uint32_t d = ((t * inv) >> 14U) - (inv << 2U);
            /* d^2 / (2 y0): d * d < 2^31 equals d^2 modulo 2^32 whatever d's sign */
            const uint32_t c = (((d * d) >> 16U) * inv) >> 21U;
            /* rounded right shift by 3 + k: (x >> (s - 1) + 1) >> 1 is (x + 2^(s - 1)) >> s */
            const uint32_t s1 = 2U + k;
            root = ((((((y0 << 6U) + d) - c) >> s1) + 1U) >> 1U);
        }
    }
    return (int32_t)root;
}

void esostc_stc_init(esostc_stc_state_t *st, int32_t y0_raw, int32_t u0_raw)
{
    /* input y0, measured position: Q0.31, limited to the declared range of y [-0.05, 0.2] m */
    const int32_t y0 = esostc_stc_q_clamp(y0_raw, -107374182, 429496730);
    /* input u0, pressure the valve holds: Q6.25, limited to the command range [u_min, u_max] [0, 6] bar */
    const int32_t u0 = esostc_stc_q_clamp(u0_raw, 0, 201326592);

    /* baseline at rest: y_prev = y0 (no difference): initial y_prev, limited to its proved range; Q0.31, proved
     * range [-0.05, 0.2], raw [-107374182, 429496730] */
    st->y_prev = esostc_stc_q_clamp(y0, -644245120, 966367744);
    /* baseline at rest: x2_f = 0: initial x2_f; Q9.22, proved range [0, 0], raw [0, 0] */
    st->x2_f = 0;
    /* eq. (23) at s = 0: u = -v / g0, so v = -g0 u0 gives u = u0: initial v, limited to its proved range; Q11.20,
     * proved range [-602.4, 0], raw [-631662183, 1]; sum in Q9.22, products u0: mul4 */
    const int32_t v_init_t3 = esostc_stc_q_out(
        2526648734U
        - esostc_stc_v_init_t3_u0_product((uint32_t)u0),
        2U, -631662183);
    /* eq. (23) at s = 0: u = -v / g0, so v = -g0 u0 gives u = u0: initial v, limited to its proved range; Q12.19,
     * proved range [-602.4, 0], raw [-315831091, 1] */
    st->v = esostc_stc_q_out(
        esostc_stc_q_offset(esostc_stc_q_clamp(v_init_t3, -1263324416, 631662208), 631662183),
        1U, -315831091);
}

int32_t esostc_stc_step(esostc_stc_state_t *st,
                        int32_t y_raw,
                        int32_t r_raw,
                        int32_t r_dot_raw,
                        int32_t r_ddot_raw)
{
    /* input y: Q0.31, limited to its declared range [-0.05, 0.2] m */
    const int32_t y = esostc_stc_q_clamp(y_raw, -107374182, 429496730);
    /* input r: Q0.31, limited to its declared range [0, 0.2] m */
    const int32_t r = esostc_stc_q_clamp(r_raw, 0, 429496730);
    /* input r_dot: Q1.30, limited to its declared range [-0.5, 0.5] m/s */
    const int32_t r_dot = esostc_stc_q_clamp(r_dot_raw, -536870912, 536870912);
    /* input r_ddot: Q5.26, limited to its declared range [-10, 10] m/s^2 */
    const int32_t r_ddot = esostc_stc_q_clamp(r_ddot_raw, -671088640, 671088640);
    /* state y_prev: Q0.31, limited to its proved range [-0.3, 0.45] m */
    const int32_t y_prev = esostc_stc_q_clamp(st->y_prev, -644245120, 966367744);
    /* state x2_f: Q9.22, limited to its proved range [-0.0754192, 0.0765293] m/s */
    const int32_t x2_f = esostc_stc_q_clamp(st->x2_f, -316331, 320987);
    /* state v: Q12.19, limited to its proved range [-1204.8, 602.4] m/s^2 */
    const int32_t v = esostc_stc_q_clamp(st->v, -631662208, 315831104);

    /* baseline: position difference over one period; Q1.30, proved range [-0.5, 0.5], raw [-536870963, 536870926];
     * sum in Q0.31, products y: shift, y_prev: shift */
    const int32_t dy = esostc_stc_q_out(
        1610612865U
        + esostc_stc_q_offset(y, 107374182)
        - esostc_stc_q_offset(y_prev, 644245120),
        1U, -536870963);
    /* baseline: velocity by filtered difference; Q9.22, proved range [-196.78, 196.781], raw [-825356960,
     * 825359728]; sum in Q8.23, products dy: mul3, x2_f: mul2 */
    const int32_t x2n = esostc_stc_q_out(
        13U
        + esostc_stc_x2n_dy_product(esostc_stc_q_offset(dy, 536870963))
        + esostc_stc_x2n_x2_f_product(esostc_stc_q_offset(x2_f, 316331)),
        1U, -825356960);
    /* eq. (19): velocity error; Q9.22, proved range [-197.28, 197.281], raw [-827454113, 827456881]; sum in Q8.23,
     * products r_dot: shift, x2n: shift */
    const int32_t e2 = esostc_stc_q_out(
        8388611U
        - (esostc_stc_q_offset(r_dot, 536870912) >> 7U)
        + (esostc_stc_q_offset(x2n, 825356960) * 2U),
        1U, -827454113);
    /* eq. (19): position error; Q0.31, proved range [-0.25, 0.2], raw [-536870913, 429496731]; sum in Q0.31,
     * products r: shift, y: shift */
    const int32_t ey = -r + y;
    /* eq. (19): sliding variable; Q9.22, proved range [-240.755, 232.061], raw [-1009801481, 973334776]; sum in
     * Q8.23, products e2: shift, ey: mul3 */
    const int32_t s = esostc_stc_q_out(
        5U
        + (esostc_stc_q_offset(e2, 827454113) * 2U)
        + esostc_stc_s_ey_product(esostc_stc_q_offset(ey, 536870913)),
        1U, -1009801481);
    /* eq. (23): sgn(s), with sgn(0) = 0; Q31.0, proved range [-1, 1], raw [-1, 1] */
    const int32_t sg = esostc_stc_q_sgn(s);
    /* eq. (23): |s|^(1/2) sgn(s); Q16.15, proved range [0, 15.5163], raw [0, 508440] */
    const int32_t ssq_t1 = esostc_stc_q_sqrt((esostc_stc_q_abs(s) << 2U));
    /* eq. (23): |s|^(1/2) sgn(s); Q16.15, proved range [-15.5163, 15.5163], raw [-508440, 508440] */
    const int32_t ssq = esostc_stc_q_mul_sign(sg, ssq_t1);
    /* eq. (23): feed-forward minus integral; Q12.19, proved range [-612.4, 1214.8], raw [-321073984, 636905089]; sum
     * in Q10.21, products r_ddot: shift, v: shift */
    const int32_t w = esostc_stc_q_out(
        3789973250U
        + (esostc_stc_q_offset(r_ddot, 671088640) >> 5U)
        - (esostc_stc_q_offset(v, 631662208) * 4U),
        2U, -321073984);
    /* eq. (23) without d_hat: unsaturated command (e2 limited to [-7.70021, 7.70021], where the command saturates
     * either way); Q9.22, proved range [-7.70021, 7.70021], raw [-32297040, 32297041] */
    const int32_t u_eq_t2 = esostc_stc_q_clamp(e2, -32297040, 32297041);
    /* eq. (23) without d_hat: unsaturated command (e2 limited to [-7.70021, 7.70021], where the command saturates
     * either way); Q6.25, proved range [-20.6686, 26.6686], raw [-693524932, 894851520]; sum in Q5.26, products ssq:
     * mul2, u_eq_t2: mul3, w: mul3 */
    const int32_t u_eq = esostc_stc_q_out(
        1955424864U
        - esostc_stc_u_eq_ssq_product(esostc_stc_q_offset(ssq, 508440))
        - esostc_stc_u_eq_u_eq_t2_product(esostc_stc_q_offset(u_eq_t2, 32297040))
        + esostc_stc_u_eq_w_product(esostc_stc_q_offset(w, 321073984)),
        1U, -693524932);
    /* saturation: applied command, limited to [u_min, u_max]; Q6.25, proved range [0, 6], raw [0, 201326592] */
    const int32_t u = esostc_stc_q_clamp(u_eq, 0, 201326592);
    /* anti-windup: sgn(s) while integrating, 0 while the integral would deepen saturation; Q31.0, proved range [-1,
     * 1], raw [-1, 1] */
    const int32_t sgi = (((u_eq > u) && (sg < 0)) || ((u_eq < u) && (sg > 0))) ? 0 : sg;
    /* baseline: position for the next difference; Q0.31, proved range [-0.05, 0.2], raw [-107374183, 429496731]; sum
     * in Q0.31, products y: shift */
    st->y_prev = y;
    /* baseline: filtered velocity; Q9.22, proved range [-196.78, 196.781], raw [-825356961, 825359729]; sum in
     * Q9.22, products x2n: shift */
    st->x2_f = x2n;
    /* eq. (23), forward Euler: STC integral; Q12.19, proved range [-1204.99, 602.594], raw [-631763711, 315932607];
     * sum in Q12.19, products sgi: mul1 */
    st->v = v + esostc_stc_q_out(
        1U
        + (esostc_stc_q_offset(sgi, 1) * 101502U),
        0U, -101503);

    return u;
}
