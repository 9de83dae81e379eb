"""Plots (matplotlib, imported lazily: ``import floodjax`` never imports matplotlib).

Functions take floodjax result objects and an optional ``ax`` and return the Axes.
Conventions follow the paper (Murashige, Yamada & Aihara 2000, Figs 10–14): bifurcation
curves G (fold) blue, I (period doubling) red, H (Neimark–Sacker) green; period-1 solid,
period-2 dashed, period-4 dash-dot, period-8 dotted; on one-parameter branches stable
solid and unstable dotted. Angles are shown in degrees.
"""

from .style import BIFURCATION_COLORS, PERIOD_LINESTYLES, period_linestyle, use_agg_if_headless  # noqa: F401
from .timeseries import plot_phase_portrait, plot_roll_response, plot_time_series  # noqa: F401
from .decay import plot_decay_analysis, plot_decay_fit, plot_extinction_curve  # noqa: F401
from .lyapunov import (  # noqa: F401
    CurveOverlay,
    delay_coordinates,
    plot_bifurcation_diagram,
    plot_curves,
    plot_delay_attractor,
    plot_exponents,
    plot_scan_heatmap,
    plot_spectrum_convergence,
)
from .bifurcation import plot_bifurcation_set, plot_branch, plot_curve  # noqa: F401
from .rbf import plot_free_run, plot_rbf_spectrum, plot_rrmse  # noqa: F401
