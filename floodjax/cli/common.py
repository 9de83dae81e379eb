"""Shared pieces of the ``floodjax`` command line: model and parameter options, TOML
files, degrees at the interface, JSON output and error reporting.

Every subcommand module in :mod:`floodjax.cli.commands` defines
``register(subparsers)`` which adds its parser and sets ``func`` (a callable taking the
parsed ``argparse.Namespace`` and returning an exit code). Subcommands are discovered
automatically, so a new command is one new module.

Conventions a person sees:

- parameters by name as in the paper: ``--set A1=0.3 --set Omega=3.5`` (repeatable);
  angle parameters (units rad) may be given in degrees with a ``_deg`` suffix:
  ``--set psi_deg=30``;
- or a TOML file (``--params FILE``) with an optional ``model = "..."`` key and a
  ``[params]`` table; ``--set`` overrides the file;
- states as ``--u0 phi_deg=20.6,theta_deg=0`` (degrees, deg/s for rates) or plain
  radians ``--u0 phi=0.36``;
- ``--json`` prints a machine-readable result on stdout.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tomllib
from pathlib import Path
from typing import Any

import numpy as np


class CLIError(ValueError):
    """A user error at the command line (printed without a traceback, exit code 2)."""


#: the names of ``floodjax.models.MODELS``, listed here so that building the parser (and
#: ``floodjax --help``) does not import the models, hence JAX (a test checks they agree)
MODEL_NAMES = (
    "box_ship",
    "delayed_logistic",
    "duffing",
    "flooded_ship",
    "flooded_ship_lagrangian",
    "henon",
    "linear_oscillator",
    "logistic",
    "lorenz",
    "roll",
)


def model_registry() -> dict:
    from ..models import MODELS

    return MODELS


def add_model_arguments(parser: argparse.ArgumentParser, *, default_model: str = "flooded_ship") -> None:
    """``--model``, ``--set NAME=VALUE`` (repeatable), ``--params FILE.toml``."""
    names = list(MODEL_NAMES)
    parser.add_argument(
        "--model",
        default=None,
        choices=names,
        help=f"model to use (default: {default_model}, or the 'model' key of --params)",
    )
    parser.set_defaults(_default_model=default_model)
    parser.add_argument(
        "--set",
        dest="assignments",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="set a model parameter (repeatable); angle parameters accept NAME_deg=VALUE",
    )
    parser.add_argument("--params", type=Path, default=None, metavar="FILE.toml", help="TOML file with a [params] table")


def add_cache_arguments(parser: argparse.ArgumentParser) -> None:
    """``--cache-dir DIR`` and ``--no-cache`` (added to every command by
    :func:`floodjax.cli.build_parser`; see :mod:`floodjax.compilation_cache`)."""
    g = parser.add_argument_group("compilation cache")
    g.add_argument(
        "--cache-dir",
        default=None,
        metavar="DIR",
        help="directory of JAX's persistent compilation cache (default: $FLOODJAX_CACHE_DIR, "
        "else $XDG_CACHE_HOME/floodjax/xla or ~/.cache/floodjax/xla)",
    )
    g.add_argument(
        "--no-cache",
        action="store_true",
        help="do not use the persistent compilation cache (also: FLOODJAX_NO_CACHE=1)",
    )


def add_json_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print a machine-readable JSON result")


def add_integrator_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("integrator")
    g.add_argument("--rtol", type=float, default=1e-10, help="relative tolerance (adaptive steps; default 1e-10)")
    g.add_argument("--atol", type=float, default=1e-10, help="absolute tolerance (default 1e-10)")
    g.add_argument(
        "--steps-per-period",
        type=int,
        default=None,
        help="fixed steps per forcing period instead of adaptive steps",
    )
    g.add_argument("--solver", default="dopri8", choices=["dopri8", "dopri5", "tsit5"], help="Runge–Kutta method")


def cli_solver(name: str):
    """The diffrax solver named by ``--solver``; None (the options' default, Dopri8) for
    ``dopri8``, so that a default run does not import diffrax (about 0.4 s)."""
    if name == "dopri8":
        return None
    import diffrax

    return {"dopri5": diffrax.Dopri5, "tsit5": diffrax.Tsit5}[name]()


def integrator_options(args):
    from ..flow import IntegratorOptions

    solver = cli_solver(args.solver)
    try:
        return IntegratorOptions(solver=solver, rtol=args.rtol, atol=args.atol, steps_per_period=args.steps_per_period)
    except (TypeError, ValueError) as e:
        raise CLIError(str(e)) from None


def load_toml(path: Path | None) -> dict:
    if path is None:
        return {}
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise CLIError(f"--params: file not found: {path}") from None
    except tomllib.TOMLDecodeError as e:
        raise CLIError(f"--params: {path} is not valid TOML: {e}") from None


def _angle_params(params_class) -> set[str]:
    return {n for n, inf in params_class.info.items() if inf.units == "rad"}


def parse_assignments(params_class, items: list[str], *, source: str = "--set") -> dict[str, float]:
    """``["A1=0.3", "psi_deg=30"]`` -> ``{"A1": 0.3, "psi": 0.5236}``; errors name the item."""
    names = params_class.names()
    angles = _angle_params(params_class)
    out: dict[str, float] = {}
    for item in items:
        if "=" not in item:
            raise CLIError(f"{source} {item!r}: expected NAME=VALUE")
        key, _, val = item.partition("=")
        key, val = key.strip(), val.strip()
        out.update(_one_value(params_class, key, val, names, angles, source))
    return out


def _one_value(params_class, key, val, names, angles, source):
    deg = False
    if key not in names and key.endswith("_deg") and key[:-4] in names:
        if key[:-4] not in angles:
            raise CLIError(f"{source} {key}: parameter {key[:-4]!r} is not an angle; give it without _deg")
        key, deg = key[:-4], True
    if key not in names:
        raise CLIError(
            f"{source}: unknown parameter name {key!r} for {params_class.__name__}; "
            f"known parameters: {', '.join(names)}"
        )
    try:
        x = float(val)
    except (TypeError, ValueError):
        raise CLIError(f"{source} {key}: value {val!r} is not a number") from None
    if not math.isfinite(x):
        raise CLIError(f"{source} {key}: value must be finite, got {val!r}")
    return {key: math.radians(x) if deg else x}


def resolve_model_and_params(args):
    """The model instance and its validated parameters from ``--model``, ``--params`` and
    ``--set`` (in that order of precedence: --set overrides the file)."""
    cfg = load_toml(getattr(args, "params", None))
    registry = model_registry()
    name = args.model or cfg.get("model") or args._default_model
    if name not in registry:
        raise CLIError(f"unknown model {name!r}; known models: {', '.join(sorted(registry))}")
    model = registry[name]()
    pcls = model.params_class
    names = pcls.names()
    angles = _angle_params(pcls)
    values: dict[str, float] = {}
    table = cfg.get("params", {})
    if not isinstance(table, dict):
        raise CLIError("--params: [params] must be a table of NAME = VALUE")
    for k, v in table.items():
        values.update(_one_value(pcls, k, v, names, angles, "--params [params]"))
    values.update(parse_assignments(pcls, getattr(args, "assignments", [])))
    params = model.default_params()
    if values:
        params = params.replace(**values)
    try:
        model.validate(params)
    except ValueError as e:
        raise CLIError(str(e)) from None
    return model, params, cfg


def parse_state(model, text: str | None, default=None):
    """``"phi_deg=20,theta_deg=0"`` (or radians without ``_deg``) -> a state vector.

    Components not named keep their value in `default` (zeros if None).
    """
    u = np.zeros(model.n_state) if default is None else np.array(default, dtype=float)
    if not text:
        return u
    names = list(model.state_names)
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        if "=" not in part:
            raise CLIError(f"--u0 {part!r}: expected NAME=VALUE with NAME in {names} (add _deg for degrees)")
        key, _, val = part.partition("=")
        key = key.strip()
        deg = False
        if key not in names and key.endswith("_deg") and key[:-4] in names:
            key, deg = key[:-4], True
        if key not in names:
            raise CLIError(f"--u0: unknown state {key!r}; states are {names} (add _deg for degrees)")
        try:
            x = float(val)
        except ValueError:
            raise CLIError(f"--u0 {key}: value {val!r} is not a number") from None
        if not math.isfinite(x):
            raise CLIError(f"--u0 {key}: value must be finite")
        u[names.index(key)] = math.radians(x) if deg else x
    return u


def optional_path(text: str):
    """argparse type for an output file where an empty string means "none"."""
    return Path(text) if text else None


def to_jsonable(obj: Any):
    """Convert numpy/JAX scalars and arrays (and complex numbers) for ``json.dumps``."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, complex):
        return {"re": obj.real, "im": obj.imag}
    if hasattr(obj, "__array__") and not isinstance(obj, (str, bytes)):
        a = np.asarray(obj)
        if np.iscomplexobj(a):
            return to_jsonable(a.tolist())
        return to_jsonable(a.item()) if a.ndim == 0 else to_jsonable(a.tolist())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def print_json(obj) -> None:
    json.dump(to_jsonable(obj), sys.stdout, indent=2, allow_nan=False, default=str)
    sys.stdout.write("\n")


def progress(msg: str, *, quiet: bool = False) -> None:
    """A progress line on stderr (stdout stays clean for --json)."""
    if not quiet:
        print(msg, file=sys.stderr, flush=True)
