"""Whole-step cost of the sand curtain (sphval/scenes/curtain.toml, L/h = 64), the heaviest
built-in case, with the midpoint and the PEC integrator.

Each benchmark runs the scene (with its dust rows) to ``WARM_T`` so that the curtain is in
the water (5376 liquid and 208 dust particles at 0.3 s), then times ``ROUNDS`` calls of
``advance`` of ``STEPS`` whole steps.  Midpoint evaluates the rates twice per step, PEC
once; the curtain uses PEC since δ-SPH damps the acoustic modes (README, "Built-in
cases": both give the same diagnostics to 4-5 digits until the flow's symmetry breaks).
PEC runs on 1 and 2 threads.  ``extra_info``: particles, threads, steps_per_round,
step_s_median, particle_steps_per_s, evaluations_per_step.
"""

from __future__ import annotations

from typing import Any

import pytest

from sphval.api import prepare
from sphval.core import DUST, LIQUID
from sphval.model import build
from sphval.run import run_scene

WARM_T = 0.3
STEPS = 40
ROUNDS = 5


@pytest.mark.parametrize(("integrator", "threads"), [("midpoint", 1), ("pec", 1), ("pec", 2)])
def test_curtain_step(benchmark: Any, integrator: str, threads: int,
                      bench_results: dict[str, Any]) -> None:
    scene = prepare("curtain", {"integrator": integrator, "t_end": WARM_T, "snapshots": []})
    b = build(scene, threads=threads)
    run_scene(scene, built=b)
    sim = b.sim
    n = sim.count(LIQUID) + sim.count(DUST)
    evals0 = sim.counters()["gravity"]["passes"]
    steps0 = sim.steps

    def rounds() -> None:
        sim.advance(sim.time + 1.0, max_steps=STEPS)

    benchmark.group = f"curtain L/h = 64 at t = {WARM_T} s ({STEPS} steps per round)"
    benchmark.pedantic(rounds, rounds=ROUNDS, iterations=1, warmup_rounds=0)
    steps = sim.steps - steps0
    # gravity is applied once per phase per evaluation
    evals = (sim.counters()["gravity"]["passes"] - evals0) / 2 / steps
    fig = {
        "integrator": integrator, "threads": threads, "particles": n, "steps_per_round": STEPS,
        "step_s_median": benchmark.stats.stats.median / STEPS,
        "particle_steps_per_s": n * STEPS / benchmark.stats.stats.median,
        "evaluations_per_step": evals,
    }
    benchmark.extra_info.update(fig)
    bench_results["curtain"][(integrator, threads)] = fig
    # PEC re-evaluates once more when particles are added (the first step after a row)
    assert abs(evals - (2 if integrator == "midpoint" else 1)) < 0.1
