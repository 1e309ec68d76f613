/*
 * esostc_stc.h -- STC baseline (no observer): interface
 * Generated code: do not edit. Change the config and regenerate instead.
 *
 * generator:     esostc 0.6.1
 * config hash:   sha256:e0add47287acfb960ff6fbb11907308a4ffa6320c240e104c785d471ddb805ed
 * content hash:  sha256:15c2bf24c05296dbd2c0ae51e30c699dc94598c8a6ac9136d534d5e3cf7d08da
 * number format: fixed
 * method:        filtered difference, forward Euler at T = 0.001 s; Q-format int32, 32-bit partial products
 * source:        Extended-State-Observer-Based Super Twisting Control for Pneumatic
 *                Muscle Actuators, Actuators 2021, 10(2), 35 (each block that implements
 *                one of its equations names it).
 */

#ifndef ESOSTC_STC_H
#define ESOSTC_STC_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/*
 * Baseline of the paper's comparison: the super-twisting law of eq. (19), (23)
 * with the velocity from a filtered difference of the measured position and
 * no disturbance estimate.
 * Integer-only build: Q-format fixed point on int32_t (32-bit partial products, no 64-bit type).
 * A value v travels as the raw integer round(v * 2^FRAC_BITS) of its format below.
 * Call esostc_stc_init() once, then esostc_stc_step() every 0.001 s.
 * Only <stdint.h> is needed; no dynamic memory, no global state, no floating point. The comments
 * opening with an @ are ACSL contracts, ignored by compilers and checked by Frama-C (esostc prove).
 */

/** Number format of this controller, one of the two values below: float values (FLOAT32) or raw
 * int32_t values in Q formats (FIXED). */
#define ESOSTC_STC_NUMBER_FORMAT_FLOAT32 (1)
#define ESOSTC_STC_NUMBER_FORMAT_FIXED (2)
#define ESOSTC_STC_NUMBER_FORMAT (ESOSTC_STC_NUMBER_FORMAT_FIXED)
/** Version of the generator that wrote this file, and sha256 of the config it was generated from. */
#define ESOSTC_STC_GENERATOR_VERSION "0.6.1"
#define ESOSTC_STC_CONFIG_HASH "sha256:e0add47287acfb960ff6fbb11907308a4ffa6320c240e104c785d471ddb805ed"

/** Sample period the controller was discretised for, ns. */
#define ESOSTC_STC_SAMPLE_TIME_NS (1000000)
/** measured position x1: Q0.31, raw = round(value * 2^31); proved range [-0.05, 0.2] m. */
#define ESOSTC_STC_Y_FRAC_BITS (31)
/** reference position x1d: Q0.31, raw = round(value * 2^31); proved range [0, 0.2] m. */
#define ESOSTC_STC_R_FRAC_BITS (31)
/** reference velocity x1d': Q1.30, raw = round(value * 2^30); proved range [-0.5, 0.5] m/s. */
#define ESOSTC_STC_R_DOT_FRAC_BITS (30)
/** reference acceleration x1d'': Q5.26, raw = round(value * 2^26); proved range [-10, 10] m/s^2. */
#define ESOSTC_STC_R_DDOT_FRAC_BITS (26)
/** command u: Q6.25, raw = round(value * 2^25); proved range [0, 6] bar. */
#define ESOSTC_STC_U_FRAC_BITS (25)
/** Command limits as raw values of the command's format. */
#define ESOSTC_STC_U_MIN_RAW (0)
#define ESOSTC_STC_U_MAX_RAW (201326592)
/** Fraction bits of each state member's Q format (raw = round(value * 2^FRAC_BITS)). */
#define ESOSTC_STC_Y_PREV_FRAC_BITS (31)
#define ESOSTC_STC_X2_F_FRAC_BITS (22)
#define ESOSTC_STC_V_FRAC_BITS (19)

/** Controller state (raw fixed-point values). Read-only for the caller. */
typedef struct
{
    int32_t y_prev; /* previous measured position, m, Q0.31 */
    int32_t x2_f; /* filtered velocity, m/s, Q9.22 */
    int32_t v; /* super-twisting integral state, m/s^2, Q12.19 */
} esostc_stc_state_t;

/**
 * Bumpless start: the controller at rest at the measured position y0, with the muscle held by
 * the pressure u0 the valve applies when the loop closes (the last command sent to the valve,
 * or its initial pressure). Every state that tracks the position starts at y0, every state
 * that carries the held load starts at the value that balances u0:
 *   y_prev: baseline at rest: y_prev = y0 (no difference)
 *   x2_f: baseline at rest: x2_f = 0
 *   v: eq. (23) at s = 0: u = -v / g0, so v = -g0 u0 gives u = u0
 * so the first command at rest on the reference (y0 = r, r_dot = r_ddot = 0) is u0 (to the
 * rounding of the formats). Defined for any raw input: y0 is limited to the declared y range,
 * u0 to [ESOSTC_STC_U_MIN_RAW, ESOSTC_STC_U_MAX_RAW], and each state to its proved range.
 *
 * @param[out] st      state to initialise; must not be NULL
 * @param[in] y0_raw  measured position, raw in the format of ESOSTC_STC_Y_FRAC_BITS
 * @param[in] u0_raw  pressure the valve holds, raw in the format of ESOSTC_STC_U_FRAC_BITS
 */
/*@ requires \valid(st);
  @ assigns *st;
  @ ensures -107374183 <= st->y_prev <= 429496731;
  @ ensures -825356961 <= st->x2_f <= 825359729;
  @ ensures -631763711 <= st->v <= 315932607;
  @*/
void esostc_stc_init(esostc_stc_state_t *st, int32_t y0_raw, int32_t u0_raw);

/**
 * One control period: limit the inputs to their declared ranges, compute the command,
 * saturate it to [ESOSTC_STC_U_MIN_RAW, ESOSTC_STC_U_MAX_RAW], then advance the
 * state with the applied command (the integral is held while it would deepen saturation).
 * Every input and every state is limited to its proved range on entry, so any content of *st
 * is safe. The contract's state ranges are those a step or the init can leave in *st (wider
 * than the entry limits): one step from any state ends there, which makes them an inductive
 * invariant (esostc prove).
 *
 * @param[in,out] st          controller state; must not be NULL
 * @param[in] y_raw       measured position x1 (raw, ESOSTC_STC_Y_FRAC_BITS)
 * @param[in] r_raw       reference position x1d (raw, ESOSTC_STC_R_FRAC_BITS)
 * @param[in] r_dot_raw   reference velocity x1d' (raw, ESOSTC_STC_R_DOT_FRAC_BITS)
 * @param[in] r_ddot_raw  reference acceleration x1d'' (raw, ESOSTC_STC_R_DDOT_FRAC_BITS)
 * @return            the command u (raw, ESOSTC_STC_U_FRAC_BITS), bar
 */
/*@ requires \valid(st);
  @ assigns *st;
  @ ensures ESOSTC_STC_U_MIN_RAW <= \result <= ESOSTC_STC_U_MAX_RAW;
  @ ensures -107374183 <= st->y_prev <= 429496731;
  @ ensures -825356961 <= st->x2_f <= 825359729;
  @ ensures -631763711 <= st->v <= 315932607;
  @*/
int32_t esostc_stc_step(esostc_stc_state_t *st,
                        int32_t y_raw,
                        int32_t r_raw,
                        int32_t r_dot_raw,
                        int32_t r_ddot_raw);

#ifdef __cplusplus
}
#endif

#endif /* ESOSTC_STC_H */
