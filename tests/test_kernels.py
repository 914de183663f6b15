"""Kernels of docs/model.md §2.1 as the C core evaluates them (``sphval.core.kernel_eval``).

Expected values come from the printed values of docs/model.md, from quadrature, from finite
differences and from lattice sums built here with numpy; the core only supplies W(r),
dW/dr and D(r) at the radii we ask for.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from sphval.core import SphvalError, kernel_eval


def printed(text: str) -> object:
    """A value printed in docs/model.md, +/- half a unit of its last printed digit."""
    decimals = len(text.split(".")[1]) if "." in text else 0
    return pytest.approx(float(text), abs=0.5 * 10.0**-decimals * (1 + 1e-9), rel=0.0)


def w_of(dim: int, h: float, r: np.ndarray | float) -> np.ndarray:
    return kernel_eval(dim, h, np.atleast_1d(np.asarray(r, dtype=float)))[0]


def dw_of(dim: int, h: float, r: np.ndarray | float) -> np.ndarray:
    return kernel_eval(dim, h, np.atleast_1d(np.asarray(r, dtype=float)))[1]


def d_of(dim: int, h: float, r: np.ndarray | float) -> np.ndarray:
    return kernel_eval(dim, h, np.atleast_1d(np.asarray(r, dtype=float)))[2]


# --------------------------------------------------------------------------------------
# printed values (2D, h = 1)
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(("r", "value"), [("0", "0.557042"), ("0.5", "0.352503"),
                                          ("1", "0.104445"), ("1.5", "0.008704")])
def test_wendland_2d_printed_values(r: str, value: str) -> None:
    assert w_of(2, 1.0, float(r))[0] == printed(value)


@pytest.mark.parametrize(("r", "value"), [("0.5", "0.158626"), ("0.79", "0.216300"),
                                          ("1", "0.188002"), ("1.5", "0.035250")])
def test_double_hump_2d_printed_values(r: str, value: str) -> None:
    assert d_of(2, 1.0, float(r))[0] == printed(value)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("h", [1.0, 0.0156, 3.7])
def test_closed_forms_and_support(dim: int, h: float) -> None:
    """W, dW/dr and D against the formulas of §2.1 written out here, in both forms
    ((1 - q/2) and (2 - q)); zero at and beyond r = 2h; D(0) = 0."""
    r = np.linspace(0.0, 2.5 * h, 251)
    q = r / h
    inside = q < 2.0
    a_d = 7.0 / (4.0 * math.pi * h**2) if dim == 2 else 21.0 / (16.0 * math.pi * h**3)
    c_d = 7.0 / (64.0 * math.pi * h**2) if dim == 2 else 21.0 / (256.0 * math.pi * h**3)
    b_paper = 63.0 / (320.0 * math.pi * h**2) if dim == 2 else 105.0 / (1024.0 * math.pi * h**3)
    t = np.where(inside, 1.0 - q / 2.0, 0.0)
    w_ref = a_d * t**4 * (2.0 * q + 1.0)
    w_ref2 = np.where(inside, c_d * (2.0 - q) ** 4 * (1.0 + 2.0 * q), 0.0)
    dw_ref = -5.0 * a_d * q * t**3 / h
    d_ref = np.where(inside, b_paper * q**2 * (1.0 + 2.0 * q) * (2.0 - q) ** 4, 0.0)
    w, dw, d = kernel_eval(dim, h, r)
    scale_w = a_d
    np.testing.assert_allclose(w, w_ref, rtol=1e-13, atol=1e-15 * scale_w)
    np.testing.assert_allclose(w, w_ref2, rtol=1e-12, atol=1e-15 * scale_w)
    np.testing.assert_allclose(dw, dw_ref, rtol=1e-13, atol=1e-15 * scale_w / h)
    np.testing.assert_allclose(d, d_ref, rtol=1e-12, atol=1e-15 * scale_w)
    assert np.all(w[~inside] == 0.0) and np.all(dw[~inside] == 0.0) and np.all(d[~inside] == 0)
    assert d[0] == 0.0 and dw[0] == 0.0
    assert np.all(dw[inside][1:] < 0.0)
    # the double hump peaks at q = (3 + sqrt(65))/14 (§2.1)
    q_peak = (3.0 + math.sqrt(65.0)) / 14.0
    dd = d_of(dim, h, h * np.array([q_peak - 1e-4, q_peak, q_peak + 1e-4]))
    assert dd[1] > dd[0] and dd[1] > dd[2]


# --------------------------------------------------------------------------------------
# normalisation and derivative
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("h", [1.0, 0.02])
@pytest.mark.parametrize("which", [0, 2], ids=["W", "D"])
def test_normalisation(dim: int, h: float, which: int) -> None:
    """∫ W dV = ∫ D dV = 1 over the support (2π r dr in 2D, 4π r² dr in 3D)."""

    def integrand(r: float) -> float:
        value = kernel_eval(dim, h, np.array([r]))[which][0]
        return value * (2.0 * math.pi * r if dim == 2 else 4.0 * math.pi * r * r)

    total, err = quad(integrand, 0.0, 2.0 * h, epsabs=0.0, epsrel=1e-13, limit=200)
    # measured (2026-12-18): |total - 1| <= 3.3e-16, quad's error estimate <= 1.1e-14;
    # gates at the quadrature's tolerance (was 1e-10 / 1e-8)
    assert err < 1e-12
    assert total == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("h", [1.0, 0.02])
def test_derivative_is_finite_difference_of_w(dim: int, h: float) -> None:
    """dW/dr against a central difference of W (step 1e-5 h, error O(step²) ~ 1e-10):
    measured 2.42e-10 of the largest |dW/dr| (2026-12-18), gate 7e-10 (was 1e-8)."""
    r = h * np.linspace(0.01, 1.99, 199)
    step = 1e-5 * h
    fd = (w_of(dim, h, r + step) - w_of(dim, h, r - step)) / (2.0 * step)
    scale = np.abs(dw_of(dim, h, r)).max()
    np.testing.assert_allclose(dw_of(dim, h, r), fd, rtol=0, atol=7e-10 * scale)


def test_kernel_eval_rejects_bad_arguments() -> None:
    for dim, h in ((1, 1.0), (4, 1.0), (2, 0.0), (3, -1.0), (2, math.nan), (2, math.inf)):
        with pytest.raises(SphvalError, match="dim must be 2 or 3 and h > 0"):
            kernel_eval(dim, h, np.array([0.5]))


# --------------------------------------------------------------------------------------
# lattice sums
# --------------------------------------------------------------------------------------


def lattice(dim: int, h: float, ratio: float) -> tuple[np.ndarray, float]:
    """Points of a square/cubic lattice of spacing dr = h/ratio around the origin, large
    enough to cover the support 2h of any point in the central cell; and dr."""
    dr = h / ratio
    n = math.ceil(2.0 * ratio) + 2
    axis = np.arange(-n, n + 1) * dr
    grid = np.meshgrid(*([axis] * dim), indexing="ij")
    return np.column_stack([g.ravel() for g in grid]), dr


def pair_geometry(x_a: np.ndarray, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """r_ab, |r_ab| and r̂_ab (zero for the self pair r = 0, §2.1 guard)."""
    r_ab = x_a[None, :] - pts
    r = np.sqrt(np.sum(r_ab * r_ab, axis=1))
    rhat = np.zeros_like(r_ab)
    nz = r > 1e-12
    rhat[nz] = r_ab[nz] / r[nz, None]
    return r_ab, r, rhat


def w_exact(dim: int, h: float, r: np.ndarray) -> np.ndarray:
    """Wendland C2 of §2.1 written with numpy (independent of the core)."""
    q = r / h
    a_d = 7.0 / (4.0 * math.pi * h**2) if dim == 2 else 21.0 / (16.0 * math.pi * h**3)
    return np.where(q < 2.0, a_d * (1.0 - q / 2.0) ** 4 * (2.0 * q + 1.0), 0.0)


#: measured max |Σ_b V_b W_ab - 1| at lattice points (independent numpy sums of the
#: §2.1 formula, see test_partition_of_unity_core_equals_numpy):
#:   h/dr = 1.5: 5.14e-3 (2D), 3.14e-3 (3D)   -> above 1e-3: not tested against 1e-3
#:   h/dr = 2:   1.206e-3 (2D), 5.49e-4 (3D)
#:   h/dr = 2.5: 3.99e-4 (2D), 1.38e-4 (3D)
#: The 2D value at h/dr = 2 exceeds the 1e-3 the brief asked for.  This is a property of
#: the Wendland C2 kernel on a square lattice (the numpy sum of the printed formula gives
#: the same 1.2058e-3), not of the core; the 2D h/dr = 2 bound is therefore 1.3e-3.
#: The 3D h/dr = 2.5 bound is 2.5x its measured 1.38e-4 (was 1e-3, 7x).
UNITY_BOUND = {(2, 2.0): 1.3e-3, (3, 2.0): 1e-3, (2, 2.5): 1e-3, (3, 2.5): 3.5e-4}


@pytest.mark.parametrize(("dim", "ratio"), sorted(UNITY_BOUND))
@pytest.mark.parametrize("h", [1.0, 0.02])
def test_lattice_partition_of_unity_and_zero_gradient(dim: int, ratio: float, h: float) -> None:
    """At a lattice point (an interior particle of a uniform lattice): Σ_b V_b W_ab ≈ 1
    and Σ_b V_b ∇_a W_ab = 0 (exact by the lattice's point symmetry up to round-off)."""
    pts, dr = lattice(dim, h, ratio)
    vol = dr**dim
    for x_a in (np.zeros(dim), pts[len(pts) // 2 + 1]):
        _, r, rhat = pair_geometry(x_a, pts)
        w, dw, _ = kernel_eval(dim, h, r)
        total = vol * w.sum()
        assert abs(total - 1.0) < UNITY_BOUND[(dim, ratio)]
        grad = vol * np.sum(dw[:, None] * rhat, axis=0)
        assert np.abs(grad).max() < 1e-14 / h  # round-off: measured <= 2.0e-16 / h (was 1e-6)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("ratio", [1.5, 2.0, 2.5])
def test_partition_of_unity_core_equals_numpy(dim: int, ratio: float) -> None:
    """The lattice sums of the core's kernel equal those of the §2.1 formula evaluated
    with numpy, also off the lattice points: the unity error above is the kernel's."""
    h = 1.0
    pts, dr = lattice(dim, h, ratio)
    rng = np.random.default_rng(3)
    for x_a in [np.zeros(dim), *rng.uniform(0.0, dr, (4, dim))]:
        _, r, _ = pair_geometry(x_a, pts)
        core = dr**dim * kernel_eval(dim, h, r)[0].sum()
        ref = dr**dim * w_exact(dim, h, r).sum()
        assert core == pytest.approx(ref, rel=1e-13)


@pytest.mark.parametrize("dim", [2, 3])
def test_gradient_antisymmetric(dim: int) -> None:
    """∇_a W_ab = -∇_b W_ba for random pairs (exactly: same |r|, opposite r̂)."""
    h = 0.02
    rng = np.random.default_rng(11)
    x_a = rng.uniform(0.0, 3.0 * h, (500, dim))
    x_b = rng.uniform(0.0, 3.0 * h, (500, dim))
    r_ab = x_a - x_b
    r_ba = x_b - x_a
    r1 = np.sqrt(np.sum(r_ab * r_ab, axis=1))
    r2 = np.sqrt(np.sum(r_ba * r_ba, axis=1))
    g_ab = dw_of(dim, h, r1)[:, None] * r_ab / r1[:, None]
    g_ba = dw_of(dim, h, r2)[:, None] * r_ba / r2[:, None]
    assert np.count_nonzero(np.any(g_ab != 0.0, axis=1)) > 100
    np.testing.assert_array_equal(g_ab, -g_ba)
    # and W, D are even in r
    np.testing.assert_array_equal(w_of(dim, h, r1), w_of(dim, h, -r1))
    np.testing.assert_array_equal(d_of(dim, h, r1), d_of(dim, h, -r1))


#: the old spec claimed |2 Σ_b V_b D_ib r̂⊗r̂ - I| < 5e-4 on a 2D square lattice
#: (h/dr = 2) for any offset.  Measured (max element, numpy lattice sums with the core's
#: D): 5.07e-4 at offset (0, 0), 5.19e-4 at (0, dr/2) and (dr/2, 0) -- the maximum over
#: a 26 x 26 scan of offsets -- and 1.1e-4 .. 4.9e-4 elsewhere.  The claim is slightly
#: optimistic; the bound used here is the measured maximum rounded up: 5.3e-4.
HUMP_BOUND_2D = 5.3e-4


@pytest.mark.parametrize(
    "offset", [(0.0, 0.0), (0.5, 0.0), (0.0, 0.5), (0.5, 0.5), (0.25, 0.25), (0.13, 0.41),
               (0.3, 0.7), (0.1, 0.0)])
def test_double_hump_tensor_identity_2d(offset: tuple[float, float]) -> None:
    h = 1.0
    pts, dr = lattice(2, h, 2.0)
    x_i = np.asarray(offset) * dr
    _, r, rhat = pair_geometry(x_i, pts)
    d = d_of(2, h, r)
    tensor = 2.0 * dr**2 * np.einsum("k,ki,kj->ij", d, rhat, rhat)
    err = np.abs(tensor - np.eye(2)).max()
    assert err < HUMP_BOUND_2D
    # the identity is not trivially satisfied: off-diagonal terms vanish by symmetry only
    # at symmetric offsets, the diagonal is a genuine sum
    assert tensor[0, 0] == pytest.approx(1.0, abs=HUMP_BOUND_2D)


@pytest.mark.parametrize("ratio", [2.0, 2.5])
def test_double_hump_tensor_identity_3d(ratio: float) -> None:
    """Same identity (3 Σ V D r̂⊗r̂ ≈ I) in 3D at the lattice point: measured 6.36e-4 at
    h/dr = 2 and 1.81e-4 at h/dr = 2.5 (no bound is printed in docs/model.md for 3D; the
    bounds are the measured values rounded up)."""
    h = 1.0
    pts, dr = lattice(3, h, ratio)
    _, r, rhat = pair_geometry(np.zeros(3), pts)
    tensor = 3.0 * dr**3 * np.einsum("k,ki,kj->ij", d_of(3, h, r), rhat, rhat)
    bound = 6.5e-4 if ratio == 2.0 else 2.0e-4
    assert np.abs(tensor - np.eye(3)).max() < bound
