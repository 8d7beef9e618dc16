/* toy.c: a tiny qs_model with its own qs_fmu table, compiled with fmi2_wrapper.c by the tests
 * to exercise wrapper paths the project's twins do not have: a tunable parameter, a model
 * refusal after initialisation and a failing step.
 *
 * Variables (value reference: name, type, causality, variability):
 *   0 k     Real     parameter  tunable   > 0, and the model refuses k > 100
 *   1 c     Real     parameter  fixed     >= 0
 *   2 u     Real     input      continuous
 *   3 y     Real     output     continuous  y = k*u + x (direct feedthrough)
 *   4 x     Real     local      continuous  x' = c*(u - x), explicit Euler over each step
 *   5 mode  Integer  parameter  fixed     0 or 1 (1: y also adds 1000)
 *   6 flag  Boolean  parameter  fixed
 * step() fails (returns nonzero) when |u| > 1e6.
 */
#include <math.h>
#include <stdio.h>

#include "qs_fmu.h"
#include "qs_model.h"

static void toy_outputs(double *v, void *extra, double t)
{
    (void)extra;
    (void)t;
    v[3] = v[0] * v[2] + v[4] + (v[5] == 1.0 ? 1000.0 : 0.0);
}

static int toy_initialize(double *v, void *extra, double t0, char *msg, size_t len)
{
    int *count = (int *)extra;
    if (v[0] > 100.0) {
        snprintf(msg, len, "parameter k = %g must be <= 100", v[0]);
        return 1;
    }
    *count = 0;
    v[4] = 0.0;
    toy_outputs(v, extra, t0);
    return 0;
}

static int toy_step(double *v, void *extra, double t, double h, char *msg, size_t len)
{
    int *count = (int *)extra;
    if (fabs(v[2]) > 1e6) {
        snprintf(msg, len, "input u = %g is out of range", v[2]);
        return 1;
    }
    v[4] = v[4] + h * (v[1] * (v[2] - v[4]));
    *count += 1;
    toy_outputs(v, extra, t + h);
    return 0;
}

const qs_model QS_MODEL_TOY = {"Toy", 7, sizeof(int), toy_initialize, toy_step, toy_outputs, NULL};

static const double START[7] = {2.0, 1.0, 0.0, NAN, NAN, 0.0, 0.0};
static const char *const NAMES[7] = {"k", "c", "u", "y", "x", "mode", "flag"};
static const char *const OPTIONS[7] = {NULL, NULL, NULL, NULL, NULL, "0,1", NULL};
static const char *const OPTION_TEXT[7] = {NULL, NULL, NULL, NULL, NULL, "0 (off), 1 (on)", NULL};

/* no ranges (NULL tables): the toy's parameters are checked by sign and choice only */
const qs_fmu QS_FMU = {&QS_MODEL_TOY, "toy-guid", 7,     START,     "RRRRRIB",
                       "ppiolpp",     "tfccdff",  NAMES, "+0.....", OPTIONS,
                       OPTION_TEXT,   NULL,       NULL,  NULL};
