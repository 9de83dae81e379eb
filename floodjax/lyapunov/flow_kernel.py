"""The Lyapunov spectrum of a flow: the lane kernel (:func:`flow_spectrum_lanes`, used by
:func:`lyapunov_spectrum` and by the parameter scans) and the public entry point.

Benettin et al. (1980); Shimada & Nagashima (1979): the state and k tangent vectors are
advanced together by the :class:`~floodjax.lyapunov.lanes.LaneIntegrator`, the tangent
dynamics ∂F/∂u · V from :func:`jax.linearize` of the model's vector field, and the
tangent basis is re-orthonormalised once per period by
:func:`floodjax.lyapunov.qr.reorthonormalize`.
"""

from __future__ import annotations

import time
from typing import Callable, Optional

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike

from ..compilation_cache import filter_jit_with_options
from ..models.base import AbstractFlowModel, AbstractParams, as_real_array, params_are_concrete
from ..status import Status, raise_if_failed
from .failures import explain_lane_failures
from .lanes import LaneIntegrator, batch_size, lane_compiler_options, lane_integrator_from_options
from .options import LyapunovOptions, history_blocks
from .qr import reorthonormalize
from .results import LyapunovSpectrum

__all__ = ["lyapunov_spectrum", "flow_spectrum_lanes", "default_state"]


def flow_spectrum_lanes(system: LaneIntegrator, params, u0, *, k: int, n_transient: int, n_align: int,
                        n_average: int, history_points: int, divergence: bool):
    """The Lyapunov kernel on a lane batch (traceable; no input checks).

    `params` leaves () or (B,), `u0` (n, B). Returns a dict with ``exponents`` (k, B),
    ``history`` (H, k, B), ``history_periods`` (H,), ``state`` (n, B), ``status`` (B,),
    ``interval`` () or (B,), with `divergence` ``mean_divergence`` (B,), and
    ``failure``: the lanes' period-granular failure record, ``period`` (B,) and
    ``start`` (n, B) (:class:`~floodjax.lyapunov.lanes.LaneFailures`; located and
    classified on the host by :func:`~floodjax.lyapunov.failures.explain_lane_failures`).
    """
    n, B = u0.shape
    tau, h = system.period_and_step(params)
    forcing = system.forcing(params, u0)
    u, fail = system.run_tracked(params, u0, n_transient, system.no_failures(u0), 0, forcing)
    field = system.tangent_field(params, h, k, divergence, forcing)
    Q0 = jnp.broadcast_to(jnp.eye(n, k, dtype=u.dtype)[:, :, None], (n, k, B))

    def one_period(u, Q, d, fail, m):
        y = (u, Q, d) if divergence else (u, Q)
        y = system.advance(field, y, params, h, forcing)
        u1, fail = system.track(fail, m, u, y[0])
        Q1, logr = reorthonormalize(y[1])
        return u1, Q1, logr, (y[2] if divergence else None), fail

    zeros_d = jnp.zeros((B,), u.dtype) if divergence else None
    H, L, rem = history_blocks(n_average, history_points)

    # One scan over the alignment and averaging periods (one compiled copy of the
    # tangent step): the log R_ii are summed from period n_align on, and the running sum
    # is written to the history buffer at the checkpoints rem + L, rem + 2L, ...
    def body(carry, m):
        u, Q, acc, d, hist, fail = carry
        navg = m - n_align + 1  # periods averaged once this one is done
        d_in = jnp.where(navg == 1, 0.0, d) if divergence else None
        u, Q, logr, d, fail = one_period(u, Q, d_in, fail, m + n_transient)
        acc = acc + jnp.where(navg >= 1, logr, 0.0)
        is_ck = (navg > rem) & ((navg - rem) % L == 0)
        idx = jnp.clip((navg - rem) // L - 1, 0, H - 1)
        old = jax.lax.dynamic_index_in_dim(hist, idx, 0, keepdims=False)
        hist = jax.lax.dynamic_update_index_in_dim(hist, jnp.where(is_ck, acc, old), idx, 0)
        return (u, Q, acc, d, hist, fail), None

    acc0 = jnp.zeros((k, B), u.dtype)
    hist0 = jnp.zeros((H, k, B), u.dtype)
    carry = (u, Q0, acc0, zeros_d, hist0, fail)
    carry, _ = jax.lax.scan(body, carry, jnp.arange(n_align + n_average))
    u, Q, acc, d, accs, fail = carry
    periods = rem + L * jnp.arange(1, H + 1, dtype=jnp.float64)
    tau_b = jnp.broadcast_to(tau, (B,))
    history = accs / (periods[:, None, None] * tau_b[None, None, :])
    exps = acc / (n_average * tau_b)
    # The Gram–Schmidt order converges to decreasing exponents; in a short run two nearly
    # equal ones (e.g. of a rotating pair) can still be swapped: sort, history alike.
    order = jnp.argsort(-jnp.where(jnp.isfinite(exps), exps, -jnp.inf), axis=0)
    exps = jnp.take_along_axis(exps, order, axis=0)
    history = jnp.take_along_axis(history, jnp.broadcast_to(order[None], history.shape), axis=1)
    finite = jnp.all(jnp.isfinite(exps), axis=0) & jnp.all(jnp.isfinite(u), axis=0)
    status = jnp.where(finite, Status.SUCCESS, Status.NONFINITE).astype(jnp.int32)
    exps = jnp.where(finite, exps, jnp.nan)
    history = jnp.where(finite, history, jnp.nan)
    out = dict(exponents=exps, history=history, history_periods=periods, state=u, status=status, interval=tau,
               failure={"period": fail.period, "start": fail.start})
    if divergence:
        out["mean_divergence"] = jnp.where(finite, d / (n_average * tau_b), jnp.nan)
    return out


def _spectrum_call(system, params, u0, k, n_transient, n_align, n_average, history_points, divergence):
    out = flow_spectrum_lanes(
        system, params, u0, k=k, n_transient=n_transient, n_align=n_align, n_average=n_average,
        history_points=history_points, divergence=divergence,
    )
    # lanes-last kernel output -> points-first arrays
    for name in ("exponents", "history", "state"):
        out[name] = jnp.moveaxis(out[name], -1, 0)
    out["interval"] = jnp.broadcast_to(out["interval"], out["status"].shape)
    return out


def _spectrum_jit(system, params, u0, k, *args):
    """The compiled spectrum kernel, with :func:`~floodjax.lyapunov.lanes.lane_compiler_options`."""
    return filter_jit_with_options(_spectrum_call, lane_compiler_options(system.model, k))(system, params, u0, k, *args)


def default_state(model, params) -> np.ndarray:
    """The model's rest state (:meth:`rest_state`) at the first point of a batch."""
    p1 = jax.tree_util.tree_map(lambda x: x if jnp.ndim(x) == 0 else x[0], params)
    return np.asarray(model.rest_state(p1))


def _check_flow_inputs(model, params, u0, options):
    if not isinstance(model, AbstractFlowModel):
        raise TypeError(
            f"model must be a floodjax flow model, got {type(model).__name__} "
            "(use map_lyapunov_spectrum for maps)"
        )
    if not isinstance(options, LyapunovOptions):
        raise TypeError(f"options must be a LyapunovOptions, got {type(options).__name__}")
    if params is None:
        params = model.default_params()
    if params_are_concrete(params):
        model.validate(params)
    n = model.n_state
    k = n if options.n_exponents is None else options.n_exponents
    if k > n:
        raise ValueError(f"n_exponents must be <= the state dimension {n}, got {k}")
    for x in jax.tree_util.tree_leaves(params):
        if np.ndim(x) > 1:
            raise ValueError("batched parameters must be 1-d arrays (one value per point)")
    B = batch_size(params)
    if u0 is None:
        u0 = default_state(model, params)
    u0 = as_real_array(u0, "u0")
    if u0.ndim == 2 and u0.shape[-1] == n:
        if B is not None and u0.shape[0] != B:
            raise ValueError(f"u0 has {u0.shape[0]} states for {B} parameter points")
        B = u0.shape[0] if B is None else B
    elif u0.shape != (n,):
        raise ValueError(f"u0 must have shape ({n},) or (B, {n}) for {type(model).__name__} {model.state_names}, got {u0.shape}")
    if not np.all(np.isfinite(u0)):
        raise ValueError("u0 must be finite")
    return params, u0, k, B


def lyapunov_spectrum(
    model: AbstractFlowModel,
    params: Optional[AbstractParams] = None,
    u0: Optional[ArrayLike] = None,
    *,
    options: LyapunovOptions = LyapunovOptions(),
    throw: bool = False,
) -> LyapunovSpectrum:
    """The Lyapunov spectrum of a flow model at one parameter point or a batch of them.

    **Arguments**

    - `model`: a floodjax flow model (forced or autonomous).
    - `params`: its parameters (default: the model's defaults). A batch of B points:
      give 1-d arrays of length B for the parameters that vary, e.g.
      ``p.replace(A1=jnp.linspace(0, 0.8, 81))``; all B spectra are integrated as one
      vectorised batch.
    - `u0`: initial state (n,) or (B, n) (default: the model's rest state, e.g. the
      static heel of the flooded ship).
    - `options`: :class:`~floodjax.lyapunov.LyapunovOptions`.
    - `throw`: raise :class:`~floodjax.status.FloodjaxError` if a (single) point fails.

    **Returns** a :class:`~floodjax.lyapunov.LyapunovSpectrum` (fields with a leading
    axis B for a batch), exponents per unit time (1/s for the flooded ship).

    **Raises** ``ValueError``/``TypeError`` for bad input, before compiling;
    ``ValueError`` naming the model if ``options.forcing_table`` is
    ``ForcingTable.JAXPR`` and the splitter fails.

    Algorithm: Benettin et al. (1980), Shimada & Nagashima (1979); see
    :mod:`floodjax.lyapunov`.
    """
    params, u0, k, B = _check_flow_inputs(model, params, u0, options)
    batched = B is not None
    Bn = B if batched else 1
    u0b = np.broadcast_to(u0[:, None], (model.n_state, Bn)) if u0.ndim == 1 else u0.T
    pb = params if batched else jax.tree_util.tree_map(jnp.asarray, params)
    system = lane_integrator_from_options(model, options)
    t_start = time.perf_counter()
    out = _spectrum_jit(
        system, pb, jnp.asarray(u0b), k, options.n_transient, options.n_align, options.n_average,
        options.history_points, options.divergence,
    )
    out = jax.block_until_ready(out)
    # failed lanes: located (compiled apart, only when some failed) and classified
    rec = out.pop("failure")
    cls = explain_lane_failures(system, model, jax.tree_util.tree_map(np.asarray, pb), point_params(pb, batched),
                                np.asarray(out["status"]), np.asarray(rec["period"]), np.asarray(rec["start"]))
    out.update(cls, status=jnp.asarray(cls["status"]))
    stats = {
        "wall_time_s": time.perf_counter() - t_start,
        "n_points": Bn,
        "n_periods": options.n_periods,
        "n_steps": options.n_periods * options.steps_per_period,
        "steps_per_period": options.steps_per_period,
    }
    res = _to_result(out, model, batched, stats)
    if throw and not batched:
        why = res.failure_message()
        raise_if_failed(res.status, f"lyapunov_spectrum({type(model).__name__})" + (f" ({why})" if why else ""))
    return res


def point_params(params, batched: bool) -> Callable[[int], AbstractParams]:
    """params_of(i): the parameters of point i of a (possibly) batched set (leaves () or
    (B,))."""
    if not batched:
        return lambda i: params
    return lambda i: jax.tree_util.tree_map(lambda x: x if np.ndim(x) == 0 else np.asarray(x)[i], params)


def _to_result(out, model, batched: bool, stats: dict) -> LyapunovSpectrum:
    ex, hist, st, status, tau = out["exponents"], out["history"], out["state"], out["status"], out["interval"]
    md = out.get("mean_divergence")
    fail = {k: out[k] for k in ("failure_reason", "failure_period", "failure_time", "failure_state")}
    units = "1/s" if model.forcing_frequency(model.default_params()) is not None else "1/time"
    if not batched:
        ex, hist, st, status, tau = ex[0], hist[0], st[0], status[0], tau[0]
        md = None if md is None else md[0]
        # a healthy point has no failure fields
        fail = {k: (v[0] if int(fail["failure_period"][0]) >= 0 else None) for k, v in fail.items()}
    return LyapunovSpectrum(
        **fail,
        exponents=ex,
        history=hist,
        history_periods=out["history_periods"],
        interval=tau,
        state=st,
        status=status,
        mean_divergence=md,
        stats=stats,
        units=units,
        state_names=tuple(model.state_names),
        angle_states=tuple(model.angle_states),
    )
