"""Sweeps: the Cartesian product of parameter grids, every run independent.

Runs go through the studies' executor (:mod:`sphval.studies.executor`): local worker
processes by default (one per core, one OpenMP thread each), or a Dask distributed cluster
when a scheduler address is given, so the same sweep runs there.  Each
run writes its own folder (``runs/<id>/timeseries.csv``, ``summary.json``, ``profiles.csv``,
``snapshots.h5``); ``results.csv`` is one tidy row per run (parameters, metrics, wall time,
particle-steps/s, status, passed).  A run that fails or goes unstable is recorded with its
reason and never stops the sweep.  Each run folder follows the lifecycle of
:mod:`sphval.output` (marked RUNNING until its files are written; a sweep run again into
the same folder replaces its own runs' files); run folders under ``runs/`` that are not
complete (a killed run) are listed in ``sweep.json`` (``incomplete``) and returned by
:func:`incomplete_runs`.
"""

from __future__ import annotations

import itertools
import json
import time
import traceback
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from sphval.api import prepare, run
from sphval.model import SceneError, parse_value
from sphval.output import (
    SeriesWriter,
    begin_run,
    incomplete_reason,
    prepare_folder,
    units_of,
    write_outputs,
)
from sphval.studies.executor import run_tasks

#: the reference paper's matrix (issue 5): variants at s = 32, constant mass at four
#: sound speeds, and a resolution ladder; rows = 400 only with ``full``
DEFAULT_RESOLUTIONS = (50, 100, 200)
FULL_RESOLUTIONS = (50, 100, 200, 400)


def default_runs(full: bool = False) -> list[dict[str, Any]]:
    """Run specifications of the default job: the sand-curtain runs, the sedimentation
    matrix (each variant and the resolution ladder with both coupling forms, the
    random-offset control) and the liquid validations."""
    runs: list[dict[str, Any]] = []
    seen: set[str] = set()

    def add(case: str, params: dict[str, Any]) -> None:
        key = json.dumps([case, params], sort_keys=True)
        if key not in seen:
            seen.add(key)
            runs.append({"case": case, "params": params})

    # the sand curtain first: the longest runs (longest-first keeps the workers busy);
    # issue 18: the 3D sheet at the measured mass flux (L/h = 32; with full also L/h = 64)
    add("curtain", {"dim": 3})
    if full:
        add("curtain", {"dim": 3, "l_over_h": 64, "n_row": 52})
    add("curtain", {"theta_d": 0.0176})
    add("curtain", {"theta_d": 0.00176})
    # the paper's model without delta-SPH breaks down (report part 7); half resolution
    # here, the default resolution with full
    nodelta = {"theta_d": 0.0176, "density_diffusion": False, "integrator": "midpoint"}
    add("curtain", nodelta if full else {**nodelta, "l_over_h": 32, "n_row": 26})
    # the consistent coupling form (issue 13, docs/open-question.md): the curtain beside the
    # paper's at theta_D = 0.0176
    add("curtain", {"theta_d": 0.0176, "coupling_form": "consistent"})
    # the 2D curtains at the 3D sheet's resolution, beside it in report part 7b: the same
    # mass flux per metre of depth as theta_D = 0.0176 and 0.00176 at L/h = 64 (theta_D
    # scales as 1/dr at a fixed row width)
    add("curtain", {"theta_d": 0.0088, "l_over_h": 32, "n_row": 26})
    add("curtain", {"theta_d": 0.00088, "l_over_h": 32, "n_row": 26})
    # issue 18: the liquid checks in 3D (the tank held 20 s, the dam-break slab at a/20)
    # and the 2D dam break at a/20 beside it
    add("hydrostatic-3d", {})
    add("dam-break-3d", {})
    # issue 18: the four variants in 3D (the one-column prism, docs/model.md §4.3, at the 3D
    # default C_cfl = 0.125, §7.2), the longest sedimentation runs; to 2 s (window 0.4-2 s)
    # here, to 5 s with full
    for v in ("constant-mass", "variable-mass", "closed-box", "theta-summation"):
        add("sedimentation", {"variant": v, "sound_speed": 32.0, "rows": 100, "dim": 3,
                              **({} if full else {"t_end": 2.0})})
    for v in ("constant-mass", "variable-mass", "closed-box", "theta-summation"):
        add("sedimentation", {"variant": v, "sound_speed": 32.0, "rows": 100})
    for v in ("constant-mass", "variable-mass", "closed-box", "theta-summation"):
        add("sedimentation", {"variant": v, "sound_speed": 32.0, "rows": 100,
                              "coupling_form": "consistent"})
    # the control of docs/open-question.md: dust rows at random offsets, both forms
    for form in ("paper", "consistent"):
        add("sedimentation", {"variant": "constant-mass", "sound_speed": 32.0, "rows": 100,
                              "row_jitter": 0.5, **({"coupling_form": form}
                                                    if form != "paper" else {})})
    for s in (16.0, 32.0, 64.0, 128.0):
        add("sedimentation", {"variant": "constant-mass", "sound_speed": s, "rows": 100})
    # s = 128 m/s is a hard case: unstable at C_cfl = 0.25 with alpha = 0.01, stable at 0.125
    add("sedimentation", {"variant": "constant-mass", "sound_speed": 128.0, "rows": 100,
                          "cfl": 0.125})
    for r in FULL_RESOLUTIONS if full else DEFAULT_RESOLUTIONS:
        add("sedimentation", {"variant": "constant-mass", "sound_speed": 32.0, "rows": r})
        add("sedimentation", {"variant": "constant-mass", "sound_speed": 32.0, "rows": r,
                              "coupling_form": "consistent"})
    add("hydrostatic", {})
    add("dam-break", {})  # a/40, the resolution make test runs
    add("dam-break", {"numerics.dr": 0.05715 / 80})  # a/80
    add("dam-break", {"numerics.dr": 0.0028575})  # a/20, the resolution of dam-break-3d
    return runs


def grid_runs(case: str, grids: Mapping[str, Sequence[Any]]) -> list[dict[str, Any]]:
    """The Cartesian product of the grids for one case."""
    keys = list(grids)
    return [{"case": case, "params": dict(zip(keys, combo, strict=True))}
            for combo in itertools.product(*(grids[k] for k in keys))]


def parse_grid(items: Iterable[str]) -> dict[str, list[Any]]:
    """``key=v1,v2,...`` items (TOML values) into a grid mapping."""
    out: dict[str, list[Any]] = {}
    for item in items:
        if "=" not in item:
            raise SceneError(f"--grid {item!r}: expected key=v1,v2,...", source="command line")
        k, v = item.split("=", 1)
        vals = [parse_value(x.strip()) for x in v.split(",") if x.strip()]
        if not vals:
            raise SceneError(f"--grid {k}: no values", source="command line")
        out[k.strip()] = vals
    return out


def run_id(spec: Mapping[str, Any]) -> str:
    """A readable, unique folder name of a run."""
    parts = [spec["case"]] + [f"{k}={v}" for k, v in sorted(spec["params"].items())]
    return "_".join(str(p).replace("/", "-").replace(" ", "") for p in parts)


def run_one(spec: dict[str, Any], out_dir: str, threads: int = 1) -> dict[str, Any]:
    """Run one specification and write its folder; never raises (failures are rows)."""
    rid = run_id(spec)
    row: dict[str, Any] = {"id": rid, "case": spec["case"], **spec["params"]}
    t0 = time.perf_counter()
    try:
        scene = prepare(spec["case"], spec["params"])
        if scene["scene"]["case"] == "hydrostatic":
            scene["outputs"]["snapshots"] = [scene["numerics"]["t_end"]]
        folder = Path(out_dir) / "runs" / rid
        prepare_folder(folder, overwrite=True)
        begin_run(folder, f"sweep run {rid}")
        series = SeriesWriter(folder)
        try:
            result = run(scene, threads=threads, raise_unstable=False, series=series)
        finally:
            series.close()
        write_outputs(result, folder, command=f"sweep run {rid}")
        s = result.summary
        row.update({"status": s["status"], "reason": s["reason"], "passed": s.get("passed"),
                    "steps": s["steps"],
                    "wall_time_s": s["wall_time_s"],
                    "particle_steps_per_s": s["particle_steps_per_s"],
                    "particles": s["particles_liquid"] + s["particles_dust"],
                    "dr": s["dr"], "h": s["h"]})
        if s["status"] != "ok":
            row.update({k: s.get(k) for k in ("fault_step", "fault_time", "fault_field",
                                              "fault_particle", "dominant_term")})
        row.update({k: v for k, v in result.metrics.items() if isinstance(v, int | float)})
    except Exception as exc:  # recorded, the sweep goes on
        row.update({"status": "failed", "reason": f"{type(exc).__name__}: {exc}",
                    "wall_time_s": time.perf_counter() - t0,
                    "traceback": traceback.format_exc(limit=3)})
    return row


def run_sweep(specs: Sequence[dict[str, Any]], out: Path, *, scheduler: str | None = None,
              workers: int | None = None, progress: bool = True) -> pd.DataFrame:
    """Run every specification through the executor; writes and returns results.csv."""
    rows = run_tasks(run_one, sweep_tasks(specs, out), workers=workers,
                     scheduler=scheduler, progress=progress, unit="run",
                     note=lambda row: f"last: {row['id'][:40]} {row['status']}")
    return collect_sweep(specs, out, rows)


def sweep_tasks(specs: Sequence[dict[str, Any]], out: Path) -> list[tuple[dict[str, Any], str]]:
    """The arguments of :func:`run_one` for each specification (the first half of
    :func:`run_sweep`, for a caller that runs them in a pool of its own); writes
    ``out/sweep.json``."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "sweep.json").write_text(json.dumps({"runs": list(specs)}, indent=1))
    return [(dict(s), str(out)) for s in specs]


def collect_sweep(specs: Sequence[dict[str, Any]], out: Path,
                  rows: Sequence[dict[str, Any]]) -> pd.DataFrame:
    """The second half of :func:`run_sweep`: the rows of :func:`run_one` (in any order)
    into ``out/results.csv`` in the order of ``specs``; returns the table."""
    order = {run_id(s): k for k, s in enumerate(specs)}
    df = pd.DataFrame(rows)
    df["_order"] = df["id"].map(order)
    df = df.sort_values("_order").drop(columns="_order").reset_index(drop=True)
    _with_integer_counts(df).to_csv(out / "results.csv", index=False)
    dims = {int(d) for d in df.get("dim", pd.Series(dtype=float)).dropna()}
    (out / "results.units.json").write_text(json.dumps(
        units_of(list(df.columns), dims.pop() if len(dims) == 1 else None), indent=1) + "\n")
    skipped = incomplete_runs(out)
    if skipped:
        (out / "sweep.json").write_text(json.dumps(
            {"runs": list(specs), "incomplete": [{"id": k, "why": v} for k, v in skipped.items()]},
            indent=1))
    return df


#: results.csv columns that count things (written as integers, empty when missing)
COUNT_COLUMNS = ("steps", "particles", "fault_step", "clamp_events", "wall_reflections",
                 "front_points")


def _with_integer_counts(df: pd.DataFrame) -> pd.DataFrame:
    """A copy of ``df`` whose count columns hold integers (nullable: a failed run's row
    has none) when every value they hold is a whole number."""
    out = df.copy()
    for c in COUNT_COLUMNS:
        if c in out:
            vals = pd.to_numeric(out[c], errors="coerce")
            if vals.notna().sum() == out[c].notna().sum() and (vals.dropna() % 1 == 0).all():
                out[c] = vals.astype("Int64")
    return out


def incomplete_runs(out: Path) -> dict[str, str]:
    """The run folders under ``out/runs`` whose files are not all written (a run killed or
    still running), by name, with why (:func:`sphval.output.incomplete_reason`)."""
    runs = out / "runs"
    if not runs.is_dir():
        return {}
    return {p.name: why for p in sorted(runs.iterdir())
            if p.is_dir() and (why := incomplete_reason(p)) is not None}
