"""The forcing hook of forced flow models (AbstractFlowModel.forcing and
vector_field_given_forcing) and the forcing table of the lane integrator
(floodjax.lyapunov.ForcingTable: the model's hook, the jaxpr fallback, none)."""

from typing import ClassVar

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import floodjax as fj
from floodjax.lyapunov import ForcingTable, LyapunovOptions, lyapunov_spectrum
from floodjax.lyapunov.lanes import make_lane_integrator
from floodjax.models.base import AbstractFlowModel
from floodjax.models.reference import DuffingParams

# Heun (2 stages) keeps compilation cheap; the identities below do not depend on the tableau
CHEAP = LyapunovOptions(n_transient=20, n_align=5, n_average=30, steps_per_period=60, solver=diffrax.Heun(),
                        history_points=5)

FORCED = [
    (fj.FloodedShip(), fj.default_params(A1=0.05)),
    (fj.FloodedShipLagrangian(), fj.default_params(A1=0.05)),
    (fj.BoxShip(), fj.default_box_params(A1=0.05)),
    (fj.Duffing(), None),
    (fj.LinearOscillator(), None),
    (fj.RollModel(), fj.default_roll_params(A1=0.1)),
]


class DuffingNoHook(AbstractFlowModel):
    """The forced Duffing oscillator written as a plain vector field (no forcing hook),
    as a user model would be: the reference for the untabulated and jaxpr routes."""

    state_names: ClassVar[tuple] = ("x", "v")
    params_class: ClassVar[type] = DuffingParams
    frequency_parameter: ClassVar[str] = "Omega"

    def default_params(self):
        return fj.Duffing().default_params()

    def vector_field(self, t, u, p):
        x, v = u[0], u[1]
        return jnp.stack([v, p.gamma * jnp.cos(p.Omega * t) - p.delta * v - p.alpha * x - p.beta * x**3])


class IgnoresTime(AbstractFlowModel):
    """du/dt = −u with a forcing frequency but no time in the field: the jaxpr splitter
    finds nothing to tabulate."""

    state_names: ClassVar[tuple] = ("x",)
    params_class: ClassVar[type] = DuffingParams
    frequency_parameter: ClassVar[str] = "Omega"

    def default_params(self):
        return fj.Duffing().default_params()

    def vector_field(self, t, u, p):
        return -p.delta * u


@pytest.mark.parametrize("model, params", FORCED, ids=lambda v: type(v).__name__)
def test_hook_composes_to_the_vector_field_bitwise(model, params):
    """For every forced model, vector_field(t, u, p) is exactly
    vector_field_given_forcing(t, u, p, forcing(t, p)) (the same operations: compared
    bit for bit on random times and states, compiled), the model declares the hook, and
    its forcing-frequency and -amplitude parameters are parameters of its class."""
    p = model.default_params() if params is None else params
    rng = np.random.default_rng(5)
    ts = jnp.asarray(rng.uniform(0.0, 20.0, 16))
    us = jnp.asarray(rng.uniform(-0.2, 0.2, (16, model.n_state)))
    a = jax.jit(jax.vmap(lambda t, u: model.vector_field(t, u, p)))(ts, us)
    b = jax.jit(jax.vmap(lambda t, u: model.vector_field_given_forcing(t, u, p, model.forcing(t, p))))(ts, us)
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert model.declares_forcing()
    names = type(p).names()
    assert model.frequency_parameter in names and model.amplitude_parameter in names
    assert model.forcing_frequency(p) is p.get(model.frequency_parameter)


@pytest.mark.parametrize("model, params", [c for c in FORCED if not isinstance(c[0], fj.BoxShip)],
                         ids=lambda v: type(v).__name__)
def test_tabulated_and_untabulated_spectra_agree(model, params):
    """The Lyapunov spectrum with the model's forcing tabulated once per phase of the step
    grid (ForcingTable.MODEL) equals the one evaluating the vector field in every stage
    (NONE) to 1e-12: the same arithmetic except the rounding of the stage time
    (t0 + (j + c_i)h against t0 + jh + c_i h, ~1e-16), on stable periodic responses that
    do not amplify it."""
    tab = lyapunov_spectrum(model, params, options=CHEAP)
    plain = lyapunov_spectrum(model, params, options=CHEAP.replace(forcing_table=ForcingTable.NONE))
    assert int(tab.status) == int(plain.status) == fj.Status.SUCCESS
    assert float(tab.exponents[0]) < 0  # a stable periodic response
    np.testing.assert_allclose(np.asarray(tab.exponents), np.asarray(plain.exponents), rtol=0, atol=1e-12)


def test_box_ship_forcing_table_holds_its_forcing_at_the_stage_phases():
    """The box ship (its fused Lyapunov kernel compiles 3–4× longer than the simplified
    model's, so its spectrum is not run here): the lane integrator's forcing table holds the model's forcing at
    every stage phase t = (j + c_i) h of the step grid, per lane (3 lanes with different
    Ω), to 1e-15 (the stage time is rounded once either way). With the bitwise identity
    of the hook above and the tabulated = untabulated spectra of the other models, the
    tabulated box-ship kernel integrates the box ship's own field."""
    m = fj.BoxShip()
    p = fj.default_box_params(A0=0.1, A1=0.05).replace(Omega=jnp.array([3.0, 3.5, 4.0]))
    system = make_lane_integrator(m, steps_per_period=4, solver=diffrax.Heun())
    forcing = system.forcing(p, jnp.zeros((4, 3)))
    assert forcing is not None and forcing.consts == []
    tau, h = system.period_and_step(p)
    c = jnp.asarray(system.tab.c[:2])
    t = (jnp.arange(4.0)[:, None, None] + c[None, :, None]) * h[None, None, :]  # (steps, stages, lanes)
    expected = m.forcing(t, p.replace(Omega=p.Omega[None, None, :]))
    assert forcing.values.shape == (4, 2, 3)
    np.testing.assert_allclose(np.asarray(forcing.values), np.asarray(expected), rtol=1e-15, atol=1e-15)


def test_model_without_the_hook_and_the_jaxpr_fallback():
    """A model that declares no forcing hook runs untabulated under the default
    (ForcingTable.MODEL gives exactly the NONE result: it is the same program), and the
    jaxpr splitter on request (ForcingTable.JAXPR) tabulates its cosine; all three equal
    the hook-declaring Duffing oscillator to 1e-12 (same field, stage-time rounding only,
    stable orbit)."""
    assert not DuffingNoHook().declares_forcing()
    ref = lyapunov_spectrum(fj.Duffing(), options=CHEAP)
    default = lyapunov_spectrum(DuffingNoHook(), options=CHEAP)
    none = lyapunov_spectrum(DuffingNoHook(), options=CHEAP.replace(forcing_table=ForcingTable.NONE))
    split = lyapunov_spectrum(DuffingNoHook(), options=CHEAP.replace(forcing_table=ForcingTable.JAXPR))
    np.testing.assert_array_equal(np.asarray(default.exponents), np.asarray(none.exponents))
    for r in (default, split):
        np.testing.assert_allclose(np.asarray(r.exponents), np.asarray(ref.exponents), rtol=0, atol=1e-12)


def test_jaxpr_fallback_fails_loudly_naming_the_model(monkeypatch):
    """ForcingTable.JAXPR never falls back silently: when the splitter finds nothing to
    tabulate, or when it fails, a ValueError names the model (before anything runs);
    ForcingTable.MODEL runs such a model untabulated."""
    opts = CHEAP.replace(forcing_table=ForcingTable.JAXPR)
    with pytest.raises(ValueError, match="IgnoresTime.*nothing to tabulate"):
        lyapunov_spectrum(IgnoresTime(), u0=[0.1], options=opts)
    system = make_lane_integrator(IgnoresTime(), steps_per_period=4, solver=diffrax.Heun())
    assert system.forcing(IgnoresTime().default_params(), jnp.zeros((1, 2))) is None

    def broken(*args):
        raise NotImplementedError("no rule for primitive 'frobnicate'")

    monkeypatch.setattr("floodjax.lyapunov.timesplit.split_time_dependence", broken)
    with pytest.raises(ValueError, match="splitter failed on DuffingNoHook.*frobnicate"):
        # (n_average 31: a program not compiled by the other tests, so the splitter runs)
        lyapunov_spectrum(DuffingNoHook(), options=opts.replace(n_average=31))


def test_forcing_table_option_is_an_enumeration():
    """forcing_table takes ForcingTable members only; a string is refused naming the
    enumeration."""
    with pytest.raises(TypeError, match="ForcingTable"):
        LyapunovOptions(forcing_table="model")


def test_autonomous_and_base_defaults():
    """An autonomous model has no forcing frequency, declares no hook and names no
    forcing parameters."""
    m = fj.Lorenz()
    assert m.forcing_frequency(m.default_params()) is None
    assert not m.declares_forcing()
    assert m.frequency_parameter is None and m.amplitude_parameter is None and m.parameter_window == {}
