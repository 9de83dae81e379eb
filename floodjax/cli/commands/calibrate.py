"""``floodjax calibrate``: fit free model parameters to reported bifurcation values (and other
targets) by Levenberg–Marquardt over re-located, implicitly differentiated targets.

Example (the paper's Fig. 12c, from the provisional flooded-ship coefficients)::

    floodjax calibrate --targets examples/calibration_fig12c.toml --json

The file (TOML; see :mod:`floodjax.calibration.files`) names the model, the free
parameters with bounds and scales, the constraints and the targets. Progress lines go to
stderr; ``--json`` prints the result (parameters, targets, errors, sensitivity matrix,
singular values, uncertainty, every start, statistics) on stdout; ``--out FILE.json``
writes it through ``floodjax.io``.
"""

from __future__ import annotations

from pathlib import Path

from ..common import CLIError, add_json_argument, print_json, progress


def register(sub):
    p = sub.add_parser(
        "calibrate",
        help="calibrate model parameters to reported bifurcation values (gradients through located points)",
        description="Levenberg-Marquardt calibration of free model parameters to targets (bifurcation values, "
        "equilibria, curve tips, Floquet multipliers) read from a TOML file. Every target is re-located by Newton "
        "from its previous solution at each step and differentiated by the implicit function theorem; a target "
        "that disappears is reported, not a crash. Prints the calibrated parameters, the residuals, the "
        "sensitivity matrix and its singular values.",
    )
    p.add_argument("--targets", type=Path, required=True, metavar="FILE.toml", help="calibration file (TOML)")
    p.add_argument("--starts", type=int, default=None, help="number of starts (overrides the file; >1: a Sobol design)")
    p.add_argument("--max-iterations", type=int, default=None, help="trial steps per start (overrides the file)")
    p.add_argument("--out", default="", help="write the result as JSON to this file ('' for none)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.add_argument("--no-cache", action="store_true", help="do not use the persistent compilation cache")
    add_json_argument(p)
    p.set_defaults(func=run)


def run(args) -> int:
    import dataclasses

    from ...calibration import load_calibration
    from ...continuation import enable_compilation_cache

    if not args.targets.exists():
        raise CLIError(f"--targets: file not found: {args.targets}")
    spec = load_calibration(args.targets)
    if args.starts is not None:
        if args.starts < 1:
            raise CLIError(f"--starts must be >= 1, got {args.starts}")
        spec = dataclasses.replace(spec, starts=args.starts)
    if args.max_iterations is not None:
        try:
            spec = dataclasses.replace(spec, options=dataclasses.replace(spec.options, max_iterations=args.max_iterations))
        except (TypeError, ValueError) as e:
            raise CLIError(f"--max-iterations: {e}") from None
    if not args.no_cache:
        enable_compilation_cache()
    quiet = args.quiet
    progress(f"calibrating {', '.join(f.display for f in spec.free)} to {len(spec.targets)} target(s) "
             "(the first run compiles for a while) ...", quiet=quiet)
    res = spec.run(progress=None if quiet else (lambda m: progress(m)))
    out_path = res.save(args.out) if str(args.out) else None
    summary = res.summary()
    summary.update(model=type(spec.model).__name__, file=out_path, source=spec.source)
    ok = res.status.name == "SUCCESS"
    if args.json:
        print_json(summary)
        return 0 if ok else 1
    print(res.table())
    if out_path:
        print(f"result written to {out_path}")
    return 0 if ok else 1
