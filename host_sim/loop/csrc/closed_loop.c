/*
 * closed_loop.c -- see closed_loop.h. Host-only simulation code (double precision plant).
 */
#include "closed_loop.h"

#include <math.h>
#include <stdint.h>
#include <string.h>

#include CTRL_HEADER

#define CL_CAT_(a, b) a##b
#define CL_CAT(a, b) CL_CAT_(a, b)
#define CTRL_STATE_T CL_CAT(CTRL_PREFIX, _state_t)
#define CTRL_INIT CL_CAT(CTRL_PREFIX, _init)
#define CTRL_STEP CL_CAT(CTRL_PREFIX, _step)

#if defined(CTRL_FIXED)
#define CTRL_FRAC(name) CL_CAT(CTRL_PREFIX_UPPER, name)

static int32_t cl_to_raw(double v, int frac)
{
    const double s = nearbyint(ldexp(v, frac));
    return (s > 2147483647.0) ? 2147483647 : ((s < -2147483647.0) ? -2147483647 : (int32_t)s);
}

#define CL_IN(v, name) cl_to_raw((v), CTRL_FRAC(name))
#define CL_OUT(raw) ldexp((double)(raw), -(CTRL_FRAC(_U_FRAC_BITS)))
#else
#define CL_IN(v, name) ((float)(v))
#define CL_OUT(u) ((double)(u))
#endif

size_t closed_loop_state_words(void)
{
    return sizeof(CTRL_STATE_T) / 4U;
}

size_t closed_loop_run(const pma_plant_params_t *params, double dt, double x0, double p0,
                       const double *r, const double *r_dot, const double *r_ddot, size_t n,
                       double *x_out, double *xdot_out, double *p_out, double *y_out,
                       double *u_out, void *state_out)
{
    pma_plant_t plant;
    CTRL_STATE_T st;
    unsigned char *state_bytes = (unsigned char *)state_out;
    size_t k = 0U;

    memset(&plant, 0, sizeof plant);
    memset(&st, 0, sizeof st);
    pma_plant_init(&plant, params, dt, x0, p0);
    /* bumpless start: the first measurement, and the pressure that holds the muscle at rest */
    {
        const double y0 = pma_plant_measure(&plant);
        CTRL_INIT(&st, CL_IN(y0, _Y_FRAC_BITS), CL_IN(pma_plant_pressure(&plant), _U_FRAC_BITS));
    }
    for (k = 0U; k < n; ++k) {
        const double y = pma_plant_measure(&plant);
        double u = 0.0;
        x_out[k] = pma_plant_x(&plant);
        xdot_out[k] = pma_plant_xdot(&plant);
        p_out[k] = pma_plant_pressure(&plant);
        y_out[k] = y;
        if (state_bytes != NULL) {
            memcpy(&state_bytes[k * sizeof st], &st, sizeof st);
        }
        u = CL_OUT(CTRL_STEP(&st, CL_IN(y, _Y_FRAC_BITS), CL_IN(r[k], _R_FRAC_BITS),
                             CL_IN(r_dot[k], _R_DOT_FRAC_BITS), CL_IN(r_ddot[k], _R_DDOT_FRAC_BITS)));
        u_out[k] = u;
        pma_plant_step(&plant, u);
    }
    return n;
}
