"""Correlation dimension from a scalar record (paper §2, Fig. 3).

- :func:`correlation_sum`: C(r) for embedding dimensions n = 1 … 14 (or any set) over an
  exact logarithmic grid of r, with the Theiler window's close-in-time pairs removed
  exactly (Grassberger & Procaccia 1983; Theiler 1986); the same counts for G contiguous
  segments of the record, from which every estimator below gets a dependence-aware
  standard error.
- :func:`local_slopes`: the Grassberger–Procaccia local slopes d log C / d log r.
- :func:`takens_theiler`: the Takens (1985) – Theiler (1988) maximum-likelihood estimator
  D_TT(r) = C(r) / ∫_0^r C(ρ)/ρ dρ, with C interpolated by power laws between grid points.
- :func:`judd_dimension`: Judd's estimator (K. Judd 1992, Physica D 56, 216–228; 1994,
  Physica D 71, 421–429), the dimension as a function of the cut-off r0, for several n,
  as the paper's Fig. 3.

**Judd's estimator as implemented** (docs/timeseries.md separates what comes from the
papers from floodjax's choices). Judd models the distribution of interpoint distances
below a cut-off ε0 as P(ε) ∝ ε^d q(ε), q a polynomial of order (degree) t, which is what a
set that is locally the Cartesian product of a Cantor-like set and a bounded connected
piece of a t-dimensional smooth manifold gives (the polynomial absorbs the edge effects of
the manifold factor: for the uniform t-cube P(ε) is exactly ε^t times a polynomial of
degree t). The distances below ε0 are binned on geometric bins; with bin edges ε0 = e_B >
e_{B−1} > … > e_L and the tail bin [0, e_L), the binned counts are multinomial with

    p_b = F(e_{b+1}/ε0) − F(e_b/ε0),   p_tail = F(e_L/ε0),
    F(x) = x^d q(x)/q(1),   q(x) = 1 + Σ_{j=1..t} c_j (x^j − 1)   (so F(1) = 1),

i.e. the likelihood conditional on ε < ε0 (equivalent to Judd's with one more cell above
ε0, whose probability only fixes the normalisation), and (d, c) maximise Σ n_b log p_b
subject to p_b > 0 and q(0) = 1 − Σ c_j > 0 (F a distribution function). floodjax climbs it
by Newton's method in (d, c_1 … c_t) from the pure power law (t = 0, started at the binned
Takens–Theiler value), with a backtracking line search that keeps the model valid (the
failures reported in ChaosTools.jl issue #114 / PR #139 came from letting the p_b go
negative), and reports d(r0) for every grid point r0 with enough pairs below it. The
likelihood can have a second, higher maximum at a d lower by ≈ 1 where q(0) ≪ q(1) (the
polynomial takes over a power of ε): `scan` looks for it on a grid of the profile
likelihood (concave in c), and such cut-offs are reported in `other_maximum` / `ambiguous`
rather than letting d(r0) jump between the two branches.

Free choices (floodjax's defaults, all overridable):

- the order t of q (`order`, default 1: the Cantor × interval structure of Hénon-like
  attractors; the attractor of a periodically forced oscillator is locally Cantor ×
  2-manifold, t = 2; t = 0 is the plain power law, the binned Takens–Theiler estimator);
- the bins: the exact binary grid of :func:`correlation_sum` (`bins_per_octave`, default
  16 per octave of r, i.e. Judd's ratio λ = 2^(−1/16)), all the way down to the smallest
  distance, with one tail bin below the lowest populated edge, or below `r_min` (censoring
  the smallest distances, e.g. below the quantisation step or the noise level);
- which r0 are reported: every grid edge with at least `min_pairs` pairs below it and at
  least `min_bins` occupied bins (defaults 500 and t + 3), up to where C = 0.5;
- a pseudo-count of 10⁻³ per bin inside the likelihood, which keeps empty bins at
  p_b > 0 (negligible against ≥ 500 pairs);
- the uncertainty: (a) the Wald interval from the observed information of the multinomial
  likelihood (`ci_low`, `ci_high`), which treats the distances as independent and is
  therefore too narrow — N points give N(N−1)/2 distances but far fewer independent ones
  (Judd 1992 makes this point); (b) `se_segments`, the standard error from G contiguous
  segments (batch means: s.d. of the segment estimates / √G), conservative because each
  segment has only 1/G² of the pairs; (c) `se_jackknife`, the block jackknife over the
  same G blocks using all pairs (Künsch 1989; the leave-one-block-out counts come from the
  per-block-pair histograms of the one pass), recommended; it errs on the large side by
  ≈ 1.3–1.5 against replicate records (tests and docs);
- the one-number summary (:meth:`JuddDimension.summary`): the longest and most precise run of
  cut-offs, at least an octave wide, over which d(r0) is flat within ±2 standard errors.

The correlation sums, the Takens–Theiler estimator and Judd's estimator are invariant under
rescaling the series (the grid is fixed relative to the series' range), which the tests
check.
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from typing import Optional, Sequence

import numpy as np

from ..status import Status
from .embedding import theiler_window
from .neighbours import CountMethod, Norm, distance_histogram
from .records import as_series, check_length

__all__ = ["CorrelationSum", "correlation_sum", "local_slopes", "takens_theiler", "TakensTheiler",
           "judd_dimension", "JuddDimension", "JuddPlateau", "JUDD_BIAS_DIMENSION"]


@dataclasses.dataclass(frozen=True, eq=False)
class CorrelationSum:
    """Correlation sums C(r) of a delay embedding for several dimensions.

    **Fields**

    - `dims` (D,); `lag` τ and `theiler` w [samples]; `norm`; `dt` [s]; `name`,
      `synthetic` (copied from the record).
    - `radii` (R,): the grid of r (exact binary edges, in the units of the series).
    - `counts` (D, R): pairs with distance < r (j − i > w, among `n_vectors` vectors).
    - `n_pairs`: all pairs counted per dimension, so C = counts / n_pairs.
    - `segment_counts` (G, D, R), `segment_pairs` (G,): the same for G contiguous
      segments of the record (G = 0: none). With ``method=CountMethod.DIAGONALS`` (the
      default) a segment is a block of ⌊n_vectors/G⌋ consecutive delay vectors of the one
      embedding (the within-block pairs, counted in the same pass as all pairs); with the
      other methods it is a contiguous piece of the record embedded on its own.
    - `block_counts` (G, G, D, R): pairs with distance < r between the vectors of blocks
      g ≤ h (zero for g > h); the leave-one-block-out counts of the block jackknife come
      from it (:meth:`jackknife_counts`). ``None`` for the other methods.
    - `status` (a :class:`floodjax.Status`), `stats` (timings).
    """

    dims: np.ndarray
    lag: int
    theiler: int
    norm: Norm
    radii: np.ndarray
    counts: np.ndarray
    n_pairs: int
    n_vectors: int
    segment_counts: np.ndarray
    segment_pairs: np.ndarray
    bins_per_octave: int
    dt: float = 1.0
    name: str = "series"
    synthetic: bool = False
    status: Status = Status.SUCCESS
    stats: dict = dataclasses.field(default_factory=dict)
    block_counts: Optional[np.ndarray] = None
    block_pairs: Optional[np.ndarray] = None

    @property
    def C(self) -> np.ndarray:
        """(D, R) the correlation sums C(r) = counts / n_pairs."""
        return self.counts / float(self.n_pairs)

    @property
    def n_blocks(self) -> int:
        """G, the number of blocks of the jackknife (0: none)."""
        return 0 if self.block_counts is None else int(self.block_counts.shape[0])

    def jackknife_counts(self):
        """Leave-one-block-out counts: ``(counts, n_pairs)`` with counts (G, D, R) the pairs
        below each r among the pairs with neither vector in block g, and n_pairs (G,) their
        number (Künsch 1989's block jackknife, applied to these U-statistics). ``None``
        without blocks."""
        if self.block_counts is None:
            return None
        B = self.block_counts
        diag = np.einsum("gg...->g...", B)
        touching = B.sum(axis=1) + B.sum(axis=0) - diag
        P = self.block_pairs
        ptouch = P.sum(axis=1) + P.sum(axis=0) - np.diagonal(P)
        return self.counts[None] - touching, self.n_pairs - ptouch

    def index(self, dim: int) -> int:
        """Row of embedding dimension `dim`."""
        hits = np.flatnonzero(self.dims == int(dim))
        if not hits.size:
            raise ValueError(f"dim {dim} was not computed; dims are {self.dims.tolist()}")
        return int(hits[0])

    def to_dict(self) -> dict:
        return {"dims": self.dims.tolist(), "lag": self.lag, "theiler": self.theiler, "norm": self.norm.value,
                "radii": self.radii.tolist(), "C": self.C.tolist(), "n_pairs": self.n_pairs,
                "n_vectors": self.n_vectors, "n_segments": int(self.segment_pairs.size), "n_blocks": self.n_blocks,
                "synthetic": self.synthetic,
                "status": self.status.name, "stats": self.stats}


def correlation_sum(x, *, dims: Sequence[int] = tuple(range(1, 15)), lag: int = 1, theiler: Optional[int] = None,
                    norm: Norm = Norm.EUCLIDEAN, bins_per_octave: int = 16, n_segments: int = 10,
                    method: CountMethod = CountMethod.DIAGONALS, dt: Optional[float] = None,
                    progress=None) -> CorrelationSum:
    """Correlation sums C(r) of the delay vectors of `x` for every dimension in `dims`.

    **Arguments**

    - `x`: a :class:`Series` or an array.
    - `dims`: embedding dimensions (default 1 … 14); `lag` τ [samples].
    - `theiler`: Theiler window w [samples] (default: the autocorrelation time,
      :func:`floodjax.timeseries.theiler_window`); pairs with |i − j| ≤ w are not counted.
    - `norm`: ``Norm.EUCLIDEAN`` (default) or ``Norm.MAX``.
    - `bins_per_octave` of r (default 16).
    - `n_segments`: G contiguous segments also counted (for standard errors; 0: none);
      with the default method they are G blocks of consecutive delay vectors, counted in
      the same pass with all pairs between blocks, which also gives the block jackknife.
    - `method`: how pairs are histogrammed (see :class:`CountMethod`).
    - `dt`: sampling interval when `x` is an array (default 1).
    - `progress`: callable(fraction) for progress reports.

    **Returns** a :class:`CorrelationSum`.

    **Raises** ``ValueError`` naming the argument (series too short for the embedding and
    the window, bad dims/lag/theiler).
    """
    s = as_series(x, dt=dt)
    a = s.values
    if isinstance(dims, (str, bytes)) or not all(isinstance(d, (int, np.integer)) and not isinstance(d, bool)
                                                 for d in np.atleast_1d(np.asarray(dims, dtype=object))):
        raise ValueError(f"dims must be embedding dimensions (integers >= 1), got {dims!r}")
    dims_a = np.array(sorted({int(d) for d in dims}))
    if dims_a.size == 0 or dims_a[0] < 1:
        raise ValueError(f"dims must be embedding dimensions >= 1, got {list(dims)!r}")
    if isinstance(lag, bool) or not isinstance(lag, (int, np.integer)) or lag < 1:
        raise ValueError(f"lag must be an integer >= 1, got {lag!r}")
    if theiler is not None and (isinstance(theiler, bool) or not isinstance(theiler, (int, np.integer))
                                or theiler < 0):
        raise ValueError(f"theiler must be an integer >= 0 [samples], got {theiler!r}")
    w = theiler_window(a) if theiler is None else int(theiler)
    if isinstance(n_segments, bool) or not isinstance(n_segments, (int, np.integer)) or n_segments < 0:
        raise ValueError(f"n_segments must be an integer >= 0, got {n_segments!r}")
    if theiler is not None and a.size - (int(dims_a[-1]) - 1) * lag >= 21 and a.size - (int(dims_a[-1]) - 1) * lag < w + 20:
        raise ValueError(f"theiler = {w} is too large for {a.size} samples at dim {dims_a[-1]}, lag {lag} "
                         "(at least theiler + 20 delay vectors are needed)")
    m = check_length(a.size, int(dims_a[-1]), lag, minimum_vectors=w + 20, what="the correlation sum", name="x")
    t0 = time.perf_counter()
    scale = (float(a.min()), float(np.ptp(a)))
    seg_cum, seg_pairs = [], []
    span = (int(dims_a[-1]) - 1) * lag
    G = int(n_segments)
    if G:
        L = a.size // G
        if L - span < w + 20:
            raise ValueError(f"n_segments = {G}: segments of {L} samples are too short for dim {dims_a[-1]}, lag {lag} "
                             f"and a Theiler window (theiler) of {w}; use fewer segments (n_segments=0 for none)")
    in_pass = G >= 2 and method is CountMethod.DIAGONALS
    H = distance_histogram(a, dims_a, lag, w, norm=norm, bins_per_octave=bins_per_octave, method=method,
                           progress=progress, scale=scale, trim=False, blocks=G if in_pass else 0)
    t_full = time.perf_counter() - t0
    block_cum = None
    if in_pass:
        block_cum = H.block_cumulative()
        seg_cum = [block_cum[g, g] for g in range(G)]
        seg_pairs = [int(H.block_n_pairs[g, g]) for g in range(G)]
    elif G:
        for g in range(G):
            Hg = distance_histogram(a[g * L:(g + 1) * L], dims_a, lag, w, norm=norm, bins_per_octave=bins_per_octave,
                                    method=method, scale=scale, trim=False)
            seg_cum.append(Hg.cumulative())
            seg_pairs.append(Hg.n_pairs)
    cum = H.cumulative()
    tot = H.counts.sum(axis=0)
    nz = np.flatnonzero(tot)
    first, last = int(nz[0]), int(nz[-1]) + 1  # edges first … last+1 carry the information
    sl = slice(first, last + 1)
    radii = H.edges[sl]
    counts = cum[:, sl]
    sc = np.stack([c[:, sl] for c in seg_cum]) if G else np.zeros((0, dims_a.size, radii.size), dtype=np.int64)
    stats = {"seconds": time.perf_counter() - t0, "seconds_full_record": t_full, "method": method.value,
             "segments": "blocks of the one embedding, same pass" if in_pass else
             ("separate pieces of the record" if G else "none")}
    return CorrelationSum(dims=dims_a, lag=int(lag), theiler=w, norm=norm, radii=radii, counts=counts,
                          n_pairs=H.n_pairs, n_vectors=m, segment_counts=sc,
                          segment_pairs=np.asarray(seg_pairs, dtype=np.int64), bins_per_octave=int(bins_per_octave),
                          dt=s.dt, name=s.name, synthetic=s.synthetic, stats=stats,
                          block_counts=None if block_cum is None else block_cum[..., sl],
                          block_pairs=None if block_cum is None else np.asarray(H.block_n_pairs))


def local_slopes(cs: CorrelationSum, *, half_width: Optional[int] = None):
    """Grassberger–Procaccia local slopes d log C / d log r.

    The slope at grid point b is the secant between b − h and b + h (h = `half_width`,
    default a quarter octave: the slope spans half an octave of r). **Returns**
    ``(r, slopes)``: (R,) radii and (D, R) slopes (NaN where C = 0 or at the ends).
    """
    h = max(1, cs.bins_per_octave // 4) if half_width is None else int(half_width)
    with np.errstate(divide="ignore", invalid="ignore"):
        lc = np.log(cs.C)
        lr = np.log(cs.radii)
    sl = np.full(cs.counts.shape, np.nan)
    if cs.radii.size > 2 * h:
        num = lc[:, 2 * h:] - lc[:, :-2 * h]
        den = lr[2 * h:] - lr[:-2 * h]
        sl[:, h:-h] = num / den
    sl[~np.isfinite(sl)] = np.nan
    return cs.radii, sl


# ============================================================================ Takens–Theiler
@dataclasses.dataclass(frozen=True, eq=False)
class TakensTheiler:
    """The Takens–Theiler estimator D_TT(r) for every grid radius.

    **Fields**: `dims` (D,); `radii` (R,); `dimension` (D, R); `se_naive` (D, R) =
    D/√(pairs below r) (independent-distance assumption: too small); `se_segments` (D, R)
    (batch means over the record's segments; NaN without segments); `n_below` (D, R);
    `se_jackknife` (D, R): the block jackknife over the G blocks of the correlation sum
    (NaN without blocks; see the module docstring).
    """

    dims: np.ndarray
    radii: np.ndarray
    dimension: np.ndarray
    se_naive: np.ndarray
    se_segments: np.ndarray
    n_below: np.ndarray
    se_jackknife: Optional[np.ndarray] = None

    def at(self, dim: int, r: float):
        """(D_TT, se_segments) of dimension `dim` at the largest grid radius ≤ `r`."""
        i = int(np.flatnonzero(self.dims == dim)[0])
        b = max(0, int(np.searchsorted(self.radii, r, side="right")) - 1)
        return float(self.dimension[i, b]), float(self.se_segments[i, b])


def _tt_curve(counts, radii):
    """D_TT at every radius from cumulative counts (…, R) by power-law interpolation."""
    c = counts.astype(float)
    lr = np.log(radii)
    with np.errstate(divide="ignore", invalid="ignore"):
        a = np.diff(np.log(c), axis=-1) / np.diff(lr)  # local exponent per interval
        seg = np.where(np.isfinite(a) & (a > 0), np.diff(c, axis=-1) / a, 0.0)
        seg = np.where((c[..., :-1] == 0) & (c[..., 1:] > 0), 0.0, seg)
    # below the first populated radius the lowest interval's exponent continues the power law
    integral = np.concatenate([np.zeros(c.shape[:-1] + (1,)), np.cumsum(seg, axis=-1)], axis=-1)
    first = np.argmax(c > 0, axis=-1)
    out = np.full(c.shape, np.nan)
    it = np.ndindex(c.shape[:-1])
    for ix in it:
        f = int(first[ix])
        if c[ix + (f,)] == 0:
            continue
        # below the first populated radius: the power law from there to where C has grown 10-fold
        cf = c[ix + (f,)]
        f2 = int(np.argmax(c[ix] >= 10.0 * cf))
        aa = np.log(c[ix + (f2,)] / cf) / (lr[f2] - lr[f]) if f2 > f else np.nan
        base = cf / aa if np.isfinite(aa) and aa > 0 else np.nan
        I = integral[ix] - integral[ix][f] + base
        with np.errstate(divide="ignore", invalid="ignore"):
            d = c[ix] / I
        d[: f + 1] = np.nan
        out[ix] = d
    return out


def takens_theiler(cs: CorrelationSum) -> TakensTheiler:
    """The Takens–Theiler maximum-likelihood dimension D_TT(r) = C(r) / ∫_0^r C(ρ)/ρ dρ at
    every grid radius r (Takens 1985, Lecture Notes in Math. 1125; Theiler 1988, Phys. Lett.
    A 133, 195), C interpolated by a power law between grid points (as TISEAN's c2t), with a
    naive, a segment-based and a block-jackknife standard error (see the module docstring)."""
    d = _tt_curve(cs.counts, cs.radii)
    with np.errstate(divide="ignore", invalid="ignore"):
        naive = d / np.sqrt(cs.counts)
    if cs.segment_pairs.size >= 2:
        ds = _tt_curve(cs.segment_counts, cs.radii)
        G = ds.shape[0]
        with np.errstate(invalid="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            se = np.nanstd(ds, axis=0, ddof=1) / np.sqrt(G)
        se[np.sum(np.isfinite(ds), axis=0) < G] = np.nan
    else:
        se = np.full(d.shape, np.nan)
    sej = np.full(d.shape, np.nan)
    jk = cs.jackknife_counts()
    if jk is not None:
        sej = _jackknife_se(_tt_curve(jk[0], cs.radii))
    return TakensTheiler(cs.dims, cs.radii, d, naive, se, cs.counts, se_jackknife=sej)


def _jackknife_se(est):
    """Block-jackknife standard error from the G leave-one-block-out estimates (G, ...):
    √((G−1)/G · Σ_g (θ_(g) − θ̄)²) (Künsch 1989); NaN where any of them is missing."""
    G = est.shape[0]
    ok = np.all(np.isfinite(est), axis=0)
    e = np.where(ok, est, 0.0)
    mean = e.mean(axis=0)
    se = np.sqrt((G - 1) / G * np.sum((e - mean) ** 2, axis=0))
    return np.where(ok, se, np.nan)


# ============================================================================ Judd
#: Judd (1992, abstract): above about 3.5 the estimate has a bias that depends on the set
JUDD_BIAS_DIMENSION = 3.5


@dataclasses.dataclass(frozen=True)
class JuddPlateau:
    """A summary of Judd's d(r0) for one embedding dimension (:meth:`JuddDimension.summary`).

    **Fields**: `dim`; `dimension` (median d over the selected cut-offs); `se` (the median
    standard error there: the block jackknife where available, else the segments; the
    estimates at neighbouring r0 share most pairs, so averaging them does not shrink it);
    `low`, `high` (the range of d over the selection); `r0_low`, `r0_high`; `n_cutoffs`;
    `selection` (``"flat"``: the longest-and-most-precise range of cut-offs, at least an
    octave wide, over which d(r0) stays within ±2 se of its midrange; ``"range"``: the r0 range you gave;
    ``"quantile"``: the smallest cut-offs; ``"none"``: nothing qualified); `note`
    (warnings: a flat range shorter than asked, a value above Judd's 3.5).
    """

    dim: int
    dimension: float
    se: float
    low: float
    high: float
    r0_low: float
    r0_high: float
    n_cutoffs: int
    selection: str
    note: str = ""

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def describe(self) -> str:
        if self.n_cutoffs == 0:
            return f"n = {self.dim:2d}: no estimate ({self.note or 'no cut-off qualified'})"
        return (f"n = {self.dim:2d}: d = {self.dimension:.3f} ± {self.se:.3f} (range {self.low:.3f} … {self.high:.3f} "
                f"over r0 = {self.r0_low:.4g} … {self.r0_high:.4g}, {self.n_cutoffs} cut-offs, {self.selection})"
                + (f"; {self.note}" if self.note else ""))


@dataclasses.dataclass(frozen=True, eq=False)
class JuddDimension:
    """Judd's dimension estimate as a function of the cut-off r0 (the paper's Fig. 3).

    **Fields**

    - `dims` (D,); `order` t of the polynomial; `radii` (R,) the candidate cut-offs r0.
    - `dimension` (D, R): d(r0) (NaN where not estimated: too few pairs or bins below r0,
      or a failed fit).
    - `ci_low`, `ci_high` (D, R): 95 % Wald interval of the likelihood (independent
      distances assumed: too narrow, see the module docstring).
    - `se_segments` (D, R): standard error from the record's segments (batch means); NaN
      where fewer than two segments gave an estimate.
    - `coefficients` (D, R, t): c_1 … c_t of q.
    - `n_below` (D, R): pairs below r0; `converged` (D, R) bool.
    - `name`, `synthetic`; `status`: ``SUCCESS`` if any estimate exists; `stats`.
    - `se_jackknife` (D, R): the block jackknife over the correlation sum's G blocks
      (all pairs used; NaN without blocks or where a leave-one-out fit failed);
      `n_blocks` G; `r_min` (distances below it were censored into the tail bin; ``None``:
      none); `bins_per_octave` of the grid.
    - `other_maximum` (D, R): d of a higher maximum of the likelihood than the reported
      one (by more than e² in likelihood ratio, at a d more than 0.05 away), NaN where there
      is none (``None``: not scanned). Such maxima have q(0) ≪ q(1) — the polynomial takes
      over a power of ε — which Judd's model (q the slowly varying manifold factor) does
      not mean; `dimension` reports the maximum on the branch connected to the power law,
      and :attr:`ambiguous` marks these cut-offs.
    """

    dims: np.ndarray
    order: int
    radii: np.ndarray
    dimension: np.ndarray
    ci_low: np.ndarray
    ci_high: np.ndarray
    se_segments: np.ndarray
    coefficients: np.ndarray
    n_below: np.ndarray
    converged: np.ndarray
    name: str = "series"
    synthetic: bool = False
    status: Status = Status.SUCCESS
    stats: dict = dataclasses.field(default_factory=dict)
    se_jackknife: Optional[np.ndarray] = None
    n_blocks: int = 0
    r_min: Optional[float] = None
    bins_per_octave: int = 16
    other_maximum: Optional[np.ndarray] = None

    @property
    def ambiguous(self) -> np.ndarray:
        """(D, R) True where the likelihood has a higher maximum at another d
        (`other_maximum`): the estimate there is not identified by the data."""
        if self.other_maximum is None:
            return np.zeros(self.dimension.shape, dtype=bool)
        return np.isfinite(self.other_maximum) & np.isfinite(self.dimension)

    def curve(self, dim: int):
        """``(r0, d, se)`` of dimension `dim` where estimated (se: the segment standard error;
        :meth:`standard_error` gives the recommended one)."""
        i = int(np.flatnonzero(self.dims == dim)[0])
        ok = np.isfinite(self.dimension[i])
        return self.radii[ok], self.dimension[i, ok], self.se_segments[i, ok]

    def standard_error(self) -> np.ndarray:
        """(D, R) the recommended standard error of d(r0): the block jackknife where it
        exists, else the segment (batch-means) error; NaN where neither does."""
        se = self.se_segments
        if self.se_jackknife is not None:
            se = np.where(np.isfinite(self.se_jackknife), self.se_jackknife, se)
        return se

    def confidence_interval(self, level: float = 0.95):
        """``(low, high)`` (D, R): d ± t·se with the :meth:`standard_error` and Student's t
        with G − 1 degrees of freedom (G blocks or segments; normal without them)."""
        from scipy.stats import norm as _normal, t as _student

        if not 0 < level < 1:
            raise ValueError(f"level must be in (0, 1), got {level!r}")
        G = self.n_blocks or int(self.stats.get("n_segments", 0))
        q = float(_student.ppf(0.5 + level / 2, G - 1)) if G >= 2 else float(_normal.ppf(0.5 + level / 2))
        se = self.standard_error()
        return self.dimension - q * se, self.dimension + q * se

    def summary(self, dims: Optional[Sequence[int]] = None, *, r0_range=None, quantile: Optional[float] = None,
                max_se: Optional[float] = None, min_octaves: float = 1.0) -> dict:
        """One value of d with its uncertainty per embedding dimension.

        Default selection (``"flat"``): consider the cut-offs where d(r0) and its
        :meth:`standard_error` exist, the likelihood has a single maximum (not
        :attr:`ambiguous`) and, if given, se ≤ `max_se`; a run of consecutive cut-offs is
        *flat* when every d(r0) in it lies within ±2·se of its midrange (se: the mean over
        the run) — flat within its own uncertainty. The plateau is the flat run spanning at
        least `min_octaves` of r0 (default 1) with the most octaves per unit of mean se
        (long and precise; ties: the smaller r0, Judd's small scales); if no flat run is
        that wide, the widest, with a note. The reported se is statistical; the range
        (low … high) shows the systematic variation of d(r0) over the plateau (lacunarity).
        Give `r0_range` = (lo, hi) to choose the cut-offs yourself, or `quantile` for the
        smallest fraction of them (the first pass's summary, 0.25). **Returns** a dict dim →
        :class:`JuddPlateau`.
        """
        se_all = self.standard_error()
        out = {}
        for n in (self.dims if dims is None else dims):
            i = self._row(int(n))
            d, se, r = self.dimension[i], se_all[i], self.radii
            ok = np.isfinite(d)
            if r0_range is not None:
                sel = ok & (r >= r0_range[0]) & (r <= r0_range[1])
                out[int(n)] = self._plateau(int(n), sel, "range", "")
                continue
            if quantile is not None:
                idx = np.flatnonzero(ok)
                sel = np.zeros(r.size, dtype=bool)
                sel[idx[:max(1, int(np.ceil(quantile * idx.size)))]] = True
                out[int(n)] = self._plateau(int(n), sel & ok, "quantile", "")
                continue
            good = ok & np.isfinite(se) & ~self.ambiguous[i]
            if max_se is not None:
                good &= se <= max_se
            best = _choose_plateau(r, d, se, good, min_octaves)
            if best is None:
                out[int(n)] = self._plateau(int(n), np.zeros(r.size, dtype=bool), "none",
                                            "no cut-off has an estimate with a standard error"
                                            + (f" <= {max_se}" if max_se is not None else "")
                                            + " and a single maximum of the likelihood")
                continue
            a, b, note = best
            sel = np.zeros(r.size, dtype=bool)
            sel[a:b + 1] = True
            out[int(n)] = self._plateau(int(n), sel, "flat", note)
        return out

    def plateau(self, dims: Optional[Sequence[int]] = None, *, r0_range=None, quantile: Optional[float] = None):
        """A summary of d(r0) per dimension: ``(median d, min d, max d)`` over the cut-offs
        chosen by :meth:`summary` (default: the widest range flat within its uncertainty;
        `r0_range` = (lo, hi), or `quantile` for the smallest fraction of the cut-offs, as
        the first pass did with 0.25). **Returns** a dict dim → (median, min, max); use
        :meth:`summary` for the uncertainty and the range of r0."""
        return {k: (v.dimension, v.low, v.high) for k, v in self.summary(dims, r0_range=r0_range,
                                                                         quantile=quantile).items()}

    def _row(self, dim):
        hits = np.flatnonzero(self.dims == dim)
        if not hits.size:
            raise ValueError(f"dim {dim} was not estimated; dims are {self.dims.tolist()}")
        return int(hits[0])

    def _plateau(self, dim, sel, how, note):
        i = self._row(dim)
        d = self.dimension[i, sel]
        if not d.size:
            nan = float("nan")
            return JuddPlateau(dim, nan, nan, nan, nan, nan, nan, 0, "none", note or "no cut-off in the selection")
        se = self.standard_error()[i, sel]
        med = float(np.median(d))
        if med > JUDD_BIAS_DIMENSION:
            note = "; ".join(x for x in (note, f"d > {JUDD_BIAS_DIMENSION}: Judd (1992) reports a bias that depends on "
                                               "the structure of the set above about 3.5") if x)
        r = self.radii[sel]
        se_med = float(np.nanmedian(se)) if np.any(np.isfinite(se)) else float("nan")
        return JuddPlateau(dim, med, se_med, float(d.min()), float(d.max()), float(r.min()), float(r.max()),
                           int(d.size), how, note)

    def to_dict(self) -> dict:
        out = {"dims": self.dims.tolist(), "order": self.order, "r0": self.radii.tolist(),
               "dimension": self.dimension.tolist(), "ci_low": self.ci_low.tolist(), "ci_high": self.ci_high.tolist(),
               "se_segments": self.se_segments.tolist(), "synthetic": self.synthetic, "status": self.status.name,
               "stats": self.stats, "n_blocks": self.n_blocks, "r_min": self.r_min}
        if self.se_jackknife is not None:
            out["se_jackknife"] = self.se_jackknife.tolist()
        return out


def _flat_windows(d, se, good):
    """For every start a, the longest run a … b of consecutive good grid points over which
    every d lies within ±2·(mean se over the run) of the run's midrange. **Returns** a list
    of (a, b, mean se)."""
    R = d.size
    cs = np.concatenate([[0.0], np.cumsum(np.where(good, se, 0.0))])
    out = []
    for a in range(R):
        if not good[a]:
            continue
        lo = hi = d[a]
        b = a
        while b + 1 < R and good[b + 1]:
            lo2, hi2 = min(lo, d[b + 1]), max(hi, d[b + 1])
            if hi2 - lo2 > 4.0 * (cs[b + 2] - cs[a]) / (b + 2 - a):
                break
            lo, hi, b = lo2, hi2, b + 1
        out.append((a, b, (cs[b + 1] - cs[a]) / (b + 1 - a)))
    return out


def _choose_plateau(r, d, se, good, min_octaves):
    """The plateau of :meth:`JuddDimension.summary`: among the flat runs spanning at least
    `min_octaves` of r0, the one with the most octaves per unit of mean standard error
    (long and precise; ties: the smaller r0); if none is that wide, the widest.
    **Returns** ``(a, b, note)`` or ``None``."""
    wins = _flat_windows(d, se, good)
    if not wins:
        return None
    span = [float(np.log2(r[b] / r[a])) for a, b, _ in wins]
    wide = [(-o / m, a, b) for (a, b, m), o in zip(wins, span) if o >= min_octaves and m > 0]
    if wide:
        _, a, b = min(wide)
        return a, b, ""
    k = int(np.argmax(span))
    a, b, _ = wins[k]
    return a, b, f"no flat range spans {min_octaves} octave(s) of r0; the widest spans {span[k]:.2f}"


_PSEUDO = 1e-3
#: a maximum elsewhere is reported when its log-likelihood exceeds the branch's by this much
#: (a likelihood ratio of e² ≈ 7.4)
_LL_MARGIN = 2.0


class _JuddFit:
    """The binned problems of one call: for problem p (one cut-off r0), the edges
    x_0 < … < x_K = 1 of its bins in units of r0 (padded with 1: empty, inactive bins), the
    counts n_b of [x_b, x_{b+1}), the tail count nt of [0, x_0); log x and x^j − 1 are
    precomputed (they do not depend on the parameters)."""

    def __init__(self, X, n, nt, act):
        self.X, self.n, self.nt, self.act = X, n, nt, act
        self.LX = np.log(X)
        self.PW = [X ** j - 1.0 for j in range(1, 5)]
        self.w = np.where(act, n + _PSEUDO, 0.0)


def _F(fit, d, c, order):
    """x^d and F(x) = x^d (1 + Σ_j c_j (x^j − 1)) at every edge (P, K+1)."""
    with np.errstate(over="ignore", invalid="ignore"):  # trial steps of the line search; rejected there
        xd = np.exp(d[:, None] * fit.LX)
        poly = 1.0
        for j in range(order):
            poly = poly + c[:, j:j + 1] * fit.PW[j]
        return xd, xd * poly


def _objective(fit, d, c, order):
    """The binned log-likelihood Σ_b w_b log(F_{b+1} − F_b) + nt log F_0 (−inf where a
    bin probability is not positive or q(0) ≤ 0)."""
    F = _F(fit, d, c, order)[1]
    with np.errstate(invalid="ignore"):
        p = F[:, 1:] - F[:, :-1]
    act = fit.act
    # a distribution function: positive bin probabilities and q(0) = 1 − Σ c_j > 0 (the
    # edges never reach 0, so a q that changes sign inside the tail bin is excluded here)
    ok = np.all((p > 0) | ~act, axis=1) & (F[:, 0] > 0) & (1.0 - c.sum(axis=1) > 0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ll = np.sum(np.where(act, fit.w * np.log(np.where(act, p, 1.0)), 0.0), axis=1) + fit.nt * np.log(F[:, 0])
    return np.where(ok, ll, -np.inf)


def _newton(fit, d, c, order, max_iter=80, tol=1e-9, fix_d=False):
    """Newton ascent of the binned likelihood in θ = (d, c_1 … c_t) for all problems at
    once, with a backtracking line search that keeps every bin probability positive
    (`fix_d`: in c only, d held: the profile likelihood, concave in c)."""
    P = d.size
    k = 1 + order
    conv = np.zeros(P, dtype=bool)
    ll = _objective(fit, d, c, order)
    H = np.zeros((P, k, k))
    act, w, nt, LX = fit.act, fit.w, fit.nt, fit.LX
    for _ in range(max_iter):
        xd, F = _F(fit, d, c, order)
        # derivatives of F at the edges: ∂F/∂d = log x F, ∂F/∂c_j = x^d (x^j − 1)
        Ge = [LX * F] + [xd * fit.PW[j] for j in range(order)]
        Ge = np.stack(Ge, axis=-1)  # (P, K+1, k)
        Hdd_e = LX * Ge[..., 0]
        Hdc_e = LX[..., None] * Ge[..., 1:]
        p = F[:, 1:] - F[:, :-1]
        g = Ge[:, 1:] - Ge[:, :-1]
        hdd = Hdd_e[:, 1:] - Hdd_e[:, :-1]
        hdc = Hdc_e[:, 1:] - Hdc_e[:, :-1]
        pp = np.where(act, p, 1.0)
        wp = w / pp
        Ft, Gt, Hddt, Hdct = F[:, 0], Ge[:, 0], Hdd_e[:, 0], Hdc_e[:, 0]
        grad = np.matmul(wp[:, None, :], g)[:, 0] + (nt / Ft)[:, None] * Gt
        # Hessian: Σ w (∇²p/p − ∇p∇pᵀ/p²) + tail (batched matrix products)
        H = -np.matmul(np.swapaxes(g * (w / pp ** 2)[..., None], 1, 2), g)
        H[:, 0, 0] += np.sum(wp * hdd, axis=1)
        if order:
            cross = np.matmul(wp[:, None, :], hdc)[:, 0]
            H[:, 0, 1:] += cross
            H[:, 1:, 0] += cross
        tw = nt / Ft
        H -= (nt / Ft ** 2)[:, None, None] * Gt[:, :, None] * Gt[:, None, :]
        H[:, 0, 0] += tw * Hddt
        if order:
            H[:, 0, 1:] += tw[:, None] * Hdct
            H[:, 1:, 0] += tw[:, None] * Hdct
        # ascent step: Newton where −H is positive definite, else regularised
        A = -H
        if fix_d:
            Ac = A[:, 1:, 1:]
            eig_min = np.linalg.eigvalsh(Ac)[:, 0]
            scale = np.abs(np.trace(Ac, axis1=1, axis2=2)) / order
            shift = np.where(eig_min > 1e-12 * scale + 1e-300, 0.0, np.abs(eig_min) + 1e-3 * scale + 1e-12)
            step = np.zeros((P, k))
            step[:, 1:] = np.linalg.solve(Ac + shift[:, None, None] * np.eye(order), grad[:, 1:, None])[..., 0]
        else:
            eig_min = np.linalg.eigvalsh(A)[:, 0]
            shift = np.where(eig_min > 1e-12 * np.abs(A[:, 0, 0]) + 1e-300, 0.0,
                             np.abs(eig_min) + 1e-3 * np.abs(A[:, 0, 0]) + 1e-12)
            A = A + shift[:, None, None] * np.eye(k)
            step = np.linalg.solve(A, grad[..., None])[..., 0]
        step[conv] = 0.0
        alpha = np.ones(P)
        accepted = np.zeros(P, dtype=bool) | conv
        for _ls in range(40):
            dn = d + alpha * step[:, 0]
            cn = c + alpha[:, None] * step[:, 1:]
            lln = _objective(fit, dn, cn, order)
            good = (lln >= ll - 1e-12 * np.abs(ll)) & ~accepted & (dn > 0)
            d = np.where(good, dn, d)
            c = np.where(good[:, None], cn, c)
            newly = good & (np.abs(lln - ll) <= tol * np.maximum(1.0, np.abs(ll)))
            ll = np.where(good, lln, ll)
            conv |= newly | (good & (np.max(np.abs(alpha[:, None] * step), axis=1) < tol))
            accepted |= good
            if np.all(accepted):
                break
            alpha = np.where(accepted, alpha, alpha * 0.5)
        conv |= ~accepted  # no ascent possible from here: a (numerically) stationary point
        if np.all(conv):
            break
    return d, c, ll, conv, -H


def judd_dimension(cs: CorrelationSum, *, order: int = 1, min_pairs: int = 500, min_bins: Optional[int] = None,
                   r0_max: Optional[float] = None, dims: Optional[Sequence[int]] = None,
                   r_min: Optional[float] = None, jackknife: bool = True, scan: bool = True) -> JuddDimension:
    """Judd's maximum-likelihood dimension d(r0) for every cut-off r0 on the grid of `cs`
    (Judd 1992, 1994; see the module docstring for the model, the fit and the choices).

    **Arguments**: `cs` a :class:`CorrelationSum`; `order` t ≥ 0 of the polynomial q
    (default 1; Judd's model takes t = the topological dimension of the manifold factor of
    the attractor: 1 for Hénon-like sets, 2 for the Lorenz attractor and the attractor of a
    periodically forced oscillator); `min_pairs` below r0 (default 500); `min_bins`
    occupied bins below r0 (default t + 3); `r0_max` the largest cut-off (default: the
    radius where C reaches 0.5, beyond which "small scales" no longer apply); `dims`
    (default all of `cs`); `r_min`: distances below it are censored (lumped into the tail
    bin [0, r_min), e.g. below the noise level or the quantisation step; default: only
    those below the lowest populated edge); `jackknife` (default True): the block-jackknife
    standard error when `cs` has blocks (G extra fits); `scan` (default True): also scan
    the profile likelihood for a higher maximum at another d (`other_maximum`).

    **Returns** a :class:`JuddDimension`.

    **Raises** ``ValueError`` for a bad order, r_min or dims.
    """
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or not 0 <= order <= 4:
        raise ValueError(f"order must be an integer in 0..4, got {order!r}")
    if r_min is not None and not (np.isfinite(r_min) and r_min > 0):
        raise ValueError(f"r_min must be a positive distance (in the units of the series), got {r_min!r}")
    mb = order + 3 if min_bins is None else int(min_bins)
    use = cs.dims if dims is None else np.array([int(d) for d in dims])
    rows = [cs.index(int(n)) for n in use]
    t0 = time.perf_counter()
    R = cs.radii.size
    D = len(rows)
    out_d = np.full((D, R), np.nan)
    lo = np.full((D, R), np.nan)
    hi = np.full((D, R), np.nan)
    se_seg = np.full((D, R), np.nan)
    se_jk = np.full((D, R), np.nan)
    coef = np.full((D, R, order), np.nan)
    nbelow = np.zeros((D, R), dtype=np.int64)
    conv_all = np.zeros((D, R), dtype=bool)
    alt = np.full((D, R), np.nan)
    G = cs.segment_pairs.size
    jk = cs.jackknife_counts() if jackknife else None
    L_min = 0 if r_min is None else int(np.searchsorted(cs.radii, r_min, side="left"))
    for q, row in enumerate(rows):
        cum = cs.counts[row].astype(float)
        nbelow[q] = cs.counts[row]
        rmax = r0_max if r0_max is not None else cs.radii[min(R - 1, int(np.searchsorted(cs.C[row], 0.5)))]
        cands = [B for B in range(R) if cs.radii[B] <= rmax * (1 + 1e-12)]
        probs = _judd_problems(cum, cs.radii, cands, min_pairs, mb, L_min=L_min)
        if probs is None:
            continue
        Bs, fit = probs
        d, c, ll, conv, A = _solve(fit, order)
        if scan:
            d_o, _, ll_o = _other_maxima(fit, order, float(cs.dims[row]) + 2.0)
            other = (ll_o > ll + _LL_MARGIN) & (np.abs(d_o - d) > 0.05)
            alt[q, Bs] = np.where(other, d_o, np.nan)
        with np.errstate(invalid="ignore"):
            cov = np.linalg.inv(A)
            se = np.sqrt(np.maximum(cov[:, 0, 0], 0.0))
        ok = conv & np.isfinite(d)
        out_d[q, Bs] = np.where(ok, d, np.nan)
        lo[q, Bs] = np.where(ok, d - 1.96 * se, np.nan)
        hi[q, Bs] = np.where(ok, d + 1.96 * se, np.nan)
        coef[q, Bs] = np.where(ok[:, None], c, np.nan)
        conv_all[q, Bs] = ok
        if G >= 2:
            seg_d = _refits(cs.segment_counts[:, row], cs.radii, Bs, max(20, min_pairs // G), mb, L_min, order, d, c, ok)
            n_ok = np.sum(np.isfinite(seg_d), axis=0)
            with np.errstate(invalid="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                s = np.nanstd(seg_d, axis=0, ddof=1) / np.sqrt(G)
            se_seg[q, Bs] = np.where(n_ok >= max(2, G // 2), s * np.sqrt(G / np.maximum(n_ok, 1)), np.nan)
        if jk is not None:
            jk_d = _refits(jk[0][:, row], cs.radii, Bs, 1, mb, L_min, order, d, c, ok)
            se_jk[q, Bs] = np.where(ok, _jackknife_se(jk_d), np.nan)
    status = Status.SUCCESS if np.any(np.isfinite(out_d)) else Status.NOT_COMPUTED
    return JuddDimension(dims=np.asarray(use), order=int(order), radii=cs.radii, dimension=out_d, ci_low=lo,
                         ci_high=hi, se_segments=se_seg, coefficients=coef, n_below=nbelow, converged=conv_all,
                         name=cs.name, synthetic=cs.synthetic, status=status,
                         stats={"seconds": time.perf_counter() - t0, "pseudo_count": _PSEUDO, "n_segments": int(G)},
                         other_maximum=alt if scan else None,
                         se_jackknife=se_jk if jk is not None else None, n_blocks=0 if jk is None else int(jk[0].shape[0]),
                         r_min=None if r_min is None else float(r_min), bins_per_octave=int(cs.bins_per_octave))


def _refits(counts, radii, Bs, min_pairs, min_bins, L_min, order, d, c, ok):
    """d at the cut-offs `Bs` for each of G count sets (G, R) — the segments or the
    leave-one-block-out counts — by Newton from the full record's solution (d, c).
    **Returns** (G, len(Bs)), NaN where a fit is missing or failed."""
    out = np.full((counts.shape[0], len(Bs)), np.nan)
    for g in range(counts.shape[0]):
        pg = _judd_problems(counts[g].astype(float), radii, Bs, min_pairs, min_bins, L_min=L_min)
        if pg is None:
            continue
        Bg, fitg = pg
        pos = np.searchsorted(Bs, Bg)
        start = (np.where(ok[pos], d[pos], _d0_fallback(d, pos)), np.where(ok[pos, None], c[pos], 0.0))
        dg, _, _, g_ok, _ = _solve(fitg, order, start=start)
        out[g, pos] = np.where(g_ok, dg, np.nan)
    return out


def _d0_fallback(d, pos):
    """A start for the fits where the full record's fit failed: the median of its estimates."""
    good = d[np.isfinite(d)]
    return np.full(len(pos), float(np.median(good)) if good.size else 1.0)


def _judd_problems(cum, radii, cands, min_pairs, min_bins, L_min=0):
    """Pack the binned counts below each candidate cut-off into padded arrays: bins
    [r_b, r_{b+1}) from r_L up to r0 and one tail bin [0, r_L), r_L the lowest populated
    edge or the censoring edge `L_min`, whichever is larger."""
    nz = np.flatnonzero(cum > 0)
    if not nz.size:
        return None
    L = max(int(nz[0]), int(L_min))  # tail bin: [0, r_L)
    Bs = []
    for B in cands:
        if B <= L:
            continue
        cnt = np.diff(cum[L:B + 1])
        if cum[B] < min_pairs or np.count_nonzero(cnt) < min_bins:
            continue
        Bs.append(B)
    if not Bs:
        return None
    Bs = np.asarray(Bs)
    K = int(Bs.max() - L)
    P = Bs.size
    X = np.ones((P, K + 1))
    n = np.zeros((P, K))
    act = np.zeros((P, K), dtype=bool)
    nt = np.empty(P)
    for p, B in enumerate(Bs):
        kk = B - L
        X[p, :kk + 1] = radii[L:B + 1] / radii[B]
        n[p, :kk] = np.diff(cum[L:B + 1])
        act[p, :kk] = True
        nt[p] = cum[L]
    return Bs, _JuddFit(X, n, nt, act)


def _solve(fit, order, start=None):
    """Fit every problem of `fit`: the maximum of the likelihood reached by Newton ascent
    from the binned pure power law (t = 0, started at the Takens–Theiler value from the mean
    log distance) and then in (d, c) from c = 0 — the maximum on the branch connected to the
    power law — or from `start` = (d, c) (the full record's solution, for the segment and
    jackknife fits). :func:`_other_maxima` looks for higher maxima elsewhere."""
    P = fit.n.shape[0]
    if start is not None:
        d, c = start
        return _newton(fit, np.array(d, dtype=float), np.array(c, dtype=float), order)
    X, n, nt = fit.X, fit.n, fit.nt
    mid = np.sqrt(X[:, 1:] * X[:, :-1])
    tot = n.sum(axis=1) + nt
    with np.errstate(divide="ignore", invalid="ignore"):
        mlog = (np.sum(n * np.log(mid), axis=1) + nt * np.log(X[:, 0])) / tot
        d0 = np.clip(-1.0 / mlog, 0.05, 50.0)
    d0 = np.where(np.isfinite(d0), d0, 1.0)
    d, c, ll, conv, A = _newton(fit, d0, np.zeros((P, 0)), 0, max_iter=60)
    if order:
        d, c, ll, conv, A = _newton(fit, d, np.zeros((P, order)), order)
    return d, c, ll, conv, A


#: step of the grid of d on which the profile likelihood is scanned for other maxima
_D_GRID_STEP = 0.25
#: Newton in (d, c) starts from this many of the highest local maxima of the profile
_N_STARTS = 3


def _other_maxima(fit, order, d_max):
    """The highest maximum of the likelihood found by scanning the profile likelihood
    max_c ℓ(d, c) (concave in c) on a grid of d (step `_D_GRID_STEP` up to `d_max`) and
    climbing in (d, c) from its `_N_STARTS` highest local maxima. **Returns** (d, c, ll)."""
    P = fit.n.shape[0]
    grid = np.arange(_D_GRID_STEP, float(d_max) + 1e-9, _D_GRID_STEP)
    prof = np.full((grid.size, P), -np.inf)
    cs_ = np.zeros((grid.size, P, order))
    c = np.zeros((P, order))
    for q, dg in enumerate(grid):
        dv = np.full(P, dg)
        if order:
            bad = ~np.isfinite(_objective(fit, dv, c, order))
            c = np.where(bad[:, None], 0.0, c)  # c = 0 is always feasible (a pure power law)
            _, c, ll, _, _ = _newton(fit, dv, c, order, max_iter=15, tol=1e-8, fix_d=True)
        else:
            ll = _objective(fit, dv, c, 0)
        prof[q], cs_[q] = ll, c
    padded = np.concatenate([np.full((1, P), -np.inf), prof, np.full((1, P), -np.inf)])
    is_max = (prof >= padded[:-2]) & (prof >= padded[2:]) & np.isfinite(prof)
    score = np.where(is_max, prof, -np.inf)
    order_idx = np.argsort(-score, axis=0)
    best_d, best_c, best_ll = np.full(P, np.nan), np.zeros((P, order)), np.full(P, -np.inf)
    for rank in range(min(_N_STARTS, grid.size)):
        q = order_idx[rank]
        usable = np.isfinite(score[q, np.arange(P)])
        if not np.any(usable):
            break
        d, c, ll, _, _ = _newton(fit, grid[q], cs_[q, np.arange(P)], order)
        take = usable & (ll > best_ll) & np.isfinite(d)
        best_d, best_ll = np.where(take, d, best_d), np.where(take, ll, best_ll)
        best_c = np.where(take[:, None], c, best_c)
    return best_d, best_c, best_ll
