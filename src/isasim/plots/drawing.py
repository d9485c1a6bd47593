"""A job's figures drawn by a process of their own while the job goes on (``isasim reproduce``, issue 12).

The job forks one drawing process at its start, before numba loads a kernel. That process
imports matplotlib and has the figures drawn by processes it forks, one a figure
(:class:`isasim.plots.sets.Forks`): first those whose data exist at the start (the vehicles' maps),
one at a time (the job is loading its kernel and running on the other core) until the job sends a
batch as its data appear (the runs' figures once their runs are done); from then on two at a time,
each started as one ends, whichever batch it came in (no core idles at the end of a batch:
docs/MODEL.md section 10, ninth part); at the end it gives the job what was drawn.  So:

* the job's own process never imports matplotlib (about 30 MiB of its peak RSS), and the
  figures' processes inherit it from the drawing process, imported once;
* the drawing uses the second core while the job runs its simulations one at a time.

A batch is ``(factory, args)``: the name ``"module:function"`` of a function that returns
``[(stem, builder)]`` (for instance :func:`isasim.plots.sets.run_figure_builders`), resolved
in the drawing process (the job does not import it), and its arguments, pickled into a
private temporary file (a message on the pipe stays small, so that sending never waits for
the drawing), which the drawing process removes once it has read it; where that file cannot be
written (a full disk) the batch is not sent, and the job draws it.  A spool that a job ended by
SIGTERM or SIGKILL left behind is removed by the next job's (:func:`sweep_spools`).  A figure
that is already drawn is not drawn again.

What the job gets (:meth:`Drawing.outcomes`) is stem -> ``(paths, note)`` as
:func:`isasim.plots.sets.write_figures` gives.  A figure that raised in its process (other than a
skip, ``ValueError``), or whose process died, ends the drawing there: that figure, those being
drawn beside it and those not started are missing from the outcomes, so the job draws them itself
and reports the error as it would have without this process; a drawing process that died (killed,
out of memory) costs only that time.  Nothing is started where a fork is not safe or one core is usable
(:func:`drawing_process` yields None): the job draws everything itself, as before.
"""
from __future__ import annotations

import contextlib
import importlib
import multiprocessing as mp
import os
import pickle
import re
import shutil
import signal
import tempfile
import time
from multiprocessing.connection import wait
from pathlib import Path

from ..interrupts import on_interrupt
from ..io import stale_dirs
from ..simulation.warm import end_with, forks_safely, usable_cores


@contextlib.contextmanager
def drawing_process(out_dir, factory: str, *args):
    """A block during which a forked process draws into ``out_dir``: first the builders
    ``factory(*args)`` gives, then each batch sent with :meth:`Drawing.draw`.  Yields a
    :class:`Drawing`, or None where nothing was started (one usable core, no safe fork:
    :func:`~isasim.simulation.warm.forks_safely`, or the fork refused).  The process is killed
    if the block raises or at a Ctrl-C, and ends with this process (``PR_SET_PDEATHSIG``)."""
    if usable_cores() < 2 or not forks_safely():
        yield None
        return
    sweep_spools()
    try:
        spool = tempfile.mkdtemp(prefix=f"isasim-drawing-{os.getpid()}-")
    except OSError:                        # no writable temporary directory: drawn here
        yield None
        return
    ctx = mp.get_context("fork")
    here, there = ctx.Pipe(duplex=True)
    proc = ctx.Process(target=_serve, args=(there, str(out_dir), spool, (factory, args), os.getpid()),
                       name="isasim-draw")      # (not a daemon: it forks the drawing processes)
    try:
        proc.start()
    except OSError:                        # fork refused (a process limit, strict overcommit): drawn here
        proc = None
    there.close()                          # (the child's copy stays open: its end is this one's EOF)
    if proc is None:
        here.close()
        shutil.rmtree(spool, ignore_errors=True)
        yield None
        return
    drawing = Drawing(proc, here, spool)

    def end_at_interrupt():                # (the command line's Ctrl-C ends the process without finally blocks)
        drawing.kill()
        shutil.rmtree(spool, ignore_errors=True)

    try:
        with on_interrupt(end_at_interrupt):
            yield drawing
    except BaseException:
        drawing.kill()
        raise
    finally:
        drawing.outcomes()                 # (at once after a kill: its pipe is closed)
        here.close()
        shutil.rmtree(spool, ignore_errors=True)


#: How long :meth:`Drawing.kill` waits for the figures' processes to end [s] (they end at once).
END_WAIT_S = 2.0


class Drawing:
    """The job's side of a :func:`drawing_process`."""

    def __init__(self, proc, conn, spool):
        self._proc, self._conn, self._spool, self._outcomes, self._sent = proc, conn, spool, None, 0

    def draw(self, factory: str, *args) -> None:
        """Have the process draw the builders ``factory(*args)`` gives (but those already drawn)."""
        if self._outcomes is not None:
            raise RuntimeError("the drawing has ended")
        self._sent += 1
        path = os.path.join(self._spool, f"batch-{self._sent}.pickle")
        try:
            with open(path, "wb") as fh:
                pickle.dump(args, fh, protocol=pickle.HIGHEST_PROTOCOL)
        except OSError:                             # (a full temporary disk: this batch is drawn by the job)
            with contextlib.suppress(OSError):
                os.remove(path)
            return
        with contextlib.suppress(OSError):          # (a process that died: its figures are drawn by the job)
            self._conn.send((factory, path))

    def kill(self) -> None:
        """End the drawing now, and wait (at most :data:`END_WAIT_S`) until none of its processes is
        left: the figures' processes end with the drawing process (``PR_SET_PDEATHSIG``), and its
        pipe's end comes once the last of them has gone.  So none writes into a directory the job
        removes next (a Ctrl-C's staging directory: a figure's process recreated it)."""
        if self._proc.is_alive():
            self._proc.kill()
        self._proc.join()
        deadline = time.monotonic() + END_WAIT_S
        with contextlib.suppress(EOFError, OSError):
            while wait([self._conn], max(0.0, deadline - time.monotonic())):
                self._conn.recv()

    def outcomes(self) -> dict:
        """stem -> ``(paths, note)`` of every figure drawn, in the order first sent; ends the drawing (no
        more batches) and waits for it.  Missing: the figures it could not draw (the module's docstring)."""
        if self._outcomes is None:
            try:
                self._conn.send(None)
                self._outcomes = dict(self._conn.recv())
            except (EOFError, OSError):
                self._outcomes = {}
            self._proc.join()
        return dict(self._outcomes)


def written(stems, outcomes, log=None) -> dict:
    """stem -> ``[png, svg]`` paths of each of ``stems`` drawn in ``outcomes`` (stem -> ``(paths, note)``),
    in the order of ``stems``; the note of each figure skipped goes to ``log``."""
    out = {}
    for stem in stems:
        paths, note = outcomes[stem]
        if paths is None:
            if log:
                log(note)
        else:
            out[stem] = [Path(p) for p in paths]
    return out


#: A spool's name: ``isasim-drawing-PID-XXXXXXXX`` (PID: the job's process).
SPOOL_NAME = re.compile(r"^isasim-drawing-(?P<pid>[0-9]+)-[A-Za-z0-9_]+$")
_BATCH_NAME = re.compile(r"^batch-[0-9]+\.pickle$")


def sweep_spools(parent=None) -> list:
    """Remove the spools that jobs ended by SIGTERM or SIGKILL left in ``parent`` (default: the temporary
    directory); return them.  Such a job runs no clean-up and its drawing process ends with it, so
    nothing else removes them (each held a batch of pickled runs, about 11 MB for reproduce's).  A spool
    is removed when its name is :data:`SPOOL_NAME`, its process is gone (or it is older than a day:
    :func:`isasim.io.stale_dirs`) and it holds nothing but batches.  Errors are ignored."""
    swept = []
    for path, _ in stale_dirs(tempfile.gettempdir() if parent is None else parent, SPOOL_NAME):
        try:
            if all(_BATCH_NAME.match(name) for name in os.listdir(path)):
                shutil.rmtree(path)
                swept.append(str(path))
        except OSError:
            continue
    return swept


def _serve(conn, out_dir, spool, first, parent):
    signal.signal(signal.SIGINT, signal.SIG_IGN)      # the job handles Ctrl-C and ends this process
    end_with(parent)
    from .sets import Forks
    done, order, ended = {}, [], False                # order: every stem, in the order first sent
    forks = Forks(out_dir)
    todo = _todo([first], order)
    # one figure at a time while the job loads its kernel and runs on the other core, until it sends a
    # batch; from then on two, each started as one ends, whichever batch it came in (no core idles at
    # the end of a batch: docs/MODEL.md section 10, ninth part)
    workers = 1
    try:
        while todo or len(forks) or not ended:
            while todo and len(forks) < workers:
                stem = next(iter(todo))
                forks.start(stem, todo.pop(stem))     # (a started figure's data: its process has them)
            ready = wait(forks.connections() + ([] if ended else [conn]))
            if conn in ready:
                batches, ended = _waiting(conn)
                todo.update(_todo(batches, order))
                workers = 2
            forks.finished(ready, done)
    except BaseException:                             # noqa: BLE001 - drawn again, and reported, by the job
        forks.stop()
    with contextlib.suppress(OSError):
        if not ended:                                 # (stopped by an error: wait for the job's end)
            with contextlib.suppress(EOFError):
                while conn.recv() is not None:
                    pass
        conn.send([(stem, done[stem]) for stem in order if stem in done])
    conn.close()


def _todo(batches, order) -> dict:
    """stem -> builder of the batches' figures not in ``order`` (the stems sent before, to which
    these are added), each once, in the order sent."""
    todo = {}
    for factory, args in batches:
        for stem, build in _builders(factory, args):
            if stem not in todo and stem not in order:
                todo[stem] = build
    order.extend(todo)
    return todo


def _waiting(conn) -> tuple[list, bool]:
    """``(batches, ended)``: the next batch the job sends (waited for), with every other one already
    waiting on the pipe (drawn together); ``ended``: the job's end (None) came too."""
    batches = []
    while True:
        batch = conn.recv()
        if batch is None:
            return batches, True
        batches.append(batch)
        if not conn.poll():
            return batches, False


def _builders(factory, args) -> list:
    """The ``[(stem, builder)]`` of a batch: ``factory`` ("module:function") called with ``args``, or with
    the arguments pickled into the spool file ``args`` names (removed once read)."""
    if isinstance(args, str):
        with open(args, "rb") as fh:
            path, args = args, pickle.load(fh)
        with contextlib.suppress(OSError):
            os.remove(path)                           # (read: not kept on disk for the job's whole run)
    module, name = factory.split(":")
    return list(getattr(importlib.import_module(module), name)(*args))


__all__ = ["drawing_process", "Drawing", "written", "sweep_spools", "SPOOL_NAME"]
