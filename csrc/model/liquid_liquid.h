/*
 * liquid_liquid.h -- the liquid <- liquid interaction set (docs/model.md 2.2, 2.9, 8, 9,
 * (14')): what a liquid particle a receives from a liquid neighbour b (real, periodic
 * image or wall ghost).  Continuity (12') is in continuity.h.
 *
 * Conventions: r_ab = r_a - r_b, u_ab = u_a - u_b, grad_a W_ab = F r_ab (F <= 0),
 * vr = u_ab . r_ab, V_b = m_b / rhohat_b.  Each pair function returns the scalar that
 * multiplies a vector already at hand in the loop (r_ab or u_ab); the finisher of a
 * term applies the per-particle prefactor to its pair sum.
 */
#ifndef SPHVAL_LIQUID_LIQUID_H
#define SPHVAL_LIQUID_LIQUID_H

/* L1 (14'): pressure part of -sum_b m_b (theta_a p_a + theta_b p_b)/(rhohat_a rhohat_b)
 * grad_a W_ab; returns the factor c with acceleration += c r_ab, before the common
 * 1/rhohat_a (applied per pair in the loop: c * inv_rhohat_a).  Q = theta p. */
static inline double term_pressure_l1(double Vb, double F, double Qa, double Qb)
{
    return -Vb * (Qa + Qb) * F;
}

/* 2.12 (consistent form) the zero-order sum of L1c, G_a = sum_b V_b grad_a W_ab over the
 * liquid, its images and its wall ghosts: the summand's factor c (G += c r_ab). */
static inline double term_zero_order(double Vb, double F)
{
    return Vb * F;
}

/* 2.12 (consistent form) finisher: the difference form of L1c,
 *   -(1/rhohat_a) sum_b V_b (p_b - p_a) grad_a W_ab = L1c + (2 p_a / rhohat_a) G_a,
 * used where the liquid support of a is whole and the symmetric L1c where it is cut by
 * the free surface or the particles are strongly disordered (a symmetric cut, the middle
 * of a thin sheet, is not seen; at a wall ghost pair whose pressure is floored the sum
 * gives (2 p_a / rhohat_a) V_g grad W alone: docs/model.md 2.12).  The weight w falls linearly from 1
 * at h|G_a| = ZO_WHOLE to 0 at h|G_a| = ZO_CUT.  Measured in the sedimentation column:
 * h|G| <= 0.006 in the liquid around the settling layer, 0.0375, 0.28 and 0.68 on the
 * third, second and top rows; a lattice jittered by 0.02 dr reaches 0.017.  The ramp was
 * chosen by measurement among four (docs/model.md 2.12).  Returns c with a_a += c G_a;
 * hG = h |G_a|. */
#define ZO_WHOLE 0.02
#define ZO_CUT 0.04
static inline double zero_order_factor(double pa, double inv_rha, double hG)
{
    const double w = hG <= ZO_WHOLE ? 1.0 : hG >= ZO_CUT ? 0.0 : (ZO_CUT - hG) / (ZO_CUT - ZO_WHOLE);
    return 2.0 * pa * inv_rha * w;
}

/* L1 against a wall ghost (9): the wall pushes but never pulls.  A negative pair
 * pressure (tensile state near the free surface) would attract a particle to its
 * own mirror image and draw it through the wall (docs/model.md 10, items 7 and 8),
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

/* 2.9 (B) Morris laminar viscosity, two-fluid form:
 *   a_a += (2 mu / rhohat_a) sum_b V_b thetabar_ab (r_ab . grad_a W_ab) / r^2 u_ab.
 * With grad_a W_ab = F r_ab, (r_ab . grad_a W_ab) / r^2 = F, finite at r = 0: the
 * 0.01 h^2 Morris adds to r^2 guards nothing here and lowered the viscosity by 2.2 %
 * (the nearest neighbours at r = h/2 lose 4 %: the Poiseuille profile came out 2.2 %
 * fast), so it is left out (docs/model.md 2.9, 15).  Pair: the summand c (acceleration
 * sum += c u_ab; a no-slip wall ghost carries -u_b, so u_ab = u_a + u_b there). */
static inline double term_laminar(double Vb, double F, double tha, double thb)
{
    return Vb * 0.5 * (tha + thb) * F;
}

/* 2.9 (B) finisher: the prefactor 2 mu / rhohat_a of the laminar sum. */
static inline double laminar_factor(double mu, double inv_rha)
{
    return 2.0 * mu * inv_rha;
}

/* (8) delta-SPH density diffusion, Molteni-Colagrossi form with the hydrostatic
 * part removed (Fourtakas et al. 2019, linearised so no surface level is needed):
 *   D_a = delta h s sum_b V_b psi_ab . grad_a W_ab,
 *   psi_ab . grad_a W_ab = 2 F [ (rho_a - rho_b) + (rhomix_ab/s^2) f.(r_b - r_a) ]
 * on the material density rho = rhohat/theta (docs/model.md 8, two-fluid form).  The
 * hydrostatic part is that of the mixture, dp = rho_mix f.dr with rho_mix = theta_L rho0
 * + (1 - theta_L) rho_D (docs/model.md 4.4): inside a dust layer the liquid's density
 * gradient is rho_mix g / s^2, not rho0 g / s^2; rhomix_ab uses the pair mean of theta
 * (rho0 exactly in clear liquid).  Pair: the summand; fr = f.(r_a - r_b). */
static inline double term_density_diffusion(double Vb, double F, double rhoa, double rhob,
                                            double rhomix_over_s2, double fr)
{
    return 2.0 * Vb * F * ((rhoa - rhob) - rhomix_over_s2 * fr);
}

/* (8) hydrostatic mixture density of a pair over s^2: (thbar rho0 + (1 - thbar) rho_D)/s^2
 * with thbar = (theta_a + theta_b)/2; inv_s2 = 1/s^2. */
static inline double density_diffusion_mixture(double tha, double thb, double rho0,
                                               double rho_dust, double inv_s2)
{
    const double thbar = 0.5 * (tha + thb);
    return (thbar * rho0 + (1.0 - thbar) * rho_dust) * inv_s2;
}

/* (8) finisher: d rhohat_a/dt += delta h s theta_a sum. */
static inline double density_diffusion_rate(double delta, double h, double s, double tha,
                                            double sum)
{
    return delta * h * s * tha * sum;
}

#endif
