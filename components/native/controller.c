/* controller.c: the C twin of components/controller.py (the flight controller: PI-D loops with
 * tilt compensation and mixer inversion, thesis sections 3.7, 4.9, 4.10), same modes,
 * switches and quirks, the same floating-point operations in the same order (bit-equal:
 * tests/native/test_twins_motor_sensor_controller.py). See the Python module's docstring for
 * the equations. */
#include "qs_model.h"
#include "qs_twin.h"
#include "controller_data.h"

#include <string.h>

#ifdef __clang__
#pragma STDC FP_CONTRACT OFF
#endif

/* continuous states, discrete states and inputs, in the Python model's order */
enum { S_PHI, S_TH, S_VZ, S_Z, S_IZ, S_IPHI, S_ITH, S_IPSI, NX };
enum {
    D_K,
    D_PHI_NEXT,
    D_PHI_K,
    D_PHI_KM1,
    D_TH_NEXT,
    D_TH_K,
    D_TH_KM1,
    D_EPHI,
    D_ETH,
    D_EPSI,
    D_EPSI_KM1,
    D_UPHI,
    D_UTH,
    D_UPSI,
    ND
};
enum {
    U_ZDD,
    U_PHID,
    U_THD,
    U_PSID,
    U_PHIM,
    U_THM,
    U_ZREF,
    U_PHIREF,
    U_THREF,
    U_PSIDREF,
    U_THR,
    U_SR,
    U_SP,
    U_SY,
    NU
};

#define X0 CONTROLLER_state_phi_s
#define D0 CONTROLLER_last_sample
#if CONTROLLER_state_int_psi != CONTROLLER_state_phi_s + 7 ||                                      \
    CONTROLLER_u_psi_k != CONTROLLER_last_sample + 13
#error "controller_vr.h: the states are not in the model's order"
#endif

static const size_t INPUT_VR[NU] = {
    CONTROLLER_z_ddot_meas,  CONTROLLER_phi_dot_meas, CONTROLLER_theta_dot_meas,
    CONTROLLER_psi_dot_meas, CONTROLLER_phi_meas,     CONTROLLER_theta_meas,
    CONTROLLER_z_ref,        CONTROLLER_phi_ref,      CONTROLLER_theta_ref,
    CONTROLLER_psi_dot_ref,  CONTROLLER_throttle,     CONTROLLER_stick_roll,
    CONTROLLER_stick_pitch,  CONTROLLER_stick_yaw};

typedef struct controller_extra {
    int64_t next_sample;      /* base.Model._next_sample */
    double four_b, k_pq, k_y; /* mixer.mixer_constants (b, d, l are fixed parameters) */
} controller_extra;

/* what the derivative function needs: the parameters, d and u held over a span */
typedef struct ctx {
    const double *v;
    const double *d;
    const double *u;
} ctx;

static double sat(double x, double lo, double hi) { return x < lo ? lo : (x > hi ? hi : x); }

static double signed_sqrt(double x) { return x >= 0.0 ? sqrt(x) : -sqrt(-x); }

static double yaw_error(const double *v, const double *u)
{
    if ((int)v[CONTROLLER_mode] == CONTROLLER_STICK) {
        if (v[CONTROLLER_rw_corrected] != 0.0)
            return CONTROLLER_STICK_YAW_RATE * sat(u[U_SY], -1.0, 1.0) - u[U_PSID];
        return u[U_SY] - CONTROLLER_STICK_YAW_RATE * sat(u[U_PSID], -1.0, 1.0);
    }
    return u[U_PSIDREF] - u[U_PSID];
}

static void angle_refs(const double *v, const double *u, double *phi_ref, double *th_ref)
{
    if ((int)v[CONTROLLER_mode] == CONTROLLER_STICK) {
        *phi_ref = CONTROLLER_STICK_ANGLE * sat(u[U_SR], -1.0, 1.0);
        *th_ref = CONTROLLER_STICK_ANGLE * sat(u[U_SP], -1.0, 1.0);
    } else {
        *phi_ref = u[U_PHIREF];
        *th_ref = u[U_THREF];
    }
}

static void attitude(const double *v, const double *x, const double *u, double *phi, double *th)
{
    if (v[CONTROLLER_use_cf_attitude] != 0.0) {
        *phi = u[U_PHIM];
        *th = u[U_THM];
    } else {
        *phi = x[S_PHI];
        *th = x[S_TH];
    }
}

static double pid_increment(double u_prev, double s_k, double s_km1, double s_km2, double e_k,
                            double e_km1, double Kp, double Ki, double Kd, double Ts)
{
    return (u_prev + (Kd / Ts) * (s_k - 2.0 * s_km1 + s_km2) + Kp * (e_k - e_km1) + Ki * Ts * e_k);
}

/* Controller._discrete_sample: out = phi_k, th_k, e_phi, e_th, e_psi, u_phi, u_th, u_psi */
static void discrete_sample(const double *v, const double *d, const double *u, double *out)
{
    const double Ts = v[CONTROLLER_Ts];
    double phi_k, th_k, phi_ref, th_ref;
    if (v[CONTROLLER_use_cf_attitude] != 0.0) {
        phi_k = u[U_PHIM];
        th_k = u[U_THM];
    } else {
        phi_k = d[D_PHI_NEXT];
        th_k = d[D_TH_NEXT];
    }
    angle_refs(v, u, &phi_ref, &th_ref);
    {
        const double e_phi = phi_ref - phi_k;
        const double e_th = th_ref - th_k;
        const double e_psi = yaw_error(v, u);
        out[0] = phi_k;
        out[1] = th_k;
        out[2] = e_phi;
        out[3] = e_th;
        out[4] = e_psi;
        out[5] =
            pid_increment(d[D_UPHI], -phi_k, -d[D_PHI_K], -d[D_PHI_KM1], e_phi, d[D_EPHI],
                          v[CONTROLLER_Kp_phi], v[CONTROLLER_Ki_phi], v[CONTROLLER_Kd_phi], Ts);
        out[6] = pid_increment(d[D_UTH], -th_k, -d[D_TH_K], -d[D_TH_KM1], e_th, d[D_ETH],
                               v[CONTROLLER_Kp_theta], v[CONTROLLER_Ki_theta],
                               v[CONTROLLER_Kd_theta], Ts);
        out[7] =
            pid_increment(d[D_UPSI], e_psi, d[D_EPSI], d[D_EPSI_KM1], e_psi, d[D_EPSI],
                          v[CONTROLLER_Kp_psi], v[CONTROLLER_Ki_psi], v[CONTROLLER_Kd_psi], Ts);
    }
}

static int pending(const double *v, const double *d, double t)
{
    const double Ts = v[CONTROLLER_Ts];
    return t >= (d[D_K] + 1.0) * Ts - CONTROLLER_SAMPLE_TOL * Ts;
}

static void derivatives(void *vc, double t, const double *x, double *dx)
{
    const ctx *c = (const ctx *)vc;
    const double *v = c->v, *u = c->u;
    const double vz = x[S_VZ], z = x[S_Z];
    const double z_rate = (z >= 0.0 && vz > 0.0) ? 0.0 : vz;
    (void)t;
    dx[S_PHI] = u[U_PHID];
    dx[S_TH] = u[U_THD];
    dx[S_VZ] = u[U_ZDD];
    dx[S_Z] = z_rate;
    dx[S_IZ] = u[U_ZREF] - z;
    if ((int)v[CONTROLLER_mode] == CONTROLLER_DISCRETE) {
        dx[S_IPHI] = 0.0;
        dx[S_ITH] = 0.0;
        dx[S_IPSI] = 0.0;
    } else {
        double phi_a, th_a, phi_ref, th_ref;
        attitude(v, x, u, &phi_a, &th_a);
        angle_refs(v, u, &phi_ref, &th_ref);
        dx[S_IPHI] = phi_ref - phi_a;
        dx[S_ITH] = th_ref - th_a;
        dx[S_IPSI] = yaw_error(v, u);
    }
}

static void constrain(void *vc, double *x)
{
    (void)vc;
    x[S_PHI] = qs_wrap(x[S_PHI]);
    x[S_TH] = qs_wrap(x[S_TH]);
    if (x[S_Z] > 0.0)
        x[S_Z] = 0.0;
}

/* Controller.update: commit sample k = last_sample + 1 */
static void update(const double *v, double *d, const double *u)
{
    double e_psi;
    if ((int)v[CONTROLLER_mode] == CONTROLLER_DISCRETE) {
        double s[8];
        const double Ts = v[CONTROLLER_Ts];
        discrete_sample(v, d, u, s);
        d[D_PHI_KM1] = d[D_PHI_K];
        d[D_PHI_K] = s[0];
        d[D_TH_KM1] = d[D_TH_K];
        d[D_TH_K] = s[1];
        d[D_PHI_NEXT] = s[0] + Ts * u[U_PHID];
        d[D_TH_NEXT] = s[1] + Ts * u[U_THD];
        d[D_EPHI] = s[2];
        d[D_ETH] = s[3];
        d[D_UPHI] = s[5];
        d[D_UTH] = s[6];
        d[D_UPSI] = s[7];
        e_psi = s[4];
    } else {
        e_psi = yaw_error(v, u);
    }
    d[D_EPSI_KM1] = d[D_EPSI];
    d[D_EPSI] = e_psi;
    d[D_K] += 1.0;
}

static void inputs_of(const double *v, double *u)
{
    for (int j = 0; j < NU; ++j)
        u[j] = v[INPUT_VR[j]];
}

static void outputs(double *v, void *extra, double t)
{
    const controller_extra *ex = (const controller_extra *)extra;
    const double *x = v + X0, *d = v + D0;
    const int mode = (int)v[CONTROLLER_mode];
    const double four_b = ex->four_b;
    double u[NU], phi_a, th_a, u_phi, u_th, u_psi, T, thrust_cmd, P, Q, Y;
    inputs_of(v, u);
    if (mode == CONTROLLER_DISCRETE) {
        if (pending(v, d, t)) {
            double s[8];
            discrete_sample(v, d, u, s);
            phi_a = s[0];
            th_a = s[1];
            u_phi = s[5];
            u_th = s[6];
            u_psi = s[7];
        } else {
            phi_a = d[D_PHI_K];
            th_a = d[D_TH_K];
            u_phi = d[D_UPHI];
            u_th = d[D_UTH];
            u_psi = d[D_UPSI];
        }
    } else {
        double phi_ref, th_ref;
        attitude(v, x, u, &phi_a, &th_a);
        angle_refs(v, u, &phi_ref, &th_ref);
        u_phi = (v[CONTROLLER_Kp_phi] * (phi_ref - phi_a) + v[CONTROLLER_Ki_phi] * x[S_IPHI] -
                 v[CONTROLLER_Kd_phi] * u[U_PHID]);
        u_th = (v[CONTROLLER_Kp_theta] * (th_ref - th_a) + v[CONTROLLER_Ki_theta] * x[S_ITH] -
                v[CONTROLLER_Kd_theta] * u[U_THD]);
        u_psi = v[CONTROLLER_Kp_psi] * yaw_error(v, u) + v[CONTROLLER_Ki_psi] * x[S_IPSI];
        if (v[CONTROLLER_Kd_psi] != 0.0)
            u_psi += v[CONTROLLER_Kd_psi] * (d[D_EPSI] - d[D_EPSI_KM1]) / v[CONTROLLER_Ts];
    }
    if (mode == CONTROLLER_STICK) {
        const double thrust = CONTROLLER_THROTTLE_FULL_THRUST * sat(u[U_THR], 0.0, 1.0);
        if (v[CONTROLLER_rw_corrected] != 0.0)
            T = thrust / four_b;
        else
            T = thrust / (-four_b); /* as wired in the thesis's real-world controller model:
                                       negative for any throttle > 0 */
        thrust_cmd = -four_b * T;
    } else {
        const double u_z = (v[CONTROLLER_Kp_z] * (u[U_ZREF] - x[S_Z]) +
                            v[CONTROLLER_Ki_z] * x[S_IZ] - v[CONTROLLER_Kd_z] * x[S_VZ]);
        const double u_z_c = u_z / (cos(phi_a) * cos(th_a));
        thrust_cmd = u_z_c < 0.0 ? u_z_c : 0.0;
        T = thrust_cmd / (-four_b);
    }
    P = u_phi / ex->k_pq;
    Q = u_th / ex->k_pq;
    Y = u_psi / ex->k_y;
    v[CONTROLLER_omega_cmd_1] = signed_sqrt(T + P + Q + Y);
    v[CONTROLLER_omega_cmd_2] = signed_sqrt(T - P + Q - Y);
    v[CONTROLLER_omega_cmd_3] = signed_sqrt(T - P - Q + Y);
    v[CONTROLLER_omega_cmd_4] = signed_sqrt(T + P - Q - Y);
    v[CONTROLLER_thrust_cmd] = thrust_cmd;
}

/* units.check_params, then Controller.validate_params */
static int check_params(const double *v, char *msg, size_t len)
{
    if (qs_check_params(&CONTROLLER_PARAMS, v, msg, len))
        return 1;
    if (v[CONTROLLER_Ts] > CONTROLLER_TS_MAX) {
        char ts[64];
        qs_format_double(ts, sizeof ts, v[CONTROLLER_Ts]);
        snprintf(msg, len, CONTROLLER_REFUSE_TS, ts);
        return 1;
    }
    return 0;
}

static int initialize(double *v, void *extra, double t0, char *msg, size_t len)
{
    controller_extra *ex = (controller_extra *)extra;
    const double sin45 = sin(QS_PI / 4.0); /* mixer.SIN_45 */
    if (check_params(v, msg, len))
        return 1;
    memset(ex, 0, sizeof *ex);
    ex->four_b = 4.0 * v[CONTROLLER_b];
    ex->k_pq = 4.0 * v[CONTROLLER_b] * sin45 * v[CONTROLLER_l];
    ex->k_y = 4.0 * v[CONTROLLER_d];
    ex->next_sample = qs_first_sample(t0, v[CONTROLLER_Ts]);
    for (int j = 0; j < NX; ++j)
        v[X0 + j] = 0.0;
    for (int j = 0; j < ND; ++j)
        v[D0 + j] = 0.0;
    v[D0 + D_K] = (double)(ex->next_sample - 1);
    outputs(v, extra, t0);
    return 0;
}

/* base.Model.step: sample instants k*Ts within [t, t + h), update before integrating on */
static int step(double *v, void *extra, double t, double h, char *msg, size_t len)
{
    controller_extra *ex = (controller_extra *)extra;
    const double Ts = v[CONTROLLER_Ts];
    const double t_end = t + h;
    const double tol = CONTROLLER_SAMPLE_TOL * Ts;
    double x[NX], d[ND], u[NU];
    double start = t;
    int64_t k = ex->next_sample;
    ctx c;
    memcpy(x, v + X0, sizeof x);
    memcpy(d, v + D0, sizeof d);
    inputs_of(v, u);
    c.v = v;
    c.d = d;
    c.u = u;
    for (;;) {
        const double ts = (double)k * Ts;
        if (ts > t_end - tol)
            break;
        if (ts > start + tol) {
            const double span = ts - start;
            const int64_t n = qs_substeps(span, 1e-3);
            qs_rk4_substeps(derivatives, constrain, &c, start, x, NX, n, span / (double)n);
            start = ts;
        }
        update(v, d, u);
        ++k;
    }
    if (t_end > start + 1e-12) {
        const double span = t_end - start;
        const int64_t n = qs_substeps(span, 1e-3);
        qs_rk4_substeps(derivatives, constrain, &c, start, x, NX, n, span / (double)n);
    }
    ex->next_sample = k;
    memcpy(v + X0, x, sizeof x);
    memcpy(v + D0, d, sizeof d);
    outputs(v, extra, t_end);
    return qs_check_results(v, CONTROLLER_omega_cmd_1, CONTROLLER_thrust_cmd, CONTROLLER_NAMES,
                            t_end, msg, len) ||
           qs_check_results(v, X0, X0 + NX - 1, CONTROLLER_NAMES, t_end, msg, len);
}

/* Model.step_refusal: the RK4 sub-steps and the samples of period Ts */
static int check_step(const double *v, double h, char *msg, size_t len)
{
    const double period = qs_pymin(CONTROLLER_MAX_SUBSTEP, v[CONTROLLER_Ts]);
    return qs_check_inner(h, period, CONTROLLER_MAX_INNER_STEPS, CONTROLLER_REFUSE_STEP, msg, len);
}

const qs_model QS_MODEL_CONTROLLER = {
    "Controller", CONTROLLER_N_VARS, sizeof(controller_extra), initialize, step,
    outputs,      check_step};
