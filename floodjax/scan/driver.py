"""The scan driver: :func:`parameter_scan` (check the input, lay out the chunks, run the
compiled kernel chunk by chunk, save and assemble)."""

from __future__ import annotations

import hashlib
import math
import sys
import time
from pathlib import Path
from typing import Callable, Optional, Sequence, Union

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike

from ..compilation_cache import filter_jit_with_options
from ..io import LockError, dumps
from ..lyapunov.flow_kernel import default_state
from ..models.base import AbstractFlowModel, AbstractMapModel, AbstractParams, as_real_array
from ..status import FloodjaxError, Status
from .quantities import ScanQuantity, make_quantity
from ..lyapunov.failures import explain_lane_failures
from .result import FAILURE_FIELDS, FORMAT, FORMAT_VERSION, ScanResult, assemble, empty_failure
from .sharding import agree_on_done, any_process, broadcast_from_writer, check_devices, gather, is_writer, make_mesh, put
from .store import ChunkLayout, ChunkStore, chunk_order

__all__ = ["parameter_scan"]

#: points of the default grid axes (x, y) inside the model's parameter_window
DEFAULT_GRID_POINTS = (26, 17)


# ============================================================================ input
def _grid_points(x, y):
    (xn, xv), (yn, yv) = x, y
    xv = np.asarray(xv, dtype=np.float64).ravel()
    yv = np.asarray(yv, dtype=np.float64).ravel()
    if xn == yn:
        raise ValueError(f"the two grid axes must be different parameters, got {xn!r} twice")
    for n, v in ((xn, xv), (yn, yv)):
        if v.size < 1:
            raise ValueError(f"the grid axis {n!r} has no values (each axis needs at least one)")
    X, Y = np.meshgrid(xv, yv)  # (ny, nx)
    return {xn: X.ravel(), yn: Y.ravel()}, [(yn, yv), (xn, xv)], (yv.size, xv.size)


def default_axis(model, role: str, n: int):
    """The default grid axis `role` ("x": the forcing frequency, "y": the forcing
    amplitude) at `n` points, from the model's parameter names and its
    parameter_window; ``ValueError`` for a model that declares none."""
    name = None
    if isinstance(model, AbstractFlowModel):
        name = model.frequency_parameter if role == "x" else model.amplitude_parameter
    window = model.parameter_window if isinstance(model, AbstractFlowModel) else {}
    if name is None or name not in window:
        raise ValueError(
            f"give both grid axes x and y (or points): {type(model).__name__} declares no default scan window "
            f"for its {'forcing frequency' if role == 'x' else 'forcing amplitude'} (parameter_window)"
        )
    lo, hi = window[name]
    return name, np.linspace(lo, hi, n)


def _scan_points(model, base, x, y, points):
    """(per-point values name -> (N,), axes or None, shape) of a grid or a batch."""
    if points is not None:
        if not isinstance(points, dict) or not points:
            raise ValueError("points must be a non-empty dict {parameter name: values}")
        pts = {k: np.asarray(v, dtype=np.float64).ravel() for k, v in points.items()}
        lens = {v.size for v in pts.values()}
        if len(lens) != 1 or 0 in lens:
            raise ValueError(f"all entries of points must have the same non-zero length, got {sorted(lens)}")
        axes, shape = None, (lens.pop(),)
    else:
        x = default_axis(model, "x", DEFAULT_GRID_POINTS[0]) if x is None else x
        y = default_axis(model, "y", DEFAULT_GRID_POINTS[1]) if y is None else y
        pts, axes, shape = _grid_points(x, y)
    names = type(base).names()
    for k in pts:
        if k not in names:
            raise ValueError(f"unknown parameter {k!r} for {type(base).__name__}; known parameters: {', '.join(names)}")
    model.validate(base.replace(**pts))
    return pts, axes, shape


def _initial_states(model, base, u0, N: int):
    """(u0 (n,) shared or None, u0 (N, n) per point or None)."""
    n = model.n_state
    if u0 is None:
        u0 = default_state(model, base) if isinstance(model, AbstractFlowModel) else np.zeros(n)
    u0 = as_real_array(u0, "u0")
    if not np.all(np.isfinite(u0)):
        raise ValueError("u0 must be finite")
    if u0.shape == (n,):
        return u0, None
    if u0.shape == (N, n):
        return None, u0
    raise ValueError(f"u0 must have shape ({n},) or ({N}, {n}), got {u0.shape}")


def _layout(N: int, chunk_size: Optional[int], devices) -> ChunkLayout:
    n_dev = len(devices)
    if chunk_size is None:
        chunk_size = n_dev * (256 if devices[0].platform == "cpu" else 16384)
    lanes = int(math.ceil(min(chunk_size, N) / n_dev) * n_dev)
    return ChunkLayout(N, lanes, int(math.ceil(N / lanes)))


def _config(model, base, axes, pts, shape, quantity, u0_shared, u0_all, layout, outputs, steps=None,
            failures: bool = False) -> dict:
    """The scan's configuration: what the fingerprint covers."""
    u0 = u0_shared if u0_all is None else u0_all
    extra = {} if steps is None else {"steps_per_period": steps.tolist()}
    if failures:
        extra["failures"] = list(FAILURE_FIELDS)
    return {**extra,
        "format": FORMAT,
        "version": FORMAT_VERSION,
        "model": type(model).__name__,
        "state_names": list(model.state_names),
        "angle_states": list(model.angle_states) if isinstance(model, AbstractFlowModel) else [],
        "base_params": base.to_dict(),
        "grid": None if axes is None else [{"name": a, "values": np.asarray(v).tolist()} for a, v in axes],
        "points": None if axes is not None else {k: v.tolist() for k, v in pts.items()},
        "shape": list(shape),
        "quantity": quantity.describe(),
        "u0": u0.tolist(),
        "chunk_size": layout.lanes,
        "n_points": layout.n_points,
        "n_chunks": layout.n_chunks,
        "outputs": {k: list(v) for k, v in outputs.items()},
    }


def _fingerprint(cfg: dict) -> str:
    return hashlib.sha256(dumps(cfg, sort_keys=True).encode()).hexdigest()[:16]


# ============================================================================ progress
def _fmt_time(s: float) -> str:
    if not math.isfinite(s):
        return "?"
    if s < 90:
        return f"{s:.0f} s"
    if s < 5400:
        return f"{s / 60:.1f} min"
    return f"{s / 3600:.1f} h"


class _Progress:
    """A one-line progress bar on stderr."""

    def __init__(self, total: int, enabled: bool, stream=None):
        self.total, self.enabled = total, enabled
        self.stream = stream or sys.stderr

    def update(self, done: int, computed: int, elapsed: float):
        if not self.enabled:
            return
        frac = done / max(self.total, 1)
        rate = computed / elapsed if elapsed > 0 else float("nan")
        eta = (self.total - done) / rate if rate and rate > 0 else float("nan")
        bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
        self.stream.write(f"\rscan [{bar}] {done}/{self.total} points  {rate:,.0f} pts/s  ETA {_fmt_time(eta)}   ")
        if done >= self.total:
            self.stream.write("\n")
        self.stream.flush()


# ============================================================================ kernel
class _Kernel(eqx.Module):
    model: object
    quantity: ScanQuantity
    steps: Optional[jnp.ndarray] = None  # this chunk's steps per period (traced: no recompilation)

    def __call__(self, params, u0):
        if self.steps is None:
            return self.quantity.kernel(self.model, params, u0)
        return self.quantity.kernel_at_steps(self.model, params, u0, self.steps)


def _check_steps(steps, quantity, model, N: int) -> Optional[np.ndarray]:
    """The per-point steps per period (N,) int, or ``None``."""
    if steps is None:
        return None
    if not (quantity.variable_steps and isinstance(model, AbstractFlowModel)):
        raise ValueError(f"steps_per_period per point needs a flow model and a fixed-step Lyapunov quantity "
                         f"(lambda1, spectrum), got {type(model).__name__} and {type(quantity).__name__}")
    a = np.asarray(steps)
    if a.ndim == 0:
        a = np.full(N, a)
    if a.shape != (N,) or not np.issubdtype(a.dtype, np.integer) or np.any(a < 1):
        raise ValueError(f"steps_per_period must be an integer >= 1 or {N} of them (one per point), "
                         f"got shape {a.shape} and dtype {a.dtype}")
    return a.astype(np.int64)


def _call_kernel(kernel, params, u0):
    return kernel(params, u0)


def _kernel_runner(quantity: ScanQuantity, model, n: int):
    """The jitted chunk runner, with the quantity's XLA compile options
    (:meth:`ScanQuantity.compiler_options`)."""
    return filter_jit_with_options(_call_kernel, quantity.compiler_options(model, n))


class _Chunks:
    """The host-side chunk data of one run: builds each chunk's lane inputs and collects
    its outputs into flat (N, ...) arrays."""

    def __init__(self, layout: ChunkLayout, pts: dict, u0_shared, u0_all, outputs: dict, mesh, model=None,
                 base=None, failures: bool = False):
        self.layout, self.pts, self.outputs, self.mesh = layout, pts, outputs, mesh
        self.u0_shared, self.u0_all = u0_shared, u0_all
        self.model, self.base = model, base
        N = layout.n_points
        self.results = {k: np.full((N,) + tuple(s), np.nan) for k, s in outputs.items()}
        self.status = np.full((N,), int(Status.NOT_COMPUTED), dtype=np.int32)
        self.failure = empty_failure(N, model.n_state) if failures else {}

    def inputs(self, c: int, base: AbstractParams):
        """(parameters, states (n, lanes)) of chunk `c`, padded with copies of the last
        point, on the mesh when there is one."""
        lo = c * self.layout.lanes
        idx = np.minimum(np.arange(lo, lo + self.layout.lanes), self.layout.n_points - 1)
        pvals = {k: v[idx] for k, v in self.pts.items()}
        if self.u0_all is None:
            ub = np.broadcast_to(self.u0_shared[:, None], (self.u0_shared.size, self.layout.lanes))
        else:
            ub = self.u0_all[idx].T
        if self.mesh is not None:
            pvals = {k: put(v, self.mesh) for k, v in pvals.items()}
            ub = put(np.ascontiguousarray(ub), self.mesh)
        else:
            pvals = {k: jnp.asarray(v) for k, v in pvals.items()}
            ub = jnp.asarray(ub)
        return base.replace(**pvals), ub

    def collect(self, c: int, out: dict, system=None) -> dict:
        """The chunk's outputs as host arrays (points first, padding dropped), stored."""
        lo, hi = self.layout.bounds(c)
        data = {k: np.moveaxis(gather(out[k]), -1, 0)[: hi - lo] for k in self.outputs}
        data["status"] = gather(out["status"]).astype(np.int32)[: hi - lo]
        data["index"] = np.arange(lo, hi)
        if self.failure:
            period = gather(out["failure"]["period"])[: hi - lo]
            start = gather(out["failure"]["start"])[:, : hi - lo]

            def params_of(i):
                return self.base.replace(**{k: float(v[lo + i]) for k, v in self.pts.items()})

            pnp = jax.tree_util.tree_map(np.asarray, self.base.replace(**{k: v[lo:hi] for k, v in self.pts.items()}))
            data.update(explain_lane_failures(system, self.model, pnp, params_of, data["status"], period, start))
        self.put(c, data)
        return data

    def put(self, c: int, data: dict) -> None:
        lo, hi = self.layout.bounds(c)
        for k in self.outputs:
            self.results[k][lo:hi] = data[k][: hi - lo]
        for k in self.failure:
            self.failure[k][lo:hi] = data[k][: hi - lo]
        self.status[lo:hi] = data["status"][: hi - lo]


def _raise_on_failures(res: ScanResult, model) -> None:
    st = res.status.ravel()
    bad = np.nonzero((st != Status.SUCCESS) & (st != Status.NOT_COMPUTED))[0]
    if bad.size:
        i = int(bad[0])
        where = ", ".join(f"{k}={float(v[i]):g}" for k, v in res.points.items())
        why = res.failure_message(i)
        classes = ", ".join(f"{v} {k}" for k, v in res.failure_classes().items())
        raise FloodjaxError(st[i], f"parameter_scan({type(model).__name__}): {bad.size} of {st.size} points "
                                   f"failed, the first at {where} (classes: {classes}" + (f"; {why})" if why else ")"))


# ============================================================================ scan
def parameter_scan(
    model: Union[AbstractFlowModel, AbstractMapModel],
    params: Optional[AbstractParams] = None,
    *,
    x: Optional[tuple] = None,
    y: Optional[tuple] = None,
    points: Optional[dict] = None,
    quantity: Union[str, ScanQuantity] = "lambda1",
    u0: Optional[ArrayLike] = None,
    chunk_size: Optional[int] = None,
    path: Union[str, Path, None] = None,
    resume: bool = True,
    overwrite: bool = False,
    progress: bool = True,
    callback: Optional[Callable[[dict], None]] = None,
    devices: Optional[Sequence] = None,
    throw: bool = False,
    lock_wait: float = 0.0,
    steps_per_period: Optional[ArrayLike] = None,
) -> ScanResult:
    """Evaluate a per-point quantity over a parameter grid or a batch of parameter sets.

    **Arguments**

    - `model`, `params`: the model and its base parameters (default: the model's).
    - `x`, `y`: grid axes as ``(name, values)``; the result has shape
      ``(len(y_values), len(x_values))`` (rows: y). An axis not given is taken from the
      model: x its forcing frequency (``model.frequency_parameter``), y its forcing
      amplitude (``model.amplitude_parameter``), each at 26 (x) and 17 (y) points over
      ``model.parameter_window`` (for the flooded ship Ω from 2 to 4.5 rad/s and A1 from
      0 to 0.8 s⁻², the plane of the paper's Figs. 10–12).
    - `points`: instead of a grid, a batch: ``{name: values}`` with equal lengths N (a
      plain list of parameter sets; `x`, `y` are then ignored).
    - `quantity`: ``"lambda1"`` (default), ``"spectrum"``, ``"spread"``, ``"period"``
      or a :class:`~floodjax.scan.ScanQuantity` (e.g.
      ``Spectrum(LyapunovOptions(n_average=1000))``).
    - `u0`: initial state (n,) for every point or (N, n) per point (default: the flow
      model's rest state, e.g. the static heel of the flooded ship; zeros for a map).
    - `chunk_size`: lanes per compiled call (memory and cache size; every chunk has this
      size, the last one is padded). Default: 256 per device on a CPU (the working set
      then stays in the L2 cache: measured 1.7x faster per spectrum than 1024 lanes on
      the development machine), 16384 per device on an accelerator.
    - `path`: a directory to save to chunk by chunk (``None``: in memory only).
    - `resume`: with `path`, load finished chunks of the same scan and compute only the
      rest (a damaged chunk file is reported with a ``RuntimeWarning`` and computed
      again); `overwrite`: discard an existing scan at `path` instead.
    - `progress`: a progress bar on stderr; `callback(info)`: called after every chunk
      with a dict (``chunk``, ``n_chunks``, ``done_points``, ``n_points``,
      ``elapsed_s``); an exception raised there stops the scan after that chunk was
      saved (so a rerun resumes); in a distributed scan an exception on any one
      process stops every process after that chunk (the others raise a
      ``RuntimeError`` naming it).
    - `devices`: the devices to shard each chunk over (default: all local devices; pass
      ``jax.devices()`` after ``jax.distributed.initialize()`` for all hosts: every
      process then runs the same call and gets the whole result, and process 0 alone
      reads and writes `path`; see docs/lyapunov.md, "Several hosts").
    - `throw`: raise :class:`~floodjax.status.FloodjaxError` after the scan (saved and
      complete) if any point failed, naming how many and the first one.
    - `lock_wait`: with `path`, seconds to wait when another process is writing the
      same directory (its lock file ``floodjax.lock``; 0: refuse at once,
      ``math.inf``: wait). A lock left by a killed process is taken over with a
      ``RuntimeWarning`` (:func:`floodjax.io.lock_directory`).
    - `steps_per_period`: fixed steps per forcing period per point, (N,) integers in
      grid order (flattened, rows: y), for the fixed-step Lyapunov quantities of flows
      (``"lambda1"``, ``"spectrum"``), e.g. a constant step h across the frequency axis
      (:meth:`floodjax.BoxShip.crossing_steps_per_period`, what ``floodjax scan`` uses
      for the box ship). The
      points are sorted by it into the chunks and each chunk runs at the most its
      points ask for: one compilation (the options' ``steps_per_period`` becomes the
      largest value, the compiled bound; a chunk's count is a traced number, and the
      unused steps are skipped). ``None`` (default): the options' value everywhere.

    **Returns** a :class:`~floodjax.scan.ScanResult`.

    **Raises** ``ValueError``/``TypeError`` for bad input (unknown parameter names,
    values out of range, a different scan already at `path`, `devices` spanning some
    but not all processes),
    :class:`~floodjax.io.FileFormatError` (a damaged manifest at `path`, or a scan of
    another format version there) and :class:`~floodjax.io.LockError` (another live
    process writes `path`), before compiling; :class:`~floodjax.io.WriteError` when a
    chunk cannot be written (a full disk: the chunks saved before are intact).
    """
    if not isinstance(model, (AbstractFlowModel, AbstractMapModel)):
        raise TypeError(f"model must be a floodjax model, got {type(model).__name__}")
    base = model.default_params() if params is None else params
    model.validate(base)
    if isinstance(quantity, str):
        quantity = make_quantity(quantity)
    if not isinstance(quantity, ScanQuantity):
        raise TypeError(f"quantity must be a name or a ScanQuantity, got {type(quantity).__name__}")
    if chunk_size is not None and not (isinstance(chunk_size, (int, np.integer)) and chunk_size >= 1):
        raise ValueError(f"chunk_size must be an integer >= 1, got {chunk_size!r}")
    pts, axes, shape = _scan_points(model, base, x, y, points)
    N = int(np.prod(shape))
    u0_shared, u0_all = _initial_states(model, base, u0, N)
    steps = _check_steps(steps_per_period, quantity, model, N)
    pts_grid = pts
    if steps is not None:
        # points sorted by their step count: each chunk then runs at about its points' count
        order = chunk_order({"steps_per_period": steps})
        pts = {k: v[order] for k, v in pts.items()}
        u0_all = None if u0_all is None else u0_all[order]
        quantity = quantity.with_max_steps(int(steps.max()))
    outputs = quantity.outputs(model.n_state)
    devices = list(jax.local_devices() if devices is None else devices)
    distributed = check_devices(devices)
    layout = _layout(N, chunk_size, devices)
    failures = quantity.records_failures and isinstance(model, AbstractFlowModel)
    cfg = _config(model, base, axes, pts_grid, shape, quantity, u0_shared, u0_all, layout, outputs, steps, failures)
    manifest = dict(cfg, fingerprint=_fingerprint(cfg), created=time.strftime("%Y-%m-%dT%H:%M:%S"))

    writer = is_writer() or not distributed
    store = None
    chunks = _Chunks(layout, pts, u0_shared, u0_all, outputs, make_mesh(devices) if len(devices) > 1 else None,
                     model, base, failures)
    done, damaged = {}, []
    if path is not None:
        # in a distributed scan process 0 alone opens, reads and writes the directory
        # (it need not be visible to the others) and tells them whether that worked
        problem = None
        if writer:
            try:
                store = ChunkStore.open(path, manifest, layout, outputs, overwrite=overwrite, writer=True,
                                        lock_wait=lock_wait)
                manifest = store.manifest
                if resume and not overwrite:
                    done, damaged = store.finished_chunks()
            except (ValueError, OSError, LockError) as e:  # FileFormatError is a ValueError
                problem = e
                if store is not None:  # opened (and locked), then its chunks could not be read
                    store.close()
                    store = None
        if distributed and broadcast_from_writer(np.array(problem is not None, dtype=np.int32)):
            if problem is not None:
                raise problem
            raise RuntimeError(f"parameter_scan: process 0 could not open the scan at {path} (see its error)")
        if problem is not None:
            raise problem
    try:
        for c, data in done.items():
            chunks.put(c, data)
        skip = agree_on_done(set(done), layout.n_chunks, distributed)
        if distributed and skip:  # process 0's finished chunks, on every process
            chunks.results, chunks.status, chunks.failure = broadcast_from_writer(
                (chunks.results, chunks.status, chunks.failure))

        kernel = _Kernel(model, quantity)
        sorted_steps = None if steps is None else steps[order]
        runner = _kernel_runner(quantity, model, model.n_state)
        bar = _Progress(N, progress and writer)
        done_points = sum(layout.bounds(c)[1] - layout.bounds(c)[0] for c in skip)
        t_start = time.perf_counter()
        computed = 0
        bar.update(done_points, 0, 0.0)
        for c in range(layout.n_chunks):
            if c in skip:
                continue
            if sorted_steps is not None:
                lo, hi = layout.bounds(c)
                kernel = _Kernel(model, quantity, jnp.asarray(int(sorted_steps[lo:hi].max()), jnp.int32))
            system = None
            if failures:
                system = quantity.lane_integrator(model, None if kernel.steps is None else kernel.steps)
            data = chunks.collect(c, runner(kernel, *chunks.inputs(c, base)), system)
            if store is not None:
                store.save_chunk(c, data)
            lo, hi = layout.bounds(c)
            done_points += hi - lo
            computed += hi - lo
            elapsed = time.perf_counter() - t_start
            bar.update(done_points, computed, elapsed)
            if callback is not None:
                info = {"chunk": c, "n_chunks": layout.n_chunks, "done_points": done_points, "n_points": N,
                        "elapsed_s": elapsed}
                if not distributed:
                    callback(info)
                    continue
                # a callback that raises on one process stops every process after this chunk
                try:
                    callback(info)
                    stop = None
                except Exception as e:
                    stop = e
                raised = any_process(stop is not None)
                if stop is not None:
                    raise stop
                if raised.any():
                    raise RuntimeError(f"parameter_scan stopped after chunk {c}: the callback raised on process(es) "
                                       f"{np.nonzero(raised)[0].tolist()}; run the scan again to resume")
        elapsed = time.perf_counter() - t_start
        pps = computed / elapsed if elapsed > 0 and computed else None
        manifest = dict(manifest, timing={"computed_points": computed, "elapsed_s": elapsed, "points_per_s": pps,
                                          "devices": [str(d) for d in devices]})
        stats = {"wall_time_s": elapsed, "n_points": N, "computed_points": computed, "n_chunks": layout.n_chunks,
                 "points_per_s": pps, "n_steps_per_point": quantity.n_steps(model),
                 "devices": [str(d) for d in devices], "damaged_chunks": damaged}
        results, status, failure = chunks.results, chunks.status, chunks.failure
        if steps is not None:  # back to grid order
            inv = np.argsort(order)
            results = {k: v[inv] for k, v in results.items()}
            failure = {k: v[inv] for k, v in failure.items()}
            status = status[inv]
            per_chunk = [int(sorted_steps[slice(*layout.bounds(c))].max()) for c in range(layout.n_chunks)]
            used = np.repeat(per_chunk, [layout.bounds(c)[1] - layout.bounds(c)[0] for c in range(layout.n_chunks)])
            n_per = quantity.n_steps(model) // int(steps.max())  # periods per point
            stats["steps_per_period"] = used[inv].reshape(shape)
            stats["n_steps_per_point"] = int(round(float(np.mean(used)) * n_per))
        res = assemble(results, status, shape, axes, pts_grid, manifest, path, stats, failure)
        if store is not None:
            store.finish(res)
    finally:
        if store is not None:
            store.close()
    if throw:
        _raise_on_failures(res, model)
    return res
