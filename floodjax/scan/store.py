"""The chunk store of a saved scan: one directory with

- ``manifest.json``: the settings, the axes, the output layout and a fingerprint of it
  all (:func:`floodjax.io.write_json`);
- ``chunks/chunk_NNNNN.npz``: each finished chunk (``index``, ``status`` and the outputs
  of its points, with the fingerprint and the chunk number as metadata), written the
  moment it is done (:func:`floodjax.io.save_npz`: atomic and durable);
- ``result.npz``: the assembled result (:meth:`ScanResult.save`);
- ``floodjax.lock`` while a process writes the scan (:func:`floodjax.io.lock_directory`:
  a second process on the same directory refuses, or waits with ``lock_wait``; the lock
  of a killed process is taken over with a warning).

Every file is plain numpy/JSON. Reads are validated (:func:`floodjax.io.load_npz`): a
damaged, truncated or foreign chunk is reported with a warning and computed again (when
resuming) or left ``NOT_COMPUTED`` (when loading), never a ``zipfile`` traceback.
"""

from __future__ import annotations

import shutil
import warnings
import zipfile
from pathlib import Path
from typing import NamedTuple, Optional, Union

import numpy as np

from ..io import FileFormatError, WriteError, load_npz, lock_directory, read_json, save_npz, write_json
from ..status import Status
from .result import (
    CHUNK_FORMAT,
    FAILURE_FIELDS,
    FORMAT,
    FORMAT_VERSION,
    MIN_FORMAT_VERSION,
    ScanResult,
    assemble,
    empty_failure,
    failure_shapes,
)

__all__ = ["ChunkLayout", "ChunkStore", "load_scan"]


class ChunkLayout(NamedTuple):
    """N points in `n_chunks` chunks of `lanes` lanes (the last one padded)."""

    n_points: int
    lanes: int
    n_chunks: int

    def bounds(self, c: int) -> tuple[int, int]:
        """The points [lo, hi) of chunk `c`."""
        lo = c * self.lanes
        return lo, min(self.n_points, lo + self.lanes)


def _version_ok(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and MIN_FORMAT_VERSION <= v <= FORMAT_VERSION


def _version_problem(v) -> str:
    if isinstance(v, int) and not isinstance(v, bool) and v < MIN_FORMAT_VERSION:
        return (
            f"is a scan of format version {v}, written by an earlier floodjax; this floodjax reads versions "
            f"{MIN_FORMAT_VERSION}–{FORMAT_VERSION} (its chunk files carry no metadata to validate). The files are plain numpy/JSON "
            "(numpy.load of result.npz and the chunks still reads them); to compute the scan again here, run it "
            "with overwrite=True"
        )
    return (f"has scan format version {v!r}; this floodjax reads versions {MIN_FORMAT_VERSION}–{FORMAT_VERSION} "
            "(upgrade floodjax)")


def read_manifest(path: Path) -> dict:
    """The manifest of the scan directory `path`, checked (format and version).

    **Raises** ``FileNotFoundError`` when there is none; :class:`~floodjax.io.FileFormatError`
    for a damaged manifest, another format, or another format version."""
    mfile = path / "manifest.json"
    manifest = read_json(mfile, format=FORMAT)
    if not _version_ok(manifest.get("version")):
        raise FileFormatError(mfile, _version_problem(manifest.get("version")))
    problem = _manifest_problem(manifest)
    if problem:
        raise FileFormatError(mfile, f"is damaged or incomplete: {problem}")
    return manifest


def _is_count(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and v >= 1


def _manifest_problem(m: dict) -> str:
    """What is wrong with the layout entries of a manifest ('' when nothing)."""
    if not isinstance(m.get("fingerprint"), str):
        return "no fingerprint"
    for k in ("n_points", "chunk_size", "n_chunks"):
        if not _is_count(m.get(k)):
            return f"{k!r} is {m.get(k)!r}, not an integer >= 1"
    if m["n_chunks"] != -(-m["n_points"] // m["chunk_size"]):
        return f"n_chunks {m['n_chunks']} does not fit n_points {m['n_points']} in chunks of {m['chunk_size']}"
    shape = m.get("shape")
    if not (isinstance(shape, list) and shape and all(_is_count(v) for v in shape)
            and int(np.prod(shape)) == m["n_points"]):
        return f"shape {shape!r} does not hold n_points {m['n_points']}"
    outs = m.get("outputs")
    if not (isinstance(outs, dict) and outs
            and all(isinstance(v, list) and all(_is_count(d) for d in v) for v in outs.values())):
        return f"outputs {outs!r} are not a {{name: shape}} table"
    grid, pts = m.get("grid"), m.get("points")
    if grid is not None:
        if not (isinstance(grid, list) and len(grid) == 2
                and all(isinstance(a, dict) and isinstance(a.get("name"), str) and isinstance(a.get("values"), list)
                        for a in grid)
                and [len(a["values"]) for a in grid] == list(shape)):
            return "the grid axes do not match the shape"
    elif not (isinstance(pts, dict) and pts and all(isinstance(v, list) and len(v) == m["n_points"]
                                                     for v in pts.values())):
        return "neither grid axes nor a points table of n_points entries"
    return ""


def failure_fields(manifest: dict) -> dict:
    """{field: per-point shape} of the failure record a scan's chunks hold (format
    version 3 with the manifest's ``failures`` entry; else empty)."""
    if not manifest.get("failures"):
        return {}
    return {k: v for k, v in failure_shapes(len(manifest.get("state_names", []))).items() if k in FAILURE_FIELDS}


def _chunk_file(path: Path, c: int) -> Path:
    return path / "chunks" / f"chunk_{c:05d}.npz"


def read_chunk(file: Path, manifest: dict, c: int, layout: ChunkLayout, outputs: dict) -> dict:
    """The arrays of chunk `c`, validated against the manifest (fingerprint, chunk
    number, point indices, output shapes); :class:`~floodjax.io.FileFormatError` if
    anything does not match."""
    fails = failure_fields(manifest)
    meta, z = load_npz(file, format=CHUNK_FORMAT, max_version=FORMAT_VERSION,
                       required=("index", "status", *outputs, *fails))
    if meta.get("fingerprint") != manifest["fingerprint"]:
        raise FileFormatError(file, f"belongs to another scan (fingerprint {meta.get('fingerprint')!r})")
    if meta.get("chunk") != c:
        raise FileFormatError(file, f"holds chunk {meta.get('chunk')!r}, expected {c}")
    lo, hi = layout.bounds(c)
    if z["index"].shape != (hi - lo,) or not np.array_equal(z["index"], np.arange(lo, hi)):
        raise FileFormatError(file, f"does not hold the points {lo}..{hi - 1} of chunk {c}")
    for k, shp in {**outputs, **fails}.items():
        if z[k].shape != (hi - lo,) + tuple(shp):
            raise FileFormatError(file, f"output {k!r} has shape {z[k].shape}, expected {(hi - lo,) + tuple(shp)}")
    if z["status"].shape != (hi - lo,):
        raise FileFormatError(file, f"status has shape {z['status'].shape}, expected {(hi - lo,)}")
    return z


def _read_chunks(path: Path, manifest: dict, layout: ChunkLayout, outputs: dict, action: str):
    """(finished chunks c -> arrays, damaged chunk numbers), warning once per damaged chunk."""
    done, damaged = {}, []
    for c in range(layout.n_chunks):
        f = _chunk_file(path, c)
        if not f.exists():
            continue
        try:
            done[c] = read_chunk(f, manifest, c, layout, outputs)
        except FileFormatError as e:
            damaged.append(c)
            warnings.warn(f"scan chunk {c} is damaged ({e}); {action}", RuntimeWarning, stacklevel=4)
    return done, damaged


def _remove_partial_writes(path: Path) -> None:
    """Remove the temporary files of writes that never finished (``.NAME.PID.tmp`` of
    :func:`floodjax.io.atomic_write_bytes`, left by a killed process). Called with the
    directory lock held, so no live writer owns them."""
    for folder in (path, path / "chunks"):
        for f in folder.glob(".*.tmp") if folder.is_dir() else ():
            if f.name.startswith((".manifest.json.", ".result.npz.", ".chunk_")):
                f.unlink(missing_ok=True)


class ChunkStore:
    """The files of one saved scan (see the module docstring). Only the writer process
    (process 0) writes; every process reads the same directory."""

    def __init__(self, path: Path, manifest: dict, layout: ChunkLayout, outputs: dict, writer: bool, lock=None):
        self.path = Path(path)
        self.manifest = manifest
        self.layout = layout
        self.outputs = outputs
        self.writer = writer
        self.lock = lock

    @classmethod
    def open(cls, path, manifest: dict, layout: ChunkLayout, outputs: dict, *, overwrite: bool,
             writer: bool, lock_wait: float = 0.0) -> "ChunkStore":
        """Open (or create) the scan directory `path` for the scan `manifest`; the writer
        locks it first (:func:`floodjax.io.lock_directory`, waiting up to `lock_wait`
        seconds for another process's lock). Call :meth:`close` when done.

        **Raises** :class:`~floodjax.io.LockError` when another live process writes
        `path`; ``ValueError`` when `path` holds a different scan and
        :class:`~floodjax.io.FileFormatError` when it holds a damaged manifest or one of
        another format version, unless `overwrite`, which removes the old scan."""
        path = Path(path)
        lock = lock_directory(path, wait=lock_wait) if writer else None
        try:
            return cls._open(path, manifest, layout, outputs, overwrite=overwrite, writer=writer, lock=lock)
        except BaseException:
            if lock is not None:
                lock.release()
            raise

    @classmethod
    def _open(cls, path, manifest, layout, outputs, *, overwrite, writer, lock) -> "ChunkStore":
        mfile = path / "manifest.json"
        if writer:
            _remove_partial_writes(path)
        if mfile.exists() and not overwrite:
            old = read_manifest(path)
            if old.get("fingerprint") != manifest["fingerprint"]:
                raise ValueError(
                    f"{path} holds a different scan (fingerprint {old.get('fingerprint')} != "
                    f"{manifest['fingerprint']}); use another path, or overwrite=True to replace it"
                )
            manifest = dict(manifest, created=old.get("created"))
        elif mfile.exists() and writer:
            shutil.rmtree(path / "chunks", ignore_errors=True)
            for f in ("result.npz", "manifest.json"):
                (path / f).unlink(missing_ok=True)
        store = cls(path, manifest, layout, outputs, writer, lock)
        if writer:
            (path / "chunks").mkdir(parents=True, exist_ok=True)
            write_json(mfile, manifest)
        return store

    def finished_chunks(self):
        """(chunks c -> arrays, damaged chunk numbers) of this scan already on disk; a
        damaged chunk is reported with a ``RuntimeWarning`` and will be computed again."""
        return _read_chunks(self.path, self.manifest, self.layout, self.outputs, "computing it again")

    def save_chunk(self, c: int, data: dict) -> None:
        """Write chunk `c` (atomic and durable) and refresh the lock.

        **Raises** :class:`~floodjax.io.WriteError` (e.g. a full disk), saying that the
        chunks written before are intact and that a rerun resumes from them."""
        if self.writer:
            try:
                save_npz(_chunk_file(self.path, c), data, {"fingerprint": self.manifest["fingerprint"], "chunk": c},
                         format=CHUNK_FORMAT, version=FORMAT_VERSION)
            except WriteError as e:
                raise WriteError(e.errno, f"scan chunk {c} was not saved: {e.strerror}. The chunks saved before "
                                 f"are intact; rerunning the same scan resumes from them") from e
            if self.lock is not None:
                self.lock.refresh()

    def finish(self, result: ScanResult) -> None:
        """Write the final manifest (with the timings) and ``result.npz``."""
        if self.writer:
            write_json(self.path / "manifest.json", result.manifest)
            result.save(self.path / "result.npz")

    def close(self) -> None:
        """Release the directory lock (safe to call twice)."""
        if self.lock is not None:
            self.lock.release()


# ============================================================================ loading
def _load_result_file(file: Path) -> ScanResult:
    try:
        manifest, z = load_npz(file, format=FORMAT, max_version=FORMAT_VERSION, required=("status",))
    except FileFormatError:
        if _is_version1_result(file):
            raise FileFormatError(file, _version_problem(1)) from None
        raise
    if not _version_ok(manifest.get("version")):
        raise FileFormatError(file, _version_problem(manifest.get("version")))
    values = {k[len("value_"):]: v for k, v in z.items() if k.startswith("value_")}
    pts = {k[len("point_"):]: v for k, v in z.items() if k.startswith("point_")}
    fails = failure_fields(manifest)
    missing = [k for k in fails if k not in z]
    if missing:
        raise FileFormatError(file, f"has no {', '.join(missing)} (its manifest lists a failure record)")
    failure = {k: z[k] for k in fails}
    axes = None if manifest.get("grid") is None else [(a["name"], np.asarray(a["values"])) for a in manifest["grid"]]
    return ScanResult(values, z["status"], axes, pts, manifest, file.parent, failure=failure)


def _is_version1_result(file: Path) -> bool:
    """A result file of format version 1: a zip with a ``manifest`` member and no metadata
    (only to word the error message; nothing is read from it)."""
    try:
        with zipfile.ZipFile(file) as zf:
            names = set(zf.namelist())
    except (zipfile.BadZipFile, OSError):
        return False
    return "manifest.npy" in names and "metadata.npy" not in names


def grid_points(axes) -> dict:
    """The per-point values of a grid [(y, yv), (x, xv)], flattened row-major."""
    (yn, yv), (xn, xv) = axes
    X, Y = np.meshgrid(xv, yv)
    return {xn: X.ravel(), yn: Y.ravel()}


def chunk_order(manifest: dict) -> Optional[np.ndarray]:
    """The order of the points in the chunks (grid index of the i-th chunked point) of a
    scan with per-point steps per period (the points sorted by them, stably), else
    ``None`` (grid order)."""
    steps = manifest.get("steps_per_period")
    return None if steps is None else np.argsort(np.asarray(steps), kind="stable")


def load_scan(path: Union[str, Path]) -> ScanResult:
    """Load a saved scan: a scan directory (finished or not: chunks not yet computed, or
    damaged, have status ``NOT_COMPUTED``) or a ``result.npz`` file.

    **Raises** ``FileNotFoundError`` (nothing there), ``ValueError`` (a folder that is not
    a scan) and :class:`~floodjax.io.FileFormatError` (a damaged manifest or result file,
    or a scan of another format version, e.g. one written by floodjax before the scan
    package: the message says how to read or recompute it).
    """
    path = Path(path)
    if path.is_file():
        return _load_result_file(path)
    if not (path / "manifest.json").exists():
        if not path.exists():
            raise FileNotFoundError(f"no such scan: {path}")
        raise ValueError(f"{path} is not a floodjax scan (no manifest.json)")
    manifest = read_manifest(path)
    rfile = path / "result.npz"
    if rfile.exists():
        try:
            res = _load_result_file(rfile)
        except FileFormatError as e:
            warnings.warn(f"{e}; assembling the scan from its chunks", RuntimeWarning, stacklevel=2)
        else:
            if res.manifest.get("fingerprint") == manifest.get("fingerprint"):
                return res
    shape = tuple(manifest["shape"])
    layout = ChunkLayout(manifest["n_points"], manifest["chunk_size"], manifest["n_chunks"])
    outputs = {k: tuple(v) for k, v in manifest["outputs"].items()}
    results = {k: np.full((layout.n_points,) + s, np.nan) for k, s in outputs.items()}
    status = np.full((layout.n_points,), int(Status.NOT_COMPUTED), dtype=np.int32)
    fails = failure_fields(manifest)
    failure = empty_failure(layout.n_points, len(manifest.get("state_names", []))) if fails else {}
    done, damaged = _read_chunks(path, manifest, layout, outputs, "its points are left NOT_COMPUTED")
    for c, z in done.items():
        lo, hi = layout.bounds(c)
        for k in outputs:
            results[k][lo:hi] = z[k]
        for k in fails:
            failure[k][lo:hi] = z[k]
        status[lo:hi] = z["status"]
    order = chunk_order(manifest)
    if order is not None:  # chunks hold the points sorted by their steps per period
        inv = np.argsort(order)
        results = {k: v[inv] for k, v in results.items()}
        failure = {k: v[inv] for k, v in failure.items()}
        status = status[inv]
    if manifest.get("grid") is not None:
        axes = [(a["name"], np.asarray(a["values"])) for a in manifest["grid"]]
        pts = grid_points(axes)
    else:
        axes = None
        pts = {k: np.asarray(v) for k, v in manifest["points"].items()}
    return assemble(results, status, shape, axes, pts, manifest, path, {"damaged_chunks": damaged}, failure)
