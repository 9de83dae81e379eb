"""Options of the decay fit: which part of each record (:class:`DecayWindow`) and how to
fit (:class:`DecayFitOptions`), with enumerations instead of strings.

Both are immutable ``equinox.Module`` objects checked on construction (a wrong value
raises ``ValueError``/``TypeError`` naming it, before anything is compiled). Strings are
accepted where an enumeration is expected (``integrator="adaptive"``) and converted.
"""

from __future__ import annotations

import enum
import math
import sys
from typing import TYPE_CHECKING, Optional

import equinox as eqx

from ..solvers.least_squares import LevenbergMarquardtOptions

if TYPE_CHECKING:  # diffrax is imported where a solve needs it (about 0.4 s of every command)
    import diffrax


class Integrator(str, enum.Enum):
    """How the decay is simulated inside the fit."""

    #: floodjax's fused explicit Runge–Kutta steps tied to the sampling grid (default)
    FIXED = "fixed"
    #: ``diffrax.diffeqsolve`` with a PID controller and ``SaveAt(ts=...)``
    ADAPTIVE = "adaptive"


class Optimizer(str, enum.Enum):
    """Which Levenberg–Marquardt implementation minimises the misfit."""

    #: :func:`floodjax.solvers.levenberg_marquardt` (default; see its module docstring)
    FLOODJAX = "floodjax"
    #: ``optimistix.LevenbergMarquardt`` with ``jac="fwd"``
    OPTIMISTIX = "optimistix"


class DriftFit(str, enum.Enum):
    """Whether a linear drift of each roll sensor is fitted."""

    #: where the classic analysis finds a significant drift of the mean line (roll model)
    AUTO = "auto"
    YES = "yes"
    NO = "no"


class Uncertainty(str, enum.Enum):
    """Which standard errors of a fit to propagate (docs/decay.md: which to quote)."""

    #: s²(JᵀJ)⁻¹: independent residuals (optimistic with model error)
    INDEPENDENT = "independent"
    #: inflated for AR(1)-correlated residuals
    AR1 = "ar1"
    #: block bootstrap over roll cycles (includes model error varying between cycles)
    BOOTSTRAP = "bootstrap"


def _as_enum(cls, value, name):
    if isinstance(value, cls):
        return value
    if value is True and cls is DriftFit:
        return DriftFit.YES
    if value is False and cls is DriftFit:
        return DriftFit.NO
    try:
        return cls(value)
    except ValueError:
        raise ValueError(f"{name} must be one of {[m.value for m in cls]}, got {value!r}") from None


def _angle_deg(v, name):
    if v is not None and not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and 0 < v < 90):
        raise ValueError(f"{name} must be an angle in (0, 90) degrees or None, got {v!r}")


class DecayWindow(eqx.Module):
    """Which part of one record is analysed and fitted (immutable; checked on
    construction). The fields are those of :func:`~floodjax.fitting.analyse_decay`.

    **Fields**

    - `release`: release time [s] (``None``: detected).
    - `skip_half_cycles`: ``"auto"`` (one after a pushed release) or an integer ≥ 0.
    - `t_end`: end of the analysed part [s] (``None``: where the free decay ends).
    - `phi_min_deg`, `phi_max_deg`: the amplitude window [deg] (e.g. 3.5 and 15): start
      at the first extremum at most `phi_max_deg`, end at the first below `phi_min_deg`.
    - `detect_end`: stop where the free decay ends (speed drop, change of mean line,
      period or damping; default True).
    - `check_plausibility`: refuse records with implausible units (default True).
    """

    release: Optional[float] = None
    skip_half_cycles: int | str = "auto"
    t_end: Optional[float] = None
    phi_min_deg: Optional[float] = None
    phi_max_deg: Optional[float] = None
    detect_end: bool = True
    check_plausibility: bool = True

    def __check_init__(self):
        for name in ("release", "t_end"):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)):
                raise ValueError(f"{name} must be a finite time in seconds or None, got {v!r}")
        s = self.skip_half_cycles
        if not (s == "auto" or (isinstance(s, int) and not isinstance(s, bool) and s >= 0)):
            raise ValueError(f"skip_half_cycles must be 'auto' or an integer >= 0, got {s!r}")
        _angle_deg(self.phi_min_deg, "phi_min_deg")
        _angle_deg(self.phi_max_deg, "phi_max_deg")
        if self.phi_min_deg is not None and self.phi_max_deg is not None and not self.phi_min_deg < self.phi_max_deg:
            raise ValueError(f"phi_min_deg ({self.phi_min_deg}) must be below phi_max_deg ({self.phi_max_deg})")
        for name in ("detect_end", "check_plausibility"):
            if not isinstance(getattr(self, name), bool):
                raise TypeError(f"{name} must be True or False, got {getattr(self, name)!r}")


class DecayFitOptions(eqx.Module):
    """How :func:`~floodjax.fitting.fit_decay` fits (immutable; checked on construction).

    **Fields**

    - `integrator` (:class:`Integrator`, default ``FIXED``): fused Runge–Kutta steps tied
      to the sampling (tableau of `solver`, default Dopri5; `n_sub` sub-steps per sample,
      default from the linearised eigenvalues), or ``ADAPTIVE`` (diffrax PID at
      `rtol`/`atol`, `solver` default Dopri5, ``ForwardMode``).
    - `solver`: a diffrax solver (``None``: Dopri5).
    - `n_sub`: sub-steps per sample for the fixed-step integrator: an integer, one per
      record, or ``None`` (chosen so |λ|max·h ≤ 0.2).
    - `rtol`, `atol`: tolerances of the adaptive integrator.
    - `lm`: :class:`~floodjax.solvers.LevenbergMarquardtOptions` (step tolerance
      `rtol` on the scaled unknowns, budget `max_steps`).
    - `optimizer` (:class:`Optimizer`, default ``FLOODJAX``).
    - `fit_release`: state names fitted at release for every record (``None``: φ, φ̇,
      plus θ, θ̇ where θ is measured or the fit starts after a pushed release).
    - `fit_drift` (:class:`DriftFit`, default ``AUTO``).
    - `reweight`: with more than one channel, refit once with each channel weighted by
      its residual rms (default True).
    - `max_rel_se`, `max_collinearity`: identifiability thresholds (relative standard
      error 0.5, collinearity index 30; Brun et al. 2001).
    - `multistart`: further starts tried when the first fit is poor (it failed, its
      residual rms exceeds 5 noise levels and 5 % of the release amplitude, or the
      simulated record settles at another equilibrium than the measured one); 0: none.
      Default 6.
    - `refine_integration`: when the fixed-step integration error exceeds 1 % of the
      residual level, double `n_sub` and refit (up to three times; default True).
    - `bootstrap`: replicates of the block bootstrap over roll cycles (default 2000; 0:
      none), `seed` its random seed.
    """

    integrator: Integrator = eqx.field(default=Integrator.FIXED, converter=lambda v: _as_enum(Integrator, v, "integrator"))
    solver: Optional[diffrax.AbstractSolver] = None
    n_sub: Optional[int | tuple] = None
    rtol: float = 1e-9
    atol: float = 1e-11
    lm: LevenbergMarquardtOptions = LevenbergMarquardtOptions()
    optimizer: Optimizer = eqx.field(default=Optimizer.FLOODJAX, converter=lambda v: _as_enum(Optimizer, v, "optimizer"))
    fit_release: Optional[tuple] = eqx.field(default=None, converter=lambda v: v if v is None or isinstance(v, (str, tuple)) else tuple(v))
    fit_drift: DriftFit = eqx.field(default=DriftFit.AUTO, converter=lambda v: _as_enum(DriftFit, v, "fit_drift"))
    reweight: bool = True
    max_rel_se: float = 0.5
    max_collinearity: float = 30.0
    multistart: int = 6
    refine_integration: bool = True
    bootstrap: int = 2000
    seed: int = 0

    def __check_init__(self):
        dfx = sys.modules.get("diffrax")  # a diffrax solver exists only once diffrax is imported
        if self.solver is not None and not (dfx is not None and isinstance(self.solver, dfx.AbstractSolver)):
            raise TypeError(f"solver must be a diffrax solver or None, got {type(self.solver).__name__}")
        ns = self.n_sub
        items = ns if isinstance(ns, tuple) else (ns,)
        if ns is not None and not all(isinstance(k, int) and not isinstance(k, bool) and k >= 1 for k in items):
            raise ValueError(f"n_sub must be an integer >= 1, a tuple of them (one per record) or None, got {ns!r}")
        for name in ("rtol", "atol"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, (int, float)) and 0 < v < 1):
                raise ValueError(f"{name} must be a number in (0, 1), got {v!r}")
        if not isinstance(self.lm, LevenbergMarquardtOptions):
            raise TypeError(f"lm must be a LevenbergMarquardtOptions, got {type(self.lm).__name__}")
        if self.fit_release is not None and not (
            isinstance(self.fit_release, tuple) and all(isinstance(s, str) for s in self.fit_release)
        ):
            raise TypeError(f"fit_release must be a tuple of state names or None, got {self.fit_release!r}")
        if not (isinstance(self.max_rel_se, (int, float)) and self.max_rel_se > 0):
            raise ValueError(f"max_rel_se must be > 0, got {self.max_rel_se!r}")
        if not (isinstance(self.max_collinearity, (int, float)) and self.max_collinearity > 1):
            raise ValueError(f"max_collinearity must be > 1, got {self.max_collinearity!r}")
        for name in ("multistart", "bootstrap", "seed"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, int) and v >= 0):
                raise ValueError(f"{name} must be an integer >= 0, got {v!r}")
        if 0 < self.bootstrap < 50:
            raise ValueError(f"bootstrap must be 0 (none) or at least 50 replicates, got {self.bootstrap}")
        for name in ("reweight", "refine_integration"):
            if not isinstance(getattr(self, name), bool):
                raise TypeError(f"{name} must be True or False, got {getattr(self, name)!r}")
