"""Command line: ``isasim run | cycles | vehicles | new-vehicle | map | optimal | reproduce | sweep | plot``
(also ``python -m isasim``).

``main(argv)`` returns the exit code: 0 on success, 2 for bad input (an
:class:`~isasim.errors.InputError`, a missing file, an unwritable ``--out``, an
invalid ``--dt``, or an argparse usage error), 3 when ``run`` finished but its result
is physically invalid (energy books open by more than 1e-3, SOC outside [0, 1], a NaN;
``isasim: invalid result: <reason>`` on stderr); a Ctrl-C exits 130 with
``isasim: interrupted`` (:mod:`isasim.interrupts`).  A run's warnings
(``summary["warnings"]``) go to stderr as ``isasim: warning: <text>``.  Bad input is reported on stderr
as ``isasim: error: <message>``, never as a traceback; any other exception is a
bug and propagates.
"""
from __future__ import annotations

import argparse
import functools
import json
import math
import shlex
import sys
import textwrap
import time
import warnings
from pathlib import Path

from . import __version__, interrupts
from .errors import InputError, InputWarning

# The console script imports this module before it calls main(): a Ctrl-C while numpy, numba
# and pandas load is already handled (isasim.interrupts; the package's __init__ imports nothing).
with interrupts.guard():
    from .cycles import PACKAGED_CYCLES, list_cycles, load_cycle
    from .formats.detect import CHOICES as CYCLE_FORMATS
    from .io import check_output_dir, check_outputs, jsonable, staged_directory, write_files
    from .reproduce import (DEFAULT_OUT_DIR, FIGURES_DIR, REPORT_NAME, SUMMARY_NAME, format_table, load_saved,
                            protocol_lines, reproduce, table2_rows, table3_rows)
    from .simulation import storage
    from .simulation.quasi_static import DEFAULT_DT_S as QS_DT_S, DT_MAX_S as QS_DT_MAX_S, DT_MIN_S as QS_DT_MIN_S
    from .simulation.simulate import DEFAULT_DT_S, DT_MAX_S, DT_MIN_S, MAX_SAMPLES, MODELS, SAMPLE_DT_S, simulate
    from .strategies.ecms import S_LIMIT as ECMS_S_LIMIT
    from .vehicle import list_vehicles, load_vehicle

MAP_NAME = "map.json"   # written by ``isasim map --out``
#: The output directory commands' --force: the directory is written as a whole (docs/OUTPUT.md section 2).
FORCE_HELP = ("replace --out if it already holds isasim output: the whole directory, whatever run, map, "
              "optimal or reproduce output it holds (a directory with any other file, also in figures/ or "
              "runs/<run>/, is never replaced)")
EXIT_OK = 0
EXIT_INPUT = 2
EXIT_INVALID = 3      # the run finished but its result is physically invalid (see simulation/checks.py)
EXIT_INTERRUPTED = interrupts.EXIT_INTERRUPTED    # Ctrl-C



# ------------------------------------------------------------------ commands
def cmd_run(args) -> int:
    dt = None if args.dt is None else _parse_dt(args.dt, args.model)
    sampling = {} if args.sample_dt is None else {"sample_dt_s": _parse_sample_dt(args.sample_dt, args.model)}
    if args.plot and args.out is None:
        raise InputError("--plot needs --out DIR (the figures are written to DIR/figures)")
    if args.out is not None:
        check_output_dir(args.out, storage.FILES, args.force)  # before any work
    if args.format != "auto" and args.cycle.strip().lower() in PACKAGED_CYCLES:
        raise InputError(f"--format {args.format} applies to a --cycle file; {args.cycle} is a packaged "
                         "schedule (drop --format)")
    vehicle = load_vehicle(args.vehicle)
    cycle = load_cycle(args.cycle, format=args.format)
    start = time.perf_counter()
    result = _simulate_run(args, vehicle, cycle, dt, sampling)
    elapsed = time.perf_counter() - start
    summary = jsonable(result.summary())
    if args.out is not None:
        with staged_directory(args.out, args.force, storage.FILES) as tmp:   # renamed to --out when complete
            storage.write(result, tmp)
            if args.plot:
                from .plots.sets import run_builders, write_figures
                figures = write_figures(run_builders(result), tmp / FIGURES_DIR,
                                        log=lambda text: _note(text.rstrip()))
        for name in storage.FILES:
            _note(f"wrote {Path(args.out) / name}")
        if args.plot:
            _note(f"wrote {len(figures)} figures (PNG and SVG) into {Path(args.out) / FIGURES_DIR}")
    if args.json:
        print(json.dumps(summary, allow_nan=False))
    else:
        print(format_summary(summary, balance_runs=result.meta.get("charge_balance_runs"), balance_wall_s=elapsed))
    for text in summary["warnings"]:
        print(f"isasim: warning: {text}", file=sys.stderr)
    if summary["invalid"]:
        print(f"isasim: invalid result: {'; '.join(summary['invalid'])}", file=sys.stderr)
        return EXIT_INVALID
    return EXIT_OK


def _simulate_run(args, vehicle, cycle, dt, sampling):
    """One run with the hybrid options of ``isasim run`` applied (``sampling``: simulate's
    ``sample_dt_s``, if given)."""
    given = {"--strategy": args.strategy != "paper", "--ecms-s": args.ecms_s is not None,
             "--no-shutoff": args.no_shutoff, "--no-regen": args.no_regen, "--no-load-point": args.no_load_point,
             "--initial-soc": args.initial_soc is not None, "--charge-balance": args.charge_balance}
    hybrid_opts = [name for name, used in given.items() if used]
    if args.initial_soc is not None and vehicle.is_hybrid:
        lo, hi = vehicle.battery.soc_min, vehicle.battery.soc_max
        if not lo <= args.initial_soc <= hi:
            raise InputError(f"--initial-soc {args.initial_soc:g}: expected a fraction inside {vehicle.name}'s "
                             f"SOC window [{lo:g}, {hi:g}] ([battery] soc_min, soc_max)")
    if not vehicle.is_hybrid:
        if hybrid_opts:
            raise InputError(f"{', '.join(hybrid_opts)}: {'needs' if len(hybrid_opts) == 1 else 'need'} a hybrid "
                             f"vehicle (one with an ISA, e.g. hmmwv-isa); {vehicle.name} has none")
        return simulate(vehicle, cycle, dt_s=dt, model=args.model, **sampling)
    if args.model != "forward":
        if hybrid_opts:
            raise InputError(f"--model quasi-static runs the hybrid with the ISA idle (zero torque): "
                             f"{', '.join(hybrid_opts)} and the other hybrid options apply to the forward model")
        return simulate(vehicle, cycle, dt_s=dt, model=args.model)
    dt = DEFAULT_DT_S if dt is None else dt
    from .simulation.charge_balance import simulate_charge_balanced
    strategy = _strategy_of(args)
    if args.charge_balance:
        if args.strategy == "ecms" and args.ecms_s is None:
            return _ecms_sustaining(vehicle, cycle, strategy, dt, sampling, args.initial_soc)
        if args.initial_soc is not None:
            raise InputError("--initial-soc and --charge-balance exclude each other (the balance searches the "
                             "initial SOC, or corrects the run from the vehicle file's; only --strategy ecms "
                             "without --ecms-s, whose balance searches its equivalence factor, takes both)")
        return simulate_charge_balanced(vehicle, cycle, strategy, dt_s=dt, **sampling)
    return simulate(vehicle, cycle, strategy, dt_s=dt, initial_soc=args.initial_soc, **sampling)


def _ecms_sustaining(vehicle, cycle, strategy, dt, sampling, initial_soc=None):
    """ECMS charge-balanced by its own method: the equivalence factor searched so that the run from
    ``initial_soc`` (default the vehicle's) ends there (``find_sustaining_s``, as ``isasim optimal``
    does).  An ECMS of fixed ``s`` drains or charges about the same energy from any initial SOC, so the
    initial-SOC search has nothing to find; where no ``s`` sustains the charge, the correction from the
    vehicle's initial SOC at the truck's own rate, with the reason."""
    from dataclasses import replace
    from .simulation.charge_balance import find_sustaining_s, simulate_charge_balanced
    try:
        return find_sustaining_s(vehicle, cycle, strategy, initial_soc=initial_soc, dt_s=dt, **sampling).result
    except InputError as exc:
        if initial_soc is not None:
            raise InputError(f"--initial-soc {initial_soc:g} --charge-balance: {exc}") from None
        res = simulate_charge_balanced(vehicle, cycle, strategy, dt_s=dt, **sampling)
        why = f"no sustaining equivalence factor ({exc}); " + res.meta["charge_balance"]
        return replace(res, meta={**res.meta, "charge_balance": why})


def _strategy_of(args):
    """The hybrid's strategy object from ``--strategy`` and its options."""
    from .strategies import AdaptiveEcmsStrategy, EcmsStrategy, PaperStrategy, RuleStrategy
    if args.strategy == "paper":
        if args.ecms_s is not None:
            raise InputError("--ecms-s applies to --strategy ecms or aecms")
        return PaperStrategy(shutoff=not args.no_shutoff, regen=not args.no_regen,
                             load_point=not args.no_load_point)
    if args.no_load_point:
        raise InputError(f"--no-load-point applies to --strategy paper, not {args.strategy}")
    kw = {"shutoff": not args.no_shutoff, "regen": not args.no_regen}
    if args.strategy == "rule":
        if args.ecms_s is not None:
            raise InputError("--ecms-s applies to --strategy ecms or aecms")
        return RuleStrategy(**kw)
    if args.ecms_s is not None:
        kw["s"] = args.ecms_s
    return (EcmsStrategy if args.strategy == "ecms" else AdaptiveEcmsStrategy)(**kw)


def cmd_cycles(args) -> int:
    rows = [["name", "duration [s]", "distance [mi]", "description"]]
    rows += [[name, f"{dur:g}", f"{dist:.2f}", desc] for name, desc, dur, dist in list_cycles()]
    print(format_table(rows, "lrrl"))
    return EXIT_OK


def cmd_vehicles(args) -> int:
    rows = [["name", "description"]] + [[name, desc] for name, desc in list_vehicles()]
    print(format_table(rows, "ll"))
    return EXIT_OK


def cmd_new_vehicle(args) -> int:
    from .template import new_vehicle

    paths = new_vehicle(args.name, args.source, force=args.force, copy_tables=args.copy_tables)
    for path in paths:
        _note(f"wrote {path}")
    print(f"{paths[0]}: edit it, then: isasim run --vehicle {shlex.quote(str(paths[0]))} --cycle udds")
    return EXIT_OK


def cmd_map(args) -> int:
    from .maps import engine_map_report

    vehicle = load_vehicle(args.vehicle)
    out = Path(args.out) if args.out else None
    names = [MAP_NAME, f"{FIGURES_DIR}/fig1_bsfc_map.png", f"{FIGURES_DIR}/fig1_bsfc_map.svg"]
    if out is not None:
        check_output_dir(out, names, args.force)
    report = engine_map_report(vehicle)
    if out is not None:
        from .plots.maps import fig1_bsfc_map
        from .plots.sets import save_figure
        with staged_directory(out, args.force, names) as tmp:
            save_figure(fig1_bsfc_map(vehicle), tmp / FIGURES_DIR, "fig1_bsfc_map")
            write_files(tmp, {MAP_NAME: report})
    if args.json:
        print(json.dumps(report))
    else:
        at = report["min_at"]
        print(f"{vehicle.name}: minimum BSFC {report['min_bsfc_g_kWh']:.1f} g/kWh at {at['speed_rpm']:.0f} rpm, "
              f"{at['torque_Nm']:.0f} N*m ({100 * at['load_fraction']:.0f} % of full load there)")
        rows = [["speed [rpm]", "full load [N*m]", "min BSFC [g/kWh]", "at [N*m]", "BSFC at full load [g/kWh]"]]
        for j in range(0, len(report["speed_rpm"]), 6):
            col = [(b, t) for b, t in zip((r[j] for r in report["bsfc_g_kWh"]), report["torque_Nm"]) if b is not None]
            if not col:
                continue
            b_min, t_min = min(col)
            rows.append([f"{report['speed_rpm'][j]:.0f}", f"{report['full_load_Nm'][j]:.0f}", f"{b_min:.1f}",
                         f"{t_min:.0f}", f"{col[-1][0]:.1f}"])
        print(format_table(rows, "rrrrr"))
    if out is not None:
        _note(f"wrote {out / MAP_NAME} and Fig. 1 (PNG and SVG) into {out / FIGURES_DIR}")
    return EXIT_OK


def cmd_optimal(args) -> int:
    from .optimal.compare import (HEADER, OPTIMAL_FIGURE, OPTIMAL_NAME, captured_notes, grid_text, optimal_comparison,
                                  reference_text, reference_warning, table_rows)
    out_dir = Path(args.out) if args.out else None
    names = [OPTIMAL_NAME, f"{FIGURES_DIR}/{OPTIMAL_FIGURE}.png", f"{FIGURES_DIR}/{OPTIMAL_FIGURE}.svg"]
    if out_dir is not None:
        check_output_dir(out_dir, names, args.force)
    vehicle = load_vehicle(args.vehicle)
    cycle = load_cycle(args.cycle)
    conventional = None if args.conventional is None else load_vehicle(args.conventional)
    result = optimal_comparison(vehicle, cycle, conventional, soc_points=args.soc_points, levels=args.levels,
                                keep_runs=out_dir is not None, battery=args.dp_battery, vp_points=args.vp_points)
    if (warning := reference_warning(result)) is not None:
        print(f"isasim: warning: {warning}", file=sys.stderr)
    runs = result.pop("_runs", None)
    report = jsonable(result)
    if out_dir is not None:
        from .plots.optimal import dp_trajectory, fig_optimal
        from .plots.sets import save_figure
        with staged_directory(out_dir, args.force, names) as tmp:
            figure = fig_optimal(dp_trajectory(runs["dp"]), runs["paper"], runs["replay"])
            save_figure(figure, tmp / FIGURES_DIR, OPTIMAL_FIGURE)
            write_files(tmp, {OPTIMAL_NAME: report})
    if args.json:
        print(json.dumps(report, allow_nan=False))
    else:
        grid = report["dp"]["grid"]
        print(f"{vehicle.name} on {cycle.name} (DP grid: {grid_text(grid)}, {grid['dt_s']:g} s steps); "
              f"{reference_text(report)}")
        print(format_table([HEADER] + table_rows(report)))
        for note in captured_notes(report):
            print(f"note: {note}")
    if out_dir is not None:
        _note(f"wrote {out_dir / OPTIMAL_NAME} and the figure {OPTIMAL_FIGURE} (PNG and SVG) "
              f"into {out_dir / FIGURES_DIR}")
    return EXIT_OK


def cmd_reproduce(args) -> int:
    report = reproduce(args.out, args.force, optimal=args.optimal)
    print(format_table(table2_rows(report)))
    print()
    print(format_table(table3_rows(report)))
    print()
    isa = report["table2"]["isa"]
    if isa.get("charge_balance"):
        print(f"Table 2 hybrid: {isa['charge_balance']}.")
    print("\n".join(protocol_lines(report)))
    _note(f"wrote {Path(args.out) / 'summary.json'} and the runs")
    if report.get("report_html") is not None:
        _note(f"wrote {Path(args.out) / report['report_html']} and {len(report['figures'])} figures "
              f"(PNG and SVG) into {Path(args.out) / FIGURES_DIR}")
    return EXIT_OK


def cmd_sweep(args) -> int:
    from .sweeps import examples, job
    from .sweeps.report import unranked_note
    if (args.spec is None) == (args.example is None):
        raise InputError("give a sweep spec (SPEC.toml) or --example NAME, not both"
                         if args.spec else "give a sweep spec (SPEC.toml) or --example NAME")
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers {args.workers}: expected at least 1")
    spec = examples.path(args.example) if args.example else args.spec
    out = Path(args.out)
    df = job.sweep(spec, out, engine="serial" if args.serial else "local", workers=args.workers, dask=args.dask,
                   timeseries=args.timeseries, progress=not args.no_progress, log=_note)
    print(format_sweep(df))
    note = unranked_note(df)
    if note:
        print(f"isasim: warning: {note}", file=sys.stderr)
    failed = int((df["status"] != "ok").sum()) if len(df) else 0
    if failed:
        print(f"isasim: warning: {failed} of {len(df)} runs failed (column 'error' of the table)", file=sys.stderr)
    _note(f"wrote {out} ({df.attrs['sweep']['batches_total']} batches; isasim.load_sweep('{out}') reads the table)")
    if args.plot:
        _plot_sweep(out, force=True)
    return EXIT_OK


def format_sweep(df) -> str:
    """The sweep's best designs (by fuel saving, else by fuel, then each schedule apart) as a small
    table under a line that says what it ranks and how many runs it leaves out."""
    from .plots.sweep import metric, ranked
    from .sweeps.report import best_rows, ranked_per_schedule
    rows = best_rows(df, 5)
    if not rows:
        return "no finished design run"
    label = metric(df)[1].replace(" [%]", "").replace(" [kg]", "")
    per = ", each schedule apart" if ranked_per_schedule(df) else ""
    pool, method, _ = ranked(df)
    which = f", charge balance {method} only" if method else ""
    title = (f"the best {len(rows) - 1} of {len(pool)} design runs by {label}{per}{which} "
             "(the whole table: isasim.load_sweep(DIR))")
    return title + "\n" + format_table(rows, "l" + "r" * (len(rows[0]) - 1))


def _plot_sweep(directory, force: bool) -> None:
    from .sweeps.report import write_sweep_figures
    written = write_sweep_figures(directory, force, log=lambda text: _note(text.rstrip()))
    _note(f"wrote {len(written)} figures (PNG and SVG) into {Path(directory) / FIGURES_DIR} and "
          f"{Path(directory) / REPORT_NAME}")


def cmd_plot(args) -> int:
    from .plots.sets import figure_files, reproduce_builders, run_builders, write_figures
    from .sweeps.store import is_sweep_dir

    if is_sweep_dir(args.result_dir):
        _plot_sweep(args.result_dir, args.force)
        return EXIT_OK

    kind, results, report = load_saved(args.result_dir, args.vehicle)
    builders = reproduce_builders(results, report) if kind == "reproduce" else run_builders(results["run"])
    out = Path(args.result_dir) / FIGURES_DIR
    names = figure_files([stem for stem, _ in builders])
    # a reproduce directory: report.html (it shows the figures) and summary.json (it lists them) are
    # refreshed with the figures; summary.json is updated in place, so only report.html needs --force
    lift = (REPORT_NAME, SUMMARY_NAME) if kind == "reproduce" else ()
    check_outputs(out.parent, [REPORT_NAME] if lift else [], args.force)
    start = time.perf_counter()
    # the figures (and report.html, summary.json) are replaced as a whole when complete: no old figure stays
    with staged_directory(out, args.force, names, holds="figures", lift=lift) as tmp:
        figures = write_figures(builders, tmp, log=lambda text: _note(text.rstrip()))
        if lift:
            from .report import render_html
            listed = {stem: [f"{FIGURES_DIR}/{Path(p).name}" for p in paths] for stem, paths in figures.items()}
            summary = {**report, "figures": listed, "report_html": REPORT_NAME,
                       "figures_wall_time_s": time.perf_counter() - start}
            write_files(tmp, {REPORT_NAME: render_html(summary, results, figures), SUMMARY_NAME: summary})
    _note(f"wrote {len(figures)} figures (PNG and SVG) into {out}"
          + (f", {out.parent / REPORT_NAME} and the figure list of {out.parent / SUMMARY_NAME}" if lift else ""))
    return EXIT_OK


# ------------------------------------------------------------------ helpers
def _note(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def _parse_soc(text: str) -> float:
    """``--initial-soc`` as a fraction from 0 to 1."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a fraction from 0 to 1, got {text!r}") from None
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a fraction from 0 to 1, got {text}")
    return value


def _parse_ecms_s(text: str) -> float:
    """``--ecms-s`` as a number from 0 to :data:`isasim.strategies.ecms.S_LIMIT`."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an equivalence factor from 0 to {ECMS_S_LIMIT:g}, "
                                         f"got {text!r}") from None
    if not 0.0 <= value <= ECMS_S_LIMIT:
        raise argparse.ArgumentTypeError(f"expected an equivalence factor from 0 to {ECMS_S_LIMIT:g}, got {text}")
    return value


def _parse_dt(text: str, model: str = "forward") -> float:
    """``--dt`` as a float inside ``model``'s range (the one :func:`simulate` checks too, so the
    message names the option the user typed rather than the API's ``dt_s``)."""
    lo, hi, default = (QS_DT_MIN_S, QS_DT_MAX_S, QS_DT_S) if model == "quasi-static" \
        else (DT_MIN_S, DT_MAX_S, DEFAULT_DT_S)
    dt = _positive_seconds("--dt", text, "time step", default)
    if not lo <= dt <= hi:
        raise InputError(f"--dt {text}: the {model} model expects a time step from {lo:g} to {hi:g} s "
                         f"(default {default:g})")
    return dt


def _parse_sample_dt(text: str, model: str) -> float:
    """``--sample-dt`` as a positive number of seconds (its range, from the time step to the
    schedule's duration, is :func:`simulate`'s to check, which names the option)."""
    if model != "forward":
        raise InputError(f"--sample-dt: the {model} model records one row per time step (--dt)")
    return _positive_seconds("--sample-dt", text, "output interval", SAMPLE_DT_S)


def _positive_seconds(option: str, text: str, what: str, example: float) -> float:
    """``text`` of ``option`` as a finite positive number of seconds, else an InputError naming the
    option and ``what`` it is (a "time step", an "output interval") with an ``example`` value."""
    article = "an" if what[0] in "aeiou" else "a"
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"{option} {text}: expected {article} {what} in seconds, e.g. {example:g}") from None
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"{option} {text}: expected a positive {what} in seconds, e.g. {example:g}")
    return value


def _num(value, fmt: str) -> str:
    return "n/a" if value is None else format(value, fmt)


def format_summary(s: dict, balance_runs: int | None = None, balance_wall_s: float | None = None) -> str:
    """The main numbers of a run summary as a small two-column table.

    ``simulation time`` and ``kernel load`` are those of the run shown; a charge-balanced run
    is one of ``balance_runs`` simulations (the first of which loaded the kernel), so their
    count and the wall time of all of them, ``balance_wall_s`` [s], get a row of their own."""
    rows = [
        ("fuel", _num(s["fuel_kg"], ".3f"), "kg"),
        ("fuel volume", _num(s["fuel_L"], ".3f"), "L"),
        ("fuel economy", _num(s["mpg"], ".2f"), "MPG"),
        ("fuel consumption", _num(s["L_per_100km"], ".1f"), "L/100 km"),
        ("distance", _num(s["distance_mi"], ".3f"), "mi"),
        ("distance", _num(s["distance_km"], ".3f"), "km"),
        ("duration", _num(s["duration_s"], ".1f"), "s"),
        ("trace error (rms)", _num(s["trace_rms_error_mph"], ".2f"), "mph"),
        ("time outside +/-2 mph", _num(s["trace_time_outside_2mph_s"], ".1f"), "s"),
        ("largest trace error", _num(s.get("trace_max_error_mph"), ".2f"), "mph"),
    ]
    if s.get("soc_initial") is not None or s.get("soc_final") is not None:
        rows.append(("state of charge", f"{_num(s['soc_initial'], '.3f')} -> {_num(s['soc_final'], '.3f')}", "(fraction)"))
    if "engine_off_time_s" in s:
        rows += [
            ("engine off", _num(s["engine_off_time_s"], ".1f"), f"s ({s['engine_starts']} restarts)"),
            ("ISA motor / generator", f"{_num(s['isa_motor_energy_kJ'], '.0f')} / "
                                      f"{_num(s['isa_generator_energy_kJ'], '.0f')}", "kJ (shaft)"),
            ("regeneration", _num(s["regen_energy_kJ"], ".0f"), "kJ (generated while braking, unfuelled)"),
        ]
    rows += [
        ("energy audit error", _num(s["energy_audit_rel_error"], ".1e"), "(relative)"),
        ("simulation time", _num(s["wall_time_s"], ".3f"), "s (wall, the compiled loop)"),
        ("kernel load", _num(s.get("load_time_s"), ".2f"), f"s ({s.get('kernel_load', 'in memory')})"),
    ]
    if balance_runs:
        rows[-2] = (rows[-2][0], rows[-2][1], "s (wall, the compiled loop, of the run shown)")
        rows.append(("charge balance runs", _num(balance_wall_s, ".2f"),
                     f"s (wall, all {balance_runs} simulations, kernel load included)"))
    head = f"{s['vehicle']} on {s['cycle']} (dt {s['time_step_s']:g} s)"
    text = head + "\n" + format_table([[a, b, c] for a, b, c in rows], "lrl")
    if s.get("charge_balance"):
        text += f"\ncharge balance: {s['charge_balance']}"
    return text


# ------------------------------------------------------------------ parser
_Formatter = argparse.RawDescriptionHelpFormatter


def _wrap(text: str) -> str:
    return textwrap.fill(text, 78)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="isasim", formatter_class=_Formatter,
        description=_wrap("Simulate conventional and ISA mild-hybrid vehicle powertrains over drive schedules."),
        epilog="examples:\n"
               "  isasim run --vehicle hmmwv --cycle udds\n"
               "  isasim cycles\n"
               "  isasim new-vehicle my_truck --from hmmwv\n"
               "  isasim map --vehicle hmmwv\n"
               "  isasim reproduce --out results\n"
               "  isasim sweep --example isa-sizing --out sizing\n"
               "  isasim plot results\n\n"
               "Run 'isasim COMMAND --help' for the options of a command.")
    parser.add_argument("--version", action="version", version=f"isasim {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    p = sub.add_parser(
        "run", formatter_class=_Formatter, help="simulate one vehicle over one drive schedule",
        description=_wrap("Simulate one vehicle over one drive schedule and print the summary "
                          "(fuel, fuel economy, distance, trace error, energy audit)."),
        epilog="examples:\n"
               "  isasim run --vehicle hmmwv --cycle udds\n"
               "  isasim run --vehicle my_truck.toml --cycle my_route.csv --json\n"
               "  isasim run --vehicle hmmwv --cycle paper-combined --out results/ --force\n"
               "  isasim run --vehicle hmmwv-isa --cycle udds --out results/ --plot\n\n"
               "--out saves the run into DIR: summary.json, timeseries.parquet and result.json\n"
               "(--plot: and the figures in DIR/figures); an existing DIR is only replaced,\n"
               "as a whole, with --force.  See 'isasim vehicles' and 'isasim cycles' for the packaged names.")
    p.add_argument("--vehicle", required=True, metavar="NAME_OR_TOML",
                   help="packaged vehicle name or path to a vehicle TOML file")
    p.add_argument("--cycle", required=True, metavar="NAME_OR_FILE",
                   help="packaged drive schedule name or path to a schedule file (see --format)")
    p.add_argument("--format", choices=CYCLE_FORMATS, default="auto",
                   help="format of a --cycle file: isasim CSV, EPA schedule text (title, heading, time and mph), "
                        "VECTO cycle (<s>,<v>,<stop> or <t>,<v>); auto tells them apart by content "
                        "(default: %(default)s; docs/FORMATS.md)")
    p.add_argument("--dt", metavar="SECONDS", help=f"time step [s]: forward model from {DT_MIN_S:g} to {DT_MAX_S:g} "
                   f"(default {DEFAULT_DT_S:g}); quasi-static from {QS_DT_MIN_S:g} to {QS_DT_MAX_S:g} (default {QS_DT_S:g})")
    p.add_argument("--sample-dt", metavar="SECONDS",
                   help=f"output interval [s] of the time series (forward model): from the time step to the "
                        f"schedule's duration, rounded to whole steps (default {SAMPLE_DT_S:g}; at most "
                        f"{MAX_SAMPLES:,} rows a run); the totals do not depend on it")
    p.add_argument("--model", choices=MODELS, default="forward",
                   help="forward-dynamic (a driver follows the schedule) or quasi-static (backward from the "
                        "schedule, docs/QUASI_STATIC.md; a hybrid runs with its ISA idle, the pack carrying the "
                        "electrical load, and takes no hybrid option) (default: %(default)s)")
    p.add_argument("--json", action="store_true",
                   help="print the full summary as one JSON object (and nothing else) on stdout")
    p.add_argument("--out", metavar="DIR",
                   help="save the run into DIR (summary.json, timeseries.parquet, result.json)")
    p.add_argument("--plot", action="store_true",
                   help="also draw the figures of this run into DIR/figures (needs --out)")
    p.add_argument("--force", action="store_true", help=FORCE_HELP)
    h = p.add_argument_group("hybrid vehicles (power management: the paper's by default)")
    h.add_argument("--strategy", choices=("paper", "ecms", "aecms", "rule"), default="paper",
                   help="power management: the paper's rule, ECMS, adaptive ECMS, or the rule-based baseline "
                        "(docs/STRATEGIES.md)")
    h.add_argument("--ecms-s", type=_parse_ecms_s, metavar="S",
                   help=f"ECMS / A-ECMS equivalence factor [-], from 0 to {ECMS_S_LIMIT:g} (default 2.5; the "
                        "sustaining one is searched by isasim.simulation.charge_balance.find_sustaining_s)")
    h.add_argument("--no-shutoff", action="store_true", help="never stop the engine at rest")
    h.add_argument("--no-regen", action="store_true",
                   help="no regenerative braking (with --no-load-point the ISA still generates the "
                        "electrical load while braking, as an alternator does: its regeneration row is that)")
    h.add_argument("--no-load-point", action="store_true", help="no load-point shifting: the ISA a plain alternator carrying the electrical load")
    h.add_argument("--initial-soc", type=_parse_soc, metavar="FRACTION",
                   help="initial state of charge, inside the battery's SOC window (default: the vehicle file's)")
    h.add_argument("--charge-balance", action="store_true",
                   help="search the initial SOC so that the run ends where it started (within 0.5 %%); where "
                        "no SOC inside the window does (a strategy that charges toward a target of its own, as "
                        "the paper's does), correct the fuel to no net battery energy (SAE J1711) instead, at "
                        "the truck's own rate, as isasim reproduce (Table 3) and isasim optimal do; --strategy "
                        "ecms without --ecms-s: search the equivalence factor that ends the run where it "
                        "started (within 0.2 %%; from --initial-soc if given). The summary's charge_balance "
                        "line says which")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser(
        "cycles", formatter_class=_Formatter, help="list the packaged drive schedules",
        description="List the packaged drive schedules: name, duration, distance, description.",
        epilog="example:\n  isasim cycles\n\n"
               "Any name listed can be passed to 'isasim run --cycle'; so can a CSV file\n"
               "with columns time_s and speed_mph (or speed_m_s, speed_km_h), optional grade_pct,\n"
               "an EPA schedule text file or a VECTO driving cycle (see 'isasim run --format').")
    p.set_defaults(func=cmd_cycles)

    p = sub.add_parser(
        "vehicles", formatter_class=_Formatter, help="list the packaged vehicles",
        description="List the packaged vehicles.",
        epilog="example:\n  isasim vehicles\n\n"
               "Any name listed can be passed to 'isasim run --vehicle'; so can a TOML file,\n"
               "which may start with  extends = \"hmmwv\"  and change only some keys\n"
               "('isasim new-vehicle NAME --from hmmwv' writes an editable copy).")
    p.set_defaults(func=cmd_vehicles)

    p = sub.add_parser(
        "new-vehicle", formatter_class=_Formatter, help="write an editable vehicle TOML from a packaged vehicle",
        description=_wrap("Write NAME.toml, a copy of a packaged vehicle (comments and sources included) "
                          "named NAME, to edit and pass to 'isasim run --vehicle NAME.toml'.  Its package: "
                          "table references work from any folder; --copy-tables writes the tables beside "
                          "it as well.  The file is validated before it is written."),
        epilog="examples:\n  isasim new-vehicle my_truck --from hmmwv\n"
               "  isasim new-vehicle trucks/my_hybrid.toml --from hmmwv-isa --copy-tables\n\n"
               "Existing files are only overwritten with --force.")
    p.add_argument("name", metavar="NAME", help="vehicle name; writes NAME.toml (or the .toml path given)")
    p.add_argument("--from", dest="source", default="hmmwv", metavar="VEHICLE",
                   help="packaged vehicle to start from (default: %(default)s; see 'isasim vehicles')")
    p.add_argument("--copy-tables", action="store_true",
                   help="also write the CSV tables it references into NAME-tables/ and point at them (the "
                        "tables of a vehicle it extends, e.g. hmmwv-isa's engine maps, stay package: "
                        "references: copy that vehicle for them)")
    p.add_argument("--force", action="store_true", help="overwrite existing files")
    p.set_defaults(func=cmd_new_vehicle)

    p = sub.add_parser(
        "map", formatter_class=_Formatter, help="the engine's BSFC map, full-load curve and minimum",
        description=_wrap("Print the engine map of a vehicle: the minimum BSFC and where it is, and per "
                          "speed the full-load torque, the lowest BSFC and BSFC at full load; --json prints "
                          "the whole grid; --out also draws the paper's Fig. 1 for that vehicle."),
        epilog="examples:\n  isasim map --vehicle hmmwv\n  isasim map --vehicle my_truck.toml --json\n"
               "  isasim map --vehicle hmmwv --out hmmwv-map\n\n"
               "--json: {speed_rpm, torque_Nm, bsfc_g_kWh (rows: torque, null above full load),\n"
               "full_load_Nm, min_bsfc_g_kWh, min_at: {speed_rpm, torque_Nm, load_fraction}}.\n"
               "--out writes DIR/map.json and DIR/figures/fig1_bsfc_map.png|svg.")
    p.add_argument("--vehicle", required=True, metavar="NAME_OR_TOML",
                   help="packaged vehicle name or path to a vehicle TOML file")
    p.add_argument("--json", action="store_true", help="print the map as one JSON object on stdout")
    p.add_argument("--out", metavar="DIR", help="write map.json and Fig. 1 into DIR")
    p.add_argument("--force", action="store_true", help=FORCE_HELP)
    p.set_defaults(func=cmd_map)

    optimal_help = ("How good is each power-management strategy: the fuel-optimal charge-sustaining run by "
                    "dynamic programming on the quasi-static model, that optimum replayed in the forward model, "
                    "and the paper's strategy, ECMS, A-ECMS and the rule baseline, each charge-balanced, on one "
                    "hybrid and schedule (docs/OPTIMAL.md).")
    optimal_epilog = ("examples:\n  isasim optimal --vehicle hmmwv-isa --cycle udds\n"
                      "  isasim optimal --vehicle hmmwv-isa --cycle paper-combined --json --out opt\n\n"
                      "Columns: fuel [kg], MPG, saving against the conventional truck [%], the share of\n"
                      "the DP's saving captured [%] (n/a, with a note, when the DP's own saving is below\n"
                      "1 %; a note names the runs that save more than the DP and why they can), final\n"
                      "SOC, wall time [s].\n"
                      "--out writes "
                      "DIR/optimal.json and DIR/figures/fig_optimal_soc_isa.png|svg.")
    p = sub.add_parser("optimal", formatter_class=_Formatter, help="dynamic-programming optimum against every strategy",
                       description=_wrap(optimal_help), epilog=optimal_epilog)
    p.add_argument("--vehicle", required=True, metavar="NAME_OR_TOML", help="a hybrid vehicle (name or TOML file)")
    p.add_argument("--cycle", required=True, metavar="NAME_OR_CSV", help="drive schedule (name or CSV file)")
    p.add_argument("--conventional", metavar="NAME_OR_TOML",
                   help="the conventional vehicle the savings are measured against (default: the one the "
                        "hybrid's file extends, e.g. hmmwv for hmmwv-isa)")
    p.add_argument("--soc-points", type=int, default=201, metavar="N", help="DP SOC grid points (default: %(default)s)")
    p.add_argument("--levels", type=int, default=41, metavar="N",
                   help="DP ISA torque levels, odd (default: %(default)s)")
    p.add_argument("--dp-battery", choices=("rc", "steady"), default="rc",
                   help="the DP's pack: rc = SOC and polarization voltage as states (a lower bound of the forward "
                        "model), steady = SOC only, 8 x faster (default: %(default)s; docs/OPTIMAL.md)")
    p.add_argument("--vp-points", type=int, default=5, metavar="N",
                   help="DP polarization-voltage grid points with --dp-battery rc (default: %(default)s)")
    p.add_argument("--json", action="store_true", help="print the comparison as one JSON object on stdout")
    p.add_argument("--out", metavar="DIR", help="write optimal.json and the SOC / ISA torque figure into DIR")
    p.add_argument("--force", action="store_true", help=FORCE_HELP)
    p.set_defaults(func=cmd_optimal)

    p = sub.add_parser(
        "reproduce", formatter_class=_Formatter, help="reproduce the paper's Tables 2 and 3",
        description=_wrap("Reproduce the paper's Tables 2 and 3: run the conventional hmmwv and the "
                          "hmmwv-isa (with each power-management function switched off in turn) on "
                          "paper-combined, compare fuel, fuel economy and the attribution of the saving "
                          "with the paper, and draw the paper's figures into a self-contained HTML report."),
        epilog="example:\n  isasim reproduce --out results\n\n"
               "Writes DIR/runs/<run>/ (each run saved as by 'isasim run --out'),\n"
               "DIR/figures/*.png|svg, DIR/report.html and DIR/summary.json; an existing DIR\n"
               "is only replaced, as a whole, with --force.")
    p.add_argument("--out", default=DEFAULT_OUT_DIR, metavar="DIR", help="output directory (default: %(default)s)")
    p.add_argument("--force", action="store_true", help=FORCE_HELP)
    p.add_argument("--optimal", action="store_true",
                   help="also the dynamic-programming optimum beside the hybrid: a report section and its figure "
                        "(about 3-5 s more warm, 23-31 s on an empty numba cache: docs/OPTIMAL.md)")
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser(
        "sweep", formatter_class=_Formatter, help="a design sweep: many variants, resumable, local or on Dask",
        description=_wrap("Run a design sweep: every variant of a TOML spec ([sweep] vehicles, cycles, "
                          "strategy, charge_balance; [grid] full factorial; [sample] sobol or lhs) on each "
                          "schedule, in batches on every core (or a Dask cluster), one Parquet file per "
                          "finished batch in DIR; a rerun skips finished batches.  docs/SWEEPS.md."),
        epilog="examples:\n"
               "  isasim sweep --example isa-sizing --out sizing --plot\n"
               "  isasim sweep study.toml --out study\n"
               "  isasim sweep study.toml --out study --dask local --workers 2\n"
               "  isasim sweep study.toml --out study --dask tcp://scheduler:8786\n\n"
               "A Ctrl-C keeps the finished batches: the same command again resumes.  The table:\n"
               "isasim.load_sweep(DIR) (a pandas DataFrame).  isasim plot DIR redraws the figures.")
    p.add_argument("spec", nargs="?", metavar="SPEC.toml", help="the sweep specification")
    p.add_argument("--example", choices=("isa-sizing",),
                   help="run a packaged spec (isa-sizing: ISA 5-30 kW x 15-50 modules on paper-combined)")
    p.add_argument("--out", default="isasim-sweep", metavar="DIR", help="sweep directory (default: %(default)s)")
    p.add_argument("--timeseries", action="store_true", help="also save every run's time series (DIR/runs/)")
    p.add_argument("--dask", metavar="ADDRESS", help="run on a dask.distributed scheduler at ADDRESS, or 'local' "
                   "for a LocalCluster (needs isasim[dask])")
    p.add_argument("--workers", type=int, metavar="N", help="worker processes (default: every core this process may use)")
    p.add_argument("--serial", action="store_true", help="run in this process, one batch after the other")
    p.add_argument("--plot", action="store_true", help="draw the trade-off figures and report.html into DIR")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser(
        "plot", formatter_class=_Formatter, help="redraw the figures of a saved run, reproduce or sweep directory",
        description=_wrap("Redraw the figures from a saved directory: an 'isasim reproduce' directory "
                          "(summary.json and runs/<run>/) or an 'isasim run --out' directory "
                          "(result.json and timeseries.parquet).  The maps come from the vehicle saved "
                          "with each run (or --vehicle)."),
        epilog="examples:\n  isasim plot isasim-out\n  isasim plot results/ --force\n"
               "  isasim plot runs/a --vehicle my_truck.toml\n\n"
               "Writes RESULT_DIR/figures/*.png and *.svg; existing figures are only\n"
               "replaced, as a whole, with --force.")
    p.add_argument("result_dir", metavar="RESULT_DIR",
                   help="directory written by 'isasim reproduce', 'isasim run --out' or 'isasim sweep'")
    p.add_argument("--vehicle", metavar="NAME_OR_TOML",
                   help="vehicle for the maps and the audit (default: the one saved with the run)")
    p.add_argument("--force", action="store_true",
                   help="replace RESULT_DIR/figures as a whole (never one holding anything but figure files)")
    p.set_defaults(func=cmd_plot)
    return parser


def main(argv=None) -> int:
    """Run the command line with ``argv`` (default ``sys.argv[1:]``); return the exit code.

    A Ctrl-C (SIGINT) ends the process with ``isasim: interrupted`` on stderr and exit code
    130 (:mod:`isasim.interrupts`).  Called as the program (``argv`` None) it does not
    return: it flushes the output and ends the process with the code, so that a Ctrl-C
    cannot fall into Python's shutdown (see :func:`isasim.interrupts.exit_process`)."""
    with interrupts.guard(keep=argv is None):
        code = _dispatch(argv)
        if argv is None:
            interrupts.exit_process(code)
    return code


def _show_warning(message, category, filename, lineno, file=None, line=None, *, shown=None):
    """A warning about the user's input as ``isasim: warning: ...``, once a command (``shown``: the
    texts said so far; Python's own once-a-place registry is reset by any ``catch_warnings``, as
    scipy's imports do); any other warning as Python shows it."""
    if issubclass(category, InputWarning):
        if shown is None or str(message) not in shown:
            print(f"isasim: warning: {message}", file=sys.stderr)
        if shown is not None:
            shown.add(str(message))
    else:
        sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))


def _dispatch(argv) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:              # --help, --version, usage errors
        return exc.code if isinstance(exc.code, int) else (EXIT_OK if exc.code is None else EXIT_INPUT)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("default", InputWarning)
            warnings.showwarning = functools.partial(_show_warning, shown=set())
            return args.func(args)
    except InputError as exc:
        print(f"isasim: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:              # raised by code itself (the handler exits before)
        print("isasim: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:                # the reader went away (`isasim map --json | head`): not an error
        return EXIT_OK


__all__ = ["main", "build_parser", "format_summary"]
