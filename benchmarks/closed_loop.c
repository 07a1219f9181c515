/* Plain-C twin of the compiled closed loop (benchmarks/closed_loop.py builds and times it).
 *
 * One trajectory of the discrete LADRC (current estimator, observer fed the applied input) in
 * closed loop with the piezo actuator: the exact zero-order-hold plant xi <- Ad xi + Bd [u; w]
 * over n_sub substeps per sample, the hysteresis input w = x - v held over a substep and updated
 * by the exact solve v = c + (I + s P)^-1 [x - c] on the Preisach memory sequence (the Everett
 * table passed in is already scaled by s), skipped on registers while the result is known (the
 * kernel's two fast paths). The operations are those of the numba kernels
 * (sim/_closed_loop_kernels.py, sim/hysteresis/_kernels.py) in the same order, so that the two
 * agree to the last bit without fused multiply-adds (compile with -ffp-contract=off).
 *
 * Layouts (row-major, C order): Phi m x m, Gamma/H/Lc m, K n = m - 1, Ad 4 x 4, Bd 4 x 2,
 * thresholds N, everett (N+1) x (N+1), istate N+2 (int64), fstate N+1, signals T.
 * Returns the status (0 ok, 1 position, 2 control, 3 controller state) and writes the sample
 * index of a divergence into *status_k (-1 when none).
 */
#include <math.h>
#include <stdint.h>

/* Observer states m = n + 1, a compile-time constant as in the numba kernel (which compiles one
 * specialization per m and plant size): -DM=3 for the paper's second-order LADRC. */
#ifndef M
#define M 3
#endif

static void commit(int64_t *ist, double *fst, int64_t j, int64_t q, double y)
{
    ist[0] = j;
    if (j > 0) {
        ist[1 + j] = q;
        fst[j] = y;
    }
}

/* Solve x = v + P[v] on the current memory state and advance it to v (numba twin:
 * inverse_identity_plus_preisach). */
static double inverse_identity_plus(int64_t *ist, double *fst, const double *thr,
                                    const double *ev, int64_t n, double x)
{
    const int64_t w = n + 1; /* row length of the Everett table */
    int64_t k = ist[0];
    int64_t c = ist[1 + k];
    double v = x - fst[k];
    if (c < n && v >= thr[c]) {
        int64_t j = (k & 1) == 1 ? k : k + 1;
        int64_t q = c, jp = j;
        double yp = fst[k];
        for (;;) {
            q += 1;
            while (j >= 3 && q >= ist[j - 1])
                j -= 2;
            double yq = fst[j - 1] + 2.0 * ev[q * w + ist[j]];
            double vq = x - yq;
            if (vq < thr[q - 1]) {
                if (q - 1 > c)
                    commit(ist, fst, jp, q - 1, yp);
                return thr[q - 1];
            }
            if (q == n || vq < thr[q]) {
                commit(ist, fst, j, q, yq);
                return vq;
            }
            jp = j;
            yp = yq;
        }
    }
    if (c > 0 && v < thr[c - 1]) {
        int64_t j = (k & 1) == 0 ? k : k + 1;
        int64_t q = c, jp = j;
        double yp = fst[k];
        for (;;) {
            q -= 1;
            while (j >= 2 && q <= ist[j - 1])
                j -= 2;
            double yq = (j == 0) ? fst[0] : fst[j - 1] - 2.0 * ev[ist[j] * w + q];
            double vq = x - yq;
            if (vq >= thr[q]) {
                if (q + 1 < c)
                    commit(ist, fst, jp, q + 1, yp);
                return thr[q];
            }
            if (q == 0 || vq >= thr[q - 1]) {
                commit(ist, fst, j, q, yq);
                return vq;
            }
            jp = j;
            yp = yq;
        }
    }
    return v;
}

/* The registers of the kernel's fast paths (numba twins: identity_plus_level_bounds,
 * identity_plus_jump_outputs): output, bounds of the current level, outputs one level up and
 * one level down (NaN where there is none). */
static void registers(const int64_t *ist, const double *fst, const double *thr, const double *ev,
                      int64_t n, double *out, double *lo, double *hi, double *up, double *dn)
{
    const int64_t w = n + 1;
    int64_t k = ist[0];
    int64_t c = ist[1 + k];
    *out = fst[k];
    *lo = c > 0 ? thr[c - 1] : -INFINITY;
    *hi = c < n ? thr[c] : INFINITY;
    *up = NAN;
    *dn = NAN;
    if (c < n) {
        int64_t j = (k & 1) == 1 ? k : k + 1, q = c + 1;
        while (j >= 3 && q >= ist[j - 1])
            j -= 2;
        *up = fst[j - 1] + 2.0 * ev[q * w + ist[j]];
    }
    if (c > 0) {
        int64_t j = (k & 1) == 0 ? k : k + 1, q = c - 1;
        while (j >= 2 && q <= ist[j - 1])
            j -= 2;
        *dn = (j == 0) ? fst[0] : fst[j - 1] - 2.0 * ev[ist[j] * w + q];
    }
}

int64_t ladrc_closed_loop(
    int64_t m, const double *Phi, const double *Gamma, const double *H, const double *Lc,
    const double *K, double b0, int64_t p_meas,
    const double *Ad, const double *Bd, double u_max, int64_t n_sub, int64_t hyst,
    int64_t n_thr, const double *thr, const double *ev, double shift,
    int64_t *ist, double *fst,
    int64_t nt, const double *r, const double *d_in, const double *d_out,
    const double *n_ref, const double *n_fb, double x_bound, double u_bound,
    double *x_out, double *u_out, double *ua_out, double *v_out, double *f_out,
    int64_t *status_k)
{
    const int64_t n = M - 1;
    double z[M] = {0}, q[M];
    double xi[4] = {0, 0, 0, 0}, xn[4];
    double uprev = 0.0, w;
    double hout = 0.0, hlo = 0.0, hhi = 0.0, hup = 0.0, hdn = 0.0;
    if (m != M)
        return -1;
    w = hyst ? -(shift + inverse_identity_plus(ist, fst, thr, ev, n_thr, 0.0 - shift)) : 0.0;
    if (hyst)
        registers(ist, fst, thr, ev, n_thr, &hout, &hlo, &hhi, &hup, &hdn);
    *status_k = -1;
    for (int64_t k = 0; k < nt; k++) {
        double x = xi[2];
        x_out[k] = x;
        v_out[k] = x - w;
        if (!(fabs(x) <= x_bound)) {
            *status_k = k;
            return 1;
        }
        double ym = x + d_out[k] + n_fb[k];
        double rk = r[k] + n_ref[k];
        for (int64_t a = 0; a < M; a++) {
            double acc = Gamma[a] * uprev;
            for (int64_t c = 0; c < M; c++)
                acc += Phi[a * M + c] * z[c];
            q[a] = acc;
        }
        double innov = ym;
        for (int64_t a = 0; a < M; a++)
            innov -= H[a] * q[a];
        for (int64_t a = 0; a < M; a++)
            z[a] = q[a] + Lc[a] * innov;
        double u0 = p_meas ? K[0] * (rk - ym) : K[0] * (rk - z[0]);
        for (int64_t a = 1; a < n; a++)
            u0 -= K[a] * z[a];
        double u = (u0 - z[n]) / b0;
        if (!isfinite(z[n]) || !isfinite(z[0])) {
            *status_k = k;
            return 3;
        }
        if (!(fabs(u) <= u_bound)) {
            u_out[k] = u;
            *status_k = k;
            return 2;
        }
        double ua = u > u_max ? u_max : (u < -u_max ? -u_max : u);
        uprev = ua;
        u_out[k] = u;
        ua_out[k] = ua;
        f_out[k] = z[n];
        double u_in = ua + d_in[k];
        for (int64_t s = 0; s < n_sub; s++) {
            for (int a = 0; a < 4; a++) {
                double acc = Bd[a * 2] * u_in + Bd[a * 2 + 1] * w;
                for (int c = 0; c < 4; c++)
                    acc += Ad[a * 4 + c] * xi[c];
                xn[a] = acc;
            }
            for (int a = 0; a < 4; a++)
                xi[a] = xn[a];
            if (hyst) {
                /* the solve's result without the call while x - c stays on the level or
                 * inside the jump at one of its bounds (the same comparisons) */
                double xs = xi[2] - shift;
                double vs = xs - hout;
                if (vs >= hlo && vs < hhi) {
                } else if (vs >= hhi && xs - hup < hhi) {
                    vs = hhi;
                } else if (vs < hlo && xs - hdn >= hlo) {
                    vs = hlo;
                } else {
                    vs = inverse_identity_plus(ist, fst, thr, ev, n_thr, xs);
                    registers(ist, fst, thr, ev, n_thr, &hout, &hlo, &hhi, &hup, &hdn);
                }
                w = xi[2] - (shift + vs);
            } else {
                w = 0.0;
            }
        }
    }
    return 0;
}
