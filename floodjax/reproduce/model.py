"""§3–4: the still-water heels, Fig. 9 (potential energies) and Figs 10–14 (bifurcations and
chaos of the simplified model), with the flooded ship of the run's preset.

Methods: static equilibria and linearised natural frequencies of P1 (eq. 3.11); periodic
solutions as fixed points of the stroboscopic map T (eq. 4.1) by Newton's method and their
continuation with Floquet multipliers (Kawakami 1984), two-parameter curves of the
saddle-node, period-doubling and Neimark–Sacker points and their codimension-two points
(Kuznetsov 2004); brute-force stroboscopic sweeps and Lyapunov spectra on the tangent flow
with QR re-orthonormalisation (Benettin et al. 1980; Shimada & Nagashima 1979). See
docs/continuation.md and docs/lyapunov.md.
"""

from __future__ import annotations

import numpy as np

from . import params as P
from .job import Comparison, FigureJob, JobContext, JobOutput

#: the paper's still-water heel angles at A0 = 0, 0.5, 1.0 (§4a) [deg]
PAPER_HEELS = {0.0: 15.4, 0.5: 18.5, 1.0: 20.6}
#: Fig. 12c / §4b: G¹ at A1 = 0.03 and 0.14, H¹ at 0.37 (Ω = 3.5, A0 = 1.0) [s⁻²]
PAPER_FIG12C = {"G¹ lower fold": 0.03, "G¹ upper fold": 0.14, "H¹ (Neimark–Sacker)": 0.37}
#: §4a: "the bifurcation curves come down to the small value of A1" near these Ω [rad/s]
PAPER_RESONANCES = {0.5: (1.5, 3.2, 6.5), 1.0: (1.9, 3.8, 7.7)}
#: Fig. 13: the chaotic attractor at A1 = 0.6 (Ω = 3.5, A0 = 1.0)
PAPER_FIG13_A1 = 0.6
#: values printed with two decimals are read to ±0.01
TWO_DIGITS = 0.01
HEEL_TOLERANCE = 0.1  # deg: printed to one decimal
RESONANCE_TOLERANCE = 0.2  # rad/s: "Ω ≃ 1.9" read off a figure
#: |λ1| below this [1/s] reads as zero (a torus), as in docs/calibration.md
ZERO_EXPONENT = 1e-3


def _heel(params):
    from ..models.flooded_ship import static_equilibria

    return max((e for e in static_equilibria(params) if e.stable), key=lambda e: e.phi)


# --------------------------------------------------------------------------- heels


def _heel_parameters(preset):
    return {f"A0 = {a0}": P.ship(preset, A0=a0, A1=0.0) for a0 in PAPER_HEELS}


def _heels(ctx: JobContext) -> JobOutput:
    from ..plotting.reproduce import figure_panels

    rows, phis, freqs = [], [], []
    for (name, p), (a0, paper) in zip(ctx.parameters.items(), PAPER_HEELS.items()):
        e = _heel(p)
        phis.append(e.phi_deg)
        freqs.append(np.asarray(e.natural_frequencies, dtype=float))
        rows.append(Comparison(f"still-water heel φ0 at A0 = {a0}", paper, float(e.phi_deg), "deg",
                               tolerance=HEEL_TOLERANCE, note="static_equilibria (γ2, γ4 are derived from these angles)"))
    fig, (ax,) = figure_panels(1, panel_size=(6.0, 4.0))
    phi = np.linspace(-35, 35, 701)
    for (name, p), a0 in zip(ctx.parameters.items(), PAPER_HEELS):
        from ..models.flooded_ship import restoring_potential

        r = np.radians(phi)
        V = np.asarray(restoring_potential(r, 0.0 * r, p)) - a0 * r
        ax.plot(phi, V, label=f"A0 = {a0} s⁻²")
    for a0, paper in PAPER_HEELS.items():
        ax.axvline(paper, color="0.7", lw=0.8, ls="--")
    ax.set_xlabel("φ [deg]")
    ax.set_ylabel("P1(φ, 0) − A0 φ [s⁻²]")
    ax.set_title("§4a: still-water heel (grey dashed: the paper's 15.4°, 18.5°, 20.6°)", fontsize=9)
    ax.legend(fontsize=8)
    return JobOutput(fig, rows, {"heel_deg": np.asarray(phis), "natural_frequencies": np.asarray(freqs)})


# --------------------------------------------------------------------------- Fig. 9


def _fig9_parameters(preset):
    from ..models.box_ship import default_box_params

    return {"box ship (P0)": default_box_params(), "flooded ship (P1)": P.ship(preset, A0=0.0, A1=0.0)}


def _minimum(fun, x0):
    import jax
    import scipy.optimize

    f = jax.jit(fun)
    g = jax.jit(jax.grad(fun))
    r = scipy.optimize.minimize(lambda x: float(f(x)), np.asarray(x0, float), jac=lambda x: np.asarray(g(x)),
                                method="BFGS", options={"gtol": 1e-12})
    return np.asarray(r.x), float(r.fun)


def _fig9(ctx: JobContext) -> JobOutput:
    import jax
    import jax.numpy as jnp

    from ..models.box_ship import potential_static
    from ..models.flooded_ship import restoring_potential
    from ..plotting.reproduce import figure_panels, plot_potential_contours

    box, shipp = ctx.parameters["box ship (P0)"], ctx.parameters["flooded ship (P1)"]
    n, lim = ctx.sizes["grid"], ctx.sizes["range_deg"]
    deg = np.linspace(-lim, lim, n)
    PH, CH = np.meshgrid(np.radians(deg), np.radians(deg))

    def p0(q):
        return potential_static(q, box)

    def p1(q):
        return restoring_potential(q[0], q[1] - q[0], shipp)  # θ = χ − φ (fixed-frame water surface)

    grid = jnp.stack([PH.ravel(), CH.ravel()], axis=1)
    rows, panels, arrays, shape_ok = [], [], {"phi_deg": deg, "chi_deg": deg}, []
    for key, fun, label in (("P0", p0, "P0 = Ps + Pw of the box model (eq. 3.1)"),
                            ("P1", p1, "P1 of the simplified model (eq. 3.11)")):
        vals = np.asarray(jax.vmap(fun)(grid)).reshape(PH.shape)
        origin = float(fun(jnp.zeros(2)))
        qmin, pmin = _minimum(fun, np.radians([15.0, 15.0]))
        depth = origin - pmin
        saddle = np.linalg.eigvalsh(np.asarray(jax.hessian(fun)(jnp.zeros(2))))
        hess_min = np.linalg.eigvalsh(np.asarray(jax.hessian(fun)(jnp.asarray(qmin))))
        arrays[key] = vals
        panels.append(((vals - origin) / depth, label, np.degrees(qmin)))  # 0 at the saddle, −1 at the minima
        phi_min, chi_min = np.degrees(qmin)
        rows.append(Comparison(f"{key}: heeled minimum φ", PAPER_HEELS[0.0], float(phi_min), "deg",
                               tolerance=HEEL_TOLERANCE,
                               note="the paper's still-water heel φe = 15.4°; "
                               + ("the box's KG is chosen to give it" if key == "P0" else "γ2 is derived from it")))
        rows.append(Comparison(f"{key}: water surface horizontal at the minimum (χ − φ)", 0.0, float(chi_min - phi_min),
                               "deg", tolerance=HEEL_TOLERANCE, note="eq. (3.10): ∂P0/∂χ ∝ φ − χ"))
        rows.append(Comparison(f"{key}: well depth P(0, 0) − P(min); Hessian eigenvalues at the minimum", "not stated",
                               f"{depth:.4f} s⁻²; {hess_min[0]:.3g}, {hess_min[1]:.3g} s⁻²/rad²"))
        shape_ok.append(bool(saddle[0] < 0 < saddle[1] and hess_min[0] > 0 and abs(phi_min - PAPER_HEELS[0.0]) <= 0.5))
    rows.append(Comparison("P1 keeps P0's two heeled wells and upright saddle", "'similar' contours (Fig. 9)",
                           "yes" if all(shape_ok) else "no", agrees=all(shape_ok),
                           note="both: a minimum near (±15.4°, ±15.4°) and a saddle (one negative Hessian eigenvalue) "
                           "at the origin"))
    fig, axes = figure_panels(2, panel_size=(5.6, 5.2))
    for ax, (scaled, label, qm) in zip(axes, panels):
        plot_potential_contours(deg, deg, scaled, ax=ax, step=ctx.sizes["step"], vmax=1.0, title=label,
                                minima=[tuple(qm), tuple(-qm)])
    fig.suptitle("Fig. 9: potential energy in the (φ, χ) plane; contours every 0.05 of the well depth", fontsize=10)
    return JobOutput(fig, rows, arrays, ["The paper's contour step 0.05 is in its own (unstated) normalisation; "
                                         "floodjax draws (P − P(0,0)) / well depth every 0.05."])


# --------------------------------------------------------------------------- Fig. 12c


def _fig12c_parameters(preset):
    return {"flooded ship": P.ship(preset, Omega=3.5, A0=1.0, A1=0.0)}


def _fig12c(ctx: JobContext) -> JobOutput:
    from ..continuation import BifurcationKind, continue_branch, map_system
    from ..models.flooded_ship import FloodedShip
    from ..plotting.bifurcation import plot_branch
    from ..plotting.reproduce import figure_panels

    p = ctx.parameters["flooded ship"]
    heel = _heel(p)
    branch = continue_branch(map_system(FloodedShip()), p, np.array([heel.phi, 0.0, 0.0, 0.0]), "A1",
                             bounds={"A1": (0.0, 0.8)}, second_parameter="Omega")
    folds = sorted(branch.special(BifurcationKind.FOLD), key=lambda s: s.parameters["A1"])
    torus = branch.special(BifurcationKind.NEIMARK_SACKER)
    found = {"G¹ lower fold": folds[0] if folds else None, "G¹ upper fold": folds[-1] if len(folds) > 1 else None,
             "H¹ (Neimark–Sacker)": torus[0] if torus else None}
    rows = []
    for name, paper in PAPER_FIG12C.items():
        sp = found[name]
        note = "continue_branch from the static heel"
        if sp is not None:
            note += f"; φ = {np.degrees(sp.state[0]):.2f}°"
            if sp.kind == BifurcationKind.NEIMARK_SACKER:
                note += f", angle {sp.angle_deg:.1f}°, {sp.criticality.value}"
        rows.append(Comparison(f"{name}, A1", paper, None if sp is None else float(sp.parameters["A1"]), "s⁻²",
                               tolerance=TWO_DIGITS, note=note))
    fig, (ax,) = figure_panels(1, panel_size=(7.0, 5.0))
    plot_branch(branch, "phi", ax=ax)
    for a1 in PAPER_FIG12C.values():
        ax.axvline(a1, color="0.75", lw=0.8, ls="--")
    ax.set_xlim(0, 0.8)
    ax.set_title(f"Fig. 12c: period-1 solution, Ω = 3.5, A0 = 1.0 ({ctx.preset}); grey: the paper's G¹, G¹, H¹",
                 fontsize=9)
    arrays = {"A1": np.asarray(branch.values), "states": np.asarray(branch.states)}
    return JobOutput(fig, rows, arrays)


# --------------------------------------------------------------------------- Fig. 12a/b


def _fig12ab(ctx: JobContext) -> JobOutput:
    from ..lyapunov import LyapunovOptions
    from ..models.flooded_ship import FloodedShip
    from ..plotting.lyapunov import plot_bifurcation_diagram, plot_exponents
    from ..plotting.reproduce import figure_panels
    from ..sweep import SweepDirection, SweepOptions, brute_force_sweep, sweep_lyapunov

    model = FloodedShip()
    p = ctx.parameters["flooded ship"]
    values = np.linspace(0.0, 0.8, ctx.sizes["n_values"])
    step = float(values[1] - values[0])
    sweep = brute_force_sweep(model, p, "A1", values,
                              options=SweepOptions(directions=(SweepDirection.UP, SweepDirection.DOWN),
                                                   n_transient=ctx.sizes["n_transient"], n_samples=31))
    lyap = sweep_lyapunov(model, sweep, options=LyapunovOptions(n_transient=0, n_align=10,
                                                                 n_average=ctx.sizes["n_average"]))
    lam1 = np.asarray(lyap.exponents[0, :, 0])
    phi = np.asarray(sweep.component("phi", degrees=True))  # (sweeps, values, samples) [deg]
    med = np.median(phi[0], axis=1)
    big = np.flatnonzero((np.abs(np.diff(med)) > 3.0) & (values[1:] < 0.3))
    tol = max(TWO_DIGITS, step)
    rows = [
        Comparison("jump of the period-1 response on the increasing sweep (upper G¹)", 0.14,
                   None if big.size == 0 else float(values[big[0] + 1]), "s⁻²", tolerance=tol,
                   note=f"first A1 < 0.3 where the stroboscopic median jumps by more than 3° from the previous value "
                   f"(grid step {step:.3f}: the fold lies in the step before)"),
    ]
    lost = np.flatnonzero((lam1 >= -ZERO_EXPONENT) & (values > 0.2))
    rows.append(Comparison("loss of the attracting period-1 response on the increasing sweep (H¹)", 0.37,
                           None if lost.size == 0 else float(values[lost[0]]), "s⁻²", tolerance=tol,
                           note=f"first A1 > 0.2 with λ1 ≥ −{ZERO_EXPONENT:g} 1/s (a stable period-1 solution has λ1 < 0; "
                           "λ1 ≈ 0 on a torus, > 0 in chaos)"))
    chaotic = values[lam1 > 0.01]
    rows.append(Comparison("onset of chaos (λ1 > 0.01 1/s) on the increasing sweep", 0.37,
                           None if chaotic.size == 0 else float(chaotic.min()), "s⁻²", tolerance=tol,
                           note="the paper: 'chaotic responses with the positive Lyapunov exponent can be found for "
                           "A1 > 0.37'"))
    frac = float(np.mean(lam1[values > 0.37] > 0.01)) if np.any(values > 0.37) else float("nan")
    rows.append(Comparison("share of A1 > 0.37 that is chaotic", "'the chaotic solution is found in the wide regions'",
                           f"{frac:.0%}", agrees=bool(frac >= 0.5), note="agreement: at least half of the grid"))
    fig, (a, b) = figure_panels(2, ncols=1, panel_size=(8.0, 4.0))
    plot_bifurcation_diagram(sweep, "phi", ax=a, title="Fig. 12a: stroboscopic φ(t0 + k·2π/Ω), k = 0…30")
    plot_exponents(values, lyap, parameter="A1", sweep_labels=["A1 increasing", "A1 decreasing"], ax=b,
                   title=f"Fig. 12b: Lyapunov exponents ({ctx.preset})")
    return JobOutput(fig, rows, {"A1": values, "phi": phi, "exponents": np.asarray(lyap.exponents)})


# --------------------------------------------------------------------------- Fig. 13


def _fig13_parameters(preset):
    return {"flooded ship": P.ship(preset, Omega=3.5, A0=1.0, A1=PAPER_FIG13_A1)}


def _fig13(ctx: JobContext) -> JobOutput:
    from ..flow import simulate
    from ..lyapunov import LyapunovOptions, lyapunov_spectrum
    from ..models.flooded_ship import FloodedShip
    from ..plotting.lyapunov import plot_delay_attractor
    from ..plotting.reproduce import figure_panels

    model, p = FloodedShip(), ctx.parameters["flooded ship"]
    spec = lyapunov_spectrum(model, p, options=LyapunovOptions(n_transient=ctx.sizes["n_transient"],
                                                                 n_average=ctx.sizes["n_average"]))
    per = 40  # samples per forcing period, so τ = T/4 is 10 samples
    T = 2 * np.pi / float(p.Omega)
    ts = np.arange(ctx.sizes["n_periods"] * per + 1) * (T / per)
    traj = simulate(model, p, spec.state, t1=float(ts[-1]), t0=0.0, ts=ts)
    phi_deg = np.asarray(traj.degrees("phi"))
    lam = np.asarray(spec.exponents)
    fig, (ax,) = figure_panels(1, three_d=(0,), panel_size=(6.4, 5.6))
    plot_delay_attractor(phi_deg, per // 4, ax=ax, title=f"Fig. 13: A1 = {PAPER_FIG13_A1}, Ω = 3.5, A0 = 1.0, "
                         f"τ = ¼·2π/Ω ({ctx.preset}); λ1 = {lam[0]:.3f} 1/s")
    rows = [
        Comparison("chaotic at A1 = 0.6 (largest Lyapunov exponent > 0.01 1/s)", "chaotic", f"λ1 = {lam[0]:+.4f} 1/s",
                   agrees=bool(lam[0] > 0.01), note="tangent-flow spectrum, QR every forcing period"),
        Comparison("Kaplan–Yorke dimension (stroboscopic map)", "not stated", f"{spec.kaplan_yorke_dimension():.3f}"),
    ]
    return JobOutput(fig, rows, {"phi_deg": phi_deg, "exponents": lam})


# --------------------------------------------------------------------------- Figs 10, 11, 14


def _local_minima(c):
    a, om = c.values[:, 0], c.values[:, 1]
    return [(float(om[k]), float(a[k])) for k in range(1, len(a) - 1) if a[k] <= a[k - 1] and a[k] <= a[k + 1]]


def _fig10_parameters(preset):
    return {"flooded ship": P.ship(preset, A0=0.0, A1=0.0)}


def _fig10(ctx: JobContext) -> JobOutput:
    from ..continuation import BifurcationKind, ContinuationOptions, Seed, bifurcation_set, half_period_map
    from ..models.flooded_ship import FloodedShip
    from ..plotting.bifurcation import plot_bifurcation_set
    from ..plotting.reproduce import figure_panels

    p = ctx.parameters["flooded ship"]
    heel = _heel(p)
    Q = half_period_map(FloodedShip())
    omegas = tuple(ctx.sizes["seeds"])
    seeds = [Seed(w, np.array([heel.phi, 0.0, 0.0, 0.0]), period=2) for w in omegas]
    seeds += [Seed(omegas[-1], np.zeros(4), period=1)]
    bset = bifurcation_set(Q, p, "Omega", "A1", bounds={"Omega": (1.0, 8.0), "A1": (0.0, 0.8)}, seeds=seeds,
                           max_period=ctx.sizes["max_period"],
                           curve_options=ContinuationOptions(max_points=ctx.sizes["max_points"]))
    rows = [Comparison("still-water heel φ0 at A0 = 0", 15.4, float(heel.phi_deg), "deg", tolerance=HEEL_TOLERANCE)]
    cod2 = [sp for sp in bset.special_points if sp.located and sp.kind in (
        BifurcationKind.GENERALIZED_PERIOD_DOUBLING, BifurcationKind.FOLD_FLIP)]
    near = min(cod2, key=lambda s: abs(s.parameters["Omega"] - 5.0)) if cod2 else None
    rows.append(Comparison("point 'a' (saddle-node meets period doubling), Ω", 5.0,
                           None if near is None else float(near.parameters["Omega"]), "rad/s", tolerance=0.25,
                           note="the located GPD / fold–flip point nearest Ω = 5 ('near Ω = 5.0')"
                           + ("" if near is None else f": {near.label} at A1 = {near.parameters['A1']:.4f}")))
    two = [c for c in bset.curves if c.solution_period == 2]
    inside = [c.label for c in two if np.any((c.values[:, 1] >= 4.0) & (c.values[:, 1] <= 5.0) &
                                             (c.values[:, 0] >= 0.05) & (c.values[:, 0] <= 0.4))]
    computed = ctx.sizes["max_period"] >= 2
    rows.append(Comparison("period-2 curves (G², I², H²) through (Ω, A1) = (4.0–5.0, 0.05–0.4)", "G², I², H²",
                           (", ".join(sorted(set(inside))) or "none") if computed else "not computed (quick: period 1)",
                           agrees=bool(inside) if computed else None,
                           note="curves of the period-2 solutions with points in that window"))
    fig, (a1, a2) = figure_panels(2, panel_size=(7.0, 5.4))
    plot_bifurcation_set(bset, ax=a1, title=f"Fig. 10a: A0 = 0 ({ctx.preset})")
    plot_bifurcation_set(bset, ax=a2, title="Fig. 10b: enlarged near Ω = 5", legend=False)
    a2.set_xlim(4.0, 6.0)
    a2.set_ylim(0.0, 0.4)
    notes = [f"{len(bset.curves)} curves; failures: {len(bset.failures)}"]
    return JobOutput(fig, rows, _curve_arrays(bset), notes)


def _curve_arrays(bset):
    out = {}
    for i, c in enumerate(bset.curves):
        out[f"curve{i:02d}_{c.label}"] = np.asarray(c.values[:, :2])
    return out


def _fig11_parameters(preset):
    return {f"A0 = {a0}": P.ship(preset, A0=a0, A1=0.0) for a0 in (0.5, 1.0)}


def _fig11(ctx: JobContext) -> JobOutput:
    from ..continuation import ContinuationOptions, Seed, bifurcation_set, map_system
    from ..models.flooded_ship import FloodedShip
    from ..plotting.bifurcation import plot_bifurcation_set
    from ..plotting.reproduce import figure_panels

    system = map_system(FloodedShip())
    cases = ctx.sizes["cases"]
    fig, axes = figure_panels(len(PAPER_RESONANCES), panel_size=(7.0, 5.4))
    rows, arrays, notes = [], {}, []
    for ax, (a0, paper) in zip(axes, PAPER_RESONANCES.items()):
        p = ctx.parameters[f"A0 = {a0}"]
        heel = _heel(p)
        w = np.asarray(heel.natural_frequencies, dtype=float)
        linear = sorted({float(w[0]) / 2, float(w[0]), float(w[1])})
        case = cases[str(a0)]
        bset = bifurcation_set(system, p, "Omega", "A1", bounds={"Omega": tuple(case["omega"]), "A1": (0.0, 0.8)},
                               seeds=[Seed(s, np.array([heel.phi, 0, 0, 0])) for s in case["seeds"]],
                               max_period=ctx.sizes["max_period"],
                               curve_options=ContinuationOptions(max_points=ctx.sizes["max_points"]))
        tips = sorted((om, a, c.label) for c in bset.curves for om, a in _local_minima(c))
        lo, hi = case["omega"]
        for target in paper:
            cand = [t for t in tips if abs(t[0] - target) <= 2 * RESONANCE_TOLERANCE]
            best = min(cand, key=lambda t: abs(t[0] - target)) if cand else None
            if lo <= target <= hi:
                rows.append(Comparison(
                    f"A0 = {a0}: curves come down near Ω ≈ {target}", target, None if best is None else best[0], "rad/s",
                    tolerance=RESONANCE_TOLERANCE,
                    note="local minimum of A1 along a G/I/H curve" + ("" if best is None else
                                                                      f" ({best[2]}, A1 = {best[1]:.3f})")))
            near_lin = min(linear, key=lambda x: abs(x - target))
            rows.append(Comparison(f"A0 = {a0}: linear resonance near Ω ≈ {target}", target, near_lin, "rad/s",
                                   tolerance=RESONANCE_TOLERANCE,
                                   note="natural frequencies ω1, ω2 of the heeled equilibrium and ω1/2 "
                                   f"({', '.join(f'{x:.2f}' for x in linear)})"))
        plot_bifurcation_set(bset, ax=ax, title=f"Fig. 11{'a' if a0 == 0.5 else 'b'}: A0 = {a0} ({ctx.preset})")
        for k, v in _curve_arrays(bset).items():
            arrays[f"A0_{a0}_{k}"] = v
        notes.append(f"A0 = {a0}: Ω ∈ [{lo}, {hi}], seeds at Ω = {list(case['seeds'])}, {len(bset.curves)} curves, "
                     f"{len(bset.failures)} failures")
    return JobOutput(fig, rows, arrays, notes)


def _fig14(ctx: JobContext) -> JobOutput:
    from ..continuation import (BifurcationKind, ContinuationOptions, Seed, bifurcation_set, fold_curve_from_gpd,
                                half_period_map)
    from ..models.flooded_ship import FloodedShip
    from ..plotting.bifurcation import plot_bifurcation_set
    from ..plotting.reproduce import figure_panels

    p = ctx.parameters["flooded ship"]
    heel = _heel(p)
    Q = half_period_map(FloodedShip())
    seeds = [Seed(w, np.array([heel.phi, 0.0, 0.0, 0.0]), period=2) for w in ctx.sizes["seeds"]]
    copt = ContinuationOptions(max_points=ctx.sizes["max_points"])
    bset = bifurcation_set(Q, p, "Omega", "A1", bounds={"Omega": (3.0, 6.5), "A1": (0.0, 0.8)}, seeds=seeds,
                           max_period=ctx.sizes["max_period"], curve_options=copt)
    curves, notes = list(bset.curves), []
    if ctx.sizes["follow_gpd"]:
        for c in list(curves):
            if c.kind != BifurcationKind.PERIOD_DOUBLING:
                continue
            for sp in c.special(BifurcationKind.GENERALIZED_PERIOD_DOUBLING):
                if not sp.located:
                    continue
                try:
                    curves.append(fold_curve_from_gpd(c, sp, bounds=dict(bset.bounds), options=copt))
                except (ValueError, RuntimeError) as e:
                    notes.append(f"no fold curve from the GPD at Ω = {sp.parameters['Omega']:.4f}: {e}")
    bset = bset.replace(curves=curves)
    per = {}
    for c in curves:
        for sp in c.special_points:
            if sp.located:
                per.setdefault(int(c.solution_period), []).append(f"{sp.label} Ω = {sp.parameters['Omega']:.3f}, "
                                                                  f"A1 = {sp.parameters['A1']:.3f}")
    periods = sorted({int(c.solution_period) for c in curves})
    rows = []
    for N in (2, 4, 8):
        computed = ctx.sizes["max_period"] >= N
        pts = per.get(N, [])
        rows.append(Comparison(f"codimension-two points on period-{N} curves", "present ('a', 'b', 'c')",
                               (f"{len(pts)}: " + "; ".join(pts[:3]) if pts else "none") if computed else
                               f"not computed (periods ≤ {ctx.sizes['max_period']} in this mode)",
                               agrees=bool(pts) if computed else None, note=f"curves of periods {periods}"))
    fig, (ax,) = figure_panels(1, panel_size=(8.0, 5.6))
    plot_bifurcation_set(bset, ax=ax, title=f"Fig. 14: period-2, 4, 8 curves at A0 = 0 ({ctx.preset})")
    notes.append(f"{len(curves)} curves; failures: {len(bset.failures)}")
    return JobOutput(fig, rows, _curve_arrays(bset), notes)


JOBS = (
    FigureJob("heel", "§4a: still-water heel angles", "The constant heel angle in still water under the constant "
              "moment A0: 15.4°, 18.5° and 20.6° at A0 = 0, 0.5 and 1.0.", _heels, _heel_parameters,
              quick={}, full={}, estimate_s=(3, 3)),
    FigureJob("fig9", "Fig. 9: potential energy P0 and P1", "Contours of the box model's potential P0 = Ps + Pw and "
              "of the simplified model's P1 in the (φ, χ) plane: P1 keeps P0's two heeled wells and upright saddle.",
              _fig9, _fig9_parameters, quick={"grid": 81, "range_deg": 30.0, "step": 0.05},
              full={"grid": 241, "range_deg": 30.0, "step": 0.05}, estimate_s=(8, 10)),
    FigureJob("fig10", "Fig. 10: two-parameter diagram at A0 = 0", "Saddle-node (G), period-doubling (I) and "
              "Neimark–Sacker (H) curves of the period-1 and -2 solutions in the (Ω, A1) plane at A0 = 0 (15.4° heel); "
              "they coexist in (4.0–5.0, 0.05–0.4); point 'a' near Ω = 5 is a codimension-two point.", _fig10,
              _fig10_parameters, quick={"seeds": (5.0,), "max_period": 1, "max_points": 25},
              full={"seeds": (2.5, 3.5, 5.0), "max_period": 2, "max_points": 400}, estimate_s=(60, 900)),
    FigureJob("fig11", "Fig. 11: two-parameter diagrams at A0 = 0.5 and 1.0", "The same curves at A0 = 0.5 (18.5° heel) "
              "and 1.0 (20.6°): they come down to small A1 near the resonances Ω ≈ 1.5, 3.2, 6.5 and 1.9, 3.8, 7.7.",
              _fig11, _fig11_parameters,
              quick={"cases": {"0.5": {"omega": (2.8, 4.0), "seeds": (3.0,)}, "1.0": {"omega": (3.2, 4.4),
                                                                                      "seeds": (3.5,)}},
                     "max_period": 1, "max_points": 25},
              full={"cases": {"0.5": {"omega": (1.0, 8.0), "seeds": (1.5, 2.5, 3.0, 4.5, 6.5)},
                              "1.0": {"omega": (1.2, 9.0), "seeds": (1.9, 2.5, 3.5, 5.0, 7.7)}},
                    "max_period": 2, "max_points": 600}, estimate_s=(60, 1200)),
    FigureJob("fig12ab", "Fig. 12a, b: one-parameter diagram and Lyapunov exponents", "Stroboscopic roll angles and "
              "Lyapunov exponents as A1 goes 0 → 0.8 and back at Ω = 3.5, A0 = 1.0: bifurcations at A1 = 0.14 and 0.37, "
              "chaos for A1 > 0.37.", _fig12ab, _fig12c_parameters,
              quick={"n_values": 17, "n_transient": 80, "n_average": 30},
              full={"n_values": 161, "n_transient": 150, "n_average": 500}, estimate_s=(45, 400)),
    FigureJob("fig12c", "Fig. 12c: the period-1 branch", "The roll angle of the period-1 fixed point against A1 at "
              "Ω = 3.5, A0 = 1.0: folds G¹ at A1 = 0.03 and 0.14 (hysteresis), Neimark–Sacker H¹ at 0.37.", _fig12c,
              _fig12c_parameters, quick={}, full={}, estimate_s=(40, 40)),
    FigureJob("fig13", "Fig. 13: a chaotic attractor", "The chaotic attractor at A1 = 0.6 (Ω = 3.5, A0 = 1.0) in delay "
              "coordinates (φ(t), φ(t+τ), φ(t+2τ)), τ = ¼·2π/Ω, like the tank record's Fig. 2.", _fig13,
              _fig13_parameters, quick={"n_transient": 50, "n_average": 50, "n_periods": 60},
              full={"n_transient": 300, "n_average": 2000, "n_periods": 400}, estimate_s=(20, 60)),
    FigureJob("fig14", "Fig. 14: a chain of codimension-two points", "Curves of the period-2, -4 and -8 solutions near "
              "point 'a' of Fig. 10b: codimension-two points 'a', 'b', 'c' along a period-doubling cascade.", _fig14,
              _fig10_parameters, quick={"seeds": (5.0,), "max_period": 2, "max_points": 20, "follow_gpd": False},
              full={"seeds": (3.5, 4.0, 4.5, 5.0, 5.5), "max_period": 8, "max_points": 400, "follow_gpd": True},
              estimate_s=(60, 1500)),
)
