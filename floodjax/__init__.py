"""floodjax: differentiable nonlinear dynamics and numerical continuation in JAX.

Importing floodjax turns on JAX's float64 mode (``jax_enable_x64``): every dynamics and
continuation computation in floodjax is done in double precision. If JAX is not imported
yet, floodjax sets ``JAX_ENABLE_X64=1`` in the environment (JAX reads it when it is
imported; subprocesses inherit it); if it is, floodjax updates JAX's configuration.

The public names are loaded on first use (PEP 562), so ``import floodjax`` and the command
line's ``--help`` and ``--version`` do not pay for importing JAX.
"""

import importlib as _importlib
import os as _os
import sys as _sys
from typing import TYPE_CHECKING

if "jax" in _sys.modules:
    _sys.modules["jax"].config.update("jax_enable_x64", True)
else:
    _os.environ["JAX_ENABLE_X64"] = "1"

__version__ = "0.1.0"

#: public name -> (module, attribute)
_EXPORTS = {
    "AbstractFlowModel": (".models", "AbstractFlowModel"),
    "AbstractMapModel": (".models", "AbstractMapModel"),
    "AbstractParams": (".models", "AbstractParams"),
    "analyse_decay": (".fitting", "analyse_decay"),
    "bifurcation_set": (".continuation", "bifurcation_set"),
    "BifurcationCurve": (".continuation", "BifurcationCurve"),
    "BifurcationKind": (".continuation", "BifurcationKind"),
    "BifurcationSet": (".continuation", "BifurcationSet"),
    "Bound": (".models", "Bound"),
    "BoxShip": (".models", "BoxShip"),
    "BoxShipLagrangian": (".models", "BoxShipLagrangian"),
    "FailureReason": (".models.base", "FailureReason"),
    "FailureReport": (".models.base", "FailureReport"),
    "BoxShipParams": (".models", "BoxShipParams"),
    "Branch": (".continuation", "Branch"),
    "brute_force_sweep": (".sweep", "brute_force_sweep"),
    "cao_embedding": (".timeseries", "cao_embedding"),
    "ClassicDecay": (".fitting", "ClassicDecay"),
    "classify_multipliers": (".periodic", "classify_multipliers"),
    "compare_decay_analyses": (".fitting", "compare_decay_analyses"),
    "ContinuationOptions": (".continuation", "ContinuationOptions"),
    "continue_branch": (".continuation", "continue_branch"),
    "continue_curve": (".continuation", "continue_curve"),
    "correlation_sum": (".timeseries", "correlation_sum"),
    "CorrelationSum": (".timeseries", "CorrelationSum"),
    "Criticality": (".continuation", "Criticality"),
    "data_lyapunov_spectrum": (".timeseries", "data_lyapunov_spectrum"),
    "DataLyapunovSpectrum": (".timeseries", "DataLyapunovSpectrum"),
    "decay_record": (".fitting", "decay_record"),
    "DecayComparison": (".fitting", "DecayComparison"),
    "DecayFit": (".fitting", "DecayFit"),
    "DecayFitOptions": (".fitting", "DecayFitOptions"),
    "DecayRecord": (".fitting", "DecayRecord"),
    "DecayWindow": (".fitting", "DecayWindow"),
    "default_box_params": (".models", "default_box_params"),
    "default_params": (".models", "default_params"),
    "enable_compilation_cache": (".compilation_cache", "enable_compilation_cache"),
    "default_roll_params": (".models", "default_roll_params"),
    "delay_embed": (".timeseries", "delay_embed"),
    "DelayedLogistic": (".models", "DelayedLogistic"),
    "dimensional_damping": (".fitting", "dimensional_damping"),
    "DimensionalDamping": (".fitting", "DimensionalDamping"),
    "divergence_exponent": (".timeseries", "divergence_exponent"),
    "Duffing": (".models", "Duffing"),
    "DuffingParams": (".models", "DuffingParams"),
    "EndReason": (".fitting", "EndReason"),
    "Equilibrium": (".models", "Equilibrium"),
    "equivalent_damping": (".fitting", "equivalent_damping"),
    "false_nearest_neighbours": (".timeseries", "false_nearest_neighbours"),
    "find_fixed_point": (".periodic", "find_fixed_point"),
    "find_periodic_orbit": (".periodic", "find_periodic_orbit"),
    "fit_decay": (".fitting", "fit_decay"),
    "fit_rbf": (".rbf", "fit_rbf"),
    "compare_spectra": (".rbf", "compare_spectra"),
    "FixedPointType": (".periodic", "FixedPointType"),
    "FloodedShip": (".models", "FloodedShip"),
    "FloodedShipLagrangian": (".models", "FloodedShipLagrangian"),
    "FloodedShipParams": (".models", "FloodedShipParams"),
    "FloodjaxError": (".status", "FloodjaxError"),
    "FloodjaxWarning": (".status", "FloodjaxWarning"),
    "floquet_multipliers": (".periodic", "floquet_multipliers"),
    "ForcingTable": (".lyapunov", "ForcingTable"),
    "free_run": (".rbf", "free_run"),
    "get_model": (".models", "get_model"),
    "half_period_map": (".continuation", "half_period_map"),
    "Henon": (".models", "Henon"),
    "HenonParams": (".models", "HenonParams"),
    "IntegratorOptions": (".flow", "IntegratorOptions"),
    "judd_dimension": (".timeseries", "judd_dimension"),
    "JuddDimension": (".timeseries", "JuddDimension"),
    "kaplan_yorke_dimension": (".lyapunov", "kaplan_yorke_dimension"),
    "lagrangian_energy": (".models", "lagrangian_energy"),
    "lagrangian_vector_field": (".models", "lagrangian_vector_field"),
    "LeastSquaresSolution": (".solvers", "LeastSquaresSolution"),
    "levenberg_marquardt": (".solvers", "levenberg_marquardt"),
    "LevenbergMarquardtOptions": (".solvers", "LevenbergMarquardtOptions"),
    "LinearOscillator": (".models", "LinearOscillator"),
    "LinearOscillatorParams": (".models", "LinearOscillatorParams"),
    "load_network": (".rbf", "load_network"),
    "load_result": (".continuation", "load_result"),
    "load_scan": (".scan", "load_scan"),
    "local_slopes": (".timeseries", "local_slopes"),
    "Logistic": (".models", "Logistic"),
    "LogisticParams": (".models", "LogisticParams"),
    "Lorenz": (".models", "Lorenz"),
    "LorenzParams": (".models", "LorenzParams"),
    "lyapunov_spectrum": (".lyapunov", "lyapunov_spectrum"),
    "LyapunovOptions": (".lyapunov", "LyapunovOptions"),
    "LyapunovSpectrum": (".lyapunov", "LyapunovSpectrum"),
    "make_map": (".poincare", "make_map"),
    "map_and_jacobian": (".poincare", "map_and_jacobian"),
    "map_lyapunov_spectrum": (".lyapunov", "map_lyapunov_spectrum"),
    "map_system": (".continuation", "map_system"),
    "MapLyapunovOptions": (".lyapunov", "MapLyapunovOptions"),
    "MapResult": (".poincare", "MapResult"),
    "mass_matrix": (".models", "mass_matrix"),
    "model_spectrum": (".rbf", "model_spectrum"),
    "MODELS": (".models", "MODELS"),
    "param_field": (".models", "param_field"),
    "parameter_scan": (".scan", "parameter_scan"),
    "ParamInfo": (".models", "ParamInfo"),
    "PeriodicOrbit": (".periodic", "PeriodicOrbit"),
    "poincare_map": (".poincare", "poincare_map"),
    "RBFFit": (".rbf", "RBFFit"),
    "RBFNetwork": (".rbf", "RBFNetwork"),
    "SpectrumComparison": (".rbf", "SpectrumComparison"),
    "read_decay_record": (".fitting", "read_decay_record"),
    "read_series": (".timeseries", "read_series"),
    "RollModel": (".models", "RollModel"),
    "RollParams": (".models", "RollParams"),
    "rrmse_curve": (".rbf", "rrmse_curve"),
    "save_network": (".rbf", "save_network"),
    "ScanResult": (".scan", "ScanResult"),
    "Series": (".timeseries", "Series"),
    "series": (".timeseries", "series"),
    "ShipData": (".fitting", "ShipData"),
    "simulate": (".flow", "simulate"),
    "simulate_decay": (".fitting", "simulate_decay"),
    "SpecialPoint": (".continuation", "SpecialPoint"),
    "static_equilibria": (".models", "static_equilibria"),
    "Status": (".status", "Status"),
    "status_message": (".status", "status_message"),
    "stroboscopic_samples": (".poincare", "stroboscopic_samples"),
    "suggest_lag": (".timeseries", "suggest_lag"),
    "sweep_lyapunov": (".sweep", "sweep_lyapunov"),
    "SweepDirection": (".sweep", "SweepDirection"),
    "SweepOptions": (".sweep", "SweepOptions"),
    "SweepResult": (".sweep", "SweepResult"),
    "switch_branch_point": (".continuation", "switch_branch_point"),
    "switch_period_doubling": (".continuation", "switch_period_doubling"),
    "synthetic_decay_record": (".fitting", "synthetic_decay_record"),
    "synthetic_tank_record": (".timeseries", "synthetic_tank_record"),
    "takens_theiler": (".timeseries", "takens_theiler"),
    "Trajectory": (".flow", "Trajectory"),
    "ValidityCheck": (".models", "ValidityCheck"),
    "ValidityRange": (".models", "ValidityRange"),
}

__all__ = sorted(_EXPORTS) + ["__version__"]


def __getattr__(name):
    try:
        mod, attr = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'floodjax' has no attribute {name!r}") from None
    if "jax" in _sys.modules and not _sys.modules["jax"].config.jax_enable_x64:
        _sys.modules["jax"].config.update("jax_enable_x64", True)
    value = getattr(_importlib.import_module(mod, __name__), attr)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))


if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs
    from .continuation import BifurcationCurve, BifurcationKind, BifurcationSet, Branch, ContinuationOptions, Criticality, SpecialPoint, bifurcation_set, continue_branch, continue_curve, half_period_map, load_result, map_system, switch_branch_point, switch_period_doubling
    from .fitting import ClassicDecay, DecayComparison, DecayFit, DecayRecord, analyse_decay, compare_decay_analyses, decay_record, fit_decay, read_decay_record, simulate_decay, synthetic_decay_record
    from .flow import IntegratorOptions, Trajectory, simulate
    from .lyapunov import (ForcingTable, LyapunovOptions, LyapunovSpectrum, MapLyapunovOptions, kaplan_yorke_dimension,
                           lyapunov_spectrum, map_lyapunov_spectrum)
    from .models import AbstractFlowModel, AbstractMapModel, AbstractParams, Bound, BoxShip, BoxShipParams, DelayedLogistic, Duffing, DuffingParams, Equilibrium, FloodedShip, FloodedShipLagrangian, FloodedShipParams, Henon, HenonParams, LinearOscillator, LinearOscillatorParams, Logistic, LogisticParams, Lorenz, LorenzParams, MODELS, ParamInfo, RollModel, RollParams, ValidityCheck, ValidityRange, default_box_params, default_params, default_roll_params, get_model, lagrangian_energy, lagrangian_vector_field, mass_matrix, param_field, static_equilibria
    from .periodic import FixedPointType, PeriodicOrbit, classify_multipliers, find_fixed_point, find_periodic_orbit, floquet_multipliers
    from .poincare import MapResult, make_map, map_and_jacobian, poincare_map, stroboscopic_samples
    from .scan import ScanResult, load_scan, parameter_scan
    from .status import FloodjaxError, FloodjaxWarning, Status, status_message
    from .sweep import SweepDirection, SweepOptions, SweepResult, brute_force_sweep, sweep_lyapunov
    from .fitting import DecayFitOptions, DecayWindow, DimensionalDamping, EndReason, ShipData, dimensional_damping, equivalent_damping
    from .solvers import LeastSquaresSolution, LevenbergMarquardtOptions, levenberg_marquardt
    from .timeseries import CorrelationSum, DataLyapunovSpectrum, JuddDimension, Series, cao_embedding, correlation_sum, data_lyapunov_spectrum, delay_embed, divergence_exponent, false_nearest_neighbours, judd_dimension, local_slopes, read_series, series, suggest_lag, synthetic_tank_record, takens_theiler
    from .rbf import RBFFit, RBFNetwork, fit_rbf, free_run, load_network, model_spectrum, rrmse_curve, save_network
