"""Shared pieces of the sphval benchmark suite (pytest-benchmark).

Everything here is plain functions (also imported by ``benchmarks/roofline.py``) plus a
few fixtures.  The measured quantity is always a *whole* time step as the core runs it:
``Simulation.advance`` in C (neighbour search, every pass of the step's rate evaluations,
the update, the run-time checks and the diagnostics row), K steps per timed call so that
the Python/cffi cost of one call is spread over K steps.

Pair interactions come from the core's own counters: the ``pairs`` counter of the
``liquid-continuity`` effect grows, at every rate evaluation, by the number of neighbour
pairs (r < 2h, self excluded, counted per evaluating target particle) of the liquid
targets over the liquid sources (real particles + periodic images) and, in the ghost
pass, over the wall ghosts.  That is the same counting as the yardstick's ``pairs_per_s``
(``../shared/roofline/README.md``).  The midpoint integrator evaluates the rates twice per
step, PEC once (csrc/sim.c step_once; the dam-break scene uses PEC): pairs/step =
evaluations/step x pairs/evaluation, and the pair rate counts every evaluation.  The number
of evaluations is counted (gravity passes: one per phase per evaluation) and checked
against the integrator of the configuration.
"""

from __future__ import annotations

import math
import os
import re
import resource
import statistics
import subprocess
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sphval import model as scene_mod
from sphval.api import prepare
from sphval.core import DUST, LIQUID, Simulation

REPO = Path(__file__).resolve().parents[1]

#: Martin & Moyce column width a (m); the column is a x 2a (sphval/scenes/dam-break.toml)
COLUMN_A = 0.05715
#: rate evaluations per step of each integrator (csrc/sim.c step_once): midpoint evaluates
#: at Y^n and Y^n+1/2, PEC reuses the rates of the previous half step
EVALUATIONS = {"midpoint": 2, "pec": 1}
#: integrator of the dam-break benchmarks: the scene's own unless SPHVAL_BENCH_INTEGRATOR
#: (midpoint or pec) is set
DAM_BREAK_INTEGRATOR = os.environ.get("SPHVAL_BENCH_INTEGRATOR") or None
#: steps advanced after the build before any timing (first-touch of the packs, the
#: initial evaluation done by dt_limits, caches)
WARMUP_STEPS = 3


@dataclass(frozen=True)
class DamBreakSize:
    """One dam-break size: N columns (dr = a/N, N x 2N particles), K steps per timed
    round, rounds."""

    label: str
    n_columns: int
    steps_per_round: int
    rounds: int

    @property
    def dr(self) -> float:
        return COLUMN_A / self.n_columns

    @property
    def particles(self) -> int:
        return 2 * self.n_columns**2


#: ~1e3, ~1.0e4, ~1.1e5 and ~1.0e6 particles (the size sweep of the cost per
#: particle-step); K and rounds keep each benchmark to a few seconds
DAM_BREAK_SIZES: dict[str, DamBreakSize] = {
    "1e3": DamBreakSize("1e3", 22, 1000, 5),
    "1e4": DamBreakSize("1e4", 71, 100, 5),
    "1.1e5": DamBreakSize("1.1e5", 235, 20, 4),
    "1e6": DamBreakSize("1e6", 707, 3, 3),
}


def resident_bytes() -> int:
    """Resident set size of this process now (``/proc/self/statm``; 0 where absent)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):  # pragma: no cover - not Linux
        return 0


# ----------------------------------------------------------------------------- building
def dam_break_sim(size: DamBreakSize, threads: int) -> Simulation:
    """The built-in 2D dam break at spacing a/N (h/dr = 2 as in the scene)."""
    over: dict[str, Any] = {"numerics.dr": size.dr}
    if DAM_BREAK_INTEGRATOR:
        over["numerics.integrator"] = DAM_BREAK_INTEGRATOR
    s = prepare("dam-break", over)
    sim = scene_mod.build(s, threads=threads).sim
    n = sim.count(LIQUID)
    if n != size.particles:  # the lattice of the block must give N x 2N
        raise AssertionError(f"dam break with N = {size.n_columns}: {n} particles, "
                             f"expected {size.particles}")
    return sim


def dam_break_3d_sim(n_columns: int, layers: int, threads: int) -> Simulation:
    """The built-in 3D dam break (sphval/scenes/dam-break-3d.toml) at dr = a/N with
    ``layers`` particle layers in its periodic z: N x 2N x layers particles."""
    dr = COLUMN_A / n_columns
    s = prepare("dam-break-3d", {"numerics.dr": dr,
                                 "domain.hi": [6 * COLUMN_A, 4 * COLUMN_A, layers * dr],
                                 "blocks.0.hi": [COLUMN_A, 2 * COLUMN_A, layers * dr]})
    sim = scene_mod.build(s, threads=threads).sim
    if sim.count(LIQUID) != 2 * n_columns**2 * layers:
        raise AssertionError(f"3D dam break: {sim.count(LIQUID)} particles, expected "
                             f"{2 * n_columns**2 * layers}")
    return sim


# ----------------------------------------------------------------------------- timing
def _cpu_snapshot() -> tuple[float, float, float]:
    """(wall s, CPU s of all processes from /proc/stat, CPU s of this process)."""
    wall = time.perf_counter()
    try:
        with open("/proc/stat") as f:
            vals = [int(v) for v in f.readline().split()[1:]]
        busy = (sum(vals[:8]) - vals[3] - vals[4]) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):  # pragma: no cover - not Linux
        busy = math.nan
    ru = resource.getrusage(resource.RUSAGE_SELF)  # all threads of this process
    return wall, busy, ru.ru_utime + ru.ru_stime


def other_cores_busy(a: tuple[float, float, float], b: tuple[float, float, float]) -> float:
    """Cores kept busy by *other* processes between two snapshots (all CPU time minus this
    process's); ~0 on an idle machine, up to 1 per competing single-threaded job."""
    wall = b[0] - a[0]
    if wall < 0.05:
        return math.nan  # below the /proc/stat resolution
    return max(0.0, ((b[1] - a[1]) - (b[2] - a[2])) / wall)


@dataclass
class StepTimer:
    """Callable timed by ``benchmark.pedantic``: one call advances ``steps`` steps in C.

    It records its own wall time per call (so the derived rates exist also when
    pytest-benchmark is disabled and runs the target only once).
    """

    sim: Simulation
    steps: int
    durations: list[float] = field(default_factory=list)
    steps_done: list[int] = field(default_factory=list)
    cpu_first: tuple[float, float, float] | None = None
    cpu_last: tuple[float, float, float] | None = None

    def __call__(self) -> None:
        sim = self.sim
        if self.cpu_first is None:
            self.cpu_first = _cpu_snapshot()
        k0 = sim.steps
        t0 = time.perf_counter()
        sim.advance(sim.time + 1.0, max_steps=self.steps)
        t1 = time.perf_counter()
        self.durations.append(t1 - t0)
        self.steps_done.append(sim.steps - k0)
        self.cpu_last = _cpu_snapshot()

    @property
    def other_cores_busy(self) -> float:
        """CPU load of other processes while the rounds ran (see other_cores_busy)."""
        if self.cpu_first is None or self.cpu_last is None:
            return math.nan
        return other_cores_busy(self.cpu_first, self.cpu_last)


def counters_snapshot(sim: Simulation) -> dict[str, Any]:
    """Step number and the per-effect pair and pass counters."""
    c = sim.counters()
    return {"steps": sim.steps, "pairs": {k: v["pairs"] for k, v in c.items()},
            "passes": {k: v["passes"] for k, v in c.items()}}


def evaluations_per_step(sim: Simulation, steps: int, dpasses: Mapping[str, int]) -> float:
    """Rate evaluations per step: counted from the gravity passes (one per phase with
    particles per evaluation) when gravity is on, else from the integrator."""
    expected = EVALUATIONS[sim.config.integrator]
    nphase = (sim.count(LIQUID) > 0) + (sim.count(DUST) > 0)
    if "gravity" not in sim.config.effects or nphase == 0 or steps == 0:
        return float(expected)
    counted = dpasses["gravity"] / (steps * nphase)
    if abs(counted - expected) > 1e-9:
        raise AssertionError(f"{counted} rate evaluations per step counted, the "
                             f"{sim.config.integrator} integrator should make {expected}")
    return counted


def step_figures(sim: Simulation, before: Mapping[str, Any], timer: StepTimer
                 ) -> dict[str, Any]:
    """Rates of the timed steps: per-step time from the median round (the mean is in the
    pytest-benchmark table), particle-steps/s and pair interactions/s (every rate
    evaluation of every step counted)."""
    after = counters_snapshot(sim)
    steps = after["steps"] - before["steps"]
    if steps != sum(timer.steps_done) or not timer.durations:
        raise AssertionError(f"timed rounds advanced {sum(timer.steps_done)} steps, the core "
                             f"counted {steps}")
    per_step = [d / k for d, k in zip(timer.durations, timer.steps_done, strict=True) if k]
    step_s = statistics.median(per_step)
    n = sim.count(LIQUID) + sim.count(DUST)
    dpairs = {k: after["pairs"][k] - before["pairs"][k] for k in after["pairs"]}
    dpasses = {k: after["passes"][k] - before["passes"][k] for k in after["passes"]}
    evals = evaluations_per_step(sim, steps, dpasses)
    pairs_step = dpairs["liquid-continuity"] / steps
    wall_step = dpairs["walls"] / steps
    pairs_eval = pairs_step / evals
    return {
        "particles": n,
        "threads": sim.threads,
        "steps_per_round": timer.steps,
        "rounds": len(timer.durations),
        "timed_steps": steps,
        "step_s_median": step_s,
        "step_s_mean": sum(timer.durations) / steps,
        "step_s_min": min(per_step),
        "particle_steps_per_s": n / step_s,
        "integrator": sim.config.integrator,
        "evaluations_per_step": evals,
        "pairs_per_step": pairs_step,
        "pairs_per_evaluation": pairs_eval,
        "ghost_pairs_per_evaluation": wall_step / evals,
        "neighbours_per_particle": pairs_eval / max(n, 1),
        "pair_interactions_per_s": pairs_step / step_s,
        "particle_evaluations_per_s": n * evals / step_s,
        "pairs_per_step_by_effect": {k: v / steps for k, v in dpairs.items() if v},
        "sim_time_s": sim.time,
        "other_cores_busy": timer.other_cores_busy,
    }


def time_steps(sim: Simulation, steps: int, rounds: int) -> dict[str, Any]:
    """The benchmark method without pytest-benchmark (for ``roofline.py``): ``rounds``
    timed calls of ``steps`` steps each after ``WARMUP_STEPS`` warm-up steps."""
    sim.advance(sim.time + 1.0, max_steps=WARMUP_STEPS)
    timer = StepTimer(sim, steps)
    before = counters_snapshot(sim)
    for _ in range(rounds):
        timer()
    return step_figures(sim, before, timer)


def median_call_time(fn: Callable[[], Any], calls: int, repeat: int = 5) -> float:
    """Median over ``repeat`` batches of the mean time of one call of ``fn``."""
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        out.append((time.perf_counter() - t0) / calls)
    return statistics.median(out)


# ----------------------------------------------------------------------------- machine
_PROBE_DATA = np.linspace(0.0, 1.0, 1 << 19)


def speed_probe() -> float:
    """Seconds of a fixed single-threaded numpy workload (best of 7, ~1 ms each): a
    slowdown of the machine that the load of this VM's processes does not show (host
    contention, frequency) makes it slower too."""
    best = math.inf
    for _ in range(7):
        t0 = time.perf_counter()
        float(np.sqrt(_PROBE_DATA * _PROBE_DATA + 1.0).sum())
        best = min(best, time.perf_counter() - t0)
    return best


def busy_cores(interval: float = 0.5) -> float:
    """CPU cores kept busy by *all* processes over ``interval`` seconds (/proc/stat);
    measured while this process sleeps it is the load of other processes."""
    def read() -> tuple[int, int]:
        with open("/proc/stat") as f:
            vals = [int(v) for v in f.readline().split()[1:]]
        idle = vals[3] + (vals[4] if len(vals) > 4 else 0)
        return sum(vals[:8]), idle

    try:
        tot0, idle0 = read()
        time.sleep(interval)
        tot1, idle1 = read()
    except OSError:  # pragma: no cover - not Linux
        return math.nan
    dt = tot1 - tot0
    ncpu = os.cpu_count() or 1
    return ncpu * (dt - (idle1 - idle0)) / dt if dt > 0 else math.nan


def core_build() -> dict[str, Any]:
    """Path and modification time of the compiled core the figures belong to."""
    import sphval._core as core

    path = Path(core.__file__)
    return {"core_library": str(path),
            "core_built": time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(path.stat().st_mtime))}


def machine_info() -> dict[str, Any]:
    """Cores, load, OpenMP environment and core build: the context of the figures."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover
        cores = os.cpu_count() or 1
    return {"cores": cores, "loadavg_1min": os.getloadavg()[0], **core_build(),
            "busy_cores_before": busy_cores(), "speed_probe_s": speed_probe(),
            "omp_env": {k: v for k, v in os.environ.items() if k.startswith(("OMP_", "GOMP_"))}}


# ----------------------------------------------------------------------------- references
#: the yardstick pair loop and the peer (PySPH) beside the repository (../shared)
YARDSTICK = REPO / ".." / "shared" / "roofline" / "run"
PEER = REPO / ".." / "shared" / "peers" / "run"
#: where ../shared/peers/run installs PySPH (its first call takes 5-10 minutes)
PEER_CACHE = Path.home() / ".cache" / "sphval-peer" / "venv" / "bin" / "python"
_YARD_LINE = re.compile(r"^yardstick\s+(.*)$")
_PEER_LINE = re.compile(r"PySPH dam break: (\d+) particles, (\d+) thread\(s\): ([0-9.e+-]+) "
                        r"particle-steps/s")


def run_yardstick(path: Path = YARDSTICK) -> dict[int, dict[str, float]]:
    """Run the yardstick script; its 'yardstick key=value ...' lines by thread count."""
    proc = subprocess.run(["bash", str(path)], capture_output=True, text=True, check=False,
                          timeout=600)
    if proc.returncode != 0:
        raise RuntimeError(f"{path} failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
    out: dict[int, dict[str, float]] = {}
    for line in proc.stdout.splitlines():
        m = _YARD_LINE.match(line.strip())
        if not m:
            continue
        kv = dict(item.split("=", 1) for item in m.group(1).split())
        out[int(kv["threads"])] = {k: float(v) for k, v in kv.items() if k != "threads"}
    if not out:
        raise RuntimeError(f"{path}: no 'yardstick ...' lines in its output:\n{proc.stdout}")
    return out


def run_peer(threads: int, path: Path = PEER) -> dict[str, float]:
    """PySPH's dam break at 1.1e5 particles (../shared/peers/run THREADS): particles and
    particle-steps/s."""
    proc = subprocess.run(["bash", str(path), str(threads)], capture_output=True, text=True,
                          check=False, timeout=1800)
    m = _PEER_LINE.search(proc.stdout)
    if proc.returncode != 0 or not m:
        raise RuntimeError(f"{path} {threads} failed ({proc.returncode}):\n"
                           f"{proc.stdout[-1000:]}{proc.stderr[-1000:]}")
    return {"particles": float(m.group(1)), "threads": float(m.group(2)),
            "particle_steps_per_s": float(m.group(3))}


def reference_figures() -> dict[str, Any]:
    """The yardstick (1 and 2 threads) and, where PySPH is installed, the peer on 2
    threads, run once per session right before the first dam-break benchmark, so the
    ratios compare figures of the same minutes.  SPHVAL_BENCH_REFERENCES=0 skips both;
    SPHVAL_BENCH_PEER=0 skips the peer (SPHVAL_BENCH_PEER=1 installs it when missing)."""
    out: dict[str, Any] = {"yardstick": {}, "peer": {}, "notes": []}
    if os.environ.get("SPHVAL_BENCH_REFERENCES", "1") == "0":
        out["notes"].append("yardstick and peer skipped (SPHVAL_BENCH_REFERENCES=0)")
        return out
    if YARDSTICK.exists():
        t0 = time.perf_counter()
        out["yardstick"] = run_yardstick()
        out["yardstick_seconds"] = time.perf_counter() - t0
    else:
        out["notes"].append(f"no yardstick at {YARDSTICK.resolve()}")
    want = os.environ.get("SPHVAL_BENCH_PEER", "")
    if PEER.exists() and want != "0" and (PEER_CACHE.exists() or want == "1"):
        t0 = time.perf_counter()
        out["peer"] = {2: run_peer(2)}
        out["peer_seconds"] = time.perf_counter() - t0
    elif want != "0" and not PEER.exists():
        out["notes"].append(f"no peer script at {PEER.resolve()}")
    elif want != "0":
        out["notes"].append(f"peer not run: PySPH is not installed ({PEER_CACHE}); "
                            "SPHVAL_BENCH_PEER=1 make bench installs it (5-10 min)")
    return out


def with_references(fig: dict[str, Any], refs: Mapping[str, Any]) -> dict[str, Any]:
    """The yardstick ratio (pairs/s over the yardstick's at the same thread count) and,
    on 2 threads, the ratio to the peer's particle-steps/s, added to a figure dict."""
    y = refs.get("yardstick", {}).get(fig["threads"])
    if y:
        fig["yardstick_pairs_per_s"] = y["pairs_per_s"]
        fig["yardstick_particle_steps_per_s"] = y["particle_steps_per_s"]
        fig["yardstick_ratio"] = fig["pair_interactions_per_s"] / y["pairs_per_s"]
        fig["yardstick_particle_steps_ratio"] = (fig["particle_steps_per_s"]
                                                 / y["particle_steps_per_s"])
    p = refs.get("peer", {}).get(fig["threads"])
    if p:
        fig["peer_particle_steps_per_s"] = p["particle_steps_per_s"]
        fig["peer_ratio"] = fig["particle_steps_per_s"] / p["particle_steps_per_s"]
    return fig


# ----------------------------------------------------------------------------- fixtures
#: results collected by the tests for the end-of-session summary
RESULTS: dict[str, dict[str, Any]] = {"core": {}, "effects": {}, "overhead": {},
                                      "coupling": {}, "curtain": {}, "3d": {},
                                      "speed_up": {}, "study": {}}
_MACHINE: dict[str, Any] = {}
_REFS: dict[str, Any] = {}


@pytest.fixture(scope="session")
def references() -> dict[str, Any]:
    """Yardstick and peer figures of this session (reference_figures, run once)."""
    if not _REFS:
        _REFS.update(reference_figures())
    return _REFS


@pytest.fixture(scope="session")
def bench_results() -> dict[str, dict[str, Any]]:
    """Session-wide registry of derived figures (printed at the end of the session)."""
    return RESULTS


def slowdown(machine: Mapping[str, Any], before: float) -> float:
    """Worse of the speed probes before and now, relative to the session's first."""
    return max(before, speed_probe()) / machine["speed_probe_s"]


@pytest.fixture(scope="session")
def machine() -> dict[str, Any]:
    """Machine context, measured once before the first benchmark."""
    if not _MACHINE:
        _MACHINE.update(machine_info())
    return _MACHINE


def _fmt(x: float) -> str:
    return f"{x:.3e}" if math.isfinite(x) else "-"


def pytest_terminal_summary(terminalreporter: Any) -> None:
    """Tables of the derived figures (particle-steps/s, pairs/s, effect costs)."""
    tr = terminalreporter
    core, eff, ovh = RESULTS["core"], RESULTS["effects"], RESULTS["overhead"]
    cpl = RESULTS["coupling"]
    if not (core or eff or ovh or cpl or RESULTS["curtain"] or RESULTS["3d"]
            or RESULTS["study"]):
        return
    tr.section("sphval benchmark figures")
    if _MACHINE:
        after = busy_cores()
        tr.write_line(f"core: {_MACHINE['core_library']} built {_MACHINE['core_built']}")
        tr.write_line(f"machine: {_MACHINE['cores']} cores; other processes kept "
                      f"{_MACHINE['busy_cores_before']:.2f} cores busy before the first "
                      f"benchmark, {after:.2f} after the last (load avg before "
                      f"{_MACHINE['loadavg_1min']:.2f})")
        if max(_MACHINE["busy_cores_before"], after) > 0.3:
            tr.write_line("WARNING: the machine was not idle: 2-thread figures (and to a "
                          "lesser extent 1-thread ones) are unreliable")
    if core or eff:
        tr.write_line("('others': cores kept busy by other processes while a benchmark ran; "
                      "'slow': time of a fixed numpy probe around it / at the start)")
    if core:
        tr.write_line("")
        f0 = next(iter(core.values()))
        tr.write_line(f"dam break, whole steps ({f0['integrator']}: "
                      f"{f0['evaluations_per_step']:g} rate evaluation(s) per step; medians "
                      "of rounds)")
        tr.write_line(f"{'size':>6} {'thr':>3} {'particles':>9} {'ms/step':>9} "
                      f"{'particle-steps/s':>16} {'pairs/s':>10} {'pairs/eval':>10} "
                      f"{'nbrs':>5} {'speed-up':>8} {'yard':>5} {'others':>6} {'slow':>5}")
        for (size, thr), f in sorted(core.items(), key=lambda kv: (kv[1]["particles"],
                                                                   kv[0][1])):
            one = core.get((size, 1))
            sp = one["step_s_median"] / f["step_s_median"] if one else math.nan
            tr.write_line(f"{size:>6} {thr:>3} {f['particles']:>9} "
                          f"{1e3 * f['step_s_median']:>9.2f} "
                          f"{_fmt(f['particle_steps_per_s']):>16} "
                          f"{_fmt(f['pair_interactions_per_s']):>10} "
                          f"{_fmt(f['pairs_per_evaluation']):>10} "
                          f"{f['neighbours_per_particle']:>5.1f} {sp:>8.2f} "
                          f"{f.get('yardstick_ratio', math.nan):>5.2f} "
                          f"{f['other_cores_busy']:>6.2f} {f.get('slowdown', math.nan):>5.2f}")
        tr.write_line("('yard': pairs/s over the yardstick's at the same thread count, "
                      "../shared/roofline, run in this session)")
    if _REFS:
        tr.write_line("")
        for thr, y in sorted(_REFS.get("yardstick", {}).items()):
            tr.write_line(f"yardstick, {thr} thread(s): {y['pairs_per_s']:.3e} pairs/s, "
                          f"{y['particle_steps_per_s']:.3e} particle-steps/s")
        for thr, p in sorted(_REFS.get("peer", {}).items()):
            tr.write_line(f"peer PySPH dam break, {thr} thread(s): "
                          f"{p['particle_steps_per_s']:.3e} particle-steps/s "
                          f"({p['particles']:.0f} particles)")
        for note in _REFS.get("notes", []):
            tr.write_line(f"note: {note}")
    if ovh:
        tr.write_line("")
        tr.write_line("per-call overhead of the binding (dam break 1e4, 1 thread)")
        for k, v in ovh.items():
            if isinstance(v, float):
                frac = not k.endswith("_s")
                unit = "" if frac else " us"
                val = v if frac else 1e6 * v
                tr.write_line(f"  {k:<34} {val:>12.4g}{unit}")
    if eff:
        base = eff.get("all")
        tr.write_line("")
        tr.write_line("effect costs, two-fluid block (1 thread): cost = t(all) - t(without); "
                      "'+' effects: t(with) - t(all)")
        tr.write_line(f"{'variant':<24} {'ms/step med':>11} {'ms/step min':>11} "
                      f"{'cost med ms':>11} {'cost min ms':>11} {'cost %':>7} "
                      f"{'others':>6} {'slow':>5}")
        for name, f in eff.items():
            med, mn = f["step_s_median"], f["step_s_min"]
            if base is None or name == "all":
                cm = cn = pc = math.nan
            else:
                sign = 1.0 if name.startswith("+") else -1.0
                cm = sign * (med - base["step_s_median"]) * 1e3
                cn = sign * (mn - base["step_s_min"]) * 1e3
                pc = 100 * cn / (1e3 * base["step_s_min"])
            tr.write_line(f"{name:<24} {1e3 * med:>11.3f} {1e3 * mn:>11.3f} {cm:>11.3f} "
                          f"{cn:>11.3f} {pc:>7.1f} {f['other_cores_busy']:>6.2f} "
                          f"{f.get('slowdown', math.nan):>5.2f}")
    crt = RESULTS["curtain"]
    if crt:
        tr.write_line("")
        tr.write_line("curtain L/h = 64 (from 0.3 s), whole steps")
        for (integ, thr), f in sorted(crt.items()):
            tr.write_line(f"  {integ:<9} {thr} thread(s): {f['particles']} particles, "
                          f"{1e3 * f['step_s_median']:.2f} ms/step, "
                          f"{f['particle_steps_per_s']:.3e} particle-steps/s")
    sed = RESULTS["study"].get("sedimentation")
    if sed:
        tr.write_line("")
        tr.write_line(f"sedimentation column (the study's runs, 1 thread): {sed['particles']} "
                      f"particles, {1e6 * sed['step_s_median']:.1f} us/step, "
                      f"{sed['particle_steps_per_s']:.3e} particle-steps/s")
    if RESULTS["3d"]:
        tr.write_line("")
        tr.write_line("dam break in 3D (slab periodic in z, whole steps) beside the 2D 1.1e5")
        for thr, f in sorted(RESULTS["3d"].items()):
            flat = RESULTS["core"].get(("1.1e5", thr))
            vs = (f"; 2D: {flat['particle_steps_per_s']:.3e}, "
                  f"{flat['neighbours_per_particle']:.1f} neighbours" if flat else "")
            tr.write_line(f"  {thr} thread(s): {f['particles']} particles, "
                          f"{1e3 * f['step_s_median']:.1f} ms/step, "
                          f"{f['particle_steps_per_s']:.3e} particle-steps/s, "
                          f"{f['neighbours_per_particle']:.1f} neighbours, "
                          f"{f['pair_interactions_per_s']:.3e} pairs/s" + vs)
    if cpl.get("two_fluid"):
        c = cpl["two_fluid"]
        tr.write_line("")
        tr.write_line(f"two-fluid / liquid-only block, CPU time per step and particle (1 "
                      f"thread, {c['rounds']} interleaved rounds): median "
                      f"{c['ratio_median']:.3f}, interquartile {c['ratio_q1']:.3f}-"
                      f"{c['ratio_q3']:.3f}")
    if cpl.get("interleaved"):
        c = cpl["interleaved"]
        tr.write_line("")
        tr.write_line(f"consistent / paper coupling form, CPU time per step (two-fluid block, "
                      f"1 thread, {c['rounds']} interleaved rounds): median "
                      f"{c['ratio_median']:.3f}, interquartile {c['ratio_q1']:.3f}-"
                      f"{c['ratio_q3']:.3f}")
    _goals_table(tr, core, eff)

    def bad(f: Mapping[str, Any]) -> bool:
        return f["other_cores_busy"] > 0.15 or f.get("slowdown", 1.0) > 1.15

    noisy = [f"{k[0]}-{k[1]}" for k, f in core.items() if bad(f)]
    noisy += [k for k, f in eff.items() if bad(f)]
    if noisy:
        tr.write_line("")
        tr.write_line("WARNING: other processes used > 0.15 cores (column 'others') or the "
                      "machine ran > 15 % slower than at the start (column 'slow') while "
                      f"these ran: {', '.join(noisy)}; rerun them on an idle machine")


#: the performance goals the session summary is printed against (dam break at 1.1e5
#: particles; cost per particle-step across the size sweep; two-fluid block per particle)
GOALS = {"pss_2_threads": 6.0e6, "pss_1_thread": 3.2e6, "speed_up": 1.85,
         "size_spread": 0.25, "two_fluid_ratio": 1.5, "peer_ratio": 4.0}
#: the yardstick's particle-steps/s when the goals were set (../shared/roofline/README.md:
#: 5.7e6 on 1 thread, 1.1e7 on 2): the goals as fractions of the yardstick, for a machine
#: that runs the yardstick at another speed than it did then
YARDSTICK_THEN = {1: 5.7e6, 2: 1.1e7}


def goal_figures(core: Mapping[tuple[str, int], Mapping[str, Any]],
                 eff: Mapping[str, Mapping[str, Any]]) -> list[tuple[str, float, str, bool]]:
    """(figure, measured value, goal text, met) for each goal that was measured."""
    rows: list[tuple[str, float, str, bool]] = []
    one, two = core.get(("1.1e5", 1)), core.get(("1.1e5", 2))
    if two:
        v = two["particle_steps_per_s"]
        rows.append(("dam break 1.1e5, 2 threads: particle-steps/s", v,
                     f">= {GOALS['pss_2_threads']:.2g}", v >= GOALS["pss_2_threads"]))
    if one:
        v = one["particle_steps_per_s"]
        rows.append(("dam break 1.1e5, 1 thread: particle-steps/s", v,
                     f">= {GOALS['pss_1_thread']:.2g}", v >= GOALS["pss_1_thread"]))
    for f, key, thr in ((two, "pss_2_threads", 2), (one, "pss_1_thread", 1)):
        if f and "yardstick_particle_steps_ratio" in f:
            v = f["yardstick_particle_steps_ratio"]
            g = GOALS[key] / YARDSTICK_THEN[thr]
            rows.append((f"  the same over the yardstick's particle-steps/s ({thr} thread(s), "
                         "this session)", v, f">= {g:.3f}", v >= g))
    if two and "peer_ratio" in two:
        v = two["peer_ratio"]
        rows.append(("dam break 1.1e5, 2 threads: over PySPH's particle-steps/s (this session)",
                     v, f">= {GOALS['peer_ratio']:g}", v >= GOALS["peer_ratio"]))
    yard = _REFS.get("yardstick", {})
    ys = (f" (yardstick: {yard[2]['pairs_per_s'] / yard[1]['pairs_per_s']:.2f})"
          if 1 in yard and 2 in yard else "")
    inter = RESULTS["speed_up"].get("1.1e5")
    if one and two:
        v = one["step_s_median"] / two["step_s_median"]
        if inter:  # minutes apart: reported, the interleaved figure is the goal's
            rows.append((f"dam break 1.1e5: 2-thread speed-up, rows timed apart{ys}", v,
                         "reported", True))
        else:
            rows.append((f"dam break 1.1e5: 2-thread speed-up{ys}", v,
                         f">= {GOALS['speed_up']}", v >= GOALS["speed_up"]))
    if inter:
        v = inter["speed_up_median"]
        rows.append(("dam break 1.1e5: 2-thread speed-up, interleaved rounds (median)", v,
                     f">= {GOALS['speed_up']}", v >= GOALS["speed_up"]))
    per = [f["step_s_per_particle"] for (size, thr), f in core.items()
           if thr == 1 and "step_s_per_particle" in f]
    if len(per) >= 2:
        med = statistics.median(per)
        v = max(abs(p / med - 1.0) for p in per)
        rows.append((f"cost per particle-step over {len(per)} sizes (1 thread): largest "
                     "deviation from the median", v, f"<= {GOALS['size_spread']:.0%}",
                     v <= GOALS["size_spread"]))
    big = [f for (size, thr), f in core.items() if size == "1e6"]
    if big:
        v = max(f["memory_bytes_per_particle"] for f in big)
        rows.append(("dam break 1e6: resident memory per particle (bytes)", v, "reported",
                     True))
    tf = RESULTS["coupling"].get("two_fluid")
    if tf:
        v = tf["ratio_median"]
        rows.append(("two-fluid block / liquid-only step, per particle (1 thread, "
                     "interleaved)", v, f"<= {GOALS['two_fluid_ratio']}",
                     v <= GOALS["two_fluid_ratio"]))
    elif "all" in eff and "liquid-only" in eff:
        v = eff["all"]["step_s_per_particle"] / eff["liquid-only"]["step_s_per_particle"]
        rows.append(("two-fluid block / liquid-only step, per particle (1 thread)", v,
                     f"<= {GOALS['two_fluid_ratio']}", v <= GOALS["two_fluid_ratio"]))
    return rows


def _goals_table(tr: Any, core: Mapping[tuple[str, int], Mapping[str, Any]],
                 eff: Mapping[str, Mapping[str, Any]]) -> None:
    rows = goal_figures(core, eff)
    if not rows:
        return
    tr.write_line("")
    tr.write_line("against the goals (an idle machine is required for them to mean anything)")
    for name, v, goal, met in rows:
        tr.write_line(f"  {name:<72} {v:>11.4g}  goal {goal:<9} "
                      f"{'met' if met else 'NOT met'}")
