"""Fig. 13 of Murashige, Yamada & Aihara (2000): a chaotic attractor of the flooded-ship
model in delay coordinates (φ(t), φ(t + τ), φ(t + 2τ)), τ = ¼·2π/Ω, in degrees.

The paper shows it at A1 = 0.6 (Ω = 3.5, A0 = 1.0). floodjax's default (calibrated)
coefficients are chaotic there too: λ1 ≈ 0.12 1/s and a Kaplan–Yorke dimension ≈ 1.5 of
the stroboscopic map (2.5 of the flow, counting the time direction); docs/calibration.md.
(With the provisional coefficients A1 = 0.6 is a periodic window; they are chaotic at
A1 = 0.70, λ1 ≈ 0.18 1/s.)

Run: ``PYTHONPATH=. python examples/fig13_chaotic_attractor.py`` (FLOODJAX_QUICK=1 for a
smoke run; the figure goes to $FLOODJAX_OUT, default ./out).
"""

import os
from pathlib import Path

import numpy as np

import floodjax as fj
from floodjax.lyapunov import LyapunovOptions, lyapunov_spectrum
from floodjax.plotting.lyapunov import plot_delay_attractor
from floodjax.plotting.style import use_agg_if_headless

QUICK = bool(os.environ.get("FLOODJAX_QUICK"))
OUT = Path(os.environ.get("FLOODJAX_OUT", "out"))
A1_CHAOTIC = 0.60
SAMPLES_PER_PERIOD = 40  # so τ = T/4 is 10 samples


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    model = fj.FloodedShip()
    params = fj.default_params(Omega=3.5, A0=1.0, A1=A1_CHAOTIC)
    spec = lyapunov_spectrum(model, params, options=LyapunovOptions(n_transient=50 if QUICK else 300,
                                                                     n_average=50 if QUICK else 2000))
    n_periods = 20 if QUICK else 400
    T = 2 * np.pi / float(params.Omega)
    t0 = 0.0
    ts = t0 + np.arange(n_periods * SAMPLES_PER_PERIOD + 1) * (T / SAMPLES_PER_PERIOD)
    traj = fj.simulate(model, params, spec.state, t1=float(ts[-1]), t0=t0, ts=ts)
    phi_deg = np.asarray(traj.degrees("phi"))
    lag = SAMPLES_PER_PERIOD // 4

    use_agg_if_headless()
    ax = plot_delay_attractor(phi_deg, lag, title=f"Fig. 13: chaotic attractor, A1 = {A1_CHAOTIC}, Ω = 3.5, A0 = 1.0\n"
                              f"delay coordinates, τ = ¼·2π/Ω;  λ1 = {float(spec.exponents[0]):.3f} 1/s")
    path = OUT / "fig13_chaotic_attractor.png"
    ax.figure.tight_layout()
    ax.figure.savefig(path, dpi=130)
    print(f"Fig. 13 written to {path}")
    print(f"  A1 = {A1_CHAOTIC}: exponents {np.round(np.asarray(spec.exponents), 4).tolist()} 1/s, "
          f"Kaplan–Yorke dimension {spec.kaplan_yorke_dimension():.3f} (stroboscopic map)")
    print(f"  φ range {phi_deg.min():.1f} … {phi_deg.max():.1f} deg over {n_periods} periods")
    return spec, phi_deg


if __name__ == "__main__":
    main()
