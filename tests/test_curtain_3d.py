"""The 3D sand curtain (``dim = 3`` of the curtain case, docs/model.md §5.5): θ_D from the
measured mass flux, the flux and sheet-thickness diagnostics on data with known answers, the
parameter checks, and a short 3D run against the 2D one."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from sphval.api import prepare, run
from sphval.cases import curtain as cc
from sphval.model import SceneError


# ------------------------------------------------------------------ θ_D from the mass flux
def test_matched_theta_carries_the_measured_148_g_per_s() -> None:
    """Coarse default (L/h = 32, Δr = 1/64 m, 26 particles a row, two layers): a row of
    26 × 2 particles of volume Δr³ every 0.1 s carries 0.148 kg/s when
    θ_D = 0.148 · 0.1 / (2650 · 52 · (1/64)³); the numbers written out here, not taken
    from the case."""
    s = prepare("curtain", {"dim": 3})
    p = s["parameters"]
    expected = 0.148 * 0.1 / (2650.0 * 26 * 2 * (1.0 / 64) ** 3)
    assert p["l_over_h"] == 32 and p["n_row"] == 26 and p["sheet_layers"] == 2
    assert p["theta_d"] == pytest.approx(expected, rel=1e-12)
    assert p["theta_d"] == pytest.approx(0.02815, rel=1e-3)
    assert cc.injected_flux(p) == pytest.approx(0.148, rel=1e-12)
    # one layer: twice the fraction; the --full resolution (L/h = 64, 52 a row)
    p1 = prepare("curtain", {"dim": 3, "sheet_layers": 1})["parameters"]
    assert p1["theta_d"] == pytest.approx(2 * expected, rel=1e-12)
    p64 = prepare("curtain", {"dim": 3, "l_over_h": 64, "n_row": 52})["parameters"]
    assert p64["theta_d"] == pytest.approx(
        0.148 * 0.1 / (2650.0 * 52 * 2 * (1.0 / 128) ** 3), rel=1e-12)
    # θ_D set by hand in 3D: the flux follows from it
    p3 = prepare("curtain", {"dim": 3, "theta_d": 0.0176})["parameters"]
    assert p3["mass_flux"] is None
    assert cc.injected_flux(p3) == pytest.approx(0.0176 * 2650 * 52 / 64**3 / 0.1, rel=1e-12)


def test_3d_scene_is_the_tank_periodic_in_x_and_z_with_the_sheet_centred() -> None:
    """Guard of the construction: domain, boundaries, the liquid block over the span and the
    source plane two layers thick at the middle of the span."""
    s = prepare("curtain", {"dim": 3})
    dr = 1.0 / 64
    assert s["domain"]["dim"] == 3 and s["domain"]["periodic"] == ["x", "z"]
    span = s["domain"]["hi"][2]
    assert span == pytest.approx(8 * dr)           # 0.125 m in whole layers
    src = s["sources"][0]
    assert src["lo"][2] == pytest.approx(0.5 * span - dr)
    assert src["hi"][2] == pytest.approx(0.5 * span + 0.75 * dr)
    assert src["velocity"] == [0.0, -0.25, 0.0]
    assert s["blocks"][0]["hi"][2] == pytest.approx(span)


@pytest.mark.parametrize("params, needle", [
    ({"dim": 4}, "dim = 4: allowed 2, 3"),
    ({"mass_flux": 0.148}, "mass_flux: applies to dim = 3 only"),
    ({"dim": 3, "theta_d": 0.01, "mass_flux": 0.1}, "theta_d and mass_flux both set"),
    ({"dim": 3, "mass_flux": 5.0}, "outside (0, 0.64)"),
    ({"dim": 3, "mass_flux": -1.0}, "mass_flux = -1: must be > 0"),
    ({"dim": 3, "sheet_layers": 9}, "thicker than span"),
    ({"dim": 3, "sheet_layers": 1.5}, "sheet_layers = 1.5: an integer"),
    ({"dim": 3, "span": 0.0}, "span = 0: must be > 0"),
])
def test_bad_3d_parameters_are_one_clear_line(params: dict, needle: str) -> None:
    with pytest.raises(SceneError) as exc:
        prepare("curtain", params)
    assert needle in str(exc.value) and "\n" not in str(exc.value)


# ------------------------------------------------------------------ diagnostics
def test_measured_flux_is_the_slope_of_the_mass_below_the_plane() -> None:
    """Dust mass below the plane 0 until 1.2 s, then 0.01 kg + 0.148 kg/s · (t − 1.2) plus a
    row's step of ±2 g: the fit from 0.5 s after the first sample with dust below (1.25 s)
    to inject_stop returns 0.148 kg/s to 1 %."""
    t = np.arange(0.0, 6.0001, 0.05)
    m = np.where(t > 1.225, 0.01 + 0.148 * (t - 1.2)
                 + 0.002 * np.sign(np.sin(20 * math.pi * t + 0.5)), 0.0)
    out = cc.measured_flux(pd.DataFrame({"t": t, "dust_mass_below": m}),
                           {"inject_stop": 10.0})
    assert out["flux_window_start"] == pytest.approx(1.75)
    assert out["flux_window_end"] == pytest.approx(6.0)
    assert out["measured_flux"] == pytest.approx(0.148, rel=0.01)
    # the injection stops at 3 s: the window ends there
    assert cc.measured_flux(pd.DataFrame({"t": t, "dust_mass_below": m}),
                            {"inject_stop": 3.0})["flux_window_end"] == 3.0
    # nothing crossed: no figure rather than 0
    assert cc.measured_flux(pd.DataFrame({"t": t, "dust_mass_below": 0 * t}),
                            {"inject_stop": 10.0}) == {}


def test_sheet_spread_uses_the_nearest_periodic_image() -> None:
    """A sheet at z = 0.01 in a span of 0.25 with particles at ±0.02 around it, some
    wrapped to z ≈ 0.24: rms 0.02 and the 2–98 % range 0.04 at each sampled depth."""
    rng = np.random.default_rng(3)
    n = 600
    z = 0.01 + np.where(rng.random(n) < 0.5, -0.02, 0.02)
    z = np.mod(z, 0.25)
    assert (z > 0.2).any()
    depth = rng.choice(np.array(cc.WIDTH_DEPTHS), n) + rng.uniform(-0.009, 0.009, n)
    out = cc.sheet_spread(cc.z_offset(z, {"z_axis": 0.01, "span": 0.25}), depth)
    assert out["sheet_rms_z"] == pytest.approx(0.02, rel=1e-9)
    for d in cc.WIDTH_DEPTHS:
        assert out[f"thickness_{d * 100:g}cm"] == pytest.approx(0.04, rel=1e-9)


# ------------------------------------------------------------------ 3D run against 2D
#: the 3D sheet that fills a periodic span of one layer is the 2D curtain in 3D form: the
#: same particles a row, the same θ_D and spacing; L/h = 16, 0.6 s
FILLED = {"l_over_h": 16, "n_row": 13, "theta_d": 0.0176, "t_end": 0.6,
          "output_interval": 0.05, "snapshots": []}


@pytest.fixture(scope="module")
def filled_pair() -> tuple:
    two = run(prepare("curtain", FILLED), threads=1)
    three = run(prepare("curtain", {**FILLED, "dim": 3, "span": 1.0 / 32,
                                    "sheet_layers": 1}), threads=1)
    return two, three


# Gates of the filled-span pair, measured (main, 2026-12-21) with a stated margin:
#: front depth at 0.6 s: 3D 0.046940 m against 2D 0.046947 m (1.5e-4 apart); gate 1 %
FRONT_REL_MAX = 0.01
#: gridded rms liquid speed at 0.6 s: 0.011938 against 0.012069 m/s (1.1 % apart); gate 4 %
RMS_REL_MAX = 0.04
#: ψ at the left vortex centre at 0.6 s: −2.291e-3 against −2.360e-3 m²/s (2.9 %); gate 6 %
PSI_REL_MAX = 0.06


def test_3d_sheet_filling_its_span_settles_as_the_2d_curtain(filled_pair: tuple) -> None:
    """A 3D sheet one layer thick in a periodic span of one layer is an unbounded sheet: the
    2D curtain computed with the 3D kernel, sources and grid.  Front depth, the stirring of
    the water (gridded rms, ψ at the vortex) and the vortex position agree with the 2D run
    within the measured gaps' margins; the 3D dust mass is the 2D mass per metre times the
    span (guard of the injection)."""
    two, three = filled_pair
    assert two.summary["status"] == three.summary["status"] == "ok"
    a, b = two.timeseries.iloc[-1], three.timeseries.iloc[-1]
    assert a.t == pytest.approx(0.6, abs=1e-3) and b.t == pytest.approx(0.6, abs=1e-3)
    assert abs(b.front_depth / a.front_depth - 1) < FRONT_REL_MAX
    assert abs(b.liquid_urms_grid / a.liquid_urms_grid - 1) < RMS_REL_MAX
    assert abs(b.vortex_left_psi / a.vortex_left_psi - 1) < PSI_REL_MAX
    assert b.vortex_left_x == a.vortex_left_x
    assert b.dust_mass_domain == pytest.approx(a.dust_mass_domain / 32, rel=1e-12)
    # one layer at the mid-plane of a periodic span: by symmetry it stays there
    assert three.timeseries.sheet_rms_z.abs().max() < 1e-12
