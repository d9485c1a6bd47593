"""The sweep's figures (``DIR/figures``) and its section of a self-contained HTML report (``DIR/report.html``).

The report holds the spec, the counts (runs, failures, batches), the best designs, every
trade-off figure (PNG embedded as a ``data:`` URI, :mod:`isasim.report`'s helpers and
style) and the failed runs with their errors.  No network, no scripts.
"""
from __future__ import annotations

import datetime as _dt
import json
from pathlib import Path

import numpy as np

from .. import __version__
from ..io import check_outputs, staged_directory, write_files
from ..plots.sets import figure_files, write_figures
from ..plots.sweep import captions, designs, metric, ranked, sweep_builders
from ..report import _CSS, _e, _img, _table
from ..schema import _show
from .store import load_sweep

FIGURES_DIR = "figures"
REPORT_NAME = "report.html"


def best_rows(df, n=5) -> list[list[str]]:
    """Header + the ``n`` best design runs by the metric (saving, else fuel): the vehicle (when the
    spec has several), the parameters, the fuel and the metric (once, when it is the fuel).  A fuel
    in kg compares runs of one schedule only (a longer schedule burns more): without a baseline's
    saving, the ``n`` best of each schedule, schedule by schedule (:func:`ranked_per_schedule`).  Only
    the runs of one charge-balance method are ranked (:func:`~isasim.plots.sweep.ranked`,
    :func:`unranked_note`)."""
    rows = ranked(df)[0]
    if rows.empty:
        return []
    z, label, higher = metric(df)
    params = [p for p in df.attrs.get("sweep", {}).get("parameters", []) if p in rows.columns]
    several = rows["sweep_vehicle"].nunique() > 1
    top = rows.sort_values(z, ascending=not higher, kind="stable")
    top = top.groupby("sweep_cycle", sort=False).head(n) if ranked_per_schedule(df) else top.head(n)
    out = [["schedule", *(["vehicle"] if several else []), *params, "fuel [kg]",
            *([label] if z != "fuel_kg" else [])]]
    for _, r in top.iterrows():
        out.append([str(r["sweep_cycle"]), *([str(r["sweep_vehicle"])] if several else []),
                    *(_value(r[p]) for p in params),
                    f"{r['fuel_kg']:.4f}", *([f"{r[z]:.3f}"] if z != "fuel_kg" else [])])
    return out


def _value(v) -> str:
    """A parameter's value as the spec writes it: ``true``/``false`` for a switch (a Python bool is an
    int, and was printed 1/0), a number by ``:g``."""
    if isinstance(v, (bool, np.bool_)):
        return _show(bool(v))
    return f"{v:g}" if isinstance(v, (int, float, np.integer, np.floating)) else str(v)


def unranked_note(df) -> str | None:
    """Why some design runs are not among the best designs (corrected by another charge-balance method
    than the one ranked, :func:`~isasim.plots.sweep.ranked`), or None when every run is ranked."""
    _, method, out = ranked(df)
    if out.empty:
        return None
    others = ", ".join(sorted(out["charge_balance_method"].unique()))
    return (f"{len(out)} of {len(designs(df))} design runs were charge-balanced by {others}, not {method}: they are "
            "not ranked among the best designs (the two ways of correcting differ by more than neighbouring designs "
            "do; docs/SWEEPS.md section 3); their rows are in the table, and a heat map crosses their cells")


def ranked_per_schedule(df) -> bool:
    """Whether :func:`best_rows` ranks each schedule's runs apart: by fuel [kg] (no baseline's saving),
    with design runs on more than one schedule."""
    return metric(df)[0] == "fuel_kg" and designs(df)["sweep_cycle"].nunique() > 1


def sweep_section(df, figures: dict) -> str:
    """The HTML of the sweep section: counts, spec, best designs, figures, failures."""
    info = df.attrs.get("sweep", {})
    failed = df[df["status"] != "ok"]
    parts = ["<section id=\"sweep\"><h2>Design sweep</h2>",
             f"<p>{len(df)} runs ({len(designs(df))} design runs that finished, {len(failed)} failed) in "
             f"{info.get('batches_done', '?')} of {info.get('batches_total', '?')} batches; spec "
             f"<code>{_e(info.get('source', ''))}</code>, isasim {_e(info.get('isasim_version', __version__))}.</p>"]
    best = best_rows(df, 10)
    if best:
        note = unranked_note(df)
        parts += ["<h3>Best designs</h3>", *([f"<p>{_e(note)}.</p>"] if note else []),
                  _table(best, numeric_from=1)]
    told = captions(df, info.get("parameters", []))
    for stem, paths in figures.items():
        png = next(p for p in paths if str(p).endswith(".png"))
        parts.append(f'<figure id="{_e(stem)}">{_img(png)}<figcaption>{_e(told.get(stem, stem))}'
                     f"</figcaption></figure>")
    if len(failed):
        rows = [["variant", "schedule", "error"]] + [[str(r["variant"]), str(r["sweep_cycle"]), str(r["error"])]
                                                     for _, r in failed.head(50).iterrows()]
        parts += ["<h3>Failed runs</h3>", _table(rows, numeric_from=99)]
    parts.append("<h3>Spec</h3><pre>" + _e(json.dumps(info.get("spec", {}), indent=2)) + "</pre></section>")
    return "\n".join(parts)


def render_html(df, figures: dict) -> str:
    """A self-contained HTML page with the sweep section."""
    date = _dt.datetime.now().astimezone().isoformat(timespec="seconds")
    return "\n".join(["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
                      "<title>isasim sweep</title>", f"<style>{_CSS}</style></head><body>",
                      f"<h1>isasim design sweep</h1><p class=\"small\">isasim {__version__}, {date}</p>",
                      sweep_section(df, figures), "</body></html>"])


def write_sweep_figures(directory, force=False, log=None) -> dict:
    """Draw the figures of the sweep in ``directory`` into ``figures/`` and write ``report.html``."""
    d = Path(directory)
    df = load_sweep(d)
    builders = sweep_builders(df, df.attrs["sweep"].get("parameters", []))
    names = figure_files([stem for stem, _ in builders])
    check_outputs(d, [REPORT_NAME], force)
    with staged_directory(d / FIGURES_DIR, force, names, holds="figures", lift=(REPORT_NAME,)) as tmp:
        figures = write_figures(builders, tmp, log=log)
        final = {stem: [d / FIGURES_DIR / Path(p).name for p in paths] for stem, paths in figures.items()}
        write_files(tmp, {REPORT_NAME: render_html(df, figures)})
    return final


__all__ = ["best_rows", "unranked_note", "sweep_section", "render_html", "write_sweep_figures"]
