"""The runs of a study or sweep folder as the report's parts find them (by their parameters,
not their names), and the summary line a part adds (:class:`Check`)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from sphval.cases.sedimentation import DEFAULTS as SED_DEFAULTS
from sphval.output import is_complete
from sphval.report.runs import Loaded
from sphval.studies.sweep import incomplete_runs

VARIANTS = ("constant-mass", "variable-mass", "closed-box", "theta-summation")
#: sedimentation parameters a report part may vary; every other one must be the default
#: (``rows``, ``t_end`` and ``output_interval`` set the size of the job, not the physics)
SIZE_KEYS = ("rows", "t_end", "output_interval", "threads")


@dataclass(frozen=True)
class Check:
    """One line of the summary: a validation, its measured figure, its acceptance and
    whether it passed (None: shown, no acceptance), and the title of its part."""

    validation: str
    measured: str
    acceptance: str
    passed: bool | None
    part: str


def _param(p: dict[str, Any], key: str) -> Any:
    """A sedimentation run's parameter ``key``; a run folder written before the parameter
    existed has the default (what the run did)."""
    return p.get(key, SED_DEFAULTS.get(key))


class Folder:
    """The runs of a sweep folder, found by their parameters (not their names)."""

    def __init__(self, study_dir: Path):
        self.dir = study_dir
        self.results = pd.read_csv(study_dir / "results.csv")
        self.runs: dict[str, Loaded] = {}
        self.case: dict[str, str] = {}
        #: run folders not read because their files are not all written: name -> why
        self.skipped: dict[str, str] = incomplete_runs(study_dir)
        for rid, case in zip(self.results["id"], self.results["case"], strict=True):
            folder = study_dir / "runs" / rid
            if folder.is_dir() and is_complete(folder):
                self.runs[rid] = Loaded(folder)
                self.case[rid] = str(case)
        sed = [r for r in self.of_case("sedimentation")
               if self._default_physics(r, ("variant", "sound_speed", "cfl"))]
        counts = pd.Series([int(r.scene["parameters"]["rows"]) for r in sed], dtype=int)
        #: the rows of the sedimentation matrix (the most frequent resolution)
        self.base_rows = int(counts.mode().max()) if len(counts) else int(SED_DEFAULTS["rows"])
        #: ids of the runs a part has shown (part 5b lists the others)
        self.used: set[str] = set()

    def of_case(self, case: str) -> list[Loaded]:
        """Every loaded run of ``case``, in the order of results.csv."""
        return [r for rid, r in self.runs.items() if self.case[rid] == case]

    @staticmethod
    def _default_physics(r: Loaded, varied: tuple[str, ...]) -> bool:
        p = r.scene.get("parameters", {})
        return all(_param(p, k) == v for k, v in SED_DEFAULTS.items()
                   if k not in SIZE_KEYS and k not in varied)

    def sed(self, **want: Any) -> Loaded | None:
        """The sedimentation run with the parameters ``want`` (rows: the matrix's unless
        given), every other physical parameter at its default (so the paper's coupling
        form and aligned dust rows unless ``coupling_form`` or ``row_jitter`` is given)."""
        want = {"variant": "constant-mass", "sound_speed": 32.0, "cfl": 0.25,
                "rows": self.base_rows, **want}
        for rid, r in self.runs.items():
            p = r.scene.get("parameters", {})
            if (self.case[rid] == "sedimentation"
                    and all(_param(p, k) == v for k, v in want.items())
                    and self._default_physics(r, tuple(want))):
                self.used.add(rid)
                return r
        return None

    def ladder_rows(self, coupling_form: str = "paper") -> list[int]:
        """The resolutions (rows over H) of the constant-mass runs at s = 32 m/s with the
        coupling form ``coupling_form``, every other physical parameter at its default."""
        return sorted({int(r.scene["parameters"]["rows"]) for r in self.of_case("sedimentation")
                       if self._default_physics(r, ("rows", "coupling_form"))
                       and _param(r.scene["parameters"], "coupling_form") == coupling_form})

    def need(self, **want: Any) -> str:
        """How a missing sedimentation run of :meth:`sed` is described."""
        want = {"variant": "constant-mass", "sound_speed": 32.0, "rows": self.base_rows,
                **want}
        return "sedimentation " + " ".join(f"{k}={v:g}" if isinstance(v, float) else
                                           f"{k}={v}" for k, v in want.items())
