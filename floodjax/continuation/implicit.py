"""Differentiable location of bifurcation points: Newton on the pure extended systems,
differentiated by the implicit function theorem.

A located bifurcation point z* (a fold, period doubling, Neimark–Sacker point or branch
point of a period-N solution; a codimension-two point on a curve; the tip of a curve) is
the root of a square system R(z, params) = 0 of :mod:`~floodjax.continuation.extended`.
:func:`locate` finds it by Newton's method (:func:`floodjax.periodic.newton_solve`, the
Jacobian R_z by ``jax.jacfwd``) from a warm start, and its derivative with respect to the
model's parameter pytree is, by the implicit function theorem,

    dz*/dθ = −R_z⁻¹ R_θ,

one linear solve with the Jacobian R_z that the last Newton iteration already holds, and
R_θ·dθ by one ``jax.jvp`` of the residual along the parameters (a ``jax.custom_jvp`` rule).
So :func:`locate` composes with ``jax.jvp``, ``jax.jacfwd``, ``jax.grad`` (the rule is
linear in dθ and JAX transposes it: λ = −R_z⁻ᵀ z̄, then one reverse pass through the
residual), ``jax.vmap`` and ``jax.jit`` in user code; the derivative with respect to the
warm start is zero, as it should be (Griewank & Walther 2008, *Evaluating Derivatives*,
2nd ed., SIAM, §15.1 on derivatives of implicitly defined functions; the same rule as
``optimistix.ImplicitAdjoint``, here with the Newton Jacobian reused).

Where Newton fails (the point has disappeared, e.g. two folds annihilated at a cusp; the
warm start is too far) the result carries the status and its z is NaN — never a silent
number. The derivative is that of the point the warm start converges to: warm starts far
from a point, or near a degenerate point (a cusp for a fold, a 1:1 or 1:2 resonance for
a Neimark–Sacker point), where R_z is singular, give a failure status or large
derivatives.

**Costs** (flooded ship, n = 4): one Newton iteration of the fold system evaluates R_z by
``jax.jacfwd`` of a residual that itself contains A = ∂T^N/∂u, i.e. (n + 1)·n = 20
second-order directional sweeps through the integrator; the derivative with respect to p
parameters costs p·(n + 1) more. For flows pass ``T=system.base_for_high_order`` (the
integrator's stages in a loop: a fifth of the compile time).

**The curve tip** (:func:`tip_residual`, :func:`locate_tip`): on a two-parameter curve
z = (u, p₁, p₂[, θ]) of G, I or H points, the point where p₁ is extremal (the paper's
"resonance" frequencies: the Ω at which a curve of Fig. 11 reaches its smallest A1) is
where the curve's tangent has no p₁ component, i.e. where the square matrix
M = ∂R_curve/∂(z without p₁) is singular. Its condition is the bordered test function
g_tip of M, so the tip is the root of the square system (R_curve, g_tip) — a fold of the
curve's projection on p₁ (at a cusp of a fold curve, whose A1 component has a simple
zero too, the same system holds). Its Jacobian contains third derivatives of T^N.
"""

from __future__ import annotations

import math
from typing import Callable, Optional, Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float, Int

from ..periodic.newton import newton_solve
from ..status import Status
from . import extended as ext
from .kinds import BifurcationKind

B = BifurcationKind

#: the defaults of :func:`locate` (the continuation engine's location tolerances)
DEFAULT_TOL = 1e-11
DEFAULT_MAX_ITER = 30


class LocatedPoint(eqx.Module):
    """A point located by :func:`locate` (a pytree: ``vmap`` gives every field a batch axis).

    **Fields**

    - `z`: the unknowns of the extended system, (u, p₁…p_k[, θ][, β]) in model units and
      radians (NaN where `status` is a failure); differentiable in the parameters.
    - `residual`: max |R(z)|; `iterations`: Newton steps; `status`: a
      :class:`~floodjax.status.Status` code.
    - `kind`, `parameters` (the k names carried in z), `n_state`, `extra` (what follows
      the parameter values: ``("theta",)``, ``("beta",)`` or ``()``): static.
    """

    z: Float[Array, " m"]
    residual: Float[Array, ""]
    iterations: Int[Array, ""]
    status: Int[Array, ""]
    kind: BifurcationKind = eqx.field(static=True)
    parameters: tuple = eqx.field(static=True)
    n_state: int = eqx.field(static=True)
    extra: tuple = eqx.field(static=True, default=())

    @property
    def state(self) -> Float[Array, " n"]:
        """The fixed point u (model units)."""
        return self.z[..., : self.n_state]

    @property
    def values(self) -> Float[Array, " k"]:
        """The values of `parameters` at the point."""
        return self.z[..., self.n_state : self.n_state + len(self.parameters)]

    @property
    def value(self) -> Float[Array, ""]:
        """The value of the first parameter (the bifurcation value of a branch point)."""
        return self.z[..., self.n_state]

    @property
    def angle(self) -> Float[Array, ""]:
        """θ [rad] of a Neimark–Sacker point (the argument of the critical pair)."""
        if "theta" not in self.extra:
            raise ValueError(f"a {self.kind.value} point has no angle")
        return self.z[..., self.n_state + len(self.parameters) + self.extra.index("theta")]

    @property
    def ok(self) -> bool:
        """Located (concrete values only)."""
        return bool(np.all(np.asarray(self.status) == Status.SUCCESS))


def _newton(fn, z0, params, tol, max_iter, xtol, xtol_slice):
    def evaluate(z):
        R = fn(z, params)
        J = jax.jacfwd(fn)(z, params)
        return R, J, J, jnp.asarray(Status.SUCCESS, jnp.int32)

    return newton_solve(evaluate, z0, tol=tol, max_iter=max_iter, xtol=xtol, xtol_slice=xtol_slice)


def implicit_root(
    fn: Callable,
    z0: Float[ArrayLike, " m"],
    params,
    *,
    tol: float = DEFAULT_TOL,
    max_iter: int = DEFAULT_MAX_ITER,
    xtol: float = math.inf,
    xtol_slice: Optional[tuple] = None,
):
    """The root z* of a square system ``fn(z, params) = 0`` near `z0`, differentiable in
    `params` by the implicit function theorem (see the module docstring).

    **Arguments**: `fn` a pure function of (z, params) returning as many residuals as z
    has entries; `z0` the warm start; `params` any pytree of float arrays (the model's
    parameters); `tol` (max-norm of the residual), `max_iter`, `xtol` (with
    `xtol_slice` = (lo, hi): the last Newton update of z[lo:hi] must also be below it).

    **Returns** ``(z, residual, iterations, status)``: z is NaN where status is not
    SUCCESS. Only z carries a derivative (zero with respect to `z0`).
    """
    _check_settings(tol, max_iter)
    z0 = jnp.asarray(z0, jnp.float64)
    if z0.ndim != 1:
        raise ValueError(f"z0 must be a 1-d vector of unknowns, got shape {z0.shape}")
    shape = jax.eval_shape(fn, z0, params)
    if shape.shape != z0.shape:
        raise ValueError(f"the system must be square: {z0.shape[0]} unknowns, {shape.shape} residuals")

    def solve(z0, params):
        sol = _newton(fn, z0, params, tol, max_iter, xtol, xtol_slice)
        ok = sol.status == Status.SUCCESS
        z = jnp.where(ok, sol.y, jnp.nan)
        return z, sol.residual, sol.iterations, sol.status, sol.aux

    @jax.custom_jvp
    def root(z0, params):
        z, res, it, st, _J = solve(z0, params)
        return z, res, it, st

    @root.defjvp
    def root_jvp(primals, tangents):
        z0, params = primals
        _dz0, dparams = tangents
        z, res, it, st, J = solve(z0, params)
        zs = jnp.where(jnp.isfinite(z), z, z0)  # the tangent of a failed point is NaN below anyway
        _, dR = jax.jvp(lambda p: fn(zs, p), (params,), (dparams,))
        # a failed point has a NaN tangent (a primal mask, so reverse mode carries it too)
        dz = -jnp.linalg.solve(J, dR) * jnp.where(st == Status.SUCCESS, 1.0, jnp.nan)
        f0 = lambda x: np.zeros(np.shape(x), jax.dtypes.float0)  # noqa: E731
        return (z, res, it, st), (dz, jnp.zeros_like(res), f0(it), f0(st))

    return root(z0, params)


def _check_settings(tol, max_iter):
    if not (isinstance(tol, (int, float)) and not isinstance(tol, bool) and tol > 0 and math.isfinite(tol)):
        raise ValueError(f"tol must be a positive finite number, got {tol!r}")
    if isinstance(max_iter, bool) or not (isinstance(max_iter, int) and max_iter >= 1):
        raise ValueError(f"max_iter must be an integer >= 1, got {max_iter!r}")


_EXTRA = {B.NEIMARK_SACKER: ("theta",), B.BRANCH_POINT: ("beta",)}


def locate(
    kind: BifurcationKind,
    z0: Float[ArrayLike, " m"],
    params,
    *,
    T: Callable,
    parameters: Sequence[str],
    period=1,
    b: ArrayLike,
    c: ArrayLike,
    psi: Optional[ArrayLike] = None,
    tol: float = DEFAULT_TOL,
    max_iter: int = DEFAULT_MAX_ITER,
) -> LocatedPoint:
    """Locate a codimension-one point (G, I, H or branch point) of a period-N solution in
    one parameter, from the warm start `z0`, differentiably in `params`.

    **Arguments**: `kind`; `z0` = (u, p[, θ][, β]) (e.g. from
    :func:`~floodjax.continuation.extended.point_unknowns` of a
    :class:`~floodjax.continuation.results.SpecialPoint`, or the previous solution after
    a parameter change); `params` the model's parameter pytree (the other parameters);
    `T`, `parameters` (one name), `period`, `b`, `c`, `psi` as in
    :func:`~floodjax.continuation.extended.residual` (use a Python int `period` for
    reverse mode); `tol`, `max_iter` of Newton.

    **Returns** a :class:`LocatedPoint` (``.value`` the bifurcation value, ``.state``,
    ``.angle`` for H), differentiable in `params`.

    **Raises** ``ValueError`` for a kind without a square one-parameter system, more than
    one parameter name, or bad settings.
    """
    names = ext._names(parameters)
    if len(names) != 1:
        raise ValueError(f"locate needs one parameter name (a point on a branch), got {names}")
    if kind not in (B.FOLD, B.PERIOD_DOUBLING, B.NEIMARK_SACKER, B.BRANCH_POINT):
        raise ValueError(f"locate handles fold, period-doubling, Neimark-Sacker and branch points, got {kind}")
    if kind == B.BRANCH_POINT and psi is None:
        raise ValueError("a branch point needs psi (see extended.branch_point_unknowns)")
    n_extra = len(_EXTRA.get(kind, ()))

    def fn(z, p):
        return ext.residual(kind, z, p, T=T, parameters=names, period=period, b=b, c=c, psi=psi)

    z0 = jnp.asarray(z0, jnp.float64)
    n = z0.shape[-1] - 1 - n_extra
    z, res, it, st = implicit_root(fn, z0, params, tol=tol, max_iter=max_iter, xtol=1e-10, xtol_slice=(n, n + 1))
    return LocatedPoint(z, res, it, st, kind, names, n, _EXTRA.get(kind, ()))


def locate_codim2(
    point: BifurcationKind,
    z0: Float[ArrayLike, " m"],
    params,
    *,
    curve: BifurcationKind,
    T: Callable,
    parameters: Sequence[str],
    period=1,
    b: ArrayLike,
    c: ArrayLike,
    tol: float = DEFAULT_TOL,
    max_iter: int = DEFAULT_MAX_ITER,
) -> LocatedPoint:
    """Locate a codimension-two `point` (CUSP, GENERALIZED_PERIOD_DOUBLING, RESONANCE_1_2,
    CHENCINER, ...) on a `curve` of kind G, I or H in two `parameters`: the root of the
    square system (curve residual, :func:`~floodjax.continuation.extended.codim2_test`)
    near `z0` = (u, p₁, p₂[, θ]), differentiable in the other parameters of `params`.

    **Returns** a :class:`LocatedPoint` of kind `point` (``.values`` the two parameter
    values). **Raises** ``ValueError`` if the curve has no such point or for bad names.
    """
    names = ext._names(parameters)
    if len(names) != 2:
        raise ValueError(f"a codimension-two point needs two parameter names, got {names}")
    if curve not in ext.CODIM2_TESTS or point not in ext.CODIM2_TESTS[curve]:
        raise ValueError(f"a {curve} curve has no test function for {point} points")

    def fn(z, p):
        r = ext.residual(curve, z, p, T=T, parameters=names, period=period, b=b, c=c)
        t = ext.codim2_test(point, z, p, curve=curve, T=T, parameters=names, period=period, b=b, c=c)
        return jnp.concatenate([r, t[None]])

    z0 = jnp.asarray(z0, jnp.float64)
    extra = ("theta",) if curve == B.NEIMARK_SACKER else ()
    n = z0.shape[-1] - 2 - len(extra)
    z, res, it, st = implicit_root(fn, z0, params, tol=tol, max_iter=max_iter, xtol=1e-10, xtol_slice=(n, n + 2))
    return LocatedPoint(z, res, it, st, point, names, n, extra)


# ------------------------------------------------------------------------- curve tips
def _curve_matrix(curve, z, params, T, names, period, b, c):
    """M = ∂R_curve/∂(z without p₁): square where the curve's tangent has no p₁ part."""

    def R(zz):
        return ext.residual(curve, zz, params, T=T, parameters=names, period=period, b=b, c=c)

    J = jax.jacfwd(R)(z)
    n_un = z.shape[0]
    n = n_un - 2 - (1 if curve == B.NEIMARK_SACKER else 0)
    keep = np.array([j for j in range(n_un) if j != n])
    return R(z), J[:, keep]


def tip_residual(
    curve: BifurcationKind,
    z: Float[ArrayLike, " m"],
    params,
    *,
    T: Callable,
    parameters: Sequence[str],
    period=1,
    b: ArrayLike,
    c: ArrayLike,
    b_tip: ArrayLike,
    c_tip: ArrayLike,
) -> Float[Array, " m"]:
    """The extended system of the tip of a G, I or H `curve` in `parameters` = (p₁, p₂):
    the point z = (u, p₁, p₂[, θ]) of the curve where p₁ is extremal along it (the
    tangent's p₁ component vanishes). Residuals: the curve's own (n + 1, or n + 2 for H)
    and g_tip, the bordered test function of M = ∂R_curve/∂(z without p₁) with the real
    borders `b_tip`, `c_tip` (length m − 1; ≈ its left and right null vectors, e.g. from
    :func:`tip_borders`). Square."""
    names = ext._names(parameters)
    if len(names) != 2:
        raise ValueError(f"a curve tip needs two parameter names (the extremal one first), got {names}")
    if curve not in ext.KIND_CODE:
        raise ValueError(f"curve tips exist on fold, period-doubling and Neimark-Sacker curves, got {curve}")
    z = jnp.asarray(z)
    Rc, M = _curve_matrix(curve, z, params, T, names, period, b, c)
    _v, g, _w = ext.bordered_solve(M, 0.0, jnp.asarray(b_tip, jnp.float64), jnp.asarray(c_tip, jnp.float64))
    return jnp.concatenate([Rc, g[None]])


def tip_borders(curve, z, params, *, T, parameters, period=1, b, c):
    """Borders (b_tip, c_tip) for :func:`tip_residual` near z: the left and right singular
    vectors of the smallest singular value of M (NumPy arrays)."""
    names = ext._names(parameters)
    _, M = _curve_matrix(curve, jnp.asarray(z, jnp.float64), params, T, names, period, b, c)
    U, _S, Vt = np.linalg.svd(np.asarray(M))
    return U[:, -1], Vt[-1]


def locate_tip(
    curve: BifurcationKind,
    z0: Float[ArrayLike, " m"],
    params,
    *,
    T: Callable,
    parameters: Sequence[str],
    period=1,
    b: ArrayLike,
    c: ArrayLike,
    b_tip: ArrayLike,
    c_tip: ArrayLike,
    tol: float = DEFAULT_TOL,
    max_iter: int = DEFAULT_MAX_ITER,
) -> LocatedPoint:
    """Locate the tip of a G, I or H `curve` (p₁ = ``parameters[0]`` extremal along it)
    near `z0`, differentiably in `params` (see :func:`tip_residual`). ``.values`` gives
    (p₁, p₂) at the tip: for the paper's resonance tips, (A1_min, Ω)."""
    names = ext._names(parameters)

    def fn(z, p):
        return tip_residual(curve, z, p, T=T, parameters=names, period=period, b=b, c=c, b_tip=b_tip, c_tip=c_tip)

    z0 = jnp.asarray(z0, jnp.float64)
    extra = ("theta",) if curve == B.NEIMARK_SACKER else ()
    n = z0.shape[-1] - 2 - len(extra)
    z, res, it, st = implicit_root(fn, z0, params, tol=tol, max_iter=max_iter, xtol=1e-10, xtol_slice=(n, n + 2))
    return LocatedPoint(z, res, it, st, curve, names, n, extra)


__all__ = [
    "LocatedPoint",
    "implicit_root",
    "locate",
    "locate_codim2",
    "locate_tip",
    "tip_borders",
    "tip_residual",
]
