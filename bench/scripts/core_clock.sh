#!/usr/bin/env bash
# The core clock in GHz, for converting the phase profile's time-stamp-counter ticks into core
# cycles (docs/performance.md): times a chain of dependent 64-bit multiplications
# (3 cycles each on recent x86 cores), three runs. Needs a C compiler (build-essential).
set -euo pipefail
d=$(mktemp -d)
trap 'rm -rf "$d"' EXIT
cat > "$d/clock.c" <<'C'
#include <stdio.h>
#include <time.h>
int main(void) {
    struct timespec a, b;
    long n = 1000000000L, x = 3;
    clock_gettime(CLOCK_MONOTONIC, &a);
    __asm__ volatile("1: imul %0,%0\n imul %0,%0\n sub $2,%1\n jnz 1b" : "+r"(x), "+r"(n));
    clock_gettime(CLOCK_MONOTONIC, &b);
    double t = (b.tv_sec - a.tv_sec) + (b.tv_nsec - a.tv_nsec) * 1e-9;
    printf("%.3f GHz (10^9 dependent multiplications of 3 cycles in %.3f s)\n", 3e9 / t / 1e9, t);
    return 0;
}
C
cc -O2 "$d/clock.c" -o "$d/clock"
for _ in 1 2 3; do "$d/clock"; done
grep -m1 "MHz" /proc/cpuinfo | sed 's/^/time-stamp counter (nominal): /' || true
