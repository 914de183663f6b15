"""Regression of settling curves: did a change to the code move the physics?

The reference runs are the sedimentation variants of the default sweep at a resolution that
runs in seconds (:data:`RUNS`).  Each run's curve v_dust(t) (and θ_min, kinetic energy) is
resampled from the per-step diagnostics onto a fixed time grid, so a curve does not depend
on the output schedule.  The references live in ``reference_data/regression/``;
:func:`compare_run` recomputes one and compares it with the tolerances of
``metadata.json`` (``sphval regress`` runs it for every reference, and so does
``tests/test_regression.py``).  ``sphval regress --update`` first measures the spreads the
tolerances are built from (:func:`measure`: 1 against 2 threads with the pair passes'
parallel threshold lowered to 0 so that they really split, the native (-march=native)
build against a portable one (SPHVAL_PORTABLE=1, baseline x86-64: another vector width of
the ``omp simd`` reductions), -O3 against -O2, and a 1e-12 relative perturbation of the
initial positions) and then regenerates the references deliberately (the change shows in
review as a data diff).  ``sphval regress --measure`` re-measures the spreads and rewrites
metadata.json only; ``python -m sphval.studies.regress --portable`` (``make
regress-portable``) runs the comparison with a portable build of the core.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from sphval import __version__
from sphval.api import prepare
from sphval.cases import get_case
from sphval.core import DUST, LIQUID
from sphval.model import build
from sphval.model.refdata import reference_dir
from sphval.run import run_scene

ROOT = Path(__file__).resolve().parents[2]
REFERENCE_DIR = reference_dir("regression")
BASE: dict[str, Any] = {"rows": 40, "t_end": 1.5, "output_interval": 0.01}
RUNS: dict[str, dict[str, Any]] = {
    "constant-mass_s32": {"variant": "constant-mass"},
    "variable-mass_s32": {"variant": "variable-mass"},
    "closed-box_s32": {"variant": "closed-box"},
    "theta-summation_s32": {"variant": "theta-summation"},
    "constant-mass_s16": {"variant": "constant-mass", "sound_speed": 16.0},
    "constant-mass_s64": {"variant": "constant-mass", "sound_speed": 64.0},
    "constant-mass_s128": {"variant": "constant-mass", "sound_speed": 128.0},
    # the consistent coupling form (issue 13, docs/model.md §2.11): free surface and lid
    "constant-mass_s32_consistent": {"variant": "constant-mass", "coupling_form": "consistent"},
    "closed-box_s32_consistent": {"variant": "closed-box", "coupling_form": "consistent"},
    # 3D (issue 18): the one-column prism periodic in x and z (docs/model.md §4.3), at the
    # C_cfl = 0.25 it was recorded with (the 3D default is 0.125 since the lattice-scale
    # liquid mode of docs/model.md §7.2 grows after ~3 s at 0.25; these 1.5 s are before it)
    "constant-mass_s32_3d": {"variant": "constant-mass", "dim": 3, "cfl": 0.25},
}
GRID = np.round(np.arange(0.0, BASE["t_end"] + 1e-9, 0.005), 6)
CURVE_COLUMNS = ("v_dust", "theta_min", "ekin_liquid")
METRIC_KEYS = ("v_dust_mean", "rel_error", "oscillation_amplitude")
#: safety factor on the largest measured spread, and the floor of the absolute tolerance
SAFETY, FLOOR = 10.0, 1e-12


def reference_run(name: str, *, threads: int = 1, perturb: float = 0.0,
                  par_threshold: int | None = None,
                  split: list[int] | None = None) -> tuple[pd.DataFrame, dict[str, float]]:
    """Run one reference case; returns (curve on :data:`GRID`, metrics).  ``perturb``
    multiplies every initial particle position by (1 + perturb * u), u uniform in [-1, 1]
    from a fixed seed; ``par_threshold`` sets the targets per pair pass above which the
    passes run on ``threads`` threads (the runs have ~40 liquid particles, far below the
    default 256); ``split`` (a list) receives the number of passes that ran split."""
    scene = prepare("sedimentation", {**BASE, **RUNS[name]})
    built = build(scene, threads)
    if par_threshold is not None:
        built.sim.par_threshold = par_threshold
    if perturb:
        rng = np.random.default_rng(12345)
        for ph in (LIQUID, DUST):
            for ax in ("x", "y"):
                v = built.sim.get(ph, ax)
                built.sim.set(ph, ax, v * (1 + perturb * rng.uniform(-1, 1, v.size)))
    case = get_case("sedimentation")
    result = run_scene(scene, threads=threads, probes=case.probes(scene), built=built)
    if result.summary["status"] != "ok":
        raise RuntimeError(f"reference run {name} failed: {result.summary['reason']}")
    if split is not None:
        split.append(built.sim.split_passes())
    steps = result.steps
    t = np.concatenate([[0.0], steps["t"].to_numpy()])
    curve = pd.DataFrame({"t": GRID})
    first = result.timeseries.iloc[0]
    for col in CURVE_COLUMNS:
        y0 = {"v_dust": first.get("v_dust", 0.0), "theta_min": first.get("theta_min", 1.0),
              "ekin_liquid": first.get("ekin_liquid", 0.0)}[col]
        y = np.concatenate([[y0], steps[col].to_numpy()])
        curve[col] = np.interp(GRID, t, y)
    metrics = case.analyse(result)
    return curve, {k: float(metrics[k]) for k in METRIC_KEYS}


def _metadata_path() -> Path:
    return REFERENCE_DIR / "metadata.json"


def load_metadata() -> dict[str, Any]:
    """Parameters, version, date and tolerances of the references."""
    return json.loads(_metadata_path().read_text())


def _spread(a: pd.DataFrame, b: pd.DataFrame) -> dict[str, float]:
    return {c: float(np.max(np.abs(a[c].to_numpy() - b[c].to_numpy()))) for c in CURVE_COLUMNS}


def _build_variant(where: Path, *, opt: str | None = None, portable: bool = False) -> Path:
    """Compile another build of the core into ``where`` (``opt``: the optimisation level;
    ``portable``: SPHVAL_PORTABLE=1, no -march=native); returns the .so."""
    env = {**os.environ, "SPHVAL_ABS_PATHS": "1"}
    env.pop("SPHVAL_OPT", None)
    env.pop("SPHVAL_PORTABLE", None)
    if opt:
        env["SPHVAL_OPT"] = opt
    if portable:
        env["SPHVAL_PORTABLE"] = "1"
    code = ("import sys, runpy; sys.argv = ['x']; "
            f"ns = runpy.run_path({str(ROOT / 'sphval' / '_build.py')!r}); "
            f"ns['ffibuilder'].compile(tmpdir={str(where)!r})")
    subprocess.run([sys.executable, "-c", code], check=True, env=env, cwd=ROOT,
                   capture_output=True)
    found = sorted(where.rglob("_core*.so"))
    if not found:
        raise RuntimeError(f"the build in {where} produced no module")
    return found[0]


def _build_opt(level: str, where: Path) -> Path:
    """Compile the core at another optimisation level into ``where``; returns the .so."""
    return _build_variant(where, opt=level)


_INJECT = """
import importlib.util, sys
spec = importlib.util.spec_from_file_location("sphval._core", {so!r})
mod = importlib.util.module_from_spec(spec); spec.loader.exec_module(mod)
sys.modules["sphval._core"] = mod
import sphval.core
assert sphval.core.lib is mod.lib, "the alternative build was not used"
"""


def _run_with_module(so: Path, names: list[str]) -> dict[str, pd.DataFrame]:
    """Reference curves computed with another build of the core (in a subprocess)."""
    code = _INJECT.format(so=str(so)) + f"""
import json
from sphval.studies import regress
out = {{n: regress.reference_run(n)[0].to_dict("list") for n in {names!r}}}
print(json.dumps(out))
"""
    res = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                         text=True, cwd=ROOT)
    data = json.loads(res.stdout.strip().splitlines()[-1])
    return {n: pd.DataFrame(v) for n, v in data.items()}


def measure(names: list[str] | None = None, opt_level: str = "-O2") -> dict[str, Any]:
    """Spreads of every reference curve under the four perturbations, and the tolerances
    (SAFETY x the largest spread of each column, at least FLOOR x the column's scale).

    The thread spread is measured with the parallel threshold at 0 (every pair pass split
    over the two threads; the number of split passes is recorded, it must be > 0), the
    build spread between this (native, unless SPHVAL_PORTABLE=1 built it) module and a
    portable build, and between -O3 and ``opt_level``."""
    names = names or list(RUNS)
    base = {n: reference_run(n, threads=1)[0] for n in names}
    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        so = _build_variant(Path(tmp) / "opt", opt=opt_level)
        other = _run_with_module(so, names)
        so_p = _build_variant(Path(tmp) / "portable", portable=True)
        portable = _run_with_module(so_p, names)
    for n in names:
        split: list[int] = []
        two = reference_run(n, threads=2, par_threshold=0, split=split)[0]
        if split[0] == 0:
            raise RuntimeError(f"{n}: no pair pass ran on two threads")
        sp = {"threads_1_vs_2": _spread(base[n], two),
              "portable_vs_native": _spread(base[n], portable[n]),
              f"opt_O3_vs_{opt_level.lstrip('-')}": _spread(base[n], other[n]),
              "perturb_1e-12": _spread(base[n], reference_run(n, perturb=1e-12)[0])}
        tol = {}
        for c in CURVE_COLUMNS:
            scale = float(np.max(np.abs(base[n][c].to_numpy()))) or 1.0
            worst = max(v[c] for v in sp.values())
            tol[c] = max(SAFETY * worst, FLOOR * scale)
        out[n] = {"spreads": sp, "atol": tol, "split_passes_2_threads": split[0]}
    return out


def _machine() -> dict[str, str]:
    """The CPU the spreads were measured on (the native build's vector extensions)."""
    import platform

    flags = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("flags"):
                flags = " ".join(sorted(f for f in line.split(":", 1)[1].split()
                                        if f.startswith(("avx", "sse", "fma"))))
                break
    except OSError:
        pass
    return {"machine": platform.machine(), "vector_flags": flags}


def write_metadata(spreads: dict[str, Any]) -> None:
    """metadata.json: parameters, version, date and how each tolerance was set."""
    REFERENCE_DIR.mkdir(parents=True, exist_ok=True)
    meta = {
        "sphval_version": __version__,
        "date": _dt.date.today().isoformat(),
        "case": "sedimentation", "base_parameters": BASE, "runs": RUNS,
        "grid": {"start": 0.0, "stop": BASE["t_end"], "step": 0.005},
        "curve_columns": list(CURVE_COLUMNS), "metric_keys": list(METRIC_KEYS),
        "tolerance_rule": (f"per curve and column: atol = {SAFETY:g} x the largest of the "
                           "measured spreads (1 vs 2 threads with the pair passes' parallel "
                           "threshold at 0, so that they split: split_passes_2_threads > 0; "
                           "the -march=native build vs a portable SPHVAL_PORTABLE=1 build "
                           "(baseline x86-64); -O3 vs -O2 build; 1e-12 relative "
                           f"perturbation of the initial positions), at least {FLOOR:g} x the "
                           "column's largest magnitude; metrics: the same rule on the metric "
                           "spreads is covered by the curve tolerance (rtol 1e-6 of the "
                           "metric + the curve atol)"),
        "machine": _machine(),
        "measured": spreads,
    }
    _metadata_path().write_text(json.dumps(meta, indent=2) + "\n")


def curve_path(name: str) -> Path:
    """The stored reference curve of run ``name``."""
    return REFERENCE_DIR / f"{name}.csv"


def metrics_path(name: str) -> Path:
    """The stored reference metrics of run ``name``."""
    return REFERENCE_DIR / f"{name}_metrics.csv"


def write_reference(name: str, curve: pd.DataFrame, metrics: dict[str, float]) -> None:
    """Store the curve and metrics of run ``name`` (17 significant digits: exact)."""
    REFERENCE_DIR.mkdir(parents=True, exist_ok=True)
    curve.to_csv(curve_path(name), float_format="%.17g")
    pd.DataFrame([metrics]).to_csv(metrics_path(name), float_format="%.17g")


def metric_tolerance(metrics: dict[str, float], atol_v_dust: float) -> float:
    """Absolute tolerance of the metrics: they follow from the curve, so the curve's v_dust
    tolerance relative to |v_ref| plus a 1e-6 relative margin for the window average."""
    scale = abs(metrics["v_dust_mean"] / (1 + metrics["rel_error"])) or 1.0
    return atol_v_dust / scale + 1e-6


def compare(name: str, curve: pd.DataFrame, metrics: dict[str, float],
            meta: dict[str, Any] | None = None) -> list[str]:
    """Differences of a recomputed curve and its metrics from the stored reference beyond
    the tolerances of ``metadata.json`` (per column ``|new - ref| <= atol``, the time grid
    exact; metrics ``|new - ref| <= atol + 1e-6 |ref|``); an empty list: unchanged.  The
    first problem explains the largest move and saves a plot (:func:`explain`)."""
    meta = meta or load_metadata()
    atol = meta["measured"][name]["atol"]
    if not curve_path(name).exists():
        return [f"{name}: no reference curve {curve_path(name)} (sphval regress --update)"]
    ref = pd.read_csv(curve_path(name), index_col=0)
    problems = []
    if len(ref) != len(curve) or not np.array_equal(ref["t"].to_numpy(), curve["t"].to_numpy()):
        return [f"{name}: the time grid differs from the reference ({len(curve)} against "
                f"{len(ref)} points)"]
    for c in CURVE_COLUMNS:
        ok = np.isclose(curve[c].to_numpy(), ref[c].to_numpy(), rtol=0.0, atol=atol[c],
                        equal_nan=True)
        if not ok.all():
            problems.append(f"{name}: {c} outside its tolerance {atol[c]:.3g} at "
                            f"{int((~ok).sum())} of {ok.size} times")
    if problems:
        problems.insert(0, explain(name, curve, ref, atol))
    mref = pd.read_csv(metrics_path(name), index_col=0).iloc[0]
    mt = metric_tolerance(metrics, atol["v_dust"])
    for k in METRIC_KEYS:
        if not np.isclose(metrics[k], float(mref[k]), rtol=1e-6, atol=mt, equal_nan=True):
            problems.append(f"{name}: metric {k} = {metrics[k]:.10g} against {mref[k]:.10g} "
                            f"in the reference (tolerance {mt:.3g} + 1e-6 relative)")
    return problems


def explain(name: str, new: pd.DataFrame, ref: pd.DataFrame, atol: dict[str, float]) -> str:
    """One line on the largest move of a curve (column, time, size against its tolerance)
    and a plot of reference against new in ``reports/regression/``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    worst = []
    for c in CURVE_COLUMNS:
        d = (new[c] - ref[c]).abs()
        k = int(d.to_numpy().argmax())
        worst.append((d.iloc[k] / atol[c] if atol[c] else float("inf"), c, float(ref.t.iloc[k]),
                      float(d.iloc[k])))
    ratio, col, t, size = max(worst)
    out = Path("reports") / "regression"
    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(ref.t, ref[col], "k-", lw=1, label="reference")
    ax.plot(new.t, new[col], "r--", lw=1, label="new")
    ax.set_xlabel("t (s)")
    ax.set_ylabel(col)
    ax.set_title(f"{name}: {col}")
    ax.legend()
    fig.savefig(out / f"{name}_{col}.png", dpi=100)
    plt.close(fig)
    return (f"settling curve {name!r} moved: {col} changed by {size:.3g} at t = {t:.3f} s "
            f"({ratio:.3g} x its tolerance {atol[col]:.3g}); plot: "
            f"{out / f'{name}_{col}.png'}")


def compare_run(name: str, meta: dict[str, Any] | None = None) -> list[str]:
    """Recompute reference run ``name`` and :func:`compare` it with the stored one."""
    curve, metrics = reference_run(name)
    return compare(name, curve, metrics, meta)


def update() -> int:
    """Regenerate the references deliberately (``sphval regress --update``): measure the
    spreads, write metadata.json with the tolerances, then store every curve and its
    metrics; returns 0 when the stored references then compare clean."""
    write_metadata(measure())
    for name in RUNS:
        write_reference(name, *reference_run(name))
    return check()


def remeasure() -> int:
    """Re-measure the spreads and rewrite metadata.json (the stored curves stay); returns
    :func:`check` of the stored references with the new tolerances."""
    write_metadata(measure())
    return check()


def check() -> int:
    """Compare every reference run (``sphval regress``): prints one line per run and the
    problems; 0 when all are unchanged, 1 otherwise."""
    meta = load_metadata()
    failed = 0
    for name in RUNS:
        problems = compare_run(name, meta)
        failed += bool(problems)
        print(f"{name}: {'unchanged' if not problems else 'MOVED'}")
        for p in problems:
            print(f"  {p}")
    print(f"regress: {len(RUNS) - failed} of {len(RUNS)} settling curves unchanged")
    return 1 if failed else 0


def check_portable() -> int:
    """:func:`check` run with a portable build of the core (SPHVAL_PORTABLE=1, compiled
    into a temporary folder, loaded in a subprocess): the references and their
    tolerances must hold for a user whose CPU lacks this machine's vector extensions."""
    with tempfile.TemporaryDirectory() as tmp:
        so = _build_variant(Path(tmp), portable=True)
        code = _INJECT.format(so=str(so)) + f"""
from sphval.studies import regress
print("regress: with the portable build {so.name} (SPHVAL_PORTABLE=1)")
raise SystemExit(regress.check())
"""
        return subprocess.run([sys.executable, "-c", code], cwd=ROOT).returncode


if __name__ == "__main__":  # pragma: no cover - make regress-portable
    import argparse

    ap = argparse.ArgumentParser(description="settling-curve regression")
    ap.add_argument("--portable", action="store_true",
                    help="compare with a portable (SPHVAL_PORTABLE=1) build of the core")
    ap.add_argument("--measure", action="store_true",
                    help="re-measure the spreads and rewrite metadata.json only")
    a = ap.parse_args()
    raise SystemExit(check_portable() if a.portable else remeasure() if a.measure else check())
