"""Interfaces shared by every floodjax model.

A *model* is an immutable :class:`equinox.Module` with no array fields: it holds the
equations, not the numbers. The numbers live in a *parameter pytree*, a subclass of
:class:`AbstractParams` whose fields are float64 scalar arrays, so ``jit``, ``vmap`` and
``grad`` pass straight through them and changing a value never recompiles.

Two kinds of model exist:

- :class:`AbstractFlowModel`: an ODE ``du/dt = F(t, u, params)``, periodically forced
  (``forcing_frequency`` returns Ω) or autonomous (``forcing_frequency`` returns
  ``None``). A forced model names its forcing-frequency and forcing-amplitude parameters
  (``frequency_parameter``, ``amplitude_parameter``) and declares its forcing explicitly:
  :meth:`AbstractFlowModel.forcing` gives the u-independent, time-dependent terms of the
  vector field and :meth:`AbstractFlowModel.vector_field_given_forcing` the field given
  their values, so fixed-step kernels can tabulate the forcing once per phase of their
  step grid (:mod:`floodjax.lyapunov.lanes`);
- :class:`AbstractMapModel`: a map ``u' = T(u, params)`` (Hénon, logistic, ...), used for
  exact tests of the bifurcation engine and later for data-driven models.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from typing import Any, ClassVar, NamedTuple, Optional

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np


def float64_array(x, dtype=np.float64):
    """`x` as a JAX array of `dtype` (default float64), as ``jnp.asarray(x, dtype)``
    gives it. A concrete real number or numpy array goes straight to the device: for
    those ``jnp.asarray`` runs a conversion program, one XLA lowering per shape and
    process (~5 ms each, in every command); the array is the same (not weak-typed,
    uncommitted). JAX arrays and tracers go through ``jnp.asarray``."""
    if isinstance(x, (float, int, np.floating, np.integer, np.ndarray)) and not isinstance(x, (bool, np.bool_)):
        a = np.asarray(x)
        if a.dtype.kind in "iuf":
            return jax.device_put(a.astype(dtype))
    return jnp.asarray(x, dtype=dtype)


def _to_float64(x):
    return float64_array(x)


def param_field(**kwargs):
    """A parameter field: stored as a float64 0-d array (never a static Python float)."""
    return eqx.field(converter=_to_float64, **kwargs)


class Bound(NamedTuple):
    """Admissible range of one parameter: ``low <(=) value <(=) high``."""

    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    high_open: bool = False

    def contains(self, v: float) -> bool:
        lo_ok = v > self.low if self.low_open else v >= self.low
        hi_ok = v < self.high if self.high_open else v <= self.high
        return lo_ok and hi_ok

    def describe(self) -> str:
        lo = "(" if self.low_open else "["
        hi = ")" if self.high_open else "]"
        return f"{lo}{self.low:g}, {self.high:g}{hi}"


class ParamInfo(NamedTuple):
    """Documentation of one parameter: units, meaning and where its default comes from.

    ``source`` is one of ``"paper"`` (published in Murashige, Yamada & Aihara 2000),
    ``"derived"`` (computed from published values), ``"calibrated"`` (not published;
    fitted by :mod:`floodjax.calibration` to values the paper reports, e.g. its bifurcation
    values; `note` says to which and with what residuals), ``"provisional"`` (not published;
    chosen so the model behaves qualitatively like the paper, to be calibrated),
    ``"chosen"`` (a modelling choice of floodjax, e.g. a geometry the paper does not give),
    ``"fitted"`` (identified from data) or ``"user"``.
    """

    units: str
    description: str
    source: str = "paper"
    note: str = ""


class ValidityCheck(NamedTuple):
    """The outcome of :meth:`ValidityRange.check` on some states.

    **Fields**: `ok`; `worst` {state name: largest |value| met}; `limits` {state name:
    limit}; `message` (empty when ok): which state left its range, by how much, and why
    the range is what it is."""

    ok: bool
    worst: dict
    limits: dict
    message: str = ""


class ValidityRange(NamedTuple):
    """Where a model means something physically: |state| ≤ limit for the named states
    (model units, radians for angles), with the reason for the limits.

    Results beyond it are still computed (the equations are defined there) but carry
    ``Status.OUTSIDE_VALIDITY`` and a :class:`~floodjax.status.FloodjaxWarning`."""

    limits: dict
    reason: str
    #: states shown in degrees in messages (their limits are in radians)
    angle_names: tuple = ()

    def check(self, states, state_names) -> ValidityCheck:
        """Check concrete states (..., n) against the limits (NaN states are ignored)."""
        a = np.asarray(states, dtype=float).reshape(-1, len(state_names))
        worst, bad = {}, []
        for name, lim in self.limits.items():
            col = np.abs(a[:, state_names.index(name)])
            col = col[np.isfinite(col)]
            w = float(col.max()) if col.size else 0.0
            worst[name] = w
            if w > lim:
                bad.append((name, w, lim))
        if not bad:
            return ValidityCheck(True, worst, dict(self.limits))
        def show(n, x):
            return f"{math.degrees(x):.4g}°" if n in self.angle_names else f"{x:.4g}"

        parts = [f"|{n}| reaches {show(n, w)} (limit {show(n, lim)})" for n, w, lim in bad]
        return ValidityCheck(False, worst, dict(self.limits), "; ".join(parts) + f": {self.reason}")


class FailureReason(enum.IntEnum):
    """Why an integration of a flow model failed (:meth:`AbstractFlowModel.explain_failure`:
    checked with adaptive steps; the fixed-step lanes' record,
    :mod:`floodjax.lyapunov.failures`: checked with 8× finer fixed steps)."""

    #: the integration did not fail where it was re-run (for the lanes: the point is healthy)
    NONE = 0
    #: the fixed steps are too coarse: the same interval integrated with adaptive (or
    #: finer fixed) steps stays finite and inside the model's range of validity
    STEP_TOO_COARSE = 1
    #: the motion itself leaves the model's range of validity (e.g. capsize or deck
    #: immersion): adaptive (or finer) steps leave it too
    OUTSIDE_VALIDITY = 2
    #: the solution blows up with adaptive (or finer) steps as well, inside the range of
    #: validity
    BLOW_UP = 3


class FailureReport(NamedTuple):
    """Where and why an integration failed (:meth:`AbstractFlowModel.explain_failure`).

    **Fields**: `reason` (:class:`FailureReason`); `time` [s] of the last finite state
    before the failure (NaN when nothing failed); `state` there (the model's units);
    `period` (the forcing period in which it failed, counted from `t0`; −1 when nothing
    failed); `message` (what happened, where, why if known, and what to try).
    """

    reason: FailureReason
    time: float
    state: np.ndarray
    period: int
    message: str


def as_real_array(x, name: str) -> np.ndarray:
    """`x` as a float64 NumPy array, or ``TypeError`` naming `name` (strings, complex
    numbers, objects, ragged lists)."""
    if isinstance(x, (str, bytes)) or np.iscomplexobj(x):
        raise TypeError(f"{name} must be an array of real numbers, got {type(x).__name__} {x!r:.60}")
    try:
        return np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be an array of real numbers, got {type(x).__name__} {x!r:.60}") from None


def _is_concrete(x) -> bool:
    return not isinstance(x, jax.core.Tracer)


class AbstractParams(eqx.Module):
    """Base class of parameter pytrees: named float64 scalars.

    Subclasses declare their fields with :func:`param_field` and may fill the class
    variables ``bounds`` (name -> :class:`Bound`) and ``info`` (name -> :class:`ParamInfo`).
    """

    bounds: ClassVar[dict[str, Bound]] = {}
    info: ClassVar[dict[str, ParamInfo]] = {}

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The parameter names, in declaration order."""
        return tuple(f.name for f in dataclasses.fields(cls))

    def replace(self, **changes) -> "AbstractParams":
        """A copy with some parameters changed; unknown names raise ``ValueError``."""
        names = self.names()
        unknown = [k for k in changes if k not in names]
        if unknown:
            raise ValueError(
                f"unknown parameter name(s) {unknown} for {type(self).__name__}; "
                f"known parameters: {', '.join(names)}"
            )
        return dataclasses.replace(self, **changes)

    def get(self, name: str):
        """The value of one parameter, by name (``ValueError`` if unknown)."""
        if name not in self.names():
            raise ValueError(
                f"unknown parameter name {name!r} for {type(self).__name__}; "
                f"known parameters: {', '.join(self.names())}"
            )
        return getattr(self, name)

    def to_dict(self) -> dict[str, Any]:
        """The parameters as a ``{name: float}`` dict (concrete values only); batched
        parameters give lists."""
        out = {}
        for n in self.names():
            v = np.asarray(getattr(self, n))
            out[n] = float(v) if v.ndim == 0 else v.tolist()
        return out

    def validate(self) -> "AbstractParams":
        """Check every parameter against its admissible range.

        Raises ``ValueError`` naming the parameter and the expected range. Values that are
        being traced (inside ``jit``/``vmap``) are skipped: validate before compiling.
        Returns ``self`` so calls can be chained.
        """
        names = [n for n in self.names() if _is_concrete(getattr(self, n))]
        values = jax.device_get([getattr(self, n) for n in names])  # one transfer
        bounds = self.bounds
        for n, v in zip(names, values):
            a = np.asarray(v)
            if a.ndim == 0:  # fast path for the usual scalar parameters
                x = float(a)
                if not math.isfinite(x):
                    raise ValueError(f"parameter {n!r} must be finite, got {x}")
                b = bounds.get(n)
                if b is not None and not b.contains(x):
                    unit = self.info.get(n).units if n in self.info else ""
                    raise ValueError(
                        f"parameter {n!r} = {x:g} is out of range: expected {n} in "
                        f"{b.describe()}{(' ' + unit) if unit else ''}"
                    )
                continue
            if not np.all(np.isfinite(a)):
                raise ValueError(f"parameter {n!r} must be finite, got {a.tolist()}")
            b = self.bounds.get(n)
            if b is not None:
                lo_ok = a > b.low if b.low_open else a >= b.low
                hi_ok = a < b.high if b.high_open else a <= b.high
                if not np.all(lo_ok & hi_ok):
                    bad = float(np.atleast_1d(a)[~np.atleast_1d(lo_ok & hi_ok)][0])
                    unit = self.info.get(n).units if n in self.info else ""
                    raise ValueError(
                        f"parameter {n!r} = {bad:g} is out of range: expected {n} in "
                        f"{b.describe()}{(' ' + unit) if unit else ''}"
                    )
        self._check_consistency()
        return self

    def _check_consistency(self) -> None:
        """Cross-parameter checks of a subclass (concrete values only)."""


def params_are_concrete(params: AbstractParams) -> bool:
    """True when no leaf of ``params`` is a tracer."""
    return all(_is_concrete(x) for x in jax.tree_util.tree_leaves(params))


class _AbstractModel(eqx.Module):
    """What flow and map models share: state names, input checks."""

    state_names: ClassVar[tuple[str, ...]] = ()
    params_class: ClassVar[type] = AbstractParams
    name: ClassVar[str] = "model"

    @property
    def n_state(self) -> int:
        return len(self.state_names)

    def default_params(self) -> AbstractParams:
        raise NotImplementedError

    def rest_state(self, params):
        """A natural starting state: the model's stable rest position (zeros by default;
        the flooded ship overrides it with its static heel under A0). Used as the default
        initial state and Newton guess everywhere."""
        return jnp.zeros(self.n_state)

    def validity_range(self, params) -> "ValidityRange | None":
        """The states' range of validity of the model, or ``None`` when it states none
        (reference systems: their equations are the system)."""
        return None

    def check_validity(self, states, params) -> ValidityCheck:
        """Check concrete states (..., n) against :meth:`validity_range` (always ok for a
        model without one)."""
        vr = self.validity_range(params)
        if vr is None:
            return ValidityCheck(True, {}, {})
        return vr.check(states, tuple(self.state_names))

    def check_state(self, u, name: str = "u0") -> None:
        """Check a concrete state (numbers, shape, finiteness); raise ``TypeError`` /
        ``ValueError`` naming it (`name`: the argument's name in the caller)."""
        a = as_real_array(u, name)
        if a.shape[-1:] != (self.n_state,):
            raise ValueError(
                f"state {name} must have shape ({self.n_state},) for {type(self).__name__} "
                f"{self.state_names}, got shape {a.shape}"
            )
        if not np.all(np.isfinite(a)):
            raise ValueError(f"state {name} must be finite, got {a.tolist()}")

    def validate(self, params: AbstractParams) -> AbstractParams:
        """Check parameters for this model (ranges and model-specific conditions)."""
        if not isinstance(params, self.params_class):
            raise TypeError(
                f"{type(self).__name__} needs parameters of type "
                f"{self.params_class.__name__}, got {type(params).__name__}"
            )
        return params.validate()


def check_accuracy(accuracy) -> float:
    """`accuracy` of :meth:`AbstractFlowModel.steps_per_period` as a float (``ValueError``
    unless it is a positive finite number)."""
    import math

    if isinstance(accuracy, bool) or not isinstance(accuracy, (int, float)) or not (
        math.isfinite(accuracy) and accuracy > 0
    ):
        raise ValueError(f"accuracy must be a positive finite number, got {accuracy!r}")
    return float(accuracy)


class AbstractFlowModel(_AbstractModel):
    """An ODE model ``du/dt = F(t, u, params)``.

    Subclasses set ``state_names`` (and ``angle_states``, the indices of states that are
    angles or angular rates, shown in degrees at the user interface), ``params_class``,
    implement :meth:`default_params` and either

    - :meth:`vector_field` (autonomous models, or forced models that declare no
      forcing hook), or
    - the forcing hook of a periodically forced model: :meth:`forcing` (the
      u-independent, time-dependent terms) and :meth:`vector_field_given_forcing` (the
      field given their values); :meth:`vector_field` is then their composition, so the
      two routes are the same arithmetic by construction.

    A forced model also names its forcing-frequency parameter (``frequency_parameter``,
    from which :meth:`forcing_frequency` reads Ω) and, where it has one, its
    forcing-amplitude parameter (``amplitude_parameter``: the default swept parameter of
    a brute-force bifurcation diagram and the default y axis of a scan), and may give
    ``parameter_window``, the part of the parameter plane a default scan covers.
    """

    angle_states: ClassVar[tuple[int, ...]] = ()
    #: whether final-state solves may use floodjax's fused Runge–Kutta kernels (see
    #: floodjax.flow). Models whose vector field is itself a large autodiff graph (the
    #: box ship's autodiff reference ``BoxShipLagrangian``) set False: unrolling 13
    #: stages of it makes XLA compile for minutes, while diffrax's stage loop traces it
    #: once.
    fused_kernels: ClassVar[bool] = True
    #: whether the lane kernels (Lyapunov spectra, scans) compile faster code for this
    #: model with XLA:CPU's older loop emitters (:func:`floodjax.lyapunov.lanes.lane_compiler_options`;
    #: a measured per-model choice, True for the box ship's large closed-form field)
    lane_cpu_legacy_emitters: ClassVar[bool] = False
    #: the parameter that is the forcing frequency Ω [rad/s] (``None``: autonomous)
    frequency_parameter: ClassVar[Optional[str]] = None
    #: the parameter that is the forcing amplitude (``None``: the model names none)
    amplitude_parameter: ClassVar[Optional[str]] = None
    #: default scan window, parameter name -> (low, high); used by
    #: :func:`floodjax.parameter_scan` when no grid axis is given (empty: give the axes)
    parameter_window: ClassVar[dict[str, tuple[float, float]]] = {}

    def vector_field(self, t, u, params):
        """F(t, u, params). The default composes the forcing hook,
        ``vector_field_given_forcing(t, u, params, forcing(t, params))``; models without
        the hook override this method."""
        return self.vector_field_given_forcing(t, u, params, self.forcing(t, params))

    def forcing(self, t, params):
        """The u-independent, time-dependent terms of the vector field at time `t` (for the
        flooded ship the wave moment A0 + A1 sin(Ωt + ψ)), as a pytree of arrays whose
        structure does not depend on `t`; ``None`` (the default) when the model declares
        no forcing hook.

        Must be 2π/Ω-periodic in `t` (what :meth:`forcing_frequency` promises): kernels
        that step a fixed grid tied to the forcing period evaluate it once per phase of
        that grid and reuse the values in every period."""
        return None

    def vector_field_given_forcing(self, t, u, params, forcing):
        """F(t, u, params) given ``forcing = self.forcing(t, params)`` (same arithmetic as
        :meth:`vector_field`). Only for models that declare :meth:`forcing`."""
        raise NotImplementedError(
            f"{type(self).__name__} implements neither vector_field(t, u, params) nor the forcing "
            "hook (forcing(t, params) and vector_field_given_forcing(t, u, params, forcing))"
        )

    def declares_forcing(self) -> bool:
        """Whether the model declares the forcing hook (its :meth:`forcing` returns
        something other than ``None``; checked on abstract values, nothing is computed)."""
        p = self.default_params()
        return jax.eval_shape(self.forcing, jnp.zeros(()), p) is not None

    def saltation(self, t, u0, u1, h, params):
        """The saltation correction of a tangent across a step that crosses a surface where
        the vector field jumps: (S − I) for the step of length `h` from `u0` (at time `t`)
        to `u1`, zeros when the step crosses none; ``None`` (this default) for a model
        whose vector field is continuous (nothing is applied).

        A jump of the field from f⁻ to f⁺ on a switching surface g(u) = 0 makes the
        flow's Jacobian jump by the saltation matrix S = I + (f⁺ − f⁻) ∇gᵀ / (∇g · f⁻)
        (Aizerman & Gantmacher 1958; Leine & Nijmeijer 2004, *Dynamics and Bifurcations
        of Non-Smooth Mechanical Systems*, §2.5), which neither the linearised field nor
        automatic differentiation of an integrator sees. The fixed-step Lyapunov kernels
        (:class:`floodjax.lyapunov.LaneIntegrator`) apply V ← V + (S − I) V after every
        step. Traceable; `u0`, `u1` (n,), returns (n, n) or ``None``."""
        return None

    def lane_model(self) -> "AbstractFlowModel":
        """The same model arranged for the lane kernels, which integrate a batch of
        trajectories at once with their tangents (:class:`floodjax.lyapunov.LaneIntegrator`:
        Lyapunov spectra, scans, sweeps); this default returns the model itself.

        A performance hook only: the variant must have the same vector field (to
        round-off), parameters and hooks. A single trajectory costs mostly kernel
        launches on XLA:CPU, a batch mostly arithmetic, and the two can prefer different
        arrangements of the same expressions (the box ship masks its validity range at
        the field's input for single trajectories and at its output on lanes)."""
        return self

    def switching_function(self, u, params):
        """g(u) of a surface g = 0 across which the vector field jumps, as a scalar
        (traceable); ``None`` (this default) for a model whose field is continuous.

        A model that returns a value also implements :meth:`vector_field_on_side`. The
        fixed-step solves of Poincaré maps, Newton and continuation
        (:func:`floodjax.flow.fixed_step_solve`) then locate the crossing inside each step
        that makes g change sign and integrate each side's smooth field up to the surface
        and from it, so the map keeps the method's order and its derivatives the saltation
        term (Leine & Nijmeijer 2004, *Dynamics and Bifurcations of Non-Smooth Mechanical
        Systems*, §2.5). Whether the hook exists is decided when tracing: for a model
        without it nothing changes. `u` (n,), returns a scalar or ``None``."""
        return None

    def vector_field_on_side(self, t, u, params, side):
        """The smooth extension of the vector field of one side of the switching surface
        (:meth:`switching_function`) to states near it on both sides: `side` a traced
        bool, True for the side g > 0. Only used by models that declare a switching
        function; this default is :meth:`vector_field` (right only for a field that does
        not jump)."""
        return self.vector_field(t, u, params)

    def forcing_frequency(self, params):
        """Angular frequency Ω [rad/s] of the periodic forcing (the parameter named by
        ``frequency_parameter``), or ``None`` (autonomous)."""
        if self.frequency_parameter is None:
            return None
        return params.get(self.frequency_parameter)

    def steps_per_period(self, params, accuracy: float = 1e-9) -> Optional[int]:
        """Fixed Dopri8 steps per forcing period that keep the error of one period of the
        stroboscopic map below `accuracy` (max-norm, model units) at these parameters, from
        the model's one-period accuracy check; ``None`` (this default) when the model
        states none: each fixed-step path then keeps its own default (continuation 60,
        :data:`floodjax.continuation.system.DEFAULT_STEPS_PER_PERIOD`; Lyapunov spectra
        10; scans 30 steps per period).

        Who asks: ``floodjax continue`` and ``floodjax curves`` at the default `accuracy`
        1e-9 (bifurcation values to ~1e-9); ``floodjax lyapunov`` and ``floodjax scan`` at
        1e-4 (``floodjax.cli.commands.lyapunov.LYAPUNOV_MAP_ACCURACY``; never fewer than 10
        steps), when ``--steps-per-period`` is not given. Overridden by the flooded ship
        (its measured accuracy table) and the box ship (a rule from its sloshing
        frequency).

        **Arguments**: `params` (concrete values: the forcing frequency is read from
        them); `accuracy` > 0, the tolerated map error per forcing period.

        **Returns** an integer >= 1, or ``None``.

        **Raises** ``ValueError`` for a non-positive or non-finite `accuracy`.
        """
        check_accuracy(accuracy)
        return None

    #: the fixed-step Runge–Kutta method (a ``floodjax lyapunov --solver`` name) that
    #: ``floodjax scan`` uses for this model's per-point steps
    #: (:meth:`scan_steps_per_period`) when the user names none; ``None``: Dopri8
    scan_solver: ClassVar[Optional[str]] = None

    def scan_steps_per_period(self, params, points: dict) -> Optional[np.ndarray]:
        """Fixed steps per forcing period for each point of a Lyapunov scan, when one
        number for the whole grid does not fit the model (``floodjax scan``, and
        ``floodjax lyapunov`` for its one point, ask when ``--steps-per-period`` is not given; :func:`floodjax.scan.parameter_scan` takes
        the result as its `steps_per_period`); ``None`` (this default): one number for
        every point (:meth:`steps_per_period`). The box ship overrides it: a constant
        step across Ω, since fixed steps across its water's section change need it.

        **Arguments**: `params` (concrete: the values not on the grid), `points`:
        ``{name: array}``, the grid's values of each scanned parameter, all of one shape.

        **Returns** integers >= 1 of that shape, or ``None``.
        """
        return None

    def explain_failure(
        self, params, u0, *, n_periods: int, t0: float = 0.0, steps_per_period: Optional[int] = None
    ) -> FailureReport:
        """Re-run a failed integration and say where and why it failed.

        The trajectory from `u0` at `t0` is integrated period by period (fixed Dopri8 steps
        when `steps_per_period` is given, the path that failed; adaptive Dopri8 at
        rtol = atol = 1e-10 otherwise) to find the first period that ends non-finite or
        outside :meth:`validity_range`. That period is then integrated again from its last
        finite state with adaptive steps: if that stays finite and valid, the fixed steps
        were too coarse (the fix: more steps per period, :meth:`steps_per_period`); if it
        leaves the range of validity, the motion does (no integrator fixes that); if it
        blows up inside the range, the equations do. Costs one simulation of `n_periods`.
        For periodically forced models; concrete arguments only.

        **Returns** a :class:`FailureReport`.

        **Raises** ``ValueError`` for an autonomous model or `n_periods` < 1.
        """
        from ..flow import IntegratorOptions, simulate  # flow imports this module

        omega = self.forcing_frequency(params)
        if omega is None:
            raise ValueError(f"explain_failure needs a periodically forced model; {type(self).__name__} is autonomous")
        if not (isinstance(n_periods, int) and n_periods >= 1):
            raise ValueError(f"n_periods must be an integer >= 1, got {n_periods!r}")
        T = 2.0 * math.pi / float(omega)
        names = tuple(self.state_names)
        vr = self.validity_range(params)

        def first_bad(us):
            finite = np.all(np.isfinite(us), axis=-1)
            ok = finite.copy()
            if vr is not None:
                for k, lim in vr.limits.items():
                    ok &= ~(np.abs(us[:, names.index(k)]) >= lim)
            bad = np.nonzero(~ok)[0]
            return (int(bad[0]) if bad.size else -1), finite

        opts = IntegratorOptions(steps_per_period=steps_per_period, max_steps=100_000)
        tr = simulate(self, params, jnp.asarray(u0), t0=t0, n_periods=n_periods, n_save=n_periods + 1, options=opts)
        us = np.asarray(tr.us)
        k, _ = first_bad(us)
        path = f"{steps_per_period} fixed steps per period" if steps_per_period else "adaptive steps"
        if k < 0:
            return FailureReport(FailureReason.NONE, math.nan, us[-1], -1,
                                 f"{n_periods} periods with {path} from this state stay finite and valid")
        t_k, u_k = float(t0) + (k - 1) * T, us[k - 1]
        fine = simulate(self, params, jnp.asarray(u_k), t0=t_k, n_periods=1, n_save=201,
                        options=IntegratorOptions(max_steps=20_000))
        fu = np.asarray(fine.us)
        j, finite = first_bad(fu)
        where = f"in forcing period {k} (t = {t_k:.4g}–{t_k + T:.4g} s), from the state " + ", ".join(
            f"{n} = {x:.4g}" for n, x in zip(names, u_k))
        if j < 0:
            if steps_per_period is None:
                return FailureReport(FailureReason.NONE, t_k, u_k, k,
                                     f"the period {where} integrates cleanly when re-run alone")
            need = self.steps_per_period(params)
            hint = f"{need}" if need is not None and need > steps_per_period else f"{4 * steps_per_period}"
            return FailureReport(
                FailureReason.STEP_TOO_COARSE, t_k, u_k, k,
                f"the fixed-step integration ({path}) became non-finite {where}, while adaptive steps "
                f"integrate that period finite and inside the validity range: the step "
                f"T/{steps_per_period} = {T / steps_per_period:.3g} s is too coarse for this motion; "
                f"try --steps-per-period {hint} (steps_per_period={hint})")
        u_j = fu[j] if finite[j] else fu[j - 1]
        t_j = float(np.asarray(fine.ts)[j if finite[j] else j - 1])
        near_edge = vr is not None and any(
            abs(u_j[names.index(n)]) >= 0.9 * lim for n, lim in vr.limits.items())
        if vr is not None and (finite[j] or near_edge):
            state = ", ".join(f"{n} = {x:.4g}" for n, x in zip(names, u_j))
            return FailureReport(
                FailureReason.OUTSIDE_VALIDITY, t_j, u_j, k,
                f"the motion leaves the model's range of validity at t = {t_j:.4g} s ({state}; "
                f"{vr.reason}) {where}; adaptive steps leave it too, so no integrator setting fixes "
                "this: the model does not describe the motion there (e.g. capsize); try a smaller "
                "forcing amplitude or another initial state")
        return FailureReport(
            FailureReason.BLOW_UP, t_j, u_j, k,
            f"the solution blows up near t = {t_j:.4g} s {where}, with adaptive steps as well; "
            "check the parameters and the initial state")

    def energy(self, u, params):
        """Total mechanical energy (only for models that define one)."""
        raise NotImplementedError(f"{type(self).__name__} defines no energy")

    def divergence(self, t, u, params):
        """Trace of ∂F/∂u, from autodiff (used by Liouville's formula and Lyapunov sums)."""
        jac = jax.jacfwd(lambda v: self.vector_field(t, v, params))(u)
        return jnp.trace(jac)


class AbstractMapModel(_AbstractModel):
    """A discrete-time model ``u' = T(u, params)``."""

    def map(self, u, params):
        raise NotImplementedError
