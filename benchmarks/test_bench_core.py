"""Whole-step cost of the core on the 2D dam break (sphval/scenes/dam-break.toml).

The column a x 2a is filled at dr = a/N (N x 2N particles; h/dr = 2 as in the scene):
N = 71 gives 10,082 particles, N = 235 gives 110,450.  Each benchmark builds the
simulation once, advances ``WARMUP_STEPS`` steps, then times ``rounds`` calls of
``sim.advance(sim.time + 1.0, max_steps=K)`` (K whole steps in C per call: neighbour
search, two rate evaluations, update, checks).  ``extra_info`` holds particles, threads,
steps_per_round, particle_steps_per_s, pair_interactions_per_s (liquid-continuity pair
counter over the timed steps, both evaluations counted) and evaluations_per_step = 2.

``test_cffi_overhead`` compares one-step calls with the per-step time inside K-step calls
and with trivial binding calls: the cost of crossing the Python/C boundary once per call.
"""

from __future__ import annotations

import statistics
from typing import Any

import pytest
from conftest import (
    DAM_BREAK_SIZES,
    WARMUP_STEPS,
    StepTimer,
    counters_snapshot,
    dam_break_sim,
    median_call_time,
    step_figures,
)


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("size", list(DAM_BREAK_SIZES))
def test_dam_break_step(benchmark: Any, size: str, threads: int,
                        bench_results: dict[str, Any], machine: dict[str, Any]) -> None:
    cfg = DAM_BREAK_SIZES[size]
    sim = dam_break_sim(cfg, threads)
    sim.advance(sim.time + 1.0, max_steps=WARMUP_STEPS)
    timer = StepTimer(sim, cfg.steps_per_round)
    before = counters_snapshot(sim)
    benchmark.group = f"dam-break {size} ({cfg.steps_per_round} steps per round)"
    benchmark.pedantic(timer, rounds=cfg.rounds, iterations=1, warmup_rounds=0)
    fig = step_figures(sim, before, timer)
    fig["size"] = size
    fig["busy_cores_before_session"] = machine["busy_cores_before"]
    benchmark.extra_info.update(fig)
    bench_results["core"][(size, threads)] = fig
    # sanity: a 2D lattice at h/dr = 2 has ~45 neighbours inside 2h
    assert 35 < fig["neighbours_per_particle"] < 50


def test_cffi_overhead(benchmark: Any, bench_results: dict[str, Any],
                       machine: dict[str, Any]) -> None:
    """One-step advance() calls against the per-step time of 50-step calls (1e4, 1 thread).

    overhead_per_call = t(advance, 1 step) - t(step inside a 50-step call); also the
    time of advance(max_steps=0) (the whole Python wrapper: dt_limits, the diagnostics
    buffer and DataFrame, and the core's O(N) argument check, no step) and of trivial
    binding calls (sim.time, sim.count).
    """
    cfg = DAM_BREAK_SIZES["1e4"]
    sim = dam_break_sim(cfg, 1)
    sim.advance(sim.time + 1.0, max_steps=WARMUP_STEPS)
    long_calls = StepTimer(sim, 50)
    for _ in range(3):
        long_calls()
    step_in_c = statistics.median(d / k for d, k in
                                  zip(long_calls.durations, long_calls.steps_done,
                                      strict=True))
    t_time = median_call_time(lambda: sim.time, 20000)
    t_count = median_call_time(lambda: sim.count(0), 20000)
    t_call0 = median_call_time(lambda: sim.advance(sim.time + 1.0, max_steps=0), 200)
    one = StepTimer(sim, 1)
    before = counters_snapshot(sim)
    benchmark.group = "binding overhead (dam-break 1e4, 1 thread, 1 step per call)"
    benchmark.pedantic(one, rounds=60, iterations=1, warmup_rounds=0)
    fig = step_figures(sim, before, one)
    t_one = statistics.median(one.durations)
    over = t_one - step_in_c
    res = {
        "step_in_50_step_call_s": step_in_c,
        "advance_1_step_call_s": t_one,
        "overhead_per_call_s": over,
        "overhead_fraction_of_step": over / step_in_c,
        "advance_0_steps_call_s": t_call0,
        "advance_0_steps_fraction": t_call0 / step_in_c,
        "sim_time_property_s": t_time,
        "sim_count_call_s": t_count,
    }
    benchmark.extra_info.update(res)
    benchmark.extra_info.update(particles=fig["particles"], threads=1, steps_per_round=1,
                                particle_steps_per_s=fig["particle_steps_per_s"])
    bench_results["overhead"].update(res)
