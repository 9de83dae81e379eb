"""The synthetic ship record of the RBF examples, tests and benchmark, and the tangent-flow
reference of the model that produced a synthetic record.

The record is :func:`floodjax.timeseries.synthetic_tank_record` (the one synthetic
stand-in for the paper's unpublished tank record) with the FloodedShip's **provisional**
coefficients pinned (``default_params(preset="provisional")``): at Ω = 3.5 rad/s,
A0 = 1.0, A1 = 0.7 that ship is chaotic (tangent-flow spectrum ≈ {0.19, −0.33, −0.52,
−0.56} 1/s), while floodjax's default (calibrated) ship is quasi-periodic there. The RBF
results in docs/rbf.md were measured on this record; pinning the preset keeps them
reproducible when the defaults change.
"""

from __future__ import annotations

import numpy as np

from ..timeseries import Series, synthetic_tank_record
from ..timeseries.synthetic import TANK_DT, TANK_PARAMETERS, TANK_TRANSIENT

__all__ = ["ship_record", "record_flow_parameters", "embedded_flow_reference"]


def _provisional(**overrides):
    from ..models.flooded_ship import provisional_params

    return provisional_params(**{**TANK_PARAMETERS, **overrides})


def ship_record(n_samples: int = 12_000, *, dt: float = TANK_DT, A1: float = TANK_PARAMETERS["A1"],
                transient: float = TANK_TRANSIENT, noise_deg: float = 0.0, seed: int = 0) -> Series:
    """The SYNTHETIC roll record [deg] of the RBF examples: the FloodedShip with its
    provisional coefficients at Ω = 3.5 rad/s, A0 = 1.0 s⁻², `A1` s⁻² (default 0.7,
    chaotic), `n_samples` samples every `dt` seconds after `transient` seconds, optional
    Gaussian noise of `noise_deg` degrees (see
    :func:`floodjax.timeseries.synthetic_tank_record`, which does the work).

    **Returns** a :class:`floodjax.timeseries.Series` (``synthetic=True``; its
    `provenance` names the parameters, which :func:`record_flow_parameters` reads back).
    """
    return synthetic_tank_record(params=_provisional(A1=float(A1)), n_samples=n_samples, dt=dt, transient=transient,
                                 noise_deg=noise_deg, seed=seed)


def record_flow_parameters(record: Series):
    """The model and parameters that produced a synthetic record, from its provenance:
    ``(model, params)``, or ``None`` for a measured record or a model floodjax cannot
    rebuild by name (only :class:`floodjax.FloodedShip` records are recognised)."""
    from ..models import FloodedShip

    if not isinstance(record, Series) or not record.synthetic:
        return None
    prov = record.provenance
    if prov.get("model") != "FloodedShip" or not isinstance(prov.get("parameters"), dict):
        return None
    model = FloodedShip()
    return model, model.default_params().replace(**{k: float(v) for k, v in prov["parameters"].items()})


def embedded_flow_reference(exponents, dim: int, *, forced: bool) -> np.ndarray:
    """The exponents a `dim`-dimensional delay embedding of a scalar record of a flow
    should show, from the flow's tangent-space spectrum (largest first, 1/s): for a
    periodically forced flow the record lives in the extended phase space (state, forcing
    phase), whose spectrum is {λ1, 0, λ2, …} (the 0 of the phase after the positive
    exponent); an autonomous flow already has its zero exponent. Padded with NaN when the
    flow has fewer exponents than `dim`.
    """
    lam = np.sort(np.asarray(exponents, dtype=np.float64))[::-1]
    if forced:
        lam = np.sort(np.concatenate([lam, [0.0]]))[::-1]
    out = np.full(int(dim), np.nan)
    k = min(int(dim), lam.size)
    out[:k] = lam[:k]
    return out

