"""Whole-command latency (issue 13): what a command imports, traces and compiles.

The figures themselves are measured by ``benchmarks/bench_commands.py`` (never by timed
tests); these tests pin the mechanisms: the fused fixed-step path of ``simulate`` (one
small program the persistent compilation cache keeps, equal to ``diffrax.diffeqsolve`` on
the same steps), the normal-form program compiled only when a run needs it, and
``floodjax orbit`` without a figure never importing matplotlib.
"""

import json
import os
import subprocess
import sys

import jax.numpy as jnp
import numpy as np

import floodjax as fj
from floodjax.continuation import BifurcationKind as B
from floodjax.continuation import ContinuationOptions, continue_branch, map_system
from floodjax.continuation.programs import programs_for
from floodjax.continuation.system import ParamCodec


def test_simulate_fused_fixed_steps_equal_diffeqsolve():
    """Fixed Dopri8 steps saved on every 2nd step boundary: the fused kernel and
    ``diffrax.diffeqsolve`` (``fused=False``) run the same tableau on the same step
    sequence, so they agree to round-off (1e-12 over 80 steps of states of order 0.1-1;
    measured 2e-15); the fused path has no dense solution and reports the same step
    counts. Off the step boundaries (or dense output) diffrax runs, as before."""
    ship = fj.FloodedShip()
    p = ship.default_params()
    u0 = np.asarray(ship.rest_state(p)) + 0.1
    o = fj.IntegratorOptions(steps_per_period=40)
    a = fj.simulate(ship, p, u0, n_periods=2, n_save=41, options=o)
    b = fj.simulate(ship, p, u0, n_periods=2, n_save=41, options=o.replace(fused=False))
    assert int(a.status) == int(b.status) == fj.Status.SUCCESS
    np.testing.assert_allclose(np.asarray(a.us), np.asarray(b.us), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(np.asarray(a.ts), np.asarray(b.ts))
    assert a.solution is None
    assert {k: int(v) for k, v in a.stats.items()} == {k: int(v) for k, v in b.stats.items()}
    assert int(a.stats["num_steps"]) == 80
    # 81 saves on 80 steps: not all on step boundaries -> diffrax (dense output kept)
    c = fj.simulate(ship, p, u0, n_periods=2, n_save=81, options=o, dense=True)
    assert c.solution is not None
    np.testing.assert_allclose(np.asarray(c.us[::2]), np.asarray(b.us), rtol=0, atol=1e-12)


def _pdmap(u, p):
    return -(1 + p["alpha"]) * u + p["s"] * u**3 - u**5


def test_normal_form_program_only_when_asked():
    """x' = −(1+α)x + s x³ − x⁵ has a period doubling at α = 0 with flip coefficient
    c = s exactly (1/6 f'''; f'' = 0). Without normal forms the third-derivative program
    is never built (and c is not reported); with them it is built and c = s to 1e-10 (the
    coefficient from autodiff, exact up to round-off)."""
    system = map_system(_pdmap, n_state=1)
    p = {"alpha": -0.5, "s": 0.75}
    prog = programs_for(system, ParamCodec(p))
    br = continue_branch(system, p, np.zeros(1), "alpha", bounds={"alpha": (-1, 1)},
                         options=ContinuationOptions(normal_forms=False))
    (I,) = br.special(B.PERIOD_DOUBLING)
    assert I.located and abs(I.parameters["alpha"]) < 1e-8
    assert I.normal_form is None
    assert prog._nf == {}
    br = continue_branch(system, p, np.zeros(1), "alpha", bounds={"alpha": (-1, 1)})
    (I,) = br.special(B.PERIOD_DOUBLING)
    assert abs(I.normal_form - 0.75) < 1e-10
    assert len(prog._nf) == 1


def test_orbit_without_a_figure_imports_no_matplotlib(tmp_path):
    """``floodjax orbit --plot ''`` finds the period-1 solution without importing
    matplotlib (about 0.5 s of a cached run); with a figure it is imported and the file is
    written. Exact checks of ``sys.modules`` and of the command's JSON."""
    code = (
        "import sys, json; from floodjax.cli import main; rc = main(sys.argv[1:]); "
        "print(json.dumps({'rc': rc, 'mpl': any(m.split('.')[0] == 'matplotlib' for m in sys.modules)}))"
    )
    env = dict(os.environ, FLOODJAX_CACHE_DIR=str(tmp_path / "cache"), MPLBACKEND="Agg")
    common = ["orbit", "--warmup", "20", "--json"]
    out = subprocess.run([sys.executable, "-c", code, *common, "--plot", ""], capture_output=True, text=True,
                         timeout=300, env=env, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.strip().splitlines()
    assert json.loads(lines[-1]) == {"rc": 0, "mpl": False}
    assert json.loads("\n".join(lines[:-1]))["figure"] is None
    fig = tmp_path / "orbit.png"
    out = subprocess.run([sys.executable, "-c", code, *common, "--plot", str(fig)], capture_output=True, text=True,
                         timeout=300, env=env, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout.strip().splitlines()[-1]) == {"rc": 0, "mpl": True}
    assert fig.stat().st_size > 10_000


def test_simulate_fused_marks_a_blow_up():
    """A state that leaves the finite numbers: the fused path reports NONFINITE and NaN
    from there on (as ``simulate`` does through diffrax), not garbage. u' = u² from
    u(0) = 1 blows up at t = 1; ten unit intervals of fixed steps."""
    from floodjax.flow import _simulate_fused, explicit_tableau
    import diffrax

    class Blow:
        def vector_field(self, t, y, args):
            return y * y

    ys, status, _ = _simulate_fused(Blow(), None, jnp.ones(1), jnp.float64(0.0), jnp.float64(10.0), 10, 50,
                                    explicit_tableau(diffrax.Dopri8()), True)
    ys = np.asarray(ys)
    assert int(status) == fj.Status.NONFINITE
    assert np.isfinite(ys[0]).all() and np.isnan(ys[-1]).all()
    first_bad = int(np.argmax(~np.isfinite(ys[:, 0])))
    assert np.isnan(ys[first_bad:]).all()


def test_stable_key_identifies_models_and_refuses_functions():
    """The text that names a continuation map across processes: equal for equal models
    and options, different when an option differs, None for a user's function (its
    identity is not a text; such programs are traced every run)."""
    from floodjax.compilation_cache import stable_key

    ship = fj.FloodedShip()
    k30 = stable_key(map_system(ship, options=fj.IntegratorOptions(steps_per_period=30)).key)
    assert k30 is not None
    assert k30 == stable_key(map_system(fj.FloodedShip(), options=fj.IntegratorOptions(steps_per_period=30)).key)
    assert k30 != stable_key(map_system(ship, options=fj.IntegratorOptions(steps_per_period=40)).key)
    assert stable_key(map_system(_pdmap, n_state=1).key) is None
    assert stable_key(map_system(lambda u, p: u, n_state=1).key) is None


def test_exported_programs_are_reused_and_a_torn_file_is_rewritten(tmp_path):
    """compile_program keeps a traced program beside XLA's cache and a later call
    deserializes it (no tracing: the function's Python body does not run again); the
    results are exact (the same program). A torn file is ignored and rewritten; with the
    cache off nothing is written. Run in a fresh process (JAX's cache directory is
    process-wide)."""
    code = f"""
import os, glob, json
import jax, jax.numpy as jnp, numpy as np
import floodjax
from floodjax.compilation_cache import compile_program, enable_compilation_cache
runs = []
def make():  # a new function each time (JAX caches traces per function)
    def body(x, y):
        runs.append(1)
        return jnp.sin(x) * y + jnp.linalg.det(jnp.outer(x, x) + jnp.eye(3))
    return jax.jit(body)
spec = (jax.ShapeDtypeStruct((3,), jnp.float64), jax.ShapeDtypeStruct((), jnp.float64))
x, y = np.array([0.1, 0.2, 0.3]), np.float64(2.0)
c0 = compile_program(make(), spec, "test.body")  # cache off: plain compile
assert runs == [1]
enable_compilation_cache({str(tmp_path / "c")!r})
c1 = compile_program(make(), spec, "test.body")
files = glob.glob({str(tmp_path / "c" / "floodjax_exported" / "*")!r})
c2 = compile_program(make(), spec, "test.body")
n_after_reuse = len(runs)
open(files[0], "wb").write(b"torn")
c3 = compile_program(make(), spec, "test.body")
ok = open(files[0], "rb").read() != b"torn"
print(json.dumps(dict(files=len(files), runs=n_after_reuse, rewritten=ok, total=len(runs),
                      same=[float(np.max(np.abs(np.asarray(c(x, y)) - np.asarray(c0(x, y))))) for c in (c1, c2, c3)])))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout.strip().splitlines()[-1])
    assert r["files"] == 1 and r["runs"] == 2 and r["rewritten"] and r["total"] == 3
    assert r["same"] == [0.0, 0.0, 0.0]


def test_exported_programs_fall_back_without_the_serializer(tmp_path):
    """Without jax.export's serializer (its ``flatbuffers`` package missing: a fresh
    environment without floodjax's declared dependency, found by a fresh-clone CI run) or
    for a program jax.export cannot express, compile_program compiles the program as
    without a key: same result (exact: the same jitted function), nothing written, and the
    process stops trying after the first ImportError. Fresh process (the cache directory
    is process-wide)."""
    code = f"""
import glob, json
import jax, jax.numpy as jnp, numpy as np
import floodjax.compilation_cache as cc
from jax._src.export import _export
def no_serializer(self, *a, **k):
    raise ImportError("Please install 'flatbuffers' in order to use Exported serialization")
_export.Exported.serialize = no_serializer
cc.enable_compilation_cache({str(tmp_path / "c")!r})
f = jax.jit(lambda x: jnp.sin(x) * 2.0)
spec = (jax.ShapeDtypeStruct((3,), jnp.float64),)
c = cc.compile_program(f, spec, "test.fallback")
x = np.array([0.1, 0.2, 0.3])
print(json.dumps(dict(err=float(np.max(np.abs(np.asarray(c(x)) - np.asarray(f(x))))),
                      off=cc._EXPORT_UNAVAILABLE,
                      files=len(glob.glob({str(tmp_path / "c" / "floodjax_exported" / "*")!r})))))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout.strip().splitlines()[-1])
    assert r == {"err": 0.0, "off": True, "files": 0}


def test_default_tableau_copies_equal_diffrax():
    """floodjax's own copies of the Dopri8 and Dopri5 tableaux (used by the fused kernels of
    the default options and of the fixed-step decay fits, so that they run without
    importing diffrax) are diffrax's ``Dopri8`` and ``Dopri5`` tableaux bit for bit: every
    node, coefficient and weight compared with ``==`` (exact), and the error orders. A
    copy off by one rounding would change every default result."""
    import diffrax

    from floodjax.flow import DOPRI5_TABLEAU, DOPRI8_TABLEAU, explicit_tableau

    ref = explicit_tableau(diffrax.Dopri8())
    assert DOPRI8_TABLEAU == ref
    assert DOPRI5_TABLEAU == explicit_tableau(diffrax.Dopri5())
    assert fj.IntegratorOptions().tableau == ref
    assert fj.IntegratorOptions(solver=diffrax.Tsit5()).tableau == explicit_tableau(diffrax.Tsit5())


def test_integrator_options_defaults_resolve_to_diffrax_objects():
    """The default solver and adjoint are held as None and resolved on first read: a
    caller sees ``diffrax.Dopri8()`` and ``diffrax.ForwardMode()`` as before, options
    spelt with the explicit defaults equal (and hash like) the plain defaults (so they
    share compiled programs), ``replace`` keeps every field, and a solver or adjoint
    that is not a diffrax object is refused with ``TypeError`` naming it."""
    import diffrax
    import pytest

    d = fj.IntegratorOptions()
    assert isinstance(d.solver, diffrax.Dopri8) and isinstance(d.adjoint, diffrax.ForwardMode)
    e = fj.IntegratorOptions(solver=diffrax.Dopri8(), adjoint=diffrax.ForwardMode())
    assert d == e and hash(d) == hash(e) and d.forward_mode
    t = fj.IntegratorOptions(diffrax.Tsit5(), 1e-8, steps_per_period=20)
    assert isinstance(t.solver, diffrax.Tsit5) and t.rtol == 1e-8 and t.steps_per_period == 20
    r = t.replace(rtol=1e-9, adjoint=diffrax.RecursiveCheckpointAdjoint())
    assert isinstance(r.solver, diffrax.Tsit5) and r.rtol == 1e-9 and r.steps_per_period == 20
    assert isinstance(r.adjoint, diffrax.RecursiveCheckpointAdjoint) and not r.forward_mode
    assert r.replace(solver=None).solver == diffrax.Dopri8()
    with pytest.raises(TypeError, match="solver"):
        fj.IntegratorOptions(solver="rk4")
    with pytest.raises(TypeError, match="adjoint"):
        fj.IntegratorOptions(adjoint="forward")
    with pytest.raises(TypeError, match="no field"):
        d.replace(tolerance=1e-3)


def test_orbit_imports_neither_diffrax_nor_matplotlib_and_adaptive_runs_still_do(tmp_path):
    """``floodjax orbit --plot ''`` (fixed Dopri8 steps through the fused kernels) runs
    without importing diffrax, optimistix, lineax or matplotlib (about 0.9 s of a cached
    run); afterwards, in the same process, an adaptive ``simulate`` with the default
    options imports diffrax on demand and integrates x'' + x = 0 from (1, 0) to t = 2 to
    1e-8 of cos/sin (the solver runs at rtol = atol = 1e-10). Exact checks of
    ``sys.modules`` in the subprocess."""
    code = (
        "import sys, json\n"
        "from floodjax.cli import main\n"
        "rc = main(sys.argv[1:])\n"
        "mods = sorted({m.split('.')[0] for m in sys.modules} & {'diffrax', 'optimistix', 'lineax', 'matplotlib'})\n"
        "import numpy as np, floodjax as fj\n"
        "m = fj.Duffing()\n"
        "p = m.default_params().replace(delta=0.0, alpha=1.0, beta=0.0, gamma=0.0)\n"
        "tr = fj.simulate(m, p, np.array([1.0, 0.0]), t1=2.0, n_save=5)\n"
        "err = float(np.max(np.abs(np.asarray(tr.us) - np.stack([np.cos(tr.ts), -np.sin(tr.ts)], 1))))\n"
        "print(json.dumps({'rc': rc, 'mods': mods, 'status': int(tr.status), 'err': err,\n"
        "                  'diffrax_after': 'diffrax' in sys.modules}))\n"
    )
    env = dict(os.environ, FLOODJAX_CACHE_DIR=str(tmp_path / "cache"), MPLBACKEND="Agg")
    out = subprocess.run([sys.executable, "-c", code, "orbit", "--warmup", "20", "--json", "--plot", ""],
                         capture_output=True, text=True, timeout=300, env=env, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert res["rc"] == 0 and res["mods"] == []
    assert res["status"] == fj.Status.SUCCESS and res["err"] < 1e-8 and res["diffrax_after"]


def test_float64_array_equals_jnp_asarray_without_dispatching_programs():
    """``float64_array`` (the parameter converter and the commands' scalar arguments)
    gives exactly what ``jnp.asarray(x, dtype)`` gives — value, dtype, weak type,
    uncommitted placement — for Python and NumPy numbers and arrays, JAX arrays, bools
    and tracers, but puts a concrete number on the device without lowering a program
    (counted at ``pxla.lower_sharding_computation``: exact; shapes no other test uses, for
    which ``jnp.asarray`` lowers a conversion program)."""
    import jax
    from jax._src.interpreters import pxla

    from floodjax.models.base import float64_array

    cases = [(0.37, np.float64), (3, np.float64), (np.float32(1.5), np.float64), (np.arange(3), np.float64),
             (np.int64(7), np.int32), (True, np.float64), (jnp.arange(2.0), np.float64)]
    for x, dt in cases:
        a, b = float64_array(x, dt), jnp.asarray(x, dtype=dt)
        assert a.dtype == b.dtype and a.shape == b.shape and a.weak_type == b.weak_type
        assert a.committed == b.committed and np.array_equal(np.asarray(a), np.asarray(b))
    assert float(jax.jit(lambda t: float64_array(t) * 2)(1.25)) == 2.5
    lowered = []
    orig = pxla.lower_sharding_computation
    pxla.lower_sharding_computation = lambda *a, **k: lowered.append(1) or orig(*a, **k)
    try:
        float64_array(0.123456), float64_array(np.linspace(0, 1, 17)), float64_array(np.ones((3, 19)), np.int32)
    finally:
        pxla.lower_sharding_computation = orig
    assert lowered == []
