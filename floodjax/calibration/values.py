"""Bifurcation values as differentiable functions of the model's parameters.

The building blocks for user code: a located :class:`~floodjax.continuation.results.SpecialPoint`
(from :func:`~floodjax.continuation.continue_branch`) becomes a function of the parameter
pytree that re-locates the point by Newton from where it was found and returns its
parameter value (or the whole located point), with derivatives by the implicit function
theorem (:mod:`floodjax.continuation.implicit`). So ``jax.grad``, ``jax.jacfwd`` and
``jax.vmap`` apply::

    G = branch.special(BifurcationKind.FOLD)[0]
    dA1_dc2 = jax.grad(lambda c2: fold_value(model, params.replace(c2=c2), G))(params.c2)
    J = jax.jacfwd(lambda p: fold_value(model, p, G))(params)   # every parameter at once

A value is NaN when the point cannot be re-located at the parameters given (it has
disappeared, or they are too far from where it was found); :func:`locate_point` returns
the status with it.
"""

from __future__ import annotations

from jaxtyping import Array, Float

from ..continuation import extended as ext
from ..continuation.implicit import DEFAULT_MAX_ITER, DEFAULT_TOL, LocatedPoint, locate
from ..continuation.kinds import BifurcationKind
from ..continuation.system import map_system

B = BifurcationKind


def locate_point(system, params, point, *, tol: float = DEFAULT_TOL, max_iter: int = DEFAULT_MAX_ITER) -> LocatedPoint:
    """The codimension-one `point` (a located G, I, H or branch point of a one-parameter
    branch) re-located at `params`, differentiably.

    **Arguments**: `system` the model (its stroboscopic map with the continuation
    integrator, or a map model's map), a :class:`~floodjax.continuation.system.MapSystem`
    or a map function wrapped by :func:`~floodjax.continuation.map_system` — the map the
    point was found with; `params` the parameter pytree (traced values allowed); `point` a
    located :class:`~floodjax.continuation.results.SpecialPoint`.

    **Returns** a :class:`~floodjax.continuation.implicit.LocatedPoint` (``.value``,
    ``.state``, ``.angle`` for H, ``.status``).

    **Raises** ``ValueError`` for an unlocated point, a codimension-two point or a point of
    a two-parameter curve.
    """
    if not point.located:
        raise ValueError("the point was not located; only located points can be re-located")
    if point.kind.codim != 1:
        raise ValueError(f"locate_point needs a codimension-one point, got {point.kind.value}")
    if len(point.parameters) != 1:
        raise ValueError("the point must come from a one-parameter branch (one parameter value)")
    sysm = map_system(system)
    (name,) = point.parameters
    if point.kind == B.BRANCH_POINT:
        z, b, c, psi = ext.branch_point_unknowns(point)
    else:
        z, b, c = ext.point_unknowns(point)
        psi = None
    if point.kind != B.NEIMARK_SACKER:
        b, c = b.real, c.real
    return locate(point.kind, z, params, T=sysm.base_for_high_order, parameters=(name,), period=int(point.period),
                  b=b, c=c, psi=None if psi is None else psi.real, tol=tol, max_iter=max_iter)


def bifurcation_value(system, params, point, *, tol: float = DEFAULT_TOL,
                      max_iter: int = DEFAULT_MAX_ITER) -> Float[Array, ""]:
    """The parameter value of the bifurcation `point` re-located at `params` (NaN where
    it cannot be); see :func:`locate_point`."""
    return locate_point(system, params, point, tol=tol, max_iter=max_iter).value


def _of_kind(kind, point):
    if point.kind != kind:
        raise ValueError(f"expected a {kind.value} point, got {point.kind.value}")


def fold_value(system, params, point, *, tol: float = DEFAULT_TOL, max_iter: int = DEFAULT_MAX_ITER):
    """The parameter value of a fold (G) `point` at `params` (see :func:`locate_point`)."""
    _of_kind(B.FOLD, point)
    return bifurcation_value(system, params, point, tol=tol, max_iter=max_iter)


def period_doubling_value(system, params, point, *, tol: float = DEFAULT_TOL, max_iter: int = DEFAULT_MAX_ITER):
    """The parameter value of a period-doubling (I) `point` at `params`."""
    _of_kind(B.PERIOD_DOUBLING, point)
    return bifurcation_value(system, params, point, tol=tol, max_iter=max_iter)


def neimark_sacker_value(system, params, point, *, tol: float = DEFAULT_TOL, max_iter: int = DEFAULT_MAX_ITER):
    """The parameter value of a Neimark–Sacker (H) `point` at `params` (its angle:
    ``locate_point(...).angle``)."""
    _of_kind(B.NEIMARK_SACKER, point)
    return bifurcation_value(system, params, point, tol=tol, max_iter=max_iter)


def branch_point_value(system, params, point, *, tol: float = DEFAULT_TOL, max_iter: int = DEFAULT_MAX_ITER):
    """The parameter value of a branch `point` at `params`."""
    _of_kind(B.BRANCH_POINT, point)
    return bifurcation_value(system, params, point, tol=tol, max_iter=max_iter)


__all__ = [
    "bifurcation_value",
    "branch_point_value",
    "fold_value",
    "locate_point",
    "neimark_sacker_value",
    "period_doubling_value",
]
