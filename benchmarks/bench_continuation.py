"""Benchmark: continuation of the flooded ship's period-1 branch in A1 (Ω = 3.5 rad/s,
A0 = 1.0) and of a two-parameter fold (G) and torus (H) curve in (A1, Ω), floodjax against
a scipy shooting baseline (solve_ivp DOP853 + central finite-difference Jacobians, the
same pseudo-arclength Newton method) in the same process.

    PYTHONPATH=. python benchmarks/bench_continuation.py            # timings
    PYTHONPATH=. python benchmarks/bench_continuation.py --accuracy # the steps-per-period table

Compile time is measured apart (first call minus a warm call; the persistent compilation
cache is not used here). Warm timings are the best of `--repeat` runs. The machine may be
shared with other jobs: the script prints the load average next to the numbers.
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np


def _device():
    import jax

    d = jax.devices()[0]
    return f"{d.platform} ({d.device_kind}), {os.cpu_count()} CPU threads, load average {os.getloadavg()[0]:.2f}"


# ------------------------------------------------------------------------- scipy side
class ScipyShooting:
    """T(u) by solve_ivp(DOP853) and its Jacobian by central differences."""

    def __init__(self, params, rtol=1e-12, atol=1e-12, fd_step=1e-6):
        import floodjax as fj

        self.p = {k: float(v) for k, v in params.to_dict().items()}
        self.rtol, self.atol, self.h = rtol, atol, fd_step
        self.model = fj.FloodedShip()
        self.n_solves = 0

    def rhs(self, t, u, p):
        phi, theta, dphi, dtheta = u
        s, ds = phi + theta, dphi + dtheta
        den = 1.0 + p["c1"] * s * s
        q0 = p["c2"] / den
        dq0 = -2.0 * p["c1"] * p["c2"] * s / den**2
        a = p["rho"] * q0
        s2 = p["sigma"] ** 2
        h = 0.5 * p["rho"] * dq0 * ds * ds
        f1 = p["A0"] + p["A1"] * math.sin(p["Omega"] * t + p["psi"])
        rhs1 = f1 - p["nu_phi"] * dphi - h - s2 * (2 * p["alpha2"] * phi * theta**2 + 2 * p["gamma2"] * phi + 4 * p["gamma4"] * phi**3)
        rhs2 = -p["nu_theta"] * dtheta - h - s2 * 2 * (p["alpha0"] + p["alpha2"] * phi**2) * theta
        return [dphi, dtheta, rhs1 - rhs2, -rhs1 + rhs2 + rhs2 / a]

    def T(self, u, p):
        from scipy.integrate import solve_ivp

        self.n_solves += 1
        per = 2 * math.pi / p["Omega"]
        sol = solve_ivp(self.rhs, (0.0, per), u, method="DOP853", rtol=self.rtol, atol=self.atol, args=(p,))
        return sol.y[:, -1]

    def F_and_J(self, z, names):
        """F = T(u) − u and ∂F/∂(u, p...) by central differences."""
        n = 4
        p = dict(self.p)
        for k, nm in enumerate(names):
            p[nm] = z[n + k]
        F = self.T(z[:n], p) - z[:n]
        J = np.zeros((n, len(z)))
        for j in range(len(z)):
            zp, zm = z.copy(), z.copy()
            zp[j] += self.h
            zm[j] -= self.h
            pp, pm = dict(self.p), dict(self.p)
            for k, nm in enumerate(names):
                pp[nm], pm[nm] = zp[n + k], zm[n + k]
            J[:, j] = ((self.T(zp[:n], pp) - zp[:n]) - (self.T(zm[:n], pm) - zm[:n])) / (2 * self.h)
        return F, J

    def branch(self, z0, t0, ds, n_points, tol=1e-10):
        """Keller pseudo-arclength continuation in A1 with full Newton (the same method)."""
        z, t = z0.copy(), t0.copy()
        pts = [z.copy()]
        iters = 0
        for _ in range(n_points):
            zp = z + ds * t
            zk = zp.copy()
            for _ in range(10):
                F, J = self.F_and_J(zk, ("A1",))
                iters += 1
                if np.max(np.abs(F)) < tol:
                    break
                dz = np.linalg.solve(np.vstack([J, t]), np.concatenate([F, [t @ (zk - zp)]]))
                zk = zk - dz
            M = np.vstack([J, t])
            tn = np.linalg.solve(M, np.r_[np.zeros(4), 1.0])
            t = tn / np.linalg.norm(tn)
            z = zk
            pts.append(z.copy())
        return np.array(pts), iters

    def fold_residual(self, z, b, c):
        """(T(u) − u, g) with g from the bordered system of A − I (A by differences)."""
        n = 4
        F, J = self.F_and_J(z, ("A1", "Omega"))
        A = J[:, :n] + np.eye(n)
        Bm = np.block([[A - np.eye(n), b[:, None]], [c[None, :], np.zeros((1, 1))]])
        g = np.linalg.solve(Bm, np.r_[np.zeros(n), 1.0])[n]
        return np.r_[F, g]

    def fold_curve(self, z0, t0, ds, n_points, b, c, tol=1e-9):
        """Pseudo-arclength on the fold system in (u, A1, Ω); its Jacobian by central
        differences of the residual (which itself differentiates T by differences)."""
        z, t = z0.copy(), t0.copy()
        h = 1e-5
        for _ in range(n_points):
            zp = z + ds * t
            zk = zp.copy()
            for _ in range(8):
                R = self.fold_residual(zk, b, c)
                if np.max(np.abs(R)) < tol:
                    break
                JR = np.zeros((5, 6))
                for j in range(6):
                    e = np.zeros(6)
                    e[j] = h
                    JR[:, j] = (self.fold_residual(zk + e, b, c) - self.fold_residual(zk - e, b, c)) / (2 * h)
                dz = np.linalg.solve(np.vstack([JR, t]), np.r_[R, t @ (zk - zp)])
                zk = zk - dz
            tn = np.linalg.solve(np.vstack([JR, t]), np.r_[np.zeros(5), 1.0])
            t = tn / np.linalg.norm(tn)
            z = zk
        return z


def _best(f, repeat):
    best = math.inf
    out = None
    for _ in range(repeat):
        t = time.perf_counter()
        out = f()
        best = min(best, time.perf_counter() - t)
    return best, out


def bench(args):
    import floodjax as fj
    from floodjax.continuation import BifurcationKind, ContinuationOptions, continue_branch, continue_curve, map_system

    print(f"device: {_device()}")
    p = fj.default_params(A1=0.0, Omega=3.5, A0=1.0)
    heel = max((e for e in fj.static_equilibria(p) if e.stable), key=lambda e: e.phi).phi
    u0 = np.array([heel, 0, 0, 0.0])
    results = {}
    for spp in args.steps:
        system = map_system(fj.FloodedShip(), options=fj.IntegratorOptions(steps_per_period=spp))
        quiet = ContinuationOptions(detect=False)
        t = time.perf_counter()
        br = continue_branch(system, p, u0, "A1", bounds={"A1": (0.0, 0.8)}, second_parameter="Omega")
        first = time.perf_counter() - t
        warm_full, br = _best(lambda: continue_branch(system, p, u0, "A1", bounds={"A1": (0.0, 0.8)}, second_parameter="Omega"), args.repeat)
        warm_plain, brp = _best(lambda: continue_branch(system, p, u0, "A1", bounds={"A1": (0.0, 0.8)}, options=quiet), args.repeat)
        print(f"\n[floodjax, fixed-step Dopri8, {spp} steps/period]")
        print(f"  period-1 branch in A1 on [0, 0.8]: {len(br)} points, {br.stats['n_steps']} steps, "
              f"{br.stats['newton_iterations'] / br.stats['n_steps']:.1f} corrector iterations/step")
        print(f"  first call (compiles the branch and extended-system programs): {first:.1f} s")
        print(f"  warm, with detection + location of 2 G and 1 H: {warm_full * 1e3:.1f} ms = "
              f"{warm_full / len(br) * 1e3:.2f} ms/point")
        print(f"  warm, stepping only (detect=False): {warm_plain * 1e3:.1f} ms = {warm_plain / len(brp) * 1e3:.2f} ms/point")
        curves = {}
        for kind in (BifurcationKind.FOLD, BifurcationKind.NEIMARK_SACKER):
            sp = br.special(kind)[0]
            copt = ContinuationOptions(detect=False, max_points=args.curve_points)
            continue_curve(br, sp, "Omega", bounds={"A1": (0, 0.8), "Omega": (2.0, 5.0)}, options=copt)  # warm up
            tc, c = _best(lambda: continue_curve(br, sp, "Omega", bounds={"A1": (0, 0.8), "Omega": (2.0, 5.0)}, options=copt), args.repeat)
            n = c.stats["n_steps"]
            curves[kind] = (tc / max(1, len(c)), c)
            print(f"  {sp.label} curve in (A1, Omega), {len(c)} points, stepping only: {tc / len(c) * 1e3:.2f} ms/point "
                  f"({c.stats['newton_iterations'] / max(1, n):.1f} corrector iterations/step)")
        results[spp] = dict(branch=warm_plain / len(brp), branch_full=warm_full / len(br), first=first, curves=curves, br=brp)

    # scipy baseline
    print("\n[scipy baseline: solve_ivp DOP853 rtol = atol = 1e-12, central-difference Jacobians, same Keller method]")
    sp_ = ScipyShooting(p)
    spp0 = args.steps[0]
    ref = results[spp0]
    brp = ref["br"]
    k = 5
    z0 = np.r_[brp.states[k], brp.values[k]]
    t0 = brp.tangents[k]
    ds = float(np.median(np.linalg.norm(np.diff(np.c_[brp.states, brp.values], axis=0), axis=1)))
    npts = args.scipy_points
    t = time.perf_counter()
    pts, iters = sp_.branch(z0, t0, ds, npts)
    tb = (time.perf_counter() - t) / npts
    print(f"  branch: {npts} points at ds = {ds:.3g}: {tb * 1e3:.1f} ms/point ({iters / npts:.1f} Newton iterations/point, "
          f"{sp_.n_solves} solves)")
    # accuracy of the two maps against a 1000-step reference at a branch point
    from floodjax.poincare import make_map

    pk = p.replace(A1=float(brp.values[20]))
    uk = brp.states[20]
    ref_map = make_map(fj.FloodedShip(), options=fj.IntegratorOptions(steps_per_period=1000))
    Tref = np.asarray(ref_map(uk, pk)[0])
    Tfj = np.asarray(make_map(fj.FloodedShip(), options=fj.IntegratorOptions(steps_per_period=spp0))(uk, pk)[0])
    Tsp = sp_.T(uk, {**sp_.p, "A1": float(brp.values[20])})
    print(f"  map accuracy vs 1000 steps/period: floodjax ({spp0} steps) {np.max(np.abs(Tfj - Tref)):.1e}, "
          f"scipy DOP853 {np.max(np.abs(Tsp - Tref)):.1e}")
    G = ref["curves"][BifurcationKind.FOLD][1]
    zc = np.r_[G.states[2], G.values[2]]
    tc0 = G.tangents[2][:6]
    tc0 = tc0 / np.linalg.norm(tc0)
    bvec = np.real(G.special_points[0].eigenvector) if G.special_points else None
    A_fd = sp_.F_and_J(zc, ("A1", "Omega"))[1][:, :4] + np.eye(4)
    mu, V = np.linalg.eig(A_fd)
    i = int(np.argmin(np.abs(mu - 1)))
    v = np.real(V[:, i])
    mul, W = np.linalg.eig(A_fd.T)
    w = np.real(W[:, int(np.argmin(np.abs(mul - 1)))])
    del bvec
    ncurve = max(2, args.scipy_points // 4)
    t = time.perf_counter()
    sp_.fold_curve(zc, tc0, ds, ncurve, w / np.linalg.norm(w), v / np.linalg.norm(v))
    tcurve = (time.perf_counter() - t) / ncurve
    print(f"  fold curve: {ncurve} points: {tcurve * 1e3:.0f} ms/point")

    print("\n[summary]  (AUTO-07p on this system and machine: ~1 ms/point for the branch, ~8-14 ms/point for G/H curves)")
    for spp, r in results.items():
        g = r["curves"][BifurcationKind.FOLD][0]
        h = r["curves"][BifurcationKind.NEIMARK_SACKER][0]
        print(f"  {spp:3d} steps/period: branch {r['branch'] * 1e3:.2f} ms/point (x{tb / r['branch']:.0f} vs scipy), "
              f"G curve {g * 1e3:.2f} ms/point (x{tcurve / g:.0f} vs scipy), H curve {h * 1e3:.2f} ms/point; "
              f"compile {r['first']:.0f} s")
    print(f"  device: {_device()}")


def accuracy(args):
    """Max one-period map error against 1000 steps/period at attractor states."""
    import jax
    import jax.numpy as jnp

    import floodjax as fj
    from floodjax.poincare import make_map

    model = fj.FloodedShip()
    omegas = np.array([1.0, 1.5, 2.0, 3.5, 5.0, 8.0])
    fine = make_map(model, options=fj.IntegratorOptions(steps_per_period=200))

    def settle(om, a0, a1):
        pp = fj.default_params(Omega=om, A0=a0, A1=a1)
        u = jnp.array([jnp.where(a0 > 0.5, 0.3595, 0.2688), 0.0, 0.0, 0.0])
        return jax.lax.fori_loop(0, 150, lambda i, v: fine(v, pp)[0], u)

    grid = jnp.array([(om, a0, a1) for om in omegas for a0 in (0.0, 1.0) for a1 in (0.1, 0.4, 0.8)])
    states = jax.jit(jax.vmap(lambda g: settle(g[0], g[1], g[2])))(grid)

    def apply(spp):
        T = make_map(model, options=fj.IntegratorOptions(steps_per_period=spp))
        return np.asarray(jax.jit(jax.vmap(lambda g, u: T(u, fj.default_params(Omega=g[0], A0=g[1], A1=g[2]))[0]))(grid, states))

    ref = apply(1000)
    print("max one-period map error vs 1000 steps/period (A0 in {0, 1}, A1 in {0.1, 0.4, 0.8}, attractor states)")
    print("steps/period | " + " | ".join(f"Omega={w:g}" for w in omegas))
    for spp in (10, 16, 20, 30, 40, 60, 80):
        e = np.abs(apply(spp) - ref).max(axis=1).reshape(len(omegas), -1).max(axis=1)
        print(f"{spp:12d} | " + " | ".join(f"{x:.1e}" for x in e))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--accuracy", action="store_true", help="print the steps-per-period accuracy table instead")
    ap.add_argument("--steps", type=int, nargs="+", default=[60, 30], help="steps per forcing period to time")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--curve-points", type=int, default=60)
    ap.add_argument("--scipy-points", type=int, default=12)
    args = ap.parse_args()
    accuracy(args) if args.accuracy else bench(args)


if __name__ == "__main__":
    main()
