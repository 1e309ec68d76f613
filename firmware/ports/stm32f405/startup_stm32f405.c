/**
 * @file startup_stm32f405.c
 * @brief Vector table and startup hooks of the STM32F405 (Cortex-M4F); also used by the PIL
 *        image. Reset_Handler and startup_default_handler are the shared ones of
 *        ports/cortex_m/startup_cortex_m.c.
 *
 * Early init: enable the FPU (CPACR CP10/CP11 full access) before any float instruction (and
 * before .data/.bss are initialised). Linker symbol (stm32f405.ld): fw_estack.
 */
#include <stddef.h>
#include <stdint.h>

#include "stm32f405_regs.h"

/** Number of vector table entries after the initial stack pointer: 15 system + 82 IRQs. */
#define STARTUP_VECTOR_COUNT (97U)

typedef void (*startup_vector_t)(void);

/** Vector table layout: initial SP followed by the exception/interrupt handlers. */
typedef struct {
    uint32_t        *initial_sp;                   /* cppcheck unusedStructMember deviation (misra/deviations.md): read by the core */
    startup_vector_t vectors[STARTUP_VECTOR_COUNT]; /* cppcheck unusedStructMember deviation (misra/deviations.md): read by the core */
} startup_table_t;

/* MISRA 8.11 deviation (advisory): linker symbol, its size is not known in C */
extern uint32_t fw_estack[]; /* MISRA 8.11 deviation (misra/deviations.md) */

void startup_port_early_init(void)
{
    stm32_reg_modify(SCB_CPACR, 0U, SCB_CPACR_CP10_CP11_FULL);
    cortex_m_barrier(); /* DSB + ISB so the FPU enable takes effect before any FP instruction */
}

void startup_port_late_init(void)
{
    /* nothing: the FPU is on since startup_port_early_init() */
}

/** The vector table, placed at the start of flash by the linker script (KEEP(.isr_vector)).
    MISRA 1.2 deviation: the section attribute is a compiler extension, needed for placement. */
__attribute__((section(".isr_vector"), used))
static const startup_table_t g_startup_vectors = {
    fw_estack,
    {
        Reset_Handler,           /* reset */
        startup_default_handler, /* NMI */
        startup_default_handler, /* HardFault */
        startup_default_handler, /* MemManage */
        startup_default_handler, /* BusFault */
        startup_default_handler, /* UsageFault */
        NULL, NULL, NULL, NULL,  /* reserved */
        startup_default_handler, /* SVCall */
        startup_default_handler, /* DebugMonitor */
        NULL,                    /* reserved */
        startup_default_handler, /* PendSV */
        startup_default_handler, /* SysTick */
        startup_default_handler, /* IRQ 0 */
        startup_default_handler, /* IRQ 1 */
        startup_default_handler, /* IRQ 2 */
        startup_default_handler, /* IRQ 3 */
        startup_default_handler, /* IRQ 4 */
        startup_default_handler, /* IRQ 5 */
        startup_default_handler, /* IRQ 6 */
        startup_default_handler, /* IRQ 7 */
        startup_default_handler, /* IRQ 8 */
        startup_default_handler, /* IRQ 9 */
        startup_default_handler, /* IRQ 10 */
        startup_default_handler, /* IRQ 11 */
        startup_default_handler, /* IRQ 12 */
        startup_default_handler, /* IRQ 13 */
        startup_default_handler, /* IRQ 14 */
        startup_default_handler, /* IRQ 15 */
        startup_default_handler, /* IRQ 16 */
        startup_default_handler, /* IRQ 17 */
        startup_default_handler, /* IRQ 18 */
        startup_default_handler, /* IRQ 19 */
        startup_default_handler, /* IRQ 20 */
        startup_default_handler, /* IRQ 21 */
        startup_default_handler, /* IRQ 22 */
        startup_default_handler, /* IRQ 23 */
        startup_default_handler, /* IRQ 24 */
        startup_default_handler, /* IRQ 25 */
        startup_default_handler, /* IRQ 26 */
        startup_default_handler, /* IRQ 27 */
        TIM2_IRQHandler, /* IRQ 28 */
        startup_default_handler, /* IRQ 29 */
        startup_default_handler, /* IRQ 30 */
        startup_default_handler, /* IRQ 31 */
        startup_default_handler, /* IRQ 32 */
        startup_default_handler, /* IRQ 33 */
        startup_default_handler, /* IRQ 34 */
        startup_default_handler, /* IRQ 35 */
        startup_default_handler, /* IRQ 36 */
        startup_default_handler, /* IRQ 37 */
        startup_default_handler, /* IRQ 38 */
        startup_default_handler, /* IRQ 39 */
        startup_default_handler, /* IRQ 40 */
        startup_default_handler, /* IRQ 41 */
        startup_default_handler, /* IRQ 42 */
        startup_default_handler, /* IRQ 43 */
        startup_default_handler, /* IRQ 44 */
        startup_default_handler, /* IRQ 45 */
        startup_default_handler, /* IRQ 46 */
        startup_default_handler, /* IRQ 47 */
        startup_default_handler, /* IRQ 48 */
        startup_default_handler, /* IRQ 49 */
        startup_default_handler, /* IRQ 50 */
        startup_default_handler, /* IRQ 51 */
        startup_default_handler, /* IRQ 52 */
        startup_default_handler, /* IRQ 53 */
        startup_default_handler, /* IRQ 54 */
        startup_default_handler, /* IRQ 55 */
        startup_default_handler, /* IRQ 56 */
        startup_default_handler, /* IRQ 57 */
        startup_default_handler, /* IRQ 58 */
        startup_default_handler, /* IRQ 59 */
        startup_default_handler, /* IRQ 60 */
        startup_default_handler, /* IRQ 61 */
        startup_default_handler, /* IRQ 62 */
        startup_default_handler, /* IRQ 63 */
        startup_default_handler, /* IRQ 64 */
        startup_default_handler, /* IRQ 65 */
        startup_default_handler, /* IRQ 66 */
        startup_default_handler, /* IRQ 67 */
        startup_default_handler, /* IRQ 68 */
        startup_default_handler, /* IRQ 69 */
        startup_default_handler, /* IRQ 70 */
        startup_default_handler, /* IRQ 71 */
        startup_default_handler, /* IRQ 72 */
        startup_default_handler, /* IRQ 73 */
        startup_default_handler, /* IRQ 74 */
        startup_default_handler, /* IRQ 75 */
        startup_default_handler, /* IRQ 76 */
        startup_default_handler, /* IRQ 77 */
        startup_default_handler, /* IRQ 78 */
        startup_default_handler, /* IRQ 79 */
        startup_default_handler, /* IRQ 80 */
        startup_default_handler, /* IRQ 81 */
    }
};
