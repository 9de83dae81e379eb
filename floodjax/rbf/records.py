"""Scalar records for the RBF model: reading one from a file, and the synthetic stand-in
for the paper's tank record.

:func:`read_series` is a thin wrapper over :func:`floodjax.io.table.read_table`, the one
reader of measured records (the same files, the same errors as the decay module).

:func:`ship_roll_record` is the record source of the RBF examples, tests and benchmark:
*synthetic*, simulated from floodjax's :class:`~floodjax.FloodedShip` with provisional
coefficients, not the paper's (unpublished) measurement. It is one small function so that
it can be pointed at the official synthetic tank record of the time-series module when
that lands (issue 9).
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path
from typing import Optional, Union

import numpy as np

from ..io.table import ColumnSpec, read_table, where

__all__ = ["Series", "read_series", "ship_roll_record"]

_TIME_NAMES = ("time", "t", "t_s", "time_s", "times", "sec", "seconds")
_VALUE_NAMES = ("phi", "roll", "phi_deg", "roll_deg", "phi_rad", "roll_rad", "roll_angle", "x", "value", "signal")


@dataclasses.dataclass(frozen=True, eq=False)
class Series:
    """A uniformly sampled scalar record.

    **Fields**: `values` (N,) in the file's units; `sampling_interval` Δt [s] or ``None``
    (then exponents are per sample only); `units` (``"deg"``, ``"rad"`` or ``""``);
    `name`; `path` (``None`` for a generated record); `synthetic`: True for a simulated
    stand-in; `description`.
    """

    values: np.ndarray
    sampling_interval: Optional[float]
    units: str = ""
    name: str = ""
    path: Optional[Path] = None
    synthetic: bool = False
    description: str = ""

    def __len__(self) -> int:
        return int(self.values.size)


def read_series(
    path: Union[str, Path],
    *,
    column: ColumnSpec = None,
    time: ColumnSpec = None,
    sampling_interval: Optional[float] = None,
    delimiter: Optional[str] = None,
    max_jitter: float = 0.01,
) -> Series:
    """Read a scalar record (CSV / whitespace text / ``.npy``) through
    :func:`floodjax.io.table.read_table`.

    **Arguments**

    - `column`: the value column (header name or 0-based index). Default: a column named
      like ``phi``/``roll``/``x``, else the first column that is not the time column.
    - `time`: the time column. Default: a column named like ``time``/``t``; without a
      header and with two or more columns, column 0. A single column has no time.
    - `sampling_interval` Δt [s]: required for a record without a time column unless
      exponents per sample suffice; with a time column it must agree with it.
    - `max_jitter`: accepted relative deviation of the time steps from their median.

    **Returns** a :class:`Series`. **Raises** ``FileNotFoundError``; ``ValueError`` naming
    the file, data row and file line for a non-finite value, non-increasing or
    non-uniform time, an unknown column, or a disagreeing `sampling_interval`.
    """
    table = read_table(path, delimiter=delimiter, what="roll record")
    p = table.path
    it = None
    if time is not None:
        it = table.resolve(time, "time")
    else:
        it = table.find(_TIME_NAMES)
        if it is None and table.header is None and table.n_cols >= 2:
            it = 0
    if column is not None:
        ic = table.resolve(column, "value")
    else:
        ic = table.find(_VALUE_NAMES)
        if ic is None or ic == it:
            others = [c for c in range(table.n_cols) if c != it]
            if not others:
                raise ValueError(f"{p}: no value column besides the time column; columns are: {table.listing()}")
            ic = others[0]
    if ic == it:
        raise ValueError(f"{p}: the value column and the time column are the same column ({ic})")
    cols = [ic] + ([it] if it is not None else [])
    vals = table.values(cols)
    x = vals[:, 0]
    bad = np.flatnonzero(~np.isfinite(x))
    if bad.size:
        raise ValueError(f"{p}: {where(int(bad[0]), table.file_lines)}, column {table.name_of(ic)!r}: "
                         f"the value {x[bad[0]]} is not finite")
    dt = None
    if it is not None:
        t = vals[:, 1]
        badt = np.flatnonzero(~np.isfinite(t))
        if badt.size:
            raise ValueError(f"{p}: {where(int(badt[0]), table.file_lines)}: the time {t[badt[0]]} is not finite")
        if t.size < 2:
            raise ValueError(f"{p}: a record needs at least 2 samples, got {t.size}")
        d = np.diff(t)
        nonpos = np.flatnonzero(d <= 0)
        if nonpos.size:
            i = int(nonpos[0]) + 1
            raise ValueError(f"{p}: time does not increase at {where(i, table.file_lines)} ({t[i - 1]} -> {t[i]})")
        dt = float(np.median(d))
        off = np.flatnonzero(np.abs(d - dt) > max_jitter * dt)
        if off.size:
            i = int(off[0]) + 1
            raise ValueError(
                f"{p}: the sampling is not uniform: the step before {where(i, table.file_lines)} is {d[i - 1]:.6g} s, "
                f"the median step {dt:.6g} s (tolerance {max_jitter:.0%}); resample the record first"
            )
        if sampling_interval is not None and abs(sampling_interval - dt) > max_jitter * dt:
            raise ValueError(
                f"sampling_interval = {sampling_interval} s disagrees with the time column of {p} (step {dt:.6g} s)"
            )
    if sampling_interval is not None:
        if not (np.isfinite(sampling_interval) and sampling_interval > 0):
            raise ValueError(f"sampling_interval must be a positive number [s], got {sampling_interval!r}")
        dt = float(sampling_interval) if dt is None else dt
    units = table.units_of(ic) or ""
    return Series(values=x, sampling_interval=dt, units=units, name=p.stem, path=p)


@functools.lru_cache(maxsize=8)
def _simulate_roll(n_samples: int, dt: float, A1: float, transient_periods: int) -> np.ndarray:
    import floodjax as fj

    model = fj.FloodedShip()
    params = fj.default_params(preset="provisional", Omega=3.5, A0=1.0, A1=A1)
    T = 2.0 * np.pi / 3.5
    t_start = transient_periods * T
    u0 = np.asarray(model.rest_state(params)) + np.array([0.05, 0.0, 0.0, 0.0])
    warm = fj.simulate(model, params, u0, t1=t_start, ts=np.array([t_start]), throw=True)
    ts = t_start + np.arange(n_samples) * dt
    traj = fj.simulate(model, params, np.asarray(warm.us[-1]), t0=t_start, t1=float(ts[-1]), ts=ts, throw=True)
    phi = np.degrees(np.asarray(traj.us[:, 0]))
    phi.setflags(write=False)
    return phi


def ship_roll_record(
    n_samples: int = 6000,
    *,
    sampling_interval: float = 0.05,
    A1: float = 0.7,
    noise: float = 0.0,
    seed: int = 0,
    transient_periods: int = 200,
) -> Series:
    """A **synthetic** roll record standing in for the paper's tank record (§2, Fig. 1).

    Roll of floodjax's :class:`~floodjax.FloodedShip` with its provisional coefficients
    (``default_params(preset="provisional")``; the default, calibrated ship is
    quasi-periodic at A1 = 0.7) at
    Ω = 3.5 rad/s, A0 = 1.0, A1 = 0.7 s⁻² (chaotic: λ1 ≈ 0.19 1/s from the tangent flow),
    started at the static heel plus 0.05 rad, after `transient_periods` forcing periods,
    in degrees sampled every `sampling_interval` seconds, plus optional Gaussian
    measurement `noise` (a fraction of the record's standard deviation).

    Note: the flooded ship has narrow periodic windows next to A1 = 0.7 (e.g. at
    A1 ≈ 0.705); a fitted model sits slightly off the true system and can fall into one.
    """
    if isinstance(n_samples, bool) or not isinstance(n_samples, (int, np.integer)) or n_samples < 2:
        raise ValueError(f"n_samples must be an integer >= 2, got {n_samples!r}")
    if not (np.isfinite(noise) and noise >= 0):
        raise ValueError(f"noise must be a non-negative fraction of the standard deviation, got {noise!r}")
    phi = _simulate_roll(int(n_samples), float(sampling_interval), float(A1), int(transient_periods))
    if noise:
        rng = np.random.default_rng(seed)
        phi = phi + noise * float(np.std(phi)) * rng.standard_normal(phi.size)
    return Series(
        values=np.array(phi),
        sampling_interval=float(sampling_interval),
        units="deg",
        name="synthetic flooded-ship roll",
        synthetic=True,
        description=(
            f"SYNTHETIC: FloodedShip (provisional coefficients), Omega = 3.5, A0 = 1.0, A1 = {A1}, "
            f"after {transient_periods} periods, dt = {sampling_interval} s, noise = {noise:g} std"
        ),
    )
