"""The Lyapunov spectrum of a fitted network's map (Fig. 7), its convergence and Lyapunov
dimension, and the spread over an ensemble of networks.

**Method.** Along an orbit u_0, u_1, … of the map T (:class:`~floodjax.rbf.DelayMap`),
the Jacobians J_m = ∂T/∂u(u_m) are exact, with no finite differences: the shift rows of
the delay structure and, in the last row, the gradient of the network from
:func:`jax.jacfwd` over the n delay coordinates it reads (for the delay-history state
that is 4 tangent directions instead of 22). Their product is re-orthonormalised every iteration by the QR
accumulator shared by all Lyapunov computations of floodjax
(:func:`floodjax.lyapunov.qr.accumulate_jacobians`; Shimada & Nagashima 1979; Eckmann &
Ruelle 1985). The exponents are the averages of log R_ii, per iteration; the orbit is
processed in blocks (one per convergence checkpoint), so memory stays O(block · L²).

**Which orbit** (:class:`SpectrumOrbit`):

- ``FREE_RUN`` (the paper's Fig. 7): the network's own attractor, reached by iterating
  it from a state (the last training state) through a transient;
- ``DATA``: the Jacobians of the network evaluated along the measured record (Gençay &
  Dechert 1992), i.e. the network used as a smooth estimate of the local Jacobians, as
  the Sano–Sawada method uses local linear fits. It does not depend on the free run
  staying on a chaotic attractor of the model.

**Units.** One iteration is h samples (``network.horizon``): ``per_sample`` = exponents
/ h, the units of the paper's spectra and of the Sano–Sawada spectrum with a one-sample
evolution step; ``per_second`` = exponents / (h·Δt), the units of
:func:`floodjax.lyapunov_spectrum` of a model. For h < τ the state is the delay history
(L = (n − 1)τ/h + 1 samples): its L×L Jacobian has L exponents, of which the n largest
are reported (the others belong to directions the embedding does not resolve; they are
far more negative for the models tested, see docs/rbf.md).

**Ensemble** (:func:`ensemble_spectrum`): networks fitted with different centre draws
(seeds) and training windows (starts), each giving a spectrum along its own free run: the
spread is an honest uncertainty of "the" spectrum of a fitted model, which depends on the
fit (a network whose free run falls onto a periodic orbit has λ1 ≈ 0).

References: I. Shimada & T. Nagashima (1979), *Prog. Theor. Phys.* 61, 1605–1616;
J.-P. Eckmann & D. Ruelle (1985), *Rev. Mod. Phys.* 57, 617–656; R. Gençay &
W. D. Dechert (1992), *Physica D* 59, 142–157; J. L. Kaplan & J. A. Yorke (1979), in
*Lecture Notes in Mathematics* 730, 204–227.
"""

from __future__ import annotations

import dataclasses
import enum
from typing import Optional, Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike, Float

from ..lyapunov import LyapunovSpectrum, kaplan_yorke_dimension
from ..lyapunov.qr import accumulate_jacobians
from ..status import FloodjaxError, Status, status_name
from .network import DelayMap, RBFNetwork

__all__ = ["EnsembleSpectrum", "ModelSpectrum", "SpectrumOrbit", "ensemble_spectrum", "model_spectrum"]


class SpectrumOrbit(enum.Enum):
    """Along which orbit the Jacobians of the network are taken."""

    #: the network's own free run (its attractor), after a transient (paper, Fig. 7)
    FREE_RUN = "free_run"
    #: the measured record (Gençay & Dechert 1992)
    DATA = "data"


@dataclasses.dataclass(frozen=True, eq=False)
class ModelSpectrum:
    """The Lyapunov spectrum of a network's map.

    **Fields**

    - `spectrum`: a :class:`floodjax.LyapunovSpectrum` in exponents per iteration
      (``units == "1/iteration"``), with its convergence history; reuse floodjax's
      plots and summaries on it.
    - `samples_per_iteration` h; `sampling_interval` Δt [s] or ``None``.
    - `orbit`: a :class:`SpectrumOrbit`.
    """

    spectrum: LyapunovSpectrum
    samples_per_iteration: int
    sampling_interval: Optional[float]
    orbit: SpectrumOrbit

    @property
    def status(self):
        return self.spectrum.status

    @property
    def ok(self) -> bool:
        return int(np.asarray(self.spectrum.status)) == Status.SUCCESS

    @property
    def per_iteration(self) -> np.ndarray:
        return np.asarray(self.spectrum.exponents)

    @property
    def per_sample(self) -> np.ndarray:
        """Exponents per sample (the units of the paper's Figs 4 and 7)."""
        return self.per_iteration / self.samples_per_iteration

    @property
    def per_second(self) -> Optional[np.ndarray]:
        """Exponents per second (``None`` without a sampling interval)."""
        if self.sampling_interval is None:
            return None
        return self.per_sample / self.sampling_interval

    @property
    def kaplan_yorke_dimension(self) -> float:
        """The Lyapunov (Kaplan–Yorke) dimension of the reported exponents (the same in
        any of the units)."""
        return kaplan_yorke_dimension(self.per_iteration)

    def summary(self) -> dict:
        out = self.spectrum.summary(degrees=False)
        out.pop("final_state", None)
        out.update(
            orbit=self.orbit.value,
            samples_per_iteration=self.samples_per_iteration,
            sampling_interval=self.sampling_interval,
            per_sample=self.per_sample.tolist(),
            per_second=None if self.per_second is None else self.per_second.tolist(),
            kaplan_yorke_dimension=self.kaplan_yorke_dimension,
        )
        return out


def _jacobians(T: DelayMap, net: RBFNetwork, states):
    """∂T/∂s at each state (B, L, L): the shift rows and, in the last row, the gradient
    of the network (jax.jacfwd over the n delay coordinates it reads, not all L)."""
    L = T.state_size
    grads = jax.vmap(jax.jacfwd(net))(T.delay_vector(states))  # (B, n)
    shift = jnp.eye(L, L, 1, dtype=states.dtype)
    J = jnp.broadcast_to(shift, (states.shape[0], L, L))
    return J.at[:, L - 1, :: T.stride].add(grads)


def _block_sums(T, net, Q, states, k):
    Js = _jacobians(T, net, states)
    log_r, Q = accumulate_jacobians(Js, k, Q0=Q)
    return Q, jnp.sum(log_r, axis=0)


@eqx.filter_jit
def _free_run_spectrum(T: DelayMap, net: RBFNetwork, s0, k: int, n_transient: int, n_blocks: int, block: int,
                       max_abs):
    def it(c, _):
        s, st = c
        nxt, s1 = T(s, net)
        st = jnp.where(st == Status.SUCCESS, s1, st)
        escaped = jnp.abs((nxt[-1] - net.offset) / net.scale) > max_abs
        st = jnp.where(escaped & (st == Status.SUCCESS), Status.NONFINITE, st).astype(jnp.int32)
        nxt = jnp.where(st == Status.SUCCESS, nxt, jnp.nan)
        return (nxt, st), nxt

    status0 = jnp.asarray(Status.SUCCESS, jnp.int32)
    (s, status), _ = jax.lax.scan(it, (s0, status0), None, length=n_transient) if n_transient else ((s0, status0), None)
    Q0 = jnp.eye(s0.shape[0], k, dtype=s0.dtype)

    def blk(c, _):
        s, st, Q = c
        (s_end, st), states = jax.lax.scan(it, (s, st), None, length=block)
        states = jnp.concatenate([s[None], states[:-1]])
        Q, sums = _block_sums(T, net, Q, states, k)
        return (s_end, st, Q), sums

    (s, status, _), sums = jax.lax.scan(blk, (s, status, Q0), None, length=n_blocks)
    return s, status, sums


@eqx.filter_jit
def _data_spectrum(T: DelayMap, net: RBFNetwork, states, k: int):
    # states (n_blocks, block, L)
    Q0 = jnp.eye(states.shape[-1], k, dtype=states.dtype)

    def blk(Q, S):
        Q, sums = _block_sums(T, net, Q, S, k)
        return Q, sums

    _, sums = jax.lax.scan(blk, Q0, states)
    return sums


def _assemble(sums, block, k, state, status, net, orbit) -> ModelSpectrum:
    sums = np.asarray(sums)
    counts = block * np.arange(1, sums.shape[0] + 1, dtype=np.float64)
    hist = np.cumsum(sums, axis=0) / counts[:, None]
    exps = hist[-1]
    finite = np.all(np.isfinite(exps)) and np.all(np.isfinite(np.asarray(state)))
    st = int(status)
    if not finite and st == Status.SUCCESS:
        st = int(Status.NONFINITE)
    order = np.argsort(-np.where(np.isfinite(exps), exps, -np.inf))
    exps, hist = exps[order], hist[:, order]
    if st != Status.SUCCESS:
        exps, hist = np.full_like(exps, np.nan), np.full_like(hist, np.nan)
    spec = LyapunovSpectrum(
        exponents=jnp.asarray(exps),
        history=jnp.asarray(hist),
        history_periods=jnp.asarray(counts),
        interval=jnp.asarray(1.0),
        state=jnp.asarray(state),
        status=jnp.asarray(st, jnp.int32),
        mean_divergence=None,
        units="1/iteration",
        state_names=(),
    )
    return ModelSpectrum(spec, net.horizon, net.sampling_interval, orbit)


def _check_count(name, v, low):
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {v!r}")
    return int(v)


def model_spectrum(
    network: RBFNetwork,
    state0: Optional[Float[ArrayLike, " L"]] = None,
    *,
    orbit: SpectrumOrbit = SpectrumOrbit.FREE_RUN,
    series=None,
    first: Optional[int] = None,
    n_transient: int = 1000,
    n_average: int = 10_000,
    n_exponents: Optional[int] = None,
    history_points: int = 50,
    max_abs: float = 1e3,
    throw: bool = False,
) -> ModelSpectrum:
    """The Lyapunov spectrum of a network's map (see the module docstring).

    **Arguments**

    - `network`: a fitted :class:`~floodjax.rbf.RBFNetwork`.
    - `state0` (L,): the start of the free run (``orbit=FREE_RUN``), e.g.
      ``fit.last_state``.
    - `orbit`: :class:`SpectrumOrbit` (default the free run, as in the paper).
    - `series`, `first`: for ``orbit=DATA``, the record and the newest sample of the
      first state (default the first possible); the orbit is the record's states h
      samples apart.
    - `n_transient`: iterations discarded before averaging (free run only).
    - `n_average`: iterations averaged (rounded down to a multiple of the checkpoint
      block; for ``DATA`` at most what the record holds).
    - `n_exponents`: how many (default the embedding dimension n).
    - `history_points`: checkpoints of the running averages.
    - `max_abs`: a free run beyond this many standard deviations of the training
      series from its mean counts as escaped.
    - `throw`: raise :class:`~floodjax.FloodjaxError` if the orbit escapes.

    **Returns** a :class:`ModelSpectrum`; a free run that escapes gives NaN exponents and
    ``Status.NONFINITE``.
    """
    if not isinstance(network, RBFNetwork):
        raise TypeError(f"network must be an RBFNetwork, got {type(network).__name__}")
    if not isinstance(orbit, SpectrumOrbit):
        raise TypeError(f"orbit must be a SpectrumOrbit, got {orbit!r}")
    T = network.map
    L = T.state_size
    k = network.dim if n_exponents is None else _check_count("n_exponents", n_exponents, 1)
    if k > L:
        raise ValueError(f"n_exponents must be at most the state size {L}, got {k}")
    n_average = _check_count("n_average", n_average, 1)
    history_points = _check_count("history_points", history_points, 1)
    if orbit is SpectrumOrbit.FREE_RUN:
        n_transient = _check_count("n_transient", n_transient, 0)
        if state0 is None:
            raise ValueError("state0 is required for the free-run spectrum (e.g. fit.last_state)")
        s0 = np.asarray(state0, dtype=np.float64)
        if s0.shape != (L,) or not np.all(np.isfinite(s0)):
            raise ValueError(f"state0 must be a finite state of shape ({L},), got shape {s0.shape}")
        H = min(history_points, n_average)
        block = n_average // H
        s, status, sums = _free_run_spectrum(T, network, jnp.asarray(s0), k, n_transient, H, block,
                                             jnp.asarray(float(max_abs)))
        res = _assemble(sums, block, k, s, status, network, orbit)
    else:
        if series is None:
            raise ValueError("orbit=DATA needs the record: pass series=")
        x = np.asarray(series, dtype=np.float64)
        h = T.horizon
        e0 = T.span if first is None else int(first)
        if e0 < T.span:
            raise ValueError(f"first must be at least {T.span} (a state needs {T.span + 1} samples), got {e0}")
        available = (x.size - 1 - e0) // h + 1
        if available < 2:
            raise ValueError(f"the record holds no orbit after sample {e0} (it has {x.size} samples)")
        n = min(n_average, available)
        H = min(history_points, n)
        block = n // H
        ends = e0 + h * np.arange(H * block)
        idx = ends[:, None] - T.span + h * np.arange(L)[None, :]
        S = x[idx].reshape(H, block, L)
        if not np.all(np.isfinite(S)):
            raise ValueError("series must be finite along the orbit")
        sums = _data_spectrum(T, network, jnp.asarray(S), k)
        res = _assemble(sums, block, k, S[-1, -1], Status.SUCCESS, network, orbit)
    if throw and not res.ok:
        raise FloodjaxError(res.spectrum.status, "model_spectrum")
    return res


# ============================================================================ ensemble
@dataclasses.dataclass(frozen=True, eq=False)
class EnsembleSpectrum:
    """Spectra of an ensemble of networks (:func:`ensemble_spectrum`).

    **Fields**: `per_sample` (E, k) exponents per sample of every member (NaN for a
    member whose free run escaped); `per_second` (E, k) or ``None``;
    `kaplan_yorke` (E,); `seeds`, `starts` (E,) the centre seed and training-window
    start of each member; `validation_rrmse` (E,); `spectra`: the members'
    :class:`ModelSpectrum`.
    """

    per_sample: np.ndarray
    per_second: Optional[np.ndarray]
    kaplan_yorke: np.ndarray
    seeds: np.ndarray
    starts: np.ndarray
    validation_rrmse: np.ndarray
    spectra: tuple

    @property
    def n_members(self) -> int:
        return int(self.per_sample.shape[0])

    @property
    def chaotic_fraction(self) -> float:
        """Fraction of the members whose free run is chaotic: λ1 > 0 by more than three
        times its convergence change and more than 5 % of |λ_k| (the most negative
        exponent reported). A member on a periodic orbit or a torus has λ1 ≈ 0."""
        ok = []
        for s in self.spectra:
            if not s.ok:
                ok.append(False)
                continue
            lam = s.per_iteration
            conv = float(np.asarray(s.spectrum.convergence())[0])
            ok.append(bool(lam[0] > max(3.0 * conv, 0.05 * abs(lam[-1]))))
        return float(np.mean(ok))

    def stats(self, units: str = "per_sample") -> dict:
        """Median, mean, standard deviation, minimum and maximum of each exponent over the
        members that did not escape (``units``: ``"per_sample"`` or ``"per_second"``)."""
        a = self.per_sample if units == "per_sample" else self.per_second
        if a is None:
            raise ValueError("no sampling interval: per-second exponents are not available")
        good = np.all(np.isfinite(a), axis=1)
        g = a[good]
        if not g.size:
            return {"members": 0}
        return {
            "members": int(good.sum()),
            "median": np.median(g, axis=0).tolist(),
            "mean": g.mean(axis=0).tolist(),
            "std": g.std(axis=0, ddof=1).tolist() if g.shape[0] > 1 else [0.0] * g.shape[1],
            "min": g.min(axis=0).tolist(),
            "max": g.max(axis=0).tolist(),
            "kaplan_yorke_median": float(np.median(self.kaplan_yorke[good])),
        }

    def summary(self) -> dict:
        out = {
            "members": self.n_members,
            "chaotic_fraction": self.chaotic_fraction,
            "per_sample": self.stats("per_sample"),
            "seeds": self.seeds.tolist(),
            "starts": self.starts.tolist(),
            "validation_rrmse": self.validation_rrmse.tolist(),
        }
        if self.per_second is not None:
            out["per_second"] = self.stats("per_second")
        return out


def ensemble_spectrum(
    x: Float[ArrayLike, " N"],
    dim: int,
    lag: int,
    *,
    options=None,
    seeds: Sequence[int] = (0, 1, 2, 3),
    starts: Optional[Sequence[int]] = None,
    sampling_interval: Optional[float] = None,
    units: str = "",
    orbit: SpectrumOrbit = SpectrumOrbit.FREE_RUN,
    n_transient: int = 1000,
    n_average: int = 10_000,
    history_points: int = 50,
) -> EnsembleSpectrum:
    """Spectra of networks fitted with different centre draws and training windows.

    Member i uses ``options.replace(seed=seeds[i], start=starts[i])`` (default starts: 0
    for every member, i.e. only the centres vary) and its spectrum along its own free run
    from its last training state (``orbit=FREE_RUN``), or along the record from the first
    sample that member's fit has not seen (``orbit=DATA``).

    **Arguments**: `x`, `dim`, `lag`, `options` (:class:`~floodjax.rbf.FitOptions`),
    `seeds`, `starts` (the same length), `sampling_interval`, `units`, `orbit`, and the
    spectrum settings of :func:`model_spectrum`.

    **Returns** an :class:`EnsembleSpectrum`.
    """
    from .fit import FitOptions, fit_rbf

    options = FitOptions() if options is None else options
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds must name at least one member")
    starts = [options.start] * len(seeds) if starts is None else [int(s) for s in starts]
    if len(starts) != len(seeds):
        raise ValueError(f"seeds and starts must have the same length, got {len(seeds)} and {len(starts)}")
    specs, vals = [], []
    for sd, st in zip(seeds, starts):
        fit = fit_rbf(x, dim, lag, options=options.replace(seed=sd, start=st), sampling_interval=sampling_interval,
                      units=units)
        if orbit is SpectrumOrbit.DATA:
            specs.append(model_spectrum(fit.network, orbit=orbit, series=x, first=fit.first_unseen,
                                        n_average=n_average, history_points=history_points))
        else:
            specs.append(model_spectrum(fit.network, fit.last_state, n_transient=n_transient, n_average=n_average,
                                        history_points=history_points))
        vals.append(fit.used.validation_rrmse)
    ps = np.stack([s.per_sample for s in specs])
    psec = None if sampling_interval is None else ps / sampling_interval
    return EnsembleSpectrum(
        per_sample=ps,
        per_second=psec,
        kaplan_yorke=np.array([s.kaplan_yorke_dimension for s in specs]),
        seeds=np.array(seeds),
        starts=np.array(starts),
        validation_rrmse=np.array(vals),
        spectra=tuple(specs),
    )
