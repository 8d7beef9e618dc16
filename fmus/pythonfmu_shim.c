/* The linux64 binary of quadsim's pythonfmu FMUs: a thin FMI 2.0 layer in front of pythonfmu
 * 0.7's own binary, which the FMU carries beside it as PYTHONFMU_LIBRARY (fmus/build.py puts
 * both in binaries/linux64/). Every call is passed on unchanged, except two things pythonfmu's
 * binary gets wrong and that no Python code inside the FMU can mend:
 *
 * - fmi2DeSerializeFMUstate of bytes the FMU refuses (another FMU's state, corrupt, truncated)
 *   returns fmi2Error here, with the reason sent to the instance's logger, and the instance
 *   stays usable. pythonfmu reads the bytes on the slave class, which cannot tell the calling
 *   instance, and any Python exception becomes fmi2Fatal; the class therefore hands back a
 *   marker (quadsim.fmus._interface.RefusedState: an object with a `reason` string, where a
 *   real state is a dict). This layer knows the instance, frees the marker and refuses.
 * - At exit, pythonfmu's C++ static destructor frees its interpreter guard and its ELF
 *   destructor then writes through the freed pointer (heap corruption, at random "corrupted
 *   double-linked list" and SIGABRT). The exit handler registered here after pythonfmu's
 *   binary was loaded runs before that static destructor (exit handlers run last in, first
 *   out) and empties the guard while the process is still whole, so both later destructors
 *   find nothing to free. This layer is linked with -z nodelete, so the handler runs at exit,
 *   when pythonfmu's own destructor would have run, and not when a host unloads the FMU. */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#ifndef PYTHONFMU_LIBRARY
#define PYTHONFMU_LIBRARY "libpythonfmu-export.so"
#endif

#define EXPORT __attribute__((visibility("default")))

/* One entry per function of pythonfmu's binary that this layer passes on. */
#define FMI2_FUNCTIONS(X)                                                                          \
    X(GetTypesPlatform)                                                                            \
    X(GetVersion)                                                                                  \
    X(SetDebugLogging)                                                                             \
    X(Instantiate)                                                                                 \
    X(FreeInstance)                                                                                \
    X(SetupExperiment)                                                                             \
    X(EnterInitializationMode)                                                                     \
    X(ExitInitializationMode)                                                                      \
    X(Terminate)                                                                                   \
    X(Reset)                                                                                       \
    X(GetReal)                                                                                     \
    X(GetInteger)                                                                                  \
    X(GetBoolean)                                                                                  \
    X(GetString)                                                                                   \
    X(SetReal)                                                                                     \
    X(SetInteger)                                                                                  \
    X(SetBoolean)                                                                                  \
    X(SetString)                                                                                   \
    X(GetFMUstate)                                                                                 \
    X(SetFMUstate)                                                                                 \
    X(FreeFMUstate)                                                                                \
    X(SerializedFMUstateSize)                                                                      \
    X(SerializeFMUstate)                                                                           \
    X(DeSerializeFMUstate)                                                                         \
    X(GetDirectionalDerivative)                                                                    \
    X(SetRealInputDerivatives)                                                                     \
    X(GetRealOutputDerivatives)                                                                    \
    X(DoStep)                                                                                      \
    X(CancelStep)                                                                                  \
    X(GetStatus)                                                                                   \
    X(GetRealStatus)                                                                               \
    X(GetIntegerStatus)                                                                            \
    X(GetBooleanStatus)                                                                            \
    X(GetStringStatus)

#define POINTER(name) fmi2##name##TYPE *name;
static struct {
    FMI2_FUNCTIONS(POINTER)
    void (*finalize)(void);
    /* the few Python C API functions that read a refused state's reason */
    int (*gil_ensure)(void);
    void (*gil_release)(int);
    void *(*get_attr)(void *, const char *);
    const char *(*as_utf8)(void *);
    void (*decref)(void *);
    void (*clear_error)(void);
} real;
#undef POINTER

static void *library;              /* pythonfmu's binary */
static char load_error[8192] = ""; /* why it could not be loaded */

/* What the host knows as the instance: pythonfmu's, with what this layer needs to log. */
typedef struct {
    fmi2Component inner;
    fmi2CallbackFunctions callbacks;
    char *name;
} Instance;

#define INNER(c) (((Instance *)(c))->inner)

static void release_guard(void)
{
    if (real.finalize)
        real.finalize();
}

static void *symbol(const char *name)
{
    void *address = dlsym(library, name);
    if (!address && !load_error[0])
        snprintf(load_error, sizeof load_error, "%s has no %s", PYTHONFMU_LIBRARY, name);
    return address;
}

__attribute__((constructor)) static void load(void)
{
    Dl_info info;
    char path[4096];
    if (!dladdr((void *)&load, &info) || !info.dli_fname) {
        snprintf(load_error, sizeof load_error, "cannot tell where this FMU binary is");
        return;
    }
    const char *slash = strrchr(info.dli_fname, '/');
    int folder = slash ? (int)(slash - info.dli_fname + 1) : 0;
    snprintf(path, sizeof path, "%.*s%s", folder, info.dli_fname, PYTHONFMU_LIBRARY);
    library = dlopen(path, RTLD_LAZY | RTLD_LOCAL);
    if (!library) {
        snprintf(load_error, sizeof load_error, "cannot load %s: %s", path, dlerror());
        return;
    }
#define LOOK_UP(name) real.name = (fmi2##name##TYPE *)symbol("fmi2" #name);
    FMI2_FUNCTIONS(LOOK_UP)
#undef LOOK_UP
    *(void **)&real.finalize = symbol("finalizePythonInterpreter");
    /* pythonfmu's binary takes Python from the process (the host or a preloaded libpython) */
    *(void **)&real.gil_ensure = dlsym(RTLD_DEFAULT, "PyGILState_Ensure");
    *(void **)&real.gil_release = dlsym(RTLD_DEFAULT, "PyGILState_Release");
    *(void **)&real.get_attr = dlsym(RTLD_DEFAULT, "PyObject_GetAttrString");
    *(void **)&real.as_utf8 = dlsym(RTLD_DEFAULT, "PyUnicode_AsUTF8");
    *(void **)&real.decref = dlsym(RTLD_DEFAULT, "Py_DecRef");
    *(void **)&real.clear_error = dlsym(RTLD_DEFAULT, "PyErr_Clear");
    /* registered after pythonfmu's binary ran its static constructors: runs before them */
    atexit(release_guard);
}

EXPORT void finalizePythonInterpreter(void) { release_guard(); }

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean logging)
{
    if (load_error[0] || !real.Instantiate) {
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Fatal, "error",
                              "fmi2Instantiate: %s", load_error);
        return NULL;
    }
    Instance *instance = calloc(1, sizeof *instance);
    char *copy = name ? malloc(strlen(name) + 1) : NULL;
    if (!instance || (name && !copy)) {
        free(instance);
        free(copy);
        return NULL;
    }
    instance->inner = real.Instantiate(name, type, guid, resources, functions, visible, logging);
    if (!instance->inner) {
        free(instance);
        free(copy);
        return NULL;
    }
    if (copy)
        strcpy(copy, name);
    instance->name = copy;
    if (functions)
        instance->callbacks = *functions;
    return instance;
}

void fmi2FreeInstance(fmi2Component c)
{
    if (!c)
        return;
    Instance *instance = c;
    real.FreeInstance(instance->inner);
    free(instance->name);
    free(instance);
}

/* A message to the instance's logger, formatted here and passed as the format with every '%'
 * doubled (as pythonfmu's own messages come: whole, and right whether the host formats). */
static void report(const Instance *instance, fmi2Status status, const char *format, ...)
{
    char text[4096], escaped[8192];
    size_t i, n = 0;
    va_list ap;
    if (!instance->callbacks.logger)
        return;
    va_start(ap, format);
    vsnprintf(text, sizeof text, format, ap);
    va_end(ap);
    for (i = 0; text[i] && n + 2 < sizeof escaped; ++i) {
        escaped[n++] = text[i];
        if (text[i] == '%')
            escaped[n++] = '%';
    }
    escaped[n] = '\0';
    instance->callbacks.logger(instance->callbacks.componentEnvironment, instance->name, status,
                               "error", escaped);
}

/* The reason of a refused state (a marker object with a `reason` string), copied into
 * `reason`; 0 for a real state (a dict, which has no such attribute). */
static int refused(fmi2FMUstate state, char *reason, size_t size)
{
    if (!state || !real.gil_ensure || !real.get_attr || !real.as_utf8 || !real.decref ||
        !real.clear_error || !real.gil_release)
        return 0;
    int gil = real.gil_ensure();
    void *text = real.get_attr(state, "reason");
    int found = text != NULL;
    if (text) {
        const char *utf8 = real.as_utf8(text);
        snprintf(reason, size, "%s", utf8 ? utf8 : "the state was refused");
        real.decref(text);
    }
    real.clear_error();
    real.gil_release(gil);
    return found;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate *state)
{
    Instance *instance = c;
    char reason[2048];
    fmi2Status status = real.DeSerializeFMUstate(instance->inner, bytes, size, state);
    if (status != fmi2OK || !refused(*state, reason, sizeof reason))
        return status;
    real.FreeFMUstate(instance->inner, state);
    *state = NULL;
    report(instance, fmi2Error, "%s: fmi2DeSerializeFMUstate refused %lu bytes: %s",
           instance->name ? instance->name : "(unnamed)", (unsigned long)size, reason);
    return fmi2Error;
}

/* Everything else is passed on with pythonfmu's instance in place of this layer's. */
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                               const fmi2String categories[])
{
    return real.SetDebugLogging(INNER(c), on, n, categories);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolerance_defined, fmi2Real tolerance,
                               fmi2Real start, fmi2Boolean stop_defined, fmi2Real stop)
{
    return real.SetupExperiment(INNER(c), tolerance_defined, tolerance, start, stop_defined, stop);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    return real.EnterInitializationMode(INNER(c));
}
fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    return real.ExitInitializationMode(INNER(c));
}
fmi2Status fmi2Terminate(fmi2Component c) { return real.Terminate(INNER(c)); }
fmi2Status fmi2Reset(fmi2Component c) { return real.Reset(INNER(c)); }

#define GET_SET(kind, type)                                                                        \
    fmi2Status fmi2Get##kind(fmi2Component c, const fmi2ValueReference vr[], size_t n,             \
                             type values[])                                                        \
    {                                                                                              \
        return real.Get##kind(INNER(c), vr, n, values);                                            \
    }                                                                                              \
    fmi2Status fmi2Set##kind(fmi2Component c, const fmi2ValueReference vr[], size_t n,             \
                             const type values[])                                                  \
    {                                                                                              \
        return real.Set##kind(INNER(c), vr, n, values);                                            \
    }
GET_SET(Real, fmi2Real)
GET_SET(Integer, fmi2Integer)
GET_SET(Boolean, fmi2Boolean)
GET_SET(String, fmi2String)
#undef GET_SET

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    return real.GetFMUstate(INNER(c), state);
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    return real.SetFMUstate(INNER(c), state);
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    return real.FreeFMUstate(INNER(c), state);
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    return real.SerializedFMUstateSize(INNER(c), state, size);
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{
    return real.SerializeFMUstate(INNER(c), state, bytes, size);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference unknown[],
                                        size_t n_unknown, const fmi2ValueReference known[],
                                        size_t n_known, const fmi2Real dv_known[],
                                        fmi2Real dv_unknown[])
{
    return real.GetDirectionalDerivative(INNER(c), unknown, n_unknown, known, n_known, dv_known,
                                         dv_unknown);
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real values[])
{
    return real.SetRealInputDerivatives(INNER(c), vr, n, order, values);
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real values[])
{
    return real.GetRealOutputDerivatives(INNER(c), vr, n, order, values);
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior_state)
{
    return real.DoStep(INNER(c), t, h, no_prior_state);
}
fmi2Status fmi2CancelStep(fmi2Component c) { return real.CancelStep(INNER(c)); }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    return real.GetStatus(INNER(c), s, value);
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    return real.GetRealStatus(INNER(c), s, value);
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    return real.GetIntegerStatus(INNER(c), s, value);
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    return real.GetBooleanStatus(INNER(c), s, value);
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    return real.GetStringStatus(INNER(c), s, value);
}
