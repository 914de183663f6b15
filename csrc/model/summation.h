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

/* 2.11 finisher: the quotient, 0 with no liquid neighbour (D2c has no pair then). */
static inline double shepard_value(double num, double den)
{
    return den > 0.0 ? num / den : 0.0;
}

#endif
