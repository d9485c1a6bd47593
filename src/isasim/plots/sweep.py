"""Trade-off figures of a design sweep (``isasim plot DIR`` on a sweep directory, ``isasim sweep --plot``).

The metric is the fuel saving against the spec's baseline vehicle [%] (``fuel_saving_pct``,
positive: less fuel), or the fuel [kg] when the spec has no baseline.  Only design rows that
ran (``status == "ok"``) are drawn.

* :func:`heat_map`: the metric over two parameters (a 2-D grid), one panel per schedule, the
  mean over any other parameter at each cell (named on each panel and in the caption: such a
  cell is no single design), with contour lines (none through a crossed cell, whose runs are
  not all ranked, or a cell with no run: masked).
* :func:`tornado`: the sensitivity of the metric to each parameter: the coefficients of a
  least-squares plane ``z = c0 + sum_i c_i u_i`` through every design (``u_i`` the parameter
  scaled to 0 .. 1 over its swept range; a switch is a two-level parameter, ``u = 0`` for
  false and 1 for true), so a bar is the change of the metric from the low to the high end of
  that parameter (a switch: from false to true) with the others held (linear main effects; an
  R^2 in the title says how much of the spread the plane explains).  A parameter the plane
  cannot take (neither a number nor a switch) is named under the figure, with why.
* :func:`pareto`: the metric against a cost (added mass [kg] or usable pack energy [kWh]),
  each design a dot and the non-dominated designs (no other design has a higher metric for
  no more cost) joined as the Pareto front.

Tornado and Pareto use each variant's mean over the schedules.

With a charge balance whose runs were corrected in more than one way (the two-run J1711
line, ``j1711-line``, and its fallback, the efficiency conversion, ``j1711-efficiency``:
docs/SWEEPS.md section 3), the two ways differ by more than neighbouring designs do, so the
best designs and the heat map's star come from the runs of one method only, :func:`ranked`.
"""
from __future__ import annotations

import textwrap

import numpy as np
import pandas as pd

from ._common import keep, new_figure

COSTS = {"added_mass_kg": "added mass [kg]", "pack_usable_energy_kWh": "usable pack energy [kWh]"}


def metric(df) -> tuple[str, str, bool]:
    """``(column, label, higher_is_better)`` of the figures' metric."""
    if "fuel_saving_pct" in df.columns and np.isfinite(df["fuel_saving_pct"].astype(float)).any():
        return "fuel_saving_pct", "fuel saving vs baseline [%]", True
    return "fuel_kg", "fuel [kg]", False


def designs(df):
    """The design rows that ran."""
    return df[(df["role"] == "design") & (df["status"] == "ok")]


#: ``charge_balance_method`` of a run that was not corrected (no balance asked, or a conventional design:
#: nothing to correct); such runs are ranked with those of any method.
NOT_CORRECTED = "none"
#: The method ranked on a tie in number of runs: the two-run line, each design's own secant.
PREFERRED_METHOD = "j1711-line"


def ranked_method(rows) -> str | None:
    """The ``charge_balance_method`` whose runs are ranked among ``rows`` (design rows): the method of
    most corrected runs (on a tie :data:`PREFERRED_METHOD`, else the first by name); None when the
    corrected runs used one method or none."""
    counts = method_counts(rows)
    if len(counts) < 2:
        return None
    return max(sorted(counts.index), key=lambda m: (counts[m], m == PREFERRED_METHOD))


def method_counts(rows):
    """Series: the number of corrected runs among ``rows`` by ``charge_balance_method``."""
    if "charge_balance_method" not in rows.columns:
        return pd.Series(dtype=int)
    methods = rows["charge_balance_method"].dropna()
    return methods[methods != NOT_CORRECTED].value_counts()


def is_ranked(rows, method):
    """Boolean Series: whether each row is ranked when ``method`` (:func:`ranked_method`) is (all with None)."""
    if method is None:
        return pd.Series(True, index=rows.index)
    col = rows["charge_balance_method"]
    return (col == method) | (col == NOT_CORRECTED)


def ranked(df):
    """``(rows, method, left_out)``: the design rows that ran and are ranked, the method ranked (None:
    every row is), and the design rows left out (corrected by another method)."""
    rows = designs(df)
    method = ranked_method(rows)
    keep = is_ranked(rows, method)
    return rows[keep], method, rows[~keep]


def varying(df, parameters) -> list[str]:
    """The numeric parameters that take more than one value among the designs."""
    out = []
    for p in parameters:
        if p in df.columns:
            col = df[p]
            if col.dtype.kind in "fiu" and col.nunique(dropna=True) > 1:
                out.append(p)
    return out


def is_switch(col) -> bool:
    """Whether a parameter column holds a switch: its values ``true`` / ``false`` only (a bool column,
    or an object column of bools and None when a baseline row has no such parameter)."""
    if col.dtype.kind == "b":
        return True
    values = col.dropna()
    return col.dtype == object and len(values) > 0 and all(isinstance(v, (bool, np.bool_)) for v in values)


def switch_label(parameter) -> str:
    """A switch's name on a figure, its bar's direction (:func:`tornado`)."""
    return f"{parameter} (false -> true)"


def plane_parameters(rows, parameters, among=None) -> tuple[list[str], list[str], dict[str, str]]:
    """``(numeric, switches, left_out)`` of ``parameters`` among the design rows ``rows``: the numeric
    parameters and the switches (:func:`is_switch`) that take more than one value there, and
    ``{parameter: why}`` of those the least-squares plane leaves out: neither a number nor a switch,
    or (``among``: all the design rows, of which ``rows`` are the ranked) one value among ``rows``
    although the designs vary it.  A parameter with one value in every design is none of these."""
    numeric, switches, left_out = varying(rows, parameters), [], {}
    for p in parameters:
        if p not in rows.columns or p in numeric:
            continue
        col = rows[p]
        if col.nunique(dropna=True) < 2:
            if among is not None and among[p].nunique(dropna=True) > 1:
                left_out[p] = "one value among the ranked designs"
        elif is_switch(col):
            switches.append(p)
        else:
            left_out[p] = "neither a number nor a switch: no axis of the plane"
    return numeric, switches, left_out


def per_variant(df, columns):
    """Each variant's mean over the schedules of ``columns``."""
    return df.groupby("variant", sort=True)[columns].mean()


def averaged_over(rows, x: str, y: str, parameters) -> list[tuple[str, int]]:
    """``[(name, values)]``: what a heat-map cell of ``x`` and ``y`` (per schedule) averages over among
    the design rows ``rows``: each other parameter, and the vehicles, that take more than one value in
    some cell, with the most values a cell holds."""
    out = []
    for col, name in [(p, p) for p in parameters if p not in (x, y)] + [("sweep_vehicle", "vehicle")]:
        if col in rows.columns and len(rows):
            n = int(rows.groupby(["sweep_cycle", y, x], sort=False)[col].nunique().max())
            if n > 1:
                out.append((name, n))
    return out


def mean_note(over) -> str:
    """``"mean over strategy.shutoff (2 values)"`` of :func:`averaged_over`'s list ("" for none)."""
    if not over:
        return ""
    return "mean over " + ", ".join(f"{name} ({n} values)" for name, n in over)


def heat_map(df, x: str, y: str, parameters=None):
    """The metric over parameters ``x`` and ``y``: one panel per schedule, the mean over the other
    ``parameters`` (default: the sweep's) and vehicles in each cell, named on each panel."""
    z, label, higher = metric(df)
    rows = designs(df)
    parameters = df.attrs.get("sweep", {}).get("parameters", []) if parameters is None else parameters
    method = ranked_method(rows)
    cycles = list(dict.fromkeys(rows["sweep_cycle"]))
    if not cycles:
        raise ValueError("no design ran")
    fig = new_figure(5.2 * len(cycles) + 0.8, 4.4)
    axes = fig.subplots(1, len(cycles), squeeze=False)[0]
    for ax, cyc in zip(axes, cycles):
        panel = rows[rows["sweep_cycle"] == cyc].assign(_ranked=lambda r: is_ranked(r, method).astype(float))
        note = mean_note(averaged_over(panel, x, y, parameters))
        table = panel.pivot_table(index=y, columns=x, values=z, aggfunc="mean")
        # a cell is ranked when all its runs are (the mean over any other parameter)
        ok = panel.pivot_table(index=y, columns=x, values="_ranked", aggfunc="min").reindex_like(table)
        xs, ys, zz = table.columns.to_numpy(float), table.index.to_numpy(float), table.to_numpy(float)
        mesh = ax.pcolormesh(_edges(xs), _edges(ys), zz, shading="flat", cmap="viridis")
        # no contour through a crossed cell (a run not ranked) or one with no run: its value is the method's
        contoured = np.where(ok.to_numpy(float) == 1.0, zz, np.nan)
        if _contourable(contoured):
            cs = ax.contour(xs, ys, np.ma.masked_invalid(contoured), colors="white", linewidths=0.8, levels=6)
            ax.clabel(cs, fontsize=7, fmt="%.2f")
        _mark_other_fit(ax, panel[panel["_ranked"] == 0.0], x, y, method)
        score = contoured if higher else -contoured
        best = None
        if np.isfinite(score).any():
            best = np.unravel_index(np.nanargmax(score), zz.shape)
            ax.plot(xs[best[1]], ys[best[0]], marker="*", color="tab:red", markersize=12, linestyle="none",
                    label=f"best {'mean ' if note else ''}{zz[best]:.2f}" + (f" ({method})" if method else ""))
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper right", fontsize=8)
        ax.set_xlabel(x)
        ax.set_ylabel(y)
        if note:                      # a cell, and the star, are means, not single designs
            ax.text(0.5, 1.01, note, transform=ax.transAxes, ha="center", va="bottom", fontsize=8, color="0.25")
        ax.set_title(cyc, pad=14 if note else 6)
        fig.colorbar(mesh, ax=ax, label=label)
        keep(fig, f"{cyc}:x", xs)
        keep(fig, f"{cyc}:y", ys)
        keep(fig, f"{cyc}:z", zz)
        keep(fig, f"{cyc}:runs", panel.pivot_table(index=y, columns=x, values=z, aggfunc="count")
             .reindex_like(table).fillna(0.0))
        keep(fig, f"{cyc}:contoured", contoured)
        keep(fig, f"{cyc}:best", [] if best is None else [xs[best[1]], ys[best[0]]])
    return fig


def _mark_other_fit(ax, other, x, y, method):
    """Cross the cells of the runs ``other`` whose charge balance used another way than ``method``, the
    one ranked (:func:`ranked_method`; the J1711 correction's fallback from the two-run line to the
    efficiency conversion, docs/SWEEPS.md section 3): a step between such cells is partly the
    method's, and they are not ranked."""
    if len(other):
        ax.plot(other[x].astype(float), other[y].astype(float), "x", color="white", markersize=7,
                linestyle="none", label=f"charge balance not {method}: not ranked")


def _contourable(z) -> bool:
    """Whether contour lines can be drawn on ``z`` (NaN: a cell left out): some 2 x 2 block of cells
    all given, and the values not all equal."""
    given = np.isfinite(z)
    blocks = given[1:, 1:] & given[:-1, 1:] & given[1:, :-1] & given[:-1, :-1]
    return bool(blocks.any()) and np.nanmax(z) > np.nanmin(z)


def _edges(centres):
    """Cell edges around sorted cell centres (midpoints; the end cells as wide as their neighbour)."""
    c = np.asarray(centres, dtype=float)
    if c.size == 1:
        return np.array([c[0] - 0.5, c[0] + 0.5])
    mid = 0.5 * (c[1:] + c[:-1])
    return np.concatenate(([c[0] - (mid[0] - c[0])], mid, [c[-1] + (c[-1] - mid[-1])]))


def sensitivities(df, parameters) -> tuple[dict, float]:
    """``({parameter: low-to-high effect on the metric}, R^2)`` of the least-squares plane (module doc);
    a switch's effect is the change from false to true."""
    effects, r2, _, _ = _plane(df, parameters)
    return effects, r2


def _plane(df, parameters):
    """``(effects, r2, switches, left_out)``: :func:`sensitivities`, the switches among its parameters
    and the parameters left out with why (:func:`plane_parameters`)."""
    z, _, _ = metric(df)
    rows = ranked(df)[0]              # (the runs of one charge-balance method, as the best designs)
    numeric, switches, left_out = plane_parameters(rows, parameters, among=designs(df))
    params = numeric + switches
    if not params:
        raise ValueError("no parameter varies among the designs that ran"
                         + "".join(f"; {p} left out: {why}" for p, why in left_out.items()))
    # a switch is a two-level parameter: u = 0 for false, 1 for true (its range scaled as a number's)
    rows = rows.assign(**{p: rows[p].astype(float) for p in switches})
    data = per_variant(rows, params + [z]).dropna()
    if len(data) < len(params) + 2:
        raise ValueError(f"{len(data)} designs are too few for {len(params)} sensitivities")
    x = data[params].to_numpy(float)
    lo, hi = x.min(axis=0), x.max(axis=0)
    u = (x - lo) / (hi - lo)
    a = np.column_stack([np.ones(len(u)), u])
    y = data[z].to_numpy(float)
    coef, *_ = np.linalg.lstsq(a, y, rcond=None)
    resid = y - a @ coef
    ss = float(np.sum((y - y.mean()) ** 2))
    r2 = 1.0 - float(np.sum(resid ** 2)) / ss if ss > 0 else 1.0
    return dict(zip(params, coef[1:].tolist())), r2, switches, left_out


def tornado(df, parameters):
    """Bars of each parameter's low-to-high effect on the metric (a switch's from false to true),
    largest first, and a note naming any parameter left out (module doc)."""
    _, label, _ = metric(df)
    effects, r2, switches, left_out = _plane(df, parameters)
    order = sorted(effects, key=lambda p: abs(effects[p]))
    fig = new_figure(7.5, 1.2 + 0.55 * len(order) + 0.3 * bool(left_out))
    ax = fig.subplots()
    vals = np.array([effects[p] for p in order])
    ax.barh(range(len(order)), vals, color=["tab:green" if v >= 0 else "tab:red" for v in vals])
    ax.set_yticks(range(len(order)), [switch_label(p) if p in switches else p for p in order])
    ax.axvline(0.0, color="0.3", linewidth=0.8)
    ax.set_xlabel(f"change of {label}" + ("\n" if switches else ", ") + "parameter from low to high end of its range"
                  + (" (a switch: from false to true)" if switches else ""))
    ax.set_title(f"sensitivities (least-squares plane through the designs, R² = {r2:.2f})", fontsize=10)
    if left_out:
        fig.supxlabel(textwrap.fill("left out of the plane: " + "; ".join(f"{p} ({why})" for p, why in
                                                                          left_out.items()), 110),
                      fontsize=8, color="tab:red")
    keep(fig, "effects", vals)
    keep(fig, "switch", [p in switches for p in order])
    keep(fig, "r2", [r2])
    return fig


def pareto_front(cost, value) -> np.ndarray:
    """Indices of the non-dominated points (lowest cost for the highest value), by increasing cost."""
    order = np.lexsort((-np.asarray(value), np.asarray(cost)))
    front, best = [], -np.inf
    for i in order:
        if value[i] > best:
            front.append(i)
            best = value[i]
    return np.array(front, dtype=int)


def pareto(df, cost: str):
    """The metric against ``cost`` (a column of :data:`COSTS`), the Pareto front joined."""
    z, label, higher = metric(df)
    rows, method, left_out = ranked(df)
    data = per_variant(rows, [cost, z]).dropna()
    if data.empty or data[cost].nunique() < 2:
        raise ValueError(f"{cost} does not vary among the designs")
    c, v = data[cost].to_numpy(float), data[z].to_numpy(float)
    front = pareto_front(c, v if higher else -v)
    fig = new_figure(7.0, 4.6)
    ax = fig.subplots()
    if not left_out.empty:            # drawn, not on the front: their correction took the other way
        other = per_variant(left_out, [cost, z]).dropna()
        ax.scatter(other[cost], other[z], s=22, marker="x", color="0.35",
                   label=f"charge balance not {method}: not on the front")
        keep(fig, "left_out_cost", other[cost].to_numpy(float))
    ax.scatter(c, v, s=18, color="0.6", label="designs")
    ax.plot(c[front], v[front], "-o", color="tab:red", markersize=5, label="Pareto front")
    ax.set_xlabel(COSTS[cost])
    ax.set_ylabel(label)
    ax.legend()
    keep(fig, "cost", c)
    keep(fig, "value", v)
    keep(fig, "front", front)
    return fig


#: How the ranked charge-balance method is chosen (:func:`ranked_method`).
RANKED_WAY = "the way of most corrected runs, on a tie the two-run J1711 line"
#: What follows a cross in the heat map's caption.
_CROSSED = (": a step next to it is partly the method's, not the design's, and the star, the contour lines and "
            "the best designs leave such cells out.")

#: Figure stem -> caption (the sweep section of the report); :func:`captions` says what a sweep's own figures show.
CAPTIONS = {
    "sweep_heat_map": "The metric over the first two grid parameters, one panel per schedule; where the sweep varies "
                      "other parameters, a cell is the mean over them (named on each panel), not a single design as "
                      "in the best designs; the star marks the best cell; a cross marks a cell with a run whose "
                      f"charge balance took another way than the one ranked ({RANKED_WAY}): the two-run line's "
                      "fallback, the efficiency conversion, or the line itself where most runs fell back" + _CROSSED,
    "sweep_tornado": "Sensitivities: the change of the metric from the low to the high end of each parameter's "
                     "range (a switch: from false to true), the others held, read from a least-squares plane "
                     "through every design (each variant's mean over the schedules) whose charge balance took the "
                     f"way ranked ({RANKED_WAY}), as the best designs; R² says how much of the spread the plane "
                     "explains; a parameter left out of the plane is named under the figure, with why.",
    "sweep_pareto_energy": "The metric against the usable pack energy (between the battery's SOC limits); red: "
                           "the Pareto front, the designs no other design beats for less energy (among those "
                           f"whose charge balance took the way ranked, {RANKED_WAY}; crosses: the others).",
    "sweep_pareto_mass": "The metric against the added mass; red: the Pareto front.",
}


def captions(df, parameters) -> dict:
    """:data:`CAPTIONS` with the heat map's told by this sweep's own table: what each cell averages
    over (:func:`averaged_over`) and which charge-balance method its crosses mark (:func:`ranked_method`)."""
    rows = designs(df)
    grid = varying(rows, parameters)
    if len(grid) < 2:
        return dict(CAPTIONS)
    over = mean_note(averaged_over(rows, grid[0], grid[1], parameters))
    text = (f"The metric over {grid[0]} and {grid[1]}, one panel per schedule; "
            + (f"each cell is the {over}, named on each panel: not a single design as in the best designs; "
               "the star marks the best such mean" if over else "each cell is one design run, the star the best"))
    method = ranked_method(rows)
    if method is None:
        return {**CAPTIONS, "sweep_heat_map": text + "."}
    counts = method_counts(rows)
    others = ", ".join(sorted(m for m in counts.index if m != method))
    tie = list(counts).count(counts[method]) > 1
    why = "on a tie, the two-run J1711 line" if tie else "that of most corrected runs"
    way = {PREFERRED_METHOD: " (the two-run J1711 line falls back to the efficiency conversion in those cells)",
           "j1711-efficiency": " (the two-run J1711 line fell back to the efficiency conversion in most runs; "
                               "the crossed cells' runs are on the line)"}.get(method, "")
    return {**CAPTIONS, "sweep_heat_map": text + f" among the cells whose runs are all ranked; a cross marks a cell "
            f"with a run charge-balanced by {others}, not by {method}, the method ranked, {why}{way}" + _CROSSED}


def sweep_builders(df, parameters):
    """``[(stem, builder)]`` of the figures the table allows."""
    rows = designs(df)
    grid = varying(rows, parameters)
    out = []
    if len(grid) >= 2:
        out.append(("sweep_heat_map", lambda: heat_map(df, grid[0], grid[1], parameters)))
    if grid or plane_parameters(rows, parameters)[1]:          # (a switch is a two-level parameter)
        out.append(("sweep_tornado", lambda: tornado(df, parameters)))
    for stem, cost in (("sweep_pareto_energy", "pack_usable_energy_kWh"), ("sweep_pareto_mass", "added_mass_kg")):
        if cost in rows.columns and rows[cost].nunique(dropna=True) > 1:
            out.append((stem, lambda cost=cost: pareto(df, cost)))
    return out


__all__ = ["heat_map", "tornado", "pareto", "pareto_front", "sensitivities", "sweep_builders", "CAPTIONS", "captions",
           "metric", "ranked", "ranked_method", "is_switch", "plane_parameters", "averaged_over"]
