/* The cost of an OpenMP parallel region that runs on one thread (benchmarks/README,
 * "Parallel regions that run on one thread").  Build and run:
 *
 *     gcc -std=c99 -O2 -fopenmp benchmarks/inactive_region.c -o /tmp/inactive_region
 *     /tmp/inactive_region
 *
 * It times 1e6 regions whose if clause is false (libgomp still builds a team of one and
 * ends it with a futex system call) against the same ten-element loop without OpenMP. */
#include <omp.h>
#include <stdio.h>

int main(void)
{
    const long reps = 1000000;
    const int n = 10;
    double s = 0.0;
    double t0 = omp_get_wtime();
    for (long k = 0; k < reps; k++) {
#pragma omp parallel for if (n > 100) num_threads(1) reduction(+ : s)
        for (int i = 0; i < n; i++)
            s += (double)i * (double)k;
    }
    double t1 = omp_get_wtime();
    for (long k = 0; k < reps; k++) {
        for (int i = 0; i < n; i++)
            s += (double)i * (double)k;
        __asm__ volatile("" : : "g"(s)); /* keep the loop */
    }
    double t2 = omp_get_wtime();
    printf("region on one thread: %.3f us; the plain loop: %.3f us (checksum %g)\n",
           (t1 - t0) / (double)reps * 1e6, (t2 - t1) / (double)reps * 1e6, s);
    return 0;
}
