"""Figures of the RBF model (paper §2): the free-run attractor against the reconstructed one
(Fig. 5 beside Fig. 2), the prediction error against the horizon (Fig. 6), and the
convergence of the model's Lyapunov spectrum (Fig. 7).

matplotlib is imported inside the functions (``import floodjax`` never imports it).
Functions take floodjax result objects and an optional ``ax`` and return the Axes.
"""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

from .style import new_axes, use_agg_if_headless


def _axes3d(ax):
    use_agg_if_headless()
    import matplotlib.pyplot as plt

    if ax is None:
        fig = plt.figure(figsize=(6.4, 5.6))
        ax = fig.add_subplot(projection="3d")
    return ax


def plot_free_run(run, *, data=None, lag: Optional[int] = None, ax=None, n_points: Optional[int] = None,
                  symbol: str = "X", title: Optional[str] = None):
    """The free-run attractor in the delay coordinates (X(t), X(t + τ), X(t + 2τ)) of the
    reconstructed attractor (the paper's Figs 5 and 2).

    **Arguments**: `run` (:class:`~floodjax.rbf.FreeRun`); optionally `data`, the
    measured series, drawn in grey beneath (same τ = `lag`, default the run's, in
    samples); `n_points` the last points of each to draw. **Returns** the 3-D Axes.
    """
    from ..timeseries import delay_embed

    ax = _axes3d(ax)
    tau = run.lag if lag is None else int(lag)
    if data is not None:
        D = np.asarray(delay_embed(np.asarray(data, dtype=float), 3, tau))
        if n_points:
            D = D[-n_points:]
        ax.plot(D[:, 0], D[:, 1], D[:, 2], lw=0.25, color="0.65", label="data (reconstructed)")
    Y = run.delay_coordinates(3)
    if n_points:
        Y = Y[-n_points:]
    ax.plot(Y[:, 0], Y[:, 1], Y[:, 2], lw=0.35, color="tab:blue", label=f"free run ({run.n_valid} iterations)")
    u = f" [{run.units}]" if run.units else ""
    ax.set_xlabel(f"{symbol}(t){u}")
    ax.set_ylabel(f"{symbol}(t+τ){u}")
    ax.set_zlabel(f"{symbol}(t+2τ){u}")
    ax.legend(loc="upper left", fontsize="small")
    if title:
        ax.set_title(title)
    return ax


def plot_rrmse(curves: Sequence, *, ax=None, x_units: str = "steps", show_level: bool = True,
               title: Optional[str] = None):
    """RRMSE against the horizon for one or more :class:`~floodjax.rbf.RRMSECurve` (the
    paper's Fig. 6: the network, with the local-linear baseline on the same axes).

    `x_units`: ``"steps"`` (map iterations), ``"samples"`` or ``"seconds"``. The level
    whose crossing is reported is drawn dotted, its crossings marked. **Returns** the Axes.
    """
    ax = new_axes(ax)
    if not isinstance(curves, (list, tuple)):
        curves = [curves]
    colors = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple"]
    for i, c in enumerate(curves):
        if x_units == "seconds":
            if c.seconds is None:
                raise ValueError("x_units='seconds' needs curves with a sampling interval")
            xs, cross = c.seconds, c.crossing_seconds
        elif x_units == "samples":
            xs = c.samples
            cross = None if c.crossing_step is None else c.crossing_step * c.samples_per_step
        elif x_units == "steps":
            xs, cross = c.steps, c.crossing_step
        else:
            raise ValueError(f"x_units must be 'steps', 'samples' or 'seconds', got {x_units!r}")
        col = colors[i % len(colors)]
        lab = c.label + ("" if cross is None else f" (reaches {c.level:g} at {cross:.4g})")
        ax.plot(xs, c.rrmse, color=col, lw=1.2, label=lab)
        if cross is not None:
            ax.plot([cross], [c.level], "o", color=col, ms=4)
    if show_level and curves:
        ax.axhline(curves[0].level, color="k", lw=0.6, ls=":")
    ax.axhline(1.0, color="0.5", lw=0.6, ls="--")
    ax.set_xlabel({"steps": "prediction horizon [iterations]", "samples": "prediction horizon [samples]",
                   "seconds": "prediction horizon [s]"}[x_units])
    ax.set_ylabel("RRMSE")
    ax.set_ylim(bottom=0.0)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower right", fontsize="small")
    if title:
        ax.set_title(title)
    return ax


def plot_rbf_spectrum(spec, *, ax=None, units: str = "per_sample", reference: Optional[Sequence[float]] = None,
                      reference_label: str = "reference", title: Optional[str] = None):
    """Running averages of the model's exponents (the paper's Fig. 7), from a
    :class:`~floodjax.rbf.ModelSpectrum`, in ``units`` ``"per_sample"``,
    ``"per_second"`` or ``"per_iteration"``; optional `reference` exponents (same units)
    drawn as dashed lines. **Returns** the Axes."""
    ax = new_axes(ax)
    s = spec.spectrum
    h = np.asarray(s.history)
    it = np.asarray(s.history_periods)
    factor = {"per_iteration": 1.0, "per_sample": 1.0 / spec.samples_per_iteration}.get(units)
    if units == "per_second":
        if spec.sampling_interval is None:
            raise ValueError("units='per_second' needs a sampling interval")
        factor = 1.0 / (spec.samples_per_iteration * spec.sampling_interval)
    if factor is None:
        raise ValueError(f"units must be 'per_sample', 'per_second' or 'per_iteration', got {units!r}")
    colors = ["tab:red", "tab:blue", "tab:green", "tab:purple", "tab:brown", "tab:gray"]
    for i in range(h.shape[1]):
        ax.plot(it, h[:, i] * factor, lw=1.1, color=colors[i % len(colors)], label=f"λ{i + 1} → {h[-1, i] * factor:.4g}")
    if reference is not None:
        for i, r in enumerate(reference):
            ax.axhline(r, color=colors[i % len(colors)], lw=0.8, ls="--",
                       label=reference_label if i == 0 else None)
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xlabel("iterations averaged")
    ax.set_ylabel({"per_iteration": "exponent [1/iteration]", "per_sample": "exponent [1/sample]",
                   "per_second": "exponent [1/s]"}[units])
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    if title:
        ax.set_title(title)
    return ax
