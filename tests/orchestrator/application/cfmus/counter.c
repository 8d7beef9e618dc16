/* Counter: count += increment every step; odd = count is odd; y = gain*count;
 * label = prefix followed by the count ("c3"). */
#define N_VARS 7
enum { INCREMENT, GAIN, PREFIX, COUNT, ODD, Y, LABEL };
static const char TYPE[N_VARS] = {'I', 'R', 'S', 'I', 'B', 'R', 'S'};
static const double START_R[N_VARS] = {1, 2.0, 0, 0, 0, 0, 0};
static const char *START_S[N_VARS] = {0, 0, "n", 0, 0, 0, "n0"};
#include "typed_core.h"
static void model_step(Inst *m)
{
    char buf[64];
    m->r[COUNT] += m->r[INCREMENT];
    m->r[ODD] = ((long)m->r[COUNT] % 2) != 0;
    m->r[Y] = m->r[GAIN] * m->r[COUNT];
    snprintf(buf, sizeof buf, "%s%ld", m->s[PREFIX] ? m->s[PREFIX] : "", (long)m->r[COUNT]);
    free(m->s[LABEL]);
    m->s[LABEL] = dup(buf);
}
