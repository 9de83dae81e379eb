"""Fig. 7 of Murashige, Yamada & Aihara (2000): the Lyapunov spectrum of the fitted RBF
network (Jacobians from jax.jacfwd, QR by floodjax's shared accumulator), its convergence
and its Lyapunov (Kaplan–Yorke) dimension, printed beside the paper's model (Fig. 7)
and data (Fig. 4) spectra, per sample; and, per second, beside the tangent-flow
spectrum of the model that produced the SYNTHETIC record ({λ1, 0, λ2, λ3}: the record's
embedding lives in the extended phase space with the forcing phase). In full mode also
the spread over an ensemble of networks (centre draws and training windows).

Same network and record as examples/fig05_rbf_free_run.py.

Run: ``PYTHONPATH=. python examples/fig07_rbf_spectrum.py`` (FLOODJAX_QUICK=1 for a smoke
run; the figure goes to $FLOODJAX_OUT, default ./out).
"""

import os
from pathlib import Path

import numpy as np

import floodjax as fj
from floodjax.lyapunov import LyapunovOptions
from floodjax.rbf import (FitOptions, RefineOptions, SpectrumOrbit, ensemble_spectrum, fit_rbf, model_spectrum, paper,
                          ship_roll_record)
from floodjax.plotting.rbf import plot_rbf_spectrum
from floodjax.plotting.style import use_agg_if_headless

QUICK = bool(os.environ.get("FLOODJAX_QUICK"))
OUT = Path(os.environ.get("FLOODJAX_OUT", "out"))


def record():
    """The roll record (degrees, Δt = 0.05 s): the synthetic tank record."""
    return ship_roll_record(5000 if QUICK else 12000)


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    rec = record()
    x, dt = rec.values, rec.sampling_interval
    opts = FitOptions(n_centres=paper.N_CENTRES, n_train=paper.N_TRAIN, smoothing=paper.SMOOTHING, stride=3,
                      refine=RefineOptions(max_steps=60 if QUICK else 300))
    fit = fit_rbf(x, paper.DIM, paper.LAG, options=opts, sampling_interval=dt, units=rec.units)
    n_avg = 2000 if QUICK else 20000
    n_tr = 500 if QUICK else 2000
    spec = model_spectrum(fit.network, fit.last_state, n_transient=n_tr, n_average=n_avg)
    along = model_spectrum(fit.network, orbit=SpectrumOrbit.DATA, series=x, first=fit.first_unseen,
                           n_average=n_avg)
    other = fit.closed_form if fit.used is fit.refined else fit.refined
    spec_other = model_spectrum(other.network, fit.last_state, n_transient=n_tr, n_average=n_avg)
    flow = fj.lyapunov_spectrum(fj.FloodedShip(), fj.default_params(Omega=3.5, A0=1.0, A1=0.7),
                                options=LyapunovOptions(n_transient=50 if QUICK else 300,
                                                        n_average=100 if QUICK else 2000))
    lam = np.asarray(flow.exponents)
    ref = np.array([lam[0], 0.0, lam[1], lam[2]])  # 1/s, for the 4-d embedding of the forced flow

    use_agg_if_headless()
    ax = plot_rbf_spectrum(spec, units="per_second", reference=ref, reference_label="tangent flow {λ1, 0, λ2, λ3}",
                           title="Fig. 7: Lyapunov spectrum of the RBF network (free run)\n" + rec.name)
    path = OUT / "fig07_rbf_spectrum.png"
    ax.figure.tight_layout()
    ax.figure.savefig(path, dpi=130)
    print(f"Fig. 7 written to {path}  ({rec.description})")
    print("  per sample (Δt = 0.05 s)   floodjax free run   floodjax along data   paper model (Fig. 7)   paper data (Fig. 4)")
    for i in range(4):
        print(f"    λ{i + 1}                      {spec.per_sample[i]: .5f}            {along.per_sample[i]: .5f}"
              f"              {paper.MODEL_SPECTRUM[i]: .5f}               {paper.DATA_SPECTRUM[i]: .5f}")
    print(f"    Lyapunov dimension          {spec.kaplan_yorke_dimension:.3f}              "
          f"{along.kaplan_yorke_dimension:.3f}                {paper.MODEL_DIMENSION:.2f}                  "
          f"{paper.DATA_DIMENSION:.2f}")
    print("  per second                 floodjax free run   floodjax along data   tangent flow of the synthetic model")
    for i in range(4):
        print(f"    λ{i + 1}                      {spec.per_second[i]: .4f}             {along.per_second[i]: .4f}"
              f"                {ref[i]: .4f}")
    print(f"  convergence (change over the last half): {np.round(np.asarray(spec.spectrum.convergence()), 5).tolist()}")
    print(f"  the {fit.used.stage.value} network is used (smaller one-step validation error "
          f"{fit.used.validation_rrmse:.3g}); the {other.stage.value} one ({other.validation_rrmse:.3g}) gives along its "
          f"free run {np.round(spec_other.per_second, 4).tolist()} 1/s, D_L {spec_other.kaplan_yorke_dimension:.2f}")
    ens = None
    if not QUICK:
        starts = [0, 1000, 2000, 3000, 0, 1000, 2000, 3000]
        common = dict(seeds=range(8), starts=starts, sampling_interval=dt)
        ens = ensemble_spectrum(x, paper.DIM, paper.LAG, options=opts, n_transient=2000, n_average=10000, **common)
        closed = opts.replace(refine=None)
        ens_cf = ensemble_spectrum(x, paper.DIM, paper.LAG, options=closed, n_transient=2000, n_average=10000, **common)
        ens_data = ensemble_spectrum(x, paper.DIM, paper.LAG, options=closed, orbit=SpectrumOrbit.DATA, n_average=4000,
                                     **common)
        print(f"  ensembles of {ens.n_members} networks (centre seeds 0–7, training windows at 0/50/100/150 s), "
              "median (range) in 1/s:")
        rows = (("refined, free run", ens), ("closed form, free run", ens_cf), ("closed form, along the record", ens_data))
        for label, e in rows:
            st = e.stats("per_second")
            cells = "  ".join(f"{st['median'][i]: .3f} ({st['min'][i]: .3f} … {st['max'][i]: .3f})" for i in range(4))
            extra = f", {e.chaotic_fraction:.0%} chaotic" if e is not ens_data else ""
            print(f"    {label:30s} {cells}{extra}")
        ens = (ens, ens_cf, ens_data)
    return spec, along, ens


if __name__ == "__main__":
    main()
