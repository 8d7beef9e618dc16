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
 * a check and a copy): the layout and the checks of qs_instance.h, the FMU's GUID in its GUID
 * field. Setting a state restores the machine state it was taken in (a rollback out of the
 * error state included).
 *
 * Logging. Errors are always sent to the importer's logger (status fmi2Error, category
 * logStatusError); warnings only with logging on and their category (logStatusWarning or
 * logAll) enabled by fmi2SetDebugLogging (no category named: all). The message is passed as
 * the argument of a "%s" format, so a '%' in a variable name or value is printed as is.
 *
 * Memory comes from calloc/free (canNotUseMemoryManagementFunctions="true").
 */
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "fmi2Functions.h"

/* the FMI 2.0 names of qs_instance.h */
typedef fmi2Status qs_status;
#define QS_OK fmi2OK
#define QS_WARNING fmi2Warning
#define QS_DISCARD fmi2Discard
#define QS_ERR fmi2Error
#define QS_FATAL fmi2Fatal
typedef fmi2ValueReference qs_vr;
typedef fmi2CallbackLogger qs_logger;
typedef fmi2ComponentEnvironment qs_env;
#define QS_INSTANCE_MAGIC 0x51534649u      /* "QSFI": a live instance */
#define QS_STATE_TAG 0x5153535441544531ull /* a live fmi2FMUstate */
static const char *const QS_STATE_NAMES[] = {"instantiated", "initializationMode", "stepComplete",
                                             "terminated", "error"};
#define QS_ERROR_STATE_CALLS "fmi2Get*, fmi2SetFMUstate, fmi2Reset and fmi2FreeInstance"
#define QS_TOKEN_WORD "GUID"
#define QS_STATE_ARG "FMUstate"

#include "qs_instance.h"

static void qs_emit(const qs_instance *in, qs_status status, const char *category, const char *text)
{
    in->logger(in->env, in->name, status, category, "%s", text);
}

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

/* ---- FMI 2.0: inquire, logging, instances ------------------------------------------------ */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    QS_ENTER(c, M_ANY, "fmi2SetDebugLogging");
    return qs_set_debug_logging(in, loggingOn, nCategories, categories, "fmi2SetDebugLogging");
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    qs_instance tmp;
    const char *call = "fmi2Instantiate";
    (void)fmuResourceLocation;
    (void)visible;
    if (functions == NULL || functions->logger == NULL)
        return NULL; /* nowhere to say why */
    qs_temporary(&tmp, functions->logger, functions->componentEnvironment, instanceName);
    if (qs_refuse_name(&tmp, instanceName, call))
        return NULL;
    if (fmuType != fmi2CoSimulation) {
        qs_log(&tmp, fmi2Error,
               "%s: fmi2Instantiate: %s.fmu supports co-simulation only "
               "(fmuType %d requested)",
               instanceName, QS_FMU.model->name, (int)fmuType);
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, QS_FMU.guid) != 0) {
        qs_log(&tmp, fmi2Error,
               "%s: fmi2Instantiate: GUID %s does not match this binary's "
               "%s (model description and binary of different builds)",
               instanceName, fmuGUID ? fmuGUID : "(null)", QS_FMU.guid);
        return NULL;
    }
    if (qs_refuse_model(&tmp, instanceName, call))
        return NULL;
    return qs_new_instance(&tmp, instanceName, loggingOn, call);
}

void fmi2FreeInstance(fmi2Component c) { qs_release(qs_take(c)); }

/* ---- FMI 2.0: initialisation, termination, reset ----------------------------------------- */

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    QS_ENTER(c, M_INSTANTIATED, "fmi2SetupExperiment");
    (void)toleranceDefined;
    (void)tolerance;
    return qs_set_times(in, startTime, stopTimeDefined, stopTime, "fmi2SetupExperiment");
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
    return qs_exit_initialization(in);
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

/* ---- FMI 2.0: FMU state (qs_instance.h) --------------------------------------------------- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    QS_ENTER(c, M_INSTANTIATED | M_INIT | M_STEP | M_TERMINATED, "fmi2GetFMUstate");
    return qs_get_state(in, FMUstate, "fmi2GetFMUstate");
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    QS_ENTER(c, M_ANY, "fmi2SetFMUstate");
    return qs_set_state(in, FMUstate, "fmi2SetFMUstate");
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    QS_ENTER(c, M_ANY, "fmi2FreeFMUstate");
    return qs_free_state(in, FMUstate, "fmi2FreeFMUstate");
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    QS_ENTER(c, M_ANY, "fmi2SerializedFMUstateSize");
    return qs_serialized_size(in, FMUstate, size, "fmi2SerializedFMUstateSize");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size)
{
    QS_ENTER(c, M_ANY, "fmi2SerializeFMUstate");
    return qs_serialize(in, FMUstate, serializedState, size, "fmi2SerializeFMUstate");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    QS_ENTER(c, M_ANY, "fmi2DeSerializeFMUstate");
    return qs_deserialize(in, serializedState, size, FMUstate, "fmi2DeSerializeFMUstate");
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
    QS_ENTER(c, M_STEP, "fmi2DoStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    return qs_do_step(in, currentCommunicationPoint, communicationStepSize, "fmi2DoStep");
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
