"""The registry of figure jobs, in the paper's order."""

from __future__ import annotations

from .job import FigureJob
from .model import JOBS as _MODEL_JOBS
from .section2 import JOBS as _SECTION2_JOBS

_ORDER = ("fig1", "fig2", "fig3", "fig4", "fig5", "fig6", "fig7", "fig9", "heel", "fig10", "fig11", "fig12ab", "fig12c",
          "fig13", "fig14")
_ALL = {j.id: j for j in _SECTION2_JOBS + _MODEL_JOBS}
if set(_ALL) != set(_ORDER):  # pragma: no cover - a programming error caught by the tests
    raise RuntimeError(f"the job order {_ORDER} does not list the jobs {sorted(_ALL)}")

#: every figure job, by id, in the paper's order
JOBS: dict[str, FigureJob] = {k: _ALL[k] for k in _ORDER}

#: the aliases ``--only`` accepts besides the ids (``fig12`` = Fig. 12a, b and c)
ALIASES = {"fig12": ("fig12ab", "fig12c"), "fig12a": ("fig12ab",), "fig12b": ("fig12ab",), "sec2": _ORDER[:7],
           "section2": _ORDER[:7], "heels": ("heel",)}


def select_jobs(only=None) -> list[FigureJob]:
    """The jobs named in `only` (ids or aliases, any order; ``None``: all), in the paper's
    order. **Raises** ``ValueError`` naming an unknown id and listing the known ones."""
    if only is None:
        return list(JOBS.values())
    if isinstance(only, str):
        only = [s for s in only.split(",")]
    wanted = set()
    for name in only:
        key = str(name).strip().lower().replace(".", "").replace(" ", "")
        if not key:
            continue
        if key in JOBS:
            wanted.add(key)
        elif key in ALIASES:
            wanted.update(ALIASES[key])
        else:
            raise ValueError(f"only: unknown figure {name!r}; known: {', '.join(JOBS)} (and {', '.join(ALIASES)})")
    if not wanted:
        raise ValueError("only: no figure named")
    return [j for k, j in JOBS.items() if k in wanted]
