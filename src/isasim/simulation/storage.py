"""A :class:`~isasim.Result` on disk: :meth:`Result.save(dir) <isasim.Result.save>` and :meth:`Result.load(dir)
<isasim.Result.load>`.

A saved run is a directory of three files (docs/OUTPUT.md):

* ``summary.json``: :meth:`~isasim.Result.summary` as strict JSON (a non-finite number as
  ``null``), for people and other tools; :func:`load` does not read it;
* ``timeseries.parquet``: the time series, one column per ``series`` key with its dtype
  (float64; int64 ``gear``, ``engine_state``, ``pm_mode``; bool ``lockup``);
* ``result.json``: everything else :func:`load` needs, so that the loaded Result's
  ``summary()`` and ``energy_audit()`` equal the saved run's: the names, ``totals``,
  ``initial_state``, ``final_state``, ``meta``, ``fuel_correction_kg``, the column names,
  and the vehicle as its validated document (``Vehicle.doc``, the merged TOML with any
  ``extends``), its source and the folder its relative table paths are read from.
  Numbers are written with Python's shortest round-trip repr, so they read back
  bit for bit (a non-finite one as ``NaN``/``Infinity``).

The vehicle is rebuilt from its document, so a run reads back with the parameters it
ran with even if its TOML file changed since (the CSV tables are read again).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import __version__
from ..errors import InputError
from ..io import json_text, read_json, saved_directory, staged_directory, write_files

FORMAT = "isasim-result"
FORMAT_VERSION = 2          # 2: the series ends with the final state and has interval_s (1: neither)
READS_VERSIONS = (1, 2)
SUMMARY_FILE = "summary.json"
SERIES_FILE = "timeseries.parquet"
RECORD_FILE = "result.json"
#: The files of a saved run, as :func:`isasim.io.check_outputs` wants them.
FILES = (SUMMARY_FILE, SERIES_FILE, RECORD_FILE)

_DICTS = ("totals", "initial_state", "final_state", "meta")


def save(result, directory, force=False) -> list[Path]:
    """Write ``result`` as the directory ``directory`` (created if needed); return the paths written.

    The directory is written as a whole (:func:`isasim.io.staged_directory`): it is either
    absent, the previous output or the new one, never a mix.  Raises :class:`InputError` if
    it exists and ``force`` is false, if it holds files isasim did not write, or if it
    cannot be written; nothing is changed then.
    """
    with staged_directory(directory, force, FILES) as tmp:
        write(result, tmp)
    return [Path(directory) / name for name in FILES]


def write(result, directory) -> list[Path]:
    """Write ``result``'s files into ``directory`` (file by file; see :func:`save`); return their paths."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_arrays([_arrow_column(pa, col) for col in result.series.values()],
                                 names=list(result.series))
    record = {"format": FORMAT, "format_version": FORMAT_VERSION, "isasim_version": __version__,
              "vehicle_name": result.vehicle_name, "cycle_name": result.cycle_name,
              "fuel_correction_kg": result.fuel_correction_kg,
              **{name: getattr(result, name) for name in _DICTS},
              "series_columns": list(result.series), "vehicle": _vehicle_record(result.vehicle)}
    return write_files(directory, {SUMMARY_FILE: result.summary(),
                                   SERIES_FILE: lambda path: _write_parquet(pa, pq, table, path),
                                   RECORD_FILE: json_text(record, allow_nan=True)}, force=True)


def _write_parquet(pa, pq, table, path):
    """``pq.write_table``, dictionary-encoding only the integer and boolean columns (gear, engine
    state, mode, lock-up): Arrow's default tries a dictionary for every column, which for the
    float columns costs memory and size for nothing (a 1400 s run: 4.29 -> 3.66 MB, 27 -> 17 MiB
    of RSS to write it); then Arrow's allocator is asked to give back the pages it kept (about
    9 MiB).  Issue 12: `isasim reproduce`'s peak RSS."""
    discrete = [f.name for f in table.schema if pa.types.is_integer(f.type) or pa.types.is_boolean(f.type)]
    pq.write_table(table, path, use_dictionary=discrete)
    pa.default_memory_pool().release_unused()


def _vehicle_record(vehicle):
    if vehicle is None:
        return None
    base = vehicle.base_dir
    return {"name": vehicle.name, "source": vehicle.source,
            "base_dir": None if base is None else str(Path(base).resolve()), "document": vehicle.doc}


def load(directory, vehicle=None):
    """The :class:`~isasim.Result` saved in ``directory`` by :func:`save`.

    ``vehicle`` (a :class:`~isasim.Vehicle`, packaged name or TOML path) replaces the
    saved vehicle, e.g. when a table file it reads has moved.  Raises
    :class:`InputError` naming the file for a missing directory or file, a file that
    is not an isasim result, or a garbled one.
    """
    from .result import Result

    d = saved_directory(directory, "a run directory (Result.save, 'isasim run --out')")
    path = d / RECORD_FILE
    if not path.is_file():
        raise InputError(f"{d}: no {RECORD_FILE}: not a run saved by isasim (Result.save, 'isasim run --out')")
    record = read_json(path)
    if not isinstance(record, dict) or record.get("format") != FORMAT:
        raise InputError(f"{path}: not an isasim result (expected \"format\": \"{FORMAT}\")")
    version = record.get("format_version")
    if version not in READS_VERSIONS:
        raise InputError(f"{path}: format_version {version!r}: this isasim reads versions "
                         f"{', '.join(map(str, READS_VERSIONS))}")
    for key in _DICTS:
        if not isinstance(record.get(key), dict):
            raise InputError(f"{path}: {key}: missing or not an object")
    for key in ("vehicle_name", "cycle_name"):
        if not isinstance(record.get(key), str):
            raise InputError(f"{path}: {key}: missing or not a string")
    correction = record.get("fuel_correction_kg", 0.0)
    if isinstance(correction, bool) or not isinstance(correction, (int, float)):
        raise InputError(f"{path}: fuel_correction_kg: expected a number, got {correction!r}")
    series = _read_series(d / SERIES_FILE, record.get("series_columns"), path)
    if version == 1 and "interval_s" not in series:
        # a version-1 series has no final-state row: every row starts an interval, the last one maybe short
        series["interval_s"] = _version1_intervals(record["meta"], len(series.get("time_s", ())), path)
    veh = _vehicle(record.get("vehicle"), vehicle, path)
    hybrid_run = bool(record["meta"].get("hybrid"))
    if vehicle is not None and veh.is_hybrid != hybrid_run:
        kind = {True: "a hybrid", False: "a conventional vehicle"}
        raise InputError(f"{path}: the run is of {kind[hybrid_run]} ({record['vehicle_name']}), the vehicle given "
                         f"to read it with, {veh.name}, is {kind[veh.is_hybrid]}: expected one of the same kind "
                         "(or none: the run's own)")
    if vehicle is not None and veh.name != record["vehicle_name"]:
        from ..errors import InputWarning, warn_user
        warn_user(InputWarning(
            f"{path}: the run is of {record['vehicle_name']}, read with the vehicle {veh.name}: its figures' maps "
            "and limits, and its energy audit's vehicle terms, are that vehicle's (give the run's own vehicle file, "
            "moved, to keep them the run's)"))
    return Result(vehicle_name=record["vehicle_name"], cycle_name=record["cycle_name"], series=series,
                  **{key: record[key] for key in _DICTS}, vehicle=veh, fuel_correction_kg=float(correction))


def _arrow_column(pa, values):
    """A numpy column as an Arrow array over the same memory (booleans bit-packed).

    ``pa.array`` would do it too, but it imports pandas to ask whether the column is a pandas
    object: 60 MiB and 0.3 s for a run that never builds a DataFrame (issue 12)."""
    a = np.ascontiguousarray(values)
    if a.dtype == np.bool_:
        return pa.Array.from_buffers(pa.bool_(), a.size, [None, pa.py_buffer(np.packbits(a, bitorder="little"))])
    return pa.Array.from_buffers(pa.from_numpy_dtype(a.dtype), a.size, [None, pa.py_buffer(a)])


def _read_series(path: Path, columns, record_path: Path) -> dict:
    import pyarrow as pa
    import pyarrow.parquet as pq

    if not isinstance(columns, list) or not all(isinstance(c, str) for c in columns):
        raise InputError(f"{record_path}: series_columns: missing or not a list of names")
    if not path.is_file():
        raise InputError(f"{path}: missing (the time series of {record_path})")
    try:
        table = pq.read_table(path)
    except (OSError, ValueError, pa.ArrowException) as exc:
        raise InputError(f"{path}: cannot read the time series ({exc})") from None
    missing = [c for c in columns if c not in table.column_names]
    if missing:
        raise InputError(f"{path}: column {missing[0]} missing (listed in {record_path.name})")
    return {name: table.column(name).to_numpy() for name in columns}


def _version1_intervals(meta, n_rows, record_path: Path):
    """The interval lengths [s] of a version-1 series (no final-state row): as :func:`interval_lengths`
    of the run's settings, without its last (empty) entry."""
    from .simulate import interval_lengths
    try:
        dt = float(meta["dt_s"])
        n_steps = int(round(float(meta["duration_s"]) / dt))
        per_row = max(1, int(round(float(meta["sample_dt_s"]) / dt)))
    except (KeyError, TypeError, ValueError, ZeroDivisionError, OverflowError):
        raise InputError(f"{record_path}: meta: dt_s, sample_dt_s and duration_s must be numbers") from None
    span = interval_lengths(n_steps, per_row, dt)[:-1]
    if span.size != n_rows:
        raise InputError(f"{record_path}: {n_rows} time-series rows, but the run's settings give {span.size}")
    return span


def _vehicle(saved, override, record_path: Path):
    from ..vehicle import from_document, load_vehicle

    if override is not None:
        return load_vehicle(override)
    if saved is None:
        return None
    if not isinstance(saved, dict) or not isinstance(saved.get("document"), dict):
        raise InputError(f"{record_path}: vehicle: expected an object with the vehicle's \"document\"")
    base = saved.get("base_dir")
    try:
        return from_document(saved["document"], str(saved.get("source", record_path)),
                             Path(base) if base else None)
    except InputError as exc:
        raise InputError(f"{record_path}: the run's vehicle cannot be rebuilt ({exc}); "
                         "pass another (Result.load(dir, vehicle=...), isasim plot --vehicle NAME_OR_TOML)") from None


__all__ = ["save", "write", "load", "FILES", "FORMAT", "FORMAT_VERSION"]
