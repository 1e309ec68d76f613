/*
 * esostc_stc.h -- STC baseline (no observer): interface
 * Generated code: do not edit. Change the config and regenerate instead.
 *
 * generator:     esostc 0.6.1
 * config hash:   sha256:92bd04845bd41a5b9c3bbcb6cbc7a50332225021f00bd4a99af9cced2de8a83e
 * content hash:  sha256:76cb18abbeeac84b57bef9ffdf2ad42b098e634ca86a34f17b108a70c42481e5
 * number format: float32
 * method:        filtered difference, forward Euler at T = 0.001 s
 * source:        Extended-State-Observer-Based Super Twisting Control for Pneumatic
 *                Muscle Actuators, Actuators 2021, 10(2), 35 (each block that implements
 *                one of its equations names it).
 */

#ifndef ESOSTC_STC_H
#define ESOSTC_STC_H

/*
 * Baseline of the paper's comparison: the super-twisting law of eq. (19), (23)
 * with the velocity from a filtered difference of the measured position and
 * no disturbance estimate.
 * Call esostc_stc_init() once, then esostc_stc_step() every 0.001 s.
 * Only standard headers are needed; no dynamic memory, no global state. The comments opening
 * with an @ are ACSL contracts, ignored by compilers and checked by Frama-C (esostc prove).
 */

#include <stdbool.h>

#ifdef __cplusplus
extern "C" {
#endif

/** Number format of this controller, one of the two values below: float values (FLOAT32) or raw
 * int32_t values in Q formats (FIXED). */
#define ESOSTC_STC_NUMBER_FORMAT_FLOAT32 (1)
#define ESOSTC_STC_NUMBER_FORMAT_FIXED (2)
#define ESOSTC_STC_NUMBER_FORMAT (ESOSTC_STC_NUMBER_FORMAT_FLOAT32)
/** Version of the generator that wrote this file, and sha256 of the config it was generated from. */
#define ESOSTC_STC_GENERATOR_VERSION "0.6.1"
#define ESOSTC_STC_CONFIG_HASH "sha256:92bd04845bd41a5b9c3bbcb6cbc7a50332225021f00bd4a99af9cced2de8a83e"

/** Sample period the controller was discretised for, s. */
#define ESOSTC_STC_SAMPLE_TIME_S (0.001f)
/** Lower limit of the command u, bar. */
#define ESOSTC_STC_U_MIN (0.0f)
/** Upper limit of the command u, bar. */
#define ESOSTC_STC_U_MAX (6.0f)

/** Controller state. Members are read-only for the caller; change them through the API. */
typedef struct
{
    float y_prev; /* previous measured position, m */
    float x2_f; /* filtered velocity, m/s */
    float v; /* super-twisting integral state, m/s^2 */
} esostc_stc_state_t;

/**
 * Bumpless start: the controller at rest at the measured position y0, with the muscle held by
 * the pressure u0 the valve applies when the loop closes (the last command sent to the valve,
 * or its initial pressure). Every state that tracks the position starts at y0, every state
 * that carries the held load starts at the value that balances u0:
 *   y_prev: baseline at rest: y_prev = y0 (no difference)
 *   x2_f: baseline at rest: x2_f = 0
 *   v: eq. (23) at s = 0: u = -v / g0, so v = -g0 u0 gives u = u0
 * so the first command at rest on the reference (y0 = r, r_dot = r_ddot = 0) is u0 (to
 * float32 rounding). u0 is limited to [ESOSTC_STC_U_MIN, ESOSTC_STC_U_MAX] like any
 * command (a NaN u0 counts as ESOSTC_STC_U_MIN); a non-finite y0 makes the state non-finite.
 *
 * @param[out] st  state to initialise; must not be NULL
 * @param[in] y0  measured position, m
 * @param[in] u0  pressure the valve holds, bar
 */
/*@ requires \valid(st);
  @ assigns *st;
  @*/
void esostc_stc_init(esostc_stc_state_t *st, float y0, float u0);

/**
 * One control period: compute the command from the current state, saturate it to
 * [ESOSTC_STC_U_MIN, ESOSTC_STC_U_MAX], then advance the state with the applied command
 * (the integral is held while it would deepen saturation).
 *
 * @param[in,out] st      controller state; must not be NULL
 * @param[in] y       measured position x1, m
 * @param[in] r       reference position x1d, m
 * @param[in] r_dot   reference velocity x1d', m/s
 * @param[in] r_ddot  reference acceleration x1d'', m/s^2
 * @return        the command u (muscle pressure), bar, within [ESOSTC_STC_U_MIN,
 *                ESOSTC_STC_U_MAX]; a non-finite value anywhere (a NaN of either sign or an
 *                infinity in any input or state member, or an overflow) yields exactly
 *                ESOSTC_STC_U_MIN
 *
 * Non-finite values: the step then leaves the state defined but non-finite: v
 * becomes NaN, and the other members advance as usual with the applied command
 * ESOSTC_STC_U_MIN (non-finite where a non-finite value feeds them). The state reads as
 * non-finite (esostc_stc_state_is_finite()) and every later step returns
 * ESOSTC_STC_U_MIN until esostc_stc_init().
 */
/*@ requires \valid(st);
  @ assigns *st;
  @ ensures ESOSTC_STC_U_MIN <= \result <= ESOSTC_STC_U_MAX;
  @*/
float esostc_stc_step(esostc_stc_state_t *st, float y, float r, float r_dot, float r_ddot);

/**
 * Health of the state: true when every member is finite. A non-finite input (a NaN or inf in
 * any input) or a corrupted state makes the state non-finite until esostc_stc_init() is
 * called again, while esostc_stc_step() keeps returning ESOSTC_STC_U_MIN; the caller should
 * check this every period, latch its fault and re-initialise.
 *
 * @param[in] st  controller state; must not be NULL
 * @return    true when the state can be trusted
 */
/*@ requires \valid_read(st);
  @ assigns \nothing;
  @*/
bool esostc_stc_state_is_finite(const esostc_stc_state_t *st);

#ifdef __cplusplus
}
#endif

#endif /* ESOSTC_STC_H */
