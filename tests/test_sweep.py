"""Brute-force stroboscopic sweeps and stroboscopic indicators (floodjax.sweep)."""

import diffrax
import jax.numpy as jnp
import numpy as np
import pytest

import floodjax as fj
from floodjax.lyapunov import LyapunovOptions
from floodjax.scan import StroboscopicSpread
from floodjax.status import Status
from floodjax.sweep import (
    SweepDirection,
    SweepOptions,
    brute_force_sweep,
    detect_period,
    stroboscopic_spread,
    sweep_lyapunov,
)

VALUES = np.array([0.0, 0.04, 0.08, 0.12, 0.16])
# cheap settings for the tests of the machinery (not of the accuracy)
CHEAP_UP = SweepOptions(n_transient=20, n_samples=3, steps_per_period=12, solver=diffrax.Tsit5(),
                        directions=(SweepDirection.UP,))


@pytest.fixture(scope="module")
def sweep():
    """Up and down sweeps of A1 over [0, 0.16] at Ω = 3.5, A0 = 1 (the hysteresis range)."""
    # the provisional coefficients, whose hysteresis (0.07 < A1 < 0.10) the test describes
    return brute_force_sweep(fj.FloodedShip(), fj.default_params(preset="provisional"), "A1", VALUES,
                             options=SweepOptions(n_transient=150, n_samples=8))


def test_sweep_layout_and_hysteresis(sweep):
    """Shapes and ordering: samples[s, j] belongs to values[j] whatever the direction.
    At A1 = 0.08 the increasing sweep stays on the large-heel period-1 branch (≈ 19.4°)
    and the decreasing sweep on the small one (≈ 12°): hysteresis, as in the paper's
    Fig. 12c (there for 0.03 < A1 < 0.14). The responses are period-1: for A1 ≤ 0.04
    (λ1 ≈ −0.088 1/s, a factor e^-24 over the 150 transient periods) the 8 samples agree
    to 1e-6 deg; beyond the jump (λ1 ≈ −0.03 1/s, e^-8 of a ~8° jump) to 0.05 deg.
    At A1 = 0 both sweeps sit at the static heel 20.6° (paper §4a)."""
    assert sweep.samples.shape == (2, 5, 8, 4)
    assert sweep.directions == ("up", "down")
    assert np.all(np.asarray(sweep.status) == Status.SUCCESS)
    phi = sweep.component("phi")
    assert np.ptp(phi[:, [0, 1]], axis=2).max() < 1e-6
    assert np.ptp(phi, axis=2).max() < 0.05
    assert phi[0, 0, 0] == pytest.approx(20.6, abs=0.1) and phi[1, 0, 0] == pytest.approx(20.6, abs=0.1)
    assert phi[0, 2, 0] > 18.5 and phi[1, 2, 0] < 13.5


def test_sweep_matches_sequential_simulation(sweep):
    """The increasing sweep equals a value-by-value computation with the core
    stroboscopic sampler (same fixed-step Dopri8 at 30 steps per period), carrying the
    state by hand: 1e-8 rad (only the time origin of the forcing differs, a round-off
    effect that the stable period-1 orbits damp)."""
    m = fj.FloodedShip()
    opts = fj.IntegratorOptions(steps_per_period=30)
    u = np.array([fj.static_equilibria(fj.default_params())[-1].phi, 0.0, 0.0, 0.0])
    for j, a1 in enumerate(VALUES[:3]):
        ts, us, st = fj.stroboscopic_samples(m, fj.default_params(A1=float(a1)), u, n_transient=150, n_samples=9,
                                             options=opts)
        np.testing.assert_allclose(np.asarray(sweep.samples[0, j]), np.asarray(us[:8]), atol=1e-8)
        u = np.asarray(us[8])


def test_exponents_along_the_sweep(sweep):
    """sweep_lyapunov starts every value from the sweep's state: on the period-1
    branches every exponent is negative (stable), and the shapes follow (S, V, k)."""
    r = sweep_lyapunov(fj.FloodedShip(), sweep, options=LyapunovOptions(n_transient=0, n_average=50, n_exponents=2))
    assert r.exponents.shape == (2, 5, 2)
    assert np.all(np.asarray(r.exponents) < 0)
    assert np.all(np.asarray(r.status) == Status.SUCCESS)


def test_independent_sweeps_are_batched():
    """Parameters given as arrays make independent sweeps, integrated as one batch: each
    equals the sweep run on its own (1e-12: the lanes share no arithmetic)."""
    m = fj.FloodedShip()
    kw = dict(options=CHEAP_UP)
    both = brute_force_sweep(m, fj.default_params().replace(Omega=jnp.array([3.0, 3.5])), "A1", [0.1, 0.2], **kw)
    one = brute_force_sweep(m, fj.default_params().replace(Omega=jnp.array([3.5, 3.5])), "A1", [0.1, 0.2], **kw)
    assert both.samples.shape == (2, 2, 3, 4)
    np.testing.assert_allclose(np.asarray(both.samples[1]), np.asarray(one.samples[1]), atol=1e-12)
    assert not np.allclose(np.asarray(both.samples[0]), np.asarray(both.samples[1]))


def test_detect_period_and_spread_on_synthetic_samples():
    """Exact answers on hand-made stroboscopic sequences (K=8, n=1, B=4 lanes):
    constant -> 1, alternating -> 2, period 3 -> 3, aperiodic -> 0; a NaN lane -> -1."""
    k = np.arange(8)
    lanes = np.stack([np.full(8, 0.3), np.where(k % 2, 1.0, -1.0), np.sin(2 * np.pi * k / 3), np.sqrt(k + 0.5)], axis=-1)
    s = jnp.asarray(lanes[:, None, :])
    np.testing.assert_array_equal(np.asarray(detect_period(s, max_period=4)), [1, 2, 3, 0])
    np.testing.assert_allclose(np.asarray(stroboscopic_spread(s)), np.ptp(lanes, axis=0))
    bad = s.at[3, 0, 1].set(jnp.nan)
    assert int(detect_period(bad, max_period=4)[1]) == -1
    with pytest.raises(ValueError, match="2\\*max_period"):
        detect_period(s, max_period=5)


def test_bad_sweep_input():
    """Unknown parameters, bad directions, a batched swept parameter and out-of-range
    values are refused with messages naming them, before compiling."""
    m, p = fj.FloodedShip(), fj.default_params()
    with pytest.raises(ValueError, match="unknown parameter"):
        brute_force_sweep(m, p, "A7", [0.1])
    with pytest.raises(ValueError, match="directions"):
        brute_force_sweep(m, p, "A1", [0.1], options=SweepOptions(directions=("sideways",)))
    with pytest.raises(ValueError, match="batched"):
        brute_force_sweep(m, p.replace(A1=jnp.zeros(2)), "A1", [0.1])
    with pytest.raises(ValueError, match="Omega"):
        brute_force_sweep(m, p, "Omega", [-1.0, 2.0])
    with pytest.raises(ValueError, match="autonomous"):
        brute_force_sweep(fj.Lorenz(), None, "rho", [28.0])


# ----------------------------------------------------------------------------- API
def test_options_deprecated_keywords_and_model_defaults():
    """SweepOptions replaces the loose keyword arguments: the old keywords still work,
    with a DeprecationWarning, and give the same sweep bitwise (same compiled kernel);
    the swept parameter defaults to the model's forcing amplitude (A1 for the flooded
    ship); every result carries stats; strings are refused as directions."""
    m = fj.FloodedShip()
    new = brute_force_sweep(m, fj.default_params(), values=[0.1, 0.2], options=CHEAP_UP)
    assert new.parameter == "A1" and new.directions == (SweepDirection.UP,) and new.directions == ("up",)
    with pytest.warns(DeprecationWarning, match="SweepOptions"):
        old = brute_force_sweep(m, fj.default_params(), "A1", [0.1, 0.2], n_transient=20, n_samples=3,
                                steps_per_period=12, solver=diffrax.Tsit5(), directions=("up",))
    np.testing.assert_array_equal(np.asarray(old.samples), np.asarray(new.samples))
    assert new.stats["n_points"] == 2 and new.stats["n_steps"] == 2 * (20 + 3) * 12 and new.stats["wall_time_s"] > 0
    with pytest.raises(ValueError, match="SweepDirection"):
        SweepOptions(directions=("up",))
    with pytest.raises(TypeError, match="not both"):
        brute_force_sweep(m, None, "A1", [0.1], options=CHEAP_UP, n_samples=3)


def test_one_stroboscopic_sampler_through_every_route():
    """The fixed-step stroboscopic samples are the same through every public route — the
    core sampler fj.stroboscopic_samples (fixed steps), a one-value sweep and the scan's
    stroboscopic spread (its final state and spread) — to 1e-12: one sampler (the lane
    integrator), only the lane count differs. A new t0 does not recompile the sampler."""
    m, p = fj.FloodedShip(), fj.default_params(A1=0.2)
    u0 = np.asarray(m.rest_state(p))
    opts = fj.IntegratorOptions(solver=diffrax.Tsit5(), steps_per_period=12)
    ts, us, st = fj.stroboscopic_samples(m, p, u0, n_transient=20, n_samples=3, options=opts)
    assert int(st) == Status.SUCCESS
    np.testing.assert_allclose(np.asarray(ts), 20 * 2 * np.pi / 3.5 + np.arange(3) * 2 * np.pi / 3.5, rtol=1e-15)
    sw = brute_force_sweep(m, p, "A1", [0.2], u0=u0, options=CHEAP_UP)
    np.testing.assert_allclose(np.asarray(sw.samples[0, 0]), np.asarray(us), rtol=0, atol=1e-12)
    q = StroboscopicSpread(n_transient=20, n_samples=3, steps_per_period=12, solver=diffrax.Tsit5())
    sc = fj.parameter_scan(m, p, points={"A1": [0.2]}, quantity=q, u0=u0, progress=False)
    np.testing.assert_allclose(sc["final_state"][0], np.asarray(us[-1]), rtol=0, atol=1e-12)
    assert sc["spread"][0] == pytest.approx(float(np.ptp(np.asarray(us[:, 0]))), abs=1e-12)
    from floodjax.poincare import _strobe_lanes_jit

    n_compiled = _strobe_lanes_jit._cached._cache_size()
    fj.stroboscopic_samples(m, p, u0, n_transient=20, n_samples=3, options=opts, t0=0.25)
    assert _strobe_lanes_jit._cached._cache_size() == n_compiled


def test_throw_on_a_failing_sweep():
    """throw=True raises FloodjaxError when a value of a sweep blew up (softening Duffing
    with a large forcing); throw=False returns the NONFINITE status."""
    m = fj.Duffing()
    p = fj.DuffingParams(delta=0.2, alpha=1.0, beta=-1.0, gamma=0.05, Omega=1.0)
    kw = dict(u0=[0.0, 0.0], options=CHEAP_UP)
    r = brute_force_sweep(m, p, "gamma", [0.05, 5.0], **kw)
    np.testing.assert_array_equal(np.asarray(r.status), [[Status.SUCCESS, Status.NONFINITE]])
    assert r.component("x").shape == (1, 2, 3)
    np.testing.assert_array_equal(r.component("x"), np.asarray(r.samples[..., 0]))  # not an angle: no degrees
    with pytest.raises(fj.FloodjaxError, match="1 of 2 points failed"):
        brute_force_sweep(m, p, "gamma", [0.05, 5.0], throw=True, **kw)
