/* qs_noise.h: the project's random generator in C, the twin of components/noise.py (whose
 * docstring defines it step by step): SplitMix64 seeding, xoshiro256** 64-bit integers,
 * uniforms (x >> 11) * 2^-53, standard normals by Marsaglia's polar method with qs_log (a
 * logarithm written with + - * / and frexp only, so no libm difference can enter). Every
 * operation is integer arithmetic or a correctly rounded IEEE double operation in the same
 * order as the Python, so the same seed gives the same doubles. Floating-point contraction
 * (fused multiply-add) would change the rounding: it is switched off below (GCC in C99 mode
 * does not contract; clang honours the pragma). C99, header only, no pointers in the state
 * (it lives in a model's `extra` block and is copied with the FMU state). */
#ifndef QS_NOISE_H
#define QS_NOISE_H

#include <math.h>
#include <stdint.h>

#ifdef __clang__
#pragma STDC FP_CONTRACT OFF
#endif

typedef struct qs_noise {
    uint64_t s[4];     /* xoshiro256** state */
    double spare;      /* the second normal of the last polar pair */
    int32_t has_spare; /* 1 when `spare` is the next normal */
    int32_t pad;
} qs_noise;

static inline uint64_t qs_rotl64(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

/* SplitMix64: four outputs from `seed` are the xoshiro256** state. */
static inline void qs_noise_seed(qs_noise *g, uint64_t seed)
{
    uint64_t s = seed;
    for (int j = 0; j < 4; ++j) {
        uint64_t z;
        s += UINT64_C(0x9E3779B97F4A7C15);
        z = s;
        z = (z ^ (z >> 30)) * UINT64_C(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)) * UINT64_C(0x94D049BB133111EB);
        g->s[j] = z ^ (z >> 31);
    }
    g->spare = 0.0;
    g->has_spare = 0;
    g->pad = 0;
}

/* xoshiro256**: the next 64-bit output. */
static inline uint64_t qs_noise_u64(qs_noise *g)
{
    uint64_t *s = g->s;
    const uint64_t r = qs_rotl64(s[1] * 5, 7) * 9;
    const uint64_t t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = qs_rotl64(s[3], 45);
    return r;
}

/* Uniform on [0, 1), exact: the top 53 bits times 2^-53. */
static inline double qs_noise_uniform(qs_noise *g)
{
    return (double)(qs_noise_u64(g) >> 11) * (1.0 / 9007199254740992.0);
}

/* log(x) for a positive normal double (noise.qs_log): x = m*2^e, m in [sqrt(1/2), sqrt(2)),
 * log(m) = 2*atanh((m - 1)/(m + 1)) by its Taylor series to z^23. */
static inline double qs_log(double x)
{
    int e;
    double m = frexp(x, &e);
    if (m < 0.70710678118654752440) {
        m = m * 2.0;
        e -= 1;
    }
    {
        const double f = m - 1.0;
        const double z = f / (m + 1.0);
        const double w = z * z;
        const double p =
            w *
            (1.0 / 3.0 +
             w * (1.0 / 5.0 +
                  w * (1.0 / 7.0 +
                       w * (1.0 / 9.0 +
                            w * (1.0 / 11.0 +
                                 w * (1.0 / 13.0 +
                                      w * (1.0 / 15.0 +
                                           w * (1.0 / 17.0 +
                                                w * (1.0 / 19.0 +
                                                     w * (1.0 / 21.0 + w * (1.0 / 23.0)))))))))));
        const double r = 2.0 * z + 2.0 * (z * p);
        const double fe = (double)e;
        return fe * 6.93147180369123816490e-01 + (fe * 1.90821492927058770002e-10 + r);
    }
}

/* The next standard normal deviate (polar method; the pair's second value is kept). */
static inline double qs_noise_normal(qs_noise *g)
{
    double u, v, s, f;
    if (g->has_spare) {
        g->has_spare = 0;
        return g->spare;
    }
    do {
        const uint64_t a = qs_noise_u64(g);
        const uint64_t b = qs_noise_u64(g);
        u = 2.0 * ((double)(a >> 11) * (1.0 / 9007199254740992.0)) - 1.0;
        v = 2.0 * ((double)(b >> 11) * (1.0 / 9007199254740992.0)) - 1.0;
        s = u * u + v * v;
    } while (s >= 1.0 || s == 0.0);
    f = sqrt((-2.0 * qs_log(s)) / s);
    g->spare = v * f;
    g->has_spare = 1;
    return u * f;
}

#endif
