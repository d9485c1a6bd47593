"""Result-like objects rebuilt from a saved run directory (for ``isasim plot``).

Two layouts are read:

* a reproduce directory: ``summary.json`` with ``"runs"`` (run key -> summary) and
  ``<run>_timeseries.csv`` per run;
* a single ``isasim run --out`` directory: ``summary.json`` (one summary) and
  ``timeseries.csv``.

A :class:`SavedResult` has what the figure functions read: ``series`` (numpy arrays
from the CSV), ``summary()``, ``energy_audit()`` (from the summary's ``audit_*_MJ``
terms), ``meta``, ``vehicle`` (loaded by the summary's vehicle name unless given),
``vehicle_name`` and ``cycle_name``.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import InputError

_INT_COLUMNS = ("gear", "engine_state", "pm_mode")


@dataclass
class SavedResult:
    """A run read back from its time-series CSV and its summary."""

    series: dict
    saved_summary: dict
    vehicle: object = field(default=None, repr=False)
    meta: dict = field(default_factory=dict)

    @property
    def vehicle_name(self) -> str:
        return str(self.saved_summary.get("vehicle", "?"))

    @property
    def cycle_name(self) -> str:
        return str(self.saved_summary.get("cycle", "?"))

    def summary(self) -> dict:
        return dict(self.saved_summary)

    def energy_audit(self) -> dict:
        """The audit terms [J] as saved in the summary (``audit_<term>_MJ``) and the relative error."""
        s = self.saved_summary
        out = {k[len("audit_"):-len("_MJ")] + "_J": (v or 0.0) * 1e6 for k, v in s.items()
               if k.startswith("audit_") and k.endswith("_MJ")}
        if "fuel_J" not in out:
            raise InputError("summary.json has no energy audit terms (audit_*_MJ)")
        out["rel_error"] = s.get("energy_audit_rel_error") or 0.0
        return out


def read_series(path: Path) -> dict:
    """The columns of a saved time-series CSV as numpy arrays (gear, modes as int, lock-up as bool)."""
    try:
        frame = pd.read_csv(path)
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: cannot read the time series ({exc})") from None
    for col in ("time_s", "speed_m_s", "schedule_speed_m_s", "engine_speed_rad_s", "engine_torque_Nm",
                "fuel_rate_kg_s"):
        if col not in frame.columns:
            raise InputError(f"{path}: column {col} missing: not an isasim time series")
    out = {}
    for col in frame.columns:
        arr = frame[col].to_numpy()
        if col in _INT_COLUMNS:
            arr = arr.astype(np.int64)
        elif col == "lockup":
            arr = arr.astype(bool)
        else:
            arr = arr.astype(np.float64)
        out[col] = arr
    return out


def _vehicle(name, override, cache):
    from ..vehicle import load_vehicle
    key = override if override is not None else name
    if key not in cache:
        try:
            cache[key] = load_vehicle(key)
        except InputError as exc:
            raise InputError(f"vehicle {key!r} of the saved run cannot be loaded for the maps ({exc}); "
                             "pass --vehicle NAME_OR_TOML") from None
    return cache[key]


def _result(csv_path: Path, summary: dict, vehicle_override, cache) -> SavedResult:
    series = read_series(csv_path)
    veh = _vehicle(summary.get("vehicle"), vehicle_override, cache)
    t = series["time_s"]
    meta = {"sample_dt_s": float(np.median(np.diff(t))) if t.size > 1 else 1.0,
            "dt_s": summary.get("time_step_s"), "duration_s": summary.get("duration_s"),
            "wall_time_s": summary.get("wall_time_s"), "hybrid": "soc" in series}
    return SavedResult(series=series, saved_summary=summary, vehicle=veh, meta=meta)


def load_saved(directory, vehicle=None):
    """Read a saved run directory.  Returns ``(kind, results, report)``.

    ``kind`` is ``"reproduce"`` (``results``: run key -> :class:`SavedResult`, ``report`` the
    summary.json content) or ``"run"`` (``results``: ``{"run": SavedResult}``, ``report``
    None).  ``vehicle`` overrides the vehicle named in the summary (needed for a user TOML).
    Raises :class:`InputError` for a directory that is neither.
    """
    d = Path(directory)
    path = d / "summary.json"
    if not d.is_dir():
        raise InputError(f"{d}: no such directory")
    if not path.is_file():
        raise InputError(f"{d}: no summary.json: not an 'isasim run --out' or 'isasim reproduce' directory")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: cannot read ({exc})") from None
    cache = {}
    if isinstance(doc, dict) and isinstance(doc.get("runs"), dict):
        results = {}
        for key, summary in doc["runs"].items():
            csv = d / f"{key}_timeseries.csv"
            if not csv.is_file():
                raise InputError(f"{csv}: missing (listed in {path})")
            results[key] = _result(csv, summary, vehicle, cache)
        return "reproduce", results, doc
    if isinstance(doc, dict) and "vehicle" in doc and "fuel_kg" in doc:
        csv = d / "timeseries.csv"
        if not csv.is_file():
            raise InputError(f"{csv}: missing")
        return "run", {"run": _result(csv, doc, vehicle, cache)}, None
    raise InputError(f"{path}: neither a run summary nor a reproduce summary")
