"""Event-located switches inside the fixed-step solve (floodjax.flow.fixed_step_solve with a
Switch; models declare one by AbstractFlowModel.switching_function).

Reference system: a linear oscillator whose damping jumps at x = x*,

    x'' + c x' + k x = 0,  c = c1 (x < x*), c2 (x > x*),

solved exactly piecewise (matrix exponentials, the crossing time by Brent's method to
1e-15), with the exact Jacobian of the flow across the switch
expm(A2 (T − t_c)) S expm(A1 t_c), S = I + (f⁺ − f⁻) ∇gᵀ / (∇g · f⁻) the saltation matrix
(Müller 1995, Int. J. Non-Linear Mech. 30, 611; Leine & Nijmeijer 2004, §2.5). The field
jumps by −(c2 − c1) x' at the switch, like the box ship's at χ* (∝ χ̇²).
"""

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg as sl
import scipy.optimize as so

import floodjax as fj
from floodjax.flow import IntegratorOptions, Switch, explicit_tableau, fixed_step_solve, integrate, model_switch

K, C1, C2, XS = 1.0, 0.1, 1.5, 0.5
A1 = np.array([[0.0, 1.0], [-K, -C1]])
A2 = np.array([[0.0, 1.0], [-K, -C2]])
U0 = np.array([0.3, 1.0])  # crosses x* once, at t_c = 0.2103, and stays above it up to T
T_END = 1.0


def _g(u, args):
    return u[0] - XS


def _field_on_side(t, u, args, side):
    c = jnp.where(side, C2, C1)
    return jnp.stack([u[1], -K * u[0] - c * u[1]])


def _field(t, u, args):
    return _field_on_side(t, u, args, u[0] > XS)


SWITCH = Switch(_g, _field_on_side)


def _exact(u0, T=T_END):
    """(u(T), ∂u(T)/∂u0, t_c) of the piecewise-linear oscillator from u0 (one crossing)."""
    u0 = np.asarray(u0, float)
    tc = so.brentq(lambda t: (sl.expm(A1 * t) @ u0)[0] - XS, 1e-6, T, xtol=1e-16, rtol=1e-15)
    uc = sl.expm(A1 * tc) @ u0
    fm, fp = A1 @ uc, A2 @ uc
    S = np.eye(2) + np.outer(fp - fm, [1.0, 0.0]) / fm[0]
    E2 = sl.expm(A2 * (T - tc))
    return E2 @ uc, E2 @ S @ sl.expm(A1 * tc), tc


def _solve(solver, n, switch, rolled=False):
    tab = explicit_tableau(solver)
    return jax.jit(lambda u: fixed_step_solve(_field, 0.0, T_END, u, None, n, tab, rolled=rolled, switch=switch))


def test_reference_crosses_once():
    """The reference orbit crosses x* once, transversally, and stays above it (else the
    piecewise solution above would not be exact)."""
    ue, _, tc = _exact(U0)
    assert 0.1 < tc < 0.5
    uc = sl.expm(A1 * tc) @ U0
    xs = [(sl.expm(A2 * (t - tc)) @ uc)[0] for t in np.linspace(tc, T_END, 101)[1:]]
    assert min(xs) > XS + 1e-3 and uc[1] > 0.5


def test_event_restores_the_order_of_the_method():
    """With the event the map converges at the method's order across the switch (Bosh3,
    order 3: error ratio 8 when h halves, measured 7.9–8.2; accepted 6.5–9.5); without it
    the error is first order, O(h ΔF) (measured 2e-3 to 5e-3 at these h, erratic ratios as
    the switch moves within its step): at least 100× the event's error at 32 steps."""
    ue, _, _ = _exact(U0)
    err_ev, err_pl = [], []
    for n in (16, 32, 64):
        err_ev.append(np.max(np.abs(np.asarray(_solve(diffrax.Bosh3(), n, SWITCH)(jnp.asarray(U0))) - ue)))
        err_pl.append(np.max(np.abs(np.asarray(_solve(diffrax.Bosh3(), n, None)(jnp.asarray(U0))) - ue)))
    ratios = np.array(err_ev[:-1]) / np.array(err_ev[1:])
    assert np.all((ratios > 6.5) & (ratios < 9.5)), ratios
    assert min(err_pl) > 1e-4 and err_pl[1] > 100 * err_ev[1], (err_pl, err_ev)


def test_event_order_five_tsit5():
    """Tsit5 (order 5) with the event: ratio ≈ 32 when h halves (measured 37–42 at 8–32
    steps; accepted 24–50)."""
    ue, _, _ = _exact(U0)
    e = [np.max(np.abs(np.asarray(_solve(diffrax.Tsit5(), n, SWITCH)(jnp.asarray(U0))) - ue)) for n in (8, 16, 32)]
    r = np.array(e[:-1]) / np.array(e[1:])
    assert np.all((r > 24) & (r < 50)), (e, r)


def test_jacobian_contains_the_saltation():
    """Forward mode through the located step gives the exact saltation-corrected Jacobian
    (Dopri8, 16 steps: the flow is resolved to round-off; measured 2e-16, asserted 1e-12),
    reverse mode the same; without the event the Jacobian misses S − I (an error of
    order (c2 − c1) = 1.4, asserted > 0.1)."""
    _, Je, _ = _exact(U0)
    f_ev = _solve(diffrax.Dopri8(), 16, SWITCH)
    J = np.asarray(jax.jacfwd(f_ev)(jnp.asarray(U0)))
    assert np.max(np.abs(J - Je)) < 1e-12
    Jr = np.asarray(jax.jacrev(f_ev)(jnp.asarray(U0)))
    assert np.max(np.abs(Jr - Je)) < 1e-12
    Jp = np.asarray(jax.jacfwd(_solve(diffrax.Dopri8(), 16, None))(jnp.asarray(U0)))
    assert np.max(np.abs(Jp - Je)) > 0.1


def test_rolled_stages_agree():
    """The rolled stages (rk_step's fori_loop, what continuation's high-order programs use)
    give the same located map to round-off (1e-13)."""
    a = np.asarray(_solve(diffrax.Dopri8(), 16, SWITCH)(jnp.asarray(U0)))
    b = np.asarray(_solve(diffrax.Dopri8(), 16, SWITCH, rolled=True)(jnp.asarray(U0)))
    assert np.max(np.abs(a - b)) < 1e-13


def test_second_and_third_derivatives():
    """The map is smooth through the located switch to the order continuation uses: its
    second derivative (jacfwd∘jacfwd) equals central differences of the exact Jacobian
    (step 1e-5: measured 6e-11; asserted 1e-8), and its third
    derivative (three nested jacfwd, as the normal-form coefficients use) second
    differences of the exact Jacobian (step 1e-4: measured 8e-8 on |D³| = 1.4; asserted 1e-5)."""
    f = _solve(diffrax.Dopri8(), 16, SWITCH)
    u = jnp.asarray(U0)
    H = np.asarray(jax.jacfwd(jax.jacfwd(f))(u))
    d = 1e-5
    H_ref = np.stack([(_exact(U0 + d * e)[1] - _exact(U0 - d * e)[1]) / (2 * d) for e in np.eye(2)], -1)
    assert np.max(np.abs(H - H_ref)) < 1e-8
    D3 = np.asarray(jax.jit(jax.jacfwd(jax.jacfwd(jax.jacfwd(f))))(u))
    d = 1e-4
    D3_ref = np.zeros((2, 2, 2, 2))
    for i, ei in enumerate(np.eye(2)):
        for j, ej in enumerate(np.eye(2)):
            D3_ref[:, :, i, j] = (_exact(U0 + d * (ei + ej))[1] - _exact(U0 + d * (ei - ej))[1]
                                  - _exact(U0 - d * (ei - ej))[1] + _exact(U0 - d * (ei + ej))[1]) / (4 * d * d)
    assert np.all(np.isfinite(D3)) and np.max(np.abs(D3 - D3_ref)) < 1e-5


def test_continuous_model_compiles_the_same_program():
    """A model without a switching function (FloodedShip) gets no Switch, and its fixed-step
    map is the plain steps: the program has no event branch (no ``cond``), and its values
    equal the plain fixed-step solve bit for bit; the box's program has the branch."""
    m = fj.FloodedShip()
    p = m.default_params()
    u = jnp.array([0.1, 0.0, 0.0, 0.0])
    assert model_switch(m, u, p) is None
    opts = IntegratorOptions(steps_per_period=20)
    tab = explicit_tableau(opts.solver)

    def mapped(model, params, u):
        return integrate(model, params, u, 0.0, 1.0, options=opts, n_fixed_steps=20)[0]

    assert "cond" not in str(jax.make_jaxpr(lambda u: mapped(m, p, u))(u))
    a = np.asarray(jax.jit(lambda u: mapped(m, p, u))(u))
    b = np.asarray(jax.jit(lambda u: fixed_step_solve(m.vector_field, 0.0, 1.0, u, p, 20, tab))(u))
    assert np.array_equal(a, b)
    box = fj.BoxShip()
    assert "cond" in str(jax.make_jaxpr(lambda u: mapped(box, box.default_params(), u))(u))


def test_box_field_on_each_side():
    """BoxShip's one-sided fields: on its own side each equals vector_field bit for bit (200
    random states in both regimes); at χ = χ* they differ only in the accelerations, by the
    jump that BoxShip.saltation applies to tangents (its χ column times χ̇; the saltation
    locates the crossing on a cubic over a 1e-9 step: agreement to 1e-6), and each side's
    field is continuous across χ* (the extension is smooth: change below 1e-6 over ±1e-9)."""
    box = fj.BoxShip()
    p = box.default_params(A0=0.0, A1=0.2, Omega=5.0)
    rng = np.random.default_rng(0)
    for _ in range(200):
        u = jnp.asarray(rng.uniform(-0.4, 0.4, 4))
        side = bool(box.switching_function(u, p) > 0)
        assert np.array_equal(np.asarray(box.vector_field(0.3, u, p)), np.asarray(box.vector_field_on_side(0.3, u, p, side)))
    chi_s = box.critical_angles(p)[1]
    assert abs(float(box.switching_function(jnp.array([0.0, chi_s, 0.0, 0.0]), p))) < 1e-15
    u = jnp.array([0.25, chi_s, 0.1, 1.2])
    lo, hi = (np.asarray(box.vector_field_on_side(0.0, u, p, s)) for s in (False, True))
    jump = hi - lo
    assert np.all(jump[:2] == 0) and abs(jump[3]) > 1.0
    S = np.asarray(box.saltation(0.0, u.at[1].add(-1e-9), u.at[1].add(1e-9), 1.6e-9, p))
    assert np.max(np.abs(S[2:, 1] * u[3] - jump[2:])) < 1e-6
    for s in (False, True):
        a = np.asarray(box.vector_field_on_side(0.0, u.at[1].add(-1e-9), p, s))
        b = np.asarray(box.vector_field_on_side(0.0, u.at[1].add(1e-9), p, s))
        assert np.max(np.abs(a - b)) < 1e-6


@pytest.mark.slow
def test_box_map_at_a_crossing_orbit_against_adaptive():
    """The box's one-period map (fixed Dopri8, 60 steps per period, the continuation
    default) at the end of its plain-step I¹ curve (Ω = 5.629, an orbit that crosses χ* twice
    per period) against adaptive Dopri8 at rtol = atol = 1e-12 (1e-13 agrees with it to 2e-12):
    with the event the value agrees to 1e-10 (measured 2e-12) and the Jacobian to central
    differences of the adaptive map (step 1e-6; their own error is ~1e-5) to 1e-4
    (measured 1.5e-5), the multipliers to 1e-4 (measured 4e-6); the plain fixed steps are
    off by 4.5e-4 in the value and 2.3 in the Jacobian."""
    box = fj.BoxShip()
    p = box.default_params(A0=0.0, A1=0.33779905, Omega=5.6294114)
    u = jnp.array([0.25232463, 0.31552335, -0.05786169, -0.47525123])
    Tp = 2 * np.pi / 5.6294114
    ad = jax.jit(lambda u: integrate(box, p, u, 0.0, Tp, options=IntegratorOptions(rtol=1e-12, atol=1e-12))[0])
    ua = np.asarray(ad(u))
    h = 1e-6
    Ja = np.stack([(np.asarray(ad(u + h * e)) - np.asarray(ad(u - h * e))) / (2 * h) for e in np.eye(4)], 1)
    opts = IntegratorOptions(steps_per_period=60, rolled=True)
    ev = jax.jit(lambda u: integrate(box, p, u, 0.0, Tp, options=opts, n_fixed_steps=60)[0])
    v, J = np.asarray(ev(u)), np.asarray(jax.jit(jax.jacfwd(ev))(u))
    assert np.max(np.abs(v - ua)) < 1e-10
    assert np.max(np.abs(J - Ja)) < 1e-4
    mu, mu_a = np.sort_complex(np.linalg.eigvals(J)), np.sort_complex(np.linalg.eigvals(Ja))
    assert np.max(np.abs(mu - mu_a)) < 1e-4
    tab = explicit_tableau(opts.solver)
    pl = np.asarray(jax.jit(lambda u: fixed_step_solve(box.vector_field, 0.0, Tp, u, p, 60, tab, rolled=True))(u))
    assert np.max(np.abs(pl - ua)) > 1e-5
