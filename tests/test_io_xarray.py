"""Branches, curves, sweeps and scans as xarray Datasets and NetCDF files (issue 14, item 4).

The reference is the floodjax object itself: a conversion must carry every number exactly
(float64 to float64), name its dimensions and coordinates, and give units where floodjax
knows them; a NetCDF round trip must return the same numbers bit for bit. Skipped where
xarray is not installed (an optional dependency)."""

import sys

import diffrax
import numpy as np
import pytest

import floodjax as fj
from floodjax.continuation import BifurcationKind, ContinuationOptions, continue_branch, continue_curve, map_system
from floodjax.io.xarray import to_netcdf, to_xarray
from floodjax.scan import StroboscopicSpread, parameter_scan
from floodjax.sweep import SweepDirection, SweepOptions, brute_force_sweep

try:
    import xarray as xr
except ImportError:  # pragma: no cover - the optional dependency is absent
    xr = None
needs_xarray = pytest.mark.skipif(xr is None, reason="xarray (optional) is not installed")


def test_without_xarray_a_clear_import_error(monkeypatch):
    """Without xarray the conversion raises ImportError saying how to install it (xarray is
    imported only when a conversion is asked for)."""
    monkeypatch.setitem(sys.modules, "xarray", None)
    with pytest.raises(ImportError, match="pip install xarray"):
        to_xarray(object())


def _engine():
    for engine, modules in (("h5netcdf", ("h5netcdf", "h5py")), ("netcdf4", ("netCDF4",))):
        try:
            for m in modules:
                __import__(m)
        except ImportError:
            continue
        return engine
    pytest.skip("no NetCDF-4 engine installed (h5netcdf + h5py, or netCDF4)")


@pytest.fixture(scope="module")
def henon():
    """The Hénon fixed-point branch in a at b = 0.3 and its fold curve in (a, b): cheap maps
    whose fold sits at a = −(1 − b)²/4 exactly."""
    system = map_system(fj.Henon())
    p = fj.Henon().default_params().replace(a=0.0, b=0.3)
    br = continue_branch(system, p, np.array([1 / 0.7, 0.3 / 0.7]), "a", bounds={"a": (-0.5, 1.0)},
                         second_parameter="b", options=ContinuationOptions(max_points=200))
    G = br.special(BifurcationKind.FOLD)[0]
    return br, continue_curve(br, G, "b", bounds={"a": (-3.0, 4.0), "b": (-0.5, 0.8)})


@needs_xarray
def test_branch_dataset_and_netcdf_round_trip(henon, tmp_path):
    """Every array of the branch is in the Dataset unchanged, along `point`; the special
    points along `special` (the fold at a = −0.1225 = −(0.7)²/4 among them, to 1e-8 as the
    continuation locates it); written to NetCDF and read back bit for bit."""
    br, _ = henon
    ds = to_xarray(br)
    assert ds.sizes["point"] == len(br.values)
    np.testing.assert_array_equal(ds["a"].values, br.values)
    np.testing.assert_array_equal(ds["x"].values, br.states[:, 0])
    np.testing.assert_array_equal(ds["multiplier_real"].values + 1j * ds["multiplier_imag"].values, br.multipliers)
    kinds = list(ds["special_kind"].values)
    assert "fold" in kinds
    assert ds["special_a"].values[kinds.index("fold")] == pytest.approx(-(0.7**2) / 4, abs=1e-8)
    assert ds.attrs["floodjax_kind"] == "branch" and ds.attrs["floodjax_param_b"] == 0.3
    path = to_netcdf(br, tmp_path / "branch.nc", engine=_engine())
    back = xr.load_dataset(path, engine=_engine())
    np.testing.assert_array_equal(back["a"].values, br.values)
    np.testing.assert_array_equal(back["residual"].values, br.residuals)


@needs_xarray
def test_curve_dataset(henon):
    """The fold curve's two parameters as variables along `point`, equal to the curve's
    values; its kind and label as attributes."""
    _, G = henon
    ds = to_xarray(G)
    np.testing.assert_array_equal(ds["a"].values, G.values[:, 0])
    np.testing.assert_array_equal(ds["b"].values, G.values[:, 1])
    assert np.max(np.abs(ds["a"].values + (1 - ds["b"].values) ** 2 / 4)) < 1e-9  # the closed form
    assert ds.attrs["floodjax_kind"] == "bifurcation_curve" and ds.attrs["floodjax_label"] == G.label


@needs_xarray
def test_sweep_and_scan_datasets_with_units(tmp_path):
    """A flooded-ship sweep: dimensions (sweep, A1, sample), angles in rad with units, A1 with
    the parameter's units from its ParamInfo, the status with CF flag names; a grid scan on
    its (A1, Ω) axes with the same values as the ScanResult."""
    cheap = SweepOptions(n_transient=5, n_samples=3, steps_per_period=12, solver=diffrax.Tsit5(),
                         directions=(SweepDirection.UP,))
    sw = brute_force_sweep(fj.FloodedShip(), fj.default_params(), "A1", np.array([0.0, 0.1]), options=cheap)
    ds = to_xarray(sw)
    assert ds["phi"].dims == ("sweep", "A1", "sample") and ds["phi"].attrs["units"] == "rad"
    assert ds["phi_dot"].attrs["units"] == "rad/s" and ds["A1"].attrs["units"] == "1/s²"
    np.testing.assert_array_equal(ds["phi"].values, np.asarray(sw.samples)[..., 0])
    assert "success" in ds["status"].attrs["flag_meanings"]
    spread = StroboscopicSpread(n_transient=5, n_samples=3, steps_per_period=12, solver=diffrax.Tsit5())
    sc = parameter_scan(fj.FloodedShip(), x=("Omega", np.array([3.0, 3.5])), y=("A1", np.array([0.05, 0.1])),
                        quantity=spread, progress=False)
    dss = to_xarray(sc)
    assert dss["status"].dims == ("A1", "Omega")
    for name, arr in sc.values.items():
        np.testing.assert_array_equal(dss[name].values, np.asarray(arr))
    to_netcdf(sc, tmp_path / "scan.nc", engine=_engine())


@needs_xarray
def test_bad_object():
    """Anything else is a TypeError naming what was expected."""
    with pytest.raises(TypeError, match="ScanResult, SweepResult, Branch or BifurcationCurve"):
        to_xarray({"a": 1})
