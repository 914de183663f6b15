/*
 * config.c -- the configuration: defaults (the only copy of the default values; Python
 * reads them through sv_config_default), validation, and the creation of a simulation
 * from it (derived effect bits, the neighbour-cell grid).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sv_internal.h"

void sv_config_default(sv_config *c, int dim)
{
    memset(c, 0, sizeof *c);
    c->dim = dim;
    c->h = 0.0;
    c->gravity[1] = -SV_STANDARD_GRAVITY;
    c->effects = SV_EFF_LIQUID_CONTINUITY | SV_EFF_PRESSURE | SV_EFF_ARTVISC | SV_EFF_GRAVITY;
    c->rho0 = 1000.0;
    c->sound_speed = 32.0;
    c->gamma = 7.0;
    c->alpha_av = 0.01;
    c->mu = 1.0e-3;
    c->delta = 0.1;
    c->rho_dust = 2650.0;
    c->grain_diameter = 0.26e-3;
    c->drag_law = SV_DRAG_GIDASPOW_PAPER;
    c->drag_k = 0.0;
    c->theta_min = 0.36;
    c->deposit_level = NAN;
    c->integrator = SV_INTEGRATOR_MIDPOINT;
    c->c_cfl = 0.25;
    c->c_force = 0.25;
    c->c_visc = 0.125;
    c->c_drag = 0.3;
    c->dt_max = INFINITY;
    c->dt_floor = 0.0;
    c->rho_rel_max = 0.3;
    c->energy_factor = 5.0;
}

static int finite_pos(double x) { return isfinite(x) && x > 0.0; }

/* Allowed ranges of the physical parameters: generous bounds on physically meaningful
 * values (the scene schema of sphval/scene.py is stricter), so that no finite but absurd
 * value (1e308, 1e-300) overflows a product or a time-step limit.  SI units. */
#define SV_COORD_MAX 1e12      /* |lo|, |hi| of the domain, m                     */
#define SV_PERIODIC_MIN_H 0.01 /* periodic width >= this times h (<= 201 images)  */
#define SV_RHO_MIN 1e-6        /* rho0, rho_dust, kg/m^3                           */
#define SV_RHO_MAX 1e6
#define SV_RHO_DUST_MAX 1e18   /* the dusty-gas limit rho_D >> rhohat_D (theta_D -> 0,
                                  tests/test_coupling.py: 1e12 rhohat_D)            */
#define SV_SOUND_MIN 1e-6      /* sound_speed, m/s                                 */
#define SV_SOUND_MAX 1e6
#define SV_GAMMA_MAX 100.0
#define SV_COEF_MAX 100.0      /* alpha_av, delta                                  */
#define SV_MU_MAX 1e6          /* Pa s                                             */
#define SV_GRAIN_MIN 1e-9      /* grain_diameter, m                                */
#define SV_GRAIN_MAX 10.0
#define SV_DRAG_K_MAX 1e12     /* kg/(m^3 s)                                       */
#define SV_GRAVITY_MAX 1e5     /* |gravity[a]|, m/s^2                              */
#define SV_DT_MIN 1e-15        /* dt_max, s                                        */
#define SV_DT_FLOOR_MAX 1e6    /* dt_floor, s                                      */
#define SV_RHO_REL_MIN 1e-9    /* rho_rel_max                                      */
#define SV_RHO_REL_MAX 1e3
#define SV_ENERGY_FACTOR_MAX 1e12

/* Validate a configuration; writes a message naming the parameter and what is allowed. */
int sv_config_check(const sv_config *c, char *err, size_t n)
{
#define BAD(...) do { snprintf(err, n, __VA_ARGS__); return 0; } while (0)
/* key = value outside [lo, hi] (NaN included) */
#define RANGE(key, v, lo, hi)                                                       \
    do {                                                                            \
        if (!((v) >= (lo) && (v) <= (hi)))                                          \
            BAD("%s = %g: allowed range [%g, %g]", key, (double)(v), (double)(lo),  \
                (double)(hi));                                                      \
    } while (0)
    if (c->dim != 2 && c->dim != 3)
        BAD("dim = %d: allowed values are 2 and 3", c->dim);
    if (!finite_pos(c->h))
        BAD("h = %g: the smoothing length must be finite and > 0", c->h);
    double extent = 0.0;
    for (int a = 0; a < c->dim; a++) {
        if (!isfinite(c->lo[a]) || !isfinite(c->hi[a]) || !(c->hi[a] > c->lo[a]))
            BAD("domain axis %d: lo = %g, hi = %g; need finite lo < hi", a, c->lo[a], c->hi[a]);
        if (!(fabs(c->lo[a]) <= SV_COORD_MAX && fabs(c->hi[a]) <= SV_COORD_MAX))
            BAD("domain axis %d: lo = %g, hi = %g; allowed |lo|, |hi| <= %g m", a, c->lo[a],
                c->hi[a], SV_COORD_MAX);
        if (c->periodic[a] && (c->wall_lo[a] || c->wall_hi[a]))
            BAD("axis %d is periodic and has a wall: choose one", a);
        if ((c->hi[a] - c->lo[a]) / (2.0 * c->h) > 1e7)
            BAD("domain axis %d is %g smoothing lengths long: at most 2e7 allowed", a,
                (c->hi[a] - c->lo[a]) / c->h);
        if (c->periodic[a] && c->hi[a] - c->lo[a] < SV_PERIODIC_MIN_H * c->h)
            BAD("periodic width %g of axis %d with h = %g: allowed >= %g h (the images of a "
                "particle within 2h)", c->hi[a] - c->lo[a], a, c->h, SV_PERIODIC_MIN_H);
        extent = fmax(extent, c->hi[a] - c->lo[a]);
    }
    if (c->h > extent)
        BAD("h = %g: allowed range (0, %g] (the largest domain extent)", c->h, extent);
    if (c->dim == 2 && (c->periodic[2] || c->wall_lo[2] || c->wall_hi[2]))
        BAD("dim = 2: axis 2 (z) can have neither walls nor periodicity");
    if (c->effects & ~SV_EFF_ALL)
        BAD("effects = 0x%x: unknown effect bits 0x%x", c->effects, c->effects & ~SV_EFF_ALL);
    if ((c->effects & SV_EFF_THETA_EVOLUTION) && (c->effects & SV_EFF_THETA_SUMMATION))
        BAD("effects theta-evolution and theta-summation contradict each other: choose one");
    if ((c->effects & SV_EFF_DUST_CONTINUITY) && (c->effects & SV_EFF_DUST_SUMMATION))
        BAD("effects dust-continuity and dust-summation contradict each other: choose one");
    RANGE("rho0", c->rho0, SV_RHO_MIN, SV_RHO_MAX);
    RANGE("sound_speed", c->sound_speed, SV_SOUND_MIN, SV_SOUND_MAX);
    RANGE("gamma", c->gamma, 1.0, SV_GAMMA_MAX);
    RANGE("alpha_av", c->alpha_av, 0.0, SV_COEF_MAX);
    RANGE("mu", c->mu, 0.0, SV_MU_MAX);
    if ((c->effects & SV_EFF_LAMINAR) && c->mu <= 0.0)
        BAD("mu = %g: must be > 0 with laminar viscosity", c->mu);
    RANGE("delta", c->delta, 0.0, SV_COEF_MAX);
    RANGE("rho_dust", c->rho_dust, SV_RHO_MIN, SV_RHO_DUST_MAX);
    RANGE("grain_diameter", c->grain_diameter, SV_GRAIN_MIN, SV_GRAIN_MAX);
    if (c->drag_law < 0 || c->drag_law > 2)
        BAD("drag_law = %d: allowed 0 (gidaspow-paper), 1 (gidaspow-standard), 2 (constant)",
            c->drag_law);
    if (c->drag_blend != 0 && c->drag_blend != 1)
        BAD("drag_blend = %d: allowed 0 or 1", c->drag_blend);
    RANGE("drag_k", c->drag_k, 0.0, SV_DRAG_K_MAX);
    if (c->drag_law == SV_DRAG_CONSTANT && (c->effects & SV_EFF_DRAG) && c->drag_k <= 0.0)
        BAD("drag_k = %g: must be > 0 for the constant drag law", c->drag_k);
    if (c->drag_implicit != 0 && c->drag_implicit != 1)
        BAD("drag_implicit = %d: allowed 0 or 1", c->drag_implicit);
    if (c->coupling_form != SV_COUPLING_PAPER && c->coupling_form != SV_COUPLING_CONSISTENT)
        BAD("coupling_form = %d: allowed 0 (paper) or 1 (consistent)", c->coupling_form);
    if (c->drag_implicit && c->integrator != SV_INTEGRATOR_MIDPOINT)
        BAD("implicit drag needs the midpoint integrator (its step size is fixed before the "
            "drag of both stages is evaluated)");
    if (!(c->theta_min > 0.0 && c->theta_min < 1.0))
        BAD("theta_min = %g: allowed range (0, 1)", c->theta_min);
    if ((c->effects & SV_EFF_DEPOSITION) && !isnan(c->deposit_level) && !isfinite(c->deposit_level))
        BAD("deposit_level = %g: must be finite (or NaN for the bottom of the domain)",
            c->deposit_level);
    if (c->integrator != SV_INTEGRATOR_PEC && c->integrator != SV_INTEGRATOR_MIDPOINT)
        BAD("integrator = %d: allowed 0 (pec) and 1 (midpoint)", c->integrator);
    if (!(c->c_cfl > 0.0 && c->c_cfl <= 1.0))
        BAD("c_cfl = %g: allowed range (0, 1]", c->c_cfl);
    if (!(c->c_force > 0.0 && c->c_force <= 1.0))
        BAD("c_force = %g: allowed range (0, 1]", c->c_force);
    if (!(c->c_visc > 0.0 && c->c_visc <= 1.0))
        BAD("c_visc = %g: allowed range (0, 1]", c->c_visc);
    /* > 1 (up to infinity: no drag limit) is allowed for stability studies of explicit
     * drag (sphval stability); 0.3 is the safe default of docs/model.md 7.1 */
    if (!(c->c_drag > 0.0))
        BAD("c_drag = %g: allowed > 0 (inf: no drag limit)", c->c_drag);
    RANGE("dt_max", c->dt_max, SV_DT_MIN, INFINITY); /* inf: no bound */
    RANGE("dt_floor", c->dt_floor, 0.0, SV_DT_FLOOR_MAX);
    RANGE("rho_rel_max", c->rho_rel_max, SV_RHO_REL_MIN, SV_RHO_REL_MAX);
    RANGE("energy_factor", c->energy_factor, 0.0, SV_ENERGY_FACTOR_MAX); /* 0: check off */
    for (int a = 0; a < 3; a++)
        if (!(fabs(c->gravity[a]) <= SV_GRAVITY_MAX))
            BAD("gravity[%d] = %g: allowed range [%g, %g] m/s^2", a, c->gravity[a],
                -SV_GRAVITY_MAX, SV_GRAVITY_MAX);
    return 1;
#undef RANGE
#undef BAD
}

void sv_destroy(sv_sim *s)
{
    if (!s)
        return;
    sv_phase_free(&s->ph[0]);
    sv_phase_free(&s->ph[1]);
    sv_pack_free(&s->lpack);
    sv_pack_free(&s->gpack);
    sv_pack_free(&s->dpack);
    sv_pack_free(&s->xpack);
    sv_pack_free(&s->dgpack);
    sv_pack_free(&s->xgpack);
    sv_images_free(&s->img);
    free(s->cursor);
    for (int k = 0; k < SV_SYM_ACC; k++)
        sv_release(s->sacc[k]);
    free(s);
}

sv_status sv_create(const sv_config *cfg, sv_sim **out, char *err, size_t errlen)
{
    char local[256];
    if (!err || errlen == 0) {
        err = local;
        errlen = sizeof local;
    }
    err[0] = '\0';
    if (!out) {
        snprintf(err, errlen, "out: NULL pointer for the new simulation");
        return SV_ERR_ARG;
    }
    *out = NULL;
    if (!cfg) {
        snprintf(err, errlen, "cfg: NULL configuration");
        return SV_ERR_ARG;
    }
    if (!sv_config_check(cfg, err, errlen))
        return SV_ERR_ARG;
    sv_sim *s = calloc(1, sizeof *s);
    if (!s) {
        snprintf(err, errlen, "out of memory creating the simulation");
        return SV_ERR_NOMEM;
    }
    s->cfg = *cfg;
    s->nthreads = 1;
    s->par_threshold = PAR_THRESHOLD;
    sv_config *c = &s->cfg;
    if (c->dim == 2) {
        c->lo[2] = c->hi[2] = 0.0;
        c->gravity[2] = 0.0;
    }
    s->eff = c->effects | SV_EFF_LIQUID_CONTINUITY;
    s->eff &= ~(unsigned)(SV_EFF_WALLS | SV_EFF_PERIODIC);
    for (int a = 0; a < c->dim; a++) {
        if (c->wall_lo[a] || c->wall_hi[a])
            s->eff |= SV_EFF_WALLS;
        if (c->periodic[a])
            s->eff |= SV_EFF_PERIODIC;
    }
    if (!(s->eff & SV_EFF_GRAVITY))
        c->gravity[0] = c->gravity[1] = c->gravity[2] = 0.0;
    if (isnan(c->deposit_level))
        c->deposit_level = c->lo[1];
    long ncell = 1;
    for (int a = 0; a < 3; a++) {
        if (a < c->dim) {
            /* cells at least 2h / split wide; the stencil spans split cells each side */
            const long split = a == 0 ? SV_CELL_SPLIT_X : SV_CELL_SPLIT_YZ;
            const double ext = c->hi[a] - c->lo[a] + 4.0 * c->h;
            long k = (long)floor(ext / (2.0 * c->h / (double)split));
            s->nc[a] = k > 1 ? k : 1;
            s->ks[a] = split;
            s->cell_lo[a] = c->lo[a] - 2.0 * c->h;
            s->inv_cs[a] = (double)s->nc[a] / ext;
        } else {
            s->nc[a] = 1;
            s->ks[a] = 0;
            s->cell_lo[a] = 0.0;
            s->inv_cs[a] = 0.0;
        }
        if (ncell > 200000000L / s->nc[a]) {
            snprintf(err, errlen, "domain/h gives more than 2e8 neighbour cells: enlarge h "
                                  "or shrink the domain");
            free(s);
            return SV_ERR_ARG;
        }
        ncell *= s->nc[a];
    }
    s->ncell = ncell;
    s->cursor = malloc(sizeof(long) * (size_t)(2 * ncell + 1)); /* two-block packs */
    if (!s->cursor) {
        free(s);
        snprintf(err, errlen, "out of memory for %ld neighbour cells", ncell);
        return SV_ERR_NOMEM;
    }
    s->trel_min = INFINITY;
    s->rate_mask = ~0u;
    *out = s;
    return SV_OK;
}
