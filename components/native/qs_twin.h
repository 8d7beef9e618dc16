/* qs_twin.h: the shared machinery of components/base.py in C, for the C twins of the
 * components (motor.c, sensor.c, controller.c): angle wrapping as frames.wrap (Python's float
 * modulo), the classical RK4 step written as base._rk4_step_for writes it, the sample-instant
 * arithmetic of base.Model.step, and the parameter checks of units.check_params. Every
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

#define QS_PI 3.141592653589793          /* math.pi */
#define QS_TWO_PI (2.0 * QS_PI)          /* frames.TWO_PI */
#define QS_SAMPLE_TOL 1e-9               /* fraction of a sample period (base.Model) */
#define QS_MAX_STATES 16                 /* longest continuous state of these twins */

/* Python's float modulo a % b for b > 0: fmod, moved into [0, b) (CPython's float_rem). */
static inline double qs_pymod(double a, double b) {
    double m = fmod(a, b);
    if (m != 0.0) {
        if ((b < 0.0) != (m < 0.0)) m += b;
    } else {
        m = copysign(0.0, b);
    }
    return m;
}

/* frames.wrap: an angle in [-pi, pi). */
static inline double qs_wrap(double a) {
    double r = qs_pymod(a + QS_PI, QS_TWO_PI) - QS_PI;
    if (r >= QS_PI) r -= QS_TWO_PI;
    return r;
}

/* x' = f(ctx, t, x) -> dx (n values). */
typedef void (*qs_deriv_fn)(void *ctx, double t, const double *x, double *dx);
/* projection after a sub-step (limits, wrapping); may be NULL */
typedef void (*qs_constrain_fn)(void *ctx, double *x);

/* One classical RK4 step of n states over h from (t, x), in place; the arithmetic of
 * base._RK4_TEMPLATE: stage points x + (h/2)*k, x + h*k3, the update
 * x + h/6*(k1 + 2*k2 + 2*k3 + k4) left to right, then constrain. */
static inline void qs_rk4(qs_deriv_fn f, qs_constrain_fn constrain, void *ctx, double t,
                          double *x, size_t n, double h) {
    double a[QS_MAX_STATES], b[QS_MAX_STATES], c[QS_MAX_STATES], e[QS_MAX_STATES];
    double y[QS_MAX_STATES];
    const double hh = 0.5 * h;
    const double th = t + hh;
    const double h6 = h / 6.0;
    size_t i;
    f(ctx, t, x, a);
    for (i = 0; i < n; ++i) y[i] = x[i] + hh * a[i];
    f(ctx, th, y, b);
    for (i = 0; i < n; ++i) y[i] = x[i] + hh * b[i];
    f(ctx, th, y, c);
    for (i = 0; i < n; ++i) y[i] = x[i] + h * c[i];
    f(ctx, t + h, y, e);
    for (i = 0; i < n; ++i) x[i] = x[i] + h6 * (a[i] + 2.0 * b[i] + 2.0 * c[i] + e[i]);
    if (constrain) constrain(ctx, x);
}

/* base.Model.rk4_substeps: n sub-steps of hs, sub-step j starting at t + j*hs. */
static inline void qs_rk4_substeps(qs_deriv_fn f, qs_constrain_fn constrain, void *ctx,
                                   double t, double *x, size_t nx, int64_t n, double hs) {
    for (int64_t j = 0; j < n; ++j) qs_rk4(f, constrain, ctx, t + (double)j * hs, x, nx, hs);
}

/* base.Model.integrate's sub-step count: ceil(span/substep - 1e-9), at least 1. */
static inline int64_t qs_substeps(double span, double substep) {
    int64_t n = (int64_t)ceil(span / substep - 1e-9);
    return n < 1 ? 1 : n;
}

/* base.Model._first_sample_index: the index of the first sample instant at or after t. */
static inline int64_t qs_first_sample(double t, double Ts) {
    return (int64_t)ceil(t / Ts - 1e-9);
}

/* ---- parameter checks (units.check_params, ParameterError's wording) ------------------- */
static inline int qs_check_finite(const char *name, double value, char *msg, size_t len) {
    if (!isfinite(value)) {
        snprintf(msg, len, "parameter %s = %.17g is not a finite number", name, value);
        return 1;
    }
    return 0;
}

static inline int qs_check_positive(const char *name, double value, char *msg, size_t len) {
    if (qs_check_finite(name, value, msg, len)) return 1;
    if (!(value > 0.0)) {
        snprintf(msg, len, "parameter %s = %.17g must be > 0", name, value);
        return 1;
    }
    return 0;
}

static inline int qs_check_nonnegative(const char *name, double value, char *msg, size_t len) {
    if (qs_check_finite(name, value, msg, len)) return 1;
    if (!(value >= 0.0)) {
        snprintf(msg, len, "parameter %s = %.17g must be >= 0", name, value);
        return 1;
    }
    return 0;
}

/* an integer choice in [lo, hi] */
static inline int qs_check_choice(const char *name, double value, int lo, int hi, char *msg,
                                  size_t len) {
    if (qs_check_finite(name, value, msg, len)) return 1;
    if (value != floor(value) || value < (double)lo || value > (double)hi) {
        snprintf(msg, len, "parameter %s = %.17g is not one of the allowed values %d..%d",
                 name, value, lo, hi);
        return 1;
    }
    return 0;
}

/* a Boolean stored as a double: 0 or 1 */
static inline int qs_check_bool(const char *name, double value, char *msg, size_t len) {
    if (value != 0.0 && value != 1.0) {
        snprintf(msg, len, "parameter %s = %.17g is not a Boolean (0 or 1)", name, value);
        return 1;
    }
    return 0;
}

/* every value in v[from..to] finite (the states and outputs after a step) */
static inline int qs_check_results(const double *v, size_t from, size_t to,
                                   const char *const *names, double t, char *msg,
                                   size_t len) {
    for (size_t j = from; j <= to; ++j) {
        if (!isfinite(v[j])) {
            snprintf(msg, len, "%s = %.17g is not finite at t = %.17g", names[j], v[j], t);
            return 1;
        }
    }
    return 0;
}

#endif
