/* A small FMI 3.0 co-simulation FMU with one port of each scalar type, for the master's tests.
 * At each fmi3DoStep (n: the steps done, counted after the step):
 *   y = gain * x + 1;  k_out = k + n;  b_out = !b;  e_out = 3 - e (levels 1, 2);
 *   s_out = s + "+";  f_out = f + n (Float32, in float arithmetic)
 * The outputs are computed from the inputs at fmi3ExitInitializationMode (n = 0) and at the
 * end of each step. */
#include <stdlib.h>
#include <string.h>
#include <stdio.h>
#include "fmi3Functions.h"

typedef struct {
    double gain, x, y, t;
    int32_t k, k_out, n;
    bool b, b_out;
    int64_t e, e_out;
    char s[64], s_out[66];
    float f, f_out;
} Model;

static void outputs(Model *m)
{
    m->y = m->gain * m->x + 1.0;
    m->k_out = m->k + m->n;
    m->b_out = !m->b;
    m->e_out = 3 - m->e;
    snprintf(m->s_out, sizeof m->s_out, "%s+", m->s);
    m->f_out = m->f + (float)m->n;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String res,
                                         fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference vrs[], size_t nvrs,
                                         fmi3InstanceEnvironment env, fmi3LogMessageCallback log,
                                         fmi3IntermediateUpdateCallback update)
{
    Model *m = calloc(1, sizeof(Model));
    (void)name;
    (void)res;
    (void)visible;
    (void)loggingOn;
    (void)eventModeUsed;
    (void)earlyReturnAllowed;
    (void)vrs;
    (void)nvrs;
    (void)update;
    if (strcmp(token, "{5d1c2a3e-0000-4000-8000-000000000003}") != 0) {
        if (log)
            log(env, fmi3Error, "logStatusError", "wrong instantiation token");
        free(m);
        return NULL;
    }
    m->gain = 2.0;
    m->e = 1;
    strcpy(m->s, "a");
    m->f = 0.5f;
    return m;
}
void fmi3FreeInstance(fmi3Instance i) { free(i); }
fmi3Status fmi3EnterInitializationMode(fmi3Instance i, fmi3Boolean td, fmi3Float64 tol,
                                       fmi3Float64 t0, fmi3Boolean sd, fmi3Float64 stop)
{
    (void)td;
    (void)tol;
    (void)sd;
    (void)stop;
    ((Model *)i)->t = t0;
    return fmi3OK;
}
fmi3Status fmi3ExitInitializationMode(fmi3Instance i)
{
    outputs(i);
    return fmi3OK;
}
fmi3Status fmi3Terminate(fmi3Instance i)
{
    (void)i;
    return fmi3OK;
}
fmi3Status fmi3Reset(fmi3Instance i)
{
    (void)i;
    return fmi3Error;
}
fmi3Status fmi3DoStep(fmi3Instance i, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSet,
                      fmi3Boolean *event, fmi3Boolean *stop, fmi3Boolean *early, fmi3Float64 *last)
{
    Model *m = i;
    (void)noSet;
    m->t = t + h;
    m->n += 1;
    outputs(m);
    *event = fmi3False;
    *stop = fmi3False;
    *early = fmi3False;
    *last = m->t;
    return fmi3OK;
}
fmi3Status fmi3SetFloat64(fmi3Instance i, const fmi3ValueReference vr[], size_t n,
                          const fmi3Float64 v[], size_t nv)
{
    Model *m = i;
    if (n != nv)
        return fmi3Error;
    for (size_t j = 0; j < n; j++) {
        if (vr[j] == 1)
            m->gain = v[j];
        else if (vr[j] == 2)
            m->x = v[j];
        else
            return fmi3Error;
    }
    return fmi3OK;
}
fmi3Status fmi3GetFloat64(fmi3Instance i, const fmi3ValueReference vr[], size_t n, fmi3Float64 v[],
                          size_t nv)
{
    Model *m = i;
    if (n != nv)
        return fmi3Error;
    for (size_t j = 0; j < n; j++) {
        switch (vr[j]) {
        case 0: v[j] = m->t; break;
        case 1: v[j] = m->gain; break;
        case 2: v[j] = m->x; break;
        case 3: v[j] = m->y; break;
        default: return fmi3Error;
        }
    }
    return fmi3OK;
}
fmi3Status fmi3SetFloat32(fmi3Instance i, const fmi3ValueReference vr[], size_t n,
                          const fmi3Float32 v[], size_t nv)
{
    if (n != nv)
        return fmi3Error;
    for (size_t j = 0; j < n; j++) {
        if (vr[j] != 12)
            return fmi3Error;
        ((Model *)i)->f = v[j];
    }
    return fmi3OK;
}
fmi3Status fmi3GetFloat32(fmi3Instance i, const fmi3ValueReference vr[], size_t n, fmi3Float32 v[],
                          size_t nv)
{
    Model *m = i;
    if (n != nv)
        return fmi3Error;
    for (size_t j = 0; j < n; j++) {
        if (vr[j] == 12)
            v[j] = m->f;
        else if (vr[j] == 13)
            v[j] = m->f_out;
        else
            return fmi3Error;
    }
    return fmi3OK;
}
fmi3Status fmi3SetInt32(fmi3Instance i, const fmi3ValueReference vr[], size_t n,
                        const fmi3Int32 v[], size_t nv)
{
    if (n != nv)
        return fmi3Error;
    for (size_t j = 0; j < n; j++) {
        if (vr[j] != 4)
            return fmi3Error;
        ((Model *)i)->k = v[j];
    }
    return fmi3OK;
}
fmi3Status fmi3GetInt32(fmi3Instance i, const fmi3ValueReference vr[], size_t n, fmi3Int32 v[],
                        size_t nv)
{
    Model *m = i;
    if (n != nv)
        return fmi3Error;
    for (size_t j = 0; j < n; j++) {
        if (vr[j] == 4)
            v[j] = m->k;
        else if (vr[j] == 5)
            v[j] = m->k_out;
        else
            return fmi3Error;
    }
    return fmi3OK;
}
fmi3Status fmi3SetBoolean(fmi3Instance i, const fmi3ValueReference vr[], size_t n,
                          const fmi3Boolean v[], size_t nv)
{
    if (n != nv)
        return fmi3Error;
    for (size_t j = 0; j < n; j++) {
        if (vr[j] != 6)
            return fmi3Error;
        ((Model *)i)->b = v[j];
    }
    return fmi3OK;
}
fmi3Status fmi3GetBoolean(fmi3Instance i, const fmi3ValueReference vr[], size_t n, fmi3Boolean v[],
                          size_t nv)
{
    Model *m = i;
    if (n != nv)
        return fmi3Error;
    for (size_t j = 0; j < n; j++) {
        if (vr[j] == 6)
            v[j] = m->b;
        else if (vr[j] == 7)
            v[j] = m->b_out;
        else
            return fmi3Error;
    }
    return fmi3OK;
}
fmi3Status fmi3SetInt64(fmi3Instance i, const fmi3ValueReference vr[], size_t n,
                        const fmi3Int64 v[], size_t nv)
{
    if (n != nv)
        return fmi3Error;
    for (size_t j = 0; j < n; j++) {
        if (vr[j] != 8 || v[j] < 1 || v[j] > 2)
            return fmi3Error;
        ((Model *)i)->e = v[j];
    }
    return fmi3OK;
}
fmi3Status fmi3GetInt64(fmi3Instance i, const fmi3ValueReference vr[], size_t n, fmi3Int64 v[],
                        size_t nv)
{
    Model *m = i;
    if (n != nv)
        return fmi3Error;
    for (size_t j = 0; j < n; j++) {
        if (vr[j] == 8)
            v[j] = m->e;
        else if (vr[j] == 9)
            v[j] = m->e_out;
        else
            return fmi3Error;
    }
    return fmi3OK;
}
fmi3Status fmi3SetString(fmi3Instance i, const fmi3ValueReference vr[], size_t n,
                         const fmi3String v[], size_t nv)
{
    Model *m = i;
    if (n != nv)
        return fmi3Error;
    for (size_t j = 0; j < n; j++) {
        if (vr[j] != 10 || strlen(v[j]) >= sizeof m->s)
            return fmi3Error;
        strcpy(m->s, v[j]);
    }
    return fmi3OK;
}
fmi3Status fmi3GetString(fmi3Instance i, const fmi3ValueReference vr[], size_t n, fmi3String v[],
                         size_t nv)
{
    Model *m = i;
    if (n != nv)
        return fmi3Error;
    for (size_t j = 0; j < n; j++) {
        if (vr[j] == 10)
            v[j] = m->s;
        else if (vr[j] == 11)
            v[j] = m->s_out;
        else
            return fmi3Error;
    }
    return fmi3OK;
}
const char *fmi3GetVersion(void) { return fmi3Version; }
fmi3Status fmi3SetDebugLogging(fmi3Instance i, fmi3Boolean on, size_t n, const fmi3String c[])
{
    (void)i;
    (void)on;
    (void)n;
    (void)c;
    return fmi3OK;
}
