/* IdealBattery: a user's own FMI 2.0 co-simulation FMU for the quadcopter system, in C.
 *
 * v_batt = E - R*i_total, i_total = current_1 + ... + current_4, the charge drawn integrated
 * exactly for the held inputs (charge += i_total*h per doStep), soc = 1 - charge/(3600*capacity),
 * remaining = 3600*capacity - charge, i_mean = charge/(t - t0), i_avail = i_max/4.
 * A NaN or infinite input is refused by fmi2SetReal, and a total current above i_max makes
 * fmi2DoStep return fmi2Error; both log a message that names the variable and the value.
 *
 * Written for examples/ideal_battery/build.py (headers: fmpy's copy of the FMI 2.0 ones).
 * BSD-3-Clause, quadsim contributors.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

enum {
    VR_E,
    VR_R,
    VR_CAPACITY,
    VR_I_MAX,
    VR_CURRENT_1,
    VR_CURRENT_2,
    VR_CURRENT_3,
    VR_CURRENT_4,
    VR_V_BATT,
    VR_I_AVAIL,
    VR_SOC,
    VR_I_TOTAL,
    VR_I_MEAN,
    VR_REMAINING,
    N_VR
};

static const char *NAMES[N_VR] = {"E",         "R",         "capacity",  "i_max",    "current_1",
                                  "current_2", "current_3", "current_4", "v_batt",   "i_avail",
                                  "soc",       "i_total",   "i_mean",    "remaining"};

typedef struct {
    double p[4];   /* E, R, capacity, i_max */
    double u[4];   /* the four currents */
    double charge; /* A.s drawn since the start */
    double t0, t;  /* start and current time */
} State;

typedef struct {
    State s;
    fmi2CallbackFunctions cb;
    char *name;
    fmi2Boolean logging;
} Instance;

static void say(Instance *c, fmi2Status status, const char *fmt, double a, double b,
                const char *which)
{
    if (c->cb.logger == NULL || !c->logging)
        return;
    c->cb.logger(c->cb.componentEnvironment, c->name, status, "logStatusError", fmt, which, a, b);
}

static double total(const State *s) { return s->u[0] + s->u[1] + s->u[2] + s->u[3]; }

static double value(const State *s, fmi2ValueReference vr)
{
    const double cap = 3600.0 * s->p[VR_CAPACITY];
    const double span = s->t - s->t0;
    switch (vr) {
    case VR_E:
    case VR_R:
    case VR_CAPACITY:
    case VR_I_MAX: return s->p[vr];
    case VR_CURRENT_1:
    case VR_CURRENT_2:
    case VR_CURRENT_3:
    case VR_CURRENT_4: return s->u[vr - VR_CURRENT_1];
    case VR_V_BATT: return s->p[VR_E] - s->p[VR_R] * total(s);
    case VR_I_AVAIL: return 0.25 * s->p[VR_I_MAX];
    case VR_SOC: return 1.0 - s->charge / cap;
    case VR_I_TOTAL: return total(s);
    case VR_I_MEAN: return span > 0.0 ? s->charge / span : 0.0;
    case VR_REMAINING: return cap - s->charge;
    default: return NAN;
    }
}

/* ---- FMI 2.0 ------------------------------------------------------------------------- */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String guid,
                              fmi2String resources, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    (void)resources;
    (void)visible;
    if (fmuType != fmi2CoSimulation || guid == NULL ||
        strcmp(guid, "{6c1f5a0e-3b7d-4e57-9a55-2f8c0d4b1e93}") != 0)
        return NULL;
    Instance *c = calloc(1, sizeof(Instance));
    if (c == NULL)
        return NULL;
    if (functions != NULL)
        c->cb = *functions;
    const char *name = instanceName != NULL ? instanceName : "IdealBattery";
    c->name = malloc(strlen(name) + 1);
    if (c->name == NULL) {
        free(c);
        return NULL;
    }
    strcpy(c->name, name);
    c->logging = loggingOn;
    c->s.p[VR_E] = 11.1;
    c->s.p[VR_R] = 0.01;
    c->s.p[VR_CAPACITY] = 1.3;
    c->s.p[VR_I_MAX] = 1000.0;
    return c;
}

void fmi2FreeInstance(fmi2Component c)
{
    if (c == NULL)
        return;
    free(((Instance *)c)->name);
    free(c);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                               const fmi2String categories[])
{
    (void)n;
    (void)categories;
    ((Instance *)c)->logging = on;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol,
                               fmi2Real start, fmi2Boolean stopDefined, fmi2Real stop)
{
    (void)tolDefined;
    (void)tol;
    (void)stopDefined;
    (void)stop;
    Instance *x = c;
    x->s.t0 = x->s.t = start;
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
    Instance *x = c;
    double p[4];
    memcpy(p, x->s.p, sizeof p);
    memset(&x->s, 0, sizeof x->s);
    memcpy(x->s.p, p, sizeof p);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[])
{
    Instance *x = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_VR)
            return fmi2Error;
        v[i] = value(&x->s, vr[i]);
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[])
{
    Instance *x = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= VR_V_BATT)
            return fmi2Error; /* outputs cannot be set */
        if (!isfinite(v[i])) {
            say(x, fmi2Error, "%s = %g refused: not a finite number", v[i], 0.0, NAMES[vr[i]]);
            return fmi2Error;
        }
        if (vr[i] <= VR_I_MAX) {
            if (vr[i] != VR_E && v[i] < 0.0) {
                say(x, fmi2Error, "%s = %g refused: must not be negative", v[i], 0.0, NAMES[vr[i]]);
                return fmi2Error;
            }
            x->s.p[vr[i]] = v[i];
        } else {
            x->s.u[vr[i] - VR_CURRENT_1] = v[i];
        }
    }
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noPrior)
{
    (void)noPrior;
    Instance *x = c;
    const double i = total(&x->s);
    if (i > x->s.p[VR_I_MAX]) {
        say(x, fmi2Error, "%s = %g A exceeds i_max = %g A", i, x->s.p[VR_I_MAX], "i_total");
        return fmi2Error;
    }
    x->s.charge += i * h;
    x->s.t = t + h;
    return fmi2OK;
}

/* state: a copy of State (get/set for importers that step back) */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    State *copy = *state != NULL ? (State *)*state : malloc(sizeof(State));
    if (copy == NULL)
        return fmi2Error;
    *copy = ((Instance *)c)->s;
    *state = copy;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    if (state == NULL)
        return fmi2Error;
    ((Instance *)c)->s = *(State *)state;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    (void)c;
    free(*state);
    *state = NULL;
    return fmi2OK;
}

/* ---- not supported (declared by the model description's capability flags) -------------- */
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[])
{
    (void)c;
    (void)vr;
    (void)v;
    return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[])
{
    (void)c;
    (void)vr;
    (void)v;
    return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[])
{
    (void)c;
    (void)vr;
    (void)v;
    return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Integer v[])
{
    (void)c;
    (void)vr;
    (void)v;
    return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Boolean v[])
{
    (void)c;
    (void)vr;
    (void)v;
    return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         const fmi2String v[])
{
    (void)c;
    (void)vr;
    (void)v;
    return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *size)
{
    (void)c;
    (void)s;
    (void)size;
    return fmi2Error;
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n)
{
    (void)c;
    (void)s;
    (void)b;
    (void)n;
    return fmi2Error;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s)
{
    (void)c;
    (void)b;
    (void)n;
    (void)s;
    return fmi2Error;
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz,
                                        const fmi2Real dv[], fmi2Real dz[])
{
    (void)c;
    (void)u;
    (void)nu;
    (void)z;
    (void)nz;
    (void)dv;
    (void)dz;
    return fmi2Error;
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real v[])
{
    (void)c;
    (void)vr;
    (void)n;
    (void)order;
    (void)v;
    return fmi2Error;
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real v[])
{
    (void)c;
    (void)vr;
    (void)n;
    (void)order;
    (void)v;
    return fmi2Error;
}
fmi2Status fmi2CancelStep(fmi2Component c)
{
    (void)c;
    return fmi2Error;
}
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v)
{
    (void)c;
    (void)k;
    (void)v;
    return fmi2Discard;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v)
{
    if (k != fmi2LastSuccessfulTime)
        return fmi2Discard;
    *v = ((Instance *)c)->s.t;
    return fmi2OK;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v)
{
    (void)c;
    (void)k;
    (void)v;
    return fmi2Discard;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v)
{
    (void)c;
    (void)k;
    (void)v;
    return fmi2Discard;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v)
{
    (void)c;
    (void)k;
    (void)v;
    return fmi2Discard;
}
