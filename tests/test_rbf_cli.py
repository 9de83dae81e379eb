"""``floodjax rbf`` (run in-process)."""

import json
from pathlib import Path

import numpy as np
import pytest

from floodjax.cli import main
from floodjax.rbf import load_network


def _henon_csv(path, n=2500):
    u = np.array([0.1, 0.1])
    x = np.empty(n + 100)
    for i in range(n + 100):
        u = np.array([1.0 - 1.4 * u[0] ** 2 + u[1], 0.3 * u[0]])
        x[i] = u[0]
    x = x[100:]
    path.write_text("t,x\n" + "\n".join(f"{0.1 * i:.2f},{v:.12f}" for i, v in enumerate(x)))
    return path


def test_cli_rbf_json_plots_and_save(capsys, tmp_path):
    """``floodjax rbf FILE --json --plot-dir DIR --save net.eqx`` on the Hénon x-series:
    machine-readable fit, free run, RRMSE (network and local-linear baseline) and
    spectrum (λ1 per sample within 10 % of 0.4192, Sprott 2003), the three figures, and
    a saved network that loads back."""
    f = _henon_csv(tmp_path / "henon.csv")
    code = main(["rbf", str(f), "--dim", "2", "--lag", "1", "--centres", "60", "--train", "600", "--smoothing", "1e-6",
                 "--free-run", "500", "--rrmse-steps", "30", "--rrmse-starts", "60", "--transient", "200",
                 "--average", "4000", "--no-refine", "--json", "--plot-dir", str(tmp_path / "figs"),
                 "--save", str(tmp_path / "net.eqx")])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert out["sampling_interval"] == pytest.approx(0.1)
    assert out["fit"]["status"] == "SUCCESS" and out["fit"]["closed_form"]["validation_rrmse"] < 0.01
    assert out["free_run"]["status"] == "SUCCESS" and out["free_run"]["iterations"] == 500
    assert out["rrmse"]["one_step_rrmse"] < 0.01 and out["rrmse_local_linear"]["n_starts"] == 60
    assert out["spectrum"]["per_sample"][0] == pytest.approx(0.4192, rel=0.1)
    assert out["paper"]["model_spectrum_per_sample"][0] == 0.0123
    for name in ("free_run", "rrmse", "spectrum"):
        assert Path(out["figures"][name]).stat().st_size > 1000
    net = load_network(tmp_path / "net.eqx")
    assert net.dim == 2 and net.n_centres == 60 and net.sampling_interval == pytest.approx(0.1)


def test_cli_rbf_text_output(capsys, tmp_path):
    """The text report names both fits, the free run, the crossing horizons and the
    paper's values beside floodjax's."""
    f = _henon_csv(tmp_path / "henon.csv", 2000)
    code = main(["rbf", str(f), "--dim", "2", "--lag", "1", "--centres", "40", "--train", "500", "--smoothing", "1e-6",
                 "--free-run", "300", "--rrmse-steps", "25", "--rrmse-starts", "40", "--transient", "100",
                 "--average", "1000", "--refine-steps", "40"])
    assert code == 0
    text = capsys.readouterr().out
    for piece in ("closed form", "refined", "free run: SUCCESS", "RRMSE reaches 0.5", "paper model", "Kaplan–Yorke"):
        assert piece in text


def test_cli_rbf_bad_input(capsys, tmp_path):
    """Bad input gives exit code 2 and a message naming the problem, no traceback."""
    assert main(["rbf", str(tmp_path / "missing.csv")]) == 2
    assert "not found" in capsys.readouterr().err
    f = _henon_csv(tmp_path / "henon.csv", 1500)
    assert main(["rbf", str(f), "--lag", "7", "--horizon", "3"]) == 2
    assert "horizon must divide lag" in capsys.readouterr().err
    assert main(["rbf", str(f), "--dim", "2", "--lag", "1", "--train", "5000"]) == 2
    assert "need at least" in capsys.readouterr().err
