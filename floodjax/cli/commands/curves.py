"""``floodjax curves``: two-parameter bifurcation sets (G, I, H curves and their
codimension-two points) in a parameter plane, e.g. the paper's (Ω, A1) diagrams.

Example (Fig. 11b)::

    floodjax curves --x Omega --x-range 2,5 --y A1 --y-range 0,0.8 --seed 3.0 --seed 3.5 \\
        --set A0=1.0 --plot fig11b.png

A TOML file (``--params FILE``) may hold a ``[curves]`` table: ``x``, ``x_range``, ``y``,
``y_range``, ``seeds = [3.0, 3.5]``, ``max_period``, ``symmetric``.
"""

from __future__ import annotations


import numpy as np

from ..common import CLIError, add_integrator_arguments, add_json_argument, add_model_arguments, print_json, progress
from ..common import resolve_model_and_params
from .continue_cmd import build_system, parse_range, start_state
from ...io import save_figure

_TABLE = "curves"


def register(sub):
    p = sub.add_parser(
        "curves",
        help="bifurcation sets in a parameter plane (G, I, H curves and codimension-two points)",
        description="Follow period-N solutions along seed lines of the (x, y) plane, locate their folds (G), "
        "period doublings (I) and Neimark-Sacker points (H), continue each as a curve across the plane, switch "
        "at period doublings up to --max-period, and report the codimension-two points (cusps, fold-flip, "
        "generalized period doubling, strong resonances).",
    )
    add_model_arguments(p)
    p.add_argument("--x", default=None, help="horizontal parameter (default Omega)")
    p.add_argument("--x-range", default=None, metavar="LOW,HIGH")
    p.add_argument("--y", default=None, help="vertical parameter, followed along the seed lines (default A1)")
    p.add_argument("--y-range", default=None, metavar="LOW,HIGH")
    p.add_argument("--seed", type=float, action="append", default=None, help="x value of a seed line (repeatable)")
    p.add_argument("--y-start", type=float, default=None, help="where the seed branches start in y (default: LOW)")
    p.add_argument("--max-period", type=int, default=None, help="longest period followed (default 2)")
    p.add_argument("--symmetric", choices=["auto", "on", "off"], default="auto",
                   help="use the half-period symmetric map (auto: when the model is symmetric at these parameters)")
    p.add_argument("--u0", default=None, help="starting guess on the seed lines (default: static heel)")
    p.add_argument("--warmup", type=int, default=200, help="forcing periods simulated before Newton starts")
    p.add_argument("--max-points", type=int, default=None, help="point budget per curve direction (default 400)")
    p.add_argument("--out", default="floodjax_curves.npz", help="result file ('' for none)")
    p.add_argument("--plot", default="floodjax_curves.png", help="figure file ('' for none)")
    add_integrator_arguments(p)
    add_json_argument(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from ...continuation import ContinuationOptions, Seed, bifurcation_set
    from ...continuation.system import check_half_period_symmetry
    from ...models.base import AbstractFlowModel

    if args.warmup is not None and args.warmup < 0:
        raise CLIError(f"--warmup must be an integer >= 0, got {args.warmup}")
    if args.max_points is not None and args.max_points < 1:
        raise CLIError(f"--max-points must be an integer >= 1, got {args.max_points}")
    model, params, cfg_all = resolve_model_and_params(args)
    cfg = cfg_all.get(_TABLE, {})
    if not isinstance(cfg, dict):
        raise CLIError(f"--params: [{_TABLE}] must be a table")
    x = args.x or cfg.get("x", "Omega")
    y = args.y or cfg.get("y", "A1")
    names = type(params).names()
    for flag, nm in (("--x", x), ("--y", y)):
        if nm not in names:
            raise CLIError(f"{flag}: unknown parameter name {nm!r}; known parameters: {', '.join(names)}")
    if x == y:
        raise CLIError("--x and --y must be different parameters")
    xr = parse_range(args.x_range if args.x_range is not None else cfg.get("x_range"), "--x-range")
    yr = parse_range(args.y_range if args.y_range is not None else cfg.get("y_range"), "--y-range")
    if xr is None or yr is None:
        raise CLIError("give both --x-range and --y-range (or x_range, y_range in [curves])")
    seeds = args.seed if args.seed is not None else cfg.get("seeds")
    if not seeds:
        raise CLIError("give at least one seed line with --seed X (or seeds = [...] in [curves])")
    for s in seeds:
        if not (xr[0] <= float(s) <= xr[1]):
            raise CLIError(f"--seed {s}: outside --x-range {xr}")
    max_period = int(args.max_period if args.max_period is not None else cfg.get("max_period", 2))
    if max_period < 1:
        raise CLIError("--max-period must be >= 1")
    sym = args.symmetric if args.symmetric != "auto" else cfg.get("symmetric", "auto")
    if sym is True:
        sym = "on"
    symmetric = False
    if sym == "on":
        symmetric = True
    elif sym == "auto" and isinstance(model, AbstractFlowModel) and model.forcing_frequency(params) is not None:
        symmetric = check_half_period_symmetry(model, params) < 1e-10 and check_half_period_symmetry(
            model, params.replace(**{x: float(params.get(x)) * 1.01 + 0.01, y: float(params.get(y)) * 1.01 + 0.01})
        ) < 1e-10
    system = build_system(model, params, args, symmetric, {x: xr, y: yr})
    period = 2 if symmetric else 1
    quiet = args.json
    y0 = args.y_start if args.y_start is not None else cfg.get("y_start", yr[0])
    if not (yr[0] <= y0 <= yr[1]):
        raise CLIError(f"--y-start {y0}: outside --y-range {yr}")
    seed_objs = []
    for s in seeds:
        p0 = params.replace(**{x: float(s), y: float(y0)})
        progress(f"settling the start at {x} = {float(s):g}, {y} = {float(y0):g} ...", quiet=quiet)
        u0 = start_state(model, p0, system, args, period)
        seed_objs.append(Seed(float(s), np.asarray(u0), period, float(y0)))
    copt = ContinuationOptions(max_points=int(args.max_points if args.max_points is not None
                                              else cfg.get("max_points", 400)))
    progress(f"bifurcation set in ({x}, {y}){' with the half-period symmetric map' if symmetric else ''} "
             "(the first run compiles for a while) ...", quiet=quiet)
    bset = bifurcation_set(
        system, params, x, y, bounds={x: xr, y: yr}, seeds=seed_objs, max_period=max_period,
        curve_options=copt, progress=(None if quiet else lambda m: progress(m)),
    )
    out_path = str(bset.save(args.out)) if str(args.out) else None
    fig_path = None
    if str(args.plot):
        from ...plotting.bifurcation import plot_bifurcation_set
        from ...plotting.style import use_agg_if_headless

        use_agg_if_headless()
        import matplotlib.pyplot as plt

        ax = plot_bifurcation_set(bset, title=f"{type(model).__name__}: bifurcation set in ({x}, {y})")
        ax.figure.tight_layout()
        save_figure(ax.figure, args.plot, dpi=130)
        plt.close(ax.figure)
        fig_path = str(args.plot)
    if args.json:
        s = bset.summary()
        s.update(model=type(model).__name__, file=out_path, figure=fig_path, symmetric=symmetric)
        print_json(s)
        return 0
    print(f"{len(bset.curves)} curve(s) in ({x}, {y}) from {len(bset.branches)} branch(es), "
          f"{bset.stats['wall_time_s']:.1f} s")
    for c in bset.curves:
        rx = c.values[:, c.parameters.index(x)]
        ry = c.values[:, c.parameters.index(y)]
        print(f"  {c.label:4s} {len(c):4d} points  {x} {rx.min():.4g}..{rx.max():.4g}  {y} {ry.min():.4g}..{ry.max():.4g}")
    for f in bset.failures:
        print(f"  failed {f['stage']} ({f['label']}): {f['status']}: {f['message']}")
    pts = bset.special_points
    if pts:
        print("codimension-two points:")
        for sp in pts:
            print("  " + sp.describe())
    if out_path:
        print(f"result written to {out_path}")
    if fig_path:
        print(f"figure written to {fig_path}")
    return 0
