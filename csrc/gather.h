/*
 * gather.h -- the neighbour loop, written once (after SWIFT's
 * runner_doiact_functions_hydro.h): the cell stencil (sub-cells of 2h), the vectorised loop over
 * the candidates of each stencil row with the pair geometry, the pair count, and the
 * parallel wrapper over the targets.  passes.c instantiates it per interaction set
 * with the pair functions and finishers of model/.
 *
 * Two forms, one candidate loop (SV_RANGE_LOOP).  Gather form (SV_GATHER, SV_PASS):
 * each target sums over its own neighbours in cell order and writes only its own rates.
 * Symmetric form (SV_HALF_SHELL, SV_SYM_PASS): each pair of real particles once, both
 * updated (r_ba = -r_ab), in coloured strips of cell rows (below), so the geometry,
 * the kernel and the pair's shared factors are computed once per pair.  In both the
 * bits do not depend on the thread count.  The loop knows no physics; the model/
 * functions know no loop: they are pure functions of the two particles' data (r_ab,
 * u_ab, the per-particle fields).
 */
#ifndef SPHVAL_GATHER_H
#define SPHVAL_GATHER_H

#include "sv_internal.h"
#ifdef _OPENMP
#include <omp.h>
#endif

/* Each pass runs serially up to s->par_threshold targets (PAR_THRESHOLD of
 * sv_internal.h by default; sv_set_par_threshold) and counts in s->split_passes the
 * passes that ran on more than one thread. */

/* Threads of the team running the caller (1 outside a parallel region). */
SV_INLINE int sv_team_size(void)
{
#ifdef _OPENMP
    return omp_get_num_threads();
#else
    return 1;
#endif
}

/* Candidate ranges of the cell stencil around a position: every pair loop and
 * sv_neighbour_pairs use it.  Cells are 2h/ks[a] wide along axis a (config.c), so
 * the stencil is the ks[a] cells on either side of the target's cell: one contiguous
 * range per row (x fastest) and block of the pack (real entries, images),
 * (2 ks[1] + 1) (2 ks[2] + 1) rows at most per block (SV_MAX_RANGES in all).
 * Returns the number of non-empty ranges. */
/* The x extent of a stencil row that can hold neighbours (docs/model.md 2.2): a row of
 * cells (cy, cz) whose y and z extents are at distances dy, dz from the target holds
 * neighbours only within |dx| < sqrt((2h)^2 - dy^2 - dz^2) of it, so the row's range
 * is cut to the cells of that interval (none when dy^2 + dz^2 >= (2h)^2).  The margins
 * (1e-7 of a cell) keep every pair inside the support whatever the rounding of the
 * cell index; a candidate outside the support adds zero to every pair sum. */
typedef struct {
    double y, z, s2, csy, csz, eps;
    int dim;
} sv_span;

SV_INLINE sv_span span_of(const sv_sim *s, double y, double z, int dim)
{
    const double h2 = 2.0 * s->cfg.h;
    const sv_span sp = {y, z, h2 * h2, 1.0 / s->inv_cs[1], dim == 3 ? 1.0 / s->inv_cs[2] : 0.0,
                        1e-7 / s->inv_cs[0], dim};
    return sp;
}

/* distance from q to the cell extent [lo + c cs, lo + (c + 1) cs), less a margin */
SV_INLINE double cell_gap(double q, double lo, long c, double cs)
{
    const double a = lo + (double)c * cs, b = a + cs;
    const double g = q < a ? a - q : q > b ? q - b : 0.0;
    return g > 1e-7 * cs ? g - 1e-7 * cs : 0.0;
}

/* Cells x0 .. x1 (within lo0 .. hi0) of row (cy, cz) that can hold neighbours of a
 * target at x; 0 when the row holds none.  start: the pack's cell starts from the row's
 * first cell on; a row with no entry in lo0 .. hi0 needs no cut (the sparse sources:
 * dust, images, ghosts). */
SV_INLINE int row_x_range(const sv_sim *s, const sv_span *sp, const long *start, double x,
                          long cy, long cz, long lo0, long hi0, long *x0, long *x1)
{
    if (start[hi0 + 1] == start[lo0])
        return 0;
    const double gy = cell_gap(sp->y, s->cell_lo[1], cy, sp->csy);
    const double gz = sp->dim == 3 ? cell_gap(sp->z, s->cell_lo[2], cz, sp->csz) : 0.0;
    const double w2 = sp->s2 - gy * gy - gz * gz;
    if (w2 <= 0.0)
        return 0;
    const double w = sqrt(w2) + sp->eps;
    long ca[3], cb[3];
    sv_cell_of(s, x - w, s->cell_lo[1], s->cell_lo[2], ca);
    sv_cell_of(s, x + w, s->cell_lo[1], s->cell_lo[2], cb);
    *x0 = ca[0] > lo0 ? ca[0] : lo0;
    *x1 = cb[0] < hi0 ? cb[0] : hi0;
    return *x1 >= *x0;
}

SV_INLINE int stencil_ranges(const sv_sim *s, const sv_pack *pk, double x, double y,
                             double z, int dim, long *r0, long *r1)
{
    long c[3], lo[3], hi[3];
    sv_cell_of(s, x, y, z, c);
    for (int a = 0; a < 3; a++) {
        const long k = a < dim ? s->ks[a] : 0;
        lo[a] = c[a] > k ? c[a] - k : 0;
        hi[a] = c[a] + k < s->nc[a] ? c[a] + k : s->nc[a] - 1;
    }
    const sv_span sp = span_of(s, y, z, dim);
    int nr = 0;
    for (int b = 0; b < pk->nblk; b++)
        for (long cz = lo[2]; cz <= hi[2]; cz++)
            for (long cy = lo[1]; cy <= hi[1]; cy++) {
                long x0, x1;
                const long row = b * s->ncell + (cz * s->nc[1] + cy) * s->nc[0];
                if (!row_x_range(s, &sp, pk->start + row, x, cy, cz, lo[0], hi[0], &x0, &x1))
                    continue;
                r0[nr] = pk->start[row + x0];
                r1[nr] = pk->start[row + x1 + 1];
                if (r1[nr] > r0[nr])
                    nr++;
            }
    return nr;
}

/* Position and velocity of target entry IA of pack TG (z parts 0 in 2D). */
#define SV_TARGET_STATE(TG, IA, DIM)                                                \
    const double xa = (TG)->x[0][IA], ya = (TG)->x[1][IA];                          \
    const double za = (DIM) == 3 ? (TG)->x[2][IA] : 0.0;                            \
    const double vxa = (TG)->v[0][IA], vya = (TG)->v[1][IA];                        \
    const double vza = (DIM) == 3 ? (TG)->v[2][IA] : 0.0

/* Position and velocity arrays of the source pack SRC. */
#define SV_SOURCE_ARRAYS(SRC)                                                       \
    const double *restrict X = (SRC)->x[0], *restrict Y = (SRC)->x[1];              \
    const double *restrict Z = (SRC)->x[2];                                         \
    const double *restrict VX = (SRC)->v[0], *restrict VY = (SRC)->v[1];            \
    const double *restrict VZ = (SRC)->v[2]

/* The gather loop of one target (state from SV_TARGET_STATE, sources from
 * SV_SOURCE_ARRAYS): over the stencil ranges of SRC, a `#pragma omp simd` loop over
 * the candidates j with the clause RED (a string: the reductions of the pair sums,
 * "cnt" included), giving the body the pair geometry
 *   dx, dy, dz = r_aj;  r2 = |r_aj|^2;  t = max(1 - q/2, 0) (0 outside the support);
 *   ux, uy, uz = u_aj;  vr = u_aj . r_aj,
 * and counting the pairs inside the support in `cnt` (declared here, a double: an
 * integer reduction blocks vectorisation).  The self pair is a candidate (t = 1). */
#define SV_GATHER(S, SRC, DIM, RED, ...)                                            \
    double cnt = 0.0;                                                               \
    {                                                                               \
        long r0_[SV_MAX_RANGES], r1_[SV_MAX_RANGES];                                \
        const int nr_ = stencil_ranges(S, SRC, xa, ya, za, DIM, r0_, r1_);          \
        SV_RANGE_LOOP(DIM, RED, __VA_ARGS__)                                        \
    }

/* The loop over candidate ranges r0_[q] .. r1_[q] (q < nr_) of SV_GATHER and
 * SV_HALF_SHELL, with the pair geometry of SV_GATHER's comment. */
#define SV_RANGE_LOOP(DIM, RED, ...)                                                \
    for (int q_ = 0; q_ < nr_; q_++) {                                              \
        _Pragma(RED)                                                                \
        for (long j = r0_[q_]; j < r1_[q_]; j++) {                                  \
            const double dx = xa - X[j], dy = ya - Y[j];                            \
            const double dz = (DIM) == 3 ? za - Z[j] : 0.0;                         \
            const double r2 = dx * dx + dy * dy + dz * dz;                          \
            const double t = kernel_t(r2, inv_h);                                   \
            const double ux = vxa - VX[j], uy = vya - VY[j];                        \
            const double uz = (DIM) == 3 ? vza - VZ[j] : 0.0;                       \
            const double vr = ux * dx + uy * dy + uz * dz;                          \
            (void)vr;                                                               \
            __VA_ARGS__                                                             \
            cnt += t > 0.0 ? 1.0 : 0.0;                                             \
        }                                                                           \
    }

/* ---------------- the symmetric form: each pair once ----------------------------
 * Over the real entries of a pack (block 0: one contiguous range sorted by cell), the
 * pair (i, j) is visited once, from the entry earlier in pack order: the half shell
 * of entry i is the part of its stencil after i (its own row from i + 1 to the last
 * cell of the stencil, then the stencil's later rows whole).  The body updates both
 * particles: i through simd reductions, j through pack-order accumulators (a
 * contiguous range, so the stores vectorise too).
 *
 * Determinism.  Entry i writes into its own outer row (y in 2D, z in 3D) and the next
 * ks rows.  The outer rows are cut into strips of ks rows; the strips of one colour
 * (even, odd) write disjoint rows, so each colour runs its strips in parallel and the
 * colours run one after the other.  The entries of a strip run in pack order.  Which
 * thread runs a strip changes nothing: every accumulator receives its additions in
 * the same order for any thread count. */

/* Half-shell ranges of real entry IA of pack PK (block 0); returns their number. */
SV_INLINE int half_shell_ranges(const sv_sim *s, const sv_pack *pk, long ia, int dim, long *r0,
                                long *r1)
{
    long c[3];
    const double x = pk->x[0][ia], y = pk->x[1][ia], z = dim == 3 ? pk->x[2][ia] : 0.0;
    sv_cell_of(s, x, y, z, c);
    const long kx = s->ks[0], ky = s->ks[1], kz = dim == 3 ? s->ks[2] : 0;
    const long lo0 = c[0] > kx ? c[0] - kx : 0;
    const long hi0 = c[0] + kx < s->nc[0] ? c[0] + kx : s->nc[0] - 1;
    const long hi1 = c[1] + ky < s->nc[1] ? c[1] + ky : s->nc[1] - 1;
    const long hi2 = c[2] + kz < s->nc[2] ? c[2] + kz : s->nc[2] - 1;
    const sv_span sp = span_of(s, y, z, dim);
    int nr = 0;
    long x0, x1;
    const long own = (c[2] * s->nc[1] + c[1]) * s->nc[0];
    if (row_x_range(s, &sp, pk->start + own, x, c[1], c[2], c[0], hi0, &x0, &x1)) {
        r0[nr] = ia + 1; /* own row: after ia, to the last cell that can hold neighbours */
        r1[nr] = pk->start[own + x1 + 1];
        if (r1[nr] > r0[nr])
            nr++;
    }
    for (long cz = c[2]; cz <= hi2; cz++) {
        const long lo1 = cz == c[2] ? c[1] + 1 : (c[1] > ky ? c[1] - ky : 0);
        for (long cy = lo1; cy <= hi1; cy++) {
            const long row = (cz * s->nc[1] + cy) * s->nc[0];
            if (!row_x_range(s, &sp, pk->start + row, x, cy, cz, lo0, hi0, &x0, &x1))
                continue;
            r0[nr] = pk->start[row + x0];
            r1[nr] = pk->start[row + x1 + 1];
            if (r1[nr] > r0[nr])
                nr++;
        }
    }
    return nr;
}

/* SV_GATHER over the half shell of real entry IA of pack SRC. */
#define SV_HALF_SHELL(S, SRC, IA, DIM, RED, ...)                                    \
    double cnt = 0.0;                                                               \
    {                                                                               \
        long r0_[SV_MAX_RANGES], r1_[SV_MAX_RANGES];                                \
        const int nr_ = half_shell_ranges(S, SRC, IA, DIM, r0_, r1_);               \
        SV_RANGE_LOOP(DIM, RED, __VA_ARGS__)                                        \
    }

/* The tiles of a symmetric pass.  In 3D a strip (ks z-layers) is cut along y into
 * blocks of SV_TILE_KS ks rows.  Entry i writes within ks rows of its own along y, so
 * with blocks at least 2 ks wide it never reaches a block two away: the tiles of one
 * colour (strips k = cs mod NCOL, blocks b = cb mod 2) write disjoint entries, and
 * 2 NCOL colours cover the pack.  A slab of few z-layers has few strips (the 3D dam break
 * of make bench 3: 2 threads 102 -> 81 ms per step with tiles).  In 2D a strip is one
 * block: tiles along x made the 1.1e5 dam break slower (2 threads 14.5 -> 17.8 ms per
 * step, builds alternated) and the curtain no faster (benchmarks/README). */
#ifndef SV_TILE_KS
#define SV_TILE_KS 4
#endif
#if SV_TILE_KS < 2
#error "SV_TILE_KS must be at least 2: the tiles of one colour must write disjoint entries"
#endif
typedef struct {
    long nstrip, nblock, width; /* strips, blocks per strip, block width in cells */
    long so, sp;                /* strides of the outer axis and of the block axis */
    long ko, nco, ncp;          /* outer rows per strip, cells along both axes */
} sv_tiling;

SV_INLINE sv_tiling sym_tiling(const sv_sim *s, int dim)
{
    const int o = dim - 1, p = dim - 2;
    sv_tiling t;
    t.ko = s->ks[o] > 0 ? s->ks[o] : 1;
    t.nco = s->nc[o];
    t.ncp = s->nc[p];
    t.nstrip = (t.nco + t.ko - 1) / t.ko;
    t.width = dim == 3 ? SV_TILE_KS * (s->ks[p] > 0 ? s->ks[p] : 1) : t.ncp;
    t.nblock = (t.ncp + t.width - 1) / t.width;
    t.sp = p == 0 ? 1 : s->nc[0];
    t.so = o == 1 ? s->nc[0] : s->nc[0] * s->nc[1];
    return t;
}

/* The number of tiles of colour (cs, cb) of NCOL strip colours. */
SV_INLINE long sym_tile_count(const sv_tiling *t, long cs, long cb, long ncol)
{
    const long ns = t->nstrip > cs ? (t->nstrip - cs + ncol - 1) / ncol : 0;
    const long nb = t->nblock > cb ? (t->nblock - cb + 1) / 2 : 0;
    return ns * nb;
}

/* Run the real entries of tile K of colour (CS, CB), outer row by outer row, each row's
 * part of the block a contiguous pack range in pack order: I the entry, BODY the call. */
#define SV_TILE_FOR(T, PK, CS, CB, NCOL, K, I, BODY)                                \
    do {                                                                            \
        const long nb_ = ((T)->nblock - (CB) + 1) / 2;                              \
        const long st_ = (CS) + ((K) / nb_) * (NCOL), bl_ = (CB) + ((K) % nb_) * 2; \
        const long a0_ = st_ * (T)->ko;                                             \
        const long a1_ = a0_ + (T)->ko < (T)->nco ? a0_ + (T)->ko : (T)->nco;       \
        const long q0_ = bl_ * (T)->width;                                          \
        const long q1_ = q0_ + (T)->width < (T)->ncp ? q0_ + (T)->width : (T)->ncp; \
        for (long a_ = a0_; a_ < a1_; a_++) {                                       \
            const long e1_ = (PK)->start[a_ * (T)->so + q1_ * (T)->sp];             \
            for (long I = (PK)->start[a_ * (T)->so + q0_ * (T)->sp]; I < e1_; I++)  \
                BODY;                                                               \
        }                                                                           \
    } while (0)

/* The wrapper of a symmetric pass: NAME PARAMS runs CALL (the pair count of real entry
 * i of pack PK) over the tiles of each of 2 NCOL colours in 3D (the whole strips of NCOL
 * colours in 2D), the tiles of a colour in parallel, the colours one after the other;
 * returns the summed count.  NCOL = 2 when the pairs are within PK (entry i writes into its strip and the
 * next), 3 when they are with another pack sorted on the same cells (entry i writes into
 * its strip and the two beside it).  The entries of a tile run in pack order, so every
 * accumulator receives its additions in the same order for any thread count.  EXTRA:
 * further OpenMP reduction clauses; PRE / POST: statements before and after the loops. */
#define SV_SYM_PASS(NAME, PARAMS, PK, DIM, NCOL, EXTRA, PRE, CALL, POST)            \
    static unsigned long long NAME PARAMS                                           \
    {                                                                               \
        const sv_pack *pk_ = (PK);                                                  \
        const sv_tiling tl_ = sym_tiling(s, DIM);                                   \
        unsigned long long np = 0;                                                  \
        int team_ = 1;                                                              \
        PRE                                                                         \
        for (long c_ = 0; c_ < ((DIM) == 3 ? 2 : 1) * (NCOL); c_++) {               \
            const long cs_ = (DIM) == 3 ? c_ / 2 : c_, cb_ = (DIM) == 3 ? c_ % 2 : 0; \
            const long m_ = sym_tile_count(&tl_, cs_, cb_, NCOL);                   \
            SV_PRAGMA(omp parallel for schedule(dynamic, 1) reduction(+ : np) EXTRA \
                      if (pk_->ntgt > s->par_threshold) num_threads(s->nthreads))   \
            for (long k = 0; k < m_; k++) {                                         \
                if (k == 0)                                                         \
                    team_ = sv_team_size();                                         \
                if ((DIM) == 2) { /* a whole strip: one contiguous range */         \
                    const long a0_ = (cs_ + k * (NCOL)) * tl_.ko;                   \
                    const long a1_ = a0_ + tl_.ko < tl_.nco ? a0_ + tl_.ko : tl_.nco; \
                    const long e1_ = pk_->start[a1_ * tl_.so];                      \
                    for (long i = pk_->start[a0_ * tl_.so]; i < e1_; i++)           \
                        np += (unsigned long long)(CALL);                           \
                } else {                                                            \
                    SV_TILE_FOR(&tl_, pk_, cs_, cb_, NCOL, k, i,                    \
                                np += (unsigned long long)(CALL));                  \
                }                                                                   \
            }                                                                       \
        }                                                                           \
        s->split_passes += team_ > 1;                                               \
        POST                                                                        \
        return np;                                                                  \
    }

/* The parallel wrapper of every pass: a function NAME PARAMS running CALL (the pair
 * count of target k, k = 0 .. N-1) over the targets in static chunks (one chunk per
 * thread, any order: each target writes only its own slots), returning the summed
 * pair count.  EXTRA: further OpenMP reduction clauses; PRE / POST: statements before
 * and after the loop. */
#define SV_PASS(NAME, PARAMS, N, EXTRA, PRE, CALL, POST)                            \
    static unsigned long long NAME PARAMS                                           \
    {                                                                               \
        const long n = (N);                                                         \
        unsigned long long np = 0;                                                  \
        PRE                                                                         \
        int team_ = 1;                                                              \
        SV_PRAGMA(omp parallel for schedule(static) reduction(+ : np) EXTRA         \
                  if (n > s->par_threshold) num_threads(s->nthreads))               \
        for (long k = 0; k < n; k++) {                                              \
            if (k == 0)                                                             \
                team_ = sv_team_size();                                             \
            np += (unsigned long long)(CALL);                                       \
        }                                                                           \
        s->split_passes += team_ > 1;                                               \
        POST                                                                        \
        return np;                                                                  \
    }

/* Add a target's summed pair acceleration to its phase arrays (gather form: each
 * target writes only its own slot). */
SV_INLINE void add_acceleration(sv_phase *P, long id, double fx, double fy, double fz,
                                const int DIM)
{
    P->a[0][id] += fx;
    P->a[1][id] += fy;
    if (DIM == 3)
        P->a[2][id] += fz;
}

#endif
