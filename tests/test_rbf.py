"""The Gaussian RBF model of embedded series (floodjax.rbf; paper §2, Figs 5–7).

References are independent of floodjax's own outputs: scipy's ``RBFInterpolator`` (the
same regularised problem with every point a centre), the Hénon map (λ = 0.419, −1.623 per
iteration: Sprott 2003; correlation dimension ≈ 1.2: Grassberger & Procaccia 1983), the
Lorenz system integrated by scipy (λ1 = 0.906: Sprott 2003), exact linear dynamics, and
the flooded ship's own tangent-flow spectrum (tests/test_rbf_ship.py).
"""

import json
import math

import jax.numpy as jnp
import numpy as np
import pytest
from scipy.spatial import cKDTree

import floodjax as fj
from floodjax.io import FileFormatError
from floodjax.rbf import (
    CentreRule,
    FitOptions,
    LocalLinearPredictor,
    RBFNetwork,
    RefineOptions,
    SpectrumOrbit,
    fit_rbf,
    forecast,
    free_run,
    gaussian_design,
    load_network,
    model_spectrum,
    read_series,
    rrmse_curve,
    save_network,
    settings_path,
    solve_weights,
)
from floodjax.status import Status
from floodjax.timeseries import delay_embed

HENON_L1, HENON_L2 = 0.4192, -1.6232  # Sprott (2003), appendix A
LORENZ_L1 = 0.9056  # Sprott (2003), appendix A


def henon_x(n, skip=100):
    u = np.array([0.1, 0.1])
    out = np.empty(n + skip)
    for i in range(n + skip):
        u = np.array([1.0 - 1.4 * u[0] ** 2 + u[1], 0.3 * u[0]])
        out[i] = u[0]
    return out[skip:]


def correlation_dimension(x, dim=2, lag=1, lo=0.01, hi=0.2):
    """A small Grassberger–Procaccia estimate: the slope of log C(r) against log r over
    r in [lo, hi] × the attractor's extent, C from cKDTree pair counts (self pairs
    removed). Used on the data and on the free run alike, so its bias cancels."""
    Y = np.asarray(delay_embed(np.asarray(x), dim, lag))
    r = np.geomspace(lo, hi, 10) * np.ptp(Y, axis=0).max()
    tree = cKDTree(Y)
    N = len(Y)
    C = (tree.count_neighbors(tree, r) - N) / (N * (N - 1.0))
    return float(np.polyfit(np.log(r), np.log(C), 1)[0])


@pytest.fixture(scope="module")
def henon():
    x = henon_x(6000)
    fit = fit_rbf(x, 2, 1, options=FitOptions(n_centres=100, n_train=1000, smoothing=1e-6, refine=None))
    return x, fit


# ---------------------------------------------------------------------------- closed form
def test_closed_form_equals_scipy_rbf_interpolator():
    """With every training point a centre, the smoothing-RBI objective Σr² + λwᵀGw with
    an affine term is exactly the problem scipy's RBFInterpolator(kernel='gaussian',
    smoothing=λ, degree=1) solves ((K + λI)α + Pβ = y, Pᵀα = 0), so the predictions at
    new points agree. Tolerance 1e-7 relative to the data scale: both solve a
    well-conditioned 150-point system (B chosen so that cond(K) ~ 1e4) in float64."""
    from scipy.interpolate import RBFInterpolator

    rng = np.random.default_rng(3)
    Z = rng.uniform(-1, 1, (150, 2))
    t = np.sin(2 * Z[:, 0]) * Z[:, 1] + 0.05 * rng.standard_normal(150)
    B, lam = 8.0, 0.1
    w, a, b = solve_weights(jnp.asarray(Z), jnp.asarray(t), jnp.asarray(Z), B, lam)
    Znew = rng.uniform(-1, 1, (40, 2))
    ours = np.asarray(gaussian_design(jnp.asarray(Znew), jnp.asarray(Z), B) @ w + Znew @ np.asarray(a) + float(b))
    ref = RBFInterpolator(Z, t, kernel="gaussian", epsilon=math.sqrt(B), smoothing=lam, degree=1)(Znew)
    assert np.max(np.abs(ours - ref)) < 1e-7 * np.ptp(t)


def test_affine_term_makes_linear_dynamics_exact():
    """x_k = 2 + cos(0.3 k) obeys the affine recurrence x_{k+1} = 2cos(0.3)·x_k − x_{k−1}
    + 2(2 − 2cos 0.3): the affine part reproduces it alone, so the one-step error is at
    round-off level (1e-9 of the standard deviation) and the penalised Gaussian weights
    vanish — the documented role of the affine term."""
    x = 2.0 + np.cos(0.3 * np.arange(2000))
    fit = fit_rbf(x, 2, 1, options=FitOptions(n_centres=10, n_train=500, smoothing=1e-3, refine=None))
    assert fit.closed_form.train_rrmse < 1e-9 and fit.closed_form.validation_rrmse < 1e-9
    assert float(jnp.max(jnp.abs(fit.network.weights))) < 1e-6
    # in standardised units the recurrence is z' = 2cos(0.3) z − z_prev: (a_prev, a_now) = (−1, 2cos 0.3)
    assert np.allclose(np.asarray(fit.network.linear), [-1.0, 2 * np.cos(0.3)], atol=1e-6)


# ---------------------------------------------------------------------------- Hénon
def test_henon_one_step_free_run_dimension_and_spectrum(henon):
    """The Hénon x-series (n = 2, τ = 1): one-step RRMSE on the held-out block < 0.01
    (issue 10; the map is a quadratic polynomial of the two delays, so a smooth
    interpolant reaches ~1e-3); the 3000-iteration free run stays on a bounded set
    within 5 % of the data's range, with a correlation dimension within 0.1 of the
    data's (same estimator on both, ~1.2); λ1 within 10 % of 0.4192 and λ2 within 10 %
    of −1.6232 per iteration (finite averages of a chaotic orbit converge to ~1 % over
    10⁴ iterations; the rest is model error)."""
    x, fit = henon
    assert fit.ok and fit.closed_form.validation_rrmse < 0.01
    run = free_run(fit.network, fit.last_state, 3000)
    assert run.ok
    span = np.ptp(x)
    assert run.values.min() > x.min() - 0.05 * span and run.values.max() < x.max() + 0.05 * span
    d_data = correlation_dimension(x[:3000])
    d_model = correlation_dimension(run.values)
    assert abs(d_model - d_data) < 0.1 and 1.1 < d_data < 1.35
    spec = model_spectrum(fit.network, fit.last_state, n_transient=500, n_average=10_000)
    assert spec.ok and spec.samples_per_iteration == 1
    assert spec.per_sample[0] == pytest.approx(HENON_L1, rel=0.10)
    assert spec.per_sample[1] == pytest.approx(HENON_L2, rel=0.10)
    assert spec.kaplan_yorke_dimension == pytest.approx(1 + HENON_L1 / abs(HENON_L2), abs=0.05)


def test_spectrum_agrees_with_the_shared_map_tool(henon):
    """The network's map follows floodjax's map protocol with the network as the
    parameter pytree: floodjax.map_lyapunov_spectrum (jax.linearize, its own loop) and
    model_spectrum (jax.jacfwd blocks through the shared QR accumulator) agree to the
    convergence of 10⁴-iteration averages of the same attractor (2 %)."""
    _, fit = henon
    net = fit.network
    a = model_spectrum(net, fit.last_state, n_transient=500, n_average=10_000)
    b = fj.map_lyapunov_spectrum(net.map, net, jnp.asarray(fit.last_state), n_transient=500, n_average=10_000)
    assert np.allclose(a.per_iteration, np.asarray(b.exponents), rtol=0.02)


def test_data_orbit_spectrum_henon(henon):
    """Jacobians of the network along the measured orbit (Gençay & Dechert 1992) give the
    Hénon exponents as well (10 %: the network's derivatives are accurate on the data)."""
    x, fit = henon
    spec = model_spectrum(fit.network, orbit=SpectrumOrbit.DATA, series=x, first=fit.first_unseen, n_average=4000)
    assert spec.ok and spec.orbit is SpectrumOrbit.DATA
    assert spec.per_sample[0] == pytest.approx(HENON_L1, rel=0.10)
    assert spec.per_sample[1] == pytest.approx(HENON_L2, rel=0.10)


def test_rrmse_grows_and_beats_local_linear_at_one_step(henon):
    """RRMSE against the horizon: it starts at the one-step error, grows roughly like
    exp(λ1 m) (the doubling per iteration of Hénon ~ e^0.42), and reaches the level 0.5
    within a few tens of iterations; the network's one-step error is below the
    local-linear predictor's (a smooth global model against k = 6 neighbours)."""
    x, fit = henon
    net_curve = rrmse_curve(fit.network, x, max_steps=40, n_starts=300, first=fit.first_unseen)
    ll = LocalLinearPredictor.from_series(x, 2, 1, horizon=1, rows=fit.train_rows)
    ll_curve = rrmse_curve(ll, x, max_steps=40, n_starts=300, first=fit.first_unseen)
    r = net_curve.rrmse
    assert r[0] < 0.01 and r[-1] > 0.5 and net_curve.crossing_step is not None
    growth = np.log(r[12] / r[2]) / 10
    assert 0.25 < growth < 0.7
    assert net_curve.rrmse[0] < ll_curve.rrmse[0]
    assert ll_curve.crossing_step is not None and net_curve.summary()["n_starts"] == 300


# ---------------------------------------------------------------------------- Lorenz
def test_lorenz_largest_exponent():
    """The Lorenz x-series (σ = 10, ρ = 28, β = 8/3; scipy DOP853, rtol 1e-10, Δt =
    0.02, n = 3, τ = 5): λ1 of the fitted map along its free run, per second, within
    20 % of 0.9056 (issue 10), and the second exponent (the flow direction) near 0."""
    from scipy.integrate import solve_ivp

    def f(t, u):
        return [10 * (u[1] - u[0]), u[0] * (28 - u[2]) - u[1], u[0] * u[1] - 8 / 3 * u[2]]

    u0 = solve_ivp(f, (0, 30), [1.0, 1.0, 1.0], rtol=1e-10, atol=1e-10).y[:, -1]
    dt = 0.02
    ts = np.arange(3000) * dt
    x = solve_ivp(f, (0, ts[-1]), u0, t_eval=ts, rtol=1e-10, atol=1e-10, method="DOP853").y[0]
    fit = fit_rbf(x, 3, 5, options=FitOptions(n_centres=200, n_train=1000, stride=2, smoothing=1e-4, refine=None),
                  sampling_interval=dt)
    spec = model_spectrum(fit.network, fit.last_state, n_transient=1000, n_average=5000)
    assert spec.ok
    assert spec.per_second[0] == pytest.approx(LORENZ_L1, rel=0.20)
    assert abs(spec.per_second[1]) < 0.1 * LORENZ_L1


# ---------------------------------------------------------------------------- smoothing
def test_smoothing_penalty_helps_on_noisy_data():
    """The Hénon x-series with 5 % measurement noise, every one of 300 training points a
    centre: plain least squares (λ = 0) interpolates the noise, the smoothing penalty
    (λ = 0.1) does not; on 1000 held-out points the error against the noise-free values
    drops to less than half (measured 0.32 → 0.10)."""
    clean = henon_x(3000)
    noisy = clean + 0.05 * clean.std() * np.random.default_rng(0).standard_normal(clean.size)
    errs = {}
    for lam in (0.0, 0.1):
        fit = fit_rbf(noisy, 2, 1, options=FitOptions(n_centres=300, n_train=300, smoothing=lam, refine=None,
                                                      centre_rule=CentreRule.SUBSAMPLE, width_factors=(1 / 16,)))
        rows = np.arange(fit.first_unseen, fit.first_unseen + 1000)
        pred = np.asarray(fit.network.predict(np.asarray(delay_embed(noisy, 2, 1))[rows]))
        errs[lam] = np.sqrt(np.mean((pred - clean[rows + 2]) ** 2)) / noisy.std()
    assert errs[0.1] < 0.5 * errs[0.0]


# ---------------------------------------------------------------------------- refinement
def test_refinement_improves_badly_placed_centres():
    """Twelve centres drawn at random: the optax refinement of centres, width and weights
    on the one-step loss plus penalty lowers the held-out one-step error clearly (to
    less than 0.7× the closed form's), stops on the validation criterion, and the fit
    uses the better network. Both fits are reported."""
    x = henon_x(2000)
    fit = fit_rbf(x, 2, 1, options=FitOptions(
        n_centres=12, n_train=600, smoothing=1e-6, centre_rule=CentreRule.SUBSAMPLE, seed=4,
        refine=RefineOptions(learning_rate=3e-3, max_steps=1500, patience=300)))
    assert fit.refined is not None and fit.refine_steps > 0
    assert fit.refined.validation_rrmse < 0.7 * fit.closed_form.validation_rrmse
    assert fit.network is fit.refined.network and fit.used is fit.refined
    hist = fit.refine_history
    assert hist.shape[1] == 3 and np.all(np.diff(hist[:, 0]) > 0)
    d = fit.to_dict()
    assert d["used"] == "refined" and d["closed_form"]["validation_rrmse"] > d["refined"]["validation_rrmse"]


def test_per_centre_widths_start_from_the_shared_width():
    """With per-centre widths the refinement starts from the closed form (all B_j equal),
    where the per-centre penalty equals the shared one (smoothness_gram reduces to
    exp(−B r²)), so the refined fit is never worse on validation than the closed form."""
    x = henon_x(1500)
    fit = fit_rbf(x, 2, 1, options=FitOptions(n_centres=20, n_train=500, smoothing=1e-4, refine=RefineOptions(
        max_steps=60, per_centre_widths=True)))
    assert fit.refined.network.log_width.shape == (20,)
    assert fit.refined.validation_rrmse <= fit.closed_form.validation_rrmse + 1e-15
    shared = fit.closed_form.network
    per = RBFNetwork(shared.centres, jnp.full((20,), shared.log_width), shared.weights, shared.linear, shared.bias,
                     shared.offset, shared.scale, dim=2, lag=1)
    assert float(per.smoothness()) == pytest.approx(float(shared.smoothness()), rel=1e-12)


# ---------------------------------------------------------------------------- the map
def test_delay_map_structure_and_horizon_lag():
    """The map shifts the window and appends the prediction; with horizon = lag the state
    is the delay vector itself (L = n), with horizon 1 the delay history
    (L = (n − 1)τ + 1), and a horizon that does not divide the lag is refused."""
    x = henon_x(3000)
    xs = np.repeat(x, 2)  # a series where a lag of 2 samples is natural
    for h, L in ((2, 3), (1, 5)):
        fit = fit_rbf(xs, 3, 2, options=FitOptions(n_centres=30, n_train=400, horizon=h, refine=None))
        T = fit.network.map
        assert T.state_size == L and fit.last_state.shape == (L,)
        s = jnp.asarray(fit.last_state)
        nxt, st = T(s, fit.network)
        assert int(st) == Status.SUCCESS
        assert np.allclose(np.asarray(nxt[:-1]), np.asarray(s[1:]))
        assert float(nxt[-1]) == pytest.approx(float(fit.network(T.delay_vector(s))))
    with pytest.raises(ValueError, match="horizon must divide lag"):
        fit_rbf(xs, 3, 2, options=FitOptions(n_centres=30, n_train=400, horizon=3))


def test_free_run_escape_is_reported():
    """A network whose map diverges (a linear part with gain 3) escapes: the free run
    stops with NONFINITE, NaN afterwards, and the spectrum of its free run is NaN with a
    failure status (throw=True raises FloodjaxError)."""
    net = RBFNetwork(np.zeros((3, 1)), 0.0, np.zeros(3), np.array([3.0]), 0.0, 0.0, 1.0, dim=1, lag=1)
    run = free_run(net, np.array([1.0]), 50)
    assert not run.ok and run.status == Status.NONFINITE and run.n_valid < 50
    assert np.all(np.isnan(run.values[run.n_valid:]))
    spec = model_spectrum(net, np.array([1.0]), n_transient=10, n_average=100)
    assert not spec.ok and np.all(np.isnan(spec.per_sample))
    with pytest.raises(fj.FloodjaxError):
        model_spectrum(net, np.array([1.0]), n_transient=10, n_average=100, throw=True)


def test_forecast_matches_free_run(henon):
    """forecast() from one state is the free run from it (same map, same arithmetic)."""
    _, fit = henon
    run = free_run(fit.network, fit.last_state, 25)
    pred = forecast(fit.network, fit.last_state[None], 25)
    assert np.allclose(pred[0], run.values, rtol=0, atol=1e-12)


# ---------------------------------------------------------------------------- input errors
def test_bad_input_is_reported_before_compiling():
    """Static misuse raises ValueError/TypeError naming the argument (and, for a short
    series, how many samples are needed)."""
    x = henon_x(500)
    with pytest.raises(ValueError, match="needs at least|need at least"):
        fit_rbf(x, 4, 7, options=FitOptions(n_centres=50, n_train=400))
    with pytest.raises(ValueError, match="dim"):
        fit_rbf(x, 0, 1)
    with pytest.raises(ValueError, match="constant"):
        fit_rbf(np.ones(2000), 2, 1, options=FitOptions(n_centres=10, n_train=100))
    bad = x.copy()
    bad[5] = np.nan
    with pytest.raises(ValueError, match="finite"):
        fit_rbf(bad, 2, 1, options=FitOptions(n_centres=10, n_train=100))
    with pytest.raises(ValueError, match="smoothing"):
        FitOptions(smoothing=-1.0)
    with pytest.raises(ValueError, match="n_centres"):
        FitOptions(n_centres=300, n_train=100)
    with pytest.raises(TypeError, match="centre_rule"):
        FitOptions(centre_rule="kmeans")
    with pytest.raises(ValueError, match="learning_rate"):
        RefineOptions(learning_rate=0.0)
    net = RBFNetwork(np.zeros((3, 2)), 0.0, np.zeros(3), np.zeros(2), 0.0, 0.0, 1.0, dim=2, lag=1)
    with pytest.raises(ValueError, match="state0"):
        free_run(net, np.zeros(3), 10)
    with pytest.raises(ValueError, match="centres must have shape"):
        RBFNetwork(np.zeros((3, 2)), 0.0, np.zeros(3), np.zeros(3), 0.0, 0.0, 1.0, dim=3, lag=1)


# ---------------------------------------------------------------------------- files
def test_save_load_roundtrip_and_damaged_files(henon, tmp_path):
    """save_network writes the leaves (equinox serialisation) and a JSON of the settings
    through floodjax.io; load_network rebuilds an identical network. A truncated leaves
    file, a damaged JSON and a foreign JSON each raise FileFormatError naming the file."""
    _, fit = henon
    p = tmp_path / "net.eqx"
    save_network(p, fit.network, info=fit.to_dict())
    meta = json.loads(settings_path(p).read_text())
    assert meta["format"] == "floodjax.rbf_network" and meta["settings"]["n_centres"] == 100
    net = load_network(p)
    u = np.array([0.3, -0.2])
    assert float(net(u)) == float(fit.network(u)) and net.settings() == fit.network.settings()
    good = p.read_bytes()
    p.write_bytes(good[:-7])
    with pytest.raises(FileFormatError, match="net.eqx"):
        load_network(p)
    p.write_bytes(good)
    settings_path(p).write_text("{ not json")
    with pytest.raises(FileFormatError, match="net.eqx.json"):
        load_network(p)
    settings_path(p).write_text(json.dumps({"format": "something.else", "version": 1}))
    with pytest.raises(FileFormatError, match="is not a 'floodjax.rbf_network' file"):
        load_network(p)
    with pytest.raises(FileNotFoundError):
        load_network(tmp_path / "missing.eqx")


def test_read_series_through_the_table_reader(tmp_path):
    """read_series: a CSV with a time column gives the values and Δt; a headerless
    single column has no Δt unless given; a non-uniform time column and a non-number
    are reported with the file line."""
    t = np.arange(50) * 0.05
    v = np.sin(t)
    f = tmp_path / "rec.csv"
    f.write_text("time,phi_deg\n" + "\n".join(f"{a:.4f},{b:.6f}" for a, b in zip(t, v)))
    s = read_series(f)
    assert s.sampling_interval == pytest.approx(0.05) and s.units == "deg" and np.allclose(s.values, v, atol=1e-6)
    g = tmp_path / "one.txt"
    g.write_text("\n".join(f"{b:.6f}" for b in v))
    assert read_series(g).sampling_interval is None
    assert read_series(g, sampling_interval=0.1).sampling_interval == 0.1
    t2 = t.copy()
    t2[20:] += 0.02
    h = tmp_path / "jitter.csv"
    h.write_text("time,phi_deg\n" + "\n".join(f"{a:.4f},{b:.6f}" for a, b in zip(t2, v)))
    with pytest.raises(ValueError, match="not uniform.*file line 22"):
        read_series(h)
    k = tmp_path / "bad.csv"
    k.write_text("time,phi_deg\n0,1\n0.05,abc\n")
    with pytest.raises(ValueError, match="file line 3"):
        read_series(k)
