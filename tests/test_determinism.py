"""Bits independent of the thread count, measured where the pair passes really run in
parallel.

The pair passes are gather loops (csrc/gather.h): each target sums its own neighbours in
cell order and writes only its own rates, so 1 and 2 threads must give the same bits.  The
passes split over the threads only above ``Simulation.par_threshold`` targets (256 by
default), so a small run never exercises the parallel path; these tests lower the threshold
to 0 and check, with the core's count of passes that ran on more than one thread
(``Simulation.split_passes``, the team size OpenMP reports inside the loop), that the
parallel path was taken: the equality below would be vacuous otherwise.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from sphval.api import prepare
from sphval.core import DUST, LIQUID, Simulation
from sphval.model import build
from sphval.run import run_scene

FIELDS = ("x", "y", "vx", "vy", "rhohat", "theta", "mass", "pressure", "ax", "ay")

#: the runs: a settling column (liquid-liquid, liquid-dust, dust-liquid, wall ghosts),
#: the (22) summation pass, the implicit drag pass, and a dam break with a dust layer
#: (3200 liquid particles: free surface, two walls; a short stretch)
CASES: dict[str, tuple[str, dict[str, Any], float]] = {
    "sedimentation": ("sedimentation", {"rows": 40, "t_end": 0.1}, 0.1),
    "theta-summation": ("sedimentation", {"rows": 40, "t_end": 0.1,
                                          "variant": "theta-summation"}, 0.1),
    "implicit-drag": ("hard-stiff-drag", {}, 0.02),
    "dam-break-dust": ("hard-dam-break-dust", {}, 0.004),
}


def _run(case: str, over: dict[str, Any], t_end: float, threads: int,
         threshold: int | None) -> Simulation:
    sim = build(prepare(case, over), threads).sim
    if threshold is not None:
        sim.par_threshold = threshold
    sim.advance(t_end)
    return sim


def _fields(sim: Simulation) -> dict[str, np.ndarray]:
    out = {}
    for ph in (LIQUID, DUST):
        for f in FIELDS:
            if f == "theta" and ph == DUST:
                continue
            out[f"{ph}.{f}"] = sim.get(ph, f)
    return out


@pytest.mark.parametrize("name", list(CASES))
def test_one_and_two_threads_give_the_same_bits(name: str) -> None:
    case, over, t_end = CASES[name]
    one = _run(case, over, t_end, threads=1, threshold=0)
    two = _run(case, over, t_end, threads=2, threshold=0)
    assert one.steps == two.steps > 10
    # the parallel path was taken: passes ran on two threads (and none on one)
    assert two.split_passes() > 0
    assert one.split_passes() == 0
    a, b = _fields(one), _fields(two)
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k], b[k], equal_nan=True), k


def test_the_default_threshold_keeps_small_runs_serial() -> None:
    """Why the threshold must be lowered: the 40-row regression runs have ~40 liquid
    targets per pass, below the default 256, so on two threads no pass splits."""
    case, over, _ = CASES["sedimentation"]
    sim = _run(case, over, 0.01, threads=2, threshold=None)
    assert sim.par_threshold == 256
    assert sim.count(LIQUID) < 256
    assert sim.split_passes() == 0


def test_par_threshold_rejects_a_negative_value() -> None:
    sim = build(prepare("sedimentation", {"rows": 20}), 1).sim
    sim.par_threshold = 5
    assert sim.par_threshold == 5
    from sphval.core import SphvalError

    with pytest.raises(SphvalError, match="par_threshold"):
        sim.par_threshold = -1


# ---- the run-time checks' sums (csrc/checks.c sv_check_step) ---------------------------
# A phase of n particles is checked in n // 4096 + 1 chunks (at most 64) in parallel, the
# chunks' sums added in order: the dam break at a/60 (7200 liquid particles) runs 2 chunks,
# at a/71 (10 082) 3.

def _dam_break(n_columns: int, threads: int) -> Simulation:
    return build(prepare("dam-break", {"numerics.dr": 0.05715 / n_columns}), threads).sim


def test_check_sums_of_a_chunked_run_are_thread_independent() -> None:
    """The diagnostics rows (kinetic energy, mass, umax, density range: the check sums) of
    20 steps on 1 and 2 threads are the same bits, and the last row's kinetic energy and
    mass agree with numpy's sums of the particle arrays (rtol 1e-12; summation order
    differs)."""
    one, two = _dam_break(60, 1), _dam_break(60, 2)
    assert one.count(LIQUID) == 7200  # > 4096: two chunks
    d1 = one.advance(1.0, max_steps=20)
    d2 = two.advance(1.0, max_steps=20)
    assert len(d1) == len(d2) == 20
    assert np.array_equal(d1.to_numpy(), d2.to_numpy(), equal_nan=True)
    m = one.get(LIQUID, "mass")
    u2 = one.get(LIQUID, "vx") ** 2 + one.get(LIQUID, "vy") ** 2
    last = d1.iloc[-1]
    assert last["ekin_liquid"] == pytest.approx(0.5 * float(np.sum(m * u2)), rel=1e-12)
    assert last["mass_liquid"] == pytest.approx(float(np.sum(m)), rel=1e-12)
    assert last["umax"] == pytest.approx(float(np.sqrt(np.max(u2))), rel=1e-15)


@pytest.mark.parametrize("threads", [1, 2])
def test_the_first_failing_particle_in_order_is_named(threads: int) -> None:
    """Two particles out of range in the second and third chunk (of 3): the fault names the
    earlier one on any thread count, as a serial pass in particle order would."""
    sim = _dam_break(71, threads)
    assert sim.count(LIQUID) == 10082
    rh = sim.get(LIQUID, "rhohat")
    for i in (8000, 4000):
        sim.set(LIQUID, "rhohat", np.array([1.5 * rh[i]]), offset=i)
    from sphval.core import UnstableError

    with pytest.raises(UnstableError) as err:
        sim.advance(1.0, max_steps=1)
    assert err.value.index == 4000
    assert err.value.info["field"] == "rho"


# ---- the packs' exact parallel passes (csrc/neighbours.c) ------------------------------
# The descriptors of the real entries, images and ghosts, the counting sort by cell and
# the target lists run in parts above SV_STREAM_MIN (4096) entries, one part per thread;
# they place entries, so any part count must give the serial order.  3 threads cut the
# ranges differently from 2 (on this 2-core machine as well: parts, not cores).

PACKED: dict[str, tuple[str, dict[str, Any], float]] = {
    # 5376 liquid particles, periodic along x (images), a no-slip bottom (ghosts), dust rows
    "curtain": ("curtain", {"t_end": 0.12, "snapshots": []}, 0.12),
    # 7200 liquid particles, four walls (ghosts of ghosts at the corners)
    "dam-break": ("dam-break", {"numerics.dr": 0.05715 / 60}, 0.01),
}


def _run_scene(case: str, over: dict[str, Any], threads: int) -> Simulation:
    """The scene run as sphval runs it (run_scene injects the curtain's dust rows), all
    pair passes split (par_threshold 0)."""
    scene = prepare(case, over)
    built = build(scene, threads)
    built.sim.par_threshold = 0
    run_scene(scene, built=built)
    return built.sim


@pytest.mark.parametrize("name", list(PACKED))
def test_packs_in_parts_give_the_same_bits_for_1_2_and_3_threads(name: str) -> None:
    case, over, t_end = PACKED[name]
    if name == "curtain":
        sims = [_run_scene(case, over, t) for t in (1, 2, 3)]
    else:
        sims = [_run(case, over, t_end, threads=t, threshold=0) for t in (1, 2, 3)]
    assert sims[0].count(LIQUID) > 4096  # above SV_STREAM_MIN: the packs run in parts
    if name == "curtain":
        assert sims[0].count(DUST) > 0
    assert sims[0].steps == sims[1].steps == sims[2].steps > 10
    ref = _fields(sims[0])
    for sim in sims[1:]:
        f = _fields(sim)
        for k in ref:
            assert np.array_equal(ref[k], f[k], equal_nan=True), (name, k)


# ---- the tiles of the symmetric passes in 3D (csrc/gather.h) ---------------------------
# In 3D a strip of z-layers is cut along y into blocks of 4 rows, four colours for the
# liquid pass and six for the liquid-dust one; the slab of the 3D dam break has 3 cells
# along z (two strip colours) and 18 along y at a/16 (5 blocks: both block colours).

def test_tiled_3d_passes_give_the_same_bits_for_1_2_and_3_threads() -> None:
    a = 0.05715
    dr = a / 16
    over = {"numerics.dr": dr, "domain.hi": [6 * a, 4 * a, 4 * dr],
            "blocks.0.hi": [a, 2 * a, 4 * dr]}
    sims = [_run("dam-break-3d", over, 0.01, threads=t, threshold=0) for t in (1, 2, 3)]
    assert sims[0].count(LIQUID) == 16 * 32 * 4
    assert sims[1].split_passes() > 0
    assert sims[0].steps == sims[1].steps == sims[2].steps > 10
    fields = ("x", "y", "z", "vx", "vy", "vz", "rhohat", "pressure", "ax", "ay", "az")
    for sim in sims[1:]:
        for f in fields:
            assert np.array_equal(sims[0].get(LIQUID, f), sim.get(LIQUID, f)), f
