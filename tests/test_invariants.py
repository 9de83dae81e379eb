"""Invariants checked on random states and parameters (hypothesis)."""

import math

import diffrax
import jax
import jax.numpy as jnp
from hypothesis import given
from hypothesis import strategies as st

import floodjax as fj
from floodjax.flow import explicit_tableau, fixed_step_solve

M = fj.FloodedShip()
P = fj.default_params()
TAB = explicit_tableau(diffrax.Dopri8())
PERIOD = 2 * math.pi / 3.5


@jax.jit
def _energy_drift(u0, A0, c1):
    p = P.replace(nu_phi=0.0, nu_theta=0.0, A1=0.0, A0=A0, c1=c1)
    u1 = fixed_step_solve(M.vector_field, 0.0, 10 * PERIOD, u0, p, 1200, TAB)
    return M.energy(u1, p) - M.energy(u0, p), M.energy(u0, p)


@jax.jit
def _liouville(u0, A1, nu):
    p = P.replace(A1=A1, nu_phi=nu, nu_theta=nu)

    def aug(t, y, args):
        u = y[:4]
        return jnp.concatenate([M.vector_field(t, u, args), M.divergence(t, u, args)[None]])

    def T(u):
        return fixed_step_solve(M.vector_field, 0.0, PERIOD, u, p, 60, TAB)

    J = jax.jacfwd(T)(u0)
    y = fixed_step_solve(aug, 0.0, PERIOD, jnp.concatenate([u0, jnp.zeros(1)]), p, 60, TAB)
    return jnp.linalg.slogdet(J)[1], y[4]


angles = st.floats(-0.5, 0.5)
rates = st.floats(-1.5, 1.5)


@given(angles, angles, rates, rates, st.floats(0.0, 1.0), st.floats(0.0, 1.5))
def test_energy_is_conserved_without_damping_and_waves(phi, theta, dphi, dtheta, A0, c1):
    """nu = 0, A1 = 0: K + P1 - A0 phi is conserved over 10 periods for any start and any
    admissible c1 (Dopri8 with 120 steps per period: drift ~1e-13 of E; 1e-9 asserted)."""
    dE, E0 = _energy_drift(jnp.array([phi, theta, dphi, dtheta]), A0, c1)
    assert abs(float(dE)) < 1e-9 * max(1.0, abs(float(E0)))


@given(angles, angles, rates, rates, st.floats(0.0, 0.8), st.floats(0.0, 0.2))
def test_liouville_on_random_states(phi, theta, dphi, dtheta, A1, nu):
    """log det dT/du0 = integral of div F along the trajectory, for any start, forcing and
    damping (same 60-step Dopri8 discretisation for both sides: ~1e-12; 1e-8 asserted)."""
    logdet, integral = _liouville(jnp.array([phi, theta, dphi, dtheta]), A1, nu)
    assert abs(float(logdet) - float(integral)) < 1e-8 * max(1.0, abs(float(integral)))
