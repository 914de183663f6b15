"""The report renders any sweep folder (issue 17 item 9): the parts it can fill, and for
each part it cannot, one line naming the runs it would need.  Two small non-default
sweeps: sedimentation over the grain diameter, and a folder holding only a dam break."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from sphval.cli import main
from sphval.report import make_report
from sphval.studies.sweep import grid_runs, run_sweep

TINY = {"rows": 20, "t_end": 0.3, "output_interval": 0.01}


@pytest.fixture(scope="module")
def grain_sweep(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two short sedimentation runs at non-default grain diameters."""
    out = tmp_path_factory.mktemp("grain-sweep")
    specs = [{"case": "sedimentation", "params": {**TINY, **s["params"]}}
             for s in grid_runs("sedimentation", {"grain_diameter": [0.2e-3, 0.3e-3]})]
    df = run_sweep(specs, out, workers=1, progress=False)
    assert (df["status"] == "ok").all(), df[["id", "status", "reason"]]
    return out


@pytest.fixture(scope="module")
def dam_break_only(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One short dam break (to T = 2.6, past the first measured points with Z >= 1.5)."""
    out = tmp_path_factory.mktemp("dam-break-only")
    df = run_sweep([{"case": "dam-break", "params": {"numerics.t_end": 0.2}}], out,
                   workers=1, progress=False)
    assert (df["status"] == "ok").all(), df[["id", "status", "reason"]]
    return out


def _sections(page: str) -> dict[str, str]:
    """Section body by id."""
    return dict(re.findall(r'<section id="([^"]+)"[^>]*>(.*?)</section>', page, re.S))


def _images_exist(page: str, folder: Path) -> list[str]:
    srcs = re.findall(r'<img src="([^"]+)"', page)
    assert srcs, "no figure at all"
    return [s for s in srcs if not (folder / s).is_file()]


def test_grain_diameter_sweep_renders(grain_sweep: Path, tmp_path: Path) -> None:
    page = make_report(grain_sweep, tmp_path).read_text()
    parts = _sections(page)
    # parts 1-5 need the default matrix: one line each, naming the runs
    for key in ("part-1", "part-2", "part-3", "part-4", "part-5"):
        assert "Not in this folder" in parts[key], key
    assert "sedimentation variant=closed-box" in parts["part-1"]
    assert "sedimentation variant=constant-mass sound_speed=128" in parts["part-2"]
    # the runs it holds are shown: the other-sedimentation part, both runs by parameter
    other = parts["part-5b"]
    assert "grain_diameter=0.0002" in other and "grain_diameter=0.0003" in other
    assert "Not in this folder" in parts["part-6a"] and "hydrostatic" in parts["part-6a"]
    assert "Not in this folder" in parts["part-6b"]
    assert "Not in this folder" in parts["part-7"]
    assert _images_exist(page, tmp_path) == []
    assert 'id="summary"' in page and 'id="contents"' in page


def test_dam_break_only_folder_renders(dam_break_only: Path, tmp_path: Path) -> None:
    page = make_report(dam_break_only, tmp_path).read_text()
    parts = _sections(page)
    assert "Not in this folder" not in parts["part-6b"]
    assert "dam_break.png" in parts["part-6b"]
    for key in ("part-1", "part-2", "part-3", "part-4", "part-5", "part-6a", "part-7"):
        assert "Not in this folder" in parts[key], key
    assert "part-5b" not in parts  # no sedimentation run at all
    # the summary has the dam-break line, linked to its part
    summary = parts["summary"]
    assert 'href="#part-6b"' in summary and "dam-break front" in summary
    assert _images_exist(page, tmp_path) == []


def test_cli_report_of_a_sweep(dam_break_only: Path, tmp_path: Path,
                               capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["report", str(dam_break_only), "--out", str(tmp_path / "r")]) == 0
    assert "report written" in capsys.readouterr().out
    assert (tmp_path / "r" / "index.html").is_file()


@pytest.fixture(scope="module")
def pair_2d_3d(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The constant-mass variant, short, in 2D and in 3D (issue 18)."""
    out = tmp_path_factory.mktemp("pair-2d-3d")
    specs = [{"case": "sedimentation", "params": {**TINY, "dim": d}} for d in (2, 3)]
    df = run_sweep(specs, out, workers=1, progress=False)
    assert (df["status"] == "ok").all(), df[["id", "status", "reason"]]
    return out


def test_3d_part_shows_each_dimension_beside_the_other(pair_2d_3d: Path,
                                                       tmp_path: Path) -> None:
    """Part 5c: the 3D run's row carries its own error and the 2D run's (the numbers of
    each run's metrics, formatted here independently of the part), both costs, and a
    summary line gated at 1 %; the 3D run is not listed again in part 5b."""
    from sphval.report.runs import Loaded

    page = make_report(pair_2d_3d, tmp_path).read_text()
    parts = _sections(page)
    p5c = parts["part-5c"]
    assert "variants_3d.png" in p5c
    assert "Not in this folder: variable-mass, closed-box, theta-summation in 3D" in p5c
    runs = {Loaded(d).scene["parameters"]["dim"]: Loaded(d)
            for d in (pair_2d_3d / "runs").iterdir()}
    for d in (2, 3):
        assert f"{100 * runs[d].metrics['rel_error']:+.2f} %" in p5c, d
    assert "µs/particle-step 3D" in p5c and "3D/2D cost" in p5c
    assert "settling velocity in 3D, constant-mass" in parts["summary"]
    assert "|rel. error| &lt; 1%" in parts["summary"]
    assert "part-5b" not in parts  # both runs shown by parts 1 and 5c
    assert _images_exist(page, tmp_path) == []


@pytest.fixture(scope="module")
def liquid_3d(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The 3D liquid scenes, short and coarse, and the 2D dam break at the slab's spacing."""
    out = tmp_path_factory.mktemp("liquid-3d")
    a10 = {"numerics.dr": 0.005715}
    specs = [{"case": "hydrostatic-3d", "params": {"numerics.t_end": 0.2}},
             {"case": "dam-break-3d", "params": a10}, {"case": "dam-break", "params": a10}]
    df = run_sweep(specs, out, workers=1, progress=False)
    assert (df["status"] == "ok").all(), df[["id", "status", "reason"]]
    return out


def test_3d_liquid_part_shows_the_tank_and_the_slab_beside_2d(liquid_3d: Path,
                                                              tmp_path: Path) -> None:
    """Part 6c: the tank's profile error (the run's metric, formatted here), the dam-break
    table with the 2D and the 3D row at the same spacing, both figures, and the two
    summary lines; part 6a stays for the 2D tank (not in this folder)."""
    from sphval.report.runs import Loaded

    page = make_report(liquid_3d, tmp_path).read_text()
    parts = _sections(page)
    p6c = parts["part-6c"]
    runs = {d.name.split("_")[0]: Loaded(d) for d in (liquid_3d / "runs").iterdir()}
    prof = runs["hydrostatic-3d"].metrics["profile_rel_error_max"]
    assert f"within {100 * prof:.2f} % of the exact Tait profile" in p6c
    assert "2D, dr = a/10" in p6c and "3D, dr = a/10" in p6c
    assert "hydrostatic_3d.png" in p6c and "dam_break_3d.png" in p6c
    summary = parts["summary"]
    assert "hydrostatic tank in 3D" in summary and "dam-break front in 3D" in summary
    assert "Not in this folder" in parts["part-6a"]
    assert _images_exist(page, tmp_path) == []


#: θ_D of the 2D curtain at L/h = 16 (13 particles a row) carrying 148 g/s per metre of
#: depth: 0.148 · 0.1 / (2650 · 13 · (1/32)²)
MATCHED_2D_16 = 0.148 * 0.1 / (2650.0 * 13 / 32**2)


@pytest.fixture(scope="module")
def curtain_3d(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A short coarse 3D sheet at the measured flux and the 2D curtain at the matched flux
    per metre at the same resolution (L/h = 16, 0.4 s: the front has not reached the flux
    plane 0.1 m down)."""
    out = tmp_path_factory.mktemp("curtain-3d")
    short = {"l_over_h": 16, "n_row": 13, "t_end": 0.4, "snapshots": [0.4]}
    specs = [{"case": "curtain", "params": {**short, "dim": 3}},
             {"case": "curtain", "params": {**short, "theta_d": MATCHED_2D_16}}]
    df = run_sweep(specs, out, workers=1, progress=False)
    assert (df["status"] == "ok").all(), df[["id", "status", "reason"]]
    return out


def test_3d_curtain_part_shows_the_sheet_beside_the_2d_curtain(curtain_3d: Path,
                                                              tmp_path: Path) -> None:
    """Part 7b: both runs' rows (3D first) with their injected fluxes, the stirring sentence
    with both rms figures (the runs' time series, averaged here), the two figures; the
    flux through the plane was not measured in 0.4 s, so the table says n/a and the
    summary line fails rather than passing on no number; part 7 (the L/h = 64 2D runs)
    names the runs it needs."""
    from sphval.report.runs import Loaded

    page = make_report(curtain_3d, tmp_path).read_text()
    parts = _sections(page)
    p7b = parts["part-7b"]
    runs = {Loaded(d).scene["parameters"]["dim"]: Loaded(d)
            for d in (curtain_3d / "runs").iterdir()}
    theta3 = runs[3].scene["parameters"]["theta_d"]
    tab = p7b[p7b.index("<table"):]
    assert tab.index(f"3D, θ_D = {theta3:.4g}, L/h = 16") < tab.index(
        f"2D, θ_D = {MATCHED_2D_16:.4g}, L/h = 16")
    assert "0.148 kg/s" in p7b and "0.148 kg/(m s)" in p7b
    for d in (3, 2):
        ts = runs[d].timeseries
        assert f"{ts.liquid_urms_grid.iloc[len(ts) // 2:].mean():.4f} m/s" in p7b, d
    assert "curtain_3d_timeseries.png" in p7b and "curtain_3d_side_view.png" in p7b
    assert "n/a" in p7b
    line = re.search(r"<tr[^>]*>(?:(?!</tr>).)*3D curtain(?:(?!</tr>).)*</tr>",
                     parts["summary"], re.S)
    assert line is not None and "FAIL" in line.group(0)
    assert "Not in this folder" in parts["part-7"]
    assert _images_exist(page, tmp_path) == []
