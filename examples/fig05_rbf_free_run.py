"""Fig. 5 of Murashige, Yamada & Aihara (2000): the free-run attractor of a Gaussian RBF
network fitted to the roll record, beside the reconstructed attractor of the record
(Fig. 2), in the delay coordinates (X(t), X(t + τ), X(t + 2τ)), n = 4, τ = 7, degrees.

The paper's settings: 200 bases, 1000 training points, trade-off parameter 0.01, 3000
free-run iterations from the last training state. The record is floodjax's SYNTHETIC
stand-in for the (unpublished) tank record: the FloodedShip at Ω = 3.5, A0 = 1.0,
A1 = 0.7, roll every 0.05 s (`record()` below: the one place to point at another
record). The 1000 training vectors are spread over 3000 samples (stride 3, see
docs/rbf.md); one iteration is one sample (the network predicts one sample ahead, the
state is the delay history).

Run: ``PYTHONPATH=. python examples/fig05_rbf_free_run.py`` (FLOODJAX_QUICK=1 for a smoke
run; the figure goes to $FLOODJAX_OUT, default ./out).
"""

import os
from pathlib import Path

import numpy as np

from floodjax.rbf import FitOptions, RefineOptions, fit_rbf, free_run, paper, ship_roll_record
from floodjax.plotting.rbf import plot_free_run
from floodjax.plotting.style import use_agg_if_headless

QUICK = bool(os.environ.get("FLOODJAX_QUICK"))
OUT = Path(os.environ.get("FLOODJAX_OUT", "out"))


def record():
    """The roll record (degrees, Δt = 0.05 s): the synthetic tank record."""
    return ship_roll_record(5000 if QUICK else 12000)


def fit_paper_network(rec):
    opts = FitOptions(n_centres=paper.N_CENTRES, n_train=paper.N_TRAIN, smoothing=paper.SMOOTHING, stride=3,
                      refine=RefineOptions(max_steps=60 if QUICK else 300))
    return fit_rbf(rec.values, paper.DIM, paper.LAG, options=opts, sampling_interval=rec.sampling_interval,
                   units=rec.units)


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    rec = record()
    fit = fit_paper_network(rec)
    run = free_run(fit.network, fit.last_state, paper.FREE_RUN)

    use_agg_if_headless()
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(12.0, 5.4))
    ax1 = fig.add_subplot(1, 2, 1, projection="3d")
    ax2 = fig.add_subplot(1, 2, 2, projection="3d")
    train = rec.values[: fit.last_sample + 1]
    from floodjax.timeseries import delay_embed

    D = np.asarray(delay_embed(train, 3, paper.LAG))
    ax1.plot(D[:, 0], D[:, 1], D[:, 2], lw=0.3, color="0.3")
    ax1.set_title(f"Fig. 2: reconstructed attractor (n = {paper.DIM}, τ = {paper.LAG})\n{rec.name}", fontsize=9)
    for a in (ax1,):
        a.set_xlabel("X(t) [deg]")
        a.set_ylabel("X(t+τ) [deg]")
        a.set_zlabel("X(t+2τ) [deg]")
    plot_free_run(run, ax=ax2, title=f"Fig. 5: free run of the RBF network, {paper.FREE_RUN} iterations\n"
                  f"{paper.N_CENTRES} bases, {paper.N_TRAIN} training data, λ = {paper.SMOOTHING}")
    path = OUT / "fig05_rbf_free_run.png"
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    cf, rf = fit.closed_form, fit.refined
    print(f"Fig. 5 written to {path}  ({rec.description})")
    print(f"  settings (paper = floodjax): n = {paper.DIM}, τ = {paper.LAG}, {paper.N_CENTRES} bases, {paper.N_TRAIN} "
          f"training data, λ = {paper.SMOOTHING}, {paper.FREE_RUN} free-run iterations")
    print(f"  closed form: one-step RRMSE validation {cf.validation_rrmse:.3g}, B = {cf.width:.3g} (standardised), "
          f"{cf.network.width_in_units:.3g} 1/deg²")
    print(f"  refined:     one-step RRMSE validation {rf.validation_rrmse:.3g} ({fit.refine_steps} Adam steps); "
          f"used: {fit.used.stage.value}")
    s = run.summary()
    print(f"  free run {s['status']}: range {s['min']:.1f} … {s['max']:.1f} deg (record {rec.values.min():.1f} … "
          f"{rec.values.max():.1f} deg), std {s['std']:.2f} deg (record {rec.values.std():.2f})")
    print("  paper: the free-run attractor 'is quite similar to the original reconstructed attractor' (no number)")
    return fit, run


if __name__ == "__main__":
    main()
