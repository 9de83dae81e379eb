"""Lyapunov exponents from a scalar record (paper §2, Fig. 4).

**Spectrum** (:func:`data_lyapunov_spectrum`; Sano & Sawada 1985, Phys. Rev. Lett. 55,
1082; Eckmann, Kamphorst, Ruelle & Ciliberto 1986, Phys. Rev. A 34, 4971). For reference
points X_i along the embedded trajectory (i = i0, i0 + m, i0 + 2m, …, with m the evolution
step), the k nearest neighbours X_j outside the Theiler window give displacements
y_j = X_j − X_i and their images z_j = X_{j+m} − X_{i+m}; the local linear map is the full
n×n matrix J_i minimising Σ_j ‖z_j − J_i y_j‖² (least squares, by QR of the k×n matrix of
displacements). With a lag τ > 1 and m ≠ τ the image of a delay vector is *not* a shift of
its coordinates, so every row of J_i is fitted: TISEAN's ``lyap_spec`` fixes the delay to
1 and nolds' ``lyap_e`` fits a companion matrix (one row), which is right only for m = τ.
The product J_{i_M} ⋯ J_{i_1} is re-orthonormalised at every step by QR (Shimada &
Nagashima 1979) with floodjax's one accumulator, :func:`floodjax.lyapunov.qr.accumulate_jacobians`,
and λ_l = (1/(M·m)) Σ log R_ll per sample step, ÷ dt per second.

**Reading the paper's setting.** The paper gives n = 4, τ = 7, k = 35 and the exponents
0.0118, 0.000378, −0.0580, −0.205 without units or evolution step; floodjax reads them as
exponents *per sample step* (0.05 s) with an evolution step of one sample (the default
``evolution_step=1``), i.e. λ1 = 0.236 s⁻¹. (Read per lag step, 7 samples, they would be
0.034 s⁻¹.)

**Forced flows.** The record of a periodically forced flow (the flooded ship in regular
waves) lives in the extended phase space (u, forcing phase): its spectrum from data has an
exact zero exponent along the phase direction, so the reference for a record simulated
from the 4-state model is {λ1, 0, λ2, λ3} of the tangent-flow spectrum
(:func:`floodjax.lyapunov_spectrum`) times the sampling interval.

**Largest exponent by divergence** (:func:`divergence_exponent`; Rosenstein, Collins &
De Luca 1993, Physica D 65, 117): S(Δ) = ⟨log ‖X_{i+Δ} − X_{j(i)+Δ}‖⟩ over nearest
neighbours j(i) outside the Theiler window; λ1 is the slope of S against Δ·dt in its linear
part (a cross-check of the spectrum that needs no local fits).
"""

from __future__ import annotations

import dataclasses
import time
from typing import Optional

import numpy as np

from ..lyapunov import kaplan_yorke_dimension
from ..status import Status
from .embedding import delay_embed, theiler_window
from .neighbours import NeighbourBackend, Norm, nearest_neighbours
from .records import as_series, check_length

__all__ = ["DataLyapunovSpectrum", "data_lyapunov_spectrum", "DivergenceCurve", "divergence_exponent"]


@dataclasses.dataclass(frozen=True, eq=False)
class DataLyapunovSpectrum:
    """The Lyapunov spectrum estimated from a record.

    **Fields**

    - `exponents` (n,): per sample step, largest first; `exponents_per_second` (n,) =
      exponents / dt.
    - `history` (H, n): running averages per sample step at the checkpoints
      `history_steps` (H,) (number of samples of trajectory averaged); Fig. 4.
    - `dim`, `lag`, `neighbours` k, `evolution_step` m, `theiler` w [samples], `dt` [s].
    - `n_reference`: local maps in the product; `n_ill_conditioned`: fits whose
      displacement matrix had a condition number above 10¹⁰ (their J is still used).
    - `name`, `synthetic`; `status`; `stats` (timings).
    """

    exponents: np.ndarray
    history: np.ndarray
    history_steps: np.ndarray
    dim: int
    lag: int
    neighbours: int
    evolution_step: int
    theiler: int
    dt: float
    n_reference: int
    n_ill_conditioned: int
    name: str = "series"
    synthetic: bool = False
    status: Status = Status.SUCCESS
    stats: dict = dataclasses.field(default_factory=dict)

    @property
    def exponents_per_second(self) -> np.ndarray:
        return self.exponents / self.dt

    @property
    def kaplan_yorke(self) -> float:
        """The Lyapunov (Kaplan–Yorke) dimension D_L (paper §2a)."""
        return kaplan_yorke_dimension(self.exponents)

    def convergence(self) -> np.ndarray:
        """|λ(end) − λ(half way)| per exponent (per sample step)."""
        H = self.history.shape[0]
        return np.abs(self.history[-1] - self.history[max(0, H // 2 - 1)])

    def to_dict(self) -> dict:
        return {"exponents_per_sample": self.exponents.tolist(), "exponents_per_second": self.exponents_per_second.tolist(),
                "kaplan_yorke_dimension": self.kaplan_yorke, "sum_per_second": float(self.exponents_per_second.sum()),
                "dim": self.dim, "lag": self.lag, "neighbours": self.neighbours, "evolution_step": self.evolution_step,
                "theiler": self.theiler, "dt": self.dt, "n_reference": self.n_reference,
                "n_ill_conditioned": self.n_ill_conditioned, "convergence": self.convergence().tolist(),
                "synthetic": self.synthetic, "status": self.status.name, "stats": self.stats}


def _check_int(v, name, low):
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {v!r}")
    return int(v)


_ACC = []


def _accumulate():
    """floodjax.lyapunov.qr.accumulate_jacobians, jitted once (k static)."""
    if not _ACC:
        import jax

        from ..lyapunov.qr import accumulate_jacobians

        _ACC.append(jax.jit(accumulate_jacobians, static_argnums=1))
    return _ACC[0]


def local_jacobians(Y, ref, nbr, m):
    """Least-squares local maps J_i (len(ref), n, n) with z ≈ J y for the displacements of
    the neighbours `nbr` (len(ref), k) of the points `ref` and their images `m` rows later.
    Also returns the condition numbers of the displacement matrices."""
    Yd = Y[nbr] - Y[ref][:, None, :]  # (P, k, n)
    Zd = Y[nbr + m] - Y[ref + m][:, None, :]
    Q, R = np.linalg.qr(Yd)  # batched reduced QR: Yd = Q R, R (n, n)
    QtZ = np.einsum("pkn,pkl->pnl", Q, Zd)  # (P, n, n)
    # J^T = R^{-1} Q^T Z
    diag = np.abs(np.diagonal(R, axis1=1, axis2=2))
    # R is triangular: singular exactly where a diagonal entry is 0 (neighbours that do not
    # span the embedding, e.g. repeated samples of a flat or quantised stretch of record);
    # those fits are NaN (the spectrum then ends NONFINITE), never a LinAlgError
    ok = diag.min(axis=1) > 0
    JT = np.full(QtZ.shape, np.nan)
    if ok.any():
        JT[ok] = np.linalg.solve(R[ok], QtZ[ok])
    with np.errstate(divide="ignore", invalid="ignore"):
        cond = diag.max(axis=1) / diag.min(axis=1)
    return np.transpose(JT, (0, 2, 1)), cond


def data_lyapunov_spectrum(x, *, dim: int, lag: int, neighbours: int = 35, evolution_step: int = 1,
                           theiler: Optional[int] = None, reference_stride: Optional[int] = None,
                           n_align: int = 0, history_points: int = 200, norm: Norm = Norm.EUCLIDEAN,
                           backend: NeighbourBackend = NeighbourBackend.KDTREE,
                           dt: Optional[float] = None) -> DataLyapunovSpectrum:
    """The Lyapunov spectrum of a record by the Sano–Sawada / Eckmann et al. method (see the
    module docstring).

    **Arguments**

    - `x`: a :class:`~floodjax.timeseries.Series` or an array (then `dt`, default 1).
    - `dim` n ≥ 1, `lag` τ ≥ 1 [samples]: the embedding.
    - `neighbours` k ≥ n (default 35, the paper's value).
    - `evolution_step` m ≥ 1 [samples] (default 1: one sample).
    - `theiler` w [samples] (default: the autocorrelation time).
    - `reference_stride`: the distance between successive reference points; it must equal
      m for the product of local maps to follow the trajectory (the default; kept as an
      argument only to say so in errors).
    - `n_align`: initial steps of the product not averaged (the basis turns towards the
      Lyapunov vectors; default 0).
    - `history_points`: checkpoints of the running averages (Fig. 4).
    - `norm`, `backend`: neighbour search (see :mod:`floodjax.timeseries.neighbours`).

    **Returns** a :class:`DataLyapunovSpectrum`; ``status`` is ``NONFINITE`` (with NaN
    exponents) if a local map could not be fitted (e.g. repeated points).

    **Raises** ``ValueError`` naming the argument for bad settings or a record too short for
    the embedding, the evolution step and the neighbours.
    """
    import jax.numpy as jnp

    s = as_series(x, dt=dt)
    a = s.values
    n = _check_int(dim, "dim", 1)
    tau = _check_int(lag, "lag", 1)
    k = _check_int(neighbours, "neighbours", 1)
    mstep = _check_int(evolution_step, "evolution_step", 1)
    if k < n:
        raise ValueError(f"neighbours = {k} cannot determine an n×n local map for dim = {n}: need neighbours >= dim")
    if reference_stride is not None and int(reference_stride) != mstep:
        raise ValueError(f"reference_stride must equal evolution_step ({mstep}) so that the local maps chain along the "
                         f"trajectory, got {reference_stride!r}")
    w = theiler_window(a) if theiler is None else _check_int(theiler, "theiler", 0)
    M = check_length(a.size, n, tau, extra=mstep, minimum_vectors=k + 2 * w + 2 + n_align + 2,
                     what="the Lyapunov spectrum from data", name="x")
    t0 = time.perf_counter()
    Y = np.ascontiguousarray(delay_embed(a, n, tau))
    ref = np.arange(0, M, mstep)  # M = vectors whose image exists
    nbr, _ = nearest_neighbours(Y, k, theiler=w, candidates=M, queries=ref, norm=norm, backend=backend)
    t_nn = time.perf_counter() - t0
    J, cond = local_jacobians(Y, ref, nbr, mstep)
    n_ill = int(np.sum(~(cond < 1e10)))
    t_fit = time.perf_counter() - t0 - t_nn
    status = Status.SUCCESS
    if not np.all(np.isfinite(J)):
        status = Status.NONFINITE
    Jj = jnp.asarray(np.where(np.isfinite(J), J, 0.0))
    log_r, _ = _accumulate()(Jj, n)
    log_r = np.asarray(log_r)[n_align:]
    if not np.all(np.isfinite(log_r)) or log_r.shape[0] == 0:
        status = Status.NONFINITE
    steps = log_r.shape[0]
    csum = np.cumsum(log_r, axis=0)
    H = min(int(history_points), steps)
    at = np.unique(np.linspace(1, steps, H).astype(int))
    hist = csum[at - 1] / (at[:, None] * mstep)
    ex = csum[-1] / (steps * mstep)
    order = np.argsort(-ex)
    ex, hist = ex[order], hist[:, order]
    if status is not Status.SUCCESS:
        ex = np.full(n, np.nan)
    stats = {"seconds": time.perf_counter() - t0, "seconds_neighbours": t_nn, "seconds_fits": t_fit,
             "seconds_qr": time.perf_counter() - t0 - t_nn - t_fit}
    return DataLyapunovSpectrum(ex, hist, at * mstep, n, tau, k, mstep, w, s.dt, int(ref.size), n_ill,
                                name=s.name, synthetic=s.synthetic, status=status, stats=stats)


# ============================================================================ divergence
@dataclasses.dataclass(frozen=True, eq=False)
class DivergenceCurve:
    """Mean log divergence of nearest neighbours (Rosenstein et al. 1993).

    **Fields**: `steps` (K,) Δ [samples]; `divergence` (K,) S(Δ) = ⟨log distance⟩;
    `fit_range` (Δ_lo, Δ_hi) used for the slope; `exponent` λ1 per sample step (slope);
    `exponent_per_second`; `dt`, `dim`, `lag`, `theiler`; `status`; `saturated` (whether
    S(Δ) levels off within the steps followed: if not, the default fit range may lie in
    the initial transient); `note` (that warning, or ``""``).
    """

    steps: np.ndarray
    divergence: np.ndarray
    fit_range: tuple
    exponent: float
    dt: float
    dim: int
    lag: int
    theiler: int
    status: Status = Status.SUCCESS
    saturated: bool = True
    note: str = ""

    @property
    def exponent_per_second(self) -> float:
        return self.exponent / self.dt

    def to_dict(self) -> dict:
        return {"exponent_per_sample": self.exponent, "exponent_per_second": self.exponent_per_second,
                "fit_range": list(self.fit_range), "dim": self.dim, "lag": self.lag, "theiler": self.theiler,
                "status": self.status.name, "saturated": self.saturated, "note": self.note}


def divergence_exponent(x, *, dim: int, lag: int, max_steps: int = 100, theiler: Optional[int] = None,
                        fit_range: Optional[tuple] = None, norm: Norm = Norm.EUCLIDEAN,
                        dt: Optional[float] = None) -> DivergenceCurve:
    """The largest Lyapunov exponent from the divergence of nearest neighbours (Rosenstein,
    Collins & De Luca 1993).

    **Arguments**: `x`, `dim`, `lag` as for :func:`data_lyapunov_spectrum`; `max_steps` K
    [samples] followed; `theiler` (default the autocorrelation time); `fit_range`
    (Δ_lo, Δ_hi) in samples for the slope (default: where S has covered 30 % to 70 % of
    its rise from S(0) to its saturation level — the median of S over the last quarter of
    the steps when S has levelled off there, else its maximum — past the initial alignment
    of the separation with the unstable direction and before saturation; a free choice,
    check it on the curve); `norm`; `dt`.

    **Returns** a :class:`DivergenceCurve`; `saturated` is False (with a `note`) when S(Δ)
    still rises over the last quarter of the steps at more than a quarter of the fitted
    slope: then the 30–70 % range may lie in the initial transient (follow more steps).
    """
    s = as_series(x, dt=dt)
    a = s.values
    n = _check_int(dim, "dim", 1)
    tau = _check_int(lag, "lag", 1)
    K = _check_int(max_steps, "max_steps", 2)
    w = theiler_window(a) if theiler is None else _check_int(theiler, "theiler", 0)
    M = check_length(a.size, n, tau, extra=K, minimum_vectors=2 * w + 4, what="the divergence method", name="x")
    Y = np.ascontiguousarray(delay_embed(a, n, tau))
    j, d0 = nearest_neighbours(Y, 1, theiler=w, candidates=M, queries=np.arange(M), norm=norm)
    j = j[:, 0]
    i = np.arange(M)
    S = np.empty(K + 1)
    for dlt in range(K + 1):
        diff = Y[i + dlt] - Y[j + dlt]
        dist = np.sqrt(np.sum(diff * diff, axis=1)) if norm is Norm.EUCLIDEAN else np.max(np.abs(diff), axis=1)
        ok = dist > 0
        S[dlt] = np.mean(np.log(dist[ok])) if np.any(ok) else np.nan
    steps = np.arange(K + 1)
    q0 = K - max(2, (K + 1) // 4) + 1  # the last quarter of the steps
    tail = S[q0:]
    tail_ok = np.isfinite(tail)
    tail_slope = float(np.polyfit(steps[q0:][tail_ok], tail[tail_ok], 1)[0]) if tail_ok.sum() >= 2 else 0.0
    if fit_range is None:
        S_max = float(np.nanmax(S))
        rise_max = S_max - S[0]
        # levelled off: the last quarter rises by less than a tenth of the total rise
        level = float(np.nanmedian(tail)) if tail_slope * (K + 1 - q0) < 0.1 * rise_max else S_max
        rise = level - S[0]
        lo = int(np.argmax(S - S[0] >= 0.3 * rise)) if rise > 0 else 0
        hi = int(np.argmax(S - S[0] >= 0.7 * rise)) if rise > 0 else K
        hi = max(hi, lo + 2)
    else:
        lo, hi = int(fit_range[0]), int(fit_range[1])
        if not 0 <= lo < hi <= K:
            raise ValueError(f"fit_range must satisfy 0 <= lo < hi <= max_steps = {K}, got {fit_range!r}")
    sel = slice(lo, hi + 1)
    ok = np.isfinite(S[sel])
    status = Status.SUCCESS if ok.sum() >= 2 else Status.NONFINITE
    slope = float(np.polyfit(steps[sel][ok], S[sel][ok], 1)[0]) if status is Status.SUCCESS else float("nan")
    saturated = not (np.isfinite(slope) and slope > 0 and tail_slope > 0.25 * slope)
    note = "" if saturated else (f"S(Δ) still rises over the last quarter of the {K} steps ({tail_slope:.3g} per step "
                                 f"against the fitted {slope:.3g}): the fit range may lie in the initial transient; "
                                 "follow more steps (max_steps) or give fit_range")
    return DivergenceCurve(steps, S, (lo, hi), slope, s.dt, n, tau, w, status, saturated, note)
