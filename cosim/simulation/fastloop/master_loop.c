/* Fixed-step master loop over FMI 2.0 and FMI 3.0 Co-Simulation slaves, called once per
 * simulation from Python (cosim/simulation/fastloop/__init__.py) so that no Python
 * runs between steps.  Each base step runs a program that fastloop/program.py compiled
 * from what the Python loop does: FMI calls on the slaves and arithmetic on an array of
 * values, the exchange at t, a sample when one is due, then the steps.
 *
 * Each slave comes with its own standard's functions, called with that standard's
 * signatures (the standard's headers, shipped with FMPy): arrays carry their length twice in
 * FMI 3.0, its Booleans are bytes, fmi3DoStep reports the end of the simulation in
 * out-arguments where FMI 2.0 returns fmi2Discard and answers fmi2Terminated, and an FMI 3.0
 * input's rate is a variable of its own, set with fmi3SetFloat64 (the program's value
 * references for it are those variables'). */
#include <math.h>
#include <setjmp.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "fault_guard.h"
#include "fmi2FunctionTypes.h"
#include "fmi3FunctionTypes.h"

typedef void (*progress_t)(double);

typedef struct {
    int fmi3;        /* 0: the FMI 2.0 functions below, 1: the FMI 3.0 ones */
    void *instance;  /* fmi2Component, fmi3Instance */
    double time;     /* in and out: its communication point (the end of its last completed step) */
    fmi2DoStepTYPE *fmi2DoStep;
    fmi2GetRealTYPE *fmi2GetReal;
    fmi2SetRealTYPE *fmi2SetReal;
    fmi2GetIntegerTYPE *fmi2GetInteger;
    fmi2GetBooleanTYPE *fmi2GetBoolean;
    fmi2GetRealOutputDerivativesTYPE *fmi2GetRealOutputDerivatives;
    fmi2SetRealInputDerivativesTYPE *fmi2SetRealInputDerivatives;
    fmi2GetBooleanStatusTYPE *fmi2GetBooleanStatus;
    fmi2GetRealStatusTYPE *fmi2GetRealStatus;
    fmi3DoStepTYPE *fmi3DoStep;
    fmi3GetFloat64TYPE *fmi3GetFloat64;
    fmi3SetFloat64TYPE *fmi3SetFloat64;
    fmi3GetInt32TYPE *fmi3GetInt32;
    fmi3GetBooleanTYPE *fmi3GetBoolean;
    fmi3GetOutputDerivativesTYPE *fmi3GetOutputDerivatives;
} slave;

/* op kinds, as in program.py */
enum { GET, GET_RATES, SET, SET_RATES, STEP, SAMPLE, CONST, COPY, CHECK,
       ADD, SUB, MUL, DIV, SCALE, TIMES, PLUS, QUOTIENT, SLOPE, AXPY };

typedef struct {
    int kind, slave;
    int count, first_vr;      /* calls: count value references vrs[first_vr..], values in v[out..out + count) */
    int out, left, right;     /* arithmetic: v[out] from v[left] and v[right] */
    double constant, offset;  /* its constants (a factor, a divisor, a step size: see program.py) */
    int check_slave;          /* -1, or where the value goes: a refused one is set at once there */
    unsigned check_vr;
    int check_rates;          /* set as the input's rate, not its value */
    double lo, hi;            /* the declared range of that input */
} op;

typedef struct {
    slave *slaves;

    const op *ops;
    const unsigned *vrs;
    double *v;                 /* the values; v[0] is 0.0 */
    const int *ones;           /* derivative orders, as long as the longest call */
    /* programs: ops [start, sample) the exchange, [sample + 1, end) the steps,
     * [final, final_end) the sets made after the last exchange */
    int n_prologue, n_period;
    const int *start, *sample, *end, *final, *final_end;

    /* recorded outputs, in groups of one get call: a slave and a type (0 Real, 1 Integer,
     * 2 Boolean), its value references and their columns of out */
    int n_probes;
    const int *p_slave, *p_type, *p_start, *p_count;
    const unsigned *p_vr;
    const int *p_col;
    double *pbuf;
    int *ibuf;
    bool *bbuf;

    double h, t0;
    long n_steps;
    int every;
    double *out;       /* column major: column j of the results at out + j * out_rows */
    long out_rows;
    progress_t progress;
    long rows;           /* out: rows sampled so far (kept when a slave stops the run) */
    int failed_slave;    /* out: the slave whose call stopped the run, -1 if none */
    int failed_call;     /* out: which call (an op kind, or SAMPLE + the probe type) */
    int failed_status;   /* out: its status */
    double failed_time;  /* out: the time it was called at (a step's start) */
    int failed_terminated;      /* out, a step: the slave asks to end the simulation */
    int failed_early;           /* out, a step: FMI 3.0's early return */
    double failed_last_time;    /* out, a step: the slave's last successful time */
    const op *at;        /* the call under way (NULL: a sample's, at_slave and at_call), for a crash */
    int at_slave, at_call;
    double at_time;      /* the time of the program under way */
} plan;

static int fail(plan *p, int s, int call, double t, int status) {
    p->failed_slave = s;
    p->failed_call = call;
    p->failed_status = status;
    p->failed_time = t;
    return status > 1 ? status : 3;
}

/* ---- each call in its standard's form */

static inline int get_real(const slave *s, const unsigned *vr, size_t n, double *v) {
    return s->fmi3 ? s->fmi3GetFloat64(s->instance, vr, n, v, n) : s->fmi2GetReal(s->instance, vr, n, v);
}

static inline int set_real(const slave *s, const unsigned *vr, size_t n, const double *v) {
    return s->fmi3 ? s->fmi3SetFloat64(s->instance, vr, n, v, n) : s->fmi2SetReal(s->instance, vr, n, v);
}

static inline int get_rates(const slave *s, const unsigned *vr, size_t n, const int *ones, double *v) {
    return s->fmi3 ? s->fmi3GetOutputDerivatives(s->instance, vr, n, ones, v, n)
                   : s->fmi2GetRealOutputDerivatives(s->instance, vr, n, ones, v);
}

/* FMI 3.0: vr are the inputs that are the derivatives (program.py's references, translated) */
static inline int set_rates(const slave *s, const unsigned *vr, size_t n, const int *ones, const double *v) {
    return s->fmi3 ? s->fmi3SetFloat64(s->instance, vr, n, v, n)
                   : s->fmi2SetRealInputDerivatives(s->instance, vr, n, ones, v);
}

/* A step; one that ends the simulation or does not complete stops the run as a failure,
 * with what the Python adapters report in a StepResult. */
static int step(plan *p, int k, double t, double h) {
    slave *s = &p->slaves[k];
    int st, terminated = 0, early = 0;
    double last = t;
    if (s->fmi3) {
        bool event = false, terminate = false, returned_early = false;
        st = s->fmi3DoStep(s->instance, t, h, true, &event, &terminate, &returned_early, &last);
        terminated = terminate, early = returned_early;
    } else {
        st = s->fmi2DoStep(s->instance, t, h, fmi2True);
        if (st == fmi2Discard) {
            fmi2Boolean b = fmi2False;
            if (s->fmi2GetBooleanStatus(s->instance, fmi2Terminated, &b) > fmi2Warning) b = fmi2False;
            if (s->fmi2GetRealStatus(s->instance, fmi2LastSuccessfulTime, &last) > fmi2Warning) last = t;
            terminated = b != fmi2False;
        }
    }
    if (st <= 1 && !terminated && !early) {
        s->time = t + h;
        return 0;
    }
    if (st <= 1 && !early) s->time = t + h;  /* completed, then asked to end */
    p->failed_terminated = terminated;
    p->failed_early = early;
    p->failed_last_time = st <= 1 && !early ? t + h : last;
    return fail(p, k, STEP, t, st);
}

/* A value its input will refuse (outside the declared range; a rate not finite: its range
 * is that of the finite doubles) is set at once, where the Python loop writes it, so the run
 * stops there as it does in Python.  Only called when the value is out of range. */
static int refused(plan *p, const op *o, double value) {
    int st, d = o->check_slave, rates = o->check_rates;
    if (d < 0) return 0;
    st = rates ? set_rates(&p->slaves[d], &o->check_vr, 1, p->ones, &value)
               : set_real(&p->slaves[d], &o->check_vr, 1, &value);
    return st > 1 ? fail(p, d, rates ? SET_RATES : SET, p->slaves[d].time, st) : 0;
}

#define CHECKED(o, value) \
    if (!((value) >= (o)->lo && (value) <= (o)->hi) && (st = refused(p, o, value))) return st

/* The ops from..to, threaded: each one jumps to the next one's code (GNU C's labels as
 * values), one indirect jump per op that the processor predicts op by op.  A call's values lie
 * side by side in v: the FMU reads or writes them there. */
static int run(plan *p, int from, int to, double t) {
    static void *const code[] = {&&get, &&get_rates, &&set, &&set_rates, &&do_step, &&done, &&constant, &&copy, &&check,
                                 &&add, &&sub, &&mul, &&div, &&scale, &&times, &&plus, &&quotient, &&slope, &&axpy};
    double *v = p->v;
    const op *o = p->ops + from, *last = p->ops + to;
    int st, s;
#define NEXT                                                \
    do {                                                    \
        if (++o == last) return 0;                          \
        goto *code[o->kind];                                \
    } while (0)
#define RESULT(expression)                                  \
    do {                                                    \
        v[o->out] = (expression);                           \
        CHECKED(o, v[o->out]);                              \
        NEXT;                                               \
    } while (0)
    p->at_time = t;
    if (o == last) return 0;
    goto *code[o->kind];
get:
    s = o->slave;
    p->at = o;
    if ((st = get_real(&p->slaves[s], p->vrs + o->first_vr, (size_t)o->count, v + o->out)) > 1)
        return fail(p, s, GET, p->slaves[s].time, st);
    NEXT;
get_rates:
    s = o->slave;
    p->at = o;
    if ((st = get_rates(&p->slaves[s], p->vrs + o->first_vr, (size_t)o->count, p->ones, v + o->out)) > 1)
        return fail(p, s, GET_RATES, p->slaves[s].time, st);
    NEXT;
set:
    s = o->slave;
    p->at = o;
    if ((st = set_real(&p->slaves[s], p->vrs + o->first_vr, (size_t)o->count, v + o->out)) > 1)
        return fail(p, s, SET, p->slaves[s].time, st);
    NEXT;
set_rates:
    s = o->slave;
    p->at = o;
    if ((st = set_rates(&p->slaves[s], p->vrs + o->first_vr, (size_t)o->count, p->ones, v + o->out)) > 1)
        return fail(p, s, SET_RATES, p->slaves[s].time, st);
    NEXT;
do_step:
    p->at = o;
    if ((st = step(p, o->slave, t, o->constant))) return st;
    NEXT;
constant:
    RESULT(o->constant);
copy:
    v[o->out] = v[o->left];
    NEXT;
check:
    CHECKED(o, v[o->left]);
    NEXT;
add:
    RESULT(v[o->left] + v[o->right]);
sub:
    RESULT(v[o->left] - v[o->right]);
mul:
    RESULT(v[o->left] * v[o->right]);
div:
    RESULT(v[o->left] / v[o->right]);
scale:
    RESULT(o->constant * v[o->left] + o->offset);
times:
    RESULT(o->constant * v[o->left]);
plus:
    RESULT(v[o->left] + o->constant);
quotient:
    RESULT(v[o->left] / o->constant);
slope:
    RESULT((v[o->left] - v[o->right]) / o->constant);
axpy:
    RESULT(v[o->left] + v[o->right] * o->constant);
done:
    NEXT;
#undef RESULT
#undef NEXT
}

static int sample(plan *p, long row) {
    int g, j;
    for (g = 0; g < p->n_probes; g++) {
        int k = p->p_slave[g], n = p->p_count[g], type = p->p_type[g], st;
        const slave *s = &p->slaves[k];
        const unsigned *vr = p->p_vr + p->p_start[g];
        const int *col = p->p_col + p->p_start[g];
        p->at = NULL;
        p->at_slave = k;
        p->at_call = SAMPLE + type;
        if (type == 0) {
            st = get_real(s, vr, (size_t)n, p->pbuf);
            for (j = 0; j < n; j++) p->out[col[j] * p->out_rows + row] = p->pbuf[j];
        } else if (type == 1) {
            st = s->fmi3 ? s->fmi3GetInt32(s->instance, vr, (size_t)n, p->ibuf, (size_t)n)
                         : s->fmi2GetInteger(s->instance, vr, (size_t)n, p->ibuf);
            for (j = 0; j < n; j++) p->out[col[j] * p->out_rows + row] = (double)p->ibuf[j];
        } else if (s->fmi3) {
            st = s->fmi3GetBoolean(s->instance, vr, (size_t)n, p->bbuf, (size_t)n);
            for (j = 0; j < n; j++) p->out[col[j] * p->out_rows + row] = p->bbuf[j] ? 1.0 : 0.0;
        } else {
            st = s->fmi2GetBoolean(s->instance, vr, (size_t)n, p->ibuf);
            for (j = 0; j < n; j++) p->out[col[j] * p->out_rows + row] = (double)p->ibuf[j];
        }
        if (st > 1) return fail(p, k, SAMPLE + type, s->time, st);
    }
    p->rows = row + 1;
    return 0;
}

/* A crash in an FMU while the loop runs jumps back here (the fault guard, fault_guard.c), which
 * returns it as a failure of the call under way with status minus the signal number: the rows
 * sampled before are kept and the run ends in a message naming the component, the call and the
 * time, as a failed call does.  The caller abandons the crashed instance. */
static int loop(plan *p, sigjmp_buf *jump);

int cosim_run_fixed_step(plan *p) {
    sigjmp_buf jump;
    sigjmp_buf *volatile outer;
    int sig, rc;
    p->rows = 0;
    p->failed_slave = -1;
    p->failed_terminated = p->failed_early = 0;
    p->at = NULL;
    p->at_slave = -1;
    p->at_time = p->t0;
    cosim_guard_install();
    outer = cosim_guard_jump;
    if ((sig = sigsetjmp(jump, 1)) != 0) {
        cosim_guard_jump = outer;
        int k = p->at != NULL ? p->at->slave : p->at_slave, call = p->at != NULL ? p->at->kind : p->at_call;
        if (k < 0) return fail(p, -1, -1, p->at_time, -sig);  /* not in an FMU call */
        return fail(p, k, call, call == STEP ? p->at_time : p->slaves[k].time, -sig);
    }
    cosim_guard_jump = &jump;
    rc = loop(p, &jump);
    cosim_guard_jump = outer;
    return rc;
}

static int loop(plan *p, sigjmp_buf *jump) {
    /* counters, not n % every: an integer division per step costs as much as a small FMU call */
    long n, report = p->n_steps / 100 > 0 ? p->n_steps / 100 : 1, until_sample = 0, until_report = 0, row = 0;
    int g = 0, rc;
    for (n = 0; n <= p->n_steps; n++) {
        double t = p->t0 + n * p->h;
        if ((rc = run(p, p->start[g], p->sample[g], t))) return rc;
        if (until_sample-- == 0) {
            if ((rc = sample(p, row++))) return rc;
            until_sample = p->every - 1;
        }
        if (n == p->n_steps) return run(p, p->final[g], p->final_end[g], t);
        if ((rc = run(p, p->sample[g] + 1, p->end[g], t))) return rc;
        if (++g == p->n_prologue + p->n_period) g = p->n_prologue;
        if (until_report-- == 0) {
            if (p->progress) { /* Python code: a fault in it is not an FMU's */
                cosim_guard_jump = NULL;
                p->progress((double)n / p->n_steps);
                cosim_guard_jump = jump;
            }
            until_report = report - 1;
        }
    }
    return 0;
}
