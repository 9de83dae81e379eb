"""The paper in one command: every figure and reported number of Murashige, Yamada & Aihara
(2000), recomputed with floodjax's public API, side by side with the paper's values.

- :data:`JOBS`: the registry of :class:`FigureJob` (Figs 1–7 on the synthetic tank record,
  Fig. 9, the still-water heels, Figs 10–14), :func:`select_jobs` for ``--only``;
- :func:`reproduce`: run them resumably (inputs hashed, unchanged jobs skipped) and write
  ``index.md``, ``index.html`` and ``summary.json``;
- :class:`Comparison` and :class:`Verdict`: one paper number beside floodjax's with its
  tolerance.

Command line: ``floodjax reproduce --out DIR [--quick] [--only fig3,fig12] [--preset
calibrated|provisional] [--json]``. See docs/reproduce.md and docs/coefficients.md.
"""

from .job import PRESETS, Comparison, FigureJob, JobContext, JobOutput, Verdict
from .registry import ALIASES, JOBS, select_jobs
from .runner import Reproduction, input_hash, job_inputs, reproduce

__all__ = [
    "ALIASES", "Comparison", "FigureJob", "JOBS", "JobContext", "JobOutput", "PRESETS", "Reproduction", "Verdict",
    "input_hash", "job_inputs", "reproduce", "select_jobs",
]
