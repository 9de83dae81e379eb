"""Fitting the Gaussian RBF network to a scalar series: the smoothing radial-basis
interpolation (closed form), the width by validation, then optax refinement.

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
affine fit. With every training point a centre this is exactly scipy's
``RBFInterpolator(kernel="gaussian", smoothing=λ, degree=1)`` (tested), so λ means what
scipy's `smoothing` means. The paper's value is λ = 0.01.

For fixed centres and width E is quadratic: the normal equations

    [ΦᵀΦ + λG   ΦᵀP] [w]   [Φᵀt]
    [PᵀΦ        PᵀP] [a] = [Pᵀt]

are solved by a Cholesky factorisation (float64, with a relative diagonal jitter of
1e-12 so that λ = 0 stays solvable).

**Centres** (:class:`CentreRule`): k-means (k-means++ seeding, Arthur & Vassilvitskii
2007, then 20 Lloyd iterations of ``scipy.cluster.vq.kmeans2``; Moody & Darken 1989), spreading the centres over the
reconstructed attractor with the density of the data (the default); or a random subset of
the training vectors (Casdagli 1989; Smith 1992).

**Width B.** The heuristic is Moody & Darken's p-nearest-neighbour rule with p = 2:
σ_j the root-mean-square distance from centre j to its two nearest centres, σ their mean,
B_h = 1/(2σ²). B is then chosen by validation: the closed form is solved for
B = f·B_h over a grid of factors f (2^−8 … 2^2 by default) and the B with the smallest
one-step error on the held-out validation block is kept.

**Refinement** (:class:`RefineOptions`). Starting from the closed form, optax's Adam
refines the centres, the width(s) (log B, so B stays positive; optionally one per
centre) and the weights together on the same objective E / N (one-step loss plus the
smoothing penalty). By default (:class:`RefineMethod` ``VARIABLE_PROJECTION``) Adam
moves the centres and widths while the weights and the affine term sit at their exact
optimum for the current centres and widths — the closed form, differentiated through
by JAX (variable projection for separable least squares: Golub & Pereyra 1973, 2003) —
so every step is a step of the joint problem in all parameters. Plain Adam on all of
them (``JOINT``) is available but is poorly conditioned here: the least-squares weights
of overlapping Gaussians are large and cancel, and a step that moves a centre by Adam's
step size spoils the cancellation (measured on the Hénon series: no validation
improvement at all, where variable projection halves the error). The one-step error on
the validation block is checked every `check_every` steps and training stops when it
has not improved for `patience` steps; the best parameters by validation are kept. Both
fits are reported; the network used afterwards is the one with the smaller validation
error.

**Data layout.** Delay vectors come from :func:`floodjax.timeseries.delay_embed`; row i,
(x_i, x_{i+τ}, …, x_{i+(n−1)τ}), has the target x_{i+(n−1)τ+h}. Training rows are
``start … start + n_train − 1``, the validation rows the `n_validation` rows after them
(a contiguous block later in time: its targets were never seen). The *last training
state* ends at the last training target, sample ``start + n_train − 1 + (n − 1)τ + h``.

References: T. Poggio & F. Girosi (1990), *Proc. IEEE* 78, 1481–1497; G. Wahba (1990),
*Spline Models for Observational Data*, SIAM; J. Moody & C. J. Darken (1989), *Neural
Computation* 1, 281–294; G. H. Golub & V. Pereyra (1973), *SIAM J. Numer. Anal.* 10,
413–432, and (2003), *Inverse Problems* 19, R1–R26; M. Casdagli (1989), *Physica D* 35, 335–356; L. A. Smith
(1992), *Physica D* 58, 50–76; H. Suzuki, K. Judd, K. Aihara & H. Kotani (1993), the
smoothing RBI (cited by the paper); D. Arthur & S. Vassilvitskii (2007), k-means++, *Proc. 18th
ACM-SIAM SODA*, 1027–1035; D. P. Kingma & J. Ba (2015), Adam, ICLR.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import warnings
from typing import Optional

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike, Float
import optax

from ..models.base import as_real_array
from ..status import Status, status_name
from ..timeseries import delay_embed
from .network import DelayMap, RBFNetwork, gaussian_design, smoothness_gram

__all__ = [
    "CentreRule",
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


def _pos_float(name, v, *, allow_zero=False):
    ok = isinstance(v, (int, float, np.floating)) and not isinstance(v, bool) and math.isfinite(v)
    ok = ok and (v >= 0 if allow_zero else v > 0)
    if not ok:
        raise ValueError(f"{name} must be a {'non-negative' if allow_zero else 'positive'} finite number, got {v!r}")


class RefineOptions(eqx.Module):
    """Settings of the optax refinement (immutable; checked on construction).

    **Fields**

    - `method`: a :class:`RefineMethod` (default variable projection: Adam moves the
      centres and widths, the weights follow exactly; JOINT: Adam moves all of them).
    - `learning_rate`: Adam's step size, in standardised units (default 1e-2).
    - `max_steps`: most optimisation steps (full batch; default 300: on the synthetic
      tank record the validation error has then come down from 7.7e-4 to 4.5e-4 and
      changes by < 1 % per 50 steps).
    - `patience`: stop when the validation error has not improved for this many steps
      (default 100).
    - `check_every`: steps between two validation checks (default 10).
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
    """Settings of :func:`fit_rbf` (immutable; checked on construction). Defaults are the
    paper's (§2b, Fig. 5): 200 bases, 1000 training points, trade-off parameter 0.01.

    **Fields**

    - `n_centres`: number of Gaussian bases M.
    - `n_train`: training delay vectors.
    - `n_validation`: held-out delay vectors after the training block (default
      max(50, n_train // 4)).
    - `smoothing`: the trade-off parameter λ ≥ 0 (see the module docstring).
    - `horizon`: samples predicted ahead, h (default 1: one sample per iteration, the
      map on the delay history; h = lag: the map on delay vectors). Must divide the lag.
    - `centre_rule`: a :class:`CentreRule` (default k-means).
    - `width`: a fixed B (standardised units) instead of the heuristic and validation.
    - `width_factors`: the grid of factors f of the heuristic B_h tried by validation.
    - `start`: first sample of the training window.
    - `stride`: rows between two training (and validation) delay vectors (default 1:
      consecutive); a stride s spreads the same number of points over s times as much of
      the record.
    - `seed`: seed of the centre selection.
    - `refine`: :class:`RefineOptions`, or ``None`` for the closed form only.
    """

    n_centres: int = 200
    n_train: int = 1000
    n_validation: Optional[int] = None
    smoothing: float = 0.01
    horizon: int = 1
    centre_rule: CentreRule = CentreRule.KMEANS
    width: Optional[float] = None
    width_factors: tuple = DEFAULT_WIDTH_FACTORS
    start: int = 0
    stride: int = 1
    seed: int = 0
    refine: Optional[RefineOptions] = RefineOptions()

    def __check_init__(self):
        _pos_int("n_centres", self.n_centres)
        _pos_int("n_train", self.n_train, 2)
        if self.n_validation is not None:
            _pos_int("n_validation", self.n_validation)
        _pos_float("smoothing", self.smoothing, allow_zero=True)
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

    @property
    def validation_size(self) -> int:
        return self.n_validation if self.n_validation is not None else max(50, self.n_train // 4)

    def replace(self, **changes) -> "FitOptions":
        import dataclasses

        return dataclasses.replace(self, **changes)


@dataclasses.dataclass(frozen=True, eq=False)
class FitReport:
    """One fit of the network (closed form or refined).

    **Fields**: `network`; `stage` (:class:`FitStage`); `train_rrmse`,
    `validation_rrmse`: root-mean-square one-step error divided by the standard deviation
    of the training series (training / held-out block); `objective`: E = Σ r² + λ wᵀGw
    on the training block (standardised units); `smoothness`: wᵀGw; `width`: B
    (standardised; the mean B for per-centre widths).
    """

    network: RBFNetwork
    stage: FitStage
    train_rrmse: float
    validation_rrmse: float
    objective: float
    smoothness: float
    width: float

    def to_dict(self) -> dict:
        return {
            "stage": self.stage.value,
            "train_rrmse": self.train_rrmse,
            "validation_rrmse": self.validation_rrmse,
            "objective": self.objective,
            "smoothness": self.smoothness,
            "width": self.width,
            "width_in_units": self.width / float(self.network.scale) ** 2,
        }


@dataclasses.dataclass(frozen=True, eq=False)
class RBFFit:
    """The result of :func:`fit_rbf`.

    **Fields**

    - `network`: the network used afterwards (the fit with the smaller validation
      error: usually the refined one).
    - `closed_form`, `refined`: the two :class:`FitReport` (`refined` is ``None``
      without refinement).
    - `width_heuristic`: B_h (standardised); `width_factors`, `width_validation`: the
      validation grid and its one-step errors (empty for a fixed width).
    - `refine_steps`: optimisation steps taken; `refine_stopped_early`: the patience ran
      out before `max_steps`; `refine_history`: (K, 3) rows (step, training loss E/N,
      validation RRMSE) at the checks.
    - `train_rows`, `validation_rows`: (first, stop) delay-vector rows used.
    - `last_state`: the last training state (the free run of Fig. 5 starts here);
      `last_sample`: the index of its newest sample; `first_unseen`: the first sample no
      fit has seen (test data start here).
    - `status`: a :class:`~floodjax.status.Status` (``NONFINITE`` if the linear algebra
      failed).
    - `options`: the :class:`FitOptions` used.
    """

    network: RBFNetwork
    closed_form: FitReport
    refined: Optional[FitReport]
    width_heuristic: float
    width_factors: tuple
    width_validation: tuple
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

    @property
    def map(self) -> DelayMap:
        return self.network.map

    @property
    def used(self) -> FitReport:
        """The report of the network in `network` (refined or closed form)."""
        if self.refined is not None and self.network is self.refined.network:
            return self.refined
        return self.closed_form

    @property
    def ok(self) -> bool:
        return int(self.status) == Status.SUCCESS

    def to_dict(self) -> dict:
        net = self.network
        return {
            "status": status_name(self.status),
            "settings": net.settings(),
            "smoothing": self.options.smoothing,
            "n_train": self.options.n_train,
            "n_validation": self.options.validation_size,
            "centre_rule": self.options.centre_rule.value,
            "width_heuristic": self.width_heuristic,
            "width_grid": {"factors": list(self.width_factors), "validation_rrmse": list(self.width_validation)},
            "closed_form": self.closed_form.to_dict(),
            "refined": None if self.refined is None else self.refined.to_dict(),
            "used": self.used.stage.value,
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


def solve_weights(Z: Float[ArrayLike, "N n"], t: Float[ArrayLike, " N"], centres: Float[ArrayLike, "M n"], width,
                  smoothing):
    """The closed-form smoothing-RBI solution (traceable): ``(weights (M,), linear (n,),
    bias)`` minimising Σ (t − Φw − Pa)² + λ wᵀGw for fixed centres and width (standardised
    units; see the module docstring)."""
    Z = jnp.asarray(Z)
    Phi = gaussian_design(Z, centres, width)
    A = jnp.concatenate([Phi, _affine(Z)], axis=1)
    M = centres.shape[0]
    K = A.T @ A
    K = K.at[:M, :M].add(smoothing * smoothness_gram(centres, width))
    K = K + (1e-12 * jnp.trace(K) / K.shape[0]) * jnp.eye(K.shape[0], dtype=K.dtype)
    c = jax.scipy.linalg.cho_solve(jax.scipy.linalg.cho_factor(K), A.T @ t)
    return c[:M], c[M:-1], c[-1]


@eqx.filter_jit
def _closed_form_grid(Ztr, ttr, Zva, tva, centres, widths, smoothing):
    def one(B):
        w, a, b = solve_weights(Ztr, ttr, centres, B, smoothing)
        pred = gaussian_design(Zva, centres, B) @ w + Zva @ a + b
        err = jnp.sqrt(jnp.mean((pred - tva) ** 2))
        return w, a, b, jnp.where(jnp.isfinite(err), err, jnp.inf)

    return jax.lax.map(one, widths)


def _errors(net: RBFNetwork, Z, t, smoothing):
    r = net.predict_standardised(Z) - t
    sm = net.smoothness()
    return jnp.sqrt(jnp.mean(r**2)), jnp.sum(r**2) + smoothing * sm, sm


_errors_jit = eqx.filter_jit(_errors)


def _report(net, stage, Ztr, ttr, Zva, tva, smoothing) -> FitReport:
    tr, obj, sm = _errors_jit(net, Ztr, ttr, smoothing)
    va, _, _ = _errors_jit(net, Zva, tva, smoothing)
    return FitReport(
        network=net, stage=stage, train_rrmse=float(tr), validation_rrmse=float(va), objective=float(obj),
        smoothness=float(sm), width=float(jnp.mean(net.width)),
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


@eqx.filter_jit
def _refine_loop(net, spec, Ztr, ttr, Zva, tva, smoothing, learning_rate, max_steps, patience, check_every,
                 projected):
    params, static = eqx.partition(net, spec)
    n_tr = Ztr.shape[0]
    opt = optax.adam(learning_rate)

    def build(p):
        m = eqx.combine(p, static)
        return _with_optimal_weights(m, Ztr, ttr, smoothing) if projected else m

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
        k, p, s, best_p, best_v, since, hist = carry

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
        since = jnp.where(better, 0, since + check_every)
        hist = hist.at[k].set(jnp.stack([(k + 1.0) * check_every, lvs[-1], v]))
        return k + 1, p, s, best_p, best_v, since, hist

    def cond(carry):
        k, _, _, _, _, since, _ = carry
        return (k < n_checks) & (since < patience)

    v0 = val(params)
    hist0 = jnp.full((n_checks, 3), jnp.nan)
    carry = (jnp.asarray(0), params, opt.init(params), params, v0, jnp.asarray(0), hist0)
    k, _, _, best_p, best_v, since, hist = jax.lax.while_loop(cond, block, carry)
    return build(best_p), k, since >= patience, hist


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


def fit_rbf(
    x: Float[ArrayLike, " N"],
    dim: int,
    lag: int,
    *,
    options: FitOptions = FitOptions(),
    sampling_interval: Optional[float] = None,
    units: str = "",
) -> RBFFit:
    """Fit a Gaussian RBF network to a scalar series in delay coordinates.

    **Arguments**

    - `x` (N,): the series (e.g. roll in degrees), uniformly sampled.
    - `dim` n, `lag` τ (samples): the delay embedding (the paper: n = 4, τ = 7).
    - `options`: :class:`FitOptions` (defaults: the paper's 200 bases, 1000 training
      points, λ = 0.01; one-sample horizon, k-means centres, B by validation, refinement
      on).
    - `sampling_interval` Δt [s] and `units` of the series, kept on the network for
      exponents per second and labels.

    **Returns** an :class:`RBFFit` with both fits (closed form and refined).

    **Raises** ``ValueError`` naming the argument for a non-1-d, non-finite, constant or
    too short series (saying how many samples are needed), or bad embedding settings.
    """
    if not isinstance(options, FitOptions):
        raise TypeError(f"options must be FitOptions, got {type(options).__name__}")
    x, h, span, offset, scale, Ztr, ttr, Zva, tva = _prepare(x, dim, lag, options)
    centres = select_centres(Ztr, options.n_centres, options.centre_rule, seed=options.seed)
    Bh = width_heuristic(centres)
    factors = (1.0,) if options.width is not None else tuple(options.width_factors)
    widths = np.array([options.width] if options.width is not None else [f * Bh for f in factors])
    lam = jnp.asarray(float(options.smoothing))
    C = jnp.asarray(centres)
    W, A, b, errs = _closed_form_grid(jnp.asarray(Ztr), jnp.asarray(ttr), jnp.asarray(Zva), jnp.asarray(tva), C,
                                      jnp.asarray(widths), lam)
    errs = np.asarray(errs)
    i = int(np.argmin(errs))
    status = Status.SUCCESS if np.isfinite(errs[i]) else Status.NONFINITE
    common = dict(dim=dim, lag=lag, horizon=h, sampling_interval=sampling_interval, units=units)
    net0 = RBFNetwork(C, np.log(widths[i]), W[i], A[i], b[i], offset, scale, **common)
    Ztr_j, ttr_j, Zva_j, tva_j = (jnp.asarray(a) for a in (Ztr, ttr, Zva, tva))
    closed = _report(net0, FitStage.CLOSED_FORM, Ztr_j, ttr_j, Zva_j, tva_j, lam)

    refined, steps, early, hist = None, 0, False, np.zeros((0, 3))
    chosen = net0
    ro = options.refine
    if ro is not None and status == Status.SUCCESS:
        start_net = net0
        if ro.per_centre_widths:
            start_net = eqx.tree_at(lambda m: m.log_width, net0, jnp.full((options.n_centres,), net0.log_width))
        spec = _trainable_spec(start_net, ro)
        net1, k, stopped, hist = _refine_loop(
            start_net, spec, Ztr_j, ttr_j, Zva_j, tva_j, lam, jnp.asarray(float(ro.learning_rate)),
            int(ro.max_steps), int(ro.patience), int(ro.check_every), ro.method is RefineMethod.VARIABLE_PROJECTION,
        )
        k = int(k)
        hist = np.asarray(hist)[:k]
        steps, early = k * ro.check_every, bool(stopped)
        refined = _report(net1, FitStage.REFINED, Ztr_j, ttr_j, Zva_j, tva_j, lam)
        if np.isfinite(refined.validation_rrmse) and refined.validation_rrmse < closed.validation_rrmse:
            chosen = net1
    n_tr, n_va, st = options.n_train, options.validation_size, options.stride
    last = options.start + (n_tr - 1) * st + span + h
    dm = DelayMap(dim, lag, h)
    return RBFFit(
        network=chosen,
        closed_form=closed,
        refined=refined,
        width_heuristic=float(Bh),
        width_factors=tuple(float(f) for f in factors),
        width_validation=tuple(float(e) for e in errs),
        refine_steps=int(steps),
        refine_stopped_early=early,
        refine_history=hist,
        train_rows=(options.start, options.start + n_tr * st),
        validation_rows=(options.start + n_tr * st, options.start + (n_tr + n_va) * st),
        last_state=dm.state_at(x, last),
        last_sample=int(last),
        first_unseen=int(options.start + (n_tr + n_va - 1) * st + 1 + span + h),
        status=int(status),
        options=options,
    )
