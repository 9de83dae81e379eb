"""Whole-command latency of the ``floodjax`` command line, as a user sees it.

Each command runs as a fresh process (``python -m floodjax ...``), first *cold* (an empty
persistent-compilation-cache directory: every program compiles) and then *cached* (the
same directory again: the programs load from disk; tracing, lowering, imports and the
work itself still run). Wall time and the child's CPU time (user + system, from
``resource.getrusage(RUSAGE_CHILDREN)``) are reported: on a shared machine the CPU time is
the steadier figure. The load average is printed with the results.

The commands are those of the README:

- ``--help`` and ``--version`` (must not import JAX);
- ``orbit`` (the README's first command, with its roll-response figure);
- ``continue``: the period-1 branch in A1 ∈ [0, 0.8] at Ω = 3.5, A0 = 1 (Fig. 12c);
- ``curves``: the fold and torus curves in (Ω, A1) of Fig. 11b;
- ``fit-decay`` on the KVLCC2 roll-decay record of the test data.

``--imports`` runs each command once more, cached, under ``python -X importtime`` and prints
what its imports cost (cumulative microseconds of the libraries a command can pay for:
JAX and ml_dtypes, equinox, diffrax, optimistix, lineax, scipy.linalg, matplotlib, and
floodjax's own packages): the split of a cached run between imports and work.

``--src DIR`` runs the floodjax of another checkout (e.g. ``--src /work/main`` for the
"before" figures of a change) with the same interpreter. The cache directory is passed as
``FLOODJAX_CACHE_DIR`` (honoured by every floodjax version with a cache).

Usage::

    python benchmarks/bench_commands.py                     # all commands, 1 cached repeat
    python benchmarks/bench_commands.py --only orbit continue --repeat 3
    python benchmarks/bench_commands.py --src /work/main --json before.json
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def commands(out: Path, src: Path) -> dict:
    decay = src / "tests" / "data" / "roll_decay_kvlcc2" / "model_test_21337.csv"
    if not decay.exists():
        decay = ROOT / "tests" / "data" / "roll_decay_kvlcc2" / "model_test_21337.csv"
    return {
        "help": ["--help"],
        "version": ["--version"],
        "orbit": ["orbit", "--plot", str(out / "roll_response.png")],
        "continue": [
            "continue", "--param", "A1", "--range", "0,0.8", "--set", "Omega=3.5", "--set", "A0=1.0",
            "--plot", str(out / "fig12c.png"), "--out", str(out / "branch.npz"), "--json",
        ],
        "curves": [
            "curves", "--x", "Omega", "--x-range", "2,5", "--y", "A1", "--y-range", "0,0.8", "--seed", "3.0",
            "--seed", "3.5", "--set", "A0=1.0", "--plot", str(out / "fig11b.png"), "--out", str(out / "curves.npz"),
        ],
        "fit-decay": ["fit-decay", str(decay), "--units", "rad", "--plot-dir", "", "--json"],
    }


def run_once(argv, env, log, cwd):
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "floodjax", *argv], env=env, stdout=subprocess.PIPE,
                       stderr=subprocess.STDOUT, text=True, cwd=cwd)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    log.write(f"$ floodjax {' '.join(argv)}\n{p.stdout}\n[rc={p.returncode} wall={wall:.2f} cpu={cpu:.2f}]\n\n")
    return dict(rc=p.returncode, wall=wall, cpu=cpu)


#: libraries whose import a command may pay for (``--imports``)
HEAVY = ("jax", "ml_dtypes", "equinox", "diffrax", "optimistix", "lineax", "scipy.linalg", "matplotlib.pyplot",
         "matplotlib.figure", "floodjax.cli", "floodjax.periodic", "floodjax.continuation", "floodjax.fitting")


def import_costs(argv, env, cwd) -> dict:
    """Cumulative import time [s] of each library of :data:`HEAVY` in one run of the
    command (``-X importtime``; 0 when not imported). The figures nest (ml_dtypes is part
    of jax's, diffrax's includes equinox's when diffrax comes first)."""
    p = subprocess.run([sys.executable, "-X", "importtime", "-m", "floodjax", *argv], env=env,
                       stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=cwd)
    out = dict.fromkeys(HEAVY, 0.0)
    for line in p.stderr.splitlines():
        if not line.startswith("import time:") or "|" not in line:
            continue
        _, cum, name = line.split("|")
        mod = name.strip()
        if mod in out and out[mod] == 0.0:
            try:
                out[mod] = int(cum) * 1e-6
            except ValueError:
                pass
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", nargs="*", default=None, help="command names (default: all)")
    ap.add_argument("--repeat", type=int, default=1, help="cached runs per command (default 1)")
    ap.add_argument("--imports", action="store_true", help="also print each command's import costs (cached run)")
    ap.add_argument("--src", type=Path, default=ROOT, help="floodjax checkout to run (default: this one)")
    ap.add_argument("--json", type=Path, default=None, help="write the results here")
    ap.add_argument("--log", type=Path, default=None, help="the commands' output (default: a temporary file)")
    args = ap.parse_args(argv)
    src = args.src.resolve()
    work = Path(tempfile.mkdtemp(prefix="fj_bench_cmd_"))
    out = work / "out"
    out.mkdir()
    cmds = commands(out, src)
    names = args.only or list(cmds)
    for n in names:
        if n not in cmds:
            ap.error(f"unknown command {n!r}; known: {', '.join(cmds)}")
    env = dict(os.environ)
    env["PYTHONPATH"] = str(src) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.pop("FLOODJAX_NO_CACHE", None)
    env["MPLBACKEND"] = "Agg"
    log_path = args.log or (work / "commands.log")
    results = {}
    load0 = os.getloadavg()
    with open(log_path, "w") as log:
        for n in names:
            cache = work / f"cache_{n}"
            env["FLOODJAX_CACHE_DIR"] = str(cache)
            cold = run_once(cmds[n], env, log, out)
            cached = [run_once(cmds[n], env, log, out) for _ in range(max(1, args.repeat))]
            results[n] = dict(cold=cold, cached=cached)
            c = min(cached, key=lambda r: r["cpu"])
            print(f"{n:>10s}: cold {cold['wall']:6.2f} s wall {cold['cpu']:6.2f} s cpu | cached "
                  f"{c['wall']:6.2f} s wall {c['cpu']:6.2f} s cpu (best of {len(cached)})"
                  + ("" if cold["rc"] == 0 and all(r["rc"] == 0 for r in cached) else "  [nonzero exit: see log]"),
                  flush=True)
            if args.imports and n not in ("help", "version"):
                costs = import_costs(cmds[n], env, out)
                results[n]["imports"] = costs
                print(" " * 12 + "imports (cached run, cumulative s): "
                      + ", ".join(f"{k} {v:.2f}" for k, v in costs.items() if v > 0), flush=True)
    load1 = os.getloadavg()
    print(f"load average before {load0[0]:.2f}, after {load1[0]:.2f} (1 min); {os.cpu_count()} CPUs; "
          f"src {src}; {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; log {log_path}")
    if args.json:
        args.json.write_text(json.dumps(dict(results=results, load=[load0, load1], src=str(src),
                                             date=time.strftime("%Y-%m-%dT%H:%MZ", time.gmtime())), indent=2))
    shutil.rmtree(work / "out", ignore_errors=True)
    for n in names:
        shutil.rmtree(work / f"cache_{n}", ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
