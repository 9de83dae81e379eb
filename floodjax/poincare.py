"""The Poincaré (stroboscopic) map of a periodically forced flow, and maps in general.

For a model forced with frequency Ω the map is (paper, eq. 4.1)

    T : u(t0) ↦ u(t0 + 2π/Ω),

and T^N advances N forcing periods. :func:`make_map` turns any floodjax model (a forced
flow or a map model) into a pure function ``T(u, params) -> (u_next, status)`` that
jits, vmaps and differentiates (its Jacobian ∂T^N/∂u0 is the monodromy matrix, from
JAX autodiff — no hand-written variational equations). This one protocol is what the
periodic-orbit solver and the continuation engine consume, so every floodjax model, and
any smooth map a user writes, plugs into them.

:func:`iterate` and :func:`orbit` are floodjax's one map iterator: T^N(u) with the first
failure status, and the N points u, T(u), …, T^{N−1}(u) of a period-N orbit. The map
models' :func:`make_map`, the periodic-orbit solver and the continuation engine all
iterate through them.
"""

from __future__ import annotations

import warnings
import weakref
from typing import Callable, NamedTuple, Optional, Union

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .flow import (
    DEFAULT_OPTIONS,
    IntegratorOptions,
    _diffrax,
    check_time,
    diffrax_status,
    forcing_period,
    integrate,
    solve_between,
)
from .models.base import AbstractFlowModel, AbstractMapModel, AbstractParams, params_are_concrete
from .status import Status

#: a map in floodjax's protocol: ``T(u, params) -> (u_next, status)``
MapFn = Callable[[jnp.ndarray, AbstractParams], tuple]


def _check_n(period, name: str = "period") -> int:
    if not isinstance(period, (int, np.integer)) or isinstance(period, bool) or period < 1:
        raise ValueError(f"the period N ({name}) must be an integer >= 1, got {period!r}")
    return int(period)


def resolve_period(period, old_value, old_name: str, where: str) -> int:
    """The period N from `period`, or from a deprecated keyword (`old_name`, with a
    ``DeprecationWarning``); ``ValueError`` if both differ or N is not an integer >= 1."""
    if old_value is not None:
        warnings.warn(
            f"{where}: `{old_name}` is deprecated, use `period` (the period N)", DeprecationWarning, stacklevel=3
        )
        if period is not None and period != old_value:
            raise ValueError(f"{where}: give the period N once (period={period!r}, {old_name}={old_value!r})")
        period = old_value
    return _check_n(1 if period is None else period)


def _finite_status(u) -> jnp.ndarray:
    return jnp.where(jnp.all(jnp.isfinite(u)), Status.SUCCESS, Status.NONFINITE).astype(jnp.int32)


def _with_status(T: Callable) -> MapFn:
    """`T` in the map protocol: a function returning ``u_next`` alone gets the status
    SUCCESS/NONFINITE from the finiteness of its output."""

    def T2(u, params):
        out = T(u, params)
        if isinstance(out, tuple):
            return out[0], jnp.asarray(out[1], jnp.int32)
        return out, _finite_status(out)

    return T2


def iterate(T: MapFn, u, params, period):
    """T^N(u): `period` applications of a map in floodjax's protocol, and the first failure
    status met on the way (SUCCESS if none). Pure and traceable; `period` may be a Python
    int (a ``lax.scan``: forward- and reverse-mode differentiable) or a traced integer
    (one compiled program for every N; forward mode only).

    **Returns** ``(T^N(u), status)``.
    """

    if isinstance(period, (int, np.integer)) and int(period) == 1:
        return T(u, params)

    def body(i, c):
        v, st = c
        v2, st2 = T(v, params)
        return v2, jnp.where(st == Status.SUCCESS, st2, st).astype(jnp.int32)

    return jax.lax.fori_loop(0, period, body, (u, jnp.asarray(Status.SUCCESS, jnp.int32)))


def orbit(T: MapFn, u, params, period: int):
    """The `period` points u, T(u), …, T^{N−1}(u) of the orbit through u, stacked as an
    (N, n) array (pure, traceable; `period` a Python int)."""

    def body(v, _):
        v2, _st = T(v, params)
        return v2, v

    return jax.lax.scan(body, u, None, length=int(period))[1]


def make_map(
    model: Union[AbstractFlowModel, AbstractMapModel],
    *,
    period: Optional[int] = None,
    t0=0.0,
    options: IntegratorOptions = DEFAULT_OPTIONS,
    n_periods: Optional[int] = None,
) -> MapFn:
    """The N-th iterate of a model's map, as ``T(u, params) -> (u_next, status)``.

    - Forced flow: u(t0) ↦ u(t0 + N·2π/Ω), integrated with `options` (one solve over N
      periods; with fixed steps, N·steps_per_period steps). `t0` [s] may be a traced
      array.
    - Map model: the model's map applied N times (:func:`iterate`).

    `period` is N (default 1); `n_periods` is its deprecated former name. A failed
    integration returns NaN in ``u_next`` together with a failure status.
    """
    n = resolve_period(period, n_periods, "n_periods", "make_map")
    if isinstance(model, AbstractMapModel):
        one = _with_status(model.map)

        def T_map(u, params):
            return iterate(one, u, params, n)

        return T_map

    if not isinstance(model, AbstractFlowModel):
        raise TypeError(f"model must be a floodjax flow or map model, got {type(model).__name__}")
    if model.forcing_frequency(model.default_params()) is None:
        raise ValueError(
            f"{type(model).__name__} is autonomous: a stroboscopic map needs a periodically forced model"
        )
    n_fixed = n * options.steps_per_period if options.fixed else None

    def T_flow(u, params):
        T_forcing = forcing_period(model, params)
        return integrate(model, params, u, t0, t0 + n * T_forcing, options=options, n_fixed_steps=n_fixed)

    return T_flow


def map_and_jacobian(T: MapFn, u, params):
    """``(T(u), ∂T/∂u, status)`` in one forward-mode pass (``jax.jacfwd``)."""

    def f(v):
        out, st = T(v, params)
        return out, (out, st)

    jac, (out, st) = jax.jacfwd(f, has_aux=True)(u)
    return out, jac, st


class MapResult(NamedTuple):
    """Result of :func:`poincare_map`: the image, its status and optionally the Jacobian."""

    state: jnp.ndarray
    status: jnp.ndarray
    jacobian: Optional[jnp.ndarray] = None


def _poincare_impl(model, params, u0, period, t0, options, jacobian):
    T = make_map(model, period=period, t0=t0, options=options)
    if jacobian:
        out, jac, st = map_and_jacobian(T, u0, params)
        return MapResult(out, st, jac)
    out, st = T(u0, params)
    return MapResult(out, st, None)


_poincare_jit = eqx.filter_jit(_poincare_impl)


#: (id(model), id(params)) -> (weakref to model, weakref to params) of the last validated
#: pairs: parameter pytrees are immutable, so one validated object stays valid
_VALIDATED: dict = {}
_VALIDATED_MAX = 256


def validate_once(model, params) -> None:
    """``model.validate(params)`` unless this very parameter object was validated for this
    very model before (the objects are immutable; identity, checked through weak
    references, so a new object with the same values is validated again). Traced
    parameters are not validated (validate before compiling). This keeps the checked
    public calls within ~0.1 ms of the compiled work when they are called in a loop."""
    key = (id(model), id(params))
    hit = _VALIDATED.get(key)
    if hit is not None and hit[0]() is model and hit[1]() is params:
        return
    if not params_are_concrete(params):
        return
    model.validate(params)
    try:
        refs = (weakref.ref(model), weakref.ref(params))
    except TypeError:  # pragma: no cover - objects without weak references: no caching
        return
    if len(_VALIDATED) >= _VALIDATED_MAX:
        _VALIDATED.clear()
    _VALIDATED[key] = refs


def _prepare(model, params, u0):
    params = model.default_params() if params is None else params
    if not isinstance(u0, jax.core.Tracer):
        model.check_state(u0)
    u0 = jnp.asarray(u0, dtype=jnp.float64)
    validate_once(model, params)
    return params, u0


def poincare_map(
    model,
    params=None,
    u0=None,
    *,
    period: Optional[int] = None,
    t0: float = 0.0,
    options: IntegratorOptions = DEFAULT_OPTIONS,
    jacobian: bool = False,
    n_periods: Optional[int] = None,
) -> MapResult:
    """Apply T^N once: ``u0 ↦ u(t0 + N·2π/Ω)`` (or N iterates of a map model).

    `period` is N (default 1; `n_periods` is its deprecated former name); `t0` [s] is
    passed to the compiled program as an array, so a new section phase does not
    recompile. With ``jacobian=True`` the result also holds ∂T^N/∂u0 (the monodromy matrix
    of the N-periodic problem when u0 is a fixed point), from forward-mode autodiff. Works
    under ``jit`` and ``vmap`` (over ``u0`` and/or ``params``).
    """
    n = resolve_period(period, n_periods, "n_periods", "poincare_map")
    check_time(t0, "t0")
    if u0 is None:
        u0 = jnp.zeros(model.n_state)
    params, u0 = _prepare(model, params, u0)
    return _poincare_call(model, options, n, bool(jacobian))(params, u0, np.float64(t0))


#: (model, options, period, jacobian) -> a jax.jit of the map: dispatching a plain jitted
#: function costs ~10 µs where equinox's filter_jit re-flattens and hashes its static
#: arguments on every call (~1 ms measured)
_POINCARE_CALLS: dict = {}


def _poincare_call(model, options, period, jacobian):
    key = (model, options, period, jacobian)
    try:
        f = _POINCARE_CALLS.get(key)
    except TypeError:  # a model with array fields (unhashable): the filtered route
        return lambda params, u0, t0: _poincare_jit(model, params, u0, period, t0, options, jacobian)
    if f is None:
        if len(_POINCARE_CALLS) >= 256:
            _POINCARE_CALLS.clear()

        def run(params, u0, t0):
            return _poincare_impl(model, params, u0, period, t0, options, jacobian)

        f = _POINCARE_CALLS[key] = jax.jit(run)
    return f


@eqx.filter_jit
def _strobe_lanes_jit(system, params, u0, n_transient, n_samples):
    # the lane integrator's stroboscopic sampler, on one lane
    period = forcing_period(system.model, params)
    ts = system.t0 + period * jnp.arange(n_transient, n_transient + n_samples, dtype=jnp.float64)
    us = system.stroboscopic(params, u0[:, None], n_transient, n_samples)[..., 0]
    return ts, us, _finite_status(us[-1])


@eqx.filter_jit
def _strobe_diffrax_jit(model, params, u0, t0, n_transient, n_samples, options):
    # one diffrax solve saving at the sample times (adaptive, or fixed steps without the
    # fused kernels)
    period = forcing_period(model, params)
    ts = t0 + period * jnp.arange(n_transient, n_transient + n_samples, dtype=jnp.float64)
    n_fixed = (n_transient + n_samples - 1) * options.steps_per_period if options.fixed else None
    sol = solve_between(model, params, u0, t0, ts[-1], options=options, n_fixed_steps=n_fixed,
                        saveat=_diffrax().SaveAt(ts=ts))
    status = diffrax_status(sol.result, sol.ys[-1])
    ys = jnp.where(jnp.isfinite(sol.ys), sol.ys, jnp.nan)
    return ts, ys, status


def stroboscopic_samples(
    model: AbstractFlowModel,
    params=None,
    u0=None,
    *,
    n_transient: int = 100,
    n_samples: int = 31,
    t0: float = 0.0,
    options: IntegratorOptions = DEFAULT_OPTIONS,
):
    """Stroboscopic samples u(t0 + k·2π/Ω), k = n_transient … n_transient + n_samples − 1.

    The paper's Fig. 12a plots φ at k = 0 … 30 after the transient. With fixed steps
    (``options.steps_per_period``) and the fused kernels, the samples come from the one
    fixed-step stroboscopic sampler of floodjax, the lane integrator
    (:meth:`floodjax.lyapunov.lanes.LaneIntegrator.stroboscopic`, also used by
    :func:`floodjax.brute_force_sweep` and the stroboscopic scan quantities: the same
    samples through every route); otherwise from one ``diffrax.diffeqsolve`` saving at
    the sample times. `t0` is passed as an array (a new value does not recompile).

    Returns ``(ts, us, status)``; the last sample is the state to carry to the next
    parameter value in a sweep.
    """
    if not (isinstance(n_transient, int) and n_transient >= 0):
        raise ValueError(f"n_transient must be an integer >= 0, got {n_transient!r}")
    if not (isinstance(n_samples, int) and n_samples >= 1):
        raise ValueError(f"n_samples must be an integer >= 1, got {n_samples!r}")
    if n_transient + n_samples < 2:
        raise ValueError("need n_transient + n_samples >= 2")
    if u0 is None:
        u0 = jnp.zeros(model.n_state)
    params, u0 = _prepare(model, params, u0)
    forcing_period(model, model.default_params())  # ValueError for an autonomous model, before compiling
    check_time(t0, "t0")
    from .lyapunov.lanes import make_lane_integrator  # (imported here: floodjax.lyapunov imports this module's users)

    t0 = jnp.asarray(t0, dtype=jnp.float64)
    tab = options.tableau if (options.fused and model.fused_kernels) else None
    if options.fixed and tab is not None:

        system = make_lane_integrator(model, steps_per_period=options.steps_per_period, solver=options.solver,
                                      t0=t0, max_abs_state=jnp.inf)
        return _strobe_lanes_jit(system, params, u0, n_transient, n_samples)
    return _strobe_diffrax_jit(model, params, u0, t0, n_transient, n_samples, options)
