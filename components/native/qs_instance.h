/* qs_instance.h: what the FMI 2.0 and FMI 3.0 wrappers (fmi2_wrapper.c, fmi3/fmi3_wrapper.c)
 * share over one qs_model: the instance, its state machine, logging, the checks of a set, the
 * parameter checks and initialize() (qs_params.h), the recomputation of the outputs, a step,
 * and the FMU-state block. C99, header of static functions: each wrapper includes it once,
 * after defining the FMI-version-specific names it uses:
 *
 *     qs_status, QS_OK, QS_WARNING, QS_DISCARD, QS_ERR, QS_FATAL   the status type and codes
 *     qs_vr                                     the value-reference type
 *     qs_logger, qs_env                         the logger callback and its environment
 *     QS_INSTANCE_MAGIC, QS_STATE_TAG           the marks of a live instance and state
 *     QS_STATE_NAMES                            the names of the five machine states
 *     QS_ERROR_STATE_CALLS                      the calls allowed in the error state (text)
 *     QS_TOKEN_WORD                             "GUID" or "instantiation token"
 *     QS_STATE_ARG                              "FMUstate" or "FMUState" (the argument name)
 *
 * and defining after it the one call into its importer's logger:
 *
 *     static void qs_emit(const qs_instance *in, qs_status status, const char *category,
 *                         const char *text);
 *
 * Machine states: instantiated, initializationMode, step (stepComplete / StepMode), terminated,
 * error. Any error puts the instance in the error state.
 *
 * FMU state. A saved state is one data-only block, the serialised form itself (so serialising
 * is a copy and deserialising a check and a copy). Layout, in the byte order of the machine
 * that wrote it:
 *
 *     offset  size  content
 *          0     8  magic "QSFMUST\0"
 *          8     4  format version (1)
 *         12     4  byte-order mark 0x01020304 (a state of another byte order is refused)
 *         16    48  the FMU's GUID (FMI 3.0: instantiation token), NUL padded
 *         64     8  number of variables
 *         72     8  size of the model's extra block
 *         80     4  machine state (instantiated, initializationMode, step, terminated)
 *         84     4  flags (bit 0: outputs to recompute, bit 1: initialisation to redo)
 *         88     8  start time (double)
 *         96     8  current time (double)
 *        104  8*nv  the variable array (doubles)
 *          .    ne  the model's extra block
 *          .     8  FNV-1a 64-bit checksum of every byte before it
 *
 * Setting or deserialising refuses (logged) a block that is too short or too long, has another
 * magic, version or byte order, another FMU's GUID or token, other sizes, a wrong checksum (a
 * corrupted or edited copy), an unknown machine state or a non-finite time. Setting a state
 * restores the machine state it was taken in (a rollback out of the error state included).
 *
 * Logging. Errors are always sent to the importer's logger (category logStatusError);
 * warnings only with logging on and their category (logStatusWarning or logAll) enabled by
 * SetDebugLogging (no category named: all).
 *
 * Live pointers. Every instance and every FMU state this FMU made is listed in a registry (a
 * growable array of pointers, guarded by a lock: instances may live in several threads) until
 * it is freed, and a pointer an importer passes in is used only when listed: a freed, foreign
 * or made-up pointer (a double free included) is refused without reading the memory behind
 * it. The magic numbers inside stay as a second check.
 *
 * Memory comes from calloc/free. */
#ifndef QS_INSTANCE_H
#define QS_INSTANCE_H

#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "qs_fmu.h"
#include "qs_base.h"
#include "qs_params.h"

#ifdef _WIN32
#include <windows.h>
static SRWLOCK qs_lock = SRWLOCK_INIT;
#define QS_LOCK() AcquireSRWLockExclusive(&qs_lock)
#define QS_UNLOCK() ReleaseSRWLockExclusive(&qs_lock)
#else
#include <pthread.h>
static pthread_mutex_t qs_lock = PTHREAD_MUTEX_INITIALIZER;
#define QS_LOCK() pthread_mutex_lock(&qs_lock)
#define QS_UNLOCK() pthread_mutex_unlock(&qs_lock)
#endif

/* ---- the registry of live pointers (instances, FMU states) -------------------------------- */

typedef struct qs_registry {
    void **p;
    size_t n, cap;
} qs_registry;

static qs_registry qs_live_instances, qs_live_states;

/* Add p to r: 0, or 1 when out of memory. */
static int qs_register(qs_registry *r, void *p)
{
    int failed = 0;
    QS_LOCK();
    if (r->n == r->cap) {
        size_t cap = r->cap ? 2 * r->cap : 16;
        void **grown = (void **)realloc(r->p, cap * sizeof *grown);
        if (grown == NULL)
            failed = 1;
        else {
            r->p = grown;
            r->cap = cap;
        }
    }
    if (!failed)
        r->p[r->n++] = p;
    QS_UNLOCK();
    return failed;
}

/* Is p listed in r? With take: also remove it (so two frees of p cannot both find it). */
static int qs_listed(qs_registry *r, const void *p, int take)
{
    size_t i;
    int found = 0;
    if (p == NULL)
        return 0;
    QS_LOCK();
    for (i = r->n; i-- > 0;) {
        if (r->p[i] == p) {
            found = 1;
            if (take)
                r->p[i] = r->p[--r->n];
            break;
        }
    }
    if (take && r->n == 0) {
        free(r->p);
        r->p = NULL;
        r->cap = 0;
    }
    QS_UNLOCK();
    return found;
}

#define QS_MSG_LEN 1024
#define QS_GUID_FIELD 48

static const char QS_STATE_MAGIC[8] = {'Q', 'S', 'F', 'M', 'U', 'S', 'T', '\0'};
#define QS_STATE_VERSION 1u
#define QS_BYTE_ORDER 0x01020304u
#define QS_HEADER_SIZE 104u

enum qs_machine { QS_INSTANTIATED = 0, QS_INIT = 1, QS_STEP = 2, QS_TERMINATED = 3, QS_ERROR = 4 };

#define M_INSTANTIATED (1u << QS_INSTANTIATED)
#define M_INIT (1u << QS_INIT)
#define M_STEP (1u << QS_STEP)
#define M_TERMINATED (1u << QS_TERMINATED)
#define M_ERROR (1u << QS_ERROR)
#define M_ANY (M_INSTANTIATED | M_INIT | M_STEP | M_TERMINATED | M_ERROR)
#define QS_GET_STATES (M_INIT | M_STEP | M_TERMINATED | M_ERROR)
#define QS_SET_STATES (M_INSTANTIATED | M_INIT | M_STEP)

/* logging categories of the model description */
enum { CAT_WARNING, CAT_DISCARD, CAT_ERROR, CAT_FATAL, CAT_ALL, N_CATS };
static const char *const QS_CATEGORIES[N_CATS] = {"logStatusWarning", "logStatusDiscard",
                                                  "logStatusError", "logStatusFatal", "logAll"};

typedef struct qs_instance {
    uint32_t magic;
    qs_logger logger;
    qs_env env;
    char *name;
    int logging_on;
    int category_on[N_CATS];
    int state;
    double t0;
    double time;
    int dirty;      /* step state: an input or tunable parameter changed since the outputs */
    int init_dirty; /* instantiated/initializationMode: initialize() must run before a get */
    double *v;
    unsigned char *extra;
    double *scratch_v;
    unsigned char *scratch_extra;
    char msg[QS_MSG_LEN];
} qs_instance;

typedef struct qs_state {
    uint64_t tag;
    size_t size;
    unsigned char data[]; /* the serialised block */
} qs_state;

static void qs_emit(const qs_instance *in, qs_status status, const char *category,
                    const char *text);

/* ---- logging ----------------------------------------------------------------------------- */

static void qs_log(qs_instance *in, qs_status status, const char *fmt, ...)
{
    char text[QS_MSG_LEN + 256];
    va_list ap;
    int cat;
    if (in == NULL || in->logger == NULL)
        return;
    switch (status) {
    case QS_WARNING: cat = CAT_WARNING; break;
    case QS_DISCARD: cat = CAT_DISCARD; break;
    case QS_ERR: cat = CAT_ERROR; break;
    case QS_FATAL: cat = CAT_FATAL; break;
    default: cat = CAT_ALL; break;
    }
    if (status != QS_ERR && status != QS_FATAL &&
        !(in->logging_on && (in->category_on[cat] || in->category_on[CAT_ALL])))
        return;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    qs_emit(in, status, QS_CATEGORIES[cat], text);
}

/* Log an error "<instance>: <text>", enter the error state, return the error status. */
static qs_status qs_fail(qs_instance *in, const char *fmt, ...)
{
    char text[QS_MSG_LEN + 128];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    qs_log(in, QS_ERR, "%s: %s", in->name, text);
    in->state = QS_ERROR;
    return QS_ERR;
}

/* The instance, or NULL when c is not a live instance of this FMU (the registry is read first:
 * a freed pointer's memory is never touched). */
static qs_instance *qs_get(void *c)
{
    qs_instance *in = (qs_instance *)c;
    if (!qs_listed(&qs_live_instances, c, 0) || in->magic != QS_INSTANCE_MAGIC)
        return NULL;
    return in;
}

/* FreeInstance: the instance taken off the registry (NULL when c is not a live one). */
static qs_instance *qs_take(void *c)
{
    qs_instance *in = (qs_instance *)c;
    if (!qs_listed(&qs_live_instances, c, 1) || in->magic != QS_INSTANCE_MAGIC)
        return NULL;
    return in;
}

/* An error (logged) unless the instance's state is in `allowed`. */
static int qs_state_ok(qs_instance *in, unsigned allowed, const char *call)
{
    if ((1u << in->state) & allowed)
        return 1;
    if (in->state == QS_ERROR)
        qs_fail(in, "%s is not allowed in state error (an earlier call failed; only %s are)", call,
                QS_ERROR_STATE_CALLS);
    else
        qs_fail(in, "%s is not allowed in state %s", call, QS_STATE_NAMES[in->state]);
    return 0;
}

#define QS_ENTER(c, allowed, call)                                                                 \
    qs_instance *in = qs_get(c);                                                                   \
    if (in == NULL)                                                                                \
        return QS_ERR;                                                                             \
    if (!qs_state_ok(in, (allowed), (call)))                                                       \
    return QS_ERR

/* SetDebugLogging: the named categories (none named: all) and the switch. */
static qs_status qs_set_debug_logging(qs_instance *in, int logging_on, size_t n,
                                      const char *const categories[], const char *call)
{
    size_t i;
    int k;
    if (n > 0 && categories == NULL)
        return qs_fail(in, "%s: the category array is NULL", call);
    for (i = 0; i < n; ++i) {
        int found = 0;
        for (k = 0; k < N_CATS; ++k)
            if (categories[i] != NULL && strcmp(categories[i], QS_CATEGORIES[k]) == 0)
                found = 1;
        if (!found)
            return qs_fail(in,
                           "%s: unknown log category '%s' (known: "
                           "logStatusWarning, logStatusDiscard, logStatusError, "
                           "logStatusFatal, logAll)",
                           call, categories[i] ? categories[i] : "(null)");
    }
    in->logging_on = logging_on ? 1 : 0;
    for (k = 0; k < N_CATS; ++k)
        in->category_on[k] = (n == 0) ? 1 : 0;
    for (i = 0; i < n; ++i)
        for (k = 0; k < N_CATS; ++k)
            if (strcmp(categories[i], QS_CATEGORIES[k]) == 0)
                in->category_on[k] = 1;
    return QS_OK;
}

/* ---- parameters, start values, outputs ---------------------------------------------------- */

static const char *qs_causality_name(char c)
{
    switch (c) {
    case 'p': return "parameter";
    case 'c': return "calculatedParameter";
    case 'i': return "input";
    case 'o': return "output";
    case 'l': return "local";
    case 't': return "independent";
    default: return "unknown";
    }
}

/* The generic parameter checks (quadsim.components.units.check_params, qs_params.h) on array
 * v, over the glue's tables. */
static int qs_check_parameters(const double *v, char *msg, size_t len)
{
    const qs_param_table t = {
        QS_FMU.n_vars,  QS_FMU.type,        QS_FMU.causality, QS_FMU.names,   QS_FMU.constraint,
        QS_FMU.options, QS_FMU.option_text, QS_FMU.minimum,   QS_FMU.maximum, QS_FMU.range_text};
    return qs_check_params(&t, v, msg, len);
}

/* Generic checks, then the model's initialize(), on the given arrays at the start time. */
static int qs_prepare(qs_instance *in, double *v, unsigned char *extra)
{
    const qs_model *m = QS_FMU.model;
    in->msg[0] = '\0';
    if (qs_check_parameters(v, in->msg, sizeof in->msg))
        return 1;
    if (m->extra_size)
        memset(extra, 0, m->extra_size);
    if (m->initialize(v, extra, in->t0, in->msg, sizeof in->msg)) {
        if (in->msg[0] == '\0')
            snprintf(in->msg, sizeof in->msg, "the model refused its parameters");
        return 1;
    }
    return 0;
}

static void qs_load_start(qs_instance *in)
{
    memcpy(in->v, QS_FMU.start, QS_FMU.n_vars * sizeof(double));
    if (QS_FMU.model->extra_size)
        memset(in->extra, 0, QS_FMU.model->extra_size);
    in->t0 = 0.0;
    in->time = 0.0;
    in->dirty = 0;
    in->init_dirty = 1;
}

/* Before a get of vr[0..nvr) (each checked, n_vars being the independent variable of FMI 3.0):
 * bring the outputs and locals up to date when one of them is asked for (an error when they
 * cannot be computed); parameters and inputs are read as set. */
static qs_status qs_refresh(qs_instance *in, const qs_vr vr[], size_t nvr, const char *call)
{
    size_t i;
    int computed = 0;
    for (i = 0; i < nvr && !computed; ++i) {
        char c = vr[i] >= QS_FMU.n_vars ? 't' : QS_FMU.causality[vr[i]];
        computed = c == 'o' || c == 'l' || c == 'c';
    }
    if (!computed)
        return QS_OK;
    if (in->state == QS_INIT && in->init_dirty) {
        if (qs_prepare(in, in->v, in->extra))
            return qs_fail(in, "%s: %s", call, in->msg);
        in->init_dirty = 0;
    } else if (in->state == QS_STEP && in->dirty) {
        if (QS_FMU.model->outputs != NULL)
            QS_FMU.model->outputs(in->v, in->extra, in->time);
        in->dirty = 0;
    }
    return QS_OK;
}

/* May variable vr (< n_vars) be set in the current state? */
static qs_status qs_check_settable(qs_instance *in, qs_vr vr, const char *call)
{
    char c = QS_FMU.causality[vr];
    char var = QS_FMU.variability[vr];
    const char *name = QS_FMU.names[vr];
    if (c == 'i')
        return QS_OK;
    if (c == 'p' && var != 'k') {
        if (in->state == QS_STEP && var != 't')
            return qs_fail(in,
                           "%s: parameter %s is fixed and cannot be set after "
                           "initialisation",
                           call, name);
        return QS_OK;
    }
    return qs_fail(in, "%s: variable %s is %s (%s) and cannot be set", call, name,
                   qs_causality_name(c), var == 'k' ? "constant" : "computed by the FMU");
}

/* Store checked values; in the step state a changed tunable parameter is first checked on a
 * scratch copy (initialize() on the copy, the live state untouched). */
static qs_status qs_store(qs_instance *in, const qs_vr vr[], size_t nvr, const double *values,
                          const char *call)
{
    size_t i;
    int tunable = 0;
    if (in->state == QS_STEP) {
        for (i = 0; i < nvr; ++i)
            if (QS_FMU.causality[vr[i]] == 'p' && values[i] != in->v[vr[i]])
                tunable = 1;
    }
    if (tunable) {
        memcpy(in->scratch_v, in->v, QS_FMU.n_vars * sizeof(double));
        for (i = 0; i < nvr; ++i)
            in->scratch_v[vr[i]] = values[i];
        if (qs_prepare(in, in->scratch_v, in->scratch_extra))
            return qs_fail(in, "%s: %s", call, in->msg);
    }
    for (i = 0; i < nvr; ++i) {
        if (in->v[vr[i]] != values[i]) {
            in->v[vr[i]] = values[i];
            in->dirty = 1;
        }
    }
    if (in->state != QS_STEP)
        in->init_dirty = 1;
    return QS_OK;
}

/* ---- instances ---------------------------------------------------------------------------- */

static void qs_release(qs_instance *in)
{
    if (in == NULL)
        return;
    in->magic = 0;
    free(in->name);
    free(in->v);
    free(in->extra);
    free(in->scratch_v);
    free(in->scratch_extra);
    free(in);
}

/* The stand-in instance that logs the refusals of an instantiation. */
static void qs_temporary(qs_instance *tmp, qs_logger logger, qs_env env, const char *name)
{
    memset(tmp, 0, sizeof *tmp);
    tmp->logger = logger;
    tmp->env = env;
    tmp->name = (char *)(name && name[0] ? name : "?");
}

/* The first and last refusals of an instantiation (logged through tmp, 1): an empty instance
 * name, and a model whose variable count is not its description's. */
static int qs_refuse_name(qs_instance *tmp, const char *name, const char *call)
{
    if (name != NULL && name[0] != '\0')
        return 0;
    qs_log(tmp, QS_ERR, "%s: %s: the instance name is empty", QS_FMU.model->name, call);
    return 1;
}

static int qs_refuse_model(qs_instance *tmp, const char *name, const char *call)
{
    const qs_model *m = QS_FMU.model;
    if (m->n_vars == QS_FMU.n_vars)
        return 0;
    qs_log(tmp, QS_ERR, "%s: %s: the model has %u variables, its description %u", name, call,
           (unsigned)m->n_vars, (unsigned)QS_FMU.n_vars);
    return 1;
}

static qs_instance *qs_allocate(const char *name)
{
    size_t extra = QS_FMU.model->extra_size ? QS_FMU.model->extra_size : 1;
    size_t nv = QS_FMU.n_vars ? QS_FMU.n_vars : 1;
    qs_instance *in = (qs_instance *)calloc(1, sizeof *in);
    if (in == NULL)
        return NULL;
    in->name = (char *)malloc(strlen(name) + 1);
    in->v = (double *)calloc(nv, sizeof(double));
    in->scratch_v = (double *)calloc(nv, sizeof(double));
    in->extra = (unsigned char *)calloc(1, extra);
    in->scratch_extra = (unsigned char *)calloc(1, extra);
    if (in->name == NULL || in->v == NULL || in->scratch_v == NULL || in->extra == NULL ||
        in->scratch_extra == NULL) {
        qs_release(in);
        return NULL;
    }
    strcpy(in->name, name);
    return in;
}

/* A new instance in state instantiated with the start values, logging as tmp does; NULL
 * (logged through tmp) when out of memory. */
static qs_instance *qs_new_instance(qs_instance *tmp, const char *name, int logging_on,
                                    const char *call)
{
    int k;
    qs_instance *in = qs_allocate(name);
    if (in != NULL && qs_register(&qs_live_instances, in)) {
        qs_release(in);
        in = NULL;
    }
    if (in == NULL) {
        qs_log(tmp, QS_ERR, "%s: %s: out of memory", name, call);
        return NULL;
    }
    in->magic = QS_INSTANCE_MAGIC;
    in->logger = tmp->logger;
    in->env = tmp->env;
    in->logging_on = logging_on ? 1 : 0;
    for (k = 0; k < N_CATS; ++k)
        in->category_on[k] = 1;
    in->state = QS_INSTANTIATED;
    qs_load_start(in);
    return in;
}

/* ---- initialisation, stepping ------------------------------------------------------------- */

/* The experiment's times (a finite start, a stop not before it), the start time set. */
static qs_status qs_set_times(qs_instance *in, double start, int stop_defined, double stop,
                              const char *call)
{
    char num[64];
    if (!isfinite(start)) {
        qs_format_double(num, sizeof num, start);
        return qs_fail(in, "%s: start time %s is not a finite number", call, num);
    }
    if (stop_defined && !(stop >= start)) {
        qs_format_double(num, sizeof num, stop);
        return qs_fail(in, "%s: stop time %s is before the start time", call, num);
    }
    in->t0 = start;
    in->time = start;
    in->init_dirty = 1;
    return QS_OK;
}

/* Leaving initializationMode: the parameter checks and initialize(), then the step state. */
static qs_status qs_exit_initialization(qs_instance *in)
{
    if (qs_prepare(in, in->v, in->extra))
        return qs_fail(in, "%s", in->msg);
    in->state = QS_STEP;
    in->time = in->t0;
    in->dirty = 0;
    in->init_dirty = 0;
    return QS_OK;
}

/* How far (relative to the larger of |t| and the instance's time) a communication point may lie
 * from where the last step ended: a master computing t_k = t0 + k*h and an FMU adding h to
 * t_(k-1) differ by a few units in the last place (2.2e-16 relative each), never by 1e-9; a
 * point off by more is a step back in time or a jump ahead. */
#define QS_TIME_RTOL 1e-9

/* A communication point that is not where the last step ended (or the start time): an error. */
static qs_status qs_check_time(qs_instance *in, double t, double h, const char *call)
{
    char nt[64], nh[64], now[64];
    const double scale = fabs(t) > fabs(in->time) ? fabs(t) : fabs(in->time);
    if (fabs(t - in->time) <= QS_TIME_RTOL * scale)
        return QS_OK;
    qs_format_double(nt, sizeof nt, t);
    qs_format_double(nh, sizeof nh, h);
    qs_format_double(now, sizeof now, in->time);
    return qs_fail(in,
                   "%s(t=%s, h=%s): the communication point is not where the last step ended "
                   "(t = %s): %s",
                   call, nt, nh, now, t < in->time ? "a step back in time" : "a jump ahead");
}

/* A step of too many inner intervals (the model's check_step): refused with an error status
 * and logged, the instance left as it was (still usable with a shorter step). */
static qs_status qs_check_inner_steps(qs_instance *in, double t, double h, const char *call)
{
    char nt[64], nh[64];
    if (QS_FMU.model->check_step == NULL ||
        !QS_FMU.model->check_step(in->v, h, in->msg, sizeof in->msg))
        return QS_OK;
    qs_format_double(nt, sizeof nt, t);
    qs_format_double(nh, sizeof nh, h);
    qs_log(in, QS_ERR, "%s: %s(t=%s, h=%s) refused: %s", in->name, call, nt, nh, in->msg);
    return QS_ERR;
}

/* DoStep(t, h): step(v, extra, t, h) with t the importer's communication point; h <= 0, a
 * non-finite t or h, or a t other than where the last step ended is an error; a step of too
 * many inner intervals is refused (the instance stays usable). The instance's time becomes
 * t + h. */
static qs_status qs_do_step(qs_instance *in, double t, double h, const char *call)
{
    char nt[64], nh[64];
    if (!(h > 0.0) || !isfinite(h) || !isfinite(t)) {
        qs_format_double(nt, sizeof nt, t);
        qs_format_double(nh, sizeof nh, h);
        return qs_fail(in,
                       "%s(t=%s, h=%s): the step size must be a finite number "
                       "> 0 at a finite time",
                       call, nt, nh);
    }
    if (qs_check_time(in, t, h, call) != QS_OK || qs_check_inner_steps(in, t, h, call) != QS_OK)
        return QS_ERR;
    in->msg[0] = '\0';
    if (QS_FMU.model->step(in->v, in->extra, t, h, in->msg, sizeof in->msg)) {
        qs_format_double(nt, sizeof nt, t);
        qs_format_double(nh, sizeof nh, h);
        return qs_fail(in, "doStep(t=%s, h=%s) failed: %s", nt, nh,
                       in->msg[0] ? in->msg : "the model's step failed");
    }
    in->time = t + h;
    in->dirty = 0;
    return QS_OK;
}

/* ---- FMU state ---------------------------------------------------------------------------- */

static size_t qs_state_size(void)
{
    return QS_HEADER_SIZE + QS_FMU.n_vars * sizeof(double) + QS_FMU.model->extra_size + 8u;
}

static uint64_t qs_fnv1a(const unsigned char *p, size_t n)
{
    uint64_t h = 14695981039346656037ull;
    size_t i;
    for (i = 0; i < n; ++i) {
        h ^= p[i];
        h *= 1099511628211ull;
    }
    return h;
}

static void qs_put32(unsigned char *p, uint32_t x) { memcpy(p, &x, 4); }
static void qs_put64(unsigned char *p, uint64_t x) { memcpy(p, &x, 8); }
static uint32_t qs_get32(const unsigned char *p)
{
    uint32_t x;
    memcpy(&x, p, 4);
    return x;
}
static uint64_t qs_get64(const unsigned char *p)
{
    uint64_t x;
    memcpy(&x, p, 8);
    return x;
}
static double qs_getd(const unsigned char *p)
{
    double x;
    memcpy(&x, p, 8);
    return x;
}

static void qs_write_state(const qs_instance *in, unsigned char *p)
{
    size_t nv = QS_FMU.n_vars * sizeof(double);
    size_t ne = QS_FMU.model->extra_size;
    size_t body = QS_HEADER_SIZE + nv + ne;
    memset(p, 0, QS_HEADER_SIZE);
    memcpy(p, QS_STATE_MAGIC, 8);
    qs_put32(p + 8, QS_STATE_VERSION);
    qs_put32(p + 12, QS_BYTE_ORDER);
    strncpy((char *)p + 16, QS_FMU.guid, QS_GUID_FIELD - 1);
    qs_put64(p + 64, (uint64_t)QS_FMU.n_vars);
    qs_put64(p + 72, (uint64_t)ne);
    qs_put32(p + 80, (uint32_t)in->state);
    qs_put32(p + 84, (uint32_t)((in->dirty ? 1u : 0u) | (in->init_dirty ? 2u : 0u)));
    memcpy(p + 88, &in->t0, 8);
    memcpy(p + 96, &in->time, 8);
    memcpy(p + QS_HEADER_SIZE, in->v, nv);
    if (ne)
        memcpy(p + QS_HEADER_SIZE + nv, in->extra, ne);
    qs_put64(p + body, qs_fnv1a(p, body));
}

/* The header of a serialised state: 0 if it is one of this FMU's, else an error logged. */
static int qs_check_state_header(qs_instance *in, const unsigned char *p, size_t size,
                                 const char *call)
{
    char guid[QS_GUID_FIELD + 1];
    if (p == NULL) {
        qs_fail(in, "%s: the state is NULL", call);
        return 1;
    }
    if (size < QS_HEADER_SIZE || memcmp(p, QS_STATE_MAGIC, 8) != 0) {
        qs_fail(in, "%s: not a quadsim FMU state (%u bytes without its magic header)", call,
                (unsigned)size);
        return 1;
    }
    if (qs_get32(p + 8) != QS_STATE_VERSION) {
        qs_fail(in, "%s: state format version %u, this FMU reads version %u", call,
                (unsigned)qs_get32(p + 8), QS_STATE_VERSION);
        return 1;
    }
    if (qs_get32(p + 12) != QS_BYTE_ORDER) {
        qs_fail(in, "%s: the state was written on a machine of another byte order", call);
        return 1;
    }
    memcpy(guid, p + 16, QS_GUID_FIELD);
    guid[QS_GUID_FIELD] = '\0';
    if (strcmp(guid, QS_FMU.guid) != 0) {
        qs_fail(in, "%s: the state belongs to another FMU (" QS_TOKEN_WORD " %s, this FMU is %s)",
                call, guid, QS_FMU.guid);
        return 1;
    }
    return 0;
}

/* Check a serialised state; 0 if usable, else an error logged naming the defect. */
static int qs_check_state(qs_instance *in, const unsigned char *p, size_t size, const char *call)
{
    size_t expect = qs_state_size();
    uint32_t machine, flags;
    if (qs_check_state_header(in, p, size, call))
        return 1;
    if (qs_get64(p + 64) != (uint64_t)QS_FMU.n_vars ||
        qs_get64(p + 72) != (uint64_t)QS_FMU.model->extra_size || size != expect) {
        qs_fail(in,
                "%s: the state has the wrong size (%u bytes, %u variables, %u extra; "
                "expected %u bytes)",
                call, (unsigned)size, (unsigned)qs_get64(p + 64), (unsigned)qs_get64(p + 72),
                (unsigned)expect);
        return 1;
    }
    if (qs_get64(p + size - 8) != qs_fnv1a(p, size - 8)) {
        qs_fail(in, "%s: the state's checksum does not match (corrupted or modified)", call);
        return 1;
    }
    machine = qs_get32(p + 80);
    flags = qs_get32(p + 84);
    if (machine > QS_TERMINATED || flags > 3u) {
        qs_fail(in, "%s: the state has an unknown machine state %u (flags %u)", call,
                (unsigned)machine, (unsigned)flags);
        return 1;
    }
    if (!isfinite(qs_getd(p + 88)) || !isfinite(qs_getd(p + 96))) {
        qs_fail(in, "%s: the state's time is not a finite number", call);
        return 1;
    }
    return 0;
}

/* The state, or NULL when s is not a live state of this FMU (registry first, as qs_get). */
static qs_state *qs_state_of(void *s)
{
    qs_state *st = (qs_state *)s;
    if (!qs_listed(&qs_live_states, s, 0) || st->tag != QS_STATE_TAG)
        return NULL;
    return st;
}

static qs_state *qs_new_state(size_t size)
{
    qs_state *st = (qs_state *)calloc(1, sizeof(qs_state) + size);
    if (st != NULL && qs_register(&qs_live_states, st)) {
        free(st);
        st = NULL;
    }
    if (st != NULL) {
        st->tag = QS_STATE_TAG;
        st->size = size;
    }
    return st;
}

/* GetFMUState: the instance into *s (a state of ours reused, or a new one). */
static qs_status qs_get_state(qs_instance *in, void **s, const char *call)
{
    qs_state *st;
    size_t size = qs_state_size();
    if (s == NULL)
        return qs_fail(in, "%s: the state pointer is NULL", call);
    st = NULL;
    if (*s != NULL) {
        st = qs_state_of(*s);
        if (st == NULL)
            return qs_fail(in, "%s: *" QS_STATE_ARG " is neither NULL nor a state of this FMU",
                           call);
        if (st->size != size)
            return qs_fail(in, "%s: *" QS_STATE_ARG " is a state of another FMU", call);
    } else {
        st = qs_new_state(size);
        if (st == NULL)
            return qs_fail(in, "%s: out of memory", call);
    }
    qs_write_state(in, st->data);
    *s = st;
    return QS_OK;
}

/* SetFMUState: the instance as state s (checked) saved it. */
static qs_status qs_set_state(qs_instance *in, void *s, const char *call)
{
    const unsigned char *p;
    size_t nv = QS_FMU.n_vars * sizeof(double);
    uint32_t flags;
    qs_state *st = qs_state_of(s);
    if (st == NULL)
        return qs_fail(in, "%s: not a state of this FMU (NULL or freed)", call);
    if (qs_check_state(in, st->data, st->size, call))
        return QS_ERR;
    p = st->data;
    in->state = (int)qs_get32(p + 80);
    flags = qs_get32(p + 84);
    in->dirty = (flags & 1u) ? 1 : 0;
    in->init_dirty = (flags & 2u) ? 1 : 0;
    in->t0 = qs_getd(p + 88);
    in->time = qs_getd(p + 96);
    memcpy(in->v, p + QS_HEADER_SIZE, nv);
    if (QS_FMU.model->extra_size)
        memcpy(in->extra, p + QS_HEADER_SIZE + nv, QS_FMU.model->extra_size);
    return QS_OK;
}

static qs_status qs_free_state(qs_instance *in, void **s, const char *call)
{
    qs_state *st;
    if (s == NULL || *s == NULL)
        return QS_OK;
    st = (qs_state *)*s;
    if (!qs_listed(&qs_live_states, st, 1) || st->tag != QS_STATE_TAG)
        return qs_fail(in, "%s: not a state of this FMU", call);
    st->tag = 0;
    free(st);
    *s = NULL;
    return QS_OK;
}

static qs_status qs_serialized_size(qs_instance *in, void *s, size_t *size, const char *call)
{
    qs_state *st = qs_state_of(s);
    if (st == NULL || size == NULL)
        return qs_fail(in, "%s: not a state of this FMU", call);
    *size = st->size;
    return QS_OK;
}

static qs_status qs_serialize(qs_instance *in, void *s, void *buffer, size_t size, const char *call)
{
    qs_state *st = qs_state_of(s);
    if (st == NULL)
        return qs_fail(in, "%s: not a state of this FMU", call);
    if (buffer == NULL || size < st->size)
        return qs_fail(in, "%s: the buffer (%u bytes) is smaller than the state (%u bytes)", call,
                       (unsigned)size, (unsigned)st->size);
    memcpy(buffer, st->data, st->size);
    return QS_OK;
}

/* Deserialise: check the block, then copy it into *s (a state of ours reused, as GetFMUState
 * does, or a new one). */
static qs_status qs_deserialize(qs_instance *in, const void *buffer, size_t size, void **s,
                                const char *call)
{
    qs_state *st;
    if (s == NULL)
        return qs_fail(in, "%s: the state pointer is NULL", call);
    if (qs_check_state(in, (const unsigned char *)buffer, size, call))
        return QS_ERR;
    st = qs_state_of(*s);
    if (st == NULL || st->size != size) {
        st = qs_new_state(size);
        if (st == NULL)
            return qs_fail(in, "%s: out of memory", call);
    }
    memcpy(st->data, buffer, size);
    *s = st;
    return QS_OK;
}

#endif
