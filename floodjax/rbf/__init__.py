"""Gaussian radial-basis-function models of embedded time series (paper §2, Figs 5–7).

Records come from :mod:`floodjax.timeseries` (:class:`~floodjax.timeseries.Series`,
:func:`~floodjax.timeseries.read_series`, :func:`~floodjax.timeseries.synthetic_tank_record`);
see docs/rbf.md."""

from .fit import (
    DEFAULT_SMOOTHING,
    CentreRule,
    FitOptions,
    FitReport,
    FitStage,
    RBFFit,
    RefineMethod,
    RefineOptions,
    fit_rbf,
    select_centres,
    solve_weights,
    width_heuristic,
)
from .network import DelayMap, RBFNetwork, gaussian_design, smoothness_gram
from .predict import FreeRun, LocalLinearPredictor, RRMSECurve, forecast, free_run, rrmse_curve
from .selection import FreeRunSelection, SelectionReport, attractor_mismatch
from .spectrum import EnsembleSpectrum, ModelSpectrum, SpectrumOrbit, ensemble_spectrum, model_spectrum
from .persist import load_network, save_network, settings_path
