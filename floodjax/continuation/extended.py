"""The extended systems of period-N fixed points and of their bifurcations, as pure functions.

Every condition the continuation engine solves is defined here once, as a pure function
``residual(z, params, *, T, parameters, period, ...) -> array`` of the unknowns `z` and the
model's OWN parameter pytree `params` (an :class:`~floodjax.models.base.AbstractParams` or a
dict of scalars). They are traceable and work with ``jax.jit``, ``jax.jacfwd``, ``jax.jvp``,
``jax.vmap`` and ``optimistix.root_find``; differentiating with respect to `params` gives
the derivative with respect to every OTHER parameter of the pytree (the parameters carried
in `z` overwrite theirs, so their derivative is zero). The compiled continuation programs
(:mod:`~floodjax.continuation.programs`) are built on these definitions; they only add a
faster evaluation of the same Jacobian.

**The map.** `T` is a map in floodjax's protocol ``T(u, params) -> (u_next, status)``
(:func:`floodjax.make_map`, a :class:`~floodjax.continuation.system.MapSystem`, or a
function returning ``u_next`` alone); the fixed points are those of its N-th iterate T^N,
N = `period` (a Python int: reverse-mode differentiable too; or a traced integer). A failed
map evaluation gives NaN in the residual.

**The unknowns** (n states, k = ``len(parameters)`` parameters, k = 1: a point on a branch,
a square system where the count below says so; k = 2: a point on a curve, one unknown
more than equations):

| system | z | equations |
|---|---|---|
| :func:`fixed_point_residual` | (u, p₁…p_k) | n: T^N(u) − u |
| :func:`fold_residual` (G) | (u, p₁…p_k) | n + 1: T^N(u) − u, g(1) |
| :func:`period_doubling_residual` (I) | (u, p₁…p_k) | n + 1: T^N(u) − u, g(−1) |
| :func:`neimark_sacker_residual` (H) | (u, p₁…p_k, θ) | n + 2: T^N(u) − u, Re g(e^{iθ}), Im g(e^{iθ}) |
| :func:`branch_point_residual` | (u, p₁…p_k, β) | n + 2: T^N(u) − u + βψ, g(1), ⟨w, ∂T^N/∂p₁⟩ |

u in the model's units (radians and rad/s for the flooded ship), the parameters in theirs,
θ in radians (the argument of the critical multiplier e^{iθ}, 0 < θ < π at a located
point), β dimensionless (zero at a branch point).

**Minimally augmented systems** (Govaerts 2000, *Numerical Methods for Bifurcations of
Dynamical Equilibria*, SIAM, §3.4 and §4.3; Govaerts, Khoshsiar Ghaziani, Kuznetsov &
Meijer 2007, *SIAM J. Sci. Comput.* 29, 2644): with A = ∂T^N/∂u and λ the critical
multiplier, g is the last component of the solution of the bordered system

    [[A − λI, b], [c^H, 0]] [v; g] = [0; 1]         (:func:`bordered_solve`),

with border vectors b, c (b ≈ the left and c ≈ the right critical eigenvector; any b, c
for which the bordered matrix is regular). g = 0 exactly where A − λI is singular, and v
is then the critical eigenvector, w (from the adjoint system) the left one. For G, I and
branch points the borders are real (the real parts of `b`, `c` are used); for H complex.
g is smooth in (u, p, θ); its derivative is −w^H (∂A/∂z) v (a directional second
derivative of T^N), which the compiled programs evaluate with one Hessian–vector product.
Take the unknowns and borders of a located
:class:`~floodjax.continuation.results.SpecialPoint` with :func:`point_unknowns` (G, I, H)
and :func:`branch_point_unknowns`.

**Branch points** (Moore 1980, *SIAM J. Numer. Anal.* 17, 567; Govaerts 2000, §4.3): the
system with the unfolding parameter β and a vector ψ (≈ the left null vector of A − I) is
regular at a simple branch point, where β = 0, although the fixed-point system is singular
there.

**Codimension-two test functions** (:func:`test_functions`, :func:`codim2_test`,
:func:`normal_form_coefficient`; Kuznetsov 2004, *Elements of Applied Bifurcation Theory*,
3rd ed., §4.5, §4.7, §5.4 and ch. 9): smooth functions of z on a G, I or H curve whose zeros
are its codimension-two points, so a codimension-two point is a root of
``(curve residual, codim2_test)`` in two parameters (a square system). With the unit
critical vectors q = v/|v|, p = w/|w|, B and C the second and third derivatives of T^N
in u:

- on G: ⟨p, B(q, q)⟩ (cusp CP; the fold coefficient a = ½⟨p, B(q,q)⟩/⟨p, q⟩),
  Re⟨p, q⟩ (1:1 resonance R1), det(A + I) (fold–flip LPPD), Π(μᵢμⱼ − 1) over the
  non-critical multipliers (LPNS);
- on I: the flip coefficient's numerator Re⟨p, ⅙C(q,q,q) − ½B(q, (A − I)⁻¹B(q,q))⟩
  (generalized period doubling GPD; c > 0: supercritical), Re⟨p, q⟩ (R2), det(A − I)
  (LPPD), Π(μᵢμⱼ − 1) (PDNS);
- on H: cos θ (R4), cos θ + ½ (R3), det(A − I) (LPNS), det(A + I) (PDNS), θ (R1),
  θ − π (R2), the Neimark–Sacker coefficient
  d = ½ Re{e^{−iθ}[⟨p, C(q,q,q̄)⟩ + 2⟨p, B(q,(I − A)⁻¹B(q,q̄))⟩
  + ⟨p, B(q̄,(e^{2iθ}I − A)⁻¹B(q,q))⟩]}/⟨p, q⟩ (Chenciner CH; d < 0: supercritical).

:data:`CODIM2_TESTS` lists, per curve kind, which codimension-two point each of the seven
test functions detects.
"""

from __future__ import annotations

from typing import Callable, Optional, Sequence, Union

import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from ..models.base import AbstractParams
from ..poincare import _with_status, iterate
from .kinds import BifurcationKind

B = BifurcationKind

#: integer codes of the curve kinds inside compiled programs (a traced switch)
K_FOLD, K_PD, K_NS = 0, 1, 2
KIND_CODE = {B.FOLD: K_FOLD, B.PERIOD_DOUBLING: K_PD, B.NEIMARK_SACKER: K_NS}
#: number of codimension-two test functions per curve (:func:`test_functions`)
N_TESTS = 7
#: which codimension-two point each test function of a G, I or H curve detects
CODIM2_TESTS = {
    B.FOLD: (B.CUSP, B.RESONANCE_1_1, B.FOLD_FLIP, B.FOLD_NEIMARK_SACKER, None, None, None),
    B.PERIOD_DOUBLING: (B.GENERALIZED_PERIOD_DOUBLING, B.RESONANCE_1_2, B.FOLD_FLIP, B.FLIP_NEIMARK_SACKER, None, None, None),
    B.NEIMARK_SACKER: (
        B.RESONANCE_1_4,
        B.RESONANCE_1_3,
        B.FOLD_NEIMARK_SACKER,
        B.FLIP_NEIMARK_SACKER,
        B.RESONANCE_1_1,
        B.RESONANCE_1_2,
        B.CHENCINER,
    ),
}

Params = Union[AbstractParams, dict]


# ----------------------------------------------------------------------------- helpers
def _names(parameters) -> tuple:
    if isinstance(parameters, str):
        parameters = (parameters,)
    try:
        names = tuple(parameters)
    except TypeError:
        raise TypeError(f"parameters must be a tuple of parameter names, got {parameters!r}") from None
    if not names or not all(isinstance(nm, str) for nm in names):
        raise TypeError(f"parameters must be a non-empty tuple of parameter names (strings), got {parameters!r}")
    if len(set(names)) != len(names):
        raise ValueError(f"parameters must be distinct names, got {names}")
    return names


def _period(period):
    if isinstance(period, bool):
        raise ValueError(f"period must be an integer >= 1, got {period!r}")
    if isinstance(period, int):
        if period < 1:
            raise ValueError(f"period must be an integer >= 1, got {period!r}")
        return period
    p = jnp.asarray(period)
    if not jnp.issubdtype(p.dtype, jnp.integer) or p.ndim != 0:
        raise ValueError(f"period must be an integer >= 1 (or a 0-d integer array), got {period!r}")
    return p


def _split(z, k: int, extra: int, what: str):
    z = jnp.asarray(z)
    if z.ndim != 1 or z.shape[0] < k + extra + 1:
        raise ValueError(
            f"z for {what} must be a 1-d vector (u, {k} parameter value(s){', ' + str(extra) + ' more' if extra else ''}), "
            f"got shape {z.shape}"
        )
    n = z.shape[0] - k - extra
    return z[:n], z[n : n + k], z[n + k :], n


def set_parameters(params: Params, names: Sequence[str], values) -> Params:
    """A copy of the parameter pytree with the parameters `names` set to `values` (traced
    values allowed). Works for :class:`~floodjax.models.base.AbstractParams` (unknown names
    raise ``ValueError``) and dicts."""
    if isinstance(params, AbstractParams):
        return params.replace(**{nm: values[i] for i, nm in enumerate(names)})
    if isinstance(params, dict):
        missing = [nm for nm in names if nm not in params]
        if missing:
            raise ValueError(f"unknown parameter name(s) {missing}; known parameters: {', '.join(sorted(params))}")
        out = dict(params)
        for i, nm in enumerate(names):
            out[nm] = values[i]
        return out
    raise TypeError(f"params must be an AbstractParams pytree or a dict of scalars, got {type(params).__name__}")


def _protocol(T) -> Callable:
    if not callable(T):
        raise TypeError(f"T must be a map T(u, params) -> (u_next, status), got {type(T).__name__}")
    return _with_status(T)


def map_power(T: Callable, u, params, names, values, period):
    """``(T^N(u), status)`` at the parameters `params` with `names` set to `values` (the one
    evaluation of T^N that every extended system and compiled program goes through)."""
    return iterate(T, u, set_parameters(params, names, values), period)


def _value_and_monodromy(Tp, u, q, period):
    """``(T^N(u), A = ∂T^N/∂u, status)`` at the parameter pytree q (one forward pass)."""

    def f(uu):
        out, st = iterate(Tp, uu, q, period)
        return out, (out, st)

    A, (out, st) = jax.jacfwd(f, has_aux=True)(u)
    return out, A, st


def critical_multiplier(kind_code, theta):
    """λ of the bordered system: 1 (fold, branch point), −1 (period doubling), e^{iθ}
    (Neimark–Sacker); `kind_code` may be traced."""
    return jnp.where(kind_code == K_FOLD, 1.0 + 0j, jnp.where(kind_code == K_PD, -1.0 + 0j, jnp.exp(1j * theta)))


def bordered_solve(A, lam, b, c):
    """The bordered system of A − λI and its adjoint (one definition for the public
    residuals and the compiled programs).

    Solves [[A − λI, b], [c^H, 0]] [v; g] = [0; 1] and [[A − λI, b], [c^H, 0]]^H [w; h] =
    [0; 1]. Real inputs give real outputs. **Returns** ``(v, g, w)``: g = 0 exactly where
    A − λI is singular; v (with c^H v = 1) and w (with b^H w = 1) are then its right and left
    null vectors.
    """
    n = A.shape[0]
    dt = jnp.result_type(A, lam, b, c)
    M = A.astype(dt) - lam * jnp.eye(n, dtype=dt)
    top = jnp.concatenate([M, jnp.asarray(b, dt)[:, None]], axis=1)
    bot = jnp.concatenate([jnp.conj(jnp.asarray(c, dt))[None, :], jnp.zeros((1, 1), dt)], axis=1)
    Bm = jnp.concatenate([top, bot], axis=0)
    rhs = jnp.zeros(n + 1, dt).at[n].set(1.0)
    sol = jnp.linalg.solve(Bm, rhs)
    adj = jnp.linalg.solve(jnp.conj(Bm.T), rhs)
    return sol[:n], sol[n], adj[:n]


def pair_product(mu, exclude):
    """Π_{i<j, i,j ∉ exclude}(μ_i μ_j − 1) (real part): zero when two multipliers have
    product 1 (a pair on the unit circle or a reciprocal real pair)."""
    n = mu.shape[0]
    P = mu[:, None] * mu[None, :] - 1.0
    iu = jnp.triu(jnp.ones((n, n), bool), k=1)
    keep = iu & ~exclude[:, None] & ~exclude[None, :]
    return jnp.prod(jnp.where(keep, P, 1.0 + 0.0j)).real


# ---------------------------------------------------------------------- extended systems
def fixed_point_residual(
    z: Float[ArrayLike, " m"], params: Params, *, T: Callable, parameters: Sequence[str], period=1
) -> Float[Array, " n"]:
    """T^N(u) − u at z = (u, p₁…p_k).

    **Arguments**: `z` the unknowns; `params` the model's parameter pytree (the entries
    `parameters` are overwritten by z[n:]); `T` the map; `parameters` the names carried in
    z; `period` N. **Returns** the n residuals (model units).
    """
    names = _names(parameters)
    Tp = _protocol(T)
    u, p, _, _ = _split(z, len(names), 0, "fixed_point_residual")
    out, _st = map_power(Tp, u, params, names, p, _period(period))
    return out - u


def _fold_like(z, params, T, parameters, period, b, c, lam, what):
    names = _names(parameters)
    Tp = _protocol(T)
    u, p, _, _ = _split(z, len(names), 0, what)
    q = set_parameters(params, names, p)
    out, A, _st = _value_and_monodromy(Tp, u, q, _period(period))
    _v, g, _w = bordered_solve(A, lam, jnp.real(jnp.asarray(b)), jnp.real(jnp.asarray(c)))
    return jnp.concatenate([out - u, g[None]])


def fold_residual(
    z: Float[ArrayLike, " m"],
    params: Params,
    *,
    T: Callable,
    parameters: Sequence[str],
    period=1,
    b: ArrayLike,
    c: ArrayLike,
) -> Float[Array, " n+1"]:
    """The fold (G, multiplier +1) of a period-N solution: (T^N(u) − u, g) at z = (u, p₁…p_k),
    g from :func:`bordered_solve` with λ = 1 and the real border vectors `b`, `c` (length n).
    Square for one parameter. See the module docstring."""
    return _fold_like(z, params, T, parameters, period, b, c, 1.0, "fold_residual")


def period_doubling_residual(
    z: Float[ArrayLike, " m"],
    params: Params,
    *,
    T: Callable,
    parameters: Sequence[str],
    period=1,
    b: ArrayLike,
    c: ArrayLike,
) -> Float[Array, " n+1"]:
    """The period doubling (I, multiplier −1): (T^N(u) − u, g) at z = (u, p₁…p_k), g with
    λ = −1 and real borders. Square for one parameter."""
    return _fold_like(z, params, T, parameters, period, b, c, -1.0, "period_doubling_residual")


def neimark_sacker_residual(
    z: Float[ArrayLike, " m"],
    params: Params,
    *,
    T: Callable,
    parameters: Sequence[str],
    period=1,
    b: ArrayLike,
    c: ArrayLike,
) -> Float[Array, " n+2"]:
    """The Neimark–Sacker point (H, multipliers e^{±iθ}): (T^N(u) − u, Re g, Im g) at
    z = (u, p₁…p_k, θ) [θ in radians], g with λ = e^{iθ} and complex borders `b`, `c`. The
    angle of the critical pair is an unknown, so the system is square for one parameter."""
    names = _names(parameters)
    Tp = _protocol(T)
    u, p, rest, _ = _split(z, len(names), 1, "neimark_sacker_residual")
    theta = rest[0]
    q = set_parameters(params, names, p)
    out, A, _st = _value_and_monodromy(Tp, u, q, _period(period))
    bc = jnp.asarray(b, jnp.complex128)
    cc = jnp.asarray(c, jnp.complex128)
    _v, g, _w = bordered_solve(A, jnp.exp(1j * theta), bc, cc)
    return jnp.concatenate([out - u, g.real[None], g.imag[None]])


def branch_point_parts(Tp, u, p, beta, params, names, period, b, c, psi):
    """The branch-point residual and T^N, its Jacobian J1 = ∂T^N/∂(u, p₁) and the status
    (shared by :func:`branch_point_residual` and the compiled branch-point Newton)."""
    n = u.shape[0]

    def f(up):
        out, st = map_power(Tp, up[:n], params, names, jnp.concatenate([up[n:], p[1:]]), period)
        return out, (out, st)

    J1, (out, st) = jax.jacfwd(f, has_aux=True)(jnp.concatenate([u, p[:1]]))
    A, Tq = J1[:, :n], J1[:, n]
    _v, g, w = bordered_solve(A, 1.0, b, c)
    R = jnp.concatenate([out - u + beta * psi, g[None], jnp.dot(w, Tq)[None]])
    return R, out, J1, st


def branch_point_residual(
    z: Float[ArrayLike, " m"],
    params: Params,
    *,
    T: Callable,
    parameters: Sequence[str],
    period=1,
    b: ArrayLike,
    c: ArrayLike,
    psi: ArrayLike,
) -> Float[Array, " n+2"]:
    """A simple branch point (two branches of fixed points cross): at z = (u, p₁…p_k, β),

        T^N(u) − u + β ψ = 0,   g = 0,   ⟨w, ∂T^N/∂p₁⟩ = 0,

    g and w from the real bordered system of A − I with borders `b`, `c`; `psi` (length n,
    ≈ the left null vector of A − I) unfolds the singular fixed-point system (Moore 1980).
    Regular (square for one parameter) at a simple branch point, where β = 0."""
    names = _names(parameters)
    Tp = _protocol(T)
    u, p, rest, _ = _split(z, len(names), 1, "branch_point_residual")
    R, _out, _J1, _st = branch_point_parts(
        Tp, u, p, rest[0], params, names, _period(period), jnp.real(jnp.asarray(b)), jnp.real(jnp.asarray(c)),
        jnp.asarray(psi),
    )
    return R


_RESIDUALS = {
    B.FOLD: fold_residual,
    B.PERIOD_DOUBLING: period_doubling_residual,
    B.NEIMARK_SACKER: neimark_sacker_residual,
}


def residual(
    kind: BifurcationKind,
    z: Float[ArrayLike, " m"],
    params: Params,
    *,
    T: Callable,
    parameters: Sequence[str],
    period=1,
    b: ArrayLike,
    c: ArrayLike,
    psi: Optional[ArrayLike] = None,
) -> Float[Array, " r"]:
    """The extended system of a bifurcation `kind` (FOLD, PERIOD_DOUBLING,
    NEIMARK_SACKER or BRANCH_POINT; `psi` only for branch points): one of
    :func:`fold_residual`, :func:`period_doubling_residual`,
    :func:`neimark_sacker_residual`, :func:`branch_point_residual`."""
    if kind == B.BRANCH_POINT:
        if psi is None:
            raise ValueError("a branch-point residual needs psi (the unfolding vector)")
        return branch_point_residual(z, params, T=T, parameters=parameters, period=period, b=b, c=c, psi=psi)
    if kind not in _RESIDUALS:
        raise ValueError(f"no extended system for a {kind} point (codimension one: G, I, H and branch points)")
    return _RESIDUALS[kind](z, params, T=T, parameters=parameters, period=period, b=b, c=c)


# --------------------------------------------------------------- codimension-two tests
def third_derivatives(f: Callable, u, vr, vi, kind_code):
    """D³f(u)[d1, d2, d3] for the direction triples the normal forms need, as a (4, n)
    array: PD: (vr, vr, vr) in row 0; NS: (vr,vr,vr), (vr,vi,vi), (vr,vr,vi), (vi,vi,vi);
    zeros otherwise (`kind_code` 0, 1 (PD), 2 (NS); may be traced: one program computes
    the four NS triples for both PD and NS, a third of the compile time of one program each)."""
    n = u.shape[0]

    def d3(d1, d2, d3_):
        g1 = lambda uu: jax.jvp(f, (uu,), (d1,))[1]  # noqa: E731
        g2 = lambda uu: jax.jvp(g1, (uu,), (d2,))[1]  # noqa: E731
        return jax.jvp(g2, (u,), (d3_,))[1]

    def third():
        # one program for PD and NS (the PD triples other than the first vanish there,
        # v being real; they are masked to exact zeros)
        trip = jnp.stack(
            [jnp.stack([vr, vr, vr]), jnp.stack([vr, vi, vi]), jnp.stack([vr, vr, vi]), jnp.stack([vi, vi, vi])]
        )
        out = jax.vmap(lambda t3: d3(t3[0], t3[1], t3[2]))(trip)
        return jnp.where((kind_code == 1) & (jnp.arange(4) > 0)[:, None], 0.0, out)

    return jax.lax.cond(kind_code == 0, lambda: jnp.zeros((4, n)), third)


def codim2_parts(kind_code, A, theta, v, w, Hr, Hi, C4, have3, mu=None):
    """The normal-form coefficient and the seven test functions of a point on a G, I or H
    curve (one definition for :func:`test_functions` and the compiled programs).

    `kind_code` (K_FOLD, K_PD, K_NS; may be traced); A = ∂T^N/∂u; θ; `v`, `w` the unit
    right and left critical vectors; `Hr`, `Hi` the n×n matrices of B(Re v, ·) and
    B(Im v, ·) (B = D²T^N in u); `C4` the third derivatives of :func:`third_derivatives`;
    `have3`: whether C4 was computed (else the coefficients that need it are NaN); `mu`:
    the multipliers (eigenvalues of A) if already known.
    **Returns** ``(nf, tests)``: nf = a (G), c (I) or d (H), with ⟨p, q⟩ = 1.
    """
    n = A.shape[0]
    eye = jnp.eye(n)
    eyec = eye.astype(jnp.complex128)
    wv = jnp.vdot(w, v)  # w^H q

    def Bq(y):  # B(v, y)
        return Hr @ y + 1j * (Hi @ y)

    def Bqbar(y):  # B(conj v, y)
        return Hr @ y - 1j * (Hi @ y)

    Bvv = Bq(v)
    # fold: a = 1/2 <p, B(q, q)>
    cusp = jnp.real(jnp.vdot(w, Bvv))
    a_fold = 0.5 * cusp / jnp.real(wv)
    # flip: c = 1/6 <p, C(q,q,q)> - 1/2 <p, B(q, (A - I)^{-1} B(q, q))>   (c > 0: supercritical)
    rB = jnp.linalg.solve(A - eye, Bvv.real)
    gpd_num = jnp.real(jnp.vdot(w, C4[0] / 6.0 - 0.5 * Bq(rB)))
    # Neimark-Sacker: d = 1/2 Re{e^{-i theta} [<p,C(q,q,qbar)> + 2<p,B(q,(I-A)^{-1}B(q,qbar))>
    #                                         + <p,B(qbar,(e^{2i theta}I-A)^{-1}B(q,q))>]}   (d < 0: supercritical)
    Cqqqb = (C4[0] + C4[1]) + 1j * (C4[2] + C4[3])
    Bqqb = Bq(jnp.conj(v))
    h11 = jnp.linalg.solve((eye - A).astype(jnp.complex128), Bqqb)
    h20 = jnp.linalg.solve(jnp.exp(2j * theta) * eyec - A, Bvv)
    inner = jnp.vdot(w, Cqqqb) + 2.0 * jnp.vdot(w, Bq(h11)) + jnp.vdot(w, Bqbar(h20))
    d_ns = 0.5 * jnp.real(jnp.exp(-1j * theta) * inner / wv)
    gpd_num = jnp.where(have3, gpd_num, jnp.nan)
    d_ns = jnp.where(have3, d_ns, jnp.nan)
    nf = jnp.where(kind_code == K_FOLD, a_fold, jnp.where(kind_code == K_PD, gpd_num / jnp.real(wv), d_ns))

    mu = jnp.linalg.eigvals(A) if mu is None else mu
    crit_val = jnp.where(kind_code == K_FOLD, 1.0, -1.0)
    crit = jnp.argmin(jnp.abs(mu - crit_val))
    ex = jnp.zeros(n, bool).at[crit].set(True)
    det_m = jnp.linalg.det(A - eye)
    det_p = jnp.linalg.det(A + eye)
    pairs = pair_product(mu, ex)
    cos_t = jnp.cos(theta)
    zero = jnp.asarray(0.0)
    t_fold = jnp.stack([cusp, jnp.real(wv), det_p, pairs, zero, zero, zero])
    t_pd = jnp.stack([gpd_num, jnp.real(wv), det_m, pairs, zero, zero, zero])
    t_ns = jnp.stack([cos_t, cos_t + 0.5, det_m, det_p, theta, theta - jnp.pi, d_ns])
    tests = jnp.where(kind_code == K_FOLD, t_fold, jnp.where(kind_code == K_PD, t_pd, t_ns))
    return nf, tests


def _curve_point(kind, z, params, T, parameters, period, b, c):
    """u, θ, A, unit v, w, Hr, Hi and C4 at a point z of a G, I or H curve (autodiff)."""
    if kind not in KIND_CODE:
        raise ValueError(f"codimension-two tests exist on fold, period-doubling and Neimark-Sacker curves, got {kind}")
    names = _names(parameters)
    Tp = _protocol(T)
    N = _period(period)
    is_ns = kind == B.NEIMARK_SACKER
    u, p, rest, n = _split(z, len(names), 1 if is_ns else 0, "test_functions")
    theta = rest[0] if is_ns else jnp.asarray(0.0 if kind == B.FOLD else jnp.pi)
    q = set_parameters(params, names, p)
    kc = KIND_CODE[kind]

    def f(uu):
        return iterate(Tp, uu, q, N)[0]

    A = jax.jacfwd(f)(u)
    lam = critical_multiplier(kc, theta)
    if is_ns:
        bb, cc = jnp.asarray(b, jnp.complex128), jnp.asarray(c, jnp.complex128)
    else:
        bb, cc = jnp.real(jnp.asarray(b)) + 0j, jnp.real(jnp.asarray(c)) + 0j
    v, _g, w = bordered_solve(A, lam, bb, cc)
    v = v / jnp.linalg.norm(v)
    w = w / jnp.linalg.norm(w)
    Hr = jax.jacfwd(lambda uu: jax.jvp(f, (uu,), (v.real,))[1])(u)
    Hi = jax.jacfwd(lambda uu: jax.jvp(f, (uu,), (v.imag,))[1])(u)
    C4 = third_derivatives(f, u, v.real, v.imag, kc)
    return kc, A, theta, v, w, Hr, Hi, C4


def test_functions(
    kind: BifurcationKind,
    z: Float[ArrayLike, " m"],
    params: Params,
    *,
    T: Callable,
    parameters: Sequence[str],
    period=1,
    b: ArrayLike,
    c: ArrayLike,
) -> Float[Array, " 7"]:
    """The seven codimension-two test functions at a point z of a `kind` curve (G, I or H;
    z as for its residual), in the order of :data:`CODIM2_TESTS` [kind]; the same values
    the compiled curve programs monitor (``BifurcationCurve.monitors``). Second and third
    derivatives of T^N by nested forward-mode autodiff."""
    kc, A, theta, v, w, Hr, Hi, C4 = _curve_point(kind, z, params, T, parameters, period, b, c)
    return codim2_parts(kc, A, theta, v, w, Hr, Hi, C4, True)[1]


def codim2_test(
    point: BifurcationKind,
    z: Float[ArrayLike, " m"],
    params: Params,
    *,
    curve: BifurcationKind,
    T: Callable,
    parameters: Sequence[str],
    period=1,
    b: ArrayLike,
    c: ArrayLike,
) -> Float[Array, ""]:
    """The test function of the codimension-two `point` (e.g. CUSP, GENERALIZED_PERIOD_DOUBLING,
    CHENCINER, RESONANCE_1_1) on a `curve` of kind G, I or H: its zero together with the
    curve's residual (two parameters) is the codimension-two point. ``ValueError`` if
    that curve has no such point."""
    if curve not in CODIM2_TESTS or point not in CODIM2_TESTS[curve]:
        raise ValueError(f"a {curve} curve has no test function for {point} points")
    i = CODIM2_TESTS[curve].index(point)
    return test_functions(curve, z, params, T=T, parameters=parameters, period=period, b=b, c=c)[i]


def normal_form_coefficient(
    kind: BifurcationKind,
    z: Float[ArrayLike, " m"],
    params: Params,
    *,
    T: Callable,
    parameters: Sequence[str],
    period=1,
    b: ArrayLike,
    c: ArrayLike,
) -> Float[Array, ""]:
    """The normal-form coefficient at a G, I or H point z: the fold coefficient a, the flip
    coefficient c (c > 0: supercritical) or the Neimark–Sacker coefficient d (d < 0:
    supercritical), normalised with ⟨p, q⟩ = 1 (Kuznetsov 2004, §4.5, §4.7, §5.4)."""
    kc, A, theta, v, w, Hr, Hi, C4 = _curve_point(kind, z, params, T, parameters, period, b, c)
    return codim2_parts(kc, A, theta, v, w, Hr, Hi, C4, True)[0]


# ---------------------------------------------------------------------------- points
def point_unknowns(point) -> tuple:
    """``(z, b, c)`` of a located codimension-one
    :class:`~floodjax.continuation.results.SpecialPoint` (G, I or H, on a branch: one
    parameter; on a curve: two): z = (state, parameter values in the order of
    ``point.parameters``, θ for H), and the borders b = its left, c = its right critical
    vector. ``ValueError`` for other kinds or a point without vectors."""
    import numpy as np

    if point.kind not in KIND_CODE:
        raise ValueError(f"point_unknowns needs a fold, period-doubling or Neimark-Sacker point, got {point.kind}")
    if point.eigenvector is None or point.adjoint_eigenvector is None:
        raise ValueError("the point has no critical vectors (it was not located)")
    vals = [float(v) for v in point.parameters.values()]
    z = np.concatenate([np.asarray(point.state, float), vals])
    if point.kind == B.NEIMARK_SACKER:
        z = np.concatenate([z, [np.radians(point.angle_deg)]])
    return z, np.asarray(point.adjoint_eigenvector), np.asarray(point.eigenvector)


def branch_point_unknowns(point) -> tuple:
    """``(z, b, c, psi)`` of a located branch point: z = (state, parameter value, β = 0),
    the borders b = ψ = the left and c = the right null vector of A − I, from the point's
    saved Jacobian ∂(T^N(u) − u)/∂(u, p) (its smallest singular vectors)."""
    import numpy as np

    if point.kind != B.BRANCH_POINT or point.jacobian is None:
        raise ValueError("branch_point_unknowns needs a located branch point with its Jacobian")
    n = len(point.state)
    U, _S, Vt = np.linalg.svd(np.asarray(point.jacobian)[:, :n])
    v, w = Vt[-1], U[:, -1]
    z = np.concatenate([np.asarray(point.state, float), [float(x) for x in point.parameters.values()], [0.0]])
    return z, w, v, w


__all__ = [
    "branch_point_unknowns",
    "CODIM2_TESTS",
    "bordered_solve",
    "branch_point_residual",
    "codim2_test",
    "fixed_point_residual",
    "fold_residual",
    "neimark_sacker_residual",
    "normal_form_coefficient",
    "period_doubling_residual",
    "point_unknowns",
    "residual",
    "set_parameters",
    "test_functions",
]
