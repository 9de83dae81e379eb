"""The ``.npz`` + JSON container, durable atomic writes and validated reads."""

from __future__ import annotations

import io
import json
import os
import zipfile
from pathlib import Path
from typing import Any, Optional, Sequence, Union

import numpy as np

from .jsonsafe import dumps

#: the key of the JSON metadata string inside a floodjax ``.npz`` file
METADATA_KEY = "metadata"


class FileFormatError(ValueError):
    """A file floodjax reads back is damaged, truncated, or not the kind expected.

    The message names the file and what is wrong. ``path`` holds the file."""

    def __init__(self, path, problem: str):
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")


class WriteError(OSError):
    """Writing a file failed (e.g. the disk is full); the previous file, if any, is intact."""


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory handles
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover - file systems that refuse directory fsync
        pass
    finally:
        os.close(fd)


def atomic_write_bytes(path: Union[str, Path], data: bytes) -> Path:
    """Write `data` to `path` atomically and durably.

    The bytes go to a temporary file in the same folder, which is flushed and
    ``fsync``-ed, then renamed over `path` (``os.replace``, atomic on POSIX and Windows),
    and the folder is synced so the rename itself survives a power loss. On any error
    (a full disk: ``ENOSPC``) the temporary file is removed, `path` keeps its previous
    content, and :class:`WriteError` says so.
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    tmp = folder / f".{path.name}.{os.getpid()}.tmp"
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as e:
        try:
            tmp.unlink()
        except OSError:
            pass
        had = "its previous content is intact" if path.exists() else "it was not created"
        raise WriteError(e.errno, f"could not write {path} ({e.strerror or e}); {had}") from e
    _fsync_dir(folder)
    return path


def save_figure(fig, path: Union[str, Path], **savefig_kwargs) -> Path:
    """Save a matplotlib figure atomically and durably (rendered in memory by
    ``fig.savefig``, in the format of the file's suffix, then
    :func:`atomic_write_bytes`): a crash or a full disk never leaves a torn image.
    Returns the path."""
    path = Path(path)
    buf = io.BytesIO()
    fmt = path.suffix.lstrip(".").lower() or "png"
    fig.savefig(buf, format=fmt, **savefig_kwargs)
    return atomic_write_bytes(path, buf.getvalue())


def write_text(path: Union[str, Path], text: str) -> Path:
    """Write `text` (UTF-8) atomically and durably (:func:`atomic_write_bytes`)."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def write_json(path: Union[str, Path], obj: Any, *, indent: Optional[int] = 1) -> Path:
    """Write `obj` (sanitised by :func:`~floodjax.io.to_jsonable`) as JSON, atomically and
    durably."""
    return atomic_write_bytes(path, (dumps(obj, indent=indent) + "\n").encode("utf-8"))


def read_json(path: Union[str, Path], *, format: Union[str, Sequence[str], None] = None) -> dict:
    """Read a JSON object written by floodjax; with `format`, check its ``"format"`` key.

    **Raises** ``FileNotFoundError`` for a missing file; :class:`FileFormatError` for an
    empty, truncated or non-JSON file, a JSON value that is not an object, or another
    format.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise
    except OSError as e:
        raise FileFormatError(path, f"cannot be read ({e.strerror or e})") from None
    if not raw.strip():
        raise FileFormatError(path, "is empty (an interrupted write?)")
    try:
        obj = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise FileFormatError(path, f"is not valid JSON ({e}); the file is damaged or not a floodjax file") from None
    if not isinstance(obj, dict):
        raise FileFormatError(path, f"holds a JSON {type(obj).__name__}, not the object floodjax writes")
    _check_format(path, obj, format)
    return obj


def _check_format(path, meta: dict, format) -> None:
    if format is None:
        return
    wanted = (format,) if isinstance(format, str) else tuple(format)
    got = meta.get("format")
    if got not in wanted:
        what = " or ".join(repr(w) for w in wanted)
        raise FileFormatError(path, f"is not a {what} file (its format is {got!r})")


def save_npz(
    path: Union[str, Path],
    arrays: dict,
    metadata: dict,
    *,
    format: str,
    version: int,
    compress: bool = False,
) -> Path:
    """Write arrays and a JSON metadata object to one ``.npz`` file, atomically and durably.

    The metadata (sanitised by :func:`~floodjax.io.to_jsonable`, with ``"format"`` and
    ``"version"`` added) is stored as a 0-d string array under the key ``"metadata"``, so
    ``json.loads(str(numpy.load(path)["metadata"]))`` reads it without floodjax. A
    missing ``.npz`` suffix is added. Returns the path written.
    """
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_suffix(".npz")
    if METADATA_KEY in arrays:
        raise ValueError(f"an array may not be called {METADATA_KEY!r} (it holds the JSON metadata)")
    meta = dict(metadata)
    meta["format"] = format
    meta["version"] = int(version)
    payload = {k: np.asarray(v) for k, v in arrays.items()}
    for k, v in payload.items():
        if v.dtype == object:
            raise TypeError(f"array {k!r} has dtype object; floodjax files hold numeric or string arrays only")
    payload[METADATA_KEY] = np.asarray(dumps(meta))
    buf = io.BytesIO()
    (np.savez_compressed if compress else np.savez)(buf, **payload)
    return atomic_write_bytes(path, buf.getvalue())


def load_npz(
    path: Union[str, Path],
    *,
    format: Union[str, Sequence[str], None] = None,
    max_version: Optional[int] = None,
    required: Sequence[str] = (),
) -> tuple[dict, dict]:
    """Read a floodjax ``.npz`` file: ``(metadata, arrays)`` with every array loaded.

    Checks that the file is a complete zip archive whose members all read back (a
    truncated or overwritten file fails here), that it holds the JSON metadata, that the
    format is `format` (when given) and the version at most `max_version`, and that the
    arrays named in `required` are present.

    **Raises** ``FileNotFoundError`` for a missing file; :class:`FileFormatError` naming
    the file and the problem otherwise.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no such file: {path}")
    if path.stat().st_size == 0:
        raise FileFormatError(path, "is empty (an interrupted write?)")
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, EOFError, OSError, ValueError, KeyError) as e:
        raise FileFormatError(path, f"is damaged or not an .npz file ({type(e).__name__}: {e})") from None
    if METADATA_KEY not in arrays:
        raise FileFormatError(path, "has no floodjax metadata (not a floodjax file)")
    try:
        meta = json.loads(str(arrays.pop(METADATA_KEY)))
    except json.JSONDecodeError as e:
        raise FileFormatError(path, f"has damaged metadata ({e})") from None
    if not isinstance(meta, dict):
        raise FileFormatError(path, "has metadata that is not a JSON object")
    _check_format(path, meta, format)
    if max_version is not None:
        v = meta.get("version")
        if not isinstance(v, int) or v > max_version:
            raise FileFormatError(
                path, f"has format version {v!r}; this floodjax reads versions up to {max_version} (upgrade floodjax)"
            )
    missing = [k for k in required if k not in arrays]
    if missing:
        raise FileFormatError(path, f"lacks the array(s) {missing} (a truncated or foreign file)")
    return meta, arrays
