"""Parameter scans: a per-point quantity over a labelled grid or a batch of parameter sets.

A scan (:func:`parameter_scan`, also ``floodjax.parameter_scan``) evaluates one
:class:`ScanQuantity` (the Lyapunov spectrum, the largest exponent, the stroboscopic
spread or the period of the response) at every point of

- a grid in any two parameters (by default the model's forcing frequency and forcing
  amplitude, (Ω, A1) for the flooded ship): ``parameter_scan(model, x=("Omega", ...),
  y=("A1", ...))``, results shaped (len(y), len(x));
- or a plain batch of parameter sets: ``parameter_scan(model, points={"Omega": [...],
  "A1": [...]})``, results shaped (N,).

**Chunks.** The points are processed in chunks of `chunk_size` lanes; each chunk is one
call of a compiled, vectorised kernel (every chunk has the same shape, so it compiles
once), so memory stays bounded whatever the grid size.

**Saved and resumable.** With `path`, each finished chunk is written at once to
``path/chunks/chunk_NNNNN.npz`` next to ``path/manifest.json`` (the settings, the axes
and the output layout), and the assembled result to ``path/result.npz``, all through
:mod:`floodjax.io` (atomic, durable writes; validated reads). All of it is plain
numpy/JSON: ``numpy.load`` and ``json.load`` read it without floodjax. Running the same
scan again with the same `path` loads the finished chunks and computes only the missing
ones (and any damaged one), so an interrupted scan loses at most the chunk in progress;
a different configuration at the same path is refused.

**Devices.** Each chunk is sharded over all local JAX devices (``jax.sharding``, lanes
split along a one-dimensional mesh). On a CPU, ``XLA_FLAGS=--xla_force_host_platform_device_count=2``
makes two devices of the two cores. Across hosts, start every process with
``jax.distributed.initialize()`` and pass ``devices=jax.devices()``: the same program
runs on every host, each chunk is sharded over the global mesh, and process 0 writes
the files (see docs/lyapunov.md).

**Failures.** A point whose integration blows up gets NaN and a failure status; the
scan goes on (``throw=True`` raises at the end). For flows the result keeps where and
why each point failed (:attr:`ScanResult.failure`, :meth:`ScanResult.failure_classes`,
:meth:`ScanResult.failure_message`; :mod:`floodjax.lyapunov.failures`).

**Files.** :mod:`~floodjax.scan.quantities` (what is computed per point),
:mod:`~floodjax.scan.driver` (:func:`parameter_scan`), :mod:`~floodjax.scan.store` (the
chunk store, :func:`load_scan`), :mod:`~floodjax.scan.result` (:class:`ScanResult`),
:mod:`~floodjax.scan.sharding` (devices and hosts).
"""

from __future__ import annotations

import warnings

from .driver import parameter_scan
from .quantities import LargestExponent, Period, ScanQuantity, Spectrum, StroboscopicSpread, make_quantity
from .result import FORMAT as FORMAT
from .result import FORMAT_VERSION as FORMAT_VERSION
from .result import ScanResult
from .store import load_scan

__all__ = [
    "ScanQuantity",
    "Spectrum",
    "LargestExponent",
    "StroboscopicSpread",
    "Period",
    "ScanResult",
    "parameter_scan",
    "load_scan",
    "make_quantity",
]


def __getattr__(name):
    if name == "scan":
        warnings.warn(
            "floodjax.scan.scan is deprecated: use floodjax.parameter_scan (also floodjax.scan.parameter_scan)",
            DeprecationWarning,
            stacklevel=2,
        )
        return parameter_scan
    raise AttributeError(f"module 'floodjax.scan' has no attribute {name!r}")
