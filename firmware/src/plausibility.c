/**
 * @file plausibility.c
 * @brief Closed-loop plausibility monitor (stuck reading, stroke limit), see plausibility.h.
 */
#include "plausibility.h"

#include <stddef.h>

#include "fw_float.h"

plausibility_status_t plausibility_config_check(const plausibility_config_t *cfg)
{
    plausibility_status_t st = PLAUSIBILITY_OK;

    if (cfg == NULL) {
        st = PLAUSIBILITY_ERR_NULL;
    } else if ((!fw_float_is_finite(cfg->command_bar)) || (cfg->command_bar < 0.0f)) {
        st = PLAUSIBILITY_ERR_CONFIG;
    } else if (!fw_float_is_finite(cfg->stroke_limit_m)) {
        st = PLAUSIBILITY_ERR_CONFIG;
    } else if ((!fw_float_is_finite(cfg->reference_m_max)) || (cfg->reference_m_max < 0.0f)) {
        st = PLAUSIBILITY_ERR_CONFIG;
    } else {
        st = PLAUSIBILITY_OK;
    }
    return st;
}

plausibility_status_t plausibility_init(plausibility_t *m, const plausibility_config_t *cfg)
{
    plausibility_status_t st = PLAUSIBILITY_ERR_NULL;

    if (m != NULL) {
        m->initialised = false;
        plausibility_reset(m);
        st = plausibility_config_check(cfg);
        if (st == PLAUSIBILITY_OK) {
            m->cfg = *cfg;
            m->initialised = true;
        }
    }
    return st;
}

void plausibility_reset(plausibility_t *m)
{
    if (m != NULL) {
        m->has_anchor = false;
        m->anchor_counts = 0U;
        m->anchor_u = 0.0f;
        m->still = 0U;
        m->away = 0U;
        m->ref_last = 0.0f;
        m->ref_path = 0.0f;
        m->same_counts = 0U;
        m->same = 0U;
        m->has_same = false;
    }
}

/** The run of identical counts and the reference's path over it; true when that is implausible. */
static bool plausibility_frozen(plausibility_t *m, uint16_t counts, float reference_m)
{
    if (m->has_same && (counts == m->same_counts)) {
        const float step = reference_m - m->ref_last;
        if (m->same < UINT16_MAX) {
            m->same++;
        }
        if (fw_float_is_finite(step)) {
            m->ref_path += fw_float_abs(step);
        }
    } else {
        m->same_counts = counts;
        m->same = 0U;
        m->ref_path = 0.0f;
        m->has_same = true;
    }
    m->ref_last = reference_m;
    return (m->cfg.same_samples > 0U) && (m->same >= m->cfg.same_samples) && (m->ref_path > m->cfg.reference_m_max);
}

/** Whether the reading left the band around the anchor (or there is no anchor yet). */
static bool plausibility_moved(const plausibility_t *m, uint16_t counts)
{
    bool moved = true;
    if (m->has_anchor) {
        const int32_t diff = (int32_t)counts - (int32_t)m->anchor_counts;
        const int32_t band = (int32_t)m->cfg.band_counts;
        moved = (diff > band) || (diff < -band);
    }
    return moved;
}

uint32_t plausibility_update(plausibility_t *m, uint16_t counts, float position_m, float u_bar, float reference_m)
{
    uint32_t faults = PLAUSIBILITY_FAULT_NOT_INIT;

    if ((m != NULL) && m->initialised) {
        faults = PLAUSIBILITY_FAULT_NONE;
        if (position_m > m->cfg.stroke_limit_m) {
            faults |= PLAUSIBILITY_FAULT_STROKE;
        }
        if (plausibility_frozen(m, counts, reference_m)) {
            faults |= PLAUSIBILITY_FAULT_STUCK;
        }
        if (plausibility_moved(m, counts)) {
            /* the reading moved: this period is the new anchor */
            m->anchor_counts = counts;
            m->anchor_u = u_bar;
            m->still = 0U;
            m->away = 0U;
            m->has_anchor = true;
        } else {
            if (m->still < UINT16_MAX) {
                m->still++;
            }
            /* the command must have been away from the anchor's for the response time too: after a
               long rest (an experiment's held level) a command that just jumped cannot be judged yet */
            if (fw_float_abs(u_bar - m->anchor_u) > m->cfg.command_bar) {
                if (m->away < UINT16_MAX) {
                    m->away++;
                }
            } else {
                m->away = 0U;
            }
            if ((m->cfg.command_bar > 0.0f) && (m->still >= m->cfg.response_samples) && (m->away > 0U) &&
                (m->away >= m->cfg.response_samples)) {
                faults |= PLAUSIBILITY_FAULT_STUCK;
            }
        }
    }
    return faults;
}
