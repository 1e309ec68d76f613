/**
 * @file stm32f405_core.h
 * @brief Functions of the STM32F405 port that other translation units call or define: the
 *        register accessors, the barrier, the emergency vent and the TIM2 handler. Split from
 *        stm32f405_regs.h (which includes it) so that the PIL port, which defines these symbols
 *        for the shared startup file but uses none of the register macros, can declare them
 *        without pulling the register map in (MISRA C:2012 rules 8.4 and 2.5).
 */
#ifndef STM32F405_CORE_H
#define STM32F405_CORE_H

#include <stdint.h>

/**
 * @brief Read a 32-bit memory-mapped register.
 * @param addr register address (one of the macros above).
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

/** @brief Data and instruction synchronisation barrier (DSB; ISB), in hal_stm32f405_cpu.S. */
void stm32_barrier(void);

/** @brief Put the valve in the vented state directly (DAC 0); used by fault handlers. */
void hal_stm32f405_emergency_vent(void);

/** @brief TIM2 update interrupt handler (vector table entry). */
void TIM2_IRQHandler(void);

#endif /* STM32F405_CORE_H */
