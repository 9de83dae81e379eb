"""Bad input tried systematically (hypothesis) over the public entry points and the
command line.

Every example gives ONE argument a random but typed bad value (NaN, ±inf, zero,
negative, huge, a wrong type, a malformed or empty file, a wrong unit) and keeps the
others valid. The property: the call either fails with a clear error that names the
argument (``ValueError``/``TypeError``, which includes ``floodjax.io.FileFormatError``;
``FloodjaxError`` with ``throw=True``; on the command line exit code 2 and the option
named on stderr) or succeeds with a finite, status-carrying result (never a traceback,
never a silent non-finite number). Validation happens before compiling, so the default
run costs seconds.

``FLOODJAX_HYPOTHESIS=deep`` runs many more examples per test (and random seeds). The
counts of inputs tried, clear errors and successes are printed at the end of the module
(``pytest -s``) and written to the JSON file named by ``FLOODJAX_ROBUSTNESS_COUNTS``.
"""

import contextlib
import io
import json
import math
import os
import signal
from collections import Counter

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import floodjax as fj
from floodjax.status import FloodjaxError, Status

DEEP = os.environ.get("FLOODJAX_HYPOTHESIS", "") == "deep"
sweep = settings(max_examples=250 if DEEP else 20, deadline=None, derandomize=not DEEP, database=None,
                 suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                                        HealthCheck.filter_too_much])
COUNTS: dict = {}
#: seconds an example may run before it counts as "not rejected before computing"
GUARD_S = 60


@pytest.fixture(scope="module", autouse=True)
def report_counts():
    yield
    total = Counter()
    for c in COUNTS.values():
        total.update(c)
    lines = [f"{k:28s} tried {c['tried']:4d}  clear errors {c['error']:4d}  successes {c['success']:4d}"
             for k, c in sorted(COUNTS.items())]
    print("\nrobustness sweep:\n  " + "\n  ".join(lines) +
          f"\n  TOTAL tried {total['tried']}, clear errors {total['error']}, successes {total['success']}")
    out = os.environ.get("FLOODJAX_ROBUSTNESS_COUNTS")
    if out:
        with open(out, "w") as fh:
            json.dump({"per_entry": {k: dict(v) for k, v in COUNTS.items()}, "total": dict(total)}, fh, indent=1)


class _Guard(Exception):
    pass


@contextlib.contextmanager
def guard(what: str):
    """Fail an example that computes for more than GUARD_S s (bad input not rejected)."""
    def alarm(*_):
        raise _Guard(f"{what}: still running after {GUARD_S} s (bad input not rejected before computing?)")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(GUARD_S)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def check_call(entry: str, arg: str, fn, finite=None):
    """Run fn(); a clear error naming `arg` passes; a result passes when `finite(result)`
    (the arrays that must be finite where the status is a success) holds."""
    c = COUNTS.setdefault(entry, Counter())
    c["tried"] += 1
    try:
        with guard(f"{entry}({arg}=...)"):
            out = fn()
    except (ValueError, TypeError, FloodjaxError) as e:
        msg = str(e)
        assert arg in msg, f"{entry}: the error for a bad {arg!r} does not name it: {type(e).__name__}: {msg}"
        c["error"] += 1
        return None
    c["success"] += 1
    if finite is not None:
        ok, arrays = finite(out)
        for a in arrays:
            a = np.asarray(a)
            if ok is None:
                assert np.all(np.isfinite(a)), f"{entry}: a successful result holds non-finite numbers"
            else:
                okb = np.broadcast_to(np.asarray(ok).reshape(np.shape(ok) + (1,) * (a.ndim - np.ndim(ok))), a.shape)
                assert np.all(np.isfinite(a[okb])), f"{entry}: points with a success status hold non-finite numbers"
    return out


# ============================================================================ bad values
NONFINITE = st.sampled_from([math.nan, math.inf, -math.inf])
WRONG_TYPE = st.sampled_from(["abc", "1.0", [1.0, 2.0], {"a": 1}, b"\x00", 1 + 2j])
HUGE = st.sampled_from([1e300, -1e300, 1e20])


def bad_pos_int():
    return st.one_of(st.integers(max_value=0), st.floats(allow_nan=True).filter(lambda v: not float(v).is_integer()),
                     NONFINITE, WRONG_TYPE)


def bad_nonneg_int():
    return st.one_of(st.integers(max_value=-1), st.floats(allow_nan=True).filter(lambda v: not float(v).is_integer()),
                     NONFINITE, WRONG_TYPE)


def bad_pos_float():
    return st.one_of(st.floats(max_value=0.0), NONFINITE, WRONG_TYPE)


def bad_tolerance():
    return st.one_of(bad_pos_float(), st.floats(min_value=1.0, allow_infinity=False), HUGE)


def bad_time():
    return st.one_of(NONFINITE, WRONG_TYPE, HUGE)


def bad_state(n: int):
    return st.one_of(
        st.integers(0, 5).filter(lambda k: k != n).map(lambda k: np.zeros(k)),
        st.integers(0, n - 1).flatmap(lambda i: NONFINITE.map(lambda v: np.where(np.arange(n) == i, v, 0.1))),
        st.just(np.zeros((n, 2))),
        st.just("abc"),
    )


def bad_series():
    return st.one_of(
        st.just(np.array([])),
        st.integers(1, 8).map(lambda k: np.sin(np.arange(k, dtype=float))),  # too short
        st.just(np.ones(500)),  # constant
        st.just(np.zeros((50, 3))),
        NONFINITE.map(lambda v: np.where(np.arange(500) == 250, v, np.sin(0.3 * np.arange(500.0)))),
        st.just("abc"),
    )


# ============================================================================ flows and maps
SHIP = fj.FloodedShip()


@sweep
@given(data=st.data())
def test_simulate_bad_arguments(data):
    """simulate(): t1, n_periods, n_save, t0 and u0 given bad values."""
    arg = data.draw(st.sampled_from(["t1", "n_periods", "n_save", "t0", "u0"]))
    kw = {"n_periods": 2.0, "n_save": 11}
    bad = {"t1": bad_time(), "n_periods": st.one_of(bad_pos_float(), HUGE.filter(lambda v: v < 0)),
           "n_save": st.one_of(st.integers(max_value=1), WRONG_TYPE, NONFINITE), "t0": bad_time(),
           "u0": bad_state(4)}[arg]
    v = data.draw(bad)
    if arg == "t1":
        kw.pop("n_periods")
    kw[arg] = v
    check_call("simulate", arg, lambda: fj.simulate(SHIP, **kw),
               lambda r: (int(r.status) == Status.SUCCESS, [r.us] if int(r.status) == Status.SUCCESS else []))


@sweep
@given(data=st.data())
def test_poincare_and_periodic_orbit_bad_arguments(data):
    """poincare_map() and find_periodic_orbit(): period, t0, tolerances, budgets, states."""
    entry = data.draw(st.sampled_from(["poincare_map", "find_periodic_orbit"]))
    args = ["period", "t0", "u0"] if entry == "poincare_map" else ["period", "t0", "tol", "max_iter", "max_step",
                                                                     "n_warmup", "u_guess"]
    arg = data.draw(st.sampled_from(args))
    bad = {"period": bad_pos_int(), "t0": bad_time(), "u0": bad_state(4), "u_guess": bad_state(4),
           "tol": bad_tolerance().filter(lambda v: not (isinstance(v, float) and 1 <= v < 1e20)),
           "max_iter": bad_pos_int(), "max_step": bad_pos_float(), "n_warmup": bad_nonneg_int()}[arg]
    v = data.draw(bad)
    if entry == "poincare_map":
        kw = {"u0": np.array([0.1, 0.0, 0.0, 0.0])}
        kw[arg] = v
        check_call(entry, arg, lambda: fj.poincare_map(SHIP, **kw))
    else:
        kw = {"max_iter": 3, arg: v}
        check_call(entry, arg, lambda: fj.find_periodic_orbit(SHIP, **kw),
                   lambda r: (None, [r.state] if int(r.status) == Status.SUCCESS else []))


@sweep
@given(data=st.data())
def test_continuation_bad_arguments(data):
    """continue_branch() on the logistic map: parameter, bounds, period, direction, u0."""
    from floodjax.continuation import ContinuationOptions, continue_branch, map_system

    arg = data.draw(st.sampled_from(["parameter", "bounds", "period", "direction", "u0"]))
    bad = {
        "parameter": st.sampled_from(["zz", "", 3, None]),
        "bounds": st.one_of(NONFINITE.map(lambda v: {"r": (v, 3.0)}), st.just({"r": (3.0, 2.0)}),
                            st.just({"r": "abc"}), st.just({"zz": (1.0, 2.0)}), st.just("abc")),
        "period": bad_pos_int(),
        "direction": st.sampled_from(["sideways", 1, ""]),
        "u0": bad_state(1),
    }[arg]
    v = data.draw(bad)
    kw = dict(u0=np.array([0.5]), parameter="r", bounds={"r": (2.0, 2.5)}, options=ContinuationOptions(max_points=5))
    kw[arg] = v
    p = fj.Logistic().default_params().replace(r=2.2)
    name = {"parameter": "parameter", "bounds": "bound", "period": "period", "direction": "direction", "u0": "u0"}[arg]
    check_call("continue_branch", name,
               lambda: continue_branch(map_system(fj.Logistic()), p, kw.pop("u0"), kw.pop("parameter"), **kw),
               lambda b: (None, [b.values, b.states]))


OPTION_CLASSES = {
    "IntegratorOptions": ("floodjax.flow", "IntegratorOptions"),
    "LyapunovOptions": ("floodjax.lyapunov", "LyapunovOptions"),
    "MapLyapunovOptions": ("floodjax.lyapunov", "MapLyapunovOptions"),
    "ContinuationOptions": ("floodjax.continuation", "ContinuationOptions"),
    "SweepOptions": ("floodjax.sweep", "SweepOptions"),
    "FitOptions": ("floodjax.rbf", "FitOptions"),
    "RefineOptions": ("floodjax.rbf", "RefineOptions"),
    "DecayFitOptions": ("floodjax.fitting", "DecayFitOptions"),
    "LevenbergMarquardtOptions": ("floodjax.solvers", "LevenbergMarquardtOptions"),
}


def _numeric_fields(cls):
    import dataclasses

    base = cls()
    return [f.name for f in dataclasses.fields(cls)
            if isinstance(getattr(base, f.name), (int, float)) and not isinstance(getattr(base, f.name), bool)]


@sweep
@given(data=st.data())
def test_option_objects_reject_nonfinite_and_wrongly_typed_fields(data):
    """Every numeric field of every options class: NaN, ±inf (where no documented 'no
    limit' meaning) and wrong types are refused on construction, naming the field."""
    import importlib

    name = data.draw(st.sampled_from(sorted(OPTION_CLASSES)))
    mod, attr = OPTION_CLASSES[name]
    cls = getattr(importlib.import_module(mod), attr)
    field = data.draw(st.sampled_from(_numeric_fields(cls)))
    no_limit = {"max_abs_state", "max_rel_se", "max_collinearity", "max_norm"}  # inf = "no limit"
    bad = st.one_of(st.just(math.nan), WRONG_TYPE) if field in no_limit else st.one_of(NONFINITE, WRONG_TYPE)
    v = data.draw(bad)
    c = COUNTS.setdefault("options classes", Counter())
    c["tried"] += 1
    with pytest.raises((ValueError, TypeError)) as e:
        cls(**{field: v})
    assert field in str(e.value), f"{name}({field}={v!r}): {e.value}"
    c["error"] += 1


@sweep
@given(data=st.data())
def test_lyapunov_spectrum_and_scan_bad_arguments(data):
    """lyapunov_spectrum() (u0) and parameter_scan() (axes, points, chunk_size, u0,
    quantity) with bad values, on the Hénon map and the flooded ship."""
    from floodjax.lyapunov import LyapunovOptions
    from floodjax.scan import parameter_scan

    entry = data.draw(st.sampled_from(["lyapunov_spectrum", "parameter_scan"]))
    if entry == "lyapunov_spectrum":
        v = data.draw(bad_state(4))
        check_call(entry, "u0", lambda: fj.lyapunov_spectrum(SHIP, u0=v, options=LyapunovOptions(n_average=5)))
        return
    arg = data.draw(st.sampled_from(["x", "points", "chunk_size", "u0", "quantity"]))
    bad = {
        "x": st.one_of(NONFINITE.map(lambda v: ("a", [1.0, v])), st.just(("zz", [1.0])), st.just(("a", [])),
                       st.just(("b", [0.3]))),
        "points": st.one_of(st.just({}), st.just({"a": [1.0, 1.1], "b": [0.3]}), st.just({"zz": [1.0]}),
                            NONFINITE.map(lambda v: {"a": [v]}), st.just("abc")),
        "chunk_size": bad_pos_int(),
        "u0": bad_state(2),
        "quantity": st.sampled_from(["nope", 3, ""]),
    }[arg]
    v = data.draw(bad)
    kw = dict(x=("a", [1.0, 1.2]), y=("b", [0.3]), u0=[0.1, 0.1], quantity="lambda1", progress=False)
    kw[arg] = v
    name = {"x": "a" if arg == "x" else "x", "points": "points", "chunk_size": "chunk_size", "u0": "u0",
            "quantity": "quantity"}[arg]
    if arg == "x":
        name = "axis 'a'" if isinstance(v, tuple) and len(v[1]) == 0 else ("'zz'" if v[0] == "zz" else
                                                                        "two grid axes" if v[0] == "b" else "'a'")
    if arg == "points":
        name = "'zz'" if isinstance(v, dict) and "zz" in v else ("'a'" if isinstance(v, dict) and len(v) == 1
                                                                 else "points")
    check_call("parameter_scan", name, lambda: parameter_scan(fj.Henon(), **kw),
               lambda r: (r.status == Status.SUCCESS, list(r.values.values())))


# ============================================================================ data analyses
@sweep
@given(data=st.data())
def test_timeseries_and_rbf_bad_arguments(data):
    """correlation_sum, data_lyapunov_spectrum, suggest_lag and fit_rbf with bad series
    and bad integer settings."""
    from floodjax.rbf import fit_rbf
    from floodjax.timeseries import correlation_sum, data_lyapunov_spectrum, suggest_lag

    good = np.sin(0.37 * np.arange(600.0)) + 0.3 * np.sin(1.3 * np.arange(600.0))
    entry = data.draw(st.sampled_from(["correlation_sum", "data_lyapunov_spectrum", "suggest_lag", "fit_rbf"]))
    args = {"correlation_sum": ["x", "lag", "theiler", "dims"], "data_lyapunov_spectrum": ["x", "dim", "lag",
            "neighbours", "evolution_step"], "suggest_lag": ["x", "max_lag", "dt"], "fit_rbf": ["x", "dim", "lag"]}
    arg = data.draw(st.sampled_from(args[entry]))
    bad = {"x": bad_series(), "lag": bad_pos_int(), "dim": bad_pos_int(), "neighbours": bad_pos_int(),
           "evolution_step": bad_pos_int(), "max_lag": bad_pos_int(), "dt": bad_pos_float(),
           "theiler": bad_nonneg_int(), "dims": st.sampled_from([[], [0], [1, -2], "abc", [1.5]])}[arg]
    v = data.draw(bad)
    if entry == "correlation_sum":
        kw = dict(x=good, dims=[1, 2], lag=2)
        kw[arg] = v
        fn = lambda: correlation_sum(kw.pop("x"), **kw)  # noqa: E731
    elif entry == "data_lyapunov_spectrum":
        kw = dict(x=good, dim=2, lag=2)
        kw[arg] = v
        fn = lambda: data_lyapunov_spectrum(kw.pop("x"), **kw)  # noqa: E731
    elif entry == "suggest_lag":
        kw = dict(x=good)
        kw[arg] = v
        fn = lambda: suggest_lag(kw.pop("x"), **kw)  # noqa: E731
    else:
        from floodjax.rbf import FitOptions

        kw = dict(x=good, dim=2, lag=2)
        kw[arg] = v
        fn = lambda: fit_rbf(kw.pop("x"), kw.pop("dim"), kw.pop("lag"), options=FitOptions(n_centres=8, n_train=200,  # noqa: E731
                                                                                       refine=None))
    check_call(entry, arg, fn)


def _decay(n=2000, dt=0.01):
    t = np.arange(n) * dt
    return t, 0.2 * np.exp(-0.05 * t) * np.cos(2.0 * t)


@sweep
@given(data=st.data())
def test_decay_bad_arguments(data):
    """decay_record (arrays, units, jitter) and analyse_decay (release, skip, window,
    orders) with bad values; analyse_decay's successes hold finite coefficients."""
    from floodjax.fitting import analyse_decay, decay_record

    t, phi = _decay()
    entry = data.draw(st.sampled_from(["decay_record", "analyse_decay"]))
    if entry == "decay_record":
        arg = data.draw(st.sampled_from(["t", "phi", "units", "time_units", "max_jitter"]))
        bad = {"t": st.one_of(st.just(t[::-1].copy()), st.just(t[:-5]), NONFINITE.map(lambda v: np.where(
                   np.arange(t.size) == 7, v, t)), st.just(np.array([]))),
               "phi": st.one_of(NONFINITE.map(lambda v: np.where(np.arange(phi.size) == 9, v, phi)), st.just(phi[:3]),
                                st.just("abc")),
               "units": st.sampled_from(["furlong", "", "DEG?", 3]), "time_units": st.sampled_from(["fortnight", 1]),
               "max_jitter": st.one_of(bad_pos_float(), HUGE.filter(lambda v: v < 0))}[arg]
        v = data.draw(bad)
        kw = {"t": t, "phi": phi, arg: v}
        check_call(entry, arg, lambda: decay_record(kw.pop("t"), kw.pop("phi"), **kw))
        return
    rec = decay_record(t, phi)
    arg = data.draw(st.sampled_from(["release", "skip_half_cycles", "t_end", "phi_min_deg", "phi_max_deg",
                                     "extinction_order", "drift_order"]))
    bad = {"release": bad_time(), "t_end": bad_time(), "skip_half_cycles": st.one_of(st.integers(max_value=-1),
           st.sampled_from(["sometimes", 1.5, math.nan])), "phi_min_deg": st.one_of(NONFINITE, WRONG_TYPE,
           st.floats(max_value=0.0)), "phi_max_deg": st.one_of(NONFINITE, WRONG_TYPE, st.floats(max_value=0.0)),
           "extinction_order": st.sampled_from([0, 4, -1, 2.5, "2"]),
           "drift_order": st.sampled_from([-1, 7, 1.5, "1"])}[arg]
    v = data.draw(bad)
    check_call(entry, arg, lambda: analyse_decay(rec, **{arg: v}))


# ============================================================================ files
FILE_CONTENT = st.one_of(
    st.binary(max_size=300),
    st.text(max_size=300).map(str.encode),
    st.sampled_from([b"", b"time,phi\n", b"time,phi\n0,nan\n0.1,1\n", b"a b c\n1 2\n", b"\xef\xbb\xbf\n\n",
                     b"time,phi\n0,1\n0,2\n0,3\n", b"PK\x03\x04garbage", b"\x93NUMPY\x01\x00"]),
)


@sweep
@given(content=FILE_CONTENT, kind=st.sampled_from(["series.csv", "series.npy", "decay.csv", "scan.npz",
                                                   "branch.npz", "network"]))
def test_malformed_files_are_named(tmp_path_factory, content, kind):
    """Random bytes, random text and classic malformed files (empty, header only, NaN,
    repeated times, a zip or .npy header followed by garbage) as a record, a decay
    record, a scan result, a branch file and a network: a clear error naming the file."""
    from floodjax.continuation import load_result
    from floodjax.fitting import read_decay_record
    from floodjax.rbf import load_network
    from floodjax.scan import load_scan
    from floodjax.timeseries import read_series

    d = tmp_path_factory.mktemp("bad")
    name = kind if kind != "network" else "net.eqx"
    p = d / name
    p.write_bytes(content)
    if kind == "network":
        (d / "net.eqx.json").write_bytes(content)
    fn = {"series.csv": lambda: read_series(p, dt=0.1), "series.npy": lambda: read_series(p, dt=0.1),
          "decay.csv": lambda: read_decay_record(p), "scan.npz": lambda: load_scan(p),
          "branch.npz": lambda: load_result(p), "network": lambda: load_network(p)}[kind]
    check_call(f"file:{kind.split('.')[0]}", str(p if kind != "network" else d / "net.eqx"), fn,
               lambda r: (None, []))


# ============================================================================ command line
CLI_BASE = {
    "orbit": ["orbit", "--plot", ""],
    "simulate": ["simulate", "--plot", ""],
    "lyapunov": ["lyapunov"],
    "scan": ["scan", "--plot", "", "--quiet"],
    "continue": ["continue", "--param", "A1", "--range", "0.01,0.3", "--out", "", "--plot", ""],
    "curves": ["curves", "--x-range", "3,4", "--y-range", "0.01,0.3", "--seed", "3.5", "--out", "", "--plot", ""],
    "equilibrium": ["equilibrium"],
    "analyze": ["analyze", "{rec}", "--quiet"],
    "rbf": ["rbf", "{rec}", "--quiet"],
    "fit-decay": ["fit-decay", "{decay}", "--units", "rad", "--quiet", "--bootstrap", "0", "--multistart", "0"],
}
INT1, INT0, POS, FIN, TOL, TIME = "int>=1", "int>=0", "float>0", "finite", "tol", "time"
CLI_OPTIONS = {
    "orbit": {"--period": INT1, "--t0": TIME, "--tol": POS, "--max-iter": INT1, "--rtol": TOL, "--atol": TOL,
              "--steps-per-period": INT1, "--warmup": INT0},
    "simulate": {"--periods": POS, "--t1": FIN, "--n-save": "int>=2", "--rtol": TOL, "--atol": TOL,
                 "--steps-per-period": INT1},
    "lyapunov": {"--transient": INT0, "--average": INT1, "--align": INT0, "--steps-per-period": INT1,
                 "--n-exponents": INT1, "--t0": TIME},
    "scan": {"--chunk-size": INT1, "--transient": INT0, "--average": INT1, "--steps-per-period": INT1, "--t0": TIME,
             "--x": "axis", "--y": "axis", "--wait": "wait"},
    "continue": {"--period": INT1, "--warmup": INT0, "--ds": POS, "--ds-max": POS, "--max-points": INT1,
                 "--range": "range", "--start": FIN},
    "curves": {"--max-period": INT1, "--warmup": INT0, "--max-points": INT1, "--x-range": "range",
               "--y-range": "range", "--seed": FIN, "--y-start": FIN},
    "analyze": {"--dt": POS, "--max-samples": "int>=16", "--dim": INT1, "--lag": INT1, "--neighbours": INT1,
                "--evolution-step": INT1, "--theiler": INT0, "--dims-max": INT1, "--judd-dims": "intlist",
                "--judd-order": "order"},
    "rbf": {"--dt": POS, "--dim": INT1, "--lag": INT1, "--horizon": INT1, "--centres": INT1, "--train": INT1,
            "--validation": INT1, "--stride": INT1, "--start": INT0, "--smoothing": "float>=0", "--width": POS,
            "--refine-steps": INT1, "--learning-rate": POS, "--patience": INT1, "--free-run": INT1,
            "--rrmse-steps": INT1, "--rrmse-starts": INT1, "--level": POS, "--neighbours": INT1,
            "--transient": INT0, "--average": INT1},
    "fit-decay": {"--max-jitter": POS, "--release": FIN, "--t-end": FIN, "--phi-min": POS, "--phi-max": POS,
                  "--n-sub": INT1, "--multistart": INT0, "--bootstrap": INT0, "--amplitudes": "float>=0",
                  "--units": "choice", "--time-units": "choice", "--extinction-order": "choice"},
    "equilibrium": {"--set": "assignment", "--params": "toml"},
}
BAD_TEXT = {
    INT1: st.sampled_from(["0", "-1", "nan", "inf", "-inf", "1.5", "abc", "1e300", ""]),
    INT0: st.sampled_from(["-1", "nan", "inf", "1.5", "abc", "1e300", ""]),
    "int>=2": st.sampled_from(["1", "0", "-1", "nan", "abc", "1e300"]),
    "int>=16": st.sampled_from(["15", "0", "-1", "nan", "abc"]),
    POS: st.sampled_from(["0", "-1", "-1e300", "nan", "inf", "-inf", "abc"]),
    FIN: st.sampled_from(["nan", "inf", "-inf", "abc"]),
    "float>=0": st.sampled_from(["-1", "nan", "inf", "abc"]),
    TOL: st.sampled_from(["0", "-1", "nan", "inf", "1", "1e300", "abc"]),
    TIME: st.sampled_from(["nan", "inf", "-inf", "1e300", "abc"]),
    "axis": st.sampled_from(["a:1:2", "Omega:nan:4:3", "Omega:2:4:0", "Omega:2:4:1.5", "zz:1:2:3", "Omega:2:inf:3",
                             "", "Omega:2:4:-3"]),
    "wait": st.sampled_from(["-1", "nan", "abc", ""]),
    "range": st.sampled_from(["nan,1", "1", "1,inf", "abc,1", "", "1,2,3"]),
    "intlist": st.sampled_from(["a,b", "0", "-1,3", "1.5", "nan"]),
    "order": st.sampled_from(["-1", "5", "nan", "abc"]),
    "choice": st.sampled_from(["furlong", "", "0", "4"]),
    "assignment": st.sampled_from(["A1", "A1=nan", "A1=inf", "A1=abc", "zz=1", "A1_deg=3", "Omega=0", "Omega=-1",
                                   "rho=-1", "=1", "A1=1e400"]),
    "toml": st.sampled_from(["{missing}", "{bad_toml}", "{bad_table}", "{bad_value}"]),
}


@pytest.fixture(scope="module")
def cli_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    t = np.arange(0, 100, 0.05)
    x = np.sin(2.1 * t) + 0.3 * np.sin(0.7 * t)
    rec = d / "rec.csv"
    np.savetxt(rec, np.column_stack([t, x]), delimiter=",", header="time,phi", comments="")
    (d / "bad.toml").write_text("[params\nA1 = ")
    (d / "table.toml").write_text("params = 3\n")
    (d / "value.toml").write_text("[params]\nA1 = 'abc'\n")
    decay = os.path.join(os.path.dirname(__file__), "data", "roll_decay_kvlcc2", "model_test_21337.csv")
    return {"rec": str(rec), "decay": decay, "missing": str(d / "missing.toml"), "bad_toml": str(d / "bad.toml"),
            "bad_table": str(d / "table.toml"), "bad_value": str(d / "value.toml"), "dir": d}


def run_cli(argv):
    """(exit code, stderr) of floodjax.cli.main(argv), in-process."""
    from floodjax.cli import main

    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        try:
            rc = main(argv)
        except SystemExit as e:  # argparse
            rc = e.code
    return rc, err.getvalue()


@sweep
@given(data=st.data())
def test_command_line_bad_option_values(data, cli_files, tmp_path_factory):
    """Every command, every numeric option, typed bad values (NaN, ±inf, zero, negative,
    huge, non-numbers, malformed axes/ranges/lists, unknown choices, bad --set and TOML
    files): exit code 2 and the option named on stderr, no traceback, nothing computed."""
    cmd = data.draw(st.sampled_from(sorted(CLI_OPTIONS)))
    opt = data.draw(st.sampled_from(sorted(CLI_OPTIONS[cmd])))
    kind = CLI_OPTIONS[cmd][opt]
    value = data.draw(BAD_TEXT[kind]).format(**cli_files)
    base = [a.format(**cli_files) for a in CLI_BASE[cmd]]
    if cmd == "scan":
        base += ["--out", str(tmp_path_factory.mktemp("scan"))]
    if cmd == "fit-decay" and opt == "--extinction-order":
        value = data.draw(st.sampled_from(["0", "4", "x"]))
    argv = base + [f"{opt}={value}"]
    c = COUNTS.setdefault(f"cli {cmd}", Counter())
    c["tried"] += 1
    with guard(" ".join(argv)):
        rc, err = run_cli(argv)
    assert "Traceback" not in err, err
    bare = opt.lstrip("-")
    names = {opt} if len(bare) <= 1 else {opt, bare, bare.replace("-", "_")}  # "x" would match any message
    if kind == "assignment":
        names |= {value.partition("=")[0].replace("_deg", ""), "NAME=VALUE", "--set"}
    if kind == "toml":
        names |= {"--params"}
    assert rc == 2, f"{argv}: exit code {rc}, stderr: {err[-500:]}"
    assert any(n and n in err for n in names), f"{argv}: the message does not name {opt}: {err[-500:]}"
    c["error"] += 1


# ============================================================================ edge values
@sweep
@given(u=st.lists(st.floats(-1e3, 1e3), min_size=4, max_size=4),
       ab=st.tuples(st.floats(-2.0, 3.0), st.floats(-1.5, 1.5)))
def test_extreme_but_legal_values_give_finite_or_failed_status(u, ab):
    """Legal but extreme input: flooded-ship states up to 1000 rad (rad/s) simulated for
    two periods (fixed steps), Hénon fixed points at (a, b) far outside the usual window. Each result
    is either a success with finite numbers or carries a failure status (never a
    silent NaN); nothing raises. One compilation per entry (values passed as arrays)."""
    opts = fj.IntegratorOptions(steps_per_period=50)  # fixed steps: a bounded cost per example
    r = check_call("simulate (extreme u0)", "u0", lambda: fj.simulate(SHIP, u0=np.asarray(u), n_periods=2.0,
                                                                       n_save=5, options=opts),
                   lambda r: (int(r.status) == Status.SUCCESS, [r.us] if int(r.status) == Status.SUCCESS else []))
    assert r is not None
    import jax.numpy as jnp

    p = fj.Henon().default_params().replace(a=jnp.asarray(ab[0]), b=jnp.asarray(ab[1]))
    o = check_call("find_periodic_orbit (Hénon a, b)", "a", lambda: fj.find_periodic_orbit(
        fj.Henon(), p, np.array([0.1, 0.1]), max_iter=20), lambda o: (None, [o.state, o.multipliers]
                                                                       if int(o.status) == Status.SUCCESS else []))
    assert o is not None
