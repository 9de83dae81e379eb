"""Benchmark: the RBF model of the roll record (paper §2, Figs 5–7), floodjax against scipy.

On the same data (the synthetic tank record: FloodedShip at Ω = 3.5, A0 = 1.0, A1 = 0.7,
roll in degrees every 0.05 s; n = 4, τ = 7, one-sample horizon; 1000 training delay
vectors spread over 3000 samples; held-out error on 2000 later delay vectors):

1. **Closed-form fit.** floodjax's smoothing RBI with 200 k-means centres (one Cholesky
   solve of the 205 × 205 normal equations; and the whole closed-form fit with centre
   selection and the 11-point width validation) against
   ``scipy.interpolate.RBFInterpolator(kernel="gaussian", smoothing=λ, degree=1)``, which
   solves the same regularised problem with every one of the 1000 training points a
   centre (a 1005 × 1005 dense system). scipy's shape parameter ε (B = ε²) is chosen on
   the same validation block over the same kind of grid; the timed scipy fit is the one
   at its best ε. Times and held-out one-step RRMSE side by side.
2. **optax refinement** (variable projection, up to 300 Adam steps with early stopping):
   time and held-out error, against the closed forms.
3. **Free run and spectrum.** 3000 free-run iterations plus the Lyapunov spectrum of the
   fitted map (2000 transient + 20000 averaged iterations, Jacobians by jax.jacfwd, QR by
   floodjax's shared accumulator), against the straightforward scipy/numpy route: the
   scipy interpolator called once per iteration for the free run, and the spectrum with
   Jacobians by central differences (2n calls per iteration, batched) and numpy QR —
   timed on a shorter run and extrapolated per iteration.
4. **The whole Figs 5–7 pipeline** warm: closed form + refinement + free run + RRMSE
   (400 starts × 400 steps, with the local-linear baseline) + spectrum. Target: < 10 s.

Run from the repository root: ``PYTHONPATH=. python benchmarks/bench_rbf.py``
(``--repeat N`` repeats each timing and reports the best and the range). OpenBLAS (used by
numpy, scipy and JAX's CPU LAPACK calls alike) runs with ``--blas-threads`` threads,
default 1, set before numpy loads unless OPENBLAS_NUM_THREADS is already set: on a
shared machine its spinning threads made a 205 × 205 Cholesky 100× slower.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time


def _blas_threads() -> str:
    for i, a in enumerate(sys.argv):
        if a == "--blas-threads" and i + 1 < len(sys.argv):
            return sys.argv[i + 1]
        if a.startswith("--blas-threads="):
            return a.split("=", 1)[1]
    return "1"


if __name__ == "__main__" and "OPENBLAS_NUM_THREADS" not in os.environ:
    os.environ["OPENBLAS_NUM_THREADS"] = _blas_threads()

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from floodjax.rbf import (  # noqa: E402
    FitOptions,
    LocalLinearPredictor,
    RefineOptions,
    fit_rbf,
    free_run,
    model_spectrum,
    rrmse_curve,
    ship_roll_record,
    solve_weights,
)
from floodjax.rbf.fit import _prepare  # noqa: E402
from floodjax.timeseries import delay_embed  # noqa: E402

DIM, LAG, H, M, N_TRAIN, STRIDE, LAM = 4, 7, 1, 200, 1000, 3, 0.01


def _timeit(fn, repeat):
    ts = []
    out = None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        jax.block_until_ready(out) if isinstance(out, jax.Array) else None
        ts.append(time.perf_counter() - t)
    return out, min(ts), max(ts)


def _fmt(best, worst):
    return f"{best * 1e3:9.1f} ms (range {best * 1e3:.1f}–{worst * 1e3:.1f})" if best < 1 else \
        f"{best:9.2f} s  (range {best:.2f}–{worst:.2f})"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--blas-threads", default="1", help="OpenBLAS threads (default 1; see the module docstring)")
    args = ap.parse_args()
    R = args.repeat
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"device: {jax.devices()[0].device_kind} ({jax.devices()[0].platform}), {os.cpu_count()} CPU cores "
          f"visible, load average {load:.1f}; OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}; "
          f"float64; repeats {R} (best and range reported)")
    rec = ship_roll_record(12000)
    x, dt = rec.values, rec.sampling_interval
    opts = FitOptions(n_centres=M, n_train=N_TRAIN, smoothing=LAM, stride=STRIDE, horizon=H, refine=None)
    # held-out delay vectors: 2000 rows after everything the fit sees
    fit0 = fit_rbf(x, DIM, LAG, options=opts, sampling_interval=dt)
    span = (DIM - 1) * LAG
    E = np.asarray(delay_embed(x, DIM, LAG))
    test_rows = np.arange(fit0.first_unseen, fit0.first_unseen + 2000)
    Ute, yte = E[test_rows], x[test_rows + span + H]
    sd = float(np.std(x))

    def held_out(pred):
        return float(np.sqrt(np.mean((np.asarray(pred) - yte) ** 2)) / sd)

    print("\n1. closed-form fit: 1000 training points, λ = 0.01")
    _, _, _, off, sc, Ztr, ttr, Zva, tva = _prepare(x, DIM, LAG, opts)
    net = fit0.network
    C, B = net.centres, net.width
    Ztr_j, ttr_j = jnp.asarray(Ztr), jnp.asarray(ttr)
    solve = jax.jit(lambda Z, t, C, B: solve_weights(Z, t, C, B, LAM))
    jax.block_until_ready(solve(Ztr_j, ttr_j, C, B))
    _, b1, w1 = _timeit(lambda: solve(Ztr_j, ttr_j, C, B)[0], R)
    fit_rbf(x, DIM, LAG, options=opts, sampling_interval=dt)  # warm
    f_cf, b2, w2 = _timeit(lambda: fit_rbf(x, DIM, LAG, options=opts, sampling_interval=dt), R)
    e_cf = held_out(f_cf.network.predict(Ute))
    print(f"  floodjax one solve (200 centres, fixed B)        {_fmt(b1, w1)}")
    print(f"  floodjax closed-form fit (k-means + 11 widths)   {_fmt(b2, w2)}   held-out RRMSE {e_cf:.3g}")

    from scipy.interpolate import RBFInterpolator

    Xtr = Ztr * sc + off
    ytr = ttr * sc + off
    Xva, yva = Zva * sc + off, tva * sc + off
    eps0 = math.sqrt(float(B)) / sc  # floodjax's validated width, in the record's units

    def scipy_validated():
        best = None
        for f in 2.0 ** np.arange(-3, 4):
            e_ = eps0 * math.sqrt(f)
            it = RBFInterpolator(Xtr, ytr, kernel="gaussian", epsilon=e_, smoothing=LAM, degree=1)
            ev = float(np.sqrt(np.mean((it(Xva) - yva) ** 2)) / sd)
            if best is None or ev < best[0]:
                best = (ev, e_)
        return best

    best, b3v, w3v = _timeit(scipy_validated, R)
    eps = best[1]
    interp, b3, w3 = _timeit(lambda: RBFInterpolator(Xtr, ytr, kernel="gaussian", epsilon=eps, smoothing=LAM,
                                                     degree=1), R)
    e_sp = held_out(interp(Ute))
    _, b4, w4 = _timeit(lambda: interp(Ute), R)
    print(f"  scipy RBFInterpolator (1000 centres), one fit    {_fmt(b3, w3)}   held-out RRMSE {e_sp:.3g}"
          f"   (ε by validation over 7 values)")
    print(f"  scipy fit with ε by validation (7 fits + evals)  {_fmt(b3v, w3v)}")
    print(f"  scipy evaluation of 2000 held-out points         {_fmt(b4, w4)}")
    f_eval = jax.jit(lambda U: net.predict(U))
    jax.block_until_ready(f_eval(jnp.asarray(Ute)))
    _, b5, w5 = _timeit(lambda: f_eval(jnp.asarray(Ute)), R)
    print(f"  floodjax evaluation of 2000 held-out points      {_fmt(b5, w5)}")
    print(f"  ratios (scipy / floodjax): validated fit {b3v / b2:.2f}x; one fit / one solve {b3 / b1:.1f}x; "
          f"held-out evaluation {b4 / b5:.0f}x; held-out error floodjax/scipy {e_cf / e_sp:.2f}")

    print("\n2. optax refinement (variable projection, ≤ 300 Adam steps, early stopping)")
    ropts = opts.replace(refine=RefineOptions())
    fit_rbf(x, DIM, LAG, options=ropts, sampling_interval=dt)  # warm
    f_rf, b6, w6 = _timeit(lambda: fit_rbf(x, DIM, LAG, options=ropts, sampling_interval=dt), R)
    e_rf = held_out(f_rf.network.predict(Ute))
    print(f"  closed form + refinement                         {_fmt(b6, w6)}   held-out RRMSE {e_rf:.3g} "
          f"({f_rf.refine_steps} steps; validation {f_rf.closed_form.validation_rrmse:.3g} -> "
          f"{f_rf.refined.validation_rrmse:.3g})")
    print(f"  refinement alone ≈ {(b6 - b2) * 1e3:.0f} ms, {(b6 - b2) / max(f_rf.refine_steps, 1) * 1e3:.2f} ms/step")

    print("\n3. free run (3000 iterations) and spectrum (2000 transient + 20000 averaged)")
    netf = f_cf.network
    s0 = f_cf.last_state
    free_run(netf, s0, 3000)
    model_spectrum(netf, s0, n_transient=2000, n_average=20000)
    run, b7, w7 = _timeit(lambda: free_run(netf, s0, 3000), R)
    spec, b8, w8 = _timeit(lambda: model_spectrum(netf, s0, n_transient=2000, n_average=20000), R)
    print(f"  floodjax free run                                {_fmt(b7, w7)}")
    print(f"  floodjax spectrum (22-state map, 4 exponents)    {_fmt(b8, w8)}   λ per s {np.round(spec.per_second, 3)}")

    L = (DIM - 1) * LAG + 1
    idx = np.arange(0, L, LAG)

    def scipy_free_run(n):
        s = s0.copy()
        out = np.empty(n)
        for i in range(n):
            v = float(interp(s[idx][None])[0])
            s = np.concatenate([s[1:], [v]])
            out[i] = v
        return out

    n_fr = 300
    _, b9, w9 = _timeit(lambda: scipy_free_run(n_fr), 1)
    print(f"  scipy free run, {n_fr} iterations timed           {_fmt(b9, w9)} -> 3000: {b9 * 3000 / n_fr:.2f} s")

    def scipy_spectrum(n_tr, n_av, h=1e-4):
        s = s0.copy()
        Q = np.eye(L, DIM)
        acc = np.zeros(DIM)
        for i in range(n_tr + n_av):
            u = s[idx]
            if i >= n_tr:
                P = np.concatenate([u[None] + h * np.eye(DIM), u[None] - h * np.eye(DIM), u[None]])
                vals = interp(P)
                grad = (vals[:DIM] - vals[DIM:2 * DIM]) / (2 * h)
                v = float(vals[-1])
                J = np.zeros((L, L))
                J[np.arange(L - 1), np.arange(1, L)] = 1.0
                J[-1, idx] = grad
                Q, Rm = np.linalg.qr(J @ Q)
                acc += np.log(np.abs(np.diag(Rm)))
            else:
                v = float(interp(u[None])[0])
            s = np.concatenate([s[1:], [v]])
        return np.sort(acc / n_av)[::-1]

    n_tr, n_av = 50, 250
    lam_sp, b10, w10 = _timeit(lambda: scipy_spectrum(n_tr, n_av), 1)
    per_it = b10 / (n_tr + n_av)
    est = per_it * 22000
    print(f"  scipy spectrum, {n_tr}+{n_av} iterations timed     {_fmt(b10, w10)} -> 22000: {est:.1f} s "
          f"(per iteration {per_it * 1e3:.2f} ms)")
    print(f"  ratio scipy/floodjax, free run + spectrum: {(b9 * 3000 / n_fr + est) / (b7 + b8):.0f}x")

    print("\n4. the whole Figs 5–7 pipeline, warm (fit + refinement + free run + RRMSE with baseline + spectrum)")

    def pipeline():
        fit = fit_rbf(x, DIM, LAG, options=ropts, sampling_interval=dt)
        run = free_run(fit.network, fit.last_state, 3000)
        c = rrmse_curve(fit.network, x, max_steps=400, n_starts=400, first=fit.first_unseen)
        ll = LocalLinearPredictor.from_series(x, DIM, LAG, horizon=H, rows=fit.train_rows, stride=STRIDE)
        cb = rrmse_curve(ll, x, max_steps=400, n_starts=400, first=fit.first_unseen, sampling_interval=dt)
        sp = model_spectrum(fit.network, fit.last_state, n_transient=2000, n_average=20000)
        return fit, run, c, cb, sp

    pipeline()
    parts = {}
    for _ in range(R):
        t = time.perf_counter()
        fit = fit_rbf(x, DIM, LAG, options=ropts, sampling_interval=dt)
        parts.setdefault("fit", []).append(time.perf_counter() - t)
        t = time.perf_counter()
        free_run(fit.network, fit.last_state, 3000)
        parts.setdefault("free run", []).append(time.perf_counter() - t)
        t = time.perf_counter()
        rrmse_curve(fit.network, x, max_steps=400, n_starts=400, first=fit.first_unseen)
        parts.setdefault("RRMSE (network)", []).append(time.perf_counter() - t)
        t = time.perf_counter()
        ll = LocalLinearPredictor.from_series(x, DIM, LAG, horizon=H, rows=fit.train_rows, stride=STRIDE)
        rrmse_curve(ll, x, max_steps=400, n_starts=400, first=fit.first_unseen, sampling_interval=dt)
        parts.setdefault("RRMSE (local linear)", []).append(time.perf_counter() - t)
        t = time.perf_counter()
        model_spectrum(fit.network, fit.last_state, n_transient=2000, n_average=20000)
        parts.setdefault("spectrum", []).append(time.perf_counter() - t)
    total = [sum(v[i] for v in parts.values()) for i in range(R)]
    for k, v in parts.items():
        print(f"  {k:22s} {_fmt(min(v), max(v))}")
    print(f"  total                  {_fmt(min(total), max(total))}   (target < 10 s)")


if __name__ == "__main__":
    main()
