/* Model-independent core of the generic runtime (see cosim_runtime.h).
 *
 * Co-Simulation steps the model with an embedded integrator: fixed RK4
 * substeps (bounded from the model's fastest eigenvalue) or an adaptive
 * Dormand-Prince 5(4) pair using the tolerance the importer sets.  This file
 * must never name a model nor an FMI version's types. */

#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cosim_runtime.h"

#define INFO cosim_model

/* What a FMU state snapshot keeps: everything that evolves during a simulation. */
typedef struct {
    unsigned magic;
    int state;
    double time, h_adaptive, last_update;
    double *r, *du;
    int *i, *b;
    char **s;          /* owned copies of the strings (parameters a state holds too) */
} Snapshot;

#define SNAPSHOT_MAGIC 0x43534d31u /* "CSM1" */
#define RK4_MAX_SUBSTEPS 1e6

/* ------------------------------------------------------------------ memory */

static void *alloc(cosim_instance *m, size_t n, size_t size) {
    if (n == 0) n = 1;
    if (m->host.allocate) return m->host.allocate(n, size);
    return calloc(n, size);
}

static void release(cosim_instance *m, void *p) {
    if (!p) return;
    if (m->host.release) m->host.release(p);
    else free(p);
}

static char *copy_string(cosim_instance *m, const char *s) {
    size_t n = strlen(s ? s : "") + 1;
    char *c = (char *)alloc(m, n, 1);
    if (c) memcpy(c, s ? s : "", n);
    return c;
}

/* ----------------------------------------------------------------- logging */

static void vlog(cosim_instance *m, int status, const char *category, const char *fmt, va_list ap) {
    char buf[1024];
    size_t k;
    if (!m->host.emit) return;
    if (status == CR_OK && !m->logging_on) return;
    vsnprintf(buf, sizeof buf, fmt, ap);
    /* Loggers may treat the message as a printf format. */
    for (k = 0; buf[k]; k++)
        if (buf[k] == '%') buf[k] = '_';
    m->host.emit(m, status, category, buf);
}

int cr_fail(cosim_instance *m, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vlog(m, CR_ERROR, "logStatusError", fmt, ap);
    va_end(ap);
    return CR_ERROR;
}

/* The FMU cannot go on; only get, reset or free remain allowed. */
int cr_fail_hard(cosim_instance *m, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vlog(m, CR_ERROR, "logStatusError", fmt, ap);
    va_end(ap);
    m->state = ST_ERROR;
    return CR_ERROR;
}

void cr_debug(cosim_instance *m, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vlog(m, CR_OK, "logEvents", fmt, ap);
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

CR_NOINLINE int cr_refuse(cosim_instance *m, const char *fn, int states, int need_type) {
    if (!m) return 0;
    if (need_type >= 0 && m->type != need_type) {
        cr_fail(m, "%s: %s is not available in %s", fn,
                need_type == CR_CO_SIMULATION ? "a Co-Simulation function" : "a Model Exchange function",
                m->type == CR_CO_SIMULATION ? "a Co-Simulation instance" : "a Model Exchange instance");
        return 0;
    }
    if (!(m->state & states)) {
        cr_fail(m, "%s may not be called in state '%s'", fn, state_name(m->state));
        return 0;
    }
    return 1;
}

/* ------------------------------------------------------------- evaluation */

static void invalidate(cosim_instance *m) {
    m->fresh &= FRESH_EXTENSION;
    m->rod_valid = 0;
}

/* Bit for bit: a -0.0 or a NaN payload that differs sets the extension up again, which is safe. */
static int same_setup(const cosim_instance *m) {
    int k;
    for (k = 0; k < INFO.n_real; k++)
        if (INFO.reals[k].kind == COSIM_PARAMETER && memcmp(&m->setup_r[k], &m->v.r[k], sizeof(double)) != 0)
            return 0;
    if (INFO.n_int && memcmp(m->setup_i, m->v.i, sizeof(int) * INFO.n_int) != 0) return 0;
    if (INFO.n_bool && memcmp(m->setup_b, m->v.b, sizeof(int) * INFO.n_bool) != 0) return 0;
    for (k = 0; k < INFO.n_string; k++)
        if (strcmp(m->setup_s[k], m->v.s[k]) != 0) return 0;
    return 1;
}

/* dst[k] = a copy of src[k] for each of the model's strings, the old copies released;
 * CR_ERROR when out of memory (the strings copied so far are kept). */
static int copy_strings(cosim_instance *m, char **dst, const char *const *src) {
    int k;
    for (k = 0; k < INFO.n_string; k++) {
        char *copy = copy_string(m, src[k]);
        if (!copy) return CR_ERROR;
        release(m, dst[k]);
        dst[k] = copy;
    }
    return CR_OK;
}

static int remember_setup(cosim_instance *m) {
    memcpy(m->setup_r, m->v.r, sizeof(double) * INFO.n_real);
    if (INFO.n_int) memcpy(m->setup_i, m->v.i, sizeof(int) * INFO.n_int);
    if (INFO.n_bool) memcpy(m->setup_b, m->v.b, sizeof(int) * INFO.n_bool);
    return copy_strings(m, m->setup_s, m->v.s);
}

/* The slow half of ensure_extension, out of line: most calls find the extension ready, and
 * keeping this (with its message buffer) apart lets that test inline into every caller. */
static CR_NOINLINE int set_up_extension(cosim_instance *m) {
    char msg[512];
    cosim_calculate_parameters(&m->v);
    m->v.step_constants_valid = 0;
    if (m->extension_alive && same_setup(m)) {
        m->fresh |= FRESH_EXTENSION;
        return CR_OK;
    }
    msg[0] = 0;
    cosim_free(&m->v);
    m->extension_alive = 0;
    if (cosim_initialize(&m->v, m->resources, msg, sizeof msg) != 0)
        return cr_fail(m, "%s: initialization failed: %s", INFO.model_name, msg);
    if (remember_setup(m) != CR_OK) return cr_fail(m, "%s: out of memory", INFO.model_name);
    m->extension_alive = 1;
    m->fresh |= FRESH_EXTENSION;
    return CR_OK;
}

static inline int ensure_extension(cosim_instance *m) {
    return (m->fresh & FRESH_EXTENSION) ? CR_OK : set_up_extension(m);
}

/* 1 if no x[k] is infinite or NaN: x 0 is a signed zero for a finite x and a NaN (an exponent
 * of all ones) for the others, so one or of all the products tells, without a branch per value,
 * and long runs (an evaluation's hundreds of filter states) vectorize. */
static int all_finite(const double *x, int n) {
    uint64_t any = 0, u;
    int k;
    for (k = 0; k < n; k++) {
        double zero = x[k] * 0.0;
        memcpy(&u, &zero, sizeof u);
        any |= u;
    }
    return (any & 0x7ff0000000000000ULL) == 0;
}

static int check_finite(cosim_instance *m, const int *vrs, int n, const char *what) {
    int k;
    for (k = 0; k < n; k++) {
        double x = m->v.r[vrs[k]];
        if (!isfinite(x))
            return cr_fail_hard(m, "%s: %s '%s' is %s at t = %.17g s", INFO.model_name, what,
                             INFO.reals[vrs[k]].name, isnan(x) ? "NaN" : "infinite", m->v.time);
    }
    return CR_OK;
}

/* The evaluations behind ensure_derivatives and ensure_outputs, out of line for the same
 * reason as set_up_extension: a get usually finds them valid. */
static CR_NOINLINE int evaluate_derivatives(cosim_instance *m) {
    if (ensure_extension(m) != CR_OK) return CR_ERROR;
    cosim_derivatives(&m->v);
    if (check_finite(m, INFO.derivative_vr, INFO.n_states, "derivative") != CR_OK) return CR_ERROR;
    m->fresh |= FRESH_DERIVATIVES;
    return CR_OK;
}

static CR_NOINLINE int evaluate_outputs(cosim_instance *m) {
    if (ensure_extension(m) != CR_OK) return CR_ERROR;
    cosim_outputs(&m->v);
    if (check_finite(m, INFO.computed_vr, INFO.n_computed, "output") != CR_OK) return CR_ERROR;
    m->fresh |= FRESH_OUTPUTS;
    return CR_OK;
}

static inline int ensure_derivatives(cosim_instance *m) {
    return (m->fresh & FRESH_DERIVATIVES) ? CR_OK : evaluate_derivatives(m);
}

static inline int ensure_outputs(cosim_instance *m) { return (m->fresh & FRESH_OUTPUTS) ? CR_OK : evaluate_outputs(m); }

/* ----------------------------------------------------------- value checks */

static int check_real(cosim_instance *m, int vr, double x) {
    const cosim_real_var *var = &INFO.reals[vr];
    if (!isfinite(x))
        return cr_fail(m, "%s: '%s' may not be set to %s", INFO.model_name, var->name, isnan(x) ? "NaN" : "an infinite value");
    if (x < var->min || x > var->max)
        return cr_fail(m, "%s: '%s' = %.10g %s is outside its allowed range [%.10g, %.10g]", INFO.model_name, var->name, x,
                    var->unit, var->min, var->max);
    return CR_OK;
}

/* Parameters may change only until initialization ends; inputs always. */
static int check_settable(cosim_instance *m, const char *name, int kind) {
    int before_run = m->state & (ST_INSTANTIATED | ST_INIT);
    switch (kind) {
    case COSIM_PARAMETER:
    case COSIM_SOLVER:
        if (before_run) return CR_OK;
        return cr_fail(m, "%s: parameter '%s' is fixed once initialization has ended", INFO.model_name, name);
    case COSIM_INPUT:
        return CR_OK;
    case COSIM_STATE:
    case COSIM_DISCRETE:
        if (before_run) return CR_OK;
        return cr_fail(m, "%s: state '%s' can only be given a start value before initialization ends", INFO.model_name, name);
    default:
        return cr_fail(m, "%s: '%s' is computed by the model and cannot be set", INFO.model_name, name);
    }
}

/* ------------------------------------------------------------ integrators */

static void set_inputs_at(cosim_instance *m, double t0, double t) {
    int k;
    for (k = 0; k < INFO.n_inputs; k++) m->v.r[INFO.input_vr[k]] = m->u0[k] + m->du[k] * (t - t0);
}

static void rhs(cosim_instance *m, double t0, double t, const double *x, double *dx) {
    int k;
    for (k = 0; k < INFO.n_states; k++) m->v.r[INFO.state_vr[k]] = x[k];
    set_inputs_at(m, t0, t);
    m->v.time = t;
    cosim_derivatives(&m->v);
    for (k = 0; k < INFO.n_states; k++) dx[k] = m->v.r[INFO.derivative_vr[k]];
}

/* The first stage of a step, f(x, u) at t0: the state derivatives a get of output derivatives
 * has just evaluated (an extrapolating master reads them before every step) are that very
 * computation when the inputs at t0 (u0 + du 0, which is u0 but for a -0.0) and, if the
 * derivatives read it, the time are bit for bit the values they were evaluated from.  (A
 * master's t0 = n h and the FMU's time, the last t0 + h, often differ in the last bit.) */
static void first_stage(cosim_instance *m, double t0, const double *x, double *dx) {
    int k;
    if ((m->fresh & FRESH_DERIVATIVES) && (m->v.time == t0 || !INFO.derivatives_use_time)) {
        for (k = 0; k < INFO.n_inputs; k++) {
            double u = m->u0[k] + m->du[k] * 0.0;
            if (memcmp(&u, &m->v.r[INFO.input_vr[k]], sizeof u) != 0) break;
        }
        if (k == INFO.n_inputs) {
            for (k = 0; k < INFO.n_states; k++) dx[k] = m->v.r[INFO.derivative_vr[k]];
            return;
        }
    }
    rhs(m, t0, t0, x, dx);
}

/* Substeps of an RK4 step of h, at most h_sub each.  A master keeps h from step to step:
 * the last count is reused while h and h_sub are those it was computed from. */
static int rk4_substeps(cosim_instance *m, double h) {
    int nsub;
    if (h == m->rk4_h && m->h_sub == m->rk4_h_sub) return m->rk4_nsub;
    nsub = (int)ceil(h / m->h_sub - 1e-9);
    if (nsub < 1) nsub = 1;
    m->rk4_h = h;
    m->rk4_h_sub = m->h_sub;
    m->rk4_nsub = nsub;
    return nsub;
}

/* Classic RK4 with equal substeps; substep k starts at t0 + k*dt exactly. */
static int step_rk4(cosim_instance *m, double t0, double h) {
    int n = INFO.n_states, j, k, nsub;
    double *x = m->work, *xt = x + n, *k1 = xt + n, *k2 = k1 + n, *k3 = k2 + n, *k4 = k3 + n;
    double dt;
    nsub = rk4_substeps(m, h);
    dt = h / nsub;
    for (j = 0; j < n; j++) x[j] = m->v.r[INFO.state_vr[j]];
    for (k = 0; k < nsub; k++) {
        double t = t0 + k * dt;
        if (k == 0) first_stage(m, t0, x, k1);
        else rhs(m, t0, t, x, k1);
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
static int step_dopri(cosim_instance *m, double t0, double h) {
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
    first_stage(m, t0, x, k1);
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
static double jacobian_norm(cosim_instance *m) {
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

void cr_invalidate(cosim_instance *m) { invalidate(m); }

/* ----------------------------------------------------- instance lifecycle */

static void load_start_values(cosim_instance *m) {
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
    m->fresh &= ~FRESH_EXTENSION;
    m->v.step_constants_valid = 0;
    invalidate(m);
}

/* What a get of a real needs up to date (FRESH_ bits), by its role: as cr_prepare_real. */
static const int GET_NEEDS[] = {
    [ROLE_NONE] = FRESH_EXTENSION, [ROLE_STATE] = FRESH_EXTENSION, [ROLE_INPUT] = FRESH_EXTENSION,
    [ROLE_DERIVATIVE] = FRESH_EXTENSION | FRESH_DERIVATIVES, [ROLE_COMPUTED] = FRESH_EXTENSION | FRESH_OUTPUTS};

/* The ranges behind the common case of a set (see cosim_runtime.h), from the model's declarations. */
static void fill_input_ranges(cosim_instance *m) {
    int k;
    for (k = 0; k < INFO.n_real; k++) {
        const cosim_real_var *var = &INFO.reals[k];
        if (var->kind == COSIM_INPUT) {
            m->input_range[k].lo = var->min > -DBL_MAX ? var->min : -DBL_MAX;
            m->input_range[k].hi = var->max < DBL_MAX ? var->max : DBL_MAX;
        } else {
            m->input_range[k].lo = HUGE_VAL;
            m->input_range[k].hi = -HUGE_VAL;
        }
    }
}

cosim_instance *cr_instantiate(const cr_host *host, const char *fn, const char *instance_name, int type,
                               const char *token_word, const char *token, const char *resources, int logging_on) {
    cosim_instance tmp, *m;
    int k, n_work;
    memset(&tmp, 0, sizeof tmp);
    tmp.host = *host;
    tmp.instance_name = (char *)(instance_name ? instance_name : "?");
    if (!instance_name || !*instance_name) {
        cr_fail(&tmp, "%s: the instance name must not be empty", fn);
        return NULL;
    }
    if (type != CR_CO_SIMULATION && type != CR_MODEL_EXCHANGE) {
        cr_fail(&tmp, "%s: unknown FMU type %d", fn, type);
        return NULL;
    }
    if (!token || strcmp(token, INFO.guid) != 0) {
        cr_fail(&tmp, "%s: %s '%s' does not match this binary of %s (%s)", fn, token_word, token ? token : "(null)",
                INFO.model_name, INFO.guid);
        return NULL;
    }
    m = (cosim_instance *)alloc(&tmp, 1, sizeof(cosim_instance));
    if (!m) return NULL;
    memset(m, 0, sizeof *m);
    m->host = *host;
    m->type = type;
    m->logging_on = logging_on ? 1 : 0;
    m->instance_name = copy_string(m, instance_name);
    m->resources = copy_string(m, resources ? resources : "");
    m->v.r = (double *)alloc(m, INFO.n_real, sizeof(double));
    m->v.i = (int *)alloc(m, INFO.n_int, sizeof(int));
    m->v.b = (int *)alloc(m, INFO.n_bool, sizeof(int));
    m->strings = (char **)alloc(m, INFO.n_string, sizeof(char *));
    m->v.s = (const char **)alloc(m, INFO.n_string, sizeof(char *));
    m->du = (double *)alloc(m, INFO.n_inputs, sizeof(double));
    m->u0 = (double *)alloc(m, INFO.n_inputs, sizeof(double));
    m->role = (int *)alloc(m, INFO.n_real, sizeof(int));
    m->role_index = (int *)alloc(m, INFO.n_real, sizeof(int));
    m->input_range = alloc(m, INFO.n_real, sizeof *m->input_range);
    n_work = 10 * (INFO.n_states > 0 ? INFO.n_states : 1);
    m->work = (double *)alloc(m, n_work, sizeof(double));
    m->next = (double *)alloc(m, INFO.n_discrete, sizeof(double));
    m->v.step_constants = (double *)alloc(m, INFO.n_step_constants, sizeof(double));
    m->rod_seed = (double *)alloc(m, 2 * INFO.n_states + INFO.n_inputs + 1 + INFO.n_computed, sizeof(double));
    m->rod = m->rod_seed ? m->rod_seed + INFO.n_states + INFO.n_inputs + 1 : NULL;
    m->rod_at = (int *)alloc(m, INFO.n_real, sizeof(int));
    m->setup_r = (double *)alloc(m, INFO.n_real, sizeof(double));
    m->setup_i = (int *)alloc(m, INFO.n_int, sizeof(int));
    m->setup_b = (int *)alloc(m, INFO.n_bool, sizeof(int));
    m->setup_s = (char **)alloc(m, INFO.n_string, sizeof(char *));
    if (!m->rod_seed || !m->instance_name || !m->resources || !m->v.r || !m->v.i || !m->v.b || !m->strings || !m->v.s || !m->du ||
        !m->u0 || !m->role || !m->role_index || !m->work || !m->next || !m->rod_at || !m->v.step_constants ||
        !m->setup_r || !m->setup_i || !m->setup_b || !m->setup_s || !m->input_range) {
        cr_fail(m, "%s: out of memory", fn);
        return NULL;
    }
    for (k = 0; k < INFO.n_string; k++) m->strings[k] = m->setup_s[k] = NULL;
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
    for (k = 0; k < INFO.n_real; k++) {
        int at = -1, i = m->role_index[k];
        if (m->role[k] == ROLE_STATE) at = i;
        else if (m->role[k] == ROLE_DERIVATIVE) at = (int)(m->rod - m->rod_seed) + i;
        else if (m->role[k] == ROLE_COMPUTED) at = (int)(m->rod - m->rod_seed) + INFO.n_states + i;
        m->rod_at[k] = at;
    }
    fill_input_ranges(m);
    m->discrete_base = INFO.n_discrete > 0 ? INFO.discrete_vr[0] : -1;
    for (k = 1; k < INFO.n_discrete; k++)
        if (INFO.discrete_vr[k] != INFO.discrete_vr[0] + k) m->discrete_base = -1;
    load_start_values(m);
    m->state = ST_INSTANTIATED;
    return m;
}

void cr_free_instance(cosim_instance *m) {
    int k;
    if (!m) return;
    cosim_free(&m->v);
    for (k = 0; k < INFO.n_string; k++) {
        release(m, m->strings[k]);
        release(m, m->setup_s[k]);
    }
    release(m, m->strings);
    release(m, m->setup_s);
    release(m, m->setup_r);
    release(m, m->setup_i);
    release(m, m->setup_b);
    release(m, (void *)m->v.s);
    release(m, m->v.r);
    release(m, m->v.i);
    release(m, m->v.b);
    release(m, m->du);
    release(m, m->u0);
    release(m, m->role);
    release(m, m->role_index);
    release(m, m->input_range);
    release(m, m->work);
    release(m, m->next);
    release(m, m->v.step_constants);
    release(m, m->rod_seed);
    release(m, m->rod_at);
    release(m, m->instance_name);
    release(m, m->resources);
    release(m, m);
}

int cr_setup(cosim_instance *m, const char *fn, int tolerance_defined, double tolerance, double start_time,
             int stop_time_defined, double stop_time) {
    if (tolerance_defined && !(tolerance > 0 && isfinite(tolerance)))
        return cr_fail(m, "%s: tolerance must be positive, got %g", fn, tolerance);
    if (!isfinite(start_time)) return cr_fail(m, "%s: start time must be finite", fn);
    if (stop_time_defined && !(stop_time >= start_time))
        return cr_fail(m, "%s: stop time %g is before start time %g", fn, stop_time, start_time);
    m->tolerance_defined = tolerance_defined ? 1 : 0;
    m->tolerance = tolerance;
    m->start_time = start_time;
    m->stop_time_defined = stop_time_defined ? 1 : 0;
    m->stop_time = stop_time;
    m->v.time = start_time;
    invalidate(m);
    return CR_OK;
}

int cr_exit_initialization(cosim_instance *m) {
    double norm, max_step;
    int k, method;
    for (k = 0; k < INFO.n_int; k++) {
        const cosim_int_var *var = &INFO.ints[k];
        if (m->v.i[k] < var->min || m->v.i[k] > var->max)
            return cr_fail(m, "%s: '%s' = %d is outside its allowed range [%d, %d]", INFO.model_name, var->name,
                           m->v.i[k], var->min, var->max);
    }
    /* an extension set up during initialization mode is kept: every parameter set since
     * then has cleared FRESH_EXTENSION, and setting one up again can be costly (a road
     * synthesizes its grid) */
    invalidate(m);
    if (ensure_derivatives(m) != CR_OK || ensure_outputs(m) != CR_OK) return CR_ERROR;
    for (k = 0; k < INFO.n_real; k++)
        if (INFO.reals[k].kind == COSIM_CALCULATED && check_real(m, k, m->v.r[k]) != CR_OK) return CR_ERROR;
    method = m->v.i[INFO.vr_solver_method];
    max_step = m->v.r[INFO.vr_solver_max_step];
    /* Parameters stiffer than the nominal ones shrink the substep in proportion. */
    norm = jacobian_norm(m);
    m->h_sub = max_step;
    if (norm > INFO.jacobian_norm_nominal && INFO.jacobian_norm_nominal > 0)
        m->h_sub *= INFO.jacobian_norm_nominal / norm;
    if (method == 1)
        cr_debug(m, "%s: RK4 substep %g s (bound %g s, Jacobian norm %g, nominal %g)", INFO.model_name, m->h_sub,
                 max_step, norm, INFO.jacobian_norm_nominal);
    m->last_update = m->v.time;
    m->state = m->type == CR_CO_SIMULATION ? ST_STEP_COMPLETE : ST_EVENT;
    return CR_OK;
}

/* The extension stays alive: the next set-up keeps it if the parameters are the same. */
void cr_reset(cosim_instance *m) {
    load_start_values(m);
    m->tolerance_defined = 0;
    m->stop_time_defined = 0;
    m->state = ST_INSTANTIATED;
}

/* --------------------------------------------------------- get and set */

int cr_check_vr(cosim_instance *m, const char *fn, unsigned vr, int n) {
    if ((long)vr >= (long)n) return cr_fail(m, "%s: unknown value reference %u", fn, vr);
    return CR_OK;
}

int cr_prepare_reals(cosim_instance *m) {
    if (ensure_derivatives(m) != CR_OK || ensure_outputs(m) != CR_OK) return CR_ERROR;
    return CR_OK;
}

int cr_prepare_outputs(cosim_instance *m) { return ensure_outputs(m); }

/* Only what is asked for: a master reads outputs after every input it sets. */
int cr_prepare_real(cosim_instance *m, unsigned vr) {
    if (ensure_extension(m) != CR_OK) return CR_ERROR;
    if ((long)vr >= (long)INFO.n_real) return CR_OK; /* the caller refuses it by name */
    if (m->role[vr] == ROLE_DERIVATIVE && ensure_derivatives(m) != CR_OK) return CR_ERROR;
    if (m->role[vr] == ROLE_COMPUTED && ensure_outputs(m) != CR_OK) return CR_ERROR;
    return CR_OK;
}

/* Out of line: cr_set_reals calls it only for what its common path does not take. */
CR_NOINLINE int cr_set_real(cosim_instance *m, const char *fn, unsigned vr, double x) {
    const cosim_real_var *var;
    if (cr_check_vr(m, fn, vr, INFO.n_real) != CR_OK) return CR_ERROR;
    var = &INFO.reals[vr];
    if (check_settable(m, var->name, var->kind) != CR_OK) return CR_ERROR;
    if (check_real(m, (int)vr, x) != CR_OK) return CR_ERROR;
    m->v.r[vr] = x;
    if (var->kind == COSIM_PARAMETER) m->fresh &= ~FRESH_EXTENSION;
    invalidate(m);
    return CR_OK;
}

/* Values set one call at a time, as cr_set_real would one by one, but inputs within their
 * range (the common case) are stored at once and the call invalidates once.  A value refused
 * stops the call with the values before it stored, as before.  The common case runs in a loop
 * of its own, with no call in it, so that its pointers stay in registers; from the first value
 * it does not take on, the values go one by one. */
int cr_set_reals(cosim_instance *m, const char *fn, const unsigned vr[], size_t n, const double x[]) {
    const struct cr_range *range = m->input_range;
    double *reals = m->v.r;
    size_t k;
    for (k = 0; k < n; k++) {
        unsigned r = vr[k];
        if (!(r < (unsigned)INFO.n_real && x[k] >= range[r].lo && x[k] <= range[r].hi)) break;
        reals[r] = x[k];
    }
    for (; k < n; k++)
        if (cr_set_real(m, fn, vr[k], x[k]) != CR_OK) {
            if (k > 0) invalidate(m);
            return CR_ERROR;
        }
    if (n > 0) invalidate(m);
    return CR_OK;
}

/* Reals read in one call, each brought up to date first as cr_prepare_real does, only as far
 * as it needs (a master reads outputs after every input it sets).  One test per value (its
 * GET_NEEDS against what is fresh) tells whether that has anything to do: during a get
 * nothing becomes stale.  The first unknown or non-finite value stops the call, the values
 * before it written. */
int cr_get_reals(cosim_instance *m, const char *fn, const unsigned vr[], size_t n, double value[]) {
    size_t k;
    int stale = ~m->fresh;
    const int *role = m->role;
    const double *reals = m->v.r; /* in locals: the compiler cannot tell that value[] is not them */
    for (k = 0; k < n; k++) {
        unsigned r = vr[k];
        double x;
        if (r >= (unsigned)INFO.n_real) return cr_fail(m, "%s: unknown value reference %u", fn, r);
        if (GET_NEEDS[role[r]] & stale) {
            if (cr_prepare_real(m, r) != CR_OK) return CR_ERROR;
            stale = ~m->fresh;
            reals = m->v.r;
        }
        x = value[k] = reals[r];
        if (!isfinite(x))
            return cr_fail(m, "%s: '%s' is %s at t = %.17g s", fn, INFO.reals[r].name, isnan(x) ? "NaN" : "infinite",
                           m->v.time);
    }
    return CR_OK;
}

int cr_set_int(cosim_instance *m, const char *fn, unsigned vr, int x) {
    const cosim_int_var *var;
    if (cr_check_vr(m, fn, vr, INFO.n_int) != CR_OK) return CR_ERROR;
    var = &INFO.ints[vr];
    if (check_settable(m, var->name, var->kind) != CR_OK) return CR_ERROR;
    if (x < var->min || x > var->max)
        return cr_fail(m, "%s: '%s' = %d is outside its allowed range [%d, %d]", INFO.model_name, var->name, x,
                       var->min, var->max);
    m->v.i[vr] = x;
    m->fresh &= ~FRESH_EXTENSION;
    invalidate(m);
    return CR_OK;
}

int cr_set_bool(cosim_instance *m, const char *fn, unsigned vr, int x) {
    const cosim_bool_var *var;
    if (cr_check_vr(m, fn, vr, INFO.n_bool) != CR_OK) return CR_ERROR;
    var = &INFO.bools[vr];
    if (check_settable(m, var->name, var->kind) != CR_OK) return CR_ERROR;
    m->v.b[vr] = x ? 1 : 0;
    m->fresh &= ~FRESH_EXTENSION;
    invalidate(m);
    return CR_OK;
}

int cr_set_string(cosim_instance *m, const char *fn, unsigned vr, const char *s) {
    char *copy;
    if (cr_check_vr(m, fn, vr, INFO.n_string) != CR_OK) return CR_ERROR;
    if (!s) return cr_fail(m, "%s: '%s' may not be set to NULL", INFO.model_name, INFO.strings[vr].name);
    copy = copy_string(m, s);
    if (!copy) return cr_fail(m, "%s: out of memory", fn);
    release(m, m->strings[vr]);
    m->strings[vr] = copy;
    m->v.s[vr] = copy;
    m->fresh &= ~FRESH_EXTENSION;
    invalidate(m);
    return CR_OK;
}

/* ------------------------------------------------------------- FMU state */

static void snapshot_free(cosim_instance *m, Snapshot *s) {
    if (!s) return;
    release(m, s->r);
    release(m, s->du);
    release(m, s->i);
    release(m, s->b);
    if (s->s) {
        int k;
        for (k = 0; k < INFO.n_string; k++) release(m, s->s[k]);
        release(m, s->s);
    }
    release(m, s);
}

static Snapshot *snapshot_new(cosim_instance *m) {
    Snapshot *s = (Snapshot *)alloc(m, 1, sizeof(Snapshot));
    if (!s) return NULL;
    memset(s, 0, sizeof *s);
    s->magic = SNAPSHOT_MAGIC;
    s->r = (double *)alloc(m, INFO.n_real, sizeof(double));
    s->du = (double *)alloc(m, INFO.n_inputs, sizeof(double));
    s->i = (int *)alloc(m, INFO.n_int, sizeof(int));
    s->b = (int *)alloc(m, INFO.n_bool, sizeof(int));
    s->s = (char **)alloc(m, INFO.n_string, sizeof(char *));
    if (s->s) memset(s->s, 0, sizeof(char *) * (INFO.n_string > 0 ? INFO.n_string : 1));
    if (!s->r || !s->du || !s->i || !s->b || !s->s) {
        snapshot_free(m, s);
        return NULL;
    }
    return s;
}

static int snapshot_take(cosim_instance *m, Snapshot *s) {
    if (copy_strings(m, s->s, m->v.s) != CR_OK) return CR_ERROR;
    s->state = m->state;
    s->time = m->v.time;
    s->h_adaptive = m->h_adaptive;
    s->last_update = m->last_update;
    memcpy(s->r, m->v.r, sizeof(double) * INFO.n_real);
    memcpy(s->du, m->du, sizeof(double) * INFO.n_inputs);
    memcpy(s->i, m->v.i, sizeof(int) * INFO.n_int);
    memcpy(s->b, m->v.b, sizeof(int) * INFO.n_bool);
    return CR_OK;
}

int cr_get_state(cosim_instance *m, const char *fn, void **state) {
    Snapshot *s;
    if (!state) return cr_fail(m, "%s: FMUstate pointer is NULL", fn);
    s = (Snapshot *)*state;
    if (s && s->magic != SNAPSHOT_MAGIC) return cr_fail(m, "%s: the given FMUstate is not one of this FMU", fn);
    if (!s) s = snapshot_new(m);
    if (!s || snapshot_take(m, s) != CR_OK) {
        if (s != (Snapshot *)*state) snapshot_free(m, s);
        return cr_fail(m, "%s: out of memory", fn);
    }
    *state = s;
    return CR_OK;
}

int cr_set_state(cosim_instance *m, const char *fn, void *state) {
    Snapshot *s = (Snapshot *)state;
    int k;
    if (!s || s->magic != SNAPSHOT_MAGIC) return cr_fail(m, "%s: the given FMUstate is not one of this FMU", fn);
    if (copy_strings(m, m->strings, (const char *const *)s->s) != CR_OK) return cr_fail(m, "%s: out of memory", fn);
    for (k = 0; k < INFO.n_string; k++) m->v.s[k] = m->strings[k];
    m->state = s->state;
    m->v.time = s->time;
    m->h_adaptive = s->h_adaptive;
    m->last_update = s->last_update;
    memcpy(m->v.r, s->r, sizeof(double) * INFO.n_real);
    memcpy(m->du, s->du, sizeof(double) * INFO.n_inputs);
    memcpy(m->v.i, s->i, sizeof(int) * INFO.n_int);
    memcpy(m->v.b, s->b, sizeof(int) * INFO.n_bool);
    /* the state may hold other parameter values */
    m->v.step_constants_valid = 0;
    m->fresh &= ~FRESH_EXTENSION;
    invalidate(m);
    return CR_OK;
}

int cr_free_state(cosim_instance *m, const char *fn, void **state) {
    if (!state || !*state) return CR_OK;
    if (((Snapshot *)*state)->magic != SNAPSHOT_MAGIC)
        return cr_fail(m, "%s: the given FMUstate is not one of this FMU", fn);
    snapshot_free(m, (Snapshot *)*state);
    *state = NULL;
    return CR_OK;
}

/* Serialized layout: header of ints (magic, GUID hash, counts, state), then the
 * doubles (time, step, last update, reals, input derivatives), then ints and booleans,
 * then each string with its terminating NUL. */
#define SER_HEADER 7

static unsigned guid_hash(void) {
    unsigned h = 2166136261u;
    const char *p;
    for (p = INFO.guid; *p; p++) h = (h ^ (unsigned char)*p) * 16777619u;
    return h;
}

static size_t fixed_size(void) {
    return SER_HEADER * sizeof(int) + (3 + INFO.n_real + INFO.n_inputs) * sizeof(double) +
           (INFO.n_int + INFO.n_bool) * sizeof(int);
}

static size_t serialized_size(const Snapshot *s) {
    size_t n = fixed_size();
    int k;
    for (k = 0; k < INFO.n_string; k++) n += strlen(s->s[k]) + 1;
    return n;
}

int cr_serialized_size(cosim_instance *m, const char *fn, void *state, size_t *size) {
    Snapshot *s = (Snapshot *)state;
    if (!s || s->magic != SNAPSHOT_MAGIC) return cr_fail(m, "%s: the given FMUstate is not one of this FMU", fn);
    if (!size) return cr_fail(m, "%s: size pointer is NULL", fn);
    *size = serialized_size(s);
    return CR_OK;
}

int cr_serialize(cosim_instance *m, const char *fn, void *state, char *buffer, size_t size) {
    Snapshot *s = (Snapshot *)state;
    int header[SER_HEADER], k;
    char *p = buffer;
    if (!s || s->magic != SNAPSHOT_MAGIC) return cr_fail(m, "%s: the given FMUstate is not one of this FMU", fn);
    if (!buffer) return cr_fail(m, "%s: serializedState is NULL", fn);
    if (size < serialized_size(s))
        return cr_fail(m, "%s: buffer of %lu bytes is smaller than the %lu needed", fn, (unsigned long)size,
                       (unsigned long)serialized_size(s));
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
    p += sizeof(int) * INFO.n_bool;
    for (k = 0; k < INFO.n_string; k++) {
        size_t n = strlen(s->s[k]) + 1;
        memcpy(p, s->s[k], n);
        p += n;
    }
    return CR_OK;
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

int cr_deserialize(cosim_instance *m, const char *fn, const char *buffer, size_t size, void **state) {
    int header[SER_HEADER], k;
    const char *p = buffer;
    Snapshot *s;
    if (!state || (!buffer && size > 0))
        return cr_fail(m, "%s: NULL %s", fn, state ? "serializedState" : "FMUstate pointer");
    if (size < fixed_size() + (size_t)INFO.n_string)
        return cr_fail(m, "%s: %lu bytes given, a state of %s has at least %lu", fn, (unsigned long)size,
                       INFO.model_name, (unsigned long)(fixed_size() + (size_t)INFO.n_string));
    memcpy(header, p, sizeof header);
    p += sizeof header;
    if (header[0] != (int)SNAPSHOT_MAGIC || header[1] != (int)guid_hash() || header[2] != INFO.n_real ||
        header[3] != INFO.n_inputs || header[4] != INFO.n_int || header[5] != INFO.n_bool)
        return cr_fail(m, "%s: the data is not a serialized state of %s", fn, INFO.model_name);
    s = snapshot_new(m);
    if (!s) return cr_fail(m, "%s: out of memory", fn);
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
    p += sizeof(int) * INFO.n_bool;
    for (k = 0; k < INFO.n_string; k++) {
        const char *end = memchr(p, 0, (size_t)(buffer + size - p));
        if (!end) break; /* damaged: caught below */
        if (!(s->s[k] = copy_string(m, p))) {
            snapshot_free(m, s);
            return cr_fail(m, "%s: out of memory", fn);
        }
        p = end + 1;
    }
    /* a damaged buffer must not become a state that reports NaN or an impossible FMI state */
    if (k < INFO.n_string || p != buffer + size || !valid_snapshot(s)) {
        snapshot_free(m, s);
        return cr_fail(m, "%s: the data is not a serialized state of %s (damaged values)", fn, INFO.model_name);
    }
    if (state && *state) {
        Snapshot *old = (Snapshot *)*state;
        if (old->magic == SNAPSHOT_MAGIC) snapshot_free(m, old);
    }
    *state = s;
    return CR_OK;
}

/* -------------------------------------------------- partial derivatives */

/* Seed of the generated Jacobian product from (known, dv) pairs: states, then
 * inputs, then explicit time (never seeded here). */
static int build_seed(cosim_instance *m, const char *fn, const unsigned known[], size_t n_known, const double dv[],
                      double *seed) {
    size_t k;
    memset(seed, 0, sizeof(double) * (INFO.n_states + INFO.n_inputs + 1));
    for (k = 0; k < n_known; k++) {
        unsigned vr = known[k];
        if (cr_check_vr(m, fn, vr, INFO.n_real) != CR_OK) return CR_ERROR;
        if (!isfinite(dv[k])) return cr_fail(m, "%s: seed of '%s' is not finite", fn, INFO.reals[vr].name);
        if (m->role[vr] == ROLE_STATE) seed[m->role_index[vr]] += dv[k];
        else if (m->role[vr] == ROLE_INPUT) seed[INFO.n_states + m->role_index[vr]] += dv[k];
        else return cr_fail(m, "%s: '%s' is not a state or an input", fn, INFO.reals[vr].name);
    }
    return CR_OK;
}

/* Row of the product for one unknown: a derivative, state or computed real. */
static int pick(cosim_instance *m, const char *fn, unsigned vr, const double *seed, const double *out, double *value) {
    if (cr_check_vr(m, fn, vr, INFO.n_real) != CR_OK) return CR_ERROR;
    switch (m->role[vr]) {
    case ROLE_DERIVATIVE: *value = out[m->role_index[vr]]; return CR_OK;
    case ROLE_COMPUTED: *value = out[INFO.n_states + m->role_index[vr]]; return CR_OK;
    case ROLE_STATE: *value = seed[m->role_index[vr]]; return CR_OK;
    default: return cr_fail(m, "%s: '%s' is not an output or a derivative", fn, INFO.reals[vr].name);
    }
}

int cr_directional(cosim_instance *m, const char *fn, const unsigned unknown[], size_t n_unknown,
                   const unsigned known[], size_t n_known, const double dv_known[], double dv_unknown[]) {
    int nk = INFO.n_states + INFO.n_inputs + 1;
    double *seed, *out;
    size_t k;
    int status = CR_OK;
    if (ensure_extension(m) != CR_OK) return CR_ERROR;
    seed = (double *)alloc(m, nk, sizeof(double));
    out = (double *)alloc(m, INFO.n_states + INFO.n_computed, sizeof(double));
    if (!seed || !out) {
        release(m, seed);
        release(m, out);
        return cr_fail(m, "%s: out of memory", fn);
    }
    status = build_seed(m, fn, known, n_known, dv_known, seed);
    if (status == CR_OK) {
        cosim_jacobian_product(&m->v, seed, out);
        for (k = 0; k < n_unknown && status == CR_OK; k++) {
            status = pick(m, fn, unknown[k], seed, out, &dv_unknown[k]);
            if (status == CR_OK && !isfinite(dv_unknown[k]))
                status = cr_fail(m, "%s: the derivative of '%s' is not finite at t = %.17g s", fn,
                                 INFO.reals[unknown[k]].name, m->v.time);
        }
    }
    release(m, seed);
    release(m, out);
    return status;
}

/* The generated code multiplies forward only: one column per known, then J^T seed
 * row by row.  Knowns are few (states and inputs of one component). */
int cr_adjoint(cosim_instance *m, const char *fn, const unsigned unknown[], size_t n_unknown, const unsigned known[],
               size_t n_known, const double seed[], double sensitivity[]) {
    double one = 1.0, *column;
    size_t j, i;
    int status = CR_OK;
    for (i = 0; i < n_unknown; i++) {
        if (cr_check_vr(m, fn, unknown[i], INFO.n_real) != CR_OK) return CR_ERROR;
        if (!isfinite(seed[i])) return cr_fail(m, "%s: seed of '%s' is not finite", fn, INFO.reals[unknown[i]].name);
    }
    column = (double *)alloc(m, n_unknown, sizeof(double));
    if (!column) return cr_fail(m, "%s: out of memory", fn);
    for (j = 0; j < n_known && status == CR_OK; j++) {
        status = cr_directional(m, fn, unknown, n_unknown, &known[j], 1, &one, column);
        sensitivity[j] = 0.0;
        for (i = 0; i < n_unknown && status == CR_OK; i++) sensitivity[j] += seed[i] * column[i];
        if (status == CR_OK && !isfinite(sensitivity[j])) /* finite seeds and columns can still overflow */
            status = cr_fail(m, "%s: the sensitivity to '%s' is not finite at t = %.17g s", fn,
                             INFO.reals[known[j]].name, m->v.time);
    }
    release(m, column);
    return status;
}

/* --------------------------------------------------------- Co-Simulation */

/* Out of line: cr_set_input_derivatives calls it only for what its common path does not take. */
CR_NOINLINE int cr_set_input_derivative(cosim_instance *m, const char *fn, unsigned vr, int order, double value) {
    if (cr_check_vr(m, fn, vr, INFO.n_real) != CR_OK) return CR_ERROR;
    if (m->role[vr] != ROLE_INPUT) return cr_fail(m, "%s: '%s' is not an input", fn, INFO.reals[vr].name);
    if (order != 1)
        return cr_fail(m, "%s: order %d for '%s'; only order 1 is supported", fn, order, INFO.reals[vr].name);
    if (!isfinite(value)) return cr_fail(m, "%s: derivative of '%s' is not finite", fn, INFO.reals[vr].name);
    m->du[m->role_index[vr]] = value;
    m->rod_valid = 0; /* the output derivatives depend on the input rates */
    return CR_OK;
}

/* Rates set in one call, as cr_set_input_derivative would one by one; an input's finite
 * rate of order 1 (the common case) is stored at once, in a loop with no call in it (as
 * cr_set_reals), and from the first other one the rates go one by one.  The first refused stops
 * the call.  A master sets a rate when it changes (this engine's compiled loop only then), so the
 * output derivatives are invalidated without comparing the old rates. */
int cr_set_input_derivatives(cosim_instance *m, const char *fn, const unsigned vr[], size_t n, const int order[],
                             const double value[]) {
    const int *role = m->role, *role_index = m->role_index;
    double *du = m->du;
    size_t k;
    m->rod_valid = 0;
    for (k = 0; k < n; k++) {
        unsigned r = vr[k];
        if (!(r < (unsigned)INFO.n_real && role[r] == ROLE_INPUT && order[k] == 1 && fabs(value[k]) <= DBL_MAX)) break;
        du[role_index[r]] = value[k];
    }
    for (; k < n; k++)
        if (cr_set_input_derivative(m, fn, vr[k], order[k], value[k]) != CR_OK) return CR_ERROR;
    return CR_OK;
}

/* The rate of the model's i-th input (FMI 3.0 gives each its own variable), as
 * cr_set_input_derivative of that input: a finite one is stored at once. */
int cr_set_input_rate(cosim_instance *m, const char *fn, int i, double value) {
    if (fabs(value) <= DBL_MAX) {
        m->du[i] = value;
        m->rod_valid = 0;
        return CR_OK;
    }
    return cr_set_input_derivative(m, fn, (unsigned)INFO.input_vr[i], 1, value);
}

/* Out of line: what cr_output_derivatives refuses, worded per value as it always was. */
static CR_NOINLINE int output_derivative_refused(cosim_instance *m, const char *fn, unsigned vr, int order) {
    if (cr_check_vr(m, fn, vr, INFO.n_real) != CR_OK) return CR_ERROR;
    if (order != 1) return cr_fail(m, "%s: order %d for '%s'; only order 1 is provided", fn, order, INFO.reals[vr].name);
    return cr_fail(m, "%s: '%s' is not an output or a derivative", fn, INFO.reals[vr].name);
}

int cr_output_derivatives(cosim_instance *m, const char *fn, const unsigned vr[], size_t nvr, const int order[],
                          double value[]) {
    int ns = INFO.n_states, k;
    double *seed = m->rod_seed;
    uint64_t any = 0, u;
    size_t j;
    for (j = 0; j < nvr; j++)
        if (vr[j] >= (unsigned)INFO.n_real || m->rod_at[vr[j]] < 0 || order[j] != 1)
            return output_derivative_refused(m, fn, vr[j], order[j]);
    if (ensure_derivatives(m) != CR_OK) return CR_ERROR;
    if (!m->rod_valid) {
        /* dy/dt = dy/dx * dx/dt + dy/du * du/dt + partial dy/dt, for all outputs at once */
        for (k = 0; k < ns; k++) seed[k] = m->v.r[INFO.derivative_vr[k]];
        for (k = 0; k < INFO.n_inputs; k++) seed[ns + k] = m->du[k];
        seed[ns + INFO.n_inputs] = 1.0;
        cosim_jacobian_product(&m->v, seed, m->rod);
        m->rod_valid = 1;
    }
    for (j = 0; j < nvr; j++) { /* as all_finite: one test for all, the message from a second pass */
        double zero = (value[j] = seed[m->rod_at[vr[j]]]) * 0.0;
        memcpy(&u, &zero, sizeof u);
        any |= u;
    }
    if (any & 0x7ff0000000000000ULL)
        for (j = 0; j < nvr; j++)
            if (!isfinite(value[j]))
                return cr_fail(m, "%s: the derivative of '%s' is not finite at t = %.17g s", fn,
                               INFO.reals[vr[j]].name, m->v.time);
    return CR_OK;
}

/* The discrete states after a step: one copy when their value references are consecutive,
 * as declarations give them. */
static void store_discrete(cosim_instance *m) {
    int k;
    if (m->discrete_base >= 0) {
        memcpy(&m->v.r[m->discrete_base], m->next, sizeof(double) * INFO.n_discrete);
        return;
    }
    for (k = 0; k < INFO.n_discrete; k++) m->v.r[INFO.discrete_vr[k]] = m->next[k];
}

/* fmax(1, |t|), the scale of the time tolerances (1 for a NaN t, as fmax gives), without
 * fmax's call into libm. */
static inline double time_scale(double t) {
    double a = fabs(t);
    return a > 1.0 ? a : 1.0;
}

int cr_do_step(cosim_instance *m, const char *fn, double t0, double h) {
    int k, rc = 0;
    if (!(h > 0) || !isfinite(h)) return cr_fail(m, "%s: communication step size must be positive, got %g", fn, h);
    if (!(fabs(t0 - m->v.time) <= 1e-9 * time_scale(t0))) /* so written that a NaN t0 is refused too */
        return cr_fail(m, "%s: step starts at t = %.17g s but the FMU is at t = %.17g s", fn, t0, m->v.time);
    if (m->stop_time_defined && t0 + h > m->stop_time + 1e-9 * time_scale(m->stop_time))
        return cr_fail(m, "%s: the step to t = %.17g s goes past the stop time %.17g s set at setup", fn, t0 + h,
                       m->stop_time);
    /* the substep count is an int, and a step of more substeps than this does not end in useful time */
    if (INFO.n_states > 0 && m->v.i[INFO.vr_solver_method] != 2 && h / m->h_sub > RK4_MAX_SUBSTEPS)
        return cr_fail(m, "%s: a communication step of %g s needs %.3g RK4 substeps of %g s (at most %g); "
                       "take shorter steps", INFO.model_name, h, ceil(h / m->h_sub), m->h_sub, RK4_MAX_SUBSTEPS);
    if (ensure_extension(m) != CR_OK) return CR_ERROR;
    /* the integrator moves the inputs along their rates (rhs): they are put back after it */
    if (INFO.n_states > 0)
        for (k = 0; k < INFO.n_inputs; k++) m->u0[k] = m->v.r[INFO.input_vr[k]];
    /* d[n+1] = f(d[n], u[n], x[n], h): evaluated from the values at the start of the step */
    if (INFO.n_discrete > 0) cosim_discrete_update(&m->v, h, m->next);
    if (INFO.n_states > 0) {
        if (m->v.i[INFO.vr_solver_method] == 2) rc = step_dopri(m, t0, h);
        else rc = step_rk4(m, t0, h);
        for (k = 0; k < INFO.n_inputs; k++) m->v.r[INFO.input_vr[k]] = m->u0[k];
    }
    store_discrete(m);
    m->v.time = t0 + h;
    m->last_update = m->v.time;
    invalidate(m);
    if (rc == -1)
        return cr_fail_hard(m, "%s: Dormand-Prince step size fell below the resolution of t = %.17g s",
                            INFO.model_name, t0);
    if (rc != 0) {
        for (k = 0; k < INFO.n_states; k++) {
            double x = m->work[k];
            if (!isfinite(x))
                return cr_fail_hard(m, "%s: state '%s' became %s during the step from t = %.17g s", INFO.model_name,
                                    INFO.reals[INFO.state_vr[k]].name, isnan(x) ? "NaN" : "infinite", t0);
        }
        return cr_fail_hard(m, "%s: a state became non-finite during the step from t = %.17g s", INFO.model_name, t0);
    }
    if (!all_finite(m->next, INFO.n_discrete) &&
        check_finite(m, INFO.discrete_vr, INFO.n_discrete, "discrete state") != CR_OK)
        return CR_ERROR;
    /* outputs and derivatives are evaluated (and checked) when read: a master usually sets
     * new inputs first, which would make them stale */
    return CR_OK;
}

/* ------------------------------------------------------ Model Exchange */

int cr_completed_integrator_step(cosim_instance *m) {
    if (check_finite(m, INFO.state_vr, INFO.n_states, "state") != CR_OK) return CR_ERROR;
    if (INFO.n_discrete > 0 && m->v.time > m->last_update) {
        /* the integrator's step is the discrete step here: update from the values at its end */
        int k;
        cosim_discrete_update(&m->v, m->v.time - m->last_update, m->next);
        store_discrete(m);
        m->last_update = m->v.time;
        invalidate(m);
        return all_finite(m->next, INFO.n_discrete) ? CR_OK
                                                    : check_finite(m, INFO.discrete_vr, INFO.n_discrete, "discrete state");
    }
    return CR_OK;
}

int cr_set_time(cosim_instance *m, const char *fn, double time) {
    if (!isfinite(time)) return cr_fail(m, "%s: time must be finite", fn);
    m->v.time = time;
    invalidate(m);
    return CR_OK;
}

int cr_set_states(cosim_instance *m, const char *fn, const double x[], size_t nx) {
    size_t k;
    if ((int)nx != INFO.n_states)
        return cr_fail(m, "%s: %s has %d states, %lu given", fn, INFO.model_name, INFO.n_states, (unsigned long)nx);
    for (k = 0; k < nx; k++) {
        if (!isfinite(x[k]))
            return cr_fail_hard(m, "%s: state '%s' set to a non-finite value at t = %.17g s", INFO.model_name,
                                INFO.reals[INFO.state_vr[k]].name, m->v.time);
        m->v.r[INFO.state_vr[k]] = x[k];
    }
    invalidate(m);
    return CR_OK;
}

int cr_get_derivatives(cosim_instance *m, const char *fn, double dx[], size_t nx) {
    size_t k;
    if ((int)nx != INFO.n_states)
        return cr_fail(m, "%s: %s has %d states, %lu asked", fn, INFO.model_name, INFO.n_states, (unsigned long)nx);
    if (ensure_derivatives(m) != CR_OK) return CR_ERROR;
    for (k = 0; k < nx; k++) dx[k] = m->v.r[INFO.derivative_vr[k]];
    return CR_OK;
}

int cr_get_event_indicators(cosim_instance *m, const char *fn, double z[], size_t nz) {
    size_t k;
    if ((int)nz != INFO.n_event_indicators)
        return cr_fail(m, "%s: %s has %d event indicators, %lu asked", fn, INFO.model_name, INFO.n_event_indicators,
                       (unsigned long)nz);
    if (ensure_extension(m) != CR_OK) return CR_ERROR;
    if (nz > 0) cosim_event_indicators(&m->v, z);
    /* huge (legal) inputs or start values can overflow a switching function as they do an output */
    for (k = 0; k < nz; k++)
        if (!isfinite(z[k]))
            return cr_fail_hard(m, "%s: event indicator %lu is %s at t = %.17g s", INFO.model_name,
                                (unsigned long)k + 1, isnan(z[k]) ? "NaN" : "infinite", m->v.time);
    return CR_OK;
}

int cr_get_states(cosim_instance *m, const char *fn, double x[], size_t nx) {
    size_t k;
    if ((int)nx != INFO.n_states)
        return cr_fail(m, "%s: %s has %d states, %lu asked", fn, INFO.model_name, INFO.n_states, (unsigned long)nx);
    for (k = 0; k < nx; k++) x[k] = m->v.r[INFO.state_vr[k]];
    return CR_OK;
}

int cr_get_nominals(cosim_instance *m, const char *fn, double x[], size_t nx) {
    size_t k;
    if ((int)nx != INFO.n_states)
        return cr_fail(m, "%s: %s has %d states, %lu asked", fn, INFO.model_name, INFO.n_states, (unsigned long)nx);
    for (k = 0; k < nx; k++) x[k] = INFO.state_nominal[k];
    return CR_OK;
}
