"""The AUTO-07p model of ``benchmarks/bench_auto07p.py`` computes floodjax's flooded ship.

The benchmark compares bifurcation values of floodjax and AUTO-07p to ~1e-8; that only
checks the two codes against each other if AUTO integrates the same vector field. These
tests compile the Fortran user file that ``benchmarks/auto07p_model.py`` generates (the
file the benchmark builds AUTO with) together with a small driver, and compare its
right-hand side and analytic Jacobians with floodjax's field and JAX's derivatives of it.
They need only ``gfortran`` (not AUTO itself) and are skipped without it; the generator's
number formatting and start point are checked without a compiler.
"""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import floodjax as fj

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
import auto07p_model as am  # noqa: E402

#: ship states (φ, θ, φ̇, θ̇) [rad, rad/s] and times t [s]: near the heel, on a large
#: orbit, and one with a strongly tilted water surface
STATES = [
    ((0.36, 0.0, 0.0, 0.0), 0.0),
    ((0.48, 0.06, 0.45, -0.28), 0.37),
    ((0.21, -0.15, -0.9, 1.1), 1.234),
    ((-0.05, 0.3, 0.2, 0.7), 2.5),
]


def _param_sets():
    """The default (calibrated) ship, and one that exercises every term the calibrated
    coefficients switch off (c1 ≠ 0, α2 ≠ 0 with the provisional preset's c1, ψ ≠ 0)."""
    p0 = fj.default_params(A0=1.0, A1=0.3, Omega=3.5)
    p1 = fj.default_params(preset="provisional", A0=0.7, A1=0.45, Omega=2.7, psi=0.4,
                           alpha2=-0.02)
    return [("calibrated", p0), ("all-terms", p1)]


def _driver(p, cases) -> str:
    lines = ["      PROGRAM DRV", "      IMPLICIT NONE",
             "      DOUBLE PRECISION U(6), PAR(36), F(6), DFDU(6,6), DFDP(6,36)",
             "      INTEGER ICP(3), I", "      ICP = (/1, 2, 3/)", "      PAR = 0.0D0",
             f"      PAR(1) = {am.fortran_real(float(p.A1))}", f"      PAR(2) = {am.fortran_real(float(p.Omega))}",
             f"      PAR(3) = {am.fortran_real(float(p.A0))}"]
    for u in cases:
        lines.append("      U = (/" + ", ".join(am.fortran_real(v) for v in u) + "/)")
        lines += ["      DFDU = 0.0D0", "      DFDP = 0.0D0",
                  "      CALL FUNC(6, U, ICP, PAR, 2, F, DFDU, DFDP)",
                  "      WRITE(*, '(6ES26.17E3)') F",
                  "      DO I = 1, 6", "        WRITE(*, '(6ES26.17E3)') DFDU(I, :)", "      END DO",
                  "      DO I = 1, 3", "        WRITE(*, '(6ES26.17E3)') DFDP(:, I)", "      END DO"]
    lines.append("      END PROGRAM DRV")
    return "\n".join(lines) + "\n"


def _run_fortran(tmp_path, p, cases):
    src = am.fortran_source({k: float(v) for k, v in p.to_dict().items()})
    (tmp_path / "ship.f90").write_text(src)
    (tmp_path / "drv.f90").write_text(_driver(p, cases))
    subprocess.run(["gfortran", "-O0", "-ffree-line-length-none", "ship.f90", "drv.f90", "-o", "drv"],
                   cwd=tmp_path, check=True, capture_output=True)
    out = subprocess.run(["./drv"], cwd=tmp_path, check=True, capture_output=True, text=True).stdout
    rows = np.array([[float(x) for x in line.split()] for line in out.splitlines() if line.strip()])
    return rows.reshape(len(cases), 10, 6)


_MODEL = fj.FloodedShip()
#: JAX's derivatives of floodjax's field in u, in the forcing value f and in the parameters
#: (jitted once: the parameter sets share one structure)
_JAC_U = jax.jit(jax.jacfwd(lambda v, t, q, g: _MODEL.vector_field_given_forcing(t, v, q, g)))
_JAC_F = jax.jit(jax.jacfwd(lambda g, t, v, q: _MODEL.vector_field_given_forcing(t, v, q, g)))
_JAC_P = jax.jit(jax.jacfwd(lambda q, t, v: _MODEL.vector_field(t, v, q)))

needs_gfortran = pytest.mark.skipif(shutil.which("gfortran") is None, reason="gfortran is not installed")


@needs_gfortran
@pytest.mark.parametrize("name,p", _param_sets(), ids=[n for n, _ in _param_sets()])
def test_fortran_field_equals_floodjax(tmp_path, name, p):
    """The compiled FUNC of the generated AUTO model equals floodjax's
    ``FloodedShip.vector_field`` at four states, with the oscillator on its limit cycle
    (x, y) = (sin Ωt, cos Ωt) standing for the time (so ``A0 + A1(x cos ψ + y sin ψ)`` is
    floodjax's ``forcing(t, params)``), to 1e-12: both evaluate the same formulas in
    float64, so they differ only by rounding (~1e-15); the oscillator's own components
    equal d/dt (sin Ωt, cos Ωt) = (Ω y, −Ω x) on the cycle."""
    model = fj.FloodedShip()
    om = float(p.Omega)
    cases = [(*u, math.sin(om * t), math.cos(om * t)) for u, t in STATES]
    out = _run_fortran(tmp_path, p, cases)
    for (u, t), c, o in zip(STATES, cases, out):
        ref = np.asarray(model.vector_field(jnp.float64(t), jnp.array(u), p))
        np.testing.assert_allclose(o[0, :4], ref, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(o[0, 4:], [om * c[5], -om * c[4]], rtol=1e-12, atol=1e-12)


@needs_gfortran
@pytest.mark.parametrize("name,p", _param_sets(), ids=[n for n, _ in _param_sets()])
def test_fortran_jacobians_equal_autodiff(tmp_path, name, p):
    """The analytic DFDU and DFDP of the generated model (AUTO runs with JAC = 1, so its
    fold and torus extended systems contain them) equal JAX's forward-mode derivatives of
    floodjax's field to 1e-12: d/du of the ship's four equations, d/df of the forcing
    times the forcing's derivative in (x, y) (A1 cos ψ, A1 sin ψ), d/dA1 and d/dA0
    (jax.jacfwd of ``vector_field_given_forcing`` and of ``vector_field`` in the parameters),
    and the oscillator's analytic derivatives."""
    model = fj.FloodedShip()
    om, a1, psi = float(p.Omega), float(p.A1), float(p.psi)
    cases = [(*u, math.sin(om * t), math.cos(om * t)) for u, t in STATES]
    out = _run_fortran(tmp_path, p, cases)
    for (u, t), c, o in zip(STATES, cases, out):
        uu, tt = jnp.array(u), jnp.float64(t)
        f = model.forcing(tt, p)
        dfdu = o[1:7]
        j_u = np.asarray(_JAC_U(uu, tt, p, f))
        np.testing.assert_allclose(dfdu[:4, :4], j_u, rtol=1e-12, atol=1e-12)
        j_f = np.asarray(_JAC_F(f, tt, uu, p))
        np.testing.assert_allclose(dfdu[:4, 4], j_f * a1 * math.cos(psi), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(dfdu[:4, 5], j_f * a1 * math.sin(psi), rtol=1e-12, atol=1e-12)
        x, y = c[4], c[5]
        r2 = x * x + y * y
        osc = np.array([[1 - r2 - 2 * x * x, om - 2 * x * y], [-om - 2 * x * y, 1 - r2 - 2 * y * y]])
        np.testing.assert_allclose(dfdu[4:, 4:], osc, rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(dfdu[4:, :4], 0.0)
        dp = o[7:10]  # rows: d/dA1, d/dOmega, d/dA0
        g = _JAC_P(p, tt, uu)
        np.testing.assert_allclose(dp[0, :4], np.asarray(g.A1), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(dp[2, :4], np.asarray(g.A0), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(dp[1], [0, 0, 0, 0, y, -x], rtol=0, atol=0)


def test_fortran_literals_round_trip():
    """Coefficients are written as Fortran double literals that read back to the same
    float64 bit for bit (17 significant digits), so AUTO's model has floodjax's numbers
    exactly; non-finite values are refused."""
    p = fj.default_params()
    for v in [*(float(x) for x in p.to_dict().values()), 1e-300, -2.5e17, 0.1, math.pi]:
        lit = am.fortran_real(v)
        assert "D" in lit
        assert float(lit.replace("D", "e")) == v
    with pytest.raises(ValueError, match="finite"):
        am.fortran_real(float("nan"))


def test_start_is_floodjax_static_heel():
    """AUTO's start (STPNT) is the unforced ship at its stable static heel: the generator's
    root of A0 = σ²(2γ2 φ + 4γ4 φ³) equals floodjax's ``rest_state`` (its largest stable
    root) to 1e-12 rad at A0 = 0 (the published 15.4°, derived) and A0 = 1; a dry ship
    (ρ = 0), for which the model divides by the water inertia, is refused."""
    for a0 in (0.0, 1.0):
        p = fj.default_params(A0=a0)
        heel = am.static_heel({k: float(v) for k, v in p.to_dict().items()})
        ref = float(np.asarray(fj.FloodedShip().rest_state(p))[0])
        assert abs(heel - ref) < 1e-12
    assert abs(math.degrees(am.static_heel({k: float(v) for k, v in fj.default_params(A0=0.0).to_dict().items()}))
               - 15.4) < 1e-9
    with pytest.raises(ValueError, match="flooded"):
        am.fortran_source({k: float(v) for k, v in fj.default_params(rho=0.0).to_dict().items()})
