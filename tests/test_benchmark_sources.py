"""Guard: the stand-alone C benchmarks of benchmarks/ (their build lines are in their
headers) still compile warning-free as C99; the neighbour-list benchmark and the late-curtain
script (curtain_late.py) refuse a bad argument with one line and exit status 2 instead of
running on it."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SOURCES = sorted((ROOT / "benchmarks").glob("*.c"))

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")


def _build(src: Path, out: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        ["gcc", "-std=c99", "-O1", "-fopenmp", "-Wall", "-Wextra", "-pedantic", "-Werror",
         str(src), "-o", str(out), "-lm"],
        capture_output=True, text=True, check=False)


def test_there_are_benchmark_sources() -> None:
    assert {p.name for p in SOURCES} >= {"inactive_region.c", "neighbour_list.c"}


@pytest.mark.parametrize("src", SOURCES, ids=[p.name for p in SOURCES])
def test_benchmark_source_compiles_clean(src: Path, tmp_path: Path) -> None:
    r = _build(src, tmp_path / src.stem)
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("arg", ["0", "1.5", "abc", "-0.1"])
def test_neighbour_list_refuses_bad_displacement(arg: str, tmp_path: Path) -> None:
    exe = tmp_path / "neighbour_list"
    assert _build(ROOT / "benchmarks" / "neighbour_list.c", exe).returncode == 0
    r = subprocess.run([str(exe), arg], capture_output=True, text=True, check=False,
                       timeout=60)
    assert r.returncode == 2
    assert r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "must be in (0, 1)" in lines[0] and arg in lines[0]


@pytest.mark.parametrize("arg", ["--threads=0", "--windows=-1", "--steps=0"])
def test_curtain_late_refuses_bad_counts(arg: str, tmp_path: Path) -> None:
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "curtain_late.py"), arg],
                       capture_output=True, text=True, check=False, timeout=120, cwd=tmp_path)
    assert r.returncode == 2
    assert r.stdout == ""
    lines = r.stderr.strip().splitlines()
    option, value = arg.split("=")
    assert len(lines) == 1 and f"{option} {value}" in lines[0] and ">= 1" in lines[0]
    assert not (tmp_path / "reports").exists()  # nothing was run or written
