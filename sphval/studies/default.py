"""The default study: everything the report shows, run into one folder.

``run_default_study(out)`` (``sphval study default --out DIR``) runs

* the default sweep (:func:`sphval.studies.sweep.default_runs`) into ``DIR`` (one folder
  per run under ``DIR/runs/``, ``DIR/results.csv``);
* the stability map of the drag integration on the default grid into ``DIR/stability/``
  (:mod:`sphval.studies.stability`);
* every hard case (docs/model.md §10) at the reduced size, or the full size with ``full``,
  into ``DIR/hard/outcomes.json``;
* the frozen-lattice experiment of the reference paper's open question
  (:mod:`sphval.studies.open_question`) into ``DIR/open_question/``;

and writes ``DIR/study.json`` (what ran, the wall times).  The runs of the sweep, the cells of
the map and the hard cases go through one pool of workers (the studies' one executor),
the sand curtains first, so that no part waits for the last task of another; the open
question's lattice (seconds) runs in this process afterwards.  ``reduced`` (``sphval
study default --reduced``, ``make example-report``) is the same job at the size of the
regression references (:func:`reduced_runs`: 40 rows over H, 1.5 s; no sand curtain, the
quick stability grid, the reduced hard cases): a few minutes, for a small example report.
:func:`sphval.report.make_report`
renders the folder without running anything.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from sphval import __version__
from sphval.cases.hard import HARD_CASES, Outcome, evaluate
from sphval.cases.hard.base import write_outcomes
from sphval.studies import stability as st
from sphval.studies.executor import run_tasks
from sphval.studies.open_question import run_open_question
from sphval.studies.sweep import collect_sweep, default_runs, run_one, sweep_tasks

STUDY_FILE = "study.json"
STABILITY_DIR = "stability"
HARD_FILE = Path("hard") / "outcomes.json"
OPEN_QUESTION_DIR = "open_question"


#: size of the reduced job's sedimentation runs (that of sphval.studies.regress.BASE)
REDUCED_SEDIMENTATION: dict[str, Any] = {"rows": 40, "t_end": 1.5, "output_interval": 0.005}
#: the reduced job's resolution ladder (rows over H)
REDUCED_LADDER = (20, 40, 60)


def reduced_runs() -> list[dict[str, Any]]:
    """The reduced default sweep: the sedimentation matrix of
    :func:`~sphval.studies.sweep.default_runs` at :data:`REDUCED_SEDIMENTATION` (ladder
    :data:`REDUCED_LADDER`, both coupling forms), the hydrostatic tank and the a/40 dam
    break; no sand curtain."""
    runs: list[dict[str, Any]] = []
    for spec in default_runs(False):
        p = dict(spec["params"])
        if spec["case"] == "sedimentation":
            if p.get("rows") != 100:
                continue  # the ladder, below
            runs.append({"case": "sedimentation", "params": {**p, **REDUCED_SEDIMENTATION}})
        elif spec["case"] in ("hydrostatic", "dam-break") and not p:
            runs.append(spec)
    base = {"variant": "constant-mass", "sound_speed": 32.0}
    have = {json.dumps(r["params"], sort_keys=True) for r in runs}
    for rows in REDUCED_LADDER:
        for form in ({}, {"coupling_form": "consistent"}):
            p = {**base, **form, **REDUCED_SEDIMENTATION, "rows": rows}
            if json.dumps(p, sort_keys=True) not in have:
                runs.append({"case": "sedimentation", "params": p})
    return runs


def _study_task(kind: str, args: tuple[Any, ...]) -> Any:
    """One task of the default study's pool: a sweep run (``run``,
    :func:`~sphval.studies.sweep.run_one`), a stability cell (``cell``,
    :func:`~sphval.studies.stability.run_cell`) or a hard case (``hard``,
    :func:`~sphval.cases.hard.evaluate`)."""
    fn = {"run": run_one, "cell": st.run_cell, "hard": evaluate}[kind]
    return fn(*args)


def run_default_study(out: Path, *, full: bool = False, reduced: bool = False,
                      workers: int | None = None, scheduler: str | None = None,
                      progress: bool = True) -> dict[str, Any]:
    """Run the default study into ``out`` (``reduced``: the small job of
    :func:`reduced_runs`); returns what ``study.json`` records."""
    if full and reduced:
        raise ValueError("full and reduced exclude each other")
    out.mkdir(parents=True, exist_ok=True)
    wall: dict[str, float] = {}
    t0 = time.perf_counter()
    specs = reduced_runs() if reduced else default_runs(full)
    grid = st.QUICK_GRID if reduced else st.DEFAULT_GRID
    cells = st.map_tasks(grid)
    size = "full" if full else "reduced"
    tasks: list[tuple[str, tuple[Any, ...]]] = (
        [("run", t) for t in sweep_tasks(specs, out)]
        + [("cell", c) for c in cells]
        + [("hard", (name, size, 1)) for name in HARD_CASES])
    # the sand curtains (the longest tasks) first, then the stability map's sedimentation
    # cells (its long ones); the rest in the order above
    def first(k: int) -> bool:
        kind, args = tasks[k]
        return ((kind == "run" and args[0]["case"] == "curtain")
                or (kind == "cell" and st.long_cell(args[0])))

    results = run_tasks(_study_task, tasks, workers=workers, scheduler=scheduler,
                        progress=progress, unit="task", first=first)
    wall["tasks"] = time.perf_counter() - t0
    n_runs, n_cells = len(specs), len(cells)
    df = collect_sweep(specs, out, results[:n_runs])
    smap = st.to_frame(results[n_runs:n_runs + n_cells])
    outcomes: list[Outcome] = results[n_runs + n_cells:]
    command = "sphval study default" + (" --reduced" if reduced else "")
    # the map's wall time: the sum of its cells' (they ran among the other tasks)
    st.write_map(smap, out / STABILITY_DIR, grid, command, float(smap["wall_s"].sum()),
                 png=False)
    write_outcomes(outcomes, out / HARD_FILE)
    t0 = time.perf_counter()
    run_open_question(out / OPEN_QUESTION_DIR)  # the frozen lattice: seconds
    wall["open_question"] = time.perf_counter() - t0
    record = {"study": "default", "sphval_version": __version__, "full": full,
              "reduced": reduced,
              "runs": len(df), "runs_not_ok": int((df["status"] != "ok").sum()),
              "stability_cells": len(smap), "hard_size": size,
              "hard_failed": [o.name for o in outcomes if not o.passed],
              "wall_s": {k: round(v, 1) for k, v in wall.items()},
              "task_s": {"sweep": round(float(df["wall_time_s"].sum()), 1),
                         "stability": round(float(smap["wall_s"].sum()), 1),
                         "hard": round(sum(o.wall_time_s for o in outcomes), 1)}}
    (out / STUDY_FILE).write_text(json.dumps(record, indent=1) + "\n")
    return record


def read_study(folder: Path) -> dict[str, Any]:
    """What ``study.json`` of a study folder records ({} for a plain sweep folder)."""
    path = folder / STUDY_FILE
    return json.loads(path.read_text()) if path.exists() else {}
