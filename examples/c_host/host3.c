/* host3.c: a plain C FMI 3.0 co-simulation host (host.c's FMI 3.0 twin; no Python anywhere).
 *
 *     host3 LIBRARY TOKEN N_STEPS STEP_SIZE VR...
 *
 * dlopens LIBRARY (an FMU's binaries/x86_64-linux/<Name>.so), instantiates it with the
 * instantiation TOKEN, enters and leaves Initialization Mode at t = 0, takes N_STEPS steps of
 * STEP_SIZE (each must complete: no event, no early return, lastSuccessfulTime = t + h), reads
 * the Float64 variables VR... after every step (each must be finite), and half-way through
 * takes the FMU state, serialises it, frees it, deserialises it and sets it back (the
 * simulation goes on from the same point). Then it terminates, frees the instance, closes the
 * library and exits 0, printing the last values, one "vr value" line each. Any failure: a
 * message on stderr and exit status 1.
 */
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi3Functions.h"

static void log_message(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                        fmi3String message)
{
    (void)env;
    fprintf(stderr, "[%d|%s] %s\n", (int)status, category ? category : "", message ? message : "");
}

static void *need(void *lib, const char *name)
{
    void *f = dlsym(lib, name);
    if (f == NULL) {
        fprintf(stderr, "host3: %s not found: %s\n", name, dlerror());
        exit(1);
    }
    return f;
}

#define CHECK(call)                                                                                \
    do {                                                                                           \
        fmi3Status s_ = (call);                                                                    \
        if (s_ != fmi3OK) {                                                                        \
            fprintf(stderr, "host3: %s returned %d\n", #call, (int)s_);                            \
            return 1;                                                                              \
        }                                                                                          \
    } while (0)

/* Get, serialise, free, deserialise and set the FMU state: the instance continues from the
 * same point. */
static int round_trip(void *lib, fmi3Instance c)
{
    fmi3GetFMUStateTYPE *get = (fmi3GetFMUStateTYPE *)need(lib, "fmi3GetFMUState");
    fmi3SetFMUStateTYPE *set = (fmi3SetFMUStateTYPE *)need(lib, "fmi3SetFMUState");
    fmi3FreeFMUStateTYPE *release = (fmi3FreeFMUStateTYPE *)need(lib, "fmi3FreeFMUState");
    fmi3SerializedFMUStateSizeTYPE *size_of =
        (fmi3SerializedFMUStateSizeTYPE *)need(lib, "fmi3SerializedFMUStateSize");
    fmi3SerializeFMUStateTYPE *serialize =
        (fmi3SerializeFMUStateTYPE *)need(lib, "fmi3SerializeFMUState");
    fmi3DeserializeFMUStateTYPE *deserialize =
        (fmi3DeserializeFMUStateTYPE *)need(lib, "fmi3DeserializeFMUState");
    fmi3FMUState state = NULL;
    size_t size = 0;
    fmi3Byte *bytes;
    CHECK(get(c, &state));
    CHECK(size_of(c, state, &size));
    bytes = (fmi3Byte *)malloc(size);
    if (bytes == NULL)
        return 1;
    CHECK(serialize(c, state, bytes, size));
    CHECK(release(c, &state));
    CHECK(deserialize(c, bytes, size, &state));
    free(bytes);
    CHECK(set(c, state));
    CHECK(release(c, &state));
    return state != NULL;
}

int main(int argc, char **argv)
{
    void *lib;
    fmi3Instance c;
    fmi3InstantiateCoSimulationTYPE *instantiate;
    fmi3EnterInitializationModeTYPE *enter;
    fmi3ExitInitializationModeTYPE *exit_init;
    fmi3DoStepTYPE *do_step;
    fmi3GetFloat64TYPE *get_float64;
    fmi3TerminateTYPE *terminate;
    fmi3FreeInstanceTYPE *free_instance;
    fmi3GetVersionTYPE *version;
    fmi3ValueReference *vr;
    fmi3Boolean event, stop, early;
    double *values, t = 0.0, h, last;
    long n_steps, k;
    int i, nvr;
    if (argc < 5) {
        fprintf(stderr, "usage: host3 LIBRARY TOKEN N_STEPS STEP_SIZE VR...\n");
        return 1;
    }
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        fprintf(stderr, "host3: dlopen: %s\n", dlerror());
        return 1;
    }
    n_steps = strtol(argv[3], NULL, 10);
    h = strtod(argv[4], NULL);
    nvr = argc - 5;
    vr = (fmi3ValueReference *)calloc((size_t)nvr + 1, sizeof *vr);
    values = (double *)calloc((size_t)nvr + 1, sizeof *values);
    for (i = 0; i < nvr; ++i)
        vr[i] = (fmi3ValueReference)strtoul(argv[5 + i], NULL, 10);
    version = (fmi3GetVersionTYPE *)need(lib, "fmi3GetVersion");
    instantiate = (fmi3InstantiateCoSimulationTYPE *)need(lib, "fmi3InstantiateCoSimulation");
    enter = (fmi3EnterInitializationModeTYPE *)need(lib, "fmi3EnterInitializationMode");
    exit_init = (fmi3ExitInitializationModeTYPE *)need(lib, "fmi3ExitInitializationMode");
    do_step = (fmi3DoStepTYPE *)need(lib, "fmi3DoStep");
    get_float64 = (fmi3GetFloat64TYPE *)need(lib, "fmi3GetFloat64");
    terminate = (fmi3TerminateTYPE *)need(lib, "fmi3Terminate");
    free_instance = (fmi3FreeInstanceTYPE *)need(lib, "fmi3FreeInstance");
    if (version()[0] != '3') {
        fprintf(stderr, "host3: fmi3GetVersion says %s\n", version());
        return 1;
    }
    c = instantiate("host3", argv[2], "", fmi3False, fmi3True, fmi3False, fmi3False, NULL, 0, NULL,
                    log_message, NULL);
    if (c == NULL) {
        fprintf(stderr, "host3: fmi3InstantiateCoSimulation failed\n");
        return 1;
    }
    CHECK(enter(c, fmi3False, 0.0, 0.0, fmi3False, 0.0));
    CHECK(exit_init(c));
    for (k = 0; k < n_steps; ++k) {
        if (k == n_steps / 2 && round_trip(lib, c) != 0) {
            fprintf(stderr, "host3: the FMU state round trip failed\n");
            return 1;
        }
        CHECK(do_step(c, t, h, fmi3True, &event, &stop, &early, &last));
        if (event || stop || early || last != t + h) {
            fprintf(stderr,
                    "host3: fmi3DoStep(t=%.17g): event %d, terminate %d, early %d, "
                    "lastSuccessfulTime %.17g\n",
                    t, (int)event, (int)stop, (int)early, last);
            return 1;
        }
        t = (double)(k + 1) * h;
        CHECK(get_float64(c, vr, (size_t)nvr, values, (size_t)nvr));
        for (i = 0; i < nvr; ++i) {
            if (!isfinite(values[i])) {
                fprintf(stderr, "host3: value reference %u = %g after step %ld\n", (unsigned)vr[i],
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
        fprintf(stderr, "host3: dlclose: %s\n", dlerror());
        return 1;
    }
    return 0;
}
