"""The calibration of the simplified flooded-ship model to Murashige, Yamada & Aihara (2000).

The paper publishes ρ = 0.1, ν_φ = ν_θ = 0.05 s⁻¹ and the still-water heels 15.4°, 18.5°,
20.6° at A0 = 0, 0.5, 1.0 s⁻² (from which floodjax derives γ2 and γ4), but not σ²α0, α2,
c1, c2. Its Fig. 12c (Ω = 3.5 rad/s, A0 = 1.0) reports the period-1 folds G¹ at
A1 = 0.03 and 0.14 s⁻² and the Neimark–Sacker point H¹ at A1 ≈ 0.37 s⁻² (§4b): the three
targets of :func:`fig12c_targets`, read off to about ±0.005 s⁻² (the text gives two
digits). The free parameters (:func:`free_parameters`) are the products σ²α0 and σ²α2
[s⁻²] that enter the equations, and c1 [rad⁻²], c2; α2 may be negative as long as the
water's restoring stiffness σ²(α0 + α2φ²) stays positive over the model's roll range of
validity |φ| ≤ 34.2° (:func:`positive_water_stiffness`), and c1 may go to zero (q0 then no
longer depends on the angles).

The other published facts are checks, not targets (docs/calibration.md tabulates them):
:func:`heel_targets` (they do not depend on the free parameters) and
:func:`resonance_tip_targets` (the Ω at which the curves of Fig. 11 come down to their
smallest A1).
"""

from __future__ import annotations

import math

import numpy as np

from ..continuation.kinds import BifurcationKind
from .calibrate import Constraint, FreeParameter
from .targets import BifurcationTarget, CurveTipTarget, EquilibriumTarget

B = BifurcationKind

#: the Fig. 12c conditions
FIG12_AT = {"Omega": 3.5, "A0": 1.0}
#: the Fig. 12c bifurcation values [s⁻²] (paper §4b)
FIG12_G_LOW, FIG12_G_HIGH, FIG12_H = 0.03, 0.14, 0.37
#: how precisely they are read off (the text gives two digits)
FIG12_TOLERANCE = 0.005


def fig12c_targets(*, tolerance: float = FIG12_TOLERANCE, weights=(1.0, 1.0, 1.0)) -> tuple:
    """The three targets of Fig. 12c: the lower and upper fold G¹ (ranks 0 and 1 of the
    folds on the period-1 branch in A1 ∈ [0, 0.8] from the static heel) and the first
    Neimark–Sacker point H¹, at Ω = 3.5 rad/s, A0 = 1.0 s⁻²."""
    kw = dict(parameter="A1", bounds=(0.0, 0.8), at=dict(FIG12_AT), tolerance=tolerance)
    return (
        BifurcationTarget(kind=B.FOLD, value=FIG12_G_LOW, rank=0, weight=weights[0], label="G1 lower fold (Fig. 12c)", **kw),
        BifurcationTarget(kind=B.FOLD, value=FIG12_G_HIGH, rank=1, weight=weights[1], label="G1 upper fold (Fig. 12c)", **kw),
        BifurcationTarget(kind=B.NEIMARK_SACKER, value=FIG12_H, rank=0, weight=weights[2], label="H1 (Fig. 12c)", **kw),
    )


def _free(sigma, a0, a2, c1, c2) -> tuple:
    s2 = float(sigma) ** 2
    return (
        FreeParameter("alpha0", bounds=a0, scale=s2, label="sigma2_alpha0"),
        FreeParameter("alpha2", bounds=a2, scale=s2, label="sigma2_alpha2"),
        FreeParameter("c1", bounds=c1, label="c1"),
        FreeParameter("c2", bounds=c2, label="c2"),
    )


def free_parameters(sigma: float) -> tuple:
    """σ²α0 ∈ [0.01, 6] s⁻², σ²α2 ∈ [−20, 20] s⁻², c1 ∈ [0, 10] rad⁻², c2 ∈ [0.01, 5] for a
    model with the given σ [s⁻¹] (a wide box; the constraint
    :func:`positive_water_stiffness` narrows σ²α2)."""
    return _free(sigma, (0.01, 6.0), (-20.0, 20.0), (0.0, 10.0), (0.01, 5.0))


def design_box(sigma: float) -> tuple:
    """The free parameters with the bounds of the multi-start design used in
    docs/calibration.md: σ²α0 ∈ [0.3, 4], σ²α2 ∈ [−4, 1], c1 ∈ [0, 5], c2 ∈ [0.1, 1.5]
    (where the period-1 branch at Ω = 3.5, A0 = 1 has two folds and an H point below
    A1 = 0.8 often enough for a design to be useful)."""
    return _free(sigma, (0.3, 4.0), (-4.0, 1.0), (0.0, 5.0), (0.1, 1.5))


def positive_water_stiffness(model, params, *, margin: float = 1e-3) -> Constraint:
    """σ²(α0 + α2φ²) > `margin` [s⁻²] for every |φ| within the model's roll range of
    validity (``model.validity_range(params)``, |φ| ≤ 34.2°): the water's restoring
    stiffness (the Hessian of P1 in θ at θ = 0) stays positive over the motion. The
    expression is linear in φ², so its ends φ = 0 and φ = φ_max suffice."""
    vr = model.validity_range(params)
    if vr is None or "phi" not in vr.limits:
        raise ValueError("positive_water_stiffness needs a model with a roll range of validity (a limit on phi)")
    phi2 = float(vr.limits["phi"]) ** 2

    def fn(p):
        s2 = p.sigma**2
        return np.asarray([float(s2 * p.alpha0) - margin, float(s2 * (p.alpha0 + p.alpha2 * phi2)) - margin])

    return Constraint(fn, f"sigma^2 (alpha0 + alpha2 phi^2) > {margin:g} s^-2 for |phi| <= {math.degrees(math.sqrt(phi2)):.4g} deg")


def heel_targets(*, tolerance_deg: float = 0.05) -> tuple:
    """The still-water heels 15.4°, 18.5°, 20.6° at A0 = 0, 0.5, 1.0 s⁻² (paper §4a)."""
    return tuple(
        EquilibriumTarget(value=v, state="phi", degrees=True, at={"A0": a0, "A1": 0.0}, tolerance=tolerance_deg,
                          label=f"heel at A0 = {a0:g}")
        for a0, v in ((0.0, 15.4), (0.5, 18.5), (1.0, 20.6))
    )


#: the resonance frequencies of Fig. 11 [rad/s] (paper §4a): A0 -> (Ω, Ω, Ω)
FIG11_TIPS = {1.0: (1.9, 3.8, 7.7), 0.5: (1.5, 3.2, 6.5)}


def resonance_tip_targets(*, tolerance: float = 0.1) -> tuple:
    """The tips of the fold curves of Fig. 11 near the primary resonance (Ω ≈ 3.8 at
    A0 = 1.0, 3.2 at A0 = 0.5): the Ω where the G¹ curve started from the lower fold of
    the branch at Ω = 3.5 (A0 = 1.0) or 3.0 (A0 = 0.5) reaches its smallest A1."""
    out = []
    for a0, seed in ((1.0, 3.5), (0.5, 3.0)):
        out.append(
            CurveTipTarget(kind=B.FOLD, parameters=("A1", "Omega"), seed=seed, value=FIG11_TIPS[a0][1], rank=0,
                           bounds={"A1": (0.0, 0.8), "Omega": (2.0, 5.0)}, at={"A0": a0}, tolerance=tolerance,
                           label=f"G1 resonance tip at A0 = {a0:g} (Fig. 11)")
        )
    return tuple(out)


__all__ = [
    "FIG11_TIPS",
    "FIG12_AT",
    "design_box",
    "fig12c_targets",
    "free_parameters",
    "heel_targets",
    "positive_water_stiffness",
    "resonance_tip_targets",
]
