"""Fig. 10 of Murashige, Yamada & Aihara (2000): two-parameter bifurcation diagram of the
period-1 and period-2 solutions in the (Ω, A1) plane at A0 = 0 (ρ = 0.1, ν = 0.05), (a) the
whole plane and (b) enlarged near Ω = 5.

At A0 = 0 the flooded ship is symmetric under (φ, θ, φ̇, θ̇, t) → (−φ, −θ, −φ̇, −θ̇,
t + π/Ω). floodjax then continues with the half-period map Q (T = Q∘Q): the heeled
(asymmetric) period-1 solutions are period-2 points of Q, the symmetric ones fixed points
of Q, whose period doubling is the symmetry-breaking pitchfork of T.

The paper: period-1 and period-2 solutions coexist in (Ω, A1) ≈ (4.0–5.0, 0.05–0.4),
bounded by G², I², H²; point 'a' of Fig. 10b, near Ω = 5, is a codimension-two point
where saddle-node and period-doubling curves meet (see Fig. 14). With floodjax's default
coefficients (calibrated to Fig. 12c, docs/calibration.md) the example finds, among its
codimension-two points, the generalized period doubling on I¹ at Ω ≈ 5.16, A1 ≈ 0.074
where a G² curve starts — the analogue of the paper's point 'a' — and brute-force sweeps
find coexisting period-1 and period-2 attractors at Ω = 4.75–5.0 for A1 ≈ 0.02–0.44
(docs/calibration.md).

Run:  PYTHONPATH=. python examples/fig10_two_parameter_A0_0.py   (FLOODJAX_QUICK=1)
Figure: $FLOODJAX_OUT (default ./out)/fig10_two_parameter_A0_0.png
"""

import os
from pathlib import Path

import numpy as np

import floodjax as fj
from floodjax.continuation import (
    BifurcationKind,
    ContinuationOptions,
    Seed,
    bifurcation_set,
    enable_compilation_cache,
    half_period_map,
)

QUICK = bool(os.environ.get("FLOODJAX_QUICK"))
OUT = Path(os.environ.get("FLOODJAX_OUT", "out"))


def compute(quick=QUICK):
    params = fj.default_params(A0=0.0, A1=0.0)
    heel = max((e for e in fj.static_equilibria(params) if e.stable), key=lambda e: e.phi)  # 15.4 deg
    Q = half_period_map(fj.FloodedShip())
    omegas = (5.0,) if quick else (2.5, 3.5, 5.0)
    seeds = [Seed(w, np.array([heel.phi, 0.0, 0.0, 0.0]), period=2) for w in omegas]  # asymmetric period 1
    seeds += [Seed(w, np.zeros(4), period=1) for w in omegas[-1:]]  # symmetric (upright) period 1
    copt = ContinuationOptions(max_points=25 if quick else 400)
    return bifurcation_set(
        Q, params, "Omega", "A1", bounds={"Omega": (1.0, 8.0), "A1": (0.0, 0.8)}, seeds=seeds,
        max_period=1 if quick else 2, curve_options=copt, progress=None if quick else print,
    )


def main():
    if not QUICK:
        enable_compilation_cache()
    bset = compute()
    print(f"A0 = 0 (half-period symmetric map): {len(bset.curves)} curves, {bset.stats['wall_time_s']:.1f} s")
    for c in bset.curves:
        om, a1 = c.values[:, 1], c.values[:, 0]
        print(f"  {c.label:4s} {len(c):4d} points  Omega {om.min():.3f}..{om.max():.3f}  A1 {a1.min():.4f}..{a1.max():.4f}")
    sym = [b for b in bset.branches if b.symmetric]
    if sym and not any(b.special_points for b in sym):
        print("  symmetric period-1 solutions: no symmetry-breaking pitchfork for A1 <= 0.8 at the seed lines")
    print("codimension-two points (calibrated coefficients; the paper's point 'a' lies near Omega = 5):")
    for sp in bset.special_points:
        print("  " + sp.describe())
    gpd = [sp for sp in bset.special_points if sp.kind == BifurcationKind.GENERALIZED_PERIOD_DOUBLING and sp.located]
    if gpd:
        a = min(gpd, key=lambda s: abs(s.parameters["Omega"] - 5.0))
        print(f"analogue of point 'a': {a.label} at Omega = {a.parameters['Omega']:.5f}, A1 = {a.parameters['A1']:.5f} "
              "(a G^2 curve starts there)")

    from floodjax.plotting.bifurcation import plot_bifurcation_set
    from floodjax.plotting.style import use_agg_if_headless

    use_agg_if_headless()
    import matplotlib.pyplot as plt

    OUT.mkdir(parents=True, exist_ok=True)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(14, 5.5))
    plot_bifurcation_set(bset, ax=ax1, title="Fig. 10a: A0 = 0 (calibrated coefficients)")
    plot_bifurcation_set(bset, ax=ax2, title="Fig. 10b: enlarged near Ω = 5", legend=False)
    ax2.set_xlim(4.0, 6.0)
    ax2.set_ylim(0.0, 0.4)
    path = OUT / "fig10_two_parameter_A0_0.png"
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    bset.save(OUT / "fig10_A0_0.npz")
    print(f"figure written to {path}")
    return bset


if __name__ == "__main__":
    main()
