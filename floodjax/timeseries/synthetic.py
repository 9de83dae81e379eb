"""A synthetic stand-in for the paper's tank record (§2, Fig. 1), clearly labelled as such.

The roll record of the flooded box-shaped model analysed in §2 of Murashige, Yamada &
Aihara (2000) is not published. :func:`synthetic_tank_record` simulates one instead:

- **model**: the simplified flooded-ship model :class:`floodjax.FloodedShip` (default), not
  the original box-ship model: floodjax's box-ship model is currently far slower to
  integrate (issue 15) and no chaotic regime of it has been located yet; any floodjax flow
  model with a roll angle ``phi`` can be passed;
- **parameters** (default): the FloodedShip's *provisional* coefficients
  (``default_params(preset="provisional")``) with Ω = 3.5 rad/s, A0 = 1.0 s⁻², A1 = 0.7 s⁻²,
  a chaotic point of that ship (tangent-flow spectrum ≈ {0.188, −0.328, −0.516, −0.555}
  s⁻¹, λ1 ≈ 0.18 s⁻¹). floodjax's default (calibrated) ship is quasi-periodic at A1 = 0.7
  and chaotic at the paper's Fig. 13 point A1 = 0.6 (docs/calibration.md): pass `params`
  for it;
- **transient**: 300 s (≈ 167 forcing periods) from the static heel, discarded;
- **length**: 4000 samples (200 s) by default, sampled every 0.05 s as the paper's record;
- **output**: roll angle φ in degrees, with optional Gaussian measurement noise
  (`noise_deg`, standard deviation) and quantisation (`quantum_deg`, e.g. 0.01° for a
  sensor with that resolution), seeded.

The result is a :class:`~floodjax.timeseries.Series` with ``synthetic=True`` and a
`provenance` dict (model, parameters, transient, integrator tolerances, noise, seed), so
every table, figure title and file made from it says that it is synthetic. Do not compare
its numbers with the paper's as if they were measured: the paper's values come from a tank
test of a different (unpublished) box-ship configuration.
"""

from __future__ import annotations

import math
from typing import Optional

import numpy as np

from .records import Series

#: the documented chaotic point of the FloodedShip with its provisional coefficients
TANK_PARAMETERS = {"Omega": 3.5, "A0": 1.0, "A1": 0.7}
TANK_DT = 0.05
TANK_TRANSIENT = 300.0


def synthetic_tank_record(model=None, params=None, *, n_samples: int = 4000, dt: float = TANK_DT,
                          transient: float = TANK_TRANSIENT, noise_deg: float = 0.0, quantum_deg: float = 0.0,
                          seed: int = 0, rtol: float = 1e-10, atol: float = 1e-10, u0=None,
                          name: str = "synthetic tank record") -> Series:
    """A simulated roll record φ(t) [deg] standing in for the paper's tank record (see the
    module docstring for the model, parameters, transient and caveats).

    **Arguments**: `model` (default :class:`floodjax.FloodedShip`); `params` (default the
    model's defaults with Ω = 3.5, A0 = 1.0, A1 = 0.7 for the flooded ship); `n_samples`
    (default 4000); `dt` [s] (default 0.05); `transient` [s] discarded (default 300);
    `noise_deg` σ of additive Gaussian noise [deg]; `quantum_deg` quantisation step [deg]
    (0: none); `seed`; `rtol`, `atol` of the adaptive Dopri8 integration; `u0` (default the
    model's rest state); `name`.

    **Returns** a :class:`Series` (degrees, ``synthetic=True``).

    **Raises** ``ValueError`` for bad arguments or a failed integration
    (:class:`floodjax.FloodjaxError` via ``throw=True``).
    """
    from ..flow import IntegratorOptions, simulate
    from ..models import FloodedShip

    if isinstance(n_samples, bool) or not isinstance(n_samples, (int, np.integer)) or n_samples < 16:
        raise ValueError(f"n_samples must be an integer >= 16, got {n_samples!r}")
    for nm, v in (("dt", dt),):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{nm} must be a positive number of seconds, got {v!r}")
    for nm, v in (("transient", transient), ("noise_deg", noise_deg), ("quantum_deg", quantum_deg)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
            raise ValueError(f"{nm} must be a finite number >= 0, got {v!r}")
    model = FloodedShip() if model is None else model
    if "phi" not in model.state_names:
        raise ValueError(f"model {type(model).__name__} has no roll angle state 'phi' (states: {model.state_names})")
    if params is None:
        if isinstance(model, FloodedShip):
            from ..models.flooded_ship import provisional_params

            params = provisional_params(**TANK_PARAMETERS)
        else:
            params = model.default_params()
    if u0 is None:
        u0 = model.rest_state(params)
    ts = transient + dt * np.arange(int(n_samples))
    opts = IntegratorOptions(rtol=rtol, atol=atol, max_steps=max(200_000, int(40 * (ts[-1] + 1))))
    traj = simulate(model, params, u0, t1=float(ts[-1]), ts=ts, options=opts, throw=True)
    phi = np.degrees(np.asarray(traj["phi"], dtype=np.float64))
    rng = np.random.default_rng(seed)
    if noise_deg > 0:
        phi = phi + rng.normal(0.0, noise_deg, phi.size)
    if quantum_deg > 0:
        phi = quantum_deg * np.round(phi / quantum_deg)
    prov = {
        "kind": "synthetic (simulated by floodjax; not a measurement)",
        "model": type(model).__name__,
        "parameters": {k: float(v) for k, v in params.to_dict().items()},
        "transient_s": float(transient), "dt_s": float(dt), "n_samples": int(n_samples),
        "integrator": f"adaptive Dopri8, rtol={rtol:g}, atol={atol:g}",
        "noise_deg": float(noise_deg), "quantum_deg": float(quantum_deg), "seed": int(seed),
        "note": "stand-in for the unpublished tank record of Murashige, Yamada & Aihara (2000), section 2; "
                "FloodedShip coefficients: the provisional preset unless params were given",
    }
    return Series(values=phi, dt=float(dt), t0=float(ts[0]), units="deg", name=name, synthetic=True, provenance=prov)


def write_series_csv(series: Series, path) -> "Path":  # noqa: F821
    """Write a series as CSV (``time,phi_deg`` with a ``# synthetic`` comment header for a
    synthetic record), atomically via :func:`floodjax.io.atomic_write_bytes`; readable by
    :func:`floodjax.timeseries.read_series`. **Returns** the path."""
    from pathlib import Path

    from ..io import atomic_write_bytes

    p = Path(path)
    col = "phi_deg" if series.units == "deg" else ("phi_rad" if series.units == "rad" else "x")
    lines = []
    if series.synthetic:
        lines.append("# SYNTHETIC record simulated by floodjax (not a measurement)")
        for k, v in series.provenance.items():
            lines.append(f"# {k}: {v}")
    lines.append(f"time,{col}")
    t = series.t
    lines.extend(f"{ti:.6f},{vi:.10g}" for ti, vi in zip(t, series.values))
    atomic_write_bytes(p, ("\n".join(lines) + "\n").encode())
    return p
