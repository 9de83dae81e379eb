"""Calibration of model parameters to reported bifurcation values (and other targets).

:func:`calibrate` minimises the weighted sum of squares

    C(y) = ½ Σᵢ rᵢ(y)²,    rᵢ = wᵢ (vᵢ(y) − targetᵢ) / tolᵢ,

over the free parameters y (each a :class:`FreeParameter`: a parameter of the model, in
the units ``y = scale · value``, within bounds), subject to constraints g(params) > 0,
where vᵢ(y) are the targets (:mod:`floodjax.calibration.targets`) computed by the model.
Each target is *re-located from its previous solution* at every trial point (Newton on its
extended system warm-started from the last accepted point), and its derivative ∂vᵢ/∂y
comes from the implicit function theorem (:mod:`floodjax.continuation.implicit`) — the
same compiled program returns both.

**The method** is Levenberg–Marquardt with Marquardt's scaling D = diag(JᵀJ) (Marquardt
1963, *J. SIAM* 11, 431: invariant to the units of the unknowns) and Nielsen's damping
update (Madsen, Nielsen & Tingleff 2004, *Methods for non-linear least squares
problems*, IMM DTU, §3.2), driven from the host rather than inside one compiled loop,
because the residual is not a pure function of y alone: the warm starts of the targets
move with the accepted points, and a trial point where a target cannot be re-located
(two folds annihilated at a cusp, a Neimark–Sacker point that reached a resonance) must
be rejected and reported — a status, not a crash. Bounds are kept by projection with an
active set (a free parameter at a bound with the gradient pointing out is held there for
the step), constraints by halving the step, and no trial step changes an unknown by more
than `max_relative_step` of its scale (a trust region that keeps the warm starts valid).

**Multi-start**: `starts` may be an integer k (the given parameters and k − 1 points of a
scrambled Sobol design over the bounds; Owen 1998 / Sobol' 1967 through
``scipy.stats.qmc``) or an array of starts; each start locates its targets from scratch
(:meth:`~floodjax.calibration.targets.AbstractTarget.find`), a start where one does not
exist is recorded with ``Status.TARGET_LOST`` and skipped, and the best end is returned
with every start's outcome in ``result.starts``.

**What the result says** (:class:`CalibrationResult`): the parameters, every target's
computed value and error, the sensitivity matrix J = ∂v/∂y and the singular values of the
weighted, column-normalised J (Brun, Reichert & Künsch 2001, *Water Resour. Res.* 37,
1015: a small singular value is a combination of parameters the targets cannot fix; its
right singular vector is in ``null_directions``), the covariance of the parameters
propagated from the target tolerances, (JᵀWJ)⁺ (infinite along undetermined directions),
and, when there are more targets than free parameters, the residual scale
s = ‖r‖/√(n − p) (Seber & Wild 1989, *Nonlinear Regression*, §2.1).
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Callable, Optional, Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..continuation import extended as ext
from ..status import FloodjaxError, Status
from .targets import AbstractTarget, Context, TargetNotFound, param_names, param_value


# ------------------------------------------------------------------------ the unknowns
class FreeParameter(eqx.Module):
    """A parameter of the model freed for calibration.

    **Fields**: `name` (a field of the model's parameter pytree); `bounds` (low, high) in
    the calibration's units (±inf allowed; finite bounds are needed for a multi-start
    design); `scale`: the unknown is ``y = scale · value`` (e.g. ``scale = σ²`` to calibrate
    the product σ²α0 in s⁻² instead of α0); `label` for reports (default: the name).
    """

    name: str
    bounds: tuple = (-math.inf, math.inf)
    scale: float = 1.0
    label: str = ""

    def __check_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise TypeError(f"name must be a parameter name, got {self.name!r}")
        try:
            lo, hi = (float(b) for b in self.bounds)
        except (TypeError, ValueError):
            raise ValueError(f"bounds of {self.name!r} must be a pair (low, high), got {self.bounds!r}") from None
        if math.isnan(lo) or math.isnan(hi) or not lo < hi:
            raise ValueError(f"bounds of {self.name!r} must satisfy low < high, got ({lo!r}, {hi!r})")
        s = self.scale
        if isinstance(s, bool) or not isinstance(s, (int, float)) or not math.isfinite(s) or s == 0:
            raise ValueError(f"scale of {self.name!r} must be a finite non-zero number, got {s!r}")

    @property
    def low(self) -> float:
        return float(self.bounds[0])

    @property
    def high(self) -> float:
        return float(self.bounds[1])

    @property
    def display(self) -> str:
        return self.label or self.name


class Constraint(eqx.Module):
    """A feasibility condition on the parameters: every entry of ``fn(params)`` must be
    > 0 (a NumPy- or JAX-traceable function of the parameter pytree). `description` is
    shown when a start violates it."""

    fn: Callable
    description: str = "constraint"

    def __check_init__(self):
        if not callable(self.fn):
            raise TypeError(f"fn must be a function of the parameters, got {type(self.fn).__name__}")

    def satisfied(self, params) -> bool:
        v = np.asarray(self.fn(params), float)
        return bool(np.all(np.isfinite(v)) and np.all(v > 0))


class CalibrationOptions(eqx.Module):
    """Settings of :func:`calibrate` (immutable; checked on construction).

    - `max_iterations` (60): trial steps per start (accepted and rejected).
    - `xtol` (1e-7): converged when an accepted step changes no unknown by more than
      ``xtol·(|y| + 1)``; `ftol` (1e-9): or when five accepted steps in a row lower the
      cost by less than this fraction each; `cost_tol` (1e-16): or when the cost is below
      it (an exact fit).
    - `mu0` (1e-3): initial damping relative to diag(JᵀJ).
    - `max_relative_step` (0.3): no trial step changes an unknown by more than this
      fraction of ``|y| + typical`` (typical: a tenth of the bound range, or 1).
    - `seed` (0): of the Sobol design of a multi-start.
    - `warmup` (200): forcing periods simulated from the rest state before a branch that
      finds a target starts.
    """

    max_iterations: int = 60
    xtol: float = 1e-7
    ftol: float = 1e-9
    cost_tol: float = 1e-16
    mu0: float = 1e-3
    max_relative_step: float = 0.3
    seed: int = 0
    warmup: int = 200

    def __check_init__(self):
        for nm in ("max_iterations", "seed", "warmup"):
            v = getattr(self, nm)
            if isinstance(v, bool) or not isinstance(v, int) or v < (1 if nm == "max_iterations" else 0):
                raise ValueError(f"{nm} must be an integer >= {1 if nm == 'max_iterations' else 0}, got {v!r}")
        for nm in ("xtol", "ftol", "cost_tol", "mu0", "max_relative_step"):
            v = getattr(self, nm)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise ValueError(f"{nm} must be a positive finite number, got {v!r}")


# ----------------------------------------------------------------------------- results
@dataclasses.dataclass(frozen=True)
class StartResult:
    """The outcome of one start of a (multi-start) calibration: `start` and `end` (the
    unknowns y), `cost` at the end (inf if the targets were not found), `max_error` (the
    largest |computed − target| / tolerance), `status`, `iterations`, `message`."""

    start: np.ndarray
    end: np.ndarray
    cost: float
    max_error: float
    status: Status
    iterations: int
    message: str = ""


@dataclasses.dataclass(frozen=True, eq=False)
class CalibrationResult:
    """The result of :func:`calibrate` (frozen).

    **Fields**

    - `params`: the calibrated parameter pytree; `free`: the :class:`FreeParameter` s;
      `values`: the unknowns y at the end (in the calibration's units, ``scale·value``).
    - `targets`: the targets; `computed`: their values at `params`; `errors`:
      computed − target; `residuals`: the weighted residuals w·error/tolerance; `cost`
      ½Σr².
    - `jacobian` (n_targets × n_free): ∂computed/∂y, the sensitivity matrix;
      `singular_values` of the weighted Jacobian with unit-normalised columns (largest
      first) and `null_directions` (rows: the right singular vectors, in the normalised
      coordinates, of the singular values below 1e-3 of the largest, plus one per missing
      rank when there are fewer targets than unknowns): combinations the targets cannot
      determine.
    - `covariance`, `std_errors`: the uncertainty of y propagated from the target
      tolerances, (JᵀWJ)⁺ with W = diag(w/tol)² — the pseudo-inverse over the directions
      the targets determine (singular values above 1e-3 of the largest); along
      `null_directions` the parameters are not determined at all, and `identified` is
      False for every unknown with a component above 1e-3 along one of them;
      `identifiability`: :func:`floodjax.solvers.identifiability` of the weighted Jacobian
      (collinearity index, collinear groups and which unknown to drop or fix).
      `residual_scale`: s = ‖r‖/√(n − p) when there are more targets than unknowns (the
      uncertainty from the residuals, :func:`floodjax.solvers.gauss_newton_covariance`:
      multiply `std_errors` by s), else NaN.
    - `active_bounds`: names of the free parameters that end on a bound.
    - `starts`: one :class:`StartResult` per start; `status` (SUCCESS, TARGET_LOST when
      no start found its targets or the best one ended where a target disappears,
      NEWTON_NOT_CONVERGED when the iteration budget ran out); `message`; `stats`
      (``n_starts``, ``iterations``, ``n_evaluations``, ``n_lost``, ``lost``, ``wall_time_s``,
      ``cpu_time_s``, ...).
    - `target_states`: the warm starts of the targets at the end (for re-location, e.g. by
      :func:`~floodjax.calibration.sensitivity.sensitivities`).
    """

    params: object
    free: tuple
    values: np.ndarray
    targets: tuple
    computed: np.ndarray
    errors: np.ndarray
    residuals: np.ndarray
    cost: float
    jacobian: np.ndarray
    singular_values: np.ndarray
    null_directions: np.ndarray
    covariance: np.ndarray
    std_errors: np.ndarray
    identified: np.ndarray
    identifiability: object
    residual_scale: float
    active_bounds: tuple
    starts: tuple
    status: Status
    message: str
    stats: dict
    target_states: tuple = ()

    @property
    def max_abs_error(self) -> float:
        return float(np.max(np.abs(self.errors))) if len(self.errors) else 0.0

    def summary(self) -> dict:
        """A JSON-ready summary (parameters, targets, sensitivity, uncertainty, starts)."""
        return {
            "status": self.status.name,
            "message": self.message,
            "free": [
                {"name": f.name, "label": f.display, "value": float(v), "scale": f.scale, "bounds": list(f.bounds),
                 "std_error": float(se), "identified": bool(idf), "at_bound": f.name in self.active_bounds}
                for f, v, se, idf in zip(self.free, self.values, self.std_errors, self.identified)
            ],
            "params": _params_dict(self.params),
            "targets": [
                {"label": t.name, "target": float(t.value), "tolerance": float(t.tolerance), "weight": float(t.weight),
                 "computed": float(c), "error": float(e), "units": t.units}
                for t, c, e in zip(self.targets, self.computed, self.errors)
            ],
            "cost": self.cost,
            "max_abs_error": self.max_abs_error,
            "sensitivity": {"rows": [t.name for t in self.targets], "columns": [f.display for f in self.free],
                            "jacobian": self.jacobian.tolist()},
            "singular_values": self.singular_values.tolist(),
            "collinearity_index": None if self.identifiability is None else self.identifiability.collinearity_index,
            "collinear_groups": [] if self.identifiability is None else [
                {"members": list(g.members), "index": g.index, "drop": g.drop} for g in self.identifiability.groups],
            "null_directions": self.null_directions.tolist(),
            "residual_scale": self.residual_scale,
            "starts": [
                {"start": s.start.tolist(), "end": s.end.tolist(), "cost": s.cost, "max_error": s.max_error,
                 "status": s.status.name, "iterations": s.iterations, "message": s.message}
                for s in self.starts
            ],
            "stats": self.stats,
        }

    def table(self) -> str:
        """A plain-text report: targets (target, computed, error) and parameters."""
        lines = [f"calibration: {self.status.name}" + (f" ({self.message})" if self.message else "")]
        lines.append(f"{'target':44s} {'paper':>10s} {'computed':>12s} {'error':>10s} {'tol':>8s}")
        for t, c, e in zip(self.targets, self.computed, self.errors):
            lines.append(f"{t.name[:44]:44s} {t.value:10.5g} {c:12.6g} {e:+10.3g} {t.tolerance:8.3g}")
        lines.append(f"{'parameter':20s} {'value':>12s} {'std error':>12s}")
        for f, v, se, idf in zip(self.free, self.values, self.std_errors, self.identified):
            b = " (at bound)" if f.name in self.active_bounds else ""
            u = "" if idf else " (not determined: see null_directions)"
            lines.append(f"{f.display[:20]:20s} {v:12.6g} {se:12.3g}{b}{u}")
        lines.append("singular values (weighted, normalised J): " + ", ".join(f"{s:.3g}" for s in self.singular_values))
        return "\n".join(lines)

    def save(self, path) -> str:
        """Write :meth:`summary` as JSON through :func:`floodjax.io.write_json`."""
        from ..io import write_json

        return str(write_json(path, {"format": "floodjax-calibration", "version": 1, **self.summary()}))


# --------------------------------------------------------------------------- programs
_PROGRAMS: dict = {}


def _program(ctx: Context, target: AbstractTarget, names: tuple, scales: np.ndarray):
    """The compiled ``(y, base, state, at_values) -> (∂v/∂y, (v, new_state, status))`` of
    a target (shared by targets of the same signature)."""
    key = (target.signature(), names, tuple(scales.tolist()), ctx.system.key)
    f = _PROGRAMS.get(key)
    if f is None:
        sc = jnp.asarray(scales)

        def value(y, base, state, at_values):
            params = ext.set_parameters(base, names, [y[i] / sc[i] for i in range(len(names))])
            v, new, st = target.evaluate(ctx, params, state, at_values)
            return v, (v, new, st)

        f = _PROGRAMS[key] = jax.jit(jax.jacfwd(value, has_aux=True))
    return f


class _Evaluator:
    """Evaluates every target at a trial point, from the warm starts of the last accepted
    point, with the Jacobian ∂v/∂y (host side; counts evaluations)."""

    def __init__(self, ctx, targets, free, base):
        self.ctx = ctx
        self.targets = targets
        self.names = tuple(f.name for f in free)
        self.scales = np.asarray([f.scale for f in free], np.float64)
        self.base = base
        self.progs = [_program(ctx, t, self.names, self.scales) for t in targets]
        self.n_evaluations = 0

    def params_at(self, y):
        return ext.set_parameters(self.base, self.names, [float(y[i] / self.scales[i]) for i in range(len(y))])

    def find(self, y):
        p = self.params_at(y)
        return [t.find(self.ctx, p) for t in self.targets]

    def __call__(self, y, states):
        """``(values, J, new_states, lost)`` with `lost` a list of (target index, reason)."""
        yj = jnp.asarray(y, jnp.float64)
        vals, rows, new, lost = [], [], [], []
        for k, (t, f, st) in enumerate(zip(self.targets, self.progs, states)):
            stj = {kk: jnp.asarray(vv) for kk, vv in st.items()}
            d, (v, ns, status) = f(yj, self.base, stj, jnp.asarray(t.at_values()))
            self.n_evaluations += 1
            s = Status(int(status))
            v = float(v)
            if s != Status.SUCCESS or not math.isfinite(v):
                lost.append((k, f"{t.name}: not re-located ({s.name})"))
            vals.append(v)
            rows.append(np.asarray(d, float))
            new.append({kk: np.asarray(vv) for kk, vv in ns.items()})
        # two targets of the same signature must stay distinct points
        for i in range(len(self.targets)):
            for j in range(i):
                if self.targets[i].signature() == self.targets[j].signature():
                    zi, zj = new[i]["z"], new[j]["z"]
                    if np.all(np.isfinite(zi)) and np.max(np.abs(zi - zj)) < 1e-7 * (1 + np.max(np.abs(zi))):
                        lost.append((i, f"{self.targets[i].name} and {self.targets[j].name} merged (the points annihilate)"))
        return np.asarray(vals), np.asarray(rows).reshape(len(self.targets), len(y)), new, lost


def _weights(targets):
    return np.asarray([t.weight / t.tolerance for t in targets], np.float64)


# ---------------------------------------------------------------------------- the LM
def _levenberg_marquardt(ev: _Evaluator, y0, states, free, constraints, options, *, progress=None, tag=""):
    """Projected, host-driven Levenberg–Marquardt (see the module docstring). Returns
    ``(y, values, J, states, status, iterations, message, lost_events)``."""
    lo = np.asarray([f.low for f in free])
    hi = np.asarray([f.high for f in free])
    typical = np.where(np.isfinite(hi - lo), (hi - lo) / 10.0, 1.0)
    targets = np.asarray([t.value for t in ev.targets])
    w = _weights(ev.targets)
    y = np.clip(np.asarray(y0, float), lo, hi)
    v, J, states, lost = ev(y, states)
    events = []
    if lost:
        return y, v, J, states, Status.TARGET_LOST, 0, "; ".join(m for _, m in lost), [(0, m) for _, m in lost]
    r = w * (v - targets)
    cost = 0.5 * float(r @ r)
    mu, nu = options.mu0, 2.0
    small_decreases = 0
    status, message = Status.NEWTON_NOT_CONVERGED, "the iteration budget ran out"
    last_lost = ""  # the message of the last rejection, when it was a lost target
    for it in range(1, options.max_iterations + 1):
        if cost <= options.cost_tol:
            status, message = Status.SUCCESS, "exact fit"
            break
        Jw = w[:, None] * J
        A = Jw.T @ Jw
        g = Jw.T @ r
        d = np.maximum(np.diag(A), 1e-12 * max(float(np.max(np.diag(A))), 1e-300))
        at_lo = (y <= lo) & (g > 0)
        at_hi = (y >= hi) & (g < 0)
        act = ~(at_lo | at_hi)
        if not np.any(act) or np.max(np.abs(g[act]) * np.sqrt(1.0 / d[act])) <= 1e-14 * max(math.sqrt(2 * cost), 1e-300):
            status, message = Status.SUCCESS, "the projected gradient vanishes"
            break
        step = np.zeros_like(y)
        Aa = A[np.ix_(act, act)] + mu * np.diag(d[act])
        step[act] = -np.linalg.solve(Aa, g[act])
        lim = options.max_relative_step * (np.abs(y) + typical)
        s = float(np.max(np.abs(step) / lim))
        if s > 1.0:
            step = step / s
        y_t = np.clip(y + step, lo, hi)
        for _ in range(20):
            if all(c.satisfied(ev.params_at(y_t)) for c in constraints):
                break
            step = 0.5 * step
            y_t = np.clip(y + step, lo, hi)
        else:
            mu, nu = mu * nu, 2.0 * nu
            continue
        dy = y_t - y
        pred = -(g @ dy) - 0.5 * dy @ A @ dy
        v_t, J_t, st_t, lost = ev(y_t, states)
        if lost:
            msg = "; ".join(m for _, m in lost)
            events.append((it, msg))
            last_lost = msg
            mu, nu = mu * nu, 2.0 * nu
            if mu > 1e12:
                status, message = Status.TARGET_LOST, f"stopped where a target disappears: {msg}"
                break
            continue
        r_t = w * (v_t - targets)
        cost_t = 0.5 * float(r_t @ r_t)
        if cost_t >= cost:
            last_lost = ""
        if cost_t < cost:
            rho = (cost - cost_t) / pred if pred > 0 else 1.0
            rel = (cost - cost_t) / max(cost, 1e-300)
            y, v, J, states, r = y_t, v_t, J_t, st_t, r_t
            cost = cost_t
            mu = mu * max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
            nu = 2.0
            small_decreases = small_decreases + 1 if rel < options.ftol else 0
            if progress is not None:
                progress(f"{tag}iteration {it}: cost {cost:.4g}, max |error|/tol {np.max(np.abs(r)):.4g}")
            if np.all(np.abs(dy) <= options.xtol * (np.abs(y) + 1.0)) or small_decreases >= 5:
                if last_lost:
                    status, message = Status.TARGET_LOST, f"the best point lies where a target disappears: {last_lost}"
                elif small_decreases >= 5:
                    status, message = Status.SUCCESS, "the cost stopped decreasing (ftol)"
                else:
                    status, message = Status.SUCCESS, "the last step was below xtol"
                break
        else:
            mu, nu = mu * nu, 2.0 * nu
            if mu > 1e12:
                status, message = Status.SUCCESS, "no further decrease possible (damping at its limit)"
                if last_lost:
                    status, message = Status.TARGET_LOST, f"stopped where a target disappears: {last_lost}"
                break
    return y, v, J, states, status, it, message, events


# -------------------------------------------------------------------------- analysis
def analyse(J, targets, y, free):
    """Singular values, null directions, covariance, standard errors, which unknowns the
    targets determine and the collinearity analysis, from the sensitivity matrix
    J = ∂v/∂y (see :class:`CalibrationResult`). The singular values and collinear groups
    are :func:`floodjax.solvers.identifiability` of the weighted J; the null directions
    (with those of the missing rank when there are fewer targets than unknowns) and the
    pseudo-inverse covariance come from the full SVD of the same column-normalised J."""
    from ..solvers import identifiability

    w = _weights(targets)
    Jw = w[:, None] * np.asarray(J, float)
    n, p = Jw.shape
    ident = identifiability(Jw, [f.display for f in free])
    norms = np.linalg.norm(Jw, axis=0)
    safe = np.where(norms > 0, norms, 1.0)
    _U, S, Vt = np.linalg.svd(Jw / safe, full_matrices=True)
    Sfull = np.zeros(p)
    Sfull[: len(S)] = S
    smax = Sfull[0] if p else 0.0
    null = Sfull <= 1e-3 * smax if smax > 0 else np.ones(p, bool)
    keep = ~null
    cov_n = (Vt[keep].T / Sfull[keep] ** 2) @ Vt[keep]
    cov = cov_n / np.outer(safe, safe)
    se = np.sqrt(np.abs(np.diag(cov)))
    se = np.where(norms > 0, se, np.inf)
    identified = ~np.any(np.abs(Vt[null]) > 1e-3, axis=0) & (norms > 0)
    return ident, Vt[null], cov, se, identified


def _design(free, k, seed):
    from scipy.stats import qmc

    lo = np.asarray([f.low for f in free])
    hi = np.asarray([f.high for f in free])
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        bad = [f.name for f in free if not (math.isfinite(f.low) and math.isfinite(f.high))]
        raise ValueError(f"a multi-start design needs finite bounds for every free parameter; unbounded: {bad}")
    m = max(1, math.ceil(math.log2(max(k, 2))))
    X = qmc.Sobol(len(free), scramble=True, seed=seed).random(2**m)[: k]
    return qmc.scale(X, lo, hi) if k else np.zeros((0, len(free)))


def calibrate(
    model,
    params,
    targets: Sequence[AbstractTarget],
    free: Sequence[FreeParameter],
    *,
    starts=1,
    constraints: Sequence[Constraint] = (),
    system=None,
    options: Optional[CalibrationOptions] = None,
    continuation_options=None,
    progress: Optional[Callable[[str], None]] = None,
    throw: bool = False,
) -> CalibrationResult:
    """Calibrate free parameters of `model` so that it reproduces `targets`.

    **Arguments**

    - `model`: a floodjax model (a forced flow or a map), or a
      :class:`~floodjax.continuation.system.MapSystem` (e.g. ``map_system(fn, n_state=2)``
      for a map function); `params`: its parameters (the fixed ones, and the free ones'
      values at the first start; a dict for a map function).
    - `targets`: :mod:`~floodjax.calibration.targets` objects (each with its value,
      tolerance, weight and the experiment's parameters `at`).
    - `free`: the :class:`FreeParameter` s (names of `params`' fields, bounds, scale).
    - `starts`: 1 (the given parameters), an integer k > 1 (the given parameters and k − 1
      Sobol points over the bounds) or an array (k, n_free) of starts in the calibration's
      units.
    - `constraints`: :class:`Constraint` s (e.g.
      :func:`~floodjax.calibration.paper.positive_water_stiffness`); starts violating one
      are skipped.
    - `system`: the map of a forced flow (default: the stroboscopic map with the
      continuation integrator, 60 fixed Dopri8 steps per period); `options`:
      :class:`CalibrationOptions`; `continuation_options`: for the branches and curves
      that find the targets (default ``ContinuationOptions(max_points=400)``).
    - `progress`: called with progress lines; `throw`: raise
      :class:`~floodjax.status.FloodjaxError` when the status is a failure.

    **Returns** a :class:`CalibrationResult`.

    **Raises** ``ValueError``/``TypeError`` for unknown names, a free parameter also fixed
    by a target's `at`, bad starts or options (before any compilation).
    """
    from ..continuation import map_system
    from ..continuation.system import MapSystem

    options = CalibrationOptions() if options is None else options
    if isinstance(model, MapSystem):
        if system is not None:
            raise ValueError("give the map either as model or as system=, not both")
        system, model = model, model.model
    if not isinstance(options, CalibrationOptions):
        raise TypeError(f"options must be CalibrationOptions, got {type(options).__name__}")
    targets = tuple(targets)
    free = tuple(free)
    if not targets:
        raise ValueError("give at least one target")
    if not free:
        raise ValueError("give at least one free parameter")
    for t in targets:
        if not isinstance(t, AbstractTarget):
            raise TypeError(f"targets must be calibration targets, got {type(t).__name__}")
    for f in free:
        if not isinstance(f, FreeParameter):
            raise TypeError(f"free must hold FreeParameter objects, got {type(f).__name__}")
    for c in constraints:
        if not isinstance(c, Constraint):
            raise TypeError(f"constraints must hold Constraint objects, got {type(c).__name__}")
    names = param_names(params)
    fnames = [f.name for f in free]
    if len(set(fnames)) != len(fnames):
        raise ValueError(f"free parameters must be distinct, got {fnames}")
    for f in free:
        if f.name not in names:
            raise ValueError(f"unknown free parameter {f.name!r}; known parameters: {', '.join(names)}")
    for t in targets:
        t.check_names(names)
        clash = [f.name for f in free if f.name in t.at]
        if clash:
            raise ValueError(f"target {t.name!r} fixes the free parameter(s) {clash} in at")
    if model is not None:
        model.validate(params)
    y_given = np.asarray([param_value(params, f.name) * f.scale for f in free])
    if isinstance(starts, (int, np.integer)) and not isinstance(starts, bool):
        if starts < 1:
            raise ValueError(f"starts must be >= 1, got {starts}")
        Y0 = np.vstack([y_given[None, :], _design(free, int(starts) - 1, options.seed)]) if starts > 1 else y_given[None, :]
    else:
        Y0 = np.asarray(starts, float)
        if Y0.ndim != 2 or Y0.shape[1] != len(free) or not np.all(np.isfinite(Y0)):
            raise ValueError(f"starts must be an integer or a finite array of shape (k, {len(free)}), got {np.shape(starts)}")
    system = map_system(model if system is None else system)
    ctx = Context(model, system, options=continuation_options, warmup=options.warmup)
    t_wall, t_cpu = time.perf_counter(), time.process_time()
    ev = _Evaluator(ctx, targets, free, params)
    results, lost_all = [], []
    best = None
    total_it = 0
    for k, y0 in enumerate(Y0):
        tag = f"start {k + 1}/{len(Y0)}: " if len(Y0) > 1 else ""
        y0 = np.clip(y0, [f.low for f in free], [f.high for f in free])
        p0 = ev.params_at(y0)
        bad = [c.description for c in constraints if not c.satisfied(p0)]
        if bad:
            results.append(StartResult(y0, y0, math.inf, math.inf, Status.TARGET_LOST, 0, "violates " + "; ".join(bad)))
            continue
        try:
            if model is not None:
                model.validate(p0)
        except ValueError as e:
            results.append(StartResult(y0, y0, math.inf, math.inf, Status.TARGET_LOST, 0, str(e)))
            continue
        if progress is not None:
            progress(f"{tag}finding the targets at " + ", ".join(f"{f.display} = {v:.5g}" for f, v in zip(free, y0)))
        try:
            states = ev.find(y0)
        except TargetNotFound as e:
            results.append(StartResult(y0, y0, math.inf, math.inf, Status.TARGET_LOST, 0, str(e)))
            if progress is not None:
                progress(f"{tag}{e}")
            continue
        y, v, J, states, st, its, msg, events = _levenberg_marquardt(
            ev, y0, states, free, constraints, options, progress=progress, tag=tag
        )
        total_it += its
        lost_all += [(k, i, m) for i, m in events]
        err = v - np.asarray([t.value for t in targets])
        r = _weights(targets) * err
        cost = 0.5 * float(r @ r) if np.all(np.isfinite(r)) else math.inf
        results.append(StartResult(y0, y, cost, float(np.max(np.abs(err) / [t.tolerance for t in targets])), st, its, msg))
        if progress is not None:
            progress(f"{tag}{st.name}: cost {cost:.4g} ({msg})")
        if np.isfinite(cost) and (best is None or cost < best[0]):
            best = (cost, y, v, J, states, st, msg)
    stats = {
        "n_starts": len(Y0),
        "n_found": sum(1 for s in results if np.isfinite(s.cost)),
        "iterations": total_it,
        "n_evaluations": ev.n_evaluations,
        "n_lost": len(lost_all),
        "lost": [{"start": k, "iteration": i, "message": m} for k, i, m in lost_all],
        "wall_time_s": time.perf_counter() - t_wall,
        "cpu_time_s": time.process_time() - t_cpu,
    }
    if best is None:
        msg = "no start found all targets: " + "; ".join(s.message for s in results if s.message)
        if throw:
            raise FloodjaxError(Status.TARGET_LOST, "calibrate: " + msg)
        nan = np.full(len(targets), np.nan)
        p = len(free)
        return CalibrationResult(
            params=params, free=free, values=y_given, targets=targets, computed=nan, errors=nan, residuals=nan,
            cost=math.inf, jacobian=np.full((len(targets), p), np.nan), singular_values=np.full(min(len(targets), p), np.nan),
            null_directions=np.zeros((0, p)), covariance=np.full((p, p), np.nan), std_errors=np.full(p, np.nan),
            identified=np.zeros(p, bool), identifiability=None,
            residual_scale=math.nan, active_bounds=(), starts=tuple(results), status=Status.TARGET_LOST, message=msg,
            stats=stats,
        )
    cost, y, v, J, states, st, msg = best
    err = v - np.asarray([t.value for t in targets])
    ident, null, cov, se, idf = analyse(J, targets, y, free)
    n, p = len(targets), len(free)
    r = _weights(targets) * err
    rs = math.nan
    if n > p:
        from ..solvers import gauss_newton_covariance

        rs = gauss_newton_covariance(_weights(targets)[:, None] * J, r)[2]
    active = tuple(f.name for f, yi in zip(free, y) if yi <= f.low or yi >= f.high)
    if throw and st not in (Status.SUCCESS,):
        raise FloodjaxError(st, f"calibrate: {msg}")
    return CalibrationResult(
        params=ev.params_at(y), free=free, values=y, targets=targets, computed=v, errors=err, residuals=r, cost=cost,
        jacobian=J, singular_values=ident.singular_values, null_directions=null, covariance=cov, std_errors=se,
        identified=idf, identifiability=ident, residual_scale=rs,
        active_bounds=active, starts=tuple(results), status=st, message=msg, stats=stats, target_states=tuple(states),
    )


def _params_dict(params) -> dict:
    if isinstance(params, dict):
        return {k: float(v) for k, v in params.items()}
    return params.to_dict()


__all__ = [
    "CalibrationOptions",
    "CalibrationResult",
    "Constraint",
    "FreeParameter",
    "StartResult",
    "analyse",
    "calibrate",
]
