/**
 * @file cortex_m_core.h
 * @brief What the Cortex-M ports (STM32F405, STM32G071, PIL) share: the register helpers of
 *        hal_cortex_m.h, the barrier of cortex_m_cpu.S, the shared startup
 *        (startup_cortex_m.c) and the hooks each port defines for it. Each port's
 *        <port>_core.h includes this header (by a path relative to the port folder, so the
 *        port's own include path suffices, also for `esostc misra`) and adds its
 *        board-specific declarations.
 */
#ifndef CORTEX_M_CORE_H
#define CORTEX_M_CORE_H

#include <stdint.h>

#include "hal_cortex_m.h" /* stm32_reg_*(), stm32_wait_bits(), cortex_m_nvic_enable() */

/** @brief Data and instruction synchronisation barrier (DSB; ISB), in cortex_m_cpu.S. */
void cortex_m_barrier(void);

/* ---- startup (startup_cortex_m.c): the port's vector table points at these ---- */

/** @brief Reset entry: port early init, copy .data, zero .bss, port late init, main(). */
void Reset_Handler(void);

/** @brief Handler of every unused exception and interrupt: vents the valve, then stops. */
void startup_default_handler(void);

/* ---- defined by each port, called by the shared startup ---- */

/** @brief First thing after reset, before .data and .bss exist (must not use static data):
 *         e.g. the FPU enable of a Cortex-M4F. */
void startup_port_early_init(void);

/** @brief After .data and .bss are initialised, just before main(). */
void startup_port_late_init(void);

/** @brief Put the valve in the vented state directly (DAC 0); used by the fault handler. */
void port_emergency_vent(void);

#endif /* CORTEX_M_CORE_H */
