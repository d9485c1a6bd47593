"""Component maps: the engine's BSFC map (paper Fig. 1) and the battery power limits (Figs. 3, 4).

Only look-ups of the vehicle's own maps: :func:`~isasim.components.engine.bsfc_g_kWh`
on a speed x torque grid, the governed full-load torque
``brake_torque(w, full_load_fuel(w))`` and
:func:`~isasim.components.battery.module_power_limits`.
"""
from __future__ import annotations

import numpy as np
from matplotlib.patches import Patch, Polygon

from .._jit import plain
from ..components.battery import module_power_limits
from ..components.engine import bsfc_g_kWh
from ..maps import bsfc_grid
from ..units import RPM_TO_RAD_S
from ._common import keep, new_figure
from .captions import INEFFICIENT_FACTOR   # (the "inefficient region" of Fig. 1)


def bsfc_levels(b_min: float) -> np.ndarray:
    """Contour levels [g/kWh]: the island (1, 2 and 4 % above the minimum), then steps of 10 up to
    1.3 x minimum, coarser further out, up to 3 x minimum."""
    start = 10.0 * np.floor(b_min / 10.0)
    island = [float(np.floor(b_min))] + [round(b_min * f, 1) for f in (1.01, 1.02, 1.04)]
    levels = island + [x for x in np.arange(start + 10.0, 1.3 * b_min, 10.0) if x > island[-1] + 2.0] + list(np.arange(25.0 * np.ceil(1.3 * b_min / 25.0),
                                                                       2.0 * b_min, 25.0))
    levels += list(np.arange(50.0 * np.ceil(2.0 * b_min / 50.0), 3.0 * b_min + 1.0, 100.0))
    return np.unique(np.round(levels, 6))


def draw_bsfc_contours(ax, engine, grid=None, filled=True, label_lines=True, hatch_above=None):
    """Draw the BSFC contours and the full-load curve on ``ax``, and with ``hatch_above`` [g/kWh] the
    region above that BSFC hatched inside a red contour; return (grid, minimum BSFC)."""
    rpm, tq, bsfc, full = grid if grid is not None else bsfc_grid(engine)
    b_min = float(np.nanmin(bsfc))
    levels = bsfc_levels(b_min)
    # Drawn on a grid continued above the full-load curve with each speed's full-load BSFC and
    # clipped to the area under the curve: the grid's NaN cells would leave white gaps between
    # the last grid row under the curve and the curve itself.
    shown = _continued_above_full_load(engine, rpm, tq, bsfc, full)
    under = _under_full_load(ax, rpm, full)
    if filled:
        cf = ax.contourf(rpm, tq, shown, levels=levels, cmap="viridis_r", extend="max")
        cf.set_clip_path(under)
        ticks = [x for x in levels if abs(x - 10.0 * round(x / 10.0)) < 1e-9]
        ax.figure.colorbar(cf, ax=ax, label="BSFC (g/kWh)", ticks=ticks, format="%.0f")
    cs = ax.contour(rpm, tq, shown, levels=levels, colors="k" if filled else "0.35", linewidths=0.6)
    cs.set_clip_path(under)
    if hatch_above is not None:
        ax.contourf(rpm, tq, shown, levels=[hatch_above, np.inf], colors="none", hatches=["///"]).set_clip_path(under)
        ax.contour(rpm, tq, shown, levels=[hatch_above], colors="tab:red", linewidths=1.5).set_clip_path(under)
    if label_lines:
        for text in ax.clabel(cs, levels=levels[::2], fmt="%.0f", fontsize=7):
            x, y = text.get_position()
            if y > float(np.interp(x, rpm, full)):        # a label on the continuation above full load
                text.remove()
    ax.plot(rpm, full, color="k", linewidth=2.0, label="full load")
    return (rpm, tq, bsfc, full), b_min


def _under_full_load(ax, rpm, full):
    """The area under the full-load curve, in data coordinates: a clip path for what is drawn."""
    return Polygon(np.column_stack([np.r_[rpm, rpm[-1], rpm[0]], np.r_[full, 0.0, 0.0]]), closed=True,
                   transform=ax.transData, facecolor="none", edgecolor="none")


def _continued_above_full_load(engine, rpm, tq, bsfc, full):
    """``bsfc`` with each speed's NaN cells above the full-load curve set to the BSFC at full load."""
    shown = bsfc.copy()
    for j, (n, t_full) in enumerate(zip(rpm, full)):
        above = np.isnan(shown[:, j]) & (tq > t_full)
        if above.any() and t_full > 0.0:
            shown[above, j] = plain(bsfc_g_kWh)(engine, float(n * RPM_TO_RAD_S), float(t_full))
    return shown


def fig1_bsfc_map(vehicle):
    """Paper Fig. 1: BSFC map of the engine (g/kWh) over speed and torque, the full-load curve,
    and the inefficient region (BSFC above :data:`INEFFICIENT_FACTOR` x the map minimum) hatched."""
    engine = vehicle.engine
    fig = new_figure(9.0, 6.0)
    ax = fig.add_subplot()
    grid = bsfc_grid(engine)
    threshold = INEFFICIENT_FACTOR * float(np.nanmin(grid[2]))
    (rpm, tq, bsfc, full), b_min = draw_bsfc_contours(ax, engine, grid, hatch_above=threshold)
    handles, labels = ax.get_legend_handles_labels()
    handles.append(Patch(facecolor="none", edgecolor="tab:red", hatch="///"))
    labels.append(f"inefficient region: BSFC > {INEFFICIENT_FACTOR:g} x minimum "
                  f"({b_min:.0f} g/kWh), i.e. > {threshold:.0f} g/kWh")
    ax.legend(handles, labels, loc="upper right", fontsize=8, framealpha=0.9)
    ax.set_xlabel("engine speed (rpm)")
    ax.set_ylabel("engine brake torque (N·m)")
    ax.set_ylim(0.0, 1.2 * float(np.max(full)))         # room above the curve for the legend
    ax.set_title(f"Fig. 1: BSFC map of the {vehicle.name} engine")
    keep(fig, "speed_rpm", rpm)
    keep(fig, "torque_Nm", tq)
    keep(fig, "bsfc_g_kWh", bsfc)
    keep(fig, "full_load_Nm", full)
    keep(fig, "bsfc_min_g_kWh", b_min)
    keep(fig, "inefficient_threshold_g_kWh", threshold)
    return fig


def fig3_4_power_limits(vehicle, n=201):
    """Paper Figs. 3 and 4: module charge (Fig. 3) and discharge (Fig. 4) power limits vs SOC (at rest),
    from :func:`~isasim.components.battery.module_power_limits`; the strategy's SOC window shaded."""
    bat = vehicle.battery
    if bat is None:
        raise ValueError(f"{vehicle.name} has no battery")
    soc = np.linspace(0.0, 1.0, n)
    p_dis, p_chg = module_power_limits(bat, soc)
    fig = new_figure(10.0, 4.2)
    axes = fig.subplots(1, 2, sharex=True)
    for ax, p, fig_no, what, colour in ((axes[0], p_chg, 3, "charging", "tab:green"),
                                        (axes[1], p_dis, 4, "discharging", "tab:orange")):
        ax.plot(soc * 100.0, p / 1e3, color=colour, linewidth=2, label=f"{what} limit")
        ax.axvspan(bat.soc_min * 100.0, bat.soc_max * 100.0, color="0.9", zorder=0,
                   label=f"SOC window {bat.soc_min:.0%}-{bat.soc_max:.0%}")
        ax.set_xlabel("state of charge (%)")
        ax.set_ylabel(f"module {what} power limit (kW)")
        ax.set_title(f"Fig. {fig_no}: {what} power limit, one module")
        ax.set_xlim(0.0, 100.0)
        ax.set_ylim(bottom=0.0)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    keep(fig, "soc_pct", soc * 100.0)
    keep(fig, "charge_limit_kW", p_chg / 1e3)
    keep(fig, "discharge_limit_kW", p_dis / 1e3)
    return fig
