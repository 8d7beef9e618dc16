/* fuzz_fmi2.h: fuzz_driver.c's calls as FMI 2.0 calls (the default build). */
#ifndef FUZZ_FMI2_H
#define FUZZ_FMI2_H

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi2Functions.h"

typedef fmi2Component api_instance;
typedef fmi2FMUstate api_state;
typedef fmi2ValueReference api_vr;
typedef fmi2Integer api_int;
typedef fmi2Boolean api_bool;
typedef fmi2String api_string;
#define API_OK fmi2OK

static void api_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                       fmi2String category, fmi2String message, ...)
{
    char text[2048];
    va_list ap;
    (void)env;
    (void)name;
    (void)status;
    (void)category;
    va_start(ap, message);
    vsnprintf(text, sizeof text, message, ap);
    va_end(ap);
}

static const fmi2CallbackFunctions API_CALLBACKS = {api_logger, calloc, free, NULL, NULL};

static api_instance api_instantiate(const char *name, int good_type, const char *token, int logging)
{
    return fmi2Instantiate(name, good_type ? fmi2CoSimulation : fmi2ModelExchange, token, NULL,
                           &API_CALLBACKS, fmi2False, logging ? fmi2True : fmi2False);
}

static void api_free(api_instance c) { fmi2FreeInstance(c); }
static int api_setup(api_instance c, int tol_defined, double tol, double start, int stop_defined,
                     double stop)
{
    return fmi2SetupExperiment(c, tol_defined, tol, start, stop_defined, stop);
}
static int api_enter(api_instance c) { return fmi2EnterInitializationMode(c); }
/* setupExperiment at 0, then initialisation mode */
static int api_start(api_instance c)
{
    fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    return fmi2EnterInitializationMode(c);
}
static int api_exit(api_instance c) { return fmi2ExitInitializationMode(c); }
static int api_terminate(api_instance c) { return fmi2Terminate(c); }
static int api_reset(api_instance c) { return fmi2Reset(c); }
static int api_other(api_instance c) { return fmi2CancelStep(c); }
static int api_step(api_instance c, double t, double h) { return fmi2DoStep(c, t, h, fmi2True); }

static int api_set_real(api_instance c, const api_vr *vr, size_t n, const double *v)
{
    return fmi2SetReal(c, vr, n, v);
}
static int api_get_real(api_instance c, const api_vr *vr, size_t n, double *v)
{
    return fmi2GetReal(c, vr, n, v);
}
static int api_set_int(api_instance c, const api_vr *vr, size_t n, const api_int *v)
{
    return fmi2SetInteger(c, vr, n, v);
}
static int api_get_int(api_instance c, const api_vr *vr, size_t n, api_int *v)
{
    return fmi2GetInteger(c, vr, n, v);
}
static int api_set_bool(api_instance c, const api_vr *vr, size_t n, const api_bool *v)
{
    return fmi2SetBoolean(c, vr, n, v);
}
static int api_get_bool(api_instance c, const api_vr *vr, size_t n, api_bool *v)
{
    return fmi2GetBoolean(c, vr, n, v);
}
static int api_set_string(api_instance c, const api_vr *vr, size_t n, const api_string *v)
{
    return fmi2SetString(c, vr, n, v);
}
static int api_get_string(api_instance c, const api_vr *vr, size_t n, api_string *v)
{
    return fmi2GetString(c, vr, n, v);
}

static int api_get_state(api_instance c, api_state *s) { return fmi2GetFMUstate(c, s); }
static int api_set_state(api_instance c, api_state s) { return fmi2SetFMUstate(c, s); }
static int api_free_state(api_instance c, api_state *s) { return fmi2FreeFMUstate(c, s); }
static int api_state_size(api_instance c, api_state s, size_t *size)
{
    return fmi2SerializedFMUstateSize(c, s, size);
}
static int api_serialize(api_instance c, api_state s, unsigned char *buf, size_t size)
{
    return fmi2SerializeFMUstate(c, s, (fmi2Byte *)buf, size);
}
static int api_deserialize(api_instance c, const unsigned char *buf, size_t size, api_state *s)
{
    return fmi2DeSerializeFMUstate(c, (const fmi2Byte *)buf, size, s);
}

#endif
