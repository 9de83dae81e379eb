"""Parameter scans (floodjax.scan): layout, resume after interruption, files, failures, sharding."""

import json
import os
import subprocess
import sys
from pathlib import Path

import diffrax
import jax.numpy as jnp
import numpy as np
import pytest

import floodjax as fj
from floodjax.io import FileFormatError
from floodjax.lyapunov import LyapunovOptions, lyapunov_spectrum
from floodjax.scan import LargestExponent, Period, Spectrum, StroboscopicSpread, load_scan, parameter_scan
from floodjax.status import Status

ROOT = Path(__file__).resolve().parents[1]
# cheap settings: the scan machinery, not the accuracy, is under test here
LAM_OPTS = LyapunovOptions(n_transient=20, n_align=2, n_average=20, steps_per_period=12, solver=diffrax.Tsit5())
SPREAD = StroboscopicSpread(n_transient=10, n_samples=6, steps_per_period=12, solver=diffrax.Tsit5())
X = ("Omega", np.array([3.0, 3.5, 4.0]))
Y = ("A1", np.array([0.05, 0.1]))


class _Stop(Exception):
    pass


def test_grid_layout_matches_direct_computation():
    """A (2 × 3) grid in (Ω, A1) comes out with rows = A1 and columns = Ω, and every
    point equals lyapunov_spectrum on the same parameters (1e-9: same kernel, same
    arithmetic, periodic responses at small A1 so round-off is not amplified), across
    chunks of 4 lanes (the last one padded)."""
    m = fj.FloodedShip()
    res = parameter_scan(m, x=X, y=Y, quantity=LargestExponent(LAM_OPTS), chunk_size=4, progress=False)
    assert res.shape == (2, 3) and res.complete and res.n_failed == 0
    assert res.axes[0][0] == "A1" and res.axes[1][0] == "Omega"
    Om, A1 = np.meshgrid(X[1], Y[1])
    p = fj.default_params().replace(Omega=jnp.asarray(Om.ravel()), A1=jnp.asarray(A1.ravel()))
    direct = lyapunov_spectrum(m, p, options=LAM_OPTS.replace(n_exponents=1))
    np.testing.assert_allclose(res["lambda1"].ravel(), np.asarray(direct.exponents[:, 0]), atol=1e-9)
    np.testing.assert_allclose(res.points["Omega"], Om.ravel())


def test_interrupted_scan_resumes_and_loses_at_most_one_chunk(tmp_path):
    """A callback raising after the second chunk stops the scan: two chunk files are on
    disk (the chunk in progress is the only loss), load_scan shows the rest as
    NOT_COMPUTED; the same call again computes only the missing points and gives the
    same result as an uninterrupted scan (bitwise: same compiled kernel, same lanes)."""
    m = fj.FloodedShip()
    kw = dict(x=X, y=Y, quantity=SPREAD, chunk_size=2, progress=False)
    seen = []

    def stop_after_two(info):
        seen.append(info["chunk"])
        if len(seen) == 2:
            raise _Stop

    with pytest.raises(_Stop):
        parameter_scan(m, path=tmp_path / "s", callback=stop_after_two, **kw)
    assert sorted(p.name for p in (tmp_path / "s" / "chunks").glob("chunk_*.npz")) == ["chunk_00000.npz", "chunk_00001.npz"]
    part = load_scan(tmp_path / "s")
    assert not part.complete and int(np.sum(part.status == Status.NOT_COMPUTED)) == 2
    res = parameter_scan(m, path=tmp_path / "s", **kw)
    assert res.complete
    assert res.manifest["timing"]["computed_points"] == 2
    fresh = parameter_scan(m, **kw)
    np.testing.assert_array_equal(res["spread"], fresh["spread"])
    again = load_scan(tmp_path / "s")
    np.testing.assert_array_equal(again["spread"], fresh["spread"])


def test_saved_files_are_plain_numpy_and_json(tmp_path):
    """result.npz and manifest.json are readable with numpy and json alone: axes, values,
    status and the settings are all there."""
    parameter_scan(fj.FloodedShip(), x=X, y=Y, quantity=SPREAD, chunk_size=8, path=tmp_path / "s", progress=False)
    manifest = json.loads((tmp_path / "s" / "manifest.json").read_text())
    assert manifest["format"] == "floodjax-scan" and manifest["shape"] == [2, 3]
    assert manifest["quantity"]["name"] == "spread"
    with np.load(tmp_path / "s" / "result.npz") as z:
        assert z["value_spread"].shape == (2, 3)
        assert z["status"].shape == (2, 3)
        np.testing.assert_array_equal(z["axis1_Omega"], X[1])
        np.testing.assert_array_equal(z["axis0_A1"], Y[1])
        assert json.loads(str(z["manifest"]))["fingerprint"] == manifest["fingerprint"]


def test_different_scan_at_same_path_is_refused(tmp_path):
    """Resuming is only allowed for the same configuration: another quantity at the same
    path raises ValueError (nothing is computed); overwrite=True replaces it."""
    m = fj.FloodedShip()
    parameter_scan(m, x=X, y=Y, quantity=SPREAD, chunk_size=8, path=tmp_path / "s", progress=False)
    other = SPREAD.__class__(n_transient=11, n_samples=6, steps_per_period=12, solver=diffrax.Tsit5())
    with pytest.raises(ValueError, match="different scan"):
        parameter_scan(m, x=X, y=Y, quantity=other, chunk_size=8, path=tmp_path / "s", progress=False)
    r = parameter_scan(m, x=X, y=Y, quantity=other, chunk_size=8, path=tmp_path / "s", progress=False, overwrite=True)
    assert r.complete


def test_failed_points_are_isolated_and_batches_work():
    """A plain batch of parameter sets (shape (N,)); the softening Duffing oscillator
    escapes to infinity for the large forcing: that point alone is NaN with status
    NONFINITE, the scan completes and the other points are finite."""
    m = fj.Duffing()
    base = fj.DuffingParams(delta=0.2, alpha=1.0, beta=-1.0, gamma=0.05, Omega=1.0)
    res = parameter_scan(m, base, points={"gamma": [0.02, 5.0, 0.05]}, quantity=LargestExponent(LAM_OPTS), u0=[0.0, 0.0],
               chunk_size=8, progress=False)
    assert res.shape == (3,)
    np.testing.assert_array_equal(res.status, [Status.SUCCESS, Status.NONFINITE, Status.SUCCESS])
    lam = res["lambda1"]
    assert np.isnan(lam[1]) and np.all(np.isfinite(lam[[0, 2]])) and res.n_failed == 1


def test_map_model_spectrum_grid_and_period_quantity():
    """Scans work for map models too: the Hénon spectrum over a small (a, b) grid has
    λ1 + λ2 = log b at every point (exact for the Hénon map, 1e-10); the period detector
    on the flooded ship finds period 1 at small forcing."""
    res = parameter_scan(fj.Henon(), x=("a", np.array([1.2, 1.4])), y=("b", np.array([0.2, 0.3])), u0=[0.1, 0.1],
               quantity=Spectrum(LyapunovOptions(n_transient=100, n_average=2000)), chunk_size=4, progress=False)
    ex = res["exponents"]
    assert ex.shape == (2, 2, 2)
    np.testing.assert_allclose(ex.sum(axis=-1), np.log(np.array([0.2, 0.3]))[:, None] * np.ones((1, 2)), atol=1e-10)
    per = parameter_scan(fj.FloodedShip(), fj.default_params(preset="provisional"), points={"A1": [0.02]}, progress=False,
               quantity=Period(n_transient=150, n_samples=8, max_period=4, tol=1e-5, steps_per_period=12,
                               solver=diffrax.Tsit5()))
    assert int(per["period"][0]) == 1


def test_bad_scan_input():
    """Unknown parameter names, equal axes, mismatched batch lengths, unknown quantities
    and out-of-range values are refused before anything compiles."""
    m = fj.FloodedShip()
    with pytest.raises(ValueError, match="unknown parameter"):
        parameter_scan(m, x=("Omega", [3.0]), y=("B1", [0.1]), progress=False)
    with pytest.raises(ValueError, match="different parameters"):
        parameter_scan(m, x=("A1", [3.0]), y=("A1", [0.1]), progress=False)
    with pytest.raises(ValueError, match="same non-zero length"):
        parameter_scan(m, points={"A1": [0.1, 0.2], "Omega": [3.0]}, progress=False)
    with pytest.raises(ValueError, match="unknown scan quantity"):
        parameter_scan(m, quantity="entropy", progress=False)
    with pytest.raises(ValueError, match="Omega"):
        parameter_scan(m, x=("Omega", [-1.0, 3.0]), y=("A1", [0.1]), progress=False)
    with pytest.raises(ValueError, match="chunk_size"):
        parameter_scan(m, chunk_size=0, progress=False)
    with pytest.raises(ValueError, match="max_period"):
        Period(n_samples=8, max_period=8)


_SHARDED = r"""
import json, sys, numpy as np, diffrax, jax
import floodjax as fj
from floodjax.scan import StroboscopicSpread, parameter_scan
assert len(jax.local_devices()) == 2, jax.local_devices()
q = StroboscopicSpread(n_transient=10, n_samples=6, steps_per_period=12, solver=diffrax.Tsit5())
res = parameter_scan(fj.FloodedShip(), x=("Omega", np.array([3.0, 3.5, 4.0])), y=("A1", np.array([0.05, 0.1, 0.5])),
           quantity=q, chunk_size=4, path=sys.argv[1], progress=False)
print(json.dumps({"spread": res["spread"].tolist(), "devices": res.manifest["timing"]["devices"]}))
"""


def test_scan_sharded_over_two_host_devices(tmp_path):
    """In a subprocess with XLA_FLAGS=--xla_force_host_platform_device_count=2 the chunks
    are sharded over two CPU devices; the result equals the single-device scan to 1e-12
    (each lane's arithmetic does not depend on the device it runs on)."""
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", PYTHONPATH=str(ROOT),
               JAX_PLATFORMS="cpu")
    out = subprocess.run([sys.executable, "-c", _SHARDED, str(tmp_path / "sharded")], env=env, capture_output=True,
                         text=True, timeout=300, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-3000:]
    data = json.loads(out.stdout.strip().splitlines()[-1])
    assert len(data["devices"]) == 2
    q = StroboscopicSpread(n_transient=10, n_samples=6, steps_per_period=12, solver=diffrax.Tsit5())
    single = parameter_scan(fj.FloodedShip(), x=("Omega", np.array([3.0, 3.5, 4.0])), y=("A1", np.array([0.05, 0.1, 0.5])),
                  quantity=q, chunk_size=4, progress=False)
    np.testing.assert_allclose(np.asarray(data["spread"]), single["spread"], rtol=0, atol=1e-12)


# ----------------------------------------------------------------------------- API and files
def test_throw_raises_after_the_scan_naming_the_failures():
    """throw=True: the scan runs to the end and then raises FloodjaxError saying how many
    points failed and where the first one is (the same Duffing batch as above, where
    γ = 5 escapes); throw=False (the default) returns the statuses instead."""
    m = fj.Duffing()
    base = fj.DuffingParams(delta=0.2, alpha=1.0, beta=-1.0, gamma=0.05, Omega=1.0)
    with pytest.raises(fj.FloodjaxError, match=r"1 of 3 points failed, the first at gamma=5.*NONFINITE"):
        parameter_scan(m, base, points={"gamma": [0.02, 5.0, 0.05]}, quantity=LargestExponent(LAM_OPTS),
                       u0=[0.0, 0.0], chunk_size=8, progress=False, throw=True)


def test_result_stats_and_default_axes_from_the_model():
    """Every ScanResult carries stats (wall time, points, steps per point); a grid axis not
    given comes from the model: x = its forcing frequency over its parameter_window
    (Ω from 2 to 4.5 at 26 points for the flooded ship), no flooded-ship name in the
    scan code; a map model, which names no forcing, must be given both axes."""
    res = parameter_scan(fj.FloodedShip(), y=("A1", np.array([0.05])), quantity=SPREAD, chunk_size=8, progress=False)
    assert res.axes[1][0] == "Omega" and res.shape == (1, 26)
    np.testing.assert_array_equal(res.axes[1][1], np.linspace(2.0, 4.5, 26))
    st = res.stats
    assert st["n_points"] == 26 and st["computed_points"] == 26 and st["wall_time_s"] > 0
    assert st["n_steps_per_point"] == (10 + 6 - 1) * 12 and st["damaged_chunks"] == []
    with pytest.raises(ValueError, match="Henon declares no default scan window"):
        parameter_scan(fj.Henon(), progress=False)


def test_old_scan_name_is_deprecated():
    """floodjax.scan.scan is the deprecated name of floodjax.parameter_scan (one
    function, one name)."""
    import floodjax.scan as fs

    with pytest.warns(DeprecationWarning, match="parameter_scan"):
        old = fs.scan
    assert old is fj.parameter_scan is parameter_scan


def test_damaged_chunk_is_reported_and_recomputed(tmp_path):
    """A truncated chunk file and a chunk file of another scan are reported (a
    RuntimeWarning naming the file and the problem: floodjax.io's FileFormatError, not a
    zipfile traceback); load_scan leaves their points NOT_COMPUTED; rerunning the scan
    recomputes exactly those chunks and gives the result of an undamaged scan (bitwise:
    same compiled kernel)."""
    m = fj.FloodedShip()
    kw = dict(x=X, y=Y, quantity=SPREAD, chunk_size=2, progress=False)
    fresh = parameter_scan(m, path=tmp_path / "s", **kw)
    other = parameter_scan(m, x=X, y=("A1", np.array([0.2, 0.3])), quantity=SPREAD, chunk_size=2, progress=False,
                           path=tmp_path / "o")
    chunks = tmp_path / "s" / "chunks"
    data = (chunks / "chunk_00001.npz").read_bytes()
    (chunks / "chunk_00001.npz").write_bytes(data[: len(data) // 2])
    (chunks / "chunk_00002.npz").write_bytes((tmp_path / "o" / "chunks" / "chunk_00002.npz").read_bytes())
    (tmp_path / "s" / "result.npz").unlink()
    with pytest.warns(RuntimeWarning) as rec:
        part = load_scan(tmp_path / "s")
    msgs = " | ".join(str(w.message) for w in rec)
    assert "chunk 1 is damaged" in msgs and "chunk_00001.npz" in msgs and "belongs to another scan" in msgs
    assert int(np.sum(part.status == Status.NOT_COMPUTED)) == 4 and part.stats["damaged_chunks"] == [1, 2]
    with pytest.warns(RuntimeWarning, match="computing it again"):
        res = parameter_scan(m, path=tmp_path / "s", **kw)
    assert res.complete and res.stats["computed_points"] == 4 and res.stats["damaged_chunks"] == [1, 2]
    np.testing.assert_array_equal(res["spread"], fresh["spread"])
    assert not np.array_equal(other["spread"], fresh["spread"])


def test_scan_of_an_older_format_is_refused_clearly(tmp_path):
    """A scan directory written by floodjax before this format (version 1: chunks without
    metadata) is refused with a FileFormatError that names the version and says how to
    read it by hand or recompute it; overwrite=True replaces it."""
    d = tmp_path / "old"
    (d / "chunks").mkdir(parents=True)
    (d / "manifest.json").write_text(json.dumps({"format": "floodjax-scan", "version": 1, "fingerprint": "x"}))
    np.savez(d / "chunks" / "chunk_00000.npz", index=np.arange(2), status=np.zeros(2, np.int32))
    np.savez(d / "result.npz", status=np.zeros(2, np.int32), manifest=np.array("{}"))
    with pytest.raises(FileFormatError, match="format version 1.*overwrite=True"):
        load_scan(d)
    with pytest.raises(FileFormatError, match="format version 1"):
        load_scan(d / "result.npz")
    with pytest.raises(FileFormatError, match="format version 1"):
        parameter_scan(fj.FloodedShip(), x=X, y=Y, quantity=SPREAD, chunk_size=8, path=d, progress=False)
    r = parameter_scan(fj.FloodedShip(), x=X, y=Y, quantity=SPREAD, chunk_size=8, path=d, progress=False,
                       overwrite=True)
    assert r.complete and load_scan(d).complete
