"""Figures of calibrations: elasticities of bifurcation values and Pareto fronts.

Functions take result objects (or arrays) and an optional ``ax``, and return the Axes;
matplotlib is imported when they are called.
"""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np


def plot_elasticities(sens, *, ax=None, parameters: Optional[Sequence[str]] = None, title: str = ""):
    """Grouped bars of the elasticities (θ/v)∂v/∂θ of every target (one group per
    parameter) from a :class:`~floodjax.calibration.sensitivity.Sensitivity`; parameters
    with zero value or zero effect on every target are left out unless named."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(8, 4))
    E = np.asarray(sens.elasticities)
    names = list(sens.parameters)
    if parameters is None:
        keep = [j for j in range(len(names)) if np.any(np.isfinite(E[:, j]) & (np.abs(E[:, j]) > 1e-6))]
    else:
        keep = [names.index(p) for p in parameters]
    n = len(sens.targets)
    width = 0.8 / max(n, 1)
    x = np.arange(len(keep))
    for i, t in enumerate(sens.targets):
        ax.bar(x + (i - (n - 1) / 2) * width, np.nan_to_num(E[i, keep]), width, label=t.name)
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xticks(x)
    ax.set_xticklabels([names[j] for j in keep], rotation=30, ha="right")
    ax.set_ylabel("elasticity (θ/v) ∂v/∂θ")
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title)
    return ax


def plot_pareto(errors_x, errors_y, *, ax=None, labels=None, xlabel: str = "", ylabel: str = "", title: str = "",
                tolerance: Optional[float] = None):
    """A Pareto front: |error| of one target against |error| of another, one point per
    weighting (annotated with `labels`), with the square |e| ≤ `tolerance` shaded."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(5, 4))
    ex, ey = np.abs(np.asarray(errors_x)), np.abs(np.asarray(errors_y))
    ax.plot(ex, ey, "o-", color="C0")
    if labels is not None:
        for a, b, s in zip(ex, ey, labels):
            ax.annotate(str(s), (a, b), textcoords="offset points", xytext=(4, 4), fontsize=7)
    if tolerance is not None:
        ax.axvspan(0, tolerance, color="0.9", zorder=0)
        ax.axhspan(0, tolerance, color="0.9", zorder=0)
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=0)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    return ax


__all__ = ["plot_elasticities", "plot_pareto"]
