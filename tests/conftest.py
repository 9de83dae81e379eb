"""Test configuration: float64 on, headless matplotlib, a quick hypothesis profile.

Tolerances in the tests are at least 100x looser than the solver tolerances they rely
on; each test says what it checks and why its tolerance is what it is.
"""

import os

os.environ.setdefault("MPLBACKEND", "Agg")
# JAX's CPU Cholesky/LU go through scipy's OpenBLAS; with its own thread pool per worker
# process, two pytest-xdist workers on two cores oversubscribe the machine (a 205x205
# Cholesky measured 70-300 ms instead of 0.3 ms). One BLAS thread per worker.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
# the command line turns on JAX's persistent compilation cache (in ~/.cache/floodjax/xla);
# tests that call floodjax.cli.main in-process must not write there or change JAX's
# configuration for the tests that follow (tests of the cache pass --cache-dir explicitly)
os.environ.setdefault("FLOODJAX_NO_CACHE", "1")

import jax  # noqa: E402
import pytest  # noqa: E402

jax.config.update("jax_enable_x64", True)

import floodjax  # noqa: E402,F401  (also turns float64 on)

try:
    from hypothesis import settings

    settings.register_profile("floodjax", max_examples=15, deadline=None, derandomize=True)
    settings.load_profile("floodjax")
except ImportError:  # pragma: no cover
    pass


@pytest.fixture(scope="module")
def quick_env(tmp_path_factory):
    """FLOODJAX_QUICK=1, MPLBACKEND=Agg and a fresh FLOODJAX_OUT folder for the examples run
    in-process by one test module (restored afterwards); yields the output folder."""
    out = tmp_path_factory.mktemp("examples_out")
    old = {k: os.environ.get(k) for k in ("FLOODJAX_QUICK", "FLOODJAX_OUT", "MPLBACKEND")}
    os.environ.update(FLOODJAX_QUICK="1", FLOODJAX_OUT=str(out), MPLBACKEND="Agg")
    yield out
    for k, v in old.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v
