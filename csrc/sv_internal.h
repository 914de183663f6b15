/*
 * sv_internal.h -- data layout of the sphval core (not part of the public API).
 *
 * Particle state lives in sv_phase arrays in the order particles were added.
 * Neighbour work uses sv_pack: a packed, cell-sorted copy of the fields that the
 * pair loops read (hot data), rebuilt at every evaluation from the state (cold
 * data), including periodic images and, for the liquid, wall ghosts in a separate
 * pack.  Pair loops are gather-form: each target particle sums over its own
 * neighbours and writes only its own rates, so results do not depend on the
 * number of threads.
 */
#ifndef SPHVAL_INTERNAL_H
#define SPHVAL_INTERNAL_H

#include "sphval.h"

/* Number of effects: the rows of effects.def (bits 0 .. SV_NEFFECTS - 1). */
enum {
    SV_NEFFECTS = 0
#define SV_EFFECT(E, b, name, set, kind, attr) +1
#include "effects.def"
};

/* Neighbour cells (config.c, gather.h): along x (the fastest axis, contiguous in a
 * stencil row) a cell is 2h / SV_CELL_SPLIT_X wide, along y and z 2h / SV_CELL_SPLIT_YZ,
 * so the stencil's candidate box is (4 + 4/S_X) h wide along x instead of 6h, with the
 * same 3 rows of 2h along y (and z): 4.5h x 6h in 2D.  Measured (dam break 1.1e5, 1
 * thread, AVX-512 build): S_X = 4 is 17 % faster than 1; S_YZ = 2 (5 rows of h, a 5h x 5h
 * box, 30 % fewer instructions under callgrind) is slower there, since each stencil row
 * ends in a horizontal reduction of the simd sums.  SV_MAX_ROWS: rows of the 3D stencil. */
#ifndef SV_CELL_SPLIT_X
#define SV_CELL_SPLIT_X 4
#endif
#ifndef SV_CELL_SPLIT_YZ
#define SV_CELL_SPLIT_YZ 1
#endif
#define SV_MAX_ROWS ((2 * SV_CELL_SPLIT_YZ + 1) * (2 * SV_CELL_SPLIT_YZ + 1))
/* candidate ranges of a stencil over a pack of two blocks (real entries, images) */
#define SV_MAX_RANGES (2 * SV_MAX_ROWS)
/* pack-order accumulators of the symmetric liquid pass (passes.c): acceleration (3),
 * the continuity sum, the density-diffusion sum, the zero-order sum G (3) */
#define SV_SYM_ACC 8

/* standard gravity of the default configuration (sv_config_default), m/s^2 */
#define SV_STANDARD_GRAVITY 9.81

#ifndef SV_INLINE
#if defined(__GNUC__)
#define SV_INLINE static inline __attribute__((always_inline))
#else
#define SV_INLINE static inline
#endif
#endif

typedef struct {
    long n, cap;
    double *x[3], *v[3];        /* position, velocity                             */
    double *mass, *rhohat;      /* mass, volume density                           */
    double *theta;              /* own-phase volume fraction (liquid: state)      */
    double *active;             /* 1 active, 0 deposited                          */
    double *rho, *p;            /* derived: material density, pressure            */
    double *a[3];               /* rate: acceleration                             */
    double *drh, *dth, *div;    /* rates: d rhohat/dt, d theta/dt, sum V u.gradW  */
    double *x0[3], *v0[3];      /* integrator: state at the start of the step     */
    double *rh0, *th0, *m0;
    double *ac0;                /* active flag at the start of the step           */
    double *ad[3];              /* implicit drag (6.6): step-averaged acceleration */
    double *cm[3];              /* dust: 1 / M_kk, the first-moment renormalisation of
                                 * D2c / L2c (2.11, consistent form)               */
    double *g0[3];              /* liquid: G_a = sum_b V_b grad_a W_ab, the zero-order
                                 * sum of L1c (2.12, consistent form)              */
    double *dc[4];              /* liquid: drag coefficients A, B, C, Re/u (2.8) of
                                 * the evaluation, packed into its images too      */
} sv_phase;

/* Neighbour source set: packed copy sorted by cell. */
typedef struct {
    long n, cap;
    double *x[3], *v[3];
    double *m, *rh, *V, *Q, *p, *th; /* mass, rhohat, m/rhohat, theta p, p, theta  */
    double *rho;                     /* material density rhohat/theta (liquid)     */
    double *dA, *dB, *dC, *dre;      /* drag coefficients of liquid entries (2.8)  */
    long *id;                        /* index of the source particle in its phase  */
    long ntgt;                       /* number of real (non-image) entries         */
    long *tgt;                       /* packed indices of the real entries         */
    long nwall;                      /* real entries within 2h of a wall           */
    long *wall;                      /* their packed indices (ghost-pass targets)  */
    long nper;                       /* real entries within 2h of a periodic side  */
    long *per;                       /* their packed indices (the only entries an
                                      * image can reach: image-pass targets)       */
    double *irh;                     /* 1 / rhohat                                 */
    double *acc[3];                  /* non-drag acceleration (implicit drag, 6.6) */
    double *cm[3];                   /* dust entries: 1 / M_kk of the particle (2.11) */
    double *vw[3];                   /* liquid wall ghosts: the ghost's velocity in the
                                      * laminar viscosity, -u of its source (no-slip) or
                                      * M u (free-slip); docs/model.md 9                */
    long vw_cap;                     /* entries allocated in vw (ghost packs only)     */
    long *start;                     /* cell start offsets, nblk ncell + 1         */
    int nblk;                        /* blocks: 2 = real entries, then periodic images
                                      * (each sorted by cell); 1 = one sorted block  */
    long ncell_cap;
    int cleared;                     /* 1: empty, start all zero (pack_empty)      */
} sv_pack;

/* Image descriptors: how a packed entry is obtained from a real particle,
 * x' = sign * x + off per axis; kind 0 real, 1 periodic image, 2 wall ghost. */
typedef struct {
    long n, cap;
    long *src;
    double *off[3];
    signed char *sign[3];
    signed char *kind;
    long *key, *order;
} sv_images;

/* default of sv_sim.par_threshold: targets per pair pass up to which it runs serially.
 * 256: the curtain's dust-dust, wall-ghost and image passes (1092, ~600, ~300 targets at
 * 2 s) cost 30-150 us each, far above the ~2 us of a parallel region (benchmarks/README,
 * "the serial threshold of the pair passes") */
#define PAR_THRESHOLD 256

/* particles up to which the streaming loops (state updates, packs, checks) run serially.
 * Measured on 2 threads (2026-12-24, builds alternated): the 1e4 dam break 1.27 ms per
 * step at 4096, 1.29 at 8192, 1.41 at 16384; the curtain at 2 s (5376 + 1092 particles)
 * showed no difference above its run-to-run spread (1.36-1.86 ms). */
#ifndef SV_STREAM_MIN
#define SV_STREAM_MIN 4096
#endif

#define SV_PRAGMA(x) _Pragma(#x)

/* The core's parallel loop: for (long V = 0; V < N; V++) { BODY }.  When S has more
 * than one thread and COND holds, an OpenMP loop over S's threads with the clauses
 * CLAUSES (its schedule and reductions); otherwise a plain loop that does not enter
 * OpenMP at all.  A parallel region that runs on one thread (an if clause that is
 * false, or num_threads(1)) still builds a team and ends in a futex system call: 0.44 us
 * a region on the 2-core test machine, 158 regions a step of the 120-particle
 * sedimentation column (benchmarks/README, "regions that run on one thread").  The plain
 * loop runs the body in the order of a one-thread team, so the two give the same bits.
 * The body is compiled twice, so the pair passes of gather.h, whose bodies are the
 * inlined pair kernels of many instances, keep one OpenMP loop with an if clause: run
 * through this macro they doubled the core's object code (9.0 -> 17.4 MB) and its
 * compile time, to save about 20 of the 158 regions a step of the column. */
#define SV_PAR_FOR_SCHED(S, COND, CLAUSES, V, N, ...)                                \
    do {                                                                             \
        const long sv_n_ = (N);                                                      \
        if ((S)->nthreads > 1 && (COND)) {                                           \
            SV_PRAGMA(omp parallel for CLAUSES num_threads((S)->nthreads))           \
            for (long V = 0; V < sv_n_; V++) { __VA_ARGS__ }                         \
        } else {                                                                     \
            for (long V = 0; V < sv_n_; V++) { __VA_ARGS__ }                         \
        }                                                                            \
    } while (0)

/* SV_PAR_FOR_SCHED in static chunks (one per thread): the streaming loops. */
#define SV_PAR_FOR(S, COND, CLAUSES, V, N, ...)                                      \
    SV_PAR_FOR_SCHED(S, COND, schedule(static) CLAUSES, V, N, __VA_ARGS__)

struct sv_sim {
    sv_config cfg;
    unsigned eff;
    int nthreads;
    long par_threshold;           /* pair passes split only above this many targets */
    unsigned long long split_passes; /* pair passes that ran on more than one thread */
    sv_phase ph[2];
    sv_pack lpack, gpack, dpack;  /* liquid (+images), liquid wall ghosts, dust  */
    sv_pack xpack;                /* deposited dust (+images): the liquid's sources */
    sv_pack dgpack, xgpack;       /* wall ghosts of the active / deposited dust:
                                   * sources of L2, (19) and (22) only (neighbours.c) */
    sv_images img;
    long *cursor;                 /* scratch for counting sort (2 ncell + 1)     */
    double *sacc[SV_SYM_ACC];     /* symmetric liquid pass: pack-order sums      */
    long sacc_cap;
    long ncell, nc[3];
    long ks[3];                   /* stencil half-width in cells per axis (config.c) */
    double cell_lo[3], inv_cs[3];
    double t;
    long step;
    int have_rates;
    double clamp_events;
    double reflections;           /* liquid particles reflected at a wall (9)    */
    double trel_min;              /* min pair t_rel of the last evaluation       */
    double dt_fixed;              /* > 0: dt of the current step (implicit drag)  */
    double dt_drag;               /* dt the implicit drag of the last evaluation used */
    double amax, umax, cmax;      /* of the last evaluation                      */
    unsigned long long pairs[SV_NEFFECTS], passes[SV_NEFFECTS];
    /* energy check: baseline of the state when the particle set was last changed */
    int energy_valid;             /* 0: baseline to be taken at the next step     */
    double energy_avail;          /* E_kin + E_int of the baseline state          */
    double energy_pot;            /* E_pot = -sum m f.r of the baseline state     */
    double energy_floor;          /* 1/2 M (1e-4 s)^2: kinetic energy never a fault */
    unsigned rate_mask;           /* rate terms evaluated (fault attribution)     */
    double attr_dt;               /* > 0: dt of the failed step (attribution)     */
    sv_fault fault;
    int has_fault;
    char err[512];
};

/* ---------------- the table of effects (effects.def) ------------------------ */
/* interaction sets (the "passes" column): which pair passes credit an effect */
enum {
    SV_SET_LL = 1,            /* liquid <- liquid (real and periodic images)        */
    SV_SET_GHOSTS = 2,        /* liquid <- wall ghosts, dust <- wall ghosts         */
    SV_SET_LD = 4,            /* liquid <- dust                                     */
    SV_SET_DL = 8,            /* dust <- liquid                                     */
    SV_SET_DD = 16,           /* dust <- dust                                       */
    SV_SET_SUM = 32,          /* summations (22), dust summation density            */
    SV_SET_DRAG_IMPLICIT = 64 /* semi-implicit pair drag (6.6)                      */
};
enum { SV_STRUCT = 0, SV_RATE = 1 };                                /* "kind"        */
enum { SV_ATTR_ACCEL = 1, SV_ATTR_DENSITY = 2, SV_ATTR_VFRAC = 4 }; /* "attribution" */

/* Masks generated from the table: all effects, the rate terms, and the terms of each
 * attributed rate (acceleration, d rhohat/dt, d theta/dt). */
enum {
    SV_EFF_ALL =
#define SV_EFFECT(E, b, name, set, kind, attr) (1 << (b)) |
#include "effects.def"
    0,
    SV_RATE_EFFECTS =
#define SV_EFFECT(E, b, name, set, kind, attr) ((kind) == SV_RATE ? 1 << (b) : 0) |
#include "effects.def"
    0,
    SV_ATTR_ACCEL_EFFECTS =
#define SV_EFFECT(E, b, name, set, kind, attr) (((attr) & SV_ATTR_ACCEL) ? 1 << (b) : 0) |
#include "effects.def"
    0,
    SV_ATTR_DENSITY_EFFECTS =
#define SV_EFFECT(E, b, name, set, kind, attr) (((attr) & SV_ATTR_DENSITY) ? 1 << (b) : 0) |
#include "effects.def"
    0,
    SV_ATTR_VFRAC_EFFECTS =
#define SV_EFFECT(E, b, name, set, kind, attr) (((attr) & SV_ATTR_VFRAC) ? 1 << (b) : 0) |
#include "effects.def"
    0
};

/* The effects of each interaction set (generated from the table). */
enum {
#define SV_EFFECT(E, b, name, set, kind, attr) (((set) & SV_SET_LL) ? 1 << (b) : 0) |
    SV_SET_LL_EFFECTS =
#include "effects.def"
    0,
#define SV_EFFECT(E, b, name, set, kind, attr) (((set) & SV_SET_GHOSTS) ? 1 << (b) : 0) |
    SV_SET_GHOSTS_EFFECTS =
#include "effects.def"
    0,
#define SV_EFFECT(E, b, name, set, kind, attr) (((set) & SV_SET_LD) ? 1 << (b) : 0) |
    SV_SET_LD_EFFECTS =
#include "effects.def"
    0,
#define SV_EFFECT(E, b, name, set, kind, attr) (((set) & SV_SET_DL) ? 1 << (b) : 0) |
    SV_SET_DL_EFFECTS =
#include "effects.def"
    0,
#define SV_EFFECT(E, b, name, set, kind, attr) (((set) & SV_SET_DD) ? 1 << (b) : 0) |
    SV_SET_DD_EFFECTS =
#include "effects.def"
    0,
#define SV_EFFECT(E, b, name, set, kind, attr) (((set) & SV_SET_SUM) ? 1 << (b) : 0) |
    SV_SET_SUM_EFFECTS =
#include "effects.def"
    0,
#define SV_EFFECT(E, b, name, set, kind, attr) (((set) & SV_SET_DRAG_IMPLICIT) ? 1 << (b) : 0) |
    SV_SET_DI_EFFECTS =
#include "effects.def"
    0
};

/* Credit every effect of `ran` (bits) with one pass and `pairs` pair evaluations
 * (the counters of sv_counters). */
static inline void sv_credit(sv_sim *s, unsigned ran, unsigned long long pairs)
{
    for (int k = 0; k < SV_NEFFECTS; k++)
        if (ran & (1u << k)) {
            s->pairs[k] += pairs;
            s->passes[k]++;
        }
}

/* Index of the lowest set bit of an effect flag (its counter slot). */
static inline int sv_bit(unsigned e)
{
    int k = 0;
    while (k < 31 && !(e & (1u << k)))
        k++;
    return k;
}

/* neighbours.c: packs, images, ghosts */
sv_status sv_build_packs(sv_sim *s);
sv_status sv_pack_reserve(sv_pack *pk, long n, int with_drag);
void sv_pack_free(sv_pack *pk);
void sv_images_free(sv_images *im);
/* Cell of a position (clamped into the grid); c receives the cell coordinates.  The
 * cell coordinate is clamped in floating point before the cast, so a position far
 * outside the grid (or NaN, which goes to cell 0) is never an out-of-range conversion. */
static inline long sv_cell_of(const sv_sim *s, double x, double y, double z, long c[3])
{
    const double q[3] = {x, y, z};
    for (int a = 0; a < 3; a++) {
        const double f = (q[a] - s->cell_lo[a]) * s->inv_cs[a];
        const double top = (double)(s->nc[a] - 1);
        c[a] = f > 0.0 ? (f < top ? (long)f : s->nc[a] - 1) : 0;
    }
    return (c[2] * s->nc[1] + c[1]) * s->nc[0] + c[0];
}

/* passes.c: the interaction sets (pair loops of gather.h, physics of model/) */
sv_status sv_pass_liquid_liquid(sv_sim *s, const sv_pack *src, int ghosts);
sv_status sv_pass_liquid_dust(sv_sim *s);
void sv_pass_dust_liquid(sv_sim *s, const sv_pack *src, int ghosts);
sv_status sv_pass_dust_dust(sv_sim *s);
void sv_pass_drag_implicit(sv_sim *s, double dt);
void sv_pass_theta_summation(sv_sim *s);
void sv_pass_dust_pressure(sv_sim *s);
void sv_pass_liquid_zero_order(sv_sim *s);
void sv_pass_dust_summation(sv_sim *s);

/* api.c: names and errors */
sv_status sv_fail(sv_sim *s, sv_status st, const char *fmt, ...);
const char *sv_field_label(int field); /* never NULL: "?" out of range */

/* config.c: validation */
int sv_config_check(const sv_config *c, char *err, size_t n);

/* particles.c: storage */
/* arrays at staggered page offsets, zeroed (particles.c): grow keeping the content, release */
int sv_grow(void **slot, size_t elem, long newcap);
void sv_release(void *p);
void sv_phase_free(sv_phase *p);
int sv_phase_ok(int phase);
sv_status sv_check_positions(sv_sim *s); /* inside [lo, hi], else SV_ERR_STATE */

/* evaluate.c: the rates at the current state (docs/model.md 12) */
sv_status sv_eval(sv_sim *s);
void sv_theta_clamp(sv_sim *s);

/* integrate.c: time step limits (docs/model.md 7.1) */
double sv_choose_dt(const sv_sim *s, int *which);

/* checks.c: run-time checks, energy, fault attribution, diagnostics */
sv_status sv_fault_raise(sv_sim *s, int phase, long i, int field, double value,
                         const char *what);
void sv_energy_baseline(sv_sim *s);
sv_status sv_check_step(sv_sim *s, double dt, int which, double *row);
void sv_attribute(sv_sim *s, double dt);

#endif
