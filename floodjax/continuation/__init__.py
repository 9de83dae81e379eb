"""Numerical continuation of period-N solutions of maps and forced flows (see
docs/continuation.md): one-parameter branches, codimension-one bifurcations (G, I, H,
branch points), branch switching, two-parameter curves and codimension-two points, and
the extended systems behind them as pure functions (:mod:`.extended`).

Files: ``system`` (the map continued), ``extended`` (the pure extended systems),
``programs`` (their compiled Newton steps), ``problem`` (one run's frozen settings and
input checks), ``driver`` (the step-size loop), ``branch`` (one-parameter driver),
``locate`` (special points on a branch), ``switching`` (branch switching), ``curves``
(two-parameter curves and codimension-two points), ``bifset`` (whole parameter planes),
``results`` (result objects and files), ``kinds``, ``options``.
"""

from . import extended
from .bifset import Seed, bifurcation_set
from .branch import continue_branch
from .curves import continue_curve, criticality_along, fold_curve_from_gpd
from .kinds import BifurcationKind, Criticality
from .options import ContinuationOptions
from ..compilation_cache import enable_compilation_cache
from .results import BifurcationCurve, BifurcationSet, Branch, SpecialPoint, load_result
from .switching import switch, switch_branch_point, switch_period_doubling
from .system import (
    DEFAULT_STEPS_PER_PERIOD,
    MapSystem,
    check_half_period_symmetry,
    default_integrator,
    half_period_map,
    iterate_map,
    map_system,
)

__all__ = [
    "BifurcationCurve",
    "BifurcationKind",
    "BifurcationSet",
    "Branch",
    "ContinuationOptions",
    "Criticality",
    "DEFAULT_STEPS_PER_PERIOD",
    "MapSystem",
    "Seed",
    "SpecialPoint",
    "bifurcation_set",
    "check_half_period_symmetry",
    "continue_branch",
    "continue_curve",
    "criticality_along",
    "default_integrator",
    "enable_compilation_cache",
    "extended",
    "fold_curve_from_gpd",
    "half_period_map",
    "iterate_map",
    "load_result",
    "map_system",
    "switch",
    "switch_branch_point",
    "switch_period_doubling",
]
