/* This core's double-precision FMA peak, 512-bit (zmm) and 256-bit (ymm):
 * twelve independent FMA chains per width. The bound on kriging speed in
 * docs/benchmarks.md rests on it.
 *   gcc -O3 -funroll-all-loops -mavx512f -mfma scripts/fma_peak.c -o /tmp/fma && /tmp/fma
 * (needs an AVX-512 CPU; optional tooling, not part of the build). */
#include <immintrin.h>
#include <stdio.h>
#include <time.h>
static double now(){struct timespec t;clock_gettime(CLOCK_MONOTONIC,&t);return t.tv_sec+t.tv_nsec*1e-9;}
int main(){
  long N=200000000;
  __m512d a[12]; __m256d b[12];
  for(int i=0;i<12;i++){a[i]=_mm512_set1_pd(i*0.001);b[i]=_mm256_set1_pd(i*0.001);}
  __m512d x=_mm512_set1_pd(0.999999),y=_mm512_set1_pd(1e-9);
  __m256d x2=_mm256_set1_pd(0.999999),y2=_mm256_set1_pd(1e-9);
  double t=now();
  for(long n=0;n<N/12;n++){ for(int i=0;i<12;i++) a[i]=_mm512_fmadd_pd(a[i],x,y); __asm__ volatile("" : "+v"(a[0]),"+v"(a[5]),"+v"(a[11]));}
  double t1=now()-t; double s=0; for(int i=0;i<12;i++) s+=a[i][0];
  t=now();
  for(long n=0;n<N/12;n++){ for(int i=0;i<12;i++) b[i]=_mm256_fmadd_pd(b[i],x2,y2); __asm__ volatile("" : "+v"(b[0]),"+v"(b[5]),"+v"(b[11]));}
  double t2=now()-t; for(int i=0;i<12;i++) s+=b[i][0];
  printf("zmm: %.2f G vec-FMA/s = %.1f dFMA/ns; ymm: %.2f G vec-FMA/s = %.1f dFMA/ns (%g)\n", N/t1/1e9, 8*N/t1/1e9, N/t2/1e9, 4*N/t2/1e9, s);
}
