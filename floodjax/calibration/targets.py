"""What a calibration can be asked to reproduce: bifurcation values, equilibria, the tips of
two-parameter curves, Floquet multipliers and Lyapunov exponents of periodic orbits.

Every target is an immutable :class:`equinox.Module` (checked on construction) with

- the reported `value` and its `tolerance` (the uncertainty with which the value is known,
  in the same units: e.g. ±0.005 s⁻² for a bifurcation value read off a figure), a
  `weight` (default 1) and a `label`; its weighted residual is
  ``weight · (computed − value) / tolerance``;
- `at`: the parameters that define the experiment (e.g. ``{"Omega": 3.5, "A0": 1.0}``),
  set on top of the model's parameters (and of the free parameters of a calibration);
- a host-side :meth:`find` that locates the target from scratch with floodjax's
  continuation tools (a branch, a curve, Newton) and returns its *state* — the unknowns and
  border vectors that the pure evaluation is warm-started from;
- a pure :meth:`evaluate` ``(params, state) -> (value, new_state, status)``: the target
  re-located from `state` at `params` by Newton on its extended system
  (:mod:`floodjax.continuation.implicit`), differentiable in `params` by the implicit
  function theorem.

Target kinds:

- :class:`BifurcationTarget`: a fold (G), period doubling (I), Neimark–Sacker (H) point
  or branch point of a period-N solution in one parameter (the others fixed): its
  parameter value, its angle (H) or a component of its state;
- :class:`EquilibriumTarget`: a component of an equilibrium of the unforced flow (the
  static heel of the ship under A0, in degrees);
- :class:`CurveTipTarget`: the tip of a two-parameter curve, where the first parameter is
  extremal along it (the paper's resonance frequencies: the Ω where a G or I curve of
  Fig. 11 reaches its smallest A1), as the position (Ω) or the extremum (A1);
- :class:`MultiplierTarget`: the modulus or angle of a Floquet multiplier of a period-N
  solution, or its largest Lyapunov exponent ln|μ₁|/(N·2π/Ω) (smooth where μ₁ is simple;
  a chaotic attractor's exponent is not a smooth function of the parameters and is not a
  target: check it as a range).
"""

from __future__ import annotations

import math
from typing import Any, Optional

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..continuation import extended as ext
from ..continuation.implicit import implicit_root, locate, locate_tip, tip_borders
from ..continuation.kinds import BifurcationKind
from ..status import Status

B = BifurcationKind

#: kinds a BifurcationTarget may ask for
CODIM1_KINDS = (B.FOLD, B.PERIOD_DOUBLING, B.NEIMARK_SACKER, B.BRANCH_POINT)
#: kinds of curves with tips
CURVE_KINDS = (B.FOLD, B.PERIOD_DOUBLING, B.NEIMARK_SACKER)


class TargetNotFound(Exception):
    """Raised by :meth:`AbstractTarget.find` when the target does not exist at the given
    parameters (e.g. the branch has fewer folds than the target's rank); the calibration
    turns it into a status."""


def _number(name, v, *, positive=False):
    if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not math.isfinite(float(v)):
        raise ValueError(f"{name} must be a finite number, got {v!r}")
    if positive and not float(v) > 0:
        raise ValueError(f"{name} must be > 0, got {v!r}")


def _at_dict(at) -> dict:
    if at is None:
        return {}
    if not isinstance(at, dict):
        raise TypeError(f"at must be a dict {{parameter name: value}}, got {type(at).__name__}")
    for k, v in at.items():
        if not isinstance(k, str):
            raise TypeError(f"at: parameter names must be strings, got {k!r}")
        _number(f"at[{k!r}]", v)
    return {k: float(v) for k, v in at.items()}


def _kind(kind, allowed, what):
    if isinstance(kind, str):
        try:
            kind = BifurcationKind(kind)
        except ValueError:
            raise ValueError(f"{what}: unknown bifurcation kind {kind!r}; expected one of {[k.value for k in allowed]}") from None
    if kind not in allowed:
        raise ValueError(f"{what}: kind must be one of {[k.value for k in allowed]}, got {kind!r}")
    return kind


def _period(period, what):
    if isinstance(period, bool) or not isinstance(period, int) or period < 1:
        raise ValueError(f"{what}: period must be an integer >= 1, got {period!r}")
    return period


def _bounds_pair(b, what):
    try:
        lo, hi = (float(x) for x in b)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a pair (low, high) of numbers, got {b!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ValueError(f"{what} must be finite with low < high, got ({lo!r}, {hi!r})")
    return (lo, hi)


def param_names(params) -> tuple:
    """The parameter names of a pytree (an ``AbstractParams`` or a dict); ``TypeError``
    otherwise."""
    from ..models.base import AbstractParams

    if isinstance(params, AbstractParams):
        return tuple(type(params).names())
    if isinstance(params, dict):
        return tuple(params)
    raise TypeError(f"params must be an AbstractParams pytree or a dict, got {type(params).__name__}")


def param_value(params, name: str) -> float:
    """One parameter's value as a float (pytree or dict)."""
    return float(params[name]) if isinstance(params, dict) else float(params.get(name))


def with_at(params, at: dict, values=None):
    """`params` with the experiment's parameters `at` set (to `values`, an array in the
    order of `at`, when given: traced values do not recompile)."""
    if not at:
        return params
    names = tuple(at)
    vals = [at[k] for k in names] if values is None else [values[i] for i in range(len(names))]
    return ext.set_parameters(params, names, vals)


class Context:
    """What the targets of one calibration share: the model (``None`` for a map function),
    its map (a :class:`~floodjax.continuation.system.MapSystem`; the half-period map is
    built on first use), the continuation options used to find targets, and the settle-down
    iterations of starting states."""

    def __init__(self, model, system, *, options=None, warmup: int = 200, symmetric_system=None):
        from ..continuation import ContinuationOptions

        self.model = model
        self.system = system
        self.symmetric_system = symmetric_system
        self.options = ContinuationOptions(max_points=400) if options is None else options
        self.warmup = int(warmup)

    @property
    def state_names(self) -> tuple:
        return tuple(self.system.state_names)

    def map_for(self, symmetric: bool):
        if not symmetric:
            return self.system
        if self.symmetric_system is None:
            from ..continuation import half_period_map
            from ..models.base import AbstractFlowModel

            if not isinstance(self.model, AbstractFlowModel):
                raise ValueError("symmetric=True needs a forced flow model (the half-period map)")
            self.symmetric_system = half_period_map(self.model, options=_integrator_of(self.system))
        return self.symmetric_system

    def rest_state(self, params) -> np.ndarray:
        if self.model is None:
            return np.zeros(self.system.n_state)
        return np.asarray(self.model.rest_state(params), float)

    def settled_state(self, params, period: int, symmetric: bool = False, u0=None):
        """A start near the attractor: the model's rest state (or `u0`) after `warmup`
        forcing periods (forced flows only; maps and map functions start from it)."""
        from ..continuation import iterate_map
        from ..models.base import AbstractFlowModel

        system = self.map_for(symmetric)
        u = self.rest_state(params) if u0 is None else np.asarray(u0, float)
        if isinstance(self.model, AbstractFlowModel) and self.warmup:
            n = self.warmup * system.order
            n = ((n + period - 1) // period) * period
            v, st = iterate_map(system, params, u, n)
            if st == Status.SUCCESS and np.all(np.isfinite(v)):
                u = np.asarray(v)
        return u


def _integrator_of(system):
    key = system.key
    return key[2] if isinstance(key, tuple) and len(key) > 2 and key[0] == "flow" else None


class AbstractTarget(eqx.Module):
    """The fields and the interface every target shares (see the module docstring)."""

    value: float
    tolerance: float = 0.01
    weight: float = 1.0
    label: str = ""
    at: dict = eqx.field(default_factory=dict)

    @property
    def units(self) -> str:
        """Units of `value` and `tolerance` (shown in reports)."""
        return ""

    def _check_common(self):
        _number("value", self.value)
        _number("tolerance", self.tolerance, positive=True)
        _number("weight", self.weight, positive=True)
        if not isinstance(self.label, str):
            raise TypeError(f"label must be a string, got {self.label!r}")
        _at_dict(self.at)

    @property
    def name(self) -> str:
        """The label, or a description built from the target."""
        return self.label or self.describe()

    def describe(self) -> str:
        raise NotImplementedError

    def signature(self) -> tuple:
        """What the compiled evaluation depends on statically (targets with the same
        signature share one compiled program)."""
        raise NotImplementedError

    def at_values(self) -> np.ndarray:
        return np.asarray([float(v) for v in _at_dict(self.at).values()], np.float64)

    def find(self, ctx: Context, params) -> dict:
        """Locate the target from scratch at `params` (host side); returns its state (a
        dict of arrays). Raises :class:`TargetNotFound` when it does not exist there."""
        raise NotImplementedError

    def evaluate(self, ctx: Context, params, state: dict, at_values):
        """``(value, new_state, status)`` at `params` (pure; differentiable in params)."""
        raise NotImplementedError

    def check_names(self, names: tuple) -> None:
        unknown = [k for k in _at_dict(self.at) if k not in names]
        if unknown:
            raise ValueError(f"target {self.name!r}: unknown parameter name(s) {unknown} in at; known: {', '.join(names)}")


# ------------------------------------------------------------------------- bifurcations
class BifurcationTarget(AbstractTarget):
    """A located bifurcation of a period-N solution in one `parameter`, the others fixed
    (`at` and the model's parameters).

    **Fields** (besides `value`, `tolerance`, `weight`, `label`, `at`): `kind` (a
    :class:`~floodjax.continuation.kinds.BifurcationKind` or its name: fold,
    period_doubling, neimark_sacker, branch_point); `parameter`; `bounds` (the range of
    the branch searched by :meth:`find`); `start`: where the branch starts (default: the
    low end of `bounds`; it must have a period-N solution the start state converges to);
    `period` N (forcing
    periods; base-map iterates for a map); `rank`: which of the points of that kind on
    the branch, counted from the smallest parameter value (0 = the lowest; ``None``: the
    one nearest `value`); `quantity`: ``"parameter"`` (the bifurcation value, default),
    ``"angle"`` (H: the argument of the critical pair, degrees) or a state name (its
    value at the point; ``degrees=True`` for an angle); `symmetric`: use the half-period
    map (A0 = 0); `u0`: the start of the branch (default: the model's rest state after the
    warm-up).
    """

    kind: Any = B.FOLD
    parameter: str = "A1"
    bounds: tuple = (0.0, 1.0)
    start: Optional[float] = None
    period: int = 1
    rank: Optional[int] = None
    quantity: str = "parameter"
    degrees: bool = False
    symmetric: bool = False
    u0: Optional[tuple] = None

    def __check_init__(self):
        self._check_common()
        _kind(self.kind, CODIM1_KINDS, "BifurcationTarget")
        if not isinstance(self.parameter, str):
            raise TypeError(f"parameter must be a parameter name, got {self.parameter!r}")
        lo, hi = _bounds_pair(self.bounds, "bounds")
        if self.start is not None:
            _number("start", self.start)
            if not lo <= self.start <= hi:
                raise ValueError(f"start = {self.start!r} lies outside bounds ({lo:g}, {hi:g})")
        _period(self.period, "BifurcationTarget")
        if self.rank is not None and (isinstance(self.rank, bool) or not isinstance(self.rank, int) or self.rank < 0):
            raise ValueError(f"rank must be None or an integer >= 0, got {self.rank!r}")
        if self.parameter in _at_dict(self.at):
            raise ValueError(f"the continued parameter {self.parameter!r} must not be fixed in at")
        if self.quantity == "angle" and _kind(self.kind, CODIM1_KINDS, "") != B.NEIMARK_SACKER:
            raise ValueError("quantity='angle' needs a Neimark-Sacker target")

    @property
    def bif_kind(self) -> BifurcationKind:
        return _kind(self.kind, CODIM1_KINDS, "BifurcationTarget")

    @property
    def units(self) -> str:
        return "deg" if self.quantity == "angle" or self.degrees else ""

    def describe(self) -> str:
        sym = self.bif_kind.symbol
        at = ", ".join(f"{k} = {v:g}" for k, v in _at_dict(self.at).items())
        what = {"parameter": self.parameter, "angle": "angle"}.get(self.quantity, self.quantity)
        r = "" if self.rank is None else f" #{self.rank}"
        return f"{sym}{self.period}{r} {what}" + (f" ({at})" if at else "")

    def signature(self) -> tuple:
        return ("bif", self.bif_kind, self.parameter, self.period, self.quantity, self.degrees, self.symmetric,
                tuple(_at_dict(self.at)))

    def check_names(self, names):
        super().check_names(names)
        if self.parameter not in names:
            raise ValueError(f"target {self.name!r}: unknown parameter {self.parameter!r}; known: {', '.join(names)}")

    def find(self, ctx, params):
        from ..continuation import continue_branch

        kind = self.bif_kind
        lo, hi = _bounds_pair(self.bounds, "bounds")
        system = ctx.map_for(self.symmetric)
        N = self._iterates()
        q0 = lo if self.start is None else float(self.start)
        p = ext.set_parameters(with_at(params, _at_dict(self.at)), (self.parameter,), (q0,))
        u0 = ctx.settled_state(p, N, self.symmetric, self.u0)
        try:
            br = continue_branch(system, p, u0, self.parameter, bounds={self.parameter: (lo, hi)}, period=N,
                                 options=ctx.options)
        except ValueError as e:
            raise TargetNotFound(f"{self.name}: no period-{self.period} solution to start from at "
                                 f"{self.parameter} = {q0:g} ({e})") from None
        pts = sorted((sp for sp in br.special(kind) if sp.located), key=lambda sp: sp.parameters[self.parameter])
        if not pts:
            raise TargetNotFound(f"{self.name}: no {kind.value} point on the branch over {self.parameter} in [{lo:g}, {hi:g}]")
        if self.rank is None:
            sp = min(pts, key=lambda s: abs(s.parameters[self.parameter] - self.value))
        elif self.rank < len(pts):
            sp = pts[self.rank]
        else:
            raise TargetNotFound(
                f"{self.name}: the branch has {len(pts)} {kind.value} point(s) over {self.parameter} in [{lo:g}, {hi:g}], "
                f"rank {self.rank} asked for"
            )
        if kind == B.BRANCH_POINT:
            z, b, c, psi = ext.branch_point_unknowns(sp)
            return {"z": z, "b": np.real(b), "c": np.real(c), "psi": np.real(psi)}
        z, b, c = ext.point_unknowns(sp)
        if kind != B.NEIMARK_SACKER:
            b, c = np.real(b), np.real(c)
        return {"z": z, "b": b, "c": c}

    def _iterates(self) -> int:
        return 2 * self.period if self.symmetric else self.period

    def evaluate(self, ctx, params, state, at_values):
        kind = self.bif_kind
        system = ctx.map_for(self.symmetric)
        p = with_at(params, _at_dict(self.at), at_values)
        pt = locate(kind, state["z"], p, T=system.base_for_high_order, parameters=(self.parameter,),
                    period=self._iterates(), b=state["b"], c=state["c"], psi=state.get("psi"))
        if self.quantity == "parameter":
            v = pt.value
        elif self.quantity == "angle":
            v = jnp.degrees(jnp.abs(pt.angle))
        else:
            i = _state_index(ctx, self.quantity)
            v = pt.state[i]
            v = jnp.degrees(v) if self.degrees else v
        new = dict(state)
        new["z"] = pt.z
        return v, new, pt.status


def _state_index(ctx, name):
    names = ctx.state_names
    if name not in names:
        raise ValueError(f"{name!r} is neither 'parameter', 'angle' nor a state name {names}")
    return names.index(name)


# -------------------------------------------------------------------------- equilibria
class EquilibriumTarget(AbstractTarget):
    """A component `state` of an equilibrium of the model's vector field at `at` (for the
    flooded ship with A1 = 0: the static heel angle under A0, with ``degrees=True``).

    The equilibrium is the root of F(t0, u, params) = 0 near the model's rest state (time-
    independent when the forcing is off: give ``at={"A1": 0.0, ...}``), differentiable in
    the parameters."""

    state: str = "phi"
    degrees: bool = True

    def __check_init__(self):
        self._check_common()
        if not isinstance(self.state, str):
            raise TypeError(f"state must be a state name, got {self.state!r}")

    @property
    def units(self) -> str:
        return "deg" if self.degrees else ""

    def describe(self) -> str:
        at = ", ".join(f"{k} = {v:g}" for k, v in _at_dict(self.at).items())
        return f"equilibrium {self.state}" + (f" ({at})" if at else "")

    def signature(self) -> tuple:
        return ("eq", self.state, self.degrees, tuple(_at_dict(self.at)))

    def find(self, ctx, params):
        from ..models.base import AbstractFlowModel

        if not isinstance(ctx.model, AbstractFlowModel):
            raise TypeError("an EquilibriumTarget needs a flow model")
        _state_index(ctx, self.state)
        p = with_at(params, _at_dict(self.at))
        return {"z": ctx.rest_state(p)}

    def evaluate(self, ctx, params, state, at_values):
        model = ctx.model
        p = with_at(params, _at_dict(self.at), at_values)
        z, _res, _it, st = implicit_root(lambda u, q: model.vector_field(0.0, u, q), state["z"], p)
        v = z[_state_index(ctx, self.state)]
        return (jnp.degrees(v) if self.degrees else v), {"z": z}, st


# --------------------------------------------------------------------------- curve tips
class CurveTipTarget(AbstractTarget):
    """The tip of a two-parameter curve of G, I or H points in `parameters` = (p₁, p₂):
    where p₁ is extremal along the curve (the tangent has no p₁ component). For the
    paper's resonance frequencies: ``parameters=("A1", "Omega")``, the curve started from
    the `kind` point of rank `rank` on the branch in A1 at ``p₂ = seed`` and followed
    within `bounds`, and the target ``measure="position"`` (the Ω of the tip, default) or
    ``"extremum"`` (the smallest A1). :meth:`find` takes the local extremum of p₁ along
    the computed curve nearest `value` (position) and polishes it by Newton on
    :func:`~floodjax.continuation.implicit.tip_residual`."""

    kind: Any = B.FOLD
    parameters: tuple = ("A1", "Omega")
    seed: float = 3.5
    bounds: dict = eqx.field(default_factory=dict)
    period: int = 1
    rank: int = 0
    measure: str = "position"
    symmetric: bool = False

    def __check_init__(self):
        self._check_common()
        _kind(self.kind, CURVE_KINDS, "CurveTipTarget")
        if not (isinstance(self.parameters, tuple) and len(self.parameters) == 2 and all(isinstance(x, str) for x in self.parameters)):
            raise ValueError(f"parameters must be a pair of names (extremal, other), got {self.parameters!r}")
        _number("seed", self.seed)
        if not isinstance(self.bounds, dict) or set(self.bounds) - set(self.parameters):
            raise ValueError(f"bounds must be a dict over {self.parameters}, got {self.bounds!r}")
        for k, v in self.bounds.items():
            _bounds_pair(v, f"bounds[{k!r}]")
        if self.parameters[0] not in self.bounds:
            raise ValueError(f"give bounds for {self.parameters[0]!r} (the range of the branch that seeds the curve)")
        _period(self.period, "CurveTipTarget")
        if isinstance(self.rank, bool) or not isinstance(self.rank, int) or self.rank < 0:
            raise ValueError(f"rank must be an integer >= 0, got {self.rank!r}")
        if self.measure not in ("position", "extremum"):
            raise ValueError(f"measure must be 'position' or 'extremum', got {self.measure!r}")
        if set(self.parameters) & set(_at_dict(self.at)):
            raise ValueError("the curve's parameters must not be fixed in at")

    @property
    def curve_kind(self) -> BifurcationKind:
        return _kind(self.kind, CURVE_KINDS, "CurveTipTarget")

    def describe(self) -> str:
        p1, p2 = self.parameters
        at = ", ".join(f"{k} = {v:g}" for k, v in _at_dict(self.at).items())
        what = p2 if self.measure == "position" else f"min {p1}"
        return f"tip of {self.curve_kind.symbol}{self.period} ({what})" + (f" ({at})" if at else "")

    def signature(self) -> tuple:
        return ("tip", self.curve_kind, self.parameters, self.period, self.measure, self.symmetric, tuple(_at_dict(self.at)))

    def check_names(self, names):
        super().check_names(names)
        for nm in self.parameters:
            if nm not in names:
                raise ValueError(f"target {self.name!r}: unknown parameter {nm!r}")

    def _iterates(self) -> int:
        return 2 * self.period if self.symmetric else self.period

    def find(self, ctx, params):
        from ..continuation import continue_branch, continue_curve

        p1, p2 = self.parameters
        kind = self.curve_kind
        system = ctx.map_for(self.symmetric)
        N = self._iterates()
        lo, hi = _bounds_pair(self.bounds[p1], f"bounds[{p1!r}]")
        p = ext.set_parameters(with_at(params, _at_dict(self.at)), (p1, p2), (lo, float(self.seed)))
        u0 = ctx.settled_state(p, N, self.symmetric)
        try:
            br = continue_branch(system, p, u0, p1, bounds={p1: (lo, hi)}, period=N, options=ctx.options,
                                 second_parameter=p2)
        except ValueError as e:
            raise TargetNotFound(f"{self.name}: no period-{self.period} solution at {p2} = {self.seed:g} ({e})") from None
        pts = sorted((sp for sp in br.special(kind) if sp.located), key=lambda sp: sp.parameters[p1])
        if len(pts) <= self.rank:
            raise TargetNotFound(f"{self.name}: {len(pts)} {kind.value} point(s) on the seed branch, rank {self.rank} asked for")
        curve = continue_curve(br, pts[self.rank], p2, bounds={k: tuple(v) for k, v in self.bounds.items()},
                               options=ctx.options)
        vals = curve.values
        if len(vals) < 3:
            raise TargetNotFound(f"{self.name}: the {kind.symbol} curve could not be followed")
        a = vals[:, 0]
        minima = [k for k in range(1, len(a) - 1) if a[k] <= a[k - 1] and a[k] <= a[k + 1]]
        if not minima:
            raise TargetNotFound(f"{self.name}: {p1} has no local minimum along the {kind.symbol} curve within the bounds")
        key = (lambda k: abs(vals[k, 1] - self.value)) if self.measure == "position" else (lambda k: abs(a[k] - self.value))
        k = min(minima, key=key)
        sp = pts[self.rank]
        _, b, c = ext.point_unknowns(sp)
        if kind != B.NEIMARK_SACKER:
            b, c = np.real(b), np.real(c)
        z = np.concatenate([curve.states[k], vals[k]])
        if kind == B.NEIMARK_SACKER:
            z = np.concatenate([z, [math.radians(curve.angles_deg[k])]])
        q = with_at(params, _at_dict(self.at))
        T = system.base_for_high_order
        bt, ct = tip_borders(kind, z, q, T=T, parameters=self.parameters, period=N, b=b, c=c)
        return {"z": z, "b": b, "c": c, "b_tip": bt, "c_tip": ct}

    def evaluate(self, ctx, params, state, at_values):
        system = ctx.map_for(self.symmetric)
        p = with_at(params, _at_dict(self.at), at_values)
        pt = locate_tip(self.curve_kind, state["z"], p, T=system.base_for_high_order, parameters=self.parameters,
                        period=self._iterates(), b=state["b"], c=state["c"], b_tip=state["b_tip"], c_tip=state["c_tip"])
        v = pt.values[1] if self.measure == "position" else pt.values[0]
        new = dict(state)
        new["z"] = pt.z
        return v, new, pt.status


# ---------------------------------------------------------------------- multipliers
class MultiplierTarget(AbstractTarget):
    """A Floquet multiplier of the period-N solution at `at` (the one the settled start
    converges to, or Newton from `u0`): ``quantity="modulus"`` (|μ_index|, default),
    ``"angle"`` (arg μ_index in degrees) or ``"lyapunov"`` (the largest Lyapunov exponent
    of the periodic orbit, ln|μ₁|/(N·2π/Ω) [1/s] for a forced flow, ln|μ₁|/N for a map),
    multipliers sorted by modulus (index 0 the largest). Smooth where the multiplier is
    simple."""

    period: int = 1
    index: int = 0
    quantity: str = "modulus"
    u0: Optional[tuple] = None

    def __check_init__(self):
        self._check_common()
        _period(self.period, "MultiplierTarget")
        if isinstance(self.index, bool) or not isinstance(self.index, int) or self.index < 0:
            raise ValueError(f"index must be an integer >= 0, got {self.index!r}")
        if self.quantity not in ("modulus", "angle", "lyapunov"):
            raise ValueError(f"quantity must be 'modulus', 'angle' or 'lyapunov', got {self.quantity!r}")

    @property
    def units(self) -> str:
        return {"angle": "deg", "lyapunov": "1/s"}.get(self.quantity, "")

    def describe(self) -> str:
        at = ", ".join(f"{k} = {v:g}" for k, v in _at_dict(self.at).items())
        what = {"modulus": f"|mu{self.index + 1}|", "angle": f"arg mu{self.index + 1}", "lyapunov": "lambda1"}[self.quantity]
        return f"{what} of the period-{self.period} solution" + (f" ({at})" if at else "")

    def signature(self) -> tuple:
        return ("mult", self.period, self.index, self.quantity, tuple(_at_dict(self.at)))

    def find(self, ctx, params):
        p = with_at(params, _at_dict(self.at))
        u = ctx.settled_state(p, self.period, False, self.u0)
        return {"z": np.asarray(u, float)}

    def evaluate(self, ctx, params, state, at_values):
        from ..periodic.floquet import floquet_multipliers
        from ..poincare import iterate

        T = ctx.system.base_for_high_order
        p = with_at(params, _at_dict(self.at), at_values)
        N = self.period

        def R(u, q):
            return iterate(T, u, q, N)[0] - u

        u, _res, _it, st = implicit_root(R, state["z"], p)
        A = jax.jacfwd(lambda uu: iterate(T, uu, p, N)[0])(u)
        mu = floquet_multipliers(A)[self.index]
        if self.quantity == "modulus":
            v = jnp.abs(mu)
        elif self.quantity == "angle":
            v = jnp.degrees(jnp.angle(mu))
        else:
            from ..models.base import AbstractFlowModel

            omega = ctx.model.forcing_frequency(p) if isinstance(ctx.model, AbstractFlowModel) else None
            span = N * 2.0 * jnp.pi / omega if omega is not None else float(N)
            v = jnp.log(jnp.abs(floquet_multipliers(A)[0])) / span
        return v, {"z": u}, st


__all__ = [
    "AbstractTarget",
    "BifurcationTarget",
    "Context",
    "CurveTipTarget",
    "EquilibriumTarget",
    "MultiplierTarget",
    "TargetNotFound",
    "with_at",
]
