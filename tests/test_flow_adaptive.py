"""The fused adaptive Runge–Kutta solve (`floodjax.flow.adaptive_step_solve`): its step cap
at states where the embedded error estimate vanishes, and its stop on a non-finite field."""

from typing import ClassVar

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg

import floodjax as fj
from floodjax.flow import (
    ADAPTIVE_H_MAX_FRACTION,
    adaptive_h_max,
    adaptive_step_solve,
    explicit_tableau,
    forcing_period,
)
from floodjax.status import Status

TAB = explicit_tableau(diffrax.Dopri8())


def _expm_reference(model, params, u_eq):
    """expm(J T): the exact monodromy matrix of the linearisation at an equilibrium of an
    unforced (A = 0) field, J its Jacobian (by autodiff of the field, exact)."""
    T = float(forcing_period(model, params))
    J = np.asarray(jax.jacfwd(lambda u: model.vector_field(0.0, u, params))(jnp.asarray(u_eq)))
    return scipy.linalg.expm(J * T)


def _check_map_jacobian_at_rest(model, params, u_eq):
    """Assert the adaptive `poincare_map(jacobian=True)` at the equilibrium `u_eq`
    succeeds with ∂T/∂u0 = expm(J T) to 1e-8; return the reference."""
    ref = _expm_reference(model, params, u_eq)
    r = fj.poincare_map(model, params, u_eq, jacobian=True)
    assert int(r.status) == Status.SUCCESS
    np.testing.assert_allclose(np.asarray(r.jacobian), ref, rtol=0, atol=1e-8)
    return ref


def test_linear_oscillator_at_rest_monodromy_is_expm():
    """Unforced linear oscillator started at its equilibrium: the state error estimate is
    exactly 0 on every step. The forward-mode monodromy of the adaptive map must equal the
    analytic expm(A T) (and the multipliers exp(λT) in closed form) to 1e-8; the solver's
    rtol = atol = 1e-10 is 100x tighter. Before the step cap it was off by 66 (|μ| = 40 for
    a damped oscillator with |μ| = 0.66)."""
    m = fj.LinearOscillator()
    p = m.default_params().replace(F=0.0)
    w0, z = float(p.omega0), float(p.zeta)
    A = np.array([[0.0, 1.0], [-(w0**2), -2.0 * z * w0]])
    ref = scipy.linalg.expm(A * float(forcing_period(m, p)))
    r = fj.poincare_map(m, p, jnp.zeros(2), jacobian=True)
    assert int(r.status) == Status.SUCCESS
    np.testing.assert_allclose(np.asarray(r.state), 0.0, atol=1e-14)
    np.testing.assert_allclose(np.asarray(r.jacobian), ref, rtol=0, atol=1e-8)
    orb = fj.find_periodic_orbit(m, p, jnp.zeros(2))
    assert int(orb.status) == Status.SUCCESS
    np.testing.assert_allclose(np.sort(np.abs(orb.multipliers)),
                               np.sort(np.abs(m.exact_multipliers(p))), rtol=0, atol=1e-8)
    np.testing.assert_allclose(np.asarray(orb.monodromy), ref, rtol=0, atol=1e-8)


def test_flooded_ship_at_static_heel_monodromy_is_expm():
    """Flooded ship with A1 = 0 at its static heel (an exact equilibrium, zero error
    estimate): the monodromy from `poincare_map(jacobian=True)` and from
    `find_periodic_orbit` (default adaptive options) equals expm(J T) of the field's
    linearisation to 1e-8 (measured ~7e-10 with the T/32 cap; before the cap the
    multipliers had |μ| ~ 7e4 for a stable heel)."""
    m = fj.FloodedShip()
    p = fj.default_params(A1=0.0)
    u_eq = m.rest_state(p)
    ref = _check_map_jacobian_at_rest(m, p, u_eq)
    orb = fj.find_periodic_orbit(m, p, u_eq)
    assert int(orb.status) == Status.SUCCESS
    np.testing.assert_allclose(np.asarray(orb.state), np.asarray(u_eq), atol=1e-10)
    np.testing.assert_allclose(np.asarray(orb.monodromy), ref, rtol=0, atol=1e-8)
    mu_ref = np.sort(np.abs(np.linalg.eigvals(ref)))
    np.testing.assert_allclose(np.sort(np.abs(orb.multipliers)), mu_ref, rtol=0, atol=1e-8)
    assert np.all(np.abs(orb.multipliers) < 1.0)  # the heel is stable


def test_box_ship_at_rest_multipliers_are_stable():
    """The box ship (issue 15's report) at rest with A1 = 0: multipliers from the
    linearisation, expm(J T), to 1e-8 (|μ| was 2914 before the cap)."""
    m = fj.BoxShip()
    p = m.default_params(A1=0.0)
    ref = _check_map_jacobian_at_rest(m, p, m.rest_state(p))
    assert np.all(np.abs(np.linalg.eigvals(ref)) < 1.0)  # the reference itself is stable


def test_step_cap_and_error_norm_derivative():
    """The cap is T·ADAPTIVE_H_MAX_FRACTION for a forced model, none for an autonomous
    one; the jacfwd of the solve at an exact equilibrium (error norm sqrt(0)) is finite,
    and the number of steps at rest is the cap's count (1/fraction per period) plus the
    ramp-up from the initial step."""
    m = fj.LinearOscillator()
    p = m.default_params().replace(F=0.0)
    T = float(forcing_period(m, p))
    assert float(adaptive_h_max(m, p)) == pytest.approx(T * ADAPTIVE_H_MAX_FRACTION, rel=1e-15)
    assert adaptive_h_max(fj.Lorenz(), fj.Lorenz().default_params()) is None

    def solve(u):
        return adaptive_step_solve(m.vector_field, 0.0, T, u, p, TAB, rtol=1e-10, atol=1e-10,
                                   max_steps=1000, h_max=adaptive_h_max(m, p))

    _, st, n = solve(jnp.zeros(2))
    assert int(st) == Status.SUCCESS
    # the initial guess at rest is 1e-6·T, grown 10x per step: 5 steps to reach T/32
    assert int(n) <= round(1.0 / ADAPTIVE_H_MAX_FRACTION) + 6
    J = jax.jacfwd(lambda u: solve(u)[0])(jnp.zeros(2))
    assert np.all(np.isfinite(np.asarray(J)))


class _Cliff(fj.LinearOscillator):
    """A linear oscillator whose field is NaN for x > 0.5 (a model leaving its valid range)."""

    name: ClassVar[str] = "test_cliff"

    def vector_field_given_forcing(self, t, u, p, f):
        out = super().vector_field_given_forcing(t, u, p, f)
        return jnp.where(u[0] > 0.5, jnp.nan, out)


def test_nonfinite_field_stops_at_once():
    """A field that returns NaN beyond x = 0.5, started at x = 1 (first step NaN) and at
    x = 0.4 with v = 2 (crosses into the NaN region mid-solve): the adaptive solve ends
    with Status.NONFINITE after the first failing step, not MAX_STEPS_REACHED after
    shrinking the step max_steps times; `integrate`/`poincare_map` report NONFINITE and
    a NaN state."""
    m = _Cliff()
    p = m.default_params()
    T = float(forcing_period(m, p))
    _, st, n = adaptive_step_solve(m.vector_field, 0.0, T, jnp.array([1.0, 0.0]), p, TAB,
                                   rtol=1e-10, atol=1e-10, max_steps=5000)
    assert int(st) == Status.NONFINITE and int(n) == 1
    y, st, n = adaptive_step_solve(m.vector_field, 0.0, T, jnp.array([0.4, 2.0]), p, TAB,
                                   rtol=1e-10, atol=1e-10, max_steps=5000)
    assert int(st) == Status.NONFINITE and int(n) < 100
    assert np.all(np.isfinite(np.asarray(y)))  # the last accepted state, before the cliff
    r = fj.poincare_map(m, p, jnp.array([0.4, 2.0]))
    assert int(r.status) == Status.NONFINITE
    assert np.all(np.isnan(np.asarray(r.state)))
