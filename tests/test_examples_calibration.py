"""Smoke runs of the calibration examples in quick mode (FLOODJAX_QUICK=1), and the paper's
calibration file.

The examples run in this process (runpy), so they share the flooded ship's compiled
continuation programs with the other example and continuation tests of the same session.
"""

import runpy
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"



def test_paper_calibration_file_loads():
    """examples/calibration_fig12c.toml (the paper's calibration for `floodjax calibrate`)
    loads into the specification docs/calibration.md describes: four free parameters (two
    in σ² units), the water-stiffness constraint, the three Fig. 12c targets, 32 starts."""
    from floodjax.calibration import load_calibration

    spec = load_calibration(EXAMPLES / "calibration_fig12c.toml")
    assert [f.name for f in spec.free] == ["alpha0", "alpha2", "c1", "c2"]
    assert abs(spec.free[0].scale - float(spec.params.sigma) ** 2) < 1e-12
    assert [t.value for t in spec.targets] == [0.03, 0.14, 0.37] and spec.starts == 32
    assert len(spec.constraints) == 1 and float(spec.params.c1) == 0.7  # starts from the provisional preset


def test_calibration_checks_example(quick_env, capsys):
    """calibration_checks.py, quick (sections 1-2): the heels 15.4/18.49/20.62 deg and the
    Fig. 12c points of the calibrated ship, written to JSON."""
    runpy.run_path(str(EXAMPLES / "calibration_checks.py"), run_name="__example__")["main"]()
    out = capsys.readouterr().out
    assert "heel at A0 = 0.5: 18.491 deg" in out and "A1 = 0.3714" in out
    assert (quick_env / "calibration_checks.json").stat().st_size > 100


@pytest.mark.slow
def test_calibration_paper_example(quick_env, capsys):
    """calibration_paper.py, quick (one start, two iterations from the provisional set):
    the calibration table is printed and the JSON and figure are written."""
    res, *_ = runpy.run_path(str(EXAMPLES / "calibration_paper.py"), run_name="__example__")["main"]()
    out = capsys.readouterr().out
    assert "G1 lower fold (Fig. 12c)" in out and res.stats["n_found"] == 1
    assert (quick_env / "calibration_paper.json").stat().st_size > 100
