"""Validate vehicle TOML files against a declarative schema.

File format
-----------
A vehicle is a TOML file that a user copies and edits.  It is made of sections
(TOML tables such as ``[body]``) holding keys whose names carry their unit
(``test_mass_kg``, ``frontal_area_m2``); each value's source is cited in a TOML
comment next to it.  A few keys (``name``, ``description``) sit at the top, before
any section.  Example::

    name = "HMMWV M1097"
    [body]
    test_mass_kg = 3500        # GVW test weight, paper Table 1
    gear_ratios = [2.48, 1.48, 1.00, 0.75]
    fuel_map = "package:engine_advisor_ci119_fuel_map.csv"

Rules
-----
* A :data:`Schema` maps section name -> key -> :class:`Field`; the section name
  ``""`` holds the top-level keys.
* Unknown sections and keys are errors (a misspelt key must not be silently
  ignored); the closest known name is suggested.  Required keys must be present;
  missing optional keys get the field's ``default`` (returned as given).
* Numbers must be finite; range limits are inclusive.  A TOML integer is accepted
  where a float is expected, a boolean never is.  A whole number (an ``"int"`` field) is an
  integer or a float with no fractional part, read as the integer (``20.0`` is 20: TOML
  writes a float so; ``20.5`` is refused), :func:`whole_number`.
* A ``"table"`` value is a path to a CSV file, relative to the TOML file's folder,
  or ``package:NAME`` for a file shipped in ``isasim/data/tables/``.  The CSV may
  start with ``#`` comment lines, then has a header row, then at least two rows of
  finite numbers.  It must contain the field's columns; other columns are ignored.  Its
  axis columns (the field's ``axes``) are checked: one axis strictly increasing row by row (a
  curve, never sorted), or for a long-format grid (a set of points, any order) no point twice.
* All problems are collected and raised together as one :class:`InputError`
  (one problem per line, after a summary line when there are several), each
  naming the file, section and key.
"""
from __future__ import annotations

import copy
import csv
import difflib
import functools
import importlib.resources
import math
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from isasim.errors import InputError
from isasim.formats._rows import check_axes

KINDS = ("float", "int", "bool", "str", "floats", "table")
PACKAGE_PREFIX = "package:"


@dataclass(frozen=True)
class Field:
    """Specification of one key.

    Parameters
    ----------
    kind : {"float", "int", "bool", "str", "floats", "table"}
        Expected TOML type; ``"floats"`` is an array of numbers, ``"table"`` a
        CSV file path.
    min, max : float, optional
        Inclusive range of the value (of every element for ``"floats"``).
    doc : str
        Meaning and unit, e.g. ``"test mass [kg]"``; shown in error messages.
    length, min_length : int, optional
        Exact / minimum number of elements (``"floats"`` only).
    increasing : bool
        Elements must be strictly increasing (``"floats"`` only).
    columns : tuple of str
        Required CSV columns (``"table"`` only).
    axes : tuple of str
        The table's axis columns, in order row by row (``"table"`` only,
        :func:`isasim.formats._rows.check_axes`): one, strictly increasing row by row; or
        two, a long-format grid (a set of points in any order), no point given twice.
    optional : bool
        The key may be omitted; it then takes ``default``.
    default : object
        Value returned for a missing optional key.
    reader : callable, optional
        ``reader(path, columns, axes) -> {column: array}`` for a ``"table"`` whose file may come in
        other layouts (e.g. :func:`isasim.formats.engine_tables.read_engine_table`); raises
        InputError.  Default :func:`read_table`.
    """

    kind: str
    min: float | None = None
    max: float | None = None
    doc: str = ""
    length: int | None = None
    min_length: int | None = None
    increasing: bool = False
    columns: tuple[str, ...] = ()
    axes: tuple[str, ...] = ()
    optional: bool = False
    default: object = None
    reader: object = None

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"Field kind must be one of {KINDS}, got {self.kind!r}")
        if self.kind == "table" and not self.columns:
            raise ValueError("a 'table' Field needs columns")
        if len(self.axes) > 2 or not set(self.axes) <= set(self.columns):
            raise ValueError(f"a Field's axes must be one or two of its columns, got {self.axes!r}")

    def expected(self) -> str:
        """Describe what a valid value looks like, e.g. ``"expected mass [kg], a number from 1 to 9"``."""
        rng = ""
        if self.min is not None and self.max is not None:
            rng = f" from {_num(self.min)} to {_num(self.max)}"
        elif self.min is not None:
            rng = f" of at least {_num(self.min)}"
        elif self.max is not None:
            rng = f" of at most {_num(self.max)}"
        if self.kind == "floats":
            count = (f"{self.length} " if self.length is not None else
                     f"at least {self.min_length} " if self.min_length is not None else "")
            what = f"an array of {count}numbers" + (f", each{rng.replace(' of ', ' ')}" if rng else "")
            what += ", strictly increasing" if self.increasing else ""
        else:
            what = {"float": f"a number{rng}", "int": f"a whole number{rng}",
                    "bool": "true or false", "str": "a string",
                    "table": "a path to a CSV file with columns " + ", ".join(self.columns)}[self.kind]
        return f"expected {self.doc}, {what}" if self.doc else f"expected {what}"


Schema = dict[str, dict[str, Field]]


class _Bad(Exception):
    """Internal: one value is invalid; the argument is the reason."""


def _num(x: float) -> str:
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e15 else repr(float(x))


def _show(v: object) -> str:
    """Render a parsed TOML value roughly as the user wrote it."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace('"', '\\"') + '"'
    if isinstance(v, list):
        items = [_show(x) for x in v[:8]]
        return "[" + ", ".join(items + (["..."] if len(v) > 8 else [])) + "]"
    if isinstance(v, dict):
        return "{...}"
    return repr(v) if isinstance(v, float) else str(v)


def _suggest(name: str, known, fmt: str = "'{}'") -> str:
    close = difflib.get_close_matches(name, list(known), n=1)
    return f" (did you mean {fmt.format(close[0])}?)" if close else ""


def _is_number(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def whole_number(v: object) -> int | None:
    """``v`` as an int if it is a whole number: an integer, or a finite float with no fractional part
    (``20.0``, as TOML writes a float, is 20); None otherwise (``20.5``, a boolean, a string).  The one
    rule of the vehicle files' int fields, a sweep's whole-number values and the strategies' int options."""
    if isinstance(v, (bool, np.bool_)):
        return None
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)) and math.isfinite(v) and float(v).is_integer():
        return int(v)
    return None


@functools.lru_cache(maxsize=1)
def _package_tables() -> Path:
    """Folder of the CSV tables shipped with isasim (``isasim/data/tables``; looked up once)."""
    return Path(str(importlib.resources.files("isasim") / "data" / "tables"))


def resolve_table_path(value: str, base_dir: Path | None) -> Path:
    """Turn a ``"table"`` value into a file path.

    ``package:NAME`` is looked up in the package tables folder; any other relative
    path is taken relative to ``base_dir`` (the TOML file's folder, or the current
    directory when ``base_dir`` is None).
    """
    if value.startswith(PACKAGE_PREFIX):
        return _package_tables() / value[len(PACKAGE_PREFIX):]
    path = Path(value).expanduser()
    return path if path.is_absolute() or base_dir is None else Path(base_dir) / path


_TABLES: dict = {}      # (reader, file, mtime, size, columns, axes) -> arrays: a sweep validates many variants
_TABLES_KEPT = 64


def read_table(path: Path, columns: tuple[str, ...], reader=None, axes: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    """Read the named ``columns`` of a CSV file as float64 arrays, with ``reader(path, columns, axes)``
    if given (a :class:`Field`'s own file layout), else as a plain CSV table; the ``axes`` columns
    must be in order (:class:`Field`).  Each call gets its own arrays; a file read before by the
    same reader for the same columns and unchanged since (same modification time and size) is
    not parsed again.

    Raises
    ------
    _Bad or InputError
        With a reason naming the CSV file, line and column.
    """
    try:
        st = os.stat(path)
        key = (reader, os.path.abspath(path), st.st_mtime_ns, st.st_size, tuple(columns), tuple(axes))
    except OSError:
        key = None
    if key not in _TABLES:
        table = (reader or _parse_table)(path, columns, axes)
        if key is None:
            return table
        if len(_TABLES) >= _TABLES_KEPT:
            _TABLES.pop(next(iter(_TABLES)))
        _TABLES[key] = table
    return {c: a.copy() for c, a in _TABLES[key].items()}


def _parse_table(path: Path, columns: tuple[str, ...], axes: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    try:
        text = Path(path).read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise _Bad(f"CSV file {path} not found") from None
    except (OSError, UnicodeDecodeError) as e:
        raise _Bad(f"CSV file {path} cannot be read: {e}") from None
    rows = [(n, line) for n, line in enumerate(text.splitlines(), 1)
            if line.strip() and not line.lstrip().startswith("#")]
    if not rows:
        raise _Bad(f"CSV file {path} has no header row")
    header_line, header = rows[0][0], [h.strip() for h in next(csv.reader([rows[0][1]]))]
    missing = [c for c in columns if c not in header]
    if missing:
        raise _Bad(f"CSV file {path} line {header_line}: missing column(s) "
                   + ", ".join(f"'{c}'" for c in missing) + " (header has " + ", ".join(header) + ")")
    if len(rows) < 3:
        raise _Bad(f"CSV file {path} has {len(rows) - 1} data row(s), needs at least 2")
    index = {c: header.index(c) for c in columns}
    out = {c: np.empty(len(rows) - 1) for c in columns}
    texts = {c: [] for c in axes}
    for i, (n, line) in enumerate(rows[1:]):
        cells = next(csv.reader([line]))
        for c, j in index.items():
            cell = cells[j].strip() if j < len(cells) else ""
            try:
                x = float(cell)
            except ValueError:
                x = math.nan
            if not math.isfinite(x):
                raise _Bad(f"CSV file {path} line {n}, column '{c}': {cell!r} is not a finite number")
            out[c][i] = x
            if c in texts:
                texts[c].append(cell)
    check_axes(f"CSV file {path}", tuple(axes), [n for n, _ in rows[1:]],
               {c: (out[c], texts[c]) for c in axes}, {c: c for c in axes})
    return out


def _check(field: Field, v: object, base_dir: Path | None) -> object:
    """Return the typed value of ``v`` for ``field`` or raise :class:`_Bad`."""
    def number(x, what=""):
        n = whole_number(x) if field.kind == "int" else x
        if (not _is_number(n) or not math.isfinite(n) or (field.min is not None and n < field.min)
                or (field.max is not None and n > field.max)):
            raise _Bad(what + field.expected())
        return n if field.kind == "int" else float(n)

    kind = field.kind
    if kind in ("float", "int"):
        return number(v)
    if kind in ("bool", "str"):
        if not isinstance(v, bool if kind == "bool" else str):
            raise _Bad(field.expected())
        return v
    if kind == "floats":
        if not isinstance(v, list):
            raise _Bad(field.expected())
        n = len(v)
        if (field.length is not None and n != field.length) or \
                (field.min_length is not None and n < field.min_length):
            raise _Bad(f"has {n} item(s); {field.expected()}")
        out = tuple(number(x, f"item {k} is {_show(x)}; ") for k, x in enumerate(v, 1))
        k = next((k for k in range(1, n) if out[k] <= out[k - 1]), None) if field.increasing else None
        if k is not None:
            raise _Bad(f"not strictly increasing from one item to the next: item {k + 1} ({_show(v[k])}) is not "
                       f"above item {k} ({_show(v[k - 1])}); {field.expected()}")
        return out
    if not isinstance(v, str) or not v.strip():            # table
        raise _Bad(field.expected())
    try:
        return read_table(resolve_table_path(v, base_dir), field.columns, field.reader, field.axes)
    except InputError as e:
        raise _Bad(str(e)) from None


def validate(doc: dict, schema: Schema, source: str,
             base_dir: Path | None) -> dict[str, dict[str, object]]:
    """Check a parsed TOML document against ``schema`` and return typed values.

    Parameters
    ----------
    doc : dict
        Parsed TOML (see :func:`load_toml`).
    schema : Schema
        Section -> key -> :class:`Field`; section ``""`` holds top-level keys.
    source : str
        File name used in messages.
    base_dir : Path or None
        Folder that relative CSV paths are resolved against.

    Returns
    -------
    dict
        Section -> key -> value for every section in ``schema`` (``""`` included
        when present): floats as float, ``"floats"`` as tuple of float, tables as
        dict of column -> float64 array, missing optional keys as their default.

    Raises
    ------
    InputError
        Listing every problem found, one per line; the exception's ``problems``
        attribute holds them as a list.
    """
    problems: list[str] = []
    top = schema.get("", {})
    sections = [s for s in schema if s]
    given: dict[str, dict] = {"": {}}
    not_tables: set[str] = set()                        # sections given as a plain value
    for name, value in doc.items():
        if name in sections:
            if isinstance(value, dict):
                given[name] = value
            else:
                problems.append(f"{source}: {name} = {_show(value)}: expected a section [{name}]")
                not_tables.add(name)
        elif name in top or not isinstance(value, dict):
            given[""][name] = value                     # unknown ones reported below
        else:
            problems.append(f"{source}: unknown section [{name}]" + _suggest(name, sections, "[{}]"))

    out: dict[str, dict[str, object]] = {}
    for section, fields in {"": {}, **schema}.items():  # "" first, even if not in schema
        values, where = given.get(section), f"{source}: [{section}] " if section else f"{source}: "
        if values is None:
            required = [k for k, f in fields.items() if not f.optional]
            if required and section not in not_tables:
                problems.append(f"{source}: missing section [{section}] (required keys: "
                                + ", ".join(required) + ")")
            values = {}
        for key, value in values.items():
            if key not in fields:
                home = [s for s in schema if s != section and key in schema[s]]
                hint = (f" (it belongs in [{home[0]}])" if home and home[0] else
                        " (it belongs at the top, before any section)" if home else
                        _suggest(key, fields))
                problems.append(f"{where}unknown key '{key}'{hint}")
        result = {}
        if section in schema:
            out[section] = result
        for key, field in fields.items():
            if key not in values:
                if not field.optional:
                    if section not in given:
                        continue                        # already reported as a missing section
                    what = f" ({field.doc})" if field.doc else ""
                    problems.append(f"{where}missing key '{key}'{what}")
                result[key] = field.default
                continue
            try:
                result[key] = _check(field, values[key], base_dir)
            except _Bad as e:
                problems.append(f"{where}{key} = {_show(values[key])}: {e}")

    if problems:
        head = [] if len(problems) == 1 else [f"{source}: {len(problems)} problems found:"]
        err = InputError("\n".join(head + problems))
        err.problems = problems
        raise err
    return out


def load_toml(path: str | Path) -> dict:
    """Parse a TOML file (UTF-8, a byte-order mark allowed, as in a CSV file); a missing,
    unreadable or invalid file raises :class:`InputError`."""
    try:
        return tomllib.loads(Path(path).read_bytes().decode("utf-8-sig"))
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    except tomllib.TOMLDecodeError as e:          # message ends "(at line L, column C)"
        raise InputError(f"{path}: invalid TOML: {e}") from None
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"{path}: cannot read file: {e}") from None


def merge(base: dict, override: dict) -> dict:
    """Deep-merge two parsed TOML documents; ``override`` wins key by key.

    Tables (dicts) are merged recursively; any other value, arrays included, is
    replaced whole.  Neither input is modified.
    """
    out = copy.deepcopy(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out
