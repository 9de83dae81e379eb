"""Gradient-based identification of damping (and restoring) coefficients from free decays.

:func:`fit_decay` simulates each record from its start with the model, differentiates the
simulation with forward-mode autodiff through the integrator, and minimises the misfit
by Levenberg–Marquardt (:func:`floodjax.solvers.levenberg_marquardt`, or optimistix's),
started from the classic analysis of each record. The compiled part (residuals,
parametrisation, the solve) is in :mod:`floodjax.fitting.problem`; the options in
:mod:`floodjax.fitting.options`; the result in :mod:`floodjax.fitting.result`.

What happens around the solve, in order:

1. **Windows and starts.** Each record gets its classic analysis
   (:func:`~floodjax.fitting.analyse_decay` with its :class:`DecayWindow`): release,
   analysed part (ending where the free decay ends), equilibrium. Start values come
   from it (ω0 from the period, ν_φ and ν_q from (a, b) by Himeno's relations, k3 from
   the period–amplitude slope via the Lindstedt relation, the offset and, for the
   flooded ship, the constant moment A0 from the equilibrium the decay tends to); a
   flooded-ship record must oscillate about a stable equilibrium of its parameters, or
   the error says why not (a heeling moment, a bistable restoring moment).
2. **Linear means linear.** Damping coefficients of the roll model that are not fitted
   are zero unless the parameters were given (the model's illustrative defaults are not
   data); every coefficient that is held fixed is listed in `DecayFit.fixed`.
3. **Multi-start.** A fit is poor when it failed, when its roll residual exceeds five
   noise levels *and* 5 % of the release amplitude, or when the simulated record settles
   at another level than the measured one (the other well of a lolling ship). Then up
   to `multistart` further starts are tried (the positive coefficients ×3, ÷3, the other
   model parameters one scale down and up, the positive coefficients ×10, ÷10, then
   random combinations), and the best is kept.
4. **Integration accuracy.** After a fixed-step fit the record is re-simulated with twice
   the sub-steps; if the change exceeds 1 % of the residual level, the sub-steps are
   doubled and the fit repeated (up to three times); if it still does, the status is
   ``INTEGRATION_FAILED`` with the reason.
5. **Uncertainty** (Seber & Wild 1989, *Nonlinear regression*, §2.1; Bates & Watts 1988,
   §2.3): covariance s²(JᵀJ)⁻¹ with J the Jacobian of the weighted residuals in the
   natural parameters; the AR(1) allowance for correlated residuals; and a block
   bootstrap over roll cycles (:func:`floodjax.solvers.block_bootstrap`), which also
   sees model error that varies from cycle to cycle (docs/decay.md compares them on the
   KVLCC2 record and says which to quote).
6. **Identifiability** (Brun, Reichert & Künsch 2001, *Water Resour. Res.* 37, 1015;
   :func:`floodjax.solvers.identifiability`): collinear groups (collinearity index above
   `max_collinearity`, default 30) with the member to drop, relative standard errors
   above `max_rel_se` (default 50 %), parameters that end on their bound (a positive
   coefficient driven towards 0), correlations beyond ±0.99. Example: from a roll-only
   record of a lightly flooded ship, ν_θ trades off against ν_φ; adding an intact
   record, or the measured θ, separates them.
7. **Residual spectrum** (:mod:`floodjax.fitting.diagnose`): a peak away from the roll
   frequency and its harmonics is another mode beating with the roll.
"""

from __future__ import annotations

import dataclasses
import math
import time as _time
import warnings as _warnings
from typing import Optional, Sequence

import jax.numpy as jnp
import numpy as np

from ..flow import DOPRI5_TABLEAU, explicit_tableau
from ..models.base import AbstractFlowModel, AbstractParams
from ..models.flooded_ship import FloodedShip, static_equilibria
from ..models.roll import RollModel
from ..solvers.diagnostics import (
    ar1_inflation,
    block_bootstrap,
    correlation_matrix,
    gauss_newton_covariance,
    identifiability,
    lag1_autocorrelation,
)
from ..solvers.least_squares import LevenbergMarquardtOptions, levenberg_marquardt as _generic_lm
from ..status import FloodjaxError, Status, status_name
from .classic import ClassicDecay, analyse_decay, estimate_noise
from .diagnose import cycle_labels, residual_peak
from .options import DecayFitOptions, DecayWindow, DriftFit, Integrator, Optimizer
from .problem import Free, FreeCore, Problem, bucket, fit_program
from .records import as_records
from .result import DecayFit
from .simulate import (
    MAX_LAMBDA_H,
    _fixed_jit,
    default_tableau_solver,
    free_decay_params,
    release_state,
    substeps_for,
)

#: parameters fitted by default, per model class: (shared, per record)
DEFAULT_FIT = {
    RollModel: (("omega0", "nu_phi", "nu_q"), ("phi_eq",)),
    FloodedShip: (("nu_phi", "nu_theta"), ()),
}
#: coefficients that shape the model and are reported in `DecayFit.fixed` when not fitted
_SHAPE = {
    RollModel: ("omega0", "nu_phi", "nu_q", "nu_c", "k3", "k5", "phi_eq"),
    FloodedShip: ("rho", "nu_phi", "nu_theta", "A0", "gamma2", "gamma4", "alpha0"),
}
#: damping terms of the roll model that are zero unless fitted or given
_ROLL_OPTIONAL_DAMPING = ("nu_q", "nu_c")

_UNSET = object()


def levenberg_marquardt(fn, y0, *, tol: float = 1e-7, max_steps: int = 200):
    """Deprecated: use :func:`floodjax.solvers.levenberg_marquardt` (which takes
    ``fn(y, args)`` and returns a :class:`~floodjax.solvers.LeastSquaresSolution`).

    Minimise ½‖fn(y)‖²; returns ``(y, r, J, code, n_steps)`` with code 0 (converged),
    1 (step budget used up) or 2 (non-finite)."""
    _warnings.warn(
        "floodjax.fitting.levenberg_marquardt is deprecated; use floodjax.solvers.levenberg_marquardt "
        "(fn(y, args), returns a LeastSquaresSolution)",
        DeprecationWarning,
        stacklevel=2,
    )
    sol = _generic_lm(lambda y, _: fn(y), y0, None, options=LevenbergMarquardtOptions(rtol=tol, max_steps=max_steps))
    code = jnp.where(sol.status == Status.SUCCESS, 0, jnp.where(sol.status == Status.NEWTON_NOT_CONVERGED, 1, 2))
    return sol.value, sol.residuals, sol.jacobian, code, sol.stats["num_steps"]


# ----------------------------------------------------------------------------- helpers
def _as_list(x, n, what):
    if isinstance(x, (list, tuple)) and not isinstance(x, DecayWindow):
        if len(x) != n:
            raise ValueError(f"{what}: give one per record ({n}), got {len(x)}")
        return list(x)
    return [x] * n


def _is_intact_like(model, params) -> bool:
    return isinstance(model, RollModel) or (isinstance(model, FloodedShip) and float(params.rho) == 0.0)


def _classic_starts(model, params, c: ClassicDecay, fit_names) -> dict:
    """Start values the classic analysis gives for this record's model (trusted ones)."""
    out = {}
    zeta = max(c.zeta, 1e-4)
    if isinstance(model, RollModel):
        k3_fit = "k3" in fit_names
        if k3_fit:
            w0 = 2.0 * math.pi / c.backbone_period
            out["k3"] = -8.0 * w0**2 * c.backbone_slope / 3.0
        else:
            w0 = c.omega0
        out["omega0"] = w0
        A = float(np.median(c.amplitudes))
        nu_phi, nu_q, nu_c = c.nu_phi, c.nu_q, c.nu_c
        if "nu_q" not in fit_names and "nu_c" not in fit_names:
            nu_phi = 2.0 * zeta * w0  # all damping in the linear term
        # positive coefficients start positive and carry at least a fifth of the
        # equivalent damping (a start at ~0 would be far away on the logarithmic scale)
        out["nu_phi"] = max(nu_phi, 0.2 * 2.0 * zeta * w0)
        out["nu_q"] = max(nu_q, 0.2 * zeta * 3.0 * math.pi / (4.0 * A))
        out["nu_c"] = max(nu_c, 0.2 * zeta * 8.0 / (3.0 * w0 * A**2))
        out["phi_eq"] = c.equilibrium
    elif isinstance(model, FloodedShip):
        # the classic equivalent damping of the roll is all of ν_φ for the intact ship and
        # an upper bound (water damping included) for the flooded one
        w = c.omega0
        out["nu_phi"] = 2.0 * zeta * w
        # the constant moment that holds the ship at the equilibrium the decay tends to
        phi = c.equilibrium
        out["A0"] = float(params.sigma) ** 2 * (2.0 * float(params.gamma2) * phi + 4.0 * float(params.gamma4) * phi**3)
    return out


def _check_equilibrium(model, params, c: ClassicDecay, fit_names, name) -> None:
    """A flooded-ship record must oscillate about a stable equilibrium of the model
    (unless the constant moment A0 or the restoring coefficients are fitted); the error
    names the real cause."""
    if not isinstance(model, FloodedShip) or fit_names & {"A0", "gamma2", "gamma4", "sigma"}:
        return
    eqs = static_equilibria(params)
    stable = [e.phi for e in eqs if e.stable]
    level = c.equilibrium
    amp = abs(c.release.value - level)
    tol = max(math.radians(1.0), 0.3 * amp)
    if stable and min(abs(e - level) for e in stable) <= tol:
        return
    near = ", ".join(f"{math.degrees(e):+.2f}°" for e in stable) or "none"
    A0 = float(params.A0)
    unstable = [e.phi for e in eqs if not e.stable]
    bistable = float(params.gamma2) < 0.0 and any(abs(u) < math.radians(0.5) for u in unstable)
    base = f"record {name!r} oscillates about {math.degrees(level):+.2f}° but the model's stable heel angles are {near}"
    if bistable and abs(level) < 0.5 * min((abs(e) for e in stable), default=math.inf):
        raise ValueError(
            f"{base} (A0 = {A0:g}): the model's restoring moment σ²(2γ2φ + 4γ4φ³) is bistable (γ2 = "
            f"{float(params.gamma2):.4g} < 0), so the upright position is unstable and the ship lolls to "
            f"{near} — a record that oscillates about upright cannot be this model"
            + (" (A0 = 0 is already set)" if A0 == 0.0 else "")
            + ". For an upright intact ship use the one-degree-of-freedom roll model (command line --model roll), "
            "or fit the restoring coefficients too (fit=(..., 'gamma2', 'gamma4'))"
        )
    raise ValueError(
        f"{base} (A0 = {A0:g}); "
        + ("set A0 (e.g. A0 = 0 in still water without a heeling moment)" if A0 != 0.0 else "a heeling moment A0 would shift them")
        + " or fit it (fit=(..., 'A0'))"
    )


def _default_scale(key, kind, start, amp, w0):
    if kind == "state":
        return amp * (w0 if key.endswith("_dot") else 1.0)
    if kind == "drift":
        return amp / 60.0
    if key in ("phi_eq",):
        return amp
    if key == "k3":
        return max(abs(start), w0**2 / max(amp, 1e-3) ** 2 * 0.01)
    if key == "k5":
        return max(abs(start), w0**2 / max(amp, 1e-3) ** 4 * 0.01)
    return max(abs(start), 1e-3)


def _units_for(model, key, kind):
    if kind == "state":
        return ("deg/s" if key.endswith("_dot") else "deg"), True
    if kind == "drift":
        return "deg/s", True
    info = model.params_class.info.get(key)
    u = info.units if info else ""
    if u == "rad":
        return "deg", True
    return u, False


def _make_free(name, kind, key, records, model) -> Free:
    units, angle = _units_for(model, key, kind)
    log = False
    if kind == "model":
        b = model.params_class.bounds.get(key)
        log = b is not None and b.low == 0.0 and b.high == math.inf
    return Free(name=name, kind=kind, key=key, records=tuple(records), log=log, units=units, angle=angle)


def _record_params_np(free, values, r, base_params, base_u0, state_slots):
    upd = {}
    u0 = np.array(base_u0, dtype=float)
    drift = 0.0
    for j, fp in enumerate(free):
        if r not in fp.records:
            continue
        if fp.kind == "model":
            upd[fp.key] = float(values[j])
        elif fp.kind == "state":
            u0[state_slots[j]] = float(values[j])
        else:
            drift = float(values[j])
    p = base_params.replace(**upd) if upd else base_params
    return p, jnp.asarray(u0), drift


def _fold_deprecated(options, windows, R, old_opts: dict, old_win: dict):
    """Old keyword arguments of fit_decay → options and windows (with a warning)."""
    given = {k: v for k, v in old_opts.items() if v is not _UNSET}
    given_w = {k: v for k, v in old_win.items() if v is not _UNSET}
    if given or given_w:
        new = []
        if given:
            new.append("options=DecayFitOptions(...)")
        if given_w:
            new.append("windows=DecayWindow(...) (one per record)")
        _warnings.warn(
            f"fit_decay: the keyword argument(s) {', '.join(sorted(given) + sorted(given_w))} are deprecated; pass "
            + " and ".join(new),
            DeprecationWarning,
            stacklevel=3,
        )
    opts = options if options is not None else DecayFitOptions()
    if "method" in given and given["method"] not in ("fixed", "adaptive", Integrator.FIXED, Integrator.ADAPTIVE):
        raise ValueError(f"method must be 'fixed' or 'adaptive', got {given['method']!r}")
    if "optimizer" in given and given["optimizer"] not in ("floodjax", "optimistix", Optimizer.FLOODJAX, Optimizer.OPTIMISTIX):
        raise ValueError(f"optimizer must be 'floodjax' or 'optimistix', got {given['optimizer']!r}")
    if "fit_drift" in given and given["fit_drift"] not in (True, False, "auto"):
        raise ValueError(f"fit_drift must be True, False or 'auto', got {given['fit_drift']!r}")
    if given:
        ch = {}
        for k, v in given.items():
            if k == "method":
                ch["integrator"] = v
            elif k in ("lm_tol", "max_steps"):
                continue
            elif k == "n_sub":
                ch["n_sub"] = tuple(v) if isinstance(v, list) else v
            else:
                ch[k] = v
        if "lm_tol" in given or "max_steps" in given:
            ch["lm"] = LevenbergMarquardtOptions(
                rtol=given.get("lm_tol", opts.lm.rtol), max_steps=given.get("max_steps", opts.lm.max_steps)
            )
        opts = dataclasses.replace(opts, **ch)
    if given_w:
        if windows is not None:
            raise ValueError("give either windows= or the deprecated release=/skip_half_cycles=/t_end=, not both")
        rel = _as_list(given_w.get("release"), R, "release")
        tend = _as_list(given_w.get("t_end"), R, "t_end")
        skip = given_w.get("skip_half_cycles", "auto")
        windows = [DecayWindow(release=rel[r], skip_half_cycles=skip, t_end=tend[r]) for r in range(R)]
    return opts, windows


def _build_arrays(recs, models, plist, cl):
    arrays = {"params": [], "u0": [], "t0": [], "ts": [], "data": [], "mask": [], "weights": []}
    channels, drift_ch, windows, noise = [], [], [], []
    for r in range(len(recs)):
        rec, c, m = recs[r], cl[r], models[r]
        i0 = int(np.searchsorted(rec.t, c.release.time, side="right"))
        i1 = int(np.searchsorted(rec.t, c.t_end, side="right"))
        win = np.arange(i0, i1)
        windows.append(win)
        N = win.size
        Np = bucket(N)
        ts = rec.t[win]
        ts_p = np.concatenate([ts, ts[-1] + rec.dt * np.arange(1, Np - N + 1)])
        chs = [("phi", m.state_names.index("phi"))]
        if rec.has_theta and "theta" in m.state_names:
            chs.append(("theta", m.state_names.index("theta")))
        channels.append(tuple(i for _, i in chs))
        drift_ch.append(0)
        data = np.zeros((len(chs), Np))
        wts = []
        for k, (cn, _) in enumerate(chs):
            d = getattr(rec, cn)[win]
            data[k, :N] = d
            sig, q = estimate_noise(d)
            wts.append(max(sig, q / math.sqrt(12.0), 1e-7))
        noise.append(wts)
        mask = np.zeros((len(chs), Np))
        mask[:, :N] = 1.0
        arrays["params"].append(plist[r])
        arrays["u0"].append(release_state(m, float(c.release.value)))
        arrays["t0"].append(jnp.asarray(c.release.time))
        arrays["ts"].append(jnp.asarray(ts_p))
        arrays["data"].append(jnp.asarray(data))
        arrays["mask"].append(jnp.asarray(mask))
        arrays["weights"].append(jnp.asarray(wts))
    return arrays, channels, drift_ch, windows, noise


def _solve(prob, arrays, y0, p0a, sca, reweight, windows):
    y, v, res, J, preds, status, steps = fit_program(prob, arrays, y0, p0a, sca)
    iterations = int(steps)
    n_ch = sum(len(c) for c in prob.channels)
    if reweight and n_ch > 1 and int(status) == Status.SUCCESS:
        new_w = []
        for r in range(len(prob.models)):
            N = windows[r].size
            d = np.asarray(arrays["data"][r])[:, :N]
            pr = np.asarray(preds[r])[:, :N]
            new_w.append(jnp.asarray(np.maximum(np.sqrt(np.mean((pr - d) ** 2, axis=1)), 1e-9)))
        arrays = dict(arrays, weights=new_w)
        y, v, res, J, preds, status, steps = fit_program(prob, arrays, y, p0a, sca)
        iterations += int(steps)
    cost = float(np.sum(np.asarray(res) ** 2)) if int(status) == Status.SUCCESS else math.inf
    return {"y": y, "v": v, "res": res, "J": J, "preds": preds, "status": int(status), "iterations": iterations,
            "arrays": arrays, "cost": cost}


def _poor(out, recs, cl, windows, noise) -> list[str]:
    """Why a fit is poor (empty when it is not): failed, a roll residual above five noise
    levels and 5 % of the release amplitude, or a simulated record that settles at
    another level than the measured one."""
    if out["status"] != Status.SUCCESS:
        return [f"status {status_name(out['status'])}"]
    why = []
    for r in range(len(recs)):
        N = windows[r].size
        d = np.asarray(out["arrays"]["data"][r])[0, :N]
        pr = np.asarray(out["preds"][r])[0, :N]
        A = abs(cl[r].release.value - cl[r].equilibrium)
        rms = float(np.sqrt(np.mean((pr - d) ** 2)))
        lim = max(5.0 * noise[r][0], 0.05 * A)
        if rms > lim:
            why.append(f"{recs[r].name}: roll residual rms {math.degrees(rms):.3g}° > {math.degrees(lim):.3g}°")
        tail = max(8, N // 8)
        dm = float(np.mean(pr[-tail:]) - np.mean(d[-tail:]))
        if abs(dm) > max(5.0 * noise[r][0], 0.1 * A):
            why.append(f"{recs[r].name}: the simulated record settles {math.degrees(dm):+.3g}° away from the measured one")
    return why


#: further starts: (factor of the positive coefficients, shift of the other model
#: parameters in units of their scale)
_RESTARTS = ((3.0, 0.0), (1 / 3.0, 0.0), (1.0, -1.0), (1.0, 1.0), (10.0, 0.0), (0.1, 0.0))


def _restart_starts(free, k: int, rng) -> np.ndarray:
    """The k-th further start (in fitted coordinates): the positive coefficients (fitted
    as logarithms) ×3, ÷3, the other model parameters (A0, restoring coefficients, the
    offset) one scale down and up, the positive ones ×10, ÷10, then random combinations;
    the start states are not moved."""
    if k < len(_RESTARTS):
        fac, shift = _RESTARTS[k]
    else:
        fac, shift = math.exp(rng.uniform(-math.log(10.0), math.log(10.0))), rng.uniform(-2.0, 2.0)
    y = np.zeros(len(free))
    for j, fp in enumerate(free):
        if fp.kind != "model":
            continue
        y[j] = math.log(fac) if fp.log else shift
    return y


def _staged_start(recs, models, plist, shared, per_rec, cl, opts, free, p0, scale):
    """Start values from a fit of the part of each record after its cross-well swings
    (where the classic analysis starts), for records whose analysis starts later than
    the fit: there the decay stays in one well and the misfit is benign, while from the
    release the simulated record can swing into the other well for a slightly wrong
    damping. Returns the fitted coordinates for the full problem, or ``None``."""
    later = [r for r in range(len(recs)) if cl[r].analysis_start > cl[r].release.time + 1e-9]
    if not later:
        return None
    cl1 = []
    for c in cl:
        if c.analysis_start > c.release.time + 1e-9:
            k = 0
            rel = dataclasses.replace(
                c.release, time=float(c.peak_times[k]), value=float(c.peak_values[k]),
                index=int(c.peak_rows[k]), reason="after the cross-well swings",
            )
            c = dataclasses.replace(c, release=rel)
        cl1.append(c)
    try:
        f1 = fit_decay(
            recs, models, plist, fit=shared, fit_per_record=per_rec, classic=cl1,
            options=dataclasses.replace(opts, multistart=0, bootstrap=0),
        )
    except (ValueError, FloodjaxError):
        return None
    if not f1.ok:
        return None
    y = np.zeros(len(free))
    for j, fp in enumerate(free):
        if fp.kind != "model" or fp.name not in f1.names:
            continue
        v = f1.estimate(fp.name)
        if fp.log:
            if not v > 0:
                return None
            y[j] = math.log(v / p0[j])
        else:
            y[j] = (v - p0[j]) / scale[j]
    return y


def _integration_error(prob, arrays, models, params_out, release_out, windows, channels, subs, tab):
    err = 0.0
    for r in range(len(models)):
        N = windows[r].size
        t0 = arrays["t0"][r]
        ts_r = arrays["ts"][r]  # padded: the same shapes as the fit, so compilations are shared
        u0fit = jnp.asarray(list(release_out[r]["state"].values()))
        a, _ = _fixed_jit(models[r], params_out[r], u0fit, t0, ts_r, jnp.asarray(subs[r]), tab)
        b, _ = _fixed_jit(models[r], params_out[r], u0fit, t0, ts_r, jnp.asarray(2 * subs[r]), tab)
        ch = list(channels[r])
        diff = np.abs(np.asarray(a)[:N, ch] - np.asarray(b)[:N, ch])
        err = max(err, float(np.nanmax(diff)) if diff.size else 0.0)
    return err


# ----------------------------------------------------------------------------- fit
def fit_decay(
    records,
    model: AbstractFlowModel | Sequence[AbstractFlowModel] | None = None,
    params: AbstractParams | Sequence[AbstractParams] | None = None,
    *,
    fit: Optional[Sequence[str]] = None,
    fit_per_record: Optional[Sequence[str]] = None,
    start: Optional[dict] = None,
    classic: Optional[Sequence[Optional[ClassicDecay]]] = None,
    windows: DecayWindow | Sequence[DecayWindow] | None = None,
    options: Optional[DecayFitOptions] = None,
    throw: bool = False,
    fit_release=_UNSET,
    fit_drift=_UNSET,
    release=_UNSET,
    skip_half_cycles=_UNSET,
    t_end=_UNSET,
    method=_UNSET,
    n_sub=_UNSET,
    solver=_UNSET,
    rtol=_UNSET,
    atol=_UNSET,
    lm_tol=_UNSET,
    max_steps=_UNSET,
    optimizer=_UNSET,
    reweight=_UNSET,
    max_rel_se=_UNSET,
    max_collinearity=_UNSET,
) -> DecayFit:
    """Fit damping (and restoring) coefficients to one or several free-decay records
    (module docstring: what is done, in order).

    **Arguments**

    - `records`: a :class:`~floodjax.fitting.DecayRecord` or a list of them.
    - `model`: a model, or one per record (default :class:`~floodjax.models.RollModel`);
      :class:`~floodjax.models.RollModel` and :class:`~floodjax.models.FloodedShip`
      (ρ = 0 intact, ρ > 0 flooded) are supported.
    - `params`: the fixed parameters (and start values of the fitted ones), one set or one
      per record (default: the model's defaults, with the roll model's optional damping
      terms ν_q, ν_c zero unless fitted). The wave moment is switched off.
    - `fit`: parameter names shared by all records whose model has them (default
      ``omega0, nu_phi, nu_q`` for the roll model, ``nu_phi, nu_theta`` for the flooded
      ship); `fit_per_record`: parameter names with one value per record (default
      ``phi_eq`` for the roll model).
    - `start`: start values by fitted name (overrides the classic analysis).
    - `classic`: the classic analyses (one per record, ``None`` to compute), from which
      the start of the fit, the analysed window and the start values come.
    - `windows`: a :class:`~floodjax.fitting.DecayWindow` or one per record (release,
      skipped half cycles, t_end, the amplitude window φ_min–φ_max, end detection) for
      the classic analyses computed here.
    - `options`: :class:`~floodjax.fitting.DecayFitOptions` (integrator, optimiser,
      tolerances, release states and drift fitted, identifiability thresholds,
      multi-start, integration refinement, bootstrap).
    - `throw`: raise :class:`~floodjax.status.FloodjaxError` if the fit fails.
    - Deprecated keywords (a ``DeprecationWarning``; they still work): `fit_release`,
      `fit_drift`, `method` (→ ``integrator``), `n_sub`, `solver`, `rtol`, `atol`,
      `lm_tol` and `max_steps` (→ ``lm=LevenbergMarquardtOptions(rtol=, max_steps=)``),
      `optimizer`, `reweight`, `max_rel_se`, `max_collinearity` (→ `options`);
      `release`, `skip_half_cycles`, `t_end` (→ `windows`).

    **Returns** a :class:`~floodjax.fitting.DecayFit` (its `status`, `message`,
    `warnings` and `notes` say what went wrong or is suspicious).

    **Raises** ``ValueError`` for unknown parameter names, an unsupported model, a record
    the classic analysis rejects (with the reason and the row), a flooded-ship record
    that does not oscillate about an equilibrium of its parameters (with the cause), or
    bad options; ``FloodjaxError`` with ``throw=True`` when the fit fails.
    """
    t_start = _time.perf_counter()
    recs = as_records(records)
    R = len(recs)
    opts, windows = _fold_deprecated(
        options,
        windows,
        R,
        dict(fit_release=fit_release, fit_drift=fit_drift, method=method, n_sub=n_sub, solver=solver, rtol=rtol, atol=atol,
             lm_tol=lm_tol, max_steps=max_steps, optimizer=optimizer, reweight=reweight, max_rel_se=max_rel_se,
             max_collinearity=max_collinearity),
        dict(release=release, skip_half_cycles=skip_half_cycles, t_end=t_end),
    )
    if not isinstance(opts, DecayFitOptions):
        raise TypeError(f"options must be a DecayFitOptions, got {type(opts).__name__}")
    models, given_params, plist, wins = _check_inputs(recs, model, params, windows)
    shared, per_rec = _fitted_names(models, fit, fit_per_record)
    fit_names = set(shared) | set(per_rec)
    plist = _linear_means_linear(models, given_params, plist, fit_names)
    cl = _classic_analyses(recs, classic, wins)
    for r in range(R):
        _check_equilibrium(models[r], plist[r], cl[r], fit_names, recs[r].name)
    free, p0, scale, state_slots = _unknowns(recs, models, plist, cl, shared, per_rec, fit_names, dict(start or {}), opts)
    fixed = _fixed_coefficients(recs, models, plist, fit_names)
    arrays, channels, drift_ch, windows_idx, noise = _build_arrays(recs, models, plist, cl)
    prob, tab, subs = _problem(recs, models, plist, cl, free, p0, state_slots, channels, drift_ch, arrays, opts)
    ctx = _Context(recs, models, plist, cl, free, p0, scale, state_slots, windows_idx, noise, channels, prob, tab,
                   jnp.asarray(p0, dtype=jnp.float64), jnp.asarray(scale, dtype=jnp.float64), opts)

    notes: list[str] = []
    fit_warnings: list[str] = []
    out, restarts = _solve_with_restarts(ctx, arrays, shared, per_rec, notes, fit_warnings)
    out, subs, integ_err, refinements, message = _check_integration(ctx, arrays, out, subs, notes)
    stat = _statistics(ctx, out, message, notes)
    outputs = _record_outputs(ctx, out, stat["status"], notes, fit_warnings, fixed)
    boot = None
    if stat["status"] == Status.SUCCESS and opts.bootstrap:
        try:
            # the first cycle of each record fixes its start state: in every replicate
            boot = block_bootstrap(
                stat["J"], stat["res"], outputs["labels"], stat["v"], n_boot=opts.bootstrap, seed=opts.seed,
                keep=[100_000 * r for r in range(R)],
            )
        except ValueError as e:
            notes.append(f"no bootstrap standard errors: {e}")

    wall = _time.perf_counter() - t_start
    iterations = out["iterations"]
    status = stat["status"]
    fitres = DecayFit(
        names=stat["names"],
        estimates=stat["v"],
        std_errors=stat["se"],
        start=np.asarray(p0, dtype=float),
        units=tuple(fp.units for fp in free),
        angle=tuple(fp.angle for fp in free),
        covariance=stat["cov"],
        correlation=stat["corr"],
        identifiable=stat["flags"],
        notes=tuple(notes),
        singular_values=stat["S"],
        collinearity_index=stat["gamma"],
        residual_rms=outputs["rms"],
        residual_lag1=outputs["lag1"],
        se_inflation=outputs["inflation"],
        sigma=stat["sigma"],
        n_obs=stat["n_obs"],
        dof=stat["dof"],
        records=tuple(recs),
        models=tuple(models),
        params=tuple(out["params_out"]),
        release=tuple(out["release_out"]),
        windows=tuple(windows_idx),
        fitted=tuple(outputs["fitted"]),
        classic=tuple(cl),
        status=status,
        iterations=iterations,
        integration_error=integ_err,
        method=opts.integrator.value,
        n_sub=tuple(subs),
        wall_time=wall,
        bootstrap=boot,
        fixed=fixed,
        residual_peaks=tuple(outputs["peaks"]),
        message=stat["message"],
        warnings=tuple(fit_warnings),
        kinds=tuple(f.kind for f in free),
        stats={
            "wall_time": wall,
            "iterations": iterations,
            "restarts": restarts,
            "integration_refinements": refinements,
            "n_obs": stat["n_obs"],
            "n_unknowns": len(free),
            "lag1_pooled": outputs["rho1"],
        },
    )
    if throw and status != Status.SUCCESS:
        raise FloodjaxError(status, f"fit_decay: {stat['message']}" if stat["message"] else "fit_decay")
    return fitres


# ----------------------------------------------------------------------------- the steps
@dataclasses.dataclass(frozen=True)
class _Context:
    """What the steps after the set-up share (immutable)."""

    recs: list
    models: list
    plist: list
    cl: list
    free: list
    p0: list
    scale: list
    state_slots: list
    windows_idx: list
    noise: list
    channels: list
    prob: Problem
    tab: object
    p0a: object
    sca: object
    opts: DecayFitOptions

    def solve(self, arrays, y0):
        return _solve(self.prob, arrays, jnp.asarray(y0), self.p0a, self.sca, self.opts.reweight, self.windows_idx)

    def per_record(self, arrays, v_now):
        """The fitted parameters and start state of each record."""
        params_out, release_out = [], []
        for r in range(len(self.recs)):
            pfit, u0fit, _ = _record_params_np(self.free, v_now, r, self.plist[r], arrays["u0"][r], self.state_slots)
            params_out.append(pfit)
            release_out.append(
                {"time": float(self.cl[r].release.time), "state": dict(zip(self.models[r].state_names, np.asarray(u0fit).tolist()))}
            )
        return params_out, release_out


def _check_inputs(recs, model, params, windows):
    R = len(recs)
    models = _as_list(model if model is not None else RollModel(), R, "model")
    for m in models:
        if not isinstance(m, (RollModel, FloodedShip)):
            raise ValueError(f"fit_decay supports RollModel and FloodedShip, got {type(m).__name__}")
    given_params = _as_list(params, R, "params")
    plist = [free_decay_params(m.default_params() if p is None else p) for m, p in zip(models, given_params)]
    for m, p in zip(models, plist):
        m.validate(p)
    wins = _as_list(windows if windows is not None else DecayWindow(), R, "windows")
    for w in wins:
        if not isinstance(w, DecayWindow):
            raise TypeError(f"windows must be DecayWindow objects, got {type(w).__name__}")
    return models, given_params, plist, wins


def _fitted_names(models, fit, fit_per_record):
    """(shared, per-record) parameter names, checked against the models."""
    if isinstance(fit, str) or isinstance(fit_per_record, str):
        raise TypeError("fit and fit_per_record must be sequences of names, e.g. fit=('nu_phi',), not a string")
    cls0 = type(models[0])
    shared = tuple(fit) if fit is not None else DEFAULT_FIT[cls0][0]
    per_rec = tuple(fit_per_record) if fit_per_record is not None else DEFAULT_FIT[cls0][1]
    all_names = set().union(*(m.params_class.names() for m in models))
    for n in shared + per_rec:
        if n not in all_names:
            raise ValueError(f"unknown parameter {n!r} to fit; the models' parameters are: {', '.join(sorted(all_names))}")
        if n in ("A1", "Omega", "psi"):
            raise ValueError(f"{n!r} is a wave parameter; a free decay has no waves (A1 = 0)")
    if set(shared) & set(per_rec):
        raise ValueError(f"parameters {sorted(set(shared) & set(per_rec))} are both shared and per record")
    return shared, per_rec


def _linear_means_linear(models, given_params, plist, fit_names):
    """Optional damping terms of the roll model that are not fitted are zero unless the
    caller gave the parameters (the model's illustrative defaults are not data)."""
    out = list(plist)
    for r, m in enumerate(models):
        if isinstance(m, RollModel) and given_params[r] is None:
            zero = {k: 0.0 for k in _ROLL_OPTIONAL_DAMPING if k not in fit_names}
            if zero:
                out[r] = out[r].replace(**zero)
    return out


def _classic_analyses(recs, classic, wins):
    R = len(recs)
    cl = list(classic) if classic is not None else [None] * R
    if len(cl) != R:
        raise ValueError(f"classic: give one per record ({R}), got {len(cl)}")
    for r in range(R):
        if cl[r] is None:
            w = wins[r]
            cl[r] = analyse_decay(
                recs[r], release=w.release, skip_half_cycles=w.skip_half_cycles, t_end=w.t_end,
                phi_min_deg=w.phi_min_deg, phi_max_deg=w.phi_max_deg, detect_end=w.detect_end,
                check_plausibility=w.check_plausibility,
            )
        elif not isinstance(cl[r], ClassicDecay):
            raise TypeError(f"classic[{r}] must be a ClassicDecay or None, got {type(cl[r]).__name__}")
    return cl


def _unknowns(recs, models, plist, cl, shared, per_rec, fit_names, start, opts):
    """The fitted quantities, their start values (from the classic analyses unless given),
    scales and the state slot of each start-state unknown."""
    R = len(recs)
    starts_per_rec = [_classic_starts(models[r], plist[r], cl[r], fit_names) for r in range(R)]
    free: list[Free] = []
    p0: list[float] = []
    amp0 = [abs(c.release.value - c.equilibrium) for c in cl]
    w0s = [c.omega0 for c in cl]
    for n in shared:
        idx = tuple(r for r in range(R) if n in models[r].params_class.names())
        trusted = [r for r in idx if n in starts_per_rec[r] and _is_intact_like(models[r], plist[r])]
        src = trusted or [r for r in idx if n in starts_per_rec[r]]
        v = starts_per_rec[src[0]][n] if src else float(plist[idx[0]].get(n))
        free.append(_make_free(n, "model", n, idx, models[idx[0]]))
        p0.append(start.get(n, v))
    for n in per_rec:
        for r in range(R):
            if n not in models[r].params_class.names():
                continue
            name = f"{n}[{recs[r].name}]"
            v = starts_per_rec[r].get(n, float(plist[r].get(n)))
            free.append(_make_free(name, "model", n, (r,), models[r]))
            p0.append(start.get(name, v))
    state_slots = [-1] * len(free)
    for r in range(R):
        names = models[r].state_names
        # the water state at the start is unknown when θ is measured (fit it) or when
        # the fit starts after a pushed release or inside an amplitude window (the water
        # is moving: fit it too)
        moving = cl[r].release.skipped > 0 or bool(cl[r].release.reason)
        water = "theta" in names and (recs[r].has_theta or moving)
        fr = tuple(opts.fit_release) if opts.fit_release is not None else (("phi", "phi_dot") + (("theta", "theta_dot") if water else ()))
        for s_ in fr:
            if s_ not in names:
                raise ValueError(f"fit_release: unknown state {s_!r} for {type(models[r]).__name__}; states are {names}")
            name = f"{s_}_r[{recs[r].name}]"
            v = cl[r].release.value if s_ == "phi" else 0.0
            free.append(_make_free(name, "state", s_, (r,), models[r]))
            state_slots.append(names.index(s_))
            p0.append(start.get(name, v))
        # "auto": a trend of the mean line is a sensor drift for the symmetric 1-DOF model;
        # for the flooded ship the mean of an asymmetric oscillation moves with its
        # amplitude, which the model itself reproduces
        if opts.fit_drift == DriftFit.YES or (opts.fit_drift == DriftFit.AUTO and cl[r].has_drift and isinstance(models[r], RollModel)):
            name = f"drift[{recs[r].name}]"
            free.append(_make_free(name, "drift", "drift", (r,), models[r]))
            state_slots.append(-1)
            p0.append(start.get(name, cl[r].drift))
    unknown_start = [k for k in start if k not in [f.name for f in free]]
    if unknown_start:
        raise ValueError(f"start: unknown name(s) {unknown_start}; fitted quantities are {[f.name for f in free]}")
    for j, fp in enumerate(free):
        if fp.log and not p0[j] > 0:
            raise ValueError(f"start value of {fp.name} must be > 0 (it is fitted as a logarithm), got {p0[j]!r}")
    scale = []
    for j, fp in enumerate(free):
        r = fp.records[0]
        scale.append(1.0 if fp.log else _default_scale(fp.key, fp.kind, p0[j], max(amp0[r], 1e-3), w0s[r]))
    return free, p0, scale, state_slots


def _fixed_coefficients(recs, models, plist, fit_names) -> dict:
    """The coefficients that shape the models and are not fitted (one entry where all
    records agree)."""
    R = len(recs)
    fixed = {}
    for r in range(R):
        for n in _SHAPE[type(models[r])]:
            if n in fit_names:
                continue
            key = n if R == 1 else f"{n}[{recs[r].name}]"
            fixed[key] = float(plist[r].get(n))
    if R > 1:
        for n in {k.split("[")[0] for k in fixed}:
            vals = {v for k, v in fixed.items() if k.split("[")[0] == n}
            keys = [k for k in fixed if k.split("[")[0] == n]
            if len(vals) == 1 and len(keys) == R:
                v = vals.pop()
                for k in keys:
                    del fixed[k]
                fixed[n] = v
    return fixed


def _problem(recs, models, plist, cl, free, p0, state_slots, channels, drift_ch, arrays, opts):
    """The static structure of the compiled fit, the tableau and the sub-steps per record
    (the sub-step counts are also put into `arrays`, traced)."""
    R = len(recs)
    if opts.integrator == Integrator.FIXED:
        tab = DOPRI5_TABLEAU if opts.solver is None else explicit_tableau(opts.solver)
        if tab is None:
            raise ValueError("integrator FIXED needs an explicit Runge–Kutta solver")
        if opts.n_sub is None:
            subs = []
            for r in range(R):
                p_start, u_start, _ = _record_params_np(free, p0, r, plist[r], arrays["u0"][r], state_slots)
                eq_state = np.asarray(u_start) * 0.0
                eq_state[0] = cl[r].equilibrium
                subs.append(substeps_for(models[r], p_start, [u_start, eq_state], recs[r].dt * 1.5, max_lambda_h=MAX_LAMBDA_H))
        else:
            subs = list(_as_list(opts.n_sub, R, "n_sub"))
        adaptive_solver = None
    else:
        tab, subs = None, [0] * R
        adaptive_solver = opts.solver if opts.solver is not None else default_tableau_solver()
    prob = Problem(
        models=tuple(models),
        channels=tuple(channels),
        drift_channel=tuple(drift_ch),
        free=tuple(FreeCore(f.kind, f.key, f.records, f.log) for f in free),
        state_slots=tuple(state_slots),
        integrator=opts.integrator,
        tab=tab,
        solver=adaptive_solver,
        rtol=float(opts.rtol),
        atol=float(opts.atol),
        lm=opts.lm,
        optimizer=opts.optimizer,
    )
    arrays["n_sub"] = [jnp.asarray(max(int(k), 1)) for k in subs]
    return prob, tab, subs


def _solve_with_restarts(ctx: _Context, arrays, shared, per_rec, notes, fit_warnings):
    """The first fit and, when it is poor, further starts (module docstring, step 3)."""
    out = ctx.solve(arrays, np.zeros(len(ctx.free)))
    opts = ctx.opts
    why = _poor(out, ctx.recs, ctx.cl, ctx.windows_idx, ctx.noise)
    restarts = 0
    if why and opts.multistart:
        rng = np.random.default_rng(opts.seed)
        best = out
        starts = []
        y_staged = _staged_start(ctx.recs, ctx.models, ctx.plist, shared, per_rec, ctx.cl, opts, ctx.free, ctx.p0, ctx.scale)
        if y_staged is not None:
            starts.append(y_staged)
        starts += [_restart_starts(ctx.free, k, rng) for k in range(opts.multistart)]
        iterations = out["iterations"]
        for y_try in starts[: max(opts.multistart, 1)]:
            restarts += 1
            cand = ctx.solve(arrays, y_try)
            iterations += cand["iterations"]
            if cand["cost"] < best["cost"]:
                best = cand
            if not _poor(cand, ctx.recs, ctx.cl, ctx.windows_idx, ctx.noise):
                break
        if best is not out:
            notes.append(
                f"the first fit was poor ({'; '.join(why)}); the best of {restarts} further start(s) is kept"
                + (" (the first from a fit of the part after the cross-well swings)" if y_staged is not None else "")
            )
        out = dict(best, iterations=iterations)
        why = _poor(out, ctx.recs, ctx.cl, ctx.windows_idx, ctx.noise)
    if why and out["status"] == Status.SUCCESS:
        fit_warnings.append(
            "the fit is poor: " + "; ".join(why) + (f" (after {restarts} further starts)" if restarts else "")
            + ": the model does not describe the record (check the model, the fitted parameters and the analysed window)"
        )
    params_out, release_out = ctx.per_record(out["arrays"], np.asarray(out["v"]))
    return dict(out, params_out=params_out, release_out=release_out), restarts


def _check_integration(ctx: _Context, arrays, out, subs, notes):
    """The integration accuracy of a fixed-step fit (module docstring, step 4)."""
    integ_err, refinements, message = 0.0, 0, ""
    if ctx.opts.integrator != Integrator.FIXED or out["status"] != Status.SUCCESS:
        return out, subs, integ_err, refinements, message

    def error(o, subs_now):
        level = min(float(w) for ws in o["arrays"]["weights"] for w in np.asarray(ws))
        err = _integration_error(ctx.prob, o["arrays"], ctx.models, o["params_out"], o["release_out"], ctx.windows_idx,
                                 ctx.channels, subs_now, ctx.tab)
        return err, level

    integ_err, level = error(out, subs)
    iterations = out["iterations"]
    while integ_err > 0.01 * level and ctx.opts.refine_integration and refinements < 3:
        refinements += 1
        new_subs = [2 * s for s in subs]
        arrays = dict(arrays, n_sub=[jnp.asarray(s) for s in new_subs])
        cand = ctx.solve(arrays, out["y"])
        iterations += cand["iterations"]
        if cand["status"] != Status.SUCCESS:
            break
        subs = new_subs
        params_out, release_out = ctx.per_record(cand["arrays"], np.asarray(cand["v"]))
        out = dict(cand, params_out=params_out, release_out=release_out)
        integ_err, level = error(out, subs)
    out = dict(out, iterations=iterations)
    if refinements:
        notes.append(f"the fixed-step integration was refined {refinements} time(s) to n_sub = {', '.join(map(str, subs))}")
    if integ_err > 0.01 * level:
        out = dict(out, status=int(Status.INTEGRATION_FAILED))
        message = (
            f"the fixed-step integration error {math.degrees(integ_err):.2g}° exceeds 1 % of the residual level "
            f"{math.degrees(level):.2g}° with n_sub = {', '.join(map(str, subs))}: the simulated record is not accurate "
            "enough for this fit; pass a larger n_sub (DecayFitOptions(n_sub=...), command line --n-sub) or the "
            "adaptive integrator (integrator='adaptive', --method adaptive)"
        )
    return out, subs, integ_err, refinements, message


def _statistics(ctx: _Context, out, message, notes) -> dict:
    """Covariance, standard errors, identifiability flags and their notes (module
    docstring, steps 5–6); nothing computed from a failed fit but the message."""
    free, opts = ctx.free, ctx.opts
    status = int(out["status"])
    res = np.asarray(out["res"])
    J = np.asarray(out["J"])
    v = np.asarray(out["v"])
    n_obs = int(sum(w.size * len(c) for w, c in zip(ctx.windows_idx, ctx.channels)))
    p = len(free)
    dof = max(n_obs - p, 1)
    names = tuple(f.name for f in free)
    flags = {n: True for n in names}
    if status == Status.SUCCESS and not (np.all(np.isfinite(J)) and np.all(np.isfinite(res))):
        status = int(Status.NONFINITE)
    if status != Status.SUCCESS:
        return dict(
            status=status, names=names, v=v, J=J, res=res, n_obs=n_obs, dof=dof, flags={n: False for n in names},
            cov=np.full((p, p), np.nan), se=np.full(p, np.nan), corr=np.full((p, p), np.nan), S=np.full(p, np.nan),
            gamma=math.nan, sigma=math.nan, message=message or _failure_message(status, ctx.cl),
        )
    cov, se, sigma = gauss_newton_covariance(J, res, dof=dof)
    corr = correlation_matrix(cov, se)
    ident = identifiability(J, names, max_collinearity=opts.max_collinearity)
    for n in ident.insensitive:
        flags[n] = False
        notes.append(f"{n}: the residuals do not depend on it; it cannot be identified from these records")
    for g in ident.groups:
        for mname in g.members:
            flags[mname] = False
        notes.append(
            f"{' and '.join(g.members)}: collinear (collinearity index {g.index:.3g} > {opts.max_collinearity:g}); the "
            f"data fix only a combination of them; drop (fix) {g.drop}: the others then have index {g.index_without:.3g}"
        )
    yv = np.asarray(out["y"])
    for j, fp in enumerate(free):
        if fp.log and (yv[j] < -math.log(1e3)):
            flags[fp.name] = False
            notes.append(
                f"{fp.name} ends at its bound 0 ({v[j]:.3g} {fp.units}, started at {ctx.p0[j]:.3g}): the data do not "
                "support this term; fit without it"
            )
            continue
        rel = se[j] / abs(v[j]) if v[j] != 0 else math.inf
        if fp.log and flags[fp.name] and rel > opts.max_rel_se:
            flags[fp.name] = False
            rel_s = f"{100 * rel:.0f} %" if rel < 10 else "> 1000 %"
            why_s = "not determined by the data (consistent with zero)" if v[j] < 2 * se[j] else "poorly determined by the data"
            notes.append(f"{fp.name}: relative standard error {rel_s} > {100 * opts.max_rel_se:.0f} %; {why_s}")
    for a in range(p):
        for b in range(a):
            if np.isfinite(corr[a, b]) and abs(corr[a, b]) > 0.99:
                notes.append(f"{names[a]} and {names[b]} are correlated {corr[a, b]:+.4f}")
    return dict(
        status=status, names=names, v=v, J=J, res=res, n_obs=n_obs, dof=dof, flags=flags, cov=cov, se=se, corr=corr,
        S=ident.singular_values, gamma=ident.collinearity_index, sigma=sigma, message=message,
    )


def _record_outputs(ctx: _Context, out, status, notes, fit_warnings, fixed) -> dict:
    """Per record: the fitted channels, residual rms and lag-1 autocorrelation, the residual
    spectrum's peak (module docstring, step 7), the bootstrap's cycle labels; the records'
    and classic analyses' notes and warnings."""
    recs, models, cl = ctx.recs, ctx.models, ctx.cl
    arrays = out["arrays"]
    for r in range(len(recs)):
        if recs[r].has_theta and "theta" not in models[r].state_names:
            notes.append(f"θ measured in {recs[r].name!r} is not used: {type(models[r]).__name__} has no water angle")
        for wtxt in cl[r].warnings:
            fit_warnings.append(f"{recs[r].name}: {wtxt}")
        for ntxt in recs[r].notes:
            notes.append(f"{recs[r].name}: {ntxt}")
    for k, val in fixed.items():
        if k.split("[")[0] in _ROLL_OPTIONAL_DAMPING and val == 0.0:
            notes.append(f"{k} = 0 (not fitted): no {'quadratic' if k.startswith('nu_q') else 'cubic'} damping term in the model")
            break
    fitted, rms, lag1, series, peaks, labels = [], {}, {}, [], [], []
    for r in range(len(recs)):
        N = ctx.windows_idx[r].size
        pr = np.asarray(out["preds"][r])[:, :N]
        d = np.asarray(arrays["data"][r])[:, :N]
        chn = ["phi", "theta"][: pr.shape[0]]
        fitted.append({cn: pr[k] for k, cn in enumerate(chn)})
        ts = recs[r].t[ctx.windows_idx[r]]
        wts = np.asarray(arrays["weights"][r])
        for k, cn in enumerate(chn):
            key = f"{recs[r].name}:{cn}"
            e = pr[k] - d[k]
            good = bool(np.all(np.isfinite(e)))
            rms[key] = float(np.sqrt(np.mean(e**2))) if good else math.nan
            lag1[key] = lag1_autocorrelation(e) if good else math.nan
            series.append(e / wts[k])
        pk = residual_peak(ts, pr[0] - d[0], cl[r].damped_period) if status == Status.SUCCESS else None
        peaks.append(pk)
        if pk is not None and pk["coupled"]:
            notes.append(
                f"{recs[r].name}: the roll residual has a spectral peak at {pk['frequency_hz']:.3g} Hz (period "
                f"{pk['period_s']:.3g} s), away from the roll frequency {pk['roll_frequency_hz']:.3g} Hz and its harmonics: "
                "another mode (pitch, heave, sloshing, a basin seiche) beats with the roll; the model cannot follow it"
            )
        lab = cycle_labels(np.asarray(arrays["ts"][r]), cl[r].release.time, cl[r].damped_period)
        lab = np.minimum(lab, int(cycle_labels([ts[-1]], cl[r].release.time, cl[r].damped_period)[0]))
        labels.append(np.tile(lab, len(chn)) + 100_000 * r)
    rho1, infl = ar1_inflation(series) if status == Status.SUCCESS else (math.nan, 1.0)
    return dict(fitted=fitted, rms=rms, lag1=lag1, peaks=peaks, labels=np.concatenate(labels), rho1=rho1, inflation=infl)


def _failure_message(status, cl) -> str:
    if status == Status.NONFINITE:
        msg = (
            "the simulated record became non-finite during the fit (the model blew up at trial parameters and the "
            "optimiser could not recover): the start is far from the data, the analysed part is not one free decay, "
            "or the model cannot describe the record"
        )
    elif status == Status.NEWTON_NOT_CONVERGED:
        msg = (
            "Levenberg–Marquardt used its step budget without converging; raise it "
            "(DecayFitOptions(lm=LevenbergMarquardtOptions(max_steps=...))) or check the start values"
        )
    else:
        msg = f"status {status_name(status)}"
    bad = [f"{c.record_name}: {w}" for c in cl for w in c.warnings]
    if bad:
        msg += "; the classic analysis warns: " + "; ".join(bad)
    return msg
