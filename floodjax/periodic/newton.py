"""Period-N fixed points of maps by Newton's method with autodiff Jacobians.

A period-N solution of a forced flow is a fixed point of T^N (paper, §4b):
T^N(u0) = u0 with T^k(u0) ≠ u0 for k < N. Newton's method solves
G(u) = T^N(u) − u = 0 with the Jacobian ∂T^N/∂u0 − I, where ∂T^N/∂u0 comes from
forward-mode autodiff through the integrator (Kawakami 1984 uses the variational
equations for the same derivative; floodjax lets JAX derive them).

:func:`newton_solve` is floodjax's one Newton iteration for square systems with an
autodiff Jacobian (pure, jittable, vmappable): :func:`newton_fixed_point` is it applied to
T(u) − u, and the continuation engine locates branch points with it. (The continuation
*corrector* is a different solver, see :mod:`floodjax.continuation.programs`: a bordered,
non-square system started from the previous point's Jacobian.) :func:`find_periodic_orbit`
is the checked public entry point for models, and :func:`find_fixed_point` the same for
any map written by a user.
"""

from __future__ import annotations

import math
from typing import Callable, NamedTuple, Optional

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..compilation_cache import persistent_filter_jit
from ..flow import DEFAULT_OPTIONS, IntegratorOptions, check_time
from ..models.base import AbstractFlowModel, float64_array
from ..poincare import MapFn, _check_n, _with_status, iterate, make_map, map_and_jacobian, resolve_period, validate_once
from ..poincare import orbit as map_orbit
from ..status import Status, raise_if_failed, status_message
from .floquet import FixedPointType, classify_multipliers, floquet_multipliers


class PeriodicOrbit(eqx.Module):
    """A fixed point of T^N with its Floquet multipliers.

    **Fields**

    - `state`: the fixed point u0 (at the section t0), model units (radians).
    - `period`: N.
    - `multipliers`: eigenvalues of ∂T^N/∂u0, sorted by modulus, largest first (complex).
    - `monodromy`: ∂T^N/∂u0 at `state`.
    - `residual`: max |T^N(u0) − u0| at `state`.
    - `iterations`: Newton iterations used.
    - `status`: a :class:`~floodjax.status.Status` code.
    - `orbit_points`: (N, n) the N points u0, T(u0), …, T^{N−1}(u0) on the section
      (``None`` if not computed).
    - `state_names`; `angle_states`: the indices of states that are angles or angular
      rates (the model's ``angle_states``: shown in degrees by :meth:`summary`).

    Under ``vmap`` every field gains a leading batch axis and every element has its own
    status. The convenience methods (:meth:`type`, :meth:`summary`) need concrete values.
    """

    state: jnp.ndarray
    multipliers: jnp.ndarray
    monodromy: jnp.ndarray
    residual: jnp.ndarray
    iterations: jnp.ndarray
    status: jnp.ndarray
    period: int = eqx.field(static=True, default=1)
    orbit_points: Optional[jnp.ndarray] = None
    state_names: tuple = eqx.field(static=True, default=())
    angle_states: tuple = eqx.field(static=True, default=())

    @property
    def converged(self) -> bool:
        return int(self.status) == Status.SUCCESS

    @property
    def stats(self) -> dict:
        """``{"iterations": Newton iterations, "residual": max|T^N(u0) − u0|}`` (concrete
        values only)."""
        return {"iterations": int(self.iterations), "residual": float(self.residual)}

    @property
    def stable(self) -> bool:
        """All multipliers strictly inside the unit circle."""
        return bool(np.all(np.abs(np.asarray(self.multipliers)) < 1.0))

    @property
    def n_unstable(self) -> int:
        return int(np.sum(np.abs(np.asarray(self.multipliers)) > 1.0))

    def type(self, tol: float = 1e-6) -> FixedPointType:
        """Kawakami's type ``ₖD`` / ``ₖI`` (see :mod:`floodjax.periodic.floquet`)."""
        return classify_multipliers(self.multipliers, self.period, tol=tol)

    @property
    def minimal_period(self) -> int:
        """The least k dividing N with T^k(u0) = u0 (to 1e-7 relative), from
        `orbit_points`; N when unknown."""
        if self.orbit_points is None:
            return self.period
        pts = np.asarray(self.orbit_points)
        u = pts[0]
        scale = 1.0 + np.max(np.abs(u))
        for k in range(1, self.period):
            if self.period % k == 0 and np.max(np.abs(pts[k] - u)) < 1e-7 * scale:
                return k
        return self.period

    def summary(self, degrees: bool = True) -> dict:
        """A JSON-ready dict: state (degrees for angles if `degrees`), multipliers, type,
        residual, iterations, status. The multipliers and the type are left out unless
        the solve converged (a failed solve's last iterate is not a periodic solution, so
        its Jacobian says nothing about one's stability)."""
        st = np.asarray(self.state, dtype=float)
        names = list(self.state_names) if self.state_names else [f"u{i}" for i in range(st.size)]
        state = {}
        for i, n in enumerate(names):
            if degrees and i in self.angle_states:
                key = n + ("_deg_per_s" if n.endswith("_dot") else "_deg")
                state[key] = float(np.degrees(st[i]))
            else:
                state[n] = float(st[i])
        mu = np.asarray(self.multipliers)
        out = {
            "period": self.period,
            "status": Status(int(self.status)).name,
            "message": status_message(self.status),
            "state": state,
            "residual": float(self.residual),
            "iterations": int(self.iterations),
        }
        if self.converged and np.all(np.isfinite(mu)):
            t = self.type()
            out.update(
                multipliers=[{"re": float(m.real), "im": float(m.imag), "abs": float(abs(m))} for m in mu],
                stable=t.stable,
                n_unstable=t.n_unstable,
                type=t.label(unicode=False),
                type_unicode=t.label(),
                hyperbolic=t.hyperbolic,
                minimal_period=self.minimal_period,
            )
        return out


class NewtonSolution(NamedTuple):
    """Result of :func:`newton_solve`: `y` (the last iterate), `residual` (max|R(y)|),
    `aux` (what `evaluate` returned beside R and J, at `y`), `iterations` (Newton steps),
    `status` (a :class:`~floodjax.status.Status` code), `last_step` (max |Δy| over the
    `xtol_slice` components in the last step; inf before the first)."""

    y: jnp.ndarray
    residual: jnp.ndarray
    aux: object
    iterations: jnp.ndarray
    status: jnp.ndarray
    last_step: jnp.ndarray


def newton_solve(
    evaluate: Callable,
    y0,
    *,
    tol,
    max_iter,
    xtol=math.inf,
    xtol_slice: Optional[tuple] = None,
    max_step=math.inf,
) -> NewtonSolution:
    """Newton's method for a square system R(y) = 0 (pure, traceable, vmappable).

    `evaluate(y)` returns ``(R, J, aux, status)``: the residual, its Jacobian (from
    autodiff), anything to carry along, and the status of the evaluation (a failed map:
    the iteration stops with it). From y0, y ← y − J⁻¹R, each step scaled down to at most
    `max_step` in the max-norm, until max|R| < `tol` and (with a finite `xtol`) the last
    step changed the components ``y[lo:hi]`` (`xtol_slice` = (lo, hi); all of y by
    default) by less than `xtol`. `tol`, `xtol`, `max_step` and `max_iter` may be traced.

    Statuses: SUCCESS, NEWTON_NOT_CONVERGED (the budget `max_iter` of steps used up),
    SINGULAR_JACOBIAN (a non-finite step), NONFINITE (a non-finite residual), or the
    failure status of `evaluate`. The result (and `aux`) is at the last evaluated iterate,
    after at most `max_iter` steps and `max_iter` + 1 evaluations.
    """
    lo, hi = (0, None) if xtol_slice is None else xtol_slice
    xtol_on = jnp.isfinite(xtol)
    # `evaluate` is traced once, inside the loop (it is the expensive part to compile)
    shapes = jax.eval_shape(evaluate, y0)
    ev0 = jax.tree_util.tree_map(lambda a: jnp.zeros(a.shape, a.dtype), shapes[:3])

    def cond(c):
        return c[2] == -1

    def body(c):
        y, it, _status, dq, _ev, _res = c
        R, J, aux, st = evaluate(y)
        res = jnp.max(jnp.abs(R))
        finite = jnp.all(jnp.isfinite(R))
        conv = (res < tol) & ((dq < xtol) | ~xtol_on)
        status = jnp.where(
            st != Status.SUCCESS, st, jnp.where(~finite, Status.NONFINITE, jnp.where(conv, Status.SUCCESS, -1))
        )
        go = (status == -1) & (it < max_iter)
        dy = jnp.linalg.solve(J, -R)
        ok = jnp.all(jnp.isfinite(dy))
        dy = dy / jnp.maximum(1.0, jnp.max(jnp.abs(dy)) / max_step)
        move = go & ok
        y_new = jnp.where(move, y + dy, y)
        dq_new = jnp.where(move, jnp.max(jnp.abs(dy[lo:hi])), dq)
        status = jnp.where(go & ~ok, Status.SINGULAR_JACOBIAN, status)
        status = jnp.where((status == -1) & ~go, Status.NEWTON_NOT_CONVERGED, status)
        return (y_new, it + move.astype(jnp.int32), status.astype(jnp.int32), dq_new, (R, J, aux), res)

    init = (y0, jnp.asarray(0, jnp.int32), jnp.asarray(-1, jnp.int32), jnp.asarray(jnp.inf), ev0, jnp.asarray(jnp.inf))
    y, it, status, dq, (R, J, aux), res = jax.lax.while_loop(cond, body, init)
    return NewtonSolution(y, res, aux, it, status, dq)


class FixedPoint(NamedTuple):
    """Result of :func:`newton_fixed_point` (unpacks as a tuple): `u`, `Tu` = T(u),
    `jacobian` = ∂T/∂u at `u` (the monodromy matrix at convergence), `residual`
    (max|T(u) − u|), `iterations`, `status`."""

    u: jnp.ndarray
    Tu: jnp.ndarray
    jacobian: jnp.ndarray
    residual: jnp.ndarray
    iterations: jnp.ndarray
    status: jnp.ndarray


def newton_fixed_point(
    T: MapFn,
    params,
    u_guess,
    *,
    tol=1e-10,
    max_iter=30,
    max_step=1.0,
) -> FixedPoint:
    """Newton's method for T(u) = u (pure, traceable, vmappable): :func:`newton_solve` on
    R(u) = T(u) − u with J = ∂T/∂u − I from forward-mode autodiff.

    Each step is limited to `max_step` in the max-norm; stops when max|T(u) − u| < `tol`.
    `tol`, `max_iter` and `max_step` may be arrays (a new value does not recompile).

    **Returns** a :class:`FixedPoint` ``(u, Tu, jacobian, residual, iterations, status)``
    where `jacobian` is ∂T/∂u at the returned `u`.
    """
    u_guess = jnp.asarray(u_guess, dtype=jnp.float64)
    eye = jnp.eye(u_guess.shape[0])

    def evaluate(u):
        Tu, J, st = map_and_jacobian(T, u, params)
        return Tu - u, J - eye, (Tu, J), st

    sol = newton_solve(evaluate, u_guess, tol=tol, max_iter=max_iter, max_step=max_step)
    Tu, J = sol.aux
    return FixedPoint(sol.y, Tu, J, sol.residual, sol.iterations, sol.status)


def _solve(T_builder, params, u_guess, tol, max_iter, max_step):
    T = T_builder()
    u, Tu, J, res, it, status = newton_fixed_point(T, params, u_guess, tol=tol, max_iter=max_iter, max_step=max_step)
    finite = jnp.all(jnp.isfinite(J))
    mu = floquet_multipliers(jnp.where(finite, J, 0.0))
    mu = jnp.where(finite, mu, jnp.nan + 0j)
    return u, J, mu, res, it, status


# traced once per machine for floodjax models (compilation_cache.persistent_filter_jit)
_solve_jit = persistent_filter_jit(_solve, "periodic.newton.solve")


class _MapBuilder(eqx.Module):
    """A hashable recipe for the map (so compiled code is cached per model and options;
    the section phase `t0` is an array, traced)."""

    model: object
    period: int
    t0: jnp.ndarray
    options: IntegratorOptions

    def __call__(self):
        return make_map(self.model, period=self.period, t0=self.t0, options=self.options)


class _UserMap(eqx.Module):
    """T^N of a user's map (through :func:`floodjax.poincare.iterate`)."""

    fn: object
    period: int

    def __call__(self):
        one, n = _with_status(self.fn), self.period
        return lambda u, params: iterate(one, u, params, n)


def _orbit_points(builder_one, params, u, N):
    """u, T(u), …, T^{N−1}(u) with the single-period map."""
    return map_orbit(builder_one(), u, params, N)


_orbit_points_jit = eqx.filter_jit(_orbit_points)


def _warmup(builder, params, u):
    return builder()(u, params)


_warmup_jit = persistent_filter_jit(_warmup, "periodic.newton.warmup")


def _newton_arrays(tol, max_iter, max_step):
    """The Newton settings as arrays (traced by the compiled solver: no recompilation)."""
    return float64_array(tol), float64_array(max_iter, np.int32), float64_array(max_step)


def _check_newton_args(tol, max_iter, max_step):
    for name, v in (("tol", tol), ("max_step", max_step)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise TypeError(f"{name} must be a number, got {type(v).__name__}")
        if not (0 < v < math.inf):
            raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
    if isinstance(max_iter, bool) or not (isinstance(max_iter, (int, np.integer)) and max_iter >= 1):
        raise ValueError(f"max_iter must be an integer >= 1, got {max_iter!r}")


def find_periodic_orbit(
    model,
    params=None,
    u_guess=None,
    *,
    period: int = 1,
    t0: float = 0.0,
    options: IntegratorOptions = DEFAULT_OPTIONS,
    tol: float = 1e-10,
    max_iter: int = 30,
    max_step: float = 1.0,
    n_warmup: int = 0,
    throw: bool = False,
) -> PeriodicOrbit:
    """A period-N solution of a forced flow (or a period-N point of a map model).

    **Arguments**

    - `model`: a floodjax model; `params`: its parameters (default: the model's).
    - `u_guess`: the starting state (model units; radians). Default: the origin; for the
      flooded ship, the static heel under A0.
    - `period`: N ≥ 1; `t0`: the phase of the Poincaré section.
    - `options`: integrator settings for the map.
    - `tol`: Newton stops when max|T^N(u) − u| < tol; `max_iter`, `max_step` (max-norm
      limit of one Newton step).
    - `n_warmup`: forcing periods (map iterates) applied to the guess before Newton
      starts, so that a guess in the basin of a stable solution lands close to it.
    - `throw`: raise on failure instead of returning a failure status.

    **Returns** a :class:`PeriodicOrbit` (multipliers sorted by modulus, status).

    **Raises** ``ValueError`` for bad parameters, a bad state, or N < 1.
    """
    N = _check_n(period)
    _check_newton_args(tol, max_iter, max_step)
    check_time(t0, "t0")
    params = model.default_params() if params is None else params
    if u_guess is None:
        u_guess = model.rest_state(params)
    if not isinstance(u_guess, jax.core.Tracer):
        model.check_state(u_guess, "u_guess")
    u_guess = jnp.asarray(u_guess, dtype=jnp.float64)
    validate_once(model, params)
    if not (isinstance(n_warmup, int) and n_warmup >= 0):
        raise ValueError(f"n_warmup must be an integer >= 0, got {n_warmup!r}")
    t0a = float64_array(t0)
    if n_warmup:
        warm, st = _warmup_jit(_MapBuilder(model, n_warmup, t0a, options), params, u_guess)
        if int(st) == Status.SUCCESS:
            u_guess = warm
    builder = _MapBuilder(model, N, t0a, options)
    u, J, mu, res, it, status = _solve_jit(builder, params, u_guess, *_newton_arrays(tol, max_iter, max_step))
    pts = None
    if N > 1 and int(status) == Status.SUCCESS:
        pts = _orbit_points_jit(_MapBuilder(model, 1, t0a, options), params, u, N)
    elif N == 1:
        pts = jax.device_put(np.asarray(u)[None])  # (u[None] would dispatch a program)
    orbit = PeriodicOrbit(
        state=u,
        multipliers=mu,
        monodromy=J,
        residual=res,
        iterations=it,
        status=status,
        period=N,
        orbit_points=pts,
        state_names=model.state_names,
        angle_states=model.angle_states if isinstance(model, AbstractFlowModel) else (),
    )
    if throw:
        raise_if_failed(status, f"find_periodic_orbit(period={N})")
    return orbit


def find_fixed_point(
    map_fn,
    params,
    u_guess,
    *,
    period: Optional[int] = None,
    tol: float = 1e-10,
    max_iter: int = 30,
    max_step: float = 1.0,
    throw: bool = False,
    n_iterates: Optional[int] = None,
) -> PeriodicOrbit:
    """A fixed point of the N-th iterate of any user map ``map_fn(u, params) -> u'``
    (or ``-> (u', status)``); same result object as :func:`find_periodic_orbit`.

    `period` is N (default 1); `n_iterates` is its deprecated former name.
    """
    N = resolve_period(period, n_iterates, "n_iterates", "find_fixed_point")
    _check_newton_args(tol, max_iter, max_step)
    u_guess = jnp.asarray(u_guess, dtype=jnp.float64)
    if u_guess.ndim != 1:
        raise ValueError(f"u_guess must be a 1-d state vector, got shape {u_guess.shape}")
    u, J, mu, res, it, status = _solve_jit(_UserMap(map_fn, N), params, u_guess, *_newton_arrays(tol, max_iter, max_step))
    pts = _orbit_points_jit(_UserMap(map_fn, 1), params, u, N) if N > 1 else u[None]
    orbit = PeriodicOrbit(
        state=u, multipliers=mu, monodromy=J, residual=res, iterations=it, status=status, period=N, orbit_points=pts
    )
    if throw:
        raise_if_failed(status, f"find_fixed_point(period={N})")
    return orbit
