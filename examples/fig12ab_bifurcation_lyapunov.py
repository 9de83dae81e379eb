"""Figs. 12a and 12b of Murashige, Yamada & Aihara (2000): the brute-force stroboscopic
bifurcation diagram of the roll angle and the Lyapunov exponents, with A1 swept from 0
to 0.8 at Ω = 3.5 rad/s, A0 = 1.0 (ρ = 0.1, ν_φ = ν_θ = 0.05), upward and downward.

Each A1 starts from the state the previous one ended in, so the hysteresis of the
period-1 response shows (the two sweeps differ at small A1). The exponents are computed
along both sweeps from the states they reached.

With floodjax's default coefficients (σ²α0, α2, c1, c2 are not published; floodjax
calibrates them to Fig. 12c, docs/calibration.md): hysteresis of the period-1 response for
A1 ≈ 0.046–0.131 (paper: 0.03–0.14), a torus (λ1 ≈ 0) after the Neimark–Sacker point at
A1 = 0.371 (paper: 0.37) up to A1 ≈ 0.56 with a periodic window near 0.46, chaos at
A1 ≈ 0.60–0.62 (λ1 ≈ 0.12–0.18 1/s) and 0.78–0.80, periodic windows and tori between
(the paper finds chaos over most of A1 > 0.37).

Run: ``PYTHONPATH=. python examples/fig12ab_bifurcation_lyapunov.py`` (FLOODJAX_QUICK=1
for a smoke run; figures go to $FLOODJAX_OUT, default ./out).
"""

import os
from pathlib import Path

import numpy as np

import floodjax as fj
from floodjax.lyapunov import LyapunovOptions
from floodjax.plotting.lyapunov import plot_bifurcation_diagram, plot_exponents
from floodjax.plotting.style import use_agg_if_headless
from floodjax.sweep import SweepDirection, SweepOptions, brute_force_sweep, sweep_lyapunov

QUICK = bool(os.environ.get("FLOODJAX_QUICK"))
OUT = Path(os.environ.get("FLOODJAX_OUT", "out"))


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    model = fj.FloodedShip()
    params = fj.default_params(Omega=3.5, A0=1.0)
    n_values = 9 if QUICK else 161
    values = np.linspace(0.0, 0.8, n_values)
    sweep = brute_force_sweep(model, params, "A1", values,
                              options=SweepOptions(directions=(SweepDirection.UP, SweepDirection.DOWN),
                                                   n_transient=20 if QUICK else 150, n_samples=31))
    opts = LyapunovOptions(n_transient=0, n_align=10, n_average=30 if QUICK else 500)
    lyap = sweep_lyapunov(model, sweep, options=opts)

    use_agg_if_headless()
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(2, 1, figsize=(8, 8), sharex=True)
    plot_bifurcation_diagram(sweep, "phi", ax=a, title="Fig. 12a: stroboscopic φ(t0 + k·2π/Ω), k = 0…30")
    plot_exponents(values, lyap, parameter="A1", sweep_labels=["A1 increasing", "A1 decreasing"], ax=b,
                   title="Fig. 12b: Lyapunov exponents")
    fig.suptitle("flooded ship, Ω = 3.5 rad/s, A0 = 1.0 s⁻² (calibrated coefficients)")
    fig.tight_layout()
    path = OUT / "fig12ab_bifurcation_lyapunov.png"
    fig.savefig(path, dpi=130)

    lam1 = np.asarray(lyap.exponents[0, :, 0])
    chaotic = values[lam1 > 0.01]
    phi = sweep.component("phi")
    period1 = (np.ptp(phi, axis=2) < 0.05).all(axis=0)  # both sweeps on a period-1 response
    hyst = values[period1 & (np.abs(phi[0, :, 0] - phi[1, :, 0]) > 1.0)]
    print(f"Fig. 12a/b written to {path}")
    print(f"  hysteresis (two different period-1 responses, > 1 deg apart) at A1 = {np.round(hyst, 3).tolist()}")
    if chaotic.size:
        print(f"  λ1 > 0.01 1/s (chaos) on the increasing sweep from A1 = {chaotic.min():.3f}; "
              f"max λ1 = {np.nanmax(lam1):.3f} 1/s")
    else:
        print("  no chaotic value on the increasing sweep")
    return sweep, lyap


if __name__ == "__main__":
    main()
