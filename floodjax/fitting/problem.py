"""The compiled part of the decay fit: the residual of all records as a function of the
unknowns, minimised by Levenberg–Marquardt in one jitted program.

**Problem.** Records r = 1..R, each with its own model (a
:class:`~floodjax.models.RollModel` or a :class:`~floodjax.models.FloodedShip`) and fixed
parameters. The unknowns (:class:`Free`) are *shared* model parameters (one value for
every record whose model has them), *per-record* model parameters, the release state of
each record and optionally a linear drift of each roll sensor. The residuals are
(simulated − measured)/w_c over the samples of each record from its start to the end of
its analysed part, for every measured channel c, with w_c the channel's weight (noise or
residual level).

**Parametrisation.** Coefficients that must be positive (bounds [0, ∞) in the model's
parameter class) are fitted as logarithms, the others as scaled differences from their
start values: v_j = p0_j·exp(y_j) or v_j = p0_j + scale_j·y_j.

**Compilation.** :class:`Problem` is the static structure (models, channels, which
unknowns, integrator, optimiser): it keys the compilation cache, so fits that differ only
in data, start values, weights or the number of sub-steps (a traced integer) share one
compiled program; record names are not part of it, and records are padded to a few
lengths (:func:`bucket`).
"""

from __future__ import annotations

import dataclasses
import math

import equinox as eqx
import jax
import jax.numpy as jnp

from ..solvers.least_squares import LevenbergMarquardtOptions, levenberg_marquardt
from ..status import Status
from .options import Integrator, Optimizer
from .simulate import adaptive_solve, sample_solve


@dataclasses.dataclass(frozen=True)
class Free:
    """One unknown of the fit (static description, with its display name)."""

    name: str  # display name, e.g. "nu_phi", "phi_eq[intact]", "phi_r[flooded]"
    kind: str  # "model" | "state" | "drift"
    key: str  # model parameter name or state name
    records: tuple  # indices of the records it applies to
    log: bool  # fitted as a logarithm
    units: str
    angle: bool  # shown in degrees (rad -> deg, rad/s -> deg/s)


@dataclasses.dataclass(frozen=True)
class FreeCore:
    """What the compiled fit needs to know about one unknown (no display names, so that
    fits of differently named records share a compilation)."""

    kind: str
    key: str
    records: tuple
    log: bool


class Problem(eqx.Module):
    """Static structure of a fit (hashable: it keys the compilation cache)."""

    models: tuple = eqx.field(static=True)
    channels: tuple = eqx.field(static=True)  # per record: tuple of state indices measured
    drift_channel: tuple = eqx.field(static=True)  # per record: index into channels of phi
    free: tuple = eqx.field(static=True)
    state_slots: tuple = eqx.field(static=True)  # per free: state index (or -1)
    integrator: Integrator = eqx.field(static=True)
    tab: object = eqx.field(static=True)
    solver: object = eqx.field(static=True)
    rtol: float = eqx.field(static=True)
    atol: float = eqx.field(static=True)
    lm: LevenbergMarquardtOptions = eqx.field(static=True)
    optimizer: Optimizer = eqx.field(static=True)


def bucket(n: int) -> int:
    """Padded length for `n` samples: 2^k·{1, 1.25, 1.5, 1.75} (≤ 25 % padding), so that
    records of similar length share one compilation."""
    if n <= 64:
        return 64
    k = int(math.floor(math.log2(n)))
    for f in (1.0, 1.25, 1.5, 1.75, 2.0):
        m = int(round(f * 2**k))
        if m >= n:
            return m
    return 2 ** (k + 1)


def values(prob: Problem, y, p0, scale):
    """The natural values of the unknowns from the fitted coordinates `y`."""
    out = []
    for j, fp in enumerate(prob.free):
        out.append(p0[j] * jnp.exp(y[j]) if fp.log else p0[j] + scale[j] * y[j])
    return jnp.stack(out)


def _record_params(prob: Problem, r, v, base_params, base_u0):
    upd = {}
    u0 = base_u0[r]
    drift = jnp.asarray(0.0)
    for j, fp in enumerate(prob.free):
        if r not in fp.records:
            continue
        if fp.kind == "model":
            upd[fp.key] = v[j]
        elif fp.kind == "state":
            u0 = u0.at[prob.state_slots[j]].set(v[j])
        else:
            drift = v[j]
    p = base_params[r].replace(**upd) if upd else base_params[r]
    return p, u0, drift


def _simulate_record(prob: Problem, r, p, u0, t0, ts, n_sub):
    model = prob.models[r]
    if prob.integrator == Integrator.FIXED:
        # n_sub is traced (an array): fits that differ only in it share one compilation
        return sample_solve(model.vector_field, p, u0, t0, ts, n_sub, prob.tab)
    ys, _ = adaptive_solve(model, p, u0, t0, ts, rtol=prob.rtol, atol=prob.atol, solver=prob.solver)
    return ys


def _predictions(prob: Problem, v, arrays):
    """Simulated measured channels per record: list of (n_channels, N) arrays."""
    base_params, base_u0, t0s, tss = arrays["params"], arrays["u0"], arrays["t0"], arrays["ts"]
    out = []
    for r in range(len(prob.models)):
        p, u0, drift = _record_params(prob, r, v, base_params, base_u0)
        ys = _simulate_record(prob, r, p, u0, t0s[r], tss[r], arrays["n_sub"][r])
        ch = jnp.stack([ys[:, i] for i in prob.channels[r]])
        ch = ch.at[prob.drift_channel[r]].add(drift * (tss[r] - t0s[r]))
        out.append(ch)
    return out


def _residuals(prob: Problem, v, arrays):
    preds = _predictions(prob, v, arrays)
    res = []
    for r, pr in enumerate(preds):
        w = arrays["weights"][r][:, None]
        res.append(((pr - arrays["data"][r]) * arrays["mask"][r] / w).reshape(-1))
    return jnp.concatenate(res)


def _fit_core(prob: Problem, arrays, y0, p0, scale):
    def fn(y, args):
        return _residuals(prob, values(prob, y, p0, scale), args)

    if prob.optimizer == Optimizer.OPTIMISTIX:
        import optimistix as optx  # (imported where used: optimistix and lineax cost ~0.1 s)

        solver = optx.LevenbergMarquardt(rtol=prob.lm.rtol, atol=prob.lm.rtol)
        sol = optx.least_squares(fn, solver, y0, arrays, options={"jac": "fwd"}, max_steps=prob.lm.max_steps, throw=False)
        y = sol.value
        status = jnp.where(
            sol.result == optx.RESULTS.successful,
            Status.SUCCESS,
            jnp.where(sol.result == optx.RESULTS.nonlinear_max_steps_reached, Status.NEWTON_NOT_CONVERGED, Status.NONFINITE),
        )
        steps = sol.stats["num_steps"]
        jy = jax.jacfwd(lambda yy: fn(yy, arrays))(y)
        r = fn(y, arrays)
    else:
        sol = levenberg_marquardt(fn, y0, arrays, options=prob.lm)
        y, r, jy, status, steps = sol.value, sol.residuals, sol.jacobian, sol.status, sol.stats["num_steps"]
    v = values(prob, y, p0, scale)
    # the Jacobian in the natural parameters (for the covariance) by the chain rule
    # through the reparametrisation: dv/dy = v for a logarithm, the scale otherwise
    dvdy = jnp.stack([v[j] if fp.log else scale[j] for j, fp in enumerate(prob.free)])
    J = jy / dvdy
    # the simulated channels from the residuals (no second simulation in the program):
    # r = (prediction − data)·mask/w, and only the unmasked samples are used later
    preds, k = [], 0
    for rr in range(len(prob.models)):
        d = arrays["data"][rr]
        n = d.size
        preds.append(d + r[k : k + n].reshape(d.shape) * arrays["weights"][rr][:, None])
        k += n
    finite = jnp.all(jnp.isfinite(r)) & jnp.all(jnp.isfinite(J))
    status = jnp.where(finite, status, Status.NONFINITE).astype(jnp.int32)
    return y, v, r, J, preds, status, steps


#: the one compiled entry point of the fit
fit_program = eqx.filter_jit(_fit_core)
