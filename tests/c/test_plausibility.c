/**
 * @file test_plausibility.c
 * @brief Unit tests of the plausibility monitor: stuck reading (the command moves, the reading
 *        does not) and the stroke limit.
 */
#include "test_util.h"

#include "board_config.h"
#include "plausibility.h"

static plausibility_t g_mon;
static plausibility_config_t g_cfg;

/* the board defaults: band +/- 2 counts, 10 still periods, 0.6 bar, stroke limit 35 mm */
static int setup(void **state)
{
    (void)state;
    const plausibility_config_t c = BOARD_PLAUSIBILITY_CONFIG_INIT;
    g_cfg = c;
    assert_int_equal(plausibility_init(&g_mon, &g_cfg), PLAUSIBILITY_OK);
    return 0;
}

/* one update at 15 mm (well below the stroke limit) */
static uint32_t upd(uint16_t counts, float u)
{
    return plausibility_update(&g_mon, counts, 0.015f, u, 0.015f);
}

static void test_board_defaults(void **state)
{
    (void)state;
    assert_int_equal(g_cfg.band_counts, 2U);
    assert_int_equal(g_cfg.response_samples, 10U);
    assert_true(g_cfg.command_bar == 0.6f);
    assert_true(g_cfg.stroke_limit_m == 0.035f);
    /* the paper's reference peaks at 30 mm: the limit is 5 mm above it */
    ASSERT_NEAR(BOARD_STROKE_LIMIT_M - (BOARD_TRAJ_OFFSET_M + BOARD_TRAJ_AMPLITUDE_M), 0.005, 1e-6);
}

static void test_config_check(void **state)
{
    (void)state;
    plausibility_config_t c = g_cfg;
    assert_int_equal(plausibility_config_check(NULL), PLAUSIBILITY_ERR_NULL);
    assert_int_equal(plausibility_config_check(&c), PLAUSIBILITY_OK);
    c.command_bar = 0.0f; /* disabled */
    assert_int_equal(plausibility_config_check(&c), PLAUSIBILITY_OK);
    c.command_bar = -0.1f;
    assert_int_equal(plausibility_config_check(&c), PLAUSIBILITY_ERR_CONFIG);
    c.command_bar = NAN;
    assert_int_equal(plausibility_config_check(&c), PLAUSIBILITY_ERR_CONFIG);
    c.command_bar = INFINITY;
    assert_int_equal(plausibility_config_check(&c), PLAUSIBILITY_ERR_CONFIG);
    c = g_cfg;
    c.stroke_limit_m = NAN;
    assert_int_equal(plausibility_config_check(&c), PLAUSIBILITY_ERR_CONFIG);
    c.stroke_limit_m = INFINITY;
    assert_int_equal(plausibility_config_check(&c), PLAUSIBILITY_ERR_CONFIG);
    c.stroke_limit_m = -0.01f; /* any finite limit */
    assert_int_equal(plausibility_config_check(&c), PLAUSIBILITY_OK);
}

static void test_not_initialised(void **state)
{
    (void)state;
    plausibility_t m;
    plausibility_config_t c = g_cfg;
    assert_int_equal(plausibility_init(NULL, &c), PLAUSIBILITY_ERR_NULL);
    assert_int_equal(plausibility_init(&m, NULL), PLAUSIBILITY_ERR_NULL);
    assert_int_equal(plausibility_update(&m, 100U, 0.0f, 0.0f, 0.015f), PLAUSIBILITY_FAULT_NOT_INIT);
    c.command_bar = -1.0f;
    assert_int_equal(plausibility_init(&m, &c), PLAUSIBILITY_ERR_CONFIG);
    assert_int_equal(plausibility_update(&m, 100U, 0.0f, 0.0f, 0.015f), PLAUSIBILITY_FAULT_NOT_INIT);
    assert_int_equal(plausibility_update(NULL, 100U, 0.0f, 0.0f, 0.015f), PLAUSIBILITY_FAULT_NOT_INIT);
    plausibility_reset(NULL); /* ignored */
}

/* The stroke limit: position > limit (strict), reported on every update, never latched here. */
static void test_stroke_limit(void **state)
{
    (void)state;
    const float lim = g_cfg.stroke_limit_m;
    assert_int_equal(plausibility_update(&g_mon, 1000U, lim, 1.0f, 0.015f), PLAUSIBILITY_FAULT_NONE);
    assert_int_equal(plausibility_update(&g_mon, 1100U, nextafterf(lim, 1.0f), 1.0f, 0.015f), PLAUSIBILITY_FAULT_STROKE);
    assert_int_equal(plausibility_update(&g_mon, 1200U, 0.09f, 1.0f, 0.015f), PLAUSIBILITY_FAULT_STROKE);
    assert_int_equal(plausibility_update(&g_mon, 1300U, 0.02f, 1.0f, 0.015f), PLAUSIBILITY_FAULT_NONE);
    assert_int_equal(plausibility_update(&g_mon, 1400U, -0.04f, 1.0f, 0.015f), PLAUSIBILITY_FAULT_NONE); /* upper limit only */
    /* independent of the stuck check (disabled here) */
    g_cfg.command_bar = 0.0f;
    assert_int_equal(plausibility_init(&g_mon, &g_cfg), PLAUSIBILITY_OK);
    assert_int_equal(plausibility_update(&g_mon, 1000U, 0.036f, 1.0f, 0.015f), PLAUSIBILITY_FAULT_STROKE);
}

/* A still reading while the command ramps: the fault comes in the first update with at least
   response_samples still periods and response_samples periods in a row of |u - anchor u| > command_bar. */
static void test_stuck_reading_ramping_command(void **state)
{
    (void)state;
    uint32_t k = 0U;
    /* anchor: 30000 counts, 1.0 bar; then the command falls by 0.045 bar per period */
    assert_int_equal(upd(30000U, 1.0f), PLAUSIBILITY_FAULT_NONE);
    for (k = 1U; k <= 13U; k++) {
        assert_int_equal(upd(30000U, 1.0f - 0.045f * (float)k), PLAUSIBILITY_FAULT_NONE); /* <= 0.585 bar */
    }
    /* from the 14th still period |du| > 0.6 bar: judged once it lasted the response time */
    for (k = 14U; k < 23U; k++) {
        assert_int_equal(upd(30000U, 1.0f - 0.045f * 14.0f), PLAUSIBILITY_FAULT_NONE);
    }
    assert_int_equal(upd(30000U, 1.0f - 0.045f * 14.0f), PLAUSIBILITY_FAULT_STUCK); /* 10th period away */
    /* reported again while it lasts */
    assert_int_equal(upd(30000U, 0.3f), PLAUSIBILITY_FAULT_STUCK);
    /* the reading moves: new anchor at this command, plausible again */
    assert_int_equal(upd(30010U, 0.3f), PLAUSIBILITY_FAULT_NONE);
    assert_int_equal(upd(30010U, 0.3f), PLAUSIBILITY_FAULT_NONE);
}

/* Upwards as well, and only a change of more than command_bar counts; a return within the
   threshold restarts the count of periods away. */
static void test_stuck_threshold_and_direction(void **state)
{
    (void)state;
    uint32_t k = 0U;
    assert_int_equal(upd(20000U, 2.0f), PLAUSIBILITY_FAULT_NONE);
    for (k = 0U; k < 50U; k++) {
        assert_int_equal(upd(20000U, 2.5f), PLAUSIBILITY_FAULT_NONE); /* 0.5 bar: plausible */
    }
    assert_int_equal(upd(20000U, 2.0f + 0.6f), PLAUSIBILITY_FAULT_NONE); /* 2.6f - 2.0f <= 0.6f */
    for (k = 1U; k < 10U; k++) {
        assert_int_equal(upd(20000U, 2.7f), PLAUSIBILITY_FAULT_NONE); /* away, not yet for 10 periods */
    }
    assert_int_equal(upd(20000U, 2.7f), PLAUSIBILITY_FAULT_STUCK);
    assert_int_equal(upd(20000U, 1.3f), PLAUSIBILITY_FAULT_STUCK); /* away below as well */
    assert_int_equal(upd(20000U, 2.1f), PLAUSIBILITY_FAULT_NONE); /* back within the threshold */
    assert_int_equal(upd(20000U, 2.7f), PLAUSIBILITY_FAULT_NONE); /* away again: counted from 1 */
}

/* An identification experiment holds a level until the muscle rests, then steps the command: the
   reading, still for hundreds of periods, is not judged before it could have answered the step. */
static void test_a_step_after_a_long_rest_waits_for_the_response_time(void **state)
{
    (void)state;
    uint32_t k = 0U;
    assert_int_equal(upd(25000U, 2.0f), PLAUSIBILITY_FAULT_NONE);
    for (k = 0U; k < 2000U; k++) {
        assert_int_equal(upd(25000U, 2.0f), PLAUSIBILITY_FAULT_NONE);
    }
    for (k = 1U; k < 10U; k++) {
        assert_int_equal(upd(25000U, 0.5f), PLAUSIBILITY_FAULT_NONE);
    }
    assert_int_equal(upd(25000U, 0.5f), PLAUSIBILITY_FAULT_STUCK); /* 10 periods without an answer */
    plausibility_reset(&g_mon);
    assert_int_equal(upd(25000U, 2.0f), PLAUSIBILITY_FAULT_NONE);
    for (k = 0U; k < 2000U; k++) {
        assert_int_equal(upd(25000U, 2.0f), PLAUSIBILITY_FAULT_NONE);
    }
    for (k = 1U; k < 10U; k++) {
        assert_int_equal(upd(25000U, 0.5f), PLAUSIBILITY_FAULT_NONE);
    }
    assert_int_equal(upd(24990U, 0.5f), PLAUSIBILITY_FAULT_NONE); /* the muscle answered in time */
}

/* A command that jumps is judged only after response_samples still periods: the reading cannot
   answer earlier (transport delay, valve lag). */
static void test_stuck_waits_for_the_response_time(void **state)
{
    (void)state;
    uint32_t k = 0U;
    assert_int_equal(upd(10000U, 0.0f), PLAUSIBILITY_FAULT_NONE);
    for (k = 1U; k < 10U; k++) {
        assert_int_equal(upd(10000U, 6.0f), PLAUSIBILITY_FAULT_NONE);
    }
    assert_int_equal(upd(10000U, 6.0f), PLAUSIBILITY_FAULT_STUCK); /* 10th still period */
    /* response_samples = 0: the first still period already counts */
    g_cfg.response_samples = 0U;
    assert_int_equal(plausibility_init(&g_mon, &g_cfg), PLAUSIBILITY_OK);
    assert_int_equal(upd(10000U, 0.0f), PLAUSIBILITY_FAULT_NONE); /* the anchor itself */
    assert_int_equal(upd(10000U, 0.5f), PLAUSIBILITY_FAULT_NONE); /* still, but within the threshold */
    assert_int_equal(upd(10000U, 0.7f), PLAUSIBILITY_FAULT_STUCK);
}

/* "Still" means within +/- band_counts of the anchor (a flickering LSB); leaving the band by one
   count re-anchors at the current command. */
static void test_band(void **state)
{
    (void)state;
    uint32_t k = 0U;
    static const int16_t jitter[4] = { 2, -2, 1, 0 };
    assert_int_equal(upd(40000U, 1.0f), PLAUSIBILITY_FAULT_NONE);
    for (k = 0U; k < 20U; k++) {
        const uint16_t c = (uint16_t)(40000 + jitter[k % 4U]);
        assert_int_equal(upd(c, 1.0f + 0.01f * (float)k), PLAUSIBILITY_FAULT_NONE);
    }
    for (k = 1U; k < 10U; k++) {
        assert_int_equal(upd((uint16_t)(40000 + jitter[k % 4U]), 1.7f), PLAUSIBILITY_FAULT_NONE); /* away < 10 */
    }
    assert_int_equal(upd(40002U, 1.7f), PLAUSIBILITY_FAULT_STUCK); /* still, 0.7 bar for 10 periods */
    /* 3 counts off the anchor: moved */
    assert_int_equal(upd(39997U, 1.7f), PLAUSIBILITY_FAULT_NONE);
    for (k = 0U; k < 20U; k++) {
        assert_int_equal(upd(39999U, 2.2f), PLAUSIBILITY_FAULT_NONE); /* 2 counts, 0.5 bar from the new anchor */
    }
    /* a reading that keeps moving never trips, however far the command goes */
    for (k = 0U; k < 100U; k++) {
        assert_int_equal(upd((uint16_t)(30000U + 3U * k), (float)(k % 7U)), PLAUSIBILITY_FAULT_NONE);
    }
    /* band_counts = 0: any change of the counts is a move */
    g_cfg.band_counts = 0U;
    assert_int_equal(plausibility_init(&g_mon, &g_cfg), PLAUSIBILITY_OK);
    for (k = 0U; k < 40U; k++) {
        assert_int_equal(upd((uint16_t)(500U + (k & 1U)), 0.1f * (float)k), PLAUSIBILITY_FAULT_NONE);
    }
}

/* plausibility_reset() forgets the anchor (control_task: with every controller initialisation). */
static void test_reset_restarts_the_anchor(void **state)
{
    (void)state;
    uint32_t k = 0U;
    assert_int_equal(upd(25000U, 1.0f), PLAUSIBILITY_FAULT_NONE);
    for (k = 0U; k < 15U; k++) {
        assert_int_equal(upd(25000U, 1.5f), PLAUSIBILITY_FAULT_NONE);
    }
    plausibility_reset(&g_mon);
    assert_false(g_mon.has_anchor);
    assert_int_equal(upd(25000U, 1.5f), PLAUSIBILITY_FAULT_NONE); /* new anchor at 1.5 bar */
    assert_int_equal(g_mon.still, 0U);
    for (k = 0U; k < 15U; k++) {
        assert_int_equal(upd(25000U, 2.0f), PLAUSIBILITY_FAULT_NONE); /* 0.5 bar from it */
    }
    for (k = 1U; k < 10U; k++) {
        assert_int_equal(upd(25000U, 2.2f), PLAUSIBILITY_FAULT_NONE); /* 0.7 bar away, not yet 10 periods */
    }
    assert_int_equal(upd(25000U, 2.2f), PLAUSIBILITY_FAULT_STUCK);
}

/* command_bar = 0 disables the stuck check. */
static void test_disabled(void **state)
{
    (void)state;
    uint32_t k = 0U;
    g_cfg.command_bar = 0.0f;
    assert_int_equal(plausibility_init(&g_mon, &g_cfg), PLAUSIBILITY_OK);
    for (k = 0U; k < 100U; k++) {
        assert_int_equal(upd(1234U, (float)(k % 7U)), PLAUSIBILITY_FAULT_NONE);
    }
}

/* The still counter saturates: a reading still for more than 65535 periods keeps the check. */
static void test_still_counter_saturates(void **state)
{
    (void)state;
    uint32_t k = 0U;
    assert_int_equal(upd(777U, 1.0f), PLAUSIBILITY_FAULT_NONE);
    for (k = 0U; k < 70000U; k++) {
        (void)upd(777U, 1.0f);
    }
    assert_int_equal(g_mon.still, UINT16_MAX);
    assert_int_equal(upd(777U, 1.0f), PLAUSIBILITY_FAULT_NONE);
    for (k = 1U; k < 10U; k++) {
        assert_int_equal(upd(777U, 1.61f), PLAUSIBILITY_FAULT_NONE);
    }
    assert_int_equal(upd(777U, 1.61f), PLAUSIBILITY_FAULT_STUCK);
    /* the away counter saturates too */
    for (k = 0U; k < 70000U; k++) {
        (void)upd(777U, 1.61f);
    }
    assert_int_equal(g_mon.away, UINT16_MAX);
    assert_int_equal(upd(777U, 1.61f), PLAUSIBILITY_FAULT_STUCK);
}

/* Both at once. */
static void test_stuck_and_stroke(void **state)
{
    (void)state;
    uint32_t k = 0U;
    assert_int_equal(plausibility_update(&g_mon, 50000U, 0.04f, 3.0f, 0.015f), PLAUSIBILITY_FAULT_STROKE);
    for (k = 0U; k < 10U; k++) {
        (void)plausibility_update(&g_mon, 50000U, 0.04f, 6.0f, 0.015f);
    }
    assert_int_equal(plausibility_update(&g_mon, 50000U, 0.04f, 6.0f, 0.015f),
                     PLAUSIBILITY_FAULT_STROKE | PLAUSIBILITY_FAULT_STUCK);
}

/* identical counts while the reference travels: STUCK once they lasted same_samples periods and the
   reference's path since the first of them exceeds reference_m_max (3 counts), whatever the command */
static void test_identical_counts_while_the_reference_moves(void **state)
{
    (void)state;
    assert_int_equal(g_cfg.same_samples, 30U);
    const float step = 1.0e-6f;                     /* 1 um a period: 29 um over 29 periods */
    for (uint32_t k = 0U; k <= 29U; ++k) {
        const uint32_t f = plausibility_update(&g_mon, 1000U, 0.015f, 1.0f, 0.015f + ((float)k * step));
        assert_int_equal(f, PLAUSIBILITY_FAULT_NONE);
    }
    assert_int_equal(plausibility_update(&g_mon, 1000U, 0.015f, 1.0f, 0.015f + (30.0f * step)),
                     PLAUSIBILITY_FAULT_STUCK);
    /* one different count restarts the run */
    assert_int_equal(plausibility_update(&g_mon, 1001U, 0.015f, 1.0f, 0.016f), PLAUSIBILITY_FAULT_NONE);
    /* a reference that moves too little (2 counts over 40 periods), or not at all, or is not finite */
    for (uint32_t k = 1U; k <= 40U; ++k) {
        const float r = 0.016f + ((float)k * (2.0f * BOARD_SENSOR_GAIN_M_PER_COUNT / 40.0f));
        assert_int_equal(plausibility_update(&g_mon, 1001U, 0.015f, 1.0f, r), PLAUSIBILITY_FAULT_NONE);
    }
    for (uint32_t k = 1U; k <= 40U; ++k) {
        assert_int_equal(plausibility_update(&g_mon, 1002U, 0.015f, 1.0f, NAN), PLAUSIBILITY_FAULT_NONE);
    }
    plausibility_config_t bad = g_cfg;
    bad.reference_m_max = -1.0f;
    assert_int_equal(plausibility_config_check(&bad), PLAUSIBILITY_ERR_CONFIG);
}

#define T(fn) cmocka_unit_test_setup(fn, setup)

int main(void)
{
    const struct CMUnitTest tests[] = {
        T(test_board_defaults),
        T(test_identical_counts_while_the_reference_moves),
        T(test_config_check),
        T(test_not_initialised),
        T(test_stroke_limit),
        T(test_stuck_reading_ramping_command),
        T(test_stuck_threshold_and_direction),
        T(test_a_step_after_a_long_rest_waits_for_the_response_time),
        T(test_stuck_waits_for_the_response_time),
        T(test_band),
        T(test_reset_restarts_the_anchor),
        T(test_disabled),
        T(test_still_counter_saturates),
        T(test_stuck_and_stroke),
    };
    return cmocka_run_group_tests_name("plausibility", tests, NULL, NULL);
}
