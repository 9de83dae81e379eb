"""The continuation problem: what one run continues (map, parameters, period, options,
bounds) as one frozen object, the checks of its inputs, and the calls of its compiled
programs.

:class:`Problem` is built once per run by :func:`make_problem` and never changed; a run at
another period or with other options builds another (:meth:`Problem.derive`). The
drivers (:mod:`~floodjax.continuation.branch`, :mod:`~floodjax.continuation.curves`,
:mod:`~floodjax.continuation.switching`) pass it to every step. :func:`problem_from`
rebuilds the problem of a finished (or loaded) result, which is how switching and curve
starts continue from a :class:`~floodjax.continuation.results.Branch`.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from typing import Any, Optional

import numpy as np

from ..models.base import AbstractParams, _AbstractModel, as_real_array, params_are_concrete
from .extended import set_parameters
from .options import ContinuationOptions
from .programs import Programs, programs_for
from .system import MapSystem, ParamCodec, map_system


# ------------------------------------------------------------------------------ checks
def check_bounds(name: str, bounds, *, finite: bool = True) -> tuple:
    """``(low, high)`` as floats; ``ValueError`` naming the parameter otherwise."""
    try:
        lo, hi = (float(b) for b in bounds)
    except (TypeError, ValueError):
        raise ValueError(f"bounds for {name!r} must be a pair (low, high) of numbers, got {bounds!r}") from None
    if math.isnan(lo) or math.isnan(hi) or (finite and not (math.isfinite(lo) and math.isfinite(hi))):
        raise ValueError(f"bounds for {name!r} must be finite, got ({lo!r}, {hi!r})")
    if not lo < hi:
        raise ValueError(f"bounds for {name!r} must be in increasing order (low < high), got ({lo!r}, {hi!r})")
    return lo, hi


def parameter_bounds(bounds, names: tuple, *, where: str, required: tuple = (), finite: bool = True) -> dict:
    """Parameter bounds in floodjax's one shape, a dict ``{name: (low, high)}``.

    The former shape of one-parameter routines, a bare pair ``(low, high)`` for the single
    name in `names`, is accepted with a ``DeprecationWarning``. Every name in `required`
    must be present; keys must be parameter names in `names` (others raise
    ``ValueError``); `finite`: the bounds must be finite.
    """
    if bounds is None:
        bounds = {}
    if not isinstance(bounds, dict):
        if len(required) == 1 and isinstance(bounds, (tuple, list, np.ndarray)) and len(bounds) == 2:
            warnings.warn(
                f"{where}: bounds as a pair (low, high) is deprecated; give a dict {{{required[0]!r}: (low, high)}}",
                DeprecationWarning,
                stacklevel=3,
            )
            bounds = {required[0]: bounds}
        else:
            raise TypeError(f"{where}: bounds must be a dict {{name: (low, high)}}, got {bounds!r}")
    out = {}
    for k, v in bounds.items():
        if k not in names:
            raise ValueError(f"{where}: bounds for an unknown parameter name {k!r}; known parameters: {', '.join(names)}")
        out[k] = check_bounds(k, v, finite=finite)
    missing = [nm for nm in required if nm not in out]
    if missing:
        raise ValueError(f"{where}: give bounds for {', '.join(repr(m) for m in missing)} (a dict {{name: (low, high)}})")
    return out


def check_period(period) -> int:
    if isinstance(period, bool) or not isinstance(period, (int, np.integer)) or period < 1:
        raise ValueError(f"period must be an integer >= 1, got {period!r}")
    return int(period)


def check_direction(direction) -> tuple:
    """The directions (−1, +1) of ``"both"``, ``"forward"``, ``"backward"``."""
    dirs = {"both": (-1, 1), "forward": (1,), "backward": (-1,)}
    if direction not in dirs:
        raise ValueError(f"direction must be 'both', 'forward' or 'backward', got {direction!r}")
    return dirs[direction]


def check_options(options) -> ContinuationOptions:
    if not isinstance(options, ContinuationOptions):
        raise TypeError(f"options must be ContinuationOptions, got {type(options).__name__}")
    return options


def param_value(params, name: str) -> float:
    if isinstance(params, AbstractParams):
        return float(params.get(name))
    return float(params[name])


def replace_param(params, name: str, value: float):
    return set_parameters(params, (name,), (value,))


def validate_params(system: MapSystem, params, names=()):
    """The model's own checks of the parameters, and the symmetry of the half-period map
    (also under a change of each continued parameter)."""
    if system.model is not None and params_are_concrete(params):
        system.model.validate(params)
    if system.symmetry_check is not None:
        system.symmetry_check(params)
        for nm in names:
            v = param_value(params, nm)
            bumped = replace_param(params, nm, v + 1e-3 * (1.0 + abs(v)))
            try:
                system.symmetry_check(bumped)
            except ValueError:
                raise ValueError(
                    f"continuing {nm!r} breaks the symmetry of the half-period map; use the full "
                    "stroboscopic map (symmetric=False) for this parameter"
                ) from None


def check_state(u0, n) -> np.ndarray:
    u = as_real_array(u0, "u0")
    if u.shape != (n,):
        raise ValueError(f"u0 must be a state vector of shape ({n},), got shape {u.shape}")
    if not np.all(np.isfinite(u)):
        raise ValueError(f"u0 must be finite, got {u.tolist()}")
    return u


def rebuild_params(system: MapSystem, base_params: dict, params=None):
    """The parameter pytree of a result: `params` if given, else `base_params` as the
    model's own parameter class (a system built from a model) or as a dict (a map
    function)."""
    if params is not None:
        return params
    model = system.model
    if isinstance(model, _AbstractModel):
        return model.default_params().replace(**base_params)
    return dict(base_params)


# ------------------------------------------------------------------------------ problem
@dataclasses.dataclass(frozen=True, eq=False)
class Problem:
    """Everything the steps of one continuation run share (frozen; build with
    :func:`make_problem`).

    **Fields**: `system` (the map), `params` (the parameter pytree at the start),
    `codec` (the flat parameter vector of the compiled programs), `prog` (the compiled
    programs of this map), `n` (states), `pvec` (the parameter values as the programs'
    flat float64 vector), `period` (N, base-map iterates), `options`, `idx2` (the index
    of the second parameter whose extended-system program locates the special points, or
    ``codec.dummy``), `bounds` ({name: (low, high)}) and the corrector settings as NumPy
    scalars (so that the compiled programs never see a new Python value).
    """

    system: MapSystem
    params: Any
    codec: ParamCodec
    prog: Programs
    n: int
    pvec: np.ndarray
    period: int
    options: ContinuationOptions
    idx2: int
    bounds: dict
    N: np.int32
    tol: np.float64
    max_iter: np.int32
    xtol_inf: np.float64

    def derive(self, *, period: Optional[int] = None, options: Optional[ContinuationOptions] = None,
               bounds: Optional[dict] = None) -> "Problem":
        """The same problem at another period, with other options or bounds."""
        return make_problem(
            self.system, self.params, self.period if period is None else period,
            self.options if options is None else options, idx2=self.idx2,
            bounds=self.bounds if bounds is None else bounds, codec=self.codec,
        )

    def index(self, name: str) -> int:
        return self.codec.index(name)

    def branch_step(self, idx, z_guess, r, r_target, t_ref, Jprev, use_chord, N=None):
        n = self.n
        if Jprev is None:
            Jprev = _zeros((n, n + 1))
            use_chord = False
        return self.prog.branch_step(
            int(idx),
            np.asarray(z_guess, np.float64),
            np.asarray(r, np.float64),
            np.float64(r_target),
            np.asarray(t_ref, np.float64),
            np.asarray(Jprev, np.float64),
            np.bool_(use_chord),
            self.pvec,
            self.N if N is None else np.int32(N),
            self.tol,
            self.max_iter,
            self.xtol_inf,
        )

    def ext_step(
        self, kind, idx1, idx2, z_guess, r, r_target, t_ref, Jprev, use_chord, b, c, *, max_iter=None, tol=None, xtol=None,
        normal_form=True,
    ):
        n = self.n
        if Jprev is None:
            Jprev = _zeros((n + 2, n + 3))
            use_chord = False
        return self.prog.ext_step(
            int(idx1),
            int(idx2),
            np.asarray(z_guess, np.float64),
            np.asarray(r, np.float64),
            np.float64(r_target),
            np.asarray(t_ref, np.float64),
            np.asarray(Jprev, np.float64),
            np.bool_(use_chord),
            np.asarray(b, np.complex128),
            np.asarray(c, np.complex128),
            np.int32(kind),
            self.pvec,
            self.N,
            self.tol if tol is None else np.float64(tol),
            self.max_iter if max_iter is None else np.int32(max_iter),
            self.xtol_inf if xtol is None else np.float64(xtol),
            np.bool_(self.options.normal_forms and normal_form),
        )

    def pvec_at(self, idx1, q1, idx2=None, q2=None) -> np.ndarray:
        """The flat parameter vector with parameter idx1 (and idx2) set."""
        pv = self.pvec.copy()
        pv[idx1] = q1
        if idx2 is not None:
            pv[idx2] = q2
        return pv


def make_problem(system, params, period, options, *, idx2=None, bounds=None, codec=None) -> Problem:
    """A :class:`Problem` (the programs of `system` are compiled on first use and cached)."""
    system = map_system(system)
    codec = ParamCodec(params) if codec is None else codec
    return Problem(
        system=system,
        params=params,
        codec=codec,
        prog=programs_for(system, codec),
        n=system.n_state,
        pvec=np.asarray(codec.to_vec(params), np.float64),
        period=int(period),
        options=options,
        idx2=codec.dummy if idx2 is None else int(idx2),
        bounds=dict(bounds or {}),
        N=np.int32(period),
        tol=np.float64(options.tol),
        max_iter=np.int32(options.max_iter),
        xtol_inf=np.float64(np.inf),
    )


def problem_from(result, *, system=None, params=None, options=None, where: str) -> Problem:
    """The problem of a finished or loaded :class:`~floodjax.continuation.results.Branch`
    or :class:`~floodjax.continuation.results.BifurcationCurve`: its map (`system`, or the
    result's own), its parameters (`params`, the result's own, or rebuilt from its
    ``base_params``), period, options (`options` overrides), bounds and second parameter.

    **Raises** ``ValueError`` when the result has no map (loaded from a file) and none is
    given, or when the map given does not fit the result (state size).
    """
    sysm = result.system if system is None else map_system(system)
    if sysm is None:
        raise ValueError(
            f"{where}: this result was loaded from a file and carries no map; give the map again with "
            "system= (the model, or the MapSystem/function it was computed with)"
        )
    if sysm.n_state != len(result.state_names):
        raise ValueError(
            f"{where}: the map given has {sysm.n_state} states, the result {len(result.state_names)} "
            f"({', '.join(result.state_names)})"
        )
    p = params if params is not None else (result.params if result.params is not None else None)
    p = rebuild_params(sysm, result.base_params, p)
    opt = options if options is not None else (result.options or ContinuationOptions())
    codec = ParamCodec(p)
    second = _second_parameter_of(result)
    idx2 = None if second is None else codec.index(second)
    return make_problem(sysm, p, result.period, check_options(opt), idx2=idx2, bounds=result.bounds, codec=codec)


def _second_parameter_of(result) -> Optional[str]:
    """The second parameter of a branch (``None`` for curves: their two are named)."""
    from .results import Branch

    return result.second_parameter if isinstance(result, Branch) else None


_ZEROS: dict = {}


def _zeros(shape):
    z = _ZEROS.get(shape)
    if z is None:
        z = _ZEROS[shape] = np.zeros(shape)
    return z

