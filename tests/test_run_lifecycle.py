"""The run folder's lifecycle (issue 16 item 5, issue 17 item 8): a run marks its folder
RUNNING, streams its time series, writes every file atomically with summary.json last, and
only then is the folder complete; a killed run (SIGKILL) leaves an incomplete folder with
the series up to its last sample, which the report and sweeps skip and list; Ctrl-C
(SIGINT) writes what the run has with status "interrupted" and exits 130; a used folder is
refused unless --overwrite, which removes the earlier run's files; an --out that is a file
is refused before simulating; threads follow --threads > SPHVAL_THREADS > OMP_NUM_THREADS.

Every run here is the sedimentation case at 10 rows (22 particles, about 150 steps/s of
simulated time on one thread), so the subprocess tests take seconds.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from sphval.cli import main
from sphval.output import MARKER, PARTIAL_SERIES, OutputError, is_complete
from sphval.report.runs import Loaded
from sphval.studies.sweep import incomplete_runs, run_id, run_sweep

SMALL = ["run", "sedimentation", "--set", "rows=10"]
SHORT = [*SMALL, "--set", "t_end=0.05"]


def _spawn(args: list[str], env: dict[str, str] | None = None) -> subprocess.Popen[str]:
    e = {**os.environ, **(env or {})}
    return subprocess.Popen([sys.executable, "-m", "sphval", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=e)


def _wait_rows(proc: subprocess.Popen[str], path: Path, rows: int, timeout: float = 90.0
               ) -> None:
    """Wait until the streamed series ``path`` has at least ``rows`` data rows; fails if
    the process ends first (before streaming, a run wrote its series only at the end)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if proc.poll() is not None:
            _, err = proc.communicate()
            pytest.fail(f"the run ended (rc {proc.returncode}) before {path.name} had "
                        f"{rows} rows: {err[-500:]}")
        if path.exists() and len(path.read_text().splitlines()) > rows:
            return
        time.sleep(0.05)
    proc.kill()
    pytest.fail(f"{path} did not reach {rows} rows in {timeout} s")


@pytest.fixture(scope="module")
def killed_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A `sphval run` killed with SIGKILL once its series has 20 samples (t_end = 5 s:
    it is far from done)."""
    out = tmp_path_factory.mktemp("killed") / "run"
    proc = _spawn([*SMALL, "--out", str(out), "--quiet", "--threads", "1"])
    _wait_rows(proc, out / PARTIAL_SERIES, 20)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    return out


def test_sigkilled_run_leaves_an_incomplete_folder_with_its_series(killed_run: Path) -> None:
    assert (killed_run / MARKER).is_file()
    marker = json.loads((killed_run / MARKER).read_text())
    assert {"pid", "started_utc", "command"} <= set(marker)
    assert "sphval run sedimentation" in marker["command"]
    assert not (killed_run / "summary.json").exists()
    assert not is_complete(killed_run)
    ts = pd.read_csv(killed_run / PARTIAL_SERIES)
    assert len(ts) >= 20
    assert ts["t"].is_monotonic_increasing and ts["t"].iloc[0] == 0.0
    assert ts["v_dust"].notna().all() and (ts["v_dust"].iloc[1:] < 0).all()  # settling


def test_report_and_sweep_skip_an_incomplete_run_and_list_it(killed_run: Path,
                                                             tmp_path: Path) -> None:
    """A sweep folder whose second run was killed: the report renders the first, lists
    the second as incomplete (page and stderr), and the sweep's listing names it."""
    specs = [{"case": "sedimentation", "params": {"rows": 10, "t_end": 0.05}},
             {"case": "sedimentation", "params": {"rows": 10, "t_end": 0.06}}]
    sweep = tmp_path / "sweep"
    df = run_sweep(specs, sweep, workers=1, progress=False)
    assert list(df["status"]) == ["ok", "ok"]
    assert incomplete_runs(sweep) == {}
    victim = sweep / "runs" / run_id(specs[1])
    for p in victim.iterdir():
        p.unlink()
    for p in killed_run.iterdir():
        (victim / p.name).write_bytes(p.read_bytes())
    skipped = incomplete_runs(sweep)
    assert list(skipped) == [victim.name] and "marked running" in skipped[victim.name]
    with pytest.raises(OutputError, match="not a complete run folder"):
        Loaded(victim)
    results = pd.read_csv(sweep / "results.csv")
    assert results["steps"].dtype.kind == "i"  # counts are integers in results.csv
    proc = subprocess.run([sys.executable, "-m", "sphval", "report", str(sweep), "--out",
                           str(tmp_path / "report")], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert f"skipped incomplete run folder {victim.name}" in proc.stderr
    page = (tmp_path / "report" / "index.html").read_text()
    listing = page[page.index('id="incomplete"'):]
    assert victim.name in listing


def test_used_folder_is_refused_and_overwrite_removes_the_stale_files(tmp_path: Path,
                                                                      capsys) -> None:
    out = tmp_path / "run"
    out.mkdir()
    stale = ["last_good.h5", "liquid_0000_t0.5000.vtp", "checkpoint.h5", "summary.json"]
    for name in stale:
        (out / name).write_text("from an earlier run")
    (out / "notes.txt").write_text("the user's")
    assert main([*SHORT, "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not empty" in err[0] and "--overwrite" in err[0]
    assert (out / "last_good.h5").read_text() == "from an earlier run"  # untouched
    assert main([*SHORT, "--out", str(out), "--quiet", "--overwrite"]) == 0
    left = sorted(p.name for p in out.iterdir())
    assert left == ["notes.txt", "profiles.csv", "profiles.units.json", "summary.json",
                    "timeseries.csv", "timeseries.units.json"]
    assert json.loads((out / "summary.json").read_text())["status"] == "ok"
    assert is_complete(out)


def test_out_that_is_a_file_is_refused_before_simulating(tmp_path: Path, capsys) -> None:
    target = tmp_path / "a-file"
    target.write_text("keep me")
    t0 = time.perf_counter()
    assert main([*SMALL, "--out", str(target), "--quiet"]) == 2  # t_end = 5 s: not run
    assert time.perf_counter() - t0 < 3.0  # measured 0.1 s; the 5 s run takes ~6 s
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is a file" in err[0], err
    assert target.read_text() == "keep me"


def test_guard_restart_may_continue_into_its_own_folder(tmp_path: Path) -> None:
    """Guard of the lifecycle's one exception: --restart reuses the folder of the
    checkpoint it reads (it is not refused as non-empty; the checkpoint is replaced by the
    continued run's)."""
    out = tmp_path / "run"
    assert main([*SHORT, "--out", str(out), "--quiet", "--checkpoint-interval", "0.02"]) == 0
    assert main([*SMALL, "--set", "t_end=0.08", "--out", str(out), "--quiet",
                 "--restart", str(out / "checkpoint.h5")]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "ok" and s["t_reached"] >= 0.08
    assert is_complete(out)


def test_sigint_writes_what_the_run_has_and_exits_130(tmp_path: Path, capsys) -> None:
    """Ctrl-C 4.5 s into a 600 s run (20 s of the 10-row column finished in under 4.5 s
    of wall time on a fast day, and the run exited 0 before the signal): one line, no
    traceback, exit 130; the series so far and summary.json (status interrupted, passed
    false) are written, the folder complete.  stderr is a pipe, so the run prints plain
    progress lines every 3 s.  While it runs, another run into its folder is refused even
    with --overwrite."""
    out = tmp_path / "run"
    proc = _spawn([*SMALL, "--set", "t_end=600", "--out", str(out), "--threads", "1"])
    _wait_rows(proc, out / PARTIAL_SERIES, 2)
    t0 = time.monotonic()
    assert main([*SHORT, "--out", str(out), "--overwrite", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"pid {proc.pid} is writing" in err[0], err
    assert (out / MARKER).exists() and (out / PARTIAL_SERIES).exists()  # untouched
    time.sleep(max(0.0, 4.5 - (time.monotonic() - t0)))
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    assert len([ln for ln in stderr.splitlines() if "interrupted at t =" in ln]) == 1
    assert re.search(r"^t = [0-9.e+-]+/600 s, \d+ steps, [0-9.e+-]+ particle-steps/s$",
                     stderr, re.M), stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "interrupted" and s["passed"] is False
    assert 0 < s["t_reached"] < 600
    ts = pd.read_csv(out / "timeseries.csv")
    assert len(ts) >= 10 and ts["t"].iloc[-1] <= s["t_reached"]
    assert is_complete(out) and not (out / PARTIAL_SERIES).exists()


def test_guard_quiet_prints_no_progress_lines(tmp_path: Path) -> None:
    """Guard (before there were no lines off a terminal at all): --quiet keeps stderr free
    of the progress lines test_sigint_... sees without it."""
    proc = _spawn([*SMALL, "--set", "t_end=4", "--out", str(tmp_path / "run"), "--quiet",
                   "--threads", "1"])
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 0, stderr
    assert "particle-steps/s" not in stderr  # the 4 s run loops ~4 s: lines would show


def test_omp_num_threads_sets_the_thread_count(tmp_path: Path) -> None:
    """OMP_NUM_THREADS=1 gives 1 thread (before: ignored, all cores); SPHVAL_THREADS wins
    over it, --threads over both."""
    if len(os.sched_getaffinity(0)) < 2:
        pytest.skip("one usable core: the default is 1 thread anyway")
    env = {k: v for k, v in os.environ.items() if k not in ("SPHVAL_THREADS",
                                                             "OMP_NUM_THREADS")}
    cases = [({"OMP_NUM_THREADS": "1"}, [], 1),
             ({"OMP_NUM_THREADS": "1", "SPHVAL_THREADS": "2"}, [], 2),
             ({"OMP_NUM_THREADS": "1", "SPHVAL_THREADS": "1"}, ["--threads", "2"], 2)]
    for k, (extra, args, want) in enumerate(cases):
        out = tmp_path / f"run{k}"
        proc = subprocess.run([sys.executable, "-m", "sphval", *SHORT, "--out",
                               str(out), "--quiet", *args], env={**env, **extra},
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr
        assert json.loads((out / "summary.json").read_text())["threads"] == want, extra


@pytest.mark.parametrize("var, value", [("OMP_NUM_THREADS", "two"),
                                        ("SPHVAL_THREADS", "0")])
def test_bad_thread_variable_is_one_line_exit_2(tmp_path: Path, monkeypatch, capsys,
                                                var: str, value: str) -> None:
    monkeypatch.delenv("SPHVAL_THREADS", raising=False)
    monkeypatch.setenv(var, value)
    assert main([*SHORT, "--out", str(tmp_path / "run"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and var in err[0] and "whole number >= 1" in err[0], err
    assert not (tmp_path / "run").exists()  # refused before the folder is touched


def test_interrupted_run_leaves_a_checkpoint_that_restarts_bitwise(tmp_path: Path) -> None:
    """A run stopped between two events (the SIGINT flag) writes a checkpoint; the run
    continued from it ends in the state of a run that never stopped, bit for bit."""
    from sphval.api import prepare, run
    from sphval.checkpoint import read_checkpoint

    scene = prepare("sedimentation", {"rows": 10, "t_end": 0.1})
    straight = run(scene, threads=1, keep_final=True)
    polls = [0]

    def stop() -> bool:
        polls[0] += 1
        return polls[0] > 15

    ck = tmp_path / "checkpoint.h5"
    cut = run(scene, threads=1, raise_unstable=False, checkpoint=(10.0, ck), stop=stop)
    assert cut.summary["status"] == "interrupted" and cut.summary["passed"] is False
    assert 0.0 < cut.summary["t_reached"] < 0.05
    cont = run(scene, threads=1, restore=read_checkpoint(ck), keep_final=True)
    assert cont.summary["steps"] == straight.summary["steps"] > cut.summary["steps"]
    a, b = straight.timeseries, cont.timeseries
    assert list(a.columns) == list(b.columns)
    assert a.to_numpy().tobytes() == b.to_numpy().tobytes()
    assert straight.final is not None and cont.final is not None
    assert straight.final[0] == cont.final[0]
    for phase, fields in straight.final[1].items():
        for name, arr in fields.items():
            assert arr.tobytes() == cont.final[1][phase][name].tobytes(), (phase, name)
