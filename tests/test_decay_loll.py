"""Flooded decays about a loll angle (issue 12, item 5): the flooded ship with A0 = 0 has
two stable heel angles ±15.40° (the paper's still-water heel, static_equilibria) and an
unstable upright position. Released from rest it decays asymmetrically into one well;
released beyond √2·15.4° ≈ 21.8° it first swings across the upright position.

Records: the model's own decays (synthetic_decay_record: adaptive Dopri8 at rtol 1e-10,
0.05° noise, 20 Hz, 60 s, fixed seeds) from release angles on both sides of the loll
angle, with and without the water angle θ measured. The fits use the fixed-step kernel,
not the integrator that made the data."""

import math

import numpy as np
import pytest

import floodjax as fj
from floodjax.fitting import DecayFitOptions, analyse_decay, fit_decay, synthetic_decay_record
from floodjax.models.flooded_ship import static_equilibria

TRUTH = fj.default_params(preset="provisional", A0=0.0, A1=0.0)  # rho = 0.1, nu_phi = nu_theta = 0.05
START = TRUTH.replace(nu_phi=0.06, nu_theta=0.08)
OPTS = DecayFitOptions(bootstrap=0)
LOLL = max(e.phi for e in static_equilibria(TRUTH) if e.stable)


def _rec(phi_r, theta, seed=1):
    return synthetic_decay_record(fj.FloodedShip(), TRUTH, phi_r_deg=phi_r, measure_theta=theta, seed=seed, name=f"loll{phi_r:g}")


@pytest.mark.parametrize("phi_r", [8.0, 12.0, 20.0, 25.0, -10.0, -20.0, -25.0])
def test_release_at_rest_and_the_equilibrium_of_the_decay(phi_r):
    """The release at t = 0 from rest is found (kind 'start': no half cycle skipped) and
    the classic mean line tends to the loll angle of the side the decay settles on
    (±15.40°, within 0.05°: the mean-line regression with its amplitude terms; the mid-
    values scatter by ~0.02° with 0.05° noise). Releases beyond 21.8° swing across the
    upright position first: those swings are left out of the extinction analysis."""
    c = analyse_decay(_rec(phi_r, False))
    assert c.release.kind == "start" and c.release.time == 0.0 and c.release.skipped == 0
    assert abs(c.release.value_deg - phi_r) < 0.2
    settles = math.copysign(LOLL, phi_r)
    assert abs(c.equilibrium - settles) < math.radians(0.05)
    if abs(phi_r) > 21.8:
        assert c.analysis_start > 5.0 and "cross-well" in c.start_note
    else:
        assert c.analysis_start == 0.0


@pytest.mark.parametrize("phi_r, theta", [(8.0, False), (20.0, True), (-20.0, False)])
def test_fit_inside_the_well(phi_r, theta):
    """Fits from the classic analysis with ν_φ, ν_θ started 20 % and 60 % off: ν_φ within
    2 %, ν_θ within 5 % (roll only: within 10 %, it acts on the roll through the water
    coupling only), residual rms the noise (±10 %), no restart needed."""
    f = fit_decay(_rec(phi_r, theta), fj.FloodedShip(), START, options=OPTS)
    assert f.ok, f.status_line()
    assert f.estimate("nu_phi") == pytest.approx(0.05, rel=0.02)
    assert f.estimate("nu_theta") == pytest.approx(0.05, rel=0.05 if theta else 0.1)
    for v in f.residual_rms_deg.values():
        assert v == pytest.approx(0.05, rel=0.1)
    assert f.stats["restarts"] == 0


def test_fit_with_the_heeling_moment_fitted():
    """A0 fitted too (the issue's case that stopped at ν_φ = 0.79): A0 starts from the
    equilibrium of the decay (≈ 0) and ends within 0.002 s⁻² of 0 (a 0.017° shift of the
    loll angle), ν_φ within 2 %."""
    f = fit_decay(_rec(-10.0, False), fj.FloodedShip(), START, fit=("nu_phi", "nu_theta", "A0"), options=OPTS)
    assert f.ok, f.status_line()
    assert abs(f.estimate("A0")) < 2e-3
    assert f.estimate("nu_phi") == pytest.approx(0.05, rel=0.02)


@pytest.mark.slow
@pytest.mark.parametrize("phi_r, theta, fitA0", [(25.0, True, True), (-25.0, False, False)])
def test_fit_across_the_wells(phi_r, theta, fitA0):
    """Released at ±25°, the ship swings across the upright position twice before it
    settles: the fit follows the record from the release (ν_φ within 2 %, ν_θ within
    5 %, A0 within 0.002 s⁻²), with further starts where the first fit is poor (the
    roll-only −25° record: its first fit settles in the wrong well; the start from the
    part after the cross-well swings finds the right one)."""
    names = ("nu_phi", "nu_theta") + (("A0",) if fitA0 else ())
    f = fit_decay(_rec(phi_r, theta), fj.FloodedShip(), START, fit=names, options=OPTS)
    assert f.ok and not f.warnings, f.table()
    assert f.estimate("nu_phi") == pytest.approx(0.05, rel=0.02)
    assert f.estimate("nu_theta") == pytest.approx(0.05, rel=0.05)
    if fitA0:
        assert abs(f.estimate("A0")) < 2e-3
    assert f.residual_rms_deg[f"loll{phi_r:g}:phi"] == pytest.approx(0.05, rel=0.1)


def test_bistable_model_on_an_upright_record_names_the_cause():
    """An upright record (the flooded ship with ρ = 0 *and a stable upright*, γ2 > 0)
    fitted with the default bistable restoring moment: the error names the bistable
    restoring moment (not A0, which is already 0) and the remedies."""
    upright = TRUTH.replace(rho=0.0, gamma2=-TRUTH.gamma2)
    rec = synthetic_decay_record(fj.FloodedShip(), upright, phi_r_deg=8.0, seed=3, name="upright")
    with pytest.raises(ValueError, match=r"bistable .*A0 = 0 is already set.*--model roll"):
        fit_decay(rec, fj.FloodedShip(), TRUTH.replace(rho=0.0), options=OPTS)
    c = analyse_decay(rec)
    assert abs(c.equilibrium) < math.radians(0.05) and np.isfinite(c.zeta)
