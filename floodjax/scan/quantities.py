"""What a parameter scan computes at every point: :class:`ScanQuantity` and the built-in
quantities (the Lyapunov spectrum, the largest exponent, the stroboscopic spread and the
period of the stroboscopic response)."""

from __future__ import annotations

import dataclasses
import enum
from typing import ClassVar, Optional, Union

import diffrax
import equinox as eqx
import jax.numpy as jnp

from ..lyapunov.flow_kernel import flow_spectrum_lanes
from ..lyapunov.lanes import lane_compiler_options, lane_integrator_from_options, make_lane_integrator
from ..lyapunov.map_kernel import map_spectrum_lanes
from ..lyapunov.options import LyapunovOptions, MapLyapunovOptions, check_explicit_solver, check_ints
from ..lyapunov.results import convergence
from ..models.base import AbstractFlowModel, AbstractMapModel
from ..status import Status
from ..sweep import detect_period, stroboscopic_spread

__all__ = ["ScanQuantity", "Spectrum", "LargestExponent", "StroboscopicSpread", "Period", "make_quantity"]


class ScanQuantity(eqx.Module):
    """What a scan computes at every point.

    A quantity defines `outputs` (name -> per-point shape given the state dimension n)
    and a traceable `kernel(model, params, u0)` on a lane batch (parameters with leaves
    () or (B,), states (n, B)) that returns those outputs with the lane axis LAST plus
    ``status`` (B,). Subclasses are the built-in quantities; a new one is a small class.
    """

    name: ClassVar[str] = "quantity"
    #: whether :meth:`kernel_at_steps` exists (fixed-step Lyapunov quantities of flows):
    #: :func:`~floodjax.scan.parameter_scan` can then give every chunk its own steps per
    #: period (its `steps_per_period` argument)
    variable_steps: ClassVar[bool] = False
    #: whether the kernel of a flow model also returns ``failure``, the lanes'
    #: period-granular failure record (``period`` (B,), ``start`` (n, B):
    #: :class:`floodjax.lyapunov.lanes.LaneFailures`), and :meth:`lane_integrator` the
    #: integrator that ran them: the scan then locates and classifies its failed points
    #: (:func:`floodjax.lyapunov.failures.explain_lane_failures`) and keeps where and why
    #: they failed (:attr:`ScanResult.failure`)
    records_failures: ClassVar[bool] = False

    def lane_integrator(self, model, steps_per_period=None):
        """The :class:`~floodjax.lyapunov.LaneIntegrator` the kernel runs (at
        `steps_per_period`, a chunk's count, when given): for quantities that record
        failures."""
        raise NotImplementedError(f"{type(self).__name__} records no lane failures")

    def outputs(self, n: int) -> dict:
        raise NotImplementedError

    def kernel(self, model, params, u0) -> dict:
        raise NotImplementedError

    def compiler_options(self, model, n: int) -> Optional[dict]:
        """XLA compile options for this quantity's kernel on `model` (state size `n`);
        ``None`` (this default): JAX's defaults."""
        return None

    def kernel_at_steps(self, model, params, u0, steps_per_period) -> dict:
        """:meth:`kernel` at `steps_per_period` fixed steps per period (a traced int32
        scalar, at most the options' ``steps_per_period``, which is the compiled bound)."""
        raise NotImplementedError(f"{type(self).__name__} has no per-chunk step count")

    def with_max_steps(self, steps_per_period: int) -> "ScanQuantity":
        """A copy whose options' ``steps_per_period`` is `steps_per_period` (the compiled
        bound of :meth:`kernel_at_steps`)."""
        raise NotImplementedError(f"{type(self).__name__} has no per-chunk step count")

    def n_steps(self, model) -> int:
        """Integration steps (map iterations) per point, for the scan's ``stats``
        (0 when the quantity does not say)."""
        return 0

    def describe(self) -> dict:
        """JSON description (goes into the manifest and the fingerprint)."""
        d = {"name": self.name}
        for f in dataclasses.fields(self):
            d[f.name] = _describe(getattr(self, f.name))
        return d

    def default_plot(self) -> str:
        """The output drawn by default in a heat map."""
        return next(iter(self.outputs(1)))


def _describe(v):
    if isinstance(v, eqx.Module):
        return {"type": type(v).__name__, **{f.name: _describe(getattr(v, f.name)) for f in dataclasses.fields(v)}}
    if isinstance(v, enum.Enum):
        return v.value
    if isinstance(v, (int, float, str, bool)) or v is None:
        return v
    return repr(v)


SpectrumOptions = Union[LyapunovOptions, MapLyapunovOptions]


def _spectrum_out(model, params, u0, opts: SpectrumOptions, k: int, active_steps=None):
    if isinstance(model, AbstractMapModel):
        return map_spectrum_lanes(model, params, u0, k, opts)
    if not isinstance(opts, LyapunovOptions):
        raise TypeError(f"a flow model needs LyapunovOptions, got {type(opts).__name__}")
    system = lane_integrator_from_options(model, opts, active_steps)
    return flow_spectrum_lanes(
        system, params, u0, k=k, n_transient=opts.n_transient, n_align=opts.n_align, n_average=opts.n_average,
        history_points=opts.history_points, divergence=opts.divergence,
    )


def _spectrum_steps(model, opts: SpectrumOptions) -> int:
    n = opts.n_transient + opts.n_align + opts.n_average
    if isinstance(model, AbstractMapModel):
        return n
    return n * opts.steps_per_period


def _check_spectrum_options(options) -> None:
    if not isinstance(options, (LyapunovOptions, MapLyapunovOptions)):
        raise TypeError(f"options must be a LyapunovOptions (or MapLyapunovOptions for maps), got {type(options).__name__}")


class Spectrum(ScanQuantity):
    """The Lyapunov spectrum (all exponents, or `options.n_exponents`) at every point.

    `options`: :class:`~floodjax.lyapunov.LyapunovOptions` (flows; its transient,
    alignment and averaging counts serve maps too) or
    :class:`~floodjax.lyapunov.MapLyapunovOptions` (maps). Outputs: ``exponents`` (k,)
    [1/s], ``convergence`` (k,) (change of the running average over the second half of
    the run), ``final_state`` (n,), and with ``options.divergence`` the
    ``mean_divergence``.
    """

    options: SpectrumOptions = LyapunovOptions()
    name: ClassVar[str] = "spectrum"
    variable_steps: ClassVar[bool] = True
    records_failures: ClassVar[bool] = True

    def __check_init__(self):
        _check_spectrum_options(self.options)

    def _k(self, n):
        return n if self.options.n_exponents is None else self.options.n_exponents

    def _divergence(self) -> bool:
        return isinstance(self.options, LyapunovOptions) and self.options.divergence

    def compiler_options(self, model, n):
        if not isinstance(model, AbstractFlowModel):
            return None
        return lane_compiler_options(model, self._k(n))

    def outputs(self, n):
        k = self._k(n)
        out = {"exponents": (k,), "convergence": (k,), "final_state": (n,)}
        if self._divergence():
            out["mean_divergence"] = ()
        return out

    def kernel(self, model, params, u0):
        return self.kernel_at_steps(model, params, u0, None)

    def with_max_steps(self, steps_per_period):
        return dataclasses.replace(self, options=self.options.replace(steps_per_period=int(steps_per_period)))

    def kernel_at_steps(self, model, params, u0, steps_per_period):
        out = _spectrum_out(model, params, u0, self.options, self._k(u0.shape[0]), steps_per_period)
        res = {"exponents": out["exponents"], "convergence": convergence(out["history"]), "final_state": out["state"],
               "status": out["status"]}
        if "failure" in out:
            res["failure"] = out["failure"]
        if self._divergence() and "mean_divergence" in out:
            res["mean_divergence"] = out["mean_divergence"]
        return res

    def lane_integrator(self, model, steps_per_period=None):
        return lane_integrator_from_options(model, self.options, steps_per_period)

    def n_steps(self, model) -> int:
        return _spectrum_steps(model, self.options)

    def default_plot(self):
        return "lambda1"


class LargestExponent(ScanQuantity):
    """Only λ1 (one tangent vector instead of n). Its kernel compiles with XLA:CPU's loop
    emitters (:func:`~floodjax.lyapunov.lanes.lane_compiler_options`), which halve its
    cost on the flooded ship. Measured on the flooded ship (benchmarks/bench_lyapunov.py,
    200 + 500 periods, Dopri8 at 10 steps per period, 2 CPU devices; figures in
    docs/lyapunov.md): about a third of the cost of the full 4-exponent spectrum (before
    the emitter choice 0.50–0.66) — not a quarter, because the state-only transient (200
    of the 700 periods), the state's own stages and the per-period overheads are not
    reduced.
    Outputs: ``lambda1`` [1/s], ``convergence``, ``final_state``."""

    options: SpectrumOptions = LyapunovOptions()
    name: ClassVar[str] = "lambda1"
    variable_steps: ClassVar[bool] = True
    records_failures: ClassVar[bool] = True

    def __check_init__(self):
        _check_spectrum_options(self.options)

    def compiler_options(self, model, n):
        return lane_compiler_options(model, 1) if isinstance(model, AbstractFlowModel) else None

    def outputs(self, n):
        return {"lambda1": (), "convergence": (), "final_state": (n,)}

    def kernel(self, model, params, u0):
        return self.kernel_at_steps(model, params, u0, None)

    def with_max_steps(self, steps_per_period):
        return dataclasses.replace(self, options=self.options.replace(steps_per_period=int(steps_per_period)))

    def kernel_at_steps(self, model, params, u0, steps_per_period):
        opts = self.options.replace(n_exponents=1)
        if isinstance(opts, LyapunovOptions):
            opts = opts.replace(divergence=False)
        out = _spectrum_out(model, params, u0, opts, 1, steps_per_period)
        res = {"lambda1": out["exponents"][0], "convergence": convergence(out["history"])[0],
               "final_state": out["state"], "status": out["status"]}
        if "failure" in out:
            res["failure"] = out["failure"]
        return res

    def lane_integrator(self, model, steps_per_period=None):
        return lane_integrator_from_options(model, self.options, steps_per_period)

    def n_steps(self, model) -> int:
        return _spectrum_steps(model, self.options)


class _Strobe(ScanQuantity):
    n_transient: int = 200
    n_samples: int = 64
    steps_per_period: int = 30
    solver: diffrax.AbstractSolver = diffrax.Dopri8()
    t0: float = 0.0
    max_abs_state: float = 1e6
    records_failures: ClassVar[bool] = True

    def _check_common(self):
        check_ints(self, (("n_transient", 0), ("n_samples", 1), ("steps_per_period", 1)))
        check_explicit_solver(self.solver)

    def __check_init__(self):
        self._check_common()

    def lane_integrator(self, model, steps_per_period=None):
        return make_lane_integrator(model, steps_per_period=self.steps_per_period, solver=self.solver, t0=self.t0,
                                    max_abs_state=self.max_abs_state)

    def _samples(self, model, params, u0):
        if not isinstance(model, AbstractFlowModel) or model.forcing_frequency(model.default_params()) is None:
            raise ValueError(f"{self.name} needs a periodically forced flow model")
        s, fail = self.lane_integrator(model).stroboscopic_tracked(params, u0, self.n_transient, self.n_samples)
        return s, {"period": fail.period, "start": fail.start}

    def n_steps(self, model) -> int:
        return (self.n_transient + self.n_samples - 1) * self.steps_per_period


class StroboscopicSpread(_Strobe):
    """max − min of one state component over `n_samples` stroboscopic samples after
    `n_transient` periods: 0 for a period-1 response. Output ``spread`` in the state's
    units (radians for φ; plots convert angle states to degrees)."""

    component: int = 0
    name: ClassVar[str] = "spread"

    def outputs(self, n):
        return {"spread": (), "final_state": (n,)}

    def kernel(self, model, params, u0):
        s, fail = self._samples(model, params, u0)
        ok = jnp.all(jnp.isfinite(s), axis=(0, 1))
        st = jnp.where(ok, Status.SUCCESS, Status.NONFINITE).astype(jnp.int32)
        return {"spread": jnp.where(ok, stroboscopic_spread(s, self.component), jnp.nan), "final_state": s[-1], "status": st,
                "failure": fail}


class Period(_Strobe):
    """The period N of the stroboscopic response (1, 2, 4, ...; 0 when no period up to
    `max_period` repeats to `tol`: quasi-periodic or chaotic). Output ``period``
    (int, −1 for a failed point)."""

    max_period: int = 16
    tol: float = 1e-6
    name: ClassVar[str] = "period"

    def __check_init__(self):
        self._check_common()
        if not (isinstance(self.max_period, int) and self.max_period >= 1):
            raise ValueError(f"max_period must be an integer >= 1, got {self.max_period!r}")
        if self.n_samples < 2 * self.max_period:
            raise ValueError(f"Period needs n_samples >= 2*max_period = {2 * self.max_period}, got {self.n_samples}")
        if not (self.tol > 0):
            raise ValueError(f"tol must be > 0, got {self.tol!r}")

    def outputs(self, n):
        return {"period": (), "final_state": (n,)}

    def kernel(self, model, params, u0):
        s, fail = self._samples(model, params, u0)
        per = detect_period(s, self.max_period, self.tol)
        st = jnp.where(per >= 0, Status.SUCCESS, Status.NONFINITE).astype(jnp.int32)
        return {"period": per, "final_state": s[-1], "status": st, "failure": fail}


_QUANTITIES = {"spectrum": Spectrum, "lambda1": LargestExponent, "spread": StroboscopicSpread, "period": Period}


def make_quantity(name: str, **kwargs) -> ScanQuantity:
    """A built-in quantity by name: ``"spectrum"``, ``"lambda1"``, ``"spread"``,
    ``"period"`` (keyword arguments go to its constructor, which checks them)."""
    if name not in _QUANTITIES:
        raise ValueError(f"unknown scan quantity {name!r}; known: {', '.join(_QUANTITIES)}")
    return _QUANTITIES[name](**kwargs)
