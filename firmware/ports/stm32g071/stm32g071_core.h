/**
 * @file stm32g071_core.h
 * @brief Board-specific functions of the STM32G071 port that other translation units call or
 *        define: the TIM3 handler. The register accessors, the barrier, the startup and its
 *        hooks (including the emergency vent) are the Cortex-M ones of
 *        ports/cortex_m/cortex_m_core.h, included here.
 */
#ifndef STM32G071_CORE_H
#define STM32G071_CORE_H

#include "../cortex_m/cortex_m_core.h"

/** @brief TIM3 update interrupt handler (vector table entry, IRQ 16). */
void TIM3_IRQHandler(void);

#endif /* STM32G071_CORE_H */
