"""The files of a run folder (:func:`write_outputs`): ``timeseries.csv``,
``summary.json``, ``profiles.csv`` and the snapshots (:mod:`sphval.formats`)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from sphval.formats import write_hdf5, write_vtp
from sphval.run import RunResult


def _json_default(o: Any) -> Any:
    """JSON value of a numpy scalar, a set or tuple (a list), anything else (its str)."""
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, set | tuple):
        return list(o)
    return str(o)


def write_outputs(result: RunResult, out: Path, vtk: bool = False) -> None:
    """timeseries.csv, summary.json, profiles.csv and snapshots.h5 (+ .vtp); an unstable
    run also gets last_good.h5 (+ .vtp), the state at the start of the failing step."""
    out.mkdir(parents=True, exist_ok=True)
    result.timeseries.to_csv(out / "timeseries.csv", index=False)
    extra: dict[str, Any] = {}
    if getattr(result, "last_good", None) is not None:
        t_good = float((result.fault or {}).get("t_good", result.summary["t_reached"]))
        lg = out / "last_good"
        write_hdf5(out / "last_good.h5", {t_good: result.last_good})
        if vtk:
            lg.mkdir(exist_ok=True)
            write_vtp(lg, {t_good: result.last_good})
        extra["last_good_state"] = "last_good.h5"
    summary = {**result.summary, **extra, "metrics": result.metrics,
               "counters": result.counters,
               "fault": result.fault, "scene": {k: v for k, v in result.scene.items()
                                                if not k.startswith("_")}}
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=_json_default))
    if result.profiles:
        import pandas as pd

        frames = [df.assign(t=t) for t, df in result.profiles.items()]
        pd.concat(frames).to_csv(out / "profiles.csv", index=False)
    if result.snapshots:
        write_hdf5(out / "snapshots.h5", result.snapshots)
        if vtk:
            write_vtp(out, result.snapshots)
