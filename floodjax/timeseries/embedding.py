"""Delay-coordinate embedding (Takens 1981; Sauer, Yorke & Casdagli 1991).

The paper (§2b) writes the delay vector of a scalar series {X(t)} as
X(t) = (X(t), X(t + τ), …, X(t + (n − 1)τ)) with reconstruction dimension n and lag τ
(in samples). Coordinates run *forward* in time, as in the paper.
"""

from __future__ import annotations

import numpy as np


def delay_embed(x, dim: int, lag: int) -> np.ndarray:
    """Delay vectors of a scalar series: row i is (x[i], x[i + lag], …, x[i + (dim − 1)·lag]).

    **Arguments**: `x` (N,) the series; `dim` (n ≥ 1) the reconstruction dimension; `lag`
    (τ ≥ 1) in samples.

    **Returns** an array (N − (dim − 1)·lag, dim) (a strided view of a contiguous copy of
    `x`: no data are duplicated; copy it before writing to it).

    **Raises** ``ValueError`` naming the argument for a non-1-d or non-finite series, a
    dim or lag below 1, or a series too short for one vector (saying how many samples
    are needed).
    """
    a = np.ascontiguousarray(np.asarray(x, dtype=np.float64))
    if a.ndim != 1:
        raise ValueError(f"x must be a 1-d series, got shape {a.shape}")
    for name, v in (("dim", dim), ("lag", lag)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
    dim, lag = int(dim), int(lag)
    span = (dim - 1) * lag
    if a.size <= span:
        raise ValueError(
            f"x has {a.size} samples; an embedding with dim = {dim} and lag = {lag} needs at least "
            f"{span + 1} (and many more for any estimate)"
        )
    if not np.all(np.isfinite(a)):
        bad = int(np.flatnonzero(~np.isfinite(a))[0])
        raise ValueError(f"x must be finite; sample {bad} is {a[bad]}")
    m = a.size - span
    return np.lib.stride_tricks.as_strided(a, shape=(m, dim), strides=(a.strides[0], lag * a.strides[0]), writeable=False)


# ============================================================================ lag advice
import dataclasses  # noqa: E402
from typing import Optional, Sequence  # noqa: E402


def autocorrelation(x, max_lag: int) -> np.ndarray:
    """The sample autocorrelation ρ(k), k = 0 … max_lag, of the series (mean removed,
    normalised by the variance; the biased estimator Σ_{i<N−k} x_i x_{i+k} / Σ x_i², computed
    by FFT in O(N log N)).

    **Raises** ``ValueError`` for max_lag outside 1 … N − 1.
    """
    from .records import check_values

    a = check_values(x, name="x")
    if isinstance(max_lag, bool) or not isinstance(max_lag, (int, np.integer)) or not 1 <= max_lag < a.size:
        raise ValueError(f"max_lag must be an integer in 1..{a.size - 1}, got {max_lag!r}")
    a = a - a.mean()
    nfft = 1 << int(np.ceil(np.log2(2 * a.size)))
    f = np.fft.rfft(a, nfft)
    acf = np.fft.irfft(f * np.conj(f), nfft)[: int(max_lag) + 1]
    return acf / acf[0]


def average_mutual_information(x, max_lag: int, *, bins: Optional[int] = None) -> np.ndarray:
    """The average mutual information I(k) between x(t) and x(t + k), k = 0 … max_lag, in
    nats, from a 2-d histogram of equally populated bins (the marginals are uniform by
    construction, which removes the marginal-entropy bias of equal-width bins; Fraser &
    Swinney 1986 refine the partition adaptively). Default bins: ⌈N^(1/3)⌉ clipped to 8…64
    (a free choice: the position of the first minimum is what matters).
    """
    from .records import check_values

    a = check_values(x, name="x")
    if isinstance(max_lag, bool) or not isinstance(max_lag, (int, np.integer)) or not 1 <= max_lag < a.size // 2:
        raise ValueError(f"max_lag must be an integer in 1..{a.size // 2 - 1}, got {max_lag!r}")
    nb = int(np.clip(np.ceil(a.size ** (1 / 3)), 8, 64)) if bins is None else int(bins)
    if nb < 2:
        raise ValueError(f"bins must be >= 2, got {bins!r}")
    ranks = np.argsort(np.argsort(a, kind="stable"), kind="stable")
    q = (ranks * nb) // a.size  # equally populated bins
    out = np.empty(int(max_lag) + 1)
    for k in range(int(max_lag) + 1):
        u, v = q[: a.size - k], q[k:]
        pxy = np.bincount(u * nb + v, minlength=nb * nb).reshape(nb, nb).astype(float)
        pxy /= pxy.sum()
        px, py = pxy.sum(1), pxy.sum(0)
        nz = pxy > 0
        out[k] = float(np.sum(pxy[nz] * np.log(pxy[nz] / (px[:, None] * py[None, :])[nz])))
    return out


@dataclasses.dataclass(frozen=True)
class LagAdvice:
    """Candidate delays (lags) for a delay embedding, in samples.

    **Fields**: `acf_zero` (first zero crossing of the autocorrelation; ``None`` if it has
    none within `max_lag`); `acf_1e` (first lag where ρ ≤ 1/e); `ami_minimum` (first
    *significant* local minimum of the average mutual information, see
    :func:`first_ami_minimum`; ``None`` if none); `autocorrelation_time` (= acf_1e, or
    max_lag); `theiler_window` (the default Theiler window, see :func:`theiler_window`);
    `acf`, `ami` (the curves, k = 0 … max_lag); `dt` [s]; `ami_first_local_minimum` (the
    first local minimum of the AMI curve, significant or not); `ami_note` (why a local
    minimum was not accepted, e.g. a nearly flat AMI of a near-periodic signal).
    """

    acf_zero: Optional[int]
    acf_1e: Optional[int]
    ami_minimum: Optional[int]
    autocorrelation_time: int
    theiler_window: int
    acf: np.ndarray
    ami: np.ndarray
    dt: float = 1.0
    ami_first_local_minimum: Optional[int] = None
    ami_note: str = ""

    @property
    def suggested(self) -> int:
        """The suggestion: the first AMI minimum, else the ACF zero, else the 1/e time."""
        for v in (self.ami_minimum, self.acf_zero, self.acf_1e):
            if v is not None:
                return int(v)
        return 1

    def to_dict(self) -> dict:
        return {"acf_zero": self.acf_zero, "acf_1e": self.acf_1e, "ami_minimum": self.ami_minimum,
                "ami_first_local_minimum": self.ami_first_local_minimum, "ami_note": self.ami_note,
                "autocorrelation_time": self.autocorrelation_time, "theiler_window": self.theiler_window,
                "suggested_lag": self.suggested, "dt": self.dt,
                "suggested_lag_seconds": self.suggested * self.dt}


def _first_crossing(c, level):
    idx = np.flatnonzero(c <= level)
    return int(idx[0]) if idx.size else None


def theiler_window_from_acf(acf, max_lag) -> int:
    """The default Theiler window: the autocorrelation time (first lag where the
    autocorrelation falls to 1/e; max_lag if it never does), at least 1 sample."""
    t = _first_crossing(acf, 1 / np.e)
    return max(1, int(max_lag if t is None else t))


def theiler_window(x, *, max_lag: Optional[int] = None) -> int:
    """The default Theiler window w [samples] of a series: its autocorrelation time, the
    first lag where the autocorrelation falls to 1/e (Theiler 1986 asks for at least the
    correlation time; pass a larger window where the space–time separation plot asks for
    one).
    """
    a = np.asarray(x, dtype=float)
    ml = max_lag if max_lag is not None else max(1, min(a.size // 4, 2000))
    return theiler_window_from_acf(autocorrelation(a, ml), ml)


def suggest_lag(x, *, max_lag: Optional[int] = None, dt: float = 1.0, bins: Optional[int] = None) -> LagAdvice:
    """Lag advice from the autocorrelation (first zero, first fall to 1/e) and the first
    minimum of the average mutual information (Fraser & Swinney 1986).

    **Arguments**: `x` the series; `max_lag` (default min(N/4, 500) samples); `dt` [s]
    (reported only); `bins` of the mutual-information histogram.
    """
    from .records import check_values

    a = check_values(x)
    for name, v, low in (("max_lag", max_lag, 2), ("bins", bins, 2)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low):
            raise ValueError(f"{name} must be None or an integer >= {low}, got {v!r}")
    if isinstance(dt, bool) or not isinstance(dt, (int, float, np.integer, np.floating)) or not 0 < dt < np.inf:
        raise ValueError(f"dt must be a finite sampling interval > 0 [s], got {dt!r}")
    ml = int(max_lag) if max_lag is not None else max(2, min(a.size // 4, 500))
    acf = autocorrelation(a, ml)
    ami = average_mutual_information(a, min(ml, a.size // 2 - 1), bins=bins)
    zero = _first_crossing(acf, 0.0)
    e1 = _first_crossing(acf, 1 / np.e)
    nb = int(np.clip(np.ceil(a.size ** (1 / 3)), 8, 64)) if bins is None else int(bins)
    ami_min, first_local, note = first_ami_minimum(ami, n_samples=a.size, bins=nb)
    act = int(e1) if e1 is not None else ml
    return LagAdvice(zero, e1, ami_min, act, theiler_window_from_acf(acf, ml), acf, ami, float(dt),
                     ami_first_local_minimum=first_local, ami_note=note)


#: the AMI must fall by at least this fraction of I(1) over the lags scanned to carry lag information
AMI_MIN_DROP = 0.25


def first_ami_minimum(ami, *, n_samples: int, bins: int):
    """The first *significant* local minimum of an AMI curve I(k), k = 0 … K (Fraser &
    Swinney 1986 take the first minimum; on a near-periodic signal the equally-populated
    estimate is almost flat and its first wiggle is not a minimum of anything).

    A local minimum k is accepted when (1) the curve falls overall: I(1) − min I ≥
    `AMI_MIN_DROP`·I(1) (else no lag information: ``None``); (2) it lies in the lower half
    of that fall: I(1) − I(k) ≥ ½ (I(1) − min I); (3) it is prominent: after k the curve
    rises, before it falls below I(k) again, by at least three times the estimator's bias
    scale (b − 1)²/(2N) (b bins, N samples; the leading bias of a histogram estimate of
    mutual information, Roulston 1999, Physica D 125, 285). The thresholds are floodjax's
    choices.

    **Arguments**: `ami` (K+1,) the curve [nats]; `n_samples` N; `bins` b.

    **Returns** ``(minimum, first_local_minimum, note)``: the accepted lag (or ``None``), the
    first local minimum of the curve (or ``None``), and why earlier minima were rejected.
    """
    I = np.asarray(ami, dtype=float)
    if I.size < 4:
        return None, None, "AMI curve too short"
    mins = np.flatnonzero((I[1:-1] < I[:-2]) & (I[1:-1] <= I[2:])) + 1
    first_local = int(mins[0]) if mins.size else None
    top = I[1]
    drop = top - float(I[1:].min())
    if drop < AMI_MIN_DROP * top:
        return None, first_local, (f"the AMI falls by only {drop:.3g} of I(1) = {top:.3g} nats over {I.size - 1} lags "
                                   "(a near-periodic or noise-like signal): its local minima carry no lag information")
    noise = 3.0 * (bins - 1) ** 2 / (2.0 * n_samples)
    for k in mins:
        if top - I[k] < 0.5 * drop:
            continue
        after = I[k + 1:]
        below = np.flatnonzero(after < I[k])
        seg = after[:below[0]] if below.size else after
        if seg.size and seg.max() - I[k] >= noise:
            note = "" if k == first_local else f"local minima before lag {k} are not significant"
            return int(k), first_local, note
    return None, first_local, "no local minimum of the AMI is significant"


# ============================================================================ dimension advice
@dataclasses.dataclass(frozen=True)
class FalseNeighbours:
    """False nearest neighbours (Kennel, Brown & Abarbanel 1992) against the dimension.

    **Fields**: `dims` (n,); `fraction` (n,) fraction of false neighbours in dimension n
    (a neighbour in n dimensions is false if adding coordinate n+1 stretches the distance by
    more than `rtol`, or to more than `atol`·σ); `rtol`, `atol`, `lag`, `theiler`.
    """

    dims: np.ndarray
    fraction: np.ndarray
    rtol: float
    atol: float
    lag: int
    theiler: int

    def suggested(self, threshold: float = 0.01) -> Optional[int]:
        """The first dimension whose false-neighbour fraction is below `threshold`."""
        ok = np.flatnonzero(self.fraction <= threshold)
        return int(self.dims[ok[0]]) if ok.size else None

    def to_dict(self) -> dict:
        return {"dims": self.dims.tolist(), "fraction": self.fraction.tolist(), "rtol": self.rtol, "atol": self.atol,
                "lag": self.lag, "theiler": self.theiler, "suggested_dim": self.suggested()}


def false_nearest_neighbours(x, dims: Sequence[int], lag: int, *, rtol: float = 15.0, atol: float = 2.0,
                             theiler: int = 0) -> FalseNeighbours:
    """Fraction of false nearest neighbours for each dimension in `dims` (Kennel, Brown &
    Abarbanel 1992, Phys. Rev. A 45, 3403; criteria 1 with R_tol = `rtol` and 2 with
    A_tol = `atol` relative to the standard deviation of the series). Neighbours exclude the
    Theiler window; all dimensions use the same N − max(dims)·lag reference points.
    """
    from .neighbours import nearest_neighbours
    from .records import check_length, check_values

    a = check_values(x, name="x")
    dims = np.array(sorted({int(d) for d in dims}))
    if dims.size == 0 or dims[0] < 1:
        raise ValueError(f"dims must be embedding dimensions >= 1, got {dims!r}")
    m = check_length(a.size, int(dims[-1]) + 1, lag, minimum_vectors=2 * theiler + 3, what="false nearest neighbours")
    sd = float(a.std())
    frac = np.empty(dims.size)
    for q, n in enumerate(dims):
        Y = np.lib.stride_tricks.sliding_window_view(a, (n - 1) * lag + 1)[:m, ::lag]
        j, d = nearest_neighbours(np.ascontiguousarray(Y), 1, theiler=theiler)
        j, d = j[:, 0], d[:, 0]
        extra = np.abs(a[np.arange(m) + n * lag] - a[j + n * lag])
        with np.errstate(divide="ignore", invalid="ignore"):
            crit1 = np.where(d > 0, extra / d, np.inf) > rtol
        crit2 = np.sqrt(d ** 2 + extra ** 2) / sd > atol
        frac[q] = float(np.mean(crit1 | crit2))
    return FalseNeighbours(dims, frac, float(rtol), float(atol), int(lag), int(theiler))


@dataclasses.dataclass(frozen=True)
class CaoResult:
    """Cao's (1997) embedding statistics: `dims` (d,), `E1` (d,) = E(d+1)/E(d) (saturates
    near 1 from the minimum embedding dimension on), `E2` (d,) = E*(d+1)/E*(d) (≈ 1 for all
    d for a stochastic series, not for a deterministic one); `lag`, `theiler`."""

    dims: np.ndarray
    E1: np.ndarray
    E2: np.ndarray
    lag: int
    theiler: int

    def suggested(self, tol: float = 0.05) -> Optional[int]:
        """The first d from which E1 stays within `tol` of its last value, plus one (Cao's
        minimum embedding dimension d0 + 1)."""
        last = self.E1[-1]
        for q in range(self.dims.size):
            if np.all(np.abs(self.E1[q:] - last) <= tol * max(abs(last), 1e-12)):
                return int(self.dims[q]) + 1
        return None

    def to_dict(self) -> dict:
        return {"dims": self.dims.tolist(), "E1": self.E1.tolist(), "E2": self.E2.tolist(), "lag": self.lag,
                "theiler": self.theiler, "suggested_dim": self.suggested()}


def cao_embedding(x, dims: Sequence[int], lag: int, *, theiler: int = 0) -> CaoResult:
    """Cao's E1 and E2 for each dimension d in `dims` (L. Cao 1997, Physica D 110, 43–50):
    with n(i, d) the nearest neighbour of y_i(d) in the max norm (outside the Theiler window),
    a(i, d) = ‖y_i(d+1) − y_n(d+1)‖ / ‖y_i(d) − y_n(d)‖, E(d) = mean a(i, d),
    E1(d) = E(d+1)/E(d); E*(d) = mean |x_{i+dτ} − x_{n+dτ}|, E2(d) = E*(d+1)/E*(d).
    Pairs at zero distance (repeated vectors of quantised data) are skipped.
    """
    from .neighbours import Norm, nearest_neighbours
    from .records import check_length, check_values

    a = check_values(x, name="x")
    dims = np.array(sorted({int(d) for d in dims}))
    if dims.size == 0 or dims[0] < 1:
        raise ValueError(f"dims must be embedding dimensions >= 1, got {dims!r}")
    ds = np.arange(int(dims[0]), int(dims[-1]) + 2)
    m = check_length(a.size, int(ds[-1]) + 1, lag, minimum_vectors=2 * theiler + 3, what="Cao's method")
    E = np.empty(ds.size)
    Es = np.empty(ds.size)
    idx = np.arange(m)
    for q, d in enumerate(ds):
        Y = np.ascontiguousarray(np.lib.stride_tricks.sliding_window_view(a, (d - 1) * lag + 1)[:m, ::lag])
        j, dist = nearest_neighbours(Y, 1, theiler=theiler, norm=Norm.MAX)
        j, dist = j[:, 0], dist[:, 0]
        nxt = np.abs(a[idx + d * lag] - a[j + d * lag])
        ok = dist > 0
        E[q] = float(np.mean(np.maximum(dist[ok], nxt[ok]) / dist[ok]))
        Es[q] = float(np.mean(nxt))
    keep = np.isin(ds[:-1], dims)
    E1 = (E[1:] / E[:-1])[keep]
    with np.errstate(divide="ignore", invalid="ignore"):
        E2 = (Es[1:] / Es[:-1])[keep]
    return CaoResult(dims, E1, E2, int(lag), int(theiler))
