/* This core's bounds, for the roofline table of docs/benchmarks.md
 * (scripts/roofline.sh compiles and runs it):
 *   - the double-precision FMA peak with 256-bit (ymm) vectors, and with
 *     512-bit (zmm) ones where the CPU has AVX-512: twelve independent FMA
 *     chains per width;
 *   - the square-root throughput (ymm vsqrtpd, eight independent chains):
 *     the one operation a variogram pair's distance cannot avoid;
 *   - the read bandwidth from memory (a 256 MB array) and from L2 (256 KB),
 *     one core.
 *   gcc -O3 -march=native -funroll-all-loops scripts/fma_peak.c -o /tmp/fma && /tmp/fma
 * Prints "name value" lines (doubles per ns; GB/s). Optional tooling, not
 * part of the build. */
#include <immintrin.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
static double now(){struct timespec t;clock_gettime(CLOCK_MONOTONIC,&t);return t.tv_sec+t.tv_nsec*1e-9;}
static double sink;
static double ymm_fma(long N){
  __m256d b[12]; for(int i=0;i<12;i++) b[i]=_mm256_set1_pd(i*0.001);
  __m256d x=_mm256_set1_pd(0.999999),y=_mm256_set1_pd(1e-9);
  double t=now();
  for(long n=0;n<N/12;n++){ for(int i=0;i<12;i++) b[i]=_mm256_fmadd_pd(b[i],x,y); __asm__ volatile("" : "+x"(b[0]),"+x"(b[5]),"+x"(b[11]));}
  t=now()-t; for(int i=0;i<12;i++) sink+=b[i][0];
  return 4.0*N/t/1e9;
}
#ifdef __AVX512F__
static double zmm_fma(long N){
  __m512d a[12]; for(int i=0;i<12;i++) a[i]=_mm512_set1_pd(i*0.001);
  __m512d x=_mm512_set1_pd(0.999999),y=_mm512_set1_pd(1e-9);
  double t=now();
  for(long n=0;n<N/12;n++){ for(int i=0;i<12;i++) a[i]=_mm512_fmadd_pd(a[i],x,y); __asm__ volatile("" : "+v"(a[0]),"+v"(a[5]),"+v"(a[11]));}
  t=now()-t; for(int i=0;i<12;i++) sink+=a[i][0];
  return 8.0*N/t/1e9;
}
#endif
static double ymm_sqrt(long N){
  __m256d s[8]; for(int i=0;i<8;i++) s[i]=_mm256_set1_pd(2.0+i);
  double t=now();
  for(long n=0;n<N/8;n++){ for(int i=0;i<8;i++) s[i]=_mm256_sqrt_pd(s[i]); __asm__ volatile("" : "+x"(s[0]),"+x"(s[4]),"+x"(s[7]));}
  t=now()-t; for(int i=0;i<8;i++) sink+=s[i][0];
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
int main(){
  long N=200000000;
  printf("ymm_fma_per_ns %.2f\n", ymm_fma(N));
#ifdef __AVX512F__
  printf("zmm_fma_per_ns %.2f\n", zmm_fma(N));
#endif
  printf("ymm_sqrt_per_ns %.3f\n", ymm_sqrt(N/8));
  printf("mem_read_gb_s %.1f\n", read_bw((size_t)256<<20, 5));
  printf("l2_read_gb_s %.1f\n", read_bw((size_t)256<<10, 2000));
  fprintf(stderr, "(%g)\n", sink);
  return 0;
}
