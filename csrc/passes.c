/*
 * passes.c -- the interaction sets (docs/model.md 2.2, 12): the gather loop of gather.h
 * instantiated with the pair functions and finishers of model/.
 *
 *   liquid <- liquid (+ images, + wall ghosts): (12'), L1, AV, laminar, delta-SPH (8)
 *   liquid <- dust:                            L2, L3, (19)
 *   dust   <- liquid (+ images, + ghosts):     D2, D3 (ghosts: D2 only)
 *   dust  <-> dust:                            (13')
 *   summations:                                (22), dust summation density
 *   semi-implicit drag (6.6):                  L3 / D3 averaged over the step
 *
 * Each set is one always-inline per-target function (state of the target, the gather
 * loop with the pair sums, the finishers) whose term set M, dimension and drag law
 * are compile-time constants; the instances below fix them, so a term that is off has
 * no per-pair work and no branch.  Which effects a pass ran comes from the table of
 * effects (effects.def, SV_SET_*_EFFECTS) and is credited to their counters.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "gather.h"
#include "model/continuity.h"
#include "model/drag.h"
#include "model/dust_liquid.h"
#include "model/kernels.h"
#include "model/liquid_dust.h"
#include "model/liquid_liquid.h"
#include "model/summation.h"
#include "sv_internal.h"

/* term-set bits of the liquid-liquid loop */
/* LL_ZO (with LL_P only): the zero-order sum G of L1c (consistent form, docs/model.md 2.12) */
enum { LL_P = 1, LL_AV = 2, LL_LAM = 4, LL_WALL = 8, LL_DD = 16, LL_ZO = 32 };
/* term-set bits of the liquid-dust loops; LD_CONS (with LD_BUOY only): the consistent
 * pressure-difference form L2c / D2c of the buoyancy (docs/model.md 2.11) */
enum { LD_BUOY = 1, LD_DRAG = 2, LD_THETA = 4, LD_CONS = 8 };

/* LD_CONS when the run uses the consistent coupling form (docs/model.md 2.11) */
static inline unsigned coupling_bit(const sv_sim *s)
{
    return s->cfg.coupling_form == SV_COUPLING_CONSISTENT ? (unsigned)LD_CONS : 0u;
}

/* drag coefficients (2.8) of a liquid pack entry, filled by the evaluation */
static inline drag_coef pack_drag_coef(const sv_pack *pk, long i)
{
    const drag_coef d = {pk->dA[i], pk->dB[i], pk->dC[i], pk->dre[i]};
    return d;
}
static const drag_coef no_drag = {0.0, 0.0, 0.0, 0.0};

/* ---------------- liquid <- liquid ------------------------------------------ */
SV_INLINE long ll_target(sv_sim *s, const sv_pack *src, long ia, const int DIM, const unsigned M)
{
    const sv_pack *tg = &s->lpack;
    sv_phase *L = &s->ph[SV_LIQUID];
    const long id = tg->id[ia];
    const double h = s->cfg.h, inv_h = 1.0 / h, inv_h2 = inv_h * inv_h;
    const double an = kernel_wendland_norm(DIM, h);
    const double eps_h2 = 0.01 * h * h, alpha_hs = s->cfg.alpha_av * h * s->cfg.sound_speed;
    SV_TARGET_STATE(tg, ia, DIM);
    const double rha = tg->rh[ia], inv_rha = 1.0 / rha, Qa = tg->Q[ia], tha = tg->th[ia];
    const double rhoa = tg->rho[ia], inv_s2 = 1.0 / (s->cfg.sound_speed * s->cfg.sound_speed);
    const double rho0 = s->cfg.rho0, rho_dust = s->cfg.rho_dust;
    const double gx = s->cfg.gravity[0], gy = s->cfg.gravity[1], gz = s->cfg.gravity[2];
    SV_SOURCE_ARRAYS(src);
    /* wall ghosts (LL_WALL): their laminar-viscosity velocity; other sources: unused */
    const double *restrict WX = (M & LL_WALL) ? src->vw[0] : VX;
    const double *restrict WY = (M & LL_WALL) ? src->vw[1] : VY;
    const double *restrict WZ = (M & LL_WALL) ? src->vw[2] : VZ;
    const double *restrict Vb = src->V, *restrict Qb = src->Q, *restrict mb = src->m;
    const double *restrict rhb = src->rh, *restrict thb = src->th, *restrict rhob = src->rho;
    double sdiv = 0, ax = 0, ay = 0, az = 0, lx = 0, ly = 0, lz = 0, sdd = 0;
    double zx = 0, zy = 0, zz = 0;
    SV_GATHER(s, src, DIM, "omp simd reduction(+ : sdiv, ax, ay, az, lx, ly, lz, sdd, zx, zy, zz, cnt)",
        const double F = an * kernel_f_shape(t, inv_h2);
        sdiv += term_continuity(Vb[j], F, vr);
        if (M & LL_ZO) {
            const double z = term_zero_order(Vb[j], F);
            zx += z * dx;
            zy += z * dy;
            zz += z * dz;
        }
        double c = 0.0;
        if ((M & LL_P) && !(M & LL_WALL))
            c += term_pressure_l1(Vb[j], F, Qa, Qb[j]) * inv_rha;
        if ((M & LL_P) && (M & LL_WALL))
            c += term_pressure_wall(Vb[j], F, Qa, Qb[j]) * inv_rha;
        if (M & LL_AV)
            c += term_artvisc(mb[j], F, vr, r2, rha, rhb[j], alpha_hs, eps_h2);
        ax += c * dx;
        ay += c * dy;
        az += c * dz;
        if (M & LL_LAM) {
            const double l = term_laminar(Vb[j], F, tha, thb[j]);
            if (M & LL_WALL) {
                /* the ghost's laminar velocity w_b of the pack (neighbours.c): no-slip
                 * -u_b of the source, u_ab = u_a + u_b; free-slip the mirrored M u_b,
                 * u_ab = u_a - M u_b (docs/model.md 9, wall condition) */
                lx += l * (vxa - WX[j]);
                ly += l * (vya - WY[j]);
                lz += l * ((DIM) == 3 ? vza - WZ[j] : 0.0);
            } else {
                lx += l * ux;
                ly += l * uy;
                lz += l * uz;
            }
        }
        if (M & LL_DD)
            sdd += term_density_diffusion(
                Vb[j], F, rhoa, rhob[j],
                density_diffusion_mixture(tha, thb[j], rho0, rho_dust, inv_s2),
                gx * dx + gy * dy + gz * dz);
    )
    if (M & LL_LAM) {
        const double f = laminar_factor(s->cfg.mu, inv_rha);
        ax += f * lx;
        ay += f * ly;
        az += f * lz;
    }
    L->div[id] += sdiv; /* (12'): continuity_rate in the evaluation, after all passes */
    if (M & LL_ZO) { /* 2.12: zero_order_factor in sv_pass_liquid_zero_order, after all passes */
        L->g0[0][id] += zx;
        L->g0[1][id] += zy;
        L->g0[2][id] += zz;
    }
    if (M & LL_DD)
        L->drh[id] += density_diffusion_rate(s->cfg.delta, h, s->cfg.sound_speed, tha, sdd);
    add_acceleration(L, id, ax, ay, az, DIM);
    return (long)cnt;
}

/* targets: the packed indices list[0 .. nlist - 1]: the real liquid entries within 2h
 * of a wall (ghost pass, LL_WALL) or of a periodic side (images): no other particle has
 * a ghost or an image neighbour */
#define LL_INSTANCE(DIM, M)                                                         \
    SV_PASS(ll_##DIM##_##M, (sv_sim * s, const sv_pack *src, const long *list, long nlist), \
            nlist, , , ll_target(s, src, list[k], DIM, M), )
LL_INSTANCE(2, 0) LL_INSTANCE(2, 1) LL_INSTANCE(2, 2) LL_INSTANCE(2, 3) LL_INSTANCE(2, 4) LL_INSTANCE(2, 5) LL_INSTANCE(2, 6) LL_INSTANCE(2, 7) LL_INSTANCE(2, 8) LL_INSTANCE(2, 9) LL_INSTANCE(2, 10) LL_INSTANCE(2, 11) LL_INSTANCE(2, 12) LL_INSTANCE(2, 13) LL_INSTANCE(2, 14) LL_INSTANCE(2, 15) LL_INSTANCE(2, 16) LL_INSTANCE(2, 17) LL_INSTANCE(2, 18) LL_INSTANCE(2, 19) LL_INSTANCE(2, 20) LL_INSTANCE(2, 21) LL_INSTANCE(2, 22) LL_INSTANCE(2, 23) LL_INSTANCE(2, 24) LL_INSTANCE(2, 25) LL_INSTANCE(2, 26) LL_INSTANCE(2, 27) LL_INSTANCE(2, 28) LL_INSTANCE(2, 29) LL_INSTANCE(2, 30) LL_INSTANCE(2, 31) LL_INSTANCE(2, 32) LL_INSTANCE(2, 33) LL_INSTANCE(2, 34) LL_INSTANCE(2, 35) LL_INSTANCE(2, 36) LL_INSTANCE(2, 37) LL_INSTANCE(2, 38) LL_INSTANCE(2, 39) LL_INSTANCE(2, 40) LL_INSTANCE(2, 41) LL_INSTANCE(2, 42) LL_INSTANCE(2, 43) LL_INSTANCE(2, 44) LL_INSTANCE(2, 45) LL_INSTANCE(2, 46) LL_INSTANCE(2, 47) LL_INSTANCE(2, 48) LL_INSTANCE(2, 49) LL_INSTANCE(2, 50) LL_INSTANCE(2, 51) LL_INSTANCE(2, 52) LL_INSTANCE(2, 53) LL_INSTANCE(2, 54) LL_INSTANCE(2, 55) LL_INSTANCE(2, 56) LL_INSTANCE(2, 57) LL_INSTANCE(2, 58) LL_INSTANCE(2, 59) LL_INSTANCE(2, 60) LL_INSTANCE(2, 61) LL_INSTANCE(2, 62) LL_INSTANCE(2, 63)
LL_INSTANCE(3, 0) LL_INSTANCE(3, 1) LL_INSTANCE(3, 2) LL_INSTANCE(3, 3) LL_INSTANCE(3, 4) LL_INSTANCE(3, 5) LL_INSTANCE(3, 6) LL_INSTANCE(3, 7) LL_INSTANCE(3, 8) LL_INSTANCE(3, 9) LL_INSTANCE(3, 10) LL_INSTANCE(3, 11) LL_INSTANCE(3, 12) LL_INSTANCE(3, 13) LL_INSTANCE(3, 14) LL_INSTANCE(3, 15) LL_INSTANCE(3, 16) LL_INSTANCE(3, 17) LL_INSTANCE(3, 18) LL_INSTANCE(3, 19) LL_INSTANCE(3, 20) LL_INSTANCE(3, 21) LL_INSTANCE(3, 22) LL_INSTANCE(3, 23) LL_INSTANCE(3, 24) LL_INSTANCE(3, 25) LL_INSTANCE(3, 26) LL_INSTANCE(3, 27) LL_INSTANCE(3, 28) LL_INSTANCE(3, 29) LL_INSTANCE(3, 30) LL_INSTANCE(3, 31) LL_INSTANCE(3, 32) LL_INSTANCE(3, 33) LL_INSTANCE(3, 34) LL_INSTANCE(3, 35) LL_INSTANCE(3, 36) LL_INSTANCE(3, 37) LL_INSTANCE(3, 38) LL_INSTANCE(3, 39) LL_INSTANCE(3, 40) LL_INSTANCE(3, 41) LL_INSTANCE(3, 42) LL_INSTANCE(3, 43) LL_INSTANCE(3, 44) LL_INSTANCE(3, 45) LL_INSTANCE(3, 46) LL_INSTANCE(3, 47) LL_INSTANCE(3, 48) LL_INSTANCE(3, 49) LL_INSTANCE(3, 50) LL_INSTANCE(3, 51) LL_INSTANCE(3, 52) LL_INSTANCE(3, 53) LL_INSTANCE(3, 54) LL_INSTANCE(3, 55) LL_INSTANCE(3, 56) LL_INSTANCE(3, 57) LL_INSTANCE(3, 58) LL_INSTANCE(3, 59) LL_INSTANCE(3, 60) LL_INSTANCE(3, 61) LL_INSTANCE(3, 62) LL_INSTANCE(3, 63)

typedef unsigned long long (*ll_fn)(sv_sim *, const sv_pack *, const long *, long);
/* index: term set M (LL_P, LL_AV, LL_LAM, LL_WALL, LL_DD, LL_ZO bits) */
static const ll_fn ll_table[2][64] = {
    {ll_2_0, ll_2_1, ll_2_2, ll_2_3, ll_2_4, ll_2_5, ll_2_6, ll_2_7, ll_2_8, ll_2_9, ll_2_10, ll_2_11, ll_2_12, ll_2_13, ll_2_14, ll_2_15, ll_2_16, ll_2_17, ll_2_18, ll_2_19, ll_2_20, ll_2_21, ll_2_22, ll_2_23, ll_2_24, ll_2_25, ll_2_26, ll_2_27, ll_2_28, ll_2_29, ll_2_30, ll_2_31, ll_2_32, ll_2_33, ll_2_34, ll_2_35, ll_2_36, ll_2_37, ll_2_38, ll_2_39, ll_2_40, ll_2_41, ll_2_42, ll_2_43, ll_2_44, ll_2_45, ll_2_46, ll_2_47, ll_2_48, ll_2_49, ll_2_50, ll_2_51, ll_2_52, ll_2_53, ll_2_54, ll_2_55, ll_2_56, ll_2_57, ll_2_58, ll_2_59, ll_2_60, ll_2_61, ll_2_62, ll_2_63},
    {ll_3_0, ll_3_1, ll_3_2, ll_3_3, ll_3_4, ll_3_5, ll_3_6, ll_3_7, ll_3_8, ll_3_9, ll_3_10, ll_3_11, ll_3_12, ll_3_13, ll_3_14, ll_3_15, ll_3_16, ll_3_17, ll_3_18, ll_3_19, ll_3_20, ll_3_21, ll_3_22, ll_3_23, ll_3_24, ll_3_25, ll_3_26, ll_3_27, ll_3_28, ll_3_29, ll_3_30, ll_3_31, ll_3_32, ll_3_33, ll_3_34, ll_3_35, ll_3_36, ll_3_37, ll_3_38, ll_3_39, ll_3_40, ll_3_41, ll_3_42, ll_3_43, ll_3_44, ll_3_45, ll_3_46, ll_3_47, ll_3_48, ll_3_49, ll_3_50, ll_3_51, ll_3_52, ll_3_53, ll_3_54, ll_3_55, ll_3_56, ll_3_57, ll_3_58, ll_3_59, ll_3_60, ll_3_61, ll_3_62, ll_3_63}};

/* ---------------- liquid <-> liquid, symmetric (gather.h) --------------------
 * The same terms as ll_target without LL_WALL, each real pair once: particle a
 * (entry ia) receives what ll_target gives it, b (entry j) the same terms with a and b
 * swapped (r_ba = -r_ab, u_ba = -u_ab, vr and r2 unchanged; the pair's kernel factor F,
 * the mixture density of (8) and Pi_ab of the artificial viscosity computed once).  The
 * laminar prefactor 2 mu / rhohat (2.9 B) and the 1/rhohat of L1 are applied per pair.
 * Sums in pack order: A[0..2] acceleration, A[3] the continuity sum (12'), A[4] the
 * density-diffusion sum (8), A[5..7] G (2.12); sv_pass_liquid_liquid adds them to the
 * particles. */
SV_INLINE long ll_sym_target(sv_sim *s, long ia, const int DIM, const unsigned M)
{
    const sv_pack *src = &s->lpack;
    double *const *A = s->sacc;
    const double h = s->cfg.h, inv_h = 1.0 / h, inv_h2 = inv_h * inv_h;
    const double an = kernel_wendland_norm(DIM, h), mu = s->cfg.mu;
    const double eps_h2 = 0.01 * h * h, alpha_hs = s->cfg.alpha_av * h * s->cfg.sound_speed;
    SV_TARGET_STATE(src, ia, DIM);
    const double rha = src->rh[ia], inv_rha = 1.0 / rha, Qa = src->Q[ia], tha = src->th[ia];
    const double rhoa = src->rho[ia], Va = src->V[ia], ma = src->m[ia];
    const double inv_s2 = 1.0 / (s->cfg.sound_speed * s->cfg.sound_speed);
    const double rho0 = s->cfg.rho0, rho_dust = s->cfg.rho_dust;
    const double gx = s->cfg.gravity[0], gy = s->cfg.gravity[1], gz = s->cfg.gravity[2];
    const double fa = laminar_factor(mu, inv_rha);
    SV_SOURCE_ARRAYS(src);
    const double *restrict Vb = src->V, *restrict Qb = src->Q, *restrict mb = src->m;
    const double *restrict rhb = src->rh, *restrict thb = src->th, *restrict rhob = src->rho;
    const double *restrict irhb = src->irh;
    double *restrict AX = A[0], *restrict AY = A[1], *restrict AZ = A[2];
    double *restrict DIV = A[3], *restrict DD = A[4];
    double *restrict ZX = A[5], *restrict ZY = A[6], *restrict ZZ = A[7];
    double sdiv = 0, ax = 0, ay = 0, az = 0, sdd = 0, zx = 0, zy = 0, zz = 0;
    SV_HALF_SHELL(s, src, ia, DIM, "omp simd reduction(+ : sdiv, ax, ay, az, sdd, zx, zy, zz, cnt)",
        const double F = an * kernel_f_shape(t, inv_h2);
        sdiv += term_continuity(Vb[j], F, vr);
        DIV[j] += term_continuity(Va, F, vr);
        if (M & LL_ZO) {
            const double za_ = term_zero_order(Vb[j], F), zb_ = term_zero_order(Va, F);
            zx += za_ * dx;
            zy += za_ * dy;
            zz += za_ * dz;
            ZX[j] -= zb_ * dx;
            ZY[j] -= zb_ * dy;
            if (DIM == 3)
                ZZ[j] -= zb_ * dz;
        }
        double ca = 0.0, cb = 0.0;
        if (M & LL_P) {
            ca += term_pressure_l1(Vb[j], F, Qa, Qb[j]) * inv_rha;
            cb += term_pressure_l1(Va, F, Qb[j], Qa) * irhb[j];
        }
        if (M & LL_AV) {
            const double pv = term_artvisc(1.0, F, vr, r2, rha, rhb[j], alpha_hs, eps_h2);
            ca += mb[j] * pv;
            cb += ma * pv;
        }
        double la = 0.0, lb = 0.0;
        if (M & LL_LAM) {
            la = fa * term_laminar(Vb[j], F, tha, thb[j]);
            lb = laminar_factor(mu, irhb[j]) * term_laminar(Va, F, thb[j], tha);
        }
        ax += ca * dx + la * ux;
        ay += ca * dy + la * uy;
        az += ca * dz + la * uz;
        AX[j] -= cb * dx + lb * ux;
        AY[j] -= cb * dy + lb * uy;
        if (DIM == 3)
            AZ[j] -= cb * dz + lb * uz;
        if (M & LL_DD) {
            const double mix = density_diffusion_mixture(tha, thb[j], rho0, rho_dust, inv_s2);
            const double fr = gx * dx + gy * dy + gz * dz;
            sdd += term_density_diffusion(Vb[j], F, rhoa, rhob[j], mix, fr);
            DD[j] += term_density_diffusion(Va, F, rhob[j], rhoa, mix, -fr);
        }
    )
    DIV[ia] += sdiv;
    AX[ia] += ax;
    AY[ia] += ay;
    if (DIM == 3)
        AZ[ia] += az;
    if (M & LL_DD)
        DD[ia] += sdd;
    if (M & LL_ZO) {
        ZX[ia] += zx;
        ZY[ia] += zy;
        if (DIM == 3)
            ZZ[ia] += zz;
    }
    return 2 * (long)cnt; /* each pair counted for both particles */
}

#define LS_INSTANCE(DIM, M)                                                         \
    SV_SYM_PASS(ls_##DIM##_##M, (sv_sim * s), &s->lpack, DIM, 2, , , ll_sym_target(s, i, DIM, M), )
/* the reachable term sets: no LL_WALL (the ghost pass is a gather), LL_ZO only with LL_P */
LS_INSTANCE(2, 0) LS_INSTANCE(2, 1) LS_INSTANCE(2, 2) LS_INSTANCE(2, 3) LS_INSTANCE(2, 4) LS_INSTANCE(2, 5) LS_INSTANCE(2, 6) LS_INSTANCE(2, 7) LS_INSTANCE(2, 16) LS_INSTANCE(2, 17) LS_INSTANCE(2, 18) LS_INSTANCE(2, 19) LS_INSTANCE(2, 20) LS_INSTANCE(2, 21) LS_INSTANCE(2, 22) LS_INSTANCE(2, 23) LS_INSTANCE(2, 33) LS_INSTANCE(2, 35) LS_INSTANCE(2, 37) LS_INSTANCE(2, 39) LS_INSTANCE(2, 49) LS_INSTANCE(2, 51) LS_INSTANCE(2, 53) LS_INSTANCE(2, 55)
LS_INSTANCE(3, 0) LS_INSTANCE(3, 1) LS_INSTANCE(3, 2) LS_INSTANCE(3, 3) LS_INSTANCE(3, 4) LS_INSTANCE(3, 5) LS_INSTANCE(3, 6) LS_INSTANCE(3, 7) LS_INSTANCE(3, 16) LS_INSTANCE(3, 17) LS_INSTANCE(3, 18) LS_INSTANCE(3, 19) LS_INSTANCE(3, 20) LS_INSTANCE(3, 21) LS_INSTANCE(3, 22) LS_INSTANCE(3, 23) LS_INSTANCE(3, 33) LS_INSTANCE(3, 35) LS_INSTANCE(3, 37) LS_INSTANCE(3, 39) LS_INSTANCE(3, 49) LS_INSTANCE(3, 51) LS_INSTANCE(3, 53) LS_INSTANCE(3, 55)

typedef unsigned long long (*ls_fn)(sv_sim *);
/* index: term set M (LL_P, LL_AV, LL_LAM, LL_DD, LL_ZO bits); NULL: unreachable */
static const ls_fn ls_table[2][64] = {
    {[0] = ls_2_0, [1] = ls_2_1, [2] = ls_2_2, [3] = ls_2_3, [4] = ls_2_4, [5] = ls_2_5, [6] = ls_2_6, [7] = ls_2_7, [16] = ls_2_16, [17] = ls_2_17, [18] = ls_2_18, [19] = ls_2_19, [20] = ls_2_20, [21] = ls_2_21, [22] = ls_2_22, [23] = ls_2_23, [33] = ls_2_33, [35] = ls_2_35, [37] = ls_2_37, [39] = ls_2_39, [49] = ls_2_49, [51] = ls_2_51, [53] = ls_2_53, [55] = ls_2_55},
    {[0] = ls_3_0, [1] = ls_3_1, [2] = ls_3_2, [3] = ls_3_3, [4] = ls_3_4, [5] = ls_3_5, [6] = ls_3_6, [7] = ls_3_7, [16] = ls_3_16, [17] = ls_3_17, [18] = ls_3_18, [19] = ls_3_19, [20] = ls_3_20, [21] = ls_3_21, [22] = ls_3_22, [23] = ls_3_23, [33] = ls_3_33, [35] = ls_3_35, [37] = ls_3_37, [39] = ls_3_39, [49] = ls_3_49, [51] = ls_3_51, [53] = ls_3_53, [55] = ls_3_55}};

/* The periodic images of pack PK (its block 1) as a one-block source in *img, for the
 * gather passes that follow a symmetric one; 0 when PK has none. */
static int image_block(const sv_sim *s, const sv_pack *pk, sv_pack *img)
{
    if (pk->nblk != 2 || pk->n == pk->ntgt)
        return 0;
    *img = *pk;
    img->start = pk->start + s->ncell;
    img->nblk = 1;
    return 1;
}

/* Grow the pack-order sums of the symmetric pass to n entries, the new part zero (the
 * sums are kept zero between passes: sv_pass_liquid_liquid clears what it reads); 0 when
 * out of memory. */
static int sym_reserve(sv_sim *s, long n)
{
    if (n <= s->sacc_cap)
        return 1;
    const long cap = n + n / 2 + 16;
    for (int k = 0; k < SV_SYM_ACC; k++) {
        if (!sv_grow((void **)&s->sacc[k], sizeof(double), cap)) /* the new part zero */
            return 0;
    }
    s->sacc_cap = cap;
    return 1;
}

/* The liquid's own pair terms.  ghosts = 0: the real pairs in the symmetric form (each
 * once), then the periodic images (block 1 of the pack) in the gather form; both write
 * the same terms.  ghosts = 1: the wall ghosts (gpack), gather form.  Returns 0, or
 * SV_ERR_NOMEM when the sums of the symmetric pass cannot be allocated. */
sv_status sv_pass_liquid_liquid(sv_sim *s, const sv_pack *src, int ghosts)
{
    /* rate_mask: fault attribution; continuity always runs with the liquid */
    const unsigned ran = (SV_SET_LL_EFFECTS & s->eff & s->rate_mask) |
                         SV_EFF_LIQUID_CONTINUITY | (ghosts ? SV_SET_GHOSTS_EFFECTS : 0u);
    const unsigned M = ((ran & SV_EFF_PRESSURE) ? LL_P : 0) | ((ran & SV_EFF_ARTVISC) ? LL_AV : 0) |
                       ((ran & SV_EFF_LAMINAR) ? LL_LAM : 0) |
                       ((ran & SV_EFF_DENSITY_DIFFUSION) ? LL_DD : 0) |
                       ((ran & SV_EFF_PRESSURE) && coupling_bit(s) ? LL_ZO : 0);
    const int dim = s->cfg.dim;
    if (ghosts) {
        sv_credit(s, ran, ll_table[dim - 2][M | LL_WALL](s, src, s->lpack.wall, s->lpack.nwall));
        return SV_OK;
    }
    sv_pack *pk = &s->lpack;
    const long n = pk->ntgt; /* the real entries: 0 .. n - 1, block 0 */
    if (!sym_reserve(s, n))
        return SV_ERR_NOMEM;
    unsigned long long np = ls_table[dim - 2][M](s);
    /* the pack-order sums to the particles, with the finishers (12') and (8) as
     * ll_target applies them; each sum read is cleared for the next pass */
    sv_phase *L = &s->ph[SV_LIQUID];
    double *const *A = s->sacc;
    const double dd = s->cfg.delta;
    SV_PAR_FOR(s, n > SV_STREAM_MIN, , k, n, {
        const long id = pk->id[k];
        for (int a = 0; a < dim; a++) {
            L->a[a][id] += A[a][k];
            A[a][k] = 0.0;
        }
        L->div[id] += A[3][k];
        A[3][k] = 0.0;
        if (M & LL_DD) {
            L->drh[id] += density_diffusion_rate(dd, s->cfg.h, s->cfg.sound_speed, pk->th[k],
                                                 A[4][k]);
            A[4][k] = 0.0;
        }
        if (M & LL_ZO)
            for (int a = 0; a < dim; a++) {
                L->g0[a][id] += A[5 + a][k];
                A[5 + a][k] = 0.0;
            }
    });
    sv_pack img;
    if (image_block(s, pk, &img))
        np += ll_table[dim - 2][M](s, &img, pk->per, pk->nper);
    sv_credit(s, ran, np);
    return SV_OK;
}

/* ---------------- liquid <- dust -------------------------------------------- */
SV_INLINE long ld_target(sv_sim *s, const sv_pack *src, long ia, const int DIM, const unsigned M,
                         const int LAW, double *trel_min)
{
    const sv_pack *tg = &s->lpack;
    sv_phase *L = &s->ph[SV_LIQUID];
    const long id = tg->id[ia];
    const double h = s->cfg.h, inv_h = 1.0 / h, inv_h2 = inv_h * inv_h;
    const double an = kernel_wendland_norm(DIM, h), bn = kernel_drag_norm(DIM, h);
    SV_TARGET_STATE(tg, ia, DIM);
    const double rha = tg->rh[ia];
    const drag_coef dc = (M & LD_DRAG) ? pack_drag_coef(tg, ia) : no_drag;
    SV_SOURCE_ARRAYS(src);
    const double *restrict mj = src->m, *restrict thj = src->th, *restrict Vj = src->V;
    const double *restrict irhj = src->irh, *restrict ptj = src->p;
    const double *restrict cmx = src->cm[0], *restrict cmy = src->cm[1], *restrict cmz = src->cm[2];
    const double inv_rha = 1.0 / rha, pa = tg->p[ia];
    double gx = 0, gy = 0, gz = 0, sth = 0, fx = 0, fy = 0, fz = 0, rmax = 0.0;
    SV_GATHER(s, src, DIM,
              "omp simd reduction(+ : gx, gy, gz, sth, fx, fy, fz, cnt) reduction(max : rmax)",
        if (M & (LD_BUOY | LD_THETA)) {
            const double F = an * kernel_f_shape(t, inv_h2);
            if (M & LD_BUOY) {
                if (M & LD_CONS) { /* the reaction uses the dust's renormalisation */
                    const double b = term_buoyancy_liquid_consistent(mj[j], pa, ptj[j], F);
                    gx += b * cmx[j] * dx;
                    gy += b * cmy[j] * dy;
                    gz += b * cmz[j] * dz;
                } else {
                    const double b = term_buoyancy_liquid(mj[j], F);
                    gx += b * dx;
                    gy += b * dy;
                    gz += b * dz;
                }
            }
            if (M & LD_THETA)
                sth += term_theta_evolution(mj[j], F, vr);
        }
        if (M & LD_DRAG) {
            const double dor2 = bn * kernel_d_over_r2_shape(t, inv_h2);
            const double K =
                drag_k_law(LAW, &dc, sqrt(ux * ux + uy * uy + uz * uz), thj[j]);
            const double c = term_drag((double)DIM, Vj[j], K, inv_rha, vr, dor2);
            fx += c * dx;
            fy += c * dy;
            fz += c * dz;
            const double rate = t > 0.0 ? drag_rate(K, inv_rha, irhj[j]) : 0.0;
            rmax = rate > rmax ? rate : rmax;
        }
    )
    const double inv_rd = 1.0 / s->cfg.rho_dust;
    if (M & LD_BUOY) {
        const double f = (M & LD_CONS) ? buoyancy_liquid_consistent_factor(rha, inv_rd)
                                       : buoyancy_liquid_factor(pa, rha, inv_rd);
        fx += f * gx;
        fy += f * gy;
        fz += f * gz;
    }
    if (M & LD_THETA)
        L->dth[id] += theta_evolution_rate(inv_rd, sth);
    add_acceleration(L, id, fx, fy, fz, DIM);
    const double tk = rmax > 0.0 ? 1.0 / rmax : INFINITY;
    *trel_min = tk < *trel_min ? tk : *trel_min;
    return (long)cnt;
}

/* targets: the liquid entries list[0 .. nlist - 1] (all real ones, or those an image or
 * a ghost source can reach) */
#define LD_INSTANCE(DIM, M, LAW)                                                    \
    SV_PASS(ld_##DIM##_##M##_##LAW, (sv_sim * s, const sv_pack *src, const long *list, \
                                     long nlist, double *tmin_out),                 \
            nlist, reduction(min : tmin), double tmin = INFINITY;,                  \
            ld_target(s, src, list[k], DIM, M, LAW, &tmin), *tmin_out = tmin;)
#define LD_LAWS(DIM, M) LD_INSTANCE(DIM, M, 0) LD_INSTANCE(DIM, M, 1) LD_INSTANCE(DIM, M, 2)
LD_LAWS(2, 1) LD_LAWS(2, 2) LD_LAWS(2, 3) LD_LAWS(2, 4) LD_LAWS(2, 5) LD_LAWS(2, 6) LD_LAWS(2, 7)
LD_LAWS(3, 1) LD_LAWS(3, 2) LD_LAWS(3, 3) LD_LAWS(3, 4) LD_LAWS(3, 5) LD_LAWS(3, 6) LD_LAWS(3, 7)
LD_LAWS(2, 9) LD_LAWS(2, 11) LD_LAWS(2, 13) LD_LAWS(2, 15)
LD_LAWS(3, 9) LD_LAWS(3, 11) LD_LAWS(3, 13) LD_LAWS(3, 15)

typedef unsigned long long (*ld_fn)(sv_sim *, const sv_pack *, const long *, long, double *);
#define LD_ROW(DIM, M) {ld_##DIM##_##M##_0, ld_##DIM##_##M##_1, ld_##DIM##_##M##_2}
#define LD_NONE {0, 0, 0}
/* index: term set M; LD_CONS only with LD_BUOY (the other rows are never selected) */
static const ld_fn ld_table[2][16][3] = {
    {LD_NONE, LD_ROW(2, 1), LD_ROW(2, 2), LD_ROW(2, 3), LD_ROW(2, 4), LD_ROW(2, 5), LD_ROW(2, 6),
     LD_ROW(2, 7), LD_NONE, LD_ROW(2, 9), LD_NONE, LD_ROW(2, 11), LD_NONE, LD_ROW(2, 13),
     LD_NONE, LD_ROW(2, 15)},
    {LD_NONE, LD_ROW(3, 1), LD_ROW(3, 2), LD_ROW(3, 3), LD_ROW(3, 4), LD_ROW(3, 5), LD_ROW(3, 6),
     LD_ROW(3, 7), LD_NONE, LD_ROW(3, 9), LD_NONE, LD_ROW(3, 11), LD_NONE, LD_ROW(3, 13),
     LD_NONE, LD_ROW(3, 15)}};

/* ---------------- liquid <-> dust, one pass per pair (gather.h) --------------
 * The pairs of a real liquid particle a and a real active dust particle j (block 0 of
 * dpack) once: a receives L2, L3 and (19) as ld_target gives them, j receives D2 and D3
 * as dl_target gives them, with the pair's F, D/r^2 and K computed once (the same K on
 * both sides: the pair drag conserves momentum by construction).  The dust sums in
 * dust-pack order: A[0..2] the buoyancy sum of D2 before its finisher, A[3..5] the drag
 * acceleration D3; sv_pass_liquid_dust adds them to the dust. */
SV_INLINE long lx_target(sv_sim *s, long ia, const int DIM, const unsigned M, const int LAW,
                         double *trel_min)
{
    const sv_pack *tg = &s->lpack, *src = &s->dpack;
    sv_phase *L = &s->ph[SV_LIQUID];
    double *const *A = s->sacc;
    const long id = tg->id[ia];
    const double h = s->cfg.h, inv_h = 1.0 / h, inv_h2 = inv_h * inv_h;
    const double an = kernel_wendland_norm(DIM, h), bn = kernel_drag_norm(DIM, h);
    SV_TARGET_STATE(tg, ia, DIM);
    const double rha = tg->rh[ia], Va = tg->V[ia];
    const drag_coef dc = (M & LD_DRAG) ? pack_drag_coef(tg, ia) : no_drag;
    SV_SOURCE_ARRAYS(src);
    const double *restrict mj = src->m, *restrict thj = src->th, *restrict Vj = src->V;
    const double *restrict irhj = src->irh, *restrict ptj = src->p;
    const double *restrict cmx = src->cm[0], *restrict cmy = src->cm[1], *restrict cmz = src->cm[2];
    double *restrict GX = A[0], *restrict GY = A[1], *restrict GZ = A[2];
    double *restrict FX = A[3], *restrict FY = A[4], *restrict FZ = A[5];
    const double inv_rha = 1.0 / rha, pa = tg->p[ia];
    double gx = 0, gy = 0, gz = 0, sth = 0, fx = 0, fy = 0, fz = 0, rmax = 0.0;
    double cnt = 0.0;
    {
        long r0_[SV_MAX_RANGES], r1_[SV_MAX_RANGES];
        sv_pack real = *src; /* the real dust only: block 1 (images) is a gather source */
        real.nblk = 1;
        const int nr_ = stencil_ranges(s, &real, xa, ya, za, DIM, r0_, r1_);
        if (nr_ == 0) /* no dust near a: nothing to add (most of the liquid, usually) */
            return 0;
        SV_RANGE_LOOP(DIM,
                      "omp simd reduction(+ : gx, gy, gz, sth, fx, fy, fz, cnt) reduction(max : rmax)",
            if (M & (LD_BUOY | LD_THETA)) {
                const double F = an * kernel_f_shape(t, inv_h2);
                if (M & LD_BUOY) {
                    if (M & LD_CONS) { /* the reaction uses the dust's renormalisation */
                        const double b = term_buoyancy_liquid_consistent(mj[j], pa, ptj[j], F);
                        gx += b * cmx[j] * dx;
                        gy += b * cmy[j] * dy;
                        gz += b * cmz[j] * dz;
                        const double e = term_buoyancy_dust_consistent(Va, pa, ptj[j], F);
                        GX[j] -= e * dx;
                        GY[j] -= e * dy;
                        if (DIM == 3)
                            GZ[j] -= e * dz;
                    } else {
                        const double b = term_buoyancy_liquid(mj[j], F);
                        gx += b * dx;
                        gy += b * dy;
                        gz += b * dz;
                        const double e = term_buoyancy_dust(Va, pa, F);
                        GX[j] -= e * dx;
                        GY[j] -= e * dy;
                        if (DIM == 3)
                            GZ[j] -= e * dz;
                    }
                }
                if (M & LD_THETA)
                    sth += term_theta_evolution(mj[j], F, vr);
            }
            if (M & LD_DRAG) {
                const double dor2 = bn * kernel_d_over_r2_shape(t, inv_h2);
                const double K =
                    drag_k_law(LAW, &dc, sqrt(ux * ux + uy * uy + uz * uz), thj[j]);
                const double c = term_drag((double)DIM, Vj[j], K, inv_rha, vr, dor2);
                fx += c * dx;
                fy += c * dy;
                fz += c * dz;
                const double e = term_drag((double)DIM, Va, K, irhj[j], vr, dor2);
                FX[j] -= e * dx;
                FY[j] -= e * dy;
                if (DIM == 3)
                    FZ[j] -= e * dz;
                const double rate = t > 0.0 ? drag_rate(K, inv_rha, irhj[j]) : 0.0;
                rmax = rate > rmax ? rate : rmax;
            }
        )
    }
    const double inv_rd = 1.0 / s->cfg.rho_dust;
    if (M & LD_BUOY) {
        const double f = (M & LD_CONS) ? buoyancy_liquid_consistent_factor(rha, inv_rd)
                                       : buoyancy_liquid_factor(pa, rha, inv_rd);
        fx += f * gx;
        fy += f * gy;
        fz += f * gz;
    }
    if (M & LD_THETA)
        L->dth[id] += theta_evolution_rate(inv_rd, sth);
    add_acceleration(L, id, fx, fy, fz, DIM);
    const double tk = rmax > 0.0 ? 1.0 / rmax : INFINITY;
    *trel_min = tk < *trel_min ? tk : *trel_min;
    return (long)cnt;
}

/* liquid targets in the strips of the liquid pack; a target writes the dust of its
 * stencil, in its strip and the two beside it: three colours */
#define LX_INSTANCE(DIM, M, LAW)                                                    \
    SV_SYM_PASS(lx_##DIM##_##M##_##LAW, (sv_sim * s, double *tmin_out), &s->lpack, DIM, 3, \
                reduction(min : tmin), double tmin = INFINITY;,                     \
                lx_target(s, i, DIM, M, LAW, &tmin), *tmin_out = tmin;)
#define LX_LAWS(DIM, M) LX_INSTANCE(DIM, M, 0) LX_INSTANCE(DIM, M, 1) LX_INSTANCE(DIM, M, 2)
LX_LAWS(2, 1) LX_LAWS(2, 2) LX_LAWS(2, 3) LX_LAWS(2, 4) LX_LAWS(2, 5) LX_LAWS(2, 6) LX_LAWS(2, 7)
LX_LAWS(3, 1) LX_LAWS(3, 2) LX_LAWS(3, 3) LX_LAWS(3, 4) LX_LAWS(3, 5) LX_LAWS(3, 6) LX_LAWS(3, 7)
LX_LAWS(2, 9) LX_LAWS(2, 11) LX_LAWS(2, 13) LX_LAWS(2, 15)
LX_LAWS(3, 9) LX_LAWS(3, 11) LX_LAWS(3, 13) LX_LAWS(3, 15)

typedef unsigned long long (*lx_fn)(sv_sim *, double *);
#define LX_ROW(DIM, M) {lx_##DIM##_##M##_0, lx_##DIM##_##M##_1, lx_##DIM##_##M##_2}
/* index: term set M as ld_table */
static const lx_fn lx_table[2][16][3] = {
    {LD_NONE, LX_ROW(2, 1), LX_ROW(2, 2), LX_ROW(2, 3), LX_ROW(2, 4), LX_ROW(2, 5), LX_ROW(2, 6),
     LX_ROW(2, 7), LD_NONE, LX_ROW(2, 9), LD_NONE, LX_ROW(2, 11), LD_NONE, LX_ROW(2, 13),
     LD_NONE, LX_ROW(2, 15)},
    {LD_NONE, LX_ROW(3, 1), LX_ROW(3, 2), LX_ROW(3, 3), LX_ROW(3, 4), LX_ROW(3, 5), LX_ROW(3, 6),
     LX_ROW(3, 7), LD_NONE, LX_ROW(3, 9), LD_NONE, LX_ROW(3, 11), LD_NONE, LX_ROW(3, 13),
     LD_NONE, LX_ROW(3, 15)}};

/* Sources: the active dust, and the deposited dust (xpack, neighbours.c).  The liquid
 * reads a deposited particle exactly as an active one at rest: it is still in theta
 * ((22) sums it, (19) remembers it), so L1 sees it through theta and L2 must see it
 * too, or L1 + L2 no longer add up to -grad p / rho_L above a pile (docs/model.md 9).
 * The dust side (D2, D3, (13')) has no deposited targets: the bottom holds them.
 * The wall ghosts of both (dgpack, xgpack, mirrored position and velocity M u) are
 * sources of L2 and (19), not of the drag L3: the liquid's own ghosts carry
 * theta_g = theta_b, so L1 sees theta mirrored at the wall, and L2 must see the dust
 * mirrored too (docs/model.md 9, dust wall ghosts). */
sv_status sv_pass_liquid_dust(sv_sim *s)
{
    const unsigned ran = SV_SET_LD_EFFECTS & s->eff & s->rate_mask; /* rate_mask: attribution */
    const unsigned M = ((ran & SV_EFF_BUOYANCY) ? LD_BUOY | coupling_bit(s) : 0) |
                       ((ran & SV_EFF_DRAG) ? LD_DRAG : 0) |
                       ((ran & SV_EFF_THETA_EVOLUTION) ? LD_THETA : 0);
    /* the dust's side of the real pairs (D2, D3: the terms of SV_SET_DL) */
    const unsigned rdl = SV_SET_DL_EFFECTS & s->eff & s->rate_mask;
    sv_pack *dp = &s->dpack;
    const long nd = dp->ntgt;
    sv_pack dimg = *dp; /* the dust images, block 1 of dpack, as a one-block source */
    dimg.start = dp->nblk == 2 ? dp->start + s->ncell : dp->start;
    dimg.n = dp->nblk == 2 ? dp->n - nd : 0;
    dimg.nblk = 1;
    const sv_pack *srcs[5] = {&s->dpack, &dimg, &s->xpack, &s->dgpack, &s->xgpack};
    unsigned long long np = 0, ng = 0;
    s->trel_min = INFINITY;
    if (!M || s->lpack.ntgt == 0)
        return SV_OK;
    for (int k = 0; k < 5; k++) {
        double tmin = INFINITY;
        const unsigned Mk = k < 3 ? M : (M & ~(unsigned)LD_DRAG);
        if (srcs[k]->n == 0 || !Mk || (k == 0 && nd == 0))
            continue;
        unsigned long long n;
        if (k == 0) { /* the real pairs, both sides (lx_target) */
            if (!sym_reserve(s, nd))
                return SV_ERR_NOMEM;
            n = lx_table[s->cfg.dim - 2][Mk][s->cfg.drag_law](s, &tmin);
            sv_phase *D = &s->ph[SV_DUST];
            double *const *A = s->sacc;
            const int dim = s->cfg.dim, cons = (Mk & LD_CONS) != 0;
            const double f = buoyancy_dust_factor(s->cfg.rho_dust);
            SV_PAR_FOR(s, nd > SV_STREAM_MIN, , e, nd, { /* D2's finisher as dl_target applies it */
                const long id = dp->id[e];
                for (int a = 0; a < dim; a++) {
                    const double g = cons ? A[a][e] * dp->cm[a][e] : A[a][e];
                    D->a[a][id] += A[3 + a][e] + f * g;
                    A[a][e] = A[3 + a][e] = 0.0;
                }
            });
            if (rdl)
                sv_credit(s, rdl, n);
        } else { /* images: the targets near a periodic side; ghosts: near a wall */
            const sv_pack *lp = &s->lpack;
            const long *list = k == 1 ? lp->per : k == 2 ? lp->tgt : lp->wall;
            const long nl = k == 1 ? lp->nper : k == 2 ? lp->ntgt : lp->nwall;
            n = ld_table[s->cfg.dim - 2][Mk][s->cfg.drag_law](s, srcs[k], list, nl, &tmin);
        }
        if (k < 3) {
            np += n;
            s->trel_min = tmin < s->trel_min ? tmin : s->trel_min;
        } else {
            ng += n;
        }
    }
    if (np > 0)
        sv_credit(s, ran, np);
    if (ng > 0)
        sv_credit(s, (ran & ~(unsigned)SV_EFF_DRAG) | SV_SET_GHOSTS_EFFECTS, ng);
    return SV_OK;
}

/* ---------------- dust <- liquid -------------------------------------------- */
SV_INLINE long dl_target(sv_sim *s, const sv_pack *src, long ia, const int DIM, const unsigned M,
                         const int LAW)
{
    const sv_pack *tg = &s->dpack;
    sv_phase *D = &s->ph[SV_DUST];
    const long id = tg->id[ia];
    const double h = s->cfg.h, inv_h = 1.0 / h, inv_h2 = inv_h * inv_h;
    const double an = kernel_wendland_norm(DIM, h), bn = kernel_drag_norm(DIM, h);
    SV_TARGET_STATE(tg, ia, DIM);
    const double rha = tg->rh[ia], tha = tg->th[ia];
    SV_SOURCE_ARRAYS(src);
    const double *restrict Vb = src->V, *restrict pb = src->p;
    const double inv_rha = 1.0 / rha, pti = tg->p[ia];
    const double *restrict dA = src->dA, *restrict dB = src->dB, *restrict dC = src->dC;
    const double *restrict dre = src->dre;
    double gx = 0, gy = 0, gz = 0, fx = 0, fy = 0, fz = 0;
    SV_GATHER(s, src, DIM, "omp simd reduction(+ : gx, gy, gz, fx, fy, fz, cnt)",
        if (M & LD_BUOY) {
            const double F = an * kernel_f_shape(t, inv_h2);
            const double b = (M & LD_CONS) ? term_buoyancy_dust_consistent(Vb[j], pb[j], pti, F)
                                           : term_buoyancy_dust(Vb[j], pb[j], F);
            gx += b * dx;
            gy += b * dy;
            gz += b * dz;
        }
        if (M & LD_DRAG) {
            const drag_coef dc = {dA[j], dB[j], dC[j], dre[j]};
            const double dor2 = bn * kernel_d_over_r2_shape(t, inv_h2);
            const double K =
                drag_k_law(LAW, &dc, sqrt(ux * ux + uy * uy + uz * uz), tha);
            const double c = term_drag((double)DIM, Vb[j], K, inv_rha, vr, dor2);
            fx += c * dx;
            fy += c * dy;
            fz += c * dz;
        }
    )
    if (M & LD_BUOY) {
        const double f = buoyancy_dust_factor(s->cfg.rho_dust);
        if (M & LD_CONS) { /* 2.11: the first-moment renormalisation of the dust */
            gx *= tg->cm[0][ia];
            gy *= tg->cm[1][ia];
            gz *= tg->cm[2][ia];
        }
        fx += f * gx;
        fy += f * gy;
        fz += f * gz;
    }
    add_acceleration(D, id, fx, fy, fz, DIM);
    return (long)cnt;
}

/* targets: the dust entries list[0 .. nlist - 1] (those the liquid's images or ghosts
 * can reach) */
#define DL_INSTANCE(DIM, M, LAW)                                                    \
    SV_PASS(dl_##DIM##_##M##_##LAW, (sv_sim * s, const sv_pack *src, const long *list, \
                                     long nlist), nlist,                            \
            , , dl_target(s, src, list[k], DIM, M, LAW), )
#define DL_LAWS(DIM, M) DL_INSTANCE(DIM, M, 0) DL_INSTANCE(DIM, M, 1) DL_INSTANCE(DIM, M, 2)
DL_LAWS(2, 1) DL_LAWS(2, 2) DL_LAWS(2, 3) DL_LAWS(2, 9) DL_LAWS(2, 11)
DL_LAWS(3, 1) DL_LAWS(3, 2) DL_LAWS(3, 3) DL_LAWS(3, 9) DL_LAWS(3, 11)

typedef unsigned long long (*dl_fn)(sv_sim *, const sv_pack *, const long *, long);
#define DL_ROW(DIM, M) {dl_##DIM##_##M##_0, dl_##DIM##_##M##_1, dl_##DIM##_##M##_2}
/* index: term set M (LD_BUOY, LD_DRAG; LD_CONS only with LD_BUOY) */
static const dl_fn dl_table[2][12][3] = {
    {LD_NONE, DL_ROW(2, 1), DL_ROW(2, 2), DL_ROW(2, 3), LD_NONE, LD_NONE, LD_NONE, LD_NONE,
     LD_NONE, DL_ROW(2, 9), LD_NONE, DL_ROW(2, 11)},
    {LD_NONE, DL_ROW(3, 1), DL_ROW(3, 2), DL_ROW(3, 3), LD_NONE, LD_NONE, LD_NONE, LD_NONE,
     LD_NONE, DL_ROW(3, 9), LD_NONE, DL_ROW(3, 11)}};

void sv_pass_dust_liquid(sv_sim *s, const sv_pack *src, int ghosts)
{
    /* rate_mask: fault attribution; ghosts enter the buoyancy sum D2 only (docs/model.md 9) */
    const unsigned ran = (SV_SET_DL_EFFECTS & s->eff & s->rate_mask &
                          ~(ghosts ? (unsigned)SV_EFF_DRAG : 0u));
    const unsigned M = ((ran & SV_EFF_BUOYANCY) ? LD_BUOY | coupling_bit(s) : 0) |
                       ((ran & SV_EFF_DRAG) ? LD_DRAG : 0);
    if (!M || s->dpack.ntgt == 0 || src->n == 0)
        return;
    if (ghosts) {
        sv_credit(s, ran | SV_SET_GHOSTS_EFFECTS,
                  dl_table[s->cfg.dim - 2][M][s->cfg.drag_law](s, src, s->dpack.wall, s->dpack.nwall));
        return;
    }
    /* the liquid's real entries gave their pairs in sv_pass_liquid_dust's one pass: here
     * its images only, block 1 of lpack */
    sv_pack img;
    if (!image_block(s, src, &img))
        return;
    sv_credit(s, ran, dl_table[s->cfg.dim - 2][M][s->cfg.drag_law](s, &img, s->dpack.per,
                                                                    s->dpack.nper));
}

/* ---------------- dust <-> dust (13'), symmetric (gather.h) ------------------
 * Each pair of real active dust particles once: a gets V_j F (u_aj . r_aj), j gets
 * V_a F (u_ja . r_ja), the same product with V_a (vr is symmetric).  Sums in dust-pack
 * order in A[0]; the periodic images (block 1) then add theirs to the same sums in the
 * gather form (dd_image_target), and sv_pass_dust_dust applies the finisher. */
SV_INLINE long dd_sym_target(sv_sim *s, long ia, const int DIM)
{
    const sv_pack *src = &s->dpack;
    double *restrict DIV = s->sacc[0];
    const double h = s->cfg.h, inv_h = 1.0 / h, inv_h2 = inv_h * inv_h;
    const double an = kernel_wendland_norm(DIM, h);
    SV_TARGET_STATE(src, ia, DIM);
    SV_SOURCE_ARRAYS(src);
    const double *restrict Vj = src->V;
    const double Va = src->V[ia];
    double sdiv = 0;
    SV_HALF_SHELL(s, src, ia, DIM, "omp simd reduction(+ : sdiv, cnt)",
        const double F = an * kernel_f_shape(t, inv_h2);
        sdiv += term_continuity(Vj[j], F, vr);
        DIV[j] += term_continuity(Va, F, vr);
    )
    DIV[ia] += sdiv;
    return 2 * (long)cnt; /* each pair counted for both particles */
}

/* the images SRC of the dust near a periodic side: gather form into A[0] of the target */
SV_INLINE long dd_image_target(sv_sim *s, const sv_pack *src, long ia, const int DIM)
{
    const sv_pack *tg = &s->dpack;
    const double h = s->cfg.h, inv_h = 1.0 / h, inv_h2 = inv_h * inv_h;
    const double an = kernel_wendland_norm(DIM, h);
    SV_TARGET_STATE(tg, ia, DIM);
    SV_SOURCE_ARRAYS(src);
    const double *restrict Vj = src->V;
    double sdiv = 0;
    SV_GATHER(s, src, DIM, "omp simd reduction(+ : sdiv, cnt)",
        const double F = an * kernel_f_shape(t, inv_h2);
        sdiv += term_continuity(Vj[j], F, vr);
    )
    s->sacc[0][ia] += sdiv;
    return (long)cnt;
}

#define DD_INSTANCE(DIM)                                                            \
    SV_SYM_PASS(dds_##DIM, (sv_sim * s), &s->dpack, DIM, 2, , , dd_sym_target(s, i, DIM), ) \
    SV_PASS(ddi_##DIM, (sv_sim * s, const sv_pack *src), s->dpack.nper, , ,        \
            dd_image_target(s, src, s->dpack.per[k], DIM), )
DD_INSTANCE(2)
DD_INSTANCE(3)

sv_status sv_pass_dust_dust(sv_sim *s)
{
    sv_pack *dp = &s->dpack;
    const long n = dp->ntgt; /* the real entries: 0 .. n - 1, block 0 */
    if (n == 0)
        return SV_OK;
    if (!sym_reserve(s, n))
        return SV_ERR_NOMEM;
    const int d3 = s->cfg.dim == 3;
    unsigned long long np = d3 ? dds_3(s) : dds_2(s);
    sv_pack img;
    if (image_block(s, dp, &img))
        np += d3 ? ddi_3(s, &img) : ddi_2(s, &img);
    sv_phase *D = &s->ph[SV_DUST];
    double *restrict A0 = s->sacc[0];
    SV_PAR_FOR(s, n > SV_STREAM_MIN, , k, n, { /* the finisher (13'); the sums cleared */
        const long id = dp->id[k];
        D->div[id] = A0[k];
        D->drh[id] = continuity_rate(dp->rh[k], A0[k]);
        A0[k] = 0.0;
    });
    sv_credit(s, SV_SET_DD_EFFECTS, np);
    return SV_OK;
}

/* ---------------- summations: (22) and the dust summation density ----------- */
/* out[id] = sum over src of m_j W_aj (add: out[id] += the sum); returns the pairs */
SV_INLINE long sum_target(const sv_sim *s, const sv_pack *tg, const sv_pack *src, long k,
                          const int DIM, double *out, int add)
{
    const long ia = tg->tgt[k];
    const double h = s->cfg.h, inv_h = 1.0 / h;
    const double an = kernel_wendland_norm(DIM, h);
    SV_TARGET_STATE(tg, ia, DIM);
    SV_SOURCE_ARRAYS(src);
    const double *restrict mj = src->m;
    double sum = 0;
    SV_GATHER(s, src, DIM, "omp simd reduction(+ : sum, cnt)",
        sum += term_summation(mj[j], an * kernel_w_shape(t));
    )
    const long id = tg->id[ia];
    out[id] = add ? out[id] + sum : sum;
    return (long)cnt;
}

#define SUM_INSTANCE(DIM)                                                           \
    SV_PASS(sum_##DIM, (sv_sim *s, const sv_pack *tg, const sv_pack *src,     \
                        double *out, int add),                                      \
            tg->ntgt, , , sum_target(s, tg, src, k, DIM, out, add), )
SUM_INSTANCE(2)
SUM_INSTANCE(3)

/* out = sum over src of m_j W (add: out += the sum) */
static unsigned long long summation(sv_sim *s, const sv_pack *tg, const sv_pack *src,
                                    double *out, int add)
{
    return s->cfg.dim == 2 ? sum_2(s, tg, src, out, add) : sum_3(s, tg, src, out, add);
}

/* (22): theta_a = 1 - (1/rho_D) sum_j m_j W_aj, written into the liquid theta. */
void sv_pass_theta_summation(sv_sim *s)
{
    sv_phase *L = &s->ph[SV_LIQUID];
    const sv_pack *tg = &s->lpack;
    unsigned long long np = 0;
    if (s->dpack.n > 0)
        np = summation(s, tg, &s->dpack, L->theta, 0);
    else
        for (long k = 0; k < tg->ntgt; k++)
            L->theta[tg->id[tg->tgt[k]]] = 0.0;
    if (s->xpack.n > 0) /* deposited dust (neighbours.c) */
        np += summation(s, tg, &s->xpack, L->theta, 1);
    if (s->dgpack.n > 0) /* dust wall ghosts, active and deposited (neighbours.c) */
        np += summation(s, tg, &s->dgpack, L->theta, 1);
    if (s->xgpack.n > 0)
        np += summation(s, tg, &s->xgpack, L->theta, 1);
    const double inv_rd = 1.0 / s->cfg.rho_dust;
    for (long k = 0; k < tg->ntgt; k++) {
        const long id = tg->id[tg->tgt[k]];
        L->theta[id] = theta_summation(inv_rd, L->theta[id]);
    }
    sv_credit(s, SV_EFF_THETA_SUMMATION, np);
}

/* dust summation density rhohat_i = sum_j m_j W_ij (self included). */
void sv_pass_dust_summation(sv_sim *s)
{
    sv_phase *D = &s->ph[SV_DUST];
    const unsigned long long np = summation(s, &s->dpack, &s->dpack, D->rhohat, 0);
    sv_credit(s, SV_EFF_DUST_SUMMATION, np - (unsigned long long)s->dpack.ntgt);
}

/* ---------------- 2.11: the liquid pressure at the dust (consistent form) ---------
 * D->p[id] = sum_b V_b p_b W_ib / sum_b V_b W_ib and D->cm[k][id] = 1 / M_kk, M_kk =
 * sum_b V_b (r_b - r_i)_k (grad_i W_ib)_k (floored, summation.h), over the liquid (+ images)
 * and its wall ghosts, for the real entries of a dust pack (active: dpack, deposited:
 * xpack).  Runs after the liquid EOS and its packs; the dust packs take both from D
 * (evaluate.c). */
SV_INLINE long pt_target(sv_sim *s, const sv_pack *tg, long k, const int DIM)
{
    const long ia = tg->tgt[k];
    const double h = s->cfg.h, inv_h = 1.0 / h, inv_h2 = inv_h * inv_h;
    const double an = kernel_wendland_norm(DIM, h);
    SV_TARGET_STATE(tg, ia, DIM);
    const sv_pack *srcs[2] = {&s->lpack, &s->gpack};
    double num = 0.0, den = 0.0, mx = 0.0, my = 0.0, mz = 0.0;
    long np = 0;
    for (int q = 0; q < 2; q++) {
        const sv_pack *src = srcs[q];
        if (src->n == 0)
            continue;
        SV_SOURCE_ARRAYS(src);
        const double *restrict Vb = src->V, *restrict pb = src->p;
        double sn = 0.0, sd = 0.0, sx = 0.0, sy = 0.0, sz = 0.0;
        SV_GATHER(s, src, DIM, "omp simd reduction(+ : sn, sd, sx, sy, sz, cnt)",
            const double w = an * kernel_w_shape(t);
            const double F = an * kernel_f_shape(t, inv_h2);
            sn += term_shepard(Vb[j], pb[j], w);
            sd += term_shepard(Vb[j], 1.0, w);
            sx += term_first_moment(Vb[j], F, dx);
            sy += term_first_moment(Vb[j], F, dy);
            sz += term_first_moment(Vb[j], F, dz);
        )
        num += sn;
        den += sd;
        mx += sx;
        my += sy;
        mz += sz;
        np += (long)cnt;
    }
    sv_phase *D = &s->ph[SV_DUST];
    const long id = tg->id[ia];
    D->p[id] = shepard_value(num, den);
    D->cm[0][id] = first_moment_factor(mx);
    D->cm[1][id] = first_moment_factor(my);
    D->cm[2][id] = DIM == 3 ? first_moment_factor(mz) : 1.0;
    return np;
}

#define PT_INSTANCE(DIM)                                                            \
    SV_PASS(pt_##DIM, (sv_sim * s, const sv_pack *tg), tg->ntgt, , ,                \
            pt_target(s, tg, k, DIM), )
PT_INSTANCE(2)
PT_INSTANCE(3)

void sv_pass_dust_pressure(sv_sim *s)
{
    const sv_pack *tgs[2] = {&s->dpack, &s->xpack};
    unsigned long long np = 0;
    for (int k = 0; k < 2; k++)
        if (tgs[k]->ntgt > 0)
            np += s->cfg.dim == 2 ? pt_2(s, tgs[k]) : pt_3(s, tgs[k]);
    sv_credit(s, SV_EFF_BUOYANCY, np);
}

/* ---------------- semi-implicit drag (6.6), liquid <- dust and dust <- liquid --------
 * Runs after every other term, on the non-drag accelerations stored in the packs.
 * SIDE 0: targets liquid, sources dust; SIDE 1: targets dust, sources liquid.  K of a
 * pair uses the liquid particle's coefficients and the dust particle's theta (2.8). */
SV_INLINE long drag_implicit_target(sv_sim *s, long k, double dt, const int DIM,
                                    const int LAW, const int SIDE)
{
    const sv_pack *tg = SIDE ? &s->dpack : &s->lpack, *src = SIDE ? &s->lpack : &s->dpack;
    sv_phase *P = &s->ph[SIDE ? SV_DUST : SV_LIQUID];
    const long ia = tg->tgt[k], id = tg->id[ia];
    const double h = s->cfg.h, inv_h = 1.0 / h, inv_h2 = inv_h * inv_h;
    const double bn = kernel_drag_norm(DIM, h);
    SV_TARGET_STATE(tg, ia, DIM);
    const double rha = tg->rh[ia], tha = tg->th[ia];
    const double aax = tg->acc[0][ia], aay = tg->acc[1][ia];
    const double aaz = DIM == 3 ? tg->acc[2][ia] : 0.0;
    const drag_coef dca = !SIDE ? pack_drag_coef(tg, ia) : no_drag;
    SV_SOURCE_ARRAYS(src);
    const double *restrict mj = src->m, *restrict rhj = src->rh, *restrict thj = src->th;
    const double *restrict AX = src->acc[0], *restrict AY = src->acc[1];
    const double *restrict AZ = src->acc[2];
    const double *restrict dA = src->dA, *restrict dB = src->dB, *restrict dC = src->dC;
    const double *restrict dre = src->dre;
    double fx = 0, fy = 0, fz = 0;
    SV_GATHER(s, src, DIM, "omp simd reduction(+ : fx, fy, fz, cnt)",
        const double dor2 = bn * kernel_d_over_r2_shape(t, inv_h2);
        const double dar = (aax - AX[j]) * dx + (aay - AY[j]) * dy +
                           (DIM == 3 ? (aaz - AZ[j]) * dz : 0.0);
        const double u = sqrt(ux * ux + uy * uy + uz * uz);
        double K;
        if (SIDE) {
            const drag_coef dc = {dA[j], dB[j], dC[j], dre[j]};
            K = drag_k_law(LAW, &dc, u, tha);
        } else {
            K = drag_k_law(LAW, &dca, u, thj[j]);
        }
        const double c = term_drag_implicit((double)DIM, mj[j], rha, rhj[j], K, dt, vr, dar,
                                            dor2);
        fx += c * dx;
        fy += c * dy;
        fz += c * dz;
    )
    add_acceleration(P, id, fx, fy, fz, DIM);
    return (long)cnt;
}

#define DI_INSTANCE(DIM, LAW, SIDE)                                                 \
    SV_PASS(di_##DIM##_##LAW##_##SIDE, (sv_sim * s, double dt),                     \
            (SIDE) ? s->dpack.ntgt : s->lpack.ntgt, , ,                             \
            drag_implicit_target(s, k, dt, DIM, LAW, SIDE), )
#define DI_SIDES(DIM, LAW) DI_INSTANCE(DIM, LAW, 0) DI_INSTANCE(DIM, LAW, 1)
DI_SIDES(2, 0) DI_SIDES(2, 1) DI_SIDES(2, 2) DI_SIDES(3, 0) DI_SIDES(3, 1) DI_SIDES(3, 2)

typedef unsigned long long (*di_fn)(sv_sim *, double);
static const di_fn di_table[2][3][2] = {
    {{di_2_0_0, di_2_0_1}, {di_2_1_0, di_2_1_1}, {di_2_2_0, di_2_2_1}},
    {{di_3_0_0, di_3_0_1}, {di_3_1_0, di_3_1_1}, {di_3_2_0, di_3_2_1}}};

void sv_pass_drag_implicit(sv_sim *s, double dt)
{
    if (s->lpack.ntgt == 0 || s->dpack.ntgt == 0)
        return;
    const int d = s->cfg.dim - 2, law = s->cfg.drag_law;
    unsigned long long np = di_table[d][law][0](s, dt);
    np += di_table[d][law][1](s, dt);
    sv_credit(s, SV_SET_DI_EFFECTS, np);
}

/* ---------------- 2.12: L1c in the difference form (consistent form) -------
 * After both liquid passes (real sources and wall ghosts) have summed G_a into L->g0:
 * a_a += w(h |G_a|) (2 p_a / rhohat_a) G_a (liquid_liquid.h), per particle. */
void sv_pass_liquid_zero_order(sv_sim *s)
{
    sv_phase *L = &s->ph[SV_LIQUID];
    const long n = L->n;
    const int dim = s->cfg.dim;
    const double h = s->cfg.h;
    SV_PAR_FOR(s, n > SV_STREAM_MIN, , i, n, {
        const double gx = L->g0[0][i], gy = L->g0[1][i], gz = dim == 3 ? L->g0[2][i] : 0.0;
        const double c = zero_order_factor(L->p[i], 1.0 / L->rhohat[i],
                                           h * sqrt(gx * gx + gy * gy + gz * gz));
        L->a[0][i] += c * gx;
        L->a[1][i] += c * gy;
        if (dim == 3)
            L->a[2][i] += c * gz;
    });
}
