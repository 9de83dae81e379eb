"""Gaussian radial-basis-function models of embedded time series (paper §2, Figs 5–7)."""

from .fit import (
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
from .spectrum import EnsembleSpectrum, ModelSpectrum, SpectrumOrbit, ensemble_spectrum, model_spectrum
from .persist import load_network, save_network, settings_path
from .records import Series, read_series, ship_roll_record
