/*
 * esostc.h -- ESO-STC controller: interface
 * Generated code: do not edit. Change the config and regenerate instead.
 *
 * generator:     esostc 0.6.1
 * config hash:   sha256:fa9a127b07c176ff341118ee72cb2be4e0a6677224e01d1a022355e92f5c1c64
 * content hash:  sha256:46aaf71d1e66b42f2e3448913d0398cdd1d92f4d1199d4312660cf52a952f7c8
 * number format: fixed
 * method:        observer zoh at T = 0.001 s, spectral radius 0.992844 (limit 0.999000); STC integral forward Euler;
 *                Q-format int32, 32-bit partial products
 * source:        Extended-State-Observer-Based Super Twisting Control for Pneumatic
 *                Muscle Actuators, Actuators 2021, 10(2), 35 (each block that implements
 *                one of its equations names it).
 */

#ifndef ESOSTC_H
#define ESOSTC_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/*
 * ESO-STC controller: a third-order linear extended state observer (eq. 6-8) and a
 * super-twisting sliding-mode law (eq. 19, 23) for a pneumatic muscle actuator.
 * Stored in bar: d_bar = d_hat / g0, v_bar = v / g0; the observer takes
 * the one input q = d_bar + u (u enters it exactly where d_hat does).
 * Integer-only build: Q-format fixed point on int32_t (32-bit partial products, no 64-bit type).
 * A value v travels as the raw integer round(v * 2^FRAC_BITS) of its format below.
 * Call esostc_init() once, then esostc_step() every 0.001 s.
 * Only <stdint.h> is needed; no dynamic memory, no global state, no floating point. The comments
 * opening with an @ are ACSL contracts, ignored by compilers and checked by Frama-C (esostc prove).
 */

/** Number format of this controller, one of the two values below: float values (FLOAT32) or raw
 * int32_t values in Q formats (FIXED). */
#define ESOSTC_NUMBER_FORMAT_FLOAT32 (1)
#define ESOSTC_NUMBER_FORMAT_FIXED (2)
#define ESOSTC_NUMBER_FORMAT (ESOSTC_NUMBER_FORMAT_FIXED)
/** Version of the generator that wrote this file, and sha256 of the config it was generated from. */
#define ESOSTC_GENERATOR_VERSION "0.6.1"
#define ESOSTC_CONFIG_HASH "sha256:fa9a127b07c176ff341118ee72cb2be4e0a6677224e01d1a022355e92f5c1c64"

/** Sample period the controller was discretised for, ns. */
#define ESOSTC_SAMPLE_TIME_NS (1000000)
/** measured position x1: Q1.30, raw = round(value * 2^30); proved range [-0.05, 0.2] m. */
#define ESOSTC_Y_FRAC_BITS (30)
/** reference position x1d: Q1.30, raw = round(value * 2^30); proved range [0, 0.2] m. */
#define ESOSTC_R_FRAC_BITS (30)
/** reference velocity x1d': Q1.30, raw = round(value * 2^30); proved range [-0.5, 0.5] m/s. */
#define ESOSTC_R_DOT_FRAC_BITS (30)
/** reference acceleration x1d'': Q5.26, raw = round(value * 2^26); proved range [-10, 10] m/s^2. */
#define ESOSTC_R_DDOT_FRAC_BITS (26)
/** command u: Q6.25, raw = round(value * 2^25); proved range [0, 6] bar. */
#define ESOSTC_U_FRAC_BITS (25)
/** Command limits as raw values of the command's format. */
#define ESOSTC_U_MIN_RAW (0)
#define ESOSTC_U_MAX_RAW (201326592)
/** Fraction bits of each state member's Q format (raw = round(value * 2^FRAC_BITS)). */
#define ESOSTC_X1_HAT_FRAC_BITS (30)
#define ESOSTC_X2_HAT_FRAC_BITS (23)
#define ESOSTC_D_BAR_FRAC_BITS (25)
#define ESOSTC_V_BAR_FRAC_BITS (31)

/** Controller state (raw fixed-point values). Read-only for the caller. */
typedef struct
{
    int32_t x1_hat; /* ESO estimate of the position x1, m, Q1.30 */
    int32_t x2_hat; /* ESO estimate of the velocity x2, m/s, Q8.23 */
    int32_t d_bar; /* ESO estimate of the lumped disturbance d*, over g0 (d_hat / g0), bar, Q6.25 */
    int32_t v_bar; /* super-twisting integral state, over g0 (v / g0), bar, Q0.31 */
} esostc_state_t;

/**
 * Bumpless start: the controller at rest at the measured position y0, with the muscle held by
 * the pressure u0 the valve applies when the loop closes (the last command sent to the valve,
 * or its initial pressure). Every state that tracks the position starts at y0, every state
 * that carries the held load starts at the value that balances u0:
 *   x1_hat: eq. (6) at rest: x1_hat = y0 (e = 0)
 *   x2_hat: eq. (6) at rest: x2_hat = 0 (x1' = 0)
 *   d_bar: eq. (7) at rest: d_hat = -g0 u0, the disturbance the held pressure balances; stored as d_bar = d_hat / g0
 *   v_bar: eq. (23): v = 0, so that u = -d_hat / g0 = u0 at s = 0; stored as v_bar = v / g0
 * so the first command at rest on the reference (y0 = r, r_dot = r_ddot = 0) is u0 (to the
 * rounding of the formats). Defined for any raw input: y0 is limited to the declared y range,
 * u0 to [ESOSTC_U_MIN_RAW, ESOSTC_U_MAX_RAW], and each state to its proved range.
 *
 * @param[out] st      state to initialise; must not be NULL
 * @param[in] y0_raw  measured position, raw in the format of ESOSTC_Y_FRAC_BITS
 * @param[in] u0_raw  pressure the valve holds, raw in the format of ESOSTC_U_FRAC_BITS
 */
/*@ requires \valid(st);
  @ assigns *st;
  @ ensures -414969881 <= st->x1_hat <= 576058227;
  @ ensures -555426821 <= st->x2_hat <= 555640261;
  @ ensures -557056657 <= st->d_bar <= 355725716;
  @ ensures -546607270 <= st->v_bar <= 430660326;
  @*/
void esostc_init(esostc_state_t *st, int32_t y0_raw, int32_t u0_raw);

/**
 * One control period: limit the inputs to their declared ranges, compute the command,
 * saturate it to [ESOSTC_U_MIN_RAW, ESOSTC_U_MAX_RAW], then advance the
 * state with the applied command (the integral is held while it would deepen saturation).
 * Every input and every state is limited to its proved range on entry, so any content of *st
 * is safe. The contract's state ranges are those a step or the init can leave in *st (wider
 * than the entry limits): one step from any state ends there, which makes them an inductive
 * invariant (esostc prove).
 *
 * @param[in,out] st          controller state; must not be NULL
 * @param[in] y_raw       measured position x1 (raw, ESOSTC_Y_FRAC_BITS)
 * @param[in] r_raw       reference position x1d (raw, ESOSTC_R_FRAC_BITS)
 * @param[in] r_dot_raw   reference velocity x1d' (raw, ESOSTC_R_DOT_FRAC_BITS)
 * @param[in] r_ddot_raw  reference acceleration x1d'' (raw, ESOSTC_R_DDOT_FRAC_BITS)
 * @return            the command u (raw, ESOSTC_U_FRAC_BITS), bar
 */
/*@ requires \valid(st);
  @ assigns *st;
  @ ensures ESOSTC_U_MIN_RAW <= \result <= ESOSTC_U_MAX_RAW;
  @ ensures -414969881 <= st->x1_hat <= 576058227;
  @ ensures -555426821 <= st->x2_hat <= 555640261;
  @ ensures -557056657 <= st->d_bar <= 355725716;
  @ ensures -546607270 <= st->v_bar <= 430660326;
  @*/
int32_t esostc_step(esostc_state_t *st,
                    int32_t y_raw,
                    int32_t r_raw,
                    int32_t r_dot_raw,
                    int32_t r_ddot_raw);

#ifdef __cplusplus
}
#endif

#endif /* ESOSTC_H */
