"""Time histories: speed (paper Fig. 9), power split (Fig. 10), engine and ISA (Fig. 11),
a regenerative braking zoom (Fig. 12), cumulative fuel and SOC (Fig. 15).

Each function only looks up the time-series columns of the results it is given
(``result.series``); the cumulative fuel of Fig. 15 is the trapezoid of ``fuel_rate_kg_s``.
"""
from __future__ import annotations

import numpy as np

from ._common import COLOURS, LABELS, MPH, RPM, is_hybrid, keep, new_figure, pairs, run_label, sample_dt, series
from .captions import REGEN_PAD_S          # (the padding [s] around the braking stretch of Fig. 12)


def _time(result):
    return series(result, "time_s")


def fig9_speed(conv=None, isa=None):
    """Paper Fig. 9: the schedule and the simulated speed (mph) vs time, one panel per powertrain."""
    runs = pairs(conv, isa)
    fig = new_figure(11.0, 2.6 + 2.4 * len(runs))
    axes = np.atleast_1d(fig.subplots(len(runs), 1, sharex=True, squeeze=False)[:, 0])
    for ax, (key, r) in zip(axes, runs):
        t = _time(r)
        ref = keep(fig, f"{key} schedule_mph", series(r, "schedule_speed_m_s") / MPH)
        v = keep(fig, f"{key} speed_mph", series(r, "speed_m_s") / MPH)
        keep(fig, f"{key} time_s", t)
        ax.plot(t, ref, color=COLOURS["schedule"], linewidth=2.2, label="schedule")
        ax.plot(t, v, color=COLOURS[key], linewidth=0.9, label=f"simulated, {LABELS[key]}")
        ax.set_ylabel("speed (mph)")
        ax.legend(loc="upper left", fontsize=8)
        ax.grid(alpha=0.3)
        rms = float(np.sqrt(np.mean((v - ref) ** 2)))
        ax.set_title(f"{LABELS[key]}: {run_label(r)} (rms trace error {rms:.2f} mph)", fontsize=9)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle("Fig. 9: prescribed and simulated speed")
    return fig


def _needs_isa(result, figure):
    """ValueError (the figure skipped, with its note) for a run without an ISA."""
    if not is_hybrid(result):
        raise ValueError(f"{figure}: {run_label(result)}: the vehicle has no ISA")


def fig10_power(isa):
    """Paper Fig. 10: the driver's power request, the engine power and the ISA power (kW) vs time."""
    _needs_isa(isa, "Fig. 10")
    t = _time(isa)
    fig = new_figure(11.0, 4.5)
    ax = fig.add_subplot()
    keep(fig, "time_s", t)
    for name, col, label, lw, z in (("driver_power_request_W", "driver", "driver's power request", 0.9, 3),
                                    ("engine_power_W", "engine", "engine power", 0.9, 2),
                                    ("isa_power_W", "isa_power", "ISA power (+ motor, - generator)", 1.1, 4)):
        y = keep(fig, label, series(isa, name) / 1e3)
        ax.plot(t, y, color=COLOURS[col], linewidth=lw, label=label, zorder=z,
                linestyle="--" if col == "driver" else "-")
    ax.axhline(0.0, color="k", linewidth=0.5)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("power at the crankshaft (kW)")
    ax.legend(loc="upper left", fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_title(f"Fig. 10: driver's power request, engine and ISA power ({run_label(isa)})")
    return fig


def fig11_engine_isa(conv=None, isa=None):
    """Paper Fig. 11: (a) engine speed, (b) engine torque of both powertrains, (c) ISA torque, (d) SOC."""
    runs = pairs(conv, isa)
    fig = new_figure(11.0, 9.0)
    axes = fig.subplots(4, 1, sharex=True)
    for key, r in runs:
        t = _time(r)
        keep(fig, f"{key} time_s", t)
        w = keep(fig, f"{key} engine_speed_rpm", series(r, "engine_speed_rad_s") * RPM)
        tq = keep(fig, f"{key} engine_torque_Nm", series(r, "engine_torque_Nm"))
        axes[0].plot(t, w, color=COLOURS[key], linewidth=0.8, label=LABELS[key])
        axes[1].plot(t, tq, color=COLOURS[key], linewidth=0.8, label=LABELS[key])
    axes[0].set_ylabel("engine speed (rpm)")
    axes[0].set_title("(a) engine speed", fontsize=9, loc="left")
    axes[1].set_ylabel("engine torque (N·m)")
    axes[1].set_title("(b) engine brake torque", fontsize=9, loc="left")
    if isa is not None:
        t = _time(isa)
        axes[2].plot(t, keep(fig, "isa isa_torque_Nm", series(isa, "isa_torque_Nm")), color=COLOURS["isa"],
                     linewidth=0.8, label=LABELS["isa"])
        axes[3].plot(t, keep(fig, "isa soc_pct", series(isa, "soc") * 100.0), color=COLOURS["soc"],
                     linewidth=1.2, label=LABELS["isa"])
    else:
        for ax in axes[2:]:
            ax.text(0.5, 0.5, "no ISA in this run", transform=ax.transAxes, ha="center", va="center")
    axes[2].axhline(0.0, color="k", linewidth=0.5)
    axes[2].set_ylabel("ISA torque (N·m)")
    axes[2].set_title("(c) ISA torque (+ motor, - generator)", fontsize=9, loc="left")
    axes[3].set_ylabel("SOC (%)")
    axes[3].set_title("(d) battery state of charge", fontsize=9, loc="left")
    axes[3].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper right", fontsize=8)
    fig.suptitle("Fig. 11: engine performance, ISA torque and SOC")
    return fig


#: The least regenerative energy [J] a run needs for Fig. 12 (a switched-off regeneration leaves about 40 J).
MIN_REGEN_J = 1e3


def regen_window(isa, pad_s=REGEN_PAD_S):
    """(t0, t1) [s]: the braking stretch with the most regenerative ISA energy, padded by ``pad_s``.

    A stretch is a contiguous run of samples with the brake pedal pressed and a negative
    (generating) ISA torque; its energy is the sum of ``-isa_power_W * dt`` over the run
    (ties: the longer run).  Raises ``ValueError`` if the run regenerates less than
    :data:`MIN_REGEN_J` in all (its regeneration switched off: a stretch of load-point charging
    while braking would be drawn as "brake regeneration").
    """
    _needs_isa(isa, "Fig. 12")
    regen_J = isa.totals["regen_work_J"]
    if regen_J < MIN_REGEN_J:
        raise ValueError(f"{run_label(isa)}: no regenerative braking to show ({regen_J / 1e3:.2f} kJ in all, "
                         f"below {MIN_REGEN_J / 1e3:g} kJ)")
    t = _time(isa)
    mask = (series(isa, "brake_pedal") > 0.0) & (series(isa, "isa_torque_Nm") < 0.0)
    if not mask.any():
        raise ValueError(f"{run_label(isa)}: no braking with a generating ISA")
    edges = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)   # stop exclusive
    p = -series(isa, "isa_power_W")
    dt = sample_dt(isa)
    best = max(zip(starts, stops), key=lambda ab: (float(np.sum(p[ab[0]:ab[1]])) * dt, ab[1] - ab[0]))
    return max(float(t[0]), float(t[best[0]]) - pad_s), min(float(t[-1]), float(t[best[1] - 1]) + pad_s)


def fig12_regen_zoom(isa, window=None):
    """Paper Fig. 12: speed, ISA torque and SOC over one deceleration.

    ``window`` = (t0, t1) [s]; default :func:`regen_window` (the braking stretch with the
    most regenerative energy, padded by 5 s).
    """
    _needs_isa(isa, "Fig. 12")
    t0, t1 = regen_window(isa) if window is None else (float(window[0]), float(window[1]))
    t = _time(isa)
    sel = (t >= t0) & (t <= t1)
    if not sel.any():
        raise ValueError(f"window {t0:g}-{t1:g} s: outside the run ({t[0]:g}-{t[-1]:g} s)")
    fig = new_figure(10.0, 7.0)
    axes = fig.subplots(3, 1, sharex=True)
    ts = keep(fig, "time_s", t[sel])
    keep(fig, "window_s", [t0, t1])
    axes[0].plot(ts, keep(fig, "schedule_mph", series(isa, "schedule_speed_m_s")[sel] / MPH),
                 color=COLOURS["schedule"], linewidth=2.2, label="schedule")
    axes[0].plot(ts, keep(fig, "speed_mph", series(isa, "speed_m_s")[sel] / MPH), color=COLOURS["isa"],
                 linewidth=1.2, label=f"simulated, {LABELS['isa']}")
    axes[0].set_ylabel("speed (mph)")
    axes[1].plot(ts, keep(fig, "isa_torque_Nm", series(isa, "isa_torque_Nm")[sel]), color=COLOURS["isa"],
                 linewidth=1.2, label="ISA torque")
    axes[1].axhline(0.0, color="k", linewidth=0.5)
    axes[1].set_ylabel("ISA torque (N·m)")
    axes[2].plot(ts, keep(fig, "soc_pct", series(isa, "soc")[sel] * 100.0), color=COLOURS["soc"],
                 linewidth=1.5, label="SOC")
    axes[2].set_ylabel("SOC (%)")
    axes[2].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    fig.suptitle(f"Fig. 12: brake regeneration, {t0:.0f}-{t1:.0f} s ({run_label(isa)})")
    return fig


def cumulative_fuel_kg(result) -> np.ndarray:
    """Cumulative fuel [kg] at each sample: the trapezoid of ``fuel_rate_kg_s`` over ``time_s``."""
    t, f = _time(result), series(result, "fuel_rate_kg_s")
    return np.concatenate(([0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(t))))


def fuel_label(name, curve_kg, result) -> str:
    """Fig. 15's legend text of one run: the curve's end [kg], the loop's total [kg] and, when the
    run's fuel was corrected to zero battery energy change, the correction and the corrected fuel."""
    text = f"{name}: {curve_kg:.3f} kg (run total {result.totals['fuel_kg']:.3f} kg"
    correction = result.fuel_correction_kg
    if correction:
        text += (f"; {correction:+.3f} kg SOC correction to zero battery energy change: "
                 f"{result.totals['fuel_kg'] + correction:.3f} kg")
    return text + ")"


def fig15_fuel_soc(conv=None, isa=None):
    """Paper Fig. 15: cumulative fuel (kg) of both powertrains, and the ISA hybrid's SOC.

    The curve is the trapezoid of the 10 Hz samples of ``fuel_rate_kg_s``; the legend also
    quotes the run's total from the loop's exact integral (``totals["fuel_kg"]``: the two differ
    by the sampling) and, for a run whose fuel was corrected to zero battery energy change (the
    SAE J1711-style charge balance, ``fuel_correction_kg``), the corrected fuel its summary gives.
    """
    runs = pairs(conv, isa)
    fig = new_figure(11.0, 6.5)
    ax_f, ax_s = fig.subplots(2, 1, sharex=True, height_ratios=[2, 1])
    for key, r in runs:
        t = keep(fig, f"{key} time_s", _time(r))
        fuel = keep(fig, f"{key} cumulative_fuel_kg", cumulative_fuel_kg(r))
        ax_f.plot(t, fuel, color=COLOURS[key], linewidth=1.5, label=fuel_label(LABELS[key], fuel[-1], r))
        if is_hybrid(r):
            ax_s.plot(t, keep(fig, f"{key} soc_pct", series(r, "soc") * 100.0), color=COLOURS["soc"],
                      linewidth=1.2, label=f"{LABELS[key]} SOC")
    if not any(is_hybrid(r) for _, r in runs):
        ax_s.text(0.5, 0.5, "no battery in this run", transform=ax_s.transAxes, ha="center", va="center")
    ax_f.set_ylabel("cumulative fuel (kg)")
    ax_f.set_title("cumulative fuel consumption", fontsize=9, loc="left")
    ax_s.set_ylabel("SOC (%)")
    ax_s.set_xlabel("time (s)")
    for ax in (ax_f, ax_s):
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper left", fontsize=8)
    fig.suptitle("Fig. 15: fuel consumption over the schedule and battery SOC")
    return fig
