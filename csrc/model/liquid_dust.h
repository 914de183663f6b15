/*
 * liquid_dust.h -- the liquid <- dust interaction set (docs/model.md (14'), (19)): what a
 * liquid particle a receives from a dust neighbour j.  The drag L3 is in drag.h (it
 * is shared with dust <- liquid, D3).  Conventions as in liquid_liquid.h.
 */
#ifndef SPHVAL_LIQUID_DUST_H
#define SPHVAL_LIQUID_DUST_H

/* L2 (14') pressure coupling: a_a += -p_a / (rhohat_a rho_D) sum_j m_j F r_aj, using
 * theta_j / rhohat_j = 1 / rho_D.  Pair: the summand factor m_j F (times r_aj). */
static inline double term_buoyancy_liquid(double mj, double F)
{
    return mj * F;
}

/* L2 finisher: the prefactor -p_a / rhohat_a / rho_D (inv_rd = 1 / rho_D). */
static inline double buoyancy_liquid_factor(double pa, double rha, double inv_rd)
{
    return -pa / rha * inv_rd;
}

/* L2c (14c) consistent pressure coupling, the pair reaction of D2c (docs/model.md 2.11):
 * a_a += -1/(rhohat_a rho_D) sum_j m_j (p_a - pt_j) C_j F r_aj, pt_j the liquid pressure
 * interpolated at j, C_j = diag(1 / M_kk) its first-moment renormalisation.  Pair: the
 * summand factor m_j (p_a - pt_j) F (the loop multiplies component k by C_j,kk r_aj,k). */
static inline double term_buoyancy_liquid_consistent(double mj, double pa, double ptj, double F)
{
    return mj * (pa - ptj) * F;
}

/* L2c finisher: the prefactor -1 / (rhohat_a rho_D) (inv_rd = 1 / rho_D). */
static inline double buoyancy_liquid_consistent_factor(double rha, double inv_rd)
{
    return -inv_rd / rha;
}

/* (19) liquid volume fraction evolution: d theta_a/dt = -(1/rho_D) sum_j m_j u_aj .
 * grad_a W_aj.  Pair: the summand. */
static inline double term_theta_evolution(double mj, double F, double vr)
{
    return mj * F * vr;
}

/* (19) finisher: -sum / rho_D (inv_rd = 1 / rho_D). */
static inline double theta_evolution_rate(double inv_rd, double sum)
{
    return -inv_rd * sum;
}

#endif
