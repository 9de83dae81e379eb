"""floodjax beside AUTO-07p on the same flooded ship, the same branch and the same curves.

AUTO-07p (Doedel et al.; the Debian package ``auto-07p`` 0.9.2: ``apt-get install auto-07p
gfortran``) is given its own model of floodjax's default (calibrated) flooded ship:
``benchmarks/auto07p_model.py`` writes the Fortran user file from
``floodjax.default_params()`` at run time (eqs. 3.15–3.16 as ``FloodedShip`` integrates
them, the forcing made autonomous with AUTO's forced-system oscillator, analytic
Jacobians), so both codes always compute the same model. Two jobs, as a user runs them:

1. the period-1 branch in A1 ∈ [0, 0.8] at Ω = 3.5, A0 = 1 (the README's
   ``floodjax continue``; Fig. 12c): AUTO starts from the unforced ship at its static heel
   (A1 = 0; its ``STPNT``) and detects folds (LP) and torus (TR) / period-doubling (PD)
   points;
2. the bifurcation set of the README's ``floodjax curves`` (Ω ∈ [2, 5], A1 ∈ [0, 0.8], seed
   lines Ω = 3.0 and 3.5, period ≤ 2): AUTO computes both seed branches, switches at the
   period doubling onto the period-2 branch, and continues every fold, period-doubling and
   torus point it finds there (one per curve, as floodjax does: G¹, I¹, H¹, I²) in both
   directions in (A1, Ω) (``ISW = 2``; a start run that generates the extended system's
   data, then the continuation), stopping at the window's edges (``UZSTOP``).

Timings (wall and CPU seconds of the child processes; the machine is shared, so both are
printed with the load average):

- AUTO: the whole job (writing the files, ``gfortran`` build against AUTO's library, every
  run), and the runs alone with the build done (best and worst of ``--repeat``); per point
  from AUTO's own "Total Time" (wall clock) and from the processes' CPU time over the points
  in its b-files. AUTO's executable is run directly (``fort.2`` constants, ``fort.3``
  restart file: the lean route); the branch is also timed through AUTO's Python shell
  (``autox`` with a ``run(e=..., c=...)`` script, its ``make`` building the executable), the
  way its manual has users run it;
- floodjax: the same commands as fresh processes, cold (an empty ``--cache-dir``: every
  program compiles) and cached (the same directory again), ``--plot ''`` (AUTO draws
  nothing either); per point from the commands' own ``stats`` (``step_time_s`` over
  ``n_points``) and, warm, from a second call of the same command in one process.

The bifurcation values of both are printed with their difference: the folds and the torus
point on the branch, the seed branches' special points, the codimension-two points of the
curves (AUTO's R1–R4 and the cusp, i.e. the fold curve's own fold) and floodjax curve points
at which AUTO is asked for a point (``UZR`` at floodjax's Ω). AUTO's settings:
``--ntst`` mesh intervals (default 40; 80 on the period-2 branch) of ``NCOL = 4`` Gauss
collocation points, ``EPSL = EPSU = 1e-10``, ``EPSS = 1e-9`` on the branches and ``1e-7`` on
the curves (location of special points; with 1e-9 AUTO-07p 0.9.2 turns back at the 1:1
resonance of the fold curve and then aborts); floodjax's: its
defaults (fixed-step Dopri8 at the steps per period of the model's accuracy table,
Newton ``tol = 1e-11``, location ``locate_tol = 1e-10``).

Usage::

    python benchmarks/bench_auto07p.py                  # everything (about 4 minutes on 2 shared cores)
    python benchmarks/bench_auto07p.py --only branch    # the branch only
    python benchmarks/bench_auto07p.py --no-floodjax    # AUTO alone
    python benchmarks/bench_auto07p.py --json out.json --keep /tmp/auto_ship
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import auto07p_model as am  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent

#: the README's commands (docs/tutorial.md), without their figures
BRANCH_ARGS = ["continue", "--param", "A1", "--range", "0,0.8", "--set", "Omega=3.5", "--set", "A0=1.0"]
CURVES_ARGS = ["curves", "--x", "Omega", "--x-range", "2,5", "--y", "A1", "--y-range", "0,0.8", "--seed", "3.0",
               "--seed", "3.5", "--set", "A0=1.0"]
#: AUTO's point types (:func:`ty`): LP, PD, TR, UZ
LP, PD, TR, UZ = 5, 7, 8, 4


def ty(row) -> int:
    """AUTO's point type of a b-file row without the branch type (ITP mod 10, with ITP's
    sign): 5 LP, 7 PD, 8 TR, 9/-9 EP, -4 UZ, -5..-8 the resonances R1..R4 on curves."""
    t = row["type"]
    return int(math.copysign(abs(t) % 10, t))


def _cpu_children() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


# ----------------------------------------------------------------------------------------------------
# AUTO-07p


def auto_settings(ntst: int) -> dict:
    """The constants common to every run (AUTO-07p manual, ch. 10: NTST mesh intervals, NCOL
    collocation points, EPSL/EPSU Newton tolerances, EPSS location of special points)."""
    return dict(NDIM=6, IPS=2, ILP=1, NTST=ntst, NCOL=4, IAD=3, ISP=2, IPLT=0, NBC=0, NINT=0, NMX=2000,
                RL0=-1.0, RL1=2.0, A0=-1e6, A1=1e6, NPR=100000, MXBF=0, IID=2, ITMX=8, ITNW=7, NWTN=3, JAC=1,
                EPSL=1e-10, EPSU=1e-10, EPSS=1e-9, DS=0.005, DSMIN=1e-5, DSMAX=0.02, IADS=1)


def auto_job(work: Path, params: dict, *, ntst: int, curves: bool, uzr: dict | None = None, build: bool = True) -> dict:
    """AUTO's whole job in `work`: the Fortran file, its build (`build`) and the runs.
    Returns timings, the b-file rows of every run and AUTO's own times."""
    c0, t0 = _cpu_children(), time.perf_counter()
    res = dict(runs={})
    if build:
        b = am.build(work, am.fortran_source(params))
        res["build"] = dict(wall=b["wall"], cpu=b["cpu"])
    exe = work / "ship.exe"
    base = auto_settings(ntst)

    def run(tag, start=None, **c):
        r = am.run(exe, work, am.constants(**{**base, **c}), start=start, tag=tag)
        rows = am.read_b(r["b"]) if r["b"].exists() else []
        res["runs"][tag] = dict(wall=r["wall"], cpu=r["cpu"], auto_time=r["auto_time"], rows=rows,
                                aborted_at_exit=r["aborted_at_exit"],
                                cols=am.header_columns(r["b"]) if r["b"].exists() else [])
        return r, rows

    # 1. the period-1 branch at Omega = 3.5 from the unforced ship (STPNT), A1 from 0 to 0.8
    run("branch35", IRS=0, ISW=1, ICP=[1, 11], RL0=-1e-3, RL1=0.8)
    if curves:
        # EPSS = 1e-7 on the curves: with 1e-9 AUTO-07p 0.9.2 aborts at the end of some curve runs
        # (heap corruption, "free(): invalid next size", with analytic and with difference Jacobians)
        curve_c = dict(NMX=400, DSMAX=0.05, EPSS=1e-7, RL0=0.0, RL1=0.85, UZSTOP={1: [0.0, 0.8], 2: [2.0, 5.0]})
        run("branch30", IRS=0, ISW=1, ICP=[1, 11], RL0=-1e-3, RL1=0.8,
            PAR={2: 3.0, 11: 2.0 * math.pi / 3.0})
        b30 = res["runs"]["branch30"]["rows"]
        b35 = res["runs"]["branch35"]["rows"]
        pd30 = [r for r in b30 if ty(r) == PD]
        # 2. the period-2 branch switched at the period doubling of Omega = 3.0 (ISW = -1)
        if pd30:
            run("branch30p2", start=work / "s.branch30", IRS=pd30[0]["label"], ISW=-1, ICP=[1, 11], RL0=-1e-3,
                RL1=0.8, NTST=2 * ntst)
        starts = []
        lp30 = [r for r in b30 if ty(r) == LP]
        tr35 = [r for r in b35 if ty(r) == TR]
        if lp30:
            starts.append(("G1", "branch30", lp30[0]["label"], ntst))
        if pd30:
            starts.append(("I1", "branch30", pd30[0]["label"], ntst))
        if tr35:
            starts.append(("H1", "branch35", tr35[0]["label"], ntst))
        p2 = res["runs"].get("branch30p2", {}).get("rows", [])
        pd2 = [r for r in p2 if ty(r) == PD and abs(r["point"]) > 1]
        if pd2:
            starts.append(("I2", "branch30p2", pd2[0]["label"], 2 * ntst))
        for name, src, lab, nt in starts:
            cc = dict(curve_c, UZR={2: sorted(uzr[name])}) if uzr and uzr.get(name) else curve_c
            # the start run generates the extended system's data (AUTO stops after a few steps)
            _, rows0 = run(f"{name}_start", start=work / f"s.{src}", IRS=lab, ISW=2, ICP=[1, 2, 11], NTST=nt, **cc)
            ep = [r for r in rows0 if r["label"] > 0 and abs(ty(r)) == 9]
            if not ep:
                continue
            for sgn, d in ((1, "+"), (-1, "-")):
                run(f"{name}{d}", start=work / f"s.{name}_start", IRS=ep[-1]["label"], ISW=2, ICP=[1, 2, 11], NTST=nt,
                    **{**cc, "DS": sgn * 0.005})
    res["wall"] = time.perf_counter() - t0
    res["cpu"] = _cpu_children() - c0
    res["auto_time"] = sum(r["auto_time"] for r in res["runs"].values())
    return res


def auto_python_branch(work: Path, params: dict, *, ntst: int) -> dict | None:
    """The branch job through AUTO's own Python shell, as its manual has users run it
    (``autox ship.auto`` with ``run(e='ship', c='ship')``: AUTO's ``make`` builds the
    executable on the first run), twice: with the build and with the build done. Wall and
    CPU seconds of each process; ``None`` where ``autox`` is not installed."""
    autox = shutil.which("autox")
    if autox is None:
        return None
    work.mkdir(parents=True, exist_ok=True)
    (work / "ship.f90").write_text(am.fortran_source(params))
    c = {**auto_settings(ntst), "IRS": 0, "ISW": 1, "ICP": [1, 11], "RL0": -1e-3, "RL1": 0.8}
    (work / "c.ship").write_text(am.constants(**c))
    (work / "ship.auto").write_text("from auto import *\nr = run(e='ship', c='ship')\nsave(r, 'branch')\n")
    env = dict(os.environ, AUTO_DIR=str(am.AUTO_DIR), OMP_NUM_THREADS="1")
    env.pop("PYTHONPATH", None)
    out = []
    for _ in range(2):
        c0, t0 = _cpu_children(), time.perf_counter()
        p = subprocess.run([autox, "ship.auto"], cwd=work, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                           text=True)
        out.append(dict(wall=time.perf_counter() - t0, cpu=_cpu_children() - c0, rc=p.returncode))
    return dict(build=out[0], built=out[1])


def best_of(jobs: list) -> dict:
    """The repeat with the least AUTO time."""
    return min(jobs, key=lambda r: r["auto_time"])


def auto_codim2(res: dict) -> list[dict]:
    """The labelled points of AUTO's curve runs (codimension-two points R1–R4, LP — on a
    fold curve its cusp —, UZ, EP) with their type (:func:`ty`), A1 and Ω."""
    out = []
    for tag, r in res["runs"].items():
        if tag.endswith("_start") or tag.startswith("branch"):
            continue
        cols = r["cols"]
        # the rows' values start at the PAR(1) column
        i2 = cols.index("PAR(2)") - cols.index("PAR(1)") if "PAR(2)" in cols and "PAR(1)" in cols else None
        for row in r["rows"]:
            if row["label"] <= 0 or i2 is None:
                continue
            out.append(dict(curve=tag[:2], type=ty(row), A1=row["values"][0], Omega=row["values"][i2]))
    return out


def auto_points(res: dict, prefix: str) -> int:
    return sum(len(r["rows"]) for t, r in res["runs"].items() if t.startswith(prefix) and not t.endswith("_start"))


def auto_time(res: dict, prefix: str, key: str = "auto_time") -> float:
    """AUTO's own Total Time (a wall-clock figure; `key` "cpu": the processes' CPU time) of
    the runs whose tag starts with `prefix`, start runs included."""
    return sum(r[key] for t, r in res["runs"].items() if t.startswith(prefix))


# ----------------------------------------------------------------------------------------------------
# floodjax


def fj_process(argv, env, cwd) -> dict:
    c0, t0 = _cpu_children(), time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "floodjax", *argv], env=env, stdout=subprocess.PIPE,
                       stderr=subprocess.PIPE, text=True, cwd=cwd)
    wall, cpu = time.perf_counter() - t0, _cpu_children() - c0
    if p.returncode != 0:
        raise RuntimeError(f"floodjax {' '.join(argv)} failed (rc {p.returncode}):\n{p.stderr[-3000:]}")
    return dict(wall=wall, cpu=cpu, out=json.loads(p.stdout))


def fj_commands(work: Path, which) -> dict:
    """Each command cold (empty cache directory) and cached, as fresh processes."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.pop("FLOODJAX_NO_CACHE", None)
    env["MPLBACKEND"] = "Agg"
    out = {}
    for name, args in which.items():
        cache = work / f"cache_{name}"
        argv = [*args, "--plot", "", "--out", str(work / f"{name}.npz"), "--json", "--cache-dir", str(cache)]
        cold = fj_process(argv, env, work)
        cached = fj_process(argv, env, work)
        out[name] = dict(cold=cold, cached=cached, file=work / f"{name}.npz")
        shutil.rmtree(cache, ignore_errors=True)
    return out


def fj_warm(which, work: Path) -> dict:
    """The same commands twice in this process (``floodjax.cli.main``): the second call's
    own stats are the warm inner loop."""
    from floodjax.cli import main as fj_main

    out = {}
    for name, args in which.items():
        argv = [*args, "--plot", "", "--out", str(work / f"{name}_warm.npz"), "--json", "--no-cache"]
        res = []
        for _ in range(2):
            buf = io.StringIO()
            t0, c0 = time.perf_counter(), time.process_time()
            with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(io.StringIO()):
                rc = fj_main(argv)
            res.append(dict(wall=time.perf_counter() - t0, cpu=time.process_time() - c0, rc=rc,
                            out=json.loads(buf.getvalue())))
        out[name] = res
    return out


def fj_curve_points(path: Path, per_curve: int = 3, max_slope: float = 2.0) -> tuple[list[dict], object]:
    """A few interior points of each floodjax curve of the set in `path` (label, A1, Ω and
    the curve's slope dA1/dΩ from its own tangent), where the curve is not steep in Ω
    (|dA1/dΩ| < `max_slope`: away from the cusp, where a point at given Ω is ill-conditioned)."""
    import numpy as np

    from floodjax.continuation.results import BifurcationSet

    bset = BifurcationSet.load(path)
    pts = []
    for c in bset.curves:
        ia, io_ = c.parameters.index("A1"), c.parameters.index("Omega")
        n = c.states.shape[1]
        slope = c.tangents[:, n + ia] / np.where(c.tangents[:, n + io_] == 0.0, np.nan, c.tangents[:, n + io_])
        ok = np.flatnonzero(np.abs(slope[2:-2]) < max_slope) + 2
        if ok.size == 0:
            continue
        for k in ok[np.linspace(0, ok.size - 1, per_curve + 2)[1:-1].astype(int)]:
            pts.append(dict(curve=c.label, A1=float(c.values[k, ia]), Omega=float(c.values[k, io_]),
                            slope=float(slope[k])))
    return pts, bset


# ----------------------------------------------------------------------------------------------------
# report


def _rng(xs):
    xs = list(xs)
    return f"{min(xs):.3g}–{max(xs):.3g}" if len(xs) > 1 and min(xs) != max(xs) else f"{xs[0]:.3g}"


def _ascii(label: str) -> str:
    return label.replace("¹", "1").replace("²", "2").replace("⁴", "4")


def compare_branch(fj_specials: list, auto_rows: list, title: str) -> list:
    """Pair the special points of a floodjax branch with AUTO's (same kind, nearest A1)."""
    kinds = {"G": LP, "I": PD, "H": TR}
    lines, diffs = [], []
    for sp in fj_specials:
        code = kinds.get(sp["label"][0])
        cand = [r["values"][0] for r in auto_rows if ty(r) == code]
        a1 = sp["parameters"]["A1"]
        if not cand:
            lines.append(f"    {_ascii(sp['label']):3s} floodjax A1 = {a1:.11f}   AUTO: not found")
            continue
        a = min(cand, key=lambda v: abs(v - a1))
        diffs.append(a1 - a)
        lines.append(f"    {_ascii(sp['label']):3s} floodjax A1 = {a1:.11f}   AUTO {a:.11f}   difference {a1 - a:+.1e}")
    print(f"  {title}")
    print("\n".join(lines))
    return diffs


def compare_curves(bset, fj_pts: list, values: dict) -> tuple[list, list]:
    """Print floodjax's codimension-two points beside AUTO's nearest labelled point on its
    curves, and floodjax's curve points beside AUTO's UZ points at their Ω; return the
    differences of the curve points and of the codimension-two points (only pairs closer
    than 1e-3, i.e. the same point: AUTO-07p does not detect generalized period doublings)."""
    diffs, codim2 = [], []
    a2 = auto_codim2(values)
    print("  codimension-two points (floodjax's, paired with AUTO's nearest special point on its curves)")
    for sp in bset.special_points:
        a1, om = sp.parameters["A1"], sp.parameters["Omega"]
        cand = [a for a in a2 if abs(a["type"]) not in (UZ, 9)]
        if not cand:
            continue
        a = min(cand, key=lambda r: abs(r["A1"] - a1) + abs(r["Omega"] - om))
        d = max(abs(a["A1"] - a1), abs(a["Omega"] - om))
        if d >= 1e-3:
            print(f"    {sp.label:4s} floodjax (A1, Omega) = ({a1:.9f}, {om:.9f})   AUTO: none")
            continue
        codim2.append(d)
        print(f"    {sp.label:4s} floodjax (A1, Omega) = ({a1:.9f}, {om:.9f})   AUTO ({a['A1']:.9f}, "
              f"{a['Omega']:.9f})   max difference {d:.1e}")
    print("  curve points (floodjax's; AUTO's UZ point at that Omega on the same curve: AUTO locates it to "
          "~EPSS in arclength, so floodjax's A1 is moved to AUTO's Omega along the curve's local slope)")
    for p in fj_pts:
        key = _ascii(p["curve"])
        cand = [a for a in a2 if a["curve"] == key and abs(a["type"]) == UZ and abs(a["Omega"] - p["Omega"]) < 1e-4]
        if not cand:
            print(f"    {key:3s} Omega = {p['Omega']:.9f}: floodjax A1 = {p['A1']:.11f}   AUTO: no point")
            continue
        a = min(cand, key=lambda r: abs(r["A1"] - p["A1"]))
        a1_fj = p["A1"] + p["slope"] * (a["Omega"] - p["Omega"])
        diffs.append(a1_fj - a["A1"])
        print(f"    {key:3s} Omega = {a['Omega']:.9f}: floodjax A1 = {a1_fj:.11f}   AUTO {a['A1']:.11f}   "
              f"difference {a1_fj - a['A1']:+.1e}")
    return diffs, codim2


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", choices=["branch", "curves"], default=None)
    ap.add_argument("--ntst", type=int, default=40, help="AUTO mesh intervals (default 40; NCOL = 4)")
    ap.add_argument("--repeat", type=int, default=3, help="AUTO runs with the build done (default 3)")
    ap.add_argument("--no-floodjax", action="store_true", help="AUTO alone")
    ap.add_argument("--no-warm", action="store_true", help="skip floodjax's in-process warm repeat")
    ap.add_argument("--keep", type=Path, default=None, help="keep AUTO's files here")
    ap.add_argument("--json", type=Path, default=None, help="write the figures here")
    args = ap.parse_args(argv)
    if not am.have_auto():
        print(f"AUTO-07p (its library under {am.AUTO_DIR}) or gfortran is not installed: "
              "apt-get install auto-07p gfortran", file=sys.stderr)
        return 2
    import floodjax as fj

    params = {k: float(v) for k, v in fj.default_params(A0=1.0, Omega=3.5).to_dict().items()}
    do_curves = args.only != "branch"
    do_branch = args.only != "curves"
    work = Path(tempfile.mkdtemp(prefix="fj_auto07p_"))
    load0 = os.getloadavg()
    summary = dict(date=time.strftime("%Y-%m-%dT%H:%MZ", time.gmtime()), ncpu=os.cpu_count(), ntst=args.ntst)
    which = {}
    if do_branch:
        which["continue"] = BRANCH_ARGS
    if do_curves:
        which["curves"] = CURVES_ARGS
    fjc = fjw = None
    uzr, fj_pts, bset = {}, [], None
    if not args.no_floodjax:
        print("floodjax: the README's commands as fresh processes (cold, then cached) ...", flush=True)
        fjc = fj_commands(work, which)
        if do_curves:
            fj_pts, bset = fj_curve_points(fjc["curves"]["file"])
            for p in fj_pts:
                uzr.setdefault(_ascii(p["curve"]), []).append(round(p["Omega"], 12))
        if not args.no_warm:
            print("floodjax: the same commands twice in one process (warm) ...", flush=True)
            fjw = fj_warm(which, work)

    print("AUTO-07p: the whole job (Fortran file, build, runs) ...", flush=True)
    adir = work / "auto"
    whole = auto_job(adir, params, ntst=args.ntst, curves=do_curves, build=True)
    runs_only = [auto_job(adir, params, ntst=args.ntst, curves=do_curves, build=False)
                 for _ in range(max(1, args.repeat))]
    # the curve-point comparison asks AUTO for points at floodjax's Omega values (UZR) in an
    # untimed job: many UZR points make AUTO's fold curve turn back before its cusp
    values = (auto_job(work / "auto_values", params, ntst=args.ntst, curves=True, uzr=uzr, build=True)
              if uzr else best_of(runs_only))
    autox = auto_python_branch(work / "autox", params, ntst=args.ntst) if do_branch else None
    load1 = os.getloadavg()

    # ---- timings
    print(f"\n[whole jobs] wall / CPU seconds; machine: {os.cpu_count()} CPUs, load average {load0[0]:.1f} "
          f"before, {load1[0]:.1f} after; {summary['date']}")
    ro_wall = [r["wall"] for r in runs_only]
    ro_cpu = [r["cpu"] for r in runs_only]
    print(f"  AUTO-07p {'branch + curves' if do_curves else 'branch'}: whole job {whole['wall']:.2f} / "
          f"{whole['cpu']:.2f} s (build {whole['build']['wall']:.2f} / {whole['build']['cpu']:.2f} s); runs with "
          f"the build done {_rng(ro_wall)} / {_rng(ro_cpu)} s ({len(runs_only)} repeats); AUTO's own Total Time "
          f"{_rng(r['auto_time'] for r in runs_only)} s")
    if do_curves:
        br_only = [auto_time(r, "branch35") for r in runs_only]
        bw = [r["runs"]["branch35"]["wall"] for r in runs_only]
        bc = [r["runs"]["branch35"]["cpu"] for r in runs_only]
        print(f"  AUTO-07p branch alone: build + run {whole['build']['wall'] + whole['runs']['branch35']['wall']:.2f} / "
              f"{whole['build']['cpu'] + whole['runs']['branch35']['cpu']:.2f} s; run with the build done {_rng(bw)} / "
              f"{_rng(bc)} s; AUTO's Total Time {_rng(br_only)} s")
    if autox:
        print(f"  AUTO-07p branch through its Python shell (autox): {autox['build']['wall']:.2f} / "
              f"{autox['build']['cpu']:.2f} s with the build, {autox['built']['wall']:.2f} / {autox['built']['cpu']:.2f} s "
              "with the build done" + ("" if autox["build"]["rc"] == 0 == autox["built"]["rc"] else " [nonzero exit]"))
    ab = sorted({t for r in [whole, *runs_only] for t, x in r["runs"].items() if x["aborted_at_exit"]})
    if ab:
        print(f"  (AUTO aborted at exit, after writing its files, in run(s) {', '.join(ab)}: a known kind of "
              "AUTO-07p 0.9.2 failure; their time is the process CPU time)")
    summary["auto"] = dict(whole_wall=whole["wall"], whole_cpu=whole["cpu"], build=whole["build"],
                           runs_wall=ro_wall, runs_cpu=ro_cpu, auto_time=[r["auto_time"] for r in runs_only],
                           autox=autox)
    if fjc:
        for name, r in fjc.items():
            print(f"  floodjax {name}: cold {r['cold']['wall']:.2f} / {r['cold']['cpu']:.2f} s, cached "
                  f"{r['cached']['wall']:.2f} / {r['cached']['cpu']:.2f} s")
        summary["floodjax"] = {n: dict(cold=[r["cold"]["wall"], r["cold"]["cpu"]],
                                       cached=[r["cached"]["wall"], r["cached"]["cpu"]]) for n, r in fjc.items()}
        if fjw:
            for name, r in fjw.items():
                print(f"  floodjax {name}, in one process: first call {r[0]['wall']:.2f} / {r[0]['cpu']:.2f} s, "
                      f"second (warm) {r[1]['wall']:.2f} / {r[1]['cpu']:.2f} s")
            summary["floodjax_warm"] = {n: [[x["wall"], x["cpu"]] for x in r] for n, r in fjw.items()}

    # ---- per point
    print("\n[per point] AUTO: its Total Time (wall clock; and the processes' CPU time) over the points of its "
          "b-files, start runs included (best repeat); floodjax: the command's stats (step_time_s / n_points, wall "
          "clock) of the warm call (cached process if no warm call)")
    best = best_of(runs_only)
    a_br_n = len(best["runs"]["branch35"]["rows"])
    a_br = best["runs"]["branch35"]["auto_time"]
    a_brc = best["runs"]["branch35"]["cpu"]
    print(f"  branch Omega = 3.5: AUTO {a_br_n} points, {a_br * 1e3 / a_br_n:.2f} ms/point (CPU: "
          f"{a_brc * 1e3 / a_br_n:.2f})")
    per = dict(auto_branch=[a_br_n, a_br / a_br_n, a_brc / a_br_n])
    if fjc and do_branch:
        src = (fjw or {}).get("continue", [None, None])[1] or fjc["continue"]["cached"]
        what = "the whole warm command" if fjw else "the whole cached process, with imports and tracing"
        st = src["out"]["stats"]
        print(f"  branch Omega = 3.5: floodjax {st['n_points']} points, {st['step_time_s'] * 1e3 / st['n_points']:.2f} "
              f"ms/point (stepping, detection and location; {what} {src['wall']:.2f} s wall, "
              f"{src['cpu']:.2f} s CPU = {src['cpu'] * 1e3 / st['n_points']:.2f} ms CPU/point)")
        per["fj_branch"] = [st["n_points"], st["step_time_s"] / st["n_points"], src["cpu"] / st["n_points"]]
    if do_curves:
        for key, name in (("G1", "fold G1"), ("I1", "period doubling I1"), ("H1", "torus H1"), ("I2", "period doubling I2")):
            n = auto_points(best, key)
            t = auto_time(best, key)
            tc = auto_time(best, key, "cpu")
            line = (f"  {name:20s} curve: AUTO {n:4d} points, {t * 1e3 / max(n, 1):6.2f} ms/point "
                    f"(CPU {tc * 1e3 / max(n, 1):6.2f})")
            per[f"auto_{key}"] = [n, t / max(n, 1), tc / max(n, 1)]
            if fjc:
                src = (fjw or {}).get("curves", [None, None])[1] or fjc["curves"]["cached"]
                lab = key[0] + {"1": "¹", "2": "²"}[key[1]]
                cs = [c for c in src["out"]["curves"] if c.get("label") == lab]
                if cs:
                    st = cs[0]["stats"]
                    line += (f" | floodjax {st['n_points']:4d} points, {st['step_time_s'] * 1e3 / st['n_points']:6.2f} "
                             "ms/point")
                    per[f"fj_{key}"] = [st["n_points"], st["step_time_s"] / st["n_points"]]
            print(line)
    if do_curves:
        n_all = sum(len(r["rows"]) for t, r in best["runs"].items() if not t.endswith("_start"))
        line = (f"  whole curves job (branches, switching, curves): AUTO {n_all} points, "
                f"{best['cpu'] * 1e3 / n_all:.2f} ms CPU/point")
        per["auto_all"] = [n_all, best["cpu"] / n_all]
        if fjc:
            src = (fjw or {}).get("curves", [None, None])[1] or fjc["curves"]["cached"]
            o = src["out"]
            n_fj = sum(c["stats"]["n_points"] for c in o["curves"]) + sum(b["stats"]["n_points"] for b in o["branches"])
            line += f" | floodjax {n_fj} points, {src['cpu'] * 1e3 / n_fj:.2f} ms CPU/point (the whole warm command)"
            per["fj_all"] = [n_fj, src["cpu"] / n_fj]
        print(line)
    summary["per_point"] = per

    # ---- values
    print(f"\n[bifurcation values] AUTO NTST = {args.ntst}, NCOL = 4, EPSL = EPSU = 1e-10, EPSS = 1e-9 "
          "(analytic Jacobian); floodjax defaults")
    diffs = []
    if fjc and do_branch:
        diffs += compare_branch(fjc["continue"]["cached"]["out"]["special_points"], best["runs"]["branch35"]["rows"],
                                "period-1 branch at Omega = 3.5, A0 = 1 (Fig. 12c)")
    if fjc and do_curves and bset is not None:
        for br, tag in zip(bset.branches, ("branch30", "branch35", "branch30p2")):
            sps = [dict(label=s.label, parameters=s.parameters) for s in br.special_points]
            diffs += compare_branch(sps, best["runs"][tag]["rows"], f"curves' seed branch {tag}")
        dc, codim2 = compare_curves(bset, fj_pts, values)
        diffs += dc
        if codim2:
            print(f"  codimension-two points: largest difference {max(codim2):.1e} ({len(codim2)} points; AUTO locates "
                  "them to EPSS = 1e-7 in arclength on its curves)")
            summary["max_difference_codim2"] = max(codim2)
    if diffs:
        print(f"  largest difference of the codimension-one values: {max(abs(d) for d in diffs):.1e} "
              f"({len(diffs)} values)")
        summary["max_difference"] = max(abs(d) for d in diffs)
    if args.keep:
        shutil.copytree(adir, args.keep, dirs_exist_ok=True)
        print(f"AUTO's files kept in {args.keep}")
    if args.json:
        args.json.write_text(json.dumps(summary, indent=2, default=float))
    shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
