/* Mamba's two sequential kernels for the CPU, forward and backward, fused:
 *
 * 1. causal depthwise convolution + SiLU (MambaBlock's conv1d branch),
 *      o_t = silu(bias + sum_j w[j] x_{t-K+1+j}),   x_{<0} = 0;
 * 2. the selective scan (the S6 recurrence),
 *      h_t = exp(delta_t * A) h_{t-1} + delta_t B_t u_t,   y_t = C_t h_t + D u_t,   h_{-1} = 0
 *
 * Layout is channel-last, as MambaBlock produces it: u, delta, y [b, L, d];
 * B, C [b, L, N]; At = A^T [N, d]; D [d] or NULL. One batch row at a time, its
 * state [N, d] kept in L1 cache and the channel loop vectorised (exp included,
 * through glibc's vector math when built with -ffast-math -fopenmp-simd), so
 * each element is read once per step instead of once per elementwise torch
 * op. The backward recomputes the row's states instead of storing [b, L, N, d]
 * between forward and backward.
 *
 * Each returns 0, or 1 if its work buffer could not be allocated.
 * Rows [row_begin, row_end) are processed; the caller runs disjoint ranges on
 * several threads. The gradient of A is accumulated into gAt [N, d], which must
 * be private to the range (the caller sums them).
 *
 * Built and loaded by trajpred/models/mamba_kernels.py (ctypes; no Python API here).
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define DEFINE_SCAN(T, EXP, SUFFIX)                                                                     \
    int scan_forward_##SUFFIX(long row_begin, long row_end, long L, long d, long N, const T *u,     \
                               const T *delta, const T *At, const T *B, const T *C, const T *D, T *y) { \
        T *h = (T *)malloc(sizeof(T) * (size_t)(N * d + d));                                         \
        if (!h) return 1;                                                                            \
        T *du = h + N * d;                                                                           \
        for (long i = row_begin; i < row_end; ++i) {                                                 \
            memset(h, 0, sizeof(T) * (size_t)(N * d));                                               \
            for (long t = 0; t < L; ++t) {                                                           \
                const long o = (i * L + t) * d, on = (i * L + t) * N;                                \
                const T *ut = u + o, *dt = delta + o;                                                \
                T *yt = y + o;                                                                       \
                _Pragma("omp simd") for (long c = 0; c < d; ++c) {                                   \
                    du[c] = dt[c] * ut[c];                                                           \
                    yt[c] = D ? D[c] * ut[c] : (T)0;                                                 \
                }                                                                                    \
                for (long n = 0; n < N; ++n) {                                                       \
                    const T bn = B[on + n], cn = C[on + n];                                          \
                    const T *an = At + n * d;                                                        \
                    T *hn = h + n * d;                                                               \
                    _Pragma("omp simd") for (long c = 0; c < d; ++c) {                               \
                        const T hv = EXP(dt[c] * an[c]) * hn[c] + bn * du[c];                        \
                        hn[c] = hv;                                                                  \
                        yt[c] += cn * hv;                                                            \
                    }                                                                                \
                }                                                                                    \
            }                                                                                        \
        }                                                                                            \
        free(h);                                                                                     \
        return 0;                                                                                    \
    }                                                                                                \
                                                                                                     \
    int scan_backward_##SUFFIX(long row_begin, long row_end, long L, long d, long N, const T *u,    \
                                const T *delta, const T *At, const T *B, const T *C, const T *D,     \
                                const T *gy, T *gu, T *gdelta, T *gAt, T *gB, T *gC) {               \
        /* hs: the row's states [L, N, d]; gh: dLoss/dh_t [N, d]; du, ghb: [d] */                    \
        T *hs = (T *)malloc(sizeof(T) * (size_t)(L * N * d + N * d + 2 * d));                        \
        if (!hs) return 1;                                                                           \
        T *gh = hs + L * N * d, *du = gh + N * d, *ghb = du + d;                                     \
        for (long i = row_begin; i < row_end; ++i) {                                                 \
            for (long t = 0; t < L; ++t) { /* recompute the states */                                \
                const long o = (i * L + t) * d, on = (i * L + t) * N;                                \
                const T *ut = u + o, *dt = delta + o;                                                \
                for (long n = 0; n < N; ++n) {                                                       \
                    const T bn = B[on + n];                                                          \
                    const T *an = At + n * d;                                                        \
                    T *hn = hs + (t * N + n) * d;                                                    \
                    const T *hp = hn - N * d;                                                        \
                    if (t == 0) {                                                                    \
                        _Pragma("omp simd") for (long c = 0; c < d; ++c) hn[c] = bn * dt[c] * ut[c]; \
                    } else {                                                                         \
                        _Pragma("omp simd") for (long c = 0; c < d; ++c)                             \
                            hn[c] = EXP(dt[c] * an[c]) * hp[c] + bn * dt[c] * ut[c];                 \
                    }                                                                                \
                }                                                                                    \
            }                                                                                        \
            memset(gh, 0, sizeof(T) * (size_t)(N * d));                                              \
            for (long t = L - 1; t >= 0; --t) {                                                      \
                const long o = (i * L + t) * d, on = (i * L + t) * N;                                \
                const T *ut = u + o, *dt = delta + o, *gyt = gy + o;                                 \
                T *gut = gu + o, *gdt = gdelta + o;                                                  \
                _Pragma("omp simd") for (long c = 0; c < d; ++c) {                                   \
                    du[c] = dt[c] * ut[c];                                                           \
                    ghb[c] = 0;                                                                      \
                }                                                                                    \
                for (long n = 0; n < N; ++n) {                                                       \
                    const T bn = B[on + n], cn = C[on + n];                                          \
                    const T *hn = hs + (t * N + n) * d;                                              \
                    T *ghn = gh + n * d;                                                             \
                    T gc = 0, gb = 0;                                                                \
                    _Pragma("omp simd reduction(+ : gc, gb)") for (long c = 0; c < d; ++c) {         \
                        gc += hn[c] * gyt[c];                                                        \
                        const T g = ghn[c] + cn * gyt[c];                                            \
                        ghn[c] = g;                                                                  \
                        ghb[c] += bn * g;                                                            \
                        gb += g * du[c];                                                             \
                    }                                                                                \
                    gC[on + n] = gc;                                                                 \
                    gB[on + n] = gb;                                                                 \
                }                                                                                    \
                _Pragma("omp simd") for (long c = 0; c < d; ++c) {                                   \
                    gut[c] = ghb[c] * dt[c] + (D ? gyt[c] * D[c] : (T)0);                            \
                    gdt[c] = ghb[c] * ut[c];                                                         \
                }                                                                                    \
                if (t == 0) continue; /* h_{-1} = 0: the first step's decay has no gradient */       \
                for (long n = 0; n < N; ++n) {                                                       \
                    const T *an = At + n * d, *hp = hs + ((t - 1) * N + n) * d;                      \
                    T *ghn = gh + n * d, *gan = gAt + n * d;                                         \
                    _Pragma("omp simd") for (long c = 0; c < d; ++c) {                               \
                        const T a = EXP(dt[c] * an[c]);                                              \
                        const T gp = ghn[c] * hp[c] * a; /* dLoss / d(delta_t A) */                  \
                        gan[c] += gp * dt[c];                                                        \
                        gdt[c] += gp * an[c];                                                        \
                        ghn[c] *= a;                                                                 \
                    }                                                                                \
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

DEFINE_SCAN(float, expf, f32)
DEFINE_SCAN(double, exp, f64)
DEFINE_CONV(float, expf, f32)
DEFINE_CONV(double, exp, f64)
