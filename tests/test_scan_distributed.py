"""A parameter scan across two processes (jax.distributed on localhost): the multi-host
recipe of docs/lyapunov.md, run, interrupted and resumed."""

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import diffrax
import numpy as np
import pytest

import floodjax as fj
from floodjax.lyapunov import LyapunovOptions
from floodjax.scan import Spectrum, parameter_scan

ROOT = Path(__file__).resolve().parents[1]
# cheap settings: the distribution, not the accuracy, is under test here
OPTS = LyapunovOptions(n_transient=20, n_align=2, n_average=20, steps_per_period=12, solver=diffrax.Tsit5())
X = ("Omega", [3.0, 3.5, 4.0])
Y = ("A1", [0.05, 0.2, 0.35])  # periodic responses: round-off is not amplified
CHUNK = 2  # two lanes per chunk, one on each process's device: 5 chunks for 9 points

# One process of the distributed scan: argv = port, process id, scan directory. The
# recipe of docs/lyapunov.md: initialise jax.distributed before anything else touches
# JAX, then scan over the global device list. The callback raises on process 1 only
# after the second chunk (a stand-in for a per-host time limit); every process must stop
# there, then the same call resumes from process 0's files.
_WORKER = r"""
import json, sys
import jax
port, pid, path = sys.argv[1], int(sys.argv[2]), sys.argv[3]
jax.distributed.initialize(coordinator_address=f"127.0.0.1:{port}", num_processes=2, process_id=pid,
                           initialization_timeout=60)
import diffrax
import floodjax as fj
from floodjax.lyapunov import LyapunovOptions
from floodjax.scan import Spectrum, load_scan

class Stop(Exception):
    pass

def stop_on_process_1(info):
    if pid == 1 and info["chunk"] == 1:
        raise Stop

opts = LyapunovOptions(n_transient=20, n_align=2, n_average=20, steps_per_period=12, solver=diffrax.Tsit5())
kw = dict(x=("Omega", [3.0, 3.5, 4.0]), y=("A1", [0.05, 0.2, 0.35]), quantity=Spectrum(opts), chunk_size=2,
          progress=False, devices=jax.devices(), path=path)
out = {"pid": pid, "n_devices": len(jax.devices()), "n_local": len(jax.local_devices())}
try:
    fj.parameter_scan(fj.FloodedShip(), callback=stop_on_process_1, **kw)
    out["first"] = "finished"
except Stop:
    out["first"] = "Stop"
except RuntimeError as e:
    out["first"] = "RuntimeError: " + str(e)
if pid == 0:
    part = load_scan(path)
    out["saved_after_stop"] = int(part.complete), int((part.status == 0).sum())
res = fj.parameter_scan(fj.FloodedShip(), **kw)
out["computed_on_resume"] = res.manifest["timing"]["computed_points"]
out["exponents"] = res["exponents"].tolist()
out["complete"] = bool(res.complete)
print("RESULT " + json.dumps(out), flush=True)
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_two_process_scan_interrupted_and_resumed_equals_single_process(tmp_path):
    """Two processes (jax.distributed.initialize on 127.0.0.1, one CPU device each) scan a
    3 × 3 (Ω, A1) grid of Lyapunov spectra in chunks of 2 lanes sharded over both. The
    callback raises on process 1 alone after the second chunk: both processes stop
    there (process 1 with its exception, process 0 with a RuntimeError naming process
    1), process 0 has saved exactly the two finished chunks (4 points). The same call
    again computes only the 5 missing points (process 0's files, broadcast) and on BOTH
    processes the result equals the single-process scan to 1e-12 (each lane's
    arithmetic is the same up to round-off whatever device or process runs it, and at
    these periodic responses round-off is not amplified; chaotic points, where it is,
    are left out on purpose)."""
    port = _free_port()
    env = dict(os.environ, PYTHONPATH=str(ROOT), JAX_PLATFORMS="cpu", JAX_ENABLE_X64="1",
               XLA_FLAGS="--xla_force_host_platform_device_count=1", OPENBLAS_NUM_THREADS="1")
    path = str(tmp_path / "dist")
    procs = [subprocess.Popen([sys.executable, "-c", _WORKER, str(port), str(i), path], env=env, cwd=ROOT,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for i in (0, 1)]
    outs = []
    try:
        for p in procs:
            so, se = p.communicate(timeout=240)
            assert p.returncode == 0, se[-3000:]
            line = [ln for ln in so.splitlines() if ln.startswith("RESULT ")][-1]
            outs.append(json.loads(line[len("RESULT "):]))
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    o0, o1 = outs
    assert o0["n_devices"] == 2 and o0["n_local"] == 1
    assert o1["first"] == "Stop"
    assert o0["first"].startswith("RuntimeError") and "process(es) [1]" in o0["first"]
    assert o0["saved_after_stop"] == [0, 4]
    assert o0["computed_on_resume"] == o1["computed_on_resume"] == 5
    assert o0["complete"] and o1["complete"]
    single = parameter_scan(fj.FloodedShip(), x=X, y=Y, quantity=Spectrum(OPTS), chunk_size=CHUNK, progress=False)
    for o in outs:
        np.testing.assert_allclose(np.asarray(o["exponents"]), single["exponents"], rtol=0, atol=1e-12)


def test_devices_without_this_process_are_refused():
    """An empty device list (no device of this process) is refused with a ValueError
    naming `devices`, before anything compiles (it used to fail deep in the chunk
    layout with an IndexError)."""
    with pytest.raises(ValueError, match="devices must include a device of this process"):
        parameter_scan(fj.FloodedShip(), x=X, y=Y, quantity=Spectrum(OPTS), devices=[], progress=False)
