"""Static checks that run with the tests: ruff's pyflakes and syntax rules (F, E9) over the
package, the tests, the examples and the benchmarks, configured in pyproject.toml.

What it catches: undefined names, unused imports and variables, f-strings without
placeholders, syntax errors — the mistakes a reader should never meet. It takes about a
second; it is skipped only where ruff is not installed (it is a test dependency).
"""

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.skipif(importlib.util.find_spec("ruff") is None, reason="ruff is not installed")
def test_ruff_clean():
    """`ruff check` reports nothing with the project's configuration."""
    out = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", "floodjax", "tests", "examples",
                          "benchmarks"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout[-4000:] + out.stderr[-2000:]
