"""Fail loudly, with the cause (issue 7): a run that goes unstable stops, keeps its last
good state, names the offending particle, the field, the step and time and the term that
dominated the particle's rate of change; the command line exits 1 with that on one line
and a sweep records it and goes on.

The broken scene is the hydrostatic tank with C_cfl = 1, no artificial viscosity and the
one-evaluation PEC integrator: it blows up within ~20 steps (0.1 s of wall time).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sphval.api import prepare, run
from sphval.cli import main
from sphval.core import LIQUID, Simulation, UnstableError
from sphval.model import build
from sphval.output import write_outputs
from sphval.studies.sweep import run_sweep

BROKEN = {"numerics.cfl": 1.0, "liquid.alpha": 0.0, "numerics.integrator": "pec",
          "numerics.t_end": 0.5}
BROKEN_SET = [f"{k}={v if not isinstance(v, str) else repr(v)}" for k, v in BROKEN.items()]


def broken_sim(dr: float | None = None) -> Simulation:
    """The broken tank as a bare simulation (no event loop); ``dr`` refines it."""
    extra = {} if dr is None else {"numerics.dr": dr}
    return build(prepare("hydrostatic", {**BROKEN, **extra}), 1).sim


def test_broken_scene_raises_with_the_cause() -> None:
    with pytest.raises(UnstableError) as err:
        run(prepare("hydrostatic", BROKEN), threads=1)
    e = err.value
    assert e.phase == "liquid" and 0 <= e.index
    assert e.field in ("vx", "vy") and math.isfinite(e.value)
    assert 1 < e.step < 200
    assert 0.0 < e.t_good < e.t
    assert len(e.position) == 3 and all(math.isfinite(v) for v in e.position)
    # the pressure drives an acoustic blow-up without artificial viscosity
    assert e.dominant_term == "pressure"
    # the tank's no-slip walls run the laminar viscosity (boundaries.wall)
    assert set(e.contributions) == {"pressure", "artificial-viscosity", "laminar-viscosity",
                                    "gravity"}
    assert e.contributions["pressure"] == max(e.contributions.values())
    assert e.contributions["artificial-viscosity"] == 0.0  # alpha = 0
    assert e.contributions["gravity"] == pytest.approx(9.81)
    assert e.info["rate"] == "a" and e.info["rate_total"] > 0.0
    msg = str(e)
    assert "\n" not in msg
    for word in (f"step {e.step}", f"liquid particle {e.index}", "dominant term: pressure",
                 "the step created energy", "last good state t ="):
        assert word in msg


def test_last_good_state_is_the_start_of_the_failing_step() -> None:
    """The core undoes the failing step: the simulation holds exactly the state a replay
    reaches after step - 1 steps (same bits), with finite fields and rates."""
    sim = broken_sim()
    with pytest.raises(UnstableError) as err:
        sim.advance(1.0)
    e = err.value
    assert sim.steps == e.step - 1 and sim.time == e.t_good
    replay = broken_sim()
    replay.advance(1.0, max_steps=e.step - 1)
    replay.evaluate()  # PEC's last evaluation was at the half step; derived fields at Y^n
    assert replay.time == sim.time
    for name in ("x", "y", "vx", "vy", "rhohat", "theta", "mass", "pressure"):
        a, b = sim.get(LIQUID, name), replay.get(LIQUID, name)
        assert np.all(np.isfinite(a)), name
        assert np.array_equal(a, b), name
    # the rates of the last good state (the attribution's full evaluation) are finite
    assert np.all(np.isfinite(sim.get(LIQUID, "ay")))
    # the failed state differs: the offending particle was elsewhere after the step
    assert e.position[:2] != tuple(sim.positions(LIQUID)[e.index])


def test_same_fault_for_any_thread_count() -> None:
    """3900 particles: above the pair loops' threading threshold (par_threshold, 256
    targets by default), so the passes run split on 2 threads."""
    infos = []
    for threads in (1, 2):
        sim = broken_sim(dr=0.008)
        assert sim.count(LIQUID) > sim.par_threshold
        sim.threads = threads
        with pytest.raises(UnstableError) as err:
            sim.advance(1.0)
        infos.append(err.value.info)
    assert infos[0] == infos[1]


def test_density_fault_is_attributed_to_a_density_rate() -> None:
    """With the energy check off, the same blow-up trips the density check; its cause is
    looked up in d rhohat/dt (continuity is the only density term of the tank)."""
    scene = prepare("hydrostatic", {**BROKEN, "numerics.energy_factor": 0.0,
                                    "numerics.rho_rel_max": 0.02})
    with pytest.raises(UnstableError) as err:
        run(scene, threads=1)
    e = err.value
    assert e.field == "rho"
    assert e.info["rate"] == "drhohat"
    assert e.dominant_term == "liquid-continuity"
    assert set(e.contributions) == {"liquid-continuity"}


def test_unstable_run_writes_last_good_state_and_summary(tmp_path: Path) -> None:
    result = run(prepare("hydrostatic", BROKEN), threads=1, raise_unstable=False)
    assert result.summary["status"] == "unstable"
    write_outputs(result, tmp_path)
    summary = json.loads((tmp_path / "summary.json").read_text())
    f = summary["fault"]
    assert summary["reason"].startswith("unstable at step")
    assert summary["dominant_term"] == f["dominant_term"] == "pressure"
    assert summary["fault_step"] == f["step"] and summary["fault_time"] == f["t"]
    assert summary["fault_field"] == f["field"]
    assert summary["fault_particle"] == f"liquid {f['index']}"
    assert summary["last_good_state"] == "last_good.h5"
    import h5py

    with h5py.File(tmp_path / "last_good.h5") as h5:
        (group,) = h5.values()
        assert group.attrs["t"] == pytest.approx(f["t_good"], rel=1e-15)
        liquid = group["liquid"]
        for name in ("x", "y", "vx", "vy", "mass", "rhohat", "theta", "pressure", "rho"):
            arr = np.asarray(liquid[name])
            assert arr.size == result.summary["particles_liquid"]
            assert np.all(np.isfinite(arr)), name


def test_cli_exits_1_with_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    args = ["run", "hydrostatic", "--quiet", "--threads", "1", "--out", str(tmp_path / "r")]
    for item in BROKEN_SET:
        args += ["--set", item]
    assert main(args) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith("sphval: unstable at step")
    assert "dominant term: pressure" in err[0]
    assert (tmp_path / "r" / "last_good.h5").is_file()
    assert json.loads((tmp_path / "r" / "summary.json").read_text())["status"] == "unstable"


def test_sweep_records_the_fault_and_goes_on(tmp_path: Path) -> None:
    specs = [{"case": "hydrostatic", "params": dict(BROKEN)},
             {"case": "sedimentation", "params": {"rows": 20, "t_end": 0.02}}]
    df = run_sweep(specs, tmp_path, workers=1, progress=False)
    again = pd.read_csv(tmp_path / "results.csv")
    assert list(again["status"]) == ["unstable", "ok"]
    bad = again.iloc[0]
    assert bad["dominant_term"] == "pressure"
    assert bad["fault_field"] in ("vx", "vy") and bad["fault_step"] > 1
    assert bad["fault_particle"].startswith("liquid ")
    assert "dominant term: pressure" in bad["reason"]
    assert df.iloc[1]["status"] == "ok"
    assert (tmp_path / "runs" / df.iloc[0]["id"] / "last_good.h5").is_file()


def test_energy_check_does_not_fire_on_a_healthy_two_fluid_run() -> None:
    """The bound is far from the healthy settling column: kinetic energy stays below 1 %
    of the energy released (measured: 0.2 %)."""
    result = run(prepare("sedimentation", {"rows": 20, "t_end": 0.3}), threads=1)
    assert result.summary["status"] == "ok"


#: where the s = 128 run stops, with the command that regenerates it
S128_FAULT = json.loads((Path(__file__).resolve().parents[1] / "reference_data" / "faults" /
                         "sedimentation-s128-cfl0.25.json").read_text())


@pytest.mark.validation  # about a minute: make validate; the default study runs it too
def test_s128_weak_instability_fails_loudly() -> None:
    """s = 128 m/s at C_cfl = 0.25 (the reference resolution, about 13 s): the midpoint
    integrator's weak instability grows a liquid velocity mode that the density check
    cannot see (densities within 1.2 % of rho0); the energy check stops the run at the
    bottom wall, the pressure term dominating, at the step and time recorded in
    reference_data/faults/sedimentation-s128-cfl0.25.json (with the command that
    regenerates them).  The same run at C_cfl = 0.125 is healthy (the default sweep)."""
    ref = S128_FAULT
    scene = prepare("sedimentation", {"sound_speed": 128.0, "cfl": 0.25, "t_end": 2.9,
                                      "output_interval": 0.05})
    with pytest.raises(UnstableError) as err:
        run(scene, threads=1)
    e = err.value
    assert "the step created energy" in str(e)
    assert abs(e.step - ref["fault_step"]) <= ref["step_tolerance"], (e.step, ref)
    assert e.t == pytest.approx(ref["fault_time"], abs=ref["time_tolerance"])
    assert (e.phase, e.index, e.field) == (ref["phase"], ref["index"], ref["field"])
    assert e.dominant_term == ref["dominant_term"]
    # measured: pressure 376 against artificial viscosity 99.8 m/s^2 (ratio 3.8, with the
    # no-slip walls' laminar viscosity on); the gate keeps pressure clearly dominant
    assert e.contributions["pressure"] > 2.5 * e.contributions["artificial-viscosity"]
