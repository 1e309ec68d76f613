/**
 * @file plausibility.h
 * @brief Closed-loop plausibility monitor: a position reading that does not follow the command
 *        (stuck sensor, or an actuator blocked at a stop) and the stroke limit.
 *
 * control_task calls plausibility_update() once per period in which the controller ran, with
 * the sample's ADC counts, its position and the controller's (finite) command u:
 *  - stroke limit: position_m > stroke_limit_m -> PLAUSIBILITY_FAULT_STROKE.
 *  - reading does not follow the command: the monitor keeps an anchor, the counts and the command
 *    of the last period in which the reading moved, i.e. differed from the anchor's counts by
 *    more than band_counts (the first update after init/reset sets it). While the reading stays
 *    within +/- band_counts of the anchor it counts the periods since the anchor (still) and the
 *    periods in a row with |u - anchor u| > command_bar (away); when still >= response_samples
 *    and away >= max(response_samples, 1): PLAUSIBILITY_FAULT_STUCK.
 *    A pressure change of command_bar moves the muscle (about 292 N/bar on the paper's muscle)
 *    by far more than band_counts within a few periods; a reading that stands still meanwhile
 *    is stuck (or the actuator is blocked), while the controller, seeing no progress, keeps
 *    moving the command. response_samples is the plant's shortest response time (transport
 *    delay and valve lag): a command that jumps, also after a long rest of the muscle (an
 *    identification experiment's held level), is not judged before the reading could have
 *    answered. Disabled when command_bar == 0.
 *  - reading does not follow the reference: the counts identical (not merely within the band) for
 *    at least same_samples periods while the reference, the firmware's own (reference_m of each
 *    update), travelled more than reference_m_max since the first of them (the path, summed over the
 *    periods): PLAUSIBILITY_FAULT_STUCK. This catches a frozen ADC where the command hardly moves,
 *    at the turning points of the reference: a muscle that follows the reference changes its
 *    16-bit reading within a few periods even there, and sensor noise changes it every period.
 *    Disabled when same_samples == 0; a non-finite reference (a valve program) adds nothing.
 * Both are reported on every update, never latched here (control_task latches them as
 * CONTROL_FAULT_STUCK / CONTROL_FAULT_STROKE). Constant time, no loops.
 *
 * The identical-count window of the sensor module (sensor_config_t.stuck_samples, 0.5 s) stays
 * as the last line of defence for a frozen reading while the command does not move.
 */
#ifndef PLAUSIBILITY_H
#define PLAUSIBILITY_H

#include <stdbool.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/** @name Plausibility fault bits (plausibility_update()) */
/** @{ */
#define PLAUSIBILITY_FAULT_NONE     (0x00U) /**< plausible */
#define PLAUSIBILITY_FAULT_STUCK    (0x01U) /**< command moved by > command_bar, reading did not */
#define PLAUSIBILITY_FAULT_STROKE   (0x02U) /**< position above stroke_limit_m */
#define PLAUSIBILITY_FAULT_NOT_INIT (0x04U) /**< NULL handle or plausibility_init() not successful */
/** @} */

/** Status of configuration calls. */
typedef enum {
    PLAUSIBILITY_OK = 0,      /**< success */
    PLAUSIBILITY_ERR_NULL,    /**< NULL pointer argument */
    PLAUSIBILITY_ERR_CONFIG   /**< configuration rejected (see plausibility_config_check()) */
} plausibility_status_t;

/** Monitor thresholds. */
typedef struct {
    uint16_t band_counts;      /**< the reading "does not move" while within +/- this many counts
                                    of the anchor (tolerates a flickering LSB) */
    uint16_t response_samples; /**< periods the reading must have stood still before a command
                                    change counts (the plant's response time) */
    float    command_bar;      /**< command change, bar, beyond which a still reading is implausible;
                                    finite, >= 0; 0 disables the stuck check */
    float    stroke_limit_m;   /**< highest allowed position, m (finite; the fault is position > limit) */
    uint16_t same_samples;     /**< periods of identical counts before the reference's path is judged
                                    (0 disables the reference check) */
    float    reference_m_max;  /**< the reference's path, m, beyond which identical counts are
                                    implausible (finite, >= 0) */
} plausibility_config_t;

/** Monitor instance (statically allocated by the caller; treat members as private). */
typedef struct {
    plausibility_config_t cfg;           /**< copy of the accepted configuration */
    float                 anchor_u;      /**< command of the anchor period, bar */
    uint16_t              anchor_counts; /**< reading of the anchor period */
    uint16_t              still;         /**< periods since the anchor (saturating) */
    uint16_t              away;          /**< periods in a row the command was more than command_bar
                                              from the anchor's (saturating) */
    float                 ref_last;      /**< the reference of the previous update, m */
    float                 ref_path;      /**< the reference's path since the counts became identical, m */
    uint16_t              same_counts;   /**< the counts of the current run of identical readings */
    uint16_t              same;          /**< periods of that run after its first (saturating) */
    bool                  has_same;      /**< false until the first update after init/reset */
    bool                  has_anchor;    /**< false until the first update after init/reset */
    bool                  initialised;   /**< true after a successful plausibility_init() */
} plausibility_t;

/* MISRA 8.7 deviation (advisory): the functions below are this module's public API, called from
   translation units outside the analysed set (application, tests, host simulator). */
/**
 * @brief Validate a configuration without touching any instance.
 * @param[in] cfg configuration (may be NULL).
 * @return PLAUSIBILITY_OK; PLAUSIBILITY_ERR_NULL if cfg is NULL; PLAUSIBILITY_ERR_CONFIG if
 *         command_bar is negative or not finite, or stroke_limit_m is not finite.
 */
plausibility_status_t plausibility_config_check(const plausibility_config_t *cfg);

/**
 * @brief Initialise a monitor (copies cfg, no anchor yet).
 * @param[out] m   instance (not NULL).
 * @param[in] cfg configuration (not NULL, valid per plausibility_config_check()).
 * @return PLAUSIBILITY_OK, or an error; on error every later update reports
 *         PLAUSIBILITY_FAULT_NOT_INIT.
 */
plausibility_status_t plausibility_init(plausibility_t *m, const plausibility_config_t *cfg);

/**
 * @brief Forget the anchor: the next update starts a new one (after a controller
 *        (re)initialisation, e.g. control_task_fault_clear()).
 * @param[in,out] m instance; NULL is ignored.
 */
void plausibility_reset(plausibility_t *m);

/**
 * @brief One period's checks (see file comment). Constant time.
 * @param[in,out] m  initialised instance; NULL or uninitialised gives PLAUSIBILITY_FAULT_NOT_INIT.
 * @param[in] counts raw ADC counts of the sample.
 * @param[in] position_m its position, m.
 * @param[in] u_bar  the controller's command of this period, bar (finite).
 * @param[in] reference_m the reference position of this period, m (non-finite: none).
 * @return PLAUSIBILITY_FAULT_* bitmask, PLAUSIBILITY_FAULT_NONE when plausible.
 */
uint32_t plausibility_update(plausibility_t *m, uint16_t counts, float position_m, float u_bar, float reference_m);

#ifdef __cplusplus
}
#endif

#endif /* PLAUSIBILITY_H */
