"""Snapshot files people can open (issue 17 items 4 and 5, :mod:`sphval.formats`).

The ``.vtp`` files are read back with the ``vtk`` package's own reader
(``vtkXMLPolyDataReader``, any VTK error or warning fails the test), the ``.pvd``
collections are parsed as XML and each file they list is opened with the reader, and every
value is compared bit for bit with the arrays that were written, or with the HDF5 file of
the same run.  The HDF5 layout is read with plain h5py (no sphval in the reading code).
Expected units are written out here, not taken from the table under test.
"""

from __future__ import annotations

import importlib.metadata
import json
import os
import re
import stat
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest

from sphval.formats import FIELD_INFO, read_hdf5, write_hdf5, write_vtk

try:
    import vtk
    from vtk.util.numpy_support import vtk_to_numpy
except ImportError:  # pragma: no cover - the test extra installs vtk
    vtk = None

needs_vtk = pytest.mark.skipif(
    vtk is None, reason="the vtk package is not importable (pip install -e '.[test]' "
    "installs it): the .vtp files cannot be read back without it")

#: units a reader must find, per field (2D masses are per metre of depth, docs/model.md §0)
UNITS = {"x": "m", "y": "m", "z": "m", "vx": "m/s", "vy": "m/s", "vz": "m/s",
         "rhohat": "kg/m^3", "theta": "1", "active": "1", "pressure": "Pa",
         "rho": "kg/m^3", "ax": "m/s^2", "ay": "m/s^2", "az": "m/s^2"}
MASS_UNIT = {2: "kg/m", 3: "kg"}
#: the point arrays of a .vtp: velocity as one vector, every other field under its name
VTP_ARRAYS = {"velocity", "mass", "rhohat", "theta", "active", "pressure", "rho"}


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Same dtype, shape and bytes."""
    a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def _phase(rng: np.random.Generator, dim: int, n: int) -> dict[str, np.ndarray]:
    """Fields of one phase as :func:`sphval.run.snapshot` has them (all float64), with
    random values that need all 17 digits (so a 9-digit text writer cannot pass)."""
    axes = "xyz"[:dim]
    out = {a: rng.random(n) for a in axes}
    out.update({f"v{a}": rng.normal(size=n) for a in axes})
    out.update(mass=rng.random(n) * 1e-3, rhohat=1000 + rng.random(n),
               theta=rng.random(n), active=rng.integers(0, 2, n).astype(float),
               pressure=rng.normal(size=n) * 1e3, rho=1000 + rng.random(n))
    return out


def _snapshots(dim: int, dust: tuple[int, ...] = (5, 0, 7)) -> dict[float, Any]:
    """Three snapshots (t = 0.1, 0.2, 1/3 s) of 11 liquid particles and the given dust
    counts (the second empty by default)."""
    rng = np.random.default_rng(17 + dim)
    times = (0.1, 0.2, 1 / 3)
    return {t: {"liquid": _phase(rng, dim, 11), "dust": _phase(rng, dim, nd)}
            for t, nd in zip(times, dust, strict=True)}


def _read_vtp(path: Path) -> dict[str, Any]:
    """A .vtp through vtkXMLPolyDataReader: points, point arrays (values, numpy dtype,
    UNITS_LABEL), field data (numbers or strings) and the vertex count; fails the test on
    any VTK error or warning."""
    events: list[str] = []
    reader = vtk.vtkXMLPolyDataReader()
    for ev in ("ErrorEvent", "WarningEvent"):
        reader.AddObserver(ev, lambda obj, name: events.append(name))
    reader.SetFileName(str(path))
    reader.Update()
    assert not events, f"{path.name}: VTK reported {events}"
    poly = reader.GetOutput()
    pd = poly.GetPointData()
    arrays = {}
    for i in range(pd.GetNumberOfArrays()):
        a = pd.GetArray(i)
        arrays[a.GetName()] = (vtk_to_numpy(a),
                               a.GetInformation().Get(vtk.vtkDataArray.UNITS_LABEL()))
    fd = poly.GetFieldData()
    field = {}
    for i in range(fd.GetNumberOfArrays()):
        a = fd.GetAbstractArray(i)
        if isinstance(a, vtk.vtkStringArray):
            field[a.GetName()] = [a.GetValue(j) for j in range(a.GetNumberOfValues())]
        else:
            field[a.GetName()] = vtk_to_numpy(a)
    pts = poly.GetPoints().GetData()
    return {"n": poly.GetNumberOfPoints(), "verts": poly.GetNumberOfVerts(),
            "points": vtk_to_numpy(pts), "arrays": arrays, "field": field,
            "points_unit": pts.GetInformation().Get(vtk.vtkDataArray.UNITS_LABEL())}


def _pvd(path: Path) -> list[tuple[float, str]]:
    """(timestep, file) of every DataSet of a .pvd collection."""
    root = ET.parse(path).getroot()
    assert root.get("type") == "Collection"
    return [(float(d.get("timestep")), d.get("file")) for d in root.iter("DataSet")]


def _check_piece(got: dict[str, Any], t: float, fields: dict[str, np.ndarray],
                 dim: int) -> None:
    """Every value of one written phase is in the file, bit for bit, with its unit."""
    n = len(fields["x"])
    zeros = np.zeros(n)
    assert got["n"] == n and got["verts"] == n
    want_pts = np.column_stack([fields[a] if a in fields else zeros for a in "xyz"])
    assert _same_bits(got["points"].reshape(-1, 3), want_pts)
    assert got["points_unit"] == "m"
    has_acc = "ax" in fields  # a run's snapshots carry the acceleration (sphval.run)
    assert set(got["arrays"]) == VTP_ARRAYS | ({"acceleration"} if has_acc else set())
    vel, unit = got["arrays"]["velocity"]
    want_vel = np.column_stack([fields.get(f"v{a}", zeros) for a in "xyz"])
    assert unit == "m/s" and _same_bits(vel.reshape(-1, 3), want_vel)
    if has_acc:
        acc, unit = got["arrays"]["acceleration"]
        want_acc = np.column_stack([fields.get(f"a{a}", zeros) for a in "xyz"])
        assert unit == "m/s^2" and _same_bits(acc.reshape(-1, 3), want_acc)
    if dim == 2:
        assert not vel.reshape(-1, 3)[:, 2].any()
    for name in VTP_ARRAYS - {"velocity", "active"}:
        values, unit = got["arrays"][name]
        assert _same_bits(values, fields[name]), name
        assert unit == (MASS_UNIT[dim] if name == "mass" else UNITS[name]), name
    active, unit = got["arrays"]["active"]
    assert np.issubdtype(active.dtype, np.integer) and unit == "1"
    assert np.array_equal(active, fields["active"])
    assert got["field"]["TimeValue"].tolist() == [t]
    units = got["field"]["units"]
    assert "velocity [m/s]" in units and "pressure [Pa]" in units
    assert f"mass [{MASS_UNIT[dim]}]" in units


@needs_vtk
@pytest.mark.parametrize("compress", [False, True], ids=["base64", "zlib"])
@pytest.mark.parametrize("dim", [2, 3])
def test_vtp_files_hold_every_value_bitwise(dim: int, compress: bool, tmp_path: Path) -> None:
    snaps = _snapshots(dim)
    files = write_vtk(tmp_path, snaps, compress=compress)
    vtps = [p for p in files if p.suffix == ".vtp"]
    assert sorted(p.name for p in vtps) == sorted(
        f"{ph}_{k:04d}.vtp" for k in range(3) for ph in ("liquid", "dust"))
    for k, (t, phases) in enumerate(sorted(snaps.items())):
        for phase, fields in phases.items():
            got = _read_vtp(tmp_path / f"{phase}_{k:04d}.vtp")
            _check_piece(got, t, fields, dim)
            assert got["field"]["dim"].tolist() == [dim]


@needs_vtk
def test_pvd_lists_every_file_with_its_time(tmp_path: Path) -> None:
    snaps = _snapshots(2)
    files = write_vtk(tmp_path, snaps)
    assert {p.name for p in files if p.suffix == ".pvd"} == {"liquid.pvd", "dust.pvd"}
    times = sorted(snaps)
    for phase in ("liquid", "dust"):
        entries = _pvd(tmp_path / f"{phase}.pvd")
        # the times exactly as written (1/3 needs all 17 digits) and in order
        assert [t for t, _ in entries] == times
        assert [f for _, f in entries] == [f"{phase}_{k:04d}.vtp" for k in range(3)]
        for t, name in entries:
            got = _read_vtp(tmp_path / name)
            assert got["field"]["TimeValue"].tolist() == [t]
            assert got["n"] == len(snaps[t][phase]["x"])


@needs_vtk
@pytest.mark.parametrize("compress", [False, True], ids=["base64", "zlib"])
def test_empty_dust_phase_is_a_valid_empty_piece(compress: bool, tmp_path: Path) -> None:
    snaps = _snapshots(3, dust=(0, 0, 0))
    write_vtk(tmp_path, snaps, compress=compress)
    got = _read_vtp(tmp_path / "dust_0001.vtp")
    assert got["n"] == 0 and got["verts"] == 0
    assert set(got["arrays"]) == VTP_ARRAYS
    assert all(v.shape[0] == 0 for v, _ in got["arrays"].values())
    assert got["field"]["TimeValue"].tolist() == [0.2]


@pytest.fixture(scope="module")
def dam_break(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Any]:
    """A real short dam break (2D, 3200 liquid particles, no dust; ~4 s): snapshots at
    0.01 and 0.02 s written by both writers into one folder, and compressed .vtp files
    (several zlib blocks per array) into its subfolder ``zlib``."""
    from sphval import api

    scene = api.prepare("dam-break", {"t_end": 0.02, "outputs.snapshots": [0.01, 0.02]})
    result = api.run(scene, threads=1)
    out = tmp_path_factory.mktemp("dam-break")
    meta = {"scene": result.scene, "status": result.summary["status"]}
    write_hdf5(out / "snapshots.h5", result.snapshots, meta=meta)
    write_vtk(out, result.snapshots, meta=meta)
    (out / "zlib").mkdir()
    write_vtk(out / "zlib", result.snapshots, meta=meta, compress=True)
    return out, result


def _plain_h5(path: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """The file attributes and ``{group: (attrs, {phase: (attrs, {field: (array, attrs)})})}``
    with nothing but h5py, as a user without sphval reads the file."""
    with h5py.File(path, "r") as f:
        attrs = dict(f.attrs)
        groups = {}
        for name, g in f.items():
            groups[name] = (dict(g.attrs), {
                ph: (dict(gp.attrs), {k: (ds[()], dict(ds.attrs)) for k, ds in gp.items()})
                for ph, gp in g.items()})
    return attrs, groups


@needs_vtk
@pytest.mark.parametrize("sub", ["", "zlib"], ids=["base64", "zlib"])
def test_real_run_vtp_files_match_its_hdf5_bitwise(sub: str,
                                                   dam_break: tuple[Path, Any]) -> None:
    out, result = dam_break
    _, groups = _plain_h5(out / "snapshots.h5")
    assert sorted(groups) == ["snapshot_0000", "snapshot_0001"]
    for phase in ("liquid", "dust"):
        entries = _pvd(out / sub / f"{phase}.pvd")
        assert [t for t, _ in entries] == [0.01, 0.02]
        for (t, name), gname in zip(entries, sorted(groups), strict=True):
            gattrs, phases = groups[gname]
            assert gattrs["t"] == t
            fields = {k: v for k, (v, _) in phases[phase][1].items()}
            assert fields["active"].dtype == np.uint8
            got = _read_vtp(out / sub / name)
            _check_piece(got, t, fields, 2)
            assert got["n"] == (3200 if phase == "liquid" else 0)
            # and the HDF5 holds what the run computed
            for k, v in result.snapshots[t][phase].items():
                assert np.array_equal(fields[k], v) and (k == "active" or _same_bits(
                    fields[k], v)), k
            assert got["field"]["scene_name"] == ["dam-break"]
            assert got["field"]["status"] == ["ok"]


def test_hdf5_layout_is_self_describing_with_plain_h5py(dam_break: tuple[Path, Any]) -> None:
    out, result = dam_break
    attrs, groups = _plain_h5(out / "snapshots.h5")
    assert attrs["format"] == "sphval-snapshots" and attrs["format_version"] == 1
    assert attrs["sphval_version"] == importlib.metadata.version("sphval")
    assert re.fullmatch(r"[0-9a-f]{40}(-dirty)?|unknown", attrs["commit"])
    # dam-break.toml: dr = a/40 = 0.0014288 m, h/dr = 2; the run's --set t_end = 0.02
    assert attrs["dim"] == 2 and attrs["dr"] == 0.0014288 and attrs["h"] == 2 * 0.0014288
    assert attrs["t_end"] == 0.02 and attrs["status"] == "ok"
    scene = json.loads(attrs["scene"])
    assert scene["scene"]["name"] == "dam-break" and scene["numerics"]["dr"] == 0.0014288
    assert not [k for k in scene if k.startswith("_")]
    assert "scene" in json.loads(attrs["json_attributes"])
    for gname, t in zip(sorted(groups), (0.01, 0.02), strict=True):
        gattrs, phases = groups[gname]
        assert gattrs["t"] == t and gattrs["t_units"] == "s"
        assert set(phases) == {"liquid", "dust"}
        for phase, (pattrs, fields) in phases.items():
            n = 3200 if phase == "liquid" else 0
            assert pattrs["count"] == n and isinstance(pattrs["count"], np.integer)
            assert set(fields) == set(result.snapshots[t][phase])
            for name, (values, a) in fields.items():
                assert values.shape == (n,)
                assert a["units"] == (MASS_UNIT[2] if name == "mass" else UNITS[name]), name
                assert isinstance(a["description"], str) and len(a["description"]) > 10
                assert values.dtype == (np.uint8 if name == "active" else np.float64)


def test_read_hdf5_gives_back_what_was_written(tmp_path: Path) -> None:
    snaps = _snapshots(3)
    meta = {"case_note": "synthetic", "samples": [1, 2], "threads": 2}
    for compression in (False, True):
        path = tmp_path / f"s{int(compression)}.h5"
        write_hdf5(path, snaps, meta=meta, compression=compression)
        got_meta, got = read_hdf5(path)
        assert got_meta["dim"] == 3 and got_meta["case_note"] == "synthetic"
        assert got_meta["samples"] == [1, 2] and got_meta["threads"] == 2
        assert sorted(got) == sorted(snaps)
        for t, phases in snaps.items():
            assert set(got[t]) == set(phases)
            for phase, fields in phases.items():
                assert set(got[t][phase]) == set(fields)
                for name, arr in fields.items():
                    back = got[t][phase][name]
                    if name == "active":
                        assert back.dtype == np.uint8 and np.array_equal(back, arr)
                    else:
                        assert _same_bits(back, arr), name
        with h5py.File(path) as f:
            ds = f["snapshot_0002/liquid/pressure"]
            assert ds.compression == ("gzip" if compression else None)


def test_hdf5_write_is_atomic(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A write that fails half-way leaves the earlier file as it was and no temporary."""
    path = tmp_path / "snapshots.h5"
    write_hdf5(path, _snapshots(2))
    before = path.read_bytes()
    calls = {"n": 0}
    real = h5py.Group.create_dataset

    def failing(self: h5py.Group, *args: Any, **kwargs: Any) -> Any:
        calls["n"] += 1
        if calls["n"] == 25:
            raise OSError("disk full (simulated)")
        return real(self, *args, **kwargs)

    monkeypatch.setattr(h5py.Group, "create_dataset", failing)
    with pytest.raises(OSError, match="simulated"):
        write_hdf5(path, _snapshots(3))
    assert calls["n"] == 25
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["snapshots.h5"]


def _bad(change: str) -> dict[float, Any]:
    snaps = _snapshots(2)
    liquid = snaps[0.2]["liquid"]
    if change == "unknown":
        liquid["temperature"] = liquid["x"].copy()
    elif change == "flag":
        liquid["active"][3] = 0.5
    elif change == "missing":
        del liquid["vy"]
    elif change == "length":
        liquid["rho"] = liquid["rho"][:-1]
    elif change == "vz-in-2d":
        liquid["vz"] = liquid["vx"].copy()
    return snaps


@pytest.mark.parametrize(("change", "words"), [
    ("unknown", ("temperature", "allowed", "pressure")),
    ("flag", ("'active'", "allowed values 0 and 1")),
    ("missing", ("2D snapshot needs fields vx, vy", "missing vy")),
    ("length", ("1-D array of one length", "rho (10,)")),
    ("vz-in-2d", ("may not have vz",)),
])
def test_bad_snapshot_gets_one_clear_line_and_nothing_written(
        change: str, words: tuple[str, ...], tmp_path: Path) -> None:
    for write in (lambda: write_hdf5(tmp_path / "s.h5", _bad(change)),
                  lambda: write_vtk(tmp_path, _bad(change))):
        with pytest.raises(ValueError) as err:
            write()
        msg = str(err.value)
        assert "\n" not in msg and "t = 0.2 s, phase 'liquid'" in msg
        assert all(w in msg for w in words), msg
        assert not list(tmp_path.iterdir())


def test_meta_cannot_overwrite_the_format_attributes(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="meta may not set format"):
        write_hdf5(tmp_path / "s.h5", _snapshots(2), meta={"format": "mine"})
    with pytest.raises(ValueError, match="dim = 3 but the snapshots are 2D"):
        write_hdf5(tmp_path / "s.h5", _snapshots(2), meta={"dim": 3})
    assert not list(tmp_path.iterdir())


def test_guard_field_table_covers_every_core_field() -> None:
    """Guard: the writers refuse a field without an entry, so every field the core can
    return has a unit and a description."""
    from sphval.core import FIELDS

    assert set(FIELDS) == set(FIELD_INFO)
    assert all(info.unit and info.description for info in FIELD_INFO.values())


def test_guard_readme_field_table_matches_the_writers() -> None:
    """Guard: the README's table of snapshot fields states the unit the writers record."""
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    rows = dict(re.findall(r"^\| `(\w+)` \| ([^|]+?) \|", readme, flags=re.M))
    for name in ("x", "y", "z", "vx", "vy", "vz", "mass", "rhohat", "theta", "active",
                 "pressure", "rho"):
        info = FIELD_INFO[name]
        want = info.unit if info.unit_2d is None else f"{info.unit} (2D: {info.unit_2d})"
        assert rows.get(name) == want, name


def test_files_get_the_permissions_of_a_plain_open(tmp_path: Path) -> None:
    """The atomic writers go through mkstemp (mode 0600); the final files get what
    open(path, "w") gives under the umask, like the other files of a run folder."""
    umask = os.umask(0)
    os.umask(umask)
    snaps = _snapshots(2)
    write_hdf5(tmp_path / "s.h5", snaps)
    files = [tmp_path / "s.h5", *write_vtk(tmp_path, snaps)]
    for p in files:
        assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~umask, p.name
