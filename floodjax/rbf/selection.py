"""Choosing the network by its free run: the invariant-measure mismatch between a network's
free run and the data, and the options of that choice in :func:`floodjax.rbf.fit_rbf`.

**Why.** A network fitted to one-step predictions can reproduce every one-step transition
of the record to 0.1 % and still, run freely, settle on an attractor that is not the
data's (a periodic orbit or a torus instead of the chaotic attractor): the one-step error
does not see the difference, the free run does. The selection (opt-in,
``FitOptions(selection=FreeRunSelection())``) chooses, among networks that predict one
step ahead almost equally well, the one whose free run reproduces the distribution of the
data's delay vectors. On the synthetic tank record (floodjax.rbf.ship_record, 16 fits)
it did not beat choosing λ by validation alone (11 against 12 of 16 refined fits with
λ1 ≥ 0.1 1/s; 7 of 8 closed forms): the distribution of delay vectors over 11000
iterations does not always tell a long chaotic transient or an intermittent orbit from
the attractor. It is kept as an option and a diagnostic (docs/rbf.md, "Robustness of the
free run").

**The mismatch** (:func:`attractor_mismatch`): a trimmed *sliced Wasserstein-1 distance*
(Rabin, Peyré, Delon & Bernot 2012; Bonneel, Rabin, Peyré & Pfister 2015) between the
delay vectors (n, τ of the network) of the free run and of the data, in standardised
units (the training series' mean and standard deviation): both point sets are projected
on P directions — the n coordinate axes and `n_directions` random unit vectors drawn
from a fixed seed — and for each projection the 1 %, 2 %, …, 99 % quantiles are compared;
the mismatch is the mean absolute difference of the quantiles over levels and
directions. 0 for the same distribution; on the tank record the chosen networks measured
0.014–0.036 and refinement checkpoints on a periodic orbit up to 0.24.
Quantiles from 1 % to 99 % (not 0–100 %) keep one excursion from dominating.

**Bounded.** A free run counts as bounded when every value of it (transient included)
is finite and inside the data's range widened by `range_margin` times its span on each
side; an unbounded candidate is never chosen.

References: J. Rabin, G. Peyré, J. Delon & M. Bernot (2012), *Scale Space and Variational
Methods in Computer Vision*, LNCS 6667, 435–446; N. Bonneel, J. Rabin, G. Peyré &
H. Pfister (2015), *J. Math. Imaging Vis.* 51, 22–45. Choosing a model of a chaotic
record by the fidelity of its free run rather than by its one-step error: K. Judd &
A. Mees (1995), *Physica D* 82, 426–444; L. A. Smith (1992), *Physica D* 58, 50–76.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Optional

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike, Float

from ..timeseries import delay_embed

__all__ = ["FreeRunSelection", "SelectionReport", "attractor_mismatch"]

#: the quantile levels compared (1 % … 99 %)
LEVELS = np.linspace(0.01, 0.99, 99)


def _check_int(name, v, low):
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {v!r}")


def _check_float(name, v, low, *, strict):
    ok = isinstance(v, (int, float, np.floating)) and not isinstance(v, bool) and math.isfinite(v)
    ok = ok and (v > low if strict else v >= low)
    if not ok:
        raise ValueError(f"{name} must be a finite number {'>' if strict else '>='} {low}, got {v!r}")


class FreeRunSelection(eqx.Module):
    """How :func:`~floodjax.rbf.fit_rbf` chooses the network it uses by its free run
    (immutable; checked on construction). See the module docstring.

    The candidates are the closed forms over the grid of smoothing parameters and widths
    whose one-step validation error is within `tolerance` times the best, and the
    parameters of the optax refinement at its checkpoints (early stopping on the free-run
    criterion); each is run freely from the last training state and the bounded one with
    the smallest :func:`attractor_mismatch` against the data the fit saw is used.

    **Fields**

    - `n_steps`: free-run iterations per candidate (default 11000: the default
      spectrum's 1000 transient + 10000 averaged iterations of
      :func:`~floodjax.rbf.model_spectrum`, so the orbit the spectrum follows has been
      checked for boundedness).
    - `n_transient`: iterations left out of the mismatch (default 1000).
    - `tolerance`: candidates' one-step validation RRMSE at most this times the best
      (default 2: prediction one step ahead stays within a factor 2 of the best).
    - `range_margin`: bounded = inside the data's range widened by this fraction of its
      span on each side (default 0.5).
    - `n_directions`: random projection directions besides the n axes (default 16).
    - `max_candidates`: closed forms (the best by validation) and refinement checkpoints
      evaluated, each (default 16; a fixed batch, so one compilation).
    - `seed`: seed of the projection directions.
    """

    n_steps: int = 11_000
    n_transient: int = 1_000
    tolerance: float = 2.0
    range_margin: float = 0.5
    n_directions: int = 16
    max_candidates: int = 16
    seed: int = 0

    def __check_init__(self):
        _check_int("n_steps", self.n_steps, 2)
        _check_int("n_transient", self.n_transient, 0)
        if self.n_transient >= self.n_steps:
            raise ValueError(f"n_transient ({self.n_transient}) must be smaller than n_steps ({self.n_steps})")
        _check_float("tolerance", self.tolerance, 1.0, strict=False)
        _check_float("range_margin", self.range_margin, 0.0, strict=False)
        _check_int("n_directions", self.n_directions, 0)
        _check_int("max_candidates", self.max_candidates, 1)
        _check_int("seed", self.seed, 0)


def directions(dim: int, n_random: int, seed: int) -> np.ndarray:
    """The projection directions (dim + n_random, dim): the axes, then seeded random unit
    vectors."""
    rng = np.random.default_rng(seed)
    R = rng.standard_normal((n_random, dim))
    R /= np.linalg.norm(R, axis=1, keepdims=True)
    return np.concatenate([np.eye(dim), R])


def _delay_vectors(z, dim: int, step: int):
    """Delay vectors (N − (dim − 1)·step, dim) of a 1-d array (traceable)."""
    m = z.shape[0] - (dim - 1) * step
    return jnp.stack([z[i * step: i * step + m] for i in range(dim)], axis=1)


def _quantiles(E, D):
    """(Q, P) quantiles at :data:`LEVELS` of the projections of the points E (N, n)."""
    return jnp.quantile(E @ D.T, jnp.asarray(LEVELS), axis=0)


_quantiles_jit = jax.jit(_quantiles)


@eqx.filter_jit
def score_free_runs(T, nets, s0, n_steps: int, n_transient: int, ref_q, D, lo, hi):
    """Free runs of a batch of networks (stacked leaves) from the state `s0`: ``(mismatch,
    bounded)`` (B,), with mismatch = inf for an unbounded run (see the module docstring;
    `lo`, `hi` the bounds in standardised units)."""

    def one(net):
        def step(s, _):
            nxt, _ = T(s, net)
            return nxt, nxt[-1]

        _, v = jax.lax.scan(step, s0, None, length=n_steps)
        z = (v - net.offset) / net.scale
        bounded = jnp.all(jnp.isfinite(z) & (z >= lo) & (z <= hi))
        zt = jnp.where(bounded, z[n_transient:], 0.0)
        q = _quantiles(_delay_vectors(zt, T.dim, T.stride), D)
        mis = jnp.mean(jnp.abs(q - ref_q))
        return jnp.where(bounded, mis, jnp.inf), bounded

    return jax.vmap(one)(nets)


def reference_quantiles(z_data, dim: int, lag: int, D) -> np.ndarray:
    """The data's projection quantiles (Q, P) for standardised samples `z_data`."""
    E = np.asarray(delay_embed(np.asarray(z_data, dtype=np.float64), dim, lag))
    return np.asarray(_quantiles_jit(jnp.asarray(E), jnp.asarray(D)))


def attractor_mismatch(
    values: Float[ArrayLike, " N"],
    data: Float[ArrayLike, " M"],
    *,
    dim: int,
    lag: int,
    n_directions: int = 16,
    seed: int = 0,
    offset: Optional[float] = None,
    scale: Optional[float] = None,
) -> float:
    """The trimmed sliced Wasserstein-1 distance between the delay vectors (dim, lag
    samples) of two series, e.g. a free run and the record (see the module docstring).

    **Arguments**: `values` and `data` (1-d, same units and sampling); `dim`, `lag`;
    `n_directions` random directions besides the axes and their `seed`; `offset`,
    `scale`: the standardisation (default the mean and standard deviation of `data`).

    **Returns** the mismatch in units of `scale` (0 for equal distributions).

    **Raises** ``ValueError`` for non-finite or too short series.
    """
    a = np.asarray(values, dtype=np.float64)
    b = np.asarray(data, dtype=np.float64)
    _check_int("dim", dim, 1)
    _check_int("lag", lag, 1)
    span = (dim - 1) * lag
    for name, s in (("values", a), ("data", b)):
        if s.ndim != 1 or s.size <= span + 1:
            raise ValueError(f"{name} must be a 1-d series longer than (dim − 1)·lag + 1 = {span + 1} samples")
        if not np.all(np.isfinite(s)):
            raise ValueError(f"{name} must be finite")
    mu = float(np.mean(b)) if offset is None else float(offset)
    sd = float(np.std(b)) if scale is None else float(scale)
    if not sd > 0:
        raise ValueError("scale must be positive (is data constant?)")
    D = directions(dim, n_directions, seed)
    qa = reference_quantiles((a - mu) / sd, dim, lag, D)
    qb = reference_quantiles((b - mu) / sd, dim, lag, D)
    return float(np.mean(np.abs(qa - qb)))


@dataclasses.dataclass(frozen=True, eq=False)
class SelectionReport:
    """The candidates of the free-run selection and the one chosen (:attr:`RBFFit.selection`).

    **Fields** (arrays of length K, one entry per candidate evaluated)

    - `stage` (K,) :class:`~floodjax.rbf.FitStage`; `step` (K,): refinement step of the
      parameters (0 for a closed form); `smoothing` (K,) λ; `width` (K,) mean B
      (standardised); `validation_rrmse` (K,) one-step error on the validation block;
      `mismatch` (K,) the free run's :func:`attractor_mismatch` against the data (inf
      when unbounded); `bounded` (K,).
    - `chosen`: index of the candidate used; `closed_form_chosen`: index of the closed
      form the refinement started from.
    - `data_samples` (first, stop): the samples the mismatch compares with (the fit's
      training and validation window); `options`: the :class:`FreeRunSelection`.
    - `note`: why no candidate qualified, or ``""``.
    """

    stage: tuple
    step: np.ndarray
    smoothing: np.ndarray
    width: np.ndarray
    validation_rrmse: np.ndarray
    mismatch: np.ndarray
    bounded: np.ndarray
    chosen: int
    closed_form_chosen: int
    data_samples: tuple
    options: FreeRunSelection
    note: str = ""

    @property
    def n_candidates(self) -> int:
        return int(self.mismatch.size)

    @property
    def ok(self) -> bool:
        """True when the chosen candidate's free run is bounded."""
        return bool(self.bounded[self.chosen])

    @property
    def chosen_mismatch(self) -> float:
        return float(self.mismatch[self.chosen])

    def summary(self) -> dict:
        i = self.chosen
        return {
            "criterion": "smallest free-run attractor mismatch (sliced Wasserstein-1, standardised units) among "
                         "bounded candidates with one-step validation RRMSE <= tolerance x best",
            "candidates": self.n_candidates,
            "bounded": int(np.sum(self.bounded)),
            "chosen": {"stage": self.stage[i].value, "step": int(self.step[i]), "smoothing": float(self.smoothing[i]),
                       "width": float(self.width[i]), "validation_rrmse": float(self.validation_rrmse[i]),
                       "mismatch": float(self.mismatch[i])},
            "mismatch_range": [float(np.min(self.mismatch)), float(np.max(self.mismatch[np.isfinite(self.mismatch)]))
                               if np.any(np.isfinite(self.mismatch)) else None],
            "data_samples": list(self.data_samples),
            "n_steps": self.options.n_steps,
            "tolerance": self.options.tolerance,
            "note": self.note,
        }
