"""One self-contained HTML report of a reproduce job (``report.html``).

``write_report(out_dir, report, results, figures)`` writes Tables 2 and 3 beside the
paper's, every figure (PNG embedded as a base64 ``data:`` URI) with its caption, the
per-run numbers, the model and parameter summary with sources (built from each
vehicle's validated values and the comments of its TOML file: the packaged files cite
a source for every value), the calibration statement (:data:`CALIBRATION_STATEMENT`)
and the run metadata.  No network: inline CSS, no scripts, no external fonts or images.
"""
from __future__ import annotations

import base64
import datetime as _dt
import html
import platform
import re
from pathlib import Path

from . import __version__
from .io import write_files
from .plots.captions import CAPTIONS, OPTIMAL_CAPTIONS, captions_for
from .reproduce import RUNS, table2_rows, table3_rows
from .vehicle import HYBRID_SCHEMA, SCHEMA, source_files

#: The calibration statement of the report; ``{...}`` fields are filled from the conventional vehicle.
CALIBRATION_STATEMENT = (
    "Only the conventional truck is calibrated, and only to the paper's Table 2 fuel of the conventional "
    "HMMWV (3.143 kg over the 1400 s city-highway schedule).  With the central values of the public "
    "road-load ranges the model uses about 15 % less fuel, so the parameters that move fuel enough are "
    "in the upper part of their public ranges: test mass {test_mass_kg:g} kg, drag area Cd·A "
    "{drag_area_m2:g} m², rolling-resistance coefficient {rolling_resistance:g}, electrical load "
    "{electrical_kW:g} kW (marked [cal] in the parameter table); the pumps ({pump_torque_Nm:g} N·m) and "
    "the fan ({fan_power_kW:g} kW at {fan_speed_rpm:g} rpm) are isasim estimates.  Every other value comes from public data (ADVISOR 2003, Project Chrono, the paper's Table 1) "
    "or is a stated isasim choice.  The hybrid (ISA, battery, power management) is not tuned to the "
    "paper's hybrid row of Table 2 nor to Table 3: its numbers are predictions of the same truck with "
    "the ISA and battery data added, compared with the paper as they come out.  The calibration, its "
    "sensitivities and an energy audit of the candidate losses are in docs/MODEL.md of the source tree: "
    "on public data the transmission, driveline and tyres show no missing loss, which leaves "
    "the engine's light-load efficiency (an engine map of another engine of the class) and the "
    "unknown shift logic as the likely differences."
)

#: A short description of the model for the report.
MODEL_SUMMARY = (
    "Forward-facing, driver-in-the-loop simulation in one fixed-step compiled loop: schedule -> PI "
    "driver -> shift and lock-up controller -> fuel-injection controller -> engine torque table "
    "T(speed, fuel per cylinder per cycle) -> three-element torque converter with lock-up clutch -> "
    "4-speed automatic -> transfer case, axles and geared hubs -> wheels -> longitudinal and heave "
    "vehicle dynamics.  The hybrid adds a 10 kW crank-mounted ISA (first-order torque lag, efficiency "
    "map), a 25-module 12 Ah VRLA pack (two RC branches per module, coulomb-counted SOC, ADVISOR power "
    "limits) and the paper's rule-based power management (engine shut-off at rest, brake regeneration, "
    "shifting the engine load point out of the inefficient region); hybrid runs are compared at zero net "
    "battery energy (an initial-SOC search, else the truck's own SAE J1711 rate; Table 3 with one SOC "
    "and one rate for every case).  Every run closes an energy audit: fuel energy = component losses + road load + brakes "
    "+ accessories + change of stored energy."
)

_CSS = """
body { font-family: -apple-system, "Segoe UI", Roboto, Helvetica, Arial, sans-serif; margin: 2em auto;
       max-width: 1180px; padding: 0 1em; color: #222; line-height: 1.45; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; } h2 { border-bottom: 1px solid #ccc; margin-top: 2em; }
table { border-collapse: collapse; margin: 0.8em 0; font-size: 0.92em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; vertical-align: top; }
th { background: #f2f2f2; text-align: left; } td.num { text-align: right; font-variant-numeric: tabular-nums; }
.tables { display: flex; flex-wrap: wrap; gap: 2em; align-items: flex-start; }
figure { margin: 1.5em 0; } figure img { max-width: 100%; height: auto; border: 1px solid #ddd; }
figcaption { font-size: 0.92em; color: #444; margin-top: 0.3em; }
.small { font-size: 0.85em; color: #555; } code { background: #f4f4f4; padding: 0 0.2em; }
nav a { margin-right: 0.8em; }
"""


# --------------------------------------------------------------------- parameters
def toml_comments(path) -> tuple[dict, list[str]]:
    """``({(section, key): comment}, header comment lines)`` of a vehicle TOML file.

    The comment of a key is the text after ``#`` on its line (empty if none); the header
    is the block of comment lines before the first key or section.
    """
    comments, header, section, started = {}, [], "", False
    for line in Path(path).read_text(encoding="utf-8").splitlines():
        stripped = line.strip()
        if not started and stripped.startswith("#"):
            header.append(stripped.lstrip("#").strip())
            continue
        if not stripped or stripped.startswith("#"):
            continue
        started = True
        m = re.match(r"\[([^\]]+)\]", stripped)
        if m:
            section = m.group(1).strip()
            continue
        m = re.match(r"([A-Za-z0-9_\-]+)\s*=\s*(.*)$", stripped)
        if m:
            rest = m.group(2)
            comment = ""
            if "#" in rest and not re.search(r"\"[^\"]*#[^\"]*\"", rest):
                comment = rest.split("#", 1)[1].strip()
            comments[(section, m.group(1))] = comment
    return comments, header


def _fmt_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_fmt_value(v) for v in value) + "]"
    return str(value)


def parameter_rows(vehicle) -> tuple[list[tuple[str, str, str, str, str]], list[str]]:
    """Rows ``(section, key, meaning, value, source)`` of a vehicle's parameters, and the files' header notes.

    Values are the validated ``vehicle.values`` (a table is shown as the file it was
    read from); meanings from the schema; sources from the comment on the key's line
    in the vehicle's TOML file (or the file it extends).
    """
    comments, header = {}, []
    for path in source_files(vehicle):
        c, h = toml_comments(path)
        comments.update({k: v for k, v in c.items() if v or k not in comments})
        header += [f"{path.name}: {line}" for line in h if line]
    schema = {**SCHEMA, **HYBRID_SCHEMA}
    rows = []
    for section, values in vehicle.values.items():
        if section == "":
            continue
        for key, value in values.items():
            if isinstance(value, dict):          # a CSV table: show where it came from
                value = vehicle.doc.get(section, {}).get(key, "(table)")
            field = schema.get(section, {}).get(key)
            rows.append((section, key, field.doc if field is not None else "", _fmt_value(value),
                         comments.get((section, key), "")))
    return rows, header


# --------------------------------------------------------------------- HTML pieces
def _e(text) -> str:
    return html.escape(str(text), quote=True)


def _table(rows, numeric_from=1, cls="") -> str:
    head, *body = rows
    out = [f'<table class="{cls}"><thead><tr>' + "".join(f"<th>{_e(c)}</th>" for c in head) + "</tr></thead><tbody>"]
    for r in body:
        out.append("<tr>" + "".join(f'<td class="num">{_e(c)}</td>' if i >= numeric_from else f"<td>{_e(c)}</td>"
                                    for i, c in enumerate(r)) + "</tr>")
    out.append("</tbody></table>")
    return "".join(out)


def _img(path: Path) -> str:
    data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
    return f'<img src="data:image/png;base64,{data}" alt="{_e(Path(path).stem)}">'


def _num(value, fmt) -> str:
    return "n/a" if value is None else format(value, fmt)


def _runs_table(report, results) -> str:
    rows = [["run", "vehicle", "fuel [kg]", "MPG", "SOC initial -> final", "engine off [s]", "engine starts",
             "regen [kJ]", "trace rms [mph]", "audit error [-]"]]
    for key, summary in report.get("runs", {}).items():
        soc = ("" if summary.get("soc_initial") is None else
               f"{summary['soc_initial']:.3f} -> {summary['soc_final']:.3f}")
        rows.append([key, summary.get("vehicle", ""), _num(summary.get("fuel_kg"), ".4f"),
                     _num(summary.get("mpg"), ".2f"), soc, _num(summary.get("engine_off_time_s"), ".1f"),
                     _num(summary.get("engine_starts"), "d"), _num(summary.get("regen_energy_kJ"), ".0f"),
                     _num(summary.get("trace_rms_error_mph"), ".2f"),
                     _num(summary.get("energy_audit_rel_error"), ".1e")])
    return _table(rows, numeric_from=2)


def _metadata_table(report, results) -> str:
    rows = [["item", "value"],
            ["isasim version", __version__],
            ["date", _dt.datetime.now().astimezone().isoformat(timespec="seconds")],
            ["schedule", report.get("cycle", "")],
            ["python / platform", f"{platform.python_version()} / {platform.platform()}"],
            ["total wall time of the simulations", _num(report.get("wall_time_s"), ".1f") + " s"]]
    strategies = {}
    for key, _, _ in RUNS:
        r = results.get(key)
        summary = report.get("runs", {}).get(key, {})
        if r is None and not summary:
            continue
        meta = getattr(r, "meta", {}) or {}
        wall = meta.get("reproduce_wall_time_s", summary.get("wall_time_s"))
        sims = meta.get("charge_balance_runs")
        dt = meta.get("dt_s", summary.get("time_step_s"))
        rows.append([f"run {key}", f"time step {_num(dt, 'g')} s, wall time {_num(wall, '.2f')} s"
                     + (f" ({sims} simulations, charge balance)" if sims else "")])
        if meta.get("strategy"):
            strategies[key] = meta["strategy"]
        if summary.get("charge_balance"):
            rows.append([f"  charge balance ({key})", summary["charge_balance"]])
    for key, s in strategies.items():
        rows.append([f"  strategy ({key})", ", ".join(f"{k}={v}" for k, v in s.items())])
    return _table(rows, numeric_from=99)


def _parameters_html(results) -> str:
    """A parameter table per vehicle of the runs; a hybrid after its conventional truck shows only what differs."""
    out, seen, base, shown = [], set(), None, set()
    for key, _, _ in RUNS:
        veh = getattr(results.get(key), "vehicle", None)
        if veh is None or veh.name in seen:
            continue
        seen.add(veh.name)
        rows, header = parameter_rows(veh)
        header = [h for h in header if h not in shown]
        shown.update(header)
        if veh.is_hybrid and base is not None:
            base_name, base_rows = base
            rows = [r for r in rows if base_rows.get((r[0], r[1])) != (r[3], r[4])]
            title = f"{veh.name}: the keys that differ from {base_name} (ISA, battery, changed values)"
        else:
            title = f"{veh.name}: {veh.description}"
            if not veh.is_hybrid and base is None:
                base = (veh.name, {(s, k): (v, src) for s, k, _, v, src in rows})
        out.append(f"<h3>{_e(title)}</h3>")
        if header:
            out.append('<p class="small">' + "<br>".join(_e(h) for h in header) + "</p>")
        out.append(_table([["section", "key", "meaning", "value", "source (file comment)"]] + [list(r) for r in rows],
                          numeric_from=99))
    return "\n".join(out)


def _optimal_html(opt: dict, figures: dict) -> list[str]:
    """The section "How far from the optimum" (``isasim reproduce --optimal``, docs/OPTIMAL.md)."""
    from .optimal.compare import captured_notes, grid_text
    grid = opt["dp"]["grid"]
    rows = [["run", "fuel [kg]", "saving [%]", "DP saving captured [%]", "initial SOC", "final SOC"]]
    rows.append(["conventional (forward)", f"{opt['conventional']['fuel_kg']:.4f}", "-", "-", "-", "-"])
    rows.append(["conventional (quasi-static, forward trace)", f"{opt['conventional']['fuel_kg_quasi_static']:.4f}",
                 "-", "-", "-", "-"])
    for key, label in (("dp", "dynamic programming (quasi-static)"), ("replay", "DP replayed (forward)"),
                       ("paper", "paper's strategy (forward, Table 2)")):
        e = opt[key]
        share = e.get("captured_pct")
        rows.append([label, f"{e['fuel_kg']:.4f}", f"{e['saving_pct']:+.2f}", "n/a" if share is None else f"{share:.0f}",
                     f"{e['soc_initial']:.3f}", f"{e['soc_final']:.3f}"])
    parts = ['<h2 id="optimal">How far from the optimum</h2>', _table(rows),
             '<p class="small">Dynamic programming on the quasi-static model along the speed the hybrid drove '
             f"(its gears and lock-up replayed), {grid_text(grid)} x engine on/off, {grid['dt_s']:g} s steps, "
             f"final SOC at least the initial (solved in {opt['dp']['wall_time_s']:.2f} s); the DP's and the hybrid's fuel corrected to zero battery "
             "energy change at the Table 3 rate; its saving against the quasi-static conventional truck on that "
             "truck's own trace, the forward runs' against the forward conventional run. "
             "<code>isasim optimal</code> adds ECMS, A-ECMS and the rule baseline (docs/OPTIMAL.md).</p>"]
    parts += [f'<p class="small">Note: {_e(note)}.</p>' for note in captured_notes(opt)]
    for stem, caption in OPTIMAL_CAPTIONS.items():
        png = next((Path(p) for p in figures.get(stem, []) if str(p).endswith(".png")), None)
        if png is not None:
            parts.append(f'<figure id="{_e(stem)}">{_img(png)}<figcaption>{_e(caption)}</figcaption></figure>')
    return parts


def render_html(report: dict, results: dict, figures: dict) -> str:
    """The report as one HTML string (see :func:`write_report`)."""
    conv = results.get("conventional")
    cal_values = {"test_mass_kg": float("nan"), "drag_area_m2": float("nan"), "rolling_resistance": float("nan"),
                  "pump_torque_Nm": float("nan"), "fan_power_kW": float("nan"), "fan_speed_rpm": float("nan"),
                  "electrical_kW": float("nan")}
    if conv is not None and getattr(conv, "vehicle", None) is not None:
        v = conv.vehicle.values
        cal_values = {**v["body"], **v["accessories"]}
    calibration = CALIBRATION_STATEMENT.format(**cal_values)
    parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
             '<meta name="viewport" content="width=device-width, initial-scale=1">',
             f"<title>isasim {__version__}: reproduction of the ISA HMMWV paper</title>",
             f"<style>{_CSS}</style></head><body>",
             "<h1>isasim: the HMMWV and its ISA mild hybrid, reproduced</h1>",
             f'<p class="small">isasim {_e(__version__)}, schedule <code>{_e(report.get("cycle", ""))}</code>. '
             "All numbers and figures below come from this run.</p>",
             '<nav><a href="#tables">Tables</a><a href="#figures">Figures</a><a href="#runs">Runs</a>'
             '<a href="#model">Model and parameters</a><a href="#calibration">Calibration</a>'
             + ('<a href="#optimal">Optimum</a>' if report.get("optimal") else "")
             + '<a href="#metadata">Run metadata</a></nav>',
             '<h2 id="tables">Tables 2 and 3: isasim beside the paper</h2><div class="tables">',
             "<div>" + _table(table2_rows(report)) + '<p class="small">Table 2: fuel over the schedule. '
             "The paper's hybrid starts and ends at 50 % SOC; ours is charge-balanced: "
             f"{_e(report.get('runs', {}).get('isa', {}).get('charge_balance') or 'n/a')}.</p></div>",
             "<div>" + _table(table3_rows(report)) + '<p class="small">Table 3: contribution c_k = F(without '
             "function k) - F(ISA); shares = 100 c_k / sum(c); interaction = 100 (S_f - sum(c)) / S_f with S_f "
             "the functions' saving (base hybrid, the ISA a plain alternator, minus the ISA hybrid); the electrical "
             "path (belt alternator replaced by the ISA) and the added hardware are rows of their own, in no share. "
             f"Protocol: {_e(report.get('table3', {}).get('protocol') or 'n/a')}.</p></div></div>",
             '<h2 id="figures">Figures</h2>']
    captions = captions_for(results)
    for stem in list(CAPTIONS) + [s for s in figures if s not in CAPTIONS and s not in OPTIMAL_CAPTIONS]:
        if stem not in figures:
            continue
        png = next((Path(p) for p in figures[stem] if str(p).endswith(".png")), None)
        if png is None:
            continue
        parts.append(f'<figure id="{_e(stem)}">{_img(png)}<figcaption>{_e(captions.get(stem, stem))}'
                     "</figcaption></figure>")
    if report.get("optimal"):
        parts += _optimal_html(report["optimal"], figures)
    parts += ['<h2 id="runs">Runs</h2>', _runs_table(report, results),
              '<h2 id="model">Model and parameters</h2>', f"<p>{_e(MODEL_SUMMARY)}</p>",
              '<p class="small">Parameters below: every key of the vehicle files with its validated value and '
              "the source cited by the file's comment ([paper] Malikopoulos, Filipi and Assanis, SAE "
              "Technical Paper 2006-01-0442, [ADV] ADVISOR 2003, [CH] Project Chrono, [PARAMS n] and [SPEC] "
              "the project's parameter sheet and specification, [cal] calibrated, see below; every tag is "
              "resolved in docs/SOURCES.md of the source tree).</p>",
              _parameters_html(results),
              '<h2 id="calibration">Calibration</h2>', f"<p>{_e(calibration)}</p>",
              '<h2 id="metadata">Run metadata</h2>', _metadata_table(report, results),
              "</body></html>"]
    return "\n".join(parts)


def write_report(out_dir, report: dict, results: dict, figures: dict) -> Path:
    """Write ``out_dir/report.html`` (self-contained) and return its path.

    ``report``: the reproduce report (summary.json content); ``results``: run key ->
    :class:`~isasim.Result`; ``figures``: figure stem -> [png path, svg path].
    Overwrites an existing file (the caller checks ``--force``).
    """
    [path] = write_files(out_dir, {"report.html": render_html(report, results, figures)}, force=True)
    return path


__all__ = ["write_report", "render_html", "parameter_rows", "toml_comments", "CALIBRATION_STATEMENT",
           "MODEL_SUMMARY"]
