/*
 * closed_loop.c -- see closed_loop.h. Host-only simulation code (double precision plant).
 */
#include "closed_loop.h"

#include <string.h>

#include CTRL_HEADER

#define CL_CAT_(a, b) a##b
#define CL_CAT(a, b) CL_CAT_(a, b)
#define CTRL_STATE_T CL_CAT(CTRL_PREFIX, _state_t)
#define CTRL_INIT CL_CAT(CTRL_PREFIX, _init)
#define CTRL_STEP CL_CAT(CTRL_PREFIX, _step)

size_t closed_loop_state_floats(void)
{
    return sizeof(CTRL_STATE_T) / sizeof(float);
}

size_t closed_loop_run(const pma_plant_params_t *params, double dt, double x0, double p0,
                       const double *r, const double *r_dot, const double *r_ddot, size_t n,
                       double *x_out, double *xdot_out, double *p_out, double *y_out,
                       double *u_out, float *state_out)
{
    pma_plant_t plant;
    CTRL_STATE_T st;
    const size_t nstate = closed_loop_state_floats();
    size_t k = 0U;

    memset(&plant, 0, sizeof plant);
    memset(&st, 0, sizeof st);
    pma_plant_init(&plant, params, dt, x0, p0);
    CTRL_INIT(&st, (float)pma_plant_measure(&plant));
    for (k = 0U; k < n; ++k) {
        const double y = pma_plant_measure(&plant);
        float u = 0.0f;
        x_out[k] = pma_plant_x(&plant);
        xdot_out[k] = pma_plant_xdot(&plant);
        p_out[k] = pma_plant_pressure(&plant);
        y_out[k] = y;
        if (state_out != NULL) {
            memcpy(&state_out[k * nstate], &st, sizeof st);
        }
        u = CTRL_STEP(&st, (float)y, (float)r[k], (float)r_dot[k], (float)r_ddot[k]);
        u_out[k] = (double)u;
        pma_plant_step(&plant, (double)u);
    }
    return n;
}
