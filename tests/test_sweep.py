"""Sweeps: Cartesian grids, failures recorded, local processes and a real Dask cluster."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from sphval.model import SceneError
from sphval.studies.sweep import default_runs, grid_runs, parse_grid, run_id, run_sweep

TINY = {"rows": 20, "t_end": 0.3, "output_interval": 0.01}


def test_grid_is_the_cartesian_product():
    specs = grid_runs("sedimentation", parse_grid(["variant=constant-mass,closed-box",
                                                   "sound_speed=16,32,64"]))
    assert len(specs) == 6
    assert {s["params"]["sound_speed"] for s in specs} == {16, 32, 64}
    assert len({run_id(s) for s in specs}) == 6
    with pytest.raises(SceneError, match="key=v1,v2"):
        parse_grid(["variant"])


def test_default_sweep_is_the_reference_matrix():
    specs = default_runs()
    sed = [s["params"] for s in specs if s["case"] == "sedimentation"]
    assert {p["variant"] for p in sed if p["sound_speed"] == 32.0 and p["rows"] == 100} == {
        "constant-mass", "variable-mass", "closed-box", "theta-summation"}
    assert {p["sound_speed"] for p in sed if p["variant"] == "constant-mass"} == {
        16.0, 32.0, 64.0, 128.0}
    assert [p for p in sed if p.get("cfl") == 0.125] == [
        {"variant": "constant-mass", "sound_speed": 128.0, "rows": 100, "cfl": 0.125}]
    assert {p["rows"] for p in sed} == {50, 100, 200}
    assert {p["rows"] for p in [s["params"] for s in default_runs(full=True)]
            if "rows" in p} == {50, 100, 200, 400}
    assert {s["case"] for s in specs} == {"sedimentation", "hydrostatic", "dam-break",
                                          "curtain", "hydrostatic-3d", "dam-break-3d"}
    # a/40, a/80 and a/20 (beside dam-break-3d)
    assert len([s for s in specs if s["case"] == "dam-break"]) == 3
    # issue 18: the four variants in 3D at the matrix's rows, 2 s (5 s with full)
    sed3 = [p for p in sed if p.get("dim") == 3]
    assert {p["variant"] for p in sed3} == {"constant-mass", "variable-mass", "closed-box",
                                            "theta-summation"}
    assert {(p["rows"], p["t_end"]) for p in sed3} == {(100, 2.0)}
    assert all("t_end" not in p for s in default_runs(full=True) if s["case"] == "sedimentation"
               for p in [s["params"]] if p.get("dim") == 3)
    cur = [s["params"] for s in specs if s["case"] == "curtain"]
    assert {p["theta_d"] for p in cur if "density_diffusion" not in p
            and "dim" not in p and "l_over_h" not in p} == {0.0176, 0.00176}
    # issue 18: the 3D sheet at the measured flux (θ_D from mass_flux), first; the 2D
    # curtains at its resolution L/h = 32 beside it, at the fluxes per metre of the L/h = 64
    # runs (0.148 and 1.48 kg/(m s)); the L/h = 64 sheet with full
    assert cur[0] == {"dim": 3}
    assert [p for p in cur if p.get("l_over_h") == 32 and "density_diffusion" not in p] == [
        {"theta_d": 0.0088, "l_over_h": 32, "n_row": 26},
        {"theta_d": 0.00088, "l_over_h": 32, "n_row": 26}]
    assert [p for s in default_runs(full=True) for p in [s["params"]]
            if s["case"] == "curtain" and p.get("dim") == 3] == [
        {"dim": 3}, {"dim": 3, "l_over_h": 64, "n_row": 52}]
    # the paper's model without delta-SPH: half resolution, the default one with full
    plain = [p for p in cur if p.get("density_diffusion") is False]
    assert [p.get("l_over_h") for p in plain] == [32]
    assert [p.get("l_over_h", 64) for p in [s["params"] for s in default_runs(full=True)
                                            if s["case"] == "curtain"]
            if p.get("density_diffusion") is False] == [64]
    assert specs[0]["case"] == "curtain"  # longest first


def _specs():
    return [{"case": "sedimentation", "params": {**TINY, "variant": "constant-mass"}},
            {"case": "sedimentation", "params": {**TINY, "variant": "closed-box"}},
            {"case": "sedimentation", "params": {**TINY, "theta_d": 0.9}}]  # bad input


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    return out, run_sweep(_specs(), out, workers=2, progress=False)


def test_failed_run_is_recorded_and_the_sweep_goes_on(local_sweep):
    out, df = local_sweep
    assert list(df["status"]) == ["ok", "ok", "failed"]
    assert "theta_d" in df["reason"].iloc[2]
    saved = pd.read_csv(out / "results.csv")
    assert len(saved) == 3
    for rid in df["id"].iloc[:2]:
        assert (out / "runs" / rid / "timeseries.csv").exists()
        assert (out / "runs" / rid / "summary.json").exists()
    assert {"wall_time_s", "particle_steps_per_s", "rel_error", "oscillation_amplitude",
            "variant", "rows"} <= set(df.columns)
    units = json.loads((out / "results.units.json").read_text())
    assert list(units) == list(saved.columns)
    assert units["wall_time_s"]["unit"] == "s" and units["v_ref"]["unit"] == "m/s"
    assert units["rel_error"]["unit"] == "1"


def test_dask_cluster_gives_the_same_results(local_sweep, tmp_path):
    """Against a real dask.distributed LocalCluster (scheduler + 2 worker processes): the
    same runs, bitwise the same metrics (the core is deterministic)."""
    distributed = pytest.importorskip("distributed")
    _, local = local_sweep
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        df = run_sweep(_specs(), tmp_path, scheduler=cluster.scheduler_address,
                       progress=False)
    assert list(df["status"]) == ["ok", "ok", "failed"]
    for col in ("v_dust_mean", "rel_error", "oscillation_amplitude", "steps"):
        assert df[col].iloc[:2].tolist() == local[col].iloc[:2].tolist()


def test_cli_sweep_with_grid(tmp_path, capsys):
    from sphval.cli import main

    code = main(["sweep", "sedimentation", "--grid", "variant=constant-mass",
                 "--grid", "rows=20", "--grid", "t_end=0.2", "--out", str(tmp_path),
                 "--workers", "1"])
    assert code == 0
    assert "1 runs, 0 not ok" in capsys.readouterr().out
