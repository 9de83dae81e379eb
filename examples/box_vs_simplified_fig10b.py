"""Fig. 10b of Murashige, Yamada & Aihara (2000) for BOTH models: the A0 = 0 bifurcation
curves of the period-1 and period-2 solutions near Ω = 5 rad/s, for the simplified model
(eqs. 3.15–3.16, ``floodjax.FloodedShip`` with its coefficients calibrated to Fig. 12c) and
for the original box-ship model (eqs. 3.1–3.8, ``floodjax.BoxShip`` with its chosen default
geometry), side by side on the same axes.

The paper says its Fig. 10b for the simplified model "is similar to the result of the
original model (3.5)" (§4a; the box-model figure itself is fig. 5 of Murashige et al. 1999,
not reproduced in the paper). Both models are symmetric at A0 = 0 under
(φ, χ, φ̇, χ̇, t) → (−φ, −χ, −φ̇, −χ̇, t + π/Ω) (the simplified model with θ for χ), so
both are continued with the half-period map Q (T = Q∘Q): the heeled (asymmetric) period-1
solutions are period-2 points of Q, the symmetric ones fixed points of Q.
tests/test_box_vs_simplified.py checks the symmetry of the box's vector field.

The comparison (curves, ranges, codimension-two points, and how far the box's orbits cross
the water's section change χ* = 11.3°) is discussed in docs/box_vs_simplified.md.

Run:  PYTHONPATH=. python examples/box_vs_simplified_fig10b.py   (FLOODJAX_QUICK=1: the
asymmetric period-1 seed at Ω = 5 only, its switch to period 2, and short I curves)
Figure: $FLOODJAX_OUT (default ./out)/box_vs_simplified_fig10b.png; the two sets as .npz.
"""

import math
import os
import time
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
from floodjax.continuation.kinds import CURVE_KINDS
from floodjax.flow import IntegratorOptions

QUICK = bool(os.environ.get("FLOODJAX_QUICK"))
OUT = Path(os.environ.get("FLOODJAX_OUT", "out"))

#: the plane of Fig. 10b (chosen to hold every curve both models have near Ω = 5)
BOUNDS = {"Omega": (4.0, 6.0), "A1": (0.0, 0.5)}
#: fixed Dopri8 steps per forcing period of the half-period map (the continuation default);
#: for the box see docs/box_vs_simplified.md on the accuracy where orbits cross χ*
STEPS_PER_PERIOD = 60
MODELS = ("simplified", "box")
#: curve points checked against adaptive orbits: (model, curve label, which curve of that label, position 0..1)
#: (the ends of the G² curves are avoided: there they meet I¹ at a generalized period doubling, where the
#: period-1 orbit, traversed twice, lies on the same φ lines and the fold check cannot tell the branches apart)
CHECKS = (("simplified", "I¹", 0, 0.5), ("simplified", "G²", 0, 0.5), ("box", "I¹", 0, 0.4), ("box", "I¹", 0, 1.0),
          ("box", "G²", 0, 0.75), ("box", "G²", 0, 0.3), ("box", "G²", 1, 0.36))


def model_and_params(which: str):
    """(model, parameters at A0 = A1 = 0, Ω = 5, the heeled rest state) of one model."""
    if which == "simplified":
        model = fj.FloodedShip()
        params = fj.default_params(A0=0.0, A1=0.0, Omega=5.0)
        heel = max((e for e in fj.static_equilibria(params) if e.stable), key=lambda e: e.phi)
        rest = np.array([heel.phi, 0.0, 0.0, 0.0])
    elif which == "box":
        model = fj.BoxShip()
        params = model.default_params(A0=0.0, A1=0.0, Omega=5.0)
        rest = np.asarray(model.rest_state(params))
    else:
        raise ValueError(f"which must be 'simplified' or 'box', got {which!r}")
    return model, params, rest


def compute(which: str, quick: bool = QUICK, progress=None):
    """The bifurcation set of one model in the plane :data:`BOUNDS` (A0 = 0)."""
    model, params, rest = model_and_params(which)
    Q = half_period_map(model, options=IntegratorOptions(steps_per_period=STEPS_PER_PERIOD))
    seeds = [Seed(5.0, rest, period=2)]  # asymmetric (heeled) period-1 solutions
    if not quick:
        seeds += [Seed(4.5, rest, period=2), Seed(5.0, np.zeros(4), period=1)]  # and the symmetric ones
    copt = ContinuationOptions(max_points=8 if quick else 300)
    # quick: switch onto the period-2 branch (its G² point is located) but continue only
    # the I curves (each curve kind and period compiles its own programs)
    kinds = (BifurcationKind.PERIOD_DOUBLING,) if quick else CURVE_KINDS
    return bifurcation_set(
        Q, params, "Omega", "A1", bounds=BOUNDS, seeds=seeds, max_period=2, kinds=kinds,
        options=ContinuationOptions(max_points=200), curve_options=copt, progress=progress,
    )


def chi_extent(which: str, curve, *, every: int = 10):
    """min and max over the orbit of |χ| [rad] (χ = φ + θ for the simplified model) at
    every `every`-th point of `curve` and at its last point: (indices, min|χ|, max|χ|),
    from the orbit integrated over two forcing periods (adaptive steps), sampled at 200
    points per period. For the box an orbit crosses the water's section change where
    min|χ| < χ* < max|χ|."""
    model, params, _ = model_and_params(which)
    idx = sorted(set(range(0, len(curve), every)) | {len(curve) - 1})
    lo, hi = [], []
    for k in idx:
        p = params
        for name, v in zip(curve.parameters, curve.values[k]):
            p = p.replace(**{name: float(v)})
        y = np.asarray(fj.simulate(model, p, curve.states[k], n_periods=2, n_save=401).us)
        chi = np.abs(y[:, 1] if which == "box" else y[:, 0] + y[:, 1])
        lo.append(float(chi.min()))
        hi.append(float(chi.max()))
    return np.array(idx), np.array(lo), np.array(hi)


class AdaptiveMap:
    """T^N with adaptive Dopri8 (rtol = atol = 1e-12) and its Jacobians by central
    differences (step 1e-6): unlike the forward-mode Jacobian of a fixed-step map, a
    difference quotient of the flow map sees the jump of the box's vector field at χ*
    (the saltation of the monodromy matrix; Müller 1995, *Int. J. Non-Linear Mech.* 30,
    611), with an error ~1e-12/1e-6 + 1e-12 = 1e-6 at most."""

    def __init__(self, which: str, period: int, h: float = 1e-6):
        import jax
        import jax.numpy as jnp

        from floodjax.poincare import make_map

        self.model, self.params, _ = model_and_params(which)
        T = make_map(self.model, period=period, options=IntegratorOptions(rtol=1e-12, atol=1e-12))
        self._T = jax.jit(jax.vmap(lambda u, p: T(u, p)[0], in_axes=(0, None)))
        self._jnp = jnp
        self.h = h

    def at(self, omega: float, a1: float):
        return self.params.replace(Omega=float(omega), A1=float(a1))

    def jacobians(self, u, p, p_plus=None, p_minus=None):
        """(T^N(u) − u, ∂T^N/∂u[, ∂T^N/∂A1 when the shifted parameters are given])."""
        h, n = self.h, len(u)
        U = np.concatenate([u[None], u + h * np.eye(n), u - h * np.eye(n)])
        Y = np.asarray(self._T(self._jnp.asarray(U), p))
        A = (Y[1:n + 1] - Y[n + 1:]).T / (2 * h)
        if p_plus is None:
            return Y[0] - u, A
        dp = (np.asarray(self._T(self._jnp.asarray(u[None]), p_plus))[0]
              - np.asarray(self._T(self._jnp.asarray(u[None]), p_minus))[0])
        return Y[0] - u, A, dp

    def orbit(self, u, p, tol=1e-10, max_iter=20):
        """The fixed point of T^N near `u` by Newton with the difference Jacobian."""
        u = np.array(u, float)
        for _ in range(max_iter):
            r, A = self.jacobians(u, p)
            if np.max(np.abs(r)) < tol:
                return u, A
            u = u - np.linalg.solve(A - np.eye(len(u)), r)
        raise RuntimeError(f"adaptive Newton did not converge (|r| = {np.max(np.abs(r)):.1e})")

    def period_doubling_a1(self, omega, a1, u, tol=1e-9):
        """A1 at which a real multiplier of the orbit through `u` is −1 (secant in A1 at
        fixed Ω), and the orbit there."""

        def g(x):
            nonlocal u
            u, A = self.orbit(u, self.at(omega, x))
            mu = np.linalg.eigvals(A)
            return float(np.real(mu[np.argmin(np.abs(mu + 1.0))]) + 1.0)

        x0, x1 = a1, a1 * (1 + 1e-3)
        g0, g1 = g(x0), g(x1)
        for _ in range(20):
            x0, x1, g0 = x1, x1 - g1 * (x1 - x0) / (g1 - g0), g1
            g1 = g(x1)
            if abs(x1 - x0) < tol:
                break
        return x1, u

    def fold_a1(self, omega, a1, u, du=1e-3, tol=1e-10):
        """A1 of the fold (G) near (A1, u) at fixed Ω: the branch solved with φ fixed at
        five values around u[0] (unknowns χ, φ̇, χ̇, A1; Newton with difference
        Jacobians), and the extremum of the cubic through A1(φ) nearest u[0]."""
        n = len(u)
        phis, a1s = u[0] + du * np.arange(-2, 3), []
        for phi in phis:
            x = np.concatenate([[phi], u[1:]])
            a = float(a1)
            for _ in range(30):
                hp = 1e-6 * max(1.0, abs(a))
                r, A, dp = self.jacobians(x, self.at(omega, a), self.at(omega, a + hp), self.at(omega, a - hp))
                if np.max(np.abs(r)) < tol:
                    break
                J = np.column_stack([(A - np.eye(n))[:, 1:], dp / (2 * hp)])
                step = np.linalg.solve(J, -r)
                x[1:] += step[:-1]
                a += step[-1]
            else:
                raise RuntimeError(f"the branch point at phi = {phi:.6f} did not converge")
            a1s.append(a)
        x = phis - u[0]
        coef, res, *_ = np.polyfit(x, a1s, 3, full=True)
        if abs(float(np.max(a1s)) - a1) > 0.05 or (len(res) and math.sqrt(float(res[0]) / 5) > 1e-7):
            raise RuntimeError("the five branch points do not lie on one smooth fold (another branch nearby?)")
        roots = np.roots(np.polyder(coef))
        xs = float(np.real(roots[np.argmin(np.abs(roots))]))
        return float(np.polyval(coef, xs)), float(u[0] + xs)


def adaptive_check(which: str, curve, k: int):
    """The bifurcation value A1 at the Ω of point `k` of `curve` (G or I) from adaptive
    Dopri8 orbits and difference Jacobians (:class:`AdaptiveMap`); returns
    (Ω, A1 of the curve, A1 adaptive)."""
    om, a1, u = float(curve.values[k, 1]), float(curve.values[k, 0]), np.asarray(curve.states[k])
    amap = AdaptiveMap(which, curve.solution_period)  # u is a fixed point of T^N, N in forcing periods
    if curve.kind == BifurcationKind.PERIOD_DOUBLING:
        a, _ = amap.period_doubling_a1(om, a1, u)
    else:
        a, _ = amap.fold_a1(om, a1, u)
    return om, a1, a


def table(which: str, bset) -> list[str]:
    """The printed table of one model's curves and codimension-two points."""
    lines = [f"{which}: {len(bset.curves)} curves ({bset.stats['wall_time_s']:.1f} s), status {bset.status.name}"]
    for c in bset.curves:
        om, a1 = c.values[:, 1], c.values[:, 0]
        lines.append(f"  {c.label:4s}{' sym' if c.symmetric else '    '} {len(c):4d} points  Omega {om.min():.3f}..{om.max():.3f}"
                     f"  A1 {a1.min():.4f}..{a1.max():.4f}  max residual {np.max(c.residuals):.1e}")
    for sp in bset.special_points:
        lines.append("  codim-2: " + sp.describe())
    for f in bset.failures:
        lines.append(f"  failed {f['stage']} {f['label']}: {f['status']}")
    return lines


def main():
    if not QUICK:
        enable_compilation_cache()
    sets, wall = {}, {}
    for which in MODELS:
        t0, c0 = time.perf_counter(), time.process_time()
        sets[which] = compute(which, progress=None if QUICK else print)
        wall[which] = (time.perf_counter() - t0, time.process_time() - c0)
    print("A0 = 0, Fig. 10b plane, half-period symmetric map of each model")
    for which in MODELS:
        print("\n".join(table(which, sets[which])))
        print(f"  ({wall[which][0]:.1f} s wall, {wall[which][1]:.1f} s CPU)")
    box, pbox, _ = model_and_params("box")
    chi_star = box.critical_angles(pbox)[1]
    crossing = {}
    if not QUICK:
        print(f"|chi| along the orbits of each curve (every 10th point and the last; box: chi* = "
              f"{math.degrees(chi_star):.2f} deg)")
        for which in MODELS:
            for c in sets[which].curves:
                idx, lo, hi = chi_extent(which, c)
                cross = (lo < chi_star) & (chi_star < hi)
                if which == "box":
                    crossing[id(c)] = c.values[idx[cross]]
                print(f"  {which:10s} {c.label:3s} Omega {c.values[0, 1]:.3f}->{c.values[-1, 1]:.3f}: min|chi| "
                      f"{math.degrees(lo.min()):.2f}..{math.degrees(lo.max()):.2f}, max|chi| {math.degrees(hi.min()):.2f}.."
                      f"{math.degrees(hi.max()):.2f} deg; last point {math.degrees(lo[-1]):.2f}..{math.degrees(hi[-1]):.2f}; "
                      f"{'crosses chi*' if which == 'box' else 'would cross 11.31'} at {int(cross.sum())} of {len(idx)}; ends {c.end_status[0].name}/{c.end_status[1].name}")
        print("adaptive Dopri8 (rtol 1e-12) with difference Jacobians vs the fixed-step curves (A1 at the same Omega):")
        for which, label, j, frac in CHECKS:
            cs = [c for c in sets[which].curves if c.label == label and not c.symmetric]
            if len(cs) <= j:
                continue
            c = cs[j]
            k = min(int(frac * (len(c) - 1)), len(c) - 1)
            try:
                om, a1, a = adaptive_check(which, c, k)
                print(f"  {which:10s} {label:3s} Omega = {om:.5f}: A1 {a1:.8f} (curve) {a:.8f} (adaptive), "
                      f"difference {a - a1:+.1e}")
            except RuntimeError as e:
                print(f"  {which:10s} {label:3s} point {k}: adaptive check failed: {e}")

    from floodjax.plotting.bifurcation import plot_bifurcation_set
    from floodjax.plotting.reproduce import save_figure
    from floodjax.plotting.style import use_agg_if_headless

    use_agg_if_headless()
    import matplotlib.pyplot as plt

    OUT.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(1, 2, figsize=(13, 5.2), sharex=True, sharey=True)
    titles = {"simplified": "simplified model (3.15), calibrated coefficients",
              "box": "box-ship model (3.5), chosen geometry"}
    for ax, which in zip(axes, MODELS):
        plot_bifurcation_set(sets[which], ax=ax, title=f"A0 = 0: {titles[which]}", legend=True)
        ax.set_xlim(*BOUNDS["Omega"])
        ax.set_ylim(*BOUNDS["A1"])
        marked = [crossing[id(c)] for c in sets[which].curves if len(crossing.get(id(c), ()))]
        if marked:
            pts = np.concatenate(marked)
            ax.plot(pts[:, 1], pts[:, 0], "x", color="0.3", ms=5, label="orbit crosses χ*")
            ax.legend(fontsize=8)
        sets[which].save(OUT / f"box_vs_simplified_{which}.npz")
    path = save_figure(fig, OUT / "box_vs_simplified_fig10b.png")
    print(f"figure written to {path}")
    return sets


if __name__ == "__main__":
    main()
