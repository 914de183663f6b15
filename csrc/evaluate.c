/*
 * evaluate.c -- the rates at the current state (docs/model.md 12): volume fractions, the
 * EOS (20), the thermodynamic and drag fields of the packs (with the hydrostatic wall
 * ghosts of 9), the interaction-set passes (passes.c), the per-particle finishers and
 * the staging of the semi-implicit drag (6.6).
 */
#include <math.h>
#include <string.h>

#include "model/continuity.h"
#include "model/drag.h"
#include "model/eos.h"
#include "model/particle.h"
#include "sv_internal.h"

/* ---------------- evaluation (docs/model.md 12) -------------------------------- */
static void zero_rates(sv_phase *p, int dim)
{
    if (p->n == 0) /* the arrays of an empty phase are NULL */
        return;
    for (int a = 0; a < dim; a++)
        memset(p->a[a], 0, sizeof(double) * (size_t)p->n);
    memset(p->drh, 0, sizeof(double) * (size_t)p->n);
    memset(p->dth, 0, sizeof(double) * (size_t)p->n);
    memset(p->div, 0, sizeof(double) * (size_t)p->n);
}

/* 2.4: clamp the liquid volume fraction to [theta_min, 1]; counts events. */
void sv_theta_clamp(sv_sim *s)
{
    sv_phase *L = &s->ph[SV_LIQUID];
    const double tmin = s->cfg.theta_min;
    long events = 0;
    for (long i = 0; i < L->n; i++) {
        const double th = L->theta[i];
        if (th < tmin || th > 1.0) {
            L->theta[i] = theta_clamp_value(th, tmin);
            events++;
        }
    }
    s->clamp_events += (double)events;
}

/* (20) EOS pass: material density, pressure and the largest sound speed. */
static void liquid_eos(sv_sim *s)
{
    sv_phase *L = &s->ph[SV_LIQUID];
    const sv_config *c = &s->cfg;
    const int pressure = (s->eff & SV_EFF_PRESSURE) != 0;
    double rmax = 0.0;
    const long n = L->n;
    SV_PAR_FOR(s, n > SV_STREAM_MIN, reduction(max : rmax), i, n, {
        const double rho = L->rhohat[i] / L->theta[i];
        L->rho[i] = rho;
        L->p[i] = pressure ? eos_pressure(rho, c->rho0, c->sound_speed, c->gamma) : 0.0;
        if (L->active[i] != 0.0)
            rmax = rho > rmax ? rho : rmax;
    });
    /* c(rho) grows with rho: the largest sound speed is that of the largest density */
    s->cmax = pressure && rmax > 0.0 ? eos_sound_speed(rmax, c->rho0, c->sound_speed, c->gamma)
                                     : 0.0;
    if (pressure)
        s->passes[sv_bit(SV_EFF_PRESSURE)]++;
}

/* Thermodynamic fields of the liquid packs; ghosts get the hydrostatic
 * correction p_g = p_a + rho_a f.(r_g - r_a) and rho_g from the inverse EOS (9).
 * Q, the pressure of L1: theta p with the paper's coupling form (14'), p with the
 * consistent form (14c), whose L2c returns theta_D grad p (docs/model.md 2.11). */
static void fill_liquid_packs(sv_sim *s)
{
    const sv_phase *L = &s->ph[SV_LIQUID];
    const sv_config *c = &s->cfg;
    const int pressure = (s->eff & SV_EFF_PRESSURE) != 0;
    const int drag = (s->eff & SV_EFF_DRAG) != 0;
    const int cons = c->coupling_form == SV_COUPLING_CONSISTENT;
    /* (2.8) the drag coefficients once per particle (a pow each with the Gidaspow laws),
     * not once per pack entry: a periodic image carries its particle's */
    if (drag) {
        const long nl = L->n;
        SV_PAR_FOR(s, nl > SV_STREAM_MIN, , i, nl, {
            const drag_coef dc = drag_coef_of(c, L->theta[i]);
            L->dc[0][i] = dc.A;
            L->dc[1][i] = dc.B;
            L->dc[2][i] = dc.C;
            L->dc[3][i] = dc.re_per_u;
        });
    }
    sv_pack *pk = &s->lpack;
    long n = pk->n;
    SV_PAR_FOR(s, n > SV_STREAM_MIN, , k, n, {
        const long i = pk->id[k];
        pk->rh[k] = L->rhohat[i];
        pk->rho[k] = L->rho[i];
        pk->th[k] = L->theta[i];
        pk->p[k] = L->p[i];
        pk->Q[k] = cons ? L->p[i] : L->theta[i] * L->p[i];
        pk->irh[k] = 1.0 / pk->rh[k];
        pk->V[k] = pk->m[k] * pk->irh[k];
        if (drag) {
            pk->dA[k] = L->dc[0][i];
            pk->dB[k] = L->dc[1][i];
            pk->dC[k] = L->dc[2][i];
            pk->dre[k] = L->dc[3][i];
        }
    });
    if (drag)
        s->passes[sv_bit(SV_EFF_DRAG)]++;
    pk = &s->gpack;
    n = pk->n;
    SV_PAR_FOR(s, n > SV_STREAM_MIN, , k, n, {
        const long i = pk->id[k];
        const double fdr = pk->Q[k]; /* f.(r_g - r_a), stashed by the packing */
        double pg = L->p[i], rg = L->rho[i];
        if (pressure) {
            pg = L->p[i] + L->rho[i] * fdr;
            rg = eos_density(pg, c->rho0, c->sound_speed, c->gamma);
        }
        pk->th[k] = L->theta[i];
        pk->rho[k] = rg;
        pk->rh[k] = L->theta[i] * rg;
        pk->p[k] = pg;
        pk->Q[k] = cons ? pg : L->theta[i] * pg;
        pk->V[k] = pk->m[k] / pk->rh[k];
    });
}

/* The dust pack fields.  p: the liquid pressure at the particle D->p (2.11, consistent
 * form; 0 with the paper's form, where the dust has no pressure), a wall ghost's with
 * the hydrostatic correction of the liquid's ghosts (9): p_g = p_i + rho(p_i) f.(r_g - r_i),
 * f.(r_g - r_i) stashed in Q by the packing (0 for real entries and periodic images).
 * cm: the particle's first-moment renormalisation 1 / M_kk of D2c / L2c (2.11).  cons: the
 * pass of 2.11 ran this evaluation (else p = 0 and cm = 1: nothing stale is packed). */
static void fill_dust_pack(sv_sim *s, sv_pack *pk, int cons)
{
    const sv_phase *D = &s->ph[SV_DUST];
    const sv_config *c = &s->cfg;
    const double inv_rd = 1.0 / s->cfg.rho_dust;
    for (long k = 0; k < pk->n; k++) {
        const long i = pk->id[k];
        const double pt = cons ? D->p[i] : 0.0;
        const double pg = pk->Q[k] != 0.0 && cons
                              ? pt + eos_density(pt, c->rho0, c->sound_speed, c->gamma) * pk->Q[k]
                              : pt;
        pk->rh[k] = D->rhohat[i];
        pk->th[k] = D->rhohat[i] * inv_rd;
        pk->rho[k] = s->cfg.rho_dust;
        pk->irh[k] = 1.0 / pk->rh[k];
        pk->V[k] = pk->m[k] * pk->irh[k];
        pk->p[k] = pg;
        pk->Q[k] = 0.0;
        /* 1 / M_kk is invariant under the axis reflections of the ghosts and the shifts of
         * the images: an entry carries its particle's */
        for (int a = 0; a < 3; a++)
            pk->cm[a][k] = cons ? D->cm[a][i] : 1.0;
    }
}

/* Per-particle finishers after the pair passes: the body force (gravity), the liquid
 * continuity rate (12'), and the maxima used by the time-step limits. */
static void finish_rates(sv_sim *s)
{
    const sv_config *c = &s->cfg;
    const unsigned e = s->eff & s->rate_mask;
    const int dim = c->dim, grav = (e & SV_EFF_GRAVITY) != 0;
    double amax = 0.0, umax = 0.0;
    for (int ph = 0; ph < 2; ph++) {
        sv_phase *p = &s->ph[ph];
        const long n = p->n;
        SV_PAR_FOR(s, n > SV_STREAM_MIN, reduction(max : amax, umax), i, n, {
            if (p->active[i] == 0.0) {
                for (int a = 0; a < dim; a++)
                    p->a[a][i] = 0.0;
                continue;
            }
            double a2 = 0.0, u2 = 0.0;
            for (int a = 0; a < dim; a++) {
                if (grav)
                    p->a[a][i] = body_force(p->a[a][i], c->gravity[a]);
                a2 += p->a[a][i] * p->a[a][i];
                u2 += p->v[a][i] * p->v[a][i];
            }
            amax = a2 > amax ? a2 : amax;
            umax = u2 > umax ? u2 : umax;
        });
        if (grav && p->n > 0)
            s->passes[sv_bit(SV_EFF_GRAVITY)]++;
    }
    sv_phase *L = &s->ph[SV_LIQUID];
    const long nl = (e & SV_EFF_LIQUID_CONTINUITY) ? L->n : 0;
    SV_PAR_FOR(s, nl > SV_STREAM_MIN, , i, nl, {
        L->drh[i] += continuity_rate(L->rhohat[i], L->div[i]); /* (12') */
    });
    s->amax = sqrt(amax);
    s->umax = sqrt(umax);
}


/* non-drag accelerations of the packed entries (implicit drag, 6.6) */
static void store_pack_accelerations(sv_sim *s)
{
    sv_pack *packs[2] = {&s->lpack, &s->dpack};
    for (int k = 0; k < 2; k++) {
        sv_pack *pk = packs[k];
        const sv_phase *p = &s->ph[k];
        const long n = pk->n;
        SV_PAR_FOR(s, n > SV_STREAM_MIN, , e, n, {
            for (int a = 0; a < 3; a++)
                pk->acc[a][e] = a < s->cfg.dim ? p->a[a][pk->id[e]] : 0.0;
        });
    }
}

/* stage 0: ad = a (non-drag); stage 1: ad = a - ad (the drag part) */
static void keep_drag(sv_sim *s, int stage)
{
    for (int ph = 0; ph < 2; ph++) {
        sv_phase *p = &s->ph[ph];
        for (int a = 0; a < s->cfg.dim; a++)
            for (long i = 0; i < p->n; i++)
                p->ad[a][i] = stage ? p->a[a][i] - p->ad[a][i] : p->a[a][i];
    }
}

static void add_stored_drag(sv_sim *s)
{
    for (int ph = 0; ph < 2; ph++) {
        sv_phase *p = &s->ph[ph];
        for (int a = 0; a < s->cfg.dim; a++)
            for (long i = 0; i < p->n; i++)
                if (p->active[i] != 0.0)
                    p->a[a][i] += p->ad[a][i];
    }
    s->passes[sv_bit(SV_EFF_DRAG)]++;
}

sv_status sv_eval(sv_sim *s)
{
    sv_phase *L = &s->ph[SV_LIQUID], *D = &s->ph[SV_DUST];
    /* rate_mask restricts the rate terms (fault attribution); the EOS and the packs
     * always follow the effects of the run */
    const unsigned e = s->eff & s->rate_mask;
    zero_rates(L, s->cfg.dim);
    zero_rates(D, s->cfg.dim);
    if (sv_build_packs(s) != SV_OK)
        return sv_fail(s, SV_ERR_NOMEM, "out of memory building neighbour lists");
    const int dust = s->dpack.ntgt > 0;
    if (D->n > 0 && (e & SV_EFF_DUST_SUMMATION) && dust)
        sv_pass_dust_summation(s);
    if (L->n > 0) {
        if (e & SV_EFF_THETA_SUMMATION)
            sv_pass_theta_summation(s);
        /* the clamp belongs to the run's theta law, not to the terms evaluated: s->eff
         * (a per-effect evaluation must see the EOS of the run) */
        if (s->eff & (SV_EFF_THETA_SUMMATION | SV_EFF_THETA_EVOLUTION))
            sv_theta_clamp(s);
        liquid_eos(s);
        fill_liquid_packs(s);
        /* 2.12: L1c in the difference form where the support is whole (consistent form) */
        const int zo = s->cfg.coupling_form == SV_COUPLING_CONSISTENT && (e & SV_EFF_PRESSURE);
        if (zo)
            for (int a = 0; a < 3; a++)
                memset(L->g0[a], 0, sizeof(double) * (size_t)L->n);
        if (sv_pass_liquid_liquid(s, &s->lpack, 0) != SV_OK)
            return sv_fail(s, SV_ERR_NOMEM, "out of memory for the liquid's pair sums");
        if (s->gpack.n > 0)
            sv_pass_liquid_liquid(s, &s->gpack, 1);
        if (zo)
            sv_pass_liquid_zero_order(s);
    }
    if (D->n > 0) {
        /* 2.11: the liquid pressure at the dust, after the liquid packs (consistent form) */
        const int cons = L->n > 0 && s->cfg.coupling_form == SV_COUPLING_CONSISTENT &&
                         (e & SV_EFF_BUOYANCY) && (s->eff & SV_EFF_PRESSURE);
        if (cons)
            sv_pass_dust_pressure(s);
        fill_dust_pack(s, &s->dpack, cons);
        fill_dust_pack(s, &s->xpack, cons); /* deposited dust: the liquid's sources (passes.c) */
        fill_dust_pack(s, &s->dgpack, cons); /* dust wall ghosts: sources of L2, (19), (22) */
        fill_dust_pack(s, &s->xgpack, cons);
    }
    s->trel_min = INFINITY;
    const int implicit = s->cfg.drag_implicit && (e & SV_EFF_DRAG);
    if (implicit)
        s->eff &= ~(unsigned)SV_EFF_DRAG; /* the explicit passes run without drag */
    if (L->n > 0 && (dust || s->xpack.n > 0) && sv_pass_liquid_dust(s) != SV_OK)
        return sv_fail(s, SV_ERR_NOMEM, "out of memory for the dust's pair sums");
    if (L->n > 0 && dust) {
        sv_pass_dust_liquid(s, &s->lpack, 0);
        if (s->gpack.n > 0)
            sv_pass_dust_liquid(s, &s->gpack, 1);
    }
    if (implicit)
        s->eff |= SV_EFF_DRAG;
    if (dust && (e & SV_EFF_DUST_CONTINUITY) && sv_pass_dust_dust(s) != SV_OK)
        return sv_fail(s, SV_ERR_NOMEM, "out of memory for the dust's pair sums");
    finish_rates(s);
    if (implicit && L->n > 0 && dust) {
        /* 6.6 as a step-averaged kick: at the start of a step (dt_fixed == 0) the drag is
         * averaged over the step from the exact two-body solution with the start-of-step
         * velocities and non-drag accelerations, with dt from the non-drag rates (no drag
         * limit); the second stage of the step adds the same stored drag.  A pair then
         * ends the step at du ξ + da t_rel (1 - ξ), monotonically, for any dt/t_rel. */
        if (s->dt_fixed > 0.0) {
            add_stored_drag(s);
        } else {
            int which;
            const double dt = s->attr_dt > 0.0 ? s->attr_dt : sv_choose_dt(s, &which);
            if (!(dt > 0.0) || !isfinite(dt))
                return sv_fault_raise(s, -1, -1, -1, dt, "no finite time-step limit: set dt_max");
            store_pack_accelerations(s);
            keep_drag(s, 0);
            sv_pass_drag_implicit(s, dt);
            keep_drag(s, 1);
            s->dt_drag = dt;
        }
    }
    s->have_rates = 1;
    return SV_OK;
}

sv_status sv_evaluate(sv_sim *s)
{
    if (!s)
        return SV_ERR_ARG;
    const sv_status st = sv_check_positions(s);
    return st != SV_OK ? st : sv_eval(s);
}

/* the effects that are rate terms (the rest are structural: walls, periodic images,
 * summations, deposition, variable mass) */

sv_status sv_evaluate_effects(sv_sim *s, unsigned effects)
{
    if (!s)
        return SV_ERR_ARG;
    if (effects & ~SV_EFF_ALL)
        return sv_fail(s, SV_ERR_ARG, "effects = 0x%x: unknown effect bits 0x%x", effects,
                       effects & ~SV_EFF_ALL);
    const sv_status pos = sv_check_positions(s);
    if (pos != SV_OK)
        return pos;
    s->rate_mask = (effects & SV_RATE_EFFECTS) | (~0u & ~(unsigned)SV_RATE_EFFECTS);
    const sv_status st = sv_eval(s);
    s->rate_mask = ~0u;
    s->have_rates = 0; /* the next step evaluates all terms again */
    return st;
}
