/**
 * @file sensor.c
 * @brief Position sensor conversion and plausibility checks, see sensor.h.
 */
#include "sensor.h"

#include <stddef.h>

#include "fw_float.h"

/** Full-scale counts for a resolution already checked to be 1..16 bits. */
static uint32_t sensor_full_scale(uint8_t adc_bits)
{
    return (((uint32_t)1U) << adc_bits) - 1U;
}

static bool sensor_bits_valid(uint8_t adc_bits)
{
    return (adc_bits >= 1U) && (adc_bits <= SENSOR_ADC_BITS_MAX);
}

sensor_status_t sensor_config_check(const sensor_config_t *cfg)
{
    sensor_status_t st = SENSOR_OK;

    if (cfg == NULL) {
        st = SENSOR_ERR_NULL;
    } else if (!sensor_bits_valid(cfg->adc_bits)) {
        st = SENSOR_ERR_CONFIG;
    } else if (((uint32_t)cfg->max_counts > sensor_full_scale(cfg->adc_bits)) ||
               (cfg->min_counts > cfg->max_counts)) {
        st = SENSOR_ERR_CONFIG;
    } else if ((!fw_float_is_finite(cfg->gain_m_per_count)) || (cfg->gain_m_per_count == 0.0f) ||
               (!fw_float_is_finite(cfg->offset_m))) {
        st = SENSOR_ERR_CONFIG;
    } else if ((!fw_float_is_finite(cfg->min_position_m)) ||
               (!fw_float_is_finite(cfg->max_position_m)) ||
               (cfg->min_position_m > cfg->max_position_m)) {
        st = SENSOR_ERR_CONFIG;
    } else if ((!fw_float_is_finite(cfg->dt_s)) || (!(cfg->dt_s > 0.0f)) ||
               (!fw_float_is_finite(cfg->max_rate_m_per_s)) || (cfg->max_rate_m_per_s < 0.0f) ||
               (!fw_float_is_finite(cfg->max_rate_m_per_s * cfg->dt_s))) {
        st = SENSOR_ERR_CONFIG;
    } else if (cfg->stuck_samples == 1U) {
        st = SENSOR_ERR_CONFIG;
    } else {
        st = SENSOR_OK;
    }
    return st;
}

sensor_status_t sensor_init(sensor_t *s, const sensor_config_t *cfg)
{
    sensor_status_t st = SENSOR_ERR_NULL;

    if (s != NULL) {
        s->initialised = false;
        s->has_last = false;
        s->last_counts = 0U;
        s->run_length = 0U;
        s->rate_limit_m = 0.0f;
        st = sensor_config_check(cfg);
        if (st == SENSOR_OK) {
            s->cfg = *cfg;
            s->rate_limit_m = cfg->max_rate_m_per_s * cfg->dt_s;
            s->initialised = true;
        }
    }
    return st;
}

void sensor_reset(sensor_t *s)
{
    if (s != NULL) {
        s->has_last = false;
        s->last_counts = 0U;
        s->run_length = 0U;
    }
}

float sensor_counts_to_position(const sensor_config_t *cfg, uint16_t counts)
{
    float pos = 0.0f;
    if (cfg != NULL) {
        pos = cfg->offset_m + (cfg->gain_m_per_count * (float)counts);
    }
    return pos;
}

uint16_t sensor_position_to_counts(const sensor_config_t *cfg, float position_m)
{
    uint16_t counts = 0U;

    if ((cfg != NULL) && sensor_bits_valid(cfg->adc_bits) && (cfg->gain_m_per_count != 0.0f) &&
        fw_float_is_finite(cfg->gain_m_per_count) && (position_m == position_m)) {
        const float full_scale = (float)sensor_full_scale(cfg->adc_bits);
        const float ideal = (position_m - cfg->offset_m) / cfg->gain_m_per_count;
        const float limited = fw_float_clamp(ideal, 0.0f, full_scale);
        const float rounded = limited + 0.5f;
        counts = (uint16_t)rounded;
    }
    return counts;
}

/** Rate check on the count difference, which avoids cancellation against the offset. */
static bool sensor_rate_exceeded(const sensor_t *s, uint16_t counts)
{
    bool exceeded = false;
    if (s->has_last && (s->cfg.max_rate_m_per_s > 0.0f)) {
        const int32_t diff = (int32_t)counts - (int32_t)s->last_counts;
        const float dy = s->cfg.gain_m_per_count * (float)diff;
        exceeded = fw_float_abs(dy) > s->rate_limit_m;
    }
    return exceeded;
}

/** Update the identical-sample run length and tell whether it reached the limit. */
static bool sensor_stuck_update(sensor_t *s, uint16_t counts)
{
    bool stuck = false;
    if (s->has_last && (counts == s->last_counts)) {
        if (s->run_length < UINT16_MAX) {
            s->run_length++;
        }
    } else {
        s->run_length = 1U;
    }
    if (s->cfg.stuck_samples != 0U) {
        stuck = s->run_length >= s->cfg.stuck_samples;
    }
    return stuck;
}

sensor_result_t sensor_convert(sensor_t *s, uint16_t counts)
{
    sensor_result_t res = { 0.0f, counts, SENSOR_FAULT_NOT_INIT };

    if ((s != NULL) && s->initialised) {
        uint32_t faults = SENSOR_FAULT_NONE;
        const float pos = sensor_counts_to_position(&s->cfg, counts);

        if ((counts < s->cfg.min_counts) || (counts > s->cfg.max_counts)) {
            faults |= SENSOR_FAULT_COUNTS_RANGE;
        }
        if ((pos < s->cfg.min_position_m) || (pos > s->cfg.max_position_m)) {
            faults |= SENSOR_FAULT_POS_RANGE;
        }
        if (sensor_rate_exceeded(s, counts)) {
            faults |= SENSOR_FAULT_RATE;
        }
        if (sensor_stuck_update(s, counts)) {
            faults |= SENSOR_FAULT_STUCK;
        }
        s->last_counts = counts;
        s->has_last = true;

        res.position_m = pos;
        res.faults = faults;
    }
    return res;
}
