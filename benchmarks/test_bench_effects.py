"""Cost of each physical effect in a sedimentation-like two-fluid step (1 thread).

The built-in sedimentation case is a one-column periodic strip (~150 particles), far too
small to time.  This builds the same physics on a wide block instead (a dict scene through
``sphval.model.validate``): a periodic strip 2 m wide, 1 m of hydrostatic water
(dr = 0.01 m, h/dr = 2: 200 x 100 = 20,000 liquid particles) with a full-width dust layer
(theta_D = 0.02 between 0.7 and 0.9 m, rows offset by dr/2: 200 x 20 = 4,000 dust
particles), effects of the sedimentation case's constant-mass variant.

Every variant builds its own simulation, advances ``WARMUP_STEPS`` steps and times
``ROUNDS`` calls of K steps.  ``extra_info`` holds the per-step times (median, min, mean)
and the pair counts by effect; the cost of an effect is t(all) - t(without it), and for
the effects that the default model leaves off ('+...') t(with it) - t(all).  The table at
the end of the session prints these differences; ``all-repeat`` (the baseline built and
timed again, last) shows how large a difference the noise alone makes.
"""

from __future__ import annotations

import copy
import time
from typing import Any

import numpy as np
import pytest
from conftest import (
    WARMUP_STEPS,
    StepTimer,
    counters_snapshot,
    slowdown,
    speed_probe,
    step_figures,
)

from sphval import model as scene_mod

WIDTH, HEIGHT, DR = 2.0, 1.0, 0.01
STEPS_PER_ROUND, ROUNDS = 3, 10

BASE_EFFECTS: dict[str, Any] = {
    "gravity": True, "pressure": True, "artificial-viscosity": True,
    "laminar-viscosity": False, "density-diffusion": False, "dust-continuity": True,
    "dust-summation": False, "buoyancy": True, "drag": {"law": "gidaspow-paper"},
    "theta": "evolution", "variable-mass": False, "deposition": True,
}

#: variant name -> effect overrides ('-' removes an effect of the default, '+' adds one)
VARIANTS: dict[str, dict[str, Any]] = {
    "all": {},
    "-artificial-viscosity": {"artificial-viscosity": False},
    "-buoyancy": {"buoyancy": False},
    "-drag": {"drag": False},
    "-theta-evolution": {"theta": "none"},
    "-dust-continuity": {"dust-continuity": False},
    "+density-diffusion": {"density-diffusion": True},
    "+laminar-viscosity": {"laminar-viscosity": True},
    "+variable-mass": {"variable-mass": True},
    # not an effect: the consistent coupling form of docs/model.md §2.11 (issue 13), its
    # Shepard-and-moment pass and the divided pressure-difference sums (NUMERICS below)
    "+consistent-coupling": {},
    # the same block without the dust layer and its coupling: the liquid-only step the
    # two-fluid one is compared with, per particle (benchmarks/README.md)
    "liquid-only": {"dust-continuity": False, "buoyancy": False, "drag": False,
                    "theta": "none", "deposition": False},
    # the baseline again, built and timed last: its "cost" is the noise floor of the table
    "all-repeat": {},
}
#: variants built without the dust block
NO_DUST = ("liquid-only",)
#: numerics overrides of a variant
NUMERICS: dict[str, dict[str, Any]] = {"+consistent-coupling": {"coupling_form": "consistent"}}


def two_fluid_scene(effects: dict[str, Any], dust: bool = True,
                    numerics: dict[str, Any] | None = None) -> dict[str, Any]:
    """Validated wide sedimentation-like scene with the given effect (and numerics)
    overrides (``dust = False``: the liquid block alone)."""
    raw = {
        "scene": {"name": "bench-two-fluid",
                  "description": "wide periodic sedimentation block (benchmark)"},
        "domain": {"dim": 2, "lo": [0.0, 0.0], "hi": [WIDTH, 1.1 * HEIGHT],
                   "periodic": ["x"]},
        # free-slip: the laminar viscosity is a variant here ('+laminar-viscosity'); a
        # no-slip wall would need it in every variant (docs/model.md §9)
        "boundaries": {"bottom": "wall", "top": "free-surface", "sides": "periodic",
                       "wall": "free-slip"},
        "liquid": {"rho0": 1000.0, "viscosity": 1.0e-3, "sound_speed": 32.0, "gamma": 7.0,
                   "alpha": 0.01},
        "dust": {"rho": 2650.0, "grain_diameter": 0.26e-3},
        "blocks": [
            {"phase": "liquid", "lo": [0.0, 0.0], "hi": [WIDTH, HEIGHT],
             "init": "hydrostatic"},
            {"phase": "dust", "lo": [0.0, 0.7 * HEIGHT], "hi": [WIDTH, 0.9 * HEIGHT],
             "theta": 0.02, "offset": [0.5, 1.0]},
        ],
        "effects": {**copy.deepcopy(BASE_EFFECTS), **effects},
        "numerics": {"dr": DR, "h_over_dr": 2.0, "cfl": 0.25, "t_end": 1.0,
                     "surface": HEIGHT, **(numerics or {})},
    }
    if not dust:
        raw["blocks"] = raw["blocks"][:1]
    return scene_mod.validate(raw)


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_effect_step(benchmark: Any, variant: str, bench_results: dict[str, Any],
                     machine: dict[str, Any]) -> None:
    probe = speed_probe()
    s = two_fluid_scene(VARIANTS[variant], dust=variant not in NO_DUST,
                        numerics=NUMERICS.get(variant))
    built = scene_mod.build(s, threads=1)
    sim = built.sim
    sim.advance(sim.time + 1.0, max_steps=WARMUP_STEPS)
    timer = StepTimer(sim, STEPS_PER_ROUND)
    before = counters_snapshot(sim)
    benchmark.group = f"two-fluid block, effects ({STEPS_PER_ROUND} steps per round, 1 thread)"
    benchmark.pedantic(timer, rounds=ROUNDS, iterations=1, warmup_rounds=0)
    fig = step_figures(sim, before, timer)
    fig["variant"] = variant
    fig["slowdown"] = slowdown(machine, probe)
    fig["core_effects"] = list(built.config.effects)
    fig["coupling_form"] = built.config.coupling_form
    fig["liquid"], fig["dust"] = sim.count("liquid"), sim.count("dust")
    fig["step_s_per_particle"] = fig["step_s_median"] / (fig["liquid"] + fig["dust"])
    base = bench_results["effects"].get("all")
    if base is not None and variant not in ("all", *NO_DUST):
        sign = 1.0 if variant.startswith("+") else -1.0
        fig["cost_s_per_step_median"] = sign * (fig["step_s_median"] - base["step_s_median"])
        fig["cost_s_per_step_min"] = sign * (fig["step_s_min"] - base["step_s_min"])
    benchmark.extra_info.update(fig)
    bench_results["effects"][variant] = fig
    # the variant really changes the model the core runs
    if base is not None and variant not in ("all", "all-repeat"):
        assert (fig["core_effects"], fig["coupling_form"]) != (base["core_effects"],
                                                               base["coupling_form"])


#: rounds and steps per round of the interleaved coupling-form comparison
INTERLEAVED_ROUNDS, INTERLEAVED_STEPS = 30, 3


def interleaved_rounds(sims: dict[str, Any]) -> tuple[dict[str, list[float]], Any]:
    """The CPU time per step of each simulation of ``sims`` (two), round by round, and the
    callable of one round: ``INTERLEAVED_STEPS`` steps of each, the order alternating from
    round to round so that an order effect cancels too (thread CPU time)."""
    names = list(sims)
    cpu: dict[str, list[float]] = {k: [] for k in names}

    def one_round() -> None:
        order = names if len(cpu[names[0]]) % 2 == 0 else names[::-1]
        for k in order:
            sim = sims[k]
            k0, t0 = sim.steps, time.thread_time()
            sim.advance(sim.time + 1.0, max_steps=INTERLEAVED_STEPS)
            cpu[k].append((time.thread_time() - t0) / (sim.steps - k0))

    return cpu, one_round


def test_consistent_coupling_cost_interleaved(benchmark: Any, bench_results: dict[str, Any]
                                              ) -> None:
    """Per-step cost of the consistent coupling form (docs/model.md §2.11) relative to the
    paper's, measured so that the machine's drift cancels: the block of this module built
    twice in one process, one simulation per form, and each round times
    ``INTERLEAVED_STEPS`` steps of each form, the paper's first in even rounds and the
    consistent form's first in odd ones (thread CPU time, 1 thread).  ``extra_info``: the
    median ratio of the 30 rounds and its interquartile range, beside the
    +consistent-coupling row's separate timing."""
    sims = {}
    for form in ("paper", "consistent"):
        s = two_fluid_scene({}, numerics={"coupling_form": form})
        sims[form] = scene_mod.build(s, threads=1).sim
        sims[form].advance(sims[form].time + 1.0, max_steps=WARMUP_STEPS)
    cpu, one_round = interleaved_rounds(sims)
    benchmark.group = "consistent coupling form against the paper's, interleaved (1 thread)"
    benchmark.pedantic(one_round, rounds=INTERLEAVED_ROUNDS, iterations=1, warmup_rounds=0)
    ratios = np.array(cpu["consistent"]) / np.array(cpu["paper"])
    q1, med, q3 = (float(v) for v in np.percentile(ratios, [25, 50, 75]))
    fig = {"ratio_median": med, "ratio_q1": q1, "ratio_q3": q3, "rounds": len(ratios),
           "steps_per_round": INTERLEAVED_STEPS,
           "cpu_s_per_step_paper": float(np.median(cpu["paper"])),
           "cpu_s_per_step_consistent": float(np.median(cpu["consistent"])),
           "particles": sims["paper"].count("liquid") + sims["paper"].count("dust")}
    print(f"\nconsistent / paper CPU time per step: {med:.3f} (interquartile "
          f"{q1:.3f}-{q3:.3f}, {len(ratios)} interleaved rounds of {INTERLEAVED_STEPS} steps)")
    benchmark.extra_info.update(fig)
    bench_results["coupling"]["interleaved"] = fig
    assert np.all(np.isfinite(ratios)) and np.all(ratios > 0)


def test_two_fluid_ratio_interleaved(benchmark: Any, bench_results: dict[str, Any]) -> None:
    """The two-fluid block's step per particle over the liquid-only block's, interleaved
    as the coupling-form comparison (one process, 30 rounds of 3 steps of each, the order
    alternating, thread CPU time, 1 thread), so that the machine's drift cancels: the
    goal figure of ``make bench`` (the separately timed rows drift by more than 10 %
    within a session on this machine).  ``extra_info``: median ratio per particle and its
    interquartile range."""
    sims = {}
    for name in ("two-fluid", "liquid-only"):
        s = two_fluid_scene(VARIANTS["all" if name == "two-fluid" else name],
                            dust=name == "two-fluid")
        sims[name] = scene_mod.build(s, threads=1).sim
        sims[name].advance(sims[name].time + 1.0, max_steps=WARMUP_STEPS)
    cpu, one_round = interleaved_rounds(sims)
    benchmark.group = "two-fluid block against the liquid-only block, interleaved (1 thread)"
    benchmark.pedantic(one_round, rounds=INTERLEAVED_ROUNDS, iterations=1, warmup_rounds=0)
    n = {k: sim.count("liquid") + sim.count("dust") for k, sim in sims.items()}
    ratios = (np.array(cpu["two-fluid"]) / n["two-fluid"]) / (
        np.array(cpu["liquid-only"]) / n["liquid-only"])
    q1, med, q3 = (float(v) for v in np.percentile(ratios, [25, 50, 75]))
    fig = {"ratio_median": med, "ratio_q1": q1, "ratio_q3": q3, "rounds": len(ratios),
           "steps_per_round": INTERLEAVED_STEPS, "particles": n,
           "cpu_s_per_step": {k: float(np.median(v)) for k, v in cpu.items()}}
    print(f"\ntwo-fluid / liquid-only CPU time per step and particle: {med:.3f} "
          f"(interquartile {q1:.3f}-{q3:.3f}, {len(ratios)} interleaved rounds)")
    benchmark.extra_info.update(fig)
    bench_results["coupling"]["two_fluid"] = fig
    assert np.all(np.isfinite(ratios)) and np.all(ratios > 0)
