/*
 * esostc_pid.h -- PID baseline: interface
 * Generated code: do not edit. Change the config and regenerate instead.
 *
 * generator:     esostc 0.6.1
 * config hash:   sha256:f7eb793859554987560693288e5138b158d9691d0b56da862880c413d9714b38
 * content hash:  sha256:07a10278efece223637d231f6dd15b7661197439bc58a2a8ac0e19f77f85c625
 * number format: float32
 * method:        filtered difference, forward Euler at T = 0.001 s
 * source:        Extended-State-Observer-Based Super Twisting Control for Pneumatic
 *                Muscle Actuators, Actuators 2021, 10(2), 35 (each block that implements
 *                one of its equations names it).
 */

#ifndef ESOSTC_PID_H
#define ESOSTC_PID_H

/*
 * Baseline of the paper's comparison: PID with the derivative on the filtered
 * measured velocity (no kick from the reference) and conditional integration.
 * Call esostc_pid_init() once, then esostc_pid_step() every 0.001 s.
 * Only standard headers are needed; no dynamic memory, no global state. The comments opening
 * with an @ are ACSL contracts, ignored by compilers and checked by Frama-C (esostc prove).
 */

#include <stdbool.h>

#ifdef __cplusplus
extern "C" {
#endif

/** Number format of this controller, one of the two values below: float values (FLOAT32) or raw
 * int32_t values in Q formats (FIXED). */
#define ESOSTC_PID_NUMBER_FORMAT_FLOAT32 (1)
#define ESOSTC_PID_NUMBER_FORMAT_FIXED (2)
#define ESOSTC_PID_NUMBER_FORMAT (ESOSTC_PID_NUMBER_FORMAT_FLOAT32)
/** Version of the generator that wrote this file, and sha256 of the config it was generated from. */
#define ESOSTC_PID_GENERATOR_VERSION "0.6.1"
#define ESOSTC_PID_CONFIG_HASH "sha256:f7eb793859554987560693288e5138b158d9691d0b56da862880c413d9714b38"

/** Sample period the controller was discretised for, s. */
#define ESOSTC_PID_SAMPLE_TIME_S (0.001f)
/** Lower limit of the command u, bar. */
#define ESOSTC_PID_U_MIN (0.0f)
/** Upper limit of the command u, bar. */
#define ESOSTC_PID_U_MAX (6.0f)

/** Controller state. Members are read-only for the caller; change them through the API. */
typedef struct
{
    float y_prev; /* previous measured position, m */
    float v_f; /* filtered velocity, m/s */
    float i_pid; /* integral term, bar */
} esostc_pid_state_t;

/**
 * Bumpless start: the controller at rest at the measured position y0, with the muscle held by
 * the pressure u0 the valve applies when the loop closes (the last command sent to the valve,
 * or its initial pressure). Every state that tracks the position starts at y0, every state
 * that carries the held load starts at the value that balances u0:
 *   y_prev: PID at rest: y_prev = y0 (no difference)
 *   v_f: PID at rest: v_f = 0
 *   i_pid: PID at rest: u = i_pid, so i_pid = u0 gives u = u0
 * so the first command at rest on the reference (y0 = r, r_dot = r_ddot = 0) is u0 (to
 * float32 rounding). u0 is limited to [ESOSTC_PID_U_MIN, ESOSTC_PID_U_MAX] like any
 * command (a NaN u0 counts as ESOSTC_PID_U_MIN); a non-finite y0 makes the state non-finite.
 *
 * @param[out] st  state to initialise; must not be NULL
 * @param[in] y0  measured position, m
 * @param[in] u0  pressure the valve holds, bar
 */
/*@ requires \valid(st);
  @ assigns *st;
  @*/
void esostc_pid_init(esostc_pid_state_t *st, float y0, float u0);

/**
 * One control period: compute the command from the current state, saturate it to
 * [ESOSTC_PID_U_MIN, ESOSTC_PID_U_MAX], then advance the state with the applied command
 * (the integral is held while it would deepen saturation).
 *
 * @param[in,out] st      controller state; must not be NULL
 * @param[in] y       measured position x1, m
 * @param[in] r       reference position x1d, m
 * @param[in] r_dot   reference velocity x1d', m/s
 * @param[in] r_ddot  reference acceleration x1d'', m/s^2
 * @return        the command u (muscle pressure), bar, within [ESOSTC_PID_U_MIN,
 *                ESOSTC_PID_U_MAX]; a non-finite value anywhere (a NaN of either sign or an
 *                infinity in any input or state member, or an overflow) yields exactly
 *                ESOSTC_PID_U_MIN
 *
 * Non-finite values: the step then leaves the state defined but non-finite: i_pid
 * becomes NaN, and the other members advance as usual with the applied command
 * ESOSTC_PID_U_MIN (non-finite where a non-finite value feeds them). The state reads as
 * non-finite (esostc_pid_state_is_finite()) and every later step returns
 * ESOSTC_PID_U_MIN until esostc_pid_init().
 */
/*@ requires \valid(st);
  @ assigns *st;
  @ ensures ESOSTC_PID_U_MIN <= \result <= ESOSTC_PID_U_MAX;
  @*/
float esostc_pid_step(esostc_pid_state_t *st, float y, float r, float r_dot, float r_ddot);

/**
 * Health of the state: true when every member is finite. A non-finite input (a NaN or inf in
 * any input) or a corrupted state makes the state non-finite until esostc_pid_init() is
 * called again, while esostc_pid_step() keeps returning ESOSTC_PID_U_MIN; the caller should
 * check this every period, latch its fault and re-initialise.
 *
 * @param[in] st  controller state; must not be NULL
 * @return    true when the state can be trusted
 */
/*@ requires \valid_read(st);
  @ assigns \nothing;
  @*/
bool esostc_pid_state_is_finite(const esostc_pid_state_t *st);

#ifdef __cplusplus
}
#endif

#endif /* ESOSTC_PID_H */
