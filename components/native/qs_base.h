/* qs_base.h: the arithmetic every C twin shares with components/base.py, written once.
 * C99, libm only, header-only (static inline: a twin that does not use a helper pays nothing).
 *
 * Bit-equality with the Python models. Python floats are IEEE 754 doubles rounded to nearest,
 * and math.sin/cos/exp/sqrt call the C library's functions, so a C expression that performs
 * the same operations in the same order gives the same bits, provided the compiler neither
 * contracts a*b + c into a fused multiply-add nor evaluates in extended precision. Hence:
 * compile with -std=c99 (GCC then defaults to -ffp-contract=off) and no -ffast-math; the pragma
 * below tells Clang (macOS, arm64, where FMA exists) the same. x86-64 uses SSE2 doubles.
 *
 * What is here (each mirrors one Python construct, named in its comment):
 *   qs_pymod, qs_wrap        Python's float % and components.frames.wrap
 *   qs_pymin, qs_pymax       Python's min(a, b) / max(a, b) on two floats (signed zeros kept)
 *   qs_ceil_index            int(math.ceil(a / b - 1e-9)), the base class's integer rounding
 *   qs_rk4_step              one classical RK4 step (components.base._rk4_step_for)
 *   qs_integrate             Model.integrate: ceil(span/substep) equal RK4 sub-steps
 *   qs_step_sampled          Model.step: sample instants k*Ts with integer k, update before
 *                            integrating from there, zero-order hold of the inputs
 *   qs_format_double         a double as Python's repr() writes it (for messages)
 *   qs_check_inner           Model.step_refusal: a step of too many inner intervals
 */
#ifndef QS_BASE_H
#define QS_BASE_H

#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef __clang__
#pragma STDC FP_CONTRACT OFF
#endif

#define QS_PI 3.141592653589793 /* math.pi, the same double */
#define QS_TWO_PI (2.0 * QS_PI) /* components.frames.TWO_PI */
#define QS_MAX_STATES 32        /* longest continuous state qs_rk4_step handles */

/* Python's float modulo a % b (CPython float_rem): fmod, then the sign of b. */
static inline double qs_pymod(double a, double b)
{
    double mod = fmod(a, b);
    if (mod != 0.0) {
        if ((b < 0.0) != (mod < 0.0))
            mod += b;
    } else {
        mod = copysign(0.0, b);
    }
    return mod;
}

/* components.frames.wrap: an angle to [-pi, pi). */
static inline double qs_wrap(double a)
{
    double r = qs_pymod(a + QS_PI, QS_TWO_PI) - QS_PI;
    if (r >= QS_PI)
        r -= QS_TWO_PI;
    return r;
}

/* Python's min(a, b): a unless b < a. */
static inline double qs_pymin(double a, double b) { return (b < a) ? b : a; }

/* Python's max(a, b): a unless b > a. */
static inline double qs_pymax(double a, double b) { return (b > a) ? b : a; }

/* int(math.ceil(a / b - 1e-9)) (components.base: sub-step counts, first sample index). */
static inline int64_t qs_ceil_index(double a, double b) { return (int64_t)ceil(a / b - 1e-9); }

/* Model.step_refusal: 0 when a step of h takes at most `bound` inner intervals of `period`
 * (ceil(h/period - 1e-9) of them), else 1 with the refusal in msg; fmt is the printf form of
 * base.STEP_REFUSAL (<NAME>_REFUSE_STEP of the data header: h, n, period, bound, largest). */
static inline int qs_check_inner(double h, double period, double bound, const char *fmt, char *msg,
                                 size_t len)
{
    const double n = ceil(h / period - 1e-9);
    if (!(n > bound))
        return 0;
    snprintf(msg, len, fmt, h, n, period, bound, bound * period);
    return 1;
}

/* x' = f(ctx, t, x) -> dx, and the projection after a step (limits, wrapping; may be NULL). */
typedef void (*qs_deriv_fn)(void *ctx, double t, const double *x, double *dx);
typedef void (*qs_constrain_fn)(void *ctx, double *x);

/* One classical RK4 step of n states over h, in place, then `constrain`. Operation for
 * operation components.base._rk4_step_for: stage points x + (h/2)*k (x + h*k for the last),
 * update x + h/6*(k1 + 2*k2 + 2*k3 + k4) evaluated left to right. */
static inline void qs_rk4_step(size_t n, qs_deriv_fn f, qs_constrain_fn constrain, void *ctx,
                               double t, double *x, double h)
{
    double k1[QS_MAX_STATES], k2[QS_MAX_STATES], k3[QS_MAX_STATES], k4[QS_MAX_STATES];
    double xs[QS_MAX_STATES];
    const double hh = 0.5 * h;
    const double th = t + hh;
    const double h6 = h / 6.0;
    size_t i;
    f(ctx, t, x, k1);
    for (i = 0; i < n; ++i)
        xs[i] = x[i] + hh * k1[i];
    f(ctx, th, xs, k2);
    for (i = 0; i < n; ++i)
        xs[i] = x[i] + hh * k2[i];
    f(ctx, th, xs, k3);
    for (i = 0; i < n; ++i)
        xs[i] = x[i] + h * k3[i];
    f(ctx, t + h, xs, k4);
    for (i = 0; i < n; ++i)
        x[i] = x[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    if (constrain != NULL)
        constrain(ctx, x);
}

/* Model.integrate / Model.rk4_substeps: n = max(ceil(span/substep - 1e-9), 1) RK4 sub-steps of
 * span/n from (t, x), sub-step j starting at t + j*(span/n). */
static inline void qs_integrate(size_t n_states, qs_deriv_fn f, qs_constrain_fn constrain,
                                void *ctx, double t, double *x, double span, double substep)
{
    int64_t n = qs_ceil_index(span, substep);
    int64_t j;
    double hs;
    if (n < 1)
        n = 1;
    hs = span / (double)n;
    for (j = 0; j < n; ++j)
        qs_rk4_step(n_states, f, constrain, ctx, t + (double)j * hs, x, hs);
}

/* The continuous part over [t, t + span] and the sampled part at ts, for qs_step_sampled. */
typedef void (*qs_span_fn)(void *ctx, double t, double span);
typedef void (*qs_update_fn)(void *ctx, double ts);

/* Model.step(t, h): advance from t to t + h with the inputs held. With period Ts > 0, the
 * sample instants ts = k*Ts (integer k, from *next_sample on) with ts <= t + h - 1e-9*Ts are
 * processed in order: integrate up to ts (if it lies more than 1e-9*Ts after the segment
 * start), then update(ts); finally integrate to t + h if more than 1e-12 s remain. Ts <= 0
 * means no sampled part: one integration over (t + h) - t. `integrate` may be NULL (no
 * continuous state). *next_sample is the index of the next unprocessed instant (start it at
 * qs_ceil_index(t0, Ts)). */
static inline void qs_step_sampled(void *ctx, double t, double h, double Ts, int64_t *next_sample,
                                   qs_span_fn integrate, qs_update_fn update)
{
    const double t_end = t + h;
    double start = t;
    double tol;
    int64_t k;
    if (!(Ts > 0.0)) {
        if (integrate != NULL)
            integrate(ctx, t, t_end - t);
        return;
    }
    k = *next_sample;
    tol = 1e-9 * Ts;
    for (;;) {
        double ts = (double)k * Ts;
        if (ts > t_end - tol)
            break;
        if (ts > start + tol) {
            if (integrate != NULL)
                integrate(ctx, start, ts - start);
            start = ts;
        }
        update(ctx, ts);
        ++k;
    }
    if (t_end > start + 1e-12 && integrate != NULL)
        integrate(ctx, start, t_end - start);
    *next_sample = k;
}

/* `x` as Python's repr(float) writes it: shortest round-tripping digits, positional notation
 * for decimal exponents -4..15 (with ".0" when integral), else d.ddde+XX; nan, inf, -inf. */
static inline void qs_format_double(char *buf, size_t len, double x)
{
    char tmp[64];
    int p, exp10;
    if (len == 0)
        return;
    if (isnan(x)) {
        snprintf(buf, len, "nan");
        return;
    }
    if (isinf(x)) {
        snprintf(buf, len, x > 0 ? "inf" : "-inf");
        return;
    }
    if (x == 0.0) {
        snprintf(buf, len, signbit(x) ? "-0.0" : "0.0");
        return;
    }
    for (p = 1; p <= 17; ++p) {
        snprintf(tmp, sizeof tmp, "%.*e", p - 1, x);
        if (strtod(tmp, NULL) == x)
            break;
    }
    if (p > 17)
        p = 17;
    exp10 = atoi(strchr(tmp, 'e') + 1);
    if (exp10 >= -4 && exp10 < 16) {
        int decimals = p - 1 - exp10;
        if (decimals < 1) {
            snprintf(buf, len, "%.0f.0", x);
        } else {
            snprintf(buf, len, "%.*f", decimals, x);
        }
    } else {
        snprintf(buf, len, "%s", tmp);
    }
}

#endif
