/* plant.c: C twin of quadsim.components.plant, the quadcopter rigid-body plant (N. Ferry, RIT
 * MSc thesis 2017: rotor mixer, translational and rotational dynamics, 12 integrators).
 * C99, libm only; the qs_model contract of qs_model.h.
 *
 * The same arithmetic as components/plant.py and components/mixer.py, operation for operation
 * and in the same order, so that with the same inputs the states and outputs are bit-equal:
 *
 * Mixer (mixer.mix): speeds saturated at 0, s_i = w_i*w_i, Wr = w1 - w2 + w3 - w4;
 *   'x' (configuration 0, OC-A): U1 = b*(s1 + s2 + s3 + s4), U2 = b*sin(pi/4)*(s1 - s2 - s3 + s4),
 *       U3 = b*sin(pi/4)*(s1 + s2 - s3 - s4), U4 = d*(s1 - s2 + s3 - s4);
 *   '+' (configuration 1, thesis 2.4-2.7): U1 = b*sum, U2 = b*(s4 - s2), U3 = b*(s1 - s3),
 *       U4 = d*(-s1 + s2 - s3 + s4);
 *   z_up (Model_with_Battery_X): U2 and U3 with the opposite sign (OC-C).
 * Translation, NED (T-A): X'' = a*(sf*sp - cf*cp*st) - (Ax/m)*(X' - W_x),
 *   Y'' = a*(sf*cp + cf*sp*st) - (Ay/m)*(Y' - W_y), Z'' = g - a*ct*cf - (Ay/m)*(Z' - W_z)
 *   (Az/m with drag_z_uses_Az), a = U1/m, W = (wind_x, wind_y, wind_z) the air's velocity over
 *   the ground (the drag acts on the air-relative velocity; 0 by default, and v - 0.0 is v);
 *   z_up (T-C): X'' = a*(sf*sp + cf*cp*st), Y'' = a*(-sf*cp + cf*sp*st), Z'' = -g + a*ct*cf,
 *   no drag (so no wind).
 * Rotation: phi'' = (theta'*psi'*(Iyy - Izz) + s*Jr*theta'*Wr + l*U2)/Ixx,
 *   theta'' = (phi'*psi'*(Izz - Ixx) - s*Jr*phi'*Wr + l*U3)/Iyy,
 *   psi'' = (phi'*theta'*(Ixx - Iyy) + U4)/Izz, s = +1 as wired, -1 with gyro_textbook.
 * Limits: Z <= 0 (NED; Z >= 0 with z_up): on the ground with Z' pushing outward, Z' is not
 *   integrated; limit_z_dot also stops the Z' windup there and zeroes an impact velocity.
 *   phi and theta wrapped to [-pi, pi) after every RK4 sub-step, psi with wrap_psi.
 * Stepping (Model.integrate): ceil((t+h - t)/1 ms) equal classical RK4 sub-steps.
 * Accelerations out (accel_output): 0 = step average (v(t+h) - v(t))/h, kept in the discrete
 *   states accel_avg_* with accel_avg_valid = 1 (and 0 at t0: the vehicle rests before);
 *   1 = the right-hand side at the current state and inputs (direct feedthrough).
 */
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "qs_base.h"
#include "qs_model.h"
#include "plant_data.h"

#ifdef __clang__
#pragma STDC FP_CONTRACT OFF
#endif

enum { IX, IY, IZ, IXD, IYD, IZD, IPHI, ITH, IPSI, IPHID, ITHD, IPSID };

/* the 12 states are consecutive variables, in the order of Plant.state_names */
typedef char plant_states_consecutive[(PLANT_state_psi_dot == PLANT_state_x + 11) ? 1 : -1];

/* Plant._constants: parameter-derived constants, the very subexpressions of the equations */
typedef struct plant_extra {
    double m, g, ax_m, ay_m, az_m, jr, l, Iyy_Izz, Izz_Ixx, Ixx_Iyy, Ixx, Iyy, Izz, b, d, sin45;
    int z_up, limit_z_dot, wrap_psi, configuration, accel_output;
} plant_extra;

typedef struct plant_ctx {
    const plant_extra *c;
    double U[5]; /* U1, U2, U3, U4, Wr of the held inputs */
    double W[3]; /* the held wind inputs */
} plant_ctx;

/* mixer.mix (and flip_roll_pitch with z_up) */
static void mixer(const plant_extra *c, const double *v, double *U)
{
    double w1 = v[PLANT_omega_1], w2 = v[PLANT_omega_2], w3 = v[PLANT_omega_3];
    double w4 = v[PLANT_omega_4];
    double s1, s2, s3, s4, wr;
    if (w1 < 0.0)
        w1 = 0.0;
    if (w2 < 0.0)
        w2 = 0.0;
    if (w3 < 0.0)
        w3 = 0.0;
    if (w4 < 0.0)
        w4 = 0.0;
    s1 = w1 * w1;
    s2 = w2 * w2;
    s3 = w3 * w3;
    s4 = w4 * w4;
    wr = w1 - w2 + w3 - w4;
    if (c->configuration == PLANT_CONFIG_X) {
        double bs = c->b * c->sin45;
        U[0] = c->b * (s1 + s2 + s3 + s4);
        U[1] = bs * (s1 - s2 - s3 + s4);
        U[2] = bs * (s1 + s2 - s3 - s4);
        U[3] = c->d * (s1 - s2 + s3 - s4);
    } else {
        U[0] = c->b * (s1 + s2 + s3 + s4);
        U[1] = c->b * (s4 - s2);
        U[2] = c->b * (s1 - s3);
        U[3] = c->d * (-s1 + s2 - s3 + s4);
    }
    U[4] = wr;
    if (c->z_up) {
        U[1] = -U[1];
        U[2] = -U[2];
    }
}

/* Plant._rates: the whole right-hand side */
static void rates(const plant_extra *c, const double *U, const double *W, const double *x,
                  double *dx)
{
    const double U1 = U[0], U2 = U[1], U3 = U[2], U4 = U[3], Wr = U[4];
    const double xd = x[IXD], yd = x[IYD], zd = x[IZD];
    const double phi = x[IPHI], th = x[ITH], psi = x[IPSI];
    const double phid = x[IPHID], thd = x[ITHD], psid = x[IPSID];
    const double sf = sin(phi), cf = cos(phi);
    const double st = sin(th), ct = cos(th);
    const double sp = sin(psi), cp = cos(psi);
    const double a = U1 / c->m;
    const double z = x[IZ];
    double xdd, ydd, zdd, outward, z_rate;
    int on_ground;
    if (c->z_up) {
        xdd = a * (sf * sp + cf * cp * st);
        ydd = a * (-sf * cp + cf * sp * st);
        zdd = -c->g + a * ct * cf;
        on_ground = z <= PLANT_GROUND;
        outward = -1.0;
    } else {
        xdd = a * (sf * sp - cf * cp * st) - c->ax_m * (xd - W[0]);
        ydd = a * (sf * cp + cf * sp * st) - c->ay_m * (yd - W[1]);
        zdd = c->g - a * ct * cf - c->az_m * (zd - W[2]);
        on_ground = z >= PLANT_GROUND;
        outward = 1.0;
    }
    z_rate = (on_ground && zd * outward > 0.0) ? 0.0 : zd;
    if (c->limit_z_dot && on_ground && zdd * outward > 0.0 && zd * outward >= 0.0)
        zdd = 0.0;
    dx[IX] = xd;
    dx[IY] = yd;
    dx[IZ] = z_rate;
    dx[IXD] = xdd;
    dx[IYD] = ydd;
    dx[IZD] = zdd;
    dx[IPHI] = phid;
    dx[ITH] = thd;
    dx[IPSI] = psid;
    dx[IPHID] = (thd * psid * c->Iyy_Izz + c->jr * thd * Wr + c->l * U2) / c->Ixx;
    dx[ITHD] = (phid * psid * c->Izz_Ixx - c->jr * phid * Wr + c->l * U3) / c->Iyy;
    dx[IPSID] = (phid * thd * c->Ixx_Iyy + U4) / c->Izz;
}

static void plant_deriv(void *ctx, double t, const double *x, double *dx)
{
    const plant_ctx *pc = (const plant_ctx *)ctx;
    (void)t;
    rates(pc->c, pc->U, pc->W, x, dx);
}

/* Plant.constrain: ground limit on Z, wrapping of phi, theta (and psi with wrap_psi) */
static void plant_constrain(void *ctx, double *x)
{
    const plant_extra *c = ((const plant_ctx *)ctx)->c;
    double z = x[IZ];
    if (c->z_up) {
        if (z < PLANT_GROUND) {
            x[IZ] = PLANT_GROUND;
            z = PLANT_GROUND;
        }
        if (c->limit_z_dot && z <= PLANT_GROUND && x[IZD] < 0.0)
            x[IZD] = 0.0;
    } else {
        if (z > PLANT_GROUND) {
            x[IZ] = PLANT_GROUND;
            z = PLANT_GROUND;
        }
        if (c->limit_z_dot && z >= PLANT_GROUND && x[IZD] > 0.0)
            x[IZD] = 0.0;
    }
    x[IPHI] = qs_wrap(x[IPHI]);
    x[ITH] = qs_wrap(x[ITH]);
    if (c->wrap_psi)
        x[IPSI] = qs_wrap(x[IPSI]);
}

/* Plant.output: the states, the accelerations (step average or instantaneous), U1..U4 */
static void plant_outputs(double *v, void *extra, double t)
{
    const plant_extra *c = (const plant_extra *)extra;
    const double *x = v + PLANT_state_x;
    double U[5], axx, ayy, azz;
    (void)t;
    mixer(c, v, U);
    if (v[PLANT_accel_avg_valid] != 0.0) {
        axx = v[PLANT_accel_avg_x];
        ayy = v[PLANT_accel_avg_y];
        azz = v[PLANT_accel_avg_z];
    } else {
        double dx[PLANT_N_STATES];
        const double W[3] = {v[PLANT_wind_x], v[PLANT_wind_y], v[PLANT_wind_z]};
        rates(c, U, W, x, dx);
        axx = dx[IXD];
        ayy = dx[IYD];
        azz = dx[IZD];
    }
    v[PLANT_x] = x[IX];
    v[PLANT_y] = x[IY];
    v[PLANT_z] = x[IZ];
    v[PLANT_x_dot] = x[IXD];
    v[PLANT_y_dot] = x[IYD];
    v[PLANT_z_dot] = x[IZD];
    v[PLANT_x_ddot] = axx;
    v[PLANT_y_ddot] = ayy;
    v[PLANT_z_ddot] = azz;
    v[PLANT_phi] = x[IPHI];
    v[PLANT_theta] = x[ITH];
    v[PLANT_psi] = x[IPSI];
    v[PLANT_phi_dot] = x[IPHID];
    v[PLANT_theta_dot] = x[ITHD];
    v[PLANT_psi_dot] = x[IPSID];
    v[PLANT_U1] = U[0];
    v[PLANT_U2] = U[1];
    v[PLANT_U3] = U[2];
    v[PLANT_U4] = U[3];
}

static int plant_initialize(double *v, void *extra, double t0, char *msg, size_t msg_len)
{
    plant_extra *c = (plant_extra *)extra;
    double m = v[PLANT_m];
    int i;
    /* every parameter constraint is a generic check (positive/nonnegative, choices, ranges) */
    if (qs_check_params(&PLANT_PARAMS, v, msg, msg_len))
        return 1;
    c->m = m;
    c->g = v[PLANT_g];
    c->ax_m = v[PLANT_Ax] / m;
    c->ay_m = v[PLANT_Ay] / m;
    c->az_m = (v[PLANT_drag_z_uses_Az] != 0.0 ? v[PLANT_Az] : v[PLANT_Ay]) / m;
    c->jr = v[PLANT_gyro_textbook] != 0.0 ? -v[PLANT_Jr] : v[PLANT_Jr];
    c->l = v[PLANT_l];
    c->Iyy_Izz = v[PLANT_Iyy] - v[PLANT_Izz];
    c->Izz_Ixx = v[PLANT_Izz] - v[PLANT_Ixx];
    c->Ixx_Iyy = v[PLANT_Ixx] - v[PLANT_Iyy];
    c->Ixx = v[PLANT_Ixx];
    c->Iyy = v[PLANT_Iyy];
    c->Izz = v[PLANT_Izz];
    c->b = v[PLANT_b];
    c->d = v[PLANT_d];
    c->sin45 = sin(QS_PI / 4.0); /* mixer.SIN_45 */
    c->z_up = v[PLANT_z_up] != 0.0;
    c->limit_z_dot = v[PLANT_limit_z_dot] != 0.0;
    c->wrap_psi = v[PLANT_wrap_psi] != 0.0;
    c->configuration = (int)v[PLANT_configuration];
    c->accel_output = (int)v[PLANT_accel_output];
    for (i = 0; i < PLANT_N_STATES; ++i)
        v[PLANT_state_x + i] = 0.0; /* every state starts at 0 */
    /* Plant.initial_discrete: the step average before t0 is 0 (at rest) */
    v[PLANT_accel_avg_x] = 0.0;
    v[PLANT_accel_avg_y] = 0.0;
    v[PLANT_accel_avg_z] = 0.0;
    v[PLANT_accel_avg_valid] = c->accel_output == PLANT_ACCEL_STEP_AVERAGE ? 1.0 : 0.0;
    plant_outputs(v, extra, t0);
    return 0;
}

/* Plant.step: Model.step without sample instants, then the step-average accelerations */
static int plant_step(double *v, void *extra, double t, double h, char *msg, size_t msg_len)
{
    plant_ctx ctx;
    double x[PLANT_N_STATES];
    double vx, vy, vz;
    int i;
    ctx.c = (const plant_extra *)extra;
    mixer(ctx.c, v, ctx.U);
    ctx.W[0] = v[PLANT_wind_x];
    ctx.W[1] = v[PLANT_wind_y];
    ctx.W[2] = v[PLANT_wind_z];
    memcpy(x, v + PLANT_state_x, sizeof x);
    vx = x[IXD];
    vy = x[IYD];
    vz = x[IZD];
    qs_integrate(PLANT_N_STATES, plant_deriv, plant_constrain, &ctx, t, x, (t + h) - t,
                 PLANT_MAX_SUBSTEP);
    for (i = 0; i < PLANT_N_STATES; ++i) {
        if (!isfinite(x[i])) {
            char num[64];
            qs_format_double(num, sizeof num, x[i]);
            snprintf(msg, msg_len, "state %s = %s is not a finite number",
                     PLANT_NAMES[PLANT_state_x + i], num);
            return 1;
        }
    }
    memcpy(v + PLANT_state_x, x, sizeof x);
    if (ctx.c->accel_output == PLANT_ACCEL_STEP_AVERAGE && h > 0.0) {
        v[PLANT_accel_avg_x] = (x[IXD] - vx) / h;
        v[PLANT_accel_avg_y] = (x[IYD] - vy) / h;
        v[PLANT_accel_avg_z] = (x[IZD] - vz) / h;
        v[PLANT_accel_avg_valid] = 1.0;
    }
    plant_outputs(v, extra, t + h);
    return 0;
}

/* Model.step_refusal: the RK4 sub-steps */
static int plant_check_step(const double *v, double h, char *msg, size_t len)
{
    (void)v;
    return qs_check_inner(h, PLANT_MAX_SUBSTEP, PLANT_MAX_INNER_STEPS, PLANT_REFUSE_STEP, msg, len);
}

const qs_model QS_MODEL_PLANT = {
    "Plant",    PLANT_N_VARS,  sizeof(plant_extra), plant_initialize,
    plant_step, plant_outputs, plant_check_step,
};
