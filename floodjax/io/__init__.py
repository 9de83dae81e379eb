"""floodjax's files: one container format (``.npz`` arrays + a JSON metadata string), one
JSON sanitiser, durable atomic writes and validated reads.

Every file floodjax writes and later reads back (branches, curves, bifurcation sets, scan
chunks and manifests, fitted models) goes through this package, so that

- a file is readable without floodjax (``numpy.load`` and ``json.loads``);
- a write is atomic and durable: the data are written to a temporary file in the same
  folder, flushed and ``fsync``-ed, renamed over the target, and the folder is synced, so a
  crash or a power loss leaves either the old file or the new one, never a torn one; a
  full disk leaves the previous file intact and raises :class:`WriteError` saying so;
- a read checks what it reads: a damaged, truncated or foreign file raises
  :class:`FileFormatError` naming the file and what is wrong (never a ``zipfile`` or
  ``json`` traceback), so resumable work can recompute the damaged piece;
- an output directory is locked while a process writes it (:func:`lock_directory`: a
  second process refuses or waits; the lock of a killed process is taken over).
"""

from .jsonsafe import dumps, to_jsonable
from .lock import DirectoryLock, LockError, lock_directory
from .npz import (
    FileFormatError,
    WriteError,
    atomic_write_bytes,
    load_npz,
    read_json,
    save_figure,
    save_npz,
    write_json,
    write_text,
)

__all__ = [
    "DirectoryLock",
    "FileFormatError",
    "LockError",
    "WriteError",
    "atomic_write_bytes",
    "dumps",
    "load_npz",
    "lock_directory",
    "read_json",
    "save_figure",
    "save_npz",
    "to_jsonable",
    "write_json",
    "write_text",
]
