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

import functools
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


# ------------------------------------------------------------------ traced programs
#: sub-folder of the compilation cache holding floodjax's exported (traced) programs
EXPORT_SUBDIR = "floodjax_exported"
#: set when jax.export's serializer cannot be imported (it needs the ``flatbuffers``
#: package, a floodjax dependency): programs are then traced in every process, as without
#: the cache
_EXPORT_UNAVAILABLE = False
_SOURCE_HASH: Optional[str] = None


def _source_hash() -> str:
    """SHA-256 of every floodjax source file (path and contents): any change to the
    package invalidates every exported program."""
    global _SOURCE_HASH
    if _SOURCE_HASH is None:
        import hashlib

        root = os.path.dirname(os.path.abspath(__file__))
        h = hashlib.sha256()
        for dirpath, dirnames, filenames in os.walk(root):
            dirnames.sort()
            for name in sorted(filenames):
                if name.endswith(".py"):
                    path = os.path.join(dirpath, name)
                    h.update(os.path.relpath(path, root).encode())
                    with open(path, "rb") as f:
                        h.update(f.read())
        _SOURCE_HASH = h.hexdigest()
    return _SOURCE_HASH


def stable_key(obj) -> Optional[str]:
    """A text that identifies `obj` (a pytree: tuples, floodjax models, options,
    parameter structures) across processes, or None when it holds anything whose
    identity a text cannot capture (functions, objects printed by address, classes
    defined outside floodjax). Array leaves enter by their bytes."""
    import jax
    import numpy as np

    leaves, treedef = jax.tree_util.tree_flatten(obj)
    parts = [str(treedef)]
    for leaf in leaves:
        if isinstance(leaf, (bool, int, float, str, type(None))):
            parts.append(repr(leaf))
        elif isinstance(leaf, (np.ndarray, np.generic, jax.Array)):
            a = np.asarray(leaf)
            parts.append(f"{a.dtype}{a.shape}:{a.tobytes().hex()}")
        else:
            return None
    text = "|".join(parts)
    if " at 0x" in text or "<locals>" in text or "<lambda>" in text:
        return None
    for cls in _classes_in(obj):
        if not (cls.__module__ == "builtins" or cls.__module__.split(".")[0] in ("floodjax", "diffrax", "jax", "numpy")):
            return None
    return text


def _classes_in(obj):
    """The classes of the nodes of a pytree (tuples, lists, dicts, floodjax modules)."""
    import jax

    out = set()
    nodes = [obj]
    while nodes:
        x = nodes.pop()
        out.add(type(x))
        children = jax.tree_util.tree_flatten(x, is_leaf=lambda y: y is not x)[0]
        if not (len(children) == 1 and children[0] is x):
            nodes.extend(children)
    return out


@functools.lru_cache(maxsize=1)
def _library_versions() -> str:
    """The versions of the libraries whose code ends up inside floodjax's traced programs
    (JAX and jaxlib lower them; equinox, diffrax, optimistix and lineax build parts of
    them): an upgrade of any of them gives new exported files."""
    from importlib import metadata

    out = []
    for dist in ("jax", "jaxlib", "equinox", "diffrax", "optimistix", "lineax"):
        try:
            out.append(f"{dist}={metadata.version(dist)}")
        except metadata.PackageNotFoundError:
            out.append(f"{dist}=absent")
    return ";".join(out)


def exported_program_path(key: str) -> Optional[str]:
    """Where the exported program of `key` lives: in the persistent compilation cache
    directory JAX is using (None when the cache is off)."""
    import hashlib

    import jax

    base = jax.config.jax_compilation_cache_dir
    if not base:
        return None
    material = "\n".join([key, _source_hash(), _library_versions(), str(jax.config.jax_enable_x64), jax.default_backend()])
    return os.path.join(base, EXPORT_SUBDIR, hashlib.sha256(material.encode()).hexdigest() + ".jaxexport")


def compile_program(fn, specs, key: Optional[str] = None):
    """``fn.lower(*specs).compile()`` for a jitted `fn`, skipping Python tracing when
    it can: with the persistent compilation cache on (:func:`enable_compilation_cache`)
    and a `key` that identifies the program across processes (:func:`stable_key` of what
    `fn` closes over, plus the program's name), the traced program is kept as a
    ``jax.export`` serialization beside XLA's cache and later processes deserialize it
    instead of tracing and lowering (about half of a cached run's cost per program).
    Any change to floodjax's sources, to the versions of JAX, jaxlib, equinox, diffrax,
    optimistix or lineax, to x64 mode or to the backend gives a new file; an
    unreadable file is ignored and rewritten. Where the export cannot be made (the
    serializer's ``flatbuffers`` package missing, a program jax.export cannot express) the
    program is compiled as without a key: the export only saves time, never changes results.

    **Returns** the compiled program (``jax.stages.Compiled``), called with arguments of
    exactly the types of `specs`.
    """
    import jax

    global _EXPORT_UNAVAILABLE
    path = exported_program_path(key) if key is not None and not _EXPORT_UNAVAILABLE else None
    if path is None:
        return fn.lower(*specs).compile()
    from jax import export

    if os.path.exists(path):
        try:
            with open(path, "rb") as f:
                exp = export.deserialize(bytearray(f.read()))
            return jax.jit(exp.call).lower(*specs).compile()
        except ImportError:  # serialization support missing (flatbuffers): plain programs
            _EXPORT_UNAVAILABLE = True
            return fn.lower(*specs).compile()
        except Exception:  # a torn or foreign file: trace again and rewrite it
            pass
    try:
        exp = export.export(fn)(*specs)
        data = bytes(exp.serialize())
    except ImportError:  # jax.export's serializer needs flatbuffers: keep to plain programs
        _EXPORT_UNAVAILABLE = True
        return fn.lower(*specs).compile()
    except Exception:  # a program jax.export cannot express (e.g. host callbacks)
        return fn.lower(*specs).compile()
    from .io import atomic_write_bytes

    try:
        os.makedirs(os.path.dirname(path), exist_ok=True)
        atomic_write_bytes(path, data)
    except OSError:  # a read-only cache: still compile
        pass
    return jax.jit(exp.call).lower(*specs).compile()


def persistent_filter_jit(fun, name: str):
    """``equinox.filter_jit(fun)`` whose traced programs persist across processes
    (:func:`compile_program`) when the persistent cache is on and the static part of the
    arguments (everything that is not an array: models, options, recipes) has a
    :func:`stable_key`; otherwise, or when called under a trace, exactly
    ``equinox.filter_jit(fun)``. `fun` must return arrays only. `name` names the
    program in its key (unique per function)."""
    import equinox as eqx
    import jax

    jitted = eqx.filter_jit(fun)
    compiled: dict = {}

    def call(*args):
        if not jax.config.jax_compilation_cache_dir:
            return jitted(*args)
        dyn, static = eqx.partition(args, eqx.is_array)
        leaves, treedef = jax.tree_util.tree_flatten(dyn)
        if any(isinstance(x, jax.core.Tracer) for x in leaves):
            return jitted(*args)
        skey = stable_key(static)
        if skey is None:
            return jitted(*args)
        specs = tuple(jax.ShapeDtypeStruct(x.shape, x.dtype, weak_type=bool(getattr(x, "weak_type", False))) for x in leaves)
        k = (skey, str(treedef), tuple((s.shape, str(s.dtype), s.weak_type) for s in specs))
        c = compiled.get(k)
        if c is None:

            def flat(*xs):
                return fun(*eqx.combine(jax.tree_util.tree_unflatten(treedef, xs), static))

            c = compiled[k] = compile_program(jax.jit(flat), specs, f"{name}|{k}")
        return c(*leaves)

    call.__wrapped__ = fun
    call.__doc__ = fun.__doc__
    return call


_OPTION_JITS: dict = {}


def filter_jit_with_options(fun, compiler_options: Optional[dict] = None):
    """``equinox.filter_jit(fun, compiler_options=...)``, made once per (function, set of
    XLA compile options) and reused (``None`` or ``{}``: JAX's defaults). For kernels that
    compile with a measured per-program choice such as
    :func:`floodjax.lyapunov.lanes.lane_compiler_options`."""
    import equinox as eqx

    opts = tuple(sorted((compiler_options or {}).items()))
    key = (fun, opts)
    if key not in _OPTION_JITS:
        _OPTION_JITS[key] = eqx.filter_jit(fun, compiler_options=dict(opts)) if opts else eqx.filter_jit(fun)
    return _OPTION_JITS[key]
