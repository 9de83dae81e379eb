"""Figs 1–7: §2's analyses of the tank record, run on floodjax's SYNTHETIC stand-in.

The paper's tank record (the box-shaped model in the towing tank, roll every 0.05 s) is
not published. Every job here analyses :func:`floodjax.timeseries.synthetic_tank_record`
(Figs 1–4) or :func:`floodjax.rbf.ship_record` (Figs 5–7): the flooded ship with its
provisional coefficients at the chaotic point Ω = 3.5 rad/s, A0 = 1.0, A1 = 0.7 s⁻²,
whatever preset the run uses. The paper's numbers are of the tank data; floodjax's are of
the synthetic record: they are shown side by side with the verdict "synthetic data: not
comparable" (a check of the method on a known system, not of the paper).

Methods: delay embedding (Takens 1981), Judd's dimension estimator (Judd 1992), the
Sano–Sawada data spectrum (Sano & Sawada 1985), the Gaussian RBF network with the
smoothing RBI (Casdagli 1989; Suzuki et al. 1993), RRMSE against a local-linear predictor
(Farmer & Sidorowich 1987); see docs/timeseries.md and docs/rbf.md.
"""

from __future__ import annotations

import functools

import numpy as np

from . import params as P
from .job import Comparison, FigureJob, JobContext, JobOutput

#: the paper's §2 settings and values (floodjax.rbf.paper is their one home)
from ..rbf import paper as _paper

#: said by Figs 5–7 (one fit per process, made by the first of them that runs)
SHARED_FIT_NOTE = ("the RBF network is fitted once per run and shared by Figs 5–7: its cost is in the wall time of "
                   "the first of them that ran")
SYNTHETIC_NOTE = ("SYNTHETIC record: the flooded ship (provisional coefficients) at Ω = 3.5, A0 = 1.0, A1 = 0.7; the "
                  "paper's values are of the unpublished tank record")


@functools.lru_cache(maxsize=4)
def _tank_record(n_samples: int):
    from ..timeseries import synthetic_tank_record

    return synthetic_tank_record(n_samples=int(n_samples))


@functools.lru_cache(maxsize=4)
def _rbf_fit(n_samples: int, refine_steps: int):
    from ..rbf import FitOptions, RefineOptions, fit_rbf, ship_record

    rec = ship_record(int(n_samples))
    opts = FitOptions(n_centres=_paper.N_CENTRES, n_train=_paper.N_TRAIN, smoothing=_paper.SMOOTHING, stride=3,
                      refine=RefineOptions(max_steps=int(refine_steps)))
    fit = fit_rbf(rec.values, _paper.DIM, _paper.LAG, options=opts, sampling_interval=rec.dt,
                  units=rec.units)
    return rec, fit, opts


def _tank_parameters(preset):
    return {"synthetic tank record": P.tank_record_params()}


def _fig1(ctx: JobContext) -> JobOutput:
    from ..plotting.reproduce import figure_panels
    from ..plotting.timeseries_analysis import plot_record

    rec = _tank_record(ctx.sizes["n_samples"])
    fig, (ax,) = figure_panels(1, panel_size=(10.0, 3.4))
    plot_record(rec, ax=ax, t_max=100.0, title="Fig. 1: roll record X(t) = φ(t) (SYNTHETIC)")
    rows = [
        Comparison("sampling interval", 0.05, float(rec.dt), "s", tolerance=0.0, note="the paper's sampling"),
        Comparison("record length", "not stated", f"{rec.values.size} samples = {rec.values.size * rec.dt:.0f} s",
                   synthetic=True),
        Comparison("roll amplitude (max |φ|)", "about 30° (read off Fig. 1)", f"{np.max(np.abs(rec.values)):.1f}°",
                   synthetic=True, note="the paper gives no number"),
    ]
    return JobOutput(fig, rows, {"phi_deg": rec.values, "dt": np.asarray(rec.dt)}, [SYNTHETIC_NOTE])


def _fig2(ctx: JobContext) -> JobOutput:
    from ..plotting.reproduce import figure_panels
    from ..plotting.timeseries_analysis import plot_delay_coordinates
    from ..timeseries import false_nearest_neighbours, suggest_lag

    rec = _tank_record(ctx.sizes["n_samples"])
    adv = suggest_lag(rec.values, dt=rec.dt)
    fnn = false_nearest_neighbours(rec.values, range(1, 8), _paper.LAG, theiler=adv.theiler_window)
    fig, (ax,) = figure_panels(1, three_d=(0,), panel_size=(6.4, 5.6))
    plot_delay_coordinates(rec, _paper.LAG, ax=ax, title=f"Fig. 2: delay coordinates, n = {_paper.DIM}, τ = {_paper.LAG} "
                           "(SYNTHETIC)")
    rows = [
        Comparison("lag τ (samples)", _paper.LAG, adv.ami_minimum, "samples", synthetic=True,
                   note="floodjax: first minimum of the average mutual information (Fraser & Swinney 1986); the figure "
                   "uses the paper's τ = 7"),
        Comparison("embedding dimension n", _paper.DIM, fnn.suggested(), "", synthetic=True,
                   note="floodjax: false nearest neighbours (Kennel et al. 1992) at τ = 7; the figure uses n = 4"),
    ]
    return JobOutput(fig, rows, {"phi_deg": rec.values}, [SYNTHETIC_NOTE])


def _fig3(ctx: JobContext) -> JobOutput:
    from ..plotting.reproduce import figure_panels
    from ..plotting.timeseries_analysis import plot_judd_dimension
    from ..timeseries import correlation_sum, judd_dimension

    rec = _tank_record(ctx.sizes["n_samples"])
    dims = tuple(ctx.sizes["dims"])
    cs = correlation_sum(rec, dims=range(1, max(dims) + 1), lag=_paper.LAG, n_segments=ctx.sizes["n_segments"])
    judd = judd_dimension(cs, dims=dims)
    fig, (ax,) = figure_panels(1, panel_size=(7.5, 5.0))
    plot_judd_dimension(judd, ax=ax, paper_range=_paper.CORRELATION_DIMENSION,
                        title="Fig. 3: Judd's dimension against the cut-off, τ = 7 (SYNTHETIC)")
    rows = []
    summ = judd.summary()
    for n in dims:
        s = summ.get(n)
        val = None if s is None or s.n_cutoffs == 0 else float(s.dimension)
        rows.append(Comparison(f"correlation dimension, n = {n}", tuple(_paper.CORRELATION_DIMENSION), val, "",
                               synthetic=True, note="" if s is None else s.describe()))
    arrays = {"radii": judd.radii, "dimension": judd.dimension, "dims": np.asarray(judd.dims)}
    return JobOutput(fig, rows, arrays, [SYNTHETIC_NOTE])


def _fig4(ctx: JobContext) -> JobOutput:
    from ..lyapunov import LyapunovOptions, lyapunov_spectrum
    from ..models.flooded_ship import FloodedShip
    from ..plotting.reproduce import figure_panels
    from ..plotting.timeseries_analysis import plot_data_spectrum
    from ..timeseries import data_lyapunov_spectrum

    rec = _tank_record(ctx.sizes["n_samples"])
    spec = data_lyapunov_spectrum(rec, dim=_paper.DIM, lag=_paper.LAG, neighbours=35)
    spread = [data_lyapunov_spectrum(rec, dim=_paper.DIM, lag=_paper.LAG, neighbours=k) for k in ctx.sizes["neighbours"]]
    ref = lyapunov_spectrum(FloodedShip(), ctx.parameters["synthetic tank record"],
                            options=LyapunovOptions(n_transient=ctx.sizes["flow_transient"],
                                                    n_average=ctx.sizes["flow_average"]))
    lam = np.asarray(ref.exponents)
    expected = np.array([lam[0], 0.0, lam[1], lam[2]]) * rec.dt
    fig, (ax,) = figure_panels(1, panel_size=(7.5, 5.0))
    plot_data_spectrum(spec, spread=spread, paper=_paper.DATA_SPECTRUM,
                       title="Fig. 4: Lyapunov spectrum from data, n = 4, τ = 7, k = 35 (SYNTHETIC)")
    rows = [Comparison(f"λ{i + 1} per sample (k = 35)", _paper.DATA_SPECTRUM[i], float(spec.exponents[i]), "1/sample",
                       synthetic=True, note=f"tangent flow of the model: {expected[i]:+.5f}") for i in range(_paper.DIM)]
    rows.append(Comparison("Lyapunov dimension D_L (k = 35)", _paper.DATA_DIMENSION, float(spec.kaplan_yorke), "",
                           synthetic=True, note=f"model flow: {1 + ref.kaplan_yorke_dimension():.3f}"))
    dls = [float(s.kaplan_yorke) for s in spread]
    rows.append(Comparison(f"D_L over k = {ctx.sizes['neighbours'][0]}…{ctx.sizes['neighbours'][-1]}", (2.2, 2.3),
                           f"{min(dls):.3f} … {max(dls):.3f}", "", synthetic=True))
    arrays = {"exponents": spec.exponents, "flow_exponents": lam, "spread_dl": np.asarray(dls)}
    return JobOutput(fig, rows, arrays, [SYNTHETIC_NOTE])


def _rbf_parameters(preset):
    return {"synthetic roll record": P.tank_record_params()}


def _fig5(ctx: JobContext) -> JobOutput:
    from ..plotting.rbf import plot_free_run
    from ..plotting.reproduce import figure_panels
    from ..plotting.lyapunov import plot_delay_attractor
    from ..rbf import free_run

    rec, fit, _ = _rbf_fit(ctx.sizes["n_samples"], ctx.sizes["refine_steps"])
    run = free_run(fit.network, fit.last_state, _paper.FREE_RUN)
    fig, (a1, a2) = figure_panels(2, three_d=(0, 1), panel_size=(6.2, 5.4))
    train = rec.values[: fit.last_sample + 1]
    plot_delay_attractor(train, _paper.LAG, ax=a1, degrees_label="X",
                         title="reconstructed attractor of the training record (Fig. 2)")
    plot_free_run(run, ax=a2, title=f"Fig. 5: free run of the RBF network, {_paper.FREE_RUN} iterations (SYNTHETIC)")
    s = run.summary()
    rows = [
        Comparison("bases / training data / λ / free-run iterations",
                   f"{_paper.N_CENTRES} / {_paper.N_TRAIN} / {_paper.SMOOTHING} / {_paper.FREE_RUN}",
                   f"{fit.network.n_centres} / {_paper.N_TRAIN} / {_paper.SMOOTHING} / {run.n_steps}", agrees=True,
                   note="the paper's settings"),
        Comparison("free-run attractor like the reconstructed one", "'quite similar' (no number)",
                   f"std {s['std']:.2f}° vs record {np.std(rec.values):.2f}°; range {s['min']:.1f} … {s['max']:.1f}°",
                   synthetic=True),
        Comparison("one-step validation RRMSE", "not stated", f"{fit.used.validation_rrmse:.3g}", synthetic=True),
    ]
    return JobOutput(fig, rows, {"free_run": np.asarray(run.values)}, [SYNTHETIC_NOTE, SHARED_FIT_NOTE])


def _fig6(ctx: JobContext) -> JobOutput:
    from ..plotting.rbf import plot_rrmse
    from ..plotting.reproduce import figure_panels
    from ..rbf import LocalLinearPredictor, rrmse_curve

    rec, fit, opts = _rbf_fit(ctx.sizes["n_samples"], ctx.sizes["refine_steps"])
    x = rec.values
    steps, starts = ctx.sizes["max_steps"], ctx.sizes["n_starts"]
    net = rrmse_curve(fit.network, x, max_steps=steps, n_starts=starts, first=fit.first_unseen, level=0.5)
    ll = LocalLinearPredictor.from_series(x, _paper.DIM, _paper.LAG, horizon=fit.network.horizon, rows=fit.train_rows,
                                          stride=opts.stride)
    base = rrmse_curve(ll, x, max_steps=steps, n_starts=starts, first=fit.first_unseen, level=0.5,
                       sampling_interval=rec.dt)
    fig, (ax,) = figure_panels(1, panel_size=(7.5, 5.0))
    plot_rrmse([net, base], ax=ax, x_units="samples", title="Fig. 6: RRMSE of the prediction (SYNTHETIC, unseen data)")
    s = net.summary()
    cross = s["crossing_samples"]
    rows = [Comparison("useful prediction horizon (RRMSE reaches 0.5)", float(_paper.USEFUL_PREDICTION_STEPS),
                       None if cross is None else float(cross), "steps", synthetic=True,
                       note=f"horizon searched up to {steps} steps" + ("" if cross is not None else ": not reached"))]
    if cross is None:
        rows[0] = Comparison(rows[0].quantity, rows[0].paper, f"> {steps} (not reached)", "steps", synthetic=True,
                             note=rows[0].note)
    bs = base.summary()
    rows.append(Comparison("local-linear predictor horizon", "not stated",
                           "not reached" if bs["crossing_samples"] is None else f"{bs['crossing_samples']:.0f} steps",
                           synthetic=True))
    return JobOutput(fig, rows, {"rrmse": np.asarray(net.rrmse), "rrmse_local_linear": np.asarray(base.rrmse)},
                     [SYNTHETIC_NOTE, SHARED_FIT_NOTE])


def _fig7(ctx: JobContext) -> JobOutput:
    from ..lyapunov import LyapunovOptions, lyapunov_spectrum
    from ..models.flooded_ship import FloodedShip
    from ..plotting.rbf import plot_rbf_spectrum
    from ..plotting.reproduce import figure_panels
    from ..rbf import model_spectrum

    rec, fit, _ = _rbf_fit(ctx.sizes["n_samples"], ctx.sizes["refine_steps"])
    spec = model_spectrum(fit.network, fit.last_state, n_transient=ctx.sizes["n_transient"],
                          n_average=ctx.sizes["n_average"])
    flow = lyapunov_spectrum(FloodedShip(), ctx.parameters["synthetic roll record"],
                             options=LyapunovOptions(n_transient=ctx.sizes["flow_transient"],
                                                     n_average=ctx.sizes["flow_average"]))
    lam = np.asarray(flow.exponents)
    ref = np.array([lam[0], 0.0, lam[1], lam[2]])
    fig, (ax,) = figure_panels(1, panel_size=(7.5, 5.0))
    plot_rbf_spectrum(spec, ax=ax, units="per_second", reference=ref, reference_label="tangent flow {λ1, 0, λ2, λ3}",
                      title="Fig. 7: Lyapunov spectrum of the RBF network (SYNTHETIC)")
    rows = [Comparison(f"λ{i + 1} per sample", _paper.MODEL_SPECTRUM[i], float(spec.per_sample[i]), "1/sample",
                       synthetic=True, note=f"tangent flow of the model ×Δt: {ref[i] * rec.dt:+.5f}")
            for i in range(_paper.DIM)]
    rows.append(Comparison("Lyapunov dimension D_L", _paper.MODEL_DIMENSION, float(spec.kaplan_yorke_dimension), "",
                           synthetic=True))
    chaotic = bool(spec.per_sample[0] > 0 and spec.kaplan_yorke_dimension > 2)
    rows.append(Comparison("chaotic free run (λ1 > 0 beside the zero exponent: D_L > 2)", "yes", "yes" if chaotic else "no",
                           synthetic=True,
                           note="the paper: 'the free-run attractor is chaotic, with a positive largest Lyapunov exponent'; "
                           "a forced flow seen through delays has one exponent ≈ 0, so chaos needs D_L > 2"))
    return JobOutput(fig, rows, {"per_sample": np.asarray(spec.per_sample), "flow_exponents": lam},
                     [SYNTHETIC_NOTE, SHARED_FIT_NOTE])


_TS = dict(synthetic=True, parameters=_tank_parameters)
_RBF = dict(synthetic=True, parameters=_rbf_parameters)

JOBS = (
    FigureJob("fig1", "Fig. 1: the roll record", "The measured roll angle φ(t) of the box-shaped model in the tank, "
              "sampled every 0.05 s (here: the synthetic stand-in).", _fig1, quick={"n_samples": 3000},
              full={"n_samples": 20000}, estimate_s=(8, 30), **_TS),
    FigureJob("fig2", "Fig. 2: reconstructed attractor", "The record's attractor in three delay coordinates "
              "(X(t), X(t+τ), X(t+2τ)) with n = 4 and τ = 7 samples.", _fig2, quick={"n_samples": 3000},
              full={"n_samples": 20000}, estimate_s=(5, 30), **_TS),
    FigureJob("fig3", "Fig. 3: Judd's dimension", "Judd's correlation-dimension estimate against the cut-off for "
              "n = 3, 4, 5, 7, 10, 14 at τ = 7; the paper reads 2.24–2.27 at small cut-offs.", _fig3,
              quick={"n_samples": 3000, "dims": (3, 4, 5, 7), "n_segments": 5},
              full={"n_samples": 20000, "dims": (3, 4, 5, 7, 10, 14), "n_segments": 10}, estimate_s=(20, 600), **_TS),
    FigureJob("fig4", "Fig. 4: Lyapunov spectrum from data", "The Sano–Sawada spectrum of the record (n = 4, τ = 7, "
              "35 neighbours) converging to 0.0118, 0.000378, −0.0580, −0.205 per sample, D_L = 2.20 (2.2–2.3 over "
              "20–70 neighbours).", _fig4,
              quick={"n_samples": 3000, "neighbours": (20, 70), "flow_transient": 50, "flow_average": 100},
              full={"n_samples": 20000, "neighbours": (20, 30, 40, 50, 60, 70), "flow_transient": 200,
                    "flow_average": 1000}, estimate_s=(25, 120), **_TS),
    FigureJob("fig5", "Fig. 5: free run of the RBF network", "A Gaussian RBF network (200 bases, 1000 training data, "
              "trade-off 0.01) run freely for 3000 iterations from the last training state reproduces the "
              "reconstructed attractor.", _fig5, quick={"n_samples": 5000, "refine_steps": 60},
              full={"n_samples": 12000, "refine_steps": 300}, estimate_s=(40, 150), **_RBF),
    FigureJob("fig6", "Fig. 6: prediction error", "The relative RMS error of the network's prediction against the "
              "horizon: useful for about 200 steps, then unpredictable (chaos).", _fig6,
              quick={"n_samples": 5000, "refine_steps": 60, "max_steps": 300, "n_starts": 50},
              full={"n_samples": 12000, "refine_steps": 300, "max_steps": 400, "n_starts": 400},
              estimate_s=(15, 120), **_RBF),
    FigureJob("fig7", "Fig. 7: Lyapunov spectrum of the RBF network", "The spectrum of the fitted network from its "
              "Jacobians: 0.0123, 0.00485, −0.109, −0.405 per sample, D_L = 2.16.", _fig7,
              quick={"n_samples": 5000, "refine_steps": 60, "n_transient": 500, "n_average": 2000, "flow_transient": 50,
                     "flow_average": 100},
              full={"n_samples": 12000, "refine_steps": 300, "n_transient": 2000, "n_average": 20000,
                    "flow_transient": 300, "flow_average": 2000}, estimate_s=(25, 150), **_RBF),
)
