/* fmi2_wrapper.c: the whole FMI 2.0 co-simulation interface over one qs_model (qs_model.h).
 * C99 and libm only; no Python, no global state (any number of instances per process).
 *
 * The model is chosen at compile time: the FMU's glue file (qs_fmu_glue.c, written by
 * quadsim.fmus.native) defines `const qs_fmu QS_FMU` (qs_fmu.h) pointing at the twin's
 * `QS_MODEL_<NAME>` and at the tables of its generated <name>_vr.h.
 *
 * Variables. Every variable is one double of the instance's array, indexed by value reference
 * (Integer, Enumeration and Boolean variables too: fmi2SetInteger stores (double)value,
 * fmi2GetInteger returns (fmi2Integer)v, Booleans are 0.0 / 1.0). fmi2Instantiate and
 * fmi2Reset fill the array with the start values.
 *
 * State machine (FMI 2.0 section 4.2.4, co-simulation). States: instantiated,
 * initializationMode, stepComplete, terminated, error. A call that its state does not allow
 * returns fmi2Error with a logged message naming the call and the state. Any fmi2Error puts
 * the instance in the error state (FMI 2.0 section 2.1.3: the simulation cannot be continued),
 * where only fmi2Get* (to inspect), fmi2SetFMUstate (roll back to a saved state),
 * fmi2FreeFMUstate, fmi2SerializedFMUstateSize/fmi2SerializeFMUstate/fmi2DeSerializeFMUstate,
 * fmi2SetDebugLogging, fmi2Reset and fmi2FreeInstance are accepted.
 *
 * Checks on set (fmi2Set*): the value reference must exist and have the function's type;
 * outputs, locals and calculated parameters cannot be set; a fixed parameter only in
 * instantiated and initializationMode, an input or tunable parameter also in stepComplete; a
 * Real value must be finite (the message names the variable and the value). All values of a
 * call are checked before any is stored.
 *
 * Parameters. At fmi2ExitInitializationMode the generic checks of
 * quadsim.components.units.check_params run first (qs_params.h: every Real parameter finite,
 * '> 0' and '>= 0' constraints, Integer choices, each parameter's [min, max] range with the
 * Python message's words, over the tables generated from the Python parameter metadata into
 * the twin's <name>_data.h), then the model's initialize(), which makes the same generic
 * checks (so a twin run without this wrapper refuses the same) and the model's own (the
 * Python model's validate_params, with the words of its REFUSALS),
 * precomputes its constants and sets the initial states and outputs. A refusal is fmi2Error
 * with "<instance>: <message>". A tunable parameter set in stepComplete is checked the same
 * way on a scratch copy of the variables (initialize() on the copy, the live state untouched),
 * so a model must read its tunable parameters from the variable array in step() and
 * outputs() rather than cache them in `extra`.
 *
 * Outputs. initialize() and step() set the outputs; when an input or tunable parameter changes
 * in stepComplete, the model's outputs() (direct feedthrough, may be NULL) runs before the
 * next fmi2Get* of an output or local. In initializationMode a fmi2Get* of an output or local
 * runs the checks and initialize() on the current parameters and inputs first, so the values
 * read are those the FMU will start from (parameters and inputs read back as set).
 *
 * fmi2DoStep(t, h) calls step(v, extra, t, h) with t the importer's communication point (as
 * the pythonfmu twin does); h <= 0 or a non-finite t or h is fmi2Error. The instance's time
 * becomes t + h.
 *
 * FMU state. fmi2GetFMUstate copies everything needed to continue into one data-only block,
 * the serialised form itself (so fmi2SerializeFMUstate is a copy and fmi2DeSerializeFMUstate
 * a check and a copy). Layout, in the byte order of the machine that wrote it:
 *
 *     offset  size  content
 *          0     8  magic "QSFMUST\0"
 *          8     4  format version (1)
 *         12     4  byte-order mark 0x01020304 (a state of another byte order is refused)
 *         16    48  the FMU's GUID, NUL padded
 *         64     8  number of variables
 *         72     8  size of the model's extra block
 *         80     4  machine state (instantiated, initializationMode, stepComplete, terminated)
 *         84     4  flags (bit 0: outputs to recompute, bit 1: initialisation to redo)
 *         88     8  start time (double)
 *         96     8  current time (double)
 *        104  8*nv  the variable array (doubles)
 *          .    ne  the model's extra block
 *          .     8  FNV-1a 64-bit checksum of every byte before it
 *
 * fmi2SetFMUstate and fmi2DeSerializeFMUstate refuse (fmi2Error, logged) a block that is too
 * short or too long, has another magic, version or byte order, another FMU's GUID, other sizes,
 * a wrong checksum (a corrupted or edited copy), an unknown machine state or a non-finite time.
 * Setting a state restores the machine state it was taken in (a rollback out of the error
 * state included).
 *
 * Logging. Errors are always sent to the importer's logger (status fmi2Error, category
 * logStatusError); warnings only with logging on and their category (logStatusWarning or
 * logAll) enabled by fmi2SetDebugLogging (no category named: all). The message is passed as
 * the argument of a "%s" format, so a '%' in a variable name or value is printed as is.
 *
 * Memory comes from calloc/free (canNotUseMemoryManagementFunctions="true").
 */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "qs_fmu.h"
#include "qs_base.h"
#include "qs_params.h"

#define QS_INSTANCE_MAGIC 0x51534649u      /* "QSFI": a live instance */
#define QS_STATE_TAG 0x5153535441544531ull /* a live fmi2FMUstate */
#define QS_MSG_LEN 1024
#define QS_GUID_FIELD 48

static const char QS_STATE_MAGIC[8] = {'Q', 'S', 'F', 'M', 'U', 'S', 'T', '\0'};
#define QS_STATE_VERSION 1u
#define QS_BYTE_ORDER 0x01020304u
#define QS_HEADER_SIZE 104u

enum qs_machine { QS_INSTANTIATED = 0, QS_INIT = 1, QS_STEP = 2, QS_TERMINATED = 3, QS_ERROR = 4 };
static const char *const QS_STATE_NAMES[] = {"instantiated", "initializationMode", "stepComplete",
                                             "terminated", "error"};

#define M_INSTANTIATED (1u << QS_INSTANTIATED)
#define M_INIT (1u << QS_INIT)
#define M_STEP (1u << QS_STEP)
#define M_TERMINATED (1u << QS_TERMINATED)
#define M_ERROR (1u << QS_ERROR)
#define M_ANY (M_INSTANTIATED | M_INIT | M_STEP | M_TERMINATED | M_ERROR)

/* logging categories of the model description */
enum { CAT_WARNING, CAT_DISCARD, CAT_ERROR, CAT_FATAL, CAT_ALL, N_CATS };
static const char *const QS_CATEGORIES[N_CATS] = {"logStatusWarning", "logStatusDiscard",
                                                  "logStatusError", "logStatusFatal", "logAll"};

typedef struct qs_instance {
    uint32_t magic;
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment env;
    char *name;
    int logging_on;
    int category_on[N_CATS];
    int state;
    double t0;
    double time;
    int dirty;      /* stepComplete: an input or tunable parameter changed since outputs */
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

/* ---- logging ----------------------------------------------------------------------------- */

static void qs_log(qs_instance *in, fmi2Status status, const char *fmt, ...)
{
    char text[QS_MSG_LEN + 256];
    va_list ap;
    int cat;
    if (in == NULL || in->logger == NULL)
        return;
    switch (status) {
    case fmi2Warning: cat = CAT_WARNING; break;
    case fmi2Discard: cat = CAT_DISCARD; break;
    case fmi2Error: cat = CAT_ERROR; break;
    case fmi2Fatal: cat = CAT_FATAL; break;
    default: cat = CAT_ALL; break;
    }
    if (status != fmi2Error && status != fmi2Fatal &&
        !(in->logging_on && (in->category_on[cat] || in->category_on[CAT_ALL])))
        return;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    in->logger(in->env, in->name, status, QS_CATEGORIES[cat], "%s", text);
}

/* Log an error "<instance>: <text>", enter the error state, return fmi2Error. */
static fmi2Status qs_fail(qs_instance *in, const char *fmt, ...)
{
    char text[QS_MSG_LEN + 128];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    qs_log(in, fmi2Error, "%s: %s", in->name, text);
    in->state = QS_ERROR;
    return fmi2Error;
}

/* The component, or NULL when c is not a live instance of this FMU. */
static qs_instance *qs_get(fmi2Component c)
{
    qs_instance *in = (qs_instance *)c;
    if (in == NULL || in->magic != QS_INSTANCE_MAGIC)
        return NULL;
    return in;
}

/* fmi2Error (logged) unless the instance's state is in `allowed`. */
static int qs_state_ok(qs_instance *in, unsigned allowed, const char *call)
{
    if ((1u << in->state) & allowed)
        return 1;
    if (in->state == QS_ERROR)
        qs_fail(in,
                "%s is not allowed in state error (an earlier call failed; only "
                "fmi2Get*, fmi2SetFMUstate, fmi2Reset and fmi2FreeInstance are)",
                call);
    else
        qs_fail(in, "%s is not allowed in state %s", call, QS_STATE_NAMES[in->state]);
    return 0;
}

#define QS_ENTER(c, allowed, call)                                                                 \
    qs_instance *in = qs_get(c);                                                                   \
    if (in == NULL)                                                                                \
        return fmi2Error;                                                                          \
    if (!qs_state_ok(in, (allowed), (call)))                                                       \
    return fmi2Error

/* ---- helpers ------------------------------------------------------------------------------ */

static const char *qs_type_name(char t)
{
    switch (t) {
    case 'R': return "Real";
    case 'I': return "Integer";
    case 'B': return "Boolean";
    case 'E': return "Enumeration";
    case 'S': return "String";
    default: return "unknown";
    }
}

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

/* Before a get of vr[0..nvr): bring the outputs and locals up to date when one of them is
 * asked for (fmi2Error when they cannot be computed); parameters and inputs are read as set. */
static fmi2Status qs_refresh(qs_instance *in, const fmi2ValueReference vr[], size_t nvr,
                             const char *call)
{
    size_t i;
    int computed = 0;
    for (i = 0; i < nvr && !computed; ++i) {
        char c = QS_FMU.causality[vr[i]];
        computed = c == 'o' || c == 'l' || c == 'c';
    }
    if (!computed)
        return fmi2OK;
    if (in->state == QS_INIT && in->init_dirty) {
        if (qs_prepare(in, in->v, in->extra))
            return qs_fail(in, "%s: %s", call, in->msg);
        in->init_dirty = 0;
    } else if (in->state == QS_STEP && in->dirty) {
        if (QS_FMU.model->outputs != NULL)
            QS_FMU.model->outputs(in->v, in->extra, in->time);
        in->dirty = 0;
    }
    return fmi2OK;
}

static fmi2Status qs_check_vr(qs_instance *in, const fmi2ValueReference vr[], size_t nvr, char type,
                              const char *call)
{
    size_t i;
    if (nvr > 0 && vr == NULL)
        return qs_fail(in, "%s: the value reference array is NULL", call);
    for (i = 0; i < nvr; ++i) {
        if (vr[i] >= QS_FMU.n_vars)
            return qs_fail(in, "%s: unknown value reference %u (this FMU has 0 to %u)", call,
                           (unsigned)vr[i], (unsigned)(QS_FMU.n_vars - 1));
        if (QS_FMU.type[vr[i]] != type && !(type == 'I' && QS_FMU.type[vr[i]] == 'E'))
            return qs_fail(in, "%s: variable %s (value reference %u) is %s, not %s", call,
                           QS_FMU.names[vr[i]], (unsigned)vr[i], qs_type_name(QS_FMU.type[vr[i]]),
                           qs_type_name(type));
    }
    return fmi2OK;
}

/* May variable vr be set in the current state? */
static fmi2Status qs_check_settable(qs_instance *in, fmi2ValueReference vr, const char *call)
{
    char c = QS_FMU.causality[vr];
    char var = QS_FMU.variability[vr];
    const char *name = QS_FMU.names[vr];
    if (c == 'i')
        return fmi2OK;
    if (c == 'p' && var != 'k') {
        if (in->state == QS_STEP && var != 't')
            return qs_fail(in,
                           "%s: parameter %s is fixed and cannot be set after "
                           "initialisation",
                           call, name);
        return fmi2OK;
    }
    return qs_fail(in, "%s: variable %s is %s (%s) and cannot be set", call, name,
                   qs_causality_name(c), var == 'k' ? "constant" : "computed by the FMU");
}

/* Store checked values; in stepComplete a changed tunable parameter is first checked on a
 * scratch copy. */
static fmi2Status qs_store(qs_instance *in, const fmi2ValueReference vr[], size_t nvr,
                           const double *values, const char *call)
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
    return fmi2OK;
}

/* ---- FMI 2.0: inquire, logging, instances ------------------------------------------------ */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    size_t i;
    int k;
    QS_ENTER(c, M_ANY, "fmi2SetDebugLogging");
    if (nCategories > 0 && categories == NULL)
        return qs_fail(in, "fmi2SetDebugLogging: the category array is NULL");
    for (i = 0; i < nCategories; ++i) {
        int found = 0;
        for (k = 0; k < N_CATS; ++k)
            if (categories[i] != NULL && strcmp(categories[i], QS_CATEGORIES[k]) == 0)
                found = 1;
        if (!found)
            return qs_fail(in,
                           "fmi2SetDebugLogging: unknown log category '%s' (known: "
                           "logStatusWarning, logStatusDiscard, logStatusError, "
                           "logStatusFatal, logAll)",
                           categories[i] ? categories[i] : "(null)");
    }
    in->logging_on = loggingOn ? 1 : 0;
    for (k = 0; k < N_CATS; ++k)
        in->category_on[k] = (nCategories == 0) ? 1 : 0;
    for (i = 0; i < nCategories; ++i)
        for (k = 0; k < N_CATS; ++k)
            if (strcmp(categories[i], QS_CATEGORIES[k]) == 0)
                in->category_on[k] = 1;
    return fmi2OK;
}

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

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    qs_instance tmp;
    qs_instance *in;
    const qs_model *m = QS_FMU.model;
    size_t extra = m->extra_size ? m->extra_size : 1;
    int k;
    (void)fmuResourceLocation;
    (void)visible;
    memset(&tmp, 0, sizeof tmp);
    tmp.logger = functions ? functions->logger : NULL;
    tmp.env = functions ? functions->componentEnvironment : NULL;
    tmp.name = (char *)(instanceName && instanceName[0] ? instanceName : "?");
    if (functions == NULL || functions->logger == NULL) {
        return NULL; /* nowhere to say why */
    }
    if (instanceName == NULL || instanceName[0] == '\0') {
        qs_log(&tmp, fmi2Error, "%s: fmi2Instantiate: the instance name is empty", m->name);
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        qs_log(&tmp, fmi2Error,
               "%s: fmi2Instantiate: %s.fmu supports co-simulation only "
               "(fmuType %d requested)",
               instanceName, m->name, (int)fmuType);
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, QS_FMU.guid) != 0) {
        qs_log(&tmp, fmi2Error,
               "%s: fmi2Instantiate: GUID %s does not match this binary's "
               "%s (model description and binary of different builds)",
               instanceName, fmuGUID ? fmuGUID : "(null)", QS_FMU.guid);
        return NULL;
    }
    if (m->n_vars != QS_FMU.n_vars) {
        qs_log(&tmp, fmi2Error,
               "%s: fmi2Instantiate: the model has %u variables, its "
               "description %u",
               instanceName, (unsigned)m->n_vars, (unsigned)QS_FMU.n_vars);
        return NULL;
    }
    in = (qs_instance *)calloc(1, sizeof *in);
    if (in != NULL) {
        in->name = (char *)malloc(strlen(instanceName) + 1);
        in->v = (double *)calloc(QS_FMU.n_vars ? QS_FMU.n_vars : 1, sizeof(double));
        in->scratch_v = (double *)calloc(QS_FMU.n_vars ? QS_FMU.n_vars : 1, sizeof(double));
        in->extra = (unsigned char *)calloc(1, extra);
        in->scratch_extra = (unsigned char *)calloc(1, extra);
    }
    if (in == NULL || in->name == NULL || in->v == NULL || in->scratch_v == NULL ||
        in->extra == NULL || in->scratch_extra == NULL) {
        qs_log(&tmp, fmi2Error, "%s: fmi2Instantiate: out of memory", instanceName);
        qs_release(in);
        return NULL;
    }
    strcpy(in->name, instanceName);
    in->magic = QS_INSTANCE_MAGIC;
    in->logger = functions->logger;
    in->env = functions->componentEnvironment;
    in->logging_on = loggingOn ? 1 : 0;
    for (k = 0; k < N_CATS; ++k)
        in->category_on[k] = 1;
    in->state = QS_INSTANTIATED;
    qs_load_start(in);
    return in;
}

void fmi2FreeInstance(fmi2Component c) { qs_release(qs_get(c)); }

/* ---- FMI 2.0: initialisation, termination, reset ----------------------------------------- */

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    char num[64];
    QS_ENTER(c, M_INSTANTIATED, "fmi2SetupExperiment");
    (void)toleranceDefined;
    (void)tolerance;
    if (!isfinite(startTime)) {
        qs_format_double(num, sizeof num, startTime);
        return qs_fail(in, "fmi2SetupExperiment: start time %s is not a finite number", num);
    }
    if (stopTimeDefined && !(stopTime >= startTime)) {
        qs_format_double(num, sizeof num, stopTime);
        return qs_fail(in, "fmi2SetupExperiment: stop time %s is before the start time", num);
    }
    in->t0 = startTime;
    in->time = startTime;
    in->init_dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    QS_ENTER(c, M_INSTANTIATED, "fmi2EnterInitializationMode");
    in->state = QS_INIT;
    in->init_dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    QS_ENTER(c, M_INIT, "fmi2ExitInitializationMode");
    if (qs_prepare(in, in->v, in->extra))
        return qs_fail(in, "%s", in->msg);
    in->state = QS_STEP;
    in->time = in->t0;
    in->dirty = 0;
    in->init_dirty = 0;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    QS_ENTER(c, M_STEP, "fmi2Terminate");
    in->state = QS_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    QS_ENTER(c, M_ANY, "fmi2Reset");
    qs_load_start(in);
    in->state = QS_INSTANTIATED;
    return fmi2OK;
}

/* ---- FMI 2.0: getting and setting values -------------------------------------------------- */

#define QS_GET_STATES (M_INIT | M_STEP | M_TERMINATED | M_ERROR)
#define QS_SET_STATES (M_INSTANTIATED | M_INIT | M_STEP)

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    size_t i;
    QS_ENTER(c, QS_GET_STATES, "fmi2GetReal");
    if (qs_check_vr(in, vr, nvr, 'R', "fmi2GetReal") != fmi2OK)
        return fmi2Error;
    if (nvr > 0 && value == NULL)
        return qs_fail(in, "fmi2GetReal: the value array is NULL");
    if (qs_refresh(in, vr, nvr, "fmi2GetReal") != fmi2OK)
        return fmi2Error;
    for (i = 0; i < nvr; ++i)
        value[i] = in->v[vr[i]];
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[])
{
    size_t i;
    QS_ENTER(c, QS_GET_STATES, "fmi2GetInteger");
    if (qs_check_vr(in, vr, nvr, 'I', "fmi2GetInteger") != fmi2OK)
        return fmi2Error;
    if (nvr > 0 && value == NULL)
        return qs_fail(in, "fmi2GetInteger: the value array is NULL");
    if (qs_refresh(in, vr, nvr, "fmi2GetInteger") != fmi2OK)
        return fmi2Error;
    for (i = 0; i < nvr; ++i)
        value[i] = (fmi2Integer)in->v[vr[i]];
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[])
{
    size_t i;
    QS_ENTER(c, QS_GET_STATES, "fmi2GetBoolean");
    if (qs_check_vr(in, vr, nvr, 'B', "fmi2GetBoolean") != fmi2OK)
        return fmi2Error;
    if (nvr > 0 && value == NULL)
        return qs_fail(in, "fmi2GetBoolean: the value array is NULL");
    if (qs_refresh(in, vr, nvr, "fmi2GetBoolean") != fmi2OK)
        return fmi2Error;
    for (i = 0; i < nvr; ++i)
        value[i] = in->v[vr[i]] != 0.0 ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[])
{
    QS_ENTER(c, QS_GET_STATES, "fmi2GetString");
    (void)value;
    /* no String variables: any value reference is unknown or of another type */
    return qs_check_vr(in, vr, nvr, 'S', "fmi2GetString");
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[])
{
    size_t i;
    char num[64];
    QS_ENTER(c, QS_SET_STATES, "fmi2SetReal");
    if (qs_check_vr(in, vr, nvr, 'R', "fmi2SetReal") != fmi2OK)
        return fmi2Error;
    if (nvr > 0 && value == NULL)
        return qs_fail(in, "fmi2SetReal: the value array is NULL");
    for (i = 0; i < nvr; ++i) {
        if (qs_check_settable(in, vr[i], "fmi2SetReal") != fmi2OK)
            return fmi2Error;
        if (!isfinite(value[i])) {
            qs_format_double(num, sizeof num, value[i]);
            return qs_fail(in, "%s %s = %s is not a finite number",
                           qs_causality_name(QS_FMU.causality[vr[i]]), QS_FMU.names[vr[i]], num);
        }
    }
    return qs_store(in, vr, nvr, value, "fmi2SetReal");
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    size_t i;
    double buf[64];
    double *d = nvr <= 64 ? buf : (double *)malloc(nvr * sizeof(double));
    fmi2Status status;
    QS_ENTER(c, QS_SET_STATES, "fmi2SetInteger");
    if (d == NULL)
        return qs_fail(in, "fmi2SetInteger: out of memory");
    status = qs_check_vr(in, vr, nvr, 'I', "fmi2SetInteger");
    if (status == fmi2OK && nvr > 0 && value == NULL)
        status = qs_fail(in, "fmi2SetInteger: the value array is NULL");
    for (i = 0; status == fmi2OK && i < nvr; ++i) {
        status = qs_check_settable(in, vr[i], "fmi2SetInteger");
        d[i] = (double)value[i];
    }
    if (status == fmi2OK)
        status = qs_store(in, vr, nvr, d, "fmi2SetInteger");
    if (d != buf)
        free(d);
    return status;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    size_t i;
    double buf[64];
    double *d = nvr <= 64 ? buf : (double *)malloc(nvr * sizeof(double));
    fmi2Status status;
    QS_ENTER(c, QS_SET_STATES, "fmi2SetBoolean");
    if (d == NULL)
        return qs_fail(in, "fmi2SetBoolean: out of memory");
    status = qs_check_vr(in, vr, nvr, 'B', "fmi2SetBoolean");
    if (status == fmi2OK && nvr > 0 && value == NULL)
        status = qs_fail(in, "fmi2SetBoolean: the value array is NULL");
    for (i = 0; status == fmi2OK && i < nvr; ++i) {
        status = qs_check_settable(in, vr[i], "fmi2SetBoolean");
        d[i] = value[i] ? 1.0 : 0.0;
    }
    if (status == fmi2OK)
        status = qs_store(in, vr, nvr, d, "fmi2SetBoolean");
    if (d != buf)
        free(d);
    return status;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    QS_ENTER(c, QS_SET_STATES, "fmi2SetString");
    (void)value;
    return qs_check_vr(in, vr, nvr, 'S', "fmi2SetString");
}

/* ---- FMI 2.0: FMU state ------------------------------------------------------------------- */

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

/* Check a serialised state; 0 if usable, else fmi2Error logged naming the defect. */
static int qs_check_state(qs_instance *in, const unsigned char *p, size_t size, const char *call)
{
    size_t expect = qs_state_size();
    char guid[QS_GUID_FIELD + 1];
    uint32_t machine, flags;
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
        qs_fail(in, "%s: the state belongs to another FMU (GUID %s, this FMU is %s)", call, guid,
                QS_FMU.guid);
        return 1;
    }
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

static qs_state *qs_state_of(fmi2FMUstate s)
{
    qs_state *st = (qs_state *)s;
    if (st == NULL || st->tag != QS_STATE_TAG)
        return NULL;
    return st;
}

static qs_state *qs_new_state(size_t size)
{
    qs_state *st = (qs_state *)calloc(1, sizeof(qs_state) + size);
    if (st != NULL) {
        st->tag = QS_STATE_TAG;
        st->size = size;
    }
    return st;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    qs_state *st;
    size_t size = qs_state_size();
    QS_ENTER(c, M_INSTANTIATED | M_INIT | M_STEP | M_TERMINATED, "fmi2GetFMUstate");
    if (FMUstate == NULL)
        return qs_fail(in, "fmi2GetFMUstate: the state pointer is NULL");
    st = NULL;
    if (*FMUstate != NULL) {
        st = qs_state_of(*FMUstate);
        if (st == NULL)
            return qs_fail(in, "fmi2GetFMUstate: *FMUstate is neither NULL nor a state "
                               "of this FMU");
        if (st->size != size)
            return qs_fail(in, "fmi2GetFMUstate: *FMUstate is a state of another FMU");
    } else {
        st = qs_new_state(size);
        if (st == NULL)
            return qs_fail(in, "fmi2GetFMUstate: out of memory");
    }
    qs_write_state(in, st->data);
    *FMUstate = st;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    const unsigned char *p;
    size_t nv = QS_FMU.n_vars * sizeof(double);
    uint32_t flags;
    qs_state *st;
    QS_ENTER(c, M_ANY, "fmi2SetFMUstate");
    st = qs_state_of(FMUstate);
    if (st == NULL)
        return qs_fail(in, "fmi2SetFMUstate: not a state of this FMU (NULL or freed)");
    if (qs_check_state(in, st->data, st->size, "fmi2SetFMUstate"))
        return fmi2Error;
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
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    qs_state *st;
    QS_ENTER(c, M_ANY, "fmi2FreeFMUstate");
    if (FMUstate == NULL || *FMUstate == NULL)
        return fmi2OK;
    st = qs_state_of(*FMUstate);
    if (st == NULL)
        return qs_fail(in, "fmi2FreeFMUstate: not a state of this FMU");
    st->tag = 0;
    free(st);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    qs_state *st;
    QS_ENTER(c, M_ANY, "fmi2SerializedFMUstateSize");
    st = qs_state_of(FMUstate);
    if (st == NULL || size == NULL)
        return qs_fail(in, "fmi2SerializedFMUstateSize: not a state of this FMU");
    *size = st->size;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size)
{
    qs_state *st;
    QS_ENTER(c, M_ANY, "fmi2SerializeFMUstate");
    st = qs_state_of(FMUstate);
    if (st == NULL)
        return qs_fail(in, "fmi2SerializeFMUstate: not a state of this FMU");
    if (serializedState == NULL || size < st->size)
        return qs_fail(in,
                       "fmi2SerializeFMUstate: the buffer (%u bytes) is smaller than "
                       "the state (%u bytes)",
                       (unsigned)size, (unsigned)st->size);
    memcpy(serializedState, st->data, st->size);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    qs_state *st;
    QS_ENTER(c, M_ANY, "fmi2DeSerializeFMUstate");
    if (FMUstate == NULL)
        return qs_fail(in, "fmi2DeSerializeFMUstate: the state pointer is NULL");
    if (qs_check_state(in, (const unsigned char *)serializedState, size, "fmi2DeSerializeFMUstate"))
        return fmi2Error;
    st = qs_state_of(*FMUstate); /* a state of ours to reuse, as fmi2GetFMUstate does */
    if (st == NULL || st->size != size) {
        st = qs_new_state(size);
        if (st == NULL)
            return qs_fail(in, "fmi2DeSerializeFMUstate: out of memory");
    }
    memcpy(st->data, serializedState, size);
    *FMUstate = st;
    return fmi2OK;
}

/* ---- FMI 2.0: not provided ---------------------------------------------------------------- */

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[],
                                        size_t nUnknown, const fmi2ValueReference vKnown[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[])
{
    QS_ENTER(c, M_ANY, "fmi2GetDirectionalDerivative");
    (void)vUnknown;
    (void)nUnknown;
    (void)vKnown;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    return qs_fail(in, "fmi2GetDirectionalDerivative: not provided "
                       "(providesDirectionalDerivative is false)");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    QS_ENTER(c, M_ANY, "fmi2SetRealInputDerivatives");
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return qs_fail(in, "fmi2SetRealInputDerivatives: not provided "
                       "(canInterpolateInputs is false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    QS_ENTER(c, M_ANY, "fmi2GetRealOutputDerivatives");
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return qs_fail(in, "fmi2GetRealOutputDerivatives: not provided "
                       "(maxOutputDerivativeOrder is 0)");
}

/* ---- FMI 2.0: stepping -------------------------------------------------------------------- */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    char nt[64], nh[64];
    QS_ENTER(c, M_STEP, "fmi2DoStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!(communicationStepSize > 0.0) || !isfinite(communicationStepSize) ||
        !isfinite(currentCommunicationPoint)) {
        qs_format_double(nt, sizeof nt, currentCommunicationPoint);
        qs_format_double(nh, sizeof nh, communicationStepSize);
        return qs_fail(in,
                       "fmi2DoStep(t=%s, h=%s): the step size must be a finite number "
                       "> 0 at a finite time",
                       nt, nh);
    }
    in->msg[0] = '\0';
    if (QS_FMU.model->step(in->v, in->extra, currentCommunicationPoint, communicationStepSize,
                           in->msg, sizeof in->msg)) {
        qs_format_double(nt, sizeof nt, currentCommunicationPoint);
        qs_format_double(nh, sizeof nh, communicationStepSize);
        return qs_fail(in, "doStep(t=%s, h=%s) failed: %s", nt, nh,
                       in->msg[0] ? in->msg : "the model's step failed");
    }
    in->time = currentCommunicationPoint + communicationStepSize;
    in->dirty = 0;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    QS_ENTER(c, M_STEP, "fmi2CancelStep");
    return qs_fail(in, "fmi2CancelStep: fmi2DoStep never returns fmi2Pending here");
}

#define QS_STATUS_STATES (M_STEP | M_TERMINATED | M_ERROR)

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    QS_ENTER(c, QS_STATUS_STATES, "fmi2GetStatus");
    (void)s;
    (void)value;
    return fmi2Discard; /* no asynchronous step: nothing pending */
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    QS_ENTER(c, QS_STATUS_STATES, "fmi2GetRealStatus");
    if (s == fmi2LastSuccessfulTime && value != NULL) {
        *value = in->time;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    QS_ENTER(c, QS_STATUS_STATES, "fmi2GetIntegerStatus");
    (void)s;
    (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    QS_ENTER(c, QS_STATUS_STATES, "fmi2GetBooleanStatus");
    if (s == fmi2Terminated && value != NULL) {
        *value = fmi2False; /* the FMU never asks to end the simulation */
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    QS_ENTER(c, QS_STATUS_STATES, "fmi2GetStringStatus");
    (void)s;
    (void)value;
    return fmi2Discard;
}
