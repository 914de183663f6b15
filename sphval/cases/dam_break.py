"""Dam break of Martin & Moyce (1952) (docs/model.md §6.4): surge front against experiment."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from scipy.optimize import minimize_scalar

from sphval import analytic
from sphval.cases.base import Case, gate, verdict
from sphval.core import LIQUID, Simulation
from sphval.run import Probe, RunResult


def _column_width(scene: Mapping[str, Any]) -> float:
    blocks = [b for b in scene["blocks"] if b["phase"] == "liquid"]
    return max(b["hi"][0] - b["lo"][0] for b in blocks)


def probes(scene: dict[str, Any]) -> tuple[Probe, ...]:
    """Front position: the largest x of the liquid plus half a spacing."""
    dr = scene["numerics"]["dr"]

    def front(sim: Simulation, t: float) -> dict[str, float]:
        return {"front": float(sim.get(LIQUID, "x").max() + 0.5 * dr)}

    return (front,)


def analyse(result: RunResult) -> dict[str, Any]:
    """Front error against the experiment for Z >= 1.5: as run, and after the single time
    shift (gate removal, docs/model.md §6.4 caveat) that minimises the largest error."""
    a = _column_width(result.scene)
    ts = result.timeseries
    T = ts["t"].to_numpy() * math.sqrt(2 * analytic.G / a)
    Z = ts["front"].to_numpy() / a
    te, ze = analytic.martin_moyce_front()
    sel = (ze >= 1.5) & (te <= T.max())
    if not sel.any():
        return {"column_width": a, "front_points": 0}

    def max_err(shift: float) -> float:
        zs = np.interp(te[sel] - shift, T, Z)
        return float(np.max(np.abs(zs - ze[sel]) / ze[sel]))

    zs = np.interp(te[sel], T, Z)
    err = (zs - ze[sel]) / ze[sel]
    best = minimize_scalar(max_err, bounds=(-0.5, 0.5), method="bounded")
    return {
        "column_width": a, "front_points": int(sel.sum()),
        "front_rel_error_max": float(np.max(np.abs(err))),
        "front_rel_error_mean": float(np.mean(np.abs(err))),
        "front_rel_errors": [float(e) for e in err],
        "front_T": [float(t) for t in te[sel]], "front_Z_exp": [float(z) for z in ze[sel]],
        "front_Z_sim": [float(z) for z in zs],
        "time_shift_T": float(best.x), "front_rel_error_max_shifted": float(best.fun),
        "wall_reflections": int(result.steps["wall_reflections"].iloc[-1])
        if len(result.steps) else 0,
    }


#: the scene's pass criterion (sphval/scenes/dam-break.toml, docs/model.md §6.4)
FRONT_TOL = 0.10
SHIFT_MAX = 0.3
AHEAD_MAX = 0.20


def criterion(result: RunResult) -> dict[str, Any]:
    """The scene's pass criterion on the metrics of :func:`analyse`: for Z >= 1.5 the
    front within 10 % of the experiment after one time shift |dT| < 0.3, unshifted ahead
    of it by less than 20 % at every point, and no particle through a wall: the front (the
    largest liquid x + dr/2) never beyond the right wall + dr/2 at any sample.  Wall
    reflections (the core's rule that puts a particle found beyond a wall back, about 240
    in the coarse dam break, docs/model.md §9) are reported, not gated."""
    m = result.metrics
    acc = (f"front within {FRONT_TOL:.0%} of the experiment for Z >= 1.5 after one time "
           f"shift |dT| < {SHIFT_MAX:g}")
    if not m.get("front_points"):
        return verdict("the run ends before the first measured point with Z >= 1.5",
                       [gate("front_rel_error_max_shifted", None, None, acc)])
    shifted, shift = m["front_rel_error_max_shifted"], m["time_shift_T"]
    ahead = max(m["front_rel_errors"])
    refl = m["wall_reflections"]
    dr = result.scene["numerics"]["dr"]
    beyond = float(result.timeseries["front"].max() - 0.5 * dr
                   - result.scene["domain"]["hi"][0])
    figure = (f"front error {100 * shifted:.1f} % after a shift dT = {shift:.3f} "
              f"({m['front_points']} points with Z >= 1.5), unshifted at most "
              f"{100 * ahead:+.1f} %; {refl} wall reflections (reported, not gated)")
    return verdict(figure, [
        gate("front_rel_error_max_shifted", shifted, shifted < FRONT_TOL, acc),
        gate("time_shift_T", shift, abs(shift) < SHIFT_MAX, f"|dT| < {SHIFT_MAX:g}"),
        gate("front_rel_error_max_ahead", ahead, ahead < AHEAD_MAX,
             f"unshifted ahead by less than {AHEAD_MAX:.0%}"),
        gate("max_x_beyond_right_wall", beyond, beyond <= 0.0,
             "no particle through a wall: largest liquid x <= the right wall at every "
             "sample")])


CASE = Case(name="dam-break", description="2D dam break (Martin & Moyce column a x 2a): "
            "surge front against the experiment", probes=probes, analyse=analyse,
            criterion=criterion)
