"""Run figure jobs, resumably, and write the report.

Each job's inputs — its id, version and code (the source of the module defining its
``compute``), the preset,
the mode and sizes, every parameter value of its parameter sets, and floodjax's version —
are hashed (SHA-256 of their canonical JSON). A job whose folder holds a complete result
with the same hash (``result.json`` with status ``ok``, the figure and ``data.npz``) is
skipped and its recorded result reused; anything else runs. All files are written through
:mod:`floodjax.io` (atomic, durable), ``result.json`` last, so an interrupted run leaves
either a complete job folder or one that the next run recomputes.
"""

from __future__ import annotations

import dataclasses
import hashlib
import inspect
import time
import traceback
from pathlib import Path
from typing import Callable, Optional, Sequence, TextIO, Union

from .job import PRESETS, FigureJob, JobContext
from .registry import select_jobs

#: the ``format`` of a job's ``result.json`` and of ``summary.json``
RESULT_FORMAT = "floodjax.reproduce.job"
SUMMARY_FORMAT = "floodjax.reproduce.summary"
RESULT_VERSION = 1


def _code_digest(job: FigureJob) -> str:
    """The digest of the module that defines the job's ``compute`` (its helpers included)
    and of the function's name: editing a job's code reruns it. Changes inside floodjax's
    library count through floodjax's version and the job's `version`."""
    fn = job.compute
    try:
        mod = inspect.getmodule(fn)
        src = inspect.getsource(mod) if mod is not None else inspect.getsource(fn)
    except (OSError, TypeError):  # pragma: no cover - compiled or interactive code
        src = repr(fn)
    name = fn.__qualname__ if inspect.isfunction(fn) else repr(fn)
    return hashlib.sha256(f"{name}\n{src}".encode("utf-8")).hexdigest()[:16]


def job_inputs(job: FigureJob, *, preset: str, quick: bool) -> dict:
    """Everything a job's outputs depend on, as a JSON-ready dict (what :func:`input_hash`
    hashes)."""
    from .. import __version__

    params = job.parameters(preset)
    return {
        "job": job.id,
        "job_version": job.version,
        "code": _code_digest(job),
        "floodjax": __version__,
        # the synthetic record of Figs 1–7 is the provisional ship whatever the preset
        "preset": None if job.synthetic else preset,
        "mode": "quick" if quick else "full",
        "sizes": dict(job.sizes(quick)),
        "parameters": {name: p.to_dict() for name, p in params.items()},
    }


def input_hash(job: FigureJob, *, preset: str, quick: bool) -> str:
    """The SHA-256 (hex) of :func:`job_inputs`, canonical JSON with sorted keys."""
    from ..io import dumps

    return hashlib.sha256(dumps(job_inputs(job, preset=preset, quick=quick), sort_keys=True).encode()).hexdigest()


@dataclasses.dataclass(frozen=True)
class Reproduction:
    """What :func:`reproduce` did.

    **Fields**: `out` (the folder); `records` (one dict per job, as in its
    ``result.json``: id, title, status ``"ok"``/``"failed"``, ``ran`` (computed now) or
    reused, wall time, input hash, comparisons, parameters with sources, files);
    `index_md`, `index_html`, `summary_json` (paths); `wall_s` (this run).
    """

    out: Path
    records: tuple
    index_md: Path
    index_html: Path
    summary_json: Path
    wall_s: float

    @property
    def ran(self) -> list[str]:
        return [r["id"] for r in self.records if r.get("ran")]

    @property
    def skipped(self) -> list[str]:
        """Jobs selected in this run whose inputs were unchanged (reused)."""
        return [r["id"] for r in self.records if r.get("selected") and not r.get("ran")]

    @property
    def failed(self) -> list[str]:
        return [r["id"] for r in self.records if r["status"] != "ok"]

    def to_dict(self) -> dict:
        from .report import verdict_counts

        return {
            "format": SUMMARY_FORMAT, "version": RESULT_VERSION, "out": str(self.out), "wall_s": self.wall_s,
            "ran": self.ran, "skipped": self.skipped, "failed": self.failed,
            "verdicts": verdict_counts(self.records),
            "index_md": str(self.index_md), "index_html": str(self.index_html),
            "jobs": [{k: r.get(k) for k in ("id", "title", "status", "ran", "selected", "wall_s", "input_hash", "synthetic",
                                            "comparisons", "error")} for r in self.records],
        }


def _reusable(folder: Path, digest: str) -> Optional[dict]:
    from ..io import FileFormatError, read_json

    try:
        rec = read_json(folder / "result.json", format=RESULT_FORMAT)
    except (FileNotFoundError, FileFormatError):
        return None
    if rec.get("input_hash") != digest or rec.get("status") != "ok":
        return None
    if not all((folder / f).is_file() for f in rec.get("files", {}).values()):
        return None
    return rec


def _fmt_time(s: float) -> str:
    s = max(0, int(round(s)))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60}:{s % 60:02d}"


class _Progress:
    """Progress on a stream: a bar, the job, elapsed time and an estimate of the time left
    (the jobs' nominal estimates, scaled by how this machine has done so far)."""

    def __init__(self, jobs: Sequence[FigureJob], quick: bool, stream: Optional[TextIO]):
        self.jobs, self.quick, self.stream = list(jobs), quick, stream
        self.t0 = time.perf_counter()
        self.done_est = self.done_real = 0.0

    def _est(self, job):
        return float(job.estimate_s[0 if self.quick else 1])

    def line(self, i: int, text: str) -> None:
        if self.stream is None:
            return
        n = len(self.jobs)
        left = sum(self._est(j) for j in self.jobs[i:])
        scale = self.done_real / self.done_est if self.done_est > 0 else 1.0
        width = 20
        fill = int(round(width * i / n)) if n else width
        bar = "#" * fill + "-" * (width - fill)
        print(f"[{bar}] {i}/{n} {text} · elapsed {_fmt_time(time.perf_counter() - self.t0)} · "
              f"about {_fmt_time(left * scale)} left", file=self.stream, flush=True)

    def finished(self, job, wall: float, ran: bool) -> None:
        if ran:
            self.done_est += self._est(job)
            self.done_real += wall


def _run_one(job: FigureJob, folder: Path, *, preset: str, quick: bool, digest: str) -> dict:
    from ..io import save_npz, write_json
    from ..plotting.reproduce import save_figure
    from . import params as P

    params = job.parameters(preset)
    ctx = JobContext(preset=preset, quick=quick, sizes=job.sizes(quick), parameters=params)
    folder.mkdir(parents=True, exist_ok=True)
    rec = {
        "format": RESULT_FORMAT, "version": RESULT_VERSION, "id": job.id, "title": job.title, "caption": job.caption,
        "synthetic": job.synthetic, "input_hash": digest, "inputs": job_inputs(job, preset=preset, quick=quick),
        "parameters": {name: P.sources(p, "provisional" if job.synthetic else preset) for name, p in params.items()},
    }
    t = time.perf_counter()
    try:
        out = job.compute(ctx)
        wall = time.perf_counter() - t
        png = save_figure(out.figure, folder / f"{job.id}.png")
        save_npz(folder / "data.npz", {k: v for k, v in out.arrays.items()},
                 {"job": job.id, "input_hash": digest}, format="floodjax.reproduce.data", version=1)
        rec.update(status="ok", wall_s=wall, comparisons=[c.to_dict() for c in out.comparisons],
                   notes=list(out.notes), files={"figure": png.name, "data": "data.npz"})
    except Exception as e:  # noqa: BLE001 - one failed figure must not stop the others; recorded and reported
        rec.update(status="failed", wall_s=time.perf_counter() - t, comparisons=[], notes=[], files={},
                   error=f"{type(e).__name__}: {e}", traceback=traceback.format_exc(limit=8))
    write_json(folder / "result.json", rec)
    return rec


def reproduce(
    out: Union[str, Path],
    *,
    quick: bool = False,
    only: Union[str, Sequence[str], None] = None,
    preset: str = "calibrated",
    force: bool = False,
    progress: Optional[TextIO] = None,
    on_job: Optional[Callable[[dict], None]] = None,
    jobs: Optional[Sequence[FigureJob]] = None,
) -> Reproduction:
    """Recompute the paper's figures and numbers into `out` and write the report.

    **Arguments**

    - `out`: the output folder (created); per job ``out/<id>/`` holds ``<id>.png``,
      ``data.npz`` and ``result.json``; the report is ``out/index.md``, ``out/index.html``
      and ``out/summary.json``;
    - `quick`: small sizes (a smoke run, minutes) instead of the full ones;
    - `only`: job ids or aliases (``"fig3,fig12"``; see
      :data:`floodjax.reproduce.ALIASES`), default all;
    - `preset`: the flooded ship's coefficients, ``"calibrated"`` (default) or
      ``"provisional"``;
    - `force`: recompute even jobs whose inputs are unchanged;
    - `progress`: a stream for the progress lines, e.g. ``sys.stderr`` (default ``None``:
      quiet; the command line passes stderr);
    - `on_job`: called with each job's record as it finishes;
    - `jobs`: run these :class:`FigureJob` instead of the registry's (your own figures, or
      a variant of one; `only` then selects among them).

    The report covers every job found in `out` with a result for this preset and mode, not
    only those run now (so ``--only`` adds to an existing report).

    **Returns** a :class:`Reproduction`. **Raises** ``ValueError`` for an unknown preset or
    job id (before computing anything); :class:`~floodjax.io.LockError` when another live
    process writes `out`.
    """
    if preset not in PRESETS:
        raise ValueError(f"preset must be one of {', '.join(PRESETS)}, got {preset!r}")
    if not isinstance(quick, bool):
        raise TypeError(f"quick must be a bool, got {type(quick).__name__}")
    if jobs is None:
        from .registry import JOBS as catalogue

        jobs = select_jobs(only)
    else:
        jobs = list(jobs)
        if not all(isinstance(j, FigureJob) for j in jobs):
            raise TypeError("jobs must be a sequence of FigureJob")
        catalogue = {j.id: j for j in jobs}
        if only is not None:
            keep = {s.strip() for s in (only.split(",") if isinstance(only, str) else only)} - {""}
            if not keep <= set(catalogue):
                raise ValueError(f"only: unknown job(s) {sorted(keep - set(catalogue))}; known: {', '.join(catalogue)}")
            jobs = [j for j in jobs if j.id in keep]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    from ..io import lock_directory

    # one writer per report folder: a second `floodjax reproduce` on the same folder
    # refuses (LockError naming the owner); a lock left by a killed run is taken over
    lock = lock_directory(out)
    try:
        bar = _Progress(jobs, quick, progress)
        t0 = time.perf_counter()
        records = {}
        for i, job in enumerate(jobs):
            folder = out / job.id
            digest = input_hash(job, preset=preset, quick=quick)
            rec = None if force else _reusable(folder, digest)
            if rec is not None:
                rec = dict(rec, ran=False, selected=True)
                bar.line(i + 1, f"{job.id}: unchanged, reused ({rec['wall_s']:.1f} s when computed)")
            else:
                bar.line(i, f"{job.id}: running ({job.title})")
                rec = dict(_run_one(job, folder, preset=preset, quick=quick, digest=digest), ran=True, selected=True)
                bar.finished(job, rec["wall_s"], True)
                state = "done" if rec["status"] == "ok" else f"FAILED ({rec['error']})"
                bar.line(i + 1, f"{job.id}: {state} in {rec['wall_s']:.1f} s")
            records[job.id] = rec
            lock.refresh()
            if on_job is not None:
                on_job(rec)
        from .report import write_report

        # jobs not run now but present in `out` with this preset and mode stay in the report
        for jid, job in catalogue.items():
            if jid in records:
                continue
            rec = _reusable(out / jid, input_hash(job, preset=preset, quick=quick))
            if rec is not None:
                records[jid] = dict(rec, ran=False, selected=False)
        ordered = tuple(records[k] for k in catalogue if k in records)
        wall = time.perf_counter() - t0
        md, html = write_report(out, ordered, preset=preset, quick=quick, wall_s=wall)
        result = Reproduction(out=out, records=ordered, index_md=md, index_html=html, summary_json=out / "summary.json",
                              wall_s=wall)
        from ..io import write_json

        write_json(result.summary_json, result.to_dict())
        return result
    finally:
        lock.release()


__all__ = ["Reproduction", "input_hash", "job_inputs", "reproduce"]
