"""Every rate term of the core against an independent brute-force O(N^2) evaluation.

The reference (``tests/bruteforce.py``) is written from the equations of docs/model.md and
the documented departures (its docstring lists them); it finds its pairs by testing every
particle against every periodic image and mirror ghost of every other (no cells, no
stencil) and uses its own kernels.  The core is asked for one term at a time
(``Simulation.evaluate([term])``, the per-effect evaluation) and every rate it writes --
liquid and dust accelerations, d rhohat/dt, d theta/dt -- is compared with the reference's
value of that term (zero where the term has no such rate), on small disordered 2D and 3D
configurations of both phases: jittered lattices, random velocities, theta_L in
[0.7, 1] or from (22) (both Gidaspow branches, the blend, theta_L Re > 1000), dust of
random volume fractions, a compressed dust clump (the theta clamp acts), deposited dust,
particles on and near walls, two- and three-wall corners, across periodic boundaries, a
periodic axis narrower than 2h (a particle sees several images of itself), a dust particle
on top of a liquid particle (an r = 0 pair).  The derived fields (theta, rho, p, the dust
summation density), the sum of all terms, and the variable mass (21) after one step are
compared too.

Gate: max |core - reference| / max |reference| <= 1e-12 per term and rate, and an
identically zero reference must be matched exactly (the two sum in different orders with
differently written kernels, so only round-off may differ).  Measured on this machine
(largest over the rates of a term): buoyancy L2/D2 9.4e-14 (2d-box-free-surface, the dust
clump), 4.8e-14 (3d-box-corners); delta-SPH 3.0e-14; L1 2.0e-14; every other term and
scenario <= 5.4e-15, typically 3e-16 to 2e-15; gravity exact.  Derived fields <= 4.9e-14
(the pressure: dp/drho amplifies the 4.5e-16 of rho), all terms together <= 3.6e-14,
the variable mass (21) after one step 9.9e-14 (rates of the start of the step only: 2.3e-3).

The comparison can fail: ``test_a_perturbed_reference_disagrees`` shows each deliberate
defect of :data:`bruteforce.DEFECTS` (a missed periodic image, no ghosts, a swapped index,
no wall pressure floor, K with docs/model.md's theta_D = 1 - theta_a, the liquid's dust sums
without the dust wall ghosts, the consistent form without its parts) disagreeing by 1.6e-3
to 544 relative, at least 10^9 times the gate.

Two core defects this file found are fixed (issue 14, defects A and B; the notes at the
inclined channel and at the clamp test say what was wrong and the measured disagreement).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import zlib

import numpy as np
import pytest
from bruteforce import (
    DEFECTS,
    Model,
    Phase,
    Rates,
    drag_k,
    entries,
    pairs,
    reference,
    sum_to,
    wendland,
)

from sphval.core import CoreConfig, Simulation

H = 0.02
RHO0 = 1000.0
RHO_D = 2650.0
TOL = 1e-12
AXES = ("x", "y", "z")
VEL = ("vx", "vy", "vz")
ACC = ("ax", "ay", "az")

EVOLUTION = ("pressure", "artificial-viscosity", "laminar-viscosity", "gravity", "buoyancy",
             "drag", "theta-evolution", "dust-continuity", "density-diffusion")
SUMMATION = ("pressure", "artificial-viscosity", "laminar-viscosity", "gravity", "buoyancy",
             "drag", "theta-summation", "dust-summation", "deposition", "density-diffusion")
#: the rate effects the per-effect evaluation selects
RATE_TERMS = ("liquid-continuity", "pressure", "artificial-viscosity", "laminar-viscosity",
              "density-diffusion", "buoyancy", "drag", "theta-evolution", "dust-continuity",
              "gravity")
#: the rates the core writes: (phase, field)
RATES = (("liquid", "a"), ("liquid", "drhohat"), ("liquid", "dtheta"), ("dust", "a"),
         ("dust", "drhohat"))
SCENARIOS = ("2d-periodic-lid", "2d-box-free-surface", "3d-periodic-narrow", "3d-box-corners")
#: the same configurations with the consistent coupling form (docs/model.md §2.11)
#: (+regular: the liquid lattice jittered by 0.005 dr and its density by 1e-4, so that the
#: difference form of L1c, docs/model.md §2.12, acts in its interior)
CONSISTENT = ("2d-periodic-lid+consistent", "2d-box-free-surface+consistent",
              "3d-box-corners+consistent", "2d-box-free-surface+regular+consistent")

# Core defect found by this file, fixed (issue 14, defect A): with gravity along a periodic
# axis (an inclined or body-force-driven periodic channel), the hydrostatic pressure of the
# wall ghost of a periodic image, p_g = p_b + rho_b f.(r_g - r_b) (docs/model.md 9), was
# measured from the real particle b instead of from the image the ghost mirrors
# (csrc/neighbours.c, pack_sorted(), stashed f.(x_ghost - x_real) including the periodic
# shift): those ghosts were off by rho_b g_x L (here 20 Pa) in every term that reads
# ghosts.  Measured before the fix in 2d-inclined-channel (tilt 0.01 rad), relative to the
# term's largest value: D2 1.4e-3, L1 8.3e-4, delta-SPH 2.5e-4, (12') 7.4e-6, laminar
# 3.6e-6, AV 1.1e-6.  The fix counts only the mirrored axes (sign < 0); the scenario now
# agrees to round-off in every term.


# ---------------------------------------------------------------------------------------
# configurations
# ---------------------------------------------------------------------------------------

def lattice(rng: np.random.Generator, lo: np.ndarray, top: np.ndarray, dr: float,
            jitter: float) -> np.ndarray:
    """A cubic lattice of spacing dr filling [lo, top), each particle moved at random by
    up to ``jitter`` dr along each axis."""
    axes = [lo[a] + (np.arange(round((top[a] - lo[a]) / dr)) + 0.5) * dr
            for a in range(lo.size)]
    x = np.column_stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")])
    x = x + rng.uniform(-jitter, jitter, x.shape) * dr
    return x


@functools.cache
def scenario(name: str) -> tuple[CoreConfig, Phase, Phase]:
    """(2D, 3D) x (theta evolution + dust continuity, theta summation + dust summation +
    deposition), each with its own boundaries and drag law; and an inclined channel."""
    if name.endswith("+consistent"):
        config, liq, dust = scenario(name.removesuffix("+consistent"))
        return dataclasses.replace(config, coupling_form="consistent"), liq, dust
    regular = name.endswith("+regular")
    name = name.removesuffix("+regular")
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    gravity = (0.0, -9.81, 0.0)
    vscale = 0.1
    extra: dict[str, object] = {}
    if name in ("2d-periodic-lid", "2d-inclined-channel"):
        # periodic x, walls at the bottom and a lid; gidaspow-paper drag
        dim, lo, hi, dr = 2, np.zeros(2), np.array([10.0, 8.0]) * H, H / 2
        extra = dict(periodic=(True, False, False), wall_lo=(False, True, False),
                     wall_hi=(False, True, False), effects=EVOLUTION, drag_law="gidaspow-paper")
        top, n_dust = hi, 80
        if name == "2d-inclined-channel":  # tilted by 0.01 rad, blended drag
            gravity = (9.81 * math.sin(0.01), -9.81 * math.cos(0.01), 0.0)
            extra["drag_blend"] = True
    elif name == "2d-box-free-surface":
        # walls left, right and bottom (two corners), free surface at 6h; standard
        # Gidaspow with the smooth blend; deposited dust on the bottom
        dim, lo, hi, dr = 2, np.zeros(2), np.array([8.0, 8.0]) * H, H / 2
        extra = dict(wall_lo=(True, True, False), wall_hi=(True, False, False),
                     effects=SUMMATION, drag_law="gidaspow-standard", drag_blend=True)
        top, n_dust = np.array([8.0, 6.0]) * H, 90
    elif name == "3d-periodic-narrow":
        # periodic x and z (z only 1.5h wide: every particle sees several images of
        # itself), walls at y = lo and y = hi; constant K; linear EOS
        dim, lo, hi, dr = 3, np.zeros(3), np.array([5.0, 4.0, 1.5]) * H, H / 2
        extra = dict(periodic=(True, False, True), wall_lo=(False, True, False),
                     wall_hi=(False, True, False), effects=EVOLUTION, drag_law="constant",
                     drag_k=3.0e4, gamma=1.0)
        top, n_dust = hi, 60
    elif name == "3d-box-corners":
        # walls on all sides but the top (edges and corners of three walls), standard
        # Gidaspow with 3 mm grains and fast slips (theta_L Re > 1000 in some pairs)
        dim, lo, hi, dr = 3, np.zeros(3), np.array([5.0, 4.0, 4.0]) * H, 0.625 * H
        extra = dict(wall_lo=(True, True, True), wall_hi=(True, False, True),
                     effects=SUMMATION, drag_law="gidaspow-standard", grain_diameter=3.0e-3)
        top, n_dust, vscale = np.array([5.0, 3.75, 4.0]) * H, 70, 0.6
    else:
        raise KeyError(name)
    config = CoreConfig(dim=dim, h=H, lo=tuple(lo), hi=tuple(hi), gravity=gravity[:dim],
                        rho0=RHO0, rho_dust=RHO_D, alpha_av=0.05, mu=1.0e-3, **extra)
    xl = lattice(rng, lo, top, dr, 0.005 if regular else 0.3)
    xl[:3, 1] = lo[1]  # three liquid particles on the bottom wall (each on its own ghost)
    nl = xl.shape[0]
    vl = rng.normal(0.0, vscale, (nl, dim))
    # dust: random positions over the liquid (some within 2h of walls and periodic
    # boundaries), one exactly on a liquid particle (an r = 0 pair), random fractions
    xd = lo + rng.random((n_dust, dim)) * (top - lo)
    xd[0] = xl[nl // 2]
    theta_d = rng.uniform(0.005, 0.3, n_dust)
    vd = rng.normal(0.0, vscale, (n_dust, dim))
    active = np.ones(n_dust)
    summation = "theta-summation" in config.effects
    if summation:
        # a deposited row on the bottom, at rest, denser; and a compressed dust clump
        # (theta by (22) below theta_min there: the clamp acts)
        nd0 = 12
        xd[-nd0:, 1] = rng.uniform(0.0, 0.2 * dr, nd0)
        vd[-nd0:] = 0.0
        active[-nd0:] = 0.0
        theta_d[-nd0:] = rng.uniform(0.3, 0.5, nd0)
        xd[1:19] = xl[nl // 3] + rng.uniform(-0.4, 0.4, (18, dim)) * dr
        theta_d[1:19] = rng.uniform(0.4, 0.5, 18)
    dust = Phase(x=xd, v=vd, m=theta_d * RHO_D * dr**dim, rhohat=theta_d * RHO_D,
                 active=active)
    if summation:
        # theta from (22) with the reference kernel, so that rho = rhohat/theta is near rho0
        md = Model.of(config)
        ent = entries(md, xd, np.ones(n_dust, bool))
        pr = pairs(md, xl, ent)
        theta = np.clip(1.0 - sum_to(nl, pr, dust.m[ent.src[pr.e]] * wendland(pr.q, dim, H))
                        / RHO_D, config.theta_min, 1.0)
    else:
        theta = rng.uniform(0.7, 1.0, nl)
    rho = RHO0 * (1.0 + rng.uniform(-0.01, 0.01, nl) * (0.01 if regular else 1.0))
    liq = Phase(x=xl, v=vl, m=theta * RHO0 * dr**dim, rhohat=theta * rho, theta=theta)
    return config, liq, dust


def build(config: CoreConfig, liq: Phase, dust: Phase) -> Simulation:
    """The core's simulation of a configuration (the same arrays the reference reads)."""
    sim = Simulation(config, threads=1)
    d = config.dim
    sim.add("liquid", mass=liq.m, rhohat=liq.rhohat, theta=liq.theta,
            **{AXES[a]: liq.x[:, a] for a in range(d)}, **{VEL[a]: liq.v[:, a] for a in range(d)})
    if dust.x.shape[0]:
        sim.add("dust", mass=dust.m, rhohat=dust.rhohat, active=dust.active,
                **{AXES[a]: dust.x[:, a] for a in range(d)},
                **{VEL[a]: dust.v[:, a] for a in range(d)})
    return sim


@functools.cache
def simulation(name: str) -> Simulation:
    return build(*scenario(name))


@functools.cache
def ref(name: str, defect: str | None = None) -> Rates:
    config, liq, dust = scenario(name)
    return reference(Model.of(config), liq, dust, defect)


def core_rate(sim: Simulation, phase: str, rate: str) -> np.ndarray:
    if rate == "a":
        return np.column_stack([sim.get(phase, k) for k in ACC[: sim.config.dim]])
    return sim.get(phase, rate)


def ref_rate(r: Rates, term: str, phase: str, rate: str, n: int, dim: int) -> np.ndarray:
    """The reference value of one term for one rate (zero if the term has no such rate)."""
    owner = {"liquid-continuity": ("liquid", "drhohat"),
             "density-diffusion": ("liquid", "drhohat"),
             "theta-evolution": ("liquid", "dtheta"), "dust-continuity": ("dust", "drhohat")}
    produces = owner[term] == (phase, rate) if term in owner else rate == "a"
    vals = getattr(r, phase).get(term) if produces else None
    if vals is None:
        return np.zeros((n, dim)) if rate == "a" else np.zeros(n)
    return vals


def rel_error(core: np.ndarray, expect: np.ndarray) -> float:
    """max |core - expect| / max |expect|; inf if expect is zero and core is not."""
    scale = float(np.abs(expect).max()) if expect.size else 0.0
    err = float(np.abs(core - expect).max()) if expect.size else 0.0
    if scale == 0.0:
        return math.inf if err > 0.0 else 0.0
    return err / scale


def term_errors(name: str, term: str, sim: Simulation, r: Rates) -> dict[str, float]:
    """Relative error of every rate of the core's per-effect evaluation of ``term``."""
    config, liq, dust = scenario(name)
    sim.evaluate([term])
    out = {}
    for phase, rate in RATES:
        n = liq.x.shape[0] if phase == "liquid" else dust.x.shape[0]
        expect = ref_rate(r, term, phase, rate, n, config.dim)
        out[f"{phase} {rate}"] = rel_error(core_rate(sim, phase, rate), expect)
    return out


def runs(name: str, term: str) -> bool:
    return term == "liquid-continuity" or term in scenario(name)[0].effects


# ---------------------------------------------------------------------------------------
# a) the configurations exercise what they claim
# ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", SCENARIOS)
def test_scenarios_exercise_what_they_claim(name: str) -> None:
    """Pairs across periodic boundaries and with ghosts, both Gidaspow branches in the
    liquid-dust pairs, pressures of both signs (the wall floor acts), the clamp where
    theta comes from (22), theta_L Re > 1000 pairs in the 3 mm grain box."""
    config, liq, dust = scenario(name)
    md = Model.of(config)
    r = ref(name)
    th = r.liquid["theta"]
    assert th.min() >= config.theta_min and th.max() <= 1.0
    if "theta-summation" in config.effects:
        assert (r.liquid["theta_unclamped"] < config.theta_min).any()
        assert not dust.active.all()
    p = r.liquid["p"]
    assert (p < 0).any() and (p > 0).any()
    ent = entries(md, liq.x, np.ones(liq.x.shape[0], bool), ghosts=True)
    pl = pairs(md, liq.x, ent)
    ghost_pairs = ent.ghost[pl.e]
    q_wall = th[pl.t] * p[pl.t] + th[ent.src[pl.e]] * p[ent.src[pl.e]]
    assert ghost_pairs.sum() > 100 and (ghost_pairs & (q_wall < 0)).sum() > 10
    if config.dim == 3 and not any(config.periodic):
        corner = np.sum(ent.sign[pl.e] < 0, axis=1) == 3  # ghosts mirrored in three walls
        assert corner.any()
    image_pairs = np.any(ent.x[pl.e] != liq.x[ent.src[pl.e]], axis=1) & ~ghost_pairs
    if any(config.periodic):
        assert image_pairs.sum() > 100
    if config.dim == 3 and any(config.periodic):  # self images (z narrower than 2h)
        assert (image_pairs & (ent.src[pl.e] == pl.t)).sum() > 100
    act = dust.active.astype(bool)
    d_ent = entries(md, dust.x, act)
    pj = pairs(md, liq.x, d_ent)
    assert pj.t.size > 100
    assert (th[pj.t] < 0.8).sum() > 10 and (th[pj.t] > 0.8).sum() > 10
    assert (pj.r < 1e-12 * H).any()  # the dust particle on a liquid particle
    if config.grain_diameter > 1e-3:
        u = np.linalg.norm(liq.v[pj.t] - dust.v[d_ent.src[pj.e]], axis=1)
        assert (th[pj.t] * RHO0 * config.grain_diameter * u / config.mu > 1000.0).sum() > 10


# ---------------------------------------------------------------------------------------
# b) every term, every rate, against the reference
# ---------------------------------------------------------------------------------------

CASES = [pytest.param(n, t, id=f"{n}-{t}") for n in SCENARIOS for t in RATE_TERMS if runs(n, t)]
CASES += [pytest.param(n, t, id=f"{n}-{t}") for n in CONSISTENT for t in RATE_TERMS
          if runs(n, t)]
CASES += [pytest.param("2d-inclined-channel", t, id=f"2d-inclined-channel-{t}")
          for t in RATE_TERMS if runs("2d-inclined-channel", t)]


def test_consistent_scenarios_exercise_both_forms_of_l1() -> None:
    """The weight w of the difference form of L1c (docs/model.md §2.12), from the
    reference's own sums.  Over the consistent scenarios there are liquid particles with the
    whole difference form (w = 1), on the ramp (0 < w < 1) and with the symmetric form only
    (w = 0: the free surface, a cut support, a disordered lattice), so the comparison covers
    all three branches; in the regular scenario most of the liquid is on the difference form
    (measured: 126 of 192, 19 on the ramp; the jittered scenarios are mostly w = 0)."""
    counts = {}
    for name in CONSISTENT:
        w = ref(name).liquid["zero-order-weight"]
        counts[name] = (int(np.sum(w == 1.0)), int(np.sum((w > 0.0) & (w < 1.0))),
                        int(np.sum(w == 0.0)))
    print("w = 1 / ramp / w = 0:", counts)
    assert all(sum(c[k] for c in counts.values()) >= 1 for k in range(3)), counts
    whole, _, _ = counts["2d-box-free-surface+regular+consistent"]
    assert whole >= 0.5 * sum(counts["2d-box-free-surface+regular+consistent"]), counts


@pytest.mark.parametrize(("name", "term"), CASES)
def test_term_matches_bruteforce(name: str, term: str) -> None:
    """One term of the core (per-effect evaluation) against the reference, every rate.
    Measured: <= 9.4e-14 (per term in the module docstring)."""
    errors = term_errors(name, term, simulation(name), ref(name))
    bad = {k: v for k, v in errors.items() if v > TOL}
    assert not bad, f"{name} {term}: relative errors {bad}"


@pytest.mark.parametrize("name", SCENARIOS + CONSISTENT)
def test_derived_fields_match_bruteforce(name: str) -> None:
    """theta ((22) and the clamp, or the given theta), material density, pressure (20) of
    the liquid; rhohat of the dust (the summation density, self term included, or the
    given one).  Measured: theta, rho, dust rhohat <= 7.6e-16, pressure <= 4.9e-14."""
    sim = simulation(name)
    sim.evaluate()
    r = ref(name)
    for field, key in (("theta", "theta"), ("rho", "rho"), ("pressure", "p")):
        e = rel_error(sim.get("liquid", field), r.liquid[key])
        assert e <= TOL, f"{name} liquid {field}: {e:.3g}"
    e = rel_error(sim.get("dust", "rhohat"), r.dust["rhohat"])
    assert e <= TOL, f"{name} dust rhohat: {e:.3g}"


@pytest.mark.parametrize("name", SCENARIOS + CONSISTENT)
def test_all_terms_together_match_the_sum_of_the_reference_terms(name: str) -> None:
    """The full evaluation is the sum of the terms (no term lost or counted twice when all
    run).  Measured: <= 3.6e-14 relative."""
    config, liq, dust = scenario(name)
    sim = simulation(name)
    sim.evaluate()
    r = ref(name)
    terms = [t for t in RATE_TERMS if runs(name, t)]
    for phase, rate in RATES:
        n = liq.x.shape[0] if phase == "liquid" else dust.x.shape[0]
        expect = np.sum([ref_rate(r, t, phase, rate, n, config.dim) for t in terms], axis=0)
        e = rel_error(core_rate(sim, phase, rate), expect)
        assert e <= TOL, f"{name} {phase} {rate}: {e:.3g}"


def test_variable_mass_after_one_step() -> None:
    """(21) dm_a/dt = m_a sum_b V_b u_ab . grad_a W_ab is integrated, not a rate field: one
    midpoint step (7.2) with continuity and variable mass only (no forces, so velocities
    stay) gives m^1 = m^0 + dt m^1/2 (div)^1/2 at the half state x^0 + dt/2 u,
    rhohat^0 (1 + dt/2 div^0), m^0 (1 + dt/2 div^0), computed here with the reference.
    Gate on the mass change m^1 - m^0 (up to 7e-4 m): measured 9.9e-14 relative (with the
    rates of the start of the step instead, 2.3e-3: the test sees the half state)."""
    config0, liq0, dust = scenario("2d-periodic-lid")
    config = dataclasses.replace(config0, effects=("variable-mass",), dt_max=1e-4)
    keep = (liq0.x[:, 1] > 1e-3) & (liq0.x[:, 1] < config.hi[1] - 1e-3)  # no reflections
    liq = Phase(x=liq0.x[keep], v=liq0.v[keep], m=liq0.m[keep], rhohat=liq0.rhohat[keep],
                theta=liq0.theta[keep])
    nodust = Phase(x=dust.x[:0], v=dust.v[:0], m=dust.m[:0], rhohat=dust.rhohat[:0],
                   active=dust.active[:0])
    sim = build(config, liq, nodust)
    sim.advance(1.0, max_steps=1)
    dt = sim.time
    assert dt == pytest.approx(1e-4, rel=1e-12)
    md = Model.of(config)
    div0 = reference(md, liq, None).liquid["variable-mass"] / liq.m
    half = Phase(x=liq.x + 0.5 * dt * liq.v, v=liq.v, m=liq.m * (1.0 + 0.5 * dt * div0),
                 rhohat=liq.rhohat * (1.0 + 0.5 * dt * div0), theta=liq.theta)
    dm_half = reference(md, half, None).liquid["variable-mass"]
    expect = dt * dm_half
    got = sim.get("liquid", "mass") - liq.m
    assert np.abs(expect).max() > 1e-4 * liq.m.max()  # the mass does change
    assert rel_error(got, expect) <= 1e-11


# ---------------------------------------------------------------------------------------
# c) the comparison can fail
# ---------------------------------------------------------------------------------------

#: (defect, scenario, term) and the smallest relative disagreement it must cause (the
#: measured one in the comment; 1e-2 is 10^10 times the gate)
PERTURBED = (
    ("no-periodic-images", "2d-periodic-lid", "liquid-continuity", 1e-2),  # 0.99
    ("no-periodic-images", "3d-periodic-narrow", "pressure", 1e-2),  # 1.12
    ("no-wall-ghosts", "2d-box-free-surface", "pressure", 1e-2),  # 1.21
    ("no-wall-ghosts", "3d-box-corners", "buoyancy", 1e-2),  # 0.86
    ("swapped-theta-l1", "3d-periodic-narrow", "pressure", 1e-2),  # 0.117
    ("no-pressure-floor", "2d-periodic-lid", "pressure", 1e-2),  # 1.22
    ("drag-theta-d-of-liquid", "2d-box-free-surface", "drag", 1e-2),  # 1.31
    ("no-dust-wall-ghosts", "2d-periodic-lid", "buoyancy", 1e-2),  # 0.695
    ("no-dust-wall-ghosts", "2d-periodic-lid", "theta-evolution", 1e-2),  # 0.346
    ("no-dust-wall-ghosts", "3d-box-corners", "buoyancy", 1e-2),  # 544 ((22) theta)
    ("consistent-without-shepard", "2d-periodic-lid+consistent", "buoyancy", 1e-2),
    ("consistent-without-moment", "3d-box-corners+consistent", "buoyancy", 1e-2),  # 0.124
    ("consistent-symmetric-l1", "2d-periodic-lid+consistent", "pressure", 1e-2),  # 0.041
    ("consistent-symmetric-l1", "2d-box-free-surface+regular+consistent", "pressure",
     1e-3),  # 0.010
)


@pytest.mark.parametrize(("defect", "name", "term", "least"), PERTURBED,
                         ids=[f"{d}-{n}" for d, n, _, _ in PERTURBED])
def test_a_perturbed_reference_disagrees(defect: str, name: str, term: str,
                                         least: float) -> None:
    """A reference with one deliberate defect disagrees with the core by far more than
    the 1e-12 gate (at least ``least``, measured figures at PERTURBED), while the
    unperturbed reference agrees (test_term_matches_bruteforce)."""
    assert defect in DEFECTS
    errors = term_errors(name, term, simulation(name), ref(name, defect))
    worst = max(errors.values())
    assert worst >= least, f"{defect}: only {worst:.3g}"


def test_drag_law_reference_values() -> None:
    """The reference drag law against the numbers of docs/model.md §3.3/§4.5 (so that the
    reference itself is anchored to the specification, not only to the core):
    K(0) = 18 mu theta_D theta_L^-1.65 / d^2 = 5506 kg/(m^3 s) at theta_D = 0.02 (2.8),
    and K(w = 0.03502 m/s) = 9059 at theta_D = 0.02 (the sedimentation worked example)."""
    cfg = CoreConfig(dim=2, h=H, hi=(1.0, 1.0), drag_law="gidaspow-paper")
    md = Model.of(cfg)
    k0 = drag_k(md, np.array([0.98]), np.array([0.02]), np.array([0.0]))[0]
    assert k0 == pytest.approx(18 * 1e-3 * 0.02 * 0.98**-1.65 / 0.26e-3**2, rel=1e-14)
    assert k0 == pytest.approx(5506, abs=1)
    kw = drag_k(md, np.array([0.98]), np.array([0.02]), np.array([0.03502]))[0]
    assert kw == pytest.approx(9059, abs=2)


# Second core defect found by this file, fixed (issue 14, defect B).  In a theta-evolution
# run the per-effect evaluation of any term other than theta-evolution skipped the theta
# clamp: evaluate() clamped only `if (e & (THETA_SUMMATION | THETA_EVOLUTION))` with
# e = eff & rate_mask, so the EOS saw the unclamped theta.  Measured before the fix: one
# liquid particle at theta = 0.2 < theta_min = 0.36 got p = 1.03e10 Pa instead of
# 1.69e8 Pa, and L1 disagreed by 33 times its largest value.  The clamp now tests s->eff.


def test_per_effect_evaluation_clamps_theta_like_the_run() -> None:
    config, liq0, dust = scenario("2d-periodic-lid")
    theta = liq0.theta.copy()
    theta[100] = 0.2  # below theta_min: the run clamps it to 0.36 before the EOS
    liq = Phase(x=liq0.x, v=liq0.v, m=liq0.m, rhohat=liq0.rhohat, theta=theta)
    sim = build(config, liq, dust)
    sim.evaluate(["pressure"])  # no full evaluation before
    r = reference(Model.of(config), liq, dust)
    assert rel_error(sim.get("liquid", "pressure"), r.liquid["p"]) <= TOL
    assert rel_error(core_rate(sim, "liquid", "a"), r.liquid["pressure"]) <= TOL
