"""Why a fixed-step lane failed: the host-side classification of the failure record of
:meth:`floodjax.lyapunov.LaneIntegrator.locate_failures`, and the text that says where,
why and what to try.

A lane of a fixed-step integration (a Lyapunov spectrum, a scan point) fails when its
state becomes non-finite or exceeds ``max_abs_state``. The lane kernel records, at
period granularity, the period in which that happened and integrates that period again
once, step by step, from the start of the period before: at the lane's step h for two
periods and at h/8 for three (:data:`~floodjax.lyapunov.lanes.REFINE_FACTOR`,
:data:`~floodjax.lyapunov.lanes.REFINE_PERIODS`). A state counts as failed there when it
is non-finite, beyond ``max_abs_state`` or the model's field is non-finite at it.
:func:`classify_lane_failures` then decides the reason (a
:class:`~floodjax.models.base.FailureReason`) and the status of each failed lane:

- the finer steps integrate those periods finite: **the step is too coarse**
  (``FailureReason.STEP_TOO_COARSE``, ``Status.NONFINITE``; e.g. a fixed step across the
  box ship's section change χ*); try more steps per period;
- the finer steps fail too, the last valid state is near an edge of the model's range
  of validity (``model.validity_range(params)``: some |u_k| ≥ 0.9 of its limit) and the
  next state, or the state two steps ahead at the current rate (``u + 2 h F(u)``), is
  beyond it, or the last valid state itself is beyond it: **the motion leaves the
  range** (``FailureReason.OUTSIDE_VALIDITY``,
  ``Status.LEFT_VALIDITY_RANGE``; for the box ship: the deck immerses or |χ| reaches
  80°, a capsize); no integrator setting fixes that;
- the finer steps fail too, inside the range: **a blow-up** (``FailureReason.BLOW_UP``,
  ``Status.NONFINITE``): the equations, or a step still too coarse; an adaptive re-run
  (:meth:`~floodjax.models.base.AbstractFlowModel.explain_failure`, what ``floodjax
  lyapunov`` does on failure) tells them apart.

The finer pass is a fixed-step check, not an adaptive one: a capsize that finer steps
delay by more than two periods is classed as a coarse step, and an artefact that finer
steps repeat near the edge as leaving the range. ``explain_failure`` (adaptive, per
point; what ``floodjax lyapunov`` runs on failure) is the arbiter.
"""

from __future__ import annotations

import math
from typing import Callable, Optional

import equinox as eqx
import jax
import numpy as np

from ..models.base import FailureReason
from .lanes import REFINE_FACTOR, LaneFailures, LaneIntegrator
from ..status import Status

__all__ = ["classify_lane_failures", "describe_failure", "explain_lane_failures"]

#: lanes per call of the compiled location pass (the failed lanes of a batch are packed
#: into calls of this many, padded: one compilation whatever the batch size)
LOCATE_LANES = 16


@eqx.filter_jit
def _locate_jit(system: LaneIntegrator, params, period, start):
    return system.locate_failures(params, LaneFailures(period, start, start))


def locate_lane_failures(system: LaneIntegrator, params, period, start) -> dict:
    """:meth:`LaneIntegrator.locate_failures` of the failed lanes of a batch, outside the
    kernel that integrated them (compiled apart, and only when a lane failed: the kernels
    themselves carry only the period-granular record), points first.

    **Arguments**: `system` the lane integrator that ran the batch; `params` its
    parameters (numpy leaves () or (N,)); `period` (N,) and `start` (n, N) the kernel's
    record (:class:`~floodjax.lyapunov.lanes.LaneFailures`).

    **Returns** the record of :meth:`~LaneIntegrator.locate_failures` with the points
    first (``state``, ``next``, ``rate``: (N, n))."""
    period = np.asarray(period).astype(np.int32)
    start = np.asarray(start, dtype=float)
    n, N = start.shape
    out = {"period": np.full(N, -1, np.int32), "time": np.full(N, np.nan), "state": np.full((N, n), np.nan),
           "next": np.full((N, n), np.nan), "rate": np.full((N, n), np.nan), "step": np.full(N, np.nan),
           "confirmed": np.zeros(N, bool)}
    idx = np.nonzero(period >= 0)[0]
    for g in range(0, idx.size, LOCATE_LANES):
        grp = idx[g:g + LOCATE_LANES]
        sel = np.concatenate([grp, np.full(LOCATE_LANES - grp.size, grp[-1])])
        p_sel = jax.tree_util.tree_map(lambda x: x if np.ndim(x) == 0 else np.asarray(x)[sel], params)
        rec = _locate_jit(system, p_sel, period[sel], start[:, sel])
        k = grp.size
        for name, v in rec.items():
            v = np.asarray(v)
            out[name][grp] = (v.T if v.ndim == 2 else v)[:k]
    return out


def explain_lane_failures(system: LaneIntegrator, model, params, params_of: Callable[[int], object], status,
                          period, start) -> dict:
    """Locate (:func:`locate_lane_failures`) and classify (:func:`classify_lane_failures`)
    the failed lanes of a batch from the kernel's record (`period` (N,), `start` (n, N));
    returns the dict of :func:`classify_lane_failures`."""
    rec = locate_lane_failures(system, params, period, start)
    return classify_lane_failures(model, params_of, status, rec)

#: how many steps at its current rate a last valid state may lie from the validity edge
#: to count as leaving it (chosen: the stages of one step reach up to one step ahead)
EDGE_STEPS = 2.0
#: the fraction of a validity limit beyond which a last valid state is "near the edge"
#: (chosen, as in AbstractFlowModel.explain_failure: a fixed-step artefact kicks a rate,
#: e.g. the box's χ̇ to thousands of degrees per second, from well inside the range,
#: while a capsize approaches the edge in the state itself)
NEAR_EDGE = 0.9


def _limits(model, params) -> dict:
    """{state index: limit} of the model's validity range at `params` (empty: none)."""
    vr = model.validity_range(params)
    if vr is None:
        return {}
    names = tuple(model.state_names)
    return {names.index(k): float(v) for k, v in vr.limits.items()}


def classify_lane_failures(model, params_of: Callable[[int], object], status, failure: dict) -> dict:
    """The reason and status of every failed point from the kernel's failure record.

    **Arguments**

    - `model`: the flow model.
    - `params_of(i)`: the (concrete) parameters of point i.
    - `status`: (N,) the kernel's status codes.
    - `failure`: the record of :meth:`~floodjax.lyapunov.LaneIntegrator.locate_failures`
      with the points first: ``period`` (N,), ``time`` (N,), ``state``/``next``/``rate``
      (N, n), ``step`` (N,), ``confirmed`` (N,).

    **Returns** a dict of numpy arrays: ``status`` (N,) int32 (``LEFT_VALIDITY_RANGE``
    where the motion left the range, else the kernel's), ``failure_reason`` (N,) int32
    (:class:`~floodjax.models.base.FailureReason`, ``NONE`` for healthy points),
    ``failure_period`` (N,) int32 (−1: none), ``failure_time`` (N,) (NaN: none),
    ``failure_state`` (N, n) (the last valid state; NaN: none).
    """
    st = np.array(status, dtype=np.int32).reshape(-1)
    per = np.asarray(failure["period"]).astype(np.int32).reshape(-1)
    N = st.size
    reason = np.zeros(N, np.int32)
    failed = (per >= 0) & (st != Status.SUCCESS)
    conf = np.asarray(failure["confirmed"]).astype(bool).reshape(-1)
    u = np.asarray(failure["state"], dtype=float).reshape(N, -1)
    x = np.asarray(failure["next"], dtype=float).reshape(N, -1)
    f = np.asarray(failure["rate"], dtype=float).reshape(N, -1)
    hh = np.asarray(failure["step"], dtype=float).reshape(-1)
    for i in np.nonzero(failed)[0]:
        if not conf[i]:
            reason[i] = FailureReason.STEP_TOO_COARSE
            continue
        lim = _limits(model, params_of(int(i)))
        left = False
        with np.errstate(invalid="ignore", over="ignore"):
            pred = u[i] + EDGE_STEPS * hh[i] * f[i]
            for k, L in lim.items():
                if abs(u[i, k]) >= L:
                    left = True
                elif abs(u[i, k]) >= NEAR_EDGE * L:
                    beyond = [abs(v) >= L for v in (x[i, k], pred[k]) if math.isfinite(v)]
                    left = left or any(beyond) or not math.isfinite(x[i, k])
        if left:
            reason[i] = FailureReason.OUTSIDE_VALIDITY
            st[i] = Status.LEFT_VALIDITY_RANGE
        else:
            reason[i] = FailureReason.BLOW_UP
    keep = failed
    return {
        "status": st,
        "failure_reason": reason,
        "failure_period": np.where(keep, per, -1).astype(np.int32),
        "failure_time": np.where(keep, np.asarray(failure["time"], dtype=float).reshape(-1), np.nan),
        "failure_state": np.where(keep[:, None], u, np.nan),
    }


def _fmt_state(state, state_names, angle_states) -> str:
    parts = []
    for i, (n, v) in enumerate(zip(state_names, state)):
        if i in angle_states:
            parts.append(f"{n} = {math.degrees(v):.4g}°" + ("/s" if n.endswith("_dot") else ""))
        else:
            parts.append(f"{n} = {v:.4g}")
    return ", ".join(parts)


def describe_failure(reason, period, time, state, *, state_names=(), angle_states=(),
                     steps_per_period: Optional[int] = None, time_unit: str = "s") -> str:
    """Where, why and what to try, for one failed point (its
    :class:`~floodjax.models.base.FailureReason`, failed period, time of the last valid
    state and that state); '' for ``FailureReason.NONE``."""
    reason = FailureReason(int(reason))
    if reason == FailureReason.NONE:
        return ""
    state = np.asarray(state, dtype=float).ravel()
    names = tuple(state_names) or tuple(f"u{i}" for i in range(state.size))
    where = (f"in forcing period {int(period) + 1} of the run (last valid state at t = {float(time):.4g} {time_unit}: "
             f"{_fmt_state(state, names, tuple(angle_states))})")
    more = f"{REFINE_FACTOR * steps_per_period}" if steps_per_period else f"{REFINE_FACTOR}× as many"
    finer = f"{REFINE_FACTOR}× finer steps"
    if reason == FailureReason.STEP_TOO_COARSE:
        return (f"the fixed-step integration became non-finite (or beyond max_abs_state) {where}, inside the "
                f"model's range of validity; the same period with {finer} stays finite: the step is too "
                f"coarse for this motion (e.g. a step across a switch of the model's geometry, or the fast "
                f"sloshing mode); try more steps per period (up to {REFINE_FACTOR}×: steps_per_period={more}, "
                f"--steps-per-period {more}, integrates this period)")
    if reason == FailureReason.OUTSIDE_VALIDITY:
        return (f"the motion left the model's range of validity {where} (model.validity_range; e.g. a capsize: "
                f"the deck immerses), with {finer} as well; the model is undefined there and no integrator "
                f"setting fixes it; try a smaller forcing amplitude or another initial state")
    return (f"the solution blew up {where}, inside the model's range of validity, with {finer} as well: "
            f"the equations, or steps still too coarse; an adaptive re-run tells them apart "
            f"(model.explain_failure, or floodjax lyapunov at this point); try more steps per period "
            f"(--steps-per-period {more}) or check the parameters")
