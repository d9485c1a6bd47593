"""Which figures are drawn for a reproduce job and for a single run, their captions, and writing them."""
from __future__ import annotations

import gc
import multiprocessing as mp
import os
import pickle
import signal
import traceback
from multiprocessing.connection import wait
from pathlib import Path

from ..interrupts import on_interrupt
from ..simulation.warm import end_with, forks_safely, usable_cores
from ._common import is_hybrid
from .captions import CAPTIONS, OPTIMAL_CAPTIONS, OPTIMAL_STEMS, REPRODUCE_STEMS, figure_files
from .drawing import written
from .energy import ablation_bars, energy_flow
from .maps import fig1_bsfc_map, fig3_4_power_limits
from .operating_points import fig13_14_operating_points
from .traces import fig9_speed, fig10_power, fig11_engine_isa, fig12_regen_zoom, fig15_fuel_soc

def vehicle_builders(conv_vehicle, isa_vehicle):
    """``[(stem, builder)]`` of the reproduce job's figures that need only its vehicles (Figs. 1, 3
    and 4; either vehicle may be None): drawn while the runs go (:mod:`isasim.plots.drawing`)."""
    out = []
    map_vehicle = conv_vehicle if conv_vehicle is not None else isa_vehicle
    if map_vehicle is not None:
        out.append(("fig01_bsfc_map", lambda: fig1_bsfc_map(map_vehicle)))
    if isa_vehicle is not None:
        out.append(("fig03_04_power_limits", lambda: fig3_4_power_limits(isa_vehicle)))
    return out


def run_figure_builders(conv, isa):
    """``[(stem, builder)]`` of the reproduce job's figures of its two runs (Figs. 9-15; either run may
    be None): drawn once both are done, while the Table 3 runs go."""
    out = []
    any_run = conv or isa
    if any_run is not None:
        out.append(("fig09_speed", lambda: fig9_speed(conv, isa)))
    if isa is not None:
        out.append(("fig10_power", lambda: fig10_power(isa)))
    if any_run is not None:
        out.append(("fig11_engine_isa", lambda: fig11_engine_isa(conv, isa)))
    if isa is not None:
        out.append(("fig12_regen_zoom", lambda: fig12_regen_zoom(isa)))
    if conv is not None:
        out.append(("fig13_operating_points_conventional", lambda: fig13_14_operating_points(conv)))
    if isa is not None:
        out.append(("fig14_operating_points_isa", lambda: fig13_14_operating_points(isa)))
    if any_run is not None:
        out.append(("fig15_fuel_soc", lambda: fig15_fuel_soc(conv, isa)))
    return out


def reproduce_builders(results: dict, report: dict | None):
    """``[(stem, builder)]`` for a reproduce job's results (run key -> Result); only what the runs allow."""
    conv, isa = results.get("conventional"), results.get("isa")
    out = vehicle_builders(conv.vehicle if conv is not None else None, isa.vehicle if isa is not None else None)
    out += run_figure_builders(conv, isa)
    if results:
        out.append(("energy_flow", lambda: energy_flow(results)))
    if report and "table3" in report and conv is not None and isa is not None:
        out.append(("table3_ablation", lambda: ablation_bars(report)))
    if report and report.get("optimal") and isa is not None:
        from .optimal import fig_optimal
        out.append(("fig_optimal_soc_isa", lambda: fig_optimal(report["optimal"]["trajectory"], isa)))
    return out


def run_stems(hybrid: bool) -> tuple:
    """The figure stems of a single run (``isasim run --plot``)."""
    if hybrid:
        return ("fig03_04_power_limits", "fig09_speed", "fig10_power", "fig11_engine_isa", "fig12_regen_zoom",
                "fig14_operating_points_isa", "fig15_fuel_soc", "energy_flow")
    return ("fig09_speed", "fig13_operating_points_conventional", "fig15_fuel_soc", "energy_flow")


def run_builders(result):
    """``[(stem, builder)]`` for one run: speed, operating points, fuel, energy; ISA figures for a hybrid."""
    hybrid = is_hybrid(result)
    conv, isa = (None, result) if hybrid else (result, None)
    table = {
        "fig03_04_power_limits": lambda: fig3_4_power_limits(result.vehicle),
        "fig09_speed": lambda: fig9_speed(conv, isa),
        "fig10_power": lambda: fig10_power(result),
        "fig11_engine_isa": lambda: fig11_engine_isa(None, result),
        "fig12_regen_zoom": lambda: fig12_regen_zoom(result),
        "fig13_operating_points_conventional": lambda: fig13_14_operating_points(result),
        "fig14_operating_points_isa": lambda: fig13_14_operating_points(result),
        "fig15_fuel_soc": lambda: fig15_fuel_soc(conv, isa),
        "energy_flow": lambda: energy_flow({"isa" if hybrid else "conventional": result}),
    }
    return [(stem, table[stem]) for stem in run_stems(hybrid)]


def save_figure(fig, out_dir, stem) -> list[Path]:
    """Write ``fig`` as ``out_dir/stem.png`` (120 dpi) and ``out_dir/stem.svg``; return both paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    png, svg = out / f"{stem}.png", out / f"{stem}.svg"
    fig.savefig(png, dpi=120, metadata={"Software": None})
    # The PNG's draw placed every axes (constrained layout, in figure-relative units, the same at
    # any dpi); the SVG keeps those places instead of solving the layout again (a third of the
    # figures' time in `isasim reproduce`, issue 12).
    fig.set_layout_engine("none")
    import matplotlib
    # matplotlib names an SVG's clip paths and glyphs by random ids unless it is given a salt: with
    # the figure's name as the salt (and no date) a figure of the same data is the same bytes at
    # every run, so a report kept under version control differs only where its numbers do
    with matplotlib.rc_context({"svg.hashsalt": stem}):
        fig.savefig(svg, metadata={"Date": None})
    return [png, svg]


def write_figures(builders, out_dir, log=None, workers=None, drawn=None) -> dict:
    """Build and save each figure (one in memory at a time per process); return stem -> [png, svg].

    A figure whose data do not allow it (e.g. no regenerative braking for Fig. 12) is
    skipped with a note to ``log``.  With ``workers`` > 1 (default: the machine's cores, at
    most 2) and where processes can be forked safely, the figures are drawn by forked processes, one a
    figure and that many at once (a single figure to draw is drawn here), which inherit the results
    and matplotlib already imported (drawing is most
    of ``isasim reproduce``'s time, issue 12); the files and the notes are the same as drawn
    in turn, in the builders' order.  ``drawn``: stem -> ``(paths, note)`` of figures already drawn
    (by a :mod:`isasim.plots.drawing` process), taken as they are.
    """
    outcomes = dict(drawn or {})
    rest = [(stem, build) for stem, build in builders if stem not in outcomes]
    outcomes.update(zip((stem for stem, _ in rest), _draw_all(rest, out_dir, workers)))
    return written([stem for stem, _ in builders], outcomes, log)


def _draw_all(builders, out_dir, workers) -> list:
    """``[(paths, note)]`` of :func:`_draw_one` for each builder: in turn, or by forked processes, one a
    figure and at most ``workers`` at once (default: the machine's cores, at most 2), where a fork is
    safe (:func:`~isasim.simulation.warm.forks_safely`: no other thread running); those a refused fork
    (a process limit) leaves are drawn in turn."""
    workers = min(2, usable_cores()) if workers is None else workers
    if not (workers > 1 and len(builders) > 1 and forks_safely()):
        return [_draw_one(stem, build, out_dir) for stem, build in builders]
    forks, queue, outcomes = Forks(out_dir), list(builders), {}
    try:
        with on_interrupt(forks.stop):
            while queue or len(forks):
                while queue and len(forks) < workers:
                    try:
                        forks.start(*queue[0])
                    except OSError:                   # the fork refused: the rest here, once these are done
                        workers = 0
                        break
                    queue.pop(0)
                if not len(forks):
                    break
                forks.finished(wait(forks.connections()), outcomes)
    except BaseException:
        forks.stop()
        raise
    outcomes.update((stem, _draw_one(stem, build, out_dir)) for stem, build in queue)
    return [outcomes[stem] for stem, _ in builders]


class Forks:
    """Figures drawn by forked processes, one a figure (:func:`_draw_forked`), each started and reaped
    by the calling thread: no pool and no thread, so that no process is forked beside a running thread
    (whose locks the child would inherit held), and the caller can wait for a figure and for anything
    else at once (:func:`multiprocessing.connection.wait` of :meth:`connections` and its own)."""

    def __init__(self, out_dir):
        self._out_dir, self._running = str(out_dir), {}     # reader -> (stem, process)

    def __len__(self) -> int:
        return len(self._running)

    def start(self, stem, build) -> None:
        """Fork a process that draws ``build()`` into ``out_dir/stem.*`` and sends its outcome."""
        ctx = mp.get_context("fork")
        reader, writer = ctx.Pipe(duplex=False)
        proc = ctx.Process(target=_draw_forked, args=(writer, stem, build, self._out_dir, os.getpid()),
                           name=f"isasim-draw-{stem}")
        try:
            proc.start()
        except BaseException:
            reader.close()
            raise
        finally:
            writer.close()                  # (the child's copy stays open: its end is this one's EOF)
        self._running[reader] = (stem, proc)

    def connections(self) -> list:
        """What :func:`multiprocessing.connection.wait` waits on: each is ready once its figure's
        process has sent the outcome or ended."""
        return list(self._running)

    def finished(self, ready, outcomes: dict) -> None:
        """Put into ``outcomes`` stem -> ``(paths, note)`` of the figures whose connections are in
        ``ready`` (anything else in it is ignored); then raise what the first of the others raised, or
        RuntimeError for a process that ended without an outcome (killed, out of memory)."""
        failure = None
        for reader in ready:
            if reader not in self._running:
                continue
            stem, proc = self._running.pop(reader)
            try:
                kind, value, text = reader.recv()
            except EOFError:
                kind, value, text = "ended", None, ""
            except Exception as exc:                  # noqa: BLE001 - a message that does not unpickle
                kind, value, text = "raised", RuntimeError(f"figure {stem}: its outcome could not be read "
                                                           f"({type(exc).__name__}: {exc})"), ""
            finally:
                reader.close()
                proc.join()
            if kind == "drawn":
                outcomes[stem] = value
            elif failure is None and kind == "raised":
                failure = (value, _ChildTraceback(text) if text else None)
            elif failure is None:
                failure = (RuntimeError(f"figure {stem}: its drawing process ended without drawing it "
                                        f"(exit code {proc.exitcode})"), None)
        if failure is not None:
            raise failure[0] from failure[1]

    def stop(self) -> None:
        """End the drawing processes now (a Ctrl-C, a failed figure): none outlives the job holding
        its output streams or writing into a directory being removed."""
        for reader, (_, proc) in list(self._running.items()):
            proc.kill()
            proc.join()
            reader.close()
        self._running.clear()


class _ChildTraceback(Exception):
    """The cause given to an exception raised in a figure's process: the traceback there (its text)."""

    def __str__(self):
        return "\n" + self.args[0]


def _draw_forked(writer, stem, build, out_dir, parent):
    """A figure's process: :func:`_draw_one`; its outcome, or what it raised, sent to ``writer``."""
    # its garbage collections leave what it inherits alone (their pages are not copied to mark them:
    # 0.1-0.25 s of system time over `isasim reproduce`'s eleven figures, measured)
    gc.freeze()
    _ignore_sigint(parent)
    try:
        message = ("drawn", _draw_one(stem, build, out_dir), "")
    except BaseException as exc:                      # noqa: BLE001 - raised again where it was asked for
        message = ("raised", exc, traceback.format_exc())
    try:
        data = pickle.dumps(message)
        pickle.loads(data)                            # (an exception that pickles may not unpickle)
    except Exception:                                 # noqa: BLE001 - then its type, message and traceback
        data = pickle.dumps(("raised", RuntimeError(f"figure {stem}: {message[1]!r}"), message[2]))
    writer.send_bytes(data)
    writer.close()


def _ignore_sigint(parent):
    """A figure's process leaves Ctrl-C to the process that started it, ``parent``, and ends with it
    (Linux): the job ends its figures' processes (:class:`Forks`), and the drawing process's end
    theirs.  The parent's PID is taken before the fork: a parent that ended before this runs (killed
    at a Ctrl-C) has left this process to another one, whose end ``os.getppid()`` would have waited
    for, and the process drew on alone and held its parent's pipes open (the job's drawing process's
    pipe: its end never came)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    end_with(parent)


def _draw_one(stem, build, out_dir):
    """``([png, svg], None)``, or ``(None, note)`` when the data do not allow the figure."""
    try:
        fig = build()
    except ValueError as exc:
        return None, f"figure {stem} skipped: {exc}\n"
    paths = save_figure(fig, out_dir, stem)
    fig.clear()
    return [str(p) for p in paths], None


__all__ = ["CAPTIONS", "OPTIMAL_CAPTIONS", "REPRODUCE_STEMS", "OPTIMAL_STEMS", "figure_files", "vehicle_builders",
           "run_figure_builders", "reproduce_builders", "run_stems", "run_builders", "save_figure", "write_figures"]
