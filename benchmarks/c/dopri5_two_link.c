/* Scalar C baseline: Dormand-Prince 5(4) on the two-link arm under the passivity law, one run
 * per OpenMP iteration.
 *
 * The closed loop is lasalle's, with its default parameters (systems/two_link.py):
 *   TwoLinkArm   m1 = 2.5, m2 = 1.5 [kg], l1 = l2 = 0.4 [m], g = 9.81 [m/s^2], D = 0
 *   PassivityArm Kp = 10 I [N m/rad], k1 = 1 [N m], q_ref = (0.4, 0) [rad]
 *   u = g(q) - Kp (q - q_ref) - k1 tanh(dq),   M(q) ddq = u - C(q, dq) dq - D dq - g(q),
 * every expression written in the order lasalle's formulas evaluate it, so that with
 * -ffp-contract=off (no fused multiply-adds, as Numba compiles without fast-math flags) and the
 * same libm, each right-hand side rounds exactly as lasalle's scalar kernel does.
 *
 * The integrator is lasalle's sim/_kernel.py integrate_one for an adaptive tableau without
 * events or sampling, which mirrors scipy.integrate.RK45: error norm
 * RMS(err / (atol + rtol max(|y|, |y_new|))), SAFETY 0.9, MIN_FACTOR 0.2, MAX_FACTOR 10, no
 * increase right after a rejection, the initial step of Hairer, Norsett & Wanner sec. II.4,
 * the last step clipped to t_final once t + h (1 + 1e-9) >= t_final, statuses for
 * divergence (|x_i| > 1e6 or not finite), a step below 10 eps max(|t|, 1e-3), and 10^6 steps.
 *
 * Usage:  dopri5_two_link IN OUT THREADS
 *   IN   int64 N; double rtol, atol, t_final; double x0[N][4]           (native byte order)
 *   OUT  double seconds; double x[N][4]; int64 n_steps[N], n_rejected[N], status[N]
 * seconds is the wall time of the parallel loop alone (omp_get_wtime).
 */
#include <math.h>
#include <omp.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

enum { OK = 0, DIVERGED = 1, STEP_SIZE_TOO_SMALL = 2, MAX_STEPS = 3 };

#define N_STATES 4
#define STAGES 6

static const double M1 = 2.5, M2 = 1.5, L1 = 0.4, L2 = 0.4, G = 9.81;
static const double D11 = 0.0, D12 = 0.0, D21 = 0.0, D22 = 0.0;
static const double KP11 = 10.0, KP12 = 0.0, KP21 = 0.0, KP22 = 10.0, K1 = 1.0, QR1 = 0.4, QR2 = 0.0;

static const double SAFETY = 0.9, MIN_FACTOR = 0.2, MAX_FACTOR = 10.0;
static const double EPS = 2.220446049250313e-16;
static const double BOUND = 1e6;
static const int64_t MAX_STEP_COUNT = 1000000;
static const int ERROR_ORDER = 4;

/* Dormand-Prince 5(4): Hairer, Norsett & Wanner, Solving ODEs I, table 5.2 (as scipy's RK45).
 * Each entry is the correctly rounded value of the fraction, as lasalle's float(Fraction). */
static const double A[STAGES][STAGES] = {
    {0, 0, 0, 0, 0, 0},
    {1.0 / 5, 0, 0, 0, 0, 0},
    {3.0 / 40, 9.0 / 40, 0, 0, 0, 0},
    {44.0 / 45, -56.0 / 15, 32.0 / 9, 0, 0, 0},
    {19372.0 / 6561, -25360.0 / 2187, 64448.0 / 6561, -212.0 / 729, 0, 0},
    {9017.0 / 3168, -355.0 / 33, 46732.0 / 5247, 49.0 / 176, -5103.0 / 18656, 0},
};
static const double B[STAGES] = {35.0 / 384, 0, 500.0 / 1113, 125.0 / 192, -2187.0 / 6784, 11.0 / 84};
static const double E[STAGES + 1] = {-71.0 / 57600, 0, 71.0 / 16695, -71.0 / 1920, 17253.0 / 339200,
                                     -22.0 / 525, 1.0 / 40};

/* Python's max(a, b) and min(a, b) on floats (they differ from fmax/fmin only for NaN). */
static inline double py_max(double a, double b) { return b > a ? b : a; }
static inline double py_min(double a, double b) { return b < a ? b : a; }

/* The closed-loop right-hand side f(x) = (dq, M^-1 (u - C dq - D dq - g)). */
static void rhs(const double x[N_STATES], double f[N_STATES]) {
    const double q1 = x[0], q2 = x[1], dq1 = x[2], dq2 = x[3];
    /* PassivityArm.control: gravity_entries, then the law */
    double c1 = cos(q1);
    double c12 = cos(q1 + q2);
    double g2 = M2 * G * L2 * c12;
    double g1 = (M1 + M2) * G * L1 * c1 + g2;
    double e1 = q1 - QR1;
    double e2 = q2 - QR2;
    double u1 = g1 - (KP11 * e1 + KP12 * e2) - K1 * tanh(dq1);
    double u2 = g2 - (KP21 * e1 + KP22 * e2) - K1 * tanh(dq2);
    /* acceleration: mass_matrix_entries, coriolis_entries, gravity_entries */
    double c2 = cos(q2);
    double m22 = M2 * L2 * L2;
    double m12 = m22 + M2 * L1 * L2 * c2;
    double m11 = (M1 + M2) * L1 * L1 + m22 + 2.0 * M2 * L1 * L2 * c2;
    double h = M2 * L1 * L2 * sin(q2);
    double cc11 = -h * dq2, cc12 = -h * (dq1 + dq2), cc21 = h * dq1, cc22 = 0.0 * h;
    /* (lasalle evaluates gravity_entries a second time here: the same g1, g2) */
    double r1 = u1 - (cc11 * dq1 + cc12 * dq2) - (D11 * dq1 + D12 * dq2) - g1;
    double r2 = u2 - (cc21 * dq1 + cc22 * dq2) - (D21 * dq1 + D22 * dq2) - g2;
    double det = m11 * m22 - m12 * m12;
    f[0] = dq1;
    f[1] = dq2;
    f[2] = (m22 * r1 - m12 * r2) / det;
    f[3] = (m11 * r2 - m12 * r1) / det;
}

/* RMS of v / (atol + rtol max(|y|, |y2|)): scipy RK45's error norm. */
static double rms(const double v[N_STATES], const double y[N_STATES], const double y2[N_STATES], double rtol,
                  double atol) {
    double acc = 0.0;
    for (int k = 0; k < N_STATES; k++) {
        double r = v[k] / (atol + rtol * py_max(fabs(y[k]), fabs(y2[k])));
        acc += r * r;
    }
    return sqrt(acc / N_STATES);
}

/* Starting step of Hairer, Norsett & Wanner (1993), sec. II.4, as scipy's select_initial_step. */
static double initial_step(const double y[N_STATES], const double f0[N_STATES], double rtol, double atol,
                           double t_span) {
    double d0 = rms(y, y, y, rtol, atol);
    double d1 = rms(f0, y, y, rtol, atol);
    double h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
    h0 = py_min(h0, t_span);
    double y1[N_STATES], f1[N_STATES];
    for (int k = 0; k < N_STATES; k++) y1[k] = y[k] + h0 * f0[k];
    rhs(y1, f1);
    for (int k = 0; k < N_STATES; k++) y1[k] = f1[k] - f0[k];
    double d2 = rms(y1, y, y, rtol, atol) / h0;
    double h1;
    if (d1 <= 1e-15 && d2 <= 1e-15)
        h1 = py_max(1e-6, h0 * 1e-3);
    else
        h1 = pow(0.01 / py_max(d1, d2), 1.0 / (ERROR_ORDER + 1));
    return py_min(py_min(100.0 * h0, h1), t_span);
}

/* One run from x0 to t_final; the final state into y_out.  Returns the status. */
static int integrate(const double x0[N_STATES], double rtol, double atol, double t_final, double y_out[N_STATES],
                     int64_t *steps, int64_t *rejected) {
    double K[STAGES + 1][N_STATES], y[N_STATES], y_new[N_STATES], y_stage[N_STATES];
    for (int k = 0; k < N_STATES; k++) y[k] = x0[k];
    rhs(y, K[0]);
    double h = initial_step(y, K[0], rtol, atol, t_final);
    double t = 0.0, en = 0.0;
    int64_t n_steps = 0, n_rejected = 0;
    int rejected_last = 0, status = OK;
    while (t < t_final) {
        double t_bound = t_final;
        double h_use = h;
        int clipped = 0;
        if (t + h_use * (1.0 + 1e-9) >= t_bound) {
            h_use = t_bound - t;
            clipped = 1;
        }
        double t_new = clipped ? t_bound : t + h_use;
        /* stages 1 .. s-1, then y_new and its derivative (the FSAL stage s) */
        for (int i = 1; i <= STAGES; i++) {
            double *target = i < STAGES ? y_stage : y_new;
            for (int k = 0; k < N_STATES; k++) {
                double acc = 0.0;
                if (i < STAGES)
                    for (int q = 0; q < i; q++) acc += A[i][q] * K[q][k];
                else
                    for (int q = 0; q < STAGES; q++) acc += B[q] * K[q][k];
                target[k] = y[k] + h_use * acc;
            }
            rhs(target, K[i]);
        }
        double acc2 = 0.0;
        for (int k = 0; k < N_STATES; k++) {
            double acc = 0.0;
            for (int q = 0; q <= STAGES; q++) acc += E[q] * K[q][k];
            double err = h_use * acc;
            double r = err / (atol + rtol * py_max(fabs(y[k]), fabs(y_new[k])));
            acc2 += r * r;
        }
        en = sqrt(acc2 / N_STATES);
        if (!(en <= 1.0)) { /* rejected; also NaN */
            double factor = MIN_FACTOR;
            if (isfinite(en)) factor = py_max(MIN_FACTOR, SAFETY * pow(en, -1.0 / (ERROR_ORDER + 1)));
            h = h_use * factor;
            n_rejected++;
            rejected_last = 1;
            if (h < 10.0 * EPS * py_max(fabs(t), 1e-3)) {
                status = STEP_SIZE_TOO_SMALL;
                break;
            }
            if (n_steps + n_rejected >= MAX_STEP_COUNT) {
                status = MAX_STEPS;
                break;
            }
            continue;
        }
        int bad = 0;
        for (int k = 0; k < N_STATES; k++)
            if (!(fabs(y_new[k]) <= BOUND)) bad = 1;
        if (bad) {
            status = DIVERGED;
            t = t_new;
            break;
        }
        for (int k = 0; k < N_STATES; k++) {
            K[0][k] = K[STAGES][k];
            y[k] = y_new[k];
        }
        t = t_new;
        n_steps++;
        double factor = en == 0.0 ? MAX_FACTOR : py_min(MAX_FACTOR, SAFETY * pow(en, -1.0 / (ERROR_ORDER + 1)));
        if (rejected_last) factor = py_min(1.0, factor);
        rejected_last = 0;
        double h_prop = h_use * factor;
        h = clipped ? py_max(h, h_prop) : h_prop;
        if (n_steps + n_rejected >= MAX_STEP_COUNT && t < t_final) {
            status = MAX_STEPS;
            break;
        }
    }
    for (int k = 0; k < N_STATES; k++) y_out[k] = y[k];
    *steps = n_steps;
    *rejected = n_rejected;
    return status;
}

static void *read_all(const char *path, size_t *size) {
    FILE *fp = fopen(path, "rb");
    if (!fp) return NULL;
    fseek(fp, 0, SEEK_END);
    long n = ftell(fp);
    fseek(fp, 0, SEEK_SET);
    void *buf = malloc(n > 0 ? (size_t)n : 1);
    if (buf && fread(buf, 1, (size_t)n, fp) != (size_t)n) {
        free(buf);
        buf = NULL;
    }
    fclose(fp);
    *size = (size_t)n;
    return buf;
}

int main(int argc, char **argv) {
    if (argc != 4) {
        fprintf(stderr, "usage: %s IN OUT THREADS\n", argv[0]);
        return 2;
    }
    size_t size;
    char *in = read_all(argv[1], &size);
    if (!in || size < sizeof(int64_t) + 3 * sizeof(double)) {
        fprintf(stderr, "%s: cannot read the input file %s\n", argv[0], argv[1]);
        return 2;
    }
    int64_t n = *(int64_t *)in;
    const double *par = (const double *)(in + sizeof(int64_t));
    double rtol = par[0], atol = par[1], t_final = par[2];
    const double *x0 = par + 3;
    if (n < 0 || size != sizeof(int64_t) + (3 + 4 * (size_t)n) * sizeof(double)) {
        fprintf(stderr, "%s: %s holds %zu bytes, not the header and %lld initial states\n", argv[0], argv[1],
                size, (long long)n);
        return 2;
    }
    int threads = atoi(argv[3]);
    if (threads < 1) {
        fprintf(stderr, "%s: THREADS must be >= 1; got %s\n", argv[0], argv[3]);
        return 2;
    }
    double *x = malloc((size_t)(4 * n + 1) * sizeof(double));
    int64_t *counts = malloc((size_t)(3 * n + 1) * sizeof(int64_t));
    if (!x || !counts) {
        fprintf(stderr, "%s: out of memory for %lld runs\n", argv[0], (long long)n);
        return 2;
    }
    omp_set_num_threads(threads);
    double t0 = omp_get_wtime();
#pragma omp parallel for schedule(dynamic)
    for (int64_t i = 0; i < n; i++)
        counts[2 * n + i] = integrate(x0 + 4 * i, rtol, atol, t_final, x + 4 * i, counts + i, counts + n + i);
    double seconds = omp_get_wtime() - t0;

    FILE *fp = fopen(argv[2], "wb");
    if (!fp) {
        fprintf(stderr, "%s: cannot write %s\n", argv[0], argv[2]);
        return 2;
    }
    int ok = fwrite(&seconds, sizeof seconds, 1, fp) == 1;
    ok = ok && fwrite(x, sizeof(double), 4 * (size_t)n, fp) == 4 * (size_t)n;
    ok = ok && fwrite(counts, sizeof(int64_t), 3 * (size_t)n, fp) == 3 * (size_t)n;
    ok = (fclose(fp) == 0) && ok;
    free(in);
    free(x);
    free(counts);
    if (!ok) {
        fprintf(stderr, "%s: writing %s failed\n", argv[0], argv[2]);
        return 2;
    }
    return 0;
}
