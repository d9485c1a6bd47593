"""Which figures are drawn for a reproduce job and for a single run, their captions, and writing them."""
from __future__ import annotations

import itertools
import multiprocessing as mp
import os
import signal
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from ..interrupts import on_interrupt
from ..simulation.warm import end_with, usable_cores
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
    most 2) and where processes can be forked, the figures are drawn by that many forked
    processes, which inherit the results and matplotlib already imported (drawing is most
    of ``isasim reproduce``'s time, issue 12); the files and the notes are the same as drawn
    in turn, in the builders' order.  ``drawn``: stem -> ``(paths, note)`` of figures already drawn
    (by a :mod:`isasim.plots.drawing` process), taken as they are.
    """
    outcomes = dict(drawn or {})
    rest = [(stem, build) for stem, build in builders if stem not in outcomes]
    outcomes.update(zip((stem for stem, _ in rest), _draw_all(rest, out_dir, workers)))
    return written([stem for stem, _ in builders], outcomes, log)


def _draw_all(builders, out_dir, workers) -> list:
    """``[(paths, note)]`` of :func:`_draw_one` for each builder, in turn or by forked processes."""
    return [outcome for _, outcome in _start_drawing(builders, out_dir, workers).outcomes()]


class _Drawn:
    """Figures drawn in turn (:func:`_start_drawing`): their outcomes, already there."""

    def __init__(self, outcomes):
        self._outcomes = outcomes

    def outcomes(self) -> list:
        return self._outcomes

    def take_back(self) -> list:
        return []

    def stop(self) -> None:
        pass


class _Drawing:
    """Figures being drawn by forked processes (:func:`_start_drawing`)."""

    def __init__(self, pool, builders):
        self._pool, self._builders, self._futures = pool, builders, []

    def stop(self) -> None:
        """End the drawing processes now (a Ctrl-C, a failed figure): none outlives the job holding
        its output streams or writing into a directory being removed."""
        for proc in list((getattr(self._pool, "_processes", None) or {}).values()):
            proc.kill()

    def take_back(self) -> list:
        """The builders no process has started (nor been handed), taken back to be drawn elsewhere."""
        return [builder for builder, future in zip(self._builders, self._futures) if future.cancel()]

    def outcomes(self) -> list:
        """``[(stem, (paths, note))]`` of the builders not taken back, in their order, once all are
        drawn; the processes then end."""
        try:
            with on_interrupt(self.stop):
                outcomes = [(stem, future.result()) for (stem, _), future in zip(self._builders, self._futures)
                            if not future.cancelled()]
        except BaseException:
            self.stop()
            self._pool.shutdown(wait=True, cancel_futures=True)
            raise
        self._pool.shutdown(wait=True)
        return outcomes


def _start_drawing(builders, out_dir, workers):
    """Start drawing ``builders``: by ``workers`` forked processes (default: the machine's cores, at
    most 2) where processes can be forked, else in turn now.  Returns what gives the outcomes
    (``outcomes()``, which waits), takes back the builders not started (``take_back()``) and ends
    the drawing (``stop()``).  Drawings started one after the other go on side by side
    (:mod:`isasim.plots.drawing`: a batch that comes while another is drawn)."""
    workers = min(2, usable_cores()) if workers is None else workers
    if not (workers > 1 and len(builders) > 1 and "fork" in mp.get_all_start_methods()):
        return _Drawn([(stem, _draw_one(stem, build, out_dir)) for stem, build in builders])
    key = next(_KEYS)
    _PENDING[key] = builders
    pool = ProcessPoolExecutor(workers, mp_context=mp.get_context("fork"), initializer=_ignore_sigint,
                               initargs=(os.getpid(),))
    drawing = _Drawing(pool, list(builders))
    try:
        with on_interrupt(drawing.stop):
            # (the processes are forked at the first submit, with the builders)
            drawing._futures.extend(pool.submit(_draw, key, i, str(out_dir)) for i in range(len(builders)))
    except BaseException:
        drawing.stop()
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    finally:
        del _PENDING[key]
    return drawing


#: The builders forked drawing processes read, by drawing (set by :func:`_start_drawing` before forking).
_PENDING: dict = {}
_KEYS = itertools.count()


def _ignore_sigint(parent):
    """A drawing process leaves Ctrl-C to the job, which ends it (:func:`write_figures`), and ends with
    the process that started it, ``parent`` (Linux).  Its PID is taken before the fork: one that
    ended before this runs (killed: a Ctrl-C, a failed figure) has left this process to another
    parent, whose end ``os.getppid()`` would have waited for, and the process, fed the builders
    already queued, drew on alone and held its parent's pipes open (the job's drawing process's
    pipe: its end never came)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    end_with(parent)


def _draw(key, index, out_dir):
    stem, build = _PENDING[key][index]
    return _draw_one(stem, build, out_dir)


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
