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

/* a tuning build sets the law's coefficients per run (the function is the tuning build's) */
#if defined(CTRL_TUNABLE) && !defined(CTRL_SET_COEFFICIENTS)
#define CTRL_SET_COEFFICIENTS CL_CAT(CTRL_PREFIX, _set_coefficients)
#endif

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

/*
 * numpy's pairwise summation (np.add.reduce of a contiguous float64 array, so np.mean), fed one
 * term at a time: the same tree (halves cut at multiples of 8, leaves of at most 128 terms summed
 * with eight accumulators), hence the same sum bit for bit, without keeping the terms.
 */
#define CL_PW_BLOCK 128U
#define CL_PW_DEPTH 64
#define CL_NAN ((double)NAN)

typedef struct {
    size_t len[CL_PW_DEPTH];    /* open nodes, root first: their length */
    double left[CL_PW_DEPTH];   /* their left child's sum, once in the right child */
    int in_right[CL_PW_DEPTH];
    int depth;
    size_t leaf_len, leaf_i;    /* the leaf being summed, terms seen */
    double r[8], res;
    double total;
    int done;
} cl_pairwise_t;

/* Descend from a node of length len to its first leaf, opening the nodes on the way. */
static void cl_pw_descend(cl_pairwise_t *pw, size_t len)
{
    while (len > CL_PW_BLOCK) {
        size_t half = len / 2U;
        half -= half % 8U;
        pw->len[pw->depth] = len;
        pw->in_right[pw->depth] = 0;
        pw->depth += 1;
        len = half;
    }
    pw->leaf_len = len;
    pw->leaf_i = 0U;
    pw->res = 0.0;
}

static void cl_pw_init(cl_pairwise_t *pw, size_t n)
{
    memset(pw, 0, sizeof *pw);
    pw->total = 0.0;
    if (n == 0U) {
        pw->done = 1;
        return;
    }
    cl_pw_descend(pw, n);
}

/* A leaf finished with sum s: close the nodes it completes, then move to the next leaf. */
static void cl_pw_leaf_done(cl_pairwise_t *pw, double s)
{
    while (pw->depth > 0) {
        const int top = pw->depth - 1;
        if (!pw->in_right[top]) {
            size_t half = pw->len[top] / 2U;
            half -= half % 8U;
            pw->left[top] = s;
            pw->in_right[top] = 1;
            cl_pw_descend(pw, pw->len[top] - half);
            return;
        }
        s = pw->left[top] + s;
        pw->depth = top;
    }
    pw->total = 0.0 + s;      /* numpy starts the reduction from the identity */
    pw->done = 1;
}

static inline void cl_pw_add(cl_pairwise_t *pw, double v)
{
    const size_t n = pw->leaf_len;
    const size_t i = pw->leaf_i;
    if (n < 8U) {
        pw->res += v;
    } else if (i < 8U) {
        pw->r[i] = v;
    } else if (i < n - (n % 8U)) {
        pw->r[i % 8U] += v;
    } else {
        pw->res += v;
    }
    pw->leaf_i = i + 1U;
    if (n >= 8U && pw->leaf_i == n - (n % 8U)) {
        pw->res = ((pw->r[0] + pw->r[1]) + (pw->r[2] + pw->r[3])) + ((pw->r[4] + pw->r[5]) + (pw->r[6] + pw->r[7]));
    }
    if (pw->leaf_i == n) {
        cl_pw_leaf_done(pw, pw->res);
    }
}

/* The running metrics of closed_loop_metrics. */
typedef struct {
    cl_pairwise_t err_all, err_settled, rate_sq;
    double max_all, max_settled, u_prev;
    int nan_all, nan_settled;
} cl_metrics_acc_t;

static inline void cl_track(cl_pairwise_t *sum, double *max, int *nan_seen, double err)
{
    cl_pw_add(sum, err);
    if (isnan(err)) {
        *nan_seen = 1;
    } else if (err > *max) {
        *max = err;
    }
}

static double cl_mean(const cl_pairwise_t *sum, size_t count)
{
    return (count == 0U) ? CL_NAN : sum->total / (double)count;
}

size_t closed_loop_state_words(void)
{
    return sizeof(CTRL_STATE_T) / 4U;
}

/*
 * The one loop of closed_loop_run and closed_loop_metrics: trace (any pointer NULL: not
 * recorded) and acc (NULL: none) only watch; the order of operations is the same either way.
 */
static void cl_loop(const pma_plant_params_t *params, double dt, double x0, double p0, const double *r,
                    const double *r_dot, const double *r_ddot, size_t n, const void *coefficients,
                    double *x_out, double *xdot_out, double *p_out, double *y_out, double *u_out,
                    unsigned char *state_bytes, cl_metrics_acc_t *acc, size_t settled_from, size_t *diverged,
                    const double *force)
{
    pma_plant_t plant;
    CTRL_STATE_T st;
    size_t k = 0U;

    memset(&plant, 0, sizeof plant);
    memset(&st, 0, sizeof st);
    pma_plant_init(&plant, params, dt, x0, p0);
    /* bumpless start: the first measurement, and the pressure that holds the muscle at rest */
    {
        const double y0 = pma_plant_measure(&plant);
        CTRL_INIT(&st, CL_IN(y0, _Y_FRAC_BITS), CL_IN(pma_plant_pressure(&plant), _U_FRAC_BITS));
    }
#if defined(CTRL_TUNABLE)
    if (coefficients != NULL) {
        CTRL_SET_COEFFICIENTS(&st, coefficients);
    }
#else
    (void)coefficients;
#endif
    for (k = 0U; k < n; ++k) {
        const double y = pma_plant_measure(&plant);
        const double x = pma_plant_x(&plant);
        const double xdot = pma_plant_xdot(&plant);
        const double p = pma_plant_pressure(&plant);
        double u = 0.0;
        if (x_out != NULL) {
            x_out[k] = x;
            xdot_out[k] = xdot;
            p_out[k] = p;
            y_out[k] = y;
        }
        if (state_bytes != NULL) {
            memcpy(&state_bytes[k * sizeof st], &st, sizeof st);
        }
        u = CL_OUT(CTRL_STEP(&st, CL_IN(y, _Y_FRAC_BITS), CL_IN(r[k], _R_FRAC_BITS),
                             CL_IN(r_dot[k], _R_DOT_FRAC_BITS), CL_IN(r_ddot[k], _R_DDOT_FRAC_BITS)));
        if (u_out != NULL) {
            u_out[k] = u;
        }
        if (acc != NULL) {
            const double err = fabs(r[k] - x);
            if (*diverged == n && !(isfinite(x) && isfinite(xdot) && isfinite(p))) {
                *diverged = k;
            }
            cl_track(&acc->err_all, &acc->max_all, &acc->nan_all, err);
            if (k >= settled_from) {
                cl_track(&acc->err_settled, &acc->max_settled, &acc->nan_settled, err);
            }
            if (k > 0U) {
                const double du = (u - acc->u_prev) / dt;
                cl_pw_add(&acc->rate_sq, du * du);
            }
            acc->u_prev = u;
        }
        if (force != NULL) {
            pma_plant_set_force(&plant, force[k]);
        }
        pma_plant_step(&plant, u);
    }
}

size_t closed_loop_run(const pma_plant_params_t *params, double dt, double x0, double p0,
                       const double *r, const double *r_dot, const double *r_ddot, size_t n,
                       double *x_out, double *xdot_out, double *p_out, double *y_out,
                       double *u_out, void *state_out, const void *coefficients, const double *force)
{
    size_t diverged = n;
    cl_loop(params, dt, x0, p0, r, r_dot, r_ddot, n, coefficients, x_out, xdot_out, p_out, y_out, u_out,
            (unsigned char *)state_out, NULL, n, &diverged, force);
    return n;
}

size_t closed_loop_metrics(const pma_plant_params_t *params, double dt, double x0, double p0,
                           const double *r, const double *r_dot, const double *r_ddot, size_t n,
                           size_t settled_from, double *metrics_out, const void *coefficients,
                           const double *force)
{
    cl_metrics_acc_t acc;
    size_t diverged = n;
    const size_t settled = (settled_from < n) ? n - settled_from : 0U;

    memset(&acc, 0, sizeof acc);
    cl_pw_init(&acc.err_all, n);
    cl_pw_init(&acc.err_settled, settled);
    cl_pw_init(&acc.rate_sq, (n > 0U) ? n - 1U : 0U);
    cl_loop(params, dt, x0, p0, r, r_dot, r_ddot, n, coefficients, NULL, NULL, NULL, NULL, NULL, NULL, &acc,
            settled_from, &diverged, force);
    metrics_out[0] = cl_mean(&acc.err_all, n);
    metrics_out[1] = (n == 0U || acc.nan_all) ? CL_NAN : acc.max_all;
    metrics_out[2] = cl_mean(&acc.err_settled, settled);
    metrics_out[3] = (settled == 0U || acc.nan_settled) ? CL_NAN : acc.max_settled;
    metrics_out[4] = (n > 1U) ? sqrt(acc.rate_sq.total / (double)(n - 1U)) : 0.0;
    return diverged;
}
