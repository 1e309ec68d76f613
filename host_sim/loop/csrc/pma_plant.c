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
#define PMA_PI 3.141592653589793 /* the double nearest pi (== math.pi) */
#define PMA_STEP_SLACK 1e-9 /* steps: a count this close above a whole number is that number */
#define PMA_AUTO_STEPS 4.0 /* RK4 steps per period where the pressure varies ... */
#define PMA_LONG_LAG_STEPS 3.0 /* ... or this many on a lag of PMA_LONG_LAG periods or more ... */
#define PMA_LONG_LAG 10.0 /* periods */
#define PMA_LAG_STEPS_PER_TAU 4.0 /* ... at least this many per valve time constant ... */
#define PMA_STIFF_STEP 1.0 /* ... and a step at most this over the fastest pole's rate */
#define PMA_EVENTS_MAX 8 /* velocity reversals located per constant-pressure piece */
#define PMA_HERMITE_ITERATIONS 6 /* Newton steps locating a reversal inside an RK4 step */

#define PMA_LAG_CACHE 6u /* the spans of lag_decay's cache: T, s_sw, T - s_sw and their half RK4 steps */

/* The declared lengths and the buffers of the struct must agree (C99 static assertions). */
typedef char pma_lag_cache_check[(sizeof(((pma_plant_t *)0)->lag_s) == PMA_LAG_CACHE * sizeof(double)) ? 1 : -1];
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

/* Box-Muller's polar form of one draw: the radius sqrt(-2 log u1), the angle 2 pi u2 in *angle. */
static double rng_polar(uint64_t *state, double *angle)
{
    const double u1 = pma_rng_uniform(state);
    const double u2 = pma_rng_uniform(state);
    *angle = PMA_TWO_PI * u2;
    return sqrt(-2.0 * log(u1));
}

double pma_rng_normal(uint64_t *state)
{
    double a = 0.0;
    const double r = rng_polar(state, &a);
    return r * cos(a);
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

/* RK4 steps per period on a piece whose pressure varies (see pma_plant.h). */
static double larger(double a, double b)
{
    return (b > a) ? b : a;
}

static uint32_t auto_steps(const pma_plant_params_t *prm, double dt)
{
    const double m = prm->mass + prm->load;
    const double b_max = larger(larger(prm->b0i + prm->b1i * prm->p_min, prm->b0i + prm->b1i * prm->p_max),
                                larger(prm->b0d + prm->b1d * prm->p_min, prm->b0d + prm->b1d * prm->p_max));
    const double k_max = larger(prm->k0 + prm->k1 * prm->p_min, prm->k0 + prm->k1 * prm->p_max);
    double rate = larger(b_max / m, sqrt(larger(k_max, 0.0) / m)); /* the fastest pole, 1/s */
    if (prm->friction > 0.0) { /* the smoothed friction's slope at rest */
        rate = larger(rate, prm->friction / (m * prm->friction_velocity));
    }
    const double base = (prm->valve_tau >= PMA_LONG_LAG * dt) ? PMA_LONG_LAG_STEPS : PMA_AUTO_STEPS;
    double n = larger(base, ceil(dt * rate / PMA_STIFF_STEP - PMA_STEP_SLACK));
    if (prm->valve_tau > 0.0) {
        n = larger(n, ceil(dt / (prm->valve_tau / PMA_LAG_STEPS_PER_TAU) - PMA_STEP_SLACK));
    }
    if (n > (double)prm->substeps) {
        n = (double)prm->substeps;
    }
    return (n < 1.0) ? 1u : (uint32_t)n;
}

/* Equal RK4 steps on span seconds of a period dt taking `steps` per period. */
static uint32_t piece_steps(uint32_t steps, double span, double dt)
{
    double n = ceil((double)steps * span / dt - PMA_STEP_SLACK);
    return (n > 1.0) ? (uint32_t)n : 1u;
}

/* exp(-s / valve_tau): from the cache when s is one of the spans every period meets (the same
 * expression evaluated once at init, so the same value bit for bit), else computed. */
static inline double lag_decay(const pma_plant_t *plant, double s)
{
    uint32_t i;
    for (i = 0u; i < PMA_LAG_CACHE; ++i) {
        if (plant->lag_s[i] == s) {
            return plant->lag_e[i];
        }
    }
    return exp(-s / plant->prm.valve_tau);
}

/* Fill lag_decay's cache: the whole period, the pieces either side of the delay's switch, and
 * the half RK4 step of each (as varying_piece takes them). */
static void lag_cache_init(pma_plant_t *plant)
{
    const double dt = plant->dt;
    const double spans[3] = {dt, plant->delay_s, dt - plant->delay_s};
    uint32_t i;
    for (i = 0u; i < PMA_LAG_CACHE; ++i) {
        plant->lag_s[i] = -1.0;
        plant->lag_e[i] = 0.0;
    }
    if (!(plant->prm.valve_tau > 0.0)) {
        return;
    }
    for (i = 0u; i < 3u; ++i) {
        const double span = spans[i];
        if (span > 0.0) {
            const double half = 0.5 * (span / (double)piece_steps(plant->steps, span, dt));
            plant->lag_s[2u * i] = span;
            plant->lag_e[2u * i] = exp(-span / plant->prm.valve_tau);
            plant->lag_s[2u * i + 1u] = half;
            plant->lag_e[2u * i + 1u] = exp(-half / plant->prm.valve_tau);
        }
    }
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
    plant->steps = auto_steps(&plant->prm, dt);
    plant->m = params->mass + params->load;
    plant->mg = plant->m * params->gravity;
    plant->inv_m = 1.0 / plant->m;
    plant->f_ext = 0.0;
    plant->q = params->sensor_range / ldexp(1.0, (int)params->sensor_bits);
    {
        int e = 0;
        const double mant = frexp(plant->q, &e);
        plant->inv_q = (mant == 0.5) ? ldexp(1.0, 1 - e) : 0.0; /* q = 2^(e-1): 1/q exact */
    }
    plant->max_count = ldexp(1.0, (int)params->sensor_bits) - 1.0;
    plant->rng = params->seed;
    plant->noise_spare = 0.0;
    plant->noise_held = 0u;
    plant->p = clamp_pressure(params, p0);
    plant->backlash_out = plant->p;
    plant->x = isnan(x0) ? pma_plant_equilibrium(params, plant->p) : x0;
    plant->xdot = 0.0;
    for (i = 0u; i < PMA_HIST_LEN; ++i) {
        plant->u_hist[i] = plant->p;
    }
    plant->hist_head = 0u;
    split_delay(plant);
    lag_cache_init(plant);
}

void pma_plant_set_force(pma_plant_t *plant, double force)
{
    plant->f_ext = force;
}

void pma_plant_set_state(pma_plant_t *plant, double x, double xdot, double p)
{
    plant->x = x;
    plant->xdot = xdot;
    plant->p = p;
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
    double rate; /* the slew limit in the piece's direction, bar/s (seg_rate) */
} valve_seg_t;

/* The slew limit of a piece moving in direction sg: valve_rate while filling, valve_rate_exhaust
 * (when >= 0) while exhausting. */
static double seg_rate(const pma_plant_params_t *prm, double sg)
{
    return (sg < 0.0 && prm->valve_rate_exhaust >= 0.0) ? prm->valve_rate_exhaust : prm->valve_rate;
}

static void seg_start(valve_seg_t *seg, const pma_plant_params_t *prm, double t0, double p0,
                      double c)
{
    const double tau = prm->valve_tau;
    const double e = c - p0;
    const double ae = fabs(e);
    double rate = 0.0;
    seg->t0 = t0;
    seg->p0 = p0;
    seg->c = c;
    seg->sg = (e < 0.0) ? -1.0 : 1.0;
    seg->s1 = 0.0;
    rate = seg_rate(prm, seg->sg);
    seg->rate = rate;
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
static inline double seg_pressure(const valve_seg_t *seg, const pma_plant_t *plant, double t)
{
    const pma_plant_params_t *prm = &plant->prm;
    const double s = t - seg->t0;
    double p = seg->c;
    switch (seg->mode) {
    case SEG_LAG:
        p = seg->c + (seg->p0 - seg->c) * lag_decay(plant, s);
        break;
    case SEG_RAMP_LAG:
        if (s < seg->s1) {
            p = seg->p0 + seg->sg * (seg->rate * s);
        } else {
            p = seg->c - seg->sg * (seg->rate * prm->valve_tau) *
                             exp(-(s - seg->s1) / prm->valve_tau);
        }
        break;
    case SEG_RAMP:
        if (s < seg->s1) {
            p = seg->p0 + seg->sg * (seg->rate * s);
        }
        break;
    default: /* SEG_IDEAL */
        break;
    }
    return p;
}

/* Where in [0, 1] the cubic Hermite interpolant of the velocity over one step (values v0, v1,
 * slopes m0, m1 per unit of the step) is zero, v0 on the branch's side and v1 past it: Newton
 * from the secant, kept inside the bracket (bisection otherwise), PMA_HERMITE_ITERATIONS times. */
static inline double hermite_zero(double v0, double v1, double m0, double m1, int inflating)
{
    const double c2 = (3.0 * (v1 - v0) - 2.0 * m0) - m1;
    const double c3 = (2.0 * (v0 - v1) + m0) + m1;
    double lo = 0.0;
    double hi = 1.0;
    double th = v0 / (v0 - v1);
    int i;
    for (i = 0; i < PMA_HERMITE_ITERATIONS; ++i) {
        const double f = v0 + th * (m0 + th * (c2 + th * c3));
        double fp, nxt;
        if (f == 0.0) {
            break;
        }
        if ((f > 0.0) == (inflating != 0)) { /* still on the branch's side */
            lo = th;
        } else {
            hi = th;
        }
        fp = m0 + th * (2.0 * c2 + 3.0 * (th * c3));
        nxt = (fp != 0.0) ? th - f / fp : lo;
        th = (lo < nxt && nxt < hi) ? nxt : 0.5 * (lo + hi);
    }
    return th;
}

/* Acceleration on the given damping branch. */
static inline double accel(const pma_plant_t *plant, double x, double v, double p, int inflating)
{
    const pma_plant_params_t *k = &plant->prm;
    double b = inflating ? (k->b0i + k->b1i * p) : (k->b0d + k->b1d * p);
    double f = (((k->f0 + k->f1 * p) - plant->mg) - b * v) - (k->k0 + k->k1 * p) * x;
    if (plant->f_ext != 0.0) { /* skipped when off: the plain model's operations, bit for bit */
        f = f + plant->f_ext;
    }
    if (k->friction > 0.0) {
        f = f - k->friction * tanh(v / k->friction_velocity);
    }
    return f * plant->inv_m;
}

/* The damping branch of the motion from (x, v): the sign of v, at v = 0 that of the
 * acceleration (where the velocity is about to go). */
static inline int inflating_at(const pma_plant_t *plant, double x, double v, double p)
{
    const pma_plant_params_t *k = &plant->prm;
    if (v > 0.0) {
        return 1;
    }
    if (v < 0.0) {
        return 0;
    }
    return ((((k->f0 + k->f1 * p) - plant->mg) - (k->k0 + k->k1 * p) * x) + plant->f_ext) >= 0.0;
}

/* Advance span seconds at the constant pressure p: the exact solution of the linear oscillator
 * of each damping branch, the velocity's zeros found in closed form and the branch switched
 * there (at most PMA_EVENTS_MAX per call). */
static void exact_piece(const pma_plant_t *plant, double *xp, double *vp, double p, double span)
{
    const pma_plant_params_t *k = &plant->prm;
    const double stiff = k->k0 + k->k1 * p;
    const double xe = ((plant->f_ext != 0.0) ? (((k->f0 + k->f1 * p) - plant->mg) + plant->f_ext)
                                              : ((k->f0 + k->f1 * p) - plant->mg)) / stiff;
    const double w = stiff / plant->m;
    double y = *xp - xe;
    double v = *vp;
    double left = span;
    int i;
    for (i = 0; i <= PMA_EVENTS_MAX; ++i) {
        const int inflating = (v > 0.0) || (v == 0.0 && y <= 0.0); /* at v = 0, x'' = -w y */
        const double b = inflating ? (k->b0i + k->b1i * p) : (k->b0d + k->b1d * p);
        const double al = 0.5 * (b / plant->m);
        const double d2 = al * al - w;
        const double den = w * y + al * v;
        double s = left;
        double se = INFINITY;
        double d = 0.0;
        double decay, ch, sh, y1;
        int event;
        /* v(s) = exp(-al s) (C(s) v - S(s) den): the zero where S / C = v / den */
        if (d2 > 0.0) {
            d = sqrt(d2);
            if (den != 0.0) {
                const double r = d * (v / den);
                if (0.0 < r && r < 1.0) {
                    se = atanh(r) / d;
                }
            }
        } else if (d2 < 0.0) {
            d = sqrt(-d2);
            if (den != 0.0) {
                const double q = v / den;
                se = ((q > 0.0) ? atan(d * q) : PMA_PI + atan(d * q)) / d;
            } else if (v != 0.0) {
                se = (0.5 * PMA_PI) / d;
            }
        } else if (den != 0.0 && v / den > 0.0) {
            se = v / den;
        }
        event = (i < PMA_EVENTS_MAX) && (se < left);
        if (event) {
            s = se;
        }
        decay = exp(-al * s);
        if (d2 > 0.0) {
            ch = cosh(d * s);
            sh = sinh(d * s) / d;
        } else if (d2 < 0.0) {
            ch = cos(d * s);
            sh = sin(d * s) / d;
        } else {
            ch = 1.0;
            sh = s;
        }
        y1 = decay * (ch * y + sh * (al * y + v));
        v = decay * (ch * v - sh * den);
        y = y1;
        if (!event) {
            break;
        }
        v = 0.0; /* the event: the velocity's zero, where the other branch takes over */
        left = left - s;
    }
    *xp = y + xe;
    *vp = v;
}

/* One classical RK4 step of length h on one damping branch; pa, pb, pe: pressure at the start,
 * middle and end. Returns the start's acceleration. */
static inline double rk4(const pma_plant_t *plant, double *xp, double *vp, double h, double pa, double pb,
                  double pe, int inflating)
{
    const double hh = 0.5 * h;
    const double h6 = h / 6.0;
    const double x = *xp;
    const double v = *vp;
    double k1x, k1v, k2x, k2v, k3x, k3v, k4x, k4v;
    k1x = v;
    k1v = accel(plant, x, v, pa, inflating);
    k2x = v + hh * k1v;
    k2v = accel(plant, x + hh * k1x, k2x, pb, inflating);
    k3x = v + hh * k2v;
    k3v = accel(plant, x + hh * k2x, k3x, pb, inflating);
    k4x = v + h * k3v;
    k4v = accel(plant, x + h * k3x, k4x, pe, inflating);
    *xp = x + h6 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
    *vp = v + h6 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
    return k1v;
}

/* Advance from period time ta to tb on a piece whose pressure varies: equal RK4 steps, the
 * branch fixed per step; a step whose velocity reverses is restarted at the zero of its Hermite
 * cubic and finished on the other branch. */
static void varying_piece(const pma_plant_t *plant, const valve_seg_t *seg, double ta, double tb,
                          double *xp, double *vp)
{
    const pma_plant_params_t *prm = &plant->prm;
    const double span = tb - ta;
    const uint32_t n = piece_steps(plant->steps, span, plant->dt);
    /* on a lag the nodes' exp(-s / tau) follow each other by the factor of half a step */
    const int expo = seg->mode == SEG_LAG || (seg->mode == SEG_RAMP_LAG && !(ta - seg->t0 < seg->s1));
    double amp = 0.0;
    double e = 0.0;
    double q = 0.0;
    double x = *xp;
    double v = *vp;
    double t = ta;
    double pa;
    uint32_t i;
    if (expo) {
        const double s0 = (seg->mode == SEG_LAG) ? ta - seg->t0 : (ta - seg->t0) - seg->s1;
        amp = (seg->mode == SEG_LAG) ? seg->p0 - seg->c : -(seg->sg * (seg->rate * prm->valve_tau));
        e = (s0 == 0.0) ? 1.0 : exp(-s0 / prm->valve_tau); /* exp(-0) is 1 exactly */
        q = lag_decay(plant, 0.5 * (span / (double)n));
    }
    pa = expo ? seg->c + amp * e : seg_pressure(seg, plant, ta);
    for (i = 0u; i < n; ++i) {
        const double t1 = (i + 1u == n) ? tb : ta + span * (double)(i + 1u) / (double)n;
        const double h = t1 - t;
        const double e_mid = e * q;
        const double pm = expo ? seg->c + amp * e_mid : seg_pressure(seg, plant, t + 0.5 * h);
        const double pe = expo ? seg->c + amp * (e_mid * q) : seg_pressure(seg, plant, t1);
        const int inflating = inflating_at(plant, x, v, pa);
        double x1 = x;
        double v1 = v;
        const double a0 = rk4(plant, &x1, &v1, h, pa, pm, pe, inflating);
        if (inflating ? (v1 < 0.0) : (v1 > 0.0)) {
            const double a1 = accel(plant, x1, v1, pe, inflating);
            const double he = h * hermite_zero(v, v1, h * a0, h * a1, inflating);
            const double te = t + he;
            const double pt = seg_pressure(seg, plant, te);
            const double hr = t1 - te;
            (void)rk4(plant, &x, &v, he, pa, seg_pressure(seg, plant, t + 0.5 * he), pt, inflating);
            v = 0.0;
            (void)rk4(plant, &x, &v, hr, pt, seg_pressure(seg, plant, te + 0.5 * hr), pe, !inflating);
        } else {
            x = x1;
            v = v1;
        }
        t = t1;
        pa = pe;
        e = e_mid * q;
    }
    *xp = x;
    *vp = v;
}

/* Advance from ta to tb inside the valve piece seg (no ramp end inside). */
static void piece(const pma_plant_t *plant, const valve_seg_t *seg, double ta, double tb, double *xp,
                  double *vp)
{
    const pma_plant_params_t *k = &plant->prm;
    const int constant = (seg->mode == SEG_IDEAL) || (seg->mode == SEG_RAMP && !(ta - seg->t0 < seg->s1)) ||
                         (seg->mode == SEG_LAG && seg->p0 == seg->c);
    if (constant && (k->k0 + k->k1 * seg->c) > 0.0 && !(k->friction > 0.0)) {
        exact_piece(plant, xp, vp, seg->c, tb - ta);
    } else {
        varying_piece(plant, seg, ta, tb, xp, vp);
    }
}

/* Advance from ta to tb on the valve piece seg, split where its ramp ends. */
static void advance(const pma_plant_t *plant, const valve_seg_t *seg, double ta, double tb, double *xp,
                    double *vp)
{
    if (seg->mode == SEG_RAMP_LAG || seg->mode == SEG_RAMP) {
        const double te = seg->t0 + seg->s1;
        if (ta < te && te < tb) {
            piece(plant, seg, ta, te, xp, vp);
            ta = te;
        }
    }
    piece(plant, seg, ta, tb, xp, vp);
}

/* The integrator the scheme above replaced, kept only to measure the saving (params->fixed_grid
 * != 0, benchmarks/plant_speed.py; no Python counterpart): `substeps` equal RK4 steps a period,
 * each stage on the branch of its own velocity, the step holding the target switch split there. */
static void rk4_stagewise(const pma_plant_t *plant, double *xp, double *vp, double h, double pa, double pb,
                          double pe)
{
    const double hh = 0.5 * h;
    const double h6 = h / 6.0;
    const double x = *xp;
    const double v = *vp;
    const double k1v = accel(plant, x, v, pa, v >= 0.0);
    const double k2x = v + hh * k1v;
    const double k2v = accel(plant, x + hh * v, k2x, pb, k2x >= 0.0);
    const double k3x = v + hh * k2v;
    const double k3v = accel(plant, x + hh * k2x, k3x, pb, k3x >= 0.0);
    const double k4x = v + h * k3v;
    const double k4v = accel(plant, x + h * k3x, k4x, pe, k4x >= 0.0);
    *xp = x + h6 * (v + 2.0 * k2x + 2.0 * k3x + k4x);
    *vp = v + h6 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
}

static void fixed_grid(const pma_plant_t *plant, valve_seg_t *seg, double c_b, double *xp, double *vp)
{
    const pma_plant_params_t *prm = &plant->prm;
    const uint32_t n = prm->substeps;
    const double s_sw = plant->delay_s;
    int pending = s_sw > 0.0;
    double pa = (seg->mode == SEG_IDEAL) ? seg->c : seg->p0;
    uint32_t i;
    for (i = 0u; i < n; ++i) {
        const double t0 = plant->dt * (double)i / (double)n;
        const double t1 = (i + 1u == n) ? plant->dt : plant->dt * (double)(i + 1u) / (double)n;
        double ta = t0;
        double pe;
        if (pending && s_sw < t1) {
            if (s_sw > t0) {
                rk4_stagewise(plant, xp, vp, s_sw - t0, pa, seg_pressure(seg, plant, 0.5 * (t0 + s_sw)),
                              seg_pressure(seg, plant, s_sw));
                ta = s_sw;
            }
            seg_start(seg, prm, s_sw, seg_pressure(seg, plant, s_sw), c_b);
            pa = (seg->mode == SEG_IDEAL) ? seg->c : seg->p0;
            pending = 0;
        }
        pe = seg_pressure(seg, plant, t1);
        rk4_stagewise(plant, xp, vp, t1 - ta, pa, seg_pressure(seg, plant, 0.5 * (ta + t1)), pe);
        pa = pe;
    }
}

void pma_plant_step(pma_plant_t *plant, double u_cmd)
{
    const pma_plant_params_t *prm = &plant->prm;
    const uint32_t len = PMA_HIST_LEN;
    const double s_sw = plant->delay_s;
    const int pending = s_sw > 0.0;
    double c_a, c_b, target;
    valve_seg_t seg;
    double x = plant->x;
    double v = plant->xdot;
    double ta = 0.0;

    plant->hist_head = (plant->hist_head + 1u) % len;
    target = clamp_pressure(prm, prm->valve_gain * u_cmd);
    if (prm->valve_backlash > 0.0) { /* the valve moves its target only beyond half the band */
        const double half = 0.5 * prm->valve_backlash;
        if (target > plant->backlash_out + half) {
            plant->backlash_out = target - half;
        } else if (target < plant->backlash_out - half) {
            plant->backlash_out = target + half;
        }
        target = plant->backlash_out;
    }
    plant->u_hist[plant->hist_head] = target;
    c_b = plant->u_hist[(plant->hist_head + len - plant->delay_n) % len];
    c_a = pending ? plant->u_hist[(plant->hist_head + len - plant->delay_n - 1u) % len] : c_b;

    seg_start(&seg, prm, 0.0, plant->p, c_a);
    if (prm->fixed_grid != 0u) {
        fixed_grid(plant, &seg, c_b, &x, &v);
    } else {
        if (pending) { /* the target switches at s_sw: the next piece starts from P(s_sw) */
            advance(plant, &seg, 0.0, s_sw, &x, &v);
            seg_start(&seg, prm, s_sw, seg_pressure(&seg, plant, s_sw), c_b);
            ta = s_sw;
        }
        advance(plant, &seg, ta, plant->dt, &x, &v);
    }
    plant->x = x;
    plant->xdot = v;
    plant->p = seg_pressure(&seg, plant, plant->dt);
}

/* clamp(floor((x - sensor_min) / q + 0.5), 0, max_count), the floor by truncation (the same
 * integer for every argument in range: truncation is the floor of a non-negative value). */
static inline uint32_t sensor_counts(const pma_plant_t *plant, double x)
{
    const double d = x - plant->prm.sensor_min;
    /* by a power of two, multiplying by the inverse is the division itself (bit for bit) */
    const double r = ((plant->inv_q != 0.0) ? d * plant->inv_q : d / plant->q) + 0.5;
    if (!(r >= 0.0)) { /* negative or NaN */
        return 0u;
    }
    if (r >= plant->max_count + 1.0) { /* floor(r) > max_count */
        return (uint32_t)plant->max_count;
    }
    return (uint32_t)r;
}

uint32_t pma_plant_counts(const pma_plant_t *plant, double x)
{
    return sensor_counts(plant, x);
}

/* A standard normal draw of the sensor noise: Box-Muller's pair, the cosine branch first, the sine
 * branch held for the next draw (see pma_plant.h). */
static double plant_normal(pma_plant_t *plant)
{
    double a = 0.0;
    double r;
    if (plant->noise_held != 0u) {
        plant->noise_held = 0u;
        return plant->noise_spare;
    }
    r = rng_polar(&plant->rng, &a);
    plant->noise_spare = r * sin(a);
    plant->noise_held = 1u;
    return r * cos(a);
}

double pma_plant_measure(pma_plant_t *plant)
{
    double y = (plant->prm.sensor_min + (double)sensor_counts(plant, plant->x) * plant->q) +
               plant->prm.sensor_bias;
    if (plant->prm.sensor_noise > 0.0) {
        y = y + plant->prm.sensor_noise * plant_normal(plant);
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
