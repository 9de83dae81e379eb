"""Results of Lyapunov-spectrum computations: :class:`LyapunovSpectrum` and the
Kaplan–Yorke dimension."""

from __future__ import annotations

from typing import Optional

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..status import Status, status_name

__all__ = ["LyapunovSpectrum", "kaplan_yorke_dimension"]


def kaplan_yorke_dimension(exponents) -> float:
    """The Kaplan–Yorke (Lyapunov) dimension D_L = j + Σ_{i≤j} λ_i / |λ_{j+1}|, with j the
    largest index whose partial sum is ≥ 0 (Kaplan & Yorke 1979). Exponents sorted
    largest first; NaN for NaN input; the state dimension if every partial sum is ≥ 0."""
    lam = np.sort(np.asarray(exponents, dtype=float))[::-1]
    if not np.all(np.isfinite(lam)):
        return float("nan")
    csum = np.cumsum(lam)
    if csum[0] < 0:
        return 0.0
    j = int(np.max(np.nonzero(csum >= 0)[0])) + 1
    if j >= lam.size:
        return float(lam.size)
    return float(j + csum[j - 1] / abs(lam[j]))


class LyapunovSpectrum(eqx.Module):
    """A Lyapunov spectrum with its convergence history.

    **Fields** (a batch of B points adds a leading axis B to every array)

    - `exponents`: (k,) the exponents, largest first, per unit time (flows; 1/s for the
      flooded ship) or per iteration (maps); NaN where `status` is a failure.
    - `history`: (H, k) running averages at the checkpoints (columns in the order of
      `exponents`).
    - `history_periods`: (H,) how many periods (iterations) were averaged at each
      checkpoint.
    - `interval`: the re-orthonormalisation interval τ [time units] (1 for maps).
    - `state`: (n,) the state at the end of the run (a point on the attractor).
    - `status`: a :class:`~floodjax.status.Status` code.
    - `mean_divergence`: the time average of div F over the averaging window (flows with
      ``divergence=True``; else ``None``) — equal to the sum of all exponents.
    - `stats`: a dict: ``wall_time_s`` (of the call, compilation included on the first
      call), ``n_points`` (spectra computed), ``n_steps`` (Runge–Kutta steps per point,
      flows) or ``n_iterations`` (maps), ``n_periods`` (periods per point, flows),
      ``steps_per_period`` (flows).
    - `failure_reason`, `failure_period`, `failure_time`, `failure_state`: where and why a
      failed point of a flow failed (:mod:`floodjax.lyapunov.failures`): a
      :class:`~floodjax.models.base.FailureReason` code (``STEP_TOO_COARSE``,
      ``OUTSIDE_VALIDITY`` (then `status` is ``LEFT_VALIDITY_RANGE``), ``BLOW_UP``), the
      forcing period (0-based, transient included) in which it failed, the time [s]
      of its last valid state and that state (n,). ``None`` for a single healthy point
      and for maps; in a batch −1/NaN/``NONE`` at the healthy points.
      :meth:`failure_message` says it in words.
    - `units`, `state_names`, `angle_states` (indices of the states that are angles or
      angular rates: the ones :meth:`summary` also gives in degrees).
    """

    exponents: jnp.ndarray
    history: jnp.ndarray
    history_periods: jnp.ndarray
    interval: jnp.ndarray
    state: jnp.ndarray
    status: jnp.ndarray
    mean_divergence: Optional[jnp.ndarray] = None
    failure_reason: Optional[np.ndarray] = None
    failure_period: Optional[np.ndarray] = None
    failure_time: Optional[np.ndarray] = None
    failure_state: Optional[np.ndarray] = None
    stats: dict = eqx.field(default_factory=dict)
    units: str = eqx.field(static=True, default="1/s")
    state_names: tuple = eqx.field(static=True, default=())
    angle_states: tuple = eqx.field(static=True, default=())

    @property
    def n_exponents(self) -> int:
        return int(self.exponents.shape[-1])

    @property
    def ok(self):
        """Boolean (array) of successful points."""
        return np.asarray(self.status) == Status.SUCCESS

    @property
    def largest(self):
        """λ1 (per point)."""
        return self.exponents[..., 0]

    @property
    def sum(self):
        """Σ λ_i (per point)."""
        return jnp.sum(self.exponents, axis=-1)

    @property
    def history_times(self):
        """Averaging time at each checkpoint, history_periods · interval."""
        return self.history_periods * jnp.asarray(self.interval)[..., None]

    def convergence(self):
        """A convergence indicator per exponent: |λ(end) − λ(half of the averaging)|, the
        change of the running average over the second half of the run."""
        return convergence(self.history, axis=-2)

    def kaplan_yorke_dimension(self):
        """D_L of each point (see :func:`kaplan_yorke_dimension`)."""
        ex = np.asarray(self.exponents)
        if ex.ndim == 1:
            return kaplan_yorke_dimension(ex)
        return np.array([kaplan_yorke_dimension(e) for e in ex.reshape(-1, ex.shape[-1])]).reshape(ex.shape[:-1])

    def failure_message(self) -> str:
        """Where, why and what to try for a failed single point (its failure fields in
        words, :func:`~floodjax.lyapunov.failures.describe_failure`); '' for a healthy
        point or one without a failure record (maps)."""
        if self.failure_period is None:
            return ""
        if np.ndim(self.failure_period) != 0:
            raise ValueError("failure_message() is for a single spectrum; index the batch first")
        from .failures import describe_failure

        return describe_failure(self.failure_reason, self.failure_period, self.failure_time, self.failure_state,
                                state_names=self.state_names, angle_states=self.angle_states,
                                steps_per_period=self.stats.get("steps_per_period"))

    def __getitem__(self, i) -> "LyapunovSpectrum":
        """Point `i` of a batch (an integer index), as a single spectrum."""
        if np.ndim(self.status) != 1:
            raise ValueError("indexing is for a batch of spectra")
        i = int(i)

        def at(x):
            return None if x is None else x[i]

        healthy = self.failure_period is None or int(np.asarray(self.failure_period)[i]) < 0
        fail = {k: (None if healthy else at(getattr(self, k)))
                for k in ("failure_reason", "failure_period", "failure_time", "failure_state")}
        hp = self.history_periods
        return LyapunovSpectrum(exponents=self.exponents[i], history=self.history[i],
                                history_periods=hp if np.ndim(hp) == 1 else hp[i], interval=at(self.interval),
                                state=self.state[i], status=self.status[i], mean_divergence=at(self.mean_divergence),
                                stats=self.stats, units=self.units, state_names=self.state_names,
                                angle_states=self.angle_states, **fail)

    def summary(self, degrees: bool = True) -> dict:
        """A JSON-ready dict of a single (unbatched) spectrum; with `degrees`, the final
        values of the angle states (``angle_states``) in degrees too."""
        ex = np.asarray(self.exponents)
        if ex.ndim != 1:
            raise ValueError("summary() is for a single spectrum; index the batch first")
        out = {
            "status": status_name(self.status),
            "exponents": ex.tolist(),
            "units": self.units,
            "sum": float(np.sum(ex)),
            "kaplan_yorke_dimension": kaplan_yorke_dimension(ex),
            "interval": float(np.asarray(self.interval)),
            "averaged_periods": int(np.asarray(self.history_periods)[-1]),
            "convergence": np.asarray(self.convergence()).tolist(),
        }
        if self.mean_divergence is not None:
            out["mean_divergence"] = float(np.asarray(self.mean_divergence))
        if self.failure_period is not None:
            from ..models.base import FailureReason

            fs = np.asarray(self.failure_state, dtype=float)
            names = self.state_names or tuple(f"u{i}" for i in range(fs.size))
            out["failure"] = {"reason": FailureReason(int(np.asarray(self.failure_reason))).name,
                              "period": int(np.asarray(self.failure_period)),
                              "time": float(np.asarray(self.failure_time)),
                              "last_valid_state": {n: float(v) for n, v in zip(names, fs)},
                              "message": self.failure_message()}
        st = np.asarray(self.state)
        names = self.state_names or tuple(f"u{i}" for i in range(st.size))
        out["final_state"] = {n: float(v) for n, v in zip(names, st)}
        if degrees and self.angle_states:
            out["final_state_deg"] = {names[i] + "_deg": float(np.degrees(st[i])) for i in self.angle_states}
        return out


def convergence(history, axis: int = 0):
    """|running average at the end − at half of the averaging| along the checkpoint
    `axis` of a history array (the indicator of :meth:`LyapunovSpectrum.convergence`)."""
    H = history.shape[axis]
    last = jnp.take(history, H - 1, axis=axis)
    half = jnp.take(history, max(0, H // 2 - 1), axis=axis)
    return jnp.abs(last - half)
