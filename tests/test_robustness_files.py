"""Files that floodjax reads back, damaged the ways real machines damage them; the lock
on an output directory (with real second processes); a full disk during a chunk write.

Damage modes (applied to every kind of file): truncated to half its length, overwritten
with zeros (same length, as after a power loss on some file systems), overwritten with
random bytes, emptied, and replaced by a valid floodjax file of another kind (a foreign
file). Every read must raise floodjax.io.FileFormatError naming the file (or, for a
resumable scan, warn naming the chunk and compute it again), never a zipfile/json
traceback.
"""

import errno
import json
import os
import signal
import stat
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import floodjax as fj
import floodjax.io as fio
from floodjax.cli import main
from floodjax.io import FileFormatError, LockError, WriteError, lock_directory
from floodjax.lyapunov import LyapunovOptions
from floodjax.scan import Spectrum, load_scan, parameter_scan
from floodjax.status import Status

ROOT = Path(__file__).resolve().parents[1]
DAMAGES = ("truncated", "zeros", "garbage", "empty", "foreign")

# a cheap scan: the Hénon spectrum over 6 parameter sets, 3 chunks of 2
HENON_SCAN = dict(points={"a": np.linspace(1.0, 1.4, 6), "b": np.full(6, 0.3)}, u0=[0.1, 0.1],
                  quantity=Spectrum(LyapunovOptions(n_transient=50, n_average=200)), chunk_size=2, progress=False)


def damage(path: Path, how: str, foreign: Path) -> None:
    """Damage `path` in place (see the module docstring)."""
    data = path.read_bytes()
    if how == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif how == "zeros":
        path.write_bytes(b"\0" * len(data))
    elif how == "garbage":
        path.write_bytes(np.random.default_rng(0).integers(0, 256, len(data), dtype=np.uint8).tobytes())
    elif how == "empty":
        path.write_bytes(b"")
    elif how == "foreign":
        path.write_bytes(foreign.read_bytes())
    else:  # pragma: no cover
        raise AssertionError(how)


@pytest.fixture(scope="module")
def foreign_files(tmp_path_factory):
    """A valid floodjax .npz and .json of a format nothing else uses."""
    d = tmp_path_factory.mktemp("foreign")
    npz = fio.save_npz(d / "f.npz", {"values": np.arange(3.0), "states": np.zeros((3, 2))}, {}, format="floodjax.other",
                       version=1)
    js = fio.write_json(d / "f.json", {"format": "floodjax.other", "version": 1})
    return {"npz": npz, "json": js}


@pytest.fixture(scope="module")
def henon_reference():
    return parameter_scan(fj.Henon(), **HENON_SCAN)


# ============================================================================ scan files
@pytest.mark.parametrize("how", DAMAGES)
def test_damaged_scan_chunk_is_named_and_recomputed(tmp_path, how, foreign_files, henon_reference):
    """A damaged chunk: load_scan warns naming chunk 1 and its file and leaves its points
    NOT_COMPUTED; rerunning the scan warns 'computing it again', recomputes exactly that
    chunk (2 points) and gives the undamaged result bit for bit (same compiled kernel)."""
    d = tmp_path / "s"
    parameter_scan(fj.Henon(), path=d, **HENON_SCAN)
    (d / "result.npz").unlink()
    damage(d / "chunks" / "chunk_00001.npz", how, foreign_files["npz"])
    with pytest.warns(RuntimeWarning, match=r"scan chunk 1 is damaged .*chunk_00001\.npz"):
        part = load_scan(d)
    assert part.stats["damaged_chunks"] == [1]
    assert np.array_equal(part.status == Status.NOT_COMPUTED, np.isin(np.arange(6), [2, 3]))
    with pytest.warns(RuntimeWarning, match="computing it again"):
        res = parameter_scan(fj.Henon(), path=d, **HENON_SCAN)
    assert res.complete and res.stats["computed_points"] == 2
    np.testing.assert_array_equal(res["exponents"], henon_reference["exponents"])


@pytest.mark.parametrize("how", DAMAGES)
def test_damaged_scan_manifest_is_named(tmp_path, capsys, how, foreign_files):
    """A damaged manifest.json: parameter_scan and load_scan raise FileFormatError naming
    the manifest (before any compilation); overwrite=True starts the scan afresh."""
    d = tmp_path / "s"
    parameter_scan(fj.Henon(), path=d, **HENON_SCAN)
    damage(d / "manifest.json", how, foreign_files["json"])
    with pytest.raises(FileFormatError, match="manifest.json"):
        load_scan(d)
    with pytest.raises(FileFormatError, match="manifest.json"):
        parameter_scan(fj.Henon(), path=d, **HENON_SCAN)
    assert not (d / fio.lock.LOCK_NAME).exists()  # the refused run released its lock
    assert parameter_scan(fj.Henon(), path=d, overwrite=True, **HENON_SCAN).complete


def test_manifest_with_the_right_format_but_inconsistent_layout(tmp_path):
    """A manifest that parses and has the scan format but whose layout entries were
    altered (n_chunks, a missing fingerprint) is refused naming the entry, not a KeyError."""
    d = tmp_path / "s"
    parameter_scan(fj.Henon(), path=d, **HENON_SCAN)
    m = json.loads((d / "manifest.json").read_text())
    for change, word in (({"n_chunks": 7}, "n_chunks"), ({"fingerprint": None}, "fingerprint"),
                         ({"shape": [5]}, "shape"), ({"outputs": []}, "outputs")):
        (d / "manifest.json").write_text(json.dumps(dict(m, **change)))
        with pytest.raises(FileFormatError, match=word):
            load_scan(d)


@pytest.mark.parametrize("how", DAMAGES)
def test_damaged_result_file_falls_back_to_the_chunks(tmp_path, how, foreign_files, henon_reference):
    """A damaged result.npz: load_scan(dir) warns naming it and assembles the same result
    from the chunks; load_scan(result.npz) raises FileFormatError naming it."""
    d = tmp_path / "s"
    parameter_scan(fj.Henon(), path=d, **HENON_SCAN)
    damage(d / "result.npz", how, foreign_files["npz"])
    with pytest.raises(FileFormatError, match="result.npz"):
        load_scan(d / "result.npz")
    with pytest.warns(RuntimeWarning, match="result.npz.*assembling the scan from its chunks"):
        res = load_scan(d)
    np.testing.assert_array_equal(res["exponents"], henon_reference["exponents"])


# ============================================================================ branches, curves
@pytest.fixture(scope="module")
def logistic_branch():
    from floodjax.continuation import ContinuationOptions, continue_branch, map_system

    p = fj.Logistic().default_params().replace(r=2.0)
    return continue_branch(map_system(fj.Logistic()), p, np.array([0.5]), "r", bounds={"r": (1.5, 3.2)},
                           options=ContinuationOptions(max_points=60))


@pytest.mark.parametrize("how", DAMAGES)
def test_damaged_branch_file_is_named(tmp_path, how, foreign_files, logistic_branch):
    """A damaged or foreign branch file: Branch.load and load_result raise
    FileFormatError naming the file; the undamaged file reads back equal."""
    from floodjax.continuation import Branch, load_result

    path = logistic_branch.save(tmp_path / "b.npz")
    np.testing.assert_array_equal(Branch.load(path).values, logistic_branch.values)
    damage(path, how, foreign_files["npz"])
    for load in (Branch.load, load_result):
        with pytest.raises(FileFormatError, match="b.npz"):
            load(path)


def test_branch_file_with_inconsistent_content_is_named(tmp_path, logistic_branch):
    """A branch file whose metadata lacks a key, or whose arrays disagree in length (one
    array rewritten shorter), raises FileFormatError naming the file, not a KeyError."""
    from floodjax.continuation import load_result

    path = logistic_branch.save(tmp_path / "b.npz")
    meta, arrays = fio.load_npz(path)
    fmt, ver = meta.pop("format"), meta.pop("version")
    short = dict(arrays, residuals=arrays["residuals"][:-1])
    fio.save_npz(path, short, meta, format=fmt, version=ver)
    with pytest.raises(FileFormatError, match="'residuals' has"):
        load_result(path)
    fio.save_npz(path, arrays, {k: v for k, v in meta.items() if k != "period"}, format=fmt, version=ver)
    with pytest.raises(FileFormatError, match="incomplete or inconsistent Branch"):
        load_result(path)


# ============================================================================ RBF networks
@pytest.fixture(scope="module")
def small_network():
    from floodjax.rbf import FitOptions, fit_rbf

    u, x = np.array([0.1, 0.1]), []
    for _ in range(700):
        u = np.array([1.0 - 1.4 * u[0] ** 2 + u[1], 0.3 * u[0]])
        x.append(u[0])
    return fit_rbf(np.array(x[100:]), 2, 1, options=FitOptions(n_centres=10, n_train=300, refine=None)).network


@pytest.mark.parametrize("how", DAMAGES)
@pytest.mark.parametrize("which", ["leaves", "settings"])
def test_damaged_network_files_are_named(tmp_path, how, which, foreign_files, small_network):
    """Either file of a saved RBF network damaged: load_network raises FileFormatError
    naming the damaged file."""
    from floodjax.rbf import load_network, save_network, settings_path

    p = save_network(tmp_path / "net.eqx", small_network)
    target = p if which == "leaves" else settings_path(p)
    damage(target, how, foreign_files["npz" if which == "leaves" else "json"])
    with pytest.raises(FileFormatError, match=target.name.replace(".", r"\.")):
        load_network(p)


# ============================================================================ generic io
@pytest.mark.parametrize("how", DAMAGES)
def test_io_readers_name_damaged_files(tmp_path, how, foreign_files):
    """floodjax.io.load_npz / read_json with an expected format: every damage raises
    FileFormatError whose message starts with the file's path."""
    npz = fio.save_npz(tmp_path / "a.npz", {"v": np.arange(100.0)}, {}, format="floodjax.test", version=1)
    js = fio.write_json(tmp_path / "a.json", {"format": "floodjax.test", "v": list(range(100))})
    damage(npz, how, foreign_files["npz"])
    damage(js, how, foreign_files["json"])
    with pytest.raises(FileFormatError) as e1:
        fio.load_npz(npz, format="floodjax.test", required=("v",))
    with pytest.raises(FileFormatError) as e2:
        fio.read_json(js, format="floodjax.test")
    assert str(e1.value).startswith(str(npz)) and str(e2.value).startswith(str(js))


# ============================================================================ full disk
def _failing_fsync(monkeypatch, name: str):
    """Make os.fsync of a file whose (temporary) name contains `name` raise ENOSPC (the
    file's name is read from /proc/self/fd: Linux)."""
    real = os.fsync

    def fsync(fd):
        if stat.S_ISREG(os.fstat(fd).st_mode) and name in os.readlink(f"/proc/self/fd/{fd}"):
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(fd)

    monkeypatch.setattr(os, "fsync", fsync)


needs_proc = pytest.mark.skipif(not os.path.isdir("/proc/self/fd"), reason="needs /proc/self/fd (Linux)")


@needs_proc
def test_full_disk_keeps_the_previous_file(tmp_path, monkeypatch):
    """atomic_write_bytes with the disk full (ENOSPC while syncing the new data): the old
    content is intact, no temporary file is left, WriteError says so."""
    p = fio.write_json(tmp_path / "a.json", {"old": 1})
    _failing_fsync(monkeypatch, "a.json")
    with pytest.raises(WriteError, match="previous content is intact") as e:
        fio.write_json(p, {"new": 2})
    assert e.value.errno == errno.ENOSPC
    assert json.loads(p.read_text()) == {"old": 1}
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a.json"]


@needs_proc
def test_full_disk_during_a_chunk_write_stops_cleanly_and_resumes(tmp_path, monkeypatch, henon_reference):
    """ENOSPC while chunk 1 is written: parameter_scan raises WriteError saying chunk 1 was
    not saved and the chunks before are intact; chunk 0 is on disk and valid, no chunk 1
    or temporary file, the lock is released; the same call after the disk is freed
    computes only chunks 1-2 and equals the uninterrupted scan bit for bit."""
    d = tmp_path / "s"
    _failing_fsync(monkeypatch, "chunk_00001.npz")
    with pytest.raises(WriteError, match="scan chunk 1 was not saved.*chunks saved before are intact"):
        parameter_scan(fj.Henon(), path=d, **HENON_SCAN)
    monkeypatch.undo()
    assert sorted(x.name for x in (d / "chunks").iterdir()) == ["chunk_00000.npz"]
    assert not (d / fio.lock.LOCK_NAME).exists()
    assert int(np.sum(load_scan(d).status == Status.NOT_COMPUTED)) == 4
    res = parameter_scan(fj.Henon(), path=d, **HENON_SCAN)
    assert res.stats["computed_points"] == 4
    np.testing.assert_array_equal(res["exponents"], henon_reference["exponents"])


# ============================================================================ directory lock
_HOLDER = """
import sys, time
from floodjax.io import lock_directory
lock = lock_directory(sys.argv[1])
print("locked", flush=True)
time.sleep(float(sys.argv[2]))
lock.release()
print("released", flush=True)
"""


def _holder(directory, seconds):
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, "-c", _HOLDER, str(directory), str(seconds)], stdout=subprocess.PIPE,
                            text=True, env=env)
    assert proc.stdout.readline().strip() == "locked"
    return proc


def test_lock_refuses_waits_and_takes_over_a_killed_owner(tmp_path):
    """A second process (this one) on a directory locked by a live process: refused at
    once naming the owner's pid and host; refused after waiting 0.3 s; after the owner is
    killed with SIGKILL, the stale lock is taken over with a RuntimeWarning naming it."""
    d = tmp_path / "out"
    proc = _holder(d, 60)
    try:
        with pytest.raises(LockError, match=rf"process {proc.pid} on host '{socket.gethostname()}'"):
            lock_directory(d)
        t = time.monotonic()
        with pytest.raises(LockError, match="after waiting 0.3 s"):
            lock_directory(d, wait=0.3)
        assert time.monotonic() - t >= 0.3
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    with pytest.warns(RuntimeWarning, match=rf"stale lock of process {proc.pid}.*no longer exists"):
        lock = lock_directory(d)
    assert json.loads((d / "floodjax.lock").read_text())["pid"] == os.getpid()
    lock.release()
    assert not (d / "floodjax.lock").exists()


def test_lock_wait_gets_the_directory_when_the_owner_finishes(tmp_path):
    """With wait, the second process gets the lock once the first releases it (about
    1 s later) and does not time out."""
    d = tmp_path / "out"
    proc = _holder(d, 1.0)
    try:
        with lock_directory(d, wait=30) as lock:
            assert lock.held()
        assert proc.stdout.readline().strip() == "released"
    finally:
        proc.kill()
        proc.wait()


def test_stale_locks_of_other_hosts_reused_pids_and_damaged_lock_files(tmp_path):
    """Stale-lock rules: another host's lock older than stale_after is taken over, a
    fresh one is refused; a lock naming this host and a live pid whose process start time
    differs (a reused pid) is taken over; a damaged lock file is taken over."""
    d = tmp_path / "out"
    d.mkdir()
    f = d / "floodjax.lock"
    other = {"format": "floodjax.lock", "pid": 1, "host": "elsewhere.example", "started": "then", "token": "x"}
    f.write_text(json.dumps(other))
    with pytest.raises(LockError, match="elsewhere.example"):
        lock_directory(d, stale_after=3600)
    old = time.time() - 7200
    os.utime(f, (old, old))
    with pytest.warns(RuntimeWarning, match="last refreshed 2.0 h ago"):
        lock_directory(d, stale_after=3600).release()
    f.write_text(json.dumps(dict(other, host=socket.gethostname(), pid=os.getpid(), pid_start="0")))
    with pytest.warns(RuntimeWarning, match="now belongs to another process"):
        lock_directory(d).release()
    f.write_bytes(b"\0" * 40)
    with pytest.warns(RuntimeWarning, match="damaged or foreign"):
        lock_directory(d).release()
    for bad in (-1.0, float("nan"), "1"):
        with pytest.raises(ValueError, match="wait"):
            lock_directory(d, wait=bad)


def test_scan_and_cli_refuse_a_directory_locked_by_another_process(tmp_path, capsys):
    """parameter_scan on a directory locked by a live process raises LockError before
    computing anything (no chunk written); the scan command exits with code 1 and a
    one-line message naming the owner (no traceback); after the owner releases, the
    scan runs."""
    d = tmp_path / "s"
    proc = _holder(d, 60)
    try:
        with pytest.raises(LockError, match=f"process {proc.pid}"):
            parameter_scan(fj.Henon(), path=d, **HENON_SCAN)
        assert not (d / "chunks").exists()
        rc = main(["scan", "--model", "henon", "--x", "a:1:1.4:2", "--y", "b:0.3:0.3:1", "--out", str(d), "--quiet",
                   "--plot", ""])
        err = capsys.readouterr().err
        assert rc == 1 and f"process {proc.pid}" in err and "Traceback" not in err
    finally:
        proc.kill()
        proc.wait()
