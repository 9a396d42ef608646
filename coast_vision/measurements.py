"""Measured curvature-vs-stroke data: one loader that validates, one writer.

A measurement CSV has the columns ``x_t_mm, x_b_mm, x_d_mm, kappa_per_m`` and optionally
``direction`` (+1 while pulling, -1 while releasing; also written as a word, see
:data:`DIRECTION_WORDS`), ``trial`` (an integer label) and
``kappa_std_per_m`` (the standard error of each curvature, > 0). Lines starting with ``#`` and
blank lines are comments. Everything else is checked: a missing or misspelt column, a
non-numeric or non-finite value, a bad direction, and a value outside the mechanism's limits are
all reported together, with their row numbers (data rows count from 1; the file line is given
too). Nothing is silently dropped.
"""

from __future__ import annotations

import csv
import difflib
import io
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import DataError

__all__ = [
    "REQUIRED_COLUMNS",
    "OPTIONAL_COLUMNS",
    "Measurements",
    "load_measurements",
    "write_measurements",
]

REQUIRED_COLUMNS = ("x_t_mm", "x_b_mm", "x_d_mm", "kappa_per_m")
OPTIONAL_COLUMNS = ("direction", "trial", "kappa_std_per_m")

#: The words a ``direction`` cell may hold for +1 and -1 (any case): a sweep's loading and
#: unloading as lab logs write them (they were refused as non-numeric).
DIRECTION_WORDS = {"up": 1.0, "pull": 1.0, "pulling": 1.0, "load": 1.0, "loading": 1.0,
                   "down": -1.0, "release": -1.0, "releasing": -1.0, "unload": -1.0,
                   "unloading": -1.0}
_ALL = REQUIRED_COLUMNS + OPTIONAL_COLUMNS
_AXES = {"x_t_mm": "x_t", "x_b_mm": "x_b", "x_d_mm": "x_d"}
_MAX_LISTED = 12


@dataclass(frozen=True, eq=False)
class Measurements:
    """Validated measurements (one row per observation; arrays of equal length).

    Attributes
    ----------
    x_t_mm, x_b_mm, x_d_mm : ndarray
        Tendon stroke, bending length, advancement [mm].
    kappa_per_m : ndarray
        Measured curvature [1/m].
    direction : ndarray of int8 or None
        +1 while pulling, -1 while releasing.
    trial : ndarray of int or None
        Trial label.
    kappa_std_per_m : ndarray or None
        Standard error of each curvature [1/m].
    source : str
        Where the data came from (a path, or "arrays").
    """

    x_t_mm: np.ndarray
    x_b_mm: np.ndarray
    x_d_mm: np.ndarray
    kappa_per_m: np.ndarray
    direction: np.ndarray | None = None
    trial: np.ndarray | None = None
    kappa_std_per_m: np.ndarray | None = None
    source: str = "arrays"

    def __post_init__(self) -> None:
        for name in (
            "x_t_mm",
            "x_b_mm",
            "x_d_mm",
            "kappa_per_m",
            "direction",
            "trial",
            "kappa_std_per_m",
        ):
            value = getattr(self, name)
            if value is not None:
                arr = np.array(value, copy=True)
                arr.setflags(write=False)
                object.__setattr__(self, name, arr)

    @property
    def n(self) -> int:
        """Number of rows."""
        return int(self.x_t_mm.size)

    @property
    def columns(self) -> tuple[str, ...]:
        """The columns present (required ones first)."""
        return REQUIRED_COLUMNS + tuple(c for c in OPTIONAL_COLUMNS if getattr(self, c) is not None)

    def groups(self) -> dict[tuple[float, float], np.ndarray]:
        """Row indices per ``(x_d_mm, x_b_mm)`` pair (values rounded to 1e-6 mm), sorted by key."""
        xd = np.round(self.x_d_mm, 6)
        xb = np.round(self.x_b_mm, 6)
        keys = sorted(set(zip(xd.tolist(), xb.tolist(), strict=True)))
        return {k: np.flatnonzero((xd == k[0]) & (xb == k[1])) for k in keys}

    def subset(self, index: Any) -> Measurements:
        """The rows selected by ``index`` (a boolean mask or integer indices)."""
        kw = {c: (None if getattr(self, c) is None else getattr(self, c)[index]) for c in _ALL}
        return Measurements(**kw, source=self.source)

    def to_dict(self) -> dict[str, Any]:
        """Columns as lists (absent optional columns left out) plus ``n`` and ``source``."""
        out: dict[str, Any] = {"n": self.n, "source": self.source}
        for c in self.columns:
            out[c] = getattr(self, c).tolist()
        return out

    @classmethod
    def from_arrays(
        cls,
        x_t_mm: Any,
        x_b_mm: Any,
        x_d_mm: Any,
        kappa_per_m: Any,
        *,
        direction: Any = None,
        trial: Any = None,
        kappa_std_per_m: Any = None,
        limits: Any = False,
        source: str = "arrays",
    ) -> Measurements:
        """Validated measurements from arrays (scalars broadcast to the common length).

        Parameters
        ----------
        x_t_mm, x_b_mm, x_d_mm, kappa_per_m : array_like
            The required columns.
        direction, trial, kappa_std_per_m : array_like, optional
            The optional columns.
        limits : Mechanism, mapping of AxisLimits, None or False, optional
            Axis limits to check against (see :func:`load_measurements`); ``False`` (default
            here) skips the limit check.
        source : str, optional
            A label kept with the data.

        Raises
        ------
        DataError
            Rows with bad values (listed by row number).
        """
        cols = {"x_t_mm": x_t_mm, "x_b_mm": x_b_mm, "x_d_mm": x_d_mm, "kappa_per_m": kappa_per_m}
        for name, val in (
            ("direction", direction),
            ("trial", trial),
            ("kappa_std_per_m", kappa_std_per_m),
        ):
            if val is not None:
                cols[name] = val
        arrays = np.broadcast_arrays(*[np.asarray(v, dtype=object) for v in cols.values()])
        table = {k: [_cell(v) for v in np.ravel(a)] for k, a in zip(cols, arrays, strict=True)}
        return _build(table, limits=limits, source=source, line_offset=None)


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float | np.floating):
        return repr(float(v))
    return str(v)


def _resolve_limits(limits: Any) -> dict[str, Any] | None:
    if limits is False:
        return None
    if limits is None:
        from .model import load_mechanism

        return dict(load_mechanism().limits)
    if hasattr(limits, "limits") and not isinstance(limits, Mapping):
        return dict(limits.limits)
    if isinstance(limits, Mapping):
        return dict(limits)
    raise TypeError(
        f"limits must be a Mechanism, a mapping of AxisLimits, None or False: {limits!r}"
    )


def _row_label(i: int, line_offset: int | None, lines: list[int] | None) -> str:
    if lines is not None:
        return f"row {i + 1} (line {lines[i]})"
    return f"row {i + 1}"


def _summarise(problem: str, rows: list[str]) -> str:
    shown = ", ".join(rows[:_MAX_LISTED])
    more = f" and {len(rows) - _MAX_LISTED} more" if len(rows) > _MAX_LISTED else ""
    return f"{problem}: {shown}{more}"


def _build(
    table: dict[str, list[str]],
    *,
    limits: Any,
    source: str,
    line_offset: int | None,
    lines: list[int] | None = None,
) -> Measurements:
    n = len(next(iter(table.values()))) if table else 0
    if n == 0:
        raise DataError(f"{source}: no data rows (expected columns {', '.join(REQUIRED_COLUMNS)})")
    problems: list[str] = []
    values: dict[str, np.ndarray] = {}
    for col, cells in table.items():
        arr = np.full(n, np.nan)
        non_numeric: list[str] = []
        non_finite: list[str] = []
        for i, text in enumerate(cells):
            t = text.strip()
            try:
                v = DIRECTION_WORDS[t.lower()] if col == "direction" and \
                    t.lower() in DIRECTION_WORDS else float(t)
            except ValueError:
                non_numeric.append(f"{_row_label(i, line_offset, lines)} {t!r}")
                continue
            if not math.isfinite(v):
                non_finite.append(f"{_row_label(i, line_offset, lines)} {t!r}")
                continue
            arr[i] = v
        if non_numeric:
            what = (" (it takes +1 / -1, or up / down, pull / release, load / unload)"
                    if col == "direction" else "")
            problems.append(_summarise(f"column {col} has non-numeric values{what}",
                                       non_numeric))
        if non_finite:
            problems.append(_summarise(f"column {col} has non-finite values", non_finite))
        values[col] = arr
    ok = {c: np.isfinite(v) for c, v in values.items()}

    def bad_rows(col: str, mask: np.ndarray) -> list[str]:
        return [
            f"{_row_label(i, line_offset, lines)} {table[col][i].strip()}"
            for i in np.flatnonzero(mask & ok[col])
        ]

    if "direction" in values:
        d = values["direction"]
        rows = bad_rows("direction", ~np.isin(d, (1.0, -1.0)))
        if rows:
            problems.append(_summarise("column direction must be +1 or -1 (or up / down, "
                                       "pull / release)", rows))
    if "trial" in values:
        t = values["trial"]
        rows = bad_rows("trial", t != np.round(t))
        if rows:
            problems.append(_summarise("column trial must hold integers", rows))
    if "kappa_std_per_m" in values:
        rows = bad_rows("kappa_std_per_m", values["kappa_std_per_m"] <= 0)
        if rows:
            problems.append(_summarise("column kappa_std_per_m must be positive", rows))
    lim = _resolve_limits(limits)
    if lim is not None:
        for col, axis in _AXES.items():
            if axis not in lim:
                continue
            a = lim[axis]
            mask = (values[col] < a.min_mm) | (values[col] > a.max_mm)
            rows = bad_rows(col, mask)
            if rows:
                problems.append(
                    _summarise(
                        f"column {col} outside the mechanism's {axis} limits "
                        f"[{a.min_mm:g}, {a.max_mm:g}] mm",
                        rows,
                    )
                )
    if problems:
        raise DataError(
            f"{source}: {len(problems)} problem(s) in the measurements; fix these rows "
            "(nothing is dropped automatically):\n  " + "\n  ".join(problems)
        )
    kw: dict[str, Any] = {c: values[c] for c in REQUIRED_COLUMNS}
    if "direction" in values:
        kw["direction"] = values["direction"].astype(np.int8)
    if "trial" in values:
        kw["trial"] = values["trial"].astype(np.int64)
    if "kappa_std_per_m" in values:
        kw["kappa_std_per_m"] = values["kappa_std_per_m"]
    return Measurements(**kw, source=source)


def _check_columns(header: list[str], source: str) -> None:
    seen: set[str] = set()
    dupes = sorted({h for h in header if h in seen or seen.add(h)})
    problems = []
    if dupes:
        problems.append(f"duplicate column(s) {', '.join(dupes)}")
    unknown = [h for h in header if h not in _ALL]
    for h in unknown:
        close = difflib.get_close_matches(h, _ALL, n=1, cutoff=0.6)
        hint = f" (did you mean {close[0]}?)" if close else ""
        problems.append(f"unknown column {h!r}{hint}")
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        problems.append(f"missing column(s) {', '.join(missing)}")
    if problems:
        raise DataError(
            f"{source}: "
            + "; ".join(problems)
            + f". Required columns: {', '.join(REQUIRED_COLUMNS)};"
            f" optional: {', '.join(OPTIONAL_COLUMNS)}"
        )


def _parse_csv(text: str, source: str) -> tuple[dict[str, list[str]], list[int]]:
    reader = csv.reader(io.StringIO(text))
    header: list[str] | None = None
    rows: list[list[str]] = []
    lines: list[int] = []
    wrong: list[str] = []
    for lineno, row in enumerate(reader, start=1):
        if not row or all(not c.strip() for c in row) or row[0].lstrip().startswith("#"):
            continue
        if header is None:
            header = [c.strip() for c in row]
            _check_columns(header, source)
            continue
        if len(row) != len(header):
            wrong.append(f"row {len(rows) + len(wrong) + 1} (line {lineno}) has {len(row)} fields")
            continue
        rows.append(row)
        lines.append(lineno)
    if header is None:
        raise DataError(f"{source}: empty file (expected a header {','.join(REQUIRED_COLUMNS)})")
    if wrong:
        raise DataError(
            _summarise(
                f"{source}: rows with a wrong number of fields (header has {len(header)})", wrong
            )
        )
    table = {h: [r[j] for r in rows] for j, h in enumerate(header)}
    return table, lines


def load_measurements(path_or_frame: Any, *, limits: Any = None) -> Measurements:
    """Read and validate measurements from a CSV file or a table of columns.

    Parameters
    ----------
    path_or_frame : path-like, or mapping of column name to sequence
        A CSV file, or columns (a dict of arrays, or a data frame with ``.columns``).
    limits : Mechanism, mapping of AxisLimits, None or False, optional
        Axis limits the x_t/x_b/x_d values must respect: a :class:`~coast_vision.model.Mechanism`
        or its ``limits`` mapping. ``None`` (default): the packaged mechanism's limits.
        ``False``: no limit check.

    Returns
    -------
    Measurements

    Raises
    ------
    DataError
        Missing file, missing/misspelt/duplicate columns, wrong field counts, non-numeric or
        non-finite values, a direction other than +-1, or values outside the limits; every bad
        row is listed by number.
    """
    if isinstance(path_or_frame, str | Path):
        p = Path(path_or_frame)
        try:
            text = p.read_text(encoding="utf-8-sig")
        except FileNotFoundError:
            raise DataError(f"{p}: no such measurement file") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise DataError(f"{p}: cannot read ({exc})") from None
        table, lines = _parse_csv(text, str(p))
        return _build(table, limits=limits, source=str(p), line_offset=1, lines=lines)
    if hasattr(path_or_frame, "columns") and not isinstance(path_or_frame, Mapping):
        frame = path_or_frame
        cols = [str(c) for c in frame.columns]
        data = {c: list(np.asarray(frame[c], dtype=object)) for c in cols}
    elif isinstance(path_or_frame, Mapping):
        data = {
            str(k): list(np.atleast_1d(np.asarray(v, dtype=object)))
            for k, v in path_or_frame.items()
        }
    else:
        raise DataError(
            f"cannot read measurements from {type(path_or_frame).__name__}; pass a CSV path or "
            "a mapping of columns"
        )
    _check_columns(list(data), "measurements")
    lengths = {len(v) for v in data.values()}
    if len(lengths) > 1:
        raise DataError(f"measurements: columns have different lengths {sorted(lengths)}")
    table = {k: [_cell(x) for x in v] for k, v in data.items()}
    return _build(table, limits=limits, source="measurements", line_offset=None)


def write_measurements(path: str | Path, m: Measurements) -> None:
    """Write ``m`` as a measurement CSV (atomic; absent optional columns left out)."""
    from .io import atomic_write

    cols = m.columns
    with atomic_write(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        arrays = [getattr(m, c) for c in cols]
        for i in range(m.n):
            w.writerow(
                [
                    str(int(a[i])) if c in ("direction", "trial") else repr(float(a[i]))
                    for c, a in zip(cols, arrays, strict=True)
                ]
            )
