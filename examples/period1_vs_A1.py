"""Period-1 solutions and their Floquet multipliers against A1 at Ω = 3.5, A0 = 1.0.

A plain natural-parameter sweep with Newton's method on the Poincaré map, each solution
the start of the next, upward from A1 = 0 and downward from A1 = 0.8, so both ends of a
hysteresis loop show (compare Fig. 12c of the paper, where G¹ is at A1 = 0.03 and 0.14 and
H¹ at ≈ 0.37; floodjax's default coefficients σ²α0, α2, c1, c2 are calibrated to them and
give 0.0458, 0.1311 and 0.3714). The pseudo-arclength continuation of the continuation engine follows the
branch through its folds; this sweep only shows what Newton alone sees. Writes
``period1_vs_A1.png``.

Run: ``python examples/period1_vs_A1.py`` (``FLOODJAX_QUICK=1`` for a short run).
"""

import os
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import floodjax as fj
from floodjax.periodic import floquet_multipliers, newton_fixed_point
from floodjax.plotting import use_agg_if_headless

QUICK = bool(os.environ.get("FLOODJAX_QUICK"))
OUT = Path(os.environ.get("FLOODJAX_OUT", "out"))


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    model, p = fj.FloodedShip(), fj.default_params()
    T = fj.make_map(model, options=fj.IntegratorOptions(steps_per_period=40))

    @jax.jit
    def solve(a1, guess):
        u, Tu, J, res, it, st = newton_fixed_point(T, p.replace(A1=a1), guess)
        return u, floquet_multipliers(J), st

    n = 17 if QUICK else 81
    grid = np.linspace(0.0, 0.8, n)
    sweeps = {}
    # up from the attractor at A1 = 0; down from where the up sweep ended (at A1 = 0.8 the
    # calibrated ship's attractor has left the model's range of validity, while the
    # unstable period-1 point Newton follows there still exists)
    guess = fj.find_periodic_orbit(model, p.replace(A1=float(grid[0])), n_warmup=200).state
    for direction, values in (("up", grid), ("down", grid[::-1])):
        rows = []
        for a1 in values:
            u, mu, st = solve(float(a1), guess)
            if int(st) != fj.Status.SUCCESS:  # lost the branch (a fold): restart from the attractor here
                guess = fj.find_periodic_orbit(model, p.replace(A1=float(a1)), guess, n_warmup=200).state
                u, mu, st = solve(float(a1), guess)
            if int(st) == fj.Status.SUCCESS:
                guess = u
                rows.append((a1, float(u[0]), float(np.max(np.abs(np.asarray(mu))))))
        sweeps[direction] = np.array(rows)
        print(f"sweep {direction}: {len(rows)} solutions;"
              f" first unstable at A1 = {next((r[0] for r in rows if r[2] > 1), None)}")

    use_agg_if_headless()
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 7), sharex=True)
    for direction, marker in (("up", "o"), ("down", "x")):
        r = sweeps[direction]
        stable = r[:, 2] < 1
        a1.plot(r[stable, 0], np.degrees(r[stable, 1]), marker, ms=4, color="k", label=f"stable ({direction})")
        a1.plot(r[~stable, 0], np.degrees(r[~stable, 1]), marker, ms=4, color="0.6", label=f"unstable ({direction})")
        a2.plot(r[:, 0], r[:, 2], marker, ms=4, label=direction)
    a2.axhline(1.0, color="tab:red", lw=0.8)
    a1.set_ylabel("φ(t0) of the period-1 point [deg]")
    a2.set_ylabel("max |μ|")
    a2.set_xlabel("A1 [s⁻²]")
    a1.legend(fontsize="small")
    a2.legend(fontsize="small")
    for a in (a1, a2):
        a.grid(alpha=0.3)
    fig.suptitle("period-1 solutions at Ω = 3.5 rad/s, A0 = 1.0 (calibrated coefficients)")
    fig.tight_layout()
    fig.savefig(OUT / "period1_vs_A1.png", dpi=130)
    print(f"figure: {OUT / 'period1_vs_A1.png'}")


if __name__ == "__main__":
    main()
