"""What a case is (:class:`Case`), the helpers case modules share to read their
parameters (:func:`merge_params`, :func:`finite_number`, :class:`ParameterError`) and to
judge a run against the scene's ``pass_criterion`` (:func:`gate`, :func:`verdict`,
:func:`judge`)."""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from sphval.run import Probe, RunResult


class ParameterError(ValueError):
    """A bad case parameter: names it (``key``) and what is allowed."""

    def __init__(self, message: str, key: str | None = None):
        super().__init__(message)
        self.key = key


def merge_params(params: Mapping[str, Any], defaults: Mapping[str, Any]) -> dict[str, Any]:
    """The defaults updated by ``params``; an unknown name is an error that suggests the
    nearest known one and lists them all."""
    out = dict(defaults)
    for k, v in params.items():
        if k not in defaults:
            near = difflib.get_close_matches(k, list(defaults), n=1)
            hint = f"; did you mean {near[0]!r}?" if near else ""
            raise ParameterError(f"unknown parameter {k!r}{hint} (allowed: "
                                 f"{', '.join(defaults)})", key=k)
        out[k] = v
    return out


def finite_number(value: Any, key: str, doc: str) -> float:
    """``value`` as a float if it is a finite number (not a bool), else a ParameterError
    naming ``key`` with its documentation ``doc``."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ParameterError(f"{key} = {value!r}: expected a finite number ({doc})", key=key)
    return float(value)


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
    #: the scene's pass criterion applied to a finished run's metrics (:func:`verdict`)
    criterion: Callable[[RunResult], dict[str, Any]] | None = None


def gate(name: str, value: Any, passed: bool | None, acceptance: str) -> dict[str, Any]:
    """One measured figure of a criterion: its value, whether it passed (None: not
    measured) and its acceptance in words."""
    return {"name": name, "value": value, "acceptance": acceptance,
            "passed": None if passed is None else bool(passed)}


def verdict(figure: str, gates: list[dict[str, Any]]) -> dict[str, Any]:
    """A criterion's outcome: ``passed`` is False when a gate failed, None when none
    failed but one was not measured, else True; ``figure`` is the measured figure in
    words, ``acceptance`` the gates' acceptances joined."""
    states = [g["passed"] for g in gates]
    passed = False if False in states else (None if None in states or not gates else True)
    return {"passed": passed, "figure": figure,
            "acceptance": "; ".join(g["acceptance"] for g in gates), "gates": gates}


def judge(case: Case | None, result: RunResult) -> dict[str, Any]:
    """Summary entries ``passed`` and ``criterion`` of a run: a run that did not finish
    (status not ``ok``) has ``passed = False``; a case without a criterion ``None``."""
    text = result.scene.get("scene", {}).get("pass_criterion", "")
    status = result.summary["status"]
    if status != "ok":
        return {"passed": False, "criterion": {
            "text": text, "passed": False, "acceptance": "the run reaches t_end",
            "figure": f"the run did not finish (status {status}, t = "
                      f"{result.summary['t_reached']:.6g} of {result.summary['t_end']:g} s)",
            "gates": []}}
    if case is None or case.criterion is None:
        return {"passed": None, "criterion": None}
    v = case.criterion(result)
    return {"passed": v["passed"], "criterion": {"text": text, **v}}
