/**
 * @file control_task.h
 * @brief Periodic control step: sensor (via HAL) -> trajectory -> generated ESO-STC -> valve
 *        -> HAL output, with fault latching and overrun detection.
 *
 * One control_task_step() per sample period, normally from the sample-timer interrupt:
 *  1. re-entrancy guard: if a step is already running, the nested call latches
 *     CONTROL_FAULT_REENTRY | CONTROL_FAULT_OVERRUN, writes the safe DAC value and returns;
 *  2. cycle counter +1; ADC read; sensor conversion and checks; trajectory point;
 *  3. if no fault is latched: (first step after init/clear: controller_init(y, u0), the
 *     bumpless start, with u0 = valve_applied_bar(): the pressure the valve holds as the loop
 *     closes, i.e. the configured valve_config_t.initial_bar after control_task_init(), 0 bar
 *     (vented by the safe state) after control_task_fault_clear())
 *     controller_step() (controller.h: the generated <prefix>_step(), float32 or fixed point);
 *     a non-finite u, (float32 controller) a non-finite state after the step
 *     (<prefix>_state_is_finite()) or (fixed point) a non-finite input latches
 *     CONTROL_FAULT_CONTROLLER; plausibility_update(counts, y, u) (plausibility.h: the reading
 *     stood still while u moved -> CONTROL_FAULT_STUCK, y above the stroke limit ->
 *     CONTROL_FAULT_STROKE; its anchor restarts with every controller (re)initialisation);
 *     if none of these, valve_update(u) (clamp, slew, counts);
 *  4. overrun check before the output: elapsed cycles since entry > cycle_budget (when
 *     cycle_budget != 0) or hal_tick_overrun_pending() latches CONTROL_FAULT_OVERRUN;
 *  5. output: the valve counts, or the safe (vent) counts if any fault is latched, so a fault
 *     reaches the DAC within the period in which it is detected;
 *  6. telemetry: the period's frame (telemetry.h) to hal_telemetry_write(), after the output.
 * Faults stay latched until control_task_fault_clear(). Time per step is bounded (no loops
 * depend on data, no blocking; the ADC read has a bounded wait on hardware).
 *
 * Experiment mode (experiment.h; cfg->experiment != NULL, from `esostc firmware --experiment`):
 * the program's point is taken every step after the trajectory's. EXPERIMENT_REFERENCE replaces
 * the reference (x = value, x' = rate, x'' = 0) and the controller follows it; EXPERIMENT_VALVE
 * replaces the controller: u = the program's command (the controller is not stepped), with the
 * plausibility monitor, the stroke limit, the valve clamp and slew and every other check as in
 * normal operation. The telemetry's experiment_phase says lead-in, program or done.
 *
 * Note: the generated controller clamps u to [u_min, u_max] and feeds that to its observer; the
 * valve slew limit is applied after it, so keep slew_bar_per_s fast enough (or 0) for the
 * observer's u to match the applied pressure.
 */
#ifndef CONTROL_TASK_H
#define CONTROL_TASK_H

#include <stdbool.h>
#include <stdint.h>

#include "controller_api.h"
#include "experiment.h"
#include "plausibility.h"
#include "sensor.h"
#include "trajectory.h"
#include "valve.h"

#ifdef __cplusplus
extern "C" {
#endif

/** @name Fault codes (bitmask; control_task_faults(), control_task_first_fault()) */
/** @{ */
#define CONTROL_FAULT_NONE       (0x00U) /**< running normally */
#define CONTROL_FAULT_SENSOR     (0x01U) /**< sensor check failed (details: control_task_sensor_faults()) */
#define CONTROL_FAULT_ADC_READ   (0x02U) /**< hal_adc_read() failed */
#define CONTROL_FAULT_CONTROLLER (0x04U) /**< non-finite controller output or state */
#define CONTROL_FAULT_OVERRUN    (0x08U) /**< step exceeded its budget or the next tick was pending */
#define CONTROL_FAULT_REENTRY    (0x10U) /**< step entered while the previous one was running */
#define CONTROL_FAULT_VALVE      (0x20U) /**< valve driver refused the command */
#define CONTROL_FAULT_NOT_INIT   (0x40U) /**< control_task_init() not successful */
#define CONTROL_FAULT_STUCK      (0x80U) /**< reading stood still while the command moved (plausibility.h) */
#define CONTROL_FAULT_STROKE     (0x100U) /**< position above the stroke limit (plausibility.h) */
/** @} */

/** Status of configuration calls. */
typedef enum {
    CONTROL_TASK_OK = 0,      /**< success */
    CONTROL_TASK_ERR_NULL,    /**< NULL pointer */
    CONTROL_TASK_ERR_CONFIG   /**< a sub-configuration was rejected */
} control_task_status_t;

/** Complete runtime configuration. */
typedef struct {
    sensor_config_t     sensor;        /**< position sensor */
    valve_config_t      valve;         /**< pressure valve */
    trajectory_config_t trajectory;    /**< reference */
    plausibility_config_t plausibility; /**< stuck-reading monitor and stroke limit */
    uint32_t            cycle_budget;  /**< max hal_cycles_now() ticks from step entry to the
                                            output write; 0 disables this check */
    bool                disable_valve_on_fault; /**< also de-assert valve enable on a fault
                                                     (false: keep the valve powered so it actively
                                                     vents to 0 bar) */
    const experiment_program_t *experiment; /**< identification program (experiment.h), NULL in
                                                 normal operation; checked by control_task_init():
                                                 a valve program within [p_min_bar, p_max_bar], a
                                                 reference within the sensor's plausible band and
                                                 below the stroke limit, dt_s the sample period */
} control_task_config_t;

/** Values of the last completed step, for telemetry/logging. */
typedef struct {
    float    y_m;        /**< measured position, m */
    float    r_m;        /**< reference, m */
    float    r_dot;      /**< reference velocity, m/s */
    float    r_ddot;     /**< reference acceleration, m/s^2 */
    float    u_bar;      /**< controller output, bar (0 when not run) */
    float    applied_bar;/**< pressure actually commanded after clamp/slew (0 in safe state) */
    uint16_t adc_counts; /**< raw ADC counts */
    uint16_t dac_counts; /**< DAC counts written */
    uint8_t  experiment_phase; /**< experiment_phase_t of the step (EXPERIMENT_PHASE_DONE without a
                                    program) */
} control_task_telemetry_t;

/** Task instance (statically allocated; treat members as private, use the accessors). */
typedef struct {
    control_task_config_t    cfg;          /**< accepted configuration */
    sensor_t                 sensor;       /**< sensor instance */
    valve_t                  valve;        /**< valve instance */
    trajectory_t             traj;         /**< reference instance */
    plausibility_t           plaus;        /**< plausibility monitor instance */
    experiment_t             exp;          /**< experiment player (uninitialised without a program) */
    controller_state_t       ctrl;         /**< generated controller state */
    control_task_telemetry_t tm;           /**< last step */
    uint32_t                 cycle_count;  /**< steps started (wraps) */
    uint32_t                 faults;       /**< latched CONTROL_FAULT_* bits */
    uint32_t                 first_fault;  /**< bits latched by the first faulty step */
    uint32_t                 fault_cycle;  /**< cycle_count of that step */
    uint32_t                 sensor_faults;/**< SENSOR_FAULT_* bits latched */
    uint32_t                 overrun_count;/**< number of overruns detected (saturating) */
    uint32_t                 last_exec_cycles; /**< cycles from entry to output, last step */
    uint32_t                 max_exec_cycles;  /**< maximum of last_exec_cycles */
    uint32_t                 telemetry_dropped; /**< frames the host link refused (saturating) */
    volatile bool            in_step;      /**< re-entrancy flag */
    bool                     ctrl_needs_init; /**< run controller_init() on the next good sample */
    bool                     initialised;  /**< true after a successful control_task_init() */
#if defined(FW_FAULT_INJECTION) && (FW_FAULT_INJECTION != 0)
    bool                     inject_nan;   /**< test hook: replace the next controller output by NaN */
    bool                     inject_nan_input; /**< test hook: replace the next controller input y by NaN */
#endif
} control_task_t;

/* MISRA 8.7 deviation (advisory): the functions below are this module's public API, called from
   translation units outside the analysed set (application, tests, host simulator). */
/**
 * @brief Validate and apply the configuration, put the valve at its initial pressure
 *        (cfg->valve.initial_bar; DAC = valve_held_counts(), the safe counts for 0 bar; valve
 *        enabled) and arm the task. Does not read the ADC: the controller is initialised at the
 *        first measured position with that pressure as u0 (bumpless start).
 * @param[out] task instance (not NULL).
 * @param[in] cfg  configuration (not NULL; every sub-configuration must be valid; every dt_s must
 *             equal the generated controller's sample period (relative 1e-6) and
 *             [p_min_bar, p_max_bar] must contain its command range: controller_matches()).
 * @return CONTROL_TASK_OK, or an error: the task then stays in CONTROL_FAULT_NOT_INIT and every
 *         step writes DAC 0 and disables the valve.
 */
control_task_status_t control_task_init(control_task_t *task, const control_task_config_t *cfg);

/**
 * @brief One control period (see file comment). Bounded time, never blocks.
 * @param[in,out] task instance; NULL is ignored; uninitialised -> DAC 0 and valve disabled.
 */
void control_task_step(control_task_t *task);

/**
 * @brief Clear every latched fault (task, valve), forget the sensor history, and re-initialise
 *        the controller at the next measured position, with u0 = 0 bar (the safe state vented
 *        the valve; the next command slews up from there). Runs with interrupts disabled.
 *        If the fault is still present it latches again on the next step.
 * @param[in,out] task instance (not NULL, initialised).
 * @return CONTROL_TASK_OK, CONTROL_TASK_ERR_NULL, or CONTROL_TASK_ERR_CONFIG if not initialised.
 */
control_task_status_t control_task_fault_clear(control_task_t *task);

/** @brief Latched CONTROL_FAULT_* bits. @param[in] task instance (NULL: CONTROL_FAULT_NOT_INIT). @return bits. */
uint32_t control_task_faults(const control_task_t *task);

/** @brief Bits latched by the first faulty step since init/clear. @param[in] task instance. @return bits. */
uint32_t control_task_first_fault(const control_task_t *task);

/** @brief Cycle count of the first faulty step. @param[in] task instance (NULL: 0). @return count. */
uint32_t control_task_fault_cycle(const control_task_t *task);

/** @brief Latched SENSOR_FAULT_* bits. @param[in] task instance (NULL: 0). @return bits. */
uint32_t control_task_sensor_faults(const control_task_t *task);

/** @brief Number of steps started since init (wraps at 2^32). @param[in] task instance (NULL: 0). @return count. */
uint32_t control_task_cycle_count(const control_task_t *task);

/** @brief Overrun flag (latched with CONTROL_FAULT_OVERRUN). @param[in] task instance (NULL: false). @return flag. */
bool control_task_overrun(const control_task_t *task);

/** @brief Number of overruns detected (saturating). @param[in] task instance (NULL: 0). @return count. */
uint32_t control_task_overrun_count(const control_task_t *task);

/** @brief Largest measured step time, hal_cycles_now() ticks. @param[in] task instance (NULL: 0). @return cycles. */
uint32_t control_task_max_exec_cycles(const control_task_t *task);

/** @brief True when the output is held in the safe state. @param[in] task instance (NULL: true). @return flag. */
bool control_task_is_safe(const control_task_t *task);

/**
 * @brief Copy of the last step's values.
 * @param[in] task instance (NULL returns all zeros).
 * @return telemetry.
 */
control_task_telemetry_t control_task_telemetry(const control_task_t *task);

/**
 * @brief Telemetry frames the host link refused (hal_telemetry_write() false: still sending).
 * @param[in] task instance (NULL: 0).
 * @return count, saturating.
 */
uint32_t control_task_telemetry_dropped(const control_task_t *task);

#if defined(FW_FAULT_INJECTION) && (FW_FAULT_INJECTION != 0)
/**
 * @brief Test hook, compiled only with -DFW_FAULT_INJECTION=1 (host simulator and PIL builds,
 *        never the production image): the controller output of the next step that runs the
 *        controller is replaced by NaN, exactly as if esostc_step() had returned NaN (the
 *        generated step itself maps a NaN to u_min, so this path cannot be reached otherwise).
 * @param[in,out] task instance; NULL is ignored.
 */
void control_task_inject_nan(control_task_t *task);

/**
 * @brief Test hook (-DFW_FAULT_INJECTION=1 only): the measured position handed to the controller
 *        adapter in the next step that runs the controller is NaN. The fixed-point adapter then
 *        refuses to step (u = u_min, CONTROL_FAULT_CONTROLLER latched, DAC vented); the
 *        float32 generated step maps it to u_min and its state check latches the fault.
 * @param[in,out] task instance; NULL is ignored.
 */
void control_task_inject_nan_input(control_task_t *task);
#endif

#ifdef __cplusplus
}
#endif

#endif /* CONTROL_TASK_H */
