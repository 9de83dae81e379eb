"""Fig. 7 of Murashige, Yamada & Aihara (2000): the Lyapunov spectrum of the fitted RBF
network (Jacobians from jax.jacfwd, QR by floodjax's shared accumulator), its convergence
and its Lyapunov (Kaplan–Yorke) dimension, beside the spectrum of the same record from the
data (Sano–Sawada, the same n = 4, τ = 7, k = 35: floodjax.timeseries) and the tangent-flow
spectrum of the model that produced the SYNTHETIC record ({λ1, 0, λ2, λ3}: the record's
embedding lives in the extended phase space with the forcing phase), all per sample and
per second (floodjax.rbf.compare_spectra), with the paper's model (Fig. 7) and data
(Fig. 4) values beside them. In full mode also the spread over an ensemble of networks
(centre draws and training windows), with floodjax's default rule (λ and B by validation,
refined) and with the first pass's (λ = 0.01 fixed), whose free runs were chaotic half as
often (docs/rbf.md, "Robustness of the free run").

Same network and record as examples/fig05_rbf_free_run.py.

Run: ``PYTHONPATH=. python examples/fig07_rbf_spectrum.py`` (FLOODJAX_QUICK=1 for a smoke
run; the figure goes to $FLOODJAX_OUT, default ./out).
"""

import os
from pathlib import Path

import numpy as np

from floodjax.rbf import (FitOptions, RefineOptions, SpectrumOrbit, compare_spectra, ensemble_spectrum, fit_rbf,
                          model_spectrum, paper, ship_record)
from floodjax.plotting.rbf import plot_rbf_spectrum
from floodjax.plotting.style import use_agg_if_headless

QUICK = bool(os.environ.get("FLOODJAX_QUICK"))
OUT = Path(os.environ.get("FLOODJAX_OUT", "out"))


def record():
    """The roll record (degrees, Δt = 0.05 s): the synthetic tank record."""
    return ship_record(5000 if QUICK else 12000)


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    rec = record()
    x, dt = rec.values, rec.dt
    opts = FitOptions(n_centres=paper.N_CENTRES, n_train=paper.N_TRAIN, stride=3,
                      refine=RefineOptions(max_steps=60 if QUICK else 300))
    fit = fit_rbf(rec, paper.DIM, paper.LAG, options=opts)
    n_avg = 2000 if QUICK else 20000
    n_tr = 500 if QUICK else 2000
    spec = model_spectrum(fit.network, fit.last_state, n_transient=n_tr, n_average=n_avg)
    along = model_spectrum(fit.network, orbit=SpectrumOrbit.DATA, series=x, first=fit.first_unseen,
                           n_average=n_avg)
    # the network's, the record's (Sano–Sawada, same n, τ, k = 35) and the tangent flow's spectra
    cmp = compare_spectra(fit, rec, model=spec, flow_transient=50 if QUICK else 200,
                          flow_average=150 if QUICK else 1000)
    ps, psec, dims = cmp.per_sample(), cmp.per_second(), cmp.dimensions()

    use_agg_if_headless()
    ax = plot_rbf_spectrum(spec, units="per_second",
                           references=[("data (Sano–Sawada)", psec["data"]),
                                       ("tangent flow {λ1, 0, λ2, λ3}", psec["flow"])],
                           title="Fig. 7: Lyapunov spectrum of the RBF network (free run)\n" + rec.label)
    path = OUT / "fig07_rbf_spectrum.png"
    ax.figure.tight_layout()
    ax.figure.savefig(path, dpi=130)
    print(f"Fig. 7 written to {path}  ({rec.describe()})")
    print(f"  network used: {fit.used.stage.value}, λ = {fit.used.smoothing:g}, one-step validation RRMSE "
          f"{fit.used.validation_rrmse:.3g}" + ("" if fit.selection is None else
          f", free-run attractor mismatch {fit.selection.chosen_mismatch:.3g}"))
    for units, d in (("per sample (Δt = 0.05 s)", ps), ("per second", psec)):
        print(f"  {units:26s} network      network      data         tangent flow  paper model  paper data")
        print(f"  {'':26s} free run     along data   Sano–Sawada  {{λ1,0,λ2,λ3}} (Fig. 7)     (Fig. 4)")
        scale = 1.0 if d is ps else 1.0 / dt
        for i in range(4):
            print(f"    λ{i + 1}{'':22s} {d['model'][i]: .5f}    {along.per_sample[i] * scale: .5f}    "
                  f"{d['data'][i]: .5f}    {d['flow'][i]: .5f}     {d['paper_model'][i]: .5f}     "
                  f"{d['paper_data'][i]: .5f}")
    print(f"    Lyapunov dimension{'':8s} {dims['model']:.3f}       {along.kaplan_yorke_dimension:.3f}       "
          f"{dims['data']:.3f}       {dims['flow']:.3f}        {dims['paper_model']:.2f}         {dims['paper_data']:.2f}")
    print("  (the paper's values are for its tank record, not for this synthetic one; per second with its 0.05 s)")
    print(f"  convergence (change over the last half): {np.round(np.asarray(spec.spectrum.convergence()), 5).tolist()}")
    ens = None
    if not QUICK:
        starts = [0, 1000, 2000, 3000, 0, 1000, 2000, 3000]
        common = dict(seeds=range(8), starts=starts, sampling_interval=dt)
        ens = ensemble_spectrum(x, paper.DIM, paper.LAG, options=opts, n_transient=2000, n_average=10000, **common)
        first = opts.replace(smoothing=paper.SMOOTHING)
        ens_fp = ensemble_spectrum(x, paper.DIM, paper.LAG, options=first, n_transient=2000, n_average=10000,
                                   **common)
        ens_data = ensemble_spectrum(x, paper.DIM, paper.LAG, options=opts, orbit=SpectrumOrbit.DATA,
                                     n_average=4000, **common)
        print(f"  ensembles of {ens.n_members} networks (centre seeds 0–7, training windows at 0/50/100/150 s), "
              "median (range) in 1/s:")
        rows = (("λ by validation, free run", ens), ("first pass (λ = 0.01), free run", ens_fp),
                ("λ by validation, along the record", ens_data))
        for label, e in rows:
            st = e.stats("per_second")
            cells = "  ".join(f"{st['median'][i]: .3f} ({st['min'][i]: .3f} … {st['max'][i]: .3f})" for i in range(4))
            extra = f", {e.chaotic_fraction:.0%} chaotic" if e is not ens_data else ""
            print(f"    {label:38s} {cells}{extra}")
        ens = (ens, ens_fp, ens_data)
    return spec, along, cmp, ens


if __name__ == "__main__":
    main()
