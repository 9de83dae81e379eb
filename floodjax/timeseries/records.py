"""Scalar records for time-series analysis: a :class:`Series` (values, sampling interval,
units, provenance) from arrays (:func:`series`) or files (:func:`read_series`).

Files are read by the one reader of measured records, :func:`floodjax.io.table.read_table`
(CSV / whitespace text / ``.npy``; header and units lines; errors naming the file line and
the data row), so a roll record for §2 of the paper and a decay record for the damping fit
accept the same files and fail with the same messages. Every check names the argument and
what was expected: NaN/inf, a constant series, non-uniform sampling (with a time column),
and a series too short for the requested embedding (:func:`check_length`, which says how
many samples are needed).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Optional

import numpy as np

from ..io.table import ColumnSpec, read_table, where

#: relative deviation of a sampling interval from the median that is accepted as jitter
DEFAULT_MAX_JITTER = 0.05

_TIME_NAMES = ("time", "t", "t_s", "time_s", "times", "sec", "seconds")
_VALUE_NAMES = ("phi", "roll", "phi_deg", "roll_deg", "phi_rad", "roll_rad", "roll_angle", "x", "value", "signal")


@dataclasses.dataclass(frozen=True, eq=False)
class Series:
    """A uniformly sampled scalar record (immutable; checked on construction).

    **Fields**

    - `values` (N,): the samples, in `units`.
    - `dt`: the sampling interval [s] (or the time unit of the record).
    - `t0`: time of the first sample.
    - `units`: units of the values (``"deg"``, ``"rad"``, ``""``...), free text.
    - `name`: a label for tables, plots and files.
    - `source`: the file it came from (``None`` for arrays).
    - `synthetic`: True for a record simulated by floodjax (not a measurement): every
      table, figure title and file built from it says so.
    - `provenance`: a dict describing where the record came from (model, parameters,
      transient, noise...); ``{}`` for measurements.
    """

    values: np.ndarray
    dt: float = 1.0
    t0: float = 0.0
    units: str = ""
    name: str = "series"
    source: Optional[str] = None
    synthetic: bool = False
    provenance: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        v = check_values(self.values, name="values")
        object.__setattr__(self, "values", v)
        if not (isinstance(self.dt, (int, float, np.floating)) and math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"dt must be a positive finite sampling interval, got {self.dt!r}")
        object.__setattr__(self, "dt", float(self.dt))
        if not math.isfinite(float(self.t0)):
            raise ValueError(f"t0 must be finite, got {self.t0!r}")
        if not isinstance(self.synthetic, bool):
            raise TypeError(f"synthetic must be True or False, got {self.synthetic!r}")

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.values.size)

    @property
    def t(self) -> np.ndarray:
        """Sample times t0 + i·dt."""
        return self.t0 + self.dt * np.arange(self.n)

    @property
    def label(self) -> str:
        """The name, prefixed with "synthetic" for a simulated record."""
        return f"synthetic {self.name}" if self.synthetic and "synthetic" not in self.name.lower() else self.name

    def describe(self) -> str:
        src = f" from {self.source}" if self.source else ""
        kind = " [SYNTHETIC: simulated by floodjax, not a measurement]" if self.synthetic else ""
        u = f" {self.units}" if self.units else ""
        return (f"{self.label}{src}: {self.n} samples every {self.dt:.6g} s ({self.n * self.dt:.6g} s), "
                f"range {self.values.min():.4g} … {self.values.max():.4g}{u}{kind}")

    def to_dict(self) -> dict:
        """JSON-ready description (without the samples)."""
        return {"name": self.name, "n_samples": self.n, "dt": self.dt, "t0": float(self.t0), "units": self.units,
                "source": self.source, "synthetic": self.synthetic, "provenance": self.provenance,
                "min": float(self.values.min()), "max": float(self.values.max()),
                "mean": float(self.values.mean()), "std": float(self.values.std())}


def check_values(x, *, name: str = "x") -> np.ndarray:
    """`x` as a float64 1-d array, or ``ValueError`` naming `name`: not 1-d, empty, NaN/inf
    (first bad sample and how many), or constant."""
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a 1-d array of numbers, got {type(x).__name__}") from None
    if a.ndim != 1:
        raise ValueError(f"{name} must be a 1-d series, got shape {a.shape}")
    if a.size < 2:
        raise ValueError(f"{name} must have at least 2 samples, got {a.size}")
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        raise ValueError(f"{name} must be finite: sample {int(bad[0])} is {a[bad[0]]}"
                         + (f" ({bad.size} non-finite samples)" if bad.size > 1 else ""))
    if np.ptp(a) == 0.0:
        raise ValueError(f"{name} is constant ({a[0]!r} everywhere): there is nothing to analyse")
    return a


def check_length(n_samples: int, dim: int, lag: int, *, extra: int = 0, minimum_vectors: int = 1,
                 what: str = "the embedding", name: str = "x") -> int:
    """The number of delay vectors N − (dim − 1)·lag − extra, or ``ValueError`` saying how
    many samples `what` needs (at least `minimum_vectors` vectors)."""
    span = (int(dim) - 1) * int(lag) + int(extra)
    m = int(n_samples) - span
    if m < minimum_vectors:
        raise ValueError(
            f"{name} has {n_samples} samples; {what} with dim = {dim}, lag = {lag}"
            + (f" and {extra} step(s) ahead" if extra else "")
            + f" needs at least {span + minimum_vectors} samples ({minimum_vectors} delay vectors)"
        )
    return m


def series(values, *, dt: Optional[float] = None, t=None, units: str = "", name: str = "series",
           max_jitter: float = DEFAULT_MAX_JITTER) -> Series:
    """A :class:`Series` from an array with a sampling interval `dt` or sample times `t`.

    **Raises** ``ValueError`` naming the argument: NaN/inf, a constant series, neither or
    both of `dt` and `t`, times not strictly increasing or not uniform within `max_jitter`.
    """
    v = check_values(values, name="values")
    if (dt is None) == (t is None):
        raise ValueError("give exactly one of dt (the sampling interval) and t (the sample times)")
    t0 = 0.0
    if t is not None:
        dt, t0 = _uniform_interval(np.asarray(t, dtype=np.float64), v.size, max_jitter, None)
    return Series(values=v, dt=float(dt), t0=t0, units=units, name=name)


def _uniform_interval(t, n, max_jitter, file_lines):
    if t.ndim != 1 or t.size != n:
        raise ValueError(f"t must have one time per sample ({n}), got shape {t.shape}")
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise ValueError(f"time must be finite: {where(int(bad[0]), file_lines)} is {t[bad[0]]}")
    d = np.diff(t)
    nonmono = np.flatnonzero(d <= 0)
    if nonmono.size:
        i = int(nonmono[0]) + 1
        raise ValueError(f"time is not strictly increasing at {where(i, file_lines)}: t = {t[i]:.9g} after {t[i - 1]:.9g}")
    med = float(np.median(d))
    dev = np.flatnonzero(np.abs(d - med) > max_jitter * med)
    if dev.size:
        i = int(dev[0]) + 1
        raise ValueError(
            f"time is not uniformly sampled at {where(i, file_lines)}: interval {d[i - 1]:.6g} s against the median "
            f"{med:.6g} s (accepted jitter ±{100 * max_jitter:g} %; {dev.size} interval(s) deviate). Delay embedding "
            "needs a uniform sampling: resample the record or cut it at the gap"
        )
    return float((t[-1] - t[0]) / (t.size - 1)), float(t[0])


def read_series(
    path,
    *,
    column: ColumnSpec = None,
    time: ColumnSpec = None,
    dt: Optional[float] = None,
    units: Optional[str] = None,
    delimiter: Optional[str] = None,
    name: Optional[str] = None,
    max_jitter: float = DEFAULT_MAX_JITTER,
) -> Series:
    """Read a scalar record (e.g. a roll angle) from CSV / whitespace text / ``.npy``.

    **Arguments**

    - `column`: the value column, by header name or 0-based index. Default: a column named
      like ``phi``/``roll``/``x``; else the last column (the only one of a 1-column file).
    - `time`: the time column (name or index); default: a column named like ``time``/``t``
      when the file has one. Give `dt` instead for a file without times.
    - `dt`: the sampling interval [s] (needed when there is no time column; with a time
      column it must agree with the times within `max_jitter`).
    - `units`: units of the values (default: from the header or units line, ``"deg"`` or
      ``"rad"``, else ``""``).
    - `delimiter`, `name` (default: the file stem), `max_jitter` (default 5 %).

    **Raises** ``FileNotFoundError``; ``ValueError`` naming the file line and data row for
    a bad cell, NaN/inf, times not uniform; ``ValueError`` when neither a time column nor
    `dt` is there, or the value column is constant.
    """
    if dt is not None and (isinstance(dt, bool) or not isinstance(dt, (int, float, np.integer, np.floating))
                           or not 0 < dt < math.inf):
        raise ValueError(f"dt must be a finite sampling interval > 0 [s], got {dt!r}")
    table = read_table(path, delimiter=delimiter, what="roll record")
    p = table.path
    try:
        return _series_from_table(table, p, column=column, time=time, dt=dt, units=units, name=name,
                                  max_jitter=max_jitter)
    except ValueError as e:
        if str(p) in str(e):
            raise
        raise ValueError(f"{p}: {e}") from None


def _series_from_table(table, p, *, column, time, dt, units, name, max_jitter) -> Series:
    it = table.resolve(time, "time") if time is not None else table.find(_TIME_NAMES)
    if column is not None:
        ic = table.resolve(column, "value")
    else:
        ic = table.find(_VALUE_NAMES)
        if ic is None:
            ic = table.n_cols - 1
    if it is not None and it == ic:
        if time is None and table.n_cols == 1:
            it = None
        else:
            raise ValueError(f"{p}: the value column and the time column are the same column ({ic}): {table.listing()}")
    cols = [ic] + ([it] if it is not None else [])
    vals = table.values(cols)
    v = vals[:, 0]
    bad = np.flatnonzero(~np.isfinite(v))
    if bad.size:
        raise ValueError(f"{p}: non-finite value ({v[bad[0]]}) in column {table.name_of(ic)!r} at "
                         f"{where(int(bad[0]), table.file_lines)}" + (f" and {bad.size - 1} more row(s)" if bad.size > 1 else ""))
    if v.size >= 2 and np.ptp(v) == 0.0:
        raise ValueError(f"{p}: column {table.name_of(ic)!r} is constant ({v[0]!r}): there is nothing to analyse")
    t0 = 0.0
    if it is not None:
        dtt, t0 = _uniform_interval(vals[:, 1], v.size, max_jitter, table.file_lines)
        if dt is not None and abs(dtt - dt) > max_jitter * dt:
            raise ValueError(f"{p}: dt = {dt} disagrees with the time column {table.name_of(it)!r} (interval {dtt:.6g})")
        dt = dtt
    elif dt is None:
        raise ValueError(f"{p}: no time column found ({table.listing()}); give the sampling interval dt "
                         "(command line: --dt SECONDS) or the time column")
    u = units if units is not None else (table.units_of(ic) or "")
    return Series(values=v, dt=float(dt), t0=t0, units=u, name=name or p.stem, source=str(p))


def as_series(x, *, dt: Optional[float] = None, name: str = "x") -> Series:
    """A :class:`Series` from a Series (returned as is) or an array (with `dt`, default 1)."""
    if isinstance(x, Series):
        return x
    return Series(values=check_values(x, name=name), dt=1.0 if dt is None else dt, name=name)
