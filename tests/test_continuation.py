"""The continuation engine on maps with exact answers (Hénon, logistic, delayed logistic,
normal-form maps), and its failure paths.

Every map here is cheap, so the compiled programs cost about a second each; they are
shared through module-level objects (one ``MapSystem`` per map). Tolerances: Newton on the
extended systems stops at residual 1e-11 and a last parameter update below 1e-10, so the
located values are asserted to 1e-8 (the issue's requirement), 100x looser.
"""

import json
import math

import jax.numpy as jnp
import numpy as np
import pytest

import floodjax as fj
from floodjax.continuation import (
    BifurcationCurve,
    BifurcationKind,
    Branch,
    ContinuationOptions,
    Criticality,
    continue_branch,
    continue_curve,
    criticality_along,
    load_result,
    map_system,
    switch_branch_point,
    switch_period_doubling,
)
from floodjax.status import Status

B = BifurcationKind
HENON = map_system(fj.Henon())
LOGISTIC = map_system(fj.Logistic())


def _henon_start(b):
    x = 1.0 / (1.0 - b)  # the fixed point at a = 0
    return np.array([x, b * x])


@pytest.fixture(scope="module")
def henon_branch():
    p = fj.Henon().default_params().replace(a=0.0, b=0.3)
    return continue_branch(
        HENON, p, _henon_start(0.3), "a", bounds={"a": (-0.5, 1.0)}, second_parameter="b",
        options=ContinuationOptions(max_points=300),
    )


def test_henon_fold_and_period_doubling_located_to_1e8(henon_branch):
    """Hénon x' = 1 − a x² + y, y' = b x: the fixed points fold at a = −(1−b)²/4 and
    period-double at a = 3(1−b)²/4 (closed forms). Located by Newton on the extended
    systems: |a − exact| < 1e-8 and the last update |Δa| < 1e-8."""
    b = 0.3
    (G,) = henon_branch.special(B.FOLD)
    (I,) = henon_branch.special(B.PERIOD_DOUBLING)
    assert G.located and I.located
    assert abs(G.parameters["a"] - (-((1 - b) ** 2) / 4)) < 1e-8
    assert abs(I.parameters["a"] - 3 * (1 - b) ** 2 / 4) < 1e-8
    assert G.delta_p < 1e-8 and I.delta_p < 1e-8
    # the critical multipliers are +1 and -1
    assert np.min(np.abs(G.multipliers - 1.0)) < 1e-8
    assert np.min(np.abs(I.multipliers + 1.0)) < 1e-8
    assert G.angle_deg == 0.0 and I.angle_deg == 180.0


def test_henon_branch_residual_and_types(henon_branch):
    """Every continuation point solves T(u) = u to below 1e-10 (the corrector stops at
    1e-11), the branch passes through the fold, and Kawakami's types change as they must:
    ₀D → ₁D across the fold (upper branch a saddle), ₀D → ₁I across the period doubling."""
    br = henon_branch
    assert br.residuals.max() < 1e-10
    assert br.status == Status.SUCCESS
    assert set(br.end_status) <= {Status.REACHED_BOUND, Status.MAX_POINTS_REACHED}
    x, y = br.states[:, 0], br.states[:, 1]
    a = br.values
    np.testing.assert_allclose(1 - a * x**2 + y, x, atol=1e-10)
    np.testing.assert_allclose(0.3 * x, y, atol=1e-10)
    (G,) = br.special(B.FOLD)
    (I,) = br.special(B.PERIOD_DOUBLING)
    types = br.types()
    assert types[G.index - 2] != types[G.index + 3]
    assert {types[G.index - 2], types[G.index + 3]} == {"0D^1", "1D^1"}
    assert types[I.index - 2] == "0D^1" and types[I.index + 3] == "1I^1"
    # stability flag and the count agree
    assert np.all(br.stable == (br.n_unstable == 0) | ~np.all(np.abs(np.abs(br.multipliers) - 1) > 1e-7, axis=1))


def test_henon_period_doubling_is_supercritical(henon_branch):
    """The Hénon fixed point's flip at b = 0.3 is supercritical (the stable 2-cycle is
    born as it loses stability): the flip coefficient c from autodiff third derivatives is
    positive."""
    (I,) = henon_branch.special(B.PERIOD_DOUBLING)
    assert I.criticality == Criticality.SUPERCRITICAL and I.normal_form > 0


@pytest.fixture(scope="module")
def henon_curves(henon_branch):
    bounds = {"a": (-3.0, 4.0), "b": (-1.2, 0.8)}
    G = henon_branch.special(B.FOLD)[0]
    I = henon_branch.special(B.PERIOD_DOUBLING)[0]
    return continue_curve(henon_branch, G, "b", bounds=bounds), continue_curve(henon_branch, I, "b", bounds=bounds)


def test_henon_fold_and_pd_curves_over_b(henon_curves):
    """The two-parameter curves follow the closed forms a = −(1−b)²/4 and a = 3(1−b)²/4
    at every point to 1e-9 (the extended system is solved to 1e-11), and reach the b
    bounds."""
    G, I = henon_curves
    for curve, exact in ((G, lambda b: -((1 - b) ** 2) / 4), (I, lambda b: 3 * (1 - b) ** 2 / 4)):
        a, b = curve.values[:, 0], curve.values[:, 1]
        assert np.max(np.abs(a - exact(b))) < 1e-9
        assert curve.residuals.max() < 1e-10
        assert b.min() <= -1.2 + 1e-9
    assert G.kind == B.FOLD and I.kind == B.PERIOD_DOUBLING


def test_henon_strong_resonances_at_b_minus_one(henon_curves):
    """At b = −1 the Hénon map preserves area (det = −b = 1): the fold curve meets a
    double multiplier +1 (1:1 resonance) at (a, b) = (−1, −1) and the period-doubling
    curve a double −1 (1:2 resonance) at (3, −1). Both located to 1e-8."""
    G, I = henon_curves
    (r1,) = G.special(B.RESONANCE_1_1)
    (r2,) = I.special(B.RESONANCE_1_2)
    assert r1.located and r2.located
    assert abs(r1.parameters["a"] + 1) < 1e-8 and abs(r1.parameters["b"] + 1) < 1e-8
    assert abs(r2.parameters["a"] - 3) < 1e-8 and abs(r2.parameters["b"] + 1) < 1e-8
    np.testing.assert_allclose(np.sort(r1.multipliers.real), [1, 1], atol=1e-4)
    np.testing.assert_allclose(np.sort(r2.multipliers.real), [-1, -1], atol=1e-4)


def _logistic_pd_reference(period):
    """Independent reference: r where the period-N cycle of the logistic map has
    multiplier −1, by scipy's brentq on a NumPy implementation (the cycle by scalar
    Newton on f^N(x) = x from a point of the stable cycle below the bifurcation)."""
    from scipy.optimize import brentq

    lo = {1: 2.9, 2: 3.44, 4: 3.543}[period]
    hi = {1: 3.1, 2: 3.46, 4: 3.5445}[period]
    x0 = 0.5
    for _ in range(100000):
        x0 = lo * x0 * (1 - x0)

    def cycle(r):
        x = x0
        for _ in range(50):
            y, d = x, 1.0
            for _ in range(period):
                d *= r * (1 - 2 * y)
                y = r * y * (1 - y)
            x = x - (y - x) / (d - 1.0)
        m, y = 1.0, x
        for _ in range(period):
            m *= r * (1 - 2 * y)
            y = r * y * (1 - y)
        return m + 1.0

    return brentq(cycle, lo, hi, xtol=1e-15, rtol=1e-15)


def test_logistic_cascade_1_2_4_8():
    """The logistic map's period-doubling cascade, followed by branch switching onto the
    period-2N branches: r = 3, 1 + √6 (exact), and r₃ (period 4 → 8) against an
    independent scipy/NumPy reference; every switch lands on the doubled period."""
    p = fj.Logistic().default_params().replace(r=2.5)
    br = continue_branch(LOGISTIC, p, np.array([1 - 1 / 2.5]), "r", bounds={"r": (2.5, 3.55)})
    pd1 = br.special(B.PERIOD_DOUBLING)[0]
    assert abs(pd1.parameters["r"] - 3.0) < 1e-8
    b2 = switch_period_doubling(br, pd1)
    assert b2.period == 2 and b2.solution_period == 2
    pd2 = b2.special(B.PERIOD_DOUBLING)[0]
    assert abs(pd2.parameters["r"] - (1 + math.sqrt(6))) < 1e-8
    b4 = switch_period_doubling(b2, pd2)
    pd4 = b4.special(B.PERIOD_DOUBLING)[0]
    assert abs(pd4.parameters["r"] - _logistic_pd_reference(4)) < 1e-8
    for b, N in ((b2, 2), (b4, 4)):
        assert b.residuals.max() < 1e-10
        # the new branch is a genuine period-N cycle: T^(N/2)(u) != u away from the switch
        x = b.states[-1, 0]
        r = b.values[-1]
        y = x
        for _ in range(N // 2):
            y = r * y * (1 - y)
        assert abs(y - x) > 1e-3
    assert all(s.criticality == Criticality.SUPERCRITICAL for s in (pd1, pd2, pd4))


def _nsmap(u, p):
    x, y = u[0], u[1]
    g = 1 + p["alpha"] + p["s"] * (x * x + y * y)
    c, s = jnp.cos(p["theta"]), jnp.sin(p["theta"])
    return jnp.stack([g * (c * x - s * y), g * (s * x + c * y)])


def _pdmap(u, p):
    return -(1 + p["alpha"]) * u + p["s"] * u**3 - u**5


NSMAP = map_system(_nsmap, n_state=2)
PDMAP = map_system(_pdmap, n_state=1)


@pytest.mark.parametrize("s", [-1.0, 0.5])
def test_neimark_sacker_coefficient_of_the_normal_form(s):
    """z' = e^{iθ} z (1 + α + s|z|²): NS at α = 0 with angle θ, and (Kuznetsov's d with a
    unit critical vector q, ⟨q, q⟩ = 1, z = √2⟨p, x⟩) d = 2s exactly: d < 0 supercritical.
    Third derivatives from autodiff; agreement to 1e-10."""
    br = continue_branch(NSMAP, {"alpha": -0.5, "s": s, "theta": 1.0}, np.zeros(2), "alpha", bounds={"alpha": (-1, 1)})
    (H,) = br.special(B.NEIMARK_SACKER)
    assert abs(H.parameters["alpha"]) < 1e-8
    assert abs(H.angle_deg - math.degrees(1.0)) < 1e-8
    assert abs(H.normal_form - 2 * s) < 1e-10
    assert H.criticality == (Criticality.SUPERCRITICAL if s < 0 else Criticality.SUBCRITICAL)


@pytest.fixture(scope="module")
def pd_curve():
    br = continue_branch(PDMAP, {"alpha": -0.5, "s": 1.0}, np.zeros(1), "alpha", bounds={"alpha": (-1, 1)}, second_parameter="s")
    (I,) = br.special(B.PERIOD_DOUBLING)
    return I, continue_curve(br, I, "s", bounds={"s": (-2, 2), "alpha": (-1, 1)})


def test_flip_coefficient_and_generalized_period_doubling(pd_curve):
    """x' = −(1+α)x + s x³ − x⁵: the flip coefficient is c = s (1/6 f''' with f'' = 0), so
    the period doubling at α = 0 is supercritical for s > 0, subcritical for s < 0, and
    the I curve α = 0 has a generalized period doubling at s = 0 (located to 1e-8)."""
    I, curve = pd_curve
    assert abs(I.normal_form - 1.0) < 1e-10 and I.criticality == Criticality.SUPERCRITICAL
    np.testing.assert_allclose(curve.normal_form, curve.values[:, 1], atol=1e-9)
    crit = criticality_along(curve)
    s = curve.values[:, 1]
    assert all(c == Criticality.SUPERCRITICAL for c, si in zip(crit, s) if si > 1e-6)
    assert all(c == Criticality.SUBCRITICAL for c, si in zip(crit, s) if si < -1e-6)
    (gpd,) = curve.special(B.GENERALIZED_PERIOD_DOUBLING)
    assert gpd.located and abs(gpd.parameters["s"]) < 1e-8 and abs(gpd.parameters["alpha"]) < 1e-8


def _cuspff(u, p):
    x, y = u[0], u[1]
    return jnp.stack([x + p["alpha"] + p["beta"] * x - x**3, -(1 + p["gamma"]) * y + x * y + y**3])


CUSPFF = map_system(_cuspff, n_state=2)


def test_cusp_and_fold_flip_on_a_fold_curve():
    """x' = x + α + βx − x³, y' = −(1+γ)y + xy + y³ (γ = 0.3): the fixed points (x, 0)
    solve α + βx − x³ = 0, whose folds lie on 27α² = 4β³ (x = ±√(β/3), α = ∓2x³) and meet
    in a cusp at α = β = 0; the y-multiplier −(1+γ) + x is −1 at x = γ, a fold–flip point
    at (α, β) = (−2γ³, 3γ²). Both located to 1e-8; the curve follows the closed form to
    1e-9."""
    g = 0.3
    br = continue_branch(CUSPFF, {"alpha": 0.0, "beta": 1.0, "gamma": g}, np.array([1.0, 0.0]), "alpha",
                         bounds={"alpha": (-2, 2)}, second_parameter="beta")
    G = br.special(B.FOLD)
    assert len(G) == 2
    for pt in G:
        assert abs(abs(pt.parameters["alpha"]) - 2 * (1 / 3) ** 1.5) < 1e-8
    Gpos = min(G, key=lambda s: s.parameters["alpha"])  # x > 0 side: alpha < 0
    curve = continue_curve(br, Gpos, "beta", bounds={"beta": (-0.5, 2), "alpha": (-2, 2)})
    a, b = curve.values[:, 0], curve.values[:, 1]
    assert np.max(np.abs(27 * a**2 - 4 * b**3)) < 1e-9
    (cp,) = curve.special(B.CUSP)
    assert abs(cp.parameters["alpha"]) < 1e-8 and abs(cp.parameters["beta"]) < 1e-8
    lppd = curve.special(B.FOLD_FLIP)
    assert len(lppd) == 1
    assert abs(lppd[0].parameters["beta"] - 3 * g**2) < 1e-8 and abs(lppd[0].parameters["alpha"] + 2 * g**3) < 1e-8
    assert np.min(np.abs(lppd[0].multipliers + 1)) < 1e-7 and np.min(np.abs(lppd[0].multipliers - 1)) < 1e-7


def _dlog2(u, p):
    x, y = u[0], u[1]
    return jnp.stack([p["r"] * x * (1 - y), (1 - p["e"]) * x + p["e"] * y])


DLOG2 = map_system(_dlog2, n_state=2, state_names=("x", "y"))


@pytest.fixture(scope="module")
def dlog2_branch():
    return continue_branch(DLOG2, {"r": 1.5, "e": 0.0}, np.full(2, 1 / 3), "r", bounds={"r": (0.5, 2.5)}, second_parameter="e")


def test_delayed_logistic_neimark_sacker_at_r2_with_angle_60(dlog2_branch):
    """x' = r x (1 − y), y' = x (the map below at e = 0): the fixed point 1 − 1/r has
    multipliers with μ² − μ + (r − 1) = 0, on the unit circle at r = 2 where
    μ = e^{±iπ/3}: angle 60°. Located to 1e-8 in r and 1e-7 degrees; supercritical
    (a stable invariant circle is born)."""
    (H,) = dlog2_branch.special(B.NEIMARK_SACKER)
    assert abs(H.parameters["r"] - 2.0) < 1e-8
    assert abs(H.angle_deg - 60.0) < 1e-7
    assert H.criticality == Criticality.SUPERCRITICAL
    np.testing.assert_allclose(np.sort(np.angle(H.multipliers)), [-math.pi / 3, math.pi / 3], atol=1e-8)
    assert dlog2_branch.residuals.max() < 1e-10


def test_transcritical_branch_point_and_switching(dlog2_branch):
    """x' = r x (1 − y), y' = (1 − e) x + e y: the branch x = y = 1 − 1/r crosses the
    trivial branch x = y = 0 at r = 1 (transcritical). Located by Newton on the regular
    branch-point system to 1e-8; switching with the algebraic bifurcation equation lands on
    the trivial branch."""
    (bp,) = dlog2_branch.special(B.BRANCH_POINT)
    assert bp.located and abs(bp.parameters["r"] - 1.0) < 1e-8
    other = switch_branch_point(dlog2_branch, bp)
    assert len(other) > 10
    assert np.max(np.abs(other.states)) < 1e-9
    assert other.values.min() <= 0.5 + 1e-9 and other.values.max() >= 2.5 - 1e-9


def test_resonances_along_a_neimark_sacker_curve(dlog2_branch):
    """Same map: the NS curve is r = 2 with cos θ = (1 + e)/2, so the 1:4 resonance is at
    e = −1, the 1:3 at e = −2, and the curve ends on the period-doubling curve in a 1:2
    resonance at e = −3 (located to 1e-8 on the I curve through it)."""
    (H,) = dlog2_branch.special(B.NEIMARK_SACKER)
    curve = continue_curve(dlog2_branch, H, "e", bounds={"r": (0, 4), "e": (-4, 0.5)})
    r, e = curve.values[:, 0], curve.values[:, 1]
    np.testing.assert_allclose(r, 2.0, atol=1e-9)
    np.testing.assert_allclose(np.cos(np.radians(curve.angles_deg)), (1 + e) / 2, atol=1e-9)
    r4, r3, r2 = curve.special(B.RESONANCE_1_4), curve.special(B.RESONANCE_1_3), curve.special(B.RESONANCE_1_2)
    assert abs(r4[0].parameters["e"] + 1) < 1e-8 and abs(r4[0].angle_deg - 90) < 1e-6
    assert abs(r3[0].parameters["e"] + 2) < 1e-8 and abs(r3[0].angle_deg - 120) < 1e-6
    assert r2[0].located and abs(r2[0].parameters["e"] + 3) < 1e-8 and abs(r2[0].parameters["r"] - 2) < 1e-8
    assert curve.end_status[0] == Status.SUCCESS  # ended at the 1:2 resonance


def test_pitchfork_branch_point_and_switching():
    """x' = r x − x³ (odd): the trivial branch has a symmetric pitchfork at r = 1; the
    switched branch satisfies x² = r − 1 to 1e-9."""
    S = map_system(lambda u, p: p["r"] * u - u**3, n_state=1)
    br = continue_branch(S, {"r": 0.5}, np.zeros(1), "r", bounds={"r": (0.0, 1.8)})
    (bp,) = br.special(B.BRANCH_POINT)
    assert abs(bp.parameters["r"] - 1) < 1e-8
    other = switch_branch_point(br, bp)
    np.testing.assert_allclose(other.states[:, 0] ** 2, other.values - 1, atol=1e-9)


def test_save_and_load_readable_without_floodjax(tmp_path, henon_branch, henon_curves):
    """Branches and curves round-trip through one .npz file; its arrays and JSON metadata
    are readable with NumPy and json alone (no floodjax, no pickle)."""
    path = henon_branch.save(tmp_path / "branch")
    f = np.load(path, allow_pickle=False)
    meta = json.loads(str(f["metadata"]))
    assert meta["format"] == "floodjax.branch" and meta["parameter"] == "a"
    kinds = [sp["kind"] for sp in meta["special_points"]]
    assert kinds == [sp.kind.value for sp in henon_branch.special_points]
    np.testing.assert_array_equal(f["values"], henon_branch.values)
    assert f["multipliers"].dtype == np.complex128
    back = load_result(path)
    assert isinstance(back, Branch)
    np.testing.assert_array_equal(back.states, henon_branch.states)
    assert [s.kind for s in back.special_points] == [s.kind for s in henon_branch.special_points]
    assert back.special_points[0].parameters == henon_branch.special_points[0].parameters
    G, _ = henon_curves
    cpath = G.save(tmp_path / "fold.npz")
    cb = BifurcationCurve.load(cpath)
    np.testing.assert_array_equal(cb.values, G.values)
    assert cb.kind == B.FOLD and cb.parameters == ("a", "b")
    meta = json.loads(str(np.load(cpath)["metadata"]))
    assert meta["special_points"][0]["kind"] == "resonance_1_1"


# ----------------------------------------------------------------------------- failures
def test_corrector_failure_at_min_step_keeps_points():
    """A map that is undefined (NaN) beyond p = 0.5: the corrector fails, the step is
    halved down to ds_min, and the run ends with STEP_SIZE_TOO_SMALL, keeping every point
    computed before (all valid, the last just below 0.5)."""

    def broken(u, p):
        return jnp.where(p["p"] < 0.5, 0.5 * u + p["p"], jnp.nan)

    S = map_system(broken, n_state=1)
    br = continue_branch(S, {"p": 0.0}, np.zeros(1), "p", bounds={"p": (-1.0, 1.0)}, direction="forward",
                         options=ContinuationOptions(ds_min=1e-4))
    assert br.end_status[1] == Status.STEP_SIZE_TOO_SMALL
    assert br.status == Status.STEP_SIZE_TOO_SMALL
    assert len(br) > 5 and 0.49 < br.values.max() < 0.5
    np.testing.assert_allclose(br.states[:, 0], 2 * br.values, atol=1e-10)
    with pytest.raises(fj.FloodjaxError, match="STEP_SIZE_TOO_SMALL"):
        continue_branch(S, {"p": 0.0}, np.zeros(1), "p", bounds={"p": (-1.0, 1.0)}, direction="forward",
                        options=ContinuationOptions(ds_min=1e-4), throw=True)


def test_start_that_is_not_a_fixed_point():
    """T(x) = x + 1 has no fixed point (T(x) − x = 1 everywhere, a singular Jacobian):
    the start is refused with a ValueError that says so, before any continuation step."""
    S = map_system(lambda u, p: u + 1.0 + 0.0 * p["p"], n_state=1)
    with pytest.raises(ValueError, match="not a period-1 fixed point"):
        continue_branch(S, {"p": 1.0}, np.array([10.0]), "p", bounds={"p": (0.0, 2.0)})


def test_bad_input_errors():
    """Unknown parameter names, bounds in the wrong order or not containing the start, a
    state of the wrong shape and bad options are ValueErrors naming the culprit, raised
    before anything is compiled."""
    p = fj.Henon().default_params().replace(a=0.0)
    u = _henon_start(0.3)
    with pytest.raises(ValueError, match="unknown parameter name 'c'"):
        continue_branch(HENON, p, u, "c", bounds={"c": (0, 1)})
    with pytest.raises(ValueError, match="increasing order"):
        continue_branch(HENON, p, u, "a", bounds={"a": (1.0, -1.0)})
    with pytest.raises(ValueError, match="outside the bounds"):
        continue_branch(HENON, p, u, "a", bounds={"a": (0.5, 1.0)})
    with pytest.raises(ValueError, match="shape"):
        continue_branch(HENON, p, np.zeros(3), "a", bounds={"a": (-1, 1)})
    with pytest.raises(ValueError, match="period"):
        continue_branch(HENON, p, u, "a", bounds={"a": (-1, 1)}, period=0)
    with pytest.raises(ValueError, match="ds_min <= ds <= ds_max"):
        ContinuationOptions(ds=1.0, ds_max=0.1)
    with pytest.raises(ValueError, match="tol"):
        ContinuationOptions(tol=-1.0)
    with pytest.raises(ValueError, match="second_parameter"):
        continue_branch(HENON, p, u, "a", bounds={"a": (-1, 1)}, second_parameter="a")


def test_fold_curve_of_the_period_2_solution_starts_at_the_gpd(pd_curve):
    """x' = −(1+α)x + s x³ − x⁵ is odd, so its 2-cycles are {x, −x} with
    α = s x² − x⁴: they fold at x² = s/2, on the curve α = s²/4, which starts at the
    generalized period doubling (0, 0). The G² curve from the GPD follows it to 1e-9."""
    from floodjax.continuation import fold_curve_from_gpd

    _, curve = pd_curve
    (gpd,) = curve.special(B.GENERALIZED_PERIOD_DOUBLING)
    g2 = fold_curve_from_gpd(curve, gpd, bounds={"alpha": (-1, 1), "s": (-2, 1.5)})
    assert g2.kind == B.FOLD and g2.period == 2
    alpha, s = g2.values[:, 0], g2.values[:, 1]
    assert np.max(np.abs(alpha - s**2 / 4)) < 1e-9
    assert np.max(np.abs(g2.states[:, 0] ** 2 - s / 2)) < 1e-9
    assert s.max() > 1.0


def test_curves_overlay_on_a_scan_heat_map(henon_curves, tmp_path):
    """Continuation curves can be drawn over a scan heat map as they are: their columns are
    matched to the heat map's axis names (here x = b, y = a), with the paper's colours
    (G blue, I red) and period line styles."""
    import matplotlib

    matplotlib.use("Agg")
    from floodjax.plotting import plot_curves

    G, I = henon_curves
    ax = plot_curves([G, I], x_name="b", y_name="a")
    lines = ax.get_lines()
    assert len(lines) == 2
    np.testing.assert_allclose(lines[0].get_xdata(), G.values[:, 1])
    np.testing.assert_allclose(lines[0].get_ydata(), G.values[:, 0])
    assert matplotlib.colors.to_hex(lines[0].get_color()) == matplotlib.colors.to_hex("tab:blue")
    assert matplotlib.colors.to_hex(lines[1].get_color()) == matplotlib.colors.to_hex("tab:red")
    assert [ln.get_label() for ln in lines] == ["G1", "I1"]


# ------------------------------------------------------------ the pure extended systems
import jax  # noqa: E402
import optimistix as optx  # noqa: E402

from floodjax.continuation import extended as ext  # noqa: E402
from floodjax.continuation import iterate_map  # noqa: E402
from floodjax.continuation.problem import problem_from  # noqa: E402


def _fd_jacobian(f, z, h=1e-6):
    """Central differences of f at z, column by column (truncation h²|f'''| ~ 1e-12,
    round-off 1e-16/h ~ 1e-10)."""
    z = np.asarray(z, float)
    cols = []
    for j in range(len(z)):
        e = np.zeros_like(z)
        e[j] = h
        cols.append((np.asarray(f(z + e)) - np.asarray(f(z - e))) / (2 * h))
    return np.stack(cols, axis=1)


def _program_at(result, kind, z, b, c, names):
    """The compiled extended-system step of `result`'s map evaluated at a converged z (the
    corrector stops at once): its Jacobian J, monitors and normal form, for z = (u, q1[,
    q2][, θ]) with the parameters `names`."""
    pb = problem_from(result, where="test")
    n = pb.n
    idx1 = pb.index(names[0])
    idx2 = pb.index(names[1]) if len(names) > 1 else pb.idx2
    q2 = z[n + 1] if len(names) > 1 else pb.pvec[idx2]
    theta = z[-1] if kind == B.NEIMARK_SACKER else (0.0 if kind == B.FOLD else math.pi)
    zz = np.concatenate([z[:n], [z[n], q2, theta]])
    e = np.zeros(n + 3)
    e[n + 1] = 1.0
    out = pb.ext_step(ext.KIND_CODE[kind], idx1, idx2, zz, e, zz[n + 1], e, None, False, b, c)
    assert out["status"] == Status.SUCCESS
    return out


def test_extended_residuals_vanish_at_the_located_points(henon_branch, dlog2_branch, henon_curves):
    """The public pure residuals are zero (max-norm < 1e-10; the engine solves them to
    1e-11) at the points the engine located: Hénon G¹ and I¹ (one parameter: square
    systems), the delayed-logistic H¹ (θ an unknown) and branch point, and every point of
    the Hénon fold curve in (a, b) (two parameters; the borders of G¹ serve along it)."""
    p = henon_branch.params
    G, = henon_branch.special(B.FOLD)
    I, = henon_branch.special(B.PERIOD_DOUBLING)
    for pt, res in ((G, ext.fold_residual), (I, ext.period_doubling_residual)):
        z, b, c = ext.point_unknowns(pt)
        r = res(z, p, T=HENON, parameters=("a",), b=b, c=c)
        assert r.shape == (3,) and np.max(np.abs(r)) < 1e-10
        # the dispatcher gives the same
        np.testing.assert_array_equal(ext.residual(pt.kind, z, p, T=HENON, parameters=("a",), b=b, c=c), r)
    H, = dlog2_branch.special(B.NEIMARK_SACKER)
    z, b, c = ext.point_unknowns(H)
    assert z.shape == (4,) and abs(z[-1] - math.pi / 3) < 1e-8
    r = ext.neimark_sacker_residual(z, dlog2_branch.params, T=DLOG2, parameters=("r",), b=b, c=c)
    assert r.shape == (4,) and np.max(np.abs(r)) < 1e-10
    bp, = dlog2_branch.special(B.BRANCH_POINT)
    z, b, c, psi = ext.branch_point_unknowns(bp)
    r = ext.branch_point_residual(z, dlog2_branch.params, T=DLOG2, parameters=("r",), b=b, c=c, psi=psi)
    assert r.shape == (4,) and np.max(np.abs(r)) < 1e-10
    Gc, _ = henon_curves
    _, bG, cG = ext.point_unknowns(G)
    f = jax.jit(jax.vmap(lambda z: ext.fold_residual(z, p, T=HENON, parameters=("a", "b"), b=bG, c=cG)))
    R = np.asarray(f(np.concatenate([Gc.states, Gc.values], axis=1)[::5]))
    assert R.shape[1] == 3 and np.max(np.abs(R)) < 1e-10


def test_extended_jacobians_agree_with_differences_and_the_programs(henon_branch, dlog2_branch):
    """jax.jacfwd of the pure residuals equals central differences of the same residuals
    (h = 1e-6: error ~1e-10, asserted 1e-7 of the Jacobian's scale) and the Jacobian the
    compiled programs assemble from one Hessian–vector product (1e-10: the same
    derivatives, summed differently): Hénon G¹ in (a, b), delayed-logistic H¹ in (r, e),
    its branch point, and the branch program's stored Jacobians."""
    p = henon_branch.params
    G, = henon_branch.special(B.FOLD)
    z1, b, c = ext.point_unknowns(G)
    z = np.concatenate([z1, [p.b]])
    f = lambda zz: ext.fold_residual(zz, p, T=HENON, parameters=("a", "b"), b=b, c=c)  # noqa: E731
    J = np.asarray(jax.jacfwd(f)(z))
    assert J.shape == (3, 4)
    np.testing.assert_allclose(J, _fd_jacobian(jax.jit(f), z), atol=1e-7 * np.abs(J).max())
    out = _program_at(henon_branch, B.FOLD, z, b, c, ("a", "b"))
    np.testing.assert_allclose(out["J"][:3, :4], J, atol=1e-10 * np.abs(J).max())

    H, = dlog2_branch.special(B.NEIMARK_SACKER)
    z1, b, c = ext.point_unknowns(H)
    pd = dlog2_branch.params
    z = np.concatenate([z1[:3], [pd["e"]], z1[3:]])  # (x, y, r, e, theta)
    f = lambda zz: ext.neimark_sacker_residual(zz, pd, T=DLOG2, parameters=("r", "e"), b=b, c=c)  # noqa: E731
    J = np.asarray(jax.jacfwd(f)(z))
    np.testing.assert_allclose(J, _fd_jacobian(jax.jit(f), z), atol=1e-7 * np.abs(J).max())
    out = _program_at(dlog2_branch, B.NEIMARK_SACKER, z, b, c, ("r", "e"))
    np.testing.assert_allclose(out["J"], J, atol=1e-10 * np.abs(J).max())

    bp, = dlog2_branch.special(B.BRANCH_POINT)
    zb, bb, cb, psi = ext.branch_point_unknowns(bp)
    f = lambda zz: ext.branch_point_residual(zz, pd, T=DLOG2, parameters=("r",), b=bb, c=cb, psi=psi)  # noqa: E731
    J = np.asarray(jax.jacfwd(f)(zb))
    np.testing.assert_allclose(J, _fd_jacobian(jax.jit(f), zb), atol=1e-7 * np.abs(J).max())
    assert abs(np.linalg.det(J)) > 1e-3  # Moore's system is regular at the branch point

    k = len(henon_branch) // 3
    zk = np.concatenate([henon_branch.states[k], [henon_branch.values[k]]])
    Jk = jax.jacfwd(lambda zz: ext.fixed_point_residual(zz, p, T=HENON, parameters=("a",)))(zk)
    np.testing.assert_allclose(henon_branch.jacobians[k], Jk, atol=1e-12)


def test_implicit_derivative_of_the_henon_fold_with_respect_to_b(henon_branch):
    """The derivative of a located point with respect to another parameter of the pytree,
    by the implicit function theorem on the pure residual: dz*/db = −R_z⁻¹ R_b with R_b
    from jax.jacfwd over the HenonParams pytree. Exact: the fold is at a = −(1−b)²/4,
    x = 2/(1−b), so da/db = (1−b)/2 and dx/db = 2/(1−b)²; the period doubling at
    a = 3(1−b)²/4, da/db = −3(1−b)/2. Asserted to 1e-9 (the point is located to 1e-10); and
    jax.jvp of the residual along (dz*/db, db) vanishes."""
    p = henon_branch.params
    bv = float(p.b)
    for kind, res, dadb in (
        (B.FOLD, ext.fold_residual, (1 - bv) / 2),
        (B.PERIOD_DOUBLING, ext.period_doubling_residual, -3 * (1 - bv) / 2),
    ):
        pt, = henon_branch.special(kind)
        z, b, c = ext.point_unknowns(pt)
        R = lambda zz, pp: res(zz, pp, T=HENON, parameters=("a",), b=b, c=c)  # noqa: E731
        Rz = jax.jacfwd(R, argnums=0)(z, p)
        Rp = jax.jacfwd(R, argnums=1)(z, p)  # a HenonParams of derivative vectors
        assert np.all(np.asarray(Rp.a) == 0.0)  # the carried parameter does not act
        dz = -np.linalg.solve(np.asarray(Rz), np.asarray(Rp.b))
        assert abs(dz[2] - dadb) < 1e-9
        # jax.jvp along (dz, db) is the directional derivative: zero along the curve of folds
        _, dR = jax.jvp(R, (jnp.asarray(z), p), (jnp.asarray(dz), p.replace(a=0.0, b=1.0)))
        assert np.max(np.abs(np.asarray(dR))) < 1e-9
        if kind == B.FOLD:
            assert abs(dz[0] - 2 / (1 - bv) ** 2) < 1e-9


def test_implicit_derivative_of_the_neimark_sacker_angle(dlog2_branch):
    """The delayed-logistic NS curve is r = 2 with cos θ = (1 + e)/2: at e = 0, dr/de = 0
    and dθ/de = −1/(2 sin θ) = −1/√3, from the square one-parameter H system with θ an
    unknown and R_e by jax.jacfwd over the parameter dict (1e-9)."""
    H, = dlog2_branch.special(B.NEIMARK_SACKER)
    z, b, c = ext.point_unknowns(H)
    p = {k: jnp.asarray(v) for k, v in dlog2_branch.params.items()}
    R = lambda zz, pp: ext.neimark_sacker_residual(zz, pp, T=DLOG2, parameters=("r",), b=b, c=c)  # noqa: E731
    dz = -np.linalg.solve(np.asarray(jax.jacfwd(R)(z, p)), np.asarray(jax.jacfwd(R, argnums=1)(z, p)["e"]))
    assert abs(dz[2]) < 1e-9 and abs(dz[3] + 1 / math.sqrt(3)) < 1e-9


def test_extended_residuals_under_vmap_and_optimistix(henon_branch):
    """vmap over the parameter pytree: the fold residual at the exact folds
    (a, x) = (−(1−b)²/4, 2/(1−b)) of five values of b is zero to 1e-12 (closed form); and
    optimistix.root_find (Newton, tolerances 1e-13) on the square fold system locates the
    fold from a guess 1e-2 away to 1e-10."""
    p = henon_branch.params
    G, = henon_branch.special(B.FOLD)
    _, b, c = ext.point_unknowns(G)
    bs = jnp.linspace(0.1, 0.5, 5)

    def at(bv):
        x = 2 / (1 - bv)
        z = jnp.stack([x, bv * x, -((1 - bv) ** 2) / 4])
        return ext.fold_residual(z, p.replace(b=bv), T=HENON, parameters=("a",), b=b, c=c)

    R = np.asarray(jax.jit(jax.vmap(at))(bs))
    assert R.shape == (5, 3) and np.max(np.abs(R)) < 1e-12
    fn = lambda z, args: ext.fold_residual(z, p, T=HENON, parameters=("a",), b=b, c=c)  # noqa: E731
    z0, _, _ = ext.point_unknowns(G)
    sol = optx.root_find(fn, optx.Newton(rtol=1e-13, atol=1e-13), jnp.asarray(z0) + 1e-2, throw=False)
    assert sol.result == optx.RESULTS.successful
    assert abs(float(sol.value[2]) + (1 - 0.3) ** 2 / 4) < 1e-10


def test_codimension_two_points_are_roots_of_their_test_functions(henon_curves, pd_curve):
    """A codimension-two point is a root of (curve residual, its test function): at the
    located 1:1 and 1:2 resonances of the Hénon curves (⟨w, v⟩ = 0) and the generalized
    period doubling of x' = −(1+α)x + sx³ − x⁵ (flip coefficient 0) both vanish (1e-8: the
    secant location stops at |Δp| < 1e-10). The seven test functions equal the compiled
    program's monitors (1e-10), and the public flip coefficient is c = s exactly."""
    G, I = henon_curves
    p = G.params
    for curve, kind in ((G, B.RESONANCE_1_1), (I, B.RESONANCE_1_2)):
        sp, = curve.special(kind)
        z = np.concatenate([sp.state, [sp.parameters["a"], sp.parameters["b"]]])
        b, c = sp.adjoint_eigenvector, sp.eigenvector
        r = ext.residual(curve.kind, z, p, T=HENON, parameters=("a", "b"), b=b, c=c)
        t = ext.codim2_test(kind, z, p, curve=curve.kind, T=HENON, parameters=("a", "b"), b=b, c=c)
        assert np.max(np.abs(r)) < 1e-8 and abs(float(t)) < 1e-8
        tests = np.asarray(ext.test_functions(curve.kind, z, p, T=HENON, parameters=("a", "b"), b=b, c=c))
        out = _program_at(curve, curve.kind, z, b, c, ("a", "b"))
        np.testing.assert_allclose(tests[:4], out["monitors"][:4], atol=1e-10)
    _, curve = pd_curve
    gpd, = curve.special(B.GENERALIZED_PERIOD_DOUBLING)
    z = np.concatenate([gpd.state, [gpd.parameters["alpha"], gpd.parameters["s"]]])
    kw = dict(T=PDMAP, parameters=("alpha", "s"), b=gpd.adjoint_eigenvector, c=gpd.eigenvector)
    assert abs(float(ext.codim2_test(B.GENERALIZED_PERIOD_DOUBLING, z, curve.params, curve=B.PERIOD_DOUBLING, **kw))) < 1e-8
    k = len(curve) // 4
    zk = np.concatenate([curve.states[k], curve.values[k]])
    c_flip = ext.normal_form_coefficient(B.PERIOD_DOUBLING, zk, curve.params, **kw)
    assert abs(float(c_flip) - curve.values[k, 1]) < 1e-10
    with pytest.raises(ValueError, match="no test function"):
        ext.codim2_test(B.CUSP, z, curve.params, curve=B.PERIOD_DOUBLING, **kw)


def test_extended_residual_bad_input():
    """Bad parameter names, a z of the wrong shape and a bad period are errors naming the
    argument."""
    p = fj.Henon().default_params()
    kw = dict(T=HENON, b=np.ones(2), c=np.ones(2))
    with pytest.raises(ValueError, match="unknown parameter"):
        ext.fold_residual(np.zeros(3), p, parameters=("q",), **kw)
    with pytest.raises(TypeError, match="parameters"):
        ext.fold_residual(np.zeros(3), p, parameters=(1,), **kw)
    with pytest.raises(ValueError, match="z for fold_residual"):
        ext.fold_residual(np.zeros((2, 2)), p, parameters=("a",), **kw)
    with pytest.raises(ValueError, match="period"):
        ext.fold_residual(np.zeros(3), p, parameters=("a",), period=0, **kw)
    with pytest.raises(ValueError, match="psi"):
        ext.residual(B.BRANCH_POINT, np.zeros(4), p, parameters=("a",), **kw)


# --------------------------------------------------- explicit state: files and switching
def test_a_loaded_branch_switches_like_a_fresh_one(tmp_path, dlog2_branch):
    """Everything switching needs is a saved field: the logistic period-1 branch, saved and
    loaded, switches at r = 3 onto the same period-2 branch as the fresh one (identical
    points, 1e-12) once the map is given again; the loaded delayed-logistic branch point
    (its Jacobian and tangent are saved) switches onto the trivial branch as the fresh one
    does; a Hénon fold curve starts from a loaded branch. Without the map: a ValueError
    that says to give system=."""
    p = fj.Logistic().default_params().replace(r=2.5)
    br = continue_branch(LOGISTIC, p, np.array([1 - 1 / 2.5]), "r", bounds={"r": (2.5, 3.2)})
    loaded = load_result(br.save(tmp_path / "logistic.npz"))
    assert loaded.system is None and loaded.bounds == {"r": (2.5, 3.2)} and loaded.options == br.options
    pd_fresh, = br.special(B.PERIOD_DOUBLING)
    pd_loaded, = loaded.special(B.PERIOD_DOUBLING)
    with pytest.raises(ValueError, match="system="):
        switch_period_doubling(loaded, pd_loaded)
    b_fresh = switch_period_doubling(br, pd_fresh)
    b_loaded = switch_period_doubling(loaded, pd_loaded, system=fj.Logistic())
    assert len(b_loaded) == len(b_fresh) > 5 and b_loaded.period == 2
    np.testing.assert_allclose(b_loaded.states, b_fresh.states, atol=1e-12)
    np.testing.assert_allclose(b_loaded.values, b_fresh.values, atol=1e-12)

    back = load_result(dlog2_branch.save(tmp_path / "dlog2"))
    bp, = back.special(B.BRANCH_POINT)
    assert bp.jacobian.shape == (2, 3) and bp.tangent.shape == (3,)
    other = switch_branch_point(back, bp, system=DLOG2)
    fresh = switch_branch_point(dlog2_branch, dlog2_branch.special(B.BRANCH_POINT)[0])
    np.testing.assert_allclose(other.values, fresh.values, atol=1e-12)
    assert np.max(np.abs(other.states)) < 1e-9


def test_loaded_branch_starts_a_curve(tmp_path, henon_branch):
    """continue_curve from a loaded Hénon branch (the parameter pytree rebuilt from the
    saved base_params with the model's parameter class) follows a = −(1−b)²/4 to 1e-9."""
    back = load_result(henon_branch.save(tmp_path / "henon"))
    G, = back.special(B.FOLD)
    curve = continue_curve(back, G, "b", bounds={"a": (-3.0, 4.0), "b": (0.0, 0.6)}, system=fj.Henon())
    a, b = curve.values[:, 0], curve.values[:, 1]
    assert len(curve) > 5 and np.max(np.abs(a + (1 - b) ** 2 / 4)) < 1e-9
    assert curve.stats["n_points"] == len(curve) and curve.stats["wall_time_s"] > 0


def test_periodic_orbit_and_branch_list_multipliers_alike(dlog2_branch, henon_branch):
    """One multiplier ordering: at points of the delayed-logistic branch with a complex
    pair (r = 1.5 and 1.9) and of the Hénon branch (real multipliers), find_fixed_point
    (a PeriodicOrbit) and the Branch list the same multipliers in the same order (1e-12)."""
    for br, S, T, k_list in (
        (dlog2_branch, DLOG2, _dlog2, [int(np.argmin(np.abs(dlog2_branch.values - r))) for r in (1.5, 1.9)]),
        (henon_branch, HENON, fj.Henon().map, [10, len(henon_branch) // 2]),
    ):
        for k in k_list:
            par = ext.set_parameters(br.params, (br.parameter,), (float(br.values[k]),))
            orb = fj.find_fixed_point(T, par, br.states[k], tol=1e-12)
            np.testing.assert_allclose(np.asarray(orb.multipliers), br.multipliers[k], atol=1e-12)
            if br is dlog2_branch:  # a complex pair, listed positive imaginary part first
                mu = br.multipliers[k]
                assert abs(mu[0].imag) > 0.1 and mu[0].imag > 0 and abs(mu[0] - np.conj(mu[1])) < 1e-12


def test_switching_failure_is_a_status_unless_throw():
    """A map undefined (NaN) away from x = 0 has a period doubling at α = 0 on its trivial
    branch, but no period-2 branch can be reached: the switch returns a branch holding the
    period-doubling point alone with the failure status (NONFINITE), and raises
    FloodjaxError with throw=True."""
    S = map_system(lambda u, p: jnp.where(jnp.abs(u) < 1e-6, -(1 + p["alpha"]) * u + u**3, jnp.nan), n_state=1)
    br = continue_branch(S, {"alpha": -0.5}, np.zeros(1), "alpha", bounds={"alpha": (-1, 1)})
    pd, = br.special(B.PERIOD_DOUBLING)
    b2 = switch_period_doubling(br, pd)
    assert len(b2) == 1 and b2.status == Status.NONFINITE and "did not reach" in b2.stats["message"]
    with pytest.raises(fj.FloodjaxError, match="NONFINITE"):
        switch_period_doubling(br, pd, throw=True)


def test_bifurcation_set_records_failures_and_throw():
    """A seed without a fixed point (Hénon at a = −0.5 < −(1−b)²/4) does not stop the
    search: the set records it in
    `failures` with its status and message, its status is that failure, and throw=True
    raises FloodjaxError."""
    p = fj.Henon().default_params().replace(a=0.0)
    seeds = [fj.continuation.Seed(0.3, np.array([1.4285714, 0.4285714]), 1, 0.0),
             fj.continuation.Seed(0.2, np.array([1.25, 0.25]), 1, -0.5)]  # no fixed point at a = -0.5
    kw = dict(bounds={"b": (0.1, 0.4), "a": (-0.5, 1.0)}, seeds=seeds, max_period=1,
              curve_options=ContinuationOptions(max_points=5), options=ContinuationOptions(max_points=60))
    bset = fj.bifurcation_set(HENON, p, "b", "a", **kw)
    assert len(bset.failures) == 1 and bset.failures[0]["stage"] == "seed"
    assert bset.status == Status.NEWTON_NOT_CONVERGED and bset.stats["n_failures"] == 1
    assert len(bset.curves) >= 1
    with pytest.raises(fj.FloodjaxError):
        fj.bifurcation_set(HENON, p, "b", "a", throw=True, **kw)


def test_deprecated_names_still_work():
    """The former names warn and give the same results: bounds as a pair, x_bounds/
    y_bounds, n_periods (make_map, poincare_map), n_iterates (iterate_map,
    find_fixed_point)."""
    p = fj.Logistic().default_params().replace(r=2.5)
    with pytest.warns(DeprecationWarning, match="bounds as a pair"):
        br = continue_branch(LOGISTIC, p, np.array([0.6]), "r", bounds=(2.5, 2.8), options=ContinuationOptions(detect=False))
    assert br.bounds == {"r": (2.5, 2.8)}
    m, ph = fj.Henon(), fj.Henon().default_params()
    u = jnp.array([0.1, 0.2])
    with pytest.warns(DeprecationWarning, match="n_periods"):
        T3 = fj.make_map(m, n_periods=3)
    np.testing.assert_array_equal(T3(u, ph)[0], fj.make_map(m, period=3)(u, ph)[0])
    with pytest.warns(DeprecationWarning, match="n_periods"):
        r = fj.poincare_map(m, ph, u, n_periods=2)
    np.testing.assert_array_equal(r.state, fj.poincare_map(m, ph, u, period=2).state)
    with pytest.warns(DeprecationWarning, match="n_iterates"):
        v, st = iterate_map(HENON, ph, u, n_iterates=3)
    np.testing.assert_allclose(v, T3(u, ph)[0], atol=1e-15)
    assert st == Status.SUCCESS
    with pytest.warns(DeprecationWarning, match="n_iterates"):
        orb = fj.find_fixed_point(m.map, ph, jnp.array([0.6, 0.2]), n_iterates=1)
    assert orb.converged
    with pytest.warns(DeprecationWarning, match="x_bounds"):
        fj.bifurcation_set(HENON, ph.replace(a=0.0), "b", "a", x_bounds=(0.1, 0.4), y_bounds=(-0.5, 1.0),
                           seeds=[(0.3, np.array([1.4285714, 0.4285714]), 1, 0.0)], max_period=1,
                           options=ContinuationOptions(detect=False, max_points=5))


def test_poincare_map_phase_does_not_recompile():
    """poincare_map passes t0 as an array: a new section phase reuses the compiled program
    (its jit cache does not grow), and the map still depends on t0 (a forced linear
    oscillator: two phases give two images)."""
    from floodjax.poincare import _poincare_call

    m = fj.LinearOscillator()
    prm = m.default_params().replace(F0=0.3)
    opts = fj.IntegratorOptions(steps_per_period=8)
    a = fj.poincare_map(m, prm, jnp.zeros(2), t0=0.0, options=opts)
    compiled = _poincare_call(m, opts, 1, False)  # the cached jitted callable of this call
    size = compiled._cache_size()
    assert size >= 1
    b = fj.poincare_map(m, prm, jnp.zeros(2), t0=0.7, options=opts)
    assert compiled._cache_size() == size
    assert np.max(np.abs(np.asarray(a.state) - np.asarray(b.state))) > 1e-3
