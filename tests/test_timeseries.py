"""Nonlinear time-series analysis (floodjax.timeseries, paper §2): records and their
errors, embedding advice, exact pair counts, dimensions of sets of known dimension and of
the Hénon and Lorenz attractors, Lyapunov spectra from data against published values and
against floodjax's tangent-flow spectrum of the flooded ship."""

import numpy as np
import pytest
import scipy.integrate as si

import floodjax as fj
from floodjax.status import Status
from floodjax.timeseries import (
    CountMethod,
    Norm,
    NeighbourBackend,
    cao_embedding,
    correlation_sum,
    data_lyapunov_spectrum,
    distance_histogram,
    divergence_exponent,
    false_nearest_neighbours,
    judd_dimension,
    nearest_neighbours,
    read_series,
    series,
    suggest_lag,
    synthetic_tank_record,
    takens_theiler,
    write_series_csv,
)

_CACHE = {}


def henon_x(n, seed_skip=1000):
    """x-series of the Hénon map (a = 1.4, b = 0.3) after a transient."""
    key = ("henon", n)
    if key not in _CACHE:
        x = np.empty(n + seed_skip)
        u, v = 0.1, 0.1
        for i in range(x.size):
            u, v = 1.0 - 1.4 * u * u + v, 0.3 * u
            x[i] = u
        _CACHE[key] = x[seed_skip:]
    return _CACHE[key]


def lorenz_x(n):
    """x-series of the Lorenz system (σ = 10, ρ = 28, β = 8/3) at Δt = 0.01 after a
    transient of 50 time units (DOP853, rtol = atol = 1e-10)."""
    key = ("lorenz", n)
    if key not in _CACHE:
        f = lambda t, u: [10 * (u[1] - u[0]), u[0] * (28 - u[2]) - u[1], u[0] * u[1] - 8 / 3 * u[2]]  # noqa: E731
        t = 50 + 0.01 * np.arange(n)
        sol = si.solve_ivp(f, (0, t[-1]), [1.0, 1.0, 1.0], t_eval=t, rtol=1e-10, atol=1e-10, method="DOP853")
        _CACHE[key] = sol.y[0]
    return _CACHE[key]


# ---------------------------------------------------------------------------- records
def test_series_errors_name_the_argument(tmp_path):
    """NaN, constant series, non-uniform times, missing dt and a too-short series raise
    ValueError naming the problem (and, for files, the data row)."""
    with pytest.raises(ValueError, match="finite"):
        series([0.0, np.nan, 1.0], dt=0.05)
    with pytest.raises(ValueError, match="constant"):
        series(np.ones(100), dt=0.05)
    with pytest.raises(ValueError, match="uniformly sampled"):
        series(np.arange(5.0), t=[0, 1, 2, 3.5, 4])
    with pytest.raises(ValueError, match="exactly one of dt"):
        series(np.arange(5.0))
    p = tmp_path / "r.csv"
    p.write_text("time,phi_deg\n0,1\n0.05,2\n0.1,nan\n0.15,3\n")
    with pytest.raises(ValueError, match=r"data row 3 \(file line 4\)"):
        read_series(p)
    q = tmp_path / "v.txt"
    q.write_text("\n".join(str(v) for v in np.sin(np.arange(50))))
    with pytest.raises(ValueError, match="dt"):
        read_series(q)
    s = read_series(q, dt=0.05)
    assert s.n == 50 and s.dt == 0.05
    with pytest.raises(ValueError, match="needs at least 81 samples"):
        data_lyapunov_spectrum(s, dim=4, lag=7, neighbours=35, theiler=10)


def test_csv_round_trip_keeps_the_synthetic_label(tmp_path):
    """A written series is read back by the one reader with the same samples (to the 10
    significant digits written), times and units; the synthetic label is in the file."""
    s = series(np.sin(0.3 * np.arange(200)), dt=0.05, units="deg", name="x")
    s = type(s)(values=s.values, dt=s.dt, units="deg", name="x", synthetic=True, provenance={"model": "test"})
    p = write_series_csv(s, tmp_path / "out.csv")
    assert "SYNTHETIC" in p.read_text().splitlines()[0]
    r = read_series(p)
    np.testing.assert_allclose(r.values, s.values, rtol=1e-9, atol=1e-12)
    assert abs(r.dt - 0.05) < 1e-9 and r.units == "deg"


# ---------------------------------------------------------------------------- advice
def test_lag_and_dimension_advice_on_henon_and_a_sine():
    """The ACF of a sine with period 40 samples first crosses zero at 10 and 1/e at
    ≈ 40·acos(1/e)/2π = 7.6 samples (±1 sample for the biased estimator); Hénon needs
    2 dimensions: false neighbours ≈ 0 from n = 2 (Kennel et al.) and Cao's E1
    saturates from d = 2 (suggested 2 or 3)."""
    adv = suggest_lag(np.sin(2 * np.pi * np.arange(4000) / 40), max_lag=60)
    assert adv.acf_zero in (10, 11) and adv.acf_1e in (7, 8, 9)
    x = henon_x(3000)
    fnn = false_nearest_neighbours(x, [1, 2, 3], 1)
    assert fnn.fraction[0] > 0.3 and fnn.fraction[1] < 0.01 and fnn.suggested() == 2
    cao = cao_embedding(x, [1, 2, 3, 4], 1)
    assert cao.E1[0] < 0.2 and abs(cao.E1[1] - 1) < 0.1 and cao.suggested() in (2, 3)


# ---------------------------------------------------------------------------- neighbours
def test_knn_outside_the_window_matches_brute_force():
    """k nearest neighbours outside the Theiler window (kd-tree, adaptive over-query; and
    the JAX brute force) equal a direct sort of all distances."""
    rng = np.random.default_rng(1)
    Y = np.cumsum(rng.normal(size=(600, 3)), axis=0) * 0.1 + rng.normal(size=(600, 3))
    w, k = 7, 5
    D = np.linalg.norm(Y[:, None] - Y[None], axis=-1)
    D[np.abs(np.arange(600)[:, None] - np.arange(600)[None]) <= w] = np.inf
    ref = np.sort(D, axis=1)[:, :k]
    for backend in (NeighbourBackend.KDTREE, NeighbourBackend.JAX):
        j, d = nearest_neighbours(Y, k, theiler=w, backend=backend, block=128)
        np.testing.assert_allclose(d, ref, rtol=1e-10)
        assert np.all(np.abs(j - np.arange(600)[:, None]) > w)


@pytest.mark.parametrize("norm", [Norm.EUCLIDEAN, Norm.MAX])
def test_pair_counts_are_exact_by_three_methods(norm):
    """The diagonal histogram, the JAX brute force and kd-tree count_neighbors with the
    Theiler pairs subtracted give the same cumulative pair counts at every bin edge (ties
    at an edge are measure-zero: a difference of at most 2 pairs is allowed for the
    kd-tree, whose distance arithmetic differs), and a direct count of the pairs
    |i − j| > w below a few radii agrees exactly."""
    x = henon_x(700)
    H = distance_histogram(x, [1, 2, 3], 1, 4, norm=norm, trim=False)
    Hj = distance_histogram(x, [1, 2, 3], 1, 4, norm=norm, method=CountMethod.JAX, trim=False)
    Hk = distance_histogram(x, [1, 2, 3], 1, 4, norm=norm, method=CountMethod.KDTREE, trim=False)
    assert np.max(np.abs(Hj.cumulative() - H.cumulative())) <= 2
    assert np.max(np.abs(Hk.cumulative() - H.cumulative())) <= 2
    m = x.size - 2
    Y = np.stack([x[l:l + m] for l in range(3)], axis=1)
    iu = np.triu_indices(m, 5)
    diff = Y[iu[0]] - Y[iu[1]]
    dist = np.linalg.norm(diff, axis=1) if norm is Norm.EUCLIDEAN else np.max(np.abs(diff), axis=1)
    assert dist.size == H.n_pairs
    cum = H.cumulative()[2]
    for b in np.searchsorted(H.edges, np.quantile(dist, [1e-4, 1e-2, 0.3])):
        assert abs(int(np.sum(dist < H.edges[b])) - int(cum[b])) <= 1


# ---------------------------------------------------------------------------- dimensions
def _mean_in(res, dim, lo, hi):
    r, d, _ = res.curve(dim)
    sel = (r >= lo) & (r <= hi)
    assert sel.sum() >= 5
    return float(np.mean(d[sel]))


def test_circle_and_torus_have_dimensions_one_and_two():
    """A circle cos(2πωi) and a 2-torus cos(2πω1 i) + cos(2πω2 i) with incommensurate ω
    (quasi-periodic sampling): Judd's d(r0) and the Takens–Theiler D(r) are 1 within 0.1
    and 2 within 0.15 at scales from many mean spacings to a fifth of the diameter (the
    6000 torus points are ~0.1 apart; edge effects
    of the manifold factor, which Judd's polynomial absorbs, and the lattice-like spacing of
    a rotation at the smallest scales bound the tolerance)."""
    g = (np.sqrt(5) - 1) / 2
    x = np.cos(2 * np.pi * g * np.arange(4000))
    cs = correlation_sum(x, dims=[2, 3], lag=1, theiler=0, n_segments=0)
    assert abs(_mean_in(judd_dimension(cs), 2, 0.1, 0.4) - 1) < 0.1
    assert abs(takens_theiler(cs).at(3, 0.3)[0] - 1) < 0.1
    i = np.arange(6000)
    y = np.cos(2 * np.pi * g * i) + np.cos(2 * np.pi * np.sqrt(2) / 10 * i)
    cs2 = correlation_sum(y, dims=[4], lag=3, theiler=0, n_segments=0)
    assert abs(_mean_in(judd_dimension(cs2), 4, 0.8, 2.0) - 2) < 0.15


def test_henon_correlation_dimension():
    """Hénon x-series, n = 2, 3: D2 = 1.22 (Grassberger & Procaccia 1983: 1.21 ± 0.01).
    Judd's d(r0) averaged over r0 in [0.003, 0.3] (the lacunarity of the Hénon attractor
    makes d(r0) oscillate by ±0.07 around its mean over these scales) is within 0.05;
    the segment standard errors are finite and smaller than 0.1 there; the estimates are
    invariant under rescaling the series (the grid is relative to the series' range)."""
    x = henon_x(8000)
    cs = correlation_sum(x, dims=[2, 3], lag=1, theiler=2, n_segments=8)
    J = judd_dimension(cs)
    for n in (2, 3):
        assert abs(_mean_in(J, n, 0.003, 0.3) - 1.22) < 0.05
    r, d, se = J.curve(2)
    sel = (r > 0.01) & (r < 0.3)
    assert np.all(np.isfinite(se[sel])) and np.all(se[sel] < 0.1)
    cs2 = correlation_sum(7.5 * x + 3.0, dims=[2, 3], lag=1, theiler=2, n_segments=0)
    np.testing.assert_array_equal(cs2.counts, cs.counts)
    np.testing.assert_allclose(cs2.radii, 7.5 * cs.radii, rtol=1e-14)


@pytest.mark.slow
def test_lorenz_correlation_dimension():
    """Lorenz x-series at Δt = 0.01, n = 3, τ = 10: D2 ≈ 2.05 (Grassberger & Procaccia
    1983: 2.05 ± 0.01). The Takens–Theiler and Judd estimates at r in [0.5, 3] (the
    attractor's x range is ≈ 40) are within 0.15 (10⁴ points cover the attractor thinly
    at the smallest of these scales)."""
    x = lorenz_x(10000)
    cs = correlation_sum(x, dims=[3], lag=10, theiler=30, n_segments=0)
    assert abs(_mean_in(judd_dimension(cs), 3, 0.5, 3.0) - 2.05) < 0.15


# ---------------------------------------------------------------------------- Lyapunov
def test_henon_spectrum_from_data():
    """Hénon x-series, n = 2, τ = 1, k = 10: λ1 = 0.419 per iteration within 5 % and
    λ2 = −1.623 within 10 % (Sprott 2003, appendix A: 0.4189, −1.6229); the Rosenstein
    divergence slope agrees with λ1 within 10 %; the Kaplan–Yorke dimension is within
    0.05 of 1.258 (Sprott)."""
    x = henon_x(5000)
    sp = data_lyapunov_spectrum(x, dim=2, lag=1, neighbours=10, theiler=0)
    assert sp.status is Status.SUCCESS
    assert abs(sp.exponents[0] - 0.419) < 0.05 * 0.419
    assert abs(sp.exponents[1] + 1.623) < 0.10 * 1.623
    assert abs(sp.kaplan_yorke - 1.258) < 0.05
    dv = divergence_exponent(x, dim=2, lag=1, max_steps=12, theiler=0)
    assert abs(dv.exponent - 0.419) < 0.1 * 0.419


def test_spectrum_is_invariant_under_rescaling_and_shift():
    """The local maps are linear in the displacements, so a record a·x + b has the same
    exponents (to round-off) as x."""
    x = henon_x(3000)
    a = data_lyapunov_spectrum(x, dim=2, lag=1, neighbours=8, theiler=0).exponents
    b = data_lyapunov_spectrum(-3.0 * x + 11.0, dim=2, lag=1, neighbours=8, theiler=0).exponents
    np.testing.assert_allclose(a, b, rtol=1e-8, atol=1e-10)


def test_lorenz_largest_exponent_at_lag_greater_than_one():
    """Lorenz x-series at Δt = 0.01 embedded with n = 3, τ = 8 (lag > 1: the full local
    Jacobian is needed), k = 15, evolution step 4 samples: λ1 = 0.906 s⁻¹ within 10 %
    (Sprott 2003: 0.9056); the sum is negative (dissipative)."""
    x = lorenz_x(20000)
    sp = data_lyapunov_spectrum(x, dim=3, lag=8, neighbours=15, evolution_step=4, dt=0.01)
    assert abs(sp.exponents_per_second[0] - 0.906) < 0.1 * 0.906
    assert sp.exponents_per_second.sum() < 0


@pytest.mark.slow
def test_flooded_ship_record_against_its_tangent_flow_spectrum():
    """A record simulated from the flooded-ship model at its chaotic point (Ω = 3.5,
    A0 = 1.0, A1 = 0.7), n = 4, τ = 9 (first AMI minimum), k = 20, evolution step 4
    samples, 2000 s: the data spectrum approximates {λ1, 0, λ2, λ3} of the tangent flow
    (floodjax.lyapunov_spectrum): λ1 within 15 %, the zero exponent of the forcing phase
    within 0.1·λ1."""
    rec = synthetic_tank_record(n_samples=40000)
    assert rec.synthetic and "synthetic" in rec.label
    ref = fj.lyapunov_spectrum(fj.FloodedShip(), fj.default_params(preset="provisional", Omega=3.5, A0=1.0, A1=0.7),
                               options=fj.LyapunovOptions(n_transient=100, n_average=400))
    lam1 = float(ref.exponents[0])
    sp = data_lyapunov_spectrum(rec, dim=4, lag=9, neighbours=20, evolution_step=4)
    ex = sp.exponents_per_second
    assert abs(ex[0] - lam1) < 0.15 * lam1
    assert abs(ex[1]) < 0.1 * lam1


def test_spectrum_equals_an_independent_loop_at_lag_greater_than_one():
    """At τ = 3 (≠ evolution step 1) floodjax's spectrum equals a plain loop over reference
    points (brute-force distances, np.linalg.lstsq for the full 3×3 map, np.linalg.qr
    with signs fixed) to 1e-8: the batched fits and the shared QR accumulator compute
    exactly the published method."""
    x = lorenz_x(3000)[::2]
    n, lag, k, w = 3, 3, 12, 10
    sp = data_lyapunov_spectrum(x, dim=n, lag=lag, neighbours=k, theiler=w)
    Y = np.stack([x[l * lag:x.size - (n - 1 - l) * lag] for l in range(n)], axis=1)
    M = Y.shape[0] - 1
    Q, acc = np.eye(n), np.zeros(n)
    for i in range(M):
        d = np.linalg.norm(Y[:M] - Y[i], axis=1)
        d[max(0, i - w):i + w + 1] = np.inf
        nb = np.argsort(d, kind="stable")[:k]
        JT = np.linalg.lstsq(Y[nb] - Y[i], Y[nb + 1] - Y[i + 1], rcond=None)[0]
        Q, R = np.linalg.qr(JT.T @ Q)
        sg = np.sign(np.diag(R))
        Q, acc = Q * sg, acc + np.log(np.abs(np.diag(R)))
    np.testing.assert_allclose(sp.exponents, np.sort(acc / M)[::-1], rtol=1e-8, atol=1e-10)


# ---------------------------------------------------------------------------- second pass
def test_block_counts_are_exact_and_sum_to_the_pair_counts():
    """The per-block-pair histograms counted in the same pass (blocks of consecutive delay
    vectors) equal a direct count of the pairs |i − j| > w between blocks g ≤ h at every
    tested edge (exact: the same float64 distances), add up to the full histogram, and the
    full histogram is unchanged by counting blocks."""
    from floodjax.timeseries.neighbours import _block_index

    rng = np.random.default_rng(3)
    x = np.cumsum(rng.normal(size=520))
    w, lag, G = 6, 2, 4
    H0 = distance_histogram(x, [1, 2, 3], lag, w, trim=False)
    H = distance_histogram(x, [1, 2, 3], lag, w, trim=False, blocks=G)
    np.testing.assert_array_equal(H.counts, H0.counts)
    np.testing.assert_array_equal(H.block_counts.sum(axis=(0, 1)), H.counts)
    m = x.size - 2 * lag
    Y = np.stack([x[l * lag:l * lag + m] for l in range(3)], axis=1)
    iu = np.triu_indices(m, w + 1)
    bi = _block_index(m, G)
    cum = H.block_cumulative()
    for n in (1, 3):
        diff = Y[iu[0], :n] - Y[iu[1], :n]
        dist = np.sqrt(np.sum(diff * diff, axis=1))
        for g in range(G):
            for h in range(g, G):
                sel = (bi[iu[0]] == g) & (bi[iu[1]] == h)
                assert int(H.block_n_pairs[g, h]) == int(sel.sum())
                for b in np.searchsorted(H.edges, np.quantile(dist, [0.01, 0.3, 0.9])):
                    assert int(np.sum(dist[sel] < H.edges[b])) == int(cum[g, h, n - 1, b])
    with pytest.raises(ValueError, match="blocks"):
        distance_histogram(x, [1], 1, 0, blocks=1)
    with pytest.raises(ValueError, match="blocks"):
        distance_histogram(x, [1], 1, 0, blocks=3, method=CountMethod.KDTREE)


def test_judd_is_exact_for_a_uniform_cube_with_q_of_order_t():
    """Delay vectors of i.i.d. uniform samples with a Theiler window ≥ n − 1 are pairs of
    independent uniform points of the unit n-cube: in the max norm P(ε) = (2ε − ε²)^n =
    ε^n · (a polynomial of degree n), exactly Judd's model with t = n. Judd's d(r0) with
    order t = n is then n within 4 block-jackknife standard errors (and 0.05) at r0 = 0.1,
    0.2 (n = 1, 2) and 0.4 (n = 2) of the range, while the pure power law (t = 0, the binned
    Takens–Theiler estimator) is biased low by the edge effects: at r0 = 0.4 the local
    slope of (2ε − ε²)² is 2(2 − 2ε)/(2 − ε) = 1.5, and its estimate stays below 1.8. The
    likelihood has no second maximum there (nothing marked ambiguous)."""
    rng = np.random.default_rng(2024)
    x = rng.random(2500)
    for n in (1, 2):
        cs = correlation_sum(x, dims=[n], lag=1, theiler=n, n_segments=8, norm=Norm.MAX)
        J = judd_dimension(cs, order=n)
        se = J.standard_error()[0]
        for r0 in ((0.1, 0.2) if n == 1 else (0.1, 0.2, 0.4)):
            b = int(np.argmin(np.abs(J.radii - r0 * np.ptp(x))))
            assert abs(J.dimension[0, b] - n) < min(0.05, 4 * se[b]) + 1e-3, (n, r0, J.dimension[0, b], se[b])
        assert not np.any(J.ambiguous)
    J0 = judd_dimension(cs, order=0, jackknife=False, scan=False)
    b = int(np.argmin(np.abs(J0.radii - 0.4 * np.ptp(x))))
    assert 1.5 < J0.dimension[0, b] < 1.8


def test_judd_on_the_middle_thirds_cantor_set():
    """i.i.d. points of the middle-thirds Cantor measure (30 ternary digits 0 or 2): its
    correlation dimension is log 2 / log 3 = 0.6309. d(r0) oscillates log-periodically
    (lacunarity: a factor 3 in r0 per period, which no polynomial q absorbs), so the mean
    over six whole periods r0 ∈ [3⁻⁸, 3⁻²] is compared: within 0.01 (pure power law,
    t = 0; the pairs are exactly self-similar, the error is statistical, ≈ 0.003)."""
    rng = np.random.default_rng(7)
    bits = rng.integers(0, 2, size=(3000, 30))
    c = (2 * bits * (3.0 ** -np.arange(1, 31))).sum(axis=1)
    cs = correlation_sum(c, dims=[1], lag=1, theiler=0, n_segments=0)
    J = judd_dimension(cs, order=0, scan=False)
    r, d, _ = J.curve(1)
    sel = (r >= 3.0 ** -8) & (r <= 3.0 ** -2)
    assert sel.sum() > 100
    assert abs(float(np.mean(d[sel])) - np.log(2) / np.log(3)) < 0.01


def test_judd_summary_selections_and_uncertainties():
    """The plateau summary of the uniform square (t = 2) is 2 within 0.05 with a finite
    jackknife error; `quantile=0.25` reproduces the first pass's summary (the median over
    the smallest quarter of the cut-offs) and `r0_range` uses exactly the cut-offs in the
    range; the confidence interval is d ± t₀.₉₇₅(G−1)·se; the Wald interval (independent
    distances) is narrower than the jackknife one at the same cut-offs."""
    from scipy.stats import t as student

    rng = np.random.default_rng(5)
    x = rng.random(2500)
    cs = correlation_sum(x, dims=[2], lag=1, theiler=2, n_segments=8, norm=Norm.MAX)
    J = judd_dimension(cs, order=2, scan=False)
    p = J.summary()[2]
    assert p.selection == "flat" and abs(p.dimension - 2) < 0.05 and np.isfinite(p.se) and p.n_cutoffs >= 16
    r, d, _ = J.curve(2)
    q = J.summary(quantile=0.25)[2]
    k = max(1, int(np.ceil(0.25 * r.size)))
    assert q.dimension == pytest.approx(float(np.median(d[:k])))
    assert J.plateau(quantile=0.25)[2] == (q.dimension, q.low, q.high)
    rr = J.summary(r0_range=(0.1, 0.2))[2]
    assert rr.n_cutoffs == int(np.sum((r >= 0.1) & (r <= 0.2)))
    _, hi = J.confidence_interval(0.95)
    se = J.standard_error()
    ok = np.isfinite(se)
    np.testing.assert_allclose((hi - J.dimension)[ok], student.ppf(0.975, 7) * se[ok])
    wald = (J.ci_high - J.ci_low) / 3.92
    both = ok & np.isfinite(wald) & (J.radii[None, :] > 0.05)
    assert np.median(wald[both] / se[both]) < 1.0


@pytest.mark.slow
def test_jackknife_error_is_calibrated_on_independent_replicates():
    """Twelve independent Hénon records (random initial points, 2000 iterations): the
    spread of Judd's d at r0 = 0.1 across them is the true sampling error. The block
    jackknife (all pairs, 8 blocks) estimates it within a factor [0.7, 2.5] (the delete-a-
    block jackknife of a U-statistic errs on the large side), whereas the Wald interval of
    the likelihood, which treats the N²/2 distances as independent, is too small by more
    than a factor 1.5."""
    rng = np.random.default_rng(11)
    ds, sej, wald = [], [], []
    for _ in range(12):
        u, v = 0.1 + 0.2 * rng.random(2)
        x = np.empty(3000)
        for i in range(x.size):
            u, v = 1.0 - 1.4 * u * u + v, 0.3 * u
            x[i] = u
        x = x[1000:]
        cs = correlation_sum(x, dims=[2], lag=1, theiler=2, n_segments=8)
        J = judd_dimension(cs, scan=False)
        b = int(np.argmin(np.abs(J.radii - 0.1)))
        ds.append(J.dimension[0, b])
        sej.append(J.se_jackknife[0, b])
        wald.append((J.ci_high[0, b] - J.ci_low[0, b]) / 3.92)
    sd = float(np.std(ds, ddof=1))
    assert 0.7 * sd < float(np.mean(sej)) < 2.5 * sd
    assert float(np.mean(wald)) < sd / 1.5


def test_ami_minimum_guard_on_near_periodic_signals():
    """For a sine of period 36 samples with 1 % noise the equally-populated AMI is almost
    flat (it falls by a few % of I(1)): its first local minimum is a wiggle, so no AMI
    minimum is reported (with a note) and the suggestion falls back to the ACF zero, a
    quarter period (9 or 10 samples). For a sine of period 200 with 2 % noise the first
    *significant* minimum is at a quarter period (50 ± 5) although the curve has earlier
    wiggles. The Hénon x-series has no significant AMI minimum (lag 1 suggested)."""
    rng = np.random.default_rng(0)
    t = np.arange(20000)
    adv = suggest_lag(np.sin(2 * np.pi * t / 36) + 0.01 * rng.normal(size=t.size))
    assert adv.ami_minimum is None and "near-periodic" in adv.ami_note and adv.suggested in (9, 10)
    adv = suggest_lag(np.sin(2 * np.pi * t / 200) + 0.02 * rng.normal(size=t.size))
    assert adv.ami_minimum is not None and abs(adv.ami_minimum - 50) <= 5
    assert adv.ami_first_local_minimum < adv.ami_minimum
    assert suggest_lag(henon_x(5000)).suggested == 1


def test_divergence_curve_says_when_it_has_not_saturated():
    """The Rosenstein curve of the Hénon map saturates within 40 iterations (λ1 within
    10 % of 0.419 from the default range); the Lorenz x-series followed for only 100
    steps of 0.01 has not saturated, and the result says so (`saturated` False, a note)."""
    dv = divergence_exponent(henon_x(5000), dim=2, lag=1, max_steps=40, theiler=0)
    assert dv.saturated and dv.note == "" and abs(dv.exponent - 0.419) < 0.1 * 0.419
    dl = divergence_exponent(lorenz_x(6000), dim=3, lag=8, max_steps=100, dt=0.01)
    assert not dl.saturated and "max_steps" in dl.note


def test_data_spectrum_of_a_record_with_a_flat_stretch_fails_with_a_status():
    """A record whose neighbours cannot span the embedding (here a long constant stretch,
    as before the release of a decay test, followed by a quantised sine) gives singular
    local fits: the spectrum ends NONFINITE with the count of those fits, not a LinAlgError
    (found on the KVLCC2 decay record, which `floodjax analyze` used to stop on with
    "Singular matrix")."""
    from floodjax.status import Status
    from floodjax.timeseries import data_lyapunov_spectrum

    t = np.arange(3000) * 0.05
    x = np.concatenate([np.zeros(1500), np.round(np.sin(1.3 * t[:1500]), 2)])
    sp = data_lyapunov_spectrum(x, dim=4, lag=7, neighbours=35, dt=0.05)
    assert sp.status == Status.NONFINITE
    assert sp.n_ill_conditioned > 0 and np.all(np.isnan(sp.exponents))
