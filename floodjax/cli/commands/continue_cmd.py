"""``floodjax continue``: a one-parameter branch of period-N solutions with its G, I, H
points (and branch points), saved to .npz and drawn.

Example (Fig. 12c of the paper)::

    floodjax continue --param A1 --range 0,0.8 --set Omega=3.5 --set A0=1.0 --plot fig12c.png

Ranges and options may also come from a TOML file (``--params FILE``) with a
``[continuation]`` table: ``param = "A1"``, ``range = [0.0, 0.8]``, ``start``,
``period``, ``ds``, ``ds_max``, ``max_points``, ``direction``, ``second_param``.
"""

from __future__ import annotations

import math

import numpy as np

from ..common import (
    CLIError,
    add_integrator_arguments,
    add_json_argument,
    add_model_arguments,
    parse_state,
    print_json,
    progress,
    resolve_model_and_params,
)
from ...io import save_figure

_TABLE = "continuation"


def register(sub):
    p = sub.add_parser(
        "continue",
        help="continue a period-N solution in one parameter (folds, period doublings, Neimark-Sacker points)",
        description="Pseudo-arclength continuation of the period-N fixed points of the Poincaré map in one "
        "parameter, with the saddle-node (G), period-doubling (I) and Neimark-Sacker (H) points located by "
        "Newton's method on their extended systems (all derivatives by autodiff). Prints the special points, "
        "saves the branch (.npz + JSON metadata) and a figure (stable solid, unstable dotted).",
    )
    add_model_arguments(p)
    p.add_argument("--param", default=None, help="the continued parameter (e.g. A1)")
    p.add_argument("--range", default=None, metavar="LOW,HIGH",
                   help="parameter bounds, e.g. 0,0.8 (write --range=-1,1 when LOW is negative)")
    p.add_argument("--start", type=float, default=None,
                   help="start value of the parameter (default: its --set/--params value, else LOW)")
    p.add_argument("-N", "--period", type=int, default=None, help="period N (forcing periods; default 1)")
    p.add_argument("--u0", default=None, help="starting guess, e.g. phi_deg=20,theta_deg=0 (default: static heel)")
    p.add_argument("--warmup", type=int, default=200, help="forcing periods simulated before Newton starts (default 200)")
    p.add_argument("--second-param", default=None, help="parameter a later two-parameter run will use (shares compiled code)")
    p.add_argument("--symmetric", action="store_true", help="use the half-period symmetric map (A0 = 0)")
    p.add_argument("--ds", type=float, default=None, help="first step (default 0.01)")
    p.add_argument("--ds-max", type=float, default=None, help="largest step (default 0.05)")
    p.add_argument("--max-points", type=int, default=None, help="point budget per direction (default 500)")
    p.add_argument("--direction", choices=["both", "forward", "backward"], default=None)
    p.add_argument("--state", default=None, help="state drawn against the parameter (default phi)")
    p.add_argument("--out", default="floodjax_branch.npz", help="branch file ('' for none)")
    p.add_argument("--plot", default="floodjax_branch.png", help="figure file ('' for none)")
    add_integrator_arguments(p)
    add_json_argument(p)
    p.set_defaults(func=run)


def continuation_integrator(args, model=None, params=None, ranges=None):
    """The continuation integrator: fixed Dopri8 steps unless the user gives adaptive
    tolerances with --steps-per-period 0. Without --steps-per-period the count comes from
    the model's accuracy hook, ``model.steps_per_period(params)``
    (:meth:`floodjax.models.base.AbstractFlowModel.steps_per_period`), evaluated at the
    lowest forcing frequency in `ranges` ({parameter: (low, high)}) when the frequency
    parameter is swept (the map error grows as Ω falls)."""
    from ...continuation.system import DEFAULT_STEPS_PER_PERIOD
    from ...flow import IntegratorOptions
    from ..common import cli_solver

    solver = cli_solver(args.solver)
    spp = args.steps_per_period
    if spp is None:
        spp = DEFAULT_STEPS_PER_PERIOD
        if model is not None and params is not None and args.solver == "dopri8":
            freq = model.frequency_parameter
            p = params
            if freq is not None and ranges and freq in ranges:
                p = params.replace(**{freq: float(min(ranges[freq]))})
            asked = model.steps_per_period(p)
            spp = int(asked) if asked is not None else DEFAULT_STEPS_PER_PERIOD
    try:
        if spp == 0:
            return IntegratorOptions(solver=solver, rtol=args.rtol, atol=args.atol)
        return IntegratorOptions(solver=solver, steps_per_period=spp)
    except (TypeError, ValueError) as e:
        raise CLIError(str(e)) from None


def parse_range(text, name="--range"):
    if text is None:
        return None
    if isinstance(text, (list, tuple)):
        vals = list(text)
    else:
        vals = [t for t in str(text).split(",") if t.strip()]
    try:
        lo, hi = (float(v) for v in vals)
    except (TypeError, ValueError):
        raise CLIError(f"{name}: expected LOW,HIGH, got {text!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise CLIError(f"{name}: need finite LOW < HIGH, got {lo!r}, {hi!r}")
    return lo, hi


def _option(args, cfg, name, key=None, default=None):
    v = getattr(args, name, None)
    if v is not None:
        return v
    return cfg.get(key or name, default)


def build_system(model, params, args, symmetric, ranges=None):
    from ...continuation import map_system
    from ...models.base import AbstractFlowModel

    if isinstance(model, AbstractFlowModel):
        opts = continuation_integrator(args, model, params, ranges)
        return map_system(model, options=opts, symmetric=symmetric)
    if symmetric:
        raise CLIError("--symmetric needs a forced flow model")
    return map_system(model)


def start_state(model, params, system, args, period):
    from ...continuation import iterate_map
    from ...models.base import AbstractFlowModel
    from ...status import Status

    guess = parse_state(model, args.u0, default=np.asarray(model.rest_state(params)))
    if isinstance(model, AbstractFlowModel) and args.warmup:
        n = args.warmup * system.order
        n = ((n + period - 1) // period) * period
        u, st = iterate_map(system, params, guess, n)
        if st == Status.SUCCESS and np.all(np.isfinite(u)):
            guess = u
    return guess


def _prefetch_location_program(system, params, name, second, opts) -> None:
    """Start compiling the program that locates special points (the extended system of
    :func:`~floodjax.continuation.continue_branch`, the same one it would prefetch) in the
    background now, before the start settles: a cold run then overlaps that compilation
    with the settling's and the branch program's instead of starting it after the
    settling. A name the codec does not know is left to ``continue_branch`` to report."""
    if not (opts.detect and opts.locate):
        return
    from ...continuation.programs import programs_for
    from ...continuation.system import ParamCodec

    codec = ParamCodec(params)
    try:
        idx = codec.index(name)
        idx2 = codec.dummy if second is None else codec.index(second)
    except (TypeError, ValueError):
        return
    if idx2 != idx:
        programs_for(system, codec).prefetch_ext(idx, idx2)


def run(args) -> int:
    from ...continuation import ContinuationOptions, continue_branch

    if args.warmup is not None and args.warmup < 0:
        raise CLIError(f"--warmup must be an integer >= 0, got {args.warmup}")
    model, params, cfg_all = resolve_model_and_params(args)
    cfg = cfg_all.get(_TABLE, {})
    if not isinstance(cfg, dict):
        raise CLIError(f"--params: [{_TABLE}] must be a table")
    name = _option(args, cfg, "param")
    if not name:
        raise CLIError("give the continued parameter with --param NAME (or param = ... in [continuation])")
    rng = parse_range(_option(args, cfg, "range"))
    if rng is None:
        raise CLIError("give the parameter range with --range LOW,HIGH (or range = [LOW, HIGH])")
    if name not in type(params).names():
        raise CLIError(f"--param: unknown parameter name {name!r}; known parameters: {', '.join(type(params).names())}")
    given = any(a.split("=", 1)[0].strip() in (name, name + "_deg") for a in args.assignments) or name in cfg_all.get(
        "params", {}
    )
    start = _option(args, cfg, "start", default=float(params.get(name)) if given else rng[0])
    try:
        params = params.replace(**{name: float(start)})
        model.validate(params)
    except (TypeError, ValueError) as e:
        raise CLIError(f"--start {start!r}: {e}") from None
    period = int(_option(args, cfg, "period", default=1))
    symmetric = bool(args.symmetric or cfg.get("symmetric", False))
    opt_kw = {}
    for attr, key in (("ds", "ds"), ("ds_max", "ds_max"), ("max_points", "max_points")):
        v = _option(args, cfg, attr, key)
        if v is not None:
            opt_kw[key] = v
    try:
        opts = ContinuationOptions(**opt_kw)
        if "ds_max" in opt_kw and opts.ds > opts.ds_max:
            opts = opts.replace(ds=opts.ds_max)
    except (TypeError, ValueError) as e:
        raise CLIError(str(e)) from None
    system = build_system(model, params, args, symmetric, {name: rng})
    if period < 1:
        raise CLIError(f"--period must be >= 1, got {period}")
    # with the half-period map Q, the (asymmetric) period-N solutions are fixed points of Q^(2N)
    n_iter = 2 * period if symmetric else period
    quiet = args.json
    second = _option(args, cfg, "second_param")
    _prefetch_location_program(system, params, name, second, opts)
    progress(f"settling the start at {name} = {float(start):g} ...", quiet=quiet)
    u0 = start_state(model, params, system, args, n_iter)
    progress(f"continuing the period-{period} solution in {name} over [{rng[0]:g}, {rng[1]:g}] "
             "(the first run compiles for a while) ...", quiet=quiet)
    branch = continue_branch(
        system,
        params,
        u0,
        name,
        bounds={name: rng},
        period=n_iter,
        options=opts,
        direction=_option(args, cfg, "direction", default="both"),
        second_parameter=second,
        progress=(None if quiet else lambda m: progress(m)),
    )
    out_path = None
    if str(args.out):
        out_path = str(branch.save(args.out))
    fig_path = None
    state = args.state or cfg.get("state") or model.state_names[0]
    if str(args.plot):
        from ...plotting.bifurcation import plot_branch
        from ...plotting.style import use_agg_if_headless

        use_agg_if_headless()
        import matplotlib.pyplot as plt

        ax = plot_branch(branch, state)
        ax.set_title(f"period-{branch.solution_period} branch of {type(model).__name__} in {name}")
        ax.figure.tight_layout()
        save_figure(ax.figure, args.plot, dpi=130)
        plt.close(ax.figure)
        fig_path = str(args.plot)
    summary = branch.summary()
    summary.update(model=type(model).__name__, file=out_path, figure=fig_path)
    if args.json:
        print_json(summary)
        return 0 if branch.status.name == "SUCCESS" else 1
    print(f"branch in {name}: {len(branch)} points, ends {', '.join(s.name for s in branch.end_status)}, "
          f"max residual {summary['max_residual']:.2e}")
    if not branch.special_points:
        print("  no special points in the range")
    for sp in branch.special_points:
        print("  " + sp.describe())
    if out_path:
        print(f"  branch written to {out_path}")
    if fig_path:
        print(f"  figure written to {fig_path}")
    return 0 if branch.status.name == "SUCCESS" else 1
