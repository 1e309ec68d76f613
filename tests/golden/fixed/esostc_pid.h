/*
 * esostc_pid.h -- PID baseline: interface
 * Generated code: do not edit. Change the config and regenerate instead.
 *
 * generator:     esostc 0.6.1
 * config hash:   sha256:4e6a6ea6ba437a8d3737dd56360ebda44b06ef831511adafc173cb5b6cd66a3f
 * content hash:  sha256:27ae7a1ad6f30de0fbd8a52e30d74549b37aee323e5ba5fef7e114a4031c4e57
 * number format: fixed
 * method:        filtered difference, forward Euler at T = 0.001 s; Q-format int32, 32-bit partial products
 * source:        Extended-State-Observer-Based Super Twisting Control for Pneumatic
 *                Muscle Actuators, Actuators 2021, 10(2), 35 (each block that implements
 *                one of its equations names it).
 */

#ifndef ESOSTC_PID_H
#define ESOSTC_PID_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/*
 * Baseline of the paper's comparison: PID with the derivative on the filtered
 * measured velocity (no kick from the reference) and conditional integration.
 * Integer-only build: Q-format fixed point on int32_t (32-bit partial products, no 64-bit type).
 * A value v travels as the raw integer round(v * 2^FRAC_BITS) of its format below.
 * Call esostc_pid_init() once, then esostc_pid_step() every 0.001 s.
 * Only <stdint.h> is needed; no dynamic memory, no global state, no floating point. The comments
 * opening with an @ are ACSL contracts, ignored by compilers and checked by Frama-C (esostc prove).
 */

/** Number format of this controller, one of the two values below: float values (FLOAT32) or raw
 * int32_t values in Q formats (FIXED). */
#define ESOSTC_PID_NUMBER_FORMAT_FLOAT32 (1)
#define ESOSTC_PID_NUMBER_FORMAT_FIXED (2)
#define ESOSTC_PID_NUMBER_FORMAT (ESOSTC_PID_NUMBER_FORMAT_FIXED)
/** Version of the generator that wrote this file, and sha256 of the config it was generated from. */
#define ESOSTC_PID_GENERATOR_VERSION "0.6.1"
#define ESOSTC_PID_CONFIG_HASH "sha256:4e6a6ea6ba437a8d3737dd56360ebda44b06ef831511adafc173cb5b6cd66a3f"

/** Sample period the controller was discretised for, ns. */
#define ESOSTC_PID_SAMPLE_TIME_NS (1000000)
/** measured position x1: Q0.31, raw = round(value * 2^31); proved range [-0.05, 0.2] m. */
#define ESOSTC_PID_Y_FRAC_BITS (31)
/** reference position x1d: Q0.31, raw = round(value * 2^31); proved range [0, 0.2] m. */
#define ESOSTC_PID_R_FRAC_BITS (31)
/** reference velocity x1d': Q1.30, raw = round(value * 2^30); proved range [-0.5, 0.5] m/s. */
#define ESOSTC_PID_R_DOT_FRAC_BITS (30)
/** reference acceleration x1d'': Q5.26, raw = round(value * 2^26); proved range [-10, 10] m/s^2. */
#define ESOSTC_PID_R_DDOT_FRAC_BITS (26)
/** command u: Q9.22, raw = round(value * 2^22); proved range [0, 6] bar. */
#define ESOSTC_PID_U_FRAC_BITS (22)
/** Command limits as raw values of the command's format. */
#define ESOSTC_PID_U_MIN_RAW (0)
#define ESOSTC_PID_U_MAX_RAW (25165824)
/** Fraction bits of each state member's Q format (raw = round(value * 2^FRAC_BITS)). */
#define ESOSTC_PID_Y_PREV_FRAC_BITS (31)
#define ESOSTC_PID_V_F_FRAC_BITS (23)
#define ESOSTC_PID_I_PID_FRAC_BITS (26)

/** Controller state (raw fixed-point values). Read-only for the caller. */
typedef struct
{
    int32_t y_prev; /* previous measured position, m, Q0.31 */
    int32_t v_f; /* filtered velocity, m/s, Q8.23 */
    int32_t i_pid; /* integral term, bar, Q5.26 */
} esostc_pid_state_t;

/**
 * Bumpless start: the controller at rest at the measured position y0, with the muscle held by
 * the pressure u0 the valve applies when the loop closes (the last command sent to the valve,
 * or its initial pressure). Every state that tracks the position starts at y0, every state
 * that carries the held load starts at the value that balances u0:
 *   y_prev: PID at rest: y_prev = y0 (no difference)
 *   v_f: PID at rest: v_f = 0
 *   i_pid: PID at rest: u = i_pid, so i_pid = u0 gives u = u0
 * so the first command at rest on the reference (y0 = r, r_dot = r_ddot = 0) is u0 (to the
 * rounding of the formats). Defined for any raw input: y0 is limited to the declared y range,
 * u0 to [ESOSTC_PID_U_MIN_RAW, ESOSTC_PID_U_MAX_RAW], and each state to its proved range.
 *
 * @param[out] st      state to initialise; must not be NULL
 * @param[in] y0_raw  measured position, raw in the format of ESOSTC_PID_Y_FRAC_BITS
 * @param[in] u0_raw  pressure the valve holds, raw in the format of ESOSTC_PID_U_FRAC_BITS
 */
/*@ requires \valid(st);
  @ assigns *st;
  @ ensures -107374183 <= st->y_prev <= 429496731;
  @ ensures -760822608 <= st->v_f <= 760846418;
  @ ensures -456340275 <= st->i_pid <= 872415232;
  @*/
void esostc_pid_init(esostc_pid_state_t *st, int32_t y0_raw, int32_t u0_raw);

/**
 * One control period: limit the inputs to their declared ranges, compute the command,
 * saturate it to [ESOSTC_PID_U_MIN_RAW, ESOSTC_PID_U_MAX_RAW], then advance the
 * state with the applied command (the integral is held while it would deepen saturation).
 * Every input and every state is limited to its proved range on entry, so any content of *st
 * is safe. The contract's state ranges are those a step or the init can leave in *st (wider
 * than the entry limits): one step from any state ends there, which makes them an inductive
 * invariant (esostc prove).
 *
 * @param[in,out] st          controller state; must not be NULL
 * @param[in] y_raw       measured position x1 (raw, ESOSTC_PID_Y_FRAC_BITS)
 * @param[in] r_raw       reference position x1d (raw, ESOSTC_PID_R_FRAC_BITS)
 * @param[in] r_dot_raw   reference velocity x1d' (raw, ESOSTC_PID_R_DOT_FRAC_BITS)
 * @param[in] r_ddot_raw  reference acceleration x1d'' (raw, ESOSTC_PID_R_DDOT_FRAC_BITS)
 * @return            the command u (raw, ESOSTC_PID_U_FRAC_BITS), bar
 */
/*@ requires \valid(st);
  @ assigns *st;
  @ ensures ESOSTC_PID_U_MIN_RAW <= \result <= ESOSTC_PID_U_MAX_RAW;
  @ ensures -107374183 <= st->y_prev <= 429496731;
  @ ensures -760822608 <= st->v_f <= 760846418;
  @ ensures -456340275 <= st->i_pid <= 872415232;
  @*/
int32_t esostc_pid_step(esostc_pid_state_t *st,
                        int32_t y_raw,
                        int32_t r_raw,
                        int32_t r_dot_raw,
                        int32_t r_ddot_raw);

#ifdef __cplusplus
}
#endif

#endif /* ESOSTC_PID_H */
