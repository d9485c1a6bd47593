"""Shared by the format readers: data lines, cells and numbers with located errors, and the
schedule rules of :func:`isasim.cycles.first_problem` reported by file, line and column.

Every error is an :class:`~isasim.errors.InputError` whose message starts with the file
(``label``), then ``line N`` (1-based, counting every line of the file) and the column,
and says what was expected and what was found.
"""
from __future__ import annotations

import re

import numpy as np

from ..cycles import EXPECTED, Cycle, _note_start, _number, first_problem
from ..errors import InputError

FIELDS = ("time_s", "speed_m_s", "grade_rad")


def data_lines(text: str, comment: str | None = "#") -> list[tuple[int, str]]:
    """``(line number, line)`` of the lines that are neither blank nor (with ``comment``) comments."""
    return [(n, line) for n, line in enumerate(text.splitlines(), start=1)
            if line.strip() and not (comment and line.lstrip().startswith(comment))]


def split_cells(line: str, sep: str | None) -> list[str]:
    """The stripped cells of ``line``: split at ``sep``, or (None) at tabs, commas, semicolons or spaces."""
    if sep is None:
        return [c for c in re.split(r"[\t,; ]+", line.strip()) if c]
    return [c.strip() for c in line.split(sep)]


def need_cells(cells: list[str], n: int, names, where: str) -> None:
    """InputError unless ``cells`` holds at least ``n`` cells (``names``: what they are)."""
    if len(cells) < n:
        raise InputError(f"{where}: expected {n} cells ({', '.join(names)}), found {len(cells)}"
                         + (f": {','.join(cells)}" if cells else ""))


def numbers(cells: list[str], columns: dict[int, str], where: str) -> dict[int, float]:
    """Cell index -> finite float for the ``columns`` (index -> name for the message)."""
    return {i: _number(cells[i], f"{where}, column {name}") for i, name in columns.items()}


def empty_file(label: str, what: str) -> InputError:
    return InputError(f"{label}: empty file: expected {what}, found nothing")


def check_axes(label: str, axes: tuple[str, ...], lines, cells: dict, names: dict[str, str]) -> None:
    """InputError unless the ``axes`` columns of a table are in order: one axis strictly increasing,
    row by row (a curve, read in the file's order: a descending or repeated speed is refused, never
    sorted); two (a long-format grid, one row per point, in any order: the map is built from its
    points) with no point given twice.

    ``lines``: the line number of each row; ``cells``: axis column -> ``(values, texts)`` of the
    rows (values in any unit that increases with the file's, texts as written); ``names``:
    axis column -> its name in the file's header.  The message names the line, the column and
    the row before it (as the schedules' time: :func:`check_rows`), or for a grid the two lines
    of the point.
    """
    if not axes:
        return
    if len(axes) == 2:
        (x, tx), (y, ty) = cells[axes[0]], cells[axes[1]]
        seen = {}
        for i, point in enumerate(zip(x.tolist(), y.tolist())):
            if point in seen:
                j = seen[point]
                raise InputError(f"{label}: line {lines[i]}, columns {names[axes[0]]}, {names[axes[1]]}: expected "
                                 f"each point of the map once, found {tx[i]}, {ty[i]} again (line {lines[j]})")
            seen[point] = i
        return
    bad = np.diff(cells[axes[0]][0]) <= 0.0
    if not bad.any():
        return
    i = int(np.argmax(bad)) + 1
    column = axes[0]
    texts = cells[column][1]
    raise InputError(f"{label}: line {lines[i]}, column {names[column]}: expected {names[column]} strictly "
                     f"increasing, found {texts[i]} after {texts[i - 1]} on line {lines[i - 1]}")


def check_rows(label: str, rows: list, columns: dict[str, str], expected: dict | None = None) -> list:
    """The three value arrays of parsed ``rows``, the schedule rules checked row by row.

    ``rows``: ``(line number, time_s, speed_m_s, grade_rad, cells)`` with ``cells`` the text of
    the cells used, by field of :data:`FIELDS`; ``columns``: field -> column name for the
    messages; ``expected`` replaces words of :data:`isasim.cycles.EXPECTED` (e.g. for the
    distance axis of a distance-based file).  At least 2 rows.
    """
    if len(rows) < 2:
        line = rows[0][0] if rows else "?"
        raise InputError(f"{label}: line {line}: expected at least 2 data rows, found {len(rows)}")
    arrays = [[r[k + 1] for r in rows] for k in range(3)]
    bad = first_problem(*arrays)
    if bad is not None:
        i, field, rule = bad
        lineno, *_, cells = rows[i]
        found = cells.get(field, "")
        if rule == "increasing":
            found = f"{found} after {rows[i - 1][4].get(field, '')} on line {rows[i - 1][0]}"
        words = {**EXPECTED, **(expected or {})}
        raise InputError(f"{label}: line {lineno}, column {columns[field]}: expected {words[rule]}, found {found}")
    return arrays


def build_cycle(label: str, name: str, rows: list, columns: dict[str, str], description: str) -> Cycle:
    """A :class:`Cycle` from parsed time-based ``rows`` (see :func:`check_rows`)."""
    cycle = Cycle(name, *check_rows(label, rows, columns), description=description)
    return _note_start(cycle, f"{label}: line {rows[0][0]}, column {columns['speed_m_s']}",
                       rows[0][4]["speed_m_s"])
