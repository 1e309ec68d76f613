/**
 * @file control_task.c
 * @brief Periodic control step, see control_task.h.
 */
#include "control_task.h"

#include <stddef.h>
#if defined(FW_FAULT_INJECTION) && (FW_FAULT_INJECTION != 0)
#include <math.h>
#endif

#include "controller.h"
#include "fw_float.h"
#include "hal.h"
#include "telemetry.h"

/**
 * When the generated header publishes its sample period and output range, refuse a runtime
 * configuration that disagrees: a different period breaks the discretised observer, and a valve
 * range narrower than [u_min, u_max] would make the applied pressure differ from the u the
 * observer is fed.
 */
static bool control_task_matches_controller(const control_task_config_t *cfg)
{
    /* controller.c compares with the constants the generated header publishes (either API) */
    return (cfg != NULL) && controller_matches(cfg->sensor.dt_s, cfg->valve.p_min_bar, cfg->valve.p_max_bar) &&
           controller_matches(cfg->valve.dt_s, cfg->valve.p_min_bar, cfg->valve.p_max_bar) &&
           controller_matches(cfg->trajectory.dt_s, cfg->valve.p_min_bar, cfg->valve.p_max_bar);
}

/**
 * An experiment program must fit the configuration it runs in: its period the sample period, a
 * valve program inside the valve's range, a reference inside the sensor's plausible band and below
 * the stroke limit (the controller must never be asked to push the muscle into a fault).
 * Initialises the player; without a program it stays uninitialised (experiment_step: DONE).
 */
static bool control_task_experiment_ok(control_task_t *task, const control_task_config_t *cfg)
{
    bool ok = true;
    const experiment_program_t *prog = cfg->experiment;
    (void)experiment_init(&task->exp, NULL); /* uninitialised until the program is accepted */
    if (prog != NULL) {
        ok = (experiment_init(&task->exp, prog) == EXPERIMENT_OK) &&
             (fw_float_abs(prog->dt_s - cfg->sensor.dt_s) <= (cfg->sensor.dt_s * 1.0e-6f));
        if (ok && (prog->kind == EXPERIMENT_VALVE)) {
            ok = (prog->value_min >= cfg->valve.p_min_bar) && (prog->value_max <= cfg->valve.p_max_bar);
        } else if (ok) {
            ok = (prog->value_min >= cfg->sensor.min_position_m) && (prog->value_max <= cfg->sensor.max_position_m) &&
                 (prog->value_max < cfg->plausibility.stroke_limit_m);
        } else {
            /* refused by experiment_init() or by its period */
        }
    }
    return ok;
}

static void control_task_latch(control_task_t *task, uint32_t bits)
{
    if (bits != CONTROL_FAULT_NONE) {
        if (task->faults == CONTROL_FAULT_NONE) {
            task->first_fault = bits;
            task->fault_cycle = task->cycle_count;
        } else if (task->fault_cycle == task->cycle_count) {
            task->first_fault |= bits; /* several faults found in the first faulty step */
        } else {
            /* later fault: recorded in task->faults only */
        }
        task->faults |= bits;
    }
}

static void control_task_count_overrun(control_task_t *task)
{
    if (task->overrun_count < UINT32_MAX) {
        task->overrun_count++;
    }
}

/** Write the output: the valve counts, or the safe counts when a fault is latched. */
static void control_task_output(control_task_t *task, uint16_t counts)
{
    uint16_t out = counts;
    if (task->faults != CONTROL_FAULT_NONE) {
        out = valve_enter_safe_state(&task->valve, VALVE_FAULT_EXTERNAL);
        if (task->cfg.disable_valve_on_fault) {
            hal_valve_enable(false);
        }
    }
    hal_dac_write(out);
    task->tm.dac_counts = out;
    task->tm.applied_bar = valve_applied_bar(&task->valve);
}

/** Whether an experiment program of this kind is configured. */
static bool control_task_experiment_is(const control_task_t *task, experiment_kind_t kind)
{
    return (task->cfg.experiment != NULL) && (task->cfg.experiment->kind == kind);
}

/** The period's telemetry frame to the host link (after the output: it never delays the valve). */
static void control_task_send_telemetry(control_task_t *task)
{
    uint8_t frame[TELEMETRY_FRAME_SIZE] = { 0 }; /* every byte: telemetry_encode() */
    const telemetry_values_t v = {
        (uint16_t)(task->cycle_count & 0xFFFFU), task->tm.adc_counts, task->tm.dac_counts, task->tm.r_m,
        (uint16_t)(task->faults & 0xFFFFU), task->tm.experiment_phase,
        control_task_experiment_is(task, EXPERIMENT_VALVE),
        (task->faults == CONTROL_FAULT_NONE) || (!task->cfg.disable_valve_on_fault)
    };
    telemetry_encode(&v, frame);
    if ((!hal_telemetry_write(frame, TELEMETRY_FRAME_SIZE)) && (task->telemetry_dropped < UINT32_MAX)) {
        task->telemetry_dropped++;
    }
}

/** Controller, plausibility monitor and valve for one good sample; returns the DAC counts to write. */
/** The controller's command, or (valve experiment) the program's; false: a controller fault. */
static bool control_task_command(control_task_t *task, float y, const trajectory_point_t *ref,
                                 const experiment_point_t *ex, float *u)
{
    bool ok = true;
    float y_in = y;
    if (control_task_experiment_is(task, EXPERIMENT_VALVE)) {
        *u = ex->value; /* identification: the valve follows the program, the controller rests */
    } else {
#if defined(FW_FAULT_INJECTION) && (FW_FAULT_INJECTION != 0)
        if (task->inject_nan_input) {
            y_in = NAN;
            task->inject_nan_input = false;
        }
#endif
        /* float32 controller: u is esostc_step()'s own result, and ok also covers the state (from a
           non-finite state the generated step returns U_MIN, a valid command, so only the state
           itself reveals the fault); fixed point: ok is false for a non-finite input (u = u_min) */
        const controller_output_t out = controller_step(&task->ctrl, y_in, ref->x, ref->x_dot, ref->x_ddot);
        *u = out.u;
        ok = out.ok;
    }
#if defined(FW_FAULT_INJECTION) && (FW_FAULT_INJECTION != 0)
    if (task->inject_nan) {
        *u = NAN;
        task->inject_nan = false;
    }
#endif
    return ok && fw_float_is_finite(*u);
}

static uint16_t control_task_control(control_task_t *task, uint16_t adc, float y, const trajectory_point_t *ref,
                                     const experiment_point_t *ex)
{
    uint16_t counts = valve_safe_counts(&task->valve);
    float u = 0.0f;

    if (task->ctrl_needs_init) {
        /* bumpless start: u0 is the pressure the valve holds as the loop closes, the last command
           sent to it (0 bar after a fault: the safe state vents) or, on the first step after
           control_task_init(), its configured initial pressure (valve_config_t.initial_bar) */
        controller_init(&task->ctrl, y, valve_applied_bar(&task->valve));
        plausibility_reset(&task->plaus); /* the monitor's anchor restarts with the controller */
        task->ctrl_needs_init = false;
    }
    const bool ok = control_task_command(task, y, ref, ex, &u);
    task->tm.u_bar = u;
    if (!ok) {
        control_task_latch(task, CONTROL_FAULT_CONTROLLER);
    } else {
        /* the reading must follow the command and the reference (while a valve program plays there is
           none: a constant one travels nothing), and stay below the stroke limit */
        const float r_now = control_task_experiment_is(task, EXPERIMENT_VALVE) ? 0.0f : ref->x;
        const uint32_t implausible = plausibility_update(&task->plaus, adc, y, u, r_now);
        if ((implausible & PLAUSIBILITY_FAULT_STUCK) != 0U) {
            control_task_latch(task, CONTROL_FAULT_STUCK);
        }
        if ((implausible & PLAUSIBILITY_FAULT_STROKE) != 0U) {
            control_task_latch(task, CONTROL_FAULT_STROKE);
        }
    }
    if (task->faults == CONTROL_FAULT_NONE) {
        counts = valve_update(&task->valve, u);
        if (valve_is_latched(&task->valve)) {
            control_task_latch(task, CONTROL_FAULT_VALVE);
        }
    }
    return counts;
}

/** Body of one step, called with the re-entrancy flag set. */
static void control_task_run(control_task_t *task, uint32_t t_entry)
{
    uint16_t adc = 0U;
    uint16_t dac = valve_safe_counts(&task->valve);
    uint32_t elapsed = 0U;
    bool late = false;
    const bool read_ok = hal_adc_read(&adc);
    sensor_result_t meas = { 0.0f, adc, SENSOR_FAULT_NONE };

    task->cycle_count++;
    if (read_ok) {
        meas = sensor_convert(&task->sensor, adc);
        if (meas.faults != SENSOR_FAULT_NONE) {
            task->sensor_faults |= meas.faults;
            control_task_latch(task, CONTROL_FAULT_SENSOR);
        }
    } else {
        control_task_latch(task, CONTROL_FAULT_ADC_READ);
    }
    trajectory_point_t ref = trajectory_step(&task->traj);
    const experiment_point_t ex = experiment_step(&task->exp); /* {0, 0, DONE} without a program */

    if (control_task_experiment_is(task, EXPERIMENT_REFERENCE)) {
        ref.x = ex.value;
        ref.x_dot = ex.rate;
        ref.x_ddot = 0.0f;
    }
    task->tm.experiment_phase = (uint8_t)ex.phase;

    task->tm.adc_counts = adc;
    task->tm.y_m = meas.position_m;
    task->tm.r_m = ref.x;
    task->tm.r_dot = ref.x_dot;
    task->tm.r_ddot = ref.x_ddot;
    task->tm.u_bar = 0.0f;

    if (task->faults == CONTROL_FAULT_NONE) {
        dac = control_task_control(task, adc, meas.position_m, &ref, &ex);
    }

    elapsed = hal_cycles_now() - t_entry; /* modulo 2^32: valid across one wrap */
    task->last_exec_cycles = elapsed;
    if (elapsed > task->max_exec_cycles) {
        task->max_exec_cycles = elapsed;
    }
    late = hal_tick_overrun_pending();
    if ((task->cfg.cycle_budget != 0U) && (elapsed > task->cfg.cycle_budget)) {
        late = true;
    }
    if (late) {
        control_task_count_overrun(task);
        control_task_latch(task, CONTROL_FAULT_OVERRUN);
    }
    control_task_output(task, dac);
    control_task_send_telemetry(task);
}

void control_task_step(control_task_t *task)
{
    if (task != NULL) {
        const uint32_t t_entry = hal_cycles_now();
        if (!task->initialised) {
            hal_dac_write(0U);
            hal_valve_enable(false);
        } else {
            /* test-and-set of the re-entrancy flag must not be split by an interrupt */
            const uint32_t irq = hal_irq_save_disable();
            const bool busy = task->in_step;
            task->in_step = true;
            hal_irq_restore(irq);

            if (busy) {
                /* nested call: the outer step is still running; do not touch its state
                   beyond latching, and vent at once (the outer step will output safe too) */
                control_task_count_overrun(task);
                control_task_latch(task, CONTROL_FAULT_REENTRY | CONTROL_FAULT_OVERRUN);
                control_task_output(task, valve_safe_counts(&task->valve));
            } else {
                control_task_run(task, t_entry);
                task->in_step = false;
            }
        }
    }
}

control_task_status_t control_task_init(control_task_t *task, const control_task_config_t *cfg)
{
    control_task_status_t st = CONTROL_TASK_ERR_NULL;

    if (task != NULL) {
        const control_task_telemetry_t tm0 = { 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0U, 0U,
                                                (uint8_t)EXPERIMENT_PHASE_DONE };
        task->initialised = false;
        task->in_step = false;
        task->ctrl_needs_init = true;
#if defined(FW_FAULT_INJECTION) && (FW_FAULT_INJECTION != 0)
        task->inject_nan = false;
        task->inject_nan_input = false;
#endif
        task->tm = tm0;
        task->cycle_count = 0U;
        task->faults = CONTROL_FAULT_NOT_INIT;
        task->first_fault = CONTROL_FAULT_NOT_INIT;
        task->fault_cycle = 0U;
        task->sensor_faults = SENSOR_FAULT_NONE;
        task->overrun_count = 0U;
        task->last_exec_cycles = 0U;
        task->max_exec_cycles = 0U;
        task->telemetry_dropped = 0U;
        controller_init(&task->ctrl, 0.0f, 0.0f); /* placeholder; the first good sample re-initialises */

        if (cfg != NULL) {
            const sensor_status_t s_st = sensor_init(&task->sensor, &cfg->sensor);
            const valve_status_t v_st = valve_init(&task->valve, &cfg->valve);
            const trajectory_status_t t_st = trajectory_init(&task->traj, &cfg->trajectory);
            const plausibility_status_t p_st = plausibility_init(&task->plaus, &cfg->plausibility);
            const bool e_ok = control_task_experiment_ok(task, cfg);
            if ((s_st == SENSOR_OK) && (v_st == VALVE_OK) && (t_st == TRAJECTORY_OK) &&
                (p_st == PLAUSIBILITY_OK) && e_ok && control_task_matches_controller(cfg)) {
                task->cfg = *cfg;
                task->faults = CONTROL_FAULT_NONE;
                task->first_fault = CONTROL_FAULT_NONE;
                task->initialised = true;
                st = CONTROL_TASK_OK;
            } else {
                st = CONTROL_TASK_ERR_CONFIG;
            }
        }
        if (task->initialised) {
            /* the valve's initial pressure (vented for initial_bar = 0) until the first step */
            hal_dac_write(valve_held_counts(&task->valve));
            task->tm.dac_counts = valve_held_counts(&task->valve);
            task->tm.applied_bar = valve_applied_bar(&task->valve);
            hal_valve_enable(true);
        } else {
            hal_dac_write(0U);
            hal_valve_enable(false);
        }
    }
    return st;
}

control_task_status_t control_task_fault_clear(control_task_t *task)
{
    control_task_status_t st = CONTROL_TASK_ERR_NULL;
    if (task != NULL) {
        if (!task->initialised) {
            st = CONTROL_TASK_ERR_CONFIG;
        } else {
            const uint32_t irq = hal_irq_save_disable();
            task->faults = CONTROL_FAULT_NONE;
            task->first_fault = CONTROL_FAULT_NONE;
            task->fault_cycle = 0U;
            task->sensor_faults = SENSOR_FAULT_NONE;
            task->ctrl_needs_init = true;
            sensor_reset(&task->sensor);
            valve_fault_clear(&task->valve);
            hal_valve_enable(true);
            hal_irq_restore(irq);
            st = CONTROL_TASK_OK;
        }
    }
    return st;
}

uint32_t control_task_faults(const control_task_t *task)
{
    return (task != NULL) ? task->faults : CONTROL_FAULT_NOT_INIT;
}

uint32_t control_task_first_fault(const control_task_t *task)
{
    return (task != NULL) ? task->first_fault : CONTROL_FAULT_NOT_INIT;
}

uint32_t control_task_fault_cycle(const control_task_t *task)
{
    return (task != NULL) ? task->fault_cycle : 0U;
}

uint32_t control_task_sensor_faults(const control_task_t *task)
{
    return (task != NULL) ? task->sensor_faults : SENSOR_FAULT_NONE;
}

uint32_t control_task_cycle_count(const control_task_t *task)
{
    return (task != NULL) ? task->cycle_count : 0U;
}

bool control_task_overrun(const control_task_t *task)
{
    return (task != NULL) && ((task->faults & CONTROL_FAULT_OVERRUN) != 0U);
}

uint32_t control_task_overrun_count(const control_task_t *task)
{
    return (task != NULL) ? task->overrun_count : 0U;
}

uint32_t control_task_max_exec_cycles(const control_task_t *task)
{
    return (task != NULL) ? task->max_exec_cycles : 0U;
}

bool control_task_is_safe(const control_task_t *task)
{
    return (task == NULL) || (task->faults != CONTROL_FAULT_NONE);
}

control_task_telemetry_t control_task_telemetry(const control_task_t *task)
{
    control_task_telemetry_t tm = { 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0U, 0U, (uint8_t)EXPERIMENT_PHASE_DONE };
    if (task != NULL) {
        tm = task->tm;
    }
    return tm;
}

#if defined(FW_FAULT_INJECTION) && (FW_FAULT_INJECTION != 0)
void control_task_inject_nan(control_task_t *task)
{
    if (task != NULL) {
        task->inject_nan = true;
    }
}
#endif

#if defined(FW_FAULT_INJECTION) && (FW_FAULT_INJECTION != 0)
void control_task_inject_nan_input(control_task_t *task)
{
    if (task != NULL) {
        task->inject_nan_input = true;
    }
}
#endif

uint32_t control_task_telemetry_dropped(const control_task_t *task)
{
    return (task != NULL) ? task->telemetry_dropped : 0U;
}
