/**
 * @file stm32g071_core.h
 * @brief Functions of the STM32G071 port that other translation units call or define: the
 *        register accessors, the barrier, the emergency vent and the TIM3 handler.
 */
#ifndef STM32G071_CORE_H
#define STM32G071_CORE_H

#include <stdint.h>

/**
 * @brief Read a 32-bit memory-mapped register.
 * @param addr register address (one of the macros of stm32g071_regs.h).
 * @return value.
 */
uint32_t stm32_reg_read(uint32_t addr);

/**
 * @brief Write a 32-bit memory-mapped register.
 * @param addr register address.
 * @param value value.
 */
void stm32_reg_write(uint32_t addr, uint32_t value);

/**
 * @brief Read-modify-write: reg = (reg & ~clear) | set.
 * @param addr  register address.
 * @param clear bits to clear.
 * @param set   bits to set (after clearing).
 */
void stm32_reg_modify(uint32_t addr, uint32_t clear, uint32_t set);

/** @brief Data and instruction synchronisation barrier (DSB; ISB), in hal_stm32g071_cpu.S. */
void stm32_barrier(void);

/** @brief Put the valve in the vented state directly (DAC 0); used by fault handlers. */
void hal_stm32g071_emergency_vent(void);

/** @brief TIM3 update interrupt handler (vector table entry, IRQ 16). */
void TIM3_IRQHandler(void);

#endif /* STM32G071_CORE_H */
