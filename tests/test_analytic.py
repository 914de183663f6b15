"""Tests of the analytic references in :mod:`sphval.analytic` against docs/model.md.

Printed numbers of docs/model.md are checked with a tolerance of half a unit in their last
printed digit (:func:`printed`), i.e. "agrees with the printed value after rounding".
Where our independent computation disagrees with a printed number, the test asserts the
computed value and a comment explains the discrepancy.
"""

from __future__ import annotations

import math
from decimal import Decimal
from typing import Any

import numpy as np
import pytest

from sphval import analytic as an

SAND_D = 0.26e-3
#: water at 20 °C and the 0.26 mm sand (docs/model.md §11)
KW: dict[str, Any] = {"rho_l": 1000.0, "mu": 1.0e-3, "d_p": SAND_D}
G = 9.81
NU = 1.0e-6


def printed(text: str) -> object:
    """``pytest.approx`` of a number printed in docs/model.md, +/- half a unit of the last digit."""
    exponent = Decimal(text).as_tuple().exponent
    assert isinstance(exponent, int)
    half_unit = 0.5 * 10.0**exponent
    return pytest.approx(float(text), abs=half_unit * (1.0 + 1e-9), rel=0.0)


# --------------------------------------------------------------------------------------
# drag laws (§3)
# --------------------------------------------------------------------------------------


def test_k_at_zero_slip_matches_section_3_3() -> None:
    k0 = an.drag_k_gidaspow_paper(0.98, 0.0, **KW)
    assert k0 == printed("5506")
    # closed form K(0) = 18 mu theta_D theta_L^-1.65 / d_p^2
    assert k0 == pytest.approx(18e-3 * 0.02 * 0.98**-1.65 / SAND_D**2, rel=1e-13)
    # the standard form differs at zero slip by the theta_L inside Re: factor 1/theta_L
    k0_std = an.drag_k_gidaspow_standard(0.98, 0.0, **KW)
    assert k0_std == pytest.approx(k0 / 0.98, rel=1e-13)


@pytest.mark.parametrize("law", ["gidaspow-paper", "gidaspow-standard"])
@pytest.mark.parametrize("blend", [False, True])
def test_k_finite_and_positive_at_zero_slip(law: str, blend: bool) -> None:
    theta_l = np.linspace(0.37, 0.9999, 400)
    k = an.drag_k(law, theta_l, 0.0, blend=blend, **KW)
    assert isinstance(k, np.ndarray)
    assert k.shape == theta_l.shape
    assert np.all(np.isfinite(k))
    assert np.all(k > 0.0)
    # continuous in the slip at 0 (no 0/0 from 24/Re * |u|); the Schiller-Naumann
    # correction grows like Re^0.687, i.e. ~4e-8 relative at |u| = 1e-12 m/s
    k_small = an.drag_k(law, theta_l, 1e-12, blend=blend, **KW)
    np.testing.assert_allclose(k_small, k, rtol=1e-6)
    # no dust, no drag
    assert an.drag_k(law, 1.0, 0.0, blend=blend, **KW) == pytest.approx(0.0, abs=1e-6)


def test_k_wen_yu_branch_formula() -> None:
    # K = (3/4) C_D rho_L theta_L theta_D |u| theta_L^-2.65 / d_p with the paper C_D (eq. 17)
    theta_l, slip = 0.9, 0.02
    re = SAND_D * slip / NU
    cd = 24.0 / re * math.sqrt(1.0 + 3.0 * re / 16.0)
    expected = 0.75 * cd * 1000.0 * theta_l * 0.1 * slip * theta_l**-2.65 / SAND_D
    assert an.drag_k_gidaspow_paper(theta_l, slip, **KW) == pytest.approx(expected, rel=1e-12)
    assert an.drag_coefficient(re, "paper") == pytest.approx(cd, rel=1e-14)
    # standard form: Schiller-Naumann with theta_L Re
    re_s = theta_l * re
    cd_s = 24.0 / re_s * (1.0 + 0.15 * re_s**0.687)
    expected_s = 0.75 * cd_s * 0.1 * theta_l * 1000.0 * slip * theta_l**-2.65 / SAND_D
    assert an.drag_k_gidaspow_standard(theta_l, slip, **KW) == pytest.approx(expected_s, rel=1e-12)


def test_k_standard_uses_cd_044_above_re_1000() -> None:
    theta_l, slip = 0.9, 10.0  # theta_L Re = 0.9 * 2600 > 1000
    expected = 0.75 * 0.44 * 0.1 * theta_l * 1000.0 * slip * theta_l**-2.65 / SAND_D
    assert an.drag_k_gidaspow_standard(theta_l, slip, **KW) == pytest.approx(expected, rel=1e-12)
    assert an.drag_coefficient(2000.0, "schiller-naumann") == 0.44


def test_k_ergun_branch_formulas() -> None:
    theta_l, slip = 0.7, 0.01
    td = 1.0 - theta_l
    paper = 150 * td**2 * 1e-3 / (theta_l**2 * SAND_D**2) + 1.75 * td * 1000 * slip / (
        theta_l * SAND_D
    )
    standard = 150 * td**2 * 1e-3 / (theta_l * SAND_D**2) + 1.75 * td * 1000 * slip / SAND_D
    assert an.drag_k_gidaspow_paper(theta_l, slip, **KW) == pytest.approx(paper, rel=1e-13)
    assert an.drag_k_gidaspow_standard(theta_l, slip, **KW) == pytest.approx(standard, rel=1e-13)
    a, b = an.ergun_coefficients(theta_l)
    assert a + b * slip == pytest.approx(paper, rel=1e-13)
    a_s, b_s = an.ergun_coefficients(theta_l, form="standard")
    assert a_s + b_s * slip == pytest.approx(standard, rel=1e-13)


@pytest.mark.parametrize(("slip", "ratio_paper"), [(0.001, "1.78"), (0.01, "1.66"), (0.03, "1.57")])
def test_switch_ratio_paper_form(slip: float, ratio_paper: str) -> None:
    # §3.4: K_Ergun / K_WenYu at theta_L = 0.8, reference-paper forms
    ratio = an.drag_k_ergun(0.8, slip, **KW) / an.drag_k_wen_yu(0.8, slip, **KW)
    assert ratio == printed(ratio_paper)
    # the law itself switches there: just below 0.8 Ergun, at 0.8 Wen-Yu
    below = an.drag_k_gidaspow_paper(0.8 - 1e-12, slip, **KW)
    at = an.drag_k_gidaspow_paper(0.8, slip, **KW)
    assert below / at == pytest.approx(ratio, rel=1e-9)


@pytest.mark.parametrize(
    ("slip", "ratio_std_ergun", "ratio_full_standard"),
    # §3.4 prints 1.43 / 1.33 / 1.25 for the "standard form".  Our computation reproduces
    # these only as (standard Ergun) / (paper Wen-Yu), i.e. only the Ergun form changed,
    # and then the first value is 1.4248, which rounds to 1.42, not 1.43 (printed value
    # off by one in the last digit).  For the complete standard Gidaspow law (its own
    # Wen-Yu branch with Schiller-Naumann C_D and theta_L in Re, which is 1/theta_L = 1.25x
    # larger at low Re) the jump is much smaller: 1.11 / 1.04 / 1.03.
    [(0.001, 1.4248, 1.1106), (0.01, 1.3255, 1.0362), (0.03, 1.2531, 1.0297)],
)
def test_switch_ratio_standard_form(
    slip: float, ratio_std_ergun: float, ratio_full_standard: float
) -> None:
    ergun_std = an.drag_k_ergun(0.8, slip, form="standard", **KW)
    wen_yu_paper = an.drag_k_wen_yu(0.8, slip, form="paper", **KW)
    wen_yu_std = an.drag_k_wen_yu(0.8, slip, form="standard", **KW)
    assert ergun_std / wen_yu_paper == pytest.approx(ratio_std_ergun, abs=1e-4)
    assert ergun_std / wen_yu_std == pytest.approx(ratio_full_standard, abs=1e-4)
    if slip > 0.001:  # the printed 1.33 and 1.25 agree with the (std Ergun)/(paper Wen-Yu) reading
        assert ergun_std / wen_yu_paper == printed({0.01: "1.33", 0.03: "1.25"}[slip])
    # standard law: Ergun for theta_L <= 0.8, Wen-Yu above
    at = an.drag_k_gidaspow_standard(0.8, slip, **KW)
    above = an.drag_k_gidaspow_standard(0.8 + 1e-12, slip, **KW)
    assert at / above == pytest.approx(ratio_full_standard, abs=1e-4)


@pytest.mark.parametrize("law", ["gidaspow-paper", "gidaspow-standard"])
@pytest.mark.parametrize("slip", [0.0, 0.001, 0.03, 0.5])
def test_blend_is_continuous_across_switch(law: str, slip: float) -> None:
    eps = 1e-9
    below = float(an.drag_k(law, 0.8 - eps, slip, blend=True, **KW))
    above = float(an.drag_k(law, 0.8 + eps, slip, blend=True, **KW))
    # measured (2026-12-18): <= 1.6e-7 over the laws and slips (the slope across 2 eps);
    # gate 4e-7 (was 1e-6)
    assert abs(below - above) / above < 4e-7
    # without blending there is a jump of 3 % or more (measured: at least 1.0297, the
    # standard law; 1.566 the paper's)
    jump = an.drag_k(law, 0.8 - eps, slip, **KW) / an.drag_k(law, 0.8 + eps, slip, **KW)
    assert jump > 1.025
    # fine grid: no jumps anywhere (max relative step bounded by the grid spacing;
    # measured 8.1e-4, gate 2e-3 = 2.5x)
    theta_l = np.linspace(0.7, 0.9, 20001)
    k = np.asarray(an.drag_k(law, theta_l, slip, blend=True, **KW))
    assert np.max(np.abs(np.diff(k)) / k[1:]) < 2e-3
    # at theta_D = 0.2 the blend weight is 1/2: K is the mean of the two branches
    assert an.drag_blend_weight(0.8) == pytest.approx(0.5, abs=1e-12)
    form = "paper" if law == "gidaspow-paper" else "standard"
    mean = 0.5 * (
        an.drag_k_ergun(0.8, slip, form=form, **KW) + an.drag_k_wen_yu(0.8, slip, form=form, **KW)
    )
    assert an.drag_k(law, 0.8, slip, blend=True, **KW) == pytest.approx(mean, rel=1e-12)


def test_blend_weight_limits() -> None:
    # phi = 1/2 + arctan(262.5 (theta_D - 0.2))/pi: ~0 for dilute, ~1 for dense
    assert an.drag_blend_weight(0.98) == pytest.approx(1.0 / (math.pi * 262.5 * 0.18), rel=1e-3)
    assert an.drag_blend_weight(0.5) > 0.99


def test_drag_k_vectorised_broadcasting() -> None:
    theta_l = np.array([[0.75], [0.85], [0.98]])
    slip = np.array([0.0, 0.01, 0.1])
    k = an.drag_k_gidaspow_paper(theta_l, slip, **KW)
    assert isinstance(k, np.ndarray)
    assert k.shape == (3, 3)
    for i in range(3):
        for j in range(3):
            assert k[i, j] == pytest.approx(
                an.drag_k_gidaspow_paper(float(theta_l[i, 0]), float(slip[j]), **KW), rel=1e-14
            )
    assert isinstance(an.drag_k_gidaspow_paper(0.9, 0.01, **KW), float)


def test_drag_k_dispatcher() -> None:
    assert an.drag_k("gidaspow-paper", 0.9, 0.02, **KW) == an.drag_k_gidaspow_paper(0.9, 0.02, **KW)
    assert an.drag_k("gidaspow-standard", 0.9, 0.02, **KW) == an.drag_k_gidaspow_standard(
        0.9, 0.02, **KW
    )
    assert an.drag_k("constant", 0.9, 0.02, k_const=123.0) == 123.0
    k = an.drag_k("constant", np.array([0.9, 0.95]), 0.0, k_const=5.0)
    np.testing.assert_array_equal(k, [5.0, 5.0])
    with pytest.raises(ValueError, match="k_const"):
        an.drag_k("constant", 0.9, 0.02)
    with pytest.raises(ValueError, match=r"law must be one of .*gidaspow-paper.*constant"):
        an.drag_k("wen-yu", 0.9, 0.02)


def test_drag_bad_arguments() -> None:
    with pytest.raises(ValueError, match=r"d_p must be a finite number > 0"):
        an.drag_k_gidaspow_paper(0.9, 0.01, rho_l=1000.0, mu=1e-3, d_p=-1e-4)
    with pytest.raises(ValueError, match=r"mu must be a finite number > 0"):
        an.drag_k_gidaspow_standard(0.9, 0.01, rho_l=1000.0, mu=0.0, d_p=1e-4)
    with pytest.raises(ValueError, match=r"theta_l must lie in \(0.36, 1\].*\[0, 0.64\)"):
        an.drag_k_gidaspow_paper(0.3, 0.01, **KW)
    with pytest.raises(ValueError, match=r"theta_l must lie in \(0.36, 1\]"):
        an.drag_k_gidaspow_paper(1.01, 0.01, **KW)
    with pytest.raises(ValueError, match=r"slip must be >= 0"):
        an.drag_k_gidaspow_paper(0.9, -0.01, **KW)
    with pytest.raises(ValueError, match=r"theta_l must be finite"):
        an.drag_k_gidaspow_paper(float("nan"), 0.01, **KW)
    with pytest.raises(ValueError, match=r"form must be one of 'paper', 'standard'"):
        an.drag_k_ergun(0.7, 0.01, form="ergun", **KW)
    with pytest.raises(ValueError, match=r"k_const must be a finite number > 0"):
        an.drag_k_constant(0.9, 0.0, k_const=-1.0)


# --------------------------------------------------------------------------------------
# settling velocity of the uniform layer (§4.5)
# --------------------------------------------------------------------------------------

# docs/model.md §4.5 table: theta_D, w, v_D, v_L, K, t_s (as printed)
SETTLING_TABLE = [
    ("0.00176", "0.03634", "-0.03628", "0.000064", "782.5", "5.96e-3"),
    ("0.005", "0.03611", "-0.03593", "0.000181", "2230", "5.94e-3"),
    ("0.01", "0.03574", "-0.03539", "0.000357", "4483", "5.91e-3"),
    # printed t_s = 5.87e-3; computed 5.8649e-3, which rounds to 5.86e-3 (the printed
    # value looks double-rounded, 5.8649 -> 5.865 -> 5.87); the computed value is used
    ("0.0176", "0.03519", "-0.03457", "0.000619", "7952", "5.86e-3"),
    ("0.02", "0.03502", "-0.03432", "0.000700", "9059", "5.85e-3"),
    ("0.05", "0.03289", "-0.03124", "0.001644", "23378", "5.67e-3"),
    ("0.10", "0.02946", "-0.02651", "0.002946", "49451", "5.36e-3"),
    ("0.15", "0.02619", "-0.02226", "0.003928", "78801", "5.04e-3"),
    ("0.20", "0.02308", "-0.01847", "0.004617", "112194", "4.72e-3"),
    # theta_D = 0.25 is on the Ergun branch.  Printed K = 271618; computed 271617.49,
    # which rounds to 271617 (again double rounding); the computed value is used
    ("0.25", "0.01117", "-0.00838", "0.002793", "271617", "2.44e-3"),
]


@pytest.mark.parametrize(("theta_d", "w", "v_d", "v_l", "k", "t_s"), SETTLING_TABLE)
def test_settling_table(theta_d: str, w: str, v_d: str, v_l: str, k: str, t_s: str) -> None:
    sol = an.settling_velocity(float(theta_d))
    assert sol.w == printed(w)
    assert sol.v_dust == printed(v_d)
    assert sol.v_liquid == printed(v_l)
    assert sol.k == printed(k)
    assert sol.t_s == printed(t_s)
    # internal consistency: the slip balance, zero volume flux, definitions
    td = float(theta_d)
    tl = 1.0 - td
    assert sol.k * sol.w == pytest.approx(G * td * tl * 1650.0, rel=1e-12)
    assert tl * sol.v_liquid + td * sol.v_dust == pytest.approx(0.0, abs=1e-16)
    assert sol.w == pytest.approx(sol.v_liquid - sol.v_dust, rel=1e-14)
    assert sol.k == pytest.approx(an.drag_k_gidaspow_paper(tl, sol.w, **KW), rel=1e-14)
    assert sol.t_s == pytest.approx(td * 2650.0 / sol.k, rel=1e-14)
    assert sol.t_rel == pytest.approx(an.relaxation_time(tl * 1000.0, td * 2650.0, sol.k))
    assert sol.re == pytest.approx(SAND_D * sol.w / NU, rel=1e-12)


def test_settling_worked_example_section_4_5() -> None:
    sol = an.settling_velocity()  # defaults = the worked example
    assert sol.w == printed("0.03502")
    assert sol.re == printed("9.11")
    assert sol.k == printed("9059")
    assert sol.t_s == printed("5.85e-3")
    assert sol.v_dust == printed("-0.03432")
    assert sol.v_liquid == printed("0.00070")
    assert sol.slip == sol.w


def test_settling_theta_d_025_is_on_ergun_branch() -> None:
    sol = an.settling_velocity(0.25)
    assert 1.0 - sol.theta_d < 0.8
    a, b = an.ergun_coefficients(0.75)
    assert sol.k == pytest.approx(a + b * sol.w, rel=1e-13)
    # the slip jumps from 0.0231 to 0.0112 m/s between theta_D = 0.20 and 0.25 (§3.4)
    assert an.settling_velocity(0.20).w == printed("0.0231")
    assert sol.w == printed("0.0112")


def test_settling_sensitivity_variants() -> None:
    # §4.5: without counterflow (liquid at rest), same slip
    no_cf = an.settling_velocity(counterflow=False)
    assert no_cf.v_dust == printed("-0.03502")
    assert no_cf.v_liquid == 0.0
    assert no_cf.w == an.settling_velocity().w
    # pure-water hydrostatic gradient for buoyancy
    assert an.settling_velocity(buoyancy="liquid").v_dust == printed("-0.03485")
    # standard Gidaspow / Wen-Yu with Schiller-Naumann and theta_L in Re
    assert an.settling_velocity(drag_law="gidaspow-standard").v_dust == printed("-0.03332")


def test_settling_dilute_limit_is_single_grain() -> None:
    sol = an.settling_velocity(0.0)
    assert sol.w == pytest.approx(an.single_grain_velocity(cd="paper"), rel=1e-12)
    assert sol.v_dust == pytest.approx(-sol.w)
    assert sol.v_liquid == 0.0
    assert sol.k == 0.0
    assert math.isfinite(sol.t_s)
    assert sol.t_s > 0.0
    # §6.2 quotes this limit as 0.03647 m/s and the model's effective hindrance exponent ~3.0
    assert sol.w == printed("0.03647")
    n_eff = math.log(an.settling_velocity(0.02).v_dust / -sol.w) / math.log(0.98)
    assert n_eff == printed("3.0")
    std = an.settling_velocity(0.0, drag_law="gidaspow-standard")
    assert std.w == pytest.approx(an.single_grain_velocity(cd="schiller-naumann"), rel=1e-12)


def test_settling_stokes_limit() -> None:
    # §4.5: for tiny grains w -> v_Stokes theta_L^2.65 and v_D -> v_Stokes theta_L^3.65
    d_p = 2e-6
    v_st = an.stokes_velocity(d_p=d_p)
    for theta_d in (0.0, 0.02, 0.1, 0.2):
        sol = an.settling_velocity(theta_d, d_p=d_p)
        tl = 1.0 - theta_d
        # measured 6.7e-7 (the Re = 0.0 limit is not reached exactly at d_p = 2 um);
        # gate 2e-6 (was 1e-4)
        assert sol.w == pytest.approx(v_st * tl**2.65, rel=2e-6)
        assert -sol.v_dust == pytest.approx(v_st * tl**3.65, rel=2e-6)
    # 20 um silt (§10 item 1): v_ref ~ Stokes theta_L^3.65 ~ 3.3e-4 m/s; §3.5: t_s ~ 57 us
    silt = an.settling_velocity(0.02, d_p=20e-6)
    assert -silt.v_dust == printed("3.3e-4")
    assert silt.t_s == printed("57e-6")


def test_settling_monotone_in_theta_d_on_wen_yu_branch() -> None:
    theta_d = np.linspace(0.0, 0.2, 81)
    sols = [an.settling_velocity(float(td)) for td in theta_d]
    v_dust = np.array([s.v_dust for s in sols])
    w = np.array([s.w for s in sols])
    assert np.all(np.diff(v_dust) > 0.0)  # |v_D| decreases: more hindrance
    assert np.all(np.diff(w) < 0.0)
    assert np.all(v_dust < 0.0)


def test_settling_constant_law_and_buoyant_dust() -> None:
    sol = an.settling_velocity(0.02, drag_law="constant", k_const=1.0e4)
    assert sol.w == pytest.approx(G * 0.02 * 0.98 * 1650.0 / 1.0e4, rel=1e-14)
    assert sol.k == 1.0e4
    # light dust rises: negative slip, positive dust velocity
    light = an.settling_velocity(0.02, rho_d=800.0)
    assert light.w < 0.0
    assert light.v_dust > 0.0
    assert light.k * abs(light.w) == pytest.approx(G * 0.02 * 0.98 * 200.0, rel=1e-12)
    neutral = an.settling_velocity(0.02, rho_d=1000.0)
    assert neutral.w == 0.0
    assert neutral.v_dust == 0.0


def test_settling_bad_arguments() -> None:
    with pytest.raises(ValueError, match=r"theta_d must lie in \[0, 0.64\)"):
        an.settling_velocity(0.64)
    with pytest.raises(ValueError, match=r"theta_d must lie in \[0, 0.64\)"):
        an.settling_velocity(-0.01)
    with pytest.raises(ValueError, match=r"d_p must be a finite number > 0"):
        an.settling_velocity(0.02, d_p=-0.26e-3)
    with pytest.raises(ValueError, match=r"drag_law must be one of 'gidaspow-paper'"):
        an.settling_velocity(0.02, drag_law="stokes")
    with pytest.raises(ValueError, match="k_const"):
        an.settling_velocity(0.02, drag_law="constant")
    with pytest.raises(ValueError, match=r"buoyancy must be one of 'mixture', 'liquid'"):
        an.settling_velocity(0.02, buoyancy="water")


# --------------------------------------------------------------------------------------
# single grain and hindered settling (§6.1, §6.2)
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("cd", "w", "re"),
    [
        ("paper", "0.0365", "9.5"),
        ("schiller-naumann", "0.0359", "9.3"),
        ("stokes", "0.0608", "15.8"),
    ],
)
def test_single_grain_velocity(cd: str, w: str, re: str) -> None:
    speed = an.single_grain_velocity(cd=cd)
    assert speed == printed(w)
    reynolds = SAND_D * speed / NU
    assert reynolds == printed(re)
    # force balance C_D(Re) w^2 = (4/3) g d_p R
    assert an.drag_coefficient(reynolds, cd) * speed**2 == pytest.approx(
        4.0 / 3.0 * G * SAND_D * 1.65, rel=1e-12
    )


def test_drag_coefficients_at_sand_reynolds_number() -> None:
    # §3.2: "at the sand value Re ~ 9.3-9.5: paper C_D = 4.22, Schiller-Naumann 4.36",
    # each evaluated at its own terminal Reynolds number
    re_paper = SAND_D * an.single_grain_velocity(cd="paper") / NU
    re_sn = SAND_D * an.single_grain_velocity(cd="schiller-naumann") / NU
    assert an.drag_coefficient(re_paper, "paper") == printed("4.22")
    assert an.drag_coefficient(re_sn, "schiller-naumann") == printed("4.36")
    with pytest.raises(ValueError, match="re must be > 0"):
        an.drag_coefficient(0.0)


@pytest.mark.parametrize(
    ("c2", "w", "re"), [(1.0, "0.0336", "8.7"), (0.4, "0.0402", "10.4"), (1.2, "0.0322", "8.4")]
)
def test_ferguson_church(c2: float, w: str, re: str) -> None:
    speed = an.ferguson_church(c2=c2)
    assert speed == printed(w)
    assert SAND_D * speed / NU == printed(re)


def test_single_grain_bad_arguments() -> None:
    with pytest.raises(ValueError, match=r"d_p must be a finite number > 0"):
        an.single_grain_velocity(d_p=0.0)
    with pytest.raises(ValueError, match=r"cd must be one of 'paper', 'schiller-naumann'"):
        an.single_grain_velocity(cd="newton")
    with pytest.raises(ValueError, match=r"c2 must be a finite number > 0"):
        an.ferguson_church(c2=-1.0)


def test_richardson_zaki_exponent_pieces() -> None:
    re = np.array([0.0, 0.1, 0.5, 1.0, 10.0, 499.0, 500.0, 1e4])
    n = an.richardson_zaki_exponent(re)
    expected = [4.65, 4.65, 4.4 * 0.5**-0.03, 4.4, 4.4 * 10**-0.1, 4.4 * 499**-0.1, 2.4, 2.4]
    np.testing.assert_allclose(n, expected, rtol=1e-14)
    with pytest.raises(ValueError, match="re_t must be >= 0"):
        an.richardson_zaki_exponent(-1.0)


def test_garside_al_dibouni_exponent_solves_relation() -> None:
    re = np.array([0.0, 0.5, 8.7, 100.0, 1e5])
    n = an.garside_al_dibouni_exponent(re)
    assert isinstance(n, np.ndarray)
    np.testing.assert_allclose((5.1 - n[1:]) / (n[1:] - 2.7), 0.1 * re[1:] ** 0.9, rtol=1e-12)
    assert n[0] == pytest.approx(5.1)
    assert 2.7 < n[-1] < 2.71


@pytest.mark.parametrize(
    ("source", "n_rz", "v_rz", "n_gad", "v_gad"),
    [
        # §6.2: w_t = 0.0336 (F&C natural sand, Re_t = 8.7)
        ("ferguson-church", "3.54", "0.0312", "4.11", "0.0309"),
        # §6.2: w_t = 0.0359 (Schiller-Naumann single grain); exponents not printed
        ("schiller-naumann", None, "0.0334", None, "0.0330"),
    ],
)
def test_hindered_settling_section_6_2(
    source: str, n_rz: str | None, v_rz: str, n_gad: str | None, v_gad: str
) -> None:
    # The printed results follow from the *unrounded* w_t (0.033557 and 0.035857 m/s).
    # Plugging in the rounded 0.0336 / 0.0359 instead gives 0.0313 (R-Z) and 0.0331
    # (G&AD) in the last digit, so the unrounded values are used here.
    if source == "ferguson-church":
        w_t = an.ferguson_church()
        assert w_t == printed("0.0336")
    else:
        w_t = an.single_grain_velocity(cd="schiller-naumann")
        assert w_t == printed("0.0359")
    re_t = SAND_D * w_t / NU
    n1 = an.richardson_zaki_exponent(re_t)
    n2 = an.garside_al_dibouni_exponent(re_t)
    if n_rz is not None:
        assert n1 == printed(n_rz)
    if n_gad is not None:
        assert n2 == printed(n_gad)
    assert an.hindered_velocity(w_t, 0.02, n1) == printed(v_rz)
    assert an.hindered_velocity(w_t, 0.02, n2) == printed(v_gad)


def test_hindered_velocity_vectorised_and_checked() -> None:
    v = an.hindered_velocity(0.03, np.array([0.0, 0.1, 0.2]), 4.65)
    np.testing.assert_allclose(v, 0.03 * np.array([1.0, 0.9, 0.8]) ** 4.65, rtol=1e-14)
    with pytest.raises(ValueError, match=r"theta_d must lie in \[0, 0.64\)"):
        an.hindered_velocity(0.03, 0.7, 4.65)


# --------------------------------------------------------------------------------------
# hydrostatics (§6.3, §4.4)
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("depth", "p_bottom", "rho_bottom"), [(1.0, "9856", "1009.36"), (0.33, "3242", "1003.14")]
)
def test_tait_hydrostatic_section_6_3(depth: float, p_bottom: str, rho_bottom: str) -> None:
    p, rho = an.tait_hydrostatic(0.0, depth, rho0=1000.0, s=32.0, gamma=7.0, g=G)
    assert p == printed(p_bottom)
    assert rho == printed(rho_bottom)


def test_tait_hydrostatic_is_consistent() -> None:
    y = np.linspace(0.0, 1.0, 201)
    p, rho = an.tait_hydrostatic(y, 1.0)
    assert isinstance(p, np.ndarray)
    assert isinstance(rho, np.ndarray)
    assert p[-1] == 0.0
    assert rho[-1] == 1000.0
    # EOS: p = (s^2 rho0/gamma)[(rho/rho0)^gamma - 1]
    np.testing.assert_allclose(p, 1024e3 / 7 * ((rho / 1000.0) ** 7 - 1.0), rtol=1e-10, atol=1e-9)
    # hydrostatic balance dp/dy = -rho g (central differences, O(dy^2))
    dpdy = np.gradient(p, y)
    np.testing.assert_allclose(dpdy[1:-1], -rho[1:-1] * G, rtol=1e-8)
    # rho0 g H = 9810 Pa is the incompressible value; compressibility adds ~0.5 %: to first
    # order g H / (2 s^2) = 4.790e-3 of it (rho = rho0 (1 + p/(rho0 s^2))); measured
    # 4.7155e-3, 7.4e-5 below the first-order figure (the gamma term); gate 2e-4
    assert abs(p[0] / 9810.0 - 1.0 - G * 1.0 / (2.0 * 32.0**2)) < 2e-4


def test_tait_hydrostatic_gamma_one_is_exponential() -> None:
    p, rho = an.tait_hydrostatic(0.0, 1.0, s=10.0, gamma=1.0)
    assert rho == pytest.approx(1000.0 * math.exp(G / 100.0), rel=1e-14)
    assert p == pytest.approx(100.0 * (rho - 1000.0), rel=1e-14)
    # continuous in gamma at 1
    p_near, rho_near = an.tait_hydrostatic(0.0, 1.0, s=10.0, gamma=1.0 + 1e-7)
    # measured 1.6e-10 (p) and 1.3e-9 (rho) at gamma = 1 + 1e-7; gate 4e-9 (was 1e-6)
    assert p_near == pytest.approx(p, rel=4e-9)
    assert rho_near == pytest.approx(rho, rel=4e-9)
    # independent check by the ODE integrator
    p_ode = an.mixture_hydrostatic_pressure(0.0, 1.0, theta_d=0.0, s=10.0, gamma=1.0)
    assert p_ode == pytest.approx(p, rel=1e-10)


def test_mixture_hydrostatic_reduces_to_tait_without_dust() -> None:
    y = np.linspace(0.0, 1.0, 37)
    p_mix = an.mixture_hydrostatic_pressure(y, 1.0, 0.7, 0.9, 0.0)
    p_tait, _ = an.tait_hydrostatic(y, 1.0)
    np.testing.assert_allclose(p_mix, p_tait, rtol=1e-10, atol=1e-8)


def test_mixture_hydrostatic_section_4_4() -> None:
    p_tait, _ = an.tait_hydrostatic(0.0, 1.0)
    p_mix = an.mixture_hydrostatic_pressure(0.0)  # defaults: H = 1, layer 0.7-0.9, theta_D 0.02
    assert p_tait == printed("9856")
    # §4.4 prints "+64.7 Pa of extra weight (0.2 m x 33 kg/m^3 x g)".  That is the
    # incompressible estimate 0.2 theta_D (rho_D - rho0) g = 64.746 Pa.  The exact
    # integral of dp/dy = -rho_mix(p) g with the Tait EOS at s = 32 m/s gives 65.15 Pa:
    # the extra load compresses the liquid below the layer (rho_L rises by ~dp/c^2), which
    # adds ~0.4 Pa.  The printed 64.7 is therefore only the incompressible approximation.
    assert p_mix - p_tait == pytest.approx(65.15, abs=0.005)
    # the incompressible limit (very large s) reproduces the printed estimate
    p_mix_inc = an.mixture_hydrostatic_pressure(0.0, s=1.0e5)
    p_tait_inc, _ = an.tait_hydrostatic(0.0, 1.0, s=1.0e5)
    assert p_mix_inc - p_tait_inc == printed("64.7")
    assert p_mix_inc - p_tait_inc == pytest.approx(0.2 * 0.02 * 1650.0 * G, rel=1e-6)


def test_mixture_hydrostatic_profile_shape() -> None:
    y = np.array([1.0, 0.95, 0.9, 0.8, 0.7, 0.3, 0.0])
    p = an.mixture_hydrostatic_pressure(y)
    assert isinstance(p, np.ndarray)
    p_tait = np.asarray(an.tait_hydrostatic(y, 1.0)[0])
    assert p[0] == 0.0
    # above the layer: pure liquid
    assert p[1] == pytest.approx(p_tait[1], rel=1e-11)
    assert p[2] == pytest.approx(p_tait[2], rel=1e-11)
    # inside the layer the gradient is that of the mixture: theta_L rho_L + theta_D rho_D
    eps = 1e-4
    p_pair = np.asarray(an.mixture_hydrostatic_pressure(np.array([0.8 + eps, 0.8 - eps])))
    rho_l = 1000.0 * (1.0 + float(p[3]) / (1000.0 * 32.0**2 / 7.0)) ** (1.0 / 7.0)
    rho_mix = 0.98 * rho_l + 0.02 * 2650.0
    # measured 8.9e-13 (the profile is exact within the layer); gate 3e-12 (was 1e-7)
    assert (p_pair[1] - p_pair[0]) / (2 * eps) == pytest.approx(rho_mix * G, rel=3e-12)
    assert np.all(np.diff(p) > 0.0)
    # scalar in, float out
    assert isinstance(an.mixture_hydrostatic_pressure(0.5), float)


def test_hydrostatic_bad_arguments() -> None:
    with pytest.raises(ValueError, match="y must be <= surface_y"):
        an.tait_hydrostatic(1.5, 1.0)
    with pytest.raises(ValueError, match=r"gamma must be a finite number >= 1"):
        an.tait_hydrostatic(0.0, 1.0, gamma=0.5)
    with pytest.raises(ValueError, match=r"s must be a finite number > 0"):
        an.mixture_hydrostatic_pressure(0.0, s=0.0)
    with pytest.raises(ValueError, match=r"theta_d must lie in \[0, 0.64\)"):
        an.mixture_hydrostatic_pressure(0.0, theta_d=0.9)
    with pytest.raises(ValueError, match="layer_lo must be <= layer_hi"):
        an.mixture_hydrostatic_pressure(0.0, layer_lo=0.9, layer_hi=0.7)


# --------------------------------------------------------------------------------------
# DUSTYBOX and DUSTYWAVE (§6.5)
# --------------------------------------------------------------------------------------


def test_dustybox_constant_k_closed_form_vs_ode() -> None:
    rl, rd, k = 980.0, 53.0, 9059.0
    t_rel = an.relaxation_time(rl, rd, k)
    assert t_rel == pytest.approx(rl * rd / (k * (rl + rd)))
    t = np.linspace(0.0, 10.0 * t_rel, 41)
    u_l, u_d = an.dustybox_constant_k(t, rl, rd, 0.0, -0.25, k)
    u_l_ode, u_d_ode = an.dustybox_ode(t, rl, rd, 0.0, -0.25, lambda _w: k)
    # ODE (DOP853) against the closed form: measured 9.6e-13 (u_L), 1.8e-11 (u_D); gate
    # 5e-11 (was 1e-10)
    np.testing.assert_allclose(u_l_ode, u_l, rtol=0.0, atol=5e-11)
    np.testing.assert_allclose(u_d_ode, u_d, rtol=0.0, atol=5e-11)
    np.testing.assert_allclose(np.asarray(u_l) - np.asarray(u_d), 0.25 * np.exp(-t / t_rel))
    # barycentric velocity conserved
    np.testing.assert_allclose(rl * np.asarray(u_l) + rd * np.asarray(u_d), rd * -0.25, rtol=1e-13)


@pytest.mark.parametrize("du_sign", [1.0, -1.0])
def test_dustybox_ergun_closed_form_vs_ode(du_sign: float) -> None:
    theta_l = 0.7  # Ergun branch of the reference-paper law
    a, b = an.ergun_coefficients(theta_l)
    rl, rd = theta_l * 1000.0, (1.0 - theta_l) * 2650.0
    u_l0, u_d0 = 0.1 * du_sign, -0.4 * du_sign
    lam = a * (1.0 / rl + 1.0 / rd)
    t = np.linspace(0.0, 8.0 / lam, 33)
    u_l, u_d = an.dustybox_ergun(t, rl, rd, u_l0, u_d0, a, b)

    def k_law(w: float) -> float:
        return float(an.drag_k_gidaspow_paper(theta_l, w, **KW))

    u_l_ode, u_d_ode = an.dustybox_ode(t, rl, rd, u_l0, u_d0, k_law)
    # measured 1.2e-12 / 1.0e-12 (either sign); gate 3.5e-12 (was 1e-9)
    np.testing.assert_allclose(u_l_ode, u_l, rtol=0.0, atol=3.5e-12)
    np.testing.assert_allclose(u_d_ode, u_d, rtol=0.0, atol=3.5e-12)
    du = np.asarray(u_l) - np.asarray(u_d)
    assert np.all(np.sign(du) == du_sign)
    assert np.all(np.diff(np.abs(du)) < 0.0)


def test_dustybox_pure_quadratic_limit() -> None:
    rl, rd, b = 1.0, 2.0, 3.0
    t = np.array([0.0, 0.1, 1.0, 10.0])
    u_l, u_d = an.dustybox_ergun(t, rl, rd, 1.0, 0.0, 0.0, b)
    du = np.asarray(u_l) - np.asarray(u_d)
    np.testing.assert_allclose(du, 1.0 / (1.0 + b * 1.5 * t), rtol=1e-14)
    u_l_ode, _ = an.dustybox_ode(t, rl, rd, 1.0, 0.0, lambda w: b * w)
    # measured 6.6e-12; gate 2e-11 (was 1e-9)
    np.testing.assert_allclose(u_l_ode, u_l, rtol=0.0, atol=2e-11)
    # B = 0 reduces to the constant-K exponential
    u_l_b0, _ = an.dustybox_ergun(t, rl, rd, 1.0, 0.0, 2.0, 0.0)
    u_l_c, _ = an.dustybox_constant_k(t, rl, rd, 1.0, 0.0, 2.0)
    np.testing.assert_allclose(u_l_b0, u_l_c, rtol=1e-14)


@pytest.mark.parametrize("method", ["DOP853", "Radau"])
def test_dustybox_wen_yu_ode(method: str) -> None:
    # sedimentation layer: theta_D = 0.02, dust injected at 0.25 m/s through still water
    theta_l = 0.98
    rl, rd = theta_l * 1000.0, 0.02 * 2650.0

    def k_law(w: float) -> float:
        return float(an.drag_k_gidaspow_paper(theta_l, w, **KW))

    t = np.array([0.02, 0.0, 0.005, 0.001, 0.05])  # unsorted on purpose
    u_l, u_d = an.dustybox_ode(t, rl, rd, 0.0, -0.25, k_law, method=method)
    u_l_ref, u_d_ref = an.dustybox_ode(t, rl, rd, 0.0, -0.25, k_law, method="DOP853")
    # Radau against DOP853: measured 1.2e-13 (u_L), 2.2e-12 (u_D); gate 6e-12 (was 1e-9)
    np.testing.assert_allclose(u_l, u_l_ref, rtol=0.0, atol=6e-12)
    np.testing.assert_allclose(u_d, u_d_ref, rtol=0.0, atol=6e-12)
    du = np.asarray(u_l) - np.asarray(u_d)
    assert du[1] == 0.25
    # K is increasing in |du|, so the decay is bracketed by the exponentials with
    # K(|du0|) (fastest) and K(0) (slowest)
    t_fast = an.relaxation_time(rl, rd, k_law(0.25))
    t_slow = an.relaxation_time(rl, rd, k_law(0.0))
    assert np.all(du <= 0.25 * np.exp(-t / t_slow) + 1e-15)
    assert np.all(du >= 0.25 * np.exp(-t / t_fast) - 1e-15)
    # momentum conserved
    np.testing.assert_allclose(rl * np.asarray(u_l) + rd * np.asarray(u_d), rd * -0.25, rtol=1e-12)
    # scalar t
    u_l_s, u_d_s = an.dustybox_ode(0.005, rl, rd, 0.0, -0.25, k_law)
    assert isinstance(u_l_s, float)
    assert u_d_s == pytest.approx(float(np.asarray(u_d)[2]), abs=1e-12)  # measured 2.4e-13


def test_dustybox_bad_arguments() -> None:
    with pytest.raises(ValueError, match="t must be >= 0"):
        an.dustybox_constant_k(-1.0, 1.0, 1.0, 0.0, 1.0, 1.0)
    with pytest.raises(ValueError, match=r"rhohat_d must be a finite number > 0"):
        an.dustybox_constant_k(1.0, 1.0, 0.0, 0.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="a and b must not both be 0"):
        an.dustybox_ergun(1.0, 1.0, 1.0, 0.0, 1.0, 0.0, 0.0)
    with pytest.raises(ValueError, match=r"method must be one of 'DOP853', 'Radau'"):
        an.dustybox_ode(1.0, 1.0, 1.0, 0.0, 1.0, lambda _w: 1.0, method="RK45")


# §6.5: roots for c = 1, rhohat_L = rhohat_D = 1, k = 2 pi, as printed (complex pair, real root)
DUSTYWAVE_ROOTS = [
    (0.01, "-0.00500", "6.28318", "-0.01000"),
    (1.0, "-0.48701", "6.18400", "-1.02597"),
    (10.0, "-0.49216", "4.52976", "-19.01568"),
    (100.0, "-0.04935", "4.44371", "-199.9013"),
    (1000.0, "-0.00493", "4.44289", "-1999.990"),
]


@pytest.mark.parametrize(("k_drag", "re_pair", "im_pair", "re_real"), DUSTYWAVE_ROOTS)
def test_dustywave_roots(k_drag: float, re_pair: str, im_pair: str, re_real: str) -> None:
    roots = an.dustywave_roots(2.0 * math.pi, 1.0, 1.0, 1.0, k_drag)
    assert roots.shape == (3,)
    real = roots[np.abs(roots.imag) < 1e-9]
    pair = roots[roots.imag > 1e-9]
    assert real.size == 1
    assert pair.size == 1
    assert pair[0].real == printed(re_pair)
    assert pair[0].imag == printed(im_pair)
    assert real[0].real == printed(re_real)
    assert np.conj(pair[0]) in roots
    # each root satisfies the cubic
    ck2 = (2.0 * math.pi) ** 2
    for z in roots:
        resid = z**3 + 2.0 * k_drag * z**2 + ck2 * z + ck2 * k_drag
        assert abs(resid) < 1e-9 * max(1.0, abs(z) ** 3)


def test_dustywave_strong_coupling_phase_speed() -> None:
    # K -> infinity: phase speed c / sqrt(1 + rhohat_D/rhohat_L) = 0.7071 (§6.5)
    roots = an.dustywave_roots(2.0 * math.pi, 1.0, 1.0, 1.0, 1.0e6)
    omega = np.max(roots.imag)
    assert omega / (2.0 * math.pi) == printed("0.7071")
    # no coupling: undamped sound wave z = +/- i c k and a neutral dust mode z = 0
    free = an.dustywave_roots(2.0 * math.pi, 1.0, 1.0, 1.0, 0.0)
    np.testing.assert_allclose(np.sort(free.imag), [-2.0 * math.pi, 0.0, 2.0 * math.pi], atol=1e-12)
    np.testing.assert_allclose(free.real, 0.0, atol=1e-12)


# --------------------------------------------------------------------------------------
# dam break data (§6.4)
# --------------------------------------------------------------------------------------


def test_martin_moyce_front_data() -> None:
    t, z = an.martin_moyce_front()
    assert t.shape == z.shape == (15,)
    np.testing.assert_allclose(
        t,
        [0.41, 0.84, 1.19, 1.43, 1.63, 1.83, 1.98, 2.20, 2.32, 2.51, 2.65, 2.83, 2.98, 3.11, 3.33],
    )
    np.testing.assert_allclose(
        z,
        [1.11, 1.22, 1.44, 1.67, 1.89, 2.11, 2.33, 2.56, 2.78, 3.00, 3.22, 3.44, 3.67, 3.89, 4.11],
    )
    assert np.all(np.diff(t) > 0.0)
    assert np.all(np.diff(z) > 0.0)
    header = (an.REFERENCE_DATA_DIR / "martin_moyce_1952.csv").read_text(encoding="utf-8")
    comments = "\n".join(line for line in header.splitlines() if line.startswith("#"))
    for needle in ("Martin", "Moyce", "244", "0.05715", "sqrt(2 g / a)", "Tables 2 and 6"):
        assert needle in comments
    assert an.MARTIN_MOYCE_A == 0.05715
