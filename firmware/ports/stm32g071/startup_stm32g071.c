/**
 * @file startup_stm32g071.c
 * @brief Reset handler and vector table for the STM32G071 (Cortex-M0+, ARMv6-M).
 *
 * Reset: copy .data from flash, zero .bss, call main(). There is no FPU to enable (the
 * Cortex-M0+ has none; every float operation of the firmware modules is a soft-float library
 * call). Unused interrupts and faults vent the valve (DAC 0) and stop in a loop.
 * Vector table: initial SP, 15 system exceptions (ARMv6-M: Reset, NMI, HardFault, SVCall,
 * PendSV, SysTick; the others reserved), 32 IRQs (RM0444 "Vector table" of the STM32G071).
 * Linker symbols (stm32g071.ld): fw_estack, fw_sidata, fw_sdata, fw_edata, fw_sbss, fw_ebss.
 */
#include <stddef.h>
#include <stdint.h>

#include "stm32g071_regs.h"

/** Number of vector table entries after the initial stack pointer: 15 system + 32 IRQs. */
#define STARTUP_VECTOR_COUNT (47U)

typedef void (*startup_vector_t)(void);

/** Vector table layout: initial SP followed by the exception/interrupt handlers. */
typedef struct {
    uint32_t        *initial_sp;                   /* cppcheck unusedStructMember deviation (misra/deviations.md): read by the core */
    startup_vector_t vectors[STARTUP_VECTOR_COUNT]; /* cppcheck unusedStructMember deviation (misra/deviations.md): read by the core */
} startup_table_t;

/* MISRA 8.11 deviation (advisory), six lines: linker symbols, their size is not known in C */
extern uint32_t fw_estack[]; /* MISRA 8.11 deviation (misra/deviations.md) */
extern uint32_t fw_sidata[]; /* MISRA 8.11 deviation (misra/deviations.md) */
extern uint32_t fw_sdata[];  /* MISRA 8.11 deviation (misra/deviations.md) */
extern uint32_t fw_edata[];  /* MISRA 8.11 deviation (misra/deviations.md) */
extern uint32_t fw_sbss[];   /* MISRA 8.11 deviation (misra/deviations.md) */
extern uint32_t fw_ebss[];   /* MISRA 8.11 deviation (misra/deviations.md) */

extern int main(void);

void Reset_Handler(void);
void startup_default_handler(void);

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

    for (i = 0U; i < data_words; i++) {
        fw_sdata[i] = fw_sidata[i];
    }
    for (i = 0U; i < bss_words; i++) {
        fw_sbss[i] = 0U;
    }
    stm32_barrier();
    (void)main();
    startup_default_handler();
}

void startup_default_handler(void)
{
    hal_stm32g071_emergency_vent();
    /* deliberate endless loop: a fault stops the firmware with the valve vented */
    for (;;) {
    }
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
        NULL, NULL, NULL, NULL,  /* reserved (no MemManage/BusFault/UsageFault on ARMv6-M) */
        NULL, NULL, NULL,        /* reserved */
        startup_default_handler, /* SVCall */
        NULL, NULL,              /* reserved */
        startup_default_handler, /* PendSV */
        startup_default_handler, /* SysTick */
        startup_default_handler, /* IRQ 0: WWDG */
        startup_default_handler, /* IRQ 1: PVD */
        startup_default_handler, /* IRQ 2: RTC_TAMP */
        startup_default_handler, /* IRQ 3: FLASH */
        startup_default_handler, /* IRQ 4: RCC */
        startup_default_handler, /* IRQ 5: EXTI0_1 */
        startup_default_handler, /* IRQ 6: EXTI2_3 */
        startup_default_handler, /* IRQ 7: EXTI4_15 */
        startup_default_handler, /* IRQ 8: UCPD1_2 */
        startup_default_handler, /* IRQ 9: DMA1_Channel1 */
        startup_default_handler, /* IRQ 10: DMA1_Channel2_3 */
        startup_default_handler, /* IRQ 11: DMA1_Ch4_7_DMAMUX */
        startup_default_handler, /* IRQ 12: ADC_COMP */
        startup_default_handler, /* IRQ 13: TIM1_BRK_UP_TRG_COM */
        startup_default_handler, /* IRQ 14: TIM1_CC */
        startup_default_handler, /* IRQ 15: TIM2 */
        TIM3_IRQHandler,         /* IRQ 16: TIM3 */
        startup_default_handler, /* IRQ 17: TIM6_DAC_LPTIM1 */
        startup_default_handler, /* IRQ 18: TIM7_LPTIM2 */
        startup_default_handler, /* IRQ 19: TIM14 */
        startup_default_handler, /* IRQ 20: TIM15 */
        startup_default_handler, /* IRQ 21: TIM16 */
        startup_default_handler, /* IRQ 22: TIM17 */
        startup_default_handler, /* IRQ 23: I2C1 */
        startup_default_handler, /* IRQ 24: I2C2 */
        startup_default_handler, /* IRQ 25: SPI1 */
        startup_default_handler, /* IRQ 26: SPI2 */
        startup_default_handler, /* IRQ 27: USART1 */
        startup_default_handler, /* IRQ 28: USART2 */
        startup_default_handler, /* IRQ 29: USART3_4_LPUART1 */
        startup_default_handler, /* IRQ 30: CEC */
        startup_default_handler, /* IRQ 31: AES_RNG */
    }
};
