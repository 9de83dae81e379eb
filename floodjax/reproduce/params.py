"""Parameter sets of the reproduction and where their values come from."""

from __future__ import annotations

from typing import Any, Mapping

#: the coefficients whose source depends on the preset (the paper does not publish them)
PRESET_COEFFICIENTS = ("alpha0", "alpha2", "c1", "c2")


def ship(preset: str, **overrides):
    """The flooded ship's parameters of `preset` with `overrides`
    (``floodjax.default_params(preset=..., ...)``)."""
    from ..models.flooded_ship import default_params

    return default_params(preset=preset, **overrides)


def tank_record_params():
    """The parameters of the synthetic tank record (Figs 1–7): the provisional ship at the
    chaotic point :data:`floodjax.timeseries.TANK_PARAMETERS` (the record's own choice,
    whatever the preset of the run)."""
    from ..timeseries import TANK_PARAMETERS

    return ship("provisional", **TANK_PARAMETERS)


def sources(params, preset: str) -> dict[str, dict[str, Any]]:
    """``{name: {"value", "units", "source", "note"}}`` for every parameter of `params`
    (``ParamInfo.source`` of its class; σ²α0-type coefficients of the flooded ship carry the
    preset they come from)."""
    info: Mapping = type(params).info
    out = {}
    for name, value in params.to_dict().items():
        i = info.get(name)
        src = i.source if i is not None else "user"
        note = i.note if i is not None else ""
        if name in PRESET_COEFFICIENTS and src in ("calibrated", "provisional"):
            src = preset
            if preset == "provisional":
                note = "chosen by hand so the model behaves qualitatively like the paper's Fig. 12 (not published)"
        out[name] = {"value": value, "units": i.units if i is not None else "", "source": src, "note": note}
    return out
