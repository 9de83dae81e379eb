"""Fitting the Gaussian RBF network to a scalar series: the smoothing radial-basis
interpolation (closed form), width and smoothing by validation, optax refinement, and the
choice of the network by its free run.

**The smoothing RBI.** The paper fits its network by the smoothing radial-basis
interpolation of Suzuki, Judd, Aihara & Kotani (1993), "available for noisy data by
adjusting a trade-off parameter between fitting accuracy and smoothness" (Murashige,
Yamada & Aihara 2000, §2a). That publication (a Japanese conference paper) could not be
obtained for floodjax; the method is implemented as the regularisation network it
describes (Tikhonov regularisation of radial-basis interpolation: Poggio & Girosi 1990;
Wahba 1990), the form in which Judd and co-workers use it. With targets t_i, design
matrix Φ_ij = g(‖z_i − c_j‖) and the affine part P_i = (z_iᵀ, 1), the weights w and the
affine coefficients a minimise

    E(w, a) = Σ_i (t_i − Φ_i w − P_i a)²  +  λ · wᵀ G w,      G_jk = g(‖c_j − c_k‖),

in the standardised units of the network (:mod:`floodjax.rbf.network`). The first term
is the fitting accuracy (the sum of squared one-step errors), the second the smoothness:
wᵀGw is the squared norm of the Gaussian part in the kernel's native (reproducing-kernel
Hilbert) space, which grows as the fitted surface wiggles. The **trade-off parameter λ
multiplies the smoothness norm against the sum (not the mean) of the squared one-step
errors of the standardised series**: λ = 0 is plain least squares; λ → ∞ leaves the
affine fit. Both terms scale with the square of the units, so λ is the same number for a
record in degrees or in radians. With every training point a centre this is exactly
scipy's ``RBFInterpolator(kernel="gaussian", smoothing=λ, degree=1)`` (tested), so λ
means what scipy's `smoothing` means. The paper's value is λ = 0.01 (in its own,
unpublished normalisation).

For fixed centres, width and λ, E is quadratic: the normal equations

    [ΦᵀΦ + λG   ΦᵀP] [w]   [Φᵀt]
    [PᵀΦ        PᵀP] [a] = [Pᵀt]

are solved by a Cholesky factorisation (float64, with a relative diagonal jitter of
1e-12 so that λ = 0 stays solvable; :func:`floodjax.rbf.linalg.spd_solve`, which on the
CPU does not use BLAS threads).

**Centres** (:class:`CentreRule`): k-means (k-means++ seeding, Arthur & Vassilvitskii
2007, then 20 Lloyd iterations of ``scipy.cluster.vq.kmeans2``; Moody & Darken 1989),
spreading the centres over the reconstructed attractor with the density of the data (the
default); or a random subset of the training vectors (Casdagli 1989; Smith 1992).

**Width B and smoothing λ.** The heuristic is Moody & Darken's p-nearest-neighbour rule
with p = 2: σ_j the root-mean-square distance from centre j to its two nearest centres,
σ their mean, B_h = 1/(2σ²). The closed form is then solved on the grid B = f·B_h, f in
`width_factors` (2^−8 … 2^2 by default), times λ in `smoothing` (by default
10^−6 … 10^−2, the paper's 0.01 included; one value: λ fixed), and its one-step error on
the held-out validation block is measured for every pair.

**Why λ is on a grid (the free-run robustness of the first pass).** With the paper's
λ = 0.01 fixed (in floodjax's normalisation: the sum of squared errors of the
standardised series) the closed form over-smooths the synthetic tank record: its
validation error is 1.4e-3 where λ ≤ 1e-4 gives 0.9e-3, and its free run falls onto a
periodic orbit or torus (λ1 ≈ 0) in 6 of 8 fits; the refinement partly compensated by
narrowing the Gaussians (B × 1.6–3.4) but left half the free runs non-chaotic (8 of 16
fits with λ1 ≥ 0.1 1/s, against 0.19 1/s for the tangent flow). With λ chosen by
validation 12 of 16 refined fits are chaotic (docs/rbf.md, "Robustness of the free run").

**Which network is used.** By default (``selection=None``) the pair (B, λ) with the
smallest validation error is refined and the network used is whichever of the closed form
and the refined fit has the smaller validation error. With a
:class:`~floodjax.rbf.FreeRunSelection` (opt-in): among the grid's closed forms whose
validation error is within a factor `tolerance` (2) of the best, the one whose free run
from the last training state is bounded and reproduces the distribution of the data's
delay vectors best (the smallest :func:`~floodjax.rbf.attractor_mismatch`) is refined;
the refinement's checkpoints are run freely the same way, and the network used is the
closed form or the checkpoint with the smallest mismatch (early stopping on a free-run
statistic). Measured on the tank record it did not raise the chaotic fraction beyond what
the λ grid gives (11 of 16 refined fits; 7 of 8 closed forms), at 2–3 times the cost.

**Refinement** (:class:`RefineOptions`). Starting from the closed form, optax's Adam
refines the centres, the width(s) (log B, so B stays positive; optionally one per
centre) and the weights together on the same objective E / N (one-step loss plus the
smoothing penalty). By default (:class:`RefineMethod` ``VARIABLE_PROJECTION``) Adam
moves the centres and widths while the weights and the affine term sit at their exact
optimum for the current centres and widths — the closed form (variable projection for
separable least squares: Golub & Pereyra 1973, 2003) — so every step is a step of the
joint problem in all parameters. Plain Adam on all of them (``JOINT``) is available but
is poorly conditioned here: the least-squares weights of overlapping Gaussians are large
and cancel, and a step that moves a centre by Adam's step size spoils the cancellation
(measured on the Hénon series: no validation improvement at all, where variable
projection halves the error). The one-step error on the validation block is checked
every `check_every` steps and training stops when it has not improved for `patience`
steps; the best parameters by validation are the refined fit. Both fits are reported.

**Data layout.** Delay vectors come from :func:`floodjax.timeseries.delay_embed`; row i,
(x_i, x_{i+τ}, …, x_{i+(n−1)τ}), has the target x_{i+(n−1)τ+h}. Training rows are
``start … start + (n_train − 1)·stride``, every `stride`-th, the validation rows the
`n_validation` rows after them (every `stride`-th; a contiguous block later in time: its
targets were never seen). The *last training state* ends at the last training target,
sample ``start + (n_train − 1)·stride + (n − 1)τ + h``.

References: T. Poggio & F. Girosi (1990), *Proc. IEEE* 78, 1481–1497; G. Wahba (1990),
*Spline Models for Observational Data*, SIAM; J. Moody & C. J. Darken (1989), *Neural
Computation* 1, 281–294; G. H. Golub & V. Pereyra (1973), *SIAM J. Numer. Anal.* 10,
413–432, and (2003), *Inverse Problems* 19, R1–R26; M. Casdagli (1989), *Physica D* 35,
335–356; L. A. Smith (1992), *Physica D* 58, 50–76; H. Suzuki, K. Judd, K. Aihara &
H. Kotani (1993), the smoothing RBI (cited by the paper); D. Arthur & S. Vassilvitskii
(2007), k-means++, *Proc. 18th ACM-SIAM SODA*, 1027–1035; D. P. Kingma & J. Ba (2015),
Adam, ICLR; K. Judd & A. Mees (1995), *Physica D* 82, 426–444.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import warnings
from typing import Optional, Union

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax
from jaxtyping import ArrayLike, Float

from ..models.base import as_real_array
from ..status import Status, status_name
from ..timeseries import delay_embed
from ..timeseries.records import Series
from .linalg import spd_solve
from .network import DelayMap, RBFNetwork, gaussian_design, smoothness_gram
from .selection import FreeRunSelection, SelectionReport, directions, reference_quantiles, score_free_runs

__all__ = [
    "CentreRule",
    "DEFAULT_SMOOTHING",
    "FitOptions",
    "FitReport",
    "FitStage",
    "RBFFit",
    "RefineMethod",
    "RefineOptions",
    "fit_rbf",
    "select_centres",
    "solve_weights",
    "width_heuristic",
]

DEFAULT_WIDTH_FACTORS = tuple(float(2.0**k) for k in range(-8, 3))
#: the default grid of the trade-off parameter λ (the paper's 0.01 is its largest value)
DEFAULT_SMOOTHING = (1e-6, 1e-5, 1e-4, 1e-3, 1e-2)


class CentreRule(enum.Enum):
    """How the centres are chosen from the training delay vectors."""

    #: k-means++ seeding and Lloyd iterations (scipy.cluster.vq.kmeans2; Moody & Darken 1989;
    #: Arthur & Vassilvitskii 2007)
    KMEANS = "kmeans"
    #: a random subset of the training vectors (Casdagli 1989; Smith 1992)
    SUBSAMPLE = "subsample"


class RefineMethod(enum.Enum):
    """How the optax refinement treats the linear weights."""

    #: Adam on the centres and widths; the weights and the affine term at their exact
    #: optimum for the current centres and widths (the closed form, differentiated
    #: through: variable projection, Golub & Pereyra 1973)
    VARIABLE_PROJECTION = "variable_projection"
    #: Adam on centres, widths, weights and the affine term alike
    JOINT = "joint"


class FitStage(enum.Enum):
    """Which fit a :class:`FitReport` describes."""

    CLOSED_FORM = "closed_form"
    REFINED = "refined"


def _pos_int(name, v, low=1):
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {v!r}")


def _is_number(v) -> bool:
    return isinstance(v, (int, float, np.floating, np.integer)) and not isinstance(v, bool)


def _pos_float(name, v, *, allow_zero=False):
    ok = _is_number(v) and math.isfinite(v)
    ok = ok and (v >= 0 if allow_zero else v > 0)
    if not ok:
        raise ValueError(f"{name} must be a {'non-negative' if allow_zero else 'positive'} finite number, got {v!r}")


def _as_grid(v):
    """A number becomes a one-point grid; a list or array a tuple (checked in __check_init__)."""
    if _is_number(v):
        return (float(v),)
    if isinstance(v, (list, tuple, np.ndarray)):
        return tuple(float(a) if _is_number(a) else a for a in v)
    return v


class RefineOptions(eqx.Module):
    """Settings of the optax refinement (immutable; checked on construction).

    **Fields**

    - `method`: a :class:`RefineMethod` (default variable projection: Adam moves the
      centres and widths, the weights follow exactly; JOINT: Adam moves all of them).
    - `learning_rate`: Adam's step size, in standardised units (default 1e-2).
    - `max_steps`: most optimisation steps (full batch; default 300: on the synthetic
      tank record the validation error has then come down by 20–30 % and changes by
      < 1 % per 50 steps).
    - `patience`: stop when the validation error has not improved for this many steps
      (default 100).
    - `check_every`: steps between two validation checks (default 10); the checks are
      also the checkpoints the free-run selection evaluates.
    - `train_centres`, `train_widths`: move the centres / the width(s) too (default
      both); the weights and the affine term are always trained.
    - `per_centre_widths`: give every centre its own B_j (default one shared B, as in
      the paper).
    """

    method: RefineMethod = RefineMethod.VARIABLE_PROJECTION
    learning_rate: float = 1e-2
    max_steps: int = 300
    patience: int = 100
    check_every: int = 10
    train_centres: bool = True
    train_widths: bool = True
    per_centre_widths: bool = False

    def __check_init__(self):
        if not isinstance(self.method, RefineMethod):
            raise TypeError(f"method must be a RefineMethod, got {self.method!r}")
        _pos_float("learning_rate", self.learning_rate)
        _pos_int("max_steps", self.max_steps)
        _pos_int("patience", self.patience)
        _pos_int("check_every", self.check_every)
        for name in ("train_centres", "train_widths", "per_centre_widths"):
            if not isinstance(getattr(self, name), bool):
                raise TypeError(f"{name} must be True or False, got {getattr(self, name)!r}")


class FitOptions(eqx.Module):
    """Settings of :func:`fit_rbf` (immutable; checked on construction). The sizes are the
    paper's (§2b, Fig. 5): 200 bases, 1000 training points; :meth:`paper` gives the
    paper's method exactly (λ = 0.01, closed form only, chosen by validation).

    **Fields**

    - `n_centres`: number of Gaussian bases M (default 200).
    - `n_train`: training delay vectors (default 1000).
    - `n_validation`: held-out delay vectors after the training block (default
      max(50, n_train // 4)).
    - `smoothing`: the trade-off parameter λ ≥ 0 (see the module docstring): one number,
      or a grid of values tried with the widths (default :data:`DEFAULT_SMOOTHING`,
      10^−6 … 10^−2).
    - `horizon`: samples predicted ahead, h (default 1: one sample per iteration, the
      map on the delay history; h = lag: the map on delay vectors). Must divide the lag.
    - `centre_rule`: a :class:`CentreRule` (default k-means).
    - `width`: a fixed B (standardised units) instead of the heuristic grid.
    - `width_factors`: the grid of factors f of the heuristic B_h.
    - `start`: first sample of the training window.
    - `stride`: rows between two training (and validation) delay vectors (default 1:
      consecutive); a stride s spreads the same number of points over s times as much of
      the record.
    - `seed`: seed of the centre selection.
    - `refine`: :class:`RefineOptions`, or ``None`` for the closed form only.
    - `selection`: ``None`` (the default: the network used is chosen by its one-step
      validation error), or a :class:`~floodjax.rbf.FreeRunSelection` (by its free run
      among the near-best by validation; see the module docstring).
    """

    n_centres: int = 200
    n_train: int = 1000
    n_validation: Optional[int] = None
    smoothing: tuple = eqx.field(default=DEFAULT_SMOOTHING, converter=_as_grid)
    horizon: int = 1
    centre_rule: CentreRule = CentreRule.KMEANS
    width: Optional[float] = None
    width_factors: tuple = eqx.field(default=DEFAULT_WIDTH_FACTORS, converter=_as_grid)
    start: int = 0
    stride: int = 1
    seed: int = 0
    refine: Optional[RefineOptions] = RefineOptions()
    selection: Optional[FreeRunSelection] = None

    def __check_init__(self):
        _pos_int("n_centres", self.n_centres)
        _pos_int("n_train", self.n_train, 2)
        if self.n_validation is not None:
            _pos_int("n_validation", self.n_validation)
        if not (isinstance(self.smoothing, tuple) and self.smoothing):
            raise ValueError(f"smoothing must be a non-negative number or a non-empty sequence of them, "
                             f"got {self.smoothing!r}")
        for v in self.smoothing:
            _pos_float("smoothing", v, allow_zero=True)
        _pos_int("horizon", self.horizon)
        if not isinstance(self.centre_rule, CentreRule):
            raise TypeError(f"centre_rule must be a CentreRule, got {self.centre_rule!r}")
        if self.width is not None:
            _pos_float("width", self.width)
        if not (isinstance(self.width_factors, tuple) and self.width_factors):
            raise ValueError(f"width_factors must be a non-empty tuple of positive numbers, got {self.width_factors!r}")
        for f in self.width_factors:
            _pos_float("width_factors entries", f)
        _pos_int("start", self.start, 0)
        _pos_int("stride", self.stride, 1)
        _pos_int("seed", self.seed, 0)
        if self.n_centres > self.n_train:
            raise ValueError(f"n_centres ({self.n_centres}) must not exceed n_train ({self.n_train})")
        if self.refine is not None and not isinstance(self.refine, RefineOptions):
            raise TypeError(f"refine must be RefineOptions or None, got {type(self.refine).__name__}")
        if self.selection is not None and not isinstance(self.selection, FreeRunSelection):
            raise TypeError(f"selection must be FreeRunSelection or None, got {type(self.selection).__name__}")

    @classmethod
    def paper(cls, **changes) -> "FitOptions":
        """The paper's method (§2b, Fig. 5): 200 bases, 1000 consecutive training vectors,
        the smoothing RBI with λ = 0.01 alone (no refinement, no free-run selection; B by
        one-step validation, the width being unpublished); `changes` override fields."""
        base = dict(n_centres=200, n_train=1000, smoothing=0.01, stride=1, refine=None, selection=None)
        base.update(changes)
        return cls(**base)

    @property
    def validation_size(self) -> int:
        return self.n_validation if self.n_validation is not None else max(50, self.n_train // 4)

    def replace(self, **changes) -> "FitOptions":
        return dataclasses.replace(self, **changes)


@dataclasses.dataclass(frozen=True, eq=False)
class FitReport:
    """One fit of the network (closed form or refined).

    **Fields**: `network`; `stage` (:class:`FitStage`); `train_rrmse`,
    `validation_rrmse`: root-mean-square one-step error divided by the standard deviation
    of the training series (training / held-out block); `objective`: E = Σ r² + λ wᵀGw
    on the training block (standardised units); `smoothness`: wᵀGw; `width`: B
    (standardised; the mean B for per-centre widths); `smoothing`: λ; `step`: the
    refinement step of these parameters (0 for the closed form); `mismatch`: the free
    run's :func:`~floodjax.rbf.attractor_mismatch` against the data (``None`` when the
    free-run selection did not evaluate it; inf for an unbounded free run).
    """

    network: RBFNetwork
    stage: FitStage
    train_rrmse: float
    validation_rrmse: float
    objective: float
    smoothness: float
    width: float
    smoothing: float = 0.0
    step: int = 0
    mismatch: Optional[float] = None

    def to_dict(self) -> dict:
        return {
            "stage": self.stage.value,
            "step": self.step,
            "train_rrmse": self.train_rrmse,
            "validation_rrmse": self.validation_rrmse,
            "objective": self.objective,
            "smoothness": self.smoothness,
            "smoothing": self.smoothing,
            "width": self.width,
            "width_in_units": self.width / float(self.network.scale) ** 2,
            "free_run_mismatch": self.mismatch,
        }


@dataclasses.dataclass(frozen=True, eq=False)
class RBFFit:
    """The result of :func:`fit_rbf`.

    **Fields**

    - `closed_form`: the :class:`FitReport` of the closed form refined (the one chosen on
      the grid: by the free-run selection, or by validation without one).
    - `refined`: the refinement's best parameters by validation (``None`` without
      refinement).
    - `used`: the fit used afterwards (:attr:`network`): the closed form or refinement
      checkpoint with the smallest free-run mismatch (free-run selection), or whichever
      of `closed_form` and `refined` has the smaller validation error.
    - `width_heuristic`: B_h (standardised); `width_factors`, `smoothing_grid`: the grid;
      `grid_validation` (n_smoothing, n_widths): its one-step validation errors.
    - `refine_steps`: optimisation steps taken; `refine_stopped_early`: the patience ran
      out before `max_steps`; `refine_history`: (K, 3) rows (step, training loss E/N,
      validation RRMSE) at the checks.
    - `train_rows`, `validation_rows`: (first, stop) delay-vector rows used.
    - `last_state`: the last training state (the free run of Fig. 5 starts here);
      `last_sample`: the index of its newest sample; `first_unseen`: the first sample no
      fit has seen (test data start here).
    - `selection`: the :class:`~floodjax.rbf.SelectionReport` (``None`` without a
      free-run selection).
    - `status`: a :class:`~floodjax.status.Status` (``NONFINITE`` if the linear algebra
      failed).
    - `options`: the :class:`FitOptions` used.
    """

    closed_form: FitReport
    refined: Optional[FitReport]
    used: FitReport
    width_heuristic: float
    width_factors: tuple
    smoothing_grid: tuple
    grid_validation: np.ndarray
    refine_steps: int
    refine_stopped_early: bool
    refine_history: np.ndarray
    train_rows: tuple
    validation_rows: tuple
    last_state: np.ndarray
    last_sample: int
    first_unseen: int
    status: int
    options: FitOptions
    selection: Optional[SelectionReport] = None

    @property
    def network(self) -> RBFNetwork:
        """The network used afterwards (`used.network`)."""
        return self.used.network

    @property
    def map(self) -> DelayMap:
        return self.network.map

    @property
    def width_validation(self) -> tuple:
        """Deprecated (use `grid_validation`): the validation errors over the widths at the
        λ of the closed form used."""
        warnings.warn("RBFFit.width_validation is deprecated: use grid_validation (n_smoothing, n_widths) with "
                      "smoothing_grid and width_factors", DeprecationWarning, stacklevel=2)
        il = int(np.argmin(np.abs(np.asarray(self.smoothing_grid) - self.closed_form.smoothing)))
        return tuple(float(e) for e in np.asarray(self.grid_validation)[il])

    @property
    def ok(self) -> bool:
        return int(self.status) == Status.SUCCESS

    def to_dict(self) -> dict:
        net = self.network
        return {
            "status": status_name(self.status),
            "settings": net.settings(),
            "smoothing": self.used.smoothing,
            "n_train": self.options.n_train,
            "n_validation": self.options.validation_size,
            "stride": self.options.stride,
            "centre_rule": self.options.centre_rule.value,
            "width_heuristic": self.width_heuristic,
            "grid": {"smoothing": list(self.smoothing_grid), "width_factors": list(self.width_factors),
                     "validation_rrmse": np.asarray(self.grid_validation).tolist()},
            "closed_form": self.closed_form.to_dict(),
            "refined": None if self.refined is None else self.refined.to_dict(),
            "used": self.used.stage.value,
            "used_fit": self.used.to_dict(),
            "selection": None if self.selection is None else self.selection.summary(),
            "refine_steps": self.refine_steps,
            "refine_stopped_early": self.refine_stopped_early,
            "train_rows": list(self.train_rows),
            "validation_rows": list(self.validation_rows),
            "last_sample": self.last_sample,
            "first_unseen": self.first_unseen,
        }


# ============================================================================ pieces
def select_centres(Z: Float[ArrayLike, "N n"], n_centres: int, rule: CentreRule = CentreRule.KMEANS, *,
                   seed: int = 0) -> Float[np.ndarray, "M n"]:
    """M centres from the (standardised) training vectors Z (N, n) by `rule`
    (see :class:`CentreRule`); deterministic for a given `seed`."""
    Z = np.asarray(Z, dtype=np.float64)
    _pos_int("n_centres", n_centres)
    if n_centres > Z.shape[0]:
        raise ValueError(f"n_centres ({n_centres}) exceeds the number of training vectors ({Z.shape[0]})")
    rng = np.random.default_rng(seed)
    if rule is CentreRule.SUBSAMPLE:
        return Z[np.sort(rng.choice(Z.shape[0], size=n_centres, replace=False))].copy()
    if rule is CentreRule.KMEANS:
        from scipy.cluster.vq import kmeans2

        C0 = _kmeans_plus_plus(Z, n_centres, rng)
        with warnings.catch_warnings():
            # an empty cluster keeps its previous centroid: still a valid centre
            warnings.simplefilter("ignore")
            C, _ = kmeans2(Z, C0, iter=20, minit="matrix")
        return np.asarray(C, dtype=np.float64)
    raise TypeError(f"rule must be a CentreRule, got {rule!r}")


def _kmeans_plus_plus(Z, k, rng) -> np.ndarray:
    """k-means++ seeding (Arthur & Vassilvitskii 2007): each new centre drawn with
    probability proportional to the squared distance to the nearest centre so far (kept
    up to date in O(N·n) per centre)."""
    N = Z.shape[0]
    idx = [int(rng.integers(N))]
    d2 = np.sum((Z - Z[idx[0]]) ** 2, axis=1)
    for _ in range(1, k):
        total = d2.sum()
        j = int(rng.integers(N)) if not total > 0 else int(rng.choice(N, p=d2 / total))
        idx.append(j)
        d2 = np.minimum(d2, np.sum((Z - Z[j]) ** 2, axis=1))
    return Z[idx].copy()


def width_heuristic(centres, p: int = 2) -> float:
    """B_h = 1/(2σ²), σ the mean over centres of the root-mean-square distance to their
    `p` nearest other centres (Moody & Darken 1989), in the centres' units."""
    from scipy.spatial import cKDTree

    C = np.asarray(centres, dtype=np.float64)
    if C.shape[0] <= p:
        raise ValueError(f"the width heuristic needs more than p = {p} centres, got {C.shape[0]}")
    d, _ = cKDTree(C).query(C, p + 1)
    sigma = float(np.mean(np.sqrt(np.mean(d[:, 1:] ** 2, axis=1))))
    if not sigma > 0:
        raise ValueError("the centres coincide: the width heuristic is undefined (is the series constant?)")
    return 1.0 / (2.0 * sigma**2)


def _affine(Z):
    return jnp.concatenate([Z, jnp.ones((Z.shape[0], 1), Z.dtype)], axis=1)


def _solve_normal(AtA, Atb, G, smoothing, M):
    """The normal equations of the smoothing RBI: (AᵀA + λ·diag(G, 0)) c = Aᵀt with the
    relative jitter of the module docstring."""
    K = AtA.at[:M, :M].add(smoothing * G)
    K = K + (1e-12 * jnp.trace(K) / K.shape[0]) * jnp.eye(K.shape[0], dtype=K.dtype)
    return spd_solve(K, Atb)


@eqx.filter_jit
def solve_weights(Z: Float[ArrayLike, "N n"], t: Float[ArrayLike, " N"], centres: Float[ArrayLike, "M n"], width,
                  smoothing):
    """The closed-form smoothing-RBI solution (traceable): ``(weights (M,), linear (n,),
    bias)`` minimising Σ (t − Φw − Pa)² + λ wᵀGw for fixed centres, width and λ =
    `smoothing` (standardised units; see the module docstring)."""
    Z = jnp.asarray(Z)
    centres = jnp.asarray(centres)
    A = jnp.concatenate([gaussian_design(Z, centres, width), _affine(Z)], axis=1)
    M = centres.shape[0]
    c = _solve_normal(A.T @ A, A.T @ t, smoothness_gram(centres, width), smoothing, M)
    return c[:M], c[M:-1], c[-1]


@eqx.filter_jit
def _closed_form_grid(Ztr, ttr, Zva, tva, centres, widths, lams):
    """Coefficients (n_B, n_λ, M + n + 1) and validation RRMSE (n_B, n_λ) of the closed
    form on the grid of widths × smoothing parameters (ΦᵀΦ formed once per width)."""
    M = centres.shape[0]
    Ptr, Pva = _affine(Ztr), _affine(Zva)

    def per_width(B):
        A = jnp.concatenate([gaussian_design(Ztr, centres, B), Ptr], axis=1)
        AtA, Atb = A.T @ A, A.T @ ttr
        G = smoothness_gram(centres, B)
        Ava = jnp.concatenate([gaussian_design(Zva, centres, B), Pva], axis=1)

        def per_lam(lam):
            c = _solve_normal(AtA, Atb, G, lam, M)
            err = jnp.sqrt(jnp.mean((Ava @ c - tva) ** 2))
            return c, jnp.where(jnp.isfinite(err), err, jnp.inf)

        return jax.vmap(per_lam)(lams)

    return jax.lax.map(per_width, widths)


def _errors(net: RBFNetwork, Z, t, smoothing):
    r = net.predict_standardised(Z) - t
    sm = net.smoothness()
    return jnp.sqrt(jnp.mean(r**2)), jnp.sum(r**2) + smoothing * sm, sm


_errors_jit = eqx.filter_jit(_errors)


def _report(net, stage, data, smoothing, *, step=0, mismatch=None) -> FitReport:
    Ztr, ttr, Zva, tva = data
    lam = jnp.asarray(float(smoothing))
    tr, obj, sm = _errors_jit(net, Ztr, ttr, lam)
    va, _, _ = _errors_jit(net, Zva, tva, lam)
    return FitReport(
        network=net, stage=stage, train_rrmse=float(tr), validation_rrmse=float(va), objective=float(obj),
        smoothness=float(sm), width=float(jnp.mean(net.width)), smoothing=float(smoothing), step=int(step),
        mismatch=None if mismatch is None else float(mismatch),
    )


# ============================================================================ refinement
def _trainable_spec(net: RBFNetwork, opts: RefineOptions):
    linear = opts.method is RefineMethod.JOINT  # variable projection solves the linear part
    spec = jax.tree_util.tree_map(lambda _: False, net)
    return eqx.tree_at(
        lambda m: (m.centres, m.log_width, m.weights, m.linear, m.bias),
        spec,
        (opts.train_centres, opts.train_widths, linear, linear, linear),
    )


def _with_optimal_weights(m: RBFNetwork, Z, t, smoothing) -> RBFNetwork:
    # The weights are the exact minimiser of E for the current centres and widths, so by
    # the envelope theorem d/dθ min_w E(w, θ) = ∂E/∂θ at fixed w* (the gradient of the
    # variable-projection functional; Golub & Pereyra 2003, §3): no derivative through
    # the solve is needed, and a step costs one solve plus one gradient of E.
    w, a, b = jax.lax.stop_gradient(solve_weights(Z, t, m.centres, m.width, smoothing))
    return eqx.tree_at(lambda n: (n.weights, n.linear, n.bias), m, (w, a, b))


def _builder(static, Ztr, ttr, smoothing, projected):
    def build(p):
        m = eqx.combine(p, static)
        return _with_optimal_weights(m, Ztr, ttr, smoothing) if projected else m

    return build


@eqx.filter_jit
def _refine_loop(net, spec, Ztr, ttr, Zva, tva, smoothing, learning_rate, max_steps, patience, check_every,
                 projected):
    params, static = eqx.partition(net, spec)
    n_tr = Ztr.shape[0]
    opt = optax.adam(learning_rate)
    build = _builder(static, Ztr, ttr, smoothing, projected)

    def loss(p):
        m = build(p)
        r = m.predict_standardised(Ztr) - ttr
        return (jnp.sum(r**2) + smoothing * m.smoothness()) / n_tr

    def val(p):
        m = build(p)
        e = jnp.sqrt(jnp.mean((m.predict_standardised(Zva) - tva) ** 2))
        return jnp.where(jnp.isfinite(e), e, jnp.inf)

    grad = jax.value_and_grad(loss)
    n_checks = max_steps // check_every

    def block(carry):
        k, p, s, best_p, best_v, best_k, since, hist, snaps = carry

        def one(c, _):
            p, s = c
            lv, g = grad(p)
            upd, s = opt.update(g, s, p)
            return (optax.apply_updates(p, upd), s), lv

        (p, s), lvs = jax.lax.scan(one, (p, s), None, length=check_every)
        v = val(p)
        better = v < best_v
        best_p = jax.tree_util.tree_map(lambda a, b: jnp.where(better, a, b), p, best_p)
        best_v = jnp.where(better, v, best_v)
        best_k = jnp.where(better, k + 1, best_k)
        since = jnp.where(better, 0, since + check_every)
        hist = hist.at[k].set(jnp.stack([(k + 1.0) * check_every, lvs[-1], v]))
        snaps = jax.tree_util.tree_map(lambda S, a: S.at[k].set(a), snaps, p)
        return k + 1, p, s, best_p, best_v, best_k, since, hist, snaps

    def cond(carry):
        k, since = carry[0], carry[6]
        return (k < n_checks) & (since < patience)

    v0 = val(params)
    hist0 = jnp.full((n_checks, 3), jnp.nan)
    snaps0 = jax.tree_util.tree_map(lambda a: jnp.zeros((n_checks,) + a.shape, a.dtype), params)
    carry = (jnp.asarray(0), params, opt.init(params), params, v0, jnp.asarray(0), jnp.asarray(0), hist0, snaps0)
    k, _, _, best_p, best_v, best_k, since, hist, snaps = jax.lax.while_loop(cond, block, carry)
    return build(best_p), k, best_k, since >= patience, hist, snaps


@eqx.filter_jit
def _build_snapshots(snaps, static, Ztr, ttr, smoothing, projected):
    """The networks (stacked) of the refinement checkpoints `snaps` (leading axis)."""
    return jax.vmap(_builder(static, Ztr, ttr, smoothing, projected))(snaps)


# ============================================================================ driver
def _prepare(x, dim, lag, opts: FitOptions):
    x = as_real_array(x, "x")
    if x.ndim != 1:
        raise ValueError(f"x must be a 1-d series, got shape {x.shape}")
    h = opts.horizon
    DelayMap(dim, lag, h)  # validates dim, lag, horizon
    span = (dim - 1) * lag
    n_tr, n_va, st = opts.n_train, opts.validation_size, opts.stride
    need = opts.start + (n_tr + n_va - 1) * st + 1 + span + h
    if x.size < need:
        raise ValueError(
            f"x has {x.size} samples; start = {opts.start}, n_train = {n_tr}, n_validation = {n_va}, "
            f"stride = {st}, dim = {dim}, lag = {lag} and horizon = {h} need at least {need}"
        )
    if not np.all(np.isfinite(x[: need])):
        bad = int(np.flatnonzero(~np.isfinite(x[:need]))[0])
        raise ValueError(f"x must be finite; sample {bad} is {x[bad]}")
    window = x[opts.start : opts.start + (n_tr - 1) * st + 1 + span + h]
    offset, scale = float(np.mean(window)), float(np.std(window))
    if not scale > 0:
        raise ValueError("x is constant over the training window: nothing to model")
    z = (x[: need] - offset) / scale
    E = delay_embed(z, dim, lag)
    rows = opts.start + st * np.arange(n_tr + n_va)
    U = np.asarray(E[rows])
    t = z[rows + span + h]
    return x, h, span, offset, scale, U[:n_tr], t[:n_tr], U[n_tr:], t[n_tr:]


def _stack(nets):
    return jax.tree_util.tree_map(lambda *a: jnp.stack(a), *nets)


def _pad_batch(stacked, size):
    """Repeat the first member of a stacked batch so that it has `size` members."""
    k = int(jax.tree_util.tree_leaves(stacked)[0].shape[0])
    if k >= size:
        return stacked
    idx = jnp.concatenate([jnp.arange(k), jnp.zeros(size - k, dtype=int)])
    return jax.tree_util.tree_map(lambda a: a[idx], stacked)


class _Scorer:
    """The free-run score of batches of candidate networks against the fit's data window."""

    def __init__(self, sel: FreeRunSelection, x, first: int, stop: int, offset, scale, dim, lag, state0):
        z = (np.asarray(x[first:stop]) - offset) / scale
        self.sel = sel
        self.window = (int(first), int(stop))
        self.D = directions(dim, sel.n_directions, sel.seed)
        self.ref_q = jnp.asarray(reference_quantiles(z, dim, lag, self.D))
        span = float(np.ptp(z))
        self.lo = jnp.asarray(float(np.min(z)) - sel.range_margin * span)
        self.hi = jnp.asarray(float(np.max(z)) + sel.range_margin * span)
        self.state0 = jnp.asarray(state0)

    def __call__(self, T, stacked):
        k = int(jax.tree_util.tree_leaves(stacked)[0].shape[0])
        size = max(k, self.sel.max_candidates)
        mis, ok = score_free_runs(T, _pad_batch(stacked, size), self.state0, self.sel.n_steps, self.sel.n_transient,
                                  self.ref_q, jnp.asarray(self.D), self.lo, self.hi)
        return np.asarray(mis)[:k], np.asarray(ok)[:k]


def _argmin_bounded(mis, ok):
    good = np.flatnonzero(ok & np.isfinite(mis))
    return None if not good.size else int(good[np.argmin(mis[good])])


def fit_rbf(
    x: Union[Series, Float[ArrayLike, " N"]],
    dim: int,
    lag: int,
    *,
    options: FitOptions = FitOptions(),
    sampling_interval: Optional[float] = None,
    units: Optional[str] = None,
) -> RBFFit:
    """Fit a Gaussian RBF network to a scalar series in delay coordinates.

    **Arguments**

    - `x`: a :class:`floodjax.timeseries.Series` (e.g. from
      :func:`~floodjax.timeseries.read_series` or
      :func:`~floodjax.timeseries.synthetic_tank_record`; its `dt` and `units` are used)
      or an array (N,), uniformly sampled.
    - `dim` n, `lag` τ (samples): the delay embedding (the paper: n = 4, τ = 7).
    - `options`: :class:`FitOptions` (defaults: the paper's 200 bases and 1000 training
      points; λ and B on a grid by validation, refinement; no free-run selection;
      ``FitOptions.paper()``: the paper's method exactly).
    - `sampling_interval` Δt [s] (default: the Series' `dt`; ``None`` for an array:
      exponents per sample only) and `units` (default: the Series' units), kept on the
      network for exponents per second and labels.

    **Returns** an :class:`RBFFit` with both fits (closed form and refined) and the one
    used.

    **Raises** ``ValueError`` naming the argument for a non-1-d, non-finite, constant or
    too short series (saying how many samples are needed), or bad embedding settings.
    """
    if not isinstance(options, FitOptions):
        raise TypeError(f"options must be FitOptions, got {type(options).__name__}")
    if isinstance(x, Series):
        sampling_interval = x.dt if sampling_interval is None else sampling_interval
        units = x.units if units is None else units
        x = x.values
    units = "" if units is None else units
    x, h, span, offset, scale, Ztr, ttr, Zva, tva = _prepare(x, dim, lag, options)
    data = tuple(jnp.asarray(a) for a in (Ztr, ttr, Zva, tva))
    centres = select_centres(Ztr, options.n_centres, options.centre_rule, seed=options.seed)
    Bh = width_heuristic(centres)
    factors = (1.0,) if options.width is not None else tuple(options.width_factors)
    widths = np.array([options.width] if options.width is not None else [f * Bh for f in factors])
    lams = np.array(options.smoothing, dtype=np.float64)
    C = jnp.asarray(centres)
    M = options.n_centres
    coef, errs = _closed_form_grid(*data, C, jnp.asarray(widths), jnp.asarray(lams))
    errs = np.asarray(errs)  # (n_B, n_λ)
    best = np.unravel_index(int(np.argmin(errs)), errs.shape)
    status = Status.SUCCESS if np.isfinite(errs[best]) else Status.NONFINITE
    common = dict(dim=dim, lag=lag, horizon=h, sampling_interval=sampling_interval, units=units)

    def cf_net(ib, il):
        c = coef[ib, il]
        return RBFNetwork(C, np.log(widths[ib]), c[:M], c[M:-1], c[-1], offset, scale, **common)

    n_tr, n_va, st = options.n_train, options.validation_size, options.stride
    last = options.start + (n_tr - 1) * st + span + h
    first_unseen = int(options.start + (n_tr + n_va - 1) * st + 1 + span + h)
    dm = DelayMap(dim, lag, h)
    last_state = dm.state_at(x, last)
    sel = options.selection if status == Status.SUCCESS else None
    scorer = None if sel is None else _Scorer(sel, x, options.start, first_unseen, offset, scale, dim, lag, last_state)

    # ---- the closed form: by validation, or the best free run among the near-best
    cand = []  # (stage, step, smoothing, width, validation, mismatch, bounded)
    chosen_cf, cf_mismatch = best, None
    if scorer is not None:
        order = np.argsort(errs, axis=None)
        flat = errs.ravel()
        elig = [int(k) for k in order if np.isfinite(flat[k]) and flat[k] <= sel.tolerance * flat[order[0]]]
        elig = elig[: sel.max_candidates]
        pairs = [np.unravel_index(k, errs.shape) for k in elig]
        mis, ok = scorer(dm, _stack([cf_net(ib, il) for ib, il in pairs]))
        for (ib, il), m_, o_ in zip(pairs, mis, ok):
            cand.append((FitStage.CLOSED_FORM, 0, lams[il], widths[ib], errs[ib, il], m_, bool(o_)))
        j = _argmin_bounded(mis, ok)
        if j is not None:
            chosen_cf, cf_mismatch = pairs[j], float(mis[j])
        else:
            cf_mismatch = float(mis[0])
    ib, il = chosen_cf
    lam = float(lams[il])
    net0 = cf_net(ib, il)
    closed = _report(net0, FitStage.CLOSED_FORM, data, lam, mismatch=cf_mismatch)
    cf_index = next((i for i, c in enumerate(cand) if c[2] == lam and c[3] == widths[ib]), 0)

    # ---- refinement
    refined, used, steps, early, hist = None, closed, 0, False, np.zeros((0, 3))
    note = ""
    ro = options.refine
    if ro is not None and status == Status.SUCCESS:
        start_net = net0
        if ro.per_centre_widths:
            start_net = eqx.tree_at(lambda m: m.log_width, net0, jnp.full((M,), net0.log_width))
        spec = _trainable_spec(start_net, ro)
        projected = ro.method is RefineMethod.VARIABLE_PROJECTION
        lam_j = jnp.asarray(lam)
        net1, k, best_k, stopped, hist, snaps = _refine_loop(
            start_net, spec, *data, lam_j, jnp.asarray(float(ro.learning_rate)), int(ro.max_steps), int(ro.patience),
            int(ro.check_every), projected,
        )
        k, best_k = int(k), int(best_k)
        hist = np.asarray(hist)[:k]
        steps, early = k * ro.check_every, bool(stopped)
        refined = _report(net1, FitStage.REFINED, data, lam, step=best_k * ro.check_every)
        if scorer is None:
            if np.isfinite(refined.validation_rrmse) and refined.validation_rrmse < closed.validation_rrmse:
                used = refined
        elif k > 0:
            # early stopping on the free-run criterion: the checkpoints, the best by validation among them
            picks = sorted(set(np.linspace(0, k - 1, min(k, sel.max_candidates - 1)).round().astype(int).tolist())
                           | ({best_k - 1} if best_k > 0 else set()))[-sel.max_candidates:]
            _, static = eqx.partition(start_net, spec)
            sub = jax.tree_util.tree_map(lambda S: S[jnp.asarray(picks)], snaps)
            nets = _build_snapshots(sub, static, data[0], data[1], lam_j, projected)
            mis, ok = scorer(dm, nets)
            base = len(cand)
            snap_widths = np.exp(np.asarray(nets.log_width)).reshape(len(picks), -1).mean(axis=1)
            for i, w_, m_, o_ in zip(picks, snap_widths, mis, ok):
                cand.append((FitStage.REFINED, (i + 1) * ro.check_every, lam, float(w_), float(hist[i, 2]), m_,
                             bool(o_)))
            j = _argmin_bounded(mis, ok)
            if best_k > 0:
                refined = dataclasses.replace(refined, mismatch=float(mis[picks.index(best_k - 1)]))
            if j is not None and (cf_mismatch is None or not np.isfinite(cf_mismatch) or mis[j] < cf_mismatch):
                if picks[j] == best_k - 1:
                    used = refined
                else:
                    net_j = jax.tree_util.tree_map(lambda a: a[j], nets)
                    used = _report(net_j, FitStage.REFINED, data, lam, step=(picks[j] + 1) * ro.check_every,
                                   mismatch=float(mis[j]))
                chosen_index = base + j
            else:
                chosen_index = cf_index
        else:
            chosen_index = cf_index
    else:
        chosen_index = cf_index
    selection = None
    if scorer is not None:
        if not any(c[6] for c in cand):
            note = ("no candidate's free run stayed bounded (within the data's range widened by "
                    f"{sel.range_margin:g} of its span) for {sel.n_steps} iterations: the network with the smallest "
                    "validation error is used")
        selection = SelectionReport(
            stage=tuple(c[0] for c in cand), step=np.array([c[1] for c in cand]),
            smoothing=np.array([c[2] for c in cand], dtype=float), width=np.array([c[3] for c in cand], dtype=float),
            validation_rrmse=np.array([c[4] for c in cand], dtype=float),
            mismatch=np.array([c[5] for c in cand], dtype=float), bounded=np.array([c[6] for c in cand]),
            chosen=int(chosen_index), closed_form_chosen=int(cf_index), data_samples=scorer.window, options=sel,
            note=note,
        )
    return RBFFit(
        closed_form=closed,
        refined=refined,
        used=used,
        width_heuristic=float(Bh),
        width_factors=tuple(float(f) for f in factors),
        smoothing_grid=tuple(float(v) for v in lams),
        grid_validation=errs.T.copy(),
        refine_steps=int(steps),
        refine_stopped_early=early,
        refine_history=hist,
        train_rows=(options.start, options.start + n_tr * st),
        validation_rows=(options.start + n_tr * st, options.start + (n_tr + n_va) * st),
        last_state=last_state,
        last_sample=int(last),
        first_unseen=first_unseen,
        status=int(status),
        options=options,
        selection=selection,
    )
