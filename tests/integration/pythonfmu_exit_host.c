/* pythonfmu_exit_host.c: a C FMI 2.0 host (Python only as a preloaded libpython) that shows
 * whether a pythonfmu FMU leaves its interpreter guard to be freed twice at exit.
 *
 *     pythonfmu_exit_host LIBRARY GUID RESOURCES PYTHONFMU_LIBRARY GUARD_OFFSET N_STEPS
 *
 * Instantiates the FMU binary LIBRARY (with the resources URI RESOURCES), takes N_STEPS steps
 * of 1 ms, frees the instance, closes the library and returns from main. pythonfmu's binary
 * PYTHONFMU_LIBRARY (LIBRARY itself or the one it loaded) holds the guard, a std::shared_ptr,
 * at GUARD_OFFSET bytes from its symbol finalizePythonInterpreter. An exit handler registered
 * before anything is loaded runs after every handler the FMU registers, so after pythonfmu's
 * C++ static destructors and before the ELF destructors (which write to the guard): it prints
 * the guard's two words, "guard 0 0" when nothing is left there to free twice.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi2Functions.h"

static volatile unsigned long *guard;

static void probe(void)
{
    if (guard)
        printf("guard %lx %lx\n", guard[0], guard[1]);
    fflush(stdout);
}

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    (void)env;
    (void)category;
    fprintf(stderr, "[%s|%d] %s\n", name ? name : "?", (int)status, message);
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

int main(int argc, char **argv)
{
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    void *lib, *pythonfmu;
    fmi2Component c;
    long k, n_steps;
    if (argc != 7) {
        fprintf(stderr, "usage: pythonfmu_exit_host LIBRARY GUID RESOURCES PYTHONFMU_LIBRARY "
                        "GUARD_OFFSET N_STEPS\n");
        return 1;
    }
    atexit(probe); /* first registered: runs last of the exit handlers */
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        fprintf(stderr, "host: dlopen: %s\n", dlerror());
        return 1;
    }
    pythonfmu = dlopen(argv[4], RTLD_NOW | RTLD_NOLOAD);
    if (pythonfmu == NULL) {
        fprintf(stderr, "host: %s is not loaded: %s\n", argv[4], dlerror());
        return 1;
    }
    guard = (volatile unsigned long *)((char *)need(pythonfmu, "finalizePythonInterpreter") +
                                       strtol(argv[5], NULL, 10));
    n_steps = strtol(argv[6], NULL, 10);
    c = ((fmi2InstantiateTYPE *)need(lib, "fmi2Instantiate"))("host", fmi2CoSimulation, argv[2],
                                                              argv[3], &cb, fmi2False, fmi2False);
    if (c == NULL) {
        fprintf(stderr, "host: fmi2Instantiate failed\n");
        return 1;
    }
    if (((fmi2SetupExperimentTYPE *)need(lib, "fmi2SetupExperiment"))(c, fmi2False, 0.0, 0.0,
                                                                      fmi2False, 0.0) != fmi2OK ||
        ((fmi2EnterInitializationModeTYPE *)need(lib, "fmi2EnterInitializationMode"))(c) !=
            fmi2OK ||
        ((fmi2ExitInitializationModeTYPE *)need(lib, "fmi2ExitInitializationMode"))(c) != fmi2OK)
        return 1;
    for (k = 0; k < n_steps; ++k)
        if (((fmi2DoStepTYPE *)need(lib, "fmi2DoStep"))(c, k * 1e-3, 1e-3, fmi2True) != fmi2OK)
            return 1;
    printf("guard while alive %lx %lx\n", guard[0], guard[1]);
    ((fmi2TerminateTYPE *)need(lib, "fmi2Terminate"))(c);
    ((fmi2FreeInstanceTYPE *)need(lib, "fmi2FreeInstance"))(c);
    dlclose(pythonfmu);
    dlclose(lib);
    return 0;
}
