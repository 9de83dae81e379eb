"""Roll response of the flooded ship in regular beam waves, and its phase portrait.

Ω = 3.5 rad/s, A0 = 1.0 s⁻², A1 = 0.3 s⁻² (default model): the ship starts at its static
heel, the transient dies out, and the steady response is compared with the period-1
solution found by Newton's method on the Poincaré map. Writes ``roll_response.png``.

Run: ``python examples/roll_response.py`` (``FLOODJAX_QUICK=1`` for a short run).
"""

import os
from pathlib import Path

import numpy as np

import floodjax as fj
from floodjax.plotting import plot_phase_portrait, plot_time_series, use_agg_if_headless

QUICK = bool(os.environ.get("FLOODJAX_QUICK"))
OUT = Path(os.environ.get("FLOODJAX_OUT", "out"))


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    model, p = fj.FloodedShip(), fj.default_params(A1=0.3)
    n_trans = 30 if QUICK else 150
    start = model.rest_state(p)  # at rest at the static heel
    # transient from the static heel, then 6 periods of the steady response
    ts, strobe, st = fj.stroboscopic_samples(model, p, start, n_transient=n_trans, n_samples=8)
    steady = fj.simulate(model, p, strobe[0], t0=float(ts[0]), n_periods=6, n_save=1201, throw=True)
    orbit = fj.find_periodic_orbit(model, p, strobe[-1], throw=True)
    print("period-1 solution at the section t0 = 0:")
    for k, v in orbit.summary()["state"].items():
        print(f"  {k:>20s} {v: .5f}")
    print("  multipliers |mu|:", np.round(np.abs(np.asarray(orbit.multipliers)), 6), " type", orbit.type())
    print("  distance of the stroboscopic samples from it [rad]:",
          f"{float(np.max(np.abs(np.asarray(strobe[-1]) - np.asarray(orbit.state)))):.2e}")
    amp = 0.5 * (np.nanmax(steady.degrees("phi")) - np.nanmin(steady.degrees("phi")))
    print(f"  roll amplitude {amp:.2f} deg about a mean heel of {float(np.nanmean(steady.degrees('phi'))):.2f} deg")

    use_agg_if_headless()
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2), gridspec_kw={"width_ratios": [1.6, 1]})
    plot_time_series(steady, ("phi", "theta"), ax=a1)
    plot_phase_portrait(steady, "phi", "phi_dot", ax=a2, points=strobe)
    fig.suptitle("steady roll response, Ω = 3.5 rad/s, A0 = 1.0, A1 = 0.3 s⁻² (calibrated coefficients)")
    fig.tight_layout()
    fig.savefig(OUT / "roll_response.png", dpi=130)
    print(f"figure: {OUT / 'roll_response.png'}")


if __name__ == "__main__":
    main()
