"""Integration of floodjax flow models with diffrax.

Everything runs in float64. :class:`IntegratorOptions` holds the solver settings; the
default is diffrax's 8th-order Dormand–Prince method (``Dopri8``) with adaptive steps at
``rtol = atol = 1e-10``. Setting ``steps_per_period`` switches to fixed steps tied to the
forcing period (every step boundary falls on the same phase of the forcing, so batched
lanes share one step sequence and the numerical Poincaré map is an exactly smooth
function of the state and the parameters).

Two execution paths share these options:

- :func:`simulate` (time series, saved or dense output) calls ``diffrax.diffeqsolve``,
  except for fixed steps saved at evenly spaced step boundaries (the default ``ts`` when
  the step count is a multiple of ``n_save - 1``), which run the fused kernel (the same
  tableau; ``solution`` is then None);
- final-state solves (:func:`integrate`: Poincaré maps, Newton, continuation, scans) use
  floodjax's *fused* Runge–Kutta kernels (:func:`fixed_step_solve`,
  :func:`adaptive_step_solve`): the same diffrax Butcher tableau with the stages unrolled
  so XLA fuses them. On XLA:CPU diffrax's generic stage loop costs ~10 µs per Dopri8 step
  of the 4-state flooded ship, the fused kernel ~1.6 µs; set ``fused=False`` to use
  ``diffeqsolve`` there too (tests check the two agree).

Derivatives through the solver are "discretise-then-differentiate": JAX differentiates
the solver's own arithmetic (diffrax stops gradients through the step-size controller),
so a Jacobian is the exact derivative of the numerical map. The default adjoint is
``diffrax.ForwardMode`` (forward-mode autodiff, the efficient choice for 4×4 monodromy
matrices and for least-squares Jacobians with few parameters); pass
``adjoint=diffrax.RecursiveCheckpointAdjoint()`` for reverse mode (``jax.grad``).
"""

from __future__ import annotations

import functools
import math
import operator
import sys
import warnings
from typing import TYPE_CHECKING, NamedTuple, Optional

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .compilation_cache import persistent_filter_jit
from .models.base import AbstractFlowModel, AbstractParams, float64_array, params_are_concrete
from .status import FloodjaxWarning, Status, raise_if_failed

if TYPE_CHECKING:
    import diffrax


def _diffrax():
    """diffrax, imported on first use: the default options (:class:`IntegratorOptions`
    with Dopri8 and the fused kernels) never need it, and importing it costs about 0.4 s
    of every command. Any solve through ``diffrax.diffeqsolve`` imports it here."""
    import diffrax

    return diffrax


def _is_default(obj, cls_name: str) -> bool:
    """True for None and for diffrax's ``cls_name()`` with its default settings (which
    :class:`IntegratorOptions` stores as None: equal options whichever way they were
    spelt). A diffrax object exists only once diffrax is imported, so this never imports
    it."""
    if obj is None:
        return True
    dfx = sys.modules.get("diffrax")
    if dfx is None:
        return False
    cls = getattr(dfx, cls_name)
    return type(obj) is cls and bool(obj == cls())


class IntegratorOptions(eqx.Module):
    """Settings of the ODE solver (immutable; checked on construction).

    **Fields**

    - `solver`: a diffrax solver (default ``diffrax.Dopri8()``; None also means it). The
      default is held as None and resolved on first read of ``options.solver``, so the
      fused kernels of the default options run from floodjax's copy of the Dopri8 tableau
      (:attr:`tableau`) without importing diffrax.
    - `rtol`, `atol`: tolerances of the adaptive controller.
    - `max_steps`: the step budget of one solve.
    - `steps_per_period`: if given, fixed steps of length (forcing period)/steps_per_period
      (for autonomous models: steps per unit time); the tolerances are then unused.
    - `dt0`: initial step for the adaptive controller (``None``: chosen by diffrax).
    - `adjoint`: how to differentiate through ``diffrax.diffeqsolve`` (default
      ``diffrax.ForwardMode()``; None also means it, resolved like `solver`).
    - `fused`: for final-state solves (Poincaré maps, Newton, continuation) use floodjax's
      fused Runge–Kutta kernels over the diffrax solver's tableau (default True; about 5×
      less overhead per step than ``diffeqsolve`` on XLA:CPU). The adaptive fused kernel
      supports forward-mode differentiation (``jax.jacfwd``, ``jax.jvp``); for reverse
      mode (``jax.grad``) set ``fused=False`` and a reverse-mode ``adjoint``, or use fixed
      steps (the fixed-step kernel supports both modes). ``simulate`` uses
      ``diffrax.diffeqsolve`` except for fixed steps saved on step boundaries. The fused adaptive steps are at most
      (forcing period) × :data:`ADAPTIVE_H_MAX_FRACTION` (T/32), so monodromy matrices
      are right at unforced equilibria too (:func:`adaptive_step_solve`).
    - `rolled`: with `fused`, run the Runge–Kutta stages of each step in a loop instead of
      unrolled (:func:`rk_step`, ``rolled=True``): the same arithmetic up to the order of
      summation (~1e-15 per step), several times less to trace and compile, about 2.4×
      the run time per step on XLA:CPU. For short jobs where compilation dominates (the
      ``floodjax orbit`` command uses it); default False.
    """

    _solver: Optional["diffrax.AbstractSolver"]
    rtol: float
    atol: float
    max_steps: int
    steps_per_period: Optional[int]
    dt0: Optional[float]
    _adjoint: Optional["diffrax.AbstractAdjoint"]
    fused: bool
    rolled: bool

    def __init__(
        self,
        solver: Optional["diffrax.AbstractSolver"] = None,
        rtol: float = 1e-10,
        atol: float = 1e-10,
        max_steps: int = 200_000,
        steps_per_period: Optional[int] = None,
        dt0: Optional[float] = None,
        adjoint: Optional["diffrax.AbstractAdjoint"] = None,
        fused: bool = True,
        rolled: bool = False,
    ):
        self._solver = None if _is_default(solver, "Dopri8") else solver
        self.rtol = rtol
        self.atol = atol
        self.max_steps = max_steps
        self.steps_per_period = steps_per_period
        self.dt0 = dt0
        self._adjoint = None if _is_default(adjoint, "ForwardMode") else adjoint
        self.fused = fused
        self.rolled = rolled

    def __check_init__(self):
        dfx = sys.modules.get("diffrax")  # a diffrax object exists only once diffrax is imported
        if self._solver is not None and not (dfx is not None and isinstance(self._solver, dfx.AbstractSolver)):
            raise TypeError(f"solver must be a diffrax solver, got {type(self._solver).__name__}")
        if self._adjoint is not None and not (dfx is not None and isinstance(self._adjoint, dfx.AbstractAdjoint)):
            raise TypeError(f"adjoint must be a diffrax adjoint, got {type(self._adjoint).__name__}")
        for name in ("rtol", "atol"):
            v = getattr(self, name)
            # a tolerance of 1 or more (in state units for atol) controls nothing: the
            # solver would take huge steps and report success on garbage
            if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v) and 0 < v < 1):
                raise ValueError(f"{name} must be a number in (0, 1), got {v!r}")
        if not (isinstance(self.max_steps, int) and self.max_steps >= 1):
            raise ValueError(f"max_steps must be an integer >= 1, got {self.max_steps!r}")
        if self.steps_per_period is not None and not (
            isinstance(self.steps_per_period, int) and self.steps_per_period >= 1
        ):
            raise ValueError(
                f"steps_per_period must be None or an integer >= 1, got {self.steps_per_period!r}"
            )
        for name in ("fused", "rolled"):
            if not isinstance(getattr(self, name), bool):
                raise TypeError(f"{name} must be a bool, got {getattr(self, name)!r}")
        if self.dt0 is not None and not (isinstance(self.dt0, (int, float)) and 0 < self.dt0 < math.inf):
            raise ValueError(f"dt0 must be None or a finite number > 0, got {self.dt0!r}")

    @property
    def fixed(self) -> bool:
        return self.steps_per_period is not None

    @property
    def solver(self) -> "diffrax.AbstractSolver":
        """The diffrax solver (``diffrax.Dopri8()`` by default: reading it imports diffrax)."""
        return _diffrax().Dopri8() if self._solver is None else self._solver

    @property
    def adjoint(self) -> "diffrax.AbstractAdjoint":
        """The diffrax adjoint (``diffrax.ForwardMode()`` by default: reading it imports diffrax)."""
        return _diffrax().ForwardMode() if self._adjoint is None else self._adjoint

    @property
    def forward_mode(self) -> bool:
        """True when the adjoint is forward mode (the default), without importing diffrax."""
        return self._adjoint is None or isinstance(self._adjoint, _diffrax().ForwardMode)

    @property
    def tableau(self) -> Optional[_Tableau]:
        """The solver's Butcher tableau (:func:`explicit_tableau`; the default Dopri8's from
        floodjax's own copy, without importing diffrax), None for a solver without one."""
        return DOPRI8_TABLEAU if self._solver is None else explicit_tableau(self._solver)

    def replace(self, **changes) -> "IntegratorOptions":
        """A copy with the named fields changed (``TypeError`` for an unknown name)."""
        kw = dict(solver=self._solver, rtol=self.rtol, atol=self.atol, max_steps=self.max_steps,
                  steps_per_period=self.steps_per_period, dt0=self.dt0, adjoint=self._adjoint, fused=self.fused,
                  rolled=self.rolled)
        unknown = sorted(set(changes) - set(kw))
        if unknown:
            raise TypeError(f"IntegratorOptions has no field(s) {', '.join(unknown)}; fields are {', '.join(kw)}")
        kw.update(changes)
        return IntegratorOptions(**kw)


DEFAULT_OPTIONS = IntegratorOptions()


#: largest |t0| [s] accepted for a section phase or a start time: beyond it, float64 no
#: longer resolves a forcing period to 1e-10 s (t0 + T would round)
MAX_ABS_T0 = 1e6


def check_time(value, name: str = "t0", *, bounded: bool = True):
    """Check a concrete start time / section phase: a real finite number with
    |value| <= :data:`MAX_ABS_T0` (only finite when not `bounded`; a traced value under
    ``jit`` is passed through).

    **Raises** ``TypeError`` for a non-number, ``ValueError`` for NaN, ±inf or a value
    too large for float64 to resolve the forcing period."""
    if isinstance(value, jax.core.Tracer):
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating, np.ndarray, jax.Array)):
        raise TypeError(f"{name} must be a number [s], got {type(value).__name__}")
    a = np.asarray(value)
    if a.dtype.kind not in "iuf":
        raise TypeError(f"{name} must be a real number [s], got dtype {a.dtype}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if bounded and not np.all(np.abs(a) <= MAX_ABS_T0):
        raise ValueError(f"{name} must be finite with |{name}| <= {MAX_ABS_T0:g} s, got {value!r}")
    return value


def forcing_period(model: AbstractFlowModel, params: AbstractParams):
    """2π/Ω for a forced model; raises ``ValueError`` for an autonomous one."""
    omega = model.forcing_frequency(params)
    if omega is None:
        raise ValueError(
            f"{type(model).__name__} is autonomous: it has no forcing period (give t1, not "
            "n_periods, and use a map model or a Poincaré section of your own)"
        )
    return 2.0 * jnp.pi / omega


def _term(model: AbstractFlowModel) -> "diffrax.ODETerm":
    return _diffrax().ODETerm(lambda t, y, args: model.vector_field(t, y, args))


def diffrax_status(result, y) -> jnp.ndarray:
    """floodjax :class:`Status` (int32 array) from a diffrax result and the final state."""
    diffrax = _diffrax()
    ok = result == diffrax.RESULTS.successful
    maxs = result == diffrax.RESULTS.max_steps_reached
    st = jnp.where(ok, Status.SUCCESS, jnp.where(maxs, Status.MAX_STEPS_REACHED, Status.INTEGRATION_FAILED))
    finite = jnp.all(jnp.isfinite(y))
    st = jnp.where((st == Status.SUCCESS) & ~finite, Status.NONFINITE, st)
    return st.astype(jnp.int32)


class _Tableau(NamedTuple):
    c: tuple
    a: tuple
    b: tuple
    b_error: Optional[tuple] = None
    error_order: Optional[float] = None


def explicit_tableau(solver) -> Optional[_Tableau]:
    """The Butcher tableau of an explicit diffrax Runge–Kutta solver, as Python floats
    (``None`` for solvers without one: implicit, SDE or non-RK solvers)."""
    tab = getattr(solver, "tableau", None)
    if tab is None or getattr(tab, "implicit", False):
        return None
    c = (0.0,) + tuple(float(x) for x in np.asarray(tab.c))
    a = tuple(tuple(float(x) for x in np.asarray(row)) for row in tab.a_lower)
    b = tuple(float(x) for x in np.asarray(tab.b_sol))
    if len(a) + 1 != len(b) or len(c) != len(b):
        return None
    b_err = getattr(tab, "b_error", None)
    b_err = None if b_err is None else tuple(float(x) for x in np.asarray(b_err))
    if b_err is not None and len(b_err) != len(b):
        b_err = None
    try:
        order = solver.error_order(None)
    except Exception:  # pragma: no cover - solvers without an error order
        order = None
    return _Tableau(c, a, b, b_err, None if order is None else float(order))


from . import _tableaux  # noqa: E402  (after _Tableau)

#: the default solver's tableau (diffrax's ``Dopri8``, floodjax's copy: no diffrax import)
DOPRI8_TABLEAU = _Tableau(_tableaux.DOPRI8_C, _tableaux.DOPRI8_A, _tableaux.DOPRI8_B, _tableaux.DOPRI8_B_ERROR,
                          _tableaux.DOPRI8_ERROR_ORDER)
#: diffrax's ``Dopri5`` tableau (floodjax's copy: the fixed-step decay fits' default)
DOPRI5_TABLEAU = _Tableau(_tableaux.DOPRI5_C, _tableaux.DOPRI5_A, _tableaux.DOPRI5_B, _tableaux.DOPRI5_B_ERROR,
                          _tableaux.DOPRI5_ERROR_ORDER)


def used_stages(tab: _Tableau) -> int:
    """Stages that contribute to the solution (trailing stages with b = 0 only serve the
    embedded error estimate of the adaptive method)."""
    return max(i for i, b in enumerate(tab.b) if b != 0.0) + 1


def _lin_comb(coeffs, ks):
    """Σ c_j k_j over pytrees (zero coefficients skipped; ``None`` if all are zero)."""
    pairs = [(c, k) for c, k in zip(coeffs, ks) if c != 0.0]
    if not pairs:
        return None
    return jax.tree_util.tree_map(
        lambda *xs: functools.reduce(operator.add, [c * x for (c, _), x in zip(pairs, xs)]),
        *[k for _, k in pairs],
    )


def rk_step(
    f, t, y, h, args, tab: _Tableau, *, with_error: bool = False, stage_barrier=None, stage_args=None, rolled: bool = False
):
    """One explicit Runge–Kutta step of ``y' = f(t, y, args)`` with the stages unrolled.

    Written out in Python so XLA fuses each stage into a few kernels: on XLA:CPU this costs
    about a tenth of diffrax's generic stage loop per step (measured on the flooded-ship
    model: 48 µs vs 0.5 ms for 30 Dopri8 steps), which is what makes continuation and
    Lyapunov scans fast. Zero tableau entries are skipped, and without `with_error` so are
    trailing stages that only feed the error estimate. `y` may be any pytree; `t` and `h`
    may be arrays that broadcast against every leaf (lanes with their own step sizes).

    - `with_error`: also return the embedded error estimate ``h Σ b_err,j k_j``.
    - `stage_barrier`: a traced boolean that is True at run time (``None``: off). Each stage
      input y + h Σ a_ij k_j is then computed inside a ``lax.cond`` on it, so XLA
      materialises it once instead of fusing the linear combination into the vector-field
      kernel, where it would be recomputed for every output row (and, with more than about
      six operands, not vectorised by XLA:CPU). Measured on the flooded ship with 4 tangent
      vectors (256 lanes): 1.5–2.4× faster steps. The result does not depend on it.
    - `stage_args`: per-stage time arguments replacing ``t + c_i h`` (e.g. tabulated forcing).
    - `rolled`: run the stages in a ``lax.fori_loop`` over the tableau (as arrays) instead
      of unrolling them: the same arithmetic up to the order of summation (~1e-15), about
      ten times less to compile and about twice the run time. For programs that
      differentiate the step to high order (the continuation engine) and for short jobs
      (``IntegratorOptions(rolled=True)``), where compile time dominates. `y` must then be
      an array.
    """
    if rolled:
        if stage_barrier is not None or stage_args is not None:
            raise ValueError("rk_step(rolled=True) supports neither stage_barrier nor stage_args")
        return _rk_step_rolled(f, t, y, h, args, tab, with_error=with_error)
    s = len(tab.b) if with_error else used_stages(tab)

    def combine(coeffs, y, ks):
        def fn(y, *kk):
            inc = _lin_comb(coeffs, kk)
            return jax.tree_util.tree_map(lambda a, b: a + h * b, y, inc)

        if stage_barrier is None:
            return fn(y, *ks)
        return jax.lax.cond(stage_barrier, fn, lambda y, *kk: y, y, *ks)

    def targ(i):
        return (t + tab.c[i] * h if i else t) if stage_args is None else stage_args[i]

    def nonzero(weights, ks):
        nz = [(c, k) for c, k in zip(weights, ks) if c != 0.0]
        return tuple(c for c, _ in nz), [k for _, k in nz]

    ks = [f(targ(0), y, args)]
    for i in range(1, s):
        coeffs, kk = nonzero(tab.a[i - 1], ks)
        ks.append(f(targ(i), combine(coeffs, y, kk) if coeffs else y, args))
    coeffs, kk = nonzero(tab.b[:s], ks)
    y1 = combine(coeffs, y, kk)
    if with_error:
        err = _lin_comb(tab.b_error, ks)
        return y1, jax.tree_util.tree_map(lambda e: h * e, err)
    return y1


def _rk_step_rolled(f, t, y, h, args, tab: _Tableau, *, with_error: bool = False):
    """One explicit Runge–Kutta step with the stages in a ``lax.fori_loop`` (see
    :func:`rk_step`, ``rolled=True``): K_i = f(t + c_i h, y + h Σ_j a_ij K_j), then
    y + h Σ_i b_i K_i, with the tableau as arrays (trailing error-only stages dropped
    unless `with_error`: then also ``h Σ_i b_err,i K_i``)."""
    s = len(tab.b) if with_error else used_stages(tab)
    A = np.zeros((s, s))
    for i, row in enumerate(tab.a[: s - 1]):
        A[i + 1, : len(row)] = row
    Aj = jnp.asarray(A)
    bj = jnp.asarray(np.asarray(tab.b[:s]))
    cj = jnp.asarray(np.asarray(tab.c[:s]))

    def stage(i, K):
        yi = y + h * jnp.tensordot(Aj[i], K, axes=1)
        return K.at[i].set(f(t + cj[i] * h, yi, args))

    K = jax.lax.fori_loop(0, s, stage, jnp.zeros((s,) + jnp.shape(y), jnp.result_type(y)))
    y1 = y + h * jnp.tensordot(bj, K, axes=1)
    if with_error:
        return y1, h * jnp.tensordot(jnp.asarray(np.asarray(tab.b_error[:s])), K, axes=1)
    return y1


class Switch(NamedTuple):
    """A switching surface g(u) = 0 across which a vector field jumps, for
    :func:`fixed_step_solve` (built from a model by :func:`model_switch`).

    **Fields**

    - `g`: ``g(u, args) -> scalar``, the switching function (smooth near the surface).
    - `field_on_side`: ``field_on_side(t, u, args, side) -> du/dt``, the smooth extension
      of the field of the side ``side`` (a traced bool: True for g > 0) to states near the
      surface on either side.
    """

    g: object
    field_on_side: object


def model_switch(model: AbstractFlowModel, u, params) -> Optional[Switch]:
    """The :class:`Switch` of a model that declares a switching surface
    (:meth:`~floodjax.models.base.AbstractFlowModel.switching_function` returns a value),
    ``None`` for a model with a continuous field (decided when tracing: nothing is
    computed, and the solve is the same program as without the hook)."""
    if model.switching_function(u, params) is None:
        return None
    return Switch(model.switching_function, model.vector_field_on_side)


#: Newton iterations that locate a switch inside a step (:func:`fixed_step_solve`): a fixed
#: count, so the located step is a smooth traceable function of the state. Each contracts
#: the error of the crossing time by O(h^p) (p the method's order), the same for its
#: derivatives: 3 reach round-off at the step sizes continuation uses (tests/test_event_switch.py).
SWITCH_NEWTON_ITERATIONS = 3


def _switch_step(sw: Switch, t, y, h, args, tab: _Tableau, rolled: bool):
    """One fixed step of length `h` that locates a crossing of ``sw.g = 0`` (see
    :func:`fixed_step_solve`)."""
    g0 = sw.g(y, args)
    side0 = g0 > 0

    def f0(tt, yy, a):
        return sw.field_on_side(tt, yy, a, side0)

    def f1(tt, yy, a):
        return sw.field_on_side(tt, yy, a, ~side0)

    y1 = rk_step(f0, t, y, h, args, tab, rolled=rolled)
    g1 = sw.g(y1, args)

    def crossing(y1):
        # Newton on G(τ) = g(Φ_τ(y)) with G'(τ) ≈ ∇g · f(Φ_τ(y)) (exact to O(τ^p)), from
        # the secant of the whole step; the sub-steps with their stages in a loop (rolled:
        # unrolled, the five steps of this branch and their derivatives take minutes to
        # compile for Dopri8)
        def newton(_, tau):
            yt = rk_step(f0, t, y, tau, args, tab, rolled=True)
            gt, dg = jax.jvp(lambda u: sw.g(u, args), (yt,), (f0(t + tau, yt, args),))
            return jnp.clip(tau - gt / jnp.where(dg == 0, 1.0, dg), 0.0, h)

        tau = h * jnp.clip(g0 / jnp.where(g0 == g1, 1.0, g0 - g1), 0.0, 1.0)
        tau = jax.lax.fori_loop(0, SWITCH_NEWTON_ITERATIONS, newton, tau)
        yc = rk_step(f0, t, y, tau, args, tab, rolled=True)
        return rk_step(f1, t + tau, yc, h - tau, args, tab, rolled=True)

    return jax.lax.cond(side0 != (g1 > 0), crossing, lambda y1: y1, y1)


def fixed_step_solve(
    f, t0, t1, y0, args, n_steps: int, tab: _Tableau, *, rolled: bool = False, switch: Optional[Switch] = None
):
    """Integrate ``y' = f(t, y, args)`` from t0 to t1 in ``n_steps`` equal steps; return y(t1).

    Pure and traceable (``lax.scan``); forward- and reverse-mode differentiable. The step
    boundaries are ``t0 + k (t1 − t0)/n_steps``. `rolled`: the stages of each step in a
    loop (:func:`rk_step`, ``rolled=True``).

    `switch` (a :class:`Switch`, from :func:`model_switch`; ``None``: a continuous field,
    the plain steps): the field jumps where g(y) = 0 changes sign. Every step then
    integrates the smooth extension of the field of the side it starts on
    (``switch.field_on_side``, side g(y0) > 0), and a step whose end state has the other
    sign of g is redone (``lax.cond``: a step that crosses nothing costs one step) as two
    sub-steps of the same method: the first of length τ, ending on the surface, τ from
    :data:`SWITCH_NEWTON_ITERATIONS` Newton iterations on g(step(y0, τ)) = 0 started from
    the secant of the whole step; the second of length h − τ with the field of the other
    side. Each sub-step sees a smooth field, so the map keeps the method's order across
    the switch (without the event it is first order there: a stage on the wrong side
    contributes an O(1) error of its field times h), and the derivatives of the located τ
    (the implicit function theorem through the fixed Newton count) give forward- and
    reverse-mode derivatives the saltation term S = I + (f⁺ − f⁻) ∇gᵀ / (∇g · f⁻) of the
    flow's Jacobian (Aizerman & Gantmacher 1958; Müller 1995, *Int. J. Non-Linear Mech.*
    30, 611; Leine & Nijmeijer 2004, *Dynamics and Bifurcations of Non-Smooth Mechanical
    Systems*, §2.5) without any model code for it. A crossing step costs about
    :data:`SWITCH_NEWTON_ITERATIONS` + 3 steps. Not detected: a step that crosses the
    surface twice (a grazing pass within one step: it is integrated with the extension of
    the start side's field, an error that vanishes with the time spent across), and, under
    ``vmap`` over states, the ``lax.cond`` becomes a select that runs both branches.
    """
    h = (t1 - t0) / n_steps

    if switch is None:
        def body(y, k):
            return rk_step(f, t0 + k * h, y, h, args, tab, rolled=rolled), None
    else:
        def body(y, k):
            return _switch_step(switch, t0 + k * h, y, h, args, tab, rolled), None

    y1, _ = jax.lax.scan(body, y0, jnp.arange(n_steps, dtype=jnp.float64))
    return y1


def adaptive_step_solve(
    f,
    t0,
    t1,
    y0,
    args,
    tab: _Tableau,
    *,
    rtol: float,
    atol: float,
    max_steps: int,
    dt0=None,
    h_max=None,
    safety: float = 0.9,
    factor_min: float = 0.2,
    factor_max: float = 10.0,
    rolled: bool = False,
):
    """Integrate from t0 to t1 with the fused stages and adaptive steps; return
    ``(y(t1), status, n_steps)``.

    Error control as in Hairer, Nørsett & Wanner (*Solving ODEs I*, 2nd ed., §II.4,
    "Automatic step size control"): the embedded error estimate of the tableau, the RMS
    norm of ``err / (atol + rtol·max(|y0|, |y1|))``, acceptance when it is ≤ 1, and the
    step factor ``safety · err^(−1/q)`` (q the error order) clipped to
    [factor_min, factor_max] (after a rejection, at most `safety`), and every step at most
    `h_max` (HNW's h_max). The step-size decisions are excluded from differentiation
    (``lax.stop_gradient``), so forward-mode derivatives are the exact derivatives of the
    numerical map for its step sequence, as with diffrax's controllers. Only the final
    state is kept (this is the Poincaré map's kernel: no dense output).

    Why `h_max` matters: the error estimate measures the error of the *state* only. Where
    it vanishes (an exact equilibrium with no forcing, a state the field leaves constant)
    the factor stays at `factor_max` and without a cap the step grows to the whole
    interval: the state is still exact, but its derivative (the monodromy matrix that
    ``jax.jacfwd`` computes through the solve, hence Floquet multipliers and Newton steps)
    is the derivative of a handful of huge steps and can be wrong by orders of magnitude.
    :func:`integrate` therefore caps the step at :data:`ADAPTIVE_H_MAX_FRACTION` of the
    forcing period for a forced model.

    **Arguments** (besides the field `f`, `t0`, `t1` [s], `y0`, `args`, the tableau `tab`)

    - `rtol`, `atol`, `max_steps`, `dt0`: as in :class:`IntegratorOptions`.
    - `h_max`: the largest step [s] (``None``: |t1 − t0|).
    - `safety`, `factor_min`, `factor_max`: HNW's fac, facmin, facmax.
    - `rolled`: the stages of each step in a loop (:func:`rk_step`, ``rolled=True``).

    **Returns** ``(y1, status, n_steps)``. Statuses: SUCCESS; MAX_STEPS_REACHED;
    INTEGRATION_FAILED (step underflow); NONFINITE, at once, for the first step whose
    result or error estimate is not finite (the field returned NaN/inf, e.g. the state
    left the model's valid range): the solve stops there (``y1`` is the last finite
    state) instead of shrinking the step until `max_steps`.
    """
    if tab.b_error is None or tab.error_order is None:
        raise ValueError("adaptive steps need a solver with an embedded error estimate")
    q = tab.error_order
    span = t1 - t0
    if dt0 is None:
        # initial step: Hairer, Nørsett & Wanner's first guess 0.01·‖y0‖/‖f(t0, y0)‖ (scaled)
        sc = atol + rtol * jnp.abs(y0)
        d0 = jnp.sqrt(jnp.mean((y0 / sc) ** 2))
        d1 = jnp.sqrt(jnp.mean((f(t0, y0, args) / sc) ** 2))
        h0 = jnp.where((d0 > 1e-5) & (d1 > 1e-5), 0.01 * d0 / jnp.maximum(d1, 1e-300), 1e-6 * jnp.abs(span))
        h0 = jax.lax.stop_gradient(jnp.clip(h0, 1e-12 * jnp.abs(span), jnp.abs(span)))
    else:
        h0 = jnp.minimum(jnp.asarray(dt0, dtype=jnp.float64), span)
    hmax = jnp.abs(span) if h_max is None else jax.lax.stop_gradient(jnp.asarray(h_max, dtype=jnp.float64))
    h0 = jnp.minimum(jnp.asarray(h0, dtype=jnp.float64), hmax)

    def cond(c):
        t, y, h, n, status = c
        return (status == -1) & (n < max_steps)

    def body(c):
        t, y, h, n, status = c
        h_try = jnp.minimum(h, t1 - t)
        last = h >= t1 - t
        y1, err = rk_step(f, t, y, h_try, args, tab, with_error=True, rolled=rolled)
        # the controller sees primal values only: no tangent of the norm is formed (its
        # sqrt at an exact zero error would have an infinite derivative)
        y_p, y1_p, err_p = jax.lax.stop_gradient((y, y1, err))
        scale = atol + rtol * jnp.maximum(jnp.abs(y_p), jnp.abs(y1_p))
        e = jnp.sqrt(jnp.mean((err_p / scale) ** 2))
        finite = jnp.all(jnp.isfinite(y1_p)) & jnp.isfinite(e)
        accept = finite & (e <= 1.0)
        fac = jnp.where(e == 0.0, factor_max, safety * jnp.power(jnp.maximum(e, 1e-300), -1.0 / q))
        fac = jnp.clip(fac, factor_min, jnp.where(accept, factor_max, safety))
        h_next = jax.lax.stop_gradient(jnp.minimum(h_try * fac, hmax))
        t_new = jnp.where(accept, jnp.where(last, t1, t + h_try), t)
        y_new = jnp.where(accept, y1, y)
        done = accept & last
        underflow = finite & (~accept) & (h_next <= 1e-14 * jnp.maximum(jnp.abs(t), jnp.abs(span)))
        status = jnp.where(
            done,
            Status.SUCCESS,
            jnp.where(~finite, Status.NONFINITE, jnp.where(underflow, Status.INTEGRATION_FAILED, -1)),
        )
        return (t_new, y_new, h_next, n + 1, status.astype(jnp.int32))

    init = (jnp.asarray(t0, dtype=jnp.float64), y0, h0, jnp.asarray(0, jnp.int32), jnp.asarray(-1, jnp.int32))
    t, y, h, n, status = jax.lax.while_loop(cond, body, init)
    status = jnp.where(status == -1, Status.MAX_STEPS_REACHED, status)
    status = jnp.where((status == Status.SUCCESS) & ~jnp.all(jnp.isfinite(y)), Status.NONFINITE, status)
    return y, status.astype(jnp.int32), n


#: the adaptive fused solve's largest step as a fraction of the forcing period (chosen;
#: Hairer, Nørsett & Wanner I §II.4's h_max): where the embedded error estimate of the
#: state vanishes (an unforced equilibrium) the steps would otherwise grow to the whole
#: interval and the forward-mode monodromy matrix would be wrong (see
#: :func:`adaptive_step_solve`); with this cap it matches expm(J T) to ~1e-10 on the
#: linear oscillator and the flooded ship at rest (tests/test_flow_adaptive.py)
ADAPTIVE_H_MAX_FRACTION = 1.0 / 32.0


def adaptive_h_max(model: AbstractFlowModel, params):
    """The step cap :func:`integrate` gives :func:`adaptive_step_solve`: the forcing
    period × :data:`ADAPTIVE_H_MAX_FRACTION` for a forced model (traceable), ``None``
    (no cap but the interval) for an autonomous one."""
    omega = model.forcing_frequency(params)
    if omega is None:
        return None
    return ADAPTIVE_H_MAX_FRACTION * 2.0 * jnp.pi / jnp.abs(jnp.asarray(omega, dtype=jnp.float64))


def integrate(
    model: AbstractFlowModel,
    params,
    u0,
    t0,
    t1,
    *,
    options: IntegratorOptions = DEFAULT_OPTIONS,
    n_fixed_steps: Optional[int] = None,
):
    """The state at t1 of the solution from ``u(t0) = u0`` and its status (traceable).

    With ``options.fused`` (the default, and the solver an explicit Runge–Kutta method)
    the stages are fused: fixed-step options (``steps_per_period``) use
    :func:`fixed_step_solve` (``n_fixed_steps`` static steps), adaptive options
    :func:`adaptive_step_solve`, both with the diffrax solver's Butcher tableau. Otherwise
    (``fused=False``, implicit solvers, or a reverse-mode adjoint) the solve is
    ``diffrax.diffeqsolve``. Returns
    ``(u1, status)``; ``u1`` is NaN wherever the status is a failure.
    """
    tab = options.tableau if (options.fused and model.fused_kernels) else None
    if options.fixed:
        if n_fixed_steps is None:
            raise ValueError("fixed-step integration needs n_fixed_steps")
        if tab is not None:
            u1 = fixed_step_solve(model.vector_field, t0, t1, u0, params, n_fixed_steps, tab, rolled=options.rolled,
                                  switch=model_switch(model, u0, params))
            status = jnp.where(jnp.all(jnp.isfinite(u1)), Status.SUCCESS, Status.NONFINITE).astype(jnp.int32)
            return jnp.where(status == Status.SUCCESS, u1, jnp.nan), status
    elif (
        tab is not None
        and tab.b_error is not None
        and tab.error_order is not None
        and options.forward_mode
    ):
        u1, status, _ = adaptive_step_solve(
            model.vector_field,
            t0,
            t1,
            u0,
            params,
            tab,
            rtol=options.rtol,
            atol=options.atol,
            max_steps=options.max_steps,
            dt0=options.dt0,
            h_max=adaptive_h_max(model, params),
            rolled=options.rolled,
        )
        return jnp.where(status == Status.SUCCESS, u1, jnp.nan), status
    sol = solve_between(model, params, u0, t0, t1, options=options, n_fixed_steps=n_fixed_steps)
    u1 = sol.ys[-1]
    status = diffrax_status(sol.result, u1)
    return jnp.where(status == Status.SUCCESS, u1, jnp.nan), status


def solve_between(
    model: AbstractFlowModel,
    params,
    u0,
    t0,
    t1,
    *,
    options: IntegratorOptions = DEFAULT_OPTIONS,
    n_fixed_steps: Optional[int] = None,
    saveat: Optional["diffrax.SaveAt"] = None,
):
    """One ``diffrax.diffeqsolve`` from t0 to t1 (traceable; no input checks).

    With fixed steps (``options.steps_per_period``) the caller passes the static number
    of steps ``n_fixed_steps``; the step grid is ``linspace(t0, t1, n_fixed_steps + 1)``
    (diffrax's ``StepTo``). Returns the diffrax ``Solution`` (``throw=False``: failures
    are in ``sol.result``).
    """
    diffrax = _diffrax()
    if saveat is None:
        saveat = diffrax.SaveAt(t1=True)
    if options.fixed:
        if n_fixed_steps is None:
            raise ValueError("fixed-step integration needs n_fixed_steps")
        grid = t0 + (t1 - t0) * jnp.linspace(0.0, 1.0, n_fixed_steps + 1)
        controller = diffrax.StepTo(ts=grid)
        dt0 = None
        max_steps = n_fixed_steps + 1
    else:
        controller = diffrax.PIDController(rtol=options.rtol, atol=options.atol)
        dt0 = options.dt0
        max_steps = options.max_steps
    return diffrax.diffeqsolve(
        _term(model),
        options.solver,
        t0,
        t1,
        dt0,
        u0,
        args=params,
        saveat=saveat,
        stepsize_controller=controller,
        max_steps=max_steps,
        adjoint=options.adjoint,
        throw=False,
    )


class Trajectory(eqx.Module):
    """A simulated time series.

    **Fields**: `ts` [s] (n,), `us` (n, n_state) in the model's units (radians for the
    flooded ship), `status` (a :class:`~floodjax.status.Status` code), `stats` (solver
    statistics: ``num_steps``, ``num_accepted_steps``, ``num_rejected_steps``),
    `state_names`, `solution` (the diffrax ``Solution`` when dense output was asked
    for, with ``solution.evaluate(t)``) and `validity` (a
    :class:`~floodjax.models.base.ValidityCheck` of the saved states against the model's
    range of validity; the status is ``OUTSIDE_VALIDITY`` when they leave it). Times the
    solver did not reach hold NaN.
    """

    ts: jnp.ndarray
    us: jnp.ndarray
    status: jnp.ndarray
    stats: dict
    state_names: tuple = eqx.field(static=True)
    solution: Optional["diffrax.Solution"] = None
    validity: Optional[object] = eqx.field(static=True, default=None)

    def __getitem__(self, name: str):
        """A state component by name, e.g. ``traj["phi"]``."""
        if name not in self.state_names:
            raise KeyError(f"no state {name!r}; states are {self.state_names}")
        return self.us[..., self.state_names.index(name)]

    def degrees(self, name: str):
        """A state component converted to degrees (or deg/s)."""
        return jnp.degrees(self[name])

    def evaluate(self, t):
        """Dense output at time(s) t (only when simulated with ``dense=True``)."""
        if self.solution is None:
            raise ValueError("this trajectory has no dense output; simulate with dense=True")
        return self.solution.evaluate(t)


@eqx.filter_jit
def _simulate_jit(model, params, u0, t0, t1, ts, options, n_fixed_steps, dense):
    saveat = _diffrax().SaveAt(ts=ts, dense=dense)
    sol = solve_between(model, params, u0, t0, t1, options=options, n_fixed_steps=n_fixed_steps, saveat=saveat)
    status = diffrax_status(sol.result, sol.ys[-1])
    ys = jnp.where(jnp.isfinite(sol.ys), sol.ys, jnp.nan)
    stats = {k: sol.stats[k] for k in ("num_steps", "num_accepted_steps", "num_rejected_steps") if k in sol.stats}
    return ys, status, stats, (sol if dense else None)


def _simulate_fused(model, params, u0, t0, t1, n_intervals: int, steps_per_save: int, tab: _Tableau, rolled: bool):
    """Fixed steps of the fused Runge–Kutta kernel (:func:`rk_step`) from t0 to t1,
    saving every `steps_per_save` steps (``n_intervals + 1`` states, t0 included): what
    :func:`simulate` computes with ``diffrax.diffeqsolve`` for evenly spaced saves on
    the step boundaries, without diffrax's per-step overhead and its host callbacks
    (which keep a program out of the persistent compilation cache). States from the
    first non-finite one on are NaN, with ``Status.NONFINITE``."""
    n = n_intervals * steps_per_save
    dt = (t1 - t0) / n_intervals

    def interval(y, i):
        y1 = fixed_step_solve(model.vector_field, t0 + i * dt, t0 + (i + 1) * dt, y, params, steps_per_save, tab,
                              rolled=rolled)
        return y1, y1

    _, ys = jax.lax.scan(interval, u0, jnp.arange(n_intervals, dtype=jnp.float64))
    ys = jnp.concatenate([u0[None], ys])
    ok = jnp.cumprod(jnp.all(jnp.isfinite(ys), axis=1).astype(jnp.int32)).astype(bool)
    ys = jnp.where(ok[:, None], ys, jnp.nan)
    status = jnp.where(ok[-1], Status.SUCCESS, Status.NONFINITE).astype(jnp.int32)
    steps = jnp.asarray(n, jnp.int32)
    stats = {"num_steps": steps, "num_accepted_steps": steps, "num_rejected_steps": jnp.asarray(0, jnp.int32)}
    return ys, status, stats


# kept as a traced program across processes with the persistent cache on (a cached
# ``floodjax orbit --plot`` skips tracing it); otherwise ``eqx.filter_jit``
_simulate_fused = persistent_filter_jit(_simulate_fused, "flow.simulate_fused")


def simulate(
    model: AbstractFlowModel,
    params: Optional[AbstractParams] = None,
    u0=None,
    t1: Optional[float] = None,
    *,
    t0: float = 0.0,
    n_periods: Optional[float] = None,
    ts=None,
    n_save: int = 2001,
    options: IntegratorOptions = DEFAULT_OPTIONS,
    dense: bool = False,
    throw: bool = False,
) -> Trajectory:
    """Integrate a flow model and return its time series.

    **Arguments**

    - `model`, `params` (default: the model's defaults), `u0` (default: the model's rest
      state of zeros).
    - `t1` [s], or `n_periods` of the forcing (forced models), measured from `t0`.
    - `ts`: times at which to save; default `n_save` evenly spaced times in [t0, t1].
    - `options`: :class:`IntegratorOptions` (adaptive Dopri8 by default). With fixed
      steps (``steps_per_period``), the default evenly spaced `ts` falling on step
      boundaries (the step count a multiple of ``n_save - 1``) and ``fused`` on, the
      fused Runge–Kutta kernel runs instead of ``diffrax.diffeqsolve`` (the same tableau
      and step sequence: equal to round-off; no diffrax overhead per step, and the
      program is kept by the persistent compilation cache).
    - `dense`: keep the continuous solution (``Trajectory.evaluate``).
    - `throw`: raise :class:`~floodjax.status.FloodjaxError` on failure instead of
      returning a failure status.

    **Returns** a :class:`Trajectory`.

    **Raises** ``ValueError`` for bad parameters, a bad initial state or an empty span.
    """
    params = model.default_params() if params is None else params
    if u0 is None:
        u0 = jnp.zeros(model.n_state)
    if not isinstance(u0, jax.core.Tracer):
        model.check_state(u0)
    u0 = jnp.asarray(u0, dtype=jnp.float64)
    if params_are_concrete(params):
        model.validate(params)
    if (t1 is None) == (n_periods is None):
        raise ValueError("give exactly one of t1 and n_periods")
    check_time(t0, "t0")
    if n_periods is not None:
        if isinstance(n_periods, bool) or not isinstance(n_periods, (int, float, np.integer, np.floating)):
            raise TypeError(f"n_periods must be a number, got {type(n_periods).__name__}")
        if not (0 < n_periods < math.inf):
            raise ValueError(f"n_periods must be a finite number > 0, got {n_periods!r}")
        omega = model.forcing_frequency(params)
        if omega is None:
            forcing_period(model, params)  # ValueError: an autonomous model has no period
        period = 2.0 * math.pi / float(omega)  # on the host: no XLA program to dispatch
        t1 = t0 + n_periods * period
    if t1 is not None and n_periods is None:
        check_time(t1, "t1", bounded=False)
    t0f, t1f = float(t0), float(t1)
    if not (math.isfinite(t0f) and math.isfinite(t1f) and t1f > t0f):
        raise ValueError(f"need finite t0 < t1, got t0={t0f!r}, t1={t1f!r}")
    fused_save = ts is None  # evenly spaced saves: on step boundaries with fixed steps
    if ts is None:
        if not (isinstance(n_save, int) and n_save >= 2):
            raise ValueError(f"n_save must be an integer >= 2, got {n_save!r}")
        ts = np.linspace(t0f, t1f, n_save)
    ts = float64_array(ts)
    host_ts = np.asarray(ts)  # checked on the host: no XLA programs dispatched op by op
    if host_ts.ndim != 1 or host_ts.size < 1:
        raise ValueError("ts must be a non-empty 1-d array of times")
    if not bool(np.all(np.diff(host_ts) >= 0)) or float(host_ts[0]) < t0f or float(host_ts[-1]) > t1f + 1e-12 * abs(t1f):
        raise ValueError("ts must be non-decreasing and lie in [t0, t1]")
    n_fixed = None
    if options.fixed:
        omega = model.forcing_frequency(params)
        unit = 2.0 * math.pi / float(omega) if omega is not None else 1.0
        n_fixed = max(1, int(math.ceil((t1f - t0f) / unit * options.steps_per_period - 1e-9)))
    tab = None
    fused_save = fused_save and n_fixed is not None and n_fixed % (n_save - 1) == 0
    if fused_save and not dense and options.fused and model.fused_kernels:
        tab = options.tableau
    if tab is not None:
        ys, status, stats = _simulate_fused(model, params, u0, float64_array(t0f), float64_array(t1f), n_save - 1,
                                            n_fixed // (n_save - 1), tab, options.rolled)
        sol = None
    else:
        ys, status, stats, sol = _simulate_jit(model, params, u0, t0f, t1f, ts, options, n_fixed, dense)
    validity = None
    if params_are_concrete(params) and int(status) == Status.SUCCESS:
        validity = model.check_validity(ys, params)
        if not validity.ok:
            status = jnp.asarray(Status.OUTSIDE_VALIDITY, jnp.int32)
            warnings.warn(f"simulate({type(model).__name__}): {validity.message}", FloodjaxWarning, stacklevel=2)
    if throw:
        raise_if_failed(status, f"simulate({type(model).__name__})")
    return Trajectory(
        ts=ts, us=ys, status=status, stats=stats, state_names=model.state_names, solution=sol, validity=validity
    )
