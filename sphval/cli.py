"""Command line: ``sphval cases | check | run | sweep | study | hard | report | regress |
stability``.

Argument parsing and printing only: every command calls the library.  Exit codes: 0 ok,
1 unstable run (the summary is still written; with ``run --strict`` also a warning or a
failed pass criterion), 2 bad input, 130 interrupted (Ctrl-C; what was computed is
written).  Bad input gets one line on
stderr naming the file, the key, what is wrong and what is allowed.
"""

from __future__ import annotations

import argparse
import math
import shlex
import signal
import sys
import time
from pathlib import Path
from typing import Any

from sphval.api import override_conflicts, prepare, run
from sphval.check import check_report
from sphval.core import SphvalError
from sphval.model import SceneError, builtin_cases, load_scene, parse_value
from sphval.output import write_outputs

EXIT_OK, EXIT_UNSTABLE, EXIT_BAD_INPUT = 0, 1, 2


def _overrides(pairs: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in pairs:
        if "=" not in item:
            raise SceneError(f"--set {item!r}: expected key=value", source="command line")
        key, value = item.split("=", 1)
        out[key.strip()] = parse_value(value.strip())
    return out


def cmd_cases(args: argparse.Namespace) -> int:
    """List the built-in cases with their one-line description."""
    for name, path in builtin_cases().items():
        desc = load_scene(path).get("scene", {}).get("description", "")
        print(f"{name:16s} {desc}")
    return EXIT_OK


def cmd_check(args: argparse.Namespace) -> int:
    """Print what a run of the scene will do."""
    scene = prepare(args.scene, _overrides(args.set))
    rep = check_report(scene, args.threads)
    src = scene.get("_source", args.scene)
    print(f"scene        {scene['scene']['name']} ({src})")
    print(f"effects      {', '.join(rep['effects'])}")
    print(f"particles    liquid {rep['particles_liquid']}, dust {rep['particles_dust']}"
          + (f" (+ sources: {len(scene['sources'])})" if scene["sources"] else ""))
    print(f"h            {rep['h']:.6g} m (dr {rep['dr']:.6g} m)")
    lims = ", ".join(f"{k} {v:.3g}" for k, v in rep["dt_limits"].items() if math.isfinite(v))
    print(f"dt           {rep['dt']:.4g} s, limited by {rep['dt_limited_by']} ({lims})")
    print(f"steps        about {rep['steps_estimate']:.3g} to t_end = "
          f"{scene['numerics']['t_end']:g} s")
    for w in rep["warnings"]:
        print(f"warning      {w}")
    return EXIT_OK


EXIT_INTERRUPTED = 130


def _install_stop() -> tuple[list[bool], Any]:
    """A SIGINT handler that asks the run to stop at its next event (the flag), and on a
    second Ctrl-C raises KeyboardInterrupt; returns the flag and the previous handler."""
    flag = [False]

    def handler(signum: int, frame: Any) -> None:
        if flag[0]:
            raise KeyboardInterrupt
        flag[0] = True

    try:
        previous = signal.signal(signal.SIGINT, handler)
    except ValueError:  # not the main thread: Ctrl-C keeps its default
        previous = None
    return flag, previous


def _criterion_line(s: dict[str, Any]) -> str | None:
    c = s.get("criterion")
    if not c:
        return None
    verdict = {True: "PASS", False: "FAIL", None: "not judged"}[s.get("passed")]
    return f"  criterion: {verdict}: {c['figure']} (acceptance: {c['acceptance']})"


def cmd_run(args: argparse.Namespace) -> int:
    """Run a scene or case and write its outputs (the run folder's lifecycle:
    sphval.output)."""
    from sphval.core import resolve_threads
    from sphval.output import SeriesWriter, begin_run, check_folder, prepare_folder

    if args.quiet and args.progress:
        print("sphval: --quiet and --progress exclude each other", file=sys.stderr)
        return EXIT_BAD_INPUT
    threads = resolve_threads(args.threads)
    overrides = _overrides(args.set)
    scene = prepare(args.scene, overrides)
    out = Path(args.out or Path("runs") / scene["scene"]["name"])
    restore = None
    if args.restart:
        from sphval.checkpoint import check_scene, read_checkpoint

        restore = read_checkpoint(Path(args.restart))
        check_scene(restore, scene)
    if args.checkpoint_interval is not None and not (
            math.isfinite(args.checkpoint_interval) and args.checkpoint_interval > 0):
        print(f"sphval: --checkpoint-interval {args.checkpoint_interval}: must be a time > 0 "
              "(s of simulated time)", file=sys.stderr)
        return EXIT_BAD_INPUT
    reuse = args.overwrite or restore is not None  # a restart may continue in its folder
    check_folder(out, overwrite=reuse)
    warnings = override_conflicts(args.scene, overrides) + \
        check_report(scene, threads)["warnings"]
    for w in warnings:
        print(f"sphval: warning: {w}", file=sys.stderr)
    prepare_folder(out, overwrite=reuse, keep=Path(args.restart) if args.restart else None)
    begin_run(out, args.command_line)
    checkpoint = (None if args.checkpoint_interval is None
                  else (args.checkpoint_interval, out / "checkpoint.h5"))
    series = SeriesWriter(out)
    flag, previous = _install_stop()
    try:
        result = run(scene, threads=threads,
                     progress=False if args.quiet else ("lines" if args.progress else True),
                     raise_unstable=False, checkpoint=checkpoint, restore=restore,
                     series=series, stop=lambda: flag[0], keep_final=args.vtk)
    finally:
        series.close()
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
    result.summary["warnings"] = warnings
    notes = write_outputs(result, out, vtk=args.vtk, command=args.command_line)
    s = result.summary
    line = (f"{scene['scene']['name']}: {s['status']}, t = {s['t_reached']:.4g} s, "
            f"{s['steps']} steps, {s['wall_time_s']:.3g} s wall, "
            f"{s['particle_steps_per_s']:.3g} particle-steps/s -> {out}")
    print(line)
    for k, v in result.metrics.items():
        if isinstance(v, float | int) and not isinstance(v, bool):
            print(f"  {k:28s} {v:.6g}")
    crit = _criterion_line(s)
    if crit:
        print(crit)
    for n in notes:
        print(f"sphval: {n}", file=sys.stderr)
    if s["status"] == "interrupted":
        print(f"sphval: {s['reason']}: the time series so far and the summary (status "
              f"interrupted) are in {out}"
              + (f", the state in {checkpoint[1]}" if checkpoint else ""), file=sys.stderr)
        return EXIT_INTERRUPTED
    if s["status"] != "ok":
        print(f"sphval: {s['reason']}", file=sys.stderr)
        return EXIT_UNSTABLE
    if args.strict and (warnings or s.get("passed") is False):
        why = ([f"{len(warnings)} warning(s)"] if warnings else []) + \
            (["the pass criterion failed"] if s.get("passed") is False else [])
        print(f"sphval: --strict: {' and '.join(why)}", file=sys.stderr)
        return EXIT_UNSTABLE
    return EXIT_OK


def cmd_report(args: argparse.Namespace) -> int:
    """Write the HTML report of a study folder (runs nothing)."""
    from sphval.report import make_report

    folder = Path(args.study)
    if not (folder / "results.csv").exists():
        print(f"sphval: {folder}: not a study folder (no results.csv); run "
              f"`sphval study default --out {folder}` first", file=sys.stderr)
        return EXIT_BAD_INPUT
    from sphval.studies.sweep import incomplete_runs

    path = make_report(folder, Path(args.out))
    print(f"report written: {path}")
    for name, why in incomplete_runs(folder).items():
        print(f"sphval: skipped incomplete run folder {name}: {why}", file=sys.stderr)
    return EXIT_OK


def cmd_study(args: argparse.Namespace) -> int:
    """Run a study into a folder: ``default`` is everything the report shows."""
    from sphval.studies.default import run_default_study

    out = Path(args.out)
    if args.full and args.reduced:
        print("sphval: --full and --reduced exclude each other", file=sys.stderr)
        return EXIT_BAD_INPUT
    rec = run_default_study(out, full=args.full, reduced=args.reduced, workers=args.workers,
                            scheduler=args.scheduler)
    print(f"study {rec['study']}: {rec['runs']} runs ({rec['runs_not_ok']} not ok), "
          f"{rec['stability_cells']} stability cells, hard cases ({rec['hard_size']}) failed: "
          f"{', '.join(rec['hard_failed']) or 'none'} -> {out}")
    return EXIT_OK


def cmd_hard(args: argparse.Namespace) -> int:
    """Run hard cases and print their outcomes (exit 1 if one fails)."""
    from sphval.cases.hard import HARD_CASES, evaluate

    unknown = [n for n in args.names if n not in HARD_CASES]
    if unknown:
        print(f"sphval: unknown hard case(s) {', '.join(unknown)}: allowed "
              f"{', '.join(HARD_CASES)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    failed = 0
    for name in args.names or list(HARD_CASES):
        o = evaluate(name, "full" if args.full else "reduced", args.threads)
        failed += not o.passed
        print(f"{name} [{o.size}] {'PASS' if o.passed else 'FAIL'} ({o.wall_time_s:.1f} s, "
              f"{o.steps} steps): {o.figure}")
        for k in o.failed_checks():
            print(f"    failed: {k}")
        for n in o.notes:
            print(f"    note: {n}")
    return EXIT_UNSTABLE if failed else EXIT_OK


def cmd_sweep(args: argparse.Namespace) -> int:
    """Run a sweep: the default matrix, or the Cartesian product of --grid values."""
    from sphval.studies.sweep import default_runs, grid_runs, parse_grid, run_sweep

    if args.grid:
        specs = grid_runs(args.case or "sedimentation", parse_grid(args.grid))
    elif args.case in (None, "sedimentation"):
        specs = default_runs(args.full)
    else:
        specs = [{"case": args.case, "params": {}}]
    out = Path(args.out)
    df = run_sweep(specs, out, scheduler=args.scheduler, workers=args.workers)
    bad = df[df["status"] != "ok"]
    print(f"sweep: {len(df)} runs, {len(bad)} not ok -> {out / 'results.csv'}")
    for _, row in bad.iterrows():
        print(f"  {row['id']}: {row['status']}: {row.get('reason', '')}")
    from sphval.studies.sweep import incomplete_runs

    for name, why in incomplete_runs(out).items():
        print(f"sphval: incomplete run folder {name} (skipped): {why}", file=sys.stderr)
    return EXIT_OK


def cmd_regress(args: argparse.Namespace) -> int:
    """Compare the settling curves with reference_data/ (or regenerate them)."""
    from sphval.studies import regress

    return regress.update() if args.update else regress.check()


def cmd_stability(args: argparse.Namespace) -> int:
    """Compute the drag stability map (sphval.studies.stability) and write CSV, PNG and metadata;
    ``--update-reference`` also stores it in reference_data/stability/."""
    from sphval.studies import stability as st

    if args.update_reference and args.quick:
        print("sphval: --update-reference needs the full default grid (drop --quick)",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.workers is not None and args.workers < 1:
        print(f"sphval: --workers {args.workers}: must be >= 1", file=sys.stderr)
        return EXIT_BAD_INPUT
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(f"sphval: --out {out}: cannot create the directory ({exc.strerror})",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    grid = st.QUICK_GRID if args.quick else st.DEFAULT_GRID
    t0 = time.perf_counter()
    df = st.stability_map(grid, workers=args.workers, progress=True)
    wall = time.perf_counter() - t0
    command = "sphval stability" + (" --quick" if args.quick else "")
    st.write_map(df, out, grid, command, wall)
    if args.update_reference:
        st.write_map(df, st.REFERENCE_DIR, grid, command + " --update-reference", wall,
                     png=False)
    print(f"stability map: {len(df)} cells in {wall:.0f} s -> {out / st.CSV_NAME}, "
          f"{out / st.PNG_NAME}")
    summary = st.summarise(df)
    for _, r in summary[summary["theta_d"] == "all"].iterrows():
        print(f"  {r['case']:14s} {r['integration']:9s} within 1 %: {r['within_tol']:16s} "
              f"stable: {r['stable']:12s} unstable: {r['unstable']:10s} "
              f"not forced: {r['not_forced']}")
    if args.update_reference:
        print(f"reference updated: {st.REFERENCE_DIR}")
    elif st.reference_available() and not args.quick:
        problems = st.compare(df, st.load_reference()[0])
        print(f"against {st.REFERENCE_DIR}: "
              + (f"{len(problems)} cell(s) lost stability or accuracy" if problems
                 else "no stable cell lost"))
        for p in problems:
            print(f"  {p}")
    failed = df[df["status"] == "failed"]
    for _, r in failed.iterrows():
        print(f"sphval: {r['case']} {r['integration']} dt/t_rel = {r['dt_over_trel']:g} "
              f"theta_D = {r['theta_d']:g} failed: {r['reason']}", file=sys.stderr)
    return EXIT_UNSTABLE if len(failed) else EXIT_OK


DESCRIPTION = """\
sphval: validation and benchmark suite for two-fluid SPH (water + a dispersed sand
phase, free surface). A C99 core driven from Python runs the built-in cases and
scene files, sweeps and studies, and renders an HTML report of a study folder."""

EPILOG = """\
examples:
  sphval cases                              list the built-in cases
  sphval run sedimentation --set rows=40 --set t_end=0.5
  sphval run dam-break --out runs/dam-break
  sphval study default --out reports/runs   then: sphval report reports/runs
  sphval regress                            settling curves against the stored references

exit codes: 0 ok, 1 unstable run or failed check (outputs still written; run --strict:
also a warning or a failed pass criterion), 2 bad input (one line on stderr naming the
file, the key and what is allowed), 130 interrupted by Ctrl-C (outputs so far written).
Help of a command: sphval COMMAND --help."""

#: default output folder of ``sphval run`` (under the working directory)
RUN_OUT = "runs/<scene name>"


def _format_default(value: Any) -> str:
    """A case parameter's default as it is written after ``--set name=``."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "(unset)"
    if isinstance(value, list | tuple):
        return ",".join(_format_default(v) for v in value)
    return f"{value:g}" if isinstance(value, float) else str(value)


def case_parameters_help() -> str:
    """Plain-text list of every built-in case's parameters: name, default and what it is
    (with its unit), from the case's ``DEFAULTS`` and ``PARAM_DOC``."""
    from sphval.cases import get_case

    lines = ["case parameters (--set NAME=VALUE): name, default, meaning (unit)"]
    for name in builtin_cases():
        try:
            case = get_case(name)
        except KeyError:
            continue  # a plain scene file: only scene keys
        if case.make_scene is None or not case.defaults:
            lines.append(f"  {name}: no case parameters; override scene keys "
                         f"(sphval/scenes/{name}.toml) with --set section.key=value")
            continue
        docs = getattr(sys.modules.get(case.make_scene.__module__), "PARAM_DOC", {})
        lines.append(f"  {name}:")
        for key, default in case.defaults.items():
            lines.append(f"    {key:18s} {_format_default(default):16s} {docs.get(key, '')}")
    lines.append("  other built-in scenes (hard-*, ...): scene keys only, --set section.key=value")
    lines.append(f"default --out: {RUN_OUT} (the scene's [scene] name; the folder holds "
                 "summary.json, timeseries.csv, ...)")
    return "\n".join(lines)


def parser() -> argparse.ArgumentParser:
    """The argument parser of the ``sphval`` command."""
    from sphval import __version__

    p = argparse.ArgumentParser(prog="sphval", description=DESCRIPTION, epilog=EPILOG,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"sphval {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    sub.add_parser("cases", help="list the built-in cases").set_defaults(func=cmd_cases)
    for name, func, helptext in (("check", cmd_check, "show what a run will do"),
                                 ("run", cmd_run, "run a scene or case")):
        extra: dict[str, Any] = {}
        if name == "run":
            extra = {"epilog": case_parameters_help(),
                     "formatter_class": argparse.RawDescriptionHelpFormatter,
                     "description": "Run a scene file or built-in case (sphval cases) and "
                     f"write its outputs to --out (default {RUN_OUT})."}
        q = sub.add_parser(name, help=helptext, **extra)
        q.add_argument("scene", help="scene file or built-in case name")
        q.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                       help="override a scene key (dotted path) or case parameter")
        q.add_argument("--threads", type=int, default=None,
                       help="OpenMP threads (default: SPHVAL_THREADS, else OMP_NUM_THREADS, "
                       "else one per usable core)")
        q.set_defaults(func=func)
        if name == "run":
            q.add_argument("--out", default=None, help=f"output directory (default {RUN_OUT})")
            q.add_argument("--vtk", action="store_true", help="also write VTK PolyData (the "
                           "snapshots, or the final state when no snapshot time was "
                           "reached)")
            q.add_argument("--overwrite", action="store_true",
                           help="reuse a non-empty --out: the earlier run's files are "
                           "removed first (refused without it)")
            q.add_argument("--strict", action="store_true",
                           help="exit 1 when a warning was printed or the case's pass "
                           "criterion failed")
            q.add_argument("--quiet", action="store_true", help="no progress bar or lines")
            q.add_argument("--progress", action="store_true",
                           help="a plain progress line every few seconds even on a terminal "
                           "(default: a bar on a terminal, the lines otherwise)")
            q.add_argument("--checkpoint-interval", type=float, default=None, metavar="T",
                           help="write the full state to OUT/checkpoint.h5 every T s of "
                           "simulated time and at the end (temporary file, atomic rename)")
            q.add_argument("--restart", default=None, metavar="FILE",
                           help="continue from a checkpoint of the same scene, bit for bit "
                           "(--set t_end=... extends the run); --out may be the folder of "
                           "the checkpoint: its earlier files are replaced")
    r = sub.add_parser("report", help="render the HTML report of a study folder (runs nothing)")
    r.add_argument("study", help="study folder (sphval study default --out DIR, or a sweep)")
    r.add_argument("--out", default="reports", help="output directory")
    r.set_defaults(func=cmd_report)
    y = sub.add_parser("study", help="run a study into a folder (default: what the report "
                       "shows)")
    y.add_argument("name", choices=("default",), help="the study")
    y.add_argument("--out", default="reports/runs", help="output directory")
    y.add_argument("--full", action="store_true", help="full-resolution validations")
    y.add_argument("--reduced", action="store_true",
                   help="a small job (40 rows, 1.5 s, no curtain, quick stability grid): "
                   "the example report")
    y.add_argument("--workers", type=int, default=None, help="local worker processes")
    y.add_argument("--scheduler", default=None, help="Dask scheduler address (the sweep)")
    y.set_defaults(func=cmd_study)
    d = sub.add_parser("hard", help="run the hard cases (docs/model.md §10) and print outcomes")
    d.add_argument("names", nargs="*", help="cases (default: all)")
    d.add_argument("--full", action="store_true", help="the long versions")
    d.add_argument("--threads", type=int, default=1, help="OpenMP threads")
    d.set_defaults(func=cmd_hard)
    w = sub.add_parser("sweep", help="run a parameter sweep")
    w.add_argument("case", nargs="?", default=None, help="case (default: sedimentation)")
    w.add_argument("--grid", action="append", default=[], metavar="KEY=V1,V2,...")
    w.add_argument("--out", default="sweeps/default", help="output directory")
    w.add_argument("--scheduler", default=None, help="Dask scheduler address")
    w.add_argument("--workers", type=int, default=None, help="local worker processes")
    w.add_argument("--full", action="store_true", help="include the 400-row rung")
    w.set_defaults(func=cmd_sweep)
    g = sub.add_parser("regress", help="settling-curve regression against reference_data/")
    g.add_argument("--update", action="store_true",
                   help="measure the spreads and regenerate the references deliberately")
    g.set_defaults(func=cmd_regress)
    b = sub.add_parser("stability", help="stability map of explicit and implicit drag "
                       "(dt/t_rel against theta_D)")
    b.add_argument("--out", default="reports/stability", help="output directory")
    b.add_argument("--quick", action="store_true", help="a coarse grid (seconds)")
    b.add_argument("--update-reference", action="store_true",
                   help="also store the map in reference_data/stability/ (deliberately)")
    b.add_argument("--workers", type=int, default=None, help="local worker processes")
    b.set_defaults(func=cmd_stability)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``sphval`` command."""
    args = parser().parse_args(argv)
    args.command_line = shlex.join(["sphval", *(sys.argv[1:] if argv is None else argv)])
    try:
        return int(args.func(args))
    except KeyboardInterrupt:
        print("sphval: interrupted (Ctrl-C); a run folder being written is left marked "
              "RUNNING (incomplete)", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (SceneError, SphvalError) as exc:
        print(f"sphval: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (ValueError, ArithmeticError, RuntimeError, IndexError) as exc:
        # values that pass the schema ranges but break a numerical step of the set-up
        msg = " ".join(str(exc).split())
        print(f"sphval: bad input: {type(exc).__name__} while preparing the run: {msg} "
              "(check the magnitudes of the scene's values)", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
