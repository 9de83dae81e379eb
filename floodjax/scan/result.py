"""The result of a parameter scan (:class:`ScanResult`) and its one-file form."""

from __future__ import annotations

import dataclasses
import enum
from pathlib import Path
from typing import Optional

import numpy as np

from ..io import dumps, save_npz
from ..models.base import FailureReason
from ..status import Status


class FailureClass(enum.IntEnum):
    """The classes of failed scan points that :meth:`ScanResult.failure_classes` counts
    and the heat map marks (:func:`floodjax.plotting.plot_scan_heatmap`)."""

    #: the motion left the model's range of validity (``Status.LEFT_VALIDITY_RANGE``:
    #: e.g. a capsize), confirmed with finer steps
    LEFT_VALIDITY_RANGE = 1
    #: the fixed steps were too coarse: finer steps integrate the failed period
    #: (``FailureReason.STEP_TOO_COARSE``)
    STEP_TOO_COARSE = 2
    #: any other failure inside the range (a blow-up with finer steps too, a tangent, a
    #: quantity without a failure record)
    OTHER = 3


def failure_class(status, reason) -> np.ndarray:
    """The :class:`FailureClass` of each point (0 for healthy or not computed points)."""
    st = np.asarray(status)
    out = np.zeros(st.shape, np.int32)
    failed = (st != Status.SUCCESS) & (st != Status.NOT_COMPUTED)
    out[failed] = FailureClass.OTHER
    if reason is not None:
        out[failed & (np.asarray(reason) == FailureReason.STEP_TOO_COARSE)] = FailureClass.STEP_TOO_COARSE
    out[st == Status.LEFT_VALIDITY_RANGE] = FailureClass.LEFT_VALIDITY_RANGE
    return out

__all__ = ["ScanResult", "FORMAT", "FORMAT_VERSION", "CHUNK_FORMAT", "FailureClass"]

#: the format name of a scan's manifest and result file
FORMAT = "floodjax-scan"
#: the format name of a scan's chunk files
CHUNK_FORMAT = "floodjax-scan-chunk"
#: version 3: the per-point failure record (``failure_reason``, ``failure_period``,
#: ``failure_time``, ``failure_state``; the manifest's ``failures`` lists them) in the chunks
#: and the result file; version 2: chunks and result written through floodjax.io
#: (metadata, validated loads), still read (their points have no failure record);
#: version 1 (floodjax before the scan package) is refused with a message saying so
FORMAT_VERSION = 3
#: the oldest format version this floodjax reads
MIN_FORMAT_VERSION = 2
#: the per-point failure fields of a version-3 scan (name -> per-point shape, "n": the
#: state dimension) and their values at a healthy point
FAILURE_FIELDS = {"failure_reason": (), "failure_period": (), "failure_time": (), "failure_state": ("n",)}


@dataclasses.dataclass(frozen=True)
class ScanResult:
    """A finished (or partly finished) scan.

    - `values`: name -> array of shape ``shape + per-point shape`` (NaN where not
      computed or failed).
    - `status`: ``shape`` array of :class:`~floodjax.status.Status` codes
      (``NOT_COMPUTED`` for points of chunks not yet done).
    - `axes`: for a grid, ``[(y_name, y_values), (x_name, x_values)]`` (row axis first,
      matching ``shape = (len(y), len(x))``); for a batch, ``None``.
    - `points`: the varying parameters per point, name -> (N,) (flattened grid order).
    - `manifest`: the JSON manifest (settings, model, base parameters, timings).
    - `path`: the scan directory, if saved.
    - `failure`: the per-point failure record (format version 3; an empty dict for a
      quantity without one and for files of version 2): ``failure_reason`` (``shape``,
      a :class:`~floodjax.models.base.FailureReason` code, ``NONE`` at healthy points),
      ``failure_period`` (``shape``, the forcing period, 0-based and counted from the
      start of the point's run, in which it failed; −1: none), ``failure_time``
      (``shape``, the time [s] of the last valid state; NaN: none) and
      ``failure_state`` (``shape + (n,)``, that state). :meth:`failure_classes`
      counts the classes, :meth:`failure_message` says it in words.
    - `stats`: a dict: ``wall_time_s`` (this call, compilation included),
      ``n_points``, ``computed_points`` (by this call; the rest were loaded),
      ``n_chunks``, ``points_per_s``, ``n_steps_per_point`` (integration steps or map
      iterations per point), ``devices``, ``damaged_chunks`` (chunk files found damaged
      and recomputed or, when loading, left ``NOT_COMPUTED``). Empty for a loaded
      result file.
    """

    values: dict
    status: np.ndarray
    axes: Optional[list]
    points: dict
    manifest: dict
    path: Optional[Path] = None
    stats: dict = dataclasses.field(default_factory=dict)
    failure: dict = dataclasses.field(default_factory=dict)

    @property
    def shape(self) -> tuple:
        return tuple(self.status.shape)

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "lambda1" and "lambda1" not in self.values and "exponents" in self.values:
            return self.values["exponents"][..., 0]
        if name not in self.values:
            raise KeyError(f"no output {name!r}; outputs are {sorted(self.values)}")
        return self.values[name]

    @property
    def complete(self) -> bool:
        return not np.any(self.status == Status.NOT_COMPUTED)

    @property
    def n_failed(self) -> int:
        s = self.status
        return int(np.sum((s != Status.SUCCESS) & (s != Status.NOT_COMPUTED)))

    @property
    def failure_class(self) -> np.ndarray:
        """``shape`` array of :class:`FailureClass` codes (0: healthy or not computed)."""
        return failure_class(self.status, self.failure.get("failure_reason"))

    def failure_classes(self) -> dict:
        """{class name: number of points} of the failed points (:class:`FailureClass`;
        classes without points left out)."""
        fc = self.failure_class
        return {c.name: int(np.sum(fc == c)) for c in FailureClass if np.any(fc == c)}

    def failure_message(self, index) -> str:
        """Where, why and what to try for one failed point (`index`: a flat index in grid
        order, or a tuple index into ``shape``); '' for a healthy point or a scan without
        a failure record."""
        from ..lyapunov.failures import describe_failure

        if not self.failure:
            return ""
        idx = np.unravel_index(index, self.shape) if isinstance(index, (int, np.integer)) else tuple(index)
        reason = int(self.failure["failure_reason"][idx])
        if reason == FailureReason.NONE:
            return ""
        per_point = self.manifest.get("steps_per_period")
        steps = (int(np.asarray(per_point).reshape(self.shape)[idx]) if per_point is not None
                 else self.manifest.get("quantity", {}).get("options", {}).get("steps_per_period"))
        return describe_failure(reason, self.failure["failure_period"][idx], self.failure["failure_time"][idx],
                                self.failure["failure_state"][idx],
                                state_names=self.manifest.get("state_names", ()),
                                angle_states=self.manifest.get("angle_states", ()),
                                steps_per_period=steps if isinstance(steps, (int, np.integer)) else None)

    def save(self, file) -> Path:
        """Write everything to one ``.npz`` through :func:`floodjax.io.save_npz` (atomic
        and durable): ``value_<name>``, ``status``, ``point_<name>``,
        ``axis<i>_<name>``, the failure record (``failure_*``), the manifest as the file's JSON metadata, and the same JSON
        as a string array ``manifest`` (for readers of format version 1)."""
        arrays = {f"value_{k}": v for k, v in self.values.items()}
        arrays["status"] = self.status
        arrays.update(self.failure)
        for k, v in self.points.items():
            arrays[f"point_{k}"] = np.asarray(v)
        if self.axes is not None:
            for i, (name, vals) in enumerate(self.axes):
                arrays[f"axis{i}_{name}"] = np.asarray(vals)
        arrays["manifest"] = np.asarray(dumps(self.manifest))
        return save_npz(file, arrays, self.manifest, format=FORMAT, version=FORMAT_VERSION)


def assemble(results: dict, status: np.ndarray, shape, axes, pts, manifest, path, stats=None,
             failure=None) -> ScanResult:
    """A :class:`ScanResult` from flat (N, ...) arrays (`failure`: the flat failure record)."""
    vals = {k: v.reshape(tuple(shape) + v.shape[1:]) for k, v in results.items()}
    fail = {k: v.reshape(tuple(shape) + v.shape[1:]) for k, v in (failure or {}).items()}
    return ScanResult(values=vals, status=status.reshape(shape), axes=axes, points=pts, manifest=manifest,
                      path=None if path is None else Path(path), stats=dict(stats or {}), failure=fail)


def failure_shapes(n: int) -> dict:
    """{field: per-point shape} of the failure record for state dimension `n`."""
    return {k: tuple(n if d == "n" else d for d in v) for k, v in FAILURE_FIELDS.items()}


def empty_failure(N: int, n: int) -> dict:
    """The failure record of N healthy points."""
    return {"failure_reason": np.zeros(N, np.int32), "failure_period": np.full(N, -1, np.int32),
            "failure_time": np.full(N, np.nan), "failure_state": np.full((N, n), np.nan)}
