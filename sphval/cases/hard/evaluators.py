"""The evaluators of the hard cases (docs/model.md §10): each runs its case (and, where the
criterion is a comparison, the companion runs) and checks the criterion against
references that do not come from the simulation (free fall, the analytic settling
velocities of docs/model.md §4.5 and §6.1, exact mass conservation, the domain box).

Checks named ``guard: ...`` assert what the core enforces by construction (the theta clamp,
deposition clipping dust at the wall and stopping it, exact mass of constant-mass runs,
walls reflecting liquid and the run stopping otherwise): they catch a broken guard, they do
not validate the physics.  Each case has at least one criterion the physics can fail; clamp
events and wall reflections are measured outcomes (values, gated where a count is
meaningful).

Nothing here loops over particles: every check is a numpy expression over whole fields,
evaluated between ``Simulation.advance`` calls.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from sphval import analytic
from sphval.api import prepare
from sphval.cases import get_case
from sphval.cases.hard.base import Evaluation
from sphval.cases.hard.signals import (
    chattering_index,
    d2_rms,
    outside,
    surface_level,
)
from sphval.check import check_report
from sphval.core import DIAG_COLUMNS, DUST, LIQUID, Simulation, UnstableError
from sphval.model import build, load_scene, validate
from sphval.run import Probe, RunResult, run_scene

G = analytic.G
#: chattering limit: step-band amplitude of v_dust (periods of 2-4 steps) over |v_ref|
CHATTER_MAX = 1e-3
#: largest fraction of steps at which the step-to-step change of v_dust changes sign
FLIP_RATE_MAX = 0.1
#: largest allowed growth of the step-band amplitude (last third over first third)
CHATTER_GROWTH_MAX = 2.0


def _run_case(scene: Mapping[str, Any], threads: int, extra: tuple[Probe, ...] = ()
              ) -> RunResult:
    """Run a prepared case scene with its case's probes plus ``extra`` and its metrics."""
    case = get_case(scene["scene"]["case"])
    result = run_scene(scene, threads=threads, probes=case.probes(dict(scene)) + extra)
    if result.summary["status"] == "ok":
        result.metrics = case.analyse(result)
    return result


def _finite(df: pd.DataFrame, cols: list[str]) -> bool:
    """All of ``cols`` finite in every row (v_dust only while some dust is suspended: it is
    the mean over suspended dust, NaN once all of it is deposited)."""
    cols = [c for c in cols if c in df]
    if not len(df):
        return False
    vals = df[cols].to_numpy()
    ok = np.isfinite(vals)
    if "v_dust" in cols and "n_dust" in df:
        ok[:, cols.index("v_dust")] |= df["n_dust"].to_numpy() == 0
    return bool(np.all(ok))


# ----------------------------------------------------------------------------- 1 stiff drag
def eval_stiff_drag(over: Mapping[str, Any], threads: int) -> Evaluation:
    """Fine silt with implicit drag: the acoustic dt, v_ref within 5 %."""
    scene = prepare("hard-stiff-drag", over)
    r = _run_case(scene, threads)
    m = r.metrics
    ok = r.summary["status"] == "ok"
    limits = set(r.steps["dt_limit"].unique()) if len(r.steps) else set()
    explicit = check_report(prepare("hard-stiff-drag", {**over, "drag_integration": "explicit"}),
                            threads=threads)
    err = float(m.get("rel_error", math.nan))
    checks = {"status ok": ok, "no NaN": _finite(r.timeseries, ["v_dust", "theta_min"]),
              "dt limited by CFL at every step": limits == {0.0},
              "|mean v_dust - v_ref| < 5 % |v_ref|": abs(err) < 0.05}
    values = {"rel_error": err, "v_ref": float(m.get("v_ref", math.nan)),
              "v_dust_mean": float(m.get("v_dust_mean", math.nan)),
              "steps": float(r.summary["steps"]),
              "explicit_steps_estimate": float(explicit["steps_estimate"]),
              "t_s": float(m.get("t_s", math.nan))}
    fig = (f"mean v_dust {values['v_dust_mean']:.4e} m/s vs v_ref {values['v_ref']:.4e} "
           f"({100 * err:+.2f} %); dt = CFL limit at all {r.summary['steps']} steps "
           f"(explicit drag: ~{explicit['steps_estimate']:.0f} steps)")
    return checks, values, fig, int(r.summary["steps"]), [r.summary["reason"]] if not ok else []


# ----------------------------------------------------------------------------- 2 switch
def branch_probe(layer_theta: float = 0.95) -> Probe:
    """Fraction of the layer's liquid particles (theta_L < layer_theta) on the Ergun branch
    (theta_L < 0.8), and how many liquid particles changed branch since the last sample."""
    state: dict[str, np.ndarray] = {}

    def probe(sim: Simulation, t: float) -> dict[str, float]:
        th = sim.get(LIQUID, "theta")
        ergun = th < 0.8
        layer = th < layer_theta
        prev = state.get("ergun")
        flips = float(np.sum(prev != ergun)) if prev is not None and prev.size == ergun.size \
            else 0.0
        state["ergun"] = ergun
        return {"ergun_fraction": float(ergun.sum() / max(layer.sum(), 1)),
                "branch_changes": flips}

    return probe


def eval_gidaspow_switch(over: Mapping[str, Any], threads: int) -> Evaluation:
    """Uniform and graded theta_D = 0.2 layers, blend off and on: no blow-up, no chattering,
    mean v_dust between the two branches' v_ref."""
    raw = load_scene("hard-gidaspow-switch")
    base = {**raw.get("parameters", {}), **over}
    td, spread = float(base["theta_d"]), float(base["theta_d_spread"])
    checks: dict[str, bool] = {}
    values: dict[str, float] = {}
    parts: list[str] = []
    steps = 0
    notes: list[str] = []
    for sp in (0.0, spread):
        lo_td, hi_td = td - sp, td + sp
        v_wy = analytic.settling_velocity(lo_td).v_dust  # theta_L >= 0.8: Wen-Yu
        v_er = analytic.settling_velocity(min(hi_td + 1e-9, 0.63)).v_dust  # Ergun
        fast, slow = min(v_wy, v_er), max(v_wy, v_er)
        for blend in (False, True):
            tag = f"{'graded' if sp else 'uniform'}{'+blend' if blend else ''}"
            scene = prepare("hard-gidaspow-switch", {**over, "theta_d_spread": sp,
                                                    "drag_blend": blend})
            r = _run_case(scene, threads, (branch_probe(),))
            steps += int(r.summary["steps"])
            ok = r.summary["status"] == "ok"
            if not ok:
                notes.append(f"{tag}: {r.summary['reason']}")
            m = r.metrics
            t0 = float(m.get("window_start", 0.0))
            st = r.steps[r.steps.t >= t0] if len(r.steps) else r.steps
            ref = abs(analytic.settling_velocity(td, blend=blend).v_dust)
            chat, flips, growth = chattering_index(st["v_dust"].to_numpy() if len(st) else
                                                   np.zeros(0), ref)
            mean = float(m.get("v_dust_mean", math.nan))
            ts = r.timeseries
            win = ts[ts.t >= t0]
            erg = float(win["ergun_fraction"].mean()) if "ergun_fraction" in win else math.nan
            changes = float(win["branch_changes"].mean()) if "branch_changes" in win else 0.0
            checks[f"{tag}: status ok, no NaN"] = ok and _finite(ts, ["v_dust", "theta_min"])
            checks[f"{tag}: step-band amplitude < {CHATTER_MAX:g} |v_ref|"] = chat < CHATTER_MAX
            checks[f"{tag}: flip rate < {FLIP_RATE_MAX:g}"] = flips < FLIP_RATE_MAX
            checks[f"{tag}: step-band amplitude not growing (x{CHATTER_GROWTH_MAX:g})"] = \
                growth <= CHATTER_GROWTH_MAX
            checks[f"{tag}: mean v_dust between Ergun and Wen-Yu v_ref"] = \
                1.05 * fast <= mean <= 0.95 * slow
            values.update({f"{tag}_chatter": chat, f"{tag}_chatter_growth": growth,
                           f"{tag}_flip_rate": flips,
                           f"{tag}_d2_rms": d2_rms(st["v_dust"].to_numpy(), ref),
                           f"{tag}_v_dust_mean": mean, f"{tag}_v_wen_yu": v_wy,
                           f"{tag}_v_ergun": v_er, f"{tag}_ergun_fraction": erg,
                           f"{tag}_branch_changes_per_sample": changes,
                           f"{tag}_theta_min": float(m.get("theta_min", math.nan)),
                           f"{tag}_amplitude": float(m.get("oscillation_amplitude", math.nan))})
            parts.append(f"{tag}: step band {chat:.1e} |v_ref| (growth {growth:.2g}), flip rate "
                         f"{flips:.3f}, v {mean:.4f} in "
                         f"[{fast:.4f}, {slow:.4f}], Ergun fraction {erg:.2f}")
    return checks, values, "; ".join(parts), steps, notes


# ----------------------------------------------------------------------------- 3 above surface
def eval_dust_above_surface(over: Mapping[str, Any], threads: int) -> Evaluation:
    """Ballistic fall with empty coupling sums, then deceleration to the terminal velocity."""
    scene = prepare("hard-dust-above-surface", over)
    b = build(scene, threads)
    sim, h = b.sim, b.h
    surface = float(b.surface if b.surface is not None else scene["numerics"]["surface"])
    y0 = sim.get(DUST, "y")
    y_top = float(sim.get(LIQUID, "y").max())
    theta_d = float(np.mean(sim.get(DUST, "rhohat"))) / scene["dust"]["rho"]
    t_contact = math.sqrt(2.0 * (float(y0.min()) - y_top - 2.0 * h) / G)
    # ballistic phase: stop short of the first contact (the liquid surface moves a little)
    diag = [sim.advance(0.9 * t_contact)]
    t_b = sim.time
    dy = float(np.max(np.abs(sim.get(DUST, "y") - (y0 - 0.5 * G * t_b**2))))
    dv = float(np.max(np.abs(sim.get(DUST, "vy") + G * t_b)))
    cnt = sim.counters()
    empty = cnt["drag"]["pairs"] == 0 and cnt["buoyancy"]["pairs"] == 0
    t_end = float(scene["numerics"]["t_end"])
    dt_out = float(scene["numerics"]["output_interval"])
    rows = []
    k = 1
    while sim.time < t_end:
        diag.append(sim.advance(min(t_end, t_b + k * dt_out)))
        k += 1
        rows.append((sim.time, float(sim.get(DUST, "y").mean()),
                     float(sim.get(DUST, "vy").mean())))
    tt, yy, vv = (np.array(c) for c in zip(*rows, strict=True))
    ref = analytic.settling_velocity(theta_d, d_p=scene["dust"]["grain_diameter"],
                                     rho_d=scene["dust"]["rho"], rho_l=scene["liquid"]["rho0"],
                                     mu=scene["liquid"]["viscosity"])
    single = analytic.single_grain_velocity(d_p=scene["dust"]["grain_diameter"],
                                            rho_d=scene["dust"]["rho"],
                                            rho_l=scene["liquid"]["rho0"],
                                            mu=scene["liquid"]["viscosity"])
    v_term, t_s = ref.v_dust, ref.t_s
    v_contact = G * t_contact
    i5 = min(int(np.searchsorted(tt, t_contact + 5 * t_s)), tt.size - 1)
    shed = abs(vv[i5]) / v_contact
    immersed = yy <= surface - 2.0 * h
    v_imm = float(vv[immersed].mean()) if immersed.any() else math.nan
    err_imm = (v_imm - v_term) / abs(v_term)
    near = np.abs(vv - v_term) <= 0.1 * abs(v_term)
    # first time after which the velocity stays within 10 % of v_term
    if near.any() and near[-1]:
        last_bad = np.flatnonzero(~near)
        t10 = float(tt[last_bad[-1] + 1] if last_bad.size else tt[0])
    else:
        t10 = math.nan
    steps_df = pd.concat(diag, ignore_index=True)
    checks = {"ballistic |y - (y0 - g t^2/2)| < 1e-9 m": dy < 1e-9,
              "ballistic |v + g t| < 1e-9 m/s": dv < 1e-9,
              "drag and buoyancy sums empty above the water": empty,
              "|v| < 0.2 impact speed within 5 t_s of contact": shed < 0.2,
              "immersed (y <= H - 2h): mean v within 10 % of v_term": abs(err_imm) < 0.10,
              "no NaN": bool(np.all(np.isfinite(vv))) and bool(
                  np.all(np.isfinite(steps_df["v_dust"].to_numpy())))}
    values = {"ballistic_dy": dy, "ballistic_dv": dv, "t_contact": t_contact,
              "v_contact": -v_contact, "v_at_contact_plus_5ts": float(vv[i5]),
              "v_term": v_term, "v_single_grain": -single, "t_s": t_s,
              "v_immersed_mean": v_imm, "immersed_rel_error": err_imm,
              "t_within_10pct_after_contact": t10 - t_contact,
              "t_within_10pct_over_t_s": (t10 - t_contact) / t_s}
    fig = (f"free fall to {dy:.1e} m, 0 coupling pairs; contact at {v_contact:.2f} m/s, "
           f"{abs(vv[i5]):.3f} m/s after 5 t_s; immersed mean {v_imm:.4f} vs v_term "
           f"{v_term:.4f} m/s ({100 * err_imm:+.1f} %); within 10 % of v_term "
           f"{t10 - t_contact:.2f} s (= {(t10 - t_contact) / t_s:.0f} t_s) after contact")
    notes = ["the slow part of the approach is the free-surface zone: within 2h of the "
             "surface the drag sum is truncated (fewer liquid neighbours), so the local "
             "terminal velocity there is larger than in the bulk"]
    return checks, values, fig, sim.steps, notes


# ----------------------------------------------------------------------------- 4 fast dust
def _dry(raw: dict[str, Any]) -> dict[str, Any]:
    """The scene without its liquid: dust only, gravity, continuity, deposition.  Without
    liquid there is no acoustic limit; dt_max = dr / |u0| lets a step carry the dust a
    whole spacing, past the deposit level and the wall."""
    s = copy.deepcopy(raw)
    s["blocks"] = [b for b in s["blocks"] if b["phase"] == "dust"]
    s["effects"] = {"gravity": True, "dust-continuity": True, "deposition": True}
    s.pop("liquid", None)
    s["numerics"].pop("surface", None)
    u0 = max(abs(float(v)) for b in s["blocks"] for v in (b.get("velocity") or [1.0]))
    s["numerics"]["dt_max"] = s["numerics"]["dr"] / max(u0, 1e-12)
    return validate(s)


def _fast_dust_reference(scene: Mapping[str, Any], travel: float, u0: float, wet: bool,
                         t_end: float) -> tuple[float, float, float]:
    """Independent reference of the lowest dust row: the time it needs to travel ``travel``
    (to the deposit level) from the downward speed ``u0``, its speed then, and its speed
    at ``t_end``.  Dry: free fall, exact.  In water: the single-particle decay in the
    layer, du/dt = -g (1 - rho_mix/rho_D) - K(theta_L, |u|) u / (theta_D rho_D) with the
    scene's drag law (sphval.analytic.drag_k, docs/model.md §3) at the block's theta_D and
    the mixture weight of docs/model.md §4.5; the liquid is taken at rest (by momentum it
    takes up about theta_D rho_D / (theta_L rho_L) = 5 % of the dust speed)."""
    from scipy.integrate import solve_ivp

    g = G
    if not wet:
        t_hit = (-u0 + math.sqrt(u0 * u0 + 2.0 * g * travel)) / g
        return t_hit, u0 + g * t_hit, u0 + g * t_end
    td = float(next(b["theta"] for b in scene["blocks"] if b["phase"] == "dust"))
    rd, rl = float(scene["dust"]["rho"]), float(scene["liquid"]["rho0"])
    drag = scene["effects"]["drag"]
    law = drag["law"] if isinstance(drag, Mapping) else str(drag)
    k_const = float(drag.get("k", 0.0)) if isinstance(drag, Mapping) else None
    rho_mix = td * rd + (1.0 - td) * rl

    def rhs(_t: float, z: np.ndarray) -> list[float]:
        _s, u = z  # travel (down, m) and downward speed (m/s)
        k = float(analytic.drag_k(law, 1.0 - td, abs(u), rho_l=rl,
                                  mu=float(scene["liquid"]["viscosity"]),
                                  d_p=float(scene["dust"]["grain_diameter"]),
                                  k_const=k_const))
        return [u, g * (1.0 - rho_mix / rd) - k * u / (td * rd)]

    def arrive(_t: float, z: np.ndarray) -> float:
        return float(z[0] - travel)

    arrive.terminal = False  # type: ignore[attr-defined]
    sol = solve_ivp(rhs, (0.0, t_end), [0.0, u0], events=arrive, rtol=1e-10, atol=1e-12,
                    method="LSODA")
    hit = sol.t_events[0]
    t_hit = float(hit[0]) if hit.size else math.nan
    u_hit = float(sol.y_events[0][0][1]) if hit.size else math.nan
    return t_hit, u_hit, float(sol.y[1, -1])


#: columns of Simulation.advance_array's diagnostics that _fast_dust_run reads
_DIAG_DT, _DIAG_NDEP, _DIAG_CLAMPS, _DIAG_REFL = (
    DIAG_COLUMNS.index(c) for c in ("dt", "n_deposited", "clamp_events", "wall_reflections"))


def _fast_dust_run(scene: dict[str, Any], threads: int) -> dict[str, float]:
    b = build(scene, threads)
    sim = b.sim
    y_w = scene["domain"]["lo"][1]
    level = b.config.deposit_level
    assert level is not None
    m0 = sim.get(DUST, "mass").sum()
    t_end = float(scene["numerics"]["t_end"])
    min_y = math.inf
    max_dy_step = 0.0
    y_prev = sim.get(DUST, "y")
    y_start = y_prev.copy()
    v_prev = sim.get(DUST, "vy")
    sim_v0 = v_prev.copy()
    act_prev = sim.get(DUST, "active")
    t_dep = np.full(y_prev.size, math.nan)
    v_dep = np.full(y_prev.size, math.nan)
    dt_dep = np.full(y_prev.size, math.nan)
    ndep = 0.0
    finite = True
    d = None
    while sim.time < t_end:
        d = sim.advance_array(t_end, max_steps=1)  # one step: no DataFrame per step
        y = sim.get(DUST, "y")
        act = sim.get(DUST, "active")
        new = (act == 0) & (act_prev != 0)
        # deposition time and the speed the particle had at the start of that step
        t_dep[new] = sim.time
        v_dep[new] = -v_prev[new]
        dt_dep[new] = float(d[-1, _DIAG_DT])
        act_prev = act
        v_prev = sim.get(DUST, "vy")
        min_y = min(min_y, float(y.min()))
        max_dy_step = max(max_dy_step, float(np.max(np.abs(y - y_prev))))
        y_prev = y
        ndep = float(d[-1, _DIAG_NDEP])
        finite &= bool(np.all(np.isfinite(y)))
    y = sim.get(DUST, "y")
    act = sim.get(DUST, "active")
    v = np.hypot(sim.get(DUST, "vx"), sim.get(DUST, "vy"))
    low = np.isclose(y_start, y_start.min(), rtol=0.0, atol=1e-9)
    susp = act != 0
    # free fall from the initial speed to the level (used by the dry run): lateness of
    # each deposition in steps
    u0 = float(-np.mean(sim_v0)) if sim_v0.size else 0.0
    t_ff = (-u0 + np.sqrt(u0 * u0 + 2.0 * G * np.maximum(y_start - level, 0.0))) / G
    late = (t_dep - t_ff) / dt_dep
    ok = np.isfinite(late)
    return {"min_y_minus_wall": min_y - y_w, "n_deposited": ndep,
            "n_at_or_below_level": float(np.sum(y <= level)),
            "n_inactive": float(np.sum(act == 0)), "n_dust": float(y.size),
            "v_deposited_max": float(v[act == 0].max()) if np.any(act == 0) else 0.0,
            "mass_change": float(sim.get(DUST, "mass").sum() - m0),
            "max_step_travel_over_dr": max_dy_step / b.dr, "steps": float(sim.steps),
            "finite": float(finite),
            "first_row_travel": float(y_start.min() - level),
            "first_row_t_deposit": float(np.mean(t_dep[low])),
            "first_row_step_dt": float(np.mean(dt_dep[low])),
            "first_row_speed_before": float(np.mean(v_dep[low])),
            "rows_t_deposit": float(np.nanmax(t_dep)) if np.any(np.isfinite(t_dep)) else math.nan,
            "suspended_speed_end": float(-np.mean(sim.get(DUST, "vy")[susp])) if susp.any()
            else math.nan,
            "clamp_events": float(d[-1, _DIAG_CLAMPS]) if d is not None and len(d) else 0.0,
            "wall_reflections": float(d[-1, _DIAG_REFL]) if d is not None and len(d)
            else 0.0,
            "_late_max": float(late[ok].max()) if ok.any() else math.inf,
            "_late_min": float(late[ok].min()) if ok.any() else -math.inf}


#: fast dust in water: the speed of the first row in the step before it is deposited over
#: u0: measured 0.057 (the single-particle decay with the liquid at rest gives 0.035; the
#: liquid dragged along by the block adds to it); gate 0.10 (the dry row arrives at 1.05
#: u0): the drag must have taken out 90 % of the speed within the 5 mm to the level
FAST_WET_IMPACT_MAX = 0.10
#: the suspended dust's mean speed at t_end against the decay's speed then (the terminal
#: speed, 0.0350 m/s): measured +24 % at the reduced 0.3 s (the liquid still carries part
#: of the block's momentum); gate 2x
FAST_WET_END_TOL = 0.50


def eval_fast_dust(over: Mapping[str, Any], threads: int) -> Evaluation:
    """Dust at 1 m/s into the bottom, in water and (dry) without liquid: guards (wall,
    deposition, mass) and the first row's arrival against free fall (dry) and against the
    single-particle drag decay (in water)."""
    wet = prepare("hard-fast-dust", over)
    raw = load_scene("hard-fast-dust")
    dry = _dry(raw | {"numerics": {**raw["numerics"], **{k.split(".", 1)[1]: v for k, v in
                                                          over.items() if
                                                          k.startswith("numerics.")}}})
    checks: dict[str, bool] = {}
    values: dict[str, float] = {}
    parts = []
    steps = 0
    for tag, scene in (("in water", wet), ("dry", dry)):
        r = _fast_dust_run(scene, threads)
        steps += int(r["steps"])
        checks[f"{tag}: guard: no dust below the wall at any step"] = r["min_y_minus_wall"] >= 0.0
        checks[f"{tag}: guard: deposited count = dust at the deposit level, > 0"] = (
            r["n_deposited"] == r["n_at_or_below_level"] == r["n_inactive"] > 0)
        checks[f"{tag}: guard: deposited dust at rest"] = r["v_deposited_max"] == 0.0
        checks[f"{tag}: guard: dust mass exact, no NaN"] = r["mass_change"] == 0.0 and \
            r["finite"] == 1.0
        u0 = max(abs(float(v)) for bl in scene["blocks"] for v in (bl.get("velocity") or [0]))
        t_end = float(scene["numerics"]["t_end"])
        t_ref, u_ref, u_end = _fast_dust_reference(scene, r["first_row_travel"], u0,
                                                   tag == "in water", t_end)
        r.update({"ref_t_deposit": t_ref, "ref_speed_at_level": u_ref, "ref_speed_end": u_end})
        if tag == "dry":
            # free fall: every particle is deposited at the end of the step in which it
            # reaches the level (0 <= t_dep - t_free_fall <= that step's dt)
            late = float(r.pop("_late_max"))
            checks["dry: every row deposited within one step after its free-fall time"] = \
                0.0 <= float(r.pop("_late_min")) and late <= 1.0
            r["late_over_step_max"] = late
            fig = (f"dry: rows deposited at most {late:.2f} steps after their free-fall time "
                   f"(first row: free fall {t_ref:.4f} s)")
        else:
            r.pop("_late_max")
            r.pop("_late_min")
            et = r["first_row_t_deposit"] / t_ref - 1.0
            imp = r["first_row_speed_before"] / u0
            ee = r["suspended_speed_end"] / u_end - 1.0
            r.update({"t_deposit_rel_error": et, "impact_over_u0": imp,
                      "end_speed_rel_error": ee})
            checks[f"in water: first row's speed at the level < {FAST_WET_IMPACT_MAX:g} u0 "
                   "(drag decay)"] = imp < FAST_WET_IMPACT_MAX
            checks[f"in water: suspended dust at t_end within {100 * FAST_WET_END_TOL:.0f} % "
                   "of the terminal speed of the decay"] = abs(ee) <= FAST_WET_END_TOL
            fig = (f"in water: first row at the level at {imp:.3f} u0 (decay with the liquid "
                   f"at rest {u_ref / u0:.3f} u0; dry 1.05 u0), deposited at "
                   f"{r['first_row_t_deposit']:.4f} s (decay {t_ref:.4f} s); suspended dust "
                   f"{r['suspended_speed_end']:.4f} m/s at t_end vs {u_end:.4f} "
                   f"({100 * ee:+.1f} %)")
        values.update({f"{tag}_{k}": v for k, v in r.items()})
        parts.append(f"{fig}; {r['n_deposited']:.0f}/{r['n_dust']:.0f} deposited, min y - "
                     f"y_w = {r['min_y_minus_wall']:.2e} m, largest step "
                     f"{r['max_step_travel_over_dr']:.2f} dr, {r['clamp_events']:.0f} clamp "
                     f"events, {r['wall_reflections']:.0f} wall reflections")
    return checks, values, "; ".join(parts), steps, []


# ----------------------------------------------------------------------------- 5 pile
def pile_probe(dr: float) -> Probe:
    """Largest liquid volume fraction, lowest dust particle, and the largest number of
    active dust particles within 0.01 dr of one height (merged rows of pressureless dust)."""

    def probe(sim: Simulation, t: float) -> dict[str, float]:
        y = sim.get(DUST, "y")
        ya = np.sort(y[sim.get(DUST, "active") > 0])
        merged = 0.0
        if ya.size:
            starts = np.flatnonzero(np.concatenate([[True], np.diff(ya) > 0.01 * dr]))
            merged = float(np.max(np.diff(np.concatenate([starts, [ya.size]]))))
        return {"theta_max": float(sim.get(LIQUID, "theta").max()),
                "dust_y_min": float(y.min()), "dust_merged_max": merged}

    return probe


#: the rows whose arrival at the deposit level is gated: the first four of the ten (40 %
#: of the dust), the ones that reach the wall before the pressureless rows above them
#: have merged into the clump that the trapped liquid holds (docs/model.md §10 item 12)
PILE_ROWS_GATED = 4
#: gate on each gated row's arrival time against the free-settling time
#: (y_row - y_dep)/|v_ref|: measured -13 % / -4.5 % / +2.4 % / +11.7 % (2026-12-18, reduced
#: and full alike, either theta law); gate 2x the largest
PILE_ARRIVAL_TOL = 0.25


def _settling_speed(scene: Mapping[str, Any]) -> float:
    """|v_ref| of the layer's theta_D (docs/model.md §4.5), from the scene alone."""
    p = scene["parameters"]
    return abs(analytic.settling_velocity(float(p["theta_d"]),
                                          d_p=scene["dust"]["grain_diameter"],
                                          rho_d=scene["dust"]["rho"],
                                          rho_l=scene["liquid"]["rho0"],
                                          mu=scene["liquid"]["viscosity"]).v_dust)


def _expected_deposited_fraction(scene: Mapping[str, Any]) -> float:
    """Fraction of a uniform layer (parameters layer_lo .. layer_hi of the column height)
    that settling at v_ref (docs/model.md §4.5, the layer's theta_D) brings to the bottom
    wall by t_end: the layer moves down as a block, so the part below |v_ref| t_end of the
    wall, min(1, max(0, (|v_ref| t_end - y_lo) / (y_hi - y_lo)))."""
    p = scene["parameters"]
    height = float(p["height"])
    y_lo, y_hi = float(p["layer_lo"]) * height, float(p["layer_hi"]) * height
    fall = _settling_speed(scene) * float(scene["numerics"]["t_end"])
    return min(1.0, max(0.0, (fall - y_lo) / (y_hi - y_lo)))


def _row_arrivals(scene: dict[str, Any], ts: pd.DataFrame, threads: int
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Arrival time of each dust row at the deposit level (the first sample at which the
    deposited count reaches the particles of that row and of the rows below it; NaN if it
    never does) and its free-settling time (y_row - y_dep)/|v_ref| from the initial row
    height, the scene's deposit level and v_ref alone."""
    b = build(scene, threads)
    y0 = b.sim.get(DUST, "y")
    y_dep = float(b.sim.config.deposit_level)
    rows, counts = np.unique(np.round(y0, 12), return_counts=True)
    need = np.cumsum(counts)
    n_dep = ts["n_deposited"].to_numpy()
    t = ts["t"].to_numpy()
    got = np.array([t[np.argmax(n_dep >= k)] if np.any(n_dep >= k) else math.nan
                    for k in need])
    return got, (rows - y_dep) / _settling_speed(scene)


def eval_dust_pile(over: Mapping[str, Any], threads: int) -> Evaluation:
    """Dust settling onto the bottom: the first rows arrive at the free-settling time, the
    pile within the packing limit (no clamp event at the lower bound); the deposited
    fraction and the hovering clump are measured and reported; guards: theta in range,
    mass exact, no dust below the wall."""
    checks: dict[str, bool] = {}
    values: dict[str, float] = {}
    parts = []
    steps = 0
    notes: list[str] = []
    for variant in ("theta-summation", "constant-mass"):
        tag = "(22)" if variant == "theta-summation" else "(19)"
        scene = prepare("hard-dust-pile", {**over, "variant": variant})
        tmin = scene["numerics"]["theta_min"]
        r = _run_case(scene, threads, (pile_probe(scene["numerics"]["dr"]),))
        steps += int(r.summary["steps"])
        ok = r.summary["status"] == "ok"
        if not ok:
            notes.append(f"{tag}: {r.summary['reason']}")
        ts, st = r.timeseries, r.steps
        clamps = float(st["clamp_events"].iloc[-1]) if len(st) else math.nan
        dep = float(ts["n_deposited"].iloc[-1]) / max(float(ts["n_deposited"].iloc[-1] +
                                                             ts["n_dust"].iloc[-1]), 1.0)
        dm = ts["dust_mass_total"].to_numpy()
        th_lo = float(min(st["theta_min"].min(), ts["theta_min"].min()))
        th_hi = float(ts["theta_max"].max())
        checks[f"{tag}: status ok, no NaN"] = ok and _finite(ts, ["v_dust", "theta_min",
                                                                  "theta_max"])
        checks[f"{tag}: guard: theta_L in [theta_min, 1]"] = th_lo >= tmin and th_hi <= 1.0
        y_min = float(ts["dust_y_min"].min())
        checks[f"{tag}: guard: dust mass exact"] = bool(dm.max() == dm.min())
        checks[f"{tag}: guard: no dust below the wall"] = y_min >= scene["domain"]["lo"][1]
        merged = float(ts["dust_merged_max"].max())
        # physics criteria: the first PILE_ROWS_GATED rows reach the deposit level at their
        # free-settling time (y_row - y_dep)/|v_ref| within PILE_ARRIVAL_TOL (they settle
        # as a hindered suspension onto the wall and are deposited), and the pile's
        # theta_D = 1 - min theta_L stays below the packing limit 1 - theta_min: the lower
        # clamp is never reached (theta_L == theta_min would be the clamp hiding an
        # over-packed pile).  The deposited fraction against the settling-time
        # expectation is measured and reported, not gated: the rows above merge and hover,
        # held by the liquid trapped under them (docs/model.md §10 item 12).  Clamp events
        # (either bound; (19) clips theta_L > 1 above the layer) are a measured outcome.
        got, free = _row_arrivals(scene, ts, threads)
        k = min(PILE_ROWS_GATED, got.size)
        dev = got[:k] / free[:k] - 1.0
        worst = float(np.max(np.abs(dev))) if k and np.all(np.isfinite(dev)) else math.inf
        checks[f"{tag}: first {k} rows arrive within {100 * PILE_ARRIVAL_TOL:.0f} % of the "
               "free-settling time"] = worst <= PILE_ARRIVAL_TOL
        checks[f"{tag}: pile theta_D below the packing limit 1 - theta_min"] = th_lo > tmin
        expect = _expected_deposited_fraction(scene)
        values.update({f"{tag}_expected_deposited_fraction": expect,
                       f"{tag}_clamp_events": clamps, f"{tag}_theta_min": th_lo,
                       f"{tag}_theta_max": th_hi, f"{tag}_deposited_fraction": dep,
                       f"{tag}_steps": float(r.summary["steps"]), f"{tag}_dust_y_min": y_min,
                       f"{tag}_merged_rows_max": merged,
                       f"{tag}_arrival_error_max": worst})
        values.update({f"{tag}_row{i}_arrival": float(v) for i, v in enumerate(got)})
        values.update({f"{tag}_row{i}_free_settling": float(v) for i, v in enumerate(free)})
        parts.append(f"{tag}: first {k} rows deposited within {100 * worst:.1f} % of the "
                     f"free-settling time; theta_L in [{th_lo:.3f}, {th_hi:.3f}], "
                     f"{clamps:.0f} clamp events in {r.summary['steps']} steps, "
                     f"{100 * dep:.0f} % deposited (settling at v_ref: {100 * expect:.0f} %), "
                     f"up to {merged:.0f} dust rows merged at one height")
        if dep < expect:
            notes.append(f"{tag}: {100 * dep:.0f} % of the dust reached the bottom (settling "
                         f"at v_ref: {100 * expect:.0f} %): the pressureless rows above merge "
                         "and hover, held by the liquid trapped under them (docs/model.md "
                         "§10 item 12)")
    return checks, values, "; ".join(parts), steps, notes


# ----------------------------------------------------------------------------- 6 sound speed
def eval_high_sound_speed(over: Mapping[str, Any], threads: int) -> Evaluation:
    """s = 128 m/s at C_cfl = 0.125 against s = 32 m/s at the same C_cfl."""
    hi = _run_case(prepare("hard-high-sound-speed", over), threads)
    lo = _run_case(prepare("hard-high-sound-speed", {**over, "sound_speed": 32.0}), threads)
    a_hi = float(hi.metrics.get("oscillation_amplitude", math.nan))
    a_lo = float(lo.metrics.get("oscillation_amplitude", math.nan))
    err = float(hi.metrics.get("rel_error", math.nan))
    ok = hi.summary["status"] == "ok" and lo.summary["status"] == "ok"
    checks = {"status ok, no NaN": ok and _finite(hi.timeseries, ["v_dust", "theta_min"]),
              "amplitude(s = 128) <= amplitude(s = 32)": a_hi <= a_lo,
              "|mean v_dust - v_ref| < 5 % |v_ref|": abs(err) < 0.05}
    values = {"amplitude_s128": a_hi, "amplitude_s32": a_lo, "rel_error_s128": err,
              "rel_error_s32": float(lo.metrics.get("rel_error", math.nan)),
              "steps_s128": float(hi.summary["steps"]), "steps_s32": float(lo.summary["steps"])}
    fig = (f"amplitude {a_hi:.4f} at s = 128 vs {a_lo:.4f} at s = 32 (C_cfl = "
           f"{hi.scene['numerics']['cfl']:g}); error to v_ref {100 * err:+.2f} %")
    notes = [r.summary["reason"] for r in (hi, lo) if r.summary["status"] != "ok"]
    return checks, values, fig, int(hi.summary["steps"] + lo.summary["steps"]), notes


# ----------------------------------------------------------------------------- 7/8 sampled
def _sampled_run(scene: dict[str, Any], threads: int, walls_x: bool,
                 probe: Probe | None = None) -> tuple[dict[str, float], str]:
    """Advance sample by sample; track particles outside the box, masses, surface level;
    ``probe`` (optional) is called at every sample and its rows are returned under the
    key ``"samples"`` (a list of dicts, not a float)."""
    b = build(scene, threads)
    sim, dr = b.sim, b.dr
    lo, hi = scene["domain"]["lo"], scene["domain"]["hi"]
    t_end = float(scene["numerics"]["t_end"])
    dt_out = float(scene["numerics"]["output_interval"])
    md0, ml0 = sim.get(DUST, "mass").sum(), sim.get(LIQUID, "mass").sum()
    level0 = surface_level(sim, lo[0], dr)
    worst = {"liquid": 0, "dust": 0}
    drift = 0.0
    dmd = dml = 0.0
    refl = 0.0
    umax = 0.0
    reason = ""
    k = 1
    finite = True
    samples: list[dict[str, float]] = []
    clamps = 0.0
    while sim.time < t_end:
        try:
            d = sim.advance(min(t_end, k * dt_out))
        except UnstableError as exc:
            reason = str(exc)
            d = exc.diagnostics
            if len(d):
                refl = float(d["wall_reflections"].iloc[-1])
            break
        k += 1
        out = outside(sim, lo, hi, walls_x)
        worst = {p: max(worst[p], out[p]) for p in worst}
        drift = max(drift, abs(surface_level(sim, lo[0], dr) - level0))
        dmd = max(dmd, abs(float(sim.get(DUST, "mass").sum() - md0)))
        dml = max(dml, abs(float(sim.get(LIQUID, "mass").sum() - ml0)))
        if probe is not None:
            samples.append({"t": sim.time, **probe(sim, sim.time)})
        if len(d):
            refl = float(d["wall_reflections"].iloc[-1])
            clamps = float(d["clamp_events"].iloc[-1])
            umax = max(umax, float(d["umax"].max()))
            # v_dust is NaN once every dust particle is deposited: not a fault
            finite &= bool(np.all(np.isfinite(d[["umax", "rho_min", "rho_max"]].to_numpy())))
    return {"t_reached": sim.time, "steps": float(sim.steps), "liquid_outside": worst["liquid"],
            "dust_outside": worst["dust"], "surface_drift_over_dr": drift / dr,
            "dust_mass_change": dmd, "liquid_mass_change": dml, "wall_reflections": refl,
            "umax": umax, "finite": float(finite), "completed": float(not reason),
            "clamp_events": clamps, **({"samples": samples} if probe is not None else {})
            }, reason


def eval_long_run(over: Mapping[str, Any], threads: int) -> Evaluation:
    """Long hydrostatic tank with a dust layer: masses exact, surface drift < dr/2; the
    same tank with periodic sides instead of side walls as a companion (it isolates what
    the side walls do to the dust)."""
    need = float(over.get("_min_steps", 1e5))
    base = {k: v for k, v in over.items() if not k.startswith("_")}
    checks: dict[str, bool] = {}
    values: dict[str, float] = {}
    parts, notes = [], []
    steps = 0
    for tag, extra, walls in (("walls", {}, True),
                              ("periodic sides", {"boundaries.sides": "periodic"}, False)):
        scene = prepare("hard-long-run", {**base, **extra})
        r, reason = _sampled_run(scene, threads, walls_x=walls)
        steps += int(r["steps"])
        if reason:
            notes.append(f"{tag}: {reason}")
        checks.update({
            f"{tag}: run completed (no instability)": r["completed"] == 1.0 and
            r["finite"] == 1.0,
            f"{tag}: at least {need:.0f} steps": r["steps"] >= need,
            f"{tag}: guard: dust mass exact": r["dust_mass_change"] == 0.0,
            f"{tag}: guard: liquid mass exact": r["liquid_mass_change"] == 0.0,
            f"{tag}: surface drift < dr/2": r["surface_drift_over_dr"] < 0.5,
            f"{tag}: guard: no particle outside the domain":
                r["liquid_outside"] == r["dust_outside"] == 0})
        values.update({f"{tag}_{k}": v for k, v in r.items()})
        parts.append(f"{tag}: {r['steps']:.0f} steps to t = {r['t_reached']:.2f} s, surface "
                     f"drift {r['surface_drift_over_dr']:.3f} dr, mass change dust "
                     f"{r['dust_mass_change']:.1e} / liquid {r['liquid_mass_change']:.1e}, "
                     f"max |u| {r['umax']:.3f} m/s, {r['wall_reflections']:.0f} wall "
                     "reflections")
    return checks, values, "; ".join(parts), steps, notes


#: dam break with dust, reduced (dr = a/20): the surge front against Martin & Moyce
#: (1952) for 1.5 <= Z <= 5.5 (before the far wall at Z = 6), unshifted: measured 15.3 %
#: (max, ahead of the experiment as the clear-water dam break, docs/model.md §9: the clear
#: water at the same resolution 15.6 %); gate 20 %
DAM_DUST_FRONT_MAX = 0.20
#: the dust front (largest dust x) over the liquid front at every sample up to T = 3:
#: measured 0.845 .. 0.870 (the layer sits 0.01 .. 0.04 m above the bottom, under the
#: surge's tip); gate 0.75: the dust is carried with the front by the drag
DAM_DUST_CARRIED_MIN = 0.75


def _dam_fronts(dr: float) -> Probe:
    """Liquid front (largest liquid x + dr/2) and dust front (largest dust x + dr/2)."""

    def probe(sim: Simulation, t: float) -> dict[str, float]:
        xd = sim.get(DUST, "x")
        return {"front": float(sim.get(LIQUID, "x").max() + 0.5 * dr),
                "dust_front": float(xd.max() + 0.5 * dr) if xd.size else math.nan}

    return probe


def eval_dam_break_dust(over: Mapping[str, Any], threads: int) -> Evaluation:
    """Dam break with a dust layer: the surge front against Martin & Moyce, the dust
    carried with it; guards: every particle inside the walls, masses exact."""
    scene = prepare("hard-dam-break-dust", over)
    r, reason = _sampled_run(scene, threads, walls_x=True,
                             probe=_dam_fronts(float(scene["numerics"]["dr"])))
    samples = pd.DataFrame(r.pop("samples"))
    a = max(b["hi"][0] - b["lo"][0] for b in scene["blocks"] if b["phase"] == "liquid")
    T = samples["t"].to_numpy() * math.sqrt(2.0 * G / a) if len(samples) else np.zeros(0)
    Z = samples["front"].to_numpy() / a if len(samples) else np.zeros(0)
    te, ze = analytic.martin_moyce_front()
    sel = (ze >= 1.5) & (ze <= 5.5) & (te <= (T.max() if T.size else 0.0))
    err = np.abs(np.interp(te[sel], T, Z) - ze[sel]) / ze[sel] if sel.any() else \
        np.array([math.inf])
    early = T <= 3.0
    ratio = (samples["dust_front"].to_numpy()[early] / samples["front"].to_numpy()[early]
             if early.any() else np.array([math.nan]))
    r.update({"front_rel_error_max": float(err.max()), "front_points": float(sel.sum()),
              "dust_front_ratio_min": float(np.min(ratio)),
              "dust_front_ratio_max": float(np.max(ratio))})
    checks = {"guard: run completed (no particle left the domain)": r["completed"] == 1.0,
              "guard: no liquid outside the domain at any sample": r["liquid_outside"] == 0,
              "guard: no dust outside the domain (dust y >= bottom) at any sample":
                  r["dust_outside"] == 0,
              "guard: masses exact, no NaN": r["dust_mass_change"] == 0.0 and
              r["liquid_mass_change"] == 0.0 and r["finite"] == 1.0,
              f"front within {100 * DAM_DUST_FRONT_MAX:.0f} % of Martin & Moyce "
              "(1.5 <= Z <= 5.5)": r["front_rel_error_max"] <= DAM_DUST_FRONT_MAX and
              r["front_points"] > 0,
              f"dust front >= {DAM_DUST_CARRIED_MIN:g} x liquid front up to T = 3":
                  r["dust_front_ratio_min"] >= DAM_DUST_CARRIED_MIN}
    fig = (f"t = {r['t_reached']:.3f} of {scene['numerics']['t_end']:g} s, {r['steps']:.0f} "
           f"steps; front {100 * r['front_rel_error_max']:.1f} % from Martin & Moyce (max, "
           f"{r['front_points']:.0f} points), dust front {r['dust_front_ratio_min']:.3f} .. "
           f"{r['dust_front_ratio_max']:.3f} of the liquid front; outside: liquid "
           f"{r['liquid_outside']:.0f}, dust {r['dust_outside']:.0f}; "
           f"{r['wall_reflections']:.0f} wall reflections, {r['clamp_events']:.0f} clamp events")
    return checks, r, fig, int(r["steps"]), [reason] if reason else []
