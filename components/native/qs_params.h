/* qs_params.h: the generic parameter checks of quadsim.components.units.check_params in C,
 * with the words of its messages (ParameterError's), over the tables that quadsim.fmus.native
 * generates from the Params field metadata into each twin's <name>_data.h. Used by the FMI
 * wrappers through qs_instance.h (at the exit of initialisation, a tunable parameter set in
 * the step state) and by every twin's initialize() before its own checks (the model's
 * validate_params), so a twin compiled without a wrapper refuses the same values with the
 * same words. C99, header only. */
#ifndef QS_PARAMS_H
#define QS_PARAMS_H

#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>

#include "qs_base.h" /* qs_format_double */

/* Per variable (value reference 0 .. n_vars - 1): type R(eal) I(nteger) B(oolean) E(num)
 * S(tring); causality (only 'p', parameter, is checked); the constraint '+' (> 0), '0' (>= 0)
 * or '.' (none; every Real parameter must be finite); NULL or the allowed values of an
 * integer choice ("0,1") and their text ("0 (x), 1 (+)"); the range [minimum, maximum]
 * (-INFINITY / INFINITY: no bound) and NULL (no range) or the refusal's text after
 * "parameter <name> = <value>" (units.range_text). NULL tables: no such checks. */
typedef struct qs_param_table {
    size_t n_vars;
    const char *type;
    const char *causality;
    const char *const *names;
    const char *constraint;
    const char *const *options;
    const char *const *option_text;
    const double *minimum;
    const double *maximum;
    const char *const *range_text;
} qs_param_table;

/* Is value one of the comma-separated integers of list? */
static inline int qs_in_options(const char *list, double value)
{
    const char *p = list;
    while (*p) {
        char *end;
        long long k = strtoll(p, &end, 10);
        if (end == p)
            return 0;
        if ((double)k == value)
            return 1;
        p = (*end == ',') ? end + 1 : end;
    }
    return 0;
}

/* Is parameter vr's value x outside its [min, max]? */
static inline int qs_out_of_range(const qs_param_table *t, size_t vr, double x)
{
    return t->range_text != NULL && t->range_text[vr] != NULL &&
           (x < t->minimum[vr] || x > t->maximum[vr]);
}

/* units.check_params on array v, in its order for each parameter: finite, sign, choice,
 * range. Nonzero with the message (without the instance's prefix) on the first refusal. */
static inline int qs_check_params(const qs_param_table *t, const double *v, char *msg, size_t len)
{
    size_t vr;
    char num[64];
    for (vr = 0; vr < t->n_vars; ++vr) {
        double x = v[vr];
        char type = t->type[vr];
        if (t->causality[vr] != 'p')
            continue;
        if (type == 'R') {
            char k = t->constraint ? t->constraint[vr] : '.';
            qs_format_double(num, sizeof num, x);
            if (!isfinite(x)) {
                snprintf(msg, len, "parameter %s = %s is not a finite number", t->names[vr], num);
                return 1;
            }
            if (k == '+' && !(x > 0.0)) {
                snprintf(msg, len, "parameter %s = %s must be > 0", t->names[vr], num);
                return 1;
            }
            if (k == '0' && !(x >= 0.0)) {
                snprintf(msg, len, "parameter %s = %s must be >= 0", t->names[vr], num);
                return 1;
            }
            if (qs_out_of_range(t, vr, x)) {
                snprintf(msg, len, "parameter %s = %s%s", t->names[vr], num, t->range_text[vr]);
                return 1;
            }
        } else if (type == 'I' || type == 'E') {
            if (t->options && t->options[vr] && !qs_in_options(t->options[vr], x)) {
                snprintf(msg, len, "parameter %s = %lld is not one of %s", t->names[vr],
                         (long long)x, t->option_text[vr] ? t->option_text[vr] : "");
                return 1;
            }
            if (qs_out_of_range(t, vr, x)) {
                snprintf(msg, len, "parameter %s = %lld%s", t->names[vr], (long long)x,
                         t->range_text[vr]);
                return 1;
            }
        }
    }
    return 0;
}

#endif
