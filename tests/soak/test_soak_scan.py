"""Soak test: a long scan killed with SIGKILL at random times and restarted until done
equals an uninterrupted run bit for bit.

Run with ``PYTHONPATH=$PWD python -m pytest -m soak tests/soak -s`` (minutes; skipped
otherwise). ``FLOODJAX_SOAK_KILLS`` sets the number of kills (default 12),
``FLOODJAX_SOAK_SEED`` the seed of the kill times and ``FLOODJAX_SOAK_AVERAGE`` the work
per point (default 10⁶ iterations).

What it exercises, as a user would: ``python -m floodjax scan`` in a subprocess (the
Hénon λ1 over a 40 × 10 grid in 100 chunks of 4 points, one JAX device so both runs use
the same lanes), ``kill -9`` at a random moment (while compiling, computing, or writing
a chunk), the same command again: it must take over the dead process's lock, trust no
partial file, and compute only what is missing. At the end the assembled result equals
an uninterrupted run's bit for bit (``numpy.array_equal`` of every output and of the
statuses: the same compiled kernel on the same lanes is deterministic on a CPU).
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from floodjax.scan import load_scan

ROOT = Path(__file__).resolve().parents[2]
#: iterations averaged per point: sets the length of the run (FLOODJAX_SOAK_AVERAGE; the default makes the
#: uninterrupted run take roughly 10-30 s on one CPU core)
AVERAGE = os.environ.get("FLOODJAX_SOAK_AVERAGE", "1000000")
ARGS = ["--model", "henon", "--x", "a:1.0:1.4:40", "--y", "b:0.2:0.3:10", "--quantity", "lambda1",
        "--transient", "1000", "--average", AVERAGE, "--chunk-size", "4", "--plot", "", "--quiet"]


def _cmd(out: Path):
    return [sys.executable, "-m", "floodjax", "scan", *ARGS, "--out", str(out)]


def _env():
    return dict(os.environ, FLOODJAX_HOST_DEVICES="1",
                PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))


def _n_chunks(d: Path) -> int:
    return len(list((d / "chunks").glob("chunk_*.npz"))) if (d / "chunks").exists() else 0


@pytest.mark.soak
def test_scan_killed_at_random_times_resumes_to_the_uninterrupted_result(tmp_path):
    """Kill -9 the scan FLOODJAX_SOAK_KILLS times at random moments, rerun until it
    exits 0; then: at least one stale lock was taken over, no temporary file is left, and
    every output and status equals the uninterrupted run's exactly."""
    rng = np.random.default_rng(int(os.environ.get("FLOODJAX_SOAK_SEED", "16")))
    n_kills = int(os.environ.get("FLOODJAX_SOAK_KILLS", "12"))
    env = _env()
    t = time.perf_counter()
    ref = subprocess.run(_cmd(tmp_path / "ref"), env=env, capture_output=True, text=True, timeout=1800)
    assert ref.returncode == 0, ref.stderr
    t_ref = time.perf_counter() - t
    d = tmp_path / "killed"
    log, takeovers, kills = [], 0, 0
    for attempt in range(n_kills + 40):
        proc = subprocess.Popen(_cmd(d), env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        before = _n_chunks(d)
        if kills < n_kills:
            if rng.uniform() < 0.25:  # while starting up / compiling
                time.sleep(float(rng.uniform(0.2, 4.0)))
            else:  # after 1-6 more chunks, at a random moment of the next one (maybe while writing it)
                target = before + int(rng.integers(1, 7))
                while proc.poll() is None and _n_chunks(d) < target:
                    time.sleep(0.01)
                time.sleep(float(rng.uniform(0.0, 0.4)))
            if proc.poll() is None:
                proc.send_signal(signal.SIGKILL)
                kills += 1
        _, err = proc.communicate(timeout=1800)
        takeovers += err.count("taking over the stale lock")
        log.append((attempt, proc.returncode, before, _n_chunks(d)))
        if proc.returncode == 0:
            break
        assert proc.returncode == -signal.SIGKILL, err
    print(f"\nsoak: uninterrupted run {t_ref:.1f} s; {kills} kills; runs (attempt, rc, chunks before, after): {log}")
    assert log[-1][1] == 0 and kills == n_kills
    assert sum(after > before for _, rc, before, after in log if rc != 0) >= n_kills // 2  # killed mid-scan
    assert takeovers >= 1
    assert not list(d.rglob("*.tmp")) and not (d / "floodjax.lock").exists()
    a, b = load_scan(tmp_path / "ref"), load_scan(d)
    assert a.complete and b.complete
    np.testing.assert_array_equal(a.status, b.status)
    for k in a.values:
        assert np.array_equal(a[k], b[k], equal_nan=True), k
