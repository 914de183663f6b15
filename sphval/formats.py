"""Snapshot file formats: HDF5 (one dataset per field and phase) and VTK PolyData for
ParaView.  The writers take the snapshots of a run (time -> phase -> field -> array)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

Snapshots = Mapping[float, Mapping[str, Mapping[str, np.ndarray]]]


def write_hdf5(path: Path, snapshots: Snapshots) -> None:
    """One group ``/snapshot_<k>`` per snapshot (k = 0000, 0001, ... in time order) with the
    time as its attribute ``t``, a subgroup per phase and a dataset per field:
    ``/snapshot_0000/liquid/x``."""
    import h5py

    with h5py.File(path, "w") as f:
        for k, (t, phases) in enumerate(sorted(snapshots.items())):
            g = f.create_group(f"snapshot_{k:04d}")
            g.attrs["t"] = t
            for phase, fields in phases.items():
                gp = g.create_group(phase)
                for name, arr in fields.items():
                    gp.create_dataset(name, data=np.asarray(arr))


def write_vtp(folder: Path, snapshots: Snapshots) -> list[Path]:
    """One ASCII ``.vtp`` file per snapshot and phase (points + point data)."""
    out = []
    for k, (t, phases) in enumerate(sorted(snapshots.items())):
        for phase, fields in phases.items():
            n = len(fields["x"])
            z = fields.get("z", np.zeros(n))
            pts = np.column_stack([fields["x"], fields["y"], z])
            lines = ['<?xml version="1.0"?>',
                     '<VTKFile type="PolyData" version="0.1" byte_order="LittleEndian">',
                     "<PolyData>",
                     f'<Piece NumberOfPoints="{n}" NumberOfVerts="{n}">',
                     "<Points>",
                     '<DataArray type="Float64" NumberOfComponents="3" format="ascii">',
                     " ".join(f"{v:.9g}" for v in pts.ravel()), "</DataArray>", "</Points>",
                     "<Verts>",
                     '<DataArray type="Int64" Name="connectivity" format="ascii">',
                     " ".join(str(i) for i in range(n)), "</DataArray>",
                     '<DataArray type="Int64" Name="offsets" format="ascii">',
                     " ".join(str(i + 1) for i in range(n)), "</DataArray>", "</Verts>",
                     "<PointData>"]
            for name, arr in fields.items():
                if name in ("x", "y", "z"):
                    continue
                lines += [f'<DataArray type="Float64" Name="{name}" format="ascii">',
                          " ".join(f"{v:.9g}" for v in np.asarray(arr)), "</DataArray>"]
            lines += ["</PointData>", "</Piece>", "</PolyData>", "</VTKFile>"]
            p = folder / f"{phase}_{k:04d}_t{t:.4f}.vtp"
            p.write_text("\n".join(lines))
            out.append(p)
    return out
