/* A tiny FMI 2.0 co-simulation core for the test FMUs of the typed-exchange tests.
 *
 * The including file defines N_VARS, the tables TYPE[] ('R', 'I', 'B', 'S'), START_R[],
 * START_S[] (string starts, NULL where not a String) and the function
 * `static void model_step(Inst *m)` that updates the outputs from the parameters and inputs
 * (called in fmi2DoStep, after the step's time advanced). Compiled with -DCORE_GUID='"..."',
 * fmi2Instantiate refuses any other GUID (logged, NULL returned). Every variable is one slot of
 * `r` (Real/Integer/Boolean as double) or `s` (String). Test code only: BSD-3-Clause. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

typedef struct {
    double r[N_VARS];
    char *s[N_VARS];
    double t;
    int steps;
    fmi2CallbackFunctions cb;
} Inst;

static void model_step(Inst *m);

static char *dup(const char *x)
{
    size_t n = strlen(x) + 1;
    char *c = (char *)malloc(n);
    memcpy(c, x, n);
    return c;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible,
                              fmi2Boolean logging)
{
    (void)name;
    (void)type;
    (void)guid;
    (void)res;
    (void)visible;
    (void)logging;
#ifdef CORE_GUID
    /* as the Reference FMUs do: refuse a model description written for another binary */
    if (!guid || strcmp(guid, CORE_GUID) != 0) {
        if (cb && cb->logger)
            cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
                       "wrong GUID %s, this binary is %s", guid ? guid : "(null)", CORE_GUID);
        return NULL;
    }
#endif
    Inst *m = (Inst *)calloc(1, sizeof(Inst));
    if (!m)
        return NULL;
    if (cb)
        m->cb = *cb;
    for (int k = 0; k < N_VARS; k++) {
        m->r[k] = START_R[k];
        m->s[k] = START_S[k] ? dup(START_S[k]) : NULL;
    }
    return m;
}

void fmi2FreeInstance(fmi2Component c)
{
    Inst *m = (Inst *)c;
    if (!m)
        return;
    for (int k = 0; k < N_VARS; k++)
        free(m->s[k]);
    free(m);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[])
{
    (void)c;
    (void)on;
    (void)n;
    (void)cat;
    return fmi2OK;
}
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real t0,
                               fmi2Boolean stopDef, fmi2Real stop)
{
    (void)tolDef;
    (void)tol;
    (void)stopDef;
    (void)stop;
    ((Inst *)c)->t = t0;
    return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    (void)c;
    return fmi2OK;
}
fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    (void)c;
    return fmi2OK;
}
fmi2Status fmi2Terminate(fmi2Component c)
{
    (void)c;
    return fmi2OK;
}
fmi2Status fmi2Reset(fmi2Component c)
{
    (void)c;
    return fmi2Error;
}

static fmi2Status check(const fmi2ValueReference vr[], size_t n, char type)
{
    for (size_t k = 0; k < n; k++)
        if (vr[k] >= N_VARS || TYPE[vr[k]] != type)
            return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[])
{
    if (check(vr, n, 'R'))
        return fmi2Error;
    for (size_t k = 0; k < n; k++)
        v[k] = ((Inst *)c)->r[vr[k]];
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[])
{
    if (check(vr, n, 'I'))
        return fmi2Error;
    for (size_t k = 0; k < n; k++)
        v[k] = (fmi2Integer)((Inst *)c)->r[vr[k]];
    return fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[])
{
    if (check(vr, n, 'B'))
        return fmi2Error;
    for (size_t k = 0; k < n; k++)
        v[k] = ((Inst *)c)->r[vr[k]] != 0.0;
    return fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[])
{
    if (check(vr, n, 'S'))
        return fmi2Error;
    for (size_t k = 0; k < n; k++)
        v[k] = ((Inst *)c)->s[vr[k]];
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[])
{
    if (check(vr, n, 'R'))
        return fmi2Error;
    for (size_t k = 0; k < n; k++)
        ((Inst *)c)->r[vr[k]] = v[k];
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Integer v[])
{
    if (check(vr, n, 'I'))
        return fmi2Error;
    for (size_t k = 0; k < n; k++)
        ((Inst *)c)->r[vr[k]] = v[k];
    return fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Boolean v[])
{
    if (check(vr, n, 'B'))
        return fmi2Error;
    for (size_t k = 0; k < n; k++)
        ((Inst *)c)->r[vr[k]] = v[k] ? 1.0 : 0.0;
    return fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         const fmi2String v[])
{
    if (check(vr, n, 'S'))
        return fmi2Error;
    Inst *m = (Inst *)c;
    for (size_t k = 0; k < n; k++) {
        free(m->s[vr[k]]);
        m->s[vr[k]] = dup(v[k] ? v[k] : "");
    }
    return fmi2OK;
}
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noPrior)
{
    (void)noPrior;
    if (!(h > 0))
        return fmi2Error;
    Inst *m = (Inst *)c;
    m->t = t + h;
    m->steps++;
    model_step(m);
    return fmi2OK;
}
fmi2Status fmi2CancelStep(fmi2Component c)
{
    (void)c;
    return fmi2Error;
}
#define UNSUPPORTED(sig)                                                                           \
    sig { return fmi2Error; }
UNSUPPORTED(fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s))
UNSUPPORTED(fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s))
UNSUPPORTED(fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s))
UNSUPPORTED(fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n))
UNSUPPORTED(fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[],
                                             size_t n))
UNSUPPORTED(fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n,
                                               fmi2FMUstate *s))
UNSUPPORTED(fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[],
                                                    size_t nu, const fmi2ValueReference z[],
                                                    size_t nz, const fmi2Real dv[], fmi2Real dz[]))
UNSUPPORTED(fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                                   size_t n, const fmi2Integer o[],
                                                   const fmi2Real v[]))
UNSUPPORTED(fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                                    size_t n, const fmi2Integer o[], fmi2Real v[]))
UNSUPPORTED(fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v))
UNSUPPORTED(fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v))
UNSUPPORTED(fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k,
                                            fmi2Integer *v))
UNSUPPORTED(fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k,
                                            fmi2Boolean *v))
UNSUPPORTED(fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v))
