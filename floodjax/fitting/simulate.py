"""Free-decay simulation: release from a heel angle at zero velocity, no waves.

Two integrators produce a simulated record at the sample times of a measurement, both
differentiable with forward-mode autodiff (the efficient mode for least-squares
Jacobians: many residuals, few parameters):

- ``"fixed"`` (default): floodjax's fused explicit Runge–Kutta step
  (:func:`floodjax.flow.rk_step` over a diffrax Butcher tableau, Dormand–Prince 5(4) by
  default) with ``n_sub`` equal sub-steps between consecutive samples, in one
  ``lax.scan``. The step grid is tied to the sampling grid, so the sample times are step
  boundaries (no interpolation) and timing jitter of the record is followed exactly;
- ``"adaptive"``: ``diffrax.diffeqsolve`` with a PID controller and ``SaveAt(ts=...)``,
  differentiated with ``diffrax.ForwardMode``.

Free decay means A1 = 0: the wave moment is switched off here whatever the parameters
say. For :class:`~floodjax.models.FloodedShip` ρ = 0 is the intact ship (the water
coordinate decouples, see the model's docstring); :class:`~floodjax.models.RollModel`
is the one-degree-of-freedom intact-ship model.
"""

from __future__ import annotations

import math
from typing import Optional

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..flow import DOPRI5_TABLEAU, IntegratorOptions, Trajectory, explicit_tableau, rk_step, solve_between
from ..models.base import AbstractFlowModel, AbstractParams, params_are_concrete
from ..status import Status
from .records import DecayRecord, decay_record

#: largest |λ| h accepted when choosing the number of fixed sub-steps per sample
#: (|λ| the largest modulus of the linearised eigenvalues); with Dormand–Prince 5(4) this
#: keeps the global error of a 60 s decay below 1e-5 of the amplitude (see docs/decay.md)
MAX_LAMBDA_H = 0.2



def default_tableau_solver():
    """``diffrax.Dopri5()``, the fixed-step fits' default Runge–Kutta method (diffrax is
    imported on first use, not with the module: about 0.4 s of every command)."""
    import diffrax

    return diffrax.Dopri5()


def __getattr__(name):  # ``DEFAULT_TABLEAU_SOLVER`` (former module constant), resolved on first use
    if name == "DEFAULT_TABLEAU_SOLVER":
        return default_tableau_solver()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def free_decay_params(params: AbstractParams) -> AbstractParams:
    """The parameters with the wave moment switched off (A1 = 0), if the model has one."""
    return params.replace(A1=0.0) if "A1" in type(params).names() else params


def release_state(model: AbstractFlowModel, phi_r, **others) -> jnp.ndarray:
    """The state vector at release: ``phi = phi_r`` [rad], other states by name
    (``theta=``, ``phi_dot=``, ...; default 0: zero velocity, water surface level)."""
    names = model.state_names
    unknown = [k for k in others if k not in names]
    if unknown:
        raise ValueError(f"unknown state name(s) {unknown} for {type(model).__name__}; states are {names}")
    vals = {n: 0.0 for n in names}
    vals["phi"] = phi_r
    vals.update(others)
    return jnp.stack([jnp.asarray(vals[n], dtype=jnp.float64) for n in names])


def sample_solve(f, args, y0, t0, ts, n_sub: int, tab):
    """States at the sample times ``ts`` of ``y' = f(t, y, args)`` from ``y(t0) = y0``.

    ``n_sub`` equal explicit Runge–Kutta steps (tableau `tab`, see
    :func:`floodjax.flow.explicit_tableau`) between ``t0`` and ``ts[0]`` and between
    consecutive samples; the intervals may differ (timing jitter), and a zero interval is
    a no-op. Pure and traceable. With a Python ``int`` `n_sub` it is forward- and
    reverse-mode differentiable; `n_sub` may also be an integer array (the sub-step loop
    is then a ``while_loop``: one compilation serves every `n_sub`, forward mode only).

    **Returns** an array of shape ``(len(ts), len(y0))``.
    """
    tprev = jnp.concatenate([jnp.reshape(t0, (1,)), ts[:-1]])

    static = isinstance(n_sub, int)

    def body(y, tt):
        ta, tb = tt
        h = (tb - ta) / n_sub
        if static and n_sub == 1:
            y = rk_step(f, ta, y, h, args, tab)
        else:  # a loop, not unrolled: the compiled program does not grow with n_sub
            y = jax.lax.fori_loop(0, n_sub, lambda j, yy: rk_step(f, ta + j * h, yy, h, args, tab), y)
        return y, y

    _, ys = jax.lax.scan(body, y0, (tprev, ts))
    return ys


def adaptive_solve(model, params, y0, t0, ts, *, rtol: float, atol: float, solver=None, max_steps: int = 100_000):
    """States at ``ts`` by ``diffrax.diffeqsolve`` (adaptive PID steps, ``ForwardMode``
    adjoint, through :func:`floodjax.flow.solve_between`); returns ``(ys, result)``. Pure
    and traceable."""
    import diffrax

    opts = IntegratorOptions(
        solver=solver if solver is not None else diffrax.Dopri5(), rtol=rtol, atol=atol, max_steps=max_steps
    )
    sol = solve_between(model, params, y0, t0, ts[-1], options=opts, saveat=diffrax.SaveAt(ts=ts))
    return sol.ys, sol.result


@eqx.filter_jit
def _state_jacobian(model, params, u):
    return jax.jacfwd(lambda v: model.vector_field(0.0, v, params))(u)


def max_eigenvalue_modulus(model: AbstractFlowModel, params, u) -> float:
    """Largest modulus of the eigenvalues of ∂F/∂u at state ``u`` (a concrete float)."""
    J = _state_jacobian(model, params, jnp.asarray(u, dtype=jnp.float64))
    return float(np.max(np.abs(np.linalg.eigvals(np.asarray(J)))))


def substeps_for(model: AbstractFlowModel, params, states, dt: float, *, max_lambda_h: float = MAX_LAMBDA_H) -> int:
    """Number of fixed sub-steps per sampling interval `dt` so that |λ|max·h ≤ max_lambda_h,
    with |λ|max the largest linearised eigenvalue modulus over the given `states`."""
    lam = max(max_eigenvalue_modulus(model, params, u) for u in states)
    return max(1, int(math.ceil(lam * dt / max_lambda_h - 1e-9)))


@eqx.filter_jit
def _fixed_jit(model, params, u0, t0, ts, n_sub, tab):
    # n_sub arrives as an array (filter_jit traces arrays): one compilation for all n_sub
    ys = sample_solve(model.vector_field, params, u0, t0, ts, n_sub, tab)
    ok = jnp.all(jnp.isfinite(ys))
    return jnp.where(ok, ys, jnp.nan), jnp.where(ok, Status.SUCCESS, Status.NONFINITE).astype(jnp.int32)


@eqx.filter_jit
def _adaptive_jit(model, params, u0, t0, ts, rtol, atol, solver, max_steps):
    from ..flow import diffrax_status

    ys, result = adaptive_solve(model, params, u0, t0, ts, rtol=rtol, atol=atol, solver=solver, max_steps=max_steps)
    status = diffrax_status(result, ys[-1])
    return jnp.where(jnp.isfinite(ys), ys, jnp.nan), status


def simulate_decay(
    model: AbstractFlowModel,
    params: Optional[AbstractParams],
    ts,
    phi_r: float,
    *,
    t_release: Optional[float] = None,
    state: Optional[dict] = None,
    method: str = "adaptive",
    n_sub: Optional[int] = None,
    solver=None,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    max_steps: int = 200_000,
) -> Trajectory:
    """A free decay: release from roll angle `phi_r` at `t_release` with zero velocity, A1 = 0.

    **Arguments**

    - `model`, `params` (default: the model's defaults); the wave moment is switched off.
    - `ts`: the output times [s] (increasing; all ≥ `t_release`).
    - `phi_r`: the roll angle at release [rad].
    - `t_release`: release time [s] (default ``ts[0]``).
    - `state`: other components of the release state by name, e.g.
      ``{"theta": 0.01, "phi_dot": 0.0}`` (default zero: at rest, water surface level).
    - `method`: ``"adaptive"`` (diffrax PID, default, tolerances `rtol`/`atol`, solver
      `solver` default Dopri8) or ``"fixed"`` (`n_sub` sub-steps per output interval,
      default chosen from the linearised eigenvalues; tableau of `solver`, default
      Dopri5).

    **Returns** a :class:`~floodjax.flow.Trajectory` (``status`` tells success).

    **Raises** ``ValueError`` for bad parameters, a bad state or bad times.
    """
    params = model.default_params() if params is None else params
    params = free_decay_params(params)
    ts = np.asarray(ts, dtype=float)
    if ts.ndim != 1 or ts.size < 1 or not np.all(np.isfinite(ts)):
        raise ValueError("ts must be a non-empty 1-d array of finite times")
    if ts.size > 1 and not np.all(np.diff(ts) > 0):
        raise ValueError("ts must be strictly increasing")
    t0 = float(ts[0]) if t_release is None else float(t_release)
    if not math.isfinite(t0) or t0 > ts[0] + 1e-12 * max(1.0, abs(t0)):
        raise ValueError(f"t_release must be finite and <= ts[0] = {ts[0]:g}, got {t_release!r}")
    if not math.isfinite(float(phi_r)):
        raise ValueError(f"phi_r must be finite, got {phi_r!r}")
    u0 = release_state(model, float(phi_r), **(state or {}))
    if params_are_concrete(params):
        model.validate(params)
        model.check_state(u0)
    if method == "fixed":
        tab = DOPRI5_TABLEAU if solver is None else explicit_tableau(solver)
        if tab is None:
            raise ValueError(f"method='fixed' needs an explicit Runge–Kutta solver, got {type(solver).__name__}")
        if n_sub is None:
            dt = float(np.max(np.diff(np.concatenate([[t0], ts]))))
            n_sub = substeps_for(model, params, [u0], dt)
        if not (isinstance(n_sub, int) and n_sub >= 1):
            raise ValueError(f"n_sub must be an integer >= 1, got {n_sub!r}")
        ys, status = _fixed_jit(model, params, u0, t0, jnp.asarray(ts), jnp.asarray(n_sub), tab)
        stats = {"num_steps": n_sub * ts.size}
    elif method == "adaptive":
        IntegratorOptions(rtol=rtol, atol=atol, max_steps=max_steps)  # checks the values
        ys, status = _adaptive_jit(
            model, params, u0, t0, jnp.asarray(ts), rtol, atol, solver if solver is not None else IntegratorOptions().solver,
            max_steps,
        )
        stats = {}
    else:
        raise ValueError(f"method must be 'adaptive' or 'fixed', got {method!r}")
    return Trajectory(ts=jnp.asarray(ts), us=ys, status=status, stats=stats, state_names=model.state_names)


def synthetic_decay_record(
    model: AbstractFlowModel,
    params: Optional[AbstractParams] = None,
    *,
    phi_r_deg: float,
    duration: float = 60.0,
    rate: float = 20.0,
    noise_deg: float = 0.05,
    seed: int = 0,
    measure_theta: bool = False,
    rest: float = 0.0,
    quantum_deg: float = 0.0,
    offset_deg: float = 0.0,
    drift_deg_per_s: float = 0.0,
    state: Optional[dict] = None,
    name: str = "synthetic",
) -> DecayRecord:
    """A synthetic roll-decay measurement from a model with known coefficients.

    The model is held at `phi_r_deg` for `rest` seconds, released at zero velocity and
    simulated with adaptive Dopri8 at rtol 1e-10 (independent of the fixed-step
    integrator the identification uses); then Gaussian noise of `noise_deg` rms (fixed
    `seed`), a roll-sensor offset `offset_deg`, a linear roll drift and a quantisation to
    steps of `quantum_deg` are applied, in that order. θ is measured (same noise) when
    `measure_theta`.

    **Returns** a :class:`DecayRecord` sampled at `rate` Hz for `duration` seconds.
    """
    if not (duration > 0 and rate > 0 and noise_deg >= 0 and rest >= 0 and quantum_deg >= 0):
        raise ValueError("need duration > 0, rate > 0, noise_deg >= 0, rest >= 0, quantum_deg >= 0")
    n = int(round(duration * rate))
    t = np.arange(n) / rate
    after = t >= rest
    traj = simulate_decay(model, params, t[after], math.radians(phi_r_deg), t_release=rest, state=state)
    if int(traj.status) != Status.SUCCESS:
        raise RuntimeError(f"synthetic decay simulation failed: status {int(traj.status)}")
    us = np.asarray(traj.us)
    names = model.state_names
    phi = np.full(n, math.radians(phi_r_deg))
    phi[after] = us[:, names.index("phi")]
    theta = None
    if measure_theta:
        if "theta" not in names:
            raise ValueError(f"{type(model).__name__} has no theta state to measure")
        theta = np.full(n, float((state or {}).get("theta", 0.0)))
        theta[after] = us[:, names.index("theta")]
    rng = np.random.default_rng(seed)

    def measure(x, roll):
        y = np.degrees(x) + noise_deg * rng.standard_normal(n)
        if roll:
            y = y + offset_deg + drift_deg_per_s * t
        if quantum_deg > 0:
            y = quantum_deg * np.round(y / quantum_deg)
        return y

    return decay_record(t, measure(phi, True), theta=None if theta is None else measure(theta, False), units="deg", name=name)
