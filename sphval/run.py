"""Running a scene: the time loop runs in C; this module schedules the events around it.

Between two events (a time-series sample, a snapshot, a profile, a source row) the core
advances on its own (:meth:`Simulation.advance`).  Samples are taken at the first step with
``t >= t_k`` and labelled with that step's time, so the trajectory never depends on the
output schedule.  Source rows are placed phase-exactly (docs/model.md §7.2): a row due at t_k
and inserted at t >= t_k starts at ``r_inj + u0 (t - t_k)``.
"""

from __future__ import annotations

import datetime
import math
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from sphval import checkpoint as ckpt
from sphval.core import DIAG_COLUMNS, DUST, LIQUID, Simulation, UnstableError, effects_used
from sphval.model import AXES, Built, build, lattice

Probe = Callable[[Simulation, float], Mapping[str, float]]
#: called after every time-series sample with all the rows so far (e.g. to stream them)
SeriesSink = Callable[[list[dict[str, float]]], None]
#: polled between two events of the time loop; True stops the run (status "interrupted")
StopFlag = Callable[[], bool]
#: seconds of wall time between two plain progress lines (stderr not a terminal)
PROGRESS_LINE_S = 3.0


@dataclass
class RunResult:
    """Everything one run produced; every result carries its cost (``summary``)."""

    scene: dict[str, Any]
    timeseries: pd.DataFrame
    steps: pd.DataFrame
    snapshots: dict[float, dict[str, dict[str, np.ndarray]]]
    profiles: dict[float, pd.DataFrame]
    counters: dict[str, dict[str, int]]
    summary: dict[str, Any]
    fault: dict[str, Any] | None = None
    metrics: dict[str, Any] = field(default_factory=dict)
    #: unstable run: all fields of the last good state (the start of the failing step)
    last_good: dict[str, dict[str, np.ndarray]] | None = None
    #: ``run_scene(keep_final=True)``: the time and all fields of the state the run ended in
    final: tuple[float, dict[str, dict[str, np.ndarray]]] | None = None


def _steps_frame(frames: list[np.ndarray]) -> pd.DataFrame:
    """The per-step diagnostics of a run (columns DIAG_COLUMNS) from the arrays of its
    :meth:`Simulation.advance_array` calls; an empty frame when it made no step."""
    if not frames:
        return pd.DataFrame()
    return pd.DataFrame(np.concatenate(frames), columns=list(DIAG_COLUMNS))


def base_probe(sim: Simulation, t: float) -> dict[str, float]:
    """Generic sample: mean dust vertical velocity, liquid extremes, energies, dust counts."""
    out: dict[str, float] = {"t": t}
    nd = sim.count(DUST)
    if nd:
        act = sim.get(DUST, "active") > 0
        vy = sim.get(DUST, "vy")
        m = sim.get(DUST, "mass")
        out["v_dust"] = float(vy[act].mean()) if act.any() else math.nan
        out["n_dust"] = float(act.sum())
        out["n_deposited"] = float((~act).sum())
        out["dust_mass_water"] = float(m[act].sum())
        out["dust_mass_total"] = float(m.sum())
    if sim.count(LIQUID):
        th = sim.get(LIQUID, "theta")
        v = sim.velocities(LIQUID)
        m = sim.get(LIQUID, "mass")
        out["theta_min"] = float(th.min())
        out["ekin_liquid"] = float(0.5 * np.sum(m * np.sum(v * v, axis=1)))
        out["umax_liquid"] = float(np.sqrt(np.max(np.sum(v * v, axis=1))))
        out["mass_liquid"] = float(m.sum())
    return out


def velocity_profile(sim: Simulation, dr: float) -> pd.DataFrame:
    """Horizontally averaged liquid vertical velocity v_L(y) in bins of one spacing."""
    y = sim.get(LIQUID, "y")
    vy = sim.get(LIQUID, "vy")
    if y.size == 0:
        return pd.DataFrame({"y": [], "v": []})
    k = np.floor(y / dr).astype(int)
    df = pd.DataFrame({"k": k, "v": vy}).groupby("k")["v"].mean().reset_index()
    return pd.DataFrame({"y": (df["k"] + 0.5) * dr, "v": df["v"]})


def snapshot(sim: Simulation) -> dict[str, dict[str, np.ndarray]]:
    """All writable and derived fields of both phases, and the acceleration ``ax, ay[,
    az]`` of the core's last rate evaluation (the rates the step that reached this time
    used; 0 before the first step)."""
    dim = sim.config.dim
    names = [*AXES[:dim], *(f"v{a}" for a in AXES[:dim]), "mass", "rhohat", "theta",
             "active", "pressure", "rho", *(f"a{a}" for a in AXES[:dim])]
    out = {}
    for ph, label in ((LIQUID, "liquid"), (DUST, "dust")):
        out[label] = {n: sim.get(ph, n) for n in names}
    return out


class _Sources:
    """Dust rows injected every ``interval`` (phase-exact placement)."""

    def __init__(self, built: Built, t_end: float):
        s = built.scene
        self.rows: list[tuple[float, np.ndarray, np.ndarray, float]] = []
        dim, dr = built.config.dim, built.dr
        rho_d = s["dust"]["rho"]
        for src in s["sources"]:
            lo, hi = np.array(src["lo"]), np.array(src["hi"])
            off = np.full(dim, 0.5)
            off[1] = 0.0
            pts = lattice(lo, np.maximum(hi, lo), dr, off)
            vel = np.array(src["velocity"] if src["velocity"] is not None else [0.0] * dim)
            stop = min(src["stop"], t_end)
            k = 0
            while True:
                tk = src["start"] + k * src["interval"]
                if tk > stop + 1e-12:
                    break
                self.rows.append((tk, pts, vel, src["theta"] * rho_d))
                k += 1
        self.rows.sort(key=lambda r: r[0])
        self.next = 0
        self.vol = dr**dim
        self.injected_mass = 0.0

    def next_time(self) -> float:
        return self.rows[self.next][0] if self.next < len(self.rows) else math.inf

    def inject_due(self, sim: Simulation) -> None:
        t = sim.time
        while self.next < len(self.rows) and self.rows[self.next][0] <= t + 1e-15:
            tk, pts, vel, rh = self.rows[self.next]
            pos = pts + vel * (t - tk)
            dim = pts.shape[1]
            fields = {AXES[a]: pos[:, a] for a in range(dim)}
            fields.update({f"v{AXES[a]}": np.full(len(pos), vel[a]) for a in range(dim)})
            sim.add(DUST, mass=np.full(len(pos), rh * self.vol), rhohat=np.full(len(pos), rh),
                    **fields)
            self.injected_mass += rh * self.vol * len(pos)
            self.next += 1


def progress_line(t: float, t_end: float, steps: int, particle_steps: int,
                  wall: float) -> str:
    """One plain progress line: simulated time reached, steps, throughput."""
    rate = particle_steps / wall if wall > 0 else 0.0
    return f"t = {t:.4g}/{t_end:g} s, {steps} steps, {rate:.3g} particle-steps/s"


ProgressFn = Callable[[float, int, float, int], None]


def _progress(mode: bool | str, t_end: float) -> ProgressFn:
    """The progress callback ``(t, steps, wall, particle_steps)``: ``False`` none; ``True``
    a tqdm bar when stderr is a terminal, else a plain line (:func:`progress_line`) every
    :data:`PROGRESS_LINE_S` s of wall time; ``"lines"`` the plain lines in any case."""
    if not mode:
        return lambda t, steps, wall, ps: None
    bar = None
    if mode != "lines" and sys.stderr.isatty():
        try:
            from tqdm import tqdm

            bar = tqdm(total=t_end, unit="s(sim)", bar_format="{l_bar}{bar}| {n:.3f}/"
                       "{total:.3f} s [{elapsed}<{remaining}{postfix}]", file=sys.stderr)
        except ImportError:  # pragma: no cover
            bar = None
    if bar is None:
        last = [0.0]

        def line(t: float, steps: int, wall: float, ps: int) -> None:
            if wall - last[0] >= PROGRESS_LINE_S:
                last[0] = wall
                print(progress_line(t, t_end, steps, ps, wall), file=sys.stderr, flush=True)

        return line

    def update(t: float, steps: int, wall: float, ps: int) -> None:
        assert bar is not None
        bar.n = min(t, t_end)
        bar.set_postfix_str(f"{steps / wall if wall > 0 else 0:.0f} steps/s", refresh=False)
        bar.refresh()
        if t >= t_end:
            bar.close()

    return update


def run_scene(scene: Mapping[str, Any], *, threads: int | None = None,
              probes: tuple[Probe, ...] = (), progress: bool | str = False,
              built: Built | None = None,
              checkpoint: tuple[float, Path] | None = None,
              restore: ckpt.Checkpoint | None = None,
              series: SeriesSink | None = None, stop: StopFlag | None = None,
              keep_final: bool = False) -> RunResult:
    """Run a validated scene to ``numerics.t_end``; never raises for an unstable run (the
    result has ``status = 'unstable'`` and the fault), only for bad input.

    ``checkpoint = (interval, path)`` writes the full state (:mod:`sphval.checkpoint`) to
    ``path`` at the first step at or after every multiple of ``interval``, at the end and
    when the run is stopped; ``restore`` continues from a checkpoint of the same scene, bit
    for bit.  ``series(rows)`` is called after every sample with all rows so far (the
    restored ones first); ``stop()`` is polled between two events and, once true, ends the
    run early with ``status = 'interrupted'``; ``keep_final`` keeps the end state in
    ``result.final``.  None of the three changes the trajectory."""
    if restore is not None:
        ckpt.check_scene(restore, scene)
    b = built or build(scene, threads)
    sim, s = b.sim, b.scene
    num = s["numerics"]
    t_end = float(num["t_end"])
    dt_out = float(num["output_interval"])
    sources = _Sources(b, t_end)
    sources.inject_due(sim)
    snaps_t = sorted(set(s["outputs"]["snapshots"]))
    prof_t = sorted(set(s["outputs"]["profiles"]))
    rows: list[dict[str, float]] = []
    steps_frames: list[np.ndarray] = []  # per-step diagnostics, DIAG_COLUMNS
    snapshots: dict[float, dict[str, dict[str, np.ndarray]]] = {}
    profiles: dict[float, pd.DataFrame] = {}
    k_out = 0
    fault = None
    last_good = None
    status, reason = "ok", ""
    particle_steps = 0
    bar = _progress(progress, t_end)
    wall_before = 0.0
    started_utc = _utc_now()
    if restore is not None:
        for p in probes:  # a probe that keeps what its first sample saw sees it again
            p(sim, sim.time)
        ckpt.restore(sim, restore)
        r = restore.run
        sources.next, sources.injected_mass = r.sources_next, r.injected_mass
        k_out, particle_steps, wall_before = r.k_out, r.particle_steps, r.wall_time_s
        rows = list(r.rows)
        steps_frames = [r.steps[list(DIAG_COLUMNS)].to_numpy()] if len(r.steps) else []
        # the restarted scene's schedule decides (it may change the output times): a
        # snapshot or profile of the first run at a time the new schedule does not have
        # is dropped, so the result is that of a continuous run of the new scene
        snapshots = {t: v for t, v in r.snapshots.items() if t in snaps_t}
        profiles = {t: v for t, v in r.profiles.items() if t in prof_t}
        snaps_t = [t for t in snaps_t if t in snapshots or t > sim.time]
        prof_t = [t for t in prof_t if t in profiles or t > sim.time]
    t_ck = math.inf
    if checkpoint is not None:
        t_ck = (math.floor(sim.time / checkpoint[0] + 1e-9) + 1) * checkpoint[0]

    def save() -> None:
        assert checkpoint is not None
        steps = _steps_frame(steps_frames)
        kept = rows
        if (sim.time >= t_end and len(rows) > 1 and rows[-1]["t"] == sim.time
                and not _crossed(rows[-2]["t"], sim.time, dt_out)):
            kept = rows[:-1]  # sampled only because this run ends here: not on the schedule
        ckpt.write_checkpoint(checkpoint[1], sim, s, ckpt.RunState(
            k_out=k_out, particle_steps=particle_steps,
            wall_time_s=wall_before + time.perf_counter() - wall0,
            sources_next=sources.next, injected_mass=sources.injected_mass, rows=kept,
            steps=steps, snapshots=snapshots, profiles=profiles))

    def sample() -> None:
        row = base_probe(sim, sim.time)
        for p in probes:
            row.update(p(sim, sim.time))
        rows.append(row)
        if series is not None:
            series(rows)

    if restore is None:
        sample()
    elif series is not None and rows:
        series(rows)
    wall0 = time.perf_counter()
    while sim.time < t_end:
        if stop is not None and stop():
            status, reason = "interrupted", f"interrupted at t = {sim.time:.6g} s"
            if checkpoint is not None:
                save()
            break
        t_next = min(t_end, (k_out + 1) * dt_out, sources.next_time(), t_ck,
                     *[t for t in snaps_t if t > sim.time - 1e-15 and t not in snapshots],
                     *[t for t in prof_t if t > sim.time - 1e-15 and t not in profiles])
        n_before = sim.count(LIQUID) + sim.count(DUST)
        steps_before = sim.steps
        try:
            steps_frames.append(sim.advance_array(t_next))
        except UnstableError as exc:
            steps_frames.append(exc.diagnostics.to_numpy())
            fault = exc.info
            status, reason = "unstable", str(exc)
            last_good = snapshot(sim)  # the core undid the failing step
            particle_steps += (sim.steps - steps_before) * n_before
            break
        particle_steps += (sim.steps - steps_before) * n_before
        sources.inject_due(sim)
        while (k_out + 1) * dt_out <= sim.time + 1e-12:
            k_out += 1
        if rows[-1]["t"] < sim.time and (abs(sim.time - t_end) < 1e-15 or sim.time >= t_end
                                         or _crossed(rows[-1]["t"], sim.time, dt_out)):
            sample()
        for t in snaps_t:
            if t not in snapshots and sim.time >= t - 1e-15:
                snapshots[t] = snapshot(sim)
        for t in prof_t:
            if t not in profiles and sim.time >= t - 1e-15:
                profiles[t] = velocity_profile(sim, b.dr)
        if checkpoint is not None and (sim.time >= t_ck - 1e-15 or sim.time >= t_end):
            save()
            t_ck = (math.floor(sim.time / checkpoint[0] + 1e-9) + 1) * checkpoint[0]
        bar(sim.time, sim.steps, time.perf_counter() - wall0, particle_steps)
    wall = wall_before + time.perf_counter() - wall0
    if status == "ok" and rows[-1]["t"] < sim.time:
        sample()
    counters = sim.counters()
    steps_df = _steps_frame(steps_frames)
    timeseries = pd.DataFrame(rows)
    if len(steps_df) and len(timeseries):
        # cumulative core counters at each sample (the sample is taken after a step)
        extra = steps_df[["t", "clamp_events", "wall_reflections"]]
        timeseries = pd.merge_asof(timeseries.sort_values("t"), extra.sort_values("t"),
                                   on="t", direction="backward").fillna(
            {"clamp_events": 0.0, "wall_reflections": 0.0})
    final = (sim.time, snapshot(sim)) if keep_final else None
    summary = {
        "status": status, "reason": reason, "started_utc": started_utc,
        "t_end": t_end, "t_reached": sim.time,
        "steps": sim.steps, "wall_time_s": wall,
        "particles_liquid": sim.count(LIQUID), "particles_dust": sim.count(DUST),
        "particle_steps": particle_steps,
        "particle_steps_per_s": particle_steps / wall if wall > 0 else math.nan,
        "threads": sim.threads, "h": b.h, "dr": b.dr,
        "effects_requested": list(b.config.effects),
        "effects_ran": effects_used(counters),
        "injected_dust_mass": sources.injected_mass,
    }
    if fault:
        summary.update(fault_summary(fault))
    return RunResult(scene=dict(s), timeseries=timeseries, steps=steps_df,
                     snapshots=snapshots, profiles=profiles, counters=counters,
                     summary=summary, fault=fault, last_good=last_good, final=final)


def _utc_now() -> str:
    """The current UTC time, ISO 8601 to the second (``2026-12-18T07:02:14Z``)."""
    return datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


def fault_summary(fault: Mapping[str, Any]) -> dict[str, Any]:
    """Flat summary entries of a failed check (also the sweep's results.csv columns)."""
    particle = (f"{fault['phase']} {fault['index']}" if fault.get("phase") is not None
                else "")
    return {"fault_step": fault.get("step"), "fault_time": fault.get("t"),
            "fault_t_good": fault.get("t_good"), "fault_field": fault.get("field"),
            "fault_particle": particle, "fault_position": list(fault.get("position") or ()),
            "fault_value": fault.get("value"), "dominant_term": fault.get("dominant_term")}


def _crossed(t_prev: float, t_now: float, dt_out: float) -> bool:
    """True when a sampling instant k*dt_out lies in (t_prev, t_now]."""
    return math.floor(t_now / dt_out + 1e-9) > math.floor(t_prev / dt_out + 1e-9)
