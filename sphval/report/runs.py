"""Reading a run folder back (what :func:`sphval.output.write_outputs` wrote); only a
complete folder is read (:func:`sphval.output.is_complete`)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from sphval.output import OutputError, incomplete_reason


class Loaded:
    """One run of a sweep directory, read back from its files."""

    def __init__(self, folder: Path):
        why = incomplete_reason(folder)
        if why is not None:
            raise OutputError(f"{folder}: not a complete run folder ({why})")
        self.folder = folder
        summary = json.loads((folder / "summary.json").read_text())
        self.metrics: dict[str, Any] = summary.pop("metrics", {}) or {}
        self.scene: dict[str, Any] = summary.pop("scene", {})
        self.summary = summary
        self.timeseries = pd.read_csv(folder / "timeseries.csv")
        self.profiles: dict[float, pd.DataFrame] = {}
        if (folder / "profiles.csv").exists():
            prof = pd.read_csv(folder / "profiles.csv")
            self.profiles = {float(t): g for t, g in prof.groupby("t")}

    def snapshot_liquid(self) -> tuple[float, dict[str, np.ndarray]]:
        """Time and liquid fields of the last snapshot in ``snapshots.h5``."""
        import h5py

        with h5py.File(self.folder / "snapshots.h5") as f:
            g = f[sorted(f)[-1]]
            return float(g.attrs["t"]), {k: g["liquid"][k][()] for k in g["liquid"]}



def cost_line(r: Loaded) -> str:
    """The cost of a run in one line: wall time, steps, throughput, threads."""
    s = r.summary
    return (f"{s['wall_time_s']:.1f} s wall, {s['steps']} steps, "
            f"{s['particle_steps_per_s']:.3g} particle-steps/s, {s['threads']} thread(s)")
