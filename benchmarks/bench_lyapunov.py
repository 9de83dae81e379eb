"""Benchmark: Lyapunov spectra of the flooded ship over a (Ω, A1) grid.

floodjax (lane-batched fixed-step Dopri8, tangent by jax.linearize, QR every period)
against, in the same run,

(a) numba kernels of the *same scheme*: fixed-step Dopri8 at the same steps per period
    and the same stage phases, the analytic tangent (the hand-written Jacobian of the
    flooded ship's field), the forcing tabulated per stage phase, modified Gram–Schmidt
    every period; strict IEEE and ``fastmath``, 1 thread and 2 threads (``prange`` over
    the grid points). Same scheme and step sequence, so their exponents must agree with
    floodjax's to round-off at periodic points (checked and printed: AGREE/DIFFER);
(b) the former numba baseline, classical RK4 at 100 steps per period (400 field
    evaluations per period against Dopri8's 130: it compares the schemes, not the code);
(c) scipy ``solve_ivp`` (DOP853) on the variational equations, period by period with QR
    (only a few grid points are timed and the grid time is extrapolated: it would take
    hours otherwise).

The numba kernels are generated from the Butcher tableau (nonzero entries as literals,
stages unrolled) and cached on disk in the temporary directory: the first run compiles
them for 1–3 minutes. They are timed on a subset of the grid (``--numba-points``) and
extrapolated (fixed steps: every point costs the same).

Every spectrum is 700 forcing periods: 200 transient (state only, in every code)
and 500 averaged. The accuracy of the fixed-step methods is compared first: the
error of one period of the state and of the tangent map against a 400-step Dopri8
reference, on 32 points of the attractor at A1 = 0.7, Ω = 3.5 (the model's default
coefficients: the calibrated preset since round 3; the figures before it used the
provisional one, at which this point is chaotic).

Run from the repository root:

    PYTHONPATH=. python benchmarks/bench_lyapunov.py               # 64 x 64 grid
    PYTHONPATH=. python benchmarks/bench_lyapunov.py --grid100     # also the 100 x 100 target
    PYTHONPATH=. python benchmarks/bench_lyapunov.py --only-floodjax --grid 32   # quick A/B of floodjax alone

The λ1-only quantity (``LargestExponent``: one tangent vector) is timed on the same grid
after the full spectrum, and the ratio printed (``--no-lambda1`` skips it).

``--host-devices N`` (default: the number of CPU cores) sets
XLA_FLAGS=--xla_force_host_platform_device_count=N before JAX starts, so each chunk is
sharded over N CPU devices. numba is a benchmark-only dependency (the ``dev`` extra).
Times are printed as wall and CPU time (``time.process_time``, all threads) with the
load average: on a shared machine the CPU times are the fairer comparison.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.util
import math
import os
import sys
import tempfile
import time
from pathlib import Path


def _args():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--grid", type=int, default=64, help="grid side (default 64 -> 4096 spectra)")
    ap.add_argument("--chunk", type=int, default=None, help="floodjax lanes per chunk (default: 256 per device)")
    ap.add_argument("--steps", type=int, default=10, help="floodjax Dopri8 steps per period (default 10)")
    ap.add_argument("--numba-points", type=int, default=256, help="grid points timed with numba (default 256)")
    ap.add_argument("--scipy-points", type=int, default=2, help="grid points timed with scipy (default 2)")
    ap.add_argument("--host-devices", type=int, default=os.cpu_count() or 1, help="XLA host devices (default: cores)")
    ap.add_argument("--grid100", action="store_true", help="also time a 100 x 100 grid with floodjax")
    ap.add_argument("--repeat", type=int, default=2, help="repeat the floodjax grid, report the best (default 2)")
    ap.add_argument("--no-lambda1", action="store_true", help="do not time the λ1-only quantity")
    ap.add_argument("--only-floodjax", action="store_true",
                    help="time floodjax alone (no accuracy report, numba or scipy): for A/B runs of two versions")
    return ap.parse_args()


ARGS = _args() if __name__ == "__main__" else None
if ARGS is not None and ARGS.host_devices > 1 and "xla_force_host_platform_device_count" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + f" --xla_force_host_platform_device_count={ARGS.host_devices}").strip()

import diffrax  # noqa: E402
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import floodjax as fj  # noqa: E402
from floodjax.flow import _Tableau, explicit_tableau, fixed_step_solve, used_stages  # noqa: E402
from floodjax.lyapunov import LyapunovOptions  # noqa: E402
from floodjax.scan import LargestExponent, Spectrum  # noqa: E402

scan = fj.parameter_scan

N_TR, N_AV = 200, 500

# ============================================================================ numba baselines
# One generator for every numba baseline: the flooded ship's field and its hand-written
# Jacobian (the analytic tangent), and a fixed-step period of any explicit Runge–Kutta
# tableau written out with the tableau's nonzero entries as literals (stages unrolled,
# in floodjax's summation order y + h·(Σ_j a_ij k_j)), the forcing tabulated once per
# stage phase of the step grid (as floodjax does), modified Gram–Schmidt once per period.
# The source is written to a file in the temporary directory so numba's cache works
# (the first compilation of the unrolled Dopri8 takes 1–2 minutes, later runs load it).
try:
    import numba
except ImportError:  # pragma: no cover
    numba = None

#: classical RK4 (Kutta 1901) as a floodjax tableau
RK4_TABLEAU = _Tableau(c=(0.0, 0.5, 0.5, 1.0), a=((0.5,), (0.0, 0.5), (0.0, 0.0, 1.0)),
                       b=(1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0))


def _pack(p, omega, a1):
    s2 = float(p.sigma) ** 2
    return np.array([float(p.rho), s2, float(p.alpha0), float(p.alpha2), float(p.gamma2), float(p.gamma4), float(p.c1),
                     float(p.c2), float(p.nu_phi), float(p.nu_theta), float(p.A0), a1, omega, float(p.psi)])


_NB_FIELD = '''
@numba.njit(fastmath=FASTMATH, inline="always")
def _rhs(fv, y, P, out, tangent):
    """The flooded ship's field (eq. 3.16) with the wave moment fv = A0 + A1 sin(Ωt + ψ)
    given; with `tangent` also ∂F/∂u·V for the 4 columns of V, y[4 + 4 i + j] = V[i, j]."""
    rho, s2, al0, al2, g2, g4, c1, c2, nuf, nut = P[0], P[1], P[2], P[3], P[4], P[5], P[6], P[7], P[8], P[9]
    phi, th, p, q = y[0], y[1], y[2], y[3]
    s = phi + th
    d = p + q
    den = 1.0 + c1 * s * s
    q0 = c2 / den
    dq0 = -2.0 * c1 * c2 * s / (den * den)
    a = rho * q0
    h = 0.5 * rho * dq0 * d * d
    rhs1 = fv - nuf * p - h - s2 * (2.0 * al2 * phi * th * th + 2.0 * g2 * phi + 4.0 * g4 * phi * phi * phi)
    rhs2 = -nut * q - h - s2 * 2.0 * (al0 + al2 * phi * phi) * th
    out[0] = p
    out[1] = q
    out[2] = rhs1 - rhs2
    out[3] = -rhs1 + rhs2 + rhs2 / a
    if tangent:
        ddq0 = -2.0 * c1 * c2 / (den * den) + 8.0 * c1 * c1 * c2 * s * s / (den * den * den)
        hs = 0.5 * rho * d * d * ddq0
        hd = rho * dq0 * d
        das = rho * dq0
        r1a = -hs - s2 * (2.0 * al2 * th * th + 2.0 * g2 + 12.0 * g4 * phi * phi)
        r1b = -hs - s2 * 4.0 * al2 * phi * th
        r2a = -hs - s2 * 4.0 * al2 * phi * th
        r2b = -hs - s2 * 2.0 * (al0 + al2 * phi * phi)
        inv_a = 1.0 / a
        w = rhs2 * inv_a * inv_a
        for k in range(4):
            v0 = y[4 + k]
            v1 = y[8 + k]
            v2 = y[12 + k]
            v3 = y[16 + k]
            dr1 = r1a * v0 + r1b * v1 + (-nuf - hd) * v2 - hd * v3
            dr2 = r2a * v0 + r2b * v1 - hd * v2 + (-nut - hd) * v3
            out[4 + k] = v2
            out[8 + k] = v3
            out[12 + k] = dr1 - dr2
            out[16 + k] = -dr1 + dr2 + dr2 * inv_a - w * das * (v0 + v1)
'''

_NB_DRIVER = '''
@numba.njit(fastmath=FASTMATH)
def forcing_table(P, spp):
    """A0 + A1 sin(Ω t + ψ) at the stage times t = (j + c_i) h of one period."""
    h = 2.0 * math.pi / P[12] / spp
    ftab = np.empty((spp, NSTAGE))
    for j in range(spp):
        for i in range(NSTAGE):
            ftab[j, i] = P[10] + P[11] * math.sin(P[12] * ((j + C[i]) * h) + P[13])
    return ftab


@numba.njit(fastmath=FASTMATH)
def spectrum(P, u0, spp, n_tr, n_av, out):
    """n_tr periods of the state, then n_av periods of state + 4 tangent vectors with
    modified Gram–Schmidt after each; out[:4] the exponents (Gram–Schmidt order), out[4:]
    the final state."""
    T = 2.0 * math.pi / P[12]
    h = T / spp
    ftab = forcing_table(P, spp)
    y = np.zeros(20)
    y[:4] = u0
    K = np.zeros((NSTAGE, 20))
    tmp = np.zeros(20)
    for k in range(n_tr):
        period(y, h, spp, P, ftab, False, 4, K, tmp)
    for i in range(4):
        for j in range(4):
            y[4 + 4 * i + j] = 1.0 if i == j else 0.0
    acc = np.zeros(4)
    for k in range(n_av):
        period(y, h, spp, P, ftab, True, 20, K, tmp)
        for j in range(4):
            for l in range(j):
                dot = 0.0
                for i in range(4):
                    dot += y[4 + 4 * i + l] * y[4 + 4 * i + j]
                for i in range(4):
                    y[4 + 4 * i + j] -= dot * y[4 + 4 * i + l]
            nrm = 0.0
            for i in range(4):
                nrm += y[4 + 4 * i + j] * y[4 + 4 * i + j]
            nrm = math.sqrt(nrm)
            acc[j] += math.log(nrm)
            for i in range(4):
                y[4 + 4 * i + j] /= nrm
    for j in range(4):
        out[j] = acc[j] / (n_av * T)
    for i in range(4):
        out[4 + i] = y[i]


@numba.njit(fastmath=FASTMATH)
def grid(Ps, U0, spp, n_tr, n_av):
    out = np.zeros((Ps.shape[0], 8))
    for b in range(Ps.shape[0]):
        spectrum(Ps[b], U0[b], spp, n_tr, n_av, out[b])
    return out


@numba.njit(fastmath=FASTMATH, parallel=True)
def grid_parallel(Ps, U0, spp, n_tr, n_av):
    out = np.zeros((Ps.shape[0], 8))
    for b in numba.prange(Ps.shape[0]):
        spectrum(Ps[b], U0[b], spp, n_tr, n_av, out[b])
    return out


@numba.njit(fastmath=FASTMATH)
def period_map(P, y20, spp):
    """One period of state + tangent from y20 (state, then V row by row)."""
    y = y20.copy()
    K = np.zeros((NSTAGE, 20))
    tmp = np.zeros(20)
    period(y, 2.0 * math.pi / P[12] / spp, spp, P, forcing_table(P, spp), True, 20, K, tmp)
    return y
'''


def _nb_period_source(tab) -> tuple[str, int]:
    s = used_stages(tab)
    lines = ['@numba.njit(fastmath=FASTMATH, inline="always")',
             "def period(y, h, nsteps, P, ftab, tangent, m, K, tmp):",
             "    for step in range(nsteps):",
             "        _rhs(ftab[step, 0], y, P, K[0], tangent)"]
    for i in range(1, s):
        terms = " + ".join(f"{float(a)!r} * K[{j}, q]" for j, a in enumerate(tab.a[i - 1]) if a != 0.0)
        lines += ["        for q in range(m):", f"            tmp[q] = y[q] + h * ({terms})",
                  f"        _rhs(ftab[step, {i}], tmp, P, K[{i}], tangent)"]
    terms = " + ".join(f"{float(b)!r} * K[{j}, q]" for j, b in enumerate(tab.b[:s]) if b != 0.0)
    lines += ["        for q in range(m):", f"            y[q] = y[q] + h * ({terms})"]
    return "\n".join(lines) + "\n", s


def numba_kernels(tab, *, fastmath: bool):
    """The numba module (``grid``, ``grid_parallel``, ``period_map``, ``spectrum``) of the
    tableau `tab`, strict IEEE or with ``fastmath``; compiled once and cached on disk."""
    period, s = _nb_period_source(tab)
    src = (f"import math\nimport numpy as np\nimport numba\n\nFASTMATH = {bool(fastmath)}\nNSTAGE = {s}\n"
           f"C = np.array({[float(c) for c in tab.c[:s]]!r})\n" + _NB_FIELD + "\n\n" + period + "\n" + _NB_DRIVER)
    src = src.replace("@numba.njit(", "@numba.njit(cache=True, ")
    key = hashlib.sha256((src + numba.__version__).encode()).hexdigest()[:16]
    folder = Path(tempfile.gettempdir()) / "floodjax_bench_numba"
    folder.mkdir(exist_ok=True)
    name = f"nb_{'fast' if fastmath else 'strict'}_{key}"
    file = folder / f"{name}.py"
    if not file.exists():
        tmp = file.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(src)
        os.replace(tmp, file)
    spec = importlib.util.spec_from_file_location(name, file)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod  # numba's cache re-imports the module by name
    spec.loader.exec_module(mod)
    return mod


def time_numba(fn, Ps, U0, spp, repeat=2):
    """(best wall, CPU time of that run, result) of fn(Ps, U0, spp, N_TR, N_AV)."""
    best = (math.inf, math.inf, None)
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        out = fn(Ps, U0, spp, N_TR, N_AV)
        w, cpu = time.perf_counter() - t, time.process_time() - c
        if w < best[0]:
            best = (w, cpu, out)
    return best


# ============================================================================ scipy baseline
def scipy_spectrum(p, omega, a1, u0, n_tr=N_TR, n_av=N_AV, rtol=1e-9, atol=1e-11):
    """Variational equations (hand-derived, numpy) with solve_ivp(DOP853), one period
    per call, QR after each period."""
    from scipy.integrate import solve_ivp

    P = _pack(p, omega, a1)
    rho, s2, al0, al2, g2, g4, c1, c2, nuf, nut, A0, A1, Om, psi = P

    def rhs(t, y):
        phi, th, pd, qd = y[0], y[1], y[2], y[3]
        s = phi + th
        d = pd + qd
        den = 1.0 + c1 * s * s
        q0 = c2 / den
        dq0 = -2.0 * c1 * c2 * s / den**2
        a = rho * q0
        h = 0.5 * rho * dq0 * d * d
        rhs1 = A0 + A1 * math.sin(Om * t + psi) - nuf * pd - h - s2 * (2 * al2 * phi * th * th + 2 * g2 * phi + 4 * g4 * phi**3)
        rhs2 = -nut * qd - h - s2 * 2 * (al0 + al2 * phi * phi) * th
        out = np.empty_like(y)
        out[0], out[1], out[2], out[3] = pd, qd, rhs1 - rhs2, -rhs1 + rhs2 + rhs2 / a
        if y.size > 4:
            ddq0 = -2 * c1 * c2 / den**2 + 8 * c1 * c1 * c2 * s * s / den**3
            hs, hd, das = 0.5 * rho * d * d * ddq0, rho * dq0 * d, rho * dq0
            V = y[4:].reshape(4, 4)
            dr1 = (-hs - s2 * (2 * al2 * th * th + 2 * g2 + 12 * g4 * phi * phi)) * V[0] + (-hs - s2 * 4 * al2 * phi * th) * V[1] \
                + (-nuf - hd) * V[2] - hd * V[3]
            dr2 = (-hs - s2 * 4 * al2 * phi * th) * V[0] + (-hs - s2 * 2 * (al0 + al2 * phi * phi)) * V[1] - hd * V[2] \
                + (-nut - hd) * V[3]
            dV = np.empty((4, 4))
            dV[0], dV[1], dV[2] = V[2], V[3], dr1 - dr2
            dV[3] = -dr1 + dr2 + dr2 / a - rhs2 / a**2 * das * (V[0] + V[1])
            out[4:] = dV.ravel()
        return out

    T = 2 * math.pi / omega
    y = np.asarray(u0, dtype=float)
    for k in range(n_tr):
        y = solve_ivp(rhs, (0.0, T), y, method="DOP853", rtol=rtol, atol=atol).y[:, -1]
    Q = np.eye(4)
    acc = np.zeros(4)
    for k in range(n_av):
        sol = solve_ivp(rhs, (0.0, T), np.concatenate([y, Q.ravel()]), method="DOP853", rtol=rtol, atol=atol)
        yT = sol.y[:, -1]
        y = yT[:4]
        Q, R = np.linalg.qr(yT[4:].reshape(4, 4))
        d = np.diag(R)
        Q = Q * np.sign(d)[None, :]
        acc += np.log(np.abs(d))
    return acc / (n_av * T)


# ============================================================================ accuracy
def accuracy_report(p, u_attr):
    """Error of one period (state and tangent map) of Dopri8 at `steps` and of RK4 at 100
    steps per period, against Dopri8 at 400 steps, on points of the attractor."""

    m = fj.FloodedShip()
    pts = u_attr
    T = 2 * math.pi / float(p.Omega)
    f = lambda t, u, pp: m.vector_field(t, u, pp)  # noqa: E731
    tab8 = explicit_tableau(diffrax.Dopri8())

    def flow(n):
        return jax.jit(jax.vmap(lambda u: fixed_step_solve(f, 0.0, T, u, p, n, tab8)))

    def jac(n):
        return jax.jit(jax.vmap(jax.jacfwd(lambda u: fixed_step_solve(f, 0.0, T, u, p, n, tab8))))

    ref_u, ref_J = np.asarray(flow(400)(pts)), np.asarray(jac(400)(pts))
    fj_u, fj_J = np.asarray(flow(ARGS.steps)(pts)), np.asarray(jac(ARGS.steps)(pts))
    out = {"floodjax Dopri8 %d/period" % ARGS.steps: (np.abs(fj_u - ref_u).max(), np.abs(fj_J - ref_J).max())}
    if numba is not None:
        P = _pack(p, float(p.Omega), float(p.A1))
        for label, tab, spp in (("numba RK4 100/period", RK4_TABLEAU, 100),
                                ("numba Dopri8 %d/period" % ARGS.steps, explicit_tableau(diffrax.Dopri8()), ARGS.steps)):
            nb = numba_kernels(tab, fastmath=False)
            nb_u, nb_J = [], []
            for u in np.asarray(pts):
                yT = nb.period_map(P, np.concatenate([u, np.eye(4).ravel()]), spp)
                nb_u.append(yT[:4])
                nb_J.append(yT[4:].reshape(4, 4))
            out[label] = (np.abs(np.array(nb_u) - ref_u).max(), np.abs(np.array(nb_J) - ref_J).max())
    return out


# ============================================================================ main
def main():
    a = ARGS
    p = fj.default_params()
    model = fj.FloodedShip()
    devices = jax.local_devices()
    print(f"device: {jax.default_backend()} x {len(devices)} ({devices[0].device_kind}); "
          f"{os.cpu_count()} CPU cores; load average before start {os.getloadavg()[0]:.2f}")
    print("note: this machine is shared with other jobs; times are the best of repeated runs\n")
    omegas = np.linspace(2.0, 4.5, a.grid)
    a1s = np.linspace(0.0, 0.8, a.grid)
    Om, A1 = np.meshgrid(omegas, a1s)
    om_flat, a1_flat = Om.ravel(), A1.ravel()
    N = om_flat.size
    u0 = np.array([fj.static_equilibria(p)[-1].phi, 0.0, 0.0, 0.0])

    # --- accuracy per period on the attractor at A1 = 0.7
    if not a.only_floodjax:
        pc = p.replace(A1=0.7)
        tr = fj.simulate(model, pc, jnp.asarray(u0), n_periods=300, n_save=301)
        acc = accuracy_report(pc, tr.us[200:232])
        print("integration error of one forcing period on the attractor at A1 = 0.7, Ω = 3.5, max over 32 points,")
        print("against Dopri8 at 400 steps per period:")
        for k, (eu, eJ) in acc.items():
            print(f"  {k:28s} state {eu:.2e}   tangent map {eJ:.2e}")
        print()

    # --- floodjax
    opts = LyapunovOptions(n_transient=N_TR, n_align=0, n_average=N_AV, steps_per_period=a.steps)
    if a.chunk is None:
        a.chunk = 256 * len(devices)

    def time_grid(q, label):
        t = time.perf_counter()
        scan(model, p, points={"Omega": om_flat[: a.chunk], "A1": a1_flat[: a.chunk]}, quantity=q,
             chunk_size=a.chunk, progress=False)
        t_compile = time.perf_counter() - t
        best, times, cpu = math.inf, [], math.inf
        for _ in range(a.repeat):
            t = time.perf_counter()
            c0 = time.process_time()
            res = scan(model, p, points={"Omega": om_flat, "A1": a1_flat}, quantity=q, chunk_size=a.chunk,
                       progress=False)
            w = time.perf_counter() - t
            c = time.process_time() - c0
            times.append(w / N * 1e3)
            cpu = min(cpu, c)
            if w < best:
                best, cores_used = w, c / w
        print(f"floodjax {label}: {N} points ({a.grid} x {a.grid}, {N_TR}+{N_AV} periods, Dopri8 {a.steps} "
              f"steps/period, chunks of {a.chunk} over {len(devices)} device(s))")
        print(f"  compile + first chunk {t_compile:.1f} s; grid {best:.2f} s -> {N / best:.0f} points/s, "
              f"{best / N * 1e3:.3f} ms per point (runs: {', '.join(f'{x:.3f}' for x in times)} ms); "
              f"failed points: {res.n_failed}")
        print(f"  CPU time / wall time = {cores_used:.2f} (cores this process actually got; the machine may be shared); "
              f"CPU time per point (all threads, best run) {cpu / N * 1e3:.3f} ms")
        return res, best, cpu / N

    res, best, fj_cpu = time_grid(Spectrum(opts), "full spectrum (4 exponents)")
    fj_ex = res["exponents"]
    if not a.no_lambda1:
        res1, best1, _ = time_grid(LargestExponent(opts), "λ1 only (LargestExponent)")
        d1 = np.abs(res1["lambda1"] - fj_ex[:, 0])
        print(f"  λ1 only / full spectrum = {best1 / best:.2f} wall (full spectrum {best / best1:.2f}x the cost; on a "
              "shared machine compare the CPU times per point above); |λ1 − λ1(full)|: median "
              f"{np.nanmedian(d1):.1e} 1/s, {np.mean(d1 < 1e-9) * 100:.0f} % of the points below 1e-9 (the rest: "
              "chaotic or slowly converging points, where round-off differences grow)")
    if a.only_floodjax:
        return

    # --- numba: the same scheme (Dopri8, strict and fastmath) and the old RK4 one
    idx = np.linspace(0, N - 1, min(a.numba_points, N)).astype(int)
    nb_rows = []  # (label, threads, wall per spectrum, CPU per spectrum)
    if numba is not None:
        Ps = np.stack([_pack(p, om_flat[i], a1_flat[i]) for i in idx])
        U0 = np.ascontiguousarray(np.broadcast_to(u0, (len(idx), 4)))
        threads = min(2, numba.config.NUMBA_NUM_THREADS)
        tab8 = explicit_tableau(diffrax.Dopri8())
        variants = [(f"numba Dopri8 {a.steps}/period strict IEEE", tab8, False, a.steps),
                    (f"numba Dopri8 {a.steps}/period fastmath", tab8, True, a.steps),
                    ("numba RK4 100/period strict IEEE", RK4_TABLEAU, False, 100)]
        print(f"numba baselines (hand-written Jacobian, MGS every period, forcing tabulated per stage phase), "
              f"timed on {len(idx)} grid points, extrapolated; compiling (cached after the first run) ...")
        nb_ex = {}
        for label, tab, fm, spp in variants:
            t = time.perf_counter()
            nb = numba_kernels(tab, fastmath=fm)
            nb.grid(Ps[:1], U0[:1], spp, 1, 1)
            nb.grid_parallel(Ps[:2], U0[:2], spp, 1, 1)
            t_c = time.perf_counter() - t
            w1, c1, out = time_numba(nb.grid, Ps, U0, spp)
            numba.set_num_threads(threads)
            wp, cp, _ = time_numba(nb.grid_parallel, Ps, U0, spp)
            nb_ex[label] = np.sort(out[:, :4], axis=1)[:, ::-1]
            M = len(idx)
            print(f"  {label} (load/compile {t_c:.1f} s):")
            print(f"    1 thread : {w1 / M * 1e3:.3f} ms per spectrum wall, {c1 / M * 1e3:.3f} ms CPU "
                  f"-> grid ≈ {w1 / M * N:.1f} s")
            print(f"    {threads} threads: {wp / M * 1e3:.3f} ms per spectrum wall, {cp / M * 1e3:.3f} ms CPU "
                  f"(CPU/wall {cp / wp:.2f}) -> grid ≈ {wp / M * N:.1f} s")
            nb_rows += [(label, 1, w1 / M, c1 / M), (label, threads, wp / M, cp / M)]
        # agreement: same scheme, same step sequence -> round-off at periodic points. At a
        # periodic point with a nearly degenerate pair (a focus: complex Floquet
        # multipliers) the split of the pair's sum between its two finite-time
        # exponents depends on the basis orientation inside the rotating plane, so there
        # round-off can move the individual exponents; the sum stays put.
        fj_pts = fj_ex.reshape(-1, 4)[idx]
        for label in (variants[0][0], variants[1][0]):
            nbl = nb_ex[label]
            d = np.abs(nbl - fj_pts).max(axis=1)
            periodic = (fj_pts[:, 0] < -1e-3) & (nbl[:, 0] < -1e-3)
            dp = d[periodic]
            within = dp <= 1e-12
            print(f"  |λ({label}) − λ(floodjax)|, max over the 4 exponents, at the {periodic.sum()} periodic points "
                  f"(λ1 < −1e-3): {np.mean(within) * 100:.1f} % within 1e-12 (median {np.median(dp):.1e} 1/s)"
                  + (" -> AGREE" if within.all() else ""))
            off = np.nonzero(periodic)[0][~within]
            if off.size:
                gaps = np.min(-np.diff(fj_pts[off], axis=1), axis=1)
                dsum = np.abs(np.sum(nbl[off] - fj_pts[off], axis=1))
                print(f"    the other {off.size}: exponents differ by up to {dp[~within].max():.1e}, their sum by up to "
                      f"{dsum.max():.1e} 1/s; closest pair of exponents there {np.median(gaps):.1e} 1/s (median), "
                      f"{np.mean(gaps < 1e-2) * 100:.0f} % of them with a pair closer than 0.01 1/s")
            if (~periodic).any():
                print(f"    at the {(~periodic).sum()} non-periodic points (chaotic or quasi-periodic: round-off grows) "
                      f"median {np.median(d[~periodic]):.1e} 1/s")
        d = np.abs(nb_ex[variants[2][0]] - fj_pts).max(axis=1)
        print(f"  |λ(numba RK4 100/period) − λ(floodjax)|: median {np.median(d):.1e} 1/s, {np.mean(d < 1e-4) * 100:.0f} % "
              "of the points below 1e-4 1/s (another scheme: agreement to its truncation error)")
    else:
        print("numba is not installed (pip install numba, or the dev extra): numba baselines skipped")

    # --- scipy
    sidx = idx[np.linspace(0, len(idx) - 1, a.scipy_points).astype(int)]
    t = time.perf_counter()
    sp_ex = np.array([scipy_spectrum(p, om_flat[i], a1_flat[i], u0) for i in sidx])
    per_sp = (time.perf_counter() - t) / len(sidx)
    print(f"scipy solve_ivp DOP853 (rtol 1e-9) on the variational equations, timed on {len(sidx)} points:")
    print(f"  {per_sp:.2f} s per spectrum -> grid ≈ {per_sp * N / 3600:.1f} h (extrapolated)")
    print(f"  |λ(scipy) − λ(floodjax)| at those points: {np.abs(sp_ex - fj_ex.reshape(-1, 4)[sidx]).max():.2e} 1/s")

    per_fj = best / N
    print(f"\nper-spectrum times and ratios (this machine, load average now {os.getloadavg()[0]:.2f}; wall and CPU "
          f"time; on a shared machine the CPU times are the fairer comparison):")
    print(f"  floodjax {len(devices)} device(s): {per_fj * 1e3:.3f} ms wall, {fj_cpu * 1e3:.3f} ms CPU per spectrum")
    for label, th, w, c in nb_rows:
        print(f"  {label:38s} {th} thread(s): {w * 1e3:.3f} ms wall ({w / per_fj:.2f}x floodjax's), "
              f"{c * 1e3:.3f} ms CPU ({c / fj_cpu:.2f}x)")
    if nb_rows:
        same = [r for r in nb_rows if "Dopri8" in r[0]]
        fw, fc = min(r[2] for r in same), min(r[3] for r in same)
        print(f"  fastest same-scheme numba: {fw * 1e3:.3f} ms wall, {fc * 1e3:.3f} ms CPU -> floodjax is "
              f"{fw / per_fj:.2f}x (wall), {fc / fj_cpu:.2f}x (CPU) as fast")
    print(f"  scipy {per_sp * 1e3:.0f} ms ({per_sp / per_fj:.0f}x)")

    if a.grid100:
        om100, a1100 = np.meshgrid(np.linspace(2.0, 4.5, 100), np.linspace(0.0, 0.8, 100))
        t = time.perf_counter()
        c0 = time.process_time()
        r100 = scan(model, p, points={"Omega": om100.ravel(), "A1": a1100.ravel()}, quantity=Spectrum(opts), chunk_size=a.chunk,
                    progress=False)
        t100 = time.perf_counter() - t
        used = (time.process_time() - c0) / t100
        print(f"\n100 x 100 grid (10^4 spectra, warm): {t100:.1f} s on {len(devices)} device(s), CPU/wall {used:.2f} "
              f"(target: < 30 s on 2 cores; {t100 * used / 2:.1f} s if both cores had been ours); failed points {r100.n_failed}")


if __name__ == "__main__":
    sys.exit(main())
