/* Sink: after each step its outputs hold the inputs it was given for that step
 * (k_out = k_in, b_out = b_in, r_out = r_in, s_out = s_in, s_len = length of s_in). */
#define N_VARS 9
enum { K_IN, B_IN, R_IN, S_IN, K_OUT, B_OUT, R_OUT, S_OUT, S_LEN };
static const char TYPE[N_VARS] = {'I', 'B', 'R', 'S', 'I', 'B', 'R', 'S', 'I'};
static const double START_R[N_VARS] = {0, 0, 0, 0, -1, 0, -1, 0, -1};
static const char *START_S[N_VARS] = {0, 0, 0, "", 0, 0, 0, "-", 0};
#include "typed_core.h"
static void model_step(Inst *m)
{
    m->r[K_OUT] = m->r[K_IN];
    m->r[B_OUT] = m->r[B_IN];
    m->r[R_OUT] = m->r[R_IN];
    free(m->s[S_OUT]);
    m->s[S_OUT] = dup(m->s[S_IN] ? m->s[S_IN] : "");
    m->r[S_LEN] = (double)strlen(m->s[S_OUT]);
}
