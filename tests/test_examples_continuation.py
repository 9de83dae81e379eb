"""Smoke runs of the continuation examples in quick mode (FLOODJAX_QUICK=1).

The examples run in this process (runpy), so the compiled continuation programs of the
flooded ship are shared with tests/test_continuation_flows.py and between the examples
(the A0 = 0 examples compile the half-period map's programs once). Each example writes
its figure and .npz file to a temporary directory; the test checks they exist and that the
example found what it prints.
"""

import runpy
from pathlib import Path

import numpy as np

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"



def _run(name):
    return runpy.run_path(str(EXAMPLES / name), run_name="__example__")["main"]()


def test_fig12c_example(quick_env, capsys):
    """Fig. 12c: two folds and a Neimark–Sacker point, printed beside the paper's values."""
    branch = _run("fig12c_period1_branch.py")
    out = capsys.readouterr().out
    assert "paper: 0.03" in out and "paper: 0.37" in out and "calibrated" in out
    assert len(branch.special_points) >= 3
    assert (quick_env / "fig12c_period1_branch.png").stat().st_size > 10_000


def test_fig11_example(quick_env, capsys):
    """Fig. 11 (quick: A0 = 1.0, one seed line): at least the G¹ curve, in the figure."""
    results = _run("fig11_two_parameter_A0_05_10.py")
    out = capsys.readouterr().out
    assert "paper:" in out and "calibrated" in out
    assert any(len(c) > 5 for c in results[1.0].curves)
    assert (quick_env / "fig11_two_parameter.png").stat().st_size > 10_000


def test_fig10_example(quick_env, capsys):
    """Fig. 10 at A0 = 0 with the half-period symmetric map (quick: one seed line)."""
    bset = _run("fig10_two_parameter_A0_0.py")
    out = capsys.readouterr().out
    assert "half-period symmetric map" in out
    assert bset.curves and all(np.all(c.residuals < 1e-10) for c in bset.curves)
    assert any(b.symmetric for b in bset.branches)
    assert (quick_env / "fig10_two_parameter_A0_0.png").stat().st_size > 10_000


def test_fig14_example(quick_env, capsys):
    """Fig. 14 (quick: the cascade to period 2 at one seed line)."""
    bset = _run("fig14_codim2_chain.py")
    out = capsys.readouterr().out
    assert "period 1:" in out
    assert any(b.solution_period == 2 for b in bset.branches)
    assert (quick_env / "fig14_codim2_chain.png").stat().st_size > 10_000
