"""The hard-case suite (docs/model.md §10; sphval.cases.hard, sphval/scenes/hard-*.toml).

Every case runs here at its *reduced* size (sphval.cases.hard.HARD_CASES[name].reduced: fewer
rows, shorter t_end, a coarser dam break; the long versions run with ``sphval study
default --full`` or ``sphval hard --full``).  The references are independent of the
simulation: free fall, the analytic settling and terminal velocities (sphval.analytic,
docs/model.md §4.5, §6.1), exact mass conservation and the domain box.

A case that exposes a defect of the core is marked ``xfail(strict=True)`` with the
reproduction in the reason (none at present: the dust pile's was the agitation fixed by the
dust wall ghosts, docs/model.md §9).
"""

from __future__ import annotations

import functools
import html
import math
from pathlib import Path

import numpy as np
import pytest

from sphval import analytic
from sphval.api import prepare
from sphval.cases.hard import HARD_CASES, Outcome, evaluate
from sphval.cases.hard.base import write_outcomes
from sphval.cases.hard.signals import chattering_index
from sphval.core import DUST
from sphval.model import SceneError, build, builtin_cases, load_scene


@functools.cache
def outcome(name: str) -> Outcome:
    """The reduced run of a hard case (once per session)."""
    return evaluate(name, "reduced", threads=1)


def test_hard_scenes_are_built_in_with_their_pass_criterion() -> None:
    cases = builtin_cases()
    assert set(HARD_CASES) == {n for n in cases if n.startswith("hard-")}
    for name in HARD_CASES:
        raw = load_scene(name)
        assert raw["scene"]["name"] == name
        assert "pass:" in raw["scene"]["description"]
        assert len(raw["scene"]["pass_criterion"]) > 40
        scene = prepare(name)
        assert scene["numerics"]["t_end"] > 0


#: immersed-row mean velocity against the single-grain velocity: measured -0.75 % (main,
#: 2026-12-15; against the layer's v_term +0.15 %); gate 2.5x.  The case's acceptance
#: figure (10 % of v_term, docs/model.md §10) stays in the hard-case report.
IMMERSED_ERR_MAX = 0.019

#: hard cases whose reduced run takes about a minute: run by make validate (pytest -m
#: validation), not by make test; the report's part 9 runs every hard case
LONG_HARD_CASES = ("hard-long-run",)


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.validation)
                                  if n in LONG_HARD_CASES else n for n in HARD_CASES])
def test_hard_case_reduced(name: str) -> None:
    o = outcome(name)
    assert o.passed, (o.failed_checks(), o.figure, o.notes)
    assert o.steps > 0 and o.wall_time_s > 0


def test_dust_pile_theta_laws_agree_with_each_other() -> None:
    """A consistency check of two paths of the code, not a validation: (19) is the time
    derivative of (22), so with deposited dust kept in the theta sum (it still fills its
    volume, csrc/neighbours.c) the two give the same range of theta_L over the pile (before,
    a deposited row left the sum in one step, theta and the pressure at the bottom jumped,
    and the energy check stopped the (22) run at 0.41 s).  The validation of the pile is its
    criterion against the settling time and the packing limit (sphval.cases.hard)."""
    v = outcome("hard-dust-pile").values
    assert v["(22)_steps"] > 0.9 * v["(19)_steps"]
    assert v["(22)_theta_min"] == pytest.approx(v["(19)_theta_min"], abs=0.01)
    assert v["(22)_theta_min"] < 0.9  # the pile really lowers theta_L


def test_chattering_index_detects_step_frequency_flips() -> None:
    """The chattering measures of hard-gidaspow-switch can fail: a settling curve with an
    acoustic ringing (period 800 steps, 5 % of its scale) has no step-band content and
    almost no flips; a 1 % alternation at the step frequency (a K flipping between the
    branches) gives a step-band rms of exactly 1 % and a flip rate of 1; an alternation
    that grows gives a growth ratio > 2; per-step noise gives flips."""
    n = np.arange(6000)
    smooth = -1.0 + 0.05 * np.sin(2 * np.pi * n / 800)
    amp, flips, growth = chattering_index(smooth, 1.0)
    assert amp < 1e-9 and flips < 0.01 and growth <= 1.0
    amp, flips, _ = chattering_index(smooth + 0.01 * (-1.0) ** n, 1.0)
    assert amp == pytest.approx(0.01, rel=1e-6) and flips == 1.0
    amp, _, _ = chattering_index(smooth + 0.01 * np.sin(2 * np.pi * n / 3), 1.0)
    assert amp == pytest.approx(0.01 / math.sqrt(2), rel=1e-6)
    _, _, growth = chattering_index(smooth + 1e-4 * np.exp(n / 2000) * (-1.0) ** n, 1.0)
    assert growth > 2.0
    noise = np.random.default_rng(1).standard_normal(n.size)
    _, flips, _ = chattering_index(smooth + 1e-3 * noise, 1.0)
    assert flips > 0.5


def test_stiff_drag_keeps_the_acoustic_step() -> None:
    """hard-stiff-drag: far fewer steps than explicit drag would need (the criterion's
    figure)."""
    o = outcome("hard-stiff-drag")
    assert o.values["steps"] < 0.2 * o.values["explicit_steps_estimate"]


def test_stiff_drag_reference_is_hindered_stokes() -> None:
    """Analytic consistency, no simulation: the case's v_ref of fine silt is about Stokes
    times theta_L^3.65 (docs/model.md §10 item 1), two closed forms of sphval.analytic."""
    o = outcome("hard-stiff-drag")
    stokes = analytic.stokes_velocity(d_p=20e-6) * 0.98**3.65
    assert o.values["v_ref"] == pytest.approx(-stokes, rel=0.02)


def test_gidaspow_switch_is_crossed_and_the_blend_smooths() -> None:
    """The layer really sits on the switch (part of its liquid on the Ergun branch) and the
    blend lowers the chattering index of both layers."""
    v = outcome("hard-gidaspow-switch").values
    for tag in ("uniform", "graded"):
        assert 0.02 < v[f"{tag}_ergun_fraction"] < 0.98
        assert v[f"{tag}+blend_chatter"] < v[f"{tag}_chatter"]


def test_dust_pile_first_rows_arrive_at_the_settling_time() -> None:
    """The first four rows (40 % of the dust) reach the deposit level at their
    free-settling time (y_row - y_dep)/|v_ref| (docs/model.md §4.5, from the scene):
    measured within 13.4 % with either theta law (rows: -13 %, -4.5 %, +2.4 %, +11.7 %),
    gate 25 %.  Before the dust wall ghosts (docs/model.md §9) only two rows arrived (the
    liquid under the pile was pushed into the wall and agitated the column).  The rows
    above merge and hover, held by the liquid trapped under them (docs/model.md §10 item
    12): the deposited fraction, 40 % at 3 s where settling at v_ref brings all of it
    down (20 % before the fix), is measured and reported; this test keeps a floor of 30 %
    under it, so that losing the fix shows here too."""
    v = outcome("hard-dust-pile").values
    for tag in ("(22)", "(19)"):
        assert v[f"{tag}_arrival_error_max"] <= 0.25
        assert v[f"{tag}_deposited_fraction"] >= 0.3  # measured 0.4, before the fix 0.2


def test_dust_pile_guards_hold_and_the_pile_is_below_packing() -> None:
    """The guards hold and the pile's theta_D stays below the packing limit (measured: min
    theta_L 0.641 / 0.641 against theta_min 0.36; 0.766 / 0.765 before the dust wall
    ghosts, which now put the pile's mirror image into (22))."""
    o = outcome("hard-dust-pile")
    rest = {k: ok for k, ok in o.checks.items() if "rows arrive" not in k}
    assert rest and all(rest.values()), (rest, o.figure)


def test_dust_above_surface_settles_at_the_single_grain_speed() -> None:
    """The simulated mean velocity of the immersed row against the single-grain terminal
    velocity of docs/model.md §6.1 (paper C_D, sphval.analytic: a closed-form solve that
    does not run the core); gate: measured error with a 2.5x margin (IMMERSED_ERR_MAX)."""
    v = outcome("hard-dust-above-surface").values
    err = v["v_immersed_mean"] / v["v_single_grain"] - 1.0
    assert abs(err) < IMMERSED_ERR_MAX, err
    assert math.isfinite(v["t_within_10pct_after_contact"])


def test_dilute_terminal_velocity_is_the_single_grain_one() -> None:
    """Analytic consistency, no simulation: the settling velocity of the row's theta_D
    (Gidaspow drag, §4.5) is within 1 % of the single-grain one (§6.1) -- the row is
    dilute, so the immersed-row test above compares with the right reference."""
    v = outcome("hard-dust-above-surface").values
    assert v["v_term"] == pytest.approx(v["v_single_grain"], rel=0.01)


def test_graded_layer_parameters() -> None:
    """theta_d_spread builds one block per row with theta_D from theta_d + spread (bottom)
    to theta_d - spread (top), the same rows as the uniform layer; bad values are input
    errors."""
    uni = build(prepare("sedimentation", {"theta_d": 0.2, "rows": 50}), threads=1).sim
    gra = build(prepare("sedimentation", {"theta_d": 0.2, "theta_d_spread": 0.005,
                                          "rows": 50}), threads=1).sim
    y, th = gra.get(DUST, "y"), gra.get(DUST, "rhohat") / 2650.0
    assert np.allclose(np.sort(y), np.sort(uni.get(DUST, "y")))
    o = np.argsort(y)
    assert th[o][0] == pytest.approx(0.205) and th[o][-1] == pytest.approx(0.195)
    assert np.all(np.diff(th[o]) < 0)
    with pytest.raises(SceneError, match="theta_d_spread"):
        prepare("sedimentation", {"theta_d": 0.002, "theta_d_spread": 0.005})
    with pytest.raises(SceneError, match="drag_blend"):
        prepare("sedimentation", {"drag_blend": "yes"})
    scene = prepare("sedimentation", {"drag_blend": True})
    assert scene["effects"]["drag"]["blend"] is True


def test_long_run_with_periodic_sides_passes() -> None:
    """The companion of hard-long-run: the same tank and dust layer with periodic sides
    (no side walls) meets every long-run criterion at the reduced 2e4 steps."""
    o = outcome("hard-long-run")
    periodic = {k: ok for k, ok in o.checks.items() if k.startswith("periodic sides")}
    assert periodic and all(periodic.values()), (periodic, o.figure)


def test_report_part_tabulates_every_case(tmp_path: Path) -> None:
    """The report's hard-case part lists every hard case the study stored with its
    criterion, outcome, figure and cost (stored outcomes made up here: the real runs are
    the tests above); it reads them, it runs nothing."""
    from sphval.report.parts import hard_cases_part

    def fake(name: str, size: str = "full") -> Outcome:
        ok = name != "hard-long-run"
        return Outcome(name=name, size=size, passed=ok, checks={"check A": ok},
                       values={"v": math.nan}, figure=f"figure of {name}", wall_time_s=1.5,
                       steps=7, notes=[] if ok else ["a note"])

    assert "No hard-case outcomes" in hard_cases_part(tmp_path)
    write_outcomes([fake(name) for name in HARD_CASES], tmp_path / "hard" / "outcomes.json")
    page = hard_cases_part(tmp_path)
    assert "9. Hard cases (full size)" in page
    for name in HARD_CASES:
        assert name in page and f"figure of {name}" in page
        assert html.escape(load_scene(name)["scene"]["pass_criterion"][:30]) in page
    assert page.count("FAIL: check A") == 1 and "a note" in page
    assert "1.5 s wall, 7 steps" in page
