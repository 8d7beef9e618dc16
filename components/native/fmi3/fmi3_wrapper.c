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
 * are qs_instance.h's, shared with fmi2_wrapper.c (the same messages). The controller's 1 ms sample
 * is internal to its step(): the FMU declares no clocks, no Event Mode (hasEventMode="false"), no
 * intermediate update; fmi3InstantiateCoSimulation with eventModeUsed or with required intermediate
 * variables is refused.
 *
 * fmi3DoStep(t, h) calls step(v, extra, t, h) with t the importer's communication point and
 * sets *eventHandlingNeeded = *terminateSimulation = *earlyReturn = false and
 * *lastSuccessfulTime = t + h (the time before the step when the step fails).
 *
 * FMU state: the block of qs_instance.h, shared with fmi2_wrapper.c, byte for byte the same
 * layout (the instantiation token in the 48-byte GUID field, machine state 0..3 =
 * Instantiated, InitializationMode, StepMode, Terminated). A state of another FMU (an FMI 2.0
 * twin's included: its GUID is not this token), a truncated or edited one is refused.
 *
 * Logging through the importer's logMessage callback (which may be NULL: no logging). Errors
 * are always logged (category logStatusError); warnings only with logging on and their
 * category (logStatusWarning or logAll) enabled by fmi3SetDebugLogging.
 */
#include <math.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

/* the FMI 3.0 names of qs_instance.h */
typedef fmi3Status qs_status;
#define QS_OK fmi3OK
#define QS_WARNING fmi3Warning
#define QS_DISCARD fmi3Discard
#define QS_ERR fmi3Error
#define QS_FATAL fmi3Fatal
typedef fmi3ValueReference qs_vr;
typedef fmi3LogMessageCallback qs_logger;
typedef fmi3InstanceEnvironment qs_env;
#define QS_INSTANCE_MAGIC 0x51534633u      /* "QSF3": a live FMI 3.0 instance */
#define QS_STATE_TAG 0x5153535441544533ull /* a live fmi3FMUState */
static const char *const QS_STATE_NAMES[] = {"Instantiated", "InitializationMode", "StepMode",
                                             "Terminated", "error"};
#define QS_ERROR_STATE_CALLS "fmi3Get*, fmi3SetFMUState, fmi3Reset and fmi3FreeInstance"
#define QS_TOKEN_WORD "instantiation token"
#define QS_STATE_ARG "FMUState"

#include "qs_instance.h"

#define QS_TIME_VR ((fmi3ValueReference)QS_FMU.n_vars)

static void qs_emit(const qs_instance *in, qs_status status, const char *category, const char *text)
{
    in->logger(in->env, status, category, text);
}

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

/* The type code and name of value reference vr (< n_vars + 1). */
static char qs_type_of(fmi3ValueReference vr) { return vr == QS_TIME_VR ? 'R' : QS_FMU.type[vr]; }

static const char *qs_name_of(fmi3ValueReference vr)
{
    return vr == QS_TIME_VR ? "time" : QS_FMU.names[vr];
}

/* Does `value` (a double holding an integer) appear in the comma-separated list? */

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

/* May variable vr (the independent variable time included) be set in the current state? */
static fmi3Status qs_settable(qs_instance *in, fmi3ValueReference vr, const char *call)
{
    if (vr == QS_TIME_VR)
        return qs_fail(in, "%s: variable time is the independent variable and cannot be set", call);
    return qs_check_settable(in, vr, call);
}

/* Check every value of a set (settable now, a Float64 finite), then store them. */
static fmi3Status qs_set_checked(qs_instance *in, const fmi3ValueReference vr[], size_t nvr,
                                 const double *d, const char *call)
{
    size_t i;
    char num[64];
    for (i = 0; i < nvr; ++i) {
        if (qs_settable(in, vr[i], call) != fmi3OK)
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
    QS_ENTER(c, M_ANY, "fmi3SetDebugLogging");
    return qs_set_debug_logging(in, loggingOn, nCategories, categories, "fmi3SetDebugLogging");
}

/* The arguments of fmi3InstantiateCoSimulation this FMU cannot accept: a message in tmp's
 * log and 1, else 0. */
static int qs_refuse_instantiation(qs_instance *tmp, fmi3String instanceName, fmi3String token,
                                   fmi3Boolean eventModeUsed, size_t nRequiredIntermediateVariables)
{
    const char *call = "fmi3InstantiateCoSimulation";
    const qs_model *m = QS_FMU.model;
    if (qs_refuse_name(tmp, instanceName, call))
        return 1;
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
    return qs_refuse_model(tmp, instanceName, call);
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate)
{
    qs_instance tmp;
    (void)resourcePath;
    (void)visible;
    (void)earlyReturnAllowed; /* allowed, never used: fmi3DoStep always completes the step */
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate;
    qs_temporary(&tmp, logMessage, instanceEnvironment, instanceName);
    if (qs_refuse_instantiation(&tmp, instanceName, instantiationToken, eventModeUsed,
                                nRequiredIntermediateVariables))
        return NULL;
    return qs_new_instance(&tmp, instanceName, loggingOn, "fmi3InstantiateCoSimulation");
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

void fmi3FreeInstance(fmi3Instance c) { qs_release(qs_take(c)); }

/* ---- FMI 3.0: initialisation, termination, reset ----------------------------------------- */

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    QS_ENTER(c, M_INSTANTIATED, "fmi3EnterInitializationMode");
    (void)toleranceDefined;
    (void)tolerance;
    if (qs_set_times(in, startTime, stopTimeDefined, stopTime, "fmi3EnterInitializationMode") !=
        fmi3OK)
        return fmi3Error;
    in->state = QS_INIT;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c)
{
    QS_ENTER(c, M_INIT, "fmi3ExitInitializationMode");
    return qs_exit_initialization(in); /* no Event Mode: straight to Step Mode */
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

/* ---- FMI 3.0: FMU state (qs_instance.h) --------------------------------------------------- */

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *FMUState)
{
    QS_ENTER(c, M_INSTANTIATED | M_INIT | M_STEP | M_TERMINATED, "fmi3GetFMUState");
    return qs_get_state(in, FMUState, "fmi3GetFMUState");
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState FMUState)
{
    QS_ENTER(c, M_ANY, "fmi3SetFMUState");
    return qs_set_state(in, FMUState, "fmi3SetFMUState");
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *FMUState)
{
    QS_ENTER(c, M_ANY, "fmi3FreeFMUState");
    return qs_free_state(in, FMUState, "fmi3FreeFMUState");
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState FMUState, size_t *size)
{
    QS_ENTER(c, M_ANY, "fmi3SerializedFMUStateSize");
    return qs_serialized_size(in, FMUState, size, "fmi3SerializedFMUStateSize");
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size)
{
    QS_ENTER(c, M_ANY, "fmi3SerializeFMUState");
    return qs_serialize(in, FMUState, serializedState, size, "fmi3SerializeFMUState");
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    QS_ENTER(c, M_ANY, "fmi3DeserializeFMUState");
    return qs_deserialize(in, serializedState, size, FMUState, "fmi3DeserializeFMUState");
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
    if (eventHandlingNeeded == NULL || terminateSimulation == NULL || earlyReturn == NULL ||
        lastSuccessfulTime == NULL) {
        qs_format_double(nt, sizeof nt, currentCommunicationPoint);
        qs_format_double(nh, sizeof nh, communicationStepSize);
        return qs_fail(in,
                       "fmi3DoStep(t=%s, h=%s): an out-argument (eventHandlingNeeded, "
                       "terminateSimulation, earlyReturn, lastSuccessfulTime) is NULL",
                       nt, nh);
    }
    *eventHandlingNeeded = fmi3False; /* no events */
    *terminateSimulation = fmi3False; /* the FMU never asks to end the simulation */
    *earlyReturn = fmi3False;         /* every step is completed */
    *lastSuccessfulTime = in->time;
    if (qs_do_step(in, currentCommunicationPoint, communicationStepSize, "fmi3DoStep") != fmi3OK)
        return fmi3Error;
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
