"""The original box-ship model with flooded water, eqs. (3.1)–(3.8) of the paper.

A box-shaped hull (breadth b_s, draft d_s, freeboard f_r, centre of gravity G_s at height
KG above the keel, radius of gyration κ, mass M) carries a flooded compartment of breadth
b_w, centred, with its floor at height h_w above the keel and water depth d_w (mass m,
ρ = m/M). Assumptions (paper, §3a): only roll and the water are modelled (sway and heave
neglected); the water surface is flat with slope χ relative to the body; the water moves as
a particle at its centroid G_w; the forcing moment is A0 + A1 sin(Ωt + ψ); damping is
linear in φ̇ and χ̇. State ``u = (φ, χ, φ̇, χ̇)`` [rad, rad/s]; the simplified model's θ is
χ − φ (the surface inclination in the fixed frame, cf. eq. 3.12).

Lengths are normalised by κ and masses by M; σ = sqrt(g/κ). With the origin at G_s and the
body-to-space rotation of eq. (3.2),

    K = ½ φ̇² + ½ ρ |d x_Gw/dt|²,   x_Gw = R(φ) (ξ_G(χ), η_G(χ)),
    P = −(1 + ρ) σ² y_B(φ) + ρ σ² y_Gw(φ, χ) − φ (A0 + A1 sin(Ωt + ψ)),
    D = ½ ν_s φ̇² + ½ ν_w χ̇².

**Two evaluations of the same equations.**

- :class:`BoxShip` (the model used everywhere): eqs. (3.5)–(3.8) written out in closed
  form (:func:`explicit_field_given_forcing`): the section centroids and their first two
  derivatives in the angle from the formulas below, q1, q2, q3 of eq. (3.4) and their
  χ-derivatives from those, M0⁻¹ as the explicit 2×2 inverse. It is branch-free (both
  section regimes computed, picked by ``jnp.where``) and contains no autodiff, so it
  costs about as much as the simplified model's field, compiles as quickly, and runs in
  floodjax's fused Runge–Kutta kernels (``fused_kernels = True``).
- :class:`BoxShipLagrangian` (the reference): Lagrange's equations built by autodiff of
  K, P, D above (:func:`floodjax.models.lagrangian_vector_field`), which nests three
  levels of differentiation at every evaluation. A test checks the two agree to 1e-12 in
  both section regimes, and ``explicit_vector_field`` (eqs. 3.5–3.6 with the
  q-derivatives by autodiff) as a third route.

**Geometry.** Both sections (the immersed hull and the water) are a rectangle of fixed area
cut by a straight line. For a wall-sided box the cut passes through the centre line at the
upright level while the section is a trapezoid (wall-sided formula, exact), and the section
becomes a triangle at tan φ* = 2 d_s/b_s (hull; the bilge emerges) and tan χ* = 2 d_w/b_w
(water; the floor runs dry), after which the triangle keeps its area. The vector field is
continuous across φ* and χ*, its derivatives are not (the paper's reason to simplify the
model, §3b). Precisely, for this geometry: at χ* the Jacobian ∂F/∂u jumps (through the
velocity terms h0, which hold the third derivative of the water centroid); at φ* the
waterline length, hence the metacentric radius, is continuous, so ∂F/∂u is continuous and
the second derivatives jump (the paper states the Jacobian is discontinuous at both).

The hull's deck edge must stay dry: the model is valid for |φ| below the deck-immersion
angle :meth:`BoxShip.deck_immersion_angle`; outside it (and for |χ| ≥ 80°) the vector field
returns NaN, so an integration that leaves the valid range ends with a failure status
instead of silently continuing (:meth:`BoxShip.explain_failure` says where and why). The
compartment is treated as open above (no ceiling).

**Default geometry (chosen; the paper does not give its box model's dimensions).** A box of
model scale 1:35.6 (the scale of the paper's box model): b_s = 0.60 m, d_s = 0.15 m,
f_r = 0.20 m (full scale 21.4 m × 5.3 m draft), κ = 0.20 m, compartment b_w = 0.50 m,
h_w = 0.03 m, d_w = 0.05 m, ρ = 0.1, and KG derived so that the flooded box lolls to
φe = 15.4° in still water (the heel the paper reports at A0 = 0): KG = 0.26473 m
(fluid GM −0.0035 m upright; GM with the water frozen +0.029 m, so the intact box is
upright-stable). These numbers make a plausible experiment-scale box with the paper's heel
angle; they are not the authors' model. With them the water section is already a triangle
at the loll angle (χ* = 11.3° < 15.4°), and the hull's bilge emerges at φ* = 26.6°.
"""

from __future__ import annotations

import math
from typing import ClassVar, NamedTuple, Optional

import jax
import jax.numpy as jnp
import numpy as np

from .base import (
    AbstractFlowModel,
    AbstractParams,
    Bound,
    FailureReason,
    ParamInfo,
    ValidityRange,
    param_field,
)
from .flooded_ship import GRAVITY, Equilibrium
from .lagrangian import lagrangian_vector_field

#: |χ| beyond which the box model refuses to evaluate (tan χ grows without bound) [rad]
CHI_LIMIT = math.radians(80.0)

#: the largest h·ω_s (fixed step h [s] times the sloshing frequency ω_s [rad/s] at the
#: rest state) at which one forcing period of Dopri8 is accurate to 1e-12 (max-norm) for
#: motions that stay in one section regime of the water. Measured (``benchmarks/
#: bench_box_ship.py --accuracy``: attractor states of the default box for Ω ∈ {1.5, 2,
#: 3.5, 5, 7} rad/s, error against 1000 steps): 1e-12 needs Ω·n ≈ 105 rad/s steps per
#: period at every Ω, i.e. h·ω_s ≈ 2π·5.88/105 = 0.35. Dopri8's error scales as h⁸, so
#: an accuracy ε needs h·ω_s ≤ 0.35 (ε/1e-12)^(1/8).
STEP_SLOSH_PRODUCT_1E12 = 0.35
#: the fewest fixed steps per period :meth:`BoxShip.steps_per_period` returns (chosen)
MIN_STEPS_PER_PERIOD = 10
#: the largest h·ω_s of fixed steps for motions that cross the water's section change χ*
#: (:meth:`BoxShip.crossing_steps_per_period`). Chosen from the survival check of
#: ``benchmarks/bench_box_ship.py --crossing`` (16×16 grid of the default window, 300
#: periods from the rest state, against adaptive Dopri8 at rtol = atol = 1e-9): of the
#: 238 points the adaptive solution keeps inside the validity range, fixed steps at
#: h·ω_s = 1.0 / 0.5 / 0.3 (mean 12 / 19 / 32 steps per period) lose 90 / 60 / 20 to a
#: spurious blow-up with Dopri8 and 69 / 21 / 3 with Tsit5 (half the stages: the scans
#: use it), and none survives where the adaptive solution leaves the range. At the
#: switch the field jumps, so the fixed-step error is first order there whatever the
#: method; the blow-ups start when a step straddling χ* kicks χ̇ and the χ̇² terms of the
#: triangle regime amplify it (Dopri8's large stage coefficients amplify the kick more;
#: December 2026).
STEP_SLOSH_PRODUCT_CROSSING = 0.3
#: parameters that do not change the box's sloshing frequency at its rest state
_FORCING_ONLY = ("Omega", "A1", "psi")


class BoxShipParams(AbstractParams):
    """Parameters of the box-ship model: geometry in metres, the rest as in the paper."""

    b_s: jnp.ndarray = param_field()
    d_s: jnp.ndarray = param_field()
    f_r: jnp.ndarray = param_field()
    KG: jnp.ndarray = param_field()
    kappa: jnp.ndarray = param_field()
    b_w: jnp.ndarray = param_field()
    h_w: jnp.ndarray = param_field()
    d_w: jnp.ndarray = param_field()
    rho: jnp.ndarray = param_field()
    g: jnp.ndarray = param_field()
    nu_s: jnp.ndarray = param_field()
    nu_w: jnp.ndarray = param_field()
    A0: jnp.ndarray = param_field()
    A1: jnp.ndarray = param_field()
    Omega: jnp.ndarray = param_field()
    psi: jnp.ndarray = param_field()

    bounds: ClassVar[dict[str, Bound]] = {
        "b_s": Bound(0.0, low_open=True),
        "d_s": Bound(0.0, low_open=True),
        "f_r": Bound(0.0, low_open=True),
        "kappa": Bound(0.0, low_open=True),
        "b_w": Bound(0.0, low_open=True),
        "h_w": Bound(0.0),
        "d_w": Bound(0.0, low_open=True),
        "rho": Bound(0.0, low_open=True),
        "g": Bound(0.0, low_open=True),
        "nu_s": Bound(0.0),
        "nu_w": Bound(0.0),
        "Omega": Bound(0.0, low_open=True),
    }
    info: ClassVar[dict[str, ParamInfo]] = {
        "b_s": ParamInfo("m", "breadth of the hull", "chosen", "0.60 m: a box at the paper's box-model scale 1:35.6"),
        "d_s": ParamInfo("m", "draft (ship and water together)", "chosen", "0.15 m"),
        "f_r": ParamInfo("m", "freeboard", "chosen", "0.20 m: deck immersion at 34.2°"),
        "KG": ParamInfo("m", "height of the ship's centre of gravity above the keel", "derived",
                        "0.26473 m: the flooded box lolls to the paper's 15.4° at A0 = 0"),
        "kappa": ParamInfo("m", "radius of gyration of the ship in roll", "chosen", "0.20 m"),
        "b_w": ParamInfo("m", "breadth of the flooded compartment", "chosen", "0.50 m"),
        "h_w": ParamInfo("m", "height of the compartment floor above the keel", "chosen", "0.03 m"),
        "d_w": ParamInfo("m", "depth of the flooded water (upright)", "chosen", "0.05 m"),
        "rho": ParamInfo("-", "mass ratio m/M of water to ship", "paper", "0.1 (§4a)"),
        "g": ParamInfo("m/s²", "gravitational acceleration", "chosen", "standard gravity"),
        "nu_s": ParamInfo("1/s", "roll damping coefficient", "paper", "0.05 (the ν_φ of Figs 10–12)"),
        "nu_w": ParamInfo("1/s", "water damping coefficient", "paper", "0.05 (the ν_θ of Figs 10–12)"),
        "A0": ParamInfo("1/s²", "constant heel moment", "paper", "0 (Fig. 10)"),
        "A1": ParamInfo("1/s²", "amplitude of the wave-exciting moment", "chosen",
                        "0.3 s⁻²: the simplified model's default, inside the paper's range 0–1.5 s⁻² (§3a)"),
        "Omega": ParamInfo("rad/s", "wave frequency", "paper", "3.5 rad/s (Fig. 12)"),
        "psi": ParamInfo("rad", "phase of the wave-exciting moment", "chosen", "0"),
    }

    def _check_consistency(self) -> None:
        b_s, b_w = np.asarray(self.b_s), np.asarray(self.b_w)
        if np.any(b_w > b_s):
            raise ValueError(f"parameter 'b_w' = {float(np.max(b_w)):g} m must not exceed b_s = {float(np.min(b_s)):g} m")
        top = np.asarray(self.h_w) + np.asarray(self.d_w)
        if np.any(top >= np.asarray(self.d_s) + np.asarray(self.f_r)):
            raise ValueError("parameters 'h_w' + 'd_w' (water level) must lie below the deck d_s + f_r")

    @property
    def sigma(self):
        """σ = sqrt(g/κ) [s⁻¹]."""
        return jnp.sqrt(self.g / self.kappa)


def default_box_params(**overrides) -> BoxShipParams:
    """The default (chosen) box geometry of the module docstring, ν = 0.05, Ω = 3.5,
    A0 = 0, A1 = 0.3 (the simplified model's default forcing); keyword arguments override
    values by name (``ValueError`` for an unknown name)."""
    p = BoxShipParams(
        b_s=0.60,
        d_s=0.15,
        f_r=0.20,
        KG=0.26473,
        kappa=0.20,
        b_w=0.50,
        h_w=0.03,
        d_w=0.05,
        rho=0.1,
        g=GRAVITY,
        nu_s=0.05,
        nu_w=0.05,
        A0=0.0,
        A1=0.3,
        Omega=3.5,
        psi=0.0,
    )
    return p.replace(**overrides) if overrides else p


# ----------------------------------------------------------------------------- geometry
def section_centroid(slope, breadth, depth):
    """Centroid (ξ, η) of a b × d rectangle's area b·d below a line of slope ``slope``
    (= tan of the angle) in body coordinates, origin at the centre of the bottom.

    Trapezoid (|slope| ≤ 2d/b, the line through (0, d)): ξ = b² t/(12 d),
    η = d/2 + b² t²/(24 d). Triangle (|slope| > 2d/b, at the lower corner on the side the
    line dips toward, the +ξ side for slope > 0): legs x = sqrt(2bd/|t|) along the
    bottom and z = sqrt(2bd|t|) up the side, centroid (b/2 − x/3, z/3), mirrored for t < 0.
    Continuous at |t| = 2d/b (both give (±b/6, 2d/3)). Traceable and differentiable.
    """
    xi, eta, _, _ = _section(slope, breadth, depth)
    return xi, eta


def _section(t, b, d):
    """(ξ, η, w, m) of the section below a cut of slope t (see :func:`section_centroid`).

    w = ∂ξ/∂t: the centroid moves along the cut line, (∂ξ/∂t, ∂η/∂t) = w (1, t), as for
    any cut of constant area; trapezoid w = b²/(12 d), triangle w = k a^(−3/2)/6 with
    a = |t|, k = sqrt(2 b d). With α the cut angle (t = tan α) the centroid's α-derivative
    is μ (cos α, sin α) with μ = w sec³α, and m = (dμ/dα)/μ: 3t (trapezoid),
    1.5 (t − 1/t) (triangle). w is continuous at |t| = t* = 2d/b, m jumps there.

    Branch-free: both regimes evaluated (:func:`_section_branch`) and picked by
    ``jnp.where``, the triangle's slope clamped away from zero so that no inf or NaN
    enters a derivative of the unused branch.
    """
    return _section_branch(t, b, d, jnp.abs(t) > 2.0 * d / b)


def _rot(phi, xi, eta):
    """Eq. (3.2): body (ξ, η) to space (x, y)."""
    c, s = jnp.cos(phi), jnp.sin(phi)
    return c * xi + s * eta, -s * xi + c * eta


def buoyancy_centre_body(phi, p: BoxShipParams):
    """Centre of buoyancy in body coordinates relative to G_s, normalised by κ."""
    xi, eta = section_centroid(jnp.tan(phi), p.b_s, p.d_s)
    return xi / p.kappa, (eta - p.KG) / p.kappa


def water_centroid_body(chi, p: BoxShipParams):
    """Water centroid (ξ_G, η_G)(χ) in body coordinates relative to G_s, normalised by κ."""
    xi, eta = section_centroid(jnp.tan(chi), p.b_w, p.d_w)
    return xi / p.kappa, (p.h_w + eta - p.KG) / p.kappa


def y_buoyancy(phi, p: BoxShipParams):
    """y_B(φ): height of the centre of buoyancy above G_s in the fixed frame (units of κ)."""
    xi, eta = buoyancy_centre_body(phi, p)
    return _rot(phi, xi, eta)[1]


def _x_water(q, p):
    xi, eta = water_centroid_body(q[1], p)
    x, y = _rot(q[0], xi, eta)
    return jnp.stack([x, y])


def _kinetic(q, qd, p):
    _, v = jax.jvp(lambda qq: _x_water(qq, p), (q,), (qd,))
    return 0.5 * qd[0] ** 2 + 0.5 * p.rho * jnp.sum(v**2)


def potential_static(q, p: BoxShipParams):
    """P0 = P_s + P_w = −(1+ρ)σ² y_B(φ) + ρσ² y_Gw(φ, χ) [s⁻²] (eq. 3.1, no forcing)."""
    s2 = p.g / p.kappa
    return -(1.0 + p.rho) * s2 * y_buoyancy(q[0], p) + p.rho * s2 * _x_water(q, p)[1]


def forcing_moment(t, p: BoxShipParams):
    """The forcing moment A0 + A1 sin(Ωt + ψ) [s⁻²] (paper, §3a)."""
    return p.A0 + p.A1 * jnp.sin(p.Omega * t + p.psi)


def _potential_given_forcing(f, q, p):
    """P = P0 − φ f with the forcing moment f given."""
    return potential_static(q, p) - q[0] * f


def _dissipation(q, qd, p):
    return 0.5 * p.nu_s * qd[0] ** 2 + 0.5 * p.nu_w * qd[1] ** 2


# Lagrange's equations with the forcing value in place of time: lagrangian_vector_field
# passes its first argument to the potential only, and time enters P through the moment.
_lagrangian_field_given_forcing = lagrangian_vector_field(_kinetic, _potential_given_forcing, _dissipation)


# ----------------------------------------------------------------------------- closed form
class _Sections(NamedTuple):
    """What the closed-form field needs of the two sections at (φ, χ), lengths in κ, body
    frame, origin G_s: sin/cos of φ and χ; the centre of buoyancy (X_B, E_B); the water
    centroid (X, E), its rate μ along the surface (∂(ξ_G, η_G)/∂χ = μ (cos χ, sin χ)) and
    μ' = dμ/dχ."""

    sp: jnp.ndarray
    cp: jnp.ndarray
    sc: jnp.ndarray
    cc: jnp.ndarray
    XB: jnp.ndarray
    EB: jnp.ndarray
    X: jnp.ndarray
    E: jnp.ndarray
    mu: jnp.ndarray
    dmu: jnp.ndarray


def _sections(phi, chi, p, water_triangle=None) -> _Sections:
    """The sections at (φ, χ); `water_triangle` (a traced bool) imposes the water
    section's regime instead of choosing it by χ (:func:`explicit_field_on_side`)."""
    sp, cp = jnp.sin(phi), jnp.cos(phi)
    sc, cc = jnp.sin(chi), jnp.cos(chi)
    ik = 1.0 / p.kappa
    xb, eb, _, _ = _section(sp / cp, p.b_s, p.d_s)
    if water_triangle is None:
        xw, ew, w, m = _section(sc / cc, p.b_w, p.d_w)
    else:
        xw, ew, w, m = _section_branch(sc / cc, p.b_w, p.d_w, water_triangle)
    mu = w * ik / (cc * cc * cc)
    return _Sections(sp, cp, sc, cc, xb * ik, (eb - p.KG) * ik, xw * ik, (p.h_w + ew - p.KG) * ik, mu, mu * m)


def _restoring(g: _Sections, p):
    """r0 of eq. (3.6) = (∂P0/∂φ, ∂P0/∂χ) [s⁻²].

    ∂y_B/∂φ = −cos φ ξ_B − sin φ η_B (the terms in ∂ξ_B/∂φ, ∂η_B/∂φ of the printed
    formula cancel: the centre of buoyancy moves along the waterline), and
    −∂ξ_G/∂χ sin φ + ∂η_G/∂χ cos φ = μ sin(χ − φ)."""
    s2 = p.g / p.kappa
    rho = p.rho
    r1 = s2 * ((1.0 + rho) * (g.cp * g.XB + g.sp * g.EB) - rho * (g.X * g.cp + g.E * g.sp))
    r2 = s2 * rho * g.mu * (g.sc * g.cp - g.cc * g.sp)
    return r1, r2


def _water_inertia(g: _Sections):
    """q1, q2, q3 of eq. (3.4) and their χ-derivatives, from (ξ_G', η_G') = μ (cos χ, sin χ):
    with P = ξ_G cos χ + η_G sin χ and Q = η_G cos χ − ξ_G sin χ, q1 = ξ_G² + η_G², q2 = μ Q,
    q3 = μ², q1' = 2 μ P, q2' = μ' Q − μ P, q3' = 2 μ μ'."""
    P = g.X * g.cc + g.E * g.sc
    Q = g.E * g.cc - g.X * g.sc
    q = (g.X * g.X + g.E * g.E, g.mu * Q, g.mu * g.mu)
    dq = (2.0 * g.mu * P, g.dmu * Q - g.mu * P, 2.0 * g.mu * g.dmu)
    return q, dq


def explicit_field_given_forcing(f, u, p: BoxShipParams):
    """du/dt of eqs. (3.5)–(3.8) in closed form, given the forcing moment `f` [s⁻²].

    M0 Φ̈ = f e1 − N0 Φ̇ − h0 − r0 with M0, h0, r0 of eq. (3.6) from the section geometry
    (:func:`section_centroid` and the rate of the water centroid along its surface),
    solved with the explicit inverse of the 2×2 matrix (det M0 > 0 for ρ > 0: K is
    positive definite). No autodiff and no branches: about 60 operations, two sines and
    two cosines per evaluation, so it compiles quickly when unrolled in Runge–Kutta
    stages. No validity mask (see :meth:`BoxShip.vector_field_given_forcing`)."""
    return _field_from_sections(f, u, _sections(u[0], u[1], p), p)


def explicit_divergence(u, p: BoxShipParams):
    """tr ∂F/∂u of :func:`explicit_field_given_forcing` in closed form [s⁻¹] (the forcing
    does not enter). Only the accelerations depend on the rates, M0 depends on the angles
    alone, and b = (b1, b2) is quadratic in the rates, so tr ∂F/∂u = [M0⁻¹ ∂b/∂Φ̇]₁₁ +
    [M0⁻¹ ∂b/∂Φ̇]₂₂ with ∂b1/∂φ̇ = −ν_s − ρ q1' χ̇, ∂b1/∂χ̇ = −ρ (q1' φ̇ + 2 q2' χ̇),
    ∂b2/∂φ̇ = ρ q1' φ̇, ∂b2/∂χ̇ = −ν_w − ρ q3' χ̇. Used by the Lyapunov kernels' divergence
    integral (instead of four Jacobian-vector products per stage)."""
    dphi, dchi = u[2], u[3]
    g = _sections(u[0], u[1], p)
    rho = p.rho
    (q1, q2, q3), (dq1, dq2, dq3) = _water_inertia(g)
    b1p = -p.nu_s - rho * dq1 * dchi
    b1c = -rho * (dq1 * dphi + 2.0 * dq2 * dchi)
    b2p = rho * dq1 * dphi
    b2c = -p.nu_w - rho * dq3 * dchi
    m11, m12, m22 = 1.0 + rho * q1, rho * q2, rho * q3
    return (m22 * b1p - m12 * b2p + m11 * b2c - m12 * b1c) / (m11 * m22 - m12 * m12)


def static_moment(phi, p: BoxShipParams):
    """dP0/dφ along χ = φ (the water surface level) [s⁻²]: the ship's static righting
    moment per unit roll inertia; a static equilibrium under A0 solves
    ``static_moment(φ) = A0``. Vectorised over `phi`."""
    phi = jnp.asarray(phi, jnp.float64)
    r1, r2 = _restoring(_sections(phi, phi, p), p)
    return r1 + r2


def _deck_angle(p: BoxShipParams):
    """Heel at which the deck edge immerses (traceable; see BoxShip.deck_immersion_angle)."""
    b, d, D = p.b_s, p.d_s, p.d_s + p.f_r
    # trapezoid regime: the waterline reaches the deck edge at tan φ = 2 f_r / b
    t_trap = 2.0 * p.f_r / b
    # triangle regime: the triangle's side leg z = sqrt(2 b d tan φ) reaches the deck height D
    t_tri = D**2 / (2.0 * b * d)
    t_star = 2.0 * d / b
    t = jnp.where(t_trap <= t_star, t_trap, t_tri)
    return jnp.arctan(t)


class _AbstractBoxShip(AbstractFlowModel):
    """What :class:`BoxShip` and :class:`BoxShipLagrangian` share: state, parameters,
    forcing hook, validity range, statics, geometry. The two differ in how they evaluate
    the vector field only."""

    state_names: ClassVar[tuple[str, ...]] = ("phi", "chi", "phi_dot", "chi_dot")
    angle_states: ClassVar[tuple[int, ...]] = (0, 1, 2, 3)
    params_class: ClassVar[type] = BoxShipParams
    frequency_parameter: ClassVar[str] = "Omega"
    amplitude_parameter: ClassVar[str] = "A1"
    #: the default scan window [rad/s, s⁻²] (chosen: it spans the roll (2.65 rad/s) and
    #: sloshing (5.88 rad/s) resonances of the default box, with the amplitudes of the
    #: simplified model's window)
    parameter_window: ClassVar[dict] = {"Omega": (2.0, 7.0), "A1": (0.0, 0.8)}

    def default_params(self, **overrides) -> BoxShipParams:
        """:func:`default_box_params` (keyword arguments override values by name)."""
        return default_box_params(**overrides)

    def _valid(self, u, p):
        return (jnp.abs(u[0]) < _deck_angle(p)) & (jnp.abs(u[1]) < CHI_LIMIT)

    def _mask(self, u, p):
        """`u` inside the validity range, NaN (every component) outside it. Masking the
        field's input instead of its output (``jnp.where(valid, F(u), nan)``) gives the
        same NaN field outside the range, and lets XLA fuse the field with the Runge–Kutta
        stage sums: the output select split each stage into twice as many kernels, and
        doubled the cost of a fixed Dopri8 step (10.2 → 5.0 µs, December 2026). On lanes
        (a batch with tangents) the output select is the faster one
        (:meth:`lane_model`)."""
        return u + jnp.where(self._valid(u, p), 0.0, jnp.nan)

    def forcing(self, t, p):
        """The forcing moment A0 + A1 sin(Ωt + ψ) [s⁻²]."""
        return forcing_moment(t, p)

    def explicit_vector_field(self, t, u, p):
        """Eqs. (3.5)–(3.6) as printed, with q1, q2, q3 of eq. (3.4) and their χ-derivatives
        and ∂y_B/∂φ by autodiff of the centroids (a third evaluation route, for tests)."""
        phi, chi, dphi, dchi = u[0], u[1], u[2], u[3]
        s2 = p.g / p.kappa
        rho = p.rho

        def xi_eta(c):
            return jnp.stack(water_centroid_body(c, p))

        (xi, eta), (dxi, deta) = jax.jvp(xi_eta, (chi,), (1.0,))

        def qs(c):
            (x, e), (dx, de) = jax.jvp(xi_eta, (c,), (1.0,))
            return jnp.stack([x**2 + e**2, dx * e - x * de, dx**2 + de**2])

        q, dq = jax.jvp(qs, (chi,), (1.0,))
        q1, q2, q3 = q[0], q[1], q[2]
        dq1, dq2, dq3 = dq[0], dq[1], dq[2]
        M0 = jnp.array([[1.0 + rho * q1, rho * q2], [rho * q2, rho * q3]])
        N0 = jnp.array([p.nu_s * dphi, p.nu_w * dchi])
        h0 = jnp.array(
            [rho * (dq1 * dphi * dchi + dq2 * dchi**2), 0.5 * rho * (-dq1 * dphi**2 + dq3 * dchi**2)]
        )
        dyB = jax.grad(lambda ph: y_buoyancy(ph, p))(phi)
        r0 = s2 * jnp.array(
            [
                -(1.0 + rho) * dyB - rho * (xi * jnp.cos(phi) + eta * jnp.sin(phi)),
                rho * (-dxi * jnp.sin(phi) + deta * jnp.cos(phi)),
            ]
        )
        f = jnp.array([forcing_moment(t, p), 0.0])
        acc = jnp.linalg.solve(M0, -N0 - h0 - r0 + f)
        out = jnp.concatenate([jnp.stack([dphi, dchi]), acc])
        return jnp.where(self._valid(u, p), out, jnp.nan)

    def saltation(self, t, u0, u1, h, params):
        """(S − I) of a step from `u0` to `u1` that crosses the water's section change
        |χ| = χ* (:meth:`AbstractFlowModel.saltation`; zeros for a step that does not).

        At χ* the rate μ' of the water centroid's speed along its path jumps (trapezoid
        μ'/μ = 3t, triangle 1.5 (t − 1/t), at t = ±t* = ±2 d_w/b_w), so the velocity terms
        h0 of eq. (3.6) jump by Δh1 = ρ Δq2' χ̇², Δh2 = ½ ρ Δq3' χ̇² (q2' = μ'Q − μP,
        q3' = 2μμ'; q1' = 2μP is continuous) and the accelerations by
        Δ(φ̈, χ̈) = −M0⁻¹ Δh0, while the state and the rest of the field are continuous.
        With g(u) = |χ| − χ*, ∇g · f⁻ = sign(χ) χ̇, so S − I has one nonzero column, the
        χ column: (0, 0, Δφ̈, Δχ̈)/χ̇ (∝ χ̇: it vanishes at a grazing crossing). The
        crossing point is located on the cubic Hermite interpolant of χ over the step
        (end values and rates, two Newton iterations; no extra field evaluations), the
        rates there interpolated linearly. A step that crosses both +χ* and −χ* (χ
        through zero) is not detected: it needs |Δχ| > 2χ* = 22.6° within one step."""
        p = params
        t_star = 2.0 * p.d_w / p.b_w
        chi_s = jnp.arctan(t_star)
        sgn = jnp.where(u0[1] + u1[1] >= 0, 1.0, -1.0)
        g0, g1 = sgn * u0[1] - chi_s, sgn * u1[1] - chi_s
        cross = g0 * g1 < 0
        d0, d1 = sgn * u0[3] * h, sgn * u1[3] * h
        th = jnp.clip(g0 / jnp.where(cross, g0 - g1, 1.0), 0.0, 1.0)
        for _ in range(2):  # Newton on the Hermite cubic of g over the step
            th2, th3 = th * th, th * th * th
            H = (2 * th3 - 3 * th2 + 1) * g0 + (th3 - 2 * th2 + th) * d0 + (3 * th2 - 2 * th3) * g1 + (th3 - th2) * d1
            dH = (6 * th2 - 6 * th) * (g0 - g1) + (3 * th2 - 4 * th + 1) * d0 + (3 * th2 - 2 * th) * d1
            th = jnp.clip(th - H / jnp.where(dH == 0, 1.0, dH), 0.0, 1.0)
        th2, th3 = th * th, th * th * th
        phi_c = ((2 * th3 - 3 * th2 + 1) * u0[0] + (th3 - 2 * th2 + th) * u0[2] * h
                 + (3 * th2 - 2 * th3) * u1[0] + (th3 - th2) * u1[2] * h)
        dchi_c = (1.0 - th) * u0[3] + th * u1[3]
        gs = _sections(phi_c, sgn * chi_s, p)
        rho = p.rho
        # jump of μ'/μ crossing outward (trapezoid -> triangle), signed with χ; inward: minus
        dm = -1.5 * sgn * (t_star + 1.0 / t_star) * jnp.where(g1 > 0, 1.0, -1.0)
        (q1, q2, q3), _ = _water_inertia(gs)
        Q = gs.E * gs.cc - gs.X * gs.sc
        dmu = gs.mu * dm
        # Δh / χ̇ (Δh ∝ χ̇²)
        dh1 = rho * dmu * Q * dchi_c
        dh2 = rho * gs.mu * dmu * dchi_c
        m11, m12, m22 = 1.0 + rho * q1, rho * q2, rho * q3
        inv_det = 1.0 / (m11 * m22 - m12 * m12)
        c_phi = -(m22 * dh1 - m12 * dh2) * inv_det
        c_chi = -(m11 * dh2 - m12 * dh1) * inv_det
        col = jnp.stack([jnp.zeros_like(c_phi), jnp.zeros_like(c_phi), c_phi, c_chi])
        col = jnp.where(cross, col, 0.0)
        return jnp.zeros((4, 4), col.dtype).at[:, 1].set(col)

    def energy(self, u, p):
        """K + P0 − A0 φ (conserved when ν_s = ν_w = 0 and A1 = 0)."""
        q, qd = u[:2], u[2:]
        return _kinetic(q, qd, p) + potential_static(q, p) - p.A0 * q[0]

    def mass_matrix(self, u, p):
        """M0(χ) of eq. (3.6) [dimensionless]."""
        (q1, q2, q3), _ = _water_inertia(_sections(u[0], u[1], p))
        rho = p.rho
        return jnp.stack([jnp.stack([1.0 + rho * q1, rho * q2]), jnp.stack([rho * q2, rho * q3])])

    # ------------------------------------------------------------------ statics
    def static_equilibria(self, params: Optional[BoxShipParams] = None, *, A0: Optional[float] = None) -> list:
        """All static equilibria under the constant moment A0 (A1 = 0, at rest, the water
        surface level: χ = φ), sorted by φ.

        Roots of :func:`static_moment` (φ) = A0 for |φ| below the deck-immersion angle, found
        on a grid of 2000 points and refined by bisection to 1e-13 rad; each with its
        stability (the Hessian of P0 in (φ, χ) is positive definite) and its linearised
        natural frequencies from det(K − ω² M0) = 0 (the lower is the roll mode, the higher
        the water's sloshing mode).

        **Returns** a list of :class:`~floodjax.models.Equilibrium` (``theta`` = χ − φ = 0).
        """
        p = self.default_params() if params is None else params
        if A0 is not None:
            p = p.replace(A0=A0)
        self.validate(p)
        lim = 0.999 * self.deck_immersion_angle(p)
        grid = np.linspace(-lim, lim, 2000)
        g = np.asarray(_static_moment_jit(jnp.asarray(grid), p)) - float(p.A0)
        idx = np.nonzero(np.sign(g[:-1]) * np.sign(g[1:]) <= 0)[0]
        if idx.size == 0:
            return []
        lo, hi = grid[idx].copy(), grid[idx + 1].copy()
        glo = g[idx].copy()
        pad = np.zeros(grid.size)
        for _ in range(50):  # bisection, all brackets at once, in the grid-sized program
            mid = 0.5 * (lo + hi)
            pad[: mid.size] = mid
            gm = np.asarray(_static_moment_jit(jnp.asarray(pad), p))[: mid.size] - float(p.A0)
            left = np.sign(gm) == np.sign(glo)
            lo, glo = np.where(left, mid, lo), np.where(left, gm, glo)
            hi = np.where(left, hi, mid)
        roots = np.unique(np.round(0.5 * (lo + hi), 13))
        out = []
        for phi in roots:
            u = jnp.array([phi, phi, 0.0, 0.0])
            K = np.asarray(_stiffness_jit(u, p))
            M = np.asarray(self.mass_matrix(u, p))
            stable = bool(np.all(np.linalg.eigvalsh(0.5 * (K + K.T)) > 0))
            w2 = np.sort(np.real(np.linalg.eigvals(np.linalg.solve(M, K))))
            freqs = np.sqrt(w2) if stable else np.full(2, np.nan)
            chk = self.check_validity(np.asarray(u), p)
            out.append(Equilibrium(float(phi), 0.0, stable, K, freqs, chk.ok, chk.message))
        return out

    def rest_state(self, params: BoxShipParams):
        """At rest at the largest stable static heel under A0 with the water level (χ = φ)
        (:meth:`static_equilibria`): the natural start for simulations and Newton; the
        upright state if there is no stable equilibrium."""
        eqs = [e for e in self.static_equilibria(params) if e.stable]
        if not eqs:
            return jnp.zeros(4)
        phi = max(eqs, key=lambda e: e.phi).phi
        return jnp.array([phi, phi, 0.0, 0.0])

    def natural_frequencies(self, params: BoxShipParams) -> np.ndarray:
        """Linearised natural frequencies [rad/s] (roll, sloshing) at :meth:`rest_state`
        (NaN if the rest state is not a stable equilibrium)."""
        eqs = [e for e in self.static_equilibria(params) if e.stable]
        if not eqs:
            return np.full(2, np.nan)
        return np.asarray(max(eqs, key=lambda e: e.phi).natural_frequencies)

    def steps_per_period(self, params: BoxShipParams, accuracy: float = 1e-9) -> int:
        """Fixed Dopri8 steps per forcing period for a one-period error below `accuracy`.

        n = ⌈2π ω_s / (Ω · hω)⌉ with hω = 0.35 (accuracy/1e-12)^(1/8)
        (:data:`STEP_SLOSH_PRODUCT_1E12`, from the one-period accuracy check) and ω_s the
        water's sloshing frequency at the rest state (:meth:`natural_frequencies`; the
        fastest time scale of the model), at least :data:`MIN_STEPS_PER_PERIOD`. So it
        grows as 1/Ω and with a stiffer sloshing mode (a shallower or narrower
        compartment). Defaults: 13 at Ω = 3.5, 9 → 10 at Ω = 5 (accuracy 1e-9).

        **Limitation.** This holds for motions that stay on one side of the water's section
        change χ* (:meth:`critical_angles`). Where the water crosses χ* with χ̇ ≠ 0 the
        vector field itself jumps (the curvature of the water centroid's path changes),
        and any fixed-step method is then first-order there: the one-period error is
        1e-5–1e-2 for 10–120 steps on the large-amplitude attractors of the default box
        (A1 ≥ 0.5 at Ω ≤ 5), whatever n. Use adaptive steps (which shrink at the switch)
        for accurate trajectories there; fixed-step Lyapunov exponents there are
        estimates of the same dynamics, not converged to the tolerance. Coarse fixed
        steps across χ* also blow up spuriously: scans of the box use
        :meth:`crossing_steps_per_period` instead (what ``floodjax scan`` does), and the
        tangent gets its jump from :meth:`saltation`.

        **Raises** ``ValueError`` unless 0 < accuracy < 1.
        """
        if not (0.0 < float(accuracy) < 1.0):
            raise ValueError(f"accuracy must lie in (0, 1), got {accuracy!r}")
        w = self.natural_frequencies(params)
        w_s = float(w[1]) if np.all(np.isfinite(w)) else self._upright_sloshing_frequency(params)
        hw = STEP_SLOSH_PRODUCT_1E12 * (float(accuracy) / 1e-12) ** 0.125
        n = math.ceil(2.0 * math.pi * w_s / (float(params.Omega) * hw) - 1e-9)
        return max(MIN_STEPS_PER_PERIOD, int(n))

    def crossing_steps_per_period(self, params: BoxShipParams, omegas=None) -> np.ndarray:
        """Fixed steps per period for motions that cross χ*: a constant step with
        h·ω_s ≤ :data:`STEP_SLOSH_PRODUCT_CROSSING` (0.3), n = ⌈2π ω_s/(Ω · 0.3)⌉, at
        least :data:`MIN_STEPS_PER_PERIOD` (far more than :meth:`steps_per_period` asks
        for a smooth motion at the Lyapunov paths' accuracy 1e-4). The Lyapunov scans of the box use
        it per point with Tsit5 (``floodjax scan``: 18 steps at Ω = 7, 62 at Ω = 2 for the
        default box), so the step is the same at every Ω of the window.

        Below this the fixed-step solution blows up spuriously at many points whose
        adaptive solution stays valid (:data:`STEP_SLOSH_PRODUCT_CROSSING`); at it about
        1% of those still do with Tsit5, 8% with Dopri8 (a scan reports them as failed
        points, with the reason unknown to the scan). Their error is first order in h across χ* (the field
        jumps): the fixed-step exponents are estimates there.

        **Arguments**: `params` (concrete; its own Ω unless `omegas` is given), `omegas`:
        forcing frequencies [rad/s], any shape, the other parameters those of `params`.

        **Returns** integers, the shape of `omegas` (0-d for ``None``).
        """
        w = self.natural_frequencies(params)
        w_s = float(w[1]) if np.all(np.isfinite(w)) else self._upright_sloshing_frequency(params)
        om = np.asarray(params.Omega if omegas is None else omegas, dtype=float)
        n = np.ceil(2.0 * math.pi * w_s / (om * STEP_SLOSH_PRODUCT_CROSSING) - 1e-9).astype(np.int64)
        return np.maximum(n, MIN_STEPS_PER_PERIOD)

    #: Tsit5 for the per-point scans: half Dopri8's stages, and fewer spurious blow-ups
    #: across χ* at the same step (:data:`STEP_SLOSH_PRODUCT_CROSSING`)
    scan_solver: ClassVar[Optional[str]] = "tsit5"

    def scan_steps_per_period(self, params: BoxShipParams, points: dict) -> np.ndarray:
        """:meth:`AbstractFlowModel.scan_steps_per_period`: :meth:`crossing_steps_per_period`
        at each point, i.e. the same step at every Ω (the sloshing frequency is evaluated
        once per combination of the scanned parameters other than Ω, A1 and ψ, which do
        not change it)."""
        arrays = {k: np.asarray(v, dtype=float) for k, v in points.items()}
        shape = np.broadcast(*arrays.values()).shape if arrays else ()
        arrays = {k: np.broadcast_to(v, shape) for k, v in arrays.items()}
        om = arrays.get("Omega", np.full(shape, float(params.Omega)))
        others = {k: v for k, v in arrays.items() if k not in _FORCING_ONLY}
        out = np.empty(shape, dtype=np.int64)
        if not others:
            out[...] = self.crossing_steps_per_period(params, om)
            return out
        keys = np.stack([v.ravel() for v in others.values()], axis=1)
        uniq, inv = np.unique(keys, axis=0, return_inverse=True)
        flat_om, flat_out = om.ravel(), out.reshape(-1)
        for g, row in enumerate(uniq):
            sel = inv.ravel() == g
            flat_out[sel] = self.crossing_steps_per_period(
                params.replace(**{k: float(x) for k, x in zip(others, row)}), flat_om[sel])
        return out

    def _upright_sloshing_frequency(self, params: BoxShipParams) -> float:
        """The higher linearised frequency at the upright state [rad/s] (|det| form, for
        when no stable rest state exists)."""
        u = jnp.zeros(4)
        K = np.asarray(_stiffness_jit(u, params))
        M = np.asarray(self.mass_matrix(u, params))
        w2 = np.abs(np.real(np.linalg.eigvals(np.linalg.solve(M, K))))
        return float(np.sqrt(np.max(w2)))

    def explain_failure(self, params, u0, *, n_periods: int, t0: float = 0.0, steps_per_period=None):
        """:meth:`AbstractFlowModel.explain_failure`, adding where the failing period stands
        with respect to the box's section changes: when the water crosses χ* there the
        vector field jumps, fixed steps are first-order across it, and the message says so."""
        rep = super().explain_failure(params, u0, n_periods=n_periods, t0=t0, steps_per_period=steps_per_period)
        if rep.reason == FailureReason.NONE:
            return rep
        phi_s, chi_s = self.critical_angles(params)
        u = np.asarray(rep.state, dtype=float)
        notes = []
        if np.all(np.isfinite(u)):
            if abs(u[1]) > 0.8 * chi_s:
                notes.append(f"the water section changes from trapezoid to triangle at |χ| = χ* = "
                             f"{math.degrees(chi_s):.1f}° (|χ| = {math.degrees(abs(u[1])):.1f}° here): the vector "
                             "field jumps there when χ̇ ≠ 0, so fixed steps lose their order across it")
            if abs(u[0]) > 0.8 * phi_s:
                notes.append(f"the hull's bilge emerges at |φ| = φ* = {math.degrees(phi_s):.1f}° "
                             f"(|φ| = {math.degrees(abs(u[0])):.1f}° here; the deck immerses at "
                             f"{math.degrees(self.deck_immersion_angle(params)):.1f}°, the model's limit)")
        if not notes:
            return rep
        return rep._replace(message=rep.message + "; geometry: " + "; ".join(notes))

    def validity_range(self, params: BoxShipParams):
        """|φ| below the deck-immersion angle and |χ| < 80°: beyond them the section
        geometry of eqs. (3.1)–(3.6) no longer describes the hull (the deck edge is under
        water) or the water (tan χ grows without bound); the vector field is NaN there."""
        return ValidityRange(
            {"phi": self.deck_immersion_angle(params), "chi": CHI_LIMIT},
            "the box model's section geometry holds until the deck edge immerses (φ) and for |χ| < 80° (χ)",
            angle_names=("phi", "chi"),
        )

    def deck_immersion_angle(self, params: BoxShipParams) -> float:
        """The heel [rad] at which the deck edge immerses: the model's roll limit."""
        return float(_deck_angle(params))

    def critical_angles(self, params: BoxShipParams) -> tuple[float, float]:
        """(φ*, χ*) = (atan(2 d_s/b_s), atan(2 d_w/b_w)) [rad], where the sections change
        from trapezoid to triangle."""
        return (
            math.atan(2.0 * float(params.d_s) / float(params.b_s)),
            math.atan(2.0 * float(params.d_w) / float(params.b_w)),
        )

    def righting_lever(self, phi, params: BoxShipParams, *, flooded: bool = True):
        """GZ(φ) [m] of the whole ship (ship + water) with the water surface level (χ = φ).

        ``dP0/dφ`` along χ = φ (:func:`static_moment`), divided by (1 + ρ) σ² and
        multiplied by κ (positive when the ship is pushed back toward upright). With
        ``flooded=False`` the water is frozen as a solid at its upright position (χ = 0
        in the body), i.e. without the free-surface effect: ∂P0/∂φ at χ = 0.
        """
        p = params
        phi = jnp.atleast_1d(jnp.asarray(phi, dtype=jnp.float64))
        if flooded:
            m = static_moment(phi, p)
        else:
            m = _restoring(_sections(phi, jnp.zeros_like(phi), p), p)[0]
        return m * p.kappa * p.kappa / ((1.0 + p.rho) * p.g)

    def metacentric_height(self, params: BoxShipParams, *, flooded: bool = True) -> float:
        """GM [m] from the geometry: KB + BM − KG_total, minus the free-surface correction
        ρ/(1+ρ) · b_w²/(12 d_w) when ``flooded`` (the textbook formulas for a box; used to
        check the model's small-angle restoring moment)."""
        p = params
        b, d = float(p.b_s), float(p.d_s)
        rho = float(p.rho)
        KB = d / 2.0
        BM = b**2 / (12.0 * d)
        KG_w = float(p.h_w) + float(p.d_w) / 2.0
        KG_tot = (float(p.KG) + rho * KG_w) / (1.0 + rho)
        gm = KB + BM - KG_tot
        if flooded:
            gm -= rho / (1.0 + rho) * float(p.b_w) ** 2 / (12.0 * float(p.d_w))
        return gm


@jax.jit
def _static_moment_jit(phi, p):
    return static_moment(phi, p)


@jax.jit
def _stiffness_jit(u, p):
    """Hessian of P0 in (φ, χ) = ∂r0/∂(φ, χ) at a state [s⁻²]."""

    def r0(q):
        return jnp.stack(_restoring(_sections(q[0], q[1], p), p))

    return jax.jacfwd(r0)(u[:2])


class BoxShip(_AbstractBoxShip):
    """The original box-ship model (paper eqs. 3.1–3.8); state (φ, χ, φ̇, χ̇).

    The vector field is eqs. (3.5)–(3.8) in closed form (:func:`explicit_field_given_forcing`:
    branch-free, no autodiff), so the model runs in the fused Runge–Kutta kernels at about
    the cost of the simplified model. :class:`BoxShipLagrangian` is the same model by
    autodiff of the energies (the test reference). See the module docstring for the
    geometry, its validity range and the chosen default dimensions.
    """

    name: ClassVar[str] = "box_ship"
    #: its lane kernels run 1.3–1.6× faster with XLA:CPU's loop emitters (measured, see
    #: :data:`floodjax.lyapunov.lanes.LEGACY_CPU_EMITTERS`)
    lane_cpu_legacy_emitters: ClassVar[bool] = True

    def vector_field_given_forcing(self, t, u, p, f):
        """F(t, u) given the forcing moment f; NaN outside the valid range (see the module
        docstring)."""
        return explicit_field_given_forcing(f, self._mask(u, p), p)

    def divergence(self, t, u, p):
        """tr ∂F/∂u in closed form (:func:`explicit_divergence`); NaN outside the valid range."""
        return explicit_divergence(self._mask(u, p), p)

    def switching_function(self, u, params):
        """g = |χ| − χ* (:meth:`AbstractFlowModel.switching_function`): the water section
        is a trapezoid for g < 0 and a triangle for g > 0, χ* = arctan(2 d_w / b_w); the
        field jumps across g = 0 when χ̇ ≠ 0 (see :meth:`saltation`)."""
        return jnp.abs(u[1]) - jnp.arctan(2.0 * params.d_w / params.b_w)

    def vector_field_on_side(self, t, u, params, side):
        """F(t, u) with the water section of one side of χ* (`side` True: the triangle,
        False: the trapezoid) at any χ, each regime's closed form continued smoothly past
        χ* (:func:`explicit_field_on_side`); NaN outside the valid range. Equal to
        :meth:`vector_field` on its own side of χ*."""
        return explicit_field_on_side(self.forcing(t, params), self._mask(u, params), params, side)

    def lane_model(self) -> "BoxShip":
        """:class:`_BoxShipLanes`: the same field with the validity mask at its output,
        which the lane kernels run faster (:meth:`AbstractFlowModel.lane_model`). A
        subclass gets itself (its overrides must not be lost for speed)."""
        return _BoxShipLanes() if type(self) is BoxShip else self


class _BoxShipLanes(BoxShip):
    """:class:`BoxShip` for the lane kernels (:meth:`BoxShip.lane_model`): the same field,
    NaN outside the validity range by a select on the field's output instead of its
    input. Measured on a 16×16 box λ1 scan (Tsit5, 150 periods, 2 cores, CPU time, load
    1–5): 3.7–3.9 s against 5.2–5.8 s with the input mask (the single-trajectory
    arrangement, which is twice as fast there; December 2026)."""

    def vector_field_given_forcing(self, t, u, p, f):
        return jnp.where(self._valid(u, p), explicit_field_given_forcing(f, u, p), jnp.nan)

    def divergence(self, t, u, p):
        return jnp.where(self._valid(u, p), explicit_divergence(u, p), jnp.nan)

    def lane_model(self) -> "BoxShip":
        return self


class BoxShipLagrangian(_AbstractBoxShip):
    """The box-ship model with Lagrange's equations built by autodiff of K, P and D of eq.
    (3.1) at every evaluation (:func:`floodjax.models.lagrangian_vector_field`): the
    reference :class:`BoxShip` is tested against (to 1e-12). Slow: three nested levels of
    differentiation per evaluation, and its fused kernels would take minutes to compile,
    so it runs through diffrax's stage loop (``fused_kernels = False``)."""

    name: ClassVar[str] = "box_ship_lagrangian"
    fused_kernels: ClassVar[bool] = False  # a large autodiff graph: let diffrax trace it once

    def vector_field_given_forcing(self, t, u, p, f):
        return jnp.where(self._valid(u, p), _lagrangian_field_given_forcing(f, u, p), jnp.nan)


# ----------------------------------------------------------------------------- one side of χ*
def _section_branch(t, b, d, tri):
    """(ξ, η, w, m) of :func:`_section` with the regime given (`tri`: a traced bool, True
    for the triangle) instead of chosen by |t| > t*: each regime's closed form continued
    past t* = 2d/b, smooth on both sides (the triangle's |t| clamped to ≥ t*/2, far from
    the states a step near t* visits). Equal to :func:`_section` on its own side."""
    t_star = 2.0 * d / b
    sgn = jnp.where(t >= 0, 1.0, -1.0)
    a = jnp.maximum(jnp.abs(t), 0.5 * t_star)
    ts = sgn * a
    k = jnp.sqrt(2.0 * b * d)
    r = jnp.sqrt(a)
    c = b * b / (12.0 * d)
    xi = jnp.where(tri, sgn * (0.5 * b - k / (3.0 * r)), c * t)
    eta = jnp.where(tri, k * r / 3.0, 0.5 * d + 0.5 * c * t * t)
    w = jnp.where(tri, k / (6.0 * a * r), c)
    m = jnp.where(tri, 1.5 * (ts - 1.0 / ts), 3.0 * t)
    return xi, eta, w, m


def explicit_field_on_side(f, u, p: BoxShipParams, tri):
    """:func:`explicit_field_given_forcing` with the water section's regime given (`tri`:
    True for the triangle, |χ| > χ*) instead of chosen by χ: the smooth field of one side
    of the section change, which the event-located fixed steps integrate up to χ* and from
    it (:meth:`BoxShip.switching_function`, :func:`floodjax.flow.fixed_step_solve`). The
    hull's section is as in the plain field: its regime change at tan φ* = 2 d_s/b_s
    leaves the field continuously differentiable (only the centre of buoyancy enters, and
    its rate along the waterline is continuous), so it needs no event."""
    return _field_from_sections(f, u, _sections(u[0], u[1], p, tri), p)


def _field_from_sections(f, u, g: _Sections, p: BoxShipParams):
    """du/dt of eqs. (3.5)–(3.8) given the forcing moment `f` and the sections `g` at u's
    angles (the arithmetic of :func:`explicit_field_given_forcing` after its
    :func:`_sections`)."""
    dphi, dchi = u[2], u[3]
    rho = p.rho
    (q1, q2, q3), (dq1, dq2, dq3) = _water_inertia(g)
    r1, r2 = _restoring(g, p)
    h1 = rho * (dq1 * dphi * dchi + dq2 * dchi * dchi)
    h2 = 0.5 * rho * (-dq1 * dphi * dphi + dq3 * dchi * dchi)
    b1 = f - p.nu_s * dphi - h1 - r1
    b2 = -p.nu_w * dchi - h2 - r2
    m11, m12, m22 = 1.0 + rho * q1, rho * q2, rho * q3
    inv_det = 1.0 / (m11 * m22 - m12 * m12)
    return jnp.stack([dphi, dchi, (m22 * b1 - m12 * b2) * inv_det, (m11 * b2 - m12 * b1) * inv_det])
