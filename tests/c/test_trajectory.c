/**
 * @file test_trajectory.c
 * @brief Unit tests of the trajectory module. Closed forms are evaluated in double here.
 *        sinf/cosf/sincosf are wrapped at link time (-Wl,--wrap) to count calls, proving
 *        that no trigonometric function is called per sample.
 */
#include "test_util.h"

#include "board_config.h"
#include "trajectory.h"

/* ---- link-time wrappers counting trigonometric calls made by the firmware ---- */
static uint32_t g_trig_calls = 0U;
float __real_sinf(float x);
float __real_cosf(float x);
void __real_sincosf(float x, float *s, float *c);
float __wrap_sinf(float x);
float __wrap_cosf(float x);
void __wrap_sincosf(float x, float *s, float *c);
float __wrap_sinf(float x) { g_trig_calls++; return __real_sinf(x); }
float __wrap_cosf(float x) { g_trig_calls++; return __real_cosf(x); }
void __wrap_sincosf(float x, float *s, float *c) { g_trig_calls++; __real_sincosf(x, s, c); }

#define TWO_PI_D (6.283185307179586476925)

static trajectory_config_t sine_cfg(float a, float b, float f, float phase)
{
    trajectory_config_t c = BOARD_TRAJECTORY_CONFIG_INIT;
    c.kind = TRAJECTORY_SINE;
    c.dt_s = 0.001f;
    c.sine_amplitude_m = a;
    c.sine_offset_m = b;
    c.sine_frequency_hz = f;
    c.sine_phase_rad = phase;
    c.renorm_interval = 16U;
    return c;
}

static void init_ok(trajectory_t *t, const trajectory_config_t *c)
{
    assert_int_equal(trajectory_init(t, c), TRAJECTORY_OK);
}

/* Phase advance per sample the generator is specified to use: exactly 2 pi / N when the period
   is an integer number N of samples (within 1e-3 sample), else w * dt. */
static double phase_step(const trajectory_config_t *c)
{
    const double period = 1.0 / ((double)c->sine_frequency_hz * (double)c->dt_s);
    const double n = floor(period + 0.5);
    double step = TWO_PI_D * (double)c->sine_frequency_hz * (double)c->dt_s;
    if ((n >= 2.0) && (fabs(period - n) < 1e-3)) {
        step = TWO_PI_D / n;
    }
    return step;
}

/* Compare n samples with the closed form; tolerances relative to A, A w, A w^2. */
static void check_sine(trajectory_t *t, const trajectory_config_t *c, uint32_t n, double rel_tol)
{
    const double a = (double)c->sine_amplitude_m;
    const double b = (double)c->sine_offset_m;
    const double w = TWO_PI_D * (double)c->sine_frequency_hz;
    const double dph = phase_step(c);
    uint32_t k = 0U;
    for (k = 0U; k < n; k++) {
        const trajectory_point_t p = trajectory_step(t);
        const double ph = dph * (double)k + (double)c->sine_phase_rad;
        ASSERT_NEAR(p.x, a * sin(ph) + b, rel_tol * a + 4e-9);
        ASSERT_NEAR(p.x_dot, a * w * cos(ph), rel_tol * a * w);
        ASSERT_NEAR(p.x_ddot, -a * w * w * sin(ph), rel_tol * a * w * w);
    }
}

static void test_sine_paper_closed_form(void **state)
{
    (void)state;
    const trajectory_config_t c = BOARD_TRAJECTORY_CONFIG_INIT; /* A = B = 15 mm, 0.25 Hz */
    trajectory_t t;
    init_ok(&t, &c);
    check_sine(&t, &c, 20000U, 5e-6); /* 5 periods */
}

static void test_sine_other_frequency_and_phase(void **state)
{
    (void)state;
    const trajectory_config_t c = sine_cfg(0.02f, 0.01f, 3.7f, 0.8f);
    trajectory_t t;
    init_ok(&t, &c);
    check_sine(&t, &c, 20000U, 2e-5);
}

static void test_sine_derivative_consistency(void **state)
{
    (void)state;
    /* central differences of x and x_dot reproduce x_dot and x_ddot */
    const trajectory_config_t c = sine_cfg(0.015f, 0.015f, 1.3f, 0.0f);
    trajectory_t t;
    trajectory_point_t p[3];
    uint32_t k = 0U;
    init_ok(&t, &c);
    p[0] = trajectory_step(&t);
    p[1] = trajectory_step(&t);
    for (k = 0U; k < 5000U; k++) {
        p[2] = trajectory_step(&t);
        const double dt = 0.001;
        const double w = TWO_PI_D * 1.3;
        ASSERT_NEAR(((double)p[2].x - (double)p[0].x) / (2.0 * dt), p[1].x_dot, 1e-3 * 0.015 * w);
        ASSERT_NEAR(((double)p[2].x_dot - (double)p[0].x_dot) / (2.0 * dt), p[1].x_ddot, 1e-3 * 0.015 * w * w);
        p[0] = p[1];
        p[1] = p[2];
    }
}

/* Amplitude reconstructed from the outputs: sqrt(((x - B)/A)^2 + (x_dot/(A w))^2). */
static double long_run_max_amp_error(const trajectory_config_t *c, uint32_t n, double *phase_err_end)
{
    const double a = (double)c->sine_amplitude_m;
    const double b = (double)c->sine_offset_m;
    const double w = TWO_PI_D * (double)c->sine_frequency_hz;
    double worst = 0.0;
    trajectory_t t;
    trajectory_point_t p = { 0.0f, 0.0f, 0.0f };
    uint32_t k = 0U;
    init_ok(&t, c);
    for (k = 0U; k < n; k++) {
        p = trajectory_step(&t);
        const double s = ((double)p.x - b) / a;
        const double co = (double)p.x_dot / (a * w);
        const double amp = sqrt(s * s + co * co);
        const double e = fabs(amp - 1.0);
        if (e > worst) {
            worst = e;
        }
    }
    {
        const double s = ((double)p.x - b) / a;
        const double co = (double)p.x_dot / (a * w);
        const double ph_meas = atan2(s, co);
        const double ph_true = phase_step(c) * (double)(n - 1U) + (double)c->sine_phase_rad;
        const double d = remainder(ph_meas - ph_true, TWO_PI_D);
        *phase_err_end = fabs(d);
    }
    return worst;
}

static void test_long_run_amplitude_non_integer_period(void **state)
{
    (void)state;
    /* period 4217.63 samples: no exact resync, only renormalisation keeps the amplitude */
    const trajectory_config_t c = sine_cfg(0.015f, 0.015f, 0.2371f, 0.0f);
    double phase_err = 0.0;
    const double amp_err = long_run_max_amp_error(&c, 2000000U, &phase_err);
    print_message("non-integer period, 2e6 samples: max |amp err| = %.3g (relative), phase err = %.3g rad\n",
                  amp_err, phase_err);
    assert_true(amp_err < 1e-5);
    assert_true(phase_err < 2e-3);
}

static void test_long_run_amplitude_paper(void **state)
{
    (void)state;
    const trajectory_config_t c = BOARD_TRAJECTORY_CONFIG_INIT;
    double phase_err = 0.0;
    const double amp_err = long_run_max_amp_error(&c, 2000000U, &phase_err);
    print_message("paper sinusoid, 2e6 samples: max |amp err| = %.3g (relative), phase err = %.3g rad\n",
                  amp_err, phase_err);
    assert_true(amp_err < 1e-5);
    /* integer period (4000 samples): exact resync, no phase drift */
    assert_true(phase_err < 1e-5);
}

static void test_long_run_amplitude_slowest_renorm(void **state)
{
    (void)state;
    trajectory_config_t c = sine_cfg(0.015f, 0.015f, 7.123f, 0.3f);
    double phase_err = 0.0;
    c.renorm_interval = TRAJECTORY_RENORM_INTERVAL_MAX;
    const double amp_err = long_run_max_amp_error(&c, 1000000U, &phase_err);
    print_message("renorm every %u samples, 1e6 samples: max |amp err| = %.3g\n",
                  (unsigned)TRAJECTORY_RENORM_INTERVAL_MAX, amp_err);
    assert_true(amp_err < 1e-5);
}

static void test_no_trig_per_sample(void **state)
{
    (void)state;
    const trajectory_config_t c = sine_cfg(0.015f, 0.015f, 0.2371f, 0.1f);
    trajectory_t t;
    uint32_t k = 0U;
    g_trig_calls = 0U;
    init_ok(&t, &c);
    const uint32_t at_init = g_trig_calls;
    assert_true(at_init > 0U); /* the wrapper does see the init-time calls */
    for (k = 0U; k < 1000000U; k++) {
        (void)trajectory_step(&t);
    }
    assert_int_equal(g_trig_calls, at_init);
}

static void test_hold(void **state)
{
    (void)state;
    trajectory_config_t c = BOARD_TRAJECTORY_CONFIG_INIT;
    trajectory_t t;
    uint32_t k = 0U;
    c.kind = TRAJECTORY_HOLD;
    c.hold_position_m = 0.0123f;
    init_ok(&t, &c);
    for (k = 0U; k < 1000U; k++) {
        const trajectory_point_t p = trajectory_step(&t);
        ASSERT_NEAR(p.x, 0.0123f, 0.0);
        ASSERT_NEAR(p.x_dot, 0.0, 0.0);
        ASSERT_NEAR(p.x_ddot, 0.0, 0.0);
    }
}

static void test_ramp(void **state)
{
    (void)state;
    trajectory_config_t c = BOARD_TRAJECTORY_CONFIG_INIT;
    trajectory_t t;
    uint32_t k = 0U;
    c.kind = TRAJECTORY_RAMP;
    c.ramp_start_m = 0.005f;
    c.ramp_end_m = 0.025f;
    c.ramp_duration_s = 0.5f; /* 500 samples */
    init_ok(&t, &c);
    for (k = 0U; k < 500U; k++) {
        const trajectory_point_t p = trajectory_step(&t);
        const double tt = (double)k * 0.001;
        ASSERT_NEAR(p.x, 0.005 + 0.02 * tt / 0.5, 1e-8);
        ASSERT_NEAR(p.x_dot, 0.02 / 0.5, 1e-6);
        ASSERT_NEAR(p.x_ddot, 0.0, 0.0);
    }
    /* exactly at the end and afterwards: hold */
    for (k = 0U; k < 100000U; k++) {
        const trajectory_point_t p = trajectory_step(&t);
        ASSERT_NEAR(p.x, 0.025f, 0.0);
        ASSERT_NEAR(p.x_dot, 0.0, 0.0);
        ASSERT_NEAR(p.x_ddot, 0.0, 0.0);
    }
    /* downward ramp */
    c.ramp_start_m = 0.03f;
    c.ramp_end_m = 0.0f;
    c.ramp_duration_s = 0.01f;
    init_ok(&t, &c);
    (void)trajectory_step(&t);
    const trajectory_point_t p1 = trajectory_step(&t);
    ASSERT_NEAR(p1.x, 0.027, 1e-8);
    ASSERT_NEAR(p1.x_dot, -3.0, 1e-5);
    /* zero duration: already at the end */
    c.ramp_duration_s = 0.0f;
    init_ok(&t, &c);
    const trajectory_point_t p0 = trajectory_step(&t);
    ASSERT_NEAR(p0.x, 0.0, 0.0);
    ASSERT_NEAR(p0.x_dot, 0.0, 0.0);
}

static void test_reset(void **state)
{
    (void)state;
    const trajectory_config_t c = sine_cfg(0.015f, 0.015f, 0.2371f, 0.0f);
    trajectory_t t;
    uint32_t k = 0U;
    init_ok(&t, &c);
    const trajectory_point_t first = trajectory_step(&t);
    for (k = 0U; k < 1234U; k++) {
        (void)trajectory_step(&t);
    }
    trajectory_reset(&t);
    const trajectory_point_t again = trajectory_step(&t);
    ASSERT_NEAR(again.x, first.x, 0.0);
    ASSERT_NEAR(again.x_dot, first.x_dot, 0.0);
    trajectory_reset(NULL);
}

static void test_config_rejects(void **state)
{
    (void)state;
    trajectory_t t;
    trajectory_config_t c = sine_cfg(0.015f, 0.015f, 0.25f, 0.0f);
    assert_int_equal(trajectory_init(NULL, &c), TRAJECTORY_ERR_NULL);
    assert_int_equal(trajectory_init(&t, NULL), TRAJECTORY_ERR_NULL);
    c.dt_s = 0.0f;
    assert_int_equal(trajectory_config_check(&c), TRAJECTORY_ERR_CONFIG);
    c = sine_cfg(0.015f, 0.015f, 0.0f, 0.0f);
    assert_int_equal(trajectory_config_check(&c), TRAJECTORY_ERR_CONFIG);
    c = sine_cfg(0.015f, 0.015f, 500.0f, 0.0f); /* Nyquist at 1 kHz */
    assert_int_equal(trajectory_config_check(&c), TRAJECTORY_ERR_CONFIG);
    c = sine_cfg(NAN, 0.015f, 0.25f, 0.0f);
    assert_int_equal(trajectory_config_check(&c), TRAJECTORY_ERR_CONFIG);
    c = sine_cfg(0.015f, 0.015f, 0.25f, 0.0f);
    c.renorm_interval = 0U;
    assert_int_equal(trajectory_config_check(&c), TRAJECTORY_ERR_CONFIG);
    c.renorm_interval = (uint16_t)(TRAJECTORY_RENORM_INTERVAL_MAX + 1U);
    assert_int_equal(trajectory_config_check(&c), TRAJECTORY_ERR_CONFIG);
    c = sine_cfg(0.015f, 0.015f, 0.25f, 0.0f);
    c.kind = TRAJECTORY_RAMP;
    c.ramp_duration_s = -1.0f;
    assert_int_equal(trajectory_config_check(&c), TRAJECTORY_ERR_CONFIG);
    c.ramp_duration_s = 1.0e9f;
    assert_int_equal(trajectory_config_check(&c), TRAJECTORY_ERR_CONFIG);
    c = sine_cfg(0.015f, 0.015f, 0.25f, 0.0f);
    c.kind = TRAJECTORY_HOLD;
    c.hold_position_m = INFINITY;
    assert_int_equal(trajectory_init(&t, &c), TRAJECTORY_ERR_CONFIG);
    const trajectory_point_t p = trajectory_step(&t);
    ASSERT_NEAR(p.x, 0.0, 0.0);
    c.kind = (trajectory_kind_t)7;
    assert_int_equal(trajectory_config_check(&c), TRAJECTORY_ERR_CONFIG);
    const trajectory_point_t q = trajectory_step(NULL);
    ASSERT_NEAR(q.x_dot, 0.0, 0.0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_sine_paper_closed_form),
        cmocka_unit_test(test_sine_other_frequency_and_phase),
        cmocka_unit_test(test_sine_derivative_consistency),
        cmocka_unit_test(test_long_run_amplitude_non_integer_period),
        cmocka_unit_test(test_long_run_amplitude_paper),
        cmocka_unit_test(test_long_run_amplitude_slowest_renorm),
        cmocka_unit_test(test_no_trig_per_sample),
        cmocka_unit_test(test_hold),
        cmocka_unit_test(test_ramp),
        cmocka_unit_test(test_reset),
        cmocka_unit_test(test_config_rejects),
    };
    return cmocka_run_group_tests_name("trajectory", tests, NULL, NULL);
}
