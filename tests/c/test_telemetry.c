/**
 * @file test_telemetry.c
 * @brief Unit tests of the telemetry frame: the CRC's published check value, the byte layout.
 */
#include "test_util.h"

#include <string.h>

#include "telemetry.h"

static void test_crc_check_value(void **state)
{
    (void)state;
    /* CRC-16/CCITT-FALSE of "123456789" is 0x29B1 (the catalogue's check value) */
    static const uint8_t digits[9] = { 0x31U, 0x32U, 0x33U, 0x34U, 0x35U, 0x36U, 0x37U, 0x38U, 0x39U };
    assert_int_equal(telemetry_crc16(digits, 9U), 0x29B1U);
    assert_int_equal(telemetry_crc16(digits, 0U), 0xFFFFU);
    assert_int_equal(telemetry_crc16(NULL, 4U), 0xFFFFU);
}

static void test_layout(void **state)
{
    (void)state;
    const telemetry_values_t v = { 0xBEEFU, 0x1234U, 0x0FEDU, 0.015f, 0x0180U, 1U, false, true };
    uint8_t f[TELEMETRY_FRAME_SIZE];
    uint32_t bits = 0U;
    uint16_t crc = 0U;
    (void)memset(f, 0xAA, sizeof f);
    telemetry_encode(&v, f);
    assert_int_equal(f[0], 0xE5U);
    assert_int_equal(f[1], 0x7EU);
    assert_int_equal(f[2] | (f[3] << 8), 0xBEEF);
    assert_int_equal(f[4] | (f[5] << 8), 0x1234);
    assert_int_equal(f[6] | (f[7] << 8), 0x0FED);
    (void)memcpy(&bits, &v.r_m, sizeof bits);
    assert_int_equal((uint32_t)f[8] | ((uint32_t)f[9] << 8) | ((uint32_t)f[10] << 16) | ((uint32_t)f[11] << 24), bits);
    assert_int_equal(f[12] | (f[13] << 8), 0x0180);
    assert_int_equal(f[14], 0x81U);   /* phase 1, closed loop, valve on */
    {
        const telemetry_values_t w = { 1U, 2U, 3U, 0.0f, 0U, 2U, true, false };
        uint8_t g[TELEMETRY_FRAME_SIZE];
        telemetry_encode(&w, g);
        assert_int_equal(g[14], 0x42U); /* phase 2 (done), open loop, valve off */
    }
    assert_int_equal(f[15], 0U);
    crc = telemetry_crc16(f, 16U);
    assert_int_equal(f[16] | (f[17] << 8), crc);
    /* NULL arguments write nothing */
    (void)memset(f, 0xAA, sizeof f);
    telemetry_encode(NULL, f);
    assert_int_equal(f[0], 0xAAU);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_crc_check_value),
        cmocka_unit_test(test_layout),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
