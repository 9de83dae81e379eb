"""Brute-force stroboscopic bifurcation diagrams (the paper's Fig. 12a) and stroboscopic
indicators (spread, period) for parameter scans.

A *sweep* steps one parameter through a list of values; at each value the flow is
integrated for `n_transient` forcing periods from the state left by the previous value
(so coexisting attractors and hysteresis show), then the stroboscopic samples
u(t0 + k·2π/Ω), k = 0 … n_samples − 1, are recorded. Sweeping upward and downward gives
the two branches of a hysteresis loop. Independent sweeps (directions, other values of a
second parameter, other initial states) are integrated together as one lane batch by
the same fixed-step kernel as the Lyapunov spectra (:mod:`floodjax.lyapunov`).

This is the classical "brute-force" bifurcation diagram (e.g. Parker & Chua 1989,
*Practical numerical algorithms for chaotic systems*, §7), complementary to the
continuation of periodic solutions.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import time
import warnings
from typing import Optional, Sequence

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike

from .flow import MAX_ABS_T0
from .lyapunov.flow_kernel import default_state, lyapunov_spectrum
from .lyapunov.lanes import LaneIntegrator, batch_size, make_lane_integrator
from .lyapunov.options import LyapunovOptions, check_explicit_solver, check_ints
from .lyapunov.results import LyapunovSpectrum
from .models.base import AbstractFlowModel, AbstractParams, params_are_concrete
from .status import FloodjaxError, Status

__all__ = [
    "SweepDirection",
    "SweepOptions",
    "SweepResult",
    "brute_force_sweep",
    "sweep_lyapunov",
    "stroboscopic_spread",
    "detect_period",
]


class SweepDirection(str, enum.Enum):
    """The direction in which a brute-force sweep steps through the parameter values
    (a string enumeration: ``SweepDirection.UP == "up"``)."""

    UP = "up"
    DOWN = "down"


class SweepOptions(eqx.Module):
    """Settings of a brute-force sweep (immutable; checked on construction).

    **Fields**

    - `directions`: a tuple of :class:`SweepDirection` (default both, up then down):
      every sweep is run in each of them.
    - `n_transient`: forcing periods integrated at each value before sampling (100).
    - `n_samples`: stroboscopic samples k = 0 … n_samples − 1 at each value (31, as in
      the paper's Fig. 12a).
    - `steps_per_period`, `solver`: the fixed-step Runge–Kutta integration (default
      Dopri8 at 30 steps per period: error per period ~1e-11 on the flooded ship).
    - `t0`: phase of the section [s] (an array in the compiled kernel: a new value does
      not recompile).
    - `restart_on_failure`: a sweep whose state blew up restarts from `u0` at the next
      value (the failed value keeps its ``NONFINITE`` status).
    - `max_abs_state`: bound beyond which a state counts as blown up.
    """

    directions: tuple = eqx.field(default=(SweepDirection.UP, SweepDirection.DOWN), converter=tuple)
    n_transient: int = 100
    n_samples: int = 31
    steps_per_period: int = 30
    solver: diffrax.AbstractSolver = diffrax.Dopri8()
    t0: float = 0.0
    restart_on_failure: bool = True
    max_abs_state: float = 1e6

    def __check_init__(self):
        d = self.directions
        if not d or not all(isinstance(x, SweepDirection) for x in d) or len(set(d)) != len(d):
            raise ValueError(
                "directions must be a non-empty tuple of distinct floodjax.SweepDirection members "
                f"(SweepDirection.UP, SweepDirection.DOWN), got {d!r}"
            )
        check_ints(self, (("n_transient", 0), ("n_samples", 1), ("steps_per_period", 1)))
        check_explicit_solver(self.solver)
        if not (isinstance(self.t0, (int, float, np.floating)) and not isinstance(self.t0, bool)
                and math.isfinite(self.t0) and abs(self.t0) <= MAX_ABS_T0):
            raise ValueError(f"t0 must be a finite number with |t0| <= {MAX_ABS_T0:g} s, got {self.t0!r}")
        if not isinstance(self.restart_on_failure, bool):
            raise TypeError(f"restart_on_failure must be True or False, got {self.restart_on_failure!r}")
        if not (isinstance(self.max_abs_state, (int, float, np.floating)) and self.max_abs_state > 0):
            raise ValueError(f"max_abs_state must be > 0, got {self.max_abs_state!r}")

    def replace(self, **changes) -> "SweepOptions":
        """A copy with some fields changed (checked again)."""
        return dataclasses.replace(self, **changes)

    def lane_integrator(self, model: AbstractFlowModel) -> LaneIntegrator:
        """The lane integrator these settings describe."""
        return make_lane_integrator(model, steps_per_period=self.steps_per_period, solver=self.solver, t0=self.t0,
                                    max_abs_state=self.max_abs_state)


class SweepResult(eqx.Module):
    """Result of :func:`brute_force_sweep`.

    **Fields** (S sweeps, V parameter values, K samples, n states)

    - `parameter`: the swept parameter's name; `values` (V,) in ascending order.
    - `samples`: (S, V, K, n) stroboscopic samples; ``samples[s, j]`` belongs to
      ``values[j]`` for every sweep, whatever its direction.
    - `status`: (S, V) a :class:`~floodjax.status.Status` code per sweep and value.
    - `directions`: (S,) the :class:`SweepDirection` of every sweep.
    - `sweep_params`: the parameters of every sweep (leaves () or (S,)), without the
      swept parameter's values.
    - `period`: (S,) the forcing period 2π/Ω of each sweep [s].
    - `stats`: a dict: ``wall_time_s`` (compilation included on the first call),
      ``n_sweeps``, ``n_values``, ``n_points`` (sweeps × values), ``n_steps`` (Runge–Kutta
      steps per sweep).
    - `state_names`, `angle_states` (indices of the states given in degrees by
      :meth:`component`).
    """

    parameter: str = eqx.field(static=True)
    values: jnp.ndarray
    samples: jnp.ndarray
    status: jnp.ndarray
    directions: tuple = eqx.field(static=True)
    sweep_params: AbstractParams
    period: jnp.ndarray
    stats: dict = eqx.field(default_factory=dict)
    state_names: tuple = eqx.field(static=True, default=())
    angle_states: tuple = eqx.field(static=True, default=())

    @property
    def n_sweeps(self) -> int:
        return int(self.samples.shape[0])

    def component(self, name: str, degrees: bool = True) -> np.ndarray:
        """(S, V, K) samples of one state component (angle states in degrees by default;
        other states as they are)."""
        if name not in self.state_names:
            raise KeyError(f"no state {name!r}; states are {self.state_names}")
        i = self.state_names.index(name)
        x = np.asarray(self.samples[..., i])
        return np.degrees(x) if (degrees and i in self.angle_states) else x

    def start_states(self) -> np.ndarray:
        """(S, V, n) the first sample of every value: a state on the attractor reached
        there, used as the initial state of :func:`sweep_lyapunov`."""
        return np.asarray(self.samples[:, :, 0, :])


def stroboscopic_spread(samples, component: int = 0):
    """max − min over the samples of one component: 0 for a period-1 response, the size
    of the stroboscopic set otherwise. `samples` (K, n, B) -> (B,)."""
    x = samples[:, component]
    return jnp.max(x, axis=0) - jnp.min(x, axis=0)


def detect_period(samples, max_period: int = 16, tol: float = 1e-6):
    """The smallest p ≤ `max_period` with |u_{k+p} − u_k| ≤ tol (1 + |u_k|) for every
    component and every k of the samples; 0 when there is none (quasi-periodic, chaotic,
    or a longer period / slower transient). `samples` (K, n, B) -> (B,) int32.

    The K samples must cover at least two repetitions of `max_period`
    (K ≥ 2·max_period); a lane with a non-finite sample gives −1."""
    K = samples.shape[0]
    if K < 2 * max_period:
        raise ValueError(f"detect_period needs at least 2*max_period = {2 * max_period} samples, got {K}")
    period = jnp.zeros(samples.shape[-1], jnp.int32)
    found = jnp.zeros(samples.shape[-1], bool)
    for p in range(1, max_period + 1):
        a, b = samples[p:], samples[:-p]
        ok = jnp.all(jnp.abs(a - b) <= tol * (1.0 + jnp.abs(b)), axis=(0, 1))
        period = jnp.where(~found & ok, p, period)
        found = found | ok
    bad = ~jnp.all(jnp.isfinite(samples), axis=(0, 1))
    return jnp.where(bad, -1, period).astype(jnp.int32)


class _SweepKernel(eqx.Module):
    system: LaneIntegrator
    parameter: str = eqx.field(static=True)
    n_transient: int = eqx.field(static=True)
    n_samples: int = eqx.field(static=True)
    restart: bool = eqx.field(static=True)

    def __call__(self, params, u0, values, up):
        # params leaves () or (L,), u0 (n, L), values (V,), up (L,) bool
        V = values.shape[0]

        def body(u, i):
            val = jnp.where(up, values[i], values[V - 1 - i])
            p = params.replace(**{self.parameter: val})
            if self.restart:
                u = jnp.where(jnp.all(jnp.isfinite(u), axis=0), u, u0)
            # n_samples + 1 samples: the last (one period after the last kept sample) is
            # the state the next value starts from
            s = self.system.stroboscopic(p, u, self.n_transient, self.n_samples + 1)
            s, u_next = s[:-1], s[-1]
            ok = jnp.all(jnp.isfinite(s), axis=(0, 1))
            st = jnp.where(ok, Status.SUCCESS, Status.NONFINITE).astype(jnp.int32)
            return u_next, (s, st)

        _, (s, st) = jax.lax.scan(body, u0, jnp.arange(V))
        # s: (V, K, n, L) in sweep order -> ascending value order per lane
        idx = jnp.arange(V)
        order = jnp.where(up[None, :], idx[:, None], V - 1 - idx[:, None])  # (V, L): scan step of value j
        s = jnp.take_along_axis(s, order[:, None, None, :], axis=0)
        st = jnp.take_along_axis(st, order, axis=0)
        return jnp.moveaxis(s, -1, 0), jnp.moveaxis(st, -1, 0)  # (L, V, K, n), (L, V)


@eqx.filter_jit
def _sweep_jit(kernel, params, u0, values, up):
    return kernel(params, u0, values, up)


def _sweep_options(options: Optional[SweepOptions], old: dict) -> SweepOptions:
    """The options of a call, from `options` or the deprecated keyword arguments."""
    old = {k: v for k, v in old.items() if v is not None}
    if not old:
        if options is None:
            return SweepOptions()
        if not isinstance(options, SweepOptions):
            raise TypeError(f"options must be a floodjax.SweepOptions, got {type(options).__name__}")
        return options
    if options is not None:
        raise TypeError(f"give either options=SweepOptions(...) or the deprecated keywords {sorted(old)}, not both")
    warnings.warn(
        f"brute_force_sweep({', '.join(f'{k}=...' for k in sorted(old))}) is deprecated: pass "
        "options=floodjax.SweepOptions(...) (directions as SweepDirection members)",
        DeprecationWarning,
        stacklevel=3,
    )
    if "directions" in old:
        try:
            old["directions"] = tuple(SweepDirection(d) for d in old["directions"])
        except (ValueError, TypeError):
            raise ValueError(
                f"directions must be a non-empty subset of ('up', 'down'), got {old['directions']!r}"
            ) from None
    return SweepOptions(**old)


def brute_force_sweep(
    model: AbstractFlowModel,
    params: Optional[AbstractParams] = None,
    parameter: Optional[str] = None,
    values: Optional[ArrayLike] = None,
    *,
    options: Optional[SweepOptions] = None,
    u0: Optional[ArrayLike] = None,
    throw: bool = False,
    directions: Optional[Sequence] = None,
    n_transient: Optional[int] = None,
    n_samples: Optional[int] = None,
    steps_per_period: Optional[int] = None,
    solver: Optional[diffrax.AbstractSolver] = None,
    t0: Optional[float] = None,
    restart_on_failure: Optional[bool] = None,
    max_abs_state: Optional[float] = None,
) -> SweepResult:
    """A brute-force stroboscopic bifurcation diagram (paper, Fig. 12a).

    **Arguments**

    - `model`, `params`: a periodically forced flow model and its parameters. Parameters
      other than the swept one may be 1-d arrays of length S: S independent sweeps
      (e.g. ``Omega=jnp.array([3.0, 3.5, 4.0])``), each run in every direction.
    - `parameter`: the swept parameter (default: the model's forcing amplitude,
      ``model.amplitude_parameter``, e.g. A1 for the flooded ship); `values` its values
      (any order is accepted; they are sorted ascending).
    - `options`: :class:`SweepOptions` (directions, transient, samples, integration).
    - `u0`: initial state (n,) or (S, n) for the first value of each sweep (default:
      the model's rest state, e.g. the static heel of the flooded ship).
    - `throw`: raise :class:`~floodjax.status.FloodjaxError` if any value of any sweep
      failed.
    - `directions`, `n_transient`, `n_samples`, `steps_per_period`, `solver`, `t0`,
      `restart_on_failure`, `max_abs_state`: deprecated (``DeprecationWarning``): the
      fields of `options` (`directions` as strings ``"up"``/``"down"``).

    **Returns** a :class:`SweepResult` with S·len(directions) sweeps, ordered sweep-major
    (all directions of sweep 0, then of sweep 1, ...).

    **Raises** ``ValueError``/``TypeError`` for bad input, before compiling.

    Parker & Chua (1989), *Practical numerical algorithms for chaotic systems*, §7.
    """
    opts = _sweep_options(options, dict(
        directions=directions, n_transient=n_transient, n_samples=n_samples, steps_per_period=steps_per_period,
        solver=solver, t0=t0, restart_on_failure=restart_on_failure, max_abs_state=max_abs_state,
    ))
    if not isinstance(model, AbstractFlowModel):
        raise TypeError(f"model must be a floodjax flow model, got {type(model).__name__}")
    params = model.default_params() if params is None else params
    if model.forcing_frequency(model.default_params()) is None:
        raise ValueError(f"{type(model).__name__} is autonomous: a stroboscopic sweep needs a forced model")
    if parameter is None:
        parameter = model.amplitude_parameter
        if parameter is None:
            raise ValueError(f"{type(model).__name__} names no forcing amplitude: give the swept parameter")
    if parameter not in type(params).names():
        raise ValueError(f"unknown parameter {parameter!r}; known parameters: {', '.join(type(params).names())}")
    if values is None:
        raise ValueError("values (the swept parameter's values) are required")
    vals = np.sort(np.asarray(values, dtype=np.float64).ravel())
    if vals.size < 1 or not np.all(np.isfinite(vals)):
        raise ValueError("values must be a non-empty array of finite numbers")
    if np.ndim(params.get(parameter)) != 0:
        raise ValueError(f"the swept parameter {parameter!r} must not itself be batched")
    if params_are_concrete(params):
        model.validate(params)
        for v in (vals[0], vals[-1]):
            model.validate(params.replace(**{parameter: float(v)}))
    S = batch_size(params) or 1
    n = model.n_state
    if u0 is None:
        u0 = default_state(model, params)
    u0 = np.asarray(u0, dtype=np.float64)
    if u0.shape == (n,):
        u0 = np.broadcast_to(u0, (S, n))
    elif u0.shape != (S, n):
        raise ValueError(f"u0 must have shape ({n},) or ({S}, {n}), got {u0.shape}")
    if not np.all(np.isfinite(u0)):
        raise ValueError("u0 must be finite")
    dirs = opts.directions
    D = len(dirs)
    # lanes: sweep-major, direction-minor
    lane_params = jax.tree_util.tree_map(lambda x: jnp.repeat(x, D) if jnp.ndim(x) == 1 else x, params)
    u0_l = np.repeat(u0, D, axis=0).T
    up = np.tile(np.array([d is SweepDirection.UP for d in dirs]), S)
    kernel = _SweepKernel(opts.lane_integrator(model), parameter, opts.n_transient, opts.n_samples,
                          opts.restart_on_failure)
    t_start = time.perf_counter()
    samples, status = _sweep_jit(kernel, lane_params, jnp.asarray(u0_l), jnp.asarray(vals), jnp.asarray(up))
    samples, status = jax.block_until_ready((samples, status))
    stats = {"wall_time_s": time.perf_counter() - t_start, "n_sweeps": S * D, "n_values": int(vals.size),
             "n_points": S * D * int(vals.size),
             "n_steps": int(vals.size) * (opts.n_transient + opts.n_samples) * opts.steps_per_period}
    omega = model.forcing_frequency(lane_params)
    period = jnp.broadcast_to(2.0 * jnp.pi / jnp.asarray(omega), (S * D,))
    res = SweepResult(
        parameter=parameter,
        values=jnp.asarray(vals),
        samples=samples,
        status=status,
        directions=tuple(dirs) * S,
        sweep_params=lane_params,
        period=period,
        stats=stats,
        state_names=tuple(model.state_names),
        angle_states=tuple(model.angle_states),
    )
    if throw:
        _raise_if_any_failed(res.status, f"brute_force_sweep({type(model).__name__})")
    return res


def _raise_if_any_failed(status, context: str) -> None:
    st = np.asarray(status).ravel()
    bad = np.nonzero(st != Status.SUCCESS)[0]
    if bad.size:
        raise FloodjaxError(st[bad[0]], f"{context}: {bad.size} of {st.size} points failed")


def sweep_lyapunov(
    model: AbstractFlowModel,
    sweep: SweepResult,
    *,
    options: LyapunovOptions = LyapunovOptions(n_transient=0),
    sweeps: Optional[Sequence[int]] = None,
    throw: bool = False,
) -> LyapunovSpectrum:
    """Lyapunov spectra along a sweep (the paper's Fig. 12b): at every value, starting
    from the state the sweep reached there (so each branch of a hysteresis loop gets its
    own exponents), all values and sweeps in one batch.

    **Arguments**: `model`; `sweep` from :func:`brute_force_sweep`; `options`
    (default: no further transient, since the sweep's states are already on the
    attractor); `sweeps`: indices of the sweeps to use (default all); `throw`: raise
    :class:`~floodjax.status.FloodjaxError` if any point failed.

    **Returns** a :class:`~floodjax.lyapunov.LyapunovSpectrum` whose arrays have leading
    axes (S', V).
    """
    idx = list(range(sweep.n_sweeps)) if sweeps is None else [int(i) for i in sweeps]
    if not idx or any(not (0 <= i < sweep.n_sweeps) for i in idx):
        raise ValueError(f"sweeps must be indices in [0, {sweep.n_sweeps}), got {sweeps!r}")
    V = int(sweep.values.shape[0])
    starts = sweep.start_states()[idx]  # (S', V, n)
    sp = sweep.sweep_params

    def expand(x):
        x = jnp.asarray(x)
        if x.ndim == 1:
            return jnp.repeat(x[jnp.asarray(idx)], V)
        return x

    p = jax.tree_util.tree_map(expand, sp)
    p = p.replace(**{sweep.parameter: jnp.tile(sweep.values, len(idx))})
    u0 = starts.reshape(-1, starts.shape[-1])
    ok = np.all(np.isfinite(u0), axis=1)
    fallback = default_state(model, sp)
    u0 = np.where(ok[:, None], u0, fallback[None, :])
    res = lyapunov_spectrum(model, p, u0, options=options)
    shape = (len(idx), V)
    status = jnp.where(jnp.asarray(ok), res.status, Status.NONFINITE).reshape(shape)
    nan_mask = (status != Status.SUCCESS)

    def rs(x, extra):
        return jnp.asarray(x).reshape(shape + extra)

    ex = jnp.where(nan_mask[..., None], jnp.nan, rs(res.exponents, res.exponents.shape[1:]))
    out = LyapunovSpectrum(
        exponents=ex,
        history=rs(res.history, res.history.shape[1:]),
        history_periods=res.history_periods,
        interval=rs(res.interval, ()),
        state=rs(res.state, res.state.shape[1:]),
        status=status,
        mean_divergence=None if res.mean_divergence is None else rs(res.mean_divergence, ()),
        stats=res.stats,
        units=res.units,
        state_names=res.state_names,
        angle_states=res.angle_states,
    )
    if throw:
        _raise_if_any_failed(out.status, f"sweep_lyapunov({type(model).__name__})")
    return out
