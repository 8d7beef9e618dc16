/* wind.c: the C twin of components/wind.py (the air velocity over the ground in NED: a steady
 * wind, discrete 1-cosine gusts and Dryden turbulence after MIL-F-8785C 3.7.2.3 / 3.7.2.5 and
 * MIL-HDBK-1797, low altitude). C99, libm only; the qs_model contract of qs_model.h.
 *
 * The same parameters, switches, outputs and discrete states as the Python model, and its
 * floating-point operations in its order:
 * - steady wind (tunable: read from the variable array at every output, so a change mid-run
 *   takes effect at once), then each axis's gust added to it, then the turbulence rotated by
 *   the heading, W = ((0 or steady) + gust) + turbulence;
 * - gusts: (A/2)*(1 - cos(2*pi*s/L)) on [0, L], else 0 (shape 0), or (A/2)*(1 - cos(pi*s/L))
 *   on [0, L], A after it (shape 1), 0 before the start;
 * - turbulence: the low-altitude scales and intensities (h = max(altitude/ft, 10 ft)), the
 *   time constants tau = L/V, the exact sampled filters at the period T with r = T/tau (first
 *   order a = exp(-r), b = sqrt(-expm1(-2r)); second order Phi = exp(-r)*[[1+r, r], [-r, 1-r]]
 *   and the Cholesky factor G of I - Phi*Phi^T, with f = exp(2r) - 1 - 2r - 2r^2 summed as its
 *   series, smallest term first, for r <= 1/2), five standard normals per sample from the
 *   project's generator (qs_noise.h) seeded with `seed`, in the order n0 (u), n1 n2 (v), n1 n2
 *   (w), the stationary initial draw, and the IMU's sample-and-hold timing: update at t_k = k*T
 *   makes sample k current and computes sample k+1 ahead; an output at an instant whose update
 *   has not run yet (the end of a step) shows the sample due there.
 * The libm functions (exp, expm1, sqrt, pow, sin, cos) are the ones Python's math module and
 * float ** call in the same process, every other operation is a correctly rounded IEEE double
 * operation, and no multiply-add is contracted: the results are the Python's to the bit
 * (tests/native/test_wind_twin.py).
 *
 * Precomputed at initialize() into the extra block (they depend on fixed parameters only): the
 * intensities, the filter coefficients and the heading's cosine and sine; the generator state
 * and the next sample index live there too. No inputs; the outputs depend on time and the
 * sampled states only, so outputs() (run after a tunable change) recomputes them at the current
 * time. The parameters are refused where the Python model's validate_params refuses them,
 * with its words: the altitude above 1000 ft, a negative seed, and a sample period spanning
 * more than WIND_R_MAX time constants of the v or w filter (exp(2r) would overflow). The filters'
 * own refusals below (f overflowing or zero, a negative variance) are a second line that those
 * checks and the parameter ranges leave unreachable. */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "qs_base.h"
#include "qs_model.h"
#include "qs_noise.h"
#include "wind_data.h"

#ifdef __clang__
#pragma STDC FP_CONTRACT OFF
#endif

enum { D_K = 0, D_CUR = 1, D_NEXT = 6, ND = 11 };

#define D0 WIND_last_sample
#if WIND_turb_next_w2 != WIND_last_sample + 10 || WIND_turb_u != WIND_last_sample + 1
#error "wind_vr.h: the discrete states are not in the model's order"
#endif

typedef struct wind_extra {
    qs_noise rng;        /* the turbulence generator (seed) */
    int64_t next_sample; /* base.Model._next_sample */
    double sigma[3];     /* sigma_u, sigma_v, sigma_w, m/s */
    double a_u, b_u;     /* u: z' = a_u*z + b_u*n0 */
    double fv[7], fw[7]; /* v, w: p11 p12 p21 p22 g11 g21 g22 */
    double cos_h, sin_h; /* cos and sin of turbulence_heading */
} wind_extra;

#define P(name) (v[WIND_##name])
#define ON(name) (v[WIND_##name] != 0.0)

/* wind.gust_profile: the gust s seconds after its start */
static double gust_profile(double s, double amplitude, double length, int shape)
{
    if (s < 0.0)
        return 0.0;
    if (shape == WIND_GUST_RAMP) {
        if (s > length)
            return amplitude;
        return 0.5 * amplitude * (1.0 - cos(QS_PI * s / length));
    }
    if (s > length)
        return 0.0;
    return 0.5 * amplitude * (1.0 - cos(2.0 * QS_PI * s / length));
}

/* wind._f_series: exp(2r) - 1 - 2r - 2r^2 without cancellation; 1 (with *f unset) where
 * math.expm1 would raise (a finite argument whose result overflows) */
static int f_series(double r, double *f)
{
    double terms[WIND_SERIES_TERMS];
    double x, term, total;
    int k, j;
    if (r > WIND_SERIES_MAX_R) {
        const double e = expm1(2.0 * r);
        if (isinf(e) && isfinite(2.0 * r))
            return 1;
        *f = e - 2.0 * r - 2.0 * r * r;
        return 0;
    }
    x = 2.0 * r;
    term = x * x * x / 6.0; /* (2r)^3/3! */
    terms[0] = term;
    for (k = 4, j = 1; k < 3 + WIND_SERIES_TERMS; ++k, ++j) {
        term = term * x / (double)k;
        terms[j] = term;
    }
    total = 0.0;
    for (j = WIND_SERIES_TERMS - 1; j >= 0; --j) /* smallest first */
        total += terms[j];
    *f = total;
    return 0;
}

/* discrete_filters' second(tau): the second-order filter at the period T; nonzero with a
 * message where the Python raises */
static int second_order(double T, double tau, double *out, const char *axis, char *msg, size_t len)
{
    char num[64];
    const double r = T / tau;
    const double e = exp(-r);
    double f, sf, g22;
    if (f_series(r, &f)) {
        qs_format_double(num, sizeof num, r);
        snprintf(msg, len,
                 "turbulence filter %s: T/tau = %s is too large (math.expm1(2*T/tau) "
                 "overflows: math range error)",
                 axis, num);
        return 1;
    }
    sf = sqrt(f);
    if (sf == 0.0) {
        qs_format_double(num, sizeof num, r);
        snprintf(msg, len,
                 "turbulence filter %s: T/tau = %s is too small (f(T/tau) = 0: "
                 "float division by zero)",
                 axis, num);
        return 1;
    }
    out[0] = e * (1.0 + r);
    out[1] = e * r;
    out[2] = -e * r;
    out[3] = e * (1.0 - r);
    out[4] = e * sf;
    out[5] = 2.0 * r * r * e / sf;
    g22 = 4.0 * r + f - 4.0 * pow(r, 4.0) / f;
    if (g22 < 0.0) {
        qs_format_double(num, sizeof num, r);
        snprintf(msg, len,
                 "turbulence filter %s: T/tau = %s gives a negative variance "
                 "(math domain error)",
                 axis, num);
        return 1;
    }
    out[6] = e * sqrt(g22);
    return 0;
}

/* Wind._draw + Wind._advance: the filter states one sample period after z */
static void advance(wind_extra *ex, const double *z, double *out)
{
    const double *fv = ex->fv, *fw = ex->fw;
    double n[WIND_N_Z];
    int j;
    for (j = 0; j < WIND_N_Z; ++j)
        n[j] = qs_noise_normal(&ex->rng);
    out[0] = ex->a_u * z[0] + ex->b_u * n[0];
    out[1] = fv[0] * z[1] + fv[1] * z[2] + fv[4] * n[1];
    out[2] = fv[2] * z[1] + fv[3] * z[2] + (fv[5] * n[1] + fv[6] * n[2]);
    out[3] = fw[0] * z[3] + fw[1] * z[4] + fw[4] * n[3];
    out[4] = fw[2] * z[3] + fw[3] * z[4] + (fw[5] * n[3] + fw[6] * n[4]);
}

/* Wind.output at t: steady + gust + turbulence (each if on) */
static void wind_outputs(double *v, void *extra, double t)
{
    const wind_extra *ex = (const wind_extra *)extra;
    const double *d = v + D0;
    double wx = 0.0, wy = 0.0, wz = 0.0;
    if (ON(steady)) {
        wx = P(steady_x);
        wy = P(steady_y);
        wz = P(steady_z);
    }
    if (ON(gust)) {
        const int shape = (int)P(gust_shape);
        wx += gust_profile(t - P(gust_start_x), P(gust_amplitude_x), P(gust_length_x), shape);
        wy += gust_profile(t - P(gust_start_y), P(gust_amplitude_y), P(gust_length_y), shape);
        wz += gust_profile(t - P(gust_start_z), P(gust_amplitude_z), P(gust_length_z), shape);
    }
    if (ON(turbulence)) {
        const double Ts = P(turbulence_period);
        const double *z = d + D_CUR;
        double tu, tv, tw;
        if (t >= (d[D_K] + 1.0) * Ts - WIND_SAMPLE_TOL * Ts)
            z = d + D_NEXT; /* the instant's sample, not yet committed */
        /* Wind.turbulence_uvw */
        tu = ex->sigma[0] * z[0];
        tv = ex->sigma[1] * (0.5 * z[1] + 0.5 * WIND_SQRT3 * z[2]);
        tw = ex->sigma[2] * (0.5 * z[3] + 0.5 * WIND_SQRT3 * z[4]);
        wx += tu * ex->cos_h - tv * ex->sin_h;
        wy += tu * ex->sin_h + tv * ex->cos_h;
        wz += tw;
    }
    v[WIND_wind_x] = wx;
    v[WIND_wind_y] = wy;
    v[WIND_wind_z] = wz;
}

/* wind.dryden_low_altitude's scale lengths L_u (= L_v) and L_w, m */
static void low_altitude_scales(double altitude, double *L_u, double *L_w)
{
    const double h = qs_pymax(altitude / WIND_FOOT, WIND_H_MIN_FT);
    const double c = 0.177 + 0.000823 * h;
    *L_u = h / pow(c, 1.2) * WIND_FOOT;
    *L_w = h * WIND_FOOT;
}

/* Wind._check_sampling: T/tau of the filter with the shorter time constant <= WIND_R_MAX */
static int check_sampling(const double *v, char *msg, size_t len)
{
    char t_[64], v_[64], h_[64], r_[64], tau_[64], rmax_[64], tmax_[64];
    double L_u, L_w, tau_v, tau_w, tau, r;
    const double V = P(turbulence_airspeed), T = P(turbulence_period);
    const char *axis = "v";
    low_altitude_scales(P(turbulence_altitude), &L_u, &L_w);
    tau_v = L_u / V;
    tau_w = L_w / V;
    tau = tau_v;
    if (tau_w < tau_v) {
        axis = "w";
        tau = tau_w;
    }
    r = T / tau;
    if (r <= WIND_R_MAX)
        return 0;
    qs_format_double(t_, sizeof t_, T);
    qs_format_double(v_, sizeof v_, V);
    qs_format_double(h_, sizeof h_, P(turbulence_altitude));
    qs_format_double(r_, sizeof r_, r);
    qs_format_double(tau_, sizeof tau_, tau);
    qs_format_double(rmax_, sizeof rmax_, WIND_R_MAX);
    qs_format_double(tmax_, sizeof tmax_, WIND_R_MAX * tau);
    snprintf(msg, len, WIND_REFUSE_TURBULENCE_PERIOD, t_, v_, h_, r_, axis, axis, tau_, rmax_,
             tmax_);
    return 1;
}

/* units.check_params, then Wind.validate_params */
static int check_params(const double *v, char *msg, size_t len)
{
    char num[64], limit[64];
    if (qs_check_params(&WIND_PARAMS, v, msg, len))
        return 1;
    if (P(turbulence_altitude) > WIND_H_MAX_FT * WIND_FOOT) {
        qs_format_double(num, sizeof num, P(turbulence_altitude));
        qs_format_double(limit, sizeof limit, WIND_H_MAX_FT * WIND_FOOT);
        snprintf(msg, len, WIND_REFUSE_TURBULENCE_ALTITUDE, num, limit);
        return 1;
    }
    if (P(seed) < 0.0) {
        snprintf(num, sizeof num, "%lld", (long long)P(seed));
        snprintf(msg, len, WIND_REFUSE_SEED, num);
        return 1;
    }
    return check_sampling(v, msg, len);
}

/* Wind.reset: the turbulence constants, a new generator, the stationary initial filter
 * states and the sample after them; then the outputs at t0 */
static int wind_initialize(double *v, void *extra, double t0, char *msg, size_t len)
{
    wind_extra *ex = (wind_extra *)extra;
    double *d = v + D0;
    double h, c, L_u, L_w, sigma_w, sigma_u, V, T, r;
    int j;
    if (check_params(v, msg, len))
        return 1;
    memset(ex, 0, sizeof *ex);
    /* wind.dryden_low_altitude */
    h = qs_pymax(P(turbulence_altitude) / WIND_FOOT, WIND_H_MIN_FT);
    c = 0.177 + 0.000823 * h;
    low_altitude_scales(P(turbulence_altitude), &L_u, &L_w);
    sigma_w = 0.1 * P(wind_speed_20ft);
    sigma_u = sigma_w / pow(c, 0.4);
    ex->sigma[0] = sigma_u;
    ex->sigma[1] = sigma_u;
    ex->sigma[2] = sigma_w;
    /* the time constants L/V and wind.discrete_filters at T (L_v = L_u) */
    V = P(turbulence_airspeed);
    T = P(turbulence_period);
    r = T / (L_u / V);
    ex->a_u = exp(-r);
    ex->b_u = sqrt(-expm1(-2.0 * r));
    if (second_order(T, L_u / V, ex->fv, "v", msg, len) ||
        second_order(T, L_w / V, ex->fw, "w", msg, len))
        return 1;
    ex->cos_h = cos(P(turbulence_heading));
    ex->sin_h = sin(P(turbulence_heading));
    /* base.Model.reset: the first sample index (only with a sampled part), zero states */
    ex->next_sample = ON(turbulence) ? qs_ceil_index(t0, T) : 0;
    qs_noise_seed(&ex->rng, (uint64_t)P(seed));
    for (j = 0; j < ND; ++j)
        d[j] = 0.0;
    d[D_K] = (double)(ex->next_sample - 1);
    if (ON(turbulence)) {
        for (j = 0; j < WIND_N_Z; ++j) /* stationary: unit variance, no correlation */
            d[D_CUR + j] = qs_noise_normal(&ex->rng);
        advance(ex, d + D_CUR, d + D_NEXT);
    }
    wind_outputs(v, extra, t0);
    return 0;
}

/* base.Model.step with no continuous state: the sample instants k*T in (t - tol, t + h - tol]
 * each run Wind.update (the pre-computed sample becomes current, the next one is computed);
 * then the outputs at t + h */
static int wind_step(double *v, void *extra, double t, double h, char *msg, size_t len)
{
    wind_extra *ex = (wind_extra *)extra;
    const double t_end = t + h;
    double *d = v + D0;
    int j;
    if (ON(turbulence)) {
        const double Ts = P(turbulence_period);
        const double tol = 1e-9 * Ts;
        int64_t k = ex->next_sample;
        for (;;) {
            const double ts = (double)k * Ts;
            double cur[WIND_N_Z];
            if (ts > t_end - tol)
                break;
            for (j = 0; j < WIND_N_Z; ++j)
                cur[j] = d[D_NEXT + j];
            for (j = 0; j < WIND_N_Z; ++j)
                d[D_CUR + j] = cur[j];
            advance(ex, cur, d + D_NEXT);
            d[D_K] += 1.0;
            ++k;
        }
        ex->next_sample = k;
    }
    wind_outputs(v, extra, t_end);
    for (j = WIND_wind_x; j <= WIND_wind_z; ++j) {
        if (!isfinite(v[j])) {
            char num[64], when[64];
            qs_format_double(num, sizeof num, v[j]);
            qs_format_double(when, sizeof when, t_end);
            snprintf(msg, len, "%s = %s is not finite at t = %s", WIND_NAMES[j], num, when);
            return 1;
        }
    }
    return 0;
}

/* Model.step_refusal: with the turbulence on, its samples (no continuous state) */
static int wind_check_step(const double *v, double h, char *msg, size_t len)
{
    if (!ON(turbulence))
        return 0;
    return qs_check_inner(h, P(turbulence_period), WIND_MAX_INNER_STEPS, WIND_REFUSE_STEP, msg,
                          len);
}

const qs_model QS_MODEL_WIND = {
    "Wind",    WIND_N_VARS,  sizeof(wind_extra), wind_initialize,
    wind_step, wind_outputs, wind_check_step,
};
