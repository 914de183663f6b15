"""The default study's one pool (sphval.studies.default.run_default_study): the sweep's
runs, the stability map's cells and the hard cases go through one executor of worker
processes and come back to their own parts, each in its own order, with the values the
parts give when they run on their own."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pandas as pd

import sphval.studies.default as default
from sphval.cases.hard import HARD_CASES
from sphval.cases.hard.base import read_outcomes
from sphval.studies import stability as st
from sphval.studies.sweep import run_id

TINY = {"rows": 20, "t_end": 0.3, "output_interval": 0.01}
SPECS: list[dict[str, Any]] = [
    {"case": "sedimentation", "params": {**TINY, "variant": "closed-box"}},
    {"case": "sedimentation", "params": {**TINY, "variant": "constant-mass"}},
]
GRID = st.Grid(ratios=(0.1, 10.0), theta={"dustybox": (0.01, 0.3)}, cases=("dustybox",))
HARD = ("hard-fast-dust", "hard-dust-above-surface")


def test_the_one_pool_gives_every_part_its_own_results(tmp_path: Path,
                                                        monkeypatch: Any) -> None:
    monkeypatch.setattr(default, "default_runs", lambda full=False: list(SPECS))
    monkeypatch.setattr(st, "DEFAULT_GRID", GRID)
    monkeypatch.setattr(default, "HARD_CASES", {k: HARD_CASES[k] for k in HARD})
    rec = default.run_default_study(tmp_path, workers=2, progress=False)

    # the sweep: one row per run, in the order of the specifications
    df = pd.read_csv(tmp_path / "results.csv")
    assert list(df["id"]) == [run_id(s) for s in SPECS]
    assert list(df["status"]) == ["ok", "ok"]
    # the map: the cells in the grid's order, with the values of the map run on its own
    # in this process (a cell's run is deterministic: the same bits in any process)
    smap = st.read_map(tmp_path / default.STABILITY_DIR / st.CSV_NAME)
    alone = st.stability_map(GRID, workers=1)
    keys = ["case", "integration", "dt_over_trel", "theta_d"]
    assert smap[keys].values.tolist() == alone[keys].values.tolist()
    assert list(smap["status"]) == list(alone["status"])
    # (the file holds 10 significant digits)
    assert smap["error"].fillna(-1.0).tolist() == [
        float(f"{e:.10g}") for e in alone["error"].fillna(-1.0)]
    # the hard cases, in their registry's order
    outcomes = read_outcomes(tmp_path / default.HARD_FILE)
    assert [o.name for o in outcomes] == list(HARD)
    # what study.json records
    study = json.loads((tmp_path / default.STUDY_FILE).read_text())
    assert study == rec
    assert (study["runs"], study["stability_cells"]) == (2, len(GRID.cells()))
    assert set(study["wall_s"]) == {"tasks", "open_question"}
    assert abs(study["task_s"]["sweep"] - df["wall_time_s"].sum()) < 0.1
