"""Two-phase coupling of the C core: conservation, dissipation, empty neighbourhoods,
DUSTYBOX against its analytic solutions, thread determinism, argument checking and the
run-time fault report.

Expected values come from docs/model.md and :mod:`sphval.analytic` (independent of the core),
or from numpy computations made here; the core's own output is never the reference.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from sphval import analytic as an
from sphval.core import CoreConfig, Simulation, SphvalError, UnstableError

H = 0.02
RHO_D = 2650.0
COUPLING_LAWS = ("gidaspow-paper", "gidaspow-standard", "constant")
AXES = ("x", "y", "z")
VEL = ("vx", "vy", "vz")
ACC = ("ax", "ay", "az")


def field_block(sim: Simulation, phase: str, names: tuple[str, ...]) -> np.ndarray:
    return np.column_stack([sim.get(phase, k) for k in names[: sim.config.dim]])


def random_mixture(dim: int, effects: tuple[str, ...], law: str = "constant", seed: int = 0,
                   n_liquid: int = 300, n_dust: int = 120,
                   coupling_form: str = "paper") -> Simulation:
    """Random liquid and dust particles in a box periodic in all axes, gravity off; random
    velocities, liquid theta in (0.9, 1], liquid densities perturbed by +-1 %."""
    rng = np.random.default_rng(seed)
    extent = np.array([6.0, 5.0, 4.0][:dim]) * H
    cfg = CoreConfig(dim=dim, h=H, lo=(0.0,) * dim, hi=tuple(extent), periodic=(True,) * dim,
                     gravity=(0.0,) * dim, effects=effects, drag_law=law, drag_k=1e4,
                     rho_dust=RHO_D, coupling_form=coupling_form)
    sim = Simulation(cfg, threads=1)
    vol = (H / 2) ** dim
    theta = rng.uniform(0.9, 1.0, n_liquid)
    theta[:10] = 1.0
    rho = 1000.0 * (1.0 + rng.uniform(-0.01, 0.01, n_liquid))
    xl = rng.random((n_liquid, dim)) * extent
    sim.add("liquid", mass=theta * 1000.0 * vol, rhohat=theta * rho, theta=theta,
            **{AXES[a]: xl[:, a] for a in range(dim)},
            **{VEL[a]: rng.normal(0.0, 0.1, n_liquid) for a in range(dim)})
    theta_d = rng.uniform(0.01, 0.1, n_dust)
    xd = rng.random((n_dust, dim)) * extent
    sim.add("dust", mass=theta_d * RHO_D * vol, rhohat=theta_d * RHO_D,
            **{AXES[a]: xd[:, a] for a in range(dim)},
            **{VEL[a]: rng.normal(0.0, 0.1, n_dust) for a in range(dim)})
    return sim


def momentum_rate(sim: Simulation) -> tuple[np.ndarray, float]:
    """Σ m a over both phases and Σ |m a| (the scale of the pair sums)."""
    total = np.zeros(sim.config.dim)
    scale = 0.0
    for phase in ("liquid", "dust"):
        ma = sim.get(phase, "mass")[:, None] * field_block(sim, phase, ACC)
        total += ma.sum(axis=0)
        scale += float(np.abs(ma).sum())
    return total, scale


# --------------------------------------------------------------------------------------
# a) momentum conservation of the pair sums
# --------------------------------------------------------------------------------------

ALL_PAIR_EFFECTS = ("pressure", "artificial-viscosity", "buoyancy", "drag", "theta-evolution",
                    "dust-continuity")


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("law", COUPLING_LAWS)
@pytest.mark.parametrize(
    "effects",
    [ALL_PAIR_EFFECTS, ("pressure", "buoyancy"), ("drag",), ("pressure", "artificial-viscosity")],
    ids=["all", "pressure+buoyancy", "drag", "pressure+av"])
@pytest.mark.parametrize("form", ["paper", "consistent"])
def test_pair_sums_conserve_momentum(dim: int, law: str, effects: tuple[str, ...],
                                     form: str) -> None:
    """Sum of m a over both phases vanishes to round-off, with either coupling form (the
    consistent form's L2c is the pair reaction of D2c, docs/model.md §2.11).  With the
    consistent form the liquid's pressure term is left out of the sum (evaluated without
    it): its difference form of docs/model.md §2.12 is a per-particle term that does not
    conserve momentum by design (its net force is measured there).  The interphase
    exchange and the other pair sums are checked; the consistent form's liquid pressure
    term is not (in "pressure+av" only the artificial viscosity is)."""
    sim = random_mixture(dim, effects, law, seed=dim * 10 + COUPLING_LAWS.index(law),
                         coupling_form=form)
    if form == "consistent" and "pressure" in effects:
        sim.evaluate([e for e in effects if e != "pressure"])
    else:
        sim.evaluate()
    total, scale = momentum_rate(sim)
    assert scale > 0.0
    # each phase alone is far from balanced when the coupling is on (the test is not empty)
    if "drag" in effects or "buoyancy" in effects:
        liquid = (sim.get("liquid", "mass")[:, None] * field_block(sim, "liquid", ACC)).sum(0)
        assert np.abs(liquid).max() > 1e-6 * scale
    assert np.abs(total).max() <= 1e-12 * scale


# --------------------------------------------------------------------------------------
# b) drag dissipates
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("law", COUPLING_LAWS)
def test_drag_power_is_not_positive(dim: int, law: str) -> None:
    """Drag alone: Σ m a·u over both phases = -Σ_pairs d m m K (u·r̂)² D/(ρ̂ρ̂) <= 0."""
    sim = random_mixture(dim, ("drag",), law, seed=100 + dim)
    sim.evaluate()
    power = 0.0
    scale = 0.0
    for phase in ("liquid", "dust"):
        m = sim.get(phase, "mass")
        p = m * np.sum(field_block(sim, phase, ACC) * field_block(sim, phase, VEL), axis=1)
        power += float(p.sum())
        scale += float(np.abs(p).sum())
    assert scale > 0.0
    assert power <= 1e-13 * scale  # <= 0 up to round-off
    assert power < -1e-3 * scale  # and with random slips clearly dissipative


# --------------------------------------------------------------------------------------
# c) no neighbours (docs/model.md §10 items 3, 4)
# --------------------------------------------------------------------------------------


def isolated_setup(effects: tuple[str, ...], law: str = "gidaspow-paper"
                   ) -> tuple[Simulation, int, int, int]:
    """A liquid block with a dust cloud in it, plus: a liquid particle far from all dust
    (index returned), a liquid particle with no neighbour at all, and a dust particle
    2.5h above the free surface -- inside the neighbour-cell stencil of the top liquid
    row but outside the kernel support -- with no liquid neighbour."""
    dr = H / 2
    cfg = CoreConfig(dim=2, h=H, lo=(0.0, 0.0), hi=(1.0, 1.0), wall_lo=(True, True),
                     wall_hi=(True, False), effects=effects, rho_dust=RHO_D, drag_law=law,
                     drag_k=1e4)
    sim = Simulation(cfg, threads=1)
    g = (np.arange(20) + 0.5) * dr
    x, y = np.meshgrid(g, g)
    x, y = x.ravel(), y.ravel()
    theta = np.where(x < 0.1, 0.98, 1.0)
    # a liquid particle far from the dust, another isolated one, far from everything
    x = np.append(x, [0.19, 0.8])
    y = np.append(y, [0.1, 0.8])
    theta = np.append(theta, [1.0, 1.0])
    rho = np.full(x.size, 1001.0)
    sim.add("liquid", x=x, y=y, mass=theta * 1000.0 * dr * dr, rhohat=theta * rho, theta=theta,
            vx=0.01, vy=-0.02)
    xd, yd = np.meshgrid((np.arange(8) + 0.25) * dr, (np.arange(20) + 0.25) * dr)
    xd, yd = xd.ravel(), yd.ravel()
    top = y[: 20 * 20].max()
    xd = np.append(xd, 0.05)
    yd = np.append(yd, top + 2.5 * H)
    sim.add("dust", x=xd, y=yd, mass=0.02 * RHO_D * dr * dr, rhohat=0.02 * RHO_D, vx=0.03,
            vy=0.0)
    return sim, x.size - 2, x.size - 1, xd.size - 1


def test_liquid_without_dust_has_theta_one_and_no_coupling() -> None:
    sim, far, alone, _ = isolated_setup(("buoyancy", "drag", "theta-summation"))
    sim.evaluate()
    theta = sim.get("liquid", "theta")
    assert theta[far] == 1.0 and theta[alone] == 1.0
    assert theta.min() < 0.999  # particles near the dust do see it
    ax, ay = sim.get("liquid", "ax"), sim.get("liquid", "ay")
    for i in (far, alone):
        assert ax[i] == 0.0 and ay[i] == 0.0
    assert np.abs(ax).max() > 0.0  # the drag is active elsewhere


def test_isolated_liquid_particle_with_pressure_has_zero_acceleration() -> None:
    """Pressure on, rho = 1001 (p != 0): L1 over its own self pair and L2/L3 over no dust
    give exactly zero."""
    sim, _, alone, _ = isolated_setup(("pressure", "buoyancy", "drag", "theta-evolution"))
    sim.evaluate()
    assert sim.get("liquid", "pressure")[alone] != 0.0
    assert sim.get("liquid", "ax")[alone] == 0.0
    assert sim.get("liquid", "ay")[alone] == 0.0
    assert sim.get("liquid", "dtheta")[alone] == 0.0


@pytest.mark.parametrize("law", COUPLING_LAWS)
def test_dust_without_liquid_falls_ballistically(law: str) -> None:
    effects = ("pressure", "artificial-viscosity", "gravity", "buoyancy", "drag")
    sim, _, _, lone = isolated_setup(effects, law)
    sim.evaluate()
    g = sim.config.gravity
    assert sim.get("dust", "ax")[lone] == g[0]
    assert sim.get("dust", "ay")[lone] == g[1]
    # dust inside the liquid does feel the coupling
    assert np.abs(sim.get("dust", "ay")[:-1] - g[1]).max() > 1e-3


def test_dust_only_simulation_falls_ballistically() -> None:
    cfg = CoreConfig(dim=3, h=H, lo=(0, 0, 0), hi=(0.2, 0.2, 0.2),
                     gravity=(0.0, -9.81, 0.0),
                     effects=("pressure", "gravity", "buoyancy", "drag", "theta-summation"))
    sim = Simulation(cfg, threads=1)
    sim.add("dust", x=[0.05, 0.1], y=[0.15, 0.1], z=[0.1, 0.1], vx=[0.0, 0.2],
            mass=1e-5, rhohat=53.0)
    sim.evaluate()
    assert np.all(sim.get("dust", "ax") == 0.0)
    assert np.all(sim.get("dust", "ay") == -9.81)
    assert np.all(sim.get("dust", "az") == 0.0)


# --------------------------------------------------------------------------------------
# d) DUSTYBOX (docs/model.md §6.5)
# --------------------------------------------------------------------------------------

N_BOX = 16
DR_BOX = H / 2


def dustybox(law: str, theta_l: float, rho_dust: float, rhohat_d: float, u_l0: float,
             t_rel: float, drag_k: float = 0.0) -> Simulation:
    """16 x 16 liquid lattice and a dust lattice offset by (dr/2, dr/2), h/dr = 2,
    periodic, gravity, pressure and viscosity off; drag only (theta constant)."""
    side = N_BOX * DR_BOX
    cfg = CoreConfig(dim=2, h=H, lo=(0.0, 0.0), hi=(side, side), periodic=(True, True),
                     gravity=(0.0, 0.0), effects=("drag",), drag_law=law, drag_k=drag_k,
                     rho_dust=rho_dust, dt_max=0.05 * t_rel)
    sim = Simulation(cfg, threads=1)
    g = (np.arange(N_BOX) + 0.25) * DR_BOX
    x, y = np.meshgrid(g, g)
    x, y = x.ravel(), y.ravel()
    rhohat_l = theta_l * 1000.0
    sim.add("liquid", x=x, y=y, vx=u_l0, vy=0.0, mass=rhohat_l * DR_BOX**2, rhohat=rhohat_l,
            theta=theta_l)
    sim.add("dust", x=x + 0.5 * DR_BOX, y=y + 0.5 * DR_BOX, vx=0.0, vy=0.0,
            mass=rhohat_d * DR_BOX**2, rhohat=rhohat_d)
    return sim


def run_box(sim: Simulation, t_rel: float, n_rel: float = 4.0, samples: int = 8
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Mean u_L, u_D (x) at `samples` times up to n_rel t_rel; and the largest relative
    change of the barycentric momentum and the largest |v_y|."""
    m_l, m_d = sim.get("liquid", "mass"), sim.get("dust", "mass")
    p0 = m_l @ sim.get("liquid", "vx") + m_d @ sim.get("dust", "vx")
    ts, ul, ud, drift, vy = [], [], [], 0.0, 0.0
    for k in range(1, samples + 1):
        sim.advance(k * n_rel / samples * t_rel)
        ts.append(sim.time)
        vl, vd = sim.get("liquid", "vx"), sim.get("dust", "vx")
        ul.append(vl.mean())
        ud.append(vd.mean())
        drift = max(drift, abs(m_l @ vl + m_d @ vd - p0) / abs(p0))
        vy = max(vy, np.abs(sim.get("liquid", "vy")).max(), np.abs(sim.get("dust", "vy")).max())
    # the barycentric velocity U is conserved (docs/model.md §6.5)
    assert drift < 1e-12
    assert vy < 1e-12 * abs(ul[0])
    return np.array(ts), np.array(ul), np.array(ud), drift


BOX_RTOL = 1.1e-3


def assert_box(ul: np.ndarray, ud: np.ndarray, el: np.ndarray, ed: np.ndarray) -> None:
    """Measured (2026-12-18, worst relative error of the mean velocities over the samples,
    from the lattice error of the discrete drag operator, §2.1, and the midpoint
    integration at dt = 0.05 t_rel): constant K 7.4e-5 (u_L) / 3.2e-4 (u_D), Ergun 1.0e-4 /
    4.35e-4, Wen-Yu 5.9e-6 / 3.1e-4 (paper) and 5.5e-6 / 2.8e-4 (standard); gate 1.1e-3,
    2.5x the worst (was 1e-2; docs/model.md §6.5 accepts 1 %)."""
    np.testing.assert_allclose(ul, el, rtol=BOX_RTOL)
    np.testing.assert_allclose(ud, ed, rtol=BOX_RTOL)
    # the dust really moved: the comparison is not one of two near-constants
    assert ud[0] > 0.1 * ud[-1] > 0.0


def test_dustybox_constant_k() -> None:
    """Dusty-gas limit: rho_D = 1e12 rhohat_D (theta_D -> 0, buoyancy gone), K = 1e4."""
    rhohat_l, rhohat_d, k = 1000.0, 500.0, 1e4
    t_rel = an.relaxation_time(rhohat_l, rhohat_d, k)
    sim = dustybox("constant", 1.0, 1e12 * rhohat_d, rhohat_d, 1.0, t_rel, drag_k=k)
    t, ul, ud, _ = run_box(sim, t_rel)
    el, ed = an.dustybox_constant_k(t, rhohat_l, rhohat_d, 1.0, 0.0, k)
    assert_box(ul, ud, np.asarray(el), np.asarray(ed))


def test_dustybox_ergun_branch() -> None:
    """gidaspow-paper with theta_L = 0.7 < 0.8 on every liquid particle: K = A + B|du|,
    closed-form logistic solution.  u_L0 = 0.2 m/s makes B|du| ~ 1.4 A (both matter)."""
    theta_l = 0.7
    rhohat_l, rhohat_d, u0 = theta_l * 1000.0, (1.0 - theta_l) * RHO_D, 0.2
    a, b = an.ergun_coefficients(theta_l)
    assert 0.5 < b * u0 / a < 5.0
    t_rel = an.relaxation_time(rhohat_l, rhohat_d, a + b * u0)
    sim = dustybox("gidaspow-paper", theta_l, RHO_D, rhohat_d, u0, t_rel)
    t, ul, ud, _ = run_box(sim, t_rel)
    el, ed = an.dustybox_ergun(t, rhohat_l, rhohat_d, u0, 0.0, a, b)
    assert_box(ul, ud, np.asarray(el), np.asarray(ed))


@pytest.mark.parametrize("law", ["gidaspow-paper", "gidaspow-standard"])
def test_dustybox_wen_yu_branch(law: str) -> None:
    """theta_L = 0.98 (Wen-Yu branch, no closed form): against a DOP853 integration of the
    0D slip ODE with K(|du|) from sphval.analytic (Re ~ 13 at u_L0 = 0.05 m/s)."""
    theta_l = 0.98
    rhohat_l, rhohat_d, u0 = theta_l * 1000.0, (1.0 - theta_l) * RHO_D, 0.05
    t_rel = an.relaxation_time(rhohat_l, rhohat_d, float(an.drag_k(law, theta_l, u0)))
    sim = dustybox(law, theta_l, RHO_D, rhohat_d, u0, t_rel)
    t, ul, ud, _ = run_box(sim, t_rel)
    el, ed = an.dustybox_ode(t, rhohat_l, rhohat_d, u0, 0.0,
                             lambda w: float(an.drag_k(law, theta_l, w)))
    assert_box(ul, ud, np.asarray(el), np.asarray(ed))


# --------------------------------------------------------------------------------------
# e) determinism across thread counts
# --------------------------------------------------------------------------------------

SUSPENSION_VARIANTS = {
    "evolution": ("pressure", "artificial-viscosity", "laminar-viscosity", "gravity",
                  "buoyancy", "drag", "theta-evolution", "dust-continuity"),
    "summation": ("pressure", "artificial-viscosity", "gravity", "buoyancy", "drag",
                  "theta-summation", "dust-summation", "deposition"),
}
#: the summation variant uses the one-evaluation PEC integrator (covers it, halves the cost)
INTEGRATOR = {"evolution": "midpoint", "summation": "pec"}


def suspension(effects: tuple[str, ...], threads: int, integrator: str = "midpoint"
               ) -> Simulation:
    """A 48 x 46 liquid block on hydrostatic Tait densities (docs/model.md §6.3) holding a
    48 x 44 dust suspension (theta_D = 0.02); walls at the bottom and sides.  2208 liquid
    and 2112 dust targets: both above the threshold of the OpenMP loops (par_threshold,
    256 by default)."""
    dr = 0.005
    h = 2 * dr
    nx, ny = 48, 46
    cfg = CoreConfig(dim=2, h=h, lo=(0.0, 0.0), hi=(nx * dr, 0.5), wall_lo=(True, True),
                     wall_hi=(True, False), effects=effects, rho_dust=RHO_D,
                     integrator=integrator)
    sim = Simulation(cfg, threads=threads)
    gx, gy = (np.arange(nx) + 0.5) * dr, (np.arange(ny) + 0.5) * dr
    x, y = (a.ravel() for a in np.meshgrid(gx, gy))
    s, g, gam, rho0 = cfg.sound_speed, 9.81, cfg.gamma, cfg.rho0
    depth = ny * dr
    rho = rho0 * (1.0 + (gam - 1.0) * g * (depth - y) / s**2) ** (1.0 / (gam - 1.0))
    theta_d = 0.02
    xd, yd = (a.ravel() for a in np.meshgrid(gx, gy[1:-1] + 0.5 * dr))
    m_d = theta_d * RHO_D * dr * dr
    sim.add("dust", x=xd, y=yd, mass=m_d, rhohat=theta_d * RHO_D)
    # liquid volume fraction by (22), with numpy
    q = np.hypot(x[:, None] - xd[None, :], y[:, None] - yd[None, :]) / h
    w = np.where(q < 2.0, 7.0 / (4.0 * math.pi * h * h) * (1 - q / 2) ** 4 * (2 * q + 1), 0.0)
    theta = 1.0 - w.sum(axis=1) * m_d / RHO_D
    sim.add("liquid", x=x, y=y, mass=theta * rho * dr * dr, rhohat=theta * rho, theta=theta)
    assert min(sim.count("liquid"), sim.count("dust")) > sim.par_threshold
    return sim


def state(sim: Simulation) -> np.ndarray:
    return np.concatenate([sim.get(p, f) for p in ("liquid", "dust")
                           for f in ("x", "y", "vx", "vy", "rhohat", "theta", "ax", "ay")])


@pytest.mark.parametrize("variant", sorted(SUSPENSION_VARIANTS))
def test_thread_count_does_not_change_bits(variant: str) -> None:
    effects = SUSPENSION_VARIANTS[variant]
    results = []
    for threads in (1, 2):
        sim = suspension(effects, threads, INTEGRATOR[variant])
        diag = sim.advance(math.inf, max_steps=200)
        assert sim.steps == 200 and len(diag) == 200
        results.append((state(sim), diag))
    assert np.array_equal(results[0][0], results[1][0])
    assert np.array_equal(results[0][1].to_numpy(), results[1][1].to_numpy())
    # the run did something: the dust moved (drag, buoyancy and gravity act)
    assert results[0][1]["v_dust"].abs().iloc[-1] > 0.0


# --------------------------------------------------------------------------------------
# f) bad input names the problem
# --------------------------------------------------------------------------------------

BASE: dict[str, Any] = {"dim": 2, "h": H, "lo": (0.0, 0.0), "hi": (0.4, 0.4)}


@pytest.mark.parametrize(
    ("changes", "name"),
    [
        ({"dim": 4}, "dim"),
        ({"dim": 1}, "dim"),
        ({"h": 0.0}, "h ="),
        ({"h": -0.01}, "h ="),
        ({"h": math.nan}, "h ="),
        ({"h": math.inf}, "h ="),
        ({"rho0": -1000.0}, "rho0"),
        ({"rho0": math.nan}, "rho0"),
        ({"gamma": 0.5}, "gamma"),
        ({"lo": (0.4, 0.0)}, "lo"),
        ({"lo": (0.0, 0.5)}, "hi"),
        ({"periodic": (True, False), "wall_lo": (True, False)}, "periodic"),
        ({"periodic": (False, True), "wall_hi": (False, True)}, "wall"),
        ({"effects": ("theta-evolution", "theta-summation")}, "theta-summation"),
        ({"effects": ("theta-evolution", "theta-summation")}, "theta-evolution"),
        ({"effects": ("dust-continuity", "dust-summation")}, "dust-summation"),
        ({"effects": ("pressure", "surface-tension")}, "surface-tension"),
        ({"c_cfl": 0.0}, "c_cfl"),
        ({"c_cfl": 1.5}, "c_cfl"),
        ({"c_drag": 0.0}, "c_drag"),
        ({"drag_law": "x"}, "drag_law"),
        ({"integrator": "rk4"}, "integrator"),
        ({"effects": ("drag",), "drag_law": "constant", "drag_k": 0.0}, "drag_k"),
        ({"dt_max": 0.0}, "dt_max"),
        ({"sound_speed": 0.0}, "sound_speed"),
        ({"theta_min": 1.0}, "theta_min"),
    ],
)
def test_bad_config_raises_naming_the_parameter(changes: dict[str, Any], name: str) -> None:
    with pytest.raises(SphvalError) as err:
        Simulation(CoreConfig(**{**BASE, **changes}))
    assert name in str(err.value)


def small_sim() -> Simulation:
    sim = Simulation(CoreConfig(**BASE, effects=("pressure", "gravity"), wall_lo=(True, True),
                                wall_hi=(True, False)), threads=1)
    g = (np.arange(6) + 0.5) * 0.01
    x, y = (a.ravel() for a in np.meshgrid(g, g))
    sim.add("liquid", x=x, y=y, mass=0.1, rhohat=1000.0)
    return sim


def snapshot(sim: Simulation) -> dict[str, np.ndarray]:
    return {f"{p}.{f}": sim.get(p, f) for p in ("liquid", "dust")
            for f in ("x", "y", "vx", "vy", "mass", "rhohat", "theta", "active")}


def assert_unchanged(before: dict[str, np.ndarray], sim: Simulation) -> None:
    after = snapshot(sim)
    assert before.keys() == after.keys()
    for k in before:
        np.testing.assert_array_equal(after[k], before[k], err_msg=k)


@pytest.mark.parametrize(
    ("action", "words"),
    [
        (lambda s: s.get("liquid", "temperature"), ["temperature"]),
        (lambda s: s.get("liquid", "z"), ["z"]),
        (lambda s: s.get("sand", "x"), ["sand"]),
        (lambda s: s.set("liquid", "x", np.array([0.01, math.nan])), ["x[1]", "finite"]),
        (lambda s: s.set("liquid", "vy", np.full(3, math.inf)), ["vy[0]", "finite"]),
        (lambda s: s.set("liquid", "mass", np.array([0.1, 0.1, -0.1])), ["mass[2]"]),
        (lambda s: s.set("liquid", "rhohat", np.zeros(2), offset=4), ["rhohat[4]"]),
        (lambda s: s.set("liquid", "theta", np.array([1.5])), ["theta[0]"]),
        (lambda s: s.set("liquid", "theta", np.array([0.0])), ["theta[0]"]),
        (lambda s: s.set("liquid", "active", np.array([0.5])), ["active"]),
        (lambda s: s.set("liquid", "x", np.zeros(3), offset=35), ["x", "36"]),
        (lambda s: s.set("dust", "x", np.zeros(1)), ["x", "0 particles"]),
        (lambda s: s.set("liquid", "pressure", np.zeros(1)), ["pressure"]),
        (lambda s: s.add("liquid", x=[0.1, 0.2], y=[0.1, math.nan], mass=0.1, rhohat=1000.0),
         ["y[", "finite"]),
        (lambda s: s.add("liquid", x=[0.1], y=[0.1], mass=0.1), ["rhohat"]),
        (lambda s: s.add("dust", x=[0.1], y=[0.1], mass=0.1, rhohat=-5.0), ["rhohat["]),
        (lambda s: s.add("dust", x=[0.1], y=[0.1], mass=0.1, rhohat=5.0, theta=0.1), ["theta"]),
    ],
)
def test_bad_particle_input_raises_and_leaves_state(action: Any, words: list[str]) -> None:
    sim = small_sim()
    sim.advance(1e-4)
    before = snapshot(sim)
    with pytest.raises(SphvalError) as err:
        action(sim)
    for w in words:
        assert w in str(err.value)
    assert_unchanged(before, sim)
    assert sim.count("liquid") == 36 and sim.count("dust") == 0
    # the simulation still works after the error
    t0 = sim.time
    sim.advance(t0 + 1e-4)
    assert sim.time >= t0 + 1e-4


def test_advance_without_particles() -> None:
    sim = Simulation(CoreConfig(**BASE), threads=1)
    with pytest.raises(SphvalError, match="no particles"):
        sim.advance(0.01)
    sim.add("liquid", x=[0.2], y=[0.2], mass=0.1, rhohat=1000.0)
    sim.advance(0.001)
    assert sim.steps > 0


@pytest.mark.parametrize(("field", "value"), [("x", 0.41), ("y", -1e-9), ("x", -0.1)])
def test_particle_outside_domain_is_rejected(field: str, value: float) -> None:
    sim = small_sim()
    before = snapshot(sim)
    pos = sim.get("liquid", field)
    pos[7] = value
    sim.set("liquid", field, pos)
    with pytest.raises(SphvalError) as err:
        sim.advance(1e-3)
    msg = str(err.value)
    assert "outside the domain" in msg and "liquid particle 7" in msg and field in msg
    assert not isinstance(err.value, UnstableError)
    assert sim.steps == 0
    # put it back: the simulation runs
    pos[7] = before[f"liquid.{field}"][7]
    sim.set("liquid", field, pos)
    assert_unchanged(before, sim)
    sim.advance(1e-3)
    assert sim.time >= 1e-3


# --------------------------------------------------------------------------------------
# g) unstable runs raise UnstableError with the fault and the diagnostics so far
# --------------------------------------------------------------------------------------


def runaway() -> Simulation:
    """A 10 x 10 liquid block with walls at x = lo and y = lo only; particle 55 is thrown
    at 50 m/s towards x = hi, which has no wall: it leaves the domain within a few steps."""
    dr = 0.01
    g = (np.arange(10) + 0.5) * dr
    x, y = (a.ravel() for a in np.meshgrid(g, g))
    # pressure off: with it the particle's density check (rho_rel_max) would fire first
    cfg = CoreConfig(dim=2, h=2 * dr, lo=(0.0, 0.0), hi=(0.1, 0.2), wall_lo=(True, True),
                     effects=("artificial-viscosity", "gravity"))
    sim = Simulation(cfg, threads=1)
    sim.add("liquid", x=x, y=y, mass=1000.0 * dr * dr, rhohat=1000.0)
    vx = np.zeros(x.size)
    vx[55] = 50.0
    sim.set("liquid", "vx", vx)
    return sim


def test_particle_leaving_the_domain_raises_unstable_error() -> None:
    sim = runaway()
    with pytest.raises(UnstableError) as err:
        sim.advance(1.0)
    info = err.value.info
    assert info["phase"] == "liquid"
    assert info["index"] == 55
    assert info["field"] == "x"
    assert info["value"] > 0.1  # beyond hi[0]
    # the failing step is undone: the simulation holds the last good state
    assert info["step"] == sim.steps + 1 and info["step"] > 1
    assert info["t_good"] == sim.time < info["t"]
    assert info["position"][0] == info["value"]
    for word in ("liquid particle 55", "x =", "left the domain", f"step {info['step']}"):
        assert word in str(err.value)
    diag = err.value.diagnostics
    # one row per completed step before the failing one
    ok = diag.iloc[: info["step"] - 1]
    assert len(ok) == info["step"] - 1
    assert np.all(np.diff(ok["t"].to_numpy()) > 0.0) and np.all(ok["dt"] > 0.0)
    assert ok["t"].iloc[-1] < info["t"]
    # a failed run cannot be continued, and says so
    with pytest.raises(SphvalError, match="already failed"):
        sim.advance(2.0)


def test_unstable_diagnostics_have_no_unwritten_row() -> None:
    """Regression: the failed step used to leave an all-zero diagnostics row."""
    sim = runaway()
    with pytest.raises(UnstableError) as err:
        sim.advance(1.0)
    diag = err.value.diagnostics
    assert np.all(diag["t"].to_numpy() > 0.0)
    assert np.all(diag["dt"].to_numpy() > 0.0)


def test_density_out_of_range_raises_unstable_error() -> None:
    """Particle 20 of a block starts 4 % compressed; rho_rel_max = 0.02: the density check
    fails after the first step (the block cannot relax 2 % within one step)."""
    sim = Simulation(CoreConfig(**BASE, effects=("pressure", "gravity"), wall_lo=(True, True),
                                wall_hi=(True, False), rho_rel_max=0.02), threads=1)
    g = (np.arange(6) + 0.5) * 0.01
    x, y = (a.ravel() for a in np.meshgrid(g, g))
    rhohat = np.full(x.size, 1000.0)
    rhohat[20] = 1040.0
    sim.add("liquid", x=x, y=y, mass=0.1, rhohat=rhohat)
    with pytest.raises(UnstableError) as err:
        sim.advance(1.0)
    info = err.value.info
    assert (info["phase"], info["index"], info["field"], info["step"]) == ("liquid", 20, "rho", 1)
    assert info["value"] > 1020.0
    assert info["t"] > 0.0
    assert (info["position"][0], info["position"][1]) == pytest.approx((x[20], y[20]), abs=1e-3)
    assert "rho_rel_max" in str(err.value)


def test_time_step_below_floor_raises_unstable_error() -> None:
    sim = Simulation(CoreConfig(**BASE, effects=("pressure", "gravity"), dt_floor=1.0),
                     threads=1)
    sim.add("liquid", x=[0.1, 0.11], y=[0.1, 0.1], mass=0.1, rhohat=1000.0)
    with pytest.raises(UnstableError) as err:
        sim.advance(10.0)
    info = err.value.info
    assert info["field"] == "dt" and info["phase"] is None
    assert info["step"] == 1
    assert 0.0 < info["value"] < 1.0
    assert "dt_floor" in str(err.value)
