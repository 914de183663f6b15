"""The figures of the report, drawn from run folders read back (:class:`Loaded`); each
returns the file name of its PNG, written next to ``index.html``."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from sphval import analytic
from sphval.report.runs import Loaded


def save_figure(path: Path) -> str:
    """Save the current matplotlib figure to ``path`` (tight layout, 110 dpi or
    ``SPHVAL_REPORT_DPI``), close it and return its file name."""
    plt.tight_layout()
    plt.savefig(path, dpi=int(os.environ.get("SPHVAL_REPORT_DPI", "110")))
    plt.close()
    return path.name


#: style of each set of the accuracy-for-cost figure: (marker, colour, line style)
COST_STYLES: dict[str, tuple[str, str, str]] = {
    "paper": ("o", "C0", "-"), "consistent": ("s", "C2", "-"), "speeds": ("^", "C1", ":")}


def cost_figure(sets: dict[str, tuple[str, list[Loaded]]], out: Path
                ) -> tuple[str, dict[str, float], list[dict[str, Any]]]:
    """Error to v_ref and oscillation amplitude against wall time (log-log), Pareto front,
    and the observed convergence order of the error in dr of each resolution ladder.

    ``sets``: label -> (kind, runs); kind ``"paper"`` or ``"consistent"`` (a resolution
    ladder with that coupling form, its points labelled by rows) or ``"speeds"`` (the
    sound speeds, labelled by s), each kind drawn with its own marker and colour
    (:data:`COST_STYLES`).  Returns the file name, the order of each ladder by label
    (least-squares slope of log|error| against log dr; NaN with fewer than two rungs), and
    one point per run (set, form, rows, s, wall, err, amp, dr)."""
    pts = []
    for label, (kind, group) in sets.items():
        for r in group:
            p = r.scene.get("parameters", {})
            pts.append({"set": label, "kind": kind,
                        "form": p.get("coupling_form", "paper"),
                        "rows": p.get("rows"), "s": p.get("sound_speed"),
                        "wall": r.summary["wall_time_s"],
                        "err": abs(r.metrics.get("rel_error", math.nan)),
                        "amp": r.metrics.get("oscillation_amplitude", math.nan),
                        "dr": r.summary["dr"]})
    fig = plt.figure(figsize=(10, 4.8))
    grid = fig.add_gridspec(2, 2, height_ratios=(0.14, 1.0))
    legend_ax = fig.add_subplot(grid[0, :])
    axes = [fig.add_subplot(grid[1, 0]), fig.add_subplot(grid[1, 1])]
    for ax, key, lab in ((axes[0], "err", "|mean v_dust - v_ref| / |v_ref|"),
                         (axes[1], "amp", "oscillation amplitude")):
        for label, (kind, _) in sets.items():
            sel = sorted((q for q in pts if q["set"] == label), key=lambda q: q["wall"])
            if not sel:
                continue
            marker, colour, ls = COST_STYLES.get(kind, ("x", "C3", "-"))
            ax.loglog([q["wall"] for q in sel], [q[key] for q in sel], marker=marker,
                      color=colour, ls=ls, mfc="none" if kind == "consistent" else colour,
                      label=label)
            for q in sel:
                # runs the sets share sit at one point: the paper's ladder labels above
                # it, the consistent ladder below right, the sound speeds below left
                text, xy = {"paper": (f"{q['rows']} rows", (4, 4)),
                            "consistent": (f"{q['rows']} rows", (4, -10)),
                            }.get(kind, (f"s={q['s']:g}", (-30, -10)))
                ax.annotate(text, (q["wall"], q[key]), xytext=xy, color=colour,
                            textcoords="offset points", fontsize=7)
        front = pareto([(q["wall"], q[key]) for q in pts])
        if front:
            ax.loglog(*zip(*front, strict=True), "k--", lw=1, label="Pareto front")
        ax.set_xlabel("wall time (s)")
        ax.set_ylabel(lab)
        _log_ticks(ax)
    # one legend above both panels, clear of the points
    legend_ax.axis("off")
    legend_ax.legend(*axes[0].get_legend_handles_labels(), loc="center", ncol=2, fontsize=7,
                     frameon=False)
    name = save_figure(out / "cost.png")
    orders: dict[str, float] = {}
    for label, (kind, _) in sets.items():
        if kind == "speeds":
            continue
        lad = sorted([q for q in pts if q["set"] == label and q["err"] > 0],
                     key=lambda q: q["dr"])
        orders[label] = math.nan
        if len(lad) >= 2:
            orders[label] = float(np.polyfit(np.log([q["dr"] for q in lad]),
                                             np.log([q["err"] for q in lad]), 1)[0])
    return name, orders, pts


def _log_ticks(ax: Any) -> None:
    """Log axes with at most a few labelled ticks (1, 2, 5 per decade, no minor labels), so
    labels of a narrow range do not overlap."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0), numticks=8))
        axis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:.3g}"))
        axis.set_minor_formatter(NullFormatter())
    ax.tick_params(labelsize=7)


def pareto(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Points not dominated in (cost, error), sorted by cost."""
    pts = sorted(p for p in points if all(map(math.isfinite, p)))
    front: list[tuple[float, float]] = []
    for c, e in pts:
        if not front or e < front[-1][1]:
            front.append((c, e))
    return front


def hydrostatic_figure(r: Loaded, out: Path, name: str = "hydrostatic.png") -> str:
    """Pressure of every particle against the exact Tait profile (docs/model.md §6.3)."""
    t, snap = r.snapshot_liquid()
    liq = r.scene["liquid"]
    surface = r.metrics.get("surface", math.nan)
    y = np.linspace(0, surface, 200)
    p_ex, _ = analytic.tait_hydrostatic(y, surface, rho0=liq["rho0"], s=liq["sound_speed"],
                                       gamma=liq["gamma"])
    plt.figure(figsize=(5, 4))
    plt.plot(snap["pressure"], snap["y"], ".", ms=2, alpha=0.4, label=f"SPH, t = {t:g} s")
    plt.plot(p_ex, y, "k-", lw=1, label="exact Tait hydrostatics")
    plt.xlabel("p (Pa)")
    plt.ylabel("y (m)")
    plt.legend()
    return save_figure(out / name)


def dam_break_figure(runs: Sequence[Loaded], out: Path, name: str = "dam_break.png") -> str:
    """Front Z(T) against Martin & Moyce (1952), each run labelled by its dimension and
    spacing."""
    plt.figure(figsize=(5, 4))
    te, ze = analytic.martin_moyce_front()
    plt.plot(te, ze, "ks", mfc="none", label="Martin & Moyce 1952")
    for r in runs:
        a = r.metrics.get("column_width", math.nan)
        ts = r.timeseries
        dr = r.scene["numerics"]["dr"]
        plt.plot(ts.t * math.sqrt(2 * analytic.G / a), ts.front / a, "-",
                 label=f"SPH {r.scene['domain']['dim']}D, dr = a/{a / dr:.0f}")
    plt.xlabel("T = t sqrt(2g/a)")
    plt.ylabel("Z = x_front / a")
    plt.xlim(0, 3.5)
    plt.ylim(1, 4.5)
    plt.legend()
    return save_figure(out / name)


def _settled_range(t: np.ndarray, y: np.ndarray, t0: float, ref: float | None
                   ) -> tuple[float, float]:
    """y-range that shows the settled signal (t >= t0) and the reference, 15 % margin."""
    sel = y[(t >= t0) & np.isfinite(y)]
    vals = [*([float(sel.min()), float(sel.max())] if sel.size else []),
            *([ref] if ref is not None and math.isfinite(ref) else [])]
    if not vals:
        return -1.0, 1.0
    lo, hi = min(vals), max(vals)
    pad = 0.15 * (hi - lo) or 0.05 * abs(hi) or 1e-6
    return lo - pad, hi + pad


def settling_figure(runs: dict[str, Loaded], v_ref: float | None, out: Path, name: str,
                    title: str) -> str:
    """Mean dust vertical velocity against time, one panel per run so no curve hides
    another: against ``v_ref`` (dashed), or, with ``v_ref=None``, each run's v_dust over its
    own v_ref (metric ``v_ref``).  The y-range of each panel shows the settled signal
    (t >= the run's settled-window start); a start-up transient beyond it is marked by its
    extreme value written in the panel."""
    n = max(len(runs), 1)
    _, axes = plt.subplots(n, 1, figsize=(7, 1.5 + 1.45 * n), sharex=True, squeeze=False)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, (ax, (label, r)) in enumerate(zip(axes[:, 0], runs.items(), strict=False)):
        ts = r.timeseries
        t, y = ts.t.to_numpy(), ts.v_dust.to_numpy()
        ref = v_ref
        if v_ref is None:
            scale = float(r.metrics.get("v_ref", math.nan))
            y, ref = y / scale, 1.0
        t0 = float(r.metrics.get("window_start", 0.2 * (t.max() if t.size else 0.0)))
        lo, hi = _settled_range(t, y, t0, ref)
        ax.plot(t, y, lw=0.8, color=colours[k % len(colours)], label=label)
        ax.axhline(ref, color="k", ls="--", lw=0.8)
        ax.axvline(t0, color="0.75", lw=0.6)
        ax.set_ylim(lo, hi)
        outside = y[(y < lo) | (y > hi)]
        if outside.size:
            ext = outside[np.argmax(np.abs(outside - ref))]
            ax.text(0.99, 0.06, f"start-up reaches {ext:.4g}", transform=ax.transAxes,
                    ha="right", fontsize=7, color="0.3")
        ax.legend(loc="upper right", fontsize=7)
        ax.tick_params(labelsize=7)
        ax.set_ylabel("v_dust / v_ref" if v_ref is None else "v_y (m/s)", fontsize=7)
    axes[-1, 0].set_xlabel("t (s)")
    ref_text = ("dashed: 1 (each run's v_ref)" if v_ref is None
                else f"dashed: v_ref = {v_ref:.5f} m/s")
    axes[0, 0].set_title(f"{title}: mean dust v_y\n{ref_text}; grey line: settled window start",
                         fontsize=8)
    return save_figure(out / name)


def middle_row_figure(r: Loaded, v_ref: float, out: Path) -> str:
    """Middle dust row velocity with the moments it passes through a liquid row."""
    ts = r.timeseries
    off = ts["mid_row_offset"].to_numpy()
    t = ts["t"].to_numpy()
    cross = t[1:][(np.sign(off[1:]) != np.sign(off[:-1])) & (np.abs(off[1:]) < 0.25)]
    plt.figure(figsize=(7, 4))
    plt.plot(t, ts["v_dust_mid"], lw=0.8, label="middle dust row")
    for c in cross:
        plt.axvline(c, color="0.7", lw=0.6)
    plt.axhline(v_ref, color="k", ls="--", lw=1, label="v_ref")
    plt.ylim(1.3 * v_ref, 0.7 * v_ref)
    plt.xlabel("t (s)")
    plt.ylabel("v_y (m/s)")
    plt.legend(fontsize=8)
    return save_figure(out / "middle_row.png")


def profiles_figure(free: Loaded, lid: Loaded, out: Path) -> str:
    """Liquid velocity profiles v_L(y), free surface against closed box."""
    _, axes = plt.subplots(1, 2, figsize=(8, 4), sharey=True)
    for ax, (label, r) in zip(axes, (("free surface", free), ("closed box (lid)", lid)),
                              strict=True):
        for t, df in sorted(r.profiles.items()):
            ax.plot(df.v * 1e3, df.y, lw=0.8, label=f"t = {t:g} s")
        ax.axvline(analytic.settling_velocity(0.02).v_liquid * 1e3, color="k", ls="--", lw=0.8)
        ax.set_title(label)
        ax.set_xlabel("v_L (mm/s)")
        ax.set_xlim(-3, 4)
    axes[0].set_ylabel("y (m)")
    axes[1].legend(fontsize=7)
    return save_figure(out / "profiles.png")
