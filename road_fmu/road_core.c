/* Road profile core shared by the Road models: height, slope and curvature of the
 * left and right tracks as functions of the distance s along the road [m].
 *
 * The model equations only ever ask for z(s), dz/ds and d2z/ds2 of one track; time,
 * speed, axle delay and the chain rule dz/dt = dz/ds * ds/dt live in the sympy
 * declaration, so the exporter can form exact Jacobians and output derivatives.
 *
 * Profiles (parameter 'profile'):
 *   flat, iso8608, power_law  random roads by harmonic synthesis: the harmonic sum is
 *                             evaluated once on a grid of the period (inverse FFT; the
 *                             harmonics sit on the 1/period grid) and interpolated, so a
 *                             step costs the same whatever the number of harmonics
 *   brick, step, bump, pothole, sine_sweep  deterministic test inputs
 *   measured  a CSV file of distance, left, right */

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cosim_model.h"
#include "model_vr.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

double bessel_k1(double x); /* bessel_k1.c */

enum { P_FLAT, P_ISO8608, P_POWER_LAW, P_BRICK, P_STEP, P_BUMP, P_POTHOLE, P_SWEEP, P_MEASURED };
static const char *PROFILE_NAMES[] = {"flat", "iso8608", "power_law", "brick", "step",
                                      "bump", "pothole", "sine_sweep", "measured"};
#define N_PROFILES ((int)(sizeof PROFILE_NAMES / sizeof PROFILE_NAMES[0]))

/* ISO 8608 geometric-mean G_d(n0) of classes A..H [m^3] */
static const double ISO_CLASS_GD[] = {16e-6, 64e-6, 256e-6, 1024e-6, 4096e-6, 16384e-6, 65536e-6, 262144e-6};
static const double ISO_N0 = 0.1; /* reference spatial frequency [cycle/m] */

/* Largest random-road grid: 48 bytes per point (height, slope, curvature of two tracks) */
#define ROAD_GRID_MAX (1 << 22)

typedef struct {
    double s;          /* distance the entry is for */
    double z[2], d1[2], d2[2]; /* [track]: height, slope, curvature */
    int valid;
} Sample;

typedef struct {
    int profile;
    int sides;         /* bit 0: left track, bit 1: right track (deterministic inputs) */

    /* random roads: z = sum a_k cos(k_k s + phi) on n_grid points over one period,
     * with slope and curvature, per track; quintic Hermite in between */
    int n_grid;        /* a power of two */
    double period, dx; /* dx = period / n_grid */
    double *gz[2], *gd1[2], *gd2[2]; /* one block of 6 n_grid doubles */

    /* deterministic inputs */
    double pos, height, length, edge;
    double amp, f0, f1, duration, vref, tau_end;

    /* measured profile: cubic Hermite through the points */
    int m;
    double *x, *y[2], *dy[2];

    /* both axles ask for both tracks at the same distance in one evaluation */
    Sample cache[2];
    int next;
} Road;

/* ------------------------------------------------------------ messages */

static int complain(char *msg, size_t len, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, len, fmt, ap);
    va_end(ap);
    return 1;
}

/* -------------------------------------------------------- random phases */

/* splitmix64 (Steele, Lea, Flood 2014): a fixed integer recipe, so the same seed
 * gives the same road with any compiler and C library, unlike rand(). */
static uint64_t splitmix64(uint64_t *state) {
    uint64_t z = (*state += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

static double uniform01(uint64_t *state) { return (double)(splitmix64(state) >> 11) * (1.0 / 9007199254740992.0); }

/* ------------------------------------------------------- random synthesis */

/* Integral of S0 (n/n0)^-w over [a, b]: the variance one harmonic carries. */
static double band_power(double s0, double w, double a, double b) {
    if (fabs(w - 1.0) < 1e-12) return s0 * ISO_N0 * log(b / a);
    return s0 * pow(ISO_N0, w) * (pow(b, 1.0 - w) - pow(a, 1.0 - w)) / (1.0 - w);
}

/* Last bin edge for ratio r when each of n bins (in units of 1/period) is
 * geometric but at least one frequency-grid step wide. */
static double last_edge(double u0, double r, int n) {
    double u = u0;
    int j;
    for (j = 0; j < n; j++) u = fmax(u * r, u + 1.0);
    return u;
}

/* Butterflies of the stages len = first, 2 first, ..., last over [lo, lo + n); tw holds
 * each stage's twiddles contiguously (see inverse_fft). */
static void fft_stages(double *re, double *im, int lo, int n, int first, int last, const double *tw) {
    int i, len;
    for (len = first; len <= last; len <<= 1) {
        int half = len >> 1, k;
        const double *w = tw + 2 * (half - 1);
        for (i = lo; i < lo + n; i += len)
            for (k = 0; k < half; k++) {
                double wr = w[2 * k], wi = w[2 * k + 1];
                int a = i + k, b = a + half;
                double vr = re[b] * wr - im[b] * wi, vi = re[b] * wi + im[b] * wr;
                re[b] = re[a] - vr; im[b] = im[a] - vi;
                re[a] += vr; im[a] += vi;
            }
    }
}

/* In-place inverse DFT x[m] = sum_g X[g] exp(+2 pi i g m / N), N a power of two
 * (iterative radix 2), of a spectrum given in bit-reversed order (X[g] at
 * bit_reverse(g)): the few harmonics are put there directly, so no permutation pass
 * over the grid is needed.  tw: for each stage of half-length h, cos and sin of
 * 2 pi k / (2 h) for k < h, interleaved, at 2 (h - 1): a stage reads its twiddles in
 * order instead of striding through one table of the largest stage.  The stages up
 * to FFT_BLOCK points stay inside aligned blocks, so they run block by block in cache
 * instead of as passes over the whole grid; only the later stages sweep the arrays. */
#define FFT_BLOCK 4096
static void inverse_fft(double *re, double *im, int N, const double *tw) {
    int i, block = N < FFT_BLOCK ? N : FFT_BLOCK;
    for (i = 0; i < N; i += block) fft_stages(re, im, i, block, 2, block, tw);
    fft_stages(re, im, 0, N, 2 * block, N, tw);
}

static long bit_reverse(long g, int N) {
    long r = 0, bit;
    for (bit = 1; bit < N; bit <<= 1, g >>= 1) r = (r << 1) | (g & 1);
    return r;
}

/* The twiddles of every stage (layout in inverse_fft): the largest stage's cos and sin of
 * 2 pi j / N, j < N / 2, and every smaller stage a subset of those very values. */
static void fft_twiddles(int N, double *tw) {
    int half, k;
    const double *top = tw + 2 * (N / 2 - 1);
    for (k = 0; k < N / 2; k++) {
        tw[2 * (N / 2 - 1) + 2 * k] = cos(2.0 * M_PI * (double)k / N);
        tw[2 * (N / 2 - 1) + 2 * k + 1] = sin(2.0 * M_PI * (double)k / N);
    }
    for (half = 1; half < N / 2; half <<= 1) {
        int stride = N / (2 * half);
        double *w = tw + 2 * (half - 1);
        for (k = 0; k < half; k++) {
            w[2 * k] = top[2 * k * stride];
            w[2 * k + 1] = top[2 * k * stride + 1];
        }
    }
}

/* Adds amp cos(2 pi g m / N + phi) to the real part and, when the second amplitude
 * is given, amp2 cos(2 pi g m / N + phi2) to the imaginary part of the inverse DFT. */
static void add_harmonic(double *re, double *im, int N, long g, double amp, double c, double s, double amp2,
                         double c2, double s2) {
    /* a cos(theta + phi) = a/2 e^{i phi} e^{i theta} + a/2 e^{-i phi} e^{-i theta};
     * stored in the bit-reversed order inverse_fft takes */
    long up = bit_reverse(g, N), down = bit_reverse(N - g, N);
    re[up] += 0.5 * (amp * c - amp2 * s2);
    im[up] += 0.5 * (amp * s + amp2 * c2);
    re[down] += 0.5 * (amp * c + amp2 * s2);
    im[down] += 0.5 * (amp2 * c2 - amp * s);
}

/* Height, slope and curvature of one track on the grid, from its harmonics: each track
 * is transformed on its own, so it is the same road whatever the other one is. */
static void synthesize_track(Road *road, int tr, int n, const long *grid, const double *amp, const double *ph_c,
                             const double *ph_s, double *scratch, const double *tw) {
    int N = road->n_grid, j;
    double *z = road->gz[tr], *d1 = road->gd1[tr], *d2 = road->gd2[tr];
    memset(z, 0, sizeof(double) * (size_t)N);
    memset(d1, 0, sizeof(double) * (size_t)N);
    memset(d2, 0, sizeof(double) * (size_t)N);
    memset(scratch, 0, sizeof(double) * (size_t)N);
    for (j = 0; j < n; j++) {
        double k = 2.0 * M_PI * (double)grid[j] / road->period, c = ph_c[j], s = ph_s[j];
        /* d/ds a cos(ks + phi) = a k cos(ks + phi + pi/2); d2/ds2: a k^2 cos(ks + phi + pi) */
        add_harmonic(z, d1, N, grid[j], amp[j], c, s, amp[j] * k, -s, c);
        add_harmonic(d2, scratch, N, grid[j], amp[j] * k * k, -c, -s, 0.0, 0.0, 0.0);
    }
    inverse_fft(z, d1, N, tw);
    inverse_fft(d2, scratch, N, tw);
}

static int setup_random(Road *road, cosim_values *v, double s0, double w, char *msg, size_t len) {
    double nmin = v->r[VR_band_n_min], nmax = v->r[VR_band_n_max], P = v->r[VR_random_period];
    double step = v->r[VR_random_grid_step];
    double u0, u1, rlo = 1.0, rhi, *edge, *amp, *ph[4], *tw, *scratch;
    long *grid;
    int n = v->i[VR_random_harmonics], j, it, N;
    const char *tracks = v->s[VR_random_tracks];
    double B = v->r[VR_track_width];
    uint64_t rng = (uint64_t)(int64_t)v->i[VR_random_seed];
    long prev = 0;

    if (!(nmin < nmax))
        return complain(msg, len, "parameter 'band.n_min' = %g 1/m must be below 'band.n_max' = %g 1/m", nmin, nmax);
    u0 = nmin * P;
    u1 = nmax * P;
    if (u1 - u0 < n)
        return complain(msg, len,
                        "parameter 'random.harmonics' = %d is more than the %.0f distinct frequencies that fit in "
                        "[band.n_min, band.n_max] on the grid of 1/random.period; lower it or raise 'random.period'",
                        n, floor(u1 - u0));
    if (strcmp(tracks, "independent") && strcmp(tracks, "identical") && strcmp(tracks, "isotropic"))
        return complain(msg, len, "parameter 'random.tracks' = '%s' is not one of independent, identical, isotropic",
                        tracks);
    /* at least 4 grid points per shortest wavelength keeps the interpolation error
     * below 0.1 dB at band.n_max; at the default step it is below 0.001 dB */
    if (step * nmax > 0.25)
        return complain(msg, len, "parameter 'random.grid_step' = %g m is coarser than a quarter of the shortest "
                        "wavelength 1/band.n_max = %g m; lower it to at most %g m", step, 1.0 / nmax, 0.25 / nmax);
    for (N = 2; (double)N * step < P; N <<= 1)
        if (N >= ROAD_GRID_MAX)
            return complain(msg, len, "parameters 'random.period' = %g m and 'random.grid_step' = %g m need more "
                            "than %d grid points (%d MB); shorten the period or coarsen the step",
                            P, step, ROAD_GRID_MAX, (int)(48.0 * ROAD_GRID_MAX / 1048576.0));

    road->n_grid = N;
    road->period = P;
    road->dx = P / N;
    road->gz[0] = (double *)calloc((size_t)N * 6, sizeof(double));
    /* temporary: harmonics, twiddles and one scratch row, freed before the run */
    edge = (double *)calloc((size_t)n * 6 + 1 + (size_t)N * 3, sizeof(double));
    grid = (long *)calloc((size_t)n, sizeof(long));
    if (!road->gz[0] || !edge || !grid) {
        free(edge);
        free(grid);
        return complain(msg, len, "out of memory for a road grid of %d points and %d harmonics", N, n);
    }
    road->gz[1] = road->gz[0] + N;
    road->gd1[0] = road->gz[1] + N;
    road->gd1[1] = road->gd1[0] + N;
    road->gd2[0] = road->gd1[1] + N;
    road->gd2[1] = road->gd2[0] + N;
    amp = edge + n + 1;
    ph[0] = amp + n; /* cos, sin of the left phase, then of the right */
    ph[1] = ph[0] + n;
    ph[2] = ph[1] + n;
    ph[3] = ph[2] + n;
    tw = ph[3] + n;
    scratch = tw + 2 * (size_t)N;

    /* Bin edges: geometric in n (equal detail per octave) but never narrower than the
     * frequency grid, so every bin holds its own grid frequency. */
    rhi = pow(u1 / u0, 1.0 / n) + 1.0;
    for (it = 0; it < 200; it++) {
        double r = 0.5 * (rlo + rhi);
        if (last_edge(u0, r, n) < u1) rlo = r;
        else rhi = r;
    }
    edge[0] = u0;
    for (j = 0; j < n; j++) edge[j + 1] = fmax(edge[j] * rhi, edge[j] + 1.0);
    edge[n] = u1;

    for (j = 0; j < n; j++) {
        /* four draws per harmonic whatever the options, so the left track of a seed is
         * the same road in every track mode */
        double jitter = uniform01(&rng), phi_l = 2.0 * M_PI * uniform01(&rng);
        double phi_free = 2.0 * M_PI * uniform01(&rng), sign = uniform01(&rng) < 0.5 ? -1.0 : 1.0;
        long lo = (long)ceil(edge[j]), hi = (long)ceil(edge[j + 1]) - 1, g;
        double nj, phi_r, var;
        if (hi < lo) hi = lo;
        g = lo + (long)floor(jitter * (double)(hi - lo + 1));
        if (g > hi) g = hi;
        if (g <= prev) g = prev + 1; /* distinct frequencies: no two harmonics beat */
        prev = g;
        grid[j] = g;
        nj = (double)g / P;
        /* exact integral over the bin: the variance is right for any number of harmonics */
        var = band_power(s0, w, edge[j] / P, edge[j + 1] / P);
        amp[j] = sqrt(2.0 * var);
        if (!strcmp(tracks, "identical")) phi_r = phi_l;
        else if (!strcmp(tracks, "independent")) phi_r = phi_free;
        else {
            /* cos(phase difference) = rho gives a co-spectrum of exactly rho G_d per
             * harmonic; the random sign keeps the quadrature spectrum near zero */
            double x = 2.0 * M_PI * nj * B;
            double rho = x * bessel_k1(x);
            if (rho > 1.0) rho = 1.0;
            phi_r = phi_l + sign * acos(rho);
        }
        ph[0][j] = cos(phi_l);
        ph[1][j] = sin(phi_l);
        ph[2][j] = cos(phi_r);
        ph[3][j] = sin(phi_r);
    }
    if (2 * prev >= N) { /* cannot happen with the step check above; kept so the FFT never aliases */
        free(edge);
        free(grid);
        return complain(msg, len, "parameter 'random.grid_step' = %g m does not resolve band.n_max", step);
    }
    fft_twiddles(N, tw);
    synthesize_track(road, 0, n, grid, amp, ph[0], ph[1], scratch, tw);
    synthesize_track(road, 1, n, grid, amp, ph[2], ph[3], scratch, tw);
    free(edge);
    free(grid);
    return 0;
}

/* Quintic Hermite between the grid points: height, slope and curvature are the exact
 * values at the points and continuous in between, and slope and curvature are the
 * exact derivatives of the interpolated height. */
static void eval_random(const Road *road, double s, Sample *out) {
    double x = fmod(s, road->period), u, t, h = road->dx;
    int i, i1, tr, mask = road->n_grid - 1;
    if (x < 0) x += road->period;
    u = x / h;
    i = (int)floor(u);
    t = u - i;
    i &= mask; /* x rounded up to the period is the first point again */
    i1 = (i + 1) & mask;
    for (tr = 0; tr < 2; tr++) {
        double p0 = road->gz[tr][i], p1 = road->gz[tr][i1];
        double m0 = road->gd1[tr][i] * h, m1 = road->gd1[tr][i1] * h;
        double c0 = road->gd2[tr][i] * h * h, c1 = road->gd2[tr][i1] * h * h, dp = p1 - p0;
        double a1 = m0, a2 = 0.5 * c0;
        double a3 = 10.0 * dp - (6.0 * m0 + 4.0 * m1) - 0.5 * (3.0 * c0 - c1);
        double a4 = -15.0 * dp + (8.0 * m0 + 7.0 * m1) + 0.5 * (3.0 * c0 - 2.0 * c1);
        double a5 = 6.0 * dp - 3.0 * (m0 + m1) - 0.5 * (c0 - c1);
        out->z[tr] = p0 + t * (a1 + t * (a2 + t * (a3 + t * (a4 + t * a5))));
        out->d1[tr] = (a1 + t * (2.0 * a2 + t * (3.0 * a3 + t * (4.0 * a4 + t * 5.0 * a5)))) / h;
        out->d2[tr] = (2.0 * a2 + t * (6.0 * a3 + t * (12.0 * a4 + t * 20.0 * a5))) / (h * h);
    }
}

/* --------------------------------------------------- deterministic inputs */

/* Half-cosine ramp from 0 to 1 over [0, e], e > 0: continuous slope, so dz stays finite. */
static void ramp(double u, double e, double *f, double *d1, double *d2) {
    if (u <= 0.0) { *f = 0; *d1 = 0; *d2 = 0; return; }
    if (u >= e) { *f = 1; *d1 = 0; *d2 = 0; return; }
    *f = 0.5 * (1.0 - cos(M_PI * u / e));
    *d1 = 0.5 * M_PI / e * sin(M_PI * u / e);
    *d2 = 0.5 * (M_PI / e) * (M_PI / e) * cos(M_PI * u / e);
}

/* Sweep phase at time tau since the start: linear in frequency up to 'duration',
 * then constant f1 until the sine is back at zero. */
static void sweep_phase(const Road *road, double tau, double *ph, double *w, double *dw) {
    double T = road->duration, df = (road->f1 - road->f0) / T;
    if (tau <= T) {
        *ph = 2.0 * M_PI * (road->f0 * tau + 0.5 * df * tau * tau);
        *w = 2.0 * M_PI * (road->f0 + df * tau);
        *dw = 2.0 * M_PI * df;
    } else {
        *ph = 2.0 * M_PI * (road->f0 * T + 0.5 * df * T * T + road->f1 * (tau - T));
        *w = 2.0 * M_PI * road->f1;
        *dw = 0.0;
    }
}

static void eval_shape(const Road *road, double s, double *z, double *d1, double *d2) {
    double u = s - road->pos, h = road->height, f, g, df, dg, ddf, ddg;
    *z = 0; *d1 = 0; *d2 = 0;
    switch (road->profile) {
    case P_BRICK:
    case P_POTHOLE: {
        double sign = road->profile == P_BRICK ? 1.0 : -1.0;
        if (road->edge > 0) {
            ramp(u, road->edge, &f, &df, &ddf);
            ramp(u - (road->length - road->edge), road->edge, &g, &dg, &ddg);
        } else { /* sharp edges: on the obstacle for pos <= s < pos + length */
            f = u >= 0 ? 1 : 0; g = u >= road->length ? 1 : 0; df = dg = ddf = ddg = 0;
        }
        *z = sign * h * (f - g); *d1 = sign * h * (df - dg); *d2 = sign * h * (ddf - ddg);
        break;
    }
    case P_STEP:
        if (road->edge > 0) ramp(u, road->edge, &f, &df, &ddf);
        else { f = u >= 0 ? 1 : 0; df = ddf = 0; }
        *z = h * f; *d1 = h * df; *d2 = h * ddf;
        break;
    case P_BUMP:
        if (u > 0 && u < road->length) {
            double q = 2.0 * M_PI / road->length;
            *z = 0.5 * h * (1.0 - cos(q * u));
            *d1 = 0.5 * h * q * sin(q * u);
            *d2 = 0.5 * h * q * q * cos(q * u);
        }
        break;
    case P_SWEEP: {
        double tau = u / road->vref, ph, w, dw;
        if (tau > 0 && tau < road->tau_end) {
            sweep_phase(road, tau, &ph, &w, &dw);
            *z = road->amp * sin(ph);
            *d1 = road->amp * cos(ph) * w / road->vref;
            *d2 = road->amp * (-sin(ph) * w * w + cos(ph) * dw) / (road->vref * road->vref);
        }
        break;
    }
    default:
        break;
    }
}

/* ------------------------------------------------------ measured profile */

static void resolve_path(const char *file, const char *resources, char *out, size_t len) {
    const char *p = resources;
    size_t k = 0;
    if (file[0] == '/' || !resources || !*resources) {
        snprintf(out, len, "%s", file);
        return;
    }
    /* fmuResourceLocation is a file URI: file:///dir or file://localhost/dir, %-escaped */
    if (!strncmp(p, "file://localhost/", 17)) p += 16;
    else if (!strncmp(p, "file:///", 8)) p += 7;
    else if (!strncmp(p, "file:/", 6)) p += 5;
    while (*p && k + 1 < len) {
        if (p[0] == '%' && isxdigit((unsigned char)p[1]) && isxdigit((unsigned char)p[2])) {
            char hex[3] = {p[1], p[2], 0};
            out[k++] = (char)strtol(hex, NULL, 16);
            p += 3;
        } else out[k++] = *p++;
    }
    if (k > 0 && out[k - 1] != '/' && k + 1 < len) out[k++] = '/';
    out[k] = 0;
    snprintf(out + k, len - k, "%s", file);
}

static int is_blank_or_comment(const char *line) {
    while (*line && isspace((unsigned char)*line)) line++;
    return *line == 0 || *line == '#';
}

/* Three numbers separated by commas, semicolons or blanks; nothing else on the line. */
static int parse_row(const char *line, double out[3]) {
    const char *p = line;
    char *end;
    int k;
    for (k = 0; k < 3; k++) {
        while (*p && (isspace((unsigned char)*p) || (k > 0 && (*p == ',' || *p == ';')))) p++;
        errno = 0;
        out[k] = strtod(p, &end);
        if (end == p || errno == ERANGE || !isfinite(out[k])) return 0;
        p = end;
        while (*p && isspace((unsigned char)*p)) p++;
        if (k < 2 && (*p == ',' || *p == ';')) p++;
    }
    while (*p && (isspace((unsigned char)*p) || *p == ',' || *p == ';')) p++;
    return *p == 0;
}

static int load_measured(Road *road, const char *file, const char *resources, char *msg, size_t len) {
    char path[4096], line[1024];
    FILE *f;
    int lineno = 0, cap = 0, tr, j;
    if (!file || !*file) return complain(msg, len, "parameter 'measured.file' is empty; give the CSV of distance, left, right");
    resolve_path(file, resources, path, sizeof path);
    f = fopen(path, "r");
    if (!f) return complain(msg, len, "parameter 'measured.file': cannot open '%s': %s", path, strerror(errno));
    while (fgets(line, sizeof line, f)) {
        double row[3];
        lineno++;
        if (!strchr(line, '\n') && !feof(f)) {
            fclose(f);
            return complain(msg, len, "measured.file '%s' line %d: line longer than %d characters", path, lineno,
                            (int)sizeof line - 1);
        }
        if (is_blank_or_comment(line)) continue;
        if (!parse_row(line, row)) {
            /* one header line of column names is allowed before the data */
            if (lineno == 1) continue;
            fclose(f);
            line[strcspn(line, "\r\n")] = 0;
            return complain(msg, len, "measured.file '%s' line %d: expected three numbers (distance m, left m, right m), got '%.60s'",
                            path, lineno, line);
        }
        if (road->m > 0 && !(row[0] > road->x[road->m - 1])) {
            fclose(f);
            return complain(msg, len, "measured.file '%s' line %d: distance %g m does not increase (previous %g m)",
                            path, lineno, row[0], road->x[road->m - 1]);
        }
        if (road->m == cap) {
            int ncap = cap ? 2 * cap : 1024;
            double *nx = (double *)realloc(road->x, sizeof(double) * 5 * (size_t)ncap);
            if (!nx) { fclose(f); return complain(msg, len, "measured.file '%s': out of memory", path); }
            /* keep the five arrays in one block: move the columns to their new offsets */
            memmove(nx + 4 * ncap, nx + 4 * cap, sizeof(double) * cap);
            memmove(nx + 3 * ncap, nx + 3 * cap, sizeof(double) * cap);
            memmove(nx + 2 * ncap, nx + 2 * cap, sizeof(double) * cap);
            memmove(nx + 1 * ncap, nx + 1 * cap, sizeof(double) * cap);
            road->x = nx;
            road->y[0] = nx + ncap; road->y[1] = nx + 2 * ncap; road->dy[0] = nx + 3 * ncap; road->dy[1] = nx + 4 * ncap;
            cap = ncap;
        }
        road->x[road->m] = row[0];
        road->y[0][road->m] = row[1];
        road->y[1][road->m] = row[2];
        road->m++;
    }
    fclose(f);
    if (road->m < 2)
        return complain(msg, len, "measured.file '%s' line %d: needs at least two rows of distance, left, right, found %d",
                        path, lineno, road->m);
    /* slopes of a C1 cubic through the points: three-point (parabola) derivative inside,
     * one-sided at the ends */
    for (tr = 0; tr < 2; tr++) {
        double *x = road->x, *y = road->y[tr], *d = road->dy[tr];
        int m = road->m;
        for (j = 0; j < m; j++) {
            if (j == 0) d[j] = (y[1] - y[0]) / (x[1] - x[0]);
            else if (j == m - 1) d[j] = (y[m - 1] - y[m - 2]) / (x[m - 1] - x[m - 2]);
            else {
                double h0 = x[j] - x[j - 1], h1 = x[j + 1] - x[j];
                double s0 = (y[j] - y[j - 1]) / h0, s1 = (y[j + 1] - y[j]) / h1;
                d[j] = (s0 * h1 + s1 * h0) / (h0 + h1);
            }
        }
    }
    return 0;
}

static void eval_measured(const Road *road, int tr, double s, double *z, double *d1, double *d2) {
    const double *x = road->x, *y = road->y[tr], *d = road->dy[tr];
    int lo = 0, hi = road->m - 1;
    double h, t, t2, t3;
    /* outside the measured range the road holds its end height */
    if (s <= x[0]) { *z = y[0]; *d1 = 0; *d2 = 0; return; }
    if (s >= x[hi]) { *z = y[hi]; *d1 = 0; *d2 = 0; return; }
    while (hi - lo > 1) {
        int mid = (lo + hi) / 2;
        if (x[mid] <= s) lo = mid;
        else hi = mid;
    }
    h = x[hi] - x[lo];
    t = (s - x[lo]) / h;
    t2 = t * t;
    t3 = t2 * t;
    *z = (2 * t3 - 3 * t2 + 1) * y[lo] + (t3 - 2 * t2 + t) * h * d[lo] + (-2 * t3 + 3 * t2) * y[hi] + (t3 - t2) * h * d[hi];
    *d1 = ((6 * t2 - 6 * t) * y[lo] + (3 * t2 - 4 * t + 1) * h * d[lo] + (-6 * t2 + 6 * t) * y[hi] + (3 * t2 - 2 * t) * h * d[hi]) / h;
    *d2 = ((12 * t - 6) * y[lo] + (6 * t - 4) * h * d[lo] + (-12 * t + 6) * y[hi] + (6 * t - 2) * h * d[hi]) / (h * h);
}

/* ----------------------------------------------------------- evaluation */

static const Sample *sample_at(cosim_values *v, double s) {
    Road *road = (Road *)v->user;
    Sample *out;
    int tr;
    if (road->cache[0].valid && road->cache[0].s == s) return &road->cache[0];
    if (road->cache[1].valid && road->cache[1].s == s) return &road->cache[1];
    out = &road->cache[road->next];
    road->next ^= 1;
    out->s = s;
    out->valid = 1;
    switch (road->profile) {
    case P_ISO8608:
    case P_POWER_LAW:
        eval_random(road, s, out);
        break;
    case P_MEASURED:
        for (tr = 0; tr < 2; tr++) eval_measured(road, tr, s, &out->z[tr], &out->d1[tr], &out->d2[tr]);
        break;
    default: {
        double z, d1, d2;
        eval_shape(road, s, &z, &d1, &d2);
        for (tr = 0; tr < 2; tr++) {
            int on = (road->sides >> tr) & 1;
            out->z[tr] = on ? z : 0.0;
            out->d1[tr] = on ? d1 : 0.0;
            out->d2[tr] = on ? d2 : 0.0;
        }
    }
    }
    return out;
}

/* The functions the model equations call (declared in road_fmu/declare.py).  Each
 * quantity has two names because the framework lets a C function be the derivative
 * of only one other function. */
double road_left_z(cosim_values *v, double s) { return sample_at(v, s)->z[0]; }
double road_left_slope(cosim_values *v, double s) { return sample_at(v, s)->d1[0]; }
double road_left_dz_ds(cosim_values *v, double s) { return sample_at(v, s)->d1[0]; }
double road_left_curvature(cosim_values *v, double s) { return sample_at(v, s)->d2[0]; }
double road_right_z(cosim_values *v, double s) { return sample_at(v, s)->z[1]; }
double road_right_slope(cosim_values *v, double s) { return sample_at(v, s)->d1[1]; }
double road_right_dz_ds(cosim_values *v, double s) { return sample_at(v, s)->d1[1]; }
double road_right_curvature(cosim_values *v, double s) { return sample_at(v, s)->d2[1]; }

/* ------------------------------------------------------------ lifecycle */

static int setup(Road *road, cosim_values *v, const char *resources, char *msg, size_t len) {
    const char *profile = v->s[VR_profile], *sides = v->s[VR_obstacle_sides];
    int p;
    road->profile = -1;
    for (p = 0; p < N_PROFILES; p++)
        if (!strcmp(profile, PROFILE_NAMES[p])) road->profile = p;
    if (road->profile < 0)
        return complain(msg, len, "parameter 'profile' = '%s' is not one of flat, iso8608, power_law, brick, step, "
                        "bump, pothole, sine_sweep, measured", profile);
    if (!strcmp(sides, "both")) road->sides = 3;
    else if (!strcmp(sides, "left")) road->sides = 1;
    else if (!strcmp(sides, "right")) road->sides = 2;
    else return complain(msg, len, "parameter 'obstacle.sides' = '%s' is not one of both, left, right", sides);

    road->pos = v->r[VR_obstacle_position];
    road->height = v->r[VR_obstacle_height];
    road->length = v->r[VR_obstacle_length];
    road->edge = v->r[VR_obstacle_edge_length];
    if ((road->profile == P_BRICK || road->profile == P_POTHOLE) && 2.0 * road->edge > road->length)
        return complain(msg, len, "parameter 'obstacle.edge_length' = %g m is more than half 'obstacle.length' = %g m",
                        road->edge, road->length);

    switch (road->profile) {
    case P_ISO8608: {
        int cls = v->i[VR_iso_class];
        double gd = cls == 0 ? v->r[VR_iso_Gd_n0] : ISO_CLASS_GD[cls - 1];
        return setup_random(road, v, gd, v->r[VR_iso_waviness], msg, len);
    }
    case P_POWER_LAW: {
        /* S(n) = C_sp n^-N written as S0 (n/n0)^-N */
        double N = v->r[VR_power_law_N];
        return setup_random(road, v, v->r[VR_power_law_C_sp] * pow(ISO_N0, -N), N, msg, len);
    }
    case P_SWEEP: {
        double ph, w, dw, cycles;
        road->amp = v->r[VR_sweep_amplitude];
        road->f0 = v->r[VR_sweep_f_start];
        road->f1 = v->r[VR_sweep_f_end];
        road->duration = v->r[VR_sweep_duration];
#ifdef VR_sweep_speed
        road->vref = v->r[VR_sweep_speed];
#else
        road->vref = v->r[VR_speed];
#endif
        sweep_phase(road, road->duration, &ph, &w, &dw);
        /* run on at f_end up to the next zero of the sine, so the road ends level */
        cycles = ceil(ph / M_PI - 1e-12) * M_PI;
        road->tau_end = road->duration + (cycles - ph) / (2.0 * M_PI * road->f1);
        return 0;
    }
    case P_MEASURED:
        return load_measured(road, v->s[VR_measured_file], resources, msg, len);
    default:
        return 0;
    }
}

int cosim_initialize(cosim_values *v, const char *resource_location, char *msg, size_t msg_len) {
    Road *road = (Road *)calloc(1, sizeof(Road));
    if (!road) return complain(msg, msg_len, "out of memory");
    v->user = road;
    return setup(road, v, resource_location, msg, msg_len);
}

void cosim_free(cosim_values *v) {
    Road *road = (Road *)v->user;
    if (!road) return;
    free(road->gz[0]);
    free(road->x);
    free(road);
    v->user = NULL;
}
