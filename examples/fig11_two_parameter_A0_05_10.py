"""Fig. 11 of Murashige, Yamada & Aihara (2000): two-parameter bifurcation diagrams of the
period-1 and period-2 solutions in the (Ω, A1) plane for (a) A0 = 0.5 and (b) A0 = 1.0.

G (saddle-node) blue, I (period doubling) red, H (Neimark–Sacker) green; period-1 solid,
period-2 dashed; codimension-two points (cusps CP, fold–flip LPPD, generalized period
doubling GPD, strong resonances R1–R4) in black.

The paper reports the curves coming down to small A1 near the resonances Ω ≈ 1.5, 3.2,
6.5 (A0 = 0.5) and Ω ≈ 1.9, 3.8, 7.7 (A0 = 1.0). floodjax's default coefficients are
calibrated to Fig. 12c only (docs/calibration.md); with them the linear natural frequencies
at the heel are 3.32/7.91 rad/s (A0 = 0.5) and 3.80/7.73 rad/s (A0 = 1.0), and the curves
come down near Ω ≈ 1.5, 3.28, 6.6 and 2.0, 3.73, 7.6. The example prints where the curves
dip lowest beside the paper's values.

Run:  PYTHONPATH=. python examples/fig11_two_parameter_A0_05_10.py   (FLOODJAX_QUICK=1)
Figure: $FLOODJAX_OUT (default ./out)/fig11_two_parameter.png
"""

import os
from pathlib import Path

import numpy as np

import floodjax as fj
from floodjax.continuation import ContinuationOptions, Seed, bifurcation_set, enable_compilation_cache, map_system

QUICK = bool(os.environ.get("FLOODJAX_QUICK"))
OUT = Path(os.environ.get("FLOODJAX_OUT", "out"))

CASES = {
    0.5: dict(omega=(1.2, 7.5), seeds=(1.5, 3.0, 3.5, 6.5), paper_dips=(1.5, 3.2, 6.5)),
    1.0: dict(omega=(1.5, 8.5), seeds=(1.9, 3.0, 3.5, 7.7), paper_dips=(1.9, 3.8, 7.7)),
}


def compute(A0, case, quick=QUICK):
    params = fj.default_params(A0=A0, A1=0.0)
    heel = max((e for e in fj.static_equilibria(params) if e.stable), key=lambda e: e.phi)
    u0 = np.array([heel.phi, 0.0, 0.0, 0.0])  # the period-1 solution at A1 = 0 is the static heel
    system = map_system(fj.FloodedShip())
    seeds = (3.5,) if quick else case["seeds"]
    copt = ContinuationOptions(max_points=25 if quick else 400)
    return bifurcation_set(
        system, params, "Omega", "A1", bounds={"Omega": case["omega"], "A1": (0.0, 0.8)},
        seeds=[Seed(s, u0) for s in seeds], max_period=1 if quick else 2, curve_options=copt,
        progress=None if quick else print,
    )


def report(A0, case, bset):
    print(f"\nA0 = {A0}: {len(bset.curves)} curves ({bset.stats['wall_time_s']:.1f} s)")
    for c in bset.curves:
        om, a1 = c.values[:, 1], c.values[:, 0]
        k = int(np.argmin(a1))
        print(f"  {c.label:4s} {len(c):4d} points, lowest A1 = {a1[k]:.4f} at Omega = {om[k]:.3f}")
    lows = sorted({round(float(c.values[np.argmin(c.values[:, 0]), 1]), 2) for c in bset.curves if len(c)})
    print(f"  curves dip lowest at Omega ~ {lows}  (paper: {list(case['paper_dips'])}; calibrated coefficients)")
    for sp in bset.special_points:
        print("   " + sp.describe())


def main():
    if not QUICK:
        enable_compilation_cache()
    from floodjax.plotting.bifurcation import plot_bifurcation_set
    from floodjax.plotting.style import use_agg_if_headless

    use_agg_if_headless()
    import matplotlib.pyplot as plt

    cases = {1.0: CASES[1.0]} if QUICK else CASES
    fig, axes = plt.subplots(1, len(cases), figsize=(7.5 * len(cases), 5.5), squeeze=False)
    results = {}
    for ax, (A0, case) in zip(axes[0], cases.items()):
        bset = compute(A0, case)
        results[A0] = bset
        report(A0, case, bset)
        plot_bifurcation_set(bset, ax=ax, title=f"Fig. 11{'a' if A0 == 0.5 else 'b'}: A0 = {A0} s⁻² (calibrated coefficients)")
        bset.save(OUT / f"fig11_A0_{A0}.npz") if OUT.mkdir(parents=True, exist_ok=True) is None else None
    path = OUT / "fig11_two_parameter.png"
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    print(f"figure written to {path}")
    return results


if __name__ == "__main__":
    main()
