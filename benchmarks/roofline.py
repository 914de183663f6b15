"""Yardstick comparison: sphval's pair rate beside a minimal SPH pair loop, same minute.

    .venv/bin/python benchmarks/roofline.py [--rounds R] [--steps K] [--no-yardstick]

Runs ``../shared/roofline/run`` (relative to the repository; it builds pairloop.c and
prints ``yardstick threads=T pairs_per_s=X particle_steps_per_s=Y neighbours=Z`` for 1 and
2 threads, medians of 5 runs; see ../shared/roofline/README.md), then right after times the
1.1e5-particle dam break for 1 and 2 threads with the method of
``benchmarks/test_bench_core.py`` (build, warm-up, R calls of K whole steps), prints a
table and writes ``reports/roofline.json``.

Both sides count pair interactions the same way: pairs inside the support (r < 2h), self
excluded, once per evaluating particle.  sphval's rate counts the pairs of every rate
evaluation of its steps (the scene's PEC integrator evaluates once per step like the
yardstick; midpoint, SPHVAL_BENCH_INTEGRATOR=midpoint, twice), so pairs/s compare
evaluation for evaluation; particle-steps/s are whole steps.
If the yardstick script is missing this says so and exits 0.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import sys
import time
from pathlib import Path
from typing import Any

from conftest import (
    DAM_BREAK_SIZES,
    REPO,
    YARDSTICK,
    _cpu_snapshot,
    dam_break_sim,
    machine_info,
    other_cores_busy,
    run_yardstick,
    speed_probe,
    time_steps,
)


def _snapshot_with_children() -> tuple[float, float, float]:
    wall, busy, me = _cpu_snapshot()
    ch = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, busy, me + ch.ru_utime + ch.ru_stime


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=4, help="timed calls per thread count")
    ap.add_argument("--steps", type=int, default=None, help="steps per call (default: as "
                    "the 1.1e5 benchmark)")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--out", type=Path, default=REPO / "reports" / "roofline.json")
    args = ap.parse_args(argv)

    if not YARDSTICK.exists():
        print(f"roofline: the yardstick {YARDSTICK.resolve()} is missing: nothing to compare "
              "against (skipped).")
        return 0
    machine = machine_info()
    print(f"roofline: other processes keep {machine['busy_cores_before']:.2f} of "
          f"{machine['cores']} cores busy", flush=True)
    print(f"roofline: running {YARDSTICK.resolve()} (about 10 s) ...", flush=True)
    t0 = time.time()
    snap0 = _snapshot_with_children()
    yard = run_yardstick(YARDSTICK)
    yard_others = other_cores_busy(snap0, _snapshot_with_children())
    slow = [speed_probe() / machine["speed_probe_s"]]
    t_yard = time.time() - t0
    size = DAM_BREAK_SIZES["1.1e5"]
    steps = args.steps or size.steps_per_round
    rows: list[dict[str, Any]] = []
    for threads in args.threads:
        print(f"roofline: dam break {size.particles} particles, {threads} thread(s), "
              f"{args.rounds} x {steps} steps ...", flush=True)
        sim = dam_break_sim(size, threads)
        fig = time_steps(sim, steps, args.rounds)
        del sim
        slow.append(speed_probe() / machine["speed_probe_s"])
        y = yard.get(threads, {})
        ypairs = y.get("pairs_per_s", math.nan)
        rows.append({
            "threads": threads,
            "sphval_pairs_per_s": fig["pair_interactions_per_s"],
            "yardstick_pairs_per_s": ypairs,
            "ratio": fig["pair_interactions_per_s"] / ypairs if ypairs else math.nan,
            "sphval_particle_steps_per_s": fig["particle_steps_per_s"],
            "yardstick_particle_steps_per_s": y.get("particle_steps_per_s", math.nan),
            "sphval_neighbours": fig["neighbours_per_particle"],
            "other_cores_busy": fig["other_cores_busy"],
            "slowdown": slow[-1],
            "yardstick_neighbours": y.get("neighbours", math.nan),
            "sphval": fig,
        })
    busy_after = machine_info()["busy_cores_before"]

    print()
    print(f"{'threads':>7} {'sphval pairs/s':>15} {'yardstick pairs/s':>18} {'ratio':>6} "
          f"{'sphval particle-steps/s':>24} {'yardstick particle-steps/s':>27}")
    for r in rows:
        print(f"{r['threads']:>7} {r['sphval_pairs_per_s']:>15.3e} "
              f"{r['yardstick_pairs_per_s']:>18.3e} {r['ratio']:>6.3f} "
              f"{r['sphval_particle_steps_per_s']:>24.3e} "
              f"{r['yardstick_particle_steps_per_s']:>27.3e}")
    f0 = rows[0]["sphval"]
    print(f"(sphval: {f0['integrator']} integrator, {f0['evaluations_per_step']:g} rate "
          "evaluation(s) per step, pairs of every evaluation from the liquid-continuity "
          "counter incl. wall ghosts; yardstick: one evaluation per step)")
    others = max([machine["busy_cores_before"], busy_after, yard_others,
                  *(r["other_cores_busy"] for r in rows)])
    if others > 0.15 or max(slow) > 1.15:
        print(f"WARNING: the machine was not idle (other processes kept up to {others:.2f} "
              f"cores busy; a fixed probe ran up to {max(slow):.2f}x slower than at the "
              "start): the figures are unreliable")
    report = {
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "yardstick": {"script": str(YARDSTICK.resolve()), "seconds": t_yard,
                      "other_cores_busy": yard_others, "slowdown": slow[0],
                      "by_threads": {str(k): v for k, v in yard.items()}},
        "dam_break": {"particles": size.particles, "dr": size.dr, "steps_per_round": steps,
                      "rounds": args.rounds,
                      "integrator": rows[0]["sphval"]["integrator"],
                      "evaluations_per_step": rows[0]["sphval"]["evaluations_per_step"]},
        "rows": rows,
        "machine": {**machine, "busy_cores_after": busy_after},
        "python": sys.version.split()[0],
        "pid": os.getpid(),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2, default=float))
    print(f"roofline: wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
