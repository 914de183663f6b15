"""Report part 12: the reference paper's open question (issue 13) — why the settling velocity
oscillates, and the coupling form in which it does not.

The reference paper ends with "hard to explain oscillations in dust settling velocity".  The
part reads, from the study folder only (it runs nothing):

* ``open_question/lattice.csv`` and ``open_question/prediction.json`` of
  :mod:`sphval.studies.open_question` (the frozen-lattice experiment: buoyancy and drag of
  a dust layer moved through a frozen hydrostatic liquid, against the dust's offset from
  the liquid rows, and the oscillation they predict) — 12a, the cause;
* the sedimentation runs of the default study with the paper's coupling form and with
  ``coupling_form = "consistent"`` (docs/model.md §2.11): the four variants (12c, the fix),
  the random-row-offset control ``row_jitter = 0.5`` (12b), the resolution ladder (12d);
* the sand curtain at θ_D = 0.0176 with both forms (12e);

and ends with a conclusion in plain words whose numbers all come from those files (12f).
Each piece whose files are missing is one line naming them.
"""

from __future__ import annotations

import html
import itertools
import json
import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.ticker import FixedLocator, FuncFormatter, LogLocator, NullFormatter

from sphval.cases.sedimentation import DEFAULTS as SED_DEFAULTS
from sphval.report import curtain
from sphval.report.costs import find_benchmarks, read_benchmarks, read_coupling_cost
from sphval.report.figures import save_figure, settling_figure
from sphval.report.folder import VARIANTS, Check, Folder
from sphval.report.markup import section, table, unavailable
from sphval.report.runs import Loaded
from sphval.studies.default import OPEN_QUESTION_DIR
from sphval.studies.open_question import LATTICE_FILE, PREDICTION_FILE

FORMS = ("paper", "consistent")
#: the two columns of the frozen-lattice experiment: variant -> how the part names it
COLUMNS = {"constant-mass": "free surface", "closed-box": "lid"}
#: the issue's targets for the consistent form (issue 13, item 3)
AMPLITUDE_TARGET = 0.01   # oscillation amplitude <= 1 % of |v_ref|
MEAN_TARGET = 0.01        # |mean v_dust / v_ref - 1| <= 1 %
#: a dominant period within this fraction of dr/|v_D| counts as the lattice-passing period
PERIOD_MATCH = 0.10
JITTER = 0.5
#: the curtain run of 12e
CURTAIN_THETA = 0.0176

T0 = "12. The reference paper's open question"
T_CAUSE = "12a. The cause, measured on a frozen lattice"
T_CONTROL = "12b. The control: dust rows at random offsets"
T_FIX = "12c. The fix: the consistent coupling form at the defaults"
T_LADDER = "12d. The resolution ladder with both forms"
T_CURTAIN = "12e. The sand curtain with both forms (θ_D = 0.0176)"
T_END = "12f. Conclusion"

FORM_LABEL = {"paper": "paper's", "consistent": "consistent"}


def _pct(x: float, digits: int = 2) -> str:
    return f"{100 * x:.{digits}f} %" if isinstance(x, float | int) and math.isfinite(x) \
        else "n/a"


def _num(x: Any, fmt: str = ".3g") -> str:
    return format(float(x), fmt) if isinstance(x, float | int) and math.isfinite(x) else "n/a"


def _metric(r: Loaded | None, key: str) -> float:
    """A run's metric as a float (NaN when the run is missing or did not finish)."""
    if r is None or r.summary.get("status") != "ok":
        return math.nan
    v = r.metrics.get(key, math.nan)
    return float(v) if isinstance(v, int | float) else math.nan


def _wall(r: Loaded | None) -> float:
    return math.nan if r is None else float(r.summary.get("wall_time_s", math.nan))


def _status(r: Loaded | None) -> str:
    """'ok', or the status and reason of a run that did not finish."""
    if r is None:
        return "not in this folder"
    s = r.summary
    return "ok" if s.get("status") == "ok" else f"{s.get('status')}: {s.get('reason')}"


def _table(rows: list[dict[str, Any]]) -> str:
    """:func:`table` of ``rows`` with a missing number shown as n/a."""
    clean = [{k: "n/a" if isinstance(v, float) and not math.isfinite(v) else v
              for k, v in r.items()} for r in rows]
    return table(clean, list(clean[0])) if clean else ""


def _size(r: Loaded | None) -> str:
    """'100 rows, 5 s' of a sedimentation run."""
    if r is None:
        return "n/a"
    p = r.scene.get("parameters", {})
    return f"{p.get('rows')} rows, {_num(p.get('t_end'), 'g')} s"


def _mark(ok: bool | None) -> str:
    return "n/a" if ok is None else ("yes" if ok else "NO")


def lattice_path(study_dir: Path) -> Path:
    """Where the study writes the frozen lattice's table."""
    return study_dir / OPEN_QUESTION_DIR / LATTICE_FILE


def prediction_path(study_dir: Path) -> Path:
    """Where the study writes the frozen lattice's prediction."""
    return study_dir / OPEN_QUESTION_DIR / PREDICTION_FILE


def observed_orders(n: list[float], e: list[float]) -> tuple[list[float], float]:
    """Observed orders of a quantity ``e`` falling with the resolution ``n`` (rows over H):
    between successive resolutions log(e1/e2)/log(n2/n1), and the least-squares order over
    all (minus the slope of log e against log n); NaN where a value is not positive or
    fewer than two remain."""
    pairs = sorted((a, b) for a, b in zip(n, e, strict=True))
    steps = []
    for (n1, e1), (n2, e2) in itertools.pairwise(pairs):
        ok = e1 > 0 and e2 > 0 and math.isfinite(e1) and math.isfinite(e2) and n2 > n1
        steps.append(math.log(e1 / e2) / math.log(n2 / n1) if ok else math.nan)
    good = [(a, b) for a, b in pairs if b > 0 and math.isfinite(b)]
    lsq = math.nan
    if len({a for a, _ in good}) >= 2:
        lsq = -float(np.polyfit(np.log([a for a, _ in good]), np.log([b for _, b in good]), 1)[0])
    return steps, lsq


class OpenQuestion:
    """The pieces of part 12 from one study folder, and the facts the conclusion quotes."""

    def __init__(self, f: Folder, out: Path, checks: list[Check]):
        self.f, self.out, self.checks = f, out, checks
        self.facts: dict[str, Any] = {}
        lp, pp = lattice_path(f.dir), prediction_path(f.dir)
        self.lattice = pd.read_csv(lp) if lp.is_file() else None
        self.prediction: dict[str, Any] | None = (json.loads(pp.read_text()) if pp.is_file()
                                                  else None)

    # -- the runs ---------------------------------------------------------------------
    def run(self, form: str, **want: Any) -> Loaded | None:
        """The sedimentation run of ``form`` with ``want`` (defaults otherwise)."""
        if form != "paper":
            want["coupling_form"] = form
        return self.f.sed(**want)

    def need(self, form: str, **want: Any) -> str:
        return self.f.need(**want, **({"coupling_form": form} if form != "paper" else {}))

    # -- the parts --------------------------------------------------------------------
    def parts(self) -> list[str]:
        """The HTML sections of part 12, in order."""
        intro = section(
            T0, None,
            "The reference paper closes with \"hard to explain oscillations in dust settling "
            "velocity\" (docs/model.md §4.6). sphval reproduces them: the mean dust velocity of "
            "the sedimentation column oscillates with the period Δr/|v_D| of the dust rows "
            "sliding past the liquid rows. The suspected cause is the paper's buoyancy sum "
            "D2 = −(1/ρ_D) Σ_b V_b p_b ∇W, which is not zero-order consistent: on a lattice it "
            "leaves a force proportional to the absolute pressure that changes sign with the "
            "dust's offset from the liquid rows. The consistent form (docs/model.md §2.11, "
            "<code>coupling_form = \"consistent\"</code>) uses p_b − p̃_i, p̃ the "
            "Shepard-interpolated liquid pressure at the dust, divides each component by the "
            "dust's first moment Σ_b V_b (r_b − r_i)_k ∂_k W (exact for a linear pressure), "
            "and gives the liquid the matching reaction; the liquid's own pressure term takes "
            "the difference form Σ_b V_b (p_b − p_a) ∇W where its kernel support is whole "
            "(§2.12). This part measures the cause on a "
            "frozen lattice (12a), runs the control of randomly offset dust rows (12b), "
            "compares both forms at the defaults (12c), over the resolution ladder (12d) and "
            "in the sand curtain (12e), and concludes (12f). Everything is read from this "
            f"folder (the frozen lattice from {OPEN_QUESTION_DIR}/, written by "
            "<code>sphval study default</code>).")
        return [intro, self.cause(), self.control(), self.fix(), self.ladder(),
                self.curtain_part(), self.conclusion()]

    def cause(self) -> str:
        """12a: the frozen-lattice figure, the modulation of each term and the predicted
        against the measured oscillation."""
        if self.lattice is None or self.prediction is None:
            missing = [str(p.relative_to(self.f.dir)) + " (the frozen-lattice experiment, "
                       "sphval.studies.open_question)"
                       for p in (lattice_path(self.f.dir), prediction_path(self.f.dir))
                       if not p.is_file()]
            return unavailable(T_CAUSE, missing)
        fig = lattice_figure(self.lattice, self.out)
        params = dict(self.prediction.get("params", {}))
        rows = int(params.get("rows", SED_DEFAULTS["rows"]))
        mod_rows, pred_rows = [], []
        missing: list[str] = []
        for variant, where in COLUMNS.items():
            rec = self.prediction["variants"].get(variant)
            if rec is None:
                continue
            mid, inner = rec["mid"], rec["interior"]
            lat = self.lattice[self.lattice["variant"] == variant]
            for form in FORMS:
                pm = mid["forms"].get(form)
                if pm is None:
                    continue
                pi = inner["forms"].get(form, {})
                g = lat[lat["form"] == form]
                mod_rows.append({
                    "column": where, "form": form,
                    "buoyancy modulation (m/s²)": pm["buoyancy"]["modulation"],
                    "drag modulation (m/s²)": pm["drag"]["modulation"],
                    "buoyancy: mean − exact (m/s²)": pm["buoyancy"]["mean_minus_exact"],
                    "drag: mean − exact (m/s²)": pm["drag"]["mean_minus_exact"],
                    "interior-mean buoyancy modulation (m/s²)":
                        pi.get("buoyancy", {}).get("modulation", math.nan),
                    "pressure rise of the running column (Pa)":
                        float(rec.get("pressure_rise", math.nan)),
                    "p at the middle row (Pa)": float(g["p_mid"].mean()) if len(g) else math.nan})
                b, d = (pm["buoyancy"]["predicted_amplitude"], pm["drag"]["predicted_amplitude"])
                run = self.run(form, variant=variant, rows=rows,
                               **{k: v for k, v in params.items() if k != "rows"})
                if run is None:
                    missing.append(self.need(form, variant=variant, rows=rows))
                amp, per = _metric(run, "oscillation_amplitude"), _metric(run,
                                                                          "oscillation_period")
                tot = pm["total"]["predicted_amplitude"]
                pred_rows.append({
                    "column": where, "form": form,
                    "predicted amplitude": _pct(tot),
                    "predicted (interior mean)": _pct(pi.get("total", {}).get(
                        "predicted_amplitude", math.nan)),
                    "buoyancy alone": _pct(b, 3), "drag alone": _pct(d, 3),
                    "buoyancy share": _pct(b / (b + d) if b + d > 0 else math.nan, 0),
                    "predicted period (s)": pm["total"]["predicted_period"],
                    "Δr/|v_D| (s)": mid["period_fundamental"],
                    "measured amplitude": _pct(amp), "measured period (s)": per,
                    "measured / predicted": amp / tot if tot > 0 else math.nan,
                    "run": _status(run)})
                self.facts[("cause", variant, form)] = {
                    "mod_b": pm["buoyancy"]["modulation"], "mod_d": pm["drag"]["modulation"],
                    "pred": tot, "pred_b": b, "pred_d": d,
                    "pred_period": pm["total"]["predicted_period"],
                    "amp": amp, "period": per, "t_s": mid["t_s"],
                    "p_mid": float(g["p_mid"].mean()) if len(g) else math.nan,
                    "rise": float(rec.get("pressure_rise", math.nan))}
                if form == "paper" and variant == "constant-mass":
                    self.checks.append(Check(
                        "open question: oscillation predicted from the frozen lattice "
                        "(paper's form, free surface)",
                        f"predicted {_pct(tot)}, measured {_pct(amp)} of |v_ref|",
                        "shown (no acceptance)", None, T_CAUSE))
        mid0 = self.prediction["variants"].get("constant-mass", {}).get("mid", {})
        caption = (
            "Frozen-lattice experiment (sphval.studies.open_question; case defaults"
            + (f" with {html.escape(json.dumps(params))}" if params else "")
            + f", {rows} rows): the liquid column held at its hydrostatic state (plus, where "
            "prediction.json records one, the uniform pressure rise of the running column "
            "measured from a short run: a lid traps the liquid the start transient "
            "compresses), the whole "
            "dust layer moved through it at the steady slip of §4.5 and evaluated, without "
            "advancing time, at 64 offsets of the dust rows from the liquid rows (units of "
            "Δr). Shown: the vertical buoyancy and drag accelerations of the middle dust row, "
            "paper's form (circles) and consistent form (squares), free surface (top) and "
            "lid (bottom); lines: the exact continuum values of the same state (buoyancy "
            "g(θ_L ρ_L(p) + θ_D ρ_D)/ρ_D of the mixture's hydrostatics, drag w/t_s). "
            "Modulation = (max − min)/2 over the offsets. The prediction treats the dust as a "
            "relaxing oscillator dv/dt = F(δ(t)) − v/t_s with δ advancing at |v_D|/Δr "
            f"(t_s = {_num(mid0.get('t_s'), '.4g')} s): each Fourier harmonic of F gives "
            "F_n t_s/√(1 + (ω_n t_s)²); predicted amplitude = the standard deviation of v over "
            "|v_ref| (the definition of the measured oscillation amplitude), predicted period "
            "that of the largest harmonic; each term alone is the same sum over its own "
            "harmonics, its share = its amplitude over the sum of both terms' amplitudes. "
            f"Measured: the free-running sedimentation run of the same form and column "
            f"({rows} rows, s = 32 m/s, settled window)."
            + (f" Not in this folder: {'; '.join(missing)}." if missing else ""))
        return section(T_CAUSE, fig, caption,
                       "<p>Modulation of each term on the frozen lattice (middle row):</p>"
                       + _table(mod_rows)
                       + "<p>Predicted against measured oscillation of v_dust:</p>"
                       + _table(pred_rows))

    def control(self) -> str:
        """12b: aligned against randomly offset dust rows, both forms."""
        cases = [(form, jit, self.run(form, **({"row_jitter": JITTER} if jit else {})))
                 for form in FORMS for jit in (False, True)]
        if all(r is None for form, jit, r in cases if jit):
            return unavailable(T_CONTROL, [self.need(form, row_jitter=JITTER)
                                           for form in FORMS])
        rows = []
        curves: dict[str, Loaded] = {}
        v_ref = math.nan
        for form, jit, r in cases:
            label = f"{FORM_LABEL[form]} form, " + (f"rows offset ±{JITTER:g} Δr" if jit
                                                     else "aligned rows")
            fund = (r.summary["dr"] / abs(r.metrics["v_ref"])
                    if r is not None and r.metrics.get("v_ref") else math.nan)
            per = _metric(r, "oscillation_period")
            ratio = per / fund if fund > 0 else math.nan
            same = None if not math.isfinite(ratio) else abs(ratio - 1) <= PERIOD_MATCH
            rows.append({"form": form, "dust rows": "random offsets" if jit else "aligned",
                         "amplitude": _pct(_metric(r, "oscillation_amplitude")),
                         "period (s)": per, "Δr/|v_D| (s)": fund,
                         "period / (Δr/|v_D|)": ratio,
                         "period is Δr/|v_D| (±10 %)": _mark(same),
                         "rel. error": _pct(_metric(r, "rel_error")),
                         "wall (s)": _wall(r), "run": _status(r)})
            self.facts[("control", form, jit)] = {
                "amp": _metric(r, "oscillation_amplitude"), "period": per, "same": same}
            if r is not None:
                curves[label] = r
                v_ref = float(r.metrics.get("v_ref", math.nan))
        fig = settling_figure(curves, v_ref, self.out, "oq_control.png",
                              "aligned and randomly offset dust rows")
        missing = [self.need(form, **({"row_jitter": JITTER} if jit else {}))
                   for form, jit, r in cases if r is None]
        return section(
            T_CONTROL, fig,
            "The control of docs/model.md §4.6: the dust rows of the constant-mass column "
            f"(s = 32 m/s, {self.f.base_rows} rows) each shifted vertically by a random "
            f"offset, uniform in [−{JITTER:g}, {JITTER:g}] Δr (seed 1; "
            "<code>row_jitter = 0.5</code>), beside the aligned rows, both coupling forms. "
            "With random offsets the rows no longer pass the liquid rows together, so a "
            "lattice force should stop adding up coherently: the oscillation should fall and "
            "lose the period Δr/|v_D|. Period: the largest Fourier mode of v_dust over the "
            "settled window (a window of a few periods resolves it coarsely)."
            + (f" Not in this folder: {'; '.join(missing)}." if missing else ""),
            _table(rows))

    def fix(self) -> str:
        """12c: both forms at the defaults, four variants, against the issue's targets."""
        runs = {(v, form): self.run(form, variant=v) for v in VARIANTS for form in FORMS}
        if all(runs[(v, "consistent")] is None for v in VARIANTS):
            return unavailable(T_FIX, [self.need("consistent", variant=v) for v in VARIANTS])
        rows = []
        for v in VARIANTS:
            wall_p = _wall(runs[(v, "paper")])
            for form in FORMS:
                r = runs[(v, form)]
                err, amp = _metric(r, "rel_error"), _metric(r, "oscillation_amplitude")
                ok_mean = None if not math.isfinite(err) else abs(err) <= MEAN_TARGET
                ok_amp = None if not math.isfinite(amp) else amp <= AMPLITUDE_TARGET
                rows.append({"variant": v, "form": form,
                             "mean v_dust (m/s)": _metric(r, "v_dust_mean"),
                             "rel. error": _pct(err), "|mean| ≤ 1 %": _mark(ok_mean),
                             "amplitude": _pct(amp), "amplitude ≤ 1 %": _mark(ok_amp),
                             "period (s)": _metric(r, "oscillation_period"),
                             "wall (s)": _wall(r),
                             "wall / paper's": (_wall(r) / wall_p if form == "consistent"
                                                and wall_p > 0 else math.nan),
                             "run": _status(r)})
                self.facts[("fix", v, form)] = {"err": err, "amp": amp, "wall": _wall(r),
                                                "period": _metric(r, "oscillation_period")}
                if form == "consistent":
                    self.checks.append(Check(
                        f"open question: consistent form, {v} ({_size(r)}): oscillation "
                        "amplitude",
                        _pct(amp), f"≤ {AMPLITUDE_TARGET:.0%} of |v_ref| (issue 13)",
                        ok_amp if ok_amp is not None else False, T_FIX))
                    self.checks.append(Check(
                        f"open question: consistent form, {v} ({_size(r)}): mean settling "
                        "velocity",
                        f"rel. error {_pct(err)}", f"|rel. error| ≤ {MEAN_TARGET:.0%}",
                        ok_mean if ok_mean is not None else False, T_FIX))
        lid_lines = []
        for form in FORMS:
            a_free = self.facts[("fix", "constant-mass", form)]["amp"]
            a_lid = self.facts[("fix", "closed-box", form)]["amp"]
            ok = (None if not (math.isfinite(a_free) and math.isfinite(a_lid))
                  else a_lid <= a_free)
            self.facts[("lid", form)] = ok
            lid_lines.append(f"{FORM_LABEL[form]} form: lid {_pct(a_lid)} against free "
                             f"surface {_pct(a_free)} — "
                             + {None: "not decidable (a run is missing)",
                                True: "the lid is no worse", False: "the lid is worse"}[ok])
            if form == "consistent":
                self.checks.append(Check(
                    "open question: consistent form, lid no worse than free surface "
                    f"({_size(runs[('closed-box', form)])})",
                    f"amplitude {_pct(a_lid)} (closed box) against {_pct(a_free)} "
                    "(constant mass)", "closed-box amplitude ≤ constant-mass amplitude",
                    ok if ok is not None else False, T_FIX))
        ratios = [q["wall / paper's"] for q in rows if math.isfinite(q["wall / paper's"])]
        self.facts["wall_ratio"] = (min(ratios), max(ratios)) if ratios else None
        self.facts["fix_size"] = _size(next((r for (_, form), r in runs.items()
                                             if form == "consistent" and r is not None), None))
        curves = {f"{FORM_LABEL[form]} form, {COLUMNS[v]}": r
                  for v in COLUMNS for form in FORMS if (r := runs[(v, form)]) is not None}
        ref = next(iter(curves.values()))
        fig = settling_figure(curves, float(ref.metrics.get("v_ref", math.nan)), self.out,
                              "oq_fix.png", f"both coupling forms, {self.f.base_rows} rows")
        missing = [self.need(form, variant=v) for (v, form), r in runs.items() if r is None]
        return section(
            T_FIX, fig,
            "Mean dust velocity v_dust(t) of the sedimentation column (s = 32 m/s, "
            f"{self.f.base_rows} rows) with the reference paper's coupling and the consistent "
            "form, free surface (constant mass) and lid (closed box); the table gives all four "
            "variants. Targets of issue 13 for the consistent form: amplitude ≤ 1 % of "
            "|v_ref|, |mean error| ≤ 1 %, the lid no worse than the free surface "
            "(its amplitude not larger). Wall / paper's: the consistent run's wall time over "
            "the paper's run of the same variant (one thread each, runs of one sweep sharing "
            "the machine). " + "; ".join(lid_lines) + "."
            + (f" Not in this folder: {'; '.join(missing)}." if missing else ""),
            _table(rows))

    def ladder(self) -> str:
        """12d: the resolution ladder of both forms, observed orders of the mean error and
        of the amplitude."""
        ladders = {form: [r for n in self.f.ladder_rows(form)
                          if (r := self.run(form, rows=n)) is not None] for form in FORMS}
        if all(len(v) < 2 for v in ladders.values()):
            return unavailable(T_LADDER, [self.need(form, rows=n) for form in FORMS
                                          for n in (50, 100, 200)])
        rows, order_rows = [], []
        _, ax = plt.subplots(1, 2, figsize=(9, 3.6))
        for form in FORMS:
            lad = [r for r in ladders[form] if r.summary.get("status") == "ok"]
            ns = [int(r.scene["parameters"]["rows"]) for r in lad]
            err = [abs(_metric(r, "rel_error")) for r in lad]
            amp = [_metric(r, "oscillation_amplitude") for r in lad]
            st_e, lsq_e = observed_orders(ns, err)
            st_a, lsq_a = observed_orders(ns, amp)
            bounds = []
            for i, r in enumerate(lad):
                per = _metric(r, "oscillation_period")
                window = _metric(r, "window_end") - _metric(r, "window_start")
                bound = math.sqrt(2) * amp[i] * per / (math.pi * window)
                bounds.append(bound)
                rows.append({"form": form, "rows": ns[i], "|mean error|": _pct(err[i], 3),
                             "amplitude": _pct(amp[i], 3), "period (s)": per,
                             "oscillation's bound on the window mean": _pct(bound, 3),
                             "order of |mean error| from the previous rung":
                                 st_e[i - 1] if i else math.nan,
                             "order of the amplitude from the previous rung":
                                 st_a[i - 1] if i else math.nan,
                             "wall (s)": _wall(r)})
            order_rows.append({"form": form, "rows": ", ".join(map(str, ns)),
                               "least-squares order of |mean error|": lsq_e,
                               "least-squares order of the amplitude": lsq_a})
            self.facts[("ladder", form)] = {"rows": ns, "err": err, "amp": amp,
                                            "bound": bounds,
                                            "order_err": lsq_e, "order_amp": lsq_a,
                                            "steps_err": st_e}
            if ns:
                marker, colour = ("o", "C0") if form == "paper" else ("s", "C2")
                for a, y in ((ax[0], err), (ax[1], amp)):
                    a.loglog(ns, y, marker=marker, color=colour,
                             mfc="none" if form == "consistent" else colour,
                             label=f"{FORM_LABEL[form]} form")
            if form == "consistent" and math.isfinite(lsq_e):
                self.checks.append(Check(
                    "open question: consistent form, observed order of the mean error over "
                    "the resolution ladder", f"{lsq_e:.2f} (rows {', '.join(map(str, ns))})",
                    "shown (no acceptance)", None, T_LADDER))
        rungs = sorted({n for form in FORMS for n in self.facts[("ladder", form)]["rows"]})
        for a, lab in ((ax[0], "|mean v_dust − v_ref| / |v_ref|"),
                       (ax[1], "oscillation amplitude")):
            a.xaxis.set_major_locator(FixedLocator(rungs))
            a.xaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
            a.xaxis.set_minor_formatter(NullFormatter())
            a.yaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
            a.yaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{100 * v:.2g} %"))
            a.yaxis.set_minor_formatter(NullFormatter())
            a.set_xlabel("rows over H")
            a.set_ylabel(lab)
            a.legend(fontsize=7)
        fig = save_figure(self.out / "oq_ladder.png")
        have = {form: self.f.ladder_rows(form) for form in FORMS}
        missing = []
        for form, other in zip(FORMS, FORMS[::-1], strict=True):
            # a rung the other form has, or the default rungs when this form has fewer than 2
            want = have[other] if len(have[form]) >= 2 else [50, 100, 200]
            missing += [self.need(form, rows=n) for n in want if n not in have[form]]
        skipped = "" if not any(200 in have[f] and 400 not in have[f] for f in FORMS) else (
            " The 400-row rung is left to <code>sphval study default --full</code>.")
        return section(
            T_LADDER, fig,
            "Constant-mass column at s = 32 m/s, settled window of each run, both coupling "
            "forms (the paper's: filled circles; consistent: open squares). Observed order "
            "between successive resolutions n1 &lt; n2: log(e1/e2)/log(n2/n1); least-squares "
            "order: minus the slope of log e against log n over all rungs (a positive order: "
            "the quantity falls as the rows are refined). The oscillation's bound on the "
            "window mean: a sinusoid of standard deviation A (the amplitude) and period P "
            "moves the mean over a window T by at most √2·A·P/(π·T), so a mean error above it "
            "is not the oscillation's." + skipped
            + (f" Not in this folder: {'; '.join(missing)}." if missing else ""),
            _table(rows) + _table(order_rows))

    def curtain_part(self) -> str:
        """12e: the curtain at θ_D = 0.0176 with both forms, its late liquid noise and the
        observations of docs/model.md §5.4 side by side."""
        found: dict[str, Loaded] = {}
        for r in self.f.of_case("curtain"):
            p = r.scene.get("parameters", {})
            if (round(float(p.get("theta_d", math.nan)), 8) == CURTAIN_THETA
                    and p.get("density_diffusion") and p.get("l_over_h") == 64
                    and int(p.get("dim", 2)) == 2):
                found.setdefault(curtain.coupling_form(r), r)
        need = {"paper": f"curtain theta_d={CURTAIN_THETA:g}",
                "consistent": f"curtain theta_d={CURTAIN_THETA:g} coupling_form=consistent"}
        if any(form not in found for form in FORMS):
            return unavailable(T_CURTAIN, [need[form] for form in FORMS if form not in found])
        pr, cr = found["paper"], found["consistent"]
        ts = {form: found[form].timeseries for form in FORMS}

        def at(form: str, t: float, key: str) -> float:
            s = ts[form]
            if key not in s or s.empty:
                return math.nan
            return float(s[key].iloc[int(np.argmin(np.abs(s.t.to_numpy() - t)))])

        t_end = min(float(ts[f].t.iloc[-1]) for f in FORMS)
        quantities: list[tuple[str, Any]] = [
            ("status", lambda f: _status(found[f])),
            ("t reached (s)", lambda f: _num(found[f].summary.get("t_reached"), ".4g")),
            ("wall time (s)", lambda f: _num(_wall(found[f]), ".4g")),
            ("steps", lambda f: str(found[f].summary.get("steps"))),
        ]
        for t in (2.5, 5.0, t_end):
            quantities.append((f"max |u_L| at t = {t:.3g} s (m/s)",
                               lambda f, t=t: _num(at(f, t, "liquid_umax"), ".4g")))
        quantities += [
            ("largest max |u_L| over the run (m/s)",
             lambda f: _num(float(ts[f].liquid_umax.max()) if "liquid_umax" in ts[f]
                            else math.nan, ".4g")),
            ("gridded rms of u_L, late mean (m/s; metric liquid_urms_grid_late_mean)",
             lambda f: _num(found[f].metrics.get("liquid_urms_grid_late_mean"), ".4g")),
            ("gridded rms of u_L, mean over the second half (m/s)",
             lambda f: _num(curtain.late_rms(ts[f]) if "liquid_urms_grid" in ts[f]
                            else math.nan, ".4g")),
            ("symmetry error, late mean",
             lambda f: _num(found[f].metrics.get("symmetry_error_late_mean"), ".3g")),
            ("v_outer / v_middle, late mean",
             lambda f: _num(found[f].metrics.get("outer_middle_ratio_late_mean"), ".4g")),
            ("front speed (m/s)", lambda f: _num(found[f].metrics.get("front_speed"), ".4g")),
            ("dust mass error (kg/m)",
             lambda f: _num(found[f].metrics.get("dust_mass_error"), ".3g")),
        ]
        head = "<tr><th>quantity</th><th>paper's form</th><th>consistent form</th></tr>"
        body = "".join(f"<tr><td style='text-align:left'>{html.escape(name)}</td>"
                       + "".join(f"<td>{html.escape(fn(f))}</td>" for f in FORMS) + "</tr>"
                       for name, fn in quantities)
        table_html = f'<div class="wide"><table>{head}{body}</table></div>'
        obs = {}
        for form in FORMS:
            r = found[form]
            snaps = curtain.read_snapshots(r.folder)
            obs[form] = curtain.observations(r.scene["parameters"], r.timeseries, snaps,
                                             r.metrics)
        head = ("<tr><th>observed (docs/model.md §5.4)</th><th>paper's form</th>"
                "<th>consistent form</th></tr>")
        body = "".join(
            f"<tr><td style='text-align:left'>{html.escape(a['observation'])}</td>"
            f"<td style='text-align:left'>{html.escape(a['measured'])}</td>"
            f"<td style='text-align:left'>{html.escape(b['measured'])}</td></tr>"
            for a, b in zip(obs["paper"], obs["consistent"], strict=True))
        fig = curtain.breakdown_figure({f"{FORM_LABEL[f]} form": ts[f] for f in FORMS},
                                       self.out, "oq_curtain.png")
        wp, wc = _wall(pr), _wall(cr)
        self.facts["curtain"] = {
            "umax_end": {f: at(f, t_end, "liquid_umax") for f in FORMS},
            "rms": {f: float(found[f].metrics.get("liquid_urms_grid_late_mean", math.nan))
                    for f in FORMS}, "t_end": t_end, "wall_ratio": wc / wp if wp > 0 else math.nan}
        return section(
            T_CURTAIN, fig,
            "The sand curtain of part 7 (θ_D = 0.0176, L/h = 64, δ-SPH, PEC) with the "
            "reference paper's coupling and with the consistent form. Figure: the largest "
            "liquid speed (left) and the rms of the liquid velocity binned on cells of h "
            "(right) against time: the late noise of the liquid. Tables: the noise and the "
            "curtain's diagnostics, then each observation of the experiment with what each run "
            "measured. Consistent/paper wall time: "
            f"{_num(wc / wp if wp > 0 else math.nan, '.2f')}.",
            table_html + f'<div class="wide"><table>{head}{body}</table></div>')

    def bench_cost(self) -> str:
        """The per-step cost of the consistent form from ``make bench``: the interleaved
        comparison (``test_consistent_coupling_cost_interleaved``) when the file has it,
        else the ``+consistent-coupling`` row of the two-fluid block (part 11), or where to
        get it."""
        path = find_benchmarks(self.f.dir, self.out)
        if path is not None:
            inter = read_coupling_cost(path)
            if inter is not None:
                return (f"make bench measured {100 * (inter['ratio_median'] - 1):+.1f} % CPU "
                        f"time per step on the two-fluid block, interleaved with the paper's "
                        f"form (interquartile {100 * (inter['ratio_q1'] - 1):+.1f} to "
                        f"{100 * (inter['ratio_q3'] - 1):+.1f} %)")
            _, _, effects = read_benchmarks(path)
            row = next((r for r in effects if r.get("variant") == "+consistent-coupling"), None)
            base = next((r for r in effects if r.get("variant") == "all"), None)
            if row and base and base.get("step_s_median"):
                ratio = row["step_s_median"] / base["step_s_median"]
                return (f"make bench measured {100 * (ratio - 1):+.1f} % per step on the "
                        "two-fluid block, part 11")
        return ("the per-step cost is make bench's interleaved comparison, "
                "test_consistent_coupling_cost_interleaved")

    def conclusion(self) -> str:
        """12f: the conclusion in plain words, every number from the facts above."""
        fx = self.facts
        said: list[str] = []
        cp, cc = fx.get(("cause", "constant-mass", "paper")), fx.get(("cause", "constant-mass",
                                                                         "consistent"))
        lp = fx.get(("cause", "closed-box", "paper"))
        if cp is not None:
            s = (f"On a liquid lattice frozen at rest, the reference paper's buoyancy sum swings "
                 f"by ±{cp['mod_b']:.3g} m/s² as the dust rows slide past the liquid rows "
                 f"(free surface), the drag only by ±{cp['mod_d']:.2g} m/s². Filtered by the "
                 f"grains' relaxation time t_s = {cp['t_s']:.3g} s, this swing predicts an "
                 f"oscillation of the settling velocity of {_pct(cp['pred'])} of |v_ref| with "
                 f"period {cp['pred_period']:.3g} s; the buoyancy alone accounts for "
                 f"{_pct(cp['pred_b'])} and the drag alone for {_pct(cp['pred_d'], 3)}")
            share = cp["pred_b"] / (cp["pred_b"] + cp["pred_d"])
            if math.isfinite(cp["amp"]):
                ratio = cp["amp"] / cp["pred"]
                s += (f". The free-running column oscillates by {_pct(cp['amp'])} with period "
                      f"{cp['period']:.3g} s, {ratio:.2f} times the prediction")
                if share >= 0.9 and 0.5 <= ratio <= 2.0:
                    s += (": the oscillation is the buoyancy's lattice artefact, the drag's "
                          "share is minor")
            said.append(s + ".")
            if lp is not None:
                same = abs(lp["mod_b"] - cp["mod_b"]) <= 0.05 * cp["mod_b"]
                rise = (f"; the running closed column sits {lp['rise']:.3g} Pa above its "
                        f"hydrostatic start, the free one {cp['rise']:.2g} Pa"
                        if math.isfinite(lp["rise"]) and math.isfinite(cp["rise"]) else "")
                s = (f"With the lid the frozen lattice gives ±{lp['mod_b']:.3g} m/s² "
                     f"(mean pressure at the middle row {lp['p_mid']:.4g} Pa against "
                     f"{cp['p_mid']:.4g} Pa with the free surface{rise}")
                if same and abs(lp["p_mid"] - cp["p_mid"]) <= 0.01 * abs(cp["p_mid"]):
                    s += ": the lid adds no pressure to the frozen hydrostatic state"
                s += ")"
                if math.isfinite(lp["amp"]):
                    s += (f" and predicts {_pct(lp['pred'])}, while the closed box measures "
                          f"{_pct(lp['amp'])}")
                    if (same and math.isfinite(cp["amp"]) and lp["amp"] > 1.1 * cp["amp"]
                            and lp["amp"] > 1.1 * lp["pred"]):
                        s += (f" against {_pct(cp['amp'])} with the free surface: the lid's "
                              "larger oscillation is not in the frozen hydrostatic state")
                said.append(s + ".")
        if cc is not None:
            cut = cp is not None and cc["mod_b"] <= 0.1 * cp["mod_b"]
            s = (f"The consistent form {'removes' if cut else 'changes'} the swing: "
                 f"±{cc['mod_b']:.2g} m/s² of buoyancy on the same lattice, a predicted "
                 f"amplitude of {_pct(cc['pred'], 3)}")
            if math.isfinite(cc["amp"]):
                s += f" (measured {_pct(cc['amp'])})"
            said.append(s + ".")
        jp, jc = fx.get(("control", "paper", True)), fx.get(("control", "consistent", True))
        ap = fx.get(("control", "paper", False))
        if jp is not None and math.isfinite(jp["amp"]):
            s = (f"Dust rows at random offsets (±{JITTER:g} Δr) change the paper's amplitude "
                 f"from {_pct(ap['amp']) if ap else 'n/a'} to {_pct(jp['amp'])}, period "
                 f"{_num(jp['period'])} s, " + ("still" if jp["same"] else "no longer")
                 + " the lattice-passing period Δr/|v_D|")
            if jc is not None and math.isfinite(jc["amp"]):
                s += f"; with the consistent form they oscillate by {_pct(jc['amp'])}"
            said.append(s + ".")
        fixes = [(v, fx[("fix", v, "consistent")]) for v in VARIANTS
                 if ("fix", v, "consistent") in fx]
        if fixes:
            errs = [abs(q["err"]) for _, q in fixes]
            amps = [q["amp"] for _, q in fixes]
            bad = [v for v, q in fixes if not (abs(q["err"]) <= MEAN_TARGET
                                               and q["amp"] <= AMPLITUDE_TARGET)]
            s = (f"At {fx['fix_size']} (s = 32 m/s) the consistent form settles within "
                 f"{_pct(max(errs))} of "
                 f"v_ref with an amplitude of at most {_pct(max(amps))} over the "
                 f"{len(fixes)} variants: "
                 + ("every variant meets the targets (≤ 1 %)" if not bad else
                    f"the targets (≤ 1 %) are missed by {', '.join(bad)}"))
            lid = fx.get(("lid", "consistent"))
            if lid is not None:
                s += "; the lid is " + ("no worse than" if lid else "worse than") + \
                     " the free surface"
            if fx.get("wall_ratio"):
                lo, hi = fx["wall_ratio"]
                s += (f". Its runs here took {lo:.2f}–{hi:.2f} times the paper's wall time"
                      if hi - lo > 0.005 else
                      f". Its runs here took {lo:.2f} times the paper's wall time")
                s += (" (runs of one sweep that shared the machine, not a cost measurement: "
                      + self.bench_cost() + ")")
            said.append(s + ".")
        lad = {form: fx.get(("ladder", form)) for form in FORMS}
        if any(lad.values()):
            bits = [f"{FORM_LABEL[form]} form {q['order_err']:.2f} (rows "
                    f"{', '.join(map(str, q['rows']))})" for form, q in lad.items()
                    if q is not None and math.isfinite(q["order_err"])]
            if bits:
                said.append("Observed order of the mean error over the resolution ladder: "
                            + "; ".join(bits) + ".")
            q = lad.get("paper")
            if q is not None and q["rows"] and math.isfinite(q["bound"][-1]):
                e, b = q["err"][-1], q["bound"][-1]
                said.append(
                    f"At {q['rows'][-1]} rows the paper's form is off by {_pct(e, 3)} in the "
                    f"mean, while a sinusoid of its oscillation's amplitude and period moves "
                    f"the mean over its settled window by at most {_pct(b, 3)}: "
                    + ("the error is not the oscillation's." if e > 2 * b
                       else "the oscillation can account for it."))
        cur = fx.get("curtain")
        if cur is not None:
            u, r = cur["umax_end"], cur["rms"]
            said.append(
                f"In the sand curtain the consistent form gives a largest liquid speed of "
                f"{u['consistent']:.3g} m/s at t = {cur['t_end']:.3g} s against {u['paper']:.3g} "
                f"m/s, and a late gridded rms of {r['consistent']:.3g} against "
                f"{r['paper']:.3g} m/s (12e).")
        if not said:
            return unavailable(T_END, ["open_question/prediction.json", "the runs of 12b–12e"])
        return section(T_END, None, " ".join(said))


def lattice_figure(df: pd.DataFrame, out: Path) -> str:
    """Buoyancy and drag accelerations of the middle dust row against the offset, both
    forms, with the exact continuum values as lines; one row of panels per column (free
    surface, lid) present in ``df``."""
    variants = [v for v in COLUMNS if (df["variant"] == v).any()] or sorted(df["variant"].unique())
    fig, axes = plt.subplots(len(variants), 2, figsize=(10, 3.2 * len(variants)),
                             squeeze=False)
    style = {"paper": ("o", "C0", "paper's form (D2)"),
             "consistent": ("s", "C2", "consistent form (D2c)")}
    for row, variant in zip(axes, variants, strict=True):
        d = df[df["variant"] == variant]
        for ax, term, exact in ((row[0], "buoyancy", "buoyancy_exact_mid"),
                                (row[1], "drag", "drag_exact")):
            for form in FORMS:
                g = d[d["form"] == form].sort_values("offset")
                if g.empty:
                    continue
                m, c, lab = style[form]
                # open squares larger than the dots: where both forms agree (the drag)
                # each stays visible
                ax.plot(g["offset"], g[f"{term}_mid"], m, ms=6 if form == "consistent" else 3,
                        color=c, mfc="none" if form == "consistent" else c, label=lab)
            g = d.sort_values("offset").drop_duplicates("offset")
            ax.plot(g["offset"], g[exact], "k-", lw=1, label="exact (continuum)")
            ax.set_xlabel("offset of the dust rows from the liquid rows (Δr)")
            ax.set_ylabel(f"{term} a_y (m/s²)")
            ax.set_title(f"{COLUMNS.get(variant, variant)} ({variant}): {term}, middle row",
                         fontsize=9)
            ax.legend(fontsize=7)
    fig.suptitle("frozen hydrostatic liquid, dust at the steady slip", fontsize=9)
    return save_figure(out / "oq_lattice.png")


def open_question_parts(f: Folder, out: Path, checks: list[Check]) -> list[str]:
    """The sections of part 12 (module docstring) from the study folder of ``f``; adds
    the issue's targets to ``checks``."""
    return OpenQuestion(f, out, checks).parts()
