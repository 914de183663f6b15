/*
 * particles.c -- particle storage (structures of arrays per phase, docs/model.md 2) and the
 * field API: add, truncate, count, set and get whole arrays.
 */
#include <math.h>
#include <stdlib.h>
#include <stdint.h>
#include <string.h>

#include "sv_internal.h"

/* ---------------- staggered arrays ---------------------------------------------
 * Every large array of its own is an mmap of its own, so all of them start at the same
 * offset within a page, and the streams of a pair loop (a dozen arrays read at the same
 * index, several written) then collide in the cache sets and in the load/store address
 * checks of the CPU.  sv_grow places the data of each array at its own offset (128-byte
 * steps chosen by the address of the pointer that holds it, so the fields of a struct
 * differ), 64-byte aligned and zeroed, with a header before it for sv_release. */
typedef struct {
    void *base;
    size_t bytes;
} sv_block;

int sv_grow(void **slot, size_t elem, long newcap)
{
    const size_t bytes = elem * (size_t)(newcap > 0 ? newcap : 1);
    const size_t off = (size_t)(((uintptr_t)slot / sizeof(void *)) % 32) * 128;
    /* calloc: a large block is fresh zero pages, resident only once written */
    unsigned char *base = calloc(1, bytes + off + 64 + sizeof(sv_block));
    if (!base)
        return 0;
    uintptr_t a = (uintptr_t)(base + sizeof(sv_block) + off);
    a = (a + 63) & ~(uintptr_t)63;
    sv_block *h = (sv_block *)(a - sizeof(sv_block));
    if (*slot) {
        sv_block *o = (sv_block *)((unsigned char *)*slot - sizeof(sv_block));
        memcpy((void *)a, *slot, o->bytes < bytes ? o->bytes : bytes);
        free(o->base);
    }
    h->base = base;
    h->bytes = bytes;
    *slot = (void *)a;
    return 1;
}

void sv_release(void *p)
{
    if (p)
        free(((sv_block *)((unsigned char *)p - sizeof(sv_block)))->base);
}

void sv_phase_free(sv_phase *p)
{
    double **f[] = {&p->mass, &p->rhohat, &p->theta, &p->active, &p->rho, &p->p, &p->drh,
                    &p->dth, &p->div, &p->rh0, &p->th0, &p->m0, &p->ac0};
    for (int a = 0; a < 3; a++) {
        sv_release(p->x[a]);
        sv_release(p->v[a]);
        sv_release(p->a[a]);
        sv_release(p->x0[a]);
        sv_release(p->v0[a]);
        sv_release(p->ad[a]);
        sv_release(p->cm[a]);
        sv_release(p->g0[a]);
    }
    for (int k = 0; k < 4; k++)
        sv_release(p->dc[k]);
    for (size_t k = 0; k < sizeof f / sizeof f[0]; k++)
        sv_release(*f[k]);
    memset(p, 0, sizeof *p);
}

/* ---------------- particle storage ----------------------------------------- */
static sv_status phase_grow(sv_phase *p, long cap)
{
    double **slots[] = {&p->x[0], &p->x[1], &p->x[2], &p->v[0], &p->v[1], &p->v[2],
                        &p->mass, &p->rhohat, &p->theta, &p->active, &p->rho, &p->p,
                        &p->a[0], &p->a[1], &p->a[2], &p->drh, &p->dth, &p->div,
                        &p->x0[0], &p->x0[1], &p->x0[2], &p->v0[0], &p->v0[1], &p->v0[2],
                        &p->rh0, &p->th0, &p->m0, &p->ad[0], &p->ad[1], &p->ad[2],
                        &p->ac0, &p->cm[0], &p->cm[1], &p->cm[2],
                        &p->g0[0], &p->g0[1], &p->g0[2],
                        &p->dc[0], &p->dc[1], &p->dc[2], &p->dc[3]};
    const int ns = (int)(sizeof slots / sizeof slots[0]);
    double *fresh[sizeof slots / sizeof slots[0]];
    for (int k = 0; k < ns; k++) {
        fresh[k] = NULL;
        if (!sv_grow((void **)&fresh[k], sizeof(double), cap)) {
            for (int q = 0; q < k; q++)
                sv_release(fresh[q]);
            return SV_ERR_NOMEM;
        }
        if (p->n > 0)
            memcpy(fresh[k], *slots[k], sizeof(double) * (size_t)p->n);
    }
    for (int k = 0; k < ns; k++) {
        sv_release(*slots[k]);
        *slots[k] = fresh[k];
    }
    p->cap = cap;
    return SV_OK;
}

int sv_phase_ok(int phase) { return phase == SV_LIQUID || phase == SV_DUST; }

/* Positions inside the closed domain box [lo, hi] (NaN fails the comparison): checked by
 * every entry point that bins particles into neighbour cells (sv_evaluate,
 * sv_evaluate_effects, sv_dt_limits, sv_neighbour_pairs, sv_advance). */
sv_status sv_check_positions(sv_sim *s)
{
    const sv_config *c = &s->cfg;
    for (int ph = 0; ph < 2; ph++) {
        const sv_phase *p = &s->ph[ph];
        for (int a = 0; a < c->dim; a++)
            for (long i = 0; i < p->n; i++)
                if (!(p->x[a][i] >= c->lo[a] && p->x[a][i] <= c->hi[a]))
                    return sv_fail(s, SV_ERR_STATE,
                                   "%s particle %ld: %s = %g outside the domain [%g, %g]",
                                   ph ? "dust" : "liquid", i, sv_field_label(a), p->x[a][i],
                                   c->lo[a], c->hi[a]);
    }
    return SV_OK;
}

sv_status sv_add_particles(sv_sim *s, int phase, long n)
{
    if (!s)
        return SV_ERR_ARG;
    if (!sv_phase_ok(phase))
        return sv_fail(s, SV_ERR_ARG, "phase = %d: allowed 0 (liquid) and 1 (dust)", phase);
    if (n < 0 || n > 100000000L)
        return sv_fail(s, SV_ERR_ARG, "n = %ld: allowed range 0..1e8 particles", n);
    sv_phase *p = &s->ph[phase];
    if (p->n + n > p->cap) {
        long cap = p->n + n + (p->n + n) / 4 + 16;
        if (phase_grow(p, cap) != SV_OK)
            return sv_fail(s, SV_ERR_NOMEM, "out of memory adding %ld particles", n);
    }
    for (long i = p->n; i < p->n + n; i++) {
        for (int a = 0; a < 3; a++)
            p->x[a][i] = p->v[a][i] = p->a[a][i] = 0.0;
        p->mass[i] = p->rhohat[i] = p->rho[i] = p->p[i] = 0.0;
        p->drh[i] = p->dth[i] = p->div[i] = 0.0;
        p->theta[i] = 1.0;
        p->active[i] = 1.0;
    }
    p->n += n;
    s->have_rates = 0;
    s->energy_valid = 0;
    return SV_OK;
}

sv_status sv_truncate(sv_sim *s, int phase, long n)
{
    if (!s)
        return SV_ERR_ARG;
    if (!sv_phase_ok(phase))
        return sv_fail(s, SV_ERR_ARG, "phase = %d: allowed 0 (liquid) and 1 (dust)", phase);
    if (n < 0 || n > s->ph[phase].n)
        return sv_fail(s, SV_ERR_ARG, "truncate to %ld: allowed 0..%ld", n, s->ph[phase].n);
    s->ph[phase].n = n;
    s->have_rates = 0;
    s->energy_valid = 0;
    return SV_OK;
}

long sv_count(const sv_sim *s, int phase)
{
    if (!s || !sv_phase_ok(phase))
        return -1;
    return s->ph[phase].n;
}

static double *field_ptr(sv_phase *p, int f)
{
    switch (f) {
    case SV_F_X: return p->x[0];
    case SV_F_Y: return p->x[1];
    case SV_F_Z: return p->x[2];
    case SV_F_VX: return p->v[0];
    case SV_F_VY: return p->v[1];
    case SV_F_VZ: return p->v[2];
    case SV_F_MASS: return p->mass;
    case SV_F_RHOHAT: return p->rhohat;
    case SV_F_THETA: return p->theta;
    case SV_F_ACTIVE: return p->active;
    case SV_F_PRESSURE: return p->p;
    case SV_F_RHO: return p->rho;
    case SV_F_AX: return p->a[0];
    case SV_F_AY: return p->a[1];
    case SV_F_AZ: return p->a[2];
    case SV_F_DRHOHAT: return p->drh;
    case SV_F_DTHETA: return p->dth;
    default: return NULL;
    }
}

static sv_status field_args(sv_sim *s, int phase, int f, long off, long n, const void *buf)
{
    if (!sv_phase_ok(phase))
        return sv_fail(s, SV_ERR_ARG, "phase = %d: allowed 0 (liquid) and 1 (dust)", phase);
    if (f < 0 || f >= SV_NFIELDS)
        return sv_fail(s, SV_ERR_ARG, "field = %d: allowed 0..%d", f, SV_NFIELDS - 1);
    if (s->cfg.dim == 2 && (f == SV_F_Z || f == SV_F_VZ || f == SV_F_AZ))
        return sv_fail(s, SV_ERR_ARG, "field %s does not exist in 2D", sv_field_label(f));
    const long np = s->ph[phase].n;
    if (off < 0 || n < 0 || off > np || n > np - off)
        return sv_fail(s, SV_ERR_ARG, "range [%ld, %ld) of %s: the phase has %ld particles", off,
                       off + n, sv_field_label(f), np);
    if (n > 0 && !buf)
        return sv_fail(s, SV_ERR_ARG, "NULL buffer for field %s", sv_field_label(f));
    return SV_OK;
}

sv_status sv_set_field(sv_sim *s, int phase, int f, long off, long n, const double *v)
{
    if (!s)
        return SV_ERR_ARG;
    sv_status st = field_args(s, phase, f, off, n, v);
    if (st != SV_OK)
        return st;
    if (f > SV_F_ACTIVE)
        return sv_fail(s, SV_ERR_ARG, "field %s is derived and read-only", sv_field_label(f));
    if (phase == SV_DUST && f == SV_F_THETA)
        return sv_fail(s, SV_ERR_ARG, "dust theta is derived (rhohat / rho_dust): set rhohat");
    for (long k = 0; k < n; k++) {
        const double x = v[k];
        if (!isfinite(x))
            return sv_fail(s, SV_ERR_ARG, "%s[%ld] = %g: values must be finite", sv_field_label(f),
                           off + k, x);
        if ((f == SV_F_MASS || f == SV_F_RHOHAT) && !(x > 0.0))
            return sv_fail(s, SV_ERR_ARG, "%s[%ld] = %g: must be > 0", sv_field_label(f), off + k, x);
        if (f == SV_F_THETA && !(x > 0.0 && x <= 1.0))
            return sv_fail(s, SV_ERR_ARG, "theta[%ld] = %g: allowed range (0, 1]", off + k, x);
        if (f == SV_F_ACTIVE && x != 0.0 && x != 1.0)
            return sv_fail(s, SV_ERR_ARG, "active[%ld] = %g: allowed 0 or 1", off + k, x);
    }
    if (n > 0) /* the arrays of an empty phase are NULL */
        memcpy(field_ptr(&s->ph[phase], f) + off, v, sizeof(double) * (size_t)n);
    s->have_rates = 0;
    s->energy_valid = 0;
    return SV_OK;
}

sv_status sv_get_field(const sv_sim *cs, int phase, int f, long off, long n, double *out)
{
    sv_sim *s = (sv_sim *)cs; /* only the error buffer is written */
    if (!s)
        return SV_ERR_ARG;
    sv_status st = field_args(s, phase, f, off, n, out);
    if (st != SV_OK)
        return st;
    const sv_phase *p = &s->ph[phase];
    if (phase == SV_DUST && f == SV_F_THETA) {
        for (long k = 0; k < n; k++)
            out[k] = p->rhohat[off + k] / s->cfg.rho_dust;
        return SV_OK;
    }
    if (n > 0)
        memcpy(out, field_ptr(&s->ph[phase], f) + off, sizeof(double) * (size_t)n);
    return SV_OK;
}
