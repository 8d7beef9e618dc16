/* loop.c: the master's exchange in C (zero-order hold, Jacobi or Gauss-Seidel in a given
 * order, integer decimation, recording), over units that are either FMI 2.0 co-simulation
 * instances (function pointers of the loaded FMU: the fast kernel of the fmpy master) or the
 * C twins' qs_model linked in directly (the compiled path). The two backends do the same
 * operations in the same order as the Python algorithms (orchestrator/cosim/algorithms.py:
 * Jacobi, GaussSeidel) and as the FMI wrapper of the native FMUs
 * (components/native/fmi2_wrapper.c: a set input marks the outputs stale, doStep computes
 * them, a get after a set without a step recomputes the feedthrough outputs), so a run gives
 * the same numbers through either.
 *
 * The structs Python mirrors with ctypes (qs_model, qs_unit, qs_run_args) are described in
 * qs_layout (sizes and field offsets); the loader refuses the library when a mirror disagrees.
 *
 * Stopping. A run may be asked to stop (qs_request_stop, or SIGINT/SIGTERM while the handlers of
 * qs_catch_signals are installed: they set a flag and then call the handlers they replaced,
 * Python's). run_steps looks at the flag before every macro step and returns 2 with the step
 * it did not run in last_step; each step is bounded (no unit takes more than the inner
 * intervals its check_step allows), so a signal stops a long call within one macro step.
 *
 * C99 with POSIX sigaction, libm only. Built on first use by quadsim.orchestrator.cosim.compiled.
 */
#if !defined(_WIN32) && !defined(_POSIX_C_SOURCE)
#define _POSIX_C_SOURCE 200809L
#endif
#include <math.h>
#include <signal.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "qs_model.h"

typedef int (*qs_set_real_fn)(void *c, const unsigned *vr, size_t n, const double *v);
typedef int (*qs_get_real_fn)(void *c, const unsigned *vr, size_t n, double *v);
typedef int (*qs_do_step_fn)(void *c, double t, double h, int no_prior);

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
    long n;    /* decimation factor */
    long n_in; /* Real inputs: value references and their source in the buffer */
    const unsigned *in_vr;
    const long *in_src;
    double *inbuf;
    long n_out; /* Real outputs read into buffer[out_off .. out_off + n_out) */
    const unsigned *out_vr;
    long out_off;
} qs_unit;

/* The arguments of qs_run and qs_step_many, in one struct (mirrored in ctypes and checked
 * against qs_layout below, as qs_unit is). In: every field but those marked out. */
typedef struct qs_run_args {
    qs_unit *units; /* n_units per vehicle */
    long n_units;
    long n_vehicles;   /* qs_step_many: vehicle i owns units[i*n_units ..] */
    const long *order; /* the Gauss-Seidel order (positions in units) */
    int jacobi;        /* nonzero: Jacobi, else Gauss-Seidel in `order` */
    double *buf;       /* the output buffer; qs_step_many: n_buf doubles a vehicle */
    long n_buf;
    long k0, k1, n_total; /* qs_run: steps k0 .. k1 - 1 of a run of n_total */
    double t0, h;         /* start time and macro step, s */
    const long *rec_idx;  /* recorded positions in buf */
    long n_rec;
    long every;  /* a row every this many steps, and after the last */
    double *rec; /* rows (time, then the n_rec values), or NULL */
    long n_rows; /* qs_step_many: rows a vehicle */
    long rows;   /* out: rows written (qs_run) */
    char *msg;   /* out: the failure's message */
    size_t msg_len;
    long failed;         /* out: the failing unit (within its vehicle) */
    long failed_vehicle; /* out: the failing vehicle (qs_step_many) */
    long last_step;      /* out: the macro step being run (the failing one) */
} qs_run_args;

/* Sizes and field offsets of the structs Python mirrors with ctypes: the loader
 * (quadsim.orchestrator.cosim.compiled) refuses the library when a mirror disagrees. */
typedef struct qs_field {
    const char *type;  /* struct name; NULL ends the table */
    const char *field; /* "" for the struct's own size */
    size_t offset;
    size_t size;
} qs_field;

#define QS_SIZE(T)                                                                                 \
    {                                                                                              \
#T, "", 0, sizeof(T)                                                                       \
    }
#define QS_FIELD(T, f)                                                                             \
    {                                                                                              \
#T, #f, offsetof(T, f), sizeof(((T *)0)->f)                                                \
    }

const qs_field qs_layout[] = {QS_SIZE(qs_model),
                              QS_FIELD(qs_model, name),
                              QS_FIELD(qs_model, n_vars),
                              QS_FIELD(qs_model, extra_size),
                              QS_FIELD(qs_model, initialize),
                              QS_FIELD(qs_model, step),
                              QS_FIELD(qs_model, outputs),
                              QS_FIELD(qs_model, check_step),
                              QS_SIZE(qs_unit),
                              QS_FIELD(qs_unit, model),
                              QS_FIELD(qs_unit, v),
                              QS_FIELD(qs_unit, extra),
                              QS_FIELD(qs_unit, dirty),
                              QS_FIELD(qs_unit, time),
                              QS_FIELD(qs_unit, component),
                              QS_FIELD(qs_unit, set_real),
                              QS_FIELD(qs_unit, get_real),
                              QS_FIELD(qs_unit, do_step),
                              QS_FIELD(qs_unit, n),
                              QS_FIELD(qs_unit, n_in),
                              QS_FIELD(qs_unit, in_vr),
                              QS_FIELD(qs_unit, in_src),
                              QS_FIELD(qs_unit, inbuf),
                              QS_FIELD(qs_unit, n_out),
                              QS_FIELD(qs_unit, out_vr),
                              QS_FIELD(qs_unit, out_off),
                              QS_SIZE(qs_run_args),
                              QS_FIELD(qs_run_args, units),
                              QS_FIELD(qs_run_args, n_units),
                              QS_FIELD(qs_run_args, n_vehicles),
                              QS_FIELD(qs_run_args, order),
                              QS_FIELD(qs_run_args, jacobi),
                              QS_FIELD(qs_run_args, buf),
                              QS_FIELD(qs_run_args, n_buf),
                              QS_FIELD(qs_run_args, k0),
                              QS_FIELD(qs_run_args, k1),
                              QS_FIELD(qs_run_args, n_total),
                              QS_FIELD(qs_run_args, t0),
                              QS_FIELD(qs_run_args, h),
                              QS_FIELD(qs_run_args, rec_idx),
                              QS_FIELD(qs_run_args, n_rec),
                              QS_FIELD(qs_run_args, every),
                              QS_FIELD(qs_run_args, rec),
                              QS_FIELD(qs_run_args, n_rows),
                              QS_FIELD(qs_run_args, rows),
                              QS_FIELD(qs_run_args, msg),
                              QS_FIELD(qs_run_args, msg_len),
                              QS_FIELD(qs_run_args, failed),
                              QS_FIELD(qs_run_args, failed_vehicle),
                              QS_FIELD(qs_run_args, last_step),
                              {NULL, NULL, 0, 0}};

/* ---- stopping ---------------------------------------------------------------------------- */

static volatile sig_atomic_t qs_stop;

/* Ask the running (or next) qs_run to stop before its next macro step. */
void qs_request_stop(void) { qs_stop = 1; }

/* Forget a stop request. */
void qs_clear_stop(void) { qs_stop = 0; }

#ifndef _WIN32
static const int QS_SIGNALS[2] = {SIGINT, SIGTERM};
static struct sigaction qs_previous[2];
static int qs_caught;

/* The flag, then the handler this one replaced (Python's records the signal for its own). */
static void qs_on_signal(int sig, siginfo_t *info, void *context)
{
    int i;
    qs_stop = 1;
    for (i = 0; i < 2; ++i) {
        const struct sigaction *p = &qs_previous[i];
        if (QS_SIGNALS[i] != sig)
            continue;
        if (p->sa_flags & SA_SIGINFO)
            p->sa_sigaction(sig, info, context);
        else if (p->sa_handler != SIG_DFL && p->sa_handler != SIG_IGN)
            p->sa_handler(sig);
    }
}
#endif

/* Install the stop handlers for SIGINT and SIGTERM (the flag cleared); 0, or -1 if they could
 * not be installed (Windows: none, qs_request_stop only). */
int qs_catch_signals(void)
{
#ifndef _WIN32
    int i;
    struct sigaction sa;
    qs_stop = 0;
    if (qs_caught)
        return 0;
    memset(&sa, 0, sizeof sa);
    sa.sa_sigaction = qs_on_signal;
    sa.sa_flags = SA_SIGINFO;
    sigemptyset(&sa.sa_mask);
    for (i = 0; i < 2; ++i)
        if (sigaction(QS_SIGNALS[i], &sa, &qs_previous[i]) != 0)
            return -1;
    qs_caught = 1;
    return 0;
#else
    qs_stop = 0;
    return -1;
#endif
}

/* Put back the handlers qs_catch_signals replaced; the stop request is forgotten. */
void qs_release_signals(void)
{
#ifndef _WIN32
    int i;
    if (!qs_caught)
        return;
    for (i = 0; i < 2; ++i)
        sigaction(QS_SIGNALS[i], &qs_previous[i], NULL);
    qs_caught = 0;
#endif
    qs_stop = 0;
}

/* ---- the exchange ------------------------------------------------------------------------- */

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
                snprintf(msg, len, "input value reference %u is not finite (%g)", u->in_vr[i],
                         u->inbuf[i]);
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
        if (u->model->check_step != NULL && u->model->check_step(u->v, h, msg, len))
            return 1;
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
int qs_initial_exchange(qs_unit *units, long n_units, const long *order, double *buf, char *msg,
                        size_t len, long *failed)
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

/* Steps of one vehicle: units us, buffer buf, k = k0 .. k1 - 1 from t_k = t0 + k*h. A row
 * (time, then buf[rec_idx[..]]) is written to rec after every `every`-th step and after step
 * n_total - 1; *rows counts them. Returns 0, or 1 with the failing unit in a->failed and its
 * message in a->msg; a->last_step holds the step being run (the failing one); or 2 when asked
 * to stop (qs_request_stop, a caught signal) before step a->last_step. */
static int run_steps(qs_run_args *a, qs_unit *us, double *buf, long k0, long k1, double *rec,
                     long *rows)
{
    long k, j, r;
    char *msg = a->msg;
    const size_t len = a->msg_len;
    for (k = k0; k < k1; ++k) {
        a->last_step = k;
        if (qs_stop)
            return 2;
        const double t = a->t0 + (double)k * a->h;
        const long k1s = k + 1;
        if (a->jacobi) {
            for (j = 0; j < a->n_units; ++j) {
                qs_unit *u = &us[j];
                if (k % u->n == 0) {
                    if (set_inputs(u, buf, msg, len) ||
                        do_step(u, t, (double)u->n * a->h, msg, len)) {
                        a->failed = j;
                        return 1;
                    }
                }
            }
            for (j = 0; j < a->n_units; ++j) {
                qs_unit *u = &us[j];
                if (k1s % u->n == 0 && get_outputs(u, buf, msg, len)) {
                    a->failed = j;
                    return 1;
                }
            }
        } else {
            for (j = 0; j < a->n_units; ++j) {
                qs_unit *u = &us[a->order[j]];
                if (k % u->n == 0) {
                    if (set_inputs(u, buf, msg, len) ||
                        do_step(u, t, (double)u->n * a->h, msg, len)) {
                        a->failed = a->order[j];
                        return 1;
                    }
                }
                if (k1s % u->n == 0 && get_outputs(u, buf, msg, len)) {
                    a->failed = a->order[j];
                    return 1;
                }
            }
        }
        if (rec != NULL && (k1s % a->every == 0 || k1s == a->n_total)) {
            double *row = rec + (*rows) * (a->n_rec + 1);
            row[0] = a->t0 + (double)k1s * a->h;
            for (r = 0; r < a->n_rec; ++r)
                row[r + 1] = buf[a->rec_idx[r]];
            ++*rows;
        }
    }
    return 0;
}

/* Macro steps a->k0 .. a->k1 - 1 of one vehicle (a->units, a->buf); rows to a->rec, counted
 * in a->rows. Returns 0, or 1 (see run_steps). */
int qs_run(qs_run_args *a)
{
    return run_steps(a, a->units, a->buf, a->k0, a->k1, a->rec, &a->rows);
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

/* Many independent vehicles (a fleet: quadsim.orchestrator.cosim.vehicles), each initialised
 * by the caller and given its initial exchange by qs_exchange_many. Vehicle i (units
 * a->units + i*n_units, buffer a->buf + i*n_buf) makes n macro steps from its own step k[i],
 * which advances, unless failed[i] >= 0 (a failed vehicle stays where it stopped). With
 * a->rec, its rows go to rec + i*n_rows*(n_rec+1) as in qs_run. Returns the vehicles that failed in
 * this call: each one's unit in failed[i], its failing step in k[i]; the first one in
 * a->failed_vehicle, its message in a->msg; or -1 when the stop flag (a signal) stopped the
 * call, each vehicle at its own step in k[]. */
long qs_step_many(qs_run_args *a, long *k, long *failed, long n)
{
    long i, count = 0;
    char scratch[256];
    char *first_msg = a->msg;
    const size_t first_len = a->msg_len;
    a->failed_vehicle = -1;
    for (i = 0; i < a->n_vehicles; ++i) {
        qs_unit *us = a->units + i * a->n_units;
        double *b = a->buf + i * a->n_buf;
        double *r = a->rec != NULL ? a->rec + i * a->n_rows * (a->n_rec + 1) : NULL;
        long rows = 0;
        if (failed[i] >= 0)
            continue;
        const int status = run_steps(a, us, b, k[i], k[i] + n, r, &rows);
        if (status == 2) { /* the stop flag: vehicle i is at a->last_step, the rest unmoved */
            k[i] = a->last_step;
            a->msg = first_msg;
            a->msg_len = first_len;
            return -1;
        }
        if (status) {
            failed[i] = a->failed;
            k[i] = a->last_step;
            if (count++ == 0) {
                a->failed_vehicle = i;
                a->msg = scratch;
                a->msg_len = sizeof scratch;
            }
            continue;
        }
        k[i] += n;
    }
    a->msg = first_msg;
    a->msg_len = first_len;
    return count;
}

/* The initial exchange of the vehicles listed in which[0 .. n_which) (a fleet's set-up and
 * its resets). Returns the vehicles that failed: the unit in failed[vehicle]. */
long qs_exchange_many(qs_run_args *a, const long *which, long n_which, long *failed)
{
    long j, count = 0;
    for (j = 0; j < n_which; ++j) {
        const long i = which[j];
        failed[i] = -1;
        if (qs_initial_exchange(a->units + i * a->n_units, a->n_units, a->order,
                                a->buf + i * a->n_buf, a->msg, a->msg_len, &failed[i]))
            ++count;
    }
    return count;
}

/* Initialise units[which[j]*stride] for the listed vehicles (a fleet's units of one component
 * whose parameters differ from the template's). Returns 0, or 1 with the vehicle in *failed. */
int qs_initialize_many(qs_unit *units, long stride, const long *which, long n_which, double t0,
                       char *msg, size_t len, long *failed)
{
    long j, unit;
    for (j = 0; j < n_which; ++j) {
        if (qs_initialize(&units[which[j] * stride], 1, t0, msg, len, &unit)) {
            *failed = which[j];
            return 1;
        }
    }
    return 0;
}

/* Recompute the stale feedthrough outputs of count units, stride apart (one component of
 * every vehicle of a fleet, before its outputs are read). */
void qs_refresh_many(qs_unit *units, long count, long stride)
{
    long i;
    for (i = 0; i < count; ++i)
        qs_refresh(&units[i * stride]);
}
