"""Sensitivities and elasticities of calibration targets to every model parameter.

For targets vᵢ (bifurcation values, heel angles, curve tips, multipliers) located at the
parameters θ, :func:`sensitivities` returns the matrix ∂vᵢ/∂θⱼ over every field of the
parameter pytree (one forward-mode pass through the implicit-function derivative of each
target: ``jax.jacfwd`` over the pytree) and the elasticities

    εᵢⱼ = (θⱼ / vᵢ) ∂vᵢ/∂θⱼ,

the percentage change of vᵢ per percent change of θⱼ (dimensionless, so parameters of
different units compare; zero for a parameter whose value is zero, where ∂vᵢ/∂θⱼ itself is
the information). The parameters a target fixes (its `at`: the experiment, e.g. Ω and A0)
are differentiated too, at the target's values; the continued parameter of a bifurcation
target (its value is the target) has a zero column. A designer reads from one row which parameter moves a bifurcation most,
and from the sign which way.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Optional, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from ..status import Status
from .targets import AbstractTarget, Context, param_names, param_value, with_at

_PROGRAMS: dict = {}


def _program(ctx: Context, target: AbstractTarget):
    """``params, state -> (∂v/∂params, (v, status))``; the experiment's parameters `at` are
    read from `params` (set there beforehand), so their columns are derivatives too."""
    key = (target.signature(), ctx.system.key)
    f = _PROGRAMS.get(key)
    if f is None:
        names = tuple(target.at)

        def value(params, state):
            at_values = [params[k] if isinstance(params, dict) else params.get(k) for k in names]
            v, new, st = target.evaluate(ctx, params, state, at_values)
            return v, (v, st)

        f = _PROGRAMS[key] = jax.jit(jax.jacfwd(value, has_aux=True))
    return f


@dataclasses.dataclass(frozen=True, eq=False)
class Sensitivity:
    """Sensitivities of targets to parameters (frozen).

    **Fields**: `targets`; `parameters` (names, the columns); `values` (the targets'
    computed values); `jacobian` (n_targets × n_parameters, ∂v/∂θ in the units of the
    target per unit of the parameter); `elasticities` ((θ/v)∂v/∂θ; NaN where v = 0);
    `param_values` (n_targets × n_parameters: θ as each target sees it, its `at` applied);
    `status` (per target); `stats` (``wall_time_s``, ``cpu_time_s``).
    """

    targets: tuple
    parameters: tuple
    values: np.ndarray
    jacobian: np.ndarray
    elasticities: np.ndarray
    param_values: np.ndarray
    status: tuple
    stats: dict

    def table(self, *, elasticities: bool = True, columns: Optional[Sequence[str]] = None) -> str:
        """A Markdown table (rows: targets; columns: parameters)."""
        cols = list(self.parameters if columns is None else columns)
        idx = [self.parameters.index(c) for c in cols]
        M = self.elasticities if elasticities else self.jacobian
        head = "| target | value | " + " | ".join(cols) + " |"
        lines = [head, "|" + "---|" * (len(cols) + 2)]
        for i, t in enumerate(self.targets):
            cells = " | ".join(f"{M[i, j]:+.3g}" for j in idx)
            lines.append(f"| {t.name} | {self.values[i]:.5g} | {cells} |")
        return "\n".join(lines)

    def summary(self) -> dict:
        return {
            "targets": [t.name for t in self.targets],
            "parameters": list(self.parameters),
            "values": self.values.tolist(),
            "param_values": self.param_values.tolist(),
            "jacobian": self.jacobian.tolist(),
            "elasticities": self.elasticities.tolist(),
            "status": [s.name for s in self.status],
            "stats": self.stats,
        }


def sensitivities(
    model,
    params,
    targets: Sequence[AbstractTarget],
    *,
    parameters: Optional[Sequence[str]] = None,
    states: Optional[Sequence[dict]] = None,
    system=None,
    continuation_options=None,
    warmup: int = 200,
) -> Sensitivity:
    """The sensitivities and elasticities of `targets` to the parameters of `model` at
    `params` (see the module docstring).

    **Arguments**: `model` (a floodjax model or a
    :class:`~floodjax.continuation.system.MapSystem`), `params`; `targets`; `parameters`: the columns (default: every
    field of the pytree); `states`: warm starts of the targets (e.g.
    ``CalibrationResult.target_states``; default: found from scratch by each target's
    ``find``); `system`: the map (default: the model's stroboscopic map with the
    continuation integrator); `continuation_options`, `warmup`: for ``find``.

    **Returns** a :class:`Sensitivity`. A target that cannot be located has NaN rows and
    its status.
    """
    from ..continuation import map_system
    from ..continuation.system import MapSystem

    if isinstance(model, MapSystem):
        system, model = model, model.model
    names = param_names(params)
    cols = names if parameters is None else tuple(parameters)
    unknown = [c for c in cols if c not in names]
    if unknown:
        raise ValueError(f"unknown parameter name(s) {unknown}; known: {', '.join(names)}")
    targets = tuple(targets)
    for t in targets:
        t.check_names(names)
    ctx = Context(model, map_system(model if system is None else system), options=continuation_options, warmup=warmup)
    t_wall, t_cpu = time.perf_counter(), time.process_time()
    if states is None:
        states = [t.find(ctx, params) for t in targets]
    vals, rows, sts = [], [], []
    for t, st in zip(targets, states):
        f = _program(ctx, t)
        d, (v, status) = f(with_at(params, dict(t.at)), {k: jnp.asarray(v) for k, v in st.items()})
        s = Status(int(status))
        sts.append(s)
        vals.append(float(v) if s == Status.SUCCESS else math.nan)
        if isinstance(d, dict):
            rows.append([float(d[c]) for c in cols])
        else:
            rows.append([float(d.get(c)) for c in cols])
    J = np.asarray(rows, float)
    v = np.asarray(vals, float)
    th = np.asarray([[param_value(with_at(params, dict(t.at)), c) for c in cols] for t in targets]).reshape(
        len(targets), len(cols))
    with np.errstate(divide="ignore", invalid="ignore"):
        E = J * th / v[:, None]
    return Sensitivity(
        targets=targets, parameters=cols, values=v, jacobian=J, elasticities=E, param_values=th, status=tuple(sts),
        stats={"wall_time_s": time.perf_counter() - t_wall, "cpu_time_s": time.process_time() - t_cpu},
    )


__all__ = ["Sensitivity", "sensitivities"]
