"""Whole-step cost of the core in 3D (issue 18): the built-in dam-break slab
(sphval/scenes/dam-break-3d.toml, periodic in z) at about 1e5 particles, 1 and 2 threads.

The column a x 2a at dr = a/111 with 4 layers in z (111 x 222 x 4 = 98,568 particles,
h/dr = 2: about 200 neighbours inside 2h against 45 in 2D).  Timed as the 2D dam break of
``test_bench_core.py`` (``StepTimer`` rounds of K whole steps in C); ``extra_info`` holds
the same figures, the neighbour count among them.  The end-of-session table puts them
beside the 2D 1.1e5 figures of the same session.
"""

from __future__ import annotations

from typing import Any

import pytest
from conftest import (
    WARMUP_STEPS,
    StepTimer,
    counters_snapshot,
    dam_break_3d_sim,
    slowdown,
    speed_probe,
    step_figures,
)

N_COLUMNS, LAYERS, STEPS, ROUNDS = 111, 4, 4, 3


@pytest.mark.parametrize("threads", [1, 2])
def test_dam_break_3d_step(benchmark: Any, threads: int, bench_results: dict[str, Any],
                           machine: dict[str, Any]) -> None:
    probe = speed_probe()
    sim = dam_break_3d_sim(N_COLUMNS, LAYERS, threads)
    sim.advance(sim.time + 1.0, max_steps=WARMUP_STEPS)
    timer = StepTimer(sim, STEPS)
    before = counters_snapshot(sim)
    benchmark.group = f"dam-break 3D {N_COLUMNS} x {2 * N_COLUMNS} x {LAYERS}"
    benchmark.pedantic(timer, rounds=ROUNDS, iterations=1, warmup_rounds=0)
    fig = step_figures(sim, before, timer)
    fig["slowdown"] = slowdown(machine, probe)
    benchmark.extra_info.update(fig)
    bench_results["3d"][threads] = fig
    # sanity: a 3D lattice at h/dr = 2 has ~(4/3) pi 4^3 = 268 sites inside 2h, fewer
    # at the free surface and in the thin periodic slab's start-up
    assert 120 < fig["neighbours_per_particle"] < 280
