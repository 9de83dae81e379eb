"""Lyapunov spectra of flows and maps (floodjax.lyapunov) against exact and published values."""

import math
from typing import ClassVar

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import floodjax as fj
from floodjax.lyapunov import (
    ForcingTable,
    LyapunovOptions,
    MapLyapunovOptions,
    kaplan_yorke_dimension,
    lyapunov_spectrum,
    map_lyapunov_spectrum,
    split_time_dependence,
)
from floodjax.models.base import AbstractFlowModel, AbstractParams, param_field
from floodjax.status import Status

# ----------------------------------------------------------------------------- helpers
_ROT = None


def _rotation():
    """A fixed orthogonal 3x3 matrix (QR of a fixed random matrix)."""
    global _ROT
    if _ROT is None:
        q, _ = np.linalg.qr(np.random.default_rng(7).normal(size=(3, 3)))
        _ROT = q
    return _ROT


LINEAR_EXPONENTS = np.array([0.3, -0.2, -1.1])


class _LinParams(AbstractParams):
    scale: jnp.ndarray = param_field()


class LinearFlow(AbstractFlowModel):
    """du/dt = s · R diag(0.3, -0.2, -1.1) Rᵀ u: a symmetric (normal) linear system whose
    Lyapunov exponents are exactly s·(0.3, -0.2, -1.1)."""

    state_names: ClassVar[tuple] = ("x", "y", "z")
    params_class: ClassVar[type] = _LinParams

    def default_params(self):
        return _LinParams(scale=1.0)

    def vector_field(self, t, u, p):
        A = jnp.asarray(_rotation() @ np.diag(LINEAR_EXPONENTS) @ _rotation().T)
        return p.scale * (A @ u)


SHIP_DIV_OPTS = LyapunovOptions(n_transient=50, n_align=5, n_average=200, steps_per_period=30, divergence=True)


@pytest.fixture(scope="module")
def ship_pair():
    """A periodic (A1 = 0.3) and a chaotic (A1 = 0.7) flooded-ship point, one batch."""
    # the provisional coefficients, whose chaotic point A1 = 0.7 these numbers describe (the
    # calibrated default is quasi-periodic there: docs/calibration.md)
    p = fj.default_params(preset="provisional").replace(A1=jnp.array([0.3, 0.7]), Omega=jnp.array([3.5, 3.5]))
    return p, lyapunov_spectrum(fj.FloodedShip(), p, options=SHIP_DIV_OPTS)


# ----------------------------------------------------------------------------- references
def test_lorenz_spectrum_matches_published_values():
    """Lorenz-63 (σ=10, ρ=28, β=8/3): λ = (0.9056, 0, −14.5723) (Sprott 2003, *Chaos and
    Time-Series Analysis*, Oxford UP, appendix A).

    A finite average over 4000 time units fluctuates by a few 1e-3 in λ1, well inside the
    1 % asked; λ2 = 0 is approached like 1/T (|λ2| < 0.01); the sum is exactly the
    constant divergence −(σ + 1 + β) up to the integration error (Dopri8, h = 0.02:
    ~1e-10 per unit time), checked to 1e-7.
    """
    opts = LyapunovOptions(n_transient=50, n_align=20, n_average=4000, steps_per_period=50, interval=1.0)
    r = lyapunov_spectrum(fj.Lorenz(), u0=[1.0, 1.0, 20.0], options=opts, throw=True)
    lam = np.asarray(r.exponents)
    assert r.units == "1/time"
    assert lam[0] == pytest.approx(0.9056, rel=0.01)
    assert abs(lam[1]) < 0.01
    assert lam[2] == pytest.approx(-14.5723, rel=0.01)
    assert float(r.sum) == pytest.approx(-(10 + 1 + 8 / 3), rel=1e-7)
    assert r.kaplan_yorke_dimension() == pytest.approx(2.062, abs=0.01)  # Sprott: D_KY = 2.0624


def test_henon_spectrum_matches_published_values():
    """Hénon map (a=1.4, b=0.3): λ = (0.41922, −1.62319) per iteration (Sprott 2003;
    Grassberger & Procaccia 1983 give λ1 ≈ 0.42). 10^5 iterations fix λ1 to ~1e-3,
    inside the 1 %; the sum is exactly log|det J| = log b for every iteration, checked
    to 1e-10 (round-off of the 10^5-term sum)."""
    r = map_lyapunov_spectrum(fj.Henon(), u0=[0.1, 0.1], options=MapLyapunovOptions(n_average=100_000), throw=True)
    lam = np.asarray(r.exponents)
    assert r.units == "1/iteration"
    assert lam[0] == pytest.approx(0.4192, rel=0.01)
    assert lam[1] == pytest.approx(-1.6232, rel=0.01)
    assert float(r.sum) == pytest.approx(math.log(0.3), rel=1e-10)


def test_linear_normal_system_exponents_exact():
    """For du/dt = A u with symmetric A the exponents are A's eigenvalues exactly; after
    the basis aligns (40 intervals, misalignment ~e^{-0.5·40}) every interval gives them to
    the integration error (Dopri8, h = 0.05: ~1e-14). Checked to 1e-6, for two scales in
    one batch."""
    opts = LyapunovOptions(n_transient=0, n_align=40, n_average=50, steps_per_period=20, interval=1.0)
    p = _LinParams(scale=jnp.array([1.0, 2.0]))
    r = lyapunov_spectrum(LinearFlow(), p, u0=[0.0, 0.0, 0.0], options=opts)  # tangent flow is state-independent
    np.testing.assert_allclose(np.asarray(r.exponents), np.outer([1.0, 2.0], LINEAR_EXPONENTS), rtol=0, atol=1e-6)
    assert np.all(np.asarray(r.status) == Status.SUCCESS)


def test_forced_linear_oscillator_sum_and_exponents():
    """x'' + 2ζω0 x' + ω0² x = F cos Ωt: both exponents are −ζω0 (complex eigenvalues);
    their sum is the trace −2ζω0 to the integration error (1e-9), each one converges
    like (log of the eigenvector condition)/T: within 2e-3 after 300 periods."""
    m = fj.LinearOscillator()
    p = m.default_params()
    opts = LyapunovOptions(n_transient=10, n_average=300, steps_per_period=20)
    r = lyapunov_spectrum(m, p, options=opts, throw=True)
    zw = float(p.zeta * p.omega0)
    assert float(r.sum) == pytest.approx(-2 * zw, rel=1e-9)
    np.testing.assert_allclose(np.asarray(r.exponents), [-zw, -zw], atol=2e-3)


# ----------------------------------------------------------------------------- flooded ship
def test_sum_of_exponents_equals_mean_divergence(ship_pair):
    """Σλ_i = ⟨div F⟩ (Liouville): the sum of log R_ii is log|det| of the tangent map and
    ∫ div F dt is integrated along with it; they differ by the integration error of the
    tangent flow (Dopri8, 30 steps per period: ~1e-10 per period), checked to 1e-6
    relative, for a periodic and a chaotic point."""
    _, r = ship_pair
    s = np.asarray(r.sum)
    md = np.asarray(r.mean_divergence)
    np.testing.assert_allclose(s, md, rtol=1e-6)
    assert np.all(np.asarray(r.status) == Status.SUCCESS)


def test_ship_periodic_and_chaotic_points(ship_pair):
    """A1 = 0.3 (Ω = 3.5, A0 = 1): a stable period-1 response, λ1 < 0 (here about
    −0.014 1/s, damping-dominated); A1 = 0.7: chaos, λ1 in (0.05, 0.35) 1/s (a finite-time
    estimate over 200 periods of a chaotic orbit; the 3000-period value is ≈ 0.18), one
    positive exponent only, and D_KY between 1 and 2."""
    _, r = ship_pair
    lam = np.asarray(r.exponents)
    assert np.all(np.diff(lam, axis=1) <= 1e-12)  # sorted
    assert lam[0, 0] < 0
    assert 0.05 < lam[1, 0] < 0.35 and lam[1, 1] < 0.0
    dky = r.kaplan_yorke_dimension()
    assert 1.0 < dky[1] < 2.0 and dky[0] == 0.0
    # history: the last checkpoint is the result
    np.testing.assert_allclose(np.asarray(r.history)[:, -1], lam, rtol=1e-12)
    assert int(r.history_periods[-1]) == SHIP_DIV_OPTS.n_average


@settings(max_examples=4, deadline=None)
@given(st.floats(0.0, 0.8), st.floats(2.5, 4.5), st.floats(0.0, 0.15))
def test_liouville_property_random_parameters(a1, omega, nu):
    """Property: Σλ = ⟨div F⟩ for any (A1, Ω, ν_φ) (same tolerance and reason as above;
    batch of two points so the compiled kernel of the fixture is reused)."""
    p = fj.default_params(nu_phi=nu).replace(A1=jnp.array([a1, 0.5 * a1]), Omega=jnp.array([omega, omega]))
    r = lyapunov_spectrum(fj.FloodedShip(), p, options=SHIP_DIV_OPTS)
    np.testing.assert_allclose(np.asarray(r.sum), np.asarray(r.mean_divergence), rtol=1e-6)


def test_flow_kernel_agrees_with_stroboscopic_map_spectrum():
    """Independent path: the map version on floodjax.make_map (fixed steps; Jacobian–vector
    products by jax.linearize through the whole period) divided by the period equals the
    flow kernel on a stable periodic orbit (A1 = 0.3), to 1e-8 (both converge to the same
    orbit; only round-off differs). A short tableau (Bosh3, 40 steps) keeps compilation
    cheap; the identity does not depend on the tableau."""
    m = fj.FloodedShip()
    p = fj.default_params(A1=0.3)
    opts = LyapunovOptions(n_transient=100, n_align=5, n_average=100, steps_per_period=40, solver=diffrax.Bosh3())
    flow = lyapunov_spectrum(m, p, options=opts)
    T = fj.make_map(m, options=fj.IntegratorOptions(solver=diffrax.Bosh3(), steps_per_period=40))
    u0 = np.array([fj.static_equilibria(p)[-1].phi, 0.0, 0.0, 0.0])
    mp = map_lyapunov_spectrum(T, p, u0, options=MapLyapunovOptions(n_transient=100, n_align=5, n_average=100))
    period = 2 * math.pi / 3.5
    np.testing.assert_allclose(np.asarray(mp.exponents) / period, np.asarray(flow.exponents), atol=1e-8)
    # the tabulated forcing (default) and the plain evaluation agree to round-off
    plain = lyapunov_spectrum(m, p, options=opts.replace(forcing_table=ForcingTable.NONE))
    np.testing.assert_allclose(np.asarray(plain.exponents), np.asarray(flow.exponents), atol=1e-10)


@pytest.mark.parametrize("model", [fj.FloodedShip(), fj.Duffing(), fj.LinearOscillator()])
def test_time_split_reproduces_the_vector_field(model):
    """split_time_dependence: known(t, p) then unknown(r_t, r_c, u, p) equals F(t, u, p)
    on random times and states to 1e-13 (same operations, reordered into two passes),
    and finds at least one u-independent, t-dependent value (the forcing)."""
    p = model.default_params()
    rng = np.random.default_rng(3)
    split = split_time_dependence(model.vector_field, jnp.zeros(()), jnp.zeros(model.n_state), p)
    assert split.n_time_values >= 1
    for _ in range(5):
        t = float(rng.uniform(0, 10))
        u = jnp.asarray(rng.uniform(-0.5, 0.5, model.n_state))
        rt, rc = split.known(jnp.asarray(t), p)
        np.testing.assert_allclose(np.asarray(split.unknown(rt, rc, u, p)), np.asarray(model.vector_field(t, u, p)),
                                   rtol=1e-13, atol=1e-13)


def test_blow_up_of_one_lane_spares_the_others():
    """Softening Duffing (β < 0): with a large forcing the state escapes to infinity;
    that lane gives NaN and NONFINITE, the other lane's spectrum equals the one computed
    alone (to 1e-12: the lanes share no arithmetic)."""
    m = fj.Duffing()
    base = fj.DuffingParams(delta=0.2, alpha=1.0, beta=-1.0, gamma=0.05, Omega=1.0)
    opts = LyapunovOptions(n_transient=20, n_average=50, steps_per_period=30)
    both = lyapunov_spectrum(m, base.replace(gamma=jnp.array([0.05, 5.0])), u0=[0.0, 0.0], options=opts)
    alone = lyapunov_spectrum(m, base.replace(gamma=jnp.array([0.05, 0.05])), u0=[0.0, 0.0], options=opts)
    st_ = np.asarray(both.status)
    assert st_[0] == Status.SUCCESS and st_[1] == Status.NONFINITE
    assert np.all(np.isnan(np.asarray(both.exponents[1])))
    np.testing.assert_allclose(np.asarray(both.exponents[0]), np.asarray(alone.exponents[0]), atol=1e-12)
    with pytest.raises(fj.FloodjaxError, match="NONFINITE"):
        lyapunov_spectrum(m, base.replace(gamma=5.0), u0=[0.0, 0.0], options=opts, throw=True)


def test_largest_exponent_only_matches_full_spectrum(ship_pair):
    """n_exponents=1 integrates one tangent vector; its λ1 equals the full spectrum's λ1
    on the periodic orbit (A1 = 0.3) to 1e-9: the first column of the Gram–Schmidt basis
    evolves independently of the others, so only round-off differs (the chaotic lane is
    not compared: round-off differences grow there)."""
    p, full = ship_pair
    one = lyapunov_spectrum(fj.FloodedShip(), p, options=SHIP_DIV_OPTS.replace(n_exponents=1, divergence=False))
    assert one.exponents.shape == (2, 1)
    assert float(one.exponents[0, 0]) == pytest.approx(float(full.exponents[0, 0]), abs=1e-9)


# ----------------------------------------------------------------------------- bad input
def test_bad_options_and_inputs_raise_before_compiling():
    """Options are checked on construction and inputs before any tracing, with messages
    that name the argument."""
    with pytest.raises(ValueError, match="n_average"):
        LyapunovOptions(n_average=0)
    with pytest.raises(ValueError, match="steps_per_period"):
        LyapunovOptions(steps_per_period=0)
    with pytest.raises(TypeError, match="explicit diffrax"):
        LyapunovOptions(solver=diffrax.Kvaerno5())
    with pytest.raises(ValueError, match="interval"):
        LyapunovOptions(interval=-1.0)
    m = fj.FloodedShip()
    with pytest.raises(ValueError, match="n_exponents"):
        lyapunov_spectrum(m, options=LyapunovOptions(n_exponents=5))
    with pytest.raises(ValueError, match="u0"):
        lyapunov_spectrum(m, u0=[0.1, 0.2])
    with pytest.raises(ValueError, match="rho"):
        lyapunov_spectrum(m, fj.default_params(rho=-0.1))
    with pytest.raises(ValueError, match="batch size"):
        lyapunov_spectrum(m, fj.default_params().replace(A1=jnp.zeros(3), Omega=jnp.ones(4)))
    with pytest.raises(TypeError, match="map"):
        map_lyapunov_spectrum(m)
    with pytest.raises(ValueError, match="shape"):
        map_lyapunov_spectrum(lambda u, p: u[:1], None, jnp.zeros(2))
    with pytest.raises(ValueError, match="n_average"):
        map_lyapunov_spectrum(fj.Henon(), options=MapLyapunovOptions(n_average=0))


def test_plain_map_function_and_protocol_map():
    """A plain function and the same map in floodjax's (u, status) protocol give the
    same exponents (bitwise: same arithmetic); the logistic map at r = 4 has λ = log 2
    (exact, Ulam–von Neumann), checked to 1e-2 over 10^5 iterations."""
    plain = lambda u, p: jnp.stack([1.0 - 1.4 * u[0] ** 2 + u[1], 0.3 * u[0]])  # noqa: E731
    proto = lambda u, p: (plain(u, p), jnp.asarray(0, jnp.int32))  # noqa: E731
    a = map_lyapunov_spectrum(plain, None, jnp.array([0.1, 0.1]), options=MapLyapunovOptions(n_average=2000))
    b = map_lyapunov_spectrum(proto, None, jnp.array([0.1, 0.1]), options=MapLyapunovOptions(n_average=2000))
    np.testing.assert_array_equal(np.asarray(a.exponents), np.asarray(b.exponents))
    lg = map_lyapunov_spectrum(fj.Logistic(), fj.LogisticParams(r=4.0), [0.3], options=MapLyapunovOptions(n_average=100_000))
    assert float(lg.exponents[0]) == pytest.approx(math.log(2.0), abs=1e-2)


def test_kaplan_yorke_dimension_formula():
    """D_KY = j + Σ_{i≤j} λ_i/|λ_{j+1}| (Kaplan & Yorke 1979) on hand-made spectra."""
    assert kaplan_yorke_dimension([0.9056, 0.0, -14.5723]) == pytest.approx(2 + 0.9056 / 14.5723)
    assert kaplan_yorke_dimension([-0.1, -0.2]) == 0.0
    assert kaplan_yorke_dimension([0.5, 0.1]) == 2.0
    assert math.isnan(kaplan_yorke_dimension([0.1, float("nan")]))


# ----------------------------------------------------------------------------- API
def test_options_objects_and_their_deprecated_forms():
    """map_lyapunov_spectrum takes a MapLyapunovOptions; the old keyword arguments still
    work with a DeprecationWarning and give the same exponents bitwise (same program).
    LyapunovOptions(tabulate_forcing=False) is the deprecated spelling of
    forcing_table=ForcingTable.NONE; make_lane_system of lane_integrator_from_options."""
    new = map_lyapunov_spectrum(fj.Henon(), u0=[0.1, 0.1], options=MapLyapunovOptions(n_average=2000))
    with pytest.warns(DeprecationWarning, match="MapLyapunovOptions"):
        old = map_lyapunov_spectrum(fj.Henon(), u0=[0.1, 0.1], n_average=2000)
    np.testing.assert_array_equal(np.asarray(old.exponents), np.asarray(new.exponents))
    assert new.stats["n_iterations"] == 1000 + 20 + 2000 and new.stats["n_points"] == 1
    with pytest.raises(TypeError, match="not both"):
        map_lyapunov_spectrum(fj.Henon(), options=MapLyapunovOptions(), n_average=10)
    with pytest.warns(DeprecationWarning, match="forcing_table"):
        o = LyapunovOptions(tabulate_forcing=False)
    assert o.forcing_table is ForcingTable.NONE and o == LyapunovOptions(forcing_table=ForcingTable.NONE)
    import floodjax.lyapunov as L

    with pytest.warns(DeprecationWarning, match="lane_integrator_from_options"):
        assert L.make_lane_system is L.lane_integrator_from_options


def test_t0_is_a_value_not_a_compile_time_constant_and_stats():
    """A new section phase t0 reuses the compiled Lyapunov kernel (t0 is passed as an
    array), and the result's stats say how much work was done (points, periods,
    Runge–Kutta steps per point); the summary gives only angle states in degrees (none
    for the linear oscillator, whose states are x and v)."""
    from floodjax.compilation_cache import filter_jit_with_options
    from floodjax.lyapunov.flow_kernel import _spectrum_call
    from floodjax.lyapunov.lanes import LEGACY_CPU_EMITTERS

    def compiled():  # both compiled variants (lane_compiler_options picks one per model and k)
        return sum(filter_jit_with_options(_spectrum_call, o)._cached._cache_size() for o in (None, LEGACY_CPU_EMITTERS))

    m = fj.LinearOscillator()
    opts = LyapunovOptions(n_transient=10, n_average=300, steps_per_period=20)
    a = lyapunov_spectrum(m, options=opts)
    n = compiled()
    b = lyapunov_spectrum(m, options=opts.replace(t0=0.37))
    assert compiled() == n
    zw = float(m.default_params().zeta * m.default_params().omega0)
    assert float(b.sum) == pytest.approx(-2 * zw, rel=1e-9)  # the phase does not change the trace
    assert a.stats == dict(a.stats, n_points=1, n_periods=320, n_steps=6400) and a.stats["wall_time_s"] > 0
    assert "final_state_deg" not in a.summary()


def test_lane_compiler_options_choose_emitters_not_results():
    """The lane kernels' XLA:CPU emitter choice (lane_compiler_options: the older loop
    emitters for one tangent vector and for the box ship, measured faster there) changes
    code generation only: lambda1 of the flooded ship at a periodic point computed by the
    legacy-emitter kernel (LargestExponent's choice) equals the default-emitter kernel's to
    1e-12 1/s (round-off in the order of operations; the exponent itself is about -0.007 1/s), and
    the rule picks the options as documented (1 tangent: legacy; 4 on the flooded ship:
    default; 4 on the box: legacy)."""
    from floodjax.compilation_cache import filter_jit_with_options
    from floodjax.lyapunov.flow_kernel import _spectrum_call
    from floodjax.lyapunov.lanes import LEGACY_CPU_EMITTERS, lane_compiler_options, lane_integrator_from_options

    _spectrum_jit_default = filter_jit_with_options(_spectrum_call, None)
    _spectrum_jit_legacy = filter_jit_with_options(_spectrum_call, LEGACY_CPU_EMITTERS)

    m, box = fj.FloodedShip(), fj.BoxShip()
    assert lane_compiler_options(m, 1) == LEGACY_CPU_EMITTERS and lane_compiler_options(m, 4) is None
    assert lane_compiler_options(box, 4) == LEGACY_CPU_EMITTERS
    assert lane_compiler_options(box.lane_model(), 4) == LEGACY_CPU_EMITTERS
    p = fj.default_params(A1=0.3)
    opts = LyapunovOptions(n_transient=100, n_average=100, steps_per_period=10, n_exponents=1, divergence=False)
    system = lane_integrator_from_options(m, opts)
    u0 = jnp.asarray(m.rest_state(p))[:, None]
    pb = jax.tree_util.tree_map(jnp.asarray, p)
    args = (system, pb, u0, 1, opts.n_transient, opts.n_align, opts.n_average, opts.history_points, False)
    a = np.asarray(_spectrum_jit_default(*args)["exponents"])
    b = np.asarray(_spectrum_jit_legacy(*args)["exponents"])
    assert np.all(np.isfinite(a)) and abs(float(a[0, 0])) > 1e-3
    np.testing.assert_allclose(b, a, rtol=0, atol=1e-12)
