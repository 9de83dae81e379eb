"""Levenberg–Marquardt for nonlinear least squares: pure, jittable, one Jacobian per step.

:func:`levenberg_marquardt` minimises ½‖r(y, args)‖² for a residual function ``r`` of a
flat parameter vector ``y`` (any residual a user can write as a JAX function: a simulated
decay record minus the measured one, the distance of located bifurcation points from
measured ones, ...). It is the solver of :func:`floodjax.fitting.fit_decay`, and it is
generic so that a later calibration (e.g. of bifurcation values) can reuse it.

**Why floodjax has its own and does not only call** ``optimistix.LevenbergMarquardt``
(both are offered by :func:`~floodjax.fitting.fit_decay`, and a test checks that they
reach the same optimum):

1. *Scaling.* The damped Gauss–Newton step solves (JᵀJ + μD)δ = −Jᵀr with Marquardt's
   scaling D = diag(JᵀJ) (Marquardt 1963, *J. SIAM* 11, 431), which makes the iteration
   invariant to the units of the unknowns. Fits mix logarithms of damping coefficients,
   angles in radians and angular rates, whose Jacobian columns differ by orders of
   magnitude; optimistix damps with the identity (its ``DampedNewtonDescent`` solves
   with μI), so its steps depend on how the unknowns are scaled.
2. *One Jacobian site.* The Jacobian (``jax.jacfwd``: p forward tangents, efficient for
   many residuals and few unknowns) is evaluated at exactly one place in the loop, when
   the point has changed; the compiled program therefore holds one copy of the
   differentiated residual (a differentiated ODE solve in the decay fit). optimistix
   traces the residual and its linearisation separately; on the flooded-ship decay fit
   its program is about four times larger (HLO size) and compiles correspondingly
   slower (docs/decay.md, benchmarks/bench_decay.py).
3. *The Jacobian at the optimum comes back.* The covariance, the identifiability
   analysis and the block bootstrap (:mod:`floodjax.solvers.diagnostics`) need J at the
   solution; the loop runs one last iteration after convergence to refresh it, so no
   second differentiated solve is compiled.
4. *Normal equations.* For n ≫ p (thousands of samples, a handful of unknowns) the p×p
   normal equations cost O(np²) once per Jacobian and O(p³) per trial step; the
   augmented QR that optimistix uses costs O(np²) per trial step.

The damping μ is updated from the gain ratio ρ = (actual reduction)/(predicted
reduction) by Nielsen's rule: μ ← μ·max(1/3, 1 − (2ρ − 1)³) after a successful step,
μ ← μν, ν ← 2ν after a failed one (Madsen, Nielsen & Tingleff 2004, *Methods for
non-linear least squares problems*, IMM DTU, §3.2), starting from `mu0`. Converged when
an accepted step changes no unknown by more than ``rtol·(1 + |y|)``, or when no step can
reduce the cost any more at round-off level (predicted reduction ≤ 1e-15 of the cost).
"""

from __future__ import annotations

import math
from typing import Any, Callable

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float, Int

from ..status import Status


class LevenbergMarquardtOptions(eqx.Module):
    """Settings of :func:`levenberg_marquardt` (immutable; checked on construction).

    **Fields**

    - `rtol`: converged when an accepted step changes no unknown by more than
      ``rtol·(1 + |y|)`` (default 1e-7).
    - `max_steps`: budget of iterations (accepted and rejected trial steps; default 200).
    - `mu0`: initial damping relative to diag(JᵀJ) (default 1e-3).
    """

    rtol: float = 1e-7
    max_steps: int = 200
    mu0: float = 1e-3

    def __check_init__(self):
        if isinstance(self.rtol, bool) or not (isinstance(self.rtol, (int, float)) and 0 < self.rtol < 1):
            raise ValueError(f"rtol must be a positive number below 1, got {self.rtol!r}")
        if isinstance(self.max_steps, bool) or not (isinstance(self.max_steps, int) and self.max_steps >= 1):
            raise ValueError(f"max_steps must be an integer >= 1, got {self.max_steps!r}")
        if not (isinstance(self.mu0, (int, float)) and math.isfinite(self.mu0) and self.mu0 > 0):
            raise ValueError(f"mu0 must be a positive finite number, got {self.mu0!r}")


class LeastSquaresSolution(eqx.Module):
    """Result of :func:`levenberg_marquardt`.

    **Fields**

    - `value`: the unknowns at the end, shape (p,).
    - `residuals`: r(value), shape (n,).
    - `jacobian`: ∂r/∂y at `value`, shape (n, p).
    - `cost`: ½‖r‖².
    - `status`: a :class:`~floodjax.status.Status` code (int32 array): ``SUCCESS``,
      ``NEWTON_NOT_CONVERGED`` (step budget used up) or ``NONFINITE`` (the residuals or
      the Jacobian are not finite at the start or at the end).
    - `stats`: ``{"num_steps": iterations, "num_jacobians": Jacobian evaluations}``.
    """

    value: Float[Array, " p"]
    residuals: Float[Array, " n"]
    jacobian: Float[Array, "n p"]
    cost: Float[Array, ""]
    status: Int[Array, ""]
    stats: dict


def levenberg_marquardt(
    fn: Callable[[Float[Array, " p"], Any], Float[Array, " n"]],
    y0: Float[Array, " p"],
    args: Any = None,
    *,
    options: LevenbergMarquardtOptions | None = None,
) -> LeastSquaresSolution:
    """Minimise ½‖fn(y, args)‖² by Levenberg–Marquardt (pure and jittable; see the
    module docstring for the method and why it differs from optimistix's).

    **Arguments**

    - `fn`: the residual function ``fn(y, args) -> r`` (a 1-d array), differentiable in
      forward mode with respect to `y`.
    - `y0`: the start, a 1-d float array of the p unknowns.
    - `args`: anything `fn` needs besides `y` (a pytree; traced arrays do not recompile).
    - `options`: :class:`LevenbergMarquardtOptions` (default: its defaults).

    **Returns** a :class:`LeastSquaresSolution` (the Jacobian at the solution included).

    **Raises** ``TypeError`` for options of the wrong type, ``ValueError`` for a `y0` that
    is not a 1-d array (checked while tracing, before compiling).
    """
    options = LevenbergMarquardtOptions() if options is None else options
    if not isinstance(options, LevenbergMarquardtOptions):
        raise TypeError(f"options must be a LevenbergMarquardtOptions, got {type(options).__name__}")
    y0 = jnp.asarray(y0)
    if y0.ndim != 1:
        raise ValueError(f"y0 must be a 1-d array of unknowns, got shape {y0.shape}")
    tol, max_steps = options.rtol, options.max_steps

    def f(y):
        return fn(y, args)

    r0 = f(y0)
    c0 = 0.5 * jnp.sum(r0**2)
    p = y0.shape[0]

    def cond(s):
        return (s["k"] <= max_steps) & ~(s["done"] & ~s["need_J"])

    def body(s):
        y, r, c, mu, nu = s["y"], s["r"], s["c"], s["mu"], s["nu"]
        J = jax.lax.cond(s["need_J"], lambda yy: jax.jacfwd(f)(yy), lambda yy: s["J"], y)
        A = J.T @ J
        g = J.T @ r
        d = jnp.diag(A)
        d = jnp.maximum(d, 1e-12 * jnp.max(d) + 1e-300)
        step = -jnp.linalg.solve(A + mu * jnp.diag(d), g)
        y_new = y + step
        r_new = f(y_new)
        c_new = 0.5 * jnp.sum(r_new**2)
        pred = 0.5 * (step @ (mu * d * step - g))
        rho = (c - c_new) / jnp.where(pred > 0, pred, 1.0)
        active = ~s["done"] & (s["k"] < max_steps)
        ok = active & jnp.isfinite(c_new) & (pred > 0) & (c_new < c)
        small = jnp.all(jnp.abs(step) <= tol * (1.0 + jnp.abs(y)))
        floor = pred <= 1e-15 * c  # no decrease possible any more (round-off)
        mu_ok = mu * jnp.maximum(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
        conv = s["conv"] | (ok & small) | (active & floor)
        done = s["done"] | conv | (active & ~jnp.isfinite(mu))
        return {
            "y": jnp.where(ok, y_new, y),
            "r": jnp.where(ok, r_new, r),
            "J": J,
            "c": jnp.where(ok, c_new, c),
            "mu": jnp.where(ok, mu_ok, jnp.where(active, mu * nu, mu)),
            "nu": jnp.where(ok, 2.0, jnp.where(active, 2.0 * nu, nu)),
            "k": s["k"] + active.astype(s["k"].dtype),
            "nj": s["nj"] + s["need_J"].astype(s["nj"].dtype),
            "done": done | ~active,
            "conv": conv,
            "need_J": ok,
        }

    init = {
        "y": y0,
        "r": r0,
        "J": jnp.zeros((r0.shape[0], p), r0.dtype),
        "c": c0,
        "mu": jnp.asarray(options.mu0, dtype=r0.dtype),
        "nu": jnp.asarray(2.0, dtype=r0.dtype),
        "k": jnp.asarray(0),
        "nj": jnp.asarray(0),
        "done": ~jnp.isfinite(c0),
        "conv": jnp.asarray(False),
        "need_J": jnp.isfinite(c0),
    }
    out = jax.lax.while_loop(cond, body, init)
    finite = jnp.isfinite(out["c"]) & jnp.all(jnp.isfinite(out["J"]))
    status = jnp.where(
        ~jnp.isfinite(c0) | ~finite,
        Status.NONFINITE,
        jnp.where(out["conv"], Status.SUCCESS, Status.NEWTON_NOT_CONVERGED),
    ).astype(jnp.int32)
    return LeastSquaresSolution(
        value=out["y"],
        residuals=out["r"],
        jacobian=out["J"],
        cost=out["c"],
        status=status,
        stats={"num_steps": out["k"], "num_jacobians": out["nj"]},
    )
