"""``floodjax fit-decay``: damping and natural period from measured roll-decay records.

For every file: read the record (the columns and units it guessed are said), find the
release and where the free decay ends, run the classic decay analysis (peaks,
logarithmic decrement, extinction curve, period); then fit the model to all records
jointly by Levenberg–Marquardt through the integrator; print the tables (or ``--json``),
the comparison of the two analyses (one-degree-of-freedom model), the dimensional
damping when the ship is given, and write figures only where asked.
"""

from __future__ import annotations

import math
from pathlib import Path

from ..common import CLIError, add_json_argument, load_toml, optional_path, parse_assignments, print_json, progress

_MODELS = {"roll": "RollModel (1 DOF, intact ship)", "flooded": "FloodedShip (2 DOF: roll and flooded water)"}
_FIGURES = {
    "fit": "decay_fit.png",
    "residual": "decay_residual.png",
    "extinction": "decay_extinction.png",
    "damping": "decay_damping.png",
    "analysis": "decay_analysis.png",
}


def register(sub):
    p = sub.add_parser(
        "fit-decay",
        help="damping coefficients and natural period from roll-decay records",
        description="Classic decay analysis and gradient-based fit of the damping (and restoring) "
        "coefficients to one or several free-decay records (CSV, whitespace text or .npy). Figures are "
        "written only when asked: --plot-dir DIR writes all of them into DIR, --plot-fit etc. one each. "
        "Options marked 'per file' take one value for every file or a comma-separated list with one value "
        "per file ('-' for the default).",
    )
    p.add_argument("files", nargs="+", type=Path, help="decay records (CSV, whitespace text or .npy)")
    g = p.add_argument_group("input")
    g.add_argument("--time-col", default=None, help="time column: header name or 0-based index (default: 'time'/'t', else 0)")
    g.add_argument("--roll-col", default=None, help="roll column: name or 0-based index (default: named like phi/roll/heel, "
                   "else the one column that looks like a roll decay; the choice is reported)")
    g.add_argument("--theta-col", default=None, help="flooded-water angle column (default: none)")
    g.add_argument("--speed-col", default=None, help="forward-speed column, used to find where the free decay ends "
                   "(default: named like speed/u, else d/dt of a carriage position 'x'; 'none' for none)")
    g.add_argument("--units", choices=["deg", "rad"], default=None, help="angle units of the files (default: from the header)")
    g.add_argument("--time-units", choices=["s", "ms", "us", "min"], default=None,
                   help="time units of the files (default: from the header, else s)")
    g.add_argument("--delimiter", default=None, help="column delimiter (default: detected; whitespace if none)")
    g.add_argument("--max-jitter", type=float, default=0.05, help="accepted relative timing jitter (default 0.05)")
    a = p.add_argument_group("analysis")
    a.add_argument("--release", default=None, help="release time [s], per file (default: detected)")
    a.add_argument("--skip", default="auto", help="half cycles to skip after the release ('auto': 1 after a pushed release)")
    a.add_argument("--t-end", default=None, help="end of the analysed part [s], per file (default: where the free decay ends)")
    a.add_argument("--phi-min", default=None, metavar="DEG", help="amplitude window: end at the first extremum below DEG, per file")
    a.add_argument("--phi-max", default=None, metavar="DEG", help="amplitude window: start at the first extremum at most DEG, per file")
    a.add_argument("--no-end-detection", action="store_true",
                   help="analyse to the noise floor even if the speed, mean line, period or damping changes before")
    a.add_argument("--no-plausibility-check", action="store_true",
                   help="analyse records whose period or amplitude suggests wrong units (they are still flagged)")
    a.add_argument("--extinction-order", type=int, choices=[1, 2, 3], default=2, help="Δφ = aφm + bφm² (+ cφm³)")
    a.add_argument("--peaks", action="store_true", help="print the table of extremes")
    m = p.add_argument_group("model and fit")
    m.add_argument("--model", choices=sorted(_MODELS), default="roll", help="roll: 1-DOF intact ship (default); flooded: FloodedShip")
    m.add_argument("--set", dest="assignments", action="append", default=[], metavar="NAME=VALUE",
                   help="model parameter for every record (repeatable; angles accept NAME_deg)")
    m.add_argument("--record-set", action="append", default=[], metavar="K:NAME=VALUE",
                   help="model parameter for record K only (1-based file position), e.g. 1:rho=0 for an intact record")
    m.add_argument("--params", type=Path, default=None, metavar="FILE.toml",
                   help="TOML file with a [params] table (model parameters) and a [ship] table (dimensional damping)")
    m.add_argument("--fit", default=None, help="shared parameters to fit, comma-separated (default: omega0,nu_phi,nu_q for "
                   "roll, nu_phi,nu_theta for flooded)")
    m.add_argument("--fit-per-record", default=None, help="parameters with one value per record (default: phi_eq for roll)")
    m.add_argument("--linear-only", action="store_true", help="roll model: linear damping only (nu_q = nu_c = 0, not fitted)")
    m.add_argument("--cubic-damping", action="store_true", help="roll model: also fit nu_c")
    m.add_argument("--restoring", choices=["auto", "linear", "cubic", "quintic"], default="auto",
                   help="roll model: fit k3 (cubic) or k3 and k5 (quintic); 'auto': k3 when the period changes with "
                   "amplitude beyond 3 standard errors")
    m.add_argument("--fit-drift", choices=["auto", "yes", "no"], default="auto",
                   help="fit a linear drift of each roll sensor ('auto': where the mean line drifts significantly)")
    m.add_argument("--method", choices=["fixed", "adaptive"], default="fixed", help="integrator (default: fixed steps tied to the sampling)")
    m.add_argument("--n-sub", type=int, default=None, help="fixed-step integrator: sub-steps per sample (default: chosen, refined if needed)")
    m.add_argument("--optimizer", choices=["floodjax", "optimistix"], default="floodjax", help="Levenberg–Marquardt implementation")
    m.add_argument("--multistart", type=int, default=6, help="further starts when the first fit is poor (default 6; 0: none)")
    m.add_argument("--bootstrap", type=int, default=2000, help="block-bootstrap replicates over roll cycles (default 2000; 0: none)")
    s = p.add_argument_group("ship (dimensional damping)")
    s.add_argument("--ship-set", action="append", default=[], metavar="KEY=VALUE",
                   help="ship data (repeatable; as the [ship] table: volume or mass, gm, beam, kxx or a44, scale, rho, "
                   "rho_full_scale, g, dimensions=model|full)")
    s.add_argument("--amplitudes", default=None, metavar="DEG[,DEG...]", help="amplitudes for B_e and ζ_e [deg] (default 5)")
    s.add_argument("--uncertainty", choices=["bootstrap", "ar1", "independent"], default="bootstrap",
                   help="standard errors propagated to B_e and the figures (default: bootstrap over cycles)")
    o = p.add_argument_group("output (figures only where asked)")
    o.add_argument("--plot-dir", type=optional_path, default=None, metavar="DIR",
                   help="write every figure into DIR: " + ", ".join(_FIGURES.values()))
    for key, fname in _FIGURES.items():
        o.add_argument(f"--plot-{key}", type=optional_path, default=None, metavar="FILE", help=f"write the {key} figure to FILE")
    o.add_argument("--quiet", action="store_true", help="no progress messages")
    add_json_argument(p)
    p.set_defaults(func=run)


def _split(text):
    return tuple(x.strip() for x in text.split(",") if x.strip()) if text else None


def _column(spec):
    if spec is None:
        return None
    return int(spec) if spec.strip().lstrip("-").isdigit() else spec


def _per_file(text, n, name):
    """One float per file from '--opt 3.5' or '--opt 3.5,-,4' ('-' = default)."""
    if text is None:
        return [None] * n
    parts = [x.strip() for x in str(text).split(",")]
    if len(parts) == 1:
        parts = parts * n
    if len(parts) != n:
        raise CLIError(f"--{name}: give one value or one per file ({n}), got {len(parts)}")
    out = []
    for x in parts:
        if x in ("-", "", "auto"):
            out.append(None)
            continue
        try:
            v = float(x)
        except ValueError:
            raise CLIError(f"--{name}: {x!r} is not a number") from None
        if not math.isfinite(v):
            raise CLIError(f"--{name}: {x!r} is not finite")
        out.append(v)
    return out


def _ship(cfg, items):
    from ...fitting import ShipData

    table = dict(cfg.get("ship", {}) or {})
    if not isinstance(table, dict):
        raise CLIError("--params: [ship] must be a table of KEY = VALUE")
    for item in items:
        k, sep, v = item.partition("=")
        if not sep:
            raise CLIError(f"--ship-set {item!r}: expected KEY=VALUE")
        k, v = k.strip(), v.strip()
        if k == "dimensions":
            table[k] = v
            continue
        try:
            table[k] = float(v)
        except ValueError:
            raise CLIError(f"--ship-set {k}: {v!r} is not a number") from None
    if not table:
        return None, None
    amps = table.pop("amplitudes_deg", None)
    try:
        return ShipData.from_table(table), amps
    except (TypeError, ValueError) as e:
        raise CLIError(f"ship data: {e}") from None


def _figures(args, fit, classic, comparisons, uncertainty):
    """Write the figures that were asked for; returns {kind: path}."""
    wanted = {}
    if args.plot_dir is not None:
        args.plot_dir.mkdir(parents=True, exist_ok=True)
        wanted = {k: args.plot_dir / f for k, f in _FIGURES.items()}
    for k in _FIGURES:
        path = getattr(args, f"plot_{k}")
        if path is not None:
            wanted[k] = path
    if not wanted:
        return {}
    from ...plotting import decay as dp

    out = {}
    for kind, path in wanted.items():
        if kind == "fit":
            dp.plot_decay_fit(fit, path=path)
        elif kind == "residual":
            dp.plot_decay_residual(fit, path=path)
        elif kind == "extinction":
            dp.plot_extinction_curves(classic, fit=fit, path=path)
        elif kind == "damping":
            dp.plot_damping_vs_amplitude(fit, path=path, uncertainty=uncertainty)
        else:
            dp.plot_decay_analyses(classic, fit.records, path=path)
        out[kind] = str(path)
    dp.close_all()
    return out


def run(args) -> int:
    from ...fitting import (
        DecayFitOptions,
        analyse_decay,
        compare_decay_analyses,
        dimensional_damping,
        fit_decay,
        read_decay_record,
    )
    from ...models import FloodedShip
    from ...models.roll import RollModel
    from ...solvers import LevenbergMarquardtOptions
    from ...status import Status

    quiet = args.quiet or args.json
    if args.skip != "auto":
        try:
            skip = int(args.skip)
        except ValueError:
            raise CLIError(f"--skip must be 'auto' or an integer >= 0, got {args.skip!r}") from None
        if skip < 0:
            raise CLIError(f"--skip must be >= 0, got {skip}")
    else:
        skip = "auto"
    if args.n_sub is not None and args.n_sub < 1:
        raise CLIError(f"--n-sub must be >= 1, got {args.n_sub}")
    if args.multistart < 0 or args.bootstrap < 0:
        raise CLIError("--multistart and --bootstrap must be >= 0")
    if args.linear_only and args.cubic_damping:
        raise CLIError("--linear-only and --cubic-damping contradict each other")
    n = len(args.files)
    releases = _per_file(args.release, n, "release")
    t_ends = _per_file(args.t_end, n, "t-end")
    phi_min = _per_file(args.phi_min, n, "phi-min")
    phi_max = _per_file(args.phi_max, n, "phi-max")
    amplitudes = None
    if args.amplitudes:
        amplitudes = [v for v in _per_file(args.amplitudes, len(args.amplitudes.split(",")), "amplitudes") if v is not None]
        if not all(math.isfinite(a) and a >= 0 for a in amplitudes):
            raise CLIError(f"--amplitudes must be finite amplitudes >= 0 [deg], got {args.amplitudes!r}")
    if not (0 < args.max_jitter < 1):
        raise CLIError(f"--max-jitter must be a fraction in (0, 1), got {args.max_jitter!r}")

    model = RollModel() if args.model == "roll" else FloodedShip()
    pcls = model.params_class
    cfg = load_toml(args.params)
    table = cfg.get("params", {})
    if not isinstance(table, dict):
        raise CLIError("--params: [params] must be a table of NAME = VALUE")
    ship, ship_amps = _ship(cfg, args.ship_set)
    if amplitudes is None:
        amplitudes = list(ship_amps) if ship_amps else [5.0]
    common = parse_assignments(pcls, [f"{k}={v}" for k, v in table.items()], source="--params [params]")
    common.update(parse_assignments(pcls, args.assignments))
    if args.linear_only:
        if args.model != "roll":
            raise CLIError("--linear-only applies to the roll model (--model roll)")
        bad = [k for k in ("nu_q", "nu_c") if common.get(k, 0.0) != 0.0]
        if bad:
            raise CLIError(f"--linear-only: {', '.join(bad)} set to a non-zero value; a linear fit has no such term")
        common.update(nu_q=0.0, nu_c=0.0)
    per_file = [dict(common) for _ in args.files]
    for item in args.record_set:
        k, sep, rest = item.partition(":")
        if not sep or not k.strip().isdigit():
            raise CLIError(f"--record-set {item!r}: expected K:NAME=VALUE with K the 1-based file position")
        k = int(k)
        if not 1 <= k <= n:
            raise CLIError(f"--record-set {item!r}: record {k} does not exist ({n} file(s) given)")
        per_file[k - 1].update(parse_assignments(pcls, [rest], source="--record-set"))
    params = []
    for vals in per_file:
        p = model.default_params().replace(**vals) if vals else model.default_params()
        try:
            model.validate(p)
        except ValueError as e:
            raise CLIError(str(e)) from None
        params.append(p)
    # the roll model's defaults are illustrative, not data: damping terms that are
    # neither fitted nor set are zero (fit_decay does the same with params=None)
    if args.model == "roll":
        for i, vals in enumerate(per_file):
            zero = {k: 0.0 for k in ("nu_q", "nu_c") if k not in vals}
            if zero:
                params[i] = params[i].replace(**zero)

    speed = False if (args.speed_col or "").strip().lower() == "none" else _column(args.speed_col)
    records, classic = [], []
    for i, path in enumerate(args.files):
        try:
            rec = read_decay_record(
                path, time=_column(args.time_col), roll=_column(args.roll_col), theta=_column(args.theta_col), speed=speed,
                units=args.units, time_units=args.time_units, delimiter=args.delimiter, max_jitter=args.max_jitter,
            )
        except FileNotFoundError as e:
            raise CLIError(str(e)) from None
        progress(f"{rec.describe()}", quiet=quiet)
        for note in rec.notes:
            progress(f"  note: {note}", quiet=quiet)
        c = analyse_decay(
            rec, release=releases[i], skip_half_cycles=skip, t_end=t_ends[i], phi_min_deg=phi_min[i], phi_max_deg=phi_max[i],
            detect_end=not args.no_end_detection, extinction_order=args.extinction_order,
            check_plausibility=not args.no_plausibility_check,
        )
        records.append(rec)
        classic.append(c)

    fit_names = _split(args.fit)
    if fit_names is None and args.model == "roll":
        fit_names = ["omega0", "nu_phi"] + ([] if args.linear_only else ["nu_q"]) + (["nu_c"] if args.cubic_damping else [])
        cubic = args.restoring in ("cubic", "quintic") or (args.restoring == "auto" and any(c.period_depends_on_amplitude for c in classic))
        if cubic:
            fit_names.append("k3")
        if args.restoring == "quintic":
            fit_names.append("k5")
        if args.restoring == "auto" and not quiet:
            progress(
                "restoring: " + ("cubic (k3 fitted): the period changes with amplitude" if cubic else "linear: the period does not change with amplitude"),
                quiet=quiet,
            )
    elif args.linear_only and fit_names and set(fit_names) & {"nu_q", "nu_c"}:
        raise CLIError("--linear-only: --fit names nu_q or nu_c")
    options = DecayFitOptions(
        integrator=args.method,
        optimizer=args.optimizer,
        n_sub=args.n_sub,
        fit_drift=args.fit_drift,
        multistart=args.multistart,
        bootstrap=args.bootstrap,
        lm=LevenbergMarquardtOptions(),
    )
    progress(f"fitting {type(model).__name__} to {len(records)} record(s) ...", quiet=quiet)
    fit = fit_decay(records, model, params, fit=fit_names, fit_per_record=_split(args.fit_per_record), classic=classic, options=options)
    comparisons = []
    for r in range(len(records)):
        try:
            comparisons.append(compare_decay_analyses(fit, record=r))
        except ValueError:
            comparisons.append(None)
    uncertainty = args.uncertainty if fit.bootstrap is not None or args.uncertainty != "bootstrap" else "ar1"
    dims = []
    if ship is not None:
        for r in range(len(records)):
            entry = {"record": records[r].name}
            for src in ("fit", "classic"):
                try:
                    an = fit if src == "fit" else classic[r]
                    entry[src] = dimensional_damping(an, ship, amplitudes_deg=amplitudes, record=r, uncertainty=uncertainty)
                except ValueError as e:
                    entry[src] = None
                    entry[f"{src}_error"] = str(e)
            dims.append(entry)
    figs = _figures(args, fit, classic, comparisons, uncertainty)

    ok = int(fit.status) == Status.SUCCESS
    warnings = list(fit.warnings)
    if args.json:
        print_json(
            {
                "status": fit.to_dict()["status"],
                "ok": ok,
                "warnings": warnings,
                "records": [dict(c.to_dict(), source=str(rec.source), columns=rec.columns, time_units=rec.time_units)
                            for c, rec in zip(classic, records)],
                "fit": fit.to_dict(),
                "comparison": [None if c is None else c.to_dict() for c in comparisons],
                "dimensional": [
                    {k: (v.to_dict() if hasattr(v, "to_dict") else v) for k, v in d.items()} for d in dims
                ] if dims else None,
                "figures": figs,
            }
        )
    else:
        for c in classic:
            print(c.table(peaks=args.peaks))
            print()
        print(fit.table())
        for c in comparisons:
            if c is not None:
                print()
                print(c.table())
        for d in dims:
            for src in ("fit", "classic"):
                if d.get(src) is not None:
                    print()
                    print(d[src].table())
                elif d.get(f"{src}_error"):
                    print()
                    print(f"Dimensional damping ({src}): {d['record']}: not available: {d[f'{src}_error']}")
        if figs:
            print()
            print("figures: " + ", ".join(f"{k} {v}" for k, v in figs.items()))
        print()
        print(f"fit-decay: {fit.status_line()}")
    return 0 if ok else 1
