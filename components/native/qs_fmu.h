/* qs_fmu.h: what the generic FMI 2.0 wrapper (fmi2_wrapper.c) knows about the one FMU it is
 * compiled into. C99, no Python.
 *
 * The FMU build (quadsim.fmus.native.build_native) writes a small glue file, qs_fmu_glue.c,
 * into each FMU's sources/: it includes the twin's generated <name>_vr.h and defines
 *
 *     const qs_fmu QS_FMU = { &QS_MODEL_<NAME>, "<guid>", <NAME>_N_VARS, <NAME>_START, ... };
 *
 * so the wrapper, the twin and the glue compile with no -D flag: any tool compiles every .c
 * file of sources/ together (the <SourceFiles> of the model description) with sources/ on the
 * include path.
 */
#ifndef QS_FMU_H
#define QS_FMU_H

#include <stddef.h>

#include "qs_model.h"

typedef struct qs_fmu {
    const qs_model *model;
    const char *guid;         /* the model description's guid, checked at instantiation */
    size_t n_vars;            /* variables, value references 0 .. n_vars - 1 */
    const double *start;      /* start value per variable (NaN: none) */
    const char *type;         /* per variable: R(eal) I(nteger) B(oolean) E(num) S(tring) */
    const char *causality;    /* p(arameter) c(alculated) i(nput) o(utput) l(ocal)
                                 t (independent) */
    const char *variability;  /* k(onstant) f(ixed) t(unable) d(iscrete) c(ontinuous) */
    const char *const *names; /* variable names, for messages */
    /* The generic parameter checks of quadsim.components.units.check_params, per variable:
     * '+' must be > 0, '0' must be >= 0, '.' no sign constraint (every Real parameter must
     * be finite), then the range below. */
    const char *constraint;
    /* Integer choices: per variable NULL or the allowed values ("0,1") and their text for the
     * message ("0 (x), 1 (+)"). */
    const char *const *options;
    const char *const *option_text;
    /* Ranges (units.si(min=, max=), units.choice(min=, max=)): per variable the smallest and
     * largest value allowed (-INFINITY / INFINITY: no bound) and NULL (no range) or the text
     * of the refusal after "parameter <name> = <value>" (units.range_text: the unit, the
     * range and why). NULL tables (a hand-written table that ends before them): no ranges. */
    const double *minimum;
    const double *maximum;
    const char *const *range_text;
} qs_fmu;

extern const qs_fmu QS_FMU;

#endif
