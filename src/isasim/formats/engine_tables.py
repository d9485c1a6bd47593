"""Engine tables from VECTO files or CSV with units in the column names: fuel map, full-load and
motoring (friction) curves, as used by a vehicle TOML's ``[engine]`` table keys.

A vehicle's ``fuel_map``, ``fuel_map_full_load``, ``full_load`` and ``friction`` keys name a
CSV file (``package:NAME`` or a path relative to the TOML file, :mod:`isasim.schema`), in any
of these layouts, told apart by the header row (the first line that is neither blank nor a
``#`` comment); the file extension is not used:

* isasim's: ``speed_rad_s,torque_Nm,fuel_kg_s`` (and ``friction_torque_Nm``) as packaged;
* the same with other units in the names: ``speed_rpm``; ``fuel_g_s``, ``fuel_g_h``,
  ``fuel_kg_h``;
* a VECTO fuel consumption map (``.vmap``): ``engine speed [rpm], torque [Nm], fuel
  consumption [g/h]``;
* a VECTO full-load and drag curve (``.vfld``): ``engine speed [rpm], full load torque [Nm],
  motoring torque [Nm][, PT1 [s]]``: ``torque_Nm`` is read from the full-load column and
  ``friction_torque_Nm`` is minus the motoring torque (VECTO's is negative, a drag; isasim's
  friction is a positive drag torque).

Names are matched case-insensitively, with angle brackets dropped and spaces normalised
(``<engine speed> [1/min]`` works too: ``1/min`` is rpm).  Other columns are ignored.

Fuel maps: a VECTO map must cover the whole engine range, down to the motoring curve, so it
holds points at zero and negative torque with zero fuel.  isasim's engine takes its motoring
torque from the ``friction`` table and its light-load fuel from the map's Willans line
(:mod:`isasim.components.engine_map`), so rows with torque <= 0 or fuel <= 0 are dropped when
a fuel map is read; at least two rows at positive torque must remain at each speed.

Errors (:class:`~isasim.errors.InputError`) name the file, line and column and say what was
expected: a missing column (with the names accepted), a row with too few cells, a cell that
is not a finite number, an empty file or fewer than 2 data rows, and (with ``axes``, as a
vehicle's keys read them) a curve's speed not strictly increasing (its rows are never sorted:
a curve out of order is refused), or a fuel map's point (speed, torque) given twice (a map is a
set of points, in any order).
"""
from __future__ import annotations

import csv
import re
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..units import RPM_TO_RAD_S
from ._rows import check_axes, data_lines, empty_file, need_cells, numbers

G_H_TO_KG_S = 1e-3 / 3600.0
#: Column wanted -> accepted header names (normalised, :func:`normalise`) -> factor to its unit.
ALIASES = {
    "speed_rad_s": {"speed_rad_s": 1.0, "speed_rpm": RPM_TO_RAD_S, "engine speed [rpm]": RPM_TO_RAD_S,
                    "engine speed [1/min]": RPM_TO_RAD_S, "engine speed [rad/s]": 1.0},
    "torque_Nm": {"torque_nm": 1.0, "torque [nm]": 1.0, "full load torque [nm]": 1.0},
    "fuel_kg_s": {"fuel_kg_s": 1.0, "fuel_g_s": 1e-3, "fuel_g_h": G_H_TO_KG_S, "fuel_kg_h": 1.0 / 3600.0,
                  "fuel consumption [g/h]": G_H_TO_KG_S},
    "friction_torque_Nm": {"friction_torque_nm": 1.0, "motoring torque [nm]": -1.0},
}
VMAP_HEADER = "engine speed [rpm], torque [Nm], fuel consumption [g/h]"
VFLD_HEADER = "engine speed [rpm], full load torque [Nm], motoring torque [Nm]"


def normalise(name: str) -> str:
    """A header cell in the form :data:`ALIASES` uses: lower case, no ``<>``, single spaces,
    ``name [unit]`` with the unit's spaces, ``*`` and ``·`` removed."""
    name = re.sub(r"\s+", " ", name.replace("<", "").replace(">", "").strip().lower())
    m = re.match(r"^(.*?)\s*\[(.*)\]$", name)
    if not m:
        return name
    return f"{m[1]} [{re.sub(r'[ *·]', '', m[2])}]"


def read_engine_table(path, columns, axes=()) -> dict[str, np.ndarray]:
    """The ``columns`` (keys of :data:`ALIASES`) of an engine table file, in isasim's units.

    ``axes``: the columns that must be in order, row by row (:func:`._rows.check_axes`; all
    rows, before any is dropped).  Fuel maps (``fuel_kg_s`` among ``columns``) drop their rows
    at torque <= 0 or fuel <= 0 (module docstring).  Raises :class:`InputError` naming the
    file, line and column.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read ({exc})") from None
    lines = data_lines(text)
    if not lines:
        raise empty_file(path, "a header row (" + ", ".join(columns) + ") and at least 2 data rows")
    head_line, head = lines[0]
    names = [normalise(c) for c in next(csv.reader([head]))]
    index, factor = {}, {}
    for col in columns:
        found = [(names.index(a), f) for a, f in ALIASES[col].items() if a in names]
        if not found:
            raise InputError(f"{path}: line {head_line}: expected a column {col} (accepted: "
                             f"{', '.join(ALIASES[col])}), found columns {head.strip()}")
        index[col], factor[col] = found[0]
    width = max(index.values()) + 1
    header_cells = [c.strip() for c in next(csv.reader([head]))]
    rows, texts = [], []
    for lineno, line in lines[1:]:
        cells = [c.strip() for c in next(csv.reader([line]))]
        where = f"{path}: line {lineno}"
        need_cells(cells, width, header_cells[:width], where)
        vals = numbers(cells, {i: header_cells[i] for i in index.values()}, where)
        rows.append([vals[index[c]] * factor[c] for c in columns])
        texts.append([cells[index[c]] for c in axes])
    if len(rows) < 2:
        raise InputError(f"{path}: line {lines[-1][0]}: expected at least 2 data rows, found {len(rows)}")
    data = np.array(rows, dtype=np.float64)
    out = {c: data[:, k] for k, c in enumerate(columns)}
    check_axes(str(path), tuple(axes), [n for n, _ in lines[1:]],
               {c: (out[c], [t[k] for t in texts]) for k, c in enumerate(axes)},
               {c: header_cells[index[c]] for c in axes})
    if "fuel_kg_s" in out and "torque_Nm" in out:
        keep = (out["torque_Nm"] > 0.0) & (out["fuel_kg_s"] > 0.0)
        out = {c: a[keep] for c, a in out.items()}
        if keep.sum() < 2:
            raise InputError(f"{path}: expected at least 2 rows at positive torque and fuel, found {keep.sum()}")
    return out


def _rows_text(header: str, columns) -> str:
    return header + "\n" + "".join(",".join(f"{x:.10g}" for x in row) + "\n" for row in zip(*columns))


def vmap_text(speed_rad_s, torque_Nm, fuel_kg_s, comment: str = "") -> str:
    """A fuel map (long format, isasim units) as a VECTO ``.vmap`` file (10 significant digits)."""
    head = "".join(f"# {line}\n" for line in comment.splitlines())
    return head + _rows_text(VMAP_HEADER, (np.asarray(speed_rad_s) / RPM_TO_RAD_S, torque_Nm,
                                           np.asarray(fuel_kg_s) / G_H_TO_KG_S))


def vfld_text(speed_rad_s, full_load_Nm, friction_Nm, comment: str = "") -> str:
    """Full-load and friction curves on one speed axis as a VECTO ``.vfld`` file (motoring = -friction)."""
    head = "".join(f"# {line}\n" for line in comment.splitlines())
    return head + _rows_text(VFLD_HEADER, (np.asarray(speed_rad_s) / RPM_TO_RAD_S, full_load_Nm,
                                           -np.asarray(friction_Nm)))


__all__ = ["ALIASES", "read_engine_table", "normalise", "vmap_text", "vfld_text"]
