/* qs_twin.h: the shared machinery of components/base.py in C, for the C twins of the
 * components (motor.c, sensor.c, controller.c): angle wrapping as frames.wrap (Python's float
 * modulo), the classical RK4 step written as base._rk4_step_for writes it, the sample-instant
 * arithmetic of base.Model.step, and the finiteness check of the results (the parameter checks
 * of units.check_params are qs_params.h's, over each twin's generated tables). Every
 * function performs the Python's floating-point operations in the Python's order, so the
 * results are the same doubles (C99, libm only; contraction into fused multiply-adds is off:
 * GCC in C99 mode does not contract, clang honours the pragma). Header only. */
#ifndef QS_TWIN_H
#define QS_TWIN_H

#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#ifdef __clang__
#pragma STDC FP_CONTRACT OFF
#endif

#include "qs_params.h" /* qs_check_params */
#include "qs_base.h"   /* qs_pymod, qs_wrap, QS_PI, QS_MAX_STATES, the RK4 step: one copy */

#define QS_SAMPLE_TOL 1e-9 /* fraction of a sample period (base.Model) */

/* One classical RK4 step (qs_base.h's qs_rk4_step, in this header's argument order). */
static inline void qs_rk4(qs_deriv_fn f, qs_constrain_fn constrain, void *ctx, double t, double *x,
                          size_t n, double h)
{
    qs_rk4_step(n, f, constrain, ctx, t, x, h);
}

/* base.Model.rk4_substeps: n sub-steps of hs, sub-step j starting at t + j*hs. */
static inline void qs_rk4_substeps(qs_deriv_fn f, qs_constrain_fn constrain, void *ctx, double t,
                                   double *x, size_t nx, int64_t n, double hs)
{
    for (int64_t j = 0; j < n; ++j)
        qs_rk4(f, constrain, ctx, t + (double)j * hs, x, nx, hs);
}

/* base.Model.integrate's sub-step count: ceil(span/substep - 1e-9), at least 1. */
static inline int64_t qs_substeps(double span, double substep)
{
    int64_t n = (int64_t)ceil(span / substep - 1e-9);
    return n < 1 ? 1 : n;
}

/* base.Model._first_sample_index: the index of the first sample instant at or after t. */
static inline int64_t qs_first_sample(double t, double Ts) { return (int64_t)ceil(t / Ts - 1e-9); }

/* every value in v[from..to] finite (the states and outputs after a step) */
static inline int qs_check_results(const double *v, size_t from, size_t to,
                                   const char *const *names, double t, char *msg, size_t len)
{
    for (size_t j = from; j <= to; ++j) {
        if (!isfinite(v[j])) {
            snprintf(msg, len, "%s = %.17g is not finite at t = %.17g", names[j], v[j], t);
            return 1;
        }
    }
    return 0;
}

#endif
