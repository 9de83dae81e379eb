"""Lyapunov spectra of flows and maps (Benettin et al. 1980; Shimada & Nagashima 1979).

The tangent dynamics come from JAX: for a flow du/dt = F(t, u, p) the k tangent vectors
obey dV/dt = ∂F/∂u · V, and floodjax evaluates ∂F/∂u · V with :func:`jax.linearize` of the
model's own vector field (no hand-written variational equations). The state and the k
tangent vectors are advanced together with a fixed-step explicit Runge–Kutta method (any
of diffrax's explicit tableaus, Dopri8 by default) and re-orthonormalised by a QR
factorisation (:func:`floodjax.lyapunov.qr.reorthonormalize`: modified Gram–Schmidt,
applied twice) once per forcing period — once per
`interval` for an autonomous flow. With R_ii the diagonal of the m-th factorisation,

    λ_i = (1 / (M τ)) Σ_{m=1..M} log R_ii^(m),     τ = 2π/Ω (or `interval`),

in exponents per unit time (1/s for the flooded ship), sorted largest first.

**Phases.** `n_transient` periods of the state alone (the tangent is not integrated: it
costs nothing there), `n_align` periods of state and tangent with re-orthonormalisation
but no averaging (the basis turns towards the Lyapunov vectors), and `n_average`
periods of averaging. The running averages at `history_points` checkpoints are the
convergence history.

**Speed.** Many parameter points are integrated as one batch in a structure-of-arrays
layout by the lane integrator (:mod:`floodjax.lyapunov.lanes`): the state is an (n, B)
array, the tangents (n, k, B), with the B lanes contiguous, so every operation of the
Runge–Kutta step is one vectorised loop over all lanes. All lanes share the step
sequence: fixed steps tied to the forcing period, `steps_per_period` per period. The
forcing is periodic, so the vector field is evaluated at the phase inside the current
period, t0 + (j + c_i) h, which is exact and keeps the argument of the forcing small,
and the model's forcing (its hook :meth:`~floodjax.models.base.AbstractFlowModel.forcing`)
is tabulated once per phase of the step grid (:class:`ForcingTable`).

**Failures.** A lane whose state becomes non-finite or exceeds `max_abs_state` is
frozen at NaN with a failure status; the other lanes are not affected. Where (period,
time, last valid state) and why (a too-coarse step, the motion leaving the model's range
of validity: ``Status.LEFT_VALIDITY_RANGE``, a blow-up) are on the result
(:mod:`~floodjax.lyapunov.failures`).

**Maps.** :func:`map_lyapunov_spectrum` does the same for a map u ↦ T(u, p): a floodjax
map model, a map in floodjax's protocol ``T(u, params) -> (u_next, status)`` (e.g.
:func:`floodjax.make_map` of a flow, or a data-driven model), or a plain function
``T(u, params) -> u_next``; exponents per iteration.

**Files.** :mod:`~floodjax.lyapunov.options` (:class:`LyapunovOptions`,
:class:`MapLyapunovOptions`, :class:`ForcingTable`), :mod:`~floodjax.lyapunov.results`
(:class:`LyapunovSpectrum`, :func:`kaplan_yorke_dimension`),
:mod:`~floodjax.lyapunov.qr` (the one QR re-orthonormalisation, shared with the
spectrum from data), :mod:`~floodjax.lyapunov.lanes` (the lane integrator that the
sweeps and scans use too), :mod:`~floodjax.lyapunov.timesplit` (the jaxpr splitter, the
fallback forcing table), :mod:`~floodjax.lyapunov.flow_kernel` and
:mod:`~floodjax.lyapunov.map_kernel` (the two kernels and their entry points),
:mod:`~floodjax.lyapunov.failures` (where and why a lane failed).

References: G. Benettin, L. Galgani, A. Giorgilli & J.-M. Strelcyn (1980), Meccanica 15,
9–30; I. Shimada & T. Nagashima (1979), Prog. Theor. Phys. 61, 1605–1616; reference
values: J. C. Sprott (2003), *Chaos and Time-Series Analysis*, Oxford UP, appendix A.
"""

from __future__ import annotations

import warnings

from .flow_kernel import flow_spectrum_lanes as flow_spectrum_lanes
from .flow_kernel import lyapunov_spectrum
from .lanes import LaneIntegrator as LaneIntegrator
from .lanes import batch_size as batch_size
from .lanes import lane_integrator_from_options
from .lanes import make_lane_integrator as make_lane_integrator
from .lanes import param_axes as param_axes
from .map_kernel import map_lyapunov_spectrum
from .options import ForcingTable, LyapunovOptions, MapLyapunovOptions
from .results import LyapunovSpectrum, kaplan_yorke_dimension
from .timesplit import TimeSplit as TimeSplit
from .timesplit import split_time_dependence as split_time_dependence

__all__ = [
    "ForcingTable",
    "LyapunovOptions",
    "LyapunovSpectrum",
    "MapLyapunovOptions",
    "kaplan_yorke_dimension",
    "lyapunov_spectrum",
    "map_lyapunov_spectrum",
]

_DEPRECATED = {"make_lane_system": ("lane_integrator_from_options", lane_integrator_from_options)}


def __getattr__(name):
    if name in _DEPRECATED:
        new, obj = _DEPRECATED[name]
        warnings.warn(f"floodjax.lyapunov.{name} is deprecated: use floodjax.lyapunov.{new}", DeprecationWarning,
                      stacklevel=2)
        return obj
    raise AttributeError(f"module 'floodjax.lyapunov' has no attribute {name!r}")
