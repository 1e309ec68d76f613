/*
 * pma_plant.c - host-only PMA plant simulation; see pma_plant.h for the model and the algorithm.
 *
 * host_sim/loop/plant.py implements the same algorithm with the same operation order; keep the two in
 * step when changing either.
 */
#include "pma_plant.h"

#include <math.h>

#define PMA_TWO_PI 6.283185307179586 /* the double nearest 2 pi (== 2 * math.pi in Python) */
#define PMA_TWO_M53 (1.0 / 9007199254740992.0) /* 2^-53 */
#define PMA_HIST_LEN PMA_PLANT_HISTORY
#define PMA_DELAY_SNAP 1e-9 /* periods: a delay this close to a whole number of periods is one */

/* The declared history length and the buffer of the struct must agree (C99 static assertion). */
typedef char pma_hist_len_check[(sizeof(((pma_plant_t *)0)->u_hist) ==
                                 PMA_PLANT_HISTORY * sizeof(double)) ? 1 : -1];

uint64_t pma_rng_next(uint64_t *state)
{
    uint64_t z;
    *state += UINT64_C(0x9E3779B97F4A7C15);
    z = *state;
    z = (z ^ (z >> 30)) * UINT64_C(0xBF58476D1CE4E5B9);
    z = (z ^ (z >> 27)) * UINT64_C(0x94D049BB133111EB);
    return z ^ (z >> 31);
}

double pma_rng_uniform(uint64_t *state)
{
    return (double)((pma_rng_next(state) >> 11) + 1u) * PMA_TWO_M53;
}

double pma_rng_normal(uint64_t *state)
{
    double u1 = pma_rng_uniform(state);
    double u2 = pma_rng_uniform(state);
    return sqrt(-2.0 * log(u1)) * cos(PMA_TWO_PI * u2);
}

static double clamp_pressure(const pma_plant_params_t *prm, double u)
{
    if (u < prm->p_min) {
        u = prm->p_min;
    }
    if (u > prm->p_max) {
        u = prm->p_max;
    }
    return u;
}

double pma_plant_equilibrium(const pma_plant_params_t *params, double p)
{
    double m = params->mass + params->load;
    double mg = m * params->gravity;
    return ((params->f0 + params->f1 * p) - mg) / (params->k0 + params->k1 * p);
}

/* Whole periods nd and switch instant s_sw of the delay (see pma_plant.h). */
static void split_delay(pma_plant_t *plant)
{
    const double max_n = (double)(PMA_HIST_LEN - 2u);
    double r = plant->prm.delay / plant->dt;
    double whole = 0.0;
    plant->delay_s = 0.0;
    if (!(r > 0.0)) { /* zero, negative or NaN */
        plant->delay_n = 0u;
        return;
    }
    if (r > max_n) {
        plant->delay_n = PMA_HIST_LEN - 2u;
        return;
    }
    whole = floor(r + 0.5);
    if (fabs(r - whole) <= PMA_DELAY_SNAP) {
        plant->delay_n = (uint32_t)whole;
        return;
    }
    whole = floor(r);
    plant->delay_n = (uint32_t)whole;
    plant->delay_s = plant->prm.delay - whole * plant->dt;
}

void pma_plant_init(pma_plant_t *plant, const pma_plant_params_t *params, double dt, double x0,
                    double p0)
{
    uint32_t i;
    plant->prm = *params;
    if (plant->prm.substeps < 1u) {
        plant->prm.substeps = 1u;
    }
    plant->dt = dt;
    plant->m = params->mass + params->load;
    plant->mg = plant->m * params->gravity;
    plant->q = params->sensor_range / ldexp(1.0, (int)params->sensor_bits);
    plant->max_count = ldexp(1.0, (int)params->sensor_bits) - 1.0;
    plant->rng = params->seed;
    plant->p = clamp_pressure(params, p0);
    plant->x = isnan(x0) ? pma_plant_equilibrium(params, plant->p) : x0;
    plant->xdot = 0.0;
    for (i = 0u; i < PMA_HIST_LEN; ++i) {
        plant->u_hist[i] = plant->p;
    }
    plant->hist_head = 0u;
    split_delay(plant);
}

void pma_plant_set_state(pma_plant_t *plant, double x, double xdot, double p)
{
    plant->x = x;
    plant->xdot = xdot;
    plant->p = p;
}

/* Acceleration; the damping branch follows the sign of the (stage) velocity v. */
static double accel(const pma_plant_t *plant, double x, double v, double p)
{
    const pma_plant_params_t *k = &plant->prm;
    double b = (v >= 0.0) ? (k->b0i + k->b1i * p) : (k->b0d + k->b1d * p);
    return ((((k->f0 + k->f1 * p) - plant->mg) - b * v) - (k->k0 + k->k1 * p) * x) / plant->m;
}

/* One piece of constant valve target c, starting at period time t0 from pressure p0; see
 * pma_plant.h for the four cases. */
enum { SEG_IDEAL, SEG_LAG, SEG_RAMP_LAG, SEG_RAMP };

typedef struct {
    int mode;
    double t0; /* period time at which the piece starts, s */
    double p0; /* pressure at t0, bar */
    double c;  /* target, bar */
    double sg; /* +1 / -1: direction of the ramp */
    double s1; /* end of the ramp, s after t0 */
} valve_seg_t;

static void seg_start(valve_seg_t *seg, const pma_plant_params_t *prm, double t0, double p0,
                      double c)
{
    const double rate = prm->valve_rate;
    const double tau = prm->valve_tau;
    const double e = c - p0;
    const double ae = fabs(e);
    seg->t0 = t0;
    seg->p0 = p0;
    seg->c = c;
    seg->sg = (e < 0.0) ? -1.0 : 1.0;
    seg->s1 = 0.0;
    if (rate > 0.0) {
        if (tau > 0.0) {
            if (ae > rate * tau) {
                seg->mode = SEG_RAMP_LAG;
                seg->s1 = (ae - rate * tau) / rate;
            } else {
                seg->mode = SEG_LAG;
            }
        } else {
            seg->mode = SEG_RAMP;
            seg->s1 = ae / rate;
        }
    } else {
        seg->mode = (tau > 0.0) ? SEG_LAG : SEG_IDEAL;
    }
}

/* Exact valve pressure at period time t (t >= seg->t0). */
static double seg_pressure(const valve_seg_t *seg, const pma_plant_params_t *prm, double t)
{
    const double s = t - seg->t0;
    double p = seg->c;
    switch (seg->mode) {
    case SEG_LAG:
        p = seg->c + (seg->p0 - seg->c) * exp(-s / prm->valve_tau);
        break;
    case SEG_RAMP_LAG:
        if (s < seg->s1) {
            p = seg->p0 + seg->sg * (prm->valve_rate * s);
        } else {
            p = seg->c - seg->sg * (prm->valve_rate * prm->valve_tau) *
                             exp(-(s - seg->s1) / prm->valve_tau);
        }
        break;
    case SEG_RAMP:
        if (s < seg->s1) {
            p = seg->p0 + seg->sg * (prm->valve_rate * s);
        }
        break;
    default: /* SEG_IDEAL */
        break;
    }
    return p;
}

/* Pressure at the start of the piece: p0, or the target for the ideal valve (which jumps). */
static double seg_initial(const valve_seg_t *seg)
{
    return (seg->mode == SEG_IDEAL) ? seg->c : seg->p0;
}

/* Period time of the half-substep node j (dt j / (2 n); exactly dt at j = 2 n). */
static double node_time(const pma_plant_t *plant, uint32_t j, uint32_t n)
{
    return (j == 2u * n) ? plant->dt : plant->dt * (double)j / (double)(2u * n);
}

/* One classical RK4 step of length h; pa, pb, pe: pressure at the start, middle and end. */
static void rk4(const pma_plant_t *plant, double *xp, double *vp, double h, double pa, double pb,
                double pe)
{
    const double hh = 0.5 * h;
    const double h6 = h / 6.0;
    const double x = *xp;
    const double v = *vp;
    double k1x, k1v, k2x, k2v, k3x, k3v, k4x, k4v;
    k1x = v;
    k1v = accel(plant, x, v, pa);
    k2x = v + hh * k1v;
    k2v = accel(plant, x + hh * k1x, k2x, pb);
    k3x = v + hh * k2v;
    k3v = accel(plant, x + hh * k2x, k3x, pb);
    k4x = v + h * k3v;
    k4v = accel(plant, x + h * k3x, k4x, pe);
    *xp = x + h6 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
    *vp = v + h6 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
}

void pma_plant_step(pma_plant_t *plant, double u_cmd)
{
    const pma_plant_params_t *prm = &plant->prm;
    const uint32_t n = prm->substeps;
    const double h = plant->dt / (double)n;
    const uint32_t len = PMA_HIST_LEN;
    const double s_sw = plant->delay_s;
    int pending = s_sw > 0.0;
    double c_a, c_b;
    valve_seg_t seg;
    double x = plant->x;
    double v = plant->xdot;
    double pa, pb, pe;
    uint32_t i;

    plant->hist_head = (plant->hist_head + 1u) % len;
    plant->u_hist[plant->hist_head] = clamp_pressure(prm, u_cmd);
    c_b = plant->u_hist[(plant->hist_head + len - plant->delay_n) % len];
    c_a = pending ? plant->u_hist[(plant->hist_head + len - plant->delay_n - 1u) % len] : c_b;

    seg_start(&seg, prm, 0.0, plant->p, c_a);
    pa = seg_initial(&seg);
    pe = pa;
    for (i = 0u; i < n; ++i) {
        const double t0 = node_time(plant, 2u * i, n);
        const double t1 = node_time(plant, 2u * i + 2u, n);
        if (pending && s_sw <= t0) { /* the switch falls on this step's start */
            seg_start(&seg, prm, s_sw, pa, c_b);
            pa = seg_initial(&seg);
            pending = 0;
        }
        if (pending && s_sw < t1) { /* split this step at the switch */
            const double ha = s_sw - t0;
            const double hb = t1 - s_sw;
            pb = seg_pressure(&seg, prm, t0 + 0.5 * ha);
            pe = seg_pressure(&seg, prm, s_sw);
            rk4(plant, &x, &v, ha, pa, pb, pe);
            seg_start(&seg, prm, s_sw, pe, c_b);
            pa = seg_initial(&seg);
            pb = seg_pressure(&seg, prm, s_sw + 0.5 * hb);
            pe = seg_pressure(&seg, prm, t1);
            rk4(plant, &x, &v, hb, pa, pb, pe);
            pending = 0;
        } else {
            pb = seg_pressure(&seg, prm, node_time(plant, 2u * i + 1u, n));
            pe = seg_pressure(&seg, prm, t1);
            rk4(plant, &x, &v, h, pa, pb, pe);
        }
        pa = pe;
    }
    plant->x = x;
    plant->xdot = v;
    plant->p = pe;
}

uint32_t pma_plant_counts(const pma_plant_t *plant, double x)
{
    double r = floor((x - plant->prm.sensor_min) / plant->q + 0.5);
    if (!(r >= 0.0)) { /* negative or NaN */
        r = 0.0;
    }
    if (r > plant->max_count) {
        r = plant->max_count;
    }
    return (uint32_t)r;
}

double pma_plant_measure(pma_plant_t *plant)
{
    double y = (plant->prm.sensor_min + (double)pma_plant_counts(plant, plant->x) * plant->q) +
               plant->prm.sensor_bias;
    if (plant->prm.sensor_noise > 0.0) {
        y = y + plant->prm.sensor_noise * pma_rng_normal(&plant->rng);
    }
    return y;
}

double pma_plant_x(const pma_plant_t *plant)
{
    return plant->x;
}

double pma_plant_xdot(const pma_plant_t *plant)
{
    return plant->xdot;
}

double pma_plant_pressure(const pma_plant_t *plant)
{
    return plant->p;
}
