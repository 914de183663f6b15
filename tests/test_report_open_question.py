"""Report part 12 "The reference paper's open question" (sphval/report/open_question.py) and
the accuracy-for-cost figure with both coupling forms, on a small study folder written by
hand here (results.csv, run folders with their summary.json and time series, the frozen
lattice's lattice.csv and prediction.json): every number the part must show is one this
test wrote, or one computed here by hand from them.  The report runs nothing."""

from __future__ import annotations

import json
import math
import re
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from sphval.api import prepare
from sphval.cases.sedimentation import DEFAULTS as SED_DEFAULTS
from sphval.report import figures, make_report

V_REF = -0.0343195
T_S = 0.00585
DR = 0.01           # 100 rows over H = 1 m
P_FUND = DR / abs(V_REF)

#: sedimentation runs: (id, parameters not default, rel_error, amplitude, period, wall)
SED_RUNS: list[tuple[str, dict[str, Any], float, float, float, float]] = [
    ("p-cm", {"variant": "constant-mass"}, -0.0007, 0.0354, 0.281, 50.0),
    ("p-vm", {"variant": "variable-mass"}, 0.0010, 0.0340, 0.282, 51.0),
    ("p-cb", {"variant": "closed-box"}, 0.0020, 0.0460, 0.290, 52.0),
    ("p-ts", {"variant": "theta-summation"}, -0.0008, 0.0353, 0.283, 53.0),
    ("c-cm", {"variant": "constant-mass", "coupling_form": "consistent"},
     -0.0030, 0.0070, 0.291, 62.0),
    ("c-vm", {"variant": "variable-mass", "coupling_form": "consistent"},
     0.0040, 0.0080, 0.292, 61.0),
    ("c-cb", {"variant": "closed-box", "coupling_form": "consistent"},
     0.0050, 0.0120, 0.293, 65.0),
    ("c-ts", {"variant": "theta-summation", "coupling_form": "consistent"},
     -0.0031, 0.0071, 0.294, 66.0),
    ("p-jit", {"row_jitter": 0.5}, -0.0011, 0.0123, 1.100, 54.0),
    ("c-jit", {"row_jitter": 0.5, "coupling_form": "consistent"}, -0.0021, 0.0061, 0.700,
     63.0),
    ("p-50", {"rows": 50}, 0.0071, 0.0360, 0.580, 9.0),
    ("p-200", {"rows": 200}, 0.0087, 0.0350, 0.146, 400.0),
    ("c-50", {"rows": 50, "coupling_form": "consistent"}, 0.0080, 0.0150, 0.580, 11.0),
    ("c-200", {"rows": 200, "coupling_form": "consistent"}, 0.0011, 0.0040, 0.146, 480.0),
    # not a run of part 12 (nor of parts 1-5): part 5b lists it
    ("p-grain", {"grain_diameter": 0.3e-3}, 0.0100, 0.0200, 0.300, 48.0),
]

#: curtain runs at theta_D = 0.0176: (id, coupling form, max |u_L| at the end, late rms)
CURTAIN_RUNS = [("cur-p", "paper", 0.2531, 0.08333), ("cur-c", "consistent", 0.1802, 0.06121)]

#: prediction.json of the frozen lattice (per term: modulation, mean - exact, amplitude)
PRED = {"paper": {"buoyancy": (0.3118, 0.0046, 0.03787), "drag": (0.003072, 0.00013, 0.000367),
                  "total": (0.3119, 0.0047, 0.03787)},
        "consistent": {"buoyancy": (0.00484, 0.0019, 0.000554),
                       "drag": (0.003072, 0.00013, 0.000367),
                       "total": (0.00791, 0.0020, 0.00092)}}


def _write_run(folder: Path, summary: dict[str, Any], ts: pd.DataFrame) -> None:
    folder.mkdir(parents=True)
    (folder / "summary.json").write_text(json.dumps(summary))
    ts.to_csv(folder / "timeseries.csv", index=False)


def _sed_run(study: Path, rid: str, params: dict[str, Any], err: float, amp: float,
             period: float, wall: float) -> dict[str, Any]:
    p = {**SED_DEFAULTS, "rows": 100, **params}
    dr = 1.0 / p["rows"]
    t = np.arange(0.0, 5.0 + 1e-9, 0.01)
    v = V_REF * (1 + err) * (1 + amp * math.sqrt(2) * np.sin(2 * np.pi * t / period))
    ts = pd.DataFrame({"t": t, "v_dust": v, "v_dust_mid": v,
                       "mid_row_offset": ((t * abs(V_REF) / dr) % 1.0) - 0.5})
    metrics = {"v_ref": V_REF, "v_dust_mean": V_REF * (1 + err), "rel_error": err,
               "oscillation_amplitude": amp, "oscillation_period": period,
               "window_start": 0.5, "window_end": 5.0, "theta_min": 0.98, "clamp_events": 0}
    summary = {"status": "ok", "reason": "", "t_reached": 5.0, "steps": 1000,
               "wall_time_s": wall, "particle_steps_per_s": 1e6, "threads": 1, "dr": dr,
               "metrics": metrics, "scene": {"parameters": p}}
    _write_run(study / "runs" / rid, summary, ts)
    return {"id": rid, "case": "sedimentation", "status": "ok", "wall_time_s": wall,
            "rel_error": err, "oscillation_amplitude": amp,
            "coupling_form": params.get("coupling_form"), "row_jitter": params.get("row_jitter")}


def _curtain_run(study: Path, rid: str, form: str, umax_end: float, rms: float) -> dict:
    p = prepare("curtain", {"theta_d": 0.0176, "coupling_form": form})["parameters"]
    t = np.arange(0.0, 6.0 + 1e-9, 0.05)
    ramp = np.minimum(t / 5.0, 1.0)
    n = t.size
    ts = pd.DataFrame({
        "t": t, "vortex_left_x": 0.3 - 0.1 * ramp, "vortex_left_y": 0.3 - 0.15 * ramp,
        "vortex_left_psi": -0.015 * ramp, "vortex_right_x": 0.7 + 0.1 * ramp,
        "vortex_right_y": 0.3 - 0.15 * ramp, "vortex_right_psi": 0.015 * ramp,
        "front_depth": 0.06 * t, "width_3cm": np.full(n, 0.36), "width_10cm": np.full(n, 0.2),
        "width_20cm": np.full(n, 0.1), "symmetry_error": 0.05 * ramp,
        "dust_mass_domain": np.linspace(0.15, 9.03, n), "dust_mass_water": np.linspace(0.15, 8, n),
        "outer_middle_ratio": np.full(n, 0.6), "liquid_umax": umax_end * ramp,
        "liquid_urms_grid": rms * ramp, "dust_centre_offset": np.zeros(n)})
    metrics = {"front_speed": 0.0618, "v_single_grain": -0.0365,
               "liquid_urms_grid_late_mean": rms, "symmetry_error_late_mean": 0.0207,
               "outer_middle_ratio_late_mean": 0.5232, "dust_mass_error": 3.6e-15}
    summary = {"status": "ok", "reason": "", "t_reached": 6.0, "steps": 49886,
               "wall_time_s": 914.0 if form == "paper" else 1005.4,
               "particle_steps_per_s": 3.8e5, "threads": 1, "dr": 0.0078125,
               "particles_liquid": 5376, "particles_dust": 3172,
               "metrics": metrics, "scene": {"parameters": p}}
    _write_run(study / "runs" / rid, summary, ts)
    return {"id": rid, "case": "curtain", "status": "ok", "wall_time_s": summary["wall_time_s"]}


def _lattice(study: Path) -> None:
    """lattice.csv (a sinusoidal buoyancy of the paper's form, a flat one of the consistent
    form) and prediction.json (the numbers of :data:`PRED`) under open_question/."""
    d = study / "open_question"
    d.mkdir()
    off = np.arange(64) / 64
    rows = []
    for variant in ("constant-mass", "closed-box"):
        for form, mod_b in (("paper", PRED["paper"]["buoyancy"][0]),
                            ("consistent", PRED["consistent"]["buoyancy"][0])):
            b = 3.831 + mod_b * np.sin(2 * np.pi * off)
            dg = 5.986 - 0.003 * np.cos(2 * np.pi * off)
            rows.append(pd.DataFrame({
                "variant": variant, "form": form, "offset": off, "buoyancy_mid": b,
                "drag_mid": dg, "buoyancy_exact_mid": 3.831, "drag_exact": 5.986,
                "buoyancy_interior": b, "drag_interior": dg, "buoyancy_exact_interior": 3.831,
                "p_mid": 1995.0, "p_tilde_mid": 1995.0 if form == "consistent" else math.nan}))
    pd.concat(rows).to_csv(d / "lattice.csv", index=False)

    def rec() -> dict[str, Any]:
        return {"t_s": T_S, "v_ref": V_REF, "dr": DR, "period_fundamental": P_FUND,
                "forms": {form: {term: {"modulation": m, "mean_minus_exact": e,
                                        "predicted_amplitude": a, "predicted_period": P_FUND}
                                 for term, (m, e, a) in terms.items()}
                          for form, terms in PRED.items()}}
    pred = {"params": {}, "variants": {v: {"mid": rec(), "interior": rec(), "pressure_rise": dp}
                                       for v, dp in (("constant-mass", 3.2),
                                                     ("closed-box", 473.0))}}
    (d / "prediction.json").write_text(json.dumps(pred))


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("oq-study")
    rows = [_sed_run(out, *spec) for spec in SED_RUNS]
    rows += [_curtain_run(out, *spec) for spec in CURTAIN_RUNS]
    pd.DataFrame(rows).to_csv(out / "results.csv", index=False)
    _lattice(out)
    return out


def _sections(page: str) -> dict[str, str]:
    return dict(re.findall(r'<section id="([^"]+)"[^>]*>(.*?)</section>', page, re.S))


def _order(n1: float, e1: float, n2: float, e2: float) -> str:
    return f"{math.log(e1 / e2) / math.log(n2 / n1):.4g}"


def _lsq_order(n: list[float], e: list[float]) -> float:
    """Minus the least-squares slope of log e against log n, from the normal equations."""
    x, y = [math.log(a) for a in n], [math.log(b) for b in e]
    mx, my = sum(x) / len(x), sum(y) / len(y)
    return -sum((a - mx) * (b - my) for a, b in zip(x, y, strict=True)) / sum(
        (a - mx) ** 2 for a in x)


@pytest.fixture(autouse=True)
def _small_figures(monkeypatch: pytest.MonkeyPatch) -> None:
    """Figures at 30 dpi: this test reads the page, not the pixels."""
    monkeypatch.setenv("SPHVAL_REPORT_DPI", "30")


@pytest.fixture(scope="module")
def page(study: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    out = tmp_path_factory.mktemp("oq-report")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SPHVAL_REPORT_DPI", "30")
        return _sections(make_report(study, out).read_text())


def test_the_cause_shows_modulation_prediction_and_measurement(page: dict[str, str]) -> None:
    cause = page["part-12a"]
    assert 'src="oq_lattice.png"' in cause
    # modulation of the paper's buoyancy and of the drag, as written in prediction.json
    assert "<td>0.3118</td>" in cause and "<td>0.003072</td>" in cause
    # predicted 3.79 % (paper's form), measured 3.54 % (run p-cm) and their ratio
    row = re.search(r"<tr><td>free surface</td><td>paper</td>.*?</tr>",
                    cause.split("Predicted against measured")[1]).group(0)
    assert "3.79 %" in row and "3.54 %" in row
    assert f"<td>{0.0354 / 0.03787:.4g}</td>" in row
    # each term alone and the buoyancy's share: 0.03787 / (0.03787 + 0.000367) = 99 %
    assert "3.787 %" in row and "0.037 %" in row
    assert f"{100 * 0.03787 / (0.03787 + 0.000367):.0f} %" in row
    # the lid: measured 4.60 % (run p-cb)
    lid = re.search(r"<tr><td>lid</td><td>paper</td>.*?</tr>",
                    cause.split("Predicted against measured")[1]).group(0)
    assert "4.60 %" in lid
    # the running column's pressure rise of prediction.json, lid and free surface
    mod = cause.split("Predicted against measured")[0]
    assert re.search(r"<tr><td>lid</td><td>paper</td>(<td>[^<]*</td>){5}<td>473</td>", mod)
    assert re.search(r"<tr><td>free surface</td><td>paper</td>(<td>[^<]*</td>){5}<td>3.2</td>",
                     mod)


def test_the_control_compares_the_periods(page: dict[str, str]) -> None:
    ctl = page["part-12b"]
    # paper's jittered run: 1.23 %, period 1.1 s = 3.775 dr/|v_D|: not the passing period
    row = re.search(r"<tr><td>paper</td><td>random offsets</td>.*?</tr>", ctl).group(0)
    assert "1.23 %" in row and f"<td>{1.1 / P_FUND:.4g}</td>" in row and "<td>NO</td>" in row
    row = re.search(r"<tr><td>paper</td><td>aligned</td>.*?</tr>", ctl).group(0)
    assert "3.54 %" in row and "<td>yes</td>" in row  # 0.281 s within 10 % of 0.2914 s


def test_the_fix_marks_the_targets_and_the_cost(page: dict[str, str]) -> None:
    fix = page["part-12c"]
    row = re.search(r"<tr><td>constant-mass</td><td>consistent</td>.*?</tr>", fix).group(0)
    assert "-0.30 %" in row and "0.70 %" in row and f"<td>{62 / 50:.4g}</td>" in row
    assert row.count("<td>yes</td>") == 2
    row = re.search(r"<tr><td>closed-box</td><td>consistent</td>.*?</tr>", fix).group(0)
    assert "1.20 %" in row and "<td>NO</td>" in row
    assert "consistent form: lid 1.20 % against free surface 0.70 % — the lid is worse" in fix
    summary = page["summary"]
    line = re.search(r"<tr>(?:(?!<tr>).)*?closed-box \(100 rows, 5 s\): oscillation amplitude"
                     r".*?</tr>", summary).group(0)
    assert "FAIL" in line and 'href="#part-12c"' in line
    line = re.search(r"<tr>(?:(?!<tr>).)*?constant-mass \(100 rows, 5 s\): oscillation "
                     r"amplitude.*?</tr>", summary).group(0)
    assert "pass" in line


def test_the_ladder_gives_the_observed_orders(page: dict[str, str]) -> None:
    lad = page["part-12d"]
    # paper's mean error 0.71 / 0.07 / 0.87 % at 50 / 100 / 200 rows
    assert _order(50, 0.0071, 100, 0.0007) in lad and _order(100, 0.0007, 200, 0.0087) in lad
    # consistent: 0.80 / 0.30 / 0.11 %; amplitude 1.5 / 0.7 / 0.4 %
    assert _order(50, 0.008, 100, 0.003) in lad and _order(100, 0.003, 200, 0.0011) in lad
    assert _order(50, 0.015, 100, 0.007) in lad and _order(100, 0.007, 200, 0.004) in lad
    lsq = re.search(r"<tr><td>consistent</td><td>50, 100, 200</td><td>([^<]+)</td>"
                    r"<td>([^<]+)</td>", lad)
    assert lsq is not None
    assert float(lsq.group(1)) == pytest.approx(_lsq_order([50, 100, 200],
                                                           [0.008, 0.003, 0.0011]), rel=1e-3)
    assert float(lsq.group(2)) == pytest.approx(_lsq_order([50, 100, 200],
                                                           [0.015, 0.007, 0.004]), rel=1e-3)
    # the oscillation's bound on the window mean at 200 rows, paper: sqrt(2) A P / (pi T)
    assert f"{100 * math.sqrt(2) * 0.035 * 0.146 / (math.pi * 4.5):.3f} %" in lad


def test_the_curtain_part_and_part_7_keep_the_forms_apart(page: dict[str, str]) -> None:
    cur = page["part-12e"]
    row = re.search(r"<tr><td[^>]*>max \|u_L\| at t = 6 s \(m/s\)</td>.*?</tr>", cur).group(0)
    assert "<td>0.2531</td><td>0.1802</td>" in row
    assert "<td>0.08333</td><td>0.06121</td>" in cur
    assert f"{1005.4 / 914.0:.2f}" in cur
    # part 7 is the paper's curtain only (the consistent run's 0.180 m/s is not its)
    assert "/ 0.253 m/s" in page["part-7"] and "0.180" not in page["part-7"]


def test_the_conclusion_quotes_the_data(page: dict[str, str]) -> None:
    end = page["part-12f"]
    assert "±0.312 m/s²" in end and "3.79 %" in end and "3.54 %" in end
    assert "sits 473 Pa above its hydrostatic start, the free one 3.2 Pa" in end
    assert "the targets (≤ 1 %) are missed by closed-box" in end
    assert f"{61 / 51:.2f}–{65 / 52:.2f} times the paper's wall time" in end
    # the wall times of a sweep are not the cost: the sentence says so and names make bench
    assert "not a cost measurement" in end and "make bench's interleaved comparison" in end
    # 200 rows, paper's form: 0.87 % against the oscillation's sqrt(2) A P / (pi T) = 0.051 %
    bound = math.sqrt(2) * 0.035 * 0.146 / (math.pi * 4.5)
    assert "off by 0.870 % in the mean" in end and f"at most {100 * bound:.3f} %" in end
    assert "the error is not the oscillation's" in end


def test_the_conclusion_takes_the_cost_from_make_bench(study: Path, tmp_path: Path) -> None:
    """With a benchmarks.json beside the study (make bench), the conclusion quotes the
    per-step cost of the +consistent-coupling row against the baseline: here 110/100 ms."""
    bench = {"datetime": "2026-12-18", "benchmarks": [
        {"name": "test_effect_step[all]", "extra_info": {"variant": "all",
                                                         "step_s_median": 0.100}},
        {"name": "test_effect_step[+consistent-coupling]",
         "extra_info": {"variant": "+consistent-coupling", "step_s_median": 0.110}}]}
    out = tmp_path / "out"
    out.mkdir()
    (out / "benchmarks.json").write_text(json.dumps(bench))
    end = _sections(make_report(study, out).read_text())["part-12f"]
    assert "make bench measured +10.0 % per step on the two-fluid block" in end


def test_the_conclusion_prefers_the_interleaved_cost(study: Path, tmp_path: Path) -> None:
    """When benchmarks.json has the interleaved comparison
    (test_consistent_coupling_cost_interleaved), the conclusion quotes its median ratio and
    interquartile range, not the separately timed row (here 1.096, 1.05-1.14 against
    110/100 ms)."""
    bench = {"datetime": "2026-12-18", "benchmarks": [
        {"name": "test_effect_step[all]", "extra_info": {"variant": "all",
                                                         "step_s_median": 0.100}},
        {"name": "test_effect_step[+consistent-coupling]",
         "extra_info": {"variant": "+consistent-coupling", "step_s_median": 0.110}},
        {"name": "test_consistent_coupling_cost_interleaved",
         "extra_info": {"ratio_median": 1.096, "ratio_q1": 1.05, "ratio_q3": 1.14,
                        "rounds": 30}}]}
    out = tmp_path / "out"
    out.mkdir()
    (out / "benchmarks.json").write_text(json.dumps(bench))
    end = _sections(make_report(study, out).read_text())["part-12f"]
    assert "make bench measured +9.6 % CPU time per step on the two-fluid block" in end
    assert "interquartile +5.0 to +14.0 %" in end
    assert "+10.0 % per step" not in end


def test_other_sedimentation_part_lists_only_unused_runs(page: dict[str, str]) -> None:
    other = page["part-5b"]
    assert "grain_diameter=0.0003" in other
    assert "coupling_form" not in other and "row_jitter" not in other
    # part 1 is the paper's form: its constant-mass error, not the consistent run's
    one = page["part-1"]
    assert "-0.0007" in one and "-0.003" not in one


def test_accuracy_for_cost_figure_gets_both_forms(study: Path, tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    seen: dict[str, Any] = {}
    save = figures.save_figure

    def spy(path: Path) -> str:
        if path.name == "cost.png":
            fig = figures.plt.gcf()
            seen["legend"] = [t.get_text() for ax in fig.axes if ax.get_legend()
                              for t in ax.get_legend().get_texts()]
            seen["lines"] = {ln.get_label(): (ln.get_marker(), ln.get_color())
                             for ln in fig.axes[1].get_lines()}
        return save(path)

    monkeypatch.setattr(figures, "save_figure", spy)
    part = _sections(make_report(study, tmp_path).read_text())["part-5"]
    paper, cons = ("resolution ladder, paper's coupling (s = 32)",
                   "resolution ladder, consistent coupling (s = 32)")
    assert paper in seen["legend"] and cons in seen["legend"]
    assert seen["lines"][paper] != seen["lines"][cons]  # marker and colour differ
    # the table of the figure's points: the consistent ladder's errors
    assert "<td>resolution ladder, consistent coupling (s = 32)</td><td>200</td>" in \
        part.replace("&#x27;", "'")
    assert "<td>0.0011</td>" in part


def test_missing_files_give_one_line_each(study: Path, tmp_path: Path) -> None:
    bare = tmp_path / "bare"
    shutil.copytree(study, bare, symlinks=True)
    (bare / "open_question" / "prediction.json").unlink()
    res = pd.read_csv(bare / "results.csv")
    res[res["id"] != "cur-c"].to_csv(bare / "results.csv", index=False)
    parts = _sections(make_report(bare, tmp_path / "out").read_text())
    cause = parts["part-12a"]
    assert "Not in this folder" in cause and "open_question/prediction.json" in cause
    assert "lattice.csv" not in cause  # it is there
    cur = parts["part-12e"]
    assert "Not in this folder" in cur
    assert "curtain theta_d=0.0176 coupling_form=consistent" in cur
    # the parts whose runs are there still render
    assert "Not in this folder" not in parts["part-12c"]
