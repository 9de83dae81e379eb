"""``floodjax rbf``: fit a Gaussian RBF network to a scalar record in delay coordinates, run it
freely, measure its prediction error and its Lyapunov spectrum (paper §2, Figs 5–7)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..common import (CLIError, add_json_argument, add_model_arguments, parse_assignments, print_json, progress,
                      resolve_model_and_params)
from ...io import save_figure


def register(sub):
    p = sub.add_parser(
        "rbf",
        help="RBF network model of a record: fit, free run, prediction error, Lyapunov spectrum",
        description="Fit a Gaussian radial-basis-function network to a scalar record (CSV, whitespace text "
        "or .npy) in delay coordinates by the smoothing radial-basis interpolation (closed form, width by "
        "validation) and optax refinement; run it freely from the last training state; compute the "
        "prediction error (RRMSE) against the horizon beside a local-linear predictor; and the Lyapunov "
        "spectrum of the fitted map with its Kaplan–Yorke dimension. The paper's values (Murashige, "
        "Yamada & Aihara 2000, Figs 4–7) are printed beside floodjax's.",
    )
    p.add_argument("file", type=Path, help="the record (CSV / whitespace text / .npy)")
    g = p.add_argument_group("input")
    g.add_argument("--column", default=None, help="value column: header name or 0-based index (default: phi/roll/x, "
                   "else the last column)")
    g.add_argument("--time-col", default=None, help="time column (default: a column named 'time'/'t')")
    g.add_argument("--dt", type=float, default=None, help="sampling interval [s] (required without a time column)")
    g.add_argument("--delimiter", default=None, help="column delimiter (default: detected)")
    m = p.add_argument_group("model (defaults: the paper's)")
    m.add_argument("--dim", type=int, default=4, help="embedding dimension n (default 4)")
    m.add_argument("--lag", type=int, default=7, help="lag τ in samples (default 7)")
    m.add_argument("--horizon", type=int, default=1,
                   help="samples per map iteration: 1 (default; the state is the delay history) or the lag "
                   "(the state is the delay vector); must divide the lag")
    m.add_argument("--centres", type=int, default=200, help="number of Gaussian bases (default 200)")
    m.add_argument("--train", type=int, default=1000, help="training delay vectors (default 1000)")
    m.add_argument("--validation", type=int, default=None, help="held-out delay vectors (default train/4)")
    m.add_argument("--stride", type=int, default=1, help="rows between training vectors (default 1: consecutive)")
    m.add_argument("--start", type=int, default=0, help="first sample of the training window (default 0)")
    m.add_argument("--smoothing", type=float, nargs="+", default=None,
                   help="trade-off parameter λ: one value, or a grid tried with the widths (default 1e-6 ... 1e-2; "
                   "the paper: 0.01)")
    m.add_argument("--paper", action="store_true",
                   help="the paper's method exactly: λ = 0.01, closed form only, B by validation, no free-run "
                   "selection (other model options still apply)")
    m.add_argument("--selection", action="store_true",
                   help="choose the network by its free run: among the near-best by one-step validation, the one "
                   "whose free run matches the data's attractor (default: by validation alone; docs/rbf.md)")
    m.add_argument("--selection-steps", type=int, default=11000,
                   help="free-run iterations per candidate of --selection (default 11000)")
    m.add_argument("--centre-rule", choices=["kmeans", "subsample"], default="kmeans",
                   help="centre selection (default kmeans)")
    m.add_argument("--width", type=float, default=None, help="fixed width B (standardised units) instead of "
                   "the heuristic and validation")
    m.add_argument("--seed", type=int, default=0, help="seed of the centre selection (default 0)")
    r = p.add_argument_group("optax refinement")
    r.add_argument("--no-refine", action="store_true", help="closed form only")
    r.add_argument("--refine-steps", type=int, default=300, help="most Adam steps (default 300)")
    r.add_argument("--learning-rate", type=float, default=1e-2, help="Adam step size (default 1e-2)")
    r.add_argument("--patience", type=int, default=100, help="early-stopping patience in steps (default 100)")
    r.add_argument("--joint", action="store_true", help="plain Adam on all parameters instead of variable projection")
    r.add_argument("--per-centre-widths", action="store_true", help="one width per centre")
    a = p.add_argument_group("analysis")
    a.add_argument("--free-run", type=int, default=3000, help="free-run iterations (default 3000)")
    a.add_argument("--rrmse-steps", type=int, default=300, help="longest prediction horizon [iterations] (default 300)")
    a.add_argument("--rrmse-starts", type=int, default=200, help="starting points of the RRMSE (default 200)")
    a.add_argument("--level", type=float, default=0.5, help="RRMSE level whose crossing is reported (default 0.5)")
    a.add_argument("--neighbours", type=int, default=None, help="neighbours of the local-linear baseline "
                   "(default 2(n+1))")
    a.add_argument("--transient", type=int, default=1000, help="spectrum: iterations discarded (default 1000)")
    a.add_argument("--average", type=int, default=10000, help="spectrum: iterations averaged (default 10000)")
    a.add_argument("--orbit", choices=["free_run", "data"], default="free_run",
                   help="spectrum along the network's free run (default) or along the record")
    a.add_argument("--no-data-spectrum", action="store_true",
                   help="skip the record's own spectrum (Sano–Sawada, same n and τ, k = --data-neighbours)")
    a.add_argument("--data-neighbours", type=int, default=35, help="neighbours of the data spectrum (default 35)")
    f = p.add_argument_group("tangent-flow reference (for a record simulated from a floodjax model)")
    f.add_argument("--flow-reference", action="store_true",
                   help="also compute the tangent-flow spectrum of --model with --set/--params and compare the "
                   "embedded reference {λ1, 0, λ2, ...} (forced flows) with the network's and the data's")
    f.add_argument("--flow-average", type=int, default=1000, help="forcing periods averaged (default 1000)")
    f.add_argument("--flow-preset", choices=["calibrated", "provisional"], default=None,
                   help="flooded_ship only: start from this coefficient preset before --set (the synthetic tank "
                   "record of floodjax.timeseries uses 'provisional' with Omega=3.5, A0=1, A1=0.7)")
    add_model_arguments(f)
    o = p.add_argument_group("output")
    o.add_argument("--plot-dir", type=Path, default=None, help="write rbf_free_run.png, rbf_rrmse.png and "
                   "rbf_spectrum.png here")
    o.add_argument("--save", type=Path, default=None, help="save the network (equinox leaves) to this file, with "
                   "its settings in FILE.json")
    o.add_argument("--quiet", action="store_true", help="no progress messages")
    add_json_argument(p)
    p.set_defaults(func=run)


def _column(spec):
    if spec is None:
        return None
    return int(spec) if spec.strip().lstrip("-").isdigit() else spec


def _flow_model(args):
    """(model, params) of the tangent-flow reference: --model/--set/--params, or, with
    --flow-preset, the flooded ship's preset with the --set values on top."""
    model, params = resolve_model_and_params(args)[:2]
    if args.flow_preset is None:
        return model, params
    from ...models import FloodedShip
    from ...models.flooded_ship import default_params

    if not isinstance(model, FloodedShip):
        raise CLIError(f"--flow-preset applies to the flooded_ship model, not {type(model).__name__}")
    if args.params is not None:
        raise CLIError("--flow-preset and --params cannot be combined (put the preset's values in the file)")
    values = parse_assignments(model.params_class, args.assignments)
    params = default_params(preset=args.flow_preset).replace(**values) if values else \
        default_params(preset=args.flow_preset)
    try:
        model.validate(params)
    except ValueError as e:
        raise CLIError(str(e)) from None
    return model, params


def _references(comparison) -> dict:
    """The data and flow spectra per sample as the references of the spectrum plot."""
    ps = comparison.per_sample()
    refs = [("data (Sano–Sawada)", ps["data"])]
    if ps["flow"] is not None:
        refs.append(("tangent flow {λ1, 0, λ2, ...}", ps["flow"]))
    return {"references": refs}


def _fmt(v):
    return "   n/a   " if v is None else f"{v: .5f}"


def run(args) -> int:
    from ...rbf import (
        CentreRule,
        FitOptions,
        FreeRunSelection,
        LocalLinearPredictor,
        RefineMethod,
        RefineOptions,
        SpectrumOrbit,
        fit_rbf,
        free_run,
        compare_spectra,
        model_spectrum,
        rrmse_curve,
        save_network,
    )
    # the analysis options are checked before anything is read or fitted
    if args.dt is not None and not (0 < args.dt < float("inf")):
        raise CLIError(f"--dt must be a finite sampling interval > 0 [s], got {args.dt!r}")
    if not (0 < args.level < float("inf")):
        raise CLIError(f"--level must be a finite RRMSE level > 0, got {args.level!r}")
    for name, low in (("free_run", 1), ("rrmse_steps", 1), ("rrmse_starts", 1), ("transient", 0), ("average", 1),
                      ("neighbours", 1), ("refine_steps", 1), ("patience", 1), ("dim", 1), ("lag", 1), ("horizon", 1),
                      ("centres", 1), ("train", 1), ("validation", 1), ("stride", 1), ("start", 0)):
        v = getattr(args, name)
        if v is not None and v < low:
            raise CLIError(f"--{name.replace('_', '-')} must be an integer >= {low}, got {v}")
    from ...timeseries import read_series
    from ...rbf import paper
    from ...status import Status

    quiet = args.quiet or args.json
    try:
        series = read_series(args.file, column=_column(args.column), time=_column(args.time_col), dt=args.dt,
                             delimiter=args.delimiter)
    except FileNotFoundError as e:
        raise CLIError(str(e)) from None
    x, dt = series.values, series.dt
    progress(f"{args.file}: {x.size} samples, Δt = {dt:g} s", quiet=quiet)
    flow_mp = _flow_model(args) if args.flow_reference else None
    for name in ("free_run", "rrmse_steps", "rrmse_starts", "average"):
        if getattr(args, name) < (2 if name == "rrmse_starts" else 1):
            raise CLIError(f"--{name.replace('_', '-')} must be >= {2 if name == 'rrmse_starts' else 1}")
    refine = None if args.no_refine else RefineOptions(
        learning_rate=args.learning_rate, max_steps=args.refine_steps, patience=args.patience,
        per_centre_widths=args.per_centre_widths,
        method=RefineMethod.JOINT if args.joint else RefineMethod.VARIABLE_PROJECTION)
    common = dict(n_centres=args.centres, n_train=args.train, n_validation=args.validation, horizon=args.horizon,
                  centre_rule=CentreRule(args.centre_rule), width=args.width, start=args.start, stride=args.stride,
                  seed=args.seed)
    if args.smoothing is not None:
        common["smoothing"] = tuple(args.smoothing)
    if args.paper:
        opts = FitOptions.paper(**common)
    else:
        if args.selection_steps < 2:
            raise CLIError("--selection-steps must be >= 2")
        sel = None if not args.selection else FreeRunSelection(n_steps=args.selection_steps,
                                                              n_transient=min(1000, args.selection_steps // 4))
        opts = FitOptions(refine=refine, selection=sel, **common)
    progress(f"fitting {args.centres} Gaussian bases to {args.train} delay vectors (n = {args.dim}, τ = {args.lag}) ...",
             quiet=quiet)
    fit = fit_rbf(series, args.dim, args.lag, options=opts)
    if not fit.ok:
        raise CLIError("the fit failed (non-finite linear algebra); try a larger --smoothing or fewer --centres")
    net = fit.network
    progress(f"free run of {args.free_run} iterations ...", quiet=quiet)
    run_ = free_run(net, fit.last_state, args.free_run)
    progress("prediction error ...", quiet=quiet)
    first = fit.first_unseen
    if x.size - first - net.map.span - args.rrmse_steps * net.horizon < args.rrmse_starts // 4 + 1:
        first = fit.validation_rows[0]  # the record ends soon after the fit: use the validation block too
        progress("  (little unseen data after the fit: starts include the validation block)", quiet=quiet)
    curve = rrmse_curve(net, x, max_steps=args.rrmse_steps, n_starts=args.rrmse_starts, first=first, level=args.level)
    ll = LocalLinearPredictor.from_series(x, args.dim, args.lag, horizon=net.horizon, rows=fit.train_rows,
                                          stride=args.stride, k=args.neighbours)
    base = rrmse_curve(ll, x, max_steps=args.rrmse_steps, n_starts=args.rrmse_starts, first=first, level=args.level,
                       sampling_interval=dt)
    progress("Lyapunov spectrum of the fitted map ...", quiet=quiet)
    orbit = SpectrumOrbit(args.orbit)
    spec = model_spectrum(net, fit.last_state, orbit=orbit, series=x if orbit is SpectrumOrbit.DATA else None,
                          n_transient=args.transient, n_average=args.average)
    result = {
        "file": str(args.file),
        "samples": int(x.size),
        "sampling_interval": dt,
        "units": series.units,
        "fit": fit.to_dict(),
        "free_run": run_.summary(),
        "data_range": [float(np.min(x)), float(np.max(x))],
        "rrmse": curve.summary(),
        "rrmse_local_linear": base.summary(),
        "spectrum": spec.summary(),
        "spectra": None,
        "paper": {
            "model_spectrum_per_sample": list(paper.MODEL_SPECTRUM),
            "model_dimension": paper.MODEL_DIMENSION,
            "data_spectrum_per_sample": list(paper.DATA_SPECTRUM),
            "data_dimension": paper.DATA_DIMENSION,
            "useful_prediction_steps": paper.USEFUL_PREDICTION_STEPS,
        },
    }
    comparison = None
    if not args.no_data_spectrum or flow_mp is not None:
        progress("spectrum of the data (Sano–Sawada)" + (" and of the tangent flow" if flow_mp else "") + " ...",
                 quiet=quiet)
        fm, fp = flow_mp if flow_mp is not None else (None, None)
        comparison = compare_spectra(fit, series, model=spec, neighbours=args.data_neighbours, flow=flow_mp is not None,
                                     flow_model=fm, flow_params=fp, flow_average=args.flow_average)
        result["spectra"] = comparison.summary()
    figs = {}
    if args.plot_dir is not None:
        from ...plotting.rbf import plot_free_run, plot_rbf_spectrum, plot_rrmse

        args.plot_dir.mkdir(parents=True, exist_ok=True)
        ax = plot_free_run(run_, data=x[: fit.last_sample + 1], title=f"free run of the RBF network ({args.free_run} "
                           "iterations) over the reconstructed attractor")
        figs["free_run"] = str(args.plot_dir / "rbf_free_run.png")
        save_figure(ax.figure, figs["free_run"], dpi=130)
        ax = plot_rrmse([curve, base], x_units="seconds" if dt else "steps", title="prediction error (RRMSE)")
        figs["rrmse"] = str(args.plot_dir / "rbf_rrmse.png")
        ax.figure.tight_layout()
        save_figure(ax.figure, figs["rrmse"], dpi=130)
        ax = plot_rbf_spectrum(spec, title="Lyapunov spectrum of the fitted map",
                               **({} if comparison is None else dict(units="per_sample", **_references(comparison))))
        figs["spectrum"] = str(args.plot_dir / "rbf_spectrum.png")
        ax.figure.tight_layout()
        save_figure(ax.figure, figs["spectrum"], dpi=130)
        result["figures"] = figs
    if args.save is not None:
        save_network(args.save, net, info={"fit": result["fit"], "file": str(args.file)})
        result["saved"] = str(args.save)
    ok = fit.ok and run_.ok and spec.ok
    if args.json:
        print_json(result)
        return 0 if ok else 1
    cf, rf = fit.closed_form, fit.refined
    print(f"RBF network: {net.n_centres} bases, n = {net.dim}, τ = {net.lag}, horizon {net.horizon} sample(s), "
          f"λ = {fit.used.smoothing:g}")
    print(f"  closed form: one-step RRMSE train {cf.train_rrmse:.4g}, validation {cf.validation_rrmse:.4g}, "
          f"B = {cf.width:.4g} (heuristic × {cf.width / fit.width_heuristic:.3g})")
    if rf is not None:
        print(f"  refined:     one-step RRMSE train {rf.train_rrmse:.4g}, validation {rf.validation_rrmse:.4g} "
              f"({fit.refine_steps} Adam steps{', stopped early' if fit.refine_stopped_early else ''})")
    print(f"  used: {fit.used.stage.value}" + ("" if fit.selection is None else
          f" (free-run selection: attractor mismatch {fit.selection.chosen_mismatch:.3g} among "
          f"{fit.selection.n_candidates} candidates)"))
    fr = run_.summary()
    print(f"free run: {fr['status']}, {fr['valid_iterations']} iterations, range {fr['min']:.4g} … {fr['max']:.4g} "
          f"(data {np.min(x):.4g} … {np.max(x):.4g})")
    cs, bs = curve.summary(), base.summary()

    def _cross(s):
        if s["crossing_step"] is None:
            return f"not within {args.rrmse_steps} iterations"
        txt = f"{s['crossing_samples']:.1f} samples"
        return txt + (f" = {s['crossing_seconds']:.3g} s" if s["crossing_seconds"] is not None else "")

    print(f"RRMSE reaches {args.level:g}: network after {_cross(cs)}; local linear after {_cross(bs)} "
          f"(paper: useful for about {paper.USEFUL_PREDICTION_STEPS} steps)")
    ps = spec.per_sample
    data_ps = None if comparison is None else comparison.per_sample()["data"]
    flow_ps = None if comparison is None else comparison.per_sample()["flow"]
    print(f"Lyapunov spectra per sample (Δt = {dt:g} s): network ({spec.orbit.value}, "
          f"{spec.spectrum.summary()['status']}), data (Sano–Sawada), tangent flow; paper model (Fig. 7), data (Fig. 4)")
    print("         network     data        flow       paper model  paper data")
    for i in range(ps.size):
        pm = paper.MODEL_SPECTRUM[i] if i < 4 else None
        pd = paper.DATA_SPECTRUM[i] if i < 4 else None
        dd = None if data_ps is None else float(data_ps[i])
        ff = None if flow_ps is None else float(flow_ps[i])
        print(f"  λ{i + 1}  {_fmt(float(ps[i]))}  {_fmt(dd)}  {_fmt(ff)}  {_fmt(pm)}    {_fmt(pd)}")
    dims = None if comparison is None else comparison.dimensions()
    print(f"  Kaplan–Yorke dimension: network {spec.kaplan_yorke_dimension:.3f}"
          + ("" if dims is None else f", data {dims['data']:.3f}")
          + ("" if dims is None or dims["flow"] is None else f", flow {dims['flow']:.3f}")
          + f" (paper: model {paper.MODEL_DIMENSION}, data {paper.DATA_DIMENSION})")
    if figs:
        print("figures: " + ", ".join(figs.values()))
    if args.save is not None:
        print(f"network saved to {args.save} (settings in {args.save}.json)")
    if int(np.asarray(spec.status)) != Status.SUCCESS:
        print("warning: the free run escaped; the spectrum is not available")
    return 0 if ok else 1
