"""The simplified flooded-ship model of Murashige, Yamada & Aihara (2000), eqs. (3.15)–(3.16).

Roll angle φ of the ship and inclination θ of the flooded-water surface (in the
spatially fixed frame), both in radians; state ``u = (φ, θ, φ̇, θ̇)``. Time is in seconds
(not normalised); moments are normalised by the ship's roll inertia Mκ², so A0, A1 and
the restoring coefficients are in s⁻².

    M1(φ, θ) Φ̈ + N1 Φ̇ + h1 + r1 = f,        Φ = (φ, θ)

    M1 = [[1 + ρ q0, ρ q0], [ρ q0, ρ q0]],    q0 = c2 / (1 + c1 (φ + θ)²)
    h1 = ½ ρ (∂q0/∂φ) (φ̇ + θ̇)² (1, 1)
    N1 = diag(ν_φ, ν_θ)
    r1 = σ² (2 α2 φ θ² + 2 γ2 φ + 4 γ4 φ³,  2 (α0 + α2 φ²) θ)
    f  = (A0 + A1 sin(Ω t + ψ), 0)

They follow from Lagrange's equations with
K = ½ φ̇² + ½ ρ q0 (φ̇ + θ̇)², P = P1 − φ (A0 + A1 sin(Ω t + ψ)),
P1 = σ² ((α0 + α2 φ²) θ² + γ2 φ² + γ4 φ⁴) (eq. 3.11), D = ½ ν_φ φ̇² + ½ ν_θ θ̇².

**A note on eq. (3.13).** The paper's text writes the approximate water kinetic energy as
K1 = ½ ρ q0 (φ̇² + θ̇²), but the mass matrix M1 and the term h1 of eq. (3.16) follow from
K1 = ½ ρ q0 (φ̇ + θ̇)² (the water moves with the body-fixed slope χ = φ + θ, cf. eq. 3.12).
floodjax implements eq. (3.16), i.e. the (φ̇ + θ̇)² form; :class:`FloodedShipLagrangian`
derives the same equations from that kinetic energy by autodiff.

**Where the default numbers come from** (see :data:`PARAMETER_SOURCES`):

- published: ρ = 0.1, ν_φ = ν_θ = 0.05 s⁻¹, the still-water heel φe = 15.4° at A0 = 0, and
  the heel angles 18.5° (A0 = 0.5) and 20.6° (A0 = 1.0);
- derived: the bistable restoring term needs ∂P1/∂φ ∝ φ(φ² − φe²) at θ = 0, i.e.
  σ²γ2 = −2 σ²γ4 φe², and σ²γ4 = 12.14 s⁻² reproduces the three heel angles to ±0.1°;
- calibrated (the paper does not publish them): σ²α0 = 1.658 s⁻², σ²α2 = −2.655 s⁻²,
  c1 = 0, c2 = 0.4675, fitted by :func:`floodjax.calibration.calibrate` to the paper's
  Fig. 12c (G¹ at A1 = 0.03 and 0.14, H¹ at 0.37, Ω = 3.5 rad/s, A0 = 1.0): the model puts
  them at 0.0458, 0.1311 and 0.3714 (the three cannot all be met exactly; see
  docs/calibration.md, which also checks the result against the paper's other figures);
- provisional (``default_params(preset="provisional")``, floodjax's defaults before the
  calibration): σ²α0 = 0.45 s⁻², α2 = 0, c1 = 0.7, c2 = 0.5, chosen by hand so the model
  behaves qualitatively like the paper's Fig. 12 (folds at 0.0699, 0.1009, H¹ at 0.4448);
- chosen: σ = sqrt(g/κ) with κ = 0.20 m, the radius of gyration of floodjax's default box
  model (the paper does not give κ). Only the products σ²α0, σ²α2, σ²γ2, σ²γ4 enter the
  equations, so σ only fixes how the published products split into σ² and α, γ.
"""

from __future__ import annotations

import math
import warnings
from typing import ClassVar, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .base import AbstractFlowModel, AbstractParams, Bound, ParamInfo, ValidityRange, param_field
from .lagrangian import lagrangian_vector_field
from ..status import FloodjaxWarning

#: standard gravity [m/s²]
GRAVITY = 9.80665
#: radius of gyration of the default box model [m] (chosen; not given in the paper)
DEFAULT_KAPPA = 0.20
#: σ = sqrt(g/κ) [s⁻¹] for the default κ
DEFAULT_SIGMA = math.sqrt(GRAVITY / DEFAULT_KAPPA)
#: still-water heel angle at A0 = 0 [deg] (paper, §4a)
PHI_E_DEG = 15.4
#: σ²γ4 [s⁻²] reproducing the heel angles 15.4°, 18.5°, 20.6° at A0 = 0, 0.5, 1.0 (derived)
SIGMA2_GAMMA4 = 12.14
#: σ²α0 [s⁻²] of the provisional preset (not published)
SIGMA2_ALPHA0 = 0.45
#: σ²α0, σ²α2 [s⁻²], c1 [rad⁻²], c2 of the calibrated preset: fitted to the paper's Fig. 12c
#: (G¹ at A1 = 0.03 and 0.14, H¹ at 0.37; Ω = 3.5, A0 = 1.0) by floodjax.calibration,
#: least squares with equal tolerances (docs/calibration.md); c1 ends on its bound 0
CALIBRATED = {"sigma2_alpha0": 1.658, "sigma2_alpha2": -2.655, "c1": 0.0, "c2": 0.4675}
#: what the calibrated preset gives for its targets (60 fixed Dopri8 steps per period)
CALIBRATED_TARGETS = {"G1 lower fold": (0.03, 0.04578), "G1 upper fold": (0.14, 0.13111), "H1": (0.37, 0.37147)}
#: the provisional preset
PROVISIONAL = {"sigma2_alpha0": SIGMA2_ALPHA0, "sigma2_alpha2": 0.0, "c1": 0.7, "c2": 0.5}
#: the part of the (Ω, A1) plane the paper's Figs. 10–12 show [rad/s, s⁻²] (chosen from
#: the figures' axes; the default window of a scan)
SHIP_PARAMETER_WINDOW = {"Omega": (2.0, 4.5), "A1": (0.0, 0.8)}
#: |φ + θ| up to which q0 must stay positive for parameters to be accepted [rad]
Q0_STATE_RANGE = math.pi / 2
#: the roll range of validity of the simplified model [deg] (chosen; see VALIDITY_REASON)
PHI_VALID_DEG = 34.2
VALIDITY_REASON = (
    "the simplified model stands for the box model near its loll wells (paper §3b: 'the potential "
    "energy of this model does not express extremely large amplitude motion which may lead to "
    "capsizing'); its quartic restoring moment grows without bound while a hull's righting moment "
    "turns over once the deck edge immerses (34.2° for floodjax's default box geometry), so beyond "
    "that roll angle it represents no ship"
)

#: how the calibrated coefficients were obtained (the source note of PARAMETER_SOURCES and
#: FloodedShipParams.info)
CALIBRATION_NOTE = (
    "calibrated to Fig. 12c (targets G1 at A1 = 0.03 and 0.14, H1 at 0.37 at Omega = 3.5, A0 = 1.0, "
    "tolerance 0.005 each; computed 0.0458, 0.1311, 0.3714: residuals +0.0158, -0.0089, +0.0014) by "
    "floodjax.calibration.calibrate (examples/calibration_paper.py, docs/calibration.md)"
)

#: where each default value comes from (the default preset, "calibrated")
PARAMETER_SOURCES = {
    "rho": "paper",
    "sigma": "chosen",
    "alpha0": "calibrated",
    "alpha2": "calibrated",
    "gamma2": "derived",
    "gamma4": "derived",
    "c1": "calibrated",
    "c2": "calibrated",
    "nu_phi": "paper",
    "nu_theta": "paper",
    "A0": "paper",
    "A1": "paper",
    "Omega": "paper",
    "psi": "chosen",
}


_VALIDITY = ValidityRange({"phi": math.radians(PHI_VALID_DEG)}, VALIDITY_REASON, angle_names=("phi",))


class FloodedShipParams(AbstractParams):
    """Parameters of the simplified flooded-ship model, named as in the paper.

    Use :func:`default_params` (or ``FloodedShip().default_params()``) for the defaults,
    and :meth:`from_products` to give the restoring coefficients as the products that
    enter the equations. Angles in radians, frequencies in rad/s, moments in s⁻².
    """

    rho: jnp.ndarray = param_field()
    sigma: jnp.ndarray = param_field()
    alpha0: jnp.ndarray = param_field()
    alpha2: jnp.ndarray = param_field()
    gamma2: jnp.ndarray = param_field()
    gamma4: jnp.ndarray = param_field()
    c1: jnp.ndarray = param_field()
    c2: jnp.ndarray = param_field()
    nu_phi: jnp.ndarray = param_field()
    nu_theta: jnp.ndarray = param_field()
    A0: jnp.ndarray = param_field()
    A1: jnp.ndarray = param_field()
    Omega: jnp.ndarray = param_field()
    psi: jnp.ndarray = param_field()

    bounds: ClassVar[dict[str, Bound]] = {
        "rho": Bound(0.0),
        "sigma": Bound(0.0, low_open=True),
        "alpha0": Bound(0.0),
        "c2": Bound(0.0, low_open=True),
        "nu_phi": Bound(0.0),
        "nu_theta": Bound(0.0),
        "Omega": Bound(0.0, low_open=True),
    }
    info: ClassVar[dict[str, ParamInfo]] = {
        "rho": ParamInfo("-", "mass ratio m/M of flooded water to ship", "paper"),
        "sigma": ParamInfo("1/s", "sqrt(g/κ)", "chosen", "κ = 0.20 m of the default box"),
        "alpha0": ParamInfo("-", "water restoring coefficient (σ²α0 = 1.658 s⁻²; provisional preset 0.45)",
                            "calibrated", CALIBRATION_NOTE),
        "alpha2": ParamInfo("-", "roll-water restoring coupling (σ²α2 = −2.655 s⁻²; provisional preset 0)",
                            "calibrated", CALIBRATION_NOTE),
        "gamma2": ParamInfo("-", "quadratic restoring coefficient, σ²γ2 = −2σ²γ4 φe²", "derived"),
        "gamma4": ParamInfo("-", "quartic restoring coefficient, σ²γ4 = 12.14 s⁻²", "derived"),
        "c1": ParamInfo("1/rad²", "inertia coefficient in q0 = c2/(1 + c1(φ+θ)²) (0, on its bound; provisional 0.7)",
                        "calibrated", CALIBRATION_NOTE),
        "c2": ParamInfo("-", "inertia coefficient in q0 = c2/(1 + c1(φ+θ)²) (0.4675; provisional 0.5)",
                        "calibrated", CALIBRATION_NOTE),
        "nu_phi": ParamInfo("1/s", "roll damping coefficient", "paper"),
        "nu_theta": ParamInfo("1/s", "water damping coefficient", "paper"),
        "A0": ParamInfo("1/s²", "constant heel moment", "paper"),
        "A1": ParamInfo("1/s²", "amplitude of the wave-exciting moment", "paper"),
        "Omega": ParamInfo("rad/s", "wave (forcing) frequency", "paper"),
        "psi": ParamInfo("rad", "phase of the wave-exciting moment", "chosen"),
    }

    def _check_consistency(self) -> None:
        c1 = np.asarray(self.c1)
        # q0 = c2 / (1 + c1 s²) must stay positive and finite for |s| ≤ Q0_STATE_RANGE
        if np.min(c1) < 0.0 and np.any(1.0 + np.minimum(c1, 0.0) * Q0_STATE_RANGE**2 <= 0.0):
            raise ValueError(
                f"parameter 'c1' = {np.min(c1):g} makes q0 = c2/(1 + c1(φ+θ)²) non-positive "
                f"for |φ+θ| ≤ {Q0_STATE_RANGE:.4g} rad; expected c1 > "
                f"{-1.0 / Q0_STATE_RANGE**2:.4g}"
            )

    @classmethod
    def from_products(
        cls,
        *,
        sigma: float = DEFAULT_SIGMA,
        sigma2_alpha0: float | None = None,
        sigma2_alpha2: float | None = None,
        sigma2_gamma4: float = SIGMA2_GAMMA4,
        phi_e_deg: float = PHI_E_DEG,
        **others,
    ) -> "FloodedShipParams":
        """Build parameters from the products σ²α0, σ²α2, σ²γ4 [s⁻²] and the still-water
        heel φe [deg]; γ2 follows from σ²γ2 = −2σ²γ4 φe². σ²α0, σ²α2 default to the
        default preset's (calibrated) values. Other parameters by name (defaults: the
        default preset)."""
        coef = _PRESET_COEFFICIENTS[DEFAULT_PRESET]
        sigma2_alpha0 = coef["sigma2_alpha0"] if sigma2_alpha0 is None else sigma2_alpha0
        sigma2_alpha2 = coef["sigma2_alpha2"] if sigma2_alpha2 is None else sigma2_alpha2
        phi_e = math.radians(phi_e_deg)
        s2 = sigma**2
        base = dict(default_params().to_dict())
        base.update(
            sigma=sigma,
            alpha0=sigma2_alpha0 / s2,
            alpha2=sigma2_alpha2 / s2,
            gamma4=sigma2_gamma4 / s2,
            gamma2=-2.0 * sigma2_gamma4 * phi_e**2 / s2,
        )
        unknown = [k for k in others if k not in cls.names()]
        if unknown:
            raise ValueError(f"unknown parameter name(s) {unknown}; known: {cls.names()}")
        base.update(others)
        return cls(**base)


#: the named parameter sets of :func:`default_params` (docs/models.md says where each
#: value comes from)
PRESETS = ("calibrated", "provisional")
#: the preset :func:`default_params` returns without `preset`
DEFAULT_PRESET = "calibrated"
_PRESET_COEFFICIENTS = {"calibrated": CALIBRATED, "provisional": PROVISIONAL}


def default_params(preset: str | None = None, **overrides) -> FloodedShipParams:
    """The default parameters (ρ = 0.1, ν = 0.05, Ω = 3.5, A0 = 1.0, A1 = 0.3, ψ = 0) of
    the named `preset` (default :data:`DEFAULT_PRESET`, ``"calibrated"``; see
    :data:`PRESETS`).

    - ``"calibrated"``: σ²α0 = 1.658 s⁻², σ²α2 = −2.655 s⁻², c1 = 0, c2 = 0.4675, calibrated
      to the paper's Fig. 12c by :func:`floodjax.calibration.calibrate` (:data:`CALIBRATED`,
      :data:`CALIBRATED_TARGETS`; docs/calibration.md);
    - ``"provisional"``: σ²α0 = 0.45 s⁻², α2 = 0, c1 = 0.7, c2 = 0.5 (chosen by hand so the
      model behaves qualitatively like the paper's Fig. 12; see :func:`provisional_params`).

    See the module docstring for the source of every value. Keyword arguments override
    values by name. **Raises** ``ValueError`` for an unknown preset.
    """
    preset = DEFAULT_PRESET if preset is None else preset
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r} for the flooded ship; known presets: {', '.join(PRESETS)}")
    phi_e = math.radians(PHI_E_DEG)
    s2 = DEFAULT_SIGMA**2
    coef = _PRESET_COEFFICIENTS[preset]
    p = FloodedShipParams(
        rho=0.1,
        sigma=DEFAULT_SIGMA,
        alpha0=coef["sigma2_alpha0"] / s2,
        alpha2=coef["sigma2_alpha2"] / s2,
        gamma2=-2.0 * SIGMA2_GAMMA4 * phi_e**2 / s2,
        gamma4=SIGMA2_GAMMA4 / s2,
        c1=coef["c1"],
        c2=coef["c2"],
        nu_phi=0.05,
        nu_theta=0.05,
        A0=1.0,
        A1=0.3,
        Omega=3.5,
        psi=0.0,
    )
    return p.replace(**overrides) if overrides else p


def provisional_params(**overrides) -> FloodedShipParams:
    """The provisional coefficients σ²α0 = 0.45 s⁻², α2 = 0, c1 = 0.7, c2 = 0.5 (floodjax's
    defaults before the calibration of issue 11): ``default_params(preset="provisional")``."""
    return default_params(preset="provisional", **overrides)


def q0_fn(s, p: FloodedShipParams):
    """q0(φ + θ) = c2 / (1 + c1 (φ + θ)²), eq. (3.14), and its derivative in s = φ + θ."""
    den = 1.0 + p.c1 * s**2
    q0 = p.c2 / den
    dq0 = -2.0 * p.c1 * p.c2 * s / den**2
    return q0, dq0


def restoring_potential(phi, theta, p: FloodedShipParams):
    """P1(φ, θ) = σ² ((α0 + α2 φ²) θ² + γ2 φ² + γ4 φ⁴), eq. (3.11) [s⁻²]."""
    return p.sigma**2 * ((p.alpha0 + p.alpha2 * phi**2) * theta**2 + p.gamma2 * phi**2 + p.gamma4 * phi**4)


def wave_moment(t, p: FloodedShipParams):
    """f1(t) = A0 + A1 sin(Ω t + ψ) [s⁻²]."""
    return p.A0 + p.A1 * jnp.sin(p.Omega * t + p.psi)


#: max-norm error of one forcing period of the stroboscopic map with fixed-step Dopri8
#: against 1000 steps per period, at attractor states for A0 ∈ {0, 1}, A1 ∈ {0.1, 0.4, 0.8},
#: the larger of the calibrated and the provisional coefficients (the calibrated ship's
#: stiffer water, 7.7 rad/s, makes it the larger almost everywhere); measured 2026-12-15 as
#: ``benchmarks/bench_continuation.py --accuracy`` does: Ω [rad/s] -> {steps: error}
MAP_ERROR_TABLE = {
    1.0: {10: 1.2e0, 16: 4.4e-3, 20: 5.7e-4, 30: 1.8e-5, 40: 1.4e-6, 60: 3.4e-8, 80: 2.4e-9},
    1.5: {10: 3.3e-3, 16: 2.3e-4, 20: 4.3e-5, 30: 1.4e-6, 40: 1.2e-7, 60: 4.2e-9, 80: 4.1e-10},
    2.0: {10: 4.6e-4, 16: 7.4e-6, 20: 1.1e-6, 30: 3.4e-8, 40: 3.0e-9, 60: 9.9e-11, 80: 8.9e-12},
    3.5: {10: 1.2e-5, 16: 1.5e-7, 20: 1.8e-8, 30: 4.2e-10, 40: 3.3e-11, 60: 1.1e-12, 80: 1.0e-13},
    5.0: {10: 2.0e-8, 16: 6.4e-10, 20: 1.1e-10, 30: 4.6e-12, 40: 5.0e-13, 60: 2.1e-14, 80: 2.9e-15},
}


def ship_steps_per_period(omega: float, accuracy: float = 1e-9) -> int:
    """Fixed Dopri8 steps per forcing period for the flooded ship at forcing frequency
    `omega` [rad/s] with a map error per period below `accuracy`, from
    :data:`MAP_ERROR_TABLE`: the column of the largest tabulated Ω at or below `omega`
    (the error falls as Ω grows: a conservative choice; Ω < 1 uses the Ω = 1 column) and
    the fewest tabulated steps that meet `accuracy`; beyond the table, the 80-step entry
    scaled with the method's order 8 (error ∝ steps⁻⁸), rounded up to an even number.
    Never fewer than 10 steps. E.g. 30 steps at Ω = 3.5 and 1e-9, 60 at Ω = 2; 10 at Ω = 3.5
    and 1e-4 (the Lyapunov commands' accuracy), 16 at Ω = 2."""
    from .base import check_accuracy

    accuracy = check_accuracy(accuracy)
    omega = float(omega)
    if not (math.isfinite(omega) and omega > 0):
        raise ValueError(f"the forcing frequency Omega must be positive and finite, got {omega!r}")
    cols = [w for w in sorted(MAP_ERROR_TABLE) if w <= omega]
    col = MAP_ERROR_TABLE[cols[-1] if cols else min(MAP_ERROR_TABLE)]
    for steps in sorted(col):
        if col[steps] <= accuracy:
            return steps
    n80 = 80.0 * (col[80] / accuracy) ** (1.0 / 8.0)
    return int(2 * math.ceil(n80 / 2.0))


class FloodedShip(AbstractFlowModel):
    """The simplified flooded-ship model, eq. (3.16) written out explicitly.

    ``vector_field(t, u, params)`` with ``u = (φ, θ, φ̇, θ̇)`` [rad, rad/s]. This is the
    fast path used everywhere; :class:`FloodedShipLagrangian` gives the same field from
    the energies.

    With ρ = 0 (intact ship) the water has no inertia and its coordinate drops out of the
    roll equation: floodjax then integrates φ̈ = f − ν_φ φ̇ − r1_φ and keeps θ as a
    decoupled unit-inertia coordinate, θ̈ = −ν_θ θ̇ − 2σ²(α0 + α2φ²)θ, which stays at
    zero when started at zero and never divides by zero.
    """

    state_names: ClassVar[tuple[str, ...]] = ("phi", "theta", "phi_dot", "theta_dot")
    angle_states: ClassVar[tuple[int, ...]] = (0, 1, 2, 3)
    params_class: ClassVar[type] = FloodedShipParams
    name: ClassVar[str] = "flooded_ship"
    frequency_parameter: ClassVar[str] = "Omega"
    amplitude_parameter: ClassVar[str] = "A1"
    #: the (Ω, A1) plane of the paper's Figs. 10–12 [rad/s, s⁻²]
    parameter_window: ClassVar[dict] = SHIP_PARAMETER_WINDOW

    def default_params(self) -> FloodedShipParams:
        return default_params()

    def forcing(self, t, p):
        """The wave-exciting moment f1(t) = A0 + A1 sin(Ωt + ψ) [s⁻²] (eq. 3.16)."""
        return wave_moment(t, p)

    def steps_per_period(self, params, accuracy: float = 1e-9) -> int:
        """Steps per forcing period from the measured accuracy table
        (:func:`ship_steps_per_period` at the parameters' Ω): 30 at Ω ≥ 3.5 rad/s, 60 at
        Ω = 2, for the default `accuracy` 1e-9 (map error per period)."""
        return ship_steps_per_period(float(params.Omega), accuracy)

    def validity_range(self, params):
        """|φ| ≤ 34.2° (see :data:`VALIDITY_REASON`)."""
        return _VALIDITY

    def vector_field_given_forcing(self, t, u, p, f):
        phi, theta, dphi, dtheta = u[0], u[1], u[2], u[3]
        s = phi + theta
        ds = dphi + dtheta
        q0, dq0 = q0_fn(s, p)
        a = p.rho * q0
        s2 = p.sigma**2
        h = 0.5 * p.rho * dq0 * ds**2
        rhs1 = (
            f
            - p.nu_phi * dphi
            - h
            - s2 * (2.0 * p.alpha2 * phi * theta**2 + 2.0 * p.gamma2 * phi + 4.0 * p.gamma4 * phi**3)
        )
        rhs2 = -p.nu_theta * dtheta - h - s2 * 2.0 * (p.alpha0 + p.alpha2 * phi**2) * theta
        # M1^{-1} = [[1, -1], [-1, (1 + a)/a]]; det M1 = a
        flooded = a > 0.0
        a_safe = jnp.where(flooded, a, 1.0)
        ddphi = jnp.where(flooded, rhs1 - rhs2, rhs1)
        ddtheta = jnp.where(flooded, -rhs1 + rhs2 + rhs2 / a_safe, rhs2)
        return jnp.stack([dphi, dtheta, ddphi, ddtheta])

    def rest_state(self, params):
        """The ship at rest at its stable static heel under A0 (the largest stable root;
        θ = 0): the natural start for simulations and Newton."""
        return _static_heel_state(params)

    def mass_matrix(self, u, p):
        """M1(φ, θ), eq. (3.16)."""
        q0, _ = q0_fn(u[0] + u[1], p)
        a = p.rho * q0
        return jnp.array([[1.0 + a, a], [a, a]])

    def energy(self, u, p):
        """K + P1 − A0 φ: conserved when ν_φ = ν_θ = 0 and A1 = 0."""
        phi, theta, dphi, dtheta = u[0], u[1], u[2], u[3]
        q0, _ = q0_fn(phi + theta, p)
        kin = 0.5 * dphi**2 + 0.5 * p.rho * q0 * (dphi + dtheta) ** 2
        return kin + restoring_potential(phi, theta, p) - p.A0 * phi


def _kinetic(q, qd, p):
    q0, _ = q0_fn(q[0] + q[1], p)
    return 0.5 * qd[0] ** 2 + 0.5 * p.rho * q0 * (qd[0] + qd[1]) ** 2


def _potential_given_forcing(f, q, p):
    """P = P1 − φ f with the forcing moment f = f1(t) given."""
    return restoring_potential(q[0], q[1], p) - q[0] * f


def _dissipation(q, qd, p):
    return 0.5 * p.nu_phi * qd[0] ** 2 + 0.5 * p.nu_theta * qd[1] ** 2


# Lagrange's equations with the forcing value in place of time: lagrangian_vector_field
# passes its first argument to the potential only, and time enters P through f1(t) alone.
_lagrangian_field_given_forcing = lagrangian_vector_field(_kinetic, _potential_given_forcing, _dissipation)


class FloodedShipLagrangian(AbstractFlowModel):
    """The simplified flooded-ship model derived by autodiff from K, P and D.

    Same equations as :class:`FloodedShip` (a test checks they agree to 1e-12), built with
    :func:`floodjax.models.lagrangian_vector_field` from
    K = ½φ̇² + ½ρ q0 (φ̇ + θ̇)², P = P1 − φ (A0 + A1 sin(Ωt + ψ)), D = ½ν_φ φ̇² + ½ν_θ θ̇².
    Needs ρ > 0 (the mass matrix is singular at ρ = 0).
    """

    state_names: ClassVar[tuple[str, ...]] = FloodedShip.state_names
    angle_states: ClassVar[tuple[int, ...]] = FloodedShip.angle_states
    params_class: ClassVar[type] = FloodedShipParams
    name: ClassVar[str] = "flooded_ship_lagrangian"
    frequency_parameter: ClassVar[str] = "Omega"
    amplitude_parameter: ClassVar[str] = "A1"
    parameter_window: ClassVar[dict] = SHIP_PARAMETER_WINDOW

    def default_params(self) -> FloodedShipParams:
        return default_params()

    def forcing(self, t, p):
        """The wave-exciting moment f1(t) = A0 + A1 sin(Ωt + ψ) [s⁻²]."""
        return wave_moment(t, p)

    def vector_field_given_forcing(self, t, u, p, f):
        return _lagrangian_field_given_forcing(f, u, p)

    def energy(self, u, p):
        return FloodedShip().energy(u, p)

    def validity_range(self, params):
        return _VALIDITY

    def rest_state(self, params):
        return _static_heel_state(params)

    def validate(self, params):
        params = super().validate(params)
        if np.any(np.asarray(params.rho) <= 0):
            raise ValueError(
                "parameter 'rho' must be > 0 for FloodedShipLagrangian (the mass matrix is "
                "singular at rho = 0); use FloodedShip for the intact ship"
            )
        return params


class Equilibrium(NamedTuple):
    """A static equilibrium under the constant moment A0 (A1 = 0, no motion)."""

    phi: float  #: heel angle [rad]
    theta: float  #: water-surface inclination [rad] (0 at rest)
    stable: bool  #: True if the potential has a minimum there
    stiffness: np.ndarray  #: Hessian of P1 in (φ, θ) [s⁻²]
    natural_frequencies: np.ndarray  #: linearised natural frequencies [rad/s] (NaN if unstable)
    valid: bool = True  #: inside the model's range of validity (|φ| ≤ PHI_VALID_DEG)
    note: str = ""  #: why not, when not valid

    @property
    def phi_deg(self) -> float:
        return math.degrees(self.phi)

    @property
    def natural_periods(self) -> np.ndarray:
        """Linearised natural periods 2π/ω [s]."""
        return 2.0 * math.pi / self.natural_frequencies


def static_equilibria(params: FloodedShipParams | None = None, *, A0: float | None = None) -> list[Equilibrium]:
    """All static heel angles of the simplified model under a constant moment A0.

    At rest with θ = 0 the equilibria solve σ²(4γ4 φ³ + 2γ2 φ) = A0 (eq. 3.16 with
    Φ̇ = 0, A1 = 0); every real root is returned, sorted by φ, with its stability (the
    Hessian of P1 is positive definite) and the linearised natural frequencies from
    det(K − ω² M1) = 0.

    **Arguments**: `params` (default: :func:`default_params`), `A0` to override it.
    **Returns**: a list of :class:`Equilibrium`; one beyond the roll range of validity
    (|φ| > 34.2°, e.g. under a huge A0) has ``valid=False`` with the reason in ``note``, and
    a :class:`~floodjax.status.FloodjaxWarning` is issued.
    """
    p = default_params() if params is None else params
    if A0 is not None:
        p = p.replace(A0=A0)
    p.validate()
    s2 = float(p.sigma) ** 2
    g2, g4 = float(p.gamma2), float(p.gamma4)
    a0 = float(p.A0)
    roots = np.roots([4.0 * s2 * g4, 0.0, 2.0 * s2 * g2, -a0])
    real = sorted(float(r.real) for r in roots if abs(r.imag) <= 1e-9 * max(1.0, abs(r.real)))
    out = []
    model = FloodedShip()
    for phi in real:
        k_phi = s2 * (2.0 * g2 + 12.0 * g4 * phi**2)
        k_theta = s2 * 2.0 * (float(p.alpha0) + float(p.alpha2) * phi**2)
        K = np.diag([k_phi, k_theta])
        stable = bool(k_phi > 0 and k_theta > 0)
        if float(p.rho) > 0:
            M = np.asarray(_mass_matrix_jit(np.array([phi, 0.0, 0.0, 0.0]), p))
            w2 = np.linalg.eigvals(np.linalg.solve(M, K))
        else:
            w2 = np.array([k_phi])
        w2 = np.sort(np.real_if_close(w2).real)
        freqs = np.where(w2 > 0, np.sqrt(np.abs(w2)), np.nan) if stable else np.full(w2.shape, np.nan)
        chk = model.check_validity(np.array([phi, 0.0, 0.0, 0.0]), p)
        out.append(Equilibrium(phi, 0.0, stable, K, freqs, chk.ok, chk.message))
    bad = [e for e in out if not e.valid]
    if bad:
        warnings.warn(
            f"static_equilibria at A0 = {a0:g}: {len(bad)} equilibrium(s) outside the model's range of validity "
            f"({bad[0].note})",
            FloodjaxWarning,
            stacklevel=2,
        )
    return out


@jax.jit
def _mass_matrix_jit(u, p):
    # one program rather than a dozen operations dispatched one by one (each a lowering
    # of its own, ~5 ms apiece, in every command that starts from the rest state)
    return FloodedShip().mass_matrix(u, p)


def _static_heel_state(params) -> jnp.ndarray:
    eqs = [e for e in static_equilibria(params.replace(A1=0.0)) if e.stable]
    phi = max(eqs, key=lambda e: e.phi).phi if eqs else 0.0
    return jax.device_put(np.array([phi, 0.0, 0.0, 0.0]))  # (jnp.array would dispatch a program)
