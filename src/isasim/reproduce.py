"""Reproduce the paper's results (``isasim reproduce``), and the output helpers it shares with ``isasim run``.

For now only the conventional row of Table 2 is run (the ``hmmwv`` over
``paper-combined``); the hybrid runs are added by extending :data:`RUNS`,
:data:`PAPER` and :func:`table2_rows`.

Files written to ``out_dir``:

* ``summary.json``: ``{"table2": {row: {"fuel_kg", "mpg"}}, "paper": {"table2": ...},
  "runs": {row: <full Result.summary()>}}``;
* ``<row>_timeseries.csv``: the run's :meth:`Result.to_dataframe`, one per row.

Nothing is overwritten unless ``force`` is true, and that is checked before any
simulation runs.
"""
from __future__ import annotations

import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from .cycles import load_cycle
from .errors import InputError
from .simulation.simulate import simulate
from .vehicle import load_vehicle

#: Values quoted by the paper (Table 2).
PAPER = {"table2": {"conventional": {"fuel_kg": 3.143, "mpg": 9.54}}}

#: (row key, vehicle, cycle) of every run, in order.
RUNS = (
    ("conventional", "hmmwv", "paper-combined"),
)

#: Table 2 columns: (summary key, label, format).
TABLE2_COLUMNS = (
    ("fuel_kg", "fuel [kg]", "{:.3f}"),
    ("mpg", "fuel economy [MPG]", "{:.2f}"),
)

DEFAULT_OUT_DIR = "isasim-out"


def reproduce(out_dir=DEFAULT_OUT_DIR, force=False, *, log=None) -> dict:
    """Run every entry of :data:`RUNS`, write the results to ``out_dir`` and return summary.json's content.

    ``log(text)`` receives progress text (default: written to ``sys.stderr``).
    Raises :class:`InputError` if an output file exists and ``force`` is false,
    or ``out_dir`` cannot be created or written; nothing is written then.
    """
    if log is None:
        def log(text):
            print(text, end="", file=sys.stderr, flush=True)
    out = Path(out_dir)
    names = ["summary.json"] + [f"{key}_timeseries.csv" for key, _, _ in RUNS]
    check_outputs(out, names, force)

    runs, files = {}, {}
    for i, (key, vehicle, cycle) in enumerate(RUNS, start=1):
        log(f"[{i}/{len(RUNS)}] {key} {vehicle} on {cycle} ... ")
        start = time.perf_counter()
        result = simulate(load_vehicle(vehicle), load_cycle(cycle))
        log(f"{time.perf_counter() - start:.1f} s\n")
        runs[key] = jsonable(result.summary())
        files[f"{key}_timeseries.csv"] = result.to_dataframe()

    report = {
        "table2": {key: {col: runs[key][col] for col, _, _ in TABLE2_COLUMNS} for key in runs},
        "paper": PAPER,
        "runs": runs,
    }
    write_outputs(out, {"summary.json": report, **files}, force)
    return report


def table2_rows(report: dict) -> list[list[str]]:
    """Rows (header first) comparing ours with the paper: quantity, ours, paper, difference."""
    rows = [["", "ours", "paper", "diff"]]
    paper = report["paper"]["table2"]
    for key, ours in report["table2"].items():
        for col, label, fmt in TABLE2_COLUMNS:
            mine, ref = ours.get(col), paper.get(key, {}).get(col)
            diff = f"{100.0 * (mine - ref) / ref:+.1f} %" if mine is not None and ref else "n/a"
            rows.append([f"{key} {label}", _fmt(fmt, mine), _fmt(fmt, ref), diff])
    return rows


def format_table(rows, align=None) -> str:
    """Plain-text table; ``align`` is a string of 'l'/'r' per column (default: first left, rest right)."""
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    align = align or "l" + "r" * (len(widths) - 1)
    lines = []
    for r in rows:
        cells = [c.ljust(w) if a == "l" else c.rjust(w) for c, w, a in zip(r, widths, align)]
        lines.append("  ".join(cells).rstrip())
    return "\n".join(lines)


def _fmt(fmt, value):
    return "n/a" if value is None else fmt.format(value)


# ----------------------------------------------------------------- output helpers
def jsonable(obj):
    """``obj`` with numpy scalars/arrays turned into plain Python values and NaN/inf into None."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, np.ndarray)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def check_outputs(out_dir, names, force=False) -> None:
    """Raise :class:`InputError` unless ``names`` can be written into ``out_dir`` (created if needed).

    Creates nothing.  Without ``force`` an existing file is an error.
    """
    out = Path(out_dir)
    if out.exists():
        if not out.is_dir():
            raise InputError(f"{out}: exists and is not a directory")
        for name in names:
            path = out / name
            if path.is_dir():
                raise InputError(f"{path}: is a directory")
            if not force and os.path.lexists(path):
                raise InputError(f"{path}: already exists (use --force to overwrite)")
        if not os.access(out, os.W_OK | os.X_OK):
            raise InputError(f"{out}: directory is not writable")
        return
    parent = out.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise InputError(f"{out}: cannot create directory: {parent} is not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{out}: cannot create directory: {parent} is not writable")


def write_outputs(out_dir, files: dict, force=False) -> list[Path]:
    """Write ``files`` (name -> dict for JSON, DataFrame for CSV) into ``out_dir``; return the paths.

    Each file is written to a temporary name and then renamed, so a failure leaves
    no half-written file.  OS errors are raised as :class:`InputError`.
    """
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{out}: cannot create directory ({exc.strerror or exc})") from None
    staged, written = [], []
    try:
        for name, content in files.items():
            path = out / name
            if not force and os.path.lexists(path):
                raise InputError(f"{path}: already exists (use --force to overwrite)")
            try:
                tmp = out / f".{name}.{os.getpid()}.tmp"
                with open(tmp, "w", encoding="utf-8", newline="") as fh:
                    staged.append(tmp)
                    if isinstance(content, pd.DataFrame):
                        content.to_csv(fh, index=False)
                    else:
                        json.dump(jsonable(content), fh, indent=2, allow_nan=False)
                        fh.write("\n")
            except OSError as exc:
                raise InputError(f"{path}: cannot write ({exc.strerror or exc})") from None
        for tmp, name in zip(staged, files):
            try:
                os.replace(tmp, out / name)
            except OSError as exc:
                raise InputError(f"{out / name}: cannot write ({exc.strerror or exc})") from None
            written.append(out / name)
    finally:
        for tmp in staged:
            if os.path.exists(tmp):
                os.unlink(tmp)
    return written
