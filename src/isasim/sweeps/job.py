"""``isasim.sweep(spec) -> DataFrame``: expand and validate, batch, skip what is done, run, store.

Steps: the spec is parsed, the engine started (its workers load the kernels with runs at
rest of the base vehicles meanwhile) and every variant built and validated
(:func:`spec.expand`: no run of the sweep starts if one is invalid); the cases are cut into batches of
:func:`spec.batch_size` (a function of the spec only, so a rerun finds the same batches);
with ``out`` the directory is prepared or checked (:func:`store.prepare`) and the batches
whose file is there are skipped; the others go to the engine, and each batch is written
as it finishes, with a progress bar on stderr (tqdm: runs done, rate, ETA).
"""
from __future__ import annotations

import hashlib
import sys
from pathlib import Path

from .. import __version__, interrupts
from ..errors import InputError
from . import store
from .engines import make_engine
from .runner import Batch
from .spec import batch_size, expand, load_spec, warm_cases


def batches_of(spec, cases, cycles, keep_results=False) -> list[Batch]:
    """The cases in batches, each named by a digest of its cases' ids (and carrying its schedules)."""
    size = batch_size(spec, len(cases))
    out = []
    for i in range(0, len(cases), size):
        chunk = cases[i:i + size]
        name = hashlib.sha256("\n".join(c.case_id for c in chunk).encode()).hexdigest()[:16]
        used = {c.cycle_entry: cycles[c.cycle_entry] for c in chunk}
        out.append(Batch(name, chunk, used, keep_results))
    return out


def record_of(spec, cases, batches, timeseries) -> dict:
    """What ``sweep.json`` holds; ``identity`` changes with any case, the batching, the version or ``timeseries``."""
    ident = hashlib.sha256("\n".join([__version__, str(bool(timeseries))] + [c.case_id for c in cases]
                                     + [b.name for b in batches]).encode()).hexdigest()
    return {"format": store.FORMAT, "format_version": store.FORMAT_VERSION, "isasim_version": __version__,
            "identity": ident, "source": spec.source, "spec": spec.document, "parameters": spec.parameters,
            "cases": len(cases), "timeseries": bool(timeseries), "batches": [b.name for b in batches]}


class _Progress:
    """A tqdm bar on stderr (runs done, rate, ETA, failures); nothing when disabled."""

    def __init__(self, total, enabled, engine):
        self.bar = None
        if enabled and total:
            from tqdm import tqdm

            class Bar(tqdm):
                # no monitor thread: tqdm's outlives the bar, and a process with a thread will not fork
                # (isasim reproduce's drawing process, after a sweep in the same process, drew in turn)
                monitor_interval = 0
            self.bar = Bar(total=total, unit="run", file=sys.stderr, desc=f"sweep ({engine})",
                           dynamic_ncols=True, smoothing=0.1)
            interrupts.stderr_line_open(True)
        self.failed = 0

    def update(self, rows):
        if self.bar is not None:
            self.failed += sum(r["status"] != "ok" for r in rows)
            if self.failed:
                self.bar.set_postfix(failed=self.failed, refresh=False)
            self.bar.update(len(rows))

    def close(self):
        if self.bar is not None:
            self.bar.close()
            interrupts.stderr_line_open(False)


def sweep(spec, out=None, *, engine="local", workers=None, dask=None, timeseries=False, progress=True,
          log=None):
    """Run a design sweep; return its table (a row per variant x schedule, see :func:`store.assemble`).

    ``spec``: a TOML path, a parsed dict or a :class:`~isasim.sweep.spec.SweepSpec`.  ``out``: the
    sweep directory (resumable: a rerun skips finished batches; required for ``timeseries``,
    which saves every run with :meth:`Result.save`).  ``engine``: ``"local"`` (a process pool of
    ``workers``, default every core) or ``"serial"`` (this process); ``dask``: a scheduler
    address or ``"local"`` (a LocalCluster of ``workers``).  ``log``: a function given notes
    (how many batches are skipped).  Raises :class:`InputError` before any run for an invalid
    spec or variant, or an ``out`` that holds another sweep."""
    spec = load_spec(spec)
    if timeseries and out is None:
        raise InputError("timeseries needs an output directory (--out DIR): each run is saved there")
    tables, bar = {}, None
    # the workers start and load the kernels (runs at rest) while this process validates the variants
    with make_engine(engine, warm_cases(spec), workers, dask) as eng:
        cases, cycles = expand(spec)
        batches = batches_of(spec, cases, cycles, keep_results=timeseries)
        record = record_of(spec, cases, batches, timeseries)
        done = set()
        if out is not None:
            text = Path(spec.source).read_text(encoding="utf-8") if Path(spec.source).is_file() else None
            done = store.prepare(out, record, text)
        todo = [b for b in batches if b.name not in done]
        if log and done:
            log(f"{out}: {len(done)} of {len(batches)} batches already finished, skipped")
        try:
            bar = _Progress(sum(len(b.cases) for b in todo), progress, eng.name)
            for batch, (rows, results) in eng.run(todo):
                if out is not None:
                    store.write_batch(out, batch.name, rows, results)
                else:
                    tables[batch.name] = store.rows_table(rows)
                bar.update(rows)
        finally:
            if bar is not None:
                bar.close()
    if out is not None:
        return store.load_sweep(out)
    df = store.assemble([tables[b.name] for b in batches], spec.parameters)
    df.attrs["sweep"] = {**record, "batches_done": len(batches), "batches_total": len(batches)}
    return df


__all__ = ["sweep", "batches_of", "record_of"]
