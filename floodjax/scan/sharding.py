"""Sharding of scan chunks over devices and hosts.

Each chunk's lanes are split along a one-dimensional mesh (``jax.sharding``, axis
``"lanes"``) of the given devices. With ``jax.distributed.initialize()`` and
``devices=jax.devices()`` the mesh spans every process (a *distributed* scan): every
process runs the same chunk loop, results are all-gathered, and process 0 alone reads
and writes the scan's files. What process 0 decides (which chunks are done, their
data, whether the scan directory could be opened) is broadcast to the others, and a
callback that raises on any one process stops the scan on all of them after the same
chunk, so no process is left waiting in a collective.

A scan whose devices all belong to this process (the default, ``jax.local_devices()``)
is a local scan even when ``jax.distributed`` is initialised: it runs no collectives.
"""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

import jax

__all__ = ["make_mesh", "put", "gather", "is_writer", "agree_on_done", "is_distributed", "check_devices",
           "broadcast_from_writer", "any_process"]


def make_mesh(devices):
    """A one-dimensional mesh ``("lanes",)`` over `devices`."""
    from jax.sharding import Mesh

    return Mesh(np.asarray(devices), ("lanes",))


def put(x, mesh):
    """A host array on the mesh, sharded along its lane axis (the last one)."""
    from jax.sharding import NamedSharding, PartitionSpec

    x = np.asarray(x)
    spec = PartitionSpec(*([None] * (x.ndim - 1) + ["lanes"]))
    return jax.make_array_from_callback(x.shape, NamedSharding(mesh, spec), lambda idx: x[idx])


def check_devices(devices: Sequence) -> bool:
    """Whether a scan over `devices` is distributed (they span several processes).

    **Raises** ``ValueError`` when they span several processes but not all of them (the
    scan's collectives need every process), or when no device belongs to this process.
    """
    procs = {int(d.process_index) for d in devices}
    if jax.process_index() not in procs:
        raise ValueError(f"devices must include a device of this process ({jax.process_index()}), got processes "
                         f"{sorted(procs)}")
    if len(procs) > 1 and len(procs) != jax.process_count():
        raise ValueError(f"devices span processes {sorted(procs)} of {jax.process_count()}: a distributed scan needs "
                         "devices of every process (pass jax.devices()) or of this process only")
    return len(procs) > 1


def is_distributed(devices: Optional[Sequence]) -> bool:
    """Whether `devices` span several processes (``None``: no)."""
    return devices is not None and len({int(d.process_index) for d in devices}) > 1


def gather(x) -> np.ndarray:
    """A (possibly multi-host) array as one host numpy array on every process."""
    if not getattr(x, "is_fully_addressable", True):
        from jax.experimental import multihost_utils

        return np.asarray(multihost_utils.process_allgather(x, tiled=True))
    return np.asarray(x)


def is_writer() -> bool:
    """Whether this process writes the scan's files (process 0)."""
    return jax.process_index() == 0


def broadcast_from_writer(tree):
    """A pytree of numpy arrays (same shapes and dtypes on every process) as process 0
    has it, on every process."""
    from jax.experimental import multihost_utils

    return jax.tree_util.tree_map(np.array, multihost_utils.broadcast_one_to_all(tree))  # writable copies


def agree_on_done(done: set, n_chunks: int, distributed: bool = True) -> set:
    """The chunks every process skips: process 0's `done` set, broadcast to all
    processes of a distributed scan (each process must run the same chunk loop)."""
    if not distributed or jax.process_count() == 1:
        return set(done)
    flags = np.array([c in done for c in range(n_chunks)], dtype=np.int32)
    flags = broadcast_from_writer(flags)
    return {c for c in range(n_chunks) if flags[c]}


def any_process(flag: bool) -> np.ndarray:
    """Every process's `flag` (a bool per process, in process order) on every process."""
    from jax.experimental import multihost_utils

    return np.asarray(multihost_utils.process_allgather(np.array([bool(flag)], dtype=np.int32))).ravel().astype(bool)
