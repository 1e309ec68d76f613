/*
 * closed_loop.h -- a whole closed-loop run in C: generated controller + PMA plant.
 *
 * The controller is chosen at build time: CTRL_HEADER names its generated header and
 * CTRL_PREFIX its prefix (e.g. -DCTRL_HEADER="\"esostc.h\"" -DCTRL_PREFIX=esostc); the
 * generated files are linked unmodified. One call runs every period of a run.
 *
 * A tuning build (CTRL_TUNABLE) takes the law's coefficients per run: the coefficients argument
 * of both runs, when not NULL, goes to CTRL_SET_COEFFICIENTS(&state, coefficients) right after
 * CTRL_INIT (by default the tuning build's <prefix>_set_coefficients). Without CTRL_TUNABLE it
 * is ignored (pass NULL).
 */
#ifndef CLOSED_LOOP_H
#define CLOSED_LOOP_H

#include <stddef.h>
#include "pma_plant.h"

/* CDEF-BEGIN */
/**
 * Run n control periods. Per period k: measure y, record x, y and the controller state
 * (before the step), step the controller with (y, r[k], r_dot[k], r_ddot[k]), record u and
 * advance the plant one period holding u.  The controller is initialised (bumpless start)
 * with a first measurement taken before period 0 as y0 and the pressure the plant starts with
 * (p0, clamped to the valve's range: the pressure holding the muscle at rest) as u0, in the
 * same order as host_sim.loop.simulate's Python loop.
 *
 * x_out, xdot_out, p_out record the plant's position, velocity and muscle pressure at the
 * measurement. state_out may be NULL; otherwise it receives n * closed_loop_state_words() 32-bit
 * words, one state struct per period (float32 members, or int32 raw values with CTRL_FIXED).
 * x0 NaN starts the plant at the static equilibrium of p0.  force: NULL, or the external force
 * (N) on the muscle over each period k (pma_plant_set_force before the plant's step).  Returns n.
 */
size_t closed_loop_run(const pma_plant_params_t *params, double dt, double x0, double p0,
                       const double *r, const double *r_dot, const double *r_ddot, size_t n,
                       double *x_out, double *xdot_out, double *p_out, double *y_out,
                       double *u_out, void *state_out, const void *coefficients, const double *force);

/**
 * The same run as closed_loop_run, reduced in the loop to the five metrics of a robust study,
 * without traces. metrics_out receives: the mean and the max of |r[k] - x[k]| over all k, the
 * same over k >= settled_from (NaN, NaN when none), and the RMS of (u[k] - u[k-1]) / dt (0 for
 * n < 2); a NaN term makes its mean and max NaN. The means (the RMS's too) are numpy's pairwise
 * sums: bit for bit np.mean of the traced values. Returns the first k at which the plant's position,
 * velocity or pressure is not finite (n when none is).
 */
size_t closed_loop_metrics(const pma_plant_params_t *params, double dt, double x0, double p0,
                           const double *r, const double *r_dot, const double *r_ddot, size_t n,
                           size_t settled_from, double *metrics_out, const void *coefficients,
                           const double *force);

/** Number of 32-bit words in the controller's state struct. */
size_t closed_loop_state_words(void);
/* CDEF-END */

#endif /* CLOSED_LOOP_H */
