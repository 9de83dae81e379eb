"""`floodjax reproduce`: the comparison rows, the job registry, the input hash, resumability
and the report (issue 14)."""

import dataclasses
import json

import pytest

from floodjax.io import read_json
from floodjax.reproduce import JOBS, PRESETS, Comparison, Verdict, input_hash, job_inputs, reproduce, select_jobs
from floodjax.reproduce.runner import RESULT_FORMAT, SUMMARY_FORMAT


# --------------------------------------------------------------------------- comparisons


def test_comparison_difference_and_verdict():
    """Exact arithmetic: the difference is floodjax − paper, the verdict compares it with the
    tolerance (inclusive); a range counts 0 inside and the signed distance outside."""
    c = Comparison("G1", 0.03, 0.0458, "s⁻²", tolerance=0.01)
    assert c.difference == pytest.approx(0.0158, abs=1e-15) and c.verdict == Verdict.DIFFERS
    assert Comparison("H1", 0.37, 0.3714, tolerance=0.01).verdict == Verdict.AGREES
    assert Comparison("edge", 1.0, 1.5, tolerance=0.5).verdict == Verdict.AGREES
    r = Comparison("D2", (2.24, 2.27), 2.25, tolerance=0.0)
    assert r.difference == 0.0 and r.verdict == Verdict.AGREES
    assert Comparison("D2", (2.24, 2.27), 2.30, tolerance=0.01).difference == pytest.approx(0.03)
    assert Comparison("D2", (2.24, 2.27), 2.00, tolerance=0.01).difference == pytest.approx(-0.24)
    assert Comparison("x", 1.0, None, tolerance=0.1).verdict == Verdict.MISSING
    assert Comparison("x", 1.0, float("nan"), tolerance=0.1).verdict == Verdict.MISSING
    assert Comparison("λ1", 0.0118, 0.02, synthetic=True).verdict == Verdict.SYNTHETIC
    assert Comparison("chaos", "chaotic", "λ1 = 0.1", agrees=True).verdict == Verdict.QUALITATIVE_YES
    assert Comparison("chaos", "chaotic", "λ1 = -0.1", agrees=False).verdict == Verdict.QUALITATIVE_NO
    assert Comparison("depth", "not stated", "0.05").verdict == Verdict.INFO
    d = c.to_dict()
    assert d["verdict"] == "differs" and d["paper"] == 0.03 and json.dumps(d)


def test_comparison_bad_input():
    """A numeric row without a tolerance, a negative tolerance and a malformed range are
    rejected at construction, naming the problem."""
    with pytest.raises(ValueError, match="needs a tolerance"):
        Comparison("G1", 0.03, 0.04)
    with pytest.raises(ValueError, match="tolerance must be >= 0"):
        Comparison("G1", 0.03, 0.04, tolerance=-1)
    with pytest.raises(ValueError, match="range must be"):
        Comparison("D2", (1.0, 2.0, 3.0), 1.5, tolerance=0.1)
    with pytest.raises(TypeError, match="quantity"):
        Comparison("", 1.0, 1.0, tolerance=0.1)


# --------------------------------------------------------------------------- registry


def test_registry_covers_the_paper_and_matches_the_cli():
    """Every figure the issue lists has a job (Figs 1–7, 9, 10–14 and the heels); the command
    line's JAX-free lists of ids and presets agree with the registry's; Figs 1–7 are marked
    synthetic and no other job is."""
    from floodjax.cli.commands import reproduce as cmd
    from floodjax.models.flooded_ship import PRESETS as MODEL_PRESETS

    assert tuple(JOBS) == cmd.JOB_IDS
    assert PRESETS == cmd.PRESETS == tuple(MODEL_PRESETS)
    assert {j.id for j in JOBS.values() if j.synthetic} == {f"fig{i}" for i in range(1, 8)}
    for j in JOBS.values():
        assert j.caption and j.title and set(j.quick) == set(j.full)
    assert [j.id for j in select_jobs("fig12, fig3")] == ["fig3", "fig12ab", "fig12c"]
    assert [j.id for j in select_jobs(["sec2"])] == [f"fig{i}" for i in range(1, 8)]
    with pytest.raises(ValueError, match="unknown figure 'fig8'"):
        select_jobs("fig8")


def test_input_hash():
    """The hash is a pure function of the inputs: stable across calls; changed by the
    preset (model jobs only: the synthetic record is the provisional ship in any preset), by
    the mode, by one parameter value and by the job version; not by anything else."""
    heel, fig1 = JOBS["heel"], JOBS["fig1"]
    h = input_hash(heel, preset="calibrated", quick=True)
    assert h == input_hash(heel, preset="calibrated", quick=True) and len(h) == 64
    assert h != input_hash(heel, preset="provisional", quick=True)
    assert input_hash(fig1, preset="calibrated", quick=True) == input_hash(fig1, preset="provisional", quick=True)
    assert input_hash(fig1, preset="calibrated", quick=True) != input_hash(fig1, preset="calibrated", quick=False)
    base = heel.parameters

    def nudged(preset):
        return {k: p.replace(nu_phi=0.051) for k, p in base(preset).items()}

    assert input_hash(dataclasses.replace(heel, parameters=nudged), preset="calibrated", quick=True) != h
    assert input_hash(dataclasses.replace(heel, version=heel.version + 1), preset="calibrated", quick=True) != h
    inp = job_inputs(heel, preset="calibrated", quick=True)
    assert inp["parameters"]["A0 = 0.5"]["A0"] == 0.5 and inp["floodjax"]


# --------------------------------------------------------------------------- runs


@pytest.fixture(scope="module")
def first_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    res = reproduce(out, quick=True, only="heel,fig9", progress=None)
    return out, res


def test_quick_run_writes_the_report(first_run):
    """A quick run of the heels and Fig. 9: both jobs succeed; index.md and index.html show
    the paper's 15.4°, 18.5°, 20.6° beside floodjax's values (static_equilibria; γ2, γ4 are
    derived from these angles, so agreement within the paper's one printed decimal, 0.1°, is
    the check of the whole chain) with the figures as relative links; every JSON file reads
    back with its format and its rows carry known verdicts."""
    out, res = first_run
    assert res.failed == [] and sorted(res.ran) == ["fig9", "heel"]
    md = (out / "index.md").read_text()
    page = (out / "index.html").read_text()
    for paper, a0 in ((15.4, 0.0), (18.5, 0.5), (20.6, 1.0)):
        line = next(ln for ln in md.splitlines() if ln.startswith(f"| still-water heel φ0 at A0 = {a0} |"))
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert float(cells[1]) == paper and abs(float(cells[2]) - paper) <= 0.1 and cells[6] == "agrees"
    assert "](fig9/fig9.png)" in md and "src='fig9/fig9.png'" in page and "<table>" in page
    assert "(calibrated)" in md and "(derived)" in md and "(paper)" in md  # coefficient sources
    summary = read_json(out / "summary.json", format=SUMMARY_FORMAT)
    assert summary["failed"] == [] and summary["verdicts"]["agrees"] >= 7
    known = {v.value for v in Verdict}
    for jid in ("heel", "fig9"):
        rec = read_json(out / jid / "result.json", format=RESULT_FORMAT)
        assert rec["status"] == "ok" and rec["input_hash"] == input_hash(JOBS[jid], preset="calibrated", quick=True)
        assert rec["comparisons"] and all(c["verdict"] in known for c in rec["comparisons"])
        assert (out / jid / rec["files"]["figure"]).stat().st_size > 5000
    fig9 = read_json(out / "fig9" / "result.json")
    rows = {c["quantity"]: c for c in fig9["comparisons"]}
    # both potentials have their heeled minimum at the paper's 15.4° with a level water
    # surface (χ = φ, eq. 3.10): BFGS to 1e-12, checked to the printed 0.1°
    for key in ("P0", "P1"):
        assert rows[f"{key}: heeled minimum φ"]["verdict"] == "agrees"
        assert abs(rows[f"{key}: water surface horizontal at the minimum (χ − φ)"]["floodjax"]) < 1e-3


def test_second_run_skips_and_a_changed_parameter_reruns_only_that_job(first_run):
    """Resumability: the same command again computes nothing (every job reused, the report
    rewritten with the same verdicts); a heel job with one parameter changed (ν_φ, which
    does not move the heels) reruns, Fig. 9 is reused; a damaged result.json is recomputed."""
    out, res = first_run
    again = reproduce(out, quick=True, only="heel,fig9", progress=None)
    assert again.ran == [] and sorted(again.skipped) == ["fig9", "heel"]
    assert again.to_dict()["verdicts"] == res.to_dict()["verdicts"]
    heel = JOBS["heel"]
    nudged = dataclasses.replace(heel, parameters=lambda preset: {k: p.replace(nu_phi=0.051)
                                                                  for k, p in heel.parameters(preset).items()})
    third = reproduce(out, quick=True, progress=None, jobs=[nudged, JOBS["fig9"]])
    assert third.ran == ["heel"] and third.skipped == ["fig9"]
    (out / "heel" / "result.json").write_text('{"format": "floodjax.reproduce.job", "sta')  # torn write
    fourth = reproduce(out, quick=True, only="heel", progress=None)
    assert fourth.ran == ["heel"]


def test_cli_json_and_errors(first_run, capsys):
    """`floodjax reproduce --json` prints the summary on stdout (progress stays on stderr);
    an unknown figure id is a clear error (exit code 2) before anything is computed."""
    from floodjax.cli import main

    out, _ = first_run
    rc = main(["reproduce", "--out", str(out), "--quick", "--only", "heel", "--json"])
    cap = capsys.readouterr()
    d = json.loads(cap.out)
    assert rc == 0 and d["format"] == SUMMARY_FORMAT and d["skipped"][:1] == ["heel"]
    assert "heel: unchanged" in cap.err and "left" in cap.err
    rc = main(["reproduce", "--out", str(out), "--only", "fig8"])
    assert rc == 2 and "unknown figure 'fig8'" in capsys.readouterr().err


def test_failed_job_is_reported_and_retried(tmp_path):
    """A job that raises is recorded as failed (its error in the report), the others still
    run, and the next run retries it."""
    heel = JOBS["heel"]

    def broken(ctx):
        raise RuntimeError("deliberate failure")

    bad = dataclasses.replace(heel, id="broken", compute=broken)
    res = reproduce(tmp_path, quick=True, progress=None, jobs=[bad, heel])
    assert res.failed == ["broken"] and "heel" in res.ran
    assert "deliberate failure" in (tmp_path / "index.md").read_text()
    assert reproduce(tmp_path, quick=True, progress=None, jobs=[bad, heel]).ran == ["broken"]


def test_bad_arguments():
    """An unknown preset or a non-bool `quick` raises before anything runs."""
    with pytest.raises(ValueError, match="preset must be one of"):
        reproduce("unused", preset="tank")
    with pytest.raises(TypeError, match="quick must be a bool"):
        reproduce("unused", quick=1)


def test_section2_rbf_jobs_run_in_quick_mode(tmp_path):
    """Figs 5-7 (the RBF network on the synthetic record) run end to end in quick mode and
    report their rows as synthetic: a guard on the seam between the reproduce jobs and the
    RBF and time-series APIs (a renamed record attribute once failed all three)."""
    from floodjax.reproduce import reproduce

    res = reproduce(tmp_path, quick=True, only="fig5,fig6,fig7", progress=None)
    assert [r["status"] for r in res.records] == ["ok", "ok", "ok"], [r.get("error") for r in res.records]
    md = (tmp_path / "index.md").read_text()
    assert "SYNTHETIC" in md or "synthetic" in md
