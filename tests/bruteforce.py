"""Brute-force O(N^2) numpy reference of every rate term of the two-fluid model.

Written from the equations of docs/model.md (the numbers in the docstrings are its equation
and section numbers) and the documented departures of the core (README "Where sphval
departs from docs/model.md", comments in csrc/terms.h and csrc/neighbours.c):

* K_aj uses theta_L of the liquid particle and theta_D of the dust particle itself
  (rhohat_j / rho_D), the same K on both sides of the pair (§2.8 departure);
* a wall ghost carries the mirrored velocity M u in continuity and artificial viscosity
  and -u (no-slip walls) or M u (free-slip walls) in the laminar viscosity (§9); its
  pressure is the
  hydrostatic p_g = p_b + rho_b f.(r_g - r_b), its density the inverse EOS of p_g,
  theta_g = theta_b, m_g = m_b (§9);
* the pressure (theta p) of a liquid-ghost pair in L1 is floored at zero (the wall
  pushes but never pulls);
* liquid ghosts enter the liquid-liquid sums and the dust buoyancy D2, not the drag;
* the dust (active and deposited) has wall ghosts too (mirrored position, velocity M u,
  same mass and rhohat), as sources of the liquid's L2, (19) and (22) only: not of the
  drag L3 and not on the dust side (D2, D3, (13'), dust summation) (§9);
* deposited dust (active = 0), when deposition is on, stays in (22) and is read by the
  liquid as dust at rest (L2, L3, (19)); it leaves the dust side (D2, D3, (13'), the dust
  summation density); a deposited particle has no rates at all (not even gravity);
* delta-SPH (8) diffuses the material density with the hydrostatic part removed by the
  linearised rho_mix f.r / s^2, rho_mix = thbar rho0 + (1 - thbar) rho_D of the pair
  (Fourtakas et al. 2019 with the linear EOS, the mixture's weight, §8);
* theta is clamped to [theta_min, 1] after (22) (§2.4);
* the consistent coupling form (§2.11): L1 with p in place of theta p, D2 with
  p_b - p~_i and L2 with p_a - p~_j, p~ the Shepard interpolation of the liquid pressure
  (liquid, images and ghosts) at each dust particle, active and deposited; a dust wall
  ghost's p~ gets the hydrostatic correction of the liquid's ghosts; D2c and L2c divide
  each component by the dust particle's first moment M_kk = sum_b V_b (r_b - r_i)_k
  (grad_i W_ib)_k over the same liquid (floored at 0.5); L1 takes the difference form
  -(1/rhohat_a) sum_b V_b (p_b - p_a) grad_a W_ab with the weight w(h |G_a|), G_a = sum_b
  V_b grad_a W_ab over the liquid, images and ghosts, w = 1 up to 0.02, 0 from 0.04 and
  linear between, the symmetric form with the rest (§2.12).

Nothing here calls the code under test: the kernels are the "(2 - q)" forms of docs/model.md
§2.1 (the core uses the (1 - q/2) forms), the neighbour sets are all pairs closer than 2h
among every periodic image and mirror ghost, found by testing all of them (no cells), and
each pair term is the equation as printed, with r_hat and r = |r_ab| (the core avoids
both).  Its inputs are the arrays the test gave the core, and the configuration.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from sphval.core import CoreConfig

#: perturbations of the reference (to show that the comparison can fail)
DEFECTS = (
    "no-periodic-images",      # sources without their periodic images
    "no-wall-ghosts",          # no mirror ghosts
    "swapped-theta-l1",        # L1 with theta_b p_a + theta_a p_b
    "no-pressure-floor",       # liquid-ghost pairs may pull
    "drag-theta-d-of-liquid",  # K_aj with theta_D = 1 - theta_a (docs/model.md 2.8 as printed)
    "no-dust-wall-ghosts",     # L2, (19), (22) without the mirrored dust
    "consistent-without-shepard",  # consistent form with p~ = p of the nearest liquid
    "consistent-without-moment",   # consistent form without the 1 / M_kk renormalisation
    "consistent-symmetric-l1",     # consistent form with the symmetric L1c only (no §2.12)
)


@dataclass
class Phase:
    """Particles of one phase as the test gave them to the core: positions and
    velocities (n, dim), mass, rhohat, theta (liquid only), active (dust only)."""

    x: np.ndarray
    v: np.ndarray
    m: np.ndarray
    rhohat: np.ndarray
    theta: np.ndarray | None = None
    active: np.ndarray | None = None


@dataclass
class Rates:
    """Reference rates per term (effect name -> array), per phase, and derived fields."""

    liquid: dict[str, np.ndarray] = field(default_factory=dict)
    dust: dict[str, np.ndarray] = field(default_factory=dict)


# ---------------------------------------------------------------------------------------
# kernels, docs/model.md §2.1, in the (2 - q) form
# ---------------------------------------------------------------------------------------

def wendland(q: np.ndarray, dim: int, h: float) -> np.ndarray:
    """Wendland C2, W = C_d (2 - q)^4 (1 + 2q) for q <= 2, C_2 = 7/(64 pi h^2),
    C_3 = 21/(256 pi h^3)."""
    c = 7.0 / (64.0 * math.pi * h**2) if dim == 2 else 21.0 / (256.0 * math.pi * h**3)
    t = np.clip(2.0 - q, 0.0, None)
    return c * t**4 * (1.0 + 2.0 * q)


def wendland_dq(q: np.ndarray, dim: int, h: float) -> np.ndarray:
    """dW/dq = -10 C_d q (2 - q)^3 (zero outside the support)."""
    c = 7.0 / (64.0 * math.pi * h**2) if dim == 2 else 21.0 / (256.0 * math.pi * h**3)
    t = np.clip(2.0 - q, 0.0, None)
    return -10.0 * c * q * t**3


def wendland_dq_over_q(q: np.ndarray, dim: int, h: float) -> np.ndarray:
    """(dW/dq) / q = -10 C_d (2 - q)^3, finite at q = 0 (the laminar viscosity's
    (r . grad W) / r^2 = (dW/dq) / (q h^2))."""
    c = 7.0 / (64.0 * math.pi * h**2) if dim == 2 else 21.0 / (256.0 * math.pi * h**3)
    t = np.clip(2.0 - q, 0.0, None)
    return -10.0 * c * t**3


def double_hump(q: np.ndarray, dim: int, h: float) -> np.ndarray:
    """Drag kernel (18) corrected: D = C q^2 (1 + 2q)(2 - q)^4, C_2 = 63/(320 pi h^2),
    C_3 = 105/(1024 pi h^3)."""
    c = 63.0 / (320.0 * math.pi * h**2) if dim == 2 else 105.0 / (1024.0 * math.pi * h**3)
    t = np.clip(2.0 - q, 0.0, None)
    return c * q**2 * (1.0 + 2.0 * q) * t**4


# ---------------------------------------------------------------------------------------
# equation of state (20) and drag laws (§3)
# ---------------------------------------------------------------------------------------

def tait(rho: np.ndarray, rho0: float, s: float, gamma: float) -> np.ndarray:
    """(20) p = (s^2 rho0/gamma)((rho/rho0)^gamma - 1); gamma = 1: p = s^2 (rho - rho0)."""
    if gamma == 1.0:
        return s * s * (rho - rho0)
    return s * s * rho0 / gamma * ((rho / rho0) ** gamma - 1.0)


def tait_inverse(p: np.ndarray, rho0: float, s: float, gamma: float) -> np.ndarray:
    """Density of pressure p from (20) (ghost densities, §9)."""
    if gamma == 1.0:
        return rho0 + p / (s * s)
    return rho0 * (1.0 + gamma * p / (s * s * rho0)) ** (1.0 / gamma)


@dataclass(frozen=True)
class Model:
    """The physical parameters of a run (from the CoreConfig the test built)."""

    dim: int
    h: float
    lo: np.ndarray
    hi: np.ndarray
    periodic: tuple[bool, ...]
    walls: tuple[tuple[int, float], ...]   # (axis, position) of every wall
    gravity: np.ndarray
    rho0: float
    s: float
    gamma: float
    alpha: float
    mu: float
    delta: float
    rho_d: float
    d_p: float
    law: str
    blend: bool
    drag_k: float
    theta_min: float
    effects: frozenset[str]
    free_slip: bool = False
    coupling_form: str = "paper"

    @classmethod
    def of(cls, cfg: CoreConfig) -> Model:
        d = cfg.dim
        walls = []
        for a in range(d):
            if cfg.wall_lo[a]:
                walls.append((a, float(cfg.lo[a])))
            if cfg.wall_hi[a]:
                walls.append((a, float(cfg.hi[a])))
        grav = np.asarray(cfg.gravity[:d], float)
        if "gravity" not in cfg.effects:
            grav = np.zeros(d)  # the body force, also in the delta-SPH subtraction
        return cls(dim=d, h=cfg.h, lo=np.asarray(cfg.lo[:d], float),
                   hi=np.asarray(cfg.hi[:d], float), periodic=tuple(cfg.periodic[:d]),
                   walls=tuple(walls), gravity=grav, rho0=cfg.rho0, s=cfg.sound_speed,
                   gamma=cfg.gamma, alpha=cfg.alpha_av, mu=cfg.mu, delta=cfg.delta,
                   rho_d=cfg.rho_dust, d_p=cfg.grain_diameter, law=cfg.drag_law,
                   blend=cfg.drag_blend, drag_k=cfg.drag_k, theta_min=cfg.theta_min,
                   effects=frozenset(cfg.effects),
                   free_slip=bool(getattr(cfg, "wall_free_slip", False)),
                   coupling_form=cfg.coupling_form)


def drag_k(md: Model, theta_l: np.ndarray, theta_d: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Pair drag coefficient K(theta_L, theta_D, |u_LD|) of §3.1 (rho_L = rho0, §2.8).

    gidaspow-paper: Ergun (theta_L < 0.8) 150 theta_D^2 mu/(theta_L^2 d^2)
    + 1.75 theta_D rho_L |u|/(theta_L d); Wen-Yu (3/4) C_D rho_L theta_L theta_D |u|
    theta_L^-2.65 / d with C_D = 24/Re (1 + 3 Re/16)^(1/2), Re = d |u| / nu (17).
    gidaspow-standard: Ergun (theta_L <= 0.8) 150 theta_D^2 mu/(theta_L d^2)
    + 1.75 theta_D rho_L |u|/d; Wen-Yu with Schiller-Naumann C_D = 24/(theta_L Re_s)
    (1 + 0.15 (theta_L Re_s)^0.687) below theta_L Re_s = 1000, 0.44 above,
    Re_s = rho_L d |u| / mu.  Blend (§3.4): K = (1 - phi) K_WenYu + phi K_Ergun,
    phi = 1/2 + arctan(262.5 (theta_D,a - 0.2))/pi with theta_D,a = 1 - theta_L.
    C_D |u| is formed analytically (§3.3): finite at |u| = 0.
    """
    if md.law == "constant":
        return np.full_like(u, md.drag_k)
    mu, d, rl = md.mu, md.d_p, md.rho0
    nu = mu / rl
    tl, td = theta_l, theta_d
    if md.law == "gidaspow-paper":
        ergun = 150.0 * td**2 * mu / (tl**2 * d**2) + 1.75 * td * rl * u / (tl * d)
        re = d * u / nu
        cd_u = 24.0 * nu / d * np.sqrt(1.0 + 3.0 * re / 16.0)
        wenyu = 0.75 * cd_u * rl * tl * td * tl**-2.65 / d
        step = tl < 0.8
    else:
        ergun = 150.0 * td**2 * mu / (tl * d**2) + 1.75 * td * rl * u / d
        re_s = rl * d * u / mu
        tre = tl * re_s
        # C_D |u| = 24 mu/(theta_L rho_L d) (1 + 0.15 (theta_L Re_s)^0.687), or 0.44 |u|
        cd_u = np.where(tre < 1000.0,
                        24.0 * mu / (tl * rl * d) * (1.0 + 0.15 * tre**0.687), 0.44 * u)
        wenyu = 0.75 * cd_u * td * tl * rl * tl**-2.65 / d
        step = tl <= 0.8
    if md.blend:
        phi = 0.5 + np.arctan(262.5 * ((1.0 - tl) - 0.2)) / math.pi
    else:
        phi = step.astype(float)
    return (1.0 - phi) * wenyu + phi * ergun


# ---------------------------------------------------------------------------------------
# neighbour sets: periodic images and wall ghosts, all pairs by exhaustive search
# ---------------------------------------------------------------------------------------

@dataclass
class Entries:
    """Sources of one phase: every particle, its periodic images near the domain and
    (liquid) the mirror ghosts.  src: index of the particle; x: position; sign: the
    mirror (+-1 per axis, -1 for an axis it was mirrored in); origin: the position of
    the (image) particle the ghost mirrors; ghost: whether it is a ghost."""

    src: np.ndarray
    x: np.ndarray
    sign: np.ndarray
    origin: np.ndarray
    ghost: np.ndarray


def entries(md: Model, x: np.ndarray, select: np.ndarray, images: bool = True,
            ghosts: bool = False) -> Entries:
    """Periodic images of the selected particles within 2h of the domain (every image
    shift, so widths below 4h give several images of one particle) and, with ghosts,
    their mirror images in every wall they are within 2h of (mirrored again at
    corners)."""
    h2 = 2.0 * md.h
    idx = np.nonzero(select)[0]
    ranges = []
    for a in range(md.dim):
        w = md.hi[a] - md.lo[a]
        k = math.ceil(h2 / w) + 1 if (md.periodic[a] and images) else 0
        ranges.append(range(-k, k + 1))
    src, pos = [], []
    for shift in itertools.product(*ranges):
        off = np.asarray(shift, float) * (md.hi - md.lo)
        xi = x[idx] + off
        near = np.all((xi > md.lo - h2) & (xi < md.hi + h2), axis=1)
        src.append(idx[near])
        pos.append(xi[near])
    e_src = np.concatenate(src)
    e_x = np.concatenate(pos)
    e_sign = np.ones_like(e_x)
    e_origin = e_x.copy()
    e_ghost = np.zeros(e_src.size, bool)
    if ghosts:
        for a, w in md.walls:
            near = np.abs(e_x[:, a] - w) < h2
            gx = e_x[near].copy()
            gx[:, a] = 2.0 * w - gx[:, a]
            gs = e_sign[near].copy()
            gs[:, a] = -gs[:, a]
            e_src = np.concatenate([e_src, e_src[near]])
            e_x = np.concatenate([e_x, gx])
            e_sign = np.concatenate([e_sign, gs])
            e_origin = np.concatenate([e_origin, e_origin[near]])
            e_ghost = np.concatenate([e_ghost, np.ones(gx.shape[0], bool)])
    return Entries(e_src, e_x, e_sign, e_origin, e_ghost)


@dataclass
class Pairs:
    """All (target, entry) pairs with r < 2h: target index, entry index, r_ab = r_a - r_b,
    r, q = r/h, r_hat (zero for r < 1e-12 h, where every gradient term vanishes, §2.1)."""

    t: np.ndarray
    e: np.ndarray
    d: np.ndarray
    r: np.ndarray
    q: np.ndarray
    rhat: np.ndarray


def pairs(md: Model, xt: np.ndarray, ent: Entries, chunk: int = 64) -> Pairs:
    """Exhaustive search: every target against every entry."""
    ts, es = [], []
    for k0 in range(0, xt.shape[0], chunk):
        d = xt[k0:k0 + chunk, None, :] - ent.x[None, :, :]
        r2 = np.einsum("tek,tek->te", d, d)
        t, e = np.nonzero(r2 < 4.0 * md.h * md.h)
        ts.append(t + k0)
        es.append(e)
    t = np.concatenate(ts) if ts else np.zeros(0, int)
    e = np.concatenate(es) if es else np.zeros(0, int)
    d = xt[t] - ent.x[e]
    r = np.sqrt(np.einsum("pk,pk->p", d, d))
    ok = r > 1e-12 * md.h
    rhat = np.zeros_like(d)
    rhat[ok] = d[ok] / r[ok, None]
    return Pairs(t, e, d, r, r / md.h, rhat)


def sum_to(n: int, p: Pairs, w: np.ndarray) -> np.ndarray:
    """Sum a per-pair scalar (npair,) or vector (npair, dim) over the pairs of each target."""
    if w.ndim == 1:
        return np.bincount(p.t, weights=w, minlength=n)
    return np.column_stack([np.bincount(p.t, weights=w[:, k], minlength=n)
                            for k in range(w.shape[1])]).reshape(n, w.shape[1])


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot product of two (npair, dim) arrays."""
    return np.einsum("pk,pk->p", a, b)


# ---------------------------------------------------------------------------------------
# the reference evaluation
# ---------------------------------------------------------------------------------------

def reference(md: Model, liq: Phase, dust: Phase | None, defect: str | None = None) -> Rates:
    """Every rate term at the given state (docs/model.md §12), one entry per effect name:

    liquid: liquid-continuity (12') drhohat, pressure L1 a, artificial-viscosity a,
    laminar-viscosity a, density-diffusion (8) drhohat, buoyancy L2 a, drag L3 a,
    theta-evolution (19) dtheta, gravity a, variable-mass (21) dm/dt; fields theta
    ((22) when summation is on, clamped), rho, p (the EOS pressure).
    dust: dust-continuity (13') drhohat, buoyancy D2 a, drag D3 a, gravity a;
    field rhohat (dust summation when on, else the given one).

    ``defect`` perturbs the reference on purpose (one of :data:`DEFECTS`).
    """
    dim, h, rd = md.dim, md.h, md.rho_d
    out = Rates()
    nl = liq.x.shape[0]
    nd = 0 if dust is None else dust.x.shape[0]
    images = defect != "no-periodic-images"
    act = np.zeros(0, bool) if dust is None else dust.active.astype(bool)

    # ---- dust: summation density (self included), theta_j = rhohat_j / rho_D (§2.3)
    if nd:
        d_ent = entries(md, dust.x, act, images)
        rh_d = dust.rhohat.copy()
        if "dust-summation" in md.effects:
            pd_ = pairs(md, dust.x[act], d_ent)
            rh_d[act] = sum_to(int(act.sum()), pd_, dust.m[d_ent.src[pd_.e]]
                               * wendland(pd_.q, dim, h))
        out.dust["rhohat"] = rh_d
        th_d = rh_d / rd

    # ---- liquid theta: state, or (22) over active (and deposited) dust and their wall
    # ghosts, then the clamp
    dust_ghosts = bool(md.walls) and defect not in ("no-wall-ghosts", "no-dust-wall-ghosts")
    theta = liq.theta.copy()
    if "theta-summation" in md.effects:
        s22 = np.zeros(nl)
        if nd:
            sel = act | (~act if "deposition" in md.effects else np.zeros(nd, bool))
            x_ent = entries(md, dust.x, sel, images, ghosts=dust_ghosts)
            px = pairs(md, liq.x, x_ent)
            s22 = sum_to(nl, px, dust.m[x_ent.src[px.e]] * wendland(px.q, dim, h))
        theta = 1.0 - s22 / rd
    out.liquid["theta_unclamped"] = theta.copy()
    if md.effects & {"theta-summation", "theta-evolution"}:
        theta = np.clip(theta, md.theta_min, 1.0)
    rho = liq.rhohat / theta
    p = tait(rho, md.rho0, md.s, md.gamma) if "pressure" in md.effects else np.zeros(nl)
    out.liquid.update(theta=theta, rho=rho, p=p)

    # ---- liquid sources: images and ghosts, with the ghost state of §9
    l_ent = entries(md, liq.x, np.ones(nl, bool), images,
                    ghosts=bool(md.walls) and defect != "no-wall-ghosts")
    b = l_ent.src
    g = l_ent.ghost
    p_b = p[b].copy()
    rho_b = rho[b].copy()
    if "pressure" in md.effects:  # ghost hydrostatics p_g = p_b + rho_b f.(r_g - r_b)
        p_b[g] = p[b[g]] + rho[b[g]] * ((l_ent.x[g] - l_ent.origin[g]) @ md.gravity)
        rho_b[g] = tait_inverse(p_b[g], md.rho0, md.s, md.gamma)
    th_b = theta[b]
    rh_b = th_b * rho_b             # ghosts: theta_b rho_g; others: rhohat_b
    rh_b[~g] = liq.rhohat[b[~g]]
    m_b = liq.m[b]
    v_b = liq.v[b] * l_ent.sign      # mirrored velocity M u for the ghosts
    # no-slip: -u in the laminar viscosity; free-slip: M u there too
    v_lam = v_b if md.free_slip else np.where(g[:, None], -liq.v[b], liq.v[b])

    # ---- liquid <- liquid (+ images, + ghosts)
    pl = pairs(md, liq.x, l_ent)
    a, e = pl.t, pl.e
    grad = (wendland_dq(pl.q, dim, h) / h)[:, None] * pl.rhat      # grad_a W_ab
    u_ab = liq.v[a] - v_b[e]
    V_b = m_b[e] / rh_b[e]
    div = sum_to(nl, pl, V_b * dot(u_ab, grad))
    out.liquid["liquid-continuity"] = liq.rhohat * div
    out.liquid["variable-mass"] = liq.m * div                       # (21)
    consistent = md.coupling_form == "consistent"
    # L1: theta p (the paper's form) or p (the consistent form (14c), §2.11)
    qsum = p[a] + p_b[e] if consistent else theta[a] * p[a] + th_b[e] * p_b[e]
    if defect == "swapped-theta-l1":  # theta_b p_a + theta_a p_b
        qsum = th_b[e] * p[a] + theta[a] * p_b[e]
    if defect != "no-pressure-floor":
        qsum = np.where(g[e], np.maximum(qsum, 0.0), qsum)
    out.liquid["pressure"] = -sum_to(
        nl, pl, (m_b[e] * qsum / (liq.rhohat[a] * rh_b[e]))[:, None] * grad)
    if consistent and "pressure" in md.effects and defect != "consistent-symmetric-l1":
        # §2.12: the difference form -(1/rhohat_a) sum V_b (p_b - p_a) grad W, weighted by
        # w(h |sum_b V_b grad_a W_ab|): 1 up to 0.02, 0 from 0.04, linear between
        g0 = sum_to(nl, pl, V_b[:, None] * grad)
        hg = h * np.sqrt(np.sum(g0 * g0, axis=1))
        w = np.clip((0.04 - hg) / (0.04 - 0.02), 0.0, 1.0)
        out.liquid["pressure"] += (w * 2.0 * p / liq.rhohat)[:, None] * g0
        out.liquid["zero-order-weight"] = w  # derived: which L1 each particle got
    ur = dot(u_ab, pl.d)
    pi_ab = np.where(ur < 0.0, -md.alpha * h * md.s * ur
                     / (0.5 * (liq.rhohat[a] + rh_b[e]) * (pl.r**2 + 0.01 * h * h)), 0.0)
    out.liquid["artificial-viscosity"] = -sum_to(nl, pl, (m_b[e] * pi_ab)[:, None] * grad)
    thbar = 0.5 * (theta[a] + th_b[e])
    lam = (m_b[e] * 2.0 * md.mu * thbar / (liq.rhohat[a] * rh_b[e])
           * wendland_dq_over_q(pl.q, dim, h) / h**2)  # (r . grad W) / r^2, no 0.01 h^2
    out.liquid["laminar-viscosity"] = sum_to(nl, pl, lam[:, None] * (liq.v[a] - v_lam[e]))
    r_ba = -pl.d
    rho_mix = thbar * md.rho0 + (1.0 - thbar) * md.rho_d
    drho = (rho_b[e] - rho[a]) - rho_mix / md.s**2 * (r_ba @ md.gravity)
    with np.errstate(invalid="ignore", divide="ignore"):
        psi_grad = np.where(pl.r > 1e-12 * h, 2.0 * drho * dot(r_ba, grad) / pl.r**2, 0.0)
    out.liquid["density-diffusion"] = theta * md.delta * h * md.s * sum_to(nl, pl, V_b * psi_grad)
    out.liquid["gravity"] = np.broadcast_to(md.gravity, (nl, dim)).copy()

    zero_l = np.zeros((nl, dim))
    out.liquid.update({"buoyancy": zero_l, "drag": zero_l.copy(),
                       "theta-evolution": np.zeros(nl)})
    if nd:
        out.dust.update({"buoyancy": np.zeros((nd, dim)), "drag": np.zeros((nd, dim)),
                         "dust-continuity": np.zeros(nd), "gravity": np.zeros((nd, dim))})
        out.dust["gravity"][act] = md.gravity
    # the liquid's dust: the active, and the deposited as dust at rest (deposition on)
    lsel = (act | ~act) if nd and "deposition" in md.effects else act
    # §2.11, consistent form: the liquid pressure at each dust particle (active and
    # deposited), Shepard-interpolated over the liquid, its images and its ghosts
    p_t = np.zeros(nd)
    cm = np.ones((nd, dim))  # 1 / M_kk, the first-moment renormalisation of D2c / L2c
    if nd and consistent and "pressure" in md.effects and "buoyancy" in md.effects:
        sel = lsel if lsel.any() else act
        ps = pairs(md, dust.x[sel], l_ent)
        w = wendland(ps.q, dim, h) * m_b[ps.e] / rh_b[ps.e]
        den = sum_to(int(sel.sum()), ps, w)
        num = sum_to(int(sel.sum()), ps, w * p_b[ps.e])
        p_sel = np.where(den > 0, num / np.where(den > 0, den, 1.0), 0.0)
        # M_kk = sum_b V_b (r_b - r_i)_k (grad_i W_ib)_k, floored at 0.5 (§2.11)
        g_ps = (wendland_dq(ps.q, dim, h) / h)[:, None] * ps.rhat
        mom = sum_to(int(sel.sum()), ps, (m_b[ps.e] / rh_b[ps.e])[:, None] * (-ps.d) * g_ps)
        if defect != "consistent-without-moment":
            cm[np.nonzero(sel)[0]] = 1.0 / np.maximum(mom, 0.5)
        if defect == "consistent-without-shepard":  # the nearest liquid particle's p
            d2 = ((dust.x[sel][:, None, :] - liq.x[None, :, :]) ** 2).sum(axis=2)
            p_sel = p[np.argmin(d2, axis=1)]
        p_t[np.nonzero(sel)[0]] = p_sel
    if nd and lsel.any():
        # ---- liquid <- active and deposited dust (+ their wall ghosts in L2, (19)): L2,
        # L3, (19)
        ld_ent = entries(md, dust.x, lsel, images, ghosts=dust_ghosts)
        j = ld_ent.src
        pj = pairs(md, liq.x, ld_ent)
        a, e = pj.t, pj.e
        gj = ld_ent.ghost[e]
        grad = (wendland_dq(pj.q, dim, h) / h)[:, None] * pj.rhat
        if consistent:  # L2c (14c): (p_a - p~_j), a ghost's p~ hydrostatically corrected (9)
            pt_e = p_t[j[e]]
            pt_e = np.where(gj, pt_e + tait_inverse(pt_e, md.rho0, md.s, md.gamma)
                            * ((ld_ent.x[e] - ld_ent.origin[e]) @ md.gravity), pt_e)
            pfac = p[a] - pt_e
        else:
            pfac = p[a]
        out.liquid["buoyancy"] = -sum_to(
            nl, pj, (dust.m[j[e]] * th_d[j[e]] * pfac / (liq.rhohat[a] * rh_d[j[e]]))[:, None]
            * grad * cm[j[e]])  # a ghost carries its particle's 1 / M_kk
        u_aj = liq.v[a] - dust.v[j[e]] * ld_ent.sign[e]  # ghosts: M u
        K = drag_k(md, theta[a], 1.0 - theta[a] if defect == "drag-theta-d-of-liquid"
                   else th_d[j[e]], np.sqrt(dot(u_aj, u_aj)))
        dk = np.where(gj, 0.0, double_hump(pj.q, dim, h))
        out.liquid["drag"] = -dim * sum_to(
            nl, pj, (dust.m[j[e]] * K / (liq.rhohat[a] * rh_d[j[e]]) * dot(u_aj, pj.rhat)
                     * dk)[:, None] * pj.rhat)
        out.liquid["theta-evolution"] = -sum_to(nl, pj, dust.m[j[e]] * dot(u_aj, grad)) / rd

    if nd and act.any():
        j = d_ent.src
        # ---- active dust <- liquid (+ images; + ghosts in D2 only): D2, D3
        ia = np.nonzero(act)[0]
        na = ia.size
        pdl = pairs(md, dust.x[ia], l_ent)
        i, e = ia[pdl.t], pdl.e
        grad = (wendland_dq(pdl.q, dim, h) / h)[:, None] * pdl.rhat
        pdiff = p_b[e] - p_t[i] if consistent else p_b[e]  # D2c (15c): p_b - p~_i
        d2 = -sum_to(na, pdl, (m_b[e] * th_d[i] * pdiff / (rh_d[i] * rh_b[e]))[:, None] * grad
                     * cm[i])
        u_ib = dust.v[i] - v_b[e]
        ng = ~g[e]
        K = drag_k(md, th_b[e], 1.0 - th_b[e] if defect == "drag-theta-d-of-liquid"
                   else th_d[i], np.sqrt(dot(u_ib, u_ib)))
        dk = np.where(ng, double_hump(pdl.q, dim, h), 0.0)
        d3 = -dim * sum_to(na, pdl, (m_b[e] * K / (rh_d[i] * rh_b[e]) * dot(u_ib, pdl.rhat)
                                     * dk)[:, None] * pdl.rhat)
        out.dust["buoyancy"][ia] = d2
        out.dust["drag"][ia] = d3

        # ---- active dust <- active dust (13')
        pdd = pairs(md, dust.x[ia], d_ent)
        i, jj = ia[pdd.t], j[pdd.e]
        grad = (wendland_dq(pdd.q, dim, h) / h)[:, None] * pdd.rhat
        u_ij = dust.v[i] - dust.v[jj]
        out.dust["dust-continuity"][ia] = rh_d[ia] * sum_to(
            na, pdd, dust.m[jj] / rh_d[jj] * dot(u_ij, grad))
    return out
