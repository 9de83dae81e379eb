"""The compiled continuation programs: one jitted function per task, cached per base map.

Everything one continuation step needs — predictor, corrector on the (extended) system,
tangent, Floquet multipliers and test functions — runs inside one jitted function; the
Python drivers (:mod:`~floodjax.continuation.branch`, :mod:`~floodjax.continuation.curves`)
only choose step sizes and compare test functions between points.

**What is compiled once, and what is traced.** The parameter values travel as one flat
float64 vector (:class:`~floodjax.continuation.system.ParamCodec`), rebuilt inside the
program into the model's own parameter pytree; the continued parameter(s) are chosen by
*static* index, i.e. by name (a parameter's tangent then flows only through the operations
that use it; a traced index would make every parameter carry a tangent and cost ~1.8× at
run time). So there is one compiled branch program per continued parameter and one
extended-system program per parameter pair, and within it the period N (a traced
iteration count of the base map, ``lax.fori_loop``; forward-mode autodiff goes through
it), the bifurcation kind of an extended system (a traced switch), the start, the borders
and every parameter value are traced: one program serves every period, kind and parameter
value of a given map. A flow model pays its compile time once per process (and once per
machine with :func:`floodjax.compilation_cache.enable_compilation_cache`, which every
command of the command line turns on).

**The systems** are those of :mod:`~floodjax.continuation.extended` (one definition of
T^N, of the bordered solve g and of the codimension-two test functions and normal forms);
this module only evaluates their Jacobians fast. All derivatives are forward-mode autodiff
through the integrator ("discretise, then differentiate": exact derivatives of the
numerical map):

- branch step: ``jax.jacfwd`` of T^N(u, p) − u in (u, p) — the Jacobian of
  :func:`~floodjax.continuation.extended.fixed_point_residual`;
- extended systems: ∂/∂z of (T^N(z), ∂T^N/∂u · d) for the one or two real directions d of
  the critical eigenvector (a forward-over-forward Hessian–vector product), from which the
  derivative of g, −w^H (∂A/∂z) v, is assembled: the Jacobian of
  :func:`~floodjax.continuation.extended.fold_residual` (and the others) at the cost of
  2–3 directional derivatives instead of n (tested equal to ``jax.jacfwd`` of them);
- normal forms: third derivatives D³T^N[d1, d2, d3] by three nested ``jax.jvp``.

**Corrector** (Keller 1977 pseudo-arclength; Allgower & Georg 1990, *Numerical Continuation
Methods*, ch. 10 for the chord variant): Newton on F(z) = 0, r·z = r_target, where the
constraint row r is the previous tangent (pseudo-arclength) or a unit vector (a parameter
held fixed: location, landing on a bound). In chord mode the iteration reuses the inverse
of the previous point's Jacobian, improved by Broyden updates, and evaluates only the
residual; once converged, one full evaluation at the final point supplies the exact
Jacobian (for the tangent, the multipliers and the test functions). A poorly contracting
chord iteration switches to full Newton. This is a solver of its own (not
:func:`floodjax.periodic.newton_solve`): its system is not square (n + k equations in
n + k + 1 unknowns plus the constraint row), it starts from the previous point's
Jacobian instead of evaluating one, and it must return the exact Jacobian at the
converged point rather than at the last iterate.

**Extended systems** in the programs: unknowns z = (u, q1, q2, θ) for every kind (q2 is
a dummy when only one parameter is continued), with the rows T^N(u) − u, Re g and, for
H, Im g; for G and I the last row pins θ (θ = 0 and π). The borders b, c are updated to
w, v after every point.
"""

from __future__ import annotations

import concurrent.futures
import functools

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from ..compilation_cache import compile_program, stable_key
from ..periodic.floquet import floquet_multipliers
from ..periodic.newton import newton_solve
from ..poincare import iterate
from ..status import Status
from .extended import (
    K_FOLD,
    K_NS,
    K_PD,
    N_TESTS,
    bordered_solve,
    branch_point_parts,
    codim2_parts,
    critical_multiplier,
    map_power,
    pair_product,
    third_derivatives,
)

#: corrector modes
_CHORD, _NEWTON = 0, 1
#: number of monitor (test function) slots returned by the extended program
N_MONITORS = N_TESTS

_CACHE: dict = {}


class Programs:
    """The jitted programs of one base map and one parameter structure (see the module
    docstring: one program per continued parameter or parameter pair, everything else
    traced)."""

    def __init__(self, system, codec):
        self.n = system.n_state
        self.system = system
        self.codec = codec
        self.branch_spec = _spec_branch(self.n)
        self.ext_spec = _spec_ext(self.n)
        self._branch = {}
        self._ext = {}
        self._nf = {}
        self._second = {}
        self._bp = {}
        sk = stable_key(system.key)
        self._system_text = None if sk is None else f"{sk}|{codec.names}|{codec.treedef}"
        base = system.base_for_programs
        unflatten = codec.unflatten
        self.iterate = jax.jit(lambda u, pvec, N: iterate(base, u, unflatten(pvec), N))

    def _names(self, idx1, idx2=None):
        names = (self.codec.names[idx1],)
        if idx2 is not None and idx2 < self.codec.size:
            names += (self.codec.names[idx2],)
        return names

    def _T_of(self, idx1, idx2=None):
        """T^N at zz = (u, q1[, q2]) with the parameter(s) idx1 (, idx2) set to q (static
        indices), through :func:`~floodjax.continuation.extended.map_power`, with the
        system's program map (:attr:`MapSystem.base_for_programs`: for flow models the
        Runge–Kutta stages in a loop)."""
        n = self.n
        names = self._names(idx1, idx2)
        k = len(names)
        base = self.system.base_for_programs
        unflatten = self.codec.unflatten

        def T_of(zz, pvec, N):
            return map_power(base, zz[:n], unflatten(pvec), names, zz[n : n + k], N)

        return T_of

    def branch_step(self, idx, *args) -> dict:
        """Run the compiled branch step for parameter `idx`; returns a host dict."""
        f = self._branch.get(idx)
        if f is None:
            T_of = self._T_of(idx)
            fn = jax.jit(_packed(functools.partial(_branch_step, T_of, self.n), self.branch_spec))
            f = self._branch[idx] = compile_program(fn, _branch_arg_specs(self.n, self.codec.size + 1),
                                                    self._persist_key("branch", idx))
        return _unpack(np.asarray(f(*args)), self.branch_spec)

    def _persist_key(self, name, *idx):
        """The key of a program across processes (:func:`floodjax.compilation_cache.compile_program`),
        or None when the map is not identified by a text (a user's function)."""
        if self._system_text is None:
            return None
        return f"continuation.{name}{idx}|{self._system_text}"

    def ext_step(self, idx1, idx2, *args) -> dict:
        """Run the compiled extended-system step for the parameters (idx1, idx2); the
        normal-form program (third derivatives) runs after it only for a converged PD or
        NS point with ``want_nf`` (the last argument)."""
        key = (idx1, idx2)
        kind, pvec, N, want_nf = args[8], args[9], args[10], args[14]
        if bool(want_nf) and int(kind) != K_FOLD:
            # a PD or NS point with normal forms: compile their program in the background
            # while the extended system runs (a run without such points never builds it)
            self._nf_compiled(key, wait=False)
        out = _unpack(np.asarray(self._ext_compiled(key)(*args)), self.ext_spec)
        Hr, Hi, A = out.pop("Hr"), out.pop("Hi"), out.pop("A")
        if bool(want_nf) and out["status"] == Status.SUCCESS and int(kind) != K_FOLD:
            vec = np.asarray(
                self._nf_compiled(key)(
                    np.int32(kind), out["z"], A, out["v"], out["w"], Hr, Hi, out["mu"], np.asarray(pvec, np.float64),
                    np.int32(N),
                )
            )
            out["nf"], out["monitors"] = vec[0], vec[1:]
        return out

    def prefetch_ext(self, idx1, idx2, *, normal_forms: bool = False) -> None:
        """Compile the extended-system program of (idx1, idx2) (and, with `normal_forms`,
        its normal-form program) in a background thread, while the caller goes on with
        the branch: XLA compiles without holding Python's lock, so on two or more cores
        the compilations overlap the branch's own (measured in
        ``benchmarks/bench_commands.py``). Later calls wait for the compiled program."""
        key = (idx1, idx2)
        self._ext_compiled(key, wait=False)
        if normal_forms:
            self._nf_compiled(key, wait=False)

    def _ext_compiled(self, key, wait: bool = True):
        fut = self._ext.get(key)
        if fut is None:
            T_of = self._T_of(*key)
            fn = jax.jit(_packed(functools.partial(_ext_step, T_of, T_of, self.n), self.ext_spec))
            fut = self._ext[key] = _compile_async(fn, _ext_arg_specs(self.n, self.codec.size + 1),
                                                  self._persist_key("ext", *key))
        return fut.result() if wait else fut

    def _nf_compiled(self, key, wait: bool = True):
        fut = self._nf.get(key)
        if fut is None:
            T_of = self._T_of(*key)
            fn = jax.jit(functools.partial(_normal_form, T_of, self.n))
            fut = self._nf[key] = _compile_async(fn, _nf_arg_specs(self.n, self.codec.size + 1),
                                                 self._persist_key("normal_form", *key))
        return fut.result() if wait else fut

    def locate_branch_point(self, idx, *args) -> dict:
        """Newton on the regular extended system of a branch point (compiled on first use)."""
        f = self._bp.get(idx)
        if f is None:
            base = self.system.base_for_programs
            names = self._names(idx)
            unflatten = self.codec.unflatten
            f = self._bp[idx] = jax.jit(
                _packed(functools.partial(_bp_newton, base, names, unflatten, self.n), _spec_bp(self.n))
            )
        return _unpack(np.asarray(f(*args)), _spec_bp(self.n))

    def second_forms(self, idx, *args):
        """D²(T^N)[d, d] along directions d in (u, q) space (compiled on first use: only
        branch switching at branch points needs it)."""
        f = self._second.get(idx)
        if f is None:
            T_of = self._T_of(idx)
            f = self._second[idx] = jax.jit(functools.partial(_second_forms, T_of, self.n))
        return np.asarray(f(*args))


# The outputs of a step travel to the host as one float64 vector (one transfer per step).
def _spec_branch(n):
    return (
        ("z", (n + 1,), False),
        ("J", (n, n + 1), False),
        ("tangent", (n + 1,), False),
        ("mu", (n,), True),
        ("tests", (4,), False),
        ("res", (), False),
        ("it", (), False),
        ("status", (), False),
        ("dq", (), False),
    )


def _spec_ext(n):
    return (
        ("z", (n + 3,), False),
        ("J", (n + 2, n + 3), False),
        ("tangent", (n + 3,), False),
        ("mu", (n,), True),
        ("v", (n,), True),
        ("w", (n,), True),
        ("monitors", (N_MONITORS,), False),
        ("nf", (), False),
        ("A", (n, n), False),
        ("Hr", (n, n), False),
        ("Hi", (n, n), False),
        ("res", (), False),
        ("it", (), False),
        ("status", (), False),
        ("dq", (), False),
    )


def _packed(fn, spec):
    def wrapped(*args):
        out = fn(*args)
        parts = []
        for name, shape, cplx in spec:
            x = jnp.asarray(out[name])
            if cplx:
                parts += [jnp.real(x).reshape(-1), jnp.imag(x).reshape(-1)]
            else:
                parts.append(x.astype(jnp.float64).reshape(-1))
        return jnp.concatenate(parts)

    return wrapped


def _unpack(vec, spec) -> dict:
    out = {}
    i = 0
    for name, shape, cplx in spec:
        size = int(np.prod(shape)) if shape else 1
        if cplx:
            x = vec[i : i + size] + 1j * vec[i + size : i + 2 * size]
            i += 2 * size
        else:
            x = vec[i : i + size]
            i += size
        out[name] = x.reshape(shape) if shape else x[0]
    out["status"] = int(out["status"])
    out["it"] = int(out["it"])
    return out


def programs_for(system, codec) -> Programs:
    key = (system.key, codec.key)
    prog = _CACHE.get(key)
    if prog is None:
        prog = Programs(system, codec)
        _CACHE[key] = prog
    return prog


# ------------------------------------------------------------------------- corrector
def _corrector(evaluate, z_guess, r, r_target, Jprev, use_chord, tol, max_iter, xtol, q_lo, q_hi, ev_init=None):
    """Newton's method on R(z) = 0, r·z = r_target, with a Broyden-updated chord start.

    `evaluate(z, full, prev)` returns a dict with ``R`` (the residual), ``J`` (its
    Jacobian, meaningful when `full`), ``st`` (map status) and extras; `prev` is the
    previous evaluation (``ev_init`` at the start). In chord mode the iteration
    starts from the inverse of the previous point's Jacobian and improves it by Broyden's
    rank-one updates (Broyden 1965, *Math. Comp.* 19, 577; Dennis & Schnabel 1983, §8),
    evaluating only the residual; once converged, one full evaluation at the final point
    gives the exact Jacobian. Full Newton otherwise, or when the chord iteration stalls.
    Converged when max|R| < tol and the last parameter update (components q_lo:q_hi) is
    below xtol.
    """
    mdim = z_guess.shape[0]
    if ev_init is None:
        shapes = jax.eval_shape(lambda z: evaluate(z, True, None), z_guess)
        ev_init = jax.tree_util.tree_map(lambda a: jnp.zeros(a.shape, a.dtype), shapes)
    ev0 = ev_init
    Binv0 = jnp.linalg.inv(jnp.concatenate([Jprev, r[None, :]], axis=0))
    mode0 = jnp.where(use_chord, _CHORD, _NEWTON).astype(jnp.int32)
    xtol_on = jnp.isfinite(xtol)
    init = dict(
        z=z_guess,
        mode=mode0,
        it=jnp.asarray(0, jnp.int32),
        res_prev=jnp.asarray(jnp.inf),
        status=jnp.asarray(-1, jnp.int32),
        ev=ev0,
        dq=jnp.asarray(jnp.inf),
        res=jnp.asarray(jnp.inf),
        Binv=Binv0,
        rhs_prev=jnp.zeros(mdim),
        s_prev=jnp.zeros(mdim),
        have_prev=jnp.asarray(False),
    )

    def cond(c):
        return c["status"] == -1

    def body(c):
        z, mode = c["z"], c["mode"]
        prev = c["ev"]
        ev = lax.cond(mode == _NEWTON, lambda zz: evaluate(zz, True, prev), lambda zz: evaluate(zz, False, prev), z)
        R, J, st = ev["R"], ev["J"], ev["st"]
        finite = jnp.all(jnp.isfinite(R)) & jnp.all(jnp.isfinite(J)) & (st == 0)
        res = jnp.max(jnp.abs(R))
        rhs = jnp.concatenate([R, (jnp.dot(r, z) - r_target)[None]])
        # Broyden's good update of the inverse Jacobian after a chord step
        Binv = c["Binv"]
        y = rhs - c["rhs_prev"]
        By = Binv @ y
        denom = jnp.dot(c["s_prev"], By)
        upd = c["have_prev"] & (mode == _CHORD) & finite & (jnp.abs(denom) > 1e-300)
        Binv = jnp.where(upd, Binv + jnp.outer(c["s_prev"] - By, c["s_prev"] @ Binv) / jnp.where(upd, denom, 1.0), Binv)
        conv = finite & (res < tol) & ((c["dq"] < xtol) | ~xtol_on)
        done = conv & (mode == _NEWTON)
        dz_chord = Binv @ rhs
        dz_newton = jnp.linalg.solve(jnp.concatenate([J, r[None, :]], axis=0), rhs)
        dz = jnp.where(mode == _CHORD, dz_chord, dz_newton)
        step_ok = jnp.all(jnp.isfinite(dz))
        move = ~conv & finite & step_ok
        z_next = jnp.where(move, z - dz, z)
        slow = (mode == _CHORD) & (res > 0.5 * c["res_prev"])
        mode_next = jnp.where(conv | slow, _NEWTON, mode).astype(jnp.int32)
        it = c["it"] + 1
        fail_status = jnp.where(st != 0, st, Status.NONFINITE)
        status = jnp.where(
            done,
            Status.SUCCESS,
            jnp.where(
                ~finite,
                fail_status,
                jnp.where(~step_ok, Status.SINGULAR_JACOBIAN, jnp.where(it >= max_iter, Status.NEWTON_NOT_CONVERGED, -1)),
            ),
        ).astype(jnp.int32)
        dq = jnp.where(move, jnp.max(jnp.abs(dz[q_lo:q_hi])), c["dq"])
        return dict(
            z=z_next,
            mode=mode_next,
            it=it,
            res_prev=res,
            status=status,
            ev=ev,
            dq=dq,
            res=res,
            Binv=Binv,
            rhs_prev=rhs,
            s_prev=-dz,
            have_prev=move & (mode == _CHORD) & (mode_next == _CHORD),
        )

    return lax.while_loop(cond, body, init)


# --------------------------------------------------------------------------- branch step
def _branch_step(T_of, n, z_guess, r, r_target, t_ref, Jprev, use_chord, pvec, N, tol, max_iter, xtol):
    """Corrector for T^N(u, q) − u = 0 with the constraint r·z = r_target, z = (u, q).

    Returns a dict: z, J (n × (n+1) Jacobian [A − I, ∂T/∂q] at z), tangent (unit, oriented
    by t_ref), mu (multipliers, :func:`~floodjax.periodic.floquet.floquet_multipliers`
    order), tests (fold: tangent q-component; branch point: det[J; tangent]; period
    doubling: det(A + I); Neimark–Sacker: Π(μiμj − 1)), res, it, status, dq (|Δq| of the
    last Newton update).
    """
    m = n + 1
    eye = jnp.eye(n)

    def resid(z):
        out, st = T_of(z, pvec, N)
        return out - z[:n], st

    def evaluate(z, full, prev):
        if full:

            def f(z):
                F, st = resid(z)
                return F, (F, st)

            J, (F, st) = jax.jacfwd(f, has_aux=True)(z)
        else:
            F, st = resid(z)
            J = jnp.zeros((n, m), F.dtype)
        return dict(R=F, J=J, st=st)

    c = _corrector(evaluate, z_guess, r, r_target, Jprev, use_chord, tol, max_iter, xtol, n, n + 1)
    z, J = c["z"], c["ev"]["J"]
    tau = jnp.linalg.solve(jnp.concatenate([J, t_ref[None, :]], axis=0), jnp.zeros(m).at[n].set(1.0))
    tau = tau / jnp.linalg.norm(tau)
    A = J[:, :n] + eye
    mu = floquet_multipliers(A)
    no_ex = jnp.zeros(n, bool)
    tests = jnp.stack(
        [
            tau[n],
            jnp.linalg.det(jnp.concatenate([J, tau[None, :]], axis=0)),
            jnp.linalg.det(A + eye),
            pair_product(mu, no_ex),
        ]
    )
    return dict(z=z, J=J, tangent=tau, mu=mu, tests=tests, res=c["res"], it=c["it"], status=c["status"], dq=c["dq"])


# ------------------------------------------------------------------------ extended system
def _ext_step(
    T_of, T_hi, n, z_guess, r, r_target, t_ref, Jprev, use_chord, b, c, kind, pvec, N, tol, max_iter, xtol, want_nf
):
    """Corrector for the extended system of a fold (kind 0), period doubling (1) or
    Neimark–Sacker point (2) in z = (u, q1, q2, θ) with the constraint r·z = r_target.

    The rows are those of :mod:`~floodjax.continuation.extended` (θ pinned for G and I).
    Returns a dict: z, J ((n+2) × (n+3)), tangent, mu, v, w (right/left critical vectors,
    complex, unit), monitors (the N_MONITORS test functions of
    :func:`~floodjax.continuation.extended.codim2_parts`), nf (the normal-form
    coefficient: fold a; flip c and Neimark–Sacker d are NaN here, see :func:`_normal_form`),
    A (∂T^N/∂u), Hr, Hi (B(Re v, ·), B(Im v, ·) in u), res, it, status, dq (max |Δq1|,
    |Δq2| of the last update).
    """
    m = n + 3
    eye = jnp.eye(n)
    is_ns = kind == K_NS
    theta_fixed = jnp.where(kind == K_PD, jnp.pi, 0.0)
    e_theta = jnp.zeros(m).at[n + 2].set(1.0)

    def chord_eval(zz):
        """T^N and A = ∂T^N/∂u (n directions; no parameter derivatives needed here)."""
        q = zz[n:]

        def f(u):
            out, st = T_of(jnp.concatenate([u, q]), pvec, N)
            return out, (out, st)

        A, (out, st) = jax.jacfwd(f, has_aux=True)(zz[:n])
        return out, A, st

    def full_eval(zz, D):
        """T^N, J1 = ∂T^N/∂(u, q1, q2) and H[k] = ∂(A d_k)/∂(u, q1, q2) for the two real
        directions D[k], in one forward-over-forward pass (with the stage-looped
        integrator for flow models: a fifth of the compile time of the unrolled stages at
        about twice the run time, and this runs once per point)."""
        def inner(zz):
            u, q = zz[:n], zz[n:]
            f = lambda uu: T_hi(jnp.concatenate([uu, q]), pvec, N)  # noqa: E731
            outs, tans = jax.vmap(lambda d: jax.jvp(lambda uu: f(uu)[0], (u,), (d,)))(D)
            st = jnp.asarray(Status.SUCCESS, jnp.int32)  # failures show as non-finite values
            stacked = jnp.concatenate([outs[:1], tans], axis=0)  # (1 + k, n)
            return stacked, (stacked, st)

        Jst, (vals, st) = jax.jacfwd(inner, has_aux=True)(zz)
        return vals[0], Jst[0], Jst[1:], st

    def evaluate(z, full, prev):
        zz = z[: n + 2]
        if full:
            # directions: the critical vector of the previous evaluation (at the same z
            # once the chord iteration has converged, so the Jacobian is then exact)
            # (one program for every kind: two directions, the second zero unless H, which
            # halves what this step compiles against one program per direction count)
            vp = prev["v"]
            out, J1, H, st = full_eval(zz, jnp.stack([vp.real, jnp.where(is_ns, vp.imag, 0.0)]))
            A = J1[:, :n]
        else:
            out, A, st = chord_eval(zz)
            J1 = jnp.zeros((n, n + 2))
            H = jnp.zeros((2, n, n + 2))
        lam = critical_multiplier(kind, z[n + 2])
        v, g, w = bordered_solve(A, lam, b, c)
        R = jnp.concatenate([out - z[:n], g.real[None], jnp.where(is_ns, g.imag, z[n + 2] - theta_fixed)[None]])
        if full:
            # rescale H from the direction used (vp) to v: H is linear in the direction
            vp = prev["v"]
            scale = jnp.vdot(vp, v) / jnp.maximum(jnp.vdot(vp, vp).real, 1e-300)
            Hc = (H[0] + 1j * H[1]) * scale
            dF = jnp.concatenate([J1 - jnp.concatenate([eye, jnp.zeros((n, 2))], axis=1), jnp.zeros((n, 1))], axis=1)
            dg = -jnp.conj(w) @ Hc  # -w^H (dA/dz) v
            dg_theta = jnp.where(is_ns, 1j * lam * jnp.vdot(w, v), 0.0)  # λ = e^{iθ} only for H
            dg = jnp.concatenate([dg, dg_theta[None]])
            rb = jnp.where(is_ns, dg.imag, e_theta)
            J = jnp.concatenate([dF, dg.real[None, :], rb[None, :]], axis=0)
            H = jnp.stack([Hc.real, Hc.imag])
        else:
            J = jnp.zeros((n + 2, m))
        return dict(R=R, J=J, st=st, A=A, H=H, v=v, w=w)

    ev_init = dict(
        R=jnp.zeros(n + 2), J=jnp.zeros((n + 2, m)), st=jnp.asarray(Status.SUCCESS, jnp.int32), A=jnp.zeros((n, n)),
        H=jnp.zeros((2, n, n + 2)), v=c.astype(jnp.complex128), w=b.astype(jnp.complex128),
    )
    cc = _corrector(evaluate, z_guess, r, r_target, Jprev, use_chord, tol, max_iter, xtol, n, n + 2, ev_init=ev_init)
    z = cc["z"]
    ev = cc["ev"]
    J, A, H, v, w = ev["J"], ev["A"], ev["H"], ev["v"], ev["w"]
    tau = jnp.linalg.solve(jnp.concatenate([J, t_ref[None, :]], axis=0), jnp.zeros(m).at[m - 1].set(1.0))
    tau = tau / jnp.linalg.norm(tau)
    mu = floquet_multipliers(A)
    theta = z[n + 2]

    # multilinear forms from the Hessian-vector products at the converged point, for the
    # unit critical vector q = v/|v| (H is linear in the direction, so H/|v| is H(q))
    vnorm = jnp.linalg.norm(v)
    v = v / vnorm
    w = w / jnp.linalg.norm(w)
    H = H / vnorm
    # the coefficients that need third derivatives are NaN here: the normal-form program
    # (_normal_form) supplies them for a PD or NS point when asked (Programs.ext_step),
    # compiled separately so that a run without such points never compiles them
    Hr, Hi = H[0][:, :n], H[1][:, :n]
    nf, monitors = codim2_parts(kind, A, theta, v, w, Hr, Hi, jnp.zeros((4, n)), False, mu=mu)
    return dict(
        z=z,
        J=J,
        tangent=tau,
        mu=mu,
        v=v,
        w=w,
        monitors=monitors,
        nf=nf,
        A=A,
        Hr=Hr,
        Hi=Hi,
        res=cc["res"],
        it=cc["it"],
        status=cc["status"],
        dq=cc["dq"],
    )


def _normal_form(T_hi, n, kind, z, A, v, w, Hr, Hi, mu, pvec, N):
    """The normal-form coefficient and the monitors of a converged PD (kind 1) or NS (2)
    point of :func:`_ext_step` with its third derivatives D³T^N[d1, d2, d3]
    (:func:`~floodjax.continuation.extended.third_derivatives`: three nested ``jax.jvp``);
    returns one vector (nf, monitors...)."""
    u_, q_ = z[:n], z[n : n + 2]
    C4 = third_derivatives(lambda uu: T_hi(jnp.concatenate([uu, q_]), pvec, N)[0], u_, v.real, v.imag, kind)
    nf, monitors = codim2_parts(kind, A, z[n + 2], v, w, Hr, Hi, C4, True, mu=mu)
    return jnp.concatenate([nf[None], monitors])


# --------------------------------------------------------------- compiling ahead of use
def _f64(*shape):
    return jax.ShapeDtypeStruct(shape, jnp.float64)


def _c128(*shape):
    return jax.ShapeDtypeStruct(shape, jnp.complex128)


def _i32():
    return jax.ShapeDtypeStruct((), jnp.int32)


def _bool():
    return jax.ShapeDtypeStruct((), jnp.bool_)


def _ext_arg_specs(n, n_pvec):
    """The argument types of the extended-system program (those :meth:`Problem.ext_step`
    passes; `n_pvec`: the length of the parameter vector, :meth:`ParamCodec.to_vec`)."""
    m = n + 3
    return (_f64(m), _f64(m), _f64(), _f64(m), _f64(n + 2, m), _bool(), _c128(n), _c128(n), _i32(), _f64(n_pvec),
            _i32(), _f64(), _i32(), _f64(), _bool())


def _nf_arg_specs(n, n_pvec):
    return (_i32(), _f64(n + 3), _f64(n, n), _c128(n), _c128(n), _f64(n, n), _f64(n, n), _c128(n), _f64(n_pvec), _i32())


_EXECUTOR = None


def _branch_arg_specs(n, n_pvec):
    """The argument types of the branch program (those :meth:`Problem.branch_step` passes)."""
    return (_f64(n + 1), _f64(n + 1), _f64(), _f64(n + 1), _f64(n, n + 1), _bool(), _f64(n_pvec), _i32(), _f64(),
            _i32(), _f64())


def _compile_async(fn, specs, key=None) -> concurrent.futures.Future:
    """:func:`~floodjax.compilation_cache.compile_program` of `fn` (``fn.lower(*specs).compile()``,
    or the exported program of `key`) in floodjax's one background thread (created on first
    use); the future's result is the compiled program, called with arguments of exactly
    these types. Tracing holds Python's lock, XLA's compilation does not: compilations
    started here overlap the caller's work on a machine with two or more cores."""
    global _EXECUTOR
    if _EXECUTOR is None:
        _EXECUTOR = concurrent.futures.ThreadPoolExecutor(max_workers=1, thread_name_prefix="floodjax-compile")
    return _EXECUTOR.submit(compile_program, fn, specs, key)


# ------------------------------------------------------------------------ branch point
def _spec_bp(n):
    return (
        ("y", (n + 2,), False),
        ("J", (n, n + 1), False),
        ("mu", (n,), True),
        ("res", (), False),
        ("it", (), False),
        ("status", (), False),
        ("dq", (), False),
    )


def _bp_newton(base, names, unflatten, n, y0, b, c, psi0, pvec, N, tol, max_iter, xtol):
    """Newton's method (:func:`floodjax.periodic.newton_solve`) on the extended system of a
    simple branch point in y = (u, q, β),
    :func:`~floodjax.continuation.extended.branch_point_residual`:

        T^N(u, q) − u + β ψ0 = 0,   g(u, q) = 0,   ⟨w(u, q), ∂T^N/∂q⟩ = 0,

    regular at a simple branch point, where β = 0 (Moore 1980, *SIAM J. Numer. Anal.* 17,
    567; Govaerts 2000, §4.3). Its Jacobian is ``jax.jacfwd`` of the residual (forward over
    forward). Converged when max|R| < tol and the last |Δq| < xtol.
    """
    eye = jnp.eye(n)
    params = unflatten(pvec)

    def evaluate(y):
        def f(y):
            R, out, J1, st = branch_point_parts(base, y[:n], y[n : n + 1], y[n + 1], params, names, N, b, c, psi0)
            return R, (R, out, J1, st)

        J, (R, out, J1, st) = jax.jacfwd(f, has_aux=True)(y)
        return R, J, (out, J1), st

    sol = newton_solve(evaluate, y0, tol=tol, max_iter=max_iter, xtol=xtol, xtol_slice=(n, n + 1))
    y, (out, J1) = sol.y, sol.aux
    J = J1 - jnp.concatenate([eye, jnp.zeros((n, 1))], axis=1)
    return dict(
        y=y, J=J, mu=floquet_multipliers(J1[:, :n]), res=jnp.max(jnp.abs(out - y[:n])), it=sol.iterations,
        status=sol.status, dq=sol.last_step,
    )


# ------------------------------------------------------------------ second derivatives
def _second_forms(T_of, n, z, D, pvec, N):
    """D²(T^N)[d, d] at z = (u, q) for each direction d (rows of D, length n+1)."""

    def f(z):
        return T_of(z, pvec, N)[0]

    def quad(d):
        g = lambda zz: jax.jvp(f, (zz,), (d,))[1]  # noqa: E731
        return jax.jvp(g, (z,), (d,))[1]

    return jax.vmap(quad)(D)
