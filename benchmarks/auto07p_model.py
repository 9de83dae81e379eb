"""AUTO-07p's own model of floodjax's flooded ship, for ``bench_auto07p.py``.

Writes the Fortran user file (``FUNC``, ``STPNT``) of the simplified flooded-ship model of
Murashige, Yamada & Aihara (2000), eqs. (3.15)–(3.16), exactly as
``floodjax.FloodedShip.vector_field_given_forcing`` integrates it, with the coefficients
taken at run time from the floodjax parameters it is given, so that the two codes always
compute the same model. The periodic forcing is made autonomous the way AUTO-07p's forced
demos do (demo ``frc``; Doedel et al., *AUTO-07p manual*, §"periodically forced
systems"): two more states on the attracting limit cycle of

    x' = x + Ω y − x (x² + y²),    y' = −Ω x + y − y (x² + y²),

whose solution ``x = sin(Ω t), y = cos(Ω t)`` gives
``sin(Ω t + ψ) = x cos ψ + y sin ψ``, so the wave moment is
``f = A0 + A1 (x cos ψ + y sin ψ)``, floodjax's ``forcing(t, params)``.

State ``U = (φ, θ, φ̇, θ̇, x, y)``; AUTO parameters ``PAR(1) = A1``, ``PAR(2) = Ω``,
``PAR(3) = A0``, ``PAR(11)`` = the period 2π/Ω (AUTO's convention for periodic orbits).
The Jacobians ``DFDU`` and ``DFDP`` are analytic (``JAC = 1``): AUTO's extended systems for
folds and torus points contain ``DFDU``, so a finite-difference Jacobian would put its
O(1e-7) truncation error into the located bifurcation values.

This module only writes text and runs processes; it imports neither floodjax nor JAX
(``bench_auto07p.py`` passes the parameters in as a mapping of floats).
"""

from __future__ import annotations

import math
import os
import re
import resource
import shutil
import signal
import subprocess
import time
from pathlib import Path

#: where the Debian package puts AUTO-07p's compiled library
AUTO_DIR = Path(os.environ.get("AUTO_DIR", "/usr/lib/auto-07p"))
#: the coefficients of the model that the Fortran file fixes (all but A0, A1, Ω, which
#: are AUTO parameters PAR(3), PAR(1), PAR(2))
FIXED = ("rho", "sigma", "alpha0", "alpha2", "gamma2", "gamma4", "c1", "c2", "nu_phi", "nu_theta", "psi")

_FUNC = """\
!   the flooded ship of Murashige, Yamada & Aihara (2000), eqs. (3.15)-(3.16), as
!   floodjax.FloodedShip integrates it; written by floodjax's benchmarks/auto07p_model.py
!   from floodjax.default_params() (do not edit: regenerated on every run)
      SUBROUTINE FUNC(NDIM,U,ICP,PAR,IJAC,F,DFDU,DFDP)
      IMPLICIT NONE
      INTEGER, INTENT(IN) :: NDIM, ICP(*), IJAC
      DOUBLE PRECISION, INTENT(IN) :: U(NDIM), PAR(*)
      DOUBLE PRECISION, INTENT(OUT) :: F(NDIM)
      DOUBLE PRECISION, INTENT(INOUT) :: DFDU(NDIM,NDIM), DFDP(NDIM,*)
      DOUBLE PRECISION, PARAMETER :: RHO = {rho}
      DOUBLE PRECISION, PARAMETER :: SIG = {sigma}
      DOUBLE PRECISION, PARAMETER :: AL0 = {alpha0}
      DOUBLE PRECISION, PARAMETER :: AL2 = {alpha2}
      DOUBLE PRECISION, PARAMETER :: GA2 = {gamma2}
      DOUBLE PRECISION, PARAMETER :: GA4 = {gamma4}
      DOUBLE PRECISION, PARAMETER :: C1 = {c1}
      DOUBLE PRECISION, PARAMETER :: C2 = {c2}
      DOUBLE PRECISION, PARAMETER :: NUP = {nu_phi}
      DOUBLE PRECISION, PARAMETER :: NUT = {nu_theta}
      DOUBLE PRECISION, PARAMETER :: CPS = {cos_psi}
      DOUBLE PRECISION, PARAMETER :: SPS = {sin_psi}
      DOUBLE PRECISION PHI, TH, DPHI, DTH, X, Y, A1, OM, A0, S, D, DEN, Q0, DQ0, DDQ0
      DOUBLE PRECISION A, H, HS, HD, S2, W, R1, R2, RR
      DOUBLE PRECISION R1V(4), R2V(4), AV(4)
      INTEGER J
      PHI = U(1)
      TH = U(2)
      DPHI = U(3)
      DTH = U(4)
      X = U(5)
      Y = U(6)
      A1 = PAR(1)
      OM = PAR(2)
      A0 = PAR(3)
      S = PHI + TH
      D = DPHI + DTH
      DEN = 1.0D0 + C1*S**2
      Q0 = C2/DEN
      DQ0 = -2.0D0*C1*C2*S/DEN**2
      A = RHO*Q0
      S2 = SIG**2
      H = 0.5D0*RHO*DQ0*D**2
      W = X*CPS + Y*SPS
      R1 = A0 + A1*W - NUP*DPHI - H                                    &
     &     - S2*(2.0D0*AL2*PHI*TH**2 + 2.0D0*GA2*PHI + 4.0D0*GA4*PHI**3)
      R2 = -NUT*DTH - H - S2*2.0D0*(AL0 + AL2*PHI**2)*TH
      RR = X**2 + Y**2
      F(1) = DPHI
      F(2) = DTH
      F(3) = R1 - R2
      F(4) = -R1 + R2 + R2/A
      F(5) = X + OM*Y - X*RR
      F(6) = -OM*X + Y - Y*RR
      IF (IJAC == 0) RETURN
!     analytic Jacobian in U (columns phi, theta, phi', theta'; then x, y)
      DDQ0 = -2.0D0*C1*C2/DEN**2 + 8.0D0*C1**2*C2*S**2/DEN**3
      HS = 0.5D0*RHO*DDQ0*D**2
      HD = RHO*DQ0*D
      R1V(1) = -HS - S2*(2.0D0*AL2*TH**2 + 2.0D0*GA2 + 12.0D0*GA4*PHI**2)
      R1V(2) = -HS - S2*4.0D0*AL2*PHI*TH
      R1V(3) = -NUP - HD
      R1V(4) = -HD
      R2V(1) = -HS - S2*4.0D0*AL2*PHI*TH
      R2V(2) = -HS - S2*2.0D0*(AL0 + AL2*PHI**2)
      R2V(3) = -HD
      R2V(4) = -NUT - HD
      AV(1) = RHO*DQ0
      AV(2) = RHO*DQ0
      AV(3) = 0.0D0
      AV(4) = 0.0D0
      DFDU(:,:) = 0.0D0
      DFDU(1,3) = 1.0D0
      DFDU(2,4) = 1.0D0
      DO J = 1, 4
        DFDU(3,J) = R1V(J) - R2V(J)
        DFDU(4,J) = -R1V(J) + R2V(J) + R2V(J)/A - R2*AV(J)/A**2
      END DO
      DFDU(3,5) = A1*CPS
      DFDU(3,6) = A1*SPS
      DFDU(4,5) = -A1*CPS
      DFDU(4,6) = -A1*SPS
      DFDU(5,5) = 1.0D0 - RR - 2.0D0*X**2
      DFDU(5,6) = OM - 2.0D0*X*Y
      DFDU(6,5) = -OM - 2.0D0*X*Y
      DFDU(6,6) = 1.0D0 - RR - 2.0D0*Y**2
      IF (IJAC == 1) RETURN
!     analytic Jacobian in PAR(1) = A1, PAR(2) = Omega, PAR(3) = A0
      DFDP(:,1:3) = 0.0D0
      DFDP(3,1) = W
      DFDP(4,1) = -W
      DFDP(5,2) = Y
      DFDP(6,2) = -X
      DFDP(3,3) = 1.0D0
      DFDP(4,3) = -1.0D0
      END SUBROUTINE FUNC
"""

_REST = """\
      SUBROUTINE STPNT(NDIM,U,PAR,T)
!     the unforced ship (A1 = 0) at its static heel, the oscillator on its limit cycle
      IMPLICIT NONE
      INTEGER, INTENT(IN) :: NDIM
      DOUBLE PRECISION, INTENT(INOUT) :: U(NDIM), PAR(*)
      DOUBLE PRECISION, INTENT(IN) :: T
      DOUBLE PRECISION TPI
      TPI = 8.0D0*DATAN(1.0D0)
      PAR(1) = {A1}
      PAR(2) = {Omega}
      PAR(3) = {A0}
      PAR(11) = TPI/PAR(2)
      U(1) = {heel}
      U(2) = 0.0D0
      U(3) = 0.0D0
      U(4) = 0.0D0
      U(5) = DSIN(TPI*T)
      U(6) = DCOS(TPI*T)
      END SUBROUTINE STPNT
      SUBROUTINE BCND
      END SUBROUTINE BCND
      SUBROUTINE ICND
      END SUBROUTINE ICND
      SUBROUTINE FOPT
      END SUBROUTINE FOPT
      SUBROUTINE PVLS
      END SUBROUTINE PVLS
"""


def fortran_real(v: float) -> str:
    """`v` as a Fortran double-precision literal that reads back bit-for-bit (``repr``'s
    17 significant digits with a ``D`` exponent)."""
    v = float(v)
    if not math.isfinite(v):
        raise ValueError(f"expected a finite coefficient, got {v!r}")
    m, _, e = f"{v:.17e}".partition("e")
    return f"{m}D{int(e)}"


def static_heel(p: dict) -> float:
    """The largest root φ of the static roll balance at θ = 0, A1 = 0:
    A0 = σ² (2 γ2 φ + 4 γ4 φ³) (the stable heel the start is corrected from) [rad]."""
    import numpy as np

    s2 = p["sigma"] ** 2
    roots = np.roots([4.0 * s2 * p["gamma4"], 0.0, 2.0 * s2 * p["gamma2"], -p["A0"]])
    return float(max(r.real for r in roots if abs(r.imag) < 1e-12))


def fortran_source(p: dict) -> str:
    """The Fortran user file of the model with the coefficients of `p` (a mapping of
    parameter names to floats, floodjax's names: ``FloodedShipParams.to_dict()``); the start
    (``STPNT``) is the unforced ship at `p`'s Ω and A0 (A1 = 0)."""
    missing = [k for k in (*FIXED, "A0", "Omega") if k not in p]
    if missing:
        raise ValueError(f"parameters {missing} missing from the mapping given to fortran_source")
    if float(p["rho"]) * float(p["c2"]) <= 0.0:
        raise ValueError("the AUTO model needs a flooded ship (rho * c2 > 0: the water inertia is divided by)")
    vals = {k: fortran_real(float(p[k])) for k in FIXED}
    vals["cos_psi"] = fortran_real(math.cos(float(p["psi"])))
    vals["sin_psi"] = fortran_real(math.sin(float(p["psi"])))
    rest = {"A1": fortran_real(0.0), "Omega": fortran_real(float(p["Omega"])), "A0": fortran_real(float(p["A0"])),
            "heel": fortran_real(static_heel({k: float(v) for k, v in p.items()}))}
    return _FUNC.format(**vals) + _REST.format(**rest)


def constants(**c) -> str:
    """An AUTO-07p constants file (the ``c.`` format, ``KEY = value`` lines) from keyword
    values: lists as ``[...]``, dicts as ``{k: v}``."""
    lines = []
    for k, v in c.items():
        if isinstance(v, dict):
            inner = ", ".join(f"{kk}: {vv!r}" if not isinstance(vv, list) else f"{kk}: {vv!r}" for kk, vv in v.items())
            lines.append(f"{k} = {{{inner}}}")
        else:
            lines.append(f"{k} = {v!r}")
    return "\n".join(lines) + "\n"


def have_auto() -> bool:
    """Whether AUTO-07p's library (the Debian package) and gfortran are installed."""
    return shutil.which("gfortran") is not None and (AUTO_DIR / "lib" / "main.o").exists()


def _cpu_children() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def build(workdir: Path, source: str, name: str = "ship") -> dict:
    """Compile and link the user file against AUTO-07p's objects the way AUTO's own
    ``cmds.make`` does (``gfortran -O2 -fopenmp``); returns the executable's path and the
    wall and CPU seconds of the build."""
    workdir.mkdir(parents=True, exist_ok=True)
    src = workdir / f"{name}.f90"
    src.write_text(source)
    flags = ["-O2", "-fopenmp", "-std=legacy"]
    objs = sorted(str(p) for p in (AUTO_DIR / "lib").glob("*.o"))
    c0, t0 = _cpu_children(), time.perf_counter()
    subprocess.run(["gfortran", *flags, "-c", src.name, "-o", f"{name}.o"], cwd=workdir, check=True)
    subprocess.run(["gfortran", *flags, f"{name}.o", "-o", f"{name}.exe", *objs], cwd=workdir, check=True)
    return dict(exe=workdir / f"{name}.exe", wall=time.perf_counter() - t0, cpu=_cpu_children() - c0)


_TOTAL = re.compile(r"Total Time\s+([0-9.Ee+-]+)")


def run(exe: Path, workdir: Path, consts: str, start: Path | None = None, tag: str = "run") -> dict:
    """Run AUTO once in `workdir`: the constants go to ``fort.2``, the restart solutions
    `start` (an ``s.`` file) to ``fort.3``; the b-, s- and d-output are kept as
    ``b.TAG``, ``s.TAG``, ``d.TAG``. Returns wall and CPU seconds of the process, AUTO's own
    "Total Time" and the paths."""
    (workdir / "fort.2").write_text(consts)
    if start is not None:
        shutil.copyfile(start, workdir / "fort.3")
    elif (workdir / "fort.3").exists():
        (workdir / "fort.3").unlink()
    env = dict(os.environ, OMP_NUM_THREADS="1")
    c0, t0 = _cpu_children(), time.perf_counter()
    pr = subprocess.run([str(exe)], cwd=workdir, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    wall, cpu = time.perf_counter() - t0, _cpu_children() - c0
    (workdir / f"out.{tag}").write_text(pr.stdout)
    # AUTO-07p 0.9.2 sometimes aborts in the deallocation at the very end of a run
    # (bvp.f90 CNRLBV, glibc "free(): invalid next size"; seen on curve runs, with analytic and
    # difference Jacobians alike), after its b-, s- and d-files are complete: such a run is
    # kept, marked `aborted_at_exit`, its time is the process CPU time (AUTO prints none)
    aborted = pr.returncode == -signal.SIGABRT and "free()" in pr.stdout and (workdir / "fort.7").exists()
    if pr.returncode != 0 and not aborted:
        raise RuntimeError(f"AUTO run {tag!r} failed (rc {pr.returncode}):\n{pr.stdout[-2000:]}")
    for unit, pre in (("fort.7", "b"), ("fort.8", "s"), ("fort.9", "d")):
        if (workdir / unit).exists():
            os.replace(workdir / unit, workdir / f"{pre}.{tag}")
    m = _TOTAL.findall(pr.stdout)
    return dict(wall=wall, cpu=cpu, auto_time=float(m[-1]) if m else cpu, stdout=pr.stdout, aborted_at_exit=aborted,
                b=workdir / f"b.{tag}", s=workdir / f"s.{tag}", d=workdir / f"d.{tag}")


def read_b(path: Path) -> list[dict]:
    """The solution rows of an AUTO b-file: branch number, point number, type code
    (AUTO's ITP: 5 LP, 6 BP, 7 PD, 8 TR, 9 EP, -9 MX, 4 UZ for periodic orbits), label and
    the printed columns (PAR(ICP(1)), the L2 norm, max/min of the components, further
    parameters), as floats."""
    rows = []
    for line in Path(path).read_text().splitlines():
        parts = line.split()
        if len(parts) < 5 or parts[0] == "0":
            continue
        try:
            ibr, pt, ty, lab = (int(x) for x in parts[:4])
            vals = [float(x.replace("D", "E")) for x in parts[4:]]
        except ValueError:
            continue
        rows.append(dict(branch=ibr, point=pt, type=ty, label=lab, values=vals))
    return rows


def header_columns(path: Path) -> list[str]:
    """The column names of an AUTO b-file (its ``0 ... PT TY LAB ...`` header line)."""
    for line in Path(path).read_text().splitlines():
        if line.startswith("   0") and "PT" in line and "TY" in line:
            cols = re.split(r"\s{2,}", line.strip())
            return cols[1:]
    return []
