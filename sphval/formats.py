"""Snapshot file formats: self-describing HDF5 and binary VTK PolyData (``.vtp`` + ``.pvd``)
for ParaView.

The writers take the snapshots of a run, ``{t: {phase: {field: array}}}`` as
:func:`sphval.run.snapshot` stores them (fields ``x, y[, z], vx, vy[, vz], mass, rhohat,
theta, active, pressure, rho``; phases ``liquid`` and ``dust``, either may hold 0
particles).  Both writers take the unit and the description of every field from one table,
:data:`FIELD_INFO`; the layouts are described in the README ("The run folder",
"Reading the snapshots").
"""

from __future__ import annotations

import base64
import functools
import json
import os
import subprocess
import tempfile
import zlib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np

from sphval import __version__

Snapshots = Mapping[float, Mapping[str, Mapping[str, np.ndarray]]]

#: name and version of the HDF5 layout (file attributes ``format``, ``format_version``)
HDF5_FORMAT = "sphval-snapshots"
HDF5_FORMAT_VERSION = 1


@dataclass(frozen=True)
class FieldInfo:
    """Unit and meaning of one per-particle field (SI units; ``"1"`` is dimensionless)."""

    unit: str
    description: str
    #: unit in 2D where it differs (masses are per metre of depth, docs/model.md §0)
    unit_2d: str | None = None
    #: a 0/1 flag, written as an unsigned 8-bit integer instead of the core's double
    flag: bool = False

    def unit_in(self, dim: int) -> str:
        """The unit of the field in a ``dim``-dimensional run."""
        return self.unit_2d if dim == 2 and self.unit_2d is not None else self.unit


#: every per-particle field of the core (``sphval.core.FIELDS``): unit and description
FIELD_INFO: dict[str, FieldInfo] = {
    "x": FieldInfo("m", "position, x coordinate"),
    "y": FieldInfo("m", "position, y coordinate (vertical in 2D)"),
    "z": FieldInfo("m", "position, z coordinate (vertical in 3D)"),
    "vx": FieldInfo("m/s", "velocity, x component"),
    "vy": FieldInfo("m/s", "velocity, y component"),
    "vz": FieldInfo("m/s", "velocity, z component"),
    "ax": FieldInfo("m/s^2", "acceleration, x component"),
    "ay": FieldInfo("m/s^2", "acceleration, y component"),
    "az": FieldInfo("m/s^2", "acceleration, z component"),
    "mass": FieldInfo("kg", "particle mass (per metre of depth in 2D)", unit_2d="kg/m"),
    "rhohat": FieldInfo("kg/m^3", "volume density rho^ = theta rho: mass of the particle's "
                        "phase per unit mixture volume (docs/model.md §0)"),
    "theta": FieldInfo("1", "volume fraction of the particle's own phase: theta_L at a "
                       "liquid particle, theta_D at a dust particle (docs/model.md §0)"),
    "active": FieldInfo("1", "1 = moving, 0 = deposited (a dust particle stopped on the "
                        "bed, docs/model.md §9); stored as uint8, the core keeps a double",
                        flag=True),
    "pressure": FieldInfo("Pa", "pressure from the Tait equation of state (docs/model.md "
                          "§2.6); 0 for dust, which carries none"),
    "rho": FieldInfo("kg/m^3", "material density rho = rhohat / theta"),
    "drhohat": FieldInfo("kg/(m^3 s)", "rate of change of rhohat"),
    "dtheta": FieldInfo("1/s", "rate of change of theta"),
}

_AXES = ("x", "y", "z")
#: attributes of an HDF5 file that ``meta`` may not set
_RESERVED = ("format", "format_version", "json_attributes")


def _dim(t: float, phase: str, fields: Mapping[str, np.ndarray]) -> int:
    """Check one phase of one snapshot and return its dimension (2 without ``z``, else 3).

    Raises ValueError (one line: what is wrong, what is allowed) for an unknown field, a
    missing coordinate or velocity component, arrays that are not 1-D of one length, or a
    flag with values other than 0 and 1."""
    where = f"snapshot t = {t:g} s, phase {phase!r}"
    unknown = sorted(set(fields) - set(FIELD_INFO))
    if unknown:
        raise ValueError(f"{where}: unknown field(s) {', '.join(unknown)}; allowed: "
                         f"{', '.join(FIELD_INFO)}")
    dim = 3 if "z" in fields else 2
    for prefix in ("", "v", "a"):
        names = [prefix + a for a in _AXES]
        need = names[:dim] if prefix != "a" or any(n in fields for n in names) else []
        missing = [n for n in need if n not in fields]
        extra = [n for n in names[dim:] if n in fields]
        if missing or extra:
            raise ValueError(f"{where}: a {dim}D snapshot needs fields {', '.join(need)}"
                             f"{' (missing ' + ', '.join(missing) + ')' if missing else ''}"
                             f"{' and may not have ' + ', '.join(extra) if extra else ''}")
    shapes = {name: np.shape(arr) for name, arr in fields.items()}
    if len(set(shapes.values())) != 1 or len(shapes["x"]) != 1:
        raise ValueError(f"{where}: every field must be a 1-D array of one length, got "
                         + ", ".join(f"{k} {v}" for k, v in shapes.items()))
    for name, arr in fields.items():
        if FIELD_INFO[name].flag and not np.isin(np.asarray(arr), (0, 1)).all():
            raise ValueError(f"{where}: field {name!r} is a flag: allowed values 0 and 1")
    return dim


def _stored(name: str, arr: np.ndarray) -> np.ndarray:
    """A field as written: flags as uint8, everything else as float64 (the core's values,
    bit for bit)."""
    return np.asarray(arr, dtype=np.uint8 if FIELD_INFO[name].flag else np.float64)


def _run_dim(snapshots: Snapshots) -> int | None:
    """The one dimension of all snapshots (None without any); ValueError if they differ."""
    dims = {_dim(t, ph, f) for t, phases in snapshots.items() for ph, f in phases.items()}
    if len(dims) > 1:
        raise ValueError(f"snapshots mix dimensions {sorted(dims)}: one run has one dim")
    return dims.pop() if dims else None


@functools.cache
def source_commit() -> str:
    """The git commit of the sphval source checkout this module was loaded from, with
    ``-dirty`` when ``sphval/`` or ``csrc/`` have uncommitted changes; ``"unknown"`` for an
    installed package (no checkout) or without git.  Asked once per process (two git
    calls, ~20 ms): the code that runs is the code that was loaded."""
    root = Path(__file__).resolve().parents[1]
    if not (root / ".git").exists():
        return "unknown"
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True,
                              text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "sphval", "csrc"],
                               cwd=root, capture_output=True, text=True, timeout=10,
                               check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return head + ("-dirty" if dirty else "") if head else "unknown"


def _json_default(o: Any) -> Any:
    """JSON value of a numpy scalar or array, a set or tuple (a list), else its str."""
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, set | tuple):
        return list(o)
    return str(o)


def describe(snapshots: Snapshots, meta: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The metadata both writers record: sphval version, git commit, dim (from the
    snapshots), and from ``meta["scene"]`` (a validated scene) h, dr, t_end and the scene
    itself (without its private ``_`` keys); then every other entry of ``meta``, which may
    also set h, dr, t_end, commit, sphval_version explicitly.  Values are str, int, float,
    bool, or (scene, lists, mappings) JSON-serialisable objects."""
    meta = dict(meta or {})
    bad = [k for k in _RESERVED if k in meta]
    if bad:
        raise ValueError(f"meta may not set {', '.join(bad)}: they describe the file format")
    out: dict[str, Any] = {"sphval_version": __version__, "commit": source_commit()}
    dim = _run_dim(snapshots)
    scene = meta.pop("scene", None)
    if scene is not None:
        scene = {k: v for k, v in scene.items() if not str(k).startswith("_")}
        num = scene.get("numerics", {})
        if "dim" in scene.get("domain", {}):
            out["dim"] = int(scene["domain"]["dim"])
        if "dr" in num:
            out["dr"] = float(num["dr"])
            if "h_over_dr" in num:
                out["h"] = float(num["h_over_dr"]) * float(num["dr"])
        if "t_end" in num:
            out["t_end"] = float(num["t_end"])
        if "name" in scene.get("scene", {}):
            out["scene_name"] = str(scene["scene"]["name"])
        out["scene"] = scene
    if dim is not None:
        if out.get("dim", dim) != dim or meta.get("dim", dim) != dim:
            raise ValueError(f"the scene or meta says dim = {meta.get('dim', out.get('dim'))}"
                             f" but the snapshots are {dim}D")
        out["dim"] = dim
    out.update(meta)
    return out


def _attribute(value: Any) -> tuple[Any, bool]:
    """An HDF5 attribute value and whether it holds JSON text (mappings, lists, None)."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, str | bool | int | float):
        return value, False
    return json.dumps(value, default=_json_default, sort_keys=True), True


def _atomic_path(path: Path) -> Path:
    """A new empty file next to ``path`` to write into before ``os.replace``, with the
    permissions a plain ``open(path, "w")`` would give (mkstemp makes it 0600)."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    return Path(tmp)


def write_hdf5(path: Path, snapshots: Snapshots, *, meta: Mapping[str, Any] | None = None,
               compression: bool = False) -> None:
    """Write the snapshots to one self-describing HDF5 file, atomically (a temporary file
    in the same folder, then ``os.replace``; a failed write leaves ``path`` as it was).

    Layout: file attributes from :func:`describe` (``format``, ``format_version``,
    ``sphval_version``, ``commit``, ``dim``, ``h``, ``dr``, ``t_end``, ``scene`` as JSON,
    the entries of ``meta``; ``json_attributes`` names those holding JSON text); one group
    ``/snapshot_<k>`` per snapshot in time order with attributes ``t``, ``t_units`` = "s"
    and ``index``; in it a group per phase (attribute ``count``, int64) with one dataset per
    field, each with attributes ``units`` and ``description`` (:data:`FIELD_INFO`).  Floats
    are float64 as the core computed them, ``active`` is uint8.  ``compression``: gzip
    (level 4, with shuffle) for the non-empty datasets."""
    import h5py

    path = Path(path)
    attrs = {"format": HDF5_FORMAT, "format_version": HDF5_FORMAT_VERSION,
             **describe(snapshots, meta)}
    dim = attrs.get("dim", 2)
    tmp = _atomic_path(path)
    try:
        with h5py.File(tmp, "w") as f:
            json_names = []
            for key, value in attrs.items():
                f.attrs[key], is_json = _attribute(value)
                if is_json:
                    json_names.append(key)
            f.attrs["json_attributes"] = json.dumps(json_names)
            for k, (t, phases) in enumerate(sorted(snapshots.items())):
                g = f.create_group(f"snapshot_{k:04d}")
                g.attrs["t"] = float(t)
                g.attrs["t_units"] = "s"
                g.attrs["index"] = k
                for phase, fields in phases.items():
                    gp = g.create_group(phase)
                    gp.attrs["count"] = np.int64(len(fields["x"]))
                    for name, arr in fields.items():
                        data = _stored(name, arr)
                        opts: dict[str, Any] = {}
                        if compression and data.size:
                            opts = {"compression": "gzip", "compression_opts": 4,
                                    "shuffle": True}
                        ds = gp.create_dataset(name, data=data, **opts)
                        ds.attrs["units"] = FIELD_INFO[name].unit_in(dim)
                        ds.attrs["description"] = FIELD_INFO[name].description
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _plain(value: Any) -> Any:
    """A Python value of an HDF5 attribute (str for strings, int/float for scalars)."""
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.generic):
        return value.item()
    return value


def read_hdf5(path: Path) -> tuple[dict[str, Any], dict[float, dict[str, dict[str, np.ndarray]]]]:
    """The file attributes (JSON ones parsed) and the snapshots ``{t: {phase: {field:
    array}}}`` of a file written by :func:`write_hdf5` (arrays with their stored dtypes:
    float64, ``active`` uint8).  A file written before the format had a name (no
    ``format`` attribute, the same groups) reads with the attributes it has; another
    format or a newer version raises ValueError."""
    import h5py

    with h5py.File(path, "r") as f:
        meta = {k: _plain(v) for k, v in f.attrs.items()}
        fmt = meta.get("format", HDF5_FORMAT)
        version = meta.get("format_version", 0)
        if fmt != HDF5_FORMAT or version > HDF5_FORMAT_VERSION:
            raise ValueError(f"{path}: format {fmt!r} version {version}: this sphval reads "
                             f"{HDF5_FORMAT!r} up to version {HDF5_FORMAT_VERSION}")
        for key in json.loads(meta.pop("json_attributes", "[]")):
            meta[key] = json.loads(meta[key])
        snapshots: dict[float, dict[str, dict[str, np.ndarray]]] = {}
        for name in sorted(f):
            g = f[name]
            snapshots[float(g.attrs["t"])] = {
                phase: {field: g[phase][field][()] for field in g[phase]} for phase in g}
    return meta, snapshots


# ---------------------------------------------------------------------------------- VTK

_VTK_TYPES = {np.dtype("<f8"): "Float64", np.dtype("u1"): "UInt8", np.dtype("<i8"): "Int64",
              np.dtype("<i4"): "Int32"}
#: bytes of uncompressed data per zlib block (VTK's vtkZLibDataCompressor layout)
_ZLIB_BLOCK = 1 << 16


def _u64(values: list[int]) -> bytes:
    """Little-endian UInt64 header words."""
    return np.array(values, dtype="<u8").tobytes()


def _encode(arr: np.ndarray, compress: bool) -> str:
    """VTK's inline binary encoding of an array's little-endian bytes.  Uncompressed:
    base64 of a UInt64 byte count followed by the data, as one stream.  Compressed
    (zlib): base64 of the header [number of blocks, block size, size of the last block,
    compressed size of each block], then, encoded separately, the compressed blocks."""
    data = np.ascontiguousarray(arr, dtype=arr.dtype.newbyteorder("<")).tobytes()
    if not compress:
        return base64.b64encode(_u64([len(data)]) + data).decode()
    blocks = [zlib.compress(data[i:i + _ZLIB_BLOCK], 6)
              for i in range(0, len(data), _ZLIB_BLOCK)]
    last = len(data) - (len(blocks) - 1) * _ZLIB_BLOCK if blocks else 0
    header = _u64([len(blocks), _ZLIB_BLOCK, last, *(len(b) for b in blocks)])
    return base64.b64encode(header).decode() + base64.b64encode(b"".join(blocks)).decode()


def _escape(text: str) -> str:
    """Text content for XML."""
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


@dataclass(frozen=True)
class _Vtp:
    """Writes the XML elements of one ``.vtp`` file (binary, zlib-compressed or not)."""

    compress: bool

    def array(self, name: str, arr: np.ndarray, unit: str | None = None,
              components: int = 1, field: bool = False) -> str:
        """One binary ``<DataArray>`` element, with the unit as VTK's ``UNITS_LABEL``
        information key (ParaView shows it) when given; ``field``: a FieldData array,
        which states its number of tuples (a piece's arrays have one per point)."""
        arr = np.asarray(arr)
        tuples = f' NumberOfTuples="{arr.shape[0]}"' if field else ""
        head = (f'<DataArray type="{_VTK_TYPES[arr.dtype.newbyteorder("<")]}" '
                f'Name={quoteattr(name)} NumberOfComponents="{components}"{tuples} '
                'format="binary">')
        info = ("" if unit is None else '<InformationKey name="UNITS_LABEL" location='
                f'"vtkDataArray">{_escape(unit)}</InformationKey>')
        return f"{head}\n{_encode(arr, self.compress)}\n{info}</DataArray>"

    def strings(self, name: str, values: list[str]) -> str:
        """A FieldData string array (VTK's binary layout: each value followed by a 0
        byte)."""
        data = np.frombuffer(b"".join(v.encode() + b"\0" for v in values), dtype=np.uint8)
        return (f'<Array type="String" Name={quoteattr(name)} NumberOfTuples='
                f'"{len(values)}" format="binary">\n{_encode(data, self.compress)}\n</Array>')

    def field_data(self, t: float, units: list[str], info: Mapping[str, Any]) -> str:
        """FieldData of a piece: ``TimeValue`` (s), the ``units`` list ("name [unit]" per
        array), and the scalar metadata of :func:`describe` (strings, numbers)."""
        parts = [self.array("TimeValue", np.array([float(t)]), field=True),
                 self.strings("units", units)]
        for key, value in info.items():
            if isinstance(value, np.generic):
                value = value.item()
            if isinstance(value, str):
                parts.append(self.strings(key, [value]))
            elif isinstance(value, bool | int):
                parts.append(self.array(key, np.array([int(value)], dtype="<i8"),
                                        field=True))
            elif isinstance(value, float):
                parts.append(self.array(key, np.array([value]), field=True))
        return "<FieldData>\n" + "\n".join(parts) + "\n</FieldData>"

    def text(self, t: float, fields: Mapping[str, np.ndarray], dim: int,
             info: Mapping[str, Any]) -> str:
        """The whole file: one piece of vertices (one per particle), points in 3D (z = 0
        in 2D), ``velocity`` (and ``acceleration``) as 3-component vectors, every other
        field as a named scalar array with its unit."""
        n = len(fields["x"])
        zeros = np.zeros(n)

        def vector(prefix: str) -> np.ndarray:
            """(n, 3) array of the components ``prefix + x, y[, z]``, zeros past dim."""
            return np.column_stack([_stored(prefix + a, fields[prefix + a]) if i < dim
                                    else zeros for i, a in enumerate(_AXES)])

        arrays = [("velocity", vector("v"), FIELD_INFO["vx"].unit_in(dim), 3)]
        if "ax" in fields:
            arrays.append(("acceleration", vector("a"), FIELD_INFO["ax"].unit_in(dim), 3))
        skip = {p + a for p in ("", "v", "a") for a in _AXES}
        arrays += [(name, _stored(name, arr), FIELD_INFO[name].unit_in(dim), 1)
                   for name, arr in fields.items() if name not in skip]
        units = ["Points [m]", *(f"{name} [{unit}]" for name, _, unit, _ in arrays)]
        # Int32 cell arrays (half the bytes of VTK's default Int64): n < 2^31 particles
        ids = np.arange(n, dtype="<i4" if n < 2**31 - 1 else "<i8")
        compressor = ' compressor="vtkZLibDataCompressor"' if self.compress else ""
        body = [
            '<?xml version="1.0"?>',
            '<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian" '
            f'header_type="UInt64"{compressor}>',
            "<PolyData>",
            self.field_data(t, units, info),
            f'<Piece NumberOfPoints="{n}" NumberOfVerts="{n}" NumberOfLines="0" '
            'NumberOfStrips="0" NumberOfPolys="0">',
            "<PointData>",
            *(self.array(name, arr, unit, comp) for name, arr, unit, comp in arrays),
            "</PointData>",
            "<Points>", self.array("Points", vector(""), "m", 3), "</Points>",
            "<Verts>", self.array("connectivity", ids), self.array("offsets", ids + 1),
            "</Verts>",
            "</Piece>", "</PolyData>", "</VTKFile>", ""]
        return "\n".join(body)


def _pvd(entries: list[tuple[float, str]]) -> str:
    """A ParaView collection: each file with its time (``repr``: the float exactly)."""
    rows = [f'<DataSet timestep="{t!r}" group="" part="0" file={quoteattr(name)}/>'
            for t, name in entries]
    return "\n".join(['<?xml version="1.0"?>',
                      '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
                      "<Collection>", *rows, "</Collection>", "</VTKFile>", ""])


def _write_text(path: Path, text: str) -> None:
    """Write a text file atomically (temporary file, then ``os.replace``)."""
    tmp = _atomic_path(path)
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def vtk_name(phase: str, k: int, count: int) -> str:
    """File name of snapshot ``k`` (time order) of a phase among ``count`` snapshots:
    ``liquid_0003.vtp`` (4 digits, more when ``count`` needs them, so names sort)."""
    width = max(4, len(str(max(count - 1, 0))))
    return f"{phase}_{k:0{width}d}.vtp"


def _vtk_info(snapshots: Snapshots, meta: Mapping[str, Any] | None) -> dict[str, Any]:
    """The scalar metadata written to each ``.vtp`` (the scene and JSON values left out)."""
    return {k: v for k, v in describe(snapshots, meta).items()
            if isinstance(v, str | int | float | np.generic) and k != "scene"}


def _by_phase(snapshots: Snapshots) -> Iterator[tuple[str, list[tuple[int, float]]]]:
    """Each phase (first-seen order) with the (index, time) of the snapshots holding it."""
    order = sorted(snapshots.items())
    phases: dict[str, list[tuple[int, float]]] = {}
    for k, (t, ph) in enumerate(order):
        for name in ph:
            phases.setdefault(name, []).append((k, t))
    yield from phases.items()


def write_vtk(folder: Path, snapshots: Snapshots, *,
              meta: Mapping[str, Any] | None = None, compress: bool = False) -> list[Path]:
    """Write one binary ``.vtp`` file per snapshot and phase (``liquid_0000.vtp``, ... in
    time order, see :func:`vtk_name`) and one ``<phase>.pvd`` collection per phase listing
    them with their times, so ParaView opens each phase as one time series.

    Each ``.vtp`` is VTK XML PolyData (version 1.0, little endian, UInt64 headers, arrays
    base64-encoded inline; ``compress``: zlib, VTK's ``vtkZLibDataCompressor`` layout,
    about half the size): a vertex per particle (Int32 connectivity and offsets), points
    in 3D (z = 0 in 2D), point arrays ``velocity`` (3 components, z = 0 in 2D;
    ``acceleration`` likewise when the snapshot has ax, ay), every other field under its
    own name (``active`` as UInt8), each with its unit as the ``UNITS_LABEL`` information
    key; FieldData ``TimeValue`` (s), ``units`` ("name [unit]" per array) and the scalar
    metadata of :func:`describe` (sphval_version, commit, dim, h, dr, t_end, scene_name,
    ``meta``).  A phase with no particle is a valid empty piece.  Returns the ``.vtp``
    paths in time order, then the ``.pvd`` paths."""
    folder = Path(folder)
    info = _vtk_info(snapshots, meta)
    dim = int(info.get("dim", 2))
    order = sorted(snapshots.items())
    writer = _Vtp(compress)
    files: list[Path] = []
    collections: list[Path] = []
    for phase, seen in _by_phase(snapshots):
        entries = []
        for k, t in seen:
            name = vtk_name(phase, k, len(order))
            path = folder / name
            _write_text(path, writer.text(t, order[k][1][phase], dim, info))
            files.append(path)
            entries.append((float(t), name))
        pvd = folder / f"{phase}.pvd"
        _write_text(pvd, _pvd(entries))
        collections.append(pvd)
    files.sort(key=lambda p: (p.stem.rsplit("_", 1)[1], p.name))
    return files + collections


__all__ = ["FIELD_INFO", "HDF5_FORMAT", "HDF5_FORMAT_VERSION", "FieldInfo", "describe",
           "read_hdf5", "source_commit", "vtk_name", "write_hdf5", "write_vtk"]
