/**
 * @file telemetry.h
 * @brief Telemetry frame: what the firmware streams to the host once per control period, the
 *        columns of an esostc bench log (t, u, y, r) as the raw values the step used.
 *
 * Frame (TELEMETRY_FRAME_SIZE bytes, little-endian):
 *   [0..1]   TELEMETRY_SYNC_0, TELEMETRY_SYNC_1
 *   [2..3]   sequence: the step's cycle count modulo 2^16 (t = sequence * dt, unwrapped by the host)
 *   [4..5]   ADC counts of the position reading (y = the board's calibration of them)
 *   [6..7]   DAC counts written to the valve (u = the board's calibration of them; 0 = vent)
 *   [8..11]  reference r, m (float32 bits; the program's in a reference experiment)
 *   [12..13] latched CONTROL_FAULT_* bits (all fit in 16 bits)
 *   [14]     experiment phase (experiment_phase_t, bits 0..1) | 0x40 when the valve follows a
 *            program (the controller rests: r is not followed) | 0x80 when the valve is enabled
 *   [15]     0 (reserved)
 *   [16..17] CRC-16/CCITT-FALSE (polynomial 0x1021, initial 0xFFFF) over [0..15]
 * On the boards it leaves by UART (ports: one DMA transfer per period); in PIL it rides in the
 * reply frame (pil_protocol.h); host_sim/firmware/telemetry.py decodes a byte stream of frames
 * into a bench log.
 */
#ifndef TELEMETRY_H
#define TELEMETRY_H

#include <stdbool.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define TELEMETRY_FRAME_SIZE (18U)
#define TELEMETRY_SYNC_0     (0xE5U)
#define TELEMETRY_SYNC_1     (0x7EU)
#define TELEMETRY_VALVE_ON   (0x80U) /**< byte 14: the valve is enabled */
#define TELEMETRY_OPEN_LOOP  (0x40U) /**< byte 14: the valve follows a program */
#define TELEMETRY_PHASE_MASK (0x03U) /**< byte 14: the experiment phase */

/** The values of one frame. */
typedef struct {
    uint16_t sequence;   /**< cycle count modulo 2^16 */
    uint16_t adc_counts; /**< position reading */
    uint16_t dac_counts; /**< valve command written */
    float    r_m;        /**< reference, m */
    uint16_t faults;     /**< latched fault bits */
    uint8_t  phase;      /**< experiment_phase_t */
    bool     open_loop;  /**< the valve follows a program */
    bool     valve_on;   /**< valve enabled */
} telemetry_values_t;

/* MISRA 8.7 deviation (advisory): public API, called from translation units outside the analysed set. */
/**
 * @brief CRC-16/CCITT-FALSE of n bytes (bounded: one pass).
 * @param[in] data bytes (not NULL when n > 0).
 * @param[in] n    count.
 * @return the CRC.
 */
uint16_t telemetry_crc16(const uint8_t *data, uint32_t n);

/**
 * @brief Encode one frame.
 * @param[in]  v     values (not NULL).
 * @param[out] frame TELEMETRY_FRAME_SIZE bytes (not NULL).
 */
void telemetry_encode(const telemetry_values_t *v, uint8_t frame[TELEMETRY_FRAME_SIZE]);

#ifdef __cplusplus
}
#endif

#endif /* TELEMETRY_H */
