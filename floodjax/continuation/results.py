"""Result objects of the continuation engine and their file format.

:class:`Branch` (a one-parameter branch of period-N fixed points), :class:`BifurcationCurve`
(a two-parameter curve of G, I or H points), :class:`SpecialPoint` (a located
bifurcation) and :class:`BifurcationSet` (the curves of a parameter plane) are frozen
records of a finished run holding plain NumPy arrays.

**What a result needs to be continued from.** Switching branches and starting curves
needs the map, the parameters, the period, the options, the bounds and, at a branch point,
the Jacobian of the fixed-point system: every one of these is a declared field. All of them
are saved in the file except the map itself (``system``: a function cannot be stored) and
the parameter pytree (``params``: saved as the dict ``base_params``). A loaded result is
therefore continued from exactly like a fresh one once the map is given again
(``switch_period_doubling(loaded, point, system=model)``, ``continue_curve(loaded, point,
..., system=model)``); the parameter pytree is rebuilt from ``base_params`` (with the
model's own parameter class, or as a dict for a map function), or given with ``params=``.

**File format** (readable without floodjax, written and read through :mod:`floodjax.io`:
atomic writes, validated loads raising :class:`~floodjax.io.FileFormatError`): one
``.npz`` file holding the arrays (states, parameter values, complex multipliers, ...) and a
key ``metadata`` with a JSON string (the parameter names, period, base parameters, bounds,
options, special points, end statuses, statistics)::

    import json, numpy as np
    f = np.load("branch.npz")
    meta = json.loads(str(f["metadata"]))
    phi = f["states"][:, 0]; a1 = f["values"]; mu = f["multipliers"]
    for sp in meta["special_points"]: print(sp["kind"], sp["parameters"])

Version 2 adds the bounds, options, second parameter, per-point Jacobians and the
branch-point Jacobian and tangent; version-1 files still load (and can be switched from
at period doublings; at branch points they lack the Jacobian).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, Optional

import numpy as np

from ..io import FileFormatError, load_npz, save_npz, to_jsonable
from ..periodic.floquet import FixedPointType, classify_multipliers
from ..status import OK_STATUSES, Status
from .kinds import BifurcationKind, Criticality
from .options import ContinuationOptions

FORMAT_VERSION = 2
_TYPE_TOL = 1e-7


def _uncomplex(d) -> complex:
    return complex(d["re"], d["im"])


def _f(x) -> Optional[float]:
    if x is None:
        return None
    x = float(x)
    return x if np.isfinite(x) else None


def _first_failure(statuses) -> Status:
    for s in statuses:
        if Status(int(s)) not in OK_STATUSES:
            return Status(int(s))
    return Status.SUCCESS


def _options_to_dict(opt: Optional[ContinuationOptions]) -> Optional[dict]:
    if opt is None:
        return None
    return {f.name: getattr(opt, f.name) for f in dataclasses.fields(opt)}


def _options_from_dict(d: Optional[dict]) -> Optional[ContinuationOptions]:
    if not d:
        return None
    known = {f.name for f in dataclasses.fields(ContinuationOptions)}
    return ContinuationOptions(**{k: v for k, v in d.items() if k in known})


def _bounds_to(bounds: dict) -> dict:
    """Bounds for JSON: an infinite (absent) bound as null."""
    return {k: [_f(v[0]), _f(v[1])] for k, v in bounds.items()}


def _bounds_from(d) -> dict:
    def num(x, inf):
        return inf if x is None else float(x)

    return {k: (num(v[0], -np.inf), num(v[1], np.inf)) for k, v in (d or {}).items()}


@dataclasses.dataclass(frozen=True, eq=False)
class SpecialPoint:
    """A bifurcation point found on a branch or on a curve (frozen).

    **Fields**

    - `kind`: a :class:`~floodjax.continuation.kinds.BifurcationKind`.
    - `parameters`: {name: value} of the continued parameter(s) at the point.
    - `state`: the fixed point u (model units); `multipliers` (complex, in the order of
      :func:`~floodjax.periodic.floquet.floquet_multipliers`).
    - `period`: N in base-map iterates; `solution_period`: in forcing periods.
    - `index`: the point lies between entries `index` and `index + 1` of the result arrays.
    - `located`: True when the extended system (codimension one) or the secant iteration
      on the test function (codimension two, branch points) converged; `status` its
      :class:`~floodjax.status.Status`; `residual`; `delta_p`: the last parameter update
      (|Δp| < 1e-8 when located).
    - `angle_deg`: the argument of the critical pair (Neimark–Sacker and resonances; 0 for
      G, 180 for I), 0 < θ < 180° with `eigenvector` the eigenvector of e^{+iθ}.
    - `normal_form`: the normal-form coefficient (fold a, flip c, Neimark–Sacker d, with
      ⟨p, q⟩ = 1) and `criticality` (for I and H).
    - `eigenvector`, `adjoint_eigenvector`: the critical right/left vectors (complex,
      unit), used to start curves, to switch branches and as the borders of the extended
      systems (:func:`~floodjax.continuation.extended.point_unknowns`).
    - `jacobian` ((n, n+1), branch points): ∂(T^N(u) − u)/∂(u, p) at the point, and
      `tangent` (n+1): the tangent of the branch it was found on; what
      :func:`~floodjax.continuation.switching.switch_branch_point` needs (saved).
    - `note`: how it was located, or why it was not.
    """

    kind: BifurcationKind
    parameters: dict
    state: np.ndarray
    multipliers: np.ndarray
    period: int
    solution_period: int
    index: int
    located: bool
    status: Status
    residual: float = float("nan")
    delta_p: float = float("nan")
    angle_deg: Optional[float] = None
    normal_form: Optional[float] = None
    criticality: Optional[Criticality] = None
    eigenvector: Optional[np.ndarray] = None
    adjoint_eigenvector: Optional[np.ndarray] = None
    jacobian: Optional[np.ndarray] = None
    tangent: Optional[np.ndarray] = None
    note: str = ""

    def replace(self, **changes) -> "SpecialPoint":
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)

    @property
    def label(self) -> str:
        """``"G¹"``, ``"I²"``, ``"H¹"``, ``"CP"``, ... (the paper's notation for codim one)."""
        sup = str(self.solution_period).translate(str.maketrans("0123456789", "⁰¹²³⁴⁵⁶⁷⁸⁹"))
        return f"{self.kind.symbol}{sup}" if self.kind.codim == 1 else self.kind.symbol

    def type(self) -> FixedPointType:
        return classify_multipliers(self.multipliers, self.solution_period, tol=1e-6)

    def to_dict(self) -> dict:
        d = {
            "kind": self.kind.value,
            "symbol": self.kind.symbol,
            "label": self.label,
            "codim": self.kind.codim,
            "parameters": {k: float(v) for k, v in self.parameters.items()},
            "state": [float(x) for x in np.asarray(self.state)],
            "multipliers": to_jsonable(np.asarray(self.multipliers, complex)),
            "period": int(self.period),
            "solution_period": int(self.solution_period),
            "index": int(self.index),
            "located": bool(self.located),
            "status": Status(int(self.status)).name,
            "residual": _f(self.residual),
            "delta_p": _f(self.delta_p),
            "angle_deg": _f(self.angle_deg),
            "normal_form": _f(self.normal_form),
            "criticality": None if self.criticality is None else self.criticality.value,
            "note": self.note,
        }
        for key in ("eigenvector", "adjoint_eigenvector"):
            if getattr(self, key) is not None:
                d[key] = to_jsonable(np.asarray(getattr(self, key), complex))
        for key in ("jacobian", "tangent"):
            if getattr(self, key) is not None:
                d[key] = to_jsonable(np.asarray(getattr(self, key), float))
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "SpecialPoint":
        ev = d.get("eigenvector")
        aev = d.get("adjoint_eigenvector")
        jac = d.get("jacobian")
        tan = d.get("tangent")
        return cls(
            kind=BifurcationKind(d["kind"]),
            parameters=dict(d["parameters"]),
            state=np.asarray(d["state"], dtype=float),
            multipliers=np.asarray([_uncomplex(m) for m in d["multipliers"]]),
            period=int(d["period"]),
            solution_period=int(d["solution_period"]),
            index=int(d["index"]),
            located=bool(d["located"]),
            status=Status[d["status"]],
            residual=float("nan") if d.get("residual") is None else d["residual"],
            delta_p=float("nan") if d.get("delta_p") is None else d["delta_p"],
            angle_deg=d.get("angle_deg"),
            normal_form=d.get("normal_form"),
            criticality=None if d.get("criticality") is None else Criticality(d["criticality"]),
            eigenvector=None if ev is None else np.asarray([_uncomplex(x) for x in ev]),
            adjoint_eigenvector=None if aev is None else np.asarray([_uncomplex(x) for x in aev]),
            jacobian=None if jac is None else np.asarray(jac, dtype=float),
            tangent=None if tan is None else np.asarray(tan, dtype=float),
            note=d.get("note", ""),
        )

    def describe(self, state_names=None, degrees_states=()) -> str:
        ps = ", ".join(f"{k} = {v:.8g}" for k, v in self.parameters.items())
        s = f"{self.label:5s} {self.kind.value:28s} {ps}"
        if self.angle_deg is not None and self.kind in (BifurcationKind.NEIMARK_SACKER,):
            s += f", angle {self.angle_deg:.4f} deg"
        if self.criticality is not None:
            s += f", {self.criticality.value}"
        if not self.located:
            s += " (detected, not located: " + Status(int(self.status)).name + ")"
        return s


def _types(multipliers, solution_period):
    mu = np.asarray(multipliers)
    n_unst = np.zeros(len(mu), int)
    inverse = np.zeros(len(mu), bool)
    for i, m in enumerate(mu):
        if np.all(np.isfinite(m)):
            t = classify_multipliers(m, solution_period, tol=_TYPE_TOL)
            n_unst[i] = t.n_unstable
            inverse[i] = t.orientation == "I"
    return n_unst, inverse


class _Result:
    """Shared behaviour of branches and curves: save/load, types, special points, status."""

    _format = ""
    _array_fields: tuple = ()

    def __post_init__(self):
        # derived fields, computed once while the (frozen) object is being constructed
        if self.n_unstable is None or self.inverse_type is None:
            n_unst, inv = _types(self.multipliers, self.solution_period)
            object.__setattr__(self, "n_unstable", n_unst)
            object.__setattr__(self, "inverse_type", inv)

    def special(self, kind: BifurcationKind) -> list:
        """The special points of one kind."""
        return [sp for sp in self.special_points if sp.kind == kind]

    def __len__(self) -> int:
        return len(self.values)

    @property
    def status(self) -> Status:
        """The first failure among the two ends (`end_status`), or ``SUCCESS``."""
        return _first_failure(self.end_status)

    @property
    def stable(self) -> np.ndarray:
        """All multipliers strictly inside the unit circle (per point)."""
        return np.all(np.abs(self.multipliers) < 1.0, axis=1)

    def types(self) -> list:
        """Kawakami's type label (``"0D^1"`` ...) of every point (ascii)."""
        return [
            f"{k}{'I' if inv else 'D'}^{self.solution_period}" for k, inv in zip(self.n_unstable, self.inverse_type)
        ]

    def replace(self, **changes):
        """A copy with some fields changed (e.g. ``system=`` for a loaded result)."""
        return dataclasses.replace(self, **changes)

    def _arrays(self) -> dict:
        out = {}
        for name in self._array_fields:
            a = getattr(self, name)
            if a is not None:
                out[name] = np.asarray(a)
        return out

    def save(self, path) -> Path:
        """Write the ``.npz`` file (arrays + JSON ``metadata``, through
        :func:`floodjax.io.save_npz`: atomic and durable); returns the path."""
        return save_npz(path, self._arrays(), self._metadata(), format=self._format, version=FORMAT_VERSION)

    @classmethod
    def load(cls, path):
        """Read a file written by :meth:`save` (``FileFormatError`` for a damaged or
        foreign file). The result has ``system=None``: give the map again to continue from
        it (see the module docstring)."""
        meta, arrays = load_npz(path, format=cls._format, max_version=FORMAT_VERSION, required=("values", "states"))
        return _decode(path, cls, meta, arrays)


#: per-point arrays whose first axis is the point along a branch or curve
_PER_POINT = ("values", "states", "multipliers", "residuals", "tangents", "arclength", "n_unstable", "inverse_type",
              "stable", "tests", "monitors", "angles_deg", "jacobians")


def _check_points(path, obj, where: str = "") -> None:
    n = len(obj.values)
    for name in _PER_POINT:
        a = getattr(obj, name, None)
        if a is not None and np.ndim(a) >= 1 and np.shape(a)[0] != n:
            raise FileFormatError(path, f"{where}array {name!r} has {np.shape(a)[0]} points where 'values' has {n} "
                                  "(a damaged or inconsistent file)")


def _decode(path, cls, meta, arrays):
    """``cls._from(meta, arrays)`` with a file whose metadata or arrays do not fit (missing
    keys, wrong types, inconsistent lengths) reported as a FileFormatError naming it."""
    try:
        obj = cls._from(meta, arrays)
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as e:
        raise FileFormatError(path, f"has incomplete or inconsistent {cls.__name__} content "
                              f"({type(e).__name__}: {e}); a damaged or foreign file") from None
    if isinstance(obj, BifurcationSet):
        for i, c in enumerate(obj.curves):
            _check_points(path, c, f"curve {i}: ")
        for j, b in enumerate(obj.branches):
            _check_points(path, b, f"branch {j}: ")
    else:
        _check_points(path, obj)
    return obj


def _common_metadata(r) -> dict:
    return {
        "period": int(r.period),
        "solution_period": int(r.solution_period),
        "symmetric": bool(r.symmetric),
        "map_order": int(r.map_order),
        "state_names": list(r.state_names),
        "base_params": {k: float(v) for k, v in r.base_params.items()},
        "bounds": _bounds_to(r.bounds),
        "options": _options_to_dict(r.options),
        "end_status": [Status(int(s)).name for s in r.end_status],
        "status": r.status.name,
        "special_points": [sp.to_dict() for sp in r.special_points],
        "stats": to_jsonable(r.stats),
        "description": r.description,
    }


def _common_fields(meta, g) -> dict:
    return dict(
        values=g("values"),
        states=g("states"),
        multipliers=g("multipliers"),
        residuals=g("residuals"),
        tangents=g("tangents"),
        arclength=g("arclength"),
        special_points=[SpecialPoint.from_dict(d) for d in meta["special_points"]],
        period=meta["period"],
        solution_period=meta["solution_period"],
        map_order=meta["map_order"],
        state_names=tuple(meta["state_names"]),
        base_params=meta["base_params"],
        end_status=tuple(Status[s] for s in meta["end_status"]),
        stats=meta["stats"],
        symmetric=meta.get("symmetric", False),
        description=meta.get("description", ""),
        n_unstable=g("n_unstable"),
        inverse_type=g("inverse_type"),
        bounds=_bounds_from(meta.get("bounds")),
        options=_options_from_dict(meta.get("options")),
    )


@dataclasses.dataclass(frozen=True, eq=False)
class Branch(_Result):
    """A one-parameter branch of period-N fixed points, ordered along the arclength (frozen).

    **Fields** (m points, n states)

    - `parameter`: the continued parameter's name; `values` (m,): its values.
    - `states` (m, n): the fixed points (model units; radians for the flooded ship).
    - `multipliers` (m, n): Floquet multipliers (complex, in the order of
      :func:`~floodjax.periodic.floquet.floquet_multipliers`, as in a
      :class:`~floodjax.periodic.newton.PeriodicOrbit`).
    - `residuals` (m,): max |T^N(u) − u| at every point.
    - `n_unstable`, `inverse_type` (m,): Kawakami's type ₖD/ₖI per point; `stable`.
    - `tangents` (m, n+1); `tests` (m, 4): the test functions (fold, branch point, period
      doubling, Neimark–Sacker) — see :mod:`~floodjax.continuation.programs`;
      `arclength` (m,); `jacobians` (m, n, n+1): ∂(T^N(u) − u)/∂(u, p) per point (NaN where
      not computed).
    - `special_points`: list of :class:`SpecialPoint`.
    - `period` (base-map iterates), `solution_period` (forcing periods), `symmetric`
      (a symmetric solution of the half-period map), `map_order`, `state_names`,
      `base_params` (every parameter's value at the start), `description`.
    - `bounds` ({parameter: (low, high)}), `second_parameter`, `options`: how it was
      computed, reused by switching and curves (saved).
    - `system` (the :class:`~floodjax.continuation.system.MapSystem`) and `params` (the
      parameter pytree at the start): not saved (``None`` after :meth:`load`).
    - `end_status`: (backward, forward) :class:`~floodjax.status.Status` of the two ends;
      `status`: the first failure among them, or ``SUCCESS``; `stats` (``n_points``,
      ``n_steps``, ``n_rejected``, ``newton_iterations``, ``wall_time_s``, ...).
    """

    parameter: str
    values: np.ndarray
    states: np.ndarray
    multipliers: np.ndarray
    residuals: np.ndarray
    tangents: np.ndarray
    tests: np.ndarray
    arclength: np.ndarray
    special_points: list
    period: int
    solution_period: int
    map_order: int
    state_names: tuple
    base_params: dict
    end_status: tuple
    stats: dict
    symmetric: bool = False
    description: str = ""
    n_unstable: Optional[np.ndarray] = None
    inverse_type: Optional[np.ndarray] = None
    jacobians: Optional[np.ndarray] = None
    bounds: dict = dataclasses.field(default_factory=dict)
    second_parameter: Optional[str] = None
    options: Optional[ContinuationOptions] = None
    system: Any = dataclasses.field(default=None, repr=False)
    params: Any = dataclasses.field(default=None, repr=False)

    _format = "floodjax.branch"
    _array_fields = (
        "values",
        "states",
        "multipliers",
        "residuals",
        "tangents",
        "tests",
        "arclength",
        "n_unstable",
        "inverse_type",
        "stable",
        "jacobians",
    )
    test_names = ("fold", "branch_point", "period_doubling", "neimark_sacker")

    def state(self, name: str) -> np.ndarray:
        """One state component along the branch, by name."""
        if name not in self.state_names:
            raise KeyError(f"no state {name!r}; states are {self.state_names}")
        return self.states[:, self.state_names.index(name)]

    def _metadata(self) -> dict:
        m = {"parameter": self.parameter, "second_parameter": self.second_parameter}
        m.update(_common_metadata(self))
        m["test_names"] = list(self.test_names)
        return m

    def summary(self) -> dict:
        """A JSON-ready summary (no per-point arrays)."""
        m = self._metadata()
        m["n_points"] = len(self)
        m["range"] = [float(np.min(self.values)), float(np.max(self.values))] if len(self) else None
        m["max_residual"] = float(np.max(self.residuals)) if len(self) else None
        return m

    @classmethod
    def _from(cls, meta, f, prefix=""):
        g = lambda k: f[prefix + k]  # noqa: E731
        jac = f.get(prefix + "jacobians")  # absent in version-1 files
        return cls(
            parameter=meta["parameter"],
            tests=g("tests"),
            jacobians=jac,
            second_parameter=meta.get("second_parameter"),
            **_common_fields(meta, g),
        )


@dataclasses.dataclass(frozen=True, eq=False)
class BifurcationCurve(_Result):
    """A two-parameter curve of fold (G), period-doubling (I) or Neimark–Sacker (H) points
    (frozen).

    **Fields** (m points)

    - `kind`: the curve's :class:`BifurcationKind`; `parameters`: (p1, p2) names;
      `values` (m, 2): their values along the curve.
    - `states` (m, n), `multipliers` (m, n), `residuals` (m,) (max-norm of the whole
      extended system), `angles_deg` (m,) (of the critical pair: 0 for G, 180 for I),
      `normal_form` (m,) (a, c or d along the curve: its sign gives sub/supercriticality
      of every point of an I or H curve), `monitors` (m, 7): the codimension-two test
      functions (:func:`~floodjax.continuation.extended.test_functions`), `tangents`
      (m, n+3), `arclength`.
    - `special_points` (codimension two), `period`, `solution_period`, `symmetric`,
      `map_order`, `state_names`, `base_params`, `bounds` ({name: (low, high)}),
      `options`, `end_status`, `status`, `stats`, `description`; `system` and `params`
      as for :class:`Branch` (not saved).
    """

    kind: BifurcationKind
    parameters: tuple
    values: np.ndarray
    states: np.ndarray
    multipliers: np.ndarray
    residuals: np.ndarray
    angles_deg: np.ndarray
    normal_form: np.ndarray
    monitors: np.ndarray
    tangents: np.ndarray
    arclength: np.ndarray
    special_points: list
    period: int
    solution_period: int
    map_order: int
    state_names: tuple
    base_params: dict
    end_status: tuple
    stats: dict
    symmetric: bool = False
    description: str = ""
    n_unstable: Optional[np.ndarray] = None
    inverse_type: Optional[np.ndarray] = None
    bounds: dict = dataclasses.field(default_factory=dict)
    options: Optional[ContinuationOptions] = None
    system: Any = dataclasses.field(default=None, repr=False)
    params: Any = dataclasses.field(default=None, repr=False)

    _format = "floodjax.curve"
    _array_fields = (
        "values",
        "states",
        "multipliers",
        "residuals",
        "angles_deg",
        "normal_form",
        "monitors",
        "tangents",
        "arclength",
        "n_unstable",
        "inverse_type",
    )

    @property
    def label(self) -> str:
        sup = str(self.solution_period).translate(str.maketrans("0123456789", "⁰¹²³⁴⁵⁶⁷⁸⁹"))
        return f"{self.kind.symbol}{sup}"

    def _metadata(self) -> dict:
        m = {"kind": self.kind.value, "label": self.label, "parameters": list(self.parameters)}
        m.update(_common_metadata(self))
        return m

    def summary(self) -> dict:
        m = self._metadata()
        m["n_points"] = len(self)
        if len(self):
            m["ranges"] = {
                p: [float(np.min(self.values[:, i])), float(np.max(self.values[:, i]))]
                for i, p in enumerate(self.parameters)
            }
            m["max_residual"] = float(np.max(self.residuals))
        return m

    @classmethod
    def _from(cls, meta, f, prefix=""):
        g = lambda k: f[prefix + k]  # noqa: E731
        return cls(
            kind=BifurcationKind(meta["kind"]),
            parameters=tuple(meta["parameters"]),
            angles_deg=g("angles_deg"),
            normal_form=g("normal_form"),
            monitors=g("monitors"),
            **_common_fields(meta, g),
        )


@dataclasses.dataclass(frozen=True, eq=False)
class BifurcationSet:
    """Curves of G, I and H points in the (x, y) plane, with the branches that found them
    (frozen; built by :func:`~floodjax.continuation.bifset.bifurcation_set`).

    **Fields**: `parameters` (x, y) — x is drawn horizontally (e.g. Ω) and y vertically
    (e.g. A1); `bounds` {name: (low, high)}; `curves` (list of :class:`BifurcationCurve`,
    continued in (y, x)); `branches` (the seed and switched branches; each seed branch's
    x value is ``branch.base_params[x]``); `base_params`; `failures` (one dict per step
    that failed: ``stage`` — "seed", "curve" or "switch" —, ``label``, ``status``,
    ``message``); `stats` (``wall_time_s``, ``n_curves``, ``n_branches``,
    ``n_failures``); `status`: the first failure (of a step, or of a curve's or branch's
    own end), or ``SUCCESS``.
    """

    parameters: tuple
    bounds: dict
    curves: list
    branches: list
    base_params: dict
    stats: dict
    failures: list = dataclasses.field(default_factory=list)

    _format = "floodjax.bifurcation_set"

    @property
    def status(self) -> Status:
        st = [Status[f["status"]] for f in self.failures]
        st += [r.status for r in self.curves] + [b.status for b in self.branches]
        return _first_failure(st)

    @property
    def special_points(self) -> list:
        """All codimension-two points on the curves (points met by two curves once)."""
        out = []
        for c in self.curves:
            for sp in c.special_points:
                if not any(_same_point(sp, o) for o in out):
                    out.append(sp)
        return out

    def curves_of(self, kind: BifurcationKind, solution_period: Optional[int] = None) -> list:
        return [
            c for c in self.curves if c.kind == kind and (solution_period is None or c.solution_period == solution_period)
        ]

    def replace(self, **changes) -> "BifurcationSet":
        """A copy with some fields changed (e.g. more curves)."""
        return dataclasses.replace(self, **changes)

    def summary(self) -> dict:
        return {
            "parameters": list(self.parameters),
            "bounds": {k: list(v) for k, v in self.bounds.items()},
            "status": self.status.name,
            "curves": [c.summary() for c in self.curves],
            "branches": [b.summary() for b in self.branches],
            "codim2_points": [sp.to_dict() for sp in self.special_points],
            "failures": to_jsonable(self.failures),
            "base_params": self.base_params,
            "stats": to_jsonable(self.stats),
        }

    def save(self, path) -> Path:
        """One ``.npz``: the arrays of curve i under ``curve<i>/<name>``, of branch j under
        ``branch<j>/<name>``, and a JSON ``metadata`` with every curve's and branch's own
        metadata (readable with NumPy and json alone)."""
        arrays = {}
        meta = {
            "parameters": list(self.parameters),
            "bounds": {k: list(v) for k, v in self.bounds.items()},
            "base_params": self.base_params,
            "stats": self.stats,
            "failures": self.failures,
            "curves": [],
            "branches": [],
        }
        for i, c in enumerate(self.curves):
            for name, a in c._arrays().items():
                arrays[f"curve{i}/{name}"] = a
            meta["curves"].append(c._metadata())
        for j, b in enumerate(self.branches):
            for name, a in b._arrays().items():
                arrays[f"branch{j}/{name}"] = a
            meta["branches"].append(b._metadata())
        return save_npz(path, arrays, meta, format=self._format, version=FORMAT_VERSION)

    @classmethod
    def load(cls, path) -> "BifurcationSet":
        meta, f = load_npz(path, format=cls._format, max_version=FORMAT_VERSION)
        return _decode(path, cls, meta, f)

    @classmethod
    def _from(cls, meta, f) -> "BifurcationSet":
        curves = [BifurcationCurve._from(m, f, prefix=f"curve{i}/") for i, m in enumerate(meta["curves"])]
        branches = [Branch._from(m, f, prefix=f"branch{j}/") for j, m in enumerate(meta["branches"])]
        return cls(
            parameters=tuple(meta["parameters"]),
            bounds={k: tuple(v) for k, v in meta["bounds"].items()},
            curves=curves,
            branches=branches,
            base_params=meta["base_params"],
            stats=meta["stats"],
            failures=list(meta.get("failures", [])),
        )


def _same_point(a, b, tol=1e-6) -> bool:
    if a.kind != b.kind or set(a.parameters) != set(b.parameters):
        return False
    return all(abs(a.parameters[k] - b.parameters[k]) <= tol * (1 + abs(a.parameters[k])) for k in a.parameters)


_FORMATS = {Branch._format: Branch, BifurcationCurve._format: BifurcationCurve, BifurcationSet._format: BifurcationSet}


def load_result(path):
    """Load a :class:`Branch`, a :class:`BifurcationCurve` or a :class:`BifurcationSet`
    from its ``.npz`` file (``FileFormatError`` for a damaged or foreign file)."""
    meta, arrays = load_npz(path, format=tuple(_FORMATS), max_version=FORMAT_VERSION)
    return _decode(path, _FORMATS[meta["format"]], meta, arrays)

