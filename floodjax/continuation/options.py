"""Settings of the continuation engine (immutable, checked on construction)."""

from __future__ import annotations

import math

import equinox as eqx


def _positive(name, v):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
        raise ValueError(f"{name} must be a positive finite number, got {v!r}")


def _int_at_least(name, v, lo):
    if isinstance(v, bool) or not isinstance(v, int) or v < lo:
        raise ValueError(f"{name} must be an integer >= {lo}, got {v!r}")


class ContinuationOptions(eqx.Module):
    """Settings of the pseudo-arclength predictor–corrector and of the detection of
    special points (all keyword arguments; checked in ``__check_init__``).

    **Step size** (in the Euclidean norm of the unknowns (state, parameter(s)); states in
    model units, i.e. radians and rad/s for the flooded ship):

    - `ds`: the first step (default 0.01); `ds_min` (1e-6): the corrector failing at this
      step ends the run with ``Status.STEP_SIZE_TOO_SMALL``; `ds_max` (0.05).
    - `step_increase` (1.5) after a corrector that converged in at most `fast_iterations`
      (6) iterations (chord iterations and the final evaluation included); `step_decrease` (0.5) after a failed one.
    - `max_turn_deg` (30): a step whose tangent turns by more than this is rejected and
      retried with a smaller step (guards against jumping to another branch).

    **Corrector**: `tol` (1e-11): converged when the max-norm of the residual
    (T^N(u) − u and the bifurcation condition) is below it; `max_iter` (20) iterations
    per step. `chord` (True): iterate with the Jacobian of the previous point (Newton–
    chord: a map evaluation per iteration), then evaluate the Jacobian once at the
    converged point; falls back to full Newton when the contraction is poor.

    **Budget and detection**: `max_points` (500) per direction; `max_norm` (1e6): a branch
    whose state leaves max|u| <= max_norm ends there (``REACHED_BOUND``); `detect` (True) test
    functions for G, I, H and branch points; `locate` (True) special points by Newton on
    the extended systems (codimension one) or by the secant method on the test function
    along the curve (codimension two and branch points), to `locate_tol` (1e-10) in the
    parameters; `normal_forms` (True): criticality coefficients by autodiff (third
    derivatives of T^N) at located period-doubling and Neimark–Sacker points and along
    period-doubling curves (for the generalized period doubling); `detect_chenciner`
    (False): also along Neimark–Sacker curves (four third-derivative evaluations per
    point, to find Chenciner points where d changes sign).
    """

    ds: float = 0.01
    ds_min: float = 1e-6
    ds_max: float = 0.05
    step_increase: float = 1.5
    step_decrease: float = 0.5
    fast_iterations: int = 6
    max_turn_deg: float = 30.0
    tol: float = 1e-11
    max_iter: int = 20
    chord: bool = True
    max_points: int = 500
    max_norm: float = 1e6
    detect: bool = True
    locate: bool = True
    locate_tol: float = 1e-10
    locate_max_iter: int = 40
    normal_forms: bool = True
    detect_chenciner: bool = False

    def __check_init__(self):
        for name in ("ds", "ds_min", "ds_max", "tol", "locate_tol", "max_turn_deg", "max_norm"):
            _positive(name, getattr(self, name))
        for name in ("tol", "locate_tol"):  # a tolerance of 1 or more accepts any point: garbage "converged"
            if not getattr(self, name) < 1:
                raise ValueError(f"{name} must be < 1, got {getattr(self, name)!r}")
        if not (self.ds_min <= self.ds <= self.ds_max):
            raise ValueError(
                f"need ds_min <= ds <= ds_max, got ds_min={self.ds_min!r}, ds={self.ds!r}, ds_max={self.ds_max!r}"
            )
        if not (isinstance(self.step_increase, (int, float)) and 1.0 <= self.step_increase < math.inf):
            raise ValueError(f"step_increase must be a finite number >= 1, got {self.step_increase!r}")
        if not (isinstance(self.step_decrease, (int, float)) and 0.0 < self.step_decrease < 1.0):
            raise ValueError(f"step_decrease must be in (0, 1), got {self.step_decrease!r}")
        if not self.max_turn_deg < 180.0:
            raise ValueError(f"max_turn_deg must be in (0, 180), got {self.max_turn_deg!r}")
        _int_at_least("fast_iterations", self.fast_iterations, 1)
        _int_at_least("max_iter", self.max_iter, 1)
        _int_at_least("max_points", self.max_points, 1)
        _int_at_least("locate_max_iter", self.locate_max_iter, 1)
        for name in ("chord", "detect", "locate", "normal_forms", "detect_chenciner"):
            if not isinstance(getattr(self, name), bool):
                raise TypeError(f"{name} must be True or False, got {getattr(self, name)!r}")

    def replace(self, **changes) -> "ContinuationOptions":
        import dataclasses

        return dataclasses.replace(self, **changes)
