/*
 * neighbours.c -- cell-linked neighbour sets (packs), periodic images and
 * mirror ghosts (docs/model.md 9; no-slip in the laminar viscosity).
 *
 * At each evaluation every phase is packed: the entries are the active real
 * particles, their periodic images within 2h of the domain (any number of images
 * per axis, so a periodic width below 4h is handled exactly: the one-column
 * quasi-2D strip of docs/model.md 4.3 is a periodic axis of width dr), and for the
 * liquid the mirror ghosts of all entries within 2h of a wall (mirrored again at
 * corners).  Entries are counting-sorted by cell (cells of at least 2h/4 along x and
 * 2h along y and z, sv_internal.h SV_CELL_SPLIT_*, over the domain extended by 2h,
 * row-major with x fastest) so that each stencil row is
 * one contiguous range.
 *
 * Ghost velocity.  A ghost carries the mirrored velocity M u of its source (normal
 * component reversed) in continuity and artificial viscosity, and the no-slip -u in
 * the laminar viscosity only.  With -u everywhere (the earlier specification) the artificial
 * viscosity of a particle a and the ghost of b acts on a with the relative velocity
 * u_a + u_b, whose mirror partner (b with the ghost of a) is not its mirror image, so
 * the pair's power is not sign-definite: the wall injects energy.  It grows a mode
 * at the side walls of the hydrostatic tank at alpha = 0.01 (blow-up at 3.7 s,
 * tests/test_hard_cases.py long run).  With M u the two pairs are mirror images, the
 * power is F.(u_a - M u_b) <= 0, and the viscous no-slip condition is unchanged.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "sv_internal.h"

/* The exact parallel passes of this file (the descriptors, the counting sort, the
 * target lists) cut their range into parts, part t of P covering [n t / P,
 * n (t + 1) / P).  They produce counts and orders only, in the serial order, so the
 * result is the same for any P; P is the thread count (at most SV_MAX_PARTS) above
 * SV_STREAM_MIN entries, else 1. */
#define SV_MAX_PARTS 64

static long part_count(const sv_sim *s, long n)
{
    const long p = s->nthreads < SV_MAX_PARTS ? s->nthreads : SV_MAX_PARTS;
    return n > SV_STREAM_MIN ? p : 1;
}

SV_INLINE long part_lo(long n, long t, long np) { return n * t / np; }

/* cnt[0 .. np-1] -> the exclusive prefix (the first index of each part); returns the sum */
static long part_offsets(long *cnt, long np)
{
    long o = 0;
    for (long t = 0; t < np; t++) {
        const long c = cnt[t];
        cnt[t] = o;
        o += c;
    }
    return o;
}

void sv_pack_free(sv_pack *pk)
{
    for (int a = 0; a < 3; a++) {
        sv_release(pk->x[a]);
        sv_release(pk->v[a]);
        sv_release(pk->acc[a]);
        sv_release(pk->cm[a]);
        sv_release(pk->vw[a]);
    }
    void *f[] = {pk->m,  pk->rho, pk->rh,  pk->V,   pk->Q,   pk->p,    pk->th, pk->dA, pk->dB,
                 pk->dC, pk->dre, pk->id,  pk->tgt, pk->per, pk->wall, pk->irh, pk->start};
    for (size_t k = 0; k < sizeof f / sizeof f[0]; k++)
        sv_release(f[k]);
    memset(pk, 0, sizeof *pk);
}

void sv_images_free(sv_images *im)
{
    sv_release(im->src);
    for (int a = 0; a < 3; a++) {
        sv_release(im->off[a]);
        sv_release(im->sign[a]);
    }
    sv_release(im->kind);
    sv_release(im->key);
    sv_release(im->order);
    memset(im, 0, sizeof *im);
}

sv_status sv_pack_reserve(sv_pack *pk, long n, int with_drag)
{
    if (n <= pk->cap && (!with_drag || pk->dA))
        return SV_OK;
    long cap = n > pk->cap ? n + n / 2 + 16 : pk->cap;
    int ok = 1;
    for (int a = 0; a < 3; a++) {
        ok &= sv_grow((void **)&pk->x[a], sizeof(double), cap);
        ok &= sv_grow((void **)&pk->v[a], sizeof(double), cap);
        ok &= sv_grow((void **)&pk->acc[a], sizeof(double), cap);
        ok &= sv_grow((void **)&pk->cm[a], sizeof(double), cap);
    }
    ok &= sv_grow((void **)&pk->m, sizeof(double), cap);
    ok &= sv_grow((void **)&pk->rh, sizeof(double), cap);
    ok &= sv_grow((void **)&pk->rho, sizeof(double), cap);
    ok &= sv_grow((void **)&pk->V, sizeof(double), cap);
    ok &= sv_grow((void **)&pk->Q, sizeof(double), cap);
    ok &= sv_grow((void **)&pk->p, sizeof(double), cap);
    ok &= sv_grow((void **)&pk->th, sizeof(double), cap);
    ok &= sv_grow((void **)&pk->id, sizeof(long), cap);
    ok &= sv_grow((void **)&pk->tgt, sizeof(long), cap);
    ok &= sv_grow((void **)&pk->wall, sizeof(long), cap);
    ok &= sv_grow((void **)&pk->per, sizeof(long), cap);
    ok &= sv_grow((void **)&pk->irh, sizeof(double), cap);
    if (with_drag) {
        ok &= sv_grow((void **)&pk->dA, sizeof(double), cap);
        ok &= sv_grow((void **)&pk->dB, sizeof(double), cap);
        ok &= sv_grow((void **)&pk->dC, sizeof(double), cap);
        ok &= sv_grow((void **)&pk->dre, sizeof(double), cap);
    }
    if (!ok)
        return SV_ERR_NOMEM;
    pk->cap = cap;
    return SV_OK;
}

static sv_status images_reserve(sv_images *im, long n)
{
    if (n <= im->cap)
        return SV_OK;
    long cap = n + n / 2 + 16;
    int ok = sv_grow((void **)&im->src, sizeof(long), cap);
    for (int a = 0; a < 3; a++) {
        ok &= sv_grow((void **)&im->off[a], sizeof(double), cap);
        ok &= sv_grow((void **)&im->sign[a], 1, cap);
    }
    ok &= sv_grow((void **)&im->kind, 1, cap);
    ok &= sv_grow((void **)&im->key, sizeof(long), cap);
    ok &= sv_grow((void **)&im->order, sizeof(long), cap);
    if (!ok)
        return SV_ERR_NOMEM;
    im->cap = cap;
    return SV_OK;
}

/* position of image e along axis a */
static double image_pos(const sv_images *im, const sv_phase *ph, long e, int a)
{
    return im->sign[a][e] * ph->x[a][im->src[e]] + im->off[a][e];
}

static void image_copy(sv_images *im, long to, long from)
{
    im->src[to] = im->src[from];
    for (int a = 0; a < 3; a++) {
        im->off[a][to] = im->off[a][from];
        im->sign[a][to] = im->sign[a][from];
    }
    im->kind[to] = im->kind[from];
}

/* A stage of descriptors derived from those before it: the periodic images along axis
 * a (kind 1: up to K per side, ceil(2h / w) + 1 <= 201 with sv_config_check's w >= 0.01 h,
 * w the period) or the mirror ghosts at the wall x_a = w (kind 2). */
typedef struct {
    int kind, a;
    long K;
    double w;
} sv_stage;

/* The number of descriptors stage st derives from descriptor e (ghost_image: kind 2,
 * periodic_images: kind 1); with out >= 0, also writes them from index out on. */
SV_INLINE long ghost_image(sv_images *im, const sv_phase *ph, const sv_config *c,
                           const sv_stage *st, long e, long out)
{
    const int a = st->a;
    if (!(fabs(image_pos(im, ph, e, a) - st->w) < 2.0 * c->h))
        return 0;
    if (out >= 0) {
        image_copy(im, out, e);
        im->sign[a][out] = (signed char)-im->sign[a][e];
        im->off[a][out] = 2.0 * st->w - im->off[a][e];
        im->kind[out] = 2;
    }
    return 1;
}

SV_INLINE long periodic_images(sv_images *im, const sv_phase *ph, const sv_config *c,
                               const sv_stage *st, long e, long out)
{
    const int a = st->a;
    const double h2 = 2.0 * c->h, xe = image_pos(im, ph, e, a);
    long n = 0;
    for (long k = -st->K; k <= st->K; k++) {
        const double xk = xe + (double)k * st->w;
        if (k == 0 || xk <= c->lo[a] - h2 || xk >= c->hi[a] + h2)
            continue;
        if (out >= 0) {
            image_copy(im, out + n, e);
            im->off[a][out + n] += (double)k * st->w;
            im->kind[out + n] = 1;
        }
        n++;
    }
    return n;
}

/* Stage st over descriptors [e0, e1): returns how many it derives; with out >= 0 writes
 * them from index out on (the kind tested once, outside the element loop). */
SV_INLINE long stage_range(sv_images *im, const sv_phase *ph, const sv_config *c,
                           const sv_stage *st, long e0, long e1, long out)
{
    long k = 0;
    if (st->kind == 2)
        for (long e = e0; e < e1; e++)
            k += ghost_image(im, ph, c, st, e, out < 0 ? -1 : out + k);
    else
        for (long e = e0; e < e1; e++)
            k += periodic_images(im, ph, c, st, e, out < 0 ? -1 : out + k);
    return k;
}

/* Append the descriptors stage st derives from descriptors 0 .. *n - 1: counted part by
 * part, reserved, then written part by part in the serial order; *n grows by them. */
SV_INLINE sv_status run_stage(sv_sim *s, const sv_phase *ph, const sv_stage *st, long *n)
{
    sv_images *im = &s->img;
    const long n0 = *n, np = part_count(s, n0);
    long cnt[SV_MAX_PARTS];
    SV_PAR_FOR(s, np > 1, , t, np, {
        cnt[t] = stage_range(im, ph, &s->cfg, st, part_lo(n0, t, np), part_lo(n0, t + 1, np), -1);
    });
    const long add = part_offsets(cnt, np);
    if (images_reserve(im, n0 + add) != SV_OK)
        return SV_ERR_NOMEM;
    SV_PAR_FOR(s, np > 1, , t, np, {
        stage_range(im, ph, &s->cfg, st, part_lo(n0, t, np), part_lo(n0, t + 1, np), n0 + cnt[t]);
    });
    *n = n0 + add;
    return SV_OK;
}

/* Descriptors of real entries, periodic images, and (with_ghosts) wall ghosts; of the
 * active particles (active = 1) or of the deposited ones (active = 0).  The real entries
 * are written part by part as run_stage writes the later stages, each of which reads the
 * descriptors before it (the images of images, the ghosts of ghosts at corners). */
static sv_status make_images(sv_sim *s, int phase, int with_ghosts, int active,
                             unsigned long long *nimg)
{
    const sv_config *c = &s->cfg;
    const sv_phase *ph = &s->ph[phase];
    sv_images *im = &s->img;
    long cnt[SV_MAX_PARTS];
    if (images_reserve(im, ph->n + 16) != SV_OK)
        return SV_ERR_NOMEM;
    const long np0 = part_count(s, ph->n), nph = ph->n;
    const int want = active != 0;
    SV_PAR_FOR(s, np0 > 1, , t, np0, {
        long k = 0;
        for (long i = part_lo(nph, t, np0); i < part_lo(nph, t + 1, np0); i++)
            k += (ph->active[i] != 0.0) == want;
        cnt[t] = k;
    });
    long n = part_offsets(cnt, np0);
    SV_PAR_FOR(s, np0 > 1, , t, np0, {
        long k = cnt[t];
        for (long i = part_lo(nph, t, np0); i < part_lo(nph, t + 1, np0); i++) {
            if ((ph->active[i] != 0.0) != want)
                continue;
            im->src[k] = i;
            for (int a = 0; a < 3; a++) {
                im->off[a][k] = 0.0;
                im->sign[a][k] = 1;
            }
            im->kind[k] = 0;
            k++;
        }
    });
    for (int a = 0; a < c->dim; a++) {
        if (!c->periodic[a])
            continue;
        const double w = c->hi[a] - c->lo[a];
        const sv_stage st = {1, a, (long)ceil(2.0 * c->h / w) + 1, w};
        if (run_stage(s, ph, &st, &n) != SV_OK)
            return SV_ERR_NOMEM;
    }
    for (int a = 0; with_ghosts && a < c->dim; a++) {
        for (int side = 0; side < 2; side++) {
            if (!(side ? c->wall_hi[a] : c->wall_lo[a]))
                continue;
            const sv_stage st = {2, a, 0, side ? c->hi[a] : c->lo[a]};
            if (run_stage(s, ph, &st, &n) != SV_OK)
                return SV_ERR_NOMEM;
        }
    }
    im->n = n;
    *nimg = (unsigned long long)n;
    return SV_OK;
}

/* The targets of pack entries [k0, k1) (the real entries), those within 2h of a wall
 * (the only ones a ghost can reach) and those within 2h of a periodic side.  write = 0:
 * counts them into *nt, *nw, *np; write = 1: writes them from indices *nt, *nw, *np on
 * and advances the three. */
static void target_lists(const sv_sim *s, sv_pack *pk, long k0, long k1, long *nt, long *nw,
                         long *np, int write)
{
    const sv_config *c = &s->cfg;
    const sv_images *im = &s->img;
    const double h2 = 2.0 * c->h;
    long it = write ? *nt : 0, iw = write ? *nw : 0, ip = write ? *np : 0;
    for (long k = k0; k < k1; k++) {
        if (im->kind[im->order[k]] != 0)
            continue;
        int near = 0, nearp = 0;
        for (int a = 0; a < c->dim; a++) {
            near |= (c->wall_lo[a] && pk->x[a][k] - c->lo[a] < h2) |
                    (c->wall_hi[a] && c->hi[a] - pk->x[a][k] < h2);
            /* an image lies outside [lo, hi) along its axis: within 2h of a real entry
             * only if that entry is within 2h of the side */
            nearp |= c->periodic[a] && (pk->x[a][k] - c->lo[a] < h2 || c->hi[a] - pk->x[a][k] < h2);
        }
        if (write) {
            pk->tgt[it] = k;
            if (near)
                pk->wall[iw] = k;
            if (nearp)
                pk->per[ip] = k;
        }
        it++;
        iw += near;
        ip += nearp;
    }
    *nt = it;
    *nw = iw;
    *np = ip;
}

/* The first descriptor of kind k or above.  make_images appends the descriptors stage
 * by stage (the real entries, then the periodic images, then the wall ghosts), so
 * their kinds never decrease and those of one kind are one contiguous range. */
static long kind_start(const sv_images *im, int k)
{
    long lo = 0, hi = im->n;
    while (lo < hi) {
        const long mid = lo + (hi - lo) / 2;
        if (im->kind[mid] < k)
            lo = mid + 1;
        else
            hi = mid;
    }
    return lo;
}

/* Counting sort of the descriptors whose kind is in [kmin, kmax] (the range e0 .. e1 - 1
 * of kind_start) into pk (geometry, velocity, mass, id; the rest is filled later). */
static sv_status pack_sorted(sv_sim *s, int phase, int kmin, int kmax, sv_pack *pk, int with_drag)
{
    const sv_phase *ph = &s->ph[phase];
    sv_images *im = &s->img;
    const long e0 = kind_start(im, kmin), e1 = kind_start(im, kmax + 1);
    const long m = e1 - e0, mimg = kind_start(im, 2) - kind_start(im, 1);
    if (sv_pack_reserve(pk, m, with_drag) != SV_OK)
        return SV_ERR_NOMEM;
    /* the liquid's wall ghosts carry their laminar-viscosity velocity (vw), so that the
     * ghost pass reads it from the pack as it reads every other field */
    const int with_vw = phase == SV_LIQUID && kmin == 2;
    if (with_vw && pk->vw_cap < pk->cap) {
        for (int a = 0; a < 3; a++)
            if (!sv_grow((void **)&pk->vw[a], sizeof(double), pk->cap))
                return SV_ERR_NOMEM;
        pk->vw_cap = pk->cap;
    }
    const int no_slip = !s->cfg.wall_free_slip;
    /* two blocks when the pack holds real entries and periodic images: the real
     * entries sorted by cell, then the images sorted by cell (block b's cell c starts
     * at start[b ncell + c]), so the real entries are one contiguous, cell-sorted
     * range, the symmetric pass's (passes.c) */
    const int nblk = kmin == 0 && kmax == 1 && mimg > 0 ? 2 : 1;
    const long nkey = nblk * s->ncell;
    if (pk->ncell_cap < nkey + 1) {
        if (!sv_grow((void **)&pk->start, sizeof(long), nkey + 1))
            return SV_ERR_NOMEM;
        pk->ncell_cap = nkey + 1;
    }
    long *start = pk->start, *cursor = s->cursor;
    pk->cleared = 0;
    pk->nblk = nblk;
    SV_PAR_FOR(s, m > SV_STREAM_MIN, , q, m, {
        const long e = e0 + q;
        long cc[3];
        im->key[e] = sv_cell_of(s, image_pos(im, ph, e, 0), image_pos(im, ph, e, 1),
                                image_pos(im, ph, e, 2), cc) +
                     (nblk == 2 && im->kind[e] == 1 ? s->ncell : 0);
    });
    /* the counting sort: part t counts the entries of the keys [nkey t / P,
     * nkey (t + 1) / P) and sums them up (start[k]: the first entry of key k), then
     * the parts place the entries of their keys in entry order, the serial sort's */
    long tot[SV_MAX_PARTS];
    const long np = part_count(s, m);
    start[0] = 0;
    SV_PAR_FOR(s, np > 1, , t, np, {
        const long k0 = part_lo(nkey, t, np), k1 = part_lo(nkey, t + 1, np);
        memset(start + k0 + 1, 0, sizeof(long) * (size_t)(k1 - k0));
        for (long e = e0; e < e1; e++) {
            const long key = im->key[e];
            if (key >= k0 && key < k1)
                start[key + 1]++;
        }
        long run = 0;
        for (long k = k0; k < k1; k++) {
            run += start[k + 1];
            start[k + 1] = run;
        }
        tot[t] = run;
    });
    part_offsets(tot, np);
    SV_PAR_FOR(s, np > 1, , t, np, {
        const long k0 = part_lo(nkey, t, np), k1 = part_lo(nkey, t + 1, np), o = tot[t];
        for (long k = k0; k < k1; k++)
            start[k + 1] += o;
    });
    /* the placing parts hold equal numbers of entries: part t the keys [cut[t],
     * cut[t + 1]), cut[t] the first key whose start reaches m t / P */
    long cut[SV_MAX_PARTS + 1];
    cut[0] = 0;
    cut[np] = nkey;
    for (long t = 1; t < np; t++) {
        long lo = cut[t - 1], hi = nkey;
        const long want = part_lo(m, t, np);
        while (lo < hi) {
            const long mid = lo + (hi - lo) / 2;
            if (start[mid] < want)
                lo = mid + 1;
            else
                hi = mid;
        }
        cut[t] = lo;
    }
    SV_PAR_FOR(s, np > 1, , t, np, {
        const long k0 = cut[t], k1 = cut[t + 1];
        memcpy(cursor + k0, start + k0, sizeof(long) * (size_t)(k1 - k0));
        for (long e = e0; e < e1; e++) {
            const long key = im->key[e];
            if (key >= k0 && key < k1)
                im->order[cursor[key]++] = e;
        }
    });
    const double *g = s->cfg.gravity;
    /* the axes the run has: in 2D the packs' z parts stay as allocated, zero */
    const int dim = s->cfg.dim;
    SV_PAR_FOR(s, m > SV_STREAM_MIN, , k, m, {
        const long e = im->order[k], i = im->src[e];
        if (im->kind[e] == 0) { /* the particle itself: no sign, no offset to apply */
            for (int a = 0; a < dim; a++)
                pk->x[a][k] = ph->x[a][i];
            for (int a = 0; a < dim; a++)
                pk->v[a][k] = ph->v[a][i];
            pk->Q[k] = 0.0;
        } else {
            for (int a = 0; a < dim; a++) {
                pk->x[a][k] = im->sign[a][e] * ph->x[a][i] + im->off[a][e];
                /* ghosts: the mirrored (free-slip) velocity M u in v; the velocity the
                 * wall ghost carries into the laminar viscosity (passes.c, ll_target)
                 * in vw: -u for no-slip, M u for free-slip (exact: no rounding either
                 * way) */
                pk->v[a][k] = im->sign[a][e] * ph->v[a][i];
                if (with_vw)
                    pk->vw[a][k] = no_slip ? -ph->v[a][i] : pk->v[a][k];
            }
            /* ghost pressure (9) needs f.(r_g - r_b), r_b the entry the ghost mirrors
             * (the real particle or its periodic image): stash it in Q until the
             * thermodynamic fill.  Only the mirrored axes (sign < 0, never periodic)
             * count; the periodic shift of an image is not a height difference (with
             * gravity along a periodic axis it would put rho g_x L into the ghost
             * pressure). */
            double q = 0.0;
            for (int a = 0; a < dim; a++)
                if (im->sign[a][e] < 0)
                    q += g[a] * (pk->x[a][k] - ph->x[a][i]);
            pk->Q[k] = q;
        }
        pk->m[k] = ph->mass[i];
        pk->id[k] = i;
    });
    /* targets, and the targets within 2h of a wall or a periodic side */
    long cw[3][SV_MAX_PARTS] = {{0}, {0}, {0}};
    const long nq = part_count(s, m);
    /* pass 0 counts part by part, pass 1 writes; one part writes from 0 at once */
    for (int pass = nq == 1; pass < 2; pass++) {
        SV_PAR_FOR(s, nq > 1, , t, nq, {
            target_lists(s, pk, part_lo(m, t, nq), part_lo(m, t + 1, nq), cw[0] + t,
                         cw[1] + t, cw[2] + t, pass);
        });
        if (!pass)
            for (int l = 0; l < 3; l++)
                part_offsets(cw[l], nq);
    }
    pk->ntgt = cw[0][nq - 1]; /* the write pass left each part's end in its slot */
    pk->nwall = cw[1][nq - 1];
    pk->nper = cw[2][nq - 1];
    pk->n = m;
    return SV_OK;
}

/* An empty pack: no entries and every cell range empty, so a stencil over it (the pair
 * search of sv_neighbour_pairs) finds nothing; without this the cell starts of a phase
 * that has no particles are NULL, or stale after sv_truncate. */
static sv_status pack_empty(sv_sim *s, sv_pack *pk)
{
    pk->n = pk->ntgt = pk->nwall = pk->nper = 0;
    pk->nblk = 1;
    if (pk->cleared)
        return SV_OK;
    if (pk->ncell_cap < s->ncell + 1) {
        if (!sv_grow((void **)&pk->start, sizeof(long), s->ncell + 1))
            return SV_ERR_NOMEM;
        pk->ncell_cap = s->ncell + 1;
    }
    memset(pk->start, 0, sizeof(long) * (size_t)(s->ncell + 1));
    pk->cleared = 1;
    return SV_OK;
}

sv_status sv_build_packs(sv_sim *s)
{
    unsigned long long nimg = 0;
    const int periodic = (s->eff & SV_EFF_PERIODIC) != 0;
    const int walls = (s->eff & SV_EFF_WALLS) != 0;
    const int drag = (s->eff & SV_EFF_DRAG) != 0;
    int built[6] = {0, 0, 0, 0, 0, 0}; /* lpack, gpack, dpack, xpack, dgpack, xgpack */
    s->lpack.n = s->lpack.ntgt = s->gpack.n = s->gpack.ntgt = 0;
    s->dpack.n = s->dpack.ntgt = s->xpack.n = s->xpack.ntgt = 0;
    s->dgpack.n = s->dgpack.ntgt = s->xgpack.n = s->xgpack.ntgt = 0;
    if (s->ph[SV_LIQUID].n > 0) {
        if (make_images(s, SV_LIQUID, walls, 1, &nimg) != SV_OK)
            return SV_ERR_NOMEM;
        if (periodic)
            s->passes[sv_bit(SV_EFF_PERIODIC)]++;
        if (walls)
            s->passes[sv_bit(SV_EFF_WALLS)]++;
        if (pack_sorted(s, SV_LIQUID, 0, 1, &s->lpack, drag) != SV_OK)
            return SV_ERR_NOMEM;
        built[0] = 1;
        if (walls) {
            if (pack_sorted(s, SV_LIQUID, 2, 2, &s->gpack, 0) != SV_OK)
                return SV_ERR_NOMEM;
            built[1] = 1;
        }
    }
    if (s->ph[SV_DUST].n > 0) {
        /* dust wall ghosts: mirror images of the dust within 2h of a wall, as for the
         * liquid, but only as sources of the liquid's dust sums L2, (19) and (22)
         * (passes.c): the liquid's ghosts carry theta_g = theta_b, so L1 sees a theta
         * field mirrored at the wall; without the mirrored dust L2 saw the dust on one
         * side only and pushed the liquid under a pile into the wall (docs/model.md 9).
         * The dust side (D2, D3, (13'), the dust summation) has no dust ghosts. */
        if (make_images(s, SV_DUST, walls, 1, &nimg) != SV_OK)
            return SV_ERR_NOMEM;
        if (periodic)
            s->passes[sv_bit(SV_EFF_PERIODIC)]++;
        if (pack_sorted(s, SV_DUST, 0, 1, &s->dpack, 0) != SV_OK)
            return SV_ERR_NOMEM;
        built[2] = 1;
        if (walls) {
            if (pack_sorted(s, SV_DUST, 2, 2, &s->dgpack, 0) != SV_OK)
                return SV_ERR_NOMEM;
            built[4] = 1;
        }
        /* deposited dust still fills its volume: it stays in the theta sum (22), or theta
         * of the liquid above it would jump back up when a row is deposited (and rho =
         * rhohat/theta and p with it), and (19) remembers it; so the liquid reads it in
         * its coupling (L2, L3, (19)) as dust at rest, with either theta law.  It leaves
         * the dust side: D2, D3, dust continuity and the dust summation density. */
        if (s->eff & SV_EFF_DEPOSITION) {
            if (make_images(s, SV_DUST, walls, 0, &nimg) != SV_OK)
                return SV_ERR_NOMEM;
            if (s->img.n > 0) {
                if (pack_sorted(s, SV_DUST, 0, 1, &s->xpack, 0) != SV_OK)
                    return SV_ERR_NOMEM;
                built[3] = 1;
                if (walls) {
                    if (pack_sorted(s, SV_DUST, 2, 2, &s->xgpack, 0) != SV_OK)
                        return SV_ERR_NOMEM;
                    built[5] = 1;
                }
            }
        }
    }
    /* the packs of absent particles: empty, with empty cell ranges */
    sv_pack *packs[6] = {&s->lpack, &s->gpack, &s->dpack, &s->xpack, &s->dgpack, &s->xgpack};
    for (int k = 0; k < 6; k++)
        if (!built[k] && pack_empty(s, packs[k]) != SV_OK)
            return SV_ERR_NOMEM;
    return SV_OK;
}
