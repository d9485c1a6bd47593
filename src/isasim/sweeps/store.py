"""A sweep directory: the spec, one Parquet file per finished batch, the table read back.

Layout of ``DIR`` (docs/SWEEPS.md)::

    sweep.json                 what was asked: the spec, the isasim version, the cases' identity,
                               the batch names in order
    spec.toml                  the spec file as given (when it came from a file)
    batches/<hash>.parquet     one per finished batch; <hash> is a digest of its cases' ids
    runs/<case_id>/            with --timeseries: each run saved by Result.save (summary.json,
                               timeseries.parquet, result.json)
    figures/, report.html      isasim plot DIR / --plot

Each batch file is written to a hidden temporary name and renamed into place
(:func:`isasim.io.write_files`) inside :func:`isasim.interrupts.critical`, so a Ctrl-C leaves
only complete batch files; its runs (``--timeseries``) are written before it, so a batch
file present means its runs are too.  A rerun of the same spec skips the batches whose
file is present.  A directory that holds another sweep (another spec, vehicle file,
schedule, isasim version or ``--timeseries`` setting) is refused, never overwritten.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd

from .. import interrupts
from ..errors import InputError
from ..io import read_json, saved_directory, write_files
from .runner import ID_COLUMNS, TIMING_COLUMNS, VEHICLE_COLUMNS

FORMAT = "isasim-sweep"
FORMAT_VERSION = 1
SWEEP_FILE = "sweep.json"
SPEC_FILE = "spec.toml"
BATCHES_DIR = "batches"
RUNS_DIR = "runs"
#: What a sweep directory may hold (isasim writes nothing else there).
ENTRIES = frozenset({SWEEP_FILE, SPEC_FILE, BATCHES_DIR, RUNS_DIR, "figures", "report.html"})


def is_sweep_dir(directory) -> bool:
    return (Path(directory) / SWEEP_FILE).is_file()


def prepare(out, record: dict, spec_text: str | None) -> set:
    """Create ``out`` for ``record`` or check that it holds the same sweep; return the finished batch names.

    Raises :class:`InputError` (and changes nothing) if ``out`` is a file, holds files isasim
    did not write, or holds a sweep whose identity differs."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is not a directory")
    if out.is_dir() and any(out.iterdir()):
        if not is_sweep_dir(out):
            first = sorted(os.listdir(out))[0]
            raise InputError(f"{out}: holds {first} and no {SWEEP_FILE}: not a sweep directory; give a new or "
                             "empty --out directory")
        old = read_json(out / SWEEP_FILE)
        if not isinstance(old, dict) or old.get("format") != FORMAT:
            raise InputError(f"{out / SWEEP_FILE}: not an isasim sweep record")
        if old.get("identity") != record["identity"]:
            why = [f"{k} {old.get(k)!r} -> {record[k]!r}" for k in ("isasim_version", "cases", "timeseries")
                   if old.get(k) != record[k]] or ["the spec, a vehicle file or a schedule changed"]
            raise InputError(f"{out}: holds another sweep ({'; '.join(why)}); it is left as it is: give a new "
                             "--out directory to run this spec")
        return finished(out, record["batches"])
    files = {SWEEP_FILE: record}
    if spec_text is not None:
        files[SPEC_FILE] = spec_text
    write_files(out, files)
    (out / BATCHES_DIR).mkdir(exist_ok=True)
    return set()


def finished(out, names) -> set:
    """The batch names whose Parquet file is in ``out``."""
    folder = Path(out) / BATCHES_DIR
    return {n for n in names if (folder / f"{n}.parquet").is_file()}


def rows_table(rows: list[dict]):
    """Rows (dicts) as a pyarrow Table: columns in order of first appearance, a missing cell null."""
    import pyarrow as pa
    names = list(dict.fromkeys(k for row in rows for k in row))
    columns = {}
    for name in names:
        values = [row.get(name) for row in rows]
        try:
            columns[name] = pa.array(values)
        except (pa.ArrowInvalid, pa.ArrowTypeError):           # mixed types: kept as text
            columns[name] = pa.array([None if v is None else str(v) for v in values])
    return pa.table(columns)


def write_batch(out, name: str, rows: list[dict], results: dict) -> Path:
    """Write a finished batch: its runs first (``results``, case id -> Result), then its Parquet file."""
    import pyarrow.parquet as pq
    from ..simulation import storage
    out = Path(out)
    for case_id, res in results.items():
        storage.save(res, out / RUNS_DIR / case_id, force=True)
    table = rows_table(rows)
    with interrupts.critical():          # a Ctrl-C waits for the rename: only complete batch files
        write_files(out / BATCHES_DIR, {f"{name}.parquet": lambda path: pq.write_table(table, path)}, force=True)
    return out / BATCHES_DIR / f"{name}.parquet"


def assemble(tables: list, parameters: list) -> pd.DataFrame:
    """The sweep table from its batches' tables (in batch order): identity, parameters, vehicle
    columns, then every summary key; ``fuel_saving_pct`` and ``mpg_improvement_pct`` against the
    baseline case of each design row (when the spec has a baseline)."""
    import pyarrow as pa
    if not tables:
        return pd.DataFrame(columns=list(ID_COLUMNS) + list(parameters))
    df = pa.concat_tables(tables, promote_options="permissive").to_pandas()
    _savings(df)
    first = [c for c in (*ID_COLUMNS, "baseline_case", *parameters, *VEHICLE_COLUMNS, "fuel_saving_pct",
                         "mpg_improvement_pct", "charge_balance_runs", "charge_balance_method") if c in df.columns]
    return df[first + [c for c in df.columns if c not in first]].reset_index(drop=True)


def _savings(df: pd.DataFrame) -> None:
    if "baseline_case" not in df.columns or "fuel_kg" not in df.columns or not (df["role"] == "baseline").any():
        return
    base = df[(df["role"] == "baseline") & (df["status"] == "ok")].set_index("case_id")
    fuel = df["baseline_case"].map(base["fuel_kg"]).astype(float)
    mpg = df["baseline_case"].map(base["mpg"]).astype(float)
    design = (df["role"] == "design").to_numpy()
    df["fuel_saving_pct"] = np.where(design, 100.0 * (1.0 - df["fuel_kg"].astype(float) / fuel), np.nan)
    df["mpg_improvement_pct"] = np.where(design, 100.0 * (df["mpg"].astype(float) / mpg - 1.0), np.nan)


def load_sweep(directory) -> pd.DataFrame:
    """The table of the sweep in ``directory``: a row per finished case (variant x schedule, and the
    baseline's), in the spec's order.  ``df.attrs["sweep"]`` holds the record (spec, version) and
    ``batches_done`` / ``batches_total``: a sweep cut short reads back with the batches it finished."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    d = saved_directory(directory, "a sweep directory ('isasim sweep SPEC --out DIR')")
    if not is_sweep_dir(d):
        raise InputError(f"{d}: no {SWEEP_FILE}: not a sweep directory ('isasim sweep SPEC --out DIR')")
    record = read_json(d / SWEEP_FILE)
    if not isinstance(record, dict) or record.get("format") != FORMAT or not isinstance(record.get("batches"), list):
        raise InputError(f"{d / SWEEP_FILE}: not an isasim sweep record")
    done = [n for n in record["batches"] if (d / BATCHES_DIR / f"{n}.parquet").is_file()]
    tables = []
    for name in done:
        path = d / BATCHES_DIR / f"{name}.parquet"
        try:
            tables.append(pq.read_table(path))
        except (OSError, ValueError) as exc:
            raise InputError(f"{path}: cannot read ({exc}); remove it to run that batch again") from None
    try:
        df = assemble(tables, record.get("parameters", []))
    except (pa.ArrowTypeError, pa.ArrowInvalid) as exc:
        raise InputError(_unmergeable(d, done, tables) or f"{d}: the batch files cannot be read as one table "
                         f"({exc})") from None
    df.attrs["sweep"] = {**record, "batches_done": len(done), "batches_total": len(record["batches"]),
                         "directory": str(d)}
    return df


def _unmergeable(d, names, tables) -> str | None:
    """The message naming the first column that two batch files hold in types no column can hold both of (a
    bool and a float: a [grid] key whose values mixed types, which isasim ran before it refused
    such a spec), or None."""
    import pyarrow as pa
    first = {}
    for name, table in zip(names, tables):
        for col in table.schema:
            if pa.types.is_null(col.type):
                continue
            if col.name not in first:
                first[col.name] = (name, col)
                continue
            other_name, other = first[col.name]
            try:
                pa.unify_schemas([pa.schema([other]), pa.schema([col])], promote_options="permissive")
            except (pa.ArrowTypeError, pa.ArrowInvalid):
                return (f"{d}: the batch files cannot be read as one table: column '{col.name}' is {other.type} in "
                        f"{BATCHES_DIR}/{other_name}.parquet and {col.type} in {BATCHES_DIR}/{name}.parquet (a "
                        "[grid] key whose values mix types, which isasim now refuses before any run): run the spec "
                        "again, with values of one type per key, into a new directory")
    return None


def comparable(df: pd.DataFrame) -> pd.DataFrame:
    """``df`` without the timing columns (:data:`TIMING_COLUMNS`): what two runs of one sweep share bit for bit."""
    return df.drop(columns=[c for c in TIMING_COLUMNS if c in df.columns])


__all__ = ["prepare", "finished", "write_batch", "assemble", "load_sweep", "rows_table", "comparable",
           "is_sweep_dir", "FORMAT", "SWEEP_FILE", "BATCHES_DIR", "RUNS_DIR"]
