/* fuzz_driver.c: random FMI call sequences against one native FMU compiled into this program
 * (the wrapper, the twin and its generated glue, with -fsanitize=address,undefined), for
 * tests/native/test_fuzz_sanitizers.py. Usage: fuzz_driver SEED ITERATIONS. The calls are
 * FMI 2.0's (fuzz_fmi2.h), or FMI 3.0's when built with -DFUZZ_FMI3 (fuzz_fmi3.h).
 *
 * Each iteration draws one call from a seeded xorshift generator (the same seed gives the same
 * sequence): the calls in and out of order, values NaN, infinite, huge, tiny or negative, value
 * references out of range, NULL arrays, steps at the wrong time or of absurd size, FMU states
 * taken, set, freed twice, serialised, truncated, bit-flipped or made of random bytes, and
 * calls on a freed instance or a made-up pointer. Every status is accepted: what is checked
 * is that no call reads or writes memory it does not own and none performs undefined
 * behaviour (the sanitizers abort at the first report), and that the program ends with every
 * instance and state freed (LeakSanitizer). Exit status 0 when the sequence ran through. */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef FUZZ_FMI3
#include "fuzz_fmi3.h"
#else
#include "fuzz_fmi2.h"
#endif
#include "qs_fmu.h"

#define N_SLOTS 4
#define MAX_VR 8
#define MAX_BLOB 4096

static uint64_t rng_state;
static long steps_ok, restores_ok, refusals; /* counts printed at the end */

static uint64_t next_u64(void)
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 7;
    rng_state ^= rng_state << 17;
    return rng_state;
}

static unsigned pick(unsigned n) { return (unsigned)(next_u64() % n); }

/* A value for a set or a time: ordinary, special or extreme. */
static double any_value(void)
{
    static const double special[] = {0.0,    -0.0,   1.0,          -1.0,          1e300, -1e300,
                                     5e-324, 1e-300, 2147483648.0, -2147483649.0, 1e-3,  0.5};
    switch (pick(6)) {
    case 0: return NAN;
    case 1: return pick(2) ? INFINITY : -INFINITY;
    case 2: return special[pick(sizeof special / sizeof special[0])];
    default: return ((double)(next_u64() >> 11) / 9007199254740992.0 - 0.5) * 20.0;
    }
}

/* A step size: mostly short, sometimes refused (too long, not positive, not finite). */
static double any_step(void)
{
    static const double odd[] = {1e300, 1e7, 0.0, -1e-3, 5e-324};
    switch (pick(16)) {
    case 0: return odd[pick(sizeof odd / sizeof odd[0])];
    case 1: return NAN;
    default: return 1e-3 * (double)(1 + pick(20));
    }
}

typedef struct fuzz {
    api_instance c;     /* the live instance, or NULL */
    api_instance freed; /* a freed instance (its address), or NULL */
    double time;        /* where the last accepted step ended */
    api_state slot[N_SLOTS];
    api_state stale[N_SLOTS]; /* states freed through a slot (their addresses) */
    unsigned char blob[MAX_BLOB];
    size_t blob_size;
} fuzz;

static api_instance target(fuzz *f)
{
    static int junk[64];
    switch (pick(40)) {
    case 0: return f->freed;
    case 1: return (api_instance)junk; /* made up: never an instance */
    case 2: return NULL;
    default: return f->c;
    }
}

static void fill_vr(api_vr *vr, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i)
        vr[i] = pick(10) ? pick((unsigned)QS_FMU.n_vars) : pick(1000) + (unsigned)QS_FMU.n_vars;
}

static void call_values(fuzz *f)
{
    api_vr vr[MAX_VR];
    double r[MAX_VR];
    api_int ii[MAX_VR];
    api_bool bb[MAX_VR];
    api_string ss[MAX_VR];
    size_t i, n = pick(MAX_VR + 1);
    const int null_arrays = pick(20) == 0;
    fill_vr(vr, n);
    for (i = 0; i < n; ++i) {
        r[i] = any_value();
        ii[i] = (api_int)(next_u64() % 7) - 2;
        bb[i] = (api_bool)(next_u64() % 3);
        ss[i] = pick(2) ? "x" : NULL;
    }
    switch (pick(8)) {
    case 0: api_set_real(target(f), null_arrays ? NULL : vr, n, null_arrays ? NULL : r); break;
    case 1: api_get_real(target(f), null_arrays ? NULL : vr, n, null_arrays ? NULL : r); break;
    case 2: api_set_int(target(f), vr, n, ii); break;
    case 3: api_get_int(target(f), vr, n, ii); break;
    case 4: api_set_bool(target(f), vr, n, bb); break;
    case 5: api_get_bool(target(f), vr, n, bb); break;
    case 6: api_set_string(target(f), vr, n, ss); break;
    default: api_get_string(target(f), vr, n, ss); break;
    }
}

static void call_step(fuzz *f)
{
    double t = f->time, h = any_step();
    if (pick(10) == 0)
        t = pick(2) ? any_value() : t + any_step();
    const int s = api_step(target(f), t, h);
    if (s == API_OK)
        ++steps_ok;
    else
        ++refusals;
    if (s == API_OK && t == f->time)
        f->time = t + h;
}

static void call_machine(fuzz *f)
{
    int s;
    switch (pick(6)) {
    case 0:
        s = api_setup(target(f), pick(2), any_value(), pick(4) ? 0.0 : any_value(), pick(2),
                      any_value());
        (void)s;
        f->time = 0.0;
        break;
    case 1: api_enter(target(f)); break;
    case 2: api_exit(target(f)); break;
    case 3: api_terminate(target(f)); break;
    case 4:
        api_reset(target(f));
        f->time = 0.0;
        break;
    default: api_other(target(f)); break;
    }
}

/* A serialised state, maybe truncated, bit-flipped, lengthened or random, deserialised. */
static void call_blob(fuzz *f)
{
    size_t size = f->blob_size, i;
    api_state *s = &f->slot[pick(N_SLOTS)];
    if (pick(3) == 0 && size > 0)
        size = pick((unsigned)size);
    else if (pick(3) == 0 && size < MAX_BLOB)
        size += pick((unsigned)(MAX_BLOB - size));
    if (size > 0 && pick(2))
        f->blob[pick((unsigned)size)] ^= (unsigned char)(1u << pick(8));
    if (pick(8) == 0)
        for (i = 0; i < size; ++i)
            f->blob[i] = (unsigned char)next_u64();
    if (api_deserialize(target(f), f->blob, size, s) == API_OK)
        ++restores_ok;
}

static void call_state(fuzz *f)
{
    const unsigned j = pick(N_SLOTS);
    size_t size = 0;
    switch (pick(6)) {
    case 0: api_get_state(target(f), &f->slot[j]); break;
    case 1:
        if (api_set_state(target(f), pick(4) ? f->slot[j] : f->stale[j]) == API_OK)
            ++restores_ok;
        break;
    case 2:
        if (f->slot[j] != NULL)
            f->stale[j] = f->slot[j];
        api_free_state(target(f), &f->slot[j]);
        break;
    case 3: api_free_state(target(f), &f->stale[j]); break; /* a double free */
    case 4:
        if (api_state_size(target(f), f->slot[j], &size) == API_OK && size <= MAX_BLOB &&
            api_serialize(target(f), f->slot[j], f->blob, size) == API_OK)
            f->blob_size = size;
        break;
    default: call_blob(f); break;
    }
}

static void call_instance(fuzz *f)
{
    const char *names[] = {"fuzz", "", NULL};
    if (f->c == NULL || pick(4) == 0) {
        api_instance c = api_instantiate(names[pick(3)], pick(8) != 0,
                                         pick(8) ? QS_FMU.guid : "{wrong}", pick(2));
        if (c == NULL)
            return;
        if (f->c != NULL)
            api_free(f->c);
        f->c = c;
        f->time = 0.0;
    } else {
        api_free(f->c);
        f->freed = f->c;
        f->c = NULL;
    }
}

/* Back to the step state from wherever the instance is (so that the steps and states are
 * exercised after initialisation too), maybe with a random input or parameter set. */
static void call_recover(fuzz *f)
{
    unsigned n;
    if (f->c == NULL)
        return;
    api_reset(f->c);
    api_start(f->c);
    if (pick(2))
        call_values(f);
    api_exit(f->c);
    f->time = 0.0;
    for (n = pick(50); n > 0; --n) {
        if (api_step(f->c, f->time, 1e-3) != API_OK)
            break;
        ++steps_ok;
        f->time += 1e-3;
        if (pick(8) == 0)
            call_state(f);
    }
}

static void one_call(fuzz *f)
{
    switch (pick(12)) {
    case 10:
    case 11: call_recover(f); break;
    case 0: call_instance(f); break;
    case 1:
    case 2: call_machine(f); break;
    case 3:
    case 4: call_values(f); break;
    case 5:
    case 6:
    case 7: call_step(f); break;
    default: call_state(f); break;
    }
}

int main(int argc, char **argv)
{
    fuzz f;
    long i, n;
    unsigned j;
    if (argc != 3) {
        fprintf(stderr, "usage: %s SEED ITERATIONS\n", argv[0]);
        return 2;
    }
    memset(&f, 0, sizeof f);
    rng_state = strtoull(argv[1], NULL, 10) * 2654435761u + 88172645463325252ull;
    n = strtol(argv[2], NULL, 10);
    for (i = 0; i < n; ++i)
        one_call(&f);
    if (f.c == NULL) /* the states are the FMU's: any live instance frees them */
        f.c = api_instantiate("fuzz", 1, QS_FMU.guid, 0);
    for (j = 0; j < N_SLOTS; ++j) {
        api_free_state(f.c, &f.slot[j]);
        api_free_state(f.c, &f.stale[j]);
    }
    if (f.c != NULL)
        api_free(f.c);
    printf("steps_ok=%ld restores_ok=%ld step_refusals=%ld\n", steps_ok, restores_ok, refusals);
    return 0;
}
