"""Figures of chaos indicators: brute-force bifurcation diagrams (Fig. 12a), Lyapunov
exponents along a parameter (Fig. 12b), delay-coordinate attractors (Fig. 13),
convergence of a spectrum, and heat maps of parameter scans with bifurcation curves
drawn over them.

matplotlib is imported inside the functions (``import floodjax`` never imports it).
"""

from __future__ import annotations

from typing import NamedTuple, Optional, Sequence

import numpy as np

from .style import BIFURCATION_COLORS, new_axes, period_linestyle, use_agg_if_headless

_SWEEP_COLORS = {"up": "tab:blue", "down": "tab:orange"}
_PARAM_LABELS = {
    "A1": "A1 [s⁻²]",
    "A0": "A0 [s⁻²]",
    "Omega": "Ω [rad/s]",
    "rho": "ρ",
    "nu_phi": "ν_φ [1/s]",
    "nu_theta": "ν_θ [1/s]",
}


def _plabel(name: str) -> str:
    return _PARAM_LABELS.get(name, name)


def plot_bifurcation_diagram(sweep, component: Optional[str] = None, *, sweeps: Optional[Sequence[int]] = None,
                             degrees: bool = True, ax=None, markersize: float = 1.5, title: Optional[str] = None):
    """Stroboscopic samples against the swept parameter (the paper's Fig. 12a).

    **Arguments**: `sweep` (:class:`~floodjax.sweep.SweepResult`), the state
    `component` (default: the model's first state, φ for the flooded ship; angle states
    in degrees with `degrees`), `sweeps` to draw (default all; increasing sweeps in
    blue, decreasing in orange, drawn slightly apart so hysteresis shows).
    **Returns** the Axes.
    """
    ax = new_axes(ax)
    if component is None:
        component = sweep.state_names[0]
    vals = np.asarray(sweep.values)
    y = sweep.component(component, degrees=degrees)  # (S, V, K)
    idx = range(sweep.n_sweeps) if sweeps is None else sweeps
    seen = set()
    dv = (vals[-1] - vals[0]) / max(len(vals) - 1, 1) if len(vals) > 1 else 0.0
    for s in idx:
        d = sweep.directions[s]
        off = -0.15 * dv if d == "up" else 0.15 * dv
        X = np.broadcast_to(vals[:, None] + off, y[s].shape)
        lab = None
        if d not in seen:
            lab = f"{sweep.parameter} {'increasing' if d == 'up' else 'decreasing'}"
            seen.add(d)
        ax.plot(X.ravel(), y[s].ravel(), ".", ms=markersize, color=_SWEEP_COLORS[d], label=lab, rasterized=True)
    angle = sweep.state_names.index(component) in sweep.angle_states
    unit = " [deg]" if (degrees and angle) else ""
    sym = {"phi": "φ", "theta": "θ", "phi_dot": "φ̇", "theta_dot": "θ̇"}.get(component, component)
    ax.set_xlabel(_plabel(sweep.parameter))
    ax.set_ylabel(f"{sym}(t0 + k·2π/Ω){unit}")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small", markerscale=6)
    if title:
        ax.set_title(title)
    return ax


def plot_exponents(values, spectrum, *, parameter: Optional[str] = None, sweep_labels: Optional[Sequence[str]] = None,
                   ax=None, title: Optional[str] = None):
    """Lyapunov exponents against a parameter (the paper's Fig. 12b).

    **Arguments**: `values` (V,); `spectrum` a :class:`~floodjax.lyapunov.LyapunovSpectrum`
    with exponents (V, k) or (S, V, k) (e.g. from :func:`~floodjax.sweep.sweep_lyapunov`;
    the first sweep solid, further sweeps dashed); `parameter` the name on the x axis
    (default "parameter"); `sweep_labels` for the legend.
    **Returns** the Axes.
    """
    ax = new_axes(ax)
    ex = np.asarray(spectrum.exponents)
    if ex.ndim == 2:
        ex = ex[None]
    vals = np.asarray(values)
    colors = ["tab:red", "tab:blue", "tab:green", "tab:purple", "tab:brown", "tab:gray"]
    for s in range(ex.shape[0]):
        ls = "-" if s == 0 else "--"
        tag = "" if sweep_labels is None else f" ({sweep_labels[s]})"
        for i in range(ex.shape[-1]):
            ax.plot(vals, ex[s, :, i], ls, lw=1.0, color=colors[i % len(colors)],
                    label=f"λ{i + 1}{tag}" if (s == 0 or sweep_labels is not None) else None)
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xlabel(_plabel(parameter) if parameter is not None else "parameter")
    ax.set_ylabel(f"Lyapunov exponents [{spectrum.units}]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small", ncol=2)
    if title:
        ax.set_title(title)
    return ax


def plot_spectrum_convergence(spectrum, *, ax=None, title: Optional[str] = None):
    """Running averages of the exponents against averaging time (one spectrum)."""
    ax = new_axes(ax)
    t = np.asarray(spectrum.history_times)
    h = np.asarray(spectrum.history)
    if h.ndim != 2:
        raise ValueError("plot_spectrum_convergence draws a single spectrum; index the batch first")
    for i in range(h.shape[1]):
        ax.plot(t, h[:, i], lw=1.0, label=f"λ{i + 1} → {h[-1, i]:.4g}")
    ax.axhline(0.0, color="k", lw=0.6)
    unit = "s" if spectrum.units == "1/s" else ("iterations" if spectrum.units == "1/iteration" else "time")
    ax.set_xlabel(f"averaging time [{unit}]")
    ax.set_ylabel(f"running average [{spectrum.units}]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    if title:
        ax.set_title(title)
    return ax


def delay_coordinates(series, lag: int, dim: int = 3) -> np.ndarray:
    """(m, dim) delay vectors (x(t), x(t + lag), …, x(t + (dim−1) lag)) of a sampled
    series (lag in samples)."""
    x = np.asarray(series, dtype=float).ravel()
    if lag < 1 or dim < 1 or (dim - 1) * lag >= x.size:
        raise ValueError(f"need lag >= 1, dim >= 1 and (dim-1)*lag < len(series); got lag={lag}, dim={dim}, n={x.size}")
    m = x.size - (dim - 1) * lag
    return np.stack([x[i * lag: i * lag + m] for i in range(dim)], axis=1)


def plot_delay_attractor(series, lag: int, *, ax=None, degrees_label: str = "φ", units: str = "deg",
                         color="0.2", lw: float = 0.3, title: Optional[str] = None):
    """A 3-D delay-coordinate reconstruction (x(t), x(t+τ), x(t+2τ)) (the paper's Fig. 13).

    **Arguments**: `series` sampled at a constant step; `lag` τ in samples; the axis
    name and units for the labels. **Returns** the 3-D Axes.
    """
    use_agg_if_headless()
    import matplotlib.pyplot as plt

    Y = delay_coordinates(series, lag, 3)
    if ax is None:
        fig = plt.figure(figsize=(6.4, 5.6))
        ax = fig.add_subplot(projection="3d")
    ax.plot(Y[:, 0], Y[:, 1], Y[:, 2], lw=lw, color=color)
    ax.set_xlabel(f"{degrees_label}(t) [{units}]")
    ax.set_ylabel(f"{degrees_label}(t+τ) [{units}]")
    ax.set_zlabel(f"{degrees_label}(t+2τ) [{units}]")
    if title:
        ax.set_title(title)
    return ax


class CurveOverlay(NamedTuple):
    """A curve drawn over a heat map: points (x, y) in the heat map's axes, with the
    bifurcation `kind` (``"fold"``, ``"period_doubling"``, ``"neimark_sacker"`` or
    the paper's letters G/I/H, or an enumeration member whose name is one of these) and
    the `period` of the solution (line style: 1 solid, 2 dashed, 4 dash-dot, 8 dotted)."""

    x: np.ndarray
    y: np.ndarray
    kind: object = "fold"
    period: int = 1
    label: Optional[str] = None


def _kind_key(kind) -> str:
    name = getattr(kind, "name", kind)  # an enumeration member, or a string
    key = str(name)
    return key if key in BIFURCATION_COLORS else key.lower()


def _as_overlay(c, x_name: Optional[str] = None, y_name: Optional[str] = None) -> CurveOverlay:
    if isinstance(c, CurveOverlay):
        return c
    names = getattr(c, "parameters", None)
    if names is not None and hasattr(c, "values") and hasattr(c, "kind"):
        # a continuation BifurcationCurve: pick its columns by the heat map's axis names
        names = list(names)
        vals = np.asarray(c.values, dtype=float)
        if x_name in names and y_name in names:
            x, y = vals[:, names.index(x_name)], vals[:, names.index(y_name)]
        else:
            x, y = vals[:, 1], vals[:, 0]
        period = int(getattr(c, "solution_period", getattr(c, "period", 1)))
        return CurveOverlay(x, y, c.kind, period)
    if isinstance(c, dict):
        pts = c.get("points")
        if pts is not None:
            pts = np.asarray(pts, dtype=float)
            x, y = pts[:, 0], pts[:, 1]
        else:
            x, y = np.asarray(c["x"], dtype=float), np.asarray(c["y"], dtype=float)
        return CurveOverlay(x, y, c.get("kind", "fold"), int(c.get("period", 1)), c.get("label"))
    if isinstance(c, (tuple, list)) and len(c) in (2, 3):
        pts = np.asarray(c[0], dtype=float)
        return CurveOverlay(pts[:, 0], pts[:, 1], c[1], int(c[2]) if len(c) == 3 else 1)
    raise TypeError(
        "a curve must be a CurveOverlay, a dict with 'points' (m, 2) or 'x'/'y' plus 'kind' and "
        f"'period', or a tuple (points, kind[, period]); got {type(c).__name__}"
    )


def plot_curves(curves, *, ax=None, lw: float = 1.4, x_name: Optional[str] = None, y_name: Optional[str] = None):
    """Draw bifurcation curves (see :class:`CurveOverlay`; continuation
    ``BifurcationCurve`` objects are accepted too, their columns picked by `x_name` and
    `y_name`) with the paper's colours (G blue, I red, H green) and period line styles;
    returns the Axes. Repeated labels are drawn once in the legend."""
    ax = new_axes(ax)
    seen = set()
    for c in curves:
        c = _as_overlay(c, x_name, y_name)
        key = _kind_key(c.kind)
        color = BIFURCATION_COLORS.get(key, "k")
        lab = c.label or f"{_SYMBOL.get(key, key)}{c.period}"
        ax.plot(c.x, c.y, color=color, ls=period_linestyle(c.period), lw=lw, label=None if lab in seen else lab)
        seen.add(lab)
    return ax


_SYMBOL = {"fold": "G", "period_doubling": "I", "neimark_sacker": "H", "FOLD": "G", "PERIOD_DOUBLING": "I",
           "NEIMARK_SACKER": "H"}


#: how the heat map marks each failure class: (label, face colour, hatch)
FAILURE_MARKS = {
    1: ("left the validity range (capsize)", "0.6", "////"),
    2: ("integration failed inside the range (step too coarse)", "black", None),
    3: ("failed (other)", "#8c510a", None),
}


def _edges(v):
    """Cell edges around the centres `v` (what pcolormesh's shading="nearest" uses)."""
    v = np.asarray(v, dtype=float)
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])


def _mark_failures(ax, result, xv, yv, legend: bool):
    """Paint the failed points of a grid scan by failure class; returns the legend (or
    ``None``)."""
    import matplotlib.colors as mcolors
    from matplotlib.patches import Patch

    fc = np.asarray(result.failure_class)
    handles = []
    for code, (label, colour, hatch) in FAILURE_MARKS.items():
        sel = fc == code
        if not np.any(sel):
            continue
        Z = np.ma.masked_invalid(np.where(sel, 1.0, np.nan))
        cmap = mcolors.ListedColormap([colour])
        if hatch:  # a PolyCollection (pcolor) draws hatching, a QuadMesh does not
            ax.pcolor(_edges(xv), _edges(yv), Z, cmap=cmap, vmin=0.0, vmax=2.0, hatch=hatch, edgecolor="0.25",
                      linewidth=0.0)
        else:
            ax.pcolormesh(xv, yv, Z, shading="nearest", cmap=cmap, vmin=0.0, vmax=2.0, rasterized=True)
        handles.append(Patch(facecolor=colour, hatch=hatch, edgecolor="0.25", label=f"{label}: {int(sel.sum())}"))
    if not (legend and handles):
        return None
    return ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.12), fontsize="x-small", ncol=1,
                     frameon=False)


def plot_scan_heatmap(result, output: Optional[str] = None, *, ax=None, curves=None, cmap: Optional[str] = None,
                      vmin: Optional[float] = None, vmax: Optional[float] = None, colorbar: bool = True,
                      degrees: bool = True, title: Optional[str] = None, failure_legend: bool = True):
    """A heat map of a grid scan (:class:`~floodjax.scan.ScanResult`), optionally with
    bifurcation curves drawn over it.

    **Arguments**

    - `output`: which output (default: λ1 for Lyapunov scans, else the quantity's own).
    - `curves`: bifurcation curves in the scan's (x, y) coordinates: a list of
      :class:`CurveOverlay`, of dicts ``{"points": (m, 2), "kind": ..., "period": N}``
      or of tuples ``(points, kind, period)``, or the continuation module's
      ``BifurcationCurve`` objects themselves (fold, period-doubling and Neimark–Sacker
      curves; their columns are matched to the scan's axis names).
    - λ maps use a diverging colour map centred at 0 (red: chaos); failed points are
      marked by class (:class:`~floodjax.scan.result.FailureClass`, from the scan's
      failure record): grey with hatching "left the validity range (capsize)", black
      "integration failed inside the range (step too coarse)", brown any other failure;
      a legend below the axes counts them (`failure_legend`).
    - `degrees`: show a spread of an angle state (the model's ``angle_states``, recorded
      in the manifest) in degrees.

    **Returns** the Axes.
    """
    use_agg_if_headless()
    import matplotlib.colors as mcolors
    import matplotlib.pyplot as plt

    if result.axes is None:
        raise ValueError("plot_scan_heatmap needs a grid scan (this scan is a batch of points)")
    qname = result.manifest.get("quantity", {}).get("name", "")
    if output is None:
        output = {"spectrum": "lambda1", "lambda1": "lambda1", "spread": "spread", "period": "period"}.get(qname, next(iter(result.values)))
    Z = np.array(result[output], dtype=float)
    if Z.ndim != 2:
        raise ValueError(f"output {output!r} is not a scalar per point (shape {Z.shape}); index it first")
    (yn, yv), (xn, xv) = result.axes
    ax = new_axes(ax, figsize=(7.2, 5.0))
    is_lam = output in ("lambda1", "exponents")
    label = output
    spread_of_angle = result.manifest.get("quantity", {}).get("component", 0) in result.manifest.get("angle_states", [0])
    if output == "spread" and degrees and spread_of_angle:
        Z = np.degrees(Z)
        label = "stroboscopic spread [deg]"
    elif is_lam:
        label = "largest Lyapunov exponent λ1 [1/s]"
    elif output == "period":
        label = "period N (0: none ≤ max)"
    finite = Z[np.isfinite(Z)]
    norm = None
    if is_lam and finite.size:
        lo = vmin if vmin is not None else min(float(finite.min()), -1e-3)
        hi = vmax if vmax is not None else max(float(finite.max()), 1e-3)
        norm = mcolors.TwoSlopeNorm(vmin=lo, vcenter=0.0, vmax=hi)
        cmap = cmap or "RdBu_r"
    cm = plt.get_cmap(cmap or "viridis").with_extremes(bad="black")
    mesh = ax.pcolormesh(xv, yv, np.ma.masked_invalid(Z), shading="nearest", cmap=cm, norm=norm,
                         vmin=None if norm else vmin, vmax=None if norm else vmax, rasterized=True)
    if colorbar:
        ax.figure.colorbar(mesh, ax=ax, label=label)
    fleg = _mark_failures(ax, result, xv, yv, failure_legend)
    if curves:
        plot_curves(curves, ax=ax, x_name=xn, y_name=yn)
        ax.legend(loc="upper left", fontsize="x-small")
        if fleg is not None:
            ax.add_artist(fleg)
    ax.set_xlim(xv.min(), xv.max()) if xv.size > 1 else None
    ax.set_ylim(yv.min(), yv.max()) if yv.size > 1 else None
    ax.set_xlabel(_plabel(xn))
    ax.set_ylabel(_plabel(yn))
    if title:
        ax.set_title(title)
    return ax
