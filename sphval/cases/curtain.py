"""Sand curtain poured through the free surface into a water tank (docs/model.md §5, §11.2;
the reference paper's §3.1).

A square domain L x L, periodic in x, with a ghost no-slip bottom and a free surface; water
to 0.33 m at hydrostatic density.  A row of ``n_row`` dust particles, centred in x, is
injected at the free surface every ``interval`` with ``u0`` downward (phase-exact placement,
docs/model.md §7.2); dust stops at the bottom (deposition).  The missing numbers of the paper
are reconstructed in docs/model.md §5.3: L = 1 m, L/h = 64, h/Δr = 2, 52 particles a row.

With ``dim = 3`` (docs/model.md §5.5) the tank is L × L × ``span``, periodic in x and z, and
the row is a sheet ``n_row`` Δr wide and ``sheet_layers`` Δr thick at the middle of the span;
θ_D follows from the measured mass flux (:func:`matched_theta`) and the defaults are the
coarse L/h = 32 with 26 particles a row (:data:`DEFAULTS_3D`).

The diagnostics of §5.4 are functions of particle arrays (:func:`diagnose`), sampled with the
time series and applied to the snapshots by the report:

* the liquid velocity binned on a grid of cell ``h`` and its stream function
  ψ(x, y) = ∫_0^y u_x dy' (ψ = 0 on the bottom wall); the two vortex centres are the
  extremum of ψ in each half (left: minimum, right: maximum for the counter-rotating pair
  with the liquid dragged down inside the curtain);
* the depth of the dust front (2 % quantile of the suspended dust height) and of the
  deepest suspended particle;
* the width of the dust cloud (2 %–98 % quantile range of x) in depth bins;
* the symmetry error of the gridded liquid velocity about the curtain axis;
* dust mass in the domain against the injected mass;
* the settling-velocity ratio of the outer parts of the curtain to the middle (outer and
  inner third of the dust at the same depth, :func:`outer_middle`);
* the dust mass below the plane :data:`FLUX_DEPTH` under the surface, whose slope is the
  measured mass flux (:func:`measured_flux`);
* in 3D, the sheet's spreading across its thickness (:func:`sheet_spread`); the grid
  diagnostics then use the liquid of the slab |z − z_sheet| < 2h around the sheet.
"""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np

from sphval import analytic
from sphval.cases.base import Case, ParameterError, finite_number, gate, merge_params, verdict
from sphval.core import COUPLING_FORMS, DUST, LIQUID, Simulation
from sphval.run import Probe, RunResult

#: docs/model.md §11.2 defaults (θ_D = 0.0176: the case that stirs the water)
DEFAULTS: dict[str, Any] = {
    "wall": "no-slip",
    "theta_d": 0.0176, "sound_speed": 32.0, "width": 1.0, "depth": 0.33,
    "l_over_h": 64, "h_over_dr": 2.0, "n_row": 52, "interval": 0.1, "u0": 0.25,
    "inject_stop": 10.0, "grain_diameter": 0.26e-3, "rho_dust": 2650.0,
    "rho_liquid": 1000.0, "viscosity": 1.0e-3, "drag_law": "gidaspow-paper",
    "drag_integration": "explicit", "alpha": 0.01, "density_diffusion": True,
    "delta": 0.1, "cfl": 0.25, "integrator": "pec", "t_end": 6.0,
    "output_interval": 0.05, "snapshots": [2.5, 5.0, 6.0], "coupling_form": "paper",
    "dim": 2, "span": 0.125, "sheet_layers": 2, "mass_flux": None,
}

#: the experiment's measured mass flux (kg/s, docs/model.md §5.1)
MEASURED_FLUX = 0.148
#: what ``dim = 3`` changes in the defaults: the coarse resolution (L/h = 32, 26 particles
#: a row = 0.406 m) and θ_D from the measured mass flux (:func:`matched_theta`)
DEFAULTS_3D: dict[str, Any] = {"l_over_h": 32, "n_row": 26, "theta_d": None,
                               "mass_flux": MEASURED_FLUX}
PARAM_DOC: dict[str, str] = {
    "wall": "wall condition on the liquid: no-slip (the reference paper's bottom, with the "
            "laminar viscosity mu) or free-slip (docs/model.md §9)",
    "theta_d": "dust volume fraction giving the particle mass m = θ_D ρ_D Δr^dim (0, 0.64); "
                "in 3D it follows from mass_flux unless set",
    "sound_speed": "numerical speed of sound s (m/s)",
    "width": "domain width and height L (m)",
    "depth": "initial water depth (m); rounded down to whole rows",
    "l_over_h": "resolution L/h (integer)",
    "h_over_dr": "smoothing length over spacing",
    "n_row": "dust particles per injected row (centred in x)",
    "interval": "time between injected rows (s)",
    "u0": "downward speed of injected dust (m/s)",
    "inject_stop": "no rows after this time (s)",
    "grain_diameter": "grain diameter d_p (m)",
    "rho_dust": "grain material density (kg/m^3)",
    "rho_liquid": "liquid reference density (kg/m^3)",
    "viscosity": "dynamic viscosity of the liquid (Pa s)",
    "drag_law": f"drag law: {', '.join(analytic.DRAG_LAWS[:2])}",
    "drag_integration": "explicit (dt cut to the drag limit) or implicit (docs/model.md §6.6)",
    "alpha": "artificial viscosity alpha",
    "density_diffusion": "δ-SPH density diffusion on (docs/model.md §8; off in the paper)",
    "delta": "δ-SPH coefficient",
    "cfl": "CFL number",
    "integrator": "time integrator (midpoint, pec)",
    "t_end": "end time (s)",
    "output_interval": "time-series sampling interval (s)",
    "snapshots": "snapshot times (s), the paper's figures at 2.5, 5 and 6 s",
    "coupling_form": "interphase pressure coupling: paper (the reference paper's L2/D2) or "
                     "consistent (the pressure-difference form divided by the dust's first "
                     "moment, docs/model.md §2.11)",
    "dim": "space dimension: 2 (the paper's set-up) or 3 (the tank periodic in x and z, "
           "the sheet n_row Δr wide in x and sheet_layers Δr thick in z; defaults l_over_h "
           "32, n_row 26, θ_D from mass_flux)",
    "span": "3D only: z extent of the periodic tank (m)",
    "sheet_layers": "3D only: thickness of the injected sheet in layers of Δr (integer)",
    "mass_flux": "3D only: injected dust mass flux (kg/s) that sets θ_D = F·interval/(ρ_D "
                 "n_row sheet_layers Δr³); the experiment's 0.148 by default",
}

#: depths below the surface (m) at which the cloud width is sampled in the time series
WIDTH_DEPTHS = (0.03, 0.1, 0.2)
#: the 2 cm depth bins around them (edges; every other bin is one of WIDTH_DEPTHS)
DEPTH_BINS = np.array([[d - 0.01, d + 0.01] for d in WIDTH_DEPTHS]).ravel()


def check_params(params: dict[str, Any]) -> dict[str, Any]:
    """Merge with the defaults (with ``dim = 3``: updated by :data:`DEFAULTS_3D`) and check
    every parameter (name, type and range)."""
    dim = params.get("dim", DEFAULTS["dim"])
    if isinstance(dim, bool) or dim not in (2, 3):
        raise ParameterError(f"dim = {dim!r}: allowed 2, 3", key="dim")
    dim = int(dim)
    out = merge_params(params, {**DEFAULTS, **DEFAULTS_3D} if dim == 3 else DEFAULTS)
    out["dim"] = dim
    if dim == 2:
        if out["mass_flux"] is not None:
            raise ParameterError("mass_flux: applies to dim = 3 only (in 2D set theta_d, the "
                                 "mass per metre of depth)", key="mass_flux")
    elif "theta_d" in params and params["theta_d"] is not None \
            and params.get("mass_flux") is not None:
        raise ParameterError("theta_d and mass_flux both set: in 3D θ_D follows from "
                             "mass_flux; set one of them", key="theta_d")
    elif "theta_d" in params and params["theta_d"] is not None:
        out["mass_flux"] = None
    if out["wall"] not in ("no-slip", "free-slip"):
        raise ParameterError(f"wall = {out['wall']!r}: allowed no-slip, free-slip", key="wall")
    positive = ("sound_speed", "width", "depth", "h_over_dr", "interval", "grain_diameter",
                "rho_dust", "rho_liquid", "viscosity", "cfl", "t_end", "output_interval")
    if dim == 3:
        positive = (*positive, "span")
        out["span"] = finite_number(out["span"], "span", PARAM_DOC["span"])
        if out["mass_flux"] is not None:
            f = finite_number(out["mass_flux"], "mass_flux", PARAM_DOC["mass_flux"])
            if f <= 0:
                raise ParameterError(f"mass_flux = {f:g}: must be > 0 "
                                     f"({PARAM_DOC['mass_flux']})", key="mass_flux")
            out["mass_flux"] = f
    for k in (*positive, "u0", "inject_stop", "alpha", "delta"):
        out[k] = finite_number(out[k], k, PARAM_DOC[k])
    for k in positive:
        if out[k] <= 0:
            raise ParameterError(f"{k} = {out[k]:g}: must be > 0 ({PARAM_DOC[k]})", key=k)
    for k in ("u0", "inject_stop", "alpha", "delta"):
        if out[k] < 0:
            raise ParameterError(f"{k} = {out[k]:g}: must be >= 0 ({PARAM_DOC[k]})", key=k)
    if out["cfl"] > 1.0:
        raise ParameterError(f"cfl = {out['cfl']:g}: allowed (0, 1]", key="cfl")
    integers = (("l_over_h", 8, 4096), ("n_row", 1, 100000),
                *((("sheet_layers", 1, 1000),) if dim == 3 else ()))
    for k, lo, hi in integers:
        v = out[k]
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) \
                or v != int(v) or not lo <= v <= hi:
            raise ParameterError(f"{k} = {v!r}: an integer in [{lo}, {hi}] ({PARAM_DOC[k]})",
                                 key=k)
        out[k] = int(v)
    if out["drag_law"] not in analytic.DRAG_LAWS[:2]:
        raise ParameterError(f"drag_law {out['drag_law']!r}: allowed "
                             f"{', '.join(analytic.DRAG_LAWS[:2])}", key="drag_law")
    if out["drag_integration"] not in ("explicit", "implicit"):
        raise ParameterError("drag_integration: allowed explicit, implicit",
                             key="drag_integration")
    if out["integrator"] not in ("midpoint", "pec"):
        raise ParameterError("integrator: allowed midpoint, pec", key="integrator")
    if out["coupling_form"] not in COUPLING_FORMS:
        raise ParameterError(f"coupling_form = {out['coupling_form']!r}: allowed "
                             f"{', '.join(COUPLING_FORMS)}", key="coupling_form")
    if not isinstance(out["density_diffusion"], bool):
        raise ParameterError("density_diffusion: expected true or false",
                             key="density_diffusion")
    snaps = out["snapshots"]
    if not isinstance(snaps, list | tuple) or not all(
            isinstance(t, int | float) and not isinstance(t, bool) and math.isfinite(t)
            and t >= 0 for t in snaps):
        raise ParameterError(f"snapshots = {snaps!r}: a list of times >= 0 (s)",
                             key="snapshots")
    out["snapshots"] = [float(t) for t in snaps]
    geo = geometry(out)
    if dim == 3 and out["mass_flux"] is not None:
        out["theta_d"] = matched_theta(out)
        if not 0.0 < out["theta_d"] < 0.64:
            raise ParameterError(f"mass_flux = {out['mass_flux']:g} kg/s: gives theta_d = "
                                 f"{out['theta_d']:.4g}, outside (0, 0.64); lower the flux "
                                 "or add sheet_layers", key="mass_flux")
    out["theta_d"] = finite_number(out["theta_d"], "theta_d", PARAM_DOC["theta_d"])
    if not 0.0 < out["theta_d"] < 0.64:
        raise ParameterError(f"theta_d = {out['theta_d']:g}: allowed (0, 0.64)", key="theta_d")
    if dim == 3 and geo["sheet_layers"] * geo["dr"] > out["span"] + 1e-12:
        raise ParameterError(f"sheet_layers = {out['sheet_layers']}: the sheet "
                             f"({out['sheet_layers']} x {geo['dr']:.4g} m) is thicker than "
                             f"span = {out['span']:g} m", key="sheet_layers")
    if geo["n_row"] * geo["dr"] > out["width"] + 1e-12:
        raise ParameterError(f"n_row = {out['n_row']}: {out['n_row']} particles at "
                             f"dr = {geo['dr']:.4g} m do not fit in the width "
                             f"{out['width']:g} m", key="n_row")
    if geo["rows"] < 4 or geo["surface"] > 0.9 * out["width"]:
        raise ParameterError(f"depth = {out['depth']:g}: need at least 4 rows and a water "
                             f"level below 0.9 L", key="depth")
    return out


def geometry(p: dict[str, Any]) -> dict[str, Any]:
    """Spacing, number of liquid rows, free-surface level and the injected row's extent."""
    L = float(p["width"])
    h = L / int(p["l_over_h"])
    dr = h / float(p["h_over_dr"])
    rows = math.floor(float(p["depth"]) / dr + 1e-9)
    surface = rows * dr
    half = 0.5 * int(p["n_row"]) * dr
    out = {"h": h, "dr": dr, "rows": rows, "surface": surface, "n_row": int(p["n_row"]),
           "x_lo": 0.5 * L - half, "x_hi": 0.5 * L + half, "axis": 0.5 * L,
           "dim": int(p.get("dim", 2))}
    if out["dim"] == 3:
        # the span in whole layers of dr (periodic z), the sheet centred in it
        nz = max(1, round(float(p["span"]) / dr))
        span = nz * dr
        layers = int(p["sheet_layers"])
        out.update({"span": span, "layers_z": nz, "sheet_layers": layers,
                    "z_axis": 0.5 * span, "z_lo": 0.5 * span - 0.5 * layers * dr,
                    "z_hi": 0.5 * span + 0.5 * layers * dr})
    return out


def z_offset(z: np.ndarray, g: dict[str, Any]) -> np.ndarray:
    """z − z_sheet of the nearest periodic image (the span of :func:`geometry` ``g``)."""
    span = g["span"]
    return np.mod(z - g["z_axis"] + 0.5 * span, span) - 0.5 * span


def matched_theta(p: dict[str, Any]) -> float:
    """θ_D of the 3D sheet whose injected mass flux is ``mass_flux``: a row of n_row x
    sheet_layers particles of mass θ_D ρ_D Δr³ every ``interval`` gives
    F = θ_D ρ_D n_row sheet_layers Δr³ / interval (docs/model.md §5.5)."""
    g = geometry(p)
    return float(p["mass_flux"]) * float(p["interval"]) / (
        float(p["rho_dust"]) * g["n_row"] * g["sheet_layers"] * g["dr"] ** 3)


def injected_flux(p: dict[str, Any]) -> float:
    """The mass flux the rows inject: θ_D ρ_D n_row (sheet_layers) Δr^dim / interval
    (kg/s in 3D, kg/(m s) in 2D)."""
    g = geometry(p)
    layers = g["sheet_layers"] if g["dim"] == 3 else 1
    return float(p["theta_d"]) * float(p["rho_dust"]) * g["n_row"] * layers \
        * g["dr"] ** g["dim"] / float(p["interval"])


def make_scene(scene: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
    """Full scene of the curtain case for the (checked) parameters."""
    p = check_params(params)
    g = geometry(p)
    L, dr = p["width"], g["dr"]
    s = copy.deepcopy({k: v for k, v in scene.items() if k not in ("parameters",)})
    s["parameters"] = p
    s.setdefault("scene", {})
    if g["dim"] == 3:
        Z = g["span"]
        s["domain"] = {"dim": 3, "lo": [0.0, 0.0, 0.0], "hi": [L, L, Z],
                       "periodic": ["x", "z"]}
        s["boundaries"] = {"bottom": "wall", "top": "free-surface", "sides": "periodic",
                           "sides_z": "periodic", "wall": p["wall"]}
    else:
        s["domain"] = {"dim": 2, "lo": [0.0, 0.0], "hi": [L, L], "periodic": ["x"]}
        s["boundaries"] = {"bottom": "wall", "top": "free-surface", "sides": "periodic",
                           "wall": p["wall"]}
    s["liquid"] = {"rho0": p["rho_liquid"], "viscosity": p["viscosity"],
                   "sound_speed": p["sound_speed"], "gamma": 7.0, "alpha": p["alpha"],
                   "delta": p["delta"]}
    s["dust"] = {"rho": p["rho_dust"], "grain_diameter": p["grain_diameter"]}
    # the row: n_row particles at x = x_lo + (i + 1/2) dr, y = surface (docs/model.md §5.2);
    # in 3D sheet_layers of them at z = z_lo + (k + 1/2) dr
    if g["dim"] == 3:
        s["blocks"] = [{"phase": "liquid", "lo": [0.0, 0.0, 0.0],
                        "hi": [L, g["surface"], g["span"]], "init": "hydrostatic"}]
        lo = [g["x_lo"], g["surface"], g["z_lo"]]
        hi = [g["x_hi"] - 0.25 * dr, g["surface"], g["z_hi"] - 0.25 * dr]
        vel = [0.0, -p["u0"], 0.0]
    else:
        s["blocks"] = [{"phase": "liquid", "lo": [0.0, 0.0], "hi": [L, g["surface"]],
                        "init": "hydrostatic"}]
        lo, hi = [g["x_lo"], g["surface"]], [g["x_hi"] - 0.25 * dr, g["surface"]]
        vel = [0.0, -p["u0"]]
    s["sources"] = [{"phase": "dust", "lo": lo, "hi": hi, "interval": p["interval"],
                     "velocity": vel, "theta": p["theta_d"], "start": 0.0,
                     "stop": p["inject_stop"]}]
    s["effects"] = {
        "gravity": True, "pressure": True, "artificial-viscosity": True,
        "laminar-viscosity": p["wall"] == "no-slip", "density-diffusion": p["density_diffusion"],
        "dust-continuity": True, "buoyancy": True,
        "drag": {"law": p["drag_law"], "integration": p["drag_integration"]},
        "theta": "evolution", "variable-mass": False, "deposition": True,
    }
    s["numerics"] = {"dr": dr, "h_over_dr": p["h_over_dr"], "cfl": p["cfl"],
                     "t_end": p["t_end"], "output_interval": p["output_interval"],
                     "integrator": p["integrator"], "surface": g["surface"],
                     "coupling_form": p["coupling_form"]}
    s["outputs"] = {"snapshots": [t for t in p["snapshots"] if t <= p["t_end"]],
                    "profiles": []}
    return s


# --------------------------------------------------------------------------- diagnostics

def liquid_grid(x: np.ndarray, y: np.ndarray, vx: np.ndarray, vy: np.ndarray, *,
                width: float, surface: float, cell: float
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Liquid velocity averaged over square cells of side ``cell`` (empty cells: 0).

    Returns the cell-centre coordinates xc (nx), yc (ny), the mean u_x and u_y (ny, nx)
    and the particle count per cell."""
    nx = max(1, round(width / cell))
    ny = max(1, math.ceil(surface / cell - 1e-9))
    ex = np.linspace(0.0, width, nx + 1)
    ey = np.linspace(0.0, ny * cell, ny + 1)
    cnt, _, _ = np.histogram2d(y, x, bins=(ey, ex))
    sx, _, _ = np.histogram2d(y, x, bins=(ey, ex), weights=vx)
    sy, _, _ = np.histogram2d(y, x, bins=(ey, ex), weights=vy)
    with np.errstate(invalid="ignore", divide="ignore"):
        ux = np.where(cnt > 0, sx / np.maximum(cnt, 1), 0.0)
        uy = np.where(cnt > 0, sy / np.maximum(cnt, 1), 0.0)
    return 0.5 * (ex[1:] + ex[:-1]), 0.5 * (ey[1:] + ey[:-1]), ux, uy, cnt


def stream_function(ux: np.ndarray, cell: float) -> np.ndarray:
    """ψ(x, y) = ∫_0^y u_x dy' on the grid (ψ = 0 on the bottom wall), at cell centres."""
    return (np.cumsum(ux, axis=0) - 0.5 * ux) * cell


def vortex_centres(xc: np.ndarray, yc: np.ndarray, psi: np.ndarray, axis: float
                   ) -> dict[str, float]:
    """Centres of the two vortices: the minimum of ψ left of the axis and the maximum right
    of it (clockwise left, anticlockwise right: liquid dragged down inside the curtain, back
    up outside).  ψ at the centre is the volume flux of the recirculation (m²/s)."""
    out: dict[str, float] = {}
    for side, sel, pick in (("left", xc < axis, np.argmin), ("right", xc >= axis, np.argmax)):
        sub = psi[:, sel]
        if sub.size == 0:
            continue
        j = np.unravel_index(pick(sub), sub.shape)
        out[f"vortex_{side}_x"] = float(xc[sel][j[1]])
        out[f"vortex_{side}_y"] = float(yc[j[0]])
        out[f"vortex_{side}_psi"] = float(sub[j])
    return out


def symmetry_error(ux: np.ndarray, uy: np.ndarray) -> float:
    """‖u − M u‖ / (‖u‖ + ‖M u‖) for the mirror M about the grid's vertical centre line
    (M u = (−u_x, u_y) at the mirrored cell): 0 for a symmetric field, about 0.7 for two
    unrelated fields of the same size."""
    mx, my = -ux[:, ::-1], uy[:, ::-1]
    num = math.sqrt(float(np.sum((ux - mx) ** 2 + (uy - my) ** 2)))
    den = math.sqrt(float(np.sum(ux**2 + uy**2))) + math.sqrt(float(np.sum(mx**2 + my**2)))
    return num / den if den > 0 else 0.0


def cloud_width(xd: np.ndarray, depth: np.ndarray, bins: np.ndarray, q: float = 0.02,
                min_count: int = 5) -> np.ndarray:
    """Width of the dust cloud (quantile range q … 1−q of x) in each depth bin (NaN where
    fewer than ``min_count`` particles)."""
    k = np.digitize(depth, bins) - 1
    out = np.full(bins.size - 1, np.nan)
    order = np.argsort(k, kind="stable")
    ks, xs = k[order], xd[order]
    starts = np.searchsorted(ks, np.arange(bins.size - 1), side="left")
    ends = np.searchsorted(ks, np.arange(bins.size - 1), side="right")
    for b in range(bins.size - 1):  # one quantile per depth bin (tens of bins)
        if ends[b] - starts[b] >= min_count:
            lo, hi = np.quantile(xs[starts[b]:ends[b]], [q, 1.0 - q])
            out[b] = hi - lo
    return out


def diagnose(liq: dict[str, np.ndarray], dust: dict[str, np.ndarray], p: dict[str, Any]
             ) -> dict[str, float]:
    """The §5.4 diagnostics of one state (arrays of the liquid and dust fields)."""
    g = geometry(p)
    L, surface, axis, h = p["width"], g["surface"], g["axis"], g["h"]
    out: dict[str, float] = {}
    lx, ly, lvx, lvy = liq["x"], liq["y"], liq["vx"], liq["vy"]
    if g["dim"] == 3 and "z" in liq:
        # the liquid of the slab |z - z_axis| < 2h around the sheet: the 3D counterpart of
        # the 2D curtain plane (the span-averaged field: liquid_urms_span)
        dzl = z_offset(liq["z"], g)
        _, _, sux, suy, _ = liquid_grid(lx, ly, lvx, lvy, width=L, surface=surface, cell=h)
        out["liquid_urms_span"] = float(np.sqrt(np.mean(sux**2 + suy**2)))
        slab = np.abs(dzl) < 2.0 * h
        lx, ly, lvx, lvy = lx[slab], ly[slab], lvx[slab], lvy[slab]
    xc, yc, ux, uy, _ = liquid_grid(lx, ly, lvx, lvy, width=L, surface=surface, cell=h)
    psi = stream_function(ux, h)
    out.update(vortex_centres(xc, yc, psi, axis))
    out["symmetry_error"] = symmetry_error(ux, uy)
    speed = np.hypot(liq["vx"], liq["vy"]) if "vz" not in liq else np.sqrt(
        liq["vx"]**2 + liq["vy"]**2 + liq["vz"]**2)
    out["liquid_umax"] = float(speed.max()) if speed.size else 0.0
    out["liquid_urms_grid"] = float(np.sqrt(np.mean(ux**2 + uy**2)))
    act = dust["active"] > 0 if dust["x"].size else np.zeros(0, bool)
    xd, yd, vyd = dust["x"][act], dust["y"][act], dust["vy"][act]
    depth = surface - yd
    wet = depth > 0.5 * g["dr"]
    out["dust_mass_domain"] = float(dust["mass"].sum()) if dust["x"].size else 0.0
    out["dust_suspended"] = float(act.sum())
    if wet.sum() >= 5:
        out["front_depth"] = float(surface - np.quantile(yd[wet], 0.02))
        out["deepest_depth"] = float(depth[wet].max())
        out["dust_centre_offset"] = float(np.mean(xd[wet]) - axis)
        w = cloud_width(xd[wet], depth[wet], DEPTH_BINS)
        for i, d in enumerate(WIDTH_DEPTHS):
            out[f"width_{d * 100:g}cm"] = float(w[2 * i])
        out.update(outer_middle(xd[wet], depth[wet], vyd[wet], axis))
        if g["dim"] == 3 and "z" in dust:
            out.update(sheet_spread(z_offset(dust["z"][act][wet], g), depth[wet]))
    if dust["x"].size:
        below = dust["y"] < surface - FLUX_DEPTH
        out["dust_mass_below"] = float(dust["mass"][below].sum())
    return out


#: depth below the surface (m) of the plane through which the dust mass flux is measured
FLUX_DEPTH = 0.1


def sheet_spread(dz: np.ndarray, depth: np.ndarray) -> dict[str, float]:
    """Spreading of the 3D sheet across its thickness from the dust's offsets ``dz`` from the
    sheet's mid-plane (:func:`z_offset`): their rms and their 2 %–98 % range in the depth
    bins of :data:`WIDTH_DEPTHS` (NaN below 5 particles)."""
    out = {"sheet_rms_z": float(np.sqrt(np.mean(dz**2))) if dz.size else math.nan}
    w = cloud_width(dz, depth, DEPTH_BINS)
    for i, d in enumerate(WIDTH_DEPTHS):
        out[f"thickness_{d * 100:g}cm"] = float(w[2 * i])
    return out


def outer_middle(x: np.ndarray, depth: np.ndarray, vy: np.ndarray, axis: float,
                 dz: float = 0.02, below: float = 0.03) -> dict[str, float]:
    """Settling of the outer parts of the curtain against its middle, at the same depth.

    Dust deeper than ``below`` is binned by depth (bins of ``dz``); in each bin of at least
    6 particles the third farthest from the axis is "outer", the third nearest "middle"
    (by rank of |x − axis|, so the split follows the cloud's width at that depth).  Returns
    the mean v_y of each over all bins and their ratio (> 1: the outer parts settle
    faster)."""
    sel = depth > below
    if sel.sum() < 6:
        return {}
    k = np.floor(depth[sel] / dz).astype(np.int64)
    r = np.abs(x[sel] - axis)
    v = vy[sel]
    order = np.lexsort((r, k))                    # by bin, then by distance from the axis
    ks, vs = k[order], v[order]
    first = np.searchsorted(ks, ks, side="left")
    count = np.searchsorted(ks, ks, side="right") - first
    rank = (np.arange(ks.size) - first) / np.maximum(count, 1)  # 0 … <1 within each bin
    ok = count >= 6
    mid, outer = ok & (rank < 1 / 3), ok & (rank >= 2 / 3)
    if mid.sum() == 0 or outer.sum() == 0:
        return {}
    vm, vo = float(vs[mid].mean()), float(vs[outer].mean())
    return {"v_middle": vm, "v_outer": vo, "outer_middle_ratio": vo / vm if vm else math.nan}


def _fields(sim: Simulation, ph: int, names: tuple[str, ...]) -> dict[str, np.ndarray]:
    return {n: sim.get(ph, n) for n in names}


def probes(scene: dict[str, Any]) -> tuple[Probe, ...]:
    """The §5.4 diagnostics at every sample."""
    p = scene["parameters"]

    zed = ("z",) if p.get("dim", 2) == 3 else ()

    def curtain(sim: Simulation, t: float) -> dict[str, float]:
        liq = _fields(sim, LIQUID, ("x", "y", "vx", "vy", *zed, *(f"v{a}" for a in zed)))
        dust = _fields(sim, DUST, ("x", "y", "vx", "vy", "mass", "active", *zed))
        return diagnose(liq, dust, p)

    return (curtain,)


def single_grain_velocity(p: dict[str, Any]) -> float:
    """Terminal velocity of a single grain with the model's drag law (docs/model.md §6.1),
    the θ_D → 0 limit of the settling velocity of §4.5."""
    sol = analytic.settling_velocity(theta_d=1e-9, d_p=p["grain_diameter"],
                                     rho_d=p["rho_dust"], rho_l=p["rho_liquid"],
                                     mu=p["viscosity"], drag_law=p["drag_law"])
    return float(sol.v_dust)


def analyse(result: RunResult) -> dict[str, Any]:
    """Summary of the §5.4 observations over the run (time-series means and end values)."""
    p = result.scene["parameters"]
    ts = result.timeseries
    g = geometry(p)
    out: dict[str, Any] = {"surface": g["surface"], "dr": g["dr"],
                           "v_single_grain": single_grain_velocity(p),
                           "injected_dust_mass": result.summary["injected_dust_mass"],
                           "theta_d": float(p["theta_d"]), "injected_flux": injected_flux(p)}
    if ts.empty:
        return out
    out.update(measured_flux(ts, p))
    last = ts.iloc[-1]
    for k in ("dust_mass_domain", "front_depth", "liquid_umax", "symmetry_error",
              "vortex_left_x", "vortex_left_y", "vortex_left_psi", "vortex_right_x",
              "vortex_right_y", "vortex_right_psi", "outer_middle_ratio"):
        if k in ts:
            out[f"{k}_end"] = float(last[k])
    if "dust_mass_domain" in ts:
        out["dust_mass_error"] = float(last["dust_mass_domain"] - out["injected_dust_mass"])
    late = ts[ts.t >= 0.5 * ts.t.iloc[-1]]
    for k in ("symmetry_error", "outer_middle_ratio", "liquid_urms_grid"):
        if k in late:
            out[f"{k}_late_mean"] = float(late[k].mean())
    if "front_depth" in ts:
        fr = ts.dropna(subset=["front_depth"])
        sel = (fr.t >= 1.0) & (fr.front_depth < 0.8 * g["surface"])
        if sel.sum() >= 3:
            out["front_speed"] = float(np.polyfit(fr.t[sel], fr.front_depth[sel], 1)[0])
    out["clamp_events"] = int(result.steps["clamp_events"].iloc[-1]) \
        if len(result.steps) else 0
    return out


def measured_flux(ts: Any, p: dict[str, Any]) -> dict[str, float]:
    """The dust mass flux through the plane :data:`FLUX_DEPTH` below the surface: the slope
    of a straight line fitted to the dust mass below it, from 0.5 s after the first dust
    crosses it to the end of the injection (or of the run); kg/s in 3D, kg/(m s) in 2D.
    Beside it the window and the injected flux it should equal once the sheet is steady."""
    if "dust_mass_below" not in ts:
        return {}
    m = ts.dropna(subset=["dust_mass_below"])
    crossed = m[m.dust_mass_below > 0]
    if crossed.empty:
        return {}
    t0 = float(crossed.t.iloc[0]) + 0.5
    t1 = min(float(p["inject_stop"]), float(m.t.iloc[-1]))
    sel = (m.t >= t0) & (m.t <= t1)
    if sel.sum() < 5:
        return {}
    slope = float(np.polyfit(m.t[sel], m.dust_mass_below[sel], 1)[0])
    return {"measured_flux": slope, "flux_window_start": t0, "flux_window_end": t1}


#: relative tolerance of "dust mass in the domain equals the injected mass" (the two are
#: sums of the same particle masses in different orders)
MASS_RTOL = 1e-12


def criterion(result: RunResult) -> dict[str, Any]:
    """The scene's pass criterion (sphval/scenes/curtain.toml): the run reached t_end with
    no fault (:func:`~sphval.cases.base.judge` fails it otherwise) and the dust mass in the
    domain equals the injected mass (relative difference < 1e-12); the comparison with the
    observations of docs/model.md §5.4 is the report's, not gated here."""
    m = result.metrics
    inj = m.get("injected_dust_mass", 0.0)
    err = m.get("dust_mass_error")
    acc = f"dust mass in the domain = injected mass (relative difference < {MASS_RTOL:g})"
    if err is None or inj <= 0:
        return verdict("no dust injected or no sample", [gate("dust_mass_error", err, None,
                                                              acc)])
    rel = abs(err) / inj
    unit = "kg" if int(result.scene.get("parameters", {}).get("dim", 2)) == 3 else "kg/m"
    return verdict(f"reached t_end with no fault; dust mass difference {rel:.3g} of the "
                   f"injected {inj:.6g} {unit}", [gate("dust_mass_rel_error", rel,
                                                     rel < MASS_RTOL, acc)])


CASE = Case(name="curtain", description="sand curtain poured through the free surface "
            "into a water tank (periodic x, dust rows every 0.1 s) against the "
            "experiment's observations", defaults=DEFAULTS, make_scene=make_scene,
            probes=probes, analyse=analyse, criterion=criterion)
