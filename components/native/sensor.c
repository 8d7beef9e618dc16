/* sensor.c: the C twin of components/sensor.py (the IMU: world-to-body rotation W-1/W-2/W-3,
 * accelerometer and gyro channels with biases, lag, held Gaussian noise and channel faults
 * (bias step, stuck, dropout), the complementary
 * filter and the sensor-position integrals; thesis sections 3.8, 4.5, 4.6, 6), with the same
 * switches, quirks and floating-point operations in the same order. The noise comes from the
 * project's generator (qs_noise.h, the twin of components/noise.py), one stream per channel
 * seeded with seed_j + seed (seed_j = 1..6), so the same seed gives the same samples.
 * Bit-equal to the Python in every variant
 * (tests/native/test_twins_motor_sensor_controller.py). */
#include "qs_model.h"
#include "qs_noise.h"
#include "qs_twin.h"
#include "sensor_data.h"

#include <string.h>

#ifdef __clang__
#pragma STDC FP_CONTRACT OFF
#endif

enum {
    S_PHI,
    S_TH,
    S_PSI,
    S_LAX,
    S_LAY,
    S_LAZ,
    S_LGP,
    S_LGT,
    S_LGS,
    S_CFPHI,
    S_CFTH,
    S_VX,
    S_X,
    S_VY,
    S_Y,
    NX
};
enum { D_K = 0, D_CUR = 1, D_NEXT = 7, ND = 13 };
enum { NU = 9 };

#define X0 SENSOR_state_phi_imu
#define D0 SENSOR_last_sample
#if SENSOR_state_y_sensor != SENSOR_state_phi_imu + 14 ||                                          \
    SENSOR_noise_next_gs != SENSOR_last_sample + 12
#error "sensor_vr.h: the states are not in the model's order"
#endif

static const size_t INPUT_VR[NU] = {SENSOR_x_ddot,  SENSOR_y_ddot,    SENSOR_z_ddot,
                                    SENSOR_phi_dot, SENSOR_theta_dot, SENSOR_psi_dot,
                                    SENSOR_phi,     SENSOR_theta,     SENSOR_psi};
/* the channel faults (sensor.channel_faults), per channel in output order */
static const size_t BIAS_STEP_VR[6] = {
    SENSOR_bias_step_accel_x,      SENSOR_bias_step_accel_y,        SENSOR_bias_step_accel_z,
    SENSOR_bias_step_gyro_phi_dot, SENSOR_bias_step_gyro_theta_dot, SENSOR_bias_step_gyro_psi_dot};
static const size_t STUCK_VR[6] = {SENSOR_stuck_accel_x,        SENSOR_stuck_accel_y,
                                   SENSOR_stuck_accel_z,        SENSOR_stuck_gyro_phi_dot,
                                   SENSOR_stuck_gyro_theta_dot, SENSOR_stuck_gyro_psi_dot};
static const size_t STUCK_VALUE_VR[6] = {
    SENSOR_stuck_value_accel_x,        SENSOR_stuck_value_accel_y,
    SENSOR_stuck_value_accel_z,        SENSOR_stuck_value_gyro_phi_dot,
    SENSOR_stuck_value_gyro_theta_dot, SENSOR_stuck_value_gyro_psi_dot};
static const size_t DROPOUT_VR[6] = {SENSOR_dropout_accel_x,        SENSOR_dropout_accel_y,
                                     SENSOR_dropout_accel_z,        SENSOR_dropout_gyro_phi_dot,
                                     SENSOR_dropout_gyro_theta_dot, SENSOR_dropout_gyro_psi_dot};

typedef struct sensor_extra {
    qs_noise rng[6];     /* one generator per channel */
    int64_t next_sample; /* base.Model._next_sample */
} sensor_extra;

typedef struct ctx {
    const double *v;
    const double *d;
    const double *u;
} ctx;

#define P(name) (v[SENSOR_##name])
#define ON(name) (v[SENSOR_##name] != 0.0)

/* sensor.world_to_body: variant W-1 (closed-loop model), W-2 (biased Sensors model) or W-3
 * (vectorized IMU) of a world vector a */
static void world_to_body(int rotation, double phi, double theta, double psi, const double *a,
                          double *r)
{
    if (phi == 0.0 && theta == 0.0 && psi == 0.0) {
        r[0] = a[0];
        r[1] = a[1];
        r[2] = a[2];
        return;
    }
    if (rotation == 1) { /* frames.world_to_body_zyx, term for term */
        const double sf = sin(phi), cf = cos(phi);
        const double st = sin(theta), ct = cos(theta);
        const double sp = sin(psi), cp = cos(psi);
        const double a0 = a[0], a1 = a[1], a2 = a[2];
        r[0] = cp * ct * a0 + sp * ct * a1 - st * a2;
        r[1] = (-sp * cf + cp * st * sf) * a0 + (cp * cf + st * sp * sf) * a1 + ct * sf * a2;
        r[2] = (sp * sf + cp * st * cf) * a0 + (-cp * sf + st * sp * cf) * a1 + ct * cf * a2;
        return;
    }
    {
        /* M = (Rx(phi) Ry(theta)) Rz(psi) as sensor._rx_ry_rz sums it; W-2: M^T a, W-3: M a */
        const double c1 = cos(phi), s1 = sin(phi);
        const double c2 = cos(theta), s2 = sin(theta);
        const double c3 = cos(psi), s3 = sin(psi);
        const double X[3][3] = {{1.0, 0.0, 0.0}, {0.0, c1, -s1}, {0.0, s1, c1}};
        const double Y[3][3] = {{c2, 0.0, s2}, {0.0, 1.0, 0.0}, {-s2, 0.0, c2}};
        const double Z[3][3] = {{c3, -s3, 0.0}, {s3, c3, 0.0}, {0.0, 0.0, 1.0}};
        double XY[3][3], M[3][3];
        int i, j;
        for (i = 0; i < 3; ++i)
            for (j = 0; j < 3; ++j)
                XY[i][j] = X[i][0] * Y[0][j] + X[i][1] * Y[1][j] + X[i][2] * Y[2][j];
        for (i = 0; i < 3; ++i)
            for (j = 0; j < 3; ++j)
                M[i][j] = XY[i][0] * Z[0][j] + XY[i][1] * Z[1][j] + XY[i][2] * Z[2][j];
        for (i = 0; i < 3; ++i) {
            if (rotation == 2)
                r[i] = M[0][i] * a[0] + M[1][i] * a[1] + M[2][i] * a[2];
            else
                r[i] = M[i][0] * a[0] + M[i][1] * a[1] + M[i][2] * a[2];
        }
    }
}

/* Sensor._channels: the six channels and the rotation's angles */
static void channels(const double *v, const double *x, const double *noise, const double *u,
                     double *ch, double *angles)
{
    double r[6];
    if (ON(angles_from_plant)) {
        angles[0] = u[6];
        angles[1] = u[7];
        angles[2] = u[8];
    } else {
        angles[0] = x[S_PHI];
        angles[1] = x[S_TH];
        angles[2] = x[S_PSI];
    }
    if (ON(lag)) {
        for (int j = 0; j < 6; ++j)
            r[j] = x[S_LAX + j];
    } else {
        world_to_body((int)P(rotation), angles[0], angles[1], angles[2], u, r);
        r[3] = u[3];
        r[4] = u[4];
        r[5] = u[5];
    }
    {
        const double ab = P(Accel_bias), gb = P(Gyro_bias);
        for (int j = 0; j < 3; ++j)
            ch[j] = ab + noise[j] + r[j];
        for (int j = 3; j < 6; ++j)
            ch[j] = gb + noise[j] + r[j];
    }
    if (ON(subtract)) {
        ch[0] -= P(X_dot_dot_bias);
        ch[1] -= P(Y_dot_dot_bias);
        ch[2] -= P(Z_dot_dot_bias);
        ch[2] = ON(fix_gravity) ? ch[2] + P(Grav_bias) : ch[2] - P(Grav_bias);
        ch[3] -= P(Phi_dot_bias);
        ch[4] -= P(Theta_dot_bias);
        ch[5] -= P(Psi_dot_bias);
    }
    /* faults (tunable parameters, read each time): untouched when none is set */
    {
        int any = 0;
        for (int j = 0; j < 6; ++j)
            if (v[BIAS_STEP_VR[j]] != 0.0 || v[STUCK_VR[j]] != 0.0 || v[DROPOUT_VR[j]] != 0.0)
                any = 1;
        if (any) {
            for (int j = 0; j < 6; ++j) {
                double value = ch[j] + v[BIAS_STEP_VR[j]];
                if (v[STUCK_VR[j]] != 0.0)
                    value = v[STUCK_VALUE_VR[j]];
                if (v[DROPOUT_VR[j]] != 0.0)
                    value = 0.0;
                ch[j] = value;
            }
        }
    }
}

/* Sensor._cf_rates: the complementary filter's derivatives (the thesis's complementary-filter
 * attitude estimate) */
static void cf_rates(const double *v, const double *x, const double *ch, const double *angles,
                     double *dphi, double *dth)
{
    double vx = ch[0], vy = ch[1], vz = ch[2];
    const double T = P(cf_T);
    double phi_acc, th_acc;
    if (ON(cf_specific_force)) {
        const double gw[3] = {0.0, 0.0, P(g)};
        double gb[3];
        world_to_body((int)P(rotation), angles[0], angles[1], angles[2], gw, gb);
        vx = gb[0] - vx;
        vy = gb[1] - vy;
        vz = gb[2] - vz;
    }
    phi_acc = atan2(vy, vz);
    th_acc = atan2(-vx, vz);
    *dphi = (phi_acc + T * ch[3] - x[S_CFPHI]) / T;
    *dth = (th_acc + T * ch[4] - x[S_CFTH]) / T;
}

static void derivatives(void *vc, double t, const double *x, double *dx)
{
    const ctx *c = (const ctx *)vc;
    const double *v = c->v, *u = c->u;
    double ch[6], angles[3];
    (void)t;
    channels(v, x, c->d + D_CUR, u, ch, angles);
    dx[S_PHI] = u[3];
    dx[S_TH] = u[4];
    dx[S_PSI] = u[5];
    if (ON(lag)) {
        const double k = P(lag_pole);
        double a_b[3];
        world_to_body((int)P(rotation), angles[0], angles[1], angles[2], u, a_b);
        dx[S_LAX] = k * (a_b[0] - x[S_LAX]);
        dx[S_LAY] = k * (a_b[1] - x[S_LAY]);
        dx[S_LAZ] = k * (a_b[2] - x[S_LAZ]);
        dx[S_LGP] = k * (u[3] - x[S_LGP]);
        dx[S_LGT] = k * (u[4] - x[S_LGT]);
        dx[S_LGS] = k * (u[5] - x[S_LGS]);
    } else {
        for (int j = S_LAX; j <= S_LGS; ++j)
            dx[j] = 0.0;
    }
    cf_rates(v, x, ch, angles, &dx[S_CFPHI], &dx[S_CFTH]);
    dx[S_VX] = ch[0];
    dx[S_X] = x[S_VX];
    dx[S_VY] = ch[1];
    dx[S_Y] = x[S_VY];
}

static void constrain(void *vc, double *x)
{
    (void)vc;
    x[S_PHI] = qs_wrap(x[S_PHI]);
    x[S_TH] = qs_wrap(x[S_TH]);
}

/* Sensor._draw: one N(0, noise_variance) sample per channel */
static void draw(const double *v, sensor_extra *ex, double *out)
{
    const double sigma = sqrt(P(noise_variance));
    for (int j = 0; j < 6; ++j)
        out[j] = sigma * qs_noise_normal(&ex->rng[j]);
}

static void inputs_of(const double *v, double *u)
{
    for (int j = 0; j < NU; ++j)
        u[j] = v[INPUT_VR[j]];
}

static void outputs(double *v, void *extra, double t)
{
    const double *x = v + X0, *d = v + D0;
    const double *noise = d + D_CUR;
    double u[NU], ch[6], angles[3];
    (void)extra;
    inputs_of(v, u);
    if (ON(noise)) {
        const double Ts = P(noise_period);
        if (t >= (d[D_K] + 1.0) * Ts - SENSOR_SAMPLE_TOL * Ts)
            noise = d + D_NEXT;
    }
    channels(v, x, noise, u, ch, angles);
    v[SENSOR_accel_x] = ch[0];
    v[SENSOR_accel_y] = ch[1];
    v[SENSOR_accel_z] = ch[2];
    v[SENSOR_gyro_phi_dot] = ch[3];
    v[SENSOR_gyro_theta_dot] = ch[4];
    v[SENSOR_gyro_psi_dot] = ch[5];
    v[SENSOR_z_ddot_ned] = ON(z_pass_through) ? u[2] : ch[2];
    v[SENSOR_phi_cf] = x[S_CFPHI];
    v[SENSOR_theta_cf] = x[S_CFTH];
    v[SENSOR_x_sensor] = x[S_X];
    v[SENSOR_y_sensor] = x[S_Y];
}

/* units.check_params, then Sensor.validate_params */
static int check_params(const double *v, char *msg, size_t len)
{
    if (qs_check_params(&SENSOR_PARAMS, v, msg, len))
        return 1;
    if (P(seed) < 0.0) {
        char seed[32];
        snprintf(seed, sizeof seed, "%lld", (long long)P(seed));
        snprintf(msg, len, SENSOR_REFUSE_SEED, seed);
        return 1;
    }
    return 0;
}

static int initialize(double *v, void *extra, double t0, char *msg, size_t len)
{
    sensor_extra *ex = (sensor_extra *)extra;
    double *d = v + D0;
    if (check_params(v, msg, len))
        return 1;
    memset(ex, 0, sizeof *ex);
    for (int j = 0; j < 6; ++j)
        qs_noise_seed(&ex->rng[j], (uint64_t)SENSOR_CHANNEL_SEEDS[j] + (uint64_t)P(seed));
    ex->next_sample = ON(noise) ? qs_first_sample(t0, P(noise_period)) : 0;
    for (int j = 0; j < NX; ++j)
        v[X0 + j] = 0.0;
    for (int j = 0; j < ND; ++j)
        d[j] = 0.0;
    d[D_K] = (double)(ex->next_sample - 1);
    if (ON(noise))
        draw(v, ex, d + D_NEXT);
    outputs(v, extra, t0);
    return 0;
}

static double substep(const double *v)
{
    if (ON(lag)) {
        const double s = SENSOR_LAG_STEP_PRODUCT / P(lag_pole);
        return SENSOR_MAX_SUBSTEP < s ? SENSOR_MAX_SUBSTEP : s; /* min(max_substep, 0.2/lag_pole) */
    }
    return SENSOR_MAX_SUBSTEP;
}

static void integrate(ctx *c, double t, double *x, double span)
{
    const int64_t n = qs_substeps(span, substep(c->v));
    qs_rk4_substeps(derivatives, constrain, c, t, x, NX, n, span / (double)n);
}

/* base.Model.step; the noise samples are the sampled part (Sensor.update) */
static int step(double *v, void *extra, double t, double h, char *msg, size_t len)
{
    sensor_extra *ex = (sensor_extra *)extra;
    const double t_end = t + h;
    double x[NX], d[ND], u[NU];
    ctx c;
    memcpy(x, v + X0, sizeof x);
    memcpy(d, v + D0, sizeof d);
    inputs_of(v, u);
    c.v = v;
    c.d = d;
    c.u = u;
    if (!ON(noise)) {
        integrate(&c, t, x, t_end - t);
    } else {
        const double Ts = P(noise_period);
        const double tol = SENSOR_SAMPLE_TOL * Ts;
        double start = t;
        int64_t k = ex->next_sample;
        for (;;) {
            const double ts = (double)k * Ts;
            if (ts > t_end - tol)
                break;
            if (ts > start + tol) {
                integrate(&c, start, x, ts - start);
                start = ts;
            }
            memcpy(d + D_CUR, d + D_NEXT, 6 * sizeof(double));
            draw(v, ex, d + D_NEXT);
            d[D_K] += 1.0;
            ++k;
        }
        if (t_end > start + 1e-12)
            integrate(&c, start, x, t_end - start);
        ex->next_sample = k;
    }
    memcpy(v + X0, x, sizeof x);
    memcpy(v + D0, d, sizeof d);
    outputs(v, extra, t_end);
    return qs_check_results(v, SENSOR_accel_x, SENSOR_y_sensor, SENSOR_NAMES, t_end, msg, len) ||
           qs_check_results(v, X0, X0 + NX - 1, SENSOR_NAMES, t_end, msg, len);
}

/* Model.step_refusal: the RK4 sub-steps and, with the noise on, its samples */
static int check_step(const double *v, double h, char *msg, size_t len)
{
    const double period = ON(noise) ? qs_pymin(substep(v), P(noise_period)) : substep(v);
    return qs_check_inner(h, period, SENSOR_MAX_INNER_STEPS, SENSOR_REFUSE_STEP, msg, len);
}

const qs_model QS_MODEL_SENSOR = {"Sensor", SENSOR_N_VARS, sizeof(sensor_extra), initialize, step,
                                  outputs,  check_step};
