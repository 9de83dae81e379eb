"""What the continuation engine continues: a map in floodjax's protocol, and its parameters.

The engine works on any smooth map ``T(u, params) -> (u_next, status)``
(:func:`floodjax.make_map`'s protocol): a Poincaré map of a forced flow, a map model
(Hénon, logistic, ...) or a function written by a user. :class:`MapSystem` wraps such a
*base map* with its state size and names; a period-N solution is a fixed point of the N-th
iterate of the base map.

**The default integrator for flows** is the fixed-step 8th-order Dormand–Prince method with
:data:`DEFAULT_STEPS_PER_PERIOD` = 60 steps per forcing period
(``IntegratorOptions(steps_per_period=60)``, through :func:`floodjax.flow.fixed_step_solve`).
With fixed steps the numerical map is an exactly smooth function of (u, p), so Newton
converges to round-off and the test functions are smooth; with adaptive steps the step
sequence jumps as the parameters change and the map is only piecewise smooth at the level
of the tolerance. Accuracy of one forcing period of the flooded ship (max-norm error
against 1000 steps per period, at attractor states for A0 ∈ {0, 1}, A1 ∈ {0.1, 0.4, 0.8}, the larger of the calibrated and the provisional
coefficients; :data:`floodjax.models.flooded_ship.MAP_ERROR_TABLE`, measured as
``benchmarks/bench_continuation.py --accuracy`` does):

| steps/period | Ω = 1.0 | Ω = 1.5 | Ω = 2.0 | Ω = 3.5 | Ω ≥ 5 |
|---|---|---|---|---|---|
| 10 | 1.2 | 3.3e-3 | 4.6e-4 | 1.2e-5 | ≤ 2.0e-8 |
| 16 | 4.4e-3 | 2.3e-4 | 7.4e-6 | 1.5e-7 | ≤ 6.4e-10 |
| 20 | 5.7e-4 | 4.3e-5 | 1.1e-6 | 1.8e-8 | ≤ 1.1e-10 |
| 30 | 1.8e-5 | 1.4e-6 | 3.4e-8 | 4.2e-10 | ≤ 4.6e-12 |
| 40 | 1.4e-6 | 1.2e-7 | 3.0e-9 | 3.3e-11 | ≤ 5.0e-13 |
| 60 | 3.4e-8 | 4.2e-9 | 9.9e-11 | 1.1e-12 | ≤ 2.1e-14 |
| 80 | 2.4e-9 | 4.1e-10 | 8.9e-12 | 1.0e-13 | round-off |

60 steps keep the map error below 5e-9 over the Ω range of the paper's Figs 10–11
(Ω ≳ 1.5 rad/s) and near 1e-12 from Ω = 3.5 upward, far below the accuracy at which
bifurcation values are read off the figures; from Ω = 3.5, 30 steps (half the cost) keep
it below 1e-9. ``model.steps_per_period(params, accuracy)`` reads this table.

**Symmetry.** At A0 = 0 the flooded ship (and any odd forced oscillator) is invariant
under (u, t) ↦ (−u, t + π/Ω). The stroboscopic map is then T = Q∘Q with the *half-period
map* Q(u) = −φ_{t0→t0+π/Ω}(u) (:func:`half_period_map`). Symmetric period-1 solutions are
fixed points of Q; a multiplier −1 of ∂Q/∂u is the symmetry-breaking pitchfork of T (its
multiplier +1 there is a branch point, not a fold), and switching at it (period doubling of
Q) lands on the asymmetric period-1 solutions (period-2 points of Q). Continuing with Q as
the base map turns every bifurcation of the symmetric problem into a generic one.
"""

from __future__ import annotations

import math
from typing import Callable, Optional

import jax
import jax.numpy as jnp
import numpy as np

from ..compilation_cache import persistent_filter_jit, stable_key
from ..flow import IntegratorOptions, fixed_step_solve, integrate, model_switch
from ..models.base import AbstractFlowModel, AbstractMapModel, AbstractParams, float64_array
from ..poincare import _with_status, iterate, make_map, resolve_period
from ..status import Status

#: default fixed steps per forcing period of the continuation integrator (see module docs)
DEFAULT_STEPS_PER_PERIOD = 60


def default_integrator() -> IntegratorOptions:
    """``IntegratorOptions(steps_per_period=60)``: fixed-step Dopri8 (see module docs)."""
    return IntegratorOptions(steps_per_period=DEFAULT_STEPS_PER_PERIOD)


class MapSystem:
    """A base map T1 in floodjax's protocol and what the engine needs to know about it.

    **Arguments**

    - `base`: ``T1(u, params) -> (u_next, status)`` (or ``-> u_next``), pure and
      traceable; a period-N solution is a fixed point of T1^N.
    - `n_state`: the state size; `state_names` (optional).
    - `order`: the number of base iterates per forcing period (1; 2 for the half-period
      symmetric map Q of :func:`half_period_map`, T = Q∘Q).
    - `key`: a hashable key that identifies the map (compiled programs are cached by it;
      default: the identity of `base`).
    - `description`: shown in results and files.

    Build one with :func:`map_system` rather than directly.
    """

    def __init__(
        self,
        base: Callable,
        n_state: int,
        *,
        state_names: Optional[tuple] = None,
        order: int = 1,
        key=None,
        description: str = "",
        model=None,
        symmetry_check: Optional[Callable] = None,
        base_rolled: Optional[Callable] = None,
    ):
        if not callable(base):
            raise TypeError(f"base must be a callable T(u, params), got {type(base).__name__}")
        if not (isinstance(n_state, int) and n_state >= 1):
            raise ValueError(f"n_state must be an integer >= 1, got {n_state!r}")
        if order not in (1, 2):
            raise ValueError(f"order must be 1 or 2, got {order!r}")
        self._raw = base
        self._base = _with_status(base)
        self.n_state = n_state
        self.state_names = tuple(state_names) if state_names else tuple(f"u{i}" for i in range(n_state))
        if len(self.state_names) != n_state:
            raise ValueError(f"state_names must have {n_state} entries, got {len(self.state_names)}")
        self.order = order
        self.key = ("fn", id(base), base) if key is None else key
        self.description = description or getattr(base, "__name__", "map")
        self.model = model
        self.symmetry_check = symmetry_check
        self._rolled = base_rolled

    def base_for_programs(self, u, params):
        """The same map for the compiled continuation programs
        (:mod:`~floodjax.continuation.programs`): for flow models with fixed steps an
        integrator whose Runge–Kutta stages run in a loop instead of unrolled (the same
        arithmetic up to the order of summation, ~1e-15 per step). Measured on the
        flooded ship (README branch, 2 shared cores, CPU seconds): the first use of the
        branch and extended-system programs compiles in about half the time of the
        unrolled stages (16 s against 33 s) at about 2.4 times the run time per step,
        which the model's accuracy hook (:meth:`~floodjax.models.base.AbstractFlowModel.steps_per_period`:
        30 instead of 60 steps at Ω = 3.5) more than pays back. Other maps: `base`."""
        if self._rolled is None:
            return self.base(u, params)
        return self._rolled(u, params)

    #: former name of :meth:`base_for_programs` (third-derivative programs used it first)
    base_for_high_order = base_for_programs

    def base(self, u, params):
        """T1(u, params) -> (u_next, status) (status SUCCESS/NONFINITE added if missing)."""
        return self._base(u, params)

    def __call__(self, u, params):
        """The base map in floodjax's protocol (a :class:`MapSystem` is a map ``T``)."""
        return self._base(u, params)

    def solution_period(self, period: int) -> int:
        """The period (in forcing periods) of a fixed point of T1^N (N = `period` base-map
        iterates): N for order 1; for the half-period map N/2 (N even) or N (N odd: a
        symmetric solution)."""
        if self.order == 1:
            return int(period)
        return int(period) // 2 if period % 2 == 0 else int(period)

    def is_symmetric_solution(self, period: int) -> bool:
        """True for fixed points of Q^N with N odd (symmetric solutions)."""
        return self.order == 2 and period % 2 == 1

    def __hash__(self):
        return hash(self.key)

    def __eq__(self, other):
        return isinstance(other, MapSystem) and self.key == other.key

    def __repr__(self):
        return f"MapSystem({self.description}, n_state={self.n_state}, order={self.order})"


def map_system(
    system,
    *,
    options: Optional[IntegratorOptions] = None,
    t0: float = 0.0,
    n_state: Optional[int] = None,
    state_names: Optional[tuple] = None,
    symmetric: bool = False,
) -> MapSystem:
    """A :class:`MapSystem` from a floodjax model or a map function.

    **Arguments**

    - `system`: a forced flow model (its stroboscopic map, integrated with `options`;
      default :func:`default_integrator`), a map model, a :class:`MapSystem` (returned
      as is), or a function ``T(u, params) -> (u_next, status)`` / ``-> u_next`` (then
      `n_state` is required).
    - `t0`: phase of the Poincaré section [s].
    - `symmetric`: use the half-period symmetric map Q of :func:`half_period_map`
      (forced flow models only).

    **Raises** ``TypeError``/``ValueError`` for anything else.
    """
    if isinstance(system, MapSystem):
        return system
    if isinstance(system, AbstractFlowModel):
        opts = default_integrator() if options is None else options
        if not isinstance(opts, IntegratorOptions):
            raise TypeError(f"options must be IntegratorOptions, got {type(opts).__name__}")
        if symmetric:
            return half_period_map(system, options=opts, t0=t0)
        T = make_map(system, period=1, t0=float(t0), options=opts)
        return MapSystem(
            T,
            system.n_state,
            state_names=system.state_names,
            key=("flow", system, opts, float(t0)),
            description=f"{type(system).__name__} stroboscopic map (t0={float(t0):g})",
            model=system,
            base_rolled=_rolled_flow_map(system, opts, float(t0), 1.0, 1),
        )
    if symmetric:
        raise ValueError("symmetric=True needs a forced flow model (the half-period map)")
    if isinstance(system, AbstractMapModel):
        T = make_map(system, period=1)
        return MapSystem(
            T, system.n_state, state_names=system.state_names, key=("map", system), description=type(system).__name__,
            model=system,
        )
    if callable(system):
        if n_state is None:
            raise ValueError("a map function needs n_state (the size of its state vector)")
        return MapSystem(system, int(n_state), state_names=state_names)
    raise TypeError(f"expected a floodjax model, a MapSystem or a map function, got {type(system).__name__}")


def check_half_period_symmetry(model: AbstractFlowModel, params, *, n_samples: int = 16, rtol: float = 1e-10) -> float:
    """Largest relative violation of F(t + π/Ω, −u) = −F(t, u) at random states and times.

    Returns the violation; :func:`half_period_map` requires it below `rtol`.
    """
    omega = float(model.forcing_frequency(params))
    rng = np.random.default_rng(1234)
    us = rng.uniform(-0.5, 0.5, size=(n_samples, model.n_state))
    ts = rng.uniform(0.0, 2 * math.pi / omega, size=n_samples)
    worst = 0.0
    for t, u in zip(ts, us):
        a = np.asarray(model.vector_field(t, jnp.asarray(u), params))
        b = np.asarray(model.vector_field(t + math.pi / omega, jnp.asarray(-u), params))
        worst = max(worst, float(np.max(np.abs(a + b)) / (1.0 + np.max(np.abs(a)))))
    return worst


def half_period_map(model: AbstractFlowModel, *, options: Optional[IntegratorOptions] = None, t0: float = 0.0) -> MapSystem:
    """The half-period symmetric map Q(u) = −φ_{t0 → t0+π/Ω}(u) of a forced flow whose
    vector field satisfies F(t + π/Ω, −u) = −F(t, u) (the flooded ship at A0 = 0, the
    unforced-bias Duffing oscillator). T = Q∘Q is the stroboscopic map.

    With fixed steps the half period gets ``steps_per_period // 2`` steps (`options` must
    have an even ``steps_per_period``). The symmetry is checked on the parameters given to
    the continuation routines (``ValueError`` if they break it).

    **Reference**: Swift & Wiesenfeld 1984, *Phys. Rev. Lett.* 52, 705 (symmetric orbits
    of Z2-symmetric forced oscillators break symmetry before they period-double).
    """
    if not isinstance(model, AbstractFlowModel) or model.forcing_frequency(model.default_params()) is None:
        raise TypeError("half_period_map needs a periodically forced flow model")
    opts = default_integrator() if options is None else options
    n_half = None
    if opts.fixed:
        if opts.steps_per_period % 2:
            raise ValueError(f"the half-period map needs an even steps_per_period, got {opts.steps_per_period}")
        n_half = opts.steps_per_period // 2
    t0 = float(t0)

    def Q(u, params):
        half = jnp.pi / model.forcing_frequency(params)
        u1, st = integrate(model, params, u, t0, t0 + half, options=opts, n_fixed_steps=n_half)
        return -u1, st

    def check(params):
        v = check_half_period_symmetry(model, params)
        if v > 1e-10:
            raise ValueError(
                f"{type(model).__name__} is not symmetric under (u, t) -> (-u, t + pi/Omega) at these parameters "
                f"(relative violation {v:.2e}); the half-period map needs e.g. A0 = 0"
            )

    return MapSystem(
        Q,
        model.n_state,
        state_names=model.state_names,
        base_rolled=_rolled_flow_map(model, opts, t0, 0.5, -1),
        order=2,
        key=("half", model, opts, t0),
        description=f"{type(model).__name__} half-period symmetric map (t0={t0:g})",
        model=model,
        symmetry_check=check,
    )


def _rolled_flow_map(model, opts: IntegratorOptions, t0: float, fraction: float, sign: int):
    """sign·φ_{t0 → t0 + fraction·2π/Ω} with the fixed-step tableau of `opts` and the
    stages of each step in a loop (:func:`floodjax.flow.fixed_step_solve`,
    ``rolled=True``; a switching surface of the model located in the steps as in
    :func:`floodjax.flow.integrate`); None for adaptive options or solvers without a tableau."""
    if not opts.fixed:
        return None
    tab = opts.tableau
    if tab is None:
        return None
    n_steps = int(round(opts.steps_per_period * fraction))

    def T(u, params):
        t1 = t0 + fraction * 2.0 * jnp.pi / model.forcing_frequency(params)
        y1 = fixed_step_solve(model.vector_field, t0, t1, u, params, n_steps, tab, rolled=True,
                              switch=model_switch(model, u, params))
        st = jnp.where(jnp.all(jnp.isfinite(y1)), Status.SUCCESS, Status.NONFINITE).astype(jnp.int32)
        return sign * y1, st

    return T


def iterate_map(system, params, u0, period: Optional[int] = None, *, n_iterates: Optional[int] = None):
    """T1^N(u0): N = `period` base-map iterates from `u0` (e.g. to let transients decay
    before continuation starts); `n_iterates` is the deprecated former name of `period`.
    One compiled program per map (N is traced). Returns ``(u, status)`` (a NumPy array
    and a :class:`~floodjax.status.Status`).
    """
    system = map_system(system)
    if n_iterates is not None:
        N = resolve_period(period, n_iterates, "n_iterates", "iterate_map")
    elif isinstance(period, (int, np.integer)) and not isinstance(period, bool) and period == 0:
        N = 0
    else:
        N = resolve_period(period, None, "", "iterate_map")
    u = float64_array(u0)  # (jnp.asarray of a NumPy state would dispatch a program)
    if N == 0:
        return np.asarray(u), Status.SUCCESS
    text = stable_key(system.key)
    if text is not None and all(isinstance(x, (np.ndarray, jax.Array)) for x in jax.tree_util.tree_leaves(params)):
        # a floodjax model with array parameters: the traced program persists across
        # processes (compilation_cache.persistent_filter_jit)
        _ITERATE_SYSTEMS.setdefault(text, system)
        v, st = _iterate_persistent(u, params, float64_array(N, np.int32), text)
        return np.asarray(v), Status(int(st))
    key = ("iterate", system.key)
    f = _ITERATE.get(key)
    if f is None:
        f = _ITERATE[key] = jax.jit(lambda u, params, n: iterate(system.base_for_programs, u, params, n))
    v, st = f(u, params, float64_array(N, np.int32))
    return np.asarray(v), Status(int(st))


_ITERATE: dict = {}
#: maps by their stable key (the static argument of the persistent iterate program)
_ITERATE_SYSTEMS: dict = {}


def _iterate_keyed(u, params, n, system_text):
    return iterate(_ITERATE_SYSTEMS[system_text].base_for_programs, u, params, n)


_iterate_persistent = persistent_filter_jit(_iterate_keyed, "continuation.iterate_map")


class ParamCodec:
    """Parameters as a flat float64 vector (plus one unused slot at the end, the index
    `dummy` that stands for "no second parameter"), so that the compiled programs take
    every parameter value as one traced array and a new value never recompiles. The
    programs rebuild the model's own pytree from it (:meth:`unflatten`); the continued
    parameters are picked by *static* index (one program per parameter or pair, see
    :mod:`~floodjax.continuation.programs`).

    Works for :class:`~floodjax.models.base.AbstractParams` pytrees and for dicts of
    scalars. ``ValueError`` for non-scalar leaves.
    """

    def __init__(self, params):
        leaves, treedef = jax.tree_util.tree_flatten(params)
        if isinstance(params, AbstractParams):
            names = type(params).names()
        elif isinstance(params, dict):
            names = tuple(sorted(params))
        else:
            paths = jax.tree_util.tree_flatten_with_path(params)[0]
            names = tuple(jax.tree_util.keystr(p).strip(".[]'\"") for p, _ in paths)
        if len(names) != len(leaves):
            raise ValueError("could not name every parameter leaf; use an AbstractParams subclass or a dict")
        for nm, leaf in zip(names, leaves):
            a = np.asarray(leaf)
            if a.ndim != 0:
                raise ValueError(f"parameter {nm!r} must be a scalar for continuation, got shape {a.shape}")
            if not np.isfinite(a):
                raise ValueError(f"parameter {nm!r} must be finite, got {a!r}")
        self.names = tuple(names)
        self.treedef = treedef
        self.size = len(names)
        self.dummy = self.size  # index of the unused slot

    def index(self, name: str) -> int:
        if not isinstance(name, str):
            raise TypeError(f"a parameter name must be a string, got {name!r}")
        if name not in self.names:
            raise ValueError(f"unknown parameter name {name!r}; known parameters: {', '.join(self.names)}")
        return self.names.index(name)

    def to_vec(self, params) -> np.ndarray:
        leaves = jax.tree_util.tree_leaves(params)
        return np.concatenate([np.asarray(leaves, dtype=np.float64).reshape(-1), [0.0]])

    def unflatten(self, vec):
        return jax.tree_util.tree_unflatten(self.treedef, [vec[i] for i in range(self.size)])

    def to_dict(self, vec) -> dict:
        v = np.asarray(vec)
        return {n: float(v[i]) for i, n in enumerate(self.names)}

    @property
    def key(self):
        return (self.treedef, self.names)
