/* fuzz_fmi3.h: fuzz_driver.c's calls as FMI 3.0 calls (built with -DFUZZ_FMI3). The FMI 2.0
 * SetupExperiment has no FMI 3.0 call of its own: its arguments go to EnterInitializationMode. */
#ifndef FUZZ_FMI3_H
#define FUZZ_FMI3_H

#include <stdio.h>

#include "fmi3Functions.h"

typedef fmi3Instance api_instance;
typedef fmi3FMUState api_state;
typedef fmi3ValueReference api_vr;
typedef fmi3Int32 api_int;
typedef fmi3Boolean api_bool;
typedef fmi3String api_string;
#define API_OK fmi3OK

static void api_logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                       fmi3String message)
{
    char text[2048];
    (void)env;
    (void)status;
    (void)category;
    snprintf(text, sizeof text, "%s", message ? message : "");
}

static api_instance api_instantiate(const char *name, int good_type, const char *token, int logging)
{
    return fmi3InstantiateCoSimulation(name, token, NULL, fmi3False, logging ? fmi3True : fmi3False,
                                       good_type ? fmi3False : fmi3True, fmi3False, NULL, 0, NULL,
                                       api_logger, NULL);
}

static void api_free(api_instance c) { fmi3FreeInstance(c); }
static int api_setup(api_instance c, int tol_defined, double tol, double start, int stop_defined,
                     double stop)
{
    return fmi3EnterInitializationMode(c, tol_defined != 0, tol, start, stop_defined != 0, stop);
}
static int api_enter(api_instance c)
{
    return fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0);
}
/* initialisation mode at 0 */
static int api_start(api_instance c) { return api_enter(c); }
static int api_exit(api_instance c) { return fmi3ExitInitializationMode(c); }
static int api_terminate(api_instance c) { return fmi3Terminate(c); }
static int api_reset(api_instance c) { return fmi3Reset(c); }
static int api_other(api_instance c) { return fmi3EnterEventMode(c); }
static int api_step(api_instance c, double t, double h)
{
    fmi3Boolean event = fmi3False, terminate = fmi3False, early = fmi3False;
    fmi3Float64 last = 0.0;
    return fmi3DoStep(c, t, h, fmi3True, &event, &terminate, &early, &last);
}

static int api_set_real(api_instance c, const api_vr *vr, size_t n, const double *v)
{
    return fmi3SetFloat64(c, vr, n, v, n);
}
static int api_get_real(api_instance c, const api_vr *vr, size_t n, double *v)
{
    return fmi3GetFloat64(c, vr, n, v, n);
}
static int api_set_int(api_instance c, const api_vr *vr, size_t n, const api_int *v)
{
    return fmi3SetInt32(c, vr, n, v, n);
}
static int api_get_int(api_instance c, const api_vr *vr, size_t n, api_int *v)
{
    return fmi3GetInt32(c, vr, n, v, n);
}
static int api_set_bool(api_instance c, const api_vr *vr, size_t n, const api_bool *v)
{
    return fmi3SetBoolean(c, vr, n, v, n);
}
static int api_get_bool(api_instance c, const api_vr *vr, size_t n, api_bool *v)
{
    return fmi3GetBoolean(c, vr, n, v, n);
}
static int api_set_string(api_instance c, const api_vr *vr, size_t n, const api_string *v)
{
    return fmi3SetString(c, vr, n, v, n);
}
static int api_get_string(api_instance c, const api_vr *vr, size_t n, api_string *v)
{
    return fmi3GetString(c, vr, n, v, n);
}

static int api_get_state(api_instance c, api_state *s) { return fmi3GetFMUState(c, s); }
static int api_set_state(api_instance c, api_state s) { return fmi3SetFMUState(c, s); }
static int api_free_state(api_instance c, api_state *s) { return fmi3FreeFMUState(c, s); }
static int api_state_size(api_instance c, api_state s, size_t *size)
{
    return fmi3SerializedFMUStateSize(c, s, size);
}
static int api_serialize(api_instance c, api_state s, unsigned char *buf, size_t size)
{
    return fmi3SerializeFMUState(c, s, (fmi3Byte *)buf, size);
}
static int api_deserialize(api_instance c, const unsigned char *buf, size_t size, api_state *s)
{
    return fmi3DeserializeFMUState(c, (const fmi3Byte *)buf, size, s);
}

#endif
