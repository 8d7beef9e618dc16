/* evaluate.c: the reward, the ends of an episode and the observations of quadsim.gym's
 * environments, for every vehicle of an engine in one call (quadsim/gym/core.py; the
 * definitions are in the docstring of quadsim/gym/envs.py and in docs/gym.md).
 *
 * One implementation for one environment and for a vector environment of N: vehicle i of a
 * vector environment computes exactly what a single environment computes. The arithmetic is
 * written in the order the definitions give it (the distance as sqrt((dx*dx + dy*dy) + dz*dz),
 * the angle wrap as Python's float remainder), C99 without fused multiply-adds, so the
 * numbers are those of the same formulas in numpy on this platform's libm.
 *
 * C99, libm only. Built by quadsim.orchestrator.cosim.compiled.build_shared.
 */
#include <float.h>
#include <math.h>
#include <stddef.h>

#define QS_GYM_PI 3.141592653589793
#define QS_GYM_TWO_PI (2.0 * QS_GYM_PI)

/* The engine's arrays (rows are vehicles, C order) and constants; core.GymArgs mirrors it. */
typedef struct {
    long n;                  /* vehicles */
    long n_raw;              /* columns of raw: the observed channels, then x, y, z, psi, phi, */
    long n_obs;              /* theta, soc (core.EVAL); n_obs of them observed */
    long obs_dim;            /* n_obs + 4 (the target) + 4 (the last action) if with_action */
    long with_action;        /* attitude mode */
    long n_waypoints;        /* 0: no waypoints (Hover, GustRejection) */
    double dt;               /* the environment step, s */
    double t0, h;            /* start time and macro step: a vehicle's time is t0 + k*h */
    double t_end;            /* truncated at time >= t_end (the episode time less 1e-9 s) */
    double pos_scale;        /* m: the reward's length scale */
    double yaw_scale;        /* rad */
    double airborne_z;       /* m: above it a vehicle has taken off */
    double tilt_limit;       /* rad */
    double fly_away;         /* m */
    double waypoint_radius;  /* m */
    double crash_penalty;    /* reward lost on a failure */
    const double *raw;       /* n x n_raw, this step's read */
    const double *waypoints; /* n_waypoints x 3 */
    const double *action;    /* n x 4, the last action */
    const long long *k;      /* n: the vehicles' macro steps */
    const long long *failed; /* n: >= 0 if the vehicle failed (the failing unit) */
    double *target;          /* n x 4: x, y, z, yaw (the waypoints move it) */
    long long *wp_index;     /* n: the waypoint being flown to */
    unsigned char *airborne; /* n: has taken off this episode */
    double *obs;             /* n x obs_dim */
    double *reward, *time, *err, *yaw_err; /* n each */
    unsigned char *terminated, *truncated, *crashed, *tilted, *away, *empty, *failed_flag;
} qs_gym;

/* (a + pi) % (2 pi) - pi, with the remainder of Python and numpy (the sign of the divisor) */
static double wrap(double a)
{
    double m = fmod(a + QS_GYM_PI, QS_GYM_TWO_PI);
    if (m != 0.0) {
        if ((m < 0.0) != (QS_GYM_TWO_PI < 0.0))
            m += QS_GYM_TWO_PI;
    } else {
        m = copysign(0.0, QS_GYM_TWO_PI);
    }
    return m - QS_GYM_PI;
}

/* numpy.nan_to_num of an observation: NaN and the infinities to 0 */
static double finite_or_zero(double x) { return isfinite(x) ? x : 0.0; }

/* The observations of the vehicles: the observed channels, the target, the last action. */
void qs_gym_observe(const qs_gym *g)
{
    long i, c;
    for (i = 0; i < g->n; ++i) {
        const double *raw = g->raw + i * g->n_raw;
        double *obs = g->obs + i * g->obs_dim;
        for (c = 0; c < g->n_obs; ++c)
            obs[c] = finite_or_zero(raw[c]);
        for (c = 0; c < 4; ++c)
            obs[g->n_obs + c] = finite_or_zero(g->target[i * 4 + c]);
        if (g->with_action)
            for (c = 0; c < 4; ++c)
                obs[g->n_obs + 4 + c] = finite_or_zero(g->action[i * 4 + c]);
    }
}

/* numpy.nan_to_num of a reward: NaN to -crash_penalty, the infinities to the largest floats */
static double finite_reward(double r, double penalty)
{
    if (isnan(r))
        return -penalty;
    if (isinf(r))
        return r > 0.0 ? DBL_MAX : -DBL_MAX;
    return r;
}

/* One vehicle's reward, ends and information after a step; the waypoint moves on if reached. */
static void evaluate_one(const qs_gym *g, long i)
{
    const double *s = g->raw + i * g->n_raw + g->n_obs; /* x, y, z, psi, phi, theta, soc */
    double *target = g->target + i * 4;
    const double dx = s[0] - target[0], dy = s[1] - target[1], dz = s[2] - target[2];
    const double err = sqrt((dx * dx + dy * dy) + dz * dz);
    const double yaw_err = fabs(wrap(s[3] - target[3]));
    double reward =
        g->dt * (exp(err * (-1.0 / g->pos_scale)) + 0.1 * exp(yaw_err * (-1.0 / g->yaw_scale)));
    const double z = s[2], phi = fabs(s[4]), theta = fabs(s[5]);
    const double t = g->t0 + (double)g->k[i] * g->h;
    int crashed, tilted, bad, done = 0;
    if (z < -g->airborne_z)
        g->airborne[i] = 1;
    crashed = g->airborne[i] && z >= 0.0;
    /* the larger of |roll| and |pitch| beyond the limit; NaN in either is not a tilt */
    tilted = !isnan(phi) && !isnan(theta) && (phi > theta ? phi : theta) > g->tilt_limit;
    /* !(err <= fly_away): flown away, or a position that is not finite */
    bad = g->failed[i] >= 0 || crashed || tilted || !(err <= g->fly_away) || s[6] <= 0.0;
    if (g->n_waypoints > 0) {
        const int reached = err < g->waypoint_radius;
        reward = reward + (reached ? 1.0 : 0.0);
        if (reached) {
            long next;
            g->wp_index[i] += 1;
            next = g->wp_index[i] < g->n_waypoints - 1 ? (long)g->wp_index[i] : g->n_waypoints - 1;
            target[0] = g->waypoints[next * 3];
            target[1] = g->waypoints[next * 3 + 1];
            target[2] = g->waypoints[next * 3 + 2];
        }
        done = g->wp_index[i] >= g->n_waypoints;
    }
    if (bad)
        reward = reward - g->crash_penalty;
    g->reward[i] = finite_reward(reward, g->crash_penalty);
    g->terminated[i] = (unsigned char)(bad || done);
    g->truncated[i] = (unsigned char)(!(bad || done) && t >= g->t_end);
    g->time[i] = t;
    g->err[i] = err;
    g->yaw_err[i] = yaw_err;
    g->crashed[i] = (unsigned char)crashed;
    g->tilted[i] = (unsigned char)tilted;
    g->away[i] = (unsigned char)(err > g->fly_away);
    g->empty[i] = (unsigned char)(s[6] <= 0.0);
    g->failed_flag[i] = (unsigned char)(g->failed[i] >= 0);
}

/* Every vehicle's reward, ends and information after a step, then the observations. */
void qs_gym_evaluate(const qs_gym *g)
{
    long i;
    for (i = 0; i < g->n; ++i)
        evaluate_one(g, i);
    qs_gym_observe(g);
}

/* The layout of qs_gym, checked against its ctypes mirror (core.GymArgs) when the library
 * loads (quadsim.orchestrator.cosim.compiled.check_layout): a field in another place would
 * be read as the wrong array. */
typedef struct {
    const char *type, *field;
    size_t offset, size;
} qs_field;

#define QS_GYM(f)                                                                                  \
    {                                                                                              \
        "qs_gym", #f, offsetof(qs_gym, f), sizeof(((qs_gym *)0)->f)                                \
    }

const qs_field qs_layout[] = {{"qs_gym", "", 0, sizeof(qs_gym)},
                              QS_GYM(n),
                              QS_GYM(n_raw),
                              QS_GYM(n_obs),
                              QS_GYM(obs_dim),
                              QS_GYM(with_action),
                              QS_GYM(n_waypoints),
                              QS_GYM(dt),
                              QS_GYM(t0),
                              QS_GYM(h),
                              QS_GYM(t_end),
                              QS_GYM(pos_scale),
                              QS_GYM(yaw_scale),
                              QS_GYM(airborne_z),
                              QS_GYM(tilt_limit),
                              QS_GYM(fly_away),
                              QS_GYM(waypoint_radius),
                              QS_GYM(crash_penalty),
                              QS_GYM(raw),
                              QS_GYM(waypoints),
                              QS_GYM(action),
                              QS_GYM(k),
                              QS_GYM(failed),
                              QS_GYM(target),
                              QS_GYM(wp_index),
                              QS_GYM(airborne),
                              QS_GYM(obs),
                              QS_GYM(reward),
                              QS_GYM(time),
                              QS_GYM(err),
                              QS_GYM(yaw_err),
                              QS_GYM(terminated),
                              QS_GYM(truncated),
                              QS_GYM(crashed),
                              QS_GYM(tilted),
                              QS_GYM(away),
                              QS_GYM(empty),
                              QS_GYM(failed_flag),
                              {NULL, NULL, 0, 0}};
