"""The C source of the compiled closed-loop walk (:mod:`deltarod.models.compiled_loop`): the per-sample walk of
:class:`deltarod.models.closed_loop.Follower` — second-order prediction, Newton on the closures with the actuated
joints held, velocity map, accelerations, the same checks — on the tree arrays of
:mod:`deltarod.models.batched_kinematics`, one sample after another at the speed of compiled code."""

SOURCE = r"""
#include <math.h>
#include <string.h>

enum { K_WORLD = 0, K_R = 1, K_P = 2, K_S = 3, K_F = 4 };

typedef struct {
    int nq, nv, ns, npts, nc, npairs, nact, npas, k;
    const int *kind, *parent, *iq, *iv;
    const double *D, *axis;          /* D: ns x 3 x 16 (D0, D1, D2 row-major 4x4); axis: ns x 3 */
    const int *pt_slot;
    const double *pt_p;              /* npts x 3 */
    const int *pair_pt, *pair_col;   /* npairs */
    const int *act_v, *act_q, *pas_v, *rows;
} tree_t;

static void mat4(const double *a, const double *b, double *c) {
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < 4; j++) {
            double s = 0.0;
            for (int m = 0; m < 4; m++) s += a[4 * i + m] * b[4 * m + j];
            c[4 * i + j] = s;
        }
}

static void cross3(const double *a, const double *b, double *c) {
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
}

static void quat_mat(const double *q, double *R) { /* (x, y, z, w) -> row-major 3x3 */
    double x = q[0], y = q[1], z = q[2], w = q[3];
    R[0] = 1 - 2 * (y * y + z * z); R[1] = 2 * (x * y - z * w); R[2] = 2 * (x * z + y * w);
    R[3] = 2 * (x * y + z * w); R[4] = 1 - 2 * (x * x + z * z); R[5] = 2 * (y * z - x * w);
    R[6] = 2 * (x * z - y * w); R[7] = 2 * (y * z + x * w); R[8] = 1 - 2 * (x * x + y * y);
}

static void quat_step(double *q, const double *w) { /* q <- q (x) exp(w / 2), normalized */
    double th = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]), k, b[3], bw, a[3], aw, v[3], c[3], n;
    k = th > 1e-4 ? sin(0.5 * th) / th : 0.5 - th * th / 48.0;
    b[0] = k * w[0]; b[1] = k * w[1]; b[2] = k * w[2]; bw = cos(0.5 * th);
    a[0] = q[0]; a[1] = q[1]; a[2] = q[2]; aw = q[3];
    cross3(a, b, c);
    for (int i = 0; i < 3; i++) v[i] = aw * b[i] + bw * a[i] + c[i];
    q[3] = aw * bw - (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]);
    q[0] = v[0]; q[1] = v[1]; q[2] = v[2];
    n = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    for (int i = 0; i < 4; i++) q[i] /= n;
}

static void integrate(const tree_t *t, double *q, const double *dv) {
    for (int s = 1; s < t->ns; s++) {
        int iq = t->iq[s], iv = t->iv[s];
        switch (t->kind[s]) {
        case K_R: case K_P: q[iq] += dv[iv]; break;
        case K_S: quat_step(q + iq, dv + iv); break;
        case K_F: {
            double R[9];
            quat_mat(q + iq + 3, R);
            for (int i = 0; i < 3; i++) q[iq + i] += R[3 * i] * dv[iv] + R[3 * i + 1] * dv[iv + 1] + R[3 * i + 2] * dv[iv + 2];
            quat_step(q + iq + 3, dv + iv + 3);
        } break;
        default: break;
        }
    }
}

static double distance_pas(const tree_t *t, const double *qa, const double *qb, const int *is_pas) {
    double worst = 0.0;
    for (int s = 1; s < t->ns; s++) {
        int iq = t->iq[s], iv = t->iv[s], kd = t->kind[s];
        if (kd == K_R || kd == K_P) {
            if (is_pas[iv]) { double d = fabs(qb[iq] - qa[iq]); if (!(d <= worst)) worst = d; }
            continue;
        }
        int off = kd == K_S ? 0 : 3;
        double dot = fabs(qa[iq + off] * qb[iq + off] + qa[iq + off + 1] * qb[iq + off + 1] + qa[iq + off + 2] * qb[iq + off + 2]
                          + qa[iq + off + 3] * qb[iq + off + 3]);
        double ang = 2.0 * acos(dot < 1.0 ? dot : 1.0);
        for (int c = 0; c < 3; c++) if (is_pas[iv + off + c] && !(ang <= worst)) worst = ang;
        if (kd == K_F) {
            double R[9], d[3];
            quat_mat(qa + iq + 3, R);
            for (int i = 0; i < 3; i++) d[i] = qb[iq + i] - qa[iq + i];
            for (int c = 0; c < 3; c++) {
                double l = fabs(R[c] * d[0] + R[3 + c] * d[1] + R[6 + c] * d[2]);
                if (is_pas[iv + c] && !(l <= worst)) worst = l;
            }
        }
    }
    return worst;
}

/* kinematics at q: T (ns x 16), points x (npts x 3), residual r (3 nc), motion columns W, V0 (nv x 3), J (3 nc x nv) */
static void kinematics(const tree_t *t, const double *q, double *T, double *x, double *r, double *W, double *V0, double *J,
                       int want_J) {
    double L[16], H[16], Rq[9];
    memset(T, 0, 16 * sizeof(double));
    T[0] = T[5] = T[10] = T[15] = 1.0;
    for (int s = 1; s < t->ns; s++) {
        const double *D0 = t->D + 48 * s, *D1 = D0 + 16, *D2 = D0 + 32;
        int iq = t->iq[s];
        switch (t->kind[s]) {
        case K_R: {
            double sq = sin(q[iq]), cq = 1.0 - cos(q[iq]);
            for (int i = 0; i < 16; i++) L[i] = D0[i] + sq * D1[i] + cq * D2[i];
        } break;
        case K_P: for (int i = 0; i < 16; i++) L[i] = D0[i] + q[iq] * D1[i]; break;
        default: {
            const double *quat = q + iq + (t->kind[s] == K_F ? 3 : 0);
            quat_mat(quat, Rq);
            memset(H, 0, sizeof H);
            for (int i = 0; i < 3; i++) for (int j = 0; j < 3; j++) H[4 * i + j] = Rq[3 * i + j];
            if (t->kind[s] == K_F) { H[3] = q[iq]; H[7] = q[iq + 1]; H[11] = q[iq + 2]; }
            H[15] = 1.0;
            mat4(D0, H, L);
        }
        }
        mat4(T + 16 * t->parent[s], L, T + 16 * s);
    }
    for (int i = 0; i < t->npts; i++) {
        const double *Ts = T + 16 * t->pt_slot[i], *p = t->pt_p + 3 * i;
        for (int a = 0; a < 3; a++) x[3 * i + a] = Ts[4 * a] * p[0] + Ts[4 * a + 1] * p[1] + Ts[4 * a + 2] * p[2] + Ts[4 * a + 3];
    }
    for (int i = 0; i < 3 * t->nc; i++) r[i] = x[i] - x[3 * t->nc + i];
    if (!want_J) return;
    memset(W, 0, 3 * t->nv * sizeof(double));
    memset(V0, 0, 3 * t->nv * sizeof(double));
    for (int s = 1; s < t->ns; s++) {
        const double *Ts = T + 16 * s, *ax = t->axis + 3 * s;
        double p[3] = {Ts[3], Ts[7], Ts[11]}, u[3];
        int iv = t->iv[s], kd = t->kind[s];
        if (kd == K_R || kd == K_P) {
            for (int a = 0; a < 3; a++) u[a] = Ts[4 * a] * ax[0] + Ts[4 * a + 1] * ax[1] + Ts[4 * a + 2] * ax[2];
            if (kd == K_R) { memcpy(W + 3 * iv, u, sizeof u); cross3(p, u, V0 + 3 * iv); }
            else memcpy(V0 + 3 * iv, u, sizeof u);
            continue;
        }
        int off = kd == K_S ? 0 : 3;
        for (int c = 0; c < 3; c++) {
            double col[3] = {Ts[c], Ts[4 + c], Ts[8 + c]};
            memcpy(W + 3 * (iv + off + c), col, sizeof col);
            cross3(p, col, V0 + 3 * (iv + off + c));
            if (kd == K_F) memcpy(V0 + 3 * (iv + c), col, sizeof col);
        }
    }
    memset(J, 0, 3 * t->nc * t->nv * sizeof(double));
    for (int e = 0; e < t->npairs; e++) {
        int pt = t->pair_pt[e], c = t->pair_col[e], row = 3 * (pt % t->nc);
        double sgn = pt < t->nc ? 1.0 : -1.0, wx[3];
        cross3(W + 3 * c, x + 3 * pt, wx);
        for (int a = 0; a < 3; a++) J[(row + a) * t->nv + c] += sgn * (V0[3 * c + a] + wx[a]);
    }
}

/* LU with partial pivoting of the k x k matrix A (row-major, in place); 0 where singular */
static int lu(int k, double *A, int *piv) {
    for (int j = 0; j < k; j++) {
        int p = j;
        double best = fabs(A[j * k + j]);
        for (int i = j + 1; i < k; i++) if (fabs(A[i * k + j]) > best) { best = fabs(A[i * k + j]); p = i; }
        if (!(best > 0.0)) return 0;
        piv[j] = p;
        if (p != j) for (int m = 0; m < k; m++) { double tmp = A[j * k + m]; A[j * k + m] = A[p * k + m]; A[p * k + m] = tmp; }
        for (int i = j + 1; i < k; i++) {
            double l = A[i * k + j] /= A[j * k + j];
            for (int m = j + 1; m < k; m++) A[i * k + m] -= l * A[j * k + m];
        }
    }
    return 1;
}

static void lu_solve(int k, const double *A, const int *piv, double *b) {
    for (int j = 0; j < k; j++) { if (piv[j] != j) { double tmp = b[j]; b[j] = b[piv[j]]; b[piv[j]] = tmp; } }
    for (int i = 0; i < k; i++) for (int m = 0; m < i; m++) b[i] -= A[i * k + m] * b[m];
    for (int i = k - 1; i >= 0; i--) { for (int m = i + 1; m < k; m++) b[i] -= A[i * k + m] * b[m]; b[i] /= A[i * k + i]; }
}

static void passive_block(const tree_t *t, const double *J, double *A) {
    for (int i = 0; i < t->k; i++) for (int j = 0; j < t->npas; j++) A[i * t->k + j] = J[t->rows[i] * t->nv + t->pas_v[j]];
}

/* velocities, accelerations and the velocity map at a converged q (its kinematics in T, x, W, V0, J); 0 on a failed check */
static int complete(const tree_t *t, const double *J, const double *x, const double *W, const double *V0,
                    const double *va, const double *aa, double *G, double *v, double *a, double *A, int *piv, double *work) {
    int k = t->k, nv = t->nv, n = t->nact, nc3 = 3 * t->nc;
    double *b = work, *w = b + (k > nc3 ? k : nc3), *v0 = w + 3 * t->ns, *al = v0 + 3 * t->ns,
           *a0 = al + 3 * t->ns, *acc = a0 + 3 * t->ns, *drift = acc + 3 * t->npts;
    passive_block(t, J, A);
    if (!lu(k, A, piv)) return 0;
    memset(G, 0, nv * n * sizeof(double));
    for (int j = 0; j < n; j++) {
        G[t->act_v[j] * n + j] = 1.0;
        for (int i = 0; i < k; i++) b[i] = -J[t->rows[i] * nv + t->act_v[j]];
        lu_solve(k, A, piv, b);
        for (int i = 0; i < k; i++) G[t->pas_v[i] * n + j] = b[i];
    }
    double scale = 1.0, miss = 0.0;
    for (int i = 0; i < nc3 * nv; i++) if (fabs(J[i]) > scale) scale = fabs(J[i]);
    for (int i = 0; i < nc3; i++)
        for (int j = 0; j < n; j++) {
            double s = 0.0;
            for (int c = 0; c < nv; c++) s += J[i * nv + c] * G[c * n + j];
            if (!(fabs(s) <= miss)) miss = fabs(s);
        }
    if (!(miss <= 1e-7 * scale)) return 0;
    for (int c = 0; c < nv; c++) { double s = 0.0; for (int j = 0; j < n; j++) s += G[c * n + j] * va[j]; v[c] = s; a[c] = 0.0; }
    for (int j = 0; j < n; j++) a[t->act_v[j]] = aa[j];
    memset(w, 0, 3 * sizeof(double));
    memset(v0, 0, 3 * sizeof(double));
    memset(al, 0, 3 * sizeof(double));
    memset(a0, 0, 3 * sizeof(double));
    for (int s = 1; s < t->ns; s++) {
        int p = t->parent[s], iv = t->iv[s], kd = t->kind[s], ncol = kd == K_S ? 3 : (kd == K_F ? 6 : 1);
        double *ws = w + 3 * s, *vs = v0 + 3 * s, *als = al + 3 * s, *a0s = a0 + 3 * s, tmp[3], tmp2[3];
        memcpy(ws, w + 3 * p, 3 * sizeof(double)); memcpy(vs, v0 + 3 * p, 3 * sizeof(double));
        memcpy(als, al + 3 * p, 3 * sizeof(double)); memcpy(a0s, a0 + 3 * p, 3 * sizeof(double));
        for (int c = 0; c < ncol; c++)
            for (int m = 0; m < 3; m++) { ws[m] += W[3 * (iv + c) + m] * v[iv + c]; vs[m] += V0[3 * (iv + c) + m] * v[iv + c]; }
        for (int c = 0; c < ncol; c++) {
            const double *Wc = W + 3 * (iv + c), *Vc = V0 + 3 * (iv + c);
            double vc = v[iv + c], ac = a[iv + c];
            cross3(ws, Wc, tmp);
            for (int m = 0; m < 3; m++) als[m] += Wc[m] * ac + tmp[m] * vc;
            cross3(ws, Vc, tmp); cross3(vs, Wc, tmp2);
            for (int m = 0; m < 3; m++) a0s[m] += Vc[m] * ac + (tmp[m] + tmp2[m]) * vc;
        }
    }
    for (int i = 0; i < t->npts; i++) {
        int s = t->pt_slot[i];
        const double *xi = x + 3 * i, *ws = w + 3 * s;
        double t1[3], t2[3], t3[3];
        cross3(al + 3 * s, xi, t1);
        cross3(ws, xi, t2);
        for (int m = 0; m < 3; m++) t2[m] += v0[3 * s + m];
        cross3(ws, t2, t3);
        for (int m = 0; m < 3; m++) acc[3 * i + m] = a0[3 * s + m] + t1[m] + t3[m];
    }
    double dmax = 0.0;
    for (int i = 0; i < nc3; i++) { drift[i] = acc[i] - acc[nc3 + i]; if (fabs(drift[i]) > dmax) dmax = fabs(drift[i]); }
    for (int i = 0; i < k; i++) b[i] = -drift[t->rows[i]];
    lu_solve(k, A, piv, b);
    for (int i = 0; i < k; i++) a[t->pas_v[i]] = b[i];
    miss = 0.0;
    for (int i = 0; i < nc3; i++) {
        double s = drift[i];
        for (int j = 0; j < t->npas; j++) s += J[i * nv + t->pas_v[j]] * a[t->pas_v[j]];
        if (!(fabs(s) <= miss)) miss = fabs(s);
    }
    if (!(miss <= 1e-8 * (1.0 + dmax))) return 0;
    for (int c = 0; c < nv; c++) if (!isfinite(v[c]) || !isfinite(a[c])) return 0;
    return 1;
}

/* The walk: Q (N x nq) with Q[0] the first sample's converged configuration; fills Q, V, A (N x nv), G (N x nv x n);
   returns the number of samples that passed every check (the walk stops at the first that does not). */
int dr_walk(const int *ints, const double *D, const double *axis, const double *pt_p, const int *arrays,
            int N, const double *t, const double *qa, const double *va, const double *aa,
            double branch_jump, double tol, int max_iter, double *Q, double *V, double *A, double *G, double *work) {
    tree_t tr;
    tr.nq = ints[0]; tr.nv = ints[1]; tr.ns = ints[2]; tr.npts = ints[3]; tr.nc = ints[4]; tr.npairs = ints[5];
    tr.nact = ints[6]; tr.npas = ints[7]; tr.k = ints[8];
    const int *ar = arrays;
    tr.kind = ar; ar += tr.ns; tr.parent = ar; ar += tr.ns; tr.iq = ar; ar += tr.ns; tr.iv = ar; ar += tr.ns;
    tr.pt_slot = ar; ar += tr.npts; tr.pair_pt = ar; ar += tr.npairs; tr.pair_col = ar; ar += tr.npairs;
    tr.act_v = ar; ar += tr.nact; tr.act_q = ar; ar += tr.nact; tr.pas_v = ar; ar += tr.npas; tr.rows = ar;
    tr.D = D; tr.axis = axis; tr.pt_p = pt_p;
    int nq = tr.nq, nv = tr.nv, n = tr.nact, k = tr.k, nc3 = 3 * tr.nc;
    double *T = work, *x = T + 16 * tr.ns, *r = x + 3 * tr.npts, *W = r + nc3, *V0 = W + 3 * nv, *J = V0 + 3 * nv,
           *Ab = J + nc3 * nv, *dv = Ab + k * k, *pred = dv + nv, *rest = pred + nq;
    int *is_pas = (int *)(rest + 8 * (k * k + 6 * nc3 + 12 * tr.ns + 3 * tr.npts + 64)), *piv = is_pas + nv;
    memset(is_pas, 0, nv * sizeof(int));
    for (int j = 0; j < tr.npas; j++) is_pas[tr.pas_v[j]] = 1;
    for (int s = 0; s < N; s++) {
        double *q = Q + s * nq;
        if (s > 0) {
            double h = t[s] - t[s - 1];
            for (int c = 0; c < nv; c++) dv[c] = h * V[(s - 1) * nv + c] + 0.5 * h * h * A[(s - 1) * nv + c];
            memcpy(pred, Q + (s - 1) * nq, nq * sizeof(double));
            integrate(&tr, pred, dv);
            memcpy(q, pred, nq * sizeof(double));
            for (int j = 0; j < n; j++) q[tr.act_q[j]] = qa[s * n + j];
        }
        int converged = 0;
        double bvec[512];
        if (k > 512) return s;
        if (s > 0) { /* chord steps with the previous sample's factors (its Jacobian is 1 ms away): residuals only */
            for (int it = 0; it < 12; it++) {
                kinematics(&tr, q, T, x, r, W, V0, J, 0);
                double err = 0.0;
                for (int i = 0; i < nc3; i++) if (!(fabs(r[i]) <= err)) err = fabs(r[i]);
                if (err < tol) { converged = 1; break; }
                for (int i = 0; i < k; i++) bvec[i] = r[tr.rows[i]];
                lu_solve(k, Ab, piv, bvec);
                memset(dv, 0, nv * sizeof(double));
                for (int i = 0; i < k; i++) dv[tr.pas_v[i]] = -bvec[i];
                integrate(&tr, q, dv);
            }
            if (converged) kinematics(&tr, q, T, x, r, W, V0, J, 1);
            else { /* Newton afresh from the prediction */
                memcpy(q, pred, nq * sizeof(double));
                for (int j = 0; j < n; j++) q[tr.act_q[j]] = qa[s * n + j];
            }
        }
        for (int it = 0; !converged && it <= max_iter; it++) {
            kinematics(&tr, q, T, x, r, W, V0, J, 1);
            double err = 0.0;
            for (int i = 0; i < nc3; i++) if (!(fabs(r[i]) <= err)) err = fabs(r[i]);
            if (err < tol) { converged = 1; break; }
            if (it == max_iter) break;
            passive_block(&tr, J, Ab);
            if (!lu(k, Ab, piv)) break;
            for (int i = 0; i < k; i++) bvec[i] = r[tr.rows[i]];
            lu_solve(k, Ab, piv, bvec);
            memset(dv, 0, nv * sizeof(double));
            for (int i = 0; i < k; i++) dv[tr.pas_v[i]] = -bvec[i];
            integrate(&tr, q, dv);
        }
        if (!converged) return s;
        if (s > 0 && !(distance_pas(&tr, pred, q, is_pas) <= branch_jump)) return s;
        /* the factors of this sample's passive block stay in Ab, piv for the next sample's chord steps */
        if (!complete(&tr, J, x, W, V0, va + s * n, aa + s * n, G + s * nv * n, V + s * nv, A + s * nv, Ab, piv, rest)) return s;
    }
    return N;
}
"""
