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
from .ship import embedded_flow_reference, record_flow_parameters, ship_record
from .compare import SpectrumComparison, compare_spectra


# ---------------------------------------------------------------------------- deprecated
# The first pass of the RBF package had its own record type, reader and synthetic ship
# record (floodjax/rbf/records.py). They now live in floodjax.timeseries, the one home of
# records; the old names remain for one release with a DeprecationWarning.
def _deprecated_read_series(path, *, column=None, time=None, sampling_interval=None, delimiter=None, max_jitter=0.05):
    """Deprecated: use :func:`floodjax.timeseries.read_series` (its `dt` is the old
    `sampling_interval`; the result is a :class:`floodjax.timeseries.Series`, whose
    sampling interval is `dt`)."""
    import warnings

    from ..timeseries import read_series

    warnings.warn("floodjax.rbf.read_series is deprecated: use floodjax.timeseries.read_series (dt= instead of "
                  "sampling_interval=; the Series' sampling interval is .dt)", DeprecationWarning, stacklevel=2)
    return read_series(path, column=column, time=time, dt=sampling_interval, delimiter=delimiter,
                       max_jitter=max_jitter)


def _deprecated_ship_roll_record(n_samples: int = 6000, *, sampling_interval: float = 0.05, A1: float = 0.7,
                                 noise: float = 0.0, seed: int = 0, transient_periods: int = 200):
    """Deprecated: use :func:`floodjax.timeseries.synthetic_tank_record` (the same
    synthetic FloodedShip record with its provisional coefficients; `noise` here is a
    fraction of the record's standard deviation, there `noise_deg` is in degrees)."""
    import math
    import warnings

    warnings.warn("floodjax.rbf.ship_roll_record is deprecated: use floodjax.timeseries.synthetic_tank_record "
                  "(or floodjax.rbf.ship_record)", DeprecationWarning, stacklevel=2)
    rec = ship_record(n_samples, dt=sampling_interval, A1=A1, transient=transient_periods * 2.0 * math.pi / 3.5)
    if noise:
        import dataclasses

        import numpy as np

        if not (np.isfinite(noise) and noise >= 0):
            raise ValueError(f"noise must be a non-negative fraction of the standard deviation, got {noise!r}")
        v = rec.values + noise * float(np.std(rec.values)) * np.random.default_rng(seed).standard_normal(rec.n)
        rec = dataclasses.replace(rec, values=v, provenance={**rec.provenance, "noise_fraction_of_std": float(noise)})
    return rec


_DEPRECATED = {"read_series": _deprecated_read_series, "ship_roll_record": _deprecated_ship_roll_record}


def __getattr__(name):
    if name in _DEPRECATED:
        return _DEPRECATED[name]
    if name == "Series":
        import warnings

        from ..timeseries import Series

        warnings.warn("floodjax.rbf.Series is deprecated: use floodjax.timeseries.Series (sampling interval .dt)",
                      DeprecationWarning, stacklevel=2)
        return Series
    raise AttributeError(f"module 'floodjax.rbf' has no attribute {name!r}")
