"""Status codes shared by every iterative routine in floodjax.

Iterative routines (integration, Newton, continuation, Lyapunov spectra, scans) never
return silent garbage: each result carries a ``status`` array of these codes. Under
``vmap`` every element carries its own status, so one failing lane does not spoil the
others. A NaN in an output always comes with a status other than ``SUCCESS``.
"""

from __future__ import annotations

import enum

import jax.numpy as jnp
import numpy as np


class Status(enum.IntEnum):
    """Outcome of an iterative computation (stored as an ``int32`` array)."""

    SUCCESS = 0
    #: the ODE solver used up its step budget (``max_steps``)
    MAX_STEPS_REACHED = 1
    #: the state or a derivative became NaN/inf, or left the model's valid range
    NONFINITE = 2
    #: the ODE solver failed for another reason (step size underflow, breakdown)
    INTEGRATION_FAILED = 3
    #: Newton's method did not reach the tolerance within its iteration budget
    NEWTON_NOT_CONVERGED = 4
    #: a linear system in Newton's method was singular
    SINGULAR_JACOBIAN = 5
    #: continuation corrector failed at the minimum step size
    STEP_SIZE_TOO_SMALL = 6
    #: continuation stopped because it reached a parameter bound (not a failure)
    REACHED_BOUND = 7
    #: continuation stopped at its point budget (not a failure)
    MAX_POINTS_REACHED = 8
    #: a scan point was not computed (e.g. an interrupted run)
    NOT_COMPUTED = 9
    #: the computation succeeded but its result lies outside the model's range of
    #: validity (``model.validity_range(params)``): numerically right, physically
    #: meaningless for the system the model stands for
    OUTSIDE_VALIDITY = 10
    #: a calibration target (a located bifurcation point, a curve tip, ...) does not exist
    #: at the parameters, or disappeared along the way (e.g. two folds annihilated at a cusp)
    TARGET_LOST = 11
    #: a fixed-step integration failed because the motion left the model's range of
    #: validity (``model.validity_range(params)``; e.g. the box ship's deck immersion or
    #: |χ| ≥ 80°: a capsize), where the model's field is undefined; the same period
    #: integrated again with finer steps leaves it too (see
    #: :func:`floodjax.lyapunov.failures.classify_lane_failures`)
    LEFT_VALIDITY_RANGE = 12


_MESSAGES = {
    Status.SUCCESS: "success",
    Status.MAX_STEPS_REACHED: "the ODE solver reached max_steps; raise max_steps or loosen the tolerances",
    Status.NONFINITE: "the solution became non-finite (blow-up) or left the model's valid range",
    Status.INTEGRATION_FAILED: "the ODE solver failed (step size underflow or breakdown)",
    Status.NEWTON_NOT_CONVERGED: "Newton's method did not converge within max_iter iterations",
    Status.SINGULAR_JACOBIAN: "a Newton step met a singular Jacobian",
    Status.STEP_SIZE_TOO_SMALL: "the continuation corrector failed at the minimum step size ds_min",
    Status.REACHED_BOUND: "the branch reached a parameter bound",
    Status.MAX_POINTS_REACHED: "the branch reached its point budget",
    Status.NOT_COMPUTED: "not computed",
    Status.OUTSIDE_VALIDITY: "the result lies outside the model's range of validity (see model.validity_range)",
    Status.TARGET_LOST: "a calibration target could not be found or disappeared (e.g. two folds annihilated at a cusp)",
    Status.LEFT_VALIDITY_RANGE: "the motion left the model's range of validity (e.g. capsize; see model.validity_range), "
                                "where the model is undefined; no integrator setting fixes it",
}

#: statuses that mark a normal end rather than a failure
OK_STATUSES = (Status.SUCCESS, Status.REACHED_BOUND, Status.MAX_POINTS_REACHED)


def status_message(code) -> str:
    """Human-readable message for a status code (an int or a 0-d array)."""
    return _MESSAGES[Status(int(np.asarray(code)))]


def status_name(code) -> str:
    """The enumeration name of a status code, e.g. ``"SUCCESS"``."""
    return Status(int(np.asarray(code))).name


def is_ok(code) -> bool:
    """True for a status that is not a failure (works on concrete values only)."""
    return Status(int(np.asarray(code))) in OK_STATUSES


def as_status_array(code) -> jnp.ndarray:
    """A status as an ``int32`` JAX array (for use inside compiled code)."""
    return jnp.asarray(int(code), dtype=jnp.int32)


class FloodjaxWarning(UserWarning):
    """Warned when a result is computed but suspicious: outside the model's range of
    validity, or an input that is probably a unit or column mistake."""


class FloodjaxError(RuntimeError):
    """Raised by routines called with ``throw=True`` when the status is a failure."""

    def __init__(self, status, context: str = ""):
        self.status = Status(int(np.asarray(status)))
        msg = f"{self.status.name}: {_MESSAGES[self.status]}"
        if context:
            msg = f"{context}: {msg}"
        super().__init__(msg)


def raise_if_failed(status, context: str = "") -> None:
    """Raise :class:`FloodjaxError` where a (concrete, scalar) status is a failure."""
    if not is_ok(status):
        raise FloodjaxError(status, context)
