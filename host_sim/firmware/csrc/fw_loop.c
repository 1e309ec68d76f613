/*
 * fw_loop.c -- see fw_loop.h. Host-only simulation code (double precision plant side).
 */
#include "fw_loop.h"

#include <math.h>
#include <string.h>

#include "board_config.h"
#include "control_task.h"
#include "hal_host.h"

static control_task_t g_task;
static int g_init_status = -1;

void fw_plant_begin(fw_plant_t *fp, const pma_plant_params_t *params, double dt, double x0, double p0)
{
    memset(fp, 0, sizeof *fp);
    pma_plant_init(&fp->plant, params, dt, x0, p0);
    fp->gain = (double)BOARD_SENSOR_GAIN_M_PER_COUNT;
    fp->offset = (double)BOARD_SENSOR_OFFSET_M;
    fp->max_count = ldexp(1.0, (int)BOARD_SENSOR_ADC_BITS) - 1.0;
    fp->bar_per_count = (double)BOARD_VALVE_BAR_PER_VOLT * (double)BOARD_VALVE_AMP_GAIN *
                        (double)BOARD_VALVE_DAC_VREF_V / (ldexp(1.0, (int)BOARD_VALVE_DAC_BITS) - 1.0);
    fp->valve_offset = (double)BOARD_VALVE_OFFSET_BAR;
    fp->has_last = 0;
}

uint16_t fw_plant_adc(fw_plant_t *fp, uint32_t flags)
{
    const pma_plant_params_t *prm = &fp->plant.prm;
    double y = fp->plant.x + prm->sensor_bias;
    double c = 0.0;
    uint16_t counts = 0U;
    if (prm->sensor_noise > 0.0) {
        y += prm->sensor_noise * pma_rng_normal(&fp->plant.rng);
    }
    c = floor((y - fp->offset) / fp->gain + 0.5);
    c = (c < 0.0) ? 0.0 : ((c > fp->max_count) ? fp->max_count : c);
    counts = (uint16_t)c;
    if ((flags & (uint32_t)FW_SIM_STUCK) != 0U && fp->has_last) {
        counts = fp->last_counts;
    } else if ((flags & (uint32_t)FW_SIM_SENSOR_LOW) != 0U) {
        counts = 0U;
    } else {
        fp->last_counts = counts;
        fp->has_last = 1;
    }
    return counts;
}

double fw_plant_apply(fw_plant_t *fp, uint16_t dac)
{
    const double bar = fp->valve_offset + fp->bar_per_count * (double)dac;
    pma_plant_step(&fp->plant, bar);
    return bar;
}

double fw_plant_x(const fw_plant_t *fp)
{
    return fp->plant.x;
}

static void fw_loop_tick(void)
{
    control_task_step(&g_task);
}

int fw_loop_init_status(void)
{
    return g_init_status;
}

size_t fw_loop_run(const pma_plant_params_t *params, double dt, double x0, double p0, size_t n,
                   const uint8_t *flags, double *x_out, uint16_t *adc_out, uint16_t *dac_out,
                   float *u_out, double *p_out, uint32_t *faults_out, uint8_t *frames_out)
{
    const control_task_config_t cfg = BOARD_CONTROL_TASK_CONFIG_INIT;
    fw_plant_t fp;
    size_t k = 0U;

    hal_host_reset();
    memset(&g_task, 0, sizeof g_task);
    hal_init();
    g_init_status = (int)control_task_init(&g_task, &cfg);
    hal_timer_start(BOARD_SAMPLE_RATE_HZ, &fw_loop_tick);
    fw_plant_begin(&fp, params, dt, x0, p0);
    for (k = 0U; k < n; ++k) {
        const uint32_t f = (flags != NULL) ? (uint32_t)flags[k] : 0U;
        const uint16_t adc = fw_plant_adc(&fp, f);
        control_task_telemetry_t tm;
        uint16_t dac = 0U;
        x_out[k] = fp.plant.x;
        if ((f & (uint32_t)FW_SIM_CLEAR) != 0U) {
            (void)control_task_fault_clear(&g_task);
        }
        if ((f & (uint32_t)FW_SIM_INJECT_NAN) != 0U) {
            control_task_inject_nan(&g_task);
        }
        if ((f & (uint32_t)FW_SIM_INJECT_NAN_INPUT) != 0U) {
            control_task_inject_nan_input(&g_task);
        }
        hal_host_set_adc(adc);
        hal_host_set_adc_fail((f & (uint32_t)FW_SIM_ADC_FAIL) != 0U);
        hal_host_set_tick_overrun((f & (uint32_t)FW_SIM_OVERRUN) != 0U);
        (void)hal_host_tick();
        dac = hal_host_get_dac();
        tm = control_task_telemetry(&g_task);
        adc_out[k] = adc;
        dac_out[k] = dac;
        u_out[k] = tm.u_bar;
        faults_out[k] = control_task_faults(&g_task);
        if (frames_out != NULL) {
            memcpy(&frames_out[k * TELEMETRY_FRAME_SIZE], hal_host_get_telemetry(), TELEMETRY_FRAME_SIZE);
        }
        p_out[k] = fw_plant_apply(&fp, dac);
    }
    return n;
}
