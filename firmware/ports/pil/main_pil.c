/**
 * @file main_pil.c
 * @brief PIL firmware entry: the same control task as the STM32F405 (port pil) or STM32G071
 *        (port pil_m0) image, stepped once per command frame from the host (pil_protocol.h)
 *        instead of from the sample-timer interrupt.
 */
#include <stdint.h>
#include <string.h>

#include "board_config.h"
#include "control_task.h"
#include "hal_pil.h"
#include "pil_protocol.h"

static control_task_t s_task = { 0 };

static void main_on_tick(void)
{
    control_task_step(&s_task);
}

static void main_put_u32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)(v & 0xFFU);
    p[1] = (uint8_t)((v >> 8U) & 0xFFU);
    p[2] = (uint8_t)((v >> 16U) & 0xFFU);
    p[3] = (uint8_t)((v >> 24U) & 0xFFU);
}

static void main_put_u16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)(v & 0xFFU);
    p[1] = (uint8_t)((v >> 8U) & 0xFFU);
}

/** The IEEE bit pattern of f, in the target's (little-endian) byte order, as the protocol wants. */
static void main_put_f32(uint8_t *p, float f)
{
    const uint8_t *b = (const uint8_t *)&f; /* MISRA 11.3 permits the view as character bytes */
    uint32_t i = 0U;
    for (i = 0U; i < 4U; i++) {
        p[i] = b[i];
    }
}

/** True for a request this image cannot honour: the fault-injection codes (PIL_CMD_HANG, the
    PIL_FLAG_INJECT_NAN flag) sent to an image built without FW_FAULT_INJECTION; such a frame
    is answered 'e' (bad frame) and does not step, so the host learns it was not honoured. */
static bool main_refused(const uint8_t *cmd)
{
#if defined(FW_FAULT_INJECTION) && (FW_FAULT_INJECTION != 0)
    (void)cmd;
    return false;
#else
    return (cmd[1] == (uint8_t)PIL_CMD_HANG) || ((cmd[2] & (uint8_t)PIL_FLAG_INJECT_NAN) != 0U);
#endif
}

/** Handle one command frame; returns false when the session ends. */
static bool main_serve(const uint8_t *cmd)
{
    uint8_t reply[PIL_REPLY_SIZE] = { 0 };
    bool more = true;
    const uint16_t seq = (uint16_t)((uint16_t)cmd[6] | (uint16_t)((uint16_t)cmd[7] << 8U));

    reply[0] = (uint8_t)PIL_REPLY_MAGIC;
    main_put_u16(&reply[2], seq);
    if ((cmd[0] != (uint8_t)PIL_CMD_MAGIC) || (cmd[1] != (uint8_t)PIL_CMD_STEP) || main_refused(cmd)) {
        if ((cmd[0] == (uint8_t)PIL_CMD_MAGIC) && (cmd[1] == (uint8_t)PIL_CMD_EXIT)) {
            hal_pil_exit(true);
            more = false;
        }
#if defined(FW_FAULT_INJECTION) && (FW_FAULT_INJECTION != 0)
        else if ((cmd[0] == (uint8_t)PIL_CMD_MAGIC) && (cmd[1] == (uint8_t)PIL_CMD_HANG)) {
            for (;;) {
                /* deliberate: stop answering, the host must time out */
            }
        }
#endif
        else {
            reply[1] = (uint8_t)'e';
            more = hal_pil_write(reply, PIL_REPLY_SIZE);
        }
    } else {
        const uint8_t flags = cmd[2];
        const uint16_t counts = (uint16_t)((uint16_t)cmd[4] | (uint16_t)((uint16_t)cmd[5] << 8U));
        if ((flags & (uint8_t)PIL_FLAG_CLEAR) != 0U) {
            (void)control_task_fault_clear(&s_task);
        }
#if defined(FW_FAULT_INJECTION) && (FW_FAULT_INJECTION != 0)
        if ((flags & (uint8_t)PIL_FLAG_INJECT_NAN) != 0U) {
            control_task_inject_nan(&s_task);
        }
#endif
        hal_pil_set_inputs(counts, (flags & (uint8_t)PIL_FLAG_ADC_FAIL) != 0U,
                           (flags & (uint8_t)PIL_FLAG_OVERRUN) != 0U);
        (void)hal_pil_tick();
        const control_task_telemetry_t tm = control_task_telemetry(&s_task);
        reply[1] = (uint8_t)'s';
        main_put_u16(&reply[4], hal_pil_dac());
        reply[6] = hal_pil_valve_enabled() ? 1U : 0U;
        main_put_u32(&reply[8], control_task_faults(&s_task));
        main_put_f32(&reply[12], tm.u_bar);
        (void)memcpy(&reply[PIL_TELEMETRY_AT], hal_pil_telemetry(), TELEMETRY_FRAME_SIZE);
        more = hal_pil_write(reply, PIL_REPLY_SIZE);
    }
    return more;
}

int main(void)
{
    const control_task_config_t cfg = BOARD_CONTROL_TASK_CONFIG_INIT;
    uint8_t hello[PIL_HELLO_SIZE] = { 0 };
    uint8_t cmd[PIL_CMD_SIZE] = { 0 };
    control_task_status_t st = CONTROL_TASK_OK;
    bool more = true;

    hal_irq_disable();
    hal_init();
    st = control_task_init(&s_task, &cfg);
    hal_timer_start(BOARD_SAMPLE_RATE_HZ, &main_on_tick);
    if (!hal_pil_open()) {
        hal_pil_exit(false);
    }
    hello[0] = (uint8_t)'E';
    hello[1] = (uint8_t)'P';
    hello[2] = (uint8_t)'I';
    hello[3] = (uint8_t)'L';
    hello[4] = (uint8_t)PIL_VERSION;
#if defined(FW_FAULT_INJECTION) && (FW_FAULT_INJECTION != 0)
    hello[5] = 1U;
#endif
    main_put_u16(&hello[6], (uint16_t)PIL_REPLY_SIZE);
    main_put_u32(&hello[8], BOARD_SAMPLE_RATE_HZ);
    main_put_u32(&hello[12], (uint32_t)st);
    more = hal_pil_write(hello, PIL_HELLO_SIZE);
    while (more) {
        more = hal_pil_read(cmd, PIL_CMD_SIZE) && main_serve(cmd);
    }
    hal_pil_exit(false); /* host closed the pipe without PIL_CMD_EXIT */
    return 0;
}
