/*
 * esostc.h -- ESO-STC controller: interface
 * Generated code: do not edit. Change the config and regenerate instead.
 *
 * generator:     esostc 0.6.1
 * config hash:   sha256:1d443e8f0a29c058e2290dae155f6562268970183e85db6d41c41be5aa2bb848
 * content hash:  sha256:94240eb3a35775e0372beb07f4456f375e0c1bec8074b5fcd8a8f1b0b27fc069
 * number format: float32
 * method:        observer zoh at T = 0.001 s, spectral radius 0.992844 (limit 0.999000); STC integral forward Euler
 * source:        Extended-State-Observer-Based Super Twisting Control for Pneumatic
 *                Muscle Actuators, Actuators 2021, 10(2), 35 (each block that implements
 *                one of its equations names it).
 */

#ifndef ESOSTC_H
#define ESOSTC_H

/*
 * ESO-STC controller: a third-order linear extended state observer (eq. 6-8) and a
 * super-twisting sliding-mode law (eq. 19, 23) for a pneumatic muscle actuator.
 * Stored in bar: d_bar = d_hat / g0, v_bar = v / g0; the observer takes
 * the one input q = d_bar + u (u enters it exactly where d_hat does).
 * Call esostc_init() once, then esostc_step() every 0.001 s.
 * Only standard headers are needed; no dynamic memory, no global state. The comments opening
 * with an @ are ACSL contracts, ignored by compilers and checked by Frama-C (esostc prove).
 */

#include <stdbool.h>

#ifdef __cplusplus
extern "C" {
#endif

/** Number format of this controller, one of the two values below: float values (FLOAT32) or raw
 * int32_t values in Q formats (FIXED). */
#define ESOSTC_NUMBER_FORMAT_FLOAT32 (1)
#define ESOSTC_NUMBER_FORMAT_FIXED (2)
#define ESOSTC_NUMBER_FORMAT (ESOSTC_NUMBER_FORMAT_FLOAT32)
/** Version of the generator that wrote this file, and sha256 of the config it was generated from. */
#define ESOSTC_GENERATOR_VERSION "0.6.1"
#define ESOSTC_CONFIG_HASH "sha256:1d443e8f0a29c058e2290dae155f6562268970183e85db6d41c41be5aa2bb848"

/** Sample period the controller was discretised for, s. */
#define ESOSTC_SAMPLE_TIME_S (0.001f)
/** Lower limit of the command u, bar. */
#define ESOSTC_U_MIN (0.0f)
/** Upper limit of the command u, bar. */
#define ESOSTC_U_MAX (6.0f)

/** Controller state. Members are read-only for the caller; change them through the API. */
typedef struct
{
    float x1_hat; /* ESO estimate of the position x1, m */
    float x2_hat; /* ESO estimate of the velocity x2, m/s */
    float d_bar; /* ESO estimate of the lumped disturbance d*, over g0 (d_hat / g0), bar */
    float v_bar; /* super-twisting integral state, over g0 (v / g0), bar */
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
 * so the first command at rest on the reference (y0 = r, r_dot = r_ddot = 0) is u0 (to
 * float32 rounding). u0 is limited to [ESOSTC_U_MIN, ESOSTC_U_MAX] like any
 * command (a NaN u0 counts as ESOSTC_U_MIN); a non-finite y0 makes the state non-finite.
 *
 * @param[out] st  state to initialise; must not be NULL
 * @param[in] y0  measured position, m
 * @param[in] u0  pressure the valve holds, bar
 */
/*@ requires \valid(st);
  @ assigns *st;
  @*/
void esostc_init(esostc_state_t *st, float y0, float u0);

/**
 * One control period: compute the command from the current state, saturate it to
 * [ESOSTC_U_MIN, ESOSTC_U_MAX], then advance the state with the applied command
 * (the integral is held while it would deepen saturation).
 *
 * @param[in,out] st      controller state; must not be NULL
 * @param[in] y       measured position x1, m
 * @param[in] r       reference position x1d, m
 * @param[in] r_dot   reference velocity x1d', m/s
 * @param[in] r_ddot  reference acceleration x1d'', m/s^2
 * @return        the command u (muscle pressure), bar, within [ESOSTC_U_MIN,
 *                ESOSTC_U_MAX]; a non-finite value anywhere (a NaN of either sign or an
 *                infinity in any input or state member, or an overflow) yields exactly
 *                ESOSTC_U_MIN
 *
 * Non-finite values: the step then leaves the state defined but non-finite: v_bar
 * becomes NaN, and the other members advance as usual with the applied command
 * ESOSTC_U_MIN (non-finite where a non-finite value feeds them). The state reads as
 * non-finite (esostc_state_is_finite()) and every later step returns
 * ESOSTC_U_MIN until esostc_init().
 */
/*@ requires \valid(st);
  @ assigns *st;
  @ ensures ESOSTC_U_MIN <= \result <= ESOSTC_U_MAX;
  @*/
float esostc_step(esostc_state_t *st, float y, float r, float r_dot, float r_ddot);

/**
 * Health of the state: true when every member is finite. A non-finite input (a NaN or inf in
 * any input) or a corrupted state makes the state non-finite until esostc_init() is
 * called again, while esostc_step() keeps returning ESOSTC_U_MIN; the caller should
 * check this every period, latch its fault and re-initialise.
 *
 * @param[in] st  controller state; must not be NULL
 * @return    true when the state can be trusted
 */
/*@ requires \valid_read(st);
  @ assigns \nothing;
  @*/
bool esostc_state_is_finite(const esostc_state_t *st);

#ifdef __cplusplus
}
#endif

#endif /* ESOSTC_H */
