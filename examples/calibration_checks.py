"""The calibrated flooded ship against everything else the paper reports (issue 11, item 4).

The calibration (examples/calibration_paper.py) fits σ²α0, α2, c1, c2 to the three
bifurcation values of Fig. 12c only. This script checks the calibrated ship against the
paper's other statements and prints paper vs floodjax (docs/calibration.md tabulates them):

1. the still-water heels 15.4°, 18.5°, 20.6° at A0 = 0, 0.5, 1.0 (§4a);
2. Fig. 12c itself, recomputed by continuation with the default integrator (the angle and
   criticality of H¹ besides the values);
3. Fig. 12b/13: the largest Lyapunov exponent λ1 against A1 at Ω = 3.5, A0 = 1 ("chaotic
   responses with the positive Lyapunov exponent can be found for A1 > 0.37") and the
   spectrum and Kaplan–Yorke dimension of the attractor at A1 = 0.6 (Fig. 13);
4. Fig. 11: where the curves of the (Ω, A1) plane come down to small A1 ("Ω ≃ 1.5, 3.2
   and 6.5" at A0 = 0.5, "1.9, 3.8 and 7.7" at A0 = 1.0): the local minima of A1 along
   every G, I, H curve found from seed lines over a wide Ω range, and the primary tip
   polished by Newton on its extended system (floodjax.continuation.implicit.locate_tip);
5. Fig. 10b: coexisting period-1 and period-2 solutions in (Ω, A1) = (4.0–5.0, 0.05–0.4) at
   A0 = 0, by brute-force sweeps in A1 upward and downward (and from two starts) at five
   frequencies, with the period of every stroboscopic set detected;
6. Fig. 14: the chain of codimension-two points of the period-2, -4 and -8 solutions at
   A0 = 0 (the cascade I¹ → I² → I⁴ → I⁸ with every curve continued, as in
   examples/fig14_codim2_chain.py).

Run:  PYTHONPATH=. python examples/calibration_checks.py [sections, e.g. 1 2 3]
      (FLOODJAX_QUICK=1: a smoke run of sections 1 and 2)
Writes $FLOODJAX_OUT (default ./out)/calibration_checks.json.
"""

import os
import sys
import time
from pathlib import Path

import numpy as np

import floodjax as fj
from floodjax.continuation import (
    BifurcationKind,
    ContinuationOptions,
    Seed,
    bifurcation_set,
    continue_branch,
    enable_compilation_cache,
    half_period_map,
    map_system,
)
from floodjax.io import to_jsonable, write_json

QUICK = bool(os.environ.get("FLOODJAX_QUICK"))
OUT = Path(os.environ.get("FLOODJAX_OUT", "out"))
B = BifurcationKind


def params_of(**kw):
    return fj.default_params(preset=os.environ.get("FLOODJAX_PRESET", "calibrated"), **kw)


def heels():
    out = {}
    for a0, paper in ((0.0, 15.4), (0.5, 18.5), (1.0, 20.6)):
        e = max((e for e in fj.static_equilibria(params_of(A0=a0, A1=0.0)) if e.stable), key=lambda e: e.phi)
        out[a0] = dict(paper=paper, floodjax=round(e.phi_deg, 3), natural_frequencies=e.natural_frequencies.tolist())
        print(f"  heel at A0 = {a0}: {e.phi_deg:.3f} deg (paper {paper}); natural frequencies "
              f"{np.round(e.natural_frequencies, 3).tolist()} rad/s")
    return out


def fig12c():
    p = params_of(Omega=3.5, A0=1.0, A1=0.0)
    heel = max(e.phi for e in fj.static_equilibria(p) if e.stable)
    br = continue_branch(map_system(fj.FloodedShip()), p, np.array([heel, 0, 0, 0]), "A1", bounds={"A1": (0.0, 0.8)})
    pts = []
    for sp in br.special_points:
        print("  " + sp.describe() + f", phi = {np.degrees(sp.state[0]):.2f} deg")
        pts.append(dict(kind=sp.kind.value, A1=sp.parameters["A1"], angle_deg=sp.angle_deg,
                        criticality=None if sp.criticality is None else sp.criticality.value,
                        phi_deg=float(np.degrees(sp.state[0]))))
    return pts


def lyapunov():
    import jax.numpy as jnp

    A1 = np.round(np.arange(0.30, 0.8001, 0.02), 3)
    opts = fj.LyapunovOptions(n_transient=300, n_average=2000, n_exponents=1)
    p = params_of(Omega=3.5, A0=1.0).replace(A1=jnp.asarray(A1))
    sp = fj.lyapunov_spectrum(fj.FloodedShip(), p, options=opts)
    lam = np.asarray(sp.exponents)[:, 0]
    chaotic = [float(a) for a, lv in zip(A1, lam) if lv > 0.01]
    for a, lv in zip(A1, lam):
        print(f"  A1 = {a:.2f}: lambda1 = {lv:+.4f} 1/s")
    full = fj.lyapunov_spectrum(fj.FloodedShip(), params_of(Omega=3.5, A0=1.0, A1=0.6),
                                options=fj.LyapunovOptions(n_transient=300, n_average=4000))
    ex = np.asarray(full.exponents)
    ky = fj.kaplan_yorke_dimension(ex)
    print(f"  Fig. 13 (A1 = 0.6): spectrum {np.round(ex, 4).tolist()} 1/s, Kaplan-Yorke dimension {ky:.3f}")
    return dict(A1=A1.tolist(), lambda1=lam.tolist(), chaotic_A1=chaotic, fig13_spectrum=ex.tolist(), fig13_ky=ky)


def _local_minima(c):
    a, om = c.values[:, 0], c.values[:, 1]
    ks = [k for k in range(1, len(a) - 1) if a[k] <= a[k - 1] and a[k] <= a[k + 1]]
    return [(float(om[k]), float(a[k])) for k in ks]


def fig11():
    out = {}
    cases = {1.0: dict(omega=(1.2, 9.0), seeds=(1.9, 2.5, 3.5, 5.0, 7.7), paper=(1.9, 3.8, 7.7)),
             0.5: dict(omega=(1.0, 8.0), seeds=(1.5, 2.5, 3.0, 4.5, 6.5), paper=(1.5, 3.2, 6.5))}
    for A0, case in cases.items():
        p = params_of(A0=A0, A1=0.0)
        heel = max(e.phi for e in fj.static_equilibria(p) if e.stable)
        t = time.perf_counter()
        bset = bifurcation_set(map_system(fj.FloodedShip()), p, "Omega", "A1",
                               bounds={"Omega": case["omega"], "A1": (0.0, 0.8)},
                               seeds=[Seed(s, np.array([heel, 0, 0, 0])) for s in case["seeds"]], max_period=2,
                               curve_options=ContinuationOptions(max_points=600))
        tips = []
        for c in bset.curves:
            for om, a in _local_minima(c):
                tips.append(dict(curve=c.label, Omega=om, A1=a))
        tips.sort(key=lambda d: d["Omega"])
        print(f"  A0 = {A0}: {len(bset.curves)} curves ({time.perf_counter() - t:.0f} s); local minima of A1 "
              f"(paper: curves come down near Omega = {case['paper']}):")
        for d in tips:
            print(f"    {d['curve']:4s} Omega = {d['Omega']:.3f}  A1 = {d['A1']:.4f}")
        out[A0] = dict(paper=case["paper"], tips=tips, failures=[str(f) for f in bset.failures])
    # the primary resonance tip polished by Newton on the tip system
    from floodjax.calibration import paper as cal_paper
    from floodjax.calibration.targets import Context

    ctx = Context(fj.FloodedShip(), map_system(fj.FloodedShip()))
    for t in cal_paper.resonance_tip_targets():
        try:
            st = t.find(ctx, params_of())
            import jax.numpy as jnp

            v, new, status = t.evaluate(ctx, params_of(), {k: jnp.asarray(x) for k, x in st.items()},
                                        jnp.asarray(t.at_values()))
            z = np.asarray(new["z"])
            print(f"  {t.name}: Omega = {z[5]:.4f}, A1_min = {z[4]:.5f} (tip system, status {int(status)})")
            out[f"tip_A0_{t.at['A0']}"] = dict(Omega=float(z[5]), A1=float(z[4]), paper=t.value)
        except Exception as e:  # noqa: BLE001 (a check: report and go on)
            print(f"  {t.name}: not located ({e})")
    return out


def fig10b():
    import jax.numpy as jnp

    from floodjax.sweep import SweepOptions, detect_period

    omegas = np.array([4.0, 4.25, 4.5, 4.75, 5.0])
    A1 = np.round(np.arange(0.02, 0.4501, 0.01), 3)
    p = params_of(A0=0.0).replace(Omega=jnp.asarray(omegas))
    heel = max(e.phi for e in fj.static_equilibria(params_of(A0=0.0, A1=0.0)) if e.stable)
    found = {}
    for label, u0 in (("heel", np.array([heel, 0, 0, 0])), ("upright", np.array([0.02, 0, 0, 0]))):
        sw = fj.brute_force_sweep(fj.FloodedShip(), p, "A1", A1, u0=u0,
                                  options=SweepOptions(n_transient=300, n_samples=64))
        smp = np.asarray(sw.samples)  # (S, V, K, n)
        S, V, K, n = smp.shape
        per = np.asarray(detect_period(jnp.asarray(smp.transpose(2, 3, 0, 1).reshape(K, n, S * V)), max_period=16,
                                       tol=1e-5)).reshape(S, V)
        for s in range(S):
            found[(label, sw.directions[s], s // 2)] = per[s]
    coexist = []
    for i, om in enumerate(omegas):
        for j, a in enumerate(A1):
            ps = {int(v[j]) for (lab, d, k), v in found.items() if k == i}
            if 1 in ps and 2 in ps:
                coexist.append((float(om), float(a)))
    print(f"  (Omega, A1) grid points with coexisting period-1 and period-2 attractors: {len(coexist)}")
    if coexist:
        oms = sorted({c[0] for c in coexist})
        for om in oms:
            a = [c[1] for c in coexist if c[0] == om]
            print(f"    Omega = {om}: A1 in [{min(a):.2f}, {max(a):.2f}] ({len(a)} points)")
    return dict(coexist=coexist, omegas=omegas.tolist(), A1=A1.tolist())


def fig14():
    from floodjax.continuation import fold_curve_from_gpd

    p = params_of(A0=0.0, A1=0.0)
    heel = max(e.phi for e in fj.static_equilibria(p) if e.stable)
    Q = half_period_map(fj.FloodedShip())
    seeds = [Seed(w, np.array([heel, 0, 0, 0]), period=2) for w in (3.5, 4.0, 4.5, 5.0, 5.5)]
    copt = ContinuationOptions(max_points=400)
    bset = bifurcation_set(Q, p, "Omega", "A1", bounds={"Omega": (3.0, 6.5), "A1": (0.0, 0.8)}, seeds=seeds,
                           max_period=8, curve_options=copt)
    curves = list(bset.curves)
    # every generalized period doubling starts a fold curve of the doubled period (as in
    # examples/fig14_codim2_chain.py)
    for c in list(curves):
        if c.kind != B.PERIOD_DOUBLING:
            continue
        for sp in c.special(B.GENERALIZED_PERIOD_DOUBLING):
            if not sp.located:
                continue
            try:
                g = fold_curve_from_gpd(c, sp, bounds=dict(bset.bounds), options=copt)
                curves.append(g)
                print(f"  {g.label} from the {sp.label} at Omega = {sp.parameters['Omega']:.4f}: {len(g)} points")
            except Exception as e:  # noqa: BLE001 (a check: report and go on)
                print(f"  no fold curve from the GPD at Omega = {sp.parameters['Omega']:.4f}: {e}")
    for c in curves:
        om, a1 = c.values[:, 1], c.values[:, 0]
        print(f"  {c.label:4s} {len(c):4d} points  Omega {om.min():.3f}..{om.max():.3f}  A1 {a1.min():.4f}..{a1.max():.4f}  "
              f"ends {', '.join(s.name for s in c.end_status)}")
    for f in bset.failures:
        print(f"  failure: {f}")
    per = {}
    for c in curves:
        for sp in c.special_points:
            if sp.located:
                per.setdefault(c.solution_period, []).append(
                    dict(curve=c.label, kind=sp.label, Omega=sp.parameters["Omega"], A1=sp.parameters["A1"]))
    for N in sorted(per):
        print(f"  period {N}: {len(per[N])} codimension-two points")
        for d in per[N]:
            print(f"    {d['kind']:5s} on {d['curve']:4s} Omega = {d['Omega']:.4f}  A1 = {d['A1']:.4f}")
    periods = sorted({c.solution_period for c in curves})
    print(f"  curves of periods {periods} ({len(curves)} curves); failures: {len(bset.failures)}")
    return dict(points=per, curve_periods=periods, failures=[str(f) for f in bset.failures])


SECTIONS = {1: ("heel angles", heels), 2: ("Fig. 12c", fig12c), 3: ("Lyapunov exponents (Figs 12b, 13)", lyapunov),
            4: ("resonance tips (Fig. 11)", fig11), 5: ("coexistence at A0 = 0 (Fig. 10b)", fig10b),
            6: ("codimension-two chain (Fig. 14)", fig14)}


def main(sections=None):
    if not QUICK:
        enable_compilation_cache()
    if sections is None:
        sections = (1, 2) if QUICK else tuple(SECTIONS)
    results = {}
    for k in sections:
        name, f = SECTIONS[k]
        t = time.perf_counter()
        print(f"{k}. {name}")
        results[name] = f()
        print(f"   ({time.perf_counter() - t:.0f} s)")
    OUT.mkdir(parents=True, exist_ok=True)
    write_json(OUT / "calibration_checks.json", to_jsonable({str(k): v for k, v in results.items()}))
    return results


if __name__ == "__main__":
    main(tuple(int(a) for a in sys.argv[1:]) or None)
