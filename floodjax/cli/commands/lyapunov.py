"""``floodjax lyapunov``: the Lyapunov spectrum at one parameter point."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..common import (
    CLIError,
    add_json_argument,
    add_model_arguments,
    parse_state,
    print_json,
    progress,
    resolve_model_and_params,
)
from ...io import save_figure

_SOLVERS = ("dopri8", "dopri5", "tsit5")


def add_lyapunov_arguments(p, *, transient: int = 200, average: int = 500) -> None:
    g = p.add_argument_group("Lyapunov spectrum")
    g.add_argument("--transient", type=int, default=transient,
                   help=f"forcing periods discarded before the tangent starts (maps: iterations; default {transient})")
    g.add_argument("--average", type=int, default=average, help=f"periods averaged (maps: iterations; default {average})")
    g.add_argument("--align", type=int, default=10, help="periods of basis alignment before averaging (default 10)")
    g.add_argument("--steps-per-period", type=int, default=None,
                   help="fixed Runge–Kutta steps per forcing period / per --interval (default: the model's "
                   "own choice, model.scan_steps_per_period (the box ship: a constant step across its section "
                   "change, with tsit5) or its one-period accuracy check, model.steps_per_period; 10 for "
                   "models that state none)")
    g.add_argument("--solver", default=None, choices=_SOLVERS,
                   help="Runge–Kutta tableau (default dopri8; tsit5 for a box-ship scan, see floodjax scan)")
    g.add_argument("--interval", type=float, default=1.0,
                   help="re-orthonormalisation interval of an autonomous flow [time units] (default 1)")
    g.add_argument("--n-exponents", type=int, default=None, help="how many exponents (default: all)")
    g.add_argument("--t0", type=float, default=0.0, help="phase of the section [s] (default 0)")


#: fixed steps per period of the Lyapunov paths for models that state no choice
DEFAULT_LYAPUNOV_STEPS = 10
#: the one-period map error the lyapunov and scan commands ask a model's steps-per-period
#: hook for: the error of the long-standing default, 10 Dopri8 steps at Ω = 3.5 (1.2e-5), with
#: room; exponents converge to ~1e-3 1/s over hundreds of periods, far coarser than the
#: bifurcation values' 1e-9. Never fewer than DEFAULT_LYAPUNOV_STEPS steps
LYAPUNOV_MAP_ACCURACY = 1e-4


def resolve_steps_per_period(args, model, params_list) -> int:
    """``--steps-per-period`` if given, else the most that ``model.steps_per_period`` asks
    for at LYAPUNOV_MAP_ACCURACY over `params_list` (e.g. the corners of a scan grid), at
    least 10; stored back on
    `args` so every option built from it agrees."""
    from ...models.base import AbstractFlowModel

    if args.steps_per_period is None:
        asked = ([model.steps_per_period(p, LYAPUNOV_MAP_ACCURACY) for p in params_list]
                 if isinstance(model, AbstractFlowModel) else [])
        args.steps_per_period = max([DEFAULT_LYAPUNOV_STEPS, *(int(n) for n in asked if n is not None)])
    return args.steps_per_period


def model_steps_per_point(args, model, params, points: dict):
    """The model's own fixed steps per period for the Lyapunov paths at `points`
    (``{name: array}`` of the varied parameters; ``{}``: the point `params` itself), from
    :meth:`~floodjax.models.base.AbstractFlowModel.scan_steps_per_period`, when
    ``--steps-per-period`` is not given; its solver (``model.scan_solver``) is then the
    default of ``--solver``. ``None`` when the user chose the steps, for map models and
    for models that state no per-point choice. The one rule behind ``floodjax lyapunov``
    and ``floodjax scan``, so a point of a scan and the same point alone are integrated
    alike."""
    from ...models.base import AbstractFlowModel

    if args.steps_per_period is not None or not isinstance(model, AbstractFlowModel):
        return None
    per = model.scan_steps_per_period(params, points)
    if per is None:
        return None
    if args.solver is None:
        args.solver = model.scan_solver
    return np.asarray(per)


#: relative difference between the exponents' sum and the time-averaged divergence above
#: which the lyapunov command warns (chosen: at converged steps the two agree to 1e-6–4e-3
#: on the flooded ship and the box ship; the box at A1 = 0.7, Ω = 3.5 with 36 Tsit5 steps per
#: period differs by 0.16 while its λ1 is 50 % high against 4× and 8× finer steps)
DIVERGENCE_MISMATCH_WARN = 1e-2


def divergence_warning(total, mean_divergence, args):
    """The warning text when the exponents' sum and the time-averaged divergence of the
    vector field disagree by more than :data:`DIVERGENCE_MISMATCH_WARN` (relative), else
    ``None``. For a flow the phase volume contracts at the mean divergence (Liouville), so
    the sum of all exponents equals it; a fixed-step integration too coarse for the motion
    breaks that first, and the exponents themselves are then not to be trusted."""
    if not (np.isfinite(total) and np.isfinite(mean_divergence)):
        return None
    rel = abs(total - mean_divergence) / max(abs(mean_divergence), 1e-300)
    if rel <= DIVERGENCE_MISMATCH_WARN:
        return None
    n = args.steps_per_period
    return (f"the exponents' sum differs from the time-averaged divergence by {100 * rel:.1f} % (they must agree: "
            f"the phase volume contracts at the mean divergence), so {n} {args.solver or 'dopri8'} steps per period "
            f"are too coarse for this motion and the exponents are not reliable; rerun with more, e.g. "
            f"--steps-per-period {4 * n}")


def failure_report(model, params, u0, args):
    """``model.explain_failure`` for a failed spectrum of a forced flow model (the
    transient plus averaged periods re-run at the same steps per period); ``None`` for
    other models or when the re-run finds nothing."""
    from ...models.base import AbstractFlowModel, FailureReason

    if not isinstance(model, AbstractFlowModel) or model.forcing_frequency(params) is None:
        return None
    rep = model.explain_failure(params, np.asarray(u0), t0=args.t0,
                                n_periods=args.transient + args.align + args.average,
                                steps_per_period=args.steps_per_period)
    return None if rep.reason == FailureReason.NONE else rep


def lyapunov_options(args, **overrides):
    import diffrax

    from ...lyapunov import LyapunovOptions

    solver = {"dopri8": diffrax.Dopri8, "dopri5": diffrax.Dopri5, "tsit5": diffrax.Tsit5}[args.solver or "dopri8"]()
    kw = dict(
        n_transient=args.transient, n_average=args.average, n_align=args.align,
        steps_per_period=args.steps_per_period, solver=solver, interval=args.interval,
        n_exponents=args.n_exponents, t0=args.t0,
    )
    kw.update(overrides)
    try:
        return LyapunovOptions(**kw)
    except (TypeError, ValueError) as e:
        raise CLIError(str(e)) from None


def map_lyapunov_options(args):
    """The MapLyapunovOptions of the command's arguments (a CLIError for bad values)."""
    from ...lyapunov import MapLyapunovOptions

    try:
        return MapLyapunovOptions(n_transient=args.transient, n_average=args.average, n_align=args.align,
                                  n_exponents=args.n_exponents)
    except (TypeError, ValueError) as e:
        raise CLIError(str(e)) from None


def register(sub):
    p = sub.add_parser(
        "lyapunov",
        help="Lyapunov spectrum at one parameter point (tangent flow by autodiff, QR every period)",
        description="Compute the Lyapunov spectrum of the model at one parameter point: the tangent "
        "flow from jax.linearize of the vector field, re-orthonormalised by QR every forcing period "
        "(Benettin et al. 1980; Shimada & Nagashima 1979), after a transient. Prints the exponents "
        "[1/s], their sum against the time-averaged divergence of the vector field, the Kaplan–Yorke "
        "dimension and the convergence; optionally plots the running averages.",
    )
    add_model_arguments(p)
    p.add_argument("--u0", default=None, help="initial state, e.g. phi_deg=20,theta_deg=0 (default: static heel)")
    add_lyapunov_arguments(p)
    p.add_argument("--no-divergence", action="store_true",
                   help="do not integrate the divergence of the vector field alongside (slightly faster)")
    p.add_argument("--plot", type=Path, default=None, help="write a convergence figure to this PNG")
    add_json_argument(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from ...lyapunov import lyapunov_spectrum, map_lyapunov_spectrum
    from ...models.base import AbstractMapModel

    model, params, _ = resolve_model_and_params(args)
    is_map = isinstance(model, AbstractMapModel)
    default = np.asarray(model.rest_state(params))
    u0 = parse_state(model, args.u0, default=default)
    progress(f"Lyapunov spectrum of {type(model).__name__} ...", quiet=args.json)
    if is_map:
        res = map_lyapunov_spectrum(model, params, u0, options=map_lyapunov_options(args))
    else:
        own = model_steps_per_point(args, model, params, {})
        if own is not None:
            args.steps_per_period = int(own.max())
        resolve_steps_per_period(args, model, [params])
        opts = lyapunov_options(args, divergence=not args.no_divergence)
        res = lyapunov_spectrum(model, params, u0, options=opts)
    summary = res.summary()
    result = {"model": type(model).__name__, "parameters": params.to_dict(), **summary}
    if args.plot is not None and str(args.plot):
        from ...plotting.lyapunov import plot_spectrum_convergence

        ax = plot_spectrum_convergence(res, title=f"{type(model).__name__}: running averages of the exponents")
        ax.figure.tight_layout()
        save_figure(ax.figure, args.plot, dpi=130)
        result["figure"] = str(args.plot)
    ok = summary["status"] == "SUCCESS"
    report = None if (ok or is_map) else failure_report(model, params, u0, args)
    if report is not None:
        # result["failure"] (from the summary): the lanes' own record, classified from the
        # last valid state; result["explanation"]: the adaptive re-run of explain_failure
        result["explanation"] = {"reason": report.reason.name, "time": report.time, "period": report.period,
                                 "state": [float(x) for x in report.state], "message": report.message}
    warning = (divergence_warning(summary["sum"], summary["mean_divergence"], args)
               if ok and "mean_divergence" in summary else None)
    if warning:
        result["warning"] = warning
    if args.json:
        print_json(result)
        return 0 if ok else 1
    print(f"Lyapunov spectrum: {summary['status']}")
    if "failure" in summary:
        print(f"  where and why: {summary['failure']['message']}")
    if report is not None:
        print(f"  re-run with an adaptive check (model.explain_failure): {report.message}")
    for i, lam in enumerate(summary["exponents"]):
        conv = summary["convergence"][i]
        print(f"  λ{i + 1} = {lam: .6f} {summary['units']}   (change over the last half {conv:.1e})")
    print(f"  sum = {summary['sum']: .6f} {summary['units']}")
    if "mean_divergence" in summary:
        md = summary["mean_divergence"]
        rel = abs(summary["sum"] - md) / max(abs(md), 1e-300)
        print(f"  time-averaged divergence = {md: .6f} (relative difference {rel:.1e})")
        if warning:
            print(f"  WARNING: {warning}")
    dky = summary["kaplan_yorke_dimension"]
    if not is_map and model.forcing_frequency(params) is not None:
        # the state-space exponents; the forced flow's attractor in (u, t) has one more
        # (zero) exponent along time, so its dimension is one higher (paper, section 2:
        # D_L of the embedded data includes that direction)
        print(f"  Kaplan–Yorke dimension = {dky:.4f} (Poincaré-map attractor; {dky + 1:.4f} for the flow in (u, t))")
    else:
        print(f"  Kaplan–Yorke dimension = {dky:.4f}")
    print(f"  averaged over {summary['averaged_periods']} intervals of {summary['interval']:.6g}")
    if "figure" in result:
        print(f"  convergence figure written to {result['figure']}")
    return 0 if ok else 1
