"""Calibration of the flooded ship to the paper's Fig. 12c (issue 11, items 4 and 6).

The paper does not publish σ²α0, α2, c1, c2. Its Fig. 12c (Ω = 3.5 rad/s, A0 = 1.0 s⁻²)
reports the period-1 folds G¹ at A1 = 0.03 and 0.14 and the Neimark–Sacker point H¹ at
A1 ≈ 0.37. This script

1. calibrates the four coefficients to those three values (floodjax.calibration.calibrate:
   Levenberg–Marquardt over the re-located, implicitly differentiated points) from the
   provisional set and from a Sobol design of further starts, with the constraint that the
   water's restoring stiffness σ²(α0 + α2φ²) stays positive for |φ| ≤ 34.2°;
2. shows why the three values cannot all be met exactly: the sensitivity matrix, its
   singular values and null direction, and the Pareto front between the lower fold and H¹;
3. tabulates the elasticities of the three bifurcation values to every model parameter;
4. answers a design question with the same machinery: the roll damping ν_φ that keeps the
   period-1 response stable (H¹ above A1) up to the Fig. 13 wave, A1 = 0.6 s⁻².

Run:  PYTHONPATH=. python examples/calibration_paper.py   (FLOODJAX_QUICK=1: a smoke run)
Writes $FLOODJAX_OUT (default ./out)/calibration_paper.json and calibration_paper.png.
"""

import os
import time
from pathlib import Path

import numpy as np

import floodjax as fj
from floodjax.calibration import (
    BifurcationTarget,
    CalibrationOptions,
    FreeParameter,
    calibrate,
    paper,
    sensitivities,
)
from floodjax.continuation import BifurcationKind, enable_compilation_cache, map_system
from floodjax.io import to_jsonable, write_json

QUICK = bool(os.environ.get("FLOODJAX_QUICK"))
OUT = Path(os.environ.get("FLOODJAX_OUT", "out"))
N_STARTS = int(os.environ.get("FLOODJAX_STARTS", "32"))


def main():
    if not QUICK:
        enable_compilation_cache()
    model = fj.FloodedShip()
    p0 = fj.default_params(preset="provisional")
    system = map_system(model)  # 60 fixed Dopri8 steps per forcing period (the default)
    targets = paper.fig12c_targets()
    free = paper.design_box(p0.sigma)
    cons = [paper.positive_water_stiffness(model, p0)]
    out = {}

    # 1. calibration, from the provisional set and a Sobol design of further starts
    starts = 1 if QUICK else N_STARTS
    opts = CalibrationOptions(max_iterations=2 if QUICK else 60, seed=1)
    t0 = time.perf_counter()
    res = calibrate(model, p0, targets, free, starts=starts, constraints=cons, system=system, options=opts,
                    progress=None if QUICK else print)
    print(f"\n{res.table()}")
    print(f"null direction(s) (column-normalised): {np.round(res.null_directions, 4).tolist()}")
    print(f"{res.stats['n_starts']} start(s), {res.stats['n_found']} found the targets, "
          f"{res.stats['n_evaluations']} target evaluations, {res.stats['wall_time_s']:.1f} s wall, "
          f"{res.stats['cpu_time_s']:.1f} s CPU")
    for k, s in enumerate(res.starts):
        print(f"  start {k + 1}: {np.round(s.start, 3).tolist()} -> {np.round(s.end, 4).tolist()}  "
              f"max |error|/tol {s.max_error:.3g}  {s.status.name}  {s.message}")
    out["calibration"] = res.summary()
    pcal = res.params

    # 2. the Pareto front between the lower fold and H1 (the upper fold weighted 1)
    front = []
    if not QUICK:
        y = res.values
        for w in (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0):
            tw = paper.fig12c_targets(weights=(w, 1.0, 1.0 / w))
            r = calibrate(model, pcal, tw, free, starts=np.asarray([y]), constraints=cons, system=system,
                          options=CalibrationOptions(max_iterations=40))
            if np.isfinite(r.cost):
                y = r.values
                front.append(dict(weight=w, values=r.values.tolist(), errors=r.errors.tolist(), status=r.status.name))
                print(f"  Pareto w = {w:5.2f}: errors G_low {r.errors[0]:+.4f}, G_high {r.errors[1]:+.4f}, "
                      f"H {r.errors[2]:+.4f}   ({np.round(r.values, 4).tolist()})")
    out["pareto"] = front

    # 3. elasticities of the three bifurcation values to every parameter
    sens = None
    if not QUICK:
        sens = sensitivities(model, pcal, targets, states=res.target_states, system=system)
        print("\nelasticities (theta/v) dv/dtheta at the calibrated point:")
        print(sens.table())
        cols = [j for j, nm in enumerate(sens.parameters) if nm in ("c1", "psi")]
        for j in cols:
            print(f"  d/d{sens.parameters[j]} (raw, the value is 0): {np.round(sens.jacobian[:, j], 4).tolist()}")
        out["sensitivities"] = sens.summary()

    # 4. design: the roll damping that moves H1 up to the Fig. 13 wave (A1 = 0.6)
    design = None
    if not QUICK:
        tH = BifurcationTarget(kind=BifurcationKind.NEIMARK_SACKER, parameter="A1", bounds=(0.0, 0.8), value=0.6,
                               rank=0, tolerance=0.005, at=dict(paper.FIG12_AT), label="H1 at the Fig. 13 wave")
        d = calibrate(model, pcal, [tH], [FreeParameter("nu_phi", bounds=(0.01, 0.5))], system=system)
        design = dict(nu_phi=float(d.values[0]), H1=float(d.computed[0]), dH1_dnu_phi=float(d.jacobian[0, 0]),
                      status=d.status.name)
        print(f"\ndesign: nu_phi = {d.values[0]:.5f} 1/s puts H1 at A1 = {d.computed[0]:.5f} "
              f"(dH1/dnu_phi = {d.jacobian[0, 0]:.4f}); the paper's 0.05 gives {res.computed[2]:.4f}")
    out["design_nu_phi_for_H1_at_0.6"] = design
    print(f"total {time.perf_counter() - t0:.1f} s")

    OUT.mkdir(parents=True, exist_ok=True)
    write_json(OUT / "calibration_paper.json", to_jsonable(out))
    from floodjax.plotting.calibration import plot_elasticities, plot_pareto
    from floodjax.plotting.style import use_agg_if_headless

    use_agg_if_headless()
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(13, 4.5), gridspec_kw={"width_ratios": [2, 1]})
    if sens is not None:
        plot_elasticities(sens, ax=axes[0], title="elasticities of the Fig. 12c bifurcation values (calibrated ship)")
    if front:
        plot_pareto([f["errors"][0] for f in front], [f["errors"][2] for f in front], ax=axes[1],
                    labels=[f"w={f['weight']:g}" for f in front], xlabel="|G¹ low − 0.03|", ylabel="|H¹ − 0.37|",
                    title="Pareto front (G¹ high weighted 1)", tolerance=paper.FIG12_TOLERANCE)
    fig.tight_layout()
    fig.savefig(OUT / "calibration_paper.png", dpi=120)
    plt.close(fig)
    return res, sens, front, design


if __name__ == "__main__":
    main()
