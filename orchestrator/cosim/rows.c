/* rows.c: the text of the CSV results rows, outside Python's loop.
 *
 * qs_format_rows writes rows of float64 values as CSV lines, each value as C's "%.17g" writes
 * it (17 significant digits, correctly rounded: every float64 reads back to the same bits),
 * with ".0" appended to a value that would have neither a '.' nor an exponent ("0" becomes
 * "0.0"), so that readers infer a float column; NaN is "nan", infinities "inf" and "-inf" (the
 * text Python's "%.17g" gives).
 *
 * The 17 digits of a value between 1e-11 and 1e17 in magnitude are exact: the value times
 * 10^p (p <= 27) is its 53-bit significand times 5^p, in 128-bit integers, times a power of
 * two, rounded to nearest with ties to even as printf rounds. Other values are scaled in long
 * double (64-bit significand on x86-64: a relative error below 3 * 2^-64, under 0.02 in the
 * 17th digit); one whose rounding that error could change (the fraction within 0.025 of one
 * half, or the digits at a power of ten's edge) is written by snprintf instead, so the text is
 * always that of "%.17g". Where neither 128-bit integers nor a long double wider than double
 * exist, every value goes to snprintf.
 *
 * C99, libm only. Built with loop.c by quadsim.orchestrator.cosim.compiled.
 */
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#define QS_DIGITS 17
#define QS_POW_MIN (-400)
#define QS_POW_MAX 400

static const char pairs[] = "00010203040506070809101112131415161718192021222324252627282930313233"
                            "34353637383940414243444546474849505152535455565758596061626364656667"
                            "6869707172737475767778798081828384858687888990919293949596979899";
static long double pow10_table[QS_POW_MAX - QS_POW_MIN + 1];
static int pow10_ready = 0;

static void init_pow10(void)
{
    for (int p = QS_POW_MIN; p <= QS_POW_MAX; p++) {
        pow10_table[p - QS_POW_MIN] = powl(10.0L, (long double)p);
    }
    pow10_ready = 1;
}

/* "%.17g" through snprintf, plus ".0" where needed; returns the length */
static int slow_value(double x, char *out)
{
    int n = snprintf(out, 32, "%.17g", x);
    if (strpbrk(out, ".eni") == NULL) {
        out[n++] = '.';
        out[n++] = '0';
        out[n] = '\0';
    }
    return n;
}

/* the 17 digits of n (10^16 <= n < 10^17) into d */
static void put_digits(unsigned long long n, char *d)
{
    unsigned hi = (unsigned)(n / 100000000u), lo = (unsigned)(n % 100000000u);
    for (int i = QS_DIGITS - 2; i >= 9; i -= 2) { /* 8 digits, two at a time */
        memcpy(d + i, pairs + 2 * (lo % 100u), 2);
        lo /= 100u;
    }
    for (int i = 7; i >= 1; i -= 2) { /* 9 digits */
        memcpy(d + i, pairs + 2 * (hi % 100u), 2);
        hi /= 100u;
    }
    d[0] = (char)('0' + hi);
}

#if defined(__SIZEOF_INT128__)
/* The 17 digits of |x| (normal, 1e-11 < |x| < 1e17) exactly: |x| = m 2^q and
 * |x| 10^p = m 5^p 2^(q+p), with m 5^p in 128 bits for p <= 27; rounded to nearest, ties to
 * even (as printf rounds). 0 when p is out of that range. */
static int digits17_exact(unsigned long long m, int q, int k, char *d, int *exponent)
{
    static const unsigned long long pow5[28] = {1ull,
                                                5ull,
                                                25ull,
                                                125ull,
                                                625ull,
                                                3125ull,
                                                15625ull,
                                                78125ull,
                                                390625ull,
                                                1953125ull,
                                                9765625ull,
                                                48828125ull,
                                                244140625ull,
                                                1220703125ull,
                                                6103515625ull,
                                                30517578125ull,
                                                152587890625ull,
                                                762939453125ull,
                                                3814697265625ull,
                                                19073486328125ull,
                                                95367431640625ull,
                                                476837158203125ull,
                                                2384185791015625ull,
                                                11920928955078125ull,
                                                59604644775390625ull,
                                                298023223876953125ull,
                                                1490116119384765625ull,
                                                7450580596923828125ull};
    const unsigned long long lo17 = 10000000000000000ull, hi17 = 100000000000000000ull;
    for (int tries = 0; tries < 4; tries++) {
        int p = QS_DIGITS - 1 - k;
        if (p < 0 || p > 27) {
            return 0;
        }
        unsigned __int128 prod = (unsigned __int128)m * pow5[p];
        int s = q + p;
        unsigned long long n;
        int up = 0;
        if (s >= 0) {
            if (s > 8 || (prod << s) >= hi17) {
                k++;
                continue;
            }
            n = (unsigned long long)(prod << s);
        } else {
            int sh = -s;
            if (sh >= 120 || (prod >> sh) < lo17) {
                k--;
                continue;
            }
            unsigned __int128 whole = prod >> sh;
            if (whole >= hi17) {
                k++;
                continue;
            }
            unsigned __int128 rem = prod - (whole << sh), half = (unsigned __int128)1 << (sh - 1);
            n = (unsigned long long)whole;
            up = rem > half || (rem == half && (n & 1u));
        }
        if (n < lo17) {
            k--;
            continue;
        }
        n += (unsigned long long)up;
        if (n == hi17) {
            n = lo17;
            k++;
        }
        put_digits(n, d);
        *exponent = k;
        return 1;
    }
    return 0;
}
#endif

/* the 17 digits of |x| (finite, nonzero) into d, and the decimal exponent; 0 when the fast
 * path cannot be sure of the rounding */
static int digits17(double ax, char *d, int *exponent)
{
    union {
        double d;
        unsigned long long u;
    } bits = {ax};
    int e2 = (int)((bits.u >> 52) & 0x7ff) - 1022; /* frexp's exponent (normal values) */
    if (e2 == -1022) {
        frexp(ax, &e2); /* subnormal */
    }
    int k = (e2 - 1) * 78913 / 262144; /* floor((e2 - 1) log10 2), e2 - 1 >= 0 */
    if (e2 - 1 < 0) {
        k = -((-(e2 - 1) * 78913 + 262143) / 262144);
    }
#if defined(__SIZEOF_INT128__)
    if (((bits.u >> 52) & 0x7ff) != 0) { /* normal: m 2^q, m of 53 bits */
        unsigned long long m = (bits.u & 0xfffffffffffffull) | (1ull << 52);
        int q = (int)((bits.u >> 52) & 0x7ff) - 1075;
        if (digits17_exact(m, q, k, d, exponent)) {
            return 1;
        }
    }
#endif
    for (int tries = 0; tries < 3; tries++) {
        int p = QS_DIGITS - 1 - k;
        if (p < QS_POW_MIN || p > QS_POW_MAX) {
            return 0;
        }
        long double y = (long double)ax * pow10_table[p - QS_POW_MIN];
        if (y >= 1e17L - 0.5L) {
            k++;
            continue;
        }
        if (y < 1e16L - 0.5L) {
            k--;
            continue;
        }
        if (y >= 1e17L - 1.0L || y < 1e16L) {
            return 0; /* at a power of ten's edge */
        }
        unsigned long long n = (unsigned long long)y; /* y > 0: truncation is the floor */
        long double frac = y - (long double)n;
        if (frac > 0.475L && frac < 0.525L) {
            return 0;
        }
        n += frac > 0.5L ? 1u : 0u;
        put_digits(n, d);
        *exponent = k;
        return 1;
    }
    return 0;
}

/* the text of the digits d (17, trailing zeros dropped) at decimal exponent x, as %.17g lays
 * them out (fixed for -4 <= x < 17, else d.ddde+xx), a '.0' where no '.' or exponent */
static int lay_out(const char *d, int x, char *out)
{
    int nd = QS_DIGITS;
    while (nd > 1 && d[nd - 1] == '0') {
        nd--;
    }
    char *p = out;
    if (x >= -4 && x < QS_DIGITS) {
        if (x >= 0) {
            for (int i = 0; i <= x; i++) {
                *p++ = i < nd ? d[i] : '0';
            }
            *p++ = '.';
            if (nd > x + 1) {
                memcpy(p, d + x + 1, (size_t)(nd - x - 1));
                p += nd - x - 1;
            } else {
                *p++ = '0';
            }
        } else {
            *p++ = '0';
            *p++ = '.';
            for (int i = 0; i < -x - 1; i++) {
                *p++ = '0';
            }
            memcpy(p, d, (size_t)nd);
            p += nd;
        }
    } else {
        *p++ = d[0];
        if (nd > 1) {
            *p++ = '.';
            memcpy(p, d + 1, (size_t)(nd - 1));
            p += nd - 1;
        }
        *p++ = 'e';
        *p++ = x < 0 ? '-' : '+';
        int ax = x < 0 ? -x : x;
        if (ax >= 100) {
            *p++ = (char)('0' + ax / 100);
        }
        *p++ = (char)('0' + ax / 10 % 10);
        *p++ = (char)('0' + ax % 10);
    }
    return (int)(p - out);
}

/* one value's text at out (at most 32 bytes); returns its length */
static int format_value(double x, char *out)
{
    if (isnan(x)) {
        memcpy(out, "nan", 3);
        return 3;
    }
    if (isinf(x)) {
        if (x < 0) {
            memcpy(out, "-inf", 4);
            return 4;
        }
        memcpy(out, "inf", 3);
        return 3;
    }
    int neg = signbit(x) != 0;
    char *p = out;
    if (neg) {
        *p++ = '-';
    }
    if (x == 0.0) {
        memcpy(p, "0.0", 3);
        return neg + 3;
    }
    char d[QS_DIGITS];
    int e10;
    if (LDBL_MANT_DIG < 64 || !digits17(fabs(x), d, &e10)) {
        return slow_value(x, out);
    }
    return neg + lay_out(d, e10, p);
}

/* Rows 0 .. n_rows-1 of a column-major block (value j of row i at block[j * stride + i],
 * width values a row) as CSV lines into out (at least 32 * width * n_rows bytes); returns the
 * bytes written. */
long qs_format_rows(const double *block, long width, long n_rows, long stride, char *out)
{
    if (!pow10_ready) {
        init_pow10();
    }
    char *p = out;
    for (long i = 0; i < n_rows; i++) {
        for (long j = 0; j < width; j++) {
            p += format_value(block[j * stride + i], p);
            *p++ = ',';
        }
        if (width > 0) {
            p[-1] = '\n';
        } else {
            *p++ = '\n';
        }
    }
    return (long)(p - out);
}
