"""The floodjax command line: results, files, machine-readable output and clear errors."""

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from floodjax.cli import main


def run_json(capsys, argv):
    rc = main(argv + ["--json"])
    out = capsys.readouterr().out
    return rc, json.loads(out)


def test_orbit_default_is_the_main_job(capsys, tmp_path):
    """`floodjax orbit` on the default model (Omega = 3.5, A0 = 1.0): a converged period-1
    solution with four multipliers, a Kawakami type and a saved figure; the state agrees
    with the library call to 1e-9 rad (both Newton to 1e-10)."""
    import floodjax as fj

    fig = tmp_path / "roll.png"
    rc, res = run_json(capsys, ["orbit", "--plot", str(fig)])
    assert rc == 0 and res["status"] == "SUCCESS"
    assert res["parameters"]["Omega"] == 3.5 and res["parameters"]["A0"] == 1.0
    assert len(res["multipliers"]) == 4 and res["type"].endswith("^1")
    assert fig.exists() and fig.stat().st_size > 10_000
    orb = fj.find_periodic_orbit(fj.FloodedShip(), fj.default_params(), n_warmup=100)
    assert res["state"]["phi_deg"] == pytest.approx(np.degrees(float(orb.state[0])), abs=1e-7)


def test_failed_orbit_reports_no_multipliers_or_type(capsys):
    """A solve that fails (Omega = 0.3, A1 = 2: the roll leaves the model's range and the
    integration breaks down; found by running the command at the edge of the parameter
    window) exits 1 with its failure status and gives no Floquet multipliers or Kawakami
    type: those of a failed last iterate described no periodic solution (before, it printed
    zero multipliers and 'stable')."""
    rc, res = run_json(capsys, ["orbit", "--set", "Omega=0.3", "--set", "A1=2.0", "--plot", ""])
    assert rc == 1 and res["status"] != "SUCCESS"
    assert "multipliers" not in res and "type" not in res and "stable" not in res


def test_set_and_degrees(capsys, tmp_path):
    """--set with a _deg suffix converts degrees to radians; values appear in the result."""
    rc, res = run_json(capsys, ["orbit", "--set", "A1=0.1", "--set", "psi_deg=90", "--plot", ""])
    assert rc == 0
    assert res["parameters"]["A1"] == 0.1
    assert res["parameters"]["psi"] == pytest.approx(np.pi / 2)


def test_params_toml_and_override(capsys, tmp_path):
    """A TOML file sets parameters; --set overrides it."""
    f = tmp_path / "p.toml"
    f.write_text('model = "flooded_ship"\n[params]\nA0 = 0.5\nA1 = 0.0\n')
    rc, res = run_json(capsys, ["equilibrium", "--params", str(f)])
    assert rc == 0 and res["A0"] == 0.5
    assert res["equilibria"][-1]["phi_deg"] == pytest.approx(18.5, abs=0.1)
    rc, res = run_json(capsys, ["equilibrium", "--params", str(f), "--set", "A0=0"])
    assert [round(e["phi_deg"], 6) for e in res["equilibria"]] == [-15.4, 0.0, 15.4]


def test_simulate_writes_csv_and_figure(capsys, tmp_path):
    csv, png = tmp_path / "ts.csv", tmp_path / "ts.png"
    rc, res = run_json(
        capsys,
        ["simulate", "--periods", "4", "--n-save", "101", "--u0", "phi_deg=25", "--out", str(csv), "--plot", str(png),
         "--set", "A1=0"],
    )
    assert rc == 0 and res["status"] == "SUCCESS"
    data = np.genfromtxt(csv, delimiter=",", names=True)
    assert data.shape == (101,) and data["phi_deg"][0] == pytest.approx(25.0)
    assert png.exists()


@pytest.mark.parametrize(
    "argv, message",
    [
        (["orbit", "--set", "Omega=0"], "'Omega'"),
        (["orbit", "--set", "rho=-1"], "'rho'"),
        (["orbit", "--set", "A2=1"], "unknown parameter name 'A2'"),
        (["orbit", "--set", "A1"], "NAME=VALUE"),
        (["orbit", "--set", "A1=abc"], "not a number"),
        (["orbit", "--set", "A1_deg=3"], "not an angle"),
        (["orbit", "-N", "0"], "period N"),
        (["orbit", "--u0", "psi=1"], "unknown state"),
        (["orbit", "--params", "/nonexistent.toml"], "file not found"),
        (["simulate", "--set", "c1=-5"], "'c1'"),
    ],
)
def test_bad_input_gives_a_clear_error(capsys, argv, message):
    """Bad input: exit code 2 and a message naming the problem, before anything compiles."""
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2
    assert message in err


def test_module_entry_point():
    """`python -m floodjax --help` lists the subcommands."""
    out = subprocess.run([sys.executable, "-m", "floodjax", "--help"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0
    for cmd in ("simulate", "equilibrium", "orbit"):
        assert cmd in out.stdout


@pytest.mark.skipif(shutil.which("floodjax") is None, reason="console script not installed (run from a checkout)")
def test_console_script_installed():
    out = subprocess.run(["floodjax", "equilibrium", "--json"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0
    assert json.loads(out.stdout)["equilibria"][0]["stable"] is True


def test_help_and_version_do_not_import_jax():
    """`floodjax --help`/`--version` must not pay for importing JAX (issue 13: under 1 s):
    building the whole parser imports no jax module; the static model-name list used by
    --model matches the registry."""
    code = (
        "import sys, floodjax.cli, floodjax.cli.common as c; floodjax.cli.build_parser(); "
        "print(sorted(m for m in sys.modules if m == 'jax' or m.startswith('jax.')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
    from floodjax.cli.common import MODEL_NAMES
    from floodjax.models import MODELS

    assert tuple(sorted(MODELS)) == MODEL_NAMES


def test_lazy_package_turns_on_float64():
    """Public names load on first use and float64 is on, whether JAX was imported before
    floodjax or not."""
    for pre in ("", "import jax; "):
        code = pre + "import floodjax as fj, jax.numpy as jnp; fj.simulate; print(jnp.zeros(1).dtype)"
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
        assert out.returncode == 0, out.stderr
        assert out.stdout.strip() == "float64"
