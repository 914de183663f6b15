"""Scenes: the built-in scenes, bad input, random and mutated scenes, overrides, and what
the effect list of a scene means for the run.

Bad input must give a :class:`~sphval.model.SceneError` whose single-line message names
the file, the key (with its line when the key is written in a file), what is wrong and
what is allowed.  Property tests (hypothesis) feed random scenes built from the schema
and mutations of the built-in scenes: each must either be rejected with such an error
or validate, build and take its first steps -- any other exception is a bug.

Known bugs are pinned by ``xfail(strict=True)`` tests (their reasons say where the bug
is); the property tests skip exactly the crash sites of those bugs (:data:`KNOWN_CRASHES`)
so that they keep hunting for new ones.  Remove an entry when its bug is fixed.  Tests
without a marker that name an old failure ("used to ...") are regression tests of fixed
bugs.  ``SPHVAL_HYPOTHESIS_EXAMPLES=5000`` runs a longer hunt.
"""

from __future__ import annotations

import contextlib
import copy
import math
import os
import re
import signal
import traceback
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any
from unittest import mock

import numpy as np
import pytest
import tomllib
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from sphval import api
from sphval.api import prepare
from sphval.cases.hard import HARD_CASES
from sphval.cases.sedimentation import DEFAULTS as SED_DEFAULTS
from sphval.check import check_report
from sphval.core import DUST, EFFECTS, LIQUID, SphvalError, effects_used
from sphval.model import (
    BLOCK_SCHEMA,
    INTERNAL_KEYS,
    LIST_SECTIONS,
    SCHEMA,
    SOURCE_SCHEMA,
    Key,
    SceneError,
    apply_overrides,
    build,
    builtin_cases,
    core_config,
    derive_effects,
    load_scene,
    validate,
)

BUILTINS = ("curtain", "dam-break", "hydrostatic", "sedimentation")
#: built-in scenes of a case in 3D (issue 18), named after it
SCENES_3D = ("dam-break-3d", "hydrostatic-3d")
#: no-slip walls (the default, boundaries.wall) run the laminar viscosity (docs/model.md §9)
LIQUID_EFFECTS = ["gravity", "pressure", "artificial-viscosity", "laminar-viscosity"]
SEDIMENTATION_EFFECTS = [*LIQUID_EFFECTS, "dust-continuity", "deposition", "buoyancy", "drag",
                         "theta-evolution"]
EXPECTED_EFFECTS = {
    "hydrostatic": LIQUID_EFFECTS,
    "dam-break": [*LIQUID_EFFECTS, "density-diffusion"],
    "sedimentation": SEDIMENTATION_EFFECTS,
    "curtain": [*SEDIMENTATION_EFFECTS, "density-diffusion"],
}
DUST_EFFECTS = {"dust-continuity", "dust-summation", "buoyancy", "drag", "theta-evolution",
                "theta-summation", "variable-mass", "deposition"}
#: effects the core switches on by itself from the particles and the geometry
GEOMETRIC_EFFECTS = {"liquid-continuity", "walls", "periodic"}
#: variant -> (effects, top boundary)
VARIANTS = {
    "constant-mass": (SEDIMENTATION_EFFECTS, "free-surface"),
    "variable-mass": ([*SEDIMENTATION_EFFECTS, "variable-mass"], "free-surface"),
    "closed-box": (SEDIMENTATION_EFFECTS, "lid"),
    "theta-summation": ([e if e != "theta-evolution" else "theta-summation"
                         for e in SEDIMENTATION_EFFECTS], "free-surface"),
}


# ----------------------------------------------------------------------------- helpers
def tiny_scene(**changes: Any) -> dict[str, Any]:
    """A small valid liquid-only scene as a dict (sections replaced by ``changes``)."""
    s: dict[str, Any] = {
        "scene": {"name": "tiny"},
        "domain": {"dim": 2, "lo": [0.0, 0.0], "hi": [0.2, 0.2]},
        "blocks": [{"phase": "liquid", "lo": [0.0, 0.0], "hi": [0.2, 0.1]}],
        "numerics": {"dr": 0.02, "t_end": 0.01},
    }
    s.update(copy.deepcopy(changes))
    return s


def dust_block(theta: float = 0.1, lo: tuple[float, ...] = (0.0, 0.12),
               hi: tuple[float, ...] = (0.2, 0.16)) -> dict[str, Any]:
    return {"phase": "dust", "lo": list(lo), "hi": list(hi), "theta": theta}


TINY_TOML = """\
# a small valid scene; tests insert one bad line into it
[scene]
name = "tiny"

[domain]
dim = 2
lo = [0.0, 0.0]
hi = [0.2, 0.2]

[boundaries]
bottom = "wall"

[liquid]
rho0 = 1000.0

[dust]
rho = 2650.0

[effects]
gravity = true

[numerics]
dr = 0.02
t_end = 0.01

[outputs]
snapshots = []

[[blocks]]
phase = "liquid"
lo = [0.0, 0.0]
hi = [0.2, 0.1]

[[blocks]]
phase = "dust"
lo = [0.0, 0.12]
hi = [0.2, 0.16]
theta = 0.1

[[sources]]
lo = [0.0, 0.18]
hi = [0.2, 0.18]
interval = 0.05
theta = 0.05
velocity = [0.0, -0.1]
"""


def insert_after(text: str, header: str, line: str, nth: int = 0) -> tuple[str, int]:
    """``text`` with ``line`` inserted right after the ``nth`` line equal to ``header``;
    returns the new text and the 1-based number of the inserted line."""
    lines = text.splitlines()
    hits = [i for i, raw in enumerate(lines) if raw.strip() == header]
    i = hits[nth]
    lines.insert(i + 1, line)
    return "\n".join(lines) + "\n", i + 2


def write(tmp_path: Path, text: str, name: str = "bad.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def assert_good_message(exc: BaseException, source: str | None = None) -> str:
    """A non-empty single-line message, starting with the source when it is known."""
    msg = str(exc)
    assert msg.strip(), "empty error message"
    assert len(msg.splitlines()) == 1, f"multi-line error message: {msg!r}"
    if source is not None:
        assert msg.startswith(source), msg
    return msg


def scene_error(fn: Callable[[], Any]) -> SceneError:
    with pytest.raises(SceneError) as info:
        fn()
    assert_good_message(info.value)
    return info.value


def validate_error(raw: Mapping[str, Any]) -> SceneError:
    return scene_error(lambda: validate(raw))


def file_error(tmp_path: Path, text: str) -> tuple[SceneError, Path]:
    p = write(tmp_path, text)
    exc = scene_error(lambda: validate(load_scene(p)))
    assert exc.source == str(p)
    assert str(exc).startswith(str(p))
    return exc, p


# ----------------------------------------------------------------------------- built-ins
def test_builtin_cases_are_the_scene_files() -> None:
    cases = builtin_cases()
    assert sorted(cases) == sorted([*BUILTINS, *SCENES_3D, *HARD_CASES])
    for path in cases.values():
        assert path.is_file() and path.suffix == ".toml"


@pytest.mark.parametrize("name", BUILTINS)
def test_builtin_scene_loads_validates_and_checks(name: str) -> None:
    raw = load_scene(name)
    assert raw["_source"] == str(builtin_cases()[name])
    assert raw["scene"]["name"] == name and raw["scene"]["description"]
    scene = prepare(name)
    assert scene["scene"]["case"] == name
    rep = check_report(scene, threads=1)
    assert rep["effects"] == derive_effects(scene)
    assert rep["particles_liquid"] > 0
    assert (rep["particles_dust"] > 0) == (name == "sedimentation")
    assert rep["h"] == pytest.approx(scene["numerics"]["h_over_dr"] * scene["numerics"]["dr"])
    assert 0 < rep["dt"] < math.inf
    assert rep["dt_limited_by"] in rep["dt_limits"]
    assert rep["dt"] == pytest.approx(rep["dt_limits"][rep["dt_limited_by"]])
    assert rep["steps_estimate"] == pytest.approx(scene["numerics"]["t_end"] / rep["dt"])
    assert rep["warnings"] == []


@pytest.mark.parametrize("name", BUILTINS)
def test_builtin_scene_effects(name: str) -> None:
    eff = derive_effects(prepare(name))
    assert len(eff) == len(set(eff))
    assert set(eff) == set(EXPECTED_EFFECTS[name])
    if name not in ("sedimentation", "curtain"):
        assert not DUST_EFFECTS & set(eff)


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_sedimentation_variant_effects(variant: str) -> None:
    scene = prepare("sedimentation", {"variant": variant})
    effects, top = VARIANTS[variant]
    assert set(derive_effects(scene)) == set(effects)
    assert scene["boundaries"]["top"] == top
    cfg = core_config(scene)
    assert cfg.wall_hi[1] == (variant == "closed-box")  # the lid
    assert cfg.periodic[0] and cfg.wall_lo[1]


def test_closed_box_lid_adds_wall_work() -> None:
    """The lid is a wall: more wall pairs than with the free surface."""
    pairs = {}
    for variant in ("constant-mass", "closed-box"):
        b = build(prepare("sedimentation", {"variant": variant}), threads=1)
        b.sim.advance(1.0, max_steps=3)
        pairs[variant] = b.sim.counters()["walls"]["pairs"]
    assert pairs["closed-box"] > pairs["constant-mass"] > 0


# ----------------------------------------------------------------------------- unknown keys
#: (section, typo, suggestion): a dict scene with ``typo`` added to the section
UNKNOWN_KEYS = [
    ("scene", "nmae", "name"),
    ("domain", "periodc", "periodic"),
    ("boundaries", "botom", "bottom"),
    ("liquid", "sound_sped", "sound_speed"),
    ("dust", "grain_diamter", "grain_diameter"),
    ("effects", "gravitty", "gravity"),
    ("numerics", "cfll", "cfl"),
    ("outputs", "snapshot", "snapshots"),
    ("blocks", "inti", "init"),
    ("sources", "intervall", "interval"),
]


def _add_key(raw: dict[str, Any], section: str, key: str, value: Any = 1.0) -> str:
    """Add ``key`` to ``section`` of ``raw``; returns the dotted key the error names."""
    if section == "blocks":
        raw["blocks"][0][key] = value
        return f"blocks.0.{key}"
    if section == "sources":
        raw["sources"] = [{"lo": [0.0, 0.18], "hi": [0.2, 0.18], "interval": 0.05,
                           "theta": 0.05, key: value}]
        return f"sources.0.{key}"
    raw.setdefault(section, {})[key] = value
    return f"{section}.{key}"


@pytest.mark.parametrize(("section", "typo", "near"), UNKNOWN_KEYS)
def test_unknown_key_suggests_closest(section: str, typo: str, near: str) -> None:
    raw = tiny_scene()
    raw["_source"] = "my-scene.toml"
    key = _add_key(raw, section, typo)
    exc = validate_error(raw)
    msg = str(exc)
    assert exc.key == key and msg.startswith(f"my-scene.toml: {key}: ")
    assert f"did you mean {near!r}" in msg
    schema = LIST_SECTIONS.get(section) or SCHEMA[section]
    allowed = msg.split("allowed:", 1)[1]
    assert all(k in allowed for k in schema)


def test_unknown_drag_key_suggests_closest() -> None:
    exc = validate_error(tiny_scene(blocks=[*tiny_scene()["blocks"], dust_block()],
                                    effects={"drag": {"lw": "constant", "k": 1.0}}))
    assert exc.key == "effects.drag.lw" and "did you mean 'law'" in str(exc)
    assert "allowed: blend, integration, k, law" in str(exc)


def test_unknown_key_without_near_match_lists_allowed() -> None:
    exc = validate_error(tiny_scene(liquid={"zzzzzz": 1.0}))
    assert "did you mean" not in str(exc)
    assert "allowed: rho0, viscosity" in str(exc)


def test_unknown_section_suggests_closest() -> None:
    exc = validate_error(tiny_scene(liquidd={"rho0": 1.0}))
    assert exc.key == "liquidd" and "unknown section" in str(exc)
    assert "did you mean 'liquid'" in str(exc)
    exc = validate_error(tiny_scene(block=[]))
    assert "did you mean 'blocks'" in str(exc)


@pytest.mark.parametrize(("section", "typo", "near"), UNKNOWN_KEYS)
def test_unknown_key_in_file_has_line(tmp_path: Path, section: str, typo: str,
                                      near: str) -> None:
    header = f"[[{section}]]" if section in LIST_SECTIONS else f"[{section}]"
    text, line = insert_after(TINY_TOML, header, f"{typo} = 1.0")
    exc, p = file_error(tmp_path, text)
    assert f"did you mean {near!r}" in str(exc)
    assert exc.line == line and str(exc).startswith(f"{p}:{line}: {section}")


def test_unknown_key_with_line_break_gives_one_line(tmp_path: Path) -> None:
    """A quoted key holding a line break used to give a two-line message."""
    text, _ = insert_after(TINY_TOML, "[liquid]", '"rho\\n0" = 1.0')
    file_error(tmp_path, text)


def test_unknown_section_in_file_has_line(tmp_path: Path) -> None:
    """An unknown [section] of a file used to be reported without its line."""
    text = TINY_TOML + "\n[numerix]\ncfl = 0.2\n"
    line = text.splitlines().index("[numerix]") + 1
    exc, _ = file_error(tmp_path, text)
    assert "did you mean 'numerics'" in str(exc)
    assert exc.line == line


def test_underscore_section_in_file_is_unknown(tmp_path: Path) -> None:
    """Top-level names starting with '_' used to be skipped silently."""
    file_error(tmp_path, TINY_TOML + "\n[_numerics]\ncfl = 0.2\n")


# ----------------------------------------------------------------------------- wrong types
#: (header, line, key, expected text)
WRONG_TYPES = [
    ("[liquid]", 'sound_speed = "20"', "liquid.sound_speed", "expected a number, got '20'"),
    ("[numerics]", "cfl = [0.2]", "numerics.cfl", "expected a number, got [0.2]"),
    ("[numerics]", "h_over_dr = true", "numerics.h_over_dr", "expected a number, got True"),
    ("[effects]", "pressure = 1", "effects.pressure", "expected true or false, got 1"),
    ("[effects]", 'laminar-viscosity = "yes"', "effects.laminar-viscosity",
     "expected true or false"),
    ("[boundaries]", "top = 1", "boundaries.top", "expected a string, got 1"),
    ("[boundaries]", "sides = ['wall']", "boundaries.sides", "expected a string"),
    ("[domain]", "periodic = [1]", "domain.periodic", "expected a list of strings"),
    ("[outputs]", "profiles = 0.5", "outputs.profiles", "expected a list of numbers, got 0.5"),
    ("[outputs]", 'profiles = ["a"]', "outputs.profiles", "expected a list of numbers"),
    ("[dust]", "grain_diameter = [1e-4]", "dust.grain_diameter", "expected a number"),
    ("[scene]", "description = 3", "scene.description", "expected a string"),
    ("[numerics]", "output_interval = nan", "numerics.output_interval", "NaN is not allowed"),
    ("[outputs]", "profiles = [inf]", "outputs.profiles", "values must be finite"),
]


@pytest.mark.parametrize(("header", "line", "key", "expect"), WRONG_TYPES)
def test_wrong_type_in_file(tmp_path: Path, header: str, line: str, key: str,
                            expect: str) -> None:
    text, n = insert_after(TINY_TOML, header, line)
    exc, p = file_error(tmp_path, text)
    assert exc.key == key and exc.line == n
    assert str(exc).startswith(f"{p}:{n}: {key}: ") and expect in str(exc)


def test_wrong_type_replacing_an_existing_key_in_file(tmp_path: Path) -> None:
    text = TINY_TOML.replace("dim = 2", 'dim = "2"')
    n = text.splitlines().index('dim = "2"') + 1
    exc, p = file_error(tmp_path, text)
    assert str(exc) == f"{p}:{n}: domain.dim: expected a number, got '2'"
    text = TINY_TOML.replace("dim = 2", "dim = 2.0")
    assert "expected an integer" in str(file_error(tmp_path, text)[0])
    text = TINY_TOML.replace("dim = 2", "dim = 4")
    assert "allowed: 2, 3" in str(file_error(tmp_path, text)[0])


@pytest.mark.parametrize(("raw", "key", "expect"), [
    (tiny_scene(liquid=5), "liquid", "expected a table"),
    (tiny_scene(blocks={"phase": "liquid"}), "blocks", "expected an array of tables"),
    (tiny_scene(blocks=[5]), "blocks.0", "expected a table"),
    (tiny_scene(blocks=[{"phase": "water", "lo": [0, 0], "hi": [0.1, 0.1]}]), "blocks.0.phase",
     "allowed: liquid, dust"),
    (tiny_scene(blocks=[{"lo": [0, 0], "hi": [0.1, 0.1]}]), "blocks.0.phase", "required"),
    (tiny_scene(blocks=[{"phase": "liquid", "lo": [0, 0], "hi": [0.1, 0.1], "init": "warm"}]),
     "blocks.0.init", "allowed: hydrostatic, uniform"),
    (tiny_scene(numerics={"t_end": 0.1}), "numerics.dr", "required key is missing"),
    (tiny_scene(domain={"dim": 2, "lo": [0.0, 0.0]}), "domain.hi", "required key is missing"),
    (tiny_scene(domain={"dim": 2, "lo": [0.0, 0.0], "hi": [0.2, 0.2, 0.2]}), "domain.hi",
     "needs 2 values"),
    (tiny_scene(blocks=[{"phase": "liquid", "lo": [0, 0], "hi": [0.1]}]), "blocks.0.hi",
     "needs 2 values"),
    (tiny_scene(numerics={"dr": 0.02, "integrator": "euler"}), "numerics.integrator",
     "allowed: midpoint, pec"),
    (tiny_scene(effects={"theta": "sum"}), "effects.theta",
     "allowed: evolution, summation, none"),
    (tiny_scene(effects={"drag": 3}), "effects.drag", "expected false, a law name or a table"),
    (tiny_scene(blocks=[*tiny_scene()["blocks"], dust_block()],
                effects={"drag": {"law": "stokes"}}), "effects.drag.law",
     "allowed: gidaspow-paper, gidaspow-standard, constant"),
    (tiny_scene(blocks=[*tiny_scene()["blocks"], dust_block()],
                effects={"drag": {"law": "constant"}}), "effects.drag.k", "needs k > 0"),
    (tiny_scene(domain={"dim": 2, "lo": [0.0, 0.0], "hi": [0.2, 0.2], "periodic": ["y"]}),
     "domain.periodic", "cannot be periodic"),
    (tiny_scene(domain={"dim": 2, "lo": [0.0, 0.0], "hi": [0.2, 0.2], "periodic": ["x"]},
                boundaries={"sides": "wall"}), "boundaries.sides", "choose one"),
])
def test_bad_values(raw: dict[str, Any], key: str, expect: str) -> None:
    exc = validate_error(raw)
    assert exc.key == key and expect in str(exc)
    assert str(exc).startswith(f"<scene>: {key}: ")


# ----------------------------------------------------------------------------- ranges
def _set(raw: dict[str, Any], dotted: str, value: Any) -> dict[str, Any]:
    parts = dotted.split(".")
    node: Any = raw
    for p in parts[:-1]:
        node = node[int(p)] if isinstance(node, list) else node.setdefault(p, {})
    node[parts[-1]] = value
    return raw


#: key -> (bad values, good values); what is allowed comes from the schema, except for
#: the intervals the brief fixes (dust theta [0, 0.64), CFL (0, 1])
RANGES = {
    "blocks.1.theta": ([0.64, 0.7, -0.01, 1.0], [0.0, 0.3, 0.639]),
    "sources.0.theta": ([0.0, 0.64, -0.1], [0.01, 0.5]),
    "liquid.rho0": ([0.0, -1000.0], [1000.0]),
    "dust.rho": ([0.0, -2650.0], [2650.0]),
    "liquid.viscosity": ([-1e-3], [1e-3]),  # 0 with no-slip walls: test_wall_condition_is_explicit
    "liquid.sound_speed": ([0.0, -1.0], [10.0]),
    "liquid.gamma": ([0.99, 0.0], [1.0, 7.0]),
    "dust.grain_diameter": ([0.0, -1e-4], [1e-4]),
    "numerics.h_over_dr": ([0.0, -2.0], [1.3, 2.0]),
    "numerics.dr": ([0.0, -0.02], [0.02]),
    "numerics.cfl": ([0.0, -0.5, 1.0001, 2.0], [1e-6, 0.25, 1.0, 1]),
    "numerics.theta_min": ([0.0, 1.0], [0.36]),
    "numerics.t_end": ([0.0, -1.0], [0.01]),
    "numerics.output_interval": ([0.0], [0.01]),
}
FIXED_INTERVALS = {"blocks.1.theta": "[0, 0.64)", "sources.0.theta": "(0, 0.64)",
                   "numerics.cfl": "(0, 1]"}


def schema_key(dotted: str) -> Key:
    section, *_, name = dotted.split(".")
    return (LIST_SECTIONS.get(section) or SCHEMA[section])[name]


def interval(k: Key) -> str:
    """The allowed interval of a key as the messages write it: [lo, hi), (0, inf), ..."""
    lb = "-inf" if k.lo is None else f"{k.lo:g}"
    ub = "inf" if k.hi is None else f"{k.hi:g}"
    return (("(" if k.lo is None or k.lo_open else "[") + f"{lb}, {ub}"
            + (")" if k.hi is None or k.hi_open else "]"))


def _range_scene() -> dict[str, Any]:
    return tiny_scene(blocks=[*tiny_scene()["blocks"], dust_block()],
                      sources=[{"lo": [0.0, 0.18], "hi": [0.2, 0.18], "interval": 0.05,
                                "theta": 0.05}])


@pytest.mark.parametrize("key", sorted(RANGES))
def test_out_of_range(key: str) -> None:
    bad, good = RANGES[key]
    k = schema_key(key)
    allowed = f"allowed: {interval(k)}"
    assert key not in FIXED_INTERVALS or interval(k) == FIXED_INTERVALS[key]
    if k.hi is not None:  # above the top of the range too
        bad = [*bad, k.hi * 10 + 1]
    for v in bad:
        exc = validate_error(_set(_range_scene(), key, v))
        assert exc.key == key, (v, str(exc))
        assert "out of range" in str(exc) and allowed in str(exc), str(exc)
        assert f"{v:g}" in str(exc)
    for v in good:
        validate(_set(_range_scene(), key, v))


@pytest.mark.parametrize("key", ["liquid.rho0", "numerics.t_end", "numerics.dr",
                                 "numerics.surface", "dust.grain_diameter"])
def test_infinite_value_is_out_of_range(key: str) -> None:
    exc = validate_error(_set(_range_scene(), key, math.inf))
    assert exc.key == key and "inf" in str(exc)


def test_out_of_range_in_file_has_line(tmp_path: Path) -> None:
    text = TINY_TOML.replace("theta = 0.1", "theta = 0.64")
    n = text.splitlines().index("theta = 0.64") + 1
    exc, p = file_error(tmp_path, text)
    assert str(exc) == (f"{p}:{n}: blocks.1.theta: 0.64 is out of range "
                        "(allowed: [0, 0.64))")
    text, n = insert_after(TINY_TOML, "[numerics]", "cfl = 1.5")
    exc, p = file_error(tmp_path, text)
    assert str(exc) == f"{p}:{n}: numerics.cfl: 1.5 is out of range (allowed: (0, 1])"


def test_error_in_second_block_points_at_its_line(tmp_path: Path) -> None:
    """Errors in blocks.1 used to point at the line of the key in blocks.0."""
    text = TINY_TOML.replace('lo = [0.0, 0.12]', 'lo = [0.0, 0.12]\ninit = "warm"')
    text, first = insert_after(text, "[[blocks]]", 'init = "hydrostatic"')
    n = text.splitlines().index('init = "warm"') + 1
    exc, _ = file_error(tmp_path, text)
    assert exc.key == "blocks.1.init"
    assert exc.line == n, f"points at line {exc.line} (blocks.0 init is line {first})"


# ----------------------------------------------------------------------------- geometry
@pytest.mark.parametrize(("change", "key"), [
    ({"blocks": [{"phase": "liquid", "lo": [0.0, 0.0], "hi": [0.3, 0.1]}]}, "blocks.0"),
    ({"blocks": [{"phase": "liquid", "lo": [-0.01, 0.0], "hi": [0.2, 0.1]}]}, "blocks.0"),
    ({"blocks": [*tiny_scene()["blocks"], dust_block(hi=(0.2, 0.25))]}, "blocks.1"),
    ({"sources": [{"lo": [0.0, 0.25], "hi": [0.2, 0.25], "interval": 0.1, "theta": 0.1}]},
     "sources.0"),
])
def test_particles_outside_domain(change: dict[str, Any], key: str) -> None:
    exc = validate_error(tiny_scene(**change))
    assert exc.key == key and "outside the domain" in str(exc)
    assert "[0.0, 0.0]..[0.2, 0.2]" in str(exc)  # what is allowed: the domain


def test_block_hi_below_lo() -> None:
    exc = validate_error(tiny_scene(blocks=[{"phase": "liquid", "lo": [0.0, 0.1],
                                             "hi": [0.2, 0.05]}]))
    assert exc.key == "blocks.0.hi" and "below lo" in str(exc)


@pytest.mark.parametrize("change", [{"blocks": []}, {"blocks": [], "sources": []}])
def test_empty_scene(change: dict[str, Any]) -> None:
    exc = validate_error(tiny_scene(**change))
    assert "empty" in str(exc) and "[[blocks]]" in str(exc) and "[[sources]]" in str(exc)
    raw = tiny_scene()
    del raw["blocks"]
    assert "empty" in str(validate_error(raw))


def test_empty_scene_file(tmp_path: Path) -> None:
    text = TINY_TOML.split("[[blocks]]")[0]
    exc, _ = file_error(tmp_path, text)
    assert "the scene is empty" in str(exc)


def test_dust_block_needs_theta_and_liquid_block_refuses_it() -> None:
    b = dust_block()
    del b["theta"]
    exc = validate_error(tiny_scene(blocks=[b]))
    assert exc.key == "blocks.0.theta" and "allowed [0, 0.64)" in str(exc)
    exc = validate_error(tiny_scene(blocks=[{"phase": "liquid", "lo": [0, 0],
                                             "hi": [0.1, 0.1], "theta": 0.1}]))
    assert exc.key == "blocks.0.theta" and "dust blocks" in str(exc)


@pytest.mark.parametrize("offset", [[-1.0, -1.0], [0.5, 1.5]])
def test_offset_outside_the_cell_is_a_scene_error(offset: list[float]) -> None:
    """offset < 0 used to put particles below the block and outside the domain."""
    raw = tiny_scene()
    raw["blocks"][0]["offset"] = offset
    exc = validate_error(raw)
    assert exc.key == "blocks.0.offset" and "out of range" in str(exc)


def test_source_without_interval_is_a_scene_error() -> None:
    """A source without interval used to validate; check and run then raised TypeError."""
    raw = tiny_scene(sources=[{"lo": [0.0, 0.18], "hi": [0.2, 0.18], "theta": 0.05,
                               "velocity": [0.0, -0.1]}])
    exc = validate_error(raw)
    assert exc.key == "sources.0.interval"


# ----------------------------------------------------------------------------- effects
def test_theta_evolution_and_summation_contradict() -> None:
    exc = validate_error(tiny_scene(effects={"theta": ["evolution", "summation"]}))
    assert exc.key == "effects.theta" and "contradict" in str(exc) and "choose one" in str(exc)
    dusty = tiny_scene(blocks=_DUSTY, effects={"theta": ["summation"]})
    assert validate(dusty)["effects"]["theta"] == "summation"


def test_dust_continuity_and_summation_contradict_in_file(tmp_path: Path) -> None:
    text, _ = insert_after(TINY_TOML, "[effects]", "dust-continuity = true\n"
                           "dust-summation = true")
    exc, _ = file_error(tmp_path, text)
    assert "contradict" in str(exc) and "choose one" in str(exc)
    assert exc.key.startswith("effects.dust-")


def test_dust_summation_with_continuity_off_in_file(tmp_path: Path) -> None:
    text, _ = insert_after(TINY_TOML, "[effects]", "dust-continuity = false\n"
                           "dust-summation = true")
    eff = derive_effects(validate(load_scene(write(tmp_path, text))))
    assert "dust-summation" in eff and "dust-continuity" not in eff


def test_dust_summation_alone_in_dict_replaces_default_continuity() -> None:
    raw = tiny_scene(blocks=[*tiny_scene()["blocks"], dust_block()],
                     effects={"dust-summation": True})
    eff = derive_effects(validate(raw))
    assert "dust-summation" in eff and "dust-continuity" not in eff


@pytest.mark.parametrize("lines", ["dust-summation = true",
                                   "# dust-continuity is the default\ndust-summation = true"])
def test_dust_summation_alone_in_file_replaces_default_continuity(tmp_path: Path,
                                                                  lines: str) -> None:
    """Used to be rejected as contradictory (the check searched the file text for the names)."""
    text, _ = insert_after(TINY_TOML, "[effects]", lines)
    eff = derive_effects(validate(load_scene(write(tmp_path, text))))
    assert "dust-summation" in eff and "dust-continuity" not in eff


def test_dust_continuity_and_summation_contradict_in_dict() -> None:
    """Used to be accepted silently (the check searched the file text only)."""
    raw = tiny_scene(blocks=[*tiny_scene()["blocks"], dust_block()])
    raw = apply_overrides(raw, {"effects.dust-continuity": True,
                                "effects.dust-summation": True})
    validate_error(raw)


@pytest.mark.parametrize(("name", "value"), [
    ("drag", "gidaspow-paper"), ("drag", True), ("drag", {"law": "constant", "k": 1.0}),
    ("buoyancy", True), ("deposition", True),
])
def test_coupling_effect_without_dust_is_an_error(name: str, value: Any) -> None:
    exc = validate_error(tiny_scene(effects={name: value}))
    assert exc.key == f"effects.{name}" and "needs a dust phase" in str(exc)


def test_coupling_effect_without_dust_in_file(tmp_path: Path) -> None:
    text = TINY_TOML.split("[[blocks]]\nphase = \"dust\"")[0]
    text, _ = insert_after(text, "[effects]", 'drag = "gidaspow-paper"')
    exc, _ = file_error(tmp_path, text)
    assert exc.key == "effects.drag" and "needs a dust phase" in str(exc)


def test_default_coupling_effects_are_dropped_without_dust() -> None:
    s = validate(tiny_scene(dust={"rho": 2650.0, "grain_diameter": 1e-4}))
    assert derive_effects(s) == LIQUID_EFFECTS
    s = validate(tiny_scene(effects={"drag": False, "buoyancy": False, "deposition": False}))
    assert derive_effects(s) == LIQUID_EFFECTS


def test_dust_effects_appear_with_a_dust_block() -> None:
    s = validate(tiny_scene(blocks=[*tiny_scene()["blocks"], dust_block()]))
    assert set(derive_effects(s)) == set(SEDIMENTATION_EFFECTS)
    s = validate(tiny_scene(blocks=[*tiny_scene()["blocks"], dust_block()],
                            effects={"buoyancy": False, "drag": False, "theta": "none",
                                     "deposition": False}))
    assert set(derive_effects(s)) == {*LIQUID_EFFECTS, "dust-continuity"}


@pytest.mark.parametrize("effects", [
    {"drag": "gidaspow-paper"}, {"buoyancy": True}, {"pressure": True},
    {"laminar-viscosity": True}, {"theta": "summation"}, {"variable-mass": True},
])
def test_effect_without_liquid_is_an_error(effects: dict[str, Any]) -> None:
    exc = validate_error(tiny_scene(blocks=[dust_block(lo=(0.0, 0.0))], effects=effects))
    name = next(iter(effects))
    assert exc.key == f"effects.{name}" and "needs a liquid phase" in str(exc)


@pytest.mark.parametrize("effects", [{"variable-mass": True}, {"theta": "summation"}])
def test_dust_only_effect_without_dust_is_an_error(effects: dict[str, Any]) -> None:
    """Used to be dropped silently (drag/buoyancy/deposition were already rejected)."""
    exc = validate_error(tiny_scene(effects=effects))
    assert "needs a dust phase" in str(exc)


@pytest.mark.parametrize("theta", [[["evolution"]], [{"a": 1}]])
def test_theta_list_of_lists_is_a_scene_error(theta: Any) -> None:
    """Used to raise TypeError (set() of unhashable items)."""
    validate_error(tiny_scene(effects={"theta": theta}))


@pytest.mark.parametrize("params", [1, [1], "x"])
def test_parameters_not_a_table_is_a_scene_error(params: Any) -> None:
    """Used to raise TypeError/ValueError (dict(parameters))."""
    validate_error(tiny_scene(parameters=params))


@pytest.mark.parametrize("top", ['scene = "x"', "scene = 1", "scene = [1]"])
def test_scene_section_not_a_table_is_a_scene_error(tmp_path: Path, top: str) -> None:
    """Used to raise AttributeError in api.prepare."""
    text = top + "\n" + TINY_TOML.replace('[scene]\nname = "tiny"\n', "")
    p = write(tmp_path, text)
    exc = scene_error(lambda: prepare(p))
    assert exc.key == "scene"


@pytest.mark.parametrize("value", [1, 2.5, True])
def test_boundaries_not_a_table_is_a_scene_error(value: Any) -> None:
    """Used to raise TypeError (set(boundaries))."""
    exc = validate_error(tiny_scene(boundaries=value))
    assert exc.key == "boundaries"


@pytest.mark.parametrize("case", ["[0]", "{a = 1}"])
def test_case_name_not_a_string_is_a_scene_error(tmp_path: Path, case: str) -> None:
    """Used to raise TypeError (unhashable) in cases.get_case."""
    text = TINY_TOML.replace('name = "tiny"', f'name = "tiny"\ncase = {case}')
    exc = scene_error(lambda: prepare(write(tmp_path, text)))
    assert exc.key == "scene.case"


def test_infinite_surface_is_a_scene_error() -> None:
    """surface = inf used to validate and then hang build() (solve_ivp from y = inf)."""
    validate_error(tiny_scene(numerics={"dr": 0.02, "surface": math.inf}))


def test_semantic_error_in_file_has_line(tmp_path: Path) -> None:
    """The semantic checks (effects, geometry) used to report no line."""
    text, n = insert_after(TINY_TOML, "[effects]", 'theta = ["evolution", "summation"]')
    exc, _ = file_error(tmp_path, text)
    assert exc.key == "effects.theta" and exc.line == n


_DUSTY = [*tiny_scene()["blocks"], dust_block(0.5)]
_SOURCE = {"lo": [0.0, 0.18], "hi": [0.2, 0.18], "interval": 0.05, "theta": 0.5}


@pytest.mark.parametrize("change", [
    {"liquid": {"sound_speed": 1e-50}},
    {"blocks": _DUSTY, "liquid": {"viscosity": 1e-100}},
    {"sources": [_SOURCE], "dust": {"rho": 5e-324}},
    {"sources": [{**_SOURCE, "theta": 5e-324}], "dust": {"rho": 0.5}},
    {"sources": [{**_SOURCE, "theta": 1e-300}], "liquid": {"rho0": 1e-273, "viscosity": 747.0}},
    {"blocks": _DUSTY, "dust": {"grain_diameter": 1e200}},
    {"numerics": {"dr": 1e105}, "domain": {"dim": 3, "lo": [0, 0, 0], "hi": [0.2, 0.2, 0.2]},
     "blocks": [{"phase": "liquid", "lo": [0, 0, 0], "hi": [0.2, 0.1, 0.2]}]},
], ids=["sound_speed", "viscosity", "dust-rho", "source-theta-denormal", "source-theta",
        "grain", "dr-3d"])
@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_extreme_numbers_fail_cleanly(change: dict[str, Any]) -> None:
    """Values at the edge of float range: rejected by the schema or run, never another
    exception (they used to raise IndexError, ZeroDivisionError, OverflowError)."""
    with contextlib.suppress(SceneError, SphvalError):
        scene = validate(tiny_scene(**change))
        check_report(scene, threads=1)
        build(scene, threads=1).sim.advance(1.0, max_steps=2)


# ----------------------------------------------------------------------------- syntax
@pytest.mark.parametrize(("old", "new"), [
    ("t_end = 0.01", "t_end = = 0.01"),
    ("[numerics]", "[numerics"),
    ("rho0 = 1000.0", "rho0 = 1000.0.0"),
    ('name = "tiny"', 'name = "tiny'),
    ("hi = [0.2, 0.2]", "hi = [0.2, 0.2"),
])
def test_toml_syntax_error_has_parser_line(tmp_path: Path, old: str, new: str) -> None:
    text = TINY_TOML.replace(old, new, 1)
    n = text.splitlines().index(new) + 1
    p = write(tmp_path, text)
    with pytest.raises(tomllib.TOMLDecodeError) as parser:
        tomllib.loads(text)
    parser_line = int(re.search(r"line (\d+)", str(parser.value)).group(1))
    exc = scene_error(lambda: load_scene(p))
    assert "TOML syntax error" in str(exc)
    assert exc.line == parser_line
    assert parser_line == n or new.startswith("hi = [")  # an unclosed array: where it ends
    assert str(exc).startswith(f"{p}:{parser_line}: ")


def test_missing_file_suggests_builtin() -> None:
    exc = scene_error(lambda: load_scene("hydrostatc"))
    assert "did you mean 'hydrostatic'" in str(exc) and "built-in" in str(exc)
    exc = scene_error(lambda: prepare("/nonexistent/scene.toml"))
    assert str(exc).startswith("/nonexistent/scene.toml")


# ----------------------------------------------------------------------------- overrides
def test_override_unknown_section() -> None:
    raw = load_scene("hydrostatic")
    exc = scene_error(lambda: apply_overrides(raw, {"numerix.cfl": 0.2}))
    assert exc.key == "numerix" and "did you mean 'numerics'" in str(exc)
    assert exc.source == raw["_source"]
    exc = scene_error(lambda: prepare("hydrostatic", {"numerix.cfl": 0.2}))
    assert "did you mean 'numerics'" in str(exc)


@pytest.mark.parametrize(("dotted", "key", "expect"), [
    ("blocks.3.theta", "blocks.3", "(0..0)"),
    ("blocks.x.theta", "blocks.x", "out of range"),
    ("blocks.1", "blocks.1", "out of range"),
    ("domain.lo.2", "domain.lo.2", "out of range"),
])
def test_override_index_out_of_range(dotted: str, key: str, expect: str) -> None:
    exc = scene_error(lambda: prepare("hydrostatic", {dotted: 0.1}))
    assert exc.key == key and expect in str(exc)


def test_override_unknown_key_and_bad_value() -> None:
    exc = scene_error(lambda: prepare("hydrostatic", {"numerics.cfll": 0.2}))
    assert exc.key == "numerics.cfll" and "did you mean 'cfl'" in str(exc)
    exc = scene_error(lambda: prepare("hydrostatic", {"numerics.cfl": 2.0}))
    assert exc.key == "numerics.cfl" and "(0, 1]" in str(exc)
    exc = scene_error(lambda: prepare("hydrostatic", {"numerics.cfl": "fast"}))
    assert "expected a number, got 'fast'" in str(exc)


def test_override_error_does_not_blame_the_file_line() -> None:
    """A bad --set value used to be reported at the file's (valid) line of that key."""
    exc = scene_error(lambda: prepare("hydrostatic", {"numerics.cfl": 2.0}))
    assert exc.line is None


def test_undotted_override_of_plain_case_is_rejected() -> None:
    exc = scene_error(lambda: prepare("hydrostatic", {"theta_d": 0.1}))
    assert "unknown parameter" in str(exc) and "theta_d" in str(exc)
    assert "numerics.t_end" in str(exc)  # what is allowed


@pytest.mark.parametrize("dotted", ["numerics.cfl.x", "scene.name.x", "numerics.cfl.x.y"])
def test_override_through_a_scalar_is_a_scene_error(dotted: str) -> None:
    """A dotted path through a value used to raise TypeError."""
    scene_error(lambda: prepare("hydrostatic", {dotted: 1}))


@pytest.mark.parametrize("name", BUILTINS)
def test_override_t_end_for_every_case(name: str) -> None:
    s = prepare(name, {"t_end": 0.1})
    assert s["numerics"]["t_end"] == 0.1
    if name == "sedimentation":
        assert s["parameters"]["t_end"] == 0.1
        assert s["outputs"]["profiles"] == [0.1]


def test_override_dotted_numerics_for_plain_scene() -> None:
    s = prepare("hydrostatic", {"numerics.cfl": 0.2, "numerics.h_over_dr": 1.5,
                                "outputs.snapshots": [0.05]})
    assert s["numerics"]["cfl"] == 0.2 and s["outputs"]["snapshots"] == [0.05]
    cfg = core_config(s)
    assert cfg.c_cfl == 0.2 and cfg.h == pytest.approx(1.5 * s["numerics"]["dr"])
    s = prepare("dam-break", {"blocks.0.init": "uniform", "liquid.alpha": 0.1})
    assert s["blocks"][0]["init"] == "uniform" and s["liquid"]["alpha"] == 0.1
    raw = load_scene("hydrostatic")
    assert apply_overrides(raw, {"numerics.cfl": 0.2}) is not raw
    assert raw["numerics"]["cfl"] == 0.25  # the original is untouched


def test_override_sedimentation_parameters() -> None:
    s = prepare("sedimentation", {"variant": "closed-box", "theta_d": 0.05})
    assert s["parameters"]["variant"] == "closed-box" and s["parameters"]["theta_d"] == 0.05
    assert s["boundaries"]["top"] == "lid"
    dust = [b for b in s["blocks"] if b["phase"] == "dust"]
    assert len(dust) == 1 and dust[0]["theta"] == 0.05
    assert s["domain"]["hi"][1] == pytest.approx(s["parameters"]["height"])
    # dotted keys still apply on top of the generated scene
    s = prepare("sedimentation", {"rows": 20, "numerics.cfl": 0.2})
    assert s["numerics"]["cfl"] == 0.2 and s["numerics"]["dr"] == pytest.approx(0.05)
    b = build(s, threads=1)
    assert b.sim.count(LIQUID) == 20 and b.sim.count(DUST) == 4


@pytest.mark.parametrize(("params", "key", "expect"), [
    ({"thetad": 0.1}, "thetad", "did you mean 'theta_d'"),
    ({"varaint": "closed-box"}, "varaint", "did you mean 'variant'"),
    ({"theta_d": 0.7}, "theta_d", "allowed [0, 0.64)"),
    ({"theta_d": -0.1}, "theta_d", "allowed [0, 0.64)"),
    ({"theta_d": "a"}, "theta_d", "expected a finite number"),
    ({"rows": 3}, "rows", "an integer in [10, "),
    ({"rows": 10.5}, "rows", "an integer in [10, "),
    ({"rows": 10**9}, "rows", "an integer in [10, "),
    ({"variant": "x"}, "variant",
     "allowed constant-mass, variable-mass, closed-box, theta-summation"),
    ({"drag_law": "stokes"}, "drag_law", "allowed gidaspow-paper"),
    ({"cfl": 1.5}, "cfl", "allowed (0, 1]"),
    ({"layer_lo": 0.95}, "layer_lo", "0 < layer_lo < layer_hi < 1"),
    ({"drag_law": "constant", "drag_k": 0.0}, "drag_k", "drag_k must be > 0"),
])
def test_bad_sedimentation_parameters(params: dict[str, Any], key: str, expect: str) -> None:
    exc = scene_error(lambda: prepare("sedimentation", params))
    assert expect in str(exc), str(exc)
    assert exc.source == str(builtin_cases()["sedimentation"])
    assert exc.key == f"parameters.{key}"
    assert exc.line is None  # the value came from the command line, not the file
    assert key in exc.problem


@pytest.mark.parametrize("rows", [math.nan, math.inf])
def test_non_finite_rows_is_a_parameter_error(rows: float) -> None:
    """rows = nan / inf used to raise ValueError / OverflowError from int(rows)."""
    exc = scene_error(lambda: prepare("sedimentation", {"rows": rows}))
    assert exc.key == "parameters.rows"


def test_unknown_case_parameter_lists_allowed() -> None:
    exc = scene_error(lambda: prepare("sedimentation", {"thetad": 0.1}))
    allowed = str(exc).split("allowed:", 1)[1]
    assert all(k in allowed for k in SED_DEFAULTS)


def test_bad_case_parameter_in_file(tmp_path: Path) -> None:
    text = load_scene("sedimentation")["_text"].replace("theta_d = 0.02", "theta_d = 0.7")
    p = write(tmp_path, text, "sed.toml")
    exc = scene_error(lambda: prepare(p))
    assert str(exc).startswith(f"{p}") and "theta_d = 0.7" in str(exc)


def test_bad_case_parameter_in_file_has_line(tmp_path: Path) -> None:
    """Case-parameter errors used to name only 'parameters', without the line."""
    text = load_scene("sedimentation")["_text"].replace("theta_d = 0.02", "theta_d = 0.7")
    n = next(i for i, raw in enumerate(text.splitlines(), 1) if raw.startswith("theta_d"))
    exc = scene_error(lambda: prepare(write(tmp_path, text, "sed.toml")))
    assert exc.line == n


def test_unknown_case_is_a_scene_error(tmp_path: Path) -> None:
    text = TINY_TOML.replace('name = "tiny"', 'name = "tiny"\ncase = "sedimentaton"')
    exc = scene_error(lambda: prepare(write(tmp_path, text)))
    assert exc.key == "scene.case" and "sedimentation" in str(exc)


def test_sedimentation_without_dust_is_allowed() -> None:
    """theta_d = 0 used to be rejected: the generated scene set drag without dust."""
    s = prepare("sedimentation", {"theta_d": 0.0})
    assert not DUST_EFFECTS & set(derive_effects(s))


# ----------------------------------------------------------------------------- the run
def _advance(scene: Mapping[str, Any], steps: int) -> Any:
    from sphval.run import _Sources

    b = build(scene, threads=1)
    _Sources(b, 1.0).inject_due(b.sim)  # the first source row (the curtain's dust)
    b.sim.advance(1.0, max_steps=steps)
    assert b.sim.steps == steps
    return b.sim


def test_empty_dust_phase_is_bitwise_invisible() -> None:
    """A liquid-only scene runs bitwise identically with a declared but empty dust phase
    (dust properties given, coupling effects at their defaults, no dust block)."""
    small = {"numerics.dr": 0.025, "t_end": 0.02}
    plain = prepare("hydrostatic", small)
    with_dust = prepare("hydrostatic", {**small, "dust.rho": 1500.0,
                                        "dust.grain_diameter": 1.0e-4})
    assert with_dust["dust"]["rho"] == 1500.0 and with_dust["effects"]["drag"] is not None
    assert derive_effects(with_dust) == derive_effects(plain) == LIQUID_EFFECTS
    a, b = _advance(plain, 40), _advance(with_dust, 40)
    assert a.count(LIQUID) == b.count(LIQUID) == 400 and a.count(DUST) == b.count(DUST) == 0
    for name in ("x", "y", "vx", "vy", "rhohat", "theta", "mass", "pressure"):
        assert np.array_equal(a.get(LIQUID, name), b.get(LIQUID, name)), name
    assert a.time == b.time
    assert a.counters() == b.counters()


CASES_AND_VARIANTS = [(name, {}) for name in BUILTINS] + [
    ("sedimentation", {"variant": v}) for v in sorted(VARIANTS) if v != "constant-mass"]


@pytest.mark.parametrize(("name", "params"), CASES_AND_VARIANTS,
                         ids=[n + "-" + p.get("variant", "") for n, p in CASES_AND_VARIANTS])
def test_only_derived_effects_do_work(name: str, params: dict[str, Any]) -> None:
    """Every effect outside derive_effects (and the geometric ones) reads zero pairs and
    zero passes; every derived effect did some work."""
    scene = prepare(name, params)
    sim = _advance(scene, 5)
    counters = sim.counters()
    assert set(counters) == set(EFFECTS)
    derived = set(derive_effects(scene))
    cfg = core_config(scene)
    geometric = set()
    if sim.count(LIQUID):
        geometric.add("liquid-continuity")
    if any(cfg.wall_lo) or any(cfg.wall_hi):
        geometric.add("walls")
    if any(cfg.periodic):
        geometric.add("periodic")
    assert geometric <= GEOMETRIC_EFFECTS and not derived & GEOMETRIC_EFFECTS
    for eff, c in counters.items():
        if eff not in derived | geometric:
            assert c == {"pairs": 0, "passes": 0}, (eff, c)
    assert set(effects_used(counters)) == derived | geometric


# ----------------------------------------------------------------------------- properties
MAX_PARTICLES = 4000
MAX_CELLS = 2e6
EXAMPLES = int(os.environ.get("SPHVAL_HYPOTHESIS_EXAMPLES", "100"))
TIME_LIMIT_S = 10.0
DRAG_LAWS = ("gidaspow-paper", "gidaspow-standard", "constant")
THETA_CHOICES = ("evolution", "summation", "none")


class Hang(Exception):
    """A scene took longer than TIME_LIMIT_S to validate, build or take two steps."""


@contextlib.contextmanager
def time_limit(seconds: float) -> Iterator[None]:
    def handler(signum: int, frame: Any) -> None:
        raise Hang(f"no result after {seconds} s")

    old = signal.signal(signal.SIGALRM, handler)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def _axis_points(lo: float, hi: float, dr: float, off: float) -> float:
    n = math.floor((hi - lo) / dr - off + 1e-9) + 1
    return max(n, 0)


def particle_estimate(scene: Mapping[str, Any]) -> float:
    """Particles build() creates (the lattice count of every block), inf if unknowable."""
    dr = scene["numerics"]["dr"]
    dim = scene["domain"]["dim"]
    total = 0.0
    try:
        for b in scene["blocks"]:
            off = b["offset"] if b["offset"] is not None else [0.5] * dim
            n = 1.0
            for a in range(dim):
                n *= _axis_points(b["lo"][a], b["hi"][a], dr, off[a] if a < len(off) else 0.5)
            total += n
    except (OverflowError, ValueError, ZeroDivisionError):
        return math.inf
    return total


def cell_estimate(scene: Mapping[str, Any]) -> float:
    """Neighbour cells (size 2h) of the domain box: the core allocates them all, so a big
    mostly empty domain is slow and memory-hungry although legal (the core allows 2e8
    cells, several GB) -- the property tests keep to small domains."""
    h = scene["numerics"]["h_over_dr"] * scene["numerics"]["dr"]
    try:
        return math.prod(max(1.0, (b - a) / (2 * h))
                         for a, b in zip(scene["domain"]["lo"], scene["domain"]["hi"],
                                         strict=True))
    except (OverflowError, ValueError, ZeroDivisionError):
        return math.inf


def exercise(make: Callable[[], dict[str, Any]]) -> None:
    """make() either raises a good SceneError, or its scene checks, builds and steps; no
    other exception, no hang."""
    try:
        with time_limit(TIME_LIMIT_S):
            scene = make()
    except (SceneError, SphvalError) as exc:
        assert_good_message(exc)
        return
    assume(particle_estimate(scene) <= MAX_PARTICLES)
    assume(cell_estimate(scene) <= MAX_CELLS)
    try:
        with time_limit(TIME_LIMIT_S):
            check_report(scene, threads=1)
            b = build(scene, threads=1)
            b.sim.advance(scene["numerics"]["t_end"], max_steps=2)
    except (SceneError, SphvalError) as exc:
        assert_good_message(exc)
    except Exception as exc:
        assume(known_crash(exc) is None)
        raise


#: (exception type, sphval function it escapes from) of known crashes on extreme but
#: schema-valid numbers; the property tests skip exactly these (empty: all fixed)

KNOWN_CRASHES: tuple[tuple[type[BaseException], str], ...] = ()  # none left


def known_crash(exc: BaseException) -> str | None:
    frames = [f.name for f in traceback.extract_tb(exc.__traceback__)
              if f"{os.sep}sphval{os.sep}" in f.filename
              and f"{os.sep}tests{os.sep}" not in f.filename]
    for typ, func in KNOWN_CRASHES:
        if isinstance(exc, typ) and frames and frames[-1] == func:
            return "test_extreme_numbers_fail_cleanly"
    return None


JUNK = st.one_of(
    st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(),
    st.text(max_size=6),
    st.lists(st.one_of(st.integers(-3, 3), st.floats(-2, 2), st.text(max_size=3)), max_size=4),
    st.dictionaries(st.text(max_size=5), st.integers(-3, 3), max_size=2),
)
JUNK_KEY = st.text(st.characters(codec="ascii", categories=("L", "N", "P")), min_size=1,
                   max_size=10)
#: top-level junk: not the keys sphval itself adds to a loaded scene (_source, _text, ...),
#: which a file cannot set (load_scene overwrites them)
TOP_KEY = JUNK_KEY.filter(lambda k: k not in INTERNAL_KEYS)


def _valid(draw: Any, key: Key, path: str, ctx: dict[str, Any]) -> Any:
    """A value of the key's type (mostly within its range), coordinated with the geometry
    for the keys that place particles."""
    dim, lo, hi, dr = ctx["dim"], ctx["lo"], ctx["hi"], ctx["dr"]
    special: dict[str, Callable[[], Any]] = {
        "domain.dim": lambda: dim,
        "domain.lo": lambda: list(lo), "domain.hi": lambda: list(hi),
        "domain.periodic": lambda: draw(st.lists(st.sampled_from(("x", "z")[: dim - 1]),
                                                 max_size=1)),
        "numerics.dr": lambda: dr,
        "numerics.h_over_dr": lambda: draw(st.floats(0.6, 3.0)),
        "numerics.t_end": lambda: draw(st.floats(1e-5, 0.1)),
        "numerics.surface": lambda: draw(st.floats(lo[1], hi[1] + 0.1)),
        "numerics.dt_max": lambda: draw(st.floats(1e-6, 1.0)),
        "dust.grain_diameter": lambda: draw(st.floats(1e-5, 1e-2)),
        "velocity": lambda: draw(st.lists(st.floats(-1, 1), min_size=dim, max_size=dim)),
        "offset": lambda: draw(st.lists(st.floats(0, 1), min_size=dim, max_size=dim)),
    }
    short = path.rsplit(".", 1)[-1] if path.startswith(("blocks", "sources")) else path
    if short in special:
        return special[short]()
    if key.kind == "bool":
        return draw(st.booleans())
    if key.kind == "str":
        return draw(st.sampled_from(key.choices) if key.choices else st.text(max_size=12))
    if key.kind == "strs":
        return draw(st.lists(st.sampled_from(key.choices), max_size=2, unique=True))
    if key.kind == "int":
        return draw(st.sampled_from([int(c) for c in key.choices]))
    if key.kind == "float":
        lo_v = key.lo if key.lo is not None else -1e3
        hi_v = key.hi if key.hi is not None else max(lo_v, 0.0) + 1e4
        return draw(st.floats(lo_v, hi_v, exclude_min=key.lo_open and key.lo is not None,
                              exclude_max=key.hi_open and key.hi is not None))
    if key.kind == "floats":
        return draw(st.lists(st.floats(0, 1), max_size=3))
    if key.kind == "drag":
        return draw(st.one_of(
            st.just(False), st.just(True), st.sampled_from(DRAG_LAWS),
            st.fixed_dictionaries({"law": st.sampled_from(DRAG_LAWS)},
                                  optional={"blend": st.booleans(),
                                            "k": st.floats(0, 1e4)})))
    if key.kind == "any":
        return draw(st.one_of(st.sampled_from(THETA_CHOICES),
                              st.lists(st.sampled_from(THETA_CHOICES), max_size=2)))
    raise AssertionError(key.kind)


def _junk(draw: Any, ctx: dict[str, Any], rarity: int = 1) -> bool:
    """True with probability 1 / (rarity * ctx['junk']) (never for a clean scene)."""
    n = ctx["junk"] * rarity
    return n > 0 and draw(st.integers(0, n - 1)) == n - 1


def _value(draw: Any, key: Key, path: str, ctx: dict[str, Any]) -> Any:
    return draw(JUNK) if _junk(draw, ctx) else _valid(draw, key, path, ctx)


def _table(draw: Any, schema: Mapping[str, Key], path: str, ctx: dict[str, Any],
           must: tuple[str, ...] = ()) -> Any:
    if _junk(draw, ctx, 4):
        return draw(JUNK)  # not a table at all
    keys = set(draw(st.lists(st.sampled_from(sorted(schema)), unique=True)))
    keys |= {k for k in must if not _junk(draw, ctx, 2)}
    out = {k: _value(draw, schema[k], f"{path}.{k}", ctx) for k in sorted(keys)}
    if _junk(draw, ctx, 2):
        out[draw(JUNK_KEY)] = draw(JUNK)
    return out


def _region(draw: Any, ctx: dict[str, Any], flat: bool = False) -> tuple[list[float], ...]:
    lo, hi = ctx["lo"], ctx["hi"]
    a = [draw(st.floats(0, 1)) for _ in lo]
    b = [draw(st.floats(0, 1)) for _ in lo]
    rlo = [lo[i] + min(a[i], b[i]) * (hi[i] - lo[i]) for i in range(len(lo))]
    rhi = [lo[i] + max(a[i], b[i]) * (hi[i] - lo[i]) for i in range(len(lo))]
    if flat:
        rhi[1] = rlo[1]
    return rlo, rhi


@st.composite
def random_scenes(draw: Any) -> dict[str, Any]:
    """Scenes built from SCHEMA/BLOCK_SCHEMA/SOURCE_SCHEMA: random subsets of sections and
    keys, values of the right type (mostly) or of any type."""
    dim = draw(st.sampled_from((2, 2, 3)))
    lo = [draw(st.floats(-0.2, 0.2)) for _ in range(dim)]
    hi = [x + draw(st.floats(0.05, 0.3)) for x in lo]
    cells = draw(st.integers(2, 30 if dim == 2 else 10))
    ctx = {"dim": dim, "lo": lo, "hi": hi,
           "dr": max(h - x for x, h in zip(lo, hi, strict=True)) / cells,
           # 1 / junk: chance of a value of a random type (0: a clean scene)
           "junk": draw(st.sampled_from((0, 0, 6, 20)))}
    scene: dict[str, Any] = {}
    for sec, schema in SCHEMA.items():
        if sec == "parameters":
            if _junk(draw, ctx, 2):
                scene[sec] = draw(st.one_of(JUNK, st.dictionaries(JUNK_KEY, JUNK, max_size=2)))
            continue
        must = {"domain": ("dim", "lo", "hi"), "numerics": ("dr",)}.get(sec, ())
        if must or draw(st.booleans()):
            scene[sec] = _table(draw, schema, sec, ctx, must)
    for name, schema in LIST_SECTIONS.items():
        if name == "sources" and draw(st.booleans()):
            continue
        items = []
        n_items = 0 if _junk(draw, ctx, 2) else draw(st.integers(1, 3 if name == "blocks" else 1))
        for i in range(n_items):
            must = tuple(k for k in ("phase", "lo", "hi", "theta", "interval") if k in schema)
            item = _table(draw, schema, f"{name}.{i}", ctx, must=must)
            if isinstance(item, dict):
                if draw(st.integers(0, 9)) < 9:
                    rlo, rhi = _region(draw, ctx, flat=name == "sources")
                    item["lo"], item["hi"] = rlo, rhi
                if name == "blocks" and item.get("phase") == "liquid" and \
                        draw(st.integers(0, 4)) < 4:
                    item.pop("theta", None)
                if name == "blocks" and item.get("phase") == "dust" and "theta" in item and \
                        draw(st.integers(0, 4)) < 4:
                    item["theta"] = draw(st.floats(0.0, 0.6))
            items.append(item)
        scene[name] = draw(JUNK) if _junk(draw, ctx, 4) else items
    if _junk(draw, ctx, 2):
        scene[draw(TOP_KEY)] = draw(JUNK)
    return scene


_BUILTIN_RAW = {name: load_scene(name) for name in BUILTINS}


def _paths(node: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = []
    items = node.items() if isinstance(node, dict) else enumerate(node) \
        if isinstance(node, list) else ()
    for k, v in items:
        if isinstance(k, str) and k.startswith("_"):
            continue
        out.append((*prefix, k))
        out.extend(_paths(v, (*prefix, k)))
    return out


def _parent(root: Any, path: tuple[Any, ...]) -> Any:
    node = root
    for k in path[:-1]:
        node = node[k]
    return node


@st.composite
def mutated_builtins(draw: Any) -> tuple[str, dict[str, Any]]:
    """A built-in scene with 1-3 mutations: drop a key, change a value's type, set a random
    number, add a junk key or section."""
    name = draw(st.sampled_from(BUILTINS))
    raw = copy.deepcopy(_BUILTIN_RAW[name])
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(raw)
        what = draw(st.sampled_from(("drop", "retype", "number", "junk-key", "junk-section")))
        if what == "junk-section" or not paths:
            raw[draw(TOP_KEY)] = draw(st.one_of(JUNK, st.dictionaries(JUNK_KEY, JUNK,
                                                                       max_size=2)))
            continue
        path = draw(st.sampled_from(paths))
        parent = _parent(raw, path)
        last = path[-1]
        if what == "drop":
            del parent[last]
        elif what == "retype":
            parent[last] = draw(JUNK)
        elif what == "number":
            parent[last] = draw(st.one_of(st.integers(-1000, 10**6), st.floats(),
                                          st.floats(-2.0, 2.0)))
        else:
            target = parent[last] if isinstance(parent[last], dict) else parent
            if isinstance(target, dict):
                target[draw(TOP_KEY if target is raw else JUNK_KEY)] = draw(JUNK)
    return name, raw


NUMERIC_WARNINGS = pytest.mark.filterwarnings("ignore::RuntimeWarning")
PROPERTY = settings(max_examples=EXAMPLES, deadline=None, database=None, print_blob=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                           HealthCheck.data_too_large])


@NUMERIC_WARNINGS
@PROPERTY
@given(random_scenes())
def test_random_scenes_fail_cleanly_or_run(raw: dict[str, Any]) -> None:
    exercise(lambda: validate(raw))


@NUMERIC_WARNINGS
@PROPERTY
@given(mutated_builtins())
def test_mutated_builtin_scenes_fail_cleanly_or_run(case: tuple[str, dict[str, Any]]) -> None:
    name, raw = case

    def make() -> dict[str, Any]:
        with mock.patch.object(api, "load_scene", return_value=raw):
            return prepare(name)

    exercise(make)


def test_random_scene_strategy_reaches_valid_scenes() -> None:
    """The strategy is not all rejections: a fixed sample has scenes that validate."""
    valid = 0

    @settings(max_examples=60, deadline=None, database=None, derandomize=True,
              suppress_health_check=list(HealthCheck))
    @given(random_scenes())
    def count(raw: dict[str, Any]) -> None:
        nonlocal valid
        with contextlib.suppress(SceneError):
            validate(raw)
            valid += 1

    count()
    assert valid >= 5


def test_schemas_cover_the_builtin_scene_keys() -> None:
    """The schemas the strategies draw from cover every key of the built-in files."""
    for name, raw in _BUILTIN_RAW.items():
        for sec, table in raw.items():
            if sec.startswith("_") or sec == "parameters":
                continue
            schema = LIST_SECTIONS.get(sec) or SCHEMA[sec]
            rows = table if isinstance(table, list) else [table]
            for row in rows:
                assert set(row) <= set(schema), (name, sec)
    assert set(BLOCK_SCHEMA) >= {"phase", "lo", "hi", "theta"}
    assert set(SOURCE_SCHEMA) >= {"lo", "hi", "interval", "theta"}


def test_wall_condition_is_explicit() -> None:
    """boundaries.wall: no-slip runs the laminar viscosity (and cannot switch it off or run
    with mu = 0); free-slip leaves it to effects.laminar-viscosity and tells the core."""
    from sphval.model.build import core_config

    s = validate(tiny_scene())
    assert "laminar-viscosity" in derive_effects(s) and not core_config(s).wall_free_slip
    s = validate(tiny_scene(boundaries={"wall": "free-slip"}))
    assert "laminar-viscosity" not in derive_effects(s) and core_config(s).wall_free_slip
    s = validate(tiny_scene(boundaries={"wall": "free-slip"},
                            effects={"laminar-viscosity": True}))
    assert "laminar-viscosity" in derive_effects(s)
    with pytest.raises(SceneError) as exc:
        validate(tiny_scene(effects={"laminar-viscosity": False}))
    assert exc.value.key == "effects.laminar-viscosity"
    with pytest.raises(SceneError) as exc:
        validate(tiny_scene(liquid={"viscosity": 0.0}))
    assert exc.value.key == "liquid.viscosity"
    validate(tiny_scene(liquid={"viscosity": 0.0}, boundaries={"wall": "free-slip"}))
    for name in builtin_cases():  # every built-in scene states its wall condition
        text = load_scene(name)["_text"]
        assert re.search(r'^wall = "(no-slip|free-slip)"', text, re.M), name
