"""Fig. 12c of Murashige, Yamada & Aihara (2000): the roll angle φ of the period-1
solution against the wave moment A1 at Ω = 3.5 rad/s, A0 = 1.0 s⁻², stable solid and
unstable dotted, with the saddle-node (G¹) and Neimark–Sacker (H¹) points marked.

The paper finds G¹ at A1 = 0.03 and 0.14 (hysteresis between them) and H¹ at A1 ≈ 0.37.
floodjax's default flooded ship has its unpublished coefficients σ²α0, α2, c1, c2
CALIBRATED to exactly these three values (floodjax.calibration; docs/calibration.md): it
puts them at 0.0458, 0.1311 and 0.3714 (the three cannot all be met at once by this model).
``default_params(preset="provisional")`` gives the former hand-chosen coefficients
(0.0699, 0.1009, 0.4448).

Run:  PYTHONPATH=. python examples/fig12c_period1_branch.py   (FLOODJAX_QUICK=1: smoke run)
Figure: $FLOODJAX_OUT (default ./out)/fig12c_period1_branch.png
"""

import os
from pathlib import Path

import numpy as np

import floodjax as fj
from floodjax.continuation import BifurcationKind, continue_branch, enable_compilation_cache, map_system

QUICK = bool(os.environ.get("FLOODJAX_QUICK"))
OUT = Path(os.environ.get("FLOODJAX_OUT", "out"))

PAPER = {"G1 (lower)": 0.03, "G1 (upper)": 0.14, "H1": 0.37}


def main():
    if not QUICK:
        enable_compilation_cache()
    params = fj.default_params(Omega=3.5, A0=1.0, A1=0.0)
    heel = max((e for e in fj.static_equilibria(params) if e.stable), key=lambda e: e.phi)
    system = map_system(fj.FloodedShip())  # fixed-step Dopri8, 60 steps per forcing period
    # at A1 = 0 the period-1 solution is the static heel (20.6 deg at A0 = 1.0)
    branch = continue_branch(
        system, params, np.array([heel.phi, 0.0, 0.0, 0.0]), "A1", bounds={"A1": (0.0, 0.8)}, second_parameter="Omega"
    )
    folds = sorted(branch.special(BifurcationKind.FOLD), key=lambda s: s.parameters["A1"])
    torus = branch.special(BifurcationKind.NEIMARK_SACKER)
    print(f"period-1 branch at Omega = 3.5 rad/s, A0 = 1.0: {len(branch)} points, "
          f"max residual |T(u) - u| = {branch.residuals.max():.1e}")
    print("located bifurcations (floodjax, calibrated coefficients) beside the paper's Fig. 12c:")
    rows = [("G1 (lower)", folds[0] if folds else None), ("G1 (upper)", folds[-1] if len(folds) > 1 else None),
            ("H1", torus[0] if torus else None)]
    for name, sp in rows:
        val = f"{sp.parameters['A1']:.6f}" if sp is not None else "   (none)"
        extra = ""
        if sp is not None and sp.kind == BifurcationKind.NEIMARK_SACKER:
            extra = f"  angle {sp.angle_deg:.2f} deg, {sp.criticality.value}"
        if sp is not None:
            extra += f"  phi = {np.degrees(sp.state[0]):.2f} deg"
        print(f"  {name:11s} A1 = {val}   paper: {PAPER[name]:.2f}{extra}")
    print("  (sigma^2 alpha0, alpha2, c1, c2 are calibrated to these three values; they cannot all be met exactly)")

    from floodjax.plotting.bifurcation import plot_branch
    from floodjax.plotting.style import use_agg_if_headless

    use_agg_if_headless()
    import matplotlib.pyplot as plt

    OUT.mkdir(parents=True, exist_ok=True)
    ax = plot_branch(branch, "phi")
    ax.set_title("Fig. 12c: period-1 solution, Ω = 3.5 rad/s, A0 = 1.0 s⁻²\n(calibrated coefficients)")
    for name, a1 in PAPER.items():
        ax.axvline(a1, color="0.75", lw=0.8, ls="--")
    ax.text(0.99, 0.02, "grey dashed: the paper's G¹, G¹, H¹", transform=ax.transAxes, ha="right", fontsize=8, color="0.4")
    ax.set_xlim(0, 0.8)
    path = OUT / "fig12c_period1_branch.png"
    ax.figure.tight_layout()
    ax.figure.savefig(path, dpi=130)
    plt.close(ax.figure)
    branch.save(OUT / "fig12c_period1_branch.npz")
    print(f"figure written to {path}")
    return branch


if __name__ == "__main__":
    main()
