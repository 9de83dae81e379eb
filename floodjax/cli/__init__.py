"""The ``floodjax`` command line.

``floodjax <command> [options]``; ``floodjax --help`` lists the commands. Each command is a
module of :mod:`floodjax.cli.commands` with a ``register(subparsers)`` function; they are
discovered automatically (see :mod:`floodjax.cli.common` for the shared conventions).
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from .common import CLIError, add_cache_arguments


def build_parser() -> argparse.ArgumentParser:
    from . import commands

    parser = argparse.ArgumentParser(
        prog="floodjax",
        description="Nonlinear roll dynamics of a flooded ship in waves: simulation, periodic "
        "solutions, bifurcations, Lyapunov exponents and decay analysis (JAX, float64).",
    )
    from .. import __version__

    parser.add_argument("--version", action="version", version=f"floodjax {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        mod = importlib.import_module(f"{commands.__name__}.{info.name}")
        mod.register(sub)
    for p in sub.choices.values():
        add_cache_arguments(p)
    return parser


def _use_cache(args) -> None:
    """Turn on JAX's persistent compilation cache for the command (every command: the
    second run of a command loads its compiled programs), unless ``--no-cache`` or
    ``FLOODJAX_NO_CACHE=1``; ``--cache-dir`` overrides ``FLOODJAX_CACHE_DIR`` and the
    default directory (:mod:`floodjax.compilation_cache`)."""
    from ..compilation_cache import cache_disabled_by_environment, enable_compilation_cache

    if getattr(args, "no_cache", False) or cache_disabled_by_environment():
        return
    try:
        enable_compilation_cache(getattr(args, "cache_dir", None))
    except OSError as e:
        # an unwritable cache directory must not stop the command: compile as without one
        print(f"floodjax {args.command}: warning: compilation cache disabled ({e})", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``floodjax`` console script; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        _use_cache(args)
        return int(args.func(args) or 0)
    except CLIError as e:
        print(f"floodjax {args.command}: error: {e}", file=sys.stderr)
        return 2
    except (ValueError, TypeError, OSError, RuntimeError) as e:
        # exit code 2: bad input detected by the library (parameter ranges, shapes, a
        # damaged or missing input file); 1: a runtime problem (the output directory is in
        # use: floodjax.io.LockError; a failed write, e.g. a full disk: WriteError says what
        # is intact; a failure with throw=True: FloodjaxError). No traceback unless
        # FLOODJAX_DEBUG is set.
        import os

        if os.environ.get("FLOODJAX_DEBUG"):
            raise
        print(f"floodjax {args.command}: error: {e}", file=sys.stderr)
        usage = isinstance(e, (ValueError, TypeError, FileNotFoundError))
        return 2 if usage else 1
    except KeyboardInterrupt:
        print(f"floodjax {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
