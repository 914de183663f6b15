"""Building a validated scene into a core simulation: the core configuration of the scene
(:func:`core_config`) and its particles (:func:`build`), liquid started hydrostatic
(docs/model.md §4.4)."""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from sphval.core import DUST, LIQUID, CoreConfig, Simulation
from sphval.model.effects import derive_effects
from sphval.model.keys import AXES, CORE_DEFAULTS, G, SceneError


@dataclass
class Built:
    """A simulation built from a scene, with what the run needs to know about it."""

    sim: Simulation
    scene: dict[str, Any]
    config: CoreConfig
    h: float
    dr: float
    surface: float | None


def core_config(s: Mapping[str, Any]) -> CoreConfig:
    """Core configuration of a validated scene."""
    dim = s["domain"]["dim"]
    num, liq, dust, bnd = s["numerics"], s["liquid"], s["dust"], s["boundaries"]
    dr = num["dr"]
    h = num["h_over_dr"] * dr
    periodic = tuple(a in s["domain"]["periodic"] for a in AXES)
    side_wall = bnd["sides"] == "wall" and not periodic[0]
    zwall = dim == 3 and bnd["sides_z"] == "wall" and not periodic[2]
    drag = s["effects"]["drag"] or {"law": CORE_DEFAULTS.drag_law,
                                    "blend": CORE_DEFAULTS.drag_blend,
                                    "k": CORE_DEFAULTS.drag_k, "integration": "explicit"}
    pad = list(s["domain"]["lo"]) + [0.0] * (3 - dim)
    padh = list(s["domain"]["hi"]) + [0.0] * (3 - dim)
    return CoreConfig(
        dim=dim, h=h, lo=tuple(pad), hi=tuple(padh), periodic=periodic,
        wall_lo=(side_wall, bnd["bottom"] == "wall", zwall),
        wall_hi=(side_wall, bnd["top"] == "lid", zwall),
        wall_free_slip=bnd["wall"] == "free-slip",
        gravity=CORE_DEFAULTS.gravity, effects=tuple(derive_effects(s)),
        rho0=liq["rho0"], sound_speed=liq["sound_speed"], gamma=liq["gamma"],
        alpha_av=liq["alpha"], mu=liq["viscosity"], delta=liq["delta"], rho_dust=dust["rho"],
        grain_diameter=dust["grain_diameter"], drag_law=drag["law"],
        drag_blend=drag["blend"], drag_k=drag["k"],
        drag_implicit=drag["integration"] == "implicit", theta_min=num["theta_min"],
        deposit_level=s["domain"]["lo"][1] + 0.5 * dr, integrator=num["integrator"],
        coupling_form=num["coupling_form"],
        c_cfl=num["cfl"], dt_max=num["dt_max"], rho_rel_max=num["rho_rel_max"],
        energy_factor=num["energy_factor"],
    )


def lattice(lo: np.ndarray, hi: np.ndarray, dr: float, offset: np.ndarray) -> np.ndarray:
    """Points lo + (i + offset) dr inside [lo, hi] (a block filled on spacing dr)."""
    axes = []
    for a in range(lo.size):
        n = math.floor((hi[a] - lo[a]) / dr - offset[a] + 1e-9) + 1
        pts = lo[a] + (np.arange(max(n, 0)) + offset[a]) * dr
        axes.append(pts[pts <= hi[a] + 1e-12])
    grids = np.meshgrid(*axes, indexing="ij")
    return np.column_stack([g.ravel() for g in grids]) if axes else np.zeros((0, 0))


def _dust_profile(s: Mapping[str, Any]) -> list[tuple[float, float, float]]:
    """(y_lo, y_hi, theta_D) of dust blocks that span the full width (their weight is part of
    the hydrostatic start, docs/model.md §4.4)."""
    lo, hi = s["domain"]["lo"], s["domain"]["hi"]
    dr = s["numerics"]["dr"]
    out = []
    for b in s["blocks"]:
        if b["phase"] != "dust":
            continue
        if b["lo"][0] <= lo[0] + dr and b["hi"][0] >= hi[0] - dr:
            out.append((b["lo"][1], b["hi"][1], b["theta"]))
    return out


def hydrostatic_pressure(y: np.ndarray, surface: float, s: Mapping[str, Any]) -> np.ndarray:
    """Pressure from dp/dy = -rho_mix g from the free surface down (docs/model.md §4.4 / §6.3),
    with rho_mix = theta_L rho_L(p) + theta_D rho_D of the full-width dust layers; integrated
    on a fine grid with the exact Tait density."""
    liq = s["liquid"]
    rho0, c, gam, g = liq["rho0"], liq["sound_speed"], liq["gamma"], G
    b = rho0 * c * c / gam
    layers = _dust_profile(s)
    rd = s["dust"]["rho"]
    ymin = min(float(np.min(y)), surface) if y.size else surface

    def rho_l(pp: np.ndarray) -> np.ndarray:
        return rho0 + pp / (c * c) if gam == 1.0 else rho0 * (1 + pp / b) ** (1 / gam)

    def th_d(yy: float) -> float:
        return sum(t for (a, bb, t) in layers if a <= yy <= bb)

    # integrate piecewise between the layer edges (theta_D jumps there)
    edges = sorted({surface, ymin, *[e for (a, bb, _) in layers for e in (a, bb)
                                     if ymin < e < surface]}, reverse=True)
    ys, ps = [surface], [0.0]
    for y0, y1 in itertools.pairwise(edges):
        mid = 0.5 * (y0 + y1)
        td = th_d(mid)
        sol = solve_ivp(lambda _yy, pp, td=td: -g * ((1 - td) * rho_l(pp) + td * rd),
                        (y0, y1), [ps[-1]], rtol=1e-11, atol=1e-9, dense_output=True)
        grid = np.linspace(y0, y1, 64)[1:]
        ys.extend(grid)
        ps.extend(sol.sol(grid)[0])
    ys_a, ps_a = np.array(ys[::-1]), np.array(ps[::-1])
    if ys_a.size < 2:
        return np.zeros_like(y)
    return np.interp(y, ys_a, ps_a)


def lid_pressure(s: Mapping[str, Any], h: float) -> float:
    """The pressure under a lid at the hydrostatic start: rho0 |g| 2h (docs/model.md §9).

    A wall pushes but never pulls (the pair pressure of a liquid-ghost pair is floored at
    zero).  With p = 0 at the lid the ghosts above the top rows carry negative pressure
    (p_g = p_b - rho |g| 2 d_b), every pair of a top-row particle with a ghost farther than
    its own is floored, and the top rows lose the pull that held them in the hydrostatic
    lattice: they fell 0.75 dr and the column rang at H/s (its second acoustic mode) with the
    layer's pressure 496 Pa above the start (pure water, 1 m, s = 32 m/s).  With
    rho0 |g| 2h at the lid every such pair sum is >= 0 at t = 0 (the deepest ghost a top-row
    particle sees is 2h above it), so the start is the equilibrium of the discrete
    lattice."""
    return float(s["liquid"]["rho0"] * G * 2.0 * h)


def build(scene: Mapping[str, Any], threads: int | None = None,
          config_overrides: Mapping[str, Any] | None = None) -> Built:
    """Create the core simulation of a validated scene and fill its particle blocks.

    Liquid blocks start hydrostatic below the surface (docs/model.md §4.4): theta_a from (22)
    with the dust of the scene, rho_a from the mixture hydrostatic pressure through the
    inverse Tait EOS, rhohat_a = theta_a rho_a, m_a = rhohat_a dr^d.  Dust blocks have
    rhohat = theta_D rho_D and m = theta_D rho_D dr^d.  ``config_overrides`` replaces
    :class:`CoreConfig` fields that are not scene keys (e.g. ``c_drag``, ``c_force`` for
    the forced-dt runs of :mod:`sphval.studies.stability`).
    """
    s = scene
    cfg = core_config(s)
    if config_overrides:
        cfg = replace(cfg, **dict(config_overrides))
    dim, dr = cfg.dim, s["numerics"]["dr"]
    sim = Simulation(cfg, threads)
    vol = dr**dim
    liquid_pts, liquid_vel, liquid_init = [], [], []
    for b in s["blocks"]:
        off = np.array(b["offset"] if b["offset"] is not None else [0.5] * dim, float)
        if off.size != dim:
            raise SceneError(f"offset needs {dim} values", source=s["_source"], key="blocks")
        pts = lattice(np.array(b["lo"]), np.array(b["hi"]), dr, off)
        vel = np.array(b["velocity"] if b["velocity"] is not None else [0.0] * dim)
        if b["phase"] == "dust":
            if len(pts) == 0:
                continue
            rh = b["theta"] * s["dust"]["rho"]
            if rh <= 0:
                continue
            fields = {ax: pts[:, a] for a, ax in enumerate(AXES[:dim])}
            fields.update({f"v{ax}": np.full(len(pts), vel[a]) for a, ax in
                           enumerate(AXES[:dim])})
            sim.add(DUST, mass=np.full(len(pts), rh * vol), rhohat=np.full(len(pts), rh),
                    **fields)
        else:
            liquid_pts.append(pts)
            liquid_vel.append(np.broadcast_to(vel, pts.shape))
            liquid_init.append(np.full(len(pts), b["init"] == "hydrostatic"))
    surface = s["numerics"]["surface"]
    if liquid_pts:
        pts = np.concatenate(liquid_pts)
        vel = np.concatenate(liquid_vel)
        hyd = np.concatenate(liquid_init)
        if surface is None:
            tops = [b["hi"][1] for b in s["blocks"] if b["phase"] == "liquid"]
            surface = max(tops)
        theta = liquid_theta(sim, pts, s, cfg)
        y = pts[:, 1]
        p = np.where(hyd, hydrostatic_pressure(np.minimum(y, surface), surface, s), 0.0)
        if s["boundaries"]["top"] == "lid" and s["effects"]["pressure"]:
            p = np.where(hyd, p + lid_pressure(s, cfg.h), 0.0)
        liq = s["liquid"]
        if liq["gamma"] == 1.0:
            rho = liq["rho0"] + p / liq["sound_speed"] ** 2
        else:
            b0 = liq["rho0"] * liq["sound_speed"] ** 2 / liq["gamma"]
            rho = liq["rho0"] * (1 + p / b0) ** (1 / liq["gamma"])
        if not s["effects"]["pressure"]:
            rho = np.full_like(y, liq["rho0"])
        rhohat = theta * rho
        fields = {ax: pts[:, a] for a, ax in enumerate(AXES[:dim])}
        fields.update({f"v{ax}": vel[:, a] for a, ax in enumerate(AXES[:dim])})
        sim.add(LIQUID, mass=rhohat * vol, rhohat=rhohat, theta=theta, **fields)
    return Built(sim=sim, scene=dict(s), config=cfg, h=cfg.h, dr=dr, surface=surface)


def liquid_theta(sim: Simulation, pts: np.ndarray, s: Mapping[str, Any], cfg: CoreConfig
                 ) -> np.ndarray:
    """Initial liquid volume fraction at the liquid lattice points by (22), evaluated by the
    core on the scene's dust (1 exactly where no dust is near)."""
    if sim.count(DUST) == 0:
        return np.ones(len(pts))
    probe_cfg = CoreConfig(**{**cfg.as_dict(), "effects": ("theta-summation",)})
    probe = Simulation(probe_cfg, sim.threads)
    dim = cfg.dim
    names = AXES[:dim]
    probe.add(LIQUID, mass=np.ones(len(pts)), rhohat=np.full(len(pts), cfg.rho0),
              **{ax: pts[:, a] for a, ax in enumerate(names)})
    probe.add(DUST, mass=sim.get(DUST, "mass"), rhohat=sim.get(DUST, "rhohat"),
              **{ax: sim.get(DUST, ax) for ax in names})
    probe.evaluate()
    th = probe.get(LIQUID, "theta")
    return np.clip(th, cfg.theta_min, 1.0)
