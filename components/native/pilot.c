/* pilot.c: C twin of quadsim.components.pilot (the thesis's signal-builder references and the
 * stick constants; N. Ferry, RIT MSc thesis 2017, the Simulink models' signal builders).
 * C99, libm only; the qs_model contract of qs_model.h.
 *
 * Profiles (parameter `profile`): 0 .. PILOT_N_TABLE_PROFILES - 1 the signal-builder tables of
 * pilot.PROFILES, (t, value) breakpoints per channel (altitude demand Z_d in m, NED; roll phi_d
 * and pitch theta_d in rad; yaw rate psi_dot_d in rad/s), generated into pilot_data.h from
 * components/pilot.py (so the numbers are the Python's); PILOT_CONSTANT (z_const, phi_const,
 * theta_const, psi_dot_const); PILOT_STEP (0 before t_step, the constants from t_step on).
 *
 * Evaluation, as pilot.evaluate: i = (number of breakpoints with time <= t) - 1 (bisect_right);
 * before the first point the first value; between points i and i+1
 * y_i + (t - t_i)*(y_{i+1} - y_i)/(t_{i+1} - t_i) (a repeated time is a jump, right-continuous);
 * at or after the last point the last segment extrapolated (a final jump held). Same
 * operations in the same order as the Python, so the outputs are bit-equal.
 *
 * The outputs depend on time only: initialize() sets them at t0, step() at t + h (the Python
 * model's time after Model.step). The stick outputs are the *_const parameters. No state, no
 * extra block.
 */
#include <math.h>
#include <stddef.h>
#include <stdio.h>

#include "qs_base.h"
#include "qs_model.h"
#include "pilot_data.h"

#ifdef __clang__
#pragma STDC FP_CONTRACT OFF
#endif

typedef struct channel {
    const double (*pts)[2];
    size_t n;
} channel;

/* channel c (altitude, roll, pitch, yaw rate) of table profile k (pilot_data.h) */
static channel channel_of(int k, int c)
{
    const size_t *e = PILOT_CHANNELS[k][c];
    channel ch;
    ch.pts = &PILOT_POINTS[e[0]];
    ch.n = e[1];
    return ch;
}

/* pilot.evaluate: the piecewise-linear signal-builder value at t */
static double evaluate(const channel *ch, double t)
{
    const double(*p)[2] = ch->pts;
    size_t n = ch->n;
    size_t lo = 0, hi = n;
    long i;
    double t0, t1;
    /* bisect_right: the first index whose time is > t */
    while (lo < hi) {
        size_t mid = (lo + hi) / 2;
        if (t < p[mid][0])
            hi = mid;
        else
            lo = mid + 1;
    }
    i = (long)lo - 1;
    if (i < 0)
        return p[0][1];
    if (i >= (long)n - 1) {
        t0 = p[n - 2][0];
        t1 = p[n - 1][0];
        if (t1 == t0)
            return p[n - 1][1];
        return p[n - 1][1] + (t - t1) * (p[n - 1][1] - p[n - 2][1]) / (t1 - t0);
    }
    t0 = p[i][0];
    t1 = p[i + 1][0];
    return p[i][1] + (t - t0) * (p[i + 1][1] - p[i][1]) / (t1 - t0);
}

/* Pilot.output: the references at t, then the stick constants */
static void pilot_outputs(double *v, void *extra, double t)
{
    int profile = (int)v[PILOT_profile];
    (void)extra;
    if (profile >= 0 && profile < PILOT_N_TABLE_PROFILES) {
        channel ch[4];
        int c;
        for (c = 0; c < 4; ++c)
            ch[c] = channel_of(profile, c);
        v[PILOT_z_ref] = evaluate(&ch[0], t);
        v[PILOT_phi_ref] = evaluate(&ch[1], t);
        v[PILOT_theta_ref] = evaluate(&ch[2], t);
        v[PILOT_psi_dot_ref] = evaluate(&ch[3], t);
    } else if (profile == PILOT_STEP && t < v[PILOT_t_step]) {
        v[PILOT_z_ref] = 0.0;
        v[PILOT_phi_ref] = 0.0;
        v[PILOT_theta_ref] = 0.0;
        v[PILOT_psi_dot_ref] = 0.0;
    } else {
        v[PILOT_z_ref] = v[PILOT_z_const];
        v[PILOT_phi_ref] = v[PILOT_phi_const];
        v[PILOT_theta_ref] = v[PILOT_theta_const];
        v[PILOT_psi_dot_ref] = v[PILOT_psi_dot_const];
    }
    v[PILOT_throttle] = v[PILOT_throttle_const];
    v[PILOT_stick_roll] = v[PILOT_stick_roll_const];
    v[PILOT_stick_pitch] = v[PILOT_stick_pitch_const];
    v[PILOT_stick_yaw] = v[PILOT_stick_yaw_const];
}

static int pilot_initialize(double *v, void *extra, double t0, char *msg, size_t msg_len)
{
    if (qs_check_params(&PILOT_PARAMS, v, msg, msg_len))
        return 1;
    pilot_outputs(v, extra, t0);
    return 0;
}

static int pilot_step(double *v, void *extra, double t, double h, char *msg, size_t msg_len)
{
    (void)msg;
    (void)msg_len;
    pilot_outputs(v, extra, t + h);
    return 0;
}

const qs_model QS_MODEL_PILOT = {
    "Pilot", PILOT_N_VARS, 0, pilot_initialize, pilot_step, NULL, NULL, /* no inner loop */
};
