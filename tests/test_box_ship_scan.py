"""Scans with a step count per point (the box ship's constant-step scans): points sorted
into chunks by their steps per period, one compilation, results back in grid order."""

import numpy as np
import pytest

import floodjax as fj
from floodjax.lyapunov import LyapunovOptions
from floodjax.scan import LargestExponent, load_scan


@pytest.fixture(scope="module")
def duffing():
    return fj.Duffing(), fj.DuffingParams(delta=0.2, alpha=1.0, beta=1.0, gamma=0.3, Omega=1.2)


def _q(n):
    return LargestExponent(LyapunovOptions(n_transient=5, n_align=2, n_average=20, steps_per_period=n))


def test_per_point_steps_equal_uniform_scans(duffing, tmp_path):
    """A 3 x 2 grid with 10 steps per period at some points and 20 at the others, chunks of
    3 (so each chunk holds one step count), equals point by point the uniform scans at 10
    and at 20 steps: the same arithmetic (step tau/n, the same tableau and forcing phases),
    so to 1e-12 relative. The per-point scan compiles once (the chunk's count is traced),
    and reports the steps each point ran at; loading it back from its chunks (no
    result.npz) gives the same grid-ordered values."""
    m, p = duffing
    x = ("Omega", np.array([0.9, 1.2, 1.5]))
    y = ("gamma", np.array([0.2, 0.35]))
    steps = np.array([10, 20, 20, 10, 20, 10])  # grid order: rows are gamma
    res = fj.parameter_scan(m, p, x=x, y=y, quantity=_q(20), steps_per_period=steps, chunk_size=3,
                            progress=False, path=tmp_path / "s")
    u10 = fj.parameter_scan(m, p, x=x, y=y, quantity=_q(10), progress=False)
    u20 = fj.parameter_scan(m, p, x=x, y=y, quantity=_q(20), progress=False)
    ref = np.where(steps.reshape(2, 3) == 10, u10["lambda1"], u20["lambda1"])
    assert np.all(res.status == 0)
    np.testing.assert_allclose(res["lambda1"], ref, rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal(res.stats["steps_per_period"], steps.reshape(2, 3))
    (tmp_path / "s" / "result.npz").unlink()
    again = load_scan(tmp_path / "s")
    np.testing.assert_allclose(again["lambda1"], res["lambda1"], rtol=0, atol=0)


def test_per_point_steps_bad_input(duffing):
    """A wrong number of step counts, non-integers, or a quantity without fixed steps are
    ValueErrors naming steps_per_period, before compiling."""
    m, p = duffing
    pts = {"Omega": np.array([1.0, 1.1])}
    with pytest.raises(ValueError, match="steps_per_period"):
        fj.parameter_scan(m, p, points=pts, quantity=_q(10), steps_per_period=np.array([10, 20, 30]), progress=False)
    with pytest.raises(ValueError, match="steps_per_period"):
        fj.parameter_scan(m, p, points=pts, quantity=_q(10), steps_per_period=np.array([10.5, 20.0]), progress=False)
    with pytest.raises(ValueError, match="steps_per_period"):
        fj.parameter_scan(m, p, points=pts, quantity="spread", steps_per_period=np.array([10, 20]), progress=False)


def test_cli_box_scan_uses_a_constant_step(capsys, tmp_path):
    """``floodjax scan --model box_ship`` (no --steps-per-period) runs every point at the
    same step h = 0.3/omega_s (BoxShip.crossing_steps_per_period: 62 steps per period at
    Omega = 2, 18 at Omega = 7 for the default box; omega_s = 5.883 rad/s, so
    ceil(2 pi 5.883/(Omega 0.3))) with Tsit5, and says so; an explicit --steps-per-period
    gives every point that count with Dopri8, as before."""
    import json

    from floodjax.cli import main

    args = ["scan", "--model", "box_ship", "--x", "Omega:2:7:2", "--y", "A1:0.1:0.1:1", "--transient", "2",
            "--align", "1", "--average", "3", "--plot", "", "--quiet", "--json"]
    assert main(args + ["--out", str(tmp_path / "a")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["steps_per_period"] == [18, 62]
    res = load_scan(tmp_path / "a")
    assert res.manifest["steps_per_period"] == [62, 18]  # grid order
    assert res.manifest["quantity"]["options"]["solver"]["type"] == "Tsit5"
    assert main(args + ["--out", str(tmp_path / "b"), "--steps-per-period", "12"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["steps_per_period"] == [12, 12]
    assert load_scan(tmp_path / "b").manifest["quantity"]["options"]["solver"]["type"] == "Dopri8"


def test_cli_box_scan_names_a_command_that_explains_a_failed_point(capsys, tmp_path):
    """A box scan with a failed point (Omega = 2, A1 = 0.45, where 62 Tsit5 steps per period
    blow up within the transient; found using the command as a user would) reports it and
    names the `floodjax lyapunov` command that explains it, at the point's own values and
    with the scan's step count and solver, so that the explanation is about the same
    integration (this line raised an IndexError before: the status grid was indexed like
    the flattened points)."""
    import json

    from floodjax.cli import main

    args = ["scan", "--model", "box_ship", "--x", "Omega:2:7:2", "--y", "A1:0.45:0.45:1", "--transient", "200",
            "--align", "10", "--average", "50", "--plot", "", "--quiet", "--json", "--out", str(tmp_path / "s")]
    assert main(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["failed_points"] >= 1
    note = out["failed_note"]
    assert "floodjax lyapunov --model box_ship --set Omega=2 --set A1=0.45 --steps-per-period 62 --solver tsit5" in note
