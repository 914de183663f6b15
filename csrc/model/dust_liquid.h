/*
 * dust_liquid.h -- the dust <- liquid interaction set (docs/model.md (15')): what a dust
 * particle i receives from a liquid neighbour b (real, image or wall ghost; ghosts in
 * D2 only).  The drag D3 is in drag.h.  Conventions as in liquid_liquid.h.
 */
#ifndef SPHVAL_DUST_LIQUID_H
#define SPHVAL_DUST_LIQUID_H

/* D2 (15') pressure coupling: a_i += -(1/rho_D) sum_b V_b p_b F r_ib, using
 * theta_i / rhohat_i = 1 / rho_D.  Pair: the summand factor V_b p_b F (times r_ib). */
static inline double term_buoyancy_dust(double Vb, double pb, double F)
{
    return Vb * pb * F;
}

/* D2c (15c) consistent pressure coupling (docs/model.md 2.11): a_i += -(1/rho_D) C_i sum_b
 * V_b (p_b - pt_i) F r_ib, pt_i the liquid pressure interpolated at i (2.11, Shepard), C_i =
 * diag(1 / M_kk) the first-moment renormalisation (applied to the sum by the loop).  A
 * uniform pressure gives exactly zero whatever the lattice, a linear one -grad p / rho_D
 * along each axis; the finisher is D2's. */
static inline double term_buoyancy_dust_consistent(double Vb, double pb, double pti, double F)
{
    return Vb * (pb - pti) * F;
}

/* D2 finisher: the prefactor -1 / rho_D. */
static inline double buoyancy_dust_factor(double rho_dust)
{
    return -1.0 / rho_dust;
}

#endif
