/* motor.c: the C twin of components/motor.py (the brushless motor as a DC motor in a speed
 * loop or open loop, thesis section 3.5): the same loop, supply and current-clamp switches,
 * the health input (a drive delivering a fraction of its voltage), the same integrator limits,
 * the same RK4 sub-steps (bit-equal to the Python), and the same
 * exact linear stepping (`exact_linear`): between constraint switches x(t+h) = Phi x + Gamma u
 * from the matrix exponential of the augmented matrix [[A, B], [0, 0]] h, the whole span at
 * once where the Lyapunov-ellipsoid check proves the regime holds, else sub-step by sub-step
 * (exact where the regime holds at both ends, coasting at i = 0, exact on the current clamp,
 * RK4 elsewhere); a weak drive steps as the nominal motor with its gains, v_max and commanded
 * voltages scaled by health. See the Python module's docstring for the equations and the
 * checks.
 *
 * The matrix exponential (expm below), the linear solves and the Lyapunov matrix of the
 * ellipsoid are written out as components/expm.py and motor.lyapunov_p write them, operation
 * by operation, so the exact steps are bit-equal too
 * (tests/native/test_twins_motor_sensor_controller.py).
 *
 * The constants (loop, supply and regime numbers, STEP_KEY_DIGITS, LYAPUNOV_TOL, HEALTHY,
 * H_INT_MAX), the parameter-check tables and the words of the refusals come from the Python
 * model through the generated motor_data.h. */
#include "qs_model.h"
#include "qs_twin.h"
#include "motor_data.h"

#include <stdlib.h>
#include <string.h>

#ifdef __clang__
#pragma STDC FP_CONTRACT OFF
#endif

enum { NX = 3, NU = 5 };

#define X0 MOTOR_i
#if MOTOR_e_int != MOTOR_i + 2 || MOTOR_w != MOTOR_i + 1
#error "motor_vr.h: the states are not in the model's order"
#endif

#define N_CACHE 24 /* discretisations kept per regime (any number gives the same) */

static const size_t INPUT_VR[NU] = {MOTOR_omega_cmd, MOTOR_v_batt, MOTOR_i_avail, MOTOR_v_cmd,
                                    MOTOR_health};

/* one (Phi, Gamma) of a regime over a step: keyed by the exact step h (motor._Linear.discrete) */
typedef struct disc {
    double h;
    double phi[9];
    double gam[6];
} disc;

typedef struct motor_extra {
    /* the parameter values the data below was built for (Kp_w, Ki_w are tunable; a weak
     * drive scales them and v_max) */
    double built_kp, built_ki, built_vmax;
    int32_t built;
    int32_t ell_ok[2];
    int32_t n_cache[2], next_slot[2];
    int32_t pad;
    /* lti_matrices per regime: A (3x3), B (3x2), row-major */
    double A[2][9], B[2][6];
    /* _ellipsoid per regime: s00 s01 s10 s11 s20 s21, e_dyn, p00 p01 p02 p11 p12 p22, g_v g_i g_w
     */
    double ell[2][16];
    disc cache[2][N_CACHE];
} motor_extra;

/* the hot loop's view of the parameters (Motor._constants), inputs held over a span */
typedef struct ctx {
    double inv_l, kemf, r, inv_j, kt, b_m, kp, ki, v_max;
    int open_loop, has_int, supply, clamp, limited;
    double u[NU];
    motor_extra *ex;
    const double *v;
} ctx;

static void constants(ctx *c, const double *v)
{
    c->inv_l = 1.0 / v[MOTOR_L];
    c->kemf = v[MOTOR_Kemf];
    c->r = v[MOTOR_R];
    c->inv_j = 1.0 / v[MOTOR_Jr];
    c->kt = v[MOTOR_Kt];
    c->b_m = v[MOTOR_b_m];
    c->open_loop = (int)v[MOTOR_loop] == MOTOR_LOOP_OPEN;
    c->kp = v[MOTOR_Kp_w];
    c->ki = v[MOTOR_Ki_w];
    c->has_int = v[MOTOR_Ki_w] != 0.0;
    c->supply = (int)v[MOTOR_supply];
    c->v_max = v[MOTOR_v_max];
    c->clamp = v[MOTOR_current_clamp] != 0.0;
    c->limited = c->supply != MOTOR_SUPPLY_UNLIMITED;
    c->v = v;
    for (int j = 0; j < NU; ++j)
        c->u[j] = v[INPUT_VR[j]];
}

/* motor.health_of: the health input clamped to [0, 1] */
static double health_of(const double *u)
{
    const double h = u[4];
    return h < 0.0 ? 0.0 : (h > MOTOR_HEALTHY ? MOTOR_HEALTHY : h);
}

/* Motor._drive: applied voltage V (health times the clamped voltage) and reported current */
static void drive_out(const ctx *c, double i, double w, double e, double *v_out, double *i_out)
{
    const double *u = c->u;
    double v = c->open_loop ? u[3] : c->kp * (u[0] - w) + c->ki * e;
    double io;
    if (c->supply != MOTOR_SUPPLY_UNLIMITED) {
        const double up = c->supply == MOTOR_SUPPLY_BATTERY ? u[1] : c->v_max;
        if (v < 0.0)
            v = 0.0;
        if (v > up)
            v = up;
    }
    v = health_of(u) * v; /* a failing drive; 1.0*v is v to the bit */
    io = i > 0.0 ? i : 0.0;
    if (c->clamp && io > u[2])
        io = u[2];
    *v_out = v;
    *i_out = io;
}

static void derivatives(void *vc, double t, const double *x, double *dx)
{
    const ctx *c = (const ctx *)vc;
    const double i = x[0], w = x[1], e = x[2];
    double v, i_out, di, dw;
    (void)t;
    drive_out(c, i, w, e, &v, &i_out);
    di = (v - c->kemf * w - c->r * i_out) * c->inv_l;
    if (i <= 0.0 && di < 0.0)
        di = 0.0;
    dw = (c->kt * i_out - c->b_m * w) * c->inv_j;
    if (w <= 0.0 && dw < 0.0)
        dw = 0.0;
    dx[0] = di;
    dx[1] = dw;
    dx[2] = (c->has_int && !c->open_loop) ? (c->u[0] - w) : 0.0;
}

static void constrain(void *vc, double *x)
{
    (void)vc;
    if (x[0] < 0.0)
        x[0] = 0.0;
    if (x[1] < 0.0)
        x[1] = 0.0;
}

/* ---- small dense linear algebra (n <= 6, row-major) ------------------------------------- */
static void matmul(int n, const double *a, const double *b, double *out)
{
    double t[36];
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) {
            double s = 0.0;
            for (int k = 0; k < n; ++k)
                s += a[i * n + k] * b[k * n + j];
            t[i * n + j] = s;
        }
    memcpy(out, t, (size_t)(n * n) * sizeof(double));
}

/* Solve a x = b for m right-hand sides (b is n x m, overwritten by x); LU with partial
 * pivoting, rows scaled by the pivot's reciprocal as LAPACK's getrf does. Returns nonzero
 * for a singular matrix. a is overwritten. */
static int lu_solve(int n, double *a, int m, double *b)
{
    for (int k = 0; k < n; ++k) {
        int p = k;
        for (int i = k + 1; i < n; ++i)
            if (fabs(a[i * n + k]) > fabs(a[p * n + k]))
                p = i;
        if (a[p * n + k] == 0.0)
            return 1;
        if (p != k) {
            for (int j = 0; j < n; ++j) {
                double t = a[k * n + j];
                a[k * n + j] = a[p * n + j];
                a[p * n + j] = t;
            }
            for (int j = 0; j < m; ++j) {
                double t = b[k * m + j];
                b[k * m + j] = b[p * m + j];
                b[p * m + j] = t;
            }
        }
        {
            const double inv = 1.0 / a[k * n + k];
            for (int i = k + 1; i < n; ++i) {
                const double l = a[i * n + k] * inv;
                a[i * n + k] = l;
                for (int j = k + 1; j < n; ++j)
                    a[i * n + j] -= l * a[k * n + j];
                for (int j = 0; j < m; ++j)
                    b[i * m + j] -= l * b[k * m + j];
            }
        }
    }
    for (int k = n - 1; k >= 0; --k) {
        const double inv = 1.0 / a[k * n + k];
        for (int j = 0; j < m; ++j) {
            double s = b[k * m + j];
            for (int i = k + 1; i < n; ++i)
                s -= a[k * n + i] * b[i * m + j];
            b[k * m + j] = s * inv;
        }
    }
    return 0;
}

/* expm(a) of an n x n matrix (n <= 6): scaling and squaring with the diagonal Pade
 * approximant of degree 3, 5, 7, 9 or 13 chosen from the 1-norm (Higham 2005, "The scaling
 * and squaring method for the matrix exponential revisited", Algorithm 2.3: theta_m below). */
static void expm(int n, const double *a_in, double *e)
{
    const double *theta = MOTOR_EXPM_THETA;
    const int *degree = MOTOR_EXPM_DEGREE;
    const double *b3 = MOTOR_EXPM_PADE3, *b5 = MOTOR_EXPM_PADE5, *b7 = MOTOR_EXPM_PADE7;
    const double *b9 = MOTOR_EXPM_PADE9, *b13 = MOTOR_EXPM_PADE13;
    const int nn = n * n;
    double a[36], a2[36], a4[36], a6[36], a8[36], u[36], vv[36], t[36], num[36], den[36];
    double norm = 0.0;
    int s = 0, m = 13, i;
    const double *b;
    for (int j = 0; j < n; ++j) {
        double col = 0.0;
        for (i = 0; i < n; ++i)
            col += fabs(a_in[i * n + j]);
        if (col > norm)
            norm = col;
    }
    memcpy(a, a_in, (size_t)nn * sizeof(double));
    for (i = 0; i < 4; ++i)
        if (norm <= theta[i]) {
            m = degree[i];
            break;
        }
    if (m == 13 && norm > theta[4]) {
        s = (int)ceil(log2(norm / theta[4]));
        if (s < 0)
            s = 0;
        {
            const double scale = ldexp(1.0, -s);
            for (i = 0; i < nn; ++i)
                a[i] *= scale;
        }
    }
    matmul(n, a, a, a2);
    memset(u, 0, sizeof u);
    memset(vv, 0, sizeof vv);
    memset(t, 0, sizeof t);
    if (m == 13) {
        b = b13;
        matmul(n, a2, a2, a4);
        matmul(n, a4, a2, a6);
        /* U = A [A6 (b13 A6 + b11 A4 + b9 A2) + b7 A6 + b5 A4 + b3 A2 + b1 I] */
        for (i = 0; i < nn; ++i)
            t[i] = b[13] * a6[i] + b[11] * a4[i] + b[9] * a2[i];
        matmul(n, a6, t, u);
        for (i = 0; i < nn; ++i)
            u[i] += b[7] * a6[i] + b[5] * a4[i] + b[3] * a2[i];
        for (i = 0; i < n; ++i)
            u[i * n + i] += b[1];
        matmul(n, a, u, u);
        /* V = A6 (b12 A6 + b10 A4 + b8 A2) + b6 A6 + b4 A4 + b2 A2 + b0 I */
        for (i = 0; i < nn; ++i)
            t[i] = b[12] * a6[i] + b[10] * a4[i] + b[8] * a2[i];
        matmul(n, a6, t, vv);
        for (i = 0; i < nn; ++i)
            vv[i] += b[6] * a6[i] + b[4] * a4[i] + b[2] * a2[i];
        for (i = 0; i < n; ++i)
            vv[i * n + i] += b[0];
    } else {
        /* U = A sum_{k odd} b_k A^(k-1), V = sum_{k even} b_k A^k, powers A^2 .. A^(m-1) */
        const double *pw[5];
        double p2[5][36];
        b = m == 3 ? b3 : (m == 5 ? b5 : (m == 7 ? b7 : b9));
        memcpy(p2[1], a2, sizeof a2);
        for (int k = 2; 2 * k <= m - 1; ++k)
            matmul(n, p2[k - 1], a2, p2[k]);
        (void)a8;
        pw[0] = NULL;
        for (int k = 1; 2 * k <= m - 1; ++k)
            pw[k] = p2[k];
        for (i = 0; i < nn; ++i)
            t[i] = 0.0;
        for (int k = (m - 1) / 2; k >= 1; --k)
            for (i = 0; i < nn; ++i) {
                t[i] += b[2 * k + 1] * pw[k][i];
                vv[i] += b[2 * k] * pw[k][i];
            }
        for (i = 0; i < n; ++i) {
            t[i * n + i] += b[1];
            vv[i * n + i] += b[0];
        }
        matmul(n, a, t, u);
    }
    for (i = 0; i < nn; ++i) {
        num[i] = vv[i] + u[i];
        den[i] = vv[i] - u[i];
    }
    lu_solve(n, den, n, num); /* (V - U) E = (V + U) */
    for (i = 0; i < s; ++i)
        matmul(n, num, num, num);
    memcpy(e, num, (size_t)nn * sizeof(double));
}

/* ---- the linear regimes (motor.lti_matrices, _ellipsoid) ----------------------------------- */
static void lti_matrices(const double *v, int regime, double *A, double *B)
{
    const int open_loop = (int)v[MOTOR_loop] == MOTOR_LOOP_OPEN;
    const int integrates = v[MOTOR_Ki_w] != 0.0 && !open_loop;
    const double s = integrates ? 1.0 : 0.0;
    const double L = v[MOTOR_L];
    memset(A, 0, 9 * sizeof(double));
    memset(B, 0, 6 * sizeof(double));
    A[0] = -v[MOTOR_R] / L;
    A[3] = v[MOTOR_Kt] / v[MOTOR_Jr];
    A[4] = -v[MOTOR_b_m] / v[MOTOR_Jr];
    A[7] = -s;
    B[4] = s;
    if (regime == MOTOR_REGIME_INTERIOR) {
        A[1] = -(v[MOTOR_Kp_w] + v[MOTOR_Kemf]) / L;
        A[2] = v[MOTOR_Ki_w] / L;
        B[0] = v[MOTOR_Kp_w] / L;
    } else {
        A[1] = -v[MOTOR_Kemf] / L;
        B[1] = 1.0 / L;
    }
}

/* leading principal minors of a symmetric m x m (m = 2, 3) matrix all > 0 */
static int positive_definite(int m, const double *q)
{
    if (!(q[0] > 0.0))
        return 0;
    if (!(q[0] * q[m + 1] - q[1] * q[m] > 0.0))
        return 0;
    if (m == 3) {
        const double det = q[0] * (q[4] * q[8] - q[5] * q[7]) - q[1] * (q[3] * q[8] - q[5] * q[6]) +
                           q[2] * (q[3] * q[7] - q[4] * q[6]);
        if (!(det > 0.0))
            return 0;
    }
    return 1;
}

/* every eigenvalue of the m x m block ad has a negative real part (Routh-Hurwitz) */
static int hurwitz(int m, const double *ad)
{
    if (m == 2) {
        const double tr = ad[0] + ad[3], det = ad[0] * ad[3] - ad[1] * ad[2];
        return tr < 0.0 && det > 0.0;
    } else {
        const double c2 = -(ad[0] + ad[4] + ad[8]);
        const double c1 = (ad[0] * ad[4] - ad[1] * ad[3]) + (ad[0] * ad[8] - ad[2] * ad[6]) +
                          (ad[4] * ad[8] - ad[5] * ad[7]);
        const double c0 =
            -(ad[0] * (ad[4] * ad[8] - ad[5] * ad[7]) - ad[1] * (ad[3] * ad[8] - ad[5] * ad[6]) +
              ad[2] * (ad[3] * ad[7] - ad[4] * ad[6]));
        return c2 > 0.0 && c0 > 0.0 && c2 * c1 > c0;
    }
}

/* motor._ellipsoid: the whole-span check's data of a regime; 0 when there is none */
static int ellipsoid(const double *v, int regime, const double *A3, const double *B3, double *out)
{
    const int open_loop = (int)v[MOTOR_loop] == MOTOR_LOOP_OPEN;
    const int integrates = v[MOTOR_Ki_w] != 0.0 && !open_loop;
    const int m = integrates ? 3 : 2;
    double ad[9], bd[6], P[9], lyap[9], S[6], Pi[9], tmp[9];
    int i, j, k;
    if (integrates && regime == MOTOR_REGIME_FIXED_V)
        return 0;
    for (i = 0; i < m; ++i) {
        for (j = 0; j < m; ++j)
            ad[i * m + j] = A3[i * 3 + j];
        bd[i * 2] = B3[i * 2];
        bd[i * 2 + 1] = B3[i * 2 + 1];
    }
    if (!hurwitz(m, ad))
        return 0;
    memset(P, 0, sizeof P);
    if (m == 2 && ad[1] < 0.0 && 0.0 < ad[2]) {
        P[0] = ad[2]; /* diag(Ad[1,0], -Ad[0,1]) */
        P[3] = -ad[1];
    } else {
        /* Ad' P + P Ad = -diag(1/max(|Ad_ii|, 1)), P symmetric: 6 (or 3) unknowns */
        int idx[3][3], nu = 0;
        double M[36], rhs[6];
        for (i = 0; i < m; ++i)
            for (j = i; j < m; ++j)
                idx[i][j] = idx[j][i] = nu++;
        memset(M, 0, sizeof M);
        for (i = 0; i < m; ++i)
            for (j = i; j < m; ++j) {
                const int row = idx[i][j];
                for (k = 0; k < m; ++k) {
                    M[row * nu + idx[k][j]] += ad[k * m + i]; /* (Ad')_ik P_kj */
                    M[row * nu + idx[i][k]] += ad[k * m + j]; /* P_ik Ad_kj */
                }
                rhs[row] = 0.0;
                if (i == j) {
                    const double dii = fabs(ad[i * m + i]);
                    rhs[row] = -(1.0 / (dii > 1.0 ? dii : 1.0));
                }
            }
        if (lu_solve(nu, M, 1, rhs))
            return 0;
        for (i = 0; i < m; ++i)
            for (j = 0; j < m; ++j)
                P[i * m + j] = rhs[idx[i][j]];
    }
    /* A'P + PA <= MOTOR_LYAPUNOV_TOL * ||P A||_F, P > 0 */
    {
        double nrm = 0.0;
        for (i = 0; i < m; ++i)
            for (j = 0; j < m; ++j) {
                double a1 = 0.0, a2 = 0.0;
                for (k = 0; k < m; ++k) {
                    a1 += ad[k * m + i] * P[k * m + j];
                    a2 += P[i * m + k] * ad[k * m + j];
                }
                lyap[i * m + j] = a1 + a2;
                nrm += a2 * a2;
            }
        nrm = sqrt(nrm);
        if (!positive_definite(m, P))
            return 0;
        for (i = 0; i < m * m; ++i)
            tmp[i] = -lyap[i];
        for (i = 0; i < m; ++i)
            tmp[i * m + i] += MOTOR_LYAPUNOV_TOL * nrm;
        /* max eigenvalue of lyap > tol: tol*I - lyap is not positive semi-definite; its
         * eigenvalues are those of -scale + rounding, so strictly positive unless failing */
        if (!positive_definite(m, tmp))
            return 0;
    }
    /* S = -Ad^-1 Bd (rows beyond m zero), Pi = P^-1, gains sqrt(c' Pi c) */
    memcpy(tmp, ad, sizeof ad);
    memcpy(S, bd, sizeof bd);
    if (lu_solve(m, tmp, 2, S))
        return 0;
    memset(Pi, 0, sizeof Pi);
    for (i = 0; i < m; ++i)
        Pi[i * m + i] = 1.0;
    memcpy(tmp, P, sizeof P);
    if (lu_solve(m, tmp, m, Pi))
        return 0;
    memset(out, 0, 16 * sizeof(double));
    for (i = 0; i < m; ++i) {
        out[i * 2] = -S[i * 2];
        out[i * 2 + 1] = -S[i * 2 + 1];
    }
    out[6] = integrates ? 1.0 : 0.0;
    out[7] = P[0];
    out[8] = P[1];
    out[9] = m == 3 ? P[2] : 0.0;
    out[10] = P[m + 1];
    out[11] = m == 3 ? P[5] : 0.0;
    out[12] = m == 3 ? P[8] : 0.0;
    {
        double c[3][3] = {{0.0, -v[MOTOR_Kp_w], v[MOTOR_Ki_w]}, {1.0, 0.0, 0.0}, {0.0, 1.0, 0.0}};
        for (int g = 0; g < 3; ++g) {
            double q = 0.0;
            for (j = 0; j < m; ++j) {
                double cp = 0.0; /* (c @ Pi)_j */
                for (i = 0; i < m; ++i)
                    cp += c[g][i] * Pi[i * m + j];
                q += cp * c[g][j];
            }
            out[13 + g] = sqrt(q);
        }
    }
    return 1;
}

/* (re)build the linear data when the parameters it depends on changed (the tunable gains) */
static void build_linear(const double *v, motor_extra *ex)
{
    if (ex->built && ex->built_kp == v[MOTOR_Kp_w] && ex->built_ki == v[MOTOR_Ki_w] &&
        ex->built_vmax == v[MOTOR_v_max])
        return;
    for (int r = 0; r < 2; ++r) {
        lti_matrices(v, r, ex->A[r], ex->B[r]);
        ex->ell_ok[r] = ellipsoid(v, r, ex->A[r], ex->B[r], ex->ell[r]);
        ex->n_cache[r] = 0;
        ex->next_slot[r] = 0;
    }
    ex->built_kp = v[MOTOR_Kp_w];
    ex->built_ki = v[MOTOR_Ki_w];
    ex->built_vmax = v[MOTOR_v_max];
    ex->built = 1;
}

/* _Linear.discrete: (Phi, Gamma) of a regime over h, from expm([[A, B], [0, 0]] hq), hq = h
 * rounded to MOTOR_STEP_KEY_DIGITS significant digits (float(f"{h:.12e}")) */
static const disc *discrete(motor_extra *ex, int regime, double h)
{
    disc *cache = ex->cache[regime];
    int n = ex->n_cache[regime];
    for (int j = 0; j < n; ++j)
        if (cache[j].h == h)
            return &cache[j];
    {
        char buf[40];
        double hq, M[25], E[25];
        disc *slot;
        snprintf(buf, sizeof buf, "%.*e", MOTOR_STEP_KEY_DIGITS, h);
        hq = strtod(buf, NULL);
        memset(M, 0, sizeof M);
        for (int i = 0; i < 3; ++i) {
            for (int j = 0; j < 3; ++j)
                M[i * 5 + j] = ex->A[regime][i * 3 + j] * hq;
            M[i * 5 + 3] = ex->B[regime][i * 2] * hq;
            M[i * 5 + 4] = ex->B[regime][i * 2 + 1] * hq;
        }
        expm(5, M, E);
        if (n < N_CACHE) {
            slot = &cache[n];
            ex->n_cache[regime] = n + 1;
        } else {
            slot = &cache[ex->next_slot[regime]];
            ex->next_slot[regime] = (ex->next_slot[regime] + 1) % N_CACHE;
        }
        slot->h = h;
        for (int i = 0; i < 3; ++i) {
            for (int j = 0; j < 3; ++j)
                slot->phi[i * 3 + j] = E[i * 5 + j];
            slot->gam[i * 2] = E[i * 5 + 3];
            slot->gam[i * 2 + 1] = E[i * 5 + 4];
        }
        return slot;
    }
}

/* _Linear.drive: the applied voltage at speed w (the coasting check's clamp) */
static double lin_drive(const ctx *c, double w, double e)
{
    double v = c->open_loop ? c->u[3] : c->kp * (c->u[0] - w) + c->ki * e;
    if (c->limited) {
        const double up = c->supply == MOTOR_SUPPLY_BATTERY ? c->u[1] : c->v_max;
        v = v < 0.0 ? 0.0 : (v > up ? up : v);
    }
    return health_of(c->u) * v;
}

/* _Linear.coast: exact state after h on the current limit i = 0; 0 when it does not apply */
static int coast(const ctx *c, const double *x, double h, double *out)
{
    const double i = x[0], w = x[1], e = x[2];
    const int integrates = c->has_int && !c->open_loop;
    double w1;
    if (i > 0.0 || w <= 0.0 || integrates)
        return 0;
    w1 = w * exp(-(c->b_m / c->v[MOTOR_Jr]) * h);
    if (lin_drive(c, w, e) >= c->kemf * w || lin_drive(c, w1, e) >= c->kemf * w1)
        return 0;
    out[0] = i;
    out[1] = w1;
    out[2] = e;
    return 1;
}

/* _Linear.regime: the regime (or -1), the fixed voltage and the upper voltage limit at x */
static int regime_of(const ctx *c, const double *x, double *vf, double *v_up)
{
    const double *u = c->u;
    const int supply = c->supply;
    double vc;
    *v_up = supply == MOTOR_SUPPLY_BATTERY ? u[1] : (c->limited ? c->v_max : INFINITY);
    *vf = 0.0;
    if (c->open_loop) {
        double v = u[3];
        if (c->limited)
            v = v < 0.0 ? 0.0 : (v > *v_up ? *v_up : v);
        *vf = v;
        return MOTOR_REGIME_FIXED_V;
    }
    vc = c->kp * (u[0] - x[1]) + c->ki * x[2];
    if (vc >= *v_up) {
        *vf = *v_up;
        return MOTOR_REGIME_FIXED_V;
    }
    if (vc > 0.0 || !c->limited)
        return MOTOR_REGIME_INTERIOR;
    return -1;
}

/* _Linear.whole: the exact state after span if the ellipsoid check proves the regime holds */
static int whole(const ctx *c, const double *x, double span, double *out)
{
    double vf, v_up;
    const int regime = regime_of(c, x, &vf, &v_up);
    const double *el, *f;
    double wc, i, w, e, iss, wss, ess, d0, d1, d2, q, r, ri;
    if (regime < 0 || !c->ex->ell_ok[regime])
        return 0;
    el = c->ex->ell[regime];
    wc = c->u[0];
    i = x[0];
    w = x[1];
    e = x[2];
    iss = el[0] * wc + el[1] * vf;
    wss = el[2] * wc + el[3] * vf;
    d0 = i - iss;
    d1 = w - wss;
    if (el[6] != 0.0) {
        ess = el[4] * wc + el[5] * vf;
        d2 = e - ess;
    } else {
        ess = e;
        d2 = 0.0;
    }
    q = (el[7] * d0 * d0 + el[10] * d1 * d1 + el[12] * d2 * d2 +
         2.0 * (el[8] * d0 * d1 + el[9] * d0 * d2 + el[11] * d1 * d2));
    r = q > 0.0 ? sqrt(q) : 0.0;
    ri = el[14] * r;
    if (iss - ri <= 0.0 || (c->clamp && iss + ri >= c->u[2]) || wss - el[15] * r <= 0.0)
        return 0;
    if (!c->open_loop) {
        const double vss = c->kp * (wc - wss) + c->ki * ess;
        const double rv = el[13] * r;
        if (regime == MOTOR_REGIME_INTERIOR) {
            if (c->limited && (vss - rv <= 0.0 || vss + rv >= v_up))
                return 0;
        } else if (vss - rv < v_up) {
            return 0;
        }
    }
    f = discrete(c->ex, regime, span)->phi;
    out[0] = iss + f[0] * d0 + f[1] * d1 + f[2] * d2;
    out[1] = wss + f[3] * d0 + f[4] * d1 + f[5] * d2;
    out[2] = ess + f[6] * d0 + f[7] * d1 + f[8] * d2;
    return 1;
}

/* _Linear.clamped: the exact state after h on the current clamp (i > i_avail, the rotor sees
 * the constant current i_avail); 0 unless it holds at both ends and in between */
static int clamped(const ctx *c, const double *x, double h, double *out)
{
    const double *u = c->u;
    const double ia = u[2], i0 = x[0], w0 = x[1], e = x[2];
    const int integrates = c->has_int && !c->open_loop;
    double a, wss, decay, w1, wint, health, vint, g, kemf, ri, inv_l, i1, di0, di1;
    if (!c->clamp || !(i0 > ia) || !(ia >= 0.0) || integrates || w0 < 0.0)
        return 0;
    a = c->b_m / c->v[MOTOR_Jr];
    wss = c->kt * ia / c->b_m;
    decay = exp(-a * h);
    w1 = wss + (w0 - wss) * decay;
    wint = wss * h - (w0 - wss) * expm1(-a * h) / a; /* int_0^h w dt */
    health = health_of(u);
    if (c->open_loop) {
        vint = lin_drive(c, w0, e) * h;
        g = 0.0;
    } else {
        const double kp = c->kp, wc = u[0];
        const double vc0 = kp * (wc - w0), vc1 = kp * (wc - w1);
        const double up = c->supply == MOTOR_SUPPLY_BATTERY ? u[1] : c->v_max;
        if (!c->limited || (0.0 < vc0 && vc0 < up && 0.0 < vc1 && vc1 < up)) {
            g = health * kp; /* V = g*(w_cmd - w) */
            vint = g * (wc * h - wint);
        } else if ((vc0 >= up && vc1 >= up) || (vc0 <= 0.0 && vc1 <= 0.0)) {
            vint = lin_drive(c, w0, e) * h;
            g = 0.0;
        } else {
            return 0;
        }
    }
    kemf = c->kemf;
    ri = c->r * ia;
    inv_l = c->inv_l;
    i1 = i0 + (vint - kemf * wint - ri * h) * inv_l;
    if (!(i1 > ia))
        return 0;
    if (g == 0.0) {
        const double v = vint / h;
        di0 = v - kemf * w0 - ri;
        di1 = v - kemf * w1 - ri;
    } else {
        di0 = g * (u[0] - w0) - kemf * w0 - ri;
        di1 = g * (u[0] - w1) - kemf * w1 - ri;
    }
    if (di0 < 0.0 && 0.0 < di1)
        return 0; /* i falls, then rises: its minimum lies inside */
    out[0] = i1;
    out[1] = w1;
    out[2] = e;
    return 1;
}

/* _Linear.substep: the exact state after h if the regime holds strictly at both ends */
static int substep(const ctx *c, const double *x, double h, double *out)
{
    const double i = x[0], w = x[1], e = x[2];
    double vf, v_up, i1, w1, e1, wc;
    int regime;
    const disc *dd;
    const double *f, *g;
    if (i <= 0.0 || w <= 0.0 || (c->clamp && i >= c->u[2]))
        return 0;
    regime = regime_of(c, x, &vf, &v_up);
    if (regime < 0)
        return 0;
    dd = discrete(c->ex, regime, h);
    f = dd->phi;
    g = dd->gam;
    wc = c->u[0];
    i1 = f[0] * i + f[1] * w + f[2] * e + g[0] * wc + g[1] * vf;
    w1 = f[3] * i + f[4] * w + f[5] * e + g[2] * wc + g[3] * vf;
    e1 = f[6] * i + f[7] * w + f[8] * e + g[4] * wc + g[5] * vf;
    if (i1 <= 0.0 || w1 <= 0.0 || (c->clamp && i1 >= c->u[2]))
        return 0;
    if (!c->open_loop) {
        const double vc = c->kp * (wc - w1) + c->ki * e1;
        if (regime == MOTOR_REGIME_INTERIOR) {
            if (c->limited && (vc <= 0.0 || vc >= v_up))
                return 0;
        } else if (vc < v_up) {
            return 0;
        }
    }
    out[0] = i1;
    out[1] = w1;
    out[2] = e1;
    return 1;
}

/* Motor.integrate */
static void integrate(ctx *c, double t, double *x, double span)
{
    const double h_int = c->v[MOTOR_h_int];
    int64_t n;
    double health, hs, xn[NX], vw[MOTOR_N_VARS];
    ctx cw;
    const ctx *cx;
    if (c->v[MOTOR_exact_linear] == 0.0) {
        n = qs_substeps(span, h_int);
        qs_rk4_substeps(derivatives, constrain, c, t, x, NX, n, span / (double)n);
        return;
    }
    /* a weak drive (0 < health < 1) is the nominal motor with Kp_w, Ki_w, v_max and the
     * commanded voltages scaled by health (Motor.integrate): its own linear data */
    health = health_of(c->u);
    if (health == MOTOR_HEALTHY) {
        build_linear(c->v, c->ex);
        cx = c;
    } else if (health > 0.0) {
        memcpy(vw, c->v, sizeof vw);
        vw[MOTOR_Kp_w] = c->v[MOTOR_Kp_w] * health;
        vw[MOTOR_Ki_w] = c->v[MOTOR_Ki_w] * health;
        vw[MOTOR_v_max] = c->v[MOTOR_v_max] * health;
        vw[MOTOR_v_batt] = health * c->u[1];
        vw[MOTOR_v_cmd] = health * c->u[3];
        vw[MOTOR_health] = MOTOR_HEALTHY;
        constants(&cw, vw);
        cw.ex = c->ex;
        build_linear(vw, cw.ex);
        cx = &cw;
    } else {
        cx = NULL; /* a dead drive: coasting, the clamp, RK4 */
    }
    if (x[0] > 0.0 ? ((cx && whole(cx, x, span, xn)) || clamped(c, x, span, xn))
                   : coast(c, x, span, xn)) {
        memcpy(x, xn, sizeof xn);
        return;
    }
    n = qs_substeps(span, h_int);
    hs = span / (double)n;
    for (int64_t j = 0; j < n; ++j) {
        if (x[0] > 0.0 ? ((cx && substep(cx, x, hs, xn)) || clamped(c, x, hs, xn))
                       : coast(c, x, hs, xn))
            memcpy(x, xn, sizeof xn);
        else
            qs_rk4(derivatives, constrain, c, t + (double)j * hs, x, NX, hs);
    }
}

static void outputs(double *v, void *extra, double t)
{
    ctx c;
    double volt, i_out;
    (void)t;
    constants(&c, v);
    c.ex = (motor_extra *)extra;
    drive_out(&c, v[MOTOR_i], v[MOTOR_w], v[MOTOR_e_int], &volt, &i_out);
    v[MOTOR_omega] = v[MOTOR_w];
    v[MOTOR_current] = i_out;
    v[MOTOR_voltage] = volt;
}

/* ---- Motor.validate_params: the RK4 sub-steps must be able to follow the dynamics ------- */
typedef struct cplx {
    double re, im;
} cplx;

/* The roots of x^2 - sum*x + prod (a complex pair with the positive imaginary part first, as
 * LAPACK orders them). */
static void quadratic_roots(double sum, double prod, cplx *out)
{
    const double half = 0.5 * sum;
    const double disc = half * half - prod;
    if (disc < 0.0) {
        const double im = sqrt(-disc);
        out[0].re = half;
        out[0].im = im;
        out[1].re = half;
        out[1].im = -im;
    } else {
        const double q = half + copysign(sqrt(disc), half);
        out[0].re = q;
        out[0].im = 0.0;
        out[1].re = q != 0.0 ? prod / q : 0.0;
        out[1].im = 0.0;
    }
}

/* The eigenvalues of an lti_matrices A (row-major 3 x 3; A[1][2] = A[2][0] = A[2][2] = 0):
 * the roots of x^3 - (a + e) x^2 + (a e - b d) x + c d s, with a, b, c the first row, d, e
 * the second and -s = A[2][1]. */
static void eigenvalues3(const double *A, cplx *out)
{
    const double a = A[0], b = A[1], c = A[2], d = A[3], e = A[4], s = -A[7];
    const double c2 = -(a + e), c1 = a * e - b * d, c0 = c * d * s;
    double r;
    int k;
    if (c0 == 0.0) { /* one root 0, the other two those of the 2 x 2 block */
        quadratic_roots(a + e, c1, out);
        out[2].re = 0.0;
        out[2].im = 0.0;
        return;
    }
    { /* the real root: Cardano's estimate, polished by Newton's iteration */
        const double p = c1 - c2 * c2 / 3.0;
        const double q = 2.0 * c2 * c2 * c2 / 27.0 - c2 * c1 / 3.0 + c0;
        const double delta = q * q / 4.0 + p * p * p / 27.0;
        if (delta >= 0.0) {
            const double sq = sqrt(delta);
            r = cbrt(-q / 2.0 + sq) + cbrt(-q / 2.0 - sq) - c2 / 3.0;
        } else {
            const double m = 2.0 * sqrt(-p / 3.0);
            r = m * cos(acos(3.0 * q / (p * m)) / 3.0) - c2 / 3.0;
        }
        for (k = 0; k < 8; ++k) {
            const double f = ((r + c2) * r + c1) * r + c0;
            const double df = (3.0 * r + 2.0 * c2) * r + c1;
            double next;
            if (df == 0.0)
                break;
            next = r - f / df;
            if (next == r)
                break;
            r = next;
        }
    }
    /* the other two: sum -(c2 + r), product -c0 / r */
    quadratic_roots(-(c2 + r), -c0 / r, out);
    out[2].re = r;
    out[2].im = 0.0;
}

/* motor._fast_eigenvalues: -b_m/Jr, then the eigenvalues of both regimes (-inf for a regime
 * whose matrix is not finite); returns their number */
static int fast_eigenvalues(const double *v, cplx *out)
{
    int n = 0;
    out[n].re = -v[MOTOR_b_m] / v[MOTOR_Jr];
    out[n++].im = 0.0;
    for (int regime = MOTOR_REGIME_INTERIOR; regime <= MOTOR_REGIME_FIXED_V; ++regime) {
        double A[9], B[6];
        int finite = 1;
        lti_matrices(v, regime, A, B);
        for (int j = 0; j < 9; ++j)
            finite = finite && isfinite(A[j]);
        if (finite) {
            eigenvalues3(A, out + n);
            n += 3;
        } else {
            out[n].re = -INFINITY;
            out[n++].im = 0.0;
        }
    }
    return n;
}

/* motor._rk4_stable: |1 + z + z^2/2 + z^3/6 + z^4/24| <= 1 + 1e-12, z = h*lambda, for every
 * lambda with a negative real part (Python's complex arithmetic, operation for operation) */
static int rk4_stable(const cplx *lam, int n, double h)
{
    for (int j = 0; j < n; ++j) {
        double zr, zi, wr, wi, t;
        if (!(lam[j].re < 0.0)) {
            if (isinf(lam[j].re) || isnan(lam[j].re))
                return 0;
            continue;
        }
        zr = h * lam[j].re - 0.0 * lam[j].im; /* h * lam: (h + 0j) * lam */
        zi = h * lam[j].im + 0.0 * lam[j].re;
        wr = 1.0 / 6.0 + zr / 24.0; /* 1/6 + z/24 */
        wi = zi / 24.0;
        t = zr * wr - zi * wi; /* 0.5 + z*w */
        wi = zr * wi + zi * wr;
        wr = 0.5 + t;
        t = zr * wr - zi * wi; /* 1 + z*w */
        wi = zr * wi + zi * wr;
        wr = 1.0 + t;
        t = zr * wr - zi * wi; /* 1 + z*w */
        wi = zr * wi + zi * wr;
        wr = 1.0 + t;
        if (hypot(wr, wi) > 1.0 + 1e-12)
            return 0;
    }
    return 1;
}

/* motor._largest_stable_step: the largest h (to 1 %) rk4_stable accepts (bisection in log h) */
static double largest_stable_step(const cplx *lam, int n)
{
    double lo = 1e-300, hi = 1.0;
    for (int j = 0; j < n; ++j)
        if (!isfinite(lam[j].re) || !isfinite(lam[j].im))
            return 0.0;
    if (n == 0)
        return 0.0;
    for (int k = 0; k < 200; ++k) {
        const double mid = sqrt(lo * hi);
        if (rk4_stable(lam, n, mid))
            lo = mid;
        else
            hi = mid;
        if (hi / lo < 1.01)
            break;
    }
    return lo;
}

/* units.check_params, then Motor.validate_params: h_int at most H_INT_MAX, and RK4 sub-steps
 * of h_int stable on every eigenvalue of the linear regimes */
static int check_params(const double *v, char *msg, size_t len)
{
    cplx lam[7];
    int n, best = 0;
    char L[64], R[64], Jr[64], Kp[64], h[64];
    if (qs_check_params(&MOTOR_PARAMS, v, msg, len))
        return 1;
    qs_format_double(h, sizeof h, v[MOTOR_h_int]);
    if (v[MOTOR_h_int] > MOTOR_H_INT_MAX) {
        snprintf(msg, len, MOTOR_REFUSE_H_INT, h);
        return 1;
    }
    n = fast_eigenvalues(v, lam);
    if (rk4_stable(lam, n, v[MOTOR_h_int]))
        return 0;
    for (int j = 1; j < n; ++j) /* max(lambdas, key=abs): the first of the largest */
        if (hypot(lam[j].re, lam[j].im) > hypot(lam[best].re, lam[best].im))
            best = j;
    qs_format_double(L, sizeof L, v[MOTOR_L]);
    qs_format_double(R, sizeof R, v[MOTOR_R]);
    qs_format_double(Jr, sizeof Jr, v[MOTOR_Jr]);
    qs_format_double(Kp, sizeof Kp, v[MOTOR_Kp_w]);
    snprintf(msg, len, MOTOR_REFUSE_UNSTABLE, L, R, Jr, Kp, h, v[MOTOR_L] / v[MOTOR_R],
             lam[best].re, lam[best].im, largest_stable_step(lam, n));
    return 1;
}

static int initialize(double *v, void *extra, double t0, char *msg, size_t len)
{
    motor_extra *ex = (motor_extra *)extra;
    if (check_params(v, msg, len))
        return 1;
    memset(ex, 0, sizeof *ex);
    v[MOTOR_i] = 0.0;
    v[MOTOR_w] = 0.0;
    v[MOTOR_e_int] = 0.0;
    outputs(v, extra, t0);
    return 0;
}

static int step(double *v, void *extra, double t, double h, char *msg, size_t len)
{
    ctx c;
    double x[NX];
    const double t_end = t + h;
    constants(&c, v);
    c.ex = (motor_extra *)extra;
    memcpy(x, v + X0, sizeof x);
    integrate(&c, t, x, t_end - t);
    memcpy(v + X0, x, sizeof x);
    outputs(v, extra, t_end);
    return qs_check_results(v, MOTOR_omega, MOTOR_voltage, MOTOR_NAMES, t_end, msg, len) ||
           qs_check_results(v, X0, X0 + NX - 1, MOTOR_NAMES, t_end, msg, len);
}

/* Model.step_refusal: the RK4 sub-steps of h_int (Motor.substep_for) */
static int check_step(const double *v, double h, char *msg, size_t len)
{
    return qs_check_inner(h, v[MOTOR_h_int], MOTOR_MAX_INNER_STEPS, MOTOR_REFUSE_STEP, msg, len);
}

const qs_model QS_MODEL_MOTOR = {"Motor", MOTOR_N_VARS, sizeof(motor_extra), initialize,
                                 step,    outputs,      check_step};
