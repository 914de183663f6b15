"""C-only cost of a step of the sand curtain late in its run, where the two-fluid passes
carry the step (5376 liquid and about 2100 dust particles at 4 s, L/h = 64).

``test_bench_curtain.py`` times the curtain at 0.3 s, when 208 dust particles are in the
water.  Reaching 4 s takes a minute or two, so this script writes the state at 4 s once
(a checkpoint of ``sphval run curtain``, in ``reports/bench-cache/curtain-4s/`` unless
``--checkpoint`` names one) and restores it for each measurement.  It then times
``--windows`` calls of ``Simulation.advance`` of ``--steps`` whole steps and prints the
smallest time per step (the machine's speed drifts: compare builds by alternating runs of
this script, process by process).

    python benchmarks/curtain_late.py --threads 1
    PYTHONPATH=/tmp/other-build python benchmarks/curtain_late.py --threads 1

The printed line: threads, the particle counts, the smallest and the median microseconds
per step over the windows.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path
from typing import Any

from sphval import checkpoint as ckpt
from sphval.api import prepare
from sphval.core import DUST, LIQUID
from sphval.model import build
from sphval.run import run_scene

T_STATE = 4.0
DEFAULT_CHECKPOINT = Path("reports") / "bench-cache" / "curtain-4s" / "checkpoint.h5"


def curtain_scene() -> dict[str, Any]:
    """The built-in curtain (L/h = 64) to ``T_STATE``, without snapshots."""
    return prepare("curtain", {"t_end": T_STATE, "snapshots": []})


def write_state(path: Path, threads: int) -> None:
    """Run the curtain to ``T_STATE`` and write its checkpoint to ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    scene = curtain_scene()
    result = run_scene(scene, threads=threads, checkpoint=(T_STATE, path))
    if result.summary["status"] != "ok":
        raise SystemExit(f"curtain_late: the run to {T_STATE} s ended "
                         f"{result.summary['status']}: {result.summary['reason']}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--windows", type=int, default=6)
    ap.add_argument("--steps", type=int, default=150)
    ap.add_argument("--checkpoint", type=Path, default=DEFAULT_CHECKPOINT)
    args = ap.parse_args(argv)
    for name in ("threads", "windows", "steps"):
        if getattr(args, name) < 1:
            print(f"curtain_late: --{name} {getattr(args, name)}: must be an integer >= 1",
                  file=sys.stderr)
            return 2
    if not args.checkpoint.exists():
        print(f"curtain_late: writing the state at {T_STATE} s to {args.checkpoint} "
              "(once)", file=sys.stderr)
        write_state(args.checkpoint, args.threads)
    # the scene of the checkpoint (its hashed keys), run on past 4 s
    scene = curtain_scene()
    state = ckpt.read_checkpoint(args.checkpoint)
    ckpt.check_scene(state, scene)
    sim = build(scene, args.threads).sim
    ckpt.restore(sim, state)
    per_step = []
    for _ in range(args.windows):
        s0, t0 = sim.steps, time.perf_counter()
        sim.advance(sim.time + 1.0, max_steps=args.steps)
        per_step.append((time.perf_counter() - t0) / (sim.steps - s0) * 1e6)
    print(f"curtain_late threads={args.threads} liquid={sim.count(LIQUID)} "
          f"dust={sim.count(DUST)} min_us_per_step={min(per_step):.1f} "
          f"median_us_per_step={statistics.median(per_step):.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
