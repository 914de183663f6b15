/* Which neighbour search wins at h/dr = 2 (issue 15; benchmarks/README, "Cell stencil or
 * Verlet list"): the cell stencil of the core, rebuilt every evaluation, against a
 * neighbour list with a skin (Verlet list), built once and reused while no particle has
 * moved more than half the skin.  Build and run:
 *
 *     gcc -std=c99 -O3 -march=native -fno-math-errno -fopenmp benchmarks/neighbour_list.c \
 *         -o /tmp/neighbour_list -lm
 *     OMP_NUM_THREADS=1 /tmp/neighbour_list [displacement per step in dr, default 0.05]
 *
 * The set-up is the 2D dam break of make bench: a 332 x 332 lattice (1.1e5 particles),
 * jittered by 0.1 dr, h = 2 dr, support 2h.  Both searches feed the same gather-form pair
 * body in a `#pragma omp simd` loop, in two weights:
 *   light: continuity and the pressure gradient (the yardstick's two sums);
 *   heavy: those and the Monaghan viscosity, the laminar viscosity and delta-SPH, the
 *          terms of the dam break's liquid set, with their five further per-particle loads.
 * Cell stencil (csrc/gather.h): particles sorted by cell, cells 2h/4 wide along x and
 * 2h along y, each of the three stencil rows cut to the x interval that can hold
 * neighbours; the candidates of a row are one contiguous range (contiguous loads).  Its
 * per-step cost includes the counting sort by cell and the copy of the particle fields
 * into sorted order, as the core's packing does every evaluation.
 * Verlet list: per particle the indices of the particles within 2h + skin (from the same
 * cells, built in parallel), the loop over them loads by index (gathers).  Its per-step cost is the loop plus
 * the build (sort and list) divided by the steps the list lasts: floor(skin / 2 / d) for a
 * largest displacement d per step.  The default d is that of the core's dam break at
 * a/40 at t = 0.2 s, the end of its run (benchmarks/README): the fastest particle's
 * |u| dt over dr.
 *
 * Printed: the pairs inside the support per particle, the candidates per pair of each
 * search, and the cost per particle-step of each search and body (median of 9 rounds). */
#include <math.h>
#include <omp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define NSIDE 332
#define REPS 9

typedef struct {
    long n;
    double *x, *y, *vx, *vy, *V, *p, *m, *rh, *th, *rho, *irh;
} fields;

typedef struct {
    long ncx, ncy, ncell;
    double lo, csx, csy;
    long *start, *key, *order;
} cells;

static double urand(unsigned long long *s)
{
    *s ^= *s << 13;
    *s ^= *s >> 7;
    *s ^= *s << 17;
    return (double)(*s >> 11) * (1.0 / 9007199254740992.0);
}

static double *dalloc(long n) { return calloc((size_t)n, sizeof(double)); }

static void fields_alloc(fields *f, long n)
{
    f->n = n;
    double **a[] = {&f->x, &f->y, &f->vx, &f->vy, &f->V, &f->p, &f->m, &f->rh, &f->th, &f->rho, &f->irh};
    for (size_t k = 0; k < sizeof a / sizeof a[0]; k++)
        *a[k] = dalloc(n);
}

/* the counting sort by cell and the copy of the fields into cell order (the core's pack) */
static void sort_and_pack(const fields *src, fields *dst, cells *c)
{
    const long n = src->n;
    memset(c->start, 0, sizeof(long) * (size_t)(c->ncell + 1));
    for (long i = 0; i < n; i++) {
        long cx = (long)((src->x[i] - c->lo) / c->csx), cy = (long)((src->y[i] - c->lo) / c->csy);
        c->key[i] = cy * c->ncx + cx;
        c->start[c->key[i] + 1]++;
    }
    for (long k = 0; k < c->ncell; k++)
        c->start[k + 1] += c->start[k];
    long *cur = malloc(sizeof(long) * (size_t)c->ncell);
    memcpy(cur, c->start, sizeof(long) * (size_t)c->ncell);
    for (long i = 0; i < n; i++)
        c->order[cur[c->key[i]]++] = i;
    free(cur);
#pragma omp parallel for schedule(static)
    for (long k = 0; k < n; k++) {
        const long i = c->order[k];
        dst->x[k] = src->x[i];
        dst->y[k] = src->y[i];
        dst->vx[k] = src->vx[i];
        dst->vy[k] = src->vy[i];
        dst->V[k] = src->V[i];
        dst->p[k] = src->p[i];
        dst->m[k] = src->m[i];
        dst->rh[k] = src->rh[i];
        dst->th[k] = src->th[i];
        dst->rho[k] = src->rho[i];
        dst->irh[k] = src->irh[i];
    }
}

/* the candidate ranges of the stencil of a particle at (x, y) for a radius R: three rows,
 * each cut to the cells of the x interval that can hold points within R */
static int ranges(const cells *c, double x, double y, double R, long *r0, long *r1)
{
    const long cx = (long)((x - c->lo) / c->csx), cy = (long)((y - c->lo) / c->csy);
    const long kx = (long)ceil(R / c->csx), ky = (long)ceil(R / c->csy);
    int nr = 0;
    for (long yy = cy - ky; yy <= cy + ky; yy++) {
        if (yy < 0 || yy >= c->ncy)
            continue;
        const double a = c->lo + (double)yy * c->csy, b = a + c->csy;
        const double g = y < a ? a - y : y > b ? y - b : 0.0;
        const double w2 = R * R - g * g;
        if (w2 <= 0.0)
            continue;
        const double w = sqrt(w2);
        long x0 = (long)((x - w - c->lo) / c->csx), x1 = (long)((x + w - c->lo) / c->csx);
        x0 = x0 < 0 ? 0 : x0 < cx - kx ? cx - kx : x0;
        x1 = x1 >= c->ncx ? c->ncx - 1 : x1;
        r0[nr] = c->start[yy * c->ncx + x0];
        r1[nr] = c->start[yy * c->ncx + x1 + 1];
        nr += r1[nr] > r0[nr];
    }
    return nr;
}

/* the pair body: J(j) the source index expression; sums of target i */
#define BODY(J, HEAVY)                                                              \
    {                                                                               \
        const long j_ = (J);                                                        \
        const double dx = xa - f->x[j_], dy = ya - f->y[j_];                        \
        const double r2 = dx * dx + dy * dy;                                        \
        double t = 1.0 - 0.5 * sqrt(r2) * inv_h;                                    \
        t = t > 0.0 ? t : 0.0;                                                      \
        const double F = C * t * t * t;                                             \
        const double ux = vxa - f->vx[j_], uy = vya - f->vy[j_];                    \
        const double vr = ux * dx + uy * dy;                                        \
        const double Vb = f->V[j_];                                                 \
        dr += Vb * F * vr;                                                          \
        double c = -Vb * (pa + f->p[j_]) * F * ia;                                  \
        if (HEAVY) {                                                                \
            const double vneg = vr < 0.0 ? vr : 0.0;                                \
            c += f->m[j_] * alpha * vneg / (0.5 * (rha + f->rh[j_]) * (r2 + eps)) * F; \
            const double l = Vb * 0.5 * (tha + f->th[j_]) * F * lam;                \
            lx += l * ux;                                                           \
            ly += l * uy;                                                           \
            dd += 2.0 * Vb * F * ((rhoa - f->rho[j_]) - mix * dy);                  \
        }                                                                           \
        ax += c * dx;                                                               \
        ay += c * dy;                                                               \
        cnt += t > 0.0 ? 1.0 : 0.0;                                                 \
    }

#define TARGET_STATE                                                                \
    const double xa = f->x[i], ya = f->y[i], vxa = f->vx[i], vya = f->vy[i];        \
    const double pa = f->p[i], ia = f->irh[i], rha = f->rh[i], tha = f->th[i];      \
    const double rhoa = f->rho[i];                                                  \
    double dr = 0, ax = 0, ay = 0, lx = 0, ly = 0, dd = 0, cnt = 0

#define TARGET_STORE                                                                \
    out[0][i] = dr;                                                                 \
    out[1][i] = ax + lx;                                                            \
    out[2][i] = ay + ly;                                                            \
    out[3][i] = dd;                                                                 \
    np += (long)cnt - 1

static const double C = -5.0 * 7.0 / (4.0 * 3.14159265358979323846) / 16.0; /* h = 2, dr = 1 */
static const double inv_h = 0.5, alpha = 0.01 * 2.0 * 10.0, eps = 0.04, lam = 2e-3, mix = 1e-3;

static long loop_cells(const fields *f, const cells *c, double **out, int heavy)
{
    long np = 0;
#pragma omp parallel for schedule(static) reduction(+ : np)
    for (long i = 0; i < f->n; i++) {
        TARGET_STATE;
        long r0[8], r1[8];
        const int nr = ranges(c, xa, ya, 4.0, r0, r1);
        for (int q = 0; q < nr; q++) {
            if (heavy) {
#pragma omp simd reduction(+ : dr, ax, ay, lx, ly, dd, cnt)
                for (long j = r0[q]; j < r1[q]; j++)
                    BODY(j, 1)
            } else {
#pragma omp simd reduction(+ : dr, ax, ay, lx, ly, dd, cnt)
                for (long j = r0[q]; j < r1[q]; j++)
                    BODY(j, 0)
            }
        }
        TARGET_STORE;
    }
    return np;
}

/* the Verlet list within R of every particle (CSR: off[i] .. off[i + 1] in nb), from the
 * cells, in parallel: each particle's count, their prefix sum, then each particle's
 * indices; returns the entries */
static long list_of(const fields *f, const cells *c, double R, long i, int *out)
{
    const double R2 = R * R;
    long r0[8], r1[8], k = 0;
    const int nr = ranges(c, f->x[i], f->y[i], R, r0, r1);
    for (int q = 0; q < nr; q++)
        for (long j = r0[q]; j < r1[q]; j++) {
            const double dx = f->x[i] - f->x[j], dy = f->y[i] - f->y[j];
            if (dx * dx + dy * dy < R2) {
                if (out)
                    out[k] = (int)j;
                k++;
            }
        }
    return k;
}

static long build_list(const fields *f, const cells *c, double R, long *off, int **nb, long *cap)
{
    const long n = f->n;
#pragma omp parallel for schedule(static)
    for (long i = 0; i < n; i++)
        off[i + 1] = list_of(f, c, R, i, NULL);
    off[0] = 0;
    for (long i = 0; i < n; i++)
        off[i + 1] += off[i];
    if (off[n] > *cap) {
        free(*nb);
        *nb = malloc(sizeof(int) * (size_t)off[n]);
        *cap = off[n];
    }
    int *list = *nb;
#pragma omp parallel for schedule(static)
    for (long i = 0; i < n; i++)
        (void)list_of(f, c, R, i, list + off[i]);
    return off[n];
}

static long loop_list(const fields *f, const long *off, const int *nb, double **out, int heavy)
{
    long np = 0;
#pragma omp parallel for schedule(static) reduction(+ : np)
    for (long i = 0; i < f->n; i++) {
        TARGET_STATE;
        if (heavy) {
#pragma omp simd reduction(+ : dr, ax, ay, lx, ly, dd, cnt)
            for (long k = off[i]; k < off[i + 1]; k++)
                BODY(nb[k], 1)
        } else {
#pragma omp simd reduction(+ : dr, ax, ay, lx, ly, dd, cnt)
            for (long k = off[i]; k < off[i + 1]; k++)
                BODY(nb[k], 0)
        }
        TARGET_STORE;
    }
    return np;
}

static int cmpd(const void *a, const void *b)
{
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double median(double *v, int n)
{
    qsort(v, (size_t)n, sizeof(double), cmpd);
    return v[n / 2];
}

int main(int argc, char **argv)
{
    const double d = argc > 1 ? atof(argv[1]) : 0.05; /* largest displacement a step, in dr */
    if (!(d > 0.0 && d < 1.0)) {
        fprintf(stderr, "neighbour_list: the displacement per step (in dr) must be in (0, 1), got %s\n",
                argv[1]);
        return 2;
    }
    const long n = (long)NSIDE * NSIDE;
    fields raw, f;
    fields_alloc(&raw, n);
    fields_alloc(&f, n);
    unsigned long long seed = 88172645463325252ULL;
    for (long i = 0; i < n; i++) {
        raw.x[i] = 4.0 + (double)(i % NSIDE) + 0.1 * (urand(&seed) - 0.5);
        raw.y[i] = 4.0 + (double)(i / NSIDE) + 0.1 * (urand(&seed) - 0.5);
        raw.vx[i] = urand(&seed) - 0.5;
        raw.vy[i] = urand(&seed) - 0.5;
        raw.m[i] = 1.0;
        raw.rh[i] = 1.0 + 0.01 * urand(&seed);
        raw.th[i] = 1.0;
        raw.rho[i] = raw.rh[i];
        raw.irh[i] = 1.0 / raw.rh[i];
        raw.V[i] = raw.m[i] * raw.irh[i];
        raw.p[i] = 100.0 * (raw.rh[i] - 1.0);
    }
    /* shuffle the input order, as particles are stored in the core (not in cell order) */
    for (long i = n - 1; i > 0; i--) {
        const long k = (long)(urand(&seed) * (double)(i + 1));
        double *a[] = {raw.x, raw.y, raw.vx, raw.vy, raw.m, raw.rh, raw.th, raw.rho, raw.irh, raw.V, raw.p};
        for (size_t q = 0; q < sizeof a / sizeof a[0]; q++) {
            const double t = a[q][i];
            a[q][i] = a[q][k];
            a[q][k] = t;
        }
    }
    cells c;
    c.lo = 0.0;
    c.csx = 4.0 / 4.0; /* 2h / 4 */
    c.csy = 4.0;       /* 2h */
    c.ncx = (long)((NSIDE + 8.0) / c.csx) + 1;
    c.ncy = (long)((NSIDE + 8.0) / c.csy) + 1;
    c.ncell = c.ncx * c.ncy;
    c.start = calloc((size_t)c.ncell + 1, sizeof(long));
    c.key = malloc(sizeof(long) * (size_t)n);
    c.order = malloc(sizeof(long) * (size_t)n);
    double *out[4];
    for (int k = 0; k < 4; k++)
        out[k] = dalloc(n);
    const int nt = omp_get_max_threads();
    printf("neighbour_list: %ld particles, h/dr = 2, %d thread(s), displacement %.4g dr a step\n", n, nt, d);

    /* every variant timed in each of REPS rounds (round-robin, so a drift of the machine's
     * speed falls on all alike); medians */
    const double skins[] = {0.05, 0.1, 0.2, 0.3}; /* skin / 2h */
    enum { NS = sizeof skins / sizeof skins[0] };
    long *offs[NS], caps[NS] = {0}, entries[NS] = {0};
    int *nbs[NS];
    double tsort[REPS], tcell[2][REPS], tbuild[NS][REPS], tlist[NS][2][REPS];
    long pairs = 0;
    for (int s = 0; s < NS; s++) {
        offs[s] = malloc(sizeof(long) * (size_t)(n + 1));
        nbs[s] = NULL;
    }
    for (int r = 0; r < REPS; r++) {
        double t0 = omp_get_wtime();
        sort_and_pack(&raw, &f, &c);
        tsort[r] = omp_get_wtime() - t0;
        for (int heavy = 0; heavy < 2; heavy++) {
            t0 = omp_get_wtime();
            pairs = loop_cells(&f, &c, out, heavy);
            tcell[heavy][r] = omp_get_wtime() - t0;
        }
        for (int s = 0; s < NS; s++) {
            t0 = omp_get_wtime();
            entries[s] = build_list(&f, &c, 4.0 + 4.0 * skins[s], offs[s], &nbs[s], &caps[s]);
            tbuild[s][r] = omp_get_wtime() - t0 + tsort[r]; /* a rebuild sorts too */
            for (int heavy = 0; heavy < 2; heavy++) {
                t0 = omp_get_wtime();
                (void)loop_list(&f, offs[s], nbs[s], out, heavy);
                tlist[s][heavy][r] = omp_get_wtime() - t0;
            }
        }
    }
    long cand = 0;
    for (long i = 0; i < n; i++) {
        long r0[8], r1[8];
        const int nr = ranges(&c, f.x[i], f.y[i], 4.0, r0, r1);
        for (int q = 0; q < nr; q++)
            cand += r1[q] - r0[q];
    }
    const double ns = 1e9 / (double)n;
    const double t_sort = median(tsort, REPS), tc[2] = {median(tcell[0], REPS), median(tcell[1], REPS)};
    printf("pairs inside the support: %.1f a particle (self excluded)\n", (double)pairs / (double)n);
    printf("cell stencil: %.2f candidates a pair; sort + pack %.1f ns, loop light %.1f ns, heavy %.1f ns "
           "a particle-step; a step: light %.1f ns, heavy %.1f ns\n",
           (double)cand / (double)(pairs + n), t_sort * ns, tc[0] * ns, tc[1] * ns,
           (t_sort + tc[0]) * ns, (t_sort + tc[1]) * ns);
    for (int s = 0; s < NS; s++) {
        const long steps = (long)floor(0.5 * 4.0 * skins[s] / d);
        const double tb = median(tbuild[s], REPS);
        const double tl[2] = {median(tlist[s][0], REPS), median(tlist[s][1], REPS)};
        const double am = steps > 0 ? tb / (double)steps : tb;
        printf("verlet skin %.2f x 2h: %.2f entries a pair, lasts %ld steps; build %.1f ns (%.1f a step), "
               "loop light %.1f ns, heavy %.1f ns; a step: light %.1f ns (%.2f x cells), heavy %.1f ns "
               "(%.2f x cells)\n",
               skins[s], (double)entries[s] / (double)(pairs + n), steps, tb * ns, am * ns,
               tl[0] * ns, tl[1] * ns, (am + tl[0]) * ns, (am + tl[0]) / (t_sort + tc[0]),
               (am + tl[1]) * ns, (am + tl[1]) / (t_sort + tc[1]));
    }
    double chk = 0.0;
    for (long i = 0; i < n; i++)
        chk += out[0][i] + out[1][i];
    printf("(checksum %g)\n", chk);
    return 0;
}
