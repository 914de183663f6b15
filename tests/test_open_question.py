"""The reference paper's open question (issue 13; docs/open-question.md, docs/model.md §2.11):
the cause of the settling-velocity oscillation on a frozen lattice, and the consistent
coupling form that removes it.

* zero-order consistency: a uniform pressure exerts no force on a dust particle at any
  offset from the liquid lattice with the consistent form (D2c and its reaction L2c); the
  paper's D2 / L2 do (the test can fail: they are measured beside it);
* a linear pressure gives -grad p / rho_D exactly once D2c is divided by the dust's first
  moment (the moment measured here with the test's own kernel sum);
* the frozen-lattice experiment: the paper's buoyancy is modulated by the offset, the
  consistent form's is not, and the drag's share is small;
* DUSTYBOX under a uniform pressure (the exact solution holds only if the pressure exerts no
  interphase force), neutral buoyancy, and the hydrostatic mixture column at t = 0, with
  both forms;
* the free-running column with the consistent form (free surface and lid).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from bruteforce import wendland_dq

from sphval import analytic as an
from sphval.api import prepare, run
from sphval.core import CoreConfig, Simulation
from sphval.model.build import build
from sphval.studies.open_question import frozen_lattice, predict

H = 0.02
DR = H / 2
RHO0, S, GAMMA, RHO_D = 1000.0, 32.0, 7.0, 2650.0


def tait_density(p: np.ndarray) -> np.ndarray:
    """Inverse Tait EOS (20), written here (the test's own)."""
    return RHO0 * (1.0 + GAMMA * p / (RHO0 * S * S)) ** (1.0 / GAMMA)


def lattice_box(form: str, pressure_of_y, offsets: np.ndarray, periodic_y: bool = True,
                ny: int = 12) -> Simulation:
    """A 12 x ny liquid lattice (spacing h/2, periodic in x, and in y if ``periodic_y``) with
    the pressure field p(y) set through the density (V_b = dr^2 exactly), theta_L = 1, and
    one dust particle per offset (fractions of dr from the lattice point (6, ny/2)),
    theta_D = 0.02; only pressure and buoyancy, no gravity."""
    nx = 12
    lo, hi = (0.0, 0.0), (nx * DR, ny * DR)
    cfg = CoreConfig(dim=2, h=H, lo=lo, hi=hi, periodic=(True, periodic_y),
                     gravity=(0.0, 0.0), effects=("pressure", "buoyancy"), rho0=RHO0,
                     sound_speed=S, gamma=GAMMA, rho_dust=RHO_D, coupling_form=form)
    sim = Simulation(cfg, threads=1)
    g = (np.arange(nx) + 0.5) * DR
    gy = (np.arange(ny) + 0.5) * DR
    x, y = (a.ravel() for a in np.meshgrid(g, gy))
    rho = tait_density(pressure_of_y(y))
    sim.add("liquid", x=x, y=y, mass=rho * DR**2, rhohat=rho, theta=1.0)
    x0, y0 = g[6], gy[ny // 2]
    rh_d = 0.02 * RHO_D
    sim.add("dust", x=x0 + offsets[:, 0] * DR, y=y0 + offsets[:, 1] * DR,
            mass=rh_d * DR**2, rhohat=rh_d)
    return sim


OFFSETS = np.random.default_rng(13).uniform(0.0, 1.0, (24, 2))


@pytest.mark.parametrize("p0", [5.0e3, 2.0e4])
def test_uniform_pressure_exerts_no_interphase_force_with_the_consistent_form(p0: float) -> None:
    """Uniform p = p0 on a periodic lattice, 24 dust particles at random offsets, each alone
    (the test evaluates them together, but a dust particle's D2 does not depend on the other
    dust).  Consistent form: |a_D| <= 1e-12 p0 / (h rho_D) on the dust and the same bound on
    the liquid's L2c (measured <= 4.7e-18 and <= 1.5e-17 of the scale).  The paper's form
    gives 8.7e-3 p0 / (h rho_D) on the dust (0.82 m/s^2 at p0 = 5e3 Pa) and 0.16 of it on
    the liquid, the lattice-offset error of docs/model.md §4.6; gate > 1e-3."""
    scale = p0 / (H * RHO_D)
    worst = {}
    for form in ("paper", "consistent"):
        sim = lattice_box(form, lambda y: np.full_like(y, p0), OFFSETS)
        sim.evaluate(["buoyancy"])
        ad = np.hypot(sim.get("dust", "ax"), sim.get("dust", "ay"))
        al = np.hypot(sim.get("liquid", "ax"), sim.get("liquid", "ay"))
        worst[form] = (float(ad.max()) / scale, float(al.max()) / scale)
    assert worst["consistent"][0] <= 1e-12 and worst["consistent"][1] <= 1e-12, worst
    # the paper's form is not zero-order consistent: the comparison can fail
    assert worst["paper"][0] > 1e-3, worst


def liquid_support_sum(x: np.ndarray, y: np.ndarray, V: np.ndarray, L: float) -> np.ndarray:
    """h |sum_b V_b grad_a W_ab| of each particle of a doubly periodic box of side L (the
    test's own kernel): the criterion of the difference form of L1c (docs/model.md §2.12)."""
    dx = (x[:, None] - x[None, :] + 0.5 * L) % L - 0.5 * L
    dy = (y[:, None] - y[None, :] + 0.5 * L) % L - 0.5 * L
    r = np.hypot(dx, dy)
    with np.errstate(invalid="ignore", divide="ignore"):
        f = np.where(r > 0, wendland_dq(r / H, 2, H) / H / r, 0.0)
    gx, gy = (np.sum(V[None, :] * f * d, axis=1) for d in (dx, dy))
    return H * np.hypot(gx, gy)


@pytest.mark.parametrize("p0", [5.0e3, 2.0e4])
def test_uniform_pressure_exerts_no_force_on_the_liquid_with_the_consistent_form(
        p0: float) -> None:
    """Uniform p = p0 on a doubly periodic 12 x 12 liquid lattice jittered by up to 0.02 dr
    (V_b = dr^2): the symmetric L1 leaves the zero-order force (2 p0/rhohat) sum_b V_b
    grad W on every particle; the difference form of L1c (docs/model.md §2.12) cancels it
    where the support is whole.  Measured with the test's kernel: h |sum V grad W| <= 0.017
    on every particle, so all get the whole difference form (w = 1 up to 0.02; a jitter of
    0.03 dr already reaches 0.025).  Gate: |a_L| <= 1e-12 p0 / (h rho0) with the consistent
    form (measured <= 6.8e-16 of the scale); the paper's form leaves 0.034 of it
    (gate > 1e-3): the comparison can fail."""
    n = 12
    L = n * DR
    g = (np.arange(n) + 0.5) * DR
    x, y = (a.ravel() for a in np.meshgrid(g, g))
    rng = np.random.default_rng(7)
    x = x + rng.uniform(-0.02, 0.02, x.shape) * DR
    y = y + rng.uniform(-0.02, 0.02, y.shape) * DR
    rho = float(tait_density(np.array(p0)))
    hg = liquid_support_sum(x, y, np.full(x.shape, DR**2), L)
    assert hg.max() <= 0.02, hg.max()  # every particle is on the whole difference form
    scale = p0 / (H * RHO0)
    worst = {}
    for form in ("paper", "consistent"):
        cfg = CoreConfig(dim=2, h=H, lo=(0.0, 0.0), hi=(L, L), periodic=(True, True),
                         gravity=(0.0, 0.0), effects=("pressure",), rho0=RHO0,
                         sound_speed=S, gamma=GAMMA, coupling_form=form)
        sim = Simulation(cfg, threads=1)
        sim.add("liquid", x=x, y=y, mass=rho * DR**2, rhohat=rho, theta=1.0)
        sim.evaluate(["pressure"])
        worst[form] = float(np.hypot(sim.get("liquid", "ax"), sim.get("liquid", "ay")).max()
                            / scale)
    print(f"h|G| max {hg.max():.4f}; |a_L| / scale: {worst}")
    assert worst["consistent"] <= 1e-12, worst
    assert worst["paper"] > 1e-3, worst


def first_moment_yy(offset: np.ndarray, ny: int) -> float:
    """sum_b V_b (y_b - y_i) dW/dy_i over the lattice of :func:`lattice_box` for a dust
    particle at ``offset`` (the test's own kernel, tests/bruteforce.py): 1 in the continuum."""
    nx = 12
    g = (np.arange(nx) + 0.5) * DR
    gy = (np.arange(ny) + 0.5) * DR
    x, y = (a.ravel() for a in np.meshgrid(g, gy))
    xi, yi = g[6] + offset[0] * DR, gy[ny // 2] + offset[1] * DR
    L = nx * DR
    dx = (xi - x + 0.5 * L) % L - 0.5 * L  # periodic x
    dy = yi - y
    r = np.hypot(dx, dy)
    q = r / H
    with np.errstate(invalid="ignore", divide="ignore"):
        dwdy = np.where(r > 0, wendland_dq(q, 2, H) / H * dy / r, 0.0)  # d W / d y_i
    return float(np.sum(DR**2 * (-dy) * dwdy))  # sum_b V_b (y_b - y_i) dW/dy_i


def test_linear_pressure_gives_minus_grad_p_exactly_after_renormalisation() -> None:
    """p = p0 + G y (p0 = 1e4 Pa, G = -1e4 Pa/m: hydrostatic) on a 12 x 16 lattice, dust at
    random offsets in the middle (4h from the lattice's top and bottom).  The consistent D2c
    divides by the dust's first moment M_yy (docs/model.md §2.11), so it gives -G/rho_D up to
    the Shepard interpolation error: measured |a_y/(-G/rho_D) - 1| <= 7.2e-7, gate 1e-5.
    Without the division it would be off by |M_yy - 1| (the test's own kernel sum,
    tests/bruteforce.py), measured up to 1.6e-3 here: the gate is 200 times tighter than
    that.  The diagonal renormalisation leaves the off-diagonal moment: |a_x| up to 6.7e-4
    of G/rho_D, gate 1e-3.  The paper's form for contrast, whose error is the p0 zero-order
    defect: measured up to 0.33 (gate > 0.1)."""
    p0, G = 1.0e4, -1.0e4
    ny = 16
    ex = -G / RHO_D
    res = {}
    for form in ("paper", "consistent"):
        sim = lattice_box(form, lambda y: p0 + G * (y - 8 * DR), OFFSETS, periodic_y=False,
                          ny=ny)
        sim.evaluate(["buoyancy"])
        res[form] = (sim.get("dust", "ay") / ex, sim.get("dust", "ax") / ex)
    m = np.array([first_moment_yy(o, ny) for o in OFFSETS])
    dev_cons = np.abs(res["consistent"][0] - 1.0)
    assert np.abs(m - 1.0).max() > 1e-3  # the moment the division removes
    assert dev_cons.max() <= 1e-5, (dev_cons.max(), np.abs(m - 1).max())
    assert np.abs(res["consistent"][1]).max() <= 1e-3, np.abs(res["consistent"][1]).max()
    assert np.abs(res["paper"][0] - 1.0).max() > 0.1


# ---------------------------------------------------------------------------------------
# the frozen lattice (sphval/studies/open_question.py)
# ---------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def lattice() -> dict[str, object]:
    frames = [frozen_lattice(f, n_offsets=32) for f in ("paper", "consistent")]
    data = pd.concat(frames, ignore_index=True)
    return {"df": data, "pred": predict(data, None, "mid")}


def test_frozen_lattice_the_paper_buoyancy_is_modulated_by_the_offset(lattice) -> None:
    """Measured at the defaults (middle row of the 1 m column, p = 1.97 kPa there):
    the paper's D2 swings +-0.31 m/s^2 about the exact -(1/rho_D) dp/dy = 3.83 m/s^2; the
    drag +-0.003 m/s^2 about w/t_s = 5.99 m/s^2; the consistent D2c +-1.7e-4 m/s^2 (it was
    +-0.005 before the first-moment division).  Gates: paper buoyancy > 0.2, consistent
    < 1e-3 (6x measured), drag < 0.02 in both; the consistent mean within 1e-5 of the exact
    buoyancy, relative (measured 6.5e-7; 4.9e-4 before the division)."""
    f = lattice["pred"]["forms"]
    assert f["paper"]["buoyancy"]["modulation"] > 0.2
    assert f["consistent"]["buoyancy"]["modulation"] < 1e-3
    for form in ("paper", "consistent"):
        assert f[form]["drag"]["modulation"] < 0.02
    df = lattice["df"]
    c = df[df.form == "consistent"]
    rel = abs((c.buoyancy_mid - c.buoyancy_exact_mid).mean()) / c.buoyancy_exact_mid.mean()
    assert rel < 1e-5, rel


def test_frozen_lattice_predicts_the_paper_amplitude_and_period(lattice) -> None:
    """The relaxing-oscillator prediction (module docstring of open_question): the paper's
    form 3.79 % of |v_ref| at period dr/|v_D| = 0.291 s, nearly all of it the buoyancy
    (the drag alone 0.04 %); the consistent form 0.04 %, all of it the drag's (its buoyancy
    0.002 %; gates 0.1 % and 0.01 %).  The free-running comparison
    (measured 3.54 %, 0.281 s at the defaults) is in tests/test_sedimentation.py."""
    f = lattice["pred"]["forms"]
    assert 0.025 < f["paper"]["total"]["predicted_amplitude"] < 0.05
    assert f["paper"]["drag"]["predicted_amplitude"] < 0.05 * f["paper"]["total"][
        "predicted_amplitude"]
    assert f["consistent"]["total"]["predicted_amplitude"] < 1e-3
    assert f["consistent"]["buoyancy"]["predicted_amplitude"] < 1e-4
    assert f["paper"]["total"]["predicted_period"] == pytest.approx(
        lattice["pred"]["period_fundamental"], rel=1e-9)


# ---------------------------------------------------------------------------------------
# DUSTYBOX under a uniform pressure, neutral buoyancy, the mixture column
# ---------------------------------------------------------------------------------------

def dustybox_under_pressure(form: str, p0: float, k: float, t_rel: float) -> Simulation:
    """16 x 16 periodic liquid lattice at the uniform pressure p0, dust lattice offset by
    (0.3, 0.2) dr; pressure, buoyancy and constant-K drag on, gravity off; liquid moving
    at 1 m/s in x, dust at rest."""
    n = 16
    side = n * DR
    cfg = CoreConfig(dim=2, h=H, lo=(0.0, 0.0), hi=(side, side), periodic=(True, True),
                     gravity=(0.0, 0.0), effects=("pressure", "buoyancy", "drag"),
                     drag_law="constant", drag_k=k, rho_dust=RHO_D, rho0=RHO0,
                     sound_speed=S, gamma=GAMMA, dt_max=0.05 * t_rel, coupling_form=form)
    sim = Simulation(cfg, threads=1)
    g = (np.arange(n) + 0.25) * DR
    x, y = (a.ravel() for a in np.meshgrid(g, g))
    rho = float(tait_density(np.array(p0)))
    sim.add("liquid", x=x, y=y, vx=1.0, vy=0.0, mass=rho * DR**2, rhohat=rho, theta=1.0)
    rh_d = 0.02 * RHO_D
    sim.add("dust", x=x + 0.3 * DR, y=y + 0.2 * DR, mass=rh_d * DR**2, rhohat=rh_d)
    return sim


def test_dustybox_under_a_uniform_pressure() -> None:
    """A uniform pressure must not change DUSTYBOX (docs/model.md §6.5): constant K,
    p0 = 1e4 Pa, the dust lattice offset by (0.3, 0.2) dr (not a symmetric position).
    Consistent form: the mean velocities follow the exact solution to 2.4e-4 relative (the
    lattice error of the drag operator, as in the pressure-free box of
    tests/test_coupling.py), and the largest |v_y| of the dust is 2.9e-5 m/s (the drag
    operator's anisotropy at this offset); gates 1.1e-3 (as there) and 1e-4.  The paper's
    form pushes the dust by its offset force: x error 5.5e-3, |v_y| 6.4e-3 m/s (220x);
    gate > 3e-3 on the larger."""
    k = 1e4
    rh_l, rh_d = float(tait_density(np.array(1e4))), 0.02 * RHO_D
    t_rel = an.relaxation_time(rh_l, rh_d, k)
    out = {}
    for form in ("paper", "consistent"):
        sim = dustybox_under_pressure(form, 1e4, k, t_rel)
        ts, ul, ud, vy = [], [], [], 0.0
        for j in range(1, 9):
            sim.advance(j * 0.5 * t_rel)
            ts.append(sim.time)
            ul.append(sim.get("liquid", "vx").mean())
            ud.append(sim.get("dust", "vx").mean())
            vy = max(vy, float(np.abs(sim.get("dust", "vy")).max()))
        el, ed = an.dustybox_constant_k(np.array(ts), rh_l, rh_d, 1.0, 0.0, k)
        err = max(float(np.max(np.abs(np.array(ul) - el) / np.abs(el))),
                  float(np.max(np.abs(np.array(ud) - ed) / np.abs(ed))))
        out[form] = (err, vy)
    assert out["consistent"][0] <= 1.1e-3 and out["consistent"][1] <= 1e-4, out
    assert max(out["paper"]) > 3e-3, out


def neutral_density() -> float:
    """The liquid's material density at the middle of the layer (0.8 H, 0.2 m deep), from
    the exact Tait column (sphval.analytic.tait_hydrostatic): 1001.91 kg/m^3.  A grain of
    rho0 = 1000 is 0.19 % lighter than the compressed liquid around it, not neutral."""
    return float(an.tait_hydrostatic(0.8, 1.0, rho0=RHO0, s=S, gamma=GAMMA)[1])


def test_neutral_buoyancy_in_the_compressed_column() -> None:
    """docs/model.md §6.7 with rho_D the liquid's density at the layer's middle (the column
    is weakly compressible: at rho_D = rho0 the dust is lighter than the liquid, see
    test_mixture_column_gives_the_compressible_buoyancy), to 2 s, the gates of
    tests/test_sedimentation.py::test_neutral_buoyancy_dust_stays_at_rest: mean dust
    velocity over [0.5, 2] s below 1e-3 v_ref, instantaneous below 1e-2 v_ref, middle row
    displaced less than 0.1 dr, at the same density.  Measured: consistent 3.0e-4, 7.4e-3,
    0.0053 dr (1.3e-4, 6.2e-3, 0.0055 dr before the difference form of L1c, §2.12; the
    paper's form there: 8.7e-5, 7.3e-3, 0.0052 dr).  (Without the
    first-moment division the consistent form gave a steady 1.5e-3: the dust saw
    M_yy = 1.0017 of grad p where the liquid sees 0.9992.)"""
    form = "consistent"
    scene = prepare("sedimentation", {"rho_dust": neutral_density(), "t_end": 2.0,
                                      "coupling_form": form})
    r = run(scene, threads=1)
    v_ref = abs(an.settling_velocity(0.02).v_dust)
    ts = r.timeseries
    win = ts[ts.t >= 0.5]
    mean, peak = abs(win["v_dust"].mean()) / v_ref, float(np.max(np.abs(ts["v_dust"]))) / v_ref
    y = ts["y_dust_mid"].to_numpy()
    disp = float(np.max(np.abs(y - y[0]))) / scene["numerics"]["dr"]
    msg = f"{form}: mean {mean:.2g} peak {peak:.2g} displacement {disp:.2g} dr"
    print(msg)
    assert mean < 1e-3 and peak < 1e-2 and disp < 0.1, msg


def test_dust_of_rho0_rises_with_the_velocity_of_its_buoyancy_excess() -> None:
    """Dust of rho0 in the compressed column (rho_L = 1001.91 kg/m^3 at the layer's middle)
    is lighter than the liquid: its exact steady velocity is sphval.analytic's settling
    velocity with rho_d = rho0 and rho_l = that density, +6.5e-5 m/s = +1.90e-3 v_ref
    (rising).  Consistent form, to 2 s: the mean over [0.5, 2] s is +1.60e-3 v_ref, 16 %
    below it (the layer spans 0.1-0.3 m of depth, rho_L 1001.0-1002.9; 1.70e-3 before the
    difference form of L1c, §2.12), the last quarter 0.97 of the first.  Gates: within 20 %
    of the exact velocity, quarters within 10 %.  Without the first-moment division it was
    3.3e-3 (+74 %); the paper's form gives 4.8e-4, decaying to 1.0e-4 in the last quarter,
    on the same scene (its offset force pins the rows 0.009 dr off the midpoint)."""
    exact = an.settling_velocity(0.02, rho_d=RHO0, rho_l=neutral_density()).v_dust
    scene = prepare("sedimentation", {"rho_dust": RHO0, "t_end": 2.0,
                                      "coupling_form": "consistent"})
    ts = run(scene, threads=1).timeseries
    mean = ts[ts.t >= 0.5]["v_dust"].mean()
    q1 = ts[(ts.t >= 0.5) & (ts.t < 0.875)]["v_dust"].mean()
    q4 = ts[ts.t >= 1.625]["v_dust"].mean()
    assert exact > 0
    assert abs(mean / exact - 1.0) < 0.2, (mean, exact)
    assert abs(q4 / q1 - 1.0) < 0.1, (q1, q4)


def test_mixture_column_gives_the_compressible_buoyancy() -> None:
    """The hydrostatic mixture column of the sedimentation start (docs/model.md §4.4) with
    rho_D = rho0 = 1000 kg/m^3, every term on, t = 0.  The liquid is compressed by the
    column above it, so the dust at rest feels the exact buoyancy excess
    a_D = g theta_L (rho_L(p)/rho_D - 1) (p from sphval.analytic.mixture_hydrostatic_pressure,
    rho_L the inverse Tait EOS written here): +0.0183 m/s^2 in the layer.  Consistent form:
    within 1.8e-4 of it, relative, at every interior row (gate 1e-3); the paper's form
    gives 0.0348 on average, 1.9 times the exact value (its largest relative deviation
    1.2; gate > 0.5).  The liquid in the layer: its acceleration minus that of the pure
    liquid below the layer (-7.8e-3 m/s^2 in both forms, the liquid's own lattice error)
    should be the exact g theta_D (rho_D/rho_L - 1) = -3.7e-4 m/s^2: consistent off by
    1.9e-4, paper by 2.9e-3 (gates 3e-4 and > 1.5e-3)."""
    out = {}
    for form in ("paper", "consistent"):
        scene = prepare("sedimentation", {"coupling_form": form, "rho_dust": RHO0})
        q = scene["parameters"]
        built = build(scene, threads=1)
        sim, h = built.sim, built.h
        sim.evaluate()
        lo, hi = q["layer_lo"] * q["height"], q["layer_hi"] * q["height"]
        y, yd = sim.get("liquid", "y"), sim.get("dust", "y")
        inside = (y > lo + 2 * h) & (y < hi - 2 * h)
        below = (y < lo - 2 * h) & (y > 0.3)
        inside_d = (yd > lo + 2 * h) & (yd < hi - 2 * h)
        rho_l = tait_density(an.mixture_hydrostatic_pressure(yd[inside_d], rho_d=RHO0))
        exact_d = an.G * 0.98 * (rho_l / RHO0 - 1.0)
        exact_l = float(np.mean(an.G * 0.02 * (RHO0 / rho_l - 1.0)))
        al = sim.get("liquid", "ay")
        out[form] = (float(np.max(np.abs(sim.get("dust", "ay")[inside_d] / exact_d - 1.0))),
                     abs(float(al[inside].mean() - al[below].mean()) - exact_l))
    assert out["consistent"][0] <= 1e-3 and out["consistent"][1] <= 3e-4, out
    assert out["paper"][0] > 0.5 and out["paper"][1] > 1.5e-3, out


# ---------------------------------------------------------------------------------------
# the free-running column with the consistent form
# ---------------------------------------------------------------------------------------

@pytest.fixture(scope="module", params=["constant-mass", "variable-mass", "closed-box"])
def consistent_run(request):
    scene = prepare("sedimentation", {"coupling_form": "consistent", "variant": request.param,
                                      "t_end": 2.5})
    return request.param, run(scene, threads=1)


def test_consistent_form_settles_within_one_percent_with_amplitude_below_one_percent(
        consistent_run) -> None:
    """Issue 13's targets at the defaults (window [0.5, 2.5] s here, the report has 5 s):
    |mean error| <= 1 % and amplitude <= 1 % of |v_ref|.  Measured over [0.5, 2.5] s:
    constant mass -0.38 %, 0.77 % (period over 5 s 0.122 s, the column's acoustic
    fundamental 4H/s); variable mass -0.46 %, 0.77 % (+1.8 % over 5 s before the difference
    form of L1c, docs/model.md §2.12); lid -0.37 %, 0.38 % (0.062 s over 5 s, 2H/s).  Gates
    1 % / 1 % (the issue's)."""
    variant, r = consistent_run
    m = r.metrics
    msg = f"{variant}: error {m['rel_error']:.4f}, amplitude {m['oscillation_amplitude']:.4f}"
    print(msg)
    assert abs(m["rel_error"]) <= 0.01, msg
    assert m["oscillation_amplitude"] <= 0.01, msg
    assert math.isfinite(m["oscillation_period"])
