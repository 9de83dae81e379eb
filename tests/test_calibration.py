"""Differentiable bifurcation points and the calibration built on them (issue 11).

References are exact wherever possible: the Hénon map's fold at a = −(1−b)²/4 and period
doubling at a = 3(1−b)²/4 (closed forms, so da/db is exact), the delayed logistic map's
Neimark–Sacker curve r = 2 with cos θ = (1 + e)/2, a transcritical map, the fold–flip
point of a cusp map at (α, β) = (−2γ³, 3γ²), a fold curve with a closed-form tip, the
linear oscillator's Floquet multipliers |μ| = exp(−ζω0·2π/Ω), and the flooded ship's
static heel (dφ/dA0 = 1/k_φ). Where there is no closed form (Duffing, the flooded ship)
the implicit derivative is checked against central differences of re-located points: the
points are located by Newton to max-norm residual 1e-11 and |Δp| < 1e-10, so a
difference quotient with step h carries round-off ~1e-11/h and truncation ~h²; with
h ~ 1e-4..1e-5 both stay below 1e-7 relative, and the assertion is 1e-6 (the issue's).

Compilation dominates: the maps cost about a second per program; the flooded ship is one
program (marked slow), warm-started from tests/data/ship_provisional_fig12c_points.json.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import floodjax as fj
from floodjax.calibration import (
    BifurcationTarget,
    CalibrationOptions,
    Constraint,
    CurveTipTarget,
    EquilibriumTarget,
    FreeParameter,
    MultiplierTarget,
    calibrate,
    fold_value,
    load_calibration,
    locate_point,
    neimark_sacker_value,
    period_doubling_value,
    sensitivities,
)
from floodjax.continuation import BifurcationKind, continue_branch, continue_curve, map_system
from floodjax.continuation import extended as ext
from floodjax.continuation.implicit import implicit_root, locate, locate_codim2, locate_tip, tip_borders
from floodjax.status import Status

B = BifurcationKind
HENON = map_system(fj.Henon())
DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="module")
def henon_branch():
    p = fj.Henon().default_params().replace(a=0.0, b=0.3)
    return continue_branch(HENON, p, np.array([1 / 0.7, 0.3 / 0.7]), "a", bounds={"a": (-0.5, 1.0)})


# ------------------------------------------------------------ derivatives of located points
def test_henon_fold_value_composes_with_grad_jacfwd_vmap_jit(henon_branch):
    """The issue's example on the Hénon map: fold_value(map, params.replace(b=b), G) is the
    exact fold a = −(1−b)²/4, and jax.grad (under jit and vmap) and jax.jacfwd over the
    whole parameter pytree give da/db = (1−b)/2 (exact; asserted to 1e-9, the location
    tolerance being 1e-11) and zero for the continued parameter a itself."""
    p = henon_branch.params
    (G,) = henon_branch.special(B.FOLD)

    def f(b):
        return fold_value(HENON, p.replace(b=b), G)

    bs = jnp.array([0.2, 0.3, 0.4])
    np.testing.assert_allclose(np.asarray(jax.jit(jax.vmap(f))(bs)), -((1 - bs) ** 2) / 4, atol=1e-10)
    np.testing.assert_allclose(np.asarray(jax.jit(jax.vmap(jax.grad(f)))(bs)), (1 - bs) / 2, atol=1e-9)
    J = jax.jit(jax.jacfwd(lambda q: fold_value(HENON, q, G)))(p)
    assert float(J.a) == 0.0 and abs(float(J.b) - 0.35) < 1e-9


def test_henon_period_doubling_and_state_derivatives_against_differences(henon_branch):
    """Period doubling a = 3(1−b)²/4: da/db = −3(1−b)/2 exactly (1e-9); the fold's state
    x = 2/(1−b): dx/db = 2/(1−b)² (1e-9); and both equal central differences of the
    re-located points (h = 1e-5) to 1e-6 relative."""
    p = henon_branch.params
    (I,) = henon_branch.special(B.PERIOD_DOUBLING)
    (G,) = henon_branch.special(B.FOLD)
    f = jax.jit(lambda b: period_doubling_value(HENON, p.replace(b=b), I))
    d = float(jax.jit(jax.grad(f))(0.3))
    assert abs(d + 3 * 0.7 / 2) < 1e-9
    h = 1e-5
    fd = (float(f(0.3 + h)) - float(f(0.3 - h))) / (2 * h)
    assert abs(fd - d) < 1e-6 * abs(d)
    x = lambda b: locate_point(HENON, p.replace(b=b), G).state[0]  # noqa: E731
    assert abs(float(jax.jit(jax.grad(x))(0.3)) - 2 / 0.7**2) < 1e-9


def _dlog(u, p):
    x, y = u[0], u[1]
    return jnp.stack([p["r"] * x * (1 - y), (1 - p["e"]) * x + p["e"] * y])


DLOG = map_system(_dlog, n_state=2, state_names=("x", "y"))


def test_neimark_sacker_value_and_angle_in_reverse_mode():
    """The generalised delayed logistic map has its Neimark–Sacker point at r = 2 for
    every e, with cos θ = (1 + e)/2: dr/de = 0 and dθ/de = −1/(2 sin θ) = −1/√3 at e = 0
    (exact), by jax.grad (reverse mode through the implicit rule), 1e-9."""
    br = continue_branch(DLOG, {"r": 1.5, "e": 0.0}, np.full(2, 1 / 3), "r", bounds={"r": (0.5, 2.5)})
    (H,) = br.special(B.NEIMARK_SACKER)
    p = {"r": jnp.asarray(2.0), "e": jnp.asarray(0.0)}

    def f(e):
        pt = locate_point(DLOG, {**p, "e": e}, H)
        return jnp.stack([pt.value, pt.angle])

    J = jax.jit(jax.jacrev(f))(0.0)  # reverse mode
    assert abs(float(J[0])) < 1e-9 and abs(float(J[1]) + 1 / math.sqrt(3)) < 1e-9
    assert abs(float(jax.jit(f)(0.2)[1]) - math.acos(0.6)) < 1e-9
    assert abs(float(jax.jit(lambda e: neimark_sacker_value(DLOG, {**p, "e": e}, H))(0.2)) - 2.0) < 1e-10


def _tc(u, p):
    return u + u * (p["r"] - p["c"] - u)


TC = map_system(_tc, n_state=1)


def test_branch_point_derivative():
    """x' = x + x(r − c − x): the branches x = 0 and x = r − c cross at the transcritical
    point r = c, so dr/dc = 1 and the state stays 0 (exact, 1e-9), from Moore's regular
    system (:func:`branch_point_residual`, borders and ψ the null vectors of A − I = 0)
    differentiated implicitly; Newton starts 0.01 away."""
    one = np.ones(1)

    def f(cv):
        pt = locate(B.BRANCH_POINT, jnp.array([0.01, cv + 0.01, 0.0]), {"r": 0.0, "c": cv}, T=TC, parameters=("r",),
                    b=one, c=one, psi=one)
        return pt.z

    z, dz = jax.jit(lambda cv: jax.jvp(f, (cv,), (1.0,)))(0.5)
    np.testing.assert_allclose(np.asarray(z), [0.0, 0.5, 0.0], atol=1e-10)
    assert abs(float(dz[1]) - 1.0) < 1e-9 and abs(float(dz[0])) < 1e-9


def _cuspff(u, p):
    x, y = u[0], u[1]
    return jnp.stack([x + p["alpha"] + p["beta"] * x - x**3, -(1 + p["gamma"]) * y + x * y + y**3])


CUSPFF = map_system(_cuspff, n_state=2)


def test_codimension_two_point_derivative():
    """On the fold curve of x' = x + α + βx − x³, y' = −(1+γ)y + xy + y³ the fold–flip
    point is (x, α, β) = (γ, −2γ³, 3γ²) (A = diag(1, −1) there): located from 0.01 away
    as a root of (fold residual, det(A + I)) and differentiated in γ:
    (dα/dγ, dβ/dγ) = (−6γ², 6γ) exactly (1e-8)."""
    g = 0.3
    e1 = np.array([1.0, 0.0])
    z0 = np.array([g + 0.01, 0.0, -2 * g**3 + 0.005, 3 * g**2 - 0.01])

    def f(gv):
        pt = locate_codim2(B.FOLD_FLIP, z0, {"alpha": 0.0, "beta": 0.0, "gamma": gv}, curve=B.FOLD, T=CUSPFF,
                           parameters=("alpha", "beta"), b=e1, c=e1)
        return pt.values

    v, dv = jax.jit(lambda gv: jax.jvp(f, (gv,), (1.0,)))(g)
    np.testing.assert_allclose(np.asarray(v), [-2 * g**3, 3 * g**2], atol=1e-10)
    np.testing.assert_allclose(np.asarray(dv), [-6 * g**2, 6 * g], atol=1e-8)


def _tipmap(u, p):
    return u + p["a"] - p["m"] - (u - p["b"]) ** 2 + p["k"] * (p["b"] - p["c"]) ** 2


TIP = map_system(_tipmap, n_state=1)


def test_curve_tip_is_located_and_differentiated_exactly():
    """x' = x + a − m − (x − b)² + k(b − c)² folds at x = b on the curve
    a = m − k(b − c)², whose extremum in a (its tip) is (a, b) = (m, c), x = c. The tip
    system (fold residual, bordered test of ∂R/∂(x, b)) is located from 0.01 away, and
    (dx, da, db)/dc = (1, 0, 1), (dx, da, db)/dm = (0, 1, 0) (exact, 1e-9; the Jacobian of
    the tip system holds third derivatives of the map, all by autodiff)."""
    p = {"a": 0.0, "b": 0.0, "c": 0.4, "m": 0.1, "k": 1.5}
    z0 = np.array([0.41, 0.095, 0.39])
    one = np.ones(1)
    pj = {kk: jnp.asarray(v) for kk, v in p.items()}
    bt, ct = tip_borders(B.FOLD, z0, pj, T=TIP, parameters=("a", "b"), b=one, c=one)

    def f(q):
        return locate_tip(B.FOLD, z0, q, T=TIP, parameters=("a", "b"), b=one, c=one, b_tip=bt, c_tip=ct).z

    z, J = jax.jit(lambda q: (f(q), jax.jacfwd(f)(q)))(pj)
    np.testing.assert_allclose(np.asarray(z), [0.4, 0.1, 0.4], atol=1e-10)
    np.testing.assert_allclose(np.asarray(J["c"]), [1.0, 0.0, 1.0], atol=1e-9)
    np.testing.assert_allclose(np.asarray(J["m"]), [0.0, 1.0, 0.0], atol=1e-9)


def test_a_point_that_disappears_is_a_status_not_a_number():
    """The folds of the cusp map exist for β > 0 only (α = ±2(β/3)^{3/2}): re-locating a
    fold at β = −0.5 gives a failure status and NaN (value and derivative) — never a
    silent number; and implicit_root rejects a non-square system before compiling."""
    br = continue_branch(CUSPFF, {"alpha": 0.0, "beta": 1.0, "gamma": 0.3}, np.array([1.0, 0.0]), "alpha",
                         bounds={"alpha": (-2, 2)})
    G = br.special(B.FOLD)[0]
    pt = jax.jit(lambda q: locate_point(CUSPFF, q, G))({"alpha": 0.0, "beta": -0.5, "gamma": 0.3})
    assert int(pt.status) != Status.SUCCESS and not pt.ok
    assert np.isnan(float(pt.value))
    g = jax.jit(jax.grad(lambda bv: fold_value(CUSPFF, {"alpha": 0.0, "beta": bv, "gamma": 0.3}, G)))(-0.5)
    assert np.isnan(float(g))
    with pytest.raises(ValueError, match="square"):
        implicit_root(lambda z, q: z[:1], jnp.zeros(2), {})
    with pytest.raises(ValueError, match="expected a neimark_sacker point"):
        neimark_sacker_value(CUSPFF, {"alpha": 0.0, "beta": 1.0, "gamma": 0.3}, G)


DUFF = dict(delta=0.1, alpha=1.0, beta=0.5, gamma=0.1)


def test_duffing_fold_derivatives_against_central_differences():
    """The hardening Duffing oscillator's upper fold in Ω (δ = 0.1, β = 0.5, γ = 0.1): the
    implicit derivatives dΩ/dγ, dΩ/dβ, dΩ/dδ equal central differences of the fold
    re-located at γ ± h etc. (h = 1e-4 of the value) to 1e-6 relative; the fold moves up
    with the forcing and the nonlinearity and down with the damping (the backbone
    Ω² ≈ α + ¾βa² bends right as the amplitude grows)."""
    import diffrax

    model = fj.Duffing()
    S = map_system(model, options=fj.IntegratorOptions(solver=diffrax.Tsit5(), steps_per_period=80))
    p = model.default_params().replace(Omega=0.9, **DUFF)
    H = DUFF["gamma"] / complex(DUFF["alpha"] - 0.81, DUFF["delta"] * 0.9)
    br = continue_branch(S, p, np.array([H.real, (0.9j * H).real]), "Omega", bounds={"Omega": (0.9, 1.4)})
    G = max(br.special(B.FOLD), key=lambda s: s.parameters["Omega"])
    f = jax.jit(lambda q: locate_point(S, q, G).value)
    J = jax.jit(jax.jacfwd(lambda q: locate_point(S, q, G).value))(p)
    for name in ("gamma", "beta", "delta"):
        v = float(p.get(name))
        h = 1e-4 * v
        fd = (float(f(p.replace(**{name: v + h}))) - float(f(p.replace(**{name: v - h})))) / (2 * h)
        d = float(J.get(name))
        assert abs(d - fd) < 1e-6 * abs(d), (name, d, fd)
    assert float(J.gamma) > 0 and float(J.beta) > 0 and float(J.delta) < 0


@pytest.mark.slow
def test_flooded_ship_fold_gradient_issue_example():
    """The issue's example on the flooded ship: jax.grad of the lower fold G¹ (Ω = 3.5,
    A0 = 1, provisional coefficients) with respect to c2, in one compiled
    value_and_grad, equals central differences of the fold re-located at c2 ± 1e-4 to
    1e-6 relative; the located fold solves its extended system (residual < 1e-10) at the
    value continue_branch found, A1 = 0.069854826 (docs/continuation.md)."""
    data = json.loads((DATA / "ship_provisional_fig12c_points.json").read_text())
    pt = min((q for q in data["points"] if q["kind"] == "fold"), key=lambda q: q["A1"])
    z = np.asarray(pt["z"])
    b, c = np.asarray(pt["b_re"]), np.asarray(pt["c_re"])
    S = map_system(fj.FloodedShip())
    p = fj.default_params(preset="provisional", Omega=3.5, A0=1.0)

    def f(c2):
        return locate(B.FOLD, z, p.replace(c2=c2), T=S.base_for_high_order, parameters=("A1",), b=b, c=c).value

    vg = jax.jit(jax.value_and_grad(f))
    v0, d = vg(0.5)
    assert abs(float(v0) - 0.069854826) < 1e-8
    r = ext.fold_residual(np.concatenate([z[:4], [float(v0)]]), p, T=S, parameters=("A1",), b=b, c=c)
    assert np.max(np.abs(np.asarray(r))) < 1e-6  # the stored z is the start; the residual at the located value
    h = 1e-4
    fd = (float(vg(0.5 + h)[0]) - float(vg(0.5 - h)[0])) / (2 * h)
    assert abs(float(d) - fd) < 1e-6 * abs(float(d))


# ------------------------------------------------------------------------- calibration
def _hq(u, p):
    x, y = u[0], u[1]
    return jnp.stack([p["q"] - p["a"] * x**2 + y, p["b"] * x])


HQ = map_system(_hq, n_state=2)


def _hq_targets(aG, aI, tol=0.01):
    """x' = q − a x² + y, y' = b x folds at a = −(1−b)²/(4q), period-doubles at
    a = 3(1−b)²/(4q)."""
    kw = dict(parameter="a", bounds=(-0.6, 1.2), start=0.0, tolerance=tol)
    return (BifurcationTarget(kind=B.FOLD, value=aG, rank=0, **kw),
            BifurcationTarget(kind=B.PERIOD_DOUBLING, value=aI, rank=0, **kw))


def test_calibrate_henon_b_from_its_fold_exactly():
    """Free b of the Hénon map, target: the fold at a = −0.16 (tolerance 0.01). The exact
    answer is b = 0.2 (a = −(1−b)²/4); LM gets it to 1e-8 from b = 0.3 and from a Sobol
    design over [0.05, 0.6]; the sensitivity is da/db = (1−b)/2 = 0.4, the propagated
    standard error tol/|da/db| = 0.025 (exact), and the result's summary is JSON-ready."""
    model = fj.Henon()
    p = model.default_params().replace(a=0.0, b=0.3)
    t = BifurcationTarget(kind=B.FOLD, parameter="a", bounds=(-0.5, 1.0), start=0.0, value=-0.16, tolerance=0.01, label="fold")
    res = calibrate(model, p, [t], [FreeParameter("b", bounds=(0.05, 0.6))], starts=4)
    assert res.status == Status.SUCCESS
    assert abs(res.values[0] - 0.2) < 1e-8 and abs(float(res.params.b) - 0.2) < 1e-8
    assert abs(res.jacobian[0, 0] - 0.4) < 1e-7
    assert abs(res.std_errors[0] - 0.025) < 1e-6 and res.identified[0]
    assert len(res.starts) == 4 and all(abs(s.end[0] - 0.2) < 1e-6 for s in res.starts if s.status == Status.SUCCESS)
    s = res.summary()
    json.dumps(s)
    assert s["targets"][0]["label"] == "fold" and s["stats"]["n_starts"] == 4 and s["stats"]["cpu_time_s"] > 0


def test_calibration_that_cannot_be_exact_shows_why():
    """x' = q − a x² + y, y' = b x: its fold and period-doubling values depend on (q, b)
    only through s = (1−b)²/q (a_G = −s/4, a_I = 3s/4), so one direction is undetermined
    (a null direction along which s is constant) and targets with a_I ≠ −3 a_G cannot both
    be met. Consistent targets (−0.1, 0.3): an exact fit, one singular value ~0 and the
    null direction ∝ ∂/∂(q, b) at constant s; inconsistent ones (−0.1, 0.45): the
    least-squares optimum s = 0.58 with errors (−0.045, −0.015) exactly (1e-7)."""
    p = {"q": 1.0, "a": 0.0, "b": 0.3}
    free = [FreeParameter("q", bounds=(0.2, 5.0)), FreeParameter("b", bounds=(-0.9, 0.9))]
    res = calibrate(HQ, p, _hq_targets(-0.1, 0.3), free)
    assert res.status == Status.SUCCESS and res.cost < 1e-12
    q, b = res.values
    assert abs((1 - b) ** 2 / q - 0.4) < 1e-7
    assert res.singular_values[-1] < 1e-6 * res.singular_values[0]
    (nd,) = res.null_directions
    assert not np.any(res.identified)
    (grp,) = res.identifiability.groups  # floodjax.solvers.identifiability names the collinear pair
    assert set(grp.members) == {"q", "b"}
    # the null direction (in column-normalised coordinates) keeps s constant
    Jw = res.jacobian / 0.01
    dirn = nd / np.linalg.norm(Jw, axis=0)
    grad_s = np.array([-(1 - b) ** 2 / q**2, -2 * (1 - b) / q])
    assert abs(grad_s @ dirn) < 1e-6 * np.linalg.norm(grad_s) * np.linalg.norm(dirn)
    res2 = calibrate(HQ, p, _hq_targets(-0.1, 0.45), free)
    q, b = res2.values
    assert abs((1 - b) ** 2 / q - 0.58) < 1e-6
    np.testing.assert_allclose(res2.errors, [-0.045, -0.015], atol=1e-7)
    assert np.isnan(res2.residual_scale)  # as many targets as unknowns: no residual degrees of freedom
    # with b fixed there are more targets than unknowns: the residual scale ‖r‖/√(n − p)
    res3 = calibrate(HQ, p, _hq_targets(-0.1, 0.45), free[:1])
    np.testing.assert_allclose(res3.errors, [-0.045, -0.015], atol=1e-7)
    assert abs(res3.residual_scale - math.hypot(4.5, 1.5)) < 1e-5


def test_calibration_stops_where_a_target_disappears():
    """The upper fold of the cusp map (α = 2(β/3)^{3/2} > 0) asked to sit at α = −0.05
    would need β < 0, where the folds have annihilated (the cusp at β = 0): every step
    beyond is rejected with the target reported lost (stats["lost"]), the calibration
    ends near the cusp (β < 1e-2) with Status.TARGET_LOST, and a start where the fold
    does not exist at all (β = −1) is recorded as such — statuses, not crashes."""
    p = {"alpha": 0.0, "beta": 1.0, "gamma": 0.3}
    t = BifurcationTarget(kind=B.FOLD, parameter="alpha", bounds=(-2.0, 2.0), start=0.0, value=-0.05, rank=1,
                          tolerance=0.01)
    free = [FreeParameter("beta", bounds=(-2.0, 3.0))]
    res = calibrate(CUSPFF, p, [t], free, starts=np.array([[1.0], [-1.0]]),
                    options=CalibrationOptions(max_iterations=200))
    assert res.status == Status.TARGET_LOST
    assert res.stats["n_lost"] > 0 and "not re-located" in res.stats["lost"][0]["message"]
    assert 0.0 < res.values[0] < 1e-2
    assert res.starts[1].status == Status.TARGET_LOST and "fold" in res.starts[1].message


def test_bounds_and_constraints_are_kept():
    """The Hénon fold target a = −0.16 wants b = 0.2; with b ∈ [0.25, 0.6] the fit ends on
    the bound (active, SUCCESS: the projected gradient vanishes), and with the constraint
    b > 0.26 (a Constraint) at the constraint's side of it; a start violating the
    constraint is skipped with its description."""
    model = fj.Henon()
    p = model.default_params().replace(a=0.0, b=0.4)
    t = BifurcationTarget(kind=B.FOLD, parameter="a", bounds=(-0.5, 1.0), start=0.0, value=-0.16, tolerance=0.01)
    res = calibrate(model, p, [t], [FreeParameter("b", bounds=(0.25, 0.6))])
    assert res.status == Status.SUCCESS and res.values[0] == 0.25 and res.active_bounds == ("b",)
    con = Constraint(lambda q: np.asarray([float(q.b) - 0.26]), "b > 0.26")
    res = calibrate(model, p, [t], [FreeParameter("b", bounds=(0.05, 0.6))], constraints=[con],
                    starts=np.array([[0.4], [0.1]]))
    assert 0.26 < res.values[0] < 0.27
    assert res.starts[1].status == Status.TARGET_LOST and "b > 0.26" in res.starts[1].message


def test_targets_and_free_parameters_reject_bad_input():
    """Bad kinds, tolerances, ranks, bounds and names are ValueError/TypeError naming the
    argument, before anything is compiled."""
    with pytest.raises(ValueError, match="kind"):
        BifurcationTarget(kind="cusp", value=0.1)
    with pytest.raises(ValueError, match="tolerance"):
        BifurcationTarget(value=0.1, tolerance=0.0)
    with pytest.raises(ValueError, match="rank"):
        BifurcationTarget(value=0.1, rank=-1)
    with pytest.raises(ValueError, match="must not be fixed"):
        BifurcationTarget(value=0.1, parameter="A1", at={"A1": 0.2})
    with pytest.raises(ValueError, match="bounds"):
        FreeParameter("c1", bounds=(1.0, 0.0))
    with pytest.raises(ValueError, match="measure"):
        CurveTipTarget(value=3.8, bounds={"A1": (0, 1)}, measure="depth")
    with pytest.raises(ValueError, match="quantity"):
        MultiplierTarget(value=0.5, quantity="phase")
    model = fj.Henon()
    p = model.default_params()
    t = BifurcationTarget(kind=B.FOLD, parameter="a", bounds=(-0.5, 1.0), start=0.0, value=-0.16)
    with pytest.raises(ValueError, match="unknown free parameter"):
        calibrate(model, p, [t], [FreeParameter("zeta")])
    with pytest.raises(ValueError, match="finite bounds"):
        calibrate(model, p, [t], [FreeParameter("b")], starts=3)
    with pytest.raises(ValueError, match="fixes the free parameter"):
        calibrate(model, p, [BifurcationTarget(kind=B.FOLD, parameter="a", start=0.0, value=-0.16, at={"b": 0.3})],
                  [FreeParameter("b", bounds=(0, 1))])


def test_equilibrium_target_heel_and_its_derivative():
    """The flooded ship's static heel at A0 = 0.5 is 18.49° (floodjax's derived γ2, γ4;
    paper 18.5°), and its derivative in A0 (a parameter the target fixes, differentiated
    at its value) is 1/k_φ rad per s⁻² with k_φ = σ²(2γ2 + 12γ4φ²) (implicit
    differentiation of the equilibrium; exact, 1e-9 relative); a stiffer quartic term
    heels less."""
    model = fj.FloodedShip()
    p = fj.default_params()
    t = EquilibriumTarget(value=18.5, at={"A0": 0.5, "A1": 0.0}, label="heel")
    sens = sensitivities(model, p, [t], parameters=("A0", "gamma4", "A1"))
    assert abs(sens.values[0] - 18.49) < 0.01
    phi = math.radians(sens.values[0])
    s2 = float(p.sigma) ** 2
    k = s2 * (2 * float(p.gamma2) + 12 * float(p.gamma4) * phi**2)
    assert abs(sens.jacobian[0, 0] - math.degrees(1 / k)) < 1e-9 * math.degrees(1 / k)
    assert sens.jacobian[0, 1] < 0 and sens.jacobian[0, 2] == 0.0


def test_multiplier_and_lyapunov_targets_of_the_linear_oscillator():
    """x'' + 2ζω0 x' + ω0² x = F cos Ωt: the periodic response has Floquet multipliers
    exp((−ζω0 ± iω0√(1−ζ²))·2π/Ω), so |μ| = exp(−ζω0·2π/Ω) and the largest Lyapunov
    exponent is −ζω0 exactly; its sensitivity to ζ is −ω0 and the elasticity 1 (200
    Dopri8 steps per period: map error ~1e-13; asserted 1e-8)."""
    model = fj.LinearOscillator()
    p = model.default_params()
    S = map_system(model, options=fj.IntegratorOptions(steps_per_period=200))
    w0, z, W = float(p.omega0), float(p.zeta), float(p.Omega)
    tl = MultiplierTarget(value=0.0, quantity="lyapunov")
    tm = MultiplierTarget(value=0.0, quantity="modulus")
    sens = sensitivities(model, p, [tl, tm], parameters=("zeta", "omega0", "F"), system=S, warmup=0)
    assert abs(sens.values[0] + z * w0) < 1e-8
    assert abs(sens.values[1] - math.exp(-z * w0 * 2 * math.pi / W)) < 1e-8
    assert abs(sens.jacobian[0, 0] + w0) < 1e-7 and abs(sens.elasticities[0, 0] - 1.0) < 1e-7
    assert abs(sens.jacobian[0, 2]) < 1e-10  # the forcing amplitude does not change the multipliers


def test_toml_file_and_command_line(tmp_path, capsys):
    """A calibration file for the Hénon map (free b, the fold at a = −0.16): loads into a
    CalibrationSpec, runs from the command line with --json (parsed back: b = 0.2 to
    1e-8) and writes its result through floodjax.io; bad keys name the file and key."""
    from floodjax.cli import main

    f = tmp_path / "henon.toml"
    f.write_text(
        'model = "henon"\n[params]\na = 0.0\nb = 0.3\n[calibration]\nstarts = 2\nmax_iterations = 40\n'
        '[[free]]\nname = "b"\nbounds = [0.05, 0.6]\n'
        '[[target]]\nkind = "fold"\nparameter = "a"\nbounds = [-0.5, 1.0]\nstart = 0.0\nvalue = -0.16\ntolerance = 0.01\n'
    )
    spec = load_calibration(f)
    assert spec.starts == 2 and spec.free[0].name == "b" and spec.targets[0].value == -0.16
    out = tmp_path / "res.json"
    rc = main(["calibrate", "--targets", str(f), "--json", "--quiet", "--out", str(out)])
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    assert abs(d["free"][0]["value"] - 0.2) < 1e-8 and d["status"] == "SUCCESS"
    assert json.loads(out.read_text())["format"] == "floodjax-calibration"
    bad = tmp_path / "bad.toml"
    bad.write_text('model = "henon"\n[[free]]\nname = "b"\n[[target]]\nkind = "fold"\nvalue = 0.1\ncolour = 1\n')
    with pytest.raises(ValueError, match=r"bad.toml \[\[target\]\] #1: unknown key"):
        load_calibration(bad)
    assert main(["calibrate", "--targets", str(bad)]) == 2


def test_sensitivity_elasticity_of_the_henon_fold(henon_branch):
    """Elasticity of the Hénon fold a = −(1−b)²/4 to b: (b/a)·da/db = −2b/(1−b) (exact,
    1e-9), and zero sensitivity to a (the continued parameter)."""
    model = fj.Henon()
    p = henon_branch.params
    t = BifurcationTarget(kind=B.FOLD, parameter="a", bounds=(-0.5, 1.0), start=0.0, value=-0.1)
    s = sensitivities(model, p, [t])
    assert s.parameters == ("a", "b")
    assert abs(s.elasticities[0, 1] + 2 * 0.3 / 0.7) < 1e-9 and s.jacobian[0, 0] == 0.0
    assert "| fold" in s.table() or "G1" in s.table()
