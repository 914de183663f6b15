/*
 * summation.h -- the summation set (docs/model.md (22) and the dust summation density):
 * kernel sums of the dust mass around a particle, self included.
 */
#ifndef SPHVAL_SUMMATION_H
#define SPHVAL_SUMMATION_H

/* (22) / dust summation pair: m_j W_aj. */
static inline double term_summation(double mj, double w)
{
    return mj * w;
}

/* (22) finisher: theta_a = 1 - (1/rho_D) sum_j m_j W_aj (inv_rd = 1 / rho_D).  The
 * dust summation density has no finisher: rhohat_i = sum_j m_j W_ij. */
static inline double theta_summation(double inv_rd, double sum)
{
    return 1.0 - inv_rd * sum;
}

/* 2.11 Shepard interpolation of the liquid pressure at a dust particle (consistent
 * coupling form): pt_i = sum_b V_b p_b W_ib / sum_b V_b W_ib over the liquid and its wall
 * ghosts, exact for a uniform pressure.  Pair: V_b p_b W and V_b W. */
static inline double term_shepard(double Vb, double fb, double w)
{
    return Vb * fb * w;
}

/* 2.11 first moment, diagonal: M_kk = sum_b V_b (r_b - r_i)_k (grad_i W_ib)_k, the pair's
 * summand -V_b F d_k^2 (grad_i W_ib = F d, d = r_i - r_b). */
static inline double term_first_moment(double Vb, double F, double dk)
{
    return -Vb * F * dk * dk;
}

/* 2.11 finisher: the renormalisation factor 1 / M_kk of D2c / L2c.  M_kk is floored at
 * MOMENT_FLOOR so that a dust particle with a truncated liquid support (near a free
 * surface, above it: M_kk -> 0) gets at most twice its one-sided sum, never a division
 * by a vanishing moment. */
#define MOMENT_FLOOR 0.5
static inline double first_moment_factor(double mkk)
{
    return 1.0 / (mkk > MOMENT_FLOOR ? mkk : MOMENT_FLOOR);
}

/* 2.11 finisher: the quotient, 0 with no liquid neighbour (D2c has no pair then). */
static inline double shepard_value(double num, double den)
{
    return den > 0.0 ? num / den : 0.0;
}

#endif
