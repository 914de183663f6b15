"""Whole-step cost of the core on the 2D dam break (sphval/scenes/dam-break.toml).

The column a x 2a is filled at dr = a/N (N x 2N particles; h/dr = 2 as in the scene):
N = 71 gives 10,082 particles, N = 235 gives 110,450.  Each benchmark builds the
simulation once, advances ``WARMUP_STEPS`` steps, then times ``rounds`` calls of
``sim.advance(sim.time + 1.0, max_steps=K)`` (K whole steps in C per call: neighbour
search, the rate evaluations, update, checks).  The integrator is the scene's (PEC: one
rate evaluation per step; midpoint: two; ``SPHVAL_BENCH_INTEGRATOR=midpoint`` overrides
it).  ``extra_info`` holds particles, threads, steps_per_round, particle_steps_per_s,
pair_interactions_per_s (liquid-continuity pair counter over the timed steps, every
evaluation counted), integrator and evaluations_per_step (counted by the core), and the
yardstick's and the peer's figures of the same session with the ratios to them
(``conftest.reference_figures``: ``yardstick_ratio`` = pairs/s over the yardstick's at the
same thread count, ``peer_ratio`` = particle-steps/s over PySPH's on 2 threads).

``test_cffi_overhead`` separates the per-call cost of the binding from the per-step cost
(one-step calls interleaved with 10-step calls) and times trivial binding calls.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pytest
from conftest import (
    DAM_BREAK_SIZES,
    WARMUP_STEPS,
    StepTimer,
    counters_snapshot,
    dam_break_sim,
    median_call_time,
    resident_bytes,
    slowdown,
    speed_probe,
    step_figures,
    with_references,
)

from sphval import core as core_mod


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("size", list(DAM_BREAK_SIZES))
def test_dam_break_step(benchmark: Any, size: str, threads: int,
                        bench_results: dict[str, Any], machine: dict[str, Any],
                        references: dict[str, Any]) -> None:
    cfg = DAM_BREAK_SIZES[size]
    probe = speed_probe()
    rss0 = resident_bytes()
    sim = dam_break_sim(cfg, threads)
    sim.advance(sim.time + 1.0, max_steps=WARMUP_STEPS)
    rss1 = resident_bytes()  # the particle arrays, packs and cells after the first steps
    timer = StepTimer(sim, cfg.steps_per_round)
    before = counters_snapshot(sim)
    benchmark.group = f"dam-break {size} ({cfg.steps_per_round} steps per round)"
    benchmark.pedantic(timer, rounds=cfg.rounds, iterations=1, warmup_rounds=0)
    fig = step_figures(sim, before, timer)
    fig["size"] = size
    fig["memory_bytes_per_particle"] = (rss1 - rss0) / fig["particles"]
    fig["step_s_per_particle"] = fig["step_s_median"] / fig["particles"]
    fig["busy_cores_before_session"] = machine["busy_cores_before"]
    fig["slowdown"] = slowdown(machine, probe)
    with_references(fig, references)
    benchmark.extra_info.update(fig)
    bench_results["core"][(size, threads)] = fig
    # sanity: a 2D lattice at h/dr = 2 has ~45 neighbours inside 2h
    assert 35 < fig["neighbours_per_particle"] < 50


#: the interleaved speed-up: rounds of SPEED_UP_STEPS steps on each thread count
SPEED_UP_ROUNDS = 10
SPEED_UP_STEPS = 10


def test_speed_up_interleaved(benchmark: Any, bench_results: dict[str, Any],
                              machine: dict[str, Any]) -> None:
    """The 2-thread speed-up at 1.1e5 particles with the machine's drift cancelled: the
    dam break built for 1 and for 2 threads in one process, each round times
    ``SPEED_UP_STEPS`` steps of each (wall time; the order alternating from round to
    round), the speed-up of a round is t(1 thread) / t(2 threads).  The separately timed
    rows of ``test_dam_break_step`` are minutes apart, and on this machine the speed of
    the second core drifts by more than 10 % in that time.  ``extra_info``: the median
    speed-up of the rounds and its interquartile range (the goal figure of make bench)."""
    cfg = DAM_BREAK_SIZES["1.1e5"]
    sims = {t: dam_break_sim(cfg, t) for t in (1, 2)}
    for sim in sims.values():
        sim.advance(sim.time + 1.0, max_steps=WARMUP_STEPS)
    wall: dict[int, list[float]] = {1: [], 2: []}

    def one_round() -> None:
        order = (1, 2) if len(wall[1]) % 2 == 0 else (2, 1)
        for t in order:
            sim = sims[t]
            k0, t0 = sim.steps, time.perf_counter()
            sim.advance(sim.time + 1.0, max_steps=SPEED_UP_STEPS)
            wall[t].append((time.perf_counter() - t0) / (sim.steps - k0))

    probe = speed_probe()
    benchmark.group = "2-thread speed-up, dam break 1.1e5, interleaved"
    benchmark.pedantic(one_round, rounds=SPEED_UP_ROUNDS, iterations=1, warmup_rounds=0)
    ratios = np.array(wall[1]) / np.array(wall[2])
    q1, med, q3 = (float(v) for v in np.percentile(ratios, [25, 50, 75]))
    fig = {"speed_up_median": med, "speed_up_q1": q1, "speed_up_q3": q3,
           "rounds": len(ratios), "steps_per_round": SPEED_UP_STEPS,
           "particles": sims[1].count("liquid"),
           "step_s_median": {str(t): float(np.median(v)) for t, v in wall.items()},
           "slowdown": slowdown(machine, probe)}
    print(f"\n2-thread speed-up, dam break 1.1e5, interleaved: {med:.3f} "
          f"(interquartile {q1:.3f}-{q3:.3f}, {len(ratios)} rounds)")
    benchmark.extra_info.update(fig)
    bench_results["speed_up"]["1.1e5"] = fig
    assert np.all(np.isfinite(ratios)) and np.all(ratios > 0)


class _TimedLib:
    """Stand-in for ``sphval.core.lib`` that times every ``sv_advance`` call in C."""

    def __init__(self, real: Any):
        self._real = real
        self.c_durations: list[float] = []

    def __getattr__(self, name: str) -> Any:
        return getattr(self._real, name)

    def sv_advance(self, *args: Any) -> Any:
        t0 = time.perf_counter()
        st = self._real.sv_advance(*args)
        self.c_durations.append(time.perf_counter() - t0)
        return st


def test_cffi_overhead(benchmark: Any, bench_results: dict[str, Any],
                       machine: dict[str, Any], monkeypatch: Any) -> None:
    """Per-call cost of the binding (dam break 1e4, 1 thread).

    The benchmark is ``Simulation.advance(max_steps=1)``; ``sphval.core.lib`` is wrapped
    so that the C call inside each advance() is timed too: wrapper cost per call =
    t(advance) - t(sv_advance in C) of the same call (everything Python does around the
    C loop: dt_limits, the diagnostics buffer, the DataFrame).  Before each round
    (pytest-benchmark ``setup``, not timed by it) a 10-step advance() is timed, giving the
    per-step time inside a long call, s = (t10 - t1)/9, and the whole per-call cost
    t1 - s (which also holds any first-step-of-a-call effect in C).  Also timed:
    advance(max_steps=0) and trivial binding calls (sim.time, sim.count).
    """
    cfg = DAM_BREAK_SIZES["1e4"]
    probe = speed_probe()
    sim = dam_break_sim(cfg, 1)
    sim.advance(sim.time + 1.0, max_steps=WARMUP_STEPS)
    K = 10
    t_time = median_call_time(lambda: sim.time, 20000)
    t_count = median_call_time(lambda: sim.count(0), 20000)
    t_call0 = median_call_time(lambda: sim.advance(sim.time + 1.0, max_steps=0), 200)
    timed = _TimedLib(core_mod.lib)
    monkeypatch.setattr(core_mod, "lib", timed)
    one, long_calls = StepTimer(sim, 1), StepTimer(sim, K)
    c_one: list[float] = []

    def target() -> None:
        one()
        c_one.append(timed.c_durations[-1])

    benchmark.group = "binding overhead (dam-break 1e4, 1 thread, 1 step per call)"
    benchmark.pedantic(target, setup=long_calls, rounds=40, iterations=1, warmup_rounds=0)
    monkeypatch.undo()
    t1s, tks = np.array(one.durations), np.array(long_calls.durations)
    steps = (tks - t1s) / (K - 1)
    step = float(np.median(steps))
    wrapper = float(np.median(t1s - np.array(c_one)))
    res = {
        "advance_1_step_call_s": float(np.median(t1s)),
        "c_part_of_1_step_call_s": float(np.median(c_one)),
        f"advance_{K}_steps_call_s": float(np.median(tks)),
        "step_in_long_call_s": step,
        "python_wrapper_per_call_s": wrapper,
        "python_wrapper_fraction_of_step": wrapper / step,
        "whole_per_call_cost_s": float(np.median(t1s - steps)),
        "advance_0_steps_call_s": t_call0,
        "sim_time_property_s": t_time,
        "sim_count_call_s": t_count,
        "other_cores_busy": one.other_cores_busy,
        "slowdown": slowdown(machine, probe),
    }
    benchmark.extra_info.update(res)
    benchmark.extra_info.update(particles=sim.count(0), threads=1, steps_per_round=1,
                                particle_steps_per_s=sim.count(0) / step)
    bench_results["overhead"].update(res)
