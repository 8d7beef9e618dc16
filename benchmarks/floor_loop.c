/* floor_loop.c: the closed loop of the default flight as a plain C program, the speed floor of
 * benchmarks/bench_speed.py. The C twins' model code (components/native) is called directly:
 * no FMI layer, no finiteness or status checks, no recording, no Python. The same
 * Gauss-Seidel exchange as loop.c (inputs from the output buffer before a unit's step, its
 * outputs into the buffer after it, decimated units every n steps), from the state a compiled
 * run had after its initial exchange: floor_data.h, written by the benchmark (the units'
 * variables and private blocks, their wiring, the buffer, the order).
 *
 * Usage: floor_loop SECONDS   (prints the final plant.z)
 */
#include <stdio.h>
#include <stdlib.h>

#include "qs_model.h"

typedef struct floor_unit {
    const qs_model *model;
    double *v;
    unsigned char *extra;
    long n; /* decimation */
    long n_in;
    const unsigned *in_vr;
    const long *in_src;
    long n_out;
    const unsigned *out_vr;
    long out_off;
    int dirty;
    double time;
} floor_unit;

#include "floor_data.h"

int main(int argc, char **argv)
{
    char msg[256];
    double seconds = argc > 1 ? atof(argv[1]) : 10.0;
    long n_steps = (long)(seconds / FLOOR_H + 0.5);
    for (long k = 0; k < n_steps; ++k) {
        const double t = FLOOR_T0 + (double)k * FLOOR_H;
        for (long j = 0; j < FLOOR_N_UNITS; ++j) {
            floor_unit *u = &floor_units[floor_order[j]];
            if (k % u->n == 0) {
                if (u->n_in) {
                    for (long i = 0; i < u->n_in; ++i) {
                        u->v[u->in_vr[i]] = floor_buf[u->in_src[i]];
                    }
                    u->dirty = 1;
                }
                u->model->step(u->v, u->extra, t, (double)u->n * FLOOR_H, msg, sizeof msg);
                u->time = t + (double)u->n * FLOOR_H;
                u->dirty = 0;
            }
            if ((k + 1) % u->n == 0 && u->n_out) {
                if (u->dirty && u->model->outputs != NULL) {
                    u->model->outputs(u->v, u->extra, u->time);
                }
                u->dirty = 0;
                for (long i = 0; i < u->n_out; ++i) {
                    floor_buf[u->out_off + i] = u->v[u->out_vr[i]];
                }
            }
        }
    }
    printf("%.17g\n", floor_buf[FLOOR_Z]);
    return 0;
}
