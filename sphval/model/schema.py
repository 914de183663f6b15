"""Scenes: a simulation described as data (TOML), validated and normalised.

A scene is a nested mapping with the sections of :data:`SCHEMA` (every key is listed with
its default, range and unit in the README's scene reference, which tests/test_docs.py keeps
in step with the schema).  :func:`load_scene` reads a file or a built-in case,
:func:`apply_overrides` applies ``--set key=value`` pairs and :func:`validate` checks every
key (the effects through :mod:`sphval.model.effects`).  Errors are :class:`SceneError`:
one line naming the file, the key (and line when known), what is wrong and what is
allowed.  Numeric defaults are the core's (:data:`sphval.model.keys.CORE_DEFAULTS`).
"""

from __future__ import annotations

import copy
import difflib
import math
import re
from collections.abc import Callable, Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import tomllib

from sphval.model.effects import EFFECTS_SCHEMA, check_effects, explicit_effects, has_walls
from sphval.model.keys import (
    AXES,
    CORE_DEFAULTS,
    Key,
    SceneError,
    line_of,
    positive,
    printable,
    unknown_key,
)

D = CORE_DEFAULTS

SCHEMA: dict[str, dict[str, Key]] = {
    "scene": {
        "name": Key("str", "unnamed", "short name of the scene"),
        "description": Key("str", "", "one-line description (shown by `sphval cases`)"),
        "case": Key("str", "", "built-in case whose parameters and analysis apply "
                    "(empty: a plain scene)"),
        "pass_criterion": Key("str", "", "what the run must show to pass (hard cases)"),
    },
    "parameters": {},  # case parameters: checked by the case
    "domain": {
        "dim": Key("int", 2, "space dimension", choices=("2", "3")),
        "lo": Key("floats", None, "lower corner of the domain box", "m", optional=False),
        "hi": Key("floats", None, "upper corner of the domain box", "m", optional=False),
        "periodic": Key("strs", [], "periodic axes (x, y, z)", choices=AXES),
    },
    "boundaries": {
        "bottom": Key("str", "wall", "y = lo: mirror wall (see wall) or none",
                      choices=("wall", "none")),
        "top": Key("str", "free-surface", "y = hi: free surface (nothing imposed) or a lid "
                   "(a wall)",
                   choices=("free-surface", "lid")),
        "sides": Key("str", "wall", "x = lo and x = hi: walls, none, or periodic (same as "
                     "domain.periodic = ['x'])", choices=("wall", "none", "periodic")),
        "sides_z": Key("str", "wall", "3D only: z = lo and z = hi",
                       choices=("wall", "none", "periodic")),
        "wall": Key("str", "no-slip", "condition of every wall on the liquid: no-slip (the "
                    "ghosts carry -u in the laminar viscosity, which is then on with mu; "
                    "docs/model.md §9) or free-slip (mirrored velocity, no wall shear)",
                    choices=("no-slip", "free-slip")),
    },
    "liquid": {
        "rho0": Key("float", D.rho0, "reference density", "kg/m^3", lo=1e-3, hi=1e5),
        "viscosity": Key("float", D.mu, "dynamic viscosity mu", "Pa s", lo=0.0, hi=1e3),
        "sound_speed": Key("float", D.sound_speed, "numerical speed of sound s", "m/s", lo=1e-2,
                           hi=1e5),
        "gamma": Key("float", D.gamma, "Tait exponent (1: linear EOS)", lo=1.0, hi=20.0),
        "alpha": Key("float", D.alpha_av, "Monaghan artificial viscosity alpha", lo=0.0,
                     hi=10.0),
        "delta": Key("float", D.delta, "delta-SPH coefficient (effect density-diffusion)", lo=0.0,
                     hi=10.0),
    },
    "dust": {
        "rho": Key("float", D.rho_dust, "material density of the grains", "kg/m^3", lo=1e-3,
                   hi=1e5),
        "grain_diameter": Key("float", D.grain_diameter, "grain diameter d_p", "m", lo=1e-8,
                              hi=0.1),
    },
    "effects": EFFECTS_SCHEMA,
    "numerics": {
        "dr": Key("float", None, "initial particle spacing", "m", lo=1e-6, hi=10.0),
        "h_over_dr": Key("float", 2.0, "smoothing length over spacing", "", lo=0.5, hi=5.0),
        "cfl": Key("float", D.c_cfl, "CFL number", lo=0.0, hi=1.0, lo_open=True),
        "integrator": Key("str", D.integrator, "time integrator", choices=("midpoint", "pec")),
        "coupling_form": Key("str", D.coupling_form, "form of the interphase pressure coupling: "
                             "paper (the reference paper's L2/D2) or consistent (the pressure-"
                             "difference form divided by the dust's first moment, exact for a "
                             "uniform and a linear pressure, with the liquid's own pressure "
                             "term in the difference form where its support is whole; "
                             "docs/model.md §2.11, §2.12)",
                             choices=("paper", "consistent")),
        "t_end": Key("float", 1.0, "end time", "s", lo=0.0, hi=1e6, lo_open=True),
        "output_interval": Key("float", 0.01, "time-series sampling interval", "s", lo=0.0,
                               hi=1e6, lo_open=True),
        "theta_min": Key("float", D.theta_min, "clamp of the liquid volume fraction", lo=0.0,
                         hi=1.0, lo_open=True, hi_open=True),
        "dt_max": positive("largest allowed time step", "s", D.dt_max),
        "rho_rel_max": Key("float", D.rho_rel_max, "largest |rho/rho0 - 1| before the run is "
                           "stopped", "", lo=0.0, hi=10.0, lo_open=True),
        "energy_factor": Key("float", D.energy_factor, "the run is stopped when the kinetic energy "
                             "exceeds this times the energy that could have been released "
                             "(0: off; README, run-time checks)", "", lo=0.0, hi=1e6),
        "surface": Key("float", None, "free-surface level for the hydrostatic start "
                       "(default: top of the liquid blocks)", "m"),
    },
    "outputs": {
        "snapshots": Key("floats", [], "times at which particle snapshots are stored", "s"),
        "profiles": Key("floats", [], "times of liquid velocity profiles v_L(y)", "s"),
    },
}

BLOCK_SCHEMA: dict[str, Key] = {
    "phase": Key("str", None, "liquid or dust", choices=("liquid", "dust"), optional=False),
    "lo": Key("floats", None, "lower corner of the filled region", "m", optional=False),
    "hi": Key("floats", None, "upper corner of the filled region", "m", optional=False),
    "theta": Key("float", None, "dust volume fraction of a dust block", lo=0.0, hi=0.64,
                 hi_open=True),
    "velocity": Key("floats", None, "initial velocity", "m/s"),
    "offset": Key("floats", None, "lattice offset in units of dr (default 0.5: cell centres)",
                  lo=0.0, hi=1.0),
    "init": Key("str", "hydrostatic", "liquid density: hydrostatic below the surface or "
                "uniform rho0", choices=("hydrostatic", "uniform")),
}

SOURCE_SCHEMA: dict[str, Key] = {
    "phase": Key("str", "dust", "injected phase", choices=("dust",)),
    "lo": Key("floats", None, "left end of the injected row", "m", optional=False),
    "hi": Key("floats", None, "right end of the injected row", "m", optional=False),
    "interval": Key("float", None, "time between rows", "s", lo=0.0, hi=1e6, lo_open=True,
                    optional=False),
    "velocity": Key("floats", None, "velocity of injected particles", "m/s"),
    "theta": Key("float", None, "dust volume fraction giving the particle mass", lo=0.0,
                 hi=0.64, lo_open=True, hi_open=True, optional=False),
    "start": Key("float", 0.0, "time of the first row", "s", lo=0.0),
    "stop": Key("float", math.inf, "no rows after this time", "s", lo=0.0),
}

LIST_SECTIONS = {"blocks": BLOCK_SCHEMA, "sources": SOURCE_SCHEMA}
#: keys sphval adds to a scene dict (never read from a file)
INTERNAL_KEYS = frozenset({"_source", "_text", "_explicit_effects", "_given_boundaries",
                           "_overridden"})


def builtin_scene_dir() -> Path:
    """Folder of the built-in scene files."""
    return Path(str(resources.files("sphval") / "scenes"))


def builtin_cases() -> dict[str, Path]:
    """Built-in scene files by name."""
    return {p.stem: p for p in sorted(builtin_scene_dir().glob("*.toml"), key=lambda p: p.stem)}


def load_scene(name_or_path: str | Path) -> dict[str, Any]:
    """Read a scene file (or a built-in case by name) into a dict; syntax errors become
    :class:`SceneError` with the parser's line."""
    path = Path(name_or_path)
    cases = builtin_cases()
    if not path.suffix and str(name_or_path) in cases:
        path = cases[str(name_or_path)]
    if not path.exists():
        near = difflib.get_close_matches(str(name_or_path), list(cases), n=1)
        hint = f"; did you mean {near[0]!r}?" if near else ""
        raise SceneError(f"no scene file or built-in case of this name (built-in: "
                         f"{', '.join(cases)}){hint}", source=str(name_or_path))
    text = path.read_text()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"line (\d+)", str(exc))
        raise SceneError(f"TOML syntax error: {exc}", source=str(path),
                         line=int(m.group(1)) if m else None) from None
    data.setdefault("scene", {})
    data["_source"] = str(path)
    data["_text"] = text
    return data


def parse_value(text: str) -> Any:
    """A ``--set`` value: TOML syntax (numbers, true/false, lists, quoted strings) or a bare
    string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_overrides(scene: dict[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """Return a copy of ``scene`` with dotted-path overrides applied (``numerics.cfl``,
    ``blocks.0.theta``).  Names without a dot are case parameters (``[parameters]``),
    except ``t_end`` which every scene understands."""
    out = copy.deepcopy(scene)
    src = scene.get("_source", "<scene>")
    out["_overridden"] = set(scene.get("_overridden", set())) | set(overrides)
    for dotted, value in overrides.items():
        parts = dotted.split(".")
        if len(parts) == 1:
            if parts[0] == "t_end" and not out.get("scene", {}).get("case"):
                parts = ["numerics", "t_end"]
            else:
                out.setdefault("parameters", {})[parts[0]] = value
                continue
        node: Any = out
        for i, p in enumerate(parts[:-1]):
            if isinstance(node, list):
                if not p.isdigit() or int(p) >= len(node):
                    raise SceneError(f"index {p!r} out of range (0..{len(node) - 1})",
                                     source=src, key=".".join(parts[: i + 1]))
                node = node[int(p)]
            elif isinstance(node, dict):
                if p not in node:
                    if i == 0 and p not in SCHEMA and p not in LIST_SECTIONS:
                        unknown_key(p, list(SCHEMA) + list(LIST_SECTIONS), src, "section")
                    node[p] = {}
                node = node[p]
            else:
                break
            if not isinstance(node, dict | list):
                raise SceneError(f"--set {printable(dotted)}: {'.'.join(parts[: i + 1])} is a "
                                 "value, not a table", source=src, key=printable(dotted))
        last = parts[-1]
        if not isinstance(node, dict | list):
            raise SceneError("not a table", source=src, key=printable(dotted))
        if isinstance(node, list):
            if not last.isdigit() or int(last) >= len(node):
                raise SceneError("list index out of range", source=src, key=dotted)
            node[int(last)] = value
        else:
            node[last] = value
    return out


# ----------------------------------------------------------------------------- validation
def _check_value(k: Key, value: Any, where: str, src: str, line: int | None) -> Any:
    def bad(msg: str) -> SceneError:
        return SceneError(msg, source=src, key=where, line=line)

    if k.kind == "any":
        return value
    if k.kind == "bool":
        if not isinstance(value, bool):
            raise bad(f"expected true or false, got {value!r}")
        return value
    if k.kind == "str":
        if not isinstance(value, str):
            raise bad(f"expected a string, got {value!r}")
        if k.choices and value not in k.choices:
            raise bad(f"{value!r} is not allowed (allowed: {', '.join(k.choices)})")
        return value
    if k.kind == "strs":
        if isinstance(value, str):
            value = [value]
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise bad(f"expected a list of strings, got {value!r}")
        for v in value:
            if k.choices and v not in k.choices:
                raise bad(f"{v!r} is not allowed (allowed: {', '.join(k.choices)})")
        return value
    if k.kind == "drag":
        return value
    if k.kind in ("float", "int"):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise bad(f"expected a number, got {value!r}")
        if k.kind == "int" and not isinstance(value, int):
            raise bad(f"expected an integer, got {value!r}")
        if k.choices and str(value) not in k.choices:
            raise bad(f"{value!r} is not allowed (allowed: {', '.join(k.choices)})")
        v = float(value)
        if math.isnan(v):
            raise bad("NaN is not allowed")
        if math.isinf(v) and not (isinstance(k.default, float) and math.isinf(k.default)):
            raise bad("an infinite value is not allowed here")
        _check_range(k, v, bad)
        return int(value) if k.kind == "int" else v
    if k.kind == "floats":
        if not isinstance(value, list) or not all(
            isinstance(v, int | float) and not isinstance(v, bool) for v in value
        ):
            raise bad(f"expected a list of numbers, got {value!r}")
        vals = [float(v) for v in value]
        if any(not math.isfinite(v) for v in vals):
            raise bad("values must be finite")
        for v in vals:
            _check_range(k, v, bad)
        return vals
    raise AssertionError(k.kind)  # pragma: no cover


def _check_range(k: Key, v: float, bad: Callable[[str], SceneError]) -> None:
    lo_ok = k.lo is None or (v > k.lo if k.lo_open else v >= k.lo)
    hi_ok = k.hi is None or (v < k.hi if k.hi_open else v <= k.hi)
    if not (lo_ok and hi_ok):
        lb = "-inf" if k.lo is None else f"{k.lo:g}"
        ub = "inf" if k.hi is None else f"{k.hi:g}"
        lbr = "(" if (k.lo is None or k.lo_open) else "["
        ubr = ")" if (k.hi is None or k.hi_open) else "]"
        raise bad(f"{v:g} is out of range (allowed: {lbr}{lb}, {ub}{ubr})")


def _section(scene: Mapping[str, Any], name: str, schema: Mapping[str, Key], src: str,
             text: str | None, where: str | None = None,
             overridden: frozenset[str] = frozenset()) -> dict[str, Any]:
    raw = scene.get(name, {}) if where is None else scene
    where = where or name
    if not isinstance(raw, dict):
        raise SceneError(f"expected a table, got {raw!r}", source=src, key=where,
                         line=line_of(text, where))
    out: dict[str, Any] = {}
    for key, value in raw.items():
        if key not in schema:
            unknown_key(key, list(schema), src, section=where, text=text)
        if value is None and schema[key].default is None:
            continue  # an optional key left unset (validate is idempotent)
        line = None if f"{where}.{key}" in overridden else line_of(text, where, key)
        out[key] = _check_value(schema[key], value, f"{where}.{key}", src, line)
    for key, k in schema.items():
        if key not in out:
            if not k.optional:
                raise SceneError("required key is missing", source=src, key=f"{where}.{key}")
            out[key] = copy.deepcopy(k.default)
    return out


def validate(scene: Mapping[str, Any]) -> dict[str, Any]:
    """Check every key of a scene and fill defaults; returns the normalised scene.

    Raises :class:`SceneError` for unknown keys (with the closest valid key), wrong types,
    out-of-range values, particles outside the domain, empty scenes and contradicting
    or impossible effects.
    """
    src = scene.get("_source", "<scene>")
    text = scene.get("_text")
    overridden = frozenset(scene.get("_overridden", ()))
    for top in scene:
        if top in INTERNAL_KEYS:
            continue
        if top not in SCHEMA and top not in LIST_SECTIONS:
            unknown_key(top, list(SCHEMA) + list(LIST_SECTIONS), src, "section", text=text)
    for top in (*SCHEMA, *LIST_SECTIONS):
        want = list if top in LIST_SECTIONS else dict
        if top in scene and not isinstance(scene[top], want):
            kind = "an array of tables ([[...]])" if want is list else "a table"
            raise SceneError(f"expected {kind}, got {scene[top]!r}", source=src, key=top,
                             line=line_of(text, top))
    out: dict[str, Any] = {"_source": src, "_text": text,
                           "_explicit_effects": explicit_effects(scene),
                           "_given_boundaries": set(scene.get("boundaries", {})),
                           "_overridden": set(overridden)}
    for name, schema in SCHEMA.items():
        if name == "parameters":
            out[name] = dict(scene.get(name, {}))
            continue
        out[name] = _section(scene, name, schema, src, text, overridden=overridden)
    dim = out["domain"]["dim"]
    for name, schema in LIST_SECTIONS.items():
        items = scene.get(name, [])
        if not isinstance(items, list):
            raise SceneError("expected an array of tables ([[...]])", source=src, key=name)
        out[name] = [_section(item, name, schema, src, text, where=f"{name}.{i}",
                              overridden=overridden) for i, item in enumerate(items)]
    _check_geometry(out, dim, src)
    check_effects(out, src)
    _check_wall_condition(out, src)
    if out["numerics"]["dr"] is None:
        raise SceneError("required key is missing (the particle spacing)", source=src,
                         key="numerics.dr")
    return out


def _check_wall_condition(s: dict[str, Any], src: str) -> None:
    """A no-slip wall acts through the laminar viscosity (docs/model.md §9): a scene with
    no-slip walls cannot switch it off, and needs mu > 0."""
    if s["boundaries"]["wall"] != "no-slip" or not has_walls(s):
        return
    if "laminar-viscosity" in s["_explicit_effects"] and not s["effects"]["laminar-viscosity"]:
        raise SceneError("no-slip walls act through the laminar viscosity: set "
                         'boundaries.wall = "free-slip" or leave laminar-viscosity on',
                         source=src, key="effects.laminar-viscosity",
                         line=line_of(s.get("_text"), "laminar-viscosity"))
    if not s["liquid"]["viscosity"] > 0.0 and any(b["phase"] == "liquid" for b in s["blocks"]):
        raise SceneError("no-slip walls need a viscosity > 0 (water: 1.0e-3 Pa s)",
                         source=src, key="liquid.viscosity")


def _check_geometry(s: dict[str, Any], dim: int, src: str) -> None:
    dom = s["domain"]
    text = s.get("_text")
    for k in ("lo", "hi"):
        if len(dom[k]) != dim:
            raise SceneError(f"needs {dim} values for dim = {dim}, got {len(dom[k])}",
                             source=src, key=f"domain.{k}")
    if any(h <= lo for lo, h in zip(dom["lo"], dom["hi"], strict=True)):
        raise SceneError("every hi must exceed its lo", source=src, key="domain.hi")
    periodic = set(dom["periodic"])
    if s["boundaries"]["sides"] == "periodic":
        periodic.add("x")
    if dim == 3 and s["boundaries"]["sides_z"] == "periodic":
        periodic.add("z")
    if dim == 2 and "z" in periodic:
        raise SceneError("z cannot be periodic in 2D", source=src, key="domain.periodic")
    if "y" in periodic:
        raise SceneError("y (the vertical) cannot be periodic: bottom and top are "
                         "boundaries", source=src, key="domain.periodic")
    if "x" in periodic and s["boundaries"]["sides"] != "periodic":
        if "sides" in s["_given_boundaries"] and s["boundaries"]["sides"] == "wall":
            raise SceneError("x is periodic and boundaries.sides is a wall: choose one",
                             source=src, key="boundaries.sides")
        s["boundaries"]["sides"] = "periodic"
    if dim == 3 and "z" in periodic and s["boundaries"]["sides_z"] != "periodic":
        if "sides_z" in s["_given_boundaries"] and s["boundaries"]["sides_z"] == "wall":
            raise SceneError("z is periodic and boundaries.sides_z is a wall: choose one",
                             source=src, key="boundaries.sides_z")
        s["boundaries"]["sides_z"] = "periodic"
    dom["periodic"] = sorted(periodic)
    if not s["blocks"] and not s["sources"]:
        raise SceneError("the scene is empty: give at least one [[blocks]] or [[sources]] "
                         "table", source=src, key="blocks")
    lo, hi = np.array(dom["lo"]), np.array(dom["hi"])
    for name in ("blocks", "sources"):
        for i, b in enumerate(s[name]):
            ln = line_of(text, f"{name}.{i}")
            for k in ("lo", "hi"):
                if len(b[k]) != dim:
                    raise SceneError(f"needs {dim} values", source=src,
                                     key=f"{name}.{i}.{k}", line=ln)
            blo, bhi = np.array(b["lo"]), np.array(b["hi"])
            if np.any(blo < lo - 1e-12) or np.any(bhi > hi + 1e-12):
                raise SceneError(f"region {b['lo']}..{b['hi']} lies (partly) outside the "
                                 f"domain {dom['lo']}..{dom['hi']}", source=src,
                                 key=f"{name}.{i}", line=ln)
            if np.any(bhi < blo):
                raise SceneError("hi must not be below lo", source=src, key=f"{name}.{i}.hi",
                                 line=ln)
            if b.get("velocity") is not None and len(b["velocity"]) != dim:
                raise SceneError(f"needs {dim} values", source=src,
                                 key=f"{name}.{i}.velocity", line=ln)
            if name == "blocks" and b["phase"] == "dust" and b["theta"] is None:
                raise SceneError("a dust block needs theta (its dust volume fraction, "
                                 "allowed [0, 0.64))", source=src, key=f"blocks.{i}.theta",
                                 line=ln)
            if name == "blocks" and b["phase"] == "liquid" and b["theta"] is not None:
                raise SceneError("theta belongs to dust blocks; liquid volume fractions "
                                 "follow from the dust", source=src,
                                 key=f"blocks.{i}.theta", line=ln)
