"""Engine operating points on the BSFC map (paper Figs. 13 and 14).

A 2-D histogram of the time the engine spends in each speed x torque cell (colour =
seconds; every sample counts its interval, ``interval_s`` (the final-state row none), so the cells add up to the run's
duration, engine-off time included at 0 rpm) over the BSFC contour lines of the map.
"""
from __future__ import annotations

import numpy as np
from matplotlib.colors import LogNorm

from ..components.engine import FOUR_PI
from ._common import LABELS, RPM, is_hybrid, keep, new_figure, run_label, sample_dt, series
from .maps import INEFFICIENT_FACTOR, draw_bsfc_contours

SPEED_BIN_RPM = 50.0
TORQUE_BIN_NM = 20.0


def _edges(lo, hi, width):
    """Bin edges of ``width`` covering [lo, hi] (inclusive of hi)."""
    a = width * np.floor(lo / width)
    b = width * (np.floor(hi / width) + 1.0)
    return np.arange(a, b + 0.5 * width, width)


def inefficient_time_s(result, engine, threshold_g_kWh) -> float:
    """Time [s] the engine spends delivering positive torque at a map BSFC above ``threshold_g_kWh``
    (the inefficient region of Fig. 1), from the samples' fuel per cycle ``m_f`` and torque ``T``.

    A four-stroke engine's BSFC is its fuel per cycle over its brake work per cycle,
    ``n_cyl m_f / (4 pi T)`` (speed cancels); a sample's torque is the map's at its speed and
    ``m_f``, so this is the map's BSFC at the sample's point, without inverting the map per sample
    (0.5 s a figure as Python)."""
    w = series(result, "engine_speed_rad_s")
    tq = series(result, "engine_torque_Nm")
    on = (w > 1.0) & (tq > 0.0)
    m_f = series(result, "fuel_per_cycle_mg")[on] * 1e-6                     # [kg per cylinder per cycle]
    bsfc = engine.n_cyl * m_f / (FOUR_PI * tq[on]) * 3.6e9                   # [kg/J] -> [g/kWh]
    return float(np.sum(bsfc > threshold_g_kWh)) * sample_dt(result)


def fig13_14_operating_points(result, vehicle=None):
    """Paper Fig. 13 (conventional) or Fig. 14 (ISA hybrid): time per engine speed x torque cell [s]."""
    vehicle = vehicle if vehicle is not None else result.vehicle
    engine = vehicle.engine
    key = "isa" if is_hybrid(result) else "conventional"
    fig_no = 14 if key == "isa" else 13
    w = series(result, "engine_speed_rad_s") * RPM
    tq = series(result, "engine_torque_Nm")
    dt = sample_dt(result)
    fig = new_figure(9.5, 6.5)
    ax = fig.add_subplot()
    grid, b_min = draw_bsfc_contours(ax, engine, filled=False)
    rpm_map, tq_map = grid[0], grid[1]
    x_edges = _edges(min(0.0, w.min()), max(w.max(), rpm_map[-1]), SPEED_BIN_RPM)
    y_edges = _edges(min(0.0, tq.min()), max(tq.max(), tq_map[-1]), TORQUE_BIN_NM)
    hist, _, _ = np.histogram2d(w, tq, bins=[x_edges, y_edges], weights=result.interval_s)
    shown = np.ma.masked_less_equal(hist.T, 0.0)
    mesh = ax.pcolormesh(x_edges, y_edges, shown, cmap="inferno_r", zorder=1,
                         norm=LogNorm(vmin=max(dt, float(shown.min())), vmax=float(shown.max())))
    fig.colorbar(mesh, ax=ax, label="time in cell (s)")
    ax.axhline(0.0, color="0.5", linewidth=0.5)
    total = float(hist.sum())
    off = float(np.sum(result.interval_s[w < 1.0]))
    ax.set_xlabel("engine speed (rpm)")
    ax.set_ylabel("engine brake torque (N·m)")
    ax.set_xlim(x_edges[0], x_edges[-1])
    ax.set_ylim(y_edges[0], y_edges[-1])
    ax.legend([ln for ln in ax.lines if ln.get_label() == "full load"], ["full load"], loc="upper right",
              fontsize=8)
    threshold = INEFFICIENT_FACTOR * b_min
    t_bad = inefficient_time_s(result, engine, threshold)
    ax.text(0.01, 0.99, f"{total:.0f} s in total ({off:.0f} s with the engine stopped, at 0 rpm)\n"
            f"contours: BSFC (g/kWh), minimum {b_min:.0f}; inefficient > {threshold:.0f}\n"
            f"{t_bad:.0f} s driving in the inefficient region",
            transform=ax.transAxes, va="top", fontsize=8,
            bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "none"})
    ax.set_title(f"Fig. {fig_no}: engine operating points, {LABELS[key]} ({run_label(result)})")
    keep(fig, "speed_rpm", w)
    keep(fig, "torque_Nm", tq)
    keep(fig, "speed_edges_rpm", x_edges)
    keep(fig, "torque_edges_Nm", y_edges)
    keep(fig, "time_per_cell_s", hist)
    keep(fig, "inefficient_time_s", t_bad)
    return fig
