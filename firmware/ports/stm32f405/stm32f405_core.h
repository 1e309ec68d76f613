/**
 * @file stm32f405_core.h
 * @brief Board-specific functions of the STM32F405 port that other translation units call or
 *        define: the TIM2 handler. The register accessors, the barrier, the startup and its
 *        hooks (including the emergency vent) are the Cortex-M ones of
 *        ports/cortex_m/cortex_m_core.h, included here. Split from stm32f405_regs.h (which
 *        includes it) so that the PIL port, which defines these symbols for the shared startup
 *        file but uses none of the register macros, can declare them without pulling the
 *        register map in (MISRA C:2012 rules 8.4 and 2.5).
 */
#ifndef STM32F405_CORE_H
#define STM32F405_CORE_H

#include "../cortex_m/cortex_m_core.h"

/** @brief TIM2 update interrupt handler (vector table entry). */
void TIM2_IRQHandler(void);

#endif /* STM32F405_CORE_H */
