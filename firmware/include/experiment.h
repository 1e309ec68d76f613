/**
 * @file experiment.h
 * @brief Identification experiment program: the valve command or the reference the firmware
 *        plays, one value per sample, from a table `esostc firmware --experiment FILE` generates.
 *
 * The table holds knots (sample index, value) with strictly increasing indices, the first at 0;
 * between two knots the value is interpolated linearly, which represents the steps and binary
 * sequences of `esostc experiment` exactly (two knots one sample apart) and a chirp to a stated
 * tolerance. Before the first knot the program holds its first value for lead_in_samples (the
 * muscle comes to rest at the start of the experiment); after the last knot it holds the last
 * value. Time: the k-th call of experiment_step() returns the value at sample k.
 *
 * Kinds:
 *  - EXPERIMENT_VALVE: the value is the valve command (bar); the controller does not run, every
 *    fault check, the plausibility monitor and the stroke limit stay active (control_task.h).
 *  - EXPERIMENT_REFERENCE: the value is the reference position (m) the controller follows,
 *    its rate the slope of the segment (m/s), the acceleration 0.
 */
#ifndef EXPERIMENT_H
#define EXPERIMENT_H

#include <stdbool.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/** What the program drives. */
typedef enum {
    EXPERIMENT_VALVE = 1,     /**< the valve command, bar */
    EXPERIMENT_REFERENCE = 2  /**< the reference position, m */
} experiment_kind_t;

/** Where the program is (telemetry marks each sample with it). */
typedef enum {
    EXPERIMENT_PHASE_LEAD_IN = 0, /**< holding the first value before the program */
    EXPERIMENT_PHASE_PROGRAM = 1, /**< playing the table */
    EXPERIMENT_PHASE_DONE = 2     /**< past the last knot: holding the last value */
} experiment_phase_t;

/** Status of configuration calls. */
typedef enum {
    EXPERIMENT_OK = 0,    /**< success */
    EXPERIMENT_ERR_NULL,  /**< NULL pointer */
    EXPERIMENT_ERR_CONFIG /**< program rejected */
} experiment_status_t;

/** Largest accepted program, knots and samples (sample indices exact in float32). */
#define EXPERIMENT_KNOTS_MAX   (65536UL)
#define EXPERIMENT_SAMPLES_MAX (16777216UL)

/** One knot: the value at a sample index. */
typedef struct {
    uint32_t sample; /**< sample index from the program's start */
    float    value;  /**< bar (valve) or m (reference) */
} experiment_knot_t;

/** A program (generated, const, in flash). */
typedef struct {
    experiment_kind_t        kind;            /**< what the value drives */
    const experiment_knot_t *knots;           /**< n_knots knots, indices strictly increasing from 0 */
    uint32_t                 n_knots;         /**< 1..EXPERIMENT_KNOTS_MAX */
    uint32_t                 lead_in_samples; /**< first value held this long before the program */
    float                    dt_s;            /**< the sample period the program was made for, s */
    float                    value_min;       /**< every knot's value lies in [value_min, value_max] */
    float                    value_max;
} experiment_program_t;

/** One sample of the program. */
typedef struct {
    float              value; /**< bar or m */
    float              rate;  /**< d value / dt over the segment, per s (0 in lead-in and after the end) */
    experiment_phase_t phase; /**< lead-in, program or done */
} experiment_point_t;

/** Player instance (statically allocated by the caller; treat members as private). */
typedef struct {
    const experiment_program_t *prog;        /**< accepted program */
    uint32_t                    k;           /**< sample index from the program's start (saturating) */
    uint32_t                    lead_left;   /**< lead-in samples still to hold */
    uint32_t                    seg;         /**< index of the segment's first knot */
    bool                        initialised; /**< true after a successful experiment_init() */
} experiment_t;

/* MISRA 8.7 deviation (advisory): the functions below are this module's public API, called from
   translation units outside the analysed set (application, tests, host simulator). */
/**
 * @brief Validate a program: kind, knots (indices from 0, strictly increasing, below
 *        EXPERIMENT_SAMPLES_MAX; finite values within [value_min, value_max]), lead-in and dt_s
 *        (finite, > 0). Bounded: one pass over the knots.
 * @param[in] prog program (may be NULL).
 * @return EXPERIMENT_OK, EXPERIMENT_ERR_NULL or EXPERIMENT_ERR_CONFIG.
 */
experiment_status_t experiment_program_check(const experiment_program_t *prog);

/**
 * @brief Initialise the player at the start of the lead-in.
 * @param[out] e    instance (not NULL).
 * @param[in]  prog program (not NULL, valid; kept by pointer: must outlive the player).
 * @return EXPERIMENT_OK or an error; on error experiment_step() returns {0, 0, DONE}.
 */
experiment_status_t experiment_init(experiment_t *e, const experiment_program_t *prog);

/**
 * @brief Return the point at the current sample, then advance one sample. Constant time.
 * @param[in,out] e initialised instance; NULL or uninitialised returns {0, 0, DONE}.
 * @return program point.
 */
experiment_point_t experiment_step(experiment_t *e);

#ifdef __cplusplus
}
#endif

#endif /* EXPERIMENT_H */
