"""The HTML report: what each validation shows, with figures, tables and the cost of every
result.

``make_report(out)`` runs the default job (liquid validations, the four sedimentation
variants at s = 32 m/s and the constant-mass variant at s = 16, 32, 64, 128 m/s), writes
PNG figures and a static ``index.html`` that opens without a server.  Each figure's caption
says what was run and what it shows.
"""

from __future__ import annotations

import html
import json
import math
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sphval import __version__, analytic  # noqa: E402
from sphval.api import prepare, run  # noqa: E402
from sphval.run import RunResult  # noqa: E402

SOUND_SPEEDS = (16.0, 32.0, 64.0, 128.0)
VARIANTS = ("constant-mass", "variable-mass", "closed-box", "theta-summation")


def _fig(path: Path) -> str:
    plt.tight_layout()
    plt.savefig(path, dpi=110)
    plt.close()
    return path.name


def _cost(r: RunResult) -> str:
    s = r.summary
    return (f"{s['wall_time_s']:.1f} s wall, {s['steps']} steps, "
            f"{s['particle_steps_per_s']:.3g} particle-steps/s, {s['threads']} thread(s)")


def hydrostatic_figure(r: RunResult, out: Path) -> str:
    """Pressure of every particle against the exact Tait profile (physics.md §6.3)."""
    t = max(r.snapshots)
    snap = r.snapshots[t]["liquid"]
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
    return _fig(out / "hydrostatic.png")


def dam_break_figure(runs: Sequence[RunResult], out: Path) -> str:
    """Front Z(T) against Martin & Moyce (1952)."""
    plt.figure(figsize=(5, 4))
    te, ze = analytic.martin_moyce_front()
    plt.plot(te, ze, "ks", mfc="none", label="Martin & Moyce 1952")
    for r in runs:
        a = r.metrics.get("column_width", math.nan)
        ts = r.timeseries
        dr = r.scene["numerics"]["dr"]
        plt.plot(ts.t * math.sqrt(2 * 9.81 / a), ts.front / a, "-",
                 label=f"SPH, dr = a/{a / dr:.0f}")
    plt.xlabel("T = t sqrt(2g/a)")
    plt.ylabel("Z = x_front / a")
    plt.xlim(0, 3.5)
    plt.ylim(1, 4.5)
    plt.legend()
    return _fig(out / "dam_break.png")


def settling_figure(runs: dict[str, RunResult], v_ref: float, out: Path, name: str,
                    title: str) -> str:
    """Mean dust vertical velocity against time for several runs, with v_ref."""
    plt.figure(figsize=(7, 4))
    for label, r in runs.items():
        ts = r.timeseries
        plt.plot(ts.t, ts.v_dust, lw=0.8, label=label)
    plt.axhline(v_ref, color="k", ls="--", lw=1, label=f"v_ref = {v_ref:.5f} m/s")
    plt.ylim(1.3 * v_ref, 0.7 * v_ref)
    plt.xlabel("t (s)")
    plt.ylabel("mean dust v_y (m/s)")
    plt.title(title)
    plt.legend(fontsize=8)
    return _fig(out / name)


def middle_row_figure(r: RunResult, v_ref: float, out: Path) -> str:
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
    return _fig(out / "middle_row.png")


def profiles_figure(free: RunResult, lid: RunResult, out: Path) -> str:
    """Liquid velocity profiles v_L(y), free surface against closed box."""
    fig, axes = plt.subplots(1, 2, figsize=(8, 4), sharey=True)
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
    return _fig(out / "profiles.png")


def _table(rows: list[dict[str, Any]], cols: list[str]) -> str:
    def fmt(v: Any) -> str:
        if isinstance(v, float):
            return f"{v:.4g}"
        return html.escape(str(v))

    head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
    body = "".join("<tr>" + "".join(f"<td>{fmt(r.get(c, ''))}</td>" for c in cols) + "</tr>"
                   for r in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _section(title: str, fig: str | None, caption: str, extra: str = "") -> str:
    img = f'<img src="{fig}" alt="{html.escape(title)}">' if fig else ""
    return (f"<section><h2>{html.escape(title)}</h2><figure>{img}<figcaption>"
            f"{caption}</figcaption></figure>{extra}</section>")


def make_report(out: Path, sweep_dir: Path | None = None, full: bool = False,
                threads: int | None = None) -> Path:
    """Run the default job and write ``out/index.html`` with its figures."""
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    sections: list[str] = []
    rows: list[dict[str, Any]] = []

    def record(label: str, r: RunResult) -> None:
        row = {"run": label, "status": r.summary["status"], "steps": r.summary["steps"],
               "wall s": r.summary["wall_time_s"],
               "particle-steps/s": r.summary["particle_steps_per_s"]}
        for k in ("v_dust_mean", "v_ref", "rel_error", "oscillation_amplitude",
                  "oscillation_period", "profile_rel_error_max", "front_rel_error_max",
                  "front_rel_error_max_shifted"):
            if k in r.metrics:
                row[k] = r.metrics[k]
        rows.append(row)

    # --- sedimentation: the four variants at s = 32 ---------------------------------
    variants = {v: run(prepare("sedimentation", {"variant": v}), threads=threads, raise_unstable=False)
                for v in VARIANTS}
    for v, r in variants.items():
        record(f"sedimentation {v}, s = 32", r)
    v_ref = variants["constant-mass"].metrics["v_ref"]
    fig1 = settling_figure(variants, v_ref, out, "variants.png",
                           "four model variants, s = 32 m/s")
    vt = [{"variant": v, "mean v_dust (m/s)": r.metrics.get("v_dust_mean", math.nan),
           "rel. error": r.metrics.get("rel_error", math.nan),
           "oscillation amplitude": r.metrics.get("oscillation_amplitude", math.nan),
           "period (s)": r.metrics.get("oscillation_period", math.nan), "min theta_L": r.metrics.get("theta_min", math.nan),
           "clamp events": r.metrics.get("clamp_events", math.nan), "cost": _cost(r)}
          for v, r in variants.items()]
    sections.append(_section(
        "1. Mean settling velocity of the four variants (s = 32 m/s)", fig1,
        "Quasi-2D sedimentation (physics.md §4, §11.1 defaults: H = 1 m, 100 rows, θ_D = 0.02 "
        "in 0.7H–0.9H, sand 0.26 mm, Gidaspow drag of the reference paper), run to 5 s for each "
        "variant. Shown: the mean vertical dust velocity v_dust(t) against the analytical "
        f"v_ref = {v_ref:.5f} m/s (§4.5, solved independently). Window of the metrics: "
        f"{variants['constant-mass'].metrics['window_start']:g}–5 s.",
        _table(vt, list(vt[0]))))

    # --- sound speeds ----------------------------------------------------------------
    speeds = {}
    for s in SOUND_SPEEDS:
        speeds[s] = variants["constant-mass"] if s == 32.0 else \
            run(prepare("sedimentation", {"sound_speed": s}), threads=threads, raise_unstable=False)
        if s != 32.0:
            record(f"sedimentation constant-mass, s = {s:g}", speeds[s])
    fig2 = settling_figure({f"s = {s:g} m/s": r for s, r in speeds.items()}, v_ref, out,
                           "sound_speeds.png", "constant-mass variant, four sound speeds")
    st = [{"s (m/s)": s, "oscillation amplitude": r.metrics.get("oscillation_amplitude", math.nan),
           "period (s)": r.metrics.get("oscillation_period", math.nan), "rel. error": r.metrics.get("rel_error", math.nan),
           "cost": _cost(r)} for s, r in speeds.items()]
    sections.append(_section(
        "2. Constant-mass variant at four sound speeds", fig2,
        "The constant-mass variant at s = 16, 32, 64 and 128 m/s, otherwise as in part 1. The "
        "reference paper observed that a larger s lowers the oscillation amplitude without "
        "changing its period; the table gives the measured amplitude (standard deviation over "
        "the window / |v_ref|) and the dominant period. Cost grows with s because dt ∝ 1/s.",
        _table(st, list(st[0]))))

    # --- middle row ------------------------------------------------------------------
    fig3 = middle_row_figure(variants["constant-mass"], v_ref, out)
    dr = variants["constant-mass"].scene["numerics"]["dr"]
    sections.append(_section(
        "3. Middle dust row and the liquid rows it passes", fig3,
        "Vertical velocity of the middle dust row (constant-mass, s = 32 m/s); grey lines mark "
        "the moments that row passes through a row of liquid particles (its height offset to "
        "the nearest liquid particle changes sign). Passing period Δr/|v_D| = "
        f"{dr / abs(v_ref):.3f} s; compare with the dominant oscillation period in part 1."))

    # --- profiles --------------------------------------------------------------------
    fig4 = profiles_figure(variants["constant-mass"], variants["closed-box"], out)
    sections.append(_section(
        "4. Liquid velocity profiles: free surface against closed box", fig4,
        "Horizontally averaged liquid vertical velocity v_L(y) at several times (bins of one "
        "spacing), constant-mass with a free surface (left) and closed by a lid (right). "
        "Dashed: the analytical counterflow inside the layer, v_L = θ_D w = "
        f"{analytic.settling_velocity(0.02).v_liquid * 1e3:.2f} mm/s."))

    # --- accuracy against cost ---------------------------------------------------------
    sections.append(_section(
        "5. Accuracy against cost", None,
        "Not in this report yet: the resolution ladder and the Pareto study are part of the "
        "sweep work (issue 5). Every run's cost is listed in the summary table (part 6)."))

    # --- liquid validations --------------------------------------------------------------
    hyd = run(prepare("hydrostatic"), threads=threads, raise_unstable=False)
    record("hydrostatic tank 2D", hyd)
    fig6a = hydrostatic_figure(hyd, out)
    dbs = [run(prepare("dam-break"), threads=threads, raise_unstable=False)]
    record("dam break a/40", dbs[0])
    if full:
        dbs.append(run(prepare("dam-break", {"numerics.dr": 0.05715 / 80}), threads=threads, raise_unstable=False))
        record("dam break a/80", dbs[1])
    fig6b = dam_break_figure(dbs, out)
    hm, dm = hyd.metrics, dbs[-1].metrics
    sections.append(_section(
        "6a. Hydrostatic tank", fig6a,
        f"2D tank 0.5 m × 0.5 m water, dr = 12.5 mm, s = 32 m/s, α = 0.01, run 2 s. Pressure "
        f"profile (layer mean) within {100 * hm['profile_rel_error_max']:.2f} % of the exact "
        f"Tait profile below the top 2h; largest particle error "
        f"{100 * hm['pressure_abs_error_over_bottom']:.2f} % of the bottom pressure; max |u| = "
        f"{100 * hm['umax_over_sqrt_gH']:.2f} % of √(gH); wall reflections "
        f"{hm['wall_reflections']:.0f}. Cost: {_cost(hyd)}."))
    sections.append(_section(
        "6b. Dam break against Martin & Moyce (1952)", fig6b,
        "Column a × 2a, a = 57.15 mm, s = 15 m/s, α = 0.05, δ-SPH (δ = 0.1). Largest front "
        f"error for Z ≥ 1.5: {100 * dm['front_rel_error_max']:.1f} % as run, "
        f"{100 * dm['front_rel_error_max_shifted']:.1f} % after a time shift of "
        f"ΔT = {dm['time_shift_T']:.2f} (the experiment's gate opening, physics.md §6.4). "
        f"Wall reflections {dm['wall_reflections']:.0f}. Cost: {_cost(dbs[-1])}."))
    cols = ["run", "status", "steps", "wall s", "particle-steps/s", "v_dust_mean", "v_ref",
            "rel_error", "oscillation_amplitude", "oscillation_period",
            "profile_rel_error_max", "front_rel_error_max", "front_rel_error_max_shifted"]
    sections.append(f"<section><h2>6c. Every run</h2>{_table(rows, cols)}</section>")
    total = time.perf_counter() - t0
    page = f"""<!doctype html><html><head><meta charset="utf-8">
<title>sphval report</title><style>
body {{ font-family: sans-serif; max-width: 1000px; margin: 2em auto; color: #222; }}
img {{ max-width: 100%; }} figcaption {{ font-size: 0.9em; color: #444; }}
table {{ border-collapse: collapse; font-size: 0.8em; margin: 1em 0; }}
td, th {{ border: 1px solid #ccc; padding: 2px 6px; text-align: right; }}
</style></head><body>
<h1>sphval report</h1>
<p>sphval {__version__}. Two-fluid SPH (water + dispersed sand) against analytical and
experimental references. Generated in {total:.0f} s on {threads or 'all'} thread(s).</p>
{''.join(sections)}
</body></html>"""
    path = out / "index.html"
    path.write_text(page)
    (out / "runs.json").write_text(json.dumps(rows, indent=1, default=str))
    return path
