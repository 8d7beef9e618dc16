/* pilot.c: C twin of quadsim.components.pilot (the thesis's signal-builder references and the
 * stick constants; N. Ferry, RIT MSc thesis 2017, the Simulink models' signal builders).
 * C99, libm only; the qs_model contract of qs_model.h.
 *
 * Profiles (parameter `profile`): 0 input_signals (the X_config reference, default), 1 circle,
 * 2 circle_positive, 3 input_signals1, 4 back_and_forth, 5 input_signals3, 6 square: tables of
 * (t, value) breakpoints per channel (altitude demand Z_d in m, NED; roll phi_d and pitch theta_d
 * in rad; yaw rate psi_dot_d in rad/s), the very numbers of components/pilot.py including the
 * two editing slips kept from the saved models (pitch (117, 0.005) in input_signals and square,
 * pitch (29, -0.245) in input_signals3); 7 constant (z_const, phi_const, theta_const,
 * psi_dot_const); 8 step (0 before t_step, the constants from t_step on).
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
#include "pilot_vr.h"

#ifdef __clang__
#pragma STDC FP_CONTRACT OFF
#endif

#define PROFILE_CONSTANT 7
#define PROFILE_STEP 8
#define N_TABLE_PROFILES 7

static const double INPUT_SIGNALS_Z[][2] = {
    {0.0, -1.0}, {60.0, -1.0}, {60.0, -2.0}, {150.0, -2.0}
};
static const double ROLL_INPUT_SIGNALS[][2] = {
    {0.0, 0.0}, {2.0, 0.0}, {3.0, 0.2}, {5.0, 0.2}, {6.0, 0.0}, {8.0, 0.0}, {9.0, -0.2}, {11.0,
    -0.2}, {12.0, 0.0}, {30.0, 0.0}, {31.0, -0.2}, {33.0, -0.2}, {34.0, 0.0}, {36.0, 0.0},
    {37.0, 0.2}, {39.0, 0.2}, {40.0, 0.0}, {75.0, 0.0}, {76.0, 0.2}, {78.0, 0.2}, {79.0, 0.0},
    {81.0, 0.0}, {82.0, -0.2}, {84.0, -0.2}, {85.0, 0.0}, {103.0, 0.0}, {104.0, -0.2}, {106.0,
    -0.2}, {107.0, 0.0}, {109.0, 0.0}, {110.0, 0.2}, {112.0, 0.2}, {113.0, 0.0}, {150.0, 0.0}
};
static const double PITCH_INPUT_SIGNALS[][2] = {
    {0.0, 0.0}, {16.0, 0.0}, {17.0, 0.2}, {19.0, 0.2}, {20.0, 0.0}, {22.0, 0.0}, {23.0, -0.2},
    {25.0, -0.2}, {26.0, 0.0}, {44.0, 0.0}, {45.0, -0.2}, {47.0, -0.2}, {48.0, 0.0}, {50.0,
    0.0}, {51.0, 0.2}, {53.0, 0.2}, {54.0, 0.0}, {89.0, 0.0}, {90.0, 0.2}, {92.0, 0.2}, {93.0,
    0.0}, {95.0, 0.0}, {96.0, -0.2}, {98.0, -0.2}, {99.0, 0.0}, {117.0, 0.0}, {117.0, 0.005},
    {118.0, -0.2}, {120.0, -0.2}, {121.0, 0.0}, {123.0, 0.0}, {124.0, 0.2}, {126.0, 0.2},
    {127.0, 0.0}, {140.4, 0.0}, {150.0, 0.0}
};
static const double YAW_PULSE[][2] = {
    {0.0, 0.0}, {65.0, 0.0}, {66.0, 0.5}, {70.0, 0.5}, {71.0, 0.0}, {150.0, 0.0}
};
static const double CIRCLE_Z[][2] = {
    {0.0, 0.0}, {1.0, -1.0}, {150.0, -5.0}
};
static const double ROLL_CIRCLE[][2] = {
    {0.0, 0.0}, {13.0, 0.0}, {14.0, -0.1}, {18.0, -0.1}, {20.0, 0.1}, {29.0, 0.1}, {31.0, -0.1},
    {40.0, -0.1}, {42.0, 0.1}, {51.0, 0.1}, {53.0, -0.1}, {62.0, -0.1}, {64.0, 0.1}, {73.0,
    0.1}, {75.0, -0.1}, {84.0, -0.1}, {86.0, 0.1}, {95.0, 0.1}, {97.0, -0.1}, {106.0, -0.1},
    {108.0, 0.1}, {117.0, 0.1}, {119.0, -0.1}, {128.0, -0.1}, {130.0, 0.1}, {139.0, 0.1},
    {141.0, -0.1}, {150.0, -0.1}
};
static const double PITCH_CIRCLE[][2] = {
    {0.0, 0.0}, {7.0, 0.0}, {8.0, -0.1}, {12.0, -0.1}, {14.0, 0.1}, {23.0, 0.1}, {25.0, -0.1},
    {34.0, -0.1}, {36.0, 0.1}, {45.0, 0.1}, {47.0, -0.1}, {56.0, -0.1}, {58.0, 0.1}, {67.0,
    0.1}, {69.0, -0.1}, {78.0, -0.1}, {80.0, 0.1}, {89.0, 0.1}, {91.0, -0.1}, {100.0, -0.1},
    {102.0, 0.1}, {111.0, 0.1}, {113.0, -0.1}, {122.0, -0.1}, {124.0, 0.1}, {133.0, 0.1},
    {135.0, -0.1}, {144.0, -0.1}, {146.0, 0.0}, {150.0, 0.0}
};
static const double ZERO[][2] = {
    {0.0, 0.0}, {150.0, 0.0}
};
static const double ALT_POSITIVE_CLIMB[][2] = {
    {0.0, 0.0}, {1.0, 1.0}, {150.0, 5.0}
};
static const double INPUT_SIGNALS1_Z[][2] = {
    {0.0, -1.0}, {150.0, -10.0}
};
static const double INPUT_SIGNALS1_ROLL[][2] = {
    {0.0, 0.0}, {2.0, 0.0}, {3.0, 0.2}, {5.0, 0.2}, {6.0, 0.0}, {16.0, 0.0}, {17.0, -0.2},
    {19.0, -0.2}, {20.0, 0.0}, {30.0, 0.0}, {31.0, 0.2}, {33.0, 0.2}, {34.0, 0.0}, {44.0, 0.0},
    {45.0, -0.2}, {47.0, -0.2}, {48.0, 0.0}, {103.0, 0.0}, {104.0, -0.2}, {106.0, -0.2}, {107.0,
    0.0}, {109.0, 0.0}, {110.0, 0.2}, {112.0, 0.2}, {113.0, 0.0}, {150.0, 0.0}
};
static const double INPUT_SIGNALS1_PITCH[][2] = {
    {0.0, 0.0}, {140.4, 0.0}, {150.0, 0.0}
};
static const double BACK_AND_FORTH_ROLL[][2] = {
    {0.0, 0.0}, {5.0, 0.0}, {6.0, -0.25}, {8.0, -0.25}, {9.0, 0.0}, {18.0, 0.0}, {19.0, 0.25},
    {21.0, 0.25}, {22.0, 0.0}, {31.0, 0.0}, {32.0, -0.25}, {34.0, -0.25}, {35.0, 0.0}, {44.0,
    0.0}, {45.0, 0.25}, {47.0, 0.25}, {48.0, 0.0}, {57.0, 0.0}, {150.0, 0.0}
};
static const double BACK_AND_FORTH_PITCH[][2] = {
    {0.0, 0.0}, {49.0, 0.0}, {150.0, 0.0}
};
static const double INPUT_SIGNALS3_ROLL[][2] = {
    {0.0, 0.0}, {7.0, 0.0}, {8.0, -0.25}, {10.0, -0.25}, {12.0, 0.25}, {17.0, 0.25}, {19.0,
    -0.25}, {24.0, -0.25}, {26.0, 0.25}, {31.0, 0.25}, {33.0, -0.25}, {38.0, -0.25}, {40.0,
    0.25}, {45.0, 0.25}, {47.0, -0.25}, {52.0, -0.25}, {53.0, 0.0}, {150.0, 0.0}
};
static const double INPUT_SIGNALS3_PITCH[][2] = {
    {0.0, 0.0}, {3.0, 0.0}, {4.0, -0.25}, {6.0, -0.25}, {8.0, 0.25}, {13.0, 0.25}, {15.0,
    -0.25}, {20.0, -0.25}, {22.0, 0.25}, {27.0, 0.25}, {29.0, -0.245}, {29.0, -0.25}, {34.0,
    -0.25}, {36.0, 0.25}, {41.0, 0.25}, {43.0, -0.25}, {48.0, -0.25}, {49.0, 0.0}, {150.0, 0.0}
};
static const double SQUARE_Z[][2] = {
    {0.0, 1.0}, {1.04, 1.0}, {60.0, 1.0}, {60.0, 2.0}, {150.0, 2.0}
};

typedef struct channel {
    const double (*pts)[2];
    size_t n;
} channel;

#define CH(table) {table, sizeof table / sizeof table[0]}

/* profile index -> altitude, roll, pitch, yaw-rate channels (pilot.PROFILES) */
static const channel PROFILE_TABLES[N_TABLE_PROFILES][4] = {
    /* 0 input_signals */
    {CH(INPUT_SIGNALS_Z), CH(ROLL_INPUT_SIGNALS),
     CH(PITCH_INPUT_SIGNALS), CH(YAW_PULSE)},
    /* 1 circle */
    {CH(CIRCLE_Z), CH(ROLL_CIRCLE),
     CH(PITCH_CIRCLE), CH(ZERO)},
    /* 2 circle_positive */
    {CH(ALT_POSITIVE_CLIMB), CH(ROLL_CIRCLE),
     CH(PITCH_CIRCLE), CH(ZERO)},
    /* 3 input_signals1 */
    {CH(INPUT_SIGNALS1_Z), CH(INPUT_SIGNALS1_ROLL),
     CH(INPUT_SIGNALS1_PITCH), CH(YAW_PULSE)},
    /* 4 back_and_forth */
    {CH(ALT_POSITIVE_CLIMB), CH(BACK_AND_FORTH_ROLL),
     CH(BACK_AND_FORTH_PITCH), CH(ZERO)},
    /* 5 input_signals3 */
    {CH(ALT_POSITIVE_CLIMB), CH(INPUT_SIGNALS3_ROLL),
     CH(INPUT_SIGNALS3_PITCH), CH(ZERO)},
    /* 6 square */
    {CH(SQUARE_Z), CH(ROLL_INPUT_SIGNALS),
     CH(PITCH_INPUT_SIGNALS), CH(YAW_PULSE)},
};

/* pilot.evaluate: the piecewise-linear signal-builder value at t */
static double evaluate(const channel *ch, double t)
{
    const double (*p)[2] = ch->pts;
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
    if (profile >= 0 && profile < N_TABLE_PROFILES) {
        const channel *ch = PROFILE_TABLES[profile];
        v[PILOT_z_ref] = evaluate(&ch[0], t);
        v[PILOT_phi_ref] = evaluate(&ch[1], t);
        v[PILOT_theta_ref] = evaluate(&ch[2], t);
        v[PILOT_psi_dot_ref] = evaluate(&ch[3], t);
    } else if (profile == PROFILE_STEP && t < v[PILOT_t_step]) {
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
    int profile = (int)v[PILOT_profile];
    if (profile < 0 || profile > PROFILE_STEP) { /* the wrapper's option check comes first */
        snprintf(msg, msg_len, "parameter profile = %d is not a known profile", profile);
        return 1;
    }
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
    "Pilot", PILOT_N_VARS, 0, pilot_initialize, pilot_step, NULL,
};
