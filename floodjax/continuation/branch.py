"""One-parameter continuation of period-N fixed points (the driver).

:func:`continue_branch` follows the solutions of T^N(u, p) = u in one parameter p by
pseudo-arclength continuation (Keller 1977, in *Applications of Bifurcation Theory*, ed.
Rabinowitz, 359–384) with the Newton–chord corrector of
:mod:`~floodjax.continuation.programs`, through folds, in both directions, until the
parameter bounds, the point budget, a closed loop or a failure at the minimum step. The
special points met on the way are detected and located by
:mod:`~floodjax.continuation.locate`; branch switching is
:mod:`~floodjax.continuation.switching`.
"""

from __future__ import annotations

import time
from typing import Callable, Optional

import numpy as np

from ..status import FloodjaxError, Status, status_message
from .driver import CollapseCheck, Runner, run_stats
from .locate import detect_on_branch
from .options import ContinuationOptions
from .problem import (
    Problem,
    check_direction,
    check_options,
    check_period,
    check_state,
    make_problem,
    parameter_bounds,
    validate_params,
)
from .results import Branch
from .system import ParamCodec, map_system

DEFAULT_OPTIONS = ContinuationOptions()


def continue_branch(
    system,
    params,
    u0,
    parameter: str,
    *,
    bounds,
    period: int = 1,
    options: ContinuationOptions = DEFAULT_OPTIONS,
    direction: str = "both",
    second_parameter: Optional[str] = None,
    progress: Optional[Callable[[str], None]] = None,
    throw: bool = False,
) -> Branch:
    """Continue the period-N fixed points of a map in one parameter.

    **Arguments**

    - `system`: a floodjax model (forced flow: its stroboscopic map with the fixed-step
      default integrator; map model), a :class:`~floodjax.continuation.system.MapSystem`,
      or a map function ``T(u, params) -> (u_next, status)`` wrapped with
      :func:`~floodjax.continuation.system.map_system`.
    - `params`: the parameters (an ``AbstractParams`` pytree or a dict of scalars); the
      continuation starts at ``params.<parameter>``.
    - `u0`: a period-N fixed point at the start, or a guess close enough for Newton's
      method (model units).
    - `parameter`: the name of the continued parameter; `bounds`: ``{parameter: (low,
      high)}`` (other known parameter names may be present and are ignored, so one dict
      serves branches and curves; a bare pair ``(low, high)`` is deprecated).
    - `period`: N (base-map iterates); `options`: :class:`ContinuationOptions`;
      `direction`: ``"both"``, ``"forward"`` (increasing parameter) or ``"backward"``.
    - `second_parameter`: the parameter in which the special points will later be
      continued as curves (optional). The points are then located with the same compiled
      extended-system program that :func:`~floodjax.continuation.curves.continue_curve`
      uses for that pair (held fixed here), which saves one compilation for flow models.
    - `progress`: called with a progress line now and then; `throw`: raise
      :class:`~floodjax.status.FloodjaxError` if an end is a failure.

    **Returns** a :class:`~floodjax.continuation.results.Branch`: every point's state,
    parameter value, multipliers, stability, Kawakami type and residual, and the located
    special points (G, I, H, branch points). A corrector failing at ``ds_min`` ends that
    direction with ``Status.STEP_SIZE_TOO_SMALL`` and keeps every point computed so far.

    **Raises** ``ValueError`` for an unknown parameter name, bounds not in increasing
    order or not containing the start, a bad `u0`, or a start that is not a fixed point
    (Newton from `u0` at the start value does not converge).
    """
    system = map_system(system)
    check_options(options)
    dirs = check_direction(direction)
    N = check_period(period)
    codec = ParamCodec(params)
    idx = codec.index(parameter)
    bnd = parameter_bounds(bounds, codec.names, where="continue_branch", required=(parameter,))
    lo, hi = bnd[parameter]
    idx2 = codec.dummy
    if second_parameter is not None:
        idx2 = codec.index(second_parameter)
        if idx2 == idx:
            raise ValueError(f"second_parameter must differ from the continued parameter {parameter!r}")
    q0 = float(codec.to_vec(params)[idx])
    if not (lo <= q0 <= hi):
        raise ValueError(f"the start value {parameter} = {q0:g} lies outside the bounds ({lo:g}, {hi:g})")
    validate_params(system, params, (parameter,))
    u = check_state(u0, system.n_state)
    pb = make_problem(system, params, N, options, idx2=idx2, bounds={parameter: (lo, hi)}, codec=codec)
    if options.detect and options.locate:
        # the program that locates special points compiles in the background while the
        # branch program compiles and runs (used at the first detection)
        pb.prog.prefetch_ext(idx, idx2)
    t_wall = time.perf_counter()
    start = start_point(pb, idx, u, q0, parameter)
    branch = run_branch(pb, idx, parameter, start, dirs, progress=progress, t_wall=t_wall)
    if throw and branch.status != Status.SUCCESS:
        raise FloodjaxError(branch.status, f"continue_branch({parameter})")
    return branch


def start_point(pb: Problem, idx: int, u: np.ndarray, q0: float, parameter: str) -> dict:
    """The corrected first point (``ValueError`` if Newton from `u` does not converge)."""
    n = pb.n
    e = np.zeros(n + 1)
    e[n] = 1.0
    z0 = np.concatenate([u, [q0]])
    out = pb.branch_step(idx, z0, e, q0, e, None, False)
    if int(out["status"]) != Status.SUCCESS:
        raise ValueError(
            f"u0 is not a period-{pb.period} fixed point at {parameter} = {q0:g}: Newton's method from u0 did not "
            f"converge ({Status(int(out['status'])).name}: {status_message(out['status'])}; residual "
            f"{float(out['res']):.3g}). Give a state closer to a fixed point (e.g. after simulating transients)"
        )
    return out


def run_branch(
    pb: Problem, idx, parameter, start, dirs, *, progress=None, skip_first=False, first_points=None, t_wall=None,
    extra_stats=None,
) -> Branch:
    """Continue from the converged point `start` in the directions `dirs` (±1) within
    ``pb.bounds``, detecting special points on every interval."""
    n = pb.n
    lo, hi = pb.bounds[parameter]
    results = {}
    runners = []
    for d in dirs:
        specials = []
        skip = {"first": skip_first}

        def on_interval(prev, new, k, specials=specials, skip=skip):
            if skip["first"]:
                skip["first"] = False
                return False
            if pb.options.detect:
                specials.extend(detect_on_branch(pb, idx, parameter, prev, new, k - 1))
            return False

        runner = Runner(
            lambda prev, zg, r, rt, tr, Jg, ch: pb.branch_step(idx, zg, r, rt, tr, Jg, ch),
            pb.options,
            [(n, lo, hi)],
            n_state=n,
            progress=progress,
            label=f"branch in {parameter} ({'+' if d > 0 else '-'})",
        )
        pts, status = runner.run(
            oriented(start, d), d * start["tangent"], on_interval, pb.options.max_points,
            terminate=collapse_check(pb, idx),
        )
        results[d] = (pts, status, specials)
        runners.append(runner)
    return assemble_branch(
        pb, parameter, results, runners, first_points=first_points, t_wall=t_wall, extra_stats=extra_stats
    )


def collapse_check(pb: Problem, idx1, idx2=None):
    """A :class:`~floodjax.continuation.driver.CollapseCheck` for even periods (else None)."""
    if pb.period % 2:
        return None
    n = pb.n
    M = np.int32(pb.period // 2)

    def half(z):
        pv = pb.pvec_at(idx1, z[n], idx2, None if idx2 is None else z[n + 1])
        u, _ = pb.prog.iterate(z[:n], pv, M)
        return np.max(np.abs(np.asarray(u) - z[:n]))

    return CollapseCheck(half)


_FLIP = np.array([-1.0, -1.0, 1.0, 1.0])


def oriented(point: dict, d: int) -> dict:
    """The point with its tangent (and the tangent-dependent test functions: fold and
    branch point) for continuation in direction d."""
    if d > 0:
        return point
    p = dict(point)
    p["tangent"] = -point["tangent"]
    p["tests"] = point["tests"] * _FLIP
    return p


def join_directions(results, n_prefix: int = 0):
    """The points of the backward and forward runs in one list along the arclength, the
    special points with their indices into it, and the number of backward points."""
    bpts, bst, bsp = results.get(-1, ([], Status.SUCCESS, []))
    fpts, fst, fsp = results.get(1, ([], Status.SUCCESS, []))
    if bpts and fpts:
        pts = list(reversed(bpts[1:])) + fpts
        nb = len(bpts) - 1
    elif bpts:
        pts = list(reversed(bpts))
        nb = len(bpts) - 1
    else:
        pts = list(fpts)
        nb = 0
    # backward specials: interval (k, k+1) in the backward list maps to (nb-k-1, nb-k)
    specials = [sp.replace(index=n_prefix + nb - sp.index - 1) for sp in bsp]
    specials += [sp.replace(index=n_prefix + nb + sp.index) for sp in fsp]
    order = np.argsort([sp.index + 0.5 for sp in specials], kind="stable")
    return pts, [specials[i] for i in order], nb, (bst, fst), bool(bpts), bool(fpts)


def assemble_branch(pb: Problem, parameter, results, runners, *, first_points=None, t_wall=None, extra_stats=None) -> Branch:
    n = pb.n
    prefix = list(first_points or [])
    pts, specials, nb, end_status, has_b, has_f = join_directions(results, len(prefix))
    allpts = prefix + pts
    Z = np.array([p["z"] for p in allpts]).reshape(len(allpts), n + 1)
    tang = np.array([p["tangent"] for p in allpts]).reshape(len(allpts), n + 1)
    tests = np.array([p["tests"] for p in allpts]).reshape(len(allpts), 4)
    # backward points were computed with tangents pointing backwards: orient along the array
    flip = slice(len(prefix), len(prefix) + (nb if has_f else len(pts)))
    if has_b:
        tang[flip] *= -1
        tests[flip] *= _FLIP
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(Z, axis=0), axis=1))]) if len(Z) else np.zeros(0)
    jac = np.array([p["J"] if p.get("J") is not None else np.full((n, n + 1), np.nan) for p in allpts])
    sys = pb.system
    stats = run_stats(runners)
    stats["n_points"] = len(allpts)
    if t_wall is not None:
        stats["wall_time_s"] = time.perf_counter() - t_wall
    stats.update(extra_stats or {})
    second = None if pb.idx2 == pb.codec.dummy else pb.codec.names[pb.idx2]
    return Branch(
        parameter=parameter,
        values=Z[:, n],
        states=Z[:, :n],
        multipliers=np.array([p["mu"] for p in allpts]).reshape(len(allpts), n),
        residuals=np.array([float(p["res"]) for p in allpts]),
        tangents=tang,
        tests=tests,
        arclength=arc,
        special_points=specials,
        period=pb.period,
        solution_period=sys.solution_period(pb.period),
        map_order=sys.order,
        state_names=sys.state_names,
        base_params=pb.codec.to_dict(pb.pvec),
        end_status=end_status,
        stats=stats,
        symmetric=sys.is_symmetric_solution(pb.period),
        description=sys.description,
        jacobians=jac.reshape(len(allpts), n, n + 1),
        bounds={parameter: pb.bounds[parameter]},
        second_parameter=second,
        options=pb.options,
        system=sys,
        params=pb.params,
    )
