/*
 * integrate.c -- time integration (docs/model.md 7): the time-step limits (7.1), the
 * midpoint / PEC integrator (7.2), periodic wrap, wall reflection and dust deposition
 * (9) after every stage, the undo of a failed step, and sv_advance.
 */
#include <math.h>

#include "model/particle.h"
#include "sv_internal.h"

/* ---------------- time step (docs/model.md 7.1) ------------------------------- */
/* 7.1 CFL limit with the artificial viscosity: for alpha > 0.1 the viscous signal speed
 * 1.2 alpha c_max (Monaghan 1992) joins the denominator, dt = C_cfl h / (c_max + |u|_max
 * + 1.2 alpha c_max); for alpha <= 0.1 the plain CFL limit covers it. */
static double cfl_denominator(const sv_sim *s)
{
    const double a = s->cfg.alpha_av;
    const int av = (s->eff & SV_EFF_ARTVISC) && a > 0.1;
    return s->cmax + s->umax + (av ? 1.2 * a * s->cmax : 0.0);
}

static void dt_limits(const sv_sim *s, double lim[4])
{
    const sv_config *c = &s->cfg;
    const double h = c->h, den = cfl_denominator(s);
    lim[0] = den > 0.0 ? c->c_cfl * h / den : INFINITY;
    lim[1] = s->amax > 0.0 ? c->c_force * sqrt(h / s->amax) : INFINITY;
    lim[2] = (s->eff & SV_EFF_LAMINAR) ? c->c_visc * h * h * c->rho0 / c->mu : INFINITY;
    lim[3] = ((s->eff & SV_EFF_DRAG) && !c->drag_implicit) ? c->c_drag * s->trel_min : INFINITY;
}

double sv_choose_dt(const sv_sim *s, int *which)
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
    if (!s)
        return SV_ERR_ARG;
    if (!out)
        return sv_fail(s, SV_ERR_ARG, "dt_limits: NULL output (5 doubles)");
    if (!s->have_rates) {
        sv_status st = sv_check_positions(s);
        if (st == SV_OK)
            st = sv_eval(s);
        if (st != SV_OK)
            return st;
    }
    int which;
    dt_limits(s, out);
    out[4] = sv_choose_dt(s, &which);
    return SV_OK;
}

/* ---------------- integration (docs/model.md 7.2) ------------------------------ */
static void wrap_periodic(sv_sim *s)
{
    const sv_config *c = &s->cfg;
    for (int a = 0; a < c->dim; a++) {
        if (!c->periodic[a])
            continue;
        const double w = c->hi[a] - c->lo[a];
        for (int ph = 0; ph < 2; ph++) {
            double *x = s->ph[ph].x[a];
            const long n = s->ph[ph].n;
            SV_PAR_FOR(s, n > SV_STREAM_MIN, , i, n, {
                if (x[i] < c->lo[a] || x[i] >= c->hi[a]) {
                    x[i] -= w * floor((x[i] - c->lo[a]) / w);
                    if (x[i] >= c->hi[a])
                        x[i] = c->lo[a];
                }
            });
        }
    }
}

/* (9) impermeable walls: the mirror ghosts cannot stop a particle that heads
 * straight into the wall (the kernel gradient of its own image vanishes as the
 * image approaches), so a liquid particle that crossed a wall is reflected
 * (position and normal velocity).  Every reflection is counted and reported. */
static long reflect_phase(const sv_sim *s, sv_phase *p, int skip_bottom)
{
    const sv_config *c = &s->cfg;
    const long np = p->n;
    long n = 0;
    for (int a = 0; a < c->dim; a++) {
        double *x = p->x[a], *v = p->v[a];
        const int lo_wall = c->wall_lo[a] && !(skip_bottom && a == 1);
        SV_PAR_FOR(s, np > SV_STREAM_MIN, reduction(+ : n), i, np, {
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
        });
    }
    return n;
}

/* Dust has no wall force at all (docs/model.md 9: ghosts are liquid only), so dust that
 * crosses a wall is reflected the same way (docs/model.md 10.8); at the bottom the
 * deposition rule stops it instead when deposition is on.  Deposited dust has v = 0 and
 * stays where it is.  Both phases count in the reflections. */
static void reflect_walls(sv_sim *s)
{
    if (!(s->eff & SV_EFF_WALLS))
        return;
    long n = reflect_phase(s, &s->ph[SV_LIQUID], 0);
    n += reflect_phase(s, &s->ph[SV_DUST], (s->eff & SV_EFF_DEPOSITION) != 0);
    s->reflections += (double)n;
}

/* (9) dust that reaches the bottom stops, leaves the coupling sums, is counted. */
static void deposit(sv_sim *s)
{
    if (!(s->eff & SV_EFF_DEPOSITION))
        return;
    sv_phase *D = &s->ph[SV_DUST];
    const double yd = s->cfg.deposit_level, ylo = s->cfg.lo[1];
    const long nd = D->n;
    SV_PAR_FOR(s, nd > SV_STREAM_MIN, , i, nd, {
        if (D->active[i] != 0.0 && D->x[1][i] <= yd) {
            D->active[i] = 0.0;
            for (int a = 0; a < 3; a++)
                D->v[a][i] = 0.0;
            if (D->x[1][i] < ylo)
                D->x[1][i] = ylo;
        }
    });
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
        SV_PAR_FOR(s, n > SV_STREAM_MIN, , i, n, {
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
                p->mass[i] = variable_mass_stage(p->m0[i], fdt, p->mass[i], p->div[i]); /* (21) */
        });
    }
    if (s->eff & SV_EFF_VARIABLE_MASS)
        s->passes[sv_bit(SV_EFF_VARIABLE_MASS)]++;
}

/* After every state update: periodic wrap, wall reflections, dust deposition and
 * the clamp of an evolved theta (2.4). */
static void post_stage(sv_sim *s)
{
    wrap_periodic(s);
    reflect_walls(s);
    deposit(s);
    if (s->eff & SV_EFF_THETA_EVOLUTION)
        sv_theta_clamp(s);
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


static sv_status step_once(sv_sim *s, double *row)
{
    sv_status st;
    int which = 0;
    double dt;
    const double t0 = s->t;
    /* midpoint (7.2, default): rates at Y^n; PEC: the predictor reuses the rates
     * of the last evaluation (at the previous half step), one evaluation a step. */
    if (s->cfg.integrator == SV_INTEGRATOR_MIDPOINT || !s->have_rates)
        if ((st = sv_eval(s)) != SV_OK)
            return st;
    if (!s->energy_valid)
        sv_energy_baseline(s);
    dt = sv_choose_dt(s, &which);
    if (s->cfg.drag_implicit && (s->eff & SV_EFF_DRAG) && s->dt_drag > 0.0)
        dt = s->dt_drag; /* the dt the implicit drag of this evaluation was built for */
    if (!isfinite(dt) || !(dt > 0.0))
        return sv_fault_raise(s, -1, -1, -1, dt, "no finite time-step limit: set dt_max");
    stage_from_saved(s, 0.5 * dt, 1); /* Y1/2 = Y^n + dt/2 F */
    post_stage(s);
    s->dt_fixed = dt;
    st = sv_eval(s);
    s->dt_fixed = 0.0;
    s->dt_drag = 0.0;
    if (st != SV_OK)
        return st;
    stage_from_saved(s, dt, 0); /* Y^n+1 = Y^n + dt F(Y1/2) */
    post_stage(s);
    s->t += dt;
    s->step++;
    st = sv_check_step(s, dt, which, row);
    if (st == SV_ERR_UNSTABLE) { /* back to the last good state Y^n, find the cause */
        s->fault.t_good = t0;
        restore_saved(s, t0);
        sv_attribute(s, dt);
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
        }
    }
    const sv_status pos = sv_check_positions(s);
    if (pos != SV_OK)
        return pos;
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
