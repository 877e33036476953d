// The core clock under the current load (README, "Speed": the cycles per
// sample of the kernel benches): a chain of dependent integer adds, one
// cycle each, timed in the thread's CPU time; five runs.
//
//   gcc -O2 -o /tmp/core-clock scripts/core-clock.c && /tmp/core-clock
#include <stdio.h>
#include <time.h>

int main(void) {
    for (int rep = 0; rep < 5; rep++) {
        struct timespec a, b;
        unsigned long x = 0, n = 200000000UL;
        clock_gettime(CLOCK_THREAD_CPUTIME_ID, &a);
        for (unsigned long i = 0; i < n; i++) {
            // Ten dependent adds per iteration; the loop's own counter runs
            // beside them.
            __asm__ volatile("add $1, %0\n\tadd $1, %0\n\tadd $1, %0\n\tadd $1, %0\n\t"
                             "add $1, %0\n\tadd $1, %0\n\tadd $1, %0\n\tadd $1, %0\n\t"
                             "add $1, %0\n\tadd $1, %0"
                             : "+r"(x));
        }
        clock_gettime(CLOCK_THREAD_CPUTIME_ID, &b);
        double s = (double)(b.tv_sec - a.tv_sec) + (double)(b.tv_nsec - a.tv_nsec) * 1e-9;
        printf("%.3f GHz (%lu adds)\n", 10.0 * (double)n / s / 1e9, x);
    }
    return 0;
}
