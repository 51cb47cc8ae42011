/* Fixed-step master loop over FMI 2.0 Co-Simulation slaves, called once per
 * simulation from Python (cosim/simulation/fastloop/__init__.py) so that no Python
 * runs between steps.  It does exactly what the plan of algorithms.Jacobi /
 * GaussSeidel and Execution.exchange describe, on connections flattened into index
 * arrays. */
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

typedef int (*do_step_t)(void *, double, double, int);
typedef int (*get_real_t)(void *, const unsigned *, size_t, double *);
typedef int (*get_int_t)(void *, const unsigned *, size_t, int *); /* Integer and Boolean alike */
typedef int (*set_real_t)(void *, const unsigned *, size_t, const double *);
typedef int (*set_rid_t)(void *, const unsigned *, size_t, const int *, const double *);
typedef int (*get_rod_t)(void *, const unsigned *, size_t, const int *, double *);
typedef void (*progress_t)(double);

typedef struct {
    int n_slaves;
    void **comp;
    do_step_t *do_step;
    get_real_t *get_real;
    set_real_t *set_real;
    set_rid_t *set_rid;
    get_rod_t *get_rod;
    const int *step_multiple, *can_interpolate, *has_output_derivatives;
    const char **names;

    int n_links; /* in exchange (dependency) order */
    const int *l_src, *l_dst;
    const unsigned *l_src_vr, *l_dst_vr;
    const double *l_factor, *l_offset;
    double *l_last, *l_rate;
    int *advanced; /* per slave, Gauss-Seidel: already at t + h in this step */

    int gauss_seidel, extrapolate, simultaneous;
    const int *gs_order;              /* slave indices */
    const int *gs_start, *gs_count;   /* per slave: its slice of gs_links */
    const int *gs_links;              /* link indices, dependency order */
    const int *gs_group;              /* per gs_links entry: its group (below) */
    const int *into_start, *into_count; /* per slave: its slice of into_links */
    const int *into_links;            /* the Real links into each slave, dependency order */
    /* per slave: its refresh links grouped by source, so that the values a source gives
     * come in one call (a source already at t + h before the refresh: nothing the refresh
     * sets changes it) */
    const int *pre_start, *pre_count; /* per slave: its slice of groups */
    const int *g_src, *g_start, *g_count, *g_links;

    /* the exchange as batches of one FMI call each (see fastloop/__init__.py) */
    int n_batches;
    const int *b_kind;                /* 0 read values, 1 write values, 2 read rates, 3 write rates */
    const int *b_slave, *b_start, *b_count;
    const int *b_links;               /* link indices */
    const unsigned *b_vr;             /* the value reference on b_slave of each */
    double *buf;                      /* scratch values, with pick and pick_vr (below) */
    const int *ones;                  /* derivative orders, as long as buf */

    /* Calls that cannot change anything are skipped: a get from a slave nothing was done
     * to since the same get, a set of the value (bit for bit) the input already holds.  A
     * slave's version counts the calls that may change its values (sets, steps), its rate
     * version also the input rates (they change output derivatives only). */
    unsigned long *version, *rate_version;     /* per slave */
    unsigned long *l_seen, *l_rate_seen;       /* per link: the source's version at the last get */
    double *l_raw, *l_raw_rate;                /* per link: what that get returned */
    double *l_held, *l_held_rate;              /* per link: what the destination input holds */
    int *l_holds;                              /* bit 0: l_held known, bit 1: l_held_rate known */
    /* scratch of every get and set call (with buf), as long as the longest batch, refresh
     * group or list of links into a slave: no call is made while another's is being filled */
    int *pick;
    unsigned *pick_vr;

    /* Values and rates written to an input wait until something could see them (a value:
     * a get from its slave or its step; a rate: an output derivative get or the step), then
     * go in one set call per slave and kind, in the order of the links into it; one written
     * again before that replaces the waiting one, and one the input holds already cancels it.
     * What waits is a bit per link in its destination's words of waiting: [0] values, [1] rates. */
    const int *in_start, *in_links;            /* per slave: its slice of in_links, the links into it */
    const int *w_start, *w_count;              /* per slave: its words of waiting (64 links each) */
    const int *l_word;                         /* per link: its word of waiting */
    const unsigned long long *l_bit;           /* per link: its bit in that word */
    unsigned long long *waiting[2];
    int *dirty[2];                             /* per slave: a bit may be set in its words */
    double *l_wait[2];                         /* per link: the value (rate) that waits */
    const double *l_min, *l_max;               /* per link: the destination input's declared range */

    /* recorded outputs, in groups of one get call: a slave and a type (0 Real, 1 Integer,
     * 2 Boolean), its value references and their columns of out */
    int n_probes;
    const int *p_slave, *p_type, *p_start, *p_count;
    const unsigned *p_vr;
    const int *p_col;
    get_int_t *get_integer, *get_boolean;
    double *pbuf;
    int *ibuf;

    double h, t0;
    long n_steps;
    int every;
    double *out;       /* column major: column j of the results at out + j * out_rows */
    long out_rows;
    progress_t progress;
    char *message;
    int message_len;
    long rows;         /* out: rows sampled so far (kept when a slave stops the run) */
    int failed_slave;  /* out: the slave whose call failed, -1 if none */
    int failed_status; /* out: its FMI status */
    double failed_time;
} plan;


static int fail(plan *p, int slave, const char *what, double t, int status) {
    snprintf(p->message, (size_t)p->message_len, "component '%s': %s at t = %.17g s returned status %d",
             p->names[slave], what, t, status);
    p->failed_slave = slave;
    p->failed_status = status;
    p->failed_time = t;
    return status > 0 ? status : 3;
}

static int same(double a, double b) { return memcmp(&a, &b, sizeof a) == 0; }

static inline void changed(plan *p, int s, int values) {
    if (values) p->version[s]++;
    p->rate_version[s]++;
}

/* The values (rates) waiting for slave d, in one set call.  The inputs are taken to hold
 * them before the call: if it fails, the run ends there. */
static int set_waiting(plan *p, int d, int rates, double t) {
    int w, m = 0, st, holds = 1 << rates;
    const int *in = p->in_links + p->in_start[d];
    double *held = rates ? p->l_held_rate : p->l_held, *wait = p->l_wait[rates];
    p->dirty[rates][d] = 0;
    for (w = 0; w < p->w_count[d]; w++) {
        unsigned long long bits = p->waiting[rates][p->w_start[d] + w];
        p->waiting[rates][p->w_start[d] + w] = 0;
        while (bits) {
            int k = in[64 * w + __builtin_ctzll(bits)];
            bits &= bits - 1;
            p->pick_vr[m] = p->l_dst_vr[k];
            p->buf[m++] = held[k] = wait[k];
            p->l_holds[k] |= holds;
        }
    }
    if (m == 0) return 0;
    st = rates ? p->set_rid[d](p->comp[d], p->pick_vr, (size_t)m, p->ones, p->buf)
               : p->set_real[d](p->comp[d], p->pick_vr, (size_t)m, p->buf);
    if (st > 1) return fail(p, d, rates ? "fmi2SetRealInputDerivatives" : "fmi2SetReal", t, st);
    changed(p, d, !rates);
    return 0;
}

/* Called before everything a waiting value could change (flush) or a waiting value or rate
 * (flush_both): mostly nothing waits. */
static inline int flush(plan *p, int d, double t) { return p->dirty[0][d] ? set_waiting(p, d, 0, t) : 0; }

static inline int flush_both(plan *p, int d, double t) {
    int rc = flush(p, d, t);
    return rc ? rc : p->dirty[1][d] ? set_waiting(p, d, 1, t) : 0;
}

static int flush_all(plan *p, double t) {
    int s, rc;
    for (s = 0; s < p->n_slaves; s++)
        if ((rc = flush_both(p, s, t))) return rc;
    return 0;
}

/* Link k's value v (rates: its rate) waits for its destination's next set call, unless the
 * input holds it already.  One its FMU will refuse (outside the input's declared range, not
 * finite) goes at once, with what waits before it: the run stops where the Python loop's does. */
static inline int write_link(plan *p, int k, int rates, double v, double t) {
    int d = p->l_dst[k];
    unsigned long long *word = p->waiting[rates] + p->l_word[k];
    if ((p->l_holds[k] & (1 << rates)) && same(rates ? p->l_held_rate[k] : p->l_held[k], v)) {
        *word &= ~p->l_bit[k];
        return 0;
    }
    p->l_wait[rates][k] = v;
    *word |= p->l_bit[k];
    p->dirty[rates][d] = 1;
    if (rates ? isfinite(v) : v >= p->l_min[k] && v <= p->l_max[k]) return 0;
    return rates ? flush_both(p, d, t) : flush(p, d, t);
}

/* The exchange at t: every value, then every rate when extrapolating, in batches of one
 * FMI call per slave and kind.  A batch reads only outputs whose feedthrough inputs were
 * written by earlier batches, so every value and rate is the one the per-link exchange of
 * Execution.exchange moves. */
static int exchange(plan *p, double t) {
    int b, j, k;
    for (k = 0; k < p->n_links; k++) p->l_rate[k] = 0.0;
    for (b = 0; b < p->n_batches; b++) {
        int s = p->b_slave[b], n = p->b_count[b], st = 0, m = 0, kind = p->b_kind[b];
        const int *ks = p->b_links + p->b_start[b];
        const unsigned *vr = p->b_vr + p->b_start[b];
        double *v = p->buf;
        if ((kind == 0 && (st = flush(p, s, t))) || (kind == 2 && (st = flush_both(p, s, t)))) return st;
        if (kind == 0 || kind == 2) { /* gets: only the links whose source changed since */
            unsigned long now = kind == 0 ? p->version[s] : p->rate_version[s];
            unsigned long *seen = kind == 0 ? p->l_seen : p->l_rate_seen;
            double *raw = kind == 0 ? p->l_raw : p->l_raw_rate;
            for (j = 0; j < n; j++)
                if (seen[ks[j]] != now) {
                    p->pick[m] = ks[j];
                    p->pick_vr[m++] = vr[j];
                }
            if (m > 0) {
                st = kind == 0 ? p->get_real[s](p->comp[s], p->pick_vr, (size_t)m, v)
                               : p->get_rod[s](p->comp[s], p->pick_vr, (size_t)m, p->ones, v);
                if (st > 1) return fail(p, s, kind == 0 ? "fmi2GetReal" : "fmi2GetRealOutputDerivatives", t, st);
                for (j = 0; j < m; j++) {
                    raw[p->pick[j]] = v[j];
                    seen[p->pick[j]] = now;
                }
            }
            for (j = 0; j < n; j++) {
                k = ks[j];
                if (kind == 0) p->l_last[k] = p->l_factor[k] * p->l_raw[k] + p->l_offset[k];
                else p->l_rate[k] = p->l_raw_rate[k] * p->l_factor[k];
            }
        } else {
            for (j = 0; j < n; j++)
                if ((st = write_link(p, ks[j], kind == 3, kind == 3 ? p->l_rate[ks[j]] : p->l_last[ks[j]], t))) return st;
        }
    }
    return 0;
}

static int sample(plan *p, long row, double t) {
    int g, j;
    for (g = 0; g < p->n_probes; g++) {
        int s = p->p_slave[g], n = p->p_count[g], st;
        const unsigned *vr = p->p_vr + p->p_start[g];
        const int *col = p->p_col + p->p_start[g];
        if ((st = flush(p, s, t))) return st;
        if (p->p_type[g] == 0) {
            st = p->get_real[s](p->comp[s], vr, (size_t)n, p->pbuf);
            for (j = 0; j < n; j++) p->out[col[j] * p->out_rows + row] = p->pbuf[j];
        } else {
            st = (p->p_type[g] == 1 ? p->get_integer[s] : p->get_boolean[s])(p->comp[s], vr, (size_t)n, p->ibuf);
            for (j = 0; j < n; j++) p->out[col[j] * p->out_rows + row] = (double)p->ibuf[j];
        }
        if (st > 1) return fail(p, s, "fmi2Get", t, st);
    }
    p->rows = row + 1;
    return 0;
}

static int step_slave(plan *p, int s, double t, double h) {
    int st = flush_both(p, s, t);
    if (st) return st;
    st = p->do_step[s](p->comp[s], t, h, 1);
    changed(p, s, 1);
    return st > 1 ? fail(p, s, "fmi2DoStep", t, st) : 0;
}

/* A slave's inputs at the end of its step, for outputs with feedthrough. */
static int inputs_at_end(plan *p, int s, double h, double t) {
    int j, rc;
    for (j = 0; j < p->into_count[s]; j++) {
        int k = p->into_links[p->into_start[s] + j];
        if (p->l_rate[k] != 0.0 && (rc = write_link(p, k, 0, p->l_last[k] + p->l_rate[k] * h, t))) return rc;
    }
    return 0;
}

/* The values of group g of slave s's refresh that its source has changed since their last
 * get, in one call; a link into a slave already stepped is passed over like the refresh does. */
static int fetch_group(plan *p, int g, int s, double t) {
    int j, m = 0, st, src = p->g_src[g];
    if ((st = flush(p, src, t))) return st;
    for (j = 0; j < p->g_count[g]; j++) {
        int k = p->g_links[p->g_start[g] + j];
        if (p->l_seen[k] == p->version[src] || (p->l_dst[k] != s && p->advanced[p->l_dst[k]])) continue;
        p->pick[m] = k;
        p->pick_vr[m++] = p->l_src_vr[k];
    }
    if (m == 0) return 0;
    if ((st = p->get_real[src](p->comp[src], p->pick_vr, (size_t)m, p->buf)) > 1)
        return fail(p, src, "fmi2GetReal", t, st);
    for (j = 0; j < m; j++) {
        p->l_raw[p->pick[j]] = p->buf[j];
        p->l_seen[p->pick[j]] = p->version[src];
    }
    return 0;
}

/* Link k at position pos of slave s's refresh: a source changed since its last get gives
 * the values of its whole group at once (one call, not one per link). */
static inline int refresh_read(plan *p, int s, int pos, double *v, double t) {
    int k = p->gs_links[pos], src = p->l_src[k], rc;
    if ((rc = flush(p, src, t))) return rc;
    if (p->l_seen[k] != p->version[src] && (rc = fetch_group(p, p->gs_group[pos], s, t))) return rc;
    *v = p->l_factor[k] * p->l_raw[k] + p->l_offset[k];
    return 0;
}

/* Slave s steps at base step n (multirate: every step_multiple-th). */
static int due(const plan *p, int s, long n) { return p->step_multiple[s] == 1 || n % p->step_multiple[s] == 0; }

static int gauss_seidel(plan *p, long n, double t) {
    int i, j, k, rc;
    for (i = 0; i < p->n_slaves; i++) p->advanced[i] = 0;
    for (i = 0; i < p->n_slaves; i++) {
        int s = p->gs_order[i];
        double h = p->step_multiple[s] * p->h;
        if (!due(p, s, n)) continue;
        /* sources already at t + h first: nothing the refresh sets changes them */
        for (j = p->pre_start[s]; j < p->pre_start[s] + p->pre_count[s]; j++)
            if (p->advanced[p->g_src[j]] && (rc = fetch_group(p, j, s, t))) return rc;
        for (j = 0; j < p->gs_count[s]; j++) {
            double v;
            int pos = p->gs_start[s] + j;
            k = p->gs_links[pos];
            if (p->l_dst[k] == s && p->extrapolate && p->can_interpolate[s]) {
                /* a source already at t + h is interpolated to its new value */
                if (p->advanced[p->l_src[k]]) {
                    double rate;
                    if ((rc = refresh_read(p, s, pos, &v, t))) return rc;
                    if ((rc = write_link(p, k, 0, p->l_last[k], t))) return rc;
                    rate = (v - p->l_last[k]) / h;
                    p->l_rate[k] = rate;
                    if ((rc = write_link(p, k, 1, rate, t))) return rc;
                }
            } else if (p->l_dst[k] == s || !p->advanced[p->l_dst[k]]) {
                if ((rc = refresh_read(p, s, pos, &v, t))) return rc;
                if ((rc = write_link(p, k, 0, v, t))) return rc;
            }
        }
        if ((rc = step_slave(p, s, t, h))) return rc;
        p->advanced[s] = 1;
        if (p->extrapolate && (rc = inputs_at_end(p, s, h, t))) return rc;
    }
    return 0;
}

int cosim_run_fixed_step(plan *p) {
    /* counters, not n % every: an integer division per step costs as much as a small FMU call */
    long n, report = p->n_steps / 100 > 0 ? p->n_steps / 100 : 1, until_sample = 0, until_report = 0, row = 0;
    int s, rc;
    p->rows = 0;
    p->failed_slave = -1;
    for (n = 0; n <= p->n_steps; n++) {
        double t = p->t0 + n * p->h;
        if ((rc = exchange(p, t))) return rc;
        if (until_sample-- == 0) {
            if ((rc = sample(p, row++, t))) return rc;
            until_sample = p->every - 1;
        }
        if (n == p->n_steps) return flush_all(p, t);
        if (p->gauss_seidel) {
            if ((rc = gauss_seidel(p, n, t))) return rc;
        } else {
            for (s = 0; s < p->n_slaves; s++)
                if (due(p, s, n) && (rc = step_slave(p, s, t, p->step_multiple[s] * p->h))) return rc;
        }
        if (until_report-- == 0) {
            if (p->progress) p->progress((double)n / p->n_steps);
            until_report = report - 1;
        }
    }
    return 0;
}
