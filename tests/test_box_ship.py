"""The original box-ship model, eqs. (3.1)-(3.6): geometry, continuity, restoring moment."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import brentq

import floodjax as fj
from floodjax.models.box_ship import BoxShipLagrangian, section_centroid, y_buoyancy


@pytest.fixture(scope="module")
def box():
    return fj.BoxShip(), fj.default_box_params(A1=0.4, A0=0.2)


def test_closed_form_matches_lagrange_equations_by_autodiff(box):
    """The fast closed-form field of ``BoxShip`` (eqs. 3.5-3.8 written out) equals Lagrange's
    equations built by autodiff of the energies (3.1)-(3.4) (``BoxShipLagrangian``, the
    reference) in both section regimes of hull and water (the states span trapezoid and
    triangle on both sides), and so does eqs. (3.5)-(3.6) as printed with the q-derivatives
    by autodiff (``explicit_vector_field``, a third route). Same equations, different
    algebra, so round-off only: 1e-12 relative to the field's magnitude (|F| up to ~60 s^-2).
    The Jacobians (what Newton, Floquet multipliers and Lyapunov tangents use) agree to
    1e-12 relative as well (|dF/du| up to ~400)."""
    m, p = box
    ref = BoxShipLagrangian()
    rng = np.random.default_rng(1)
    us = jnp.asarray(rng.uniform([-0.55, -0.6, -2, -3], [0.55, 0.6, 2, 3], size=(60, 4)))
    phi_s, chi_s = m.critical_angles(p)
    assert np.any(np.abs(us[:, 0]) > phi_s) and np.any(np.abs(us[:, 0]) < phi_s)
    assert np.any(np.abs(us[:, 1]) > chi_s) and np.any(np.abs(us[:, 1]) < chi_s)
    a = jax.jit(jax.vmap(lambda u: m.vector_field(1.3, u, p)))(us)
    b = jax.jit(jax.vmap(lambda u: ref.vector_field(1.3, u, p)))(us)
    c = jax.jit(jax.vmap(lambda u: m.explicit_vector_field(1.3, u, p)))(us)
    scale = float(jnp.max(jnp.abs(b)))
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(c, b, rtol=0, atol=1e-12 * scale)
    ja = jax.jit(jax.vmap(jax.jacfwd(lambda u: m.vector_field(1.3, u, p))))(us)
    jb = jax.jit(jax.vmap(jax.jacfwd(lambda u: ref.vector_field(1.3, u, p))))(us)
    np.testing.assert_allclose(ja, jb, rtol=0, atol=1e-12 * float(jnp.max(jnp.abs(jb))))
    # the closed-form divergence (used by the Lyapunov kernels) is the trace of that Jacobian
    dv = jax.jit(jax.vmap(lambda u: m.divergence(1.3, u, p)))(us)
    np.testing.assert_allclose(dv, jnp.trace(jb, axis1=1, axis2=2), rtol=0, atol=1e-12 * float(jnp.max(jnp.abs(jb))))


def test_lane_variant_is_the_same_field(box):
    """``BoxShip.lane_model()`` (the arrangement the lane kernels run: validity mask at the
    field's output instead of its input, a speed choice only) is the same vector field and
    divergence as ``BoxShip``: equal to round-off (1e-13 of |F|, the two differ only in
    where XLA fuses the same expressions) inside the validity range, and NaN in every
    component at the same states outside it (deck immersion, |chi| beyond its limit). A
    subclass keeps its own overrides (it is its own lane model)."""
    m, p = box
    lm = m.lane_model()
    assert isinstance(lm, fj.BoxShip) and lm.name == m.name and lm.lane_model() is lm
    rng = np.random.default_rng(7)
    deck = m.deck_immersion_angle(p)
    us = rng.uniform([-1.3 * deck, -1.5, -2, -3], [1.3 * deck, 1.5, 2, 3], size=(200, 4))
    a = np.asarray(jax.jit(jax.vmap(lambda u: m.vector_field(0.7, u, p)))(jnp.asarray(us)))
    b = np.asarray(jax.jit(jax.vmap(lambda u: lm.vector_field(0.7, u, p)))(jnp.asarray(us)))
    da = np.asarray(jax.jit(jax.vmap(lambda u: m.divergence(0.7, u, p)))(jnp.asarray(us)))
    db = np.asarray(jax.jit(jax.vmap(lambda u: lm.divergence(0.7, u, p)))(jnp.asarray(us)))
    bad = np.isnan(a).any(axis=1)
    assert 20 < bad.sum() < 180  # both sides sampled
    assert np.all(np.isnan(a[bad])) and np.all(np.isnan(b[bad])) and np.all(np.isnan(db[bad]))
    assert np.all(np.isfinite(b[~bad])) and np.all(np.isnan(da[bad]))
    scale = np.max(np.abs(a[~bad]))
    np.testing.assert_allclose(b[~bad], a[~bad], rtol=0, atol=1e-13 * scale)
    np.testing.assert_allclose(db[~bad], da[~bad], rtol=0, atol=1e-13 * np.max(np.abs(da[~bad])))

    class Sub(fj.BoxShip):
        pass

    assert type(Sub().lane_model()) is Sub


def test_default_params_overrides_and_interface():
    """``BoxShip().default_params(**overrides)`` works like the simplified model's
    ``fj.default_params(**overrides)``: overrides by name, ``ValueError`` naming an unknown
    parameter; the parameter table gives units and a source for every parameter."""
    m = fj.BoxShip()
    p = m.default_params(A1=0.2, Omega=5.0)
    assert float(p.A1) == 0.2 and float(p.Omega) == 5.0 and float(p.b_s) == 0.6
    with pytest.raises(ValueError, match="A2"):
        m.default_params(A2=0.1)
    for name, info in fj.BoxShipParams.info.items():
        assert info.source in ("paper", "chosen", "derived"), name
        assert info.units, name


def test_centroid_by_direct_integration():
    """The closed-form section centroids equal a brute-force integration of the region
    below the cut line (1e-6: midpoint rule on a 4000 x 4000 grid)."""
    b, d = 0.6, 0.15
    n = 4000
    xs = (np.arange(n) + 0.5) / n * b - b / 2
    ys = (np.arange(n) + 0.5) / n * 0.4
    X, Y = np.meshgrid(xs, ys)
    for ang in (5.0, 20.0, 30.0, 40.0, -33.0):
        t = math.tan(math.radians(ang))
        # the cut line keeps the area b*d: find its height at xi = 0
        def area(c):
            return np.mean(Y < c + X * t) * b * 0.4 - b * d

        c = brentq(area, -1.0, 1.0, xtol=1e-12)
        inside = Y < c + X * t
        xi_ref, eta_ref = X[inside].mean(), Y[inside].mean()
        xi, eta = section_centroid(t, b, d)
        assert float(xi) == pytest.approx(xi_ref, abs=2e-4)
        assert float(eta) == pytest.approx(eta_ref, abs=2e-4)


def _jumps(m, p, k, ang, base, eps):
    f = jax.jit(lambda v: m.vector_field(0.5, v, p))
    j = jax.jit(jax.jacfwd(lambda v: m.vector_field(0.5, v, p)))
    lo, hi = np.array(base, float), np.array(base, float)
    lo[k], hi[k] = ang - eps, ang + eps
    lo, hi = jnp.asarray(lo), jnp.asarray(hi)
    return f(lo) - f(hi), j(lo) - j(hi)


def test_field_continuous_across_hull_section_change(box):
    """At phi* = atan(2 d_s/b_s) (the bilge emerges) F is continuous for any velocity: the
    difference 1e-9 rad either side is O(1e-8) (slope x 2e-9), asserted < 1e-6. The
    Jacobian is continuous too (the waterline length, hence BM, is continuous); the
    second derivatives jump (checked: > 1e-2 against O(1e-5) for a smooth field)."""
    m, p = box
    phi_s, _ = m.critical_angles(p)
    dF, dJ = _jumps(m, p, 0, phi_s, [0.2, 0.15, 0.3, -0.4], 1e-9)
    assert float(jnp.max(jnp.abs(dF))) < 1e-6
    h = jax.jit(jax.jacfwd(jax.jacfwd(lambda v: m.vector_field(0.5, v, p))))
    lo = jnp.array([phi_s - 1e-7, 0.15, 0.3, -0.4])
    hi = jnp.array([phi_s + 1e-7, 0.15, 0.3, -0.4])
    assert float(jnp.max(jnp.abs(h(lo) - h(hi)))) > 1e-2


def test_field_at_water_section_change(box):
    """At chi* = atan(2 d_w/b_w) (the compartment floor runs dry) every configuration term of
    F is continuous: with chi_dot = 0 the jump is O(1e-8), asserted < 1e-6, while the
    Jacobian jumps (O(1), asserted > 1e-2).

    The velocity terms h0 of eq. (3.6) contain dq2/dchi and dq3/dchi, i.e. the second
    derivative of the water centroid, which jumps at chi* for a constant-area section (the
    free-surface length changes at a different rate on either side). So with chi_dot != 0 F
    itself jumps, by an amount proportional to chi_dot**2 (checked: doubling chi_dot
    quadruples the jump to 1e-6 relative). The paper states F is continuous there; for the
    box geometry this holds for chi_dot = 0 only.
    """
    m, p = box
    _, chi_s = m.critical_angles(p)
    dF, dJ = _jumps(m, p, 1, chi_s, [0.2, 0.15, 0.3, 0.0], 1e-9)
    assert float(jnp.max(jnp.abs(dF))) < 1e-6
    assert float(jnp.max(jnp.abs(dJ))) > 1e-2
    # velocity-dependent jump scales with chi_dot^2 (phi_dot = 0 isolates the q2', q3' terms)
    d1, _ = _jumps(m, p, 1, chi_s, [0.2, 0.15, 0.0, 0.2], 1e-12)
    d2, _ = _jumps(m, p, 1, chi_s, [0.2, 0.15, 0.0, 0.4], 1e-12)
    assert float(jnp.max(jnp.abs(d1))) > 1e-3
    np.testing.assert_allclose(d2[2:], 4.0 * d1[2:], rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("flooded", [False, True])
def test_small_angle_restoring_moment_matches_metacentric_height(flooded):
    """d²P0/dphi² at upright equals (1+rho) sigma² GM/kappa, GM = KB + BM - KG (intact: water
    held as a solid) or GM - rho/(1+rho) b_w²/(12 d_w) (flooded, water surface level).

    The box is wall-sided, so the small-angle formula is exact at phi = 0: 1e-10 relative.
    """
    m = fj.BoxShip()
    p = fj.default_box_params(KG=0.22)

    def P(ph):
        from floodjax.models.box_ship import potential_static

        return potential_static(jnp.stack([ph, ph if flooded else 0.0 * ph]), p)

    k = float(jax.jit(jax.hessian(P))(jnp.asarray(0.0)))
    sigma2 = float(p.g / p.kappa)
    expected = (1 + float(p.rho)) * sigma2 * m.metacentric_height(p, flooded=flooded) / float(p.kappa)
    assert k == pytest.approx(expected, rel=1e-10)


def test_intact_box_gz_wall_sided_formula():
    """Water-free hull (rho -> 0 in the potential): GZ = sin(phi) (GM + BM tan²(phi)/2) for a
    wall-sided section, exact in the trapezoid regime (1e-12 m)."""
    p = fj.default_box_params(rho=1e-300)  # the hull alone; rho > 0 is required by the model
    b, d, KG = 0.6, 0.15, float(p.KG)
    GM = d / 2 + b**2 / (12 * d) - KG
    BM = b**2 / (12 * d)
    dy = jax.jit(jax.grad(lambda x: y_buoyancy(x, p)))
    for deg in (3.0, 10.0, 20.0, 25.0):
        ph = math.radians(deg)
        gz = -float(dy(ph)) * float(p.kappa)
        assert gz == pytest.approx(math.sin(ph) * (GM + 0.5 * BM * math.tan(ph) ** 2), abs=1e-12)


def test_default_box_lolls_at_paper_heel():
    """The chosen default KG makes the flooded box loll to the paper's 15.4 deg (+-0.1 deg)."""
    m = fj.BoxShip()
    p = fj.default_box_params()
    phi_e = brentq(lambda a: float(m.righting_lever(a, p)[0]), math.radians(3), math.radians(25))
    assert math.degrees(phi_e) == pytest.approx(15.4, abs=0.1)
    assert m.metacentric_height(p) < 0 < m.metacentric_height(p, flooded=False)


def test_energy_conserved_without_damping_and_waves():
    """nu = 0, A1 = 0: K + P0 - A0 phi is conserved; with rtol 1e-12 over 20 s the drift is
    O(1e-11); 1e-8 allows for the kinks of the piecewise geometry."""
    m = fj.BoxShip()
    p = fj.default_box_params(nu_s=0.0, nu_w=0.0, A0=0.3, A1=0.0)
    u0 = jnp.array([0.25, 0.1, 0.0, 0.0])
    tr = fj.simulate(m, p, u0, t1=20.0, n_save=50, options=fj.IntegratorOptions(rtol=1e-12, atol=1e-12))
    assert int(tr.status) == 0
    E = jax.vmap(lambda u: m.energy(u, p))(tr.us)
    assert float(jnp.max(jnp.abs(E - E[0]))) < 1e-8


def test_leaving_the_valid_range_is_a_failure_status():
    """A heel beyond deck immersion makes the box model invalid: the integration ends with a
    failure status, not a silent result."""
    m = fj.BoxShip()
    p = fj.default_box_params(A1=30.0, Omega=2.0)
    tr = fj.simulate(m, p, jnp.array([0.2, 0.2, 0.0, 0.0]), t1=30.0, n_save=20,
                     options=fj.IntegratorOptions(max_steps=20000))
    assert int(tr.status) != 0
    assert np.isnan(np.asarray(tr.us)[-1]).any()


@pytest.mark.parametrize("change, match", [(dict(b_w=0.7), "'b_w'"), (dict(rho=0.0), "'rho'"), (dict(d_w=0.5), "deck")])
def test_box_invalid_geometry(change, match):
    with pytest.raises(ValueError, match=match):
        fj.BoxShip().validate(fj.default_box_params(**change))


def test_steps_per_period_scales_with_sloshing_frequency_and_omega():
    """The box's steps per period follow its one-period accuracy rule: proportional to the
    sloshing frequency over Ω (h·ω_s fixed), 8th-root in the accuracy (Dopri8), at least
    10; the base model states none (each path keeps its own default)."""
    m = fj.BoxShip()
    p = m.default_params()
    w_s = float(m.natural_frequencies(p)[1])
    assert 5.0 < w_s < 7.0  # the sloshing mode of the default box (5.88 rad/s)
    n35 = m.steps_per_period(p.replace(Omega=3.5))
    n15 = m.steps_per_period(p.replace(Omega=1.5))
    assert n35 == math.ceil(2 * math.pi * w_s / (3.5 * 0.35 * 1e3 ** 0.125))
    assert n15 >= 2 * n35 - 1  # ~ 1/Ω
    assert m.steps_per_period(p.replace(Omega=3.5), 1e-12) > n35
    assert m.steps_per_period(p.replace(Omega=50.0)) == 10
    with pytest.raises(ValueError, match="accuracy"):
        m.steps_per_period(p, 0.0)
    assert fj.models.Duffing().steps_per_period(fj.models.Duffing().default_params()) is None


def test_explain_failure_outside_validity():
    """A forcing far beyond the model (A1 = 30 s^-2 at Omega = 2) heels the box past deck
    immersion: explain_failure re-runs it, finds that adaptive steps leave the validity
    range too, and says so with the time, the state and what to try."""
    from floodjax.models.base import FailureReason

    m = fj.BoxShip()
    p = fj.default_box_params(A1=30.0, Omega=2.0)
    rep = m.explain_failure(p, np.array([0.2, 0.2, 0.0, 0.0]), n_periods=10)
    assert rep.reason == FailureReason.OUTSIDE_VALIDITY
    assert np.isfinite(rep.time) and rep.period >= 1
    assert "range of validity" in rep.message and "smaller" in rep.message


def test_cli_takes_the_models_steps_per_period():
    """``floodjax lyapunov``/``scan`` without --steps-per-period use the model's choice (the
    most over the given parameter points), an explicit value wins, and models that state
    none keep the old default of 10; the flooded ship's table asks for no more than 10 at
    Ω = 3.5 and the Lyapunov path's map accuracy 1e-4."""
    import argparse

    from floodjax.cli.commands.lyapunov import resolve_steps_per_period

    m = fj.BoxShip()
    ps = [m.default_params(Omega=3.5), m.default_params(Omega=2.0)]
    from floodjax.cli.commands.lyapunov import LYAPUNOV_MAP_ACCURACY

    want = max(10, m.steps_per_period(ps[1], LYAPUNOV_MAP_ACCURACY))
    assert resolve_steps_per_period(argparse.Namespace(steps_per_period=None), m, ps) == want
    assert resolve_steps_per_period(argparse.Namespace(steps_per_period=7), m, ps) == 7
    assert resolve_steps_per_period(argparse.Namespace(steps_per_period=None), fj.FloodedShip(), [fj.default_params()]) == 10
