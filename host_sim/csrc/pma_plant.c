/*
 * pma_plant.c - host-only PMA plant simulation; see pma_plant.h for the model and the algorithm.
 *
 * host_sim/plant.py implements the same algorithm with the same operation order; keep the two in
 * step when changing either.
 */
#include "pma_plant.h"

#include <math.h>

#define PMA_TWO_PI 6.283185307179586 /* the double nearest 2 pi (== 2 * math.pi in Python) */
#define PMA_TWO_M53 (1.0 / 9007199254740992.0) /* 2^-53 */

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

void pma_plant_init(pma_plant_t *plant, const pma_plant_params_t *params, double dt, double x0,
                    double p0)
{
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

/* Exact lag pressure at the half-substep node j (time s = dt j / (2 n)) of the current period. */
static double lag_pressure(const pma_plant_t *plant, double p_start, double pc, uint32_t j,
                           uint32_t n)
{
    double s = (j == 2u * n) ? plant->dt : plant->dt * (double)j / (double)(2u * n);
    return pc + (p_start - pc) * exp(-s / plant->prm.valve_tau);
}

void pma_plant_step(pma_plant_t *plant, double u_cmd)
{
    const uint32_t n = plant->prm.substeps;
    const double h = plant->dt / (double)n;
    const double hh = 0.5 * h;
    const double h6 = h / 6.0;
    const double pc = clamp_pressure(&plant->prm, u_cmd);
    const double p_start = plant->p;
    const int ideal = !(plant->prm.valve_tau > 0.0);
    double x = plant->x;
    double v = plant->xdot;
    double pa = ideal ? pc : p_start;
    double pb = pa;
    double pe = pa;
    uint32_t i;

    for (i = 0u; i < n; ++i) {
        double k1x, k1v, k2x, k2v, k3x, k3v, k4x, k4v;
        if (!ideal) {
            pb = lag_pressure(plant, p_start, pc, 2u * i + 1u, n);
            pe = lag_pressure(plant, p_start, pc, 2u * i + 2u, n);
        }
        k1x = v;
        k1v = accel(plant, x, v, pa);
        k2x = v + hh * k1v;
        k2v = accel(plant, x + hh * k1x, k2x, pb);
        k3x = v + hh * k2v;
        k3v = accel(plant, x + hh * k2x, k3x, pb);
        k4x = v + h * k3v;
        k4v = accel(plant, x + h * k3x, k4x, pe);
        x = x + h6 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
        v = v + h6 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        pa = pe;
    }
    plant->x = x;
    plant->xdot = v;
    plant->p = pe;
}

uint32_t pma_plant_counts(const pma_plant_t *plant, double x)
{
    double r = floor(x / plant->q + 0.5);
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
    double y = (double)pma_plant_counts(plant, plant->x) * plant->q + plant->prm.sensor_bias;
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
