"""Where and why a fixed-step lane failed (floodjax.lyapunov.failures, LaneIntegrator's
failure record): the classes against an adaptive integration (box-ship capsize), an exact
stability function (a too-coarse step) and synthetic fields with a known failure time;
the scan's saved record and the CLI summary."""

import json
import math
from typing import ClassVar

import diffrax
import jax.numpy as jnp
import numpy as np
import pytest

import floodjax as fj
from floodjax.flow import explicit_tableau
from floodjax.io import save_npz
from floodjax.lyapunov import LyapunovOptions, lyapunov_spectrum
from floodjax.lyapunov.lanes import REFINE_FACTOR
from floodjax.models.base import AbstractFlowModel, AbstractParams, FailureReason, ValidityRange, param_field
from floodjax.scan import LargestExponent, load_scan, parameter_scan
from floodjax.scan.result import FailureClass
from floodjax.status import Status


# ----------------------------------------------------------------------------- models
class _DecayParams(AbstractParams):
    k: jnp.ndarray = param_field()


class Decay(AbstractFlowModel):
    """du/dt = −k u: stiff for large k; a fixed explicit step multiplies u by the
    method's stability function R(−k h) exactly."""

    state_names: ClassVar[tuple] = ("x",)
    params_class: ClassVar[type] = _DecayParams

    def default_params(self):
        return _DecayParams(k=60.0)

    def vector_field(self, t, u, p):
        return -p.k * u


class _ClockParams(AbstractParams):
    t_nan: jnp.ndarray = param_field()


class Clock(AbstractFlowModel):
    """(x, s)' = (−x, 1) while the clock s < t_nan, NaN from then on: a field that fails
    at a known time, inside a (stated) validity range |x| ≤ 10."""

    state_names: ClassVar[tuple] = ("x", "s")
    params_class: ClassVar[type] = _ClockParams

    def default_params(self):
        return _ClockParams(t_nan=7.33)

    def rest_state(self, params):
        return jnp.array([1.0, 0.0])

    def vector_field(self, t, u, p):
        return jnp.where(u[1] < p.t_nan, jnp.stack([-u[0], jnp.ones_like(u[1])]), jnp.nan)

    def validity_range(self, params):
        return ValidityRange({"x": 10.0}, "chosen for the test")


class ClockEdge(Clock):
    """Clock whose field is NaN exactly beyond its validity range s < t_nan (as the box
    ship's is beyond deck immersion): leaving it is leaving the range."""

    def validity_range(self, params):
        return ValidityRange({"s": float(params.t_nan)}, "the clock's range (test)")


def _stability(solver, z: float) -> float:
    """R(z) = 1 + z bᵀ (I − z A)⁻¹ 1 of an explicit Runge–Kutta tableau (exact for
    du/dt = λu with z = hλ)."""
    tab = explicit_tableau(solver)
    s = len(tab.b)
    A = np.zeros((s, s))
    for i, row in enumerate(tab.a):
        A[i + 1, : len(row)] = row
    return float(1.0 + z * np.asarray(tab.b) @ np.linalg.solve(np.eye(s) - z * A, np.ones(s)))


AUTO_OPTS = dict(n_transient=10, n_align=1, n_average=9, steps_per_period=10, interval=1.0)


# ----------------------------------------------------------------------------- classes
def test_too_coarse_step_is_classed_at_the_period_the_stability_function_gives():
    """du/dt = −60u at h = 0.1 (10 Dopri8 steps per unit interval): every step multiplies u
    by R(−6) = −5.26 (the tableau's stability function, computed independently with numpy),
    so from u0 = 1e-100 the state first exceeds max_abs_state = 1e6 after k* steps, the
    smallest k with 1e-100·|R|^k > 1e6 (margin checked: not within 1e-3 of the bound, far
    above round-off). The lane is STEP_TOO_COARSE (at h/8, z = −0.75, |R| < 1: stable), in
    period ⌊(k*−1)/10⌋, with its last valid state at t = (k*−1)h equal to 1e-100·R^(k*−1)."""
    R = _stability(diffrax.Dopri8(), -6.0)
    assert abs(_stability(diffrax.Dopri8(), -6.0 / REFINE_FACTOR)) < 1.0
    logs = math.log(1e6 / 1e-100) / math.log(abs(R))
    k_star = math.floor(logs) + 1
    assert abs(logs - round(logs)) > 1e-3
    opts = LyapunovOptions(**AUTO_OPTS, max_abs_state=1e6)
    res = lyapunov_spectrum(Decay(), u0=np.array([1e-100]), options=opts)
    assert res.status == Status.NONFINITE
    assert FailureReason(int(res.failure_reason)) == FailureReason.STEP_TOO_COARSE
    assert int(res.failure_period) == (k_star - 1) // 10
    assert float(res.failure_time) == pytest.approx((k_star - 1) * 0.1, abs=1e-12)
    np.testing.assert_allclose(res.failure_state, [1e-100 * R ** (k_star - 1)], rtol=1e-10)
    s = res.summary()
    assert s["failure"]["reason"] == "STEP_TOO_COARSE"
    assert f"forcing period {(k_star - 1) // 10 + 1}" in s["failure"]["message"]
    assert f"steps_per_period={REFINE_FACTOR * 10}" in s["failure"]["message"]


def test_field_failing_inside_the_range_is_a_blow_up_at_its_known_time():
    """The Clock's field is NaN from s = t_nan = 7.33 on, with |x| ≤ 1 far inside its
    validity range |x| ≤ 10: finer steps fail too, so the lane is BLOW_UP (status
    NONFINITE) in period 7 (intervals of 1), its last valid state the last one before a
    step whose stages reach s ≥ 7.33 (Dopri8's stages reach at most one step h/8 = 0.0125
    ahead), so t ∈ [7.33 − 2·0.0125, 7.33) and s = t (the clock is exact)."""
    res = lyapunov_spectrum(Clock(), options=LyapunovOptions(**AUTO_OPTS))
    assert res.status == Status.NONFINITE
    assert FailureReason(int(res.failure_reason)) == FailureReason.BLOW_UP
    assert int(res.failure_period) == 7
    t = float(res.failure_time)
    assert 7.33 - 2 * 0.1 / REFINE_FACTOR <= t < 7.33
    assert float(res.failure_state[1]) == pytest.approx(t, abs=1e-12)
    assert "blew up" in res.failure_message() and "inside the model's range" in res.failure_message()


def test_field_undefined_beyond_the_validity_edge_is_left_validity_range_and_healthy_lanes_have_none():
    """ClockEdge: the same field, NaN exactly beyond its validity range s < t_nan (like
    the box ship's beyond deck immersion): LEFT_VALIDITY_RANGE, at the same period and
    time as the Clock. In the same batch a lane with t_nan = 1e9 never fails: no failure
    fields (−1, NaN, NONE); alone it has None."""
    m = ClockEdge()
    p = m.default_params().replace(t_nan=jnp.array([7.33, 1e9]))
    res = lyapunov_spectrum(m, p, options=LyapunovOptions(**AUTO_OPTS))
    np.testing.assert_array_equal(res.status, [Status.LEFT_VALIDITY_RANGE, Status.SUCCESS])
    assert FailureReason(int(res.failure_reason[0])) == FailureReason.OUTSIDE_VALIDITY
    assert int(res.failure_period[0]) == 7 and 7.33 - 0.025 <= float(res.failure_time[0]) < 7.33
    assert int(res.failure_period[1]) == -1 and np.isnan(res.failure_time[1])
    assert np.all(np.isnan(res.failure_state[1])) and int(res.failure_reason[1]) == FailureReason.NONE
    assert "left the model's range of validity" in res[0].failure_message()
    single = lyapunov_spectrum(m, m.default_params().replace(t_nan=1e9), options=LyapunovOptions(**AUTO_OPTS))
    assert single.status == Status.SUCCESS
    assert single.failure_reason is None and single.failure_period is None and single.failure_state is None
    assert "failure" not in single.summary() and single.failure_message() == ""


@pytest.mark.slow
def test_box_ship_capsize_is_left_validity_range_within_a_period_of_the_adaptive_one():
    """The box ship at Ω = 2.4 rad/s, A1 = 0.8 s⁻² (near its roll resonance, 2.65 rad/s)
    from rest capsizes: adaptive Dopri8 (floodjax.simulate, rtol = atol = 1e-10, saved 100
    times per period) leaves the validity range (|φ| reaches the deck-immersion angle)
    in the third forcing period. The fixed-step lane (the scan's step:
    crossing_steps_per_period, Tsit5; λ1 only) is classed LEFT_VALIDITY_RANGE, its failure
    time within one forcing period (2.62 s) of the adaptive one and its last valid state
    within 10 % of the deck angle. In the same batch a healthy point (Ω = 3.5, A1 = 0.2)
    has no failure record. (~10–30 s: two box compilations.)"""
    m = fj.BoxShip()
    p = m.default_params(Omega=2.4, A1=0.8)
    T = 2 * math.pi / 2.4
    tr = fj.simulate(m, p, m.rest_state(p), n_periods=5, n_save=501)
    us, ts = np.asarray(tr.us), np.asarray(tr.ts)
    deck = m.deck_immersion_angle(p)
    bad = ~np.isfinite(us).all(axis=1) | (np.abs(us[:, 0]) >= deck) | (np.abs(us[:, 1]) >= math.radians(80))
    assert bad.any()
    t_adaptive = float(ts[np.argmax(bad) - 1])
    assert 2 * T < t_adaptive < 3 * T
    steps = int(m.crossing_steps_per_period(p, np.array([2.4]))[0])
    opts = LyapunovOptions(n_transient=4, n_align=1, n_average=2, steps_per_period=steps, solver=diffrax.Tsit5(),
                           n_exponents=1, divergence=False)
    pb = p.replace(Omega=jnp.array([2.4, 3.5]), A1=jnp.array([0.8, 0.2]))
    res = lyapunov_spectrum(m, pb, options=opts)
    np.testing.assert_array_equal(res.status, [Status.LEFT_VALIDITY_RANGE, Status.SUCCESS])
    assert abs(float(res.failure_time[0]) - t_adaptive) < T
    assert 0.9 * deck <= abs(float(res.failure_state[0, 0])) < deck
    assert int(res.failure_period[1]) == -1


# ----------------------------------------------------------------------------- scans
def test_scan_saves_and_reloads_the_failure_classes(tmp_path):
    """A batch scan of ClockEdge at t_nan = 7.33, 1e9, 3.5 (the lanes of the test above,
    failing in periods 7 and 3, and a healthy one): the classes and failure fields come back
    the same from result.npz and from the chunk files (result removed); failure_classes
    counts them; a result file of format version 2 (no failure record) still loads, its
    failed points classed by their status alone."""
    m = ClockEdge()
    res = parameter_scan(m, m.default_params(), points={"t_nan": [7.33, 1e9, 3.5]},
                         quantity=LargestExponent(LyapunovOptions(**AUTO_OPTS)), path=tmp_path / "s", progress=False)
    np.testing.assert_array_equal(res.status, [Status.LEFT_VALIDITY_RANGE, Status.SUCCESS, Status.LEFT_VALIDITY_RANGE])
    assert res.failure_classes() == {"LEFT_VALIDITY_RANGE": 2}
    np.testing.assert_array_equal(res.failure["failure_period"], [7, -1, 3])
    assert "left the model's range of validity" in res.failure_message(0) and res.failure_message(1) == ""
    for loaded in (load_scan(tmp_path / "s"), load_scan(tmp_path / "s" / "result.npz")):
        for k, v in res.failure.items():
            np.testing.assert_array_equal(loaded.failure[k], v)
        np.testing.assert_array_equal(loaded.status, res.status)
    (tmp_path / "s" / "result.npz").unlink()
    from_chunks = load_scan(tmp_path / "s")
    for k, v in res.failure.items():
        np.testing.assert_array_equal(from_chunks.failure[k], v)
    # a version-2 result file: no failure record
    man = {k: v for k, v in res.manifest.items() if k != "failures"}
    man["version"] = 2
    arrays = {"status": res.status, "value_lambda1": res["lambda1"], "point_t_nan": res.points["t_nan"]}
    old = save_npz(tmp_path / "old.npz", arrays, man, format="floodjax-scan", version=2)
    r2 = load_scan(old)
    assert r2.failure == {} and r2.failure_classes() == {"LEFT_VALIDITY_RANGE": 2}
    assert r2.failure_message(0) == ""
    np.testing.assert_array_equal(r2.failure_class, [FailureClass.LEFT_VALIDITY_RANGE, 0,
                                                     FailureClass.LEFT_VALIDITY_RANGE])


def test_cli_box_scan_counts_failed_points_by_class_and_marks_the_heat_map(capsys, tmp_path):
    """`floodjax scan --model box_ship` on a 2 × 1 grid (Ω = 2.4 and 3.5 at A1 = 0.8, few
    periods): the capsizing point (see the test above) is counted as "left the validity
    range", the summary names a `floodjax lyapunov` command at its own values and steps
    and gives the record's message, and the heat map is written (its failed cell painted
    by class: checked on the figure's artists through plot_scan_heatmap)."""
    from floodjax.cli import main
    from floodjax.plotting import plot_scan_heatmap

    out_dir = tmp_path / "s"
    args = ["scan", "--model", "box_ship", "--x", "Omega:2.4:3.5:2", "--y", "A1:0.8:0.8:1", "--transient", "5",
            "--align", "1", "--average", "2", "--plot", str(tmp_path / "h.png"), "--quiet", "--out", str(out_dir)]
    assert main(args + ["--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["failed_by_class"].get("LEFT_VALIDITY_RANGE", 0) >= 1
    ex = out["failed_examples"]["LEFT_VALIDITY_RANGE"]
    assert ex["command"].startswith("floodjax lyapunov --model box_ship --set Omega=2.4 --set A1=0.8 --steps-per-period")
    assert "left the model's range of validity" in ex["message"]
    assert (tmp_path / "h.png").stat().st_size > 0
    assert main(args) == 0  # resumed: the text summary
    text = capsys.readouterr().out
    assert "failed points by class: left the validity range (capsize)" in text
    assert "explain this point: floodjax lyapunov --model box_ship --set Omega=2.4" in text
    ax = plot_scan_heatmap(load_scan(out_dir))
    labels = [t.get_text() for leg in ax.figure.legends + [a.get_legend() for a in ax.figure.axes]
              if leg is not None for t in leg.get_texts()]
    assert any(lab.startswith("left the validity range (capsize): ") for lab in labels)
