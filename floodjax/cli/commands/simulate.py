"""``floodjax simulate``: a time series of the model, saved as CSV and plotted."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..common import (
    optional_path as _optional_path,
    CLIError,
    add_integrator_arguments,
    add_json_argument,
    add_model_arguments,
    integrator_options,
    parse_state,
    print_json,
    progress,
    resolve_model_and_params,
)
from ...io import save_figure


def register(sub):
    p = sub.add_parser(
        "simulate",
        help="integrate the model and write a time series (CSV) and a plot",
        description="Simulate the model from an initial state (default: the static heel), write "
        "the time series to CSV (angles in degrees) and a roll-response figure.",
    )
    add_model_arguments(p)
    p.add_argument("--u0", default=None, help="initial state, e.g. phi_deg=25,theta_deg=0 (default: static heel)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--periods", type=float, default=None, help="length in forcing periods (default 50)")
    g.add_argument("--t1", type=float, default=None, help="end time [s]")
    p.add_argument("--n-save", type=int, default=4001, help="number of saved samples (default 4001)")
    p.add_argument("--out", type=Path, default=Path("floodjax_simulation.csv"), help="CSV output file")
    p.add_argument("--plot", type=_optional_path, default=Path("floodjax_simulation.png"), help="figure file ('' for none)")
    add_integrator_arguments(p)
    add_json_argument(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from ...flow import simulate

    model, params, _ = resolve_model_and_params(args)
    u0 = parse_state(model, args.u0, default=np.asarray(model.rest_state(params)))
    opts = integrator_options(args)
    periods = args.periods
    if args.t1 is None and periods is None:
        periods = 50.0
    if model.forcing_frequency(params) is None and args.t1 is None:
        raise CLIError(f"{type(model).__name__} is autonomous: give --t1")
    progress(f"simulating {type(model).__name__} ...", quiet=args.json)
    traj = simulate(model, params, u0, t1=args.t1, n_periods=periods if args.t1 is None else None, n_save=args.n_save, options=opts)
    ts = np.asarray(traj.ts)
    us = np.asarray(traj.us)
    cols, data = ["t_s"], [ts]
    for i, n in enumerate(model.state_names):
        if i in model.angle_states:
            cols.append(n + ("_deg_per_s" if n.endswith("_dot") else "_deg"))
            data.append(np.degrees(us[:, i]))
        else:
            cols.append(n)
            data.append(us[:, i])
    import io

    from ...io import write_text

    buf = io.StringIO()
    np.savetxt(buf, np.column_stack(data), delimiter=",", header=",".join(cols), comments="")
    write_text(args.out, buf.getvalue())  # atomic and durable
    fig_path = None
    if args.plot is not None:
        from ...plotting import plot_roll_response, plot_time_series

        if "phi" in model.state_names:
            plot_roll_response(traj, title=f"{type(model).__name__}: simulation", path=args.plot)
        else:
            ax = plot_time_series(traj, model.state_names, degrees=False)
            save_figure(ax.figure, args.plot, dpi=130)
        fig_path = str(args.plot)
    status = traj.status
    from ...status import status_name

    result = {
        "model": type(model).__name__,
        "status": status_name(status),
        "t0": float(ts[0]),
        "t1": float(ts[-1]),
        "n_samples": int(ts.size),
        "csv": str(args.out),
        "figure": fig_path,
        "final_state": {c: float(d[-1]) for c, d in zip(cols[1:], data[1:])},
        "num_steps": int(np.asarray(traj.stats.get("num_steps", -1))),
    }
    if args.json:
        print_json(result)
    else:
        print(f"status: {result['status']}; {result['n_samples']} samples over [{result['t0']:g}, {result['t1']:g}] s")
        print(f"time series written to {args.out}" + (f", figure to {fig_path}" if fig_path else ""))
        if "phi_deg" in result["final_state"]:
            phi = np.degrees(us[:, 0])
            print(f"roll angle: mean {np.nanmean(phi):.2f} deg, min {np.nanmin(phi):.2f}, max {np.nanmax(phi):.2f}")
    return 0 if result["status"] == "SUCCESS" else 1
