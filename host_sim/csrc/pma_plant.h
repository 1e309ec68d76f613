/*
 * pma_plant.h - host-only simulation of a pneumatic muscle actuator (PMA).
 *
 * Plant (SI units, pressure in bar), the three-element model of paper.md (eq. 1-2):
 *
 *     m x'' + b(P, dir) x' + (k0 + k1 P) x = f0 + f1 P - m g,      m = mass + load
 *     b = b0i + b1i P  while inflating  (x' >= 0)
 *     b = b0d + b1d P  while deflating  (x' <  0)
 *
 * Valve: P' = (clamp(u_cmd, p_min, p_max) - P) / valve_tau. The command is held constant over a
 * control period (zero-order hold), so the pressure inside the period is the exact lag solution
 * P(s) = Pc + (P(0) - Pc) exp(-s / valve_tau), 0 <= s <= dt. valve_tau <= 0: P = Pc over the
 * whole period (ideal valve).
 *
 * Mechanics: classical RK4 with `substeps` equal steps per control period; at every RK stage the
 * pressure is the exact lag value at the stage time and the damping branch is chosen from the
 * sign of the stage velocity.
 *
 * Sensor: counts = clamp(floor(x / q + 0.5), 0, 2^bits - 1) with q = sensor_range / 2^bits;
 * y = counts * q + sensor_bias + sensor_noise * n, n ~ N(0, 1) from the generator below (drawn
 * only when sensor_noise > 0).
 *
 * Noise generator (reproduced bit for bit by host_sim/plant.py):
 *   splitmix64: state += 0x9E3779B97F4A7C15; z = state;
 *               z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9; z = (z ^ (z >> 27)) * 0x94D049BB133111EB;
 *               return z ^ (z >> 31)                       (initial state = seed)
 *   uniform:    u = ((z >> 11) + 1) * 2^-53, in (0, 1]
 *   normal:     Box-Muller, cosine branch only: n = sqrt(-2 log(u1)) * cos(2 pi u2), u1 drawn first.
 *
 * C99, double precision, no dynamic memory. For results bit-identical to the Python model, build
 * without floating-point contraction (-ffp-contract=off; -std=c99 implies it with gcc).
 *
 * The region between the CDEF markers holds only plain declarations so that it can be passed to
 * cffi's FFI.cdef() verbatim.
 */
#ifndef PMA_PLANT_H
#define PMA_PLANT_H

#include <stdint.h>

/* CDEF-BEGIN */
typedef struct {
    double mass;          /* moving mass without load, kg */
    double load;          /* extra load mass, kg */
    double f0;            /* force offset, N */
    double f1;            /* force per pressure, N/bar */
    double k0;            /* stiffness, N/m */
    double k1;            /* stiffness per pressure, N/(m bar) */
    double b0i;           /* damping while inflating (velocity >= 0), N s/m */
    double b1i;           /* damping per pressure while inflating, N s/(m bar) */
    double b0d;           /* damping while deflating (velocity < 0), N s/m */
    double b1d;           /* damping per pressure while deflating, N s/(m bar) */
    double gravity;       /* m/s^2 */
    double valve_tau;     /* valve lag time constant, s (<= 0: ideal valve) */
    double p_min;         /* valve clamp, bar */
    double p_max;         /* valve clamp, bar */
    double sensor_range;  /* m over the full ADC scale */
    uint32_t sensor_bits; /* ADC resolution, 1..32 */
    double sensor_noise;  /* Gaussian noise standard deviation, m */
    double sensor_bias;   /* constant offset, m */
    uint64_t seed;        /* noise generator seed */
    uint32_t substeps;    /* RK4 steps per control period (0 is treated as 1) */
} pma_plant_params_t;

typedef struct {
    pma_plant_params_t prm; /* copy of the parameters */
    double dt;              /* control period, s */
    double m;               /* mass + load */
    double mg;              /* m * gravity */
    double q;               /* quantisation step, sensor_range / 2^bits */
    double max_count;       /* 2^bits - 1 */
    double x;               /* position (contraction), m */
    double xdot;            /* velocity, m/s */
    double p;               /* muscle pressure, bar */
    uint64_t rng;           /* splitmix64 state */
} pma_plant_t;

/* Initialise: copy the parameters, seed the noise generator, put the plant at rest
 * (xdot = 0) with pressure clamp(p0, p_min, p_max) and position x0; x0 = NaN selects the static
 * equilibrium of that pressure. */
void pma_plant_init(pma_plant_t *plant, const pma_plant_params_t *params, double dt, double x0,
                    double p0);
/* Overwrite the mechanical state and the pressure (pressure not clamped); the generator is kept. */
void pma_plant_set_state(pma_plant_t *plant, double x, double xdot, double p);
/* Advance exactly one control period dt with the command u_cmd (bar) held constant. */
void pma_plant_step(pma_plant_t *plant, double u_cmd);
/* Static equilibrium position at constant pressure p: (f0 + f1 p - m g) / (k0 + k1 p). */
double pma_plant_equilibrium(const pma_plant_params_t *params, double p);
/* Sensor counts of position x (no bias, no noise). */
uint32_t pma_plant_counts(const pma_plant_t *plant, double x);
/* One measurement of the current position: quantised + bias + noise (advances the generator). */
double pma_plant_measure(pma_plant_t *plant);
double pma_plant_x(const pma_plant_t *plant);
double pma_plant_xdot(const pma_plant_t *plant);
double pma_plant_pressure(const pma_plant_t *plant);
/* The noise generator, exposed for tests. */
uint64_t pma_rng_next(uint64_t *state);
double pma_rng_uniform(uint64_t *state);
double pma_rng_normal(uint64_t *state);
/* CDEF-END */

#endif /* PMA_PLANT_H */
