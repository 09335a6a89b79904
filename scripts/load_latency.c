/* The latency of a dependent load by working-set size (docs/benchmarks.md,
 * "What a cold call fetches"): a random cyclic chain of 64-byte lines
 * through 256 KB .. 256 MB, best of five runs of 2M loads each.
 *
 *   gcc -O2 scripts/load_latency.c -o /tmp/lat && /tmp/lat
 */
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + t.tv_nsec * 1e-9;
}

int main(void) {
  for (size_t kb = 256; kb <= 262144; kb *= 4) {
    size_t n = kb * 1024 / 64;
    size_t *a = aligned_alloc(64, n * 64), *perm = malloc(n * sizeof *perm);
    if (!a || !perm) return 1;
    for (size_t i = 0; i < n; i++) perm[i] = i;
    srand(1);
    for (size_t i = n - 1; i > 0; i--) {
      size_t j = ((size_t)rand() * RAND_MAX + rand()) % (i + 1), t = perm[i];
      perm[i] = perm[j];
      perm[j] = t;
    }
    for (size_t i = 0; i < n; i++) a[perm[i] * 8] = perm[(i + 1) % n] * 8;
    size_t p = 0;
    for (size_t i = 0; i < n; i++) p = a[p];
    double best = 1e9;
    for (int r = 0; r < 5; r++) {
      size_t steps = 2000000;
      double t = now();
      for (size_t i = 0; i < steps; i++) p = a[p];
      t = (now() - t) / steps;
      if (t < best) best = t;
    }
    printf("%7zu KB: %.1f ns per dependent load (%zu)\n", kb, best * 1e9, p & 1);
    free(a);
    free(perm);
  }
  return 0;
}
