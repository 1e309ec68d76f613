/* Cortex-M core instructions that C cannot express (kept out of C sources: MISRA Dir 4.3).
   Only instructions common to ARMv6-M (Cortex-M0+) and ARMv7-M (Cortex-M4F), so every Cortex-M
   port assembles this one file with its own -mcpu (STM32F405, STM32G071, PIL).
   Implements from hal.h: hal_irq_save_disable, hal_irq_restore, hal_irq_enable,
   hal_irq_disable, hal_idle; from cortex_m_core.h: cortex_m_barrier. AAPCS: r0 = arg/result. */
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

    .global cortex_m_barrier
    .type   cortex_m_barrier, %function
    .section .text.cortex_m_barrier, "ax", %progbits
cortex_m_barrier:
    dsb
    isb
    bx      lr
    .size   cortex_m_barrier, . - cortex_m_barrier
