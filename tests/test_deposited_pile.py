"""Deposited dust and the liquid above it (docs/model.md 9, deposition; issue 14 item 1).

A deposited particle stays in the liquid volume fraction: (22) sums it, and theta from
(19) remembers it.  L1 then sees the pile through theta, so the liquid coupling L2 must
see it too, or L1 + L2 no longer add up to -grad p / rho_L above a pile and the liquid
there gets a spurious force ~ p grad theta_dep / rhohat_L.  The liquid must read a
deposited particle exactly as an active one at rest: with a static column above a
two-row pile at theta_D = 0.2 the liquid's rates (acceleration, d rhohat/dt, d theta/dt)
are the same whether the pile is active (at rest) or deposited, to round-off, with both
theta laws; and with the liquid moving too (drag and (19) read the pile as dust at rest).

Measured before the fix (this file on the unfixed core): the liquid acceleration differs by
23.6 m/s^2 at rest (both laws; the L2 of the pile, which the deposited pile lost) and by
24.7 m/s^2 with the liquid moving, d theta/dt by 0.30 1/s (evolution law, moving).  After
the fix the liquid's rates are identical (difference 0).  Gate: 1e-12 of the largest
liquid acceleration (10.7 m/s^2), as the brute-force comparison.
"""

from __future__ import annotations

import numpy as np
import pytest

from sphval.core import CoreConfig, Simulation

DR = 0.01
H = 2.0 * DR
DEPTH = 0.3
WIDTH = 8 * DR  # periodic strip, wider than 4h
RHO0, S, RHO_D, G = 1000.0, 32.0, 2650.0, 9.81
THETA_PILE = 0.2
TOL = 1e-12
COMMON = ("pressure", "artificial-viscosity", "gravity", "buoyancy", "drag",
          "dust-continuity", "deposition", "periodic", "walls")


def column(law: str, active: float, moving: bool,
           theta: np.ndarray | None = None) -> Simulation:
    """A periodic column of liquid at hydrostatic density (rest, or random velocities)
    over a two-row dust pile at theta_D = 0.2, the pile active (1) or deposited (0)."""
    eff = (*COMMON, "theta-summation" if law == "summation" else "theta-evolution")
    cfg = CoreConfig(dim=2, h=H, lo=(0.0, 0.0, 0.0), hi=(WIDTH, 1.0, 0.0),
                     periodic=(True, False, False), wall_lo=(False, True, False),
                     wall_hi=(False, False, False), effects=eff, rho0=RHO0, sound_speed=S,
                     rho_dust=RHO_D, deposit_level=0.5 * DR)
    sim = Simulation(cfg, threads=1)
    xs = (np.arange(round(WIDTH / DR)) + 0.5) * DR
    ys = (np.arange(round(DEPTH / DR)) + 0.5) * DR
    X, Y = (g.ravel() for g in np.meshgrid(xs, ys, indexing="ij"))
    p = RHO0 * G * (DEPTH - Y)
    rho = RHO0 * (1.0 + 7.0 * p / (RHO0 * S * S)) ** (1.0 / 7.0)
    th = np.ones_like(X) if theta is None else theta
    rng = np.random.default_rng(14)
    v = rng.uniform(-0.05, 0.05, (X.size, 2)) if moving else np.zeros((X.size, 2))
    sim.add("liquid", x=X, y=Y, vx=v[:, 0], vy=v[:, 1], mass=RHO0 * DR * DR * th,
            rhohat=th * rho, theta=th)
    pile_y = (np.arange(2) + 0.5) * 0.5 * DR  # rows at y = dr/4 and 3dr/4: below y_dep + dr/2
    Xd, Yd = (g.ravel() for g in np.meshgrid(xs, pile_y, indexing="ij"))
    sim.add("dust", x=Xd, y=Yd, mass=THETA_PILE * RHO_D * DR * DR,
            rhohat=THETA_PILE * RHO_D, active=active)
    return sim


def liquid_rates(sim: Simulation) -> np.ndarray:
    sim.evaluate()
    return np.column_stack([sim.get("liquid", k) for k in ("ax", "ay", "drhohat", "dtheta")])


def theta_of_pile() -> np.ndarray:
    """theta_L of the column over the active pile from (22): the state of the evolution runs."""
    sim = column("summation", 1.0, False)
    sim.evaluate()
    return sim.get("liquid", "theta")


@pytest.mark.parametrize("moving", [False, True], ids=["at-rest", "moving"])
@pytest.mark.parametrize("law", ["summation", "evolution"])
def test_liquid_does_not_feel_the_deposition_of_a_pile(law: str, moving: bool) -> None:
    theta = theta_of_pile()
    act = liquid_rates(column(law, 1.0, moving, theta))
    dep = liquid_rates(column(law, 0.0, moving, theta))
    scale = np.abs(act[:, :2]).max()
    diff_a = np.abs(act[:, :2] - dep[:, :2]).max()
    assert diff_a <= TOL * scale, f"liquid acceleration changed by {diff_a:.3g} m/s^2"
    for k in (2, 3):
        sc = max(np.abs(act[:, k]).max(), 1e-300)
        assert np.abs(act[:, k] - dep[:, k]).max() <= TOL * sc


def test_the_pile_is_in_theta() -> None:
    """The comparison is not vacuous: the pile lowers theta_L of the liquid above it
    (measured min 0.855) and the deposited pile's L2 on the liquid is far from zero
    (measured 23.6 m/s^2; 0 before the fix)."""
    theta = theta_of_pile()
    assert theta.min() < 0.9
    sim = column("summation", 0.0, False)
    sim.evaluate(["buoyancy"])
    assert np.abs(sim.get("liquid", "ay")).max() > 10.0


# ---------------------------------------------------------------------------------------
# A column at rest over a deposited pile at the wall stays at rest (docs/model.md 9, dust
# wall ghosts).  The liquid's wall ghosts carry theta_g = theta_b, so L1 sees the volume
# fraction mirrored at the wall; L2 and (22) saw the dust on one side only, and L2 pushed
# the liquid under a pile into the wall: in hard-dust-pile the lowest liquid particle sank
# under the hovering dust from 1.5 s (L2 on it -13 m/s^2 at 0.3 s, -83 m/s^2 at 1.65 s
# against L1 +92), reached the wall at 1.7 s, and the column was agitated (1559 wall
# reflections, max |u_L| 0.071 m/s at 3 s).  The dust wall ghosts (sources of L2, (19),
# (22), not of the drag) remove it.
# ---------------------------------------------------------------------------------------

P_DR = 0.005           # hard-dust-pile resolution: dr = 5 mm, h = 2 dr
P_DEPTH = 0.2
P_WIDTH = 2 * P_DR     # periodic strip of two columns (one column keeps the symmetry)
P_T_END = 1.0
#: the start-up (the column is hydrostatic, the pile's L1 + L2 are not exactly in balance
#: at the lattice: |a| up to 23 m/s^2 at t = 0) rings down by 0.5 s; the gate is on
#: [0.5, 1] s.  Measured after the fix (2026-12-18), every step: max |u_L| 2.42e-3 m/s
#: there with either theta law (7.3e-3 in the first 0.05 s), 0 wall reflections, the
#: lowest liquid particle at 2.50 mm (its start); before the fix 0.180 m/s and 151
#: reflections ((22)), 0.161 m/s and 253 reflections ((19)), the lowest liquid particle at
#: the wall.  Gate: 2.5x the measured speed.
P_SETTLED = 0.5
P_UMAX = 6.0e-3


def resting_column(law: str) -> Simulation:
    """A hydrostatic liquid column (0.2 m, dr = 5 mm, no-slip bottom wall, alpha = 0.01)
    over a deposited two-row pile at theta_D = 0.2 at y = dr/4 and 3dr/4 (the upper row
    above the lowest liquid row at dr/2); theta_L from (22) over the pile for either law."""
    eff = ("pressure", "artificial-viscosity", "laminar-viscosity", "gravity", "buoyancy",
           "drag", "dust-continuity", "deposition", "periodic", "walls")

    def make(theta_law: str) -> Simulation:
        cfg = CoreConfig(dim=2, h=2.0 * P_DR, lo=(0.0, 0.0, 0.0), hi=(P_WIDTH, 0.3, 0.0),
                         periodic=(True, False, False), wall_lo=(False, True, False),
                         wall_hi=(False, False, False), effects=(*eff, theta_law),
                         rho0=RHO0, sound_speed=S, rho_dust=RHO_D, alpha_av=0.01, mu=1e-3,
                         grain_diameter=0.26e-3, deposit_level=0.5 * P_DR)
        return Simulation(cfg, threads=1)

    xs = (np.arange(round(P_WIDTH / P_DR)) + 0.5) * P_DR
    ys = (np.arange(round(P_DEPTH / P_DR)) + 0.5) * P_DR
    X, Y = (g.ravel() for g in np.meshgrid(xs, ys, indexing="ij"))
    Xd, Yd = (g.ravel() for g in np.meshgrid(xs, np.array([0.25, 0.75]) * P_DR,
                                             indexing="ij"))
    pile = {"x": Xd, "y": Yd, "mass": THETA_PILE * RHO_D * P_DR**2,
            "rhohat": THETA_PILE * RHO_D, "active": 0.0}
    probe = make("theta-summation")
    probe.add("liquid", x=X, y=Y, mass=RHO0 * P_DR**2, rhohat=RHO0, theta=1.0)
    probe.add("dust", **pile)
    probe.evaluate()
    th = probe.get("liquid", "theta")
    p = RHO0 * G * (P_DEPTH - Y)
    rho = RHO0 * (1.0 + 7.0 * p / (RHO0 * S * S)) ** (1.0 / 7.0)
    sim = make("theta-summation" if law == "summation" else "theta-evolution")
    sim.add("liquid", x=X, y=Y, mass=RHO0 * P_DR**2 * th, rhohat=th * rho, theta=th)
    sim.add("dust", **pile)
    return sim


@pytest.mark.parametrize("law", ["summation", "evolution"])
def test_a_column_at_rest_over_a_pile_at_the_wall_stays_at_rest(law: str) -> None:
    sim = resting_column(law)
    y0 = sim.get("liquid", "y").min()
    d = sim.advance(P_T_END)
    umax = float(d.loc[d["t"] >= P_SETTLED, "umax"].max())
    refl = float(d["wall_reflections"].iloc[-1])
    assert refl == 0, f"{refl:.0f} wall reflections, max |u_L| {umax:.3g} m/s"
    assert umax < P_UMAX, f"max |u_L| {umax:.3g} m/s (gate {P_UMAX:g})"
    assert sim.get("liquid", "y").min() > 0.9 * y0  # the lowest row is not pushed down
