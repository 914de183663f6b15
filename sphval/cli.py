"""Command line: ``sphval cases | check | run | sweep | report | regress | stability``.

Exit codes: 0 ok, 1 unstable run (the summary is still written), 2 bad input.  Bad input
gets one line on stderr naming the file, the key, what is wrong and what is allowed.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from sphval import analytic
from sphval.api import prepare, run
from sphval.core import DUST, LIQUID, SphvalError
from sphval.scene import SceneError, build, builtin_cases, derive_effects, load_scene, parse_value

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


def check_report(scene: dict[str, Any], threads: int | None = None) -> dict[str, Any]:
    """What a run of this scene will do: effects, particle counts, h, dt and its limiting
    constraint, and warnings (physics.md §6.5 resolution criterion, §7.1 drag limit)."""
    b = build(scene, threads)
    lim = b.sim.dt_limits()
    names = ("cfl", "force", "viscosity", "drag")
    finite = {k: lim[k] for k in names if math.isfinite(lim[k])}
    limiting = min(finite, key=finite.get) if finite else "dt_max"
    warnings: list[str] = []
    s = scene
    has_dust = b.sim.count(DUST) > 0 or bool(s["sources"])
    if has_dust and s["effects"]["drag"] is not None:
        p = {"theta_d": _typical_theta_d(s)}
        drag = s["effects"]["drag"]
        try:
            sol = analytic.settling_velocity(
                theta_d=p["theta_d"], d_p=s["dust"]["grain_diameter"], rho_d=s["dust"]["rho"],
                rho_l=s["liquid"]["rho0"], mu=s["liquid"]["viscosity"], drag_law=drag["law"],
                k_const=drag["k"] if drag["law"] == "constant" else None)
            crit = b.h / (s["liquid"]["sound_speed"] * sol.t_s) if sol.t_s > 0 else 0.0
            if crit > 1:
                warnings.append(f"h / (s t_s) = {crit:.3g} > 1: the resolution criterion "
                                "h < s t_s is violated (physics.md §6.5), expect over-damped "
                                "coupled waves")
        except (ValueError, ArithmeticError, RuntimeError):
            pass  # no settling reference for these values: no resolution warning
        if limiting == "drag":
            warnings.append(f"explicit drag limits dt to {lim['drag']:.3g} s (acoustic limit "
                            f"{lim['cfl']:.3g} s): the stopping time is shorter than the "
                            "acoustic step")
    for i, src in enumerate(s["sources"]):
        v = src["velocity"] or [0.0] * s["domain"]["dim"]
        travel = abs(v[1]) * src["interval"]
        if travel < 0.3 * b.dr:
            warnings.append(f"sources.{i}: rows move {travel:.3g} m between injections, less "
                            f"than 0.3 dr = {0.3 * b.dr:.3g} m: rows would overlap")
        elif s["effects"]["drag"] is not None:
            # in water the rows slow to their settling speed within a few t_s and bunch up
            # (physics.md §5.3, §10 item 11)
            drag = s["effects"]["drag"]
            try:
                w = abs(analytic.settling_velocity(
                    theta_d=src["theta"], d_p=s["dust"]["grain_diameter"],
                    rho_d=s["dust"]["rho"], rho_l=s["liquid"]["rho0"],
                    mu=s["liquid"]["viscosity"], drag_law=drag["law"],
                    k_const=drag["k"] if drag["law"] == "constant" else None).v_dust)
            except (ValueError, ArithmeticError, RuntimeError):
                w = math.nan
            if w * src["interval"] < 0.3 * b.dr:
                warnings.append(f"sources.{i}: in the liquid the rows slow to the settling "
                                f"speed {w:.3g} m/s and are then {w * src['interval']:.3g} m "
                                f"apart, less than 0.3 dr = {0.3 * b.dr:.3g} m: rows would "
                                "overlap")
    return {
        "effects": derive_effects(s), "particles_liquid": b.sim.count(LIQUID),
        "particles_dust": b.sim.count(DUST), "h": b.h, "dr": b.dr, "dt": lim["dt"],
        "dt_limits": {k: lim[k] for k in names}, "dt_limited_by": limiting,
        "steps_estimate": s["numerics"]["t_end"] / lim["dt"] if lim["dt"] > 0 else math.inf,
        "warnings": warnings,
    }


def _typical_theta_d(s: dict[str, Any]) -> float:
    vals = [b["theta"] for b in s["blocks"] if b["phase"] == "dust"] + \
        [src["theta"] for src in s["sources"]]
    vals = [v for v in vals if v and v > 0]
    return float(max(vals)) if vals else 0.01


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


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, set | tuple):
        return list(o)
    return str(o)


def write_outputs(result: Any, out: Path, vtk: bool = False) -> None:
    """timeseries.csv, summary.json, profiles.csv and snapshots.h5 (+ .vtp); an unstable
    run also gets last_good.h5 (+ .vtp), the state at the start of the failing step."""
    out.mkdir(parents=True, exist_ok=True)
    result.timeseries.to_csv(out / "timeseries.csv", index=False)
    extra: dict[str, Any] = {}
    if getattr(result, "last_good", None) is not None:
        from sphval.output import write_hdf5, write_vtp

        t_good = float((result.fault or {}).get("t_good", result.summary["t_reached"]))
        lg = out / "last_good"
        write_hdf5(out / "last_good.h5", {t_good: result.last_good})
        if vtk:
            lg.mkdir(exist_ok=True)
            write_vtp(lg, {t_good: result.last_good})
        extra["last_good_state"] = "last_good.h5"
    summary = {**result.summary, **extra, "metrics": result.metrics,
               "counters": result.counters,
               "fault": result.fault, "scene": {k: v for k, v in result.scene.items()
                                                if not k.startswith("_")}}
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=_json_default))
    if result.profiles:
        import pandas as pd

        frames = [df.assign(t=t) for t, df in result.profiles.items()]
        pd.concat(frames).to_csv(out / "profiles.csv", index=False)
    if result.snapshots:
        from sphval.output import write_hdf5, write_vtp

        write_hdf5(out / "snapshots.h5", result.snapshots)
        if vtk:
            write_vtp(out, result.snapshots)


def cmd_run(args: argparse.Namespace) -> int:
    """Run a scene or case and write its outputs."""
    scene = prepare(args.scene, _overrides(args.set))
    result = run(scene, threads=args.threads, progress=not args.quiet, raise_unstable=False)
    out = Path(args.out or Path("runs") / scene["scene"]["name"])
    write_outputs(result, out, vtk=args.vtk)
    s = result.summary
    line = (f"{scene['scene']['name']}: {s['status']}, t = {s['t_reached']:.4g} s, "
            f"{s['steps']} steps, {s['wall_time_s']:.3g} s wall, "
            f"{s['particle_steps_per_s']:.3g} particle-steps/s -> {out}")
    print(line)
    for k, v in result.metrics.items():
        if isinstance(v, float):
            print(f"  {k:28s} {v:.6g}")
    if s["status"] != "ok":
        print(f"sphval: {s['reason']}", file=sys.stderr)
        return EXIT_UNSTABLE
    return EXIT_OK


def cmd_report(args: argparse.Namespace) -> int:
    """Write the HTML report (runs the default job unless a sweep directory is given)."""
    from sphval.report import make_report

    path = make_report(Path(args.out), sweep_dir=Path(args.sweep) if args.sweep else None,
                       full=args.full, threads=args.workers)
    print(f"report written: {path}")
    return EXIT_OK


def cmd_sweep(args: argparse.Namespace) -> int:
    """Run a sweep: the default matrix, or the Cartesian product of --grid values."""
    from sphval.sweep import default_runs, grid_runs, parse_grid, run_sweep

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
    return EXIT_OK


def cmd_regress(args: argparse.Namespace) -> int:
    """Compare the settling curves with reference_data/ (or regenerate them)."""
    from sphval import regress

    return regress.update() if args.update else regress.check()


def cmd_stability(args: argparse.Namespace) -> int:
    """Compute the drag stability map (sphval.stability) and write CSV, PNG and metadata;
    ``--update-reference`` also stores it in reference_data/stability/."""
    import time

    from sphval import stability as st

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


def parser() -> argparse.ArgumentParser:
    """The argument parser of the ``sphval`` command."""
    p = argparse.ArgumentParser(prog="sphval", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    sub.add_parser("cases", help="list the built-in cases").set_defaults(func=cmd_cases)
    for name, func, helptext in (("check", cmd_check, "show what a run will do"),
                                 ("run", cmd_run, "run a scene or case")):
        q = sub.add_parser(name, help=helptext)
        q.add_argument("scene", help="scene file or built-in case name")
        q.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                       help="override a scene key (dotted path) or case parameter")
        q.add_argument("--threads", type=int, default=None, help="OpenMP threads")
        q.set_defaults(func=func)
        if name == "run":
            q.add_argument("--out", default=None, help="output directory")
            q.add_argument("--vtk", action="store_true", help="also write VTK PolyData")
            q.add_argument("--quiet", action="store_true", help="no progress bar")
    r = sub.add_parser("report", help="write reports/index.html")
    r.add_argument("sweep", nargs="?", default=None, help="sweep directory (optional)")
    r.add_argument("--out", default="reports", help="output directory")
    r.add_argument("--full", action="store_true", help="full-resolution validations")
    r.add_argument("--workers", type=int, default=None,
                   help="local worker processes of the default sweep")
    r.set_defaults(func=cmd_report)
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
    b.add_argument("--out", default="stability", help="output directory")
    b.add_argument("--quick", action="store_true", help="a coarse grid (seconds)")
    b.add_argument("--update-reference", action="store_true",
                   help="also store the map in reference_data/stability/ (deliberately)")
    b.add_argument("--workers", type=int, default=None, help="local worker processes")
    b.set_defaults(func=cmd_stability)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``sphval`` command."""
    args = parser().parse_args(argv)
    try:
        return int(args.func(args))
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
