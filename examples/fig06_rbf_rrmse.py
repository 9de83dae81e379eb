"""Fig. 6 of Murashige, Yamada & Aihara (2000): the relative root-mean-square error
(RRMSE) of the RBF network's prediction against the horizon, with a local-linear
predictor (Farmer & Sidorowich 1987) on the same plot, averaged over many starting
points of the record that the fit never saw.

RRMSE(m) = sqrt(mean over starts of (prediction − truth)² at m iterations) / std of the
record segment: 1 is the error of predicting the mean. The horizon of useful prediction
is where it reaches 0.5. The paper: "an appropriate predictor ... of about 200 steps".

Same network and SYNTHETIC record as examples/fig05_rbf_free_run.py.

Run: ``PYTHONPATH=. python examples/fig06_rbf_rrmse.py`` (FLOODJAX_QUICK=1 for a smoke
run; the figure goes to $FLOODJAX_OUT, default ./out).
"""

import os
from pathlib import Path

from floodjax.rbf import FitOptions, LocalLinearPredictor, RefineOptions, fit_rbf, paper, rrmse_curve, ship_roll_record
from floodjax.plotting.rbf import plot_rrmse
from floodjax.plotting.style import use_agg_if_headless

QUICK = bool(os.environ.get("FLOODJAX_QUICK"))
OUT = Path(os.environ.get("FLOODJAX_OUT", "out"))
LEVEL = 0.5


def record():
    """The roll record (degrees, Δt = 0.05 s): the synthetic tank record."""
    return ship_roll_record(5000 if QUICK else 12000)


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    rec = record()
    x = rec.values
    opts = FitOptions(n_centres=paper.N_CENTRES, n_train=paper.N_TRAIN, smoothing=paper.SMOOTHING, stride=3,
                      refine=RefineOptions(max_steps=60 if QUICK else 300))
    fit = fit_rbf(x, paper.DIM, paper.LAG, options=opts, sampling_interval=rec.sampling_interval, units=rec.units)
    steps = 100 if QUICK else 400
    starts = 50 if QUICK else 400
    net = rrmse_curve(fit.network, x, max_steps=steps, n_starts=starts, first=fit.first_unseen, level=LEVEL)
    ll = LocalLinearPredictor.from_series(x, paper.DIM, paper.LAG, horizon=fit.network.horizon, rows=fit.train_rows,
                                          stride=opts.stride)
    base = rrmse_curve(ll, x, max_steps=steps, n_starts=starts, first=fit.first_unseen, level=LEVEL,
                       sampling_interval=rec.sampling_interval)

    use_agg_if_headless()
    ax = plot_rrmse([net, base], x_units="samples",
                    title=f"Fig. 6: RRMSE of the prediction ({net.n_starts} starts, unseen data)\n{rec.name}")
    path = OUT / "fig06_rbf_rrmse.png"
    ax.figure.tight_layout()
    ax.figure.savefig(path, dpi=130)
    print(f"Fig. 6 written to {path}  ({rec.description})")
    for c in (net, base):
        s = c.summary()
        cross = "not reached" if s["crossing_step"] is None else \
            f"{s['crossing_samples']:.0f} steps = {s['crossing_seconds']:.1f} s"
        print(f"  {c.label:24s} one-step RRMSE {s['one_step_rrmse']:.3g}; reaches {LEVEL} after {cross}")
    print(f"  paper: useful for about {paper.USEFUL_PREDICTION_STEPS} steps (one step = one sample here)")
    return net, base


if __name__ == "__main__":
    main()
