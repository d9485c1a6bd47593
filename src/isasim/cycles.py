"""Drive schedules: vehicle speed (and optionally road grade) versus time.

A drive schedule (a *cycle*) is the speed trace the simulated driver tries to
follow.  It is held as a :class:`Cycle`: sample times ``time_s`` [s], target
speeds ``speed_m_s`` [m/s] and road grades ``grade_rad`` [rad, positive
uphill], all 1-D float64 arrays of the same length, read-only.  Between samples
the speed is linear in time.

Packaged schedules (see :data:`PACKAGED_CYCLES` and :func:`list_cycles`) are
loaded by name, case-insensitively, e.g. ``load_cycle("UDDS")``.

User schedules are files loaded by path: isasim's CSV below, or an EPA schedule text
file or a VECTO driving cycle (:mod:`isasim.formats`, told apart by content).  The CSV
(UTF-8)::

    # Lines that are blank or start with '#' are ignored; the first '#' line,
    # if any, becomes the cycle description.
    time_s,speed_mph,grade_pct
    0,0,0
    1,2.5,0.5
    2,5.1,1.0

Columns (names are matched after stripping spaces, case-insensitively):

* ``time_s`` -- time [s], required;
* exactly one speed column: ``speed_mph`` [mph], ``speed_m_s`` [m/s] or
  ``speed_km_h`` [km/h];
* ``grade_pct`` -- optional road grade in percent (rise/run x 100), converted
  to an angle with ``atan(grade_pct / 100)``; 0 when the column is absent.

Without a ``grade_pct`` column, a column whose name starts with ``grade``, ``slope``,
``elevation`` or ``altitude`` (``grade``, ``grade_deg``, ``elevation_m``, ...) is an error:
isasim does not read that unit or spelling, and ignoring it would be a wrong answer (a flat
road).  Any other column (a second speed, a timestamp, a note; a grade beside ``grade_pct``)
is ignored with an :class:`~isasim.errors.InputWarning` naming it (``isasim: warning: ...`` on
the command line): the quantities isasim reads are all read from their own columns.  Validation rules; each violation raises
:class:`~isasim.errors.InputError` whose message starts with the file path,
then the line number (1-based, counting comment lines) and/or column name:

* the file exists, is UTF-8 text and has a header row and at least 2 data rows;
* every data row has as many cells as the header;
* the cells used (time, speed, grade) are finite numbers (no NaN or inf);
* time is strictly increasing; it need not start at 0 nor be evenly spaced;
* 0 <= speed <= 100 m/s (about 224 mph, 360 km/h);
* |grade_pct| <= 60.

A :class:`Cycle` built in code (or changed with :func:`dataclasses.replace`) is held
to the same value rules by :func:`first_problem`, which both use; its errors name
the cycle, the field and the first bad index.  A path that is a directory, or an
empty name, is an InputError too.  A schedule need not start at rest to load, but a run
refuses one that does not (:func:`check_at_rest`, naming a file's first data row).
"""
from __future__ import annotations

import csv
import functools
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from .errors import InputError, InputWarning, warn_user
from .units import KMH_TO_M_S, M_PER_MILE, MPH_TO_M_S

#: Accepted speed columns and their factor to m/s.
SPEED_COLUMNS = {"speed_mph": MPH_TO_M_S, "speed_m_s": 1.0, "speed_km_h": KMH_TO_M_S}
#: Without a ``grade_pct`` column, a column whose name starts with one of these is an error (it would be
#: read as a flat road); beside ``grade_pct`` it is ignored with a warning, as any other column.
GRADE_PREFIXES = ("grade", "slope", "elevation", "altitude")
MAX_SPEED_M_S = 100.0
MAX_GRADE_PCT = 60.0
MAX_GRADE_RAD = math.atan(MAX_GRADE_PCT / 100.0)

#: What each schedule rule expects (the words of an error message).
EXPECTED = {
    "finite": "a finite number",
    "increasing": "time strictly increasing",
    "speed_min": "speed >= 0",
    "speed_max": f"speed <= {MAX_SPEED_M_S:g} m/s (224 mph, 360 km/h)",
    "grade": f"|grade| <= {MAX_GRADE_PCT:g} % ({MAX_GRADE_RAD:.4f} rad)",
}

#: Packaged schedule name -> one-line description.
PACKAGED_CYCLES = {
    "udds": "EPA Urban Dynamometer Driving Schedule (FTP-72/LA-4), 1369 s, 7.45 mi",
    "hwfet": "EPA Highway Fuel Economy Test, 765 s, 10.26 mi",
    "us06": "EPA US06 aggressive supplemental FTP, 600 s tabulated, 8.01 mi",
    "nycc": "EPA New York City Cycle, 598 s, 1.18 mi",
    "nedc": "New European Driving Cycle (4 x ECE-15 + EUDC), 1180 s, 10.93 km",
    "wltc3b": "WLTC class 3b (UNECE GTR 15), 1800 s, 23.266 km",
    "paper-combined": ("UDDS t=0..1090 s then HWFET t=1..310 s at t=1091..1400 s, "
                       "1400 s, 10.10 mi; keeps the 8.8 mph -> 0 step at the join"),
}

_DATA = "data/cycles"
_JOIN_S = 1090.0          # paper-combined: last UDDS sample kept
_HWFET_END_S = 310.0      # paper-combined: last HWFET sample kept


@dataclass(frozen=True, eq=False)
class Cycle:
    """A drive schedule.

    Parameters
    ----------
    name : str
        Short name, e.g. ``"udds"`` or the file stem of a user schedule.
    time_s : array_like, shape (n,)
        Sample times [s], strictly increasing, n >= 2.
    speed_m_s : array_like, shape (n,)
        Target vehicle speed [m/s] at each sample.
    grade_rad : array_like, shape (n,), optional
        Road grade angle [rad], positive uphill; zeros when omitted.
    description : str, optional
        One-line description.

    Raises
    ------
    InputError
        A value the CSV loader would refuse (see :func:`first_problem`), also after
        :func:`dataclasses.replace`; the message names the cycle, field and first bad index.

    Notes
    -----
    The arrays are stored as read-only float64 copies.  Equality and hashing
    are by identity (``eq=False``), since arrays do not compare to a bool.
    """

    name: str
    time_s: np.ndarray
    speed_m_s: np.ndarray
    grade_rad: np.ndarray | None = None
    description: str = ""

    def __post_init__(self):
        if not isinstance(self.name, str):
            raise InputError(f"cycle name: expected a string, found {type(self.name).__name__}")
        if not isinstance(self.description, str):
            raise InputError(f"cycle {self.name!r}: description: expected a string, "
                             f"found {type(self.description).__name__}")
        time = _float_array(self.name, "time_s", self.time_s)
        n = time.shape[0] if time.ndim == 1 else 0
        grade = np.zeros(n) if self.grade_rad is None else self.grade_rad
        arrays = []
        for field, value in (("time_s", time), ("speed_m_s", self.speed_m_s),
                             ("grade_rad", grade)):
            arr = _float_array(self.name, field, value)
            if arr.ndim != 1 or arr.shape[0] != n or n < 2:
                raise InputError(f"cycle {self.name!r}: {field} must be a 1-D array of "
                                 f"the same length as time_s (>= 2), found shape {arr.shape}")
            arrays.append(arr)
        bad = first_problem(*arrays)
        if bad is not None:
            i, field, rule = bad
            found = float(arrays[("time_s", "speed_m_s", "grade_rad").index(field)][i])
            after = f" after {float(arrays[0][i - 1])!r}" if rule == "increasing" else ""
            raise InputError(f"cycle {self.name!r}: {field}[{i}]: expected {EXPECTED[rule]}, "
                             f"found {found!r}{after}")
        for field, arr in zip(("time_s", "speed_m_s", "grade_rad"), arrays):
            arr.setflags(write=False)
            object.__setattr__(self, field, arr)

    @property
    def duration_s(self) -> float:
        """Time from first to last sample [s]."""
        return float(self.time_s[-1] - self.time_s[0])

    @property
    def distance_m(self) -> float:
        """Distance driven, trapezoidal integral of speed over time [m]."""
        v, t = self.speed_m_s, self.time_s
        return float(np.sum(0.5 * (v[1:] + v[:-1]) * np.diff(t)))

    @property
    def distance_mi(self) -> float:
        """Distance driven [mi]."""
        return self.distance_m / M_PER_MILE

    def speed_at(self, t):
        """Target speed [m/s] at time(s) `t` [s], linear between samples.

        Outside the schedule the first/last speed is held.
        """
        v = np.interp(t, self.time_s, self.speed_m_s)
        return float(v) if np.ndim(v) == 0 else v

    def __repr__(self) -> str:
        return (f"Cycle(name={self.name!r}, n={len(self.time_s)}, "
                f"duration_s={self.duration_s:g}, distance_mi={self.distance_mi:.3f})")


def first_problem(time_s, speed_m_s, grade_rad):
    """The first sample that breaks a schedule rule, as ``(index, field, rule)``, or None.

    ``field`` is ``"time_s"``, ``"speed_m_s"`` or ``"grade_rad"``; ``rule`` a key of
    :data:`EXPECTED`.  Rules: finite values, time strictly increasing, 0 <= speed <=
    :data:`MAX_SPEED_M_S`, |grade| <= :data:`MAX_GRADE_RAD`.  At one index the rules
    are tried in that order.  Used by :class:`Cycle` and by the CSV loader.
    """
    t, v, g = (np.asarray(a, dtype=np.float64) for a in (time_s, speed_m_s, grade_rad))
    with np.errstate(invalid="ignore"):
        checks = (
            ("time_s", "finite", ~np.isfinite(t)),
            ("speed_m_s", "finite", ~np.isfinite(v)),
            ("grade_rad", "finite", ~np.isfinite(g)),
            ("time_s", "increasing", np.concatenate(([False], ~(np.diff(t) > 0.0)))),
            ("speed_m_s", "speed_min", v < 0.0),
            ("speed_m_s", "speed_max", v > MAX_SPEED_M_S),
            ("grade_rad", "grade", np.abs(g) > MAX_GRADE_RAD),
        )
    first = min(((int(np.argmax(mask)), order) for order, (_, _, mask) in enumerate(checks) if mask.any()),
                default=None)
    if first is None:
        return None
    field, rule, _ = checks[first[1]]
    return first[0], field, rule


def check_at_rest(cycle: Cycle) -> None:
    """InputError unless ``cycle`` starts at rest (both models start the vehicle standing).

    A schedule read from a file is named by file, line and column, its speed in the file's
    unit (:func:`_note_start`); one built in code, or changed with :func:`dataclasses.replace`,
    by the cycle, field and index."""
    v0 = float(cycle.speed_m_s[0])
    if v0 > 0.0:
        where = getattr(cycle, "_start_in_file", None)
        raise InputError(where or f"cycle {cycle.name!r}: speed_m_s[0]: expected 0 (a run starts at rest), "
                                  f"found {v0!r}")


def _note_start(cycle: Cycle, where: str, found: str,
                expected: str = "0 on the first data row") -> Cycle:
    """``cycle``, read from a file, with the words :func:`check_at_rest` uses for it: ``where``
    (file, line and column of its first speed), ``found`` (that cell's text).  Kept on this object
    only: a :func:`dataclasses.replace` copy is no longer the file's schedule."""
    if float(cycle.speed_m_s[0]) > 0.0:
        object.__setattr__(cycle, "_start_in_file",
                           f"{where}: expected {expected} (a run starts at rest), found {found}")
    return cycle


def _float_array(name, field, value) -> np.ndarray:
    """``value`` as a float64 array copy, else InputError naming the cycle and field."""
    try:
        return np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"cycle {name!r}: {field}: expected an array of numbers ({exc})") from None


def list_cycles() -> list[tuple[str, str, float, float]]:
    """Packaged schedules as ``(name, description, duration_s, distance_mi)``."""
    out = []
    for name, desc in PACKAGED_CYCLES.items():
        c = _packaged(name)
        out.append((name, desc, c.duration_s, c.distance_mi))
    return out


def load_cycle(name_or_path, format: str = "auto") -> Cycle:
    """Load a packaged schedule by name or a user schedule file by path.

    Parameters
    ----------
    name_or_path : str, pathlib.Path or Cycle
        A name from :data:`PACKAGED_CYCLES` (case-insensitive), a path to a
        schedule file, or a :class:`Cycle`, which is returned unchanged.
    format : {"auto", "csv", "epa", "vecto"}
        The file's format: isasim CSV (the module docstring), an EPA schedule text file
        or a VECTO driving cycle (:mod:`isasim.formats`); ``"auto"`` tells it from the
        content (:func:`isasim.formats.detect.detect`).  Only for a file.

    Returns
    -------
    Cycle

    Raises
    ------
    InputError
        Unknown name that is not an existing file, or any problem in the file.
    """
    if isinstance(name_or_path, Cycle):
        return name_or_path
    if isinstance(name_or_path, str):
        key = name_or_path.strip().lower()
        if not key:
            raise InputError(f"empty cycle name {name_or_path!r}: expected one of "
                             f"{', '.join(PACKAGED_CYCLES)} or a schedule file path")
        if key in PACKAGED_CYCLES:
            if format != "auto":
                raise InputError(f"{name_or_path}: a packaged cycle; format={format!r} applies to a schedule file")
            return _packaged(key)
        path = Path(name_or_path)
    elif isinstance(name_or_path, Path):
        path = name_or_path
    else:
        raise InputError(f"expected a packaged cycle name, a schedule file path or a Cycle, "
                         f"found {type(name_or_path).__name__}")
    if path.is_dir():
        raise InputError(f"{path}: is a directory; expected a schedule file or one of "
                         f"{', '.join(PACKAGED_CYCLES)}")
    if not path.is_file():
        raise InputError(f"{path}: no such file, and not a packaged cycle name; "
                         f"expected one of {', '.join(PACKAGED_CYCLES)} or a schedule file path")
    from .formats.detect import parse_cycle
    return parse_cycle(_read_text(path), str(path), path.stem, format)


@functools.lru_cache(maxsize=None)
def _packaged(key: str) -> Cycle:
    """Packaged schedule `key`, parsed once (cycles are immutable)."""
    if key == "paper-combined":
        u, h = _packaged("udds"), _packaged("hwfet")
        iu = u.time_s <= _JOIN_S
        ih = (h.time_s >= 1.0) & (h.time_s <= _HWFET_END_S)
        return Cycle(key, np.concatenate([u.time_s[iu], h.time_s[ih] + _JOIN_S]),
                     np.concatenate([u.speed_m_s[iu], h.speed_m_s[ih]]),
                     description=PACKAGED_CYCLES[key])
    res = resources.files("isasim").joinpath(f"{_DATA}/{key}.csv")
    cyc = _parse_csv(res.read_text(encoding="utf-8"), str(res), key)
    return Cycle(key, cyc.time_s, cyc.speed_m_s, cyc.grade_rad, PACKAGED_CYCLES[key])


def _read_text(path: Path) -> str:
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(f"{path}: cannot read file ({exc.strerror})") from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise InputError(f"{path}: line {line}: expected UTF-8 text, found byte "
                         f"0x{data[exc.start]:02x} at offset {exc.start}") from None


def _parse_csv(text: str, label: str, name: str) -> Cycle:
    """Parse schedule CSV `text`; `label` (the path) starts every error message."""
    header = header_line = None
    description = ""
    times, speeds, grades, rows = [], [], [], []     # rows: (line number, cells used)
    for lineno, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        if line.lstrip().startswith("#"):
            description = description or line.lstrip().lstrip("#").strip()
            continue
        cells = [c.strip() for c in next(csv.reader([line]))]
        where = f"{label}: line {lineno}"
        if header is None:
            header, header_line = [c.lower() for c in cells], lineno
            speed_col, grade_col = _check_header(header, where)
            cols = {c: header.index(c) for c in ("time_s", speed_col, grade_col) if c}
            continue
        if len(cells) != len(header):
            raise InputError(f"{where}: expected {len(header)} cells "
                             f"({','.join(header)}), found {len(cells)}")
        vals = {c: _number(cells[i], f"{where}, column {c}") for c, i in cols.items()}
        g = vals.get(grade_col, 0.0)
        times.append(vals["time_s"])
        speeds.append(vals[speed_col] * SPEED_COLUMNS[speed_col])
        grades.append(math.atan(g / 100.0))
        rows.append((lineno, {c: cells[i] for c, i in cols.items()}))
        prev_line = lineno
    if header is None:
        raise InputError(f"{label}: empty file: expected a header row and at least 2 "
                         f"data rows, found {'only comments' if description else 'nothing'}")
    if not times:
        raise InputError(f"{label}: line {header_line}: expected at least 2 data rows "
                         f"after the header, found none")
    if len(times) < 2:
        raise InputError(f"{label}: line {prev_line}: expected at least 2 data rows, "
                         f"found 1")
    bad = first_problem(times, speeds, grades)
    if bad is not None:
        i, field, rule = bad
        lineno, cells = rows[i]
        col = {"time_s": "time_s", "speed_m_s": speed_col, "grade_rad": grade_col}[field]
        found = cells[col]
        if rule == "increasing":
            found = f"{times[i]:g} s after {times[i - 1]:g} s on line {rows[i - 1][0]}"
        elif rule == "speed_max":
            found = f"{found} ({speeds[i]:.1f} m/s)"
        raise InputError(f"{label}: line {lineno}, column {col}: expected {EXPECTED[rule]}, found {found}")
    cycle = Cycle(name, times, speeds, grades, description or f"user schedule {label}")
    return _note_start(cycle, f"{label}: line {rows[0][0]}, column {speed_col}", rows[0][1][speed_col])


def _check_header(header: list[str], where: str) -> tuple[str, str | None]:
    """Validate header names; return (speed column, grade column or None)."""
    found = f"found columns {', '.join(header)}"
    dup = sorted({c for c in header if c and header.count(c) > 1})
    if dup:
        raise InputError(f"{where}, column {dup[0]}: expected each column once, {found}")
    if "time_s" not in header:
        raise InputError(f"{where}, column time_s: expected a time_s column, {found}")
    speed = [c for c in header if c in SPEED_COLUMNS]
    if not speed:
        raise InputError(f"{where}: expected exactly one speed column "
                         f"({', '.join(SPEED_COLUMNS)}), {found}")
    if len(speed) > 1:
        raise InputError(f"{where}, columns {' and '.join(speed)}: expected exactly one "
                         f"speed column, found {len(speed)}")
    grade = "grade_pct" if "grade_pct" in header else None
    used = ["time_s", speed[0]] + ([grade] if grade else [])
    others = [(i, c) for i, c in enumerate(header) if c not in used]
    misread = [c for _, c in others if c.startswith(GRADE_PREFIXES)] if grade is None else []
    if misread:
        raise InputError(f"{where}, column {misread[0]}: expected the road grade as grade_pct (rise / run x 100) "
                         f"beside time_s and one speed column ({', '.join(SPEED_COLUMNS)}); a grade in another "
                         "unit or spelling is not read, and the road would be flat: convert or rename the "
                         "column, or delete it")
    if others:
        names = [c or f"{i + 1} (no name)" for i, c in others]
        warn_user(InputWarning(f"{where}: column{'s' if len(names) > 1 else ''} {', '.join(names)} "
                                   f"ignored: isasim reads {', '.join(used)} only"))
    return speed[0], grade


def _number(cell: str, where: str) -> float:
    """Cell as a finite float, else InputError naming `where`."""
    try:
        x = float(cell)
    except ValueError:
        raise InputError(f"{where}: expected a number, found {cell!r}") from None
    if not math.isfinite(x):
        raise InputError(f"{where}: expected a finite number, found {cell!r}")
    return x
