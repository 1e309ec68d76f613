/* Cortex-M0+ (ARMv6-M) core instructions that C cannot express (kept out of C sources: MISRA Dir 4.3).
   Implements from hal.h: hal_irq_save_disable, hal_irq_restore, hal_irq_enable,
   hal_irq_disable, hal_idle; from stm32g071_core.h: stm32_barrier. AAPCS: r0 = arg/result. */
    .syntax unified
    .thumb
    .text

    .global hal_irq_save_disable
    .type   hal_irq_save_disable, %function
    .section .text.hal_irq_save_disable, "ax", %progbits
hal_irq_save_disable:       /* uint32_t hal_irq_save_disable(void): old PRIMASK, then mask */
    mrs     r0, primask
    cpsid   i
    bx      lr
    .size   hal_irq_save_disable, . - hal_irq_save_disable

    .global hal_irq_restore
    .type   hal_irq_restore, %function
    .section .text.hal_irq_restore, "ax", %progbits
hal_irq_restore:            /* void hal_irq_restore(uint32_t state) */
    msr     primask, r0
    bx      lr
    .size   hal_irq_restore, . - hal_irq_restore

    .global hal_irq_enable
    .type   hal_irq_enable, %function
    .section .text.hal_irq_enable, "ax", %progbits
hal_irq_enable:
    cpsie   i
    bx      lr
    .size   hal_irq_enable, . - hal_irq_enable

    .global hal_irq_disable
    .type   hal_irq_disable, %function
    .section .text.hal_irq_disable, "ax", %progbits
hal_irq_disable:
    cpsid   i
    bx      lr
    .size   hal_irq_disable, . - hal_irq_disable

    .global hal_idle
    .type   hal_idle, %function
    .section .text.hal_idle, "ax", %progbits
hal_idle:
    dsb
    wfi
    bx      lr
    .size   hal_idle, . - hal_idle

    .global stm32_barrier
    .type   stm32_barrier, %function
    .section .text.stm32_barrier, "ax", %progbits
stm32_barrier:
    dsb
    isb
    bx      lr
    .size   stm32_barrier, . - stm32_barrier
