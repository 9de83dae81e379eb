"""Time series, phase portraits and the roll-response figure."""

from __future__ import annotations

import numpy as np

from .style import new_axes, use_agg_if_headless
from ..io import save_figure

_LABELS = {
    "phi": "roll φ [deg]",
    "theta": "water surface θ [deg]",
    "chi": "water surface χ [deg]",
    "phi_dot": "roll rate φ̇ [deg/s]",
    "theta_dot": "θ̇ [deg/s]",
    "chi_dot": "χ̇ [deg/s]",
}


def _series(traj, name, degrees):
    y = np.asarray(traj.us)[..., traj.state_names.index(name)] if name in traj.state_names else np.asarray(traj[name])
    is_angle = name in _LABELS
    if degrees and is_angle:
        y = np.degrees(y)
    return y, (_LABELS.get(name, name) if degrees else name)


def plot_time_series(traj, names=("phi", "theta"), *, degrees: bool = True, ax=None):
    """φ(t), θ(t) (or any named states) of a :class:`~floodjax.flow.Trajectory`."""
    ax = new_axes(ax)
    ts = np.asarray(traj.ts)
    for n in names:
        y, lab = _series(traj, n, degrees)
        ax.plot(ts, y, lw=0.9, label=lab)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("angle [deg]" if degrees else "state")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    return ax


def plot_phase_portrait(traj, x: str = "phi", y: str = "phi_dot", *, degrees: bool = True, ax=None, points=None):
    """A phase portrait (default φ against φ̇), with optional stroboscopic `points`
    (an (n, n_state) array of section states) marked on top."""
    ax = new_axes(ax)
    xs, xl = _series(traj, x, degrees)
    ys, yl = _series(traj, y, degrees)
    ax.plot(xs, ys, lw=0.6, color="0.35")
    if points is not None:
        pts = np.asarray(points)
        ix, iy = traj.state_names.index(x), traj.state_names.index(y)
        px, py = pts[:, ix], pts[:, iy]
        if degrees:
            px, py = np.degrees(px), np.degrees(py)
        ax.plot(px, py, "o", color="tab:red", ms=5, label="Poincaré section")
        ax.legend(loc="best", fontsize="small")
    ax.set_xlabel(xl)
    ax.set_ylabel(yl)
    ax.grid(True, alpha=0.3)
    return ax


def plot_roll_response(traj, *, orbit=None, title: str | None = None, path=None):
    """The roll-response figure a naval architect reads first: φ(t) and θ(t) in degrees
    (left) and the (φ, φ̇) phase portrait with the period-N points of `orbit` (right).

    Saves to `path` when given; returns the Figure.
    """
    use_agg_if_headless()
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2), gridspec_kw={"width_ratios": [1.6, 1]})
    names = [n for n in ("phi", "theta", "chi") if n in traj.state_names]
    plot_time_series(traj, names, ax=a1)
    pts = None if orbit is None or orbit.orbit_points is None else orbit.orbit_points
    plot_phase_portrait(traj, "phi", "phi_dot", ax=a2, points=pts)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path, dpi=130)
    return fig
