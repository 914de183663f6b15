"""Report part "What it costs": the speed of the core from a ``make bench`` run.

The benchmarks are not part of a study (they need an idle machine, ``benchmarks/README.md``):
the part reads the pytest-benchmark JSON that ``make bench`` writes
(``reports/benchmarks.json``), looked up as ``benchmarks.json`` in the study folder, then in
the report's output folder, and says which file it read and when that was measured.  It runs
nothing."""

from __future__ import annotations

import html
import json
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt

from sphval.report.figures import save_figure
from sphval.report.markup import section, table

TITLE = "11. What it costs (make bench)"
BENCH_FILE = "benchmarks.json"


def find_benchmarks(study_dir: Path, out: Path) -> Path | None:
    """The benchmark JSON the part reads: ``study_dir/benchmarks.json``, else
    ``out/benchmarks.json`` (where ``make bench`` writes it), else None."""
    for p in (study_dir / BENCH_FILE, out / BENCH_FILE):
        if p.is_file():
            return p
    return None


def read_benchmarks(path: Path) -> tuple[str, list[dict[str, Any]], list[dict[str, Any]]]:
    """(measured at, dam-break rows, two-fluid effect rows) of a pytest-benchmark JSON:
    each row is the benchmark's ``extra_info`` (particles, threads, particle_steps_per_s,
    step_s_median, ...; the effect rows also ``variant``)."""
    data = json.loads(path.read_text())
    core, effects = [], []
    for b in data.get("benchmarks", []):
        info = dict(b.get("extra_info", {}))
        name = str(b.get("name", ""))
        if name.startswith("test_dam_break_step"):
            core.append(info)
        elif name.startswith("test_effect_step") and "variant" in info:
            effects.append(info)
    return str(data.get("datetime", "unknown time")), core, effects


def read_interleaved(path: Path, test: str) -> dict[str, Any] | None:
    """The ``extra_info`` of an interleaved ratio benchmark ``test`` (ratio_median,
    ratio_q1, ratio_q3, rounds) in a pytest-benchmark JSON, or None when the file has
    none."""
    data = json.loads(path.read_text())
    for b in data.get("benchmarks", []):
        info = dict(b.get("extra_info", {}))
        if str(b.get("name", "")).startswith(test) and "ratio_median" in info:
            return info
    return None


def read_speed_up(path: Path) -> dict[str, Any] | None:
    """The ``extra_info`` of the interleaved 2-thread speed-up benchmark
    (``test_speed_up_interleaved``: speed_up_median, speed_up_q1, speed_up_q3, rounds,
    particles), or None when the file has none."""
    data = json.loads(path.read_text())
    for b in data.get("benchmarks", []):
        info = dict(b.get("extra_info", {}))
        if str(b.get("name", "")).startswith("test_speed_up_interleaved") and \
                "speed_up_median" in info:
            return info
    return None


def read_coupling_cost(path: Path) -> dict[str, Any] | None:
    """The interleaved coupling-form benchmark
    (``test_consistent_coupling_cost_interleaved``), or None."""
    return read_interleaved(path, "test_consistent_coupling_cost_interleaved")


def costs_figure(core: list[dict[str, Any]], out: Path) -> str:
    """Particle-steps/s of the dam-break step against the particle count, 1 and 2 threads."""
    _, ax = plt.subplots(figsize=(5.5, 3.6))
    for thr in sorted({int(r["threads"]) for r in core}):
        rows = sorted((r for r in core if int(r["threads"]) == thr),
                      key=lambda r: r["particles"])
        ax.semilogx([r["particles"] for r in rows], [r["particle_steps_per_s"] for r in rows],
                    "o-", label=f"{thr} thread(s)")
    ax.set_xlabel("particles")
    ax.set_ylabel("particle-steps / s")
    ax.set_ylim(bottom=0)
    ax.set_title("2D dam break, whole steps")
    ax.legend()
    return save_figure(out / "costs.png")


def costs_part(study_dir: Path, out: Path) -> str:
    """The part: speed against N, the per-effect cost table of the two-fluid block and the
    two-fluid/liquid ratio per particle; one line naming ``make bench`` when no benchmark
    file is found."""
    path = find_benchmarks(study_dir, out)
    if path is None:
        return (f'<section id="part-11" class="missing"><h2>{html.escape(TITLE)}</h2>'
                f"<p>No {BENCH_FILE} in {html.escape(str(study_dir))} or "
                f"{html.escape(str(out))}: run <code>make bench</code> on an idle machine "
                "(it writes reports/benchmarks.json), then render the report again.</p>"
                "</section>")
    when, core, effects = read_benchmarks(path)
    parts: list[str] = []
    fig = costs_figure(core, out) if core else None
    rows = [{"particles": int(r["particles"]), "threads": int(r["threads"]),
             "ms/step": 1e3 * r["step_s_median"],
             "particle-steps/s": r["particle_steps_per_s"],
             "pairs/s over the yardstick's": r.get("yardstick_ratio", ""),
             "memory bytes/particle": r.get("memory_bytes_per_particle", "")}
            for r in sorted(core, key=lambda r: (r["particles"], r["threads"]))]
    if rows:
        parts.append(table(rows, list(rows[0])))
    peer = [r for r in core if "peer_ratio" in r]
    for r in peer:
        parts.append(f"<p>PySPH 1.0b2 on the same dam break (../shared/peers, same session, "
                     f"{int(r['threads'])} threads): {r['peer_particle_steps_per_s']:.3g} "
                     f"particle-steps/s; sphval at {int(r['particles'])} particles is "
                     f"<b>{r['peer_ratio']:.3g}</b>x that.</p>")
    sp = read_speed_up(path)
    if sp is not None:
        parts.append(f"<p>2-thread speed-up at {int(sp['particles'])} particles, the 1- and "
                     f"2-thread runs interleaved in one process ({sp['rounds']} rounds): "
                     f"<b>{sp['speed_up_median']:.3g}</b> (interquartile "
                     f"{sp['speed_up_q1']:.3g}–{sp['speed_up_q3']:.3g}); the rows above were "
                     "timed minutes apart, and their ratio drifts with the machine.</p>")
    by = {r["variant"]: r for r in effects}
    base = by.get("all")
    if base is not None:
        erows = []
        for name, r in by.items():
            if name == "all":
                continue
            sign = 1.0 if name.startswith("+") else -1.0
            cost = sign * (r["step_s_median"] - base["step_s_median"])
            erows.append({"variant": name, "ms/step": 1e3 * r["step_s_median"],
                          "cost ms/step": 1e3 * cost,
                          "cost % of all": 100 * cost / base["step_s_median"]})
        parts.append("<p>Two-fluid block, 1 thread, "
                     f"all effects {1e3 * base['step_s_median']:.4g} ms per step. The cost of "
                     "an effect is t(all) − t(without it), or t(with it) − t(all) for '+' "
                     "effects; 'all-repeat' is the baseline timed again: its difference is "
                     "the noise of the machine.</p>" + table(erows, list(erows[0])))
        liq = by.get("liquid-only")
        tf = read_interleaved(path, "test_two_fluid_ratio_interleaved")
        if tf is not None:
            parts.append(f"<p>Two-fluid step / liquid-only step, per particle, interleaved in "
                         f"one process ({tf['rounds']} rounds): <b>{tf['ratio_median']:.3g}</b>"
                         f" (interquartile {tf['ratio_q1']:.3g}–{tf['ratio_q3']:.3g}).</p>")
        elif liq is not None and "step_s_per_particle" in base and "step_s_per_particle" in liq:
            ratio = base["step_s_per_particle"] / liq["step_s_per_particle"]
            parts.append(f"<p>Two-fluid step / liquid-only step, per particle: "
                         f"<b>{ratio:.3g}</b>.</p>")
    caption = (f"Read from {html.escape(str(path))}, measured {html.escape(when)} by "
               "<code>make bench</code> (pytest-benchmark; benchmarks/README.md). Speeds on "
               "this kind of shared machine vary between days: compare figures measured in "
               "the same minute.")
    return section(TITLE, fig, caption, "".join(parts))
