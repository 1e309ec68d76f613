/*
 * esostc.c -- ESO-STC controller: step
 * Generated code: do not edit. Change the config and regenerate instead.
 *
 * generator:     esostc 0.6.1
 * config hash:   sha256:fa9a127b07c176ff341118ee72cb2be4e0a6677224e01d1a022355e92f5c1c64
 * content hash:  sha256:99b5c5c0981e1b84dea4034da7b771d6a25625da12839979cb325a5915860794
 * number format: fixed
 * method:        observer zoh at T = 0.001 s, spectral radius 0.992844 (limit 0.999000); STC integral forward Euler;
 *                Q-format int32, 32-bit partial products
 * source:        Extended-State-Observer-Based Super Twisting Control for Pneumatic
 *                Muscle Actuators, Actuators 2021, 10(2), 35 (each block that implements
 *                one of its equations names it).
 */

#include "esostc.h"

#include <limits.h>

/* The integer semantics this file needs, checked: the exact-width int32_t and uint32_t of <stdint.h> (two's
 * complement, no padding: C99 7.18.1.1), and an unsigned int of at most 32 bits, so that uint32_t operands
 * are never promoted to a signed int (their sums and products wrap modulo 2^32). It shifts no negative
 * value right and converts no out-of-range value to a signed type: no arithmetic right shift is assumed. */
#if !defined(INT32_MAX) || !defined(UINT32_MAX)
#error "esostc.c needs the exact-width int32_t and uint32_t of <stdint.h>"
#endif
#if (UINT_MAX > UINT32_MAX)
#error "esostc.c needs an unsigned int of at most 32 bits (uint32_t must not promote to int)"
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
static int32_t esostc_q_out(uint32_t s, uint32_t n, int32_t m)
{
    const uint32_t q = s >> n;
    return (int32_t)q + m;
}

/* x + m as uint32_t, formed in int32_t (x + m in [0, 2^31), proved): an operand's offset form where its
 * whole range fits int32_t, so that an analyser's intervals see its range and not every uint32_t. */
static uint32_t esostc_q_offset(int32_t x, int32_t m)
{
    const int32_t t = x + m;
    return (uint32_t)t;
}

/* The product of ey in s: x * 2.71719 on the offset operand x = ey + 536870913, from three 16 x 16-bit partial
 * products of the halves of x (the low halves' product, below one unit of the sum, left out). */
static inline uint32_t esostc_s_ey_product(uint32_t x)
{
    return (((x >> 16U) * 44518U) * 4U)
        + (((x & 65535U) * 44518U) >> 14U)
        + (((x >> 16U) * 26214U) >> 14U);
}

/* The product of r_ddot in w_bar: x * 0.0199203 on the offset operand x = r_ddot + 671088640, from two 32-bit
 * products. */
static inline uint32_t esostc_w_bar_r_ddot_product(uint32_t x)
{
    const uint32_t xr = x >> 8U;
    return (xr * 5U) + ((xr * 51U) >> 9U);
}

/* The product of e2 in u_eq: x * 0.108254 on the offset operand x = e2 + 691131521, from two 32-bit products. */
static inline uint32_t esostc_u_eq_e2_product(uint32_t x)
{
    const uint32_t xr = x >> 10U;
    return (xr * 110U) + ((xr * 1746U) >> 11U);
}

/* The product of ssq in u_eq: x * 81.2876 on the offset operand x = ssq + 435305, from two 32-bit products. */
static inline uint32_t esostc_u_eq_ssq_product(uint32_t x)
{
    return (x * 81U) + ((x * 1178U) >> 12U);
}

/* The product of u_eq_t2 in u_eq: x * 87.1514 on the offset operand x = u_eq_t2 + 10775439, from three 16 x 16-bit
 * partial products of the halves of x (the low halves' product, below one unit of the sum, left out). */
static inline uint32_t esostc_u_eq_u_eq_t2_product(uint32_t x)
{
    return (((x >> 16U) * 44621U) * 128U)
        + (((x & 65535U) * 44621U) >> 9U)
        + (((x >> 16U) * 33682U) >> 9U);
}

/* The product of e in x1_hat_next: x * 2.74446 on the offset operand x = e + 536870964, from two 32-bit products. */
static inline uint32_t esostc_x1_hat_next_e_product(uint32_t x)
{
    const uint32_t xr = x >> 7U;
    return (xr * 351U) + ((xr * 149U) >> 9U);
}

/* The product of e in x2_hat_next: x * 2.02747 on the offset operand x = e + 536870964, from two 32-bit products. */
static inline uint32_t esostc_x2_hat_next_e_product(uint32_t x)
{
    const uint32_t xr = x >> 9U;
    return (xr * 1038U) + ((xr * 135U) >> 11U);
}

/* The product of e in d_bar_next: x * 2.29941 on the offset operand x = e + 536870964, from two 32-bit products. */
static inline uint32_t esostc_d_bar_next_e_product(uint32_t x)
{
    const uint32_t xr = x >> 7U;
    return (xr * 294U) + ((xr * 166U) >> 9U);
}

/* s * x for s in {-1, 0, 1}: a conditional negation (x is never INT32_MIN). */
static int32_t esostc_q_mul_sign(int32_t s, int32_t x)
{
    return (s > 0) ? x : ((s < 0) ? -x : 0);
}

/* Limit x to [lo, hi]. */
static int32_t esostc_q_clamp(int32_t x, int32_t lo, int32_t hi)
{
    return (x < lo) ? lo : ((x > hi) ? hi : x);
}

/* |x| as uint32_t; x is never INT32_MIN (every value's proved raw range is symmetric-bounded). */
static uint32_t esostc_q_abs(int32_t x)
{
    const int32_t nx = (x < 0) ? -x : x;
    return (uint32_t)nx;
}

/* sgn(x) in {-1, 0, 1} without a branch on the data (sign bits of x and of -x). */
static int32_t esostc_q_sgn(int32_t x)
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
static int32_t esostc_q_sqrt(uint32_t n)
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

void esostc_init(esostc_state_t *st, int32_t y0_raw, int32_t u0_raw)
{
    /* input y0, measured position: Q1.30, limited to the declared range of y [-0.05, 0.2] m */
    const int32_t y0 = esostc_q_clamp(y0_raw, -53687091, 214748365);
    /* input u0, pressure the valve holds: Q6.25, limited to the command range [u_min, u_max] [0, 6] bar */
    const int32_t u0 = esostc_q_clamp(u0_raw, 0, 201326592);

    /* eq. (6) at rest: x1_hat = y0 (e = 0): initial x1_hat, limited to its proved range; Q1.30, proved range [-0.05,
     * 0.2], raw [-53687091, 214748365] */
    st->x1_hat = esostc_q_clamp(y0, -322122560, 483183872);
    /* eq. (6) at rest: x2_hat = 0 (x1' = 0): initial x2_hat; Q8.23, proved range [0, 0], raw [0, 0] */
    st->x2_hat = 0;
    /* eq. (7) at rest: d_hat = -g0 u0, the disturbance the held pressure balances; stored as d_bar = d_hat / g0:
     * initial d_bar, limited to its proved range; Q4.27, proved range [-6, 0], raw [-805306369, 1]; sum in Q4.27,
     * products u0: shift */
    const int32_t d_bar_init_t3 = -(u0 * 4);
    /* eq. (7) at rest: d_hat = -g0 u0, the disturbance the held pressure balances; stored as d_bar = d_hat / g0:
     * initial d_bar, limited to its proved range; Q6.25, proved range [-6, 0], raw [-201326592, 0] */
    st->d_bar = esostc_q_out(
        esostc_q_offset(esostc_q_clamp(d_bar_init_t3, -1610612736, 805306368), 805306370),
        2U, -201326592);
    /* eq. (23): v = 0, so that u = -d_hat / g0 = u0 at s = 0; stored as v_bar = v / g0: initial v_bar; Q0.31, proved
     * range [0, 0], raw [0, 0] */
    st->v_bar = 0;
}

int32_t esostc_step(esostc_state_t *st,
                    int32_t y_raw,
                    int32_t r_raw,
                    int32_t r_dot_raw,
                    int32_t r_ddot_raw)
{
    /* input y: Q1.30, limited to its declared range [-0.05, 0.2] m */
    const int32_t y = esostc_q_clamp(y_raw, -53687091, 214748365);
    /* input r: Q1.30, limited to its declared range [0, 0.2] m */
    const int32_t r = esostc_q_clamp(r_raw, 0, 214748365);
    /* input r_dot: Q1.30, limited to its declared range [-0.5, 0.5] m/s */
    const int32_t r_dot = esostc_q_clamp(r_dot_raw, -536870912, 536870912);
    /* input r_ddot: Q5.26, limited to its declared range [-10, 10] m/s^2 */
    const int32_t r_ddot = esostc_q_clamp(r_ddot_raw, -671088640, 671088640);
    /* state x1_hat: Q1.30, limited to its proved range [-0.3, 0.45] m */
    const int32_t x1_hat = esostc_q_clamp(st->x1_hat, -322122560, 483183872);
    /* state x2_hat: Q8.23, limited to its proved range [-0.143666, 0.170937] m/s */
    const int32_t x2_hat = esostc_q_clamp(st->x2_hat, -1205161, 1433923);
    /* state d_bar: Q6.25, limited to its proved range [-12, 6] bar */
    const int32_t d_bar = esostc_q_clamp(st->d_bar, -402653184, 201326592);
    /* state v_bar: Q0.31, limited to its proved range [-0.252606, 0.198614] bar */
    const int32_t v_bar = esostc_q_clamp(st->v_bar, -542466304, 426519360);

    /* eq. (6)-(8): output error of the observer; Q1.30, proved range [-0.5, 0.5], raw [-536870964, 536870926]; sum
     * in Q1.30, products x1_hat: shift, y: shift */
    const int32_t e = -x1_hat + y;
    /* eq. (19), (23): estimated velocity error; Q1.30, proved range [-0.643666, 0.670937], raw [-691131521,
     * 720413057]; sum in Q1.30, products r_dot: shift, x2_hat: shift */
    const int32_t e2 = -r_dot + (x2_hat * 128);
    /* eq. (19): position error; Q0.31, proved range [-0.25, 0.2], raw [-536870913, 429496731]; sum in Q0.31,
     * products r: shift, y: shift */
    const int32_t ey = -(r * 2) + (y * 2);
    /* eq. (19): sliding variable; Q7.24, proved range [-44.1187, 35.4509], raw [-740188399, 594768031]; sum in
     * Q6.25, products e2: shift, ey: mul3 */
    const int32_t s = esostc_q_out(
        6U
        + (esostc_q_offset(e2, 691131521) >> 5U)
        + esostc_s_ey_product(esostc_q_offset(ey, 536870913)),
        1U, -740188399);
    /* eq. (23): sgn(s), with sgn(0) = 0; Q31.0, proved range [-1, 1], raw [-1, 1] */
    const int32_t sg = esostc_q_sgn(s);
    /* eq. (23): |s|^(1/2) sgn(s); Q15.16, proved range [0, 6.64219], raw [0, 435305] */
    const int32_t ssq_t1 = esostc_q_sqrt((esostc_q_abs(s) << 2U));
    /* eq. (23): |s|^(1/2) sgn(s); Q15.16, proved range [-6.64219, 6.64219], raw [-435305, 435305] */
    const int32_t ssq = esostc_q_mul_sign(sg, ssq_t1);
    /* eq. (23): feed-forward minus integral and disturbance estimate (over g0, in bar); Q5.26, proved range
     * [-6.29822, 12.3522], raw [-422666078, 828942604]; sum in Q4.27, products d_bar: shift, r_ddot: mul2, v_bar:
     * shift */
    const int32_t w_bar = esostc_q_out(
        2476480717U
        - (esostc_q_offset(d_bar, 402653184) * 4U)
        + esostc_w_bar_r_ddot_product(esostc_q_offset(r_ddot, 671088640))
        - (esostc_q_offset(v_bar, 542466304) >> 4U),
        1U, -422666078);
    /* eq. (23): unsaturated command (e limited to [-0.0100354, 0.0100403], where the command saturates either way);
     * Q1.30, proved range [-0.0100354, 0.0100403], raw [-10775439, 10780642] */
    const int32_t u_eq_t2 = esostc_q_clamp(e, -10775439, 10780642);
    /* eq. (23): unsaturated command (e limited to [-0.0100354, 0.0100403], where the command saturates either way);
     * Q6.25, proved range [-21.988, 27.988], raw [-737793560, 939120170]; sum in Q5.26, products e2: mul2, ssq:
     * mul2, u_eq_t2: mul3, w_bar: shift */
    const int32_t u_eq = esostc_q_out(
        2102218482U
        - esostc_u_eq_e2_product(esostc_q_offset(e2, 691131521))
        - esostc_u_eq_ssq_product(esostc_q_offset(ssq, 435305))
        - esostc_u_eq_u_eq_t2_product(esostc_q_offset(u_eq_t2, 10775439))
        + esostc_q_offset(w_bar, 422666078),
        1U, -737793560);
    /* saturation: applied command, limited to [u_min, u_max]; Q6.25, proved range [0, 6], raw [0, 201326592] */
    const int32_t u = esostc_q_clamp(u_eq, 0, 201326592);
    /* anti-windup: sgn(s) while integrating, 0 while the integral would deepen saturation; Q31.0, proved range [-1,
     * 1], raw [-1, 1] */
    const int32_t sgi = (((u_eq > u) && (sg < 0)) || ((u_eq < u) && (sg > 0))) ? 0 : sg;
    /* eq. (6)-(8), zoh: observer input: disturbance estimate plus applied command, in bar (u enters the observer
     * exactly where d_hat does); Q5.26, proved range [-12, 12], raw [-805306369, 805306369]; sum in Q5.26, products
     * d_bar: shift, u: shift */
    const int32_t q = (d_bar * 2) + (u * 2);
    /* eq. (6)-(8), zoh: observer update of x1_hat (merged input q); Q1.30, proved range [-0.386471, 0.536496], raw
     * [-414969881, 576058227]; sum in, products e: mul2, q: mul1, x2_hat: mul1 */
    st->x1_hat = x1_hat + esostc_q_out(
        2426U
        + esostc_x1_hat_next_e_product(esostc_q_offset(e, 536870964))
        + ((esostc_q_offset(q, 805306369) >> 15U) * 401U)
        + ((esostc_q_offset(x2_hat, 1205161) >> 6U) * 121U),
        4U, -92847321);
    /* eq. (6)-(8), zoh: observer update of x2_hat (merged input q); Q8.23, proved range [-66.2118, 66.2373], raw
     * [-555426821, 555640261]; sum in Q7.24, products e: mul2, q: mul1, x2_hat: mul1 */
    st->x2_hat = x2_hat + esostc_q_out(
        354321U
        + esostc_x2_hat_next_e_product(esostc_q_offset(e, 536870964))
        + ((esostc_q_offset(q, 805306369) >> 13U) * 201U)
        - ((esostc_q_offset(x2_hat, 1205161) >> 10U) * 137U),
        1U, -554221660);
    /* eq. (6)-(8), zoh: observer update of d_bar (merged input q); Q6.25, proved range [-16.6016, 10.6014], raw
     * [-557056657, 355725716]; sum in Q3.28, products e: mul2, q: mul1, x2_hat: mul1 */
    st->d_bar = d_bar + esostc_q_out(
        1443988U
        + esostc_d_bar_next_e_product(esostc_q_offset(e, 536870964))
        - ((esostc_q_offset(q, 805306369) >> 18U) * 169U)
        - ((esostc_q_offset(x2_hat, 1205161) >> 10U) * 155U),
        3U, -154403473);
    /* eq. (23), forward Euler: STC integral; Q0.31, proved range [-0.254534, 0.200542], raw [-546607270, 430660326];
     * sum in Q0.31, products sgi: mul1 */
    st->v_bar = v_bar + esostc_q_out(
        2U
        + (esostc_q_offset(sgi, 1) * 4140964U),
        0U, -4140966);

    return u;
}
