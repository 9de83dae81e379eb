"""Scans, sweeps, branches and bifurcation curves as ``xarray.Dataset`` (optional), and
NetCDF files of them.

xarray is an optional dependency: it is imported when one of these functions is called,
and its absence raises ``ImportError`` saying how to install it. floodjax's own files
(``.npz`` + JSON, :mod:`floodjax.io`) stay the dependency-free default; these datasets are
for the tools of the climate and ocean community (xarray, NetCDF viewers, CF-aware
plotting).

Every dataset has named dimensions with coordinates, ``units`` and ``long_name``
attributes on its variables where floodjax knows them (the flooded ship's and box ship's
parameters from their ``ParamInfo``; angles in rad, rates in rad/s), the status codes with
their names (``flag_values`` / ``flag_meanings``, the CF convention), and the base
parameters and provenance as global attributes (``floodjax_*``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional, Union

import numpy as np

#: state names that are angles [rad] in floodjax's ship models (their rates are rad/s)
_ANGLES = ("phi", "theta", "chi")


def _xr():
    try:
        import xarray
    except ImportError as e:
        raise ImportError("this conversion needs xarray (an optional dependency of floodjax): "
                          "pip install xarray (and h5netcdf or netCDF4 to write NetCDF-4 files)") from e
    return xarray


def _param_info(name: str):
    from ..models.box_ship import BoxShipParams
    from ..models.flooded_ship import FloodedShipParams

    for cls in (FloodedShipParams, BoxShipParams):
        if name in cls.info:
            return cls.info[name]
    return None


def _param_attrs(name: str) -> dict:
    i = _param_info(name)
    return {} if i is None else {"units": i.units, "long_name": i.description, "floodjax_source": i.source}


def _state_attrs(name: str) -> dict:
    base = name[:-4] if name.endswith("_dot") else name
    if base in _ANGLES:
        return {"units": "rad/s" if name.endswith("_dot") else "rad"}
    return {}


def _status_attrs() -> dict:
    from ..status import Status

    return {"flag_values": np.array([s.value for s in Status], dtype=np.int32),
            "flag_meanings": " ".join(s.name.lower() for s in Status), "long_name": "floodjax Status code"}


def _globals(kind: str, base_params: Optional[dict], extra: dict) -> dict:
    from .. import __version__

    attrs = {"floodjax_kind": kind, "floodjax_version": __version__,
             "source": "floodjax (Murashige, Yamada & Aihara 2000 flooded-ship dynamics)"}
    for k, v in (base_params or {}).items():
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            attrs[f"floodjax_param_{k}"] = float(v)
    for k, v in extra.items():
        if v is not None:
            attrs[f"floodjax_{k}"] = v if isinstance(v, (int, float, str)) else str(v)
    return attrs


def _states(xr, data: dict, arr, dims, names):
    arr = np.asarray(arr)
    for i, n in enumerate(names):
        data[n] = xr.Variable(dims, arr[..., i], _state_attrs(n))


def _multipliers(xr, data: dict, mult, dim):
    m = np.asarray(mult)
    data["multiplier_real"] = xr.Variable((dim, "multiplier"), m.real, {"long_name": "Floquet multiplier (real part)"})
    data["multiplier_imag"] = xr.Variable((dim, "multiplier"), m.imag, {"long_name": "Floquet multiplier (imag part)"})


def branch_to_xarray(branch):
    """A :class:`~floodjax.continuation.Branch` as a Dataset along ``point`` (the
    arclength order): the continued parameter, one variable per state, the Floquet
    multipliers (real, imaginary), residuals, stability; special points as a second
    dimension ``special`` (kind, parameter value, index)."""
    xr = _xr()
    d = {"arclength": xr.Variable(("point",), np.asarray(branch.arclength), {"long_name": "pseudo-arclength"}),
         branch.parameter: xr.Variable(("point",), np.asarray(branch.values), _param_attrs(branch.parameter)),
         "residual": xr.Variable(("point",), np.asarray(branch.residuals), {"long_name": "max |T^N(u) - u|"}),
         "stable": xr.Variable(("point",), np.asarray(branch.stable).astype(np.int8),
                               {"long_name": "1: stable, 0: unstable"})}
    _states(xr, d, branch.states, ("point",), branch.state_names)
    _multipliers(xr, d, branch.multipliers, "point")
    sps = list(branch.special_points)
    d["special_kind"] = xr.Variable(("special",), np.array([s.kind.value for s in sps], dtype=str))
    d["special_index"] = xr.Variable(("special",), np.array([s.index for s in sps], dtype=np.int64))
    d[f"special_{branch.parameter}"] = xr.Variable(("special",), np.array([s.parameters[branch.parameter] for s in sps],
                                                                          dtype=float), _param_attrs(branch.parameter))
    ds = xr.Dataset(d, coords={"point": np.arange(len(branch.values))})
    ds.attrs = _globals("branch", branch.base_params, {"parameter": branch.parameter, "period": int(branch.period),
                                                       "solution_period": int(branch.solution_period),
                                                       "status": branch.status.name, "description": branch.description})
    return ds


def curve_to_xarray(curve):
    """A :class:`~floodjax.continuation.BifurcationCurve` as a Dataset along ``point``:
    both parameters, the states, multipliers, residuals, the critical angle and the
    normal-form coefficient; codimension-two points along ``special``."""
    xr = _xr()
    p1, p2 = curve.parameters
    v = np.asarray(curve.values)
    d = {p1: xr.Variable(("point",), v[:, 0], _param_attrs(p1)), p2: xr.Variable(("point",), v[:, 1], _param_attrs(p2)),
         "arclength": xr.Variable(("point",), np.asarray(curve.arclength)),
         "residual": xr.Variable(("point",), np.asarray(curve.residuals)),
         "angle": xr.Variable(("point",), np.asarray(curve.angles_deg), {"units": "degree",
                                                                          "long_name": "angle of the critical multiplier"}),
         "normal_form": xr.Variable(("point",), np.asarray(curve.normal_form))}
    _states(xr, d, curve.states, ("point",), curve.state_names)
    _multipliers(xr, d, curve.multipliers, "point")
    sps = list(curve.special_points)
    d["special_kind"] = xr.Variable(("special",), np.array([s.kind.value for s in sps], dtype=str))
    for p in (p1, p2):
        d[f"special_{p}"] = xr.Variable(("special",), np.array([s.parameters[p] for s in sps], dtype=float),
                                        _param_attrs(p))
    ds = xr.Dataset(d, coords={"point": np.arange(v.shape[0])})
    ds.attrs = _globals("bifurcation_curve", curve.base_params,
                        {"bifurcation_kind": curve.kind.value, "label": curve.label, "period": int(curve.period),
                         "solution_period": int(curve.solution_period), "description": curve.description})
    return ds


def sweep_to_xarray(sweep):
    """A :class:`~floodjax.sweep.SweepResult` as a Dataset with dimensions ``sweep``
    (direction), the swept parameter and ``sample`` (stroboscopic sample k): one variable
    per state (model units: rad, rad/s for the ships), the status per sweep and value."""
    xr = _xr()
    smp = np.asarray(sweep.samples)
    dims = ("sweep", sweep.parameter, "sample")
    d = {"status": xr.Variable(("sweep", sweep.parameter), np.asarray(sweep.status).astype(np.int32), _status_attrs()),
         "forcing_period": xr.Variable(("sweep",), np.broadcast_to(np.asarray(sweep.period, float), (smp.shape[0],)),
                                       {"units": "s"})}
    _states(xr, d, smp, dims, sweep.state_names)
    coords = {sweep.parameter: (sweep.parameter, np.asarray(sweep.values), _param_attrs(sweep.parameter)),
              "sweep": np.arange(smp.shape[0]), "sample": np.arange(smp.shape[2]),
              "direction": ("sweep", np.array([getattr(x, "value", str(x)) for x in sweep.directions], dtype=str))}
    ds = xr.Dataset(d, coords=coords)
    ds.attrs = _globals("sweep", None, {"parameter": sweep.parameter})
    return ds


def scan_to_xarray(scan):
    """A :class:`~floodjax.scan.ScanResult` as a Dataset: a grid scan on its two parameter
    axes (row axis first), a batch along ``point`` with the varying parameters as
    coordinates; each output's extra axes are named ``<output>_dim<k>``; the status per
    point with its names; the manifest's settings as global attributes."""
    xr = _xr()
    if scan.axes is not None:
        (yn, yv), (xn, xv) = scan.axes
        base_dims = (yn, xn)
        coords = {yn: (yn, np.asarray(yv), _param_attrs(yn)), xn: (xn, np.asarray(xv), _param_attrs(xn))}
    else:
        base_dims = ("point",)
        n = int(np.asarray(scan.status).shape[0])
        coords = {"point": np.arange(n)}
        coords.update({k: ("point", np.asarray(v), _param_attrs(k)) for k, v in scan.points.items()})
    d = {"status": xr.Variable(base_dims, np.asarray(scan.status).astype(np.int32), _status_attrs())}
    for name, arr in scan.values.items():
        a = np.asarray(arr)
        extra = tuple(f"{name}_dim{k}" for k in range(a.ndim - len(base_dims)))
        d[name] = xr.Variable(base_dims + extra, a)
    ds = xr.Dataset(d, coords=coords)
    man = scan.manifest or {}
    base = man.get("base_params") if isinstance(man.get("base_params"), dict) else None
    ds.attrs = _globals("scan", base, {"model": man.get("model")})
    return ds


def to_xarray(obj):
    """Any of :class:`~floodjax.scan.ScanResult`, :class:`~floodjax.sweep.SweepResult`,
    :class:`~floodjax.continuation.Branch`, :class:`~floodjax.continuation.BifurcationCurve`
    as an ``xarray.Dataset`` (see the functions per type). **Raises** ``TypeError`` for
    another object, ``ImportError`` without xarray."""
    _xr()  # the optional dependency first: its absence is the clearer message
    from ..continuation import BifurcationCurve, Branch
    from ..scan import ScanResult
    from ..sweep import SweepResult

    for cls, fn in ((Branch, branch_to_xarray), (BifurcationCurve, curve_to_xarray), (SweepResult, sweep_to_xarray),
                    (ScanResult, scan_to_xarray)):
        if isinstance(obj, cls):
            return fn(obj)
    raise TypeError(f"to_xarray: expected a ScanResult, SweepResult, Branch or BifurcationCurve, got "
                    f"{type(obj).__name__}")


def to_netcdf(obj, path: Union[str, Path], *, engine: Optional[str] = None) -> Path:
    """Write :func:`to_xarray` of `obj` to a NetCDF file at `path` (xarray's
    ``Dataset.to_netcdf``; `engine` ``"h5netcdf"``, ``"netcdf4"`` or ``"scipy"``
    (NetCDF-3), default: xarray's choice). The file is written next to `path` and renamed
    over it, so an interrupted write leaves the previous file. **Returns** the path."""
    import os

    path = Path(path)
    ds = to_xarray(obj)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        ds.to_netcdf(tmp, engine=engine)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path
