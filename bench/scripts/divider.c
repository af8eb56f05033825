/* Throughput of 256-bit square roots and divisions, and the core clock against the time-stamp
 * counter, on this processor (docs/performance.md).
 *
 *   gcc -O2 -mavx2 bench/scripts/divider.c -o /tmp/divider && /tmp/divider
 *
 * Eight independent chains per operation, so the figure is the throughput (ticks per
 * instruction), not the latency. A chain of dependent integer adds takes one cycle per add,
 * so its ticks per add are the counter's ticks per core cycle. */
#include <immintrin.h>
#include <stdio.h>
#include <x86intrin.h>

int main(void) {
    const long n = 2000000;
    __m256d x[8], acc[8];
    for (int i = 0; i < 8; i++) {
        x[i] = _mm256_setr_pd(1.2345e-7 * (i + 1), 3.3e-6 * (i + 2), 0.7123 * (i + 1), 2.2e-8 * (i + 3));
        acc[i] = _mm256_setzero_pd();
    }
    unsigned long t0 = __rdtsc();
    for (long k = 0; k < n; k++) {
        for (int i = 0; i < 8; i++) acc[i] = _mm256_add_pd(acc[i], _mm256_sqrt_pd(x[i]));
        __asm__ volatile("" ::"x"(x[0]), "x"(x[1]), "x"(x[2]), "x"(x[3]), "x"(x[4]), "x"(x[5]), "x"(x[6]), "x"(x[7]));
    }
    unsigned long t1 = __rdtsc();
    for (long k = 0; k < n; k++) {
        for (int i = 0; i < 8; i++) acc[i] = _mm256_add_pd(acc[i], _mm256_div_pd(x[(i + 1) & 7], x[i]));
        __asm__ volatile("" ::"x"(x[0]), "x"(x[1]), "x"(x[2]), "x"(x[3]), "x"(x[4]), "x"(x[5]), "x"(x[6]), "x"(x[7]));
    }
    unsigned long t2 = __rdtsc();
    long c = 0;
    const long adds = 400000000;
    for (long k = 0; k < adds; k++) __asm__ volatile("add $1, %0\n\tadd $1, %0\n\tadd $1, %0\n\tadd $1, %0" : "+r"(c));
    unsigned long t3 = __rdtsc();
    double s = 0;
    for (int i = 0; i < 8; i++) {
        double b[4];
        _mm256_storeu_pd(b, acc[i]);
        s += b[0];
    }
    printf("vsqrtpd ymm: %.2f ticks each; vdivpd ymm: %.2f ticks each; dependent add: %.3f ticks (%g, %ld)\n",
           (t1 - t0) / (8.0 * n), (t2 - t1) / (8.0 * n), (t3 - t2) / (4.0 * adds), s, c);
    return 0;
}
