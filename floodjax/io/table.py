"""The one reader of measured records: numeric columns from CSV / whitespace text / ``.npy``.

Every record floodjax reads — a roll-decay test (:func:`floodjax.read_decay_record`), a
roll record for time-series analysis — goes through :func:`read_table`, so all of them
accept the same files and fail with the same messages:

- text: an optional header line of column names and an optional second line of units
  (e.g. ``s, deg``); lines starting with ``#`` or ``%`` and blank lines are skipped; the
  delimiter is detected (comma, semicolon, tab, else whitespace) unless given; with a
  delimiter other than the comma, decimal commas are accepted; a byte-order mark is
  dropped;
- ``.npy``: a 1-d array (one unnamed column) or a 2-d array (rows are samples), no header.

Errors name the file, the 1-based *file line* and the *data row* (samples counted from 1
after any header), and the column.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import re
import zipfile
from pathlib import Path
from typing import Optional, Sequence, Union

import numpy as np

ColumnSpec = Union[str, int, None]


def _split_lines(text: str):
    """(file line number, stripped line) for every non-blank, non-comment line."""
    out = []
    for k, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if not s or s.startswith("#") or s.startswith("%"):
            continue
        out.append((k, s))
    return out


def _detect_delimiter(sample: str) -> Optional[str]:
    for d in (",", ";", "\t"):
        if d in sample:
            return d
    return None  # whitespace


def _tokens(line: str, delim: Optional[str]) -> list[str]:
    if delim is None:
        return line.split()
    return [c.strip() for c in next(csv.reader(io.StringIO(line), delimiter=delim))]


def _is_number(tok: str, delim: Optional[str] = ",") -> bool:
    try:
        float(tok if delim == "," else tok.replace(",", "."))
        return True
    except ValueError:
        return False


def normalise_name(name: str) -> str:
    """A column name for matching: lower case, brackets and blanks as ``_``."""
    return re.sub(r"[\s\[\]()]+", "_", name.strip().lower()).strip("_")


def units_from_text(text: str) -> Optional[str]:
    """``"deg"``, ``"rad"`` or ``None`` from a column name or a units cell."""
    s = text.lower()
    if re.search(r"(^|[^a-z])(deg|degree|degrees|grad)([^a-z]|$)", s) or "°" in s:
        return "deg"
    if re.search(r"(^|[^a-z])(rad|radian|radians)([^a-z]|$)", s):
        return "rad"
    return None


def where(i: int, file_lines) -> str:
    """Where sample `i` (0-based) is, for messages: "data row i+1 (file line L)"."""
    if file_lines is not None and 0 <= i < len(file_lines):
        return f"data row {i + 1} (file line {int(file_lines[i])})"
    return f"data row {i + 1}"


@dataclasses.dataclass(frozen=True, eq=False)
class Table:
    """A table read by :func:`read_table` (columns parsed on demand by :meth:`values`).

    **Fields**: `path`; `header` (column names, or ``None``); `units_row` (the units line,
    or ``None``); `n_cols`; `n_rows`; `delimiter` (``None``: whitespace); `file_lines`
    (the 1-based file line of each data row; ``None`` for ``.npy``).
    """

    path: Path
    header: Optional[list]
    units_row: Optional[list]
    n_cols: int
    n_rows: int
    delimiter: Optional[str]
    file_lines: Optional[np.ndarray]
    _rows: Optional[list] = dataclasses.field(default=None, repr=False)
    _array: Optional[np.ndarray] = dataclasses.field(default=None, repr=False)

    def name_of(self, col: int) -> str:
        """The header name of column `col` (its index as a string without a header)."""
        return self.header[col] if self.header else str(col)

    def listing(self) -> str:
        """The columns, for messages: ``0 'time', 1 'phi', ...``."""
        if self.header:
            return ", ".join(f"{i} {h!r}" for i, h in enumerate(self.header))
        return f"{self.n_cols} unnamed columns (0..{self.n_cols - 1})"

    def find(self, names: Sequence[str]) -> Optional[int]:
        """The first column whose normalised name (or its name without a units suffix such
        as ``_deg``) is in `names`; ``None`` if there is none (or no header)."""
        if not self.header:
            return None
        normed = [normalise_name(h) for h in self.header]
        for cand in names:
            if cand in normed:
                return normed.index(cand)
        for i, h in enumerate(normed):  # names such as "roll [deg]" or "phi (rad)"
            base = re.split(r"_(deg|rad|degrees|radians|s|ms)$", h)[0]
            if base in names:
                return i
        return None

    def resolve(self, spec: ColumnSpec, role: str) -> int:
        """The index of the column given by `spec` (a header name, case-insensitive
        fallback, or a 0-based index, also as a string). ``ValueError`` naming the role
        and listing the columns if there is no such column."""
        if isinstance(spec, bool) or not isinstance(spec, (str, int, np.integer)):
            raise TypeError(f"{role} column must be a name or a 0-based index, got {spec!r}")
        if isinstance(spec, (int, np.integer)):
            if not 0 <= int(spec) < self.n_cols:
                raise ValueError(
                    f"{role} column index {spec} is out of range: {self.path} has {self.n_cols} column(s) "
                    f"(0-based): {self.listing()}"
                )
            return int(spec)
        if spec.strip().lstrip("-").isdigit() and not (self.header and spec in self.header):
            return self.resolve(int(spec), role)
        if self.header:
            if spec in self.header:
                return self.header.index(spec)
            low = [h.lower() for h in self.header]
            if spec.lower() in low:
                return low.index(spec.lower())
        raise ValueError(f"unknown {role} column {spec!r}; columns are: {self.listing()}")

    def units_text(self, col: int) -> Optional[str]:
        """The units of a column as written in the file, lower case (``None`` if not given):
        the bracketed part of its name (``time [ms]`` → ``"ms"``, ``roll (deg)`` →
        ``"deg"``), else a units suffix of the name (``t_ms``, ``phi_deg``), else its cell
        of the units line. Interpreting it is up to the reader of the record."""
        if self.header and col < len(self.header):
            h = self.header[col].strip().lower()
            m = re.search(r"[\[(]\s*([^\])]+?)\s*[\])]\s*$", h)
            if m:
                return m.group(1)
            m = re.search(r"_(deg|rad|degrees|radians|s|ms|us|min|m|m_s|kn|knots)$", normalise_name(h))
            if m:
                return m.group(1)
        if self.units_row is not None and col < len(self.units_row) and self.units_row[col].strip():
            return self.units_row[col].strip().lower()
        return None

    def units_of(self, col: int) -> Optional[str]:
        """Angle units of a column from its name or the units line (``None``: not given)."""
        u = units_from_text(self.header[col]) if self.header else None
        if u is None and self.units_row is not None and col < len(self.units_row):
            u = units_from_text(self.units_row[col])
        return u

    def values(self, cols: Sequence[int]) -> np.ndarray:
        """The columns `cols` as a float array (n_rows, len(cols)).

        **Raises** ``ValueError`` naming the file line, data row and column for a row with
        too few fields or a cell that is not a number."""
        cols = [int(c) for c in cols]
        if self._array is not None:
            return np.asarray(self._array[:, cols], dtype=np.float64)
        need = max(cols) + 1
        out = np.empty((self.n_rows, len(cols)))
        names = [self.name_of(c) for c in cols]
        delim = self.delimiter
        for k, (ln, s) in enumerate(self._rows):
            toks = _tokens(s, delim)
            if len(toks) < need:
                raise ValueError(
                    f"{self.path}: file line {ln} (data row {k + 1}) has {len(toks)} field(s); column "
                    f"{names[int(np.argmax(cols))]!r} needs at least {need}"
                )
            for j, c in enumerate(cols):
                try:
                    out[k, j] = float(toks[c])
                except ValueError:
                    try:  # a decimal comma (with ';', tab or whitespace as the delimiter)
                        if delim == ",":
                            raise ValueError
                        out[k, j] = float(toks[c].replace(",", "."))
                    except ValueError:
                        raise ValueError(
                            f"{self.path}: file line {ln} (data row {k + 1}), column {names[j]!r}: "
                            f"{toks[c]!r} is not a number"
                        ) from None
        return out


def read_table(path, *, delimiter: Optional[str] = None, what: str = "record") -> Table:
    """Read a table of numbers from a text file or a ``.npy`` array (see the module
    docstring for the accepted layouts).

    **Arguments**: `path`; `delimiter` (default: detected); `what` names the kind of
    record in messages (``"decay record"``, ``"roll record"``).

    **Raises** ``FileNotFoundError``; ``ValueError`` for an empty file, a header whose
    length differs from the data rows, an ``.npy`` array that is not 1-d or 2-d numeric.
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{what} not found: {p}")
    if p.suffix.lower() == ".npy":
        try:
            a = np.load(p, allow_pickle=False)
            if not isinstance(a, np.ndarray):  # a zip (.npz) under a .npy name
                a.close()
                raise ValueError("an .npz archive, not one array")
        except (ValueError, OSError, EOFError, zipfile.BadZipFile) as e:
            raise ValueError(f"{p}: not a readable .npy array ({type(e).__name__}: {e})") from None
        if a.ndim == 1:
            a = a[:, None]
        if a.ndim != 2 or not np.issubdtype(a.dtype, np.number) or np.iscomplexobj(a):
            raise ValueError(f"{p}: expected a 1-d or 2-d real numeric array, got shape {a.shape} dtype {a.dtype}")
        if a.shape[0] == 0:
            raise ValueError(f"{p}: the array has no samples")
        return Table(p, None, None, a.shape[1], a.shape[0], None, None, None, np.asarray(a, dtype=np.float64))
    text = p.read_text(encoding="utf-8-sig", errors="replace")  # -sig: a byte-order mark is dropped
    lines = _split_lines(text)
    if not lines:
        raise ValueError(f"{p}: the file has no data lines")
    delim = delimiter if delimiter is not None else _detect_delimiter(lines[0][1])
    header = None
    units_row = None
    first = 0
    toks0 = _tokens(lines[0][1], delim)
    if not all(_is_number(x, delim) for x in toks0):
        header = toks0
        first = 1
        if len(lines) > 1:
            toks1 = _tokens(lines[1][1], delim)
            if not all(_is_number(x, delim) for x in toks1):
                units_row = toks1
                first = 2
    rows = lines[first:]
    if not rows:
        raise ValueError(f"{p}: no data rows after the header")
    n_cols = len(_tokens(rows[0][1], delim))
    if header is not None and len(header) != n_cols:
        raise ValueError(
            f"{p}: the header (file line {lines[0][0]}) has {len(header)} column(s) but the first data row "
            f"(file line {rows[0][0]}) has {n_cols}"
        )
    file_lines = np.array([ln for ln, _ in rows], dtype=int)
    return Table(p, header, units_row, n_cols, len(rows), delim, file_lines, rows, None)
