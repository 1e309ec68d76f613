/**
 * @file hal_pil.h
 * @brief PIL port of hal.h: the firmware runs on an emulated Cortex-M4F (qemu netduinoplus2,
 *        STM32F405 memory map; port pil) or Cortex-M0 (qemu microbit, nRF51 memory map; port
 *        pil_m0, which shares this HAL and main_pil.c) and its "hardware" is the host plant,
 *        reached through ARM semihosting (see pil_protocol.h). The ADC value, an ADC failure and a pending
 *        overrun come from the host's command frame; the DAC value and the valve enable go
 *        back in the reply. The cycle counter is a software counter frozen at 0 (as on the host
 *        port), so the step is bit-for-bit the host simulation's.
 */
#ifndef HAL_PIL_H
#define HAL_PIL_H

#include <stdbool.h>
#include <stdint.h>

#include "hal.h"
#include "telemetry.h"

#ifdef __cplusplus
extern "C" {
#endif

/* MISRA 8.7 deviation (advisory): port API used by main_pil.c. */
/** @brief Semihosting trap (pil_semihost.S). @param[in] op operation. @param[in] arg address of the
 *         argument block, or the value itself (SYS_EXIT). @return r0. */
uint32_t pil_semihost_call(uint32_t op, uint32_t arg);

/** @brief Open the console for reading and writing. @return true on success. */
bool hal_pil_open(void);
/** @brief Read exactly n bytes from the host. @param[out] buf buffer. @param[in] n size. @return true when all arrived. */
bool hal_pil_read(uint8_t *buf, uint32_t n);
/** @brief Write n bytes to the host. @param[in] buf data. @param[in] n size. @return true on success. */
bool hal_pil_write(const uint8_t *buf, uint32_t n);
/** @brief Stop the emulator with an exit status (SYS_EXIT). @param[in] ok true: status 0. */
void hal_pil_exit(bool ok);
/** @brief Set the inputs of the next step. @param[in] counts ADC counts. @param[in] adc_fail flag. @param[in] overrun flag. */
void hal_pil_set_inputs(uint16_t counts, bool adc_fail, bool overrun);
/** @brief Last DAC value written. @return counts. */
uint16_t hal_pil_dac(void);
/** @brief Valve enable state. @return flag. */
bool hal_pil_valve_enabled(void);
/** @brief Call the registered tick callback once (the sample "interrupt"). @return true if called. */
bool hal_pil_tick(void);

/** @brief The last telemetry frame (telemetry.h) the control task handed over. @return TELEMETRY_FRAME_SIZE bytes. */
const uint8_t *hal_pil_telemetry(void);

#ifdef __cplusplus
}
#endif

#endif /* HAL_PIL_H */
