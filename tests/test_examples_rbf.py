"""Smoke runs of the RBF examples (Figs 5–7) in quick mode."""

import runpy
from pathlib import Path

import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.mark.parametrize(
    "script, figure",
    [
        ("fig05_rbf_free_run.py", "fig05_rbf_free_run.png"),
        ("fig06_rbf_rrmse.py", "fig06_rbf_rrmse.png"),
        ("fig07_rbf_spectrum.py", "fig07_rbf_spectrum.png"),
    ],
)
def test_rbf_example_quick_mode(script, figure, tmp_path, monkeypatch):
    """Each RBF example runs end to end with FLOODJAX_QUICK=1 and writes its figure (a
    smoke test: the full-size results are described in docs/rbf.md)."""
    monkeypatch.setenv("FLOODJAX_QUICK", "1")
    monkeypatch.setenv("FLOODJAX_OUT", str(tmp_path))
    ns = runpy.run_path(str(EXAMPLES / script), run_name="example")
    out = ns["main"]()
    assert (tmp_path / figure).stat().st_size > 1000
    if script.startswith("fig07"):
        spec, along, _ = out
        assert spec.ok and along.ok and np.all(np.isfinite(spec.per_sample))
