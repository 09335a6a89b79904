/* This core's bounds, for the roofline table of docs/benchmarks.md
 * (scripts/roofline.sh compiles and runs it):
 *   - the double-precision FMA peak with 256-bit (ymm) vectors, and with
 *     512-bit (zmm) ones where the CPU has AVX-512: twelve independent FMA
 *     chains per width;
 *   - the square-root throughput (ymm vsqrtpd, twelve independent chains):
 *     the one operation a variogram pair's distance cannot avoid;
 *   - the read bandwidth from memory (a 256 MB array) and from L2 (256 KB),
 *     one core.
 * Each rate is the best of several runs (see best_of).
 *   gcc -O3 -march=native -funroll-all-loops scripts/fma_peak.c -o /tmp/fma && /tmp/fma
 * Prints "name value" lines (doubles per ns; GB/s). Optional tooling, not
 * part of the build. */
#include <immintrin.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
static double now(){struct timespec t;clock_gettime(CLOCK_MONOTONIC,&t);return t.tv_sec+t.tv_nsec*1e-9;}
static double sink;
/* Twelve named accumulators, every one in the asm barrier: with an array
 * and only some of it in the barrier, gcc -march=znver1 kept the array on
 * the stack and measured a store-reload chain (3.7 instead of 8-9 double
 * FMA per ns on a Zen 1 VM, where the prediction kernel itself ran at 7). */
#define CHAINS12(T, F) \
  T b0=F(0.1),b1=b0,b2=b0,b3=b0,b4=b0,b5=b0,b6=b0,b7=b0,b8=b0,b9=b0,b10=b0,b11=b0;
#define BARRIER12(C) \
  __asm__ volatile("" : "+" C(b0),"+" C(b1),"+" C(b2),"+" C(b3),"+" C(b4),"+" C(b5), \
                   "+" C(b6),"+" C(b7),"+" C(b8),"+" C(b9),"+" C(b10),"+" C(b11))
#define STEP12(OP) \
  b0=OP(b0);b1=OP(b1);b2=OP(b2);b3=OP(b3);b4=OP(b4);b5=OP(b5); \
  b6=OP(b6);b7=OP(b7);b8=OP(b8);b9=OP(b9);b10=OP(b10);b11=OP(b11)
#define SUM12(ADD) ADD(ADD(ADD(ADD(b0,b1),ADD(b2,b3)),ADD(ADD(b4,b5),ADD(b6,b7))),ADD(ADD(b8,b9),ADD(b10,b11)))
static double ymm_fma(long N){
  CHAINS12(__m256d, _mm256_set1_pd)
  __m256d x=_mm256_set1_pd(0.999999),y=_mm256_set1_pd(1e-9);
#define YFMA(v) _mm256_fmadd_pd(v,x,y)
  double t=now();
  for(long n=0;n<N/12;n++){ STEP12(YFMA); BARRIER12("x"); }
  t=now()-t; sink+=SUM12(_mm256_add_pd)[0];
  return 4.0*N/t/1e9;
}
#ifdef __AVX512F__
static double zmm_fma(long N){
  CHAINS12(__m512d, _mm512_set1_pd)
  __m512d x=_mm512_set1_pd(0.999999),y=_mm512_set1_pd(1e-9);
#define ZFMA(v) _mm512_fmadd_pd(v,x,y)
  double t=now();
  for(long n=0;n<N/12;n++){ STEP12(ZFMA); BARRIER12("v"); }
  t=now()-t; sink+=SUM12(_mm512_add_pd)[0];
  return 8.0*N/t/1e9;
}
#endif
static double ymm_sqrt(long N){
  CHAINS12(__m256d, 2.0 + _mm256_set1_pd)
  double t=now();
  for(long n=0;n<N/12;n++){ STEP12(_mm256_sqrt_pd); BARRIER12("x"); }
  t=now()-t; sink+=SUM12(_mm256_add_pd)[0];
  return 4.0*N/t/1e9;
}
static double read_bw(size_t bytes, int reps){
  size_t n=bytes/8; double *a=aligned_alloc(64,n*8); for(size_t i=0;i<n;i++) a[i]=1.0;
  __m256d acc[4]; double best=0;
  for(int r=0;r<reps;r++){
    for(int k=0;k<4;k++) acc[k]=_mm256_setzero_pd();
    double t=now();
    for(size_t i=0;i+16<=n;i+=16){ for(int k=0;k<4;k++) acc[k]=_mm256_add_pd(acc[k],_mm256_load_pd(a+i+4*k)); }
    t=now()-t; for(int k=0;k<4;k++) sink+=acc[k][0];
    double g=bytes/t/1e9; if(g>best) best=g;
  }
  free(a); return best;
}
/* A peak is the best of several short runs: on a shared VM one long run
 * measures the neighbours too (one 93 ms run read 3.6-9.3 double FMA per
 * ns within minutes on a Zen 1 VM). */
static double best_of(double (*f)(long), long N){
  double b=0; for(int r=0;r<7;r++){ double v=f(N); if(v>b) b=v; } return b;
}
int main(){
  long N=40000000;
  printf("ymm_fma_per_ns %.2f\n", best_of(ymm_fma, N));
#ifdef __AVX512F__
  printf("zmm_fma_per_ns %.2f\n", best_of(zmm_fma, N));
#endif
  printf("ymm_sqrt_per_ns %.3f\n", best_of(ymm_sqrt, N/8));
  printf("mem_read_gb_s %.1f\n", read_bw((size_t)256<<20, 5));
  printf("l2_read_gb_s %.1f\n", read_bw((size_t)256<<10, 2000));
  fprintf(stderr, "(%g)\n", sink);
  return 0;
}
