"""Cost of the event-located switch in the fixed-step maps (floodjax.flow.fixed_step_solve
with a Switch): the box ship's one-period map and its Jacobian at an orbit that crosses χ*,
event against the plain fixed steps (same tableau, same steps, compiled, same process);
and the flooded ship (no switching function), whose map must be unchanged: its digest is
printed so that runs on two branches can be compared bit for bit.

    PYTHONPATH=. python benchmarks/bench_event_switch.py [--repeats 20]

Prints wall and CPU time per call (best of `repeats` batches) and ratios.
"""

import argparse
import hashlib
import time

import jax
import jax.numpy as jnp
import numpy as np

import floodjax as fj
from floodjax.flow import IntegratorOptions, explicit_tableau, fixed_step_solve, integrate

jax.config.update("jax_enable_x64", True)


def timed(fn, *args, repeats=20, inner=5):
    jax.block_until_ready(fn(*args))
    best_w, best_c = np.inf, np.inf
    for _ in range(repeats):
        w, c = time.perf_counter(), time.process_time()
        for _ in range(inner):
            jax.block_until_ready(fn(*args))
        best_w = min(best_w, (time.perf_counter() - w) / inner)
        best_c = min(best_c, (time.process_time() - c) / inner)
    return best_w, best_c


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--steps", type=int, default=60)
    a = ap.parse_args()
    n = a.steps
    opts = IntegratorOptions(steps_per_period=n)
    tab = explicit_tableau(opts.solver)

    ship = fj.FloodedShip()
    ps = fj.default_params(A0=0.0, A1=0.3, Omega=5.0)
    us = jnp.array([0.2, 0.05, 0.1, 0.0])
    Ts = 2 * np.pi / 5.0
    fs = jax.jit(lambda u: integrate(ship, ps, u, 0.0, Ts, options=opts, n_fixed_steps=n)[0])
    Js = jax.jit(jax.jacfwd(fs))
    digest = hashlib.sha256(np.asarray(fs(us)).tobytes() + np.asarray(Js(us)).tobytes()).hexdigest()[:16]
    w, c = timed(fs, us, repeats=a.repeats)
    wj, cj = timed(Js, us, repeats=a.repeats)
    print(f"FloodedShip map ({n} Dopri8 steps): {w * 1e6:.0f} us wall / {c * 1e6:.0f} us CPU; "
          f"Jacobian {wj * 1e6:.0f} us / {cj * 1e6:.0f} us; digest {digest}")

    box = fj.BoxShip()
    orbits = (  # (A1, Omega, state): the ends of the box's I¹ curve, one crossing χ*, one not
        (0.33871403, 5.6294114, (0.25141179, 0.31973431, -0.05877452, -0.48008033)),
        (0.18304361, 5.10579652, (0.26780474, 0.26941987, -0.04564067, -0.08190582)),
    )
    for a1, om, u in orbits:
        pb = box.default_params(A0=0.0, A1=a1, Omega=om)
        ub = jnp.asarray(u)
        Tb = 2 * np.pi / om
        ev = jax.jit(lambda u, pb=pb, Tb=Tb: integrate(box, pb, u, 0.0, Tb, options=opts, n_fixed_steps=n)[0])
        pl = jax.jit(lambda u, pb=pb, Tb=Tb: fixed_step_solve(box.vector_field, 0.0, Tb, u, pb, n, tab))
        ys = [np.asarray(ub)]
        for k in range(n):
            ys.append(np.asarray(integrate(box, pb, jnp.asarray(ys[-1]), k * Tb / n, (k + 1) * Tb / n, options=opts,
                                           n_fixed_steps=1)[0]))
        g = np.abs(np.array(ys)[:, 1]) - float(box.critical_angles(pb)[1])
        print(f"BoxShip orbit at Omega = {om:.3f}, A1 = {a1:.4f}: {int(np.sum(np.sign(g[1:]) != np.sign(g[:-1])))} "
              f"of {n} steps cross chi*")
        rows = []
        for lab, f in (("plain", pl), ("event", ev)):
            J = jax.jit(jax.jacfwd(f))
            rows.append((lab, timed(f, ub, repeats=a.repeats), timed(J, ub, repeats=a.repeats)))
        for lab, (w, c), (wj, cj) in rows:
            print(f"  map {lab}: {w * 1e6:.0f} us wall / {c * 1e6:.0f} us CPU; Jacobian {wj * 1e6:.0f} us / "
                  f"{cj * 1e6:.0f} us")
        (_, (w0, c0), (wj0, cj0)), (_, (w1, c1), (wj1, cj1)) = rows
        print(f"  event/plain: map {w1 / w0:.2f} (wall) {c1 / c0:.2f} (CPU); Jacobian {wj1 / wj0:.2f} (wall) "
              f"{cj1 / cj0:.2f} (CPU)")


if __name__ == "__main__":
    main()
