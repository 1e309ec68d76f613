/**
 * @file hal_pil.c
 * @brief PIL port of hal.h over ARM semihosting, see hal_pil.h and pil_protocol.h.
 */
#include "hal_pil.h"

#include <stddef.h>

#include "../cortex_m/cortex_m_core.h" /* port_emergency_vent() */
#include "board_config.h"

#define PIL_SYS_OPEN   (0x01U)
#define PIL_SYS_WRITE  (0x05U)
#define PIL_SYS_READ   (0x06U)
#define PIL_SYS_EXIT   (0x18U)
#define PIL_OPEN_R     (0U)   /**< mode "r" */
#define PIL_OPEN_W     (4U)   /**< mode "w" */
#define PIL_EXIT_OK    (0x20026U) /**< ADP_Stopped_ApplicationExit */
#define PIL_EXIT_FAIL  (0x20023U) /**< ADP_Stopped_RunTimeErrorUnknown */
#define PIL_READ_TRIES (64U)  /**< bound on partial reads per frame */

static uint32_t      s_fd_in = 0U;
static uint32_t      s_fd_out = 0U;
static uint16_t      s_adc = 0U;
static bool          s_adc_fail = false;
static bool          s_overrun = false;
static uint16_t      s_dac = 0U;
static bool          s_valve_enable = false;
static hal_tick_fn_t s_tick_fn = NULL;
static uint8_t       s_frame[TELEMETRY_FRAME_SIZE] = { 0 };

/* Addresses of objects as the 32-bit words semihosting expects (the target has 32-bit pointers). */
static uint32_t hal_pil_addr(const uint8_t *p)
{
    /* MISRA 11.4 deviation (misra/deviations.md): semihosting passes addresses as words */
    const uintptr_t a = (uintptr_t)p;
    return (uint32_t)a;
}

static uint32_t hal_pil_block(const uint32_t *p)
{
    /* MISRA 11.4 deviation (misra/deviations.md): semihosting passes addresses as words */
    const uintptr_t a = (uintptr_t)p;
    return (uint32_t)a;
}

static uint32_t hal_pil_open_mode(uint32_t mode)
{
    static const uint8_t tt[3] = { (uint8_t)':', (uint8_t)'t', (uint8_t)'t' };
    uint32_t blk[3] = { 0U, 0U, 0U };
    blk[0] = hal_pil_addr(tt);
    blk[1] = mode;
    blk[2] = (uint32_t)sizeof(tt);
    return pil_semihost_call(PIL_SYS_OPEN, hal_pil_block(blk));
}

bool hal_pil_open(void)
{
    s_fd_in = hal_pil_open_mode(PIL_OPEN_R);
    s_fd_out = hal_pil_open_mode(PIL_OPEN_W);
    return (s_fd_in != UINT32_MAX) && (s_fd_out != UINT32_MAX);
}

bool hal_pil_read(uint8_t *buf, uint32_t n)
{
    uint32_t got = 0U;
    uint32_t tries = 0U;
    while ((got < n) && (tries < PIL_READ_TRIES)) {
        uint32_t blk[3] = { 0U, 0U, 0U };
        uint32_t left = 0U;
        blk[0] = s_fd_in;
        blk[1] = hal_pil_addr(&buf[got]);
        blk[2] = n - got;
        left = pil_semihost_call(PIL_SYS_READ, hal_pil_block(blk));
        if ((left > (n - got)) || (left == (n - got))) {
            tries = PIL_READ_TRIES; /* error or end of file */
        } else {
            got = n - left;
            tries++;
        }
    }
    return got == n;
}

bool hal_pil_write(const uint8_t *buf, uint32_t n)
{
    uint32_t blk[3] = { 0U, 0U, 0U };
    blk[0] = s_fd_out;
    blk[1] = hal_pil_addr(buf);
    blk[2] = n;
    return pil_semihost_call(PIL_SYS_WRITE, hal_pil_block(blk)) == 0U;
}

void hal_pil_exit(bool ok)
{
    /* AArch32 semihosting: r1 holds the reason code itself */
    (void)pil_semihost_call(PIL_SYS_EXIT, ok ? PIL_EXIT_OK : PIL_EXIT_FAIL);
}

void hal_pil_set_inputs(uint16_t counts, bool adc_fail, bool overrun)
{
    s_adc = counts;
    s_adc_fail = adc_fail;
    s_overrun = overrun;
}

uint16_t hal_pil_dac(void)
{
    return s_dac;
}

bool hal_pil_valve_enabled(void)
{
    return s_valve_enable;
}

bool hal_pil_tick(void)
{
    bool called = false;
    if (s_tick_fn != NULL) {
        s_tick_fn();
        called = true;
    }
    return called;
}

void hal_init(void)
{
    s_dac = 0U;
    s_valve_enable = false;
}

bool hal_adc_read(uint16_t *counts)
{
    bool ok = false;
    if (counts != NULL) {
        if (s_adc_fail) {
            *counts = 0U;
        } else {
            *counts = s_adc;
            ok = true;
        }
    }
    return ok;
}

void hal_dac_write(uint16_t counts)
{
    s_dac = counts;
}

bool hal_telemetry_write(const uint8_t *frame, uint32_t n)
{
    uint32_t i = 0U;
    const bool ok = (frame != NULL) && (n == TELEMETRY_FRAME_SIZE);
    for (i = 0U; ok && (i < TELEMETRY_FRAME_SIZE); ++i) {
        s_frame[i] = frame[i]; /* the reply of this period carries it (main_pil.c) */
    }
    return ok;
}

const uint8_t *hal_pil_telemetry(void)
{
    return s_frame;
}

void hal_valve_enable(bool enable)
{
    s_valve_enable = enable;
}

uint32_t hal_cycles_now(void)
{
    return 0U; /* frozen, as the host port's default: the budget check never fires by itself */
}

uint32_t hal_cycles_per_second(void)
{
    return BOARD_CORE_CLOCK_HZ; /* the clock of the board the image stands in for */
}

bool hal_tick_overrun_pending(void)
{
    return s_overrun;
}

void hal_timer_start(uint32_t sample_rate_hz, hal_tick_fn_t fn)
{
    s_tick_fn = ((sample_rate_hz != 0U) && (fn != NULL)) ? fn : NULL;
}

/* Symbol the shared startup (ports/cortex_m/startup_cortex_m.c) refers to. The handler the
   board's vector table names for the sample timer is in pil_stm32f405.c (Cortex-M4F image) or
   ports/pil_m0/pil_stm32g071.c (Cortex-M0 image). */
void port_emergency_vent(void)
{
    s_dac = 0U;
}

/* hal_irq_save_disable, hal_irq_restore, hal_irq_enable, hal_irq_disable and hal_idle come
   from ports/cortex_m/cortex_m_cpu.S (real PRIMASK on the emulated core). */
