/* The prediction kernel's inner loop shapes, everything in L1: how many
 * independent FMA chains a loop needs to reach this core's FMA peak.
 * Each mode runs K = 64 solved rows per pass, 2,000,000 passes, best of 5,
 * and prints double FMAs per ns (compare scripts/fma_peak.c's figure):
 *   0: two rows of four vectors, the factor's entries broadcast from memory
 *      (8 accumulators: the kernel before 2026-12-22's seventh session);
 *   1: the same with the entries stored pre-broadcast (plain vector loads);
 *   2: six rows of two vectors, broadcast (12 accumulators: `simd::group`);
 *   3: six rows of two vectors, pre-broadcast.
 * Build: gcc -O2 -mavx2 -mfma scripts/fma_shapes.c -o fma_shapes */
#include <immintrin.h>
#include <stdio.h>
#include <time.h>

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + t.tv_nsec * 1e-9;
}

#define K 64
static double L[K * 8] __attribute__((aligned(64)));
static double LB[K * 24] __attribute__((aligned(64)));
static double Y[K * 16] __attribute__((aligned(64)));

#define F(a, n, y) a = _mm256_fmadd_pd(n, y, a)

/* One mode's passes; returns seconds. Each mode its own loop (no branch
 * inside the FMA loop). */
static double run(int mode, long reps) {
  __m256d a0 = _mm256_setzero_pd(), a1 = a0, a2 = a0, a3 = a0, a4 = a0, a5 = a0, a6 = a0,
          a7 = a0, b0 = a0, b1 = a0, b2 = a0, b3 = a0;
  double s = now();
  for (long r = 0; r < reps; r++) {
    if (mode == 0) {
      for (int k = 0; k < K; k++) {
        __m256d n0 = _mm256_broadcast_sd(&L[2 * k]), n1 = _mm256_broadcast_sd(&L[2 * k + 1]);
        __m256d y0 = _mm256_load_pd(&Y[16 * k]), y1 = _mm256_load_pd(&Y[16 * k + 4]),
                y2 = _mm256_load_pd(&Y[16 * k + 8]), y3 = _mm256_load_pd(&Y[16 * k + 12]);
        F(a0, n0, y0); F(a1, n0, y1); F(a2, n0, y2); F(a3, n0, y3);
        F(a4, n1, y0); F(a5, n1, y1); F(a6, n1, y2); F(a7, n1, y3);
      }
    } else if (mode == 1) {
      for (int k = 0; k < K; k++) {
        __m256d n0 = _mm256_load_pd(&LB[8 * k]), n1 = _mm256_load_pd(&LB[8 * k + 4]);
        __m256d y0 = _mm256_load_pd(&Y[16 * k]), y1 = _mm256_load_pd(&Y[16 * k + 4]),
                y2 = _mm256_load_pd(&Y[16 * k + 8]), y3 = _mm256_load_pd(&Y[16 * k + 12]);
        F(a0, n0, y0); F(a1, n0, y1); F(a2, n0, y2); F(a3, n0, y3);
        F(a4, n1, y0); F(a5, n1, y1); F(a6, n1, y2); F(a7, n1, y3);
      }
    } else if (mode == 2) {
      for (int k = 0; k < K; k++) {
        __m256d y0 = _mm256_load_pd(&Y[16 * k]), y1 = _mm256_load_pd(&Y[16 * k + 4]), n;
        n = _mm256_broadcast_sd(&L[8 * k]); F(a0, n, y0); F(a1, n, y1);
        n = _mm256_broadcast_sd(&L[8 * k + 1]); F(a2, n, y0); F(a3, n, y1);
        n = _mm256_broadcast_sd(&L[8 * k + 2]); F(a4, n, y0); F(a5, n, y1);
        n = _mm256_broadcast_sd(&L[8 * k + 3]); F(a6, n, y0); F(a7, n, y1);
        n = _mm256_broadcast_sd(&L[8 * k + 4]); F(b0, n, y0); F(b1, n, y1);
        n = _mm256_broadcast_sd(&L[8 * k + 5]); F(b2, n, y0); F(b3, n, y1);
      }
    } else {
      for (int k = 0; k < K; k++) {
        __m256d y0 = _mm256_load_pd(&Y[16 * k]), y1 = _mm256_load_pd(&Y[16 * k + 4]), n;
        const double *p = &LB[24 * k];
        n = _mm256_load_pd(p); F(a0, n, y0); F(a1, n, y1);
        n = _mm256_load_pd(p + 4); F(a2, n, y0); F(a3, n, y1);
        n = _mm256_load_pd(p + 8); F(a4, n, y0); F(a5, n, y1);
        n = _mm256_load_pd(p + 12); F(a6, n, y0); F(a7, n, y1);
        n = _mm256_load_pd(p + 16); F(b0, n, y0); F(b1, n, y1);
        n = _mm256_load_pd(p + 20); F(b2, n, y0); F(b3, n, y1);
      }
    }
    __asm__ volatile("" : "+x"(a0), "+x"(a1), "+x"(a2), "+x"(a3), "+x"(a4), "+x"(a5));
    __asm__ volatile("" : "+x"(a6), "+x"(a7), "+x"(b0), "+x"(b1), "+x"(b2), "+x"(b3));
  }
  return now() - s;
}

int main(void) {
  for (int i = 0; i < K * 8; i++) L[i] = 1e-3 * (i % 7);
  for (int i = 0; i < K * 24; i++) LB[i] = 1e-3 * ((i / 4) % 7);
  for (int i = 0; i < K * 16; i++) Y[i] = 0.1 * (i % 5);
  const long reps = 2000000;
  for (int mode = 0; mode < 4; mode++) {
    double best = 1e9;
    for (int t = 0; t < 5; t++) {
      double e = run(mode, reps);
      if (e < best) best = e;
    }
    double fma = (double)reps * K * (mode < 2 ? 8 : 12) * 4;
    printf("mode %d: %.2f double FMA/ns\n", mode, fma / best / 1e9);
  }
  return 0;
}
