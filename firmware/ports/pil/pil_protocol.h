/**
 * @file pil_protocol.h
 * @brief Processor-in-the-loop wire protocol (shared by the pil port and host_sim/pil.py).
 *
 * Transport: ARM semihosting on the emulated core (qemu-system-arm -semihosting): the target
 * opens ":tt" for reading (the emulator's stdin) and for writing (its stdout) and exchanges
 * fixed-size little-endian binary frames with SYS_READ / SYS_WRITE. SYS_READ blocks the core
 * until the host has sent a whole frame, so the target runs in lock step with the host plant.
 *
 * Target -> host, once after reset: hello frame (PIL_HELLO_SIZE bytes)
 *   [0..3]  "EPIL"          magic
 *   [4]     PIL_VERSION
 *   [5]     fault injection compiled in (1) or not (0)
 *   [6..7]  PIL_REPLY_SIZE
 *   [8..11] sample rate, Hz (BOARD_SAMPLE_RATE_HZ)
 *   [12..15] control_task_init() status (0 = OK)
 * Host -> target, one per control period: command frame (PIL_CMD_SIZE bytes)
 *   [0] PIL_CMD_MAGIC  [1] command (PIL_CMD_*)  [2] flags (PIL_FLAG_*)  [3] 0
 *   [4..5] ADC counts  [6..7] sequence number (echoed)
 * Target -> host, one per PIL_CMD_STEP: reply frame (PIL_REPLY_SIZE bytes)
 *   [0] PIL_REPLY_MAGIC  [1] 's' (stepped) or 'e' (bad frame)  [2..3] sequence echo
 *   [4..5] DAC counts written  [6] valve enable  [7] 0
 *   [8..11] latched CONTROL_FAULT_* bits  [12..15] controller output u (float32 bits)
 *   [16..33] the period's telemetry frame (telemetry.h), as a board's UART sends it
 */
#ifndef PIL_PROTOCOL_H
#define PIL_PROTOCOL_H

#define PIL_VERSION      (2U)
#define PIL_HELLO_SIZE   (16U)
#define PIL_CMD_SIZE     (8U)
#define PIL_REPLY_SIZE   (34U)
#define PIL_TELEMETRY_AT (16U) /**< offset of the telemetry frame in the reply */
#define PIL_CMD_MAGIC    (0xA5U)
#define PIL_REPLY_MAGIC  (0x5AU)

#define PIL_CMD_STEP     (0x53U) /**< 'S': one control period */
#define PIL_CMD_EXIT     (0x58U) /**< 'X': stop the emulator (SYS_EXIT, status 0) */
#define PIL_CMD_HANG     (0x48U) /**< 'H': stop answering (fault-injection builds; tests the host's timeout;
                                          an image without FW_FAULT_INJECTION answers 'e') */

#define PIL_FLAG_ADC_FAIL   (0x01U) /**< hal_adc_read() fails in this period */
#define PIL_FLAG_OVERRUN    (0x02U) /**< hal_tick_overrun_pending() is true in this period */
#define PIL_FLAG_INJECT_NAN (0x04U) /**< control_task_inject_nan() before the step (fault-injection builds;
                                          an image without FW_FAULT_INJECTION answers 'e', no step) */
#define PIL_FLAG_CLEAR      (0x08U) /**< control_task_fault_clear() before the step */

#endif /* PIL_PROTOCOL_H */
