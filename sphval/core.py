"""Thin Python binding of the C core (``csrc/sphval.h``) through cffi.

Whole numpy arrays cross the boundary, one call per field; the time loop runs in C
(:meth:`Simulation.advance` advances many steps per call and returns the per-step
diagnostics the core recorded).  Nothing here loops over particles.
"""

from __future__ import annotations

import math
import operator
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
import pandas as pd

from sphval._core import ffi, lib

LIQUID = 0
DUST = 1
PHASES = {"liquid": LIQUID, "dust": DUST}

#: Effect names in the order of their counter slots (bit index in the core), read from
#: the core's table of effects (csrc/effects.def).
EFFECTS: tuple[str, ...] = tuple(
    ffi.string(lib.sv_effect_name(k)).decode() for k in range(lib.sv_effect_count())
)
#: The effects that are rate terms (switched by ``Simulation.evaluate(effects)`` and
#: attributed in a fault); the others are structural (walls, images, summations ...).
RATE_EFFECTS: tuple[str, ...] = tuple(
    name for k, name in enumerate(EFFECTS) if lib.sv_effect_is_rate(k)
)
#: Standard gravity of the default configuration, m/s^2 (the core's default holds it).
STANDARD_GRAVITY: float = float(lib.sv_standard_gravity())
#: Field names and their codes.
FIELDS: dict[str, int] = {
    ffi.string(lib.sv_field_name(k)).decode(): k for k in range(lib.SV_NFIELDS)
}
#: Stored per-particle arrays that are not writable fields (checkpoints, csrc/state.c).
STORED: dict[str, int] = {
    ffi.string(lib.sv_stored_name(k)).decode(): k for k in range(lib.SV_NSTORED)
}
WRITABLE_FIELDS = ("x", "y", "z", "vx", "vy", "vz", "mass", "rhohat", "theta", "active")
DIAG_COLUMNS: tuple[str, ...] = (
    "t", "dt", "ekin_liquid", "ekin_dust", "umax", "rho_min", "rho_max", "theta_min",
    "clamp_events", "v_dust", "n_deposited", "dt_limit", "mass_liquid", "mass_dust",
    "theta_d_max", "wall_reflections",
)
DT_LIMIT_NAMES = ("cfl", "force", "viscosity", "drag", "dt_max")
DRAG_LAWS = {"gidaspow-paper": 0, "gidaspow-standard": 1, "constant": 2}
INTEGRATORS = {"pec": 0, "midpoint": 1}
#: form of the interphase pressure coupling L2 / D2 (docs/model.md §2.7, §2.11)
COUPLING_FORMS = {"paper": 0, "consistent": 1}

assert len(DIAG_COLUMNS) == lib.SV_NDIAG
assert 0 < len(EFFECTS) <= lib.SV_MAX_EFFECTS


def _core_defaults() -> dict[str, Any]:
    """The default configuration of the core (``sv_config_default``, the only copy of
    the default values) as :class:`CoreConfig` field values."""
    c = ffi.new("sv_config *")
    lib.sv_config_default(c, 2)
    out: dict[str, Any] = {
        name: float(getattr(c, name))
        for name in ("rho0", "sound_speed", "gamma", "alpha_av", "mu", "delta", "rho_dust",
                     "grain_diameter", "drag_k", "theta_min", "c_cfl", "c_force", "c_visc",
                     "c_drag", "dt_max", "dt_floor", "rho_rel_max", "energy_factor", "h")
    }
    out["dim"] = int(c.dim)
    out["gravity"] = tuple(float(c.gravity[a]) for a in range(3))
    out["effects"] = tuple(name for k, name in enumerate(EFFECTS)
                           if c.effects & (1 << k) and name != "liquid-continuity")
    out["drag_law"] = next(k for k, v in DRAG_LAWS.items() if v == c.drag_law)
    out["integrator"] = next(k for k, v in INTEGRATORS.items() if v == c.integrator)
    out["drag_blend"] = bool(c.drag_blend)
    out["drag_implicit"] = bool(c.drag_implicit)
    out["coupling_form"] = next(k for k, v in COUPLING_FORMS.items() if v == c.coupling_form)
    out["wall_free_slip"] = bool(c.wall_free_slip)
    out["deposit_level"] = None if math.isnan(c.deposit_level) else float(c.deposit_level)
    for name in ("periodic", "wall_lo", "wall_hi"):
        out[name] = tuple(bool(getattr(c, name)[a]) for a in range(3))
    return out


#: Defaults of :class:`CoreConfig`, read from the core.
CORE_DEFAULTS: dict[str, Any] = _core_defaults()


class SphvalError(Exception):
    """An argument or state error reported by the core (nothing was changed)."""


class UnstableError(SphvalError):
    """A run-time check failed: which phase, particle, field, step and time, and which
    term dominated the particle's rate of change (see :meth:`Simulation.fault_info`).

    The message is one line.  ``info`` is the full fault dictionary; the common entries
    are also attributes (``phase``, ``index``, ``field``, ``step``, ``t``, ``t_good``,
    ``position``, ``value``, ``dominant_term``, ``contributions``).  The simulation that
    raised it holds the last good state (time ``t_good``).
    """

    def __init__(self, message: str, info: dict[str, Any], diagnostics: pd.DataFrame):
        super().__init__(" ".join(message.split()))
        self.info = info
        self.diagnostics = diagnostics
        self.phase: str | None = info.get("phase")
        self.index: int | None = info.get("index")
        self.field: str | None = info.get("field")
        self.step: int | None = info.get("step")
        self.t: float | None = info.get("t")
        self.t_good: float | None = info.get("t_good")
        self.position: tuple[float, ...] | None = info.get("position")
        self.value: float | None = info.get("value")
        self.dominant_term: str | None = info.get("dominant_term")
        self.contributions: dict[str, float] = dict(info.get("contributions") or {})


def _effect_bits(names: Iterable[str]) -> int:
    bits = 0
    for name in names:
        if name not in EFFECTS:
            allowed = ", ".join(EFFECTS)
            raise SphvalError(f"unknown effect {name!r}: allowed effects are {allowed}")
        bits |= 1 << EFFECTS.index(name)
    return bits


@dataclass
class CoreConfig:
    """Configuration of one core simulation (mirrors ``sv_config``; SI units).  The
    defaults are the core's (``sv_config_default``, :data:`CORE_DEFAULTS`).

    ``effects`` is the list of physical terms to run (names of :data:`EFFECTS`);
    ``walls`` and ``periodic`` are derived by the core from the wall/periodic flags.
    """

    dim: int = CORE_DEFAULTS["dim"]
    h: float = CORE_DEFAULTS["h"]
    #: the domain has no default in the core (lo = hi = 0 there): the unit box
    lo: tuple[float, ...] = (0.0, 0.0, 0.0)
    hi: tuple[float, ...] = (1.0, 1.0, 0.0)
    periodic: tuple[bool, ...] = CORE_DEFAULTS["periodic"]
    wall_lo: tuple[bool, ...] = CORE_DEFAULTS["wall_lo"]
    wall_hi: tuple[bool, ...] = CORE_DEFAULTS["wall_hi"]
    #: True: free-slip walls; False: no-slip (the ghosts' -u in the laminar viscosity)
    wall_free_slip: bool = CORE_DEFAULTS["wall_free_slip"]
    gravity: tuple[float, ...] = CORE_DEFAULTS["gravity"]
    effects: tuple[str, ...] = CORE_DEFAULTS["effects"]
    rho0: float = CORE_DEFAULTS["rho0"]
    sound_speed: float = CORE_DEFAULTS["sound_speed"]
    gamma: float = CORE_DEFAULTS["gamma"]
    alpha_av: float = CORE_DEFAULTS["alpha_av"]
    mu: float = CORE_DEFAULTS["mu"]
    delta: float = CORE_DEFAULTS["delta"]
    rho_dust: float = CORE_DEFAULTS["rho_dust"]
    grain_diameter: float = CORE_DEFAULTS["grain_diameter"]
    drag_law: str = CORE_DEFAULTS["drag_law"]
    drag_blend: bool = CORE_DEFAULTS["drag_blend"]
    drag_k: float = CORE_DEFAULTS["drag_k"]
    drag_implicit: bool = CORE_DEFAULTS["drag_implicit"]
    #: "paper": L2/D2 of (14'), (15'); "consistent": the pressure-difference form (14c), (15c)
    coupling_form: str = CORE_DEFAULTS["coupling_form"]
    theta_min: float = CORE_DEFAULTS["theta_min"]
    deposit_level: float | None = CORE_DEFAULTS["deposit_level"]
    integrator: str = CORE_DEFAULTS["integrator"]
    c_cfl: float = CORE_DEFAULTS["c_cfl"]
    c_force: float = CORE_DEFAULTS["c_force"]
    c_visc: float = CORE_DEFAULTS["c_visc"]
    c_drag: float = CORE_DEFAULTS["c_drag"]
    dt_max: float = CORE_DEFAULTS["dt_max"]
    dt_floor: float = CORE_DEFAULTS["dt_floor"]
    rho_rel_max: float = CORE_DEFAULTS["rho_rel_max"]
    energy_factor: float = CORE_DEFAULTS["energy_factor"]

    def to_c(self) -> Any:
        """Fill an ``sv_config`` struct; raises SphvalError for unknown names."""
        if isinstance(self.dim, bool) or self.dim not in (2, 3):
            raise SphvalError(f"dim = {self.dim!r}: allowed values are 2 and 3")
        c = ffi.new("sv_config *")
        lib.sv_config_default(c, int(self.dim))
        c.dim = int(self.dim)
        c.h = float(self.h)
        for a in range(3):
            c.lo[a] = float(self.lo[a]) if a < len(self.lo) else 0.0
            c.hi[a] = float(self.hi[a]) if a < len(self.hi) else 0.0
            c.periodic[a] = int(bool(self.periodic[a])) if a < len(self.periodic) else 0
            c.wall_lo[a] = int(bool(self.wall_lo[a])) if a < len(self.wall_lo) else 0
            c.wall_hi[a] = int(bool(self.wall_hi[a])) if a < len(self.wall_hi) else 0
            c.gravity[a] = float(self.gravity[a]) if a < len(self.gravity) else 0.0
        c.effects = _effect_bits(("liquid-continuity", *self.effects))
        for name in ("rho0", "sound_speed", "gamma", "alpha_av", "mu", "delta", "rho_dust",
                     "grain_diameter", "drag_k", "theta_min", "c_cfl", "c_force", "c_visc",
                     "c_drag", "dt_max", "dt_floor", "rho_rel_max", "energy_factor"):
            setattr(c, name, float(getattr(self, name)))
        if self.drag_law not in DRAG_LAWS:
            raise SphvalError(
                f"drag_law {self.drag_law!r}: allowed values are {', '.join(DRAG_LAWS)}"
            )
        c.drag_law = DRAG_LAWS[self.drag_law]
        c.drag_blend = int(bool(self.drag_blend))
        c.drag_implicit = int(bool(self.drag_implicit))
        if self.coupling_form not in COUPLING_FORMS:
            raise SphvalError(f"coupling_form {self.coupling_form!r}: allowed values are "
                              f"{', '.join(COUPLING_FORMS)}")
        c.coupling_form = COUPLING_FORMS[self.coupling_form]
        c.wall_free_slip = int(bool(self.wall_free_slip))
        if self.integrator not in INTEGRATORS:
            raise SphvalError(
                f"integrator {self.integrator!r}: allowed values are {', '.join(INTEGRATORS)}"
            )
        c.integrator = INTEGRATORS[self.integrator]
        c.deposit_level = math.nan if self.deposit_level is None else float(self.deposit_level)
        return c

    def as_dict(self) -> dict[str, Any]:
        """Plain dictionary of all fields (for summaries)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


def _phase(phase: int | str) -> int:
    if isinstance(phase, str):
        if phase not in PHASES:
            raise SphvalError(f"phase {phase!r}: allowed values are liquid, dust")
        return PHASES[phase]
    if phase not in (LIQUID, DUST):
        raise SphvalError(f"phase {phase!r}: allowed values are 0 (liquid), 1 (dust)")
    return int(phase)


def _dptr(a: np.ndarray) -> Any:
    return ffi.cast("double *", ffi.from_buffer(a))


def resolve_threads(threads: int | None = None) -> int:
    """The thread count of a run: ``threads`` if given, else ``SPHVAL_THREADS``, else
    ``OMP_NUM_THREADS`` (its first entry, as OpenMP reads ``4,2``), else the number of
    usable cores.  A value that is not a whole number >= 1 is a :class:`SphvalError`
    naming where it came from.

    Python owns the thread choice: the core passes this count to every OpenMP loop
    (``num_threads``), so OpenMP's own reading of ``OMP_NUM_THREADS`` never applies; this
    function is where the variable is honoured.  Results do not depend on the count
    (gather-form pair loops)."""
    if threads is not None:
        try:
            n = operator.index(threads)  # int and numpy integers, not floats
        except TypeError:
            n = 0
        if isinstance(threads, bool) or n < 1:
            raise SphvalError(f"threads = {threads!r}: expected a whole number >= 1")
        return n
    for var in ("SPHVAL_THREADS", "OMP_NUM_THREADS"):
        env = os.environ.get(var, "").strip()
        if not env:
            continue
        first = env.split(",")[0].strip() if var == "OMP_NUM_THREADS" else env
        if not first.isdigit() or int(first) < 1:
            raise SphvalError(f"{var}={env!r}: expected a whole number >= 1 (or unset: "
                              "one thread per usable core)")
        return int(first)
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - non-Linux
        return max(1, os.cpu_count() or 1)


def default_threads() -> int:
    """Thread count when none is given: :func:`resolve_threads` ``(None)``."""
    return resolve_threads(None)


class Simulation:
    """One two-fluid SPH simulation held by the C core."""

    def __init__(self, config: CoreConfig, threads: int | None = None):
        self.config = config
        err = ffi.new("char[512]")
        out = ffi.new("sv_sim **")
        st = lib.sv_create(config.to_c(), out, err, 512)
        if st != lib.SV_OK:
            raise SphvalError(ffi.string(err).decode())
        self._sim = ffi.gc(out[0], lib.sv_destroy)
        self.threads = resolve_threads(threads)

    # ---- errors -------------------------------------------------------------
    def _check(self, status: int) -> None:
        if status != lib.SV_OK:
            raise SphvalError(ffi.string(lib.sv_error(self._sim)).decode())

    # ---- threads ------------------------------------------------------------
    @property
    def threads(self) -> int:
        """OpenMP threads used by the pair loops (results do not depend on it)."""
        return self._threads

    @threads.setter
    def threads(self, n: int) -> None:
        self._check(lib.sv_set_threads(self._sim, int(n)))
        self._threads = int(n)

    @property
    def par_threshold(self) -> int:
        """Targets per pair pass up to which the pass runs serially (default 256); a
        test lowers it so that a small run takes the parallel path."""
        return int(lib.sv_par_threshold(self._sim))

    @par_threshold.setter
    def par_threshold(self, n: int) -> None:
        self._check(lib.sv_set_par_threshold(self._sim, int(n)))

    def split_passes(self) -> int:
        """Pair passes so far that ran split over more than one OpenMP thread."""
        return int(lib.sv_split_passes(self._sim))

    # ---- particles ----------------------------------------------------------
    def count(self, phase: int | str) -> int:
        """Number of particles of a phase."""
        return int(lib.sv_count(self._sim, _phase(phase)))

    def add(self, phase: int | str, **values: np.ndarray | float) -> slice:
        """Append particles; every keyword is a writable field (array or scalar).

        At least one array fixes the count.  Mass and rhohat must be given (> 0).
        Returns the slice of the new particles' indices.  On any error the
        simulation keeps no partial particles.
        """
        ph = _phase(phase)
        unknown = sorted(set(values) - set(WRITABLE_FIELDS))
        if unknown:
            raise SphvalError(
                f"unknown particle fields {unknown}: allowed {', '.join(WRITABLE_FIELDS)}"
            )
        sizes = {np.size(v) for v in values.values() if np.ndim(v) > 0}
        if len(sizes) != 1:
            raise SphvalError(f"particle field arrays must have one common length, got {sizes}")
        n = sizes.pop()
        arrays = {k: np.ascontiguousarray(np.broadcast_to(np.asarray(v, float), (n,)))
                  for k, v in values.items()}
        for req in ("mass", "rhohat"):
            if req not in arrays:
                raise SphvalError(f"add(): field {req!r} is required")
        start = self.count(ph)
        self._check(lib.sv_add_particles(self._sim, ph, n))
        try:
            for name, arr in arrays.items():
                self._check(lib.sv_set_field(self._sim, ph, FIELDS[name], start, n, _dptr(arr)))
        except SphvalError:
            self._truncate(ph, start)
            raise
        return slice(start, start + n)

    def truncate(self, phase: int | str, n: int) -> None:
        """Drop the particles of a phase from index ``n`` on."""
        self._truncate(_phase(phase), int(n))

    def _truncate(self, ph: int, n: int) -> None:
        self._check(lib.sv_truncate(self._sim, ph, n))

    def _has_field(self, name: str) -> bool:
        return not (self.config.dim == 2 and name in ("z", "vz", "az"))

    def get(self, phase: int | str, name: str) -> np.ndarray:
        """Copy of one field of a phase as a float64 array (indices stable)."""
        ph = _phase(phase)
        if name not in FIELDS:
            raise SphvalError(f"unknown field {name!r}: allowed {', '.join(FIELDS)}")
        n = self.count(ph)
        out = np.empty(n, dtype=np.float64)
        self._check(lib.sv_get_field(self._sim, ph, FIELDS[name], 0, n, _dptr(out)))
        return out

    def set(self, phase: int | str, name: str, values: np.ndarray, offset: int = 0) -> None:
        """Overwrite a writable field from ``offset`` on."""
        ph = _phase(phase)
        if name not in WRITABLE_FIELDS:
            raise SphvalError(f"field {name!r} is not writable: {', '.join(WRITABLE_FIELDS)}")
        arr = np.ascontiguousarray(values, dtype=np.float64)
        self._check(lib.sv_set_field(self._sim, ph, FIELDS[name], offset, arr.size, _dptr(arr)))

    def positions(self, phase: int | str) -> np.ndarray:
        """(n, dim) array of positions."""
        names = ("x", "y", "z")[: self.config.dim]
        return np.column_stack([self.get(phase, k) for k in names])

    def velocities(self, phase: int | str) -> np.ndarray:
        """(n, dim) array of velocities."""
        names = ("vx", "vy", "vz")[: self.config.dim]
        return np.column_stack([self.get(phase, k) for k in names])

    # ---- time stepping ------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulated time (s)."""
        return float(lib.sv_time(self._sim))

    @property
    def steps(self) -> int:
        """Steps taken since creation."""
        return int(lib.sv_steps(self._sim))

    def evaluate(self, effects: Iterable[str] | None = None) -> None:
        """Compute the rates at the current state (no time advance): all of them, or with
        only the listed rate effects switched on (e.g. ``["drag"]``: each particle's drag
        acceleration in ``ax``/``ay``; structural effects such as walls and periodic
        images always apply; effects the run does not have are ignored)."""
        if effects is None:
            self._check(lib.sv_evaluate(self._sim))
        else:
            self._check(lib.sv_evaluate_effects(self._sim, _effect_bits(effects)))

    def advance(self, t_end: float, max_steps: int = 10**9, chunk: int = 4096
                ) -> pd.DataFrame:
        """Advance in C until ``time >= t_end`` (or ``max_steps``); returns the per-step
        diagnostics (columns :data:`DIAG_COLUMNS`), every step's row (the core runs up to
        ``chunk`` steps per call).  Raises :class:`UnstableError` when a run-time check
        fails, carrying the diagnostics recorded up to the failure.
        """
        return pd.DataFrame(self.advance_array(t_end, max_steps, chunk),
                            columns=list(DIAG_COLUMNS))

    def advance_array(self, t_end: float, max_steps: int = 10**9, chunk: int = 4096
                      ) -> np.ndarray:
        """:meth:`advance` returning the diagnostics as an array of shape (steps,
        ``len(DIAG_COLUMNS)``), columns in the order of :data:`DIAG_COLUMNS`: for loops
        that advance a few steps at a time, where building a DataFrame per call (about
        0.3 ms) costs more than the steps of a small system."""
        frames: list[np.ndarray] = []
        buf = np.zeros((max(int(chunk), 1), lib.SV_NDIAG))
        done = ffi.new("long *")
        left = int(max_steps)
        while True:
            n = min(left, buf.shape[0])
            st = lib.sv_advance(self._sim, float(t_end), n, _dptr(buf), buf.shape[0], done)
            frames.append(buf[: done[0]].copy())
            left -= done[0]
            if st != lib.SV_OK or left <= 0 or self.time >= t_end or done[0] == 0:
                break
        diag = frames[0] if len(frames) == 1 else np.concatenate(frames)
        if st == lib.SV_ERR_UNSTABLE:
            raise UnstableError(ffi.string(lib.sv_error(self._sim)).decode(),
                                self.fault_info(),
                                pd.DataFrame(diag, columns=list(DIAG_COLUMNS)))
        self._check(st)
        return diag

    def dt_limits(self) -> dict[str, float]:
        """Time-step limits of docs/model.md §7.1 at the current state and the chosen dt."""
        out = ffi.new("double[5]")
        self._check(lib.sv_dt_limits(self._sim, out))
        return {"cfl": out[0], "force": out[1], "viscosity": out[2], "drag": out[3],
                "dt": out[4]}

    def fault_info(self) -> dict[str, Any]:
        """Details of the failed check (empty if none failed).

        ``phase``, ``index``, ``field``, ``value``, ``position`` (after the failing step),
        ``step`` (number of the failing step), ``t`` (its end), ``t_good`` (time of the
        last good state, which the simulation now holds), ``rate`` (the rate attributed:
        ``a`` acceleration magnitude, ``drhohat`` or ``dtheta``), ``contributions`` (that
        rate's magnitude per active effect, each evaluated alone at the last good state),
        ``dominant_term`` (the largest) and ``rate_total`` (all effects together).
        """
        f = ffi.new("sv_fault *")
        if lib.sv_fault_info(self._sim, f) != lib.SV_OK:
            return {}
        phase = {LIQUID: "liquid", DUST: "dust"}.get(f.phase)
        fld = ffi.string(lib.sv_field_name(f.field)).decode() if f.field >= 0 else "dt"
        contrib = {EFFECTS[k]: float(f.contrib[k]) for k in range(len(EFFECTS))
                   if not math.isnan(f.contrib[k])}
        rate = {lib.SV_F_AX: "a", lib.SV_F_DRHOHAT: "drhohat",
                lib.SV_F_DTHETA: "dtheta"}.get(f.rate_field)
        return {"phase": phase, "index": int(f.index), "field": fld, "step": int(f.step),
                "t": float(f.t), "t_good": float(f.t_good),
                "position": tuple(float(f.pos[a]) for a in range(3)),
                "value": float(f.value), "rate": rate, "contributions": contrib,
                "dominant_term": EFFECTS[f.dominant] if f.dominant >= 0 else None,
                "rate_total": None if math.isnan(f.total) else float(f.total)}

    def counters(self) -> dict[str, dict[str, int]]:
        """Per-effect pair evaluations and particle passes since creation."""
        n = len(EFFECTS)
        pairs = ffi.new(f"unsigned long long[{n}]")
        passes = ffi.new(f"unsigned long long[{n}]")
        self._check(lib.sv_counters(self._sim, pairs, passes, n))
        return {EFFECTS[k]: {"pairs": int(pairs[k]), "passes": int(passes[k])} for k in range(n)}

    # ---- checkpoint and restart (csrc/state.c) ---------------------------------
    #: layout version of the core state vector (:meth:`get_state`)
    STATE_VERSION: int = int(lib.SV_STATE_VERSION)

    def get_state(self) -> np.ndarray:
        """The core's state vector (``SV_NSTATE`` doubles, layout of ``SV_S_*`` in
        csrc/sphval.h, entry 0 its version): time, step, the PEC and energy-check flags,
        the energy baseline, clamp and reflection counts, the maxima of the last
        evaluation and the particle counts."""
        out = np.empty(lib.SV_NSTATE, dtype=np.float64)
        self._check(lib.sv_get_state(self._sim, _dptr(out), out.size))
        return out

    def set_state(self, state: np.ndarray) -> None:
        """Restore a state vector of :meth:`get_state` (after the particles, their fields,
        the stored arrays and the counters); the core refuses another layout version,
        other particle counts or an out-of-range value, changing nothing."""
        arr = np.ascontiguousarray(state, dtype=np.float64)
        self._check(lib.sv_set_state(self._sim, _dptr(arr), arr.size))

    def get_stored(self, phase: int | str, name: str) -> np.ndarray:
        """Copy of a stored per-particle array that is not a writable field (:data:`STORED`)."""
        ph = _phase(phase)
        if name not in STORED:
            raise SphvalError(f"unknown stored array {name!r}: allowed {', '.join(STORED)}")
        n = self.count(ph)
        out = np.empty(n, dtype=np.float64)
        self._check(lib.sv_get_stored(self._sim, ph, STORED[name], 0, n, _dptr(out)))
        return out

    def set_stored(self, phase: int | str, name: str, values: np.ndarray) -> None:
        """Overwrite a stored per-particle array (all particles of the phase)."""
        ph = _phase(phase)
        if name not in STORED:
            raise SphvalError(f"unknown stored array {name!r}: allowed {', '.join(STORED)}")
        arr = np.ascontiguousarray(values, dtype=np.float64)
        if arr.size != self.count(ph):
            raise SphvalError(f"stored array {name}: {arr.size} values for "
                              f"{self.count(ph)} particles")
        self._check(lib.sv_set_stored(self._sim, ph, STORED[name], 0, arr.size, _dptr(arr)))

    def set_counters(self, counters: Mapping[str, Mapping[str, int]]) -> None:
        """Overwrite the per-effect counters with those of :meth:`counters`."""
        n = len(EFFECTS)
        if set(counters) != set(EFFECTS):
            raise SphvalError(f"counters: effects {sorted(counters)}, expected {list(EFFECTS)}")
        pairs = ffi.new(f"unsigned long long[{n}]", [int(counters[e]["pairs"]) for e in EFFECTS])
        passes = ffi.new(f"unsigned long long[{n}]",
                         [int(counters[e]["passes"]) for e in EFFECTS])
        self._check(lib.sv_set_counters(self._sim, pairs, passes, n))

    def neighbour_pairs(self, tgt: int | str, src: int | str) -> tuple[np.ndarray, ...]:
        """Neighbour pairs (r < 2h) the core finds: (target index, source index, r_i - r_j)."""
        t, s = _phase(tgt), _phase(src)
        total = ffi.new("long *")
        self._check(lib.sv_neighbour_pairs(self._sim, t, s, 0, ffi.NULL, ffi.NULL, ffi.NULL,
                                           ffi.NULL, ffi.NULL, total))
        n = int(total[0])
        ti = np.empty(n, dtype=np.int64)
        sj = np.empty(n, dtype=np.int64)
        d = np.empty((3, n))
        dx, dy, dz = (np.ascontiguousarray(d[k]) for k in range(3))
        self._check(lib.sv_neighbour_pairs(
            self._sim, t, s, n, ffi.cast("long *", ffi.from_buffer(ti)),
            ffi.cast("long *", ffi.from_buffer(sj)), _dptr(dx), _dptr(dy), _dptr(dz), total))
        return ti, sj, np.column_stack([dx, dy, dz])[:, : self.config.dim]


def kernel_eval(dim: int, h: float, r: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Kernels of docs/model.md §2.1 as the core evaluates them: W(r), dW/dr and the
    double-hump drag kernel D(r)."""
    rr = np.ascontiguousarray(r, dtype=np.float64).ravel()
    w, dw, d = np.empty_like(rr), np.empty_like(rr), np.empty_like(rr)
    st = lib.sv_kernel_eval(int(dim), float(h), rr.size, _dptr(rr), _dptr(w), _dptr(dw), _dptr(d))
    if st != lib.SV_OK:
        raise SphvalError(f"kernel_eval: dim must be 2 or 3 and h > 0 (got {dim}, {h})")
    return w, dw, d


def effects_used(counters: Mapping[str, Mapping[str, int]]) -> list[str]:
    """Effects whose counters show any work."""
    return [k for k, v in counters.items() if v["pairs"] or v["passes"]]
