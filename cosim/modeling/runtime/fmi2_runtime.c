/* Generic FMI 2.0 runtime (Co-Simulation and Model Exchange in one binary).
 *
 * Everything model specific comes through cosim_model.h: a table of variables
 * and a handful of generated functions.  This file must never name a model.
 *
 * Co-Simulation steps the model with an embedded integrator: fixed RK4
 * substeps (bounded from the model's fastest eigenvalue) or an adaptive
 * Dormand-Prince 5(4) pair using the tolerance the importer sets. */

#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "cosim_model.h"

#define INFO cosim_model
#define RK4_MAX_SUBSTEPS 1e6

/* FMI 2.0 instance states, as bits so a function can name where it is allowed. */
enum {
    ST_INSTANTIATED = 1 << 0,
    ST_INIT = 1 << 1,
    ST_STEP_COMPLETE = 1 << 2,
    ST_EVENT = 1 << 3,
    ST_CONTINUOUS = 1 << 4,
    ST_TERMINATED = 1 << 5,
    ST_ERROR = 1 << 6
};
#define ST_ANY_ALIVE (ST_INSTANTIATED | ST_INIT | ST_STEP_COMPLETE | ST_EVENT | ST_CONTINUOUS | ST_TERMINATED | ST_ERROR)
#define ST_READABLE (ST_INIT | ST_STEP_COMPLETE | ST_EVENT | ST_CONTINUOUS | ST_TERMINATED | ST_ERROR)

/* Role of each real value reference, filled once at instantiation. */
enum { ROLE_NONE, ROLE_STATE, ROLE_DERIVATIVE, ROLE_INPUT, ROLE_COMPUTED };

typedef struct {
    fmi2Type type;
    char *instance_name;
    char *resources;           /* fmuResourceLocation as given, may be "" */
    fmi2CallbackFunctions cb;
    int logging_on;
    int state;

    double start_time, stop_time, tolerance;
    int stop_time_defined, tolerance_defined;

    cosim_values v;
    char **strings;            /* owned copies, v.s points here */
    double *du;                /* input derivatives (order 1), per input */
    double *u0;                /* inputs as set, held during a step */
    int *role, *role_index;    /* per real value reference */

    double *work;              /* integrator workspace */
    double *next;              /* discrete states after the current step */
    double last_update;        /* time of the last discrete update (Model Exchange) */
    double h_sub;              /* RK4 substep bound actually used [s] */
    double h_adaptive;         /* last accepted Dormand-Prince step [s] */

    int derivatives_valid, outputs_valid, extension_ready;
    double *rod;               /* output derivatives of every derivative and computed real */
    double *rod_seed;          /* its Jacobian seed, allocated once: the master's callbacks may be slow */
    int rod_valid;             /* rod is up to date (a master asks one output at a time) */
} Instance;

/* What fmi2GetFMUstate keeps: everything that evolves during a simulation. */
typedef struct {
    unsigned magic;
    int state;
    double time, h_adaptive, last_update;
    double *r, *du;
    int *i, *b;
} Snapshot;

#define SNAPSHOT_MAGIC 0x43534d31u /* "CSM1" */

/* ------------------------------------------------------------------ memory */

static void *alloc(Instance *m, size_t n, size_t size) {
    if (n == 0) n = 1;
    if (m->cb.allocateMemory) return m->cb.allocateMemory(n, size);
    return calloc(n, size);
}

static void release(Instance *m, void *p) {
    if (!p) return;
    if (m->cb.freeMemory) m->cb.freeMemory(p);
    else free(p);
}

static char *copy_string(Instance *m, const char *s) {
    size_t n = strlen(s ? s : "") + 1;
    char *c = (char *)alloc(m, n, 1);
    if (c) memcpy(c, s ? s : "", n);
    return c;
}

/* ----------------------------------------------------------------- logging */

static void vlog(Instance *m, fmi2Status status, const char *category, const char *fmt, va_list ap) {
    char buf[1024];
    size_t k;
    if (!m->cb.logger) return;
    if (status == fmi2OK && !m->logging_on) return;
    vsnprintf(buf, sizeof buf, fmt, ap);
    /* The logger treats the message as a printf format. */
    for (k = 0; buf[k]; k++)
        if (buf[k] == '%') buf[k] = '_';
    m->cb.logger(m->cb.componentEnvironment, m->instance_name, status, category, buf);
}

static fmi2Status fail(Instance *m, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vlog(m, fmi2Error, "logStatusError", fmt, ap);
    va_end(ap);
    return fmi2Error;
}

/* The FMU cannot go on; only get, reset or free remain allowed. */
static fmi2Status fail_hard(Instance *m, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vlog(m, fmi2Error, "logStatusError", fmt, ap);
    va_end(ap);
    m->state = ST_ERROR;
    return fmi2Error;
}

static void debug(Instance *m, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vlog(m, fmi2OK, "logEvents", fmt, ap);
    va_end(ap);
}

static const char *state_name(int s) {
    switch (s) {
    case ST_INSTANTIATED: return "instantiated";
    case ST_INIT: return "initialization mode";
    case ST_STEP_COMPLETE: return "step complete";
    case ST_EVENT: return "event mode";
    case ST_CONTINUOUS: return "continuous-time mode";
    case ST_TERMINATED: return "terminated";
    case ST_ERROR: return "error";
    default: return "unknown";
    }
}

/* Guard for every FMI call: the instance exists, is of the right type and is in
 * a state where the call is allowed. */
static int allowed(Instance *m, const char *fn, int states, int need_type) {
    if (!m) return 0;
    if (need_type >= 0 && (int)m->type != need_type) {
        fail(m, "%s: %s is not available in %s", fn,
             need_type == fmi2CoSimulation ? "a Co-Simulation function" : "a Model Exchange function",
             m->type == fmi2CoSimulation ? "a Co-Simulation instance" : "a Model Exchange instance");
        return 0;
    }
    if (!(m->state & states)) {
        fail(m, "%s may not be called in state '%s'", fn, state_name(m->state));
        return 0;
    }
    return 1;
}

#define GUARD(fn, states, type) \
    Instance *m = (Instance *)c; \
    if (!allowed(m, fn, states, type)) return fmi2Error;

/* ------------------------------------------------------------- evaluation */

static void invalidate(Instance *m) {
    m->derivatives_valid = 0;
    m->outputs_valid = 0;
    m->rod_valid = 0;
}

static fmi2Status ensure_extension(Instance *m) {
    char msg[512];
    if (m->extension_ready) return fmi2OK;
    msg[0] = 0;
    cosim_free(&m->v);
    cosim_calculate_parameters(&m->v);
    if (cosim_initialize(&m->v, m->resources, msg, sizeof msg) != 0)
        return fail(m, "%s: initialization failed: %s", INFO.model_name, msg);
    m->extension_ready = 1;
    return fmi2OK;
}

static fmi2Status check_finite(Instance *m, const int *vrs, int n, const char *what) {
    int k;
    for (k = 0; k < n; k++) {
        double x = m->v.r[vrs[k]];
        if (!isfinite(x))
            return fail_hard(m, "%s: %s '%s' is %s at t = %.17g s", INFO.model_name, what,
                             INFO.reals[vrs[k]].name, isnan(x) ? "NaN" : "infinite", m->v.time);
    }
    return fmi2OK;
}

static fmi2Status ensure_derivatives(Instance *m) {
    if (m->derivatives_valid) return fmi2OK;
    if (ensure_extension(m) != fmi2OK) return fmi2Error;
    cosim_derivatives(&m->v);
    if (check_finite(m, INFO.derivative_vr, INFO.n_states, "derivative") != fmi2OK) return fmi2Error;
    m->derivatives_valid = 1;
    return fmi2OK;
}

static fmi2Status ensure_outputs(Instance *m) {
    if (m->outputs_valid) return fmi2OK;
    if (ensure_extension(m) != fmi2OK) return fmi2Error;
    cosim_outputs(&m->v);
    if (check_finite(m, INFO.computed_vr, INFO.n_computed, "output") != fmi2OK) return fmi2Error;
    m->outputs_valid = 1;
    return fmi2OK;
}

/* ----------------------------------------------------------- value checks */

static fmi2Status check_real(Instance *m, int vr, double x) {
    const cosim_real_var *var = &INFO.reals[vr];
    if (!isfinite(x))
        return fail(m, "%s: '%s' may not be set to %s", INFO.model_name, var->name, isnan(x) ? "NaN" : "an infinite value");
    if (x < var->min || x > var->max)
        return fail(m, "%s: '%s' = %.10g %s is outside its allowed range [%.10g, %.10g]", INFO.model_name, var->name, x,
                    var->unit, var->min, var->max);
    return fmi2OK;
}

/* Parameters may change only until initialization ends; inputs always. */
static fmi2Status check_settable(Instance *m, const char *name, int kind) {
    int before_run = m->state & (ST_INSTANTIATED | ST_INIT);
    switch (kind) {
    case COSIM_PARAMETER:
    case COSIM_SOLVER:
        if (before_run) return fmi2OK;
        return fail(m, "%s: parameter '%s' is fixed once initialization has ended", INFO.model_name, name);
    case COSIM_INPUT:
        return fmi2OK;
    case COSIM_STATE:
    case COSIM_DISCRETE:
        if (before_run) return fmi2OK;
        return fail(m, "%s: state '%s' can only be given a start value before initialization ends", INFO.model_name, name);
    default:
        return fail(m, "%s: '%s' is computed by the model and cannot be set", INFO.model_name, name);
    }
}

/* ------------------------------------------------------------ integrators */

static void set_inputs_at(Instance *m, double t0, double t) {
    int k;
    for (k = 0; k < INFO.n_inputs; k++) m->v.r[INFO.input_vr[k]] = m->u0[k] + m->du[k] * (t - t0);
}

static void rhs(Instance *m, double t0, double t, const double *x, double *dx) {
    int k;
    for (k = 0; k < INFO.n_states; k++) m->v.r[INFO.state_vr[k]] = x[k];
    set_inputs_at(m, t0, t);
    m->v.time = t;
    cosim_derivatives(&m->v);
    for (k = 0; k < INFO.n_states; k++) dx[k] = m->v.r[INFO.derivative_vr[k]];
}

static int all_finite(const double *x, int n) {
    int k;
    for (k = 0; k < n; k++)
        if (!isfinite(x[k])) return 0;
    return 1;
}

/* Classic RK4 with equal substeps; substep k starts at t0 + k*dt exactly. */
static int step_rk4(Instance *m, double t0, double h) {
    int n = INFO.n_states, j, k, nsub;
    double *x = m->work, *xt = x + n, *k1 = xt + n, *k2 = k1 + n, *k3 = k2 + n, *k4 = k3 + n;
    double dt;
    nsub = (int)ceil(h / m->h_sub - 1e-9);
    if (nsub < 1) nsub = 1;
    dt = h / nsub;
    for (j = 0; j < n; j++) x[j] = m->v.r[INFO.state_vr[j]];
    for (k = 0; k < nsub; k++) {
        double t = t0 + k * dt;
        rhs(m, t0, t, x, k1);
        for (j = 0; j < n; j++) xt[j] = x[j] + 0.5 * dt * k1[j];
        rhs(m, t0, t + 0.5 * dt, xt, k2);
        for (j = 0; j < n; j++) xt[j] = x[j] + 0.5 * dt * k2[j];
        rhs(m, t0, t + 0.5 * dt, xt, k3);
        for (j = 0; j < n; j++) xt[j] = x[j] + dt * k3[j];
        rhs(m, t0, t + dt, xt, k4);
        for (j = 0; j < n; j++) x[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
        if (!all_finite(x, n)) return k + 1;
    }
    for (j = 0; j < n; j++) m->v.r[INFO.state_vr[j]] = x[j];
    return 0;
}

/* Dormand-Prince 5(4) with FSAL and the usual step-size control.
 * Returns 0, or -1 when the step size collapses, or 1 on a non-finite state. */
static int step_dopri(Instance *m, double t0, double h) {
    static const double c2 = 1. / 5, c3 = 3. / 10, c4 = 4. / 5, c5 = 8. / 9;
    static const double a21 = 1. / 5;
    static const double a31 = 3. / 40, a32 = 9. / 40;
    static const double a41 = 44. / 45, a42 = -56. / 15, a43 = 32. / 9;
    static const double a51 = 19372. / 6561, a52 = -25360. / 2187, a53 = 64448. / 6561, a54 = -212. / 729;
    static const double a61 = 9017. / 3168, a62 = -355. / 33, a63 = 46732. / 5247, a64 = 49. / 176, a65 = -5103. / 18656;
    static const double b1 = 35. / 384, b3 = 500. / 1113, b4 = 125. / 192, b5 = -2187. / 6784, b6 = 11. / 84;
    static const double e1 = 71. / 57600, e3 = -71. / 16695, e4 = 71. / 1920, e5 = -17253. / 339200, e6 = 22. / 525,
                        e7 = -1. / 40;
    int n = INFO.n_states, j, tries = 0;
    double *x = m->work, *xt = x + n, *k1 = xt + n, *k2 = k1 + n, *k3 = k2 + n, *k4 = k3 + n, *k5 = k4 + n,
           *k6 = k5 + n, *k7 = k6 + n, *xn = k7 + n;
    double tol = m->tolerance_defined ? m->tolerance : 1e-6;
    double done = 0.0, dt = m->h_adaptive > 0 ? m->h_adaptive : m->h_sub;
    double t_end = t0 + h;

    for (j = 0; j < n; j++) x[j] = m->v.r[INFO.state_vr[j]];
    rhs(m, t0, t0, x, k1);
    while (done < h) {
        double t, err = 0.0, factor;
        int last = 0;
        if (dt >= h - done) {
            dt = h - done;
            last = 1;
        }
        if (dt <= 1e-14 * (fabs(t0) + h) || ++tries > 1000000) return -1;
        t = t0 + done;
        for (j = 0; j < n; j++) xt[j] = x[j] + dt * a21 * k1[j];
        rhs(m, t0, t + c2 * dt, xt, k2);
        for (j = 0; j < n; j++) xt[j] = x[j] + dt * (a31 * k1[j] + a32 * k2[j]);
        rhs(m, t0, t + c3 * dt, xt, k3);
        for (j = 0; j < n; j++) xt[j] = x[j] + dt * (a41 * k1[j] + a42 * k2[j] + a43 * k3[j]);
        rhs(m, t0, t + c4 * dt, xt, k4);
        for (j = 0; j < n; j++) xt[j] = x[j] + dt * (a51 * k1[j] + a52 * k2[j] + a53 * k3[j] + a54 * k4[j]);
        rhs(m, t0, t + c5 * dt, xt, k5);
        for (j = 0; j < n; j++)
            xt[j] = x[j] + dt * (a61 * k1[j] + a62 * k2[j] + a63 * k3[j] + a64 * k4[j] + a65 * k5[j]);
        rhs(m, t0, last ? t_end : t + dt, xt, k6);
        for (j = 0; j < n; j++)
            xn[j] = x[j] + dt * (b1 * k1[j] + b3 * k3[j] + b4 * k4[j] + b5 * k5[j] + b6 * k6[j]);
        rhs(m, t0, last ? t_end : t + dt, xn, k7);
        for (j = 0; j < n; j++) {
            double e = dt * (e1 * k1[j] + e3 * k3[j] + e4 * k4[j] + e5 * k5[j] + e6 * k6[j] + e7 * k7[j]);
            double sc = tol * INFO.state_nominal[j] + tol * fmax(fabs(x[j]), fabs(xn[j]));
            err += (e / sc) * (e / sc);
        }
        err = sqrt(err / (n > 0 ? n : 1));
        if (!isfinite(err)) {
            if (!all_finite(xn, n)) {
                dt *= 0.2;
                continue;
            }
        }
        factor = err > 0 ? 0.9 * pow(err, -0.2) : 5.0;
        if (factor < 0.2) factor = 0.2;
        if (factor > 5.0) factor = 5.0;
        if (err <= 1.0) {
            done = last ? h : done + dt;
            memcpy(x, xn, sizeof(double) * n);
            memcpy(k1, k7, sizeof(double) * n);
            if (!last) m->h_adaptive = dt * factor;
            dt *= factor;
        } else {
            dt *= factor < 1.0 ? factor : 0.5;
        }
    }
    if (!all_finite(x, n)) return 1;
    for (j = 0; j < n; j++) m->v.r[INFO.state_vr[j]] = x[j];
    return 0;
}

/* Largest row sum of |d(der)/d(state)|: a cheap bound on the spectral radius. */
static double jacobian_norm(Instance *m) {
    int n = INFO.n_states, nk = n + INFO.n_inputs + 1, no = n + INFO.n_computed, j, k;
    double *seed, *out, *rows, norm = 0.0;
    if (n == 0) return 0.0;
    seed = (double *)alloc(m, nk, sizeof(double));
    out = (double *)alloc(m, no, sizeof(double));
    rows = (double *)alloc(m, n, sizeof(double));
    for (j = 0; j < n; j++) {
        memset(seed, 0, sizeof(double) * nk);
        seed[j] = 1.0;
        cosim_jacobian_product(&m->v, seed, out);
        for (k = 0; k < n; k++) rows[k] += fabs(out[k]);
    }
    for (k = 0; k < n; k++)
        if (rows[k] > norm) norm = rows[k];
    release(m, seed);
    release(m, out);
    release(m, rows);
    return norm;
}

/* ----------------------------------------------------- instance lifecycle */

static void load_start_values(Instance *m) {
    int k;
    for (k = 0; k < INFO.n_real; k++) m->v.r[k] = INFO.reals[k].start;
    for (k = 0; k < INFO.n_int; k++) m->v.i[k] = INFO.ints[k].start;
    for (k = 0; k < INFO.n_bool; k++) m->v.b[k] = INFO.bools[k].start;
    for (k = 0; k < INFO.n_string; k++) {
        release(m, m->strings[k]);
        m->strings[k] = copy_string(m, INFO.strings[k].start);
        m->v.s[k] = m->strings[k];
    }
    for (k = 0; k < INFO.n_inputs; k++) m->du[k] = 0.0;
    m->v.time = 0.0;
    m->h_adaptive = 0.0;
    m->extension_ready = 0;
    invalidate(m);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories, const fmi2String categories[]) {
    GUARD("fmi2SetDebugLogging", ST_ANY_ALIVE, -1);
    (void)nCategories;
    (void)categories;
    m->logging_on = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance tmp, *m;
    int k, n_work;
    (void)visible;
    if (!functions) return NULL;
    memset(&tmp, 0, sizeof tmp);
    tmp.cb = *functions;
    tmp.instance_name = (char *)(instanceName ? instanceName : "?");
    if (!instanceName || !*instanceName) {
        fail(&tmp, "fmi2Instantiate: the instance name must not be empty");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange) {
        fail(&tmp, "fmi2Instantiate: unknown FMU type %d", (int)fmuType);
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, INFO.guid) != 0) {
        fail(&tmp, "fmi2Instantiate: GUID '%s' does not match this binary of %s (%s)", fmuGUID ? fmuGUID : "(null)",
             INFO.model_name, INFO.guid);
        return NULL;
    }
    m = (Instance *)alloc(&tmp, 1, sizeof(Instance));
    if (!m) return NULL;
    memset(m, 0, sizeof *m);
    m->cb = *functions;
    m->type = fmuType;
    m->logging_on = loggingOn ? 1 : 0;
    m->instance_name = copy_string(m, instanceName);
    m->resources = copy_string(m, fmuResourceLocation ? fmuResourceLocation : "");
    m->v.r = (double *)alloc(m, INFO.n_real, sizeof(double));
    m->v.i = (int *)alloc(m, INFO.n_int, sizeof(int));
    m->v.b = (int *)alloc(m, INFO.n_bool, sizeof(int));
    m->strings = (char **)alloc(m, INFO.n_string, sizeof(char *));
    m->v.s = (const char **)alloc(m, INFO.n_string, sizeof(char *));
    m->du = (double *)alloc(m, INFO.n_inputs, sizeof(double));
    m->u0 = (double *)alloc(m, INFO.n_inputs, sizeof(double));
    m->role = (int *)alloc(m, INFO.n_real, sizeof(int));
    m->role_index = (int *)alloc(m, INFO.n_real, sizeof(int));
    n_work = 10 * (INFO.n_states > 0 ? INFO.n_states : 1);
    m->work = (double *)alloc(m, n_work, sizeof(double));
    m->next = (double *)alloc(m, INFO.n_discrete, sizeof(double));
    m->rod = (double *)alloc(m, INFO.n_states + INFO.n_computed, sizeof(double));
    m->rod_seed = (double *)alloc(m, INFO.n_states + INFO.n_inputs + 1, sizeof(double));
    if (!m->rod_seed || !m->instance_name || !m->resources || !m->v.r || !m->v.i || !m->v.b || !m->strings || !m->v.s || !m->du || !m->u0 || !m->role ||
        !m->role_index || !m->work || !m->next || !m->rod) {
        fail(m, "fmi2Instantiate: out of memory");
        return NULL;
    }
    for (k = 0; k < INFO.n_string; k++) m->strings[k] = NULL;
    for (k = 0; k < INFO.n_real; k++) m->role[k] = ROLE_NONE;
    for (k = 0; k < INFO.n_states; k++) {
        m->role[INFO.state_vr[k]] = ROLE_STATE;
        m->role_index[INFO.state_vr[k]] = k;
        m->role[INFO.derivative_vr[k]] = ROLE_DERIVATIVE;
        m->role_index[INFO.derivative_vr[k]] = k;
    }
    for (k = 0; k < INFO.n_inputs; k++) {
        m->role[INFO.input_vr[k]] = ROLE_INPUT;
        m->role_index[INFO.input_vr[k]] = k;
    }
    for (k = 0; k < INFO.n_computed; k++) {
        m->role[INFO.computed_vr[k]] = ROLE_COMPUTED;
        m->role_index[INFO.computed_vr[k]] = k;
    }
    load_start_values(m);
    m->state = ST_INSTANTIATED;
    return m;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *m = (Instance *)c;
    int k;
    if (!m) return;
    cosim_free(&m->v);
    for (k = 0; k < INFO.n_string; k++) release(m, m->strings[k]);
    release(m, m->strings);
    release(m, (void *)m->v.s);
    release(m, m->v.r);
    release(m, m->v.i);
    release(m, m->v.b);
    release(m, m->du);
    release(m, m->u0);
    release(m, m->role);
    release(m, m->role_index);
    release(m, m->work);
    release(m, m->next);
    release(m, m->rod);
    release(m, m->rod_seed);
    release(m, m->instance_name);
    release(m, m->resources);
    release(m, m);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    GUARD("fmi2SetupExperiment", ST_INSTANTIATED, -1);
    if (toleranceDefined && !(tolerance > 0 && isfinite(tolerance)))
        return fail(m, "fmi2SetupExperiment: tolerance must be positive, got %g", tolerance);
    if (!isfinite(startTime)) return fail(m, "fmi2SetupExperiment: start time must be finite");
    if (stopTimeDefined && !(stopTime >= startTime))
        return fail(m, "fmi2SetupExperiment: stop time %g is before start time %g", stopTime, startTime);
    m->tolerance_defined = toleranceDefined ? 1 : 0;
    m->tolerance = tolerance;
    m->start_time = startTime;
    m->stop_time_defined = stopTimeDefined ? 1 : 0;
    m->stop_time = stopTime;
    m->v.time = startTime;
    invalidate(m);
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    GUARD("fmi2EnterInitializationMode", ST_INSTANTIATED, -1);
    m->state = ST_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    double norm, max_step;
    int k, method;
    GUARD("fmi2ExitInitializationMode", ST_INIT, -1);
    for (k = 0; k < INFO.n_int; k++) {
        const cosim_int_var *var = &INFO.ints[k];
        if (m->v.i[k] < var->min || m->v.i[k] > var->max)
            return fail(m, "%s: '%s' = %d is outside its allowed range [%d, %d]", INFO.model_name, var->name, m->v.i[k],
                        var->min, var->max);
    }
    m->extension_ready = 0;
    invalidate(m);
    if (ensure_derivatives(m) != fmi2OK || ensure_outputs(m) != fmi2OK) return fmi2Error;
    for (k = 0; k < INFO.n_real; k++)
        if (INFO.reals[k].kind == COSIM_CALCULATED && check_real(m, k, m->v.r[k]) != fmi2OK)
            return fmi2Error;
    method = m->v.i[INFO.vr_solver_method];
    max_step = m->v.r[INFO.vr_solver_max_step];
    /* Parameters stiffer than the nominal ones shrink the substep in proportion. */
    norm = jacobian_norm(m);
    m->h_sub = max_step;
    if (norm > INFO.jacobian_norm_nominal && INFO.jacobian_norm_nominal > 0) m->h_sub *= INFO.jacobian_norm_nominal / norm;
    if (method == 1) debug(m, "%s: RK4 substep %g s (bound %g s, Jacobian norm %g, nominal %g)", INFO.model_name,
                           m->h_sub, max_step, norm, INFO.jacobian_norm_nominal);
    m->last_update = m->v.time;
    m->state = m->type == fmi2CoSimulation ? ST_STEP_COMPLETE : ST_EVENT;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    GUARD("fmi2Terminate", ST_STEP_COMPLETE | ST_EVENT | ST_CONTINUOUS, -1);
    m->state = ST_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    GUARD("fmi2Reset", ST_ANY_ALIVE, -1);
    cosim_free(&m->v);
    load_start_values(m);
    m->tolerance_defined = 0;
    m->stop_time_defined = 0;
    m->state = ST_INSTANTIATED;
    return fmi2OK;
}

/* --------------------------------------------------------- get and set */

static fmi2Status check_vr(Instance *m, const char *fn, fmi2ValueReference vr, int n) {
    if ((long)vr >= (long)n) return fail(m, "%s: unknown value reference %u", fn, (unsigned)vr);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    size_t k;
    GUARD("fmi2GetReal", ST_READABLE, -1);
    if (nvr > 0 && ensure_extension(m) != fmi2OK) return fmi2Error;
    for (k = 0; k < nvr; k++) {
        if (check_vr(m, "fmi2GetReal", vr[k], INFO.n_real) != fmi2OK) return fmi2Error;
        /* only what is asked for: a master reads outputs after every input it sets */
        if (m->role[vr[k]] == ROLE_DERIVATIVE && ensure_derivatives(m) != fmi2OK) return fmi2Error;
        if (m->role[vr[k]] == ROLE_COMPUTED && ensure_outputs(m) != fmi2OK) return fmi2Error;
        value[k] = m->v.r[vr[k]];
        if (!isfinite(value[k]))
            return fail(m, "fmi2GetReal: '%s' is %s at t = %.17g s", INFO.reals[vr[k]].name,
                        isnan(value[k]) ? "NaN" : "infinite", m->v.time);
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    size_t k;
    GUARD("fmi2GetInteger", ST_READABLE, -1);
    if (nvr > 0 && ensure_outputs(m) != fmi2OK) return fmi2Error;
    for (k = 0; k < nvr; k++) {
        if (check_vr(m, "fmi2GetInteger", vr[k], INFO.n_int) != fmi2OK) return fmi2Error;
        value[k] = m->v.i[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    size_t k;
    GUARD("fmi2GetBoolean", ST_READABLE, -1);
    if (nvr > 0 && ensure_outputs(m) != fmi2OK) return fmi2Error;
    for (k = 0; k < nvr; k++) {
        if (check_vr(m, "fmi2GetBoolean", vr[k], INFO.n_bool) != fmi2OK) return fmi2Error;
        value[k] = m->v.b[vr[k]] ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    size_t k;
    GUARD("fmi2GetString", ST_READABLE, -1);
    for (k = 0; k < nvr; k++) {
        if (check_vr(m, "fmi2GetString", vr[k], INFO.n_string) != fmi2OK) return fmi2Error;
        value[k] = m->v.s[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    size_t k;
    GUARD("fmi2SetReal", ST_INSTANTIATED | ST_INIT | ST_STEP_COMPLETE | ST_EVENT | ST_CONTINUOUS, -1);
    for (k = 0; k < nvr; k++) {
        const cosim_real_var *var;
        if (check_vr(m, "fmi2SetReal", vr[k], INFO.n_real) != fmi2OK) return fmi2Error;
        var = &INFO.reals[vr[k]];
        if (check_settable(m, var->name, var->kind) != fmi2OK) return fmi2Error;
        if (check_real(m, (int)vr[k], value[k]) != fmi2OK) return fmi2Error;
        m->v.r[vr[k]] = value[k];
        if (var->kind == COSIM_PARAMETER) m->extension_ready = 0;
    }
    invalidate(m);
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    size_t k;
    GUARD("fmi2SetInteger", ST_INSTANTIATED | ST_INIT | ST_STEP_COMPLETE | ST_EVENT | ST_CONTINUOUS, -1);
    for (k = 0; k < nvr; k++) {
        const cosim_int_var *var;
        if (check_vr(m, "fmi2SetInteger", vr[k], INFO.n_int) != fmi2OK) return fmi2Error;
        var = &INFO.ints[vr[k]];
        if (check_settable(m, var->name, var->kind) != fmi2OK) return fmi2Error;
        if (value[k] < var->min || value[k] > var->max)
            return fail(m, "%s: '%s' = %d is outside its allowed range [%d, %d]", INFO.model_name, var->name,
                        (int)value[k], var->min, var->max);
        m->v.i[vr[k]] = value[k];
        m->extension_ready = 0;
    }
    invalidate(m);
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    size_t k;
    GUARD("fmi2SetBoolean", ST_INSTANTIATED | ST_INIT | ST_STEP_COMPLETE | ST_EVENT | ST_CONTINUOUS, -1);
    for (k = 0; k < nvr; k++) {
        const cosim_bool_var *var;
        if (check_vr(m, "fmi2SetBoolean", vr[k], INFO.n_bool) != fmi2OK) return fmi2Error;
        var = &INFO.bools[vr[k]];
        if (check_settable(m, var->name, var->kind) != fmi2OK) return fmi2Error;
        m->v.b[vr[k]] = value[k] ? 1 : 0;
        m->extension_ready = 0;
    }
    invalidate(m);
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    size_t k;
    GUARD("fmi2SetString", ST_INSTANTIATED | ST_INIT, -1);
    for (k = 0; k < nvr; k++) {
        char *copy;
        if (check_vr(m, "fmi2SetString", vr[k], INFO.n_string) != fmi2OK) return fmi2Error;
        if (!value[k]) return fail(m, "%s: '%s' may not be set to NULL", INFO.model_name, INFO.strings[vr[k]].name);
        copy = copy_string(m, value[k]);
        if (!copy) return fail(m, "fmi2SetString: out of memory");
        release(m, m->strings[vr[k]]);
        m->strings[vr[k]] = copy;
        m->v.s[vr[k]] = copy;
        m->extension_ready = 0;
    }
    invalidate(m);
    return fmi2OK;
}

/* ------------------------------------------------------------- FMU state */

static void snapshot_free(Instance *m, Snapshot *s) {
    if (!s) return;
    release(m, s->r);
    release(m, s->du);
    release(m, s->i);
    release(m, s->b);
    release(m, s);
}

static Snapshot *snapshot_new(Instance *m) {
    Snapshot *s = (Snapshot *)alloc(m, 1, sizeof(Snapshot));
    if (!s) return NULL;
    memset(s, 0, sizeof *s);
    s->magic = SNAPSHOT_MAGIC;
    s->r = (double *)alloc(m, INFO.n_real, sizeof(double));
    s->du = (double *)alloc(m, INFO.n_inputs, sizeof(double));
    s->i = (int *)alloc(m, INFO.n_int, sizeof(int));
    s->b = (int *)alloc(m, INFO.n_bool, sizeof(int));
    if (!s->r || !s->du || !s->i || !s->b) {
        snapshot_free(m, s);
        return NULL;
    }
    return s;
}

static void snapshot_take(Instance *m, Snapshot *s) {
    s->state = m->state;
    s->time = m->v.time;
    s->h_adaptive = m->h_adaptive;
    s->last_update = m->last_update;
    memcpy(s->r, m->v.r, sizeof(double) * INFO.n_real);
    memcpy(s->du, m->du, sizeof(double) * INFO.n_inputs);
    memcpy(s->i, m->v.i, sizeof(int) * INFO.n_int);
    memcpy(s->b, m->v.b, sizeof(int) * INFO.n_bool);
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Snapshot *s;
    GUARD("fmi2GetFMUstate", ST_ANY_ALIVE, -1);
    if (!FMUstate) return fail(m, "fmi2GetFMUstate: FMUstate pointer is NULL");
    s = (Snapshot *)*FMUstate;
    if (s && s->magic != SNAPSHOT_MAGIC) return fail(m, "fmi2GetFMUstate: the given FMUstate is not one of this FMU");
    if (!s) s = snapshot_new(m);
    if (!s) return fail(m, "fmi2GetFMUstate: out of memory");
    snapshot_take(m, s);
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    Snapshot *s = (Snapshot *)FMUstate;
    GUARD("fmi2SetFMUstate", ST_ANY_ALIVE, -1);
    if (!s || s->magic != SNAPSHOT_MAGIC) return fail(m, "fmi2SetFMUstate: the given FMUstate is not one of this FMU");
    m->state = s->state;
    m->v.time = s->time;
    m->h_adaptive = s->h_adaptive;
    m->last_update = s->last_update;
    memcpy(m->v.r, s->r, sizeof(double) * INFO.n_real);
    memcpy(m->du, s->du, sizeof(double) * INFO.n_inputs);
    memcpy(m->v.i, s->i, sizeof(int) * INFO.n_int);
    memcpy(m->v.b, s->b, sizeof(int) * INFO.n_bool);
    invalidate(m);
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    GUARD("fmi2FreeFMUstate", ST_ANY_ALIVE, -1);
    if (!FMUstate || !*FMUstate) return fmi2OK;
    if (((Snapshot *)*FMUstate)->magic != SNAPSHOT_MAGIC)
        return fail(m, "fmi2FreeFMUstate: the given FMUstate is not one of this FMU");
    snapshot_free(m, (Snapshot *)*FMUstate);
    *FMUstate = NULL;
    return fmi2OK;
}

/* Serialized layout: header of ints (magic, GUID hash, counts, state), then the
 * doubles (time, step, last update, reals, input derivatives), then ints and booleans. */
#define SER_HEADER 7

static unsigned guid_hash(void) {
    unsigned h = 2166136261u;
    const char *p;
    for (p = INFO.guid; *p; p++) h = (h ^ (unsigned char)*p) * 16777619u;
    return h;
}

static size_t serialized_size(void) {
    return SER_HEADER * sizeof(int) + (3 + INFO.n_real + INFO.n_inputs) * sizeof(double) +
           (INFO.n_int + INFO.n_bool) * sizeof(int);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    GUARD("fmi2SerializedFMUstateSize", ST_ANY_ALIVE, -1);
    (void)FMUstate;
    if (!size) return fail(m, "fmi2SerializedFMUstateSize: size pointer is NULL");
    *size = serialized_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    Snapshot *s = (Snapshot *)FMUstate;
    int header[SER_HEADER];
    char *p = serializedState;
    GUARD("fmi2SerializeFMUstate", ST_ANY_ALIVE, -1);
    if (!s || s->magic != SNAPSHOT_MAGIC) return fail(m, "fmi2SerializeFMUstate: the given FMUstate is not one of this FMU");
    if (!serializedState) return fail(m, "fmi2SerializeFMUstate: serializedState is NULL");
    if (size < serialized_size())
        return fail(m, "fmi2SerializeFMUstate: buffer of %lu bytes is smaller than the %lu needed", (unsigned long)size,
                    (unsigned long)serialized_size());
    header[0] = (int)SNAPSHOT_MAGIC;
    header[1] = (int)guid_hash();
    header[2] = INFO.n_real;
    header[3] = INFO.n_inputs;
    header[4] = INFO.n_int;
    header[5] = INFO.n_bool;
    header[6] = s->state;
    memcpy(p, header, sizeof header);
    p += sizeof header;
    memcpy(p, &s->time, sizeof(double));
    p += sizeof(double);
    memcpy(p, &s->h_adaptive, sizeof(double));
    p += sizeof(double);
    memcpy(p, &s->last_update, sizeof(double));
    p += sizeof(double);
    memcpy(p, s->r, sizeof(double) * INFO.n_real);
    p += sizeof(double) * INFO.n_real;
    memcpy(p, s->du, sizeof(double) * INFO.n_inputs);
    p += sizeof(double) * INFO.n_inputs;
    memcpy(p, s->i, sizeof(int) * INFO.n_int);
    p += sizeof(int) * INFO.n_int;
    memcpy(p, s->b, sizeof(int) * INFO.n_bool);
    return fmi2OK;
}

static int valid_snapshot(const Snapshot *s) {
    int k, one_state = s->state != 0 && (s->state & (s->state - 1)) == 0 && (s->state & ST_ANY_ALIVE) == s->state;
    if (!one_state || !isfinite(s->time) || !isfinite(s->h_adaptive) || !isfinite(s->last_update)) return 0;
    for (k = 0; k < INFO.n_real; k++) /* what the model computes is recomputed: only what it is given counts */
        if (INFO.reals[k].kind != COSIM_CALCULATED && INFO.reals[k].kind != COSIM_OUTPUT &&
            INFO.reals[k].kind != COSIM_DERIVATIVE && !isfinite(s->r[k]))
            return 0;
    for (k = 0; k < INFO.n_inputs; k++)
        if (!isfinite(s->du[k])) return 0;
    return 1;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    int header[SER_HEADER];
    const char *p = serializedState;
    Snapshot *s;
    GUARD("fmi2DeSerializeFMUstate", ST_ANY_ALIVE, -1);
    if (!FMUstate || (!serializedState && size > 0))
        return fail(m, "fmi2DeSerializeFMUstate: NULL %s", FMUstate ? "serializedState" : "FMUstate pointer");
    if (size != serialized_size())
        return fail(m, "fmi2DeSerializeFMUstate: %lu bytes given, a state of %s has %lu", (unsigned long)size,
                    INFO.model_name, (unsigned long)serialized_size());
    memcpy(header, p, sizeof header);
    p += sizeof header;
    if (header[0] != (int)SNAPSHOT_MAGIC || header[1] != (int)guid_hash() || header[2] != INFO.n_real ||
        header[3] != INFO.n_inputs || header[4] != INFO.n_int || header[5] != INFO.n_bool)
        return fail(m, "fmi2DeSerializeFMUstate: the data is not a serialized state of %s", INFO.model_name);
    s = snapshot_new(m);
    if (!s) return fail(m, "fmi2DeSerializeFMUstate: out of memory");
    s->state = header[6];
    memcpy(&s->time, p, sizeof(double));
    p += sizeof(double);
    memcpy(&s->h_adaptive, p, sizeof(double));
    p += sizeof(double);
    memcpy(&s->last_update, p, sizeof(double));
    p += sizeof(double);
    memcpy(s->r, p, sizeof(double) * INFO.n_real);
    p += sizeof(double) * INFO.n_real;
    memcpy(s->du, p, sizeof(double) * INFO.n_inputs);
    p += sizeof(double) * INFO.n_inputs;
    memcpy(s->i, p, sizeof(int) * INFO.n_int);
    p += sizeof(int) * INFO.n_int;
    memcpy(s->b, p, sizeof(int) * INFO.n_bool);
    /* a damaged buffer must not become a state that reports NaN or an impossible FMI state */
    if (!valid_snapshot(s)) {
        snapshot_free(m, s);
        return fail(m, "fmi2DeSerializeFMUstate: the data is not a serialized state of %s (damaged values)",
                    INFO.model_name);
    }
    if (*FMUstate) fmi2FreeFMUstate(c, FMUstate);
    *FMUstate = s;
    return fmi2OK;
}

/* -------------------------------------------------- partial derivatives */

/* Directional derivative of any derivative, state or computed real with
 * respect to states and inputs, from the generated Jacobian product. */
static fmi2Status directional(Instance *m, const char *fn, const fmi2ValueReference unknown[], size_t n_unknown,
                              const double *seed, fmi2Real out_values[]) {
    int ns = INFO.n_states;
    double *out = (double *)alloc(m, ns + INFO.n_computed, sizeof(double));
    size_t k;
    if (!out) return fail(m, "%s: out of memory", fn);
    cosim_jacobian_product(&m->v, seed, out);
    for (k = 0; k < n_unknown; k++) {
        fmi2ValueReference vr = unknown[k];
        if (check_vr(m, fn, vr, INFO.n_real) != fmi2OK) {
            release(m, out);
            return fmi2Error;
        }
        switch (m->role[vr]) {
        case ROLE_DERIVATIVE: out_values[k] = out[m->role_index[vr]]; break;
        case ROLE_COMPUTED: out_values[k] = out[ns + m->role_index[vr]]; break;
        case ROLE_STATE: out_values[k] = seed[m->role_index[vr]]; break;
        default:
            release(m, out);
            return fail(m, "%s: '%s' is not an output or a derivative", fn, INFO.reals[vr].name);
        }
        if (!isfinite(out_values[k])) {
            release(m, out);
            return fail(m, "%s: the derivative of '%s' is not finite at t = %.17g s", fn, INFO.reals[vr].name,
                        m->v.time);
        }
    }
    release(m, out);
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    int nk = INFO.n_states + INFO.n_inputs + 1; /* + explicit time, not seeded here */
    double *seed;
    size_t k;
    fmi2Status status;
    GUARD("fmi2GetDirectionalDerivative", ST_READABLE, -1);
    if (ensure_extension(m) != fmi2OK) return fmi2Error;
    seed = (double *)alloc(m, nk, sizeof(double));
    if (!seed) return fail(m, "fmi2GetDirectionalDerivative: out of memory");
    memset(seed, 0, sizeof(double) * nk);
    for (k = 0; k < nKnown; k++) {
        fmi2ValueReference vr = vKnown_ref[k];
        if (check_vr(m, "fmi2GetDirectionalDerivative", vr, INFO.n_real) != fmi2OK) {
            release(m, seed);
            return fmi2Error;
        }
        if (!isfinite(dvKnown[k])) {
            release(m, seed);
            return fail(m, "fmi2GetDirectionalDerivative: seed of '%s' is not finite", INFO.reals[vr].name);
        }
        if (m->role[vr] == ROLE_STATE) seed[m->role_index[vr]] += dvKnown[k];
        else if (m->role[vr] == ROLE_INPUT) seed[INFO.n_states + m->role_index[vr]] += dvKnown[k];
        else {
            release(m, seed);
            return fail(m, "fmi2GetDirectionalDerivative: '%s' is not a state or an input", INFO.reals[vr].name);
        }
    }
    status = directional(m, "fmi2GetDirectionalDerivative", vUnknown_ref, nUnknown, seed, dvUnknown);
    release(m, seed);
    return status;
}

/* ------------------------------------------------------ Model Exchange */

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    GUARD("fmi2EnterEventMode", ST_EVENT | ST_CONTINUOUS, fmi2ModelExchange);
    m->state = ST_EVENT;
    return fmi2OK;
}

/* The models have no discrete states: an event changes nothing but the branch
 * the switches take, which the equations evaluate from the states directly. */
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo) {
    GUARD("fmi2NewDiscreteStates", ST_EVENT, fmi2ModelExchange);
    eventInfo->newDiscreteStatesNeeded = fmi2False;
    eventInfo->terminateSimulation = fmi2False;
    eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = fmi2False;
    eventInfo->nextEventTimeDefined = fmi2False;
    eventInfo->nextEventTime = 0.0;
    invalidate(m);
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    GUARD("fmi2EnterContinuousTimeMode", ST_EVENT, fmi2ModelExchange);
    m->state = ST_CONTINUOUS;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    GUARD("fmi2CompletedIntegratorStep", ST_CONTINUOUS, fmi2ModelExchange);
    (void)noSetFMUStatePriorToCurrentPoint;
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    if (check_finite(m, INFO.state_vr, INFO.n_states, "state") != fmi2OK) return fmi2Error;
    if (INFO.n_discrete > 0 && m->v.time > m->last_update) {
        /* the integrator's step is the discrete step here: update from the values at its end */
        int k;
        cosim_discrete_update(&m->v, m->v.time - m->last_update, m->next);
        for (k = 0; k < INFO.n_discrete; k++) m->v.r[INFO.discrete_vr[k]] = m->next[k];
        m->last_update = m->v.time;
        invalidate(m);
        return check_finite(m, INFO.discrete_vr, INFO.n_discrete, "discrete state");
    }
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    GUARD("fmi2SetTime", ST_INSTANTIATED | ST_INIT | ST_EVENT | ST_CONTINUOUS, fmi2ModelExchange);
    if (!isfinite(time)) return fail(m, "fmi2SetTime: time must be finite");
    m->v.time = time;
    invalidate(m);
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    size_t k;
    GUARD("fmi2SetContinuousStates", ST_CONTINUOUS, fmi2ModelExchange);
    if ((int)nx != INFO.n_states)
        return fail(m, "fmi2SetContinuousStates: %s has %d states, %lu given", INFO.model_name, INFO.n_states,
                    (unsigned long)nx);
    for (k = 0; k < nx; k++) {
        if (!isfinite(x[k]))
            return fail_hard(m, "%s: state '%s' set to a non-finite value at t = %.17g s", INFO.model_name,
                             INFO.reals[INFO.state_vr[k]].name, m->v.time);
        m->v.r[INFO.state_vr[k]] = x[k];
    }
    invalidate(m);
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    size_t k;
    GUARD("fmi2GetDerivatives", ST_READABLE, fmi2ModelExchange);
    if ((int)nx != INFO.n_states)
        return fail(m, "fmi2GetDerivatives: %s has %d states, %lu asked", INFO.model_name, INFO.n_states,
                    (unsigned long)nx);
    if (ensure_derivatives(m) != fmi2OK) return fmi2Error;
    for (k = 0; k < nx; k++) derivatives[k] = m->v.r[INFO.derivative_vr[k]];
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    GUARD("fmi2GetEventIndicators", ST_READABLE, fmi2ModelExchange);
    if ((int)ni != INFO.n_event_indicators)
        return fail(m, "fmi2GetEventIndicators: %s has %d event indicators, %lu asked", INFO.model_name,
                    INFO.n_event_indicators, (unsigned long)ni);
    if (ensure_extension(m) != fmi2OK) return fmi2Error;
    if (ni > 0) cosim_event_indicators(&m->v, eventIndicators);
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    size_t k;
    GUARD("fmi2GetContinuousStates", ST_READABLE, fmi2ModelExchange);
    if ((int)nx != INFO.n_states)
        return fail(m, "fmi2GetContinuousStates: %s has %d states, %lu asked", INFO.model_name, INFO.n_states,
                    (unsigned long)nx);
    for (k = 0; k < nx; k++) x[k] = m->v.r[INFO.state_vr[k]];
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    size_t k;
    GUARD("fmi2GetNominalsOfContinuousStates", ST_ANY_ALIVE, fmi2ModelExchange);
    if ((int)nx != INFO.n_states)
        return fail(m, "fmi2GetNominalsOfContinuousStates: %s has %d states, %lu asked", INFO.model_name,
                    INFO.n_states, (unsigned long)nx);
    for (k = 0; k < nx; k++) x_nominal[k] = INFO.state_nominal[k];
    return fmi2OK;
}

/* --------------------------------------------------------- Co-Simulation */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    size_t k;
    GUARD("fmi2SetRealInputDerivatives", ST_INSTANTIATED | ST_INIT | ST_STEP_COMPLETE, fmi2CoSimulation);
    for (k = 0; k < nvr; k++) {
        if (check_vr(m, "fmi2SetRealInputDerivatives", vr[k], INFO.n_real) != fmi2OK) return fmi2Error;
        if (m->role[vr[k]] != ROLE_INPUT)
            return fail(m, "fmi2SetRealInputDerivatives: '%s' is not an input", INFO.reals[vr[k]].name);
        if (order[k] != 1)
            return fail(m, "fmi2SetRealInputDerivatives: order %d for '%s'; only order 1 is supported", (int)order[k],
                        INFO.reals[vr[k]].name);
        if (!isfinite(value[k]))
            return fail(m, "fmi2SetRealInputDerivatives: derivative of '%s' is not finite", INFO.reals[vr[k]].name);
        /* the output derivatives depend on the input rates: recomputed only if one changed */
        if (m->du[m->role_index[vr[k]]] != value[k]) m->rod_valid = 0;
        m->du[m->role_index[vr[k]]] = value[k];
    }
    return fmi2OK;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    int ns = INFO.n_states, k;
    double *seed;
    size_t j;
    fmi2Status status;
    GUARD("fmi2GetRealOutputDerivatives", ST_STEP_COMPLETE | ST_TERMINATED | ST_ERROR, fmi2CoSimulation);
    for (j = 0; j < nvr; j++) {
        if (check_vr(m, "fmi2GetRealOutputDerivatives", vr[j], INFO.n_real) != fmi2OK) return fmi2Error;
        if (order[j] != 1)
            return fail(m, "fmi2GetRealOutputDerivatives: order %d for '%s'; only order 1 is provided", (int)order[j],
                        INFO.reals[vr[j]].name);
    }
    if (ensure_derivatives(m) != fmi2OK) return fmi2Error;
    if (!m->rod_valid) {
        /* dy/dt = dy/dx * dx/dt + dy/du * du/dt + partial dy/dt, for all outputs at once */
        seed = m->rod_seed;
        for (k = 0; k < ns; k++) seed[k] = m->v.r[INFO.derivative_vr[k]];
        for (k = 0; k < INFO.n_inputs; k++) seed[ns + k] = m->du[k];
        seed[ns + INFO.n_inputs] = 1.0;
        cosim_jacobian_product(&m->v, seed, m->rod);
        m->rod_valid = 1;
    }
    status = fmi2OK;
    for (j = 0; j < nvr && status == fmi2OK; j++) {
        switch (m->role[vr[j]]) {
        case ROLE_DERIVATIVE: value[j] = m->rod[m->role_index[vr[j]]]; break;
        case ROLE_COMPUTED: value[j] = m->rod[ns + m->role_index[vr[j]]]; break;
        case ROLE_STATE: value[j] = m->v.r[INFO.derivative_vr[m->role_index[vr[j]]]]; break;
        default:
            status = fail(m, "fmi2GetRealOutputDerivatives: '%s' is not an output or a derivative",
                          INFO.reals[vr[j]].name);
        }
        if (status == fmi2OK && !isfinite(value[j]))
            status = fail(m, "fmi2GetRealOutputDerivatives: the derivative of '%s' is not finite at t = %.17g s",
                          INFO.reals[vr[j]].name, m->v.time);
    }
    return status;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    double t0 = currentCommunicationPoint, h = communicationStepSize;
    int k, rc = 0;
    GUARD("fmi2DoStep", ST_STEP_COMPLETE, fmi2CoSimulation);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!(h > 0) || !isfinite(h)) return fail(m, "fmi2DoStep: communication step size must be positive, got %g", h);
    if (fabs(t0 - m->v.time) > 1e-9 * fmax(1.0, fabs(t0)))
        return fail(m, "fmi2DoStep: step starts at t = %.17g s but the FMU is at t = %.17g s", t0, m->v.time);
    if (m->stop_time_defined && t0 + h > m->stop_time + 1e-9 * fmax(1.0, fabs(m->stop_time)))
        return fail(m, "fmi2DoStep: the step to t = %.17g s goes past the stop time %.17g s set in fmi2SetupExperiment",
                    t0 + h, m->stop_time);
    /* the substep count is an int, and a step of more substeps than this does not end in useful time */
    if (INFO.n_states > 0 && m->v.i[INFO.vr_solver_method] != 2 && h / m->h_sub > RK4_MAX_SUBSTEPS)
        return fail(m, "%s: a communication step of %g s needs %.3g RK4 substeps of %g s (at most %g); "
                    "take shorter steps", INFO.model_name, h, ceil(h / m->h_sub), m->h_sub, RK4_MAX_SUBSTEPS);
    if (ensure_extension(m) != fmi2OK) return fmi2Error;
    for (k = 0; k < INFO.n_inputs; k++) m->u0[k] = m->v.r[INFO.input_vr[k]];
    /* d[n+1] = f(d[n], u[n], x[n], h): evaluated from the values at the start of the step */
    if (INFO.n_discrete > 0) cosim_discrete_update(&m->v, h, m->next);
    if (INFO.n_states > 0) {
        if (m->v.i[INFO.vr_solver_method] == 2) rc = step_dopri(m, t0, h);
        else rc = step_rk4(m, t0, h);
    }
    for (k = 0; k < INFO.n_inputs; k++) m->v.r[INFO.input_vr[k]] = m->u0[k];
    for (k = 0; k < INFO.n_discrete; k++) m->v.r[INFO.discrete_vr[k]] = m->next[k];
    m->v.time = t0 + h;
    m->last_update = m->v.time;
    invalidate(m);
    if (rc == -1)
        return fail_hard(m, "%s: Dormand-Prince step size fell below the resolution of t = %.17g s", INFO.model_name, t0);
    if (rc != 0) {
        for (k = 0; k < INFO.n_states; k++) {
            double x = m->work[k];
            if (!isfinite(x))
                return fail_hard(m, "%s: state '%s' became %s during the step from t = %.17g s", INFO.model_name,
                                 INFO.reals[INFO.state_vr[k]].name, isnan(x) ? "NaN" : "infinite", t0);
        }
        return fail_hard(m, "%s: a state became non-finite during the step from t = %.17g s", INFO.model_name, t0);
    }
    if (check_finite(m, INFO.discrete_vr, INFO.n_discrete, "discrete state") != fmi2OK) return fmi2Error;
    /* outputs and derivatives are evaluated (and checked) when read: a master usually sets
     * new inputs first, which would make them stale */
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    GUARD("fmi2CancelStep", ST_ANY_ALIVE, fmi2CoSimulation);
    return fail(m, "fmi2CancelStep: steps run synchronously, there is no pending step to cancel");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    GUARD("fmi2GetStatus", ST_STEP_COMPLETE | ST_TERMINATED | ST_ERROR, fmi2CoSimulation);
    if (s == fmi2DoStepStatus) {
        *value = fmi2OK; /* steps are synchronous: never pending */
        return fmi2OK;
    }
    return fail(m, "fmi2GetStatus: status kind %d is not provided", (int)s);
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    GUARD("fmi2GetRealStatus", ST_STEP_COMPLETE | ST_TERMINATED | ST_ERROR, fmi2CoSimulation);
    if (s == fmi2LastSuccessfulTime) {
        *value = m->v.time;
        return fmi2OK;
    }
    return fail(m, "fmi2GetRealStatus: status kind %d is not provided", (int)s);
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    GUARD("fmi2GetIntegerStatus", ST_STEP_COMPLETE | ST_TERMINATED | ST_ERROR, fmi2CoSimulation);
    (void)value;
    return fail(m, "fmi2GetIntegerStatus: status kind %d is not provided", (int)s);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    GUARD("fmi2GetBooleanStatus", ST_STEP_COMPLETE | ST_TERMINATED | ST_ERROR, fmi2CoSimulation);
    if (s == fmi2Terminated) {
        *value = fmi2False;
        return fmi2OK;
    }
    return fail(m, "fmi2GetBooleanStatus: status kind %d is not provided", (int)s);
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    GUARD("fmi2GetStringStatus", ST_STEP_COMPLETE | ST_TERMINATED | ST_ERROR, fmi2CoSimulation);
    (void)value;
    return fail(m, "fmi2GetStringStatus: status kind %d is not provided", (int)s);
}
