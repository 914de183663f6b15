"""CI regression of settling curves (reference_data/regression, see sphval/regress.py).

Each reference run is recomputed and compared by pytest-regressions with the tolerances
written in reference_data/regression/metadata.json (set from measured spreads).  A drift
beyond tolerance fails with the curve, the time and the size of the change, and saves a
plot of reference against new in reports/regression/.
"""

from __future__ import annotations

import pandas as pd
import pytest

from sphval import regress

META = regress.load_metadata()


@pytest.mark.parametrize("name", list(regress.RUNS))
def test_settling_curve_unchanged(name, dataframe_regression, num_regression):
    curve, metrics = regress.reference_run(name)
    atol = META["measured"][name]["atol"]
    path = regress.REFERENCE_DIR / f"{name}.csv"
    tolerances = {c: {"atol": atol[c], "rtol": 0.0} for c in regress.CURVE_COLUMNS}
    tolerances["t"] = {"atol": 0.0, "rtol": 0.0}
    try:
        dataframe_regression.check(curve, fullpath=path, tolerances=tolerances)
    except AssertionError as exc:
        if not path.exists():
            raise
        raise AssertionError(_explain(name, curve, pd.read_csv(path, index_col=0), atol)
                             + "\n" + str(exc)) from None
    # metrics follow from the curve; their tolerance is the curve's v_dust tolerance
    # relative to |v_ref| plus a 1e-6 relative margin for the window average
    scale = abs(metrics["v_dust_mean"] / (1 + metrics["rel_error"])) or 1.0
    mt = atol["v_dust"] / scale + 1e-6
    num_regression.check(metrics, fullpath=regress.REFERENCE_DIR / f"{name}_metrics.csv",
                         default_tolerance={"atol": mt, "rtol": 1e-6})


def _explain(name: str, new: pd.DataFrame, ref: pd.DataFrame, atol: dict) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    worst = []
    for c in regress.CURVE_COLUMNS:
        d = (new[c] - ref[c]).abs()
        k = int(d.to_numpy().argmax())
        worst.append((d.iloc[k] / atol[c] if atol[c] else float("inf"), c, float(ref.t.iloc[k]),
                      float(d.iloc[k])))
    ratio, col, t, size = max(worst)
    out = regress.ROOT / "reports" / "regression"
    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(ref.t, ref[col], "k-", lw=1, label="reference")
    ax.plot(new.t, new[col], "r--", lw=1, label="new")
    ax.set_xlabel("t (s)")
    ax.set_ylabel(col)
    ax.set_title(f"{name}: {col}")
    ax.legend()
    fig.savefig(out / f"{name}_{col}.png", dpi=100)
    plt.close(fig)
    return (f"settling curve {name!r} moved: {col} changed by {size:.3g} at t = {t:.3f} s "
            f"({ratio:.3g} x its tolerance {atol[col]:.3g}); plot: "
            f"{out / f'{name}_{col}.png'}")
