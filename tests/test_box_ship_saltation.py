"""The box ship's saltation hook: the jump of the flow's Jacobian where the water crosses
its section change chi* (the vector field jumps there when chi_dot != 0)."""

import diffrax
import jax.numpy as jnp
import numpy as np
import pytest

import floodjax as fj
from floodjax.lyapunov.lanes import make_lane_integrator
from floodjax.models.box_ship import BoxShip


class _NoSaltation(BoxShip):
    """The box without its saltation hook (what the Lyapunov kernels did before)."""

    def saltation(self, t, u0, u1, h, params):
        return None


@pytest.fixture(scope="module")
def box():
    return fj.BoxShip(), fj.default_box_params(A1=0.419, Omega=4.698)


@pytest.mark.parametrize("side", [1.0, -1.0])
@pytest.mark.parametrize("outward", [True, False])
def test_saltation_column_is_the_field_jump_over_chi_dot(box, side, outward):
    """(S - I) e_chi * chi_dot equals f(after) - f(before) of the closed-form field, evaluated
    at chi* -/+ delta (delta = 1e-8 rad, so the smooth part of the difference is
    |dF/dchi| * 2 delta ~ 1e-5 against a jump of O(1); asserted to 1e-4 relative), on both
    signs of chi and in both directions; the other columns are zero (the state and the
    configuration part of the field are continuous at chi*)."""
    m, p = box
    _, chi_s = m.critical_angles(p)
    d = 1e-8
    chi_dot = 0.8 * side * (1.0 if outward else -1.0)
    inner = jnp.array([0.2, side * (chi_s - d), 0.3, chi_dot])
    outer = jnp.array([0.2, side * (chi_s + d), 0.3, chi_dot])
    u0, u1 = (inner, outer) if outward else (outer, inner)
    h = 2 * d / abs(chi_dot)
    D = np.asarray(m.saltation(0.0, u0, u1, h, p))
    jump = np.asarray(m.vector_field(0.0, u1, p) - m.vector_field(0.0, u0, p))
    assert np.max(np.abs(jump)) > 0.5  # the jump is O(1) at this chi_dot
    np.testing.assert_allclose(D[:, 1] * chi_dot, jump, rtol=1e-4, atol=1e-4 * np.max(np.abs(jump)))
    assert np.all(D[:, [0, 2, 3]] == 0.0)


def test_no_crossing_no_saltation(box):
    """A step that stays on one side of chi* (trapezoid or triangle) gets no correction."""
    m, p = box
    for chi in (0.05, 0.3):
        u0 = jnp.array([0.1, chi, 0.2, 0.5])
        u1 = jnp.array([0.11, chi + 0.01, 0.2, 0.5])
        assert np.all(np.asarray(m.saltation(0.0, u0, u1, 0.02, p)) == 0.0)


def test_lane_tangent_matches_finite_differences_across_chi_star(box):
    """One forcing period of the Lyapunov kernels' tangent (LaneIntegrator at 160 steps)
    from an attractor state whose period crosses chi* twice, against central differences
    (eps = 1e-6) of the adaptive Poincare map at rtol = atol = 1e-12 (an independent
    reference: the adaptive steps resolve the crossing, the map is continuous). With the
    saltation the error is first order in h (Dopri8: 4e-2, 1.1e-2, 3.4e-3 at 40, 160, 640
    steps; Tsit5: 2.0e-2, 3.2e-3 at 160, 640, on |J| ~ 3): asserted < 0.05 at 160 steps;
    without it the error is 2.5 at every step count (asserted > 1, so the check
    discriminates). Tsit5 here: the saltation does not depend on the tableau, and its
    program compiles in half the time of Dopri8's (the cost of this test)."""
    m, p = box
    opts = fj.IntegratorOptions(rtol=1e-12, atol=1e-12)
    u = jnp.asarray(fj.simulate(m, p, m.rest_state(p), n_periods=60, n_save=2, options=opts).us[-1])
    eps = 1e-6
    J = np.zeros((4, 4))
    for j in range(4):
        e = np.zeros(4)
        e[j] = eps
        a = np.asarray(fj.poincare_map(m, p, u + e, options=opts).state)
        b = np.asarray(fj.poincare_map(m, p, u - e, options=opts).state)
        J[:, j] = (a - b) / (2 * eps)
    pb = p.replace(Omega=jnp.array([float(p.Omega)]))

    def tangent(model):
        sysi = make_lane_integrator(model, steps_per_period=160, solver=diffrax.Tsit5())
        _, h = sysi.period_and_step(pb)
        fr = sysi.forcing(pb, u[:, None])
        y = sysi.advance(sysi.tangent_field(pb, h, 4, False, fr), (u[:, None], jnp.eye(4)[:, :, None]), pb, h, fr)
        return np.asarray(y[1][:, :, 0])

    assert np.max(np.abs(tangent(m) - J)) < 0.05
    assert np.max(np.abs(tangent(_NoSaltation()) - J)) > 1.0
