/*
 * A compiled stepping loop for native FMUs: the prototype that measures what the master's
 * Python loop costs on top of the FMUs (benchmarks/bench_compiled_loop.py).
 *
 * It runs the plan the master compiled (the same fmi2GetReal / fmi2SetReal / fmi2DoStep
 * calls on the same instances, the same value references and store slots, in the same
 * order) for N communication steps, writing each point's store into one recording row,
 * exactly like the master's hot loop: advance (steps from t_k), then propagation at t_{k+1},
 * then a non-finite check and the row. No events, no multirate, no observers, Real
 * variables only: what a native fast path of the master would handle.
 */
#include <math.h>
#include <stddef.h>

typedef int (*get_real_t)(void *, const unsigned *, size_t, double *);
typedef int (*set_real_t)(void *, const unsigned *, size_t, const double *);
typedef int (*do_step_t)(void *, double, double, int);

typedef struct {
    int kind;               /* 0 get, 1 set, 2 step */
    void *fn;               /* the FMU's fmi2GetReal / fmi2SetReal / fmi2DoStep */
    void *comp;             /* fmi2Component */
    const unsigned *vr;     /* value references (get, set) */
    size_t n;
    double *values;         /* where a get writes / a set reads (a store slot or a gather buffer) */
    const long *gather;     /* set only: store indices copied into values first, or NULL */
    double h;               /* step only: the component's step */
} LoopOp;

/* returns 0, or the status of the failing call (op index in *where, step in *at);
   -1 with *at when a store value is not finite */
int run_loop(const LoopOp *adv, int nadv, const LoopOp *prop, int nprop, double t_start, double h,
             long k0, long n_steps, double *S, long nS, double *rec, long *where, long *at)
{
    long k, i;
    int j, st;
    for (k = k0; k < k0 + n_steps; k++) {
        double t = t_start + (double)k * h;
        for (j = 0; j < nadv; j++) {
            const LoopOp *o = &adv[j];
            st = ((do_step_t)o->fn)(o->comp, t, o->h, 1);
            if (st) { *where = j; *at = k; return st; }
        }
        t = t_start + (double)(k + 1) * h;
        for (j = 0; j < nprop; j++) {
            const LoopOp *o = &prop[j];
            if (o->kind == 0) {
                st = ((get_real_t)o->fn)(o->comp, o->vr, o->n, o->values);
            } else {
                size_t m;
                if (o->gather)
                    for (m = 0; m < o->n; m++) o->values[m] = S[o->gather[m]];
                st = ((set_real_t)o->fn)(o->comp, o->vr, o->n, o->values);
            }
            if (st) { *where = 1000 + j; *at = k + 1; return st; }
        }
        {
            double *row = rec + (k + 1 - k0) * (nS + 1);   /* rec row 0 is t_k0 */
            row[0] = t;
            for (i = 0; i < nS; i++) {
                if (!isfinite(S[i])) { *where = i; *at = k + 1; return -1; }
                row[1 + i] = S[i];
            }
        }
    }
    return 0;
}
