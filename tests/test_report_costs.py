"""Report part "What it costs" (sphval/report/costs.py): it renders what a make bench JSON
holds and says what to run when there is none; the report runs nothing."""

from __future__ import annotations

import json
from pathlib import Path

from sphval.report.costs import BENCH_FILE, costs_part, read_benchmarks


def _bench(path: Path) -> None:
    core = [{"name": f"test_dam_break_step[{n}-{t}]",
             "extra_info": {"particles": n, "threads": t, "step_s_median": 1e-6 * n / t,
                            "particle_steps_per_s": 1e6 * t,
                            "memory_bytes_per_particle": 600.0}}
            for n in (968, 10082) for t in (1, 2)]
    eff = [{"name": f"test_effect_step[{v}]",
            "extra_info": {"variant": v, "step_s_median": s, "step_s_per_particle": s / n}}
           for v, s, n in (("all", 0.060, 24000), ("-drag", 0.050, 24000),
                           ("+laminar-viscosity", 0.070, 24000),
                           ("liquid-only", 0.030, 20000))]
    path.write_text(json.dumps({"datetime": "2026-12-18T08:32:38", "benchmarks": core + eff}))


def test_part_shows_speeds_effect_costs_and_the_two_fluid_ratio(tmp_path: Path) -> None:
    study, out = tmp_path / "study", tmp_path / "out"
    study.mkdir()
    out.mkdir()
    _bench(out / BENCH_FILE)
    when, core, effects = read_benchmarks(out / BENCH_FILE)
    assert when.startswith("2026-12-18") and len(core) == 4 and len(effects) == 4
    page = costs_part(study, out)
    assert (out / "costs.png").is_file() and 'src="costs.png"' in page
    assert "2026-12-18T08:32:38" in page and str(out / BENCH_FILE) in page
    # -drag: 60 - 50 = 10 ms; +laminar: 70 - 60 = 10 ms (16.67 % of all)
    assert "<td>-drag</td><td>50</td><td>10</td><td>16.67</td>" in page
    assert "<td>+laminar-viscosity</td><td>70</td><td>10</td><td>16.67</td>" in page
    # (0.060 / 24000) / (0.030 / 20000) = 1.667
    assert "per particle: <b>1.67</b>" in page


def test_part_without_benchmarks_says_what_to_run(tmp_path: Path) -> None:
    page = costs_part(tmp_path, tmp_path)
    assert 'class="missing"' in page and "make bench" in page
    assert not (tmp_path / "costs.png").exists()


def test_part_shows_references_and_the_interleaved_ratio(tmp_path: Path) -> None:
    """With the yardstick and peer figures of the session and the interleaved two-fluid
    benchmark in the file, the part shows the yardstick ratio per row, the peer ratio and
    the interleaved ratio instead of the one from separately timed rows."""
    out = tmp_path / "out"
    out.mkdir()
    _bench(out / BENCH_FILE)
    data = json.loads((out / BENCH_FILE).read_text())
    two = data["benchmarks"][3]["extra_info"]  # 10082 particles, 2 threads
    two.update({"yardstick_ratio": 0.4321, "peer_ratio": 5.5,
                "peer_particle_steps_per_s": 2.0e5})
    data["benchmarks"].append({"name": "test_two_fluid_ratio_interleaved",
                               "extra_info": {"ratio_median": 1.234, "ratio_q1": 1.2,
                                              "ratio_q3": 1.3, "rounds": 30}})
    (out / BENCH_FILE).write_text(json.dumps(data))
    page = costs_part(tmp_path, out)
    assert "<td>0.4321</td>" in page
    assert "sphval at 10082 particles is <b>5.5</b>x that" in page
    assert "interleaved in one process (30 rounds): <b>1.23</b>" in page
    assert "per particle: <b>1.67</b>" not in page


def test_part_shows_the_interleaved_speed_up(tmp_path: Path) -> None:
    """With the interleaved speed-up benchmark in the file the part gives its median and
    interquartile range; without it, no such line."""
    out = tmp_path / "out"
    out.mkdir()
    _bench(out / BENCH_FILE)
    assert "2-thread speed-up" not in costs_part(tmp_path, out)
    data = json.loads((out / BENCH_FILE).read_text())
    data["benchmarks"].append({"name": "test_speed_up_interleaved",
                               "extra_info": {"speed_up_median": 1.8391, "speed_up_q1": 1.81,
                                              "speed_up_q3": 1.847, "rounds": 10,
                                              "particles": 110450}})
    (out / BENCH_FILE).write_text(json.dumps(data))
    page = costs_part(tmp_path, out)
    assert "2-thread speed-up at 110450 particles" in page
    assert "(10 rounds): <b>1.84</b> (interquartile 1.81–1.85)" in page
