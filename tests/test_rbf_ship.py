"""The RBF model of the flooded ship's own chaotic roll record (synthetic tank record:
FloodedShip at Ω = 3.5, A0 = 1.0, A1 = 0.7, roll in degrees every 0.05 s), against the
tangent-flow spectrum of the model that produced it (floodjax.lyapunov_spectrum).

The record lives in the extended phase space (u, forcing phase) of the forced flow, so
the reference for its 4-dimensional embedding is {λ1, 0, λ2, λ3} of the tangent flow
(issue 9, item 5).
"""

import numpy as np
import pytest

import floodjax as fj
from floodjax.lyapunov import LyapunovOptions
from floodjax.rbf import FitOptions, SpectrumOrbit, fit_rbf, free_run, model_spectrum, ship_roll_record


@pytest.mark.slow
def test_ship_record_free_run_and_spectrum_against_the_tangent_flow():
    """Paper's settings (n = 4, τ = 7, 200 bases, 1000 training vectors, λ = 0.01), the
    training vectors spread over 3000 samples (stride 3; see docs/rbf.md).

    - The 3000-iteration free run from the last training state is bounded: it stays
      within 15 % of the record's range beyond it.
    - Along the record (Jacobians of the network on the measured orbit), λ1 is within
      35 % of the tangent flow's, the second exponent is the zero exponent of the
      forcing phase (|λ| < 0.15·λ1), and the most negative is within 25 % of the tangent
      flow's third. Measured over six centre draws: λ1 0.226–0.246 against 0.19 1/s,
      the zero within 0.03, the last −0.44 … −0.54 against −0.51: the model's
      derivatives carry a systematic error of ~20 % on λ1 (the record resolves the
      stretching only through 1000 points), hence the tolerances.
    - Along the free run λ1 is positive (chaotic) and below twice the tangent flow's:
      the free-run spectrum of a model of this system varies with the fit (measured
      0.09–0.26 1/s over six centre draws; the flooded ship has periodic windows next
      to A1 = 0.7, e.g. at 0.705), so only chaos and the order of magnitude are asserted.
    """
    rec = ship_roll_record(8000)
    x = rec.values
    ref = fj.lyapunov_spectrum(
        fj.FloodedShip(), fj.default_params(preset="provisional", Omega=3.5, A0=1.0, A1=0.7),
        options=LyapunovOptions(n_transient=100, n_average=600, steps_per_period=10),
    )
    lam = np.asarray(ref.exponents)  # 1/s: ≈ 0.19, −0.32, −0.51, −0.57
    assert lam[0] > 0.1
    fit = fit_rbf(x, 4, 7, options=FitOptions(stride=3, refine=None, seed=1), sampling_interval=rec.sampling_interval,
                  units="deg")
    assert fit.ok
    run = free_run(fit.network, fit.last_state, 3000)
    span = np.ptp(x)
    assert run.ok and run.values.min() > x.min() - 0.15 * span and run.values.max() < x.max() + 0.15 * span

    data = model_spectrum(fit.network, orbit=SpectrumOrbit.DATA, series=x, first=fit.first_unseen, n_average=3000)
    d = data.per_second
    assert d[0] == pytest.approx(lam[0], rel=0.35)
    assert abs(d[1]) < 0.15 * lam[0]
    assert d[3] == pytest.approx(lam[2], rel=0.25)

    free = model_spectrum(fit.network, fit.last_state, n_transient=500, n_average=4000)
    f = free.per_second
    assert free.ok and 0 < f[0] < 2 * lam[0]
    assert abs(f[1]) < 0.15 * lam[0]
    assert np.sum(f) < 0
