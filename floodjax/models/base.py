"""Interfaces shared by every floodjax model.

A *model* is an immutable :class:`equinox.Module` with no array fields: it holds the
equations, not the numbers. The numbers live in a *parameter pytree*, a subclass of
:class:`AbstractParams` whose fields are float64 scalar arrays, so ``jit``, ``vmap`` and
``grad`` pass straight through them and changing a value never recompiles.

Two kinds of model exist:

- :class:`AbstractFlowModel`: an ODE ``du/dt = F(t, u, params)``, periodically forced
  (``forcing_frequency`` returns Ω) or autonomous (``forcing_frequency`` returns
  ``None``). A forced model names its forcing-frequency and forcing-amplitude parameters
  (``frequency_parameter``, ``amplitude_parameter``) and declares its forcing explicitly:
  :meth:`AbstractFlowModel.forcing` gives the u-independent, time-dependent terms of the
  vector field and :meth:`AbstractFlowModel.vector_field_given_forcing` the field given
  their values, so fixed-step kernels can tabulate the forcing once per phase of their
  step grid (:mod:`floodjax.lyapunov.lanes`);
- :class:`AbstractMapModel`: a map ``u' = T(u, params)`` (Hénon, logistic, ...), used for
  exact tests of the bifurcation engine and later for data-driven models.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar, NamedTuple, Optional

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np


def _to_float64(x):
    return jnp.asarray(x, dtype=jnp.float64)


def param_field(**kwargs):
    """A parameter field: stored as a float64 0-d array (never a static Python float)."""
    return eqx.field(converter=_to_float64, **kwargs)


class Bound(NamedTuple):
    """Admissible range of one parameter: ``low <(=) value <(=) high``."""

    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    high_open: bool = False

    def contains(self, v: float) -> bool:
        lo_ok = v > self.low if self.low_open else v >= self.low
        hi_ok = v < self.high if self.high_open else v <= self.high
        return lo_ok and hi_ok

    def describe(self) -> str:
        lo = "(" if self.low_open else "["
        hi = ")" if self.high_open else "]"
        return f"{lo}{self.low:g}, {self.high:g}{hi}"


class ParamInfo(NamedTuple):
    """Documentation of one parameter: units, meaning and where its default comes from.

    ``source`` is one of ``"paper"`` (published in Murashige, Yamada & Aihara 2000),
    ``"derived"`` (computed from published values), ``"calibrated"`` (not published;
    fitted by :mod:`floodjax.calibration` to values the paper reports, e.g. its bifurcation
    values; `note` says to which and with what residuals), ``"provisional"`` (not published;
    chosen so the model behaves qualitatively like the paper, to be calibrated),
    ``"chosen"`` (a modelling choice of floodjax, e.g. a geometry the paper does not give),
    ``"fitted"`` (identified from data) or ``"user"``.
    """

    units: str
    description: str
    source: str = "paper"
    note: str = ""


class ValidityCheck(NamedTuple):
    """The outcome of :meth:`ValidityRange.check` on some states.

    **Fields**: `ok`; `worst` {state name: largest |value| met}; `limits` {state name:
    limit}; `message` (empty when ok): which state left its range, by how much, and why
    the range is what it is."""

    ok: bool
    worst: dict
    limits: dict
    message: str = ""


class ValidityRange(NamedTuple):
    """Where a model means something physically: |state| ≤ limit for the named states
    (model units, radians for angles), with the reason for the limits.

    Results beyond it are still computed (the equations are defined there) but carry
    ``Status.OUTSIDE_VALIDITY`` and a :class:`~floodjax.status.FloodjaxWarning`."""

    limits: dict
    reason: str
    #: states shown in degrees in messages (their limits are in radians)
    angle_names: tuple = ()

    def check(self, states, state_names) -> ValidityCheck:
        """Check concrete states (..., n) against the limits (NaN states are ignored)."""
        a = np.asarray(states, dtype=float).reshape(-1, len(state_names))
        worst, bad = {}, []
        for name, lim in self.limits.items():
            col = np.abs(a[:, state_names.index(name)])
            col = col[np.isfinite(col)]
            w = float(col.max()) if col.size else 0.0
            worst[name] = w
            if w > lim:
                bad.append((name, w, lim))
        if not bad:
            return ValidityCheck(True, worst, dict(self.limits))
        def show(n, x):
            return f"{math.degrees(x):.4g}°" if n in self.angle_names else f"{x:.4g}"

        parts = [f"|{n}| reaches {show(n, w)} (limit {show(n, lim)})" for n, w, lim in bad]
        return ValidityCheck(False, worst, dict(self.limits), "; ".join(parts) + f": {self.reason}")


def as_real_array(x, name: str) -> np.ndarray:
    """`x` as a float64 NumPy array, or ``TypeError`` naming `name` (strings, complex
    numbers, objects, ragged lists)."""
    if isinstance(x, (str, bytes)) or np.iscomplexobj(x):
        raise TypeError(f"{name} must be an array of real numbers, got {type(x).__name__} {x!r:.60}")
    try:
        return np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be an array of real numbers, got {type(x).__name__} {x!r:.60}") from None


def _is_concrete(x) -> bool:
    return not isinstance(x, jax.core.Tracer)


class AbstractParams(eqx.Module):
    """Base class of parameter pytrees: named float64 scalars.

    Subclasses declare their fields with :func:`param_field` and may fill the class
    variables ``bounds`` (name -> :class:`Bound`) and ``info`` (name -> :class:`ParamInfo`).
    """

    bounds: ClassVar[dict[str, Bound]] = {}
    info: ClassVar[dict[str, ParamInfo]] = {}

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The parameter names, in declaration order."""
        return tuple(f.name for f in dataclasses.fields(cls))

    def replace(self, **changes) -> "AbstractParams":
        """A copy with some parameters changed; unknown names raise ``ValueError``."""
        names = self.names()
        unknown = [k for k in changes if k not in names]
        if unknown:
            raise ValueError(
                f"unknown parameter name(s) {unknown} for {type(self).__name__}; "
                f"known parameters: {', '.join(names)}"
            )
        return dataclasses.replace(self, **changes)

    def get(self, name: str):
        """The value of one parameter, by name (``ValueError`` if unknown)."""
        if name not in self.names():
            raise ValueError(
                f"unknown parameter name {name!r} for {type(self).__name__}; "
                f"known parameters: {', '.join(self.names())}"
            )
        return getattr(self, name)

    def to_dict(self) -> dict[str, Any]:
        """The parameters as a ``{name: float}`` dict (concrete values only); batched
        parameters give lists."""
        out = {}
        for n in self.names():
            v = np.asarray(getattr(self, n))
            out[n] = float(v) if v.ndim == 0 else v.tolist()
        return out

    def validate(self) -> "AbstractParams":
        """Check every parameter against its admissible range.

        Raises ``ValueError`` naming the parameter and the expected range. Values that are
        being traced (inside ``jit``/``vmap``) are skipped: validate before compiling.
        Returns ``self`` so calls can be chained.
        """
        names = [n for n in self.names() if _is_concrete(getattr(self, n))]
        values = jax.device_get([getattr(self, n) for n in names])  # one transfer
        bounds = self.bounds
        for n, v in zip(names, values):
            a = np.asarray(v)
            if a.ndim == 0:  # fast path for the usual scalar parameters
                x = float(a)
                if not math.isfinite(x):
                    raise ValueError(f"parameter {n!r} must be finite, got {x}")
                b = bounds.get(n)
                if b is not None and not b.contains(x):
                    unit = self.info.get(n).units if n in self.info else ""
                    raise ValueError(
                        f"parameter {n!r} = {x:g} is out of range: expected {n} in "
                        f"{b.describe()}{(' ' + unit) if unit else ''}"
                    )
                continue
            if not np.all(np.isfinite(a)):
                raise ValueError(f"parameter {n!r} must be finite, got {a.tolist()}")
            b = self.bounds.get(n)
            if b is not None:
                lo_ok = a > b.low if b.low_open else a >= b.low
                hi_ok = a < b.high if b.high_open else a <= b.high
                if not np.all(lo_ok & hi_ok):
                    bad = float(np.atleast_1d(a)[~np.atleast_1d(lo_ok & hi_ok)][0])
                    unit = self.info.get(n).units if n in self.info else ""
                    raise ValueError(
                        f"parameter {n!r} = {bad:g} is out of range: expected {n} in "
                        f"{b.describe()}{(' ' + unit) if unit else ''}"
                    )
        self._check_consistency()
        return self

    def _check_consistency(self) -> None:
        """Cross-parameter checks of a subclass (concrete values only)."""


def params_are_concrete(params: AbstractParams) -> bool:
    """True when no leaf of ``params`` is a tracer."""
    return all(_is_concrete(x) for x in jax.tree_util.tree_leaves(params))


class _AbstractModel(eqx.Module):
    """What flow and map models share: state names, input checks."""

    state_names: ClassVar[tuple[str, ...]] = ()
    params_class: ClassVar[type] = AbstractParams
    name: ClassVar[str] = "model"

    @property
    def n_state(self) -> int:
        return len(self.state_names)

    def default_params(self) -> AbstractParams:
        raise NotImplementedError

    def rest_state(self, params):
        """A natural starting state: the model's stable rest position (zeros by default;
        the flooded ship overrides it with its static heel under A0). Used as the default
        initial state and Newton guess everywhere."""
        return jnp.zeros(self.n_state)

    def validity_range(self, params) -> "ValidityRange | None":
        """The states' range of validity of the model, or ``None`` when it states none
        (reference systems: their equations are the system)."""
        return None

    def check_validity(self, states, params) -> ValidityCheck:
        """Check concrete states (..., n) against :meth:`validity_range` (always ok for a
        model without one)."""
        vr = self.validity_range(params)
        if vr is None:
            return ValidityCheck(True, {}, {})
        return vr.check(states, tuple(self.state_names))

    def check_state(self, u, name: str = "u0") -> None:
        """Check a concrete state (numbers, shape, finiteness); raise ``TypeError`` /
        ``ValueError`` naming it (`name`: the argument's name in the caller)."""
        a = as_real_array(u, name)
        if a.shape[-1:] != (self.n_state,):
            raise ValueError(
                f"state {name} must have shape ({self.n_state},) for {type(self).__name__} "
                f"{self.state_names}, got shape {a.shape}"
            )
        if not np.all(np.isfinite(a)):
            raise ValueError(f"state {name} must be finite, got {a.tolist()}")

    def validate(self, params: AbstractParams) -> AbstractParams:
        """Check parameters for this model (ranges and model-specific conditions)."""
        if not isinstance(params, self.params_class):
            raise TypeError(
                f"{type(self).__name__} needs parameters of type "
                f"{self.params_class.__name__}, got {type(params).__name__}"
            )
        return params.validate()


class AbstractFlowModel(_AbstractModel):
    """An ODE model ``du/dt = F(t, u, params)``.

    Subclasses set ``state_names`` (and ``angle_states``, the indices of states that are
    angles or angular rates, shown in degrees at the user interface), ``params_class``,
    implement :meth:`default_params` and either

    - :meth:`vector_field` (autonomous models, or forced models that declare no
      forcing hook), or
    - the forcing hook of a periodically forced model: :meth:`forcing` (the
      u-independent, time-dependent terms) and :meth:`vector_field_given_forcing` (the
      field given their values); :meth:`vector_field` is then their composition, so the
      two routes are the same arithmetic by construction.

    A forced model also names its forcing-frequency parameter (``frequency_parameter``,
    from which :meth:`forcing_frequency` reads Ω) and, where it has one, its
    forcing-amplitude parameter (``amplitude_parameter``: the default swept parameter of
    a brute-force bifurcation diagram and the default y axis of a scan), and may give
    ``parameter_window``, the part of the parameter plane a default scan covers.
    """

    angle_states: ClassVar[tuple[int, ...]] = ()
    #: whether final-state solves may use floodjax's fused Runge–Kutta kernels (see
    #: floodjax.flow). Models whose vector field is itself a large autodiff graph (the box
    #: ship) set False: unrolling 13 stages of it makes XLA compile for minutes, while
    #: diffrax's stage loop traces it once.
    fused_kernels: ClassVar[bool] = True
    #: the parameter that is the forcing frequency Ω [rad/s] (``None``: autonomous)
    frequency_parameter: ClassVar[Optional[str]] = None
    #: the parameter that is the forcing amplitude (``None``: the model names none)
    amplitude_parameter: ClassVar[Optional[str]] = None
    #: default scan window, parameter name -> (low, high); used by
    #: :func:`floodjax.parameter_scan` when no grid axis is given (empty: give the axes)
    parameter_window: ClassVar[dict[str, tuple[float, float]]] = {}

    def vector_field(self, t, u, params):
        """F(t, u, params). The default composes the forcing hook,
        ``vector_field_given_forcing(t, u, params, forcing(t, params))``; models without
        the hook override this method."""
        return self.vector_field_given_forcing(t, u, params, self.forcing(t, params))

    def forcing(self, t, params):
        """The u-independent, time-dependent terms of the vector field at time `t` (for the
        flooded ship the wave moment A0 + A1 sin(Ωt + ψ)), as a pytree of arrays whose
        structure does not depend on `t`; ``None`` (the default) when the model declares
        no forcing hook.

        Must be 2π/Ω-periodic in `t` (what :meth:`forcing_frequency` promises): kernels
        that step a fixed grid tied to the forcing period evaluate it once per phase of
        that grid and reuse the values in every period."""
        return None

    def vector_field_given_forcing(self, t, u, params, forcing):
        """F(t, u, params) given ``forcing = self.forcing(t, params)`` (same arithmetic as
        :meth:`vector_field`). Only for models that declare :meth:`forcing`."""
        raise NotImplementedError(
            f"{type(self).__name__} implements neither vector_field(t, u, params) nor the forcing "
            "hook (forcing(t, params) and vector_field_given_forcing(t, u, params, forcing))"
        )

    def declares_forcing(self) -> bool:
        """Whether the model declares the forcing hook (its :meth:`forcing` returns
        something other than ``None``; checked on abstract values, nothing is computed)."""
        p = self.default_params()
        return jax.eval_shape(self.forcing, jnp.zeros(()), p) is not None

    def forcing_frequency(self, params):
        """Angular frequency Ω [rad/s] of the periodic forcing (the parameter named by
        ``frequency_parameter``), or ``None`` (autonomous)."""
        if self.frequency_parameter is None:
            return None
        return params.get(self.frequency_parameter)

    def energy(self, u, params):
        """Total mechanical energy (only for models that define one)."""
        raise NotImplementedError(f"{type(self).__name__} defines no energy")

    def divergence(self, t, u, params):
        """Trace of ∂F/∂u, from autodiff (used by Liouville's formula and Lyapunov sums)."""
        jac = jax.jacfwd(lambda v: self.vector_field(t, v, params))(u)
        return jnp.trace(jac)


class AbstractMapModel(_AbstractModel):
    """A discrete-time model ``u' = T(u, params)``."""

    def map(self, u, params):
        raise NotImplementedError
