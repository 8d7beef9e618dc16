/* battery.c: C twin of quadsim.components.battery: coulomb counter with burst-current limit and
 * the Shepherd/Tremblay generic lithium-ion voltage (N. Ferry, RIT MSc thesis 2017, the
 * battery subsystem; O. Tremblay and L.-A. Dessaint, 2009). C99, libm only; the qs_model
 * contract of qs_model.h.
 *
 * The same arithmetic as components/battery.py, operation for operation and in the same order,
 * so that with the same inputs the states and outputs are bit-equal:
 *
 * Counter, sampled every counter_period at t_k = k*counter_period (integer k, Model.step):
 *   S_k = S_{k-1} + (current_1 + current_2 + current_3 + current_4), n_k = n_{k-1} + 1;
 *   Cap = Amps*3600/counter_period; i_avail = min(max(Cap - S_{k-1}, 0), PD*Amps) (the loop is
 *   broken with the previous total); remaining = (Cap - S_k)*counter_period, before the clamp.
 * Voltage: V = E0 - R_b*i_s, and with K != 0 the polarisation terms
 *   - (K*Q/(Q - it) or, charging (i* < 0), K*Q/(it + 0.1*Q))*i* - K*Q/(Q - it)*it (it capped at
 *   Q*(1 - 1e-9)), with A != 0 + A*exp(-B*it); A = E_full - E_exp, B = 3/Q_exp,
 *   K = (E_full - E_nom + A*(exp(-B*Q_nom) - 1))*(Q - Q_nom)/Q_nom,
 *   E0 = E_full + K + R_b*i_nom - A.
 * i_s: the running mean S_k/n_k with running_mean (the present total before the first sample),
 *   else the present total current.
 * States: it' = i_s/3600 (A.h, limited to [0, Q]: not integrated outward on a limit, clamped
 *   after every RK4 sub-step), i*' = (i_s - i*)/response_time; it(t0) = (1 - soc0)*Q, i*(t0) = 0.
 * soc = min(max(1 - it/Q, 0), 1).
 *
 * Faults (tunable, 0 by default, which changes no bit): capacity_fade f multiplies the charges
 *   Amps, Q, Q_nom, Q_exp by (1 - f) (battery.faded: the voltage model and the counter see the
 *   faded cell; the burst limit PD*Amps stays the rated one; it(t0) uses the faded Q),
 *   resistance_rise r makes the internal resistance R_b*(1 + r) in the terminal voltage (E0
 *   keeps the rated R_b). Set mid-flight (fmi2SetReal in stepComplete), the constants are
 *   recomputed before the next use, as the Python model recomputes them for its new parameter
 *   set; the states stay.
 *
 * Parameter checks: initialize() makes the generic ones of units.check_params (qs_params.h,
 * over the tables of the generated battery_data.h) and then the model's own
 * (Battery.validate_params): soc0 in [0, 1], capacity_fade in [0, 1), with the words of
 * battery.REFUSALS.
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "qs_base.h"
#include "qs_model.h"
#include "battery_data.h"

#ifdef __clang__
#pragma STDC FP_CONTRACT OFF
#endif

/* the states and the discrete states are consecutive variables (it, i_star; S, S_prev, n) */
typedef char battery_states_consecutive[(BATTERY_i_star == BATTERY_it + 1 &&
                                         BATTERY_S_prev == BATTERY_S + 1 &&
                                         BATTERY_n_samples == BATTERY_S + 2)
                                            ? 1
                                            : -1];

typedef struct battery_extra {
    double E0, K, A, B, Q, R_b, cap, i_max, period, response_time;
    double fade, rise; /* the fault values the constants were computed for */
    int running_mean;
    int64_t next_sample; /* index k of the next sample instant k*period (Model._next_sample) */
} battery_extra;

typedef struct battery_ctx {
    const battery_extra *c;
    double *v;
} battery_ctx;

static double total_current(const double *v)
{
    return v[BATTERY_current_1] + v[BATTERY_current_2] + v[BATTERY_current_3] +
           v[BATTERY_current_4];
}

/* Battery._mean_current: S_k/(k + 1), the present current before the first sample */
static double mean_current(const double *v, double i_total)
{
    return v[BATTERY_n_samples] > 0.0 ? v[BATTERY_S] / v[BATTERY_n_samples] : i_total;
}

/* battery.terminal_voltage */
static double terminal_voltage(const battery_extra *c, double it, double i_star, double i)
{
    double v = c->E0 - c->R_b * i;
    if (c->K != 0.0) {
        double itc = qs_pymin(it, c->Q * (1.0 - BATTERY_IT_GUARD));
        double k_dis = c->K * c->Q / (c->Q - itc);
        double pol =
            i_star >= 0.0 ? k_dis : c->K * c->Q / (itc + BATTERY_CHARGE_BRANCH_FRACTION * c->Q);
        v -= pol * i_star + k_dis * itc;
    }
    if (c->A != 0.0)
        v += c->A * exp(-c->B * it);
    return v;
}

/* Battery.derivatives */
static void battery_deriv(void *ctx, double t, const double *x, double *dx)
{
    const battery_ctx *bc = (const battery_ctx *)ctx;
    const battery_extra *c = bc->c;
    double i_total = total_current(bc->v);
    double i_s = c->running_mean ? mean_current(bc->v, i_total) : i_total;
    double dit = i_s / BATTERY_SECONDS_PER_HOUR;
    double it = x[0];
    (void)t;
    if ((it >= c->Q && dit > 0.0) || (it <= 0.0 && dit < 0.0))
        dit = 0.0;
    dx[0] = dit;
    dx[1] = (i_s - x[1]) / c->response_time;
}

/* Battery.constrain: it within [0, Q] */
static void battery_constrain(void *ctx, double *x)
{
    const battery_extra *c = ((const battery_ctx *)ctx)->c;
    x[0] = qs_pymin(qs_pymax(x[0], 0.0), c->Q);
}

static void battery_integrate(void *ctx, double t, double span)
{
    battery_ctx *bc = (battery_ctx *)ctx;
    qs_integrate(BATTERY_N_STATES, battery_deriv, battery_constrain, ctx, t, bc->v + BATTERY_it,
                 span, BATTERY_MAX_SUBSTEP);
}

/* Battery.update: the coulomb counter sample */
static void battery_update(void *ctx, double ts)
{
    double *v = ((battery_ctx *)ctx)->v;
    double i_k = total_current(v);
    double S = v[BATTERY_S];
    (void)ts;
    v[BATTERY_S] = S + i_k;
    v[BATTERY_S_prev] = S;
    v[BATTERY_n_samples] = v[BATTERY_n_samples] + 1.0;
}

/* Battery.output */
static void battery_refresh(battery_extra *c, const double *v);

static void battery_outputs(double *v, void *extra, double t)
{
    const battery_extra *c = (const battery_extra *)extra;
    double i_total;
    battery_refresh((battery_extra *)extra, v);
    i_total = total_current(v);
    double i_mean = mean_current(v, i_total);
    double i_s = c->running_mean ? i_mean : i_total;
    double it = v[BATTERY_it];
    (void)t;
    v[BATTERY_v_batt] = terminal_voltage(c, it, v[BATTERY_i_star], i_s);
    v[BATTERY_i_avail] = qs_pymin(qs_pymax(c->cap - v[BATTERY_S_prev], 0.0), c->i_max);
    v[BATTERY_soc] = qs_pymin(qs_pymax(1.0 - it / c->Q, 0.0), 1.0);
    v[BATTERY_i_total] = i_total;
    v[BATTERY_i_mean] = i_mean;
    v[BATTERY_remaining] = (c->cap - v[BATTERY_S]) * c->period;
}

/* Battery._constants: battery.shepherd_parameters of the faded cell (battery.faded), the faded
 * Q, the raised R_b, the counter capacity and the burst limit, for the parameters in v */
static void battery_constants(battery_extra *c, const double *v)
{
    double f = v[BATTERY_capacity_fade];
    double Q = v[BATTERY_Q], Q_nom = v[BATTERY_Q_nom], Q_exp = v[BATTERY_Q_exp];
    double E_full = v[BATTERY_E_full];
    if (f != 0.0) { /* battery.faded (its Amps enters no constant: capacity fades the rated) */
        double k = 1.0 - f;
        Q = Q * k;
        Q_nom = Q_nom * k;
        Q_exp = Q_exp * k;
    }
    c->A = E_full - v[BATTERY_E_exp];
    c->B = BATTERY_B_ZONE_FACTOR / Q_exp;
    c->K = (E_full - v[BATTERY_E_nom] + c->A * (exp(-c->B * Q_nom) - 1.0)) * (Q - Q_nom) / Q_nom;
    c->E0 = E_full + c->K + v[BATTERY_R_b] * v[BATTERY_i_nom] - c->A;
    c->Q = Q;
    c->R_b = v[BATTERY_R_b] * (1.0 + v[BATTERY_resistance_rise]);
    c->period = v[BATTERY_counter_period];
    /* battery.capacity: Amps*(1 - capacity_fade)*3600/counter_period */
    c->cap = v[BATTERY_Amps] * (1.0 - f) * BATTERY_SECONDS_PER_HOUR / c->period;
    c->i_max = v[BATTERY_PD] * v[BATTERY_Amps];
    c->response_time = v[BATTERY_response_time];
    c->running_mean = v[BATTERY_running_mean] != 0.0;
    c->fade = f;
    c->rise = v[BATTERY_resistance_rise];
}

/* the constants for the current fault values (a tunable change replaces them) */
static void battery_refresh(battery_extra *c, const double *v)
{
    if (v[BATTERY_capacity_fade] != c->fade || v[BATTERY_resistance_rise] != c->rise)
        battery_constants(c, v);
}

static int battery_initialize(double *v, void *extra, double t0, char *msg, size_t msg_len)
{
    battery_extra *c = (battery_extra *)extra;
    double soc0 = v[BATTERY_soc0];
    double fade = v[BATTERY_capacity_fade];
    char num[64];
    if (qs_check_params(&BATTERY_PARAMS, v, msg, msg_len))
        return 1;
    if (!(0.0 <= soc0 && soc0 <= 1.0)) {
        qs_format_double(num, sizeof num, soc0);
        snprintf(msg, msg_len, BATTERY_REFUSE_SOC0, num);
        return 1;
    }
    if (!(0.0 <= fade && fade < 1.0)) {
        qs_format_double(num, sizeof num, fade);
        snprintf(msg, msg_len, BATTERY_REFUSE_CAPACITY_FADE, num);
        return 1;
    }
    battery_constants(c, v);
    c->next_sample = qs_ceil_index(t0, c->period); /* Model._first_sample_index */
    v[BATTERY_it] = (1.0 - soc0) * c->Q;           /* the faded Q */
    v[BATTERY_i_star] = 0.0;
    v[BATTERY_S] = 0.0;
    v[BATTERY_S_prev] = 0.0;
    v[BATTERY_n_samples] = 0.0;
    battery_outputs(v, extra, t0);
    return 0;
}

static int battery_step(double *v, void *extra, double t, double h, char *msg, size_t msg_len)
{
    battery_extra *c = (battery_extra *)extra;
    battery_ctx ctx;
    int i;
    battery_refresh(c, v);
    ctx.c = c;
    ctx.v = v;
    qs_step_sampled(&ctx, t, h, c->period, &c->next_sample, battery_integrate, battery_update);
    for (i = 0; i < BATTERY_N_STATES; ++i) {
        if (!isfinite(v[BATTERY_it + i])) {
            char num[64];
            qs_format_double(num, sizeof num, v[BATTERY_it + i]);
            snprintf(msg, msg_len, "state %s = %s is not a finite number",
                     BATTERY_NAMES[BATTERY_it + i], num);
            return 1;
        }
    }
    battery_outputs(v, extra, t + h);
    return 0;
}

/* Model.step_refusal: the RK4 sub-steps and the counter's samples */
static int battery_check_step(const double *v, double h, char *msg, size_t len)
{
    const double period = qs_pymin(BATTERY_MAX_SUBSTEP, v[BATTERY_counter_period]);
    return qs_check_inner(h, period, BATTERY_MAX_INNER_STEPS, BATTERY_REFUSE_STEP, msg, len);
}

const qs_model QS_MODEL_BATTERY = {
    "Battery",    BATTERY_N_VARS,  sizeof(battery_extra), battery_initialize,
    battery_step, battery_outputs, battery_check_step,
};
