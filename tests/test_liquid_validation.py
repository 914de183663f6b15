"""Liquid validations (docs/model.md §6.3 hydrostatics, §6.4 dam break).

References are independent of the simulation: the exact Tait hydrostatic profile
(sphval.analytic.tait_hydrostatic) and the Martin & Moyce (1952) experiment.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pandas as pd
import pytest

from sphval import analytic
from sphval.api import prepare, run
from sphval.model import validate

# Gates of the 2D tank: the measured figure (main, 2026-12-15) x 2.5, so that a 3x
# regression fails; the acceptance figures of docs/model.md §6.3 (2 %, 2 %, 1 %) stay in
# the report.
#: largest relative deviation from the exact Tait profile: measured 0.66 %
PROFILE_ERR_MAX = 0.0165
#: pressure error over the bottom pressure: measured 0.186 %
PRESSURE_ERR_MAX = 0.0047
#: max |u| / sqrt(g H): measured 1.66e-4
UMAX_MAX = 4.2e-4
#: coarse 3D tank, layer-averaged pressure against the exact Tait profile: measured 9.3e-4
#: (2026-12-18); gate 2.5e-3, 2.7x (was 5 %)
TANK_3D_ERR_MAX = 2.5e-3


@pytest.fixture(scope="module")
def hydrostatic_2d():
    return run(prepare("hydrostatic"), threads=1)


def test_hydrostatic_pressure_matches_exact_tait_profile(hydrostatic_2d):
    """After 2 s (>= 100 acoustic times) the pressure profile (layers of one spacing) below
    the top 2h is within PROFILE_ERR_MAX of the exact Tait profile (measured 0.66 %), and
    every particle's pressure error within PRESSURE_ERR_MAX of the bottom pressure (measured
    0.19 %); docs/model.md accepts 2 % / 2 %.  (Per particle and relative to the local
    pressure the error reaches ~3 % at 2h depth, where p is ~250 Pa and the acoustic noise
    ~8 Pa; that figure is reported, not gated.)"""
    m = hydrostatic_2d.metrics
    assert hydrostatic_2d.summary["status"] == "ok"
    assert m["profile_rel_error_max"] < PROFILE_ERR_MAX
    assert m["pressure_abs_error_over_bottom"] < PRESSURE_ERR_MAX


def test_hydrostatic_tank_stays_at_rest(hydrostatic_2d):
    """max |u| after the start-up transient (t >= 0.5 s) stays below UMAX_MAX sqrt(gH)
    (measured 1.66e-4; docs/model.md accepts 1 %)."""
    assert hydrostatic_2d.metrics["umax_over_sqrt_gH"] < UMAX_MAX


def test_hydrostatic_no_particle_crosses_a_wall_and_mass_is_exact(hydrostatic_2d):
    m = hydrostatic_2d.metrics
    assert m["wall_reflections"] == 0.0  # the wall never had to reflect a particle
    assert m["y_min"] > 0.0
    assert m["mass_drift"] == 0.0  # constant masses: exact
    steps = hydrostatic_2d.steps
    assert np.all(np.isfinite(steps[["ekin_liquid", "rho_min", "rho_max"]].to_numpy()))


def _tank_3d() -> dict:
    return {
        "scene": {"name": "hydrostatic-3d", "case": "hydrostatic"},
        "domain": {"dim": 3, "lo": [0, 0, 0], "hi": [0.2, 0.45, 0.2]},
        "boundaries": {"bottom": "wall", "top": "free-surface", "sides": "wall",
                       "sides_z": "wall"},
        "liquid": {"sound_speed": 25.0},
        "blocks": [{"phase": "liquid", "lo": [0, 0, 0], "hi": [0.2, 0.3, 0.2]}],
        "effects": {"gravity": True, "pressure": True, "artificial-viscosity": True,
                    "density-diffusion": True},
        "numerics": {"dr": 0.025, "t_end": 1.0, "output_interval": 0.01},
        "outputs": {"snapshots": [1.0]},
    }


def test_coarse_3d_tank_holds_pressure_within_5_percent():
    """A coarse 3D tank (8 x 12 x 8 particles, delta-SPH on): the layer-averaged pressure
    profile stays within TANK_3D_ERR_MAX of the exact Tait profile below the top 2h
    (measured 9.3e-4 at 1 s, 2026-12-18)."""
    scene = validate(_tank_3d())
    r = run(scene, threads=1)
    assert r.summary["status"] == "ok"
    snap = r.snapshots[1.0]["liquid"]
    dr, h, surface = 0.025, 0.05, 0.3
    df = pd.DataFrame({"k": np.floor(snap["y"] / dr), "p": snap["pressure"], "y": snap["y"]})
    layers = df.groupby("k").mean()
    p_ex, _ = analytic.tait_hydrostatic(layers["y"].to_numpy(), surface, s=25.0)
    deep = layers["y"].to_numpy() < surface - 2 * h
    err = np.abs(layers["p"].to_numpy()[deep] - p_ex[deep]) / p_ex[deep]
    assert err.max() < TANK_3D_ERR_MAX
    assert r.metrics["wall_reflections"] == 0.0
    assert r.metrics["mass_drift"] == 0.0


@pytest.fixture(scope="module")
def dam_break_coarse():
    return run(prepare("dam-break"), threads=1)


def test_dam_break_front_against_martin_moyce(dam_break_coarse):
    """Coarse dam break (a/40): the surge front Z(T) within 10 % of the experiment for
    Z >= 1.5 after one time shift of the experimental clock (docs/model.md §6.4: the
    experiment's front lags at early times because the gate takes time to open); the
    shift itself is small (|dT| < 0.3, i.e. < 16 ms).  Measured (2026-12-18, no-slip walls):
    shift dT = 0.249, shifted error 1.82 % (gate 4.5 %, 2.5x; was 10 %), unshifted 8.6 ..
    17.4 % ahead at the 12 points (gate 0 .. 20 %)."""
    m = dam_break_coarse.metrics
    assert dam_break_coarse.summary["status"] == "ok"
    assert m["front_points"] >= 10
    assert abs(m["time_shift_T"]) < 0.3
    assert m["front_rel_error_max_shifted"] < 0.045
    # unshifted, the front runs ahead of the experiment at every point, by less than 20 %
    # (measured 8.6-17.4 %).  The walls are energy-consistent mirrors (free slip in continuity
    # and artificial viscosity, csrc/neighbours.c), so the bottom has none of the friction
    # of the experiment's tank; the earlier no-slip ghost velocity in the artificial
    # viscosity braked the front to within 10 % at Z >= 2.5, but it also injected energy
    # at walls (the hydrostatic tank blew up at 3.7 s).
    assert all(0.0 < e < 0.20 for e in m["front_rel_errors"])


def test_dam_break_keeps_particles_inside_the_tank(dam_break_coarse):
    r = dam_break_coarse
    steps = r.steps
    n = r.summary["particles_liquid"]
    # reflections are counted: a safety net that must stay exceptional.  Measured
    # (2026-12-18): 216 in 4583 steps of 3200 particles, 1.47e-5 per particle-step; gate
    # 3.7e-5 (2.5x; was 1e-4)
    assert steps["wall_reflections"].iloc[-1] <= 3.7e-5 * n * r.summary["steps"]
    ts = r.timeseries
    assert math.isclose(ts["mass_liquid"].iloc[-1], ts["mass_liquid"].iloc[0], rel_tol=0,
                        abs_tol=0)


def test_3d_scene_needs_three_coordinates():
    bad = copy.deepcopy(_tank_3d())
    bad["domain"]["lo"] = [0, 0]
    with pytest.raises(ValueError, match=r"domain\.lo"):
        validate(bad)
