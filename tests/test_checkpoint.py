"""Checkpoint and restart (issue 16, item 7): a run stopped at t1 and restarted from its
checkpoint gives the same bits to t2 as a run that went through without stopping.

Each case is a built-in scene shortened with ``--set``.  Three runs of ``sphval run``:
A to t_end = t1 (its final checkpoint is the stop), R restarted from A's checkpoint to t2,
C straight to t2.  R and C must agree bit for bit: every field and integrator array of the
final state (read back from the final checkpoints), the time series after t1 (and before
it), the snapshot and velocity profile at t2, the step count, the per-effect counters and
the injected dust mass.  Together the cases cover both integrators, with and without dust,
walls, periodic images, dust injection, implicit drag and variable mass.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pytest

from sphval.cli import main

# name: (scene, --set values, t1, t2, checkpoint interval)
CASES: dict[str, tuple[str, list[str], float, float, float]] = {
    # dust + periodic x + bottom wall, midpoint (the case's default integrator)
    "sedimentation-midpoint": ("sedimentation", ["rows=20"], 0.1, 0.2, 0.04),
    # a late stop: the dust has settled by more than half a spacing (a probe that picks
    # its particle at the first sample must pick the same one after the restart)
    "sedimentation-late-stop": ("sedimentation", ["rows=20"], 1.0, 1.1, 0.5),
    # deposition (9): the lowest dust particle stops at the bottom at 0.35 s, before the stop
    "sedimentation-deposition": (
        "sedimentation", ["rows=20", "layer_lo=0.01", "layer_hi=0.2", "grain_diameter=0.5e-3"],
        0.4, 0.5, 0.2),
    # the same with PEC: the stored rates carry over the restart
    "sedimentation-pec": ("sedimentation", ["rows=20", "integrator=pec"], 0.1, 0.2, 0.04),
    # variable liquid mass (21) with PEC: the stored divergence enters the predictor
    "sedimentation-variable-mass-pec": (
        "sedimentation", ["rows=20", "integrator=pec", "variant=variable-mass"], 0.1, 0.2, 0.04),
    # semi-implicit drag (6.6), midpoint
    "sedimentation-implicit-drag": (
        "sedimentation", ["rows=20", "drag_integration=implicit"], 0.1, 0.2, 0.04),
    # no dust, side and bottom walls, PEC, delta-SPH
    "dam-break-pec": ("dam-break", ["numerics.dr=0.0028576"], 0.01, 0.02, 0.004),
    # no dust, walls, midpoint
    "hydrostatic-midpoint": (
        "hydrostatic", ["numerics.dr=0.025", "numerics.integrator=midpoint"], 0.02, 0.04, 0.008),
    # periodic x, bottom wall, dust rows injected at 0, 0.1, 0.2 s (one before the stop,
    # one after), PEC
    "curtain-injection-pec": ("curtain", ["l_over_h=16", "n_row=12"], 0.15, 0.25, 0.05),
}


def _run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str]:
    rc = main(["run", *args, "--threads", "1", "--quiet"])
    return rc, capsys.readouterr().err


def _sets(values: list[str]) -> list[str]:
    return [x for v in values for x in ("--set", v)]


def _core_arrays(path: Path) -> dict[str, np.ndarray]:
    """Every dataset of the core state in a checkpoint, by its path."""
    out: dict[str, np.ndarray] = {}
    with h5py.File(path, "r") as f:
        f["core"].visititems(lambda name, obj: out.__setitem__(name, obj[()])
                             if isinstance(obj, h5py.Dataset) else None)
    return out


def _h5_arrays(path: Path) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda name, obj: out.__setitem__(name, obj[()])
                     if isinstance(obj, h5py.Dataset) else None)
    return out


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


@pytest.mark.parametrize("name", list(CASES))
def test_restart_continues_bitwise(name: str, tmp_path: Path,
                                   capsys: pytest.CaptureFixture[str]) -> None:
    scene, sets, t1, t2, dt_ck = CASES[name]
    snap = [f"outputs.snapshots=[{t2}]", f"outputs.profiles=[{t2}]",
            f"numerics.output_interval={(t2 - t1) / 5}"]
    a, r, c = tmp_path / "a", tmp_path / "r", tmp_path / "c"
    ck = ["--checkpoint-interval", str(dt_ck)]
    rc, err = _run(capsys, scene, *_sets([*sets, *snap, f"t_end={t1}"]), *ck, "--out", str(a))
    assert rc == 0, err
    assert (a / "checkpoint.h5").exists()
    assert not [p.name for p in a.iterdir() if "tmp" in p.name]  # renamed, nothing left over
    rc, err = _run(capsys, scene, *_sets([*sets, *snap, f"t_end={t2}"]), *ck,
                   "--restart", str(a / "checkpoint.h5"), "--out", str(r))
    assert rc == 0, err
    rc, err = _run(capsys, scene, *_sets([*sets, *snap, f"t_end={t2}"]), *ck, "--out", str(c))
    assert rc == 0, err

    sa = json.loads((a / "summary.json").read_text())
    sr = json.loads((r / "summary.json").read_text())
    sc = json.loads((c / "summary.json").read_text())
    t_stop = sa["t_reached"]
    assert t1 <= t_stop < t2
    # the restart did continue: it took steps of its own
    assert sr["steps"] > sa["steps"] > 0
    if name == "sedimentation-deposition":  # deposited dust carried over the restart
        assert pd.read_csv(a / "timeseries.csv").n_deposited.iloc[-1] >= 1
    for key in ("t_reached", "steps", "particles_liquid", "particles_dust",
                "injected_dust_mass", "particle_steps", "counters", "effects_ran"):
        assert sr[key] == sc[key], key
    # the case metrics, computed from the series, profiles and snapshots
    assert json.dumps(sr["metrics"], sort_keys=True) == json.dumps(sc["metrics"], sort_keys=True)

    # final state: every field, integrator array, scalar and counter, bit for bit
    fr, fc = _core_arrays(r / "checkpoint.h5"), _core_arrays(c / "checkpoint.h5")
    assert sorted(fr) == sorted(fc)
    assert len(fr) >= 20
    bad = [k for k in fr if not _same_bits(fr[k], fc[k])]
    assert not bad, f"differ after the restart: {bad}"

    # time series: the same rows, the same bits, after the stop and before it (the sample
    # that run A took only because it ended at t1 is not part of the continued series)
    tr = pd.read_csv(r / "timeseries.csv")
    tc = pd.read_csv(c / "timeseries.csv")
    assert list(tr.columns) == list(tc.columns)
    assert (tc.t > t_stop).sum() >= 4 and (tc.t < t_stop).sum() >= 2
    assert _same_bits(tr.to_numpy(), tc.to_numpy())

    # the snapshot at t2 and the velocity profile at t2
    hr, hc = _h5_arrays(r / "snapshots.h5"), _h5_arrays(c / "snapshots.h5")
    assert hc and all(_same_bits(hr[k], hc[k]) for k in hc)
    pr, pc = pd.read_csv(r / "profiles.csv"), pd.read_csv(c / "profiles.csv")
    assert len(pc) > 0 and _same_bits(pr.to_numpy(), pc.to_numpy())


def test_checkpointing_does_not_change_the_run(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    """Writing checkpoints stops the core at more instants; the trajectory must not see it."""
    sets = _sets(["rows=20", "integrator=pec", "t_end=0.2", "outputs.snapshots=[0.2]",
                  "numerics.output_interval=0.02"])
    rc, err = _run(capsys, "sedimentation", *sets, "--checkpoint-interval", "0.013",
                   "--out", str(tmp_path / "ck"))
    assert rc == 0, err
    rc, err = _run(capsys, "sedimentation", *sets, "--out", str(tmp_path / "plain"))
    assert rc == 0, err
    assert not (tmp_path / "plain" / "checkpoint.h5").exists()
    ta = pd.read_csv(tmp_path / "ck" / "timeseries.csv")
    tb = pd.read_csv(tmp_path / "plain" / "timeseries.csv")
    assert len(ta) >= 10 and _same_bits(ta.to_numpy(), tb.to_numpy())
    ha, hb = _h5_arrays(tmp_path / "ck" / "snapshots.h5"), _h5_arrays(
        tmp_path / "plain" / "snapshots.h5")
    assert hb and all(_same_bits(ha[k], hb[k]) for k in hb)


@pytest.fixture(scope="module")
def sed_checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("sed")
    rc = main(["run", "sedimentation", "--set", "rows=20", "--set", "t_end=0.05",
               "--checkpoint-interval", "0.05", "--threads", "1", "--quiet",
               "--out", str(out)])
    assert rc == 0
    return out / "checkpoint.h5"


@pytest.mark.parametrize("other", [
    ["hydrostatic", "--set", "t_end=0.1"],                      # another scene
    ["sedimentation", "--set", "rows=22", "--set", "t_end=0.1"],  # the same case, other --set
    ["sedimentation", "--set", "rows=20", "--set", "integrator=pec", "--set", "t_end=0.1"],
])
def test_restart_of_another_scene_is_refused(other: list[str], sed_checkpoint: Path,
                                             tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    rc, err = _run(capsys, *other, "--restart", str(sed_checkpoint), "--out", str(tmp_path))
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "scene" in lines[0] and str(sed_checkpoint) in lines[0]
    assert not (tmp_path / "summary.json").exists()


@pytest.mark.parametrize("shift", [1, -1])
@pytest.mark.parametrize("attr", ["version", "core_state_version"])
def test_restart_from_another_layout_version_is_refused(
        attr: str, shift: int, sed_checkpoint: Path, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "ck.h5"
    shutil.copy(sed_checkpoint, path)
    with h5py.File(path, "r+") as f:
        f.attrs[attr] = int(f.attrs[attr]) + shift
    rc, err = _run(capsys, "sedimentation", "--set", "rows=20", "--set", "t_end=0.1",
                   "--restart", str(path), "--out", str(tmp_path / "out"))
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "version" in lines[0] and str(path) in lines[0]


def test_not_a_checkpoint_is_refused(tmp_path: Path,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "x.h5"
    with h5py.File(path, "w") as f:
        f["a"] = np.zeros(3)
    rc, err = _run(capsys, "sedimentation", "--set", "rows=20", "--restart", str(path),
                   "--out", str(tmp_path / "out"))
    assert rc == 2 and len(err.strip().splitlines()) == 1, err
    rc, err = _run(capsys, "sedimentation", "--set", "rows=20", "--restart",
                   str(tmp_path / "missing.h5"), "--out", str(tmp_path / "out"))
    assert rc == 2 and len(err.strip().splitlines()) == 1, err


def test_core_state_vector_refuses_other_versions_and_counts() -> None:
    """The core checks the layout version and the particle counts of a state vector."""
    from sphval.core import CoreConfig, Simulation, SphvalError

    sim = Simulation(CoreConfig(dim=2, h=0.02, hi=(1.0, 1.0, 0.0)), threads=1)
    sim.add("liquid", x=np.array([0.5]), y=np.array([0.5]), mass=1.0, rhohat=1000.0)
    sim.advance(1e-3)
    state = sim.get_state()
    assert state[0] == sim.STATE_VERSION and state[1] == sim.time
    for k, v in ((0, sim.STATE_VERSION + 1), (0, sim.STATE_VERSION - 1), (2, -1.0)):
        bad = state.copy()
        bad[k] = v
        with pytest.raises(SphvalError):
            sim.set_state(bad)
    other = Simulation(CoreConfig(dim=2, h=0.02, hi=(1.0, 1.0, 0.0)), threads=1)
    with pytest.raises(SphvalError, match="particles"):
        other.set_state(state)  # no particles: the counts differ
    sim.set_state(state)
    assert sim.time == state[1] and sim.steps == int(state[2])


def test_restart_after_sigkill_continues_bitwise(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    """A run killed with SIGKILL restarts from its last periodic (mid-run) checkpoint and
    reaches the same bits as a run that was never interrupted."""
    import os
    import signal
    import subprocess
    import sys
    import time

    base = ["rows=20", "integrator=pec", "numerics.output_interval=0.01",
            "outputs.snapshots=[]", "outputs.profiles=[]"]
    killed = tmp_path / "killed"
    ck_file = killed / "checkpoint.h5"
    proc = subprocess.Popen(
        [sys.executable, "-m", "sphval.cli", "run", "sedimentation",
         *_sets([*base, "t_end=50"]), "--checkpoint-interval", "0.05", "--threads", "1",
         "--quiet", "--out", str(killed)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while not ck_file.exists() and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.005)
        time.sleep(0.3)  # let it overwrite the checkpoint once or twice
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    assert ck_file.exists() and not (killed / "summary.json").exists()
    with h5py.File(ck_file, "r") as f:
        t_ck = float(f.attrs["t"])
    t2 = round(t_ck + 0.1, 6)
    rc, err = _run(capsys, "sedimentation", *_sets([*base, f"t_end={t2}"]), "--restart",
                   str(ck_file), "--checkpoint-interval", "0.05", "--out", str(tmp_path / "r"))
    assert rc == 0, err
    rc, err = _run(capsys, "sedimentation", *_sets([*base, f"t_end={t2}"]),
                   "--checkpoint-interval", "0.05", "--out", str(tmp_path / "c"))
    assert rc == 0, err
    fr = _core_arrays(tmp_path / "r" / "checkpoint.h5")
    fc = _core_arrays(tmp_path / "c" / "checkpoint.h5")
    assert sorted(fr) == sorted(fc)
    assert not [k for k in fr if not _same_bits(fr[k], fc[k])]
    tr = pd.read_csv(tmp_path / "r" / "timeseries.csv")
    tc = pd.read_csv(tmp_path / "c" / "timeseries.csv")
    assert len(tc) >= 10 and _same_bits(tr.to_numpy(), tc.to_numpy())


def test_failed_write_keeps_the_previous_checkpoint(tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    """The checkpoint is written to a temporary file and renamed: a write that fails halfway
    leaves the previous checkpoint as it was and no partial file."""
    from sphval import checkpoint as ckpt
    from sphval.api import prepare
    from sphval.run import run_scene

    scene = prepare("sedimentation", {"rows": 20, "t_end": 0.02})
    path = tmp_path / "checkpoint.h5"
    run_scene(scene, threads=1, checkpoint=(0.01, path))
    before = path.read_bytes()

    def broken(*args: object, **kwargs: object) -> None:
        raise OSError("disk full (simulated)")

    monkeypatch.setattr(ckpt, "_frame", broken)
    with pytest.raises(OSError, match="disk full"):
        run_scene(prepare("sedimentation", {"rows": 20, "t_end": 0.04}), threads=1,
                  checkpoint=(0.01, path))
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint.h5"]


def test_restart_follows_the_new_output_schedule(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    """The sedimentation case profiles at t_end by default, so the first run (t_end = 0.1)
    takes a profile at 0.1 that the continued scene (t_end = 0.2, profile at 0.2) does not
    schedule: the restarted run's files are those of a continuous run, that profile
    included (before: profiles.csv of the restart also held the one at 0.1)."""
    a, r, c = tmp_path / "a", tmp_path / "r", tmp_path / "c"
    ck = ["--checkpoint-interval", "0.05"]
    rc, err = _run(capsys, "sedimentation", *_sets(["rows=20", "t_end=0.1"]), *ck,
                   "--out", str(a))
    assert rc == 0, err
    rc, err = _run(capsys, "sedimentation", *_sets(["rows=20", "t_end=0.2"]), *ck,
                   "--restart", str(a / "checkpoint.h5"), "--out", str(r))
    assert rc == 0, err
    rc, err = _run(capsys, "sedimentation", *_sets(["rows=20", "t_end=0.2"]), *ck,
                   "--out", str(c))
    assert rc == 0, err
    assert sorted(pd.read_csv(a / "profiles.csv").t.unique()) == [pytest.approx(0.1)]
    pr, pc = pd.read_csv(r / "profiles.csv"), pd.read_csv(c / "profiles.csv")
    assert list(pc.t.unique()) == list(pr.t.unique())
    assert _same_bits(pr.to_numpy(), pc.to_numpy())
