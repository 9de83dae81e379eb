"""Benchmark: the box-ship model's hot paths, before and after the closed-form field.

Three models side by side in one process, each on the same integrator settings:

- ``BoxShipLagrangian``: the box model as it was before issue 15 (Lagrange's equations by
  autodiff of the energies at every evaluation, diffrax's stage loop: "before");
- ``BoxShip``: eqs. (3.5)–(3.8) in closed form in the fused Runge–Kutta kernels ("after");
- ``FloodedShip``: the simplified model, the target (the box at most 3× its cost per step).

Timed: a fixed-step simulation (100 periods, Dopri8 60 steps per period: cost per step),
one Poincaré map with its 4×4 Jacobian (60 steps per period), Newton for a period-1 orbit
(``find_periodic_orbit``, 60 steps per period), a Lyapunov spectrum (200 + 500 periods,
10 steps per period; the Lagrangian is skipped there unless ``--lagrangian-lyapunov``: its
fused lanes compile for minutes) and, with ``--scan``, a 64×64 λ1 scan
(``LargestExponent``, 200 + 500 periods). Each line prints the first call (compile + run,
wall and CPU) and the best warm call, and the ratios box/flooded and before/after.

With ``--crossing``: the survival check behind ``BoxShip.crossing_steps_per_period``
(16×16 grid of the default window, 300 periods from the rest state: fixed Dopri8 and Tsit5
steps at a constant h·ω_s against adaptive Dopri8 at rtol = atol = 1e-9; a point "fails" when
its state leaves the validity range or becomes non-finite). With ``--scan`` the box's
64×64 λ1 scan runs both ways: 10 steps per period everywhere (the old default) and the
constant step of ``crossing_steps_per_period`` per point with Tsit5 (what ``floodjax scan``
does).

With ``--accuracy``: the one-period accuracy check behind ``BoxShip.steps_per_period``
(attractor states of the default box over Ω ∈ {1.5, 2, 3.5, 5, 7}, A1 ∈ {0.1, 0.3, 0.5,
0.7, 1.0}; max-norm error of one period against 1000 steps, rolled stages).

Run: ``PYTHONPATH=. python benchmarks/bench_box_ship.py [--quick] [--scan] [--accuracy]``.
The machine may be shared: the load average is printed; compare ratios, not absolutes.
"""

from __future__ import annotations

import argparse
import math
import os
import time

import diffrax
import jax
import jax.numpy as jnp
import numpy as np

import floodjax as fj
from floodjax.flow import explicit_tableau, fixed_step_solve
from floodjax.lyapunov import LyapunovOptions, lyapunov_spectrum
from floodjax.models.box_ship import BoxShipLagrangian


def timed(fn, repeat):
    """(first wall, first CPU, best warm wall) of fn() with block_until_ready."""
    t, c = time.perf_counter(), time.process_time()
    jax.block_until_ready(fn())
    first, first_cpu = time.perf_counter() - t, time.process_time() - c
    best = math.inf
    for _ in range(repeat):
        t = time.perf_counter()
        jax.block_until_ready(fn())
        best = min(best, time.perf_counter() - t)
    return first, first_cpu, best


def models(A1):
    return {
        "flooded_ship": (fj.FloodedShip(), fj.default_params(A1=A1)),
        "box_ship (after)": (fj.BoxShip(), fj.default_box_params(A1=A1)),
        "box_lagrangian (before)": (BoxShipLagrangian(), fj.default_box_params(A1=A1)),
    }


def report(name, rows, per=None):
    print(f"\n{name}")
    for label, (first, cpu, best) in rows.items():
        extra = f", {best / per * 1e6:.2f} µs per step" if per else ""
        print(f"  {label:26s} first call {first:7.2f} s wall ({cpu:6.2f} s CPU); warm {best * 1e3:9.3f} ms{extra}")
    f = rows.get("flooded_ship")
    a = rows.get("box_ship (after)")
    b = rows.get("box_lagrangian (before)")
    if f and a:
        print(f"  box/flooded warm: {a[2] / f[2]:.2f}x   (target <= 3)")
    if a and b:
        print(f"  before/after warm: {b[2] / a[2]:.1f}x   first call: {b[0] / a[0]:.1f}x")


def accuracy_check():
    m = fj.BoxShip()
    tab = explicit_tableau(diffrax.Dopri8())
    base = fj.default_box_params()
    u_rest = m.rest_state(base)
    states, pars = [], []
    for W in (1.5, 2.0, 3.5, 5.0, 7.0):
        for A in (0.1, 0.3, 0.5, 0.7, 1.0):
            p = base.replace(Omega=W, A1=A)
            tr = fj.simulate(m, p, u_rest, n_periods=60, n_save=2)
            u = np.asarray(tr.us[-1])
            if int(tr.status) == 0 and np.all(np.isfinite(u)):
                states.append(u)
                pars.append((W, A))
    U = jnp.asarray(np.array(states))
    PW = jnp.asarray([q[0] for q in pars])
    PA = jnp.asarray([q[1] for q in pars])

    def one(n):
        @jax.jit
        def f(U, PW, PA):
            def g(u, W, A):
                p = base.replace(Omega=W, A1=A)
                T = 2 * jnp.pi / W
                return fixed_step_solve(m.vector_field, 60 * T, 61 * T, u, p, n, tab, rolled=True)

            return jax.vmap(g)(U, PW, PA)

        return np.asarray(f(U, PW, PA))

    ref = one(1000)
    ns = (10, 15, 20, 30, 40, 60, 80, 120)
    res = {n: np.max(np.abs(one(n) - ref), axis=1) for n in ns}
    print("\none-period max-norm error of Dopri8 (n steps/period) against 1000 steps, default box, attractor states")
    print("   Ω    A1 " + " ".join(f"{n:>8d}" for n in ns) + "   steps_per_period(1e-9)")
    for i, (W, A) in enumerate(pars):
        spp = m.steps_per_period(base.replace(Omega=W, A1=A))
        print(f"  {W:3.1f}  {A:3.1f} " + " ".join(f"{res[n][i]:8.1e}" for n in ns) + f"   {spp}")


def scan_bench(opts):
    """The 64×64 λ1 scans (one call each, compilation included: what a user waits for), on
    all local devices: flooded ship and box at 10 Dopri8 steps per period (the old box
    default), and the box at its constant step with Tsit5 (what ``floodjax scan`` does)."""
    from floodjax.scan import LargestExponent

    def once(fn):
        t, c = time.perf_counter(), time.process_time()
        out = fn()
        return out, time.perf_counter() - t, time.process_time() - c

    g = 64
    print(f"\n64x64 λ1 scans (LargestExponent, 200 + 10 + 500 periods; {len(jax.local_devices())} device(s); one call "
          "each, compilation included)")
    for label, (m, p) in models(0.0).items():
        if "lagrangian" in label:
            continue
        lo, hi = m.parameter_window["Omega"]
        om, a1 = np.meshgrid(np.linspace(lo, hi, g), np.linspace(0.0, 0.8, g))
        pts = {"Omega": om.ravel(), "A1": a1.ravel()}
        runs = [("10 Dopri8 steps/period", LargestExponent(opts), None)]
        if label.startswith("box"):
            steps = m.crossing_steps_per_period(p, pts["Omega"])
            runs.append((f"Tsit5, constant step ({steps.min()}–{steps.max()} steps/period, mean {steps.mean():.1f})",
                         LargestExponent(opts.replace(solver=diffrax.Tsit5())), steps))
        for what, q, steps in runs:
            r, wall, cpu = once(lambda: fj.parameter_scan(m, p, points=pts, quantity=q, progress=False,
                                                          steps_per_period=steps))
            print(f"  {label:18s} {what}: {wall:6.1f} s wall, {cpu:6.1f} s CPU; {r.n_failed} of {g * g} points failed")


def crossing_check(products=(1.0, 0.5, 0.3), g=16, n_periods=300):
    """Survival of fixed Dopri8 and Tsit5 steps at a constant h·ω_s against adaptive steps."""
    from floodjax.flow import rk_step

    m = fj.BoxShip()
    base = fj.default_box_params(A1=0.0)
    ws = float(m.natural_frequencies(base)[1])
    om, a1 = np.meshgrid(np.linspace(2, 7, g), np.linspace(0, 0.8, g))
    W, A = om.ravel(), a1.ravel()
    u_rest = jnp.asarray(m.rest_state(base))

    def fixed(w, a, n, nmax, tab):  # n steps per period, a loop of nmax (lanes with their own n)
        p = base.replace(Omega=w, A1=a)
        h = 2 * jnp.pi / w / n

        def period(u, k):
            def step(u, j):
                un = rk_step(m.vector_field, (k * n + j) * h, u, h, p, tab)
                return jnp.where(j < n, un, u), None

            u, _ = jax.lax.scan(step, u, jnp.arange(nmax))
            return u, jnp.all(jnp.isfinite(u))

        _, ok = jax.lax.scan(period, u_rest, jnp.arange(n_periods))
        return jnp.all(ok)

    def adaptive(w, a):
        p = base.replace(Omega=w, A1=a)
        T = 2 * jnp.pi / w
        sol = diffrax.diffeqsolve(diffrax.ODETerm(m.vector_field), diffrax.Dopri8(), 0.0, n_periods * T, None, u_rest,
                                  p, saveat=diffrax.SaveAt(t1=True),
                                  stepsize_controller=diffrax.PIDController(rtol=1e-9, atol=1e-9, dtmax=T / 32),
                                  max_steps=n_periods * 300, throw=False)
        return jnp.all(jnp.isfinite(sol.ys)) & (sol.result == diffrax.RESULTS.successful)

    ad = np.asarray(jax.jit(jax.vmap(adaptive))(jnp.asarray(W), jnp.asarray(A)))
    print(f"\nsurvival over {n_periods} periods, {g}x{g} grid (Ω 2–7, A1 0–0.8), from the rest state")
    print(f"  adaptive Dopri8 (1e-9): {ad.sum()} of {g * g} stay valid")
    for solver in (diffrax.Dopri8(), diffrax.Tsit5()):
        tab = explicit_tableau(solver)
        for c in products:
            n = np.maximum(10, np.ceil(2 * np.pi * ws / (W * c))).astype(np.int32)
            ok = np.asarray(jax.jit(jax.vmap(lambda w, a, k: fixed(w, a, k, int(n.max()), tab)))(
                jnp.asarray(W), jnp.asarray(A), jnp.asarray(n)))
            print(f"  fixed {type(solver).__name__}, h·ω_s = {c}: {n.min()}–{n.max()} steps/period (mean "
                  f"{n.mean():.1f}); spurious failures (adaptive valid) {np.sum(~ok & ad)}; survives where adaptive "
                  f"fails {np.sum(ok & ~ad)}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats, no Newton")
    ap.add_argument("--scan", action="store_true", help="also time a 64x64 λ1 scan (box and flooded)")
    ap.add_argument("--accuracy", action="store_true", help="also print the one-period accuracy table")
    ap.add_argument("--crossing", action="store_true", help="also run the survival check of fixed steps across χ*")
    ap.add_argument("--only", choices=["scan", "crossing"], default=None, help="run only this part")
    ap.add_argument("--lagrangian-lyapunov", action="store_true", help="also time the Lagrangian's Lyapunov spectrum")
    a = ap.parse_args(argv)
    rep = 2 if a.quick else 5
    print(f"{os.cpu_count()} CPU cores; load average {os.getloadavg()[0]:.2f} (a shared machine: compare ratios)")

    if a.only == "crossing":
        crossing_check()
        return
    if a.only == "scan":
        scan_bench(LyapunovOptions(n_transient=200, n_average=500, steps_per_period=10))
        return
    n_per, spp = 100, 60
    fixed = fj.IntegratorOptions(steps_per_period=spp)
    rows = {}
    for label, (m, p) in models(0.3).items():
        u0 = m.rest_state(p)
        rows[label] = timed(lambda: fj.simulate(m, p, u0, n_periods=n_per, n_save=n_per + 1, options=fixed).us, rep)
    report(f"simulate: {n_per} periods, Dopri8 {spp} steps/period (A1 = 0.3, Ω = 3.5)", rows, per=n_per * spp)

    rows = {}
    for label, (m, p) in models(0.3).items():
        u0 = m.rest_state(p)
        rows[label] = timed(lambda: fj.poincare_map(m, p, u0, options=fixed, jacobian=True).jacobian, rep)
    report(f"Poincaré map + 4x4 Jacobian (forward mode), {spp} steps/period", rows, per=spp)

    if not a.quick:
        rows = {}
        for label, (m, p) in models(0.3).items():
            u0 = m.rest_state(p)
            rows[label] = timed(lambda: fj.find_periodic_orbit(m, p, u0, period=1, options=fixed).state, 2)
        report("find_periodic_orbit (period 1, Newton, 60 steps/period)", rows)

    rows = {}
    opts = LyapunovOptions(n_transient=200, n_average=500, steps_per_period=10)
    for label, (m, p) in models(0.3).items():
        if "lagrangian" in label and not a.lagrangian_lyapunov:
            continue
        u0 = m.rest_state(p)
        rows[label] = timed(lambda: lyapunov_spectrum(m, p, u0, options=opts).exponents, 1 if a.quick else 3)
    report("Lyapunov spectrum: 200 + 500 periods, Dopri8 10 steps/period (A1 = 0.3)", rows, per=700 * 10)

    if a.scan:
        scan_bench(opts)

    if a.accuracy:
        accuracy_check()
    if a.crossing:
        crossing_check()


if __name__ == "__main__":
    main()
