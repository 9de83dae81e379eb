"""Decay records: reading roll-decay measurements from files or arrays, and checking them.

A :class:`DecayRecord` is one free-decay measurement: sample times ``t`` [s], the roll
angle ``phi`` and optionally the flooded-water angle ``theta`` (both stored in radians,
whatever the units of the source). Every check that can fail names the problem and where
it is: "data row N" counts data samples from 1 (the first row after any header); for a
file the message also gives the 1-based "file line".
"""

from __future__ import annotations

import dataclasses
import math
from typing import Optional, Sequence

import numpy as np

from ..io.table import ColumnSpec, Table, normalise_name, read_table, where
from ..models.base import as_real_array

#: relative deviation of a sampling interval from the median interval that is accepted as
#: timing jitter (5 %); larger deviations (a dropped sample, a pause) are an error
DEFAULT_MAX_JITTER = 0.05

_TIME_NAMES = ("time", "t", "t_s", "time_s", "times", "zeit", "tid", "sec", "seconds")
_ROLL_NAMES = ("phi", "roll", "phi_deg", "roll_deg", "phi_rad", "roll_rad", "roll_angle", "heel", "krängning")
_THETA_NAMES = ()  # θ is never taken by default: a "theta" column is often pitch
_SPEED_NAMES = ("speed", "u", "v", "vs", "velocity", "carriage_speed", "ship_speed", "model_speed", "speed_ms", "u_ms", "v_ms", "speed_kn")
_POSITION_NAMES = ("x", "x_m", "position", "carriage_position", "x_carriage", "x0")
#: words that make a column name a rate, force or moment rather than an angle
_NOT_AN_ANGLE = ("rate", "dot", "vel", "acc", "speed", "moment", "force", "torque", "rps", "rpm", "cmd", "set")

#: seconds per unit of the accepted time units
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "min": 60.0}
_TIME_UNIT_ALIASES = {
    "s": "s", "sec": "s", "secs": "s", "second": "s", "seconds": "s",
    "ms": "ms", "msec": "ms", "millisecond": "ms", "milliseconds": "ms",
    "us": "us", "usec": "us", "microsecond": "us", "microseconds": "us",
    "min": "min", "minute": "min", "minutes": "min",
}

@dataclasses.dataclass(frozen=True, eq=False)
class DecayRecord:
    """One roll-decay measurement (immutable; checked on construction).

    **Fields**

    - `t`: sample times [s], strictly increasing and uniformly spaced (within `max_jitter`).
    - `phi`: roll angle [rad].
    - `theta`: flooded-water surface angle [rad] (``None`` when not measured).
    - `name`: a short label used in tables and plots.
    - `source`: the file it came from (``None`` for arrays).
    - `file_lines`: for records read from a file, the 1-based file line of each sample
      (used in error messages); ``None`` otherwise.
    - `columns`: which source columns were used, e.g. ``{"time": "time", "phi": "phi"}``.
    - `units`: the angle units of the source (``"deg"`` or ``"rad"``).
    - `max_jitter`: accepted relative deviation of an interval from the median interval.
    - `time_units`: the time units of the source (``"s"``, ``"ms"``, ...; `t` is always
      in seconds).
    - `speed`: a forward-speed signal at the sample times (any units; ``None`` when not
      measured), used to find where the free decay ends (a carriage that stops).
    - `notes`: what was guessed while reading (e.g. which column was taken as the roll
      angle, and why); shown with every analysis of the record.

    Build one with :func:`decay_record` (arrays) or :func:`read_decay_record` (files).
    """

    t: np.ndarray
    phi: np.ndarray
    theta: Optional[np.ndarray] = None
    name: str = "record"
    source: Optional[str] = None
    file_lines: Optional[np.ndarray] = None
    columns: Optional[dict] = None
    units: str = "rad"
    max_jitter: float = DEFAULT_MAX_JITTER
    time_units: str = "s"
    speed: Optional[np.ndarray] = None
    notes: tuple = ()

    def __post_init__(self):
        t = np.asarray(self.t, dtype=float)
        phi = np.asarray(self.phi, dtype=float)
        theta = None if self.theta is None else np.asarray(self.theta, dtype=float)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "phi", phi)
        object.__setattr__(self, "theta", theta)
        if self.speed is not None:
            object.__setattr__(self, "speed", np.asarray(self.speed, dtype=float))
        object.__setattr__(self, "notes", tuple(self.notes))
        if self.file_lines is not None:
            object.__setattr__(self, "file_lines", np.asarray(self.file_lines, dtype=int))
        _check_record(self)

    # ------------------------------------------------------------------ convenience
    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.t.size)

    @property
    def dt(self) -> float:
        """The sampling interval [s] (median of the intervals)."""
        return float(np.median(np.diff(self.t)))

    @property
    def rate(self) -> float:
        """Sampling rate [Hz]."""
        return 1.0 / self.dt

    @property
    def has_theta(self) -> bool:
        return self.theta is not None

    @property
    def phi_deg(self) -> np.ndarray:
        return np.degrees(self.phi)

    @property
    def theta_deg(self) -> Optional[np.ndarray]:
        return None if self.theta is None else np.degrees(self.theta)

    def where(self, i: int) -> str:
        """Where sample ``i`` (0-based) is, for messages: "data row i+1 (file line L)"."""
        return _where(i, self.file_lines)

    def index_at(self, time: float) -> int:
        """Index of the first sample at or after `time` [s]."""
        return int(np.searchsorted(self.t, time - 1e-12 * max(1.0, abs(time))))

    def channels(self) -> tuple[str, ...]:
        """The measured angles: ``("phi",)`` or ``("phi", "theta")``."""
        return ("phi", "theta") if self.has_theta else ("phi",)

    def describe(self) -> str:
        src = f" from {self.source}" if self.source else ""
        th = ", theta" if self.has_theta else ""
        sp = ", speed" if self.speed is not None else ""
        tu = f", time in {self.time_units}" if self.time_units != "s" else ""
        cols = ""
        if self.columns:
            cols = "; columns " + ", ".join(f"{k} = {v!r}" for k, v in self.columns.items())
        return (
            f"{self.name}{src}: {self.n} samples at {self.rate:.4g} Hz over "
            f"[{self.t[0]:.4g}, {self.t[-1]:.4g}] s (phi{th}{sp}; source units {self.units}{tu}){cols}"
        )


def _where(i: int, file_lines) -> str:
    return where(i, file_lines)


def _check_record(r: DecayRecord) -> None:
    if not isinstance(r.name, str) or not r.name:
        raise ValueError("record name must be a non-empty string")
    if r.units not in ("deg", "rad"):
        raise ValueError(f"units must be 'deg' or 'rad', got {r.units!r}")
    if not (isinstance(r.max_jitter, (int, float)) and 0.0 <= r.max_jitter < 1.0):
        raise ValueError(f"max_jitter must be in [0, 1), got {r.max_jitter!r}")
    if r.time_units not in TIME_UNITS:
        raise ValueError(f"time_units must be one of {sorted(TIME_UNITS)}, got {r.time_units!r}")
    t, phi = r.t, r.phi
    where = lambda i: _where(i, r.file_lines)  # noqa: E731
    extra = ((("theta", r.theta),) if r.theta is not None else ()) + ((("speed", r.speed),) if r.speed is not None else ())
    for label, a in (("t", t), ("phi", phi)) + extra:
        if a.ndim != 1:
            raise ValueError(f"{label} must be a 1-d array, got shape {a.shape}")
        if a.shape != t.shape:
            raise ValueError(f"{label} has {a.size} samples but t has {t.size}")
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            raise ValueError(
                f"non-finite value ({float(a[bad[0]])}) in {_col_label(r, label)} at {where(int(bad[0]))}"
                + (f" and {bad.size - 1} more row(s)" if bad.size > 1 else "")
            )
    if t.size < 8:
        raise ValueError(f"a decay record needs at least 8 samples, got {t.size}")
    d = np.diff(t)
    nonmono = np.flatnonzero(d <= 0)
    if nonmono.size:
        i = int(nonmono[0]) + 1
        raise ValueError(
            f"time is not strictly increasing at {where(i)}: t = {t[i]:.9g} s after "
            f"t = {t[i - 1]:.9g} s at {where(i - 1)}"
        )
    med = float(np.median(d))
    dev = np.abs(d - med) / med
    bad = np.flatnonzero(dev > r.max_jitter)
    if bad.size:
        i = int(bad[0]) + 1
        raise ValueError(
            f"time is not uniformly sampled at {where(i)}: the interval from the previous row is "
            f"{d[i - 1]:.6g} s, the median interval is {med:.6g} s (accepted jitter "
            f"max_jitter = ±{100 * r.max_jitter:g} %); {bad.size} interval(s) deviate. Resample the record or "
            "cut it at the gap"
        )


def _col_label(r: DecayRecord, label: str) -> str:
    if r.columns and label in r.columns:
        return f"column {r.columns[label]!r} ({label})"
    return label


def decay_record(
    t,
    phi,
    *,
    theta=None,
    units: str = "rad",
    time_units: str = "s",
    speed=None,
    name: str = "record",
    max_jitter: float = DEFAULT_MAX_JITTER,
) -> DecayRecord:
    """A :class:`DecayRecord` from arrays.

    **Arguments**: `t` in `time_units` (``"s"`` default, ``"ms"``, ``"us"``, ``"min"``);
    `phi` (and optionally `theta`) in `units` (``"rad"`` or ``"deg"``); `speed` a
    forward-speed signal (any units, optional); `name`; `max_jitter` (accepted relative
    timing jitter, default 5 %).

    **Raises** ``ValueError`` naming the problem and the data row (1-based): non-finite
    values, time not strictly increasing or not uniformly sampled, mismatched lengths.
    """
    if units not in ("deg", "rad"):
        raise ValueError(f"units must be 'deg' or 'rad', got {units!r}")
    if time_units not in TIME_UNITS:
        raise ValueError(f"time_units must be one of {sorted(TIME_UNITS)}, got {time_units!r}")
    conv = np.radians if units == "deg" else (lambda x: np.asarray(x, dtype=float))
    return DecayRecord(
        t=as_real_array(t, "t") * TIME_UNITS[time_units],
        phi=conv(as_real_array(phi, "phi")),
        theta=None if theta is None else conv(as_real_array(theta, "theta")),
        name=name,
        units=units,
        max_jitter=max_jitter,
        time_units=time_units,
        speed=None if speed is None else np.asarray(speed, dtype=float),
    )


# ---------------------------------------------------------------------------- files
def _resolve_column(spec: ColumnSpec, table: Table, role: str, defaults, fallback):
    """A column by name/index (`spec`), else by a default name, else the `fallback` index."""
    if spec is not None:
        return table.resolve(spec, role)
    i = table.find(defaults)
    if i is not None:
        return i
    if fallback is None:
        return None
    if fallback >= table.n_cols:
        raise ValueError(f"no {role} column: the file has {table.n_cols} column(s): {table.listing()}")
    return fallback


def _time_units_from_text(text: Optional[str]) -> Optional[str]:
    if text is None:
        return None
    return _TIME_UNIT_ALIASES.get(text.strip().lower().replace("µ", "u"))


def _roll_like(name: str) -> bool:
    """A column name that says "roll angle" without being an exact default name:
    contains roll/phi/heel/krängning, and not rate/velocity/acceleration/moment words."""
    n = normalise_name(name)
    if any(w in n for w in _NOT_AN_ANGLE):
        return False
    return any(w in n for w in ("roll", "phi", "heel", "krängning", "krangning", "krang"))


def _choose_roll(table: Table, spec: ColumnSpec, exclude: set, t_values) -> tuple[int, Optional[str]]:
    """The roll column and, when it was not given or found by its exact name, the reason
    it was taken (a note for the record). Refuses a guess that is not clearly a roll
    decay (module :mod:`~floodjax.fitting.plausibility`)."""
    p = table.path
    if spec is not None:
        return table.resolve(spec, "roll"), None
    i = table.find(_ROLL_NAMES)
    if i is not None and i not in exclude:
        return i, None
    if table.header:
        like = [k for k, h in enumerate(table.header) if k not in exclude and _roll_like(h)]
        if len(like) == 1:
            return like[0], f"roll column {table.name_of(like[0])!r} taken by its name (it names a roll angle)"
        if len(like) > 1:
            names = ", ".join(f"{k} {table.name_of(k)!r}" for k in like)
            raise ValueError(
                f"{p}: several columns are named like a roll angle ({names}); say which one is the roll angle: "
                "roll=NAME (command line --roll-col NAME)"
            )
    cands = [k for k in range(table.n_cols) if k not in exclude]
    if not cands:
        raise ValueError(f"no roll column: the file has {table.n_cols} column(s): {table.listing()}")
    if len(cands) == 1:
        k = cands[0]
        why = "no column is named like a roll angle" if table.header else "the file has no header"
        return k, f"roll column {table.name_of(k)!r} taken: {why} and it is the only column besides time"
    from .plausibility import oscillation_score

    vals = table.values(cands)
    scores = [oscillation_score(t_values, vals[:, j]) for j in range(len(cands))]
    good = sorted((j for j, sc in enumerate(scores) if sc.is_decay), key=lambda j: -scores[j].score)
    desc = "; ".join(f"{table.name_of(cands[j])!r}: {scores[j].reason}" for j in range(len(cands)))
    why = "no column is named like a roll angle (phi, roll, heel, ...)" if table.header else "the file has no header"
    if not good:
        raise ValueError(
            f"{p}: {why}, and no column looks like a roll decay (an oscillation about a mean level whose "
            f"amplitude decays) — {desc}. Say which column is the roll angle: roll=NAME or a 0-based index "
            "(command line --roll-col)"
        )
    best = good[0]
    if len(good) > 1 and scores[best].score < 1.5 * scores[good[1]].score:
        names = ", ".join(repr(table.name_of(cands[j])) for j in good)
        raise ValueError(
            f"{p}: {why}, and several columns look like a decaying oscillation ({names}: a roll decay "
            "excites pitch and heave too); say which one is the roll angle: roll=NAME (command line --roll-col)"
        )
    sc = scores[best]
    rest = "; ".join(f"{table.name_of(cands[j])!r}: {scores[j].reason}" for j in range(len(cands)) if j != best)
    other = f"; other columns: {rest}" if rest else ""
    return cands[best], (
        f"roll column {table.name_of(cands[best])!r} guessed: {why}, and it is the column that looks like a "
        f"roll decay ({sc.reason}){other}. Pass roll={table.name_of(cands[best])!r} (--roll-col) to confirm it"
    )


def _choose_speed(table: Table, spec, exclude: set):
    """(column, derived-from-position) of a forward-speed signal, or (None, False)."""
    if spec is False:
        return None, False
    if spec is not None:
        return table.resolve(spec, "speed"), False
    i = table.find(_SPEED_NAMES)
    if i is not None and i not in exclude:
        return i, False
    i = table.find(_POSITION_NAMES)
    if i is not None and i not in exclude:
        return i, True
    return None, False


def read_decay_record(
    path,
    *,
    time: ColumnSpec = None,
    roll: ColumnSpec = None,
    theta: ColumnSpec = None,
    speed: ColumnSpec | bool = None,
    units: Optional[str] = None,
    time_units: Optional[str] = None,
    delimiter: Optional[str] = None,
    name: Optional[str] = None,
    max_jitter: float = DEFAULT_MAX_JITTER,
) -> DecayRecord:
    """Read a roll-decay record from a CSV, whitespace-separated text or ``.npy`` file
    (through :func:`floodjax.io.table.read_table`, the one reader of measured records).

    The file may start with a header line of column names (and optionally a second
    header line of units, e.g. ``s, deg``); lines starting with ``#`` or ``%`` and blank
    lines are skipped. The delimiter is detected (comma, semicolon, tab, else
    whitespace) unless given; with a delimiter other than the comma, decimal commas are
    accepted.

    **Arguments**

    - `path`: the file.
    - `time`, `roll`, `theta`: the columns, by header name (case-insensitive fallback) or
      0-based index. Defaults: a column named like ``time``/``t`` else column 0; a
      column named ``phi``/``roll``/``heel`` (or whose name contains one of them and no
      rate word), else — said in :attr:`DecayRecord.notes` — the only other column, or
      the one column that looks like a roll decay (an oscillation about a mean whose
      amplitude decays); a guess that is not clear is refused. No θ column unless given
      (a column called ``theta`` is often pitch, as in the KVLCC2 test data).
    - `speed`: a forward-speed column (any units: only its changes are used, to find
      where the free decay ends, e.g. a carriage that stops). Default: a column named
      like ``speed``/``u``/``velocity``, else the time derivative of a column named like a
      carriage position (``x``); ``False``: none.
    - `units`: ``"deg"`` or ``"rad"`` for the angle columns; ``None`` reads them from
      the header (``phi_deg``, ``roll [rad]``, a units line) and fails if it cannot.
    - `time_units`: ``"s"``, ``"ms"``, ``"us"`` or ``"min"`` for the time column;
      ``None`` reads them from the header (``time [ms]``, ``t_ms``, a units line), else
      seconds. Implausible combinations (a period of thousands of seconds) are caught by
      :func:`~floodjax.fitting.analyse_decay`.
    - `name`: label (default: the file stem).
    - `max_jitter`: accepted relative timing jitter (default 5 %).

    **Returns** a :class:`DecayRecord` (angles in radians, time in seconds).

    **Raises** ``FileNotFoundError``; ``ValueError`` naming the problem with its file line
    and data row: unknown column, a cell that is not a number, NaN/inf, a row with too
    few fields, time not increasing or not uniform, unknown units, a roll column that
    cannot be told.
    """
    if time_units is not None and time_units not in TIME_UNITS:
        raise ValueError(f"time_units must be one of {sorted(TIME_UNITS)}, got {time_units!r}")
    table = read_table(path, delimiter=delimiter, what="decay record")
    try:
        return _record_from_table(table, time=time, roll=roll, theta=theta, speed=speed, units=units,
                                  time_units=time_units, name=name, max_jitter=max_jitter)
    except ValueError as e:
        if str(table.path) in str(e):
            raise
        raise ValueError(f"{table.path}: {e}") from None


def _record_from_table(table, *, time, roll, theta, speed, units, time_units, name, max_jitter) -> DecayRecord:
    p = table.path
    it = _resolve_column(time, table, "time", _TIME_NAMES, 0)
    notes = []
    if time_units is None:
        tu_text = table.units_text(it)
        time_units = _time_units_from_text(tu_text) or "s"
        if tu_text is not None and _time_units_from_text(tu_text) is None:
            notes.append(f"time column {table.name_of(it)!r}: units {tu_text!r} not recognised; read as seconds")
    t_raw = table.values([it])[:, 0] * TIME_UNITS[time_units]
    ith = None if theta is None else _resolve_column(theta, table, "theta", _THETA_NAMES, None)
    exclude = {it} | ({ith} if ith is not None else set())
    given_speed = table.resolve(speed, "speed") if speed is not None and speed is not False else None
    ir, roll_note = _choose_roll(table, roll, exclude | ({given_speed} if given_speed is not None else set()), t_raw)
    if roll_note:
        notes.append(roll_note)
    if ir == it:
        raise ValueError(f"{p}: the roll column and the time column are the same column ({it})")
    isp, derived = _choose_speed(table, speed, exclude | {ir})
    wanted = [ir] + ([ith] if ith is not None else [])
    vals = table.values(wanted)
    names = [table.name_of(i) for i in wanted]
    if units is None:
        cands = [table.units_of(c) for c in wanted]
        if any(u is None for u in cands) or len(set(cands)) != 1:
            raise ValueError(
                f"{p}: the angle units of column {names[0]!r} are not given and not in the header; "
                "pass units='deg' or units='rad' (command line: --units deg|rad)"
            )
        units = cands[0]
    if units not in ("deg", "rad"):
        raise ValueError(f"units must be 'deg' or 'rad', got {units!r}")
    conv = np.radians if units == "deg" else (lambda x: x)
    phi = conv(vals[:, 0])
    th = conv(vals[:, 1]) if ith is not None else None
    if units == "rad":
        big = np.flatnonzero(np.abs(vals[:, 0][np.isfinite(vals[:, 0])]) > math.pi / 2)
        if big.size:
            raise ValueError(
                f"{p}: column {names[0]!r} reaches {np.nanmax(np.abs(vals[:, 0])):.4g}, more than 90° if read "
                "as radians; are the angles in degrees? (units='deg', --units deg)"
            )
    cols = {"time": table.name_of(it), "phi": names[0]}
    if ith is not None:
        cols["theta"] = names[1]
    sp = None
    if isp is not None:
        raw = table.values([isp])[:, 0]
        if derived:
            if np.all(np.isfinite(raw)) and np.all(np.isfinite(t_raw)) and np.all(np.diff(t_raw) > 0):
                sp = np.gradient(raw, t_raw)
                cols["speed"] = f"d/dt of {table.name_of(isp)!r}"
        else:
            sp = raw
            cols["speed"] = table.name_of(isp)
    return DecayRecord(
        t=t_raw,
        phi=phi,
        theta=th,
        name=name or p.stem,
        source=str(p),
        file_lines=table.file_lines,
        columns=cols,
        units=units,
        max_jitter=max_jitter,
        time_units=time_units,
        speed=sp,
        notes=tuple(notes),
    )


def as_records(records) -> list[DecayRecord]:
    """A list of records from one record or a sequence (``TypeError`` otherwise); names
    are made unique by appending ``#k``."""
    if isinstance(records, DecayRecord):
        out = [records]
    elif isinstance(records, Sequence) and all(isinstance(r, DecayRecord) for r in records) and records:
        out = list(records)
    else:
        raise TypeError("records must be a DecayRecord or a non-empty sequence of DecayRecord")
    seen: dict[str, int] = {}
    fixed = []
    for r in out:
        k = seen.get(r.name, 0)
        seen[r.name] = k + 1
        fixed.append(r if k == 0 else dataclasses.replace(r, name=f"{r.name}#{k + 1}"))
    return fixed
