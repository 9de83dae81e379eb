"""The lane integrator: fixed-step Runge–Kutta integration of many parameter points at
once, shared by the Lyapunov flow kernel, the brute-force sweeps, the parameter scans
and the fixed-step stroboscopic sampler (:func:`floodjax.stroboscopic_samples`).

**Layout.** Lanes are the trailing axis of every array: state (n, B), tangents
(n, k, B), parameters with leaves () (shared) or (B,) (one value per lane), so every
operation of a Runge–Kutta step is one vectorised loop over all lanes (rather than a
vmapped solver with its own control flow per lane). All lanes share the step sequence:
`steps` fixed steps per forcing period 2π/Ω (per `interval` for an autonomous flow).

**Local time.** The forcing is periodic, so the vector field is evaluated at the phase
inside the current period, t0 + (j + c_i) h at stage i of step j, which is exact and
keeps the argument of the forcing small. For the same reason the u-independent,
time-dependent part of a forced field can be tabulated once per phase of the step grid
(:class:`~floodjax.lyapunov.ForcingTable`): from the model's forcing hook
(:meth:`~floodjax.models.base.AbstractFlowModel.forcing`, the default) or, on request,
from the jaxpr splitter (:mod:`floodjax.lyapunov.timesplit`).

**Failures.** :meth:`LaneIntegrator.guard` freezes a lane whose state is non-finite or
beyond `max_abs` at NaN; it stays NaN, the other lanes are not affected. The tracked
variants (:meth:`LaneIntegrator.track`, :meth:`LaneIntegrator.run_tracked`) also keep,
per lane and at period granularity (a few selects per period, nothing per step), the
period in which the lane failed and its state at the start of that period
(:class:`LaneFailures`); :meth:`LaneIntegrator.locate_failures` then integrates that
period again, once, step by step at the same step and at `refine` times finer steps,
to say where (time, last valid state) and whether finer steps fail too; the reason is
decided on the host from the model's validity range
(:func:`floodjax.lyapunov.failures.classify_lane_failures`).
"""

from __future__ import annotations

from typing import Any, Callable, NamedTuple, Optional

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..flow import _Tableau, explicit_tableau, rk_step, used_stages
from ..models.base import AbstractFlowModel
from .options import ForcingTable, LyapunovOptions
from .timesplit import jaxpr_forcing

__all__ = ["LaneIntegrator", "LaneFailures", "make_lane_integrator", "lane_integrator_from_options", "param_axes",
           "batch_size"]

#: how many times finer the steps of :meth:`LaneIntegrator.locate_failures`' second pass
#: are (chosen: the box ship's spurious fixed-step blow-ups at its section change still
#: occur at h·ω_s = 0.3 (STEP_SLOSH_PRODUCT_CROSSING in models/box_ship.py) and, measured
#: at Ω = 2.4, A1 = 0.7 with 10 Dopri8 steps per period, at 4× finer steps (h·ω_s = 0.38);
#: 8× brings the default 10 steps per period to h·ω_s ≤ 0.25 over the box's window)
REFINE_FACTOR = 8
#: forcing periods the finer pass integrates from the start of the failed period
#: (chosen: finer steps can delay a genuine capsize into the next period)
REFINE_PERIODS = 2


def _tmap(f, *trees):
    return jax.tree_util.tree_map(f, *trees)


def param_axes(params):
    """vmap axes of a lane batch of parameters: 0 for leaves of shape (B,), None for
    shared 0-d leaves."""
    return _tmap(lambda x: 0 if jnp.ndim(x) >= 1 else None, params)


def batch_size(params, *arrays) -> Optional[int]:
    """The common lane count B of the batched leaves (``None`` if nothing is batched);
    ``ValueError`` if the lengths disagree."""
    sizes = {int(np.shape(x)[0]) for x in jax.tree_util.tree_leaves(params) if np.ndim(x) >= 1}
    sizes |= {int(np.shape(a)[-1]) for a in arrays if a is not None and np.ndim(a) >= 2}
    if len(sizes) > 1:
        raise ValueError(f"batched parameters and states must share one batch size, got sizes {sizes}")
    return sizes.pop() if sizes else None


class _Forcing(NamedTuple):
    """The forcing table of one kernel call (a trace-time object).

    `values`: pytree with leaves (steps, stages, ..., B), the tabulated time-dependent
    terms at every phase of the step grid; `consts`: list of leaves (..., B), the
    u-independent, time-independent values the jaxpr route also hoists (empty for the
    model's hook); `field(t, u, p, values_at_stage, consts) -> F` the vector field given
    them."""

    values: Any
    consts: list
    field: Callable


class LaneFailures(NamedTuple):
    """Per-lane failure record of a tracked lane integration (traceable; a pytree).

    **Fields**: `period` (B,) int32: the period (0-based, counted from the start of the
    integration, transient included) in which the lane first became non-finite or
    beyond `max_abs`, −1 for a healthy lane; `start` (n, B): the lane's state at the start
    of the period before that one (of period 0 when it failed in period 0), where
    :meth:`LaneIntegrator.locate_failures` starts (a finite state that a step threw
    outside the model's range of validity at a period's end fails only in the next
    period); `prev` (n, B): the state at the start of the previous period (working
    storage)."""

    period: jnp.ndarray
    start: jnp.ndarray
    prev: jnp.ndarray


class LaneIntegrator(eqx.Module):
    """The fixed-step lane integrator of one flow model (see the module docstring).

    **Fields**: `model`; `t0` the phase of the section [model time]; `interval` the
    period of an autonomous flow [model time]; `max_abs` the bound beyond which a lane
    counts as blown up (these three are arrays, so new values do not recompile); `tab`
    the Butcher tableau; `steps` steps per period; `forcing_table` a
    :class:`~floodjax.lyapunov.ForcingTable`; `active_steps` ``None`` or a traced integer
    scalar 1 ≤ n ≤ `steps`: the steps per period actually taken (step τ/n; the
    remaining steps of the compiled loop are skipped by a ``lax.cond`` on the scalar, so
    they cost nothing and a new n does not recompile: parameter scans use it to give
    each chunk its own step count). Build it with :func:`make_lane_integrator`.
    """

    model: AbstractFlowModel
    t0: jnp.ndarray
    interval: jnp.ndarray
    max_abs: jnp.ndarray
    tab: _Tableau = eqx.field(static=True)
    steps: int = eqx.field(static=True)
    forcing_table: ForcingTable = eqx.field(static=True, default=ForcingTable.MODEL)
    active_steps: Optional[jnp.ndarray] = None

    def period_and_step(self, params):
        """(τ, h): the forcing period 2π/Ω (or `interval`) and the step τ/steps
        (τ/`active_steps` when given)."""
        omega = self.model.forcing_frequency(params)
        tau = self.interval if omega is None else 2.0 * jnp.pi / omega
        n = self.steps if self.active_steps is None else self.active_steps.astype(jnp.float64)
        return tau, tau / n

    # ---------------------------------------------------------------- forcing table
    def forcing(self, params, u) -> Optional[_Forcing]:
        """The forcing table for this lane batch (`u` (n, B)), or ``None`` (autonomous
        model, ``ForcingTable.NONE``, or a model that declares no forcing hook under
        ``ForcingTable.MODEL``). ``ForcingTable.JAXPR`` raises ``ValueError`` naming the
        model if the splitter fails."""
        model, mode = self.model, self.forcing_table
        if mode is ForcingTable.NONE or model.forcing_frequency(model.default_params()) is None:
            return None
        p1 = _tmap(lambda x: jnp.zeros((), x.dtype), params)
        t_ex = jnp.zeros(())
        if mode is ForcingTable.MODEL:
            if jax.eval_shape(model.forcing, t_ex, p1) is None:
                return None

            def known(t, p):
                return model.forcing(t, p), []

            def field(t, y, p, f, rc):
                return model.vector_field_given_forcing(t, y, p, f)
        else:
            split = jaxpr_forcing(model, jnp.zeros(u.shape[0], u.dtype), p1)
            known = split.known

            def field(t, y, p, rt, rc):
                return split.unknown(list(rt), list(rc), y, p)

        B = u.shape[-1]
        tau, h = self.period_and_step(params)
        s = used_stages(self.tab)
        c = jnp.asarray(self.tab.c[:s])
        hb = jnp.broadcast_to(h, (B,))
        times = self.t0 + (jnp.arange(self.steps, dtype=jnp.float64)[:, None, None] + c[None, :, None]) * hb[None, None, :]

        def one_lane(tl, p):  # tl: (steps, s) times of one lane
            return jax.vmap(jax.vmap(lambda t: known(t, p)))(tl)

        rt, rc = jax.vmap(one_lane, in_axes=(2, param_axes(params)), out_axes=-1)(times, params)
        # rt leaves: (steps, s, ..., B); rc leaves likewise but constant in t: keep one
        rc = [x[0, 0] for x in rc]
        return _Forcing(rt, rc, field)

    # ---------------------------------------------------------------- lane fields
    def _lane_fn(self, fn, h, forcing, in_y, params):
        """vmap over lanes of fn(targ, y, p, rc) with the stage argument targ = t or
        (t, tabulated values)."""
        t_ax = 0 if jnp.ndim(h) >= 1 else None
        if forcing is None:
            return jax.vmap(lambda t, y, p: fn(t, y, p, None), in_axes=(t_ax, in_y, param_axes(params)), out_axes=in_y)
        g = jax.vmap(fn, in_axes=((t_ax, -1), in_y, param_axes(params), -1), out_axes=in_y)
        return lambda ta, y, p: g(ta, y, p, forcing.consts)

    def _field(self, t_arg, u, p, rc, forcing):
        if forcing is None:
            return self.model.vector_field(t_arg, u, p)
        t, vals = t_arg
        return forcing.field(t, u, p, vals, rc)

    def state_field(self, params, h, forcing=None):
        """The vector field of the state on the lanes: (targ, u (n, B), p) -> (n, B)."""

        def fn(ta, u, p, rc):
            return self._field(ta, u, p, rc, forcing)

        return self._lane_fn(fn, h, forcing, 1, params)

    def tangent_field(self, params, h, k: int, divergence: bool, forcing=None):
        """The vector field of (state, k tangent vectors[, ∫ div F]) on the lanes; the
        tangent part ∂F/∂u · V comes from :func:`jax.linearize` of the model's field."""
        model = self.model

        def fn(ta, y, p, rc):
            u, V = y[0], y[1]
            fu, lin = jax.linearize(lambda x: self._field(ta, x, p, rc, forcing), u)
            JV = jnp.stack([lin(V[:, i]) for i in range(k)], axis=1)
            if divergence:
                t = ta if forcing is None else ta[0]
                return fu, JV, model.divergence(t, u, p)
            return fu, JV

        return self._lane_fn(fn, h, forcing, (1, 2, 0) if divergence else (1, 2), params)

    # ---------------------------------------------------------------- stepping
    def saltation_fn(self, params, h, n: int):
        """The model's saltation hook on the lanes (:meth:`~floodjax.models.base.
        AbstractFlowModel.saltation`): (t, u0 (n, B), u1 (n, B)) -> (n, n, B), or ``None``
        when the model's field is continuous (decided on abstract values)."""
        model = self.model
        p1 = _tmap(lambda x: jnp.zeros((), x.dtype), params)
        z = jnp.zeros((n,), jnp.float64)
        if jax.eval_shape(lambda: model.saltation(jnp.zeros(()), z, z, jnp.ones(()), p1)) is None:
            return None
        h_ax = 0 if jnp.ndim(h) >= 1 else None
        f = jax.vmap(model.saltation, in_axes=(h_ax, -1, -1, h_ax, param_axes(params)), out_axes=-1)
        return lambda t, u0, u1: f(t, u0, u1, h, params)

    def advance(self, field, y, params, h, forcing=None):
        """One period (interval): `steps` Runge–Kutta steps of `field` from the local
        time t0. For a tangent integration (`y` = (u, V[, ∫div F])) of a model with a
        switching surface (its :meth:`~floodjax.models.base.AbstractFlowModel.saltation`
        hook), every step that crosses the surface is followed by V ← V + (S − I) V, the
        saltation of the tangent (the jump of the flow's Jacobian that the linearised
        field does not contain; S at the crossing point, so the tangent's error is
        O(h) per crossing, as is the state's where the field jumps)."""
        tab = self.tab
        s = used_stages(tab)
        jump = self.saltation_fn(params, h, y[0].shape[0]) if isinstance(y, tuple) else None

        def body(y, xs):
            j, rt_j = xs
            # j >= 0 always holds; XLA cannot fold it, so the stage barriers stay
            # (flow.rk_step: each stage input is materialised once, 1.5–2.4× faster steps)
            barrier = j >= 0.0
            t = self.t0 + j * h
            stage_args = None
            if forcing is not None:
                stage_args = [(t + tab.c[i] * h if i else t, _tmap(lambda r: r[i], rt_j)) for i in range(s)]

            def step(y):
                y1 = rk_step(field, t, y, h, params, tab, stage_barrier=barrier, stage_args=stage_args)
                if jump is not None:
                    D = jump(t, y[0], y1[0])
                    y1 = (y1[0], y1[1] + jnp.einsum("ijb,jkb->ikb", D, y1[1])) + tuple(y1[2:])
                return y1

            if self.active_steps is None:
                return step(y), None
            return jax.lax.cond(j < self.active_steps, step, lambda y: y, y), None

        js = jnp.arange(self.steps, dtype=jnp.float64)
        y, _ = jax.lax.scan(body, y, (js, None if forcing is None else forcing.values))
        return y

    def guard(self, u):
        """NaN for lanes that are non-finite or beyond `max_abs` (they stay NaN)."""
        return jnp.where(self._good(u), u, jnp.nan)

    def _good(self, u):
        """(B,) bool: the lanes of `u` (n, B) that are finite and within `max_abs`."""
        return jnp.all(jnp.isfinite(u) & (jnp.abs(u) <= self.max_abs), axis=0)

    # ---------------------------------------------------------------- failure tracking
    @staticmethod
    def no_failures(u) -> LaneFailures:
        """An empty :class:`LaneFailures` for lanes `u` (n, B) at the start."""
        return LaneFailures(jnp.full(u.shape[-1:], -1, jnp.int32), jnp.full_like(u, jnp.nan), u)

    def track(self, fail: LaneFailures, m, u_prev, u_new, ok=None):
        """:meth:`guard` of `u_new`, the state after period `m` (a traced integer) that
        started at `u_prev`, recording lanes that fail in this period in `fail` (and,
        with `ok` (B,) bool, lanes whose other quantities, e.g. tangents, failed).
        Returns (guarded state, updated record)."""
        good = self._good(u_new)
        if ok is not None:
            good = good & ok
        newly = ~good & (fail.period < 0)
        rec = LaneFailures(jnp.where(newly, jnp.asarray(m, jnp.int32), fail.period),
                           jnp.where(newly[None], fail.prev, fail.start), u_prev)
        return jnp.where(good, u_new, jnp.nan), rec

    def run_tracked(self, params, u, n: int, fail: LaneFailures, m0=0, forcing=None):
        """:meth:`run` with failure tracking: `n` periods from `u`, the first one being
        period `m0` of the whole integration; returns (final state, record)."""
        if n == 0:
            return u, fail
        tau, h = self.period_and_step(params)
        if forcing is None:
            forcing = self.forcing(params, u)
        field = self.state_field(params, h, forcing)

        def body(c, m):
            u, fail = c
            return self.track(fail, m, u, self.advance(field, u, params, h, forcing)), None

        (u, fail), _ = jax.lax.scan(body, (u, fail), m0 + jnp.arange(n, dtype=jnp.int32))
        return u, fail

    def stroboscopic_tracked(self, params, u0, n_transient: int, n_samples: int):
        """:meth:`stroboscopic` with failure tracking: (samples (n_samples, n, B),
        :class:`LaneFailures`)."""
        forcing = self.forcing(params, u0)
        fail = self.no_failures(u0)
        u, fail = self.run_tracked(params, u0, n_transient, fail, 0, forcing)
        if n_samples == 1:
            return u[None], fail
        tau, h = self.period_and_step(params)
        field = self.state_field(params, h, forcing)

        def body(c, m):
            u, fail = c
            u, fail = self.track(fail, m, u, self.advance(field, u, params, h, forcing))
            return (u, fail), u

        (_, fail), us = jax.lax.scan(body, (u, fail), n_transient + jnp.arange(n_samples - 1, dtype=jnp.int32))
        return jnp.concatenate([u[None], us], axis=0), fail

    def locate_failures(self, params, fail: LaneFailures, *, refine: int = REFINE_FACTOR,
                        periods: int = REFINE_PERIODS) -> dict:
        """Where the failed lanes of `fail` failed, at step granularity: from the start of
        the period before the failed one (`fail.start`), integrated again once at the
        lanes' own step h for two periods (where the failure is) and once at
        h/`refine` for `periods` + 1 periods (does a finer step fail too?). A state
        counts as failed when it is non-finite, beyond `max_abs`, or the vector field
        is non-finite there (a model that refuses to evaluate outside its range of
        validity, as the box ship does). One state-only pass, run only when some lane
        failed (a ``lax.cond``), with the plain vector field (no forcing table: the
        finer steps fall between its phases).

        **Returns** a dict of lane arrays: ``period`` (B,) int32 (of the reported failure;
        −1: healthy), ``time`` (B,) [model time] of the last valid state, ``state`` (n,
        B) that state, ``next`` (n, B) the state one step later, ``rate`` (n, B) the
        vector field at ``state``, ``step`` (B,) the step used there, ``confirmed`` (B,)
        bool: the finer steps fail too (the location is then theirs). Healthy lanes:
        NaN, −1, False."""
        tau, h = self.period_and_step(params)
        n, B = fail.start.shape
        failed = fail.period >= 0
        hb = jnp.broadcast_to(h, (B,))
        taub = jnp.broadcast_to(tau, (B,))
        begin = jnp.maximum(fail.period - 1, 0)
        t_begin = self.t0 + begin.astype(jnp.float64) * taub
        n_coarse = 2 * (self.steps if self.active_steps is None else self.active_steps)
        n_fine = self.steps * refine * (periods + 1)
        tab = self.tab
        field = self.state_field(params, hb, None)

        def one_pass(hp, n_steps):
            def body(c, j):
                def step(c):
                    u, found, t_l, u_l, x_l, f_l, u_p, f_p, t_p = c
                    t = self.t0 + j * hp
                    f = field(t, u, params)
                    valid = jnp.all(jnp.isfinite(u) & (jnp.abs(u) <= self.max_abs) & jnp.isfinite(f), axis=0)
                    newly = ~valid & ~found
                    t_l = jnp.where(newly, t_p, t_l)
                    u_l = jnp.where(newly[None], u_p, u_l)
                    x_l = jnp.where(newly[None], u, x_l)
                    f_l = jnp.where(newly[None], f_p, f_l)
                    found = found | ~valid
                    u1 = rk_step(field, t, u, hp, params, tab, rolled=True)  # run once: cheap to compile
                    return (jnp.where(found[None], u, u1), found, t_l, u_l, x_l, f_l, u, f, t_begin + j * hp)

                # j == n_steps only checks the state the last step reached
                return jax.lax.cond(j <= n_steps, step, lambda c: c, c), None

            u0 = jnp.where(failed[None], fail.start, 0.0)
            nanv = jnp.full_like(u0, jnp.nan)
            c0 = (u0, ~failed, t_begin, u0, nanv, nanv, u0, nanv, t_begin)
            c, _ = jax.lax.scan(body, c0, jnp.arange(max(n_fine, 2 * self.steps) + 1, dtype=jnp.float64))
            return c[1:6]

        def locate(_):
            hs = jnp.stack([hb, hb / refine])
            ns = jnp.stack([jnp.asarray(n_coarse, jnp.int32), jnp.asarray(n_fine, jnp.int32)])
            found, t_l, u_l, x_l, f_l = jax.lax.map(lambda a: one_pass(a[0], a[1]), (hs, ns))
            conf = found[1] & failed

            def pick(a):
                return jnp.where(conf if a.ndim == 2 else conf[None], a[1], a[0])

            time = pick(t_l)
            per = begin + jnp.floor((time - t_begin) / taub + 1e-9).astype(jnp.int32)
            return dict(period=jnp.where(failed, per, -1), time=jnp.where(failed, time, jnp.nan),
                        state=jnp.where(failed[None], pick(u_l), jnp.nan),
                        next=jnp.where(failed[None], pick(x_l), jnp.nan),
                        rate=jnp.where(failed[None], pick(f_l), jnp.nan),
                        step=jnp.where(failed, jnp.where(conf, hb / refine, hb), jnp.nan), confirmed=conf)

        def healthy(_):
            nan_n = jnp.full((n, B), jnp.nan)
            return dict(period=jnp.full((B,), -1, jnp.int32), time=jnp.full((B,), jnp.nan), state=nan_n, next=nan_n,
                        rate=nan_n, step=jnp.full((B,), jnp.nan), confirmed=jnp.zeros((B,), bool))

        return jax.lax.cond(jnp.any(failed), locate, healthy, None)

    def run(self, params, u, n: int, forcing=None):
        """`n` periods of the state alone from `u` (n_state, B); returns the final
        (guarded) state (:meth:`run_tracked` without the record)."""
        return self.run_tracked(params, u, n, self.no_failures(u), 0, forcing)[0]

    def stroboscopic(self, params, u0, n_transient: int, n_samples: int):
        """The stroboscopic sampler: `n_samples` samples after `n_transient` periods,
        (n_samples, n_state, B); sample 0 is the state after the transient (`u0` itself
        when `n_transient` is 0), sample m the state m periods later
        (:meth:`stroboscopic_tracked` without the record)."""
        return self.stroboscopic_tracked(params, u0, n_transient, n_samples)[0]


#: XLA:CPU compile options of the lane kernels where they measured faster: XLA's older
#: elemental loop emitters instead of its fusion emitters (``xla_cpu_use_fusion_emitters``).
#: Measured (32 × 32 scans, 50 + 100 periods, Dopri8 at 10 steps per period, 2 cores,
#: CPU time, December 2026): λ1 of the flooded ship 0.50 → 0.25 s and of the box
#: 4.8 → 3.7 s (Tsit5 at the box's crossing steps 8.8 → 7.1 s), the box's 4-exponent
#: spectrum 14.1 → 8.7 s; but the flooded ship's spectrum 0.68 → 1.34 s, so it keeps
#: the default. Compilation is also shorter (box spectrum 19 → 13 s).
LEGACY_CPU_EMITTERS = {"xla_cpu_use_fusion_emitters": False}


def lane_compiler_options(model: AbstractFlowModel, n_tangents: int) -> Optional[dict]:
    """XLA compile options for a lane kernel of `model` with `n_tangents` tangent vectors
    (``None``: the defaults). On the CPU backend :data:`LEGACY_CPU_EMITTERS` for one
    tangent vector (λ1, any model) and for models that declare
    ``lane_cpu_legacy_emitters`` (the box ship); elsewhere ``None``. Run time only: the
    arithmetic is the same up to round-off."""
    if jax.default_backend() != "cpu":
        return None
    if n_tangents <= 1 or model.lane_cpu_legacy_emitters:
        return dict(LEGACY_CPU_EMITTERS)
    return None


def make_lane_integrator(
    model: AbstractFlowModel,
    *,
    steps_per_period: int,
    solver: diffrax.AbstractSolver = diffrax.Dopri8(),
    t0=0.0,
    interval=1.0,
    max_abs_state=1e6,
    forcing_table: ForcingTable = ForcingTable.MODEL,
    active_steps=None,
) -> LaneIntegrator:
    """A :class:`LaneIntegrator` for `model` (no input checks: the callers check their
    options). `t0`, `interval` and `max_abs_state` become float64 arrays, `active_steps`
    (``None`` or at most `steps_per_period`) an int32 scalar."""
    return LaneIntegrator(
        model=model.lane_model(),
        t0=jnp.asarray(t0, jnp.float64),
        interval=jnp.asarray(interval, jnp.float64),
        max_abs=jnp.asarray(max_abs_state, jnp.float64),
        tab=explicit_tableau(solver),
        steps=int(steps_per_period),
        forcing_table=forcing_table,
        active_steps=None if active_steps is None else jnp.asarray(active_steps, jnp.int32),
    )


def lane_integrator_from_options(model: AbstractFlowModel, options: LyapunovOptions,
                                 active_steps=None) -> LaneIntegrator:
    """The lane integrator a :class:`~floodjax.lyapunov.LyapunovOptions` asks for
    (`active_steps`: see :class:`LaneIntegrator`)."""
    return make_lane_integrator(
        model,
        steps_per_period=options.steps_per_period,
        solver=options.solver,
        t0=options.t0,
        interval=options.interval,
        max_abs_state=options.max_abs_state,
        forcing_table=options.forcing_table,
        active_steps=active_steps,
    )
