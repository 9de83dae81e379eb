"""A heat map of the largest Lyapunov exponent λ1 of the flooded ship over the (Ω, A1)
plane at A0 = 1.0 (Ω from 2 to 4.5 rad/s, A1 from 0 to 0.8 s⁻²): red where the response
is chaotic, blue where it is periodic, white on tori (λ1 ≈ 0).

Each point starts from the static heel, after 200 transient periods averages 500
(Dopri8, 10 fixed steps per period); the grid is computed in chunks, saved as it goes
(rerun to resume) and sharded over all local JAX devices. The period-1 and period-2
bifurcation curves of the continuation engine (G blue, I red, H green; period-1 solid,
period-2 dashed) are drawn over it: chaos sets in above the H¹ and I curves, as in the
paper's Fig. 11b (with floodjax's default coefficients, calibrated to Fig. 12c).

Run: ``PYTHONPATH=. python examples/lyapunov_heatmap.py`` (FLOODJAX_QUICK=1 for a
smoke run). Set XLA_FLAGS=--xla_force_host_platform_device_count=2 to use two CPU cores
as two devices. Output in $FLOODJAX_OUT (default ./out).
"""

import os
from pathlib import Path

import numpy as np

import floodjax as fj
from floodjax.lyapunov import LyapunovOptions
from floodjax.plotting.lyapunov import plot_scan_heatmap
from floodjax.scan import LargestExponent

QUICK = bool(os.environ.get("FLOODJAX_QUICK"))
OUT = Path(os.environ.get("FLOODJAX_OUT", "out"))


def bifurcation_curves(params):
    """G, I and H curves of the period-1 and period-2 solutions in the (Ω, A1) window."""
    from floodjax.continuation import ContinuationOptions, Seed, bifurcation_set, map_system

    p0 = params.replace(A1=0.0)
    u0 = fj.FloodedShip().rest_state(p0)  # the period-1 solution at A1 = 0 is the static heel
    bset = bifurcation_set(map_system(fj.FloodedShip()), p0, "Omega", "A1", bounds={"Omega": (2.0, 4.5), "A1": (0.0, 0.8)},
                           seeds=[Seed(3.0, u0), Seed(3.5, u0)], max_period=2,
                           curve_options=ContinuationOptions(max_points=400))
    bset.save(OUT / "heatmap_curves.npz")
    print(f"  {len(bset.curves)} bifurcation curves in {bset.stats['wall_time_s']:.1f} s")
    return bset.curves


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    model = fj.FloodedShip()
    params = fj.default_params(A0=1.0)
    nx, ny = (6, 5) if QUICK else (101, 81)
    opts = LyapunovOptions(n_transient=20 if QUICK else 200, n_average=20 if QUICK else 500)
    res = fj.parameter_scan(model, params, x=("Omega", np.linspace(2.0, 4.5, nx)), y=("A1", np.linspace(0.0, 0.8, ny)),
                            quantity=LargestExponent(opts), path=OUT / ("heatmap_quick" if QUICK else "heatmap_scan"),
                            overwrite=QUICK)
    curves = None if QUICK else bifurcation_curves(params)
    ax = plot_scan_heatmap(res, curves=curves, title="A0 = 1.0: λ1 and bifurcation curves (calibrated coefficients)")
    path = OUT / "lyapunov_heatmap.png"
    ax.figure.tight_layout()
    ax.figure.savefig(path, dpi=130)
    lam = res["lambda1"]
    t = res.stats
    print(f"heat map written to {path}; data in {res.path}")
    print(f"  {lam.size} points, {res.n_failed} failed, fraction with λ1 > 0.01 1/s: {np.nanmean(lam > 0.01):.3f}")
    if t.get("computed_points"):
        print(f"  {t['computed_points']} points in {t['wall_time_s']:.1f} s ({t['points_per_s']:.1f} points/s, "
              f"including compilation) on {t['devices']}")
    return res


if __name__ == "__main__":
    main()
