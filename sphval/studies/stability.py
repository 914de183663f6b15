"""Stability maps of the drag time integration (issue 7; docs/model.md §3.5, §6.5, §6.6, §7.1,
§10 item 1).

For each case (DUSTYBOX, sedimentation), drag integration (explicit, implicit), step ratio
dt/t_rel on a log grid and dust volume fraction θ_D, one short run with the time step
*forced*: dt is set through ``dt_max`` and every other limit of §7.1 is opened as far as the
core allows (C_cfl = C_force = 1 and, for explicit drag, C_drag at its largest accepted
value), so that explicit drag is not rescued by its dt_drag = C_d t_rel limit.  Each run is
classified

* ``stable``: no run-time fault, every sample finite, no growth;
* ``unstable``: a fault of the core's run-time checks, a non-finite value, or growth
  (DUSTYBOX: the slip |Δu| rises above its initial value — the kinetic energy of relative
  motion increases, §10 item 1; sedimentation: the deviation |v_dust − v_ref| over the last
  quarter of the run is more than twice that over the first quarter);
* ``not-forced``: the core kept dt below the requested value (its explicit drag limit
  dt ≤ C_drag t_rel at the largest C_drag it accepts, or a pair t_rel shorter than the
  analytical one), so the cell does not show what it is meant to show;
  not run when that is known in advance (explicit drag with dt/t_rel > C_drag).

and gets its error to the analytical solution of :mod:`sphval.analytic`:

* DUSTYBOX (§6.5, constant K, exact Δu = Δu0 exp(−t/t_rel)): the largest
  |Δu_SPH − Δu_exact| / |Δu0| over every step of the run;
* sedimentation (§4.5): |mean settled v_dust − v_ref| / |v_ref| over the settled window
  (:func:`sphval.cases.sedimentation.analyse`), v_ref from
  :func:`sphval.analytic.settling_velocity`.

DUSTYBOX varies K at a fixed dt (t_rel = ρ̂_L ρ̂_D / (K (ρ̂_L + ρ̂_D)), §3.5); the
sedimentation map keeps the acoustic step dt = 0.25 h/s of a small column and varies the
grain diameter so that t_rel of the settled layer (the analytical one, at the terminal slip)
is dt / (dt/t_rel).
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import subprocess
import time
import traceback
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from sphval import __version__, analytic
from sphval.api import prepare
from sphval.cases import get_case
from sphval.cases.sedimentation import reference
from sphval.core import DIAG_COLUMNS, CoreConfig, Simulation, SphvalError, UnstableError
from sphval.model import build
from sphval.model.refdata import reference_dir
from sphval.run import run_scene
from sphval.studies.executor import run_tasks

ROOT = Path(__file__).resolve().parents[2]
REFERENCE_DIR = reference_dir("stability")
CSV_NAME, PNG_NAME, META_NAME = "stability.csv", "stability.png", "metadata.json"

CASES = ("dustybox", "sedimentation")
INTEGRATIONS = ("explicit", "implicit")
COLUMNS = ("case", "integration", "dt_over_trel", "theta_d", "stable", "status", "error",
           "reason", "wall_s", "dt_over_trel_min", "steps", "param", "ref_scale")
STATUSES = ("stable", "unstable", "not-forced", "failed")

#: DUSTYBOX set-up (§6.5): material densities, initial velocities, lattice, fixed dt
RHO_L, RHO_D = 1000.0, 2650.0
U_L0, U_D0 = 0.1, 0.0
DUSTYBOX_N, DUSTYBOX_BOX = 12, 8.0
DUSTYBOX_DT = 1.0e-3
#: DUSTYBOX run length: at least this many steps and this many t_rel
MIN_STEPS, MIN_TREL = 20, 5.0
#: growth tolerance of the DUSTYBOX slip (relative to |Δu0|)
GROWTH_TOL = 1e-6
#: sedimentation growth factor of the late deviation over the early one
GROWTH_FACTOR = 2.0
#: a step shorter than (1 - FORCED_RTOL) x the requested dt means dt was not forced
FORCED_RTOL = 1e-6
CLASSIFICATION = (
    "stable: no run-time fault, every sample finite, no growth (DUSTYBOX: |du| never above "
    f"(1 + {GROWTH_TOL:g}) |du0|; sedimentation: max |v_dust - v_ref| over the last quarter "
    f"of the run at most {GROWTH_FACTOR:g} x that over the first quarter); unstable: a "
    "fault, a non-finite value or growth; not-forced: the core kept dt below the requested "
    "value. error: DUSTYBOX max_t |du - du_exact| / |du0|; sedimentation |mean settled "
    "v_dust - v_ref| / |v_ref|")
#: the sedimentation column of the map (small: rows over H = 1 m, short t_end)
SED_ROWS, SED_T_END, SED_CFL = 40, 1.0, 0.25


@dataclass(frozen=True)
class Grid:
    """The cells of a map: the Cartesian product of cases, integrations, dt/t_rel and
    θ_D (θ_D per case), plus the sedimentation column used."""

    ratios: tuple[float, ...] = (0.03, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1000.0)
    theta: dict[str, tuple[float, ...]] = field(default_factory=lambda: {
        "dustybox": (0.001, 0.003, 0.01, 0.03, 0.1, 0.3),
        # Wen-Yu branch of the paper's Gidaspow law (θ_L >= 0.8, docs/model.md §3.1, §4.5)
        "sedimentation": (0.005, 0.01, 0.02, 0.05, 0.1, 0.2)})
    cases: tuple[str, ...] = CASES
    integrations: tuple[str, ...] = INTEGRATIONS
    sed_rows: int = SED_ROWS
    sed_t_end: float = SED_T_END

    def cells(self) -> list[Cell]:
        """Every cell, in a fixed order (case, integration, θ_D, dt/t_rel)."""
        return [Cell(c, i, float(r), float(t)) for c in self.cases for i in self.integrations
                for t in self.theta[c] for r in self.ratios]

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly description (for metadata.json)."""
        return json.loads(json.dumps(asdict(self)))


DEFAULT_GRID = Grid()
QUICK_GRID = Grid(ratios=(0.1, 1.0, 10.0, 100.0, 1000.0),
                  theta={"dustybox": (0.01, 0.3), "sedimentation": (0.02, 0.2)})


@dataclass(frozen=True)
class Cell:
    """One run of the map."""

    case: str
    integration: str
    dt_over_trel: float
    theta_d: float


# --------------------------------------------------------------------------------------
# what the core lets us force
# --------------------------------------------------------------------------------------

_C_DRAG_MAX: float | None = None


def max_c_drag() -> float:
    """The largest C_drag (dt_drag = C_drag t_rel, docs/model.md §7.1) the core accepts:
    ``inf`` if it lets the explicit drag limit be switched off, else 1.0 (a core whose
    range is (0, 1])."""
    global _C_DRAG_MAX
    if _C_DRAG_MAX is None:
        try:
            Simulation(CoreConfig(dim=2, h=0.1, lo=(0, 0), hi=(1, 1), effects=("drag",),
                                  c_drag=math.inf), threads=1)
            _C_DRAG_MAX = math.inf
        except SphvalError:
            _C_DRAG_MAX = 1.0
    return _C_DRAG_MAX


def can_force(cell: Cell) -> bool:
    """False when the core would cut dt of this cell (explicit drag, dt/t_rel > C_drag)."""
    return cell.integration == "implicit" or cell.dt_over_trel <= max_c_drag() * (1 + 1e-12)


# --------------------------------------------------------------------------------------
# classification (pure functions of the sampled values: unit-tested on their own)
# --------------------------------------------------------------------------------------


def classify_dustybox(du: Sequence[float] | np.ndarray, du_exact: Sequence[float] | np.ndarray,
                      du0: float, fault: str | None = None) -> tuple[str, float, str]:
    """(status, error, reason) of a DUSTYBOX run from its slip after every step.

    ``du``: the SPH slip Δu = ⟨u_L⟩ − ⟨u_D⟩ after each step; ``du_exact``: the exact slip
    at the same times (docs/model.md §6.5); ``du0``: the initial slip.  Error: the largest
    |Δu − Δu_exact| / |Δu0|.  Unstable: a fault, a non-finite slip, or |Δu| above
    (1 + :data:`GROWTH_TOL`) |Δu0| (the relative kinetic energy grew, §10 item 1).
    """
    d = np.asarray(du, dtype=float)
    e = np.asarray(du_exact, dtype=float)
    scale = abs(du0)
    finite = bool(np.all(np.isfinite(d))) and d.size > 0
    error = float(np.max(np.abs(d - e)) / scale) if finite else math.nan
    if fault:
        return "unstable", error, f"run-time fault: {fault}"
    if not finite:
        k = int(np.argmin(np.isfinite(d))) if d.size else 0
        return "unstable", math.nan, f"non-finite slip at step {k + 1}"
    peak = float(np.max(np.abs(d)))
    if peak > (1.0 + GROWTH_TOL) * scale:
        k = int(np.argmax(np.abs(d)))
        return "unstable", error, (f"slip grew: |du| = {peak / scale:.3g} |du0| at step "
                                   f"{k + 1}")
    return "stable", error, ""


def classify_sedimentation(t: Sequence[float] | np.ndarray, v_dust: Sequence[float] | np.ndarray,
                           v_ref: float, rel_error: float | None, fault: str | None = None
                           ) -> tuple[str, float, str]:
    """(status, error, reason) of a sedimentation run from its sampled mean v_dust(t).

    Error: |rel_error| of the mean settled v_dust to v_ref (docs/model.md §4.5, §4.6).
    Unstable: a fault, a non-finite sample or error, or growth: the largest
    |v_dust − v_ref| over the last quarter of the run above :data:`GROWTH_FACTOR` times
    that over the first quarter (which starts at |v_ref|: the layer starts at rest).
    """
    tt = np.asarray(t, dtype=float)
    v = np.asarray(v_dust, dtype=float)
    err = abs(rel_error) if rel_error is not None else math.nan
    if fault:
        return "unstable", math.nan, f"run-time fault: {fault}"
    if v.size < 4 or not np.all(np.isfinite(v)) or not math.isfinite(err):
        return "unstable", math.nan, "non-finite dust velocity or error"
    t0, t1 = float(tt[0]), float(tt[-1])
    q = 0.25 * (t1 - t0)
    early = np.abs(v[tt <= t0 + q] - v_ref).max()
    late = np.abs(v[tt >= t1 - q] - v_ref).max()
    if late > GROWTH_FACTOR * early:
        return "unstable", err, (f"growth: late |v_dust - v_ref| = {late:.3g} m/s > "
                                 f"{GROWTH_FACTOR:g} x early {early:.3g} m/s")
    return "stable", err, ""


def _forced(dts: np.ndarray, dt: float) -> tuple[bool, float]:
    lo = float(np.min(dts)) if dts.size else math.nan
    return bool(dts.size and lo >= (1.0 - FORCED_RTOL) * dt), lo / dt


# --------------------------------------------------------------------------------------
# the runs
# --------------------------------------------------------------------------------------


def dustybox_k(ratio: float, theta_d: float, dt: float = DUSTYBOX_DT) -> float:
    """Constant K giving t_rel = dt / ratio (docs/model.md §3.5) for the DUSTYBOX at θ_D."""
    rl, rd = (1.0 - theta_d) * RHO_L, theta_d * RHO_D
    return rl * rd / ((rl + rd) * (dt / ratio))


#: the column of the step size in Simulation.advance_array's diagnostics
_DIAG_DT = DIAG_COLUMNS.index("dt")


def run_dustybox(cell: Cell) -> dict[str, Any]:
    """One DUSTYBOX cell: a uniform periodic lattice of liquid (θ_L = 1 − θ_D, u = U_L0)
    and dust (ρ̂_D = θ_D ρ_D, at rest), drag only (constant K), dt forced."""
    td, ratio = cell.theta_d, cell.dt_over_trel
    dt = DUSTYBOX_DT
    k = dustybox_k(ratio, td, dt)
    rl, rd = (1.0 - td) * RHO_L, td * RHO_D
    t_rel = analytic.relaxation_time(rl, rd, k)
    n, box = DUSTYBOX_N, DUSTYBOX_BOX
    dr = box / n
    cfg = CoreConfig(dim=2, h=2 * dr, lo=(0, 0), hi=(box, box), periodic=(True, True, False),
                     gravity=(0, 0, 0), effects=("drag",), drag_law="constant", drag_k=k,
                     drag_implicit=cell.integration == "implicit", c_cfl=1.0, c_force=1.0,
                     c_drag=max_c_drag(),
                     dt_max=dt, rho_dust=RHO_D)
    sim = Simulation(cfg, threads=1)
    g = (np.arange(n) + 0.5) * dr
    x, y = (a.ravel() for a in np.meshgrid(g, g))
    sim.add("liquid", x=x, y=y, vx=U_L0, mass=rl * dr * dr, rhohat=rl, theta=1.0 - td)
    sim.add("dust", x=(x + 0.5 * dr) % box, y=(y + 0.5 * dr) % box, vx=U_D0,
            mass=rd * dr * dr, rhohat=rd)
    steps = max(MIN_STEPS, math.ceil(MIN_TREL / ratio))
    du, times, dts = [], [], []
    fault = None
    for s in range(1, steps + 1):
        try:
            diag = sim.advance_array(s * dt * (1 + 1e-9), max_steps=1)  # one step
        except UnstableError as exc:
            fault = str(exc)
            break
        dts.extend(diag[:, _DIAG_DT].tolist())
        times.append(sim.time)
        du.append(float(sim.get("liquid", "vx").mean() - sim.get("dust", "vx").mean()))
    ul, ud = analytic.dustybox_constant_k(np.asarray(times), rl, rd, U_L0, U_D0, k)
    status, error, reason = classify_dustybox(du, np.asarray(ul) - np.asarray(ud),
                                              U_L0 - U_D0, fault)
    forced, lo = _forced(np.asarray(dts), dt)
    if status == "stable" and not forced:
        status, reason = "not-forced", f"the core cut dt to {lo:.3g} x the requested dt"
    return {"status": status, "error": error, "reason": reason, "steps": len(dts),
            "dt_over_trel_min": lo * dt / t_rel, "param": k, "ref_scale": abs(U_L0 - U_D0)}


def sedimentation_dt(rows: int = SED_ROWS, height: float = 1.0, s: float = 32.0) -> float:
    """The forced step of the sedimentation map: the acoustic dt = 0.25 h/s (§7.1)."""
    return SED_CFL * 2.0 * height / rows / s


def grain_for_ratio(ratio: float, theta_d: float, dt: float) -> float:
    """Grain diameter whose settled-layer t_rel (docs/model.md §3.5, §4.5, paper's Gidaspow
    law at the terminal slip) is dt / ratio."""
    from scipy.optimize import brentq

    target = dt / ratio

    def f(log_d: float) -> float:
        return math.log(analytic.settling_velocity(theta_d, d_p=math.exp(log_d)).t_rel / target)

    return math.exp(brentq(f, math.log(1e-8), math.log(1e-1), xtol=1e-12))


def run_sedimentation(cell: Cell, rows: int = SED_ROWS, t_end: float = SED_T_END
                      ) -> dict[str, Any]:
    """One sedimentation cell: the constant-mass column (``rows`` over H = 1 m, to
    ``t_end``) with the grain of :func:`grain_for_ratio` and dt forced to the acoustic
    step."""
    dt = sedimentation_dt(rows)
    d_p = grain_for_ratio(cell.dt_over_trel, cell.theta_d, dt)
    scene = prepare("sedimentation", {
        "rows": rows, "t_end": t_end, "theta_d": cell.theta_d, "grain_diameter": d_p,
        "drag_integration": cell.integration, "cfl": 1.0, "numerics.dt_max": dt,
        "output_interval": 0.005})
    built = build(scene, 1, {"c_force": 1.0, "c_drag": max_c_drag()})
    case = get_case("sedimentation")
    result = run_scene(scene, threads=1, probes=case.probes(dict(scene)), built=built)
    ref = case_reference(scene)
    fault = result.summary["reason"] if result.summary["status"] != "ok" else None
    metrics = case.analyse(result) if fault is None else {}
    ts = result.timeseries
    status, error, reason = classify_sedimentation(
        ts["t"].to_numpy(), ts["v_dust"].to_numpy(), ref.v_dust, metrics.get("rel_error"),
        fault)
    forced, lo = _forced(result.steps["dt"].to_numpy(), dt)
    if status == "stable" and not forced:
        status, reason = "not-forced", f"the core cut dt to {lo:.3g} x the requested dt"
    return {"status": status, "error": error, "reason": reason,
            "steps": int(result.summary["steps"]), "dt_over_trel_min": lo * dt / ref.t_rel,
            "param": d_p, "ref_scale": abs(ref.v_dust)}


def case_reference(scene: dict[str, Any]) -> Any:
    """v_ref and t_rel of §4.5 for a prepared sedimentation scene."""
    return reference(scene["parameters"])


def run_cell(cell: Cell, grid: Grid = DEFAULT_GRID) -> dict[str, Any]:
    """Run and classify one cell; never raises (an exception is a ``failed`` row)."""
    row: dict[str, Any] = {"case": cell.case, "integration": cell.integration,
                           "dt_over_trel": cell.dt_over_trel, "theta_d": cell.theta_d}
    t0 = time.perf_counter()
    if not can_force(cell):
        row.update({"status": "not-forced", "error": math.nan, "steps": 0,
                    "dt_over_trel_min": math.nan, "param": math.nan, "ref_scale": math.nan,
                    "reason": f"not run: the core limits explicit dt to C_drag t_rel with "
                              f"C_drag <= {max_c_drag():g}"})
    else:
        try:
            if cell.case == "dustybox":
                row.update(run_dustybox(cell))
            elif cell.case == "sedimentation":
                row.update(run_sedimentation(cell, grid.sed_rows, grid.sed_t_end))
            else:
                raise ValueError(f"unknown case {cell.case!r}: allowed {', '.join(CASES)}")
        except Exception as exc:  # recorded as a failed cell, the map goes on
            row.update({"status": "failed", "error": math.nan, "steps": 0,
                        "dt_over_trel_min": math.nan, "param": math.nan,
                        "ref_scale": math.nan,
                        "reason": f"{type(exc).__name__}: {exc} "
                                  f"{traceback.format_exc(limit=2)!r}"})
    row["wall_s"] = time.perf_counter() - t0
    return row


def to_frame(rows: Iterable[dict[str, Any]]) -> pd.DataFrame:
    """The map's DataFrame of classified cell rows: columns :data:`COLUMNS`, ``stable``
    a nullable boolean (NA for cells neither stable nor unstable)."""
    df = pd.DataFrame(list(rows))
    df["stable"] = pd.array([True if s == "stable" else False if s == "unstable" else None
                             for s in df["status"]], dtype="boolean")
    return df[list(COLUMNS)]


def long_cell(cell: Cell) -> bool:
    """Whether a cell is one of the map's long runs (the sedimentation cells), which a
    pool should start first."""
    return cell.case == "sedimentation"


def map_tasks(grid: Grid) -> list[tuple[Cell, Grid]]:
    """The arguments of :func:`run_cell` for every cell of ``grid``, in the grid's order,
    with :func:`max_c_drag` asked of the core once here (before a pool forks)."""
    max_c_drag()
    return [(c, grid) for c in grid.cells()]


def stability_map(grid: Grid = DEFAULT_GRID, *, workers: int | None = None,
                  progress: bool = False) -> pd.DataFrame:
    """Compute the map: one classified run per cell of ``grid``.

    Returns a DataFrame with columns :data:`COLUMNS` (``case``, ``integration``,
    ``dt_over_trel``, ``theta_d``, ``stable`` (True / False / NA when not forced or
    failed), ``status`` (:data:`STATUSES`), ``error`` (to the analytical solution, see the
    module docstring), ``reason``, ``wall_s``, the smallest dt/t_rel actually taken,
    ``steps``, ``param`` (K in kg/(m³ s) for DUSTYBOX, the grain diameter in m for
    sedimentation) and ``ref_scale`` (the error's denominator: |Δu0| or |v_ref|, m/s)),
    in the order of :meth:`Grid.cells`.  Cells run in local worker
    processes (:func:`sphval.studies.executor.run_tasks`, one OpenMP thread each);
    ``workers=1`` runs them in this process.  Results do not depend on ``workers``.
    """
    tasks = map_tasks(grid)
    rows = run_tasks(run_cell, tasks, workers=workers, progress=progress, unit="cell",
                     inline=True, first=lambda k: long_cell(tasks[k][0]))
    return to_frame(rows)


# --------------------------------------------------------------------------------------
# summaries, reference comparison, files
# --------------------------------------------------------------------------------------


def _runs_of(flags: list[bool], ratios: list[float]) -> list[tuple[float, float]]:
    out: list[tuple[float, float]] = []
    start = None
    for k, ok in enumerate(flags):
        if ok and start is None:
            start = k
        if (not ok or k == len(flags) - 1) and start is not None:
            end = k if ok else k - 1
            out.append((ratios[start], ratios[end]))
            start = None
    return out


def _fmt_range(runs: list[tuple[float, float]]) -> str:
    if not runs:
        return "none"
    return ", ".join(f"{a:g}" if a == b else f"{a:g}–{b:g}" for a, b in runs)


def summarise(df: pd.DataFrame, tol: float = 0.01) -> pd.DataFrame:
    """Per case × integration: the dt/t_rel grid values at which *every* θ_D of the map
    is stable with error ≤ ``tol`` (``within_tol``), stable (``stable``), not forced,
    unstable; and the same per θ_D (rows with ``theta_d`` set)."""
    out = []
    for (case, integ), g in df.groupby(["case", "integration"], sort=False):
        ratios = sorted(g["dt_over_trel"].unique())
        for theta in [None, *sorted(g["theta_d"].unique())]:
            sel = g if theta is None else g[g["theta_d"] == theta]
            ok_tol, ok_st, nf, un = [], [], [], []
            for r in ratios:
                c = sel[sel["dt_over_trel"] == r]
                st = c["status"]
                ok_st.append(bool((st == "stable").all()))
                ok_tol.append(bool((st == "stable").all() and (c["error"] <= tol).all()))
                nf.append(bool((st == "not-forced").any()))
                un.append(bool((st == "unstable").any()))
            out.append({"case": case, "integration": integ,
                        "theta_d": "all" if theta is None else f"{theta:g}",
                        "within_tol": _fmt_range(_runs_of(ok_tol, ratios)),
                        "stable": _fmt_range(_runs_of(ok_st, ratios)),
                        "unstable": _fmt_range(_runs_of(un, ratios)),
                        "not_forced": _fmt_range(_runs_of(nf, ratios)),
                        "error_max": float(sel.loc[sel["status"] == "stable", "error"].max())})
    return pd.DataFrame(out)


def compare(new: pd.DataFrame, ref: pd.DataFrame, *, rtol: float = 0.25,
            atol: float = 1e-3) -> list[str]:
    """Problems of ``new`` against the reference map: every reference cell that was
    stable and is now not stable (unstable, failed, or no longer forced), or whose error
    grew beyond ``(1 + rtol) error_ref + atol``.  Cells of ``ref`` missing in ``new`` are
    ignored (a subset may be recomputed); an empty list means no shrinkage."""
    key = ["case", "integration", "dt_over_trel", "theta_d"]
    m = ref.merge(new, on=key, how="inner", suffixes=("_ref", "_new"))
    problems = []
    for _, r in m.iterrows():
        if r["status_ref"] != "stable":
            continue
        where = (f"{r['case']} {r['integration']} dt/t_rel = {r['dt_over_trel']:g}, "
                 f"theta_D = {r['theta_d']:g}")
        if r["status_new"] != "stable":
            problems.append(f"{where}: stable in the reference, now {r['status_new']} "
                            f"({r['reason_new']})")
        elif not r["error_new"] <= (1 + rtol) * r["error_ref"] + atol:
            problems.append(f"{where}: error {r['error_new']:.4g} against {r['error_ref']:.4g} "
                            f"in the reference (allowed {(1 + rtol) * r['error_ref'] + atol:.4g})")
    return problems


def read_map(path: Path) -> pd.DataFrame:
    """A map CSV written by :func:`write_map` (``stable`` as a nullable boolean)."""
    df = pd.read_csv(path, keep_default_na=True)
    df["stable"] = df["stable"].astype("boolean")
    df["reason"] = df["reason"].fillna("")
    return df


def _commit() -> str:
    """HEAD of the source checkout, with ``-dirty`` when sphval/ or csrc/ have uncommitted
    changes ("unknown" outside a git checkout)."""
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True,
                              text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "sphval", "csrc"],
                               cwd=ROOT, capture_output=True, text=True, check=True).stdout
        return head + ("-dirty" if dirty.strip() else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def write_map(df: pd.DataFrame, out: Path, grid: Grid, command: str,
              wall_s: float, png: bool = True) -> dict[str, Any]:
    """Write ``out/stability.csv``, ``out/metadata.json`` (grid, commit, date, command,
    set-up) and (``png``) ``out/stability.png``; returns the metadata."""
    out.mkdir(parents=True, exist_ok=True)
    df.to_csv(out / CSV_NAME, index=False, float_format="%.10g")
    meta = {"sphval_version": __version__, "commit": _commit(),
            "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "command": command, "wall_s": round(wall_s, 1), "grid": grid.as_dict(),
            "c_drag_max": max_c_drag(), "dustybox": {
                "rho_l": RHO_L, "rho_d": RHO_D, "u_l0": U_L0, "u_d0": U_D0,
                "lattice": DUSTYBOX_N, "box": DUSTYBOX_BOX, "dt": DUSTYBOX_DT,
                "steps": f"max({MIN_STEPS}, ceil({MIN_TREL:g} / (dt/t_rel)))"},
            "sedimentation": {"rows": grid.sed_rows, "t_end": grid.sed_t_end,
                              "dt": sedimentation_dt(grid.sed_rows),
                              "drag_law": "gidaspow-paper", "variant": "constant-mass"},
            "classification": CLASSIFICATION}
    (out / META_NAME).write_text(json.dumps(meta, indent=1) + "\n")
    if png:
        plot_map(df, out / PNG_NAME)
    return meta


def plot_map(df: pd.DataFrame, path: Path) -> Path:
    """One panel per case × integration: dt/t_rel against θ_D; stable cells coloured by
    their error (log scale), unstable cells as red crosses, cells not forced grey."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    cases = [c for c in CASES if c in set(df["case"])]
    integs = [i for i in INTEGRATIONS if i in set(df["integration"])]
    fig, axes = plt.subplots(len(cases), len(integs), figsize=(5.0 * len(integs),
                                                                3.3 * len(cases) + 0.6),
                             squeeze=False, layout="constrained")
    err = df.loc[df["status"] == "stable", "error"]
    err = err[err > 0]
    lo = max(float(err.min()) if len(err) else 1e-6, 1e-8)
    hi = max(float(err.max()) if len(err) else 1.0, 10 * lo)
    norm = LogNorm(vmin=lo, vmax=hi)
    sc = None
    for a, case in enumerate(cases):
        for b, integ in enumerate(integs):
            ax = axes[a][b]
            g = df[(df["case"] == case) & (df["integration"] == integ)]
            st = g[g["status"] == "stable"]
            sc = ax.scatter(st["dt_over_trel"], st["theta_d"], c=st["error"].clip(lower=lo),
                            norm=norm, cmap="viridis", s=70, marker="o", edgecolors="k",
                            linewidths=0.4, label="stable (colour: error)")
            un = g[g["status"] == "unstable"]
            ax.scatter(un["dt_over_trel"], un["theta_d"], c="red", marker="x", s=60,
                       label="unstable")
            nf = g[g["status"].isin(["not-forced", "failed"])]
            ax.scatter(nf["dt_over_trel"], nf["theta_d"], facecolors="none",
                       edgecolors="0.6", marker="s", s=40,
                       label="not forced (core cuts dt) / failed")
            ok = st[st["error"] <= 0.01]
            ax.scatter(ok["dt_over_trel"], ok["theta_d"], facecolors="none", edgecolors="w",
                       marker="o", s=14, linewidths=0.8, label="error ≤ 1 %")
            ax.axvline(0.3, color="0.5", ls=":", lw=0.8,
                       label="dt = 0.3 t_rel (explicit limit, §7.1)")
            ax.set_xscale("log")
            ax.set_yscale("log")
            thetas = sorted(g["theta_d"].unique())
            ax.set_yticks(thetas, [f"{t:g}" for t in thetas])
            ax.minorticks_off()
            ax.set_xlabel("dt / t_rel")
            ax.set_ylabel("θ_D")
            ax.set_title(f"{'DUSTYBOX' if case == 'dustybox' else 'sedimentation'}, "
                         f"{integ} drag", fontsize=10)
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=3, fontsize=7)
    if sc is not None:
        fig.colorbar(sc, ax=axes.ravel().tolist(), label="error to the analytical solution")
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def read_metadata(folder: Path) -> dict[str, Any]:
    """``metadata.json`` of a map folder written by :func:`write_map` ({} if absent)."""
    path = folder / META_NAME
    return json.loads(path.read_text()) if path.exists() else {}


def reference_available() -> bool:
    """True when ``reference_data/stability/stability.csv`` exists."""
    return (REFERENCE_DIR / CSV_NAME).exists()


def load_reference() -> tuple[pd.DataFrame, dict[str, Any]]:
    """The stored map and its metadata."""
    return (read_map(REFERENCE_DIR / CSV_NAME),
            json.loads((REFERENCE_DIR / META_NAME).read_text()))
