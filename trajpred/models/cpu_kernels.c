/* Fused CPU kernels, forward and backward: Mamba's two sequential parts and the dense GATv2's pair logits.
 *
 * 1. causal depthwise convolution + SiLU (MambaBlock's conv1d branch),
 *      o_t = silu(bias + sum_j w[j] x_{t-K+1+j}),   x_{<0} = 0;
 * 2. the selective scan (the S6 recurrence) with Mamba's fused input and output,
 *      delta_t = softplus(raw_t) m_t,   h_t = exp(delta_t * A) h_{t-1} + delta_t B_t u_t,
 *      y_t = (C_t h_t + D u_t) silu(z_t),   h_{-1} = 0
 *    (softplus only if asked, m the optional step mask [b, L], the gate z optional: the options of
 *    mamba_ssm's selective_scan_fn, delta_softplus and z, plus the mask).
 *
 * Layout is channel-last, as MambaBlock produces it: u, delta (raw), z, y [b, L, d];
 * B, C [b, L, N]; At = A^T [N, d]; D [d] or NULL. One batch row at a time, its
 * state [N, d] kept in L1 cache and the channel loop vectorised (exp, log1p included,
 * through glibc's vector math when built with -ffast-math -fopenmp-simd), so
 * each element is read once per step instead of once per elementwise torch
 * op. The backward recomputes the row's deltas, decays and states instead of storing
 * [b, L, N, d] between forward and backward.
 *
 * Each returns 0, or 1 if its work buffer could not be allocated.
 * Rows [row_begin, row_end) are processed; the caller runs disjoint ranges on
 * several threads. The gradients of A and D are accumulated into gAt [N, d] and gD [d],
 * which must be private to the range (the caller sums them).
 *
 * 3. the attention logits of a GATv2 on dense blocks whose edge term is rank one (the graph decoder's:
 *      offsets' projections folded into a and b, the distance weight w_ij times a column e),
 *      logit_{s,i,j,h} = sum_{c in head h} att_c leaky_relu(a_{s,i,c} + b_{s,j,c} + w_{s,i,j} e_c),
 *    on the valid pairs (both nodes real; 0 elsewhere): one pass over the pairs instead of five
 *    [S, n, n, H, C] torch ops; the backward recomputes the pre-activation.
 *
 * 4. the EKF's covariance recursion over the horizon, P_{k+1} = sym(F_k P_k F_k^T + Q_k), sym(X) =
 *    (X + X^T) / 2, from P_0 = p0 I: one call for all steps instead of five small batched ops per
 *    step; the backward runs the adjoint recursion on the saved outputs.
 *
 * Built and loaded by trajpred/models/cpu_kernels.py (ctypes; no Python API here).
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Delta's activation, as torch.nn.functional.softplus (threshold 20): inline so the channel loops vectorise. */
#define DEFINE_SOFTPLUS(T, EXP, LOG1P, SUFFIX)                                                          \
    static inline T softplus_##SUFFIX(T r) { return r > (T)20 ? r : LOG1P(EXP(r > (T)20 ? (T)0 : r)); }                  \
    static inline T sigmoid_##SUFFIX(T r) { return (T)1 / ((T)1 + EXP(-r)); }

/* delta_t = softplus(raw_t) (if softplus) times mask_t (if mask), for one step of one row, into dl [d] */
#define DELTA_STEP(T, SUFFIX)                                                                           \
    {                                                                                                  \
        const T mt = mask ? mask[i * L + t] : (T)1;                                                    \
        _Pragma("omp simd") for (long c = 0; c < d; ++c)                                               \
            dl[c] = (softplus ? softplus_##SUFFIX(rt[c]) : rt[c]) * mt;                                \
    }

#define DEFINE_SCAN(T, EXP, LOG1P, SUFFIX)                                                                     \
    int scan_forward_##SUFFIX(long row_begin, long row_end, long L, long d, long N, long softplus,    \
                               const T *u, const T *delta, const T *mask, const T *At, const T *B,     \
                               const T *C, const T *D, const T *z, T *y) {                             \
        T *h = (T *)malloc(sizeof(T) * (size_t)(N * d + 2 * d));                                     \
        if (!h) return 1;                                                                            \
        T *du = h + N * d, *dl = du + d;                                                             \
        for (long i = row_begin; i < row_end; ++i) {                                                 \
            memset(h, 0, sizeof(T) * (size_t)(N * d));                                               \
            for (long t = 0; t < L; ++t) {                                                           \
                const long o = (i * L + t) * d, on = (i * L + t) * N;                                \
                const T *ut = u + o, *rt = delta + o;                                                \
                T *yt = y + o;                                                                       \
                DELTA_STEP(T, SUFFIX)                                                                \
                _Pragma("omp simd") for (long c = 0; c < d; ++c) {                                   \
                    du[c] = dl[c] * ut[c];                                                           \
                    yt[c] = D ? D[c] * ut[c] : (T)0;                                                 \
                }                                                                                    \
                for (long n = 0; n < N; ++n) {                                                       \
                    const T bn = B[on + n], cn = C[on + n];                                          \
                    const T *an = At + n * d;                                                        \
                    T *hn = h + n * d;                                                               \
                    _Pragma("omp simd") for (long c = 0; c < d; ++c) {                               \
                        const T hv = EXP(dl[c] * an[c]) * hn[c] + bn * du[c];                        \
                        hn[c] = hv;                                                                  \
                        yt[c] += cn * hv;                                                            \
                    }                                                                                \
                }                                                                                    \
                if (z) {                                                                             \
                    const T *zt = z + o;                                                             \
                    _Pragma("omp simd") for (long c = 0; c < d; ++c) yt[c] *= zt[c] * sigmoid_##SUFFIX(zt[c]); \
                }                                                                                    \
            }                                                                                        \
        }                                                                                            \
        free(h);                                                                                     \
        return 0;                                                                                    \
    }                                                                                                \
                                                                                                     \
    int scan_backward_##SUFFIX(long row_begin, long row_end, long L, long d, long N, long softplus,   \
                                const T *u, const T *delta, const T *mask, const T *At, const T *B,    \
                                const T *C, const T *D, const T *z, const T *gy, T *gu, T *gdelta,     \
                                T *gAt, T *gB, T *gC, T *gD, T *gz) {                                  \
        /* hs, as: the row's states and decays exp(delta_t A) [L, N, d]; dls, fs: its deltas and their \
         * derivatives d delta / d raw [L, d]; gh: dLoss/dh_t [N, d]; du, ghb, ge (dLoss/d(pre-gate   \
         * y_t)), yp (pre-gate y_t), sz (sigmoid(z_t)): [d] */                                       \
        T *hs = (T *)malloc(sizeof(T) * (size_t)(2 * L * N * d + 2 * L * d + N * d + 5 * d));        \
        if (!hs) return 1;                                                                           \
        T *as = hs + L * N * d, *dls = as + L * N * d, *fs = dls + L * d, *gh = fs + L * d;          \
        T *du = gh + N * d, *ghb = du + d, *ge = ghb + d, *yp = ge + d, *sz = yp + d;                \
        for (long i = row_begin; i < row_end; ++i) {                                                 \
            for (long t = 0; t < L; ++t) { /* recompute deltas, decays and states */                 \
                const long o = (i * L + t) * d, on = (i * L + t) * N;                                \
                const T *ut = u + o, *rt = delta + o;                                                \
                T *dl = dls + t * d, *f = fs + t * d;                                                \
                const T mt = mask ? mask[i * L + t] : (T)1;                                          \
                if (softplus) {                                                                      \
                    _Pragma("omp simd") for (long c = 0; c < d; ++c) {                               \
                        const T e = EXP(rt[c] > (T)20 ? (T)0 : rt[c]); /* softplus' = sigmoid */      \
                        dl[c] = (rt[c] > (T)20 ? rt[c] : LOG1P(e)) * mt;                              \
                        f[c] = (rt[c] > (T)20 ? (T)1 : e / ((T)1 + e)) * mt;                          \
                    }                                                                                \
                } else {                                                                             \
                    _Pragma("omp simd") for (long c = 0; c < d; ++c) {                               \
                        dl[c] = rt[c] * mt;                                                          \
                        f[c] = mt;                                                                   \
                    }                                                                                \
                }                                                                                    \
                for (long n = 0; n < N; ++n) {                                                       \
                    const T bn = B[on + n];                                                          \
                    const T *an = At + n * d;                                                        \
                    T *hn = hs + (t * N + n) * d, *a = as + (t * N + n) * d;                         \
                    const T *hp = hn - N * d;                                                        \
                    if (t == 0) {                                                                    \
                        _Pragma("omp simd") for (long c = 0; c < d; ++c) hn[c] = bn * dl[c] * ut[c]; \
                    } else {                                                                         \
                        _Pragma("omp simd") for (long c = 0; c < d; ++c) {                           \
                            a[c] = EXP(dl[c] * an[c]);                                               \
                            hn[c] = a[c] * hp[c] + bn * dl[c] * ut[c];                               \
                        }                                                                            \
                    }                                                                                \
                }                                                                                    \
            }                                                                                        \
            memset(gh, 0, sizeof(T) * (size_t)(N * d));                                              \
            for (long t = L - 1; t >= 0; --t) {                                                      \
                const long o = (i * L + t) * d, on = (i * L + t) * N;                                \
                const T *ut = u + o, *gyt = gy + o, *dl = dls + t * d;                               \
                T *gut = gu + o, *gdt = gdelta + o;                                                  \
                const T *zt = z ? z + o : 0;                                                         \
                _Pragma("omp simd") for (long c = 0; c < d; ++c) {                                   \
                    du[c] = dl[c] * ut[c];                                                           \
                    ghb[c] = 0;                                                                      \
                    sz[c] = z ? sigmoid_##SUFFIX(zt[c]) : (T)1;                                      \
                    ge[c] = z ? gyt[c] * zt[c] * sz[c] : gyt[c];                                     \
                    yp[c] = D ? D[c] * ut[c] : (T)0;                                                 \
                }                                                                                    \
                for (long n = 0; n < N; ++n) {                                                       \
                    const T bn = B[on + n], cn = C[on + n];                                          \
                    const T *hn = hs + (t * N + n) * d;                                              \
                    T *ghn = gh + n * d;                                                             \
                    T gc = 0, gb = 0;                                                                \
                    _Pragma("omp simd reduction(+ : gc, gb)") for (long c = 0; c < d; ++c) {         \
                        gc += hn[c] * ge[c];                                                         \
                        yp[c] += cn * hn[c];                                                         \
                        const T g = ghn[c] + cn * ge[c];                                             \
                        ghn[c] = g;                                                                  \
                        ghb[c] += bn * g;                                                            \
                        gb += g * du[c];                                                             \
                    }                                                                                \
                    gC[on + n] = gc;                                                                 \
                    gB[on + n] = gb;                                                                 \
                }                                                                                    \
                T *gzt = z ? gz + o : 0;                                                             \
                _Pragma("omp simd") for (long c = 0; c < d; ++c) {                                   \
                    gut[c] = ghb[c] * dl[c] + (D ? ge[c] * D[c] : (T)0);                             \
                    gdt[c] = ghb[c] * ut[c];                                                         \
                    if (D) gD[c] += ge[c] * ut[c];                                                   \
                    /* silu'(z) = s (1 + z (1 - s)), s = sigmoid(z) */                               \
                    if (z) gzt[c] = gyt[c] * yp[c] * sz[c] * ((T)1 + zt[c] * ((T)1 - sz[c]));        \
                }                                                                                    \
                if (t > 0) { /* h_{-1} = 0: the first step's decay has no gradient */                \
                    for (long n = 0; n < N; ++n) {                                                   \
                        const T *an = At + n * d, *hp = hs + ((t - 1) * N + n) * d;                  \
                        const T *a = as + (t * N + n) * d;                                           \
                        T *ghn = gh + n * d, *gan = gAt + n * d;                                     \
                        _Pragma("omp simd") for (long c = 0; c < d; ++c) {                           \
                            const T gp = ghn[c] * hp[c] * a[c]; /* dLoss / d(delta_t A) */           \
                            gan[c] += gp * dl[c];                                                    \
                            gdt[c] += gp * an[c];                                                    \
                            ghn[c] *= a[c];                                                          \
                        }                                                                            \
                    }                                                                                \
                }                                                                                    \
                if (softplus || mask) { /* from dLoss/d(delta_t) to dLoss/d(raw_t) */                \
                    const T *f = fs + t * d;                                                         \
                    _Pragma("omp simd") for (long c = 0; c < d; ++c) gdt[c] *= f[c];                 \
                }                                                                                    \
            }                                                                                        \
        }                                                                                            \
        free(hs);                                                                                    \
        return 0;                                                                                    \
    }

/* Causal depthwise conv + SiLU. x, o, go, gx [b, L, d]; wT [K, d] (tap K-1 multiplies x_t); bias [d];
 * gwT [K, d] and gbias [d] accumulate (private to the range). The backward recomputes the pre-activation. */
#define DEFINE_CONV(T, EXP, SUFFIX)                                                                     \
    static inline void conv_pre_##SUFFIX(long i, long t, long L, long d, long K, const T *x,         \
                                         const T *wT, const T *bias, T *pre) {                       \
        _Pragma("omp simd") for (long c = 0; c < d; ++c) pre[c] = bias[c];                          \
        for (long j = 0; j < K; ++j) {                                                               \
            const long s = t - (K - 1) + j;                                                          \
            if (s < 0) continue;                                                                     \
            const T *xs = x + (i * L + s) * d, *wj = wT + j * d;                                     \
            _Pragma("omp simd") for (long c = 0; c < d; ++c) pre[c] += wj[c] * xs[c];                \
        }                                                                                            \
    }                                                                                                \
                                                                                                     \
    int conv_silu_forward_##SUFFIX(long row_begin, long row_end, long L, long d, long K, const T *x,  \
                                   const T *wT, const T *bias, T *o) {                               \
        for (long i = row_begin; i < row_end; ++i)                                                   \
            for (long t = 0; t < L; ++t) {                                                           \
                T *ot = o + (i * L + t) * d;                                                         \
                conv_pre_##SUFFIX(i, t, L, d, K, x, wT, bias, ot);                                   \
                _Pragma("omp simd") for (long c = 0; c < d; ++c) ot[c] = ot[c] / ((T)1 + EXP(-ot[c])); \
            }                                                                                        \
        return 0;                                                                                    \
    }                                                                                                \
                                                                                                     \
    int conv_silu_backward_##SUFFIX(long row_begin, long row_end, long L, long d, long K, const T *x, \
                                    const T *wT, const T *bias, const T *go, T *gx, T *gwT,          \
                                    T *gbias) {                                                      \
        T *gp = (T *)malloc(sizeof(T) * (size_t)(L * d)); /* dLoss / d(pre-activation), one row */   \
        if (!gp) return 1;                                                                           \
        for (long i = row_begin; i < row_end; ++i) {                                                 \
            for (long t = 0; t < L; ++t) {                                                           \
                T *g = gp + t * d;                                                                   \
                const T *got = go + (i * L + t) * d;                                                 \
                conv_pre_##SUFFIX(i, t, L, d, K, x, wT, bias, g);                                    \
                _Pragma("omp simd") for (long c = 0; c < d; ++c) {                                   \
                    const T sg = (T)1 / ((T)1 + EXP(-g[c])); /* silu' = sg (1 + p (1 - sg)) */      \
                    g[c] = got[c] * sg * ((T)1 + g[c] * ((T)1 - sg));                                \
                    gbias[c] += g[c];                                                                \
                }                                                                                    \
            }                                                                                        \
            for (long s = 0; s < L; ++s) {                                                           \
                const T *xs = x + (i * L + s) * d;                                                   \
                T *gxs = gx + (i * L + s) * d;                                                       \
                _Pragma("omp simd") for (long c = 0; c < d; ++c) gxs[c] = 0;                         \
                for (long j = 0; j < K; ++j) {                                                       \
                    const long t = s + (K - 1) - j; /* the output step that x_s reaches by tap j */  \
                    if (t >= L) continue;                                                            \
                    const T *wj = wT + j * d, *g = gp + t * d;                                       \
                    T *gwj = gwT + j * d;                                                            \
                    _Pragma("omp simd") for (long c = 0; c < d; ++c) {                               \
                        gxs[c] += wj[c] * g[c];                                                      \
                        gwj[c] += g[c] * xs[c];                                                      \
                    }                                                                                \
                }                                                                                    \
            }                                                                                        \
        }                                                                                            \
        free(gp);                                                                                    \
        return 0;                                                                                    \
    }

/* Pair logits (3. above). a, b [S, n, K], K = H x Cc head-major; w [S, n, n]; e, att [K]; valid [S, n] 0/1;
 * slope: leaky_relu's negative slope (a pointer: one calling convention for every argument of the dtype).
 * Rows are samples s. The backward's ge and gatt [K] accumulate (private to the range). */
#define DEFINE_PAIR(T, SUFFIX)                                                                          \
    int pair_logits_forward_##SUFFIX(long s_begin, long s_end, long n, long H, long Cc, const T *a,   \
                                     const T *b, const T *w, const T *e, const T *att, const T *valid, \
                                     const T *slope_p, T *logits) {                                    \
        const long K = H * Cc;                                                                       \
        const T slope = *slope_p;                                                                    \
        T *act = (T *)malloc(sizeof(T) * (size_t)K);                                                 \
        if (!act) return 1;                                                                          \
        for (long s = s_begin; s < s_end; ++s)                                                       \
            for (long i = 0; i < n; ++i) {                                                           \
                const T *ai = a + (s * n + i) * K;                                                   \
                for (long j = 0; j < n; ++j) {                                                       \
                    T *lg = logits + ((s * n + i) * n + j) * H;                                      \
                    if (valid[s * n + i] == 0 || valid[s * n + j] == 0) {                            \
                        for (long h = 0; h < H; ++h) lg[h] = 0;                                      \
                        continue;                                                                    \
                    }                                                                                \
                    const T *bj = b + (s * n + j) * K, wij = w[(s * n + i) * n + j];                 \
                    _Pragma("omp simd") for (long k = 0; k < K; ++k) {                               \
                        const T v = ai[k] + bj[k] + wij * e[k];                                      \
                        act[k] = att[k] * (v > 0 ? v : slope * v);                                   \
                    }                                                                                \
                    for (long h = 0; h < H; ++h) {                                                   \
                        T acc = 0;                                                                   \
                        _Pragma("omp simd reduction(+ : acc)") for (long c = 0; c < Cc; ++c) acc += act[h * Cc + c]; \
                        lg[h] = acc;                                                                 \
                    }                                                                                \
                }                                                                                    \
            }                                                                                        \
        free(act);                                                                                   \
        return 0;                                                                                    \
    }                                                                                                \
                                                                                                     \
    int pair_logits_backward_##SUFFIX(long s_begin, long s_end, long n, long H, long Cc, const T *a,  \
                                      const T *b, const T *w, const T *e, const T *att,              \
                                      const T *valid, const T *slope_p, const T *glogits, T *ga,     \
                                      T *gb, T *gw, T *ge, T *gatt) {                                \
        const long K = H * Cc;                                                                       \
        const T slope = *slope_p;                                                                    \
        T *gl = (T *)malloc(sizeof(T) * (size_t)K); /* the pair's logit gradient, per channel */      \
        if (!gl) return 1;                                                                           \
        for (long s = s_begin; s < s_end; ++s) {                                                     \
            memset(ga + s * n * K, 0, sizeof(T) * (size_t)(n * K));                                  \
            memset(gb + s * n * K, 0, sizeof(T) * (size_t)(n * K));                                  \
            for (long i = 0; i < n; ++i) {                                                           \
                const T *ai = a + (s * n + i) * K;                                                   \
                T *gai = ga + (s * n + i) * K;                                                       \
                for (long j = 0; j < n; ++j) {                                                       \
                    T *gwij = gw + (s * n + i) * n + j;                                              \
                    if (valid[s * n + i] == 0 || valid[s * n + j] == 0) {                            \
                        *gwij = 0;                                                                   \
                        continue;                                                                    \
                    }                                                                                \
                    const T *bj = b + (s * n + j) * K, wij = w[(s * n + i) * n + j];                 \
                    const T *g = glogits + ((s * n + i) * n + j) * H;                                \
                    T *gbj = gb + (s * n + j) * K;                                                   \
                    for (long h = 0; h < H; ++h)                                                     \
                        for (long c = 0; c < Cc; ++c) gl[h * Cc + c] = g[h];                         \
                    T acc = 0;                                                                       \
                    _Pragma("omp simd reduction(+ : acc)") for (long k = 0; k < K; ++k) {            \
                        const T v = ai[k] + bj[k] + wij * e[k];                                      \
                        const T dact = v > 0 ? (T)1 : slope; /* leaky_relu' */                       \
                        const T gv = gl[k] * att[k] * dact;                                          \
                        gatt[k] += gl[k] * v * dact;                                                 \
                        gai[k] += gv;                                                                \
                        gbj[k] += gv;                                                                \
                        ge[k] += gv * wij;                                                           \
                        acc += gv * e[k];                                                            \
                    }                                                                                \
                    *gwij = acc;                                                                     \
                }                                                                                    \
            }                                                                                        \
        }                                                                                            \
        free(gl);                                                                                    \
        return 0;                                                                                    \
    }

/* Covariance recursion (4. above). F, Q, P [A, T, n, n] row-major; p0 a pointer (one calling convention);
 * rows are agents. The backward: G = dLoss/dP [A, T, n, n]; gF, gQ [A, T, n, n]. With H = sym(Lambda_{k+1})
 * (the adjoint of P_{k+1}, symmetrised as the forward's sym is): gQ_k = H, gF_k = 2 H F_k P_k,
 * Lambda_k = G_k + F_k^T H F_k. */
#define DEFINE_COV(T, SUFFIX)                                                                           \
    static inline void mm_##SUFFIX(long n, const T *X, const T *Y, int ty, T *out) { /* X Y or X Y^T */ \
        for (long r = 0; r < n; ++r)                                                                 \
            for (long c = 0; c < n; ++c) {                                                           \
                T acc = 0;                                                                           \
                for (long m = 0; m < n; ++m) acc += X[r * n + m] * (ty ? Y[c * n + m] : Y[m * n + c]); \
                out[r * n + c] = acc;                                                                \
            }                                                                                        \
    }                                                                                                \
                                                                                                     \
    int covariance_forward_##SUFFIX(long a_begin, long a_end, long Tn, long n,                     \
                                    const T *F, const T *Q, const T *p0_p, T *P) {                   \
        const long nn = n * n;                                                                       \
        T *w = (T *)malloc(sizeof(T) * (size_t)(3 * nn)); /* P_k, F P_k, F P_k F^T */                 \
        if (!w) return 1;                                                                            \
        T *Pk = w, *FP = w + nn, *X = w + 2 * nn;                                                    \
        for (long a = a_begin; a < a_end; ++a) {                                                     \
            for (long e = 0; e < nn; ++e) Pk[e] = (e / n == e % n) ? *p0_p : (T)0;                   \
            for (long k = 0; k < Tn; ++k) {                                                          \
                const long o = (a * Tn + k) * nn;                                                    \
                mm_##SUFFIX(n, F + o, Pk, 0, FP);                                                    \
                mm_##SUFFIX(n, FP, F + o, 1, X);                                                     \
                for (long r = 0; r < n; ++r)                                                         \
                    for (long c = 0; c < n; ++c)                                                     \
                        P[o + r * n + c] = (T)0.5 * (X[r * n + c] + X[c * n + r]) +                  \
                                           (T)0.5 * (Q[o + r * n + c] + Q[o + c * n + r]);           \
                memcpy(Pk, P + o, sizeof(T) * (size_t)nn);                                           \
            }                                                                                        \
        }                                                                                            \
        free(w);                                                                                     \
        return 0;                                                                                    \
    }                                                                                                \
                                                                                                     \
    int covariance_backward_##SUFFIX(long a_begin, long a_end, long Tn, long n,                    \
                                     const T *F, const T *P, const T *p0_p, const T *G, T *gF,       \
                                     T *gQ) {                                                        \
        const long nn = n * n;                                                                       \
        T *w = (T *)malloc(sizeof(T) * (size_t)(5 * nn));                                            \
        if (!w) return 1;                                                                            \
        T *lam = w, *H = w + nn, *HF = w + 2 * nn, *P0 = w + 3 * nn, *tmp = w + 4 * nn;              \
        for (long e = 0; e < nn; ++e) P0[e] = (e / n == e % n) ? *p0_p : (T)0;                       \
        for (long a = a_begin; a < a_end; ++a) {                                                     \
            memset(lam, 0, sizeof(T) * (size_t)nn);                                                  \
            for (long k = Tn - 1; k >= 0; --k) {                                                     \
                const long o = (a * Tn + k) * nn;                                                    \
                const T *Fk = F + o, *Pk = k ? P + o - nn : P0; /* P_k: the output of step k - 1 */    \
                for (long e = 0; e < nn; ++e) lam[e] += G[o + e];                                    \
                for (long r = 0; r < n; ++r)                                                         \
                    for (long c = 0; c < n; ++c) H[r * n + c] = (T)0.5 * (lam[r * n + c] + lam[c * n + r]); \
                for (long r = 0; r < n; ++r) /* sym() of Q too: gQ = sym(H) = H */                   \
                    for (long c = 0; c < n; ++c) gQ[o + r * n + c] = H[r * n + c];                   \
                mm_##SUFFIX(n, H, Fk, 0, HF);                                                        \
                mm_##SUFFIX(n, HF, Pk, 0, tmp); /* H F P (P symmetric) */                            \
                for (long e = 0; e < nn; ++e) gF[o + e] = (T)2 * tmp[e];                             \
                /* lam_k = F^T H F, the gradient reaching P_k */                                     \
                for (long r = 0; r < n; ++r)                                                         \
                    for (long c = 0; c < n; ++c) {                                                   \
                        T acc = 0;                                                                   \
                        for (long m = 0; m < n; ++m) acc += Fk[m * n + r] * HF[m * n + c];           \
                        lam[r * n + c] = acc;                                                        \
                    }                                                                                \
            }                                                                                        \
        }                                                                                            \
        free(w);                                                                                     \
        return 0;                                                                                    \
    }

DEFINE_SOFTPLUS(float, expf, log1pf, f32)
DEFINE_SOFTPLUS(double, exp, log1p, f64)
DEFINE_SCAN(float, expf, log1pf, f32)
DEFINE_SCAN(double, exp, log1p, f64)
DEFINE_CONV(float, expf, f32)
DEFINE_CONV(double, exp, f64)
DEFINE_PAIR(float, f32)
DEFINE_PAIR(double, f64)
DEFINE_COV(float, f32)
DEFINE_COV(double, f64)
