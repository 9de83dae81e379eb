"""Figure helpers of ``floodjax reproduce`` (:mod:`floodjax.reproduce`): a grid of panels,
the potential-energy contours of Fig. 9, and an atomic PNG write."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from .style import use_agg_if_headless


def figure_panels(n: int, *, ncols: Optional[int] = None, three_d: Sequence[int] = (), panel_size=(6.0, 4.6)):
    """A new figure with `n` panels on a grid of `ncols` columns (default: all in a row);
    the panels whose indices are in `three_d` are 3-d axes. **Returns** ``(fig, axes)``,
    `axes` a list of length `n`."""
    use_agg_if_headless()
    import matplotlib.pyplot as plt

    ncols = n if ncols is None else ncols
    nrows = -(-n // ncols)
    fig = plt.figure(figsize=(panel_size[0] * ncols, panel_size[1] * nrows))
    axes = [fig.add_subplot(nrows, ncols, i + 1, **({"projection": "3d"} if i in three_d else {})) for i in range(n)]
    return fig, axes


def save_figure(fig, path, *, dpi: int = 110) -> Path:
    """Save `fig` as PNG to `path` atomically (:func:`floodjax.io.atomic_write_bytes`) and
    close it. **Returns** the path."""
    import matplotlib.pyplot as plt

    from ..io import atomic_write_bytes

    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    return atomic_write_bytes(Path(path), buf.getvalue())


def plot_potential_contours(phi_deg, chi_deg, P, *, ax=None, step: float = 0.05, vmax: Optional[float] = None,
                            title: Optional[str] = None, minima: Sequence[tuple[float, float]] = ()):
    """Contours of a potential `P` (rows: χ, columns: φ) over the (φ, χ) plane in degrees,
    every `step` (the paper's Fig. 9: 0.05) from its minimum up to `vmax` (default its
    maximum), with `minima` marked (φ, χ) [deg]."""
    from .style import new_axes

    ax = new_axes(ax)
    P = np.asarray(P)
    lo, hi = np.nanmin(P), np.nanmax(P) if vmax is None else vmax
    levels = np.arange(np.floor(lo / step) * step, hi + step / 2, step)
    ax.contour(phi_deg, chi_deg, P, levels=levels, colors="k", linewidths=0.5, linestyles="solid")
    for ph, ch in minima:
        ax.plot([ph], [ch], "o", color="tab:red", ms=4)
    ax.set_xlabel("φ [deg]")
    ax.set_ylabel("χ [deg]")
    ax.set_aspect("equal")
    if title:
        ax.set_title(title, fontsize=9)
    return ax
