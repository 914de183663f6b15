/*
 * terms.h -- one small function per physical term (physics.md section numbers).
 *
 * Every pair term returns the scalar that multiplies a vector already at hand in
 * the pair loop (r_ab or u_ab), so that the loops stay branch-free and vectorise.
 * Conventions: r_ab = r_a - r_b, u_ab = u_a - u_b, grad_a W_ab = F r_ab (F <= 0),
 * vr = u_ab . r_ab, V_b = m_b / rhohat_b.  The loops know nothing about physics;
 * these functions know nothing about loops.
 */
#ifndef SPHVAL_TERMS_H
#define SPHVAL_TERMS_H

#include <math.h>

/* (12') / (13') continuity: contribution to sum_b V_b u_ab . grad_a W_ab;
 * the rate is rhohat_a times the sum. */
static inline double term_continuity(double Vb, double F, double vr)
{
    return Vb * F * vr;
}

/* L1 (14'): pressure part of -sum_b m_b (theta_a p_a + theta_b p_b)/(rhohat_a rhohat_b)
 * grad_a W_ab; returns the factor c with acceleration += c r_ab, before the
 * common 1/rhohat_a.  Q = theta p. */
static inline double term_pressure_l1(double Vb, double F, double Qa, double Qb)
{
    return -Vb * (Qa + Qb) * F;
}

/* L1 against a wall ghost (9): the wall pushes but never pulls.  A negative pair
 * pressure (tensile state near the free surface) would attract a particle to its
 * own mirror image and draw it through the wall (physics.md 10, items 7 and 8),
 * so the pair sum theta p is floored at zero for liquid-ghost pairs. */
static inline double term_pressure_wall(double Vb, double F, double Qa, double Qb)
{
    const double q = Qa + Qb;
    return -Vb * (q > 0.0 ? q : 0.0) * F;
}

/* 2.9 (A) Monaghan artificial viscosity, inside the L1 bracket:
 * Pi_ab = -alpha h s (u_ab.r_ab) / (rhobar_ab (r^2 + 0.01 h^2)) if u_ab.r_ab < 0;
 * returns c with acceleration += c r_ab (c = -m_b Pi_ab F). */
static inline double term_artvisc(double mb, double F, double vr, double r2,
                                  double rha, double rhb, double alpha_hs, double eps_h2)
{
    const double vneg = vr < 0.0 ? vr : 0.0;
    const double pi_ab = -alpha_hs * vneg / (0.5 * (rha + rhb) * (r2 + eps_h2));
    return -mb * pi_ab * F;
}

/* 2.9 (B) Morris laminar viscosity, two-fluid form: returns c with
 * acceleration += c u_ab, before the common 2 mu / rhohat_a:
 * c = V_b thetabar_ab (r_ab . grad_a W_ab) / (r^2 + 0.01 h^2). */
static inline double term_laminar(double Vb, double F, double r2, double tha, double thb,
                                  double eps_h2)
{
    return Vb * 0.5 * (tha + thb) * F * r2 / (r2 + eps_h2);
}

/* (8) delta-SPH density diffusion, Molteni-Colagrossi form with the hydrostatic
 * part removed (Fourtakas et al. 2019, linearised so no surface level is needed):
 *   D_a = delta h s sum_b V_b psi_ab . grad_a W_ab,
 *   psi_ab . grad_a W_ab = 2 F [ (rho_a - rho_b) + (rho0/s^2) f.(r_b - r_a) ]
 * on the material density rho = rhohat/theta (physics.md 8, two-fluid form); returns
 * the contribution to the sum (times delta h s, then theta_a, in the caller).
 * fr = f.(r_a - r_b). */
static inline double term_density_diffusion(double Vb, double F, double rhoa, double rhob,
                                            double rho0_over_s2, double fr)
{
    return 2.0 * Vb * F * ((rhoa - rhob) - rho0_over_s2 * fr);
}

/* L2 (14') / D2 (15'): pressure coupling.  Both reduce to a sum of m_j F r_aj
 * (liquid side, times -p_a / (rhohat_a rho_D)) or of V_b p_b F r_ib (dust side,
 * times -1/rho_D), using theta_j / rhohat_j = 1 / rho_D. */
static inline double term_buoyancy_liquid(double mj, double F)
{
    return mj * F;
}

static inline double term_buoyancy_dust(double Vb, double pb, double F)
{
    return Vb * pb * F;
}

/* (19) liquid volume fraction evolution: contribution to
 * sum_j m_j u_aj . grad_a W_aj (the rate is -1/rho_D times the sum). */
static inline double term_theta_evolution(double mj, double F, double vr)
{
    return mj * F * vr;
}

/* (22) theta summation / dust summation density: m_j W_aj. */
static inline double term_summation(double mj, double w)
{
    return mj * w;
}

/* L3 / D3 drag: -d m_j K_aj / (rhohat_a rhohat_j) (u_aj . rhat) rhat D_aj, written with
 * V_j = m_j / rhohat_j; returns c with acceleration += c r_aj; dor2 = D / r^2. */
static inline double term_drag(double dim, double Vj, double K, double inv_rha, double vr,
                               double dor2)
{
    return -dim * Vj * K * inv_rha * vr * dor2;
}

/* (6.6) semi-implicit pairwise drag (Loren-Aguilar & Bate): the drag of the pair
 * averaged over the step from the exact two-body solution with the other (non-drag)
 * accelerations held constant:
 *   drag on a = -d m_j/(rhohat_a + rhohat_j) [S1 (u_aj.rhat) + S2 (da_aj.rhat)] rhat D_aj,
 *   xi = exp(-dt/t_rel), S1 = (1 - xi)/dt, S2 = 1 - (t_rel/dt)(1 - xi),
 * da_aj the difference of the non-drag accelerations.  dt << t_rel gives L3/D3; for any
 * dt/t_rel the pair's relative velocity relaxes monotonically (no overshoot).  Written
 * with expm1 so that K -> 0 (x -> 0) gives S1 -> 1/t_rel, S2 -> 0 without 0/0.
 * Returns c with acceleration += c r_aj; vr = u_aj.r_aj, dar = da_aj.r_aj. */
static inline double term_drag_implicit(double dim, double mj, double rha, double rhj,
                                        double K, double dt, double vr, double dar,
                                        double dor2)
{
    const double x = dt * K * (rha + rhj) / (rha * rhj); /* dt / t_rel */
    const double em = expm1(-x);
    const double xs = x > 1e-300 ? x : 1e-300;
    const double s1 = -em / dt, s2 = 1.0 + em / xs;
    return -dim * mj / (rha + rhj) * (s1 * vr + s2 * dar) * dor2;
}

/* ---- drag coefficient K (physics.md 2.8, 3.1-3.4) ---------------------------
 * Pair coefficient K_aj = K(theta_L = theta_a, theta_D = theta_j, |u_aj|): theta_L
 * of the liquid particle, theta_D of the dust particle itself (rhohat_j / rho_D).
 * physics.md 2.8 proposes theta_D = 1 - theta_a; that counts the dust twice at the
 * edge of a dust region (once through theta_D of the liquid particle, once through
 * the kernel support of the pair sum), so dust at a layer edge, or a lone grain in
 * clear water, feels too little drag and falls out of the layer (the test
 * test_layer_edges_settle_with_the_layer shows it).  With the dust particle's own
 * theta_D the drag per unit dust mass does not depend on how many dust neighbours
 * the liquid particle has.  The same K is used on both sides of the pair, so
 * momentum stays exactly conserved.
 * Split per liquid particle a and slip u:  K = thd^2 A + thd (B u + C g(u)),
 *   paper:    g = sqrt(1 + 3 Re/16)                (C_D |u| of eq. 17)
 *   standard: g = 1 + 0.15 (theta_L Re)^0.687     (Schiller-Naumann, theta_L Re < 1000)
 *             and 0.44 theta_L Re / 24 above       (C_D = 0.44)
 *   constant: K = A (independent of theta and slip).                           */
typedef struct {
    double A, B, C, re_per_u; /* re_per_u: Re (or theta_L Re) per unit slip     */
} drag_coef;

/* Weight of the Ergun branch: a step at theta_L = 0.8 (paper: theta_L < 0.8 is
 * Ergun; standard: theta_L <= 0.8), or the Huilin-Gidaspow blend
 * phi = 1/2 + arctan(262.5 (theta_D - 0.2))/pi with theta_D = 1 - theta_L (3.4). */
static inline double drag_ergun_weight(double theta_l, int blend, int standard)
{
    if (blend)
        return 0.5 + atan(262.5 * ((1.0 - theta_l) - 0.2)) / SV_PI;
    if (standard)
        return theta_l <= 0.8 ? 1.0 : 0.0;
    return theta_l < 0.8 ? 1.0 : 0.0;
}

/* (16) with the units typo fixed, paper C_D (17): coefficients of one liquid
 * particle (per unit theta_D, A per theta_D^2).  rho_l = rho0 (2.8). */
static inline drag_coef drag_coef_paper(double theta_l, double rho_l, double mu, double d,
                                        int blend)
{
    const double nu = mu / rho_l, phi = drag_ergun_weight(theta_l, blend, 0);
    drag_coef c;
    c.A = phi * 150.0 * mu / (theta_l * theta_l * d * d);
    c.B = phi * 1.75 * rho_l / (theta_l * d);
    /* (3/4) rho_L theta_L^-1.65 / d * (24 nu / d) */
    c.C = (1.0 - phi) * 0.75 * rho_l * pow(theta_l, -1.65) / d * (24.0 * nu / d);
    c.re_per_u = 3.0 * d / (16.0 * nu);
    return c;
}

/* Standard Gidaspow (3.1), Schiller-Naumann C_D with theta_L in Re. */
static inline drag_coef drag_coef_standard(double theta_l, double rho_l, double mu, double d,
                                           int blend)
{
    const double phi = drag_ergun_weight(theta_l, blend, 1);
    drag_coef c;
    c.A = phi * 150.0 * mu / (theta_l * d * d);
    c.B = phi * 1.75 * rho_l / d;
    /* (3/4) theta_L^-1.65 / d * 24 mu / (theta_L d) */
    c.C = (1.0 - phi) * 0.75 * pow(theta_l, -1.65) / d * 24.0 * mu / (theta_l * d);
    c.re_per_u = theta_l * rho_l * d / mu;
    return c;
}

static inline double drag_k_paper(const drag_coef *c, double u, double thd)
{
    return thd * (thd * c->A + c->B * u + c->C * sqrt(1.0 + c->re_per_u * u));
}

static inline double drag_k_standard(const drag_coef *c, double u, double thd)
{
    const double re = c->re_per_u * u;
    const double g = re < 1000.0 ? 1.0 + 0.15 * pow(re, 0.687) : 0.44 * re / 24.0;
    return thd * (thd * c->A + c->B * u + c->C * g);
}

static inline double drag_k_constant(const drag_coef *c, double u, double thd)
{
    (void)u;
    (void)thd;
    return c->A;
}

/* Inverse two-body relaxation time of a pair (3.5): 1/t_rel = K (1/rhohat_a + 1/rhohat_j). */
static inline double drag_rate(double K, double inv_rha, double inv_rhj)
{
    return K * (inv_rha + inv_rhj);
}

/* (20) Tait EOS on the material density; gamma = 1 is the linear EOS (gamma = 7, the
 * default, by multiplication). */
static inline double eos_pressure(double rho, double rho0, double s, double gamma)
{
    if (gamma == 1.0)
        return s * s * (rho - rho0);
    const double x = rho / rho0;
    if (gamma == 7.0) {
        const double x3 = x * x * x;
        return s * s * rho0 / 7.0 * (x3 * x3 * x - 1.0);
    }
    return s * s * rho0 / gamma * (pow(x, gamma) - 1.0);
}

/* Inverse EOS (ghost densities, 9).  Pressures below -B are mapped to a tiny density. */
static inline double eos_density(double p, double rho0, double s, double gamma)
{
    if (gamma == 1.0)
        return rho0 + p / (s * s);
    const double x = 1.0 + p * gamma / (s * s * rho0);
    return rho0 * pow(x > 1e-12 ? x : 1e-12, 1.0 / gamma);
}

/* Local sound speed c(rho) = s (rho/rho0)^((gamma-1)/2) (2.6). */
static inline double eos_sound_speed(double rho, double rho0, double s, double gamma)
{
    return gamma == 1.0 ? s : s * pow(rho / rho0, 0.5 * (gamma - 1.0));
}

#endif
