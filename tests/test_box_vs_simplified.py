"""The Fig. 10b comparison of the box-ship and the simplified model (issue 15, item 4):
the symmetry that licenses the half-period map for the box at A0 = 0, and the located
bifurcation points of both models checked independently of the continuation bookkeeping.

The quick example (examples/box_vs_simplified_fig10b.py, FLOODJAX_QUICK=1) runs once per
module; its located points are re-checked here against the extended-system residuals
(floodjax.continuation.extended) and against the eigenvalues of a monodromy matrix
computed afresh (jax.jacfwd of the map, numpy eigenvalues).
"""

import math
import runpy
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import floodjax as fj
from floodjax.continuation import BifurcationKind, check_half_period_symmetry, extended, half_period_map
from floodjax.flow import IntegratorOptions, explicit_tableau, fixed_step_solve, integrate

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "box_vs_simplified_fig10b.py"


def _box_states(p, n, rng):
    """Random states of the box in every section regime: |χ| below and above χ*, |φ|
    below and above φ* (inside the validity range), rates up to 2 rad/s."""
    box = fj.BoxShip()
    phi_s, chi_s = box.critical_angles(p)
    deck = box.deck_immersion_angle(p)
    phi = rng.uniform(-0.95 * deck, 0.95 * deck, n)
    chi = np.concatenate([rng.uniform(-chi_s, chi_s, n // 2), rng.choice([-1, 1], n - n // 2) * rng.uniform(chi_s, 1.2, n - n // 2)])
    rates = rng.uniform(-2.0, 2.0, (n, 2))
    u = np.column_stack([phi, chi, rates])
    assert np.any(np.abs(phi) > phi_s) and np.any(np.abs(phi) < phi_s)
    return u


def test_box_field_half_period_symmetric_at_A0_0():
    """F(t + π/Ω, −u) = −F(t, u) for the box's closed-form field at A0 = 0, evaluated at
    200 random states covering both section regimes of hull and water (|χ| on both sides
    of χ*) and random times: the relative violation is round-off (< 1e-13; |F| ~ 1–100).
    The same check with A0 = 0.5 fails by O(A0) (so the check can fail), and
    ``check_half_period_symmetry``, which ``half_period_map`` runs, passes."""
    box = fj.BoxShip()
    rng = np.random.default_rng(7)
    p = box.default_params(A0=0.0, A1=0.35, Omega=5.0, psi=0.3)
    half = math.pi / 5.0
    f = jax.jit(jax.vmap(box.vector_field, in_axes=(0, 0, None)))
    u = _box_states(p, 200, rng)
    t = rng.uniform(0.0, 2 * half, 200)
    a = np.asarray(f(jnp.asarray(t), jnp.asarray(u), p))
    b = np.asarray(f(jnp.asarray(t + half), jnp.asarray(-u), p))
    assert np.all(np.isfinite(a))
    viol = np.max(np.abs(a + b), axis=1) / (1.0 + np.max(np.abs(a), axis=1))
    assert np.max(viol) < 1e-13
    p_bias = p.replace(A0=0.5)
    a = np.asarray(f(jnp.asarray(t), jnp.asarray(u), p_bias))
    b = np.asarray(f(jnp.asarray(t + half), jnp.asarray(-u), p_bias))
    assert np.max(np.abs(a[:, 2] + b[:, 2])) > 0.1  # 2 A0 / M-ish: the bias breaks it
    assert check_half_period_symmetry(box, p) < 1e-12
    assert check_half_period_symmetry(box, p_bias) > 1e-3


def test_box_flow_half_period_symmetric_and_Q_squared_is_T():
    """On the flow, not only the field: φ_{π/Ω → 2π/Ω}(−u) = −φ_{0 → π/Ω}(u) for the box
    at A0 = 0, integrated (fixed Dopri8 steps, 15 per half period, stages in a loop) from
    a state near upright whose water sweeps through ±χ*, so both section regimes and the
    switch are exercised: agreement to 1e-12 (the two solves are the same arithmetic on
    mirrored states if and only if the field is symmetric). And the half-period map
    composed with itself is the stroboscopic map: Q(Q(u)) = T(u) with the same steps, to
    1e-12."""
    box = fj.BoxShip()
    p = box.default_params(A0=0.0, A1=0.3, Omega=5.0)
    half = math.pi / 5.0
    u = jnp.array([0.05, 0.0, 0.4, 1.5])
    fixed = IntegratorOptions(steps_per_period=30, rolled=True)
    a, sa = integrate(box, p, u, 0.0, half, options=fixed, n_fixed_steps=15)
    b, sb = integrate(box, p, -u, half, 2 * half, options=fixed, n_fixed_steps=15)
    assert int(sa) == fj.Status.SUCCESS and int(sb) == fj.Status.SUCCESS
    chi_star = box.critical_angles(p)[1]
    assert abs(float(a[1])) > chi_star  # the water passed the section change
    assert np.max(np.abs(np.asarray(a) + np.asarray(b))) < 1e-12
    Q = half_period_map(box, options=fixed)
    q1, _ = Q(u, p)
    q2, _ = Q(q1, p)
    t1, st = integrate(box, p, u, 0.0, 2 * half, options=fixed, n_fixed_steps=30)
    assert int(st) == fj.Status.SUCCESS
    assert np.max(np.abs(np.asarray(q2) - np.asarray(t1))) < 1e-12


@pytest.fixture(scope="module")
def quick_sets(quick_env):
    """The quick example's bifurcation sets of both models (one run per module)."""
    return runpy.run_path(str(EXAMPLE), run_name="__example__")["main"]()


def test_example_quick(quick_sets, quick_env, capsys):
    """Smoke run of the example in quick mode: both models give an I¹ curve through
    Ω = 5 (the period doubling of the heeled period-1 solution), every curve point
    converged (residuals < 1e-10), the figure and both .npz files are written."""
    for which in ("simplified", "box"):
        bset = quick_sets[which]
        assert bset.curves_of(BifurcationKind.PERIOD_DOUBLING, 1)
        assert all(np.all(c.residuals < 1e-10) for c in bset.curves)
        assert (quick_env / f"box_vs_simplified_{which}.npz").stat().st_size > 1000
    assert (quick_env / "box_vs_simplified_fig10b.png").stat().st_size > 10_000


@pytest.mark.parametrize("which", ["simplified", "box"])
def test_located_points_satisfy_extended_systems(quick_sets, which):
    """Each located G/I point of each model (on the quick run's branches: I¹ of the heeled
    period-1 solution, G² of the period-2 branch switched onto at I¹) satisfies the fold or
    period-doubling extended system of floodjax.continuation.extended, re-evaluated here
    from the point's state, parameter and border vectors: max residual < 1e-9 (the
    continuation converges to 1e-11; radians and rad/s). And, independently of the
    bordered systems: the eigenvalues of ∂Q^N/∂u (jax.jacfwd of the map, numpy
    eigenvalues) include +1 (G) or −1 (I) to 1e-7 (for a simple eigenvalue the error is
    of the order of the map's round-off, ~1e-12). The map is the one the continuation
    programs use (stages in a loop: cheaper to compile)."""
    bset = quick_sets[which]
    pts = [(sp, b) for b in bset.branches for sp in b.special_points
           if sp.located and sp.kind in (BifurcationKind.FOLD, BifurcationKind.PERIOD_DOUBLING)]
    kinds = {(sp.kind, sp.solution_period) for sp, _ in pts}
    assert {(BifurcationKind.PERIOD_DOUBLING, 1), (BifurcationKind.FOLD, 2)} <= kinds, kinds
    programs = {}
    for sp, br in pts:
        system, names = br.system, tuple(sp.parameters)
        key = (sp.kind, sp.period)
        if key not in programs:
            fn = extended.fold_residual if sp.kind == BifurcationKind.FOLD else extended.period_doubling_residual

            def check(z, b, c, params, fn=fn, N=sp.period, n=len(sp.state)):
                r = fn(z, params, T=system.base_for_programs, parameters=names, period=N, b=b, c=c)
                q = extended.set_parameters(params, names, z[n:])

                def power(u):
                    for _ in range(N):
                        u = system.base_for_programs(u, q)[0]
                    return u

                return r, jax.jacfwd(power)(z[:n])

            programs[key] = jax.jit(check)
        z, b, c = extended.point_unknowns(sp)
        r, A = programs[key](jnp.asarray(z), jnp.asarray(np.real(b)), jnp.asarray(np.real(c)), br.params)
        assert np.max(np.abs(np.asarray(r))) < 1e-9, (sp.describe(), r)
        target = 1.0 if sp.kind == BifurcationKind.FOLD else -1.0
        mu = np.linalg.eigvals(np.asarray(A))
        assert np.min(np.abs(mu - target)) < 1e-7, (sp.describe(), mu)


def test_adaptive_cross_check_reproduces_a_smooth_model(quick_sets):
    """The example's adaptive cross-check (adaptive Dopri8 at rtol 1e-12, Jacobians by
    central differences, secant in A1), the method docs/box_vs_simplified.md uses to
    measure the box's error at χ*, re-locates the simplified model's I¹ point at Ω = 5
    (a smooth model: there the fixed-step continuation is accurate to ~1e-10) to 1e-7 in
    A1 (the difference Jacobian's error is ~1e-6 in the multiplier, dμ/dA1 ~ 10)."""
    ns = runpy.run_path(str(EXAMPLE), run_name="__lib__")
    sp = next(sp for b in quick_sets["simplified"].branches for sp in b.special_points
              if sp.located and sp.kind == BifurcationKind.PERIOD_DOUBLING and sp.solution_period == 1)
    amap = ns["AdaptiveMap"]("simplified", 1)
    a1, u = amap.period_doubling_a1(5.0, sp.parameters["A1"] * (1 + 1e-3), np.asarray(sp.state))
    assert abs(a1 - sp.parameters["A1"]) < 1e-7
    assert np.max(np.abs(u - sp.state)) < 1e-6


@pytest.mark.slow
def test_forward_mode_jacobian_misses_the_saltation_at_chi_star():
    """Why the box's bifurcation values are off where its orbits cross χ*
    (docs/box_vs_simplified.md): the field jumps there (for χ̇ ≠ 0), and the derivative of
    an integrator that does not locate the switch misses the saltation term. Over a short
    interval (1e-4 s) that crosses χ* once with χ̇ = 1 rad/s, the true Jacobian of the flow
    (central differences of adaptive Dopri8 at rtol 1e-13, which resolves the switch) minus
    the forward-mode Jacobian (fixed steps; adaptive steps without event location miss it
    the same way: the term is absent from the derivative of any step) is the saltation S − I =
    (F⁺ − F⁻) e_χᵀ / χ̇ (Müller 1995, Int. J. Non-Linear Mech. 30, 611) up to O(Δt‖∂F/∂u‖):
    its χ̈–χ entry to 1 % (measured 0.07 %), the rest below 2e-3 (measured 4e-4); from a
    state that does not reach χ* the two Jacobians agree to 1e-6."""
    box = fj.BoxShip()
    p = box.default_params(A0=0.0, A1=0.0, Omega=5.0)
    chi_s = box.critical_angles(p)[1]
    dt = 1e-4
    adaptive = IntegratorOptions(rtol=1e-13, atol=1e-13)
    fixed = IntegratorOptions(steps_per_period=20, rolled=True)
    flow = jax.jit(lambda u: integrate(box, p, u, 0.0, dt, options=adaptive)[0])
    # the plain fixed steps (no event: floodjax's maps locate the switch, tests/test_event_switch.py)
    tab = explicit_tableau(fixed.solver)
    jac_fixed = jax.jit(jax.jacfwd(lambda u: fixed_step_solve(box.vector_field, 0.0, dt, u, p, 4, tab, rolled=True)))
    jac_event = jax.jit(jax.jacfwd(lambda u: integrate(box, p, u, 0.0, dt, options=fixed, n_fixed_steps=4)[0]))

    def jac_true(u, h=1e-7):
        return np.stack([(np.asarray(flow(u + h * e)) - np.asarray(flow(u - h * e))) / (2 * h) for e in np.eye(4)], 1)

    u_cross = jnp.array([0.25, chi_s - 0.5e-4, 0.0, 1.0])  # reaches χ* after 5e-5 s
    jump = (np.asarray(box.vector_field(0.0, u_cross.at[1].set(chi_s + 1e-12), p))
            - np.asarray(box.vector_field(0.0, u_cross.at[1].set(chi_s - 1e-12), p))) / 1.0
    assert abs(jump[3]) > 1.0 and np.all(np.abs(jump[:3]) < 1e-6)  # the jump is in χ̈
    J = jac_true(u_cross)
    D = J - np.asarray(jac_fixed(u_cross))
    assert abs(D[3, 1] - jump[3]) < 0.01 * abs(jump[3])
    D[3, 1] = 0.0
    assert np.max(np.abs(D)) < 2e-3
    # with the event located in the fixed steps the Jacobian is the true one, to the error
    # of the differences of adaptive steps that straddle the switch (measured 9e-6)
    assert np.max(np.abs(J - np.asarray(jac_event(u_cross)))) < 5e-5
    u_away = u_cross.at[1].set(chi_s - 5e-3)  # moves 1e-4 rad: stays below χ*
    assert np.max(np.abs(jac_true(u_away) - np.asarray(jac_fixed(u_away)))) < 1e-6
