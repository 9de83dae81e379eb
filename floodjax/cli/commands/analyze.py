"""``floodjax analyze``: nonlinear time-series analysis of a roll record (paper §2).

``floodjax analyze FILE --dim 4 --lag 7 --neighbours 35 [--json] [--plot-dir DIR]``
reads the record (CSV / whitespace text / .npy, with a time column or ``--dt``), gives lag
and dimension advice, the correlation dimension (Judd's estimator and Takens–Theiler, with
segment standard errors), the Lyapunov spectrum from data (Sano–Sawada) with the
Kaplan–Yorke dimension and a divergence cross-check, and writes Figs 1–4.
``floodjax analyze --synthetic-record OUT.csv`` writes the synthetic stand-in for the
paper's tank record instead, so the pipeline can be tried without data.
"""

from __future__ import annotations

import sys
from pathlib import Path

from ..common import CLIError, add_json_argument, progress
from ...io import save_figure


def print_json(obj) -> None:
    """JSON on stdout through floodjax.io's one sanitiser (NaN -> null, enums -> names)."""
    from ...io import dumps

    sys.stdout.write(dumps(obj, indent=2) + "\n")

PAPER = {"dimension": (2.24, 2.27), "exponents_per_sample": [0.0118, 0.000378, -0.0580, -0.205], "lyapunov_dimension": 2.20}


def register(sub):
    p = sub.add_parser(
        "analyze",
        help="time-series analysis of a record: embedding advice, Judd's dimension, Lyapunov spectrum from data",
        description="Nonlinear time-series analysis of a scalar record (paper section 2): lag advice (ACF, mutual "
        "information), dimension advice (false nearest neighbours, Cao), correlation sums for n = 1..dims-max with "
        "Judd's and the Takens-Theiler estimators, the Sano-Sawada Lyapunov spectrum with the full local Jacobian, "
        "the Kaplan-Yorke dimension and the Rosenstein divergence exponent.",
    )
    p.add_argument("file", nargs="?", type=Path, help="the record (CSV, whitespace text or .npy)")
    g = p.add_argument_group("input")
    g.add_argument("--column", default=None, help="value column: header name or 0-based index (default: phi/roll/x, else the last)")
    g.add_argument("--time-col", default=None, help="time column (default: one named time/t, if any)")
    g.add_argument("--dt", type=float, default=None, help="sampling interval [s] when the file has no time column")
    g.add_argument("--max-samples", type=int, default=None, help="use only the first N samples")
    a = p.add_argument_group("analysis")
    a.add_argument("--dim", type=int, default=4, help="embedding dimension n for the spectrum (default 4, the paper's)")
    a.add_argument("--lag", default="7", help="lag τ in samples, or 'auto' (first mutual-information minimum); default 7")
    a.add_argument("--neighbours", type=int, default=35, help="neighbours k of the local fits (default 35, the paper's)")
    a.add_argument("--evolution-step", type=int, default=1, help="evolution step m of the local maps [samples] (default 1)")
    a.add_argument("--theiler", type=int, default=None, help="Theiler window [samples] (default: the autocorrelation time)")
    a.add_argument("--dims-max", type=int, default=14, help="correlation sums for n = 1..DIMS_MAX (default 14)")
    a.add_argument("--judd-dims", default="3,4,5,7,10,14", help="dimensions shown for Judd's estimator (default the paper's)")
    a.add_argument("--judd-order", type=int, default=1,
                   help="order t of Judd's polynomial q (the topological dimension of the attractor's manifold factor; "
                        "default 1)")
    a.add_argument("--no-dimension", action="store_true", help="skip the correlation dimension (the slow part for long records)")
    s = p.add_argument_group("synthetic record")
    s.add_argument("--synthetic-record", type=Path, default=None, metavar="OUT.csv",
                   help="write the synthetic tank record (simulated flooded ship, labelled synthetic) to OUT.csv and stop")
    s.add_argument("--samples", type=int, default=4000, help="samples of the synthetic record (default 4000 at 0.05 s)")
    s.add_argument("--noise-deg", type=float, default=0.0, help="measurement noise σ [deg] of the synthetic record")
    s.add_argument("--quantum-deg", type=float, default=0.0, help="quantisation step [deg] of the synthetic record")
    p.add_argument("--plot-dir", type=Path, default=None, help="write Figs 1-4 (PNG) to this folder")
    p.add_argument("--quiet", action="store_true", help="no progress messages")
    add_json_argument(p)
    p.set_defaults(func=run)


class _Bar:
    def __init__(self, label, quiet):
        self.label, self.quiet, self.last = label, quiet, -1

    def __call__(self, frac):
        if self.quiet:
            return
        pct = int(100 * frac)
        if pct != self.last:
            self.last = pct
            n = pct // 5
            sys.stderr.write(f"\r{self.label} [{'#' * n}{'.' * (20 - n)}] {pct:3d}%")
            if pct >= 100:
                sys.stderr.write("\n")
            sys.stderr.flush()


def _column(spec):
    if spec is None:
        return None
    return int(spec) if spec.strip().lstrip("-").isdigit() else spec


def run(args) -> int:

    from ...timeseries import (
        cao_embedding, correlation_sum, data_lyapunov_spectrum, divergence_exponent, false_nearest_neighbours,
        judd_dimension, read_series, suggest_lag, synthetic_tank_record, takens_theiler, write_series_csv,
    )
    from ...timeseries.records import Series

    quiet = args.quiet or args.json
    if args.synthetic_record is not None:
        progress(f"simulating the synthetic tank record ({args.samples} samples) ...", quiet=quiet)
        rec = synthetic_tank_record(n_samples=args.samples, noise_deg=args.noise_deg, quantum_deg=args.quantum_deg)
        path = write_series_csv(rec, args.synthetic_record)
        if args.json:
            print_json({"written": str(path), "record": rec.to_dict()})
        else:
            print(f"wrote {path}: {rec.describe()}")
        return 0
    if args.file is None:
        raise CLIError("give a record FILE (or --synthetic-record OUT.csv to make one)")
    # every option checked before the record is read and anything is computed
    if not 0 <= args.judd_order <= 4:
        raise CLIError(f"--judd-order must be in 0..4, got {args.judd_order}")
    for name in ("dim", "neighbours", "evolution_step", "dims_max"):
        if getattr(args, name) < 1:
            raise CLIError(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    if args.theiler is not None and args.theiler < 0:
        raise CLIError(f"--theiler must be >= 0, got {args.theiler}")
    if args.max_samples is not None and args.max_samples < 16:
        raise CLIError(f"--max-samples must be >= 16, got {args.max_samples}")
    try:
        jd = [int(v) for v in args.judd_dims.split(",") if v.strip()]
    except ValueError:
        raise CLIError(f"--judd-dims must be comma-separated integers, got {args.judd_dims!r}") from None
    if not all(d >= 1 for d in jd):
        raise CLIError(f"--judd-dims must be integers >= 1, got {args.judd_dims!r}")
    jd = [d for d in jd if d <= args.dims_max] or None  # those above --dims-max are not computed
    try:
        rec = read_series(args.file, column=_column(args.column), time=_column(args.time_col), dt=args.dt)
    except FileNotFoundError as e:
        raise CLIError(str(e)) from None
    if args.max_samples is not None:
        rec = Series(values=rec.values[: args.max_samples], dt=rec.dt, t0=rec.t0, units=rec.units, name=rec.name,
                     source=rec.source, synthetic=rec.synthetic, provenance=rec.provenance)
    if "synthetic" in (Path(args.file).read_text(errors="replace")[:200].lower() if args.file.suffix != ".npy" else ""):
        rec = Series(values=rec.values, dt=rec.dt, t0=rec.t0, units=rec.units, name=rec.name, source=rec.source,
                     synthetic=True, provenance={"kind": "synthetic (file header says so)"})
    progress(rec.describe(), quiet=quiet)
    adv = suggest_lag(rec.values, dt=rec.dt)
    if args.lag == "auto":
        lag = adv.suggested
    else:
        try:
            lag = int(args.lag)
        except ValueError:
            raise CLIError(f"--lag must be an integer >= 1 or 'auto', got {args.lag!r}") from None
        if lag < 1:
            raise CLIError(f"--lag must be >= 1, got {lag}")
    w = adv.theiler_window if args.theiler is None else args.theiler
    result = {"record": rec.to_dict(), "lag": lag, "theiler": w, "lag_advice": adv.to_dict()}
    progress("dimension advice (false nearest neighbours, Cao) ...", quiet=quiet)
    dims_adv = list(range(1, min(10, args.dims_max) + 1))
    result["false_nearest_neighbours"] = false_nearest_neighbours(rec.values, dims_adv, lag, theiler=w).to_dict()
    result["cao"] = cao_embedding(rec.values, dims_adv, lag, theiler=w).to_dict()
    judd = cs = None
    if not args.no_dimension:
        cs = correlation_sum(rec, dims=range(1, args.dims_max + 1), lag=lag, theiler=w,
                             progress=_Bar(f"correlation sums n = 1..{args.dims_max}", quiet))
        judd = judd_dimension(cs, dims=jd, order=args.judd_order)
        tt = takens_theiler(cs)
        plateaus = judd.summary()
        result["judd"] = {"summary": {str(k): (v.dimension, v.low, v.high) for k, v in plateaus.items()},
                          "plateau": {str(k): v.to_dict() for k, v in plateaus.items()}, **judd.to_dict()}
        result["takens_theiler"] = {"radii": tt.radii.tolist(), "dimension": tt.dimension.tolist(),
                                    "se_segments": tt.se_segments.tolist(),
                                    "se_jackknife": (tt.se_jackknife.tolist() if tt.se_jackknife is not None else None)}
    progress(f"Lyapunov spectrum from data (n = {args.dim}, τ = {lag}, k = {args.neighbours}) ...", quiet=quiet)
    spec = data_lyapunov_spectrum(rec, dim=args.dim, lag=lag, neighbours=args.neighbours,
                                  evolution_step=args.evolution_step, theiler=w)
    div = divergence_exponent(rec, dim=args.dim, lag=lag, max_steps=min(400, rec.n // 10), theiler=w)
    result["spectrum"] = spec.to_dict()
    result["divergence"] = div.to_dict()
    result["paper"] = PAPER
    figs = {}
    if args.plot_dir is not None:
        figs = _figures(args.plot_dir, rec, lag, cs, judd, spec)
        result["figures"] = figs
    ok = spec.status.name == "SUCCESS"
    if args.json:
        print_json(result)
        return 0 if ok else 1
    print(rec.describe())
    print(f"lag advice: ACF zero {adv.acf_zero}, ACF 1/e {adv.acf_1e}, first AMI minimum {adv.ami_minimum} samples; "
          f"using τ = {lag}, Theiler window {w}")
    if adv.ami_note:
        print(f"  (AMI: {adv.ami_note})")
    print(f"false nearest neighbours suggest n = {result['false_nearest_neighbours']['suggested_dim']}, "
          f"Cao suggests n = {result['cao']['suggested_dim']}")
    if judd is not None:
        print(f"Judd's dimension, order t = {judd.order} (plateau: the longest and most precise range of r0, at least an octave, "
              "over which d(r0) is flat within ±2 standard errors; ± block-jackknife standard error; paper: 2.24-2.27):")
        for v in plateaus.values():
            print("  " + v.describe())
    ex = spec.exponents
    print(f"Lyapunov spectrum from data (n = {spec.dim}, τ = {lag}, k = {spec.neighbours}, m = {spec.evolution_step}):")
    for i, v in enumerate(ex):
        pv = PAPER["exponents_per_sample"][i] if i < 4 else float("nan")
        print(f"  λ{i + 1} = {v: .5f} per sample = {v / rec.dt: .4f} 1/s   (paper {pv: .5f} per sample)")
    print(f"  Kaplan–Yorke dimension {spec.kaplan_yorke:.3f} (paper 2.20); divergence exponent "
          f"{div.exponent_per_second:.4f} 1/s (Rosenstein, fit over {div.fit_range} samples)")
    if div.note:
        print(f"  (divergence: {div.note})")
    if not ok:
        print(f"  the spectrum failed ({spec.status.name}): {spec.n_ill_conditioned} of {spec.n_reference} local fits "
              "are singular or ill-conditioned (neighbours that do not span the embedding: repeated or quantised "
              "samples, a flat or decaying stretch of record, or noise-free periodic motion); try a larger --lag, a "
              "smaller --dim, more --neighbours, or cut the record to its stationary part", file=sys.stderr)
    if figs:
        print("figures: " + ", ".join(figs.values()))
    return 0 if ok else 1


def _figures(folder, rec, lag, cs, judd, spec):
    from ...plotting.style import use_agg_if_headless
    from ...plotting.timeseries_analysis import (
        plot_data_spectrum, plot_delay_coordinates, plot_judd_dimension, plot_record,
    )

    use_agg_if_headless()
    import matplotlib.pyplot as plt

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = {}
    ax = plot_record(rec, t_max=min(rec.n * rec.dt, 200.0))
    out["fig01"] = _save(ax.figure, folder / "fig01_record.png")
    ax = plot_delay_coordinates(rec, lag)
    out["fig02"] = _save(ax.figure, folder / "fig02_embedding.png")
    if judd is not None:
        ax = plot_judd_dimension(judd, paper_range=(2.24, 2.27))
        out["fig03"] = _save(ax.figure, folder / "fig03_judd_dimension.png")
    ax = plot_data_spectrum(spec, paper=PAPER["exponents_per_sample"])
    out["fig04"] = _save(ax.figure, folder / "fig04_data_spectrum.png")
    plt.close("all")
    return out


def _save(fig, path):
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    return str(path)
