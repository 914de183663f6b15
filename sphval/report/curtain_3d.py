"""Part 7b of the report: the 3D sand curtain at the measured mass flux (``dim = 3`` of the
curtain case, issue 18, docs/model.md §5.5) beside the 2D curtains at θ_D = 0.0176 and
0.00176: the injected and the measured mass flux, how hard each sheet stirs the water, the
§5.4 observations in numbers, the sheet's spreading across its thickness against time, and
the cost of each run.  Every figure is read from the runs' files."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from sphval.cases import curtain as cc
from sphval.report.curtain import coupling_form, read_snapshots
from sphval.report.figures import save_figure
from sphval.report.folder import Check, Folder
from sphval.report.markup import section, table, unavailable
from sphval.report.runs import Loaded, cost_line

TITLE = "7b. The sand curtain in 3D at the measured mass flux"
#: the flux through the plane 0.1 m below the surface within 10 % of the injected flux once
#: the sheet is steady (mass conservation of the falling sheet; measured figure in the note)
FLUX_GATE = 0.10


def _dim(r: Loaded) -> int:
    return int(r.scene.get("parameters", {}).get("dim", 2))


def _late(ts: Any, key: str) -> float:
    """Mean of a time-series column over the second half of the run (NaN if absent)."""
    if key not in ts or ts.empty:
        return math.nan
    return float(ts[key].iloc[len(ts) // 2:].mean())


def _end(ts: Any, key: str) -> float:
    if key not in ts or ts.empty:
        return math.nan
    col = ts[key].dropna()
    return float(col.iloc[-1]) if len(col) else math.nan


def _psi(ts: Any) -> np.ndarray:
    """Strength of the recirculation: the mean of |ψ| at the two vortex centres (m²/s)."""
    if "vortex_left_psi" not in ts:
        return np.full(len(ts), np.nan)
    return 0.5 * (np.abs(ts.vortex_left_psi.to_numpy()) + np.abs(ts.vortex_right_psi.to_numpy()))


def label(r: Loaded) -> str:
    """Run label: dimension, θ_D and resolution."""
    p = r.scene["parameters"]
    return f"{_dim(r)}D, θ_D = {p['theta_d']:.4g}, L/h = {p['l_over_h']}"


def row(r: Loaded) -> dict[str, Any]:
    """One run's line of the comparison table (units: kg/s in 3D, kg/(m s) in 2D)."""
    p, ts, m, s = r.scene["parameters"], r.timeseries, r.metrics, r.summary
    unit = "kg/s" if _dim(r) == 3 else "kg/(m s)"
    inj = float(m.get("injected_flux", cc.injected_flux(p)))
    meas = float(m.get("measured_flux", math.nan))
    return {
        "run": label(r), "status": s.get("status"),
        "t reached (s)": s.get("t_reached"),
        "injected flux": f"{inj:.4g} {unit}",
        "measured flux (0.1 m deep)": f"{meas:.4g} {unit}" if math.isfinite(meas) else "n/a",
        "|ψ| late (m²/s)": float(np.nanmean(_psi(ts)[len(ts) // 2:])) if len(ts) else math.nan,
        "rms u_L late (m/s)": _late(ts, "liquid_urms_grid"),
        "max |u_L| end (m/s)": _end(ts, "liquid_umax"),
        "front speed (m/s)": float(m.get("front_speed", math.nan)),
        "outer/middle late": _late(ts, "outer_middle_ratio"),
        "width 10 cm end (m)": _end(ts, "width_10cm"),
        "thickness 10 cm end (m)": _end(ts, "thickness_10cm"),
        "rms z end (m)": _end(ts, "sheet_rms_z"),
        "symmetry error end": _end(ts, "symmetry_error"),
        "liquid particles": s.get("particles_liquid"),
        "dust particles": s.get("particles_dust"),
        "cost": cost_line(r)}


def timeseries_figure(runs: list[Loaded], out: Path) -> str:
    """Recirculation |ψ|, gridded rms liquid speed, front depth against time for every run;
    the 3D sheet's thickness (2–98 % range of z at three depths, rms distance from the
    mid-plane) against time."""
    _, ax = plt.subplots(1, 4, figsize=(16, 3.8))
    for r in runs:
        ts, lab = r.timeseries, label(r)
        ax[0].semilogy(ts.t, np.maximum(_psi(ts), 1e-9), lw=0.8, label=lab)
        ax[1].plot(ts.t, ts.get("liquid_urms_grid", np.nan), lw=0.8, label=lab)
        ax[2].plot(ts.t, ts.get("front_depth", np.nan), lw=0.8, label=lab)
        if _dim(r) == 3:
            if "liquid_urms_span" in ts:
                ax[1].plot(ts.t, ts.liquid_urms_span, ":", lw=0.8,
                           label=f"{lab}: whole span")
            for d in cc.WIDTH_DEPTHS:
                k = f"thickness_{d * 100:g}cm"
                if k in ts:
                    ax[3].plot(ts.t, ts[k], lw=0.8, label=f"{lab}: {d * 100:g} cm deep")
            if "sheet_rms_z" in ts:
                ax[3].plot(ts.t, ts.sheet_rms_z, "k--", lw=0.8, label=f"{lab}: rms z")
    titles = ("recirculation |ψ| at the vortex centres (m²/s)",
              "rms of the gridded u_L (m/s; 3D: slab |z − z_s| < 2h)", "dust front depth (m)",
              "3D sheet across its thickness: 2–98 % range of z (m)")
    for a, ttl in zip(ax, titles, strict=True):
        a.set_title(ttl, fontsize=8)
        a.set_xlabel("t (s)")
        a.legend(fontsize=6)
    return save_figure(out / "curtain_3d_timeseries.png")


def side_view_figure(r: Loaded, out: Path) -> str | None:
    """The 3D run's dust at its last snapshot: front view (x, depth) and side view (z about
    the sheet's mid-plane, depth), the side view showing the spreading across the
    thickness."""
    snaps = read_snapshots(r.folder)
    if not snaps:
        return None
    t = max(snaps)
    p = r.scene["parameters"]
    g = cc.geometry(p)
    d = snaps[t]["dust"]
    if "z" not in d or not d["x"].size:
        return None
    depth = g["surface"] - d["y"]
    dz = cc.z_offset(d["z"], g)
    _, ax = plt.subplots(1, 2, figsize=(11, 4), gridspec_kw={"width_ratios": [3, 1]})
    ax[0].scatter(d["x"], depth, s=1, c="k")
    ax[0].set_xlabel("x (m)")
    ax[1].scatter(dz, depth, s=1, c="k")
    ax[1].axvspan(-0.5 * g["sheet_layers"] * g["dr"], 0.5 * g["sheet_layers"] * g["dr"],
                  color="tab:orange", alpha=0.3, label="injected sheet")
    ax[1].set_xlabel("z − z_sheet (m)")
    ax[1].legend(fontsize=7)
    for a in ax:
        a.set_ylabel("depth below the surface (m)")
        a.invert_yaxis()
    ax[0].set_title(f"{label(r)}: dust at t = {t:g} s, front view", fontsize=9)
    ax[1].set_title("side view (across the sheet)", fontsize=9)
    return save_figure(out / "curtain_3d_side_view.png")


#: the 2D fluxes per metre of depth shown beside the 3D sheet (kg/(m s)): matched to the
#: experiment's 148 g/s per metre (θ_D = 0.00176 at L/h = 64) and ten times it (0.0176)
FLUX_2D = {"matched": 0.148, "ten times": 1.48}


def flux_class(r: Loaded) -> str | None:
    """``matched`` or ``ten times`` for a 2D curtain whose injected flux per metre is within
    2 % of one of :data:`FLUX_2D`, else None."""
    f = cc.injected_flux(r.scene["parameters"])
    return next((k for k, v in FLUX_2D.items() if abs(f - v) < 0.02 * v), None)


def _stir_sentence(r3: Loaded, flat: dict[str, Loaded]) -> str:
    """What the numbers say on the question of issue 18: does the matched 3D sheet stir the
    water where the matched 2D one cannot?"""
    rms3 = _late(r3.timeseries, "liquid_urms_grid")
    parts = [f"Late rms of the gridded liquid speed: the matched 3D sheet {rms3:.4f} m/s in "
             "the slab around it"]
    for key, name in (("matched", "the 2D curtain at the matched flux per metre"),
                      ("ten times", "the 2D curtain at ten times that flux")):
        r2 = flat.get(key)
        if r2 is None:
            continue
        rms2 = _late(r2.timeseries, "liquid_urms_grid")
        parts.append(f"{name} {rms2:.4f} m/s ({label(r2)}; 3D/2D = {rms3 / rms2:.2f})")
    return "; ".join(parts) + "."


def curtain_3d_part(f: Folder, out: Path, checks: list[Check]) -> list[str]:
    """Part 7b: every 3D curtain run of the folder beside the 2D curtains (δ-SPH, the
    paper's coupling) at θ_D = 0.0176 and 0.00176, at the 3D run's resolution first.  Adds
    one summary line per 3D run: the measured flux against the injected one."""
    runs = [r for r in f.of_case("curtain") if coupling_form(r) == "paper"
            and r.scene["parameters"].get("density_diffusion", True)]
    three = [r for r in runs if _dim(r) == 3]
    if not three:
        return [unavailable(TITLE, ["curtain dim=3",
                                    "curtain theta_d=0.0176 l_over_h=32 n_row=26",
                                    "curtain theta_d=0.00176 l_over_h=32 n_row=26"])]
    r3 = three[0]
    lh = r3.scene["parameters"]["l_over_h"]
    flat2 = [r for r in runs if _dim(r) == 2 and flux_class(r) is not None]
    flat2.sort(key=lambda r: (r.scene["parameters"]["l_over_h"] != lh,
                              r.scene["parameters"]["l_over_h"],
                              -r.scene["parameters"]["theta_d"]))
    same = {flux_class(r): r for r in flat2 if r.scene["parameters"]["l_over_h"] == lh}
    shown = [*three, *flat2]
    rows = [row(r) for r in shown]
    for r in three:
        m = r.metrics
        inj, meas = float(m.get("injected_flux", math.nan)), float(m.get("measured_flux",
                                                                           math.nan))
        rel = (meas - inj) / inj if inj > 0 else math.nan
        checks.append(Check(f"3D curtain ({label(r)}): mass flux through the plane 0.1 m "
                            "deep", f"{meas:.4g} kg/s against {inj:.4g} injected "
                            f"({100 * rel:+.1f} %)", f"within {FLUX_GATE:.0%}",
                            bool(abs(rel) < FLUX_GATE), TITLE))
    figs = [timeseries_figure(shown, out)]
    side = side_view_figure(r3, out)
    p = r3.scene["parameters"]
    g = cc.geometry(p)
    caption = (
        f"<code>sphval run curtain --set dim=3</code>: the tank of part 7, {g['span']:.4g} m "
        f"deep in z ({g['layers_z']} layers of Δr = {1e3 * g['dr']:.3g} mm), periodic in x and "
        f"z; the sheet {g['n_row']} Δr = {g['n_row'] * g['dr']:.3f} m wide and "
        f"{g['sheet_layers']} Δr = {1e3 * g['sheet_layers'] * g['dr']:.3g} mm thick (the "
        "experiment's 3–5 mm is below the resolution), rows every "
        f"{p['interval']:g} s at u0 = {p['u0']:g} m/s. θ_D = {p['theta_d']:.4g} from the "
        f"measured flux: θ_D = F·Δt/(ρ_D n_row n_z Δr³) = {p.get('mass_flux') or math.nan:g} "
        f"· {p['interval']:g} / ({p['rho_dust']:g} · {g['n_row']} · {g['sheet_layers']} · "
        f"{g['dr']:.5g}³) (docs/model.md §5.5). The grid diagnostics of the 3D run (vortices, "
        "rms, symmetry) use the liquid of the slab |z − z_sheet| < 2h, the counterpart of "
        "the 2D curtain plane; the dotted line is the span-averaged rms"
        + (" (equal here: the span is at most 4h, so the slab is all of it)"
           if g["span"] <= 4 * g["h"] + 1e-12 else "")
        + f". Periodic in z, the tank holds a row of sheets {g['span']:.4g} m apart: per "
        f"metre of depth {cc.injected_flux(p) / g['span']:.3g} kg/(m s), "
        f"{cc.injected_flux(p) / g['span'] / FLUX_2D['matched']:.2g} times the matched 2D "
        "flux per metre. Measured flux: the "
        "slope of the dust mass more than 0.1 m below the surface, from 0.5 s after the "
        "first grain crosses that plane to the end of the run. Beside it the 2D curtains at "
        "the experiment's 148 g/s per metre of depth and at ten times it (θ_D = 0.00176 and "
        "0.0176 at L/h = 64; θ_D scales as 1/Δr, so 0.00088 and 0.0088 at L/h = 32), at the "
        "3D run's resolution first.")
    text = f"<p>{_stir_sentence(r3, same)}</p>" if same else ""
    extra = (f'<img src="{side}" alt="3D curtain side view">' if side else "") + text \
        + table(rows, list(rows[0]))
    return [section(TITLE, figs[0], caption, extra)]
