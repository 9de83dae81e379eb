"""Small reference systems with known answers, used by the tests and examples.

Flows: a damped, linear, periodically forced oscillator (closed-form periodic solution and
Floquet multipliers), the forced Duffing oscillator, and the Lorenz-63 system
(autonomous). Maps: Hénon, logistic and delayed logistic.
"""

from __future__ import annotations

import math
from typing import ClassVar

import jax.numpy as jnp
import numpy as np

from .base import AbstractFlowModel, AbstractMapModel, AbstractParams, Bound, param_field


# ----------------------------------------------------------------------------- linear
class LinearOscillatorParams(AbstractParams):
    """x'' + 2ζω0 x' + ω0² x = F0 + F cos(Ω t)."""

    omega0: jnp.ndarray = param_field()
    zeta: jnp.ndarray = param_field()
    F: jnp.ndarray = param_field()
    F0: jnp.ndarray = param_field()
    Omega: jnp.ndarray = param_field()

    bounds: ClassVar[dict[str, Bound]] = {
        "omega0": Bound(0.0, low_open=True),
        "zeta": Bound(0.0),
        "Omega": Bound(0.0, low_open=True),
    }


class LinearOscillator(AbstractFlowModel):
    """Damped linear oscillator under harmonic forcing; state ``(x, v)``."""

    state_names: ClassVar[tuple[str, ...]] = ("x", "v")
    params_class: ClassVar[type] = LinearOscillatorParams
    name: ClassVar[str] = "linear_oscillator"
    frequency_parameter: ClassVar[str] = "Omega"
    amplitude_parameter: ClassVar[str] = "F"

    def default_params(self):
        return LinearOscillatorParams(omega0=2.0, zeta=0.05, F=1.0, F0=0.0, Omega=1.5)

    def forcing(self, t, p):
        """F0 + F cos(Ω t)."""
        return p.F0 + p.F * jnp.cos(p.Omega * t)

    def vector_field_given_forcing(self, t, u, p, f):
        x, v = u[0], u[1]
        a = f - 2.0 * p.zeta * p.omega0 * v - p.omega0**2 * x
        return jnp.stack([v, a])

    def energy(self, u, p):
        return 0.5 * u[1] ** 2 + 0.5 * p.omega0**2 * u[0] ** 2 - p.F0 * u[0]

    @staticmethod
    def exact_periodic_state(p: LinearOscillatorParams, t: float = 0.0) -> np.ndarray:
        """The steady periodic solution (x, v) at time t (closed form)."""
        w0, z, F, F0, W = (float(getattr(p, n)) for n in ("omega0", "zeta", "F", "F0", "Omega"))
        H = F / complex(w0**2 - W**2, 2.0 * z * w0 * W)
        x = (H * np.exp(1j * W * t)).real + F0 / w0**2
        v = (1j * W * H * np.exp(1j * W * t)).real
        return np.array([x, v])

    @staticmethod
    def exact_multipliers(p: LinearOscillatorParams, n_periods: int = 1) -> np.ndarray:
        """Floquet multipliers exp(λ T) of the period-N map, sorted by modulus (descending)."""
        w0, z, W = float(p.omega0), float(p.zeta), float(p.Omega)
        T = n_periods * 2.0 * math.pi / W
        lam = np.roots([1.0, 2.0 * z * w0, w0**2]).astype(complex)
        from ..periodic.floquet import sort_multipliers

        return sort_multipliers(np.exp(lam * T))


# ----------------------------------------------------------------------------- Duffing
class DuffingParams(AbstractParams):
    """x'' + δ x' + α x + β x³ = γ cos(Ω t)."""

    delta: jnp.ndarray = param_field()
    alpha: jnp.ndarray = param_field()
    beta: jnp.ndarray = param_field()
    gamma: jnp.ndarray = param_field()
    Omega: jnp.ndarray = param_field()

    bounds: ClassVar[dict[str, Bound]] = {
        "delta": Bound(0.0),
        "Omega": Bound(0.0, low_open=True),
    }


class Duffing(AbstractFlowModel):
    """The single-degree-of-freedom forced Duffing oscillator; state ``(x, v)``."""

    state_names: ClassVar[tuple[str, ...]] = ("x", "v")
    params_class: ClassVar[type] = DuffingParams
    name: ClassVar[str] = "duffing"
    frequency_parameter: ClassVar[str] = "Omega"
    amplitude_parameter: ClassVar[str] = "gamma"

    def default_params(self):
        return DuffingParams(delta=0.1, alpha=1.0, beta=0.05, gamma=0.2, Omega=1.2)

    def forcing(self, t, p):
        """γ cos(Ω t)."""
        return p.gamma * jnp.cos(p.Omega * t)

    def vector_field_given_forcing(self, t, u, p, f):
        x, v = u[0], u[1]
        a = f - p.delta * v - p.alpha * x - p.beta * x**3
        return jnp.stack([v, a])

    def energy(self, u, p):
        x, v = u[0], u[1]
        return 0.5 * v**2 + 0.5 * p.alpha * x**2 + 0.25 * p.beta * x**4


# ----------------------------------------------------------------------------- Lorenz
class LorenzParams(AbstractParams):
    """Parameters of the Lorenz system (Lorenz 1963): σ, ρ, β (classic chaotic set 10, 28, 8/3)."""

    sigma: jnp.ndarray = param_field()
    rho: jnp.ndarray = param_field()
    beta: jnp.ndarray = param_field()


class Lorenz(AbstractFlowModel):
    """Lorenz-63, autonomous; classic parameters σ = 10, ρ = 28, β = 8/3."""

    state_names: ClassVar[tuple[str, ...]] = ("x", "y", "z")
    params_class: ClassVar[type] = LorenzParams
    name: ClassVar[str] = "lorenz"

    def default_params(self):
        return LorenzParams(sigma=10.0, rho=28.0, beta=8.0 / 3.0)

    def vector_field(self, t, u, p):
        x, y, z = u[0], u[1], u[2]
        return jnp.stack([p.sigma * (y - x), x * (p.rho - z) - y, x * y - p.beta * z])


# ----------------------------------------------------------------------------- maps
class HenonParams(AbstractParams):
    """Parameters of the Hénon map (Hénon 1976): a, b (classic chaotic set 1.4, 0.3)."""

    a: jnp.ndarray = param_field()
    b: jnp.ndarray = param_field()


class Henon(AbstractMapModel):
    """Hénon map x' = 1 − a x² + y, y' = b x.

    Fixed points fold at a = −(1 − b)²/4 and period-double at a = 3(1 − b)²/4.
    """

    state_names: ClassVar[tuple[str, ...]] = ("x", "y")
    params_class: ClassVar[type] = HenonParams
    name: ClassVar[str] = "henon"

    def default_params(self):
        return HenonParams(a=1.4, b=0.3)

    def rest_state(self, params):
        """(0.1, 0.1): a start in the basin of the classic attractor (a = 1.4, b = 0.3);
        the origin is too, but it lies on no invariant set of interest."""
        return jnp.array([0.1, 0.1])

    def map(self, u, p):
        x, y = u[0], u[1]
        return jnp.stack([1.0 - p.a * x**2 + y, p.b * x])


class LogisticParams(AbstractParams):
    """Parameter r of the logistic map x ↦ r x (1 − x)."""

    r: jnp.ndarray = param_field()


class Logistic(AbstractMapModel):
    """Logistic map x' = r x (1 − x); period doublings at r = 3, 1 + √6, ..."""

    state_names: ClassVar[tuple[str, ...]] = ("x",)
    params_class: ClassVar[type] = LogisticParams
    name: ClassVar[str] = "logistic"

    def default_params(self):
        return LogisticParams(r=2.8)

    def map(self, u, p):
        return p.r * u * (1.0 - u)


class DelayedLogistic(AbstractMapModel):
    """Delayed logistic map x' = r x (1 − y), y' = x; Neimark–Sacker at r = 2."""

    state_names: ClassVar[tuple[str, ...]] = ("x", "y")
    params_class: ClassVar[type] = LogisticParams
    name: ClassVar[str] = "delayed_logistic"

    def default_params(self):
        return LogisticParams(r=1.8)

    def map(self, u, p):
        x, y = u[0], u[1]
        return jnp.stack([p.r * x * (1.0 - y), x])
