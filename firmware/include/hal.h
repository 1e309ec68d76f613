/**
 * @file hal.h
 * @brief Hardware abstraction: the only interface through which firmware touches hardware.
 *
 * One implementation per port in firmware/ports/<name>/ (host: plain variables for tests and
 * the host simulator; stm32f405: register-level). No function here blocks for an unbounded
 * time.
 */
#ifndef HAL_H
#define HAL_H

#include <stdbool.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/** Sample-tick callback, called from the sample-timer interrupt (or hal_host_tick()). */
typedef void (*hal_tick_fn_t)(void);

/* MISRA 8.7 deviation (advisory): the functions below are this module's public API, called from
   translation units outside the analysed set (application, tests, host simulator). */
/**
 * @brief Initialise clocks and peripherals used by the firmware (ADC, DAC, valve-enable GPIO,
 *        cycle counter). The valve-enable output starts de-asserted and the DAC at 0 counts.
 *        Interrupts are left as they are.
 */
void hal_init(void);

/**
 * @brief Start one single conversion of the position ADC and return the result.
 * @param[out] counts result, left-aligned to 16 bits on ports whose ADC has fewer bits
 *                    (0 written on failure); NULL returns false.
 * @return true on success; false on conversion timeout (bounded wait) or NULL argument.
 */
bool hal_adc_read(uint16_t *counts);

/**
 * @brief Write the valve DAC (takes effect immediately, no trigger).
 * @param[in] counts DAC code; bits above the DAC resolution (12 on stm32f405) are discarded.
 */
void hal_dac_write(uint16_t counts);

/**
 * @brief Drive the valve-enable output.
 * @param[in] enable true = valve powered/enabled.
 */
void hal_valve_enable(bool enable);

/**
 * @brief Hand one telemetry frame (telemetry.h) to the link to the host, without waiting: on the
 *        boards a UART transfer by DMA, in PIL the reply frame, on the host a copy. A frame that
 *        finds the previous one still in flight is dropped (the caller counts it).
 * @param[in] frame the frame (not NULL), copied before return.
 * @param[in] n     its length, TELEMETRY_FRAME_SIZE.
 * @return true if taken, false if dropped.
 */
bool hal_telemetry_write(const uint8_t *frame, uint32_t n);

/**
 * @brief Free-running cycle counter (wraps modulo 2^32; differences are valid across one
 *        wrap). On stm32f405 this is DWT_CYCCNT at the core clock (see hal_cycles_per_second()).
 * @return current count.
 */
uint32_t hal_cycles_now(void);

/**
 * @brief Rate of hal_cycles_now().
 * @return cycles per second.
 */
uint32_t hal_cycles_per_second(void);

/**
 * @brief Tell whether the next sample tick has already occurred while the current step is
 *        still running (i.e. the step overran its period).
 * @return true on overrun.
 */
bool hal_tick_overrun_pending(void);

/**
 * @brief Start the periodic sample timer; fn is then called once per period from the timer
 *        interrupt. Calling again reconfigures the timer.
 * @param[in] sample_rate_hz sample rate, Hz, > 0 (0 or NULL fn stops the timer).
 * @param[in] fn             callback.
 */
void hal_timer_start(uint32_t sample_rate_hz, hal_tick_fn_t fn);

/**
 * @brief Disable interrupts and return the previous interrupt mask state.
 * @return state to pass to hal_irq_restore().
 */
uint32_t hal_irq_save_disable(void);

/**
 * @brief Restore the interrupt mask state returned by hal_irq_save_disable().
 * @param[in] state saved state.
 */
void hal_irq_restore(uint32_t state);

/** @brief Enable interrupts globally. */
void hal_irq_enable(void);

/** @brief Disable interrupts globally. */
void hal_irq_disable(void);

/** @brief Wait for the next interrupt (low-power idle in the main loop; returns at once on host). */
void hal_idle(void);

#ifdef __cplusplus
}
#endif

#endif /* HAL_H */
