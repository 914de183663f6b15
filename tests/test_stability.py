"""Stability map of the drag integration (sphval.studies.stability; docs/model.md §6.5, §6.6, §7.1,
§10 item 1) against the stored map in reference_data/stability/.

A cell that is stable in the reference must stay stable and its error must not get
materially worse: the DUSTYBOX map is recomputed in full (about 5 s), the sedimentation map
at its stable boundary (the largest stable dt/t_rel of each integration at the smallest and
largest θ_D).  Expected values of the unit tests come from closed forms written here (the
exact exponential, the amplification factor of the explicit midpoint scheme), never from
the code under test.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sphval.cli import main
from sphval.core import Simulation
from sphval.studies import stability as st

REF, META = st.load_reference() if st.reference_available() else (None, None)
needs_reference = pytest.mark.skipif(REF is None, reason="reference_data/stability/ missing "
                                     "(sphval stability --update-reference)")


# --------------------------------------------------------------------------------------
# classification
# --------------------------------------------------------------------------------------


def test_nan_slip_is_unstable():
    status, error, reason = st.classify_dustybox([0.5, math.nan, math.nan], [0.4, 0.2, 0.1],
                                                 1.0)
    assert status == "unstable" and math.isnan(error) and "non-finite" in reason


def test_fault_is_unstable():
    status, _, reason = st.classify_dustybox([0.5], [0.4], 1.0, fault="rho out of range")
    assert status == "unstable" and "rho out of range" in reason


def test_growing_slip_is_unstable():
    # explicit overshoot: the slip flips sign and grows (docs/model.md §10 item 1)
    status, _, reason = st.classify_dustybox([-0.8, 1.1, -1.5], [0.1, 0.01, 0.001], 1.0)
    assert status == "unstable" and "grew" in reason


def test_decaying_slip_is_stable_with_the_largest_error():
    # du_n = 0.5^n against exp(-n): the error is max_n |0.5^n - e^-n| = 0.5 - e^-1
    n = np.arange(1, 6)
    status, error, _ = st.classify_dustybox(0.5**n, np.exp(-n), 1.0)
    assert status == "stable"
    assert error == pytest.approx(0.5 - math.exp(-1.0), rel=1e-12)


def test_sedimentation_classification():
    t = np.linspace(0.0, 1.0, 201)
    v_ref = -0.03
    settled = v_ref * (1 - np.exp(-t / 0.01)) * (1 + 0.01 * np.sin(40 * t))
    assert st.classify_sedimentation(t, settled, v_ref, 0.004)[:2] == ("stable", 0.004)
    assert st.classify_sedimentation(t, settled, v_ref, -0.004)[1] == 0.004
    growing = v_ref * (1 + 0.5 * np.exp(8 * t) * np.sin(200 * t) / math.exp(8))
    assert st.classify_sedimentation(t, growing, v_ref, 0.01)[0] == "unstable"
    bad = settled.copy()
    bad[-1] = math.nan
    assert st.classify_sedimentation(t, bad, v_ref, 0.01)[0] == "unstable"
    assert st.classify_sedimentation(t, settled, v_ref, 0.0, fault="dust vy not finite")[0] \
        == "unstable"


# --------------------------------------------------------------------------------------
# single cells against closed forms
# --------------------------------------------------------------------------------------


def test_explicit_dustybox_at_dt_equal_t_rel_has_the_midpoint_error():
    """Explicit midpoint on d du/dt = -du/t_rel at dt = t_rel: amplification
    1 - z + z^2/2 = 0.5 per step, so the largest error to exp(-t/t_rel) is 0.5 - e^-1
    = 13.2 % (after the first step).  Measured (2026-12-18): 4.4e-8 from it (the lattice
    error of the drag sum, tests/test_kernels.py, cancels in the box's uniform state);
    gate 1.5e-7 (was 2e-3)."""
    row = st.run_cell(st.Cell("dustybox", "explicit", 1.0, 0.1))
    assert row["status"] == "stable"
    assert row["error"] == pytest.approx(0.5 - math.exp(-1.0), abs=1.5e-7)
    assert row["dt_over_trel_min"] == pytest.approx(1.0, rel=1e-6)  # dt was forced


def test_implicit_dustybox_is_close_at_dt_over_t_rel_1000():
    """Semi-implicit drag at dt = 1000 t_rel: measured error 2.96e-4 (2026-12-18), gate
    7.5e-4 (was 1e-2, the 1 % of docs/model.md §6.6)."""
    row = st.run_cell(st.Cell("dustybox", "implicit", 1000.0, 0.3))
    assert row["status"] == "stable" and row["error"] < 7.5e-4
    assert row["dt_over_trel_min"] == pytest.approx(1000.0, rel=1e-6)


def test_explicit_drag_at_dt_over_t_rel_10_is_unstable():
    """Explicit midpoint drag at dt = 10 t_rel: amplification 1 - 10 + 50 = 41 per step.
    Needs a core that lets the explicit drag limit be lifted (C_drag > 1)."""
    if st.max_c_drag() < 10.0:
        row = st.run_cell(st.Cell("dustybox", "explicit", 10.0, 0.1))
        assert row["status"] == "not-forced" and "C_drag" in row["reason"]
        pytest.skip("the core accepts C_drag <= 1 only: explicit dt cannot be forced above "
                    "t_rel (the cell is reported not-forced, as asserted)")
    row = st.run_cell(st.Cell("dustybox", "explicit", 10.0, 0.1))
    assert row["status"] == "unstable", row


def test_cells_are_deterministic():
    a = st.run_cell(st.Cell("dustybox", "implicit", 3.0, 0.03))
    b = st.run_cell(st.Cell("dustybox", "implicit", 3.0, 0.03))
    assert a["error"] == b["error"] and a["status"] == b["status"]


# --------------------------------------------------------------------------------------
# the stored map
# --------------------------------------------------------------------------------------


def _dustybox_now() -> pd.DataFrame:
    grid = st.Grid(ratios=st.DEFAULT_GRID.ratios, theta=st.DEFAULT_GRID.theta,
                   cases=("dustybox",))
    return st.stability_map(grid, workers=1)


@pytest.fixture(scope="module")
def dustybox_now() -> pd.DataFrame:
    return _dustybox_now()


@needs_reference
def test_reference_describes_itself():
    assert META["grid"] == st.DEFAULT_GRID.as_dict()
    assert {"commit", "date", "command", "c_drag_max", "classification"} <= set(META)
    assert set(REF["status"]) <= set(st.STATUSES)
    assert len(REF) == len(st.DEFAULT_GRID.cells())


@needs_reference
def test_dustybox_stable_region_has_not_shrunk(dustybox_now):
    problems = st.compare(dustybox_now, REF)
    assert not problems, ("the DUSTYBOX stability map lost cells against reference_data/"
                          "stability/ (if deliberate: sphval stability --update-reference):\n"
                          + "\n".join(problems))


@needs_reference
def test_sedimentation_stable_boundary_has_not_shrunk():
    ref = REF[(REF["case"] == "sedimentation") & (REF["status"] == "stable")]
    thetas = sorted(ref["theta_d"].unique())
    rows = []
    for integ in st.INTEGRATIONS:
        for theta in (thetas[0], thetas[-1]):
            sel = ref[(ref["integration"] == integ) & (ref["theta_d"] == theta)]
            if len(sel):
                edge = float(sel["dt_over_trel"].max())
                rows.append(st.run_cell(st.Cell("sedimentation", integ, edge, theta),
                                        st.DEFAULT_GRID))
    assert len(rows) == 4
    problems = st.compare(st.to_frame(rows), REF)
    assert not problems, ("the sedimentation stability boundary moved against "
                          "reference_data/stability/ (if deliberate: sphval stability "
                          "--update-reference):\n" + "\n".join(problems))


@needs_reference
def test_a_shrinking_map_fails_the_comparison(dustybox_now, monkeypatch):
    """The comparison can fail: (a) a regression that makes one run produce NaN is
    reported as a lost stable cell; (b) an error that grew is reported too."""
    original = Simulation.get

    def broken(self, phase, name):  # a simulated core regression: dust velocities NaN
        out = original(self, phase, name)
        return out * math.nan if (phase, name) == ("dust", "vx") else out

    monkeypatch.setattr(Simulation, "get", broken)
    row = st.run_cell(st.Cell("dustybox", "implicit", 10.0, 0.1))
    monkeypatch.undo()
    assert row["status"] == "unstable"
    problems = st.compare(st.to_frame([row]), REF)
    assert len(problems) == 1 and "stable in the reference, now unstable" in problems[0]
    worse = dustybox_now.copy()
    k = worse.index[(worse["status"] == "stable")][0]
    worse.loc[k, "error"] = 2.0 * worse.loc[k, "error"] + 0.01
    problems = st.compare(worse, REF)
    assert len(problems) == 1 and "error" in problems[0]


def test_summary_ranges():
    df = st.to_frame([
        {"case": "dustybox", "integration": "explicit", "dt_over_trel": r, "theta_d": 0.1,
         "status": s, "error": e, "reason": "", "wall_s": 0.0, "dt_over_trel_min": r,
         "steps": 20, "param": 1.0, "ref_scale": 0.1}
        for r, s, e in ((0.1, "stable", 0.001), (1.0, "stable", 0.1), (10.0, "unstable", 1.0),
                        (100.0, "not-forced", math.nan))])
    s = st.summarise(df)
    row = s[s["theta_d"] == "all"].iloc[0]
    assert (row["within_tol"], row["stable"], row["unstable"], row["not_forced"]) == (
        "0.1", "0.1–1", "10", "100")


# --------------------------------------------------------------------------------------
# command line
# --------------------------------------------------------------------------------------

TINY = st.Grid(ratios=(0.1, 10.0), theta={"dustybox": (0.1,), "sedimentation": (0.02,)},
               cases=("dustybox",))


def test_cli_writes_csv_png_and_metadata(tmp_path: Path, monkeypatch, capsys):
    monkeypatch.setattr(st, "QUICK_GRID", TINY)
    assert main(["stability", "--quick", "--out", str(tmp_path), "--workers", "1"]) == 0
    df = st.read_map(tmp_path / st.CSV_NAME)
    assert len(df) == 4 and set(df["status"]) <= set(st.STATUSES)
    assert (tmp_path / st.PNG_NAME).stat().st_size > 10_000
    assert "dustybox" in capsys.readouterr().out


def test_cli_exit_codes(tmp_path: Path, monkeypatch, capsys):
    assert main(["stability", "--quick", "--update-reference", "--out", str(tmp_path)]) == 2
    assert main(["stability", "--workers", "0", "--out", str(tmp_path)]) == 2
    (tmp_path / "file").write_text("")
    assert main(["stability", "--out", str(tmp_path / "file" / "sub")]) == 2
    monkeypatch.setattr(st, "QUICK_GRID", TINY)

    def boom(cell):
        raise RuntimeError("core exploded")

    monkeypatch.setattr(st, "run_dustybox", boom)
    assert main(["stability", "--quick", "--out", str(tmp_path), "--workers", "1"]) == 1
    assert "core exploded" in capsys.readouterr().err


# --------------------------------------------------------------------------------------
# report part
# --------------------------------------------------------------------------------------


@needs_reference
def test_report_part_quotes_the_map_it_reads(tmp_path: Path):
    from sphval.report.parts import stability_part

    page = stability_part(tmp_path, tmp_path / "no-study")
    assert "8. Stability map" in page and "reference_data/stability/" in page
    assert (tmp_path / "stability.png").exists()
    s = st.summarise(REF).set_index(["case", "integration", "theta_d"])
    for integ in st.INTEGRATIONS:
        assert f"{s.loc[('dustybox', integ, 'all'), 'within_tol']} (stable" in page
    # a map left by `sphval stability --out OUT/stability` is preferred to the reference
    mine = REF.copy()
    mine.loc[(mine["case"] == "dustybox") & (mine["integration"] == "implicit")
             & (mine["dt_over_trel"] == 1000.0), ["status", "error"]] = ["unstable", math.nan]
    (tmp_path / "stability").mkdir()
    mine.to_csv(tmp_path / "stability" / st.CSV_NAME, index=False)
    page = stability_part(tmp_path, tmp_path / "no-study")
    assert "implicit drag for dt/t_rel = 0.03–300 (stable 0.03–300)" in page
