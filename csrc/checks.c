/*
 * checks.c -- run-time checks of a step, the energy bound, fault attribution and the
 * diagnostics row (docs/model.md 7.3, 10.16).
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "model/eos.h"
#include "sv_internal.h"

/* ---------------- run-time checks and diagnostics --------------------------- */
sv_status sv_fault_raise(sv_sim *s, int phase, long i, int field, double value, const char *what)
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
    for (int k = 0; k < SV_MAX_EFFECTS; k++)
        f->contrib[k] = NAN;
    for (int a = 0; a < 3; a++)
        f->pos[a] = (phase >= 0 && i >= 0) ? s->ph[phase].x[a][i] : 0.0;
    s->has_fault = 1;
    if (phase >= 0)
        return sv_fail(s, SV_ERR_UNSTABLE,
                       "unstable at step %ld, t = %.9g s: %s particle %ld at (%.6g, %.6g, %.6g): "
                       "%s = %.6g (%s)",
                       s->step, s->t, phase == SV_LIQUID ? "liquid" : "dust", i, f->pos[0],
                       f->pos[1], f->pos[2], field >= 0 ? sv_field_label(field) : "dt", value, what);
    return sv_fail(s, SV_ERR_UNSTABLE, "unstable at step %ld, t = %.9g s: dt = %.6g (%s)", s->step,
                   s->t, value, what);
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
void sv_energy_baseline(sv_sim *s)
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

/* Sums over the particles after a step: the diagnostics row and the energy check. */
typedef struct {
    double ek[2], mass[2], umax, rmin, rmax, thmin, vd, thdmax, pot;
    long nact, ndep, ifast;
    int phfast;
} step_sums;

/* What is wrong with a particle: the field, its value and the reason (raised by
 * sv_check_step for the first such particle in order). */
typedef struct {
    int field;
    double value;
    const char *what;
} bad_value;

#define BAD(F, V, W) (b->field = (F), b->value = (V), b->what = (W), 1)

/* Range checks of one active particle (finite position and velocity, inside the
 * domain, rhohat > 0; liquid: theta in [theta_min, 1], mass > 0, material density within
 * rho0 (1 +- rho_rel_max) when the pressure is on; dust: theta_D <= 1); adds it to the
 * sums z.  Returns 1 and fills b at the first failed check (z is then incomplete), else 0.
 * Writes nothing but z and b, so the chunks of sv_check_step run it in parallel. */
static int particle_bad(const sv_sim *s, int ph, long i, step_sums *z, bad_value *b)
{
    const sv_config *c = &s->cfg;
    const sv_phase *p = &s->ph[ph];
    double u2 = 0.0;
    for (int a = 0; a < c->dim; a++) {
        const double x = p->x[a][i], v = p->v[a][i];
        if (!isfinite(x))
            return BAD(SV_F_X + a, x, "non-finite position");
        if (!isfinite(v))
            return BAD(SV_F_VX + a, v, "non-finite velocity");
        if (!c->periodic[a] && (x < c->lo[a] || x > c->hi[a]))
            return BAD(SV_F_X + a, x, "particle left the domain");
        u2 += v * v;
    }
    if (!(p->rhohat[i] > 0.0) || !isfinite(p->rhohat[i]))
        return BAD(SV_F_RHOHAT, p->rhohat[i], "volume density not finite and > 0");
    z->ek[ph] += 0.5 * p->mass[i] * u2;
    if (u2 > z->umax || z->ifast < 0) {
        z->ifast = i;
        z->phfast = ph;
    }
    z->umax = u2 > z->umax ? u2 : z->umax;
    if (ph == SV_LIQUID) {
        const double th = p->theta[i];
        if (!(th >= c->theta_min && th <= 1.0))
            return BAD(SV_F_THETA, th, "liquid volume fraction out of range");
        if (!(p->mass[i] > 0.0) || !isfinite(p->mass[i]))
            return BAD(SV_F_MASS, p->mass[i], "mass not finite and > 0");
        const double rho = p->rhohat[i] / th;
        if ((s->eff & SV_EFF_PRESSURE) && fabs(rho / c->rho0 - 1.0) > c->rho_rel_max)
            return BAD(SV_F_RHO, rho, "material density outside rho0 (1 +- rho_rel_max)");
        z->rmin = rho < z->rmin ? rho : z->rmin;
        z->rmax = rho > z->rmax ? rho : z->rmax;
        z->thmin = th < z->thmin ? th : z->thmin;
    } else {
        const double thd = p->rhohat[i] / c->rho_dust;
        if (thd > 1.0)
            return BAD(SV_F_RHOHAT, p->rhohat[i], "dust volume fraction above 1");
        z->thdmax = thd > z->thdmax ? thd : z->thdmax;
        z->vd += p->v[1][i];
        z->nact++;
    }
    return 0;
}
#undef BAD

/* Energy bound: the model is dissipative (viscosity, drag) and the walls are static,
 * so E_kin + E_pot + E_int never grows; with E_int >= 0 the kinetic energy is at most
 * the baseline's E_kin + E_int plus the potential energy released since.  A step
 * whose kinetic energy exceeds energy_factor times that (plus a floor at Mach 1e-4)
 * has created energy: a numerical instability, even while every particle value is
 * still in range (the grid-scale velocity mode that SPH continuity does not see). */
static sv_status check_energy(sv_sim *s, const step_sums *z)
{
    const sv_config *c = &s->cfg;
    if (!(s->energy_valid && energy_check_on(s) && z->ifast >= 0))
        return SV_OK;
    const double released = s->energy_pot - z->pot;
    const double bound = c->energy_factor *
                         (s->energy_avail + (released > 0.0 ? released : 0.0)) +
                         s->energy_floor;
    const double kin = z->ek[0] + z->ek[1];
    if (!(kin > bound))
        return SV_OK;
    const sv_phase *p = &s->ph[z->phfast];
    const long ifast = z->ifast;
    int ax = 0;
    for (int a = 1; a < c->dim; a++)
        if (fabs(p->v[a][ifast]) > fabs(p->v[ax][ifast]))
            ax = a;
    char what[200];
    snprintf(what, sizeof what,
             "fastest particle; kinetic energy %.4g J exceeds energy_factor x "
             "available energy %.4g J: the step created energy", kin, bound);
    return sv_fault_raise(s, z->phfast, ifast, SV_F_VX + ax, p->v[ax][ifast], what);
}

/* The diagnostics row of a step (SV_D_* columns). */
static void diag_row(const sv_sim *s, double dt, int which, const step_sums *z, double *row)
{
    row[SV_D_T] = s->t;
    row[SV_D_DT] = dt;
    row[SV_D_EKIN_L] = z->ek[0];
    row[SV_D_EKIN_D] = z->ek[1];
    row[SV_D_UMAX] = sqrt(z->umax);
    row[SV_D_RHO_MIN] = s->ph[0].n ? z->rmin : NAN;
    row[SV_D_RHO_MAX] = s->ph[0].n ? z->rmax : NAN;
    row[SV_D_THETA_MIN] = z->thmin;
    row[SV_D_CLAMPS] = s->clamp_events;
    row[SV_D_VDUST] = z->nact ? z->vd / (double)z->nact : NAN;
    row[SV_D_NDEPOSITED] = (double)z->ndep;
    row[SV_D_DTLIMIT] = (double)which;
    row[SV_D_MASS_L] = z->mass[0];
    row[SV_D_MASS_D] = z->mass[1];
    row[SV_D_THETAD_MAX] = z->thdmax;
    row[SV_D_REFLECTIONS] = s->reflections;
}

/* The sums of the particles lo .. hi - 1 of phase ph from z0, in particle order, stopping
 * at the first particle that fails its checks (*ibad = its index, else -1). */
static void chunk_sums(const sv_sim *s, int ph, long lo, long hi, step_sums *z, long *ibad,
                       bad_value *b)
{
    const sv_config *c = &s->cfg;
    const sv_phase *p = &s->ph[ph];
    *ibad = -1;
    for (long i = lo; i < hi; i++) {
        z->mass[ph] += p->mass[i];
        double fr = 0.0;
        for (int a = 0; a < c->dim; a++)
            fr += c->gravity[a] * p->x[a][i];
        z->pot -= p->mass[i] * fr;
        if (p->active[i] == 0.0) {
            z->ndep++;
            continue;
        }
        if (particle_bad(s, ph, i, z, b)) {
            *ibad = i;
            return;
        }
    }
}

/* z += the sums of the next chunk y (the fastest particle: the first of the largest
 * speed, as a serial pass in particle order finds it). */
static void merge_sums(step_sums *z, const step_sums *y)
{
    for (int ph = 0; ph < 2; ph++) {
        z->ek[ph] += y->ek[ph];
        z->mass[ph] += y->mass[ph];
    }
    z->pot += y->pot;
    z->vd += y->vd;
    z->nact += y->nact;
    z->ndep += y->ndep;
    if (y->ifast >= 0 && (y->umax > z->umax || z->ifast < 0)) {
        z->ifast = y->ifast;
        z->phfast = y->phfast;
    }
    z->umax = y->umax > z->umax ? y->umax : z->umax;
    z->rmin = y->rmin < z->rmin ? y->rmin : z->rmin;
    z->rmax = y->rmax > z->rmax ? y->rmax : z->rmax;
    z->thmin = y->thmin < z->thmin ? y->thmin : z->thmin;
    z->thdmax = y->thdmax > z->thdmax ? y->thdmax : z->thdmax;
}

/* Chunks of the check sums: a phase of n particles is cut into n / CHECK_CHUNK + 1 chunks
 * (at most CHECK_CHUNKS), a number that depends on n alone, so the sums (each chunk in
 * particle order, the chunks added in order) have the same bits for any thread count; a
 * phase of fewer than CHECK_CHUNK particles is one chunk, the serial order. */
#define CHECK_CHUNK 4096
#define CHECK_CHUNKS 64

/* Cheap checks of the state after a step (every active particle's range checks, the dt
 * floor, check_energy) and the diagnostics row (row may be NULL).  The particles of a
 * phase run in fixed chunks in parallel; the fault raised is that of the first failing
 * particle in order (liquid, then dust), as a serial pass would find it. */
sv_status sv_check_step(sv_sim *s, double dt, int which, double *row)
{
    const sv_config *c = &s->cfg;
    const step_sums z0 = {{0, 0}, {0, 0}, 0, INFINITY, -INFINITY, 1.0, 0, 0, 0.0, 0, 0, -1, -1};
    step_sums z = z0;
    for (int ph = 0; ph < 2; ph++) {
        const long n = s->ph[ph].n;
        long k = n / CHECK_CHUNK + 1;
        k = k < CHECK_CHUNKS ? k : CHECK_CHUNKS;
        step_sums part[CHECK_CHUNKS];
        long ibad[CHECK_CHUNKS];
        bad_value bad[CHECK_CHUNKS];
        SV_PAR_FOR(s, n > SV_STREAM_MIN, , q, k, {
            part[q] = z0;
            chunk_sums(s, ph, q * n / k, (q + 1) * n / k, &part[q], &ibad[q], &bad[q]);
        });
        for (long q = 0; q < k; q++) {
            if (ibad[q] >= 0)
                return sv_fault_raise(s, ph, ibad[q], bad[q].field, bad[q].value, bad[q].what);
            merge_sums(&z, &part[q]);
        }
    }
    if (!(dt >= c->dt_floor))
        return sv_fault_raise(s, -1, -1, -1, dt, "time step below dt_floor");
    const sv_status st = check_energy(s, &z);
    if (st != SV_OK)
        return st;
    if (row)
        diag_row(s, dt, which, &z, row);
    return SV_OK;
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
void sv_attribute(sv_sim *s, double dt)
{
    /* the rate terms of each attributed rate (effects.def, attribution column):
     * acceleration, d rhohat/dt, d theta/dt; the rest are structural */
    const unsigned accel = SV_ATTR_ACCEL_EFFECTS, density = SV_ATTR_DENSITY_EFFECTS;
    const unsigned vfrac = SV_ATTR_VFRAC_EFFECTS;
    const unsigned structural = (unsigned)SV_EFF_ALL & ~(unsigned)SV_RATE_EFFECTS;
    sv_fault *f = &s->fault;
    unsigned long long pairs[SV_NEFFECTS], passes[SV_NEFFECTS];
    char err[sizeof s->err];
    const double clamps = s->clamp_events;
    memcpy(pairs, s->pairs, sizeof pairs);
    memcpy(passes, s->passes, sizeof passes);
    memcpy(err, s->err, sizeof err);
    for (int k = 0; k < SV_MAX_EFFECTS; k++)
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
            if (sv_eval(s) != SV_OK)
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
    if (sv_eval(s) == SV_OK && bound)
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
                 sv_effect_name(f->dominant), rf == SV_F_AX ? "a" : sv_field_label(rf),
                 f->contrib[f->dominant], f->total, f->t_good);
    } else {
        const size_t n = strlen(s->err);
        snprintf(s->err + n, sizeof s->err - n, "; last good state t = %.9g s", f->t_good);
    }
}
