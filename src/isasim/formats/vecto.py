"""VECTO driving cycles (``.vdri``): target speed over distance with stop times, or over time.

VECTO (the European Commission's Vehicle Energy Consumption calculation TOol) writes its
cycles in *VECTO-CSV*: comma-separated, ``.`` as decimal mark, ``#`` starts a comment, a header
row of column identifiers, each optionally in angle brackets and followed by its unit in
square brackets (``<s>,<v>,<grad>,<stop>`` or ``s [m], v [km/h], stop [s], grad [%]``).
Columns read here (others, e.g. ``Padd``, ``PTO``, ``Aux_*``, are ignored):

==========  ======  ===========================================================
``s``       m       travelled distance, strictly increasing (distance-based)
``t``       s       time, strictly increasing (time-based; ``s`` is then ignored, as in VECTO)
``v``       km/h    target speed, >= 0
``grad``    %       road gradient, optional (0 when absent)
``stop``    s       stop time, required for distance-based cycles, >= 0
==========  ======  ===========================================================

A unit given in the header must be the one above.  A time-based cycle is read as is.

Distance-based cycles: conversion to a time-based schedule
----------------------------------------------------------
A distance-based cycle says *where* the vehicle should drive *how fast*, not when: VECTO's
driver model accelerates and brakes within limits (its ``.vacc`` file).  isasim's driver
follows a speed-versus-time schedule, so the cycle is first turned into one, with these
rules (isasim's reading of the VECTO manual; docs/FORMATS.md):

* Row ``k``'s target speed ``v_k`` holds from ``s_k`` to ``s_{k+1}`` (piecewise constant in
  distance).  A row with ``v_k = 0`` is a point where the vehicle comes to rest; from there
  the target is that of the next row with a positive speed.
* A row with ``stop_k > 0`` is a stop: the vehicle comes to rest at ``s_k``, stands for
  ``stop_k`` seconds, then accelerates toward ``v_k`` (or the next positive target).  As in
  VECTO, a first row with ``v = 0`` and ``stop = 0`` gets a 1 s stop.
* The vehicle starts at rest if the first row is a stop, else at the first target speed
  (VECTO starts a cycle at its first target speed; an isasim run refuses that, naming the
  first row: :func:`isasim.cycles.check_at_rest`), and ends at ``s`` of the last row.
* **Acceleration assumption**: the vehicle accelerates at a constant ``a`` (default
  :data:`ACCEL_M_S2` = 1.0 m/s^2) until it reaches the target, and brakes at a constant
  ``d`` (default :data:`DECEL_M_S2` = 1.0 m/s^2) so as to reach a lower target (or rest)
  exactly where it begins, never before (look-ahead).  The speed profile is the fastest one
  under the targets with those limits: a forward pass ``u_{k+1}^2 <= u_k^2 + 2 a L_k`` and a
  backward pass ``u_k^2 <= u_{k+1}^2 + 2 d L_k`` over the row boundaries, ``u_k`` capped by
  the targets on either side, then in each segment of length ``L``: accelerate from ``u_a``
  to ``v_p``, cruise at ``v_p``, brake to ``u_b``, with
  ``v_p = min(V, sqrt((2 a d L + d u_a^2 + a u_b^2) / (a + d)))``.
* Each phase has constant acceleration, so speed is linear in time between the schedule's
  samples (a :class:`~isasim.cycles.Cycle`'s own interpolation) and the time of a phase of
  length ``ds`` between speeds ``v1`` and ``v2`` is ``2 ds / (v1 + v2)``: the schedule's
  distance (trapezoidal) equals the cycle's ``s_last - s_first`` to rounding, and each stop
  is two samples at rest exactly ``stop_k`` apart.
* Grade: each row's gradient at its distance, linear in distance between rows, evaluated at
  every sample (a Cycle's grade is linear in time between samples).

:func:`load` takes other limits (``accel_m_s2``, ``decel_m_s2``); ``isasim run`` uses the
defaults.  Writing: :func:`time_text` (``<t>,<v>,<grad>``, round trip to 1e-6 km/h and %),
:func:`distance_rows` / :func:`distance_text` (a schedule as a distance-based cycle: one row
per sample while moving, each standstill one row with ``v = 0`` and its duration as stop time).
"""
from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from ..cycles import Cycle, _note_start
from ..errors import InputError, InputWarning, warn_user
from ..units import KMH_TO_M_S
from ._rows import FIELDS, build_cycle, check_rows, data_lines, empty_file, need_cells, numbers

ACCEL_M_S2 = 1.0      # constant acceleration toward a higher target (isasim's choice, see module)
DECEL_M_S2 = 1.0      # constant deceleration toward a lower target or a stop
FIRST_STOP_S = 1.0    # VECTO: a first row at 0 km/h with stop time 0 stands 1 s
#: Column identifier -> unit expected when the header gives one.
UNITS = {"s": "m", "t": "s", "v": "km/h", "grad": "%", "stop": "s"}
WHAT = "a VECTO cycle header (<s>,<v>,<stop>[,<grad>] or <t>,<v>[,<grad>]) and rows of numbers"
_CELL = re.compile(r"^<?\s*([A-Za-z_][A-Za-z0-9_\-]*)\s*>?\s*(?:\[([^\]]*)\])?$")


def _strip_comments(text: str) -> str:
    return "\n".join(line.split("#", 1)[0] for line in text.splitlines())


def header(line: str) -> dict[str, tuple[int, str | None]]:
    """Column identifier (lower case) -> (index, unit or None) of a VECTO-CSV header line."""
    out = {}
    for i, cell in enumerate(line.split(",")):
        m = _CELL.match(cell.strip())
        if m and m[1].lower() not in out:
            out[m[1].lower()] = (i, None if m[2] is None else m[2].strip())
    return out


def looks_like(lines: list[tuple[int, str]]) -> bool:
    """Whether the first data line is a VECTO cycle header (a ``v`` and an ``s`` or ``t`` column)."""
    if not lines:
        return False
    cols = header(_strip_comments(lines[0][1]))
    return "v" in cols and ("s" in cols or "t" in cols)


def load(path, accel_m_s2: float = ACCEL_M_S2, decel_m_s2: float = DECEL_M_S2) -> Cycle:
    """Read a VECTO cycle file; a distance-based one converted with these limits [m/s^2]."""
    from ..cycles import _read_text
    path = Path(path)
    return parse(_read_text(path), str(path), path.stem, accel_m_s2, decel_m_s2)


def parse(text: str, label: str, name: str, accel_m_s2: float = ACCEL_M_S2,
          decel_m_s2: float = DECEL_M_S2) -> Cycle:
    """The schedule in VECTO-CSV ``text`` (see the module); ``label`` starts every error message."""
    for what, x in (("accel_m_s2", accel_m_s2), ("decel_m_s2", decel_m_s2)):
        if not (isinstance(x, (int, float)) and math.isfinite(x) and 0.05 <= x <= 20.0):
            raise InputError(f"{what}: expected an acceleration from 0.05 to 20 m/s^2, found {x!r}")
    lines = data_lines(_strip_comments(text), comment=None)
    if not lines:
        raise empty_file(label, WHAT)
    head_line, head = lines[0]
    cols = header(head)
    where = f"{label}: line {head_line}"
    for key, (_, unit) in cols.items():
        if key in UNITS and unit is not None and unit.replace(" ", "").lower() != UNITS[key].lower():
            raise InputError(f"{where}, column {key}: expected unit [{UNITS[key]}], found [{unit}]")
    if "v" in cols and not ("s" in cols or "t" in cols):
        raise InputError(f"{where}: expected a <t> column (time [s]) or an <s> column (distance [m]), found "
                         f"columns {head.strip()!r}; a cycle with neither, which VECTO reads as 1 Hz, is not "
                         "read: add <t> (docs/FORMATS.md)")
    if "v" not in cols or not ("s" in cols or "t" in cols):
        raise InputError(f"{where}: expected {WHAT}, found columns {head.strip()!r}")
    axis = "t" if "t" in cols else "s"
    used = [axis, "v"] + (["stop"] if axis == "s" else []) + (["grad"] if "grad" in cols else [])
    if axis == "s" and "stop" not in cols:
        raise InputError(f"{where}: expected a <stop> column (stop time [s]), required in a distance-based "
                         f"cycle, found columns {head.strip()!r}")
    cells = [c.strip() for c in head.split(",")]
    ignored = [cells[i] for key, (i, _) in cols.items() if key not in used and not (key == "s" and axis == "t")]
    if ignored:
        warn_user(InputWarning(
            f"{label}: column{'s' if len(ignored) > 1 else ''} {', '.join(ignored)} ignored: isasim reads "
            f"{', '.join(used)} only (auxiliary power such as Padd is not added to the engine's load; "
            "docs/FORMATS.md)"))
    index = {key: cols[key][0] for key in used}
    width = max(index.values()) + 1
    names = [c.strip() for c in head.split(",")][:width]
    rows, stops = [], []
    for lineno, line in lines[1:]:
        cells = [c.strip() for c in line.split(",")]
        at = f"{label}: line {lineno}"
        need_cells(cells, width, names, at)
        vals = numbers(cells, {i: k for k, i in index.items()}, at)
        g = vals[index["grad"]] if "grad" in index else 0.0
        text_of = {"time_s": cells[index[axis]], "speed_m_s": cells[index["v"]],
                   "grade_rad": cells[index["grad"]] if "grad" in index else "0"}
        rows.append((lineno, vals[index[axis]], vals[index["v"]] * KMH_TO_M_S,
                     math.atan(g / 100.0), text_of))
        if axis == "s":
            text_of["stop"] = cells[index["stop"]]
            stops.append(vals[index["stop"]])
            if stops[-1] < 0.0:
                raise InputError(f"{at}, column stop: expected a stop time >= 0 s, found {cells[index['stop']]}")
    columns = dict(zip(FIELDS, (axis, "v", "grad")))
    if axis == "t":
        return build_cycle(label, name, rows, columns, f"VECTO time-based cycle {label}")
    s, v, g = (np.asarray(a) for a in check_rows(label, rows, columns, {"increasing": "s strictly increasing"}))
    t, speed, grade = distance_to_time(s, v, g, np.asarray(stops), accel_m_s2, decel_m_s2,
                                       lambda k, msg: InputError(f"{label}: line {rows[k][0]}: {msg}"))
    n_stops = int(np.count_nonzero(_stop_times(v, np.asarray(stops)) > 0))
    cycle = Cycle(name, t, speed, grade,
                  f"VECTO distance-based cycle {label}: {s[-1] - s[0]:.0f} m, {n_stops} stops, converted at "
                  f"{accel_m_s2:g} m/s^2 acceleration and {decel_m_s2:g} m/s^2 deceleration (docs/FORMATS.md)")
    lineno, *_, first = rows[0]
    return _note_start(cycle, f"{label}: line {lineno}, columns v and stop", f"{first['speed_m_s']} and "
                       f"{first['stop']}", "v = 0 or a stop time > 0 on the first row")


def _stop_times(v, stop):
    """Stop time of each row, with VECTO's 1 s for a first row at rest with none given."""
    out = np.array(stop, dtype=np.float64)
    if v[0] == 0.0 and out[0] == 0.0:
        out[0] = FIRST_STOP_S
    return out


def distance_to_time(s, v, grade, stop, accel=ACCEL_M_S2, decel=DECEL_M_S2, error=None):
    """Time, speed and grade samples of a distance-based cycle (rules: module docstring).

    ``s`` [m] strictly increasing, ``v`` [m/s] >= 0 targets, ``grade`` [rad] and ``stop`` [s]
    per row; ``error(k, message)`` makes the exception for a problem at row ``k`` (a segment
    with no positive target after it).  Returns ``(time_s, speed_m_s, grade_rad)`` arrays.
    """
    fail = error or (lambda k, msg: InputError(f"row {k + 1}: {msg}"))
    n = len(s)
    seg_len = np.diff(s)
    target = np.empty(n - 1)
    ahead = v[n - 1]
    for k in range(n - 2, -1, -1):
        ahead = v[k] if v[k] > 0.0 else ahead
        target[k] = ahead
        if ahead <= 0.0:
            raise fail(k, f"expected a positive target speed on this row or a later one to drive the "
                          f"{seg_len[k]:g} m to s = {s[k + 1]:g} m, found none")
    dwell = _stop_times(v, stop)
    cap = np.minimum(np.append(target, np.inf), np.insert(target, 0, np.inf))
    cap[(v == 0.0) | (dwell > 0.0)] = 0.0
    u = cap.copy()
    for k in range(n - 1):                          # forward: acceleration limit
        u[k + 1] = min(u[k + 1], math.sqrt(u[k] ** 2 + 2.0 * accel * seg_len[k]))
    for k in range(n - 2, -1, -1):                  # backward: braking limit (look-ahead)
        u[k] = min(u[k], math.sqrt(u[k + 1] ** 2 + 2.0 * decel * seg_len[k]))

    t_out, s_out, v_out = [0.0], [s[0]], [u[0]]

    def add(ds, v_end, dt=None):
        dt = 2.0 * ds / (v_out[-1] + v_end) if dt is None else dt
        t_out.append(t_out[-1] + dt)
        s_out.append(s_out[-1] + ds)
        v_out.append(v_end)

    for k in range(n - 1):
        if dwell[k] > 0.0:
            add(0.0, 0.0, dwell[k])
        ua, ub, length = u[k], u[k + 1], seg_len[k]
        vp = min(target[k], math.sqrt((2.0 * accel * decel * length + decel * ua ** 2 + accel * ub ** 2)
                                      / (accel + decel)))
        vp = max(vp, ua, ub)
        s_acc = min(length, (vp ** 2 - ua ** 2) / (2.0 * accel))
        s_dec = min(length - s_acc, (vp ** 2 - ub ** 2) / (2.0 * decel))
        phases = [p for p in ((s_acc, vp), (length - s_acc - s_dec, vp), (s_dec, ub)) if p[0] > 1e-9 * length]
        for ds, v_end in phases[:-1]:
            add(ds, v_end)
        add(s[k + 1] - s_out[-1], ub)              # the last phase ends at the row: exact distance
    if dwell[n - 1] > 0.0:
        add(0.0, 0.0, dwell[n - 1])
    s_out = np.array(s_out)
    return np.array(t_out), np.array(v_out), np.interp(s_out, s, grade)


def time_text(cycle: Cycle) -> str:
    """``cycle`` as a time-based VECTO cycle: ``<t> [s],<v> [km/h],<grad> [%]``."""
    lines = [f"# {cycle.description or cycle.name}".replace("\n", " "), "<t> [s],<v> [km/h],<grad> [%]"]
    lines += [f"{t:.10g},{v / KMH_TO_M_S:.6f},{100.0 * math.tan(g):.6f}"
              for t, v, g in zip(cycle.time_s, cycle.speed_m_s, cycle.grade_rad)]
    return "\n".join(lines) + "\n"


def distance_rows(cycle: Cycle):
    """``cycle`` as distance-based rows ``(s [m], v [km/h], grad [%], stop [s])``.

    Distance is the schedule's trapezoidal integral; each run of samples at rest becomes one
    row with ``v = 0`` and the run's duration as stop time; every other sample one row.
    """
    t, v, g = cycle.time_s, cycle.speed_m_s, cycle.grade_rad
    s = np.concatenate(([0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))))
    rows = []
    i = 0
    while i < len(t):
        j = i
        while j + 1 < len(t) and v[i] == 0.0 and v[j + 1] == 0.0:
            j += 1
        rows.append((s[i], v[i] / KMH_TO_M_S, 100.0 * math.tan(g[i]), t[j] - t[i]))
        i = j + 1
    return rows


def distance_text(cycle: Cycle) -> str:
    """``cycle`` as a distance-based VECTO cycle (:func:`distance_rows`), 4 decimals."""
    lines = [f"# {cycle.description or cycle.name}".replace("\n", " "), "<s> [m],<v> [km/h],<grad> [%],<stop> [s]"]
    lines += [f"{s:.4f},{v:.4f},{g:.4f},{stop:.4f}" for s, v, g, stop in distance_rows(cycle)]
    return "\n".join(lines) + "\n"


__all__ = ["ACCEL_M_S2", "DECEL_M_S2", "load", "parse", "distance_to_time", "time_text",
           "distance_rows", "distance_text"]
