"""Which figures are drawn for a reproduce job and for a single run, their captions, and writing them."""
from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import signal
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from ..interrupts import on_interrupt
from ..simulation.warm import end_with, forks_safely, usable_cores
from ._common import is_hybrid
from .energy import ablation_bars, energy_flow
from .maps import INEFFICIENT_FACTOR, fig1_bsfc_map, fig3_4_power_limits
from .operating_points import fig13_14_operating_points
from .traces import REGEN_PAD_S, fig9_speed, fig10_power, fig11_engine_isa, fig12_regen_zoom, fig15_fuel_soc

#: Figure file stem -> caption (used by the HTML report).
CAPTIONS = {
    "fig01_bsfc_map": "Paper Fig. 1: brake specific fuel consumption of the engine model (the ADVISOR "
                      "FC_CI119 map scaled at equal load fraction to the paper's full-load curve, its own "
                      "Willans line at light load; docs/MODEL.md), with the governed full-load "
                      f"curve; hatched: the inefficient region, BSFC above {INEFFICIENT_FACTOR:g} x the map minimum.",
    "fig03_04_power_limits": "Paper Figs. 3 and 4: charge and discharge power limits of one 12 Ah VRLA module "
                             "at rest vs SOC (ADVISOR ESS_PB12 data, voltage-limit rule); shaded: the power "
                             "management's SOC window.",
    "fig09_speed": "Paper Fig. 9: the schedule and the simulated vehicle speed of each powertrain.",
    "fig10_power": "Paper Fig. 10: the driver's power request, the engine power and the ISA power at the "
                   "crankshaft (ISA positive as a motor, negative as a generator).",
    "fig11_engine_isa": "Paper Fig. 11: (a) engine speed (the hybrid's engine stops at rest), (b) engine "
                        "torque of both powertrains, (c) ISA torque, (d) battery SOC.",
    "fig12_regen_zoom": "Paper Fig. 12: one braking event: the braking stretch with the most regenerative "
                        f"ISA energy (brake pressed, ISA generating), padded by {REGEN_PAD_S:g} s.",
    "fig13_operating_points_conventional": "Paper Fig. 13: engine operating points of the conventional "
                                           "truck: time spent per 50 rpm x 20 N·m cell over the BSFC contours.",
    "fig14_operating_points_isa": "Paper Fig. 14: engine operating points of the ISA hybrid (engine-off "
                                  "time at 0 rpm), same cells and contours as Fig. 13.",
    "fig15_fuel_soc": "Paper Fig. 15: cumulative fuel (trapezoid of the 10 Hz samples of the fuel rate; the "
                      "legend also gives the run's exact total, which Table 2 quotes) and the hybrid's SOC; the "
                      "hybrid run is charge-balanced (final SOC = initial SOC).",
    "energy_flow": "Where the fuel energy goes: the terms of each run's energy audit (they add up to the "
                   "fuel energy, marked by the black tick, to the audit residual).  Not a figure of the paper.",
    "table3_ablation": "Table 3 as bars: the share of the fuel saving attributed to each function of the "
                       "power management, isasim beside the paper, and the absolute contributions.",
}

#: Every figure of the reproduce job, in report order.
REPRODUCE_STEMS = tuple(CAPTIONS)
#: The figure of ``isasim reproduce --optimal`` (drawn in the report's section "How far from the optimum").
OPTIMAL_CAPTIONS = {
    "fig_optimal_soc_isa": "The dynamic-programming optimum (quasi-static model along the hybrid's forward "
                           "trace, charge-sustaining) against the paper's strategy (the charge-balanced forward "
                           "run): SOC (top) and ISA crank torque (bottom; the strategy's as its mean over each "
                           "1 s step of the DP).",
}
OPTIMAL_STEMS = tuple(OPTIMAL_CAPTIONS)


def vehicle_builders(conv_vehicle, isa_vehicle):
    """``[(stem, builder)]`` of the reproduce job's figures that need only its vehicles, not its runs
    (Figs. 1, 3 and 4; either vehicle may be None): they can be drawn while the runs go
    (:func:`drawing_ahead`)."""
    out = []
    map_vehicle = conv_vehicle if conv_vehicle is not None else isa_vehicle
    if map_vehicle is not None:
        out.append(("fig01_bsfc_map", lambda: fig1_bsfc_map(map_vehicle)))
    if isa_vehicle is not None:
        out.append(("fig03_04_power_limits", lambda: fig3_4_power_limits(isa_vehicle)))
    return out


def reproduce_builders(results: dict, report: dict | None):
    """``[(stem, builder)]`` for a reproduce job's results (run key -> Result); only what the runs allow."""
    conv, isa = results.get("conventional"), results.get("isa")
    out = vehicle_builders(conv.vehicle if conv is not None else None, isa.vehicle if isa is not None else None)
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


def figure_files(stems) -> list[str]:
    """File names (PNG and SVG) of the figure stems."""
    return [f"{stem}{ext}" for stem in stems for ext in (".png", ".svg")]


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
    fig.savefig(svg, metadata={"Date": None})
    return [png, svg]


def write_figures(builders, out_dir, log=None, workers=None, ahead=None) -> dict:
    """Build and save each figure (one in memory at a time per process); return stem -> [png, svg].

    A figure whose data do not allow it (e.g. no regenerative braking for Fig. 12) is
    skipped with a note to ``log``.  With ``workers`` > 1 (default: the machine's cores, at
    most 2) and where processes can be forked, the figures are drawn by that many forked
    processes, which inherit the results and matplotlib already imported (drawing is most
    of ``isasim reproduce``'s time, issue 12); the files and the notes are the same as drawn
    in turn, in the builders' order.  ``ahead``: a :func:`drawing_ahead` block's drawing, whose
    figures are taken from it (those it could not draw are drawn here).
    """
    outcomes = ahead.outcomes() if ahead is not None else {}
    rest = [(stem, build) for stem, build in builders if stem not in outcomes]
    outcomes.update(zip((stem for stem, _ in rest), _draw_all(rest, out_dir, workers)))
    written = {}
    for stem, _ in builders:
        paths, note = outcomes[stem]
        if paths is None:
            if log:
                log(note)
        else:
            written[stem] = [Path(p) for p in paths]
    return written


def _draw_all(builders, out_dir, workers) -> list:
    """``[(paths, note)]`` of :func:`_draw_one` for each builder, in turn or by forked processes."""
    workers = min(2, usable_cores()) if workers is None else workers
    if workers > 1 and len(builders) > 1 and "fork" in mp.get_all_start_methods():
        _PENDING[:] = builders
        pool = ProcessPoolExecutor(workers, mp_context=mp.get_context("fork"), initializer=_ignore_sigint)

        def end_drawing():
            # Ctrl-C (the process then ends at once, interrupts.py) or a failed figure: the
            # drawing processes end now, so that none outlives the job holding its output
            # streams or writing into a directory being removed.
            for proc in list((getattr(pool, "_processes", None) or {}).values()):
                proc.kill()

        try:
            with on_interrupt(end_drawing):
                outcomes = list(pool.map(_draw, range(len(builders)), [str(out_dir)] * len(builders)))
        except BaseException:
            end_drawing()
            pool.shutdown(wait=True, cancel_futures=True)
            raise
        finally:
            _PENDING.clear()
        pool.shutdown(wait=True)
        return outcomes
    return [_draw_one(stem, build, out_dir) for stem, build in builders]


#: The builders a forked drawing process reads (set by :func:`write_figures` before forking).
_PENDING: list = []


def _ignore_sigint():
    """A drawing process leaves Ctrl-C to the job, which ends it (:func:`write_figures`)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _draw(index, out_dir):
    stem, build = _PENDING[index]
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


@contextlib.contextmanager
def drawing_ahead(builders, out_dir):
    """A block during which one forked process draws ``builders`` into ``out_dir``: figures whose
    data exist before the block's work, such as the reproduce job's vehicle figures
    (:func:`vehicle_builders`) while its runs go, one run at a time on one core (a warm job's
    second core was idle for its first 2 s, issue 12).

    Yields an :class:`AheadDrawing` for :func:`write_figures`, or None where nothing was started
    (no builders, one usable core, or no safe fork: :func:`~isasim.simulation.warm.forks_safely`):
    the figures are then drawn with the rest.  The process is killed if the block raises or at
    a Ctrl-C, and ends with this process (``PR_SET_PDEATHSIG``)."""
    if not builders or usable_cores() < 2 or not forks_safely():
        yield None
        return
    receive, send = mp.get_context("fork").Pipe(duplex=False)
    proc = mp.get_context("fork").Process(target=_draw_ahead, args=(builders, str(out_dir), send, os.getpid()),
                                          name="isasim-draw", daemon=True)
    try:
        proc.start()
    except OSError:                        # fork refused (a process limit, strict overcommit): drawn later
        proc = None
    send.close()                           # (the child's copy stays open: its end is this one's EOF)
    if proc is None:
        receive.close()
        yield None
        return
    drawing = AheadDrawing(proc, receive)

    def end():
        if proc.is_alive():
            proc.kill()

    try:
        with on_interrupt(end):
            yield drawing
    except BaseException:
        end()
        raise
    finally:
        drawing.outcomes()                 # (at once after a kill: its pipe is closed)
        receive.close()


class AheadDrawing:
    """The figures a :func:`drawing_ahead` process draws."""

    def __init__(self, proc, receive):
        self._proc, self._receive, self._outcomes = proc, receive, None

    def outcomes(self) -> dict:
        """stem -> ``(paths, note)`` as :func:`_draw_one` gives, for each figure the process drew, in
        its order; waits for it.  A figure that raised (other than a skip) and the ones after it are
        missing, and all are if the process died: :func:`write_figures` draws them again, so that
        an error is reported by the job itself."""
        if self._outcomes is None:
            try:
                self._outcomes = dict(self._receive.recv())
            except (EOFError, OSError):
                self._outcomes = {}
            self._proc.join()
        return dict(self._outcomes)


def _draw_ahead(builders, out_dir, send, parent):
    signal.signal(signal.SIGINT, signal.SIG_IGN)      # the job handles Ctrl-C and ends this process
    end_with(parent)
    done = []
    try:
        for stem, build in builders:
            done.append((stem, _draw_one(stem, build, out_dir)))
    except Exception:                                 # noqa: BLE001 - drawn again, and reported, by the job
        pass
    send.send(done)
    send.close()
