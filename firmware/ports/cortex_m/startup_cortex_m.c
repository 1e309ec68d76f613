/**
 * @file startup_cortex_m.c
 * @brief Reset handler and default handler shared by the Cortex-M ports (STM32F405,
 *        STM32G071, PIL); each port keeps its vector table and the two init hooks.
 *
 * Reset: startup_port_early_init() (the STM32F405 enables the FPU there before any float
 * instruction; the Cortex-M0+ has no FPU), copy .data from flash, zero .bss,
 * startup_port_late_init(), call main(). Unused interrupts and faults vent the valve (DAC 0)
 * and stop in a loop (the watchdog, when added, then resets the part).
 * Linker symbols (the port's .ld): fw_sidata, fw_sdata, fw_edata, fw_sbss, fw_ebss (fw_estack
 * is used by the port's vector table).
 */
#include <stdint.h>

#include "cortex_m_core.h"

/* MISRA 8.11 deviation (advisory), five lines: linker symbols, their size is not known in C */
extern uint32_t fw_sidata[]; /* MISRA 8.11 deviation (misra/deviations.md) */
extern uint32_t fw_sdata[];  /* MISRA 8.11 deviation (misra/deviations.md) */
extern uint32_t fw_edata[];  /* MISRA 8.11 deviation (misra/deviations.md) */
extern uint32_t fw_sbss[];   /* MISRA 8.11 deviation (misra/deviations.md) */
extern uint32_t fw_ebss[];   /* MISRA 8.11 deviation (misra/deviations.md) */

extern int main(void);

/** Number of 32-bit words between two linker symbols (end >= start, both word aligned). */
static uint32_t startup_words(const uint32_t *start, const uint32_t *end)
{
    /* MISRA 11.4 deviation: linker-defined section bounds are compared as addresses */
    /* MISRA 11.4 deviation (misra/deviations.md) */
    const uintptr_t s = (uintptr_t)start;
    /* MISRA 11.4 deviation (misra/deviations.md) */
    const uintptr_t e = (uintptr_t)end;
    uint32_t n = 0U;
    if (e > s) {
        n = (uint32_t)((e - s) / 4U);
    }
    return n;
}

void Reset_Handler(void)
{
    const uint32_t data_words = startup_words(fw_sdata, fw_edata);
    const uint32_t bss_words = startup_words(fw_sbss, fw_ebss);
    uint32_t i = 0U;

    startup_port_early_init();

    for (i = 0U; i < data_words; i++) {
        fw_sdata[i] = fw_sidata[i];
    }
    for (i = 0U; i < bss_words; i++) {
        fw_sbss[i] = 0U;
    }
    startup_port_late_init();
    (void)main();
    startup_default_handler();
}

void startup_default_handler(void)
{
    port_emergency_vent();
    /* deliberate endless loop: a fault stops the firmware with the valve vented */
    for (;;) {
    }
}
