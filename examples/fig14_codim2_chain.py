"""Fig. 14 of Murashige, Yamada & Aihara (2000): the chain of codimension-two points of
the period-2, -4 and -8 solutions near point 'a' of Fig. 10b (A0 = 0).

The paper follows the curves of the period-2 and -4 solutions near 'a' (saddle-node and
period doubling meeting) and finds a codimension-two point 'b' of the period-4 solution,
then period-4 and -8 curves near 'b': a chain of codimension-two points along a
period-doubling cascade. This example follows the cascade I¹ → I² → I⁴ → I⁸ by branch
switching at every period doubling, continues every G, I, H curve it meets in (Ω, A1)
and lists the codimension-two points per period, with the criticality (sub/super) of each
period doubling it crosses.

With floodjax's default coefficients (calibrated to Fig. 12c only; docs/calibration.md)
the cascade I¹ → I² → I⁴ → I⁸ is there (Ω ≈ 3–4.8), and G² curves start at the two
generalized period doublings of I¹ (Ω ≈ 3.41 and 5.16), but no codimension-two points
are found on the curves of the period-2, -4 and -8 solutions: the chain of the paper's
Fig. 14 does not appear. The example reports what it finds.

Run:  PYTHONPATH=. python examples/fig14_codim2_chain.py   (FLOODJAX_QUICK=1)
Figure: $FLOODJAX_OUT (default ./out)/fig14_codim2_chain.png
"""

import os
from collections import defaultdict
from pathlib import Path

import numpy as np

import floodjax as fj
from floodjax.continuation import (
    BifurcationKind,
    ContinuationOptions,
    Criticality,
    Seed,
    bifurcation_set,
    criticality_along,
    enable_compilation_cache,
    fold_curve_from_gpd,
    half_period_map,
)

QUICK = bool(os.environ.get("FLOODJAX_QUICK"))
OUT = Path(os.environ.get("FLOODJAX_OUT", "out"))


def compute(quick=QUICK):
    params = fj.default_params(A0=0.0, A1=0.0)
    heel = max((e for e in fj.static_equilibria(params) if e.stable), key=lambda e: e.phi)
    Q = half_period_map(fj.FloodedShip())
    omegas = (5.0,) if quick else (3.5, 4.0, 4.5, 5.0)
    seeds = [Seed(w, np.array([heel.phi, 0.0, 0.0, 0.0]), period=2) for w in omegas]
    copt = ContinuationOptions(max_points=20 if quick else 400)
    bset = bifurcation_set(
        Q, params, "Omega", "A1", bounds={"Omega": (3.0, 5.6), "A1": (0.0, 0.8)}, seeds=seeds,
        max_period=2 if quick else 8, curve_options=copt, progress=None if quick else print,
    )
    # every generalized period doubling starts a fold curve of the doubled period: follow
    # it from there when the seed lines did not meet it
    more = []
    for c in list(bset.curves):
        if c.kind != BifurcationKind.PERIOD_DOUBLING:
            continue
        for sp in c.special(BifurcationKind.GENERALIZED_PERIOD_DOUBLING):
            if not sp.located or quick:
                continue
            near = [g for g in bset.curves_of(BifurcationKind.FOLD, 2 * c.solution_period) + more
                    if g.solution_period == 2 * c.solution_period and np.min(np.hypot(g.values[:, 0] - sp.parameters["A1"], g.values[:, 1] - sp.parameters["Omega"])) < 0.02]
            if near:
                continue
            try:
                g = fold_curve_from_gpd(c, sp, bounds=dict(bset.bounds), options=copt)
                print(f"  {g.label} curve started at the {sp.label} point Omega = {sp.parameters['Omega']:.4f}, "
                      f"A1 = {sp.parameters['A1']:.4f}: {len(g)} points")
                more.append(g)
            except Exception as e:  # noqa: BLE001 (report and go on: this is an example)
                print(f"  no fold curve from the GPD at Omega = {sp.parameters['Omega']:.4f}: {e}")
    return bset.replace(curves=bset.curves + more)


def main():
    if not QUICK:
        enable_compilation_cache()
    bset = compute()
    by_period = defaultdict(list)
    for c in bset.curves:
        by_period[c.solution_period].append(c)
    print(f"cascade at A0 = 0: {len(bset.curves)} curves, {len(bset.branches)} branches, "
          f"{bset.stats['wall_time_s']:.1f} s (calibrated coefficients)")
    for N in sorted(by_period):
        print(f"period {N}:")
        for c in by_period[N]:
            om, a1 = c.values[:, 1], c.values[:, 0]
            line = f"  {c.label:4s} {len(c):4d} points  Omega {om.min():.3f}..{om.max():.3f}  A1 {a1.min():.4f}..{a1.max():.4f}"
            if c.kind == BifurcationKind.PERIOD_DOUBLING:
                crit = criticality_along(c)
                n_sup = sum(x == Criticality.SUPERCRITICAL for x in crit)
                n_sub = sum(x == Criticality.SUBCRITICAL for x in crit)
                line += f"  ({n_sup} supercritical / {n_sub} subcritical points)"
            print(line)
            for sp in c.special_points:
                print("      " + sp.describe())
    for b in bset.branches:
        for sp in b.special_points:
            if sp.kind == BifurcationKind.PERIOD_DOUBLING and sp.located:
                print(f"  {sp.label} on the seed/switched branch at Omega = {b.base_params['Omega']:.2f}: "
                      f"A1 = {sp.parameters['A1']:.6f}, {sp.criticality.value if sp.criticality else 'criticality unknown'}")

    from floodjax.plotting.bifurcation import plot_bifurcation_set
    from floodjax.plotting.style import use_agg_if_headless

    use_agg_if_headless()
    import matplotlib.pyplot as plt

    OUT.mkdir(parents=True, exist_ok=True)
    ax = plot_bifurcation_set(bset, title="Fig. 14: curves of the period-1, 2, 4, 8 solutions, A0 = 0 (calibrated)")
    path = OUT / "fig14_codim2_chain.png"
    ax.figure.tight_layout()
    ax.figure.savefig(path, dpi=120)
    plt.close(ax.figure)
    bset.save(OUT / "fig14_A0_0.npz")
    print(f"figure written to {path}")
    return bset


if __name__ == "__main__":
    main()
