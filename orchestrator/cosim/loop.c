/* loop.c: the master's exchange in C (zero-order hold, Jacobi or Gauss-Seidel in a given
 * order, integer decimation, recording), over units that are either FMI 2.0 co-simulation
 * instances (function pointers of the loaded FMU: the fast kernel of the fmpy master) or the
 * C twins' qs_model linked in directly (the compiled path). The two backends do the same
 * operations in the same order as the Python master (orchestrator/cosim/master.py and
 * algorithms.py) and as the FMI wrapper of the native FMUs (components/native/fmi2_wrapper.c:
 * a set input marks the outputs stale, doStep computes them, a get after a set without a step
 * recomputes the feedthrough outputs), so a run gives the same numbers through either.
 *
 * C99, libm only. Built on first use by quadsim.orchestrator.cosim.compiled.
 */
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "qs_model.h"

typedef int (*qs_set_real_fn)(void *c, const unsigned *vr, size_t n, const double *v);
typedef int (*qs_get_real_fn)(void *c, const unsigned *vr, size_t n, double *v);
typedef int (*qs_do_step_fn)(void *c, double t, double h, int no_prior);

/* the macro step qs_run is in (read after a failure; one run at a time per process) */
long qs_last_step = 0;

typedef struct qs_unit {
    /* direct backend (model != NULL): the variables, the private block, stale outputs */
    const qs_model *model;
    double *v;
    void *extra;
    int dirty;
    double time;
    /* FMI backend (model == NULL) */
    void *component;
    qs_set_real_fn set_real;
    qs_get_real_fn get_real;
    qs_do_step_fn do_step;
    /* exchange plan */
    long n;                  /* decimation factor */
    long n_in;               /* Real inputs: value references and their source in the buffer */
    const unsigned *in_vr;
    const long *in_src;
    double *inbuf;
    long n_out;              /* Real outputs read into buffer[out_off .. out_off + n_out) */
    const unsigned *out_vr;
    long out_off;
} qs_unit;

static int set_inputs(qs_unit *u, const double *buf, char *msg, size_t len)
{
    long i;
    if (u->n_in == 0)
        return 0;
    for (i = 0; i < u->n_in; ++i)
        u->inbuf[i] = buf[u->in_src[i]];
    if (u->model != NULL) {
        for (i = 0; i < u->n_in; ++i) {
            if (!isfinite(u->inbuf[i])) {
                snprintf(msg, len, "input value reference %u is not finite (%g)",
                         u->in_vr[i], u->inbuf[i]);
                return 1;
            }
        }
        for (i = 0; i < u->n_in; ++i)
            u->v[u->in_vr[i]] = u->inbuf[i];
        u->dirty = 1;
        return 0;
    }
    if (u->set_real(u->component, u->in_vr, (size_t)u->n_in, u->inbuf) > 1) {
        snprintf(msg, len, "fmi2SetReal failed");
        return 1;
    }
    return 0;
}

static int get_outputs(qs_unit *u, double *buf, char *msg, size_t len)
{
    long i;
    if (u->n_out == 0)
        return 0;
    if (u->model != NULL) {
        if (u->dirty && u->model->outputs != NULL)
            u->model->outputs(u->v, u->extra, u->time);
        u->dirty = 0;
        for (i = 0; i < u->n_out; ++i)
            buf[u->out_off + i] = u->v[u->out_vr[i]];
        return 0;
    }
    if (u->get_real(u->component, u->out_vr, (size_t)u->n_out, buf + u->out_off) > 1) {
        snprintf(msg, len, "fmi2GetReal failed");
        return 1;
    }
    return 0;
}

static int do_step(qs_unit *u, double t, double h, char *msg, size_t len)
{
    if (u->model != NULL) {
        if (u->model->step(u->v, u->extra, t, h, msg, len))
            return 1;
        u->time = t + h;
        u->dirty = 0;
        return 0;
    }
    if (u->do_step(u->component, t, h, 1) > 1) {
        snprintf(msg, len, "fmi2DoStep failed");
        return 1;
    }
    return 0;
}

/* Initialise the direct units (the FMI ones are initialised by their importer). */
int qs_initialize(qs_unit *units, long n_units, double t0, char *msg, size_t len, long *failed)
{
    long j;
    for (j = 0; j < n_units; ++j) {
        qs_unit *u = &units[j];
        if (u->model == NULL)
            continue;
        if (u->model->initialize(u->v, u->extra, t0, msg, len)) {
            *failed = j;
            return 1;
        }
        u->time = t0;
        u->dirty = 0;
    }
    return 0;
}

/* The initial exchange: every unit's outputs at t0, then once through the Gauss-Seidel order
 * each unit's inputs set from its sources and its outputs re-read. */
int qs_initial_exchange(qs_unit *units, long n_units, const long *order, double *buf,
                        char *msg, size_t len, long *failed)
{
    long j;
    for (j = 0; j < n_units; ++j) {
        if (get_outputs(&units[j], buf, msg, len)) {
            *failed = j;
            return 1;
        }
    }
    for (j = 0; j < n_units; ++j) {
        qs_unit *u = &units[order[j]];
        if (u->n_in == 0)
            continue;
        if (set_inputs(u, buf, msg, len) || get_outputs(u, buf, msg, len)) {
            *failed = order[j];
            return 1;
        }
    }
    return 0;
}

/* Macro steps k = k0 .. k1 - 1 from t_k = t0 + k*h. A row (time, then buf[rec_idx[..]]) is
 * written to rec after every `every`-th step and after step n_total - 1; *rows counts them.
 * Returns 0, or 1 with the failing unit in *failed and its message in msg; qs_last_step
 * holds the step being run (the failing one). */
int qs_run(qs_unit *units, long n_units, const long *order, int jacobi, double *buf,
           long k0, long k1, long n_total, double t0, double h, const long *rec_idx,
           long n_rec, long every, double *rec, long *rows, char *msg, size_t len,
           long *failed)
{
    long k, j, r;
    for (k = k0; k < k1; ++k) {
        qs_last_step = k;
        const double t = t0 + (double)k * h;
        const long k1s = k + 1;
        if (jacobi) {
            for (j = 0; j < n_units; ++j) {
                qs_unit *u = &units[j];
                if (k % u->n == 0) {
                    if (set_inputs(u, buf, msg, len) ||
                        do_step(u, t, (double)u->n * h, msg, len)) {
                        *failed = j;
                        return 1;
                    }
                }
            }
            for (j = 0; j < n_units; ++j) {
                qs_unit *u = &units[j];
                if (k1s % u->n == 0 && get_outputs(u, buf, msg, len)) {
                    *failed = j;
                    return 1;
                }
            }
        } else {
            for (j = 0; j < n_units; ++j) {
                qs_unit *u = &units[order[j]];
                if (k % u->n == 0) {
                    if (set_inputs(u, buf, msg, len) ||
                        do_step(u, t, (double)u->n * h, msg, len)) {
                        *failed = order[j];
                        return 1;
                    }
                }
                if (k1s % u->n == 0 && get_outputs(u, buf, msg, len)) {
                    *failed = order[j];
                    return 1;
                }
            }
        }
        if (rec != NULL && (k1s % every == 0 || k1s == n_total)) {
            double *row = rec + (*rows) * (n_rec + 1);
            row[0] = t0 + (double)k1s * h;
            for (r = 0; r < n_rec; ++r)
                row[r + 1] = buf[rec_idx[r]];
            ++*rows;
        }
    }
    return 0;
}

/* Set variables of a direct unit mid-run (an action: a tunable parameter or an input). */
void qs_set_values(qs_unit *u, const unsigned *vr, long n, const double *values)
{
    long i;
    for (i = 0; i < n; ++i)
        u->v[vr[i]] = values[i];
    u->dirty = 1;
}

/* One direct unit, called from Python (the Slave protocol of a compiled slave). */
void qs_refresh(qs_unit *u)
{
    if (u->model != NULL && u->dirty && u->model->outputs != NULL)
        u->model->outputs(u->v, u->extra, u->time);
    u->dirty = 0;
}

int qs_step(qs_unit *u, double t, double h, char *msg, size_t len)
{
    return do_step(u, t, h, msg, len);
}

/* Many independent vehicles in one call: vehicle i owns units[i*n_units .. (i+1)*n_units),
 * buffer buf + i*n_buf and, when rec is not NULL, rows rec + i*n_rows*(n_rec+1). Each
 * (initialised by the caller) gets the initial exchange and n_total steps as qs_run does. Returns 0, or 1 with
 * the vehicle in *failed_vehicle and the unit (within it) in *failed. */
int qs_run_many(qs_unit *units, long n_units, long n_vehicles, const long *order, int jacobi,
                double *buf, long n_buf, long n_total, double t0, double h,
                const long *rec_idx, long n_rec, long every, double *rec, long n_rows,
                char *msg, size_t len, long *failed_vehicle, long *failed)
{
    long i;
    for (i = 0; i < n_vehicles; ++i) {
        qs_unit *us = units + i * n_units;
        double *b = buf + i * n_buf;
        long rows = 0;
        double *r = rec != NULL ? rec + i * n_rows * (n_rec + 1) : NULL;
        *failed_vehicle = i;
        if (qs_initial_exchange(us, n_units, order, b, msg, len, failed))
            return 1;
        if (r != NULL) {
            long k;
            r[0] = t0;
            for (k = 0; k < n_rec; ++k)
                r[k + 1] = b[rec_idx[k]];
            rows = 1;
        }
        if (qs_run(us, n_units, order, jacobi, b, 0, n_total, n_total, t0, h, rec_idx, n_rec,
                   every, r, &rows, msg, len, failed))
            return 1;
    }
    return 0;
}
