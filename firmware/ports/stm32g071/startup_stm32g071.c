/**
 * @file startup_stm32g071.c
 * @brief Vector table and startup hooks of the STM32G071 (Cortex-M0+, ARMv6-M). Reset_Handler
 *        and startup_default_handler are the shared ones of ports/cortex_m/startup_cortex_m.c.
 *
 * There is no FPU to enable (the Cortex-M0+ has none; every float operation of the firmware
 * modules is a soft-float library call); a barrier follows the .data/.bss initialisation.
 * Vector table: initial SP, 15 system exceptions (ARMv6-M: Reset, NMI, HardFault, SVCall,
 * PendSV, SysTick; the others reserved), 32 IRQs (RM0444 "Vector table" of the STM32G071).
 * Linker symbol (stm32g071.ld): fw_estack.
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

/* MISRA 8.11 deviation (advisory): linker symbol, its size is not known in C */
extern uint32_t fw_estack[]; /* MISRA 8.11 deviation (misra/deviations.md) */

void startup_port_early_init(void)
{
    /* nothing: the Cortex-M0+ has no FPU to enable */
}

void startup_port_late_init(void)
{
    cortex_m_barrier();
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
