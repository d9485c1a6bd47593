"""Reproduce the paper's results (``isasim reproduce``).

Runs, all over ``paper-combined``:

* ``conventional``: the ``hmmwv`` (Table 2, first row);
* ``isa``: the ``hmmwv-isa`` with the paper's strategy, charge-balanced (Table 2, second
  row): the initial SOC ``s*`` searched at least 2 points inside the SOC window, or, when
  the strategy cannot sustain charge there, the run from 50 % (the vehicle file's)
  corrected to zero battery energy, with the reason in its ``charge_balance``;
* ``no_shutoff``, ``no_regen``, ``no_load_point``: the hybrid with one function of the
  strategy switched off (Table 3); "no load point" is the ISA as a plain alternator
  carrying the electrical load, shut-off and regeneration unchanged;
* ``isa_functions_off``: all three off, the base hybrid (the ISA a plain alternator);
* ``belt_alternator``: the base hybrid's hardware (mass, ISA drag, rotor) with the
  electrical load on the conventional truck's belt alternator and the ISA idle.

Table 3 protocol (:mod:`isasim.simulation.ablation`): every hybrid run starts from
``s*`` and is corrected to zero net battery energy at one rate, the J1711 slope fitted to
the base hybrid's runs (``F* = F - r dE``).  Then, with ``F`` the corrected fuel [kg]:

* contribution of function k: ``c_k = F(without k) - F(isa)``; share ``100 c_k / sum(c)``
  (the three add to 100 %, as the paper's do);
* the functions' saving ``S_f = F(isa_functions_off) - F(isa)`` and the interaction
  ``100 (S_f - sum(c)) / S_f``: zero if the functions' savings simply added up;
* the electrical path ``F(belt_alternator) - F(isa_functions_off)``: what replacing the
  belt alternator by the ISA saves, its own row, in no share;
* the added hardware ``F(conventional) - F(belt_alternator)`` (negative: the hybrid's
  mass, ISA spin loss and rotor inertia cost fuel);
* so the total saving ``S = F(conventional) - F(isa)`` = hardware + electrical path + S_f.

Files written to ``out_dir`` (docs/OUTPUT.md):

* ``runs/<run>/``: each run saved by :meth:`Result.save <isasim.Result.save>`
  (``summary.json``, ``timeseries.parquet``, ``result.json``), so that
  ``Result.load`` (and ``isasim plot``) reads it back;
* ``figures/<stem>.png`` and ``.svg``: the paper's figures, drawn from the runs in
  memory (no second simulation), and ``report.html``, one self-contained page;
* ``summary.json``, written last: ``table2``, ``table3``, ``paper``, ``cycle``,
  ``wall_time_s``, ``runs`` (every run's full summary), ``figures`` (stem -> its files,
  relative to ``out_dir``), ``report_html`` and ``figures_wall_time_s``; with ``--optimal``
  also ``optimal`` (the dynamic-programming optimum beside the hybrid, docs/OPTIMAL.md).

``out_dir`` is checked before any simulation runs, written into a temporary sibling and
renamed into place when complete (:func:`isasim.io.staged_directory`): it is either
absent, the previous complete job or the new one, also after a Ctrl-C.  A previous job
is replaced (as a whole, at the end) only with ``force``.
"""
from __future__ import annotations

import contextlib
import sys
import time
from dataclasses import replace
from pathlib import Path

from . import interrupts
from .cycles import load_cycle
from .errors import InputError
from .io import check_output_dir, jsonable, read_json, saved_directory, staged_directory, write_files
from .simulation import storage
from .simulation.ablation import base_strategy, correction_rate
from .simulation.charge_balance import correct_at_rate, search_balanced
from .simulation.result import Result
from .simulation.simulate import simulate
from .strategies import PaperStrategy
from .vehicle import load_vehicle

#: Values quoted by the paper (Tables 2 and 3).
PAPER = {
    "table2": {"conventional": {"fuel_kg": 3.143, "mpg": 9.54}, "isa": {"fuel_kg": 3.025, "mpg": 9.95},
               "improvement_pct": 4.29},
    "table3": {"shutoff_pct": 48.0, "regen_pct": 17.0, "load_point_pct": 35.0, "interaction_pct": None},
}

CYCLE = "paper-combined"

#: The vehicle of the ``belt_alternator`` run: the hybrid with its electrical load on the belt alternator.
BELT_ALTERNATOR = ("hmmwv-isa", {"isa": {"carries_electrical_load": False}})

#: (run key, vehicle name or (name, changes), strategy or None for the conventional truck).
RUNS = (
    ("conventional", "hmmwv", None),
    ("isa", "hmmwv-isa", PaperStrategy()),
    ("no_shutoff", "hmmwv-isa", PaperStrategy(shutoff=False)),
    ("no_regen", "hmmwv-isa", PaperStrategy(regen=False)),
    ("no_load_point", "hmmwv-isa", PaperStrategy(load_point=False)),
    ("isa_functions_off", "hmmwv-isa", base_strategy()),
    ("belt_alternator", BELT_ALTERNATOR, base_strategy()),
)

#: Table 3 rows: (share key, contribution key, run without that function, label).
TABLE3 = (
    ("shutoff_pct", "shutoff", "no_shutoff", "engine shut-off / restart"),
    ("regen_pct", "regen", "no_regen", "brake regeneration"),
    ("load_point_pct", "load_point", "no_load_point", "elimination of inefficient engine points"),
)

PROTOCOL = ("every hybrid case starts from the full hybrid's initial SOC ({soc:.4f}) and is corrected to zero net "
            "battery energy at one rate, {rate:.4f} kg/MJ, the SAE J1711 slope of fuel against battery energy "
            "fitted to the base hybrid's runs carrying {factors} x the electrical load")

DEFAULT_OUT_DIR = "isasim-out"
SUMMARY_NAME = "summary.json"
RUNS_DIR = "runs"
#: The runs the figures draw: the others' time series are dropped from memory once written.
FIGURE_RUNS = ("conventional", "isa")
FIGURES_DIR = "figures"
REPORT_NAME = "report.html"


def output_names(figures: bool = True, optimal: bool = False) -> list[str]:
    """Paths (relative to the output directory) of every file the job writes."""
    names = [SUMMARY_NAME] + [f"{RUNS_DIR}/{key}/{name}" for key, _, _ in RUNS for name in storage.FILES]
    if figures:
        from .plots.captions import OPTIMAL_STEMS, REPRODUCE_STEMS, figure_files
        stems = REPRODUCE_STEMS + (OPTIMAL_STEMS if optimal else ())
        names += [REPORT_NAME] + [f"{FIGURES_DIR}/{name}" for name in figure_files(stems)]
    return names


def reproduce(out_dir=DEFAULT_OUT_DIR, force=False, *, figures: bool = True, optimal: bool = False,
              log=None) -> dict:
    """Run every entry of :data:`RUNS`, write the outputs into ``out_dir`` and return summary.json's content.

    ``figures``: also draw the figures and write report.html.  ``optimal``: also the dynamic-
    programming optimum beside the hybrid (:func:`isasim.optimal.compare.reproduce_section`:
    summary.json's ``optimal``, the report's section and figure; opt-in, as it compiles the DP and
    the replay: about 3-5 s warm, 23-31 s on an empty numba cache, docs/OPTIMAL.md).  ``log(text)`` receives
    progress text (default: written to ``sys.stderr``).  Raises :class:`InputError` if
    an output file exists and ``force`` is false, or ``out_dir`` cannot be created or
    written; nothing is written then.
    """
    log = _stderr if log is None else log
    out = Path(out_dir)
    check_output_dir(out, output_names(figures, optimal), force)       # before any simulation

    t_start = time.perf_counter()
    with staged_directory(out, force, output_names(figures, optimal)) as tmp:    # renamed to out when complete
        runs, writing_s = {}, 0.0

        def keep(key, result):
            """Write the run and book its summary as soon as it is done; a Table 3 run's series are then
            dropped (only :data:`FIGURE_RUNS` are drawn): 4.4 MB each of the peak RSS (issue 12).  The
            figures' runs, once both are done, go to the drawing process."""
            nonlocal writing_s
            start = time.perf_counter()
            storage.write(result, tmp / RUNS_DIR / key)
            runs[key] = jsonable(result.summary())
            writing_s += time.perf_counter() - start
            if key not in FIGURE_RUNS:
                return replace(result, series={})
            figure_runs[key] = result
            if drawing is not None and len(figure_runs) == len(FIGURE_RUNS):
                drawing.draw("isasim.plots.sets:run_figure_builders", *(figure_runs[k] for k in FIGURE_RUNS))
            return result

        figure_runs = {}
        with _drawing_process(tmp / FIGURES_DIR, figures) as drawing:
            results = simulate_runs(log, on_result=keep)
            rate = results["isa"].meta.get("table3_rate")
            report = {"table2": table2(runs), "table3": table3(runs, rate), "paper": PAPER, "cycle": CYCLE,
                      "wall_time_s": time.perf_counter() - t_start - writing_s, "runs": runs,
                      "figures": {}, "report_html": None, "figures_wall_time_s": 0.0}
            if optimal:
                from .optimal.compare import reproduce_section
                log(f"optimal: dynamic programming and its replay on {CYCLE} ... ")
                start = time.perf_counter()
                report["optimal"] = jsonable(reproduce_section(results, load_cycle(CYCLE)))
                log(f"{time.perf_counter() - start:.1f} s\n")
            if figures:
                report.update(_draw(tmp, report, results, log, shown=out, drawing=drawing))
        write_files(tmp, {SUMMARY_NAME: report})
    return report


def _drawing_process(figures_dir: Path, figures: bool):
    """A block in which a process of its own draws the figures (:mod:`isasim.plots.drawing`: this
    process does not import matplotlib), starting with the vehicles' (Figs. 1, 3 and 4) while the
    runs go; a block alone without figures (or where no such process can start: drawn here)."""
    if not figures:
        return contextlib.nullcontext()
    from .plots.drawing import drawing_process
    vehicles = {key: _vehicle(spec) for key, spec, _ in RUNS if key in FIGURE_RUNS}
    return drawing_process(figures_dir, "isasim.plots.sets:vehicle_builders", vehicles["conventional"],
                           vehicles["isa"])


def simulate_runs(log=None, hybrid_changes: dict | None = None, on_result=None) -> dict:
    """Run key -> :class:`~isasim.Result` of every entry of :data:`RUNS` over :data:`CYCLE`, by the
    Table 3 protocol (module docstring): the ``isa`` run's initial SOC searched, every hybrid run
    from it, each corrected at the one rate (``meta["table3_rate"]`` of the ``isa`` run holds it).

    ``hybrid_changes`` (section -> key -> value) modifies every ``hmmwv-isa`` run's vehicle (for
    experiments, e.g. ``{"body": {"added_mass_kg": 0.0}}``).  Each Result's
    ``meta["reproduce_wall_time_s"]`` is its wall time, charge balancing included.
    ``on_result(key, result)``, if given, gets each run as soon as it is done and returns what
    to keep of it.
    """
    log = _stderr if log is None else log
    cycle = load_cycle(CYCLE)
    results = {}
    soc0 = rate = None
    t_start = time.perf_counter()
    for i, (key, spec, strategy) in enumerate(RUNS, start=1):
        log(f"[{i}/{len(RUNS)}] {key}: {_vehicle_label(spec)} on {CYCLE} ... ")
        start = time.perf_counter()
        results[key] = _run(key, spec, strategy, cycle, hybrid_changes, soc0, rate, start)
        log(f"{results[key].meta['reproduce_wall_time_s']:.1f} s (elapsed {time.perf_counter() - t_start:.1f} s)\n")
        if on_result is not None:
            results[key] = on_result(key, results[key])
        if key == "isa":
            soc0, rate = results[key].initial_state["soc"], results[key].meta["table3_rate"]
    return results


def _run(key, spec, strategy, cycle, hybrid_changes, soc0, rate, start):
    """One entry of :data:`RUNS` by the Table 3 protocol (``soc0``, ``rate``: the ``isa`` run's)."""
    veh = _vehicle(spec, hybrid_changes)
    if strategy is None:
        result = simulate(veh, cycle)
    elif key == "isa":
        result, reason, _ = search_balanced(veh, cycle, strategy)
        soc0 = veh.initial_soc if result is None else result.initial_state["soc"]
        rate = correction_rate(veh, cycle, soc0)
        if result is None:
            result = correct_at_rate(simulate(veh, cycle, strategy, initial_soc=soc0), rate["rate_kg_J"],
                                     f"SAE J1711-style correction from the initial SOC {soc0:g}, {reason}")
        else:
            result = correct_at_rate(result, rate["rate_kg_J"], result.meta["charge_balance"]
                                     + "; residual corrected at the Table 3 rate")
        result = replace(result, meta={**result.meta, "table3_rate": rate})
    else:
        result = correct_at_rate(simulate(veh, cycle, strategy, initial_soc=soc0), rate["rate_kg_J"],
                                 f"Table 3 protocol: from the full hybrid's initial SOC {soc0:.4f}")
    return replace(result, meta={**result.meta, "reproduce_wall_time_s": time.perf_counter() - start})


def _vehicle(spec, hybrid_changes=None):
    """A :data:`RUNS` vehicle: a name, or ``(name, changes)`` for a modified one; a hybrid with
    ``hybrid_changes`` applied first."""
    name, changes = (spec, None) if isinstance(spec, str) else spec
    veh = load_vehicle(name)
    if hybrid_changes and veh.is_hybrid:
        veh = veh.modified(hybrid_changes)
    return veh.modified(changes) if changes else veh


def _vehicle_label(spec) -> str:
    return spec if isinstance(spec, str) else f"{spec[0]} (modified)"


def _draw(out: Path, report: dict, results: dict, log, shown=None, drawing=None) -> dict:
    """Draw the figures into ``out/figures`` and write ``out/report.html``; the report's figure keys.

    ``shown``: the directory named in the log (``out`` is then its staging directory); ``drawing``:
    the job's drawing process (:func:`_drawing_process`), which draws what it has not drawn yet;
    what it could not draw (or all, without one) is drawn here."""
    from .plots.captions import OPTIMAL_STEMS, REPRODUCE_STEMS
    from .plots.drawing import written
    from .report import write_report                 # it imports this module

    start = time.perf_counter()
    log(f"figures -> {Path(shown or out) / FIGURES_DIR} ... ")
    stems = REPRODUCE_STEMS + (OPTIMAL_STEMS if report.get("optimal") else ())
    drawn = {}
    if drawing is not None:
        drawing.draw("isasim.plots.sets:reproduce_builders", results, report)
        drawn = drawing.outcomes()
    if all(stem in drawn for stem in stems):
        figures = written(stems, drawn, log)
    else:
        from .plots.sets import reproduce_builders, write_figures
        figures = write_figures(reproduce_builders(results, report), out / FIGURES_DIR, log=log, drawn=drawn)
    path = write_report(out, report, results, figures)
    elapsed = time.perf_counter() - start
    log(f"{len(figures)} figures and {path.name}, {elapsed:.1f} s\n")
    return {"figures": {stem: [str(Path(p).relative_to(out)) for p in paths] for stem, paths in figures.items()},
            "report_html": str(path.relative_to(out)), "figures_wall_time_s": elapsed}


def load_saved(directory, vehicle=None):
    """Read a directory written by ``isasim run --out`` or ``isasim reproduce``: ``(kind, results, report)``.

    ``kind`` is ``"run"`` (``results``: ``{"run": Result}``, ``report`` None) or
    ``"reproduce"`` (``results``: run key -> Result, ``report`` the summary.json
    content).  ``vehicle`` replaces the vehicle saved with each run (see
    :meth:`Result.load <isasim.Result.load>`).  Raises :class:`InputError` for a
    directory that is neither.
    """
    d = saved_directory(directory, "a directory written by 'isasim run --out', 'isasim reproduce' or "
                                   "'isasim sweep'")
    if (d / storage.RECORD_FILE).is_file():
        return "run", {"run": Result.load(d, vehicle)}, None
    path = d / SUMMARY_NAME
    report = read_json(path) if path.is_file() else None
    if not (isinstance(report, dict) and isinstance(report.get("runs"), dict)):
        raise InputError(f"{d}: neither a saved run ({storage.RECORD_FILE}), an 'isasim reproduce' directory "
                         f"({SUMMARY_NAME} with its runs) nor an 'isasim sweep' directory (sweep.json)")
    results = {}
    for key in report["runs"]:
        run_dir = d / RUNS_DIR / key
        if not run_dir.is_dir():
            raise InputError(f"{run_dir}: missing (run {key!r} of {path})")
        results[key] = Result.load(run_dir, vehicle)
    return "reproduce", results, report


def _stderr(text: str) -> None:
    print(text, end="", file=sys.stderr, flush=True)
    interrupts.stderr_line_open(bool(text) and not text.endswith("\n"))    # Ctrl-C: message on a new line


def table2(runs: dict) -> dict:
    """Fuel and MPG of both powertrains and the MPG improvement [%] (the paper's Table 2)."""
    conv, isa = runs["conventional"], runs["isa"]
    return {"conventional": {"fuel_kg": conv["fuel_kg"], "mpg": conv["mpg"]},
            "isa": {"fuel_kg": isa["fuel_kg"], "mpg": isa["mpg"], "soc_initial": isa.get("soc_initial"),
                    "soc_final": isa.get("soc_final"), "charge_balance": isa.get("charge_balance")},
            "improvement_pct": 100.0 * (isa["mpg"] / conv["mpg"] - 1.0)}


def table3(runs: dict, rate: dict | None = None) -> dict:
    """Table 3 from the runs' summaries (fuel already corrected by the protocol): shares of the
    functions' saving [%] (adding to 100 %), the interaction [%], the contributions, the
    electrical path and the added hardware [kg] (module docstring), and the protocol.

    ``rate``: the correction rate's fit (:func:`~isasim.simulation.ablation.correction_rate`);
    without it (or without the base and belt-alternator runs) the keys that need it are None
    and the interaction is taken against the total saving.
    """
    fuel = {key: run["fuel_kg"] for key, run in runs.items()}
    f_isa = fuel["isa"]
    contrib = {name: fuel[run] - f_isa for _, name, run, _ in TABLE3}
    total = sum(contrib.values())
    saving = fuel["conventional"] - f_isa
    base, belt = fuel.get("isa_functions_off"), fuel.get("belt_alternator")
    functions = base - f_isa if base is not None else saving
    out = {share: (100.0 * contrib[name] / total if total else None) for share, name, _, _ in TABLE3}
    out["interaction_pct"] = 100.0 * (functions - total) / functions if functions else None
    out["contributions_kg"] = contrib
    out["electrical_path_kg"] = belt - base if base is not None and belt is not None else None
    out["hardware_kg"] = fuel["conventional"] - belt if belt is not None else None
    out["functions_saving_kg"] = functions
    out["saving_kg"] = saving
    hybrid = [key for key in runs if key != "conventional" and runs[key].get("soc_initial") is not None]
    out["cases"] = {key: {"soc_initial": runs[key]["soc_initial"], "soc_final": runs[key]["soc_final"],
                          "battery_energy_MJ": runs[key].get("audit_battery_stored_change_MJ"),
                          "fuel_kg": fuel[key],
                          "correction_kg": fuel[key] - runs[key].get("fuel_kg_uncorrected", fuel[key])}
                    for key in hybrid}
    soc = runs["isa"].get("soc_initial")
    out["soc_initial"] = soc
    out["correction_rate"] = rate
    out["protocol"] = (PROTOCOL.format(soc=soc, rate=rate["rate_kg_per_MJ"],
                                       factors="/".join(f"{f:g}" for f in rate["factors"]))
                       if rate is not None and soc is not None else None)
    return out


def table2_rows(report: dict) -> list[list[str]]:
    """Rows (header first) of Table 2: ours beside the paper's."""
    ours, paper = report["table2"], report["paper"]["table2"]
    rows = [["Table 2", "fuel [kg] ours", "paper", "MPG ours", "paper"]]
    for key, label in (("conventional", "Conventional HMMWV"), ("isa", "HMMWV with ISA")):
        if key in ours:
            rows.append([label, _fmt("{:.3f}", ours[key]["fuel_kg"]), _fmt("{:.3f}", paper[key]["fuel_kg"]),
                         _fmt("{:.2f}", ours[key]["mpg"]), _fmt("{:.2f}", paper[key]["mpg"])])
    if "improvement_pct" in ours:
        rows.append(["Improvement in MPG", "", "", _fmt("{:.2f} %", ours["improvement_pct"]),
                     _fmt("{:.2f} %", paper["improvement_pct"])])
    return rows


def table3_rows(report: dict) -> list[list[str]]:
    """Rows (header first) of Table 3: shares of the functions' saving, ours beside the paper's, the
    contributions [kg], then the electrical path and the added hardware (in no share) and the total."""
    ours, paper = report["table3"], report["paper"]["table3"]
    contrib = ours.get("contributions_kg", {})
    rows = [["Table 3: saving attributed to", "ours", "paper", "ours [kg]"]]
    for key, name, _, label in TABLE3:
        rows.append([label, _fmt("{:.0f} %", ours[key]), _fmt("{:.0f} %", paper[key]),
                     _fmt("{:+.4f}", contrib.get(name))])
    rows.append(["interaction (not additive)", _fmt("{:+.0f} %", ours["interaction_pct"]), "n/a", ""])
    rows.append(["functions' saving (base hybrid - ISA)", "", "", _fmt("{:+.4f}", ours.get("functions_saving_kg"))])
    rows.append(["electrical path (belt alternator -> ISA)", "", "n/a", _fmt("{:+.4f}", ours.get("electrical_path_kg"))])
    rows.append(["added hardware (mass, ISA drag)", "", "n/a", _fmt("{:+.4f}", ours.get("hardware_kg"))])
    rows.append(["total saving", "", "", _fmt("{:+.4f}", ours["saving_kg"])])
    return rows


def protocol_lines(report: dict) -> list[str]:
    """Table 3's protocol and each case's initial SOC and correction, as lines of text."""
    t3 = report["table3"]
    lines = [f"Table 3 protocol: {t3['protocol']}." if t3.get("protocol") else "Table 3 protocol: n/a"]
    for key, case in (t3.get("cases") or {}).items():
        lines.append(f"  {key:18s} SOC {case['soc_initial']:.4f} -> {case['soc_final']:.4f}, battery "
                     f"{_fmt('{:+.3f}', case['battery_energy_MJ'])} MJ, correction {case['correction_kg']:+.4f} kg, "
                     f"fuel {case['fuel_kg']:.4f} kg")
    return lines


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

