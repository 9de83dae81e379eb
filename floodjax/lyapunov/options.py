"""Settings of Lyapunov-spectrum computations: :class:`LyapunovOptions` (flows),
:class:`MapLyapunovOptions` (maps) and :class:`ForcingTable` (how a fixed-step kernel
evaluates the time-dependent part of a forced vector field)."""

from __future__ import annotations

import dataclasses
import enum
import math
import warnings
from typing import Optional

import diffrax
import equinox as eqx
import numpy as np

from ..flow import MAX_ABS_T0, explicit_tableau

__all__ = ["ForcingTable", "LyapunovOptions", "MapLyapunovOptions", "history_blocks"]


class ForcingTable(enum.Enum):
    """How the lane integrator evaluates the time-dependent part of a forced vector field.

    With fixed steps tied to the forcing period every period has the same stage phases,
    so the u-independent, time-dependent terms (the wave moment of the flooded ship) can
    be tabulated once per phase of the step grid and read in every stage of every period
    (the same arithmetic, reordered; measured 2× faster transients on the flooded ship).

    - ``MODEL`` (default): tabulate what the model declares with its forcing hook
      (:meth:`~floodjax.models.base.AbstractFlowModel.forcing`); a model that declares
      none is integrated untabulated.
    - ``JAXPR``: tabulate what a dependence analysis of the vector field's jaxpr finds
      (:func:`floodjax.lyapunov.timesplit.split_time_dependence`), for models without
      the hook. Fails with a ``ValueError`` naming the model if the analysis fails or
      finds nothing to tabulate.
    - ``NONE``: evaluate the vector field as it is in every stage.
    """

    MODEL = "model"
    JAXPR = "jaxpr"
    NONE = "none"


def check_ints(obj, limits) -> None:
    """``ValueError`` naming the first field of `obj` that is not an integer at least its
    bound; `limits` is a sequence of (field name, lower bound)."""
    for name, low in limits:
        v = getattr(obj, name)
        if not (isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v >= low):
            raise ValueError(f"{name} must be an integer >= {low}, got {v!r}")


def check_explicit_solver(solver) -> None:
    """``TypeError`` unless `solver` is an explicit diffrax Runge–Kutta solver (the lane
    integrator needs its Butcher tableau)."""
    if explicit_tableau(solver) is None:
        raise TypeError(
            f"solver must be an explicit diffrax Runge–Kutta solver (e.g. diffrax.Dopri8(), "
            f"diffrax.Tsit5()), got {type(solver).__name__}"
        )


def _check_positive(obj, name: str, *, finite: bool = True) -> None:
    v = getattr(obj, name)
    if not (isinstance(v, (int, float, np.floating, np.integer)) and not isinstance(v, bool)
            and (math.isfinite(v) or (not finite and v == math.inf)) and v > 0):
        raise ValueError(f"{name} must be a positive {'finite ' if finite else ''}number, got {v!r}")


def history_blocks(n_average: int, history_points: int) -> tuple[int, int, int]:
    """The checkpoint layout of the running averages: ``(H, L, rem)`` with H checkpoints
    every L periods (iterations) after the first ``rem``, H·L + rem = n_average."""
    H = min(history_points, n_average)
    L = n_average // H
    return H, L, n_average - H * L


class LyapunovOptions(eqx.Module):
    """Settings of a Lyapunov-spectrum computation of a flow (immutable; checked on
    construction).

    **Fields**

    - `n_transient`: periods (autonomous flows: intervals) integrated and discarded
      before the tangent starts (state only).
    - `n_align`: periods of tangent integration with re-orthonormalisation but without
      averaging, so the basis aligns with the Lyapunov vectors (default 10).
    - `n_average`: periods averaged.
    - `steps_per_period`: fixed Runge–Kutta steps per period (per `interval`).
    - `solver`: an explicit diffrax Runge–Kutta solver whose tableau is used
      (default ``diffrax.Dopri8()``: 13 evaluations per step; at 10 steps per period its
      error per period on the flooded ship is ~3e-7, below that of classical RK4 at 100
      steps per period, ~2e-6, with a third of the evaluations).
    - `interval`: re-orthonormalisation interval of an autonomous flow, in its time
      unit (ignored for forced flows, whose interval is the forcing period 2π/Ω).
    - `n_exponents`: how many exponents (``None``: all, i.e. the state dimension).
    - `t0`: phase of the section [s]: periods run from t0 + m·2π/Ω. Passed to the
      compiled kernel as an array: a new value does not recompile.
    - `history_points`: number of checkpoints of the running averages.
    - `divergence`: also integrate ∫ div F dt along the averaging window, so the result
      carries the time-averaged divergence (equal to the sum of all exponents).
    - `max_abs_state`: a lane whose state exceeds this in absolute value is counted as
      blown up (NaN, ``Status.NONFINITE``).
    - `forcing_table`: a :class:`ForcingTable`, how the time-dependent part of a forced
      vector field is evaluated (default ``ForcingTable.MODEL``: the model's forcing
      hook, tabulated once per phase of the step grid).
    - `tabulate_forcing`: deprecated (``DeprecationWarning``): ``False`` means
      ``forcing_table=ForcingTable.NONE``, ``True`` the default.
    """

    n_transient: int = 200
    n_average: int = 500
    n_align: int = 10
    steps_per_period: int = 10
    solver: diffrax.AbstractSolver = diffrax.Dopri8()
    interval: float = 1.0
    n_exponents: Optional[int] = None
    t0: float = 0.0
    history_points: int = 50
    divergence: bool = False
    max_abs_state: float = 1e6
    forcing_table: ForcingTable = ForcingTable.MODEL
    tabulate_forcing: Optional[bool] = None

    def __post_init__(self):
        if self.tabulate_forcing is not None:
            warnings.warn(
                "LyapunovOptions(tabulate_forcing=...) is deprecated: use "
                "forcing_table=ForcingTable.NONE (False) or ForcingTable.MODEL (True)",
                DeprecationWarning,
                stacklevel=3,
            )
            if not isinstance(self.tabulate_forcing, bool):
                raise TypeError(f"tabulate_forcing must be True or False, got {self.tabulate_forcing!r}")
            self.forcing_table = ForcingTable.MODEL if self.tabulate_forcing else ForcingTable.NONE
            self.tabulate_forcing = None

    def __check_init__(self):
        check_ints(self, (("n_transient", 0), ("n_align", 0), ("n_average", 1), ("steps_per_period", 1),
                          ("history_points", 1)))
        if self.n_exponents is not None:
            check_ints(self, (("n_exponents", 1),))
        check_explicit_solver(self.solver)
        _check_positive(self, "interval")
        _check_positive(self, "max_abs_state")
        if not (isinstance(self.t0, (int, float, np.floating, np.integer)) and not isinstance(self.t0, bool)
                and math.isfinite(self.t0) and abs(self.t0) <= MAX_ABS_T0):
            raise ValueError(f"t0 must be a finite number with |t0| <= {MAX_ABS_T0:g} s, got {self.t0!r}")
        if not isinstance(self.divergence, bool):
            raise TypeError(f"divergence must be True or False, got {self.divergence!r}")
        if not isinstance(self.forcing_table, ForcingTable):
            raise TypeError(
                f"forcing_table must be a floodjax.lyapunov.ForcingTable (e.g. ForcingTable.MODEL), "
                f"got {self.forcing_table!r}"
            )

    def replace(self, **changes) -> "LyapunovOptions":
        """A copy with some fields changed (checked again)."""
        return dataclasses.replace(self, **changes)

    @property
    def n_periods(self) -> int:
        """Total periods integrated: transient + alignment + averaging."""
        return self.n_transient + self.n_align + self.n_average


class MapLyapunovOptions(eqx.Module):
    """Settings of a Lyapunov-spectrum computation of a map (immutable; checked on
    construction).

    **Fields**

    - `n_transient`: iterations discarded (default 1000).
    - `n_align`: iterations of basis alignment without averaging (default 20).
    - `n_average`: iterations averaged (default 10 000).
    - `n_exponents`: how many exponents (``None``: all).
    - `history_points`: checkpoints of the running averages (default 50).
    - `max_abs_state`: a state beyond this in absolute value counts as escaped (NaN,
      ``Status.NONFINITE``; default 1e12; ``math.inf`` for no bound).
    """

    n_transient: int = 1000
    n_align: int = 20
    n_average: int = 10_000
    n_exponents: Optional[int] = None
    history_points: int = 50
    max_abs_state: float = 1e12

    def __check_init__(self):
        check_ints(self, (("n_transient", 0), ("n_align", 0), ("n_average", 1), ("history_points", 1)))
        if self.n_exponents is not None:
            check_ints(self, (("n_exponents", 1),))
        _check_positive(self, "max_abs_state", finite=False)

    def replace(self, **changes) -> "MapLyapunovOptions":
        """A copy with some fields changed (checked again)."""
        return dataclasses.replace(self, **changes)

    @property
    def n_iterations(self) -> int:
        """Total iterations: transient + alignment + averaging."""
        return self.n_transient + self.n_align + self.n_average
