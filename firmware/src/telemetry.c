/**
 * @file telemetry.c
 * @brief Telemetry frame, see telemetry.h.
 */
#include "telemetry.h"

#include <stddef.h>

#define TELEMETRY_CRC_INIT (0xFFFFU)
#define TELEMETRY_CRC_AT   (16U)

/* CRC-16/CCITT-FALSE a nibble at a time: 32 table steps per frame instead of 128 bit steps
   (the frame is encoded inside the control interrupt; the soft-float M0+ has few cycles to spare) */
static uint16_t telemetry_crc_step(uint16_t crc, uint8_t nibble)
{
    static const uint16_t table[16] = {
        0x0000U, 0x1021U, 0x2042U, 0x3063U, 0x4084U, 0x50A5U, 0x60C6U, 0x70E7U,
        0x8108U, 0x9129U, 0xA14AU, 0xB16BU, 0xC18CU, 0xD1ADU, 0xE1CEU, 0xF1EFU
    };
    const uint8_t idx = (uint8_t)((uint8_t)(crc >> 12U) ^ (uint8_t)(nibble & 0x0FU));
    return (uint16_t)((uint16_t)(crc << 4U) ^ table[idx]);
}

uint16_t telemetry_crc16(const uint8_t *data, uint32_t n)
{
    uint16_t crc = (uint16_t)TELEMETRY_CRC_INIT;
    if (data != NULL) {
        uint32_t i = 0U;
        for (i = 0U; i < n; ++i) {
            crc = telemetry_crc_step(crc, (uint8_t)(data[i] >> 4U));
            crc = telemetry_crc_step(crc, data[i]);
        }
    }
    return crc;
}

static void telemetry_put_u16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)(v & 0xFFU);
    p[1] = (uint8_t)(v >> 8U);
}

void telemetry_encode(const telemetry_values_t *v, uint8_t frame[TELEMETRY_FRAME_SIZE])
{
    if ((v != NULL) && (frame != NULL)) {
        /* the float's bytes in memory order: little-endian on every target (Cortex-M, x86-64) and as
           the frame wants them; MISRA 11.3 permits the view as character bytes */
        const uint8_t *r_bytes = (const uint8_t *)&v->r_m;
        uint32_t i = 0U;
        uint16_t crc = 0U;
        frame[0] = (uint8_t)TELEMETRY_SYNC_0;
        frame[1] = (uint8_t)TELEMETRY_SYNC_1;
        telemetry_put_u16(&frame[2], v->sequence);
        telemetry_put_u16(&frame[4], v->adc_counts);
        telemetry_put_u16(&frame[6], v->dac_counts);
        for (i = 0U; i < 4U; ++i) {
            frame[8U + i] = r_bytes[i];
        }
        telemetry_put_u16(&frame[12], v->faults);
        frame[14] = (uint8_t)((uint8_t)(v->phase & (uint8_t)TELEMETRY_PHASE_MASK) |
                              (v->open_loop ? (uint8_t)TELEMETRY_OPEN_LOOP : 0U) |
                              (v->valve_on ? (uint8_t)TELEMETRY_VALVE_ON : 0U));
        frame[15] = 0U;
        crc = telemetry_crc16(frame, TELEMETRY_CRC_AT);
        telemetry_put_u16(&frame[TELEMETRY_CRC_AT], crc);
    }
}
