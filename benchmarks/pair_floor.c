/* The standard scheme's pair terms in plain C: how fast this machine can do
 * the arithmetic of disc2d-full's two pair loops (benchmarks/pair_floor.py).
 *
 * 2D, cubic spline, a per-particle h, each pair once (both sides), over a
 * pair list that pair_floor.py hands over (CSR: off[i] .. off[i + 1] - 1
 * are the partners j > i of particle i, in the cell order). The formulas
 * are those of toystar.sph.schemes.standard and toystar.sph.traversal:
 *
 *   density (report eq. 11 and its d/dh; Monaghan 1992, eqs. 3.2-3.3):
 *     sum m f(q), sum m q f'(q), sum m f'(q)/r v_ij.r_ij,
 *     sum m f'(q)/r (v_ij x r_ij)_z, q = r / h of each side;
 *     each pair's 1 / r, F_i and F_j (dW/dr / r) kept for the force loop;
 *   force (Price 2012, eqs. 34-35 and 101-102; Monaghan 1997, eq. 4.10):
 *     g = pr_i F_i + pr_j F_j + Pi_ij F_bar, du/dt of both sides, v_sig.
 *
 * Also the gather form (every pair twice, once from each side, over the
 * CSR goff/gpj of all partners), whose inner loops have no stores and so
 * vectorise (#pragma omp simd): how far SIMD at full occupancy takes the
 * same terms.
 *
 * Serial: it is compared with toystar's loops at one thread. Each array
 * starts at its own offset within a page (a set of arrays that all start
 * on a page boundary shares the L1's sets and 4K-aliases its stores: in a
 * first version the force loop took 29 ns a pair against 19).
 *
 * Usage: pair_floor DIR N PAIRS REPEATS BETA_OVER_ALPHA; reads DIR/<name>.bin
 * (float64; off, goff int64; pj, gpj int32), writes DIR/rho_sum.bin, ax.bin,
 * du.bin (pair once) and rho_gather.bin, ax_gather.bin (gather) and prints
 * one JSON line of timings (seconds).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static int slot = 0;

static void *room(size_t bytes) {
  char *p = malloc(bytes + 8192);
  if (!p) { fprintf(stderr, "pair_floor: out of memory\n"); exit(1); }
  slot++;
  return p + 64 * ((7 * slot) % 64);
}

static void *load(const char *dir, const char *name, size_t size, long n) {
  char path[4096];
  snprintf(path, sizeof path, "%s/%s.bin", dir, name);
  void *a = room(size * n);
  FILE *f = fopen(path, "rb");
  if (!f || fread(a, size, n, f) != (size_t)n) { fprintf(stderr, "pair_floor: cannot read %s\n", path); exit(1); }
  fclose(f);
  return a;
}

static void save(const char *dir, const char *name, const double *a, long n) {
  char path[4096];
  snprintf(path, sizeof path, "%s/%s.bin", dir, name);
  FILE *f = fopen(path, "wb");
  if (!f || fwrite(a, 8, n, f) != (size_t)n) { fprintf(stderr, "pair_floor: cannot write %s\n", path); exit(1); }
  fclose(f);
}

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

static inline double pos(double a) { return a > 0.0 ? a : 0.0; }

/* the cubic spline's shape f(q) and f'(q), branch-free (toystar.kernels.cubic) */
static inline void cubic(double q, double *f, double *df) {
  double a = pos(2.0 - q), b = pos(1.0 - q);
  *f = 0.25 * a * a * a - b * b * b;
  *df = -0.75 * a * a + 3.0 * b * b;
}

static void density(long n, const double *restrict x, const double *restrict y, const double *restrict m,
                    const double *restrict inv_h, const double *restrict vx, const double *restrict vy,
                    const long *restrict off, const int *restrict pj, double *restrict rho, double *restrict drho,
                    double *restrict divv, double *restrict curl, double *restrict pc, double sig) {
  for (long i = 0; i < n; i++) {
    double xi = x[i], yi = y[i], mi = m[i], ihi = inv_h[i], vxi = vx[i], vyi = vy[i];
    double norm_i = sig * ihi * ihi * ihi;
    double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
    for (long k = off[i]; k < off[i + 1]; k++) {
      long j = pj[k];
      double dx = xi - x[j], dy = yi - y[j];
      double r = sqrt(dx * dx + dy * dy);
      double ihj = inv_h[j], qi = r * ihi, qj = r * ihj, fi, dfi, fj, dfj;
      cubic(qi, &fi, &dfi);
      cubic(qj, &fj, &dfj);
      double wx = vxi - vx[j], wy = vyi - vy[j];
      double vr = wx * dx + wy * dy, cz = wx * dy - wy * dx;
      double inv_r = 1.0 / (r > 1e-300 ? r : 1e-300);
      double mj = m[j], wj = mi * dfj * inv_r, w = mj * dfi * inv_r;
      rho[j] += mi * fj;
      drho[j] += mi * qj * dfj;
      divv[j] += wj * vr;
      curl[j] += wj * cz;
      s0 += mj * fi;
      s1 += mj * qi * dfi;
      s2 += w * vr;
      s3 += w * cz;
      pc[3 * k] = inv_r;
      pc[3 * k + 1] = norm_i * dfi * inv_r;
      pc[3 * k + 2] = sig * ihj * ihj * ihj * dfj * inv_r;
    }
    rho[i] += s0;
    drho[i] += s1;
    divv[i] += s2;
    curl[i] += s3;
  }
}

static void force(long n, int cached, const double *restrict x, const double *restrict y, const double *restrict m,
                  const double *restrict inv_h, const double *restrict vx, const double *restrict vy,
                  const double *restrict pr, const double *restrict rho, const double *restrict cs,
                  const double *restrict alpha, double boa, const long *restrict off, const int *restrict pj,
                  const double *restrict pc, double *restrict ax, double *restrict ay, double *restrict du,
                  double *restrict vsig, double sig) {
  for (long i = 0; i < n; i++) {
    double xi = x[i], yi = y[i], mi = m[i], ihi = inv_h[i], vxi = vx[i], vyi = vy[i];
    double pri = pr[i], rhoi = rho[i], ci = cs[i], alphai = alpha[i];
    double norm_i = sig * ihi * ihi * ihi;
    double sx = 0.0, sy = 0.0, sdu = 0.0, svs = 0.0;
    for (long k = off[i]; k < off[i + 1]; k++) {
      long j = pj[k];
      double dx = xi - x[j], dy = yi - y[j];
      double inv_r, fi, fj;
      if (cached) {
        inv_r = pc[3 * k];
        fi = pc[3 * k + 1];
        fj = pc[3 * k + 2];
      } else {
        double r2 = dx * dx + dy * dy, r = sqrt(r2), ihj = inv_h[j], f, df;
        inv_r = r2 > 0.0 ? r / r2 : 0.0;
        cubic(r * ihi, &f, &df);
        fi = norm_i * df * inv_r;
        cubic(r * ihj, &f, &df);
        fj = sig * ihj * ihj * ihj * df * inv_r;
      }
      double vr = (vxi - vx[j]) * dx + (vyi - vy[j]) * dy;
      double prj = pr[j], cj = cs[j], alpha_ij = 0.5 * (alphai + alpha[j]);
      double w = vr * inv_r;
      w = w < 0.0 ? w : 0.0;
      double v_sig = alpha_ij * (0.5 * (ci + cj) - boa * w);
      double visc = -v_sig * w * (fi + fj) / (rhoi + rho[j]);
      double g = pri * fi + prj * fj + visc;
      double du_i = (pri * fi + 0.5 * visc) * vr, du_j = (prj * fj + 0.5 * visc) * vr;
      double vsp = ci + cj - 3.0 * w;
      vsp = (fi != 0.0 || fj != 0.0) ? vsp : 0.0;
      double mj = m[j], gi = mj * g, gj = mi * g;
      du[j] += mi * du_j;
      vsig[j] = vsig[j] > vsp ? vsig[j] : vsp;
      sdu += mj * du_i;
      svs = svs > vsp ? svs : vsp;
      sx -= gi * dx;
      ax[j] += gj * dx;
      sy -= gi * dy;
      ay[j] += gj * dy;
    }
    ax[i] += sx;
    ay[i] += sy;
    du[i] += sdu;
    vsig[i] = vsig[i] > svs ? vsig[i] : svs;
  }
}

/* the density sums of each particle over all its partners: no stores in the inner loop */
static void density_gather(long n, const double *restrict x, const double *restrict y, const double *restrict m,
                           const double *restrict inv_h, const double *restrict vx, const double *restrict vy,
                           const long *restrict goff, const int *restrict gpj, double *restrict rho,
                           double *restrict drho, double *restrict divv, double *restrict curl) {
  for (long i = 0; i < n; i++) {
    double xi = x[i], yi = y[i], ihi = inv_h[i], vxi = vx[i], vyi = vy[i];
    double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
#pragma omp simd reduction(+ : s0, s1, s2, s3)
    for (long k = goff[i]; k < goff[i + 1]; k++) {
      int j = gpj[k];
      double dx = xi - x[j], dy = yi - y[j];
      double r = sqrt(dx * dx + dy * dy), qi = r * ihi, fi, dfi;
      cubic(qi, &fi, &dfi);
      double wx = vxi - vx[j], wy = vyi - vy[j];
      double w = m[j] * dfi / (r > 1e-300 ? r : 1e-300);
      s0 += m[j] * fi;
      s1 += m[j] * qi * dfi;
      s2 += w * (wx * dx + wy * dy);
      s3 += w * (wx * dy - wy * dx);
    }
    rho[i] = s0;
    drho[i] = s1;
    divv[i] = s2;
    curl[i] = s3;
  }
}

/* the force sums of each particle over all its partners, the kernels evaluated again. Over
 * the exact pairs (r < 2 max(h_i, h_j)) the larger side's gradient never vanishes (r > 0), so
 * the pair-once loop's test for neighbours (vsp zero where both gradients are) is left out:
 * vectorised, that select took the loop from 177 to 305 ms at 1e6. */
static void force_gather(long n, const double *restrict x, const double *restrict y, const double *restrict m,
                         const double *restrict inv_h, const double *restrict vx, const double *restrict vy,
                         const double *restrict pr, const double *restrict rho, const double *restrict cs,
                         const double *restrict alpha, double boa, const long *restrict goff,
                         const int *restrict gpj, double *restrict ax, double *restrict ay, double *restrict du,
                         double *restrict vsig, double sig) {
  for (long i = 0; i < n; i++) {
    double xi = x[i], yi = y[i], ihi = inv_h[i], vxi = vx[i], vyi = vy[i];
    double pri = pr[i], rhoi = rho[i], ci = cs[i], alphai = alpha[i];
    double norm_i = sig * ihi * ihi * ihi;
    double sx = 0.0, sy = 0.0, sdu = 0.0, svs = 2.0 * ci;
#pragma omp simd reduction(+ : sx, sy, sdu) reduction(max : svs)
    for (long k = goff[i]; k < goff[i + 1]; k++) {
      int j = gpj[k];
      double dx = xi - x[j], dy = yi - y[j];
      double r2 = dx * dx + dy * dy, r = sqrt(r2), inv_r = r2 > 0.0 ? r / r2 : 0.0, ihj = inv_h[j], f, df;
      cubic(r * ihi, &f, &df);
      double fi = norm_i * df * inv_r;
      cubic(r * ihj, &f, &df);
      double fj = sig * ihj * ihj * ihj * df * inv_r;
      double vr = (vxi - vx[j]) * dx + (vyi - vy[j]) * dy;
      double w = vr * inv_r;
      w = w < 0.0 ? w : 0.0;
      double v_sig = 0.5 * (alphai + alpha[j]) * (0.5 * (ci + cs[j]) - boa * w);
      double visc = -v_sig * w * (fi + fj) / (rhoi + rho[j]);
      double g = pri * fi + pr[j] * fj + visc;
      double vsp = ci + cs[j] - 3.0 * w;
      sdu += m[j] * (pri * fi + 0.5 * visc) * vr;
      svs = svs > vsp ? svs : vsp;
      sx -= m[j] * g * dx;
      sy -= m[j] * g * dy;
    }
    ax[i] = sx;
    ay[i] = sy;
    du[i] = sdu;
    vsig[i] = svs;
  }
}

static int cmp(const void *a, const void *b) {
  double u = *(const double *)a, v = *(const double *)b;
  return (u > v) - (u < v);
}

static double median(double *t, int k) {
  qsort(t, k, sizeof(double), cmp);
  return k % 2 ? t[k / 2] : 0.5 * (t[k / 2 - 1] + t[k / 2]);
}

int main(int argc, char **argv) {
  if (argc != 6) {
    fprintf(stderr, "usage: pair_floor DIR N PAIRS REPEATS BETA_OVER_ALPHA\n");
    return 2;
  }
  const char *dir = argv[1];
  long n = atol(argv[2]), pairs = atol(argv[3]);
  int repeats = atoi(argv[4]);
  double boa = atof(argv[5]);
  if (n <= 0 || pairs < 0 || repeats <= 0 || repeats > 1000) {
    fprintf(stderr, "pair_floor: N %ld, PAIRS %ld, REPEATS %d: need N > 0, PAIRS >= 0, 0 < REPEATS <= 1000\n", n,
            pairs, repeats);
    return 2;
  }
  double *x = load(dir, "x", 8, n), *y = load(dir, "y", 8, n), *m = load(dir, "m", 8, n);
  double *inv_h = load(dir, "inv_h", 8, n), *vx = load(dir, "vx", 8, n), *vy = load(dir, "vy", 8, n);
  double *pr = load(dir, "pr", 8, n), *rho = load(dir, "rho", 8, n), *cs = load(dir, "cs", 8, n);
  double *alpha = load(dir, "alpha", 8, n);
  long *off = load(dir, "off", 8, n + 1);
  int *pj = load(dir, "pj", 4, pairs > 0 ? pairs : 1);
  long *goff = load(dir, "goff", 8, n + 1);
  int *gpj = load(dir, "gpj", 4, pairs > 0 ? 2 * pairs : 1);
  double *s_rho = room(8 * n), *s_drho = room(8 * n), *s_divv = room(8 * n), *s_curl = room(8 * n);
  double *ax = room(8 * n), *ay = room(8 * n), *du = room(8 * n), *vsig = room(8 * n);
  double *pc = room(24 * (pairs > 0 ? pairs : 1));
  const double sig = 10.0 / (7.0 * M_PI);
  double *td = malloc(repeats * 8), *tf = malloc(repeats * 8), *tff = malloc(repeats * 8);
  double *tgd = malloc(repeats * 8), *tgf = malloc(repeats * 8);
  double *g_rho = room(8 * n), *g_drho = room(8 * n), *g_divv = room(8 * n), *g_curl = room(8 * n);
  double *g_ax = room(8 * n), *g_ay = room(8 * n), *g_du = room(8 * n), *g_vsig = room(8 * n);
  for (int rep = 0; rep < repeats; rep++) {
    memset(s_rho, 0, 8 * n);
    memset(s_drho, 0, 8 * n);
    memset(s_divv, 0, 8 * n);
    memset(s_curl, 0, 8 * n);
    double t0 = now();
    density(n, x, y, m, inv_h, vx, vy, off, pj, s_rho, s_drho, s_divv, s_curl, pc, sig);
    td[rep] = now() - t0;
    for (int cached = 0; cached < 2; cached++) {
      memset(ax, 0, 8 * n);
      memset(ay, 0, 8 * n);
      memset(du, 0, 8 * n);
      for (long i = 0; i < n; i++) vsig[i] = 2.0 * cs[i];
      t0 = now();
      force(n, cached, x, y, m, inv_h, vx, vy, pr, rho, cs, alpha, boa, off, pj, pc, ax, ay, du, vsig, sig);
      (cached ? tf : tff)[rep] = now() - t0;
    }
    t0 = now();
    density_gather(n, x, y, m, inv_h, vx, vy, goff, gpj, g_rho, g_drho, g_divv, g_curl);
    tgd[rep] = now() - t0;
    t0 = now();
    force_gather(n, x, y, m, inv_h, vx, vy, pr, rho, cs, alpha, boa, goff, gpj, g_ax, g_ay, g_du, g_vsig, sig);
    tgf[rep] = now() - t0;
  }
  save(dir, "rho_gather", g_rho, n);
  save(dir, "ax_gather", g_ax, n);
  save(dir, "rho_sum", s_rho, n);
  save(dir, "ax", ax, n);
  save(dir, "du", du, n);
  const char *names[] = {"density", "force", "force_fresh", "density_gather", "force_gather"};
  double *times[] = {td, tf, tff, tgd, tgf};
  printf("{");
  for (int a = 0; a < 5; a++) {
    double best = times[a][0];
    for (int k = 1; k < repeats; k++) best = times[a][k] < best ? times[a][k] : best;
    printf("%s\"%s_min\": %.6g, \"%s_median\": %.6g", a ? ", " : "", names[a], best, names[a],
           median(times[a], repeats));
  }
  printf("}\n");
  return 0;
}
