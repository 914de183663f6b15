"""High-level entry points: prepare a scene (file or built-in case + overrides) and run it.

``prepare("sedimentation", {"variant": "closed-box", "numerics.cfl": 0.2})`` applies case
parameters (names without a dot), builds the case's scene, applies dotted scene-key
overrides and validates; :func:`run` runs it and adds the case's metrics and its verdict
on the scene's pass criterion (``summary["passed"]``, ``summary["criterion"]``).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from sphval.cases import ParameterError, get_case
from sphval.cases.base import judge
from sphval.checkpoint import Checkpoint
from sphval.core import UnstableError
from sphval.model import SceneError, apply_overrides, line_of, load_scene, validate
from sphval.run import RunResult, SeriesSink, StopFlag, run_scene

_MISSING = object()


def _get(tree: Any, dotted: str) -> Any:
    """The value at a dotted path (``numerics.t_end``, ``blocks.0.lo``), or _MISSING."""
    node = tree
    for p in dotted.split("."):
        if isinstance(node, dict) and p in node:
            node = node[p]
        elif isinstance(node, list) and p.isdigit() and int(p) < len(node):
            node = node[int(p)]
        else:
            return _MISSING
    return node


def _conflicts(base: dict[str, Any], full: dict[str, Any], params: Mapping[str, Any],
               dotted: Mapping[str, Any]) -> list[str]:
    """Warnings for dotted keys that override, with another value, a scene key the given
    case parameters set (``base``: the scene without them, ``full``: with them)."""
    out = []
    for key, value in dotted.items():
        now, before = _get(full, key), _get(base, key)
        if now is _MISSING or now == before or now == value:
            continue
        given = ", ".join(f"{k}={v!r}" for k, v in params.items())
        out.append(f"--set {key}={value!r} overrides {now!r}, the value the case parameter(s) "
                   f"{given} set: the run uses {value!r}")
    return out


def prepare(name_or_path: str | Path, overrides: Mapping[str, Any] | None = None
            ) -> dict[str, Any]:
    """Validated scene for a scene file or built-in case with ``--set`` overrides
    (:func:`override_conflicts` says which dotted keys contradict a case parameter)."""
    overrides = dict(overrides or {})
    raw = load_scene(name_or_path)
    src = raw.get("_source", str(name_or_path))
    text = raw.get("_text")
    for sec in ("scene", "parameters"):
        if sec in raw and not isinstance(raw[sec], dict):
            raise SceneError(f"expected a table, got {raw[sec]!r}", source=src, key=sec)
    case_name = raw.get("scene", {}).get("case", "")
    if not isinstance(case_name, str):
        raise SceneError(f"expected a case name (a string), got {case_name!r}", source=src,
                         key="scene.case", line=line_of(text, "scene", "case"))
    case = None
    if case_name:
        try:
            case = get_case(case_name)
        except KeyError as exc:
            raise SceneError(str(exc.args[0]), source=src, key="scene.case") from None
    params = {k: v for k, v in overrides.items() if "." not in k}
    dotted = {k: v for k, v in overrides.items() if "." in k}
    if case is None or case.make_scene is None:
        if "t_end" in params:
            dotted["numerics.t_end"] = params.pop("t_end")
        if params:
            raise SceneError(f"unknown parameter(s) {sorted(params)}: this scene takes "
                             "dotted scene keys (e.g. numerics.t_end=1.0)", source=src,
                             key=sorted(params)[0])
        scene = apply_overrides(raw, dotted)
    else:
        merged = {**raw.get("parameters", {}), **params}
        try:
            full = case.make_scene(raw, merged)
        except ParameterError as exc:
            name = exc.key or ""
            line = None if name in params else line_of(text, "parameters", name)
            key = f"parameters.{name}" if name else "parameters"
            raise SceneError(str(exc), source=src, key=key, line=line) from None
        full["_source"], full["_text"] = src, None
        scene = apply_overrides(full, dotted)
    out = validate(scene)
    out["parameters"] = scene.get("parameters", {})
    return out


def override_conflicts(name_or_path: str | Path, overrides: Mapping[str, Any] | None = None
                       ) -> list[str]:
    """One warning per dotted key of ``overrides`` that sets, to another value, a scene key
    that a case parameter of ``overrides`` also sets (``numerics.t_end=0.1`` with
    ``t_end=0.2``: the run uses 0.1, the dotted key being applied last).  Call it on
    overrides :func:`prepare` accepted."""
    overrides = dict(overrides or {})
    params = {k: v for k, v in overrides.items() if "." not in k}
    dotted = {k: v for k, v in overrides.items() if "." in k}
    raw = load_scene(name_or_path)
    case_name = raw.get("scene", {}).get("case", "")
    if not (params and dotted and isinstance(case_name, str) and case_name):
        return []
    case = get_case(case_name)
    if case.make_scene is None:
        return []
    file_params = dict(raw.get("parameters", {}))
    try:
        full = case.make_scene(raw, {**file_params, **params})
        base = case.make_scene(raw, file_params)
    except ParameterError:
        return []
    return _conflicts(base, full, params, dotted)


def run(scene: Mapping[str, Any], *, threads: int | None = None,
        progress: bool | str = False, raise_unstable: bool = True,
        checkpoint: tuple[float, Path] | None = None, restore: Checkpoint | None = None,
        series: SeriesSink | None = None, stop: StopFlag | None = None,
        keep_final: bool = False) -> RunResult:
    """Run a prepared scene with its case's probes, add the case metrics and judge the
    run against the scene's pass criterion (``summary["passed"]``: True/False, None for a
    case without one; a run that did not finish is False; ``summary["criterion"]``: the
    measured figure, the acceptance and each gate); ``summary["warnings"]`` is empty here
    (``sphval run`` fills it: check_report's warnings and :func:`override_conflicts`).

    An unstable run raises :class:`~sphval.core.UnstableError` naming the phase, particle,
    field, step and time (``raise_unstable=False`` returns the result with
    ``summary["status"] == "unstable"`` (or ``"interrupted"``) instead, as the command line
    and sweeps need).  ``checkpoint``, ``restore``, ``series``, ``stop``, ``keep_final``:
    see :func:`~sphval.run.run_scene`."""
    case_name = scene["scene"].get("case", "")
    case = get_case(case_name) if case_name else None
    probes = case.probes(dict(scene)) if case else ()
    result = run_scene(scene, threads=threads, probes=probes, progress=progress,
                       checkpoint=checkpoint, restore=restore, series=series, stop=stop,
                       keep_final=keep_final)
    if case is not None and result.summary["status"] == "ok":
        result.metrics = case.analyse(result)
    result.summary["warnings"] = []
    result.summary.update(judge(case, result))
    if raise_unstable and result.summary["status"] != "ok":
        raise UnstableError(result.summary["reason"], result.fault or {}, result.steps)
    return result
