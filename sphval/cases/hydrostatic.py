"""Hydrostatic tank (docs/model.md §6.3): pressure against the exact Tait profile."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sphval import analytic
from sphval.cases.base import Case, gate, verdict
from sphval.run import RunResult


def analyse(result: RunResult) -> dict[str, Any]:
    """Pressure error against the exact Tait profile below the top 2h at the last snapshot,
    max |u| / sqrt(gH), liquid mass drift, wall reflections (docs/model.md §6.3)."""
    s = result.scene
    snap = result.snapshots[max(result.snapshots)] if result.snapshots else None
    surface = max(b["hi"][1] for b in s["blocks"] if b["phase"] == "liquid")
    liq = s["liquid"]
    h = s["numerics"]["h_over_dr"] * s["numerics"]["dr"]
    out: dict[str, Any] = {"surface": surface}
    if snap is not None:
        y, p = snap["liquid"]["y"], snap["liquid"]["pressure"]
        p_ex, _ = analytic.tait_hydrostatic(y, surface, rho0=liq["rho0"], s=liq["sound_speed"],
                                           gamma=liq["gamma"])
        deep = y < surface - 2 * h
        p_bottom = float(analytic.tait_hydrostatic(0.0, surface, rho0=liq["rho0"],
                                                   s=liq["sound_speed"],
                                                   gamma=liq["gamma"])[0])
        err = np.abs(p[deep] - p_ex[deep]) / p_ex[deep]
        # the pressure profile: particles averaged over horizontal layers of one spacing
        dr = s["numerics"]["dr"]
        k = np.floor(y / dr).astype(int)
        cnt = np.bincount(k)
        keep = cnt > 0
        y_l = (np.bincount(k, weights=y)[keep] / cnt[keep])
        p_l = (np.bincount(k, weights=p)[keep] / cnt[keep])
        pe_l, _ = analytic.tait_hydrostatic(y_l, surface, rho0=liq["rho0"],
                                           s=liq["sound_speed"], gamma=liq["gamma"])
        dl = y_l < surface - 2 * h
        out["profile_rel_error_max"] = float(np.max(np.abs(p_l[dl] - pe_l[dl]) / pe_l[dl]))
        out["pressure_rel_error_max"] = float(err.max())
        out["pressure_rel_error_mean"] = float(err.mean())
        out["pressure_abs_error_over_bottom"] = float(np.max(np.abs(p[deep] - p_ex[deep]))
                                                      / p_bottom)
        out["y_min"] = float(y.min())
    ts = result.timeseries
    settled = ts[ts.t >= min(0.5, 0.25 * result.summary["t_end"])]
    out["umax_over_sqrt_gH"] = float(settled["umax_liquid"].max() / math.sqrt(analytic.G * surface))
    m = ts["mass_liquid"].to_numpy()
    out["mass_drift"] = float(np.max(np.abs(m - m[0])))
    out["wall_reflections"] = int(result.steps["wall_reflections"].iloc[-1]) \
        if len(result.steps) else 0
    return out


#: the scene's pass criterion (sphval/scenes/hydrostatic.toml, docs/model.md §6.3)
PRESSURE_TOL = 0.02
UMAX_TOL = 0.01


def criterion(result: RunResult) -> dict[str, Any]:
    """The scene's pass criterion on the metrics of :func:`analyse`: the layer-averaged
    pressure profile below the top 2h within 2 % of the exact Tait profile and every
    particle's pressure error within 2 % of the bottom pressure (last snapshot); max |u|
    after the start-up < 1 % of sqrt(gH); no wall reflection and no particle below the
    bottom; the liquid mass exact."""
    m = result.metrics
    prof = m.get("profile_rel_error_max")
    part = m.get("pressure_abs_error_over_bottom")
    gates = [
        gate("profile_rel_error_max", prof, None if prof is None else prof < PRESSURE_TOL,
             f"pressure profile (layers of dr) below the top 2h within {PRESSURE_TOL:.0%} of "
             "the exact Tait profile (last snapshot)"),
        gate("pressure_abs_error_over_bottom", part,
             None if part is None else part < PRESSURE_TOL,
             f"every particle's pressure error < {PRESSURE_TOL:.0%} of the bottom pressure"),
        gate("umax_over_sqrt_gH", m["umax_over_sqrt_gH"], m["umax_over_sqrt_gH"] < UMAX_TOL,
             f"max |u| after the start-up < {UMAX_TOL:.0%} of sqrt(gH)"),
        gate("wall_reflections", m["wall_reflections"], m["wall_reflections"] == 0,
             "no particle through a wall (0 wall reflections)"),
        gate("mass_drift", m["mass_drift"], m["mass_drift"] == 0.0, "liquid mass exact"),
    ]
    if "y_min" in m:
        gates.append(gate("y_min", m["y_min"], m["y_min"] > 0.0, "no particle below the "
                          "bottom"))
    figure = ("no snapshot: pressure not measured" if prof is None else
              f"pressure profile error {100 * prof:.2f} %, particle error "
              f"{100 * part:.2f} % of the bottom pressure") + \
        f"; max |u| {100 * m['umax_over_sqrt_gH']:.3g} % of sqrt(gH); " \
        f"{m['wall_reflections']} wall reflections; mass drift {m['mass_drift']:.3g}"
    return verdict(figure, gates)


CASE = Case(name="hydrostatic", description="2D water tank at rest against the exact Tait "
            "hydrostatic profile", analyse=analyse, criterion=criterion)
