/*
 * sim.c -- simulation handle, evaluation of the rates (physics.md 12), time
 * integration (7), run-time checks, diagnostics and the public API.
 */
#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "kernels.h"
#include "sv_internal.h"
#include "terms.h"

#define SV_EFF_ALL ((1u << SV_NEFFECTS) - 1u)

/* sv_fault.contrib has one slot per effect (the cffi block spells the size out) */
typedef char sv_contrib_size_check[sizeof(((sv_fault *)0)->contrib) ==
                                   SV_NEFFECTS * sizeof(double) ? 1 : -1];

static const char *const effect_names[SV_NEFFECTS] = {
    "liquid-continuity", "pressure",       "artificial-viscosity", "laminar-viscosity",
    "gravity",           "walls",          "dust-continuity",      "dust-summation",
    "buoyancy",          "drag",           "theta-evolution",      "theta-summation",
    "variable-mass",     "deposition",     "periodic",             "density-diffusion"};

static const char *const field_names[SV_NFIELDS] = {
    "x", "y", "z", "vx", "vy", "vz", "mass", "rhohat", "theta", "active",
    "pressure", "rho", "ax", "ay", "az", "drhohat", "dtheta"};

const char *sv_effect_name(int k) { return k >= 0 && k < SV_NEFFECTS ? effect_names[k] : "?"; }
const char *sv_field_name(int f) { return f >= 0 && f < SV_NFIELDS ? field_names[f] : "?"; }

sv_status sv_fail(sv_sim *s, sv_status st, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(s->err, sizeof s->err, fmt, ap);
    va_end(ap);
    return st;
}

const char *sv_error(const sv_sim *s) { return s ? s->err : "no simulation handle"; }

void sv_config_default(sv_config *c, int dim)
{
    memset(c, 0, sizeof *c);
    c->dim = dim;
    c->h = 0.0;
    c->gravity[1] = -9.81;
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

/* Validate a configuration; writes a message naming the parameter and what is allowed. */
static int config_check(const sv_config *c, char *err, size_t n)
{
#define BAD(...) do { snprintf(err, n, __VA_ARGS__); return 0; } while (0)
    if (c->dim != 2 && c->dim != 3)
        BAD("dim = %d: allowed values are 2 and 3", c->dim);
    if (!finite_pos(c->h))
        BAD("h = %g: the smoothing length must be finite and > 0", c->h);
    for (int a = 0; a < c->dim; a++) {
        if (!isfinite(c->lo[a]) || !isfinite(c->hi[a]) || !(c->hi[a] > c->lo[a]))
            BAD("domain axis %d: lo = %g, hi = %g; need finite lo < hi", a, c->lo[a], c->hi[a]);
        if (c->periodic[a] && (c->wall_lo[a] || c->wall_hi[a]))
            BAD("axis %d is periodic and has a wall: choose one", a);
        if ((c->hi[a] - c->lo[a]) / (2.0 * c->h) > 1e7)
            BAD("domain axis %d is %g smoothing lengths long: at most 2e7 allowed", a,
                (c->hi[a] - c->lo[a]) / c->h);
    }
    if (c->dim == 2 && (c->periodic[2] || c->wall_lo[2] || c->wall_hi[2]))
        BAD("dim = 2: axis 2 (z) can have neither walls nor periodicity");
    if (c->effects & ~SV_EFF_ALL)
        BAD("effects = 0x%x: unknown effect bits 0x%x", c->effects, c->effects & ~SV_EFF_ALL);
    if ((c->effects & SV_EFF_THETA_EVOLUTION) && (c->effects & SV_EFF_THETA_SUMMATION))
        BAD("effects theta-evolution and theta-summation contradict each other: choose one");
    if ((c->effects & SV_EFF_DUST_CONTINUITY) && (c->effects & SV_EFF_DUST_SUMMATION))
        BAD("effects dust-continuity and dust-summation contradict each other: choose one");
    if (!finite_pos(c->rho0))
        BAD("rho0 = %g: must be finite and > 0", c->rho0);
    if (!finite_pos(c->sound_speed))
        BAD("sound_speed = %g: must be finite and > 0", c->sound_speed);
    if (!isfinite(c->gamma) || c->gamma < 1.0)
        BAD("gamma = %g: must be finite and >= 1", c->gamma);
    if (!isfinite(c->alpha_av) || c->alpha_av < 0.0)
        BAD("alpha_av = %g: must be finite and >= 0", c->alpha_av);
    if (!isfinite(c->mu) || c->mu < 0.0 || ((c->effects & SV_EFF_LAMINAR) && c->mu <= 0.0))
        BAD("mu = %g: must be finite and >= 0 (> 0 with laminar viscosity)", c->mu);
    if (!isfinite(c->delta) || c->delta < 0.0)
        BAD("delta = %g: must be finite and >= 0", c->delta);
    if (!finite_pos(c->rho_dust))
        BAD("rho_dust = %g: must be finite and > 0", c->rho_dust);
    if (!finite_pos(c->grain_diameter))
        BAD("grain_diameter = %g: must be finite and > 0", c->grain_diameter);
    if (c->drag_law < 0 || c->drag_law > 2)
        BAD("drag_law = %d: allowed 0 (gidaspow-paper), 1 (gidaspow-standard), 2 (constant)",
            c->drag_law);
    if (c->drag_blend != 0 && c->drag_blend != 1)
        BAD("drag_blend = %d: allowed 0 or 1", c->drag_blend);
    if (!isfinite(c->drag_k) || c->drag_k < 0.0 ||
        (c->drag_law == SV_DRAG_CONSTANT && (c->effects & SV_EFF_DRAG) && c->drag_k <= 0.0))
        BAD("drag_k = %g: must be finite and > 0 for the constant drag law", c->drag_k);
    if (c->drag_implicit != 0 && c->drag_implicit != 1)
        BAD("drag_implicit = %d: allowed 0 or 1", c->drag_implicit);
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
     * drag (sphval stability); 0.3 is the safe default of physics.md 7.1 */
    if (!(c->c_drag > 0.0))
        BAD("c_drag = %g: allowed > 0 (inf: no drag limit)", c->c_drag);
    if (!(c->dt_max > 0.0))
        BAD("dt_max = %g: must be > 0 (may be infinite)", c->dt_max);
    if (!isfinite(c->dt_floor) || c->dt_floor < 0.0)
        BAD("dt_floor = %g: must be finite and >= 0", c->dt_floor);
    if (!(c->rho_rel_max > 0.0))
        BAD("rho_rel_max = %g: must be > 0", c->rho_rel_max);
    if (!isfinite(c->energy_factor) || c->energy_factor < 0.0)
        BAD("energy_factor = %g: must be finite and >= 0 (0 switches the energy check off)",
            c->energy_factor);
    for (int a = 0; a < 3; a++)
        if (!isfinite(c->gravity[a]))
            BAD("gravity[%d] = %g: must be finite", a, c->gravity[a]);
    return 1;
#undef BAD
}

static void phase_free(sv_phase *p)
{
    for (int a = 0; a < 3; a++) {
        free(p->x[a]); free(p->v[a]); free(p->a[a]); free(p->x0[a]); free(p->v0[a]);
        free(p->ad[a]);
    }
    free(p->mass); free(p->rhohat); free(p->theta); free(p->active); free(p->rho); free(p->p);
    free(p->drh); free(p->dth); free(p->div); free(p->rh0); free(p->th0); free(p->m0);
    free(p->ac0);
    memset(p, 0, sizeof *p);
}

void sv_destroy(sv_sim *s)
{
    if (!s)
        return;
    phase_free(&s->ph[0]);
    phase_free(&s->ph[1]);
    sv_pack_free(&s->lpack);
    sv_pack_free(&s->gpack);
    sv_pack_free(&s->dpack);
    sv_pack_free(&s->xpack);
    sv_images_free(&s->img);
    free(s->cursor);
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
    if (!config_check(cfg, err, errlen))
        return SV_ERR_ARG;
    sv_sim *s = calloc(1, sizeof *s);
    if (!s) {
        snprintf(err, errlen, "out of memory creating the simulation");
        return SV_ERR_NOMEM;
    }
    s->cfg = *cfg;
    s->nthreads = 1;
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
            const double ext = c->hi[a] - c->lo[a] + 4.0 * c->h;
            long k = (long)floor(ext / (2.0 * c->h));
            s->nc[a] = k > 1 ? k : 1;
            s->cell_lo[a] = c->lo[a] - 2.0 * c->h;
            s->inv_cs[a] = (double)s->nc[a] / ext;
        } else {
            s->nc[a] = 1;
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
    s->cursor = malloc(sizeof(long) * (size_t)(ncell + 1));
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

sv_status sv_set_threads(sv_sim *s, int n)
{
    if (!s)
        return SV_ERR_ARG;
    if (n < 1 || n > 1024)
        return sv_fail(s, SV_ERR_ARG, "threads = %d: allowed range 1..1024", n);
    s->nthreads = n;
    return SV_OK;
}

/* ---------------- particle storage ----------------------------------------- */
static sv_status phase_grow(sv_phase *p, long cap)
{
    double **slots[] = {&p->x[0], &p->x[1], &p->x[2], &p->v[0], &p->v[1], &p->v[2],
                        &p->mass, &p->rhohat, &p->theta, &p->active, &p->rho, &p->p,
                        &p->a[0], &p->a[1], &p->a[2], &p->drh, &p->dth, &p->div,
                        &p->x0[0], &p->x0[1], &p->x0[2], &p->v0[0], &p->v0[1], &p->v0[2],
                        &p->rh0, &p->th0, &p->m0, &p->ad[0], &p->ad[1], &p->ad[2],
                        &p->ac0};
    const int ns = (int)(sizeof slots / sizeof slots[0]);
    double *fresh[sizeof slots / sizeof slots[0]];
    for (int k = 0; k < ns; k++) {
        fresh[k] = calloc((size_t)cap, sizeof(double));
        if (!fresh[k]) {
            for (int q = 0; q < k; q++)
                free(fresh[q]);
            return SV_ERR_NOMEM;
        }
        if (p->n > 0)
            memcpy(fresh[k], *slots[k], sizeof(double) * (size_t)p->n);
    }
    for (int k = 0; k < ns; k++) {
        free(*slots[k]);
        *slots[k] = fresh[k];
    }
    p->cap = cap;
    return SV_OK;
}

static int phase_ok(const sv_sim *s, int phase) { (void)s; return phase == SV_LIQUID || phase == SV_DUST; }

sv_status sv_add_particles(sv_sim *s, int phase, long n)
{
    if (!s)
        return SV_ERR_ARG;
    if (!phase_ok(s, phase))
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
    if (!phase_ok(s, phase))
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
    if (!s || !phase_ok(s, phase))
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
    if (!phase_ok(s, phase))
        return sv_fail(s, SV_ERR_ARG, "phase = %d: allowed 0 (liquid) and 1 (dust)", phase);
    if (f < 0 || f >= SV_NFIELDS)
        return sv_fail(s, SV_ERR_ARG, "field = %d: allowed 0..%d", f, SV_NFIELDS - 1);
    if (s->cfg.dim == 2 && (f == SV_F_Z || f == SV_F_VZ || f == SV_F_AZ))
        return sv_fail(s, SV_ERR_ARG, "field %s does not exist in 2D", field_names[f]);
    const long np = s->ph[phase].n;
    if (off < 0 || n < 0 || off > np || n > np - off)
        return sv_fail(s, SV_ERR_ARG, "range [%ld, %ld) of %s: the phase has %ld particles", off,
                       off + n, field_names[f], np);
    if (n > 0 && !buf)
        return sv_fail(s, SV_ERR_ARG, "NULL buffer for field %s", field_names[f]);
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
        return sv_fail(s, SV_ERR_ARG, "field %s is derived and read-only", field_names[f]);
    if (phase == SV_DUST && f == SV_F_THETA)
        return sv_fail(s, SV_ERR_ARG, "dust theta is derived (rhohat / rho_dust): set rhohat");
    for (long k = 0; k < n; k++) {
        const double x = v[k];
        if (!isfinite(x))
            return sv_fail(s, SV_ERR_ARG, "%s[%ld] = %g: values must be finite", field_names[f],
                           off + k, x);
        if ((f == SV_F_MASS || f == SV_F_RHOHAT) && !(x > 0.0))
            return sv_fail(s, SV_ERR_ARG, "%s[%ld] = %g: must be > 0", field_names[f], off + k, x);
        if (f == SV_F_THETA && !(x > 0.0 && x <= 1.0))
            return sv_fail(s, SV_ERR_ARG, "theta[%ld] = %g: allowed range (0, 1]", off + k, x);
        if (f == SV_F_ACTIVE && x != 0.0 && x != 1.0)
            return sv_fail(s, SV_ERR_ARG, "active[%ld] = %g: allowed 0 or 1", off + k, x);
    }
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
    memcpy(out, field_ptr(&s->ph[phase], f) + off, sizeof(double) * (size_t)n);
    return SV_OK;
}

/* ---------------- evaluation (physics.md 12) -------------------------------- */
static void zero_rates(sv_phase *p, int dim)
{
    for (int a = 0; a < dim; a++)
        memset(p->a[a], 0, sizeof(double) * (size_t)p->n);
    memset(p->drh, 0, sizeof(double) * (size_t)p->n);
    memset(p->dth, 0, sizeof(double) * (size_t)p->n);
    memset(p->div, 0, sizeof(double) * (size_t)p->n);
}

/* 2.4: clamp the liquid volume fraction to [theta_min, 1]; counts events. */
static void theta_clamp(sv_sim *s)
{
    sv_phase *L = &s->ph[SV_LIQUID];
    const double tmin = s->cfg.theta_min;
    long events = 0;
    for (long i = 0; i < L->n; i++) {
        const double th = L->theta[i];
        if (th < tmin || th > 1.0) {
            L->theta[i] = th < tmin ? tmin : 1.0;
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
#pragma omp parallel for schedule(static) reduction(max : rmax) if (n > 4096) num_threads(s->nthreads)
    for (long i = 0; i < n; i++) {
        const double rho = L->rhohat[i] / L->theta[i];
        L->rho[i] = rho;
        L->p[i] = pressure ? eos_pressure(rho, c->rho0, c->sound_speed, c->gamma) : 0.0;
        if (L->active[i] != 0.0)
            rmax = rho > rmax ? rho : rmax;
    }
    /* c(rho) grows with rho: the largest sound speed is that of the largest density */
    s->cmax = pressure && rmax > 0.0 ? eos_sound_speed(rmax, c->rho0, c->sound_speed, c->gamma)
                                     : 0.0;
    if (pressure)
        s->passes[sv_bit(SV_EFF_PRESSURE)]++;
}

/* Thermodynamic fields of the liquid packs; ghosts get the hydrostatic
 * correction p_g = p_a + rho_a f.(r_g - r_a) and rho_g from the inverse EOS (9). */
static void fill_liquid_packs(sv_sim *s)
{
    const sv_phase *L = &s->ph[SV_LIQUID];
    const sv_config *c = &s->cfg;
    const int pressure = (s->eff & SV_EFF_PRESSURE) != 0;
    const int drag = (s->eff & SV_EFF_DRAG) != 0;
    sv_pack *pk = &s->lpack;
    long n = pk->n;
#pragma omp parallel for schedule(static) if (n > 4096) num_threads(s->nthreads)
    for (long k = 0; k < n; k++) {
        const long i = pk->id[k];
        pk->rh[k] = L->rhohat[i];
        pk->rho[k] = L->rho[i];
        pk->th[k] = L->theta[i];
        pk->p[k] = L->p[i];
        pk->Q[k] = L->theta[i] * L->p[i];
        pk->irh[k] = 1.0 / pk->rh[k];
        pk->V[k] = pk->m[k] * pk->irh[k];
        if (drag) {
            drag_coef dc;
            if (c->drag_law == SV_DRAG_GIDASPOW_PAPER)
                dc = drag_coef_paper(L->theta[i], c->rho0, c->mu, c->grain_diameter, c->drag_blend);
            else if (c->drag_law == SV_DRAG_GIDASPOW_STANDARD)
                dc = drag_coef_standard(L->theta[i], c->rho0, c->mu, c->grain_diameter,
                                        c->drag_blend);
            else {
                dc.A = c->drag_k;
                dc.B = dc.C = dc.re_per_u = 0.0;
            }
            pk->dA[k] = dc.A;
            pk->dB[k] = dc.B;
            pk->dC[k] = dc.C;
            pk->dre[k] = dc.re_per_u;
        }
    }
    if (drag)
        s->passes[sv_bit(SV_EFF_DRAG)]++;
    pk = &s->gpack;
    n = pk->n;
#pragma omp parallel for schedule(static) if (n > 4096) num_threads(s->nthreads)
    for (long k = 0; k < n; k++) {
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
        pk->Q[k] = L->theta[i] * pg;
        pk->V[k] = pk->m[k] / pk->rh[k];
    }
}

static void fill_dust_pack(sv_sim *s)
{
    const sv_phase *D = &s->ph[SV_DUST];
    sv_pack *pk = &s->dpack;
    const double inv_rd = 1.0 / s->cfg.rho_dust;
    for (long k = 0; k < pk->n; k++) {
        const long i = pk->id[k];
        pk->rh[k] = D->rhohat[i];
        pk->th[k] = D->rhohat[i] * inv_rd;
        pk->rho[k] = s->cfg.rho_dust;
        pk->irh[k] = 1.0 / pk->rh[k];
        pk->V[k] = pk->m[k] * pk->irh[k];
        pk->p[k] = pk->Q[k] = 0.0;
    }
}

/* gravity pass and the maxima used by the time-step limits */
static void finish_rates(sv_sim *s)
{
    const sv_config *c = &s->cfg;
    const unsigned e = s->eff & s->rate_mask;
    const int dim = c->dim, grav = (e & SV_EFF_GRAVITY) != 0;
    double amax = 0.0, umax = 0.0;
    for (int ph = 0; ph < 2; ph++) {
        sv_phase *p = &s->ph[ph];
        const long n = p->n;
#pragma omp parallel for schedule(static) reduction(max : amax, umax) if (n > 4096) num_threads(s->nthreads)
        for (long i = 0; i < n; i++) {
            if (p->active[i] == 0.0) {
                for (int a = 0; a < dim; a++)
                    p->a[a][i] = 0.0;
                continue;
            }
            double a2 = 0.0, u2 = 0.0;
            for (int a = 0; a < dim; a++) {
                if (grav)
                    p->a[a][i] += c->gravity[a];
                a2 += p->a[a][i] * p->a[a][i];
                u2 += p->v[a][i] * p->v[a][i];
            }
            amax = a2 > amax ? a2 : amax;
            umax = u2 > umax ? u2 : umax;
        }
        if (grav && p->n > 0)
            s->passes[sv_bit(SV_EFF_GRAVITY)]++;
    }
    sv_phase *L = &s->ph[SV_LIQUID];
    const long nl = (e & SV_EFF_LIQUID_CONTINUITY) ? L->n : 0;
#pragma omp parallel for schedule(static) if (nl > 4096) num_threads(s->nthreads)
    for (long i = 0; i < nl; i++)
        L->drh[i] += L->rhohat[i] * L->div[i];
    s->amax = sqrt(amax);
    s->umax = sqrt(umax);
}

static double choose_dt(const sv_sim *s, int *which);
static sv_status fault(sv_sim *s, int phase, long i, int field, double value, const char *what);

/* non-drag accelerations of the packed entries (implicit drag, 6.6) */
static void store_pack_accelerations(sv_sim *s)
{
    sv_pack *packs[2] = {&s->lpack, &s->dpack};
    for (int k = 0; k < 2; k++) {
        sv_pack *pk = packs[k];
        const sv_phase *p = &s->ph[k];
        const long n = pk->n;
#pragma omp parallel for schedule(static) if (n > 4096) num_threads(s->nthreads)
        for (long e = 0; e < n; e++)
            for (int a = 0; a < 3; a++)
                pk->acc[a][e] = a < s->cfg.dim ? p->a[a][pk->id[e]] : 0.0;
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

static sv_status evaluate(sv_sim *s)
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
    if (D->n > 0) {
        if ((e & SV_EFF_DUST_SUMMATION) && dust)
            sv_pass_dust_summation(s);
        fill_dust_pack(s);
    }
    if (L->n > 0) {
        if (e & SV_EFF_THETA_SUMMATION)
            sv_pass_theta_summation(s);
        if (e & (SV_EFF_THETA_SUMMATION | SV_EFF_THETA_EVOLUTION))
            theta_clamp(s);
        liquid_eos(s);
        fill_liquid_packs(s);
        sv_pass_liquid_liquid(s, &s->lpack, 0);
        if (s->gpack.n > 0)
            sv_pass_liquid_liquid(s, &s->gpack, 1);
    }
    s->trel_min = INFINITY;
    const int implicit = s->cfg.drag_implicit && (e & SV_EFF_DRAG);
    if (implicit)
        s->eff &= ~(unsigned)SV_EFF_DRAG; /* the explicit passes run without drag */
    if (L->n > 0 && dust) {
        sv_pass_liquid_dust(s);
        sv_pass_dust_liquid(s, &s->lpack, 0);
        if (s->gpack.n > 0)
            sv_pass_dust_liquid(s, &s->gpack, 1);
    }
    if (implicit)
        s->eff |= SV_EFF_DRAG;
    if (dust && (e & SV_EFF_DUST_CONTINUITY))
        sv_pass_dust_dust(s);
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
            const double dt = s->attr_dt > 0.0 ? s->attr_dt : choose_dt(s, &which);
            if (!(dt > 0.0) || !isfinite(dt))
                return fault(s, -1, -1, -1, dt, "no finite time-step limit: set dt_max");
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
    return evaluate(s);
}

/* the effects that are rate terms (the rest are structural: walls, periodic images,
 * summations, deposition, variable mass) */
#define SV_RATE_EFFECTS                                                                  \
    (SV_EFF_LIQUID_CONTINUITY | SV_EFF_PRESSURE | SV_EFF_ARTVISC | SV_EFF_LAMINAR |       \
     SV_EFF_GRAVITY | SV_EFF_DUST_CONTINUITY | SV_EFF_BUOYANCY | SV_EFF_DRAG |            \
     SV_EFF_THETA_EVOLUTION | SV_EFF_DENSITY_DIFFUSION)

sv_status sv_evaluate_effects(sv_sim *s, unsigned effects)
{
    if (!s)
        return SV_ERR_ARG;
    if (effects & ~SV_EFF_ALL)
        return sv_fail(s, SV_ERR_ARG, "effects = 0x%x: unknown effect bits 0x%x", effects,
                       effects & ~SV_EFF_ALL);
    s->rate_mask = (effects & SV_RATE_EFFECTS) | (~0u & ~(unsigned)SV_RATE_EFFECTS);
    const sv_status st = evaluate(s);
    s->rate_mask = ~0u;
    s->have_rates = 0; /* the next step evaluates all terms again */
    return st;
}

/* ---------------- time step (physics.md 7.1) ------------------------------- */
static void dt_limits(const sv_sim *s, double lim[4])
{
    const sv_config *c = &s->cfg;
    const double h = c->h, den = s->cmax + s->umax;
    lim[0] = den > 0.0 ? c->c_cfl * h / den : INFINITY;
    lim[1] = s->amax > 0.0 ? c->c_force * sqrt(h / s->amax) : INFINITY;
    lim[2] = (s->eff & SV_EFF_LAMINAR) ? c->c_visc * h * h * c->rho0 / c->mu : INFINITY;
    lim[3] = ((s->eff & SV_EFF_DRAG) && !c->drag_implicit) ? c->c_drag * s->trel_min : INFINITY;
}

static double choose_dt(const sv_sim *s, int *which)
{
    double lim[4], dt = s->cfg.dt_max;
    dt_limits(s, lim);
    *which = 4;
    for (int k = 0; k < 4; k++)
        if (lim[k] < dt) {
            dt = lim[k];
            *which = k;
        }
    return dt;
}

sv_status sv_dt_limits(sv_sim *s, double out[5])
{
    if (!s || !out)
        return SV_ERR_ARG;
    if (!s->have_rates) {
        sv_status st = evaluate(s);
        if (st != SV_OK)
            return st;
    }
    int which;
    dt_limits(s, out);
    out[4] = choose_dt(s, &which);
    return SV_OK;
}

/* ---------------- integration (physics.md 7.2) ------------------------------ */
static void wrap_periodic(sv_sim *s)
{
    const sv_config *c = &s->cfg;
    for (int a = 0; a < c->dim; a++) {
        if (!c->periodic[a])
            continue;
        const double w = c->hi[a] - c->lo[a];
        for (int ph = 0; ph < 2; ph++) {
            double *x = s->ph[ph].x[a];
            for (long i = 0; i < s->ph[ph].n; i++) {
                if (x[i] < c->lo[a] || x[i] >= c->hi[a]) {
                    x[i] -= w * floor((x[i] - c->lo[a]) / w);
                    if (x[i] >= c->hi[a])
                        x[i] = c->lo[a];
                }
            }
        }
    }
}

/* (9) impermeable walls: the mirror ghosts cannot stop a particle that heads
 * straight into the wall (the kernel gradient of its own image vanishes as the
 * image approaches), so a liquid particle that crossed a wall is reflected
 * (position and normal velocity).  Every reflection is counted and reported. */
static long reflect_phase(const sv_config *c, sv_phase *p, int skip_bottom)
{
    long n = 0;
    for (int a = 0; a < c->dim; a++) {
        double *x = p->x[a], *v = p->v[a];
        const int lo_wall = c->wall_lo[a] && !(skip_bottom && a == 1);
        for (long i = 0; i < p->n; i++) {
            if (lo_wall && x[i] < c->lo[a]) {
                x[i] = 2.0 * c->lo[a] - x[i];
                v[i] = -v[i];
                n++;
            }
            if (c->wall_hi[a] && x[i] > c->hi[a]) {
                x[i] = 2.0 * c->hi[a] - x[i];
                v[i] = -v[i];
                n++;
            }
        }
    }
    return n;
}

/* Dust has no wall force at all (physics.md 9: ghosts are liquid only), so dust that
 * crosses a wall is reflected the same way (physics.md 10.8); at the bottom the
 * deposition rule stops it instead when deposition is on.  Deposited dust has v = 0 and
 * stays where it is.  Both phases count in the reflections. */
static void reflect_walls(sv_sim *s)
{
    const sv_config *c = &s->cfg;
    if (!(s->eff & SV_EFF_WALLS))
        return;
    long n = reflect_phase(c, &s->ph[SV_LIQUID], 0);
    n += reflect_phase(c, &s->ph[SV_DUST], (s->eff & SV_EFF_DEPOSITION) != 0);
    s->reflections += (double)n;
}

/* (9) dust that reaches the bottom stops, leaves the coupling sums, is counted. */
static void deposit(sv_sim *s)
{
    if (!(s->eff & SV_EFF_DEPOSITION))
        return;
    sv_phase *D = &s->ph[SV_DUST];
    const double yd = s->cfg.deposit_level, ylo = s->cfg.lo[1];
    for (long i = 0; i < D->n; i++) {
        if (D->active[i] != 0.0 && D->x[1][i] <= yd) {
            D->active[i] = 0.0;
            for (int a = 0; a < 3; a++)
                D->v[a][i] = 0.0;
            if (D->x[1][i] < ylo)
                D->x[1][i] = ylo;
        }
    }
    s->passes[sv_bit(SV_EFF_DEPOSITION)]++;
}

/* which scalar fields a phase integrates */
typedef struct {
    int rh, th, m;
} integ_set;

static integ_set integrated(const sv_sim *s, int ph)
{
    integ_set z;
    if (ph == SV_LIQUID) {
        z.rh = 1;
        z.th = (s->eff & SV_EFF_THETA_EVOLUTION) != 0;
        z.m = (s->eff & SV_EFF_VARIABLE_MASS) != 0;
    } else {
        z.rh = (s->eff & SV_EFF_DUST_CONTINUITY) != 0;
        z.th = 0;
        z.m = 0;
    }
    return z;
}

/* Save Y0 and set Y = Y0 + f dt F (positions advance with the current velocity
 * for the midpoint scheme).  Inactive (deposited) dust does not move. */
static void stage_from_saved(sv_sim *s, double fdt, int save)
{
    const int dim = s->cfg.dim;
    for (int ph = 0; ph < 2; ph++) {
        sv_phase *p = &s->ph[ph];
        const integ_set z = integrated(s, ph);
        const long n = p->n;
#pragma omp parallel for schedule(static) if (n > 4096) num_threads(s->nthreads)
        for (long i = 0; i < n; i++) {
            if (save)
                p->ac0[i] = p->active[i];
            if (p->active[i] == 0.0)
                continue;
            if (save) {
                for (int a = 0; a < dim; a++) {
                    p->x0[a][i] = p->x[a][i];
                    p->v0[a][i] = p->v[a][i];
                }
                p->rh0[i] = p->rhohat[i];
                p->th0[i] = p->theta[i];
                p->m0[i] = p->mass[i];
            }
            for (int a = 0; a < dim; a++) {
                const double v = p->v[a][i];
                p->v[a][i] = p->v0[a][i] + fdt * p->a[a][i];
                p->x[a][i] = p->x0[a][i] + fdt * v;
            }
            if (z.rh)
                p->rhohat[i] = p->rh0[i] + fdt * p->drh[i];
            if (z.th)
                p->theta[i] = p->th0[i] + fdt * p->dth[i];
            if (z.m)
                p->mass[i] = p->m0[i] + fdt * p->mass[i] * p->div[i];
        }
    }
    if (s->eff & SV_EFF_VARIABLE_MASS)
        s->passes[sv_bit(SV_EFF_VARIABLE_MASS)]++;
}

/* ---------------- run-time checks and diagnostics --------------------------- */
static sv_status fault(sv_sim *s, int phase, long i, int field, double value, const char *what)
{
    sv_fault *f = &s->fault;
    f->phase = phase;
    f->index = i;
    f->field = field;
    f->step = s->step;
    f->t = s->t;
    f->value = value;
    f->t_good = s->t;
    f->rate_field = -1;
    f->dominant = -1;
    f->total = NAN;
    for (int k = 0; k < SV_NEFFECTS; k++)
        f->contrib[k] = NAN;
    for (int a = 0; a < 3; a++)
        f->pos[a] = (phase >= 0 && i >= 0) ? s->ph[phase].x[a][i] : 0.0;
    s->has_fault = 1;
    if (phase >= 0)
        return sv_fail(s, SV_ERR_UNSTABLE,
                       "unstable at step %ld, t = %.9g s: %s particle %ld at (%.6g, %.6g, %.6g): "
                       "%s = %.6g (%s)",
                       s->step, s->t, phase == SV_LIQUID ? "liquid" : "dust", i, f->pos[0],
                       f->pos[1], f->pos[2], field >= 0 ? field_names[field] : "dt", value, what);
    return sv_fail(s, SV_ERR_UNSTABLE, "unstable at step %ld, t = %.9g s: dt = %.6g (%s)", s->step,
                   s->t, value, what);
}

/* Tait internal energy per unit mass, e(rho) = int p/rho^2 drho from rho0
 * (physics.md 10.16); e >= 0 with e(rho0) = 0.  gamma = 1: the linear EOS. */
static double eos_energy(double rho, double rho0, double s, double gamma)
{
    const double x = rho / rho0;
    if (gamma == 1.0)
        return s * s * (log(x) + 1.0 / x - 1.0);
    return s * s / gamma * (pow(x, gamma - 1.0) / (gamma - 1.0) + 1.0 / x) -
           s * s / (gamma - 1.0);
}

/* The energy check applies unless gravity has a component along a periodic axis
 * (a wrap would change the potential energy by m g L). */
static int energy_check_on(const sv_sim *s)
{
    const sv_config *c = &s->cfg;
    if (!(c->energy_factor > 0.0))
        return 0;
    for (int a = 0; a < c->dim; a++)
        if (c->periodic[a] && c->gravity[a] != 0.0)
            return 0;
    return 1;
}

/* Energy baseline of the current state (taken at the first step after the particle
 * set or a field was changed): kinetic + Tait internal energy, potential energy
 * -sum m f.r, and the floor 1/2 M (1e-4 s)^2 below which kinetic energy is never a
 * fault.  Needs the material densities of the last evaluation. */
static void energy_baseline(sv_sim *s)
{
    const sv_config *c = &s->cfg;
    const int pressure = (s->eff & SV_EFF_PRESSURE) != 0;
    double kin = 0.0, pot = 0.0, eint = 0.0, mass = 0.0;
    for (int ph = 0; ph < 2; ph++) {
        const sv_phase *p = &s->ph[ph];
        for (long i = 0; i < p->n; i++) {
            double u2 = 0.0, fr = 0.0;
            for (int a = 0; a < c->dim; a++) {
                u2 += p->v[a][i] * p->v[a][i];
                fr += c->gravity[a] * p->x[a][i];
            }
            mass += p->mass[i];
            pot -= p->mass[i] * fr;
            if (p->active[i] == 0.0)
                continue;
            kin += 0.5 * p->mass[i] * u2;
            if (ph == SV_LIQUID && pressure)
                eint += p->mass[i] * eos_energy(p->rho[i], c->rho0, c->sound_speed, c->gamma);
        }
    }
    s->energy_avail = kin + eint;
    s->energy_pot = pot;
    s->energy_floor = 0.5 * mass * (1e-4 * c->sound_speed) * (1e-4 * c->sound_speed);
    s->energy_valid = 1;
}

/* Cheap checks of the state after a step (finite values, theta and density in
 * range, particles inside the domain, the energy bound) and the diagnostics row.
 * Serial sums in particle order keep the diagnostics independent of the thread
 * count.
 *
 * Energy bound: the model is dissipative (viscosity, drag) and the walls are static,
 * so E_kin + E_pot + E_int never grows; with E_int >= 0 the kinetic energy is at most
 * the baseline's E_kin + E_int plus the potential energy released since.  A step
 * whose kinetic energy exceeds energy_factor times that (plus a floor at Mach 1e-4)
 * has created energy: a numerical instability, even while every particle value is
 * still in range (the grid-scale velocity mode that SPH continuity does not see). */
static sv_status check_and_diag(sv_sim *s, double dt, int which, double *row)
{
    const sv_config *c = &s->cfg;
    const int dim = c->dim;
    double ek[2] = {0, 0}, mass[2] = {0, 0}, umax = 0, rmin = INFINITY, rmax = -INFINITY;
    double thmin = 1.0, vd = 0, thdmax = 0, pot = 0.0;
    long nact = 0, ndep = 0, ifast = -1;
    int phfast = -1;
    for (int ph = 0; ph < 2; ph++) {
        const sv_phase *p = &s->ph[ph];
        for (long i = 0; i < p->n; i++) {
            mass[ph] += p->mass[i];
            double fr = 0.0;
            for (int a = 0; a < dim; a++)
                fr += c->gravity[a] * p->x[a][i];
            pot -= p->mass[i] * fr;
            if (p->active[i] == 0.0) {
                ndep++;
                continue;
            }
            double u2 = 0.0;
            for (int a = 0; a < dim; a++) {
                const double x = p->x[a][i], v = p->v[a][i];
                if (!isfinite(x))
                    return fault(s, ph, i, SV_F_X + a, x, "non-finite position");
                if (!isfinite(v))
                    return fault(s, ph, i, SV_F_VX + a, v, "non-finite velocity");
                if (!c->periodic[a] && (x < c->lo[a] || x > c->hi[a]))
                    return fault(s, ph, i, SV_F_X + a, x, "particle left the domain");
                u2 += v * v;
            }
            if (!(p->rhohat[i] > 0.0) || !isfinite(p->rhohat[i]))
                return fault(s, ph, i, SV_F_RHOHAT, p->rhohat[i], "volume density not finite and > 0");
            ek[ph] += 0.5 * p->mass[i] * u2;
            if (u2 > umax || ifast < 0) {
                ifast = i;
                phfast = ph;
            }
            umax = u2 > umax ? u2 : umax;
            if (ph == SV_LIQUID) {
                const double th = p->theta[i];
                if (!(th >= c->theta_min && th <= 1.0))
                    return fault(s, ph, i, SV_F_THETA, th, "liquid volume fraction out of range");
                if (!(p->mass[i] > 0.0) || !isfinite(p->mass[i]))
                    return fault(s, ph, i, SV_F_MASS, p->mass[i], "mass not finite and > 0");
                const double rho = p->rhohat[i] / th;
                if ((s->eff & SV_EFF_PRESSURE) && fabs(rho / c->rho0 - 1.0) > c->rho_rel_max)
                    return fault(s, ph, i, SV_F_RHO, rho, "material density outside rho0 (1 +- rho_rel_max)");
                rmin = rho < rmin ? rho : rmin;
                rmax = rho > rmax ? rho : rmax;
                thmin = th < thmin ? th : thmin;
            } else {
                const double thd = p->rhohat[i] / c->rho_dust;
                if (thd > 1.0)
                    return fault(s, ph, i, SV_F_RHOHAT, p->rhohat[i],
                                 "dust volume fraction above 1");
                thdmax = thd > thdmax ? thd : thdmax;
                vd += p->v[1][i];
                nact++;
            }
        }
    }
    if (!(dt >= c->dt_floor))
        return fault(s, -1, -1, -1, dt, "time step below dt_floor");
    if (s->energy_valid && energy_check_on(s) && ifast >= 0) {
        const double released = s->energy_pot - pot;
        const double bound = c->energy_factor *
                             (s->energy_avail + (released > 0.0 ? released : 0.0)) +
                             s->energy_floor;
        const double kin = ek[0] + ek[1];
        if (kin > bound) {
            const sv_phase *p = &s->ph[phfast];
            int ax = 0;
            for (int a = 1; a < dim; a++)
                if (fabs(p->v[a][ifast]) > fabs(p->v[ax][ifast]))
                    ax = a;
            char what[200];
            snprintf(what, sizeof what,
                     "fastest particle; kinetic energy %.4g J exceeds energy_factor x "
                     "available energy %.4g J: the step created energy", kin, bound);
            return fault(s, phfast, ifast, SV_F_VX + ax, p->v[ax][ifast], what);
        }
    }
    if (row) {
        row[SV_D_T] = s->t;
        row[SV_D_DT] = dt;
        row[SV_D_EKIN_L] = ek[0];
        row[SV_D_EKIN_D] = ek[1];
        row[SV_D_UMAX] = sqrt(umax);
        row[SV_D_RHO_MIN] = s->ph[0].n ? rmin : NAN;
        row[SV_D_RHO_MAX] = s->ph[0].n ? rmax : NAN;
        row[SV_D_THETA_MIN] = thmin;
        row[SV_D_CLAMPS] = s->clamp_events;
        row[SV_D_VDUST] = nact ? vd / (double)nact : NAN;
        row[SV_D_NDEPOSITED] = (double)ndep;
        row[SV_D_DTLIMIT] = (double)which;
        row[SV_D_MASS_L] = mass[0];
        row[SV_D_MASS_D] = mass[1];
        row[SV_D_THETAD_MAX] = thdmax;
        row[SV_D_REFLECTIONS] = s->reflections;
    }
    return SV_OK;
}

/* After every state update: periodic wrap, wall reflections, dust deposition and
 * the clamp of an evolved theta (2.4). */
static void post_stage(sv_sim *s)
{
    wrap_periodic(s);
    reflect_walls(s);
    deposit(s);
    if (s->eff & SV_EFF_THETA_EVOLUTION)
        theta_clamp(s);
}

/* Undo a failed step: the integrator's saved Y^n (and active flags) back into the
 * state; time and step count of the start of the step. */
static void restore_saved(sv_sim *s, double t0)
{
    const int dim = s->cfg.dim;
    for (int ph = 0; ph < 2; ph++) {
        sv_phase *p = &s->ph[ph];
        for (long i = 0; i < p->n; i++) {
            if (p->ac0[i] == 0.0)
                continue;
            for (int a = 0; a < dim; a++) {
                p->x[a][i] = p->x0[a][i];
                p->v[a][i] = p->v0[a][i];
            }
            p->rhohat[i] = p->rh0[i];
            p->theta[i] = p->th0[i];
            p->mass[i] = p->m0[i];
            p->active[i] = 1.0;
        }
    }
    s->t = t0;
    s->step--;
}

/* magnitude of the rate `rf` of particle i of phase ph at the last evaluation */
static double rate_of(const sv_sim *s, int ph, long i, int rf)
{
    const sv_phase *p = &s->ph[ph];
    if (rf == SV_F_DRHOHAT)
        return fabs(p->drh[i]);
    if (rf == SV_F_DTHETA)
        return fabs(p->dth[i]);
    double a2 = 0.0;
    for (int a = 0; a < s->cfg.dim; a++)
        a2 += p->a[a][i] * p->a[a][i];
    return sqrt(a2);
}

/* Which term drove the offending particle: at the restored last good state, the rates
 * are evaluated once per active rate effect with only that effect on (plus the
 * structural ones: walls, periodic images, summations, deposition), then once with
 * all, so the state's derived fields are those of the full model.  Counters and clamp
 * events are those of the run (the attribution is not counted). */
static void attribute(sv_sim *s, double dt)
{
    /* the rate terms of each attributed rate: acceleration, d rhohat/dt, d theta/dt */
    static const unsigned accel = SV_EFF_PRESSURE | SV_EFF_ARTVISC | SV_EFF_LAMINAR |
                                  SV_EFF_GRAVITY | SV_EFF_BUOYANCY | SV_EFF_DRAG;
    static const unsigned density = SV_EFF_LIQUID_CONTINUITY | SV_EFF_DUST_CONTINUITY |
                                    SV_EFF_DENSITY_DIFFUSION;
    static const unsigned vfrac = SV_EFF_THETA_EVOLUTION;
    const unsigned structural = SV_EFF_WALLS | SV_EFF_PERIODIC | SV_EFF_DEPOSITION |
                                SV_EFF_THETA_SUMMATION | SV_EFF_DUST_SUMMATION;
    sv_fault *f = &s->fault;
    unsigned long long pairs[SV_NEFFECTS], passes[SV_NEFFECTS];
    char err[sizeof s->err];
    const double clamps = s->clamp_events;
    memcpy(pairs, s->pairs, sizeof pairs);
    memcpy(passes, s->passes, sizeof passes);
    memcpy(err, s->err, sizeof err);
    for (int k = 0; k < SV_NEFFECTS; k++)
        f->contrib[k] = NAN;
    f->dominant = -1;
    f->rate_field = -1;
    f->total = NAN;
    s->attr_dt = dt;
    const int ph = f->phase;
    const long i = f->index;
    const int bound = ph >= 0 && i >= 0 && i < s->ph[ph].n;
    int rf = SV_F_AX;
    if (f->field == SV_F_RHOHAT || f->field == SV_F_RHO || f->field == SV_F_MASS)
        rf = SV_F_DRHOHAT;
    else if (f->field == SV_F_THETA)
        rf = (s->eff & SV_EFF_THETA_EVOLUTION) ? SV_F_DTHETA : SV_F_AX;
    if (bound) {
        double best = -1.0;
        const unsigned terms = rf == SV_F_AX ? accel : rf == SV_F_DRHOHAT ? density : vfrac;
        for (int k = 0; k < SV_NEFFECTS; k++) {
            const unsigned bit = 1u << k;
            if (!(s->eff & bit & terms))
                continue;
            s->rate_mask = bit | structural;
            if (evaluate(s) != SV_OK)
                continue;
            const double v = rate_of(s, ph, i, rf);
            f->contrib[k] = v;
            if (v > best) {
                best = v;
                f->dominant = k;
            }
        }
        f->rate_field = rf;
    }
    s->rate_mask = ~0u;
    if (evaluate(s) == SV_OK && bound)
        f->total = rate_of(s, ph, i, rf);
    s->attr_dt = 0.0;
    s->dt_drag = 0.0;
    memcpy(s->pairs, pairs, sizeof pairs);
    memcpy(s->passes, passes, sizeof passes);
    s->clamp_events = clamps;
    memcpy(s->err, err, sizeof err);
    if (f->dominant >= 0) {
        const size_t n = strlen(s->err);
        snprintf(s->err + n, sizeof s->err - n,
                 "; dominant term: %s (|%s| = %.4g of %.4g in all); last good state t = %.9g s",
                 effect_names[f->dominant], rf == SV_F_AX ? "a" : field_names[rf],
                 f->contrib[f->dominant], f->total, f->t_good);
    } else {
        const size_t n = strlen(s->err);
        snprintf(s->err + n, sizeof s->err - n, "; last good state t = %.9g s", f->t_good);
    }
}

static sv_status step_once(sv_sim *s, double *row)
{
    sv_status st;
    int which = 0;
    double dt;
    const double t0 = s->t;
    /* midpoint (7.2, default): rates at Y^n; PEC: the predictor reuses the rates
     * of the last evaluation (at the previous half step), one evaluation a step. */
    if (s->cfg.integrator == SV_INTEGRATOR_MIDPOINT || !s->have_rates)
        if ((st = evaluate(s)) != SV_OK)
            return st;
    if (!s->energy_valid)
        energy_baseline(s);
    dt = choose_dt(s, &which);
    if (s->cfg.drag_implicit && (s->eff & SV_EFF_DRAG) && s->dt_drag > 0.0)
        dt = s->dt_drag; /* the dt the implicit drag of this evaluation was built for */
    if (!isfinite(dt) || !(dt > 0.0))
        return fault(s, -1, -1, -1, dt, "no finite time-step limit: set dt_max");
    stage_from_saved(s, 0.5 * dt, 1); /* Y1/2 = Y^n + dt/2 F */
    post_stage(s);
    s->dt_fixed = dt;
    st = evaluate(s);
    s->dt_fixed = 0.0;
    s->dt_drag = 0.0;
    if (st != SV_OK)
        return st;
    stage_from_saved(s, dt, 0); /* Y^n+1 = Y^n + dt F(Y1/2) */
    post_stage(s);
    s->t += dt;
    s->step++;
    st = check_and_diag(s, dt, which, row);
    if (st == SV_ERR_UNSTABLE) { /* back to the last good state Y^n, find the cause */
        s->fault.t_good = t0;
        restore_saved(s, t0);
        attribute(s, dt);
    }
    return st;
}

sv_status sv_advance(sv_sim *s, double t_end, long max_steps, double *diag, long diag_cap,
                     long *steps_done)
{
    if (!s)
        return SV_ERR_ARG;
    if (steps_done)
        *steps_done = 0;
    if (s->has_fault)
        return sv_fail(s, SV_ERR_STATE, "the run already failed (%s); create a new simulation",
                       "see sv_fault_info");
    if (isnan(t_end))
        return sv_fail(s, SV_ERR_ARG, "t_end is NaN");
    if (max_steps < 0)
        return sv_fail(s, SV_ERR_ARG, "max_steps = %ld: must be >= 0", max_steps);
    if (diag_cap < 0 || (diag_cap > 0 && !diag))
        return sv_fail(s, SV_ERR_ARG, "diag buffer: NULL or negative capacity %ld", diag_cap);
    if (s->ph[0].n + s->ph[1].n == 0)
        return sv_fail(s, SV_ERR_STATE, "no particles: add particles before advancing");
    for (int ph = 0; ph < 2; ph++) {
        const sv_phase *p = &s->ph[ph];
        for (long i = 0; i < p->n; i++) {
            if (!(p->mass[i] > 0.0) || !(p->rhohat[i] > 0.0))
                return sv_fail(s, SV_ERR_STATE,
                               "%s particle %ld has mass %g and rhohat %g: both must be set > 0",
                               ph ? "dust" : "liquid", i, p->mass[i], p->rhohat[i]);
            for (int a = 0; a < s->cfg.dim; a++)
                if (!(p->x[a][i] >= s->cfg.lo[a] && p->x[a][i] <= s->cfg.hi[a]))
                    return sv_fail(s, SV_ERR_STATE,
                                   "%s particle %ld: %s = %g outside the domain [%g, %g]",
                                   ph ? "dust" : "liquid", i, field_names[a], p->x[a][i],
                                   s->cfg.lo[a], s->cfg.hi[a]);
        }
    }
    long k = 0;
    while (k < max_steps && s->t < t_end) {
        double *row = k < diag_cap ? diag + (size_t)k * SV_NDIAG : NULL;
        sv_status st = step_once(s, row);
        if (st == SV_OK) /* a failed step has no diagnostics row */
            k++;
        if (steps_done)
            *steps_done = k;
        if (st != SV_OK)
            return st;
    }
    return SV_OK;
}

double sv_time(const sv_sim *s) { return s ? s->t : NAN; }
long sv_steps(const sv_sim *s) { return s ? s->step : -1; }

sv_status sv_fault_info(const sv_sim *s, sv_fault *out)
{
    if (!s || !out)
        return SV_ERR_ARG;
    if (!s->has_fault)
        return SV_ERR_STATE;
    *out = s->fault;
    return SV_OK;
}

sv_status sv_counters(const sv_sim *s, unsigned long long *pairs, unsigned long long *passes,
                      int n)
{
    if (!s || n < 0 || (n > 0 && (!pairs || !passes)))
        return SV_ERR_ARG;
    for (int k = 0; k < n && k < SV_NEFFECTS; k++) {
        pairs[k] = s->pairs[k];
        passes[k] = s->passes[k];
    }
    for (int k = SV_NEFFECTS; k < n; k++)
        pairs[k] = passes[k] = 0;
    return SV_OK;
}

/* ---------------- test support ---------------------------------------------- */
sv_status sv_neighbour_pairs(sv_sim *s, int tgt, int src, long cap, long *ti, long *sj,
                             double *dx, double *dy, double *dz, long *npairs)
{
    if (!s)
        return SV_ERR_ARG;
    if (!phase_ok(s, tgt) || !phase_ok(s, src))
        return sv_fail(s, SV_ERR_ARG, "phases %d, %d: allowed 0 (liquid) and 1 (dust)", tgt, src);
    if (!npairs || cap < 0 || (cap > 0 && (!ti || !sj || !dx || !dy || !dz)))
        return sv_fail(s, SV_ERR_ARG, "neighbour_pairs: NULL output or negative capacity");
    if (sv_build_packs(s) != SV_OK)
        return sv_fail(s, SV_ERR_NOMEM, "out of memory building neighbour lists");
    s->have_rates = 0;
    const sv_pack *T = tgt == SV_LIQUID ? &s->lpack : &s->dpack;
    const sv_pack *S = src == SV_LIQUID ? &s->lpack : &s->dpack;
    const double supp2 = 4.0 * s->cfg.h * s->cfg.h;
    long np = 0;
    for (long k = 0; k < T->ntgt; k++) {
        const long ia = T->tgt[k];
        long r0[9], r1[9], c[3];
        sv_cell_of(s, T->x[0][ia], T->x[1][ia], T->x[2][ia], c);
        int nr = 0;
        for (long cz = c[2] - 1; cz <= c[2] + 1; cz++)
            for (long cy = c[1] - 1; cy <= c[1] + 1; cy++) {
                if (cz < 0 || cz >= s->nc[2] || cy < 0 || cy >= s->nc[1])
                    continue;
                const long row = (cz * s->nc[1] + cy) * s->nc[0];
                const long x0 = c[0] > 0 ? c[0] - 1 : 0;
                const long x1 = c[0] + 1 < s->nc[0] ? c[0] + 1 : s->nc[0] - 1;
                r0[nr] = S->start[row + x0];
                r1[nr] = S->start[row + x1 + 1];
                nr++;
            }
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
