"""Differentiable bifurcation points and the calibration of model parameters to reported
bifurcation values (see docs/calibration.md).

- :mod:`~floodjax.calibration.values`: a located bifurcation point as a differentiable
  function of the parameters (:func:`fold_value`, :func:`neimark_sacker_value`, ...; the
  machinery is :mod:`floodjax.continuation.implicit`);
- :mod:`~floodjax.calibration.targets`: what can be asked for (bifurcation values,
  equilibria, curve tips, multipliers and Lyapunov exponents of periodic orbits);
- :mod:`~floodjax.calibration.calibrate`: :func:`calibrate` (Levenberg–Marquardt over
  re-located targets, multi-start, bounds, constraints, sensitivity and uncertainty);
- :mod:`~floodjax.calibration.sensitivity`: :func:`sensitivities` (Jacobian and
  elasticities with respect to every parameter);
- :mod:`~floodjax.calibration.files`: target files in TOML (``floodjax calibrate``);
- :mod:`~floodjax.calibration.paper`: the calibration of the flooded ship to the paper.
"""

from .calibrate import CalibrationOptions, CalibrationResult, Constraint, FreeParameter, StartResult, calibrate
from .files import CalibrationSpec, load_calibration, spec_from_dict
from .sensitivity import Sensitivity, sensitivities
from .targets import (
    AbstractTarget,
    BifurcationTarget,
    CurveTipTarget,
    EquilibriumTarget,
    MultiplierTarget,
    TargetNotFound,
)
from .values import (
    bifurcation_value,
    branch_point_value,
    fold_value,
    locate_point,
    neimark_sacker_value,
    period_doubling_value,
)

__all__ = [
    "AbstractTarget",
    "BifurcationTarget",
    "CalibrationOptions",
    "CalibrationResult",
    "CalibrationSpec",
    "Constraint",
    "CurveTipTarget",
    "EquilibriumTarget",
    "FreeParameter",
    "MultiplierTarget",
    "Sensitivity",
    "StartResult",
    "TargetNotFound",
    "bifurcation_value",
    "branch_point_value",
    "calibrate",
    "fold_value",
    "load_calibration",
    "locate_point",
    "neimark_sacker_value",
    "period_doubling_value",
    "sensitivities",
    "spec_from_dict",
]
