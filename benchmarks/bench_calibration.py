"""Benchmark: the cost of differentiating located bifurcation points, and the calibration of
the flooded ship to Fig. 12c against a derivative-free search (issue 11, item 7).

    PYTHONPATH=. python benchmarks/bench_calibration.py [--repeat 5] [--nm-max 1500]

1. **Gradient vs location.** For the lower fold G¹ and the torus point H¹ of the flooded
   ship (Ω = 3.5, A0 = 1, provisional coefficients, 60 fixed Dopri8 steps per period):
   re-locating the point after a parameter change (Newton from the previous solution;
   the value alone) against re-locating it *and* getting its derivative with respect to
   the four free parameters (forward mode, one compiled program) or to all 14 (reverse
   mode, ``jax.value_and_grad``), and against central differences (2 × 4 re-locations).
   Warm timings (best of `--repeat`), compile time apart.
2. **Calibration from a good start** (10 % away from the optimum in every coefficient):
   ``calibrate`` (Levenberg–Marquardt with implicit derivatives) against
   ``scipy.optimize.minimize(method="Nelder-Mead")`` over the same targets, re-located
   from the previous evaluation by the same compiled Newton (value only), run until it
   reaches the final cost of Levenberg–Marquardt (×1.001) or its budget. Evaluations,
   wall and CPU time, side by side in one process with warm compiled programs.

The machine may be shared: the script prints the load average, wall and CPU times.
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np


def _load():
    return f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPU threads"


def _best(f, repeat):
    ts, cs = [], []
    out = None
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        out = f()
        ts.append(time.perf_counter() - t)
        cs.append(time.process_time() - c)
    return out, min(ts), min(cs)


def bench_gradient(repeat):
    import jax
    import jax.numpy as jnp

    import floodjax as fj
    from floodjax.calibration import paper
    from floodjax.calibration.targets import Context
    from floodjax.continuation import map_system
    from floodjax.continuation.extended import set_parameters

    model = fj.FloodedShip()
    p = fj.default_params(preset="provisional")
    system = map_system(model)
    ctx = Context(model, system)
    targets = paper.fig12c_targets()
    names = ("alpha0", "alpha2", "c1", "c2")
    print(f"\n1. gradient of a located point vs locating it (flooded ship, 60 steps/period; {_load()})")
    print(f"{'point':6s} {'locate':>10s} {'+ d/d4 (fwd)':>14s} {'ratio':>6s} {'+ d/d14 (rev)':>14s} {'ratio':>6s}"
          f" {'central diff. (8)':>18s} {'compile loc/fwd/rev [s]':>24s}")
    for t in (targets[0], targets[2]):
        st0 = t.find(ctx, p)
        at = jnp.asarray(t.at_values())

        def val(q, st):
            return t.evaluate(ctx, q, st, at)[0]

        loc = jax.jit(val)
        fwd = jax.jit(jax.jacfwd(lambda y, st: val(set_parameters(p, names, y), st)))
        rev = jax.jit(jax.value_and_grad(val))
        st = {k: jnp.asarray(v) for k, v in st0.items()}
        # a parameter change of 1e-3 (relative) from where the point was located: Newton needs
        # the iterations of a calibration step
        q = p.replace(alpha0=p.alpha0 * 1.001, c2=p.c2 * 0.999)
        y = jnp.asarray([float(q.get(n)) for n in names])
        comp = []
        for f, args in ((loc, (q, st)), (fwd, (y, st)), (rev, (q, st))):
            c0 = time.perf_counter()
            jax.block_until_ready(f(*args))
            comp.append(time.perf_counter() - c0)
        _, t_loc, _ = _best(lambda: jax.block_until_ready(loc(q, st)), repeat)
        _, t_fwd, _ = _best(lambda: jax.block_until_ready(fwd(y, st)), repeat)
        _, t_rev, _ = _best(lambda: jax.block_until_ready(rev(q, st)), repeat)
        print(f"{t.bif_kind.symbol + '1':6s} {t_loc * 1e3:8.1f}ms {t_fwd * 1e3:12.1f}ms {t_fwd / t_loc:6.2f} "
              f"{t_rev * 1e3:12.1f}ms {t_rev / t_loc:6.2f} {8 * t_loc * 1e3:16.1f}ms "
              f"{comp[0]:8.1f}/{comp[1]:.1f}/{comp[2]:.1f}")
        # the derivative agrees with central differences of re-located points
        d = np.asarray(fwd(y, st))
        h = 1e-5
        fd = []
        for k in range(len(names)):
            e = np.zeros(len(names))
            e[k] = h * max(abs(float(y[k])), 0.1)
            vp = float(loc(set_parameters(p, names, jnp.asarray(y + e)), st))
            vm = float(loc(set_parameters(p, names, jnp.asarray(y - e)), st))
            fd.append((vp - vm) / (2 * e[k]))
        print(f"       max relative difference, implicit vs central differences: "
              f"{np.max(np.abs(d - fd) / np.maximum(np.abs(d), 1e-12)):.1e}")


def bench_calibration(nm_max):
    import jax.numpy as jnp
    from scipy.optimize import minimize

    import floodjax as fj
    from floodjax.calibration import CalibrationOptions, calibrate, paper
    from floodjax.calibration.calibrate import _Evaluator, _weights
    from floodjax.calibration.targets import Context
    from floodjax.continuation import map_system

    model = fj.FloodedShip()
    p = fj.default_params()
    system = map_system(model)
    free = paper.design_box(p.sigma)
    targets = paper.fig12c_targets()
    cons = [paper.positive_water_stiffness(model, p)]
    # the calibrated optimum (docs/calibration.md) and a start 10 % away in every coefficient
    y_opt = np.array([1.658, -2.654, 0.0, 0.4675])
    y0 = y_opt * np.array([1.1, 0.9, 1.0, 1.1]) + np.array([0.0, 0.0, 0.1, 0.0])
    print(f"\n2. calibration to Fig. 12c from a good start {y0.round(4).tolist()} ({_load()})")
    # warm the compiled programs (a calibration with one iteration), timed apart
    t = time.perf_counter()
    calibrate(model, p, targets, free, starts=np.asarray([y0]), constraints=cons, system=system,
              options=CalibrationOptions(max_iterations=1))
    print(f"   compile + one iteration: {time.perf_counter() - t:.1f} s")
    t, c = time.perf_counter(), time.process_time()
    res = calibrate(model, p, targets, free, starts=np.asarray([y0]), constraints=cons, system=system)
    lm_wall, lm_cpu = time.perf_counter() - t, time.process_time() - c
    print(f"   Levenberg-Marquardt: cost {res.cost:.6g}, max |error| {res.max_abs_error:.4g}, "
          f"{res.stats['iterations']} iterations, {res.stats['n_evaluations']} target evaluations "
          f"(value + 4 derivatives each), {lm_wall:.1f} s wall, {lm_cpu:.1f} s CPU, {res.status.name}")

    # Nelder-Mead over the same re-located targets (value-only programs, warm starts chained)
    ctx = Context(model, system)
    ev = _Evaluator(ctx, targets, free, p)
    import jax

    vals = [jax.jit(lambda q, st, at, t=t: t.evaluate(ctx, q, st, at)) for t in targets]
    states = ev.find(y0)
    w = _weights(targets)
    tv = np.asarray([t.value for t in targets])
    count = {"n": 0}
    lo = np.array([f.low for f in free])
    hi = np.array([f.high for f in free])

    def cost(y):
        y = np.clip(y, lo, hi)
        if not all(cn.satisfied(ev.params_at(y)) for cn in cons):
            return 1e10
        q = ev.params_at(y)
        out, new = [], []
        for f, t, st in zip(vals, targets, states):
            stj = {k: jnp.asarray(v) for k, v in st.items()}
            v, ns, status = f(q, stj, jnp.asarray(t.at_values()))
            count["n"] += 1
            if int(status) != 0 or not math.isfinite(float(v)):
                return 1e10
            out.append(float(v))
            new.append({k: np.asarray(vv) for k, vv in ns.items()})
        states[:] = new  # the next evaluation starts from this one's points
        r = w * (np.asarray(out) - tv)
        return 0.5 * float(r @ r)

    target_cost = res.cost * 1.001
    best = {"c": math.inf}

    class Reached(Exception):
        pass

    def cb(xk):
        c_ = cost(xk)
        best["c"] = min(best["c"], c_)
        if c_ <= target_cost:
            raise Reached

    cost(y0)
    t, c = time.perf_counter(), time.process_time()
    try:
        r = minimize(cost, y0, method="Nelder-Mead", bounds=list(zip(lo, hi)), callback=cb,
                     options=dict(maxfev=nm_max, xatol=1e-10, fatol=1e-12, adaptive=True))
        nm_cost, reached = r.fun, r.fun <= target_cost
    except Reached:
        nm_cost, reached = best["c"], True
    nm_wall, nm_cpu = time.perf_counter() - t, time.process_time() - c
    n_nm = count["n"] // len(targets)
    print(f"   Nelder-Mead:         cost {nm_cost:.6g} ({'reached' if reached else 'did NOT reach'} the LM cost x1.001), "
          f"{n_nm} cost evaluations ({count['n']} target evaluations, value only), {nm_wall:.1f} s wall, "
          f"{nm_cpu:.1f} s CPU")
    print(f"   ratio Nelder-Mead / Levenberg-Marquardt: {n_nm / max(res.stats['n_evaluations'] / len(targets), 1):.1f}x "
          f"evaluations, {nm_wall / lm_wall:.1f}x wall, {nm_cpu / lm_cpu:.1f}x CPU")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--nm-max", type=int, default=1500, help="Nelder-Mead budget of cost evaluations")
    ap.add_argument("--skip-gradient", action="store_true")
    args = ap.parse_args()
    from floodjax.continuation import enable_compilation_cache

    enable_compilation_cache()
    import jax

    print(f"device: {jax.devices()[0].platform}; {_load()} (a shared machine: compare the CPU times)")
    if not args.skip_gradient:
        bench_gradient(args.repeat)
    bench_calibration(args.nm_max)


if __name__ == "__main__":
    main()
