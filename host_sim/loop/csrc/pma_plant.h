/*
 * pma_plant.h - host-only simulation of a pneumatic muscle actuator (PMA).
 *
 * Plant (SI units, pressure in bar), the paper's three-element model (eq. 1-2):
 *
 *     m x'' + b(P, dir) x' + (k0 + k1 P) x = f0 + f1 P - m g + F_ext - F_c tanh(x' / v_c),  m = mass + load
 *     b = b0i + b1i P  while inflating  (x' >= 0)
 *     b = b0d + b1d P  while deflating  (x' <  0)
 *
 * F_ext: an external force (N, + lifts the load), held over each period (pma_plant_set_force, 0
 * unless set). F_c = `friction` (N, >= 0): Coulomb friction smoothed over the velocity v_c =
 * `friction_velocity` (m/s); its slope F_c / v_c at rest counts as a pole for the step rule below.
 *
 * Valve. The command is a zero-order-hold signal, u(t) = u[k] on [kT, (k+1)T). The valve sees
 * it through a transport delay D = `delay` (>= 0, not rounded to T), its gain G = `valve_gain`
 * (the pressure delivered per pressure commanded: a supply pressure off its nominal) and the clamp:
 *     c(t) = clamp(G u(t - D), p_min, p_max),   u(t) = p_init for t < 0,
 * then, with a hysteresis band H = `valve_backlash` > 0, the target moves only once the clamped
 * command leaves the band around it: c' = c - H/2 above c' + H/2, c + H/2 below c' - H/2, else kept
 * (c' = p_init at init; applied as each command enters the delay line, which a pure delay commutes with);
 * p_init being the (clamped) pressure given to pma_plant_init. With D = nd T + s_sw (nd whole
 * periods, 0 <= s_sw < T) the target inside period k is c_a = clamp(u[k-nd-1]) on [0, s_sw) and
 * c_b = clamp(u[k-nd]) on [s_sw, T): one switch per period at most. A delay within 1e-9 T of a
 * whole number of periods is taken as that whole number (s_sw = 0, no switch). The last
 * PMA_PLANT_HISTORY commands are kept, so nd <= PMA_PLANT_HISTORY - 2; a larger delay is cut
 * to that many periods (the configuration refuses it), a negative or NaN one is taken as 0.
 *
 * The pressure follows the target with the first-order lag valve_tau and the slew limit
 * R = valve_rate (bar/s, <= 0: none) while filling, R = valve_rate_exhaust while exhausting (< 0: the
 * same as filling): P' = clamp((c - P) / valve_tau, -R, R), R of the piece's direction sign(c - P0).  Solved exactly
 * on each piece of constant target c starting at s = 0 from P0 (e = c - P0, sg = sign(e)):
 *   R <= 0, valve_tau > 0:  P(s) = c + (P0 - c) exp(-s / valve_tau)       (the plain lag)
 *   R <= 0, valve_tau <= 0: P(s) = c                                      (ideal valve)
 *   R > 0,  valve_tau > 0:  if |e| > R valve_tau: linear ramp P = P0 + sg R s while
 *                           s < s1 = (|e| - R valve_tau) / R, then the lag
 *                           P = c - sg R valve_tau exp(-(s - s1) / valve_tau) (C1 at s1);
 *                           otherwise the plain lag (it never exceeds R)
 *   R > 0,  valve_tau <= 0: ramp P = P0 + sg R s while s < s1 = |e| / R, then P = c.
 * The pressure is continuous across a target switch (the new piece starts from P(s_sw)), except
 * for the ideal valve, which jumps to the new target. |P(t2) - P(t1)| <= R |t2 - t1| when R > 0.
 *
 * Mechanics. The period is cut at the target switch s_sw and where a slew ramp ends; on each
 * piece the pressure is one of the closed forms above. The damping branch is that of the sign of
 * the velocity (at v = 0: of the acceleration, where the velocity is about to go).
 *   Constant pressure (ideal valve, a ramp's hold, a lag at its target; k0 + k1 P > 0; no
 *   friction, which is not linear: with friction the piece is a varying one, below): within a
 *   branch the muscle is the linear oscillator x'' + 2 al x' + w x = w x_e (al = b / 2m,
 *   w = (k0 + k1 P) / m), solved exactly: with y = x - x_e, d2 = al^2 - w,
 *   (x_e = (f0 + f1 P - m g + F_ext) / (k0 + k1 P)),
 *       y(s) = exp(-al s) (C y0 + S (al y0 + v0)),   v(s) = exp(-al s) (C v0 - S (w y0 + al v0)),
 *   C = cosh(d s), S = sinh(d s) / d (cos, sin / d with d = sqrt(-d2) when d2 < 0; 1, s when 0).
 *   The velocity's zero, S / C = v0 / (w y0 + al v0), is solved in closed form (atanh, atan); there
 *   v is set to 0 and the other branch continues (at most PMA_EVENTS_MAX zeros per piece).
 *   Varying pressure (a lag, a ramp): `steps` equal classical RK4 steps per period, steps =
 *   min(substeps, max(n0, ceil(4 T / valve_tau), ceil(T r))), r the fastest pole's rate bound
 *   max(b / m, sqrt(k / m)) over both branches and P in [p_min, p_max], n0 = 3 on a lag of ten
 *   periods or more (valve_tau >= 10 T: the pressure barely bends over a period), else 4 (a piece
 *   of the period gets its share of the steps, at least one),
 *   the stage pressures the closed form (on a lag successive exp(-s / valve_tau) by the factor of
 *   half a step), the branch fixed for the step. A step ending with the velocity of the other
 *   sign is restarted at the zero of the cubic Hermite interpolant of v over the step (v and x''
 *   at both ends; Newton from the secant inside the bracket, PMA_HERMITE_ITERATIONS times), v set
 *   to 0 there and the rest of the step taken on the other branch: every RK4 step sees a smooth
 *   right-hand side, so the method keeps its fourth order across a reversal.
 * Accuracy, against DOP853 (rtol 1e-12) with events at the velocity's zeros (tests/host/
 * test_plant_accuracy.py, the corners of examples/paper.toml's [uncertainty]): rounding (< 1e-15 m)
 * on an ideal valve; below 1e-9 m for a lag of 1 ms or more (9.5e-10 m the worst measured, the
 * nominal muscle behind a 1 ms lag on 4 steps; 6.6e-10 m on the 3 steps of a lag of ten periods, over
 * plants drawn from [uncertainty]).
 * `substeps` only caps the steps: a lag shorter than 4 T / substeps gets fewer than the rule asks
 * (and less accuracy); identification searches with a low cap (host_sim/identify/estimate.py).
 *
 * Sensor: span [sensor_min, sensor_min + sensor_range], q = sensor_range / 2^bits,
 * counts = clamp(floor((x - sensor_min) / q + 0.5), 0, 2^bits - 1);
 * y = (sensor_min + counts * q) + sensor_bias + sensor_noise * n, n ~ N(0, 1) from the generator
 * below (drawn only when sensor_noise > 0).
 *
 * Noise generator (reproduced bit for bit by host_sim/loop/plant.py):
 *   splitmix64: state += 0x9E3779B97F4A7C15; z = state;
 *               z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9; z = (z ^ (z >> 27)) * 0x94D049BB133111EB;
 *               return z ^ (z >> 31)                       (initial state = seed)
 *   uniform:    u = ((z >> 11) + 1) * 2^-53, in (0, 1]
 *   normal:     Box-Muller, u1 drawn first: r = sqrt(-2 log(u1)), a = 2 pi u2; the sensor takes
 *               r cos(a), then r sin(a) at its next draw (pma_rng_normal: the cosine alone).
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
    double friction;      /* Coulomb friction force, N (0: none) */
    double friction_velocity; /* m/s over which the friction is smoothed (tanh), > 0 when friction > 0 */
    double valve_gain;    /* delivered / commanded pressure, > 0 (1: nominal supply) */
    double valve_tau;     /* valve lag time constant, s (<= 0: ideal valve) */
    double valve_rate;    /* valve slew limit |P'| <= valve_rate, bar/s (<= 0: no limit); while filling */
    double valve_rate_exhaust; /* the limit while exhausting, bar/s (< 0: valve_rate; 0: none) */
    double valve_backlash; /* the valve's hysteresis band, bar (0: none) */
    double delay;         /* transport delay command -> valve, s (0 .. (PMA_PLANT_HISTORY-2) dt) */
    double p_min;         /* valve clamp, bar */
    double p_max;         /* valve clamp, bar */
    double sensor_min;    /* position at ADC count 0, m */
    double sensor_range;  /* m over the full ADC scale */
    uint32_t sensor_bits; /* ADC resolution, 1..32 */
    double sensor_noise;  /* Gaussian noise standard deviation, m */
    double sensor_bias;   /* constant offset, m */
    uint64_t seed;        /* noise generator seed */
    uint32_t substeps;    /* at most this many RK4 steps per period (0 is treated as 1) */
    uint32_t fixed_grid;  /* nonzero: the former integrator, for measuring only (pma_plant.c) */
} pma_plant_params_t;

typedef struct {
    pma_plant_params_t prm; /* copy of the parameters */
    double dt;              /* control period, s */
    double m;               /* mass + load */
    double mg;              /* m * gravity */
    double q;               /* quantisation step, sensor_range / 2^bits */
    double inv_q;           /* 1 / q when q is a power of two (the division exact as a product), else 0 */
    double max_count;       /* 2^bits - 1 */
    double x;               /* position (contraction), m */
    double xdot;            /* velocity, m/s */
    double p;               /* muscle pressure, bar */
    uint64_t rng;           /* splitmix64 state */
    double u_hist[4096];    /* clamped commands, ring buffer of PMA_PLANT_HISTORY (see below) */
    uint32_t hist_head;     /* index of the newest command in u_hist */
    uint32_t delay_n;       /* whole periods of the delay, nd */
    double delay_s;         /* switch instant inside the period, s (0: no switch) */
    double inv_m;           /* 1 / m */
    double f_ext;           /* external force of the present period, N */
    double backlash_out;    /* the target the valve holds inside its hysteresis band, bar */
    uint32_t steps;         /* RK4 steps per period where the pressure varies (see above) */
    double lag_s[6];        /* spans s every period meets on a lag (PMA_LAG_CACHE, pma_plant.c) ... */
    double lag_e[6];        /* ... and their exp(-s / valve_tau), computed once at init */
    double noise_spare;     /* the sine branch of the last Box-Muller pair ... */
    uint32_t noise_held;    /* ... nonzero: not drawn yet (the sensor's next noise) */
} pma_plant_t;

/* Initialise: copy the parameters, seed the noise generator, put the plant at rest
 * (xdot = 0) with pressure clamp(p0, p_min, p_max) and position x0; x0 = NaN selects the static
 * equilibrium of that pressure. The command history is filled with that pressure (the valve
 * input before the first command). */
void pma_plant_init(pma_plant_t *plant, const pma_plant_params_t *params, double dt, double x0,
                    double p0);
/* Overwrite the mechanical state and the pressure (pressure not clamped); the generator and the
 * command history are kept. */
void pma_plant_set_state(pma_plant_t *plant, double x, double xdot, double p);
/* The external force F_ext (N) from the next step on, held until set again (0 after init). */
void pma_plant_set_force(pma_plant_t *plant, double force);
/* Advance exactly one control period dt with the command u_cmd (bar) held constant; the valve
 * sees it after the transport delay. */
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
/* The noise generator, exposed for tests (pma_rng_normal: Box-Muller's cosine branch alone). */
uint64_t pma_rng_next(uint64_t *state);
double pma_rng_uniform(uint64_t *state);
double pma_rng_normal(uint64_t *state);
/* CDEF-END */

/* Length of pma_plant_t.u_hist (the cffi declarations above take only a literal; keep equal, and
 * equal to PlantConfig.DELAY_HISTORY in codegen/config.py). */
#define PMA_PLANT_HISTORY 4096u

#endif /* PMA_PLANT_H */
