"""The RBF model of the flooded ship's own chaotic roll record (the synthetic tank record:
FloodedShip with its provisional coefficients at Ω = 3.5, A0 = 1.0, A1 = 0.7, roll in
degrees every 0.05 s; floodjax.rbf.ship_record), against the record's own spectrum
(Sano–Sawada, floodjax.timeseries) and the tangent-flow spectrum of the model that
produced it (floodjax.lyapunov_spectrum).

The record lives in the extended phase space (u, forcing phase) of the forced flow, so
the reference for its 4-dimensional embedding is {λ1, 0, λ2, λ3} of the tangent flow
(issue 9, item 5).
"""

import numpy as np
import pytest

from floodjax.rbf import FitOptions, FreeRunSelection, SpectrumOrbit, compare_spectra, fit_rbf, free_run, \
    model_spectrum, ship_record


@pytest.mark.slow
def test_ship_record_free_run_and_the_three_spectra():
    """Paper's sizes (n = 4, τ = 7, 200 bases, 1000 training vectors spread over 3000
    samples, stride 3), λ and B on floodjax's grid, the network chosen by its free run
    (FreeRunSelection, 4000 iterations per candidate), no refinement (to keep the test
    short; docs/rbf.md has the refined ensemble).

    - The 3000-iteration free run from the last training state is bounded: within 15 %
      of the record's range beyond it.
    - Tangent flow (300 forcing periods averaged; λ1 ≈ 0.18–0.19 1/s): the reference
      {λ1, 0, λ2, λ3} has its exact zero.
    - Data (Sano–Sawada, k = 35, the paper's): λ1 within 35 % of the flow's (measured
      0.227 against 0.183 1/s: local linear fits of 8000 noise-free samples
      overestimate it by ~25 %), the most negative within 25 % of the flow's λ3.
    - The network along the record (its Jacobians on the measured orbit, Gençay &
      Dechert 1992): λ1 within 35 % of the flow's, the second exponent the zero of the
      forcing phase (|λ| < 0.2 λ1 of the flow; measured −0.03 1/s for this fit, and
      within 0.03 over six centre draws), the last within 25 % of the flow's.
    - The network's free run (Fig. 7): chaotic, λ1 between half and twice the flow's
      and within a factor 2 of the data's: over 16 fits with this rule λ1 ranged
      0.06–0.28 1/s (docs/rbf.md, "Robustness of the free run"), so only the order of
      magnitude is asserted, and the sum of the exponents is negative (dissipative).
    """
    rec = ship_record(8000)
    fit = fit_rbf(rec, 4, 7, options=FitOptions(stride=3, refine=None, seed=1,
                                                selection=FreeRunSelection(n_steps=4000)))
    assert fit.ok and fit.selection.ok and rec.synthetic
    x = rec.values
    run = free_run(fit.network, fit.last_state, 3000)
    span = np.ptp(x)
    assert run.ok and run.values.min() > x.min() - 0.15 * span and run.values.max() < x.max() + 0.15 * span

    cmp = compare_spectra(fit, rec, n_transient=500, n_average=4000, flow_transient=100, flow_average=300)
    sec = cmp.per_second()
    flow, data, model = sec["flow"], sec["data"], sec["model"]
    assert cmp.flow is not None and flow[1] == 0.0 and 0.15 < flow[0] < 0.22
    assert data[0] == pytest.approx(flow[0], rel=0.35) and data[3] == pytest.approx(flow[3], rel=0.25)

    along = model_spectrum(fit.network, orbit=SpectrumOrbit.DATA, series=x, first=fit.first_unseen, n_average=3000)
    d = along.per_second
    assert d[0] == pytest.approx(flow[0], rel=0.35)
    assert abs(d[1]) < 0.2 * flow[0]
    assert d[3] == pytest.approx(flow[3], rel=0.25)

    assert cmp.model.ok and 0.5 * flow[0] < model[0] < 2 * flow[0] and 0.5 * data[0] < model[0] < 2 * data[0]
    assert abs(model[1]) < 0.2 * flow[0] and np.sum(model) < 0
    assert cmp.summary()["per_second"]["flow"][1] == 0.0
