"""Built-in cases: a case turns named parameters into a scene and analyses the run.

A plain scene file runs as it is; a scene whose ``[scene] case = "..."`` names a case
here gets that case's parameters (``[parameters]``, ``--set name=value``), probes and
metrics.  To add a case: write a module with a :class:`Case` and register it in
:data:`CASES` (see README, "Adding a case").
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from sphval.run import Probe, RunResult


@dataclass(frozen=True)
class Case:
    """A case: parameter defaults, scene builder, probes and analysis."""

    name: str
    description: str
    defaults: Mapping[str, Any] = field(default_factory=dict)
    #: builds the full scene dict from the scene file's content and the parameters
    make_scene: Callable[[dict[str, Any], dict[str, Any]], dict[str, Any]] | None = None
    #: probes sampled with the time series (they receive the built scene)
    probes: Callable[[dict[str, Any]], tuple[Probe, ...]] = lambda scene: ()
    #: metrics of a finished run
    analyse: Callable[[RunResult], dict[str, Any]] = lambda result: {}


def _registry() -> dict[str, Case]:
    from sphval.cases import curtain, dam_break, hydrostatic, sedimentation

    return {c.name: c for c in (hydrostatic.CASE, dam_break.CASE, sedimentation.CASE,
                                curtain.CASE)}


CASES: dict[str, Case] = {}


def get_case(name: str) -> Case:
    """The registered case of that name (KeyError with the allowed names otherwise)."""
    if not CASES:
        CASES.update(_registry())
    if name not in CASES:
        raise KeyError(f"unknown case {name!r}: allowed {', '.join(sorted(CASES))}")
    return CASES[name]
