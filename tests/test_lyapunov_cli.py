"""The ``floodjax lyapunov`` and ``floodjax scan`` commands (run in-process)."""

import json

import numpy as np
import pytest

from floodjax.cli import main


def test_cli_lyapunov_json_henon(capsys):
    """``floodjax lyapunov --model henon --json``: the Hénon exponents (Sprott 2003:
    0.4192, −1.6232) within 1 % after 20000 iterations, machine-readable."""
    assert main(["lyapunov", "--model", "henon", "--average", "20000", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "SUCCESS" and out["units"] == "1/iteration"
    assert out["exponents"][0] == pytest.approx(0.4192, rel=0.01)
    assert out["exponents"][1] == pytest.approx(-1.6232, rel=0.01)


def test_cli_lyapunov_flooded_ship_text_and_plot(capsys, tmp_path):
    """The default model at one point: exponents, the sum against the mean divergence
    (agreeing to 1e-5 relative at 40 steps per period: the calibrated ship at A1 = 0.3
    needs them, 20 steps give 4e-5) and a convergence figure."""
    png = tmp_path / "conv.png"
    code = main(["lyapunov", "--set", "A1=0.3", "--transient", "30", "--average", "40", "--steps-per-period", "40",
                 "--solver", "tsit5", "--plot", str(png), "--json"])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["exponents"]) == 4 and out["parameters"]["A1"] == 0.3
    assert "warning" not in out  # sum and divergence agree (no too-coarse-steps warning)
    assert out["sum"] == pytest.approx(out["mean_divergence"], rel=1e-5)
    assert png.stat().st_size > 1000


def test_cli_lyapunov_bad_input(capsys):
    """A bad parameter is reported with its name and exit code 2, no traceback."""
    assert main(["lyapunov", "--set", "rho=-1"]) == 2
    assert "rho" in capsys.readouterr().err
    assert main(["lyapunov", "--average", "0"]) == 2
    assert "n_average" in capsys.readouterr().err


def test_cli_scan_writes_data_and_heatmap_and_resumes(capsys, tmp_path):
    """``floodjax scan`` writes result.npz, manifest.json and a heat-map PNG; the same
    command again resumes (computes nothing new) and reports the same values."""
    args = ["scan", "--x", "Omega:3:4:3", "--y", "A1:0.05:0.1:2", "--quantity", "spread", "--transient", "10",
            "--samples", "6", "--steps-per-period", "12", "--solver", "tsit5", "--out", str(tmp_path / "s"), "--json"]
    assert main(args) == 0
    first = json.loads(capsys.readouterr().out)
    assert first["shape"] == [2, 3] and first["failed_points"] == 0
    assert (tmp_path / "s" / "heatmap.png").stat().st_size > 1000
    with np.load(tmp_path / "s" / "result.npz") as z:
        assert z["value_spread"].shape == (2, 3)
    assert main(args) == 0
    second = json.loads(capsys.readouterr().out)
    assert second["computed_points"] == 0 and second["max"] == first["max"]
    assert main(["scan", "--x", "Omega:3:4", "--out", str(tmp_path / "t")]) == 2
    assert "NAME:START:STOP:NUM" in capsys.readouterr().err


def test_cli_lyapunov_box_uses_its_own_steps_and_warns_when_too_coarse(capsys):
    """``floodjax lyapunov --model box_ship`` integrates a point as ``floodjax scan`` does
    (the model's constant step across its section change, Tsit5:
    ``BoxShip.scan_steps_per_period``), so the issue's A1 = 0.7 point no longer fails at
    10 Dopri8 steps. At this chaotic point those 36 steps are still too coarse: the
    exponents' sum and the mean divergence, which Liouville's theorem makes equal, differ
    by 16–19 % (λ1 is 50 % high against 4× and 8× finer steps, measured), and the command
    says so (a warning above the 1 % threshold) instead of printing plausible numbers
    alone. The default flooded-ship point (sum and divergence agree to ~5e-6) gets none."""
    import floodjax as fj
    from floodjax.cli.commands.lyapunov import DIVERGENCE_MISMATCH_WARN, divergence_warning

    m = fj.BoxShip()
    steps = int(m.scan_steps_per_period(m.default_params(A1=0.7), {}))
    assert main(["lyapunov", "--model", "box_ship", "--set", "A1=0.7", "--transient", "100", "--average", "150",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "SUCCESS"
    rel = abs(out["sum"] - out["mean_divergence"]) / abs(out["mean_divergence"])
    assert rel > 10 * DIVERGENCE_MISMATCH_WARN
    assert f"{steps} tsit5 steps per period" in out["warning"] and f"--steps-per-period {4 * steps}" in out["warning"]

    class Args:
        steps_per_period, solver = 10, None

    assert divergence_warning(-1.0, -1.0 * (1 + 0.5 * DIVERGENCE_MISMATCH_WARN), Args) is None
    assert divergence_warning(-1.0, float("nan"), Args) is None
    assert "10 dopri8 steps" in divergence_warning(-1.0, -1.2, Args)
