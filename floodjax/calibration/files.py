"""Calibration files in TOML (``floodjax calibrate --targets FILE.toml``).

A file names the model, its starting parameters, the free parameters, the constraints and
the targets::

    model = "flooded_ship"          # a name of floodjax.models.MODELS
    preset = "provisional"          # optional (models with presets: the flooded ship)

    [params]                        # optional: starting values, by name
    Omega = 3.5

    [calibration]                   # optional settings
    starts = 4                      # the given parameters + 3 Sobol points over the bounds
    seed = 0
    max_iterations = 60
    steps_per_period = 60           # fixed Dopri8 steps per forcing period (flows)
    constraints = ["positive_water_stiffness"]

    [[free]]
    name = "alpha0"
    bounds = [0.01, 6.0]
    scale = "sigma^2"               # a number, or "P" / "P^2" with P a parameter name
    label = "sigma2_alpha0"

    [[target]]
    type = "bifurcation"            # bifurcation | equilibrium | curve_tip | multiplier
    kind = "fold"                   # fold | period_doubling | neimark_sacker | branch_point
    parameter = "A1"
    bounds = [0.0, 0.8]
    rank = 0
    value = 0.03
    tolerance = 0.005
    at = { Omega = 3.5, A0 = 1.0 }

Every key of a ``[[target]]`` table is a field of its target class
(:mod:`floodjax.calibration.targets`); unknown keys, types or names raise ``ValueError``
naming the file, the table and the key.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from .calibrate import CalibrationOptions, CalibrationResult, Constraint, FreeParameter, calibrate
from .targets import BifurcationTarget, CurveTipTarget, EquilibriumTarget, MultiplierTarget

_TARGET_TYPES = {
    "bifurcation": BifurcationTarget,
    "equilibrium": EquilibriumTarget,
    "curve_tip": CurveTipTarget,
    "multiplier": MultiplierTarget,
}
_OPTION_KEYS = {f.name for f in dataclasses.fields(CalibrationOptions)}
_CAL_KEYS = _OPTION_KEYS | {"starts", "steps_per_period", "constraints"}


def _constraint_registry():
    from .paper import positive_water_stiffness

    return {"positive_water_stiffness": positive_water_stiffness}


@dataclasses.dataclass(frozen=True, eq=False)
class CalibrationSpec:
    """A calibration read from a file: `model`, `params` (the starting parameters),
    `targets`, `free`, `constraints`, `options`, `starts` (an int or an array), `system`
    (the map; ``None``: the model's default), `source` (where it came from)."""

    model: Any
    params: Any
    targets: tuple
    free: tuple
    constraints: tuple
    options: CalibrationOptions
    starts: Any
    system: Any = None
    source: str = ""

    def run(self, *, progress=None, throw: bool = False) -> CalibrationResult:
        """:func:`~floodjax.calibration.calibrate` with these settings."""
        return calibrate(
            self.model, self.params, self.targets, self.free, starts=self.starts, constraints=self.constraints,
            system=self.system, options=self.options, progress=progress, throw=throw,
        )


def _err(where, msg):
    return ValueError(f"{where}: {msg}")


def _scale(value, params, where) -> float:
    if isinstance(value, bool):
        raise _err(where, f"scale must be a number or 'P' / 'P^2', got {value!r}")
    if isinstance(value, (int, float)):
        return float(value)
    if isinstance(value, str):
        m = re.fullmatch(r"\s*([A-Za-z_][A-Za-z_0-9]*)\s*(\^\s*2|\*\*\s*2)?\s*", value)
        if m:
            name = m.group(1)
            try:
                v = float(params.get(name)) if not isinstance(params, dict) else float(params[name])
            except (KeyError, ValueError):
                raise _err(where, f"scale {value!r}: unknown parameter {name!r}") from None
            return v * v if m.group(2) else v
    raise _err(where, f"scale must be a number or 'P' / 'P^2' with P a parameter name, got {value!r}")


def _target(d: dict, where: str):
    if not isinstance(d, dict):
        raise _err(where, "each [[target]] must be a table")
    d = dict(d)
    typ = d.pop("type", "bifurcation")
    if typ not in _TARGET_TYPES:
        raise _err(where, f"type must be one of {sorted(_TARGET_TYPES)}, got {typ!r}")
    cls = _TARGET_TYPES[typ]
    fields = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(d) - fields)
    if unknown:
        raise _err(where, f"unknown key(s) {unknown} for a {typ} target; known: {sorted(fields)}")
    if "value" not in d:
        raise _err(where, "a target needs a value")
    for k in ("bounds", "parameters", "u0"):
        if k in d and isinstance(d[k], list):
            d[k] = tuple(d[k])
    if "bounds" in d and isinstance(d["bounds"], dict):
        d["bounds"] = {k: tuple(v) for k, v in d["bounds"].items()}
    try:
        return cls(**d)
    except (TypeError, ValueError) as e:
        raise _err(where, str(e)) from None


def spec_from_dict(cfg: dict, *, source: str = "calibration") -> CalibrationSpec:
    """A :class:`CalibrationSpec` from the parsed contents of a calibration file (see the
    module docstring). **Raises** ``ValueError`` naming `source` and the key at fault."""
    from ..continuation import map_system
    from ..flow import IntegratorOptions
    from ..models import MODELS
    from ..models.base import AbstractFlowModel

    if not isinstance(cfg, dict):
        raise _err(source, "expected a table")
    known_top = {"model", "preset", "params", "calibration", "free", "target"}
    unknown = sorted(set(cfg) - known_top)
    if unknown:
        raise _err(source, f"unknown top-level key(s) {unknown}; known: {sorted(known_top)}")
    name = cfg.get("model", "flooded_ship")
    if name not in MODELS:
        raise _err(source, f"unknown model {name!r}; known models: {', '.join(sorted(MODELS))}")
    model = MODELS[name]()
    preset = cfg.get("preset")
    if preset is not None:
        from ..models import flooded_ship

        if name not in ("flooded_ship", "flooded_ship_lagrangian"):
            raise _err(source, f"preset is known for the flooded ship only, not {name!r}")
        try:
            params = flooded_ship.default_params(preset=preset)
        except (TypeError, ValueError) as e:
            raise _err(source, str(e)) from None
    else:
        params = model.default_params()
    table = cfg.get("params", {})
    if not isinstance(table, dict):
        raise _err(f"{source} [params]", "must be a table of NAME = VALUE")
    try:
        params = params.replace(**{k: float(v) for k, v in table.items()})
    except (TypeError, ValueError) as e:
        raise _err(f"{source} [params]", str(e)) from None
    cal = cfg.get("calibration", {})
    if not isinstance(cal, dict):
        raise _err(f"{source} [calibration]", "must be a table")
    unknown = sorted(set(cal) - _CAL_KEYS)
    if unknown:
        raise _err(f"{source} [calibration]", f"unknown key(s) {unknown}; known: {sorted(_CAL_KEYS)}")
    try:
        options = CalibrationOptions(**{k: v for k, v in cal.items() if k in _OPTION_KEYS})
    except (TypeError, ValueError) as e:
        raise _err(f"{source} [calibration]", str(e)) from None
    free_tables = cfg.get("free", [])
    if not isinstance(free_tables, list) or not free_tables:
        raise _err(source, "give the free parameters as [[free]] tables (name, bounds, scale, label)")
    free = []
    for i, f in enumerate(free_tables):
        where = f"{source} [[free]] #{i + 1}"
        if not isinstance(f, dict) or "name" not in f:
            raise _err(where, "needs a name")
        extra = sorted(set(f) - {"name", "bounds", "scale", "label"})
        if extra:
            raise _err(where, f"unknown key(s) {extra}; known: bounds, label, name, scale")
        try:
            free.append(FreeParameter(
                f["name"], bounds=tuple(f.get("bounds", (-math.inf, math.inf))),
                scale=_scale(f.get("scale", 1.0), params, where), label=str(f.get("label", "")),
            ))
        except (TypeError, ValueError) as e:
            raise _err(where, str(e)) from None
    tt = cfg.get("target", [])
    if not isinstance(tt, list) or not tt:
        raise _err(source, "give the targets as [[target]] tables")
    targets = tuple(_target(d, f"{source} [[target]] #{i + 1}") for i, d in enumerate(tt))
    reg = _constraint_registry()
    cons = []
    for c in cal.get("constraints", []):
        if c not in reg:
            raise _err(f"{source} [calibration] constraints", f"unknown constraint {c!r}; known: {sorted(reg)}")
        cons.append(reg[c](model, params))
    starts = cal.get("starts", 1)
    if not isinstance(starts, int) or isinstance(starts, bool):
        starts = np.asarray(starts, float)
    system = None
    spp = cal.get("steps_per_period")
    if spp is not None:
        if not isinstance(model, AbstractFlowModel):
            raise _err(f"{source} [calibration]", "steps_per_period applies to forced flow models only")
        try:
            system = map_system(model, options=IntegratorOptions(steps_per_period=int(spp)))
        except (TypeError, ValueError) as e:
            raise _err(f"{source} [calibration] steps_per_period", str(e)) from None
    return CalibrationSpec(model, params, targets, tuple(free), tuple(cons), options, starts, system, source)


def load_calibration(path) -> CalibrationSpec:
    """Read a calibration file (TOML, see the module docstring). **Raises**
    ``FileNotFoundError``; ``ValueError`` for invalid TOML or contents (naming the file)."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            cfg = tomllib.load(fh)
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"{path}: not valid TOML: {e}") from None
    return spec_from_dict(cfg, source=str(path))


__all__ = ["CalibrationSpec", "load_calibration", "spec_from_dict"]
