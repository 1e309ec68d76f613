/**
 * @file test_experiment.c
 * @brief Unit tests of the experiment program player: lead-in, linear segments, exact steps,
 *        the hold after the end, and the refusal of malformed programs.
 */
#include "test_util.h"

#include "experiment.h"

/* a valve program: 1 bar held 3 samples, a step to 2 bar, a ramp to 4 bar over 4 samples, end */
static const experiment_knot_t k_steps[] = { { 0U, 1.0f }, { 2U, 1.0f }, { 3U, 2.0f }, { 7U, 4.0f } };

static experiment_program_t program(void)
{
    const experiment_program_t p = { EXPERIMENT_VALVE, k_steps, 4U, 2U, 0.001f, 1.0f, 4.0f };
    return p;
}

static void test_lead_in_then_program_then_hold(void **state)
{
    (void)state;
    const experiment_program_t p = program();
    experiment_t e;
    static const float expected[] = { 1.0f, 1.0f, 1.0f, 2.0f, 2.5f, 3.0f, 3.5f, 4.0f };
    uint32_t k = 0U;
    assert_int_equal(experiment_init(&e, &p), EXPERIMENT_OK);
    for (k = 0U; k < 2U; ++k) {   /* lead-in: the first value, rate 0 */
        const experiment_point_t pt = experiment_step(&e);
        assert_int_equal(pt.phase, EXPERIMENT_PHASE_LEAD_IN);
        assert_true(pt.value == 1.0f);
        assert_true(pt.rate == 0.0f);
    }
    for (k = 0U; k < 8U; ++k) {
        const experiment_point_t pt = experiment_step(&e);
        assert_int_equal(pt.phase, EXPERIMENT_PHASE_PROGRAM);
        ASSERT_NEAR(pt.value, expected[k], 1e-6);
        if ((k >= 3U) && (k < 7U)) {
            ASSERT_NEAR(pt.rate, 0.5 / 0.001, 1e-2); /* the ramp's slope per second */
        }
    }
    for (k = 0U; k < 5U; ++k) {   /* after the last knot: its value, done */
        const experiment_point_t pt = experiment_step(&e);
        assert_int_equal(pt.phase, EXPERIMENT_PHASE_DONE);
        assert_true(pt.value == 4.0f);
        assert_true(pt.rate == 0.0f);
    }
}

static void test_a_step_is_exact(void **state)
{
    (void)state;
    const experiment_program_t p = program();
    experiment_t e;
    experiment_point_t pt;
    assert_int_equal(experiment_init(&e, &p), EXPERIMENT_OK);
    (void)experiment_step(&e);
    (void)experiment_step(&e);
    (void)experiment_step(&e);       /* sample 0 */
    pt = experiment_step(&e);        /* sample 1: still on the held level */
    assert_true(pt.value == 1.0f);
    pt = experiment_step(&e);        /* sample 2 */
    assert_true(pt.value == 1.0f);
    pt = experiment_step(&e);        /* sample 3: the new level at once */
    assert_true(pt.value == 2.0f);
}

static void test_refused_programs(void **state)
{
    (void)state;
    static const experiment_knot_t not_from_0[] = { { 1U, 1.0f }, { 2U, 1.0f } };
    static const experiment_knot_t not_increasing[] = { { 0U, 1.0f }, { 2U, 1.0f }, { 2U, 2.0f } };
    static const experiment_knot_t nan_value[] = { { 0U, 1.0f }, { 1U, NAN } };
    static const experiment_knot_t too_high[] = { { 0U, 1.0f }, { 1U, 4.5f } };
    static const experiment_knot_t too_late[] = { { 0U, 1.0f }, { EXPERIMENT_SAMPLES_MAX, 1.0f } };
    experiment_program_t p = program();
    experiment_t e;
    experiment_point_t pt;
    assert_int_equal(experiment_program_check(NULL), EXPERIMENT_ERR_NULL);
    assert_int_equal(experiment_init(NULL, &p), EXPERIMENT_ERR_NULL);
    p.knots = NULL;
    assert_int_equal(experiment_program_check(&p), EXPERIMENT_ERR_NULL);
    p = program();
    p.n_knots = 0U;
    assert_int_equal(experiment_program_check(&p), EXPERIMENT_ERR_CONFIG);
    p = program();
    p.kind = (experiment_kind_t)7;
    assert_int_equal(experiment_program_check(&p), EXPERIMENT_ERR_CONFIG);
    p = program();
    p.dt_s = 0.0f;
    assert_int_equal(experiment_program_check(&p), EXPERIMENT_ERR_CONFIG);
    p.dt_s = NAN;
    assert_int_equal(experiment_program_check(&p), EXPERIMENT_ERR_CONFIG);
    p = program();
    p.value_min = 5.0f; /* min above max */
    assert_int_equal(experiment_program_check(&p), EXPERIMENT_ERR_CONFIG);
    p = program();
    p.knots = not_from_0;
    p.n_knots = 2U;
    assert_int_equal(experiment_program_check(&p), EXPERIMENT_ERR_CONFIG);
    p.knots = not_increasing;
    p.n_knots = 3U;
    assert_int_equal(experiment_program_check(&p), EXPERIMENT_ERR_CONFIG);
    p.knots = nan_value;
    p.n_knots = 2U;
    assert_int_equal(experiment_program_check(&p), EXPERIMENT_ERR_CONFIG);
    p.knots = too_high;
    assert_int_equal(experiment_program_check(&p), EXPERIMENT_ERR_CONFIG);
    p.knots = too_late;
    assert_int_equal(experiment_program_check(&p), EXPERIMENT_ERR_CONFIG);
    /* a refused program leaves the player uninitialised: {0, 0, DONE} */
    assert_int_equal(experiment_init(&e, &p), EXPERIMENT_ERR_CONFIG);
    pt = experiment_step(&e);
    assert_true(pt.value == 0.0f);
    assert_int_equal(pt.phase, EXPERIMENT_PHASE_DONE);
    pt = experiment_step(NULL);
    assert_int_equal(pt.phase, EXPERIMENT_PHASE_DONE);
}

static void test_single_knot_holds(void **state)
{
    (void)state;
    static const experiment_knot_t one[] = { { 0U, 2.5f } };
    const experiment_program_t p = { EXPERIMENT_REFERENCE, one, 1U, 0U, 0.001f, 2.5f, 2.5f };
    experiment_t e;
    experiment_point_t pt;
    assert_int_equal(experiment_init(&e, &p), EXPERIMENT_OK);
    pt = experiment_step(&e);
    assert_int_equal(pt.phase, EXPERIMENT_PHASE_PROGRAM);
    assert_true(pt.value == 2.5f);
    pt = experiment_step(&e);
    assert_int_equal(pt.phase, EXPERIMENT_PHASE_DONE);
    assert_true(pt.value == 2.5f);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_lead_in_then_program_then_hold),
        cmocka_unit_test(test_a_step_is_exact),
        cmocka_unit_test(test_refused_programs),
        cmocka_unit_test(test_single_knot_holds),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
