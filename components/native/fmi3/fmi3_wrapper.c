/* fmi3_wrapper.c: the FMI 3.0 co-simulation interface over one qs_model (qs_model.h), the
 * second wrapper of the same C twins (the first, fmi2_wrapper.c, is FMI 2.0). C99 and libm
 * only; no Python, no global state (any number of instances per process).
 *
 * The model is chosen at compile time by the same generated glue file as the FMI 2.0 FMU
 * (qs_fmu_glue.c defines `const qs_fmu QS_FMU`, qs_fmu.h); its `guid` field holds the FMI 3.0
 * instantiationToken.
 *
 * Variables. Every variable of the twin is one double of the instance's array, indexed by
 * value reference: Float64 (type code R), Int32 (I: fmi3SetInt32 stores (double)value,
 * fmi3GetInt32 returns (fmi3Int32)v), Enumeration (E: through fmi3Get/SetInt64, as FMI 3.0
 * wants), Boolean (B: 0.0 / 1.0) and String (S). One more variable, value reference n_vars,
 * is the independent variable `time` (Float64, read only): the instance's current time.
 * Every variable is a scalar, so each getter and setter requires nValues == nValueReferences.
 * fmi3InstantiateCoSimulation and fmi3Reset fill the array with the start values.
 *
 * State machine (FMI 3.0 co-simulation without Event Mode): Instantiated,
 * InitializationMode, StepMode, Terminated, and an error state. A call its state does not
 * allow returns fmi3Error with a logged message naming the call and the state. Any fmi3Error
 * puts the instance in the error state, where only fmi3Get* (to inspect), fmi3SetFMUState
 * (roll back to a saved state), fmi3FreeFMUState, the serialisation functions,
 * fmi3SetDebugLogging, fmi3Reset and fmi3FreeInstance are accepted.
 *
 *     Instantiated --fmi3EnterInitializationMode--> InitializationMode
 *     InitializationMode --fmi3ExitInitializationMode--> StepMode (parameters checked)
 *     StepMode --fmi3DoStep--> StepMode;  StepMode --fmi3Terminate--> Terminated
 *     any --fmi3Reset--> Instantiated (start values)
 *
 * Get: InitializationMode, StepMode, Terminated, error. Set: Instantiated and
 * InitializationMode (parameters, inputs), StepMode (inputs and tunable parameters only).
 * The checks on set, the parameter checks at fmi3ExitInitializationMode, the checks of a
 * tunable parameter set in StepMode (on a scratch copy), and the recomputation of the outputs
 * are those of fmi2_wrapper.c, with the same messages. The controller's 1 ms sample is
 * internal to its step(): the FMU declares no clocks, no Event Mode (hasEventMode="false"),
 * no intermediate update; fmi3InstantiateCoSimulation with eventModeUsed or with required
 * intermediate variables is refused.
 *
 * fmi3DoStep(t, h) calls step(v, extra, t, h) with t the importer's communication point and
 * sets *eventHandlingNeeded = *terminateSimulation = *earlyReturn = false and
 * *lastSuccessfulTime = t + h (the time before the step when the step fails).
 *
 * FMU state: the block of fmi2_wrapper.c, byte for byte the same layout (magic "QSFMUST",
 * version 1, byte-order mark, the instantiation token in the 48-byte GUID field, sizes,
 * machine state 0..3 = Instantiated, InitializationMode, StepMode, Terminated, flags, times,
 * variables, the model's extra block, FNV-1a 64 checksum). A state of another FMU (an FMI 2.0
 * twin's included: its GUID is not this token), a truncated or edited one is refused.
 *
 * Logging through the importer's logMessage callback (which may be NULL: no logging). Errors
 * are always logged (category logStatusError); warnings only with logging on and their
 * category (logStatusWarning or logAll) enabled by fmi3SetDebugLogging.
 */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "qs_fmu.h"
#include "qs_base.h"

#define QS_INSTANCE_MAGIC 0x51534633u      /* "QSF3": a live FMI 3.0 instance */
#define QS_STATE_TAG 0x5153535441544533ull /* a live fmi3FMUState */
#define QS_MSG_LEN 1024
#define QS_GUID_FIELD 48
#define QS_TIME_VR ((fmi3ValueReference)QS_FMU.n_vars)

static const char QS_STATE_MAGIC[8] = {'Q', 'S', 'F', 'M', 'U', 'S', 'T', '\0'};
#define QS_STATE_VERSION 1u
#define QS_BYTE_ORDER 0x01020304u
#define QS_HEADER_SIZE 104u

enum qs_machine { QS_INSTANTIATED = 0, QS_INIT = 1, QS_STEP = 2, QS_TERMINATED = 3, QS_ERROR = 4 };
static const char *const QS_STATE_NAMES[] = {"Instantiated", "InitializationMode", "StepMode",
                                             "Terminated", "error"};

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
    fmi3LogMessageCallback logger;
    fmi3InstanceEnvironment env;
    char *name;
    int logging_on;
    int category_on[N_CATS];
    int state;
    double t0;
    double time;
    int dirty;      /* StepMode: an input or tunable parameter changed since the outputs */
    int init_dirty; /* Instantiated/InitializationMode: initialize() must run before a get */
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

static void qs_log(qs_instance *in, fmi3Status status, const char *fmt, ...)
{
    char text[QS_MSG_LEN + 256];
    va_list ap;
    int cat;
    if (in == NULL || in->logger == NULL)
        return;
    switch (status) {
    case fmi3Warning: cat = CAT_WARNING; break;
    case fmi3Discard: cat = CAT_DISCARD; break;
    case fmi3Error: cat = CAT_ERROR; break;
    case fmi3Fatal: cat = CAT_FATAL; break;
    default: cat = CAT_ALL; break;
    }
    if (status != fmi3Error && status != fmi3Fatal &&
        !(in->logging_on && (in->category_on[cat] || in->category_on[CAT_ALL])))
        return;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    in->logger(in->env, status, QS_CATEGORIES[cat], text);
}

/* Log an error "<instance>: <text>", enter the error state, return fmi3Error. */
static fmi3Status qs_fail(qs_instance *in, const char *fmt, ...)
{
    char text[QS_MSG_LEN + 128];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    qs_log(in, fmi3Error, "%s: %s", in->name, text);
    in->state = QS_ERROR;
    return fmi3Error;
}

/* The instance, or NULL when c is not a live instance of this FMU. */
static qs_instance *qs_get(fmi3Instance c)
{
    qs_instance *in = (qs_instance *)c;
    if (in == NULL || in->magic != QS_INSTANCE_MAGIC)
        return NULL;
    return in;
}

/* fmi3Error (logged) unless the instance's state is in `allowed`. */
static int qs_state_ok(qs_instance *in, unsigned allowed, const char *call)
{
    if ((1u << in->state) & allowed)
        return 1;
    if (in->state == QS_ERROR)
        qs_fail(in,
                "%s is not allowed in state error (an earlier call failed; only "
                "fmi3Get*, fmi3SetFMUState, fmi3Reset and fmi3FreeInstance are)",
                call);
    else
        qs_fail(in, "%s is not allowed in state %s", call, QS_STATE_NAMES[in->state]);
    return 0;
}

#define QS_ENTER(c, allowed, call)                                                                 \
    qs_instance *in = qs_get(c);                                                                   \
    if (in == NULL)                                                                                \
        return fmi3Error;                                                                          \
    if (!qs_state_ok(in, (allowed), (call)))                                                       \
    return fmi3Error

/* ---- helpers ------------------------------------------------------------------------------ */

/* FMI 3.0 type names of the type codes: R I E B S of qs_fmu.h, and the types no variable of
 * these FMUs has (f Float32, the integer types a..h, y Binary, k Clock). */
static const char *qs_type_name(char t)
{
    switch (t) {
    case 'R': return "Float64";
    case 'I': return "Int32";
    case 'B': return "Boolean";
    case 'E': return "Enumeration";
    case 'S': return "String";
    case 'f': return "Float32";
    case 'a': return "Int8";
    case 'b': return "UInt8";
    case 'c': return "Int16";
    case 'd': return "UInt16";
    case 'e': return "UInt32";
    case 'g': return "Int64";
    case 'h': return "UInt64";
    case 'y': return "Binary";
    case 'k': return "Clock";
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

/* The type code and name of value reference vr (< n_vars + 1). */
static char qs_type_of(fmi3ValueReference vr) { return vr == QS_TIME_VR ? 'R' : QS_FMU.type[vr]; }

static const char *qs_name_of(fmi3ValueReference vr)
{
    return vr == QS_TIME_VR ? "time" : QS_FMU.names[vr];
}

/* Does `value` (a double holding an integer) appear in the comma-separated list? */
static int qs_in_options(const char *list, double value)
{
    const char *p = list;
    while (*p) {
        char *end;
        long long k = strtoll(p, &end, 10);
        if (end == p)
            return 0;
        if ((double)k == value)
            return 1;
        p = (*end == ',') ? end + 1 : end;
    }
    return 0;
}

/* Is parameter vr's value x outside its [min, max] (qs_fmu.h)? */
static int qs_out_of_range(size_t vr, double x)
{
    return QS_FMU.range_text != NULL && QS_FMU.range_text[vr] != NULL &&
           (x < QS_FMU.minimum[vr] || x > QS_FMU.maximum[vr]);
}

/* The checks of one Real parameter: finite, sign, range (fmi2_wrapper.c's words). */
static int qs_check_real_parameter(size_t vr, double x, char *msg, size_t len)
{
    char num[64];
    char k = QS_FMU.constraint ? QS_FMU.constraint[vr] : '.';
    qs_format_double(num, sizeof num, x);
    if (!isfinite(x)) {
        snprintf(msg, len, "parameter %s = %s is not a finite number", QS_FMU.names[vr], num);
        return 1;
    }
    if (k == '+' && !(x > 0.0)) {
        snprintf(msg, len, "parameter %s = %s must be > 0", QS_FMU.names[vr], num);
        return 1;
    }
    if (k == '0' && !(x >= 0.0)) {
        snprintf(msg, len, "parameter %s = %s must be >= 0", QS_FMU.names[vr], num);
        return 1;
    }
    if (qs_out_of_range(vr, x)) {
        snprintf(msg, len, "parameter %s = %s%s", QS_FMU.names[vr], num, QS_FMU.range_text[vr]);
        return 1;
    }
    return 0;
}

/* The generic parameter checks (quadsim.components.units.check_params) on array v, in the
 * same order for each parameter: finite, sign, choice, range. */
static int qs_check_parameters(const double *v, char *msg, size_t len)
{
    size_t vr;
    for (vr = 0; vr < QS_FMU.n_vars; ++vr) {
        double x = v[vr];
        char t = QS_FMU.type[vr];
        if (QS_FMU.causality[vr] != 'p')
            continue;
        if (t == 'R') {
            if (qs_check_real_parameter(vr, x, msg, len))
                return 1;
        } else if (t == 'I' || t == 'E') {
            if (QS_FMU.options && QS_FMU.options[vr] && !qs_in_options(QS_FMU.options[vr], x)) {
                snprintf(msg, len, "parameter %s = %lld is not one of %s", QS_FMU.names[vr],
                         (long long)x, QS_FMU.option_text[vr] ? QS_FMU.option_text[vr] : "");
                return 1;
            }
            if (qs_out_of_range(vr, x)) {
                snprintf(msg, len, "parameter %s = %lld%s", QS_FMU.names[vr], (long long)x,
                         QS_FMU.range_text[vr]);
                return 1;
            }
        }
    }
    return 0;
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
 * asked for (fmi3Error when they cannot be computed); parameters and inputs are read as set. */
static fmi3Status qs_refresh(qs_instance *in, const fmi3ValueReference vr[], size_t nvr,
                             const char *call)
{
    size_t i;
    int computed = 0;
    for (i = 0; i < nvr && !computed; ++i) {
        char c = vr[i] == QS_TIME_VR ? 't' : QS_FMU.causality[vr[i]];
        computed = c == 'o' || c == 'l' || c == 'c';
    }
    if (!computed)
        return fmi3OK;
    if (in->state == QS_INIT && in->init_dirty) {
        if (qs_prepare(in, in->v, in->extra))
            return qs_fail(in, "%s: %s", call, in->msg);
        in->init_dirty = 0;
    } else if (in->state == QS_STEP && in->dirty) {
        if (QS_FMU.model->outputs != NULL)
            QS_FMU.model->outputs(in->v, in->extra, in->time);
        in->dirty = 0;
    }
    return fmi3OK;
}

/* The arguments of a getter or setter: the arrays, nValues (every variable is a scalar), each
 * value reference known and of the function's type. */
static fmi3Status qs_check_vr(qs_instance *in, const fmi3ValueReference vr[], size_t nvr,
                              const void *values, size_t nValues, char type, const char *call)
{
    size_t i;
    if (nvr > 0 && vr == NULL)
        return qs_fail(in, "%s: the value reference array is NULL", call);
    for (i = 0; i < nvr; ++i) {
        if (vr[i] > QS_TIME_VR)
            return qs_fail(in, "%s: unknown value reference %u (this FMU has 0 to %u)", call,
                           (unsigned)vr[i], (unsigned)QS_TIME_VR);
        if (qs_type_of(vr[i]) != type)
            return qs_fail(in, "%s: variable %s (value reference %u) is %s, not %s", call,
                           qs_name_of(vr[i]), (unsigned)vr[i], qs_type_name(qs_type_of(vr[i])),
                           type == 'E' ? "Int64 or Enumeration" : qs_type_name(type));
    }
    if (nValues != nvr)
        return qs_fail(in,
                       "%s: nValues = %u but %u value reference(s) given (every variable "
                       "of this FMU is a scalar: nValues must equal nValueReferences)",
                       call, (unsigned)nValues, (unsigned)nvr);
    if (nvr > 0 && values == NULL)
        return qs_fail(in, "%s: the value array is NULL", call);
    return fmi3OK;
}

/* May variable vr be set in the current state? */
static fmi3Status qs_check_settable(qs_instance *in, fmi3ValueReference vr, const char *call)
{
    char c, var;
    const char *name = qs_name_of(vr);
    if (vr == QS_TIME_VR)
        return qs_fail(in, "%s: variable time is the independent variable and cannot be set", call);
    c = QS_FMU.causality[vr];
    var = QS_FMU.variability[vr];
    if (c == 'i')
        return fmi3OK;
    if (c == 'p' && var != 'k') {
        if (in->state == QS_STEP && var != 't')
            return qs_fail(in,
                           "%s: parameter %s is fixed and cannot be set after "
                           "initialisation",
                           call, name);
        return fmi3OK;
    }
    return qs_fail(in, "%s: variable %s is %s (%s) and cannot be set", call, name,
                   qs_causality_name(c), var == 'k' ? "constant" : "computed by the FMU");
}

/* Store checked values; in StepMode a changed tunable parameter is first checked on a
 * scratch copy. */
static fmi3Status qs_store(qs_instance *in, const fmi3ValueReference vr[], size_t nvr,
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
    return fmi3OK;
}

/* Check every value of a set (settable now, a Float64 finite), then store them. */
static fmi3Status qs_set_checked(qs_instance *in, const fmi3ValueReference vr[], size_t nvr,
                                 const double *d, const char *call)
{
    size_t i;
    char num[64];
    for (i = 0; i < nvr; ++i) {
        if (qs_check_settable(in, vr[i], call) != fmi3OK)
            return fmi3Error;
        if (QS_FMU.type[vr[i]] == 'R' && !isfinite(d[i])) {
            qs_format_double(num, sizeof num, d[i]);
            return qs_fail(in, "%s: %s %s = %s is not a finite number", call,
                           qs_causality_name(QS_FMU.causality[vr[i]]), QS_FMU.names[vr[i]], num);
        }
    }
    return qs_store(in, vr, nvr, d, call);
}

/* ---- FMI 3.0: inquire, logging, instances ------------------------------------------------ */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    size_t i;
    int k;
    QS_ENTER(c, M_ANY, "fmi3SetDebugLogging");
    if (nCategories > 0 && categories == NULL)
        return qs_fail(in, "fmi3SetDebugLogging: the category array is NULL");
    for (i = 0; i < nCategories; ++i) {
        int found = 0;
        for (k = 0; k < N_CATS; ++k)
            if (categories[i] != NULL && strcmp(categories[i], QS_CATEGORIES[k]) == 0)
                found = 1;
        if (!found)
            return qs_fail(in,
                           "fmi3SetDebugLogging: unknown log category '%s' (known: "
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
    return fmi3OK;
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

/* The arguments of fmi3InstantiateCoSimulation this FMU cannot accept: a message in tmp's
 * log and 1, else 0. */
static int qs_refuse_instantiation(qs_instance *tmp, fmi3String instanceName, fmi3String token,
                                   fmi3Boolean eventModeUsed, size_t nRequiredIntermediateVariables)
{
    const qs_model *m = QS_FMU.model;
    if (instanceName == NULL || instanceName[0] == '\0') {
        qs_log(tmp, fmi3Error, "%s: fmi3InstantiateCoSimulation: the instance name is empty",
               m->name);
        return 1;
    }
    if (token == NULL || strcmp(token, QS_FMU.guid) != 0) {
        qs_log(tmp, fmi3Error,
               "%s: fmi3InstantiateCoSimulation: instantiationToken %s does "
               "not match this binary's %s (model description and binary of different "
               "builds)",
               instanceName, token ? token : "(null)", QS_FMU.guid);
        return 1;
    }
    if (eventModeUsed) {
        qs_log(tmp, fmi3Error,
               "%s: fmi3InstantiateCoSimulation: eventModeUsed is true but "
               "%s.fmu has no Event Mode (hasEventMode=\"false\": no clocks, no events)",
               instanceName, m->name);
        return 1;
    }
    if (nRequiredIntermediateVariables > 0) {
        qs_log(tmp, fmi3Error,
               "%s: fmi3InstantiateCoSimulation: %u required intermediate "
               "variable(s) but %s.fmu provides no intermediate update",
               instanceName, (unsigned)nRequiredIntermediateVariables, m->name);
        return 1;
    }
    if (m->n_vars != QS_FMU.n_vars) {
        qs_log(tmp, fmi3Error,
               "%s: fmi3InstantiateCoSimulation: the model has %u variables, "
               "its description %u",
               instanceName, (unsigned)m->n_vars, (unsigned)QS_FMU.n_vars);
        return 1;
    }
    return 0;
}

static qs_instance *qs_allocate(fmi3String instanceName)
{
    size_t extra = QS_FMU.model->extra_size ? QS_FMU.model->extra_size : 1;
    size_t nv = QS_FMU.n_vars ? QS_FMU.n_vars : 1;
    qs_instance *in = (qs_instance *)calloc(1, sizeof *in);
    if (in == NULL)
        return NULL;
    in->name = (char *)malloc(strlen(instanceName) + 1);
    in->v = (double *)calloc(nv, sizeof(double));
    in->scratch_v = (double *)calloc(nv, sizeof(double));
    in->extra = (unsigned char *)calloc(1, extra);
    in->scratch_extra = (unsigned char *)calloc(1, extra);
    if (in->name == NULL || in->v == NULL || in->scratch_v == NULL || in->extra == NULL ||
        in->scratch_extra == NULL) {
        qs_release(in);
        return NULL;
    }
    strcpy(in->name, instanceName);
    return in;
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate)
{
    qs_instance tmp;
    qs_instance *in;
    int k;
    (void)resourcePath;
    (void)visible;
    (void)earlyReturnAllowed; /* allowed, never used: fmi3DoStep always completes the step */
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate;
    memset(&tmp, 0, sizeof tmp);
    tmp.logger = logMessage;
    tmp.env = instanceEnvironment;
    tmp.name = (char *)(instanceName && instanceName[0] ? instanceName : "?");
    if (qs_refuse_instantiation(&tmp, instanceName, instantiationToken, eventModeUsed,
                                nRequiredIntermediateVariables))
        return NULL;
    in = qs_allocate(instanceName);
    if (in == NULL) {
        qs_log(&tmp, fmi3Error, "%s: fmi3InstantiateCoSimulation: out of memory", instanceName);
        return NULL;
    }
    in->magic = QS_INSTANCE_MAGIC;
    in->logger = logMessage;
    in->env = instanceEnvironment;
    in->logging_on = loggingOn ? 1 : 0;
    for (k = 0; k < N_CATS; ++k)
        in->category_on[k] = 1;
    in->state = QS_INSTANTIATED;
    qs_load_start(in);
    return in;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    if (logMessage != NULL)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateModelExchange: this FMU supports co-simulation only");
    (void)instanceName;
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName;
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    if (logMessage != NULL)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: this FMU supports co-simulation only");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance c) { qs_release(qs_get(c)); }

/* ---- FMI 3.0: initialisation, termination, reset ----------------------------------------- */

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    char num[64];
    QS_ENTER(c, M_INSTANTIATED, "fmi3EnterInitializationMode");
    (void)toleranceDefined;
    (void)tolerance;
    if (!isfinite(startTime)) {
        qs_format_double(num, sizeof num, startTime);
        return qs_fail(in,
                       "fmi3EnterInitializationMode: start time %s is not a finite "
                       "number",
                       num);
    }
    if (stopTimeDefined && !(stopTime >= startTime)) {
        qs_format_double(num, sizeof num, stopTime);
        return qs_fail(in,
                       "fmi3EnterInitializationMode: stop time %s is before the start "
                       "time",
                       num);
    }
    in->t0 = startTime;
    in->time = startTime;
    in->state = QS_INIT;
    in->init_dirty = 1;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c)
{
    QS_ENTER(c, M_INIT, "fmi3ExitInitializationMode");
    if (qs_prepare(in, in->v, in->extra))
        return qs_fail(in, "%s", in->msg);
    in->state = QS_STEP; /* no Event Mode: straight to Step Mode */
    in->time = in->t0;
    in->dirty = 0;
    in->init_dirty = 0;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance c)
{
    QS_ENTER(c, M_STEP, "fmi3Terminate");
    in->state = QS_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance c)
{
    QS_ENTER(c, M_ANY, "fmi3Reset");
    qs_load_start(in);
    in->state = QS_INSTANTIATED;
    return fmi3OK;
}

/* ---- FMI 3.0: getting and setting values -------------------------------------------------- */

/* A typed getter: checks, outputs brought up to date, each value converted from its double. */
#define QS_GETTER(FN, CTYPE, CODE, CONVERT)                                                        \
    fmi3Status FN(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, CTYPE values[],       \
                  size_t nValues)                                                                  \
    {                                                                                              \
        size_t i;                                                                                  \
        QS_ENTER(c, QS_GET_STATES, #FN);                                                           \
        if (qs_check_vr(in, vr, nvr, values, nValues, CODE, #FN) != fmi3OK)                        \
            return fmi3Error;                                                                      \
        if (qs_refresh(in, vr, nvr, #FN) != fmi3OK)                                                \
            return fmi3Error;                                                                      \
        for (i = 0; i < nvr; ++i) {                                                                \
            double x = vr[i] == QS_TIME_VR ? in->time : in->v[vr[i]];                              \
            values[i] = CONVERT;                                                                   \
        }                                                                                          \
        return fmi3OK;                                                                             \
    }

/* A typed setter: checks, the values as doubles, each settable (and finite), stored. */
#define QS_SETTER(FN, CTYPE, CODE, CONVERT)                                                        \
    fmi3Status FN(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const CTYPE values[], \
                  size_t nValues)                                                                  \
    {                                                                                              \
        size_t i;                                                                                  \
        double buf[64];                                                                            \
        double *d;                                                                                 \
        fmi3Status status;                                                                         \
        QS_ENTER(c, QS_SET_STATES, #FN);                                                           \
        if (qs_check_vr(in, vr, nvr, values, nValues, CODE, #FN) != fmi3OK)                        \
            return fmi3Error;                                                                      \
        d = nvr <= 64 ? buf : (double *)malloc(nvr * sizeof(double));                              \
        if (d == NULL)                                                                             \
            return qs_fail(in, "%s: out of memory", #FN);                                          \
        for (i = 0; i < nvr; ++i)                                                                  \
            d[i] = CONVERT;                                                                        \
        status = qs_set_checked(in, vr, nvr, d, #FN);                                              \
        if (d != buf)                                                                              \
            free(d);                                                                               \
        return status;                                                                             \
    }

QS_GETTER(fmi3GetFloat64, fmi3Float64, 'R', x)
QS_GETTER(fmi3GetInt32, fmi3Int32, 'I', (fmi3Int32)x)
QS_GETTER(fmi3GetInt64, fmi3Int64, 'E', (fmi3Int64)x) /* Enumerations */
QS_GETTER(fmi3GetBoolean, fmi3Boolean, 'B', x != 0.0 ? fmi3True : fmi3False)
/* types no variable of these FMUs has: any value reference is refused */
QS_GETTER(fmi3GetFloat32, fmi3Float32, 'f', (fmi3Float32)x)
QS_GETTER(fmi3GetInt8, fmi3Int8, 'a', (fmi3Int8)x)
QS_GETTER(fmi3GetUInt8, fmi3UInt8, 'b', (fmi3UInt8)x)
QS_GETTER(fmi3GetInt16, fmi3Int16, 'c', (fmi3Int16)x)
QS_GETTER(fmi3GetUInt16, fmi3UInt16, 'd', (fmi3UInt16)x)
QS_GETTER(fmi3GetUInt32, fmi3UInt32, 'e', (fmi3UInt32)x)
QS_GETTER(fmi3GetUInt64, fmi3UInt64, 'h', (fmi3UInt64)x)

QS_SETTER(fmi3SetFloat64, fmi3Float64, 'R', values[i])
QS_SETTER(fmi3SetInt32, fmi3Int32, 'I', (double)values[i])
QS_SETTER(fmi3SetInt64, fmi3Int64, 'E', (double)values[i]) /* Enumerations */
QS_SETTER(fmi3SetBoolean, fmi3Boolean, 'B', values[i] ? 1.0 : 0.0)
QS_SETTER(fmi3SetFloat32, fmi3Float32, 'f', (double)values[i])
QS_SETTER(fmi3SetInt8, fmi3Int8, 'a', (double)values[i])
QS_SETTER(fmi3SetUInt8, fmi3UInt8, 'b', (double)values[i])
QS_SETTER(fmi3SetInt16, fmi3Int16, 'c', (double)values[i])
QS_SETTER(fmi3SetUInt16, fmi3UInt16, 'd', (double)values[i])
QS_SETTER(fmi3SetUInt32, fmi3UInt32, 'e', (double)values[i])
QS_SETTER(fmi3SetUInt64, fmi3UInt64, 'h', (double)values[i])

/* String, Binary and Clock: no variable of these types, so the checks refuse any value
 * reference and an empty call does nothing. */
fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         fmi3String values[], size_t nValues)
{
    QS_ENTER(c, QS_GET_STATES, "fmi3GetString");
    return qs_check_vr(in, vr, nvr, values, nValues, 'S', "fmi3GetString");
}

fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         const fmi3String values[], size_t nValues)
{
    QS_ENTER(c, QS_SET_STATES, "fmi3SetString");
    return qs_check_vr(in, vr, nvr, values, nValues, 'S', "fmi3SetString");
}

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    QS_ENTER(c, QS_GET_STATES, "fmi3GetBinary");
    (void)valueSizes;
    return qs_check_vr(in, vr, nvr, values, nValues, 'y', "fmi3GetBinary");
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    QS_ENTER(c, QS_SET_STATES, "fmi3SetBinary");
    (void)valueSizes;
    return qs_check_vr(in, vr, nvr, values, nValues, 'y', "fmi3SetBinary");
}

fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Clock values[])
{
    QS_ENTER(c, M_ANY, "fmi3GetClock");
    return qs_check_vr(in, vr, nvr, values, nvr, 'k', "fmi3GetClock");
}

fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[])
{
    QS_ENTER(c, M_ANY, "fmi3SetClock");
    return qs_check_vr(in, vr, nvr, values, nvr, 'k', "fmi3SetClock");
}

/* ---- FMI 3.0: FMU state (the FMI 2.0 twin's format) --------------------------------------- */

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

/* The header of a serialised state: 0 if it is one of this FMU's, else fmi3Error logged. */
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
        qs_fail(in,
                "%s: the state belongs to another FMU (instantiation token %s, this FMU "
                "is %s)",
                call, guid, QS_FMU.guid);
        return 1;
    }
    return 0;
}

/* Check a serialised state; 0 if usable, else fmi3Error logged naming the defect. */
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

static qs_state *qs_state_of(fmi3FMUState s)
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

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *FMUState)
{
    qs_state *st;
    size_t size = qs_state_size();
    QS_ENTER(c, M_INSTANTIATED | M_INIT | M_STEP | M_TERMINATED, "fmi3GetFMUState");
    if (FMUState == NULL)
        return qs_fail(in, "fmi3GetFMUState: the state pointer is NULL");
    st = NULL;
    if (*FMUState != NULL) {
        st = qs_state_of(*FMUState);
        if (st == NULL)
            return qs_fail(in, "fmi3GetFMUState: *FMUState is neither NULL nor a state "
                               "of this FMU");
        if (st->size != size)
            return qs_fail(in, "fmi3GetFMUState: *FMUState is a state of another FMU");
    } else {
        st = qs_new_state(size);
        if (st == NULL)
            return qs_fail(in, "fmi3GetFMUState: out of memory");
    }
    qs_write_state(in, st->data);
    *FMUState = st;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState FMUState)
{
    const unsigned char *p;
    size_t nv = QS_FMU.n_vars * sizeof(double);
    uint32_t flags;
    qs_state *st;
    QS_ENTER(c, M_ANY, "fmi3SetFMUState");
    st = qs_state_of(FMUState);
    if (st == NULL)
        return qs_fail(in, "fmi3SetFMUState: not a state of this FMU (NULL or freed)");
    if (qs_check_state(in, st->data, st->size, "fmi3SetFMUState"))
        return fmi3Error;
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
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *FMUState)
{
    qs_state *st;
    QS_ENTER(c, M_ANY, "fmi3FreeFMUState");
    if (FMUState == NULL || *FMUState == NULL)
        return fmi3OK;
    st = qs_state_of(*FMUState);
    if (st == NULL)
        return qs_fail(in, "fmi3FreeFMUState: not a state of this FMU");
    st->tag = 0;
    free(st);
    *FMUState = NULL;
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState FMUState, size_t *size)
{
    qs_state *st;
    QS_ENTER(c, M_ANY, "fmi3SerializedFMUStateSize");
    st = qs_state_of(FMUState);
    if (st == NULL || size == NULL)
        return qs_fail(in, "fmi3SerializedFMUStateSize: not a state of this FMU");
    *size = st->size;
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size)
{
    qs_state *st;
    QS_ENTER(c, M_ANY, "fmi3SerializeFMUState");
    st = qs_state_of(FMUState);
    if (st == NULL)
        return qs_fail(in, "fmi3SerializeFMUState: not a state of this FMU");
    if (serializedState == NULL || size < st->size)
        return qs_fail(in,
                       "fmi3SerializeFMUState: the buffer (%u bytes) is smaller than "
                       "the state (%u bytes)",
                       (unsigned)size, (unsigned)st->size);
    memcpy(serializedState, st->data, st->size);
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    qs_state *st;
    QS_ENTER(c, M_ANY, "fmi3DeserializeFMUState");
    if (FMUState == NULL)
        return qs_fail(in, "fmi3DeserializeFMUState: the state pointer is NULL");
    if (qs_check_state(in, (const unsigned char *)serializedState, size, "fmi3DeserializeFMUState"))
        return fmi3Error;
    st = qs_state_of(*FMUState); /* a state of ours to reuse, as fmi3GetFMUState does */
    if (st == NULL || st->size != size) {
        st = qs_new_state(size);
        if (st == NULL)
            return qs_fail(in, "fmi3DeserializeFMUState: out of memory");
    }
    memcpy(st->data, serializedState, size);
    *FMUState = st;
    return fmi3OK;
}

/* ---- FMI 3.0: stepping -------------------------------------------------------------------- */

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    char nt[64], nh[64];
    QS_ENTER(c, M_STEP, "fmi3DoStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    qs_format_double(nt, sizeof nt, currentCommunicationPoint);
    qs_format_double(nh, sizeof nh, communicationStepSize);
    if (eventHandlingNeeded == NULL || terminateSimulation == NULL || earlyReturn == NULL ||
        lastSuccessfulTime == NULL)
        return qs_fail(in,
                       "fmi3DoStep(t=%s, h=%s): an out-argument (eventHandlingNeeded, "
                       "terminateSimulation, earlyReturn, lastSuccessfulTime) is NULL",
                       nt, nh);
    *eventHandlingNeeded = fmi3False; /* no events */
    *terminateSimulation = fmi3False; /* the FMU never asks to end the simulation */
    *earlyReturn = fmi3False;         /* every step is completed */
    *lastSuccessfulTime = in->time;
    if (!(communicationStepSize > 0.0) || !isfinite(communicationStepSize) ||
        !isfinite(currentCommunicationPoint))
        return qs_fail(in,
                       "fmi3DoStep(t=%s, h=%s): the step size must be a finite number "
                       "> 0 at a finite time",
                       nt, nh);
    in->msg[0] = '\0';
    if (QS_FMU.model->step(in->v, in->extra, currentCommunicationPoint, communicationStepSize,
                           in->msg, sizeof in->msg))
        return qs_fail(in, "doStep(t=%s, h=%s) failed: %s", nt, nh,
                       in->msg[0] ? in->msg : "the model's step failed");
    in->time = currentCommunicationPoint + communicationStepSize;
    in->dirty = 0;
    *lastSuccessfulTime = in->time;
    return fmi3OK;
}

/* ---- FMI 3.0: what these FMUs do not provide (each an fmi3Error saying why) ---------------- */

#define QS_NOT_PROVIDED(call, why)                                                                 \
    QS_ENTER(c, M_ANY, call);                                                                      \
    return qs_fail(in, "%s: not provided (%s)", call, why)

#define QS_NO_EVENTS                                                                               \
    "hasEventMode is false: no clocks, no events; the controller's sample is "                     \
    "internal to its step"
#define QS_NO_ME "a co-simulation FMU, not a model-exchange one"

fmi3Status fmi3EnterEventMode(fmi3Instance c)
{
    QS_NOT_PROVIDED("fmi3EnterEventMode", QS_NO_EVENTS);
}

fmi3Status fmi3EnterStepMode(fmi3Instance c)
{
    QS_NOT_PROVIDED("fmi3EnterStepMode",
                    "Step Mode follows fmi3ExitInitializationMode; " QS_NO_EVENTS);
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c)
{
    QS_NOT_PROVIDED("fmi3EvaluateDiscreteStates", QS_NO_EVENTS);
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime)
{
    (void)discreteStatesNeedUpdate;
    (void)terminateSimulation;
    (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged;
    (void)nextEventTimeDefined;
    (void)nextEventTime;
    QS_NOT_PROVIDED("fmi3UpdateDiscreteStates", QS_NO_EVENTS);
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance c)
{
    QS_NOT_PROVIDED("fmi3EnterConfigurationMode", "no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance c)
{
    QS_NOT_PROVIDED("fmi3ExitConfigurationMode", "no structural parameters");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference vr,
                                               size_t *nDependencies)
{
    (void)vr;
    (void)nDependencies;
    QS_NOT_PROVIDED("fmi3GetNumberOfVariableDependencies",
                    "providesPerElementDependencies is false; see the ModelStructure");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies)
{
    (void)dependent;
    (void)elementIndicesOfDependent;
    (void)independents;
    (void)elementIndicesOfIndependents;
    (void)dependencyKinds;
    (void)nDependencies;
    QS_NOT_PROVIDED("fmi3GetVariableDependencies",
                    "providesPerElementDependencies is false; see the ModelStructure");
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    QS_NOT_PROVIDED("fmi3GetDirectionalDerivative", "providesDirectionalDerivatives is false");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    QS_NOT_PROVIDED("fmi3GetAdjointDerivative", "providesAdjointDerivatives is false");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues)
{
    (void)vr;
    (void)nvr;
    (void)orders;
    (void)values;
    (void)nValues;
    QS_NOT_PROVIDED("fmi3GetOutputDerivatives", "maxOutputDerivativeOrder is 0");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
{
    (void)vr;
    (void)nvr;
    (void)intervals;
    (void)qualifiers;
    QS_NOT_PROVIDED("fmi3GetIntervalDecimal", QS_NO_EVENTS);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[])
{
    (void)vr;
    (void)nvr;
    (void)counters;
    (void)resolutions;
    (void)qualifiers;
    QS_NOT_PROVIDED("fmi3GetIntervalFraction", QS_NO_EVENTS);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Float64 shifts[])
{
    (void)vr;
    (void)nvr;
    (void)shifts;
    QS_NOT_PROVIDED("fmi3GetShiftDecimal", QS_NO_EVENTS);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)vr;
    (void)nvr;
    (void)counters;
    (void)resolutions;
    QS_NOT_PROVIDED("fmi3GetShiftFraction", QS_NO_EVENTS);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[])
{
    (void)vr;
    (void)nvr;
    (void)intervals;
    QS_NOT_PROVIDED("fmi3SetIntervalDecimal", QS_NO_EVENTS);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr;
    (void)nvr;
    (void)counters;
    (void)resolutions;
    QS_NOT_PROVIDED("fmi3SetIntervalFraction", QS_NO_EVENTS);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[])
{
    (void)vr;
    (void)nvr;
    (void)shifts;
    QS_NOT_PROVIDED("fmi3SetShiftDecimal", QS_NO_EVENTS);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr;
    (void)nvr;
    (void)counters;
    (void)resolutions;
    QS_NOT_PROVIDED("fmi3SetShiftFraction", QS_NO_EVENTS);
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    (void)clockReference;
    (void)activationTime;
    QS_NOT_PROVIDED("fmi3ActivateModelPartition", "a co-simulation FMU, not a scheduled-"
                                                  "execution one");
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c)
{
    QS_NOT_PROVIDED("fmi3EnterContinuousTimeMode", QS_NO_ME);
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    (void)enterEventMode;
    (void)terminateSimulation;
    QS_NOT_PROVIDED("fmi3CompletedIntegratorStep", QS_NO_ME);
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time)
{
    (void)time;
    QS_NOT_PROVIDED("fmi3SetTime", QS_NO_ME);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    (void)continuousStates;
    (void)nContinuousStates;
    QS_NOT_PROVIDED("fmi3SetContinuousStates", QS_NO_ME);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 derivatives[],
                                             size_t nContinuousStates)
{
    (void)derivatives;
    (void)nContinuousStates;
    QS_NOT_PROVIDED("fmi3GetContinuousStateDerivatives", QS_NO_ME);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 eventIndicators[],
                                  size_t nEventIndicators)
{
    (void)eventIndicators;
    (void)nEventIndicators;
    QS_NOT_PROVIDED("fmi3GetEventIndicators", QS_NO_ME);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    (void)continuousStates;
    (void)nContinuousStates;
    QS_NOT_PROVIDED("fmi3GetContinuousStates", QS_NO_ME);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[],
                                             size_t nContinuousStates)
{
    (void)nominals;
    (void)nContinuousStates;
    QS_NOT_PROVIDED("fmi3GetNominalsOfContinuousStates", QS_NO_ME);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *nEventIndicators)
{
    (void)nEventIndicators;
    QS_NOT_PROVIDED("fmi3GetNumberOfEventIndicators", QS_NO_ME);
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *nContinuousStates)
{
    (void)nContinuousStates;
    QS_NOT_PROVIDED("fmi3GetNumberOfContinuousStates", QS_NO_ME);
}
