/**
 * @file hal_host.h
 * @brief Host port of hal.h: the hardware is plain C variables that tests and the host
 *        simulator set and read back. Not thread-safe (single-threaded use).
 */
#ifndef HAL_HOST_H
#define HAL_HOST_H

#include <stdbool.h>
#include <stdint.h>

#include "hal.h"
#include "telemetry.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Cycle rate reported by hal_cycles_per_second() on the host. */
#define HAL_HOST_CYCLES_PER_SECOND (168000000UL)

/* MISRA 8.7 deviation (advisory): the functions below are this module's public API, called from
   translation units outside the analysed set (application, tests, host simulator). */
/** @brief Reset every simulated peripheral to its power-on value (ADC 0, DAC 0, disabled,
 *         cycles 0 with step 0, no overrun, no ADC failure, interrupts enabled, no timer). */
void hal_host_reset(void);

/** @brief Set the value the next hal_adc_read() returns. @param[in] counts raw counts. */
void hal_host_set_adc(uint16_t counts);

/** @brief Make hal_adc_read() fail (return false) while fail is true. @param[in] fail flag. */
void hal_host_set_adc_fail(bool fail);

/** @brief The last frame hal_telemetry_write() took (TELEMETRY_FRAME_SIZE bytes). @return frame. */
const uint8_t *hal_host_get_telemetry(void);

/** @brief Number of frames hal_telemetry_write() took since reset. @return count. */
uint32_t hal_host_get_telemetry_frames(void);

/** @brief Make hal_telemetry_write() drop frames (a link still busy) or take them again. @param busy flag. */
void hal_host_set_telemetry_busy(bool busy);

/** @brief Last value passed to hal_dac_write(). @return counts. */
uint16_t hal_host_get_dac(void);

/** @brief Number of hal_dac_write() calls since reset. @return count. */
uint32_t hal_host_get_dac_writes(void);

/** @brief Last state passed to hal_valve_enable(). @return true when enabled. */
bool hal_host_get_valve_enable(void);

/** @brief Set the cycle counter. @param[in] cycles new value. */
void hal_host_set_cycles(uint32_t cycles);

/** @brief Amount the cycle counter advances after every hal_cycles_now() call, to emulate
 *         execution time (0 = frozen). @param[in] step cycles per read. */
void hal_host_set_cycle_step(uint32_t step);

/** @brief Value returned by hal_tick_overrun_pending(). @param[in] pending flag. */
void hal_host_set_tick_overrun(bool pending);

/** @brief Tell whether interrupts are enabled in the simulated mask. @return flag. */
bool hal_host_irq_enabled(void);

/** @brief Rate given to the last hal_timer_start(). @return Hz (0 = stopped). */
uint32_t hal_host_timer_rate(void);

/** @brief Simulate one sample-timer interrupt: calls the registered callback if the timer is
 *         running and interrupts are enabled. @return true when the callback was called. */
bool hal_host_tick(void);

#ifdef __cplusplus
}
#endif

#endif /* HAL_HOST_H */
