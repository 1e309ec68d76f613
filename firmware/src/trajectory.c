/**
 * @file trajectory.c
 * @brief Reference generator, see trajectory.h.
 */
#include "trajectory.h"

#include <math.h>
#include <stddef.h>

#include "fw_float.h"

#define TRAJECTORY_TWO_PI        (6.28318530717958647692f)
#define TRAJECTORY_PHASE_MAX_RAD (1000.0f)
/** Tolerance for treating the period as an integer number of samples. */
#define TRAJECTORY_PERIOD_TOL    (1.0e-3f)

static bool trajectory_finite_all3(float a, float b, float c)
{
    return fw_float_is_finite(a) && fw_float_is_finite(b) && fw_float_is_finite(c);
}

static trajectory_status_t trajectory_check_sine(const trajectory_config_t *cfg)
{
    trajectory_status_t st = TRAJECTORY_OK;
    if (!trajectory_finite_all3(cfg->sine_amplitude_m, cfg->sine_offset_m, cfg->sine_phase_rad)) {
        st = TRAJECTORY_ERR_CONFIG;
    } else if ((!fw_float_is_finite(cfg->sine_frequency_hz)) || (!(cfg->sine_frequency_hz > 0.0f)) ||
               (!((cfg->sine_frequency_hz * cfg->dt_s) < 0.5f))) {
        st = TRAJECTORY_ERR_CONFIG;
    } else if (fw_float_abs(cfg->sine_phase_rad) > TRAJECTORY_PHASE_MAX_RAD) {
        st = TRAJECTORY_ERR_CONFIG;
    } else if ((cfg->renorm_interval == 0U) || (cfg->renorm_interval > TRAJECTORY_RENORM_INTERVAL_MAX)) {
        st = TRAJECTORY_ERR_CONFIG;
    } else {
        st = TRAJECTORY_OK;
    }
    return st;
}

static trajectory_status_t trajectory_check_ramp(const trajectory_config_t *cfg)
{
    trajectory_status_t st = TRAJECTORY_OK;
    if (!trajectory_finite_all3(cfg->ramp_start_m, cfg->ramp_end_m, cfg->ramp_duration_s)) {
        st = TRAJECTORY_ERR_CONFIG;
    } else if (cfg->ramp_duration_s < 0.0f) {
        st = TRAJECTORY_ERR_CONFIG;
    } else if (!((cfg->ramp_duration_s / cfg->dt_s) < (float)TRAJECTORY_SAMPLES_MAX)) {
        st = TRAJECTORY_ERR_CONFIG;
    } else {
        st = TRAJECTORY_OK;
    }
    return st;
}

trajectory_status_t trajectory_config_check(const trajectory_config_t *cfg)
{
    trajectory_status_t st = TRAJECTORY_OK;
    if (cfg == NULL) {
        st = TRAJECTORY_ERR_NULL;
    } else if ((!fw_float_is_finite(cfg->dt_s)) || (!(cfg->dt_s > 0.0f))) {
        st = TRAJECTORY_ERR_CONFIG;
    } else {
        switch (cfg->kind) {
        case TRAJECTORY_HOLD:
            st = fw_float_is_finite(cfg->hold_position_m) ? TRAJECTORY_OK : TRAJECTORY_ERR_CONFIG;
            break;
        case TRAJECTORY_SINE:
            st = trajectory_check_sine(cfg);
            break;
        case TRAJECTORY_RAMP:
            st = trajectory_check_ramp(cfg);
            break;
        default:
            st = TRAJECTORY_ERR_CONFIG;
            break;
        }
    }
    return st;
}

/** One Newton step towards s^2 + c^2 = 1. */
static void trajectory_renormalise(float *s, float *c)
{
    const float n2 = ((*s) * (*s)) + ((*c) * (*c));
    const float g = (3.0f - n2) * 0.5f;
    *s *= g;
    *c *= g;
}

static void trajectory_setup_sine(trajectory_t *t)
{
    const float w = TRAJECTORY_TWO_PI * t->cfg.sine_frequency_hz;
    const float period = 1.0f / (t->cfg.sine_frequency_hz * t->cfg.dt_s);
    const float n_round = (period < (float)TRAJECTORY_SAMPLES_MAX) ? (period + 0.5f) : 0.0f;
    const uint32_t n = (uint32_t)n_round;
    float angle = w * t->cfg.dt_s;

    t->period_samples = 0U;
    if (n >= 2U) {
        const float err = fw_float_abs(period - (float)n);
        if (err < TRAJECTORY_PERIOD_TOL) {
            t->period_samples = n;
            angle = TRAJECTORY_TWO_PI / (float)n;
        }
    }
    /* Trigonometric functions are evaluated here only, never per sample. */
    t->rot_cos = cosf(angle);
    t->rot_sin = sinf(angle);
    trajectory_renormalise(&t->rot_sin, &t->rot_cos);
    t->sin0 = sinf(t->cfg.sine_phase_rad);
    t->cos0 = cosf(t->cfg.sine_phase_rad);
    trajectory_renormalise(&t->sin0, &t->cos0);
    t->a_w = t->cfg.sine_amplitude_m * w;
    t->a_w2 = t->a_w * w;
}

static void trajectory_setup_ramp(trajectory_t *t)
{
    const float n_real = (t->cfg.ramp_duration_s / t->cfg.dt_s) + 0.5f;
    t->ramp_samples = (uint32_t)n_real;
    t->ramp_slope = 0.0f;
    if (t->ramp_samples > 0U) {
        const float dur = (float)t->ramp_samples * t->cfg.dt_s;
        t->ramp_slope = (t->cfg.ramp_end_m - t->cfg.ramp_start_m) / dur;
    }
}

void trajectory_reset(trajectory_t *t)
{
    if ((t != NULL) && t->initialised) {
        t->k = 0U;
        t->renorm_count = 0U;
        t->sin_v = t->sin0;
        t->cos_v = t->cos0;
    }
}

trajectory_status_t trajectory_init(trajectory_t *t, const trajectory_config_t *cfg)
{
    trajectory_status_t st = TRAJECTORY_ERR_NULL;
    if (t != NULL) {
        t->initialised = false;
        t->sin_v = 0.0f;
        t->cos_v = 1.0f;
        t->sin0 = 0.0f;
        t->cos0 = 1.0f;
        t->rot_cos = 1.0f;
        t->rot_sin = 0.0f;
        t->a_w = 0.0f;
        t->a_w2 = 0.0f;
        t->ramp_slope = 0.0f;
        t->k = 0U;
        t->period_samples = 0U;
        t->ramp_samples = 0U;
        t->renorm_count = 0U;
        st = trajectory_config_check(cfg);
        if (st == TRAJECTORY_OK) {
            t->cfg = *cfg;
            if (cfg->kind == TRAJECTORY_SINE) {
                trajectory_setup_sine(t);
            } else if (cfg->kind == TRAJECTORY_RAMP) {
                trajectory_setup_ramp(t);
            } else {
                /* hold: nothing to precompute */
            }
            t->initialised = true;
            trajectory_reset(t);
        }
    }
    return st;
}

static trajectory_point_t trajectory_step_sine(trajectory_t *t)
{
    trajectory_point_t p = { 0.0f, 0.0f, 0.0f };
    const float s = t->sin_v;
    const float c = t->cos_v;

    p.x = (t->cfg.sine_amplitude_m * s) + t->cfg.sine_offset_m;
    p.x_dot = t->a_w * c;
    p.x_ddot = -(t->a_w2 * s);

    t->k++;
    if ((t->period_samples != 0U) && (t->k >= t->period_samples)) {
        t->k = 0U;
        t->renorm_count = 0U;
        t->sin_v = t->sin0;
        t->cos_v = t->cos0;
    } else {
        t->sin_v = (s * t->rot_cos) + (c * t->rot_sin);
        t->cos_v = (c * t->rot_cos) - (s * t->rot_sin);
        t->renorm_count++;
        if (t->renorm_count >= t->cfg.renorm_interval) {
            t->renorm_count = 0U;
            trajectory_renormalise(&t->sin_v, &t->cos_v);
        }
    }
    return p;
}

static trajectory_point_t trajectory_step_ramp(trajectory_t *t)
{
    trajectory_point_t p = { t->cfg.ramp_end_m, 0.0f, 0.0f };
    if (t->k < t->ramp_samples) {
        const float frac = (float)t->k / (float)t->ramp_samples;
        p.x = t->cfg.ramp_start_m + ((t->cfg.ramp_end_m - t->cfg.ramp_start_m) * frac);
        p.x_dot = t->ramp_slope;
        t->k++;
    }
    return p;
}

trajectory_point_t trajectory_step(trajectory_t *t)
{
    trajectory_point_t p = { 0.0f, 0.0f, 0.0f };
    if ((t != NULL) && t->initialised) {
        switch (t->cfg.kind) {
        case TRAJECTORY_SINE:
            p = trajectory_step_sine(t);
            break;
        case TRAJECTORY_RAMP:
            p = trajectory_step_ramp(t);
            break;
        case TRAJECTORY_HOLD:
            p.x = t->cfg.hold_position_m;
            break;
        default:
            /* unreachable: kind validated at init */
            break;
        }
    }
    return p;
}
