"""The ``sphval`` command: ``cases``, ``check`` and ``run``, their output files and exit codes
(0 ok, 1 unstable run with the summary still written, 2 bad input with one line on stderr
and no traceback).

Most tests call :func:`sphval.cli.main` in-process; :func:`test_exit_codes_of_the_real_command`
runs the installed ``sphval`` script to check the process exit codes.  Every run is short
(t_end <= 0.05 s) and single-threaded.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pandas as pd
import pytest

from sphval.api import prepare
from sphval.cases.hard import HARD_CASES
from sphval.cli import EXIT_BAD_INPUT, EXIT_OK, EXIT_UNSTABLE, main
from sphval.core import EFFECTS
from sphval.model import builtin_cases, derive_effects

BUILTINS = ("curtain", "dam-break", "hydrostatic", "sedimentation")
#: built-in scenes of a case in 3D (issue 18), named after it
SCENES_3D = ("dam-break-3d", "hydrostatic-3d")
SPHVAL = Path(sys.executable).with_name("sphval")
#: a run that goes unstable at its first step: the hydrostatic start deviates from rho0
#: by more than 1e-6, so the density check of the core stops the run
UNSTABLE = ["dam-break", "--set", "t_end=0.02", "--set", "numerics.rho_rel_max=1e-6"]


def run_main(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def assert_one_line_error(err: str) -> str:
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("sphval: ") and len(lines[0]) > len("sphval: ")
    return lines[0]


# ----------------------------------------------------------------------------- cases
def test_cases_lists_the_builtin_cases(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, err = run_main(capsys, "cases")
    assert rc == EXIT_OK and err == ""
    lines = out.strip().splitlines()
    assert [line.split()[0] for line in lines] == sorted([*BUILTINS, *SCENES_3D,
                                                          *HARD_CASES])
    for line in lines:
        name, desc = line.split(None, 1)
        assert desc.strip()
        assert name in builtin_cases()


# ----------------------------------------------------------------------------- check
def _field(out: str, label: str) -> str:
    m = re.search(rf"^{label}\s+(.*)$", out, re.MULTILINE)
    assert m, f"no {label!r} line in:\n{out}"
    return m.group(1)


@pytest.mark.parametrize("name", BUILTINS)
def test_check_prints_what_the_run_will_do(capsys: pytest.CaptureFixture[str],
                                           name: str) -> None:
    rc, out, err = run_main(capsys, "check", name, "--threads", "1")
    assert rc == EXIT_OK and err == ""
    scene = prepare(name)
    assert _field(out, "scene").startswith(name)
    assert _field(out, "effects").split(", ") == derive_effects(scene)
    m = re.fullmatch(r"liquid (\d+), dust (\d+)( \(\+ sources: (\d+)\))?",
                     _field(out, "particles"))
    assert m and int(m.group(1)) > 0
    assert (int(m.group(2)) > 0) == (name == "sedimentation")
    assert (m.group(4) is not None) == (name == "curtain")  # the curtain's dust comes in rows
    h = float(re.match(r"([\d.e+-]+) m \(dr ([\d.e+-]+) m\)", _field(out, "h")).group(1))
    assert h == pytest.approx(scene["numerics"]["h_over_dr"] * scene["numerics"]["dr"],
                              rel=1e-5)
    dt = re.match(r"([\d.e+-]+) s, limited by (\w+) \((.*)\)", _field(out, "dt"))
    assert dt and float(dt.group(1)) > 0
    assert dt.group(2) in ("cfl", "force", "viscosity", "drag", "dt_max")
    assert dt.group(2) in dt.group(3)  # the limiting constraint is among the listed ones
    assert "steps" in out and "warning" not in out


def test_check_sedimentation_small_grains_warns(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, err = run_main(capsys, "check", "sedimentation", "--set", "grain_diameter=20e-6",
                            "--threads", "1")
    assert rc == EXIT_OK and err == ""
    assert "limited by drag" in _field(out, "dt")
    warnings = re.findall(r"^warning\s+(.*)$", out, re.MULTILINE)
    assert any("explicit drag limits dt" in w for w in warnings), out
    assert any("resolution criterion" in w and "h < s t_s" in w for w in warnings), out


def test_check_with_overrides(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, _ = run_main(capsys, "check", "sedimentation", "--set", "variant=closed-box",
                          "--set", "theta_d=0.05", "--set", "t_end=0.1", "--threads", "1")
    assert rc == EXIT_OK
    assert "to t_end = 0.1 s" in out
    rc, out, _ = run_main(capsys, "check", "hydrostatic", "--set", "numerics.dr=0.025",
                          "--threads", "1")
    assert rc == EXIT_OK and _field(out, "particles") == "liquid 400, dust 0"


# ----------------------------------------------------------------------------- run
def test_run_writes_outputs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out_dir = tmp_path / "out"
    rc, out, err = run_main(capsys, "run", "hydrostatic", "--set", "t_end=0.05", "--set",
                            "outputs.snapshots=[0.05]", "--out", str(out_dir), "--quiet",
                            "--vtk", "--threads", "1")
    assert rc == EXIT_OK and err == ""
    assert out.splitlines()[0].startswith("hydrostatic: ok, t = ")
    assert str(out_dir) in out.splitlines()[0]

    ts = pd.read_csv(out_dir / "timeseries.csv")
    assert ts["t"].iloc[0] == 0.0 and ts["t"].iloc[-1] >= 0.05
    assert np.all(np.diff(ts["t"]) > 0)
    assert {"umax_liquid", "mass_liquid", "ekin_liquid"} <= set(ts.columns)

    summary = json.loads((out_dir / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["reason"] == ""
    assert summary["t_end"] == 0.05 and summary["t_reached"] >= 0.05
    assert summary["steps"] > 0 and summary["wall_time_s"] > 0
    assert summary["particles_liquid"] == 1600 and summary["particles_dust"] == 0
    assert summary["particle_steps"] == summary["steps"] * 1600
    assert summary["particle_steps_per_s"] == pytest.approx(
        summary["particle_steps"] / summary["wall_time_s"])
    assert summary["threads"] == 1
    # no-slip walls (the default boundaries.wall) run the laminar viscosity
    assert summary["effects_requested"] == ["gravity", "pressure", "artificial-viscosity",
                                            "laminar-viscosity"]
    assert set(summary["effects_ran"]) == {"gravity", "pressure", "artificial-viscosity",
                                           "laminar-viscosity", "liquid-continuity", "walls"}
    assert set(summary["counters"]) == set(EFFECTS)
    assert summary["counters"]["drag"] == {"pairs": 0, "passes": 0}
    assert summary["counters"]["pressure"]["pairs"] > 0
    assert summary["fault"] is None
    assert summary["scene"]["numerics"]["t_end"] == 0.05
    assert "pressure_rel_error_max" in summary["metrics"]

    with h5py.File(out_dir / "snapshots.h5") as f:
        assert list(f) == ["snapshot_0000"]
        g = f["snapshot_0000"]
        assert g.attrs["t"] == pytest.approx(0.05)
        assert g["liquid"]["x"].shape == (1600,) and g["dust"]["x"].shape == (0,)
        assert {"x", "y", "vx", "vy", "mass", "rhohat", "pressure"} <= set(g["liquid"])

    vtps = sorted(out_dir.glob("*.vtp"))
    assert [p.name for p in vtps] == ["dust_0000.vtp", "liquid_0000.vtp"]
    assert (out_dir / "liquid.pvd").is_file() and (out_dir / "dust.pvd").is_file()
    piece = ET.parse(vtps[1]).getroot().find("PolyData/Piece")
    assert piece is not None and piece.get("NumberOfPoints") == "1600"


def test_run_without_snapshots_vtk_writes_the_final_state(tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]
                                                          ) -> None:
    """hydrostatic.toml stores a snapshot at t = 2 s: a 0.02 s run reaches none, so no
    snapshots.h5; --vtk writes the final state instead and says so in one line (issue 17
    item 4; before, --vtk wrote nothing here, silently)."""
    rc, _, err = run_main(capsys, "run", "hydrostatic", "--set", "t_end=0.02", "--out",
                          str(tmp_path), "--quiet", "--vtk", "--threads", "1")
    assert rc == EXIT_OK
    assert (tmp_path / "summary.json").is_file() and (tmp_path / "timeseries.csv").is_file()
    assert not (tmp_path / "snapshots.h5").exists()
    files = sorted(p.name for p in tmp_path.glob("*.vtp"))
    assert [f.split("_")[0] for f in files] == ["dust", "liquid"], files  # a file per phase
    assert len([ln for ln in err.splitlines() if "final state" in ln]) == 1
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert sorted(summary["final_state_vtk"]) == sorted([*files, "dust.pvd", "liquid.pvd"])
    n = summary["particles_liquid"]
    assert n > 0 and f'NumberOfPoints="{n}"' in (tmp_path / files[1]).read_text()


def test_run_sedimentation_short(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, _ = run_main(capsys, "run", "sedimentation", "--set", "t_end=0.01", "--set",
                          "variant=theta-summation", "--out", str(tmp_path), "--quiet",
                          "--threads", "1")
    assert rc == EXIT_OK and out.startswith("sedimentation: ok")
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert "theta-summation" in summary["effects_requested"]
    assert "theta-evolution" not in summary["effects_ran"]
    assert summary["counters"]["theta-evolution"] == {"pairs": 0, "passes": 0}
    assert summary["counters"]["theta-summation"]["pairs"] > 0
    assert summary["particles_dust"] == 20
    assert summary["scene"]["parameters"]["variant"] == "theta-summation"
    prof = pd.read_csv(tmp_path / "profiles.csv")
    assert set(prof["t"]) == {0.01}


def test_run_default_output_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                   capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    rc, _, _ = run_main(capsys, "run", "hydrostatic", "--set", "t_end=0.01", "--set",
                        "numerics.dr=0.025", "--quiet", "--threads", "1")
    assert rc == EXIT_OK
    summary = json.loads((tmp_path / "runs" / "hydrostatic" / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["particles_liquid"] == 400


def test_unstable_run_exits_1_and_writes_summary(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, err = run_main(capsys, "run", *UNSTABLE, "--out", str(tmp_path), "--quiet",
                            "--threads", "1")
    assert rc == EXIT_UNSTABLE
    assert out.startswith("dam-break: unstable")
    line = assert_one_line_error(err)
    assert "unstable at step" in line
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "unstable"
    assert summary["reason"] and summary["reason"] in line
    fault = summary["fault"]
    # the failing step is undone: the run reached its last good state
    assert 0 < fault["t"] < summary["t_end"] == 0.02
    assert summary["t_reached"] == fault["t_good"] < fault["t"]
    assert summary["steps"] == fault["step"] - 1 >= 0
    assert (tmp_path / "last_good.h5").is_file()
    assert fault["phase"] == "liquid" and fault["field"] == "rho"
    assert abs(fault["value"] / 1000.0 - 1) > 1e-6  # really outside rho0 (1 +- 1e-6)
    assert set(summary["counters"]) == set(EFFECTS)
    assert (tmp_path / "timeseries.csv").is_file()


# ----------------------------------------------------------------------------- bad input
def _syntax_error(tmp: Path) -> str:
    p = tmp / "broken.toml"
    p.write_text("[scene]\nname = \"x\"\n[numerics]\ndr = = 0.1\n")
    return str(p)


def _unknown_key(tmp: Path) -> str:
    text = (builtin_cases()["hydrostatic"].read_text()
            .replace("gamma = 7.0", "gama = 7.0"))
    p = tmp / "typo.toml"
    p.write_text(text)
    return str(p)


BAD_INPUT: list[tuple[list[str], str]] = [
    (["check", "hydrostatc"], "did you mean 'hydrostatic'"),
    (["check", "hydrostatic", "--set", "numerics.cfll=0.2"], "did you mean 'cfl'"),
    (["check", "hydrostatic", "--set", "numerix.cfl=0.2"], "did you mean 'numerics'"),
    (["check", "hydrostatic", "--set", "numerics.cfl=2"], "(0, 1]"),
    (["check", "hydrostatic", "--set", "numerics.cfl=fast"], "expected a number"),
    (["check", "hydrostatic", "--set", "blocks.3.theta=0.1"], "out of range"),
    (["check", "hydrostatic", "--set", "novalue"], "expected key=value"),
    (["check", "hydrostatic", "--set", "theta_d=0.1"], "unknown parameter"),
    (["check", "hydrostatic", "--threads", "0"], "threads"),
    (["check", "sedimentation", "--set", "thetad=0.1"], "did you mean 'theta_d'"),
    (["check", "sedimentation", "--set", "theta_d=0.7"], "allowed [0, 0.64)"),
    (["check", "sedimentation", "--set", "rows=3"], "rows = 3"),
    (["check", "sedimentation", "--set", "variant=x"], "allowed constant-mass"),
    (["run", "sedimentation", "--set", "theta_d=0.7"], "theta_d"),
    (["run", "hydrostatic", "--set", "effects.drag=gidaspow-paper"], "needs a dust phase"),
    (["check", "{syntax}"], "TOML syntax error"),
    (["check", "{typo}"], "did you mean 'gamma'"),
]


def _argv(argv: list[str], tmp: Path) -> list[str]:
    subs = {"{syntax}": _syntax_error, "{typo}": _unknown_key}
    return [subs[a](tmp) if a in subs else a for a in argv]


@pytest.mark.parametrize(("argv", "expect"), BAD_INPUT,
                         ids=[" ".join(a) for a, _ in BAD_INPUT])
def test_bad_input_exits_2_with_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                         argv: list[str], expect: str) -> None:
    argv = _argv(argv, tmp_path)
    out_dir = tmp_path / "out"
    if argv[0] == "run":
        argv += ["--out", str(out_dir), "--quiet"]
    rc, out, err = run_main(capsys, *argv)
    assert rc == EXIT_BAD_INPUT
    line = assert_one_line_error(err)
    assert expect in line, line
    assert out == ""
    assert not out_dir.exists()  # nothing written for bad input


def test_bad_file_error_names_file_key_and_line(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    path = _unknown_key(tmp_path)
    n = Path(path).read_text().splitlines().index("gama = 7.0") + 1
    rc, _, err = run_main(capsys, "check", path)
    assert rc == EXIT_BAD_INPUT
    assert assert_one_line_error(err).startswith(f"sphval: {path}:{n}: liquid.gama: unknown key")


def _write(tmp: Path, text: str) -> str:
    p = tmp / "scene.toml"
    p.write_text(text)
    return str(p)


TINY = """\
[domain]
lo = [0.0, 0.0]
hi = [0.2, 0.2]
[numerics]
dr = 0.02
t_end = 0.01
[[blocks]]
phase = "liquid"
lo = [0.0, 0.0]
hi = [0.2, 0.1]
"""
SOURCE_WITHOUT_INTERVAL = TINY + """\
[[sources]]
lo = [0.0, 0.15]
hi = [0.2, 0.15]
theta = 0.1
velocity = [0.0, -0.1]
"""


TINY_VISCOUS_DUST = TINY + """\
[liquid]
viscosity = 1e-100
[[blocks]]
phase = "dust"
lo = [0.0, 0.12]
hi = [0.2, 0.16]
theta = 0.5
"""


def test_tiny_viscosity_is_checked_without_a_settling_warning(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """viscosity = 1e-100 is inside the schema range; the settling reference has no solution
    there (brentq used to raise RuntimeError out of check_report): check works, no warning
    about the resolution criterion."""
    rc, out, err = run_main(capsys, "check", _write(tmp_path, TINY_VISCOUS_DUST),
                            "--threads", "1")
    assert rc == 0 and err == "" and "effects" in out


@pytest.mark.parametrize(("argv", "expect"), [
    (["check", "hydrostatic", "--set", "numerics.cfl.x=1"], "not a table"),
    (["check", "hydrostatic", "--set", "scene.name.x=1"], "not a table"),
    (["check", "hydrostatic", "--set", "effects.theta=[[1]]"], "effects.theta"),
    (["check", "{source}"], "sources.0.interval"),
    (["check", "{scene-not-table}"], "scene: expected a table"),
    (["check", "{boundaries-not-table}"], "boundaries: expected a table"),
    (["check", "sedimentation", "--set", "rows=inf"], "parameters.rows"),
    (["check", "sedimentation", "--set", "rows=nan"], "parameters.rows"),
], ids=["set-through-float", "set-through-str", "theta-nested-list",
        "source-without-interval", "scene-not-a-table", "boundaries-not-a-table", "rows-inf",
        "rows-nan"])
def test_bad_input_that_used_to_crash(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                      argv: list[str], expect: str) -> None:
    """Bad input that used to end in a traceback (TypeError, AttributeError,
    OverflowError, RuntimeError; exit 1 from the real command) gives exit 2 and one line."""
    subs = {"{source}": SOURCE_WITHOUT_INTERVAL, "{scene-not-table}": 'scene = "x"\n' + TINY,
            "{boundaries-not-table}": "boundaries = 1\n" + TINY,
            "{viscous-dust}": TINY_VISCOUS_DUST}
    argv = [_write(tmp_path, subs[a]) if a in subs else a for a in argv]
    rc, out, err = run_main(capsys, *argv, "--threads", "1")
    assert rc == EXIT_BAD_INPUT and out == ""
    assert expect in assert_one_line_error(err)


def test_check_sedimentation_without_dust(capsys: pytest.CaptureFixture[str]) -> None:
    """theta_d = 0 is an allowed parameter (it used to be rejected: the generated scene set
    drag explicitly without a dust block)."""
    rc, out, err = run_main(capsys, "check", "sedimentation", "--set", "theta_d=0",
                            "--threads", "1")
    assert rc == EXIT_OK, err
    assert _field(out, "particles").startswith("liquid 100, dust 0")
    assert _field(out, "effects") == ("gravity, pressure, artificial-viscosity, "
                                      "laminar-viscosity")  # no-slip walls


# ----------------------------------------------------------------------------- real process
def test_exit_codes_of_the_real_command(tmp_path: Path) -> None:
    assert SPHVAL.is_file(), f"console script not installed at {SPHVAL}"
    env = {**os.environ, "SPHVAL_THREADS": "1"}

    def sphval(*argv: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([str(SPHVAL), *argv], capture_output=True, text=True,
                              env=env, cwd=tmp_path, timeout=120, check=False)

    ok = sphval("cases")
    assert ok.returncode == 0, ok.stderr
    assert sorted(line.split()[0] for line in ok.stdout.splitlines()) == sorted(
        [*BUILTINS, *SCENES_3D, *HARD_CASES])

    bad = sphval("check", "sedimentation", "--set", "theta_d=0.7")
    assert bad.returncode == 2 and bad.stdout == ""
    assert "theta_d = 0.7" in assert_one_line_error(bad.stderr)

    unstable = sphval("run", *UNSTABLE, "--out", str(tmp_path / "u"), "--quiet")
    assert unstable.returncode == 1, unstable.stderr
    assert "unstable at step" in assert_one_line_error(unstable.stderr)
    summary: dict[str, Any] = json.loads((tmp_path / "u" / "summary.json").read_text())
    assert summary["status"] == "unstable" and summary["threads"] == 1


def test_report_of_a_folder_that_is_no_study_is_bad_input(tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]
                                                         ) -> None:
    rc, out, err = run_main(capsys, "report", str(tmp_path / "nothing"), "--out",
                            str(tmp_path / "r"))
    assert rc == EXIT_BAD_INPUT and out == ""
    assert "not a study folder" in assert_one_line_error(err)
    assert not (tmp_path / "r" / "index.html").exists()


def test_hard_rejects_an_unknown_case(capsys: pytest.CaptureFixture[str]) -> None:
    rc, _, err = run_main(capsys, "hard", "hard-nonexistent")
    assert rc == EXIT_BAD_INPUT
    assert "hard-stiff-drag" in assert_one_line_error(err)


def test_hard_runs_one_case_and_prints_its_outcome(capsys: pytest.CaptureFixture[str]
                                                   ) -> None:
    # the reduced hard-dam-break-dust (a few seconds); its criterion is in tests/test_hard_cases
    rc, out, _ = run_main(capsys, "hard", "hard-dam-break-dust")
    assert out.startswith("hard-dam-break-dust [reduced] PASS") and rc == EXIT_OK, out
