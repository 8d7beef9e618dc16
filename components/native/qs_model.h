/* qs_model.h: the contract between a C twin of a quadsim component and the generic FMI 2.0
 * co-simulation wrapper (fmi2_wrapper.c). C99, libm only, no Python.
 *
 * Every FMU variable lives in one array of doubles indexed by its value reference, the same
 * value references as the pythonfmu twin's model description (Integer, Boolean and Enumeration
 * variables are stored as doubles: exact for the values these models use). The value
 * references, start values, types and causalities come from <name>_vr.h, generated from the
 * Python adapter's model description, and the model's constants, tables and parameter checks
 * (with the words of its refusals) from <name>_data.h, generated from the Python model
 * (`python -m quadsim.fmus.native headers` writes both), so the two flavours cannot drift
 * apart.
 *
 * A model keeps whatever else it needs (integration sub-step counters, random generator state,
 * precomputed constants) in its `extra` block of `extra_size` bytes. An FMU state (fmi2GetFMUstate)
 * is the variable array plus the extra block: no pointers may live in `extra`.
 */
#ifndef QS_MODEL_H
#define QS_MODEL_H

#include <stddef.h>

typedef struct qs_model {
    const char *name;  /* catalogue name and model identifier, e.g. "Plant" */
    size_t n_vars;     /* number of variables (highest value reference + 1) */
    size_t extra_size; /* bytes of model-private state */
    /* Leave initialisation mode: check the parameters (return nonzero and write a message
     * naming the parameter, its value and the reason when one is unusable), precompute
     * constants into `extra`, set the initial states and the t0 outputs. */
    int (*initialize)(double *v, void *extra, double t0, char *msg, size_t msg_len);
    /* Advance from t to t + h (h > 0) with the inputs held; update states and outputs. Return
     * nonzero with a message on failure (e.g. a non-finite result). */
    int (*step)(double *v, void *extra, double t, double h, char *msg, size_t msg_len);
    /* Outputs that depend directly on the inputs (feedthrough), recomputed when an input is set
     * after a step or during initialisation; may be NULL when no output depends on an input. */
    void (*outputs)(double *v, void *extra, double t);
    /* base.Model.step_refusal: 0 when a step of h seconds takes at most MAX_INNER_STEPS inner
     * intervals (RK4 sub-steps or samples) with the parameters in v, else nonzero with the
     * refusal in msg (qs_check_inner); called before step, which it leaves untouched. NULL:
     * the model has no inner loop. */
    int (*check_step)(const double *v, double h, char *msg, size_t msg_len);
} qs_model;

#endif
