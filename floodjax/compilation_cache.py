"""JAX's persistent compilation cache for floodjax (one home for turning it on).

Compiled XLA programs are stored on disk and reused by later processes: the second run of
a command loads its programs instead of compiling them (the continuation programs of a
flow model take seconds to tens of seconds to compile, loading them well under a second;
tracing and lowering still run every time, see ``docs/continuation.md``, "Speed").

**Where**: the first of

1. the `path` argument (the command line's ``--cache-dir DIR``),
2. the environment variable ``FLOODJAX_CACHE_DIR``,
3. ``$XDG_CACHE_HOME/floodjax/xla``, else ``~/.cache/floodjax/xla`` (the XDG base-directory
   convention for per-user caches).

The cache is safe to delete at any time (it is rebuilt on demand); JAX keys every entry
by the program, the JAX/XLA versions and the device, so a stale entry is never used.
Every ``floodjax`` command turns it on unless given ``--no-cache`` or the environment
sets ``FLOODJAX_NO_CACHE=1``; a library import never changes JAX's configuration by
itself (call :func:`enable_compilation_cache` from scripts and notebooks).
"""

from __future__ import annotations

import os
from typing import Optional

#: environment variable naming the cache directory
ENV_DIR = "FLOODJAX_CACHE_DIR"
#: environment variable that turns the command line's cache off (``1``, ``true``, ``yes``)
ENV_OFF = "FLOODJAX_NO_CACHE"
#: programs that compile faster than this [s] are not written to the cache. 0: every
#: program is (measured on ``floodjax orbit``: its dozen small programs, 0.05-0.5 s each
#: to compile on a loaded machine, load faster than they compile)
MIN_COMPILE_SECS = 0.0


def default_cache_dir() -> str:
    """``$FLOODJAX_CACHE_DIR``, else ``$XDG_CACHE_HOME/floodjax/xla``, else
    ``~/.cache/floodjax/xla`` (not created)."""
    env = os.environ.get(ENV_DIR)
    if env:
        return env
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "floodjax", "xla")


def cache_disabled_by_environment() -> bool:
    """True when ``FLOODJAX_NO_CACHE`` is set to 1/true/yes (case-insensitive)."""
    return os.environ.get(ENV_OFF, "").strip().lower() in ("1", "true", "yes")


def enable_compilation_cache(path: Optional[str] = None) -> str:
    """Turn on JAX's persistent compilation cache in `path` (default
    :func:`default_cache_dir`), creating the directory.

    **Arguments**: `path` — a directory (str or path-like), or None for the default.

    **Returns** the directory used.

    **Raises** ``TypeError`` for a `path` that is not a string or path-like; ``OSError``
    when the directory cannot be created.
    """
    if path is not None and not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a directory name (str or path-like) or None, got {type(path).__name__}")
    path = os.fspath(path) if path is not None else default_cache_dir()
    if not path:
        raise ValueError("path must be a non-empty directory name")
    os.makedirs(path, exist_ok=True)
    import jax

    jax.config.update("jax_compilation_cache_dir", path)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_SECS)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return path
