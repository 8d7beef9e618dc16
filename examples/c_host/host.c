/* host.c: a plain C FMI 2.0 co-simulation host for the tests (no Python anywhere).
 *
 *     host LIBRARY GUID N_STEPS STEP_SIZE VR...
 *
 * dlopens LIBRARY (an FMU's binaries/linux64/<Name>.so), instantiates it with GUID, sets up the
 * experiment at t = 0, initialises, takes N_STEPS steps of STEP_SIZE, reads the Real variables
 * VR... after every step (each must be finite), terminates, frees the instance, closes the
 * library and exits 0. Prints the last values, one "vr value" line each. Any failure: a
 * message on stderr and exit status 1. The environment variable FMU_RESOURCES, if set, is the
 * fmuResourceLocation passed to fmi2Instantiate (a file:// URI of the FMU's resources folder,
 * which a pythonfmu FMU needs; the native FMUs need none).
 */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    va_list ap;
    (void)env;
    fprintf(stderr, "[%s|%d|%s] ", name ? name : "?", (int)status, category ? category : "");
    va_start(ap, message);
    vfprintf(stderr, message, ap);
    va_end(ap);
    fputc('\n', stderr);
}

static void *need(void *lib, const char *name)
{
    void *f = dlsym(lib, name);
    if (f == NULL) {
        fprintf(stderr, "host: %s not found: %s\n", name, dlerror());
        exit(1);
    }
    return f;
}

#define CHECK(call)                                                                                \
    do {                                                                                           \
        fmi2Status s_ = (call);                                                                    \
        if (s_ != fmi2OK) {                                                                        \
            fprintf(stderr, "host: %s returned %d\n", #call, (int)s_);                             \
            return 1;                                                                              \
        }                                                                                          \
    } while (0)

int main(int argc, char **argv)
{
    void *lib;
    fmi2Component c;
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2InstantiateTYPE *instantiate;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2DoStepTYPE *do_step;
    fmi2GetRealTYPE *get_real;
    fmi2TerminateTYPE *terminate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2GetVersionTYPE *version;
    fmi2ValueReference *vr;
    const char *resources;
    double *values, t = 0.0, h;
    long n_steps, k;
    int i, nvr;
    if (argc < 5) {
        fprintf(stderr, "usage: host LIBRARY GUID N_STEPS STEP_SIZE VR...\n");
        return 1;
    }
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        fprintf(stderr, "host: dlopen: %s\n", dlerror());
        return 1;
    }
    n_steps = strtol(argv[3], NULL, 10);
    h = strtod(argv[4], NULL);
    nvr = argc - 5;
    vr = (fmi2ValueReference *)calloc((size_t)nvr + 1, sizeof *vr);
    values = (double *)calloc((size_t)nvr + 1, sizeof *values);
    for (i = 0; i < nvr; ++i)
        vr[i] = (fmi2ValueReference)strtoul(argv[5 + i], NULL, 10);
    version = (fmi2GetVersionTYPE *)need(lib, "fmi2GetVersion");
    instantiate = (fmi2InstantiateTYPE *)need(lib, "fmi2Instantiate");
    setup = (fmi2SetupExperimentTYPE *)need(lib, "fmi2SetupExperiment");
    enter = (fmi2EnterInitializationModeTYPE *)need(lib, "fmi2EnterInitializationMode");
    exit_init = (fmi2ExitInitializationModeTYPE *)need(lib, "fmi2ExitInitializationMode");
    do_step = (fmi2DoStepTYPE *)need(lib, "fmi2DoStep");
    get_real = (fmi2GetRealTYPE *)need(lib, "fmi2GetReal");
    terminate = (fmi2TerminateTYPE *)need(lib, "fmi2Terminate");
    free_instance = (fmi2FreeInstanceTYPE *)need(lib, "fmi2FreeInstance");
    if (version()[0] != '2') {
        fprintf(stderr, "host: fmi2GetVersion says %s\n", version());
        return 1;
    }
    resources = getenv("FMU_RESOURCES");
    c = instantiate("host", fmi2CoSimulation, argv[2], resources ? resources : "", &cb, fmi2False,
                    fmi2True);
    if (c == NULL) {
        fprintf(stderr, "host: fmi2Instantiate failed\n");
        return 1;
    }
    CHECK(setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CHECK(enter(c));
    CHECK(exit_init(c));
    for (k = 0; k < n_steps; ++k) {
        CHECK(do_step(c, t, h, fmi2True));
        t = (double)(k + 1) * h;
        CHECK(get_real(c, vr, (size_t)nvr, values));
        for (i = 0; i < nvr; ++i) {
            if (!isfinite(values[i])) {
                fprintf(stderr, "host: value reference %u = %g after step %ld\n", (unsigned)vr[i],
                        values[i], k);
                return 1;
            }
        }
    }
    for (i = 0; i < nvr; ++i)
        printf("%u %.17g\n", (unsigned)vr[i], values[i]);
    CHECK(terminate(c));
    free_instance(c);
    free(vr);
    free(values);
    if (dlclose(lib) != 0) {
        fprintf(stderr, "host: dlclose: %s\n", dlerror());
        return 1;
    }
    return 0;
}
