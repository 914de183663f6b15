"""The reference paper's open question (issue 13; docs/open-question.md): why the settling
velocity oscillates, measured on a frozen lattice, and predicted.

:func:`frozen_lattice` builds the sedimentation column of the defaults (liquid hydrostatic,
the dust layer of §4.3), then holds the liquid frozen and moves the whole dust layer through
it: for each vertical offset δ of the dust rows from the liquid rows (in units of Δr) it
evaluates, without advancing time, the buoyancy (D2 or D2c) and the drag (D3) of the dust
with the dust at the steady slip −w of §4.5 (liquid at rest).  Beside them it records the
exact continuum values of the same frozen state, computed without any SPH sum:

* buoyancy: −(1/ρ_D) ∂p/∂y with ∂p/∂y = −g (θ_L ρ_L(p) + θ_D ρ_D) (the mixture's
  hydrostatics, §4.4), ρ_L(p) the inverse Tait EOS (20) at the row's pressure;
* drag: K w / ρ̂_D = w / t_s (§2.1, §3.5), K of the drag law at the slip w.

:func:`predict` turns the measured modulation into the velocity oscillation it drives: the
dust is a relaxing oscillator dv/dt = F(δ(t)) − v/t_s with δ advancing at |v_D|/Δr, so each
Fourier harmonic n of F (amplitude F_n at ω_n = 2π n |v_D| / Δr) gives a velocity amplitude
F_n t_s / sqrt(1 + (ω_n t_s)²); the standard deviation of v_dust is sqrt(Σ_n (that)²/2),
reported as a fraction of |v_ref| (the report's ``oscillation_amplitude``), and the period
is that of the largest harmonic.  Each term's share is the same sum over its own harmonics.

A lid traps the liquid that the start transient compresses: the running closed column's
layer sits about 490 Pa above its hydrostatic start (:func:`lid_pressure_rise`, measured
from a 2 s run), so its frozen lattice carries that uniform offset; the paper's modulation,
proportional to the absolute pressure, grows with it.

The folder ``open_question/`` of a study holds ``lattice.csv`` (one row per form and offset)
and ``prediction.json``; the report reads them (:mod:`sphval.report.open_question`).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from sphval.api import prepare
from sphval.cases import sedimentation as sed
from sphval.core import DUST, LIQUID
from sphval.model.build import build
from sphval.model.keys import G

FORMS = ("paper", "consistent")
#: offsets δ per lattice spacing sampled by :func:`frozen_lattice`
N_OFFSETS = 64
LATTICE_FILE = "lattice.csv"
PREDICTION_FILE = "prediction.json"


def _tait_density(p: np.ndarray, rho0: float, s: float, gamma: float) -> np.ndarray:
    """Inverse of the Tait EOS (20): ρ(p) = ρ0 (1 + γ p / (ρ0 s²))^(1/γ)."""
    b = rho0 * s * s / gamma
    return rho0 * (1.0 + p / b) ** (1.0 / gamma)


def frozen_lattice(form: str, params: dict[str, Any] | None = None,
                   n_offsets: int = N_OFFSETS, pressure_offset: float = 0.0) -> pd.DataFrame:
    """Dust accelerations on the frozen hydrostatic liquid against the dust's offset δ from
    the liquid rows (columns: form, offset, buoyancy, drag, their exact continuum values,
    for the middle row and the mean over the interior rows of the layer, and the liquid
    pressure interpolated at the middle row).  ``params``: sedimentation case parameters
    (default: the case defaults); ``pressure_offset``: a uniform pressure (Pa) added to the
    hydrostatic one through the density (the lid's compression, :func:`lid_pressure_rise`),
    the particle volumes kept at Δr^d."""
    p = {**(params or {}), "coupling_form": form}
    scene = prepare("sedimentation", p)
    q = scene["parameters"]
    built = build(scene, threads=1)
    sim = built.sim
    dr, h = built.dr, built.h
    if pressure_offset:
        liq0 = scene["liquid"]
        sim.evaluate()
        rho = _tait_density(sim.get(LIQUID, "pressure") + pressure_offset, liq0["rho0"],
                            liq0["sound_speed"], liq0["gamma"])
        rhohat = sim.get(LIQUID, "theta") * rho
        sim.set(LIQUID, "rhohat", rhohat)
        sim.set(LIQUID, "mass", rhohat * dr ** scene["domain"]["dim"])
    ref = sed.reference(q)
    w = ref.w  # slip v_L - v_D > 0
    yd0 = sim.get(DUST, "y").copy()
    # the liquid rows sit at (k + 1/2) dr, the dust rows at y_lo + k dr: the dust's offset
    # from the liquid row below, in units of dr
    base = float(np.mod(yd0[0] / dr - 0.5, 1.0))
    nd = yd0.size
    sim.set(DUST, "vy", np.full(nd, -w))
    sim.set(LIQUID, "vy", np.zeros(sim.count(LIQUID)))
    liq = scene["liquid"]
    rho_d, td = q["rho_dust"], q["theta_d"]
    y_mid = 0.5 * (q["layer_lo"] + q["layer_hi"]) * q["height"]
    lo, hi = q["layer_lo"] * q["height"], q["layer_hi"] * q["height"]
    # the frozen liquid's pressure (it does not depend on the dust's position) and the exact
    # drag of the slip
    sim.evaluate()
    order = np.argsort(sim.get(LIQUID, "y"))
    ylq, pl = sim.get(LIQUID, "y")[order], sim.get(LIQUID, "pressure")[order]
    drag_exact = w / ref.t_s
    rows = []
    for k in range(n_offsets):
        delta = k / n_offsets
        y = yd0 + (delta - base) * dr
        sim.set(DUST, "y", y)
        interior = (y > lo + 2 * h + dr) & (y < hi - 2 * h)
        mid = int(np.argmin(np.abs(y - y_mid)))
        sim.evaluate(["buoyancy"])
        ab = sim.get(DUST, "ay")
        p_tilde = float(sim.get(DUST, "pressure")[mid]) if form == "consistent" else math.nan
        sim.evaluate(["drag"])
        ad = sim.get(DUST, "ay")
        # exact continuum values of the frozen state at each row
        p_row = np.interp(y, ylq, pl)
        rho_l = _tait_density(p_row, liq["rho0"], liq["sound_speed"], liq["gamma"])
        buoy_exact = G * ((1.0 - td) * rho_l + td * rho_d) / rho_d
        rows.append({
            "form": form, "offset": delta,
            "buoyancy_mid": float(ab[mid]), "drag_mid": float(ad[mid]),
            "buoyancy_exact_mid": float(buoy_exact[mid]), "drag_exact": drag_exact,
            "buoyancy_interior": float(ab[interior].mean()),
            "drag_interior": float(ad[interior].mean()),
            "buoyancy_exact_interior": float(buoy_exact[interior].mean()),
            "p_mid": float(p_row[mid]), "p_tilde_mid": p_tilde,
        })
    return pd.DataFrame(rows)


def _harmonic_response(f: np.ndarray, omega1: float, t_s: float) -> tuple[float, int]:
    """Standard deviation of the relaxing response v to the periodic forcing f(δ) sampled
    on one period, and the harmonic that carries most of it (1: period Δr/|v_D|)."""
    c = np.fft.rfft(f - f.mean()) / f.size
    amp = 2.0 * np.abs(c[1:])  # amplitude of harmonic n = 1, 2, ...
    n = np.arange(1, amp.size + 1)
    resp = amp * t_s / np.sqrt(1.0 + (n * omega1 * t_s) ** 2)
    return float(math.sqrt(float(np.sum(resp**2)) / 2.0)), int(n[int(np.argmax(resp))])


def predict(df: pd.DataFrame, params: dict[str, Any] | None = None,
            where: str = "mid") -> dict[str, Any]:
    """Predicted oscillation of v_dust for each form and each term from the frozen-lattice
    modulation (module docstring): std / |v_ref| and period; and the modulation itself
    (peak-to-peak / 2 of each term, m/s², its mean departure from the exact value)."""
    q = prepare("sedimentation", params or {})["parameters"]
    ref = sed.reference(q)
    dr = q["height"] / q["rows"]
    omega1 = 2.0 * math.pi * abs(ref.v_dust) / dr
    out: dict[str, Any] = {"t_s": ref.t_s, "v_ref": ref.v_dust, "dr": dr,
                           "period_fundamental": dr / abs(ref.v_dust), "forms": {}}
    for form, g in df.groupby("form"):
        g = g.sort_values("offset")
        rec: dict[str, Any] = {}
        terms = {"buoyancy": g[f"buoyancy_{where}"].to_numpy(),
                 "drag": g[f"drag_{where}"].to_numpy()}
        exact = {"buoyancy": g[f"buoyancy_exact_{where}"].to_numpy(),
                 "drag": g["drag_exact"].to_numpy()}
        terms["total"] = terms["buoyancy"] + terms["drag"]
        exact["total"] = exact["buoyancy"] + exact["drag"]
        for name, f in terms.items():
            sd, harm = _harmonic_response(f, omega1, ref.t_s)
            rec[name] = {
                "modulation": float(0.5 * (f.max() - f.min())),
                "mean_minus_exact": float(np.mean(f - exact[name])),
                "predicted_amplitude": sd / abs(ref.v_dust),
                "predicted_period": dr / abs(ref.v_dust) / harm,
            }
        out["forms"][str(form)] = rec
    return out


#: the columns the experiment is run for: the free surface and the lid (closed box)
VARIANTS = ("constant-mass", "closed-box")
#: the window (s) over which :func:`lid_pressure_rise` averages the running column's pressure
LID_WINDOW = (1.0, 2.0)


def lid_pressure_rise(params: dict[str, Any] | None = None) -> float:
    """How much a running column raises the absolute pressure of the layer above its
    hydrostatic start (Pa): the mean liquid pressure within Δr·2 of the layer's middle,
    averaged at 0.1 s intervals over :data:`LID_WINDOW`, minus that at t = 0 (the lid traps
    the liquid the start transient compresses; with a free surface it is a few Pa)."""
    scene = prepare("sedimentation", {**(params or {}), "t_end": LID_WINDOW[1]})
    q = scene["parameters"]
    sim = build(scene, threads=1).sim
    y_mid = 0.5 * (q["layer_lo"] + q["layer_hi"]) * q["height"]
    band = 2.0 * q["height"] / q["rows"]

    def p_mid() -> float:
        sim.evaluate()
        y = sim.get(LIQUID, "y")
        return float(sim.get(LIQUID, "pressure")[np.abs(y - y_mid) < band].mean())

    p0 = p_mid()
    samples = []
    for t in np.arange(LID_WINDOW[0], LID_WINDOW[1] + 1e-9, 0.1):
        sim.advance(float(t))
        samples.append(p_mid())
    return float(np.mean(samples)) - p0


def run_open_question(out: Path, params: dict[str, Any] | None = None) -> dict[str, Any]:
    """The frozen-lattice experiment of both forms, free surface and lid, into ``out``
    (``lattice.csv`` with a ``variant`` column; ``prediction.json``: per variant the
    mid-row and the interior-mean predictions of :func:`predict`)."""
    out.mkdir(parents=True, exist_ok=True)
    frames, pred = [], {}
    for variant in VARIANTS:
        q = {**(params or {}), "variant": variant}
        dp = lid_pressure_rise(q)
        df = pd.concat([frozen_lattice(f, q, pressure_offset=dp) for f in FORMS],
                       ignore_index=True)
        df.insert(0, "variant", variant)
        frames.append(df)
        pred[variant] = {"mid": predict(df, q, "mid"), "interior": predict(df, q, "interior"),
                         "pressure_rise": dp}
    pd.concat(frames, ignore_index=True).to_csv(out / LATTICE_FILE, index=False)
    record = {"params": params or {}, "variants": pred}
    (out / PREDICTION_FILE).write_text(json.dumps(record, indent=1) + "\n")
    return record

