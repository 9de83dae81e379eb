"""Prediction with a fitted network: the free run (Fig. 5), the prediction error against the
horizon (RRMSE, Fig. 6), and a local-linear predictor as the baseline.

**Free run.** The map of the network (:class:`~floodjax.rbf.network.DelayMap`) is
iterated from a state, usually the last training state (paper §2b: "the initial
condition corresponding to the last state of the input dataset"), feeding every
prediction back as data. A state that becomes non-finite or leaves ``max_abs`` (in
standardised units, default 1e3 standard deviations) stops the run with
``Status.NONFINITE``; the rest of the run is NaN.

**RRMSE (the definition used here).** From K starting states s_k taken from a record x
(the state whose newest sample is e_k), each model predicts m = 1 … H map iterations
ahead (m·h samples, h the horizon of one iteration). With x̂_k(m) the prediction of
x(e_k + m·h),

    RRMSE(m) = sqrt( (1/K) Σ_k (x̂_k(m) − x(e_k + m·h))² ) / σ_x,

σ_x the standard deviation of the record segment the starts are drawn from: the
root-mean-square error relative to that of always predicting the mean (RRMSE = 1). For a
chaotic system RRMSE grows roughly like exp(λ1 · m·h·Δt) from the one-step error and
saturates near √2 (two independent points of the attractor). The *horizon of useful
prediction* is where RRMSE first reaches a stated level (default 0.5; linear
interpolation between iterations).

**Local-linear baseline** (Farmer & Sidorowich 1987): for each state, the k nearest
training delay vectors (``scipy.spatial.cKDTree``), an affine least-squares map from them
to their values h samples later, and the prediction fed back exactly like the network's
(same delay structure, same starts). Default k = 2(n + 1).

References: J. D. Farmer & J. J. Sidorowich (1987), *Phys. Rev. Lett.* 59, 845–848;
M. Casdagli (1989), *Physica D* 35, 335–356; G. Sugihara & R. M. May (1990), *Nature*
344, 734–741.
"""

from __future__ import annotations

import dataclasses
from typing import Optional, Union

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike, Float

from ..status import Status, status_name
from ..timeseries import delay_embed
from .network import DelayMap, RBFNetwork

__all__ = [
    "FreeRun",
    "LocalLinearPredictor",
    "RRMSECurve",
    "forecast",
    "free_run",
    "rrmse_curve",
]


# ============================================================================ free run
@dataclasses.dataclass(frozen=True, eq=False)
class FreeRun:
    """A free run of a network's map.

    **Fields**

    - `states` (n_steps + 1, L): the state before every iteration and after the last.
    - `values` (n_steps,): the predicted samples, one per iteration (h samples apart).
    - `series` (L + n_steps,): the samples of the initial state followed by the
      predictions, a series with spacing h samples.
    - `dim`, `lag`, `horizon`: the embedding and the samples per iteration;
      `sampling_interval` Δt [s] or ``None``; `units`.
    - `status`: ``SUCCESS`` or ``NONFINITE`` (escape); `n_valid`: iterations before a
      failure (all of them on success).
    """

    states: np.ndarray
    values: np.ndarray
    series: np.ndarray
    dim: int
    lag: int
    horizon: int
    sampling_interval: Optional[float]
    units: str
    status: int
    n_valid: int

    @property
    def ok(self) -> bool:
        return int(self.status) == Status.SUCCESS

    @property
    def n_steps(self) -> int:
        return int(self.values.size)

    def delay_coordinates(self, dim: Optional[int] = None) -> np.ndarray:
        """Delay vectors (x(t), x(t + τ), …) of the free-run series, in the coordinates of
        the reconstructed attractor (τ = lag samples; default `dim` the network's)."""
        valid = self.series[: self.states.shape[1] + self.n_valid]
        return np.asarray(delay_embed(valid, dim or self.dim, self.lag // self.horizon))

    @property
    def time(self) -> Optional[np.ndarray]:
        """Time of every entry of `series` relative to the newest initial sample [s]."""
        if self.sampling_interval is None:
            return None
        L = self.states.shape[1]
        return (np.arange(self.series.size) - (L - 1)) * self.horizon * self.sampling_interval

    def summary(self) -> dict:
        v = self.values[: self.n_valid]
        return {
            "status": status_name(self.status),
            "iterations": self.n_steps,
            "valid_iterations": self.n_valid,
            "samples_per_iteration": self.horizon,
            "min": float(np.min(v)) if v.size else None,
            "max": float(np.max(v)) if v.size else None,
            "mean": float(np.mean(v)) if v.size else None,
            "std": float(np.std(v)) if v.size else None,
        }


@eqx.filter_jit
def _run(T: DelayMap, net: RBFNetwork, s0, n_steps: int, max_abs):
    def step(c, _):
        s, st = c
        nxt, s1 = T(s, net)
        z = (nxt[-1] - net.offset) / net.scale
        bad = (s1 != Status.SUCCESS) | (jnp.abs(z) > max_abs) | (st != Status.SUCCESS)
        nxt = jnp.where(bad, jnp.nan, nxt)
        st = jnp.where(bad, Status.NONFINITE, st).astype(jnp.int32)
        return (nxt, st), (nxt, st)

    (_, st), (states, sts) = jax.lax.scan(step, (s0, jnp.asarray(Status.SUCCESS, jnp.int32)), None, length=n_steps)
    return states, sts


def free_run(network: RBFNetwork, state0: Float[ArrayLike, " L"], n_steps: int, *, max_abs: float = 1e3) -> FreeRun:
    """Iterate the network's map `n_steps` times from `state0` (L,) (e.g.
    ``fit.last_state``; see the module docstring).

    **Arguments**: `network`; `state0` (L,) in the series' units, L =
    ``network.map.state_size``; `n_steps` ≥ 1 (the paper's Fig. 5: 3000); `max_abs`:
    escape bound in standardised units.

    **Returns** a :class:`FreeRun`. **Raises** ``ValueError`` for a state of the wrong
    length or a bad `n_steps`.
    """
    if not isinstance(network, RBFNetwork):
        raise TypeError(f"network must be an RBFNetwork, got {type(network).__name__}")
    if isinstance(n_steps, bool) or not isinstance(n_steps, (int, np.integer)) or n_steps < 1:
        raise ValueError(f"n_steps must be an integer >= 1, got {n_steps!r}")
    T = network.map
    s0 = np.asarray(state0, dtype=np.float64)
    if s0.shape != (T.state_size,):
        raise ValueError(f"state0 must have shape ({T.state_size},) (the map's state), got {s0.shape}")
    if not np.all(np.isfinite(s0)):
        raise ValueError("state0 must be finite")
    states, sts = _run(T, network, jnp.asarray(s0), int(n_steps), jnp.asarray(float(max_abs)))
    states, sts = np.asarray(states), np.asarray(sts)
    failed = np.flatnonzero(sts != Status.SUCCESS)
    n_valid = int(failed[0]) if failed.size else int(n_steps)
    status = int(sts[-1])
    values = states[:, -1]
    return FreeRun(
        states=np.concatenate([s0[None], states]),
        values=values,
        series=np.concatenate([s0, values]),
        dim=network.dim,
        lag=network.lag,
        horizon=network.horizon,
        sampling_interval=network.sampling_interval,
        units=network.units,
        status=status,
        n_valid=n_valid,
    )


# ============================================================================ baseline
@dataclasses.dataclass(frozen=True, eq=False)
class LocalLinearPredictor:
    """Iterated local-linear prediction (Farmer & Sidorowich 1987) with the delay structure
    of a network (see the module docstring). Build it with :meth:`from_series`.

    **Fields**: `dim`, `lag`, `horizon`; `k` neighbours; `inputs` (N, n) training delay
    vectors and `targets` (N,) their values h samples after the newest coordinate.
    """

    dim: int
    lag: int
    horizon: int
    k: int
    inputs: np.ndarray
    targets: np.ndarray
    _tree: object = dataclasses.field(repr=False, default=None)

    @classmethod
    def from_series(cls, x, dim: int, lag: int, *, horizon: Optional[int] = None, rows: Optional[tuple] = None,
                    stride: int = 1, k: Optional[int] = None) -> "LocalLinearPredictor":
        """Training pairs from `x`: delay-vector rows ``rows = (first, stop)`` (every
        `stride`-th; default all rows that have a target), targets h samples ahead."""
        from scipy.spatial import cKDTree

        h = lag if horizon is None else int(horizon)
        DelayMap(dim, lag, h)
        x = np.asarray(x, dtype=np.float64)
        span = (dim - 1) * lag
        E = delay_embed(x, dim, lag)
        n_rows = x.size - span - h
        first, stop = (0, n_rows) if rows is None else (int(rows[0]), min(int(rows[1]), n_rows))
        idx = np.arange(first, stop, int(stride))
        kk = 2 * (dim + 1) if k is None else int(k)
        if kk < dim + 1:
            raise ValueError(f"k must be at least dim + 1 = {dim + 1} for an affine fit, got {k}")
        if idx.size < kk:
            raise ValueError(f"the local-linear predictor needs at least k = {kk} training vectors, got {idx.size}")
        U = np.ascontiguousarray(E[idx])
        return cls(dim, lag, h, kk, U, x[idx + span + h].copy(), cKDTree(U))

    @property
    def map(self) -> DelayMap:
        return DelayMap(self.dim, self.lag, self.horizon)

    def predict(self, U) -> np.ndarray:
        """One-step predictions for delay vectors U (K, n)."""
        U = np.atleast_2d(np.asarray(U, dtype=np.float64))
        _, nb = self._tree.query(U, self.k)
        X = self.inputs[nb] - U[:, None, :]  # (K, k, n), centred on the query
        A = np.concatenate([np.ones(X.shape[:2] + (1,)), X], axis=2)
        y = self.targets[nb]
        AtA = np.einsum("kij,kil->kjl", A, A)
        scale = np.trace(AtA, axis1=1, axis2=2)[:, None, None] / AtA.shape[1]
        AtA = AtA + 1e-10 * scale * np.eye(AtA.shape[1])
        coef = np.linalg.solve(AtA, np.einsum("kij,ki->kj", A, y)[..., None])[..., 0]
        return coef[:, 0]  # the affine map evaluated at the query (offset term)


def forecast(model: Union[RBFNetwork, LocalLinearPredictor], states: Float[ArrayLike, "K L"],
             n_steps: int) -> Float[np.ndarray, "K H"]:
    """Predictions (K, n_steps) of `model` iterated from states (K, L): column m − 1 is
    the prediction m iterations (m·h samples) ahead of each state's newest sample."""
    states = np.atleast_2d(np.asarray(states, dtype=np.float64))
    if isinstance(model, RBFNetwork):
        out = _forecast_jit(model.map, model, jnp.asarray(states), int(n_steps))
        return np.asarray(out)
    if isinstance(model, LocalLinearPredictor):
        T = model.map
        s = states.copy()
        out = np.empty((s.shape[0], n_steps))
        for m in range(n_steps):
            v = model.predict(T.delay_vector(s))
            out[:, m] = v
            s = np.concatenate([s[:, 1:], v[:, None]], axis=1)
        return out
    raise TypeError(f"model must be an RBFNetwork or a LocalLinearPredictor, got {type(model).__name__}")


@eqx.filter_jit
def _forecast_jit(T, net, S, n_steps):
    def one(s0):
        def step(s, _):
            nxt, _ = T(s, net)
            return nxt, nxt[-1]

        _, vals = jax.lax.scan(step, s0, None, length=n_steps)
        return vals

    return jax.vmap(one)(S)


# ============================================================================ RRMSE
@dataclasses.dataclass(frozen=True, eq=False)
class RRMSECurve:
    """Prediction error against the horizon (see the module docstring for the definition).

    **Fields**: `steps` (H,) map iterations; `rrmse` (H,); `samples_per_step` h;
    `sampling_interval` Δt [s] or ``None``; `level` and `crossing_step` (the first
    horizon, interpolated, where RRMSE reaches `level`; ``None`` if it never does);
    `n_starts` K; `starts` (K,) the newest sample of every starting state; `label`.
    """

    steps: np.ndarray
    rrmse: np.ndarray
    samples_per_step: int
    sampling_interval: Optional[float]
    level: float
    crossing_step: Optional[float]
    n_starts: int
    starts: np.ndarray
    label: str = ""

    @property
    def samples(self) -> np.ndarray:
        return self.steps * self.samples_per_step

    @property
    def seconds(self) -> Optional[np.ndarray]:
        return None if self.sampling_interval is None else self.samples * self.sampling_interval

    @property
    def crossing_seconds(self) -> Optional[float]:
        if self.crossing_step is None or self.sampling_interval is None:
            return None
        return self.crossing_step * self.samples_per_step * self.sampling_interval

    def summary(self) -> dict:
        return {
            "label": self.label,
            "definition": "RRMSE(m) = RMS over starts of (prediction - truth) at m iterations / std of the record segment",
            "level": self.level,
            "crossing_step": self.crossing_step,
            "crossing_samples": None if self.crossing_step is None else self.crossing_step * self.samples_per_step,
            "crossing_seconds": self.crossing_seconds,
            "one_step_rrmse": float(self.rrmse[0]),
            "n_starts": self.n_starts,
            "samples_per_step": self.samples_per_step,
        }


def _crossing(steps, r, level) -> Optional[float]:
    above = np.flatnonzero(r >= level)
    if not above.size:
        return None
    i = int(above[0])
    if i == 0:
        return float(steps[0])
    r0, r1 = r[i - 1], r[i]
    return float(steps[i - 1] + (level - r0) / (r1 - r0) * (steps[i] - steps[i - 1]))


def rrmse_curve(
    model: Union[RBFNetwork, LocalLinearPredictor],
    x: Float[ArrayLike, " N"],
    *,
    max_steps: int,
    n_starts: int = 200,
    first: Optional[int] = None,
    last: Optional[int] = None,
    level: float = 0.5,
    sampling_interval: Optional[float] = None,
    label: str = "",
) -> RRMSECurve:
    """RRMSE of `model` against the horizon, averaged over `n_starts` starting states of the
    record `x` (see the module docstring).

    **Arguments**

    - `model`: an :class:`~floodjax.rbf.RBFNetwork` or a :class:`LocalLinearPredictor`.
    - `x`: the record (the same units as the training series).
    - `max_steps` H: the longest horizon, in map iterations.
    - `n_starts` K: starting states, evenly spaced between samples `first` and `last`
      (default: the whole record; pass ``fit.first_unseen`` for out-of-sample starts).
    - `level`: the RRMSE level whose crossing is reported (default 0.5).
    - `sampling_interval` Δt [s] (default: the network's).

    **Returns** an :class:`RRMSECurve`. **Raises** ``ValueError`` if the segment is too
    short for the starts and the horizon.
    """
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 1:
        raise ValueError(f"x must be a 1-d record, got shape {x.shape}")
    if isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer)) or max_steps < 1:
        raise ValueError(f"max_steps must be an integer >= 1, got {max_steps!r}")
    if isinstance(n_starts, bool) or not isinstance(n_starts, (int, np.integer)) or n_starts < 2:
        raise ValueError(f"n_starts must be an integer >= 2, got {n_starts!r}")
    if not (np.isfinite(level) and level > 0):
        raise ValueError(f"level must be a positive number, got {level!r}")
    T = model.map
    h = T.horizon
    lo = T.span if first is None else max(int(first) + T.span, T.span)
    seg_stop = x.size if last is None else min(int(last), x.size)
    hi = seg_stop - 1 - max_steps * h
    if hi < lo:
        raise ValueError(
            f"the record segment [{0 if first is None else first}, {seg_stop}) is too short for horizon "
            f"{max_steps} iterations of {h} sample(s) after a state of {T.span + 1} samples"
        )
    ends = np.unique(np.linspace(lo, hi, int(n_starts)).round().astype(int))
    states = np.stack([T.state_at(x, e) for e in ends])
    pred = forecast(model, states, int(max_steps))
    pred = np.where(np.isfinite(pred), pred, np.inf)  # an escaped forecast counts as an infinite error
    truth = x[ends[:, None] + h * np.arange(1, max_steps + 1)[None, :]]
    seg = x[(0 if first is None else int(first)) : seg_stop]
    sigma = float(np.std(seg))
    err = np.sqrt(np.mean((pred - truth) ** 2, axis=0)) / sigma
    steps = np.arange(1, max_steps + 1)
    if sampling_interval is None and isinstance(model, RBFNetwork):
        sampling_interval = model.sampling_interval
    return RRMSECurve(
        steps=steps, rrmse=err, samples_per_step=h, sampling_interval=sampling_interval, level=float(level),
        crossing_step=_crossing(steps, err, level), n_starts=int(ends.size), starts=ends,
        label=label or ("RBF network" if isinstance(model, RBFNetwork) else f"local linear (k = {model.k})"),
    )
