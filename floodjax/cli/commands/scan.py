"""``floodjax scan``: a chaos indicator over a two-parameter grid (resumable), with a heat map."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from ..common import CLIError, add_json_argument, add_model_arguments, print_json, progress, resolve_model_and_params
from .lyapunov import add_lyapunov_arguments, lyapunov_options, model_steps_per_point, resolve_steps_per_period
from ...io import save_figure


def _axis(text: str, flag: str):
    parts = text.split(":")
    if len(parts) != 4:
        raise CLIError(f"{flag} {text!r}: expected NAME:START:STOP:NUM, e.g. Omega:2:4.5:51")
    name = parts[0].strip()
    try:
        a, b, num = float(parts[1]), float(parts[2]), int(parts[3])
    except ValueError:
        raise CLIError(f"{flag} {text!r}: START and STOP must be numbers and NUM an integer") from None
    if not (math.isfinite(a) and math.isfinite(b)) or num < 1:
        raise CLIError(f"{flag} {text!r}: need finite START, STOP and NUM >= 1")
    deg = False
    if name.endswith("_deg"):
        name, deg = name[:-4], True
    vals = np.linspace(a, b, num)
    return name, (np.radians(vals) if deg else vals)


def _seconds(text: str) -> float:
    """argparse type of --wait: a number of seconds >= 0 or 'inf'."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds >= 0 or 'inf', got {text!r}") from None
    if math.isnan(v) or v < 0:
        raise argparse.ArgumentTypeError(f"expected a number of seconds >= 0 or 'inf', got {text!r}")
    return v


def register(sub):
    p = sub.add_parser(
        "scan",
        help="a chaos indicator (λ1, spectrum, stroboscopic spread, period) over a parameter grid",
        description="Scan a two-parameter grid (default: the model's forcing frequency and amplitude over its "
        "parameter window, Ω from 2 to 4.5 and A1 from 0 to 0.8 for the flooded ship) and write "
        "the result chunk by chunk to a directory (manifest.json, chunks/*.npz, result.npz: plain "
        "numpy/JSON) plus a heat-map PNG. Rerunning the same command resumes an interrupted scan. On a "
        "CPU every core becomes a JAX device and the grid is sharded over them (FLOODJAX_HOST_DEVICES=1 "
        "or an explicit XLA_FLAGS device count overrides this).",
    )
    add_model_arguments(p)
    p.add_argument("--x", default=None,
                   help="x axis NAME:START:STOP:NUM (default: the model's forcing frequency over its parameter "
                   "window at 51 points, Omega:2:4.5:51 for the flooded ship)")
    p.add_argument("--y", default=None,
                   help="y axis NAME:START:STOP:NUM (default: the model's forcing amplitude over its parameter "
                   "window at 41 points, A1:0:0.8:41 for the flooded ship)")
    p.add_argument("--quantity", default="lambda1", choices=["lambda1", "spectrum", "spread", "period"],
                   help="per-point quantity (default lambda1)")
    add_lyapunov_arguments(p)
    p.add_argument("--samples", type=int, default=64, help="stroboscopic samples for spread/period (default 64)")
    p.add_argument("--max-period", type=int, default=16, help="longest period detected (default 16)")
    p.add_argument("--chunk-size", type=int, default=None,
                   help="points per compiled batch (default: 256 per CPU device, 16384 per accelerator)")
    p.add_argument("--out", type=Path, default=Path("floodjax_scan"), help="output directory (default floodjax_scan)")
    p.add_argument("--plot", default=None,
                   help="heat-map PNG (default OUT/heatmap.png; '' for none)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing, different scan in --out")
    p.add_argument("--wait", type=_seconds, default=0.0, metavar="SECONDS",
                   help="when another process is writing --out (its lock file floodjax.lock), wait up to SECONDS "
                   "for it ('inf': no limit) instead of stopping at once (default 0). The lock of a killed "
                   "process is taken over automatically")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_json_argument(p)
    p.set_defaults(func=run)


def _use_all_cpu_cores() -> None:
    """Expose every CPU core as a JAX host device (XLA:CPU runs one device on one core, and
    the scan shards over devices), unless XLA_FLAGS already sets the count or
    FLOODJAX_HOST_DEVICES says otherwise. Must run before JAX starts its backends; it has no
    effect on GPU/TPU devices."""
    import os

    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_force_host_platform_device_count" in flags:
        return
    try:
        from jax._src import xla_bridge

        if xla_bridge._backends:  # backends already started: too late to change
            return
    except (ImportError, AttributeError):  # pragma: no cover - a JAX without this detail
        pass
    n = int(os.environ.get("FLOODJAX_HOST_DEVICES", os.cpu_count() or 1))
    if n > 1:
        os.environ["XLA_FLAGS"] = f"{flags} --xla_force_host_platform_device_count={n}".strip()


#: how the summary names each failure class (floodjax.scan.result.FailureClass)
_CLASS_LABELS = {
    "LEFT_VALIDITY_RANGE": "left the validity range (capsize)",
    "STEP_TOO_COARSE": "integration failed inside the range (step too coarse)",
    "OTHER": "other failures",
}


def _failure_summary(res, model, args, per_point, steps_all: int) -> dict:
    """The summary's failure entries: counts by class (:meth:`ScanResult.failure_classes`),
    for each class its first point, the record's message and the ``floodjax lyapunov``
    command that integrates that point as the scan did and, on failure, explains it
    (model.explain_failure: an adaptive re-run); ``failed_note`` sums it up."""
    from ...lyapunov.lanes import REFINE_FACTOR
    from ...scan.result import FailureClass

    fc = np.asarray(res.failure_class).ravel()  # grid order, as res.points (N,)
    counts = res.failure_classes()
    examples = {}
    for cls in FailureClass:
        idx = np.nonzero(fc == cls)[0]
        if not idx.size:
            continue
        i = int(idx[0])
        where = " ".join(f"{n}={float(v[i]):.6g}" for n, v in res.points.items())
        steps = int(per_point.ravel()[i]) if per_point is not None else int(steps_all)
        how = f"--steps-per-period {steps}" + (f" --solver {args.solver}" if args.solver else "")
        cmd = f"floodjax lyapunov --model {model.name} --set {where.replace(' ', ' --set ')} {how}"
        msg = res.failure_message(i) or "no failure record (the quantity keeps none)"
        examples[cls.name] = {"point": where, "message": msg, "command": cmd}
    parts = [f"{v} {_CLASS_LABELS.get(k, k)}" for k, v in counts.items()]
    first = next(iter(examples.values()))
    note = (f"{', '.join(parts)} (classified per point from the last valid state, the model's validity range and "
            f"a re-run of the failed period with {REFINE_FACTOR}x finer steps: see docs/lyapunov.md, "
            "'Failed points'); "
            f"'{first['command']}' explains one point (the first failed one here) with an adaptive re-run")
    return {"failed_by_class": counts, "failed_examples": examples, "failed_note": note}


def run(args) -> int:
    _use_all_cpu_cores()
    from ...io import FileFormatError
    from ...scan import LargestExponent, Period, Spectrum, StroboscopicSpread, parameter_scan
    from ...scan.driver import default_axis

    model, params, _ = resolve_model_and_params(args)
    try:
        x = _axis(args.x, "--x") if args.x is not None else default_axis(model, "x", 51)
        y = _axis(args.y, "--y") if args.y is not None else default_axis(model, "y", 41)
    except ValueError as e:
        raise CLIError(f"{e} (--x and --y: NAME:START:STOP:NUM)") from None
    names = type(params).names()
    for flag, (name, _) in (("--x", x), ("--y", y)):
        if name not in names:
            raise CLIError(f"{flag}: unknown parameter {name!r} for {type(params).__name__}; known parameters: "
                           f"{', '.join(names)}")
    corners = [params.replace(**{x[0]: float(a), y[0]: float(b)}) for a in (x[1][0], x[1][-1]) for b in (y[1][0], y[1][-1])]
    per_point = None
    if args.quantity in ("lambda1", "spectrum"):
        X, Y = np.meshgrid(x[1], y[1])
        per_point = model_steps_per_point(args, model, params, {x[0]: X, y[0]: Y})
    resolve_steps_per_period(args, model, corners)
    if per_point is not None:
        args.steps_per_period = int(per_point.max())
    if args.quantity in ("lambda1", "spectrum"):
        opts = lyapunov_options(args)
        quantity = LargestExponent(opts) if args.quantity == "lambda1" else Spectrum(opts)
    else:
        kw = dict(n_transient=args.transient, n_samples=args.samples, t0=args.t0,
                  steps_per_period=max(args.steps_per_period, 30))
        try:
            quantity = StroboscopicSpread(**kw) if args.quantity == "spread" else Period(max_period=args.max_period, **kw)
        except (TypeError, ValueError) as e:
            raise CLIError(str(e)) from None
    quiet = args.quiet or args.json
    steps_note = (f"{args.steps_per_period} steps per period" if per_point is None else
                  f"{int(per_point.min())}–{int(per_point.max())} {args.solver or 'dopri8'} steps per period "
                  f"(per point, from {type(model).__name__}.scan_steps_per_period)")
    progress(f"scanning {x[0]} × {y[0]} ({len(x[1])} × {len(y[1])} points) of {type(model).__name__} "
             f"for {args.quantity} into {args.out}, {steps_note} ...", quiet=quiet)
    try:
        res = parameter_scan(model, params, x=x, y=y, quantity=quantity, chunk_size=args.chunk_size, path=args.out,
                             overwrite=args.overwrite, progress=not quiet, lock_wait=args.wait,
                             steps_per_period=None if per_point is None else per_point.ravel())
    except FileFormatError as e:
        raise CLIError(str(e)) from None
    fig = None
    plot = args.out / "heatmap.png" if args.plot is None else (Path(args.plot) if args.plot else None)
    if plot is not None:
        from ...plotting.lyapunov import plot_scan_heatmap

        ax = plot_scan_heatmap(res, title=f"{type(model).__name__}: {args.quantity}")
        ax.figure.tight_layout()
        save_figure(ax.figure, plot, dpi=130)
        fig = str(plot)
    name = {"spectrum": "lambda1"}.get(args.quantity, args.quantity)
    vals = np.asarray(res[name], dtype=float)
    timing = res.manifest.get("timing", {})
    summary = {
        "model": type(model).__name__,
        "quantity": args.quantity,
        "shape": list(res.shape),
        "axes": {n: [float(v[0]), float(v[-1]), len(v)] for n, v in res.axes},
        "directory": str(args.out),
        "result_file": str(args.out / "result.npz"),
        "figure": fig,
        "failed_points": res.n_failed,
        "steps_per_period": ([args.steps_per_period] * 2 if per_point is None
                             else [int(per_point.min()), int(per_point.max())]),
        "computed_points": timing.get("computed_points"),
        "elapsed_s": timing.get("elapsed_s"),
        "points_per_s": timing.get("points_per_s"),
        "min": float(np.nanmin(vals)) if np.any(np.isfinite(vals)) else None,
        "max": float(np.nanmax(vals)) if np.any(np.isfinite(vals)) else None,
    }
    if res.n_failed:
        steps = args.steps_per_period if args.quantity in ("lambda1", "spectrum") else quantity.steps_per_period
        summary.update(_failure_summary(res, model, args, per_point, steps))
    if name == "lambda1":
        summary["fraction_chaotic"] = float(np.mean(vals[np.isfinite(vals)] > 0.01)) if np.any(np.isfinite(vals)) else None
    if args.json:
        print_json(summary)
        return 0
    print(f"scan of {args.quantity}: {summary['shape'][0]} × {summary['shape'][1]} points, "
          f"{summary['failed_points']} failed; data in {summary['result_file']}")
    if "failed_by_class" in summary:
        counts = ", ".join(f"{_CLASS_LABELS.get(k, k)} {v}" for k, v in summary["failed_by_class"].items())
        print(f"  failed points by class: {counts}")
        for k, ex in summary["failed_examples"].items():
            print(f"  - {_CLASS_LABELS.get(k, k)}, e.g. at {ex['point']}: {ex['message']}")
            print(f"    explain this point: {ex['command']}")
    if summary["computed_points"]:
        print(f"  computed {summary['computed_points']} points in {summary['elapsed_s']:.1f} s "
              f"({summary['points_per_s']:.0f} points/s)")
    else:
        print("  all chunks were already done (resumed)")
    print(f"  {name}: min {summary['min']}, max {summary['max']}")
    if "fraction_chaotic" in summary and summary["fraction_chaotic"] is not None:
        print(f"  fraction with λ1 > 0.01 1/s: {summary['fraction_chaotic']:.3f}")
    if fig:
        print(f"  heat map written to {fig}")
    return 0
