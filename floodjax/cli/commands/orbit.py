"""``floodjax orbit``: a period-N solution with its Floquet multipliers and type."""

from __future__ import annotations

import cmath
import math
from pathlib import Path

import numpy as np

from ..common import (
    optional_path as _optional_path,
    add_integrator_arguments,
    add_json_argument,
    add_model_arguments,
    integrator_options,
    parse_state,
    print_json,
    progress,
    resolve_model_and_params,
)


def register(sub):
    p = sub.add_parser(
        "orbit",
        help="period-N solution (Newton on the Poincaré map) with multipliers and Kawakami type",
        description="Find a period-N solution of the periodically forced model by Newton's method "
        "on the stroboscopic map T^N, with the Floquet multipliers of dT^N/du0 (autodiff), its "
        "stability and Kawakami's type; save a roll-response figure.",
    )
    add_model_arguments(p)
    p.add_argument("-N", "--period", type=int, default=1, help="period N of the solution (default 1)")
    p.add_argument("--u0", default=None, help="starting guess, e.g. phi_deg=20,theta_deg=0 (default: static heel)")
    p.add_argument(
        "--warmup",
        type=int,
        default=100,
        help="forcing periods simulated from the guess before Newton starts (default 100; 0 for none)",
    )
    p.add_argument("--t0", type=float, default=0.0, help="phase of the Poincaré section [s] (default 0)")
    p.add_argument("--tol", type=float, default=1e-10, help="Newton tolerance on max|T^N(u)-u| (default 1e-10)")
    p.add_argument("--max-iter", type=int, default=40, help="Newton iteration budget (default 40)")
    p.add_argument("--plot", type=_optional_path, default=Path("floodjax_orbit.png"), help="figure file ('' for none)")
    add_integrator_arguments(p)
    add_json_argument(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from ...periodic import find_periodic_orbit

    model, params, _ = resolve_model_and_params(args)
    guess = parse_state(model, args.u0, default=np.asarray(model.rest_state(params)))
    # the stage-looped kernels: this short job is dominated by tracing and compiling
    # (IntegratorOptions.rolled; the same arithmetic up to round-off)
    opts = integrator_options(args).replace(rolled=True)
    progress(f"finding a period-{args.period} solution of {type(model).__name__} ...", quiet=args.json)
    orbit = find_periodic_orbit(
        model,
        params,
        guess,
        period=args.period,
        t0=args.t0,
        options=opts,
        tol=args.tol,
        max_iter=args.max_iter,
        n_warmup=args.warmup,
    )
    result = {"model": type(model).__name__, "parameters": params.to_dict(), **orbit.summary()}
    fig_path = None
    if orbit.converged and args.plot is not None and "phi" in model.state_names:
        from ...flow import simulate
        from ...plotting import plot_roll_response

        n_per = max(3, 2 * args.period)
        # 200 fixed Dopri8 steps per period, saved at every step: the fused kernel (one
        # small program the compilation cache keeps), far more accurate than the figure
        # needs (30 steps per period already give ~1e-9)
        plot_opts = opts.replace(steps_per_period=200)
        traj = simulate(model, params, orbit.state, n_periods=n_per, t0=args.t0, n_save=200 * n_per + 1,
                        options=plot_opts)
        t = orbit.type()
        plot_roll_response(
            traj,
            orbit=orbit,
            title=f"period-{args.period} solution, type {t.label()}  (Ω = {float(params.Omega):g} rad/s, "
            + (f"A0 = {float(params.A0):g}, " if "A0" in type(params).names() else "")
            + f"A1 = {float(params.A1):g} s⁻²)",
            path=args.plot,
        )
        fig_path = str(args.plot)
    result["figure"] = fig_path
    if args.json:
        print_json(result)
        return 0 if orbit.converged else 1
    print(f"period-{orbit.period} solution: {result['status']} ({result['message']})")
    print(f"  Newton iterations {result['iterations']}, residual max|T^N(u0)-u0| = {result['residual']:.3e}")
    for k, v in result["state"].items():
        print(f"  {k:>18s} = {v: .6f}")
    if not orbit.converged:
        print("  (the last Newton iterate, not a periodic solution: no multipliers or type; try another --u0, "
              "a longer --warmup or tighter integrator tolerances)")
    if "multipliers" in result:
        print("  Floquet multipliers (|mu|, arg in deg):")
        for m in result["multipliers"]:
            z = complex(m["re"], m["im"])
            print(f"    {m['re']: .6f} {m['im']:+.6f}i   |mu| = {abs(z):.6f}  arg = {math.degrees(cmath.phase(z)):8.3f}")
        print(
            f"  type {result['type_unicode']} ({'stable' if result['stable'] else 'unstable'}, "
            f"{result['n_unstable']} unstable multiplier(s)); minimal period {result['minimal_period']}"
        )
    if fig_path:
        print(f"  roll-response figure written to {fig_path}")
    return 0 if orbit.converged else 1
