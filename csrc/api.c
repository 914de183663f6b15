/*
 * api.c -- names (the table of effects, fields), errors, counters, fault info and the
 * test support of the public API (sphval.h).
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "gather.h"
#include "model/kernels.h"
#include "sv_internal.h"

/* sv_fault.contrib has a slot per possible effect bit (the cffi block spells the size
 * out), and the table fits in the mask */
typedef char sv_contrib_size_check[sizeof(((sv_fault *)0)->contrib) ==
                                   SV_MAX_EFFECTS * sizeof(double) ? 1 : -1];
typedef char sv_check_capacity[SV_NEFFECTS <= SV_MAX_EFFECTS ? 1 : -1];

/* ---------------- the table of effects (effects.def) ------------------------ */
/* each public enum constant of sphval.h has the bit of its table row */
#define SV_EFFECT(E, b, name, set, kind, attr)                                      \
    typedef char sv_check_bit_##E[(E) == (1 << (b)) ? 1 : -1];
#include "effects.def"

/* names by bit index; a row out of bit order or a duplicate bit fails the checks
 * above or leaves a NULL slot here, which
 * tests/test_effects_table.py finds through sv_effect_name */
static const char *const effect_names[SV_NEFFECTS] = {
#define SV_EFFECT(E, b, name, set, kind, attr) [b] = name,
#include "effects.def"
};
static const int effect_kinds[SV_NEFFECTS] = {
#define SV_EFFECT(E, b, name, set, kind, attr) [b] = kind,
#include "effects.def"
};

const char *sv_effect_name(int k)
{
    return k >= 0 && k < SV_NEFFECTS && effect_names[k] ? effect_names[k] : "?";
}
int sv_effect_count(void) { return SV_NEFFECTS; }
int sv_effect_is_rate(int k) { return k >= 0 && k < SV_NEFFECTS && effect_kinds[k] == SV_RATE; }
double sv_standard_gravity(void) { return SV_STANDARD_GRAVITY; }

static const char *const field_names[SV_NFIELDS] = {
    "x", "y", "z", "vx", "vy", "vz", "mass", "rhohat", "theta", "active",
    "pressure", "rho", "ax", "ay", "az", "drhohat", "dtheta"};

const char *sv_field_name(int f) { return f >= 0 && f < SV_NFIELDS ? field_names[f] : "?"; }
const char *sv_field_label(int f) { return sv_field_name(f); }

sv_status sv_fail(sv_sim *s, sv_status st, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(s->err, sizeof s->err, fmt, ap);
    va_end(ap);
    return st;
}

const char *sv_error(const sv_sim *s) { return s ? s->err : "no simulation handle"; }

sv_status sv_set_threads(sv_sim *s, int n)
{
    if (!s)
        return SV_ERR_ARG;
    if (n < 1 || n > 1024)
        return sv_fail(s, SV_ERR_ARG, "threads = %d: allowed range 1..1024", n);
    s->nthreads = n;
    return SV_OK;
}

sv_status sv_set_par_threshold(sv_sim *s, long n)
{
    if (!s)
        return SV_ERR_ARG;
    if (n < 0)
        return sv_fail(s, SV_ERR_ARG, "par_threshold = %ld: must be >= 0", n);
    s->par_threshold = n;
    return SV_OK;
}

long sv_par_threshold(const sv_sim *s) { return s ? s->par_threshold : -1; }
unsigned long long sv_split_passes(const sv_sim *s) { return s ? s->split_passes : 0; }

double sv_time(const sv_sim *s) { return s ? s->t : NAN; }
long sv_steps(const sv_sim *s) { return s ? s->step : -1; }

/* The queries below take a const handle; a failure writes only its message. */
sv_status sv_fault_info(const sv_sim *cs, sv_fault *out)
{
    sv_sim *s = (sv_sim *)cs;
    if (!s)
        return SV_ERR_ARG;
    if (!out)
        return sv_fail(s, SV_ERR_ARG, "fault_info: NULL output");
    if (!s->has_fault)
        return sv_fail(s, SV_ERR_STATE, "fault_info: no run-time check has failed");
    *out = s->fault;
    return SV_OK;
}

sv_status sv_counters(const sv_sim *cs, unsigned long long *pairs, unsigned long long *passes,
                      int n)
{
    sv_sim *s = (sv_sim *)cs;
    if (!s)
        return SV_ERR_ARG;
    if (n < 0)
        return sv_fail(s, SV_ERR_ARG, "counters: n = %d must be >= 0", n);
    if (n > 0 && (!pairs || !passes))
        return sv_fail(s, SV_ERR_ARG, "counters: NULL %s for n = %d", pairs ? "passes" : "pairs",
                       n);
    for (int k = 0; k < n && k < SV_NEFFECTS; k++) {
        pairs[k] = s->pairs[k];
        passes[k] = s->passes[k];
    }
    for (int k = SV_NEFFECTS; k < n; k++)
        pairs[k] = passes[k] = 0;
    return SV_OK;
}

/* ---------------- test support ----------------------------------------------
 * Neighbour pairs through the stencil of the pair loops (gather.h). */
sv_status sv_neighbour_pairs(sv_sim *s, int tgt, int src, long cap, long *ti, long *sj,
                             double *dx, double *dy, double *dz, long *npairs)
{
    if (!s)
        return SV_ERR_ARG;
    if (!sv_phase_ok(tgt) || !sv_phase_ok(src))
        return sv_fail(s, SV_ERR_ARG, "phases %d, %d: allowed 0 (liquid) and 1 (dust)", tgt, src);
    if (!npairs || cap < 0 || (cap > 0 && (!ti || !sj || !dx || !dy || !dz)))
        return sv_fail(s, SV_ERR_ARG, "neighbour_pairs: NULL output or negative capacity");
    const sv_status pos = sv_check_positions(s);
    if (pos != SV_OK)
        return pos;
    if (sv_build_packs(s) != SV_OK)
        return sv_fail(s, SV_ERR_NOMEM, "out of memory building neighbour lists");
    s->have_rates = 0;
    const sv_pack *T = tgt == SV_LIQUID ? &s->lpack : &s->dpack;
    const sv_pack *S = src == SV_LIQUID ? &s->lpack : &s->dpack;
    const double supp2 = 4.0 * s->cfg.h * s->cfg.h;
    long np = 0;
    for (long k = 0; k < T->ntgt; k++) {
        const long ia = T->tgt[k];
        long r0[SV_MAX_RANGES], r1[SV_MAX_RANGES];
        const int nr = stencil_ranges(s, S, T->x[0][ia], T->x[1][ia], T->x[2][ia], s->cfg.dim,
                                      r0, r1);
        for (int q = 0; q < nr; q++)
            for (long j = r0[q]; j < r1[q]; j++) {
                if (T == S && j == ia)
                    continue;
                const double ddx = T->x[0][ia] - S->x[0][j], ddy = T->x[1][ia] - S->x[1][j];
                const double ddz = T->x[2][ia] - S->x[2][j];
                if (ddx * ddx + ddy * ddy + ddz * ddz >= supp2)
                    continue;
                if (np < cap) {
                    ti[np] = T->id[ia];
                    sj[np] = S->id[j];
                    dx[np] = ddx;
                    dy[np] = ddy;
                    dz[np] = ddz;
                }
                np++;
            }
    }
    *npairs = np;
    return SV_OK;
}

sv_status sv_kernel_eval(int dim, double h, long n, const double *r, double *w, double *dw,
                         double *d)
{
    if ((dim != 2 && dim != 3) || !(h > 0.0) || !isfinite(h) || n < 0)
        return SV_ERR_ARG;
    if (n > 0 && (!r || !w || !dw || !d))
        return SV_ERR_ARG;
    const double an = kernel_wendland_norm(dim, h), bn = kernel_drag_norm(dim, h);
    const double inv_h = 1.0 / h;
    for (long k = 0; k < n; k++) {
        const double rr = fabs(r[k]);
        const double t = kernel_t(rr * rr, inv_h);
        w[k] = an * kernel_w_shape(t);
        /* dW/dr = F r */
        dw[k] = an * kernel_f_shape(t, inv_h * inv_h) * rr;
        d[k] = bn * kernel_d_over_r2_shape(t, inv_h * inv_h) * rr * rr;
    }
    return SV_OK;
}
