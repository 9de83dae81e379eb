"""The pieces of a figure job: what a job is, what it gets, what it returns, and how a
paper number is compared with floodjax's.

A :class:`FigureJob` names one figure of Murashige, Yamada & Aihara (2000) (or one group
of numbers the paper reports in its text), describes it in floodjax's own words, lists the
parameter sets it uses (so the runner can hash them *before* computing), and has a
``compute`` function that calls floodjax's public API and returns a :class:`JobOutput`:
the figure, the arrays behind it, and a list of :class:`Comparison` rows (the paper's value
beside floodjax's, with the tolerance that decides the verdict).
"""

from __future__ import annotations

import dataclasses
import enum
import math
from typing import Any, Callable, Mapping, Optional, Sequence, Union

import numpy as np

#: the parameter presets of the flooded ship a reproduction can use (the names of
#: ``floodjax.models.flooded_ship.PRESETS``, listed here so that the command line's parser
#: imports no JAX)
PRESETS = ("calibrated", "provisional")


class Verdict(enum.Enum):
    """How a floodjax number compares with the paper's."""

    #: within the stated tolerance of the paper's value (or inside the paper's range)
    AGREES = "agrees"
    #: outside the tolerance
    DIFFERS = "differs"
    #: a statement without a number, judged by the rule given in the row's note
    QUALITATIVE_YES = "agrees (qualitative)"
    QUALITATIVE_NO = "differs (qualitative)"
    #: floodjax computed nothing for this row (e.g. no such bifurcation found)
    MISSING = "not found"
    #: the paper states no number or criterion to test: shown for information
    INFO = "for information"
    #: the paper's value is of the (unpublished) tank data; floodjax's of its synthetic
    #: stand-in: shown side by side, not a test of the paper
    SYNTHETIC = "synthetic data: not comparable"


Number = Union[float, int]


@dataclasses.dataclass(frozen=True)
class Comparison:
    """One reported number of the paper beside floodjax's.

    **Fields**

    - `quantity`: what is compared, in words (``"G¹ lower fold, A1"``);
    - `paper`: the paper's value, a ``(low, high)`` range, or a statement (str);
    - `floodjax`: floodjax's value, or a statement (str), or ``None`` when not found;
    - `units`: units of both values (``"deg"``, ``"s⁻²"``, ``""``);
    - `tolerance`: the absolute difference still counted as agreement (numbers only);
    - `agrees`: for a statement (str on either side), whether it agrees (decided by the
      job, rule in `note`); ``None``: nothing to test (:attr:`Verdict.INFO`);
    - `synthetic`: the paper's value is of the tank record, floodjax's of the synthetic
      stand-in (the verdict is then :attr:`Verdict.SYNTHETIC`; the difference is shown);
    - `note`: how floodjax got its value, or why the tolerance.
    """

    quantity: str
    paper: Union[Number, tuple, str]
    floodjax: Union[Number, str, None]
    units: str = ""
    tolerance: Optional[float] = None
    agrees: Optional[bool] = None
    synthetic: bool = False
    note: str = ""

    def __post_init__(self):
        if not isinstance(self.quantity, str) or not self.quantity:
            raise TypeError(f"quantity must be a non-empty string, got {self.quantity!r}")
        if isinstance(self.paper, tuple) and len(self.paper) != 2:
            raise ValueError(f"a paper range must be (low, high), got {self.paper!r}")
        if self.tolerance is not None and not (self.tolerance >= 0):
            raise ValueError(f"tolerance must be >= 0, got {self.tolerance!r}")
        numeric = not isinstance(self.paper, str) and not isinstance(self.floodjax, str)
        if numeric and self.floodjax is not None and self.tolerance is None and not self.synthetic:
            raise ValueError(f"{self.quantity}: a numeric comparison needs a tolerance")

    @property
    def numeric(self) -> bool:
        return not isinstance(self.paper, str) and not isinstance(self.floodjax, str)

    @property
    def difference(self) -> Optional[float]:
        """floodjax − paper (for a range: the distance outside it, signed; 0 inside);
        ``None`` for statements or a missing value."""
        if not self.numeric or self.floodjax is None or not math.isfinite(float(self.floodjax)):
            return None
        v = float(self.floodjax)
        if isinstance(self.paper, tuple):
            lo, hi = sorted(float(x) for x in self.paper)
            return v - hi if v > hi else (v - lo if v < lo else 0.0)
        return v - float(self.paper)

    @property
    def verdict(self) -> Verdict:
        if self.floodjax is None or (self.numeric and not math.isfinite(float(self.floodjax))):
            return Verdict.MISSING
        if self.synthetic:
            return Verdict.SYNTHETIC
        if not self.numeric:
            if self.agrees is None:
                return Verdict.INFO
            return Verdict.QUALITATIVE_YES if self.agrees else Verdict.QUALITATIVE_NO
        return Verdict.AGREES if abs(self.difference) <= self.tolerance else Verdict.DIFFERS

    def to_dict(self) -> dict:
        """A JSON-ready record (the runner's ``result.json`` rows)."""
        paper = list(self.paper) if isinstance(self.paper, tuple) else self.paper
        return {
            "quantity": self.quantity, "paper": paper, "floodjax": self.floodjax, "units": self.units,
            "difference": self.difference, "tolerance": self.tolerance, "verdict": self.verdict.value,
            "synthetic": self.synthetic, "note": self.note,
        }


@dataclasses.dataclass(frozen=True)
class JobContext:
    """What a job's ``compute`` gets.

    - `preset`: the flooded ship's coefficient preset (``"calibrated"`` or
      ``"provisional"``);
    - `quick`: the quick (smoke) sizes or the full ones;
    - `sizes`: the job's sizes for this mode (``FigureJob.quick`` or ``FigureJob.full``);
    - `parameters`: the job's parameter sets (``FigureJob.parameters(preset)``).
    """

    preset: str
    quick: bool
    sizes: Mapping[str, Any]
    parameters: Mapping[str, Any]


@dataclasses.dataclass
class JobOutput:
    """What a job's ``compute`` returns.

    - `figure`: a matplotlib Figure (made by :mod:`floodjax.plotting`), saved by the runner;
    - `comparisons`: the paper-vs-floodjax rows;
    - `arrays`: the numbers behind the figure (saved to ``data.npz``);
    - `notes`: sentences for the report (what differs from the paper's set-up and why).
    """

    figure: Any
    comparisons: Sequence[Comparison]
    arrays: Mapping[str, np.ndarray] = dataclasses.field(default_factory=dict)
    notes: Sequence[str] = ()


@dataclasses.dataclass(frozen=True)
class FigureJob:
    """One figure of the paper (or one group of reported numbers).

    - `id`: short name used by ``--only`` and as the output folder (``"fig12c"``);
    - `title`: the figure's title;
    - `caption`: what the paper's figure shows, in floodjax's words;
    - `compute`: ``compute(ctx: JobContext) -> JobOutput``;
    - `parameters`: ``parameters(preset) -> {name: params}``: every parameter set the job
      uses (hashed and listed with their coefficient sources in the report);
    - `quick`, `full`: the job's sizes in each mode (hashed);
    - `estimate_s`: rough wall time (quick, full) on a quiet 2-core machine [s], for the
      progress estimate;
    - `synthetic`: the job analyses the synthetic stand-in of the tank record (Figs 1–7);
    - `version`: bumped when the job's method changes in a way its code hash cannot see.
    """

    id: str
    title: str
    caption: str
    compute: Callable[[JobContext], JobOutput]
    parameters: Callable[[str], Mapping[str, Any]]
    quick: Mapping[str, Any]
    full: Mapping[str, Any]
    estimate_s: tuple[float, float] = (10.0, 60.0)
    synthetic: bool = False
    version: int = 1

    def __post_init__(self):
        if not self.id.replace("_", "").isalnum() or self.id != self.id.lower():
            raise ValueError(f"job id must be lower-case letters, digits and '_', got {self.id!r}")
        if set(self.quick) != set(self.full):
            raise ValueError(f"job {self.id}: quick and full sizes must have the same keys")

    def sizes(self, quick: bool) -> Mapping[str, Any]:
        return self.quick if quick else self.full
