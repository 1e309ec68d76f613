/*
 * open_loop.c -- see open_loop.h. Host-only simulation code (double precision plant).
 */
#include "open_loop.h"

#include <string.h>

size_t open_loop_run(const pma_plant_params_t *params, double dt, double x0, double p0,
                     const double *u, size_t n, double *x_out, double *p_out, double *y_out)
{
    pma_plant_t plant;
    size_t k = 0U;

    memset(&plant, 0, sizeof plant);
    pma_plant_init(&plant, params, dt, x0, p0);
    for (k = 0U; k < n; ++k) {
        if (y_out != NULL) {
            y_out[k] = pma_plant_measure(&plant);
        }
        x_out[k] = pma_plant_x(&plant);
        if (p_out != NULL) {
            p_out[k] = pma_plant_pressure(&plant);
        }
        pma_plant_step(&plant, u[k]);
    }
    return n;
}
