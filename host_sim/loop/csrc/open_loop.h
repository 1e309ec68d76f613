/*
 * open_loop.h -- the PMA plant driven by a given command sequence (no controller), in C.
 *
 * What identification needs: the model's response to the command of a logged experiment, for
 * one parameter set per call, fast enough to be called hundreds of times per identification.
 * Same order of operations as closed_loop.c: the position of period k is recorded before the
 * plant advances one period holding u[k] (a log's y[k] is measured at k T, then u[k] is sent).
 */
#ifndef OPEN_LOOP_H
#define OPEN_LOOP_H

#include <stddef.h>
#include "pma_plant.h"

/* CDEF-BEGIN */
/**
 * Start the plant at rest at x0 with pressure p0 (clamped to the valve's range; it is also the
 * valve's input before the first command) and run n periods of dt, holding u[k] in period k.
 * x_out[k] receives the true position at k dt (no quantisation, no noise); p_out, when not
 * NULL, the muscle pressure then; y_out, when not NULL, a measurement then (pma_plant_measure:
 * quantised, biased, noisy; a simulated log). x0 NaN starts at the static equilibrium of p0.
 * Returns n.
 */
size_t open_loop_run(const pma_plant_params_t *params, double dt, double x0, double p0,
                     const double *u, size_t n, double *x_out, double *p_out, double *y_out);
/* CDEF-END */

#endif /* OPEN_LOOP_H */
