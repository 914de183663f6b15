/*
 * sphval.h -- public API of the sphval two-fluid SPH core (C99).
 *
 * A simulation is an opaque handle.  Particles of two phases (liquid, dust) are
 * stored as structures of arrays in double precision, in the order they were
 * added (indices are stable).  Python moves whole arrays in and out, one call per
 * field.  Every entry point checks its arguments and returns an sv_status; every
 * error return with a handle writes its own message, read with sv_error() (a NULL
 * handle gives SV_ERR_ARG and sv_error(NULL) = "no simulation handle"; the stateless
 * sv_kernel_eval has no message).  Entry points that bin particles into neighbour cells
 * (sv_evaluate, sv_evaluate_effects, sv_dt_limits, sv_neighbour_pairs, sv_advance)
 * first check that every position is inside the domain box [lo, hi] (SV_ERR_STATE with
 * a message naming the particle).  sv_create bounds the configuration to generous,
 * physically meaningful ranges (config.c).  The library never aborts, exits or prints.
 *
 * Equations are those of docs/model.md (the project's physics specification); the
 * equation numbers quoted in the sources refer to it.
 *
 * The block between CDEF-BEGIN and CDEF-END is read verbatim by the cffi builder
 * (sphval/_build.py): keep it free of preprocessor conditionals.
 */
#ifndef SPHVAL_H
#define SPHVAL_H

#include <stddef.h>

/* CDEF-BEGIN */
typedef struct sv_sim sv_sim;

typedef enum {
    SV_OK = 0,
    SV_ERR_ARG = 1,      /* bad argument: message names it and what is allowed */
    SV_ERR_NOMEM = 2,    /* allocation failed; the simulation is unchanged      */
    SV_ERR_UNSTABLE = 3, /* a run-time check failed: see sv_fault_info()        */
    SV_ERR_STATE = 4     /* call not allowed in the current state               */
} sv_status;

enum { SV_LIQUID = 0, SV_DUST = 1 };

/* Effects: named physical terms.  A term runs only when its bit is set; a term
 * that is off has no pass and no per-pair work.  The bit position is also the
 * index of the effect's counters (sv_counters). */
enum {
    SV_EFF_LIQUID_CONTINUITY = 1 << 0, /* (12') liquid continuity, always with liquid */
    SV_EFF_PRESSURE = 1 << 1,          /* (20) Tait EOS + L1 pressure gradient       */
    SV_EFF_ARTVISC = 1 << 2,           /* (2.9 A) Monaghan artificial viscosity      */
    SV_EFF_LAMINAR = 1 << 3,           /* (2.9 B) Morris laminar viscosity           */
    SV_EFF_GRAVITY = 1 << 4,           /* body force f                               */
    SV_EFF_WALLS = 1 << 5,             /* (9) no-slip mirror ghosts                  */
    SV_EFF_DUST_CONTINUITY = 1 << 6,   /* (13') dust continuity                      */
    SV_EFF_DUST_SUMMATION = 1 << 7,    /* dust density by summation                  */
    SV_EFF_BUOYANCY = 1 << 8,          /* L2 / D2 pressure coupling                  */
    SV_EFF_DRAG = 1 << 9,              /* L3 / D3 drag                               */
    SV_EFF_THETA_EVOLUTION = 1 << 10,  /* (19) liquid volume fraction evolution      */
    SV_EFF_THETA_SUMMATION = 1 << 11,  /* (22) liquid volume fraction by summation   */
    SV_EFF_VARIABLE_MASS = 1 << 12,    /* (21) variable liquid mass                  */
    SV_EFF_DEPOSITION = 1 << 13,       /* (9) dust stops at the bottom wall          */
    SV_EFF_PERIODIC = 1 << 14,         /* periodic images (neighbour search)         */
    SV_EFF_DENSITY_DIFFUSION = 1 << 15 /* (8) delta-SPH density diffusion            */
};
#define SV_MAX_EFFECTS 32 /* capacity of the effects mask; sv_effect_count() is the number in use */

enum { SV_DRAG_GIDASPOW_PAPER = 0, SV_DRAG_GIDASPOW_STANDARD = 1, SV_DRAG_CONSTANT = 2 };
/* PEC: predict-evaluate-correct (midpoint whose predictor reuses the rates of
 * the previous step; one evaluation per step).  MIDPOINT: docs/model.md 7.2, two. */
enum { SV_INTEGRATOR_PEC = 0, SV_INTEGRATOR_MIDPOINT = 1 };
/* Form of the interphase pressure coupling L2 / D2 (docs/model.md 2.7, 2.11): the
 * paper's (14'), (15'), or the consistent pressure-difference form (14c), (15c), divided
 * by the dust's first moment. */
enum { SV_COUPLING_PAPER = 0, SV_COUPLING_CONSISTENT = 1 };

/* Per-particle fields for sv_get_field / sv_set_field.  Derived fields
 * (pressure, material density, rates) are read-only and valid after the last
 * evaluation (sv_evaluate or a step). */
enum {
    SV_F_X = 0, SV_F_Y = 1, SV_F_Z = 2,
    SV_F_VX = 3, SV_F_VY = 4, SV_F_VZ = 5,
    SV_F_MASS = 6,      /* kg (3D) or kg/m (2D)                          */
    SV_F_RHOHAT = 7,    /* volume (bulk) density theta*rho               */
    SV_F_THETA = 8,     /* volume fraction of the particle's own phase   */
    SV_F_ACTIVE = 9,    /* 1 active, 0 deposited (dust)                  */
    SV_F_PRESSURE = 10, /* read-only                                     */
    SV_F_RHO = 11,      /* material density, read-only                   */
    SV_F_AX = 12, SV_F_AY = 13, SV_F_AZ = 14, /* read-only rates         */
    SV_F_DRHOHAT = 15,  /* read-only                                     */
    SV_F_DTHETA = 16    /* read-only                                     */
};
#define SV_NFIELDS 17

/* Columns of the per-step diagnostics rows written by sv_advance. */
enum {
    SV_D_T = 0,          /* time after the step                            */
    SV_D_DT = 1,         /* step size                                      */
    SV_D_EKIN_L = 2,     /* kinetic energy of the liquid                   */
    SV_D_EKIN_D = 3,     /* kinetic energy of the dust                     */
    SV_D_UMAX = 4,       /* max |u| over both phases                       */
    SV_D_RHO_MIN = 5,    /* min liquid material density                    */
    SV_D_RHO_MAX = 6,    /* max liquid material density                    */
    SV_D_THETA_MIN = 7,  /* min liquid volume fraction                     */
    SV_D_CLAMPS = 8,     /* cumulative theta clamp events                  */
    SV_D_VDUST = 9,      /* mean vertical (y) velocity of active dust      */
    SV_D_NDEPOSITED = 10,/* deposited dust particles                       */
    SV_D_DTLIMIT = 11,   /* constraint that set dt: 0 cfl 1 force 2 visc 3 drag 4 max */
    SV_D_MASS_L = 12,    /* total liquid mass                              */
    SV_D_MASS_D = 13,    /* total dust mass                                */
    SV_D_THETAD_MAX = 14,/* max dust volume fraction                       */
    SV_D_REFLECTIONS = 15/* cumulative wall reflections (liquid and dust)      */
};
#define SV_NDIAG 16

typedef struct {
    int dim;                /* 2 or 3                                          */
    double h;               /* smoothing length (support radius 2h)            */
    double lo[3], hi[3];    /* domain box; particles must stay inside          */
    int periodic[3];        /* 1: periodic along the axis (any width > 0)      */
    int wall_lo[3];         /* 1: mirror wall at lo[axis] (see wall_free_slip) */
    int wall_hi[3];         /* 1: mirror wall at hi[axis]                     */
    int wall_free_slip;     /* 1: walls are free-slip (ghost velocity M u in the
                               laminar viscosity too); 0: no-slip (-u there)   */
    double gravity[3];      /* body force per unit mass, m/s^2                 */
    unsigned effects;       /* SV_EFF_* bits                                   */
    /* liquid */
    double rho0;            /* reference density, kg/m^3                       */
    double sound_speed;     /* numerical speed of sound s, m/s                 */
    double gamma;           /* Tait exponent (1 gives the linear EOS)          */
    double alpha_av;        /* artificial viscosity alpha                      */
    double mu;              /* dynamic viscosity, Pa s                         */
    double delta;           /* delta-SPH coefficient (8), default 0.1          */
    /* dust */
    double rho_dust;        /* material density of the dust, kg/m^3            */
    double grain_diameter;  /* m                                               */
    int drag_law;           /* SV_DRAG_*                                       */
    int drag_blend;         /* 1: smooth Huilin-Gidaspow blend at theta_L=0.8  */
    double drag_k;          /* K for SV_DRAG_CONSTANT, kg/(m^3 s)              */
    int drag_implicit;      /* 1: semi-implicit pairwise drag (6.6), midpoint   */
    int coupling_form;      /* SV_COUPLING_PAPER or SV_COUPLING_CONSISTENT      */
    double theta_min;       /* clamp of the liquid volume fraction             */
    double deposit_level;   /* dust with y <= this stops (SV_EFF_DEPOSITION)   */
    /* time stepping (docs/model.md 7.1) */
    int integrator;         /* SV_INTEGRATOR_*                                 */
    double c_cfl, c_force, c_visc, c_drag;
    double dt_max;          /* upper bound on dt (> 0)                         */
    double dt_floor;        /* a step below this is a failure                  */
    double rho_rel_max;     /* |rho/rho0 - 1| above this is a failure          */
    double energy_factor;   /* kinetic energy above this times the energy that
                               could have been released is a failure (0: off)  */
} sv_config;

/* A failed run-time check.  The step that failed is undone: the simulation
 * holds the last good state (time t_good, the start of the failing step) with
 * its rates evaluated.  At that state the rate of the offending particle that
 * the failed field depends on (rate_field: SV_F_AX for the acceleration
 * magnitude, SV_F_DRHOHAT, SV_F_DTHETA) was evaluated once per active effect
 * with only that effect switched on: contrib[k] is its magnitude for effect bit
 * k (NaN: not active or not a rate term), dominant the largest (-1: none). */
typedef struct {
    int phase;              /* SV_LIQUID or SV_DUST, -1 if not particle-bound  */
    long index;             /* particle index within its phase                 */
    int field;              /* SV_F_* of the offending value, -1 if none        */
    long step;              /* number of the failing step (1 = first step)     */
    double t;               /* simulated time at the end of the failing step   */
    double pos[3];          /* position of the particle after the failing step */
    double value;           /* offending value                                 */
    double t_good;          /* time of the last good state (start of the step) */
    int rate_field;         /* SV_F_AX, SV_F_DRHOHAT or SV_F_DTHETA, -1 if none */
    int dominant;           /* effect bit index of the largest contribution    */
    double total;           /* magnitude of the full rate (all effects)         */
    double contrib[32];     /* per effect bit (SV_MAX_EFFECTS slots)           */
} sv_fault;

void sv_config_default(sv_config *cfg, int dim);
sv_status sv_create(const sv_config *cfg, sv_sim **out, char *err, size_t errlen);
void sv_destroy(sv_sim *sim);
const char *sv_error(const sv_sim *sim);
const char *sv_effect_name(int bit_index);
/* Number of effects (rows of effects.def) and whether effect k is a rate term (returns 1: switched by
 * sv_evaluate_effects and attributed in sv_fault) or structural (returns 0): effects.def. */
int sv_effect_count(void);
int sv_effect_is_rate(int bit_index);
/* Standard gravity g = 9.81 m/s^2 of the default configuration (gravity = (0, -g, 0)). */
double sv_standard_gravity(void);
const char *sv_field_name(int field);

sv_status sv_set_threads(sv_sim *sim, int nthreads);
/* The pair passes run on sim's threads only when they have more than n targets (default
 * 256); lowering n lets small test runs take the parallel path.  Results do not depend on
 * it (gather form). */
sv_status sv_set_par_threshold(sv_sim *sim, long n);
long sv_par_threshold(const sv_sim *sim);
/* Number of pair passes so far that ran split over more than one thread. */
unsigned long long sv_split_passes(const sv_sim *sim);
sv_status sv_add_particles(sv_sim *sim, int phase, long n);
/* Drop the particles of a phase from index n on (undo of a partial add). */
sv_status sv_truncate(sv_sim *sim, int phase, long n);
long sv_count(const sv_sim *sim, int phase);
sv_status sv_set_field(sv_sim *sim, int phase, int field, long offset, long n,
                       const double *values);
sv_status sv_get_field(const sv_sim *sim, int phase, int field, long offset, long n,
                       double *out);

/* Compute all rates at the current state (no time advance). */
sv_status sv_evaluate(sv_sim *sim);
/* Compute the rates at the current state with only the rate terms among the given
 * SV_EFF_* bits (continuity, pressure, viscosities, gravity, buoyancy, drag, theta
 * evolution, density diffusion) that the run has; the structural effects (walls,
 * periodic images, summations) always apply.  Derived fields (pressure, density)
 * are those of the run.  E.g. SV_EFF_DRAG alone gives each particle's drag
 * acceleration.  The next step evaluates all terms again. */
sv_status sv_evaluate_effects(sv_sim *sim, unsigned effects);
/* Advance until time >= t_end or max_steps steps; per-step diagnostics rows
 * (SV_NDIAG doubles each) go to diag while fewer than diag_cap were written.
 * *steps_done receives the number of steps completed (and checked) in this
 * call; a step whose checks fail is not counted, has no row and is undone (the
 * simulation keeps the last good state; see sv_fault). */
sv_status sv_advance(sv_sim *sim, double t_end, long max_steps, double *diag,
                     long diag_cap, long *steps_done);
double sv_time(const sv_sim *sim);
long sv_steps(const sv_sim *sim);
/* dt limits at the current state: out[0..4] = cfl, force, visc, drag, chosen dt;
 * requires an evaluation (done here if needed). */
sv_status sv_dt_limits(sv_sim *sim, double out[5]);
sv_status sv_fault_info(const sv_sim *sim, sv_fault *out);
/* Per-effect counters: pair evaluations and particle passes since creation. */
sv_status sv_counters(const sv_sim *sim, unsigned long long *pairs,
                      unsigned long long *passes, int n);

/* Neighbour pairs (r < 2h, self excluded) between targets of phase tgt and the
 * sources of phase src (periodic images included, wall ghosts excluded), as
 * index pairs and displacement r_i - r_j.  At most cap pairs are written;
 * *npairs receives the total. */
sv_status sv_neighbour_pairs(sv_sim *sim, int tgt, int src, long cap, long *ti,
                             long *sj, double *dx, double *dy, double *dz,
                             long *npairs);

/* Stateless kernel evaluation for tests: for each r, w = W(r,h),
 * dw = dW/dr, d = double-hump drag kernel D(r,h) (docs/model.md 2.1). */
sv_status sv_kernel_eval(int dim, double h, long n, const double *r, double *w,
                         double *dw, double *d);
/* ---- checkpoint and restart (state.c) ----------------------------------------
 * The integrator state that is not a writable particle field.  A restart that
 * continues bitwise restores, in this order: the particles and their writable
 * fields (sv_add_particles, sv_set_field), the stored arrays (sv_set_stored), the
 * counters (sv_set_counters) and the state vector (sv_set_state, last: setting a
 * field clears have_rates and the energy baseline, sv_set_state restores them).
 *
 * State vector, SV_NSTATE doubles, layout version SV_STATE_VERSION (entry 0; a vector
 * of another version is refused; a new entry means a new version): */
#define SV_STATE_VERSION 1
enum {
    SV_S_VERSION = 0,       /* SV_STATE_VERSION                                    */
    SV_S_T = 1,             /* simulated time                                      */
    SV_S_STEP = 2,          /* steps taken                                         */
    SV_S_HAVE_RATES = 3,    /* 1: the rates of the last evaluation are current (PEC) */
    SV_S_ENERGY_VALID = 4,  /* 1: the energy-check baseline below is taken         */
    SV_S_ENERGY_AVAIL = 5,  /* baseline E_kin + E_int                              */
    SV_S_ENERGY_POT = 6,    /* baseline E_pot                                      */
    SV_S_ENERGY_FLOOR = 7,  /* 1/2 M (1e-4 s)^2                                    */
    SV_S_CLAMPS = 8,        /* cumulative theta clamp events                       */
    SV_S_REFLECTIONS = 9,   /* cumulative wall reflections                         */
    SV_S_TREL_MIN = 10,     /* min pair t_rel of the last evaluation (inf: none)   */
    SV_S_DT_DRAG = 11,      /* dt the implicit drag of the last evaluation used    */
    SV_S_AMAX = 12,         /* max |a| of the last evaluation                      */
    SV_S_UMAX = 13,         /* max |u| of the last evaluation                      */
    SV_S_CMAX = 14,         /* max sound speed of the last evaluation              */
    SV_S_N_LIQUID = 15,     /* particle counts (checked on sv_set_state)           */
    SV_S_N_DUST = 16,
    SV_S_DIM = 17           /* 2 or 3 (checked)                                    */
};
#define SV_NSTATE 18
/* Stored per-particle arrays that are not writable fields: the rates of the last
 * evaluation (the PEC predictor reuses them), the divergence of (21), the stored
 * implicit drag acceleration (6.6), material density and pressure. */
enum {
    SV_ST_AX = 0, SV_ST_AY = 1, SV_ST_AZ = 2, SV_ST_DRHOHAT = 3, SV_ST_DTHETA = 4,
    SV_ST_DIV = 5, SV_ST_ADX = 6, SV_ST_ADY = 7, SV_ST_ADZ = 8, SV_ST_RHO = 9,
    SV_ST_PRESSURE = 10
};
#define SV_NSTORED 11

/* SV_ERR_STATE after a failed run (the state is not a continuation point). */
sv_status sv_get_state(const sv_sim *sim, double *buf, long n);
/* Checks the version, the particle counts, dim and every value before changing anything. */
sv_status sv_set_state(sv_sim *sim, const double *buf, long n);
sv_status sv_get_stored(const sv_sim *sim, int phase, int which, long offset, long n,
                        double *out);
sv_status sv_set_stored(sv_sim *sim, int phase, int which, long offset, long n,
                        const double *values);
const char *sv_stored_name(int which);
/* Overwrite the per-effect counters (n = SV_NEFFECTS entries each). */
sv_status sv_set_counters(sv_sim *sim, const unsigned long long *pairs,
                          const unsigned long long *passes, int n);
/* CDEF-END */

#endif
