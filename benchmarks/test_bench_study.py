"""Whole-step cost of the default study's most common run: the sedimentation column of the
reference paper (sphval/scenes/sedimentation.toml, 100 rows over H, one particle per row
and phase: 100 liquid and 20 dust particles in a periodic column one spacing wide), on the
one thread a study worker gives each run.

A column this small is bound by what every step does besides its pairs (the images, the
sort, the packs, the parallel regions that run on one thread), not by the pairs: its cost
per particle-step is about ten times that of the 1.1e5 dam break.  The benchmark runs the
scene to ``WARM_T`` (the dust layer settling), then times ``ROUNDS`` calls of ``advance``
of ``STEPS`` whole steps.  ``extra_info``: particles, threads, steps_per_round,
step_s_median, particle_steps_per_s.
"""

from __future__ import annotations

from typing import Any

from sphval.api import prepare
from sphval.core import DUST, LIQUID
from sphval.model import build

WARM_T = 0.2
STEPS = 2000
ROUNDS = 5


def test_sedimentation_column_step(benchmark: Any, bench_results: dict[str, Any]) -> None:
    scene = prepare("sedimentation", {"variant": "constant-mass", "sound_speed": 32.0,
                                      "rows": 100})
    sim = build(scene, threads=1).sim
    sim.advance(WARM_T)
    n = sim.count(LIQUID) + sim.count(DUST)

    def rounds() -> None:
        sim.advance_array(sim.time + 10.0, max_steps=STEPS)

    benchmark.group = f"sedimentation column, 100 rows ({STEPS} steps per round)"
    benchmark.pedantic(rounds, rounds=ROUNDS, iterations=1, warmup_rounds=1)
    fig = {"threads": 1, "particles": n, "steps_per_round": STEPS,
           "step_s_median": benchmark.stats.stats.median / STEPS,
           "particle_steps_per_s": n * STEPS / benchmark.stats.stats.median}
    benchmark.extra_info.update(fig)
    bench_results["study"]["sedimentation"] = fig
    assert n == 120
