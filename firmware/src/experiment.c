/**
 * @file experiment.c
 * @brief Identification experiment program player, see experiment.h.
 */
#include "experiment.h"

#include <stddef.h>

#include "fw_float.h"

static bool experiment_knots_ok(const experiment_program_t *prog)
{
    bool ok = (prog->knots[0].sample == 0U);
    uint32_t i = 0U;
    for (i = 0U; ok && (i < prog->n_knots); ++i) {
        const experiment_knot_t *kn = &prog->knots[i];
        ok = fw_float_is_finite(kn->value) && (kn->value >= prog->value_min) && (kn->value <= prog->value_max) &&
             (kn->sample < EXPERIMENT_SAMPLES_MAX);
        if (ok && (i > 0U)) {
            ok = kn->sample > prog->knots[i - 1U].sample;
        }
    }
    return ok;
}

experiment_status_t experiment_program_check(const experiment_program_t *prog)
{
    experiment_status_t st = EXPERIMENT_OK;
    if ((prog == NULL) || (prog->knots == NULL)) {
        st = EXPERIMENT_ERR_NULL;
    } else if ((prog->kind != EXPERIMENT_VALVE) && (prog->kind != EXPERIMENT_REFERENCE)) {
        st = EXPERIMENT_ERR_CONFIG;
    } else if ((prog->n_knots == 0U) || (prog->n_knots > EXPERIMENT_KNOTS_MAX) ||
               (prog->lead_in_samples >= EXPERIMENT_SAMPLES_MAX)) {
        st = EXPERIMENT_ERR_CONFIG;
    } else if ((!fw_float_is_finite(prog->dt_s)) || (!(prog->dt_s > 0.0f)) ||
               (!fw_float_is_finite(prog->value_min)) || (!fw_float_is_finite(prog->value_max)) ||
               (prog->value_min > prog->value_max)) {
        st = EXPERIMENT_ERR_CONFIG;
    } else if (!experiment_knots_ok(prog)) {
        st = EXPERIMENT_ERR_CONFIG;
    } else {
        st = EXPERIMENT_OK;
    }
    return st;
}

experiment_status_t experiment_init(experiment_t *e, const experiment_program_t *prog)
{
    experiment_status_t st = EXPERIMENT_ERR_NULL;
    if (e != NULL) {
        e->prog = NULL;
        e->k = 0U;
        e->lead_left = 0U;
        e->seg = 0U;
        e->initialised = false;
        st = experiment_program_check(prog);
        if (st == EXPERIMENT_OK) {
            e->prog = prog;
            e->lead_left = prog->lead_in_samples;
            e->initialised = true;
        }
    }
    return st;
}

/** The program at sample e->k (e->k at most the last knot's index). */
static experiment_point_t experiment_interpolate(experiment_t *e)
{
    const experiment_program_t *prog = e->prog;
    experiment_point_t p = { prog->knots[e->seg].value, 0.0f, EXPERIMENT_PHASE_PROGRAM };
    /* indices strictly increase and k grows by one per call: at most one segment to pass */
    if (((e->seg + 1U) < prog->n_knots) && (e->k >= prog->knots[e->seg + 1U].sample)) {
        e->seg++;
    }
    if ((e->seg + 1U) < prog->n_knots) {
        const experiment_knot_t *a = &prog->knots[e->seg];
        const experiment_knot_t *b = &prog->knots[e->seg + 1U];
        const uint32_t span_samples = b->sample - a->sample;
        const uint32_t into = e->k - a->sample;
        const float span = (float)span_samples;
        const float frac = (float)into / span;
        p.value = a->value + ((b->value - a->value) * frac);
        p.rate = (b->value - a->value) / (span * prog->dt_s);
    } else {
        p.value = prog->knots[e->seg].value;
    }
    return p;
}

experiment_point_t experiment_step(experiment_t *e)
{
    experiment_point_t p = { 0.0f, 0.0f, EXPERIMENT_PHASE_DONE };
    if ((e != NULL) && e->initialised) {
        const experiment_program_t *prog = e->prog;
        const uint32_t last = prog->knots[prog->n_knots - 1U].sample;
        if (e->lead_left > 0U) {
            p.value = prog->knots[0].value;
            p.phase = EXPERIMENT_PHASE_LEAD_IN;
            e->lead_left--;
        } else if (e->k > last) {
            p.value = prog->knots[prog->n_knots - 1U].value;
        } else {
            p = experiment_interpolate(e);
            e->k++; /* stops growing at last + 1: the program is done */
        }
    }
    return p;
}
