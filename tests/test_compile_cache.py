"""The persistent compilation cache of every command, and the steps-per-period hook
(issue 13: whole-command latency and the continuation integrator's accuracy choice)."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import floodjax as fj
from floodjax.compilation_cache import cache_disabled_by_environment, default_cache_dir, enable_compilation_cache


def test_default_cache_dir_precedence(monkeypatch, tmp_path):
    """FLOODJAX_CACHE_DIR wins, then $XDG_CACHE_HOME/floodjax/xla, then ~/.cache/floodjax/xla
    (the XDG convention for per-user caches); exact string comparisons."""
    monkeypatch.setenv("FLOODJAX_CACHE_DIR", str(tmp_path / "a"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "x"))
    assert default_cache_dir() == str(tmp_path / "a")
    monkeypatch.delenv("FLOODJAX_CACHE_DIR")
    assert default_cache_dir() == os.path.join(str(tmp_path / "x"), "floodjax", "xla")
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert default_cache_dir() == os.path.join(str(tmp_path / "home"), ".cache", "floodjax", "xla")
    for v, off in (("1", True), ("yes", True), ("TRUE", True), ("0", False), ("", False)):
        monkeypatch.setenv("FLOODJAX_NO_CACHE", v)
        assert cache_disabled_by_environment() is off


def test_enable_compilation_cache_rejects_bad_paths():
    """A path that is not a string or path-like is a TypeError naming `path`; an empty
    string a ValueError (before JAX's configuration is touched)."""
    with pytest.raises(TypeError, match="path"):
        enable_compilation_cache(3)
    with pytest.raises(ValueError, match="path"):
        enable_compilation_cache("")


def test_every_command_has_the_cache_flags():
    """Every subcommand accepts --cache-dir DIR and --no-cache (built without importing JAX:
    test_cli checks that)."""
    from floodjax.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert len(sub.choices) >= 10
    for name, p in sub.choices.items():
        opts = {s for a in p._actions for s in a.option_strings}
        assert {"--cache-dir", "--no-cache"} <= opts, name


def _cache_config(argv_tail, env_extra, tmp_path):
    """Parse `argv_tail` as the orbit command, apply the CLI's cache policy in a fresh
    process and report JAX's cache directory (nothing is compiled)."""
    code = (
        "import json, sys, floodjax.cli as c; a = c.build_parser().parse_args(sys.argv[1:]); c._use_cache(a); "
        "import jax; print(json.dumps([jax.config.jax_compilation_cache_dir, "
        "jax.config.jax_persistent_cache_min_compile_time_secs]))"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("FLOODJAX_NO_CACHE", "FLOODJAX_CACHE_DIR")}
    env.update(env_extra)
    out = subprocess.run([sys.executable, "-c", code, "orbit", *argv_tail], capture_output=True, text=True,
                         timeout=300, env=env)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_commands_turn_the_cache_on_and_flags_override(tmp_path):
    """The command line turns JAX's persistent cache on by default in FLOODJAX_CACHE_DIR;
    --cache-dir overrides it; --no-cache and FLOODJAX_NO_CACHE=1 leave it off (JAX's
    default: no directory). Exact comparisons of JAX's configuration."""
    env_dir = str(tmp_path / "env")
    flag_dir = str(tmp_path / "flag")
    d, t = _cache_config([], {"FLOODJAX_CACHE_DIR": env_dir}, tmp_path)
    assert d == env_dir and os.path.isdir(env_dir) and t == 0.0
    d, _ = _cache_config(["--cache-dir", flag_dir], {"FLOODJAX_CACHE_DIR": env_dir}, tmp_path)
    assert d == flag_dir and os.path.isdir(flag_dir)
    d, _ = _cache_config(["--no-cache"], {"FLOODJAX_CACHE_DIR": env_dir}, tmp_path)
    assert d is None
    d, _ = _cache_config([], {"FLOODJAX_CACHE_DIR": env_dir, "FLOODJAX_NO_CACHE": "1"}, tmp_path)
    assert d is None


def test_steps_per_period_hook_defaults_and_table():
    """The hook on AbstractFlowModel: None for a model without a table (Duffing: each path
    keeps its default); the flooded
    ship's table (continuation/system.py): 30 steps at Ω = 3.5 and 60 at Ω = 2 for the
    default accuracy 1e-9, more steps for a tighter accuracy, never fewer as Ω falls, even
    counts (the half-period map needs them); bad accuracy is a ValueError."""
    from floodjax.models.flooded_ship import ship_steps_per_period

    duff = fj.models.Duffing()
    assert duff.steps_per_period(duff.default_params()) is None  # the path's own default (60 for continuation)
    ship = fj.FloodedShip()
    p = fj.default_params()
    assert ship.steps_per_period(p.replace(Omega=3.5)) == 30
    assert ship.steps_per_period(p.replace(Omega=2.0)) == 60
    assert ship.steps_per_period(p.replace(Omega=3.5), accuracy=1e-11) == 60  # table: 40 -> 3.3e-11, 60 -> 1.1e-12
    assert ship.steps_per_period(p.replace(Omega=3.5), accuracy=1e-12) == 80  # table: 80 -> 1.0e-13
    assert ship.steps_per_period(p.replace(Omega=3.5), accuracy=1e-4) == 10  # table: 10 -> 1.2e-5
    assert ship.steps_per_period(p.replace(Omega=2.0), accuracy=1e-4) == 16  # table: 10 -> 4.6e-4, 16 -> 7.4e-6
    omegas = np.linspace(0.3, 8.0, 40)
    for acc in (1e-6, 1e-9, 1e-12, 1e-16):
        n = [ship_steps_per_period(w, acc) for w in omegas]
        assert all(a >= b for a, b in zip(n, n[1:])) and all(k % 2 == 0 and k >= 10 for k in n)
    for bad in (0.0, -1e-9, float("nan"), float("inf"), True):
        with pytest.raises(ValueError, match="accuracy"):
            ship.steps_per_period(p, accuracy=bad)
    with pytest.raises(ValueError, match="Omega"):
        ship_steps_per_period(0.0)


def test_hook_steps_meet_the_accuracy_at_omega_3_5():
    """Physics check of the table's choice: one forcing period of the flooded ship at
    Ω = 3.5, A0 = 1, A1 = 0.4 from a state on the attractor, with the hook's 30 steps
    against 1000 steps (converged to round-off for Dopri8): max-norm difference below the
    hook's accuracy 1e-9 (the table measured 4.2e-10; the margin covers other states)."""
    ship = fj.FloodedShip()
    p = fj.default_params(Omega=3.5, A0=1.0, A1=0.4)
    spp = ship.steps_per_period(p)
    assert spp == 30
    u = fj.poincare_map(ship, p, ship.rest_state(p), period=100,
                        options=fj.IntegratorOptions(steps_per_period=spp)).state
    a = fj.poincare_map(ship, p, u, options=fj.IntegratorOptions(steps_per_period=spp)).state
    b = fj.poincare_map(ship, p, u, options=fj.IntegratorOptions(steps_per_period=1000)).state
    assert np.all(np.isfinite(np.asarray(b)))
    assert float(np.max(np.abs(np.asarray(a) - np.asarray(b)))) < 1e-9


def test_continue_command_uses_the_hook():
    """`floodjax continue` without --steps-per-period asks the model: 30 steps for the
    README's branch at Ω = 3.5; with Ω itself continued over [2, 5] the lowest Ω decides
    (60); --steps-per-period overrides; non-Dopri8 solvers keep the engine default 60
    (the table is Dopri8's)."""
    from floodjax.cli import build_parser
    from floodjax.cli.commands.continue_cmd import continuation_integrator

    ship = fj.FloodedShip()
    p = fj.default_params(Omega=3.5, A0=1.0)
    parse = build_parser().parse_args
    a = parse(["continue", "--param", "A1", "--range", "0,0.8"])
    assert continuation_integrator(a, ship, p, {"A1": (0.0, 0.8)}).steps_per_period == 30
    assert continuation_integrator(a, ship, p, {"Omega": (2.0, 5.0), "A1": (0, 0.8)}).steps_per_period == 60
    a = parse(["continue", "--param", "A1", "--range", "0,0.8", "--steps-per-period", "80"])
    assert continuation_integrator(a, ship, p, {"A1": (0.0, 0.8)}).steps_per_period == 80
    a = parse(["continue", "--param", "A1", "--range", "0,0.8", "--solver", "tsit5"])
    assert continuation_integrator(a, ship, p, {"A1": (0.0, 0.8)}).steps_per_period == 60


def test_rolled_stages_give_the_same_map_and_jacobian():
    """IntegratorOptions(rolled=True) (the stage-looped Runge–Kutta kernels the orbit
    command and the continuation programs use) is the same arithmetic as the unrolled
    kernels up to the order of summation: the Poincaré map and its Jacobian agree to 1e-12
    (round-off accumulated over a forcing period) with adaptive steps (rtol 1e-10: the step
    sequences coincide) and with 30 fixed steps; `rolled` must be a bool."""
    ship = fj.FloodedShip()
    p = fj.default_params(Omega=3.5, A0=1.0, A1=0.3)
    u = np.array([0.2, 0.05, -0.1, 0.02])
    for base in (fj.IntegratorOptions(), fj.IntegratorOptions(steps_per_period=30)):
        a = fj.poincare_map(ship, p, u, options=base, jacobian=True)
        b = fj.poincare_map(ship, p, u, options=base.replace(rolled=True), jacobian=True)
        assert int(a.status) == int(b.status) == 0
        np.testing.assert_allclose(np.asarray(b.state), np.asarray(a.state), rtol=0, atol=1e-12)
        np.testing.assert_allclose(np.asarray(b.jacobian), np.asarray(a.jacobian), rtol=0, atol=1e-11)
    with pytest.raises(TypeError, match="rolled"):
        fj.IntegratorOptions(rolled=1)


#: G¹, G¹, H¹ of the period-1 branch at Ω = 3.5, A0 = 1 with the provisional coefficients,
#: from the engine before issue 13 (unrolled stages, 60 steps per period), which agree with
#: AUTO-07p on the same branch to about 1e-9 (issue 13)
PROVISIONAL_FIG12C = {"FOLD": (0.06985482553868158, 0.10086808414097545), "NEIMARK_SACKER": (0.44482053930400417,)}


@pytest.mark.slow
def test_readme_branch_with_the_hook_steps_keeps_the_bifurcation_values():
    """The README's `floodjax continue` branch (period 1, A1 in [0, 0.8], Ω = 3.5, A0 = 1)
    as the command now computes it — stage-looped programs, the hook's 30 steps per period
    — with the provisional preset: both folds and the Neimark–Sacker point located, within
    1e-8 of the values of the previous engine (the accuracy at which bifurcation values are
    compared; measured differences 1e-12 to 3e-10)."""
    from floodjax.continuation import continue_branch, iterate_map, map_system

    ship = fj.FloodedShip()
    p = fj.default_params(preset="provisional", A1=0.0, Omega=3.5, A0=1.0)
    spp = ship.steps_per_period(p)
    assert spp == 30
    system = map_system(ship, options=fj.IntegratorOptions(steps_per_period=spp))
    u0, _ = iterate_map(system, p, np.asarray(ship.rest_state(p)), 200)
    br = continue_branch(system, p, u0, "A1", bounds={"A1": (0.0, 0.8)}, period=1)
    found = {}
    for sp in br.special_points:
        assert sp.located, sp.describe()
        found.setdefault(sp.kind.name, []).append(sp.parameters["A1"])
    assert sorted(found) == ["FOLD", "NEIMARK_SACKER"]
    for kind, ref in PROVISIONAL_FIG12C.items():
        np.testing.assert_allclose(sorted(found[kind]), ref, rtol=0, atol=1e-8)
