/*
 * armcosim master: the compiled stepping loop for native FMI 2.0 co-simulation FMUs.
 *
 * Compiled on first use by armcosim.master.fastloop (system C compiler, per-user cache keyed
 * by this file's hash) and called through ctypes for a stretch of communication steps with no
 * event.  It makes exactly the calls of the master's Python loop (master/execution.py), in the
 * same order, on the same instances, value references and store slots:
 *
 *   for k in [k, k_end):  advance ops (fmi2DoStep(t_k, h)),
 *                         propagation ops at t_{k+1} (fmi2GetReal into the store,
 *                                                     fmi2GetInteger/Boolean converted into it,
 *                                                     fmi2SetReal from the store),
 *                         non-finite check of the store,
 *                         record row (every `every` steps and at N): time, store,
 *                         record-only reads, their non-finite check.
 *
 * Every FMI status is returned to Python (which maps it to the same StepError as the Python
 * loop, or logs a warning and resumes at the next call).  No Integer/Boolean sets; one rate.
 */
#include <math.h>
#include <stddef.h>
#include <time.h>

typedef int (*get_real_t)(void *, const unsigned int *, size_t, double *);
typedef int (*set_real_t)(void *, const unsigned int *, size_t, const double *);
typedef int (*do_step_t)(void *, double, double, int);
typedef int (*get_int_t)(void *, const unsigned int *, size_t, int *);

enum { OP_GET = 0, OP_SET = 1, OP_STEP = 2, OP_GET_INT = 3 };
enum { PH_ADVANCE = 0, PH_PROPAGATE = 1, PH_RECORD = 2 };

typedef struct {
    int kind;                 /* OP_GET, OP_SET, OP_STEP, OP_GET_INT (fmi2GetInteger/Boolean) */
    int comp_index;           /* index into spent[] */
    void *fn;                 /* fmi2GetReal / fmi2SetReal / fmi2DoStep of the FMU */
    void *comp;               /* fmi2Component */
    const unsigned int *vr;   /* value references (get, set) */
    size_t n;
    double *values;           /* where a get writes / a set reads */
    const long *index;        /* set: store indices gathered into values first; get: scatter
                                 of values into the target (record-only reads); or NULL */
    double *target;           /* get with index: the array scattered into */
    double h;                 /* step: the component's communication step */
    int *ivalues;             /* OP_GET_INT: the int buffer, scattered by index into target */
} FastOp;

typedef struct {
    /* in */
    const FastOp *adv; int nadv;
    const FastOp *prop; int nprop;
    const FastOp *rec_ops; int nrec_ops;
    double t_start, h;
    long n_total, every;
    double *S; long nS;
    double *E; long nE;
    double *rec; long rec_rows;   /* rows of 1 + nS + nE doubles */
    int timing;                   /* 1: add each call's wall time to spent[comp_index] */
    /* in/out */
    long nrec;                    /* rows written so far */
    double *spent;
    /* out: where it stopped (k: the step being made, or the point reached) */
    int status;                   /* FMI status of the failing call, 0, or -1 / -2 non-finite S / E */
    int phase;                    /* PH_* of the failing call */
    int op;                       /* its index in that phase */
    long k;
    /* in: the run's stop flag (Execution.stop, signals.StopFlag.c_flag), or NULL: when it is set,
       the loop returns at the point it reached (a signal handled inside a pythonfmu slave's
       Python code sets it while the loop steps; issue 29) */
    const volatile int *stop;
} FastRun;

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int call_op(const FastOp *o, const double *S)
{
    size_t m;
    int st;
    if (o->kind == OP_GET_INT) {
        st = ((get_int_t)o->fn)(o->comp, o->vr, o->n, o->ivalues);
        for (m = 0; m < o->n; m++) o->target[o->index[m]] = (double)o->ivalues[m];
        return st;
    }
    if (o->kind == OP_GET) {
        st = ((get_real_t)o->fn)(o->comp, o->vr, o->n, o->values);
        if (o->index)
            for (m = 0; m < o->n; m++) o->target[o->index[m]] = o->values[m];
        return st;
    }
    if (o->index)
        for (m = 0; m < o->n; m++) o->values[m] = S[o->index[m]];
    return ((set_real_t)o->fn)(o->comp, o->vr, o->n, o->values);
}

/*
 * Run steps k = r->k .. k_end-1, starting inside step r->k at (phase, op) (0, 0 for a fresh
 * step; after a warning Python resumes at the call after the one that warned).
 * Returns 0 when k_end is reached (r->k = k_end) or the status of the first call that did not
 * return fmi2OK (r->status/phase/op/k say which); -1 / -2 for a non-finite store / record-only
 * value at point r->k (the row of a -2 is written, the row of a -1 is not).
 */
int fastloop_run(FastRun *r, long k_end, int phase, int op)
{
    long k = r->k, i;
    int j, st;
    double t0 = 0.0, t1;
    const int timing = r->timing;
    double *S = r->S;
    if (timing) t0 = now();
    for (; k < k_end; k++, phase = PH_ADVANCE, op = 0) {
        if (phase == PH_ADVANCE) {
            double t = r->t_start + (double)k * r->h;
            for (j = op; j < r->nadv; j++) {
                const FastOp *o = &r->adv[j];
                if (o->kind == OP_STEP)
                    st = ((do_step_t)o->fn)(o->comp, t, o->h, 1);
                else
                    st = call_op(o, S);
                if (timing) { t1 = now(); r->spent[o->comp_index] += t1 - t0; t0 = t1; }
                if (st) { r->status = st; r->phase = PH_ADVANCE; r->op = j; r->k = k; return st; }
            }
            phase = PH_PROPAGATE;
            op = 0;
        }
        if (phase == PH_PROPAGATE) {
            for (j = op; j < r->nprop; j++) {
                const FastOp *o = &r->prop[j];
                st = call_op(o, S);
                if (timing) { t1 = now(); r->spent[o->comp_index] += t1 - t0; t0 = t1; }
                if (st) { r->status = st; r->phase = PH_PROPAGATE; r->op = j; r->k = k; return st; }
            }
            for (i = 0; i < r->nS; i++)
                if (!isfinite(S[i])) { r->status = -1; r->phase = PH_PROPAGATE; r->op = (int)i; r->k = k + 1; return -1; }
            phase = PH_RECORD;
            op = 0;
        }
        /* PH_RECORD: point k + 1 */
        if ((k + 1) % r->every == 0 || k + 1 == r->n_total) {
            double *row = r->rec + r->nrec * (1 + r->nS + r->nE);
            if (op == 0) {
                row[0] = r->t_start + (double)(k + 1) * r->h;
                for (i = 0; i < r->nS; i++) row[1 + i] = S[i];
            }
            for (j = op; j < r->nrec_ops; j++) {
                const FastOp *o = &r->rec_ops[j];
                st = call_op(o, S);
                if (timing) { t1 = now(); r->spent[o->comp_index] += t1 - t0; t0 = t1; }
                if (st) { r->status = st; r->phase = PH_RECORD; r->op = j; r->k = k; return st; }
            }
            for (i = 0; i < r->nE; i++) row[1 + r->nS + i] = r->E[i];
            r->nrec++;
            for (i = 0; i < r->nE; i++)
                if (!isfinite(r->E[i])) { r->status = -2; r->phase = PH_RECORD; r->op = (int)i; r->k = k + 1; return -2; }
        }
        if (r->stop && *r->stop) { k++; break; }     /* point k + 1 reached: Python stops there */
    }
    r->k = k;
    r->status = 0;
    return 0;
}
